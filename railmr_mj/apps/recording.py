"""Rerun recordings of a :class:`~railmr_mj.sim.scenario.Result`, or of several side by side.

:func:`record` reads only the Result and the parameters: it never re-runs physics. The 3D
scene places the bodies with MuJoCo *kinematics* of the model that
:func:`railmr_mj.sim.mujoco.builder.build_mjcf` generates from the same parameters (``mj_kinematics``
on the recorded coordinates: positions only, no dynamics), so every body, spring and damper
sits where the MJCF puts it.

What the file holds (timeline ``sim_time``, a duration in seconds):

- 3D, subsampled to ``fps`` (default 50 Hz) so files stay small: ``car_body``,
  ``truck/leading``, ``truck/trailing``, ``wheelset/1`` … ``wheelset/4`` (Transform3D of each
  body + static boxes / cylinders in its own frame), ``car_body/passenger_points``, every
  suspension element as ``spring/<element name>`` (LineStrips3D between its attachment sites;
  horizontal elements are the two antiparallel half tendons of the MJCF), each MR damper line
  as ``damper/<d>/strut`` (drawn 0.35 m ahead of the secondary spring it acts beside, so both
  show), and the rails under the vehicle as ``rail/right``, ``rail/left`` (the profile the
  wheelsets ran over, rebuilt from the recorded rail heights). All motions — body
  coordinates and rail heights — are multiplied by ``exaggeration`` (stated in
  ``description`` and in the 3D views' names), by default about the
  vehicle's quasi-static pose on the plane through the 8 wheel–rail contact heights of each
  frame (that plane stays at true scale: a long-wave undulation does not carry the scene
  metres up and down); the vehicle stays at x = 0 and the track runs under it at speed V.
  A flexible car body (docs/model.md §9.5) is drawn bent, its bending by a factor of its own
  (:mod:`railmr_mj.apps.recording_bending`, also named in the views): its slices on
  ``car_body``, ``car_body/bending/{floor_line,rigid_line}``, ``car_body/floor_points`` and the
  passenger points per frame.
- Time series at the full engine rate, bulk-logged with ``send_columns``:
  ``acceleration/car/{vertical,pitch,roll}``, a flexible car body's
  ``acceleration/floor/{leading,centre,trailing}``, ``acceleration/passenger/{fr,fl,rr,rl}``,
  ``displacement/car/{vertical,pitch,roll}``, ``damper/<d>/{force, force_desired,
  voltage_command, voltage, deflection, deflection_rate}`` for d in lr, ll, tr, tl,
  ``rail_height/<j><side>`` (rail height under each wheel, m).
- Force–velocity hysteresis per damper, ``hysteresis/<d>/loop`` (static LineStrips2D of the
  whole run), ``hysteresis/<d>/now`` (the present point, at ``fps``) and
  ``hysteresis/<d>/axes``: x = δ̇ / (max |δ̇|), y = −F / (max |F|) (2D views point y down, so
  positive force is drawn up); the two scales are in the axis labels.
- The summary's series (:mod:`railmr_mj.apps.recording_summary`):
  ``comfort/<location>/wb_running_rms``, the Wb RMS from the settle time to t, and in a
  comparison, for every run after the first, ``comfort/<location>/wb_difference`` (its
  Wb-weighted acceleration minus the first run's).
- A full-vehicle run (``--model full``, docs/model.md §11) adds its lateral motion: the bodies
  move sideways and yaw in the 3D scene by the same factor, about the line through the track
  centreline under the wheelsets, the rails follow their lateral positions, and
  ``creep_force/arrows`` draws the creep forces at the wheelsets; its series are
  ``acceleration/car/lateral``, ``acceleration/passenger_lateral/<p>``,
  ``displacement/car/{lateral,yaw}``, ``wheelset_lateral/<j>`` beside
  ``flange_clearance/{left,right}``, ``creep_force/<j>`` and ``comfort/<location>/wd``
  (:func:`railmr_mj.apps.recording_entities.lateral_entities`); the metrics table lists its
  lateral comfort indices and RMS set, as the registry gives them.
- ``description``: a short static Markdown TextDocument (run, exaggeration, colour key) and
  ``details`` (every series and unit, subsampling, hysteresis scales, the manifest if one is
  given); :mod:`railmr_mj.apps.recording_text` writes both. ``summary/metrics``: the metrics
  from the settle time on, the numbers ``railmr run`` prints
  (:mod:`railmr_mj.apps.recording_metrics`).
- The blueprint of :mod:`railmr_mj.apps.layout`: the summary tab
  (:mod:`railmr_mj.apps.summary_view`) opens, the mechanism tab follows.

:func:`record_comparison` writes several runs of one track into one file, each run's entities
under ``/<run name>``.

The jobs have their modules: the entity lists and frame choice (``recording_entities``), the
kinematics of the drawn motion (``recording_kinematics``), the logging of one run
(``recording_log``), the summary's series (``recording_summary``), the metrics
(``recording_metrics``) and the documents (``recording_text``); this one checks the runs and
writes the file.
"""

