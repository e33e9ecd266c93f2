"""Named vehicles (``--vehicle NAME|FILE``, data/vehicles/*.toml, docs/vehicles.md).

The physics checks hold the Manchester Benchmark coach to closed forms of its own masses and
stiffnesses; the plumbing checks that the name reaches every entry point, that the paper
vehicle is bit for bit the shipped parameters, and that a bad name or file fails in one line.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from railmr_mj.analysis.validate import eigenvalue_checks, matrix_checks
from railmr_mj.apps.compare import run_compare
from railmr_mj.apps.compare_spec import CompareSpec
from railmr_mj.apps.run_args import parse_run_command
from railmr_mj.apps.sweep_spec import Case, SweepError, SweepSpec
from railmr_mj.model.analytic import build_matrices, modes, state_space
from railmr_mj.model.params import (
    DEFAULT_VEHICLE,
    VEHICLE_SECTIONS,
    VEHICLES,
    ParamsError,
    default_params,
    load_params,
    vehicle_path,
    vehicle_source,
)
from railmr_mj.sim.mujoco.linearize import mujoco_modes
from railmr_mj.sim.runspec import RunSpec


@pytest.fixture(scope="module")
def man():
    return load_params(vehicle="manchester")


@pytest.fixture
def railmr(railmr_cli):
    """``railmr args…`` forked from the session's warm server (tests/conftest.py)."""
    return railmr_cli


def _undamped_hz(M: np.ndarray, K: np.ndarray) -> np.ndarray:
    return np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * np.pi)


# --- the files ------------------------------------------------------------------------------

def test_shipped_vehicles_and_the_paper_default():
    assert DEFAULT_VEHICLE == "paper" and {"paper", "manchester"} <= set(VEHICLES)
    # The paper vehicle overrides nothing: it is Table 2 as shipped, bit for bit.
    with vehicle_path("paper").open("rb") as fh:
        assert set(tomllib.load(fh)) == {"source"}
    assert load_params(vehicle="paper") == load_params() == default_params()
    assert load_params(vehicle="paper").digest() == default_params().digest()


def test_every_manchester_value_carries_its_source():
    """Each key line ends in a comment naming its source: [T], [R] or [C]."""
    text = vehicle_path("manchester").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    assert set(data) <= set(VEHICLE_SECTIONS) | {"source"}
    keys = [line for line in text.splitlines()
            if line and not line.startswith(("#", "[", "title", "reference"))]
    assert len(keys) == sum(len(t) for s, t in data.items() if s != "source")
    for line in keys:
        assert "#" in line and any(tag in line.split("#", 1)[1] for tag in ("[T]", "[R]", "[C]")), line
    assert "Iwnicki" in vehicle_source("manchester")["title"]


def test_manchester_values_as_transcribed(man):
    """The benchmark's vertical data (per vehicle; primary per axlebox, secondary per side)."""
    v = man.vehicle
    assert (v.mc, v.Icy, v.l) == (32000.0, 1.97e6, 9.5)
    assert (v.mt, v.Ity, v.b) == (2615.0, 1476.0, 1.28)
    assert (v.kpz, v.cpz, v.ksz, v.csz) == (1.2e6, 4.0e3, 4.3e5, 2.0e4)
    # What the file does not set stays the paper's (speed, heights other than htp).
    p = default_params().vehicle
    assert (v.V, v.hts, v.hcs, v.hwp) == (p.V, p.hts, p.hcs, p.hwp)
    assert man.passenger.xd == v.l  # over the bogie centres, the paper's own rule


# --- physics: closed forms of the Manchester coach ------------------------------------------

def test_manchester_bounce_frequencies_against_the_closed_form(man):
    """Bounce decouples exactly (the vehicle is symmetric): car body mc on the four secondary
    springs, the two bogies 2·mt on the eight primary springs below them,
        [mc 0; 0 2mt] ẍ + [4ks −4ks; −4ks 4ks+8kp] x = 0,
    and the car-body frequency lies just below that of mc on the series stiffness."""
    v = man.vehicle
    mat = build_matrices(man, "passive")
    nine = _undamped_hz(mat.M, mat.K)
    M2 = np.diag([v.mc, 2 * v.mt])
    K2 = np.array([[4 * v.ksz, -4 * v.ksz], [-4 * v.ksz, 4 * v.ksz + 8 * v.kpz]])
    car, bogie = _undamped_hz(M2, K2)
    assert np.min(np.abs(nine - car)) < 1e-9 * car
    assert np.min(np.abs(nine - bogie)) < 1e-9 * bogie
    series = 4 * v.ksz * 2 * v.kpz / (v.ksz + 2 * v.kpz)  # per corner: one ks on two kp
    quasi_static = math.sqrt(series / v.mc) / (2 * math.pi)
    assert 0.97 * quasi_static < car < quasi_static  # bogie inertia lowers it a little
    assert 1.0 < car < 1.15 and 7.0 < bogie < 8.0  # Hz: a passenger coach's ranges
    # The secondary suspension alone would put the car body at sqrt(4ks/mc)/2π:
    assert car < math.sqrt(4 * v.ksz / v.mc) / (2 * math.pi)


