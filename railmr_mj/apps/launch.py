"""The ``railmr`` entry point: start the pools' forkserver, then run the command line.

A command that may run a process pool (:data:`POOL_COMMANDS`, unless ``--workers 1`` or
``--dask``) starts the forkserver (``railmr_mj/forkserver.py``) first, so that the server
imports and warms up while this process imports the same stack (about 1 s) instead of after.
It also runs numpy's BLAS on one thread unless ``OPENBLAS_NUM_THREADS`` is set.
"""

from __future__ import annotations

import os
import sys

from railmr_mj import forkserver, numba_cache

__all__ = ["main", "POOL_COMMANDS"]

POOL_COMMANDS = frozenset({"sweep", "compare", "reproduce"})


def may_use_pool(argv: list[str]) -> bool:
    """Whether ``railmr argv`` may start local worker processes."""
    if not argv or argv[0] not in POOL_COMMANDS or "--dask" in argv or (os.cpu_count() or 1) < 2:
        return False
    for i, a in enumerate(argv):
        value = a.split("=", 1)[1] if a.startswith("--workers=") else (
            argv[i + 1] if a == "--workers" and i + 1 < len(argv) else None)
        if value is not None and value.strip() == "1":
            return False
    return True


def main() -> int:
    argv = sys.argv[1:]
    # One BLAS thread unless the user says otherwise, set before numpy loads OpenBLAS: the
    # vehicle's matrices are small, so BLAS threads only contend (a 10 s full-vehicle run 0.054
    # against 0.102 s of wall time, docs/performance.md), and pool workers inherit it.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    numba_cache.configure()  # first: before the server starts and before any kernel is imported
    if may_use_pool(argv):
        forkserver.start()
    from railmr_mj.apps import cli  # after the server's start: this import is the second it overlaps

    return cli.main(argv)
