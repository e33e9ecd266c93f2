"""LQG system controller of Liao & Wang (2003), docs/model.md §5 (Equations 17–20).

Design (continuous, on the "mr" plant: csz = 0, the MR dampers' forces are the input u):

    ẋ = A x + B u + G w,        y = Co x + D u + H w + v        (docs/model.md §1.6, Equation 16)
    u_d = −K x̂,   K = R⁻¹ Bᵀ S,   S A + Aᵀ S − S B R⁻¹ Bᵀ S + Q = 0
    x̂̇ = A x̂ + B u + Kf (y − Co x̂ − D u),   Kf = Sf Coᵀ Rf⁻¹,
    A Sf + Sf Aᵀ − Sf Coᵀ Rf⁻¹ Co Sf + G Qf Gᵀ = 0

x = [q; q̇] (m, rad, m/s, rad/s) in the order of docs/model.md §1.1, u = the four damper forces on the car body
(N, positive up), y = the nine accelerations q̈ (m/s², rad/s²), w = [w1; ẇ1] rail heights (m)
and rates (m/s).

**The H w term.** The track input reaches the measured truck accelerations directly (through the
primary springs), so the measurement "noise" H w + v is correlated with the process noise G w.
The paper's estimator CARE ignores that correlation (and H Qf Hᵀ): it treats H w as if it were
part of v with covariance Rf. :func:`kalman_gain` does the same by default
(``noise_correlation="ignore"``); ``"include"`` solves the exact correlated-noise CARE instead
(measurement covariance Rf + H Qf Hᵀ, cross covariance G Qf Hᵀ), for diagnostics.

Run-time: the estimator is run at the control rate dt in one of three discrete forms,

* ``"steady"``: the continuous estimator above discretised exactly (matrix exponential), with a
  zero-order hold on [u; y] (x̂[k+1] = Ad x̂[k] + Bd [u_k; y_k], the default) or ``hold="foh"``
  (u held, z = y − D u linear between samples: no one-sample lag, sampling error O(dt²));
* ``"discrete-steady"``: the constant-gain (DARE) discrete Kalman filter of the discrete model
  below — the limit of the filterpy filter;
* ``"filterpy"``: a :class:`filterpy.kalman.KalmanFilter` built on the exact discrete equivalent
  of the same model (F = e^{A dt}, ZOH input matrix, van Loan process noise of G Qf Gᵀ,
  R_d = Rf/dt), in update form (x̂_{k|k}, gain → P⁻Coᵀ(Co P⁻ Coᵀ + R_d)⁻¹).

python-control's ``dlqe`` returns the *predictor* gain L of x̂[k+1] = F x̂ + B u + L(y − Co x̂);
filterpy (and :func:`discrete_kalman_steady_state` here) use the *update* gain, L = F·K_update.
They are not interchangeable.

The damper controller (Equation 20, :func:`controllers.damper_controller.signum_voltage`) turns
the desired forces u_d and the measured forces into the four command voltages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal, NamedTuple

import numpy as np
import scipy.linalg

from railmr_mj.model.analytic import StateSpace, build_matrices, state_space
from railmr_mj.model.params import Params

from .base import runs_methods_of
from .damper_controller import signum_voltage
from .lqg_kernel import FOH, ZOH, CompiledLQG

__all__ = [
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
    "SteadyStateEstimator",
    "DiscreteSteadyKalman",
    "FilterpyEstimator",
    "LQGController",
]

N_STATE, N_INPUT, N_MEAS, N_TRACK = 18, 4, 9, 16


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

    def matrices(self) -> "Weights":
        """The four weight matrices (Q 18×18, R 4×4, Qf 16×16, Rf 9×9)."""
        Q = np.zeros((N_STATE, N_STATE))
        for i in (0, 1, 2):  # zc, φc, θc (1-based 1, 2, 3)
            Q[i, i] = self.q_car
        for i in (12, 15):  # ż_t1, ż_t2 (1-based 13, 16)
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
    A = _check("A", ss.A, (N_STATE, N_STATE))
    B = _check("B", ss.B, (N_STATE, N_INPUT))
    Q = _check("Q", Q, (N_STATE, N_STATE))
    R = _check("R", R, (N_INPUT, N_INPUT))
    S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ S)
    return (K, S) if return_riccati else K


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
    A = _check("A", ss.A, (N_STATE, N_STATE))
    Co = _check("Co", ss.Co, (N_MEAS, N_STATE))
    G = _check("G", ss.G, (N_STATE, N_TRACK))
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


def _check_dt(dt: float) -> float:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0 s, got {dt!r}")
    return float(dt)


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
    dt = _check_dt(dt)
    Kf = _check("Kf", Kf, (N_STATE, N_MEAS))
    Ae = ss.A - Kf @ ss.Co
    Be = np.hstack([ss.B - Kf @ ss.D, Kf])
    return _zoh(Ae, Be, dt)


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
    dt = _check_dt(dt)
    Kf = _check("Kf", Kf, (N_STATE, N_MEAS))
    n, mu, my = N_STATE, N_INPUT, N_MEAS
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

    dt = _check_dt(dt)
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
    kf = KalmanFilter(dim_x=N_STATE, dim_z=N_MEAS, dim_u=N_INPUT)
    kf.F, kf.B, kf.H, kf.Q, kf.R = F, Bu, np.array(ss.Co, dtype=float), Qd, Rd
    kf.x = np.zeros((N_STATE, 1)) if x0 is None else np.asarray(x0, float).reshape(N_STATE, 1)
    kf.P = 1e-4 * np.eye(N_STATE) if P0 is None else np.array(P0, dtype=float)
    return kf


# --------------------------------------------------------------------------------------------
# Estimators: each ``step(u, y)`` consumes the measured forces u_k and accelerations y_k taken at
# t_k and returns x̂(t_k); ``reset()`` returns to the initial estimate.
# --------------------------------------------------------------------------------------------


class SteadyStateEstimator:
    """The paper's continuous estimator, run discretely at dt (exact for the chosen hold).

    ``hold="zoh"`` (the form of :func:`discretize_estimator`): each sample [u_k; y_k] is held over
    the step that follows it, so at call k it returns x̂(t_k) = Ad x̂(t_{k−1}) + Bd [u_{k−1}; y_{k−1}]
    (it has seen the samples up to k−1; x̂(t_0) = x0). This lags the continuous filter by about
    dt/2 — with the paper's very fast estimator poles that is a ~5 % velocity error at 1 ms.

    ``hold="foh"``: z = y − D u varies linearly between the last two samples and u is held (as the
    engines hold the damper force over a step), so call k returns x̂(t_k) having seen y_k
    (:func:`discretize_estimator_foh`).
    """

    def __init__(self, ss: StateSpace, Kf, dt: float, x0=None, hold: str = "zoh") -> None:
        if hold == "zoh":
            self.Ad, self.Bd = discretize_estimator(ss, Kf, dt)
        elif hold == "foh":
            self.Ad, self.Bu, self.Bz0, self.Bz1 = discretize_estimator_foh(ss, Kf, dt)
            self.D = np.asarray(ss.D)
        else:
            raise ValueError(f"hold must be 'zoh' or 'foh', got {hold!r}")
        self.hold = hold
        self.dt = float(dt)
        self._x0 = np.zeros(N_STATE) if x0 is None else np.asarray(x0, float).copy()
        self.reset()

    def reset(self) -> None:
        self.x = self._x0.copy()
        self._s = None  # last [u; y] (zoh) or (u, z) (foh)

    def step(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.hold == "zoh":
            if self._s is not None:
                self.x = self.Ad @ self.x + self.Bd @ self._s
            self._s = np.concatenate([u, y])
        else:
            z = y - self.D @ u
            if self._s is not None:
                u0, z0 = self._s
                self.x = self.Ad @ self.x + self.Bu @ u0 + self.Bz0 @ z0 + self.Bz1 @ (z - z0)
            self._s = (np.array(u, dtype=float), z)
        return self.x


class DiscreteSteadyKalman:
    """Constant-gain (DARE) discrete Kalman filter in update form, on the exact discrete model.

    Call k: x̂⁻ = F x̂⁺_{k−1} + Bu u_{k−1} (skipped at k = 0, x̂⁻ = x0), then
    x̂⁺ = x̂⁻ + K (y_k − D u_k − Co x̂⁻). Returns x̂⁺ = x̂(t_k | y_0…y_k).
    """

    def __init__(self, ss: StateSpace, Qf, Rf, dt: float, x0=None) -> None:
        self.F, self.Bu, Qd, Rd = discrete_kalman_model(ss, Qf, Rf, dt)
        self.P, self.K = discrete_kalman_steady_state(self.F, ss.Co, Qd, Rd)
        self.Co, self.D = np.asarray(ss.Co), np.asarray(ss.D)
        self.dt = float(dt)
        self._x0 = np.zeros(N_STATE) if x0 is None else np.asarray(x0, float).copy()
        self.reset()

    def reset(self) -> None:
        self.x = self._x0.copy()
        self._u: np.ndarray | None = None

    def step(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        xm = self.x if self._u is None else self.F @ self.x + self.Bu @ self._u
        self.x = xm + self.K @ (y - self.D @ u - self.Co @ xm)
        self._u = np.array(u, dtype=float)
        return self.x


class FilterpyEstimator:
    """filterpy ``KalmanFilter`` (time-varying covariance), same timing as DiscreteSteadyKalman."""

    def __init__(self, ss: StateSpace, Qf, Rf, dt: float, x0=None, P0=None) -> None:
        self._args = (ss, Qf, Rf, dt, P0, x0)
        self.D = np.asarray(ss.D)
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:
        self.kf = filterpy_kalman_filter(*self._args)
        self._u: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        return self.kf.x[:, 0]

    @property
    def K(self) -> np.ndarray:
        """The gain of the last update (18×9)."""
        return self.kf.K

    def step(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self._u is not None:
            self.kf.predict(u=self._u.reshape(N_INPUT, 1))
        self.kf.update((y - self.D @ u).reshape(N_MEAS, 1))
        self._u = np.array(u, dtype=float)
        return self.x


ESTIMATORS = ("steady", "discrete-steady", "filterpy")


class LQGController:
    """Semiactive controller of Liao & Wang (2003): LQG desired forces → Equation 20 voltages.

    Each call (every ``dt`` s): update x̂ with the measured accelerations (9, as y) and damper
    forces (4, as u), u_d = −K x̂ (or −K·x_true with ``oracle_state``), then the voltages from
    Equation 20 with the params' ``damper_controller`` N, k, vmax.

    Parameters
    ----------
    params : Params
    dt : float
        Control step (s).
    weights : PaperWeights or (Q, R, Qf, Rf), optional
        Default: the paper's (:class:`PaperWeights`).
    estimator : {"steady", "discrete-steady", "filterpy"}
        ``"steady"``: the paper's continuous estimator, ZOH-discretised (fast, default).
        ``"discrete-steady"``: DARE constant-gain discrete filter. ``"filterpy"``: filterpy
        ``KalmanFilter`` with time-varying covariance (slow; cross-check).
    wheelset_input : {"paper", "rigid"}
        Reading of the wheelset input used by the design model ``build_matrices(params, "mr", ·)``.
    oracle_state : callable, optional
        DIAGNOSTICS ONLY: ``oracle_state(t) -> x_true (18,)``. When given, the desired force
        uses the true state instead of x̂ (x̂ is still computed, for comparison). Not a sensor.
    noise_correlation : {"ignore", "include"}
        See :func:`kalman_gain`; the paper ignores it.
    hold : {"zoh", "foh"}
        Sample hold of the ``"steady"`` estimator (see :class:`SteadyStateEstimator`).
    x0 : ndarray (18,), optional
        Initial estimate (default 0: nothing is known of the state at the start).
    """

    def __init__(
        self,
        params: Params,
        dt: float = 1e-3,
        weights: PaperWeights | Weights | tuple | None = None,
        estimator: str = "steady",
        wheelset_input: str = "paper",
        oracle_state: Callable[[float], np.ndarray] | None = None,
        noise_correlation: str = "ignore",
        hold: str = "zoh",
        x0: np.ndarray | None = None,
    ) -> None:
        self.dt = _check_dt(dt)
        if estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
        if weights is None:
            weights = PaperWeights()
        W = weights.matrices() if isinstance(weights, PaperWeights) else Weights(*weights)
        self.weights = W
        self.params = params
        self.estimator_kind = estimator
        self.oracle_state = oracle_state
        self.ss = state_space(build_matrices(params, "mr", wheelset_input))
        self.K = self._design_gain(W)
        self.Kf = kalman_gain(self.ss, W.Qf, W.Rf, noise_correlation)
        if estimator == "steady":
            self._est = SteadyStateEstimator(self.ss, self.Kf, self.dt, x0=x0, hold=hold)
        elif estimator == "discrete-steady":
            self._est = DiscreteSteadyKalman(self.ss, W.Qf, W.Rf, self.dt, x0=x0)
        else:
            self._est = FilterpyEstimator(self.ss, W.Qf, W.Rf, self.dt, x0=x0)
        dc = params.damper_controller
        self._vmax, self._N, self._k = float(dc.vmax), int(dc.N), float(dc.k)
        self.reset()

    def _design_gain(self, W: Weights) -> np.ndarray:
        """The state-feedback gain K (4×18); subclasses with another cost override this."""
        return lqr_gain(self.ss, W.Q, W.R)

    def reset(self) -> None:
        self._est.reset()
        self._fd: np.ndarray | None = None

    @property
    def estimate(self) -> np.ndarray:
        """x̂ (18,) at the last control step (copy)."""
        return np.array(self._est.x, dtype=float)

    @property
    def desired_force(self) -> np.ndarray | None:
        """u_d = −K x̂ (N, force on the car body, positive up) of the last step, or None."""
        return None if self._fd is None else self._fd.copy()

    def compiled_law(self, true_state: bool = False) -> CompiledLQG | None:
        """This law as matrices for the engines' compiled loops (``controllers/lqg_kernel.py``),
        or None where it is not exactly that: another estimator, a ``step`` of its own (a
        subclass's, or one set on the instance), or an ``oracle_state`` unless ``true_state``
        (the caller's promise that the hook returns the state the engine hands the control
        port: the law then reads that)."""
        return self._compiled_law(LQGController, true_state)

    def _compiled_law(self, step_of: type, true_state: bool) -> CompiledLQG | None:
        """``compiled_law`` for a controller whose ``step`` must be ``step_of``'s (a subclass
        that only changes the voltage rule passes itself, then sets the rule); the ``step``
        that ``step_of``'s calls through ``super()`` must be this class's."""
        est = self._est
        below = super(step_of, self).step if step_of is not LQGController else self.step
        if (not runs_methods_of(self, step_of, ("step",)) or not runs_methods_of(self, LQGController, ("reset",))
                or getattr(below, "__func__", None) is not LQGController.step
                or (self.oracle_state is not None) != true_state
                or not isinstance(est, SteadyStateEstimator)):
            return None
        c = np.ascontiguousarray
        if est.hold == "zoh":
            unused = np.zeros((N_STATE, N_MEAS))
            mats = (ZOH, c(est.Ad), c(est.Bd), unused, unused, np.zeros((N_MEAS, N_INPUT)))
        else:
            mats = (FOH, c(est.Ad), c(est.Bu), c(est.Bz0), c(est.Bz1), c(est.D))
        return CompiledLQG(*mats, c(self.K), self._vmax, self._N, self._k, est._x0.copy(), true_state)

    def load_compiled_state(self, xhat: np.ndarray, s: np.ndarray, started: bool, fd: np.ndarray) -> None:
        """Take the state a compiled run of :meth:`compiled_law` ended in (``lqg_kernel``), so
        that ``estimate`` and ``desired_force`` read as after Python steps."""
        est = self._est
        est.x = np.array(xhat, dtype=float)
        if not started:
            est._s = None
        else:
            est._s = np.array(s, dtype=float) if est.hold == "zoh" else (np.array(s[:4]), np.array(s[4:]))
        self._fd = np.array(fd, dtype=float) if started else None

    def step(self, t: float, accelerations: np.ndarray, forces: np.ndarray) -> np.ndarray:
        y = np.asarray(accelerations, dtype=float)
        u = np.asarray(forces, dtype=float)
        xhat = self._est.step(u, y)
        x = xhat if self.oracle_state is None else np.asarray(self.oracle_state(t), dtype=float)
        self._fd = -(self.K @ x)
        return signum_voltage(self._fd, u, self._vmax, self._N, self._k)
