"""The ``railmr`` command line. Bad input → one-line message on stderr and exit code 2."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.registry import MODES
from railmr_mj import numba_cache
from railmr_mj._version import __version__
from railmr_mj.analysis import comfort, comfort_lateral, validate_full
from railmr_mj.analysis.metrics import METRICS, metric_units, rms_group
from railmr_mj.analysis.validate import format_report, validate
from railmr_mj.apps import atomic_io, compare, damper_cli, precompile, signals, stability_cli, sweep, viewer
from railmr_mj.apps.atomic_io import quiet_rerun
from railmr_mj.apps.comfort_table import comfort_table
from railmr_mj.apps.export import add_export, export_run
from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.long_run import SERIES, run_long
from railmr_mj.apps.results_frame import run_frame
from railmr_mj.apps.run_args import (
    add_common,
    add_damper,
    add_run_arguments,
    add_vehicle,
    run_modes,
    runspec_from_args,
    warn_short_run,
)
from railmr_mj.apps.series_stream import SERIES_FILE
from railmr_mj.apps.sweep_case import comfort_notes
from railmr_mj.jsonable import dumps
from railmr_mj.manifest import manifest
from railmr_mj.messages import choice_hint, one_line
from railmr_mj.model.analytic import build_matrices, modes, state_space
from railmr_mj.model.params import DEFAULT_DAMPER, DEFAULT_VEHICLE, Params, ParamsError, load_params
from railmr_mj.model.track import TrackError
from railmr_mj.model.vehicle_full import load_full_params
from railmr_mj.sim import bounds, chunked_run
from railmr_mj.sim.mujoco.linearize import mujoco_modes
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import MODELS, Result, SimulationDiverged
from railmr_mj.sim.simulate import simulate

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_NO_VIEWER = 4  # the recording could not be shown or rendered (e.g. no renderer installed)
VALIDATE_DT = 5e-4  # s: the step of railmr_mj.analysis.validate's time-domain runs
VALIDATE_DURATION = 20.0  # s: validate's runs of the vertical model (default --duration)


class UsageError(ValueError):
    """Bad command-line input (reported in one line, exit 2)."""


def _params(args: argparse.Namespace) -> Params:
    """The --params file's parameters on the --vehicle and the --damper set (``run`` builds its
    own through its RunSpec)."""
    return load_params(args.params, damper=args.damper, vehicle=args.vehicle)


# --- matrices / modes ---------------------------------------------------------------------

def cmd_matrices(args: argparse.Namespace) -> int:

    mat = build_matrices(_params(args), args.config, args.wheelset_input)
    names = ("M", "C", "K", "Fu", "Fw")
    if args.json:
        print(json.dumps({n: getattr(mat, n).tolist() for n in names}))
        return 0
    with np.printoptions(precision=4, linewidth=200, suppress=False):
        for n in names:
            print(f"{n} ({args.config}, SI):\n{getattr(mat, n)}\n")
    return 0


def _print_modes(result: dict, title: str) -> None:
    print(title)
    print(f"{'mode':>4}  {'f (Hz)':>8}  {'zeta':>6}  dominant motion")
    for i, m in enumerate(result["modes"], 1):
        over = ""
        if m.get("kind") == "overdamped":  # two real eigenvalues, one motion: one entry
            rates = " and ".join(f"{r:.4g}" for r in m.get("decay_rates", ()))
            over = f" (overdamped pair: decay rates {rates} 1/s)"
        print(f"{i:>4}  {m['frequency_hz']:8.3f}  {m['damping_ratio']:6.3f}  {m['dominant']}{over}")
    if any(m.get("kind") == "overdamped" for m in result["modes"]):
        print("an overdamped pair's f is sqrt(r1*r2)/2pi and its zeta (r1+r2)/(2*sqrt(r1*r2)) > 1")


def cmd_modes(args: argparse.Namespace) -> int:
    params = _params(args)
    if args.engine == "mujoco":

        result = mujoco_modes(params, args.config, args.wheelset_input)
    else:

        mat = build_matrices(params, args.config, args.wheelset_input)
        result = modes(state_space(mat), mat)
    if args.json:
        print(json.dumps(result))
    else:
        which = "" if args.vehicle == DEFAULT_VEHICLE else f" {args.vehicle}"
        _print_modes(result, f"Modes of the {args.config}{which} vehicle ({args.engine} engine):")
    return 0


# --- run --------------------------------------------------------------------------------

def run_report(spec: RunSpec, res: Result, params: Params, metrics: dict | None = None) -> dict:
    """The JSON of ``railmr run`` (and of a sweep's summary.json): keys stay, new ones add.
    ``metrics``: the run's, when ``res`` is not the whole run (``--chunk``)."""
    metrics = res.metrics(spec.t_start) if metrics is None else metrics
    report = {"mode": spec.mode, "track": spec.track, "engine": spec.engine,
              "duration_s": spec.duration, "speed_m_s": params.vehicle.V, "seed": spec.seed,
              "level": spec.resolved_level(), "level_label": _level_label(spec),
              "device": res.meta.get("device"),
              "rms": rms_group(metrics), "metrics": metrics, "units": metric_units(metrics),
              "comfort": comfort.comfort_block(metrics),
              "comfort_notes": _comfort_notes(spec.duration - spec.t_start, res),
              "metrics_from_s": spec.t_start, "wall_time_s": res.wall_time, "vehicle": spec.vehicle}
    if spec.model != "vertical":  # a vertical run's JSON keeps its keys
        report["model"] = spec.model
    return report


def _comfort_notes(span: float, res: Result) -> list[str]:
    """The comfort notes of a run (a sweep's summary.json holds the same: ``sweep_case.comfort_notes``)."""
    return comfort_notes(span, res)


def _level_label(spec: RunSpec) -> str | None:
    """The level used in both forms (``1 (= paper×26.24)``); None on the periodic track."""
    level = spec.track_level()
    return None if level is None else level.label


def _run_manifest(spec: RunSpec, params: Params, res: Result, profile_description: str) -> dict:
    run = {"mode": spec.mode, "track": spec.track, "level": spec.resolved_level(),
           "speed_kmh": spec.speed_kmh, "duration": spec.duration, "settle": spec.settle,
           "wheelset_input": spec.wheelset_input, "sensor_noise": spec.sensor_noise,
           "device": spec.device, "profile": profile_description, "vehicle": spec.vehicle}
    if spec.model != "vertical":
        run["model"] = spec.model
    n_steps = int(round(spec.duration / spec.dt))
    design = (None if spec.controller_params is None
              else load_params(spec.controller_params, damper=spec.damper, vehicle=spec.vehicle).digest())
    replay = dataclasses.replace(spec, params_sha256=spec.file_params().digest(),
                                 controller_params_sha256=design)
    return manifest(run, spec.engine, params, spec.seed, n_steps, spec.dt, replay.command(),
                    res.wall_time)


# SERIES (from apps/long_run.py, which streams the same arrays): timeseries.npz's arrays
LATERAL_SERIES = ("lateral", "wheelset_lateral", "creep_force", "lateral_rails")
"""The full model's arrays (Result fields), in timeseries.npz only when the run has them."""


def _series(res: Result) -> dict[str, np.ndarray]:
    out = {name: getattr(res, name) for name in SERIES}
    out.update({name: getattr(res, name) for name in LATERAL_SERIES if getattr(res, name) is not None})
    return out


def _write_run(out: Path, res: Result, report: dict) -> None:
    """timeseries.npz, then summary.json (with the npz's SHA-256), each atomic and verified,
    under the folder's lock: a summary.json present always describes the series beside it."""
    with folder_lock(out):
        (out / "summary.json").unlink(missing_ok=True)  # no stale summary beside a new series
        (out / "timeseries.arrow").unlink(missing_ok=True)  # nor a chunked run's series
        digest = atomic_io.write_npz(out / "timeseries.npz", _series(res))
        files = {"timeseries.npz": {"sha256": digest}}
        atomic_io.write_text(out / "summary.json", dumps({**report, "files": files}, indent=2))


def _print_run(spec: RunSpec, res: Result, params: Params, report: dict, profile: str) -> None:
    which = "" if spec.vehicle == DEFAULT_VEHICLE else f" (vehicle {spec.vehicle})"
    if spec.design_model != "rigid" and MODES[spec.mode].model_based:  # the default says nothing
        which += f" (designed on the {spec.design_model} model)"
    level = "" if report.get("level_label") is None else f", level {report['level_label']}"
    print(f"{spec.mode}{which} on {profile}{level}, {spec.duration:g} s at {params.vehicle.V:.2f} m/s "
          f"({spec.engine} engine, {res.wall_time:.2f} s wall); metrics from t = {spec.t_start:g} s:")
    units, undefined = report["units"], []
    for key, value in report["metrics"].items():
        if METRICS[key].group != "comfort":  # the comfort table follows
            if value is None or not math.isfinite(value):  # a person never reads nan: the table's –
                undefined.append((key, value))
                print(f"  {key:<18} {'–':>11} {units[key]}")
            else:
                print(f"  {key:<18} {value:11.4e} {units[key]}")
    for key, value in undefined:
        reason = (undefined_reason(key) if value is None or math.isnan(value)
                  else "beyond the range of a float64 (the run's motion has grown without bound)")
        print(f"  note: {key} is undefined (null): {reason}")
    print(comfort_table(report["comfort"], report["comfort_notes"]))
    if res.lateral is not None:
        print(_lateral_comfort_table(report["comfort"]))


def _lateral_comfort_table(block: dict) -> str:
    """The full model's lateral indices and N_MV, locations as rows ('–': undefined; the notes
    are the comfort table's)."""
    keys = comfort_lateral.LATERAL_KEYS
    units = {**comfort_lateral.LATERAL_INDEX_UNITS, comfort_lateral.N_MV_KEY: comfort_lateral.N_MV_UNIT}
    lines = ["lateral ride comfort (Wd weighting; a_y positive left; docs/comfort.md):",
             "  " + " " * 5 + "  ".join(f"{k:>11}" for k in keys),
             "  " + " " * 5 + "  ".join(f"{'(' + units[k] + ')':>11}" for k in keys)]
    for loc, values in block.items():
        if keys[0] not in values:
            continue
        cells = (f"{values[k]:11.4g}" if values[k] is not None else f"{'–':>11}" for k in keys)
        lines.append(f"  {loc:<5}" + "  ".join(cells))
    return "\n".join(lines)


def undefined_reason(name: str) -> str:
    """Why metric ``name`` has no value, from its registered description (the clause after
    "NaN": ``NaN without a desired force`` → ``the run has no desired force``)."""
    clause = METRICS[name].description.partition("NaN ")[2].strip(" ;.")
    if clause.startswith("without "):
        return f"the run has no {clause[len('without '):].removeprefix('a ').removeprefix('an ')}"
    return clause or "not defined for this run"


@dataclass
class _Run:
    """One simulated mode of ``railmr run``: its spec, parameters, result, report and track."""

    spec: RunSpec
    params: Params
    res: Result
    report: dict
    profile: str


def _simulate_mode(args: argparse.Namespace, mode: str) -> _Run:
    spec = runspec_from_args(args, mode=mode)
    params = spec.load_params()
    sc = spec.scenario(params)
    res = simulate(sc, engine=spec.engine, progress=spec.duration >= 5 and not args.json)
    res.spec = spec.resolved(params)
    report = run_report(spec, res, params)
    if args.rerun or args.out:  # with several modes, each manifest replays its own run
        report["manifest"] = _run_manifest(spec, params, res, sc.profile.description)
    return _Run(spec, params, res, report, sc.profile.description)


def _record_runs(args: argparse.Namespace, runs: list[_Run]) -> None:
    """``--rerun``: one mode's recording, or one comparison recording of several; written under
    a temporary name and read back before it is renamed, so a recording is complete or absent
    (a full disk: one line, exit 2)."""
    quiet_rerun()
    from railmr_mj.apps import recording  # rerun's start-up only when recording

    opts = dict(exaggeration=args.rerun_exaggeration, fps=args.rerun_fps)
    with atomic_io.replacing(args.rerun) as tmp:
        if len(runs) == 1:
            recording.record(runs[0].res, runs[0].params, tmp, manifest=runs[0].report["manifest"], **opts)
        else:
            recording.record_comparison({r.spec.mode: r.res for r in runs}, runs[0].params, tmp,
                                        manifests={r.spec.mode: r.report["manifest"] for r in runs}, **opts)


def _export_run(folder: Path, r: _Run, formats: list[str]) -> list[Path]:
    """``--export``: the run's one-row table and its time series beside summary.json."""
    frame = run_frame(r.spec, r.params.vehicle.V, r.report["metrics"], r.res.wall_time)
    return [p for fmt in dict.fromkeys(formats) for p in export_run(frame, _series(r.res), folder, fmt)]


def _run_chunked(args: argparse.Namespace, mode: str, folder: Path | None) -> _Run:
    """One mode of ``run --chunk``: the chunked run (``apps/long_run.py``), with ``folder``
    (``--out``) its timeseries.arrow and then summary.json (the series' SHA-256 in it), under
    the folder's lock, as :func:`_write_run` writes a whole run's."""
    spec = runspec_from_args(args, mode=mode)
    params = spec.load_params()
    sc = spec.scenario(params)
    why = chunked_run.refusal(sc, spec.engine)
    if why:
        raise UsageError(f"--chunk: {why}; run without --chunk")
    progress = spec.duration >= 5 and not args.json
    lock = folder_lock(folder) if folder is not None else contextlib.nullcontext()
    with lock:
        if folder is not None:
            (folder / "summary.json").unlink(missing_ok=True)  # no stale summary beside a new series
            (folder / "timeseries.npz").unlink(missing_ok=True)  # nor a whole run's series
        run = run_long(sc, spec.t_start, args.chunk, folder, args.decimate, progress)
        res = run.last
        res.spec = spec.resolved(params)
        report = run_report(spec, res, params, run.metrics)
        if folder is not None:
            report["manifest"] = _run_manifest(spec, params, res, sc.profile.description)
            files = {SERIES_FILE: {"sha256": run.digest}}
            atomic_io.write_text(folder / "summary.json", dumps({**report, "files": files}, indent=2))
    return _Run(spec, params, res, report, sc.profile.description)


def _check_chunk_flags(args: argparse.Namespace) -> None:
    """--chunk and --decimate: their values, and the flags that need a whole run."""
    args.chunk, args.decimate = getattr(args, "chunk", None), getattr(args, "decimate", 1)
    if args.chunk is None:
        if args.decimate != 1:
            raise UsageError("--decimate goes with --chunk (the streamed series)")
        return
    if not (math.isfinite(args.chunk) and args.chunk > 0):
        raise UsageError(f"--chunk must be a number of seconds > 0, got {args.chunk}")
    if args.decimate < 1:
        raise UsageError(f"--decimate must be a whole number >= 1, got {args.decimate}")
    if args.decimate != 1 and not args.out:  # a flag that would do nothing is an error
        raise UsageError("--decimate thins the series timeseries.arrow: give --out DIR too")
    if args.rerun or args.export:
        raise UsageError("--chunk keeps no whole run in memory: no --rerun or --export "
                         "(they need every array at once)")


def cmd_run(args: argparse.Namespace) -> int:
    modes = run_modes(args.mode)
    _check_chunk_flags(args)
    if args.chunk is not None:  # several modes: one directory per mode, as below
        folders = [None if not args.out else Path(args.out) if len(modes) == 1 else Path(args.out) / m
                   for m in modes]
        return _report_runs(args, [_run_chunked(args, m, f) for m, f in zip(modes, folders)])
    if args.export and not args.out:  # before the runs: a flag that would do nothing is an error
        raise UsageError("--export writes beside summary.json: give --out DIR too")
    runs = [_simulate_mode(args, mode) for mode in modes]
    if args.rerun:
        _record_runs(args, runs)
    if args.out:  # several modes: one directory per mode
        for r in runs:
            folder = Path(args.out) if len(runs) == 1 else Path(args.out) / r.spec.mode
            _write_run(folder, r.res, r.report)
            for path in _export_run(folder, r, args.export or []):
                if not args.json:
                    print(f"exported: {path}")
    return _report_runs(args, runs)


def _report_runs(args: argparse.Namespace, runs: list[_Run]) -> int:
    """The printout (or JSON) of ``railmr run``'s runs, then its warnings."""
    reports = [{k: v for k, v in r.report.items() if k != "manifest"} for r in runs]
    if args.json:
        print(dumps(reports[0] if len(runs) == 1 else reports))
    else:
        for r in runs:
            _print_run(r.spec, r.res, r.params, r.report, r.profile)
    warn_short_run(args.duration, args.settle)  # after the run: a failing run keeps its one-line error
    if args.track == "periodic" and args.level is not None:
        print("railmr: warning: the periodic track has no level (its amplitude is the parameters' "
              "[periodic_track]): --level ignored", file=sys.stderr)
    return 0


# --- view -------------------------------------------------------------------------------

def cmd_view(args: argparse.Namespace) -> int:
    if args.screenshot is None:
        if args.time is not None or args.size is not None or args.view is not None:
            raise UsageError("--time, --size and --view go with --screenshot")
        return viewer.open_viewer(args.file)
    size = viewer.parse_size(args.size or "1600x1000")
    out = viewer.screenshot(args.file, args.screenshot, time=args.time, size=size, view=args.view)
    print(f"wrote {out} ({viewer.png_size(out)})")
    return 0


# --- reproduce --------------------------------------------------------------------------

def cmd_reproduce(args: argparse.Namespace) -> int:
    # The reproduction (and matplotlib's ~0.6 s start-up) is imported only when it runs.
    from railmr_mj.reproduction.reproduce import reproduce

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    result = reproduce(Path(args.out), engine=args.engine, quick=args.quick, params=_params(args),
                       workers=args.workers, damper=args.damper, vehicle=args.vehicle)
    if args.json:
        print(json.dumps({k: result[k] for k in ("rms", "paper", "spread")}))
        return 0
    paper = [c for c in result["claims"] if c.get("kind") != "model property"]
    model = [c for c in result["claims"] if c.get("kind") == "model property"]
    passed = sum(1 for c in paper if c.get("passed") is True)
    failed = sum(1 for c in paper if c.get("passed") is False)
    print(f"reproduction written to {args.out} ({result['wall_time_s']:.0f} s wall, {args.engine} engine): "
          f"table3.json, table3.md, report.md, figures/, manifest.json")
    print(f"paper's claims: {passed} hold, {failed} do not (see {args.out}/report.md); "
          f"model properties checked: {sum(1 for c in model if c.get('passed') is True)}/{len(model)} hold")
    return 0


# --- damper demo ------------------------------------------------------------------------

def cmd_damper_demo(args: argparse.Namespace) -> int:
    from railmr_mj.reproduction.damper_demo import figure4_demo  # as in cmd_reproduce

    demo = figure4_demo(_params(args))
    errors = demo["rms_error"]
    if args.json:
        print(json.dumps({"rms_error": errors}))
    else:
        print("Figure 4 demonstration: RMS error of the damper force against f_d = 3600 sin(40t) N")
        for key, value in errors.items():
            print(f"  {key:<12} {value:8.1f} N")
    return 0


# --- validate ---------------------------------------------------------------------------

def cmd_validate(args: argparse.Namespace) -> int:
    bounds.check_seed(args.seed)  # as run's: a negative seed was numpy's unnamed error, 2**64 accepted
    if args.model == "full":
        return _validate_full(args)
    if args.speed_kmh is not None:
        raise UsageError("--speed-kmh sets the speeds of validate --model full; the vertical "
                         "validation runs at the parameters' V")
    args.duration = VALIDATE_DURATION if args.duration is None else args.duration
    if not args.duration > 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    level = args.level
    params = _params(args)
    if params.flexible_car_body.modes > 0:  # validate's checks are of the rigid 9-DOF model
        raise UsageError("validate checks the rigid car body (modes = 0); for a flexible one, "
                         "the two engines' checks and their measured errors are in docs/model.md §9")
    # Both engines' runs are held at once, at the validation's step.
    bounds.check_rate_and_size(params.vehicle.V, VALIDATE_DT, 2 * args.duration,
                               bounds.shortest_wavelength("fra6", params), True)
    result = validate(params, duration=args.duration, level=level, seed=args.seed,
                      wheelset_input=args.wheelset_input)
    print(json.dumps(result) if args.json else format_report(result))
    return 0 if result["passed"] else 1


def _validate_speeds(text: str | None) -> tuple[float, ...]:
    """``--speed-kmh KMH[,KMH…]`` of validate --model full (default ``SPEEDS_KMH``)."""
    if text is None:
        return validate_full.SPEEDS_KMH
    try:
        speeds = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"--speed-kmh takes comma-separated speeds in km/h, got {text!r}") from None
    if not all(math.isfinite(v) and v > 0 for v in speeds):
        raise UsageError(f"--speed-kmh must be finite speeds > 0 km/h, got {text!r}")
    return speeds


