"""A sweep, run: which cases are pending, on which backend, with what report.

One job: check every case up front (:func:`preflight`), record the sweep in ``sweep.json``, skip
the finished cases, run the others on the chosen backend (this process,
:mod:`railmr_mj.apps.sweep_pool` or :mod:`railmr_mj.apps.sweep_dask`), write each outcome as it
arrives (:mod:`railmr_mj.apps.sweep_files`) and the results table at the end, even after an
interruption, and report what was done (:class:`SweepReport`). The folder is locked for the call
(:mod:`railmr_mj.apps.folder_lock`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from tqdm import tqdm

from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.study_folder import (
    EXISTING,
    StudyMismatch,
    differing_keys,
    jsonable_spec,
    mismatch_message,
    move_aside,
)
from railmr_mj.apps.sweep_batch import BATCH_SIZE, batches, execute_cases
from railmr_mj.apps.sweep_dask import run_dask
from railmr_mj.apps.sweep_files import (
    atomic_write,
    is_finished,
    previous_cases,
    read_json,
    run_folder,
    table_row,
    write_outcome,
    write_tables,
)
from railmr_mj.apps.sweep_pool import run_pool
from railmr_mj.apps.sweep_spec import Case, SweepError, SweepSpec
from railmr_mj.manifest import manifest
from railmr_mj.messages import one_line, unknown_name
from railmr_mj.model.params import ParamsError
from railmr_mj.model.track import TrackError

__all__ = ["SweepReport", "run_sweep", "run_cases", "preflight", "check_workers", "MAX_WORKERS_PER_CORE"]


@dataclass
class SweepReport:
    """What a :func:`run_sweep` call did.

    total: cases in the grid; skipped: already finished before this call (summary.json
    present); completed / failed: runs of this call that wrote summary.json / error.json;
    missing: cases with neither file at the end (interrupted); rows: the results table.
    """

    out: Path
    backend: str
    total: int
    skipped: int
    completed: int
    failed: int
    missing: int
    results_csv: Path
    results_parquet: Path
    wall_time: float
    rows: list[dict[str, Any]] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("rows")
        return {k: str(v) if isinstance(v, Path) else v for k, v in d.items()}

    def __str__(self) -> str:
        failed_total = sum(r["status"] == "failed" for r in self.rows)
        return (f"sweep of {self.total} runs ({self.backend}): {self.skipped} already done (skipped), "
                f"{self.completed} completed, {self.failed} failed, {self.missing} not run; "
                f"{failed_total} failed in the table; {self.wall_time:.1f} s\n"
                f"results: {self.results_csv} and {self.results_parquet.name}")


def run_sweep(
              spec: SweepSpec,
              out: str | Path,
              workers: int | None = None,
              dask_scheduler: str | None = None,
              progress: bool = True,
              retry_failed: bool = True,
              existing: str = "refuse",
              batch_size: int = BATCH_SIZE,
              ) -> SweepReport:
    """Run every case of ``spec`` not finished yet; write per-run files and the results table.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        Output directory: ``runs/<id>/summary.json|error.json``, ``results.csv``,
        ``results.parquet``, ``sweep.json`` (the spec and the sweep's manifest).
    workers : int, optional
        Local processes (default ``os.cpu_count()``); 1 runs in this process.
    dask_scheduler : str, optional
        ``"local"``: start a ``distributed.LocalCluster`` (2 worker processes, 1 thread each)
        and use it; any other string: the address of a running scheduler (its workers need
        railmr installed; they return results, this process writes the files).
    progress : bool
        tqdm bar over runs on stderr.
    retry_failed : bool
        Run again the cases that have only an ``error.json`` (default); False skips them too.
    existing : {"refuse", "extend", "replace"}
        When ``out`` holds another study (a sweep of another spec, or a comparison):
        refuse it (:class:`~railmr_mj.apps.study_folder.StudyMismatch`, naming the differing
        keys), add this sweep to it (the table lists the runs of both), or move it into
        ``out/previous-<time>/`` first (:mod:`railmr_mj.apps.study_folder`).
    batch_size : int
        Most runs stepped together (:mod:`railmr_mj.apps.sweep_batch`, default
        :data:`~railmr_mj.apps.sweep_batch.BATCH_SIZE`): runs of one vehicle, the analytic engine
        and one duration are batched on each worker, with the files of single runs; a batch's
        runs are written when it ends, so an interruption loses at most the batches in flight.
        1: every run alone.
    """
    out = Path(out)
    _backend(dask_scheduler, workers, 1)  # a bad --workers fails before any file is written
    _check_batch_size(batch_size)
    if existing not in EXISTING:
        raise SweepError(unknown_name("existing", existing, EXISTING))
    with folder_lock(out):
        cases, table_cases = _start(spec, out, existing)  # checked by preflight there
        return _run_locked(cases, out, workers, dask_scheduler, progress, retry_failed, table_cases, {},
                           batch_size)


def run_cases(cases: list[Case], out: str | Path, workers: int | None = None,
              dask_scheduler: str | None = None, progress: bool = True,
              retry_failed: bool = True, table_cases: list[Case] | None = None,
              labels: Mapping[str, str] | None = None, batch_size: int = BATCH_SIZE) -> SweepReport:
    """Run the given cases not finished yet into ``out/runs/<id>/`` and write the results
    table (the engine of :func:`run_sweep`, for callers that build their own cases, such as
    ``railmr compare``); the arguments are :func:`run_sweep`'s. The table has one row per
    case of ``table_cases`` (default ``cases``); ``labels`` maps run ids to the label of their
    table row's mode column (default the case's registered mode). The folder is locked for the call
    (:mod:`railmr_mj.apps.folder_lock`) and every case is checked before the first run."""
    _check_batch_size(batch_size)
    with folder_lock(out):
        preflight(cases)
        return _run_locked(cases, Path(out), workers, dask_scheduler, progress, retry_failed,
                           cases if table_cases is None else table_cases, labels or {}, batch_size)


def _run_locked(cases: list[Case], out: Path, workers: int | None, dask_scheduler: str | None,
                progress: bool, retry_failed: bool, table_cases: list[Case],
                labels: Mapping[str, str], batch_size: int) -> SweepReport:
    start = time.perf_counter()
    (out / "runs").mkdir(parents=True, exist_ok=True)
    pending = [c for c in cases if not is_finished(out, c, retry_failed)]
    skipped = len(cases) - len(pending)
    backend, workers = _backend(dask_scheduler, workers, len(pending))
    # Dask: at least two batches per worker of a LocalCluster's two (a remote cluster's size is
    # not known here; its batches still spread over its workers).
    jobs = batches(pending, batch_size, 4 if dask_scheduler is not None else workers)
    prog = _Progress(out, len(cases), skipped, progress)
    try:
        if pending:
            if dask_scheduler is not None:
                run_dask(jobs, dask_scheduler, prog.done, prog.lost)
            elif workers == 1:
                for job in jobs:
                    for c, outcome in zip(job, execute_cases([c.to_dict() for c in job])):
                        prog.done(c, outcome)
            else:
                run_pool(jobs, workers, prog.done, prog.lost)
    finally:
        prog.bar.close()
        table = [table_row(c, run_folder(out, c), out, labels.get(c.run_id)) for c in table_cases]
        csv_path, pq_path = write_tables(table, out)
    ids = {c.run_id for c in cases}
    rows = [r for r in table if r["run_id"] in ids]
    missing = sum(r["status"] == "missing" for r in rows)
    return SweepReport(out=out, backend=backend, total=len(cases), skipped=skipped,
                       completed=prog.counts["ok"], failed=prog.counts["failed"], missing=missing,
                       results_csv=csv_path, results_parquet=pq_path,
                       wall_time=time.perf_counter() - start, rows=rows)


def _check_batch_size(batch_size: int) -> None:
    """A batch size below 1 fails before any file is written."""
    if not (isinstance(batch_size, int) and batch_size >= 1):
        raise SweepError(f"batch_size must be a whole number ≥ 1, got {batch_size!r}")


def _group_key(c: Case) -> tuple:
    """Cases that differ only in seed and level share their checks (:func:`preflight`)."""
    d = c.to_dict()
    d.pop("seed")
    d.pop("level")
    return tuple(sorted((k, str(v)) for k, v in d.items()))


def preflight(cases: list[Case]) -> None:
    """Build one scenario per group of cases (:func:`_group_key`), so that a step above the
    limit, a controller step that is no multiple of it, a measured track too short or a
    speed that aliases the track fails the whole sweep up front (SweepError, exit 2) rather
    than each run later."""
    seen: set[tuple] = set()
    for c in cases:
        key = _group_key(c)
        if key in seen:
            continue
        seen.add(key)
        try:
            c.runspec().scenario()
        except (ParamsError, TrackError, ValueError) as exc:
            speed = "the parameters' speed" if c.speed_kmh is None else f"{c.speed_kmh:g} km/h"
            raise SweepError(f"run {c.mode} on {Path(c.track).name} at {speed}: {exc}") from None


def _start(spec: SweepSpec, out: Path, existing: str) -> tuple[list[Case], list[Case]]:
    """Validate the whole grid (before any file is written), settle the folder's study
    (:func:`_recorded_specs`), then write ``sweep.json``.

    Returns the spec's cases and the cases of the table: those of the sweeps run into this
    folder before (kept, first) and then this spec's new ones, so that a sweep that extends a
    folder never drops the earlier runs from results.csv.
    """
    cases = spec.cases()
    preflight(cases)
    new = jsonable_spec(spec.to_dict())
    specs = _recorded_specs(out, new, existing)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    ids = {c.run_id for c in cases}
    table = [c for c in previous_cases(out) if c.run_id not in ids] + cases
    params = spec.file_params()  # the full vehicle's own with model full
    sweep_man = manifest(spec.to_dict(), spec.engine, params, None, None, spec.dt, None, None)
    atomic_write(out / "sweep.json", json.dumps(
        {"spec": spec.to_dict(), "runs": [c.run_id for c in cases], "manifest": sweep_man,
         "cases": [c.to_dict() for c in table], "specs": specs}, indent=2) + "\n")
    return cases, table


def _recorded_specs(out: Path, new: dict[str, Any], existing: str) -> list[dict[str, Any]]:
    """The specs the folder's study holds once this sweep is added: a resume (``new`` already
    recorded) or a fresh folder adds nothing to decide; another study is refused, extended or
    moved aside (``existing``, :mod:`railmr_mj.apps.study_folder`)."""
    old = read_json(out / "sweep.json") or {}
    specs = old.get("specs") or ([old["spec"]] if "spec" in old else [])  # before "specs": one
    specs = [{**_DEFAULT_SPEC, **s} for s in specs if isinstance(s, dict)]  # keys added since
    other = (out / "compare_spec.json").exists()  # a comparison's folder
    if (not specs and not other) or (new in specs and not other):
        return specs or [new]
    if existing == "replace":
        move_aside(out)
        return [new]
    if existing == "extend" and not other:
        return specs + [new]
    if other:
        raise StudyMismatch(f"{out} holds a comparison (compare_spec.json), not a sweep; nothing was "
                            f"run. Give --replace to move it aside into {out}/previous-<time>/, or "
                            "another --out")
    # A vertical sweep's spec has no model key (SweepSpec.to_dict): name it in the message.
    old_spec, new_spec = ({"model": "vertical", **s} for s in (specs[-1], new))
    raise StudyMismatch(mismatch_message(out, "sweep", differing_keys(old_spec, new_spec, _SHOWN),
                                         " (the table then lists the runs of both)"))


_DEFAULT_SPEC = jsonable_spec(SweepSpec().to_dict())
_SHOWN = {"speeds": "speed_kmh"}  # the spelling of the flag and the sweep files


MAX_WORKERS_PER_CORE = 4  # local pool processes per core (each holds a simulation stack)


def check_workers(workers: int | None, dask_scheduler: str | None = None) -> None:
    """A bad ``--workers`` as its one-line SweepError: for the studies that run searches before
    their cases (``compare``, ``damper map``), so that it fails before any file is written."""
    _backend(dask_scheduler, workers, 1)


def _backend(dask_scheduler: str | None, workers: int | None, n_pending: int) -> tuple[str, int]:
    """The backend's description and the number of local workers it uses."""
    if dask_scheduler is not None:
        return ("dask local cluster" if dask_scheduler == "local" else f"dask {dask_scheduler}"), 0
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    cores = os.cpu_count() or 1
    if not 1 <= workers <= MAX_WORKERS_PER_CORE * cores:
        raise SweepError(f"workers must be from 1 to {MAX_WORKERS_PER_CORE * cores} ({MAX_WORKERS_PER_CORE} "
                         f"per core: more processes only share the {cores} cores and multiply the "
                         f"memory), got {workers}")
    workers = min(workers, max(1, n_pending))
    return ("in-process" if workers == 1 else f"process pool ({workers} workers)"), workers


class _Progress:
    """Writes each finished run's file and counts it on the progress bar (stderr)."""

    def __init__(self, out: Path, total: int, skipped: int, enabled: bool) -> None:
        self.out = out
        self.counts = {"ok": 0, "failed": 0}
        self.bar = tqdm(total=total, initial=skipped, desc="sweep", unit="run",
                        disable=not enabled, file=sys.stderr)

    def done(self, case: Case, outcome: dict[str, Any]) -> None:
        write_outcome(run_folder(self.out, case), outcome)
        self.counts[outcome["status"]] += 1
        self.bar.update(1)
        if self.counts["failed"]:
            self.bar.set_postfix(failed=self.counts["failed"])

    def lost(self, case: Case, exc: BaseException) -> None:
        # No file: the case stays "missing" and runs again on the next call.
        self.bar.write(one_line(f"railmr sweep: run {case.run_id} lost ({type(exc).__name__}: {exc}); "
                                "it has no result file and will run again on the next call", 300),
                       file=sys.stderr)  # stdout may carry --json
        self.bar.update(1)
