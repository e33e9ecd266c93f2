"""``--model full`` on the analytic engine (docs/model.md §11.7): the full vehicle of §11 stepped
with the vertical model's discretization and loop, on the vertical and lateral track inputs.

Measured 2026-12-21 (fra5, level 1, seed 1, 160 km/h, 2 s, passive): the car body's bounce and
pitch accelerations equal the vertical model's to 1.5e-14 of their RMS (the same physics; the
lateral input reaches the vertical plane only through roll), its roll does not (lateral motion
couples to roll through the suspension heights); lateral accelerations agree with second
differences of the passenger sites' rigid-body positions; 600 km/h (above the critical 520.9 km/h)
diverges, wheelset 3 leaving the 1 m bound at 2.57 s.
"""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from railmr_mj.analysis import comfort, weighting
from railmr_mj.analysis.comfort_lateral import LATERAL_KEYS
from railmr_mj.apps.cli import EXIT_BAD_INPUT, EXIT_DIVERGED, main
from railmr_mj.apps.run_args import parse_run_command
from railmr_mj.model.vehicle import ROLL_AXIS, Y_AXIS, Z_AXIS
from railmr_mj.model.vehicle_full import FullVehicleParams, full_vehicle_system
from railmr_mj.model.vehicle_kinematics import dof_index
from railmr_mj.sim.engines.analytic import full_plant, lateral_input_columns
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

SPEC = RunSpec(model="full", mode="passive", track="fra5", level=1.0, speed_kmh=160.0,
               duration=2.0, settle=0.5, seed=1)
ARGS = ["run", "--model", "full", "--track", "fra5", "--level", "1", "--speed-kmh", "160",
        "--seed", "1"]


@pytest.fixture(scope="module")
def runs():
    """The full run of SPEC, the vertical model on the same parameters and vertical track, and
    the full run without its yaw dampers."""
    params = SPEC.load_params()
    sc = SPEC.scenario(params)
    full = simulate(sc)
    vertical = simulate(dataclasses.replace(sc, model="vertical", lateral=None, lateral_profile=None))
    no_yaw = simulate(dataclasses.replace(sc, duration=1.0,  # 1 s: the pitch check needs no more
                                          lateral=dataclasses.replace(sc.lateral, yaw_damping=0.0)))
    return sc, full, vertical, no_yaw


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.sqrt(np.mean(np.square(b))))


def test_the_engine_steps_the_full_vehicle_of_its_stability_analysis():
    """The engine's state matrix (yaw dampers as spring elongations) has the eigenvalues of
    vehicle_full's (forces as states); a rigid lateral shift of vehicle and track is no force."""
    params = SPEC.load_params()
    full = FullVehicleParams(params, SPEC.lateral_params())
    plant = full_plant(full, "passive", "paper")
    ours = np.sort_complex(np.linalg.eigvals(plant.ss.A))
    theirs = np.sort_complex(np.linalg.eigvals(full_vehicle_system(full, params.vehicle.V).state_matrix()))
    assert np.max(np.abs(ours - theirs)) < 1e-9 * np.max(np.abs(theirs))
    index = dof_index(plant.vehicle)
    shift = np.zeros(plant.K.shape[0])
    for name in ("y_c", "y_t1", "y_t2", "y_w1", "y_w2", "y_w3", "y_w4"):
        shift[index[name]] = 1e-3  # everything 1 mm to the left, the rails too
    rails = np.full(8, 1e-3)
    cols = lateral_input_columns(plant.vehicle, params.vehicle.V)
    assert np.allclose(cols, plant.Fw[:, 16:], rtol=0, atol=0)
    assert np.max(np.abs(plant.K @ shift - cols @ rails)) < 1e-9 * np.max(np.abs(plant.K @ shift))
    assert np.max(np.abs(plant.K @ shift)) > 1.0  # the contacts alone would push back


