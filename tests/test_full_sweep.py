"""``railmr sweep --model full``: full-vehicle runs in a sweep, their lateral columns, and a
vertical sweep that stays what it was (docs/lateral.md, "Sweeps and recordings of the full
vehicle"). Runs of 0.5 s on the analytic engine, in this process (the pool and Dask backends
run the same ``execute_case``: tests/test_sweep.py covers them)."""

from __future__ import annotations

import csv
import json
import math
import shlex

import pytest

from railmr_mj.apps import cli
from railmr_mj.apps.results_frame import load_results
from railmr_mj.apps.study_folder import StudyMismatch
from railmr_mj.apps.sweep import SweepError, SweepSpec, run_sweep
from railmr_mj.apps.sweep_files import MODEL_COLUMN, column_types
from railmr_mj.apps.sweep_spec import Case
from railmr_mj.metric_registry import METRICS, load_builtins

TINY = dict(seeds=[1, 2], duration=0.5, settle=0.2, engine="analytic", tracks=["fra6"])

load_builtins()  # the registry's built-in metrics, before the columns are listed
# The full vehicle's metric columns: the lateral RMS set and the lateral comfort family.
LATERAL_COLUMNS = {m.column: m.name for m in METRICS.values()
                   if m.group == "lateral" or m.family == "comfort_lateral"}

# The parameter columns a vertical sweep's table has had since before the full model.
VERTICAL_PARAMETERS = ["run_id", "status", "error", "mode", "track", "level", "level_label", "speed_kmh",
                       "seed", "duration", "engine", "dt", "params", "settle", "wheelset_input",
                       "sensor_noise", "damper", "vehicle"]


def _csv(path) -> tuple[list[str], list[dict[str, str]]]:
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames), list(reader)


@pytest.fixture(scope="module")
def full_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("full_sweep")
    report = run_sweep(SweepSpec(model="full", **TINY), out, workers=1, progress=False)
    return out, report


@pytest.mark.slow  # two full runs and their replay: about 2 s
def test_a_full_sweep_writes_the_lateral_columns_of_the_single_runs(full_sweep, capsys):
    out, report = full_sweep
    assert (report.total, report.completed, report.failed) == (2, 2, 0)
    header, rows = _csv(out / "results.csv")
    assert header == list(column_types(model=True))
    assert header.index(MODEL_COLUMN) == header.index("vehicle") + 1
    assert len(LATERAL_COLUMNS) == 4 + 5 * 6 and set(LATERAL_COLUMNS) <= set(header)
    assert list(load_results(out)[MODEL_COLUMN]) == ["full", "full"]
    summaries = [json.loads((out / r["run_dir"] / "summary.json").read_text()) for r in rows]
    assert rows[0]["rms_lateral_car"] != rows[1]["rms_lateral_car"]  # two seeds, two tracks
    for row, summary in zip(rows, summaries):
        assert summary["run"]["model"] == "full" and "--model full" in summary["replay"]
        for col, name in LATERAL_COLUMNS.items():
            value = summary["metrics"].get(name)
            if value is None:  # mtvv_y, cc_y_max, n_mv: windows longer than the 0.3 s span
                assert row[col] == "", col
            else:
                assert math.isfinite(value) and value != 0.0 and float(row[col]) == value, col  # repr: exact
    # The first run replayed alone (its manifest's command, as `railmr run` runs it): the same
    # numbers, comfort block and notes, lateral keys included.
    capsys.readouterr()
    assert cli.main(shlex.split(summaries[0]["replay"])[1:] + ["--json"]) == 0
    single = json.loads(capsys.readouterr().out)
    assert single["model"] == "full"
    assert {k: single["metrics"][k] for k in summaries[0]["metrics"]} == summaries[0]["metrics"]
    assert summaries[0]["comfort"] == single["comfort"] and "wd_rms" in single["comfort"]["car"]
    assert summaries[0]["comfort_notes"] == single["comfort_notes"]
    assert any("longitudinal" in n for n in single["comfort_notes"])  # n_mv's note, not "no lateral"


def test_a_full_sweep_resumes_and_keeps_one_model_per_folder(full_sweep):
    out, _ = full_sweep
    again = run_sweep(SweepSpec(model="full", **TINY), out, workers=1, progress=False)
    assert (again.skipped, again.completed) == (2, 0)
    with pytest.raises(StudyMismatch, match=r"model \('full' → 'vertical'\)"):
        run_sweep(SweepSpec(**TINY), out, workers=1, progress=False)
    # The model is in the run id: the same grid on the vertical model is other runs.
    full, vertical = SweepSpec(model="full", **TINY).cases()[0], SweepSpec(**TINY).cases()[0]
    assert full.run_id != vertical.run_id and Case.from_dict(full.to_dict()) == full


def test_a_spec_with_several_models_or_a_model_it_cannot_run_is_refused(tmp_path):
    toml = tmp_path / "both.toml"
    toml.write_text('model = ["vertical", "full"]\n')
    with pytest.raises(SweepError, match="a sweep runs one model.*own --out folder"):
        SweepSpec.from_toml(toml)
    with pytest.raises(SweepError, match="unknown model 'ful'.*full"):
        SweepSpec(model="ful")
    with pytest.raises(SweepError, match="lateral-skyhook acts on devices of the full vehicle"):
        SweepSpec(**{**TINY, "modes": ["passive", "lateral-skyhook"]})


def test_a_vertical_sweep_keeps_its_columns_ids_and_files(tmp_path):
    spec = SweepSpec(**{**TINY, "seeds": [1]})
    case = spec.cases()[0]
    assert case.run_id == "45d367c44b91ad4c"  # the id this case had before the full model
    run_sweep(spec, tmp_path, workers=1, progress=False)
    header, rows = _csv(tmp_path / "results.csv")
    assert header == list(column_types()) and MODEL_COLUMN not in header
    assert header[:len(VERTICAL_PARAMETERS)] == VERTICAL_PARAMETERS
    assert all(rows[0][c] == "" for c in LATERAL_COLUMNS) and float(rows[0]["rms_vertical"]) > 0
    summary = json.loads((tmp_path / rows[0]["run_dir"] / "summary.json").read_text())
    recorded = json.loads((tmp_path / "sweep.json").read_text())
    assert "model" not in summary["run"] and "--model" not in summary["replay"]
    assert "model" not in recorded["spec"] and all("model" not in c for c in recorded["cases"])
    assert not any(k.startswith("comfort_car_wd") for k in summary["metrics"])
