"""Track input: rail-height profiles and the eight wheelset inputs w1, ẇ1 (docs/model.md §4).

One job: turn a track description into z_r(s), z_l(s) and their slopes, and sample them at
the four wheelsets. Three kinds of profile share one interface, :class:`RailProfile`:

* ``random_profile`` — a stationary random profile from a named standard spectrum,
* ``periodic_profile`` — the paper's rail-joint input, Equations 24–25,
* ``csv_profile`` — a measured profile read from a CSV file.

Conventions (SI throughout)
---------------------------
* s (m) is distance along the track; positive z (m) is rail *up*.
* Vertical profile zv and cross-level c (rail-height difference, m) combine as
  ``z_r = zv + c/2``, ``z_l = zv − c/2``, so ``zv = (z_r + z_l)/2`` and ``c = z_r − z_l``.
* Spectra are **one-sided** PSDs in **m²/(rad/m)** of the spatial angular frequency
  Ω = 2π/λ (rad/m): the variance is σ² = ∫₀^∞ S(Ω) dΩ. The generator uses exactly this
  convention (amplitude √(2 S ΔΩ) per frequency line), and the tests check it.

Spectra and sources
-------------------
FRA classes 1–6 (US Federal Railroad Administration track classes; class 6 is the smoothest)
in the k·A_v·Ωs·Ωc form used in the vehicle-dynamics literature (Garg & Dukkipati 1984,
*Dynamics of Railway Vehicle Systems*; the FRA report of Hamid et al. itself writes the
spectra in another parametrisation)::

    S_v(Ω) = k·A_v·Ωc² / (Ω²·(Ω² + Ωc²))                      vertical profile
    S_c(Ω) = 4·k·A_v·Ωc² / ((Ω² + Ωc²)·(Ω² + Ωs²))             cross-level (height difference)

with k = 0.25, Ωc = 0.8245 rad/m, and per class (A_v in cm²·rad/m, converted ×1e-4 to
m²·rad/m; Ωs in rad/m):

    class   1       2       3       4       5       6
    A_v     1.2107  1.0181  0.6816  0.5376  0.2095  0.0339
    Ωs      0.6046  0.9308  0.8520  1.1312  0.8209  0.4380

ORE/ERRI B176 "low" and "high" irregularity levels (ERRI B176/DT 290, as reproduced e.g. in
Claus & Schiehlen 1998 and the high-speed vehicle–track literature)::

    S_v(Ω) = A·Ωc² / ((Ω² + Ωr²)·(Ω² + Ωc²))
    S_φ(Ω) = (A/b²)·Ωc²·Ω² / ((Ω² + Ωr²)·(Ω² + Ωc²)·(Ω² + Ωs²))   cross-level *angle*, rad²/(rad/m)

with Ωc = 0.8246, Ωr = 0.0206, Ωs = 0.4380 rad/m, b = 0.75 m (half the distance between the
wheel–rail contact points), A = 4.032e-7 m·rad (low) and 1.080e-6 m·rad (high).
S_φ is dimensionally the PSD of an angle (A/b² has no length), so it is converted to the
rail-height difference c = 2b·φ: S_c = 4b²·S_φ. This makes the ERRI pair take exactly the
FRA structure (S_c ≈ 4·A·Ωc²/((Ω²+Ωc²)(Ω²+Ωs²)) for Ω ≫ Ωr), which supports the reading.

Verification status (a literature check of public implementations and references): confirmed
are k = 0.25, Ωc = 0.8245, the six FRA A_v values and their cm²·rad/m units, the class-6
Ωs = 0.4380, the one-sided per-rad/m convention (√(2 S ΔΩ) amplitudes), all ERRI constants and
forms (b = 0.75 m, A low/high), and the reading of the ERRI cross-level as an angle. Not
confirmed by a second source: the FRA Ωs of classes 1–5 (standard table values) and that the
FRA cross-level uses A_v rather than A_a (the only sources found are for class 6, where the two
are equal). The paper reproduction uses class 6.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numba
import numpy as np
from scipy import fft as sfft
from scipy import integrate
from scipy.interpolate import CubicSpline

from railmr_mj.messages import clip, unknown_name
from railmr_mj.model.files import read_bounded
from railmr_mj.model.params import PeriodicTrackParams, VehicleParams

__all__ = [
    "LinePair",
    "random_line_pair",
    "check_columns_plausible",
    "TrackError",
    "SPECTRA",
    "spectrum_psd",
    "band_variance",
    "RailProfile",
    "random_profile",
    "random_track_for_run",
    "periodic_profile",
    "csv_profile",
    "csv_rows_m",
    "csv_table_m",
    "CSV_LATERAL_COLUMNS",
    "check_csv_plausible",
    "CSV_HEADER",
    "LENGTH_UNITS",
    "MAX_CSV_AMPLITUDE",
    "MAX_CSV_SLOPE",
    "wheelset_offsets",
    "required_length",
    "wheelset_inputs",
]


MAX_CSV_BYTES = 1 << 28  # 256 MiB: ~5 million rows, a 5000 km profile at 1 m; more is no track file


MAX_NODES = 1e9  # nodes of one random track: 8 GB per array, beyond any machine's run


class TrackError(ValueError):
    """A track description or request that cannot be used (message is one line)."""


# --------------------------------------------------------------------------------------------
# Spectra
# --------------------------------------------------------------------------------------------

SPECTRA: tuple[str, ...] = ("fra1", "fra2", "fra3", "fra4", "fra5", "fra6", "erri-low", "erri-high")

FRA_K = 0.25
FRA_OMEGA_C = 0.8245  # rad/m
# class: (A_v in cm²·rad/m, Ωs in rad/m)
FRA_CLASSES: dict[int, tuple[float, float]] = {
    1: (1.2107, 0.6046),
    2: (1.0181, 0.9308),
    3: (0.6816, 0.8520),
    4: (0.5376, 1.1312),
    5: (0.2095, 0.8209),
    6: (0.0339, 0.4380),
}
CM2_TO_M2 = 1e-4

ERRI_OMEGA_C = 0.8246  # rad/m
ERRI_OMEGA_R = 0.0206  # rad/m
ERRI_OMEGA_S = 0.4380  # rad/m
ERRI_B = 0.75  # m, half distance between wheel–rail contact points
ERRI_A = {"erri-low": 4.032e-7, "erri-high": 1.080e-6}  # m·rad (= m²·rad/m)


def _check_spectrum(name: str) -> None:
    if name not in SPECTRA:
        raise TrackError(unknown_name("track spectrum", name, SPECTRA))


def spectrum_psd(name: str, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSDs of vertical profile and cross-level of a named standard spectrum.

    Parameters
    ----------
    name : str
        One of :data:`SPECTRA`.
    omega : array_like
        Spatial angular frequency Ω = 2π/λ (rad/m), every value finite and > 0.

    Returns
    -------
    S_v, S_c : ndarray
        One-sided PSDs in m²/(rad/m) of the vertical profile zv and of the cross-level
        c = z_r − z_l (a rail-height difference), shaped like ``omega``;
        σ² = ∫₀^∞ S dΩ.

    Raises
    ------
    TrackError
        Unknown name (the message lists the valid ones) or invalid Ω.
    """
    _check_spectrum(name)
    om = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise TrackError("spatial frequencies must be finite and > 0 rad/m")
    w2 = om * om
    if name.startswith("fra"):
        a_cm2, om_s = FRA_CLASSES[int(name[3:])]
        ka = FRA_K * a_cm2 * CM2_TO_M2  # m²·rad/m
        oc2 = FRA_OMEGA_C**2
        s_v = ka * oc2 / (w2 * (w2 + oc2))
        s_c = 4.0 * ka * oc2 / ((w2 + oc2) * (w2 + om_s**2))
    else:
        a = ERRI_A[name]
        oc2, or2, os2 = ERRI_OMEGA_C**2, ERRI_OMEGA_R**2, ERRI_OMEGA_S**2
        s_v = a * oc2 / ((w2 + or2) * (w2 + oc2))
        s_phi = (a / ERRI_B**2) * oc2 * w2 / ((w2 + or2) * (w2 + oc2) * (w2 + os2))
        s_c = 4.0 * ERRI_B**2 * s_phi  # angle → height difference, c = 2b·φ
    return s_v, s_c


