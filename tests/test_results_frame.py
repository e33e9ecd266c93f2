"""Results as DataFrames: ``load_results``, the API's ``sweep``/``compare``, the exports, and the
best passive damper's rows labelled ``passive-best`` (issue 28 item 3)."""

from __future__ import annotations

import json
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import scipy.io

import railmr_mj as rm
from railmr_mj.analysis.metrics import METRICS
from railmr_mj.apps.cli import main
from railmr_mj.apps.results_frame import ResultsError
from railmr_mj.apps.sweep_files import column_types

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["sweep", "--modes", "passive,skyhook", "--seeds", "1,2", "--duration", "2", "--engine",
         "analytic", "--workers", "1", "--no-progress"]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    assert main(SWEEP + ["--out", str(out), "--export", "mat", "--export", "csv"]) == 0
    return out


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    df = rm.compare("passive,skyhook", out, seeds="1,2", duration=2, workers=1)
    return out, df


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    args = ["run", "--mode", "skyhook", "--duration", "2", "--out", str(out),
            "--export", "csv", "--export", "parquet", "--export", "mat"]
    assert main(args) == 0
    return out


def test_pandas_is_a_declared_dependency():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(re.match(r"pandas\b", d) for d in deps) and any(re.match(r"pyarrow\b", d) for d in deps)


def test_the_api_names_are_public():
    for name in ("load_results", "sweep", "compare"):
        assert name in rm.__all__ and callable(getattr(rm, name))
    assert rm.load_results.__module__ == "railmr_mj.apps.results_frame"


def test_load_results_of_a_sweep_is_typed_with_units(swept):
    df = rm.load_results(swept)
    assert len(df) == 4 and list(df.columns) == list(column_types())
    assert (df["status"] == "ok").all()
    for col, kind in column_types().items():
        assert str(df[col].dtype) == kind, col  # "string" is pandas' StringDtype
    assert isinstance(df["mode"].dtype, pd.StringDtype) and df["error"].isna().all()
    units = df.attrs["units"]
    assert units["comfort_car_wb_rms"] == "m/s²" and units["speed_kmh"] == "km/h"
    assert units["rms_damper_force"] == "N" and units["duration"] == "s"
    assert df.attrs["metrics"]["comfort_car_wb_rms"] == "comfort_car_wb_rms"  # name = column
    assert sorted(df["mode"].unique()) == ["passive", "skyhook"]
    # The numbers are the runs' own summary.json values, bit for bit.
    for _, row in df.iterrows():
        summary = json.loads((swept / row["run_dir"] / "summary.json").read_text())
        for m in METRICS.values():
            # A metric that does not apply (a rigid run's floor positions) is absent: NaN.
            got, want = row[m.column], summary["metrics"].get(m.name)
            assert (np.isnan(got) if want is None else got == want), m.name


def test_results_parquet_and_csv_read_back_to_the_same_frame(swept):
    df = rm.load_results(swept)
    from_parquet = pd.read_parquet(swept / "results.parquet")
    assert len(from_parquet) == 4 and pd.api.types.is_string_dtype(from_parquet["mode"].dtype)
    pd.testing.assert_frame_equal(from_parquet.astype(df.dtypes.to_dict()), df, check_exact=True)
    from_csv = pd.read_csv(swept / "results.csv", keep_default_na=False, na_values=[""])
    pd.testing.assert_frame_equal(from_csv.astype(df.dtypes.to_dict()), df, check_exact=True)


def test_a_csv_only_folder_loads_too_and_an_empty_one_is_refused(swept, tmp_path):
    shutil.copy(swept / "results.csv", tmp_path / "results.csv")
    pd.testing.assert_frame_equal(rm.load_results(tmp_path), rm.load_results(swept), check_exact=True)
    with pytest.raises(ResultsError, match="no results.parquet or results.csv"):
        rm.load_results(tmp_path / "nothing")


def test_every_column_is_an_identifier():
    """One separator, ``_``: valid pandas attributes and MATLAB field names (≤ 63 characters)."""
    for col in column_types():
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,62}", col), col


def test_sweep_exports_a_mat_file_with_the_table_and_its_units(swept, capsys):
    df = rm.load_results(swept)
    mat = scipy.io.loadmat(swept / "results.mat", squeeze_me=True)
    results, units = mat["results"], mat["units"]
    assert set(results.dtype.names) == set(df.columns)
    for col in df.columns:
        got = results[col][()]
        if pd.api.types.is_string_dtype(df[col].dtype):
            # A missing string is MATLAB's '' (0×0 char), which loadmat reads as an empty array.
            assert [str(x) if np.size(x) else "" for x in np.atleast_1d(got)] == df[col].fillna("").tolist(), col
        else:
            np.testing.assert_array_equal(np.atleast_1d(got), df[col].to_numpy(dtype=float), err_msg=col)
    assert str(units["comfort_car_wb_rms"][()]) == "m/s²"


def test_the_api_sweep_returns_the_command_line_table(swept, tmp_path):
    df = rm.sweep(tmp_path, modes="passive,skyhook", seeds="1,2", duration=2, engine="analytic", workers=1)
    want = rm.load_results(swept)
    same = [c for c in want.columns if c not in ("wall_time_s",)]
    pd.testing.assert_frame_equal(df[same], want[same], check_exact=True)


