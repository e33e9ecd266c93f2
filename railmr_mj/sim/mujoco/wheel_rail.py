"""Wheel–rail creep forces in MuJoCo, from the bodies' own kinematics (docs/model.md §10.6).

The MuJoCo side of :mod:`railmr_mj.model.wheel_rail`: the same linear Kalker law, but each
creepage is measured from the compiled model's state, never taken from
:func:`~railmr_mj.model.wheel_rail.wheelset_creep_matrices`, so that the analytic engine and
this one are two computations that the tests compare.

The MuJoCo world is the track frame, moving forward at V along +x: the rails slide under the
vehicle at −V·x̂. A wheelset body carries one *contact site* per wheel
(:func:`add_contact_sites`, in :mod:`railmr_mj.sim.mujoco.contact_sites` so that the builder
can add them, re-exported here): at (0, ±b0, −r0) in its frame, the left wheel (+y) first. At each
contact, with e_x, e_y the wheelset's longitudinal and axle directions (the site frame), v the
site's velocity (``mj_objectVelocity``), Δ the contact point's lateral offset from its rail
(site y − rail y, rail at ±b0 plus the track's lateral position) and s = +1 (left), −1 (right):

    rolling radius        R  = r0 + s·λe·Δ
    wheel spin            Ω  = V/r0 about e_y (the wheelset rolls at its nominal radius)
    slip velocity         w  = v + V·x̂ − (V·R/r0)·e_x       (wheel material against the rail)
    creepages             ξx = w·e_x/V,  ξy = w·e_y/V,  ϕ = (ψ̇ − s·λe·Ω)/V
    Kalker (linear)       Fx = −f11·ξx,  Fy = −f22·ξy − f23·ϕ,  Mz = f23·ξy − f33·ϕ

ψ̇ is the site's angular velocity about its normal e_z, and −s·λe·Ω the wheel spin's component
along the coned tread's normal (0, −s·λe, 1). The normal load N = k_gy·b0/(2λe) (W/2 with the
default k_gy = W·λe/b0) acts along that normal tilted by the wheelset's roll φ = λe·(Δ_l + Δ_r)/
(2b0) on the rails (the model has no roll DOF: the rails impose it), so its lateral part
N·(−s·λe − φ) along e_y gives the gravitational stiffness; its vertical part is carried by the
vertical model and not applied here. The roll's effect on the spin (λe·φ/r0) is neglected, as
in Wickens' linear wheelset. The gravitational yaw stiffness k_gψ (0 unless given) has no
kinematic form here: it is a moment k_gψ·ψ with ψ the site frame's yaw.

Each wheel's force Fx·e_x + Fy·e_y and moment Mz·e_z are applied at its contact site with
``mj_applyFT`` into ``qfrc_passive`` by a passive callback (:func:`creep_forces`), so they are
part of every ``mj_forward`` and of every stage of ``mj_step``'s RK4 — a state-dependent force
integrated as MuJoCo integrates its own springs, not held over a step. That is why a callback
and not per-step injection: creep damping is stiff at low speed (2·f22/(V·m) ≈ 1200 1/s at
10 m/s) and a force held over an RK4 step would make the integration first order and the
MuJoCo linearisation blind to it. The price is a Python call per force evaluation, four per
RK4 step: measured ≈ 70 µs per wheelset and evaluation on a loaded 2-core machine, where a bare
``mj_step`` of the one-wheelset model took ≈ 35 µs (8× with the callback). A compiled callback
(a C function pointer given to ``set_mjcb_passive``, which then skips the GIL) is the way to the
full vehicle's speed target; this module is the reference it must match.

The callback is process-global (``mujoco.set_mjcb_passive``): :func:`creep_forces` is a
context manager that installs it, applies forces only to the model it was given (any other
model is passed to the callback that was installed before, if any) and restores that callback
on exit, also after an exception. It is not thread-safe.

:func:`rolling_system` linearises a compiled model with its creep forces at one speed into a
:class:`~railmr_mj.model.second_order.SecondOrderSystem`: the vertical engine's linearisation
(``linearize.free_matrices``: ``mj_fullM`` and central differences of ``qfrc_smooth``, steps
1e-6 m or rad and 1e-3 m/s) with the callback installed, since a callback is part of every
``mj_forward``. It is the adapter by which :mod:`railmr_mj.analysis.stability` reads MuJoCo.
The creep forces are linear in the velocities (exact differences) and smooth in the positions
(truncation ~h²); the cancellation V − V·R/r0 inside ξx loses ~1e-16·r0/(λe·h) ≈ 1e-9.
"""

