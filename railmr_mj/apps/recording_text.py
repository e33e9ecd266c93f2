"""The Markdown documents of a recording: a short "About" (read without scrolling) and "Details".

:func:`about` is what the mechanism tab shows beside its 3D views: the run, the exaggeration and
the 3D colour key.
:func:`details` holds the rest (every series and unit, the hysteresis scales, the manifest).
:func:`comparison_about` introduces a recording of several runs, its numbers from the settle
time (:mod:`railmr_mj.apps.recording_metrics`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Mapping

from railmr_mj.analysis import comfort
from railmr_mj.apps.recording_entities import flange_clearance
from railmr_mj.apps.recording_metrics import RunMetrics, metric_cell
from railmr_mj.model.params import Params
from railmr_mj.sim.scenario import Result
from railmr_mj.vocabulary import DAMPERS

__all__ = ["SceneText", "about", "details", "comparison_about", "run_title"]

_COLOR_KEY = ("Colours: **blue** secondary suspension, **orange** primary, **red** MR dampers, "
              "**green** passenger points; hover a part for its name.")


@dataclass(frozen=True)
class SceneText:
    """What the documents say about the 3D scene of a recording."""

    exaggeration: float
    fps: float  # Hz of the 3D frames
    n_frames: int
    about_track: bool  # motions exaggerated about the rail plane (True) or the design position
    damper_offset: float  # m, the damper lines drawn ahead of their secondary springs
    bending: float | None = None  # a flexible car body's bending factor; None: rigid
    lateral: bool = False  # the full vehicle: its lateral motion and creep forces are drawn
    creep: float = 1.0  # N per m of the creep arrows (recording_log.creep_scale)


def _bending_line(scene: SceneText) -> list[str]:
    if scene.bending is None:
        return []
    return ["", f"**The car body bends, drawn ×{scene.bending:g}** (its rigid motion ×{scene.exaggeration:g}): "
            "**yellow** its bent floor and roof edges and its EN 12299 floor points (above the bogies, "
            "centre), **white** the straight edges of its rigid motion alone."]


def run_title(result: Result) -> str:
    """"<mode>, <device> device, <engine> engine" of a run."""
    return (f"{result.meta.get('mode_name', result.mode)}, {result.meta.get('device', 'spencer-mr')} "
            f"device, {result.engine} engine")


def _run_line(result: Result, params: Params) -> str:
    n = len(result.t)
    duration = float(result.t[-1] - result.t[0]) if n > 1 else 0.0
    return (f"{result.meta.get('profile', '?')}; V = {params.vehicle.V:g} m/s "
            f"({params.vehicle.V * 3.6:.4g} km/h); {duration:g} s at dt = {result.dt:g} s.")


def _lateral_line(scene: SceneText) -> list[str]:
    if not scene.lateral:
        return []
    about = ("about the line through the track centreline under the four wheelsets (that line at "
             "true scale)" if scene.about_track else "about the design position")
    return ["", f"**Full vehicle: the lateral motion and yaw are drawn ×{scene.exaggeration:g} too**, "
            f"{about}; **magenta** arrows: the creep forces on the wheelsets "
            f"(1 m = {scene.creep / 1e3:.3g} kN)."]


def _scene_lines(scene: SceneText, dt: float) -> list[str]:
    about = ("about the plane through the 8 wheel-rail contact heights (that plane at true scale)"
             if scene.about_track else "about the design position")
    return [f"**3D: all motions ×{scene.exaggeration:g}**, {about}. The vehicle stays at x = 0 and "
            f"the track runs under it. 3D at {scene.fps:g} Hz, plots at {1 / dt:g} Hz.",
            *_bending_line(scene), *_lateral_line(scene), "", _COLOR_KEY]


def about(result: Result, params: Params, scene: SceneText) -> str:
    """The short text beside the 3D views (a dozen lines)."""
    lines = [f"**{run_title(result)}**: {_run_line(result, params)}", ""]
    lines += _scene_lines(scene, result.dt)
    lines += ["", "Plots: SI units; the tab's name gives the colours of a plot's two lines. "
              "Hysteresis: damper force F (up) against deflection rate v, each over its largest value.", "",
              "Every series and the manifest: the *Details* tab; every metric from the settle time: "
              "the *Summary* tab."]
    return "\n".join(lines) + "\n"


def comparison_about(results: Mapping[str, Result], params: Params, scene: SceneText,
                     colors: Mapping[str, str], metrics: Mapping[str, RunMetrics]) -> str:
    """The text of a comparison: the runs, their line colours and two headline numbers each,
    from the settle time on (``metrics``: :func:`railmr_mj.apps.recording_metrics.run_metrics`)."""
    first = next(iter(results.values()))
    t0 = next(iter(metrics.values())).t_start
    lines = [f"**Comparison on one track**: {_run_line(first, params)}", "",
             f"| run | line | mode, device, engine | car-body Wb RMS, t ≥ {t0:g} s | "
             f"RMS car-body vertical acceleration, t ≥ {t0:g} s |",
             "|---|---|---|---|---|"]
    for name, res in results.items():
        m = metrics[name].metrics
        lines.append(f"| `{name}` | {colors[name]} | {run_title(res)} | "
                     f"{metric_cell(m[comfort.metric_name('car', 'wb_rms')])} m/s² | "
                     f"{metric_cell(m['vertical'])} m/s² |")
    lines += ["", f"(From t = {t0:g} s, the settle time, as `railmr run` reports them; every metric: "
              "the *Summary* tab.)", ""]
    lines += _scene_lines(scene, first.dt)
    lines += ["", "Every plot has one line per run, in the colours above. Each run's series are under "
              "`/<run>/…`, with the entity names of a one-run recording; each run's *Details* tab "
              "has its series and manifest."]
    return "\n".join(lines) + "\n"


def _details_scene(scene: SceneText, dt: float) -> list[str]:
    return [
        "## 3D scene",
        f"- **All motions are exaggerated ×{scene.exaggeration:g}** (body coordinates and rail "
        "heights), so millimetre motions show"
        + (", about the plane fitted through the 8 wheel-rail contact heights of each frame "
           "(that plane's own heave, grade and cross-level are drawn at true scale)."
           if scene.about_track else ", about the design position.")
        + " Sizes are the parameters' geometry.",
        f"- Subsampled to {scene.fps:g} Hz ({scene.n_frames} frames); the time series are at the "
        f"full engine rate (1/dt = {1 / dt:g} Hz).",
        "- The vehicle stays at x = 0 and the track runs under it (x forward, y left, z up).",
        "- Bodies are placed by MuJoCo kinematics of the MJCF model (positions only, no "
        "physics re-run). With the paper's wheelset input reading (docs/model.md §4.6) the axle "
        "boxes move dp/a times the rail height, so wheels sit off the drawn rails by (dp/a − 1) "
        "times the exaggerated rail height; with `rigid` they sit on them.",
        f"- {_COLOR_KEY} The damper lines are drawn {scene.damper_offset:g} m ahead of the "
        "secondary spring they act beside; the passenger points are Equation 23's.",
        *([] if scene.bending is None else [
            f"- **The flexible car body's bending is drawn ×{scene.bending:g}**, its rigid motion "
            f"×{scene.exaggeration:g}: bending is tens of times smaller than the suspension's motion, "
            "so at one factor it would not show. The car body is cut into slices along the bent axis; "
            "the analytic engine's axis is the modal superposition Σφ_k(x)·η_k, the MuJoCo engine's "
            "its chain's segments; the rigid part is the motion the modes carry none of "
            "(docs/model.md §9). The springs, dampers and points on the car body follow the bend."]),
        *([] if not scene.lateral else [
            f"- **The full vehicle's lateral displacements and yaws are drawn ×{scene.exaggeration:g}**, "
            "the factor of the vertical motions"
            + (", about the least-squares line through the track centreline under the four wheelsets "
               "(its offset and direction at true scale), as the rails' lateral positions"
               if scene.about_track else ", about the design position")
            + ". Each body (car body, bogie, wheelset) and every point on it is moved sideways and "
            "turned about its own centre after the MJCF's kinematics of its vertical motion "
            "(the MJCF is the vertical model's). Roll is the vertical model's coordinate.",
            f"- The creep forces (positive left) are the magenta arrows at the wheelsets, "
            f"1 m per {scene.creep / 1e3:.4g} kN."]),
        "",
    ]


def _details_lateral(result: Result) -> list[str]:
    """The full vehicle's series (docs/model.md §11.7)."""
    delta = flange_clearance(result)
    return [
        "- Full vehicle: `acceleration/car/lateral` and `acceleration/passenger_lateral/*`: lateral "
        "acceleration (m/s², positive left) at the car-body centre and the passenger points "
        "(a_y = ÿ_c + x_p·ψ̈_c + z_p·θ̈_c); `displacement/car/{lateral,yaw}` (m, rad);",
        "  `wheelset_lateral/<j>`: wheelset lateral displacement from the track centreline (m) beside "
        f"`flange_clearance/{{left,right}}` = ±{delta * 1e3:g} mm, the flange clearance of the "
        "nonlinear contact (lateral_vehicle.toml [nonlinear], or --params'; this linear run has no flange);",
        "  `creep_force/<j>`: lateral wheel–rail force on wheelset j (N, positive left: creep and "
        "gravitational stiffness); `comfort/<location>/wd`: Wd-weighted lateral acceleration (m/s², "
        "ISO 2631-1 / EN 12299).",
    ]


