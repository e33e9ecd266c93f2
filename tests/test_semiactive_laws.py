"""The semiactive laws of the benchmark: one physical property of each, on both engines."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.groundhook import Groundhook
from controllers.lyapunov import lyapunov_matrix
from controllers.registry import MODES, make_controller
from controllers.velocity_estimate import BandLimitedIntegrator, DamperKinematics
from railmr_mj.analysis.passive_best import best_viscous_damper
from railmr_mj.model.analytic import build_matrices, passenger_matrix, state_space
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

LAWS = ("skyhook", "skyhook-continuous", "modal-skyhook", "groundhook", "hybrid",
        "clipped-optimal", "lyapunov")
ENGINES = ("analytic", "mujoco")
VMAX = 12.0


def _run(mode: str, engine: str, duration: float = 4.0, **kw):
    spec = RunSpec(level="paper", mode=mode, engine=engine, duration=duration, seed=7, **kw)
    return spec, simulate(spec.scenario(), engine=engine)


@pytest.fixture(scope="module")
def runs():
    return {(m, e): _run(m, e, duration=2.0)[1] for m in LAWS for e in ENGINES}  # 1 s after the settle


def test_every_law_is_registered_with_a_citation_and_reads_no_true_state():
    for name in LAWS:
        e = MODES[name]
        assert e.citation and e.description and not e.reference
        assert not getattr(make_controller(name, _run_params()), "reads_true_state", False)
    assert MODES["ideal-semiactive"].reference and MODES["ideal-semiactive"].device == "ideal-semiactive"


def _run_params():
    return RunSpec().load_params()


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("law", ["skyhook", "groundhook", "hybrid", "clipped-optimal", "lyapunov"])
def test_two_state_laws_only_command_zero_or_vmax(runs, law, engine):
    v = runs[(law, engine)].voltage_command
    assert set(np.unique(v)) <= {0.0, VMAX}
    assert 0.05 < np.mean(v == VMAX) < 0.95  # they switch, neither stuck on nor off


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("law", LAWS)
def test_no_law_makes_the_mr_damper_inject_energy(runs, law, engine):
    res = runs[(law, engine)]
    w = res.window(1.0)
    power = np.mean(res.force[w] * res.deflection_rate[w], axis=0)  # W, per damper
    assert np.all(power < 0)


@pytest.mark.parametrize("law", LAWS)
def test_the_two_engines_agree_on_each_law(runs, law):
    a, m = runs[(law, "analytic")], runs[(law, "mujoco")]
    w = a.window(1.0)
    ra, rm = np.sqrt(np.mean(a.qdd[w, 0] ** 2)), np.sqrt(np.mean(m.qdd[w, 0] ** 2))
    assert rm == pytest.approx(ra, rel=0.02)


@pytest.mark.parametrize("law", ["skyhook", "skyhook-continuous", "modal-skyhook"])
def test_skyhook_laws_ask_for_a_force_against_the_car_body_velocity(law):
    """Their desired force opposes the car-body velocity above each damper (a sky damper);
    checked on a known velocity through the law's own block."""
    ctl = make_controller(law, _run_params())
    qd = np.zeros(9)
    qd[0] = 0.1  # car body moving up at 0.1 m/s, nothing else
    fd = ctl.desired(qd)
    assert np.all(fd < 0)
    if law == "modal-skyhook":  # bounce alone: the four dampers share it equally
        assert np.allclose(fd, fd[0])
        assert fd.sum() == pytest.approx(-_run_params().semiactive_laws.c_bounce * 0.1)


def test_continuous_skyhook_follows_its_force_inside_the_damper_range():
    p = _run_params()
    ctl = make_controller("skyhook-continuous", p)
    d = p.mr_damper
    rate = np.array([-0.01, -0.01, 0.01, 0.01])  # m/s
    c_mid = d.c1a + 0.5 * VMAX * d.c1b  # a damping half-way up the damper's range
    fd = np.array([c_mid * 0.01, 1e9, -c_mid * 0.01, 50.0])  # last: wrong sign (infeasible)
    v = ctl.voltages(fd, rate)
    assert v[0] == pytest.approx(0.5 * VMAX) and v[2] == pytest.approx(0.5 * VMAX)
    assert v[1] == VMAX  # more than the damper gives: clipped at Vmax
    assert v[3] == 0.0  # a force the damper cannot push: 0 V


def test_groundhook_with_the_truck_fixed_is_a_passive_damper():
    """With the truck still (v_t = 0), groundhook wants no force: the damper sits at 0 V, a
    passive damper, whatever the car body does."""
    ctl = Groundhook(_run_params())
    for qd in np.random.default_rng(0).normal(0, 0.1, (50, 9)):
        qd[3:] = 0.0  # both trucks fixed
        fd = ctl.desired(qd)
        assert np.allclose(fd, 0.0)
        rate = ctl.kin.car_velocity(qd) - ctl.kin.truck_velocity(qd)
        assert np.all(ctl.voltages(fd, rate) == 0.0)


