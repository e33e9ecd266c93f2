"""``railmr damper map``: the band-limited ideal semiactive damper against the best passive one.

One tiny map (2 × 2 bands, one operating point, one seed, 0.5 s runs) is run once for the module;
the tests read its files and check what its numbers must equal: the unbounded band is the ideal
semiactive device's own run, a zero-width band at c is the viscous damper c, a rerun computes
nothing, and a bad grid is a one-line refusal (exit 2).
"""

from __future__ import annotations

import json
import math
import shlex
from functools import partial

import numpy as np
import pytest
from PIL import Image

from railmr_mj.analysis.damper_map import equivalent_damping, parse_axis, zero_crossing
from railmr_mj.analysis.passive_best import best_viscous_damper
from railmr_mj.apps import cli, compare_spec
from railmr_mj.apps.damper_map_run import run_map
from railmr_mj.apps.damper_map_spec import DEFAULT_LAW, DEVICE, KIND_BAND, KIND_UNBOUNDED, MapSpec, map_cases
from railmr_mj.apps.run_args import parse_run_command
from railmr_mj.apps.study_folder import StudyMismatch
from railmr_mj.apps.sweep_case import replay
from railmr_mj.apps.sweep_spec import SweepSpec
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

C_OFF, C_ON = (0.0, 40000.0), (20000.0, 40000.0)  # bands (0, 20), (0, 40), (40, 40); (40, 20) is none
GRID = dict(speeds=(200.0,), seeds=(1,), duration=0.5, settle=0.25, dt=1e-3)  # the largest step: fast


def _spec(**kw) -> MapSpec:
    return MapSpec(SweepSpec(**GRID), kw.pop("c_off", C_OFF), kw.pop("c_on", C_ON), **kw)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    # The passive-best search is compare's (tested there): one tuning seed and a coarse search
    # keep this module inside its time budget; the map takes whatever csz it finds.
    mp = pytest.MonkeyPatch()
    mp.setattr(compare_spec, "TUNING_SEEDS", (101,))
    mp.setattr(compare_spec, "best_viscous_damper", partial(best_viscous_damper, iterations=3))
    out = tmp_path_factory.mktemp("map")
    result, report = run_map(_spec(), out, workers=1, progress=False, log=lambda *a: None)
    yield out, result, report
    mp.undo()


def _car_wb(spec: RunSpec, params=None) -> float:
    params = spec.load_params() if params is None else params
    return simulate(spec.scenario(params), engine="analytic").metrics(spec.t_start)["comfort_car_wb_rms"]


def _summary_wb(out, case) -> float:
    data = json.loads((out / "runs" / case.run_id / "summary.json").read_text())
    return data["metrics"]["comfort_car_wb_rms"]


# The module's map takes 2–7 s to run (the first test pays it): its tests are slow.
slow = pytest.mark.slow


@slow
def test_the_map_runs_and_writes_its_files(tiny):
    out, result, report = tiny
    assert report.failed == 0 and report.missing == 0 and report.total == 1 + 1 + 3 + 4
    doc = json.loads((out / "map.json").read_text())
    assert doc["law"] == DEFAULT_LAW and doc["c_off"] == list(C_OFF) and doc["c_on"] == list(C_ON)
    (cond,) = doc["conditions"]
    car = cond["gain_pct"]["car"]
    assert car[1][0] is None and all(isinstance(car[i][j], float) for i, j in ((0, 0), (0, 1), (1, 1)))
    assert set(cond["gain_pct"]) == {"car", "fr", "fl", "rr", "rl"}
    ref, unb = cond["passive_best"]["wb_rms"]["car"], cond["unbounded"]["wb_rms"]["car"]
    assert cond["unbounded"]["gain_pct"]["car"] == pytest.approx(100 * (1 - unb / ref), rel=1e-12)
    assert [m["damper"] for m in cond["markers"]] == ["paper", "railway"]
    for m in cond["markers"]:  # a damper's floor below its ceiling, both positive
        assert 0 < m["c_off"] < m["c_on"]
    markdown = (out / "map.md").read_text()
    assert "crosses zero" in markdown and "unbounded gain" in markdown and "![Damper map](map.png)" in markdown
    with Image.open(out / "map.png") as im:
        assert im.format == "PNG" and im.width > 300