from __future__ import annotations

import errno
import math
import re
import time
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from railmr_mj.analysis import comfort
from railmr_mj.apps.layout import color_name, comparison_blueprint, run_colors, single_blueprint
from railmr_mj.apps.recording_entities import (
    DEFAULT_FPS,
    comfort_entities,
    frame_indices,
    is_full,
    lateral_entities,
    lateral_scene_entities,
    scene_entities,
    summary_entities,
    time_series_entities,
)
from railmr_mj.apps.recording_kinematics import DAMPER_DRAW_OFFSET, bending_factor, track_plane
from railmr_mj.apps.recording_log import (
    Drawing,
    RunStyle,
    UnderPrefix,
    creep_scale,
    hysteresis_scales,
    log_run,
    markdown_doc,
    open_stream,
)
from railmr_mj.apps.recording_metrics import (
    RunMetrics,
    metrics_markdown,
    run_metrics,
    settle_time,
    worst_point,
)
from railmr_mj.apps.recording_summary import log_summary_series
from railmr_mj.apps.recording_text import SceneText, about, comparison_about, details
from railmr_mj.apps.summary_view import METRICS_ENTITY, SummaryPlan, SummaryRun
from railmr_mj.model.paper_level import paper_level
from railmr_mj.model.params import Params
from railmr_mj.sim.scenario import Result
from railmr_mj.vocabulary import TIMELINE

__all__ = [
    "record",
    "record_comparison",
    "verify_recording",
    "frame_indices",
    "time_series_entities",
    "scene_entities",
    "comfort_entities",
    "summary_entities",
    "lateral_entities",
    "lateral_scene_entities",
    "track_plane",
    "DEFAULT_FPS",
    "DEFAULT_EXAGGERATION",
    "default_exaggeration",
    "TIMELINE",
]

DEFAULT_EXAGGERATION = 200.0  # the 3D factor that suits the paper level (motions of a few mm)


def default_exaggeration(results: Sequence[Result]) -> float:
    """The 3D factor when none is given: :data:`DEFAULT_EXAGGERATION` at the paper level or
    below, divided by how much rougher the roughest run's random track is (its level over the
    spectrum's paper level), rounded down to 1, 2 or 5 × 10^k and at least 1. The motion is then
    drawn about as large at every level: at the study default, level 1 (the paper level × 26 to
    × 65 by class), ×200 would swing the car body by metres. Runs without a RunSpec or on a
    periodic or CSV track keep :data:`DEFAULT_EXAGGERATION`."""
    ratios = [spec.track_level().factor / paper_level(spec.track)
              for spec in (getattr(r, "spec", None) for r in results)
              if spec is not None and spec.is_random]
    rougher = max([1.0, *ratios])
    ex = DEFAULT_EXAGGERATION / rougher
    if ex >= DEFAULT_EXAGGERATION:
        return DEFAULT_EXAGGERATION
    decade = 10.0 ** math.floor(math.log10(ex))
    return max(1.0, max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= ex))


def _check(result: Result) -> int:
    n = len(result.t)
    if n < 1:
        raise ValueError("empty Result")
    shapes = {"q": 9, "qdd": 9, "passenger": 4, "deflection": 4, "deflection_rate": 4,
              "force": 4, "force_desired": 4, "voltage_command": 4, "voltage": 4, "rails": 8}
    for name, cols in shapes.items():
        shape = np.shape(getattr(result, name))
        # A flexible car body's q carries its bending coordinates after the nine (Result.q):
        # the 3D scene places the car body by the nine (its centre section) and bends it by them.
        wide = name == "q" and len(shape) == 2 and shape[1] > cols
        if shape != (n, cols) and not (wide and shape[0] == n):
            raise ValueError(f"Result.{name} has shape {shape}, expected ({n}, {cols})")
    if is_full(result):  # the full vehicle's fields (Result), all present with the right shapes
        lateral = {"q": 23, "lateral": 5, "wheelset_lateral": 4, "creep_force": 4, "lateral_rails": 8}
        for name, cols in lateral.items():
            shape = np.shape(getattr(result, name))
            if shape != (n, cols):
                raise ValueError(f"Result.{name} of a full-vehicle run has shape {shape}, expected ({n}, {cols})")
    return n


