"""The Rerun blueprints of the recordings: what a reviewer sees when the file opens.

Laid out for a 1600×1000 or 1920×1080 window (checked with ``railmr view --screenshot``), in
two tabs: the summary (:mod:`railmr_mj.apps.summary_view`: the result first, the tab that
opens) and the mechanism, whose layout is:

- left: a 3D close-up of the leading truck and the car end (motions exaggerated, so the
  suspension's work shows), under it the whole vehicle and a short "About" text;
- right: tabs of time series, tabs of damper plots and a row of four hysteresis loops; a
  full-vehicle run (``lateral``) adds the tabs of its lateral motion (accelerations, car-body
  displacement, wheelsets against the flange clearance, creep forces, Wd-weighted comfort) and
  its creep-force arrows to the 3D views.

Every grid has a fixed number of columns (a grid without one re-flows 2×2 into 1×4 on a
wide window). Every plot shows one quantity; where a plot holds two lines or one line per
run, the colour key is in the tab's name and the legend is off, so nothing covers the data.
The blueprint, selection and time panels start collapsed (the compact time bar stays).

:func:`single_blueprint` lays out one run (entities at the root), :func:`comparison_blueprint`
several runs of one track (each run's entities under ``/<run>``): one 3D close-up per run
side by side, and every plot with one line per run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import rerun.blueprint as rrb

from railmr_mj.analysis import comfort
from railmr_mj.apps.summary_view import SummaryPlan, summary_tab, whole_car_eye
from railmr_mj.model.params import Params
from railmr_mj.vocabulary import DAMPERS, PASSENGER_POINTS, TIMELINE, WHEELSET_NUMBERS

__all__ = ["single_blueprint", "comparison_blueprint", "run_colors", "color_name", "Color", "SeriesColors",
           "SERIES_COLORS", "DAMPER_NAMES", "close_up_eye", "whole_vehicle_eye", "scene_contents", "MECHANISM_NAME"]

Color = tuple[int, int, int, int]
_RUN_PALETTE: tuple[Color, ...] = ((80, 160, 255, 255), (255, 150, 40, 255), (90, 210, 120, 255),
                                   (235, 80, 200, 255), (240, 230, 90, 255), (160, 120, 255, 255))
DAMPER_NAMES = {"lr": "leading right", "ll": "leading left", "tr": "trailing right", "tl": "trailing left"}
_CAR = (("vertical", "m/s²"), ("pitch", "rad/s²"), ("roll", "rad/s²"))
_CAR_DISPLACEMENT = (("vertical", "m"), ("pitch", "rad"), ("roll", "rad"))
_FLOOR = ("leading", "centre", "trailing")  # a flexible car body's floor positions (recording_entities.FLOOR_TAGS)


@dataclass(frozen=True)
class SeriesColors:
    """Colours of the two lines of a one-run plot that holds two (the tab names say which)."""

    force: Color = (255, 70, 60, 255)
    force_desired: Color = (235, 235, 235, 255)
    voltage_command: Color = (235, 235, 235, 255)
    voltage: Color = (255, 150, 40, 255)
    wb: Color = (150, 150, 160, 255)
    cc_z: Color = (255, 70, 60, 255)
    rail_right: Color = (235, 235, 235, 255)
    rail_left: Color = (255, 150, 40, 255)
    flange: Color = (255, 70, 60, 255)  # ±δ beside a full vehicle's wheelset lateral displacement


SERIES_COLORS = SeriesColors()
_NO_LEGEND = rrb.PlotLegend(visible=False)


def run_colors(names: Sequence[str]) -> dict[str, Color]:
    """A distinct line colour per run (in order; the palette repeats after six runs)."""
    return {name: _RUN_PALETTE[i % len(_RUN_PALETTE)] for i, name in enumerate(names)}


# ---- 3D ------------------------------------------------------------------------------------

def close_up_eye(params: Params, distance: float = 1.0) -> rrb.EyeControls3D:
    """Camera on the leading truck and the car end, from ahead on the right, a little above.

    ``distance``: factor on the camera's distance (> 1 for narrow views)."""
    v, g = params.vehicle, params.geometry
    target = (v.l + 1.0, 0.0, g.wheel_radius + 1.1)  # truck centre, car end, secondary springs
    dx, dy, dz = (distance * c for c in (4.0, -5.8, 0.9))
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, look_target=target,
                             position=(target[0] + dx, target[1] + dy, target[2] + dz),
                             eye_up=(0.0, 0.0, 1.0))


