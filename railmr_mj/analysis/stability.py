"""Linear stability of a speed-dependent model: root locus, least-damped mode, critical speed.

docs/model.md §10.4. A *model* is any function of the forward speed V (m/s) returning the
:class:`SecondOrderSystem` M q̈ + C q̇ + K q = 0 at that speed (the textbook models of
``railmr_mj.model.textbook_lateral``, the full vehicle). Its eigenvalues λ (1/s) are those of
the state matrix A of ẋ = A x, x = [q, q̇]; a mode's damping ratio is ζ = −Re λ/|λ| (1 for a
decaying real root, −1 for a divergent one). The *least-damped mode* has the smallest ζ, and
the **linear critical speed** is where that smallest ζ first crosses zero: bracketed on the
given speed grid (the first grid step where it turns negative), then bisected to ``tolerance``.

Rigid-body modes (a coordinate no spring holds: its zero eigenvalues, whose ζ is 0/0 and
round-off) are not modes of hunting. They are recognised from the matrices, not from the size
of λ: each direction of the null space of K gives one zero eigenvalue, and each that C does not
resist either gives a second one; :func:`eigenvalues` drops that many eigenvalues, the smallest
in magnitude.

All functions are pure; speeds are in m/s (the command line converts from km/h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

from railmr_mj.model.second_order import SecondOrderSystem

__all__ = ["Model", "LeastDamped", "RootLocus", "HuntingMode", "StabilityResult",
           "rigid_body_count", "eigenvalues", "damping_ratios", "least_damped", "root_locus",
           "hunting_mode", "critical_speed", "DEFAULT_TOLERANCE"]

Model = Callable[[float], SecondOrderSystem]

DEFAULT_TOLERANCE = 0.05 / 3.6  # m/s: the bisection's final bracket, 0.05 km/h
RANK_TOLERANCE = 1e-10  # singular values below this × the largest count as zero (null space)
# |λ| (1/s) above which an eigenvalue is float64 debris of a parameter out of scale (1e300 N/m
# gave 0 Hz modes and 1e75 Hz "hunting"): a vehicle's fastest modes are near 1e4 1/s.
MAX_EIGENVALUE = 1e12
ZERO_EIGENVALUE = 1e-12  # |λ| relative to the largest below which a kept eigenvalue is a zero
DOMINANT_SHARE = 0.1  # a DOF is named dominant with at least this share of the mode's kinetic energy


# --- one speed ------------------------------------------------------------------------------

def _check_mass(system: SecondOrderSystem) -> None:
    """A singular mass matrix has no state matrix: say so instead of numpy's LinAlgError."""
    s = np.linalg.svd(system.mass, compute_uv=False)
    if s.size and not s[-1] > RANK_TOLERANCE * s[0]:
        raise ValueError(f"the mass matrix is singular (smallest singular value {s[-1]:.3g}, "
                         f"largest {s[0]:.3g}): every DOF needs a mass or an inertia")


def _null_dim(matrix: np.ndarray) -> int:
    if matrix.size == 0:
        return 0
    s = np.linalg.svd(matrix, compute_uv=False)
    scale = s[0] if s.size and s[0] > 0 else 1.0
    return int(matrix.shape[1] - np.count_nonzero(s > RANK_TOLERANCE * scale))


def rigid_body_count(system: SecondOrderSystem) -> int:
    """Number of zero eigenvalues of the rigid-body motions (module docstring).

    dim null(K) (one zero each) plus dim null([K; C]) (the ones no damper resists either have
    a double zero).
    """
    both = np.vstack([system.stiffness, system.damping])
    return _null_dim(system.stiffness) + _null_dim(both)


def eigenvalues(system: SecondOrderSystem) -> np.ndarray:
    """Eigenvalues λ (1/s) of the system's state matrix, rigid-body zeros dropped.

    Returns
    -------
    np.ndarray
        Complex, 2n − :func:`rigid_body_count` of them, sorted by damping ratio (least damped
        first), then by frequency.

    Raises
    ------
    ValueError
        The mass matrix is singular.
    """
    lam, _ = _eig(system)
    return lam


