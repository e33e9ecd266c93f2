"""The shared block of the velocity-feedback semiactive laws (skyhook, groundhook, hybrid, modal).

Each law turns velocities into a desired force f_d on the car body (N, positive up) at each
damper; this block estimates the velocities from the measured accelerations
(:mod:`controllers.velocity_estimate`) and turns f_d into voltages (V) the way a semiactive
damper can follow it. With δ̇ the deflection rate (car side − truck side), a damper resists δ̇,
so f_d is feasible only when f_d·δ̇ < 0:

* **on–off** (``continuous = False``): Vmax where f_d·δ̇ < 0, else 0 V (Karnopp's two-state law);
* **continuous**: where f_d·δ̇ < 0, the voltage whose low-rate damping c1a + c1b·v gives |f_d|
  at |δ̇|, clipped to [0, Vmax]; else 0 V. The series dashpot c1 governs the Spencer damper at
  the deflection rates of a ride (docs/model.md §3), so this is the damper's own inverse there.

Where |δ̇| ≤ ``rate_floor`` its sign is noise: 0 V.
"""

from __future__ import annotations

import numpy as np

from railmr_mj.model.params import Params

from .base import runs_methods_of
from .velocity_estimate import BandLimitedIntegrator, DamperKinematics
from .velocity_kernel import CompiledVelocityLaw, DesiredTerms

__all__ = ["VelocityLaw", "DesiredTerms"]


def _as_blas(a: np.ndarray) -> np.ndarray:
    """``a`` in its own memory order where it has one: numba's matrix products then make the
    BLAS call numpy makes, so the compiled law rounds as the Python one (a C copy of a Fortran
    array would be summed in another order)."""
    return a if a.flags.c_contiguous or a.flags.f_contiguous else np.ascontiguousarray(a)


class VelocityLaw:
    """Base of a velocity-feedback law; subclasses define :meth:`desired` (and ``continuous``).

    Parameters
    ----------
    params : Params
        Gains from ``params.semiactive_laws``, Vmax from ``damper_controller``, the damper's c1
        from ``mr_damper``, the geometry from ``vehicle``.
    dt : float
        Control step (s).
    """

    continuous = False

    def __init__(self, params: Params, dt: float = 1e-3) -> None:
        self.dt = float(dt)
        self.params = params
        self.gains = params.semiactive_laws
        self.kin = DamperKinematics(params)
        self._vel = BandLimitedIntegrator(self.gains.velocity_corner, self.dt)
        self._vmax = float(params.damper_controller.vmax)
        self._c1a, self._c1b = params.mr_damper.c1a, params.mr_damper.c1b
        self.reset()

    def reset(self) -> None:
        self._vel.reset()
        self._fd = np.zeros(4)

    def desired(self, qd: np.ndarray) -> np.ndarray:
        """f_d (N, (4,)) from the estimated coordinate rates q̇ (9,)."""
        raise NotImplementedError

    def terms(self) -> DesiredTerms | None:
        """What ``desired`` computes, in its order of operations (:class:`DesiredTerms`), or None
        for a law of another form (it then has no compiled law)."""
        return None

    def compiled_law(self) -> CompiledVelocityLaw | None:
        """This law for the engines' compiled loops (``controllers/velocity_kernel.py``), or None
        where it is not exactly that: ``terms`` not given by the class that defines ``desired``
        (or either set on the instance), a ``step``, ``voltages`` or ``reset`` of its own, or
        other kinematics or integrator classes."""
        owner = next(c for c in type(self).__mro__ if "desired" in vars(c))
        exact = (runs_methods_of(self, owner, ("desired", "terms"))
                 and runs_methods_of(self, VelocityLaw, ("step", "voltages", "reset"))
                 and type(self._vel) is BandLimitedIntegrator and type(self.kin) is DamperKinematics)
        terms = self.terms() if exact else None
        if terms is None:
            return None
        a_car, a_truck, modal = terms
        car_modal = _as_blas(self.kin.car_modal)
        return CompiledVelocityLaw(
            *(_as_blas(a) for a in (self._vel._ad, self._vel._bd, self.kin.car, self.kin.truck)),
            0.0 if a_car is None else a_car, 0.0 if a_truck is None else a_truck,
            a_car is not None, a_truck is not None, bool(self.continuous), float(self.gains.rate_floor),
            self._vmax, float(self._c1a), float(self._c1b), modal is not None,
            np.zeros(3) if modal is None else np.ascontiguousarray(modal, dtype=float), car_modal,
            np.finfo(float).eps * max(car_modal.shape))  # numpy's lstsq rcond=None

    def load_compiled_state(self, x: np.ndarray, unused: np.ndarray, started: bool, fd: np.ndarray) -> None:
        """Take the state a compiled run of :meth:`compiled_law` ended in (integrator state x
        (2, 9), desired forces fd (N)), as after Python steps."""
        self._vel._x = np.array(x, dtype=float)
        self._fd = np.array(fd, dtype=float)

    def voltages(self, fd: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """Command voltages (V) for desired forces ``fd`` (N) at deflection rates ``rate`` (m/s)."""
        feasible = (fd * rate < 0) & (np.abs(rate) > self.gains.rate_floor)
        if not self.continuous:
            return np.where(feasible, self._vmax, 0.0)
        c_needed = np.abs(fd) / np.maximum(np.abs(rate), self.gains.rate_floor)
        v = np.clip((c_needed - self._c1a) / self._c1b if self._c1b > 0 else np.inf, 0.0, self._vmax)
        return np.where(feasible, v, 0.0)

    def step(self, t: float, accelerations: np.ndarray, forces: np.ndarray) -> np.ndarray:
        qd = self._vel.step(accelerations)
        self._fd = self.desired(qd)
        rate = self.kin.car_velocity(qd) - self.kin.truck_velocity(qd)
        return self.voltages(self._fd, rate)

    @property
    def desired_force(self) -> np.ndarray:
        return self._fd.copy()
