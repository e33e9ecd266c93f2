"""``railmr compare --model full``: the lateral comfort, N_MV and stability margin of each row.

Beside the vertical rankings (car-body Wb RMS, as on the vertical model), each operating point
gets a table that ranks the rows by the car-centre lateral Wd RMS (``comfort_car_wd_rms``) and
gives their rank by Wb RMS and by the full mean comfort index N_MV (``comfort_car_n_mv``,
undefined for runs shorter than its 5 s blocks), travel, force and power as the vertical
tables, and the stability margin of :mod:`railmr_mj.apps.compare_stability`.

A run that diverges (``SimulationDiverged``, typically beyond the critical speed) is data: it is
counted per row and operating point, left out of every mean (the means are over the bounded
runs: a diverged run has no metric), and said in one line per row; it is not run again when
the study resumes.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from railmr_mj.analysis.metrics import METRICS
from railmr_mj.apps import atomic_io
from railmr_mj.apps.compare_entry import mode_of
from railmr_mj.apps.compare_report import DPI, _legend_below, _name, _new_figure, _num, _point_kw
from railmr_mj.apps.compare_spec import NOMINAL, CompareCase, Condition
from railmr_mj.apps.compare_stability import (
    LINEARISATION_FREQUENCY,
    LINEARISATION_RATE,
    Margin,
    bounded_to,
    is_diverged,
    linear_margin,
)
from railmr_mj.apps.compare_summary import CRITERION_COLUMN, Stat

__all__ = ["DEFAULT_SPEEDS_KMH", "WD_COLUMN", "NMV_COLUMN", "LateralRow", "LateralRanking",
           "FullSummary", "full_summary", "full_json", "full_markdown", "lateral_figure"]

# Below, near and beyond the passive full vehicle's linear critical speed (520.9 km/h).
DEFAULT_SPEEDS_KMH = (200.0, 400.0, 560.0)
WD_COLUMN = "comfort_car_wd_rms"  # car-centre lateral Wd RMS (m/s²)
NMV_COLUMN = "comfort_car_n_mv"  # full EN 12299 mean comfort index at the car centre (1)


@dataclass(frozen=True)
class LateralRow:
    """One row at one operating point: means over its bounded runs (SI), its diverged runs."""

    controller: str
    wb: Stat
    wd: Stat
    n_mv: Stat
    travel: Stat
    force: Stat
    power: Stat
    runs: int  # bounded and diverged runs
    diverged: int

    def to_dict(self) -> dict[str, Any]:
        return {"controller": self.controller, "runs": self.runs, "diverged": self.diverged,
                **{k: getattr(self, k).mean for k in ("wb", "wd", "n_mv", "travel", "force", "power")}}


@dataclass(frozen=True)
class LateralRanking:
    """The rows at one condition, lowest mean Wd RMS first (rows without a bounded run last)."""

    condition: Condition
    rows: tuple[LateralRow, ...]


@dataclass(frozen=True)
class FullSummary:
    rankings: tuple[LateralRanking, ...]
    margins: Mapping[str, Margin]  # linear critical speed per row
    bounded_kmh: Mapping[str, float | None]  # highest grid speed with every run bounded
    diverged: int  # diverged runs in the study


def _stat(rows: Sequence[Mapping[str, Any]], column: str) -> Stat:
    return Stat.of([r.get(column) for r in rows])


def full_summary(cases: Sequence[CompareCase], table: Sequence[Mapping[str, Any]]) -> FullSummary:
    """The lateral rankings and stability margins of a full-vehicle benchmark (nominal cases)."""
    rows = {r["run_id"]: r for r in table}
    nominal = [c for c in cases if c.perturbation == NOMINAL]
    order = list(dict.fromkeys(c.controller for c in nominal))
    conditions = list(dict.fromkeys(c.condition for c in nominal))
    rankings = []
    for cond in conditions:
        out = []
        for name in order:
            here = [rows.get(c.case.run_id, {}) for c in nominal if c.controller == name and c.condition == cond]
            ok = [r for r in here if r.get("status") == "ok"]
            diverged = sum(map(is_diverged, here))
            if not ok and not diverged:
                continue
            out.append(LateralRow(name, _stat(ok, CRITERION_COLUMN), _stat(ok, WD_COLUMN), _stat(ok, NMV_COLUMN),
                                  _stat(ok, METRICS["damper_deflection"].column),
                                  _stat(ok, METRICS["damper_force"].column),
                                  _stat(ok, METRICS["damper_power"].column), len(ok) + diverged, diverged))
        out.sort(key=lambda r: (not np.isfinite(r.wd.mean), r.wd.mean if np.isfinite(r.wd.mean) else 0.0))
        rankings.append(LateralRanking(cond, tuple(out)))
    first = {}
    for c in nominal:
        first.setdefault(c.controller, c.case)
    margins = {n: linear_margin(mode_of(first[n].mode), first[n].params) for n in order}
    bounded = {}
    for name in order:
        outcomes = [(c.case.speed_kmh, is_diverged(rows.get(c.case.run_id, {}))) for c in nominal
                    if c.controller == name and (rows.get(c.case.run_id, {}).get("status") == "ok"
                                                 or is_diverged(rows.get(c.case.run_id, {})))]
        bounded[name] = bounded_to(outcomes)
    total = sum(is_diverged(rows.get(c.case.run_id, {})) for c in nominal)
    return FullSummary(tuple(rankings), margins, bounded, total)


def full_json(fs: FullSummary) -> dict[str, Any]:
    """``compare.json``'s ``full`` block: per condition the lateral rows, per row its margin."""
    return {"rankings": [{"condition": r.condition.to_dict(), "rows": [row.to_dict() for row in r.rows]}
                         for r in fs.rankings],
            "stability": {n: {**m.to_dict(), "bounded_to_kmh": fs.bounded_kmh.get(n)}
                          for n, m in fs.margins.items()},
            "diverged": fs.diverged}


