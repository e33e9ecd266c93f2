"""The velocity-feedback laws (skyhook, groundhook, hybrid, modal skyhook) as one compiled step.

The same operations, in the same order, as :meth:`controllers.velocity_law.VelocityLaw.step`:
band-limited integration of the nine measured accelerations; f_d = a_car·(car velocities) +
a_truck·(truck velocities) at the four dampers (either term may be absent), or the least-squares
split of modal forces g·(ż_c, φ̇_c, θ̇_c) among them (LAPACK gelsd, as numpy's ``lstsq``); then the
on–off or continuous voltage law; so the voltages are bit for bit those of the Python path
(``tests/test_compiled_law.py``). A law offers it through ``VelocityLaw.compiled_law`` when its
``terms`` describe its ``desired``; the engines run it where ``ControlPort.compiled_law`` allows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["CompiledVelocityLaw", "DesiredTerms", "velocity_step", "N_FIELDS"]


class DesiredTerms(NamedTuple):
    """What a law's ``desired`` computes, for its compiled form: f_d = a_car·(car velocities) +
    a_truck·(truck velocities) (N·s/m; None: no such term), or with ``modal_gain`` (3,) (N·s/m,
    N·m·s/rad) the least-squares damper forces of the modal forces modal_gain·q̇[:3]."""

    a_car: float | None = None
    a_truck: float | None = None
    modal_gain: np.ndarray | None = None


class CompiledVelocityLaw(NamedTuple):
    """A velocity-feedback law: the integrator's ZOH matrices ``ad`` (2, 2) and ``bd`` (2,); the
    kinematics ``car``, ``truck`` (4, 9) (car-body and truck velocity above / below each damper
    from q̇); the desired-force coefficients ``a_car``, ``a_truck`` (N·s/m) with ``use_car``,
    ``use_truck`` (a term left out is not computed, as in the Python law); the voltage law:
    ``continuous``, ``rate_floor`` (m/s), ``vmax`` (V), the damper's ``c1a`` (N·s/m) and ``c1b``
    (N·s/(m·V)); with ``use_modal`` instead f_d = lstsq(``car_modal`` (3, 4), ``modal_gain`` (3,)
    · q̇[:3], ``rcond``), numpy's default rcond."""

    ad: np.ndarray
    bd: np.ndarray
    car: np.ndarray
    truck: np.ndarray
    a_car: float
    a_truck: float
    use_car: bool
    use_truck: bool
    continuous: bool
    rate_floor: float
    vmax: float
    c1a: float
    c1b: float
    use_modal: bool
    modal_gain: np.ndarray
    car_modal: np.ndarray
    rcond: float

    def start_state(self) -> tuple:
        """A fresh law state in the engines' layout (x, unused, unused, fd, v): the integrator
        state x (2, 9) at rest, fd and v (4,) zero."""
        return np.zeros((2, 9)), np.zeros(0), np.zeros(1, dtype=np.bool_), np.zeros(4), np.zeros(4)

    def as_kernel(self) -> tuple:
        """The law as :func:`velocity_step` takes it (plain scalars)."""
        return (self.ad, self.bd, self.car, self.truck, float(self.a_car), float(self.a_truck),
                bool(self.use_car), bool(self.use_truck), bool(self.continuous),
                float(self.rate_floor), float(self.vmax), float(self.c1a), float(self.c1b),
                bool(self.use_modal), self.modal_gain, self.car_modal, float(self.rcond))


N_FIELDS = len(CompiledVelocityLaw._fields)  # the kernel tuple's length: how law_kernel tells it apart


@njit(cache=True)
def velocity_step(law, x, y, fd, v):  # pragma: no cover - compiled
    """One control step on the measured accelerations y (9); updates the integrator state x
    (2, 9) and writes the desired forces fd (N) and voltages v (V)."""
    ad, bd, car, truck, a_car, a_truck, use_car, use_truck, continuous, floor, vmax, c1a, c1b = law[:13]
    use_modal, modal_gain, car_modal, rcond = law[13:]
    x[:, :] = ad @ x + np.outer(bd, y)
    qd = x[1].copy()
    cv = car @ qd
    tv = truck @ qd
    if use_modal:
        f = np.linalg.lstsq(car_modal, modal_gain * qd[:3], rcond)[0]
    elif use_car and use_truck:
        f = a_car * cv + a_truck * tv
    elif use_car:
        f = a_car * cv
    else:
        f = a_truck * tv
    fd[:] = f
    rate = cv - tv
    for i in range(4):
        feasible = f[i] * rate[i] < 0.0 and abs(rate[i]) > floor
        if not feasible:
            v[i] = 0.0
        elif not continuous:
            v[i] = vmax
        else:
            c_needed = abs(f[i]) / max(abs(rate[i]), floor)
            u = (c_needed - c1a) / c1b if c1b > 0 else np.inf
            v[i] = min(max(u, 0.0), vmax)
