"""LQG design of Liao & Wang (2003), docs/model.md §5 (Equations 17–19): weights, gains, and the
discrete forms of the estimator.

Design (continuous, on the "mr" plant: csz = 0, the MR dampers' forces are the input u):

    ẋ = A x + B u + G w,        y = Co x + D u + H w + v        (docs/model.md §1.6, Equation 16)
    u_d = −K x̂,   K = R⁻¹ Bᵀ S,   S A + Aᵀ S − S B R⁻¹ Bᵀ S + Q = 0
    x̂̇ = A x̂ + B u + Kf (y − Co x̂ − D u),   Kf = Sf Coᵀ Rf⁻¹,
    A Sf + Sf Aᵀ − Sf Coᵀ Rf⁻¹ Co Sf + G Qf Gᵀ = 0

x = [q; q̇] (m, rad, m/s, rad/s) in the order of docs/model.md §1.1, u = the four damper forces on the car body
(N, positive up), y = the nine accelerations q̈ (m/s², rad/s²), w = [w1; ẇ1] rail heights (m)
and rates (m/s).

**The design model** (:func:`design_model`): by default the rigid 9-DOF vehicle (18 states),
whatever the plant. With a flexible car body in the design parameters (``--design-model
flexible``, docs/controllers.md) it is the analytic engine's flexible vehicle, assembled from
the same vehicle description: q = the nine rigid coordinates then the modal coordinates η_k of
the car body's bending (n = 9 + modes, 2n states), and y the nine centre sensors as they are
mounted, bending included (y = Cs·q̈, :func:`railmr_mj.model.analytic.sensor_matrix`). Every
function here takes its sizes from the state space it is given.

**The H w term.** The track input reaches the measured truck accelerations directly (through the
primary springs), so the measurement "noise" H w + v is correlated with the process noise G w.
The paper's estimator CARE ignores that correlation (and H Qf Hᵀ): it treats H w as if it were
part of v with covariance Rf. :func:`kalman_gain` does the same by default
(``noise_correlation="ignore"``); ``"include"`` solves the exact correlated-noise CARE instead
(measurement covariance Rf + H Qf Hᵀ, cross covariance G Qf Hᵀ), for diagnostics.

The discrete forms here feed the estimators of ``controllers/lqg_estimators.py``: the exact
ZOH or FOH discretisation of the continuous estimator, and the exact discrete model of the
discrete Kalman filters (python-control's ``dlqe`` returns the *predictor* gain L of
x̂[k+1] = F x̂ + B u + L(y − Co x̂); filterpy and :func:`discrete_kalman_steady_state` use the
*update* gain, L = F·K_update: they are not interchangeable).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import scipy.linalg

from railmr_mj.model.analytic import StateSpace, build_matrices, sensor_matrix, state_space
from railmr_mj.model.params import Params

from .design_memo import memoized

__all__ = [
    "DesignModel",
    "design_model",
    "DESIGN_MODELS",
    "PaperWeights",
    "Weights",
    "paper_weights",
    "lqr_gain",
    "kalman_gain",
    "care_residual",
    "discretize_estimator",
    "discretize_estimator_foh",
    "discrete_kalman_model",
    "discrete_kalman_steady_state",
    "filterpy_kalman_filter",
    "check_dt",
    "N_STATE",
    "N_INPUT",
    "N_MEAS",
    "N_TRACK",
]

N_STATE, N_INPUT, N_MEAS, N_TRACK = 18, 4, 9, 16  # the rigid design model's sizes
N_COORDINATES = N_STATE // 2
DESIGN_MODELS = ("rigid", "flexible")  # RunSpec.design_model, --design-model


class DesignModel(NamedTuple):
    """The vehicle model a model-based law is designed on ("mr" plant: csz = 0).

    ``ss``: the state space in its measured form, y = Co x + D u + H w the nine centre sensors
    (for the rigid model q̈ itself); ``accelerations``: the same plant with the rows of every
    coordinate's acceleration q̈ = Co x + D u + H w (n rows; what a point's acceleration is built
    from, e.g. the passenger points); ``sensors``: Cs (9 × n), y = Cs·q̈, None for the rigid model
    (the identity, never multiplied: its numbers stay bit for bit); ``name``: "rigid" or
    "flexible".
    """

    ss: StateSpace
    accelerations: StateSpace
    sensors: np.ndarray | None
    name: str

    @property
    def n_state(self) -> int:
        """Size of x = [q; q̇]: 18, or 18 + 2·modes with the car body's bending."""
        return int(self.ss.A.shape[0])


