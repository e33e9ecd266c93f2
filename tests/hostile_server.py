"""A process that runs ``railmr`` command lines, each in its own forked process.

The hostile suite (tests/test_hostile.py) sends one JSON request a line on stdin:
``{"argv": [...], "cwd": DIR, "stdout": FILE, "stderr": FILE}`` (optionally ``"umask": N`` and
``"fsize": BYTES``, a file-size limit that makes writes past it fail as on a full disk); each
runs in a child forked
from this warm process (the simulation stack imported and compiled once), with its own file
descriptors 1 and 2 and exit status, as ``python -m railmr_mj.apps.cli`` would have: an
exception escaping ``main`` prints its traceback and exits 1. The reply is ``{"rc": N}``.
A request ``{"batch": [REQUEST, ...]}`` forks one child per request at once (they run
concurrently, each its own process) and replies ``{"rc": [N, ...]}`` when all have ended.
A request ``{"start": REQUEST}`` forks its child and replies ``{"pid": PID}`` at once, for a
test that signals the command while it runs; ``{"wait": PID, "timeout": SECONDS}`` replies
``{"rc": N}`` when that child has ended, or ``{"rc": null}`` if it is still running after the
timeout (0: a poll).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import sys
import time
import traceback


def _child(req: dict, main) -> None:
    os.chdir(req["cwd"])
    for fd, name in ((1, "stdout"), (2, "stderr")):
        target = os.open(req[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(target, fd)
        os.close(target)
    if req.get("umask") is not None:
        os.umask(req["umask"])
    if req.get("fsize") is not None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (req["fsize"], req["fsize"]))
    sys.argv = ["railmr", *req["argv"]]
    try:
        rc = main(req["argv"])
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    except BaseException:  # what the interpreter would print
        traceback.print_exc()
        rc = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(rc if isinstance(rc, int) else 1)


def _wait(pid: int, timeout: float) -> int | None:
    """The exit code of the started child ``pid`` once it has ended (negative: killed by that
    signal, as ``subprocess``), or None while it still runs after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() >= end:
            return None
        time.sleep(0.02)


def serve() -> None:
    from railmr_mj.apps.cli import main

    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1), os.dup(2)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:  # warm-up: the compiled kernels of both engines live in this process from now on
        main(["run", "--duration", "0.05", "--settle", "0", "--json"])
        main(["run", "--duration", "0.05", "--settle", "0", "--json", "--engine", "mujoco", "--mode", "semiactive"])
    finally:
        sys.stdout.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
    protocol = os.fdopen(saved[0], "w")
    for line in sys.stdin:
        req = json.loads(line)
        if "wait" in req:
            reply = {"rc": _wait(req["wait"], req["timeout"])}
        elif "start" in req:
            pid = os.fork()
            if pid == 0:
                _child(req["start"], main)
            reply = {"pid": pid}
        else:
            reply = None
        if reply is not None:
            protocol.write(json.dumps(reply) + "\n")
            protocol.flush()
            continue
        batch = req.get("batch", [req])
        pids = []
        for one in batch:  # all forked before any is waited for: they run at the same time
            pid = os.fork()
            if pid == 0:
                _child(one, main)
            pids.append(pid)
        rcs = [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in pids]
        protocol.write(json.dumps({"rc": rcs if "batch" in req else rcs[0]}) + "\n")
        protocol.flush()


if __name__ == "__main__":
    serve()
