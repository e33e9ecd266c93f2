"""MuJoCo engine: the vehicle as a multibody, same Scenario in and Result out as the analytic one.

Each step k (see ``railmr_mj/sim/scenario.py`` for the shared order; the calls in
``railmr_mj/sim/mujoco/stepping.py``):
  * the wheelset joints are set to the rails at t_k (qpos and qvel, so dampers see their motion);
  * ``mujoco.mj_step1`` gives MuJoCo's own damper tendon lengths and rates at t_k; the damper
    device advances from t_{k−1} to t_k with them and gives the forces u_k, written to ``ctrl``;
  * the acceleration stage (``mujoco.mj_forwardSkip`` past the velocity stage) gives the sensors
    at t_k, which feed the controller, and the integrator (RK4 by default) advances the multibody.

MuJoCo is called only through its public Python bindings: a MuJoCo error raises
:class:`~railmr_mj.sim.mujoco.diagnostics.MuJoCoFailed` (a ``SimulationDiverged``), and its
warnings are captured (``diagnostics``), so nothing is written into the working folder.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from controllers.law import input_error
from railmr_mj.model.analytic import static_equilibrium
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.control_port import ControlPort, progress_bar
from railmr_mj.sim.devices import KERNEL_PYTHON
from railmr_mj.sim.engine_registry import register_engine
from railmr_mj.sim.engines.analytic import full_diverged_detail
from railmr_mj.sim.engines.analytic_lateral import lateral_setup
from railmr_mj.sim.mujoco import chain, diagnostics, full_run, lateral_full, stepping
from railmr_mj.sim.mujoco.linearize import mujoco_matrices
from railmr_mj.sim.mujoco.model import Layout, load_model, wheelset_qpos
from railmr_mj.sim.scenario import MODELS, Result, Scenario, SimulationDiverged, state_ok

__all__ = ["run", "INTEGRATORS"]

INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
# The integrator called after the acceleration stage (mj_implicit covers both implicit variants:
# it reads the model's integrator).
_INTEGRATE = {"RK4": stepping.RK4, "Euler": stepping.EULER, "implicit": stepping.IMPLICIT,
              "implicitfast": stepping.IMPLICIT}
_SEGMENT = 64  # engine steps between MuJoCo warning and state checks (and progress updates)


_BAD = np.array([mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADCTRL], dtype=int)


def _mujoco_warned(data: mujoco.MjData) -> bool:
    """MuJoCo met bad values (it then resets the simulation and carries on). One view of the
    warning counters, not a binding's struct per warning: it runs every segment."""
    return bool(data.warning.number[_BAD].any())


@dataclass
class _Run:
    """What one run needs per step: model, data, layout views and the imposed wheelset motion."""

    model: mujoco.MjModel
    data: mujoco.MjData
    lay: Layout
    wq: np.ndarray
    wv: np.ndarray
    wforce: np.ndarray
    rails: np.ndarray


def _prepare(sc: Scenario) -> _Run:
    """Model with the scenario's step and integrator, the wheelset motion, and the vehicle in
    static equilibrium on the initial rail heights."""
    if sc.integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {sc.integrator!r}; valid: {', '.join(INTEGRATORS)}")
    p = sc.params
    model, lay = load_model(p, config=sc.config, wheelset_input=sc.wheelset_input)
    model.opt.timestep = sc.dt
    model.opt.integrator = INTEGRATORS[sc.integrator]
    data = mujoco.MjData(model)
    diagnostics.capture_warnings()
    diagnostics.clear()  # this run's warnings only
    t = np.arange(sc.n_steps + 1) * sc.dt
    w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
    wq, wv = wheelset_qpos(w1, w1d, p, sc.wheelset_input)
    # The wheelsets' huge armature makes them follow what is imposed on them. Holding their
    # velocity over a step would feed the primary dampers a velocity half a step late (a
    # first-order error); a generalized force giving the track's acceleration inside the step
    # makes both their position and velocity follow the rails to second order.
    full_m = np.zeros((model.nv, model.nv))
    mujoco.mj_forward(model, data)
    mujoco.mj_fullM(model, data, full_m)
    wheel_inertia = np.diag(full_m)[lay.wheelset_dof]
    wforce = np.zeros_like(wv)
    wforce[:-1] = wheel_inertia * np.diff(wv, axis=0) / sc.dt
    # Static equilibrium under the initial rail heights, from MuJoCo's own stiffness.
    if lay.bending_qpos.size:  # a flexible car body's chain: checked for RK4 first (chain.py)
        fm = chain.free_model(model)
        if sc.integrator == "RK4":
            chain.check_rk4_stable(fm, sc.dt, p)
        data.qpos[fm.qpos] = chain.static_equilibrium(model, lay, fm, p, sc.wheelset_input, w1[0])
    else:
        mat = mujoco_matrices(p, sc.config, sc.wheelset_input)
        data.qpos[lay.vehicle_qpos] = static_equilibrium(mat, w1[0])
    return _Run(model, data, lay, wq, wv, wforce, w1)


