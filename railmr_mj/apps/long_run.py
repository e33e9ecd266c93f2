"""``railmr run --chunk S``: a long run in bounded memory, its metrics and its series streamed.

One job: drive a chunked run (``railmr_mj/sim/chunked_run.py``) and hand each chunk to the
incremental metrics (``railmr_mj/analysis/running_metrics.py``) and, with ``--out``, to
``timeseries.arrow`` (``railmr_mj/apps/series_stream.py``), then let the chunk go. What a
whole run keeps in memory (every array of every step, 0.7 kB per step) becomes one chunk's
arrays, the filters' states and the running windows' tails (docs/performance.md, "Long runs").
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import NamedTuple

from railmr_mj.analysis.running_metrics import RunningMetrics, start_row
from railmr_mj.apps.series_stream import SERIES_FILE, open_stream
from railmr_mj.metric_registry import MetricValues
from railmr_mj.sim import chunked_run
from railmr_mj.sim.scenario import Result, Scenario

__all__ = ["LongRun", "run_long", "SERIES"]

SERIES = ("t", "q", "qd", "qdd", "passenger", "deflection", "deflection_rate", "force",
          "force_desired", "voltage_command", "voltage", "rails")
"""The arrays of ``timeseries.npz`` (``cli.SERIES``, this tuple) and their order in
``timeseries.arrow``."""


class LongRun(NamedTuple):
    """A finished chunked run: ``metrics`` as ``Result.metrics(t_start)`` of the whole run
    (within 1e-9 relative), ``last`` the last chunk's Result (``meta``; ``wall_time`` the
    engine's time of the whole run, s), ``rows`` the run's samples, ``digest`` the SHA-256 of
    ``timeseries.arrow`` (None without ``--out``)."""

    metrics: MetricValues
    last: Result
    rows: int
    digest: str | None


def run_long(sc: Scenario, t_start: float, seconds: float = chunked_run.CHUNK_SECONDS,
             out: Path | None = None, decimate: int = 1, progress: bool = False) -> LongRun:
    """Run ``sc`` in chunks of ``seconds`` (s); with ``out``, write ``out/timeseries.arrow``
    (every ``decimate``-th row). Raises ValueError for a scenario that is not chunked
    (``chunked_run.refusal``), OSError (naming the file) when the series cannot be written."""
    floor = sc.params.flexible_car_body.modes > 0
    series = SERIES + (("floor",) if floor else ())
    metrics = RunningMetrics(sc.dt, start_row(t_start, sc.dt, sc.n_steps + 1), floor=floor)
    stream_cm = (open_stream(out / SERIES_FILE, series, decimate) if out is not None
                 else contextlib.nullcontext())
    last, rows = None, 0
    with stream_cm as stream:
        for chunk in chunked_run.chunks(sc, seconds, progress):
            r = chunk.result
            metrics.add(r.qdd, r.passenger, r.force, r.deflection, r.deflection_rate,
                        r.force_desired, r.floor)
            if stream is not None:
                stream.append(chunk.row0, {name: getattr(r, name) for name in series})
            last, rows = r, chunk.row0 + len(r.t)
    return LongRun(metrics.values(), last, rows, None if stream is None else stream.digest)
