"""The arithmetic of ``railmr damper map``: band grids, a damper's equivalent c, comfort gains and
where they cross zero (pure functions, SI units: N·s/m, m/s², %).

A *band* (c_Off, c_On) is the ideal semiactive device held inside a viscous range: its force
magnitude between c_Off·|δ̇| and c_On·|δ̇| (``RunSpec.device_band``), the 0 V floor and the
maximum-voltage ceiling of a real damper seen as viscous coefficients.

A real damper is placed on the map at its **equivalent viscous coefficients**, measured at this
vehicle's deflection rates: in a Passive Off (0 V) and a Passive On (maximum voltage) run of the
damper at the grid point, c_eq = F_rms² / (−P̄), F_rms the RMS damper force and P̄ the mean
power the dampers deliver (``rms_damper_force``, ``damper_power``; P̄ < 0 dissipates). It is the
viscous damper that gives the same RMS force and dissipates the same power at those rates
(for a viscous damper F = −c·δ̇ it is c exactly).

A band may have a **response time** τ (s): the device's coefficient c follows the instantaneous
band device's c_cmd through a first-order lag, dc/dt = (c_cmd − c)/τ, c in [c_Off, c_On], force
−c·δ̇ (``sim/devices.semiactive_lag``); the map then has a τ axis (``parse_response_times``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["parse_axis", "parse_response_times", "equivalent_damping", "gain_pct", "zero_crossing",
           "interpolate"]

MAX_AXIS_POINTS = 100  # one axis of the band grid: beyond this a map is a mistake, not a study
MAX_RESPONSE_TIMES = 10  # the τ axis: a map (a run per band and seed) per value


def parse_axis(text: str, flag: str) -> tuple[float, ...]:
    """``A:B:N`` (N·s/m): N values from A to B evenly spaced (``numpy.linspace``; N = 1 gives A).

    ValueError, one line, for anything else: not three fields, A > B, N < 1 or not a whole
    number, a negative or non-finite c, more than :data:`MAX_AXIS_POINTS` values.
    """
    parts = str(text).split(":")
    if len(parts) != 3:
        raise ValueError(f"{flag} takes A:B:N (from A to B N·s/m in N steps), got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"{flag} {text}: A and B must be numbers (N·s/m) and N a whole number") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{flag} {text}: A and B must be finite")
    if a < 0 or b < 0:
        raise ValueError(f"{flag} {text}: a damping coefficient cannot be negative")
    if a > b:
        raise ValueError(f"{flag} {text}: A > B (give the range from low to high)")
    if not 1 <= n <= MAX_AXIS_POINTS:
        raise ValueError(f"{flag} {text}: N must be from 1 to {MAX_AXIS_POINTS}, got {n}")
    if n > 1 and a == b:
        raise ValueError(f"{flag} {text}: N > 1 values of one c (give N = 1, or A < B)")
    return tuple(float(x) for x in np.linspace(a, b, n))


def parse_response_times(text: str, flag: str = "--response-time") -> tuple[float, ...]:
    """``S[,S…]``: the response times τ (s) of the map's τ axis, ascending, with τ = 0 (the
    instantaneous device, the map without a response time) always on it.

    ValueError, one line, for a value that is not a number, negative, NaN or infinite, or more
    than :data:`MAX_RESPONSE_TIMES` values.
    """
    values = []
    for part in str(text).split(","):
        try:
            tau = float(part)
        except ValueError:
            raise ValueError(f"{flag} takes response times S[,S…] in s, got {text!r}") from None
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(f"{flag} {text}: a response time must be a finite number >= 0 s, got {part.strip()}")
        values.append(tau + 0.0)  # −0 is 0
    axis = tuple(sorted(set(values) | {0.0}))
    if len(axis) > MAX_RESPONSE_TIMES:
        raise ValueError(f"{flag} {text}: at most {MAX_RESPONSE_TIMES} response times (with 0), got {len(axis)}")
    return axis


def equivalent_damping(rms_force: float, mean_power: float) -> float:
    """c_eq = F_rms² / (−P̄) (N·s/m) from the RMS damper force (N) and the mean power the
    dampers deliver (W, < 0 when they dissipate); NaN where nothing is dissipated."""
    if not (math.isfinite(rms_force) and math.isfinite(mean_power)) or mean_power >= 0.0:
        return float("nan")
    return rms_force**2 / -mean_power


def gain_pct(value: float, reference: float) -> float:
    """Comfort gain (%) of ``value`` over ``reference`` (both RMS, lower is better):
    100·(1 − value/reference); positive when ``value`` is better. NaN when either is missing."""
    if value is None or reference is None or not (math.isfinite(value) and math.isfinite(reference)
                                                  and reference > 0):
        return float("nan")
    return 100.0 * (1.0 - value / reference)


def zero_crossing(c: Sequence[float], gain: Sequence[float], rising: bool = True) -> float | None:
    """The first c (N·s/m, ascending) at which ``gain`` (%, at each ``c``) turns from ≤ 0 to > 0
    (``rising``; else from > 0 to ≤ 0), linearly interpolated; NaN entries (infeasible bands)
    are skipped. None if it never does (one sign throughout, or fewer than two values)."""
    pts = [(x, g) for x, g in zip(c, gain) if g is not None and math.isfinite(g)]
    for (x0, g0), (x1, g1) in zip(pts, pts[1:]):
        if (g0 <= 0.0 < g1) if rising else (g0 > 0.0 >= g1):
            return x0 + (x1 - x0) * (-g0) / (g1 - g0)
    return None


def interpolate(c_off: Sequence[float], c_on: Sequence[float], grid: np.ndarray,
                x: float, y: float) -> float:
    """``grid`` (len(c_off) × len(c_on)) at (c_Off = x, c_On = y), bilinear; NaN outside the
    grid, on an axis of one value, or where a neighbour is NaN (an infeasible band)."""
    xs, ys = np.asarray(c_off, dtype=float), np.asarray(c_on, dtype=float)
    if xs.size < 2 or ys.size < 2 or not (xs[0] <= x <= xs[-1] and ys[0] <= y <= ys[-1]):
        return float("nan")
    i = int(min(np.searchsorted(xs, x, side="right") - 1, xs.size - 2))
    j = int(min(np.searchsorted(ys, y, side="right") - 1, ys.size - 2))
    tx = (x - xs[i]) / (xs[i + 1] - xs[i])
    ty = (y - ys[j]) / (ys[j + 1] - ys[j])
    g = np.asarray(grid, dtype=float)
    return float((1 - tx) * (1 - ty) * g[i, j] + tx * (1 - ty) * g[i + 1, j]
                 + (1 - tx) * ty * g[i, j + 1] + tx * ty * g[i + 1, j + 1])
