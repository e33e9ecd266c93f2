"""Nonlinear wheel–rail contact, its time stepping and the nonlinear critical speed
(docs/model.md §10.7), on the shipped textbook models.

The contact law reduces to the linear one (its Jacobian at rest is −K, −C); the RK4 stepping
converges at fourth order, follows the linear model at tiny amplitude and settles into a
bounded, periodic limit cycle above the linear critical speed; the nonlinear critical speed is
at most the linear one and, with saturation and flange removed, is the linear one.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from railmr_mj.analysis import bifurcation as bf
from railmr_mj.analysis.stability import critical_speed, least_damped
from railmr_mj.apps import stability_cli, stability_figures
from railmr_mj.apps.cli import main
from railmr_mj.model import lateral_time as lt
from railmr_mj.model import textbook_lateral as tl
from railmr_mj.model.params import ParamsError
from railmr_mj.model.vehicle_full import full_vehicle_system, load_full_params
from railmr_mj.model.vehicle_full_nonlinear import full_vehicle_nonlinear, load_full_nonlinear
from railmr_mj.model.wheel_rail import wheelset_creep_matrices
from railmr_mj.model.wheel_rail_nonlinear import (
    NonlinearContact,
    flange_force,
    saturation_factor,
    wheelset_forces,
)

KMH = 3.6
# Short runs for the tests (the command's defaults run about twice as long; the critical speed
# found is the same to the bracket: docs/model.md §10.7), every run judged by its motion alone
# (not "linearly unstable, so alive"), so that V_nl <= V_lin is a finding, not a rule.
FAST = bf.BifurcationSettings(start_duration=4.0, settle=1.0, window=1.0, max_step=1e-2,
                              linear_rule=False)


@pytest.fixture(scope="module")
def tb() -> tl.TextbookParams:
    return tl.load_textbook()


@pytest.fixture(scope="module")
def bogie(tb) -> lt.NonlinearLateralModel:
    return tl.rigid_bogie_nonlinear(tb.contact, tb.bogie, tb.bogie_restraint, tb.nonlinear)


@pytest.fixture(scope="module")
def linear_vc(tb) -> float:
    return tl.rigid_bogie_critical_speed(tb.contact, tb.bogie, tb.bogie_restraint).critical_speed


# --- the contact law ------------------------------------------------------------------------

def test_saturation_factor_is_shen_hedrick_elkins():
    beta = np.array([0.0, 0.3, 1.0, 3.0, 4.0, 30.0])
    eps = saturation_factor(beta)
    cubic = 1 - beta / 3 + beta ** 2 / 27
    assert np.allclose(eps[:4], cubic[:4], rtol=0, atol=1e-15)
    assert np.allclose(eps[4:], 1 / beta[4:], rtol=1e-15)
    # The saturated resultant β·ε rises with zero slope into μN at β = 3 and stays there.
    fine = np.linspace(0, 6, 6001)
    resultant = fine * saturation_factor(fine)
    assert np.all(np.diff(resultant) >= -1e-15) and resultant.max() == pytest.approx(1.0, abs=1e-12)
    assert abs(resultant[3000] - resultant[2999]) < 1e-6  # slope (1 − β/3)² → 0 at β = 3


def test_flange_is_a_dead_band_spring(tb):
    nl = replace(tb.nonlinear, flange_damping=2.0e4)
    d, k = nl.flange_clearance, nl.flange_stiffness
    y = np.array([0.0, 0.9 * d, -0.9 * d, d + 1e-3, -d - 2e-3])
    f = flange_force(y, np.full(5, 0.1), nl)
    assert np.array_equal(f[:3], np.zeros(3))
    assert f[3] == pytest.approx(-k * 1e-3 - 2.0e4 * 0.1, rel=1e-12)
    assert f[4] == pytest.approx(k * 2e-3 - 2.0e4 * 0.1, rel=1e-12)


@pytest.mark.parametrize("spin", [False, True])
def test_jacobian_at_rest_is_the_linear_creep_law(tb, spin):
    """∂(F_y, M_z)/∂(y, ψ) = −K and ∂/∂(ẏ, ψ̇) = −C of wheelset_creep_matrices, to 1e-9 of
    each matrix's largest entry, with saturation and flange on."""
    contact = tb.contact
    if spin:
        contact = replace(contact, f23=3.0e3, f33=40.0, gravitational_yaw_stiffness=-2.0e4)
    speed = 70.0
    c_lin, k_lin = wheelset_creep_matrices(speed, contact)
    h = 1e-12  # creepages ~1e-12: β ~ 1e-9, the saturation's relative effect

    def forces(z):
        return np.array(wheelset_forces(z[0], z[1], z[2], z[3], speed, contact, tb.nonlinear))

    jac = np.column_stack([(forces(h * e) - forces(-h * e)) / (2 * h) for e in np.eye(4)])
    for block, ref in ((jac[:, :2], -k_lin), (jac[:, 2:], -c_lin)):
        assert np.abs(block - ref).max() <= 1e-9 * np.abs(ref).max()


