"""Ride-comfort LQG: the paper's structure, with the cost on what Table 3 measures.

The paper's LQR weights car-body *displacements* (Q = 8e8 on zc, φc, θc) and two truck rates.
Ride comfort is judged on *accelerations* (Table 3: car-body z̈c and the four passenger points),
so this variant weights exactly those (output weighting, Anderson & Moore §3.4):

    J = E[ y_cᵀ y_c + ρ·u_dᵀ u_d ],   y_c = [z̈c, z̈fr, z̈fl, z̈rr, z̈rl] = C_c x + D_c u_d

which, with y_c depending on u_d directly, is an LQR with cross term:

    Q = C_cᵀ C_c,  N = C_cᵀ D_c,  R = D_cᵀ D_c + ρ I,  K = R⁻¹ (Bᵀ S + Nᵀ),
    Aᵀ S + S A − (S B + N) R⁻¹ (Bᵀ S + Nᵀ) + Q = 0.

Estimator: the correlated-noise Kalman filter (``noise_correlation="include"``: the rail input
reaches the measured truck accelerations directly through H w) with the first-order hold — the
estimator of the registry's ``semiactive-kf``. Inputs are those of every controller: the nine
measured accelerations and the four measured damper forces. Desired forces go through the
paper's Equation 20 damper controller unchanged.

ρ = 3e-9 (m/s²)²/N² was chosen on the analytic engine (fra6 at the calibrated level, seeds 1
and 2 × 10 s, ρ ∈ {3e-10, 1e-9, 3e-9, 1e-8}, extra pitch/roll weights 0–100). Seeds 1 and 2 are
also evaluation seeds of ``railmr reproduce`` (quick: seeds 1–2; full: 1–5), so the choice was
re-checked on seeds the reproduction does not use, 101 and 102 (same set-up, ensemble-calibrated
level 0.0381, ρ from 1e-10 to 3e-8): ρ = 3e-9 is again the lowest of that grid in six of the seven
Table 3 quantities (vertical, pitch and the four passenger points) on both seed pairs; only roll
prefers a smaller ρ, by ≤ 2.6 % (seeds 1–2) and ≤ 1.3 % (101–102) at ρ = 1e-10. Over
3e-10 … 1e-8 the RMS values move by ≤ 1.3 % (vertical, pitch, passenger points) and ≤ 2.1 % (roll)
on either pair: the damper, not the weights, limits the result (see the reproduction report's
investigation); the held-out seeds confirm the choice. (The extra pitch/roll weights were not
re-checked; the controller uses none.)
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from railmr_mj.model.analytic import StateSpace, passenger_matrix
from railmr_mj.model.params import Params

from .design_memo import memoized
from .lqg import LQGController

__all__ = ["COMFORT_RHO", "comfort_gain", "ComfortLQGController"]

COMFORT_RHO = 3e-9  # (m/s²)² per N², weight on the desired forces


@memoized
def comfort_gain(ss: StateSpace, P: np.ndarray, rho: float = COMFORT_RHO,
                 sensors: np.ndarray | None = None) -> np.ndarray:
    """LQR gain K (4×18; N/m, N/rad, N·s/m, N·s/rad) minimising E[y_cᵀy_c + ρ uᵀu].

    Parameters
    ----------
    ss : StateSpace
        The "mr" plant (csz = 0; the damper forces are u), its outputs the accelerations q̈ of
        its n coordinates (n = 9, or 9 + modes for a flexible design model: K is 4 × 2n).
    P : ndarray, (4, n)
        Passenger-point matrix (Equation 23), :func:`railmr_mj.model.analytic.passenger_matrix`.
    rho : float
        Weight on the desired forces ((m/s²)²/N²), > 0.
    sensors : ndarray (9, n), optional
        The centre sensors' rows Cs (y = Cs·q̈) of a flexible design model: the car-body
        acceleration weighted is then the centre sensor's (bending included), Cs[0]·q̈; None
        (the rigid model): z̈c itself.
    """
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"rho must be > 0, got {rho!r}")
    car_C, car_D = (ss.Co[:1], ss.D[:1]) if sensors is None else (sensors[:1] @ ss.Co, sensors[:1] @ ss.D)
    Cc = np.vstack([car_C, P @ ss.Co])
    Dc = np.vstack([car_D, P @ ss.D])
    Q = Cc.T @ Cc
    N = Cc.T @ Dc
    R = Dc.T @ Dc + rho * np.eye(Dc.shape[1])
    S = scipy.linalg.solve_continuous_are(ss.A, ss.B, Q, R, s=N)
    return np.linalg.solve(R, ss.B.T @ S + N.T)


class ComfortLQGController(LQGController):
    """LQG on car-body and passenger-point accelerations + correlated-noise Kalman filter.

    Parameters
    ----------
    params : Params
    dt : float
        Control step (s).
    wheelset_input : {"paper", "rigid"}
        Reading of the wheelset input of the design model.
    rho : float
        Force weight ((m/s²)²/N²).
    **kw
        Passed to :class:`controllers.lqg.LQGController` (e.g. ``oracle_state`` for diagnostics).
    """

    def __init__(self, params: Params, dt: float = 1e-3, wheelset_input: str = "paper",
                 rho: float = COMFORT_RHO, **kw) -> None:
        kw.setdefault("noise_correlation", "include")
        kw.setdefault("hold", "foh")
        self.rho = float(rho)
        super().__init__(params, dt=dt, wheelset_input=wheelset_input, **kw)

    def _design_gain(self, W) -> np.ndarray:
        # The acceleration cost replaces the paper's Q, R (the base class's "mr" model is reused:
        # its accelerations, for the passenger points; the rigid model's are ss itself).
        d = self.design
        return comfort_gain(d.accelerations, passenger_matrix(self.params), self.rho, d.sensors)


def make(params: Params, dt: float, wheelset_input: str) -> ComfortLQGController:
    """Registry factory: ``semiactive-comfort``."""
    return ComfortLQGController(params, dt=dt, wheelset_input=wheelset_input)