def _eig(system: SecondOrderSystem) -> tuple[np.ndarray, np.ndarray]:
    """(λ, right eigenvectors as columns), rigid-body zeros dropped, least damped first."""
    _check_mass(system)
    a = system.state_matrix()
    if not np.all(np.isfinite(a)):
        raise ValueError("the linearised model's state matrix has non-finite entries "
                         "(a parameter out of scale)")
    lam, vec = np.linalg.eig(a)
    if not np.all(np.isfinite(lam)) or np.max(np.abs(lam), initial=0.0) > MAX_EIGENVALUE:
        raise ValueError(f"the linearised model has eigenvalues beyond {MAX_EIGENVALUE:g} 1/s "
                         "or not finite (a parameter out of scale): no mode of a vehicle")
    drop = rigid_body_count(system)
    if drop:
        keep = np.sort(np.argsort(np.abs(lam), kind="stable")[drop:])
        lam, vec = lam[keep], vec[:, keep]
    # A zero left after the rigid-body ones (its damping ratio is 0/0), or float64 debris of one
    # (|λ| ≤ 1e-12 of the largest: 1e300 N·s/m yaw dampers gave a "0 Hz" unstable mode).
    if np.any(np.abs(lam) <= ZERO_EIGENVALUE * np.max(np.abs(lam), initial=0.0)):
        raise ValueError("the linearised model has more zero eigenvalues than rigid-body motions "
                         "(a parameter out of scale)")
    order = np.lexsort((np.abs(lam.imag), damping_ratios(lam)))
    return lam[order], vec[:, order]


def damping_ratios(lam: np.ndarray) -> np.ndarray:
    """ζ = −Re λ/|λ| (–) of each eigenvalue (1/s); nonzero eigenvalues only."""
    lam = np.asarray(lam, dtype=complex)
    return -lam.real / np.abs(lam)


@dataclass(frozen=True)
class LeastDamped:
    """The least-damped mode of a system at one speed.

    Attributes
    ----------
    eigenvalue : complex
        λ (1/s), the one of the pair with Im λ ≥ 0.
    damping_ratio : float
        ζ = −Re λ/|λ| (–); negative: the mode grows.
    vector : np.ndarray
        Its right eigenvector in the state x = [q, q̇] (complex, length 2n).
    """

    eigenvalue: complex
    damping_ratio: float
    vector: np.ndarray


def least_damped(system: SecondOrderSystem) -> LeastDamped:
    """The mode of smallest damping ratio (rigid-body zeros excluded).

    Raises
    ------
    ValueError
        The mass matrix is singular, or every eigenvalue is a rigid-body zero.
    """
    lam, vec = _eig(system)
    if lam.size == 0:
        raise ValueError("the system has only rigid-body modes: nothing to be stable")
    zeta = damping_ratios(lam)
    # Of a conjugate pair (same ζ), the member with Im λ ≥ 0, so the frequency is positive.
    ties = np.flatnonzero(np.isclose(zeta, zeta[0], rtol=0.0, atol=1e-12))
    i = ties[np.argmax(lam[ties].imag)]
    return LeastDamped(complex(lam[i]), float(zeta[i]), vec[:, i])


# --- along the speed grid -------------------------------------------------------------------

def _check_speeds(speeds: np.ndarray) -> np.ndarray:
    v = np.asarray(speeds, dtype=float)
    if v.ndim != 1 or v.size < 2:
        raise ValueError(f"the speed range needs at least two speeds, got {v.size}")
    if not np.all(np.isfinite(v)) or v[0] <= 0:
        raise ValueError(f"speeds must be finite and > 0 m/s, got {v[0]!r} first")
    if not np.all(np.diff(v) > 0):
        raise ValueError("speeds must be strictly increasing (the range is empty or reversed)")
    return v


@dataclass(frozen=True)
class RootLocus:
    """Eigenvalues along a speed grid.

    Attributes
    ----------
    speeds : np.ndarray
        V (m/s), increasing, shape (s,).
    eigenvalues : np.ndarray
        λ (1/s), complex, shape (s, m): row i at ``speeds[i]``, least damped first, rigid-body
        zeros dropped. m is the largest count over the grid; a row with fewer (a model whose
        rigid-body count changes with V) is padded with NaN.
    damping_ratio : np.ndarray
        ζ of the least-damped mode at each speed (–), shape (s,).
    """

    speeds: np.ndarray
    eigenvalues: np.ndarray
    damping_ratio: np.ndarray


def root_locus(model: Model, speeds: np.ndarray) -> RootLocus:
    """The eigenvalues and least damping ratio of ``model`` at each speed (m/s).

    Raises
    ------
    ValueError
        Fewer than two speeds, a speed ≤ 0 or not increasing, a singular mass matrix.
    """
    v = _check_speeds(speeds)
    rows = [eigenvalues(model(float(speed))) for speed in v]
    width = max(r.size for r in rows)
    lam = np.full((v.size, width), complex(np.nan, np.nan))
    for i, r in enumerate(rows):
        lam[i, :r.size] = r
    zeta = np.array([damping_ratios(r[:1])[0] if r.size else np.nan for r in rows])
    return RootLocus(v, lam, zeta)


