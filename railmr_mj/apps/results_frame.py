"""A sweep's or a comparison's results table as a tidy pandas DataFrame (:func:`load_results`).

One job: read ``<folder>/results.parquet`` (or ``results.csv`` when the parquet file is absent)
into one row per run with typed columns (strings as pandas' ``string`` dtype, floats as
``float64``, the seed as ``int64``) and the units in ``df.attrs["units"]`` (column → unit
string, SI except ``speed_kmh``). The column names are the tables' (``Metric.column``: the
metric's name, ``comfort_car_wb_rms``, or the RMS set's prefixed one, ``rms_vertical``):
identifiers, so that they are also valid MATLAB field names and pandas attributes;
``df.attrs["metrics"]`` maps each metric column to its registered name.

In a comparison folder (one with ``compare.json``) the rows of the best passive damper carry
``mode = "passive-best"``; a folder written before that label was introduced (those rows said
``passive``) is relabelled here from ``compare.json``'s cases, so that a ``groupby("mode")``
never mixes them with the paper's Passive (csz = 80 kN·s/m).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from railmr_mj.analysis.metrics import METRICS
from railmr_mj.apps.compare_spec import PASSIVE_BEST
from railmr_mj.apps.sweep_files import MODEL_COLUMN, column_types
from railmr_mj.sim.runspec import RunSpec

__all__ = ["load_results", "frame_from_rows", "run_frame", "table_units", "ResultsError", "COMPARE_FILE",
           "RUN_OMITTED"]

COMPARE_FILE = "compare.json"

# Units of the run-parameter columns (the metric columns take their registered unit).
_PARAMETER_UNITS = {"level": "1", "speed_kmh": "km/h", "seed": "1", "duration": "s", "dt": "s",
                    "settle": "s", "sensor_noise": "m/s², rad/s²", "wall_time_s": "s"}

_PANDAS_TYPES = {"string": "string", "float64": "float64", "int64": "int64"}


class ResultsError(ValueError):
    """A folder that holds no results table (one-line message)."""


def table_units() -> dict[str, str]:
    """Unit of every numeric column of the results table (column → unit string)."""
    units = {c: u for c, u in _PARAMETER_UNITS.items() if c in column_types()}
    units.update({m.column: m.unit for m in METRICS.values()})
    return units


def _typed(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with the table's dtypes; a column the registry does not know (an old folder's, or
    a metric not registered in this process) becomes float when it is numeric, else string."""
    types = column_types(model=True)  # a full-model table's model column is a string
    out = {}
    for col in df.columns:
        kind = types.get(col)
        if kind is not None:
            out[col] = df[col].astype(_PANDAS_TYPES[kind])
            continue
        numeric = pd.to_numeric(df[col], errors="coerce")
        is_numeric = bool(numeric.notna().sum() == df[col].notna().sum())
        out[col] = numeric.astype("float64") if is_numeric else df[col].astype("string")
    return pd.DataFrame(out, index=pd.RangeIndex(len(df)))


def _with_attrs(df: pd.DataFrame) -> pd.DataFrame:
    units = table_units()
    df.attrs["units"] = {c: units[c] for c in df.columns if c in units}
    df.attrs["metrics"] = {m.column: m.name for m in METRICS.values() if m.column in df.columns}
    return df


def frame_from_rows(rows: list[Mapping[str, Any]]) -> pd.DataFrame:
    """The typed DataFrame of results-table rows (dicts with the columns of
    :func:`railmr_mj.apps.sweep_files.column_types`, or a subset of them)."""
    df = pd.DataFrame.from_records([dict(r) for r in rows]) if rows else pd.DataFrame(
        {c: pd.Series(dtype=_PANDAS_TYPES[t]) for c, t in column_types().items()})
    return _with_attrs(_typed(df))


RUN_OMITTED = ("run_id", "status", "error", "run_dir")  # a sweep's bookkeeping, not a run's


def run_frame(spec: RunSpec, speed_m_s: float, metrics: Mapping[str, float], wall_time_s: float) -> pd.DataFrame:
    """The one-row table of a ``railmr run``: a sweep row's columns but its bookkeeping
    (:data:`RUN_OMITTED`); ``speed_kmh`` is the speed used (``speed_m_s``, m/s, × 3.6) and
    ``level`` the resolved one; a full-model run's also has the ``model`` column, as its sweep
    row would."""
    row: dict[str, Any] = {
        "mode": spec.mode, "track": spec.track, "level": spec.resolved_level(),
        "speed_kmh": 3.6 * speed_m_s, "seed": spec.seed, "duration": spec.duration,
        "engine": spec.engine, "dt": spec.dt, "params": spec.params, "settle": spec.settle,
        "wheelset_input": spec.wheelset_input, "sensor_noise": spec.sensor_noise,
        "damper": spec.damper, "vehicle": spec.vehicle, MODEL_COLUMN: spec.model}
    row.update({m.column: metrics.get(m.name) for m in METRICS.values()})
    row["wall_time_s"] = wall_time_s
    columns = [c for c in column_types(model=spec.model != "vertical") if c not in RUN_OMITTED]
    return frame_from_rows([{c: row.get(c) for c in columns}])


def _passive_best_ids(folder: Path) -> set[str]:
    """Run ids of the best-passive-damper rows listed in a comparison's compare.json."""
    try:
        data = json.loads((folder / COMPARE_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return set()
    return {c["run_id"] for c in data.get("cases", []) if c.get("controller") == PASSIVE_BEST}


def load_results(folder: str | Path) -> pd.DataFrame:
    """The results of a ``railmr sweep`` or ``railmr compare`` folder, one row per run.

    Parameters
    ----------
    folder : path
        The command's ``--out`` folder (it holds ``results.parquet`` and ``results.csv``).

    Returns
    -------
    pandas.DataFrame
        The columns of the results table: the run's parameters (``run_id``, ``status``,
        ``mode``, ``track``, ``level``, ``speed_kmh`` in km/h, ``seed``, ``duration`` in s, …),
        every registered metric (SI; NaN for a failed or missing run), ``wall_time_s`` and
        ``run_dir``. ``df.attrs["units"]`` gives each numeric column's unit,
        ``df.attrs["metrics"]`` each metric column's registered name. In a comparison the
        best passive damper's rows have ``mode == "passive-best"``.

    Raises
    ------
    ResultsError
        If the folder has neither results table.
    """
    folder = Path(folder)
    parquet, csv = folder / "results.parquet", folder / "results.csv"
    if parquet.is_file():
        raw = pd.read_parquet(parquet)
    elif csv.is_file():
        raw = pd.read_csv(csv, keep_default_na=False, na_values=[""])
    else:
        raise ResultsError(f"{folder}: no results.parquet or results.csv (not a sweep or compare folder)")
    df = _typed(raw)
    if "mode" in df.columns and (folder / COMPARE_FILE).is_file():
        best = df["run_id"].isin(_passive_best_ids(folder))
        df.loc[best, "mode"] = PASSIVE_BEST  # folders written before the label (rows said "passive")
    return _with_attrs(df)