def _drawing(results: Sequence[Result], exaggeration: float | None, fps: float,
             about_track: bool, params: Params) -> Drawing:
    """The checked drawing settings (ValueError for a bad factor or rate); ``exaggeration``
    None: :func:`default_exaggeration`. A flexible car body's bending gets its own factor
    (:func:`railmr_mj.apps.recording_kinematics.bending_factor`)."""
    if exaggeration is None:
        exaggeration = default_exaggeration(results)
    if not (math.isfinite(exaggeration) and exaggeration > 0):
        raise ValueError(f"exaggeration must be finite and > 0, got {exaggeration!r}")
    frame_indices(1, 1.0, fps)  # rejects a bad fps before anything is written
    bending = bending_factor(results, params, float(exaggeration), float(fps))
    return Drawing(float(exaggeration), float(fps), about_track, hysteresis_scales(results), bending,
                   creep_scale(results))


def _scene_text(drawing: Drawing, result: Result) -> SceneText:
    return SceneText(exaggeration=drawing.exaggeration, fps=drawing.fps,
                     n_frames=len(frame_indices(len(result.t), result.dt, drawing.fps)),
                     about_track=drawing.about_track, damper_offset=DAMPER_DRAW_OFFSET, bending=drawing.bending,
                     lateral=is_full(result), creep=drawing.creep)


def _has_continuous_comfort(result: Result) -> bool:
    """The run is at least one C_Cz window long (so it has C_Cz(t) series)."""
    return len(result.t) >= int(round(comfort.CC_WINDOW / result.dt))


def record(
           result: Result,
           params: Params,
           path: str | Path,
           exaggeration: float | None = None,
           application_id: str = "railmr",
           *,
           fps: float = DEFAULT_FPS,
           manifest: dict[str, Any] | None = None,
           recording_id: str | None = None,
           about_track: bool = True,
           t_start: float | None = None,
           ) -> Path:
    """Write a Rerun recording (.rrd) of ``result``; returns the path.

    Parameters
    ----------
    result : Result
        The run (any engine, any mode); read only.
    params : Params
        The parameters the run used (geometry, V for the rail profile, passenger points).
    path : str or Path
        Output .rrd file (parent directories are created).
    exaggeration : float, optional
        Factor on every motion in the 3D scene (not on the time series), > 0; None:
        :func:`default_exaggeration` (×200 at the paper level, less on a rougher track).
    application_id : str
        Rerun application id.
    fps : float
        Rate of the 3D scene (Hz); the time series are always at the full rate.
    manifest : dict, optional
        Appended to the ``details`` document (see :func:`railmr_mj.manifest.manifest`).
    recording_id : str, optional
        Rerun recording id (default: a new UUID).
    about_track : bool
        True (default): exaggerate motions about the plane through the 8 wheel–rail contact
        heights of each frame (:func:`track_plane`), whose own heave, grade and cross-level
        stay at true scale, so a long-wavelength track undulation (centimetres over tens of
        metres) does not carry the whole scene metres up and down; the suspension's work and
        the short-wave rail irregularities are what is magnified. False: exaggerate absolute
        motions about the design position.
    t_start : float, optional
        Settle time (s): the summary's metrics and running RMS start there. Default: the
        run's (``result.spec.t_start``, as ``railmr run`` reports its metrics), else
        :func:`railmr_mj.apps.recording_metrics.settle_time`.
    """
    _check(result)
    drawing = _drawing([result], exaggeration, fps, about_track, params)
    scene = _scene_text(drawing, result)
    label = result.mode_name
    metrics = run_metrics(result, label, t_start)
    plan = _plan({label: result}, {label: ""}, [metrics])
    rec = open_stream(Path(path), application_id, recording_id)
    rec.send_blueprint(single_blueprint(params, drawing.exaggeration, plan, drawing.bending))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("description", markdown_doc(about(result, params, scene)), static=True)
    rec.log("details", markdown_doc(details(result, params, scene, drawing.scales, manifest)), static=True)
    _log_metrics(rec, plan, [metrics])
    log_run(rec, result, params, drawing, RunStyle())
    log_summary_series([rec], [result], [label], [plan.runs[0].color], metrics.t_start)
    _finish(rec, Path(path))
    return Path(path)