@dataclass(frozen=True)
class HuntingMode:
    """The least-damped mode at one speed, as a motion.

    Attributes
    ----------
    speed : float
        V (m/s).
    eigenvalue : complex
        λ (1/s), Im λ ≥ 0.
    frequency : float
        Im λ/2π (Hz); 0 for a real (divergent or creeping) mode.
    shape : np.ndarray
        The coordinates' part of the eigenvector (complex, length n, in the units of each DOF),
        scaled so its largest component is 1 (real).
    energy_share : np.ndarray
        Each DOF's share of the mode's kinetic energy, Re(conj(v_j)·(M v)_j)/(v*·M v) (–,
        unit-free, sums to 1): what ``dominant`` ranks by, since metres and radians do not
        compare.
    dofs, labels : tuple[str, ...]
        The system's coordinate names and plain-language names.
    dominant : tuple[str, ...]
        Labels of the DOFs with at least ``DOMINANT_SHARE`` of the energy, largest first.
    """

    speed: float
    eigenvalue: complex
    frequency: float
    shape: np.ndarray
    energy_share: np.ndarray
    dofs: tuple[str, ...]
    labels: tuple[str, ...]
    dominant: tuple[str, ...]


def hunting_mode(system: SecondOrderSystem, speed: float) -> HuntingMode:
    """The least-damped mode of ``system`` (at ``speed``, m/s) with its shape and dominant DOFs."""
    mode = least_damped(system)
    n = len(system.dofs)
    q = mode.vector[:n]
    big = q[np.argmax(np.abs(q))]
    shape = q / big
    mq = system.mass @ q
    share = np.maximum(np.real(np.conj(q) * mq), 0.0)
    share = share / share.sum()
    labels = system.labels or system.dofs
    order = np.argsort(-share, kind="stable")
    dominant = tuple(labels[j] for j in order if share[j] >= DOMINANT_SHARE)
    return HuntingMode(float(speed), mode.eigenvalue, max(mode.eigenvalue.imag, 0.0) / (2 * math.pi),
                       shape, share, system.dofs, tuple(labels), dominant)


Status = Literal["critical", "stable", "unstable"]


@dataclass(frozen=True)
class StabilityResult:
    """The linear stability of a model over a speed range.

    Attributes
    ----------
    status : {"critical", "stable", "unstable"}
        ``critical``: the least damping ratio crosses zero inside the range; ``stable``: it
        stays ≥ 0 up to the last speed ("stable to X"); ``unstable``: it is already < 0 at the
        first speed ("unstable from X").
    critical_speed : float | None
        V_c (m/s), the midpoint of the final bisection bracket; None unless ``critical``.
    tolerance : float
        Width of that bracket (m/s): V_c is within ±tolerance/2.
    locus : RootLocus
        The eigenvalues on the grid.
    hunting : HuntingMode
        The least-damped mode at V_c (``critical``), else at the last speed (``stable``) or the
        first (``unstable``).
    """

    status: Status
    critical_speed: float | None
    tolerance: float
    locus: RootLocus
    hunting: HuntingMode

    @property
    def stable_to(self) -> float:
        """The highest speed known stable (m/s): V_c, or the range's end when stable
        throughout, or 0 when unstable from its start."""
        if self.status == "critical":
            return float(self.critical_speed)
        return float(self.locus.speeds[-1]) if self.status == "stable" else 0.0


def _zeta(model: Model, speed: float) -> float:
    return least_damped(model(speed)).damping_ratio


def critical_speed(model: Model, speeds: np.ndarray,
                   tolerance: float = DEFAULT_TOLERANCE) -> StabilityResult:
    """The linear critical speed of ``model``: the least damping ratio crossing zero.

    Parameters
    ----------
    model : Model
        V (m/s) → SecondOrderSystem.
    speeds : np.ndarray
        The grid (m/s, increasing, ≥ 2 speeds): the first step on which ζ_min turns from ≥ 0
        to < 0 brackets V_c.
    tolerance : float
        Bisection stops when the bracket is narrower than this (m/s, > 0).

    Returns
    -------
    StabilityResult
        With status ``stable`` / ``unstable`` (not an error) when ζ_min does not cross zero in
        the range.

    Raises
    ------
    ValueError
        A bad speed grid or tolerance, a singular mass matrix.
    """
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be > 0 m/s, got {tolerance!r}")
    locus = root_locus(model, speeds)
    v, zeta = locus.speeds, locus.damping_ratio
    if zeta[0] < 0:
        return StabilityResult("unstable", None, tolerance, locus,
                               hunting_mode(model(float(v[0])), float(v[0])))
    negative = np.flatnonzero(zeta < 0)
    if negative.size == 0:
        return StabilityResult("stable", None, tolerance, locus,
                               hunting_mode(model(float(v[-1])), float(v[-1])))
    hi_i = int(negative[0])
    lo, hi = float(v[hi_i - 1]), float(v[hi_i])
    while hi - lo > tolerance:  # invariant: ζ_min(lo) ≥ 0 > ζ_min(hi)
        mid = 0.5 * (lo + hi)
        if _zeta(model, mid) < 0:
            hi = mid
        else:
            lo = mid
    vc = 0.5 * (lo + hi)
    return StabilityResult("critical", vc, hi - lo, locus, hunting_mode(model(vc), vc))