def _band_limits(wavelength_band: tuple[float, float]) -> tuple[float, float]:
    try:
        lam_min, lam_max = (float(x) for x in wavelength_band)
    except (TypeError, ValueError):
        raise TrackError(f"wavelength_band must be (min, max) in m, got {wavelength_band!r}") from None
    if not (math.isfinite(lam_min) and math.isfinite(lam_max) and 0 < lam_min < lam_max):
        raise TrackError(f"wavelength_band must satisfy 0 < min < max (m), got {wavelength_band!r}")
    return 2 * math.pi / lam_max, 2 * math.pi / lam_min


def band_variance(
    spectrum: str, wavelength_band: tuple[float, float] = (1.0, 200.0), level: float = 1.0
) -> tuple[float, float]:
    """Target variances ∫ S dΩ of zv and c over a wavelength band.

    Parameters
    ----------
    spectrum : str
        One of :data:`SPECTRA`.
    wavelength_band : (float, float)
        Shortest and longest wavelength kept (m).
    level : float
        Amplitude factor (the PSD is multiplied by level²).

    Returns
    -------
    var_v, var_c : float
        Variances of the vertical profile and of the cross-level (m²).
    """
    _check_spectrum(spectrum)
    lo, hi = _band_limits(wavelength_band)
    out = []
    for i in range(2):
        # Integrate in log Ω: the spectra span decades, so this keeps quad accurate.
        val, _ = integrate.quad(
            lambda u: spectrum_psd(spectrum, np.exp(u))[i] * np.exp(u),
            math.log(lo), math.log(hi), limit=200, epsabs=0.0, epsrel=1e-10,
        )
        out.append(val * level**2)
    return out[0], out[1]