@slow
def test_an_unbounded_band_reproduces_the_ideal_semiactive_run(tiny):
    out, _, _ = tiny
    cases, _ = map_cases(_spec(), out, log=lambda *a: None)
    unbounded = next(c.case for c in cases if c.kind == KIND_UNBOUNDED)
    spec = unbounded.runspec()
    assert spec.device == DEVICE and spec.device_band is None
    banded = RunSpec(**{**spec.to_dict(), "device_band": (0.0, math.inf)})
    assert _car_wb(banded) == _summary_wb(out, unbounded)  # 0 … ∞ is the device's own range, bit for bit


@slow
def test_a_zero_width_band_is_the_viscous_damper(tiny):
    out, _, _ = tiny
    cases, _ = map_cases(_spec(), out, log=lambda *a: None)
    band = next(c.case for c in cases if c.kind == KIND_BAND and c.band == (40000.0, 40000.0))
    passive = RunSpec(mode="passive", speed_kmh=200.0, seed=1, duration=0.5, settle=0.25, dt=1e-3)
    viscous = _car_wb(passive, passive.load_params().replace("vehicle", csz=40000.0))
    # The band's −c·δ̇ is a force input of the step, the viscous csz a term of the plant's C:
    # the same damper to the integration's order (4e-4 measured at 1 s).
    assert _summary_wb(out, band) == pytest.approx(viscous, rel=2e-3)
    # The run folder's replay command carries the band: the same run, the same id.
    summary = json.loads((out / "runs" / band.run_id / "summary.json").read_text())
    assert "--device-band 40000.0,40000.0" in summary["replay"]
    assert replay(shlex.split(summary["replay"]))["run_id"] == band.run_id


@slow
def test_a_rerun_computes_nothing(tiny):
    out, result, _ = tiny
    lines = []
    before = (out / "map.png").stat().st_mtime_ns
    again, report = run_map(_spec(), out, workers=1, progress=False, log=lines.append)
    assert report.skipped == report.total and report.completed == 0
    assert (out / "map.png").stat().st_mtime_ns == before  # the same numbers: the figure is kept
    assert not lines  # the passive-best search is read back, not repeated
    np.testing.assert_array_equal(again.conditions[0].gain_pct["car"], result.conditions[0].gain_pct["car"])


@slow
def test_another_map_in_the_folder_is_refused(tiny):
    out, _, _ = tiny
    with pytest.raises(StudyMismatch, match="another map.*c_on"):
        run_map(_spec(c_on=(20000.0, 60000.0)), out, workers=1, progress=False, log=lambda *a: None)


@pytest.mark.parametrize("flag, value, words", [
    ("--c-off", "5:1:2", "A > B"), ("--c-on", "0:1:0", "N must be"), ("--c-off", "=-1:5:2", "negative"),
    ("--c-on", "1:5", "A:B:N"), ("--c-off", "0:x:2", "numbers")])
def test_a_bad_grid_is_one_line_and_exit_2(flag, value, words, tmp_path, capsys):
    arg = [flag + value] if value.startswith("=") else [flag, value]  # --c-off=-1:…: not a flag
    code = cli.main(["damper", "map", *arg, "--out", str(tmp_path / "m"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and words in err[-1] and flag in err[-1]
    assert not (tmp_path / "m").exists()


def test_the_band_arithmetic():
    assert parse_axis("0:30000:4", "--c-off") == (0.0, 10000.0, 20000.0, 30000.0)
    assert parse_axis("5000:9000:1", "--c-on") == (5000.0,)
    assert equivalent_damping(300.0, -300.0**2 / 2e4) == pytest.approx(2e4)  # F = −c·δ̇ gives c
    assert math.isnan(equivalent_damping(10.0, 0.0))
    assert zero_crossing([0, 10, 20], [-2.0, 2.0, 3.0]) == pytest.approx(5.0)
    assert zero_crossing([0, 10, 20], [3.0, 1.0, -1.0], rising=False) == pytest.approx(15.0)
    assert zero_crossing([0, 10], [1.0, 2.0]) is None


def test_the_band_travels_with_the_run():
    spec = RunSpec(mode=DEFAULT_LAW, device=DEVICE, device_band=(1e4, 2e5), duration=0.5)
    replayed, _ = parse_run_command(spec.command())
    assert replayed.device_band == (1e4, 2e5) and replayed.command() == spec.command()
    assert "device_band" not in RunSpec().to_dict()  # unset: the manifests' keys are as they were
    with pytest.raises(ValueError, match="ideal-semiactive"):
        RunSpec(mode="passive-on", device_band=(1e4, 2e5))
    with pytest.raises(ValueError, match="C_OFF <= C_ON"):
        RunSpec(mode=DEFAULT_LAW, device=DEVICE, device_band=(2e5, 1e4))
