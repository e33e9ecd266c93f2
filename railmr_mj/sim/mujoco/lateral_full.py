"""The full vehicle in MuJoCo: its yaw dampers' force states and its linearisation (docs/model.md §11.6).

The full vehicle's description (:func:`railmr_mj.model.vehicle_full.full_vehicle`) is built by
:func:`railmr_mj.sim.mujoco.builder.spec_from_vehicle`, whose rules for the two rolling kinds
put the contact sites on each wheelset's lateral body and make each yaw damper (a
``MaxwellDamper``) an actuator whose activation is the damper's force f (N): a site
transmission between its two ends (length δ, the line's elongation), gain −1, and user
dynamics ḟ = k·δ̇ − (k/c)·f with (k, c) in ``actuator_dynprm[:, 0:2]``. MuJoCo holds f in
``data.act`` and integrates it with qpos and qvel in every RK4 stage, so the force state is
MuJoCo's own, not one integrated beside it; a massless node between spring and damper (the
analytic reading) cannot be a MuJoCo body (the mass matrix would be singular).

Two process-global callbacks make the model whole, each in a context manager that acts only on
its model and restores what was installed before it (also after an exception):

- :func:`maxwell_forces`: ``mujoco.set_mjcb_act_dyn``, the yaw dampers' ḟ;
- :func:`railmr_mj.sim.mujoco.wheel_rail.creep_forces`: the creep forces (docs/model.md §10.6);
- :func:`rolling`: both at once.

Outside them a compiled full vehicle has neither: no creep, and f frozen at its value.

:class:`FullModel` is the compiled vehicle with what its linearisation needs; its
:meth:`~FullModel.system` is the speed → system adapter that
:mod:`railmr_mj.analysis.stability` reads: M, C, K from
:func:`~railmr_mj.sim.mujoco.wheel_rail.rolling_system` (``mj_fullM`` and central differences
of ``qfrc_smooth`` with the creep callback, driven wheelset joints held; f = 0 there, so these
are the vehicle without its yaw dampers, as in
:class:`~railmr_mj.model.vehicle_full.SecondOrderSystemWithForces`), and the force blocks from
central differences of ``qfrc_smooth`` and ``act_dot`` in qpos, qvel and act
(:func:`maxwell_blocks`). Every block is MuJoCo's; none is read from the analytic rule.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple, Sequence

import mujoco
import numpy as np

from railmr_mj.model.second_order import SecondOrderSystem
from railmr_mj.model.vehicle import BeamBody, MaxwellDamper, Vehicle
from railmr_mj.model.vehicle_full import FullVehicleParams, full_vehicle, load_full_params
from railmr_mj.sim.mujoco.builder import spec_from_vehicle
from railmr_mj.sim.mujoco.contact_sites import WheelsetContact, wheelset_contact
from railmr_mj.sim.mujoco.linearize import STEP_Q, STEP_QD
from railmr_mj.sim.mujoco.wheel_rail import TrackInput, creep_forces, rolling_system

__all__ = ["MaxwellBlocks", "LinearisedSystem", "FullModel", "full_model", "maxwell_forces",
           "rolling", "maxwell_blocks", "STEP_F"]

STEP_F = 1.0  # N: the force state's difference step (everything is exactly linear in f)


def _maxwell_ids(model: mujoco.MjModel) -> np.ndarray:
    """The actuators with user dynamics (the yaw dampers of the builder's Maxwell rule)."""
    return np.flatnonzero(model.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_USER))


@contextlib.contextmanager
def maxwell_forces(model: mujoco.MjModel) -> Iterator[np.ndarray]:
    """Within the block, MuJoCo evaluates ``model``'s yaw-damper dynamics
    ḟ = k·δ̇ − (k/c)·f (``actuator_velocity`` is δ̇, ``act`` is f, (k, c) = ``dynprm[0:2]``) in
    every ``mj_forward`` and RK4 stage. Installs a process-global ``mjcb_act_dyn``; another
    model goes to the callback installed before (none: ḟ = 0). Yields the actuator ids."""
    ids = _maxwell_ids(model)
    address = model._address
    previous = mujoco.get_mjcb_act_dyn()

    def act_dyn(m: mujoco.MjModel, d: mujoco.MjData, i: int) -> float:
        if m._address != address:
            return previous(m, d, i) if previous is not None else 0.0
        k, c = m.actuator_dynprm[i, 0], m.actuator_dynprm[i, 1]
        return k * d.actuator_velocity[i] - (k / c) * d.act[m.actuator_actadr[i]]

    mujoco.set_mjcb_act_dyn(act_dyn)
    try:
        yield ids
    finally:
        mujoco.set_mjcb_act_dyn(previous)


