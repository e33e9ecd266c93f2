"""Damper identification from test records (docs/model.md §3.12): reading and checking a record,
recovering a known damper from a synthetic one, and ``railmr damper fit`` / ``check``."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from railmr_mj.analysis.damper_fit import (
    FIT_MODELS,
    FITTED,
    MAX_RESIDUAL_RATIO,
    FitExplainsNothing,
    fit_damper,
    fit_spencer,
    nrmse,
    residual_ratio,
    simulate_record,
)
from railmr_mj.apps.cli import main
from railmr_mj.apps.damper_cli import MODELS as MODELS_CLI
from railmr_mj.model.damper_record import DamperDataError, DamperRecord, read_damper_csv, write_damper_csv
from railmr_mj.model.damper_synthetic import synthetic_record
from railmr_mj.model.dampers.registry import MODELS
from railmr_mj.model.params import DamperModelParams, load_params

NOISE = 0.01  # the synthetic records' force noise, a fraction of the force's standard deviation


def _yield_force(p, v: float) -> float:
    """α(v)·z_max (N): the Bouc–Wen branch's saturated force, the identifiable product."""
    return (p.alpha_a + p.alpha_b * v) * math.sqrt(p.A / (p.beta + p.gamma))


@pytest.fixture(scope="module")
def paper_damper(p):
    return p.mr_damper


def test_a_record_reads_back_as_written(tmp_path, paper_damper):
    rec = synthetic_record(paper_damper, duration=0.5, rate_hz=1000.0)
    write_damper_csv(rec, tmp_path / "r.csv")
    back = read_damper_csv(tmp_path / "r.csv")
    assert np.array_equal(back.force, rec.force) and np.array_equal(back.x, rec.x)
    assert back.dt == pytest.approx(rec.dt, rel=1e-12) and back.rate_measured


def test_the_differentiator_recovers_a_smooth_rate(tmp_path):
    t = np.arange(3001) / 3000.0
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t)
    (tmp_path / "r.csv").write_text("t,x,F,v\n" + "\n".join(
        f"{float(a)!r},{float(b)!r},0.0,0.0" for a, b in zip(t, x)))
    rec = read_damper_csv(tmp_path / "r.csv")
    exact = 0.01 * 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * t)
    inner = slice(50, -50)  # the Savitzky–Golay fit is one-sided at the ends
    assert np.max(np.abs(rec.xdot[inner] - exact[inner])) < 1e-6 * np.max(np.abs(exact))
    assert not rec.rate_measured


@pytest.mark.parametrize("text, words", [
    ("t,x,v\n0,0,0\n", "missing column 'F'"),
    ("t,x,F,v,w\n", "unknown column 'w'"),
    ("t,x,F\n", "not neither"),
    ("t,x,F,v,i\n", "not both"),
])
def test_a_bad_header_is_one_line(tmp_path, text, words):
    (tmp_path / "r.csv").write_text(text + "".join(f"{k},{k},0,0\n" for k in range(12)))
    with pytest.raises(DamperDataError, match=words) as exc:
        read_damper_csv(tmp_path / "r.csv")
    assert "\n" not in str(exc.value)


def _rows(t, x, f="0.0"):
    return "t,x,F,v\n" + "".join(f"{a},{b},{f},0\n" for a, b in zip(t, x))


@pytest.mark.parametrize("case, words", [
    ("backwards", "must increase"),
    ("uneven", "not constant"),
    ("nan", "is not finite"),
    ("millimetres", "--length-unit"),
    ("still", "does not move"),
])
def test_a_bad_record_is_one_line(tmp_path, case, words):
    t = np.arange(40) * 1e-3
    x = 0.005 * np.sin(2 * np.pi * 5 * t)
    text = {"backwards": _rows(np.r_[t[:20], t[19], t[21:]], x),
            "uneven": _rows(np.r_[t[:20], t[20:] + 3e-4], x),
            "nan": _rows(t, x).replace(f"{t[7]},{x[7]},0.0", f"{t[7]},nan,0.0"),
            "millimetres": _rows(t, x * 1000.0),
            "still": _rows(t, 0 * x)}[case]
    (tmp_path / "r.csv").write_text(text)
    with pytest.raises(DamperDataError, match=words) as exc:
        read_damper_csv(tmp_path / "r.csv")
    assert "\n" not in str(exc.value)


