"""The hostile suite (issue 14): bad input as a new user or a careless script gives it.

Every case runs ``railmr`` in its own process (forked from a warm server, tests/hostile.py)
and asserts the exit code, exactly one stderr line without a traceback, and that the finished
results already in the output folder are byte-identical afterwards (nothing finished lost).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hostile import assert_one_line, csv_track, fingerprint

pytestmark = pytest.mark.slow  # every case is a railmr process (forked from a warm server)

BIG = "x" * 100_000
SEED_TOO_BIG = str(2**53 + 1)


@pytest.fixture(scope="module")
def railmr(warm_railmr):
    return warm_railmr


@pytest.fixture(scope="module")
def kept_run(railmr, tmp_path_factory):
    """A folder holding a finished run (the target of every bad ``run --out``)."""
    out = tmp_path_factory.mktemp("kept_run")
    proc = railmr("run", "--duration", "0.2", "--settle", "0", "--out", out)
    assert proc.rc == 0, proc.err
    return out, fingerprint(out)


@pytest.fixture(scope="module")
def kept_sweep(railmr, tmp_path_factory):
    """A folder holding a finished sweep (the target of every bad ``sweep --out``)."""
    out = tmp_path_factory.mktemp("kept_sweep")
    proc = railmr("sweep", "--duration", "0.2", "--settle", "0", "--engine", "analytic",
                  "--workers", "1", "--no-progress", "--seeds", "1-2", "--out", out)
    assert proc.rc == 0, proc.err
    return out, fingerprint(out)


RUN_CASES = [
    (["--settle", "-1"], 2, "--settle"),
    (["--settle", "nan"], 2, "--settle"),
    (["--settle", "inf"], 2, "--settle"),
    (["--settle", "nan", "--json"], 2, "--settle"),
    (["--level", "-5", "--track", "periodic"], 2, "--level"),
    (["--level", "nan"], 2, "--level"),
    (["--level", "inf"], 2, "--level"),
    (["--level", "-1"], 2, "--level"),
    (["--speed", "0"], 2, "--speed"),
    (["--speed", "-5"], 2, "--speed"),
    (["--speed", "nan"], 2, "--speed"),
    (["--speed", "inf"], 2, "finite"),
    (["--speed", "1e8"], 2, "alias"),
    (["--speed", "1e6"], 2, "139 m per step"),
    (["--speed", "1801"], 2, "at most 1800 km/h"),
    (["--speed", "1000", "--dt", "2e-3"], 2, "at most 450 km/h"),
    (["--duration", "0"], 2, "--duration"),
    (["--duration", "-1"], 2, "--duration"),
    (["--duration", "nan"], 2, "--duration"),
    (["--duration", "inf"], 2, "--duration"),
    (["--duration", "1e5"], 2, "memory"),
    (["--duration", "abc"], 2, "invalid float value"),
    (["--dt", "0"], 2, "--dt"),
    (["--dt", "-1e-3"], 2, "--dt"),
    (["--dt", "nan"], 2, "--dt"),
    (["--dt", "0.01"], 2, "above"),
    (["--dt", "1e-12"], 2, "memory"),
    (["--seed", "-1"], 2, "--seed"),
    (["--seed", SEED_TOO_BIG], 2, "2**53"),
    (["--seed", "1.5"], 2, "invalid int value"),
    (["--seed", "1e3"], 2, "invalid int value"),
    (["--mode", BIG], 2, "characters"),
    (["--mode", "skyhook-ish"], 2, "unknown --mode"),
    (["--track", "fra9"], 2, "unknown --track"),
    (["--track", BIG], 2, "characters"),
    (["--sensor-noise", "-1"], 2, "sensor_noise"),
    (["--sensor-noise", "nan"], 2, "sensor_noise"),
    (["--control-delay", "-1"], 2, "control_delay"),
    (["--control-delay", "nan"], 2, "control_delay"),
    (["--control-delay", "1e9"], 2, "control_delay"),
    (["--engine", "bogus"], 2, "invalid choice"),
    (["--device", "bogus"], 2, "invalid choice"),
    (["--wheelset-input", "bogus"], 2, "invalid choice"),
    (["--bogus-flag"], 2, "unrecognized arguments"),
    (["--params", "/nonexistent/p.toml"], 2, "not found"),
    (["--mode", "semiactive", "--controller-params", "/nonexistent/c.toml"], 2, "not found"),
    (["--params-sha256", "0" * 64], 2, "changed since the run was recorded"),
    (["--controller-params-sha256", "0" * 64], 2, "give both"),
    (["--mode", "passive-on", "--device", "viscous"], 2, "viscous"),
    (["--rerun", "x.rrd", "--rerun-fps", "0"], 2, "fps"),
    (["--rerun", "x.rrd", "--rerun-exaggeration", "nan"], 2, "exaggeration"),
    (["--level", "1e5"], 3, "diverged"),
]


@pytest.mark.parametrize("args, code, words", RUN_CASES, ids=[" ".join(a)[:40] for a, _, _ in RUN_CASES])
def test_run_flags(railmr, kept_run, args, code, words):
    out, before = kept_run
    proc = railmr("run", "--duration", "0.2", *args, "--out", out)
    assert_one_line(proc, code, words)
    assert fingerprint(out) == before


PARAM_CASES = [
    ("[vehicle]\nmc = " + "9" * 400 + "\n", 2, "too large for a 64-bit float"),
    ("[damper_controller]\nN = 1000000000000000000\n", 2, "from 1 to 10000"),
    ("[damper_controller]\nN = 0\n", 2, "from 1 to 10000"),
    ("[damper_controller]\nN = 1.5\n", 2, "whole number"),
    ("[vehicle]\nmc = 0\n", 2, "must be > 0"),
    ("[vehicle]\nmc = -1\n", 2, "must be > 0"),
    ('[vehicle]\nmc = "heavy"\n', 2, "must be a number"),
    ("[vehicle]\nmc = nan\n", 2, "must be finite"),
    ("[vehicle]\nmc = inf\n", 2, "must be finite"),
    ("[vehicle]\nmc = true\n", 2, "must be a number"),
    ("[vehicle]\nmc = [1, 2]\n", 2, "must be a number"),
    ("[vehicel]\nmc = 1\n", 2, "unknown section"),
    ("[vehicle]\nmcc = 1\n", 2, "did you mean 'mc'"),
    ("[vehicle]\n" + "k" * 100_000 + " = 1\n", 2, "characters"),
    ("vehicle = 3\n", 2, "must be a table"),
    ("[vehicle\n", 2, "not valid TOML"),
    (b"\xff\xfe\x00[vehicle]", 2, "not UTF-8"),
    ("# " + "x" * (1 << 20) + "\n", 2, "larger than"),
    ("[mr_damper]\ncsx = 1\n", 2, "unknown key"),
]


@pytest.mark.parametrize("content, code, words", PARAM_CASES, ids=[f"param{i}" for i in range(len(PARAM_CASES))])
def test_parameter_files(railmr, kept_run, tmp_path, content, code, words):
    out, before = kept_run
    path = tmp_path / "p.toml"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    assert_one_line(railmr("run", "--duration", "0.2", "--params", path, "--out", out), code, words)
    assert fingerprint(out) == before


@pytest.mark.parametrize("target, words", [("/dev/zero", "not a regular file"), ("dir", "not a regular file")])
def test_parameter_file_that_is_no_file(railmr, kept_run, tmp_path, target, words):
    out, before = kept_run
    path = target if target.startswith("/") else tmp_path
    assert_one_line(railmr("run", "--params", path, "--out", out), 2, words)
    assert fingerprint(out) == before


MUJOCO_CASES = [
    ("[vehicle]\na = 1e-12\n", 2, "[vehicle] a = 1e-12 m is too small"),
    ("[geometry]\nwheel_radius = 1e-12\n", 2, "[geometry] wheel_radius"),
    ("[vehicle]\nmt = 1e-6\n", 3, "at t = 0.0005 s: MuJoCo found"),
    ("[vehicle]\nkpz = 1e15\n", 3, "MuJoCo found a non-finite or huge"),
]


@pytest.mark.parametrize("content, code, words", MUJOCO_CASES, ids=[f"mujoco{i}" for i in range(len(MUJOCO_CASES))])
def test_mujoco_failures_name_the_cause(railmr, tmp_path, content, code, words):
    (tmp_path / "p.toml").write_text(content)
    proc = railmr("run", "--engine", "mujoco", "--duration", "0.2", "--params", "p.toml", cwd=tmp_path)
    assert_one_line(proc, code, words)
    assert "WARNING" not in proc.out + proc.err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


HEADER = "distance_m,z_right_m,z_left_m\n"
CSV_CASES = [
    ("", "empty file"),
    ("a,b,c\n1,2,3\n", "header must be"),
    (HEADER + "0,0,0\n1,0,0\n2,0,0\n", "need at least 4"),
    (HEADER + "0,0,0\n1,x,0\n2,0,0\n3,0,0\n", "is not a number"),
    (HEADER + "0,0,0\n1,nan,0\n2,0,0\n3,0,0\n", "must be finite"),
    (HEADER + "0,0,0\n2,0,0\n1,0,0\n3,0,0\n", "strictly increasing"),
    (HEADER + "0,0\n1,0\n", "expected 3 columns"),
    (b"\xff\xfe\x00\x01", "not a CSV text file"),
    ("x" * 200_000 + "\n", "not a CSV text file"),
    (BIG + ",b,c\n", "characters"),
]


@pytest.mark.parametrize("content, words", CSV_CASES, ids=[f"csv{i}" for i in range(len(CSV_CASES))])
def test_track_files(railmr, kept_run, tmp_path, content, words):
    out, before = kept_run
    path = tmp_path / "t.csv"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    assert_one_line(railmr("run", "--duration", "0.2", "--track", path, "--out", out), 2, words)
    assert fingerprint(out) == before


def test_track_file_checks(railmr, kept_run, tmp_path):
    out, before = kept_run
    assert_one_line(railmr("run", "--track", "/nonexistent/t.csv", "--out", out), 2, "not found")
    os.symlink("/dev/zero", tmp_path / "zero.csv")
    assert_one_line(railmr("run", "--track", tmp_path / "zero.csv", "--out", out), 2, "not a regular file")
    (tmp_path / "d.csv").mkdir()
    assert_one_line(railmr("run", "--track", tmp_path / "d.csv", "--out", out), 2, "not a regular file")  # a folder
    short = csv_track(tmp_path / "short.csv", length=60.0)
    assert_one_line(railmr("run", "--track", short, "--duration", "2", "--out", out), 2, "at most")
    fine = csv_track(tmp_path / "fine.csv", length=100.0, spacing=0.01)
    assert_one_line(railmr("run", "--track", fine, "--duration", "0.2", "--out", out), 2, "alias")
    assert fingerprint(out) == before
    ok = csv_track(tmp_path / "ok.csv", length=100.0)
    assert railmr("run", "--track", ok, "--duration", "0.5", "--json").rc == 0


def _sweep_cases(tmp: Path) -> list[tuple[list, str]]:
    (tmp / "bad.toml").write_text("modes = [\n")
    (tmp / "unknown.toml").write_text("speed = [100]\n")
    (tmp / "badp.toml").write_text("[vehicle]\nmc = -1\n")
    os.symlink("/dev/zero", tmp / "zero.toml")
    short = csv_track(tmp / "short.csv", length=60.0)
    return [
        (["--seeds", "0-100000000"], "more than the 100000 runs"),
        (["--seeds", SEED_TOO_BIG], "2**53"),
        (["--seeds", "1.5"], "not a whole number"),
        (["--seeds", "-1"], "from 0 to 2**53"),
        (["--seeds", "a-b"], "not a whole number"),
        (["--seeds", "1,,2"], "empty item"),
        (["--seeds", BIG], "characters"),
        (["--speeds", "-3"], "must be > 0"),
        (["--speeds", "nan"], "must be finite"),
        (["--speeds", "1e6"], "alias"),
        (["--levels", "-1"], "a finite number >= 0"),
        (["--levels", "inf"], "a number >= 0"),
        (["--dt", "0.01"], "above"),
        (["--dt", "3e-4", "--modes", "semiactive"], "whole multiple"),
        (["--tracks", str(short), "--duration", "2"], "at most"),
        (["--modes", "active"], "unknown mode"),
        (["--modes", BIG], "characters"),
        (["--tracks", "fra9"], "unknown track"),
        (["--spec", "/nonexistent/s.toml"], "not found"),
        (["--spec", str(tmp / "bad.toml")], "not valid TOML"),
        (["--spec", str(tmp / "unknown.toml")], "unknown key"),
        (["--spec", str(tmp / "zero.toml")], "not a regular file"),
        (["--workers", "0"], "workers must be from 1 to"),
        (["--workers", "100000"], "per core"),
        (["--duration", "nan"], "must be finite"),
        (["--settle", "-1"], "must be >= 0"),
        (["--sensor-noise", "-1"], "must be >= 0"),
        (["--params", str(tmp / "badp.toml")], "must be > 0"),
        (["--params", "/nonexistent/p.toml"], "not found"),
    ]


def test_sweep_inputs_fail_up_front(railmr, kept_sweep, tmp_path):
    """Each bad sweep exits 2 before its first run, and the finished sweep in the folder stays."""
    out, before = kept_sweep
    cases = _sweep_cases(tmp_path)
    assert len(cases) >= 25
    for args, words in cases:
        proc = railmr("sweep", "--duration", "0.2", "--engine", "analytic", "--workers", "1",
                      "--no-progress", "--out", out, *args)
        assert_one_line(proc, 2, words)
        assert fingerprint(out) == before, args


def test_other_commands(railmr, tmp_path):
    for args, words in [(["validate", "--duration", "1e6"], "memory"),
                        (["validate", "--duration", "nan"], "--duration"),
                        (["modes", "--params", "/dev/zero"], "not a regular file"),
                        (["matrices", "--config", "bogus"], "invalid choice"),
                        (["bogus-command"], "invalid choice"),
                        (["compare", "--controllers", BIG], "characters")]:
        assert_one_line(railmr(*args), 2, words)


def test_a_failed_recording_leaves_no_file(railmr, tmp_path):
    assert_one_line(railmr("run", "--duration", "0.2", "--rerun", "x.rrd", "--rerun-fps", "-1", cwd=tmp_path),
                    2, "fps")
    assert list(tmp_path.iterdir()) == []