@contextlib.contextmanager
def rolling(model: mujoco.MjModel, contacts: Sequence[WheelsetContact], speed: float,
            rails: np.ndarray | None = None, track: TrackInput | None = None) -> Iterator[None]:
    """Both callbacks of the full vehicle: creep forces at ``speed`` (m/s; ``rails`` or a time
    run's ``track`` as in :func:`~railmr_mj.sim.mujoco.wheel_rail.creep_forces`) and the yaw
    dampers' dynamics."""
    with creep_forces(model, contacts, speed, rails, track), maxwell_forces(model):
        yield


class MaxwellBlocks(NamedTuple):
    """The force states' blocks of the state matrix, as MuJoCo computes them (n coordinates,
    m yaw dampers).

    Attributes
    ----------
    force_input : np.ndarray
        ∂(generalised force)/∂f (n × m; −Jᵀ).
    rate_position, rate_velocity : np.ndarray
        ∂ḟ/∂q and ∂ḟ/∂q̇ (m × n; 0 and k·J).
    rate_force : np.ndarray
        ∂ḟ/∂f (m × m; −diag(k/c)).
    names : tuple[str, ...]
        The actuators (the yaw dampers' names).
    """

    force_input: np.ndarray
    rate_position: np.ndarray
    rate_velocity: np.ndarray
    rate_force: np.ndarray
    names: tuple[str, ...]


def _free_dofs(model: mujoco.MjModel, held: tuple[str, ...]) -> np.ndarray:
    driven = {int(model.jnt_dofadr[model.joint(n).id]) for n in held}
    return np.array([d for d in range(model.nv) if d not in driven], dtype=int)


def maxwell_blocks(model: mujoco.MjModel, held: tuple[str, ...]) -> MaxwellBlocks:
    """:class:`MaxwellBlocks` of ``model`` about qpos0 at rest, over every DOF but the joints
    ``held``: central differences of ``qfrc_smooth`` and ``act_dot`` after ``mj_forward`` with
    :func:`maxwell_forces` installed (steps as ``linearize.free_matrices``; the creep forces
    depend on neither f nor enter ḟ, so no creep callback is needed)."""
    dofs = _free_dofs(model, held)
    qadr = np.array([model.jnt_qposadr[model.dof_jntid[d]] for d in dofs], dtype=int)
    data = mujoco.MjData(model)
    with maxwell_forces(model) as ids:
        acts = np.array([model.actuator_actadr[i] for i in ids], dtype=int)

        def response(target: str, index: int, h: float) -> tuple[np.ndarray, np.ndarray]:
            mujoco.mj_resetData(model, data)
            getattr(data, target)[index] += h
            mujoco.mj_forward(model, data)
            return data.qfrc_smooth[dofs].copy(), data.act_dot[acts].copy()

        def column(target: str, index: int, h: float) -> tuple[np.ndarray, np.ndarray]:
            (fp, ap), (fm, am) = response(target, index, h), response(target, index, -h)
            return (fp - fm) / (2 * h), (ap - am) / (2 * h)

        n, m = len(dofs), len(acts)
        force_input, rate_force = np.zeros((n, m)), np.zeros((m, m))
        rate_position, rate_velocity = np.zeros((m, n)), np.zeros((m, n))
        for j in range(m):
            force_input[:, j], rate_force[:, j] = column("act", int(acts[j]), STEP_F)
        for j in range(n):
            _, rate_position[:, j] = column("qpos", int(qadr[j]), STEP_Q)
            _, rate_velocity[:, j] = column("qvel", int(dofs[j]), STEP_QD)
    return MaxwellBlocks(force_input, rate_position, rate_velocity, rate_force,
                         tuple(model.actuator(int(i)).name for i in ids))


def _empty_blocks() -> MaxwellBlocks:
    return MaxwellBlocks(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), ())