def whole_vehicle_eye(params: Params) -> rrb.EyeControls3D:
    """Camera on the whole vehicle, from ahead on the right and above, the whole car body in a
    square view (at 1.0 car length its rear end left the view)."""
    g = params.geometry
    target = (0.0, 0.0, 0.6 * g.car_height)
    dist = 1.25 * g.car_length  # from ahead on the right: foreshortened, so it fits a square view
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, look_target=target,
                             position=(0.55 * dist, -0.85 * dist, 0.3 * dist), eye_up=(0.0, 0.0, 1.0))


def scene_contents(prefix: str = "", lateral: bool = False) -> list[str]:
    """Inclusion rules of the 3D scene of one run (its entities under ``prefix``); ``lateral``:
    a full-vehicle run's, with its creep-force arrows."""
    rules = [f"+ {prefix}/{e}/**" for e in ("car_body", "truck", "wheelset", "spring", "rail")]
    rules += [f"+ {prefix}/damper/{d}/strut" for d in DAMPERS]
    return rules + ([f"+ {prefix}/creep_force/arrows"] if lateral else [])


def _scene_view(name: str, prefix: str, eye: rrb.EyeControls3D, lateral: bool = False) -> rrb.Spatial3DView:
    return rrb.Spatial3DView(name=name, origin=prefix or "/", contents=scene_contents(prefix, lateral),
                             eye_controls=eye, line_grid=rrb.LineGrid3D(visible=False))


# ---- plots ---------------------------------------------------------------------------------

def _plot(name: str, entities: Sequence[str], prefixes: Sequence[str]) -> rrb.TimeSeriesView:
    """One plot of ``entities`` (each under every prefix: one line per run), legend off."""
    return rrb.TimeSeriesView(name=name, contents=[f"+ {p}/{e}" for p in prefixes for e in entities],
                              plot_legend=_NO_LEGEND)


def _grid(name: str, columns: int, cells: Sequence[tuple[str, Sequence[str]]],
          prefixes: Sequence[str]) -> rrb.Grid:
    return rrb.Grid(*[_plot(n, ents, prefixes) for n, ents in cells], name=name, grid_columns=columns)


def _tab(title: str, one_run_key: str, run_key: str) -> str:
    """A tab's name with its colour key: the runs' (comparison) or the two lines' (one run)."""
    key = run_key or one_run_key
    return f"{title}: {key}" if key else title


def _lateral_tabs(prefixes: Sequence[str], run_key: str) -> list[rrb.Grid]:
    """The full vehicle's tabs: lateral accelerations (car centre and passenger points), the
    car body's lateral displacement and yaw, each wheelset's lateral displacement against ±δ
    (the flange clearance, red), the creep forces and the Wd-weighted lateral accelerations."""
    flange = f"wheelset, ±flange clearance {color_name(SERIES_COLORS.flange)}"
    return [
        _grid(_tab("Lateral accelerations (m/s²)", "", run_key), 3,
              [("car lateral", ["acceleration/car/lateral"])]
              + [(f"{p} lateral", [f"acceleration/passenger_lateral/{p}"]) for p in PASSENGER_POINTS], prefixes),
        _grid(_tab("Car body lateral", "", run_key), 2,
              [("lateral (m)", ["displacement/car/lateral"]), ("yaw (rad)", ["displacement/car/yaw"])], prefixes),
        _grid(_tab("Wheelset lateral (m)", flange, run_key), 2,
              [(f"wheelset {j} lateral", [f"wheelset_lateral/{j}", "flange_clearance/left",
                                          "flange_clearance/right"]) for j in WHEELSET_NUMBERS], prefixes),
        _grid(_tab("Creep forces (N)", "", run_key), 2,
              [(f"wheelset {j} creep force", [f"creep_force/{j}"]) for j in WHEELSET_NUMBERS], prefixes),
        _grid(_tab("Lateral comfort, Wd-weighted (m/s²)", "", run_key), 3,
              [(f"{loc} Wd", [f"comfort/{loc}/wd"]) for loc in comfort.LOCATIONS], prefixes),
    ]


