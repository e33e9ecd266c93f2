"""Frequency weightings of whole-body vibration and their sampled-data realization (SI units).

One job: the ISO 2631 / EN 12299 weightings Wb, Wk, Wd and Sperling's B_z and B_y as analogue
transfer functions, and a digital filter that applies them to an acceleration sampled every dt
(docs/model.md §8).

**Weightings (ISO 8041-1, ISO 2631-1 Annex A, ISO 2631-4, EN 12299).** Each is the product of
four sections in s (rad/s), with ωᵢ = 2π·fᵢ and Q1 = Q2 = 1/√2::

    high-pass        1 / (1 + ω1/(Q1 s) + (ω1/s)²)
    low-pass         1 / (1 + s/(Q2 ω2) + (s/ω2)²)
    a–v transition   K (1 + s/ω3) / (1 + s/(Q4 ω4) + (s/ω4)²)
    upward step      (ω5/ω6)² (1 + s/(Q5 ω5) + (s/ω5)²) / (1 + s/(Q6 ω6) + (s/ω6)²)

**Sperling B_z (UIC 513 filter form).** B_z(f) = 0.588·√((1.911 f² + (0.25 f²)²) /
((1 − 0.277 f²)² + (1.563 f − 0.0368 f³)²)), f in Hz, is the magnitude of the rational
function 0.588·(1.3824 p + 0.25 p²)/(1 + 1.563 p + 0.277 p² + 0.0368 p³) of p = s/(2π)
(1.3824 = √1.911), whose denominator is stable (Routh: 0.277·1.563 > 0.0368).

**Sperling B_y (lateral, UIC 513 filter form).** The same rational function with the gain
0.737 in place of 0.588: B_y(f) = 0.737·√(…), the lateral weighting 1.25 times the vertical one
(0.737/1.25 = 0.5896, printed 0.588 for B_z; both constants as published, not derived from one
another). Lateral comfort: :mod:`railmr_mj.analysis.comfort_lateral`.

**Realization.** Every section is mapped to z by the bilinear transform pre-warped at the
section's own characteristic frequency, so each corner lands exactly where the analogue one
is; the cascade runs as second-order sections (transposed direct form II, compiled). At
dt = 5e-4 s the digital magnitude is within 0.36 % of the analogue one for Wb, Wk and Wd and
within 0.53 % for B_z and B_y at every one-third-octave band from 0.5 to 80 Hz, the largest error at
80 Hz (``tests/test_weighting.py`` checks the bound; docs/model.md §8).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Weighting", "WEIGHTINGS", "SPERLING", "SPERLING_Y", "analog_sections", "magnitude",
           "response", "sos", "apply", "sosfilt_carry", "WeightingError"]

Section = tuple[np.ndarray, np.ndarray]  # (numerator, denominator) in descending powers of s


class WeightingError(ValueError):
    """A weighting was asked for something it cannot give (unknown name, bad signal)."""


@dataclass(frozen=True)
class Weighting:
    """ISO 8041-1 parameters of one weighting (frequencies in Hz; ``f5 = None``: no step)."""

    name: str
    description: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None
    q5: float | None
    f6: float | None
    q6: float | None
    k: float


# ISO 8041-1:2017 Table (weighting parameters), identical to ISO 2631-1:1997 Table A.2 for Wk
# and Wd and to ISO 2631-4:2001 Table A.1 for Wb (which rounds Q1; the exact 1/√2 is used).
WEIGHTINGS: dict[str, Weighting] = {
    "Wb": Weighting("Wb", "vertical, rail vehicles (ISO 2631-4, EN 12299)",
                    0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.90, 4.0, 0.95, 1.024),
    "Wk": Weighting("Wk", "vertical, seated/standing (ISO 2631-1)",
                    0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0),
    "Wd": Weighting("Wd", "horizontal (ISO 2631-1, EN 12299)",
                    0.4, 100.0, 2.0, 2.0, 0.63, None, None, None, None, 1.0),
}

SPERLING = "Bz"
"""Name of Sperling's vertical B_z weighting in :func:`analog_sections` and :func:`apply`."""

