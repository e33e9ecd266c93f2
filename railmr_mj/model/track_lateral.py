"""Lateral track input: alignment and gauge, the rails' lateral positions and the wheelset inputs.

docs/model.md §4.10. The lateral counterpart of :mod:`railmr_mj.model.track`, beside it and
independent of it: the vertical profile, its numbers and its random streams are untouched. One
job: turn a track description into the rails' lateral positions y_r(s), y_l(s) and their
slopes, and sample them at the four wheelsets for the full (lateral) model.

Conventions (SI throughout)
---------------------------
* s (m) is distance along the track; y (m) is lateral and positive LEFT (docs/model.md §1, the
  frame of the lateral model): y_r and y_l are each rail's deviation from its nominal place.
* Alignment a (the mean lateral position of the two rails) and gauge irregularity g (the gauge
  minus nominal, widening positive) combine as ``y_l = a + g/2``, ``y_r = a − g/2``, so
  ``a = (y_l + y_r)/2`` and ``g = y_l − y_r`` (a wider gauge moves the left rail left, the
  right rail right).
* Spectra are one-sided PSDs in m²/(rad/m) of Ω = 2π/λ (rad/m), σ² = ∫₀^∞ S dΩ: the convention
  of the vertical spectra, whose constants these tables share (track.py's docstring).

Spectra and sources
-------------------
FRA classes 1–6, in the k·A·Ωs·Ωc form of the vertical ones (Garg & Dukkipati 1984, the table
that track.py's FRA_CLASSES comes from, which also lists A_a)::

    S_a(Ω) = k·A_a·Ωc² / (Ω²·(Ω² + Ωc²))                      alignment
    S_g(Ω) = 4·k·A_v·Ωc² / ((Ω² + Ωc²)·(Ω² + Ωs²))             gauge (the cross-level's form)

with track.py's k = 0.25, Ωc = 0.8245 rad/m, A_v and Ωs, and per class A_a (cm²·rad/m):

    class   1       2       3       4       5       6
    A_a     3.3634  1.2107  0.4128  0.3027  0.0762  0.0339

ORE/ERRI B176 low and high, the German high-speed spectra of which track.py's ``erri-low`` and
``erri-high`` are the vertical part (same Ωc, Ωr, Ωs)::

    S_a(Ω) = A_a·Ωc² / ((Ω² + Ωr²)·(Ω² + Ωc²))
    S_g(Ω) = A_g·Ωc²·Ω² / ((Ω² + Ωr²)·(Ω² + Ωc²)·(Ω² + Ωs²))

with A_a = 2.119e-7 (low), 6.125e-7 m·rad (high) and A_g = 5.32e-8 (low), 1.032e-7 m·rad (high).
S_g is the PSD of a gauge *length* (no b² divides it, unlike the cross-level angle).

Verification status (public implementations read here): confirmed by two independent sources
are the ERRI/German alignment form and A_a low/high (with Ωc = 0.8246, Ωr = 0.0206 rad/m). Not
confirmed by a second source: the FRA A_a of classes 1–5 (class 6 equals A_v, as track.py's
class-6 check found), the FRA gauge being the cross-level's formula, and the German A_g. The
paper reproduction is vertical and uses none of them.

Seeding: the vertical profile draws its phases from children 0 (zv) and 1 (c) of
``np.random.SeedSequence(seed)`` (``default_rng(seed).spawn(2)``); alignment and gauge draw
theirs from children 2 and 3 of the same sequence (:func:`lateral_seed_sequences`), so the four
streams are independent and the vertical stream of a seed is what it was.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import integrate
from scipy.interpolate import CubicSpline

from railmr_mj.model.params import VehicleParams
from railmr_mj.model.track import (
    CM2_TO_M2,
    CSV_LATERAL_COLUMNS,
    ERRI_OMEGA_C,
    ERRI_OMEGA_R,
    ERRI_OMEGA_S,
    FRA_CLASSES,
    FRA_K,
    FRA_OMEGA_C,
    SPECTRA,
    Evaluator,
    RailProfile,
    TrackError,
    _band_limits,
    _check_spectrum,
    _HermiteGrid,
    _nonneg,
    check_columns_plausible,
    check_csv_plausible,
    csv_table_m,
    random_line_pair,
    required_length,
    wheelset_inputs,
    wheelset_offsets,
)

__all__ = [
    "LATERAL_SPECTRA",
    "FRA_ALIGNMENT_A",
    "ERRI_ALIGNMENT_A",
    "ERRI_GAUGE_A",
    "MAX_CSV_LATERAL_AMPLITUDE",
    "MAX_CSV_LATERAL_SLOPE",
    "lateral_spectrum_psd",
    "lateral_band_variance",
    "lateral_seed_sequences",
    "LateralProfile",
    "LateralInputs",
    "random_lateral_profile",
    "random_lateral_track_for_run",
    "csv_lateral_profile",
    "check_csv_lateral_plausible",
    "lateral_profile_for_run",
    "lateral_wheelset_inputs",
]

# --------------------------------------------------------------------------------------------
# Spectra
# --------------------------------------------------------------------------------------------

LATERAL_SPECTRA: tuple[str, ...] = SPECTRA
"""Every vertical spectrum has its lateral pair, under the same name."""

# cm²·rad/m (×CM2_TO_M2 → m²·rad/m) per FRA class, Garg & Dukkipati 1984 (classes 1–5 unconfirmed)
FRA_ALIGNMENT_A: dict[int, float] = {1: 3.3634, 2: 1.2107, 3: 0.4128, 4: 0.3027, 5: 0.0762, 6: 0.0339}
ERRI_ALIGNMENT_A = {"erri-low": 2.119e-7, "erri-high": 6.125e-7}  # m·rad, ERRI B176 / German spectra
ERRI_GAUGE_A = {"erri-low": 5.32e-8, "erri-high": 1.032e-7}  # m·rad, German spectra (unconfirmed)

# The lateral stream's place in the run seed's SeedSequence: children 0, 1 are the vertical ones.
_ALIGNMENT_CHILD, _GAUGE_CHILD = 2, 3


def lateral_spectrum_psd(name: str, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSDs of alignment and gauge irregularity of a named standard spectrum.

    Parameters
    ----------
    name : str
        One of :data:`LATERAL_SPECTRA` (the names of ``track.SPECTRA``).
    omega : array_like
        Spatial angular frequency Ω = 2π/λ (rad/m), every value finite and > 0.

    Returns
    -------
    S_a, S_g : ndarray
        One-sided PSDs in m²/(rad/m) of the alignment a = (y_l + y_r)/2 and of the gauge
        irregularity g = y_l − y_r, shaped like ``omega``; σ² = ∫₀^∞ S dΩ.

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
        cls = int(name[3:])
        a_v, om_s = FRA_CLASSES[cls]
        oc2 = FRA_OMEGA_C**2
        s_a = FRA_K * FRA_ALIGNMENT_A[cls] * CM2_TO_M2 * oc2 / (w2 * (w2 + oc2))
        s_g = 4.0 * FRA_K * a_v * CM2_TO_M2 * oc2 / ((w2 + oc2) * (w2 + om_s**2))
    else:
        oc2, or2, os2 = ERRI_OMEGA_C**2, ERRI_OMEGA_R**2, ERRI_OMEGA_S**2
        s_a = ERRI_ALIGNMENT_A[name] * oc2 / ((w2 + or2) * (w2 + oc2))
        s_g = ERRI_GAUGE_A[name] * oc2 * w2 / ((w2 + or2) * (w2 + oc2) * (w2 + os2))
    return s_a, s_g


def lateral_band_variance(
    spectrum: str, wavelength_band: tuple[float, float] = (1.0, 200.0), level: float = 1.0
) -> tuple[float, float]:
    """Target variances ∫ S dΩ (m²) of alignment and gauge over a wavelength band (m), the PSD
    multiplied by level²."""
    _check_spectrum(spectrum)
    lo, hi = _band_limits(wavelength_band)
    out = []
    for i in range(2):
        # In log Ω, as track.band_variance: the spectra span decades.
        val, _ = integrate.quad(
            lambda u: lateral_spectrum_psd(spectrum, np.exp(u))[i] * np.exp(u),
            math.log(lo), math.log(hi), limit=200, epsabs=0.0, epsrel=1e-10,
        )
        out.append(val * level**2)
    return out[0], out[1]


def lateral_seed_sequences(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """The alignment and gauge streams of a run seed: children 2 and 3 of
    ``np.random.SeedSequence(seed)``, whose children 0 and 1 the vertical profile uses."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TrackError(f"seed must be an integer, got {seed!r}")
    base = np.random.SeedSequence(int(seed))
    return (np.random.SeedSequence(base.entropy, spawn_key=(_ALIGNMENT_CHILD,)),
            np.random.SeedSequence(base.entropy, spawn_key=(_GAUGE_CHILD,)))


