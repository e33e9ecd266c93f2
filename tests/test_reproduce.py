"""Reproduction pipeline (railmr reproduce): files, JSON shape, calibration, metrics, diagnostics.

The session's quick reproduction (tests/artefacts.py, the run the golden test reads) exercises
every stage; tiny runs (1 seed, 3 s, analytic engine) compare the two damper sets; the metric
tests check the conventions the report relies on (Parseval, sign of the damper power,
infeasibility).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from controllers.comfort_lqg import ComfortLQGController, comfort_gain
from controllers.lqg import LQGController
from controllers.registry import CONTROL_DT, MODES, ModeEntry
from controllers.true_state_lqr import TrueStateLQG
from railmr_mj.analysis import metrics as mt
from railmr_mj.model.analytic import build_matrices, passenger_matrix, state_space
from railmr_mj.model.params import calibration_target, default_params
from railmr_mj.model.track import periodic_profile, random_track_for_run
from railmr_mj.reproduction import claims, paper_table3
from railmr_mj.reproduction import reproduce as rp
from railmr_mj.reproduction.claims import random_claims
from railmr_mj.reproduction.investigation import (
    InitialEstimate,
    calibrated_level_spectral,
    true_initial_state,
    wheelset_readings,
)
from railmr_mj.reproduction.reproduce import QUICK, TARGET_VERTICAL, Settings, reproduce
from railmr_mj.reproduction.results import ReproductionResult, jsonable
from railmr_mj.reproduction.rows import controlled_rows, row_keys, row_label, row_style
from railmr_mj.sim.scenario import Scenario
from railmr_mj.sim.simulate import simulate
from railmr_mj.vocabulary import TABLE3_KEYS

# The paper and railway damper sides of test_railway_damper_reproduction: one short seed, its
# tables and report only (the figures and the investigation are the quick reproduction's tests).
TINY = Settings(seeds=(1,), duration=3.0, periodic_duration=2.0, sweep_levels=(1.0,),
                sweep_duration=3.0, figures=False, investigation=False)
FIGURES = ("fig4_damper_controller.png", "fig5_psd_carbody.png", "fig6_passenger_fr.png",
           "fig7_passenger_rl.png", "fig8_force_voltage_random.png", "fig9_periodic_carbody.png",
           "fig10_force_voltage_periodic.png", "figA_level_sweep.png", "figB_damper_range.png",
           "figC_estimator.png")


@pytest.fixture(scope="module")
def quick(quick_reproduction):
    """The session's ``railmr reproduce --quick`` (tests/artefacts.py): its folder and result."""
    assert quick_reproduction.code == 0
    return quick_reproduction.out, quick_reproduction.result


@pytest.mark.slow
def test_writes_all_files(quick):
    out, _ = quick
    for name in ("table3.json", "table3.md", "report.md", "results.json", "manifest.json"):
        assert (out / name).is_file(), name
    for name in FIGURES:
        assert (out / "figures" / name).stat().st_size > 10_000, name


@pytest.mark.slow
def test_table3_json_shape(quick):
    out, result = quick
    t3 = json.loads((out / "table3.json").read_text())
    assert set(t3) == {"rms", "paper", "spread", "metrics", "units"}
    rows = list(row_keys())
    assert list(t3["metrics"]) == rows and set(t3["units"]) == set(t3["metrics"]["passive"])
    assert list(t3["rms"]) == rows
    assert set(t3["paper"]) == {"passive", "passive_off", "passive_on", "semiactive"}
    assert set(t3["spread"]) == set(t3["rms"])
    for block in ("rms", "paper", "spread"):
        for row, cells in t3[block].items():
            assert list(cells) == list(TABLE3_KEYS), (block, row)
            assert all(np.isfinite(v) for v in cells.values())
    assert t3["paper"]["passive"]["vertical"] == pytest.approx(6.9e-3)
    assert {k: result[k] for k in ("rms", "paper", "spread")} == {k: t3[k] for k in ("rms", "paper", "spread")}


