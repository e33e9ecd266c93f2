"""The metrics of a recording's runs, from the settle time on: the numbers ``railmr run`` prints.

One job: evaluate each run with the functions ``railmr run`` uses (``Result.metrics`` from the
settle time, :func:`railmr_mj.analysis.comfort.comfort_block` and
:func:`railmr_mj.apps.sweep_case.comfort_notes`) and write them as the Markdown table of the summary
view, in the number formats of ``railmr run``'s text (``.4e`` for the RMS set, ``.4g`` for the
ride-comfort indices), so the recording and the command cannot disagree. No Rerun here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from railmr_mj import defaults
from railmr_mj.analysis import comfort
from railmr_mj.apps.sweep_case import comfort_notes
from railmr_mj.metric_registry import METRICS, metric_units
from railmr_mj.sim.scenario import Result

__all__ = ["RunMetrics", "settle_time", "run_metrics", "worst_point", "metrics_markdown", "metric_cell",
           "comfort_cell", "METRICS_TITLE"]

METRICS_TITLE = "Metrics from the settle time on"


def settle_time(result: Result) -> float:
    """Start of the metrics window of ``result`` (s): its RunSpec's ``t_start`` when it has one
    (``railmr run``, ``railmr_mj.simulate``), else the default settle time, at most half the run
    (the rule of :attr:`railmr_mj.sim.runspec.RunSpec.t_start`)."""
    if result.spec is not None:
        return float(result.spec.t_start)
    return min(defaults.SETTLE, 0.5 * _duration(result))


def _duration(result: Result) -> float:
    return float(result.spec.duration) if result.spec is not None else float(result.t[-1])


@dataclass(frozen=True)
class RunMetrics:
    """One run's numbers from ``t_start`` on, as ``railmr run`` reports them.

    ``metrics``: every registered metric (``Result.metrics(t_start)``, the JSON's ``metrics``);
    ``comfort``: its ``comfort`` block (location → index → value, None for NaN); ``notes``: its
    ``comfort_notes``."""

    label: str
    t_start: float  # s
    metrics: dict[str, float]
    comfort: dict[str, dict[str, float | None]]
    notes: list[str]


def run_metrics(result: Result, label: str, t_start: float | None = None) -> RunMetrics:
    """The numbers of ``result`` from ``t_start`` (default :func:`settle_time`) on."""
    start = settle_time(result) if t_start is None else float(t_start)
    metrics = result.metrics(start)
    return RunMetrics(label, start, metrics, comfort.comfort_block(metrics),
                      comfort_notes(_duration(result) - start, result))


def worst_point(run: RunMetrics) -> str:
    """The passenger point with the largest Wb RMS (the seat the summary opens on)."""
    points = [loc for loc in comfort.LOCATIONS if loc != "car"]
    return max(points, key=lambda p: run.metrics[comfort.metric_name(p, "wb_rms")])


def metric_cell(value: float) -> str:
    """A value of the RMS set as ``railmr run`` prints it (``.4e``)."""
    return f"{value:.4e}"


def comfort_cell(value: float | None) -> str:
    """A ride-comfort index as ``railmr run``'s comfort table prints it (``.4g``, – for none)."""
    return "–" if value is None else f"{value:.4g}"


def _change(value: float, ref: float) -> str:
    """Relative change of ``value`` against ``ref``, % (blank where undefined)."""
    if not (math.isfinite(value) and math.isfinite(ref)) or ref == 0:
        return ""
    return f"{100.0 * (value - ref) / abs(ref):+.1f} %"


def _header(runs: Sequence[RunMetrics], colors: Mapping[str, str], first: str) -> list[str]:
    ref = runs[0].label
    cols = [f"`{r.label}` ({colors[r.label]})" for r in runs]
    cols += [f"`{r.label}` vs `{ref}`" for r in runs[1:]]
    return [f"| {first} | unit | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]


def _row(name: str, unit: str, cells: Sequence[str], changes: Sequence[str]) -> str:
    return "| " + " | ".join([name, unit, *cells, *changes]) + " |"


def _comfort_indices(run: RunMetrics) -> list[str]:
    """The comfort indices of a run's block, in its order: the vertical ones
    (:data:`railmr_mj.analysis.comfort.INDICES`), then those the registry adds for it (the full
    vehicle's lateral indices and ``n_mv``)."""
    return list(dict.fromkeys(i for loc in comfort.LOCATIONS if loc in run.comfort for i in run.comfort[loc]))


def metrics_markdown(runs: Sequence[RunMetrics], colors: Mapping[str, str]) -> str:
    """The summary's table: ride comfort first (Wb RMS at every location on top; a full
    vehicle's lateral indices after the vertical ones), then the RMS set (and the lateral RMS set).

    ``colors``: the name of each run's line colour. With several runs a column per run after
    the first gives its change against the first run (%)."""
    first = runs[0]
    units = metric_units()
    lines = [f"**{METRICS_TITLE}, t ≥ {first.t_start:g} s** (the numbers `railmr run` prints; "
             "Wb weighting unless named, docs/model.md §8).", ""]
    lines += _header(runs, colors, "comfort index")
    for index in _comfort_indices(first):
        for loc in comfort.LOCATIONS:
            if loc not in first.comfort:
                continue
            values = [r.comfort[loc].get(index) for r in runs]
            nums = [np.nan if v is None else v for v in values]
            lines.append(_row(f"{loc} {index}", units[comfort.metric_name(loc, index)],
                              [comfort_cell(v) for v in values], [_change(v, nums[0]) for v in nums[1:]]))
    wz = {r.label: r.metrics[comfort.metric_name("car", "sperling_wz")] for r in runs}
    lines += ["", "Sperling Wz of the car body: " + "; ".join(
        f"`{label}` {value:.2f}, {comfort.sperling_band(value)}" for label, value in wz.items()), ""]
    lines += _header(runs, colors, "metric")
    for key, metric in METRICS.items():
        if metric.group == "comfort" or key not in first.metrics:
            continue
        values = [r.metrics[key] for r in runs]
        lines.append(_row(key, units[key], [metric_cell(v) for v in values],
                          [_change(v, values[0]) for v in values[1:]]))
    lines += [""] + [f"Note: {n}." for n in first.notes]
    return "\n".join(line.rstrip() for line in lines) + "\n"
