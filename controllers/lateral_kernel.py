"""The lateral laws' one compiled step: their spec, their state and :func:`lateral_step`.

The laws are stated in ``controllers/lateral_laws.py`` (docs/lateral.md, "Semiactive lateral
suspension"); this file is their only implementation. A law is a :class:`LateralSpec` (its
constants, a ``kind`` picking the family) and a :class:`LateralState` (the arrays it updates in
place). :func:`lateral_step` is its step: the engine calls it inside its compiled loop
(``railmr_mj/sim/engines/analytic_lateral.py``, ``law_segment``) and the Python law objects of
``lateral_laws.py`` call it through :func:`call_lateral`, so a law is never written twice. Every
law family has the one spec type (a family's unused arrays are empty), so the engine's loop
compiles once for all of them.

Per step, on the measured accelerations y (s,) of the car body's and bogies' coordinates (m/s²,
rad/s²), the plant's inputs u (4 + m,) (N: the vertical dampers' forces, then the m lateral
devices'), the lateral devices' forces f (m,) (N) and the engine's true state x (N,):

* ``VELOCITY``: band-limited velocities r from y (:func:`controllers.velocity_estimate.integrate`),
  f_d = −c_sky·(car·r) (``SKYHOOK``), −c_ground·(bogie·r) (``GROUNDHOOK``) or
  modal·[−c_sway·ṙ_sway, −c_yaw·ṙ_yaw] (``MODAL``), then the voltages of
  :func:`controllers.velocity_kernel.voltages` at the devices' rates (car + bogie)·r;
* ``IDEAL``: f_d = −K·x, the command the force itself (N);
* ``CLIPPED``: f_d = −K·x̂, Vmax where (f_d − f)·f > 0 else 0 V, then x̂ ← Φe·x̂ + Γe·[u; y];
* ``FIXED_VOLTAGE``: nothing (the command stays the voltage the state was reset to).

Each is the arithmetic, in its order, of the Python laws it replaced (numpy's products, their
operands in the same memory order), so the numbers are the same bit for bit
(``tests/test_lateral_kernel.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from controllers.velocity_estimate import IntegratorSpec, integrate
from controllers.velocity_kernel import VoltageLaw, voltages

__all__ = ["VELOCITY", "IDEAL", "CLIPPED", "FIXED_VOLTAGE", "SKYHOOK", "GROUNDHOOK", "MODAL",
           "LateralVelocitySpec", "LateralSpec", "LateralState", "lateral_spec", "lateral_state",
           "reset_state", "measures", "lateral_step", "call_lateral"]

VELOCITY, IDEAL, CLIPPED, FIXED_VOLTAGE = 0, 1, 2, 3  # LateralSpec.kind
SKYHOOK, GROUNDHOOK, MODAL = 0, 1, 2  # LateralVelocitySpec.force


class LateralVelocitySpec(NamedTuple):
    """A realizable velocity law: ``integrator`` on the s measured channels; ``force`` (SKYHOOK,
    GROUNDHOOK, MODAL); ``car``, ``bogie`` (m, s): the car-body and bogie velocities along each
    device's line from the channels' rates (m/s per m/s, rad/s); ``rate`` = car + bogie (δ̇);
    ``modal`` (m, 2) the least-norm split of a car-body force and moment; ``sway``, ``yaw`` the
    channels of ẏ_c, ψ̇_c; gains ``c_sky``, ``c_ground`` (N·s/m), ``c_sway`` (N·s/m), ``c_yaw``
    (N·m·s/rad); ``voltage`` the voltage rule."""

    integrator: IntegratorSpec
    force: int
    car: np.ndarray
    bogie: np.ndarray
    rate: np.ndarray
    modal: np.ndarray
    sway: int
    yaw: int
    c_sky: float
    c_ground: float
    c_sway: float
    c_yaw: float
    voltage: VoltageLaw


class LateralSpec(NamedTuple):
    """A lateral law (module docstring): ``kind``; ``velocity`` (VELOCITY); ``gain`` K (m × N) of
    the LQR (IDEAL, CLIPPED); ``phi`` Φe (N × N) and ``gamma`` Γe (N × (4 + m + s)) of the Kalman
    predictor (CLIPPED); ``vmax`` (V) of the clipped rule; ``fixed`` the command (V) of
    FIXED_VOLTAGE."""

    kind: int
    velocity: LateralVelocitySpec
    gain: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    vmax: float
    fixed: float


class LateralState(NamedTuple):
    """``integrator`` (2, s): the velocity filter's state; ``xhat`` (N,): the Kalman estimate;
    ``fd`` (m,): the desired forces (N) and ``cmd`` (m,): the commands (V, or N for IDEAL) of the
    last step."""

    integrator: np.ndarray
    xhat: np.ndarray
    fd: np.ndarray
    cmd: np.ndarray


def _c(a) -> np.ndarray:
    """A C-ordered float array (the arrays the Python laws multiplied were C-ordered: the same
    BLAS calls; and one array layout, so the loop compiles once)."""
    return np.ascontiguousarray(a, dtype=float)


_EMPTY_INTEGRATOR = IntegratorSpec(np.zeros((2, 2)), np.zeros(2))


def _no_velocity(m: int) -> LateralVelocitySpec:
    z = np.zeros((m, 0))
    return LateralVelocitySpec(_EMPTY_INTEGRATOR, SKYHOOK, z, z, z, np.zeros((m, 2)), 0, 0, 0.0, 0.0,
                               0.0, 0.0, VoltageLaw(False, 0.0, 0.0, 0.0, 0.0))


def lateral_spec(kind: int, m: int, velocity: LateralVelocitySpec | None = None,
                 gain: np.ndarray | None = None, phi: np.ndarray | None = None,
                 gamma: np.ndarray | None = None, vmax: float = 0.0,
                 fixed: float = 0.0) -> LateralSpec:
    """The :class:`LateralSpec` of a law on ``m`` devices; what its kind does not use is empty."""
    vel = _no_velocity(m) if velocity is None else velocity._replace(
        integrator=IntegratorSpec(_c(velocity.integrator.ad), _c(velocity.integrator.bd)),
        car=_c(velocity.car), bogie=_c(velocity.bogie), rate=_c(velocity.rate),
        modal=_c(velocity.modal))
    empty = np.zeros((0, 0))
    return LateralSpec(int(kind), vel, empty if gain is None else _c(gain),
                       empty if phi is None else _c(phi), empty if gamma is None else _c(gamma),
                       float(vmax), float(fixed))


def lateral_state(spec: LateralSpec, m: int) -> LateralState:
    """A state for ``spec`` on ``m`` devices, reset (:func:`reset_state`)."""
    st = LateralState(np.zeros((2, spec.velocity.car.shape[1])), np.zeros(spec.phi.shape[0]),
                      np.zeros(m), np.zeros(m))
    reset_state(spec, st)
    return st


def reset_state(spec: LateralSpec, st: LateralState) -> None:
    """The law at rest before a run: filter and estimate zero, fd 0 N, the command 0 (FIXED_VOLTAGE:
    its voltage)."""
    st.integrator[:] = 0.0
    st.xhat[:] = 0.0
    st.fd[:] = 0.0
    st.cmd[:] = spec.fixed if spec.kind == FIXED_VOLTAGE else 0.0


@njit(cache=True)
def measures(spec):  # pragma: no cover - compiled
    """Whether the law reads the measured accelerations y (the caller then computes them)."""
    return spec.kind == VELOCITY or spec.kind == CLIPPED


@njit(cache=True)
def _velocity_force(vs, r):  # pragma: no cover - compiled
    """f_d (N, (m,)) of the velocity law ``vs`` from the channels' rates r."""
    if vs.force == SKYHOOK:
        return -vs.c_sky * (vs.car @ r)
    if vs.force == GROUNDHOOK:
        return -vs.c_ground * (vs.bogie @ r)
    modal = np.empty(2)
    modal[0] = -vs.c_sway * r[vs.sway]
    modal[1] = -vs.c_yaw * r[vs.yaw]
    return vs.modal @ modal