# --------------------------------------------------------------------------------------------
# Profile object
# --------------------------------------------------------------------------------------------

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class RailProfile:
    """Rail heights along the track and their slopes.

    Attributes
    ----------
    start : float
        Distance s (m) of wheelset 1 at t = 0.
    length : float
        Covered distance (m): valid s is [0, length]. ``math.inf`` for the periodic input,
        which is defined for every finite s (also s < 0).
    description : str
        Human-readable origin of the profile (for logs and manifests).
    evaluator : callable
        s (m) → (z_r, z_l, dz_r/ds, dz_l/ds); use :meth:`evaluate`, which checks the range.
    """

    start: float
    length: float
    description: str
    evaluator: Evaluator = field(repr=False, compare=False)

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rail heights and slopes at distances s.

        Parameters
        ----------
        s : array_like
            Distances along the track (m).

        Returns
        -------
        z_r, z_l : ndarray
            Right and left rail heights (m, positive up), shaped like ``s``.
        dz_r, dz_l : ndarray
            Their exact derivatives d/ds of the same interpolant (m/m).

        Raises
        ------
        TrackError
            s not finite, or outside [0, length] for a finite profile.
        """
        s = np.asarray(s, dtype=float)
        if s.size and not np.all(np.isfinite(s)):
            raise TrackError("track distances must be finite")
        if s.size and math.isfinite(self.length):
            # Tolerate round-off of start + V·t at the ends, then clip onto the profile.
            tol = 1e-9 * max(1.0, self.length)
            lo, hi = float(s.min()), float(s.max())
            if lo < -tol or hi > self.length + tol:
                raise TrackError(
                    f"track '{self.description}' covers s = 0–{self.length:.3f} m, "
                    f"asked for s = {lo:.3f}–{hi:.3f} m"
                )
            s = np.clip(s, 0.0, self.length)
        zr, zl, dzr, dzl = self.evaluator(s)
        return np.asarray(zr), np.asarray(zl), np.asarray(dzr), np.asarray(dzl)

    def with_start(self, start: float) -> "RailProfile":
        """A copy with another wheelset-1 starting distance ``start`` (m)."""
        start = float(start)
        if not math.isfinite(start):
            raise TrackError(f"start must be finite, got {start!r}")
        return dataclasses.replace(self, start=start)


@numba.njit(cache=True)
def _hermite_kernel(s, h, nodes, zr, zl, dzr, dzl):  # pragma: no cover - compiled
    # nodes[:, 0:2] = rail heights, nodes[:, 2:4] = slopes, on the grid s_i = i·h.
    last = nodes.shape[0] - 2
    for j in range(s.size):
        x = s[j] / h
        i = min(max(int(np.floor(x)), 0), last)
        t = x - i
        for k in range(2):
            y0 = nodes[i, k]
            m0 = nodes[i, k + 2] * h
            m1 = nodes[i + 1, k + 2] * h
            dy = nodes[i + 1, k] - y0
            c2 = 3.0 * dy - 2.0 * m0 - m1
            c3 = m0 + m1 - 2.0 * dy
            val = y0 + t * (m0 + t * (c2 + t * c3))
            der = (m0 + t * (2.0 * c2 + 3.0 * t * c3)) / h
            if k == 0:
                zr[j] = val
                dzr[j] = der
            else:
                zl[j] = val
                dzl[j] = der


class _HermiteGrid:
    """Cubic Hermite interpolant on a uniform grid from node values and exact node slopes.

    With exact slopes the error is ~(Ωh)⁴/384 (2.5e-5 relative at 20 points per wavelength)
    and value and derivative come from one C¹ piecewise cubic, so ẇ is exactly dw/dt.
    Compiled with numba: 4 wheelsets × 400k times × 2 rails take ~20 ms of compute (numpy
    took 0.2–1 s, too close to the 1 s budget).
    """

    def __init__(self, spacing: float, z: np.ndarray, dz: np.ndarray) -> None:
        # z, dz: (n_nodes, 2) = right and left rail
        self.h = float(spacing)
        self.nodes = np.ascontiguousarray(np.column_stack((z, dz)), dtype=np.float64)

    def __call__(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        flat = np.ascontiguousarray(s, dtype=np.float64).ravel()
        out = [np.empty_like(flat) for _ in range(4)]
        _hermite_kernel(flat, self.h, self.nodes, *out)
        zr, zl, dzr, dzl = (a.reshape(s.shape) for a in out)
        return zr, zl, dzr, dzl


# --------------------------------------------------------------------------------------------
# Random profile
# --------------------------------------------------------------------------------------------

def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise TrackError(f"{name} must be finite and > 0, got {value!r}")
    return value


def _nonneg(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise TrackError(f"{name} must be finite and >= 0, got {value!r}")
    return value


def _random_lines(
    rng: np.random.Generator, amp: np.ndarray, omega: np.ndarray, m: int, n_nodes: int
) -> tuple[np.ndarray, np.ndarray]:
    """Σ_k amp_k·cos(Ω_k s + φ_k) and its s-derivative on the first n_nodes grid points."""
    phase = rng.uniform(0.0, 2 * math.pi, size=amp.size)
    # irfft(X)_j = (2/m)·Re Σ X_k e^{2πikj/m} for 0 < k < m/2, so X_k = (m/2)·amp_k·e^{iφ_k}.
    spec = 0.5 * m * amp * np.exp(1j * phase)
    z = sfft.irfft(spec, n=m)[:n_nodes]
    dz = sfft.irfft(1j * omega * spec, n=m)[:n_nodes]
    return z, dz


def _line_amplitudes(spectrum: str, level: float, m: int, spacing: float, lo: float,
                     hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """FFT lines Ω_k (rad/m) of a period of m nodes and the cosine amplitudes (m) of the
    vertical profile and the cross-level: √(2·level²·S(Ω_k)·w_k), w_k the part of the line's
    cell inside the band [lo, hi] (rad/m)."""
    d_om = 2 * math.pi / (m * spacing)
    omega = d_om * np.arange(m // 2 + 1)
    weight = np.clip(np.minimum(omega + d_om / 2, hi) - np.maximum(omega - d_om / 2, lo), 0.0, None)
    weight[0] = 0.0
    if m % 2 == 0:
        weight[-1] = 0.0  # the Nyquist line is real-only; it is far outside any allowed band
    keep = weight > 0
    s_v = np.zeros_like(omega)
    s_c = np.zeros_like(omega)
    s_v[keep], s_c[keep] = spectrum_psd(spectrum, omega[keep])
    return omega, level * np.sqrt(2.0 * s_v * weight), level * np.sqrt(2.0 * s_c * weight)


def _fade_in(z: np.ndarray, dz: np.ndarray, x: np.ndarray, start: float,
             taper: float) -> tuple[np.ndarray, np.ndarray]:
    """w·z and its exact slope w′z + w z′, with the C¹ cosine taper w from 0 at ``start`` to 1
    at ``start + taper`` (m)."""
    u = np.clip((x - start) / taper, 0.0, 1.0)
    w = 0.5 * (1 - np.cos(math.pi * u))
    dw = np.where((u > 0) & (u < 1), 0.5 * math.pi / taper * np.sin(math.pi * u), 0.0)
    return w * z, dw * z + w * dz


@dataclass(frozen=True)
class LinePair:
    """Two independent random lines on one grid of ``spacing`` m (heights and slopes), with the
    checked inputs they were drawn from and the band's wavelengths (m)."""

    first: np.ndarray
    first_slope: np.ndarray
    second: np.ndarray
    second_slope: np.ndarray
    length: float
    level: float
    spacing: float
    start: float
    wavelengths: tuple[float, float]


