"""Helpers of the hostile suite: a warm ``railmr`` runner (tests/hostile_server.py), the
one-line-error assertion, and fingerprints of finished results (to prove nothing was lost)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]


def env() -> dict[str, str]:
    """The environment of a ``railmr`` subprocess: this checkout first on the path."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    e.pop("RAILMR_TRACEBACK", None)
    return e


@dataclass
class Proc:
    rc: int
    out: str
    err: str


class Runner:
    """Runs ``railmr`` argvs in forked children of one warm server process."""

    def __init__(self, scratch: Path) -> None:
        self.scratch = scratch
        self.n = 0
        self.started: list[Started] = []  # killed at close if a failed test left one running
        self.proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "hostile_server.py")],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env(), cwd=scratch)

    def __call__(self, *argv: str, cwd: Path | None = None, umask: int | None = None,
                 fsize: int | None = None) -> Proc:
        """Run ``railmr argv`` in ``cwd``, optionally with a ``umask`` and a file-size limit of
        ``fsize`` bytes (a full disk: tests/hostile_server.py)."""
        req = self._request(argv, cwd, umask, fsize)
        rc = self._send(req)
        return self._proc(req, rc)

    def concurrently(self, *argvs: list[str], cwd: Path | None = None) -> list[Proc]:
        """Run several ``railmr argv`` at the same time, each in its own forked process (forked
        together, waited for together): what processes racing for one folder see."""
        reqs = [self._request(argv, cwd, None, None) for argv in argvs]
        return [self._proc(req, rc) for req, rc in zip(reqs, self._send({"batch": reqs}))]

    def start(self, *argv: str, cwd: Path | None = None) -> "Started":
        """Start ``railmr argv`` in a forked child and return at once: for a test that signals
        the command while it runs (:class:`Started`)."""
        req = self._request(argv, cwd, None, None)
        started = Started(self, req, self._send({"start": req}, "pid"))
        self.started.append(started)
        return started

    def _request(self, argv, cwd, umask, fsize) -> dict:
        self.n += 1
        out, err = self.scratch / f"{self.n}.out", self.scratch / f"{self.n}.err"
        return {"argv": [str(a) for a in argv], "cwd": str(cwd or self.scratch),
                "stdout": str(out), "stderr": str(err), "umask": umask, "fsize": fsize}

    def _send(self, req: dict, key: str = "rc"):
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "the hostile server died"
        return json.loads(line)[key]

    @staticmethod
    def _proc(req: dict, rc: int) -> Proc:
        return Proc(rc, Path(req["stdout"]).read_text(errors="replace"),
                    Path(req["stderr"]).read_text(errors="replace"))

    def close(self) -> None:
        for started in self.started:  # a test that failed before its wait: no orphan pools
            if started.poll() is None:
                started.kill_tree()
                started.wait(30.0, check=False)
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


class Started:
    """A ``railmr`` command running in a child of the warm server (:meth:`Runner.start`), with
    the part of ``subprocess.Popen`` the signal tests use. The child is the server's, so the
    server waits for it (:meth:`wait`); ``pid`` is the command's own process, the one to signal."""

    def __init__(self, runner: Runner, req: dict, pid: int) -> None:
        self.runner, self.req, self.pid = runner, req, pid
        self.returncode: int | None = None

    def send_signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def kill_tree(self) -> None:
        """SIGKILL to the command and every process it started (its pool, its forkserver)."""
        try:
            parent = psutil.Process(self.pid)
            family = parent.children(recursive=True)
        except psutil.NoSuchProcess:
            return
        for proc in [*family, parent]:
            with contextlib.suppress(psutil.NoSuchProcess):
                proc.kill()

    def poll(self) -> int | None:
        """The exit code if the command has ended, else None."""
        return self.wait(0.0, check=False)

    def wait(self, timeout: float, check: bool = True) -> int | None:
        """The exit code once the command has ended (negative: killed by that signal); fails
        the test if it still runs after ``timeout`` seconds (unless not ``check``)."""
        if self.returncode is None:
            self.returncode = self.runner._send({"wait": self.pid, "timeout": timeout})
        assert self.returncode is not None or not check, f"railmr {self.req['argv']} still runs after {timeout} s"
        return self.returncode

    def result(self, timeout: float) -> Proc:
        """Its exit code, stdout and stderr once it has ended (within ``timeout`` seconds)."""
        return self.runner._proc(self.req, self.wait(timeout))


def assert_one_line(proc: Proc, code: int = 2, words: str | None = None) -> str:
    """Exit ``code``, exactly one stderr line starting 'railmr', no traceback, no stdout noise."""
    lines = proc.err.strip().splitlines()
    assert proc.rc == code, (proc.rc, proc.err[-2000:])
    assert "Traceback" not in proc.err and "Exception ignored" not in proc.err, proc.err[-2000:]
    assert len(lines) == 1 and lines[0].startswith("railmr"), proc.err[-2000:]
    assert len(lines[0]) < 800, f"message of {len(lines[0])} characters"
    if words is not None:
        assert words in lines[0], lines[0]
    return lines[0]


def fingerprint(folder: Path) -> dict[str, str]:
    """SHA-256 of every non-hidden file under ``folder`` (the finished results)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and not p.name.startswith(".")}


def csv_track(path: Path, length: float = 200.0, spacing: float = 0.25, header: str | None = None) -> Path:
    """A smooth measured track (CSV) of ``length`` m, rows every ``spacing`` m."""
    lines = [header or "distance_m,z_right_m,z_left_m"]
    n = int(length / spacing) + 1
    for i in range(n):
        s = i * spacing
        lines.append(f"{s!r},{1e-3 * ((i * 7) % 5 - 2) / 2!r},{1e-3 * ((i * 3) % 5 - 2) / 2!r}")
    path.write_text("\n".join(lines) + "\n")
    return path