@njit(cache=True)
def lateral_step(spec, st, y, u, f, x):  # pragma: no cover - compiled
    """One control step of the law ``spec`` (module docstring): ``st.fd`` and ``st.cmd`` written,
    the filter or estimate in ``st`` advanced."""
    if spec.kind == VELOCITY:
        vs = spec.velocity
        r = integrate(vs.integrator, st.integrator, y)
        st.fd[:] = _velocity_force(vs, r)
        voltages(vs.voltage, st.fd, vs.rate @ r, st.cmd)
    elif spec.kind == IDEAL:
        st.fd[:] = -(spec.gain @ x)
        st.cmd[:] = st.fd
    elif spec.kind == CLIPPED:
        st.fd[:] = -(spec.gain @ st.xhat)
        for i in range(f.size):
            st.cmd[i] = spec.vmax if (st.fd[i] - f[i]) * f[i] > 0.0 else 0.0
        st.xhat[:] = spec.phi @ st.xhat + spec.gamma @ np.concatenate((u, y))


@njit(cache=True)
def call_lateral(spec, st, y, u, f, x):  # pragma: no cover - compiled
    """:func:`lateral_step` from Python (a law object's ``step``); returns a copy of the command."""
    lateral_step(spec, st, y, u, f, x)
    return st.cmd.copy()
