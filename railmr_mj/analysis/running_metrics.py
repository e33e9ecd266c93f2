"""Every metric of a vertical run, computed chunk by chunk: memory that does not grow with the run.

One job: the values of :func:`railmr_mj.metric_registry.evaluate` (the Table 3 RMS set, the
damper metrics and the comfort indices of :mod:`railmr_mj.analysis.comfort`) from a run fed
as consecutive pieces of its :class:`~railmr_mj.sim.scenario.Result` (``sim/chunked_run.py``),
each within 1e-9 relative of the whole-run value (``tests/test_long_run.py``). What is kept
across pieces:

* RMS and means: running sums of squares (and of f·δ̇, of a_w⁴ for the VDV) and their counts;
  the sums of a piece are numpy's pairwise ones, added piece by piece.
* The weighting filters (Wb, Wk, B_z): their second-order sections' two states each, carried
  from one piece to the next, so the weighted signal is the whole-run filter's bit for bit
  (:func:`sosfilt_carry`, the arithmetic of ``weighting._sosfilt``).
* MTVV and C_Cz: the last (window − 1) squared samples, so that every window ending in a piece
  is summed once; N_MV: the squares of the unfinished 5 s block and the RMS of each block.
* Maxima (crest factor) and the infeasible-share counts: exact.

A metric registered later that this module does not know is refused by :func:`metric_names`
(the run then cannot be streamed), never silently left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

import railmr_mj.analysis.comfort as comfort
import railmr_mj.analysis.weighting as weighting
from railmr_mj.metric_registry import METRICS, MetricValues, load_builtins
from railmr_mj.vocabulary import PASSENGER_POINTS, TABLE3_KEYS

__all__ = ["sosfilt_carry", "warm", "RunningComfort", "RunningMetrics", "metric_names", "start_row",
           "UnsupportedMetric"]


class UnsupportedMetric(ValueError):
    """A registered metric that applies to the run but has no incremental form here."""


@njit(cache=True)
def sosfilt_carry(coeffs, x, state):  # pragma: no cover - compiled
    """``x`` through the second-order sections ``coeffs`` (n, 6) from the sections' ``state``
    (n, 2), updated in place: over consecutive pieces, the whole signal's
    ``weighting._sosfilt`` (the same operations in the same order; zeros: at rest)."""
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


def warm() -> None:
    """Compile :func:`sosfilt_carry` (``railmr compile``), so a first ``--chunk`` run does not."""
    sosfilt_carry(np.zeros((1, 6)), np.zeros(2), np.zeros((1, 2)))


def start_row(t_start: float, dt: float, n_rows: int) -> int:
    """``Result.window(t_start).start`` of a run of ``n_rows`` samples t_k = k·dt, without the
    array of times: the first k with k·dt ≥ t_start − 1e-12 (the same float products)."""
    x = t_start - 1e-12
    k = max(0, math.ceil(x / dt) - 2)
    while k < n_rows and np.float64(k) * dt < x:
        k += 1
    return k


class _Filter:
    """One weighting's sections and their carried state."""

    def __init__(self, name: str, dt: float) -> None:
        self.coeffs = weighting.sos(name, dt)
        self.state = np.zeros((self.coeffs.shape[0], 2))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return sosfilt_carry(self.coeffs, x, self.state)


@dataclass
class _Window:
    """Maximum of a rectangular running RMS over ``n`` samples (``comfort.running_rms``)."""

    n: int
    tail: np.ndarray = field(default_factory=lambda: np.empty(0))
    best: float = -math.inf

    def add(self, sq: np.ndarray) -> None:
        s = np.concatenate((self.tail, sq))
        if s.size >= self.n:
            c = np.concatenate(([0.0], np.cumsum(s)))
            self.best = max(self.best, float(np.sqrt(np.maximum(c[self.n:] - c[:-self.n], 0.0) / self.n).max()))
        self.tail = s[s.size - min(s.size, self.n - 1):]

    def value(self) -> float:
        return self.best if self.best > -math.inf else float("nan")


class RunningComfort:
    """The indices of :func:`comfort.comfort_indices` of one acceleration (m/s²), fed in pieces
    from the run's first sample; samples before ``start`` only run through the filters."""

    def __init__(self, dt: float, start: int) -> None:
        self.dt, self.start, self.seen = dt, start, 0
        self.wb, self.wk, self.bz = (_Filter(n, dt) for n in ("Wb", "Wk", weighting.SPERLING))
        self.n = 0
        self.sums = np.zeros(4)  # Σ wb², Σ wk², Σ bz², Σ wb⁴
        self.peak = 0.0
        self.mtvv = _Window(int(round(comfort.MTVV_WINDOW / dt)))
        self.cc = _Window(int(round(comfort.CC_WINDOW / dt)))
        self.block_n = int(round(comfort.CC_WINDOW / dt))
        self.block = np.empty(0)
        self.blocks: list[float] = []

    def add(self, accel: np.ndarray) -> None:
        a = np.ascontiguousarray(accel, dtype=float)
        if not np.all(np.isfinite(a)):
            bad = self.seen + int(np.argmax(~np.isfinite(a)))
            raise weighting.WeightingError(f"acceleration is not finite at sample {bad} (t = "
                                           f"{bad * self.dt:.6g} s): no comfort index of a NaN or "
                                           "infinite signal")
        skip = max(0, min(a.size, self.start - self.seen))
        self.seen += a.size
        wb, wk, bz = (f(a)[skip:] for f in (self.wb, self.wk, self.bz))
        if wb.size == 0:
            return
        sq = np.square(wb)
        self.n += wb.size
        self.sums += (np.sum(sq), np.sum(np.square(wk)), np.sum(np.square(bz)), np.sum(sq * sq))  # a_w⁴: (a_w²)², 3× faster than wb**4
        self.peak = max(self.peak, float(np.max(np.abs(wb))))
        self.mtvv.add(sq)
        self.cc.add(sq)
        pending = np.concatenate((self.block, sq))
        full = pending.size // self.block_n
        if full:
            self.blocks.extend(np.mean(pending[:full * self.block_n].reshape(full, self.block_n), axis=1))
        self.block = pending[full * self.block_n:]

    def value(self) -> comfort.ComfortIndices:
        if self.n == 0:
            raise comfort.ComfortError(f"the evaluated span is empty: start sample {self.start} of {self.seen}")
        wb_rms, wk_rms, bz_rms = (float(np.sqrt(s / self.n)) for s in self.sums[:3])
        n_mv = (float(comfort.NMV_FACTOR * np.percentile(np.sqrt(self.blocks), comfort.NMV_PERCENTILE))
                if self.blocks else float("nan"))
        return comfort.ComfortIndices(
            wb_rms=wb_rms, wk_rms=wk_rms, vdv=float((self.sums[3] * self.dt) ** 0.25),
            mtvv=self.mtvv.value(), crest=self.peak / wb_rms if wb_rms > 0 else 0.0,
            sperling_wz=comfort.sperling_wz(bz_rms), cc_z_max=self.cc.value(), n_mv_z=n_mv)


