"""The hostile suite on the surfaces added since issue 14 (issue 25 item 3): flexible-body and
lateral parameters, ``railmr stability``, ``railmr damper fit/check/map``, ``run``/``validate
--model full`` and the batch engine.

Every case calls ``railmr`` in this process (``railmr_mj.apps.cli.main``) and asserts the exit
code, one stderr line naming the cause without a traceback, no NaN in stdout, and that nothing
was written that could be taken for a result (docs/reliability.md, "New surfaces").
"""

from __future__ import annotations

import dataclasses
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from railmr_mj.analysis.damper_fit import DamperFit, _uncertainty
from railmr_mj.apps.cli import main
from railmr_mj.apps.damper_cli import damper_toml, fit_report
from railmr_mj.model.damper_record import DamperRecord, read_damper_csv
from railmr_mj.model.params import load_params
from railmr_mj.model.track import TrackError
from railmr_mj.sim.engines.analytic_batch import BatchError, RunFailure, run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Result, SimulationDiverged

NOTICE = "railmr: compiling kernels"  # the first-use notice of a cold numba cache, not an error


def cli(capsys, *argv) -> tuple[int, str, str]:
    """``railmr *argv`` in this process: (exit code, stdout, the stderr line)."""
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    lines = [line for line in cap.err.splitlines() if line.strip() and not line.startswith(NOTICE)]
    assert "Traceback" not in cap.err and "Warning" not in cap.err, cap.err[-2000:]
    assert not re.search(r"\bnan\b", cap.out, re.IGNORECASE), cap.out[-2000:]
    return rc, cap.out, "\n".join(lines)


def refused(capsys, words: str, *argv, code: int = 2) -> str:
    rc, out, err = cli(capsys, *argv)
    assert rc == code, (rc, err)
    assert len(err.splitlines()) == 1 and err.startswith("railmr"), err
    assert "internal error" not in err and words in err, err
    return err