@pytest.mark.slow
def test_result_is_typed_and_reads_as_a_dict(quick):
    out, result = quick
    assert isinstance(result, ReproductionResult)
    assert result["rms"] == result.table3.rms and result["spread"] == result.table3.spread
    assert result["periodic"] == {k: v.rms for k, v in result.periodic.summary.items()}
    assert result["wall_time_s"] == result.wall_time_s and result["out"] == str(out)
    assert all(isinstance(c, dict) and {"kind", "passed"} <= set(c) for c in result["claims"])
    saved = json.loads((out / "results.json").read_text())
    assert list(saved) == ["settings", "engine", "calibration", "table3", "per_seed", "periodic",
                           "periodic_profile", "claims", "claims_further_rows", "claims_summary",
                           "best_row", "best_vs_on", "figure4_rms_error", "investigation",
                           "figures", "wall_time_s", "damper", "damper_comparison"]
    assert list(saved["investigation"]) == [
        "engine", "seed", "duration", "level_sweep", "estimator", "feedthrough", "observability",
        "effective_damping", "modes", "forces", "envelope", "equivalent_damping", "ideal_devices",
        "ideal_spectral", "viscous_sweep", "initial_estimate", "wheelset_readings",
        "wheelset_dp_over_a"]
    assert saved["investigation"]["forces"] == {
        k: {"force_rms": v[0].force_rms, "rate_rms": v[0].rate_rms, "desired_rms": v[0].desired_rms}
        for k, v in result.investigation.level_sweep.rows.items()}
    assert saved["per_seed"]["passive"][0] == json.loads(json.dumps(jsonable(result.random.per_seed["passive"][0])))


@pytest.mark.slow
def test_table3_md_has_21_reductions(quick):
    out, _ = quick
    md = (out / "table3.md").read_text()
    section = md.split("## Reductions of Semiactive (paper-exact LQG)")[1].split("\n## ")[0]
    assert len(re.findall(r"-?\d+\.\d %\s*\(paper \d+\.\d+ %\)", section)) == 21
    assert "(×1.00)" in md  # the calibrated Passive vertical cell


@pytest.mark.slow
def test_calibration_hits_target(quick):
    _, result = quick
    assert result["rms"]["passive"]["vertical"] == pytest.approx(TARGET_VERTICAL, rel=0.01)
    cal = result["calibration"]
    assert cal["spectrum"] == "fra6" and cal["level"] > 0 and cal["level_spectral"] > 0


@pytest.mark.slow
def test_claims_and_figure4(quick):
    _, result = quick
    by_id = {c["id"]: c for c in result["claims"]}
    assert by_id["figure4-tracking"]["status"] == "PASS"
    assert by_id["energy-dissipative"]["status"] == "PASS"
    assert by_id["periodic-roll-small"]["status"] == "PASS"
    assert all(c["status"] in ("PASS", "FAIL", "REPORTED") for c in result["claims"])
    assert by_id["infeasible-share"]["numbers"]["viscous"] == 0.0


@pytest.mark.slow
def test_model_properties_marked(quick):
    out, result = quick
    by_id = {c["id"]: c for c in result["claims"]}
    for cid in ("periodic-roll-small", "energy-dissipative"):
        assert by_id[cid]["kind"] == "model property" and by_id[cid]["note"]
    assert all(c["kind"] == "paper claim" for c in result["claims"]
               if c["id"] not in ("periodic-roll-small", "energy-dissipative"))
    summ = json.loads((out / "results.json").read_text())["claims_summary"]
    paper = [c for c in result["claims"] if c["kind"] == "paper claim"]
    assert summ["PASS"] + summ["FAIL"] + summ["REPORTED"] == len(paper)
    assert summ["model_properties"]["PASS"] + summ["model_properties"]["FAIL"] == 2
    md = (out / "report.md").read_text()
    assert md.count("**model property** — not a reproduction") == 2


@pytest.mark.slow
def test_report_periodic_units_and_investigation_sections(quick):
    out, _ = quick
    md = (out / "report.md").read_text()
    periodic = md.split("## Periodic input")[1].split("\n## ")[0]
    header = periodic.strip().splitlines()[0]
    assert "(10⁻³ m/s²)" in header and "(m/s²)" not in header
    assert "### 6. The estimator's initial state" in md and "claim 7" in md
    assert "### 7. The wheelset-input reading" in md and "| rigid |" in md


