"""A sweep's Dask backend: a ``distributed.LocalCluster`` or a running scheduler.

One job: map batches of cases (:mod:`railmr_mj.apps.sweep_batch`, one task each) over the
cluster's workers, hand each case's outcome to ``on_done`` (each case of a lost task to
``on_lost``) in this process, which writes the files, and tell a lost scheduler (the
sweep ends with a one-line ConnectionError, its finished runs kept) from a lost task.
"""

from __future__ import annotations

import logging
import time

from railmr_mj.apps.dask_task import execute_cases
from railmr_mj.apps.sweep_spec import Case

__all__ = ["run_dask", "scheduler_lost", "RECONNECT_WAIT"]


RECONNECT_WAIT = 5.0  # s a Dask client may take to get its scheduler back before the sweep calls it gone


def _key(job: list[Case]) -> str:
    """A task's key: a single run's as before batches (``railmr-run-<id>``), a batch's by its
    first run (every run is in one batch) and its size."""
    first = job[0].run_id
    return f"railmr-run-{first}" if len(job) == 1 else f"railmr-batch-{first}-{len(job)}"


def run_dask(jobs: list[list[Case]], address: str, on_done, on_lost) -> None:
    # Imported here, not at the top: distributed costs ~1 s of start-up that every other
    # command (and every pool worker) would pay; it imports nothing of railmr.
    from distributed import Client, LocalCluster, as_completed

    # The client logs its reconnection attempts (with tracebacks) when the scheduler goes
    # away; the sweep reports that itself, in one line.
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        futures = client.map(execute_cases, [[c.to_dict() for c in job] for job in jobs], pure=False,
                             key=[_key(job) for job in jobs])
        batch = {f.key: job for f, job in zip(futures, jobs)}
        for fut in as_completed(futures):
            try:
                outcomes = fut.result()
            except Exception as exc:  # a worker died or the task was lost
                if scheduler_lost(client, exc):
                    _quiet_distributed()
                    raise ConnectionError(f"the Dask scheduler {address} went away during the sweep; "
                                          "the finished runs are kept: run the same command again "
                                          "to resume") from None
                for case in batch[fut.key]:
                    on_lost(case, exc)
            else:
                for case, outcome in zip(batch[fut.key], outcomes):
                    on_done(case, outcome)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def scheduler_lost(client, exc: BaseException) -> bool:
    """True if ``exc`` came from losing the scheduler (not one task or worker).

    A task's result can fail with a closed connection before the client has noticed that the
    scheduler is gone; the client then tries to reconnect ("connecting"). Only a client that is
    running again within :data:`RECONNECT_WAIT` still has its scheduler."""
    if "scheduler-connection-lost" in str(exc):
        return True
    time.sleep(0.5)  # the client notices a closed connection within this
    end = time.monotonic() + RECONNECT_WAIT
    while client.status == "connecting" and time.monotonic() < end:
        time.sleep(0.1)
    return client.status != "running"


def _quiet_distributed() -> None:
    """No log lines (nor their tracebacks) from a client whose scheduler is gone."""
    for name in ("distributed", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