def _validate_full(args: argparse.Namespace) -> int:
    """``railmr validate --model full``: the two engines on the full vehicle (docs/lateral.md)."""
    if args.vehicle != DEFAULT_VEHICLE or args.damper != DEFAULT_DAMPER:
        raise UsageError("--model full has its own vehicle (model/data/lateral_vehicle.toml, "
                         "overridden by --params) and the default damper set: no --vehicle or --damper")
    duration = validate_full.DURATION if args.duration is None else args.duration
    if not duration > 0:
        raise UsageError(f"--duration must be > 0 s, got {duration}")
    speeds = _validate_speeds(args.speed_kmh)
    for v in speeds:  # a run above the critical speed grows until it diverges: no comparison
        zeta = validate_full.least_damping(args.params, v)
        if not zeta > 0:
            raise UsageError(f"--speed-kmh {v:g}: the full vehicle is unstable there (least damping "
                             f"ratio {zeta:.3g}, above its linear critical speed: railmr stability "
                             "--model full); validate compares runs below it")
    bounds.check_rate_and_size(max(speeds) / 3.6, VALIDATE_DT, 2 * duration,
                               bounds.shortest_wavelength("fra6", load_full_params(args.params).params),
                               True)
    result = validate_full.validate_full(args.params, speeds, duration=duration, level=args.level,
                                         seed=args.seed, wheelset_input=args.wheelset_input)
    print(json.dumps(result) if args.json else validate_full.format_report(result))
    return 0 if result["passed"] else 1


