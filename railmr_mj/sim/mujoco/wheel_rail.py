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
RK4 step. :func:`wheel_forces` and :func:`apply_contact_forces` are the reference, in Python
(≈ 70 µs per wheelset and evaluation); the callback itself makes one compiled call per
evaluation, :func:`contact_kernel`, the same operations in the same order on the numpy views
of ``data``'s arrays, with ``mj_objectVelocity`` and ``mj_applyFT`` written out in MuJoCo's
own arithmetic, so its forces are the reference's bit for bit
(``tests/test_full_vehicle_speed.py``): ≈ 5 µs per evaluation for all four wheelsets, most of
it the Python call into the callback and numba's dispatch (docs/performance.md, "Full vehicle").
No raw pointer is involved: the public bindings give the arrays.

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
from numba import njit

from railmr_mj.model.second_order import SecondOrderSystem
from railmr_mj.model.wheel_rail import WheelRailContact
from railmr_mj.sim.mujoco.contact_sites import WheelsetContact, add_contact_sites
from railmr_mj.sim.mujoco.linearize import free_matrices

__all__ = ["LEFT", "RIGHT", "WheelsetContact", "BoundContact", "WheelForces", "add_contact_sites",
           "bind", "wheel_forces", "apply_contact_forces", "TrackInput", "creep_forces",
           "rolling_system", "CompiledContacts", "compile_contacts", "contact_kernel"]

LEFT, RIGHT = +1.0, -1.0  # s of the module docstring: the left wheel is at +b0

_SITE = int(mujoco.mjtObj.mjOBJ_SITE)
MAX_RATE = float(mujoco.mjMAXVAL)  # N/s: the largest ctrl MuJoCo takes without resetting them all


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


class CompiledContacts(NamedTuple):
    """The bound contacts as two arrays for :func:`contact_kernel` (:func:`compile_contacts`;
    few arguments, since numba's dispatcher costs about as much per argument as a contact).

    Attributes
    ----------
    coef : np.ndarray
        (c, 9) per contact: λe, r0, b0, N (per wheel), f11, f22, f23, f33, k_gψ (SI).
    ints : np.ndarray
        (c, 5 + nv) per contact: the left and right contact sites, the wheelset body, its
        ``body_rootid`` (the ``subtree_com`` of its Jacobian and velocities), the length L of
        its DOF chain, then the chain, the DOFs moving the body in ``mj_jac``'s order (last DOF
        to the root; L entries used).
    """

    coef: np.ndarray
    ints: np.ndarray


def compile_contacts(model: mujoco.MjModel, bound: Sequence[BoundContact]) -> CompiledContacts:
    """:class:`CompiledContacts` of ``bound`` on ``model``: each body's DOF chain as ``mj_jac``
    walks it (the first ancestor with DOFs, its last DOF, then ``dof_parentid``)."""
    coef = np.zeros((len(bound), 9))
    ints = np.full((len(bound), 5 + model.nv), -1, dtype=np.int64)
    for i, b in enumerate(bound):
        c = b.contact
        normal = c.lateral_gravitational_stiffness * c.semi_gauge / (2.0 * c.conicity)
        coef[i] = (c.conicity, c.rolling_radius, c.semi_gauge, normal, c.f11, c.f22, c.f23, c.f33,
                   c.gravitational_yaw_stiffness)
        body = b.body
        while body and not model.body_dofnum[body]:
            body = int(model.body_parentid[body])
        dof = int(model.body_dofadr[body] + model.body_dofnum[body] - 1) if body else -1
        chain = []
        while dof >= 0:
            chain.append(dof)
            dof = int(model.dof_parentid[dof])
        ints[i, :5] = (b.sites[0], b.sites[1], b.body, model.body_rootid[b.body], len(chain))
        ints[i, 5:5 + len(chain)] = chain
    return CompiledContacts(coef, ints)