def _details_series(scales: Mapping[str, tuple[float, float]], floor: bool = False,
                    lateral: Result | None = None) -> list[str]:
    lines = [
        "## Time series (SI)",
        "- `acceleration/car/*`: car-body vertical (m/s²), pitch and roll (rad/s²), at its centre "
        "section (bending included);" if floor else
        "- `acceleration/car/*`: car-body vertical (m/s²), pitch and roll (rad/s²);",
        "  `acceleration/passenger/*`: Equation-23 points (m/s²).",
        *(["  `acceleration/floor/{leading,centre,trailing}`: the flexible car body's vertical floor "
           "accelerations (m/s²) at EN 12299's positions, above each bogie centre and at the car centre."]
          if floor else []),
        "- `damper/<d>/*`: force on the car body (N, up), desired force (N, gaps where the "
        "controller has none), commanded and filtered voltage (V), deflection (m), rate (m/s).",
        "- `rail_height/<wheelset><side>`: rail height under each wheel (m).",
        "- `comfort/<location>/wb`: Wb-weighted vertical acceleration (m/s², ISO 2631-4 / "
        "EN 12299) at the car-body centre and the passenger points; `comfort/<location>/cc_z`: "
        f"EN 12299 continuous comfort C_Cz(t), its {comfort.CC_WINDOW:g} s running RMS (m/s²).",
        *(_details_lateral(lateral) if lateral is not None else []),
        "",
        "## Hysteresis",
        "x = deflection rate / scale, y = −force / scale (2D views draw y down, so positive "
        "force is up). Scales:",
    ]
    for d in DAMPERS:
        rs, fs = scales[d]
        lines.append(f"- {d}: rate {rs:.4g} m/s, force {fs:.4g} N")
    return lines


def details(result: Result, params: Params, scene: SceneText,
            scales: Mapping[str, tuple[float, float]], manifest: Mapping[str, Any] | None) -> str:
    """Everything about the recording: run, scene, series, hysteresis scales, manifest."""
    lines = [f"# railmr run: {run_title(result)}", "",
             f"- track: {result.meta.get('profile', '?')}",
             f"- speed V = {params.vehicle.V:g} m/s ({params.vehicle.V * 3.6:.4g} km/h), "
             f"wheelset input: {result.meta.get('wheelset_input', 'paper')}",
             f"- {len(result.t)} samples, dt = {result.dt:g} s; parameters sha256 "
             f"{params.digest()[:16]}…", ""]
    lines += _details_scene(scene, result.dt)
    lines += _details_series(scales, result.floor is not None, result if result.lateral is not None else None)
    if manifest is not None:
        lines += ["", "## Manifest", "```json", json.dumps(manifest, indent=1), "```"]
    return "\n".join(lines) + "\n"