def test_saturated_creep_force_is_capped_at_friction(tb):
    """A wheelset yawed far (pure lateral creepage) is pushed by 2μN at most."""
    mu_n = tb.nonlinear.friction * tb.contact.axle_load / 2
    fy, _ = wheelset_forces(0.0, 0.05, 0.0, 0.0, 50.0, tb.contact,
                            replace(tb.nonlinear, flange_stiffness=0.0))
    assert float(fy) == pytest.approx(2 * mu_n, rel=1e-12)


@pytest.mark.parametrize("key, value, message", [
    ("friction", 0.0, "friction coefficient must be > 0"),
    ("flange_clearance", -0.001, "flange clearance must be > 0 m"),
    ("flange_stiffness", -1.0, "flange stiffness must be >= 0"),
])
def test_impossible_values_are_refused_in_one_line(tmp_path, key, value, message):
    with pytest.raises(ValueError, match=message):
        NonlinearContact(**{"friction": 0.3, "flange_clearance": 0.0075,
                            "flange_stiffness": 1.5e7, key: value})
    f = tmp_path / "bad.toml"
    f.write_text(f"[nonlinear]\n{key} = {value}\n")
    with pytest.raises(ParamsError, match=message) as err:
        tl.load_textbook(f)
    assert "\n" not in str(err.value) and "bad.toml" in str(err.value)


def test_linearised_is_the_textbook_model(tb, bogie):
    lin = bogie.linearised(80.0)
    ref = tl.rigid_bogie(80.0, tb.contact, tb.bogie, tb.bogie_restraint)
    assert np.array_equal(lin.damping, ref.damping) and np.array_equal(lin.stiffness, ref.stiffness)
    w = tl.restrained_wheelset_nonlinear(tb.contact, tb.wheelset, tb.restraint, tb.nonlinear)
    ref = tl.restrained_wheelset(80.0, tb.contact, tb.wheelset, tb.restraint)
    assert np.array_equal(w.linearised(80.0).stiffness, ref.stiffness)


# --- time stepping --------------------------------------------------------------------------

def test_rk4_converges_at_fourth_order(tb, bogie):
    """Saturation on, flange off (smooth forces): halving the step divides the error by ~16."""
    model = bogie.with_nonlinear(replace(tb.nonlinear, flange_stiffness=0.0))
    x0 = lt.lateral_offset_state(model, 5e-3)
    ends = [lt.simulate(model, 320 / KMH, x0, 1.0, h).state[-1] for h in (8e-3, 4e-3, 2e-3)]
    e1, e2 = np.abs(ends[0] - ends[1]).max(), np.abs(ends[1] - ends[2]).max()
    assert 12 < e1 / e2 < 20, e1 / e2


def test_tiny_amplitude_follows_the_linear_model(bogie):
    """With saturation and flange on, a 1 µm motion is the linear model's (exp(A t) x0) to 1e-4."""
    speed, x0 = 250 / KMH, lt.lateral_offset_state(bogie, 1e-6)
    run = lt.simulate(bogie, speed, x0, 1.0, 5e-3, record_every=10)
    a = bogie.linearised(speed).state_matrix()
    exact = np.array([expm(a * t) @ x0 for t in run.time])
    assert np.abs(run.state - exact).max() <= 1e-4 * np.abs(exact).max()


