"""The summary tab of a recording: the result first, the tab a recording opens on.

One job: the blueprint of the summary (:func:`summary_tab`), for one run or several on one
track, laid out for a 1600×1000 or 1920×1080 window:

- left: the metrics table from the settle time on (``/summary/metrics``, the numbers
  ``railmr run`` prints; :mod:`railmr_mj.apps.recording_metrics`) over the whole vehicle in
  3D, one view per run, each framing the whole car body (:func:`whole_car_eye`);
- right: the car body's column of plots beside a tab per passenger point (the one with the
  largest Wb RMS open): the Wb-weighted vertical acceleration of each run, its difference to
  the first run (comparisons), the running Wb RMS from the settle time on and the running
  comfort index C_Cz(t) of EN 12299 (runs of at least one 5 s window); a full-vehicle run also
  its Wd-weighted lateral acceleration (``comfort/<location>/wd``).

Every plot has one line per run in the run's colour (:func:`railmr_mj.apps.layout.run_colors`,
the colours of every other view) and a legend naming the run by its mode label; every view has
a title. The Wb and C_Cz(t) lines are the recording's ``comfort/<location>/{wb,cc_z}`` series,
renamed and recoloured in these plots only (view overrides); the running RMS and the
difference are their own series (:mod:`railmr_mj.apps.recording_summary`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import rerun as rr
import rerun.blueprint as rrb

from railmr_mj.analysis import comfort
from railmr_mj.apps.recording_entities import DIFFERENCE, RUNNING_RMS
from railmr_mj.model.params import Params
from railmr_mj.vocabulary import PASSENGER_POINTS

__all__ = ["SummaryRun", "SummaryPlan", "summary_tab", "whole_car_eye", "location_title", "METRICS_ENTITY",
           "SUMMARY_NAME"]

METRICS_ENTITY = "summary/metrics"  # the metrics table (a root entity of every recording)
SUMMARY_NAME = "Summary"
_LEGEND = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True)


@dataclass(frozen=True)
class SummaryRun:
    """One run of the summary: its legend name (mode label), entity prefix and line colour."""

    label: str
    prefix: str  # "" (one run at the root) or "/<run>"
    color: tuple[int, int, int, int]


@dataclass(frozen=True)
class SummaryPlan:
    """What the summary shows: the runs (the first is the reference of the differences), the
    settle time t_start and the duration (s), the passenger point whose tab opens, and whether
    the runs are long enough for C_Cz(t); ``lateral``: the runs are of the full vehicle (their
    lateral series and creep arrows are drawn)."""

    runs: tuple[SummaryRun, ...]
    t_start: float
    duration: float
    focus: str
    continuous_comfort: bool
    lateral: bool = False


def location_title(loc: str) -> str:
    return "car body" if loc == "car" else f"passenger {loc}"


def whole_car_eye(params: Params, distance: float = 1.0) -> rrb.EyeControls3D:
    """Camera on the whole vehicle from the right side, a little ahead and above, far enough
    that the whole car body (and the wheelsets under it) fits a view about as wide as tall.

    ``distance``: factor on the camera's distance (< 1 for a wide view, > 1 for a narrower one)."""
    g, v = params.geometry, params.vehicle
    top = g.wheel_radius + v.hwp + abs(v.htp) + v.hts + g.car_height  # roof, design position (m)
    target = (0.0, 0.0, 0.5 * top)
    d = 1.15 * distance * g.car_length  # m: the car length and a margin at the viewer's field of view
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, look_target=target,
                             position=(0.35 * d, -0.95 * d, target[2] + 0.25 * d), eye_up=(0.0, 0.0, 1.0))


def _time_axis(duration: float) -> rrb.TimeAxis:
    """The whole run on every summary plot, so their time axes line up (the running RMS starts
    at the settle time, C_Cz(t) after its first window)."""
    span = rr.TimeRange(start=rr.TimeRangeBoundary.absolute(seconds=0.0),
                        end=rr.TimeRangeBoundary.absolute(seconds=duration))
    return rrb.TimeAxis(view_range=span)


def _plot(name: str, runs: Sequence[SummaryRun], leaf: str, loc: str, overrides: bool,
          duration: float) -> rrb.TimeSeriesView:
    """One quantity at one location, a line per run; ``overrides``: name and colour the
    recording's own series after the run here."""
    paths = [f"{r.prefix}/comfort/{loc}/{leaf}" for r in runs]
    over = ({p: rr.SeriesLines(names=r.label, colors=[r.color]) for p, r in zip(paths, runs)}
            if overrides else None)
    return rrb.TimeSeriesView(name=name, contents=[f"+ {p}" for p in paths], overrides=over,
                              plot_legend=_LEGEND, axis_x=_time_axis(duration))


def _column(plan: SummaryPlan, loc: str) -> rrb.Vertical:
    """The plots of one location, top to bottom."""
    where, runs, end = location_title(loc), plan.runs, plan.duration
    views = [_plot(f"{where}: Wb-weighted vertical acceleration (m/s²)", runs, "wb", loc, True, end)]
    if plan.lateral:
        views.append(_plot(f"{where}: Wd-weighted lateral acceleration (m/s²)", runs, "wd", loc, True, end))
    if len(runs) > 1:
        views.append(_plot(f"{where}: Wb-weighted, run − {runs[0].label} (m/s²)", runs[1:], DIFFERENCE, loc,
                           False, end))
    views.append(_plot(f"{where}: running Wb RMS from t = {plan.t_start:g} s (m/s²)", runs, RUNNING_RMS, loc,
                       False, end))
    if plan.continuous_comfort:
        views.append(_plot(f"{where}: C_Cz(t), {comfort.CC_WINDOW:g} s running Wb RMS (m/s²)", runs, "cc_z",
                           loc, True, end))
    return rrb.Vertical(*views, name=where[0].upper() + where[1:])


def summary_tab(plan: SummaryPlan, scenes: Sequence[rrb.Spatial3DView]) -> rrb.Horizontal:
    """The summary: metrics table and ``scenes`` (the whole-vehicle 3D views) on the left, the
    car body's plots and the passenger points' tabs on the right."""
    key = ", ".join(r.label for r in plan.runs)
    table = rrb.TextDocumentView(name=f"Metrics from t = {plan.t_start:g} s (as railmr run prints them)",
                                 origin=f"/{METRICS_ENTITY}")
    left = rrb.Vertical(table, rrb.Horizontal(*scenes, name="Whole vehicle"), row_shares=[3, 2])
    points = rrb.Tabs(*[_column(plan, p) for p in PASSENGER_POINTS], active_tab=PASSENGER_POINTS.index(plan.focus),
                      name="Passenger points")
    right = rrb.Horizontal(_column(plan, "car"), points, column_shares=[1, 1])
    return rrb.Horizontal(left, right, column_shares=[2, 3], name=f"{SUMMARY_NAME}: {key}")
