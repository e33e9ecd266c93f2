"""The summary's own series of a recording: running Wb RMS and the difference to the first run.

One job: from the Wb-weighted vertical accelerations (the weighting of
:mod:`railmr_mj.analysis.weighting`, as the recording's ``comfort/<location>/wb``), log per run
``comfort/<location>/wb_running_rms`` — the RMS from the settle time to t, whose last value is
the ``wb_rms`` that ``railmr run`` reports — and, for every run of a comparison after the first,
``comfort/<location>/wb_difference`` (run − first run), named after the run's mode label and in
its colour. It reads the Results only.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import rerun as rr

from railmr_mj.analysis import comfort, weighting
from railmr_mj.apps.recording_entities import DIFFERENCE, RUNNING_RMS
from railmr_mj.sim.scenario import Result
from railmr_mj.vocabulary import TIMELINE

__all__ = ["wb_signals", "running_rms_from", "log_summary_series"]


def wb_signals(result: Result) -> dict[str, np.ndarray]:
    """{location: Wb-weighted vertical acceleration (m/s²)} of the whole run, filters from rest."""
    return {loc: weighting.apply("Wb", a, result.dt) for loc, a in comfort.result_signals(result).items()}


def running_rms_from(wb: np.ndarray, start: int) -> np.ndarray:
    """RMS of ``wb[start:k+1]`` for every k ≥ start (m/s²): the RMS so far from the settle time."""
    sq = np.cumsum(np.square(wb[start:]))
    return np.sqrt(sq / np.arange(1, sq.size + 1))


def _send(rec: Any, ent: str, t: np.ndarray, values: np.ndarray, name: str,
          color: tuple[int, int, int, int]) -> None:
    rec.log(ent, rr.SeriesLines(names=name, colors=[color]), static=True)
    rec.send_columns(ent, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def log_summary_series(recs: Sequence[Any], results: Sequence[Result], labels: Sequence[str],
                       colors: Sequence[tuple[int, int, int, int]], t_start: float) -> None:
    """Log the summary series of each run through its stream (or run prefix) ``recs[i]``.

    The first run is the reference of the differences; ``t_start`` (s) the settle time."""
    ref = wb_signals(results[0])
    for i, (rec, res) in enumerate(zip(recs, results)):
        t = np.asarray(res.t, dtype=float)
        start = res.window(t_start).start
        wb = ref if i == 0 else wb_signals(res)
        for loc, w in wb.items():
            _send(rec, f"comfort/{loc}/{RUNNING_RMS}", t[start:], running_rms_from(w, start), labels[i], colors[i])
            if i > 0:
                _send(rec, f"comfort/{loc}/{DIFFERENCE}", t, w - ref[loc], f"{labels[i]} − {labels[0]}",
                      colors[i])
