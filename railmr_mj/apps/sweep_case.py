"""One case of a sweep, run: exactly what ``railmr run`` with its replay command runs.

One job: turn a :class:`~railmr_mj.apps.sweep_spec.Case` into the JSON-ready content of its
``summary.json`` (or ``error.json``: a failed run is data), in whatever process runs it (this
one, a pool worker or a Dask worker); and replay a manifest's command line the same way. Every
random input is drawn from the case's own seed, so results are bit-identical on every backend.
"""

from __future__ import annotations

import shlex
import time
import traceback
from pathlib import Path
from typing import Any, Sequence

from railmr_mj.analysis import comfort_lateral
from railmr_mj.analysis.comfort import comfort_block
from railmr_mj.analysis.comfort import notes as vertical_notes
from railmr_mj.analysis.metrics import metric_units, rms_group
from railmr_mj.apps.run_args import CommandError, parse_run_command
from railmr_mj.apps.sweep_spec import Case, SweepError, _sha256_file
from railmr_mj.manifest import manifest
from railmr_mj.model.params import Params
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Result, Scenario
from railmr_mj.sim.simulate import simulate

__all__ = ["simulate_case", "prepare_case", "execute_case", "summary_outcome", "replay", "comfort_notes"]


def comfort_notes(span: float, result: Result) -> list[str]:
    """The comfort notes of a run evaluated over ``span`` s (``railmr run``'s and a sweep's
    ``comfort_notes``): the vertical ones, and with a lateral acceleration (the full model) the
    lateral ones instead of the note that there is none."""
    notes = vertical_notes(span)
    if result.lateral is None:
        return notes
    # The full model has the lateral part whose absence the first vertical note states.
    return notes[1:] + comfort_lateral.lateral_notes(span)


def simulate_case(case: Case):
    """Run one case exactly as ``railmr run`` with its replay command does (the same RunSpec).

    Returns (Result, Params used, every registered metric, t_start) (``tests/test_sweep.py``
    also checks the RMS values against ``railmr run --json`` bit for bit).
    """
    spec, params, scenario = prepare_case(case)
    res = simulate(scenario, engine=spec.engine, progress=False)
    return res, params, res.metrics(t_start=spec.t_start), spec.t_start


def prepare_case(case: Case) -> tuple[RunSpec, Params, Scenario]:
    """The case's RunSpec, the Params it uses and its Scenario, built as ``railmr run`` builds
    them (what :func:`simulate_case` runs, and :mod:`railmr_mj.apps.sweep_batch` batches)."""
    _check_track_file(case)
    spec = case.runspec()
    params = spec.load_params()  # refuses a parameter file whose values differ from the plan's
    return spec, params, spec.scenario(params)


def _check_track_file(case: Case) -> None:
    """A CSV track must be the file the sweep was planned with: on a cluster a worker reads it
    at the client's path, and a copy that differs (or an edit during the sweep) would give
    another run under the same id."""
    if case.track_sha256 is None:
        return
    try:
        digest = _sha256_file(Path(case.track))
    except OSError as exc:
        raise SweepError(f"track file {case.track} cannot be read here ({exc.strerror or exc}): "
                         "every worker needs the sweep's files at the same paths") from None
    if digest != case.track_sha256:
        raise SweepError(f"track file {case.track} differs from the one the sweep was planned with "
                         f"(SHA-256 {digest[:12]}…, planned {case.track_sha256[:12]}…)")


def _failure(case: Case, exc: Exception, base: dict[str, Any], wall: float) -> dict[str, Any]:
    n_steps = int(round(case.duration / case.dt))
    try:
        params = case.runspec().load_params()
        man = manifest(case.to_dict(), case.engine, params, case.seed, n_steps, case.dt,
                       case.command(), wall)
    except Exception:  # the parameters themselves may be what failed
        man = None
    return {**base, "status": "failed", "error_type": type(exc).__name__,
            "error": str(exc), "traceback": traceback.format_exc(), "manifest": man}


def execute_case(case_dict: dict[str, Any]) -> dict[str, Any]:
    """Run one case (in a worker); never raises for a failed run.

    Returns the JSON-ready content of ``summary.json`` (``status`` "ok") or of ``error.json``
    (``status`` "failed", with the error type, message and traceback). The caller writes it.
    """
    case = Case.from_dict(case_dict)
    start = time.perf_counter()
    base = {"run_id": case.run_id, "run": case.run_parameters(),
            "replay": shlex.join(case.command())}
    try:
        res, params, metrics, t_start = simulate_case(case)
    except Exception as exc:  # a failed run is data: record it, let the others go on
        return _failure(case, exc, base, time.perf_counter() - start)
    return summary_outcome(case, base, res, params, metrics, t_start, time.perf_counter() - start)


def summary_outcome(case: Case, base: dict[str, Any], res: Result, params: Params,
                    metrics: dict[str, float], t_start: float, wall: float) -> dict[str, Any]:
    """The content of a finished run's ``summary.json``: ``base`` (run id, parameters, replay)
    and the run's metrics, comfort block, notes and manifest; ``wall`` the run's wall time (s)."""
    man = manifest(case.to_dict(), case.engine, params, case.seed, res.meta["n_steps"], case.dt,
                   case.command(), wall)
    return {**base, "status": "ok", "rms": rms_group(metrics), "metrics": metrics,
            "units": metric_units(metrics), "comfort": comfort_block(metrics),
            "comfort_notes": comfort_notes(res.t[-1] - t_start, res), "rms_from_s": t_start, "speed_m_s": params.vehicle.V,
            "profile": res.meta.get("profile"), "wall_time_s": wall, "manifest": man}


def replay(command: Sequence[str]) -> dict[str, Any]:
    """Run a ``railmr run …`` command line (as in a manifest) through :func:`execute_case`.

    The argv is parsed with the ``railmr run`` flags, so every flag means what it means on the
    command line; returns the summary dict (``rms`` holds the RMS values).
    """
    try:
        spec, _ = parse_run_command(command)
    except CommandError as exc:
        raise SweepError(f"not a valid railmr command line: {' '.join(command)} ({exc})") from None
    track_name, track_sha = spec.track, None
    if track_name.lower().endswith(".csv"):
        track_name = str(Path(track_name).resolve())
        track_sha = _sha256_file(Path(track_name))
    params_path = str(Path(spec.params).resolve()) if spec.params else None
    level = spec.resolved_level()
    case = Case(mode=spec.mode, track=track_name, level=float(1.0 if level is None else level),
                speed_kmh=spec.speed_kmh, seed=int(spec.seed), duration=float(spec.duration),
                engine=spec.engine, dt=float(spec.dt), params=params_path,
                settle=float(spec.settle), wheelset_input=spec.wheelset_input,
                sensor_noise=float(spec.sensor_noise),
                params_sha256=spec.params_sha256 or spec.file_params(params_path).digest(),
                track_sha256=track_sha, device=spec.device, damper=spec.damper,
                length_unit=spec.length_unit, vehicle=spec.vehicle, device_band=spec.device_band,
                model=spec.model)
    return execute_case(case.to_dict())