def test_band_limited_integration_gives_velocity_above_its_corner_and_rejects_an_offset():
    dt, f = 1e-3, 1.5
    integ = BandLimitedIntegrator(0.2, dt, n=1)
    t = np.arange(0.0, 20.0, dt)
    v = np.array([integ.step(np.array([np.cos(2 * np.pi * f * tk) + 0.05]))[0] for tk in t])
    tail = t >= 20.0 - 6 / f  # six whole periods, after the start-up
    exact = np.sin(2 * np.pi * f * t) / (2 * np.pi * f)
    amp = np.sqrt(2 * np.mean(v[tail] ** 2))
    assert amp == pytest.approx(1 / (2 * np.pi * f), rel=0.03)  # the integral, within 3 %
    assert abs(np.mean(v[tail])) < 2e-3  # the 0.05 m/s² offset gives no velocity drift
    # Its phase leads the integral by that of the 0.2 Hz high-pass, atan2(√2 fc f, f² − fc²).
    lead = np.arctan2(np.sqrt(2) * 0.2 * f, f**2 - 0.2**2)
    assert np.corrcoef(v[tail], exact[tail])[0, 1] == pytest.approx(np.cos(lead), abs=2e-3)


def test_damper_kinematics_split_the_deflection_rate():
    p = _run_params()
    kin = DamperKinematics(p)
    qd = np.random.default_rng(1).normal(size=9)
    s = build_matrices(p, "mr").damper_jacobian
    np.testing.assert_allclose(kin.car_velocity(qd) - kin.truck_velocity(qd), s @ qd, atol=1e-12)


def test_lyapunov_matrix_is_symmetric_positive_definite_and_solves_the_equation():
    p = _run_params()
    ss = state_space(build_matrices(p, "mr"))
    P = lyapunov_matrix(ss, passenger_matrix(p))
    np.testing.assert_allclose(P, P.T, atol=0)
    assert np.linalg.eigvalsh(P).min() > 0
    q = -(ss.A.T @ P + P @ ss.A)
    assert np.linalg.eigvalsh(0.5 * (q + q.T)).min() > 0  # V decreases along the free motion


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_ideal_semiactive_row_never_injects_energy_and_beats_passive_on(engine):
    _, res = _run("ideal-semiactive", engine)
    _, on = _run("passive-on", engine)
    w = res.window(1.0)
    assert np.all(res.force[w] * res.deflection_rate[w] <= 1e-9)
    rms = lambda r: np.sqrt(np.mean(r.qdd[w, 0] ** 2))  # noqa: E731
    assert rms(res) < 0.8 * rms(on)


def test_control_delay_delays_the_command_by_whole_control_steps():
    _, now = _run("skyhook", "analytic", duration=2.0)
    _, late = _run("skyhook", "analytic", duration=2.0, control_delay=5e-3)
    every = 2  # 1 ms control step over 0.5 ms engine steps
    assert np.all(late.voltage_command[: 5 * every] == 0.0)
    # The delayed law sees a different motion, so compare only the first switch.
    first = int(np.argmax(now.voltage_command[:, 0] > 0))
    assert int(np.argmax(late.voltage_command[:, 0] > 0)) >= first + 5 * every


def test_controller_params_keep_the_design_when_the_plant_changes(tmp_path):
    """A controller designed with other parameters than the plant's gives another run; with the
    plant's own parameters as its design file, the run is bit for bit the nominal one."""
    from railmr_mj.model.params import params_to_toml

    p = _run_params()
    same, heavy = tmp_path / "same.toml", tmp_path / "heavy.toml"
    same.write_text(params_to_toml(p))
    heavy.write_text(params_to_toml(p.replace("semiactive_laws", c_sky=4e5)))
    _, base = _run("skyhook-continuous", "analytic", duration=2.0)
    _, again = _run("skyhook-continuous", "analytic", duration=2.0, controller_params=str(same))
    _, other = _run("skyhook-continuous", "analytic", duration=2.0, controller_params=str(heavy))
    np.testing.assert_array_equal(base.qdd, again.qdd)
    assert not np.array_equal(base.voltage_command, other.voltage_command)


@pytest.mark.slow
def test_passive_best_is_a_minimum_of_the_car_body_wb_rms():
    spec = RunSpec(level="paper", duration=6.0)
    best = best_viscous_damper(spec, spec.load_params(), (101,), iterations=10)
    evals = dict(best.evaluations)
    assert best.wb_rms == min(evals.values()) and not best.at_bound
    near = sorted(evals, key=lambda c: abs(np.log(c / best.csz)))[1:3]
    assert all(evals[c] >= best.wb_rms for c in near)