def test_a_full_run_is_finite_and_its_vertical_plane_is_the_vertical_models(runs):
    """Bounce is the vertical model's to rounding. Pitch is with the yaw dampers removed: they
    are longitudinal lines at the secondary plane, so they resist pitch too (measured 4.5 % of
    the pitch RMS at most). Roll carries the lateral motion (hcs, hts, htp couple them)."""
    _sc, full, vertical, no_yaw = runs
    n = len(full.t)
    assert full.q.shape == (n, 23) and full.qdd.shape == (n, 9) and full.lateral.shape == (n, 5)
    assert full.wheelset_lateral.shape == full.creep_force.shape == (n, 4)
    assert full.lateral_rails.shape == (n, 8)
    for name in ("q", "qd", "qdd", "passenger", "lateral", "wheelset_lateral", "creep_force"):
        assert np.all(np.isfinite(getattr(full, name))), name
    assert np.max(np.abs(full.wheelset_lateral)) < 0.05  # stable: tens of mm at most
    assert _rel(full.qdd[:, 0], vertical.qdd[:, 0]) < 1e-12  # bounce: measured 1.4e-14
    first = slice(0, len(no_yaw.t))
    assert _rel(no_yaw.qdd[:, 0], vertical.qdd[first, 0]) < 1e-12
    assert _rel(no_yaw.qdd[:, 1], vertical.qdd[first, 1]) < 1e-12  # pitch without yaw dampers
    assert 0.01 < _rel(full.qdd[:, 1], vertical.qdd[:, 1]) < 0.1  # with them: measured 0.045
    assert _rel(full.qdd[:, 2], vertical.qdd[:, 2]) > 0.05  # roll: lateral couples to it
    rms = lambda a: float(np.sqrt(np.mean(a[1000:] ** 2)))  # noqa: E731  (from the 0.5 s settle)
    assert rms(full.qdd[:, 0]) == pytest.approx(rms(vertical.qdd[:, 0]), rel=1e-12)
    assert vertical.lateral is None and vertical.q.shape[1] == 9


def test_lateral_accelerations_are_the_second_differences_of_the_sites_positions(runs):
    """a_y = ÿ_c + x·ψ̈_c + z·θ̈c (θ roll, positive raising the right side): against the
    rigid-body position of each site (exact rotation of its arm), differenced twice in time."""
    sc, full, _vertical, _no_yaw = runs
    pas = sc.params.passenger
    q, dt = full.q, full.dt
    yc, psi, pitch, roll = q[:, 9], q[:, 10], q[:, 1], q[:, 2]
    rotvec = (roll[:, None] * np.array(ROLL_AXIS) + pitch[:, None] * np.array(Y_AXIS)
              + psi[:, None] * np.array(Z_AXIS))
    R = Rotation.from_rotvec(rotvec)
    arms = [(0.0, 0.0, 0.0)] + [(sx * pas.xd, -sy * pas.yd, pas.zd)
                                for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))]  # fr fl rr rl
    inner = slice(200, -200)  # away from the ends; a_y holds the rails' direct terms too
    for k, arm in enumerate(arms):
        y = yc + R.apply(arm)[:, 1]
        fd = (y[2:] - 2 * y[1:-1] + y[:-2]) / dt**2
        err = _rel(fd[inner], full.lateral[1:-1, k][inner])
        assert err < 2e-2, (comfort.LOCATIONS[k], err)
    assert np.allclose(full.lateral[:, 1], full.lateral[:, 2])  # fr and fl: same x and z
    assert _rel(full.lateral[:, 1], full.lateral[:, 0]) > 0.5  # the yaw term is there


def test_no_lateral_input_and_a_symmetric_vehicle_give_no_lateral_motion():
    """The rail-joint track (z_r = z_l, no lateral columns): every lateral output is zero."""
    spec = dataclasses.replace(SPEC, track="periodic", level=None, duration=1.0)
    res = simulate(spec.scenario())
    assert np.max(np.abs(res.qdd[:, 0])) > 0.1  # the vertical plane moves
    assert not np.any(res.lateral_rails)
    # Rounding only: the left and right elements' sums round differently (measured: a_y
    # and displacements far below these bounds, creep forces 1.2e-12 N on creep coefficients
    # of 1e7 N).
    assert np.max(np.abs(res.lateral)) < 1e-12  # m/s², against a vertical 0.1 m/s² and more
    assert np.max(np.abs(res.wheelset_lateral)) < 1e-15  # m
    assert np.max(np.abs(res.q[:, 9:])) < 1e-15  # m, rad
    assert np.max(np.abs(res.creep_force)) < 1e-9  # N


