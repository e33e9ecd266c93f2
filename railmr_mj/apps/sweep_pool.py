"""A sweep's local backend: a process pool of forkserver workers (:mod:`railmr_mj.forkserver`).

One job: run batches of cases (:mod:`railmr_mj.apps.sweep_batch`) on worker processes and hand
each case's outcome to ``on_done`` (or each case of a batch whose worker died to ``on_lost``)
in this process, which writes the files; stop the workers at
once on Ctrl-C, SIGTERM or SIGHUP; end a worker whose sweep process is gone.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading
import time

import numba
from tqdm import tqdm

from railmr_mj import forkserver
from railmr_mj.apps.sweep_batch import execute_cases
from railmr_mj.apps.sweep_spec import Case

__all__ = ["run_pool"]


def _init_worker(pid: int, threads: int, period: float = 1.0) -> None:
    """Worker initializer: end this worker once the sweep's process ``pid`` is gone (however
    it ended, even SIGKILL), rather than run on as an orphan. tqdm gets a thread lock: its
    default multiprocessing lock is a named semaphore that a killed worker would leak (and
    the resource tracker report at exit). A batch steps its runs on ``threads`` threads: the
    workers together then use the cores once, not once each (no result depends on it)."""
    tqdm.set_lock(threading.RLock())
    numba.set_num_threads(threads)

    def watch() -> None:
        while True:
            time.sleep(period)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # pid reused by another user's process: ours is gone
                os._exit(1)

    threading.Thread(target=watch, name="railmr-parent-watch", daemon=True).start()


def _stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Kill the pool's workers (their runs in flight are lost) and wait for them to end."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        try:
            proc.terminate()
        except (OSError, AttributeError):
            pass
    for proc in procs:
        proc.join(timeout=5)
    # With its workers gone the pool's manager thread ends at once; waiting for it releases
    # the queues' semaphores (no resource_tracker warning about leaked objects at exit).
    pool.shutdown(wait=True, cancel_futures=True)


def run_pool(jobs: list[list[Case]], workers: int, on_done, on_lost) -> None:
    """Run each batch of ``jobs`` on one of ``workers`` processes; outcomes as batches end."""
    threads = max(1, min(numba.config.NUMBA_NUM_THREADS, (os.cpu_count() or 1) // workers))
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=forkserver.context(),
                                  initializer=_init_worker, initargs=(os.getpid(), threads))
    try:
        futures = {pool.submit(execute_cases, [c.to_dict() for c in job]): job for job in jobs}
        for fut in cf.as_completed(futures):
            job = futures[fut]
            try:
                outcomes = fut.result()
            except Exception as exc:  # the worker died (not a run's own failure)
                for case in job:
                    on_lost(case, exc)
            else:
                for case, outcome in zip(job, outcomes):
                    on_done(case, outcome)
    except BaseException:  # Ctrl-C, SIGTERM, SIGHUP (railmr_mj.apps.signals), a write error
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
