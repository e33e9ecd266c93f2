"""Faults of the hostile suite (issue 14): interrupted, concurrent, full-disk and stale results,
signals and replay. Every command runs in a process of its own forked from the warm server
(tests/hostile.py): real processes, real signals and real pools (a sweep's pool starts its own
forkserver and workers), without a fresh interpreter's seconds of imports and kernel loading
per command, which no test here is about (each signal lands after the start-up: on the results'
writing or on a finished run). Only the closed-stdout test starts a fresh interpreter: it is
about the interpreter's own exit."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from hostile import ROOT, assert_one_line, env

from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.sweep import SweepSpec, run_sweep

pytestmark = pytest.mark.slow  # real processes, real signals, waits on them

CLI = [sys.executable, "-m", "railmr_mj.apps.cli"]
SHORT = dict(duration=0.3, settle=0.0, engine="analytic")


def _wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def _no_temp_files(folder: Path) -> None:
    assert not [p for p in folder.rglob(".*.tmp")], list(folder.rglob(".*.tmp"))


# --- stale and mixed results -----------------------------------------------------------------

def test_empty_or_truncated_summary_runs_again(tmp_path):
    spec = SweepSpec(seeds=[1, 2, 3], **SHORT)
    first = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert first.completed == 3
    runs = sorted((tmp_path / "runs").glob("*/summary.json"))
    runs[0].write_text("")                                   # zero bytes
    runs[1].write_text(runs[1].read_text()[:100])            # truncated
    again = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert (again.skipped, again.completed, again.missing) == (1, 2, 0)
    assert all(r["status"] == "ok" for r in again.rows)
    assert all(json.loads(p.read_text())["status"] == "ok" for p in runs)


def test_two_sweeps_into_one_folder_keep_both(tmp_path):
    a = run_sweep(SweepSpec(seeds=[1, 2], **SHORT), tmp_path, workers=1, progress=False)
    b = run_sweep(SweepSpec(seeds=[3], modes=["passive-on"], **SHORT), tmp_path, workers=1, progress=False,
                  existing="extend")  # --extend: without it, another spec is refused
    assert (a.completed, b.completed, b.total) == (2, 1, 1)
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 3  # header + the runs of both sweeps
    ids = {r["run_id"] for r in a.rows} | {r["run_id"] for r in b.rows}
    assert {line.split(",")[0] for line in lines[1:]} == ids
    assert len(json.loads((tmp_path / "sweep.json").read_text())["cases"]) == 3


def test_a_folder_in_use_is_refused(warm_railmr, tmp_path):
    with folder_lock(tmp_path):
        line = assert_one_line(warm_railmr("run", "--duration", "0.2", "--out", tmp_path), 2, "being written")
        assert f"pid {os.getpid()}" in line
        assert_one_line(warm_railmr("sweep", "--duration", "0.2", "--engine", "analytic", "--out", tmp_path,
                               "--no-progress"), 2, "being written")
    assert not (tmp_path / "summary.json").exists()
    assert warm_railmr("run", "--duration", "0.2", "--out", tmp_path).rc == 0  # the lock went with its holder


def test_concurrent_runs_into_one_folder_never_mix(warm_railmr, tmp_path):
    # Three processes forked at one instant from the warm server: each simulates in a fraction
    # of a second, so their writes meet (fresh interpreters, staggered by seconds of imports,
    # rarely overlapped at all).
    procs = warm_railmr.concurrently(*(["run", "--duration", "1", "--seed", str(s), "--out", tmp_path, "--json"]
                                       for s in (1, 2, 3)))
    results = [(p.rc, p.err) for p in procs]
    assert all(rc in (0, 2) for rc, _ in results), results
    assert all("being written" in err for rc, err in results if rc == 2)
    summary = json.loads((tmp_path / "summary.json").read_text())
    import hashlib
    digest = hashlib.sha256((tmp_path / "timeseries.npz").read_bytes()).hexdigest()
    assert summary["files"]["timeseries.npz"]["sha256"] == digest  # the summary of this series
    with np.load(tmp_path / "timeseries.npz") as data:
        assert len(data.files) == 12 and data["q"].shape == (2001, 9)
    _no_temp_files(tmp_path)


def test_result_files_are_readable_by_others(warm_railmr, tmp_path):
    assert warm_railmr("run", "--duration", "0.2", "--out", tmp_path / "run", umask=0o022).rc == 0
    assert warm_railmr("sweep", "--duration", "0.2", "--engine", "analytic", "--workers", "1",
                       "--no-progress", "--seeds", "1", "--out", tmp_path / "sweep", umask=0o022).rc == 0
    files = [tmp_path / "run" / "summary.json", tmp_path / "run" / "timeseries.npz",
             tmp_path / "sweep" / "results.csv", tmp_path / "sweep" / "results.parquet",
             tmp_path / "sweep" / "sweep.json", *(tmp_path / "sweep").glob("runs/*/summary.json")]
    assert len(files) == 6
    assert {oct(f.stat().st_mode & 0o777) for f in files} == {oct(0o644)}


# A full disk: the forked child's file-size limit (tests/hostile_server.py) fails writes past it.

def test_full_disk_run_leaves_nothing_and_names_the_file(warm_railmr, tmp_path):
    proc = warm_railmr("run", "--duration", "4", "--out", tmp_path, fsize=200_000)
    assert_one_line(proc, 2, str(tmp_path / "timeseries.npz"))
    assert sorted(p.name for p in tmp_path.iterdir()) == [".railmr.lock"]


def test_full_disk_sweep_keeps_finished_runs(warm_railmr, tmp_path):
    args = ("sweep", "--duration", "0.2", "--engine", "analytic", "--workers", "1", "--no-progress",
            "--seeds", "1-3", "--out", tmp_path)
    proc = warm_railmr(*args, fsize=12_000)
    assert_one_line(proc, 2, str(tmp_path))
    _no_temp_files(tmp_path)
    for path in tmp_path.glob("runs/*/*.json"):
        json.loads(path.read_text())  # whatever was written is complete
    again = warm_railmr(*args, "--json")
    assert again.rc == 0, again.err
    assert json.loads(again.out)["missing"] == 0


# --- signals ---------------------------------------------------------------------------------

@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_signal_during_run_is_one_line(warm_railmr, tmp_path, sig, code):
    p = warm_railmr.start("run", "--duration", "60", "--engine", "analytic", "--out", tmp_path, cwd=ROOT)
    # The output folder's lock is taken when the simulation has ended and the results are
    # written (cli._write_run): the signal lands while the series is written and checked (an
    # event, not a fixed sleep, which on a loaded machine the simulation can outlast, so that
    # the signal met the run instead of the writing). 60 s of series (about 60 MB, stored, not
    # compressed) take 0.5–1 s to write and check, a window ten times the 50 ms poll's; the
    # analytic engine, whose 60 s cost less than MuJoCo's, writes the same arrays and shapes.
    _wait_for(lambda: (tmp_path / ".railmr.lock").exists(), 120, "the run to write its results")
    p.send_signal(sig)
    assert p.wait(timeout=60) == code
    assert_one_line(p.result(0), code, "interrupted")
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "timeseries.npz").exists()
    _no_temp_files(tmp_path)


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _sweep_args(out: Path, workers: int = 2) -> list[str]:
    return ["sweep", "--duration", "3", "--engine", "mujoco", "--workers", str(workers), "--seeds", "1-6",
            "--no-progress", "--out", str(out), "--json"]


def _alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    return [q for q in procs if q.is_running() and q.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_signal_to_sweep_stops_the_pool_and_keeps_finished_runs(warm_railmr, tmp_path, sig, code):
    p = warm_railmr.start(*_sweep_args(tmp_path), cwd=ROOT)
    _wait_for(lambda: any(tmp_path.glob("runs/*/summary.json")), 120, "a finished run")
    family = _descendants(p.pid)
    assert len(family) >= 3  # forkserver, workers (and the resource tracker)
    p.send_signal(sig)
    assert p.wait(timeout=60) == code
    line = assert_one_line(p.result(0), code, "pool is stopped")
    _wait_for(lambda: not _alive(family), 10, "the pool's processes to end")
    kept = {q.parent.name for q in tmp_path.glob("runs/*/summary.json")}
    assert f"{len(kept)} finished runs are kept" in line
    # The resume is the same sweep (the number of workers is not part of it), in one process:
    # it shows what the signal left, not how a pool starts (that is above).
    again = warm_railmr(*_sweep_args(tmp_path, workers=1))
    report = json.loads(again.out)
    assert again.rc == 0 and report["skipped"] == len(kept) and report["completed"] == 6 - len(kept)
    rows = (tmp_path / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 6 and len({r.split(",")[0] for r in rows}) == 6  # none lost, none twice


def test_sigkill_of_the_sweep_leaves_no_orphans(warm_railmr, tmp_path):
    p = warm_railmr.start(*_sweep_args(tmp_path), cwd=ROOT)
    _wait_for(lambda: len(_descendants(p.pid)) >= 3, 60, "the pool")
    time.sleep(1.0)
    family = _descendants(p.pid)
    p.kill()
    p.wait(timeout=30)
    _wait_for(lambda: not _alive(family), 15, "the orphaned workers to end")


def test_closed_stdout_is_quiet(tmp_path):
    p = subprocess.Popen([*CLI, "matrices"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env())
    p.stdout.close()
    assert p.wait(timeout=60) in (0, 141)
    err = p.stderr.read().decode()
    assert "Exception ignored" not in err and "Traceback" not in err, err


# --- replay ----------------------------------------------------------------------------------

def test_replay_from_another_folder_and_after_an_edit(warm_railmr, tmp_path):
    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    (here / "p.toml").write_text("[vehicle]\nmc = 4.0e4\n")
    first = warm_railmr("run", "--duration", "0.5", "--params", "p.toml", "--out", "o", "--json", cwd=here)
    assert first.rc == 0, first.err
    command = json.loads((here / "o" / "summary.json").read_text())["manifest"]["command"]
    assert str(here / "p.toml") in command and "--params-sha256" in command
    again = warm_railmr(*command[1:], "--json", cwd=elsewhere)
    assert again.rc == 0, again.err
    assert json.loads(again.out)["rms"] == json.loads(first.out)["rms"]
    (here / "p.toml").write_text("[vehicle]\nmc = 4.1e4\n")
    assert_one_line(warm_railmr(*command[1:], cwd=elsewhere), 2, "changed since the run was recorded")
    (here / "c.toml").write_text("[vehicle]\nmc = 4.0e4\n")
    designed = warm_railmr("run", "--mode", "semiactive", "--duration", "0.2", "--controller-params", "c.toml",
                      "--out", "d", cwd=here)
    assert designed.rc == 0, designed.err
    command = json.loads((here / "d" / "summary.json").read_text())["manifest"]["command"]
    assert str(here / "c.toml") in command and "--controller-params-sha256" in command
    (here / "c.toml").write_text("[vehicle]\nmc = 3.9e4\n")
    assert_one_line(warm_railmr(*command[1:], cwd=elsewhere), 2, "c.toml: the values have changed")
    assert "--params-sha256" in shlex.join(command)
