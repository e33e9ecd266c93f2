"""Load the MuJoCo vehicle and address it in the order of docs/model.md §1.1.

:func:`load_model` compiles :func:`railmr_mj.sim.mujoco.builder.build_mjcf` and returns the model
with a :class:`Layout` of index arrays, so callers never look names up themselves:

- ``data.qpos[layout.vehicle_qpos]`` / ``data.qvel[layout.vehicle_dof]`` are the q, q̇ of docs/model.md §1.1
  (q = [zc φc θc zt1 φt1 θt1 zt2 φt2 θt2], zero at the design geometry);
- ``data.qpos[layout.wheelset_qpos]`` = [z_w1, θ_w1, …, z_w4, θ_w4], written by
  :func:`set_wheelsets` from the rail heights w1 through :func:`wheelset_qpos`;
- ``data.ctrl[layout.actuators]`` = u = [f_lr f_ll f_tr f_tl] (N, on the car body, upward);
- ``data.ten_length[layout.damper_tendons] − layout.damper_rest_length`` = the secondary
  vertical deflections δ (m) at the MR dampers, ``data.ten_velocity[...]`` their rates.
- with a flexible car body, ``data.qpos[layout.bending_qpos]`` are the chain's hinge angles
  (rad; ``layout.state_qpos`` = q then those) and ``data.sensordata[layout.floor_sensors]`` the
  vertical accelerations at its EN 12299 floor positions (docs/model.md §9.5); both are empty
  for a rigid car body.

The wheelsets are prescribed: call :func:`set_wheelsets` before every ``mj_step`` (with the
rail acceleration across the step, ``w1ddot``, for second-order accuracy of the input).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import mujoco
import numpy as np

from railmr_mj.model.analytic import check_wheelset_input
from railmr_mj.model.params import Params, default_params
from railmr_mj.model.vehicle import Track, Vehicle
from railmr_mj.model.vehicle_paper import FLOOR_POINTS, paper_vehicle
from railmr_mj.sim.mujoco import diagnostics
from railmr_mj.sim.mujoco.builder import build_mjcf

__all__ = [
    "Layout",
    "load_model",
    "full_layout",
    "wheelset_qpos",
    "wheelset_map",
    "set_wheelsets",
    "vehicle_state",
    "SENSORS",
    "VEHICLE_JOINTS",
    "WHEELSET_JOINTS",
]

# Names are the vehicle description's (railmr_mj.model.vehicle_paper), not spelled out here;
# they do not depend on the parameter values, so the paper's parameters name them once.
_NAMED: Vehicle = paper_vehicle(default_params())
VEHICLE_JOINTS = tuple(d.joint for d in _NAMED.free_dofs)
WHEELSET_JOINTS = tuple(d.joint for d in _NAMED.driven_dofs)
SENSORS = tuple(s.name for s in _NAMED.sensors)


def _acc_sensors(vehicle: Vehicle) -> list[tuple[str, int, float]]:
    """For each free DOF (q order): the sensor at its body's centre that measures its
    acceleration, the world component and its sign (q̈ = sign · sensor[component]): a slide
    reads the linear accelerometer along its axis, a hinge the angular one about its axis."""
    out = []
    for body in vehicle.bodies:
        if body.driven:
            continue
        centre = body.sites[0].name  # a free body's first site is its centre of gravity
        for dof in body.dofs:
            kind = "linear_acceleration" if dof.kind == "slide" else "angular_acceleration"
            sensor = next(s.name for s in vehicle.sensors if s.site == centre and s.kind == kind)
            comp = max(range(3), key=lambda i: abs(dof.axis[i]))
            out.append((sensor, comp, dof.axis[comp]))
    return out


@dataclass(frozen=True)
class Layout:
    """Index arrays into a compiled model's qpos, qvel, ctrl, tendons and sensordata.

    Attributes
    ----------
    vehicle_qpos, vehicle_dof : int arrays (9,)
        qpos / qvel addresses of q (docs/model.md §1.1) = [zc φc θc zt1 φt1 θt1 zt2 φt2 θt2].
    wheelset_qpos, wheelset_dof : int arrays (8,)
        qpos / qvel addresses of [z_w1, θ_w1, z_w2, θ_w2, z_w3, θ_w3, z_w4, θ_w4].
    damper_tendons : int array (4,)
        Tendon ids of the MR damper lines ``mr_damper_{lr,ll,tr,tl}``.
    element_tendons : dict[str, int array]
        For each element name of :func:`railmr_mj.model.analytic.suspension_elements`, the tendon
        ids that make it: one for a vertical element, two antiparallel halves ``_a``, ``_b``
        (k/2, c/2 each) for a longitudinal or lateral one.
    damper_rest_length : float array (4,)
        Their lengths at the design geometry: δ = ten_length − damper_rest_length.
    actuators : int array (4,)
        Actuator ids ``mr_{lr,ll,tr,tl}`` (ctrl = u, N).
    sensors : dict[str, int array (3,)]
        sensordata indices of each sensor in :data:`SENSORS` (world-frame x, y, z).
        Vertical accelerations are component 2 of ``acc_*``; pitch φ̈ = ``angacc_*``[1],
        roll θ̈ = −``angacc_*``[0] (roll axis is −x).
    passenger_sensors : int array (4,)
        sensordata index of the vertical acceleration at the Equation-23 points [fr fl rr rl].
    vehicle_acc_sensors : int array (9,)
        sensordata indices that give q̈ in the order of docs/model.md §1.1, up to ``vehicle_acc_signs``.
    vehicle_acc_signs : float array (9,)
        q̈ = vehicle_acc_signs · sensordata[vehicle_acc_sensors] (about the design geometry).
    config, gravity : str, bool
        What the model was built with.
    bending_qpos, bending_dof : int arrays (m,)
        A flexible car body's chain: qpos / qvel addresses of its hinges (docs/model.md §9), in
        joint order; empty for a rigid car body.
    floor_sensors : int array (3,) or (0,)
        sensordata index of the vertical acceleration at a flexible car body's floor positions
        [leading, centre, trailing] (``acc_floor_*``); empty for a rigid car body.
    """

    vehicle_qpos: np.ndarray
    vehicle_dof: np.ndarray
    wheelset_qpos: np.ndarray
    wheelset_dof: np.ndarray
    damper_tendons: np.ndarray
    element_tendons: dict
    damper_rest_length: np.ndarray
    actuators: np.ndarray
    sensors: dict
    passenger_sensors: np.ndarray
    vehicle_acc_sensors: np.ndarray
    vehicle_acc_signs: np.ndarray
    config: str
    gravity: bool
    bending_qpos: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    bending_dof: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    floor_sensors: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def state_qpos(self) -> np.ndarray:
        """qpos addresses of the run's state: q (9) then the chain's hinges (none if rigid)."""
        return np.concatenate([self.vehicle_qpos, self.bending_qpos])

    @property
    def state_dof(self) -> np.ndarray:
        """qvel addresses of the run's state, in the order of :attr:`state_qpos`."""
        return np.concatenate([self.vehicle_dof, self.bending_dof])


