"""The numbers of ``railmr compare``: per controller, per condition, paired against references.

From the results table of the benchmark's runs (one row per case, every registered metric as a
column) this module builds typed summaries: means over all nominal cases per controller, a
ranking per operating point (mean ± standard deviation over seeds) and paired wins and losses
(same condition and seed) against ``passive-on`` and ``passive-best``. The criterion is the
car-body Wb RMS (ISO 2631-4 / EN 12299), lower is better.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from controllers.registry import MODES
from railmr_mj.analysis.comfort import FLOOR_LOCATIONS, INDICES, LOCATIONS, metric_name
from railmr_mj.analysis.comfort_lateral import LATERAL_INDICES
from railmr_mj.analysis.metrics import METRICS
from railmr_mj.apps.compare_entry import mode_of, split_entry
from railmr_mj.apps.compare_spec import NOMINAL, PASSIVE_BEST, REFERENCES, CompareCase, Condition
from railmr_mj.vocabulary import TABLE3_KEYS

__all__ = ["Stat", "Paired", "RankRow", "Ranking", "ControllerSummary", "CompareSummary",
           "summarize", "is_bound", "is_law", "label", "CRITERION_COLUMN", "WZ"]

CRITERION_COLUMN = "comfort_car_wb_rms"  # column of the car-body Wb RMS (m/s²)
WZ = "comfort_car_sperling_wz"


def is_bound(controller: str) -> bool:
    """A reference bound (true state or ideal device): never shown as achievable."""
    mode = mode_of(controller)  # a row MODE@MODEL is its mode's (railmr_mj.apps.compare_entry)
    return mode in MODES and MODES[mode].reference


def is_law(controller: str) -> bool:
    """A realizable semiactive law (a controller that is not a bound)."""
    mode = mode_of(controller)
    return mode in MODES and MODES[mode].factory is not None and not is_bound(controller)


def label(controller: str) -> str:
    """The row's label: its mode's; a row MODE@MODEL says its design model."""
    if controller == PASSIVE_BEST:
        return "Passive, best viscous csz"
    mode, model = split_entry(controller)
    return MODES[mode].label + ("" if model is None else f" ({model} design model)")


@dataclass(frozen=True)
class Stat:
    """Mean and sample standard deviation (ddof = 1; 0 for one value) of n values."""

    mean: float
    std: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> "Stat":
        v = np.asarray([x for x in values if x is not None], dtype=float)
        if v.size == 0:
            return cls(float("nan"), float("nan"), 0)
        return cls(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size))


@dataclass(frozen=True)
class Paired:
    """Seeds (with their conditions) where a controller's criterion is below / above a reference's."""

    wins: int
    losses: int
    ties: int

    def to_dict(self) -> dict[str, int]:
        return {"wins": self.wins, "losses": self.losses, "ties": self.ties}


@dataclass(frozen=True)
class RankRow:
    controller: str
    wb: Stat  # car-body Wb RMS, m/s²
    wz: Stat  # car-body Sperling Wz
    travel: Stat  # secondary suspension travel RMS, m
    force: Stat  # damper force RMS, N
    reduction: Mapping[str, float]  # % below each reference's mean criterion
    paired: Mapping[str, Paired]


@dataclass(frozen=True)
class Ranking:
    """Controllers at one condition, best (lowest mean Wb RMS) first."""

    condition: Condition
    rows: tuple[RankRow, ...]

    def best_realizable(self) -> RankRow | None:
        """The best row that is no bound; None when no run finished at this condition (they
        failed, are missing, or every run of the point diverged: ``railmr compare --model full``)."""
        return next((r for r in self.rows if not is_bound(r.controller)), None)


@dataclass(frozen=True)
class ControllerSummary:
    """Means over every nominal case of one controller (SI)."""

    controller: str
    comfort: Mapping[str, Mapping[str, float]]
    rms: Mapping[str, float]
    travel_rms: float
    force_rms: float
    power_mean: float
    infeasible: float
    wins_vs: Mapping[str, Paired]

    def to_dict(self) -> dict[str, Any]:
        return {"label": label(self.controller), "bound": is_bound(self.controller),
                "comfort": self.comfort, "rms": self.rms, "travel_rms": self.travel_rms,
                "force_rms": self.force_rms, "power_mean": self.power_mean,
                "infeasible": self.infeasible,
                "wins_vs": {k: v.to_dict() for k, v in self.wins_vs.items()}}


@dataclass(frozen=True)
class CompareSummary:
    controllers: Mapping[str, ControllerSummary]
    rankings: tuple[Ranking, ...]
    missing: int
    perturbed: Mapping[str, Any] = field(default_factory=dict)


def _by(cases: Sequence[CompareCase], rows: Mapping[str, Mapping[str, Any]]):
    """{controller: {(condition, seed): row}} of the nominal cases that finished."""
    out: dict[str, dict] = defaultdict(dict)
    for c in cases:
        row = rows.get(c.case.run_id)
        if c.perturbation == NOMINAL and row is not None and row.get("status") == "ok":
            out[c.controller][(c.condition, c.case.seed)] = row
    return out


def _paired(mine: Mapping, ref: Mapping, criterion: str = CRITERION_COLUMN) -> Paired:
    common = [k for k in mine if k in ref]
    a = np.array([mine[k][criterion] for k in common], dtype=float)
    b = np.array([ref[k][criterion] for k in common], dtype=float)
    return Paired(int(np.sum(a < b)), int(np.sum(a > b)), int(np.sum(a == b)))


def _column_mean(rows: Sequence[Mapping[str, Any]], column: str) -> float:
    return Stat.of([r.get(column) for r in rows]).mean


def _has(rows: Sequence[Mapping[str, Any]], column: str) -> bool:
    """Whether any row has a value in ``column`` (a rigid run has no floor positions)."""
    return any(r.get(column) is not None for r in rows)


def _controller(name: str, runs: Mapping, by: Mapping) -> ControllerSummary:
    rows = list(runs.values())
    # The floor positions of a flexible car body where the runs have them (a rigid one's stays as it was).
    where = LOCATIONS + tuple(loc for loc in FLOOR_LOCATIONS if _has(rows, metric_name(loc, "wb_rms")))
    comfort = {loc: {i: _column_mean(rows, metric_name(loc, i)) for i in INDICES} for loc in where}
    for loc in where:  # a full-vehicle run's lateral indices (a vertical run's rows have none)
        comfort[loc].update({i: _column_mean(rows, metric_name(loc, i)) for i in LATERAL_INDICES
                             if _has(rows, metric_name(loc, i))})
    rms = {k: _column_mean(rows, METRICS[k].column) for k in TABLE3_KEYS}
    return ControllerSummary(
        controller=name, comfort=comfort, rms=rms,
        travel_rms=_column_mean(rows, METRICS["damper_deflection"].column),
        force_rms=_column_mean(rows, METRICS["damper_force"].column),
        power_mean=_column_mean(rows, METRICS["damper_power"].column),
        infeasible=_column_mean(rows, METRICS["desired_infeasible"].column),
        wins_vs={ref: _paired(runs, by[ref]) for ref in _opponents(name) if ref in by and ref != name})


def _opponents(name: str) -> tuple[str, ...]:
    """Whom a row's paired counts are against: the references, and for a row MODE@MODEL its
    mode's row (the same law on the study's design model: which design is better)."""
    mode, model = split_entry(name)
    return REFERENCES if model is None else REFERENCES + (mode,)


def _ranking(cond: Condition, by: Mapping, criterion: str = CRITERION_COLUMN) -> Ranking:
    """``RankRow.wb`` holds the ``criterion`` column's statistics (the car-body Wb RMS by default)."""
    rows = []
    refs = {ref: Stat.of([r[criterion] for (c, _), r in by.get(ref, {}).items() if c == cond]).mean
            for ref in REFERENCES + ("passive",)}
    for name, runs in by.items():
        here = {k: r for k, r in runs.items() if k[0] == cond}
        if not here:
            continue
        col = lambda key: Stat.of([r[key] for r in here.values()])  # noqa: E731
        wb = col(criterion)
        reduction = {ref: 100.0 * (1.0 - wb.mean / m) for ref, m in refs.items() if np.isfinite(m) and m > 0}
        paired = {ref: _paired(here, {k: r for k, r in by.get(ref, {}).items() if k[0] == cond}, criterion)
                  for ref in REFERENCES if ref != name and ref in by}
        rows.append(RankRow(name, wb, col(WZ), col(METRICS["damper_deflection"].column),
                            col(METRICS["damper_force"].column), reduction, paired))
    return Ranking(cond, tuple(sorted(rows, key=lambda r: r.wb.mean)))


def summarize(cases: Sequence[CompareCase], table: Sequence[Mapping[str, Any]],
              criterion: str = CRITERION_COLUMN) -> CompareSummary:
    """The benchmark's summary from its cases and the results table rows (``run_id`` keyed);
    the rankings order by ``criterion``, any registered metric's column (default the car-body
    Wb RMS; e.g. ``comfort_floor_centre_wb_rms`` of a flexible car body), lower is better."""
    rows = {r["run_id"]: r for r in table}
    by = _by(cases, rows)
    order = list(dict.fromkeys(c.controller for c in cases))
    conditions = list(dict.fromkeys(c.condition for c in cases if c.perturbation == NOMINAL))
    missing = sum(1 for c in cases if rows.get(c.case.run_id, {}).get("status") != "ok")
    return CompareSummary(
        controllers={n: _controller(n, by[n], by) for n in order if n in by},
        rankings=tuple(_ranking(cond, by, criterion) for cond in conditions), missing=missing)