@register_engine("mujoco", "MuJoCo multibody, springs and dampers as tendons between attachment points",
                 models=MODELS)
def run(sc: Scenario, progress: bool = False) -> Result:
    """Simulate ``sc`` on the MuJoCo multibody; see :class:`railmr_mj.sim.scenario.Result`.
    The full vehicle (``sc.model`` full) runs through :func:`_run_full`."""
    if sc.model == "full":
        return _run_full(sc, progress)
    start = time.perf_counter()
    try:
        r = _prepare(sc)
    except mujoco.FatalError as exc:  # the steps report their own (stepping.steps)
        raise diagnostics.MuJoCoFailed(0.0, np.zeros(18), str(exc), setup=True) from exc
    T = sc.n_steps
    n = r.lay.state_qpos.size  # 9, or 9 + the chain's hinges of a flexible car body
    X = np.zeros((T + 1, 2 * n))
    defl, rate = np.zeros((T + 1, 4)), np.zeros((T + 1, 4))
    U, Uf = np.zeros((T + 1, 4)), np.zeros((T + 1, 4))
    sens = np.zeros((T + 1, r.model.nsensordata))
    dev = sc.make_device()
    port = ControlPort(sc, dev, idle_every=T + 1)
    _loop(sc, r, dev, port, X, defl, rate, U, Uf, sens, progress)
    port.finish()
    lay = r.lay
    defl -= lay.damper_rest_length
    viscous = dev.reported_force(rate)  # MuJoCo applies the viscous damper in the tendons
    return Result(
        t=np.arange(T + 1) * sc.dt, q=X[:, :n], qd=X[:, n:],
        qdd=lay.vehicle_acc_signs * sens[:, lay.vehicle_acc_sensors],
        passenger=sens[:, lay.passenger_sensors], deflection=defl, deflection_rate=rate,
        force=U if viscous is None else viscous, force_desired=port.force_desired,
        voltage_command=port.voltage_command, voltage=Uf, rails=r.rails,
        engine="mujoco", mode=sc.mode, dt=sc.dt, wall_time=time.perf_counter() - start,
        meta={"n_steps": T, "damper_substeps": dev.nsub, "wheelset_input": sc.wheelset_input,
              "integrator": sc.integrator, "profile": sc.profile.description, "device": dev.name,
              "mode_name": sc.name or sc.mode},
        floor=sens[:, lay.floor_sensors] if lay.floor_sensors.size else None,
    )