def random_line_pair(spectrum: str, length: float, level: float, wavelength_band: tuple[float, float],
                     spacing: float, taper: float, start: float,
                     line_amplitudes: Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]],
                     streams: Callable[[], tuple[np.random.Generator, np.random.Generator]]) -> LinePair:
    """The checks, grid, random lines and fade-in every random profile shares (vertical and
    cross-level here, alignment and gauge in :mod:`railmr_mj.model.track_lateral`):
    ``line_amplitudes(spectrum, level, m, spacing, lo, hi)`` gives the lines and their two
    amplitudes, ``streams()`` the two random generators (called after the input checks)."""
    _check_spectrum(spectrum)
    length = _positive("length", length)
    level = _nonneg("level", level)
    spacing = _positive("spacing", spacing)
    taper = _nonneg("taper", taper)
    start = _nonneg("start", start)
    lo, hi = _band_limits(wavelength_band)
    lam_min, lam_max = 2 * math.pi / hi, 2 * math.pi / lo
    if spacing > lam_min / 4:
        raise TrackError(
            f"spacing {spacing} m is too coarse for the shortest wavelength {lam_min} m "
            f"(need spacing <= {lam_min / 4} m)"
        )
    rng_1, rng_2 = streams()
    if length / spacing > MAX_NODES:  # (an absurd vehicle length, say): refused, not an overflow
        raise TrackError(f"the random track would be {length:.3g} m long at {spacing:g} m spacing, "
                         f"more than {MAX_NODES:.0e} nodes: check the vehicle's lengths and the duration")
    n_nodes = int(math.ceil(length / spacing - 1e-9)) + 1  # last node at or beyond length
    # A long period keeps the low end of the band finely resolved even for short runs.
    m = sfft.next_fast_len(max(n_nodes, int(math.ceil(10 * lam_max / spacing))), real=True)
    omega, amp_1, amp_2 = line_amplitudes(spectrum, level, m, spacing, lo, hi)
    u, du = _random_lines(rng_1, amp_1, omega, m, n_nodes)
    w, dw = _random_lines(rng_2, amp_2, omega, m, n_nodes)
    if taper > 0:
        x = spacing * np.arange(n_nodes)
        u, du = _fade_in(u, du, x, start, taper)
        w, dw = _fade_in(w, dw, x, start, taper)
    return LinePair(u, du, w, dw, length, level, spacing, start, (lam_min, lam_max))