def _ranks(rows: Sequence[LateralRow], key: str) -> dict[str, str]:
    """Each row's rank by ``key`` (a Stat attribute, lower is better); – when undefined."""
    defined = sorted((r for r in rows if np.isfinite(getattr(r, key).mean)), key=lambda r: getattr(r, key).mean)
    ranks = {r.controller: str(i) for i, r in enumerate(defined, 1)}
    return {r.controller: ranks.get(r.controller, "–") for r in rows}


def _spread(s: Stat) -> str:
    """Mean ± std in 10⁻³ m/s², or – without a bounded run."""
    return "–" if s.n == 0 else f"{_num(s.mean, '.3f', 1e3)} ± {_num(s.std, '.3f', 1e3)}"


def _kmh(x: float | None) -> str:
    return "–" if x is None else f"{x:.1f}"


def _margin_text(m: Margin) -> str:
    if m.status == "critical":
        return _kmh(m.critical_kmh)
    if m.status == "stable":
        return "> 1000"
    return "–" if m.status == "semiactive" else "< 50"


def _table(r: LateralRanking, fs: FullSummary) -> str:
    wb, nmv = _ranks(r.rows, "wb"), _ranks(r.rows, "n_mv")
    lines = ["| rank (Wd) | controller | Wd RMS car (10⁻³ m/s²) | rank (Wb) | Wb RMS car (10⁻³ m/s²) "
             "| N_MV car | rank (N_MV) | travel RMS (mm) | force RMS (N) | power (W) | runs diverged "
             "| linear V_c (km/h) | bounded to (km/h) |", "|" + "---|" * 13]
    i = 0
    for row in r.rows:
        i += np.isfinite(row.wd.mean)
        lines.append(
            f"| {i if np.isfinite(row.wd.mean) else '–'} | {_name(row.controller)} "
            f"| {_spread(row.wd)} | {wb[row.controller]} "
            f"| {_num(row.wb.mean, '.3f', 1e3)} | {_num(row.n_mv.mean, '.3f')} | {nmv[row.controller]} "
            f"| {_num(row.travel.mean, '.2f', 1e3)} | {_num(row.force.mean, '.0f')} "
            f"| {_num(-row.power.mean, '.1f')} | {row.diverged} of {row.runs} "
            f"| {_margin_text(fs.margins[row.controller])} | {_kmh(fs.bounded_kmh.get(row.controller))} |")
    notes = [f"- {_name(row.controller)}: {row.diverged} of {row.runs} runs diverged here, left out "
             f"of its means ({row.runs - row.diverged} bounded runs)." for row in r.rows if row.diverged]
    return "\n".join(lines) + "\n" + ("\n" + "\n".join(notes) + "\n" if notes else "")


