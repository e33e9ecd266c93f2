"""What a time run of the full vehicle on the MuJoCo engine needs (docs/model.md §11.8).

The stepping itself is the vertical engine's (``engines/mujoco.py``: its loop, its devices, its
controller port, its checks); this module supplies the full vehicle to it:

- the compiled vehicle of :func:`~railmr_mj.model.vehicle_full.full_vehicle` in the run's
  configuration (``mr``: the vertical secondary viscous damping replaced by the MR dampers'
  motors, as on the 9-DOF vehicle), gravity off, with its :func:`~railmr_mj.sim.mujoco.model.full_layout`;
- the vertical track input as on the 9-DOF vehicle: the driven wheelset joints (heave, roll)
  written every step, with the generalised force that makes them follow the rails to second
  order inside the step;
- the lateral track input, :class:`LateralTrack`: the rails' lateral positions read by the creep
  callback (:func:`~railmr_mj.sim.mujoco.wheel_rail.creep_forces`) at each force evaluation's
  own time, linear between the steps' samples (the analytic engine's first-order hold); it
  records the contacts' lateral forces of the evaluation at each step's start (``mj_step1``: the
  state at t_k), the Result's ``creep_force``;
- the yaw dampers' forces as MuJoCo's actuator states (``lateral_full.maxwell_forces``);
- the static equilibrium under the initial rails, by Newton's method on MuJoCo's own forces
  (creep callback installed), since the full vehicle has no analytic MuJoCo matrices to solve with.

Both callbacks are Python (docs/performance.md measures their cost against a bare ``mj_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from railmr_mj.model.track import wheelset_inputs
from railmr_mj.model.track_lateral import lateral_wheelset_inputs
from railmr_mj.model.vehicle import BeamBody, Vehicle
from railmr_mj.model.vehicle_full import FullVehicleParams, full_vehicle
from railmr_mj.model.vehicle_paper import CAR_BODY
from railmr_mj.sim.mujoco import diagnostics
from railmr_mj.sim.mujoco.builder import spec_from_vehicle
from railmr_mj.sim.mujoco.contact_sites import WheelsetContact, wheelset_contact
from railmr_mj.sim.mujoco.linearize import STEP_Q
from railmr_mj.sim.mujoco.model import Layout, full_layout, wheelset_qpos
from railmr_mj.sim.scenario import Scenario
from railmr_mj.vocabulary import PASSENGER_POINTS

__all__ = ["LateralTrack", "FullRun", "prepare", "static_equilibrium", "NEWTON_STEPS"]

NEWTON_STEPS = 3  # the forces are linear but for the kinematics' third-order terms: 2 suffice


class LateralTrack:
    """The lateral rails of a run as the creep callback reads them (a
    :class:`~railmr_mj.sim.mujoco.wheel_rail.TrackInput`).

    Parameters
    ----------
    y_rail : np.ndarray
        (T+1, 8) lateral rail positions [y1r y1l … y4r y4l] (m, +y left) at t_k = k·dt, the
        analytic engine's input.
    dt : float
        The engine step (s).

    Attributes
    ----------
    creep : np.ndarray
        (T+1, 4) each wheelset's lateral contact force (N) at t_k, filled as the run steps.
    """

    def __init__(self, y_rail: np.ndarray, dt: float) -> None:
        y = np.asarray(y_rail, dtype=float)
        # per contact (left, right): the callback's order
        self.y = np.ascontiguousarray(np.stack([y[:, 1::2], y[:, 0::2]], axis=-1))
        self.slope = np.diff(self.y, axis=0)  # per step
        self.dt = dt
        self.last = len(y) - 1
        self.creep = np.zeros((len(y), self.y.shape[1]))

    def rails(self, time: float) -> np.ndarray:
        """(4, 2) rails at ``time`` (s), linear between the samples (continued beyond the last
        step: RK4's last stage of the last step is at t_T itself)."""
        if self.last == 0:
            return self.y[0]
        s = time / self.dt
        k = min(max(int(s), 0), self.last - 1)
        return self.y[k] + (s - k) * self.slope[k]

    def record(self, time: float, lateral: list[float]) -> None:
        """Keep the forces of the evaluations at the steps' times (RK4's mid-step stages are
        half a step off the grid and are left out; its last stage at t_{k+1} is overwritten by
        the next step's own evaluation of the integrated state)."""
        s = time / self.dt
        k = round(s)
        if abs(s - k) < 0.25 and 0 <= k <= self.last:
            self.creep[k] = lateral


@dataclass
class FullRun:
    """A compiled full vehicle prepared for one run (SI).

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        Step and integrator of the scenario; the state in static equilibrium.
    lay : Layout
        :func:`~railmr_mj.sim.mujoco.model.full_layout`.
    vehicle : Vehicle
        The description it was built from.
    contacts : tuple[WheelsetContact, ...]
        The four wheelsets' contacts.
    speed : float
        Forward speed (m/s).
    wq, wv, wforce : np.ndarray
        (T+1, 8) imposed wheelset joint positions, velocities and the generalised forces that
        make them follow the rails inside a step.
    w1, y_rail : np.ndarray
        (T+1, 8) vertical rail heights and lateral rail positions.
    track : LateralTrack
    lateral_sensors : np.ndarray
        (5,) sensordata indices of the lateral accelerations at the car-body centre of gravity
        and the passenger points (``PASSENGER_POINTS`` order): ``Result.lateral``.
    wheelset_y : np.ndarray
        (4,) columns of the wheelsets' y_wj in the Result's q.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    lay: Layout
    vehicle: Vehicle
    contacts: tuple[WheelsetContact, ...]
    speed: float
    wq: np.ndarray
    wv: np.ndarray
    wforce: np.ndarray
    w1: np.ndarray
    y_rail: np.ndarray
    track: LateralTrack
    lateral_sensors: np.ndarray
    wheelset_y: np.ndarray


def _lateral_sensors(model: mujoco.MjModel, vehicle: Vehicle) -> np.ndarray:
    """sensordata index of the world-y component of the linear accelerometer at the car body's
    centre of gravity (its first site) and at each passenger point."""
    at_site = {s.site: s.name for s in vehicle.sensors if s.kind == "linear_acceleration"}
    car = vehicle.body(CAR_BODY)
    by_tag = {p.tag: p for p in vehicle.passengers}
    sites = [car.sites[0].name] + [by_tag[tag].site for tag in PASSENGER_POINTS]
    return np.array([int(model.sensor_adr[model.sensor(at_site[s]).id]) + 1 for s in sites], dtype=int)


def prepare(sc: Scenario, integrator: int) -> FullRun:
    """The full vehicle of ``sc`` compiled with its step and ``integrator`` (a
    ``mujoco.mjtIntegrator``), its track inputs, the wheelsets' imposed motion; the state is not
    yet in equilibrium (:func:`static_equilibrium`, with the callbacks installed).

    Raises
    ------
    ValueError
        A bending car body (the full vehicle's MuJoCo model has none yet); MuJoCo's compile
        errors, naming the parameter behind them.
    """
    p = sc.params
    vehicle = full_vehicle(FullVehicleParams(p, sc.lateral), sc.config, sc.wheelset_input)
    if any(isinstance(b, BeamBody) for b in vehicle.bodies):
        raise ValueError("the MuJoCo full vehicle has no bending car body yet "
                         "([flexible_car_body] modes = 0, or --engine analytic)")
    diagnostics.capture_warnings()
    diagnostics.clear()
    try:
        model = spec_from_vehicle(vehicle, gravity=False).compile()
    except ValueError as exc:
        raise diagnostics.compile_error(exc, p) from None
    model.opt.timestep = sc.dt
    model.opt.integrator = integrator
    data = mujoco.MjData(model)
    lay = full_layout(model, vehicle, sc.config)
    t = np.arange(sc.n_steps + 1) * sc.dt
    w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
    y_rail = lateral_wheelset_inputs(sc.lateral_profile, t, p.vehicle).stacked()[0]
    wq, wv = wheelset_qpos(w1, w1d, p, sc.wheelset_input)
    # As the vertical engine (engines/mujoco.py): the force giving the rails' acceleration
    # inside the step makes the wheelsets' position and velocity follow them to second order.
    full_m = np.zeros((model.nv, model.nv))
    mujoco.mj_forward(model, data)
    mujoco.mj_fullM(model, data, full_m)
    wforce = np.zeros_like(wv)
    wforce[:-1] = np.diag(full_m)[lay.wheelset_dof] * np.diff(wv, axis=0) / sc.dt
    contacts = tuple(wheelset_contact(e.name, e.contact) for e in vehicle.contacts)
    names = [model.joint(int(model.dof_jntid[d])).name for d in lay.vehicle_dof]
    wheelset_y = np.array([names.index(f"wheelset_{j}_y") for j in range(1, 5)], dtype=int)
    return FullRun(model, data, lay, vehicle, contacts, p.vehicle.V, wq, wv, wforce, w1, y_rail,
                   LateralTrack(y_rail, sc.dt), _lateral_sensors(model, vehicle), wheelset_y)


def static_equilibrium(run: FullRun) -> None:
    """Put ``run.data`` at rest in static equilibrium on the rails at t = 0: the wheelsets on
    them, the free coordinates where MuJoCo's forces (creep callback installed by the caller)
    vanish, by Newton's method with the stiffness from central differences of ``qfrc_smooth``
    (steps ``STEP_Q``). The yaw dampers carry no static force; the MR dampers none either (as in
    the analytic engine's equilibrium K·q0 = Fw·w)."""
    model, data, lay = run.model, run.data, run.lay
    free_q, free_v = lay.vehicle_qpos, lay.vehicle_dof

    def residual(q: np.ndarray) -> np.ndarray:
        mujoco.mj_resetData(model, data)
        data.qpos[lay.wheelset_qpos] = run.wq[0]
        data.qpos[free_q] = q
        mujoco.mj_forward(model, data)
        return data.qfrc_smooth[free_v].copy()

    n = free_q.size
    q = np.zeros(n)
    K = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = STEP_Q
        K[:, i] = -(residual(e) - residual(-e)) / (2 * STEP_Q)
    for _ in range(NEWTON_STEPS):
        f = residual(q)
        if not np.all(np.isfinite(f)):
            break
        q = q + np.linalg.solve(K, f)
    mujoco.mj_resetData(model, data)
    data.qpos[lay.wheelset_qpos] = run.wq[0]
    data.qpos[free_q] = q
    if not math.isfinite(float(np.abs(q).max(initial=0.0))):
        raise ValueError("the full vehicle has no static equilibrium on these rails")
