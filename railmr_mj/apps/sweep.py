"""Batch grid runs: a cartesian product of scenarios on a local process pool or a Dask cluster.

A :class:`SweepSpec` lists speeds (km/h), tracks, levels, modes and seeds, plus one duration,
engine, step and parameter file; :meth:`SweepSpec.cases` expands the grid into :class:`Case`
objects. Each case has a stable id (hash of everything that determines its result, including
the *values* of the parameter file and of a CSV track) and its own directory
``<out>/runs/<id>/``. When a run ends, the coordinating process writes ``summary.json`` (RMS
table, run parameters, manifest with the ``railmr run`` command that replays it) or, if the
run raised (``SimulationDiverged`` or anything else), ``error.json``; both atomically (temp file
+ ``os.replace``, read back before the rename), so an interrupted sweep loses at most the
runs in flight. Runs whose ``summary.json`` is a complete one of the case are skipped on the
next call (an empty or truncated one runs again). At the end ``<out>/results.csv`` and
``<out>/results.parquet`` are rewritten from the per-run files, one row per case of this
spec and of the sweeps run into the same folder before (``sweep.json`` lists them).

A spec has one vehicle model (``model``: ``vertical``, the default, or ``full``, the full vehicle
with lateral dynamics, docs/lateral.md): it is in every case's id and replay command, and a
table holding full-vehicle runs gains a ``model`` column beside the lateral metrics' values (a
vertical sweep's table is what it was). A spec listing several models is refused in one line.

A case runs exactly what ``railmr run`` with its replay command runs (the same loading,
track, controller and Scenario), so results are bit-identical whichever backend runs them:
every random input is drawn from the case's own seed, nothing from global state.
"""

from __future__ import annotations

# The sweep API lives here; each job has its module: one case (sweep_case), the files
# (sweep_files), the backends (sweep_pool, sweep_dask), the driver (sweep_run) and the command
# line (sweep_cli). The names below are re-exported from them, unchanged.
from railmr_mj.apps.sweep_case import execute_case, replay, simulate_case
from railmr_mj.apps.sweep_cli import add_arguments, cmd_sweep, spec_from_args
from railmr_mj.apps.sweep_files import column_types
from railmr_mj.apps.sweep_run import MAX_WORKERS_PER_CORE, SweepReport, preflight, run_cases, run_sweep
from railmr_mj.apps.sweep_spec import ENGINES, SPEC_KEYS, Case, SweepError, SweepSpec, valid_modes

__all__ = [
    "SweepError",
    "SweepSpec",
    "Case",
    "SweepReport",
    "run_sweep",
    "execute_case",
    "replay",
    "simulate_case",
    "add_arguments",
    "cmd_sweep",
    "valid_modes",
    "SPEC_KEYS",
    "column_types",
    "run_cases",
    "preflight",
    "spec_from_args",
    "ENGINES",
    "MAX_WORKERS_PER_CORE",
]