def design_model(params: Params, wheelset_input: str = "paper") -> DesignModel:
    """The design model of ``params`` (module docstring): flexible when the parameters have a
    flexible car body (``[flexible_car_body] modes`` ≥ 1), else the rigid 9-DOF. The matrices
    are the analytic engine's (:func:`railmr_mj.model.analytic.build_matrices` of the vehicle
    description), not derived again here."""
    full = state_space(build_matrices(params, "mr", wheelset_input))
    Cs = sensor_matrix(params)
    if Cs is None:
        return DesignModel(full, full, None, "rigid")
    measured = StateSpace(full.A, full.B, full.G, Cs @ full.Co, Cs @ full.D, Cs @ full.H)
    return DesignModel(measured, full, Cs, "flexible")


@dataclass(frozen=True)
class PaperWeights:
    """The paper's LQG weights — Liao & Wang (2003), text after Equation 19 (docs/model.md §5).

    Attributes
    ----------
    q_car : float
        Q(1,1) = Q(2,2) = Q(3,3): on car-body bounce zc (1/m²) and pitch φc, roll θc (1/rad²).
    q_truck_rate : float
        Q(13,13) = Q(16,16): on the truck bounce rates ż_t1, ż_t2 (s²/m²).
    r : float
        R = r·I4, on the desired damper forces (1/N²).
    qf : float
        Qf = qf·I16, intensity of the track input w treated as white noise.
    rf : float
        Rf = rf·I9, intensity of the acceleration sensor noise v.
    """

    q_car: float = 8e8
    q_truck_rate: float = 100.0
    r: float = 0.01
    qf: float = 20.0
    rf: float = 1.0

    def matrices(self, n_coordinates: int = N_COORDINATES) -> "Weights":
        """The four weight matrices (Q 18×18, R 4×4, Qf 16×16, Rf 9×9). With
        ``n_coordinates`` = 9 + modes (a flexible design model) Q is 2n × 2n with the same
        weights on the same coordinates and none on the bending."""
        n = int(n_coordinates)
        Q = np.zeros((2 * n, 2 * n))
        for i in (0, 1, 2):  # zc, φc, θc (1-based 1, 2, 3)
            Q[i, i] = self.q_car
        for i in (n + 3, n + 6):  # ż_t1, ż_t2 (1-based 13, 16 of the rigid model)
            Q[i, i] = self.q_truck_rate
        return Weights(Q, self.r * np.eye(N_INPUT), self.qf * np.eye(N_TRACK),
                       self.rf * np.eye(N_MEAS))


class Weights(NamedTuple):
    """LQR weights Q (on x), R (on u_d); Kalman intensities Qf (of w), Rf (of v)."""

    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    Rf: np.ndarray


def paper_weights(params: Params | None = None) -> Weights:
    """The paper's (Q, R, Qf, Rf) (docs/model.md §5); see :class:`PaperWeights`.

    ``params`` is accepted for a uniform design API; the paper's weights do not depend on it.
    """
    return PaperWeights().matrices()


def _n(ss: StateSpace) -> int:
    """The number of states of ``ss`` (18 for the rigid design model)."""
    return int(np.shape(ss.A)[0])


def _check(name: str, M: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} must be finite")
    return M


def care_residual(A, B, Q, R, X, S=None) -> float:
    """Relative residual of AᵀX + XA − (XB + S)R⁻¹(BᵀX + Sᵀ) + Q = 0 (largest entry / scale)."""
    S = np.zeros_like(B) if S is None else S
    XB = X @ B + S
    res = A.T @ X + X @ A - XB @ np.linalg.solve(R, XB.T) + Q
    scale = max(np.abs(A.T @ X).max(), np.abs(Q).max(), np.abs(XB @ np.linalg.solve(R, XB.T)).max())
    return float(np.abs(res).max() / scale)


@memoized
def lqr_gain(ss: StateSpace, Q, R, return_riccati: bool = False):
    """Continuous LQR gain, u_d = −K x̂ (Equations 17–18).

    Parameters
    ----------
    ss : StateSpace
        Plant; uses A (18×18, 1/s) and B (18×4, per kg or kg·m²).
    Q : array_like, (18, 18)
        State weight (1/m², 1/rad², s²/m², ... per state).
    R : array_like, (4, 4)
        Force weight (1/N²), positive definite.
    return_riccati : bool
        Also return S, the CARE solution.

    Returns
    -------
    K : ndarray, (4, 18)
        Gain, N/m, N/rad, N·s/m, N·s/rad.  ``(K, S)`` if ``return_riccati``.
    """
    n = _n(ss)
    A = _check("A", ss.A, (n, n))
    B = _check("B", ss.B, (n, N_INPUT))
    Q = _check("Q", Q, (n, n))
    R = _check("R", R, (N_INPUT, N_INPUT))
    S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ S)
    return (K, S) if return_riccati else K