def _bending(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The chain's hinges (every joint that is neither a coordinate of q nor a wheelset's), in
    joint order, as (qpos, qvel) addresses, and the floor sensors' vertical components."""
    known = set(VEHICLE_JOINTS) | set(WHEELSET_JOINTS)
    hinges = [j for j in range(model.njnt) if model.joint(j).name not in known]
    floor = []
    for tag, _sx in FLOOR_POINTS:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"acc_floor_{tag}")
        if sid >= 0:
            floor.append(int(model.sensor_adr[sid]) + 2)
    return (np.array([model.jnt_qposadr[j] for j in hinges], dtype=int),
            np.array([model.jnt_dofadr[j] for j in hinges], dtype=int), np.array(floor, dtype=int))


def _layout(model: mujoco.MjModel, config: str, gravity: bool) -> Layout:
    def jid(name: str) -> int:
        return model.joint(name).id

    vq = np.array([model.jnt_qposadr[jid(n)] for n in VEHICLE_JOINTS], dtype=int)
    vd = np.array([model.jnt_dofadr[jid(n)] for n in VEHICLE_JOINTS], dtype=int)
    wq = np.array([model.jnt_qposadr[jid(n)] for n in WHEELSET_JOINTS], dtype=int)
    wd = np.array([model.jnt_dofadr[jid(n)] for n in WHEELSET_JOINTS], dtype=int)
    ten = np.array([model.tendon(d.name).id for d in _NAMED.devices], dtype=int)
    rest = np.array(model.tendon_lengthspring[ten, 0], dtype=float)
    elements: dict[str, list[int]] = {}
    for i in range(model.ntendon):
        name = model.tendon(i).name
        if name.startswith("mr_damper_"):
            continue
        base = name[:-2] if name.endswith(("_a", "_b")) else name
        elements.setdefault(base, []).append(i)
    elements_arr = {k: np.array(ids, dtype=int) for k, ids in elements.items()}
    act = np.array([model.actuator(d.actuator).id for d in _NAMED.devices], dtype=int)
    sens = {}
    for name in SENSORS:
        s = model.sensor(name)
        adr = int(model.sensor_adr[s.id])
        sens[name] = np.arange(adr, adr + int(model.sensor_dim[s.id]))
    at_site = {s.site: s.name for s in _NAMED.sensors if s.kind == "linear_acceleration"}
    passenger = np.array([sens[at_site[pp.site]][2] for pp in _NAMED.passengers], dtype=int)
    acc = _acc_sensors(_NAMED)
    acc_idx = [sens[name][comp] for name, comp, _ in acc]
    acc_sign = [sign for _, _, sign in acc]
    bq, bd, floor = _bending(model)
    return Layout(
        vehicle_qpos=vq, vehicle_dof=vd, wheelset_qpos=wq, wheelset_dof=wd,
        damper_tendons=ten, element_tendons=elements_arr, damper_rest_length=rest,
        actuators=act, sensors=sens,
        passenger_sensors=passenger, vehicle_acc_sensors=np.array(acc_idx, dtype=int),
        vehicle_acc_signs=np.array(acc_sign), config=config, gravity=gravity,
        bending_qpos=bq, bending_dof=bd, floor_sensors=floor,
    )


