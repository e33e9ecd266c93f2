"""Logging one run into a Rerun recording: geometry, 3D frames, rails, series, hysteresis.

One job: write the entities of :mod:`railmr_mj.apps.recording_entities` for one
:class:`~railmr_mj.sim.scenario.Result` into a recording stream (or under a run's prefix of a
comparison, :class:`UnderPrefix`), bulk-logged with ``send_columns``; the positions come from
:mod:`railmr_mj.apps.recording_kinematics`. A full-vehicle run adds its lateral series and its
creep forces as arrows (:func:`railmr_mj.apps.recording_entities.lateral_entities`). It reads
the Result only: it never re-runs physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import rerun as rr

from railmr_mj.analysis import comfort, weighting
from railmr_mj.apps.layout import SERIES_COLORS, Color
from railmr_mj.apps.recording_bending import Bending, beam_of, drawn_offsets
from railmr_mj.apps.recording_entities import (
    BODY_ENTITIES,
    CAR_AXES,
    DAMPER_SERIES,
    FLANGE_SIDES,
    FLOOR_TAGS,
    LATERAL_CAR,
    LATERAL_DISPLACEMENT,
    RAIL_TAGS,
    flange_clearance,
    frame_indices,
    is_flexible,
    is_full,
)
from railmr_mj.apps.recording_kinematics import (
    Frames,
    kinematics,
    lateral_line,
    lateral_rail_profile,
    rail_profile,
    scene_model,
    track_plane,
)
from railmr_mj.model.params import Params
from railmr_mj.sim.scenario import Result
from railmr_mj.vocabulary import (
    DAMPERS,
    PASSENGER_POINTS,
    TABLE3_UNITS,
    TIMELINE,
    WHEELSET_NUMBERS,
    unit_of_coordinate,
)

__all__ = ["COLORS", "RunStyle", "UnderPrefix", "Drawing", "hysteresis_scales", "open_stream", "log_run",
           "markdown_doc", "creep_scale", "CREEP_ARROW"]


COLORS = {
    "car": (190, 198, 210, 90),
    "truck": (70, 70, 80, 170),
    "wheel": (140, 140, 155, 255),
    "secondary": (50, 150, 255, 255),
    "primary": (255, 150, 25, 255),
    "damper": (230, 25, 25, 255),
    "rail": (160, 160, 170, 255),
    "passenger": (40, 200, 90, 255),
    "bent": (255, 215, 40, 255),  # a flexible car body's bent edges
    "straight": (235, 235, 235, 150),  # the straight edges its rigid motion alone would give
    "floor": (255, 215, 40, 255),  # the EN 12299 floor positions
    "creep": (255, 60, 200, 255),  # a full vehicle's creep forces on the wheelsets
}
CREEP_ARROW = 1.5  # m: the length the largest creep force of a run is drawn
BENT_SLICES = 24  # boxes along a flexible car body (about 1 m each on 25 m)


def hysteresis_scales(results: Sequence[Result]) -> dict[str, tuple[float, float]]:
    """Per damper (max |δ̇|, max |F|) over the runs, 1 where zero (a passive run has zero force)."""
    scales = {}
    for i, d in enumerate(DAMPERS):
        rate = max(np.nanmax(np.abs(r.deflection_rate[:, i])) for r in results)
        force = max(np.nanmax(np.abs(r.force[:, i])) for r in results)
        scales[d] = (float(rate) if rate > 0 else 1.0, float(force) if force > 0 else 1.0)
    return scales


def open_stream(path: Path, application_id: str, recording_id: str | None) -> rr.RecordingStream:
    """A recording stream saving to ``path`` (its parent is created; failures are OSError)."""
    path.parent.mkdir(parents=True, exist_ok=True)  # an unwritable place is an OSError
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    try:
        rec.save(path)
    except RuntimeError as exc:  # Rerun reports file errors as RuntimeError
        raise OSError(f"cannot write the recording {path}: {exc}") from None
    return rec


def _log_static_geometry(rec: rr.RecordingStream, params: Params, ex: float, bent: bool = False) -> None:
    """Boxes and cylinders of each body, in the body's own frame, and the passenger points
    (``bent``: not the car body's, which :func:`_log_bent_car_body` draws per frame)."""
    v, geo = params.vehicle, params.geometry
    if not bent:
        rec.log("car_body", rr.Boxes3D(
            centers=[(0.0, 0.0, -v.hcs + geo.car_height / 2)],
            half_sizes=[(geo.car_length / 2, geo.car_width / 2, geo.car_height / 2)],
            colors=[COLORS["car"]], fill_mode="solid", labels=[f"car body (motion ×{ex:g})"],
            show_labels=False),
            static=True)
        rec.log("car_body/passenger_points", rr.Points3D(
            _passenger_xyz(params), radii=0.12, colors=[COLORS["passenger"]], labels=list(PASSENGER_POINTS),
            show_labels=False), static=True)
    for ent in ("truck/leading", "truck/trailing"):
        rec.log(ent, rr.Boxes3D(
            half_sizes=[(geo.truck_length / 2, geo.truck_width / 2, geo.truck_height / 2)],
            colors=[COLORS["truck"]], fill_mode="solid",
            labels=[f"{ent.split('/')[1]} truck (motion ×{ex:g})"], show_labels=False), static=True)
    axle_r, wheel_w = 0.25 * geo.wheel_radius, 0.3 * geo.wheel_radius
    along_y = rr.RotationAxisAngle(axis=(1.0, 0.0, 0.0), degrees=90.0)
    for j in WHEELSET_NUMBERS:
        rec.log(f"wheelset/{j}", rr.Cylinders3D(
            lengths=[2 * v.a, wheel_w, wheel_w],
            radii=[axle_r, geo.wheel_radius, geo.wheel_radius],
            centers=[(0.0, 0.0, 0.0), (0.0, -v.a, 0.0), (0.0, v.a, 0.0)],
            rotation_axis_angles=[along_y] * 3,
            colors=[COLORS["wheel"]] * 3, fill_mode="solid",
            labels=[f"wheelset {j}", "", ""], show_labels=False), static=True)


def _passenger_xyz(params: Params) -> list[tuple[float, float, float]]:
    """The Equation-23 passenger points in the car body's frame (m), [fr fl rr rl]."""
    pas = params.passenger
    return [(sx * pas.xd, -sy * pas.yd, pas.zd) for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))]