def _motion_tabs(prefixes: Sequence[str], run_key: str, continuous_comfort: bool, floor: bool = False,
                 lateral: bool = False) -> rrb.Tabs:
    """Car body, passengers, ride comfort, displacement and rail heights: one tab each; a
    flexible car body (``floor``) adds its floor accelerations under the car body's, a full
    vehicle (``lateral``) its lateral tabs (:func:`_lateral_tabs`) after the rail heights.

    One run shows Wb and C_Cz(t) in each comfort cell; a comparison shows C_Cz(t) (or Wb in
    runs shorter than its window), one line per run."""
    c = SERIES_COLORS
    if run_key:
        leaves = ("cc_z",) if continuous_comfort else ("wb",)
        comfort_title = f"Ride comfort, {'C_Cz(t)' if continuous_comfort else 'Wb-weighted'} (m/s²): {run_key}"
    else:
        leaves = ("wb", "cc_z") if continuous_comfort else ("wb",)
        comfort_title = "Ride comfort (m/s²): Wb-weighted" + (
            f" {color_name(c.wb)}, C_Cz(t) {color_name(c.cc_z)}" if continuous_comfort else "")
    rail_key = f"right {color_name(c.rail_right)}, left {color_name(c.rail_left)}"
    return rrb.Tabs(
        _grid(_tab("Car body acceleration", "", run_key), 3,
              [(f"{k} ({u})", [f"acceleration/car/{k}"]) for k, u in _CAR]
              + [(f"floor {t} (m/s²)", [f"acceleration/floor/{t}"]) for t in (_FLOOR if floor else ())],
              prefixes),
        _grid(_tab("Passenger accelerations (m/s²)", "", run_key), 2,
              [(p, [f"acceleration/passenger/{p}"]) for p in PASSENGER_POINTS], prefixes),
        _grid(comfort_title, 3,
              [(f"{loc} comfort", [f"comfort/{loc}/{leaf}" for leaf in leaves]) for loc in comfort.LOCATIONS],
              prefixes),
        _grid(_tab("Car body displacement", "", run_key), 3,
              [(f"{k} ({u})", [f"displacement/car/{k}"]) for k, u in _CAR_DISPLACEMENT], prefixes),
        _grid(_tab("Rail heights (m)", rail_key, run_key), 4,
              [(f"wheelset {j}", [f"rail_height/{j}r", f"rail_height/{j}l"]) for j in WHEELSET_NUMBERS],
              prefixes),
        *(_lateral_tabs(prefixes, run_key) if lateral else ()),
    )


def _damper_tabs(prefixes: Sequence[str], run_key: str) -> rrb.Tabs:
    """Force, voltage, deflection and its rate of the four dampers: a 2×2 grid each.

    One run shows actual and desired force, commanded and filtered voltage; a comparison the
    actual force and filtered voltage, one line per run."""
    c = SERIES_COLORS
    force, voltage = (("force",), ("voltage",)) if run_key else (("force", "force_desired"),
                                                                 ("voltage_command", "voltage"))

    def grid(title: str, one_run_key: str, what: str, leaves: Sequence[str]) -> rrb.Grid:
        # view names unique in the file (railmr view --view NAME): damper, quantity, position
        return _grid(_tab(title, one_run_key, run_key), 2,
                     [(f"{d} {what}: {DAMPER_NAMES[d]}", [f"damper/{d}/{leaf}" for leaf in leaves])
                      for d in DAMPERS], prefixes)

    return rrb.Tabs(
        grid("Damper forces (N)", f"actual {color_name(c.force)}, desired {color_name(c.force_desired)}",
             "force", force),
        grid("Damper voltages (V)", f"commanded {color_name(c.voltage_command)}, filtered {color_name(c.voltage)}",
             "voltage", voltage),
        grid("Damper deflections (m)", "", "deflection", ("deflection",)),
        grid("Damper deflection rates (m/s)", "", "rate", ("deflection_rate",)),
    )


def _hysteresis_row(prefixes: Sequence[str]) -> rrb.Grid:
    """The four force–velocity loops in one row, in the colours of the runs (red for one run).

    The bounds hold the axes (±1.1; the loop fills ±1) in cells wider than tall."""
    bounds = rrb.VisualBounds2D(x_range=(-1.5, 1.5), y_range=(-1.15, 1.15))
    one = len(prefixes) == 1
    return rrb.Grid(*[rrb.Spatial2DView(name=f"{d}: F vs v",
                                        origin=f"{prefixes[0]}/hysteresis/{d}" if one else "/",
                                        contents=[f"+ {p}/hysteresis/{d}/**" for p in prefixes],
                                        visual_bounds=bounds)
                      for d in DAMPERS], grid_columns=4, name="Hysteresis")


_COLOR_NAMES = {(255, 70, 60): "red", (235, 235, 235): "white", (255, 150, 40): "orange",
                (150, 150, 160): "grey", (80, 160, 255): "blue", (90, 210, 120): "green",
                (235, 80, 200): "magenta", (240, 230, 90): "yellow", (160, 120, 255): "violet"}


def color_name(color: Color) -> str:
    """The English name of one of the layout's line colours (for the colour keys)."""
    return _COLOR_NAMES[tuple(color[:3])]


# ---- blueprints ----------------------------------------------------------------------------