from __future__ import annotations

import contextlib
import math
from typing import Iterator, NamedTuple, Protocol, Sequence

import mujoco
import numpy as np

from railmr_mj.model.second_order import SecondOrderSystem
from railmr_mj.model.wheel_rail import WheelRailContact
from railmr_mj.sim.mujoco.contact_sites import WheelsetContact, add_contact_sites
from railmr_mj.sim.mujoco.linearize import free_matrices

__all__ = ["LEFT", "RIGHT", "WheelsetContact", "BoundContact", "WheelForces", "add_contact_sites",
           "bind", "wheel_forces", "apply_contact_forces", "TrackInput", "creep_forces",
           "rolling_system"]

LEFT, RIGHT = +1.0, -1.0  # s of the module docstring: the left wheel is at +b0

_SITE = int(mujoco.mjtObj.mjOBJ_SITE)


class BoundContact(NamedTuple):
    """A :class:`WheelsetContact` on a compiled model: its site and body ids."""

    contact: WheelRailContact
    sites: tuple[int, int]  # left, right
    body: int


class WheelForces(NamedTuple):
    """One wheel's creepages and forces at a state (world frame, SI).

    Attributes
    ----------
    xi_x, xi_y : float
        Longitudinal and lateral creepage (–).
    spin : float
        Spin creepage ϕ (1/m).
    force : tuple[float, float, float]
        Creep plus lateral normal force on the wheel at its contact point (N, world frame).
    moment : tuple[float, float, float]
        Spin moment (N·m, world frame).
    point : tuple[float, float, float]
        The contact point (m, world).
    """

    xi_x: float
    xi_y: float
    spin: float
    force: tuple[float, float, float]
    moment: tuple[float, float, float]
    point: tuple[float, float, float]


def bind(model: mujoco.MjModel, contacts: Sequence[WheelsetContact]) -> tuple[BoundContact, ...]:
    """The contacts with their site and body ids on ``model`` (KeyError for a missing site)."""
    out = []
    for c in contacts:
        sites = (model.site(c.left_site).id, model.site(c.right_site).id)
        bodies = {int(model.site_bodyid[s]) for s in sites}
        if len(bodies) != 1:
            raise ValueError(f"contact {c.name!r}: its two sites must be on one body")
        out.append(BoundContact(c.contact, sites, bodies.pop()))
    return tuple(out)