def test_millimetres_are_converted(tmp_path, paper_damper):
    rec = synthetic_record(paper_damper, duration=0.2, rate_hz=1000.0)
    (tmp_path / "mm.csv").write_text("t,x,xdot,F,v\n" + "".join(
        f"{k * rec.dt!r},{float(a) * 1e3!r},{float(b) * 1e3!r},{float(c)!r},{float(d)!r}\n"
        for k, (a, b, c, d) in enumerate(zip(rec.x, rec.xdot, rec.force, rec.command))))
    back = read_damper_csv(tmp_path / "mm.csv", length_unit="mm")
    assert np.allclose(back.x, rec.x, rtol=1e-12) and np.allclose(back.xdot, rec.xdot, rtol=1e-12)


def test_the_known_damper_scores_zero_without_noise(paper_damper):
    rec = synthetic_record(paper_damper, duration=1.0, rate_hz=1000.0, noise=0.0)
    assert nrmse(paper_damper, [rec]) == 0.0  # the same kernel, the same arithmetic
    assert np.array_equal(simulate_record(paper_damper, rec), rec.force)


@pytest.mark.slow
def test_the_fit_recovers_a_known_damper(paper_damper):
    """3 s at 500 Hz, commands 0 and 6 V switched every 0.5 s, 1 % force noise. Measured
    (2026-12-21): NRMSE 0.0100 train and 0.0101 on a record of other frequencies; c0a, c0b, k0,
    c1a, η within 6 %, the yield force α·z_max within 0.8 % at both levels. The pre-yield
    voltage slope c1b and the accumulator k1 are not identifiable from so short a record
    (2–24 % and 11–94 % off, from 2 to 6 s records): they are not asserted."""
    train = synthetic_record(paper_damper, duration=3.0, rate_hz=500.0, hold=0.5)
    test = synthetic_record(paper_damper, duration=2.0, rate_hz=500.0, hold=0.5, seed=2,
                            frequencies=(1.5, 4.0))
    fit = fit_spencer([train], [test])
    q = fit.params
    assert fit.nrmse_train < 1.05 * NOISE and fit.nrmse_validate < 1.1 * NOISE
    for key, tol in (("c0a", 0.03), ("c0b", 0.12), ("k0", 0.1), ("c1a", 0.05), ("eta", 0.02)):
        err = getattr(q, key) / getattr(paper_damper, key) - 1
        assert abs(err) < tol, f"{key}: {err:+.3f}"
    for v in (0.0, 6.0):
        assert _yield_force(q, v) == pytest.approx(_yield_force(paper_damper, v), rel=0.02)
    assert q.k1 * q.x0 == pytest.approx(paper_damper.k1 * paper_damper.x0, rel=0.03)  # the preload