def full_layout(model: mujoco.MjModel, vehicle: Vehicle, config: str) -> Layout:
    """The :class:`Layout` of a compiled full vehicle (docs/model.md §11.8): the vertical
    model's (the full vehicle keeps its joints, damper tendons, motors and sensors by name), with
    ``vehicle_qpos``/``vehicle_dof`` the 23 coordinates in the order of the full run's Result
    (the nine of docs/model.md §1.1, then the lateral ones in the description's order) and no
    bending chain: its lateral joints are coordinates, not hinges of a beam."""
    base = _layout(model, config, False)
    vertical = list(VEHICLE_JOINTS)
    joints = vertical + [d.joint for d in vehicle.free_dofs if d.joint not in vertical]
    qpos = np.array([model.jnt_qposadr[model.joint(n).id] for n in joints], dtype=int)
    dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in joints], dtype=int)
    empty = np.zeros(0, dtype=int)
    return dataclasses.replace(base, vehicle_qpos=qpos, vehicle_dof=dof, bending_qpos=empty,
                               bending_dof=empty, floor_sensors=empty)


def load_model(
    params: Params | None = None,
    config: str = "passive",
    gravity: bool = False,
    wheelset_input: str = "paper",
) -> tuple[mujoco.MjModel, Layout]:
    """Compile the vehicle for ``params`` (default: the paper's) and index it.

    ``wheelset_input`` does not change the model (it is the rail-to-wheelset mapping used by
    :func:`set_wheelsets`); it is accepted so that callers can pass one set of options.
    """
    params = default_params() if params is None else params
    diagnostics.capture_warnings()  # no MUJOCO_LOG.TXT in the user's folder
    try:
        xml = build_mjcf(params, config=config, gravity=gravity, wheelset_input=wheelset_input)
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:  # MuJoCo's compile errors: name the parameter behind it
        raise diagnostics.compile_error(exc, params) from None
    return model, _layout(model, config, gravity)