def wheel_forces(model: mujoco.MjModel, data: mujoco.MjData, bound: BoundContact, speed: float,
                 rails: tuple[float, float] = (0.0, 0.0)) -> tuple[WheelForces, WheelForces]:
    """The left and right wheel's creepages and forces at ``data``'s positions and velocities
    (after MuJoCo's position and velocity stages: ``site_xpos``, ``site_xmat``, ``cvel``).

    Parameters
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    bound : BoundContact
    speed : float
        Forward speed V (m/s, > 0).
    rails : tuple[float, float]
        Lateral displacement of the left and right rail from their design position (m, +y
        left): alignment and gauge irregularities; (0, 0) on a perfect track.
    """
    c = bound.contact
    lam, r0, b0 = c.conicity, c.rolling_radius, c.semi_gauge
    normal = c.lateral_gravitational_stiffness * b0 / (2.0 * lam)  # N per wheel
    vel = np.empty(6)
    frames = []
    for sid, side, rail in zip(bound.sites, (LEFT, RIGHT), rails):
        # Python floats: a wheel's arithmetic is ~60 scalar operations, which numpy's
        # per-call overhead would make several times slower inside the callback.
        mujoco.mj_objectVelocity(model, data, _SITE, sid, vel, 0)
        p = data.site_xpos[sid].tolist()
        frames.append((data.site_xmat[sid].tolist(), p, vel.tolist(), p[1] - (side * b0 + rail)))
    roll = lam * (frames[0][3] + frames[1][3]) / (2.0 * b0)
    out = []
    for (x, p, v, delta), side in zip(frames, (LEFT, RIGHT)):
        ex0, ex1, ex2 = x[0], x[3], x[6]  # site frame axes (columns of xmat) in the world
        ey0, ey1, ey2 = x[1], x[4], x[7]
        ez0, ez1, ez2 = x[2], x[5], x[8]
        roll_speed = speed * (r0 + side * lam * delta) / r0  # V·R/r0: the tread's speed
        w0, w1, w2 = v[3] + speed - roll_speed * ex0, v[4] - roll_speed * ex1, v[5] - roll_speed * ex2
        xi_x = (w0 * ex0 + w1 * ex1 + w2 * ex2) / speed
        xi_y = (w0 * ey0 + w1 * ey1 + w2 * ey2) / speed
        yaw_rate = v[0] * ez0 + v[1] * ez1 + v[2] * ez2
        spin = (yaw_rate - side * lam * speed / r0) / speed
        fx = -c.f11 * xi_x
        fy = -c.f22 * xi_y - c.f23 * spin + normal * (-side * lam - roll)
        mz = c.f23 * xi_y - c.f33 * spin
        out.append(WheelForces(xi_x, xi_y, spin,
                               (fx * ex0 + fy * ey0, fx * ex1 + fy * ey1, fx * ex2 + fy * ey2),
                               (mz * ez0, mz * ez1, mz * ez2), tuple(p)))
    return out[0], out[1]


def _yaw(data: mujoco.MjData, site: int) -> float:
    """The site frame's yaw about +z relative to the track (rad)."""
    x = data.site_xmat[site]
    return math.atan2(x[3], x[0])


def apply_contact_forces(model: mujoco.MjModel, data: mujoco.MjData,
                         contacts: Sequence[BoundContact], speed: float,
                         target: np.ndarray, rails: np.ndarray | None = None) -> list[float]:
    """Add every contact's wheel forces (:func:`wheel_forces`) to the generalised force
    ``target`` (nv,), each at its contact point (``mj_applyFT``), and the gravitational yaw
    moment k_gψ·ψ where it is given. ``rails`` (len(contacts), 2): each contact's left and
    right rail lateral displacement (m); None: a perfect track.

    Returns each contact's lateral force on its wheelset (N, world +y: both wheels' creep and
    normal forces), the ``creep_force`` of a full-vehicle run."""
    lateral = []
    for i, bound in enumerate(contacts):
        track = (0.0, 0.0) if rails is None else (float(rails[i, 0]), float(rails[i, 1]))
        fy = 0.0
        for wf, sid in zip(wheel_forces(model, data, bound, speed, track), bound.sites):
            mujoco.mj_applyFT(model, data, np.array(wf.force), np.array(wf.moment),
                              data.site_xpos[sid], bound.body, target)
            fy += wf.force[1]
        lateral.append(fy)
        k_psi = bound.contact.gravitational_yaw_stiffness
        if k_psi:
            x = data.site_xmat[bound.sites[0]]
            moment = k_psi * _yaw(data, bound.sites[0]) * np.array([x[2], x[5], x[8]])
            mujoco.mj_applyFT(model, data, np.zeros(3), moment, data.site_xpos[bound.sites[0]],
                              bound.body, target)
    return lateral