# --------------------------------------------------------------------------------------------
# Profile and wheelset inputs
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LateralProfile:
    """Lateral rail positions along the track and their slopes.

    Attributes
    ----------
    start : float
        Distance s (m) of wheelset 1 at t = 0.
    length : float
        Covered distance (m): valid s is [0, length].
    description : str
        Human-readable origin of the profile.
    evaluator : callable
        s (m) → (y_r, y_l, dy_r/ds, dy_l/ds); use :meth:`evaluate`, which checks the range.
    """

    start: float
    length: float
    description: str
    evaluator: Evaluator = field(repr=False, compare=False)

    def rails(self) -> RailProfile:
        """The same positions as a :class:`RailProfile` (its range checks and wheelset delays);
        its "heights" are here the lateral positions y_r, y_l (m, positive left)."""
        return RailProfile(self.start, self.length, self.description, self.evaluator)

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(y_r, y_l, dy_r/ds, dy_l/ds) at distances s (m), checked as :meth:`RailProfile.evaluate`."""
        return self.rails().evaluate(s)

    def alignment_gauge(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Alignment a = (y_l + y_r)/2 and gauge irregularity g = y_l − y_r (m) at s (m)."""
        yr, yl, _, _ = self.evaluate(s)
        return 0.5 * (yl + yr), yl - yr

    def with_start(self, start: float) -> "LateralProfile":
        """A copy with another wheelset-1 starting distance ``start`` (m)."""
        return dataclasses.replace(self, start=self.rails().with_start(start).start)