def toml(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# --- (a) flexible-body parameters -------------------------------------------------------------

@pytest.mark.parametrize("body, words", [
    ("modes = 3\nEI = -1", "EI must be > 0"),
    ("modes = 3\nEI = nan", "EI must be finite"),
    ("modes = 3\nmass_per_length = 1e-300", "mass_per_length"),  # was "Singular matrix"
    ("modes = 3\ndamping_ratio = 1", "damping_ratio"),  # was accepted: no bending mode left
    ("modes = 3\ndamping_ratio = -0.1", "damping_ratio must be >= 0"),
    ("modes = 1000000", "modes must be a whole number"),
    ("modes = 2.5", "modes must be a whole number"),
])
def test_impossible_flexible_body_is_refused(capsys, tmp_path, body, words):
    f = toml(tmp_path, "flex.toml", f"[flexible_car_body]\n{body}\n")
    refused(capsys, words, "run", "--params", f, "--duration", "0.1", "--settle", "0",
            "--engine", "analytic", "--out", tmp_path / "out")
    assert not (tmp_path / "out" / "summary.json").exists()


# --- (b) lateral parameters -------------------------------------------------------------------

@pytest.mark.parametrize("body, words", [
    ("[lateral]\nconicity = 0", "conicity"),
    ("[lateral]\nconicity = 1", "conicity must be in (0, 1)"),
    ("[lateral]\nf22 = 0", "f22"),
    ("[lateral]\nyaw_stiffness = 0", "yaw_stiffness"),
    ("[lateral_devices]\ndevices = \"hydraulic\"", "devices must be one of"),
    ("[lateral_devices]\ndamper = \"nosuch\"", "damper must be one of"),
    ("[nonlinear]\nflange_clearance = 0", "flange clearance must be > 0"),  # was ignored
    ("[nonlinear]\nfriction = -1", "friction"),
])
def test_impossible_lateral_parameters_are_refused(capsys, tmp_path, body, words):
    """By the linear stability scan too: a [nonlinear] value it does not use is still checked."""
    f = toml(tmp_path, "lat.toml", body + "\n")
    refused(capsys, words, "stability", "--model", "full", "--params", f, "--speeds", "100:300:100",
            "--out", tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("body", ["[lateral]\nyaw_stiffness = 1e300", "[lateral]\nyaw_damping = 1e300",
                                  "[lateral]\naxle_load = 1e300", "[lateral]\nrolling_radius = 1e-300"])
def test_a_model_out_of_scale_is_refused_not_reported(capsys, tmp_path, body):
    """Values that pass every rule but leave the eigenvalues meaningless (0 Hz, 1e75 Hz or NaN
    damping ratios were printed as a result) are refused at the speed where they break."""
    f = toml(tmp_path, "lat.toml", body + "\n")
    refused(capsys, "out of scale", "stability", "--model", "full", "--params", f, "--speeds", "100:300:100")


# --- (c) railmr stability ---------------------------------------------------------------------

@pytest.mark.parametrize("speeds, words", [
    ("400:100:10", "empty or reversed"),
    ("100:200:200", "leaves one speed"),
    ("1:1e6:0.01", "at most"),
    ("1e300:1e301:1e299", "km/h"),  # was accepted: eigenvalues of a vehicle faster than light
    ("1e-300:1e-299:1e-301", "km/h"),  # was a non-finite damping matrix / NaN damping ratios
])
def test_a_bad_speed_grid_is_one_line(capsys, speeds, words):
    refused(capsys, words, "stability", "--model", "wheelset", "--speeds", speeds)


def test_nonlinear_at_a_crawl_is_refused_not_hung(capsys):
    """Creep damping grows as 1/V: at 1 km/h the RK4 step is 60 µs and the scan ran for minutes."""
    refused(capsys, "km/h", "stability", "--model", "wheelset", "--speeds", "1:2:1", "--nonlinear")


# --- (d) railmr damper fit / check / map ------------------------------------------------------

def _record(force, x=None, v=None, t=None, bom=False) -> str:
    t = np.arange(200) * 1e-3 if t is None else t
    x = 0.005 * np.sin(2 * np.pi * 5 * t) if x is None else x
    v = np.zeros_like(t) if v is None else v
    rows = "".join(f"{float(a)!r},{float(b)!r},{float(c)!r},{float(d)!r}\n"
                   for a, b, c, d in zip(t, x, force(t), v))
    return ("\ufeff" if bom else "") + "t,x,F,v\n" + rows


def _sine(t):
    return 1000.0 * np.sin(2 * np.pi * 5 * t)


@pytest.mark.parametrize("text, words", [
    (_record(lambda t: 0 * t), "force is zero"),  # was written, then an internal error
    (_record(lambda t: 0 * t + 100.0), "force does not vary"),  # was an OverflowError
    (_record(lambda t: 1e-300 * np.sin(t)), "force does not vary"),
    (_record(_sine, x=1e-300 * np.sin(np.arange(200) * 1e-3)), "displacement does not move"),
    (_record(_sine, v=np.full(200, 1e6)), "a command of"),
])
def test_a_record_without_a_damper_in_it_is_refused(capsys, tmp_path, text, words):
    data = toml(tmp_path, "r.csv", text)
    refused(capsys, words, "damper", "fit", data, "--out", tmp_path / "fit", "--no-progress")
    assert not any((tmp_path / "fit").glob("[!.]*"))  # no fit.json, no damper.toml
    refused(capsys, words, "damper", "check", data, "--damper", "paper")


def test_a_utf8_bom_header_is_read(tmp_path):
    """Spreadsheets write a byte-order mark before the header: it was 'unknown column \\ufefft'."""
    (tmp_path / "r.csv").write_text(_record(_sine, bom=True), encoding="utf-8")
    assert read_damper_csv(tmp_path / "r.csv").force.size == 200


def test_an_unconverged_fit_is_marked_in_its_damper_file(tmp_path):
    """A fit whose refinement stopped at its iteration limit: fit.json says converged false,
    and damper.toml (which any --damper takes) says so in its first line."""
    rec = DamperRecord("r.csv", 1e-3, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), "voltage", True)
    p = load_params().mr_damper
    fit = DamperFit(p, 0.5, float("nan"), 1.0, {}, (), False, 1, 0.0)
    doc = fit_report(fit, [rec], [])
    assert doc["converged"] is False
    assert damper_toml(p, doc).startswith("# NOT CONVERGED")
    done = damper_toml(p, fit_report(dataclasses.replace(fit, converged=True), [rec], []))
    assert "NOT CONVERGED" not in done


def test_an_unbounded_uncertainty_is_inf_not_an_overflow():
    """A force unrelated to the motion (noise) gives log-space σ above 709.78: math.expm1 raised
    OverflowError, an internal error of ``damper fit``; it is an unbounded (inf) uncertainty."""
    samples, free = 102, ["c0a", "k0"]
    sol = SimpleNamespace(cost=0.5 * 1e6 * (samples - len(free)), jac=np.eye(2))  # σ = 1000
    assert _uncertainty(sol, free, samples) == {"c0a": math.inf, "k0": math.inf}
    sol = SimpleNamespace(cost=0.5 * 1e-4 * (samples - len(free)), jac=np.eye(2))  # σ = 0.01
    assert _uncertainty(sol, free, samples)["c0a"] == pytest.approx(math.expm1(0.01), rel=1e-12)


@pytest.mark.parametrize("flags, words", [
    (["--c-off", "60000:0:7"], "--c-off"),
    (["--c-off", "0:60000:0"], "--c-off"),
    (["--c-off", "nan:1:3"], "--c-off"),
    (["--c-on=-1:340000:6"], "cannot be negative"),
])
def test_a_bad_map_grid_is_one_line(capsys, tmp_path, flags, words):
    refused(capsys, words, "damper", "map", *flags, "--out", tmp_path / "map", "--no-progress",
            "--duration", "0.2")
    assert not (tmp_path / "map" / "map.json").exists()


# --- (e) run / validate --model full ----------------------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["run", "--model", "full", "--engine", "mujoco", "--mode", "lateral-skyhook"], "analytic engine only"),
    (["run", "--model", "full", "--design-model", "flexible"], "no --design-model flexible"),
    (["validate", "--model", "full", "--speed-kmh", "600"], "unstable there"),
])
def test_full_vehicle_misuse_is_one_line(capsys, tmp_path, argv, words):
    refused(capsys, words, *argv, "--duration", "0.1", *(["--settle", "0", "--out", tmp_path / "o"]
                                                          if argv[0] == "run" else []))
    assert not (tmp_path / "o" / "summary.json").exists()