def test_paper_numbers_have_one_source():
    assert rp.TARGET_VERTICAL == paper_table3.PAPER_RMS["passive"]["vertical"] == 6.9e-3
    # the paper level of `railmr run` reads the same target from the parameter data
    assert calibration_target().passive_vertical_rms == paper_table3.TARGET_VERTICAL
    assert claims.PAPER_RMS is paper_table3.PAPER_RMS
    assert rp.CONTROL_DT == CONTROL_DT


def test_rows_come_from_the_registry(monkeypatch):
    assert row_keys() == ("passive", "passive_off", "passive_on", "semiactive", "semiactive_kf",
                          "semiactive_comfort")
    assert row_label("passive_on") == MODES["passive-on"].label
    assert row_style("semiactive") == {**MODES["semiactive"].style, "label": MODES["semiactive"].label}
    new = ModeEntry("semiactive-test", "a test row", "Test row", dict(color="k", lw=2.0),
                    factory=MODES["semiactive"].factory, reproduction=True)
    monkeypatch.setitem(MODES, new.name, new)
    assert row_keys()[-1] == controlled_rows()[-1] == "semiactive_test"
    assert row_label("semiactive_test") == "Test row"
    assert row_style("semiactive_test") == dict(color="k", lw=2.0, label="Test row")
    assert row_label("true-state LQG (paper weights)") == "true-state LQG (paper weights)"


# --- claims: paired significance ------------------------------------------------------------

def _synthetic(row_seeds, ref_seeds):
    """rms/per_seed dicts with every reference row equal to ``ref_seeds`` (lists of scalars:
    the same value for all 7 quantities, except where a dict is given)."""
    def rows(vals):
        return [v if isinstance(v, dict) else dict.fromkeys(TABLE3_KEYS, v) for v in vals]
    per_seed = {"semiactive": rows(row_seeds)}
    for ref in ("passive", "passive_off", "passive_on"):
        per_seed[ref] = rows(ref_seeds)
    rms = {k: mt.mean_and_spread(v)[0] for k, v in per_seed.items()}
    return rms, per_seed


def test_below_claim_needs_every_seed():
    # Mean lower in all 7 quantities, but vertical is higher in seed 2: FAIL, naming vertical.
    seed2 = dict.fromkeys(TABLE3_KEYS, 0.5)
    seed2["vertical"] = 1.1
    rms, per_seed = _synthetic([0.2, seed2], [1.0, 1.0])
    assert all(rms["semiactive"][k] < rms["passive"][k] for k in TABLE3_KEYS)
    below = [c for c in random_claims(rms, per_seed) if c.id.startswith("random-semiactive-below")]
    assert len(below) == 3
    for c in below:
        assert c.status == "FAIL" and c.passed is False
        assert c.numbers["failed"] == ["vertical"]
        assert "failed the paired test" in c.evidence and "vertical (higher or equal in 1/2 seeds)" in c.evidence
        assert c.numbers["wins"]["vertical"] == 1 and c.numbers["wins"]["pitch"] == 2


def test_below_claim_passes_when_lower_in_every_seed():
    rms, per_seed = _synthetic([0.9, 0.5], [1.0, 0.6])
    for c in random_claims(rms, per_seed):
        if c.id.startswith("random-semiactive-below"):
            assert c.status == "PASS" and c.numbers["failed"] == []
            assert "all 7 lower in the mean and in every seed" in c.evidence


def test_below_claim_fails_on_mean_even_if_most_seeds_lower():
    # Lower in 2 of 3 seeds but much higher in the third: the mean is not lower.
    rms, per_seed = _synthetic([0.9, 0.9, 3.0], [1.0, 1.0, 1.0])
    c = random_claims(rms, per_seed)[0]
    assert c.status == "FAIL" and set(c.numbers["failed"]) == set(TABLE3_KEYS)
    assert "mean not lower" in c.evidence