def bent_slices(params: Params, bending: Bending) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bent car body as :data:`BENT_SLICES` boxes along it, in its frame, per 3D frame:
    centres (F, S, 3) on the drawn axis, half sizes (S, 3), and quaternions (F, S, 4) (Rerun
    xyzw) turning each slice to the axis's slope (a rise ahead is a negative turn about +y)."""
    v, geo = params.vehicle, params.geometry
    edges = np.linspace(-0.5 * geo.car_length, 0.5 * geo.car_length, BENT_SLICES + 1)
    xs = 0.5 * (edges[1:] + edges[:-1])
    lift, slope = bending.at(xs), bending.slope(xs)  # (F, S)
    nf = len(lift)
    centres = np.empty((nf, BENT_SLICES, 3))
    centres[..., 0] = xs
    centres[..., 1] = 0.0
    centres[..., 2] = -v.hcs + 0.5 * geo.car_height + lift
    half = np.tile([0.5 * (edges[1] - edges[0]), 0.5 * geo.car_width, 0.5 * geo.car_height], (BENT_SLICES, 1))
    angle = -np.arctan(slope)
    quat = np.zeros((nf, BENT_SLICES, 4))
    quat[..., 1], quat[..., 3] = np.sin(0.5 * angle), np.cos(0.5 * angle)
    return centres, half, quat


