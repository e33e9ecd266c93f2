"""``railmr compare --model full``: lateral comfort, N_MV and stability-margin columns, diverged
runs counted and left out of the means, one model per folder (docs/lateral.md, "Comparing
lateral laws").

One tiny study for the module: 0.8 s runs, seed 1, 200 km/h (stable) and 1200 km/h (far beyond the
passive vehicle's 520.9 km/h, where every run diverges within the second), three laws besides
the two references.
"""

from __future__ import annotations

import json
import math

import pytest

from railmr_mj.analysis.passive_best import PassiveBest
from railmr_mj.apps import compare, compare_spec
from railmr_mj.apps.compare import run_compare
from railmr_mj.apps.compare_spec import CompareSpec
from railmr_mj.apps.compare_stability import linear_margin
from railmr_mj.apps.study_folder import StudyMismatch
from railmr_mj.apps.sweep_spec import SweepError

pytestmark = pytest.mark.slow

LAWS = "passive,lateral-passive-off,lateral-skyhook"
GRID = dict(speed_kmh=[200, 1200], seeds=[1], duration=0.8)


def _paper_csz(base, params, seeds):
    """A stand-in for the best-csz search (tested on the vertical model; ~60 runs here)."""
    return PassiveBest(params.vehicle.csz, float("nan"), tuple(seeds), (), False)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare_full")
    spec = CompareSpec.from_flags(LAWS, model="full", **GRID)
    # The time goes into the runs: no figures (compare's own tests draw them), no csz search.
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare, "write_figures", lambda summary, out: [])
        mp.setattr(compare, "lateral_figure", lambda fs, out: None)
        mp.setattr(compare_spec, "best_viscous_damper", _paper_csz)
        summary, report = run_compare(spec, out, workers=1, progress=False, log=lambda *a: None)
        again = run_compare(spec, out, workers=1, progress=False, log=lambda *a: None)[1]
    return out, spec, summary, report, again


def _summary_of(out, run_id):
    return json.loads((out / "runs" / run_id / "summary.json").read_text())


def test_lateral_and_stability_columns_are_the_runs_values(study):
    out, _spec, summary, _report, _again = study
    data = json.loads((out / "compare.json").read_text())
    full = data["full"]
    ids = {(c["controller"], c["speed_kmh"]): c["run_id"] for c in data["cases"]}
    slow = next(r for r in full["rankings"] if r["condition"]["speed_kmh"] == 200)
    assert {r["controller"] for r in slow["rows"]} == set(LAWS.split(",")) | {"passive-on", "passive-best"}
    for row in slow["rows"]:
        run = _summary_of(out, ids[(row["controller"], 200)])
        assert row["diverged"] == 0 and row["runs"] == 1
        assert row["wd"] == pytest.approx(run["comfort"]["car"]["wd_rms"], rel=1e-12)
        assert row["wb"] == pytest.approx(run["comfort"]["car"]["wb_rms"], rel=1e-12)
        assert math.isfinite(row["wd"]) and row["wd"] > 0
        assert row["n_mv"] == run["comfort"]["car"]["n_mv"]  # undefined on 1 s (5 s blocks): both null
    wd = {r["controller"]: r["wd"] for r in slow["rows"]}
    assert wd["lateral-skyhook"] < wd["lateral-passive-off"]  # the law buys lateral comfort
    st = full["stability"]
    assert st["passive"]["critical_kmh"] == pytest.approx(520.92, abs=0.05)  # docs/lateral.md
    assert st["lateral-passive-off"]["status"] == "critical"
    assert 300 < st["lateral-passive-off"]["critical_kmh"] < 520.9  # a 0 V damper is softer than csy
    assert st["lateral-skyhook"]["critical_kmh"] is None and st["lateral-skyhook"]["status"] == "semiactive"
    assert all(s["bounded_to_kmh"] == 200 for s in st.values())
    md = (out / "compare.md").read_text()
    assert "## Lateral comfort and stability (full vehicle)" in md
    assert f"| {1e3 * wd['lateral-skyhook']:.3f} ±" in md
    assert "| 520.9 |" in md


def test_a_diverged_run_is_counted_and_left_out(study):
    out, _spec, summary, _report, _again = study
    data = json.loads((out / "compare.json").read_text())
    fast = next(r for r in data["full"]["rankings"] if r["condition"]["speed_kmh"] == 1200)
    assert len(fast["rows"]) == 5
    for row in fast["rows"]:
        assert row["diverged"] == 1 and row["runs"] == 1
        assert row["wd"] is None and row["wb"] is None  # null, not NaN: no bounded run to average
    assert data["full"]["diverged"] == 5
    assert summary.missing == 0  # a diverged run is data, not a missing run
    # The means over every run are those of the bounded runs at 200 km/h alone.
    passive_200 = next(r for r in data["full"]["rankings"] if r["condition"]["speed_kmh"] == 200)
    wd_200 = {r["controller"]: r["wd"] for r in passive_200["rows"]}
    for name, s in data["summary"].items():
        assert s["comfort"]["car"]["wd_rms"] == pytest.approx(wd_200[name], rel=1e-12)
    md = (out / "compare.md").read_text()
    assert "nan" not in md.lower()
    assert md.count("1 of 1 runs diverged here, left out of its means") == 5


def test_resume_runs_nothing_again(study):
    *_, again = study
    assert again.completed == 0 and again.failed == 0  # the diverged runs are not run again
    assert again.skipped == again.total == 5


def test_the_folder_refuses_another_model(study):
    out, *_ = study
    vertical = CompareSpec.from_flags("passive", **GRID)
    with pytest.raises(StudyMismatch, match="model"):
        run_compare(vertical, out, workers=1, progress=False, log=lambda *a: None)


def test_a_fixed_voltage_row_is_linearised_as_its_viscous_equivalent():
    """MR dampers at Vmax in the lateral positions as viscous c_eq: stiffer than at 0 V, so the
    two critical speeds differ, and both are named as viscous stand-ins."""
    off, on = linear_margin("lateral-passive-off", None), linear_margin("lateral-passive-on", None)
    assert on.critical_kmh > off.critical_kmh
    assert "0 V as c_eq" in off.linearisation and "Vmax as c_eq" in on.linearisation


@pytest.mark.parametrize("flags, message", [
    (dict(engine="mujoco"), "analytic engine only"),  # each run would fail alike: said once
    (dict(robustness=True), "vertical model only"),
])
def test_refused_in_one_line_before_any_run(flags, message):
    with pytest.raises(SweepError, match=message):
        CompareSpec.from_flags("lateral-skyhook", model="full", **flags)