@njit(cache=True)
def _apply_ft(target, cdof, point, com, ints, i, f0, f1, f2, t0, t1, t2):  # pragma: no cover
    """``mj_applyFT`` of the force (f0, f1, f2) and torque (t0, t1, t2) at ``point`` (a
    3-tuple) on contact ``i``'s body, whose subtree centre of mass is ``com`` (a 3-tuple) and
    whose DOF chain is ``ints[i, 5:5 + ints[i, 4]]``: MuJoCo's own arithmetic (``mj_jac``:
    jacp = cdof_lin + cdof_ang × (p − com), jacr = cdof_ang; ``mju_mulMatTVec`` from zero,
    skipping zero components; the force's then the torque's part added to the target), so the
    sums are MuJoCo's bit for bit. The DOFs off the chain get MuJoCo's zeros, which change
    nothing."""
    o0, o1, o2 = point[0] - com[0], point[1] - com[1], point[2] - com[2]
    for c in range(ints[i, 4]):
        j = ints[i, 5 + c]
        a0, a1, a2 = cdof[j, 0], cdof[j, 1], cdof[j, 2]
        q = 0.0
        if f0 != 0.0:
            q += (cdof[j, 3] + (a1 * o2 - a2 * o1)) * f0
        if f1 != 0.0:
            q += (cdof[j, 4] + (a2 * o0 - a0 * o2)) * f1
        if f2 != 0.0:
            q += (cdof[j, 5] + (a0 * o1 - a1 * o0)) * f2
        target[j] += q
        r = 0.0
        if t0 != 0.0:
            r += a0 * t0
        if t1 != 0.0:
            r += a1 * t1
        if t2 != 0.0:
            r += a2 * t2
        target[j] += r


@njit(cache=True)
def _site_motion(site_xpos, cvel, com, body, site, side, b0, rail):  # pragma: no cover
    """A contact site's angular and linear velocity (ω0, ω1, ω2, v0, v1, v2: ``mj_objectVelocity``
    in the world orientation, ``mju_transformSpatial`` of its body's ``cvel`` from the subtree
    centre of mass ``com``) and its lateral offset Δ from its rail at ``rail`` (m)."""
    p0, p1, p2 = site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2]
    d0, d1, d2 = p0 - com[0], p1 - com[1], p2 - com[2]
    v0, v1, v2 = cvel[body, 0], cvel[body, 1], cvel[body, 2]
    return (v0, v1, v2, cvel[body, 3] - (d1 * v2 - d2 * v1), cvel[body, 4] - (d2 * v0 - d0 * v2),
            cvel[body, 5] - (d0 * v1 - d1 * v0), p1 - (side * b0 + rail))