def random_profile(
    spectrum: str,
    length: float,
    seed: int,
    level: float = 1.0,
    wavelength_band: tuple[float, float] = (1.0, 200.0),
    spacing: float = 0.05,
    taper: float = 20.0,
    start: float = 0.0,
) -> RailProfile:
    """Random rail profile from a named spectrum, vertical profile and cross-level independent.

    zv and c are sums of cosines on the FFT lines Ω_k = 2πk/P of a period P ≥ max(length,
    10·λ_max), amplitude √(2·level²·S(Ω_k)·w_k) (w_k = the part of the line's cell inside the
    band, so the variance is ∫ S dΩ over the band) and uniform random phases; zv and c draw
    their phases from two independent streams spawned from ``np.random.default_rng(seed)``.
    Values and exact slopes on a grid of ``spacing`` feed a C¹ cubic Hermite interpolant.
    Rails: z_r = zv + c/2, z_l = zv − c/2 (m, positive up).

    The vehicle stands on level track: the input is zero on [0, start] (where the wheelsets
    are at t = 0) and fades in with the C¹ cosine taper w = ½(1 − cos(π(s − start)/taper))
    over [start, start + taper]; slopes are d(w·z)/ds = w′z + w z′, so they stay exact.
    ``taper = 0`` disables both (the raw random profile everywhere).

    Parameters
    ----------
    spectrum : str
        One of :data:`SPECTRA`.
    length : float
        Covered distance (m); valid s is [0, length].
    seed : int
        Seed of ``np.random.default_rng``; same seed → identical profile.
    level : float
        Amplitude factor (PSD × level²), >= 0.
    wavelength_band : (float, float)
        Shortest and longest wavelength kept (m).
    spacing : float
        Grid spacing (m), at most a quarter of the shortest wavelength.
    taper : float
        Fade-in distance (m).
    start : float
        Distance of wheelset 1 at t = 0 (m); pass ``wheelset_offsets(vehicle)[-1]`` so that
        the rearmost wheelset starts on the profile, or use :func:`random_track_for_run`.

    Returns
    -------
    RailProfile
    """
    def streams() -> list[np.random.Generator]:  # independent streams for zv and c
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise TrackError(f"seed must be an integer, got {seed!r}")
        return np.random.default_rng(int(seed)).spawn(2)

    lines = random_line_pair(spectrum, length, level, wavelength_band, spacing, taper, start,
                             _line_amplitudes, streams)
    zv, dzv, c, dc = lines.first, lines.first_slope, lines.second, lines.second_slope
    length, level, spacing, start = lines.length, lines.level, lines.spacing, lines.start
    lam_min, lam_max = lines.wavelengths

    z = np.column_stack((zv + 0.5 * c, zv - 0.5 * c))
    dz = np.column_stack((dzv + 0.5 * dc, dzv - 0.5 * dc))
    desc = (
        f"random {spectrum} x{level:g}, seed {int(seed)}, wavelengths {lam_min:g}-{lam_max:g} m, "
        f"{length:g} m"
    )
    return RailProfile(start=start, length=length, description=desc,
                       evaluator=_HermiteGrid(spacing, z, dz))


def random_track_for_run(
    spectrum: str,
    duration: float,
    vehicle: VehicleParams,
    seed: int,
    level: float = 1.0,
    **kw: float | tuple[float, float],
) -> RailProfile:
    """Random profile long enough for a run of ``duration`` s, with all wheelsets on it.

    Sets ``length = required_length(duration, vehicle)`` and ``start = 2(b + l)`` (wheelset 4
    at s = 0 at t = 0). Extra keywords go to :func:`random_profile` (wavelength_band,
    spacing, taper).

    Parameters
    ----------
    spectrum : str
        One of :data:`SPECTRA`.
    duration : float
        Simulated time (s).
    vehicle : VehicleParams
        Supplies V (m/s), b and l (m).
    seed : int
        Random seed.
    level : float
        Amplitude factor (PSD × level²).

    Returns
    -------
    RailProfile
    """
    return random_profile(
        spectrum, required_length(duration, vehicle), seed, level=level,
        start=float(wheelset_offsets(vehicle)[-1]), **kw,
    )


# --------------------------------------------------------------------------------------------
# Periodic rail-joint input (Equations 24–25)
# --------------------------------------------------------------------------------------------