def cmd_compile(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if numba_cache.is_warm() and not args.force:
        print(f"railmr: kernels already compiled in {numba_cache.configure()}")
        return 0
    print(f"railmr: compiling kernels into {numba_cache.configure()}, once per install "
          "(~80 s)", file=sys.stderr, flush=True)
    seconds = precompile.compile_kernels(
        args.jobs, progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
        force=True)
    print(f"railmr: kernels compiled in {seconds:.0f} s")
    return 0


def _add_damper_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE")
    p.add_argument("--json", action="store_true")
    add_damper(p)
    add_vehicle(p)
    p.set_defaults(func=cmd_damper_demo)


# Commands that simulate, so compile the kernels on a cold cache (precompile.first_use_notice).
SIMULATING_COMMANDS = frozenset({"run", "sweep", "compare", "validate", "reproduce", "damper-demo", "damper"})


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="railmr", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    common = add_common

    p = sub.add_parser("matrices", help="print M, C, K, Fu, Fw")
    common(p)
    p.add_argument("--config", choices=("passive", "mr"), default="passive")
    p.set_defaults(func=cmd_matrices)

    p = sub.add_parser("modes", help="natural frequencies, damping ratios and mode names")
    common(p)
    p.add_argument("--config", choices=("passive", "mr"), default="passive")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("run", help="simulate one run and print its metrics")
    add_run_arguments(p)
    add_export(p, "with --out: also write results.FMT (the run's row: a sweep's columns) and "
               "timeseries.FMT (one column per signal component); mat: results.mat holds both")
    p.add_argument("--chunk", type=float, default=None, metavar="SECONDS",
                   help="step the run in chunks of about SECONDS simulated seconds (e.g. 10; rounded "
                        "to whole engine segments of 2000 steps, 1 s at dt = 5e-4 s) and compute "
                        "the metrics as it goes: memory set by the chunk, not the duration; with "
                        "--out, timeseries.arrow (Arrow IPC, written chunk by chunk) instead of "
                        "timeseries.npz; metrics within 1e-9 of the whole run's; analytic engine, "
                        f"vertical model, modes {', '.join(chunked_run.CHUNK_MODES)} "
                        "(docs/performance.md, Long runs)")
    p.add_argument("--decimate", type=int, default=1, metavar="N",
                   help="with --chunk and --out: timeseries.arrow keeps every N-th sample "
                        "(default 1: all; the metrics always use every sample)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("view", help="open a recording in the Rerun viewer, or render a screenshot")
    p.add_argument("file", metavar="FILE.rrd")
    p.add_argument("--screenshot", metavar="OUT.png", help="render headless and write the window as a PNG")
    p.add_argument("--time", type=float, default=None, help="s on sim_time (default: the end)")
    p.add_argument("--size", default=None, metavar="WxH", help="window size in pixels (default 1600x1000)")
    p.add_argument("--view", default=None, metavar="NAME", help="only the view of that name (or part of it)")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("sweep", help="grid of runs on a local process pool or Dask (resumable)")
    sweep.add_arguments(p)
    p.set_defaults(func=sweep.cmd_sweep)

    p = sub.add_parser("compare", help="controller benchmark: rankings by ride comfort (resumable)")
    compare.add_arguments(p)
    p.set_defaults(func=compare.cmd_compare)

    p = sub.add_parser("validate", help="cross-check the MuJoCo engine against the analytic one",
                       description="Deviates from the study defaults (docs/defaults.md): the random "
                                   "track is at the paper level of fra6 unless --level is given, the "
                                   "level its golden numbers were checked at (a model check, not a study).")
    common(p)
    p.add_argument("--duration", type=float, default=None,
                   help=f"s of each time-domain run (default {VALIDATE_DURATION:g}; "
                        f"{validate_full.DURATION:g} with --model full)")
    p.add_argument("--level", type=float, default=None,
                   help="amplitude factor of the random track (default: the paper level of fra6)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--model", choices=MODELS, default="vertical",
                   help="vertical (default: the 9-DOF vehicle's matrices, eigenvalues and runs) or "
                        "full (the full vehicle's eigenvalues and runs of modes "
                        f"{', '.join(validate_full.VALIDATE_MODES)} on both engines; docs/lateral.md)")
    p.add_argument("--speed-kmh", default=None, dest="speed_kmh", metavar="KMH[,KMH…]",
                   help="with --model full: the speeds, below the critical speed (default "
                        f"{','.join(f'{v:g}' for v in validate_full.SPEEDS_KMH)})")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("reproduce", help="the paper's Table 3 and Figures 4-10, with a report",
                       description="Deviates from the study defaults (docs/defaults.md) on purpose: "
                                   "the paper level (the track level calibrated to the paper's Passive "
                                   "RMS), seeds 1-5 × 20 s (--quick: 1-2 × 8 s) and the MuJoCo engine, "
                                   "so that its numbers are the reproduction's and do not change.")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding any parameters")
    p.add_argument("--json", action="store_true", help="print table3.json's content")
    p.add_argument("--out", metavar="DIR", default="out/reproduction")
    p.add_argument("--engine", choices=("mujoco", "analytic"), default="mujoco",
                   help="engine of Table 3 (default mujoco: the reproduction's multibody model; the "
                        "calibration and diagnostics use the analytic one)")
    p.add_argument("--quick", action="store_true", help="fewer seeds, shorter runs (< 2 min)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the independent runs (default: every core; same numbers)")
    add_damper(p)
    add_vehicle(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("damper-demo", help="Figure 4: damper controller tracking a desired force "
                       "(the same as `railmr damper demo`)")
    _add_damper_demo(p)

    group = sub.add_parser("damper", help="your own damper: fit a model to test records, score one, "
                           "map the force range semiactive control needs, the Figure 4 demo"
                           ).add_subparsers(dest="damper_command", required=True, metavar="SUBCOMMAND",
                                                help="fit, check, map or demo (railmr damper SUBCOMMAND --help)")
    p = group.add_parser("fit", help="identify a damper from test records (docs/model.md §3.8)")
    damper_cli.add_fit_arguments(p)
    p.set_defaults(func=damper_cli.cmd_fit)
    p = group.add_parser("check", help="score a damper set against test records (NRMSE)")
    damper_cli.add_check_arguments(p)
    p.set_defaults(func=damper_cli.cmd_check)
    _add_damper_demo(group.add_parser("demo", help="Figure 4: damper controller tracking a desired force"))
    p = group.add_parser("map", help="the force range a semiactive suspension needs: comfort gain of a "
                         "band-limited ideal semiactive damper over the best passive one (resumable)")
    damper_cli.add_map_arguments(p)
    p.set_defaults(func=damper_cli.cmd_map)

    p = sub.add_parser("stability", help="linear critical speed, hunting frequency and root locus of a lateral model")
    stability_cli.add_arguments(p)
    p.set_defaults(func=stability_cli.cmd_stability)

    p = sub.add_parser("compile", help="compile every kernel into numba's cache ahead of first use",
                       description="Runs each mode for a fraction of a second on each engine, so "
                                   "that the first real run does not spend about a minute compiling "
                                   "(make runs it after installing). Skipped when already done.")
    p.add_argument("--jobs", type=int, default=None,
                   help="processes compiling at once (default 1: numba's cache index takes one "
                        "writer at a time)")
    p.add_argument("--force", action="store_true", help="compile even if the cache is warm")
    p.set_defaults(func=cmd_compile)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors in one line (exit 2)."""

    def error(self, message: str):
        message = f"{message}{choice_hint(message)}"  # a misspelled choice: the nearest one
        print(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def _quiet_stdout() -> int:
    """The reader of stdout went away (``railmr … | head``): no more output, no noise at exit."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 128 + 13  # as if killed by SIGPIPE, the shell convention


def _error(message: object, code: int) -> int:
    print(f"railmr: error: {one_line(message)}", file=sys.stderr)
    return code


def _dispatch(args: argparse.Namespace) -> int:
    """Run the subcommand; every failure becomes one line on stderr and an exit code."""
    try:
        if args.command in SIMULATING_COMMANDS:
            precompile.first_use_notice()
        return args.func(args)
    except (ParamsError, TrackError, UsageError, ValueError) as exc:
        return _error(exc, EXIT_BAD_INPUT)
    except SimulationDiverged as exc:
        return _error(exc, EXIT_DIVERGED)
    except viewer.ViewerError as exc:
        return _error(exc, EXIT_NO_VIEWER)
    except BrokenPipeError:
        return _quiet_stdout()
    except OSError as exc:  # unwritable --out, full disk, unreachable Dask scheduler, …
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        return _error(f"{exc.strerror or exc}{where}", EXIT_BAD_INPUT)
    except MemoryError:
        return _error("out of memory (shorten --duration or use a larger --dt)", EXIT_BAD_INPUT)
    except KeyboardInterrupt as exc:
        print(f"railmr: interrupted ({signals.signal_name(exc)})", file=sys.stderr)
        return signals.exit_code(exc)
    except Exception as exc:  # a bug: one line, the traceback on request
        if os.environ.get("RAILMR_TRACEBACK"):
            raise
        return _error(f"internal error {type(exc).__name__}: {exc} (please report it; "
                      "RAILMR_TRACEBACK=1 shows the traceback)", 1)


def main(argv: list[str] | None = None) -> int:
    previous = signals.install()
    try:
        args = build_parser().parse_args(argv)
        code = _dispatch(args)
        sys.stdout.flush()
    except BrokenPipeError:
        return _quiet_stdout()
    except KeyboardInterrupt as exc:  # during start-up or argument parsing
        print(f"railmr: interrupted ({signals.signal_name(exc)})", file=sys.stderr)
        return signals.exit_code(exc)
    finally:
        signals.restore(previous)
    return code


if __name__ == "__main__":
    sys.exit(main())