@njit(cache=True)
def contact_kernel(time, speed, target, site_xpos, site_xmat, cvel, subtree_com, cdof, coef, ints,
                   y, slope, dt, record, yaw, ctrl, act, actuator_velocity):  # pragma: no cover
    """Every contact's wheel forces (:func:`wheel_forces`, the same operations in the same
    order) added to ``target`` as :func:`apply_contact_forces` adds them, in one compiled call
    (``coef``, ``ints``: :class:`CompiledContacts`).

    The rails at ``time`` (s): ``y`` (K, c, 2) samples every ``dt`` (s), linear between them
    with ``slope`` (K − 1, c, 2), as ``full_run.LateralTrack.rails``; K = 1: ``y[0]`` held.
    ``record`` (K, c): each contact's lateral force at the evaluations on the sample times (as
    ``LateralTrack.record``; no rows: none kept). ``yaw`` (a, 4): actuator id, act address, k,
    c of the yaw dampers whose ḟ = k·δ̇ − (k/c)·f goes into ``ctrl`` (integrator dynamics,
    ``lateral_full.rolling``); no rows: none.

    Scalars and indices throughout, no array views (rows of ``site_xpos`` …) and no
    temporary array: each view costs numba two reference counts, which were a third of the
    call (docs/performance.md, "Full vehicle")."""
    last = y.shape[0] - 1
    s = time / dt
    k = 0 if last == 0 else min(max(int(s), 0), last - 1)
    hit = int(math.floor(s + 0.5))
    keep = record.shape[0] > 0 and abs(s - hit) < 0.25 and 0 <= hit <= last
    for i in range(coef.shape[0]):
        lam, r0, b0, normal = coef[i, 0], coef[i, 1], coef[i, 2], coef[i, 3]
        f11, f22, f23, f33 = coef[i, 4], coef[i, 5], coef[i, 6], coef[i, 7]
        body, root = ints[i, 2], ints[i, 3]
        com = (subtree_com[root, 0], subtree_com[root, 1], subtree_com[root, 2])
        rail_l = y[0, i, 0] if last == 0 else y[k, i, 0] + (s - k) * slope[k, i, 0]
        rail_r = y[0, i, 1] if last == 0 else y[k, i, 1] + (s - k) * slope[k, i, 1]
        left = _site_motion(site_xpos, cvel, com, body, ints[i, 0], 1.0, b0, rail_l)
        right = _site_motion(site_xpos, cvel, com, body, ints[i, 1], -1.0, b0, rail_r)
        roll = lam * (left[6] + right[6]) / (2.0 * b0)
        fy_total = 0.0
        for w in range(2):
            side = 1.0 if w == 0 else -1.0
            v = left if w == 0 else right
            site = ints[i, w]
            ex0, ex1, ex2 = site_xmat[site, 0], site_xmat[site, 3], site_xmat[site, 6]
            ey0, ey1, ey2 = site_xmat[site, 1], site_xmat[site, 4], site_xmat[site, 7]
            ez0, ez1, ez2 = site_xmat[site, 2], site_xmat[site, 5], site_xmat[site, 8]
            delta = v[6]
            roll_speed = speed * (r0 + side * lam * delta) / r0
            w0 = v[3] + speed - roll_speed * ex0
            w1 = v[4] - roll_speed * ex1
            w2 = v[5] - roll_speed * ex2
            xi_x = (w0 * ex0 + w1 * ex1 + w2 * ex2) / speed
            xi_y = (w0 * ey0 + w1 * ey1 + w2 * ey2) / speed
            yaw_rate = v[0] * ez0 + v[1] * ez1 + v[2] * ez2
            spin = (yaw_rate - side * lam * speed / r0) / speed
            fx = -f11 * xi_x
            fy = -f22 * xi_y - f23 * spin + normal * (-side * lam - roll)
            mz = f23 * xi_y - f33 * spin
            g1 = fx * ex1 + fy * ey1
            point = (site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2])
            _apply_ft(target, cdof, point, com, ints, i, fx * ex0 + fy * ey0, g1,
                      fx * ex2 + fy * ey2, mz * ez0, mz * ez1, mz * ez2)
            fy_total += g1
        if keep:
            record[hit, i] = fy_total
        k_psi = coef[i, 8]
        if k_psi:
            site = ints[i, 0]
            x0, x2, x3 = site_xmat[site, 0], site_xmat[site, 2], site_xmat[site, 3]
            x5, x8 = site_xmat[site, 5], site_xmat[site, 8]
            yaw_angle = math.atan2(x3, x0)
            point = (site_xpos[site, 0], site_xpos[site, 1], site_xpos[site, 2])
            _apply_ft(target, cdof, point, com, ints, i, 0.0, 0.0, 0.0,
                      k_psi * yaw_angle * x2, k_psi * yaw_angle * x5, k_psi * yaw_angle * x8)
    for j in range(yaw.shape[0]):
        a, kk, cc = int(yaw[j, 0]), yaw[j, 2], yaw[j, 3]
        rate = kk * actuator_velocity[a] - (kk / cc) * act[int(yaw[j, 1])]
        # MuJoCo zeroes every ctrl at a non-finite or huge one (mjWARN_BADCTRL), which ḟ as user
        # dynamics never met: a diverging run must still end at its state's check (naming the
        # coordinate), so such a ḟ (beyond 1e10 N/s: no run that is not diverging) is bounded.
        ctrl[a] = 0.0 if rate != rate else min(max(rate, -MAX_RATE), MAX_RATE)