def test_the_cli_prints_the_lateral_metrics_and_writes_them(tmp_path, capsys, runs):
    _sc, full, _vertical, _no_yaw = runs
    out = tmp_path / "full"
    assert main(ARGS + ["--duration", "2", "--settle", "0.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "lateral ride comfort" in text and "lateral_car" in text and "nan" not in text
    assert "note: desired_infeasible is undefined (null): the run has no desired force" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "full" and summary["units"]["wheelset_lateral"] == "m"
    assert list(summary["comfort"]["car"])[-len(LATERAL_KEYS):] == list(LATERAL_KEYS)
    assert summary["comfort"]["fr"]["n_mv"] is None  # 1.5 s: no 5 s block
    series = np.load(out / "timeseries.npz")
    lateral = series["lateral"]
    assert np.array_equal(lateral, full.lateral)
    # Independent recomputation of the lateral metrics from the file's arrays.
    start = int(round(0.5 / full.dt))
    metrics = summary["metrics"]
    for k, loc in enumerate(comfort.LOCATIONS):
        wd = weighting.apply("Wd", lateral[:, k], full.dt)[start:]
        assert metrics[f"comfort_{loc}_wd_rms"] == pytest.approx(np.sqrt(np.mean(wd**2)), rel=1e-12)
        by = weighting.apply(weighting.SPERLING_Y, lateral[:, k], full.dt)[start:]
        wy = 4.42 * np.sqrt(np.mean(by**2)) ** 0.3
        assert metrics[f"comfort_{loc}_sperling_wy"] == pytest.approx(wy, rel=1e-12)
        for key in LATERAL_KEYS:
            value = metrics[f"comfort_{loc}_{key}"]
            assert value is None or np.isfinite(value)
    assert metrics["lateral_car"] == pytest.approx(np.sqrt(np.mean(lateral[start:, 0] ** 2)), rel=1e-12)
    rel = series["wheelset_lateral"][start:]
    assert metrics["wheelset_lateral"] == pytest.approx(np.sqrt(np.mean(rel**2)), rel=1e-12)


def test_a_controlled_law_runs_on_the_full_model_compiled_and_from_python_alike():
    """Skyhook, designed on (and measuring) the vertical plane: through the compiled control
    step inside the compiled loop, and from Python at each control step, the same numbers."""
    spec = dataclasses.replace(SPEC, mode="skyhook", duration=1.0)
    sc = spec.scenario()
    compiled = simulate(sc)
    python = simulate(dataclasses.replace(sc, compiled_control=False))
    assert np.all(np.isfinite(compiled.lateral)) and np.any(compiled.voltage_command > 0)
    assert np.any(compiled.voltage_command == 0)  # on-off: it switches
    np.testing.assert_allclose(python.qdd, compiled.qdd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(python.lateral, compiled.lateral, rtol=0, atol=1e-9)


def test_the_replay_command_and_the_spec_dict_carry_the_model():
    spec = SPEC.resolved()
    assert "--model" in spec.command() and parse_run_command(spec.command())[0] == spec
    assert RunSpec(**spec.to_dict()) == spec
    vertical = RunSpec()
    assert "--model" not in vertical.command() and "model" not in vertical.to_dict()


def test_full_model_refusals_are_one_line_exit_2(capsys):
    for extra in (["--design-model", "flexible"], ["--damper", "railway"]):
        assert main(ARGS + ["--duration", "1"] + extra) == EXIT_BAD_INPUT, extra
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "full" in err, err


def test_above_the_critical_speed_the_run_diverges_exit_3(capsys):
    """600 km/h, above the linear critical speed 520.9 km/h (§11.4): hunting grows until a
    wheelset leaves the 1 m bound (measured at 2.57 s on this track)."""
    code = main(["run", "--model", "full", "--track", "fra5", "--level", "1", "--speed-kmh", "600",
                 "--duration", "3", "--settle", "0.5", "--seed", "1"])
    assert code == EXIT_DIVERGED
    err = capsys.readouterr().err
    assert "diverged" in err and "wheelset" in err and "600 km/h" in err


@pytest.mark.slow
def test_a_10_s_full_run_its_speed_and_its_mean_comfort_index():
    spec = dataclasses.replace(SPEC, duration=10.0, settle=1.0, mode="passive-on")
    sc = spec.scenario()
    start = time.perf_counter()
    res = simulate(sc)
    wall = time.perf_counter() - start
    print(f"10 s --model full passive-on run: {wall:.3f} s wall ({10.0 / wall:.0f}x real time; "
          "docs/model.md §11.7 has the measured table); "
          f"engine's own {res.wall_time:.3f} s")
    assert wall < 10.0  # faster than real time even on a loaded machine; the goal is 50x
    metrics = res.metrics(spec.t_start)
    for loc in comfort.LOCATIONS:
        n_mv, n_mv_z = metrics[f"comfort_{loc}_n_mv"], metrics[f"comfort_{loc}_n_mv_z"]
        assert np.isfinite(n_mv) and n_mv > n_mv_z > 0  # one 5 s block; the lateral part adds