class _Probe:
    """What the registry's ``applies`` predicates read of a run: a vertical run's fields."""

    def __init__(self, floor: bool) -> None:
        self.lateral = None
        self.floor = np.zeros((1, 3)) if floor else None


_RMS_COLUMNS = {key: i for i, key in enumerate(TABLE3_KEYS)}  # qdd 0–2, then passenger 0–3


def metric_names(floor: bool = False) -> list[str]:
    """The metrics a vertical run has (registry order): those :class:`RunningMetrics` gives.
    Raises :class:`UnsupportedMetric` for a registered metric that applies but is unknown here."""
    load_builtins()
    probe = _Probe(floor)
    names = [m.name for m in METRICS.values() if m.applies_to(probe)]
    known = (set(TABLE3_KEYS) | {"damper_force", "damper_deflection", "damper_power", "desired_infeasible"}
             | {comfort.metric_name(loc, i) for loc in comfort.LOCATIONS + comfort.FLOOR_LOCATIONS
                for i in comfort.INDICES})
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UnsupportedMetric(f"metric(s) {', '.join(unknown)} have no incremental form "
                                "(railmr_mj/analysis/running_metrics.py): run without --chunk")
    return names


class RunningMetrics:
    """Every metric of :func:`metric_names` from a vertical run fed in pieces (rows in order,
    each row once): :meth:`add` each piece's arrays, :meth:`values` at the end."""

    def __init__(self, dt: float, start: int, floor: bool = False) -> None:
        self.dt, self.start, self.seen = dt, start, 0
        self.names = metric_names(floor)
        self.n = 0
        self.squares = np.zeros(7)  # the Table 3 signals
        self.force2 = self.deflection2 = 0.0
        self.power = np.zeros(4)
        self.feasible = self.infeasible = 0
        locations = comfort.LOCATIONS + (comfort.FLOOR_LOCATIONS if floor else ())
        self.comfort = {loc: RunningComfort(dt, start) for loc in locations}

    def add(self, qdd: np.ndarray, passenger: np.ndarray, force: np.ndarray, deflection: np.ndarray,
            deflection_rate: np.ndarray, force_desired: np.ndarray, floor: np.ndarray | None = None) -> None:
        """The next rows of the run (Result fields of the same names)."""
        rows = qdd.shape[0]
        signals = {"car": qdd[:, 0], **{k: passenger[:, i] for i, k in enumerate(PASSENGER_POINTS)}}
        if floor is not None:
            signals.update({loc: floor[:, j] for j, loc in enumerate(comfort.FLOOR_LOCATIONS)})
        for loc, acc in self.comfort.items():
            acc.add(signals[loc])
        skip = max(0, min(rows, self.start - self.seen))
        self.seen += rows
        if skip == rows:
            return
        w = slice(skip, None)
        self.n += rows - skip
        self.squares += np.sum(np.square(np.hstack([qdd[w, :3], passenger[w]])), axis=0)
        self.force2 += float(np.sum(np.square(force[w])))
        self.deflection2 += float(np.sum(np.square(deflection[w])))
        self.power += np.sum(force[w] * deflection_rate[w], axis=0)
        fd, rate = force_desired[w], deflection_rate[w]
        ok = np.isfinite(fd) & (np.abs(rate) > 0.0)
        self.feasible += int(np.count_nonzero(ok))
        self.infeasible += int(np.count_nonzero(fd[ok] * rate[ok] > 0.0))

    def values(self) -> MetricValues:
        """{name: value} in the registry's order, as ``Result.metrics(t_start)`` gives them."""
        n = self.n
        out = {key: float(np.sqrt(self.squares[col] / n)) for key, col in _RMS_COLUMNS.items()}
        out["damper_force"] = float(np.sqrt(self.force2 / (4 * n)))
        out["damper_deflection"] = float(np.sqrt(self.deflection2 / (4 * n)))
        out["damper_power"] = float(np.mean(self.power / n))
        out["desired_infeasible"] = (self.infeasible / self.feasible if self.feasible
                                     else float("nan"))
        for loc, acc in self.comfort.items():
            out.update({comfort.metric_name(loc, i): float(v) for i, v in acc.value().as_dict().items()})
        return MetricValues({name: out[name] for name in self.names})
