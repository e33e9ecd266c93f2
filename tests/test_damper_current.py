"""Current-driven dampers and Spencer's polynomial laws (docs/model.md §3.13, docs/damper_fit.md):
the linear law as the special case, the laws against their formula, dissipation, a record in
amperes fitted and its damper file commanded in volts through the linear driver, and a bad
current column refused in one line."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from railmr_mj.analysis.damper_fit import fit_damper, simulate_record
from railmr_mj.apps.damper_cli import damper_toml, fit_report
from railmr_mj.model.damper_record import DamperDataError, DamperRecord, read_damper_csv
from railmr_mj.model.damper_synthetic import synthetic_record
from railmr_mj.model.dampers.library import ModelDampers, make_dampers, pack_model
from railmr_mj.model.dampers.registry import MODELS
from railmr_mj.model.dampers.spencer_laws import polynomial_law
from railmr_mj.model.mr_damper import PK_ORDER, POLY_ORDER, SpencerDampers, spencer_force
from railmr_mj.model.params import DamperModelParams, load_params
from railmr_mj.sim.devices import kernel_advance, kernel_force, make_device

NOISE = 0.01  # force noise, a fraction of the force's standard deviation
I_MAX = 2.0  # A: the driver's current at the full command
PAPER = load_params()
VMAX = PAPER.damper_controller.vmax
G = I_MAX / VMAX  # A/V: the linear driver i = v·i_max/Vmax


def _spencer_law(model: str, drive: str, per_amp: bool, **poly: float) -> DamperModelParams:
    """The paper's Spencer damper as a ``model`` set (its linear coefficients; per A when
    ``per_amp``), polynomial terms ``poly`` (else 0) and i_max for a current drive."""
    p = dataclasses.asdict(PAPER.mr_damper)
    if per_amp:
        p.update({k: p[k] / G for k in ("c0b", "c1b", "alpha_b")})
    keys = [k.name for k in MODELS[model].keys]
    values = {"eta": p["eta"], **({"i_max": I_MAX} if drive == "current" else {}),
              **{k: float(poly.get(k, p.get(k, 0.0))) for k in keys}}
    return DamperModelParams(model, drive, tuple(values.items()))


def _rig(levels: tuple[float, ...], kind: str, duration: float = 1.5, seed: int = 1, hold: float = 0.5,
         **motion) -> DamperRecord:
    """The two-tone rig of ``damper_synthetic`` at 1 kHz, the command switched between
    ``levels`` (V or A) every ``hold`` s; force 0 (filled in by :func:`_measured`)."""
    rig = synthetic_record(PAPER.mr_damper, duration=duration, rate_hz=1000.0, noise=0.0, seed=seed, **motion)
    t = np.arange(rig.x.size) * rig.dt
    command = np.asarray(levels, dtype=float)[(t // hold).astype(int) % len(levels)]
    return dataclasses.replace(rig, command=command, command_kind=kind, force=np.zeros_like(rig.x))


def _measured(p: DamperModelParams, rig: DamperRecord, seed: int = 1) -> DamperRecord:
    force = simulate_record(p, rig)
    force = force + NOISE * float(np.std(force)) * np.random.default_rng(seed).standard_normal(force.size)
    return dataclasses.replace(rig, force=force)


def _motion(n: int = 4, cycles: float = 1.0, amp: float = 0.01, hz: float = 2.0, dt: float = 1e-3):
    t = np.arange(int(round(cycles / hz / dt)) + 1) * dt
    x = amp * np.sin(2 * np.pi * hz * t)
    xd = amp * 2 * np.pi * hz * np.cos(2 * np.pi * hz * t)
    return t, np.repeat(x[:, None], n, 1), np.repeat(xd[:, None], n, 1)


# --- the linear law is the special case ------------------------------------------------------

@pytest.mark.parametrize("model", ["spencer-quadratic", "spencer-cubic"])
def test_zero_polynomial_terms_are_the_linear_spencer_damper_bit_for_bit(model):
    """Voltage drive, polynomial terms 0: the same forces as the Spencer damper of [mr_damper],
    along a motion at four commands (driven through a change of command), and on the devices."""
    law = _spencer_law(model, "voltage", per_amp=False)
    _, x, xd = _motion()
    v = np.array([0.0, 3.0, 7.5, 12.0])
    ref, got = SpencerDampers(PAPER.mr_damper), ModelDampers(law, VMAX)
    ref.reset(x[0], 0.0), got.reset(x[0], 0.0)
    assert np.array_equal(got.replay(x, xd, v, 1e-3), ref.replay(x, xd, v, 1e-3))
    assert np.array_equal(got.state, ref.state)
    dev_ref = make_device("spencer-mr", PAPER, 1e-3, 5e-5)
    dev = make_device("spencer-mr", dataclasses.replace(PAPER, damper_model=law), 1e-3, 5e-5)
    assert dev.kernel == dev_ref.kernel and dev.f_rest == dev_ref.f_rest
    U, Uf = np.empty((2, 4)), np.empty((2, 4))
    for d in (dev_ref, dev):
        d.start(x[0], xd[0])
    for k in range(1, 200):
        for j, d in enumerate((dev_ref, dev)):
            kernel_advance(d.kernel, d.state, d.params, x[k - 1], xd[k - 1], x[k], xd[k], v, 1e-3, d.nsub)
            kernel_force(d.kernel, d.state, d.params, x[k], xd[k], v, d.f_rest, U[j], Uf[j])
        assert np.array_equal(U[1], U[0]) and np.array_equal(Uf[1], Uf[0])


def test_a_current_drive_is_the_voltage_drive_in_amperes():
    """Cubic laws per A (i_max = 2 A at 12 V) against the same laws converted to volts
    (k-th coefficient × gᵏ): the same forces within 1e-12, the filtered command in volts."""
    amps = _spencer_law("spencer-cubic", "current", per_amp=True, alpha_c=-4e3, alpha_d=500.0, c0c=300.0)
    a = dict(amps.values)
    volts = {k: v for k, v in a.items() if k != "i_max"}
    for law in ("c0", "c1", "alpha"):
        sep = "_" if law == "alpha" else ""
        for power, suffix in ((1, "b"), (2, "c"), (3, "d")):
            volts[f"{law}{sep}{suffix}"] = a[f"{law}{sep}{suffix}"] * G ** power
    volts = DamperModelParams("spencer-cubic", "voltage", tuple(volts.items()))
    _, x, xd = _motion()
    v = np.array([0.0, 3.0, 7.5, 12.0])
    forces = []
    for p in (amps, volts):
        d = ModelDampers(p, VMAX)
        d.reset(x[0], 6.0)
        forces.append(d.replay(x, xd, v, 1e-3))
        assert d.state[:, 2] == pytest.approx(v, abs=1e-8)  # settled: the filtered command, V
    np.testing.assert_allclose(forces[0], forces[1], rtol=1e-12, atol=1e-12 * np.max(np.abs(forces[1])))


def test_the_polynomial_kernel_is_its_formula():
    law = _spencer_law("spencer-cubic", "voltage", per_amp=False, c0c=150.0, c0d=-8.0, c1c=2e3,
                       c1d=-100.0, alpha_c=-2e3, alpha_d=90.0)
    pk, _ = pack_model(law, VMAX)
    assert pk.size == len(PK_ORDER) + len(POLY_ORDER)
    rng = np.random.default_rng(4)
    y, z, u = rng.uniform(-0.01, 0.01, 6), rng.uniform(-2e-3, 2e-3, 6), rng.uniform(0, 12, 6)
    x, xd = rng.uniform(-0.02, 0.02, 6), rng.uniform(-0.3, 0.3, 6)
    q = dict(law.values)
    c0 = polynomial_law(u, q["c0a"], q["c0b"], q["c0c"], q["c0d"])
    c1 = polynomial_law(u, q["c1a"], q["c1b"], q["c1c"], q["c1d"])
    al = polynomial_law(u, q["alpha_a"], q["alpha_b"], q["alpha_c"], q["alpha_d"])
    ydot = (al * z + c0 * xd + q["k0"] * (x - y)) / (c0 + c1)
    np.testing.assert_allclose(spencer_force(y, z, u, pk, x, xd), c1 * ydot + q["k1"] * (x - q["x0"]), rtol=1e-12)


def test_a_law_negative_in_the_drive_range_is_refused():
    bad = _spencer_law("spencer-quadratic", "voltage", per_amp=False, alpha_c=-1e4)  # α(12 V) < 0
    with pytest.raises(ValueError, match="must stay positive"):
        pack_model(bad, VMAX)
    reason = MODELS["spencer-quadratic"].check(dict(  # a current drive: at reading, with i_max
        _spencer_law("spencer-quadratic", "current", per_amp=True, alpha_c=-1e6).values))
    assert "must stay positive" in reason and "\n" not in reason


# --- dissipation -----------------------------------------------------------------------------

@pytest.mark.parametrize("model", ["spencer-cubic", "bingham"])
def test_current_driven_dampers_dissipate(model):
    """∮F dx > 0 over a 2 Hz, 1 cm cycle at every command, the polynomial laws bent both ways."""
    if model == "bingham":
        dm = load_params(damper="spencer-fit-bingham").damper_model
        vals = {k: (v / G if k in ("fc_b", "c0b") else v) for k, v in dm.values}
        p = DamperModelParams("bingham", "current", tuple({"i_max": I_MAX, **vals}.items()))
    else:
        p = _spencer_law(model, "current", per_amp=True, alpha_c=-2e4, alpha_d=4e3, c0c=-200.0)
    _, x, xd = _motion(cycles=1.0)
    v = np.array([0.0, 4.0, 8.0, 12.0])
    d = ModelDampers(p, VMAX)
    d.reset(x[0], v)
    F = d.replay(x, xd, v, 1e-3)
    work = np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(x, axis=0), axis=0)  # trapezoidal ∮F dx (J)
    assert np.all(work > 0.0), work
    assert np.all(np.diff(work) > 0.0)  # more current, more dissipated energy


# --- a record in amperes ---------------------------------------------------------------------

def test_a_bad_current_column_is_one_line(tmp_path):
    rows = "".join(f"{k * 1e-3!r},{0.01 * math.sin(k / 20)!r},{100.0 * math.cos(k / 20)!r},{c}\n"
                   for k, c in enumerate([0.5] * 12 + ["-0.2"] + [0.5] * 7))
    (tmp_path / "neg.csv").write_text("t,x,F,i\n" + rows)
    (tmp_path / "nan.csv").write_text("t,x,F,i\n" + rows.replace("-0.2", "nan"))
    for name, words in (("neg.csv", "negative coil current"), ("nan.csv", "column i is not finite")):
        with pytest.raises(DamperDataError, match=words) as exc:
            read_damper_csv(tmp_path / name)
        assert "\n" not in str(exc.value) and name in str(exc.value)


def test_a_voltage_damper_is_not_replayed_against_amperes():
    with pytest.raises(ValueError, match="voltage-driven"):
        simulate_record(PAPER.mr_damper, _rig((0.0, 1.0), "current", duration=0.1))


@pytest.fixture(scope="module")
def bingham_fit():
    dm = load_params(damper="spencer-fit-bingham").damper_model
    vals = {k: (v / G if k in ("fc_b", "c0b") else v) for k, v in dm.values}
    vals.update(fc_b=8.0 / G, f0=15.0)
    truth = DamperModelParams("bingham", "current", tuple({"i_max": I_MAX, **vals}.items()))
    train = _measured(truth, _rig((0.0, 1.0, 2.0), "current"))
    test = _measured(truth, _rig((0.0, 1.0, 2.0), "current", duration=1.0, seed=2, frequencies=(1.5, 4.0)), 2)
    return truth, train, test, fit_damper("bingham", [train], [test], starts=1)


def test_a_current_record_identifies_a_current_driven_bingham_damper(bingham_fit):
    """1.5 s at 1 kHz, 0, 1, 2 A, 1 % noise. Measured 2026-12-21: see the tolerances (about
    twice the errors), NRMSE at the noise floor on training and validation records."""
    truth, train, test, fit = bingham_fit
    q, t = dict(fit.params.values), dict(truth.values)
    assert fit.params.model == "bingham" and fit.params.drive == "current" and fit.held == ()
    assert q["i_max"] == 2.0  # the largest recorded current
    assert fit.nrmse_train < 1.03 * NOISE and fit.nrmse_validate < 1.1 * NOISE
    for key, tol in {"fc_a": 0.07, "fc_b": 0.05, "c0a": 0.02, "c0b": 0.02, "eps": 0.12, "eta": 0.02}.items():
        assert abs(q[key] / t[key] - 1) < tol, f"{key}: {q[key] / t[key] - 1:+.3f}"


def test_the_fitted_damper_file_commands_the_current_through_the_linear_driver(bingham_fit, tmp_path):
    """damper.toml reads back as a current-driven set, and a run's command v (V) drives it at
    i = v·i_max/Vmax: the device's force at v is the fitted damper's at that current."""
    _, train, test, fit = bingham_fit
    path = tmp_path / "damper.toml"
    path.write_text(damper_toml(fit.params, fit_report(fit, [train], [test])))
    loaded = load_params(damper=str(path))
    assert loaded.damper_model == fit.params
    dampers = make_dampers(loaded, n=2)
    rig = _rig((1.5,), "current", duration=0.3)
    dampers.reset(rig.x[0], 1.5 / G)
    got = dampers.replay(np.repeat(rig.x[:, None], 2, 1), np.repeat(rig.xdot[:, None], 2, 1),
                         np.full(2, 1.5 / G), rig.dt)
    np.testing.assert_allclose(got[:, 0], simulate_record(fit.params, rig), rtol=1e-12, atol=1e-9)
    make_device("spencer-mr", loaded, 1e-3, 5e-5)  # the engines take it


@pytest.mark.slow
def test_a_current_record_identifies_a_quadratic_spencer_damper():
    """1 s at 500 Hz, 0, 0.5, 1 A (a third of a second each), 1 % noise, α(i) bent down
    (α_c < 0) and c0(i) up. Measured 2026-12-21 (2.9 s): NRMSE 0.0092 (noise 0.0091); α_b +2.5 %,
    α_c −3.5 %, η +1.1 %; c0(i) within 1.9 % and the yield force α(i)·z_max within 2.5 % at each
    level. Not identifiable from so short a record (as for the linear law, tests/test_damper_fit.py):
    c1b, k1 and γ, β apart (their sum sets z_max), c0c (5 % of c0 at 1 A) alone: not asserted."""
    truth = _spencer_law("spencer-quadratic", "current", per_amp=True, c0c=0.05 * PAPER.mr_damper.c0b / G,
                         alpha_c=-0.1 * PAPER.mr_damper.alpha_b / G)
    train = _measured(truth, _rig((0.0, 0.5, 1.0), "current", duration=1.0, hold=1.0 / 3.0).decimated(2))
    fit = fit_damper("spencer-quadratic", [train], starts=1)
    q, t = dict(fit.params.values), dict(truth.values)
    assert fit.params.drive == "current" and fit.held == () and q["i_max"] == 1.0
    assert fit.nrmse_train < 1.05 * NOISE
    for key, tol in (("alpha_b", 0.06), ("alpha_c", 0.08), ("eta", 0.03)):
        assert abs(q[key] / t[key] - 1) < tol, f"{key}: {q[key] / t[key] - 1:+.3f}"
    for i in (0.0, 0.5, 1.0):
        c0 = [polynomial_law(i, p["c0a"], p["c0b"], p["c0c"]) for p in (q, t)]
        yf = [polynomial_law(i, p["alpha_a"], p["alpha_b"], p["alpha_c"]) * math.sqrt(p["A"] / (p["beta"] + p["gamma"]))
              for p in (q, t)]
        assert c0[0] == pytest.approx(c0[1], rel=0.04) and yf[0] == pytest.approx(yf[1], rel=0.05), i