@dataclass(frozen=True)
class LateralInputs:
    """Lateral rail positions under the four wheelsets and their rates: the full model's input.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times (s).
    y_right, y_left : ndarray, shape (n, 4)
        Right and left rail lateral positions (m, positive left) under wheelsets 1–4, front to
        rear; wheelset j sees wheelset 1's input delayed by offset_j/V (docs/model.md §4.5).
    y_right_dot, y_left_dot : ndarray, shape (n, 4)
        Their time derivatives (m/s), V·dy/ds.
    """

    t: np.ndarray
    y_right: np.ndarray
    y_left: np.ndarray
    y_right_dot: np.ndarray
    y_left_dot: np.ndarray

    @property
    def alignment(self) -> np.ndarray:
        """a = (y_l + y_r)/2 (m), shape (n, 4)."""
        return 0.5 * (self.y_left + self.y_right)

    @property
    def gauge(self) -> np.ndarray:
        """g = y_l − y_r (m, widening positive), shape (n, 4)."""
        return self.y_left - self.y_right

    @property
    def alignment_dot(self) -> np.ndarray:
        """da/dt (m/s), shape (n, 4)."""
        return 0.5 * (self.y_left_dot + self.y_right_dot)

    @property
    def gauge_dot(self) -> np.ndarray:
        """dg/dt (m/s), shape (n, 4)."""
        return self.y_left_dot - self.y_right_dot

    def stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and rates as (n, 8) arrays in the vertical input's order
        [y1r y1l y2r y2l y3r y3l y4r y4l] (docs/model.md §1.2)."""
        n = self.t.size
        y, yd = np.empty((n, 8)), np.empty((n, 8))
        y[:, 0::2], y[:, 1::2] = self.y_right, self.y_left
        yd[:, 0::2], yd[:, 1::2] = self.y_right_dot, self.y_left_dot
        return y, yd


def lateral_wheelset_inputs(profile: LateralProfile | None, t: np.ndarray,
                            vehicle: VehicleParams) -> LateralInputs:
    """Lateral rail inputs under the four wheelsets, with the delays of the vertical ones.

    Parameters
    ----------
    profile : LateralProfile or None
        The track's lateral positions; None is a track without lateral input (the rail-joint
        input, a CSV without lateral columns): every position and rate is zero.
    t : array_like
        Times (s), 1-D.
    vehicle : VehicleParams
        Supplies V (m/s), b and l (m).

    Returns
    -------
    LateralInputs

    Raises
    ------
    TrackError
        As :func:`railmr_mj.model.track.wheelset_inputs`: bad times, or a wheelset off the profile.
    """
    if profile is None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1:
            raise TrackError(f"t must be a 1-D array of times, got shape {t.shape}")
        if t.size and not np.all(np.isfinite(t)):
            raise TrackError("times must be finite")
        zero = np.zeros((t.size, 4))
        return LateralInputs(t, zero, zero.copy(), zero.copy(), zero.copy())
    w, wd = wheelset_inputs(profile.rails(), t, vehicle)
    return LateralInputs(np.asarray(t, dtype=float), w[:, 0::2].copy(), w[:, 1::2].copy(),
                         wd[:, 0::2].copy(), wd[:, 1::2].copy())


# --------------------------------------------------------------------------------------------
# Random profile
# --------------------------------------------------------------------------------------------

def _line_amplitudes(spectrum: str, level: float, m: int, spacing: float, lo: float,
                     hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """FFT lines Ω_k (rad/m) and the cosine amplitudes (m) of alignment and gauge, on the cells
    of track._line_amplitudes: √(2·level²·S(Ω_k)·w_k), w_k the line's cell inside [lo, hi]."""
    d_om = 2 * math.pi / (m * spacing)
    omega = d_om * np.arange(m // 2 + 1)
    weight = np.clip(np.minimum(omega + d_om / 2, hi) - np.maximum(omega - d_om / 2, lo), 0.0, None)
    weight[0] = 0.0
    if m % 2 == 0:
        weight[-1] = 0.0  # the Nyquist line is real-only; it is far outside any allowed band
    keep = weight > 0
    s_a = np.zeros_like(omega)
    s_g = np.zeros_like(omega)
    s_a[keep], s_g[keep] = lateral_spectrum_psd(spectrum, omega[keep])
    return omega, level * np.sqrt(2.0 * s_a * weight), level * np.sqrt(2.0 * s_g * weight)


def random_lateral_profile(
    spectrum: str,
    length: float,
    seed: int,
    level: float = 1.0,
    wavelength_band: tuple[float, float] = (1.0, 200.0),
    spacing: float = 0.05,
    taper: float = 20.0,
    start: float = 0.0,
) -> LateralProfile:
    """Random lateral rail positions from a named spectrum, alignment and gauge independent.

    The generator of :func:`railmr_mj.model.track.random_profile` with the lateral spectra: sums
    of cosines on the FFT lines of a period P ≥ max(length, 10·λ_max), amplitude
    √(2·level²·S(Ω_k)·w_k), uniform random phases from :func:`lateral_seed_sequences` (seed);
    values and exact slopes on a grid of ``spacing`` feed a C¹ cubic Hermite interpolant; zero
    on [0, start] and faded in over ``taper`` (m). Rails: y_l = a + g/2, y_r = a − g/2.

    Parameters
    ----------
    spectrum : str
        One of :data:`LATERAL_SPECTRA`.
    length : float
        Covered distance (m).
    seed : int
        The run seed: the same seed gives the same lateral profile, and the vertical profile of
        that seed is unchanged by it.
    level : float
        Amplitude factor (PSD × level²), >= 0: the vertical profile's level.
    wavelength_band : (float, float)
        Shortest and longest wavelength kept (m).
    spacing : float
        Grid spacing (m), at most a quarter of the shortest wavelength.
    taper : float
        Fade-in distance (m); 0 disables the fade-in.
    start : float
        Distance of wheelset 1 at t = 0 (m).

    Returns
    -------
    LateralProfile
    """
    lines = random_line_pair(spectrum, length, level, wavelength_band, spacing, taper, start,
                             _line_amplitudes, lambda: tuple(map(np.random.default_rng,
                                                                 lateral_seed_sequences(seed))))
    a, da, g, dg = lines.first, lines.first_slope, lines.second, lines.second_slope
    length, level, spacing, start = lines.length, lines.level, lines.spacing, lines.start
    lam_min, lam_max = lines.wavelengths

    y = np.column_stack((a - 0.5 * g, a + 0.5 * g))  # right, left
    dy = np.column_stack((da - 0.5 * dg, da + 0.5 * dg))
    desc = (
        f"random lateral {spectrum} x{level:g}, seed {int(seed)}, wavelengths {lam_min:g}-"
        f"{lam_max:g} m, {length:g} m"
    )
    return LateralProfile(start=start, length=length, description=desc,
                          evaluator=_HermiteGrid(spacing, y, dy))


def random_lateral_track_for_run(
    spectrum: str,
    duration: float,
    vehicle: VehicleParams,
    seed: int,
    level: float = 1.0,
    **kw: float | tuple[float, float],
) -> LateralProfile:
    """Random lateral profile for a run of ``duration`` s: the length and start of
    :func:`railmr_mj.model.track.random_track_for_run` (wheelset 4 at s = 0 at t = 0); extra
    keywords go to :func:`random_lateral_profile`."""
    return random_lateral_profile(
        spectrum, required_length(duration, vehicle), seed, level=level,
        start=float(wheelset_offsets(vehicle)[-1]), **kw,
    )


# --------------------------------------------------------------------------------------------
# Measured profile
# --------------------------------------------------------------------------------------------

# Plausibility of measured lateral positions (m, before --level), on track.py's rule (about twice
# what the roughest standard track reaches): FRA class 1 alignment and gauge at level 1 reach
# 0.18 m and 5.3 % over 5 km (1–200 m wavelengths, 4 seeds, rows every 0.25 m), rougher than its
# heights (A_a = 2.8·A_v), so the lateral bounds are their own. A file in millimetres read as
# metres is 1000× off in positions, or in slopes (positions in mm, distances in m).
MAX_CSV_LATERAL_AMPLITUDE = 0.4  # m: largest |rail lateral position| of a measured profile
MAX_CSV_LATERAL_SLOPE = 0.10  # m/m: largest |Δy/Δs| between rows


def check_csv_lateral_plausible(path: str | Path, table_m: np.ndarray, length_unit: str = "m") -> None:
    """Refuse lateral columns (table columns 3, 4, m) no rail irregularity has: positions above
    :data:`MAX_CSV_LATERAL_AMPLITUDE` or slopes above :data:`MAX_CSV_LATERAL_SLOPE`, naming
    units as the likely cause (one line), as ``track.check_csv_plausible`` does for heights."""
    check_columns_plausible(path, table_m[:, 0], table_m[:, 3:5], MAX_CSV_LATERAL_SLOPE,
                            MAX_CSV_LATERAL_AMPLITUDE, length_unit,
                            ("lateral rail slopes", "lateral positions", "lateral rail positions",
                             "all columns"))


def csv_lateral_profile(path: str | Path, vehicle: VehicleParams | None = None, level: float = 1.0,
                        length_unit: str = "m") -> LateralProfile | None:
    """The lateral rail positions of a measured track CSV, or None if it has no lateral columns.

    The file is the one :func:`railmr_mj.model.track.csv_profile` reads, with the optional
    columns ``y_right_m,y_left_m`` (m, positive left, in ``length_unit``) after
    ``distance_m,z_right_m,z_left_m``. Every column passes the same checks (finite numbers,
    strictly increasing distance, the column count on every row, plausible heights), and the
    lateral ones :func:`check_csv_lateral_plausible`. A C² cubic spline and its derivative
    interpolate them on s = distance − (first distance), as the heights.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    vehicle : VehicleParams, optional
        If given, ``start = 2(b + l)``; otherwise 0.
    level : float
        Factor (>= 0) on the lateral positions, as on the heights.
    length_unit : {"m", "mm"}
        Unit of every column.

    Returns
    -------
    LateralProfile or None
        None: the file has only the vertical columns, so the track has no lateral input
        (:func:`lateral_wheelset_inputs` gives zeros for it).

    Raises
    ------
    TrackError
        As :func:`railmr_mj.model.track.csv_profile`, and implausible lateral positions.
    """
    path = Path(path)
    level = _nonneg("level", level)
    table = csv_table_m(path, length_unit)
    check_csv_plausible(path, table[:, :3], length_unit)
    if table.shape[1] < 3 + len(CSV_LATERAL_COLUMNS):
        return None
    check_csv_lateral_plausible(path, table, length_unit)
    y = table[:, 3:5] if level == 1.0 else level * table[:, 3:5]
    s0 = table[0, 0]
    spline = CubicSpline(table[:, 0] - s0, y, axis=0)
    slope = spline.derivative()

    def evaluator(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        v, dv = spline(s), slope(s)
        return v[..., 0], v[..., 1], dv[..., 0], dv[..., 1]

    start = float(wheelset_offsets(vehicle)[-1]) if vehicle is not None else 0.0
    length = float(table[-1, 0] - s0)
    desc = f"measured lateral {path.name} ({len(table)} rows, {length:g} m from distance {s0:g} m)"
    if length_unit != "m":
        desc += f", read in {length_unit}"
    if level != 1.0:
        desc += f", positions x{level:g}"
    return LateralProfile(start=start, length=length, description=desc, evaluator=evaluator)


def lateral_profile_for_run(track: str, duration: float, vehicle: VehicleParams, seed: int,
                            level: float = 1.0, length_unit: str = "m") -> LateralProfile | None:
    """The lateral profile of a run's track, on the routes of its vertical one (RunSpec.profile).

    ``periodic`` (Equation 24, vertical only) → None; a ``.csv`` path →
    :func:`csv_lateral_profile` (None without lateral columns); a spectrum name →
    :func:`random_lateral_track_for_run` with the run's seed and level.

    Parameters
    ----------
    track : str
        ``periodic``, a CSV path, or one of :data:`LATERAL_SPECTRA`.
    duration : float
        Simulated time (s).
    vehicle : VehicleParams
        Supplies V (m/s), b and l (m).
    seed : int
        The run seed.
    level : float
        The run's level factor (the vertical profile's).
    length_unit : {"m", "mm"}
        Unit of a CSV's columns.
    """
    if track == "periodic":
        return None
    if track.lower().endswith(".csv"):
        return csv_lateral_profile(Path(track), vehicle=vehicle, level=level, length_unit=length_unit)
    return random_lateral_track_for_run(track, duration, vehicle, seed, level=level)