def _loop(sc, r: _Run, dev, port, X, defl, rate, U, Uf, sens, progress,
          describe: Callable[[np.ndarray], str] | None = None) -> None:
    """The step loop (order in the module docstring); fills X, defl, rate, U, Uf, sens.

    Steps run in segments (``stepping.steps``) between the controller's updates from Python and
    the checks; the first step (the device starts at rest there) and every step of a Python
    device go through ``stepping.step_with``. ``describe`` names the worst coordinate of a state
    beyond its bounds (None: the 9-DOF vehicle's names, ``SimulationDiverged``'s own)."""
    data, lay = r.data, r.lay
    T, dt, t = sc.n_steps, sc.dt, np.arange(sc.n_steps + 1) * sc.dt
    forced = dev.plant_config == "mr"
    python_device = dev.kernel == KERNEL_PYTHON
    rest = lay.damper_rest_length
    acc_idx, acc_sign = lay.vehicle_acc_sensors, lay.vehicle_acc_signs
    lp = _bundles(sc, r, dev, X, defl, rate, U, Uf, sens)
    law = _law_bundles(port, lay)  # None: the controller is called from Python
    cmd_law = None if law is None else law.v  # updated in place by the control step
    bar = progress_bar(sc, "mujoco", progress)

    def start(k: int) -> None:  # the damper starts at rest at its initial deflection
        if forced:
            dev.start(defl[0] - rest, rate[0])
            if not python_device:
                a = lp.act
                stepping.device(0, defl, rate, U, Uf, a.kind, a.state, a.params, a.rest, a.dt, a.nsub,
                                a.f_rest, port.command if law is None else cmd_law)

    def advance(k: int) -> None:  # a Python device from t_{k−1} to t_k
        if forced:
            U[k] = dev.advance(defl[k - 1] - rest, rate[k - 1], defl[k] - rest, rate[k], port.command, dt)

    f = lp.fin
    stepping.rails(0, f.qpos, f.qvel, f.qfrc_applied, f.wheelset_qpos, f.wheelset_dof, f.wq, f.wv, f.wforce)
    k, checked = 0, 0
    while k <= T:
        if k == 0 or python_device:
            stepping.step_with(k, lp, start if k == 0 else advance)
            k1 = k + 1
            if law is not None and not law.control(k, T, (U, X, sens), law.cc, law.sensors):
                _not_finite(t[k], bar)
        elif law is not None:
            k1 = min(k + _SEGMENT, T + 1)
            bad = stepping.steps(k, k1, lp, cmd_law, law)
            if bad >= 0:
                _not_finite(t[bad], bar)
        else:
            k1 = min(_next_control(port, k) + 1, k + _SEGMENT, T + 1)
            stepping.steps(k, k1, lp, port.command)
        last = k1 - 1
        if law is None and last < T and port.due(last):
            port.update(last, float(t[last]), acc_sign * sens[last, acc_idx], U[last], _rigid(X[last]))
        if last - checked >= _SEGMENT or last == T:
            _check(data, X[last], float(t[last]), bar, "try a smaller dt or check the track level",
                   describe=describe)
            bar.update((last - checked) * dt)
            checked = last
        k = k1
    bar.close()


def _law_bundles(port: ControlPort, lay: Layout) -> stepping.Law | None:
    """The compiled control step and sensor bundle of ``stepping.steps``, or None."""
    cc = port.compiled_loop()
    if cc is None:
        return None
    return stepping.law(cc, stepping.sensor_bundle(lay.vehicle_acc_sensors, lay.vehicle_acc_signs))


def _not_finite(t: float, bar) -> None:
    bar.close()
    raise input_error(float(t))


def _bundles(sc: Scenario, r: _Run, dev, X, defl, rate, U, Uf, sens) -> stepping.Loop:
    """The MjData views, index arrays, records and compiled device of ``stepping``."""
    data, lay = r.data, r.lay
    ints = {name: np.ascontiguousarray(getattr(lay, name), dtype=np.int64) for name in (
        "wheelset_qpos", "wheelset_dof", "damper_tendons", "actuators")}
    # The recorded state: q then the chain's hinges of a flexible car body.
    ints["vehicle_qpos"] = np.ascontiguousarray(lay.state_qpos, dtype=np.int64)
    ints["vehicle_dof"] = np.ascontiguousarray(lay.state_dof, dtype=np.int64)
    act = stepping.Actuate(
        dev.plant_config == "mr", data.ten_length, data.ten_velocity, data.ctrl, data.qpos, data.qvel,
        ints["damper_tendons"], ints["actuators"], ints["vehicle_qpos"], ints["vehicle_dof"],
        defl, rate, U, Uf, X, dev.kernel, dev.state, dev.params,
        np.ascontiguousarray(lay.damper_rest_length, dtype=float), sc.dt, dev.nsub, dev.f_rest)
    fin = stepping.Finish(
        sc.n_steps, data.sensordata, data.qpos, data.qvel, data.qfrc_applied, ints["wheelset_qpos"],
        ints["wheelset_dof"], sens, *(np.ascontiguousarray(a) for a in (r.wq, r.wv, r.wforce)))
    return stepping.Loop(r.model, data, _INTEGRATE[sc.integrator], act, fin)


