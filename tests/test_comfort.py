"""Ride-comfort indices: closed forms, an independent frequency-domain computation, and every
run's comfort block (docs/model.md §8)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.fft import next_fast_len

from railmr_mj.analysis import comfort as cf
from railmr_mj.analysis import weighting as w
from railmr_mj.apps.cli import main
from railmr_mj.apps.comfort_table import comfort_table
from railmr_mj.metric_registry import FAMILIES, evaluate
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate


def _run(spec: RunSpec):
    return simulate(spec.scenario(), engine=spec.engine)

DT = 5e-4


def _sine(amp: float, f: float, duration: float) -> tuple[np.ndarray, int]:
    """A sine from rest and the first sample after a 4 s start-up of the filters."""
    t = np.arange(0.0, duration, DT)
    return amp * np.sin(2 * np.pi * f * t), int(round(4.0 / DT))


@pytest.mark.parametrize("f", [1.0, 4.0, 10.0])
def test_sine_closed_forms(f):
    """a_w = A|W| sin: RMS A|W|/√2, VDV A|W|(3T/8)^¼, MTVV A|W|/√2, crest √2, Wz 4.42 (A/√2 B_z)^0.3."""
    amp, span = 0.5, 20.0
    a, start = _sine(amp, f, 4.0 + span)
    ci = cf.comfort_indices(a, DT, start)
    awb = amp * float(w.magnitude("Wb", f))
    assert ci.wb_rms == pytest.approx(awb / math.sqrt(2), rel=0.01)
    assert ci.wk_rms == pytest.approx(amp * float(w.magnitude("Wk", f)) / math.sqrt(2), rel=0.01)
    assert ci.vdv == pytest.approx(awb * (3 * span / 8) ** 0.25, rel=0.01)
    assert ci.mtvv == pytest.approx(awb / math.sqrt(2), rel=0.01)
    assert ci.cc_z_max == pytest.approx(awb / math.sqrt(2), rel=0.01)
    assert ci.crest == pytest.approx(math.sqrt(2), rel=0.01)
    bz = float(w.magnitude(w.SPERLING, f))
    assert ci.sperling_wz == pytest.approx(4.42 * (amp / math.sqrt(2) * bz) ** 0.3, rel=0.01)
    assert ci.n_mv_z == pytest.approx(6 * awb / math.sqrt(2), rel=0.01)


def test_single_shock_closed_forms():
    """A rectangular shock of height h and length d < 1 s in a quiet record of T s:
    VDV = h·d^¼, MTVV = h·√(d/1 s), crest = h/(h·√(d/T)) = √(T/d), max C_Cz = h·√(d/5 s)."""
    h, d, span = 2.0, 0.2, 30.0
    aw = np.zeros(int(round(span / DT)))
    i0 = int(round(10.0 / DT))
    aw[i0:i0 + int(round(d / DT))] = h
    dose = cf.dose_indices(aw, DT)
    assert dose.vdv == pytest.approx(h * d**0.25, rel=1e-9)
    assert dose.mtvv == pytest.approx(h * math.sqrt(d / 1.0), rel=1e-9)
    assert dose.crest == pytest.approx(math.sqrt(span / d), rel=1e-9)
    assert dose.cc_z_max == pytest.approx(h * math.sqrt(d / 5.0), rel=1e-9)
    # Six 5 s blocks, one holds the shock: the 95th percentile interpolates towards it.
    block = h * math.sqrt(d / 5.0)
    assert dose.n_mv_z == pytest.approx(6 * np.percentile([0, 0, 0, 0, 0, block], 95), rel=1e-9)


def test_zero_input_gives_zero_and_nan_input_a_clear_error():
    ci = cf.comfort_indices(np.zeros(int(round(12.0 / DT))), DT, 2000)
    assert all(v == 0.0 for v in ci.as_dict().values()), ci
    bad = np.zeros(4000)
    bad[1234] = np.nan
    with pytest.raises(w.WeightingError, match="not finite at sample 1234"):
        cf.comfort_indices(bad, DT)
    with pytest.raises(cf.ComfortError, match="span is empty"):
        cf.comfort_indices(np.zeros(10), DT, 10)


def test_short_span_leaves_window_indices_undefined_with_a_note():
    a, _ = _sine(0.2, 3.0, 3.0)
    ci = cf.comfort_indices(a, DT, 0)
    assert math.isnan(ci.cc_z_max) and math.isnan(ci.n_mv_z) and math.isfinite(ci.mtvv)
    text = " ".join(cf.notes(3.0))
    assert "cc_z_max is undefined" in text and "n_mv_z is undefined" in text
    assert "no lateral" in text


# --- an independent computation: the analogue ISO 8041 formula applied in the frequency domain

def _iso_weight(f: np.ndarray, f1, f2, f3, f4, q4, f5, q5, f6, q6, k) -> np.ndarray:
    """W(j2πf) straight from the four-filter product (written out again, not imported); complex,
    since the phase shapes the peaks that VDV weighs."""
    s = 2j * np.pi * np.maximum(f, 1e-9)
    om = lambda x: 2 * np.pi * x  # noqa: E731
    q = 1 / math.sqrt(2)
    hp = 1 / (1 + om(f1) / (q * s) + (om(f1) / s) ** 2)
    lp = 1 / (1 + s / (q * om(f2)) + (s / om(f2)) ** 2)
    tr = k * (1 + s / om(f3)) / (1 + s / (q4 * om(f4)) + (s / om(f4)) ** 2)
    st = (om(f5) / om(f6)) ** 2 * (1 + s / (q5 * om(f5)) + (s / om(f5)) ** 2) / (
        1 + s / (q6 * om(f6)) + (s / om(f6)) ** 2)
    return np.where(f > 0, hp * lp * tr * st, 0.0)


def _bz(f: np.ndarray) -> np.ndarray:  # a magnitude: enough for an RMS (Parseval)
    return 0.588 * np.sqrt((1.911 * f**2 + (0.25 * f**2) ** 2)
                           / ((1 - 0.277 * f**2) ** 2 + (1.563 * f - 0.0368 * f**3) ** 2))


WB = lambda f: _iso_weight(f, 0.4, 100, 16, 16, 0.55, 2.5, 0.90, 4.0, 0.95, 1.024)  # noqa: E731
WK = lambda f: _iso_weight(f, 0.4, 100, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0)  # noqa: E731


def _fft_weighted(a: np.ndarray, dt: float, gain) -> np.ndarray:
    """Zero-padded to at least 4× so that the product is a linear (not circular) convolution:
    the analogue filter applied to the record from rest, as a measuring instrument does. The
    length is the next one with small prime factors: 4× a 40 s record at 0.5 ms (320004 =
    4·9·8889, a factor 2963) took 0.5 s an FFT pair, the next fast length (320166) 0.01 s."""
    n = next_fast_len(4 * a.size, real=True)
    f = np.fft.rfftfreq(n, dt)
    return np.fft.irfft(np.fft.rfft(a, n) * gain(f), n)[: a.size]


def _independent(a: np.ndarray, dt: float, start: int) -> dict[str, float]:
    wb = _fft_weighted(a, dt, WB)[start:]
    return {"wb_rms": float(np.sqrt(np.mean(wb**2))),
            "wk_rms": float(np.sqrt(np.mean(_fft_weighted(a, dt, WK)[start:] ** 2))),
            "vdv": float((np.sum(wb**4) * dt) ** 0.25),
            "sperling_wz": 4.42 * float(np.sqrt(np.mean(_fft_weighted(a, dt, _bz)[start:] ** 2))) ** 0.3}


@pytest.mark.slow
def test_time_domain_filters_agree_with_the_frequency_domain_on_a_random_run():
    res = _run(RunSpec(level="paper", mode="passive", duration=40.0, seed=4, settle=2.0))
    start = res.window(2.0).start
    for loc, a in cf.result_signals(res).items():
        ci, ref = cf.comfort_indices(a, res.dt, start), _independent(a, res.dt, start)
        for key in ("wb_rms", "wk_rms", "sperling_wz"):
            assert getattr(ci, key) == pytest.approx(ref[key], rel=0.01), (loc, key)
        assert ci.vdv == pytest.approx(ref["vdv"], rel=0.03), loc


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
@pytest.mark.parametrize("mode", ["passive", "passive-off", "passive-on", "semiactive",
                                  "semiactive-kf", "semiactive-comfort", "ideal-active"])
def test_run_out_writes_a_comfort_block_that_an_independent_computation_confirms(tmp_path, mode, engine):
    out = tmp_path / "run"
    assert main(["run", "--level", "paper", "--mode", mode, "--engine", engine, "--duration", "7", "--settle", "1",
                 "--seed", "5", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())  # strict JSON: no NaN tokens
    block = summary["comfort"]
    assert list(block) == ["car", "fr", "fl", "rr", "rl"]
    assert all(list(v) == list(cf.INDICES) for v in block.values())
    ts = np.load(out / "timeseries.npz")
    dt = float(ts["t"][1] - ts["t"][0])
    start = int(np.searchsorted(ts["t"], 1.0 - 1e-12))
    signals = {"car": ts["qdd"][:, 0], **{p: ts["passenger"][:, i] for i, p in enumerate(("fr", "fl", "rr", "rl"))}}
    for loc, a in signals.items():
        ref = _independent(a, dt, start)
        for key, rel in (("wb_rms", 0.02), ("wk_rms", 0.02), ("sperling_wz", 0.02), ("vdv", 0.06)):
            assert block[loc][key] == pytest.approx(ref[key], rel=rel), (loc, key)
    assert block["car"]["cc_z_max"] is not None and block["car"]["n_mv_z"] is not None
    assert any("EN 12299 asks for 5 min" in n for n in summary["comfort_notes"])


def test_undefined_indices_are_json_null(tmp_path, capsys):
    assert main(["run", "--level", "paper", "--duration", "3", "--settle", "0.5", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["comfort"]["car"]["cc_z_max"] is None and rep["comfort"]["car"]["mtvv"] > 0
    assert rep["metrics"]["comfort_car_cc_z_max"] is None  # one separator: the table column's


def test_run_prints_the_comfort_table_with_the_sperling_band(capsys):
    assert main(["run", "--level", "paper", "--duration", "6", "--settle", "1"]) == 0
    out = capsys.readouterr().out
    assert "ride comfort" in out and "sperling_wz" in out and "Sperling Wz: car" in out
    assert "comfort_car_wb_rms" not in out  # the indices are in the table, not the metric list


def test_comfort_family_is_computed_once_per_evaluation(monkeypatch):
    res = _run(RunSpec(level="paper", duration=2.0, settle=0.5))
    calls = []
    original = FAMILIES["comfort"]
    monkeypatch.setitem(FAMILIES, "comfort", lambda r, t: calls.append(t) or original(r, t))
    values = evaluate(res, 0.5)
    assert calls == [0.5]
    assert values["comfort_fr_wb_rms"] > 0
    assert values["comfort.fr.wb_rms"] == values["comfort_fr_wb_rms"]  # the old spelling is looked up
    assert values["rms_vertical"] == values["vertical"]  # so is the RMS set's column name
    assert not [k for k in values if "." in k]


def test_sperling_bands():
    assert cf.sperling_band(0.8) == "below just noticeable"
    assert cf.sperling_band(2.2) == "clearly noticeable"
    assert cf.sperling_band(4.5).startswith("extremely unpleasant")
    table = comfort_table({"car": {i: 1.0 for i in cf.INDICES}}, ["a note"])
    assert "car 1.00 just noticeable" in table and "note: a note" in table


def test_sweep_table_and_summary_carry_the_comfort_indices(tmp_path):
    from railmr_mj.apps.sweep import run_sweep
    from railmr_mj.apps.sweep_spec import SweepSpec

    report = run_sweep(SweepSpec(modes=("passive-on",), seeds=(1,), duration=6.0, engine="analytic"),
                       tmp_path, workers=1, progress=False)
    (row,) = report.rows
    summary = json.loads(next((tmp_path / "runs").glob("*/summary.json")).read_text())
    assert row["comfort_rl_sperling_wz"] == pytest.approx(summary["comfort"]["rl"]["sperling_wz"], rel=1e-12)
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert {f"comfort_{loc}_{i}" for loc in cf.LOCATIONS for i in cf.INDICES} <= set(header)
