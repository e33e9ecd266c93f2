"""Faults on the distributed engine (issue 14): a real scheduler and two worker processes on
127.0.0.1; one worker is killed mid-sweep; the sweep completes on the survivor with no run
lost or duplicated in the table; the scheduler killed mid-sweep is one line. The sweep itself
(the Dask client) runs in a process forked from the warm server (tests/hostile.py): a process
of its own, without a fresh interpreter's start-up, which these faults are not about."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile import ROOT, env

from railmr_mj.apps import sweep_dask

DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
pytestmark = [pytest.mark.skipif(DASK is None, reason="the dask command is not installed"),
              pytest.mark.slow]  # a scheduler and workers of their own


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _spawn(*args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen([DASK, *args], stdout=subprocess.DEVNULL, stderr=open(log, "w"), env=env(),
                            cwd=ROOT, start_new_session=True)  # its own group: killed as one


def _stop(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=30)


class _Cluster:
    """A scheduler and worker processes on 127.0.0.1, shared by this module's tests: each
    process is a fresh interpreter, and a worker also imports railmr (and loads its kernels) on
    its first run, seconds each. A test asks for the parts it needs (:meth:`ensure`); a part an
    earlier test killed is started again, so the tests pass in any order. Each worker is its
    own process (``--no-nanny``: a nanny is a second interpreter per worker that the tests
    would kill with it anyway)."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.scheduler: subprocess.Popen | None = None
        self.address = ""
        self.workers: list[subprocess.Popen] = []
        self.n = 0

    def ensure(self, workers: int) -> tuple[str, list[subprocess.Popen]]:
        """The scheduler's address and [scheduler, workers…], at least ``workers`` alive."""
        if self.scheduler is None or self.scheduler.poll() is not None:
            self.close()  # workers of a scheduler that is gone would only try to reconnect
            port = _free_port()
            self.address = f"tcp://127.0.0.1:{port}"
            self.scheduler = _spawn("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                                    log=self.logs / f"scheduler-{port}.log")
        self.workers = [w for w in self.workers if w.poll() is None]
        while len(self.workers) < workers:  # a worker retries until the scheduler is up
            self.n += 1
            self.workers.append(_spawn("worker", self.address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-nanny", "--no-dashboard", "--name", f"w{self.n}",
                                       log=self.logs / f"worker{self.n}.log"))
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(len(self.workers), timeout=60)
        return self.address, [self.scheduler, *self.workers]

    def close(self) -> None:
        for p in [self.scheduler, *self.workers] if self.scheduler is not None else self.workers:
            _stop(p)
        self.scheduler, self.workers = None, []


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    cluster = _Cluster(tmp_path_factory.mktemp("dask_logs"))
    yield cluster
    cluster.close()


def test_a_killed_worker_loses_no_run(dask_cluster, warm_railmr, tmp_path):
    address, procs = dask_cluster.ensure(workers=2)
    out = tmp_path / "out"
    args = ["sweep", "--duration", "2", "--engine", "mujoco",
            "--seeds", "1-8", "--no-progress", "--json", "--out", str(out), "--dask", address]
    sweep = warm_railmr.start(*args, cwd=ROOT)
    end = time.monotonic() + 120
    while not any(out.glob("runs/*/summary.json")):
        assert time.monotonic() < end and sweep.poll() is None, sweep.result(0).err if sweep.poll() else "timeout"
        time.sleep(0.1)
    _stop(procs[1])  # one worker killed mid-sweep
    done = sweep.result(300)
    stdout = done.out
    if done.rc != 0:  # the run the killed worker held may be reported lost: resumable
        assert done.rc == 1 and "lost" in done.err, done.err
        stdout = warm_railmr(*args, cwd=ROOT).out
    report = json.loads(stdout)
    assert report["missing"] == 0 and report["failed"] == 0
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert len(rows) == 8 and len({r.split(",")[0] for r in rows}) == 8
    assert all(",ok," in r for r in rows)
    assert len(list(out.glob("runs/*/summary.json"))) == 8


def test_the_scheduler_going_away_is_one_line(dask_cluster, warm_railmr, tmp_path):
    address, procs = dask_cluster.ensure(workers=1)
    out = tmp_path / "out"
    args = ["sweep", "--duration", "2", "--engine", "mujoco",
            "--seeds", "1-12", "--no-progress", "--out", str(out), "--dask", address]
    sweep = warm_railmr.start(*args, cwd=ROOT)
    end = time.monotonic() + 120
    while not any(out.glob("runs/*/summary.json")):
        assert time.monotonic() < end and sweep.poll() is None
        time.sleep(0.1)
    _stop(procs[0])  # the scheduler
    done = sweep.result(120)
    stderr = done.err
    lines = stderr.strip().splitlines()
    assert done.rc == 2 and len(lines) == 1 and "went away" in lines[0], stderr
    for path in out.glob("runs/*/summary.json"):
        assert json.loads(path.read_text())["status"] == "ok"  # finished runs kept, complete
    assert len((out / "results.csv").read_text().splitlines()) == 1 + 12


class _Client:
    """A stand-in Dask client whose status follows ``statuses`` (one per read)."""

    def __init__(self, *statuses: str) -> None:
        self._statuses = list(statuses)

    @property
    def status(self) -> str:
        return self._statuses.pop(0) if len(self._statuses) > 1 else self._statuses[0]


class _Clock:
    """``time`` for :mod:`railmr_mj.apps.sweep_dask`: ``sleep`` moves ``monotonic`` on at once
    (the waits are the logic under test, not their seconds)."""

    def __init__(self) -> None:
        self.now = 0.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


def test_a_closed_connection_is_the_scheduler_only_if_the_client_does_not_get_it_back(monkeypatch):
    """The race of the scheduler test above: a result fails with a closed connection while the
    client is still reconnecting. Only a client running again has its scheduler."""
    monkeypatch.setattr(sweep_dask, "time", _Clock())
    closed = ConnectionResetError("Connection reset by peer")
    assert not sweep_dask.scheduler_lost(_Client("running"), closed)  # a worker's connection
    assert not sweep_dask.scheduler_lost(_Client("connecting", "connecting", "running"), closed)
    assert sweep_dask.scheduler_lost(_Client("connecting"), closed)  # never back: gone
    assert sweep_dask.scheduler_lost(_Client("closed"), closed)
    assert sweep_dask.scheduler_lost(_Client("running"), RuntimeError("scheduler-connection-lost"))
