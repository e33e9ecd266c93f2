"""A sweep's files: per-run results, the folder's record of its sweeps, the results table.

One job: read and write ``<out>/runs/<id>/summary.json`` and ``error.json`` (atomically and
verified, :mod:`railmr_mj.apps.atomic_io`: an interrupted sweep loses at most the runs in
flight), decide from them which cases are finished, read back ``sweep.json``'s cases, and write
``results.csv`` and ``results.parquet`` (one row per case, one column per run parameter and per
registered metric; a table of full-vehicle runs also the ``model`` column).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from railmr_mj.analysis.metrics import METRICS, MetricValues
from railmr_mj.apps import atomic_io
from railmr_mj.apps.sweep_spec import Case, SweepSpec
from railmr_mj.jsonable import dumps

__all__ = ["atomic_write", "write_outcome", "read_json", "finished_summary", "table_row",
           "column_types", "has_model_column", "write_tables", "previous_cases", "run_folder", "is_finished",
           "MODEL_COLUMN"]


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically and verified (:mod:`railmr_mj.apps.atomic_io`)."""
    atomic_io.write_text(path, text)


def write_outcome(run_dir: Path, outcome: dict[str, Any]) -> None:
    if outcome["status"] == "ok":
        atomic_write(run_dir / "summary.json", dumps(outcome, indent=2) + "\n")
        try:
            (run_dir / "error.json").unlink()  # a stale failure of an earlier attempt
        except FileNotFoundError:
            pass
    else:
        atomic_write(run_dir / "error.json", dumps(outcome, indent=2) + "\n")


def read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``; None if absent, empty, truncated or not an object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def finished_summary(run_dir: Path, case: Case) -> dict[str, Any] | None:
    """The run's summary.json if it is a complete one of this case (else None: run again)."""
    data = read_json(run_dir / "summary.json")
    if data is None or data.get("status") != "ok" or data.get("run_id") != case.run_id:
        return None
    return data


def table_row(case: Case, run_dir: Path, out: Path, mode: str | None = None) -> dict[str, Any]:
    """The case's row of the results table; ``mode`` overrides the mode column's label (the
    comparison's ``passive-best`` rows run the registered mode ``passive``)."""
    summary = finished_summary(run_dir, case)
    error = None if summary is not None else read_json(run_dir / "error.json")
    row: dict[str, Any] = {"run_id": case.run_id}
    row["status"] = "ok" if summary else ("failed" if error else "missing")
    row["error"] = (f"{error.get('error_type', 'Error')}: {error.get('error', '')}" if error else None)
    row.update(case.run_parameters())
    if mode is not None:
        row["mode"] = mode
    # MetricValues: a summary.json of an older folder (dotted metric names) fills the same columns.
    values = MetricValues((summary or {}).get("metrics") or (summary or {}).get("rms", {}))
    for m in METRICS.values():
        row[m.column] = values.get(m.name)
    src = summary or error or {}
    row["wall_time_s"] = src.get("wall_time_s") if summary else (src.get("manifest") or {}).get("wall_time_s")
    row["run_dir"] = str(run_dir.relative_to(out))
    return row


_RUN_COLUMN_TYPES = {
    "run_id": "string", "status": "string", "error": "string", "mode": "string",
    "track": "string", "level": "float64", "level_label": "string", "speed_kmh": "float64", "seed": "int64",
    "duration": "float64", "engine": "string", "dt": "float64", "params": "string",
    "settle": "float64", "wheelset_input": "string", "sensor_noise": "float64",
    "damper": "string", "vehicle": "string",
}


MODEL_COLUMN = "model"  # the vehicle model of a row (Case.model), in tables of full-model runs
VERTICAL = "vertical"  # the model of a row without one (every run before the full model)


def column_types(model: bool = False) -> dict[str, str]:
    """Columns of results.csv/parquet: the run's parameters, then every registered metric
    (those of the full vehicle, empty in a vertical run's row, included: the registry's).
    ``model``: also the :data:`MODEL_COLUMN` after ``vehicle``, which a table has when it holds
    a run of another model than ``vertical`` (:func:`has_model_column`), so a vertical study's
    table keeps the columns it had."""
    runs = dict(_RUN_COLUMN_TYPES)
    if model:
        runs[MODEL_COLUMN] = "string"
    return {**runs, **{m.column: "float64" for m in METRICS.values()},
            "wall_time_s": "float64", "run_dir": "string"}


def has_model_column(rows: list[dict[str, Any]]) -> bool:
    """Whether a table of ``rows`` has the :data:`MODEL_COLUMN`: one of them is a run of another
    model than ``vertical`` (a row without the key is a vertical run's)."""
    return any(r.get(MODEL_COLUMN, VERTICAL) != VERTICAL for r in rows)


def write_tables(rows: list[dict[str, Any]], out: Path) -> tuple[Path, Path]:
    """results.csv and results.parquet from ``rows``, each atomic and verified (with the
    :data:`MODEL_COLUMN` when a row is of another model than ``vertical``)."""
    types = column_types(has_model_column(rows))
    rows = [{MODEL_COLUMN: VERTICAL, **r} if MODEL_COLUMN in types else r for r in rows]
    columns = tuple(types)
    csv_path, pq_path = out / "results.csv", out / "results.parquet"
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(columns)
    for r in rows:
        writer.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c])
                         for c in columns])
    atomic_io.write_text(csv_path, text.getvalue())
    schema = pa.schema([(c, getattr(pa, t)()) for c, t in types.items()])
    table = pa.Table.from_pylist([{c: r[c] for c in columns} for r in rows], schema=schema)
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    atomic_io.write_bytes(pq_path, buf.getvalue().to_pybytes(),
                          verify=lambda tmp: pq.read_metadata(tmp).num_rows == len(rows) or _bad(pq_path))
    return csv_path, pq_path


def _bad(path: Path) -> None:
    raise OSError(5, "the written table reads back with another number of rows", str(path))


def previous_cases(out: Path) -> list[Case]:
    """The cases of the sweeps already recorded in ``out/sweep.json`` (none if unreadable)."""
    old = read_json(out / "sweep.json") or {}
    try:
        if "cases" in old:
            return [Case.from_dict(d) for d in old["cases"]]
        if "spec" in old:  # written before sweep.json listed its cases
            return SweepSpec(**old["spec"]).cases()
    except (TypeError, ValueError, OSError):
        pass
    return []


def run_folder(out: Path, c: Case) -> Path:
    return out / "runs" / c.run_id


def is_finished(out: Path, c: Case, retry_failed: bool) -> bool:
    d = run_folder(out, c)
    return finished_summary(d, c) is not None or (not retry_failed and (d / "error.json").exists())