@pytest.mark.slow
def test_manifest(quick):
    out, _ = quick
    man = json.loads((out / "manifest.json").read_text())
    assert man["engine"] == "mujoco" and man["params_sha256"] == default_params().digest()
    assert man["scenario"]["seeds"] == list(QUICK.seeds) and man["dt"] == QUICK.dt and man["n_steps"] > 0
    assert "numpy" in man["versions"] and man["wall_time_s"] > 0


# --- metrics ------------------------------------------------------------------------------

def test_psd_parseval():
    rng = np.random.default_rng(0)
    dt = 1e-3
    t = np.arange(200_000) * dt
    x = 0.3 * np.sin(2 * np.pi * 3.0 * t) + 0.1 * rng.standard_normal(t.size)
    f, pxx = mt.psd(x, dt)
    assert np.trapezoid(pxx, f) == pytest.approx(np.var(x), rel=0.03)
    assert f[np.argmax(pxx)] == pytest.approx(3.0, abs=0.3)


@pytest.fixture(scope="module")
def short_runs():
    p = default_params()
    prof = random_track_for_run("fra6", 3.0, p.vehicle, seed=3, level=0.04)
    return p, {m: simulate(Scenario(params=p, profile=prof, duration=3.0, mode=m))
               for m in ("passive", "passive-on")}


def test_viscous_force_never_infeasible(short_runs):
    p, runs = short_runs
    rate = runs["passive"].deflection_rate
    f = mt.viscous_force(rate, p.vehicle.csz)
    assert mt.infeasible_share(f, rate) == 0.0
    assert mt.infeasible_share(-f, rate) > 0.99  # the opposite sign convention would be caught


def test_passive_on_dissipates(short_runs):
    _, runs = short_runs
    power = mt.mean_damper_power(runs["passive-on"], 0.5)
    assert power.shape == (4,) and np.all(power < 0)
    assert mt.infeasible_share(runs["passive-on"].force, runs["passive-on"].deflection_rate) < 0.02


def test_rms_table_matches_result(short_runs):
    _, runs = short_runs
    ours, theirs = mt.rms_table(runs["passive"], 1.0), runs["passive"].rms(1.0)
    assert ours == pytest.approx({k: theirs[k] for k in TABLE3_KEYS})


# --- diagnostics ----------------------------------------------------------------------------

@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_true_state_lqg_sees_the_engines_state(engine):
    """The true-state wrapper gets, at each control instant, exactly the Result's state."""
    p = default_params()
    prof = random_track_for_run("fra6", 1.0, p.vehicle, seed=1, level=0.04)
    oc = TrueStateLQG(LQGController(p, dt=1e-3))
    seen = []

    class Spy:  # a plain controller around the wrapper: the port calls it from Python
        reads_true_state, dt, desired_force = True, oc.dt, property(lambda self: oc.desired_force)
        reset, observe_state = oc.reset, oc.observe_state

        def step(self, t, a, f):
            seen.append((t, oc.true_state))
            return oc.step(t, a, f)

    res = simulate(Scenario(params=p, profile=prof, duration=1.0, mode="controlled", controller=Spy()),
                   engine=engine)
    x = np.hstack([res.q, res.qd])
    k = np.rint(np.array([t for t, _ in seen]) / res.dt).astype(int)
    assert len(seen) == 1000 and np.array_equal(np.array([v for _, v in seen]), x[k])
    # and the desired force is −K x of that state, not of the estimate
    np.testing.assert_allclose(res.force_desired[k[-1]], -(oc.inner.K @ x[k[-1]]), rtol=1e-12)


@pytest.mark.slow
def test_spectral_calibration_matches_time_domain():
    p = default_params()
    level = calibrated_level_spectral(p)
    vals = []
    for seed in (1, 2, 3):
        prof = random_track_for_run("fra6", 20.0, p.vehicle, seed=seed, level=level)
        vals.append(mt.rms_table(simulate(Scenario(params=p, profile=prof, duration=20.0)), 1.0)["vertical"])
    assert np.mean(vals) == pytest.approx(TARGET_VERTICAL, rel=0.08)