def test_a_speed_function_is_the_same_run(bogie):
    x0 = lt.lateral_offset_state(bogie, 1e-3)
    fixed = lt.simulate(bogie, 80.0, x0, 0.2, 5e-3)
    ramp = lt.simulate(bogie, lambda t: 80.0, x0, 0.2, 5e-3)
    assert np.array_equal(fixed.state, ramp.state)
    slower = lt.simulate(bogie, lambda t: 80.0 - 10.0 * t, x0, 0.2, 5e-3)
    assert slower.speed[-1] == pytest.approx(78.0) and not np.array_equal(slower.state, fixed.state)


@pytest.mark.slow
def test_above_the_linear_critical_speed_a_limit_cycle_not_divergence(tb, bogie, linear_vc):
    speed = 1.1 * linear_vc
    assert least_damped(bogie.linearised(speed)).damping_ratio < 0  # the linear model diverges
    run = lt.simulate(bogie, speed, lt.lateral_offset_state(bogie, 1e-3), 12.0, 1e-2)
    y = lt.wheelset_motion(bogie, run.state)[:, 0]
    _, amp = lt.peaks(run.time, y)
    assert amp[-1] < 2 * tb.nonlinear.flange_clearance  # bounded by the flange
    assert amp[-1] > tb.nonlinear.flange_clearance  # and running in it
    assert amp[-1] > 5 * amp[0]  # grown from the start
    late = amp[-6:]
    assert np.ptp(late) < 1e-4 * late.mean()  # periodic: successive peaks have converged


# --- nonlinear critical speed ---------------------------------------------------------------

@pytest.mark.slow
def test_nonlinear_critical_speed_is_at_most_the_linear_one(tb, bogie, linear_vc):
    r = bf.nonlinear_critical_speed(bogie, np.arange(280, 321, 10) / KMH, 1.0 / KMH, FAST)
    assert r.status == "critical"
    assert r.nonlinear_critical_speed <= linear_vc + r.tolerance
    assert r.nonlinear_critical_speed > 0.95 * linear_vc
    living = r.branch[r.alive]
    assert living.size and np.all(living > tb.nonlinear.flange_clearance)  # in flange contact
    assert np.all(r.branch[r.speeds < r.nonlinear_critical_speed] == 0)


def test_a_linearly_unstable_speed_lives():
    """The free wheelset is unstable at every speed: its (flange-to-flange) motion is never
    judged dying, whatever its window maxima do."""
    tb = tl.load_textbook()
    free = tl.free_wheelset_nonlinear(tb.contact, tb.wheelset, tb.nonlinear)
    t = np.linspace(0.0, 3.0, 301)
    decaying = np.exp(-t)[:, None, None] * lt.lateral_offset_state(free, 1e-2)  # (s, 1, N)
    settings = replace(FAST, linear_rule=True)
    assert not bf.judge_runs(free, t, decaying, settings).alive[0]
    assert bf.judge_runs(free, t, decaying, settings, np.array([True])).alive[0]


@pytest.mark.slow
def test_without_flange_and_saturation_it_is_the_linear_critical_speed(tb, bogie, linear_vc):
    linear = bogie.with_nonlinear(replace(tb.nonlinear, friction=math.inf, flange_stiffness=0.0))
    r = bf.nonlinear_critical_speed(linear, np.arange(290, 321, 10) / KMH, 1.0 / KMH, FAST)
    assert r.status == "critical"
    assert abs(r.nonlinear_critical_speed - linear_vc) < 0.01 * linear_vc


# --- the command ----------------------------------------------------------------------------