class TrackInput(Protocol):
    """Rails that move with time, read at every force evaluation: a time run's lateral track
    (:class:`railmr_mj.sim.mujoco.full_run.LateralTrack`)."""

    def rails(self, time: float) -> np.ndarray:
        """Each contact's (left, right) rail lateral displacement (m, +y left) at ``time`` (s),
        shape (contacts, 2)."""

    def record(self, time: float, lateral: list[float]) -> None:
        """The contacts' lateral forces (N) of the evaluation at ``time`` (s)."""


@contextlib.contextmanager
def creep_forces(model: mujoco.MjModel, contacts: Sequence[WheelsetContact], speed: float,
                 rails: np.ndarray | None = None,
                 track: TrackInput | None = None) -> Iterator[tuple[BoundContact, ...]]:
    """Within the block, MuJoCo adds the creep forces of ``contacts`` at forward speed
    ``speed`` (m/s) to ``model``'s passive forces: in ``mj_forward``, every RK4 stage of
    ``mj_step`` and ``mjd_transitionFD``.

    ``rails`` (len(contacts), 2), if given, is read at every evaluation: each contact's left
    and right rail lateral displacement (m, +y left). A stepping loop writes it in place
    before each step (the rails held over the step, as the vertical wheelset inputs are).
    ``track`` instead gives the rails at each evaluation's own time (``data.time``, which
    MuJoCo's RK4 sets to each stage's) and is told the forces it produced: a time run's
    lateral track, linear inside a step as the analytic engine's first-order hold.

    Installs a process-global passive callback and restores the one before it on exit; a
    different model is handed to that earlier callback (nested blocks for several models
    chain). Yields the bound contacts.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"forward speed must be > 0 m/s, got {speed!r}")
    bound = bind(model, contacts)
    if rails is not None and np.shape(rails) != (len(bound), 2):
        raise ValueError(f"rails must be ({len(bound)}, 2), one (left, right) row per contact, "
                         f"got {np.shape(rails)}")
    if rails is not None and track is not None:
        raise ValueError("give the rails as an array or as a track input, not both")
    address = model._address
    previous = mujoco.get_mjcb_passive()

    def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if m._address != address:
            if previous is not None:
                previous(m, d)
        elif track is None:
            apply_contact_forces(m, d, bound, speed, d.qfrc_passive, rails)
        else:
            t = d.time
            track.record(t, apply_contact_forces(m, d, bound, speed, d.qfrc_passive, track.rails(t)))

    mujoco.set_mjcb_passive(passive)
    try:
        yield bound
    finally:
        mujoco.set_mjcb_passive(previous)


def rolling_system(model: mujoco.MjModel, contacts: Sequence[WheelsetContact], speed: float,
                   dofs: tuple[str, ...] = (), labels: tuple[str, ...] = (),
                   held: tuple[str, ...] = ()) -> SecondOrderSystem:
    """M q̈ + C q̇ + K q = 0 of ``model`` with its creep forces at ``speed`` (m/s), about qpos0
    at rest: the vertical engine's own linearisation
    (:func:`railmr_mj.sim.mujoco.linearize.free_matrices`: ``mj_fullM`` and central
    differences of ``qfrc_smooth``) run with the creep callback installed.

    Parameters
    ----------
    dofs, labels : tuple[str, ...]
        Names of the coordinates in MuJoCo's DOF order; empty: the joint names.
    held : tuple[str, ...]
        Joints held at rest and left out (a full vehicle's driven wheelset joints).
    """
    with creep_forces(model, contacts, speed):
        mass, damping, stiffness = free_matrices(model, held)
    held_dofs = {int(model.jnt_dofadr[model.joint(n).id]) for n in held}
    names = dofs or tuple(model.joint(int(model.dof_jntid[i])).name for i in range(model.nv)
                          if i not in held_dofs)
    return SecondOrderSystem(mass, damping, stiffness, names, labels)
