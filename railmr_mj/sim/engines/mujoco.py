"""MuJoCo engine: the vehicle as a multibody, same Scenario in and Result out as the analytic one.

Each step k (see ``simulation.py`` for the shared order):
  * the wheelset joints are set to the rails at t_k (qpos and qvel, so dampers see their motion);
  * ``mj_step1`` gives MuJoCo's own damper tendon lengths and rates at t_k; the Spencer dampers
    advance from t_{k−1} to t_k with them and give the forces u_k, written to ``ctrl``;
  * the acceleration stage (``mj_forwardSkip`` past the velocity stage) gives the sensors at t_k,
    which feed the controller, and the integrator (RK4 by default) advances the multibody.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from numba import njit

from railmr_mj.model.analytic import static_equilibrium
from railmr_mj.model.mr_damper import pack_params, rest_force, spencer_advance, spencer_force, substep_count
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.mujoco.linearize import mujoco_matrices
from railmr_mj.sim.mujoco.model import load_model, wheelset_qpos
from railmr_mj.sim.scenario import ControlPort, Result, Scenario, SimulationDiverged, progress_bar, state_ok

__all__ = ["run", "INTEGRATORS"]

INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_INTEGRATE = {
    "RK4": lambda m, d: mujoco.mj_RungeKutta(m, d, 4),
    "Euler": mujoco.mj_Euler,
    "implicit": mujoco.mj_implicit,
    "implicitfast": mujoco.mj_implicit,
}


_BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADCTRL)


def _mujoco_warned(data: mujoco.MjData) -> bool:
    """MuJoCo met bad values (it then resets the simulation and carries on)."""
    return any(data.warning[w].number for w in _BAD)


def _fast_index(idx: np.ndarray):
    """A slice for a run of consecutive indices (cheaper per step than fancy indexing)."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


@njit(cache=True)
def _damper_update(k, y, z, uf, pk, length, rate, rest, v, dt, nsub, f_rest, U, Uf):
    """Advance the dampers from t_{k−1} to t_k (not at k = 0) and write u_k (one dispatch).
    Deflection = tendon length − rest length."""
    x1 = length[k] - rest
    if k > 0:
        spencer_advance(y, z, uf, pk, length[k - 1] - rest, rate[k - 1], x1, rate[k], v, dt, nsub)
    f = spencer_force(y, z, uf, pk, x1, rate[k])
    for i in range(4):
        # The damper resists with f; on the car body it pushes by −f (preload removed).
        U[k, i] = -(f[i] - f_rest)
        Uf[k, i] = uf[i]


def run(sc: Scenario, progress: bool = False) -> Result:
    """Simulate ``sc`` on the MuJoCo multibody; see :class:`railmr_mj.sim.scenario.Result`."""
    start = time.perf_counter()
    if sc.integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {sc.integrator!r}; valid: {', '.join(INTEGRATORS)}")
    p = sc.params
    model, lay = load_model(p, config=sc.config, wheelset_input=sc.wheelset_input)
    model.opt.timestep = sc.dt
    model.opt.integrator = INTEGRATORS[sc.integrator]
    data = mujoco.MjData(model)

    T, dt = sc.n_steps, sc.dt
    t = np.arange(T + 1) * dt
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
    mat = mujoco_matrices(p, sc.config, sc.wheelset_input)
    data.qpos[lay.vehicle_qpos] = static_equilibrium(mat, w1[0])

    q = np.zeros((T + 1, 9))
    qd = np.zeros((T + 1, 9))
    defl = np.zeros((T + 1, 4))
    rate = np.zeros((T + 1, 4))
    U = np.zeros((T + 1, 4))
    Uf = np.zeros((T + 1, 4))
    mr = sc.config == "mr"
    pk = pack_params(p.mr_damper)
    f_rest = rest_force(p.mr_damper)
    nsub = substep_count(dt, sc.damper_substep)
    port = ControlPort(sc, idle_every=T + 1)
    v = port.v
    acc_idx, acc_sign = lay.vehicle_acc_sensors, lay.vehicle_acc_signs
    wqs, wds = _fast_index(lay.wheelset_qpos), _fast_index(lay.wheelset_dof)
    vqs, vds = _fast_index(lay.vehicle_qpos), _fast_index(lay.vehicle_dof)
    tens, acts = _fast_index(lay.damper_tendons), _fast_index(lay.actuators)
    rest = lay.damper_rest_length
    integrate = _INTEGRATE[sc.integrator]
    y, z, uf = np.zeros(4), np.zeros(4), np.zeros(4)
    sens = np.zeros((T + 1, model.nsensordata))
    # Views into MjData, taken once: each attribute access builds a new array wrapper.
    qpos, qvel, qfrc, ctrl_v = data.qpos, data.qvel, data.qfrc_applied, data.ctrl
    ten_len, ten_vel, sdata = data.ten_length, data.ten_velocity, data.sensordata
    skip_vel = mujoco.mjtStage.mjSTAGE_VEL
    bar = progress_bar(sc, "mujoco", progress)
    for k in range(T + 1):
        qpos[wqs] = wq[k]
        qvel[wds] = wv[k]
        qfrc[wds] = wforce[k]
        # Position and velocity stages: MuJoCo's own damper lengths and rates at t_k.
        mujoco.mj_step1(model, data)
        defl[k] = ten_len[tens]
        rate[k] = ten_vel[tens]
        if mr:
            if k == 0:  # the damper starts at rest at its initial deflection
                y[:] = defl[0] - rest
            _damper_update(k, y, z, uf, pk, defl, rate, rest, v, dt, nsub, f_rest, U, Uf)
            ctrl_v[acts] = U[k]
        q[k] = qpos[vqs]
        qd[k] = qvel[vds]
        # Acceleration stage with the new forces (positions and velocities are not redone),
        # then the integrator; sensors now describe t_k.
        mujoco.mj_forwardSkip(model, data, skip_vel, 0)
        sens[k] = sdata
        if k < T:
            integrate(model, data)
        if k < T and port.due(k):
            v = port.update(k, float(t[k]), acc_sign * sens[k, acc_idx], U[k])
        if k % 64 == 0:
            # MuJoCo resets a simulation that blows up and carries on: its warnings must stop us.
            warned = _mujoco_warned(data)
            if warned or not state_ok(q[k], qd[k]):
                bar.close()
                raise SimulationDiverged(float(t[k]), np.concatenate([q[k], qd[k]]),
                                         "MuJoCo warned of bad values" if warned
                                         else "try a smaller dt or check the track level")
            bar.update(min(64, T - k) * dt)
    if not state_ok(q[-1], qd[-1]):
        bar.close()
        raise SimulationDiverged(float(t[-1]), np.concatenate([q[-1], qd[-1]]), "try a smaller dt")
    defl -= rest
    if not mr:  # report the viscous secondary dampers' force (MuJoCo applies it in the tendons)
        U = -p.vehicle.csz * rate
    qdd = acc_sign * sens[:, acc_idx]
    pas = sens[:, lay.passenger_sensors]
    bar.close()
    port.finish()
    return Result(
        t=t, q=q, qd=qd, qdd=qdd, passenger=pas, deflection=defl, deflection_rate=rate,
        force=U, force_desired=port.force_desired, voltage_command=port.voltage_command, voltage=Uf, rails=w1,
        engine="mujoco", mode=sc.mode, dt=dt, wall_time=time.perf_counter() - start,
        meta={"n_steps": T, "damper_substeps": nsub, "wheelset_input": sc.wheelset_input,
              "integrator": sc.integrator, "profile": sc.profile.description},
    )