def test_manchester_car_pitch_against_the_closed_form(man):
    """Car-body pitch: Icy on the four secondary springs at ±l in series with the primaries
    (a bogie bouncing anti-phase), Icy·φ̈ = −4·ks·l²·φ quasi-statically on the series spring;
    the horizontal elements add hcs²·ksx, small against it (< 1 %)."""
    v = man.vehicle
    mat = build_matrices(man, "passive")
    r = modes(state_space(mat), mat)
    pitch = next(m for m in r["modes"] if m["dominant"] == "car pitch")["frequency_hz"]
    bounce = next(m for m in r["modes"] if m["dominant"] == "car bounce")["frequency_hz"]
    series = v.ksz * 2 * v.kpz / (v.ksz + 2 * v.kpz)
    closed = math.sqrt(4 * series * v.l ** 2 / v.Icy) / (2 * math.pi)
    assert pitch == pytest.approx(closed, rel=0.02)
    assert bounce < pitch  # Icy/(mc·l²) = 0.68 < 1: pitch is the stiffer mode


def test_both_engines_agree_on_the_manchester_coach(man):
    """The MuJoCo model built from the same description linearizes to the same M, C, K, Fu, Fw
    and eigenvalues (the `railmr validate` checks), and to the same modes."""
    for check in matrix_checks(man) + eigenvalue_checks(man):
        assert check.passed, (check.name, check.value)
    mat = build_matrices(man, "passive")
    an = [m["frequency_hz"] for m in modes(state_space(mat), mat)["modes"]]
    mj = [m["frequency_hz"] for m in mujoco_modes(man)["modes"]]
    np.testing.assert_allclose(sorted(mj), sorted(an), rtol=1e-5)


def test_the_vehicles_differ_where_their_data_differ(man):
    paper = build_matrices(default_params(), "passive")
    other = build_matrices(man, "passive")
    assert other.M[0, 0] == 32000.0 and paper.M[0, 0] == default_params().vehicle.mc
    assert not np.allclose(paper.K, other.K)


# --- errors ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_unknown_vehicle_is_a_one_line_did_you_mean(railmr):
    with pytest.raises(ParamsError, match=r"unknown vehicle 'manchster'; did you mean 'manchester'\?"):
        load_params(vehicle="manchster")
    with pytest.raises(ValueError, match="did you mean 'manchester'"):
        RunSpec(vehicle="manchster")
    with pytest.raises(SweepError, match="did you mean 'paper'"):
        SweepSpec(vehicle="papr")
    proc = railmr("modes", "--vehicle", "manchster")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "did you mean 'manchester'" in proc.stderr


def test_a_vehicle_file_refuses_other_sections_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mr_damper]\nc0a = 1.0\n")
    with pytest.raises(ParamsError, match=r"holds only \[vehicle\], \[geometry\], \[passenger\]"):
        load_params(vehicle=str(bad))
    with pytest.raises(ParamsError, match="vehicle file not found"):
        load_params(vehicle=str(tmp_path / "none.toml"))
    typo = tmp_path / "typo.toml"
    typo.write_text("[vehicle]\nMC = 1.0\n")
    with pytest.raises(ParamsError, match="unknown key 'MC' in \\[vehicle\\]"):
        load_params(vehicle=str(typo))


# --- a FILE, and the layering with --params -------------------------------------------------