SPERLING_Y = "By"
"""Name of Sperling's lateral B_y weighting in :func:`analog_sections` and :func:`apply`."""

_BZ_GAIN = 0.588
_BY_GAIN = 0.737  # lateral gain of the same UIC 513 filter (B_y = 0.737·√(…), f in Hz)
_BZ_NUM_P = (0.25, math.sqrt(1.911), 0.0)  # p², p, 1 with p = s/(2π)
_BZ_DEN_P = (0.0368, 0.277, 1.563, 1.0)  # p³, p², p, 1


def _iso_sections(w: Weighting) -> list[Section]:
    w1, w2, w3, w4 = (2 * math.pi * f for f in (w.f1, w.f2, w.f3, w.f4))
    q12 = 1.0 / math.sqrt(2.0)
    out = [  # each section multiplied through so that it is a ratio of polynomials in s
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / q12, w1**2])),
        (np.array([w2**2]), np.array([1.0, w2 / q12, w2**2])),
        (np.array([w.k * w4**2 / w3, w.k * w4**2]), np.array([1.0, w4 / w.q4, w4**2])),
    ]
    if w.f5 is not None:
        w5, w6 = 2 * math.pi * w.f5, 2 * math.pi * w.f6
        # (ω5/ω6)² (1 + s/(Q5 ω5) + (s/ω5)²)/(…ω6…) = (s² + ω5 s/Q5 + ω5²)/(s² + ω6 s/Q6 + ω6²)
        out.append((np.array([1.0, w5 / w.q5, w5**2]), np.array([1.0, w6 / w.q6, w6**2])))
    return out


def _sperling_sections(gain: float) -> list[Section]:
    c = 2 * math.pi  # p = s/c
    d3, d2, d1, d0 = _BZ_DEN_P
    b2, b1, _b0 = _BZ_NUM_P
    scale = c**3 / d3  # makes the denominator monic in s
    den = np.array([1.0, d2 / c**2 * scale, d1 / c * scale, d0 * scale])
    n2, n1 = gain * b2 / c**2 * scale, gain * b1 / c * scale
    # (n2 s² + n1 s) / cubic = [(n2 s + n1)/(s − r)] · [s / (s² + α s + β)], r the real pole.
    poles = np.roots(den)
    r = poles[np.argmin(np.abs(poles.imag))].real
    pair = np.real(np.poly(poles[np.abs(poles - r) > 1e-9 * abs(r)]))
    return [(np.array([n2, n1]), np.array([1.0, -r])), (np.array([1.0, 0.0]), pair)]


def analog_sections(name: str) -> list[Section]:
    """The analogue sections of weighting ``name`` ("Wb", "Wk", "Wd", "Bz" or "By"), in s (rad/s)."""
    if name == SPERLING:
        return _sperling_sections(_BZ_GAIN)
    if name == SPERLING_Y:
        return _sperling_sections(_BY_GAIN)
    if name not in WEIGHTINGS:
        raise WeightingError(f"unknown weighting {name!r}; valid: {', '.join(WEIGHTINGS)}, "
                             f"{SPERLING}, {SPERLING_Y}")
    return _iso_sections(WEIGHTINGS[name])