def _log_bent_car_body(rec: rr.RecordingStream, frames: list, params: Params, bending: Bending,
                       ex: float) -> None:
    """A flexible car body, per 3D frame in its (centre section's) frame: its slices, its bent
    floor and roof edges on the side facing the cameras (yellow) against the straight edges of
    its rigid motion alone (white), the passenger points and the floor positions, all on the
    drawn bend (:mod:`railmr_mj.apps.recording_bending`)."""
    v, geo = params.vehicle, params.geometry
    label = f"car body (motion ×{ex:g}, bending ×{bending.factor:g})"
    centres, half, quat = bent_slices(params, bending)
    nf, ns = centres.shape[:2]
    rec.log("car_body", rr.Boxes3D.from_fields(colors=[COLORS["car"]], fill_mode="solid", labels=[label],
                                               show_labels=False), static=True)
    rec.send_columns("car_body", indexes=frames, columns=rr.Boxes3D.columns(
        centers=centres.reshape(-1, 3), half_sizes=np.tile(half, (nf, 1)),
        quaternions=quat.reshape(-1, 4)).partition([ns] * nf))
    inside = np.abs(bending.x) <= 0.5 * geo.car_length + 1e-9
    x = bending.x[inside]
    side = -0.5 * geo.car_width - 0.02  # the right side (y < 0), which the cameras look at
    levels = (-v.hcs, -v.hcs + geo.car_height)  # floor and roof (m, car body frame)
    for ent, offsets, color, radius in (("car_body/bending/floor_line", bending.offsets, COLORS["bent"], 0.05),
                                        ("car_body/bending/rigid_line", bending.rigid, COLORS["straight"], 0.025)):
        strips = [np.column_stack((x, np.full(x.size, side), z + row[inside])) for row in offsets for z in levels]
        rec.log(ent, rr.LineStrips3D.from_fields(colors=color, radii=radius), static=True)
        rec.send_columns(ent, indexes=frames, columns=rr.LineStrips3D.columns(strips=strips).partition(
            [len(levels)] * nf))
    pas = np.array(_passenger_xyz(params))
    lift = bending.at(pas[:, 0])  # (F, 4)
    points = np.broadcast_to(pas, (nf, 4, 3)).copy()
    points[..., 2] += lift
    rec.log("car_body/passenger_points", rr.Points3D.from_fields(
        radii=0.12, colors=[COLORS["passenger"]], labels=list(PASSENGER_POINTS), show_labels=False), static=True)
    rec.send_columns("car_body/passenger_points", indexes=frames,
                     columns=rr.Points3D.columns(positions=points.reshape(-1, 3)).partition([4] * nf))
    floor_x = np.array([v.l, 0.0, -v.l])  # above the leading bogie, centre, above the trailing bogie
    floor = np.zeros((nf, 3, 3))
    floor[..., 0] = floor_x
    floor[..., 1] = side
    floor[..., 2] = -v.hcs + bending.at(floor_x)
    rec.log("car_body/floor_points", rr.Points3D.from_fields(
        radii=0.16, colors=[COLORS["floor"]], labels=[f"floor {t}" for t in FLOOR_TAGS], show_labels=False),
        static=True)
    rec.send_columns("car_body/floor_points", indexes=frames,
                     columns=rr.Points3D.columns(positions=floor.reshape(-1, 3)).partition([3] * nf))


def _log_frames(rec: rr.RecordingStream, frames: list, kin: Frames) -> None:
    """Body transforms, spring lines and damper struts, one row per 3D frame."""
    nf = len(next(iter(kin.pos.values())))
    for name, ent in BODY_ENTITIES.items():
        rec.send_columns(ent, indexes=frames,
                         columns=rr.Transform3D.columns(translation=kin.pos[name], quaternion=kin.quat[name]))
    for g, arr in kin.springs.items():
        cls = "primary" if g.startswith("primary") else "secondary"
        rec.log(f"spring/{g}", rr.LineStrips3D.from_fields(
            colors=COLORS[cls], radii=0.025 if cls == "primary" else 0.04), static=True)
        k_per = arr.shape[1]
        rec.send_columns(f"spring/{g}", indexes=frames, columns=rr.LineStrips3D.columns(
            strips=list(arr.reshape(nf * k_per, 2, 3))).partition([k_per] * nf))
    for d, arr in kin.struts.items():
        rec.log(f"damper/{d}/strut", rr.LineStrips3D.from_fields(
            colors=COLORS["damper"], radii=0.07, labels=[f"MR damper {d}"], show_labels=False), static=True)
        rec.send_columns(f"damper/{d}/strut", indexes=frames,
                         columns=rr.LineStrips3D.columns(strips=list(arr)))