_NO_RECORD = np.zeros((0, 0))
_NO_YAW = np.zeros((0, 4))


def _sampled(track: object) -> bool:
    """A track whose rails are samples (``full_run.LateralTrack``'s ``y``, ``slope``, ``dt``,
    ``creep``): read inside :func:`contact_kernel`, not called."""
    return all(isinstance(getattr(track, a, None), np.ndarray) for a in ("y", "slope", "creep"))


@contextlib.contextmanager
def creep_forces(model: mujoco.MjModel, contacts: Sequence[WheelsetContact], speed: float,
                 rails: np.ndarray | None = None,
                 track: TrackInput | None = None,
                 yaw: np.ndarray | None = None) -> Iterator[tuple[BoundContact, ...]]:
    """Within the block, MuJoCo adds the creep forces of ``contacts`` at forward speed
    ``speed`` (m/s) to ``model``'s passive forces: in ``mj_forward``, every RK4 stage of
    ``mj_step`` and ``mjd_transitionFD``.

    ``rails`` (len(contacts), 2), if given, is read at every evaluation: each contact's left
    and right rail lateral displacement (m, +y left). A stepping loop writes it in place
    before each step (the rails held over the step, as the vertical wheelset inputs are).
    ``track`` instead gives the rails at each evaluation's own time (``data.time``, which
    MuJoCo's RK4 sets to each stage's) and is told the forces it produced: a time run's
    lateral track, linear inside a step as the analytic engine's first-order hold.
    ``yaw`` (a, 4): actuator id, act address, k, c of actuators with integrator dynamics
    whose ``ctrl`` the callback sets to k·δ̇ − (k/c)·f (``lateral_full.rolling``).

    The forces are computed by one compiled call per evaluation (:func:`contact_kernel`: the
    arithmetic of :func:`apply_contact_forces`, MuJoCo's ``mj_objectVelocity`` and
    ``mj_applyFT`` included) on the numpy views of ``data``'s arrays; a ``track`` other than
    ``full_run.LateralTrack``'s sampled rails goes through :func:`apply_contact_forces`.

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
    previous = mujoco.get_mjcb_passive()
    cc = compile_contacts(model, bound)
    yaw_rows = _NO_YAW if yaw is None else np.ascontiguousarray(yaw, dtype=float)
    if track is not None and _sampled(track):
        inputs = (track.y, track.slope, float(track.dt), track.creep)
    elif track is None and isinstance(rails, np.ndarray) and rails.dtype == np.float64 \
            and rails.flags.c_contiguous:
        inputs = (rails[None], rails[None], 1.0, _NO_RECORD)  # a view: in-place writes are seen
    elif track is None and rails is None:
        zero = np.zeros((1, len(bound), 2))
        inputs = (zero, zero, 1.0, _NO_RECORD)
    else:
        inputs = None  # the reference path, in Python
    if inputs is None and yaw is not None:
        raise ValueError("yaw dampers through ctrl need rails the compiled callback reads")
    # The arrays of the data the callback last saw (the engine's one data for a whole run):
    # the callback passes them on as one prepared tuple, its only work per evaluation.
    bound_data: list = [None, ()]

    def rebind(d: mujoco.MjData) -> tuple:
        bound_data[0] = d
        bound_data[1] = (speed, d.qfrc_passive, d.site_xpos, d.site_xmat, d.cvel, d.subtree_com,
                         d.cdof, cc.coef, cc.ints) + inputs + (yaw_rows, d.ctrl, d.act, d.actuator_velocity)
        return bound_data[1]

    def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if m is not model:
            if previous is not None:
                previous(m, d)
        elif inputs is not None:
            contact_kernel(d.time, *(bound_data[1] if d is bound_data[0] else rebind(d)))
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