def response(name: str, f: np.ndarray) -> np.ndarray:
    """Complex analogue response W(j2πf) of weighting ``name`` at frequencies ``f`` (Hz)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for num, den in analog_sections(name):
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return h


def magnitude(name: str, f: np.ndarray) -> np.ndarray:
    """|W(f)| of weighting ``name`` at ``f`` (Hz): the factor on an acceleration amplitude."""
    return np.abs(response(name, f))


def _warp_frequency(den: np.ndarray) -> float:
    """Characteristic frequency (rad/s) of a section: its pole frequency."""
    return float(math.sqrt(den[-1] / den[0]) if len(den) == 3 else abs(den[-1] / den[0]))


def _bilinear_section(num: np.ndarray, den: np.ndarray, dt: float) -> np.ndarray:
    """One section → [b0 b1 b2 1 a1 a2] by s = c (1 − z⁻¹)/(1 + z⁻¹), c pre-warped."""
    w0 = _warp_frequency(den)
    c = w0 / math.tan(w0 * dt / 2.0)
    order = len(den) - 1
    num = np.r_[np.zeros(order + 1 - len(num)), num]
    zp, zm = np.array([1.0, 1.0]), np.array([1.0, -1.0])  # (1 + z⁻¹), (1 − z⁻¹)
    b, a = np.zeros(order + 1), np.zeros(order + 1)
    for i in range(order + 1):  # coefficient of s^(order−i)
        term = np.array([1.0])
        for _ in range(order - i):
            term = np.convolve(term, zm) * c
        for _ in range(i):
            term = np.convolve(term, zp)
        b += num[i] * term
        a += den[i] * term
    b, a = np.r_[b, np.zeros(3 - len(b))], np.r_[a, np.zeros(3 - len(a))]
    return np.r_[b / a[0], a / a[0]]


def sos(name: str, dt: float) -> np.ndarray:
    """Second-order sections (n, 6) realizing weighting ``name`` at step ``dt`` (s)."""
    return _designed_sos(name, dt).copy()  # a copy: the cached design stays the design


# Every run filters each of its signals with the same few designs: designing them once per
# (weighting, step) instead of per signal took the comfort indices from 6 s to under 1 s in a
# 72-run comparison (the bilinear transform was 4/5 of their time).
@functools.lru_cache(maxsize=64)
def _designed_sos(name: str, dt: float) -> np.ndarray:
    if not (math.isfinite(dt) and dt > 0):
        raise WeightingError(f"dt must be a finite number > 0 s, got {dt!r}")
    sections = analog_sections(name)
    top = max(_warp_frequency(den) for _num, den in sections)
    if top * dt >= math.pi * 0.9:
        raise WeightingError(f"dt = {dt} s is too coarse for weighting {name}: its "
                             f"{top / (2 * math.pi):.3g} Hz section is near the Nyquist frequency")
    return np.array([_bilinear_section(num, den, dt) for num, den in sections])


@njit(cache=True)
def sosfilt_carry(coeffs, x, state):  # pragma: no cover - compiled
    """``x`` through the second-order sections ``coeffs`` (n, 6), transposed direct form II,
    from the sections' ``state`` (n, 2), updated in place: over consecutive pieces of a signal,
    the whole signal's output (zeros: at rest; the chunked runs carry it, ``running_metrics``)."""
    y = x.copy()
    for k in range(coeffs.shape[0]):
        b0, b1, b2, _a0, a1, a2 = coeffs[k]
        s1 = state[k, 0]
        s2 = state[k, 1]
        for i in range(y.size):
            xi = y[i]
            yi = b0 * xi + s1
            s1 = b1 * xi - a1 * yi + s2
            s2 = b2 * xi - a2 * yi
            y[i] = yi
        state[k, 0] = s1
        state[k, 1] = s2
    return y


def apply(name: str, accel: np.ndarray, dt: float) -> np.ndarray:
    """Weighted acceleration: ``accel`` (m/s², sampled every ``dt`` s, from rest) through ``name``.

    The filter starts at rest at the first sample; callers discard a settling time.
    """
    x = np.ascontiguousarray(accel, dtype=float)
    if x.ndim != 1:
        raise WeightingError(f"apply() takes one signal (1-D), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = int(np.argmax(~np.isfinite(x)))
        raise WeightingError(f"acceleration is not finite at sample {bad} (t = {bad * dt:.6g} s): "
                             "no comfort index of a NaN or infinite signal")
    coeffs = sos(name, dt)
    return sosfilt_carry(coeffs, x, np.zeros((coeffs.shape[0], 2)))  # from rest