def _log_rails(rec: rr.RecordingStream, frames: list, result: Result, params: Params,
               idx: np.ndarray, ex: float, plane: np.ndarray | None) -> None:
    """Rails under the vehicle, rebuilt from the recorded rail heights (vehicle frame x)."""
    v = params.vehicle
    t = np.asarray(result.t, dtype=float)
    sigma, zr = rail_profile(result, params)
    full = is_full(result)
    if full:  # the full vehicle's rails also move sideways, exaggerated about the track's line
        sigma_y, yr = lateral_rail_profile(result, params)
        line = lateral_line(result, params) if plane is not None else None
    x_front = v.l + v.b  # wheelset 1
    x_grid = np.arange(-x_front - 6.0, x_front + 6.0 + 1e-9, 0.25)  # m: 4 points per 1 m wavelength
    for side, col, y in (("right", 0, -v.a), ("left", 1, v.a)):
        strips = []
        for k in idx:
            s = v.V * t[k] + (x_grid - x_front)
            inside = (s >= sigma[0]) & (s <= sigma[-1])
            z = np.interp(s[inside], sigma, zr[:, col])
            if plane is not None:
                r0, g, h = plane[k]
                ref = r0 + g * x_grid[inside] + h * y
                z = ref + ex * (z - ref)
            else:
                z = ex * z
            lateral = np.full(z.size, y)
            if full:
                dy = np.interp(s[inside], sigma_y, yr[:, col])
                ref_y = 0.0 if line is None else line[k, 0] + line[k, 1] * x_grid[inside]
                lateral = y + ref_y + ex * (dy - ref_y)
            strips.append(np.column_stack((x_grid[inside], lateral, z)))
        rec.log(f"rail/{side}", rr.LineStrips3D.from_fields(
            colors=COLORS["rail"], radii=0.03, labels=[f"{side} rail (height ×{ex:g})"], show_labels=False),
            static=True)
        rec.send_columns(f"rail/{side}", indexes=frames, columns=rr.LineStrips3D.columns(strips=strips))


@dataclass(frozen=True)
class RunStyle:
    """How one run's series are named and coloured: alone (no name) or as run ``name`` of several."""

    name: str | None = None
    color: Color | None = None

    def series(self, legend: str, color: Color | None) -> rr.SeriesLines:
        label = f"{self.name}: {legend}" if self.name else legend
        chosen = self.color or color
        return rr.SeriesLines(names=label, colors=None if chosen is None else [chosen])