@pytest.mark.slow
def test_fit_and_check_from_the_command_line(tmp_path, paper_damper, capsys):
    train = synthetic_record(paper_damper, duration=2.0, rate_hz=500.0, hold=0.5)
    write_damper_csv(train, tmp_path / "train.csv")
    out = tmp_path / "fit"
    assert main(["damper", "fit", str(tmp_path / "train.csv"), "--out", str(out), "--no-progress", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc == json.loads((out / "fit.json").read_text())
    assert doc["model"] == "spencer" and doc["nrmse"]["validate"] is None
    assert set(doc["held"]) == {"A", "n"}
    assert (out / "fit_train.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["damper", "check", str(tmp_path / "train.csv"), "--damper", str(out / "damper.toml"), "--json"]) == 0
    check = json.loads(capsys.readouterr().out)
    assert check["nrmse"] == pytest.approx(doc["nrmse"]["train"], rel=1e-9)  # damper.toml is the fit
    assert main(["damper", "check", str(tmp_path / "train.csv"), "--damper", "railway"]) == 0
    assert float(capsys.readouterr().out.split("NRMSE ")[1].split()[0]) > 0.5  # not this damper


def test_a_current_record_is_refused_by_the_voltage_model(tmp_path, paper_damper, capsys):
    rec = synthetic_record(paper_damper, duration=0.2, rate_hz=1000.0)
    write_damper_csv(rec, tmp_path / "r.csv")
    (tmp_path / "i.csv").write_text((tmp_path / "r.csv").read_text().replace(",v\n", ",i\n", 1))
    assert main(["damper", "fit", str(tmp_path / "i.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "current-driven" in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "fit.json").exists()



def _noise_record(offset: float = 0.0) -> DamperRecord:
    """0.1 s at 1 kHz of a damper rig's motion whose force is seeded noise (500 N RMS about
    ``offset`` N), unrelated to the motion and the command: no damper to find in it."""
    t = np.arange(100) * 1e-3
    x = 0.005 * np.sin(2 * np.pi * 5 * t)
    force = offset + 500.0 * np.random.default_rng(3).standard_normal(t.size)
    return DamperRecord("noise.csv", 1e-3, x, 0.005 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t), force,
                        np.zeros_like(t), "voltage", True)


def test_a_fit_of_noise_is_refused_and_writes_nothing(tmp_path, capsys):
    """A force of noise on a 2 kN offset fits at NRMSE ≈ 0.26, which looks like a fit; its
    residual is the constant force's (ratio ≈ 1): refused in one line naming the NRMSE, exit 2,
    and --out not even created. A bad --max-residual-ratio is refused before any fit."""
    rec = _noise_record(offset=2000.0)
    write_damper_csv(rec, tmp_path / "noise.csv")
    out = tmp_path / "fit"
    assert main(["damper", "fit", str(tmp_path / "noise.csv"), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "explains nothing" in err and "no fit.json or damper.toml written" in err
    shown = float(err.split("NRMSE ")[1].split(",")[0])
    assert 0.1 < shown < 0.5  # a raw NRMSE threshold would have taken it for a fit
    assert not out.exists()
    for bad in ("0", "-0.5", "1.5", "nan", "inf"):
        assert main(["damper", "fit", str(tmp_path / "noise.csv"), "--out", str(out),
                     "--max-residual-ratio", bad]) == 2
        assert "--max-residual-ratio must be in (0, 1]" in capsys.readouterr().err
    assert not out.exists()


def test_the_refusal_is_a_stated_limit_on_the_residual_ratio():
    """fit_damper refuses above MAX_RESIDUAL_RATIO (FitExplainsNothing, with the numbers); with
    no limit it returns the fit, whose residual is that of a constant force."""
    rec = _noise_record()
    with pytest.raises(FitExplainsNothing) as exc:
        fit_damper("spencer", [rec], starts=1)
    assert exc.value.limit == MAX_RESIDUAL_RATIO and exc.value.ratio > MAX_RESIDUAL_RATIO
    fit = fit_damper("spencer", [rec], starts=1, max_residual_ratio=None)
    assert residual_ratio(fit, [rec]) == pytest.approx(exc.value.ratio, rel=1e-12)
    assert exc.value.ratio > 0.95
    assert fit.nrmse_train == exc.value.nrmse

# --- the library's models (docs/model.md §3.13) ----------------------------------------------

def _library_truth(name: str, **changes: float) -> DamperModelParams:
    """The shipped ``spencer-fit-NAME`` set with ``changes`` (nonzero voltage slopes and offsets,
    so that every fitted parameter is seen)."""
    dm = load_params(damper=f"spencer-fit-{name}").damper_model
    return DamperModelParams(dm.model, dm.drive, tuple((k, changes.get(k, v)) for k, v in dm.values))


LIBRARY_TRUTH = {"bingham": dict(fc_b=8.0, f0=15.0), "kwok-tanh": dict(alpha_b=6.0, f0=15.0),
                 "bouc-wen": dict(alpha_b=3000.0, x0=0.002)}


def _library_record(p: DamperModelParams, seed: int = 1, **motion) -> DamperRecord:
    """2 s at 500 Hz of the two-tone rig of ``damper_synthetic`` (0 and 6 V every 0.5 s), the
    force of damper ``p`` plus 1 % noise (of its standard deviation), seeded."""
    rig = synthetic_record(load_params().mr_damper, duration=2.0, rate_hz=500.0, hold=0.5, noise=0.0,
                           seed=seed, **motion)
    force = simulate_record(p, rig)
    force = force + NOISE * float(np.std(force)) * np.random.default_rng(seed).standard_normal(force.size)
    return dataclasses.replace(rig, force=force)


# Measured 2026-12-21 (train / validation NRMSE; parameter errors), the tolerances about twice those:
# bingham 0.0097 / 0.0102; fc_a −3.4 %, fc_b +1.4 %, c0a +0.9 %, c0b −0.1 %, eps −6.1 %, η +0.1 %,
#   f0 −0.45 N of 15 N.
# kwok-tanh 0.0100 / 0.0122; c_a +1.6 %, c_b −0.4 %, α_a −4.1 %, α_b +4.9 %, β +2.9 %, δ +1.4 %,
#   η +1.3 %. Not identifiable from 2 s: k_a (−18 %) and k_b (−310 → −57 N/(m·V)) trade with
#   the shift δ (near ẋ = 0, where δ acts, x is at its extremes, so k·x and α·tanh(±δ) look
#   alike), and f0 with them (+5 N); x_eps is held (FIT_MODELS), so its value is not asserted.
# bouc-wen 0.0098 / 0.0101; c0a +0.5 %, c0b −0.0 %, k0 −2.1 %, η +0.1 %, α_a −2.4 %, α_b −0.8 %,
#   the yield forces α·z_max −0.1 % (0 V), −1.5 % (6 V); γ (−10 %) and β (+6 %) each less well
#   (their sum sets z_max, their ratio the loops' shape), the preload k0·x0 +8.6 %.
LIBRARY_TOLERANCES = {
    "bingham": {"fc_a": 0.07, "fc_b": 0.05, "c0a": 0.02, "c0b": 0.01, "eps": 0.12, "eta": 0.01},
    "kwok-tanh": {"c_a": 0.04, "c_b": 0.01, "alpha_a": 0.08, "alpha_b": 0.1, "beta": 0.06, "delta": 0.04,
                  "eta": 0.03},
    "bouc-wen": {"c0a": 0.01, "c0b": 0.01, "k0": 0.05, "eta": 0.01, "alpha_a": 0.05, "alpha_b": 0.03,
                 "gamma": 0.2, "beta": 0.12},
}


@pytest.mark.parametrize("name", list(LIBRARY_TRUTH))
def test_the_fit_recovers_a_known_library_damper(name):
    """Each library model on its own synthetic record (2 s, 500 Hz, two levels, 1 % noise) and a
    record of other frequencies (1.5, 4 Hz) to validate: NRMSE at the noise floor (train; the
    validation within 25 %, kwok-tanh's k being weakly seen), the identifiable parameters within
    :data:`LIBRARY_TOLERANCES` (what is not identifiable: the comment above it)."""
    truth = _library_truth(name, **LIBRARY_TRUTH[name])
    fit = fit_damper(name, [_library_record(truth)], [_library_record(truth, 2, frequencies=(1.5, 4.0))])
    q, t = dict(fit.params.values), dict(truth.values)
    assert fit.params.model == name and fit.held == ()
    assert fit.nrmse_train < 1.03 * NOISE and fit.nrmse_validate < 1.25 * NOISE
    for key, tol in LIBRARY_TOLERANCES[name].items():
        assert abs(q[key] / t[key] - 1) < tol, f"{key}: {q[key] / t[key] - 1:+.3f}"
    if name == "bouc-wen":
        for v in (0.0, 6.0):
            got = (q["alpha_a"] + q["alpha_b"] * v) * math.sqrt(q["A"] / (q["beta"] + q["gamma"]))
            want = (t["alpha_a"] + t["alpha_b"] * v) * math.sqrt(t["A"] / (t["beta"] + t["gamma"]))
            assert got == pytest.approx(want, rel=0.03)
        assert q["k0"] * q["x0"] == pytest.approx(t["k0"] * t["x0"], rel=0.2)  # the preload
        assert (q["A"], q["n"]) == (t["A"], t["n"])  # held
    else:
        assert q["f0"] == pytest.approx(t["f0"], abs=0.02 * float(np.std(_library_record(truth).force)))


@pytest.mark.slow
def test_a_library_fit_writes_a_damper_file_every_command_takes(tmp_path, capsys):
    truth = _library_truth("bingham", **LIBRARY_TRUTH["bingham"])
    write_damper_csv(_library_record(truth), tmp_path / "train.csv")
    out = tmp_path / "fit"
    assert main(["damper", "fit", str(tmp_path / "train.csv"), "--model", "bingham", "--out", str(out),
                 "--no-progress", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["model"] == "bingham" and set(doc["params"]) == {"eta", *(k.name for k in MODELS["bingham"].keys)}
    loaded = load_params(damper=str(out / "damper.toml"))
    assert loaded.damper_model.model == "bingham" and dict(loaded.damper_model.values) == doc["params"]
    assert loaded.mr_damper == load_params().mr_damper  # the controllers' design model: the paper's
    assert main(["damper", "check", str(tmp_path / "train.csv"), "--damper", str(out / "damper.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["nrmse"] == pytest.approx(doc["nrmse"]["train"], rel=1e-12)


def test_the_fit_models_are_the_command_s_choices():
    assert MODELS_CLI == tuple(FIT_MODELS) == ("spencer", "bingham", "kwok-tanh", "bouc-wen", "spencer-quadratic",
                                               "spencer-cubic")
    for fm in FIT_MODELS.values():  # every fitted or held key is the model's own
        keys = set(FITTED) | {"A", "n", "x0"} if fm.name == "spencer" else {
            "eta", *(k.name for k in MODELS[fm.name].keys)}
        assert set(fm.log) | set(fm.linear) | set(fm.held) | {fm.offset} <= keys