def periodic_profile(track: PeriodicTrackParams) -> RailProfile:
    """Rail-joint input of Equation 24 on both rails, z_r = z_l, with its analytic slope.

    z(s) = (4A/π)·[(1/3)cos Ωs − (1/15)cos 2Ωs + (1/35)cos 3Ωs],  Ω = 2π/L.

    ``start = 0``, so wheelset 1 sees Equation 24 with x = s = V·t; ``length = inf`` and the
    input is defined for every finite s, so wheelsets 2–4 see z_1(t − τ_j) (Equation 25)
    from t = 0 on. Note z(0) = (4A/π)·0.295 ≠ 0: the paper's input starts with a step.

    Parameters
    ----------
    track : PeriodicTrackParams
        ``amplitude`` A (m) and ``rail_length`` L (m).

    Returns
    -------
    RailProfile
    """
    amp = _nonneg("periodic amplitude", track.amplitude)
    rail = _positive("rail_length", track.rail_length)
    om = 2 * math.pi / rail
    c0 = 4 * amp / math.pi

    def evaluator(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        x = om * s
        z = c0 * (np.cos(x) / 3 - np.cos(2 * x) / 15 + np.cos(3 * x) / 35)
        dz = c0 * om * (-np.sin(x) / 3 + 2 * np.sin(2 * x) / 15 - 3 * np.sin(3 * x) / 35)
        return z, z.copy(), dz, dz.copy()

    desc = f"periodic rail joints A = {amp:g} m, L = {rail:g} m (Eq. 24)"
    return RailProfile(start=0.0, length=math.inf, description=desc, evaluator=evaluator)


# --------------------------------------------------------------------------------------------
# Measured profile
# --------------------------------------------------------------------------------------------

CSV_HEADER = ("distance_m", "z_right_m", "z_left_m")
CSV_LATERAL_COLUMNS = ("y_right_m", "y_left_m")
"""Optional columns after :data:`CSV_HEADER`: the rails' lateral positions (m, positive left),
read by :mod:`railmr_mj.model.track_lateral`; the vertical profile ignores them."""

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "mm": 1000.0}
"""Units a track CSV may be written in (``--length-unit``, for all three columns): each with
the number of them in a metre. The values are divided by it, so a millimetre file of values
exact in binary (whole millimetres) reads as exactly the metre file."""

# Plausibility of a measured irregularity profile (in metres, before --level). The roughest
# standard track, FRA class 1 at its own amplitude, reaches 0.12 m and 3.0 % over 5 km
# (1–200 m wavelengths); twice that is no rail irregularity, while a file in millimetres read
# as metres is 1000× off (heights), or its slopes are (heights in mm, distances in m).
MAX_CSV_AMPLITUDE = 0.25  # m: largest |rail height| of a measured profile
MAX_CSV_SLOPE = 0.05  # m/m: largest |Δz/Δs| between rows