def record_comparison(
                      results: Mapping[str, Result],
                      params: Params,
                      path: str | Path,
                      exaggeration: float | None = None,
                      application_id: str = "railmr",
                      *,
                      fps: float = DEFAULT_FPS,
                      manifests: Mapping[str, dict[str, Any]] | None = None,
                      recording_id: str | None = None,
                      about_track: bool = True,
                      t_start: float | None = None,
                      ) -> Path:
    """Write one Rerun recording of several runs on the same track, side by side; returns the path.

    Run ``name``'s entities are those of :func:`record` under ``/<name>`` (``/passive-on/car_body``,
    ``/semiactive/damper/lr/force``, …), with its own ``/<name>/details`` document;
    ``/description`` introduces the comparison. The blueprint
    (:func:`railmr_mj.apps.layout.comparison_blueprint`) puts the runs' 3D close-ups next to each
    other and draws every plot with one line per run, in the colours of
    :func:`railmr_mj.apps.layout.run_colors`. The hysteresis loops share one scale per damper
    (the largest of the runs), so they can be overlaid. The summary tab compares the runs'
    Wb-weighted accelerations and metrics, each against the first run.

    Parameters
    ----------
    results : Mapping[str, Result]
        Two or more runs by name, in display order. A name is an entity-path segment (letters,
        digits, ``-``, ``_``, ``.``). The runs must share the time grid and the rail input.
    params : Params
        The parameters the runs used.
    manifests : Mapping[str, dict], optional
        Per run, appended to its ``details`` document.
    t_start : float, optional
        Settle time (s) of every run's metrics; default that of the first run
        (:func:`railmr_mj.apps.recording_metrics.settle_time`).

    The other parameters are those of :func:`record`.
    """
    runs = _check_comparison(results)
    drawing = _drawing([results[r] for r in runs], exaggeration, fps, about_track, params)
    first = results[runs[0]]
    scene = _scene_text(drawing, first)
    colors = run_colors(runs)
    start = settle_time(first) if t_start is None else float(t_start)
    metrics = {r: run_metrics(results[r], r, start) for r in runs}
    plan = _plan(results, {r: f"/{r}" for r in runs}, list(metrics.values()))
    rec = open_stream(Path(path), application_id, recording_id)
    rec.send_blueprint(comparison_blueprint(runs, params, drawing.exaggeration, plan, drawing.bending))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("description", markdown_doc(comparison_about(
        results, params, scene, {r: color_name(c) for r, c in colors.items()}, metrics)), static=True)
    _log_metrics(rec, plan, list(metrics.values()))
    unders = [UnderPrefix(rec, name) for name in runs]
    for under, name in zip(unders, runs):
        res = results[name]
        man = None if manifests is None else manifests.get(name)
        under.log("details", markdown_doc(details(res, params, scene, drawing.scales, man)), static=True)
        log_run(under, res, params, drawing, RunStyle(name, colors[name]))
    log_summary_series(unders, [results[r] for r in runs], runs, [colors[r] for r in runs], start)
    _finish(rec, Path(path))
    return Path(path)


FLUSH_POLL_S = 0.25  # s: one wait for Rerun's writer thread
FLUSH_STALL_S = 10.0  # s without the file growing: the writer is taken to have stopped

_ABANDONED: list[rr.RecordingStream] = []  # streams whose writer died (see _abandon)


class _DeadStream(rr.RecordingStream):
    """A stream whose file writer died: Rerun 0.41's ``__del__`` and its exit handler then
    wait for that writer forever, so the stream is kept and never finalized."""

    def __del__(self) -> None:
        pass


def _abandon(rec: rr.RecordingStream) -> None:
    rec.__class__ = _DeadStream
    _ABANDONED.append(rec)
    rr.unregister_shutdown()