def test_comfort_controller_stabilises_and_runs():
    p = default_params()
    ss = state_space(build_matrices(p, "mr"))
    K = comfort_gain(ss, passenger_matrix(p))
    assert np.max(np.linalg.eigvals(ss.A - ss.B @ K).real) < 0
    prof = random_track_for_run("fra6", 1.0, p.vehicle, seed=1, level=0.04)
    res = simulate(Scenario(params=p, profile=prof, duration=1.0, mode="controlled",
                            controller=ComfortLQGController(p)))
    assert np.all(np.isfinite(res.force_desired[1:])) and res.voltage_command.max() <= 12.0


def test_initial_estimate_wrapper_equals_estimator_started_at_x0():
    """InitialEstimate (public API, by linearity) = the same estimator started at x0."""
    p = default_params()
    prof = periodic_profile(p.periodic_track)
    x0 = true_initial_state(p, prof)
    assert abs(x0[0]) > 1e-3 and np.all(x0[9:] == 0)  # the periodic input lifts the car at t = 0
    wrapped = InitialEstimate(LQGController(p), x0)
    direct = LQGController(p, x0=x0)
    runs = [simulate(Scenario(params=p, profile=prof, duration=1.0, mode="controlled", controller=c),
                     engine="analytic") for c in (wrapped, direct)]
    assert np.max(np.abs(runs[0].force_desired - runs[1].force_desired)) <= 1e-9 * np.max(
        np.abs(runs[1].force_desired))
    assert np.allclose(wrapped.estimate, direct.estimate, rtol=1e-9, atol=1e-15)


@pytest.mark.slow
def test_wheelset_readings_calibrate_and_scale_by_dp_over_a():
    p = default_params()
    wr = wheelset_readings(p)
    for v in wr.values():
        assert v["rms"]["vertical"] == pytest.approx(TARGET_VERTICAL, rel=1e-9)
    # A common rail rise reaches the axle boxes ×dp/a in the paper reading, ×1 in the rigid one;
    # the cross-level is the same in both, so the rigid level is dp/a higher and roll scales with it.
    ratio = p.vehicle.dp / p.vehicle.a
    assert wr["rigid"]["level"] / wr["paper"]["level"] == pytest.approx(ratio, rel=1e-6)
    assert wr["rigid"]["rms"]["roll"] / wr["paper"]["rms"]["roll"] == pytest.approx(ratio, rel=1e-6)


# In this process (workers=1; the numbers do not depend on it, tests/test_run_pool.py): a tiny
# reproduction's few runs cost less here, with the kernels loaded, than two fresh pool workers
# loading them.
@pytest.fixture(scope="module")
def tiny_paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_paper")
    return out, reproduce(out, engine="analytic", settings=TINY, progress=False, workers=1)


@pytest.fixture(scope="module")
def tiny_railway(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_railway")
    return out, reproduce(out, engine="analytic", settings=TINY, progress=False, damper="railway", workers=1)


@pytest.mark.slow
def test_railway_damper_reproduction(tiny_paper, tiny_railway):
    """--damper railway: table3.json in the same schema; the report compares both dampers, and
    its paper-damper side is exactly the paper reproduction (same tracks, level, controllers)."""
    (out_p, res_p), (out_r, res_r) = tiny_paper, tiny_railway
    t3p, t3r = (json.loads((o / "table3.json").read_text()) for o in (out_p, out_r))
    assert set(t3r) == set(t3p) and list(t3r["rms"]) == list(t3p["rms"])
    assert t3r["rms"]["passive"] == t3p["rms"]["passive"]  # viscous row: no MR damper
    assert t3r["rms"]["passive_on"] != t3p["rms"]["passive_on"]
    cmp = res_r.damper_comparison
    assert res_p.damper_comparison is None and [s.damper for s in cmp.sides] == ["paper", "railway"]
    assert cmp.sides[0].rms == res_p.table3.rms and cmp.sides[1].rms == res_r.table3.rms
    assert cmp.sides[1].c_on > 4 * cmp.sides[0].c_on  # the railway damper's wider range
    md = (out_r / "report.md").read_text()
    assert "## With a railway-size damper" in md and "best viscous (csz = " in md
    assert "## With a railway-size damper" not in (out_p / "report.md").read_text()
    saved = json.loads((out_r / "results.json").read_text())
    assert saved["damper"] == "railway" and len(saved["damper_comparison"]["sides"]) == 2