@memoized
def kalman_gain(ss: StateSpace, Qf, Rf, noise_correlation: Literal["ignore", "include"] = "ignore",
                return_riccati: bool = False):
    """Continuous Kalman gain Kf of the estimator x̂̇ = A x̂ + B u + Kf (y − Co x̂ − D u).

    Parameters
    ----------
    ss : StateSpace
        Plant; uses A, Co (9×18), G (18×16) and, with ``"include"``, H (9×16).
    Qf : array_like, (16, 16)
        Intensity of the track input w treated as white noise (m²·s, (m/s)²·s).
    Rf : array_like, (9, 9)
        Intensity of the sensor noise v ((m/s²)²·s), positive definite.
    noise_correlation : {"ignore", "include"}
        ``"ignore"`` (the paper): solve A Sf + Sf Aᵀ − Sf Coᵀ Rf⁻¹ Co Sf + G Qf Gᵀ = 0 and
        Kf = Sf Coᵀ Rf⁻¹, i.e. the track's direct feed-through H w in y is treated as part of v.
        ``"include"``: the exact CARE for the correlated noises G w and H w + v: measurement
        intensity Rv = Rf + H Qf Hᵀ, cross intensity N = G Qf Hᵀ, Kf = (Sf Coᵀ + N) Rv⁻¹.
    return_riccati : bool
        Also return Sf.

    Returns
    -------
    Kf : ndarray, (18, 9)
        Gain (m per m/s², ...).  ``(Kf, Sf)`` if ``return_riccati``.
    """
    n = _n(ss)
    A = _check("A", ss.A, (n, n))
    Co = _check("Co", ss.Co, (N_MEAS, n))
    G = _check("G", ss.G, (n, N_TRACK))
    Qf = _check("Qf", Qf, (N_TRACK, N_TRACK))
    Rf = _check("Rf", Rf, (N_MEAS, N_MEAS))
    GQG = G @ Qf @ G.T
    if noise_correlation == "ignore":
        Sf = scipy.linalg.solve_continuous_are(A.T, Co.T, GQG, Rf)
        Kf = np.linalg.solve(Rf, Co @ Sf).T  # Sf Coᵀ Rf⁻¹ (Rf, Sf symmetric)
    elif noise_correlation == "include":
        H = _check("H", ss.H, (N_MEAS, N_TRACK))
        Rv = Rf + H @ Qf @ H.T
        N = G @ Qf @ H.T
        Sf = scipy.linalg.solve_continuous_are(A.T, Co.T, GQG, Rv, s=N)
        Kf = np.linalg.solve(Rv, (Sf @ Co.T + N).T).T
    else:
        raise ValueError(f"noise_correlation must be 'ignore' or 'include', got {noise_correlation!r}")
    return (Kf, Sf) if return_riccati else Kf


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH: e^{A dt} and ∫₀^dt e^{Aτ} dτ B, from one augmented matrix exponential."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    E = scipy.linalg.expm(big * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()


def check_dt(dt: float) -> float:
    """``dt`` (s) as a float, or a ValueError unless it is finite and > 0."""
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    return float(dt)