def _next_control(port: ControlPort, k: int) -> int:
    """The first step ≥ k at which the controller is called (beyond the run without one)."""
    if port.controller is None:
        return 1 << 62
    return -(-k // port.every) * port.every


def _rigid(x: np.ndarray) -> np.ndarray:
    """The controller's state [q; q̇] (18,) out of a run's (2n,): the nine coordinates, the
    middle segment's for a flexible car body (its centre section, docs/model.md §9), the
    vertical plane's for the full vehicle (whose state holds them first: ``full_layout``)."""
    n = x.size // 2
    return x if n == 9 else np.concatenate([x[:9], x[n:n + 9]])


def _check(data, x, t: float, bar, hint: str, warnings: bool = True,
           describe: Callable[[np.ndarray], str] | None = None) -> None:
    """MuJoCo resets a simulation that blows up and carries on: its warnings must stop us
    (reported at the time and joint of MuJoCo's first warning, not from the reset state)."""
    warned = warnings and _mujoco_warned(data)
    n = x.size // 2
    if warned or not state_ok(x[:n], x[n:]):
        bar.close()
        if warned:
            raise diagnostics.divergence(data.model, t, x.copy(), "check the parameters or try a smaller dt")
        raise SimulationDiverged(t, x.copy(), hint, detail="" if describe is None else describe(x))


# --------------------------------------------------------------------------------------------
# The full vehicle (docs/model.md §11.8): the same loop on the 23 coordinates, with the creep
# and yaw-damper callbacks installed around it
# --------------------------------------------------------------------------------------------

def _run_full(sc: Scenario, progress: bool) -> Result:
    """The full vehicle on the MuJoCo engine (``sim/mujoco/full_run.py``): :func:`_loop` on its
    state, inside ``lateral_full.rolling`` (creep forces from the wheelsets' kinematics with the
    lateral track, the yaw dampers' force states); then the analytic full run's Result fields."""
    start = time.perf_counter()
    if sc.integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {sc.integrator!r}; valid: {', '.join(INTEGRATORS)}")
    if lateral_setup(sc) is not None:  # else the lateral devices would silently stay passive
        raise ValueError("the lateral devices ([lateral_devices] devices or law) and the lateral-* "
                         "modes run on the analytic engine only: use --engine analytic")
    try:
        fr = full_run.prepare(sc, INTEGRATORS[sc.integrator])
    except mujoco.FatalError as exc:
        raise diagnostics.MuJoCoFailed(0.0, np.zeros(46), str(exc), setup=True) from exc
    lay, T = fr.lay, sc.n_steps
    n = lay.state_qpos.size  # 23
    X = np.zeros((T + 1, 2 * n))
    defl, rate = np.zeros((T + 1, 4)), np.zeros((T + 1, 4))
    U, Uf = np.zeros((T + 1, 4)), np.zeros((T + 1, 4))
    sens = np.zeros((T + 1, fr.model.nsensordata))
    dev = sc.make_device()
    port = ControlPort(sc, dev, idle_every=T + 1)
    names = [fr.model.joint(int(fr.model.dof_jntid[d])).name for d in lay.vehicle_dof]
    by_joint = {d.joint: d for d in fr.vehicle.free_dofs}
    dofs = [by_joint[j] for j in names]
    r = _Run(fr.model, fr.data, lay, fr.wq, fr.wv, fr.wforce, fr.w1)
    with lateral_full.rolling(fr.model, fr.contacts, fr.speed, track=fr.track):
        try:
            full_run.static_equilibrium(fr)
        except mujoco.FatalError as exc:
            raise diagnostics.MuJoCoFailed(0.0, np.zeros(2 * n), str(exc), setup=True) from exc
        _loop(sc, r, dev, port, X, defl, rate, U, Uf, sens, progress,
              describe=lambda x: full_diverged_detail(dofs, x, fr.speed))
    port.finish()
    q, qd = X[:, :n], X[:, n:]
    centre = 0.5 * (fr.y_rail[:, 0::2] + fr.y_rail[:, 1::2])  # the track centreline per wheelset
    viscous = dev.reported_force(rate)  # MuJoCo applies the viscous damper in the tendons
    return Result(
        t=np.arange(T + 1) * sc.dt, q=q, qd=qd,
        qdd=lay.vehicle_acc_signs * sens[:, lay.vehicle_acc_sensors],
        passenger=sens[:, lay.passenger_sensors], deflection=defl - lay.damper_rest_length,
        deflection_rate=rate, force=U if viscous is None else viscous,
        force_desired=port.force_desired, voltage_command=port.voltage_command, voltage=Uf,
        rails=fr.w1, engine="mujoco", mode=sc.mode, dt=sc.dt,
        wall_time=time.perf_counter() - start,
        meta={"n_steps": T, "damper_substeps": dev.nsub, "wheelset_input": sc.wheelset_input,
              "integrator": sc.integrator, "profile": sc.profile.description, "device": dev.name,
              "mode_name": sc.name or sc.mode, "model": "full",
              "lateral_profile": (None if sc.lateral_profile is None
                                  else sc.lateral_profile.description)},
        lateral=sens[:, fr.lateral_sensors], wheelset_lateral=q[:, fr.wheelset_y] - centre,
        creep_force=fr.track.creep, lateral_rails=fr.y_rail)