def _flush(rec: rr.RecordingStream, path: Path) -> None:
    """Wait until every logged message is in the file (OSError if the writer failed or stopped).

    Rerun writes on a thread of its own and only logs a failed write (a full disk); its flush
    then raises, or, when the writer died mid-flush, never returns: so the wait is in steps, and
    a file that stops growing for :data:`FLUSH_STALL_S` counts as a failed write.
    """
    size, still = -1, 0.0
    while True:
        try:
            rec.flush(timeout_sec=FLUSH_POLL_S)
            return
        except RuntimeError as exc:
            if "timed out" not in str(exc):  # "File-writer thread shut down prematurely"
                raise OSError(errno.EIO, "the recording could not be written (is the disk full?)",
                              str(path)) from exc
        now = path.stat().st_size if path.exists() else 0
        still = 0.0 if now != size else still + FLUSH_POLL_S
        size = now
        if still >= FLUSH_STALL_S:
            raise OSError(errno.EIO, f"the recording's writer stopped after {size} bytes "
                          "(is the disk full?)", str(path))
        time.sleep(0)


def _finish(rec: rr.RecordingStream, path: Path) -> None:
    """Flush and close the stream, then read the file back (:func:`verify_recording`)."""
    try:
        _flush(rec, path)
    except OSError:
        _abandon(rec)  # closing it would wait for the dead writer
        raise
    rec.disconnect()
    verify_recording(path)


def verify_recording(path: str | Path) -> None:
    """Raise ``OSError`` (filename = ``path``) unless ``path`` is a complete recording.

    Complete: not empty, and Rerun reads back its footer, its manifest and a recording store.
    The footer is written last, when the stream is closed, so a file cut short (a full disk, a
    write that failed part-way) has none.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise OSError(exc.errno or errno.EIO, "the recording was not written", str(path)) from None
    if size == 0:
        raise OSError(errno.EIO, "the recording is empty (is the disk full?)", str(path))
    try:
        with warnings.catch_warnings():  # a footer-less file warns first, then fails below
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
            reader.store()
            complete = bool(reader.recordings())
    except (RuntimeError, ValueError, OSError) as exc:
        # Rerun's message names the file and the frame; the reason is what a person needs.
        raise OSError(errno.EIO, f"the recording is incomplete ({size} bytes written; is the disk "
                      f"full?)", str(path)) from exc
    if not complete:
        raise OSError(errno.EIO, "the recording holds no recording store", str(path))


def _plan(results: Mapping[str, Result], prefixes: Mapping[str, str], metrics: Sequence[RunMetrics]) -> SummaryPlan:
    """The summary of the runs (by label, in order): colours, settle time, the seat it opens on."""
    colors = run_colors(list(results))
    first = next(iter(results.values()))
    return SummaryPlan(runs=tuple(SummaryRun(r, prefixes[r], colors[r]) for r in results),
                       t_start=metrics[0].t_start, duration=float(first.t[-1]), focus=worst_point(metrics[0]),
                       continuous_comfort=_has_continuous_comfort(first),
                       lateral=all(is_full(r) for r in results.values()))


def _log_metrics(rec: rr.RecordingStream, plan: SummaryPlan, metrics: Sequence[RunMetrics]) -> None:
    names = {r.label: color_name(r.color) for r in plan.runs}
    rec.log(METRICS_ENTITY, markdown_doc(metrics_markdown(metrics, names)), static=True)


_RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


_ROOT_NAMES = {"description", "details", "summary"}  # root entities of a comparison


def _check_comparison(results: Mapping[str, Result]) -> list[str]:
    """The run names in order, after checking: two or more, plain names, one track and time grid."""
    runs = list(results)
    if len(runs) < 2:
        raise ValueError(f"a comparison needs two or more runs, got {len(runs)}")
    for name in runs:
        if not _RUN_NAME.fullmatch(name) or name in _ROOT_NAMES:
            raise ValueError(f"run name {name!r} is not a plain entity name (letters, digits, - _ .)")
        _check(results[name])
    first = results[runs[0]]
    for name in runs[1:]:
        res = results[name]
        if len(res.t) != len(first.t) or res.dt != first.dt or not np.array_equal(res.rails, first.rails):
            raise ValueError(f"runs {runs[0]!r} and {name!r} are not on the same track and time grid")
        if is_full(res) != is_full(first):
            raise ValueError(f"runs {runs[0]!r} and {name!r} are not of the same model (vertical, full)")
    return runs
