"""The railmr command line: JSON shapes, exit codes, one-line errors."""

import json

import numpy as np
import pytest

from railmr_mj.apps.cli import main
from railmr_mj.model.analytic import build_matrices
from railmr_mj.model.params import default_params
from railmr_mj.sim.bounds import settle_warning

pytestmark = pytest.mark.slow  # each test runs railmr in a process of its own


@pytest.fixture
def railmr(railmr_cli):
    """``railmr args…`` forked from the session's warm server (tests/conftest.py)."""
    return railmr_cli


def test_matrices_json_equals_the_model(railmr):
    proc = railmr("matrices", "--config", "mr", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    m = build_matrices(default_params(), "mr")
    for name in ("M", "C", "K", "Fu", "Fw"):
        assert np.allclose(out[name], getattr(m, name))
    assert np.array(out["Fw"]).shape == (9, 16)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_modes_json(railmr, engine):
    proc = railmr("modes", "--json", "--engine", engine)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert len(out["eigenvalues"]) == 18
    assert {"frequency_hz", "damping_ratio", "dominant"} <= set(out["modes"][0])


def test_run_json_and_out_files(railmr, tmp_path):
    proc = railmr("run", "--mode", "passive-on", "--duration", "2", "--level", "0.04", "--json",
                  "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["rms"]["vertical"] > 0 and set(out["rms"]) >= {"vertical", "pitch", "roll", "fr", "rl"}
    data = np.load(tmp_path / "timeseries.npz")
    assert data["qdd"].shape == (4001, 9) and np.isfinite(data["force"]).all()
    assert json.loads((tmp_path / "summary.json").read_text())["rms"] == out["rms"]


@pytest.mark.parametrize("args, words", [
    (["run", "--mode", "skyhook-ish"], "unknown --mode 'skyhook-ish'; valid: passive"),
    (["run", "--track", "fra9"], "valid: fra1"),
    (["run", "--speed-kmh", "-5"], "--speed-kmh must be > 0"),
    (["run", "--speed", "-5"], "--speed-kmh must be > 0"),  # the old spelling still parses
    (["run", "--track", "/nonexistent/profile.csv"], "not found"),
    (["run", "--mode", "passive,passive"], "distinct comma-separated modes"),
    (["run", "--mode", "passive,skyhook-ish"], "unknown --mode 'skyhook-ish'"),
    (["view", "/nonexistent/run.rrd"], "no recording at /nonexistent/run.rrd"),
    *((cmd, "unknown damper 'rail'; valid: paper, railway") if cmd[0] not in ("run",) else
      (cmd, "unknown --damper 'rail'; valid: paper, railway")
      for cmd in (["run", "--damper", "rail"], ["sweep", "--damper", "rail", "--out", "/tmp/x"],
                  ["reproduce", "--damper", "rail"], ["validate", "--damper", "rail"],
                  ["damper-demo", "--damper", "rail"], ["modes", "--damper", "rail"])),
])
def test_bad_input_exit_2_one_line(railmr, args, words):
    proc = railmr(*args)
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and words in err[0], proc.stderr


def test_run_several_modes_one_track_one_comparison_recording(railmr, tmp_path):
    """``--mode A,B``: each mode on the same track; JSON is the list of the one-mode reports,
    --out one directory per mode, --rerun one file holding both runs."""
    args = ["--duration", "1", "--level", "0.04", "--seed", "5", "--json"]
    proc = railmr("run", "--mode", "passive-on,semiactive", *args, "--out", str(tmp_path / "out"),
                  "--rerun", str(tmp_path / "cmp.rrd"), "--rerun-fps", "10")
    assert proc.returncode == 0, proc.stderr
    reports = json.loads(proc.stdout)
    assert [r["mode"] for r in reports] == ["passive-on", "semiactive"]
    single = json.loads(railmr("run", "--mode", "semiactive", *args).stdout)
    assert reports[1]["rms"] == single["rms"]  # the same run as alone
    assert reports[0]["rms"] != reports[1]["rms"]
    for r in reports:
        summary = json.loads((tmp_path / "out" / r["mode"] / "summary.json").read_text())
        assert summary["manifest"]["command"][:4] == ["railmr", "run", "--mode", r["mode"]]  # replays it alone
    from rerun.chunk import RrdReader

    entities = {c.entity_path for c in RrdReader(tmp_path / "cmp.rrd").stream()}
    assert {"/passive-on/car_body", "/semiactive/car_body", "/semiactive/damper/lr/force"} <= entities


def test_divergence_exit_3(railmr):
    proc = railmr("run", "--level", "1e5", "--duration", "2")
    assert proc.returncode == 3 and "diverged at t =" in proc.stderr


def _csv(path, rows):
    path.write_text("distance_m,z_right_m,z_left_m\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows))
    return path


def test_csv_length_unit_on_the_command_line(railmr, tmp_path):
    """A millimetre CSV: refused in one line naming the unit; with --length-unit mm, the same
    run as the metre file."""
    mm_rows = [(250.0 * i, float(np.round(8 * np.sin(0.002 * 250 * i)) / 8), 0.5) for i in range(481)]
    mm = _csv(tmp_path / "mm.csv", mm_rows)
    metres = _csv(tmp_path / "m.csv", [(a / 1000, b / 1000, c / 1000) for a, b, c in mm_rows])
    proc = railmr("run", "--track", str(mm), "--duration", "0.6")
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1, proc.stderr
    assert "looks like millimetres: pass --length-unit mm" in err[0]
    runs = [railmr("run", "--track", str(path), "--duration", "0.6", "--settle", "0.1", "--json", *unit)
            for path, unit in ((metres, ()), (mm, ("--length-unit", "mm")))]
    assert all(p.returncode == 0 and not p.stderr for p in runs), [p.stderr for p in runs]
    a, b = (json.loads(p.stdout) for p in runs)
    assert a["metrics"] == b["metrics"] and a["rms"]["vertical"] > 0
    proc = railmr("run", "--track", "fra6", "--length-unit", "mm")
    assert proc.returncode == 2 and "is the unit of a CSV track" in proc.stderr


@pytest.mark.parametrize("args, words", [
    (["run", "--mode", "skyhok"], "did you mean 'skyhook'?"),
    (["run", "--mode", "Skyhook"], "did you mean 'skyhook'?"),
    (["run", "--mode", "passive,groundhok"], "did you mean 'groundhook'?"),
    (["run", "--track", "fra7"], "did you mean 'fra6'?"),
    (["run", "--track", "erri-hihg"], "did you mean 'erri-high'?"),
    (["run", "--device", "viscos"], "did you mean 'viscous'?"),
    (["run", "--damper", "Railway"], "did you mean 'railway'?"),
    (["run", "--engine", "mujoc"], "did you mean 'mujoco'?"),
    (["run", "--length-unit", "MM"], "did you mean 'mm'?"),
    (["sweep", "--modes", "lqr,skyhok", "--out", "/tmp/x"], "unknown mode 'lqr'"),
    (["sweep", "--modes", "skyhok", "--out", "/tmp/x"], "did you mean 'skyhook'?"),
    (["sweep", "--tracks", "fra0", "--out", "/tmp/x"], "or FILE.csv; did you mean"),
    (["compare", "--controllers", "clipped-optimum", "--out", "/tmp/x"], "did you mean 'clipped-optimal'?"),
    (["compare", "--controllers", "passive-bset", "--out", "/tmp/x"], "did you mean 'passive-best'?"),
    (["modes", "--damper", "papr"], "did you mean 'paper'?"),
])
def test_misspelled_names_suggest_the_nearest(railmr, args, words):
    proc = railmr(*args)
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1 and words in err[0], proc.stderr


def test_unrelated_name_gets_no_guess(railmr):
    proc = railmr("run", "--mode", "zzzzzz")
    assert proc.returncode == 2 and "valid: passive" in proc.stderr and "did you mean" not in proc.stderr


def test_run_shorter_than_twice_the_settle_time_warns_in_one_line(railmr):
    proc = railmr("run", "--duration", "0.5", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["metrics_from_s"] == 0.25  # the numbers stay as they were
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("railmr: warning: --duration 0.5 s is shorter than "
                                               "twice --settle 1 s: the metrics start at t = 0.25 s")
    proc = railmr("run", "--duration", "0.5", "--settle", "0.25", "--json")
    assert proc.returncode == 0 and proc.stderr == ""


def test_sweep_shorter_than_twice_the_settle_time_warns_like_run(tmp_path, capsys):
    # The same function words run's, sweep's and compare's warning (run_args.warn_short_run).
    assert main(["sweep", "--speed-kmh", "160", "--seeds", "1", "--duration", "0.5", "--workers", "1",
                 "--no-progress", "--json", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["railmr: warning: " + settle_warning(0.5, 1.0)]
    assert json.loads((tmp_path / "sweep.json").read_text())["spec"]["speeds"] == [160.0]


@pytest.mark.parametrize("config", ["passive", "mr"])
def test_modes_one_entry_per_dof(railmr, config):
    """9 DOF, 9 modes: an overdamped pair (two real eigenvalues) is one entry, said as such."""
    out = json.loads(railmr("modes", "--json", "--config", config).stdout)
    assert len(out["eigenvalues"]) == 18 and len(out["modes"]) == 9
    labels = [m["dominant"] for m in out["modes"]]
    assert len(set(labels)) == 9, labels
    freqs = [m["frequency_hz"] for m in out["modes"]]
    assert freqs == sorted(freqs)
    pairs = [m for m in out["modes"] if m["kind"] == "overdamped"]
    assert len(pairs) == (2 if config == "passive" else 0)
    for m in pairs:
        r1, r2 = m["decay_rates"]
        assert m["damping_ratio"] > 1 and m["frequency_hz"] == pytest.approx(np.sqrt(r1 * r2) / (2 * np.pi))
        for r in (r1, r2):  # both real eigenvalues of the pair, each listed once in eigenvalues
            assert sum(abs(e[0] + r) < 1e-9 * r and e[1] == 0 for e in out["eigenvalues"]) == 1
    text = railmr("modes", "--config", config).stdout
    assert text.count("(overdamped pair: decay rates") == len(pairs)