@pytest.mark.slow
def test_stability_nonlinear_json_and_figure(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(stability_cli, "NONLINEAR_SETTINGS", replace(FAST, linear_rule=True))
    # The linear figures are test_stability's; drawn here they would only double the time.
    for name in ("root_locus_png", "damping_ratio_png"):
        monkeypatch.setattr(stability_figures, name, lambda *args: b"")
    out = tmp_path / "stab"
    assert main(["stability", "--nonlinear", "--speeds", "280:320:10", "--json",
                 "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["nonlinear_status"] == "critical"
    assert doc["nonlinear_critical_speed_kmh"] <= doc["critical_speed_kmh"] + 0.5
    bif = doc["bifurcation"]
    assert len(bif["speeds_kmh"]) == len(bif["amplitudes_mm"]) >= 5
    assert bif["speeds_kmh"] == sorted(bif["speeds_kmh"])
    assert json.loads((out / "stability.json").read_text())["bifurcation"] == bif
    assert (out / "bifurcation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_nonlinear_refuses_a_model_without_a_nonlinear_form(capsys, monkeypatch):
    """A model registered without a nonlinear form (here the full vehicle's taken away): one
    line, exit 2, before any computing."""
    monkeypatch.delitem(stability_cli.NONLINEAR_MODELS, "full")
    assert main(["stability", "--model", "full", "--nonlinear"]) == 2
    err = capsys.readouterr().err
    assert "--nonlinear is not available for --model full" in err and err.count("\n") == 1, err


# --- the full vehicle by the same route -----------------------------------------------------

@pytest.fixture(scope="module")
def full(tb) -> lt.NonlinearLateralModel:
    return full_vehicle_nonlinear(load_full_params(), tb.nonlinear)


def test_full_vehicle_linearised_is_its_linear_system(full):
    """The adapter's suspension plus its four contacts' blocks is full_vehicle_system, yaw
    dampers' force states included."""
    assert len(full.axles) == 4
    for speed in (40.0, 140.0):
        ref = full_vehicle_system(load_full_params(), speed)
        lin = full.linearised(speed)
        scale = np.abs(ref.state_matrix()).max()
        assert np.abs(lin.state_matrix() - ref.state_matrix()).max() <= 1e-12 * scale


def test_full_vehicle_nonlinear_form_is_registered_from_its_parameter_file(full, tb):
    """``--model full --nonlinear`` builds the full vehicle with lateral_vehicle.toml's
    [nonlinear] (the textbook's values, as its comments say), the same model as the adapter."""
    assert stability_cli.NONLINEAR_MODELS["full"] is load_full_nonlinear
    shipped = load_full_nonlinear()
    assert shipped.nonlinear == tb.nonlinear == full.nonlinear
    assert [a.rows.tolist() for a in shipped.axles] == [a.rows.tolist() for a in full.axles]
    assert np.array_equal(shipped.linearised(60.0).state_matrix(), full.linearised(60.0).state_matrix())


def test_full_vehicle_nonlinear_keys_of_a_user_file(tmp_path):
    """A user's [nonlinear] overrides the shipped keys; an unknown key or a value out of range
    is a ParamsError naming the file; the linear full vehicle reads the same file unharmed."""
    good = tmp_path / "mu.toml"
    good.write_text("[nonlinear]\nfriction = 0.2\n[lateral]\nconicity = 0.1\n")
    m = load_full_nonlinear(good)
    assert m.nonlinear.friction == 0.2 and m.nonlinear.flange_clearance == 0.0075
    assert load_full_params(good).lateral.conicity == 0.1
    for text, why in (("[nonlinear]\nmu = 0.2\n", "mu"), ("[nonlinear]\nfriction = -1\n", "friction"),
                      ("[nonlinear]\nflange_clearance = 0\n", "clearance")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ParamsError, match=why) as exc:
            load_full_nonlinear(bad)
        assert str(bad) in str(exc.value)
        with pytest.raises(ParamsError, match=why):  # the linear runs refuse it too
            load_full_params(bad)


@pytest.mark.slow
def test_full_vehicle_nonlinear_critical_speed(full):
    linear = critical_speed(full.linearised, np.arange(500, 541, 20) / KMH).critical_speed
    r = bf.nonlinear_critical_speed(full, np.arange(440, 481, 20) / KMH, 5.0 / KMH, FAST)
    assert r.status == "critical" and r.nonlinear_critical_speed < linear - r.tolerance