def _series(rec: rr.RecordingStream, full: list, ent: str, values: np.ndarray, style: rr.SeriesLines) -> None:
    rec.log(ent, style, static=True)
    rec.send_columns(ent, indexes=full,
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _log_time_series(rec: rr.RecordingStream, result: Result, style: RunStyle) -> None:
    """Every scalar series at the full engine rate (:func:`time_series_entities`)."""
    full = [rr.TimeColumn(TIMELINE, duration=np.asarray(result.t, dtype=float))]
    for i, key in enumerate(CAR_AXES):
        _series(rec, full, f"acceleration/car/{key}", result.qdd[:, i],
                style.series(f"{key} ({TABLE3_UNITS[key]})", None))
    if result.floor is not None:  # a flexible car body's EN 12299 floor positions
        for i, tag in enumerate(FLOOR_TAGS):
            _series(rec, full, f"acceleration/floor/{tag}", result.floor[:, i],
                    style.series(f"floor {tag} (m/s²)", None))
    for i, p in enumerate(PASSENGER_POINTS):
        _series(rec, full, f"acceleration/passenger/{p}", result.passenger[:, i],
                style.series(f"{p} ({TABLE3_UNITS[p]})", None))
    for i, key in enumerate(CAR_AXES):
        _series(rec, full, f"displacement/car/{key}", result.q[:, i],
                style.series(f"{key} ({unit_of_coordinate(i)})", None))
    for i, d in enumerate(DAMPERS):
        for leaf, (legend, unit, attr) in DAMPER_SERIES.items():
            _series(rec, full, f"damper/{d}/{leaf}", getattr(result, attr)[:, i],
                    style.series(f"{d} {legend} ({unit})", getattr(SERIES_COLORS, leaf, None)))
    for i, tag in enumerate(RAIL_TAGS):
        side = SERIES_COLORS.rail_right if tag.endswith("r") else SERIES_COLORS.rail_left
        _series(rec, full, f"rail_height/{tag}", result.rails[:, i], style.series(f"{tag} (m)", side))
    _log_comfort(rec, result, style)
    if is_full(result):
        _log_lateral_series(rec, result, style)


def _log_lateral_series(rec: rr.RecordingStream, result: Result, style: RunStyle) -> None:
    """The full vehicle's series at the full engine rate
    (:func:`railmr_mj.apps.recording_entities.lateral_entities`)."""
    t = np.asarray(result.t, dtype=float)
    full = [rr.TimeColumn(TIMELINE, duration=t)]
    _series(rec, full, f"acceleration/car/{LATERAL_CAR}", result.lateral[:, 0], style.series("lateral (m/s²)", None))
    for i, p in enumerate(PASSENGER_POINTS, start=1):
        _series(rec, full, f"acceleration/passenger_lateral/{p}", result.lateral[:, i],
                style.series(f"{p} lateral (m/s²)", None))
    for key, (unit, col) in LATERAL_DISPLACEMENT.items():
        _series(rec, full, f"displacement/car/{key}", result.q[:, col], style.series(f"{key} ({unit})", None))
    delta = flange_clearance(result)
    ends = [rr.TimeColumn(TIMELINE, duration=t[[0, -1]])]
    for side, sign in zip(FLANGE_SIDES, (1.0, -1.0)):
        _series(rec, ends, f"flange_clearance/{side}", np.full(2, sign * delta),
                style.series(f"flange clearance {side} ({sign * delta * 1e3:+g} mm)", SERIES_COLORS.flange))
    for i, j in enumerate(WHEELSET_NUMBERS):
        _series(rec, full, f"wheelset_lateral/{j}", result.wheelset_lateral[:, i],
                style.series(f"wheelset {j} lateral (m)", None))
        _series(rec, full, f"creep_force/{j}", result.creep_force[:, i],
                style.series(f"wheelset {j} creep force (N)", None))
    for i, loc in enumerate(comfort.LOCATIONS):
        _series(rec, full, f"comfort/{loc}/wd", weighting.apply("Wd", result.lateral[:, i], result.dt),
                style.series(f"{loc} Wd-weighted lateral (m/s²)", SERIES_COLORS.wb))


def creep_scale(results: Sequence[Result]) -> float:
    """N per metre of the creep arrows: the largest |creep force| of the runs is drawn
    :data:`CREEP_ARROW` long (1 where the runs have none)."""
    peak = max([0.0, *(float(np.nanmax(np.abs(r.creep_force))) for r in results if is_full(r))])
    return peak / CREEP_ARROW if peak > 0 and np.isfinite(peak) else 1.0


def _log_creep_arrows(rec: rr.RecordingStream, frames: list, result: Result, idx: np.ndarray,
                      kin: Frames, scale: float, params: Params) -> None:
    """Each wheelset's creep force (positive left: along +y) as an arrow from under its drawn
    centre at the height of the rails' top (inside the axle it would be hidden), one row per 3D
    frame, ``scale`` N per m."""
    origins = np.stack([kin.pos[f"wheelset_{j}_axle"] for j in WHEELSET_NUMBERS], axis=1)  # (F, 4, 3)
    origins[..., 2] -= params.geometry.wheel_radius
    vectors = np.zeros_like(origins)
    vectors[..., 1] = np.asarray(result.creep_force, dtype=float)[idx] / scale
    nf = len(idx)
    rec.log("creep_force/arrows", rr.Arrows3D.from_fields(
        colors=[COLORS["creep"]], radii=0.05,
        labels=[f"creep force, wheelset {j} ({CREEP_ARROW:g} m = {scale * CREEP_ARROW / 1e3:.3g} kN)"
                for j in WHEELSET_NUMBERS], show_labels=False), static=True)
    rec.send_columns("creep_force/arrows", indexes=frames, columns=rr.Arrows3D.columns(
        origins=origins.reshape(-1, 3), vectors=vectors.reshape(-1, 3)).partition([4] * nf))


def _log_comfort(rec: rr.RecordingStream, result: Result, style: RunStyle) -> None:
    """Wb-weighted accelerations (full rate) and C_Cz(t) from the first full 5 s window."""
    t = np.asarray(result.t, dtype=float)
    n = int(round(comfort.CC_WINDOW / result.dt))
    for loc, accel in comfort.result_signals(result).items():
        wb = weighting.apply("Wb", accel, result.dt)
        _series(rec, [rr.TimeColumn(TIMELINE, duration=t)], f"comfort/{loc}/wb", wb,
                style.series(f"{loc} Wb-weighted (m/s²)", SERIES_COLORS.wb))
        cc = comfort.running_rms(wb, result.dt, comfort.CC_WINDOW)
        if cc.size:
            _series(rec, [rr.TimeColumn(TIMELINE, duration=t[n - 1:])], f"comfort/{loc}/cc_z", cc,
                    style.series(f"{loc} C_Cz (m/s²)", SERIES_COLORS.cc_z))


def _log_hysteresis(rec: rr.RecordingStream, frames: list, result: Result, idx: np.ndarray,
                    scales: dict[str, tuple[float, float]], style: RunStyle) -> None:
    """Normalised force against deflection rate: whole loop, axes and the present point.

    The scale labels sit in the quadrants a dissipative damper's loop leaves empty (force
    and rate of one sign: upper right, lower left), so they do not cover it."""
    loop_color = style.color or COLORS["damper"]
    for i, d in enumerate(DAMPERS):
        rs, fs = scales[d]
        xy = np.column_stack((result.deflection_rate[:, i] / rs, -result.force[:, i] / fs))
        rec.log(f"hysteresis/{d}/loop", rr.LineStrips2D([xy.astype(np.float32)], radii=0.003,
                                                        colors=[loop_color]), static=True)
        rec.log(f"hysteresis/{d}/axes", rr.LineStrips2D(
            [[(-1.1, 0.0), (1.1, 0.0)], [(0.0, -1.1), (0.0, 1.1)]], radii=0.004,
            colors=[(200, 200, 200, 255)]), static=True)
        rec.log(f"hysteresis/{d}/axes/labels", rr.Points2D(
            [(-0.72, 0.92), (0.72, -0.92)], radii=0.001, colors=[(200, 200, 200, 255)],
            labels=[f"→ v ±{rs:.3g} m/s", f"↑ F ±{fs:.3g} N"]), static=True)
        rec.log(f"hysteresis/{d}/now", rr.Points2D.from_fields(
            radii=0.04, colors=[style.color or (255, 255, 255, 255)]), static=True)
        rec.send_columns(f"hysteresis/{d}/now", indexes=frames,
                         columns=rr.Points2D.columns(positions=xy[idx]))


class UnderPrefix:
    """The entities of one run of a comparison: every path under ``/<prefix>``."""

    def __init__(self, rec: rr.RecordingStream, prefix: str):
        self._rec, self._prefix = rec, prefix

    def log(self, path: str, entity: Any, static: bool = False) -> None:
        self._rec.log(f"{self._prefix}/{path}", entity, static=static)

    def send_columns(self, path: str, indexes: list, columns: Any) -> None:
        self._rec.send_columns(f"{self._prefix}/{path}", indexes=indexes, columns=columns)


@dataclass(frozen=True)
class Drawing:
    """How runs are drawn: exaggeration, 3D rate, reference of the motion, hysteresis scales,
    a flexible car body's bending factor (None: a rigid car body) and the full vehicle's creep
    arrows' scale."""

    exaggeration: float
    fps: float
    about_track: bool
    scales: dict[str, tuple[float, float]]
    bending: float | None = None
    creep: float = 1.0  # N per m of a full vehicle's creep arrows (creep_scale)


def log_run(rec: Any, result: Result, params: Params, drawing: Drawing, style: RunStyle) -> None:
    """Everything of one run but its documents: geometry, 3D frames, series, hysteresis."""
    ex = drawing.exaggeration
    idx = frame_indices(len(result.t), result.dt, drawing.fps)
    bent = drawing.bending is not None and is_flexible(params) and np.shape(result.q)[1] > 9
    _log_static_geometry(rec, params, ex, bent)
    plane = track_plane(result, params) if drawing.about_track else None
    frames = [rr.TimeColumn(TIMELINE, duration=np.asarray(result.t, dtype=float)[idx])]
    scene = scene_model(result, params)
    bending = drawn_offsets(result, beam_of(params, scene.hinge_x), idx, ex, drawing.bending) if bent else None
    kin = kinematics(scene, result, params, idx, ex, plane, bending)
    _log_frames(rec, frames, kin)
    if is_full(result):
        _log_creep_arrows(rec, frames, result, idx, kin, drawing.creep, params)
    if bending is not None:
        _log_bent_car_body(rec, frames, params, bending, ex)
    _log_rails(rec, frames, result, params, idx, ex, plane)
    _log_time_series(rec, result, style)
    _log_hysteresis(rec, frames, result, idx, drawing.scales, style)


def markdown_doc(text: str) -> rr.TextDocument:
    return rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)