@dataclass(frozen=True)
class LinearisedSystem(SecondOrderSystem):
    """M q̈ + C q̇ + K q = B·f, ḟ = D_q·q + D_v·q̇ + D_f·f: the MuJoCo full vehicle at one speed.

    ``mass``, ``damping``, ``stiffness`` are the vehicle without its yaw dampers (f = 0), as
    in :class:`~railmr_mj.model.vehicle_full.SecondOrderSystemWithForces`, and
    :meth:`state_matrix` is the whole: x = [q, q̇, f], its first n entries the coordinates.
    """

    forces: MaxwellBlocks = field(default_factory=_empty_blocks)

    def state_matrix(self) -> np.ndarray:
        """A of ẋ = A x, x = [q, q̇, f]."""
        base = super().state_matrix()
        f = self.forces
        n, m = len(self.dofs), len(f.names)
        if m == 0:
            return base
        A = np.zeros((2 * n + m, 2 * n + m))
        A[:2 * n, :2 * n] = base
        A[n:2 * n, 2 * n:] = np.linalg.solve(self.mass, f.force_input)
        A[2 * n:, :n] = f.rate_position
        A[2 * n:, n:2 * n] = f.rate_velocity
        A[2 * n:, 2 * n:] = f.rate_force
        return A


@dataclass(frozen=True)
class FullModel:
    """A compiled full vehicle and what its callbacks and linearisation need.

    Attributes
    ----------
    model : mujoco.MjModel
    contacts : tuple[WheelsetContact, ...]
        The four wheelsets' contacts (:func:`~railmr_mj.sim.mujoco.wheel_rail.creep_forces`).
    held : tuple[str, ...]
        The driven wheelset joints (heave and roll), held at rest on a straight perfect track.
    dofs, labels : tuple[str, ...]
        The 23 coordinates (the description's names, in MuJoCo's DOF order, which is the
        description's q order).
    forces : MaxwellBlocks
        The yaw dampers' blocks (speed-free, computed once).
    """

    model: mujoco.MjModel
    contacts: tuple[WheelsetContact, ...]
    held: tuple[str, ...]
    dofs: tuple[str, ...]
    labels: tuple[str, ...]
    forces: MaxwellBlocks

    def system(self, speed: float) -> LinearisedSystem:
        """The MuJoCo linearisation at ``speed`` (m/s): a stability model is ``full.system``."""
        base = rolling_system(self.model, self.contacts, speed, self.dofs, self.labels, self.held)
        return LinearisedSystem(base.mass, base.damping, base.stiffness, base.dofs, base.labels,
                                self.forces)


def _check_order(model: mujoco.MjModel, vehicle: Vehicle, held: tuple[str, ...]) -> None:
    """MuJoCo's free DOFs are the description's q, in its order (the comparison relies on it)."""
    joints = tuple(model.joint(int(model.dof_jntid[d])).name for d in _free_dofs(model, held))
    expected = tuple(d.joint for d in vehicle.free_dofs)
    if joints != expected:
        raise ValueError(f"MuJoCo's free joints {joints} are not the description's {expected}")


def full_model(params: FullVehicleParams | None = None) -> FullModel:
    """The full vehicle (``params``; None: the shipped set) compiled, gravity off (the linear
    model about the design geometry).

    Raises
    ------
    ValueError
        A bending car body (no MuJoCo form of its modal coordinates yet).
    """
    vehicle = full_vehicle(params if params is not None else load_full_params())
    if any(isinstance(b, BeamBody) for b in vehicle.bodies):
        # MuJoCo discretises a bending body as a chain of hinged segments (docs/model.md §9.3):
        # its coordinates are not the description's modal ones, so the two A do not compare.
        raise ValueError("the MuJoCo full vehicle has no bending car body yet "
                         "([flexible_car_body] modes = 0, or --engine analytic)")
    model = spec_from_vehicle(vehicle, gravity=False).compile()
    held = tuple(d.joint for d in vehicle.driven_dofs)
    _check_order(model, vehicle, held)
    contacts = tuple(wheelset_contact(e.name, e.contact) for e in vehicle.contacts)
    yaw = tuple(e.name for e in vehicle.elements if isinstance(e, MaxwellDamper))
    forces = maxwell_blocks(model, held) if yaw else _empty_blocks()
    if forces.names != yaw:
        raise ValueError(f"MuJoCo's Maxwell actuators {forces.names} are not the description's {yaw}")
    dofs = vehicle.free_dofs
    return FullModel(model, contacts, held, tuple(d.name for d in dofs),
                     tuple(d.label for d in dofs), forces)