@pytest.mark.slow
def test_a_vehicle_file_works_and_params_override_it(railmr, tmp_path):
    f = tmp_path / "heavy.toml"
    f.write_text("[vehicle]\nmc = 4.5e4\nksz = 3.0e5\n")
    p = load_params(vehicle=str(f))
    assert (p.vehicle.mc, p.vehicle.ksz) == (4.5e4, 3.0e5)
    assert p.replace("vehicle", mc=default_params().vehicle.mc, ksz=default_params().vehicle.ksz) \
        == default_params()
    over = tmp_path / "over.toml"
    over.write_text("[vehicle]\nmc = 5.0e4\n")
    assert load_params(over, vehicle=str(f)).vehicle.mc == 5.0e4  # --params comes after
    # A file of [vehicle] keys means the same as a vehicle as it does as --params.
    example = Path(__file__).parents[1] / "examples" / "changed_vehicle.toml"
    assert load_params(vehicle=str(example)) == load_params(example)
    proc = railmr("matrices", "--vehicle", str(f), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["M"][0][0] == 4.5e4


# --- every entry point ----------------------------------------------------------------------

def test_runspec_replay_and_sweep_carry_the_vehicle(tmp_path):
    spec = RunSpec(level="paper", mode="passive", vehicle="manchester", duration=2.0)
    again, _ = parse_run_command(spec.command())
    assert again.vehicle == "manchester" and again.load_params() == spec.load_params()
    assert "--vehicle" not in RunSpec(duration=2.0).command()  # paper: replays as before
    paper, man = (SweepSpec(modes="passive", vehicle=v, duration=2.0).cases()[0]
                  for v in ("paper", "manchester"))
    assert man.runspec().vehicle == "manchester" and man.run_parameters()["vehicle"] == "manchester"
    assert man.params_sha256 != paper.params_sha256 and man.run_id != paper.run_id
    assert "vehicle" not in paper.key()  # ids of sweeps before the option stay
    old = {k: v for k, v in paper.to_dict().items() if k != "vehicle"}
    assert Case.from_dict(old) == paper  # a case written before the option reads as paper
    f = tmp_path / "v.toml"
    f.write_text("[vehicle]\nmc = 3.2e4\n")
    toml = tmp_path / "sweep.toml"
    toml.write_text('modes = ["passive"]\nduration = 2.0\nvehicle = "v.toml"\n')
    from_file = SweepSpec.from_toml(toml)
    assert from_file.vehicle == str(f.resolve())
    case = from_file.cases()[0]
    assert case.key()["vehicle"] == "v.toml" and case.runspec().load_params().vehicle.mc == 3.2e4
    grid = CompareSpec.from_flags("skyhook", vehicle="manchester", duration=2.0).grid
    assert grid.vehicle == "manchester" and all(c.vehicle == "manchester" for c in grid.cases())


@pytest.mark.slow
def test_run_manchester_gives_finite_results(railmr):
    proc = railmr("run", "--vehicle", "manchester", "--mode", "passive", "--duration", "3",
                  "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["vehicle"] == "manchester"
    assert all(math.isfinite(x) and x > 0 for x in out["rms"].values() if x is not None)
    paper = json.loads(railmr("run", "--mode", "passive", "--duration", "3", "--json").stdout)
    assert out["rms"]["vertical"] != paper["rms"]["vertical"]


@pytest.mark.slow
def test_modes_command_names_the_vehicle(railmr):
    proc = railmr("modes", "--vehicle", "manchester")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("Modes of the passive manchester vehicle")
    out = json.loads(railmr("modes", "--vehicle", "manchester", "--json").stdout)
    bounce = next(m for m in out["modes"] if m["dominant"] == "car bounce")
    assert 1.0 < bounce["frequency_hz"] < 1.15



@pytest.mark.slow
def test_compare_runs_on_another_vehicle(tmp_path):
    """A comparison holds one vehicle, as it holds one damper: every run and the passive-best
    search are on it, and the report names it."""
    spec = CompareSpec.from_flags("skyhook", vehicle="manchester", seeds="1", duration=2.0,
                                  engine="analytic")
    summary, report = run_compare(spec, tmp_path, workers=1, progress=False, log=lambda *a: None)
    assert summary.missing == 0 and report.failed == 0
    assert {r["vehicle"] for r in report.rows} == {"manchester"}
    assert "vehicle **manchester**" in (tmp_path / "compare.md").read_text()
    saved = json.loads((tmp_path / "compare_spec.json").read_text())
    assert saved["grid"]["vehicle"] == "manchester"
    # passive-best's parameter file is the Manchester coach with its best csz
    best = next((tmp_path / "passive-best").glob("*.toml"))
    assert load_params(best).vehicle.mc == 32000.0