@pytest.mark.slow
def test_compare_labels_the_best_passive_damper_passive_best(compared):
    out, df = compared
    assert sorted(df["mode"].unique()) == ["passive", "passive-best", "passive-on", "skyhook"]
    by_mode = df.groupby("mode")["comfort_car_wb_rms"].agg(["count", "mean"])
    assert by_mode.loc["passive-best", "count"] == 2 and by_mode.loc["passive", "count"] == 2
    # The paper's Passive (80 kN·s/m) and the best viscous damper are different runs and numbers.
    assert by_mode.loc["passive-best", "mean"] < by_mode.loc["passive", "mean"]
    best = df[df["mode"] == "passive-best"]
    assert best["params"].str.contains("passive-best").all()
    assert not df[df["mode"] == "passive"]["params"].str.contains("passive-best", na=False).any()
    # The tables on disk say so too, and the runs keep their registered mode.
    assert (pd.read_csv(out / "results.csv")["mode"] == "passive-best").sum() == 2
    for run_dir in best["run_dir"]:
        assert json.loads((out / run_dir / "summary.json").read_text())["run"]["mode"] == "passive"
    cases = json.loads((out / "compare.json").read_text())["cases"]
    ids = {c["run_id"] for c in cases if c["controller"] == "passive-best"}
    assert ids == set(best["run_id"])
    md = (out / "compare.md").read_text()
    assert "| Passive, best viscous csz |" in md and "| Passive |" in md


@pytest.mark.slow
def test_an_old_compare_folder_is_relabelled_on_load(compared, tmp_path):
    out, df = compared
    old = tmp_path / "old"
    old.mkdir()
    shutil.copy(out / "compare.json", old / "compare.json")
    table = pq.read_table(out / "results.parquet").to_pandas()
    table.loc[table["mode"] == "passive-best", "mode"] = "passive"  # as written before the label
    pq.write_table(pa.Table.from_pandas(table, preserve_index=False), old / "results.parquet")
    pd.testing.assert_frame_equal(rm.load_results(old), df, check_exact=True)


@pytest.mark.slow
def test_compare_exports_through_the_command_line(compared, capsys):
    out, df = compared
    args = ["compare", "--controllers", "passive,skyhook", "--seeds", "1,2", "--duration", "2",
            "--workers", "1", "--no-progress", "--out", str(out), "--export", "mat"]
    assert main(args) == 0
    assert f"exported: {out / 'results.mat'}" in capsys.readouterr().out
    modes = scipy.io.loadmat(out / "results.mat", squeeze_me=True)["results"]["mode"][()]
    assert list(modes) == df["mode"].tolist()


def test_run_exports_its_row_and_its_time_series(run_out):
    summary = json.loads((run_out / "summary.json").read_text())
    npz = np.load(run_out / "timeseries.npz")
    row = pd.read_csv(run_out / "results.csv")
    assert len(row) == 1 and row.loc[0, "mode"] == "skyhook"
    pd.testing.assert_frame_equal(pd.read_parquet(run_out / "results.parquet").astype(row.dtypes.to_dict()),
                                  row, check_exact=True, check_dtype=False)
    assert row.loc[0, "level"] == summary["level"] and row.loc[0, "seed"] == summary["seed"]
    assert row.loc[0, "speed_kmh"] == pytest.approx(3.6 * summary["speed_m_s"], rel=1e-15)
    for m in METRICS.values():
        want = summary["metrics"].get(m.name)  # absent where it does not apply: NaN
        assert np.isnan(row.loc[0, m.column]) if want is None else row.loc[0, m.column] == want
    for fmt in ("csv", "parquet"):
        ts = pd.read_csv(run_out / "timeseries.csv") if fmt == "csv" else pd.read_parquet(run_out / "timeseries.parquet")
        np.testing.assert_array_equal(ts["t"].to_numpy(), npz["t"])
        np.testing.assert_array_equal(ts[[f"q_{j}" for j in range(9)]].to_numpy(), npz["q"])
        np.testing.assert_array_equal(ts[[f"force_{j}" for j in range(4)]].to_numpy(), npz["force"])
    mat = scipy.io.loadmat(run_out / "results.mat")
    series = mat["timeseries"][0, 0]
    for name in npz.files:
        np.testing.assert_array_equal(series[name].reshape(npz[name].shape), npz[name], err_msg=name)
    results = mat["results"][0, 0]
    assert results["comfort_car_wb_rms"][0, 0] == summary["metrics"]["comfort_car_wb_rms"]
    assert str(mat["units"][0, 0]["comfort_car_wb_rms"][0]) == "m/s²"


def test_run_export_needs_out(capsys):
    assert main(["run", "--duration", "2", "--export", "csv"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--export" in err[0] and "--out" in err[0]


def test_an_unknown_export_format_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's error: exit 2 before any run
        main(["sweep", "--export", "xlsx", "--out", "/tmp/never"])
    assert exc.value.code == 2
    assert "invalid choice: 'xlsx'" in capsys.readouterr().err