def wheelset_qpos(
    w1: np.ndarray, w1dot: np.ndarray, params: Params, wheelset_input: str = "paper"
) -> tuple[np.ndarray, np.ndarray]:
    """Wheelset joint positions and velocities from the rail heights under each wheel.

    Parameters
    ----------
    w1, w1dot : array (..., 8)
        [z1r z1l z2r z2l z3r z3l z4r z4l] (m) and their rates (m/s).
    wheelset_input : {"paper", "rigid"}
        ``"rigid"``: z_w = (z_r + z_l)/2, θ_w = (z_r − z_l)/(2a) — a rigid wheelset on two
        rails. ``"paper"`` (printed Appendix II): z_w = (dp/a)(z_r + z_l)/2, same θ_w. The axle
        box on side sy (+1 right at y = −dp) then moves by z_w + sy·dp·θ_w, which is
        (dp/a)·z_side (paper) or (z_r + z_l)/2 + sy(dp/a)(z_r − z_l)/2 (rigid): docs/model.md §4.6.

    Returns
    -------
    (qpos, qvel) : arrays (..., 8)
        [z_w1, θ_w1, …, z_w4, θ_w4] in m and rad (the joints of ``Layout.wheelset_qpos``).
    """
    T = wheelset_map(params, wheelset_input)
    out = []
    for w in (w1, w1dot):
        w = np.asarray(w, dtype=float)
        if w.shape[-1:] != (8,):
            raise ValueError(f"rail heights need 8 entries on the last axis, got shape {w.shape}")
        out.append(w @ T.T)
    return out[0], out[1]


def wheelset_map(params: Params, wheelset_input: str = "paper") -> np.ndarray:
    """T (8×8): wheelset joints [z_w1, θ_w1, …] = T · w1 (see :func:`wheelset_qpos`)."""
    check_wheelset_input(wheelset_input)
    return _wheelset_map(_track(params, wheelset_input)).copy()


def _track(params: Params, wheelset_input: str) -> Track:
    return paper_vehicle(params, wheelset_input=wheelset_input).track


@functools.lru_cache(maxsize=64)
def _wheelset_map(track: Track) -> np.ndarray:
    """T from the description's wheelset inputs (docs/model.md §4.6): the heave joint takes
    g·(z_r + z_l)/2, the roll joint (z_r − z_l)/(2a); rows in WHEELSET_JOINTS order."""
    row = {name: i for i, name in enumerate(WHEELSET_JOINTS)}
    T = np.zeros((len(WHEELSET_JOINTS), len(track.rails)))
    for w in track.wheelsets:
        r, l = w.rails
        T[row[w.heave], r] = T[row[w.heave], l] = 0.5 * w.heave_gain  # z_w from (z_r + z_l)/2
        a = w.half_gauge
        T[row[w.roll], r], T[row[w.roll], l] = 1.0 / (2.0 * a), -1.0 / (2.0 * a)  # θ_w
    T.setflags(write=False)
    return T


def set_wheelsets(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    layout: Layout,
    w1: np.ndarray,
    w1dot: np.ndarray,
    params: Params,
    wheelset_input: str = "paper",
    w1ddot: np.ndarray | None = None,
) -> None:
    """Prescribe the wheelsets for the next step: qpos, qvel (and acceleration) from the rails.

    Call before every ``mj_step`` with the rail heights w1 and rates ẇ1 at the step's start.

    ``w1ddot`` (m/s², shape (8,)), if given, is the rail acceleration to hold across the step;
    pass ``(ẇ1(t+dt) − ẇ1(t))/dt``. It is applied as ``qfrc_applied`` = (armature + inertia)
    × wheelset acceleration on the wheelset joints, so within the step their velocity ramps
    linearly to ẇ1(t+dt) (the first-order hold the analytic engine uses) and their position
    follows its integral. Without it the wheelset velocity is held at ẇ1(t) across the step,
    which delays the rail-rate input to the dampers by dt/2: measured 0.5–1.1 % trajectory
    error at dt = 5e-4 s for a 6–9 Hz input, ~0.2 % with it (then the residual is the
    geometric nonlinearity, proportional to amplitude). ``None`` zeroes that force.
    """
    check_wheelset_input(wheelset_input)
    T = _wheelset_map(_track(params, wheelset_input))
    data.qpos[layout.wheelset_qpos] = T @ np.asarray(w1, dtype=float)
    data.qvel[layout.wheelset_dof] = T @ np.asarray(w1dot, dtype=float)
    if w1ddot is None:
        data.qfrc_applied[layout.wheelset_dof] = 0.0
    else:  # the same linear map takes rail accelerations to joint accelerations
        qacc = T @ np.asarray(w1ddot, dtype=float)
        data.qfrc_applied[layout.wheelset_dof] = model.dof_M0[layout.wheelset_dof] * qacc


def vehicle_state(data: mujoco.MjData, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) of the 9 vehicle DOFs in the order of docs/model.md §1.1 (copies)."""
    return data.qpos[layout.vehicle_qpos].copy(), data.qvel[layout.vehicle_dof].copy()