def _csv_rows(path: Path) -> list[list[float]]:
    """The validated data rows [distance (m), z_right (m), z_left (m)] of a track CSV, followed by
    [y_right, y_left] (m) when the header has the optional lateral columns (docs/model.md §4.10)."""
    try:
        text = read_bounded(path, MAX_CSV_BYTES, "track file", TrackError).decode("utf-8-sig")
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except FileNotFoundError:
        raise TrackError(f"track file not found: {path}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise TrackError(f"{path}: not a CSV text file ({clip(exc)})") from None
    numbered = [(i + 1, r) for i, r in enumerate(rows) if any(cell.strip() for cell in r)]
    if not numbered:
        raise TrackError(f"{path}: empty file (expected header {','.join(CSV_HEADER)})")
    _, header = numbered[0]
    names = tuple(cell.strip() for cell in header)
    if names not in (CSV_HEADER, CSV_HEADER + CSV_LATERAL_COLUMNS):
        raise TrackError(
            f"{path}: header must be '{','.join(CSV_HEADER)}' (optionally followed by "
            f"',{','.join(CSV_LATERAL_COLUMNS)}'), got '{clip(','.join(header))}'"
        )
    data: list[list[float]] = []
    for line, row in numbered[1:]:
        values = _csv_values(path, line, row, names)
        if data and values[0] <= data[-1][0]:
            raise TrackError(
                f"{path}: line {line}: distance_m {values[0]:g} is not greater than the previous "
                f"{data[-1][0]:g} (must be strictly increasing)"
            )
        data.append(values)
    if len(data) < 4:
        raise TrackError(f"{path}: {len(data)} data rows, need at least 4")
    return data


def _csv_values(path: Path, line: int, row: list[str],
                names: tuple[str, ...] = CSV_HEADER) -> list[float]:
    if len(row) != len(names):
        raise TrackError(f"{path}: line {line}: expected {len(names)} columns, got {len(row)}")
    values = []
    for name, cell in zip(names, row):
        try:
            v = float(cell)
        except ValueError:
            raise TrackError(f"{path}: line {line}: {name} '{cell.strip()}' is not a number") from None
        if not math.isfinite(v):
            raise TrackError(f"{path}: line {line}: {name} is {cell.strip()} (must be finite)")
        values.append(v)
    return values


def _check_unit(length_unit: str) -> float:
    if length_unit not in LENGTH_UNITS:
        raise TrackError(unknown_name("length unit", length_unit, LENGTH_UNITS))
    return LENGTH_UNITS[length_unit]


def csv_rows_m(path: str | Path, length_unit: str = "m") -> np.ndarray:
    """The data rows of a track CSV in metres, shape (n, 3): distance, z_right, z_left (the
    optional lateral columns are left out: :func:`csv_table_m` has them).

    Parameters
    ----------
    path : str or Path
        The CSV file (header ``distance_m,z_right_m,z_left_m``, optionally ``,y_right_m,y_left_m``).
    length_unit : {"m", "mm"}
        Unit of every column in the file (:data:`LENGTH_UNITS`).
    """
    arr = csv_table_m(path, length_unit)
    return arr if arr.shape[1] == len(CSV_HEADER) else np.ascontiguousarray(arr[:, :len(CSV_HEADER)])


def csv_table_m(path: str | Path, length_unit: str = "m") -> np.ndarray:
    """Every data column of a track CSV in metres, shape (n, 3), or (n, 5) with the optional
    lateral columns ``y_right_m,y_left_m`` (:data:`CSV_LATERAL_COLUMNS`, docs/model.md §4.10).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    length_unit : {"m", "mm"}
        Unit of every column in the file (:data:`LENGTH_UNITS`).
    """
    per_metre = _check_unit(length_unit)
    arr = np.asarray(_csv_rows(Path(path)))
    return arr if per_metre == 1.0 else arr / per_metre


def check_csv_plausible(path: str | Path, rows_m: np.ndarray, length_unit: str = "m") -> None:
    """Refuse rows (m) no rail irregularity has: heights above :data:`MAX_CSV_AMPLITUDE` or
    slopes above :data:`MAX_CSV_SLOPE`, with a message naming units as the likely cause.

    Slopes come first: heights in millimetres against distances in metres are off in both,
    and only the slope says which mix it is.
    """
    check_columns_plausible(path, rows_m[:, 0], rows_m[:, 1:], MAX_CSV_SLOPE, MAX_CSV_AMPLITUDE,
                            length_unit, ("rail slopes", "heights", "rail heights",
                                          "all three columns, so give them in one unit"))


def check_columns_plausible(path: str | Path, distance: np.ndarray, values: np.ndarray,
                            max_slope: float, max_amplitude: float, length_unit: str,
                            words: tuple[str, str, str, str]) -> None:
    """Refuse columns ``values`` (m, against ``distance`` in m) steeper than ``max_slope`` (m/m)
    or larger than ``max_amplitude`` (m), slopes first, in one line naming units as the likely
    cause. ``words``: (the slopes, the values, the values with their noun, what --length-unit
    applies to), so that heights and lateral positions are each named as what they are."""
    slopes, things, named, applies = words
    name = Path(path).name
    slope = float(np.max(np.abs(np.diff(values, axis=0)) / np.diff(distance)[:, None]))
    if slope > max_slope:
        raise TrackError(
            f"{name}: {slopes} up to {100 * slope:.3g} % between rows, beyond any rail "
            f"irregularity ({100 * max_slope:g} %): the {things} look like millimetres against "
            f"distances in metres; --length-unit applies to {applies}")
    amplitude = float(np.max(np.abs(values)))
    if amplitude > max_amplitude:
        hint = ("looks like millimetres: pass --length-unit mm" if length_unit == "m" else
                f"even read in {length_unit}: check the file's units")
        raise TrackError(f"{name}: {named} up to {amplitude:.4g} m, beyond any rail irregularity "
                         f"({max_amplitude:g} m); the file {hint}")


def csv_profile(path: str | Path, vehicle: VehicleParams | None = None, level: float = 1.0,
                length_unit: str = "m") -> RailProfile:
    """Measured rail profile from CSV, interpolated by a C² cubic spline with its derivative.

    The file has the header ``distance_m,z_right_m,z_left_m`` and at least 4 data rows with
    finite numbers and strictly increasing distance (heights positive up), all in
    ``length_unit``; optional lateral columns ``y_right_m,y_left_m`` after them are checked
    like the others and otherwise ignored here (:func:`railmr_mj.model.track_lateral.csv_lateral_profile`
    reads them). Profile coordinates are shifted so that s = distance − (first distance);
    ``length`` is the distance spanned (m). The rows must be a plausible irregularity
    (:func:`check_csv_plausible`).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    vehicle : VehicleParams, optional
        If given, ``start = 2(b + l)`` so the rearmost wheelset starts on the first row;
        otherwise ``start = 0`` (place it later with :meth:`RailProfile.with_start`).
    level : float
        Factor on the rail heights (>= 0), as ``level`` is on a random track's amplitude.
    length_unit : {"m", "mm"}
        Unit of all three columns (:data:`LENGTH_UNITS`).

    Returns
    -------
    RailProfile

    Raises
    ------
    TrackError
        File missing or unreadable, wrong header or column count, non-numeric or non-finite
        value, distance not strictly increasing, fewer than 4 rows, implausible heights or
        slopes (the message names units), unknown length unit, level < 0.
    """
    path = Path(path)
    level = _nonneg("level", level)
    arr = csv_rows_m(path, length_unit)
    check_csv_plausible(path, arr, length_unit)
    if level != 1.0:  # --level on a CSV scales its heights (× 1 leaves the file's values exact)
        arr = np.column_stack((arr[:, 0], level * arr[:, 1:]))
    s0 = arr[0, 0]
    spline = CubicSpline(arr[:, 0] - s0, arr[:, 1:], axis=0)
    slope = spline.derivative()

    def evaluator(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        z, dz = spline(s), slope(s)
        return z[..., 0], z[..., 1], dz[..., 0], dz[..., 1]

    start = float(wheelset_offsets(vehicle)[-1]) if vehicle is not None else 0.0
    length = float(arr[-1, 0] - s0)
    desc = f"measured {path.name} ({len(arr)} rows, {length:g} m from distance {s0:g} m)"
    if length_unit != "m":
        desc += f", read in {length_unit}"
    if level != 1.0:
        desc += f", heights x{level:g}"
    return RailProfile(start=start, length=length, description=desc, evaluator=evaluator)


# --------------------------------------------------------------------------------------------
# Wheelsets
# --------------------------------------------------------------------------------------------

def wheelset_offsets(vehicle: VehicleParams) -> np.ndarray:
    """Distances (m) of wheelsets 1–4 behind wheelset 1: [0, 2b, 2l, 2(b + l)].

    Wheelsets 1, 2 are on the leading truck, 3, 4 on the trailing truck, front to rear.
    """
    b, l = vehicle.b, vehicle.l
    return np.array([0.0, 2 * b, 2 * l, 2 * (b + l)])


def required_length(duration: float, vehicle: VehicleParams, margin: float = 1.0) -> float:
    """Profile length (m) for a run of ``duration`` s: V·duration + 2(b + l) + margin.

    Parameters
    ----------
    duration : float
        Simulated time (s), >= 0.
    vehicle : VehicleParams
        Supplies V (m/s), b and l (m).
    margin : float
        Extra metres beyond the last point reached (m), >= 0.
    """
    duration = _nonneg("duration", duration)
    margin = _nonneg("margin", margin)
    return vehicle.V * duration + float(wheelset_offsets(vehicle)[-1]) + margin


def wheelset_inputs(
    profile: RailProfile, t: np.ndarray, vehicle: VehicleParams
) -> tuple[np.ndarray, np.ndarray]:
    """Rail inputs under the four wheelsets and their time derivatives.

    Wheelset j is at s_j(t) = profile.start + V·t − offset_j, so z_j(t) = z_1(t − τ_j) with
    τ = (2b, 2l, 2(b + l))/V exactly (Equation 25), and ẇ = V·dz/ds.

    Parameters
    ----------
    profile : RailProfile
        The track.
    t : array_like
        Times (s), 1-D.
    vehicle : VehicleParams
        Supplies V (m/s), b and l (m).

    Returns
    -------
    w1 : ndarray, shape (len(t), 8)
        Rail heights (m) in the order [z1r z1l z2r z2l z3r z3l z4r z4l].
    w1_dot : ndarray, shape (len(t), 8)
        Their time derivatives (m/s), same order.

    Raises
    ------
    TrackError
        A wheelset before the start or beyond the end of a finite profile (the message says
        how much track is covered and how much the run needs).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise TrackError(f"t must be a 1-D array of times, got shape {t.shape}")
    if t.size and not np.all(np.isfinite(t)):
        raise TrackError("times must be finite")
    v = vehicle.V
    offsets = wheelset_offsets(vehicle)
    s = profile.start + v * t[:, None] - offsets[None, :]
    if t.size and math.isfinite(profile.length):
        tol = 1e-9 * max(1.0, profile.length)
        if s.min() < -tol:
            raise TrackError(
                f"track '{profile.description}': wheelset 4 is {-s.min():.3f} m before the start "
                f"of the profile at t = {t.min():g} s; the run needs start >= "
                f"{offsets[-1] - v * t.min():.3f} m (profile start is {profile.start:g} m)"
            )
        if s.max() > profile.length + tol:
            raise TrackError(
                f"track '{profile.description}' covers {profile.length:.3f} m but the run needs "
                f"{s.max():.3f} m (start {profile.start:g} m + V·t = {v * t.max():.3f} m); "
                f"use required_length(duration, vehicle)"
            )
    zr, zl, dzr, dzl = profile.evaluate(s)
    n = t.size
    w = np.empty((n, 8))
    wd = np.empty((n, 8))
    w[:, 0::2], w[:, 1::2] = zr, zl
    wd[:, 0::2], wd[:, 1::2] = v * dzr, v * dzl
    return w, wd