# --- (f) the batch engine ---------------------------------------------------------------------

@pytest.mark.slow  # 0.5-1.2 s: three short batches
def test_one_diverging_run_in_a_batch_fails_alone():
    """With failed="none" a run that diverges has None in its place and the others their
    Results, bit for bit those of a batch without it (a sweep then runs it alone for its own
    error); the default still raises, naming the run."""
    good = [RunSpec(level="paper", duration=0.05, settle=0.0, seed=s).scenario() for s in (1, 2)]
    bad = RunSpec(level=1e5, duration=0.05, settle=0.0, seed=3).scenario()
    out = run_batch([good[0], bad, good[1]], failed="none")
    assert out[1] is None
    alone = run_batch(good)
    for got, want in zip((out[0], out[2]), alone):
        assert isinstance(got, Result)
        np.testing.assert_array_equal(got.q, want.q)
    with pytest.raises(SimulationDiverged, match="batched run 1"):
        run_batch([good[0], bad])


@pytest.mark.slow  # about 1 s: four short batches
def test_a_run_whose_set_up_fails_fails_alone_with_its_error():
    """A direct call with failed="error": a run whose set-up fails (its track is too short for
    it), one that cannot batch (sensor noise) and one that diverges each come back as that run's
    RunFailure with its own error, and the others finish bit for bit as a batch without them
    (a fixed voltage and a compiled law); "none" gives None there; the default raises the set-up
    error as the single run does."""
    def spec(mode, seed, level="paper", **kw):
        return RunSpec(level=level, mode=mode, duration=0.05, settle=0.0, seed=seed, **kw)

    fixed = spec("passive-on", 1).scenario()  # no controller object: reusable across batches
    sc = spec("passive-on", 4).scenario()  # wheelset 4 starts 1 km before the profile: a TrackError
    short = dataclasses.replace(sc, profile=dataclasses.replace(sc.profile, start=-1e3))
    noisy = spec("skyhook", 5, sensor_noise=0.01).scenario()
    diverging = spec("passive-on", 3, level=1e5).scenario()
    out = run_batch([noisy, fixed, short, spec("skyhook", 2).scenario(), diverging], failed="error")
    assert [type(r).__name__ for r in out] == ["RunFailure", "Result", "RunFailure", "Result", "RunFailure"]
    assert [r.index for r in out if isinstance(r, RunFailure)] == [0, 2, 4]
    assert isinstance(out[0].error, BatchError) and "sensor noise" in out[0].message
    assert isinstance(out[2].error, TrackError) and "before the start" in out[2].message
    assert isinstance(out[4].error, SimulationDiverged) and out[4].message.startswith("batched run 4")
    for got, want in zip((out[1], out[3]), run_batch([fixed, spec("skyhook", 2).scenario()]), strict=True):
        for name in ("q", "qd", "force", "voltage_command", "voltage", "passenger"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert run_batch([short, fixed], failed="none")[0] is None
    with pytest.raises(TrackError, match="before the start"):
        run_batch([fixed, short])