def full_markdown(fs: FullSummary) -> str:
    """The ``compare.md`` section of the full vehicle: lateral rankings, N_MV, stability."""
    txt = ["\n## Lateral comfort and stability (full vehicle)\n",
           "Ranked by the car-centre lateral Wd RMS (ISO 2631-1 / EN 12299), lower is better; the "
           "rank by the car-body Wb RMS and by the mean comfort index N_MV (EN 12299 simplified "
           "method, its longitudinal part zero in this model; – for runs shorter than its 5 s "
           "blocks) beside it. Means over the bounded runs: a run that diverged "
           f"(`SimulationDiverged`) is counted, left out of the means and not run again on resume "
           f"({fs.diverged} in this study). Power: mean power the vertical dampers dissipate.\n",
           "**Stability margin.** *linear V_c*: the linear critical speed of the row's lateral plane "
           "(`railmr stability`'s bisection to 0.05 km/h over 50–1000 km/h): the passive vehicle "
           "for the rows with passive lateral dampers (the vertical devices do not enter: the planes "
           "do not couple on straight track), and for MR dampers at a fixed voltage each damper "
           f"replaced by its energy-equivalent viscous damper on a {LINEARISATION_RATE:g} m/s, "
           f"{LINEARISATION_FREQUENCY:g} Hz sine (the hunting frequency), a stand-in, not the MR "
           "damper; – for a semiactive lateral law, which has no linear model. *bounded to*: the "
           "highest speed of the grid at which every run of the row stayed bounded (a short run "
           "beyond V_c may not have diverged yet).\n",
           "| controller | linear V_c (km/h) | how | bounded to (km/h) |", "|---|---|---|---|"]
    txt += [f"| {_name(n)} | {_margin_text(m)} | {m.linearisation} | {_kmh(fs.bounded_kmh.get(n))} |"
            for n, m in fs.margins.items()]
    for r in fs.rankings:
        txt += [f"\n### Lateral: {r.condition.label()}\n", _table(r, fs)]
    return "\n".join(txt) + "\n"


def lateral_figure(fs: FullSummary, out: Path) -> str | None:
    """``figures/lateral_vs_speed.png``: car-centre Wd RMS and N_MV against speed (mean over the
    bounded runs); None when no operating point names its speed."""
    points = [r for r in fs.rankings if r.condition.speed_kmh is not None]
    if not points:
        return None
    fig, axes = _new_figure(1, 2)
    top, bottom = axes[0]
    names = list(dict.fromkeys(row.controller for r in points for row in r.rows))
    for name in names:
        pts = sorted((r.condition.speed_kmh, row) for r in points for row in r.rows
                     if row.controller == name and np.isfinite(row.wd.mean))
        if not pts:
            continue
        kw = dict(_point_kw(name), ms=5)
        top.errorbar([p[0] for p in pts], [1e3 * p[1].wd.mean for p in pts], **kw)
        bottom.errorbar([p[0] for p in pts], [p[1].n_mv.mean for p in pts], **kw)
    top.set(xlabel="speed (km/h)", ylabel="car-centre Wd RMS (10⁻³ m/s²)", title="lateral comfort")
    bottom.set(xlabel="speed (km/h)", ylabel="N_MV car centre", title="mean comfort index N_MV")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.suptitle("Full vehicle: lateral comfort against speed (bounded runs only)")
    _legend_below(fig, top)
    path = "figures/lateral_vs_speed.png"
    (out / "figures").mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    atomic_io.write_bytes(out / path, buf.getvalue())
    return path