def _panels() -> list:
    """Blueprint and selection panels collapsed, the time panel compact, on ``sim_time``."""
    return [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="collapsed", timeline=TIMELINE)]


def _right(prefixes: Sequence[str], run_key: str, continuous_comfort: bool, floor: bool = False,
           lateral: bool = False) -> rrb.Vertical:
    return rrb.Vertical(_motion_tabs(prefixes, run_key, continuous_comfort, floor, lateral),
                        _damper_tabs(prefixes, run_key),
                        _hysteresis_row(prefixes), row_shares=[3, 4, 2])


MECHANISM_NAME = "Mechanism: 3D, motions, dampers"


def _opening_on_summary(plan: SummaryPlan, scenes: Sequence[rrb.Spatial3DView],
                        mechanism: rrb.Horizontal) -> rrb.Blueprint:
    """The summary tab (open) and the mechanism tab after it."""
    return rrb.Blueprint(rrb.Tabs(summary_tab(plan, scenes), mechanism, active_tab=0), *_panels())


def _whole_car_scenes(plan: SummaryPlan, params: Params, ex: str) -> list[rrb.Spatial3DView]:
    """One whole-vehicle view per run side by side, the camera further away the narrower they are."""
    n = len(plan.runs)
    distance = 0.7 if n == 1 else 0.5 * n  # the car body's length fits each view's width
    return [_scene_view(f"Whole vehicle ({ex})" if n == 1 else f"{r.label} ({color_name(r.color)}): whole vehicle",
                        r.prefix, whole_car_eye(params, distance), plan.lateral) for r in plan.runs]


def _factors(exaggeration: float, bending: float | None) -> str:
    """The 3D views' factors, as their names give them."""
    return f"motions ×{exaggeration:g}" + ("" if bending is None else f", bending ×{bending:g}")


def single_blueprint(params: Params, exaggeration: float, plan: SummaryPlan,
                     bending: float | None = None) -> rrb.Blueprint:
    """The layout of one run's recording (entities at the root): the summary tab of ``plan``
    (:func:`railmr_mj.apps.summary_view.summary_tab`), then the mechanism tab. ``bending``: a
    flexible car body's bending factor (named with the motions' in the 3D views; its floor
    accelerations join the car body's plots)."""
    ex = _factors(exaggeration, bending)
    lateral = plan.lateral
    left = rrb.Vertical(
        _scene_view(f"Leading truck and car end ({ex})", "", close_up_eye(params), lateral),
        rrb.Horizontal(_scene_view(f"Vehicle from ahead ({ex})", "", whole_vehicle_eye(params), lateral),
                       rrb.Tabs(rrb.TextDocumentView(name="About this recording", origin="/description"),
                                rrb.TextDocumentView(name="Details", origin="/details")),
                       column_shares=[1, 1]),
        row_shares=[3, 2],
    )
    mechanism = rrb.Horizontal(left, _right([""], "", plan.continuous_comfort, bending is not None, lateral),
                               column_shares=[1, 1],
                               name=MECHANISM_NAME)
    return _opening_on_summary(plan, _whole_car_scenes(plan, params, ex), mechanism)


def comparison_blueprint(runs: Sequence[str], params: Params, exaggeration: float,
                         plan: SummaryPlan, bending: float | None = None) -> rrb.Blueprint:
    """The layout of several runs' recording (run ``r``'s entities under ``/r``): the summary
    tab of ``plan``, then the mechanism tab.

    Mechanism, left: one close-up per run side by side, the "About" text under them; right:
    the plots of :func:`single_blueprint` with one line per run (colours :func:`run_colors`,
    named in each tab's name); ``bending`` as in :func:`single_blueprint`."""
    colors = run_colors(runs)
    key = ", ".join(f"{r} {color_name(c)}" for r, c in colors.items())
    ex = _factors(exaggeration, bending)
    scenes = rrb.Horizontal(*[_scene_view(f"{r} ({color_name(colors[r])}), {ex}", f"/{r}",
                                          close_up_eye(params, 1.3), plan.lateral) for r in runs])
    texts = rrb.Tabs(rrb.TextDocumentView(name="About this comparison", origin="/description"),
                     *[rrb.TextDocumentView(name=f"Details: {r}", origin=f"/{r}/details") for r in runs])
    left = rrb.Vertical(scenes, texts, row_shares=[3, 2])
    prefixes = [f"/{r}" for r in runs]
    mechanism = rrb.Horizontal(left, _right(prefixes, key, plan.continuous_comfort, bending is not None,
                                            plan.lateral),
                               column_shares=[1, 1],
                               name=MECHANISM_NAME)
    return _opening_on_summary(plan, _whole_car_scenes(plan, params, ex), mechanism)