@memoized
def discretize_estimator(ss: StateSpace, Kf, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of the continuous estimator at the control step dt.

    x̂̇ = (A − Kf Co) x̂ + [B − Kf D,  Kf] [u; y] with [u; y] held over each step gives

        x̂[k+1] = Ad x̂[k] + Bd [u_k; y_k].

    Parameters
    ----------
    ss : StateSpace
    Kf : array_like, (18, 9)
        Continuous Kalman gain (:func:`kalman_gain`).
    dt : float
        Control step (s).

    Returns
    -------
    Ad : ndarray, (18, 18)
    Bd : ndarray, (18, 13)
        Columns 0–3 multiply u (N), columns 4–12 multiply y (m/s², rad/s²).
    """
    dt = check_dt(dt)
    Kf = _check("Kf", Kf, (_n(ss), N_MEAS))
    Ae = ss.A - Kf @ ss.Co
    Be = np.hstack([ss.B - Kf @ ss.D, Kf])
    return _zoh(Ae, Be, dt)


@memoized
def discretize_estimator_foh(ss: StateSpace, Kf, dt: float):
    """Exact discretisation of the continuous estimator with u held and z = y − D u linear.

    Written as x̂̇ = (A − Kf Co) x̂ + B u + Kf z with z = y − D u (= Co x + noise): u is held over a
    step (as the engines hold the damper force) while z, continuous in time, is interpolated
    linearly between samples:

        x̂[k+1] = Ad x̂[k] + Bu u_k + Bz0 z_k + Bz1 (z_{k+1} − z_k),

    causal when evaluated at t_{k+1} (both samples known).

    Returns
    -------
    Ad : (18, 18), Bu : (18, 4), Bz0 : (18, 9), Bz1 : (18, 9)
    """
    dt = check_dt(dt)
    n, mu, my = _n(ss), N_INPUT, N_MEAS
    Kf = _check("Kf", Kf, (n, my))
    big = np.zeros((n + mu + 2 * my, n + mu + 2 * my))
    big[:n, :n] = ss.A - Kf @ ss.Co
    big[:n, n:n + mu] = ss.B
    big[:n, n + mu:n + mu + my] = Kf
    big[n + mu:n + mu + my, n + mu + my:] = np.eye(my) / dt  # the ramp of z
    E = scipy.linalg.expm(big * dt)
    return (E[:n, :n].copy(), E[:n, n:n + mu].copy(), E[:n, n + mu:n + mu + my].copy(),
            E[:n, n + mu + my:].copy())


def discrete_kalman_model(ss: StateSpace, Qf, Rf, dt: float):
    """Exact discrete equivalent of the continuous noisy model, for a discrete Kalman filter.

    Returns
    -------
    F : ndarray, (18, 18)
        e^{A dt}.
    Bu : ndarray, (18, 4)
        ZOH input matrix of u (N held over the step).
    Qd : ndarray, (18, 18)
        ∫₀^dt e^{Aτ} G Qf Gᵀ e^{Aᵀτ} dτ (van Loan, via ``filterpy.common.van_loan_discretization``).
    Rd : ndarray, (9, 9)
        Rf/dt: the covariance of a sample of white noise of intensity Rf averaged over dt.
    """
    from filterpy.common import van_loan_discretization  # only the filterpy estimator needs it

    dt = check_dt(dt)
    Qf = _check("Qf", Qf, (N_TRACK, N_TRACK))
    Rf = _check("Rf", Rf, (N_MEAS, N_MEAS))
    F, Bu = _zoh(ss.A, ss.B, dt)
    # van Loan takes x' = F x + L ν with unit-intensity ν: L = G Qf^½.
    L = ss.G @ np.real(scipy.linalg.sqrtm(Qf))
    F_vl, Qd = van_loan_discretization(ss.A, L, dt)
    if not np.allclose(F_vl, F, rtol=1e-9, atol=1e-12):  # pragma: no cover - sanity
        raise RuntimeError("van Loan transition disagrees with expm(A dt)")
    Qd = 0.5 * (Qd + Qd.T)
    return F, Bu, Qd, Rf / dt


def discrete_kalman_steady_state(F, Co, Qd, Rd) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state discrete Kalman filter from the DARE (``scipy.linalg.solve_discrete_are``).

    Returns
    -------
    P : ndarray, (18, 18)
        Steady prior (predicted) covariance P⁻ = F P⁺ Fᵀ + Qd.
    K : ndarray, (18, 9)
        Update-form gain x̂⁺ = x̂⁻ + K (z − Co x̂⁻), K = P⁻Coᵀ(Co P⁻ Coᵀ + Rd)⁻¹ — the gain a
        filterpy ``KalmanFilter`` converges to. (The predictor gain of python-control ``dlqe``
        would be F·K.)
    """
    P = scipy.linalg.solve_discrete_are(F.T, Co.T, Qd, Rd)
    P = 0.5 * (P + P.T)
    Sm = Co @ P @ Co.T + Rd
    K = np.linalg.solve(Sm, Co @ P).T
    return P, K


def filterpy_kalman_filter(ss: StateSpace, Qf, Rf, dt: float, P0=None, x0=None):
    """A ``filterpy.kalman.KalmanFilter`` (dim_x 18, dim_z 9, dim_u 4) on the exact discrete model.

    Measurement z = y − D u (the D u term removed before the update), H = Co, F = e^{A dt},
    B = ZOH input matrix, Q = van Loan of G Qf Gᵀ, R = Rf/dt.

    Parameters
    ----------
    P0 : array_like, (18, 18), optional
        Initial covariance; default 1e-4·I (1 cm, 10 mrad, 1 cm/s, ... standard deviation).
    x0 : array_like, (18,), optional
        Initial estimate; default 0.
    """
    from filterpy.kalman import KalmanFilter  # as above: filterpy only when that form is chosen

    F, Bu, Qd, Rd = discrete_kalman_model(ss, Qf, Rf, dt)
    n = _n(ss)
    kf = KalmanFilter(dim_x=n, dim_z=N_MEAS, dim_u=N_INPUT)
    kf.F, kf.B, kf.H, kf.Q, kf.R = F, Bu, np.array(ss.Co, dtype=float), Qd, Rd
    kf.x = np.zeros((n, 1)) if x0 is None else np.asarray(x0, float).reshape(n, 1)
    kf.P = 1e-4 * np.eye(n) if P0 is None else np.array(P0, dtype=float)
    return kf
