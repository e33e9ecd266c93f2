"""The opt-in Rosenbrock integrator of the Spencer damper (``[damper_integrator]``,
docs/model.md §3.14): the step set by an error estimate, not by stability."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from railmr_mj.model.mr_damper import (
    PK_INTEGRATOR,
    PK_ORDER,
    PK_TOLERANCE,
    POLY_ORDER,
    ROSENBROCK,
    SpencerDampers,
    pack_params,
    spencer_replay,
)
from railmr_mj.model.params import (
    DamperIntegratorParams,
    ParamsError,
    default_params,
    load_params,
    params_to_toml,
)
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

P = default_params().mr_damper
RK4 = pack_params(P)
DT = 5e-4
TIGHT = 100  # RK4 sub-steps per engine step of the reference: 5e-6 s


def ros(tol: float) -> np.ndarray:
    return pack_params(P, DamperIntegratorParams("rosenbrock", tol))


def forces(pk: np.ndarray, x: np.ndarray, xd: np.ndarray, v: np.ndarray, dt: float = DT,
           nsub: int = 1) -> np.ndarray:
    """Force (N) of one damper along x, ẋ (m, m/s), command v[k] (V) held over step k."""
    y, z, u = np.array([x[0]]), np.zeros(1), np.array([v[0]])
    F = np.empty(x.size)
    for k in range(x.size - 1):
        F[k] = spencer_replay(y, z, u, pk, x[k:k + 2, None], xd[k:k + 2, None], v[k:k + 1], dt, nsub)[0, 0]
    F[-1] = spencer_replay(y, z, u, pk, x[-1:, None], xd[-1:, None], v[-1:], dt, nsub)[0, 0]
    return F


def sine(f: float, X: float, duration: float, dt: float = DT):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    w = 2 * math.pi * f
    return t, X * np.sin(w * t), X * w * np.cos(w * t)


VOLTS = {"0V": lambda t: np.zeros(t.size), "12V": lambda t: np.full(t.size, 12.0),
         "switching": lambda t: np.where((t // 0.05) % 2 == 0, 0.0, 12.0)}


def test_default_packing_is_todays():
    """No integrator, or rk4, packs the 14 values of before: the default path is untouched."""
    assert RK4.shape == (len(PK_ORDER),)
    assert np.array_equal(pack_params(P, DamperIntegratorParams("rk4", 5.0)), RK4)
    pk = ros(0.02)
    assert pk.shape == (PK_INTEGRATOR + 2,) and pk[PK_INTEGRATOR] == ROSENBROCK and pk[PK_TOLERANCE] == 0.02
    assert np.array_equal(pk[:len(PK_ORDER)], RK4)
    assert np.all(pk[len(PK_ORDER):PK_INTEGRATOR] == 0.0) and PK_INTEGRATOR == len(PK_ORDER) + len(POLY_ORDER)


def test_damper_integrator_section():
    base = default_params()
    assert base.damper_integrator is None and "damper_integrator" not in base.to_dict()
    same = load_params(overrides={"damper_integrator": {"method": "rk4"}})
    assert same.damper_integrator is None and same.digest() == base.digest()
    p = load_params(overrides={"damper_integrator": {"method": "rosenbrock", "tolerance": 0.05}})
    assert p.damper_integrator == DamperIntegratorParams("rosenbrock", 0.05)
    assert p.digest() != base.digest() and p.to_dict()["damper_integrator"]["tolerance"] == 0.05
    assert load_params(overrides={"damper_integrator": {"method": "rosenbrock"}}).damper_integrator.tolerance > 0
    assert p.replace("vehicle", mc=3.0e4).damper_integrator == p.damper_integrator
    for table, match in [({"method": "rk5"}, "method must be one of rk4, rosenbrock"),
                         ({"method": "rosenbrock", "tolerance": 0.0}, "tolerance must be > 0"),
                         ({"tolerence": 0.1}, "unknown key 'tolerence'.*did you mean 'tolerance'")]:
        with pytest.raises(ParamsError, match=match):
            load_params(overrides={"damper_integrator": table})
    with pytest.raises(ParamsError, match="Spencer model only"):
        load_params(overrides={"damper_integrator": {"method": "rosenbrock"}}, damper="spencer-fit-bingham")


def test_damper_integrator_reads_back(tmp_path):
    p = load_params(overrides={"damper_integrator": {"method": "rosenbrock", "tolerance": 0.003}})
    f = tmp_path / "p.toml"
    f.write_text(params_to_toml(p))
    assert load_params(f) == p


@pytest.mark.parametrize("volts", list(VOLTS))
def test_force_error_follows_the_tolerance(volts):
    """Against RK4 at 5e-6 s on the same Hermite input (5 Hz, 4 mm): the force error falls with
    the tolerance, and stays within a small multiple of it (the local error per step, summed)."""
    t, x, xd = sine(5.0, 0.004, 0.3)
    v = VOLTS[volts](t)
    ref = forces(RK4, x, xd, v, nsub=TIGHT)
    errs = [np.max(np.abs(forces(ros(tol), x, xd, v) - ref)) for tol in (1e-1, 1e-3)]
    assert errs[1] < 0.3 * errs[0]
    assert errs[1] < 30 * 1e-3 and errs[0] < 30 * 1e-1
    assert errs[1] < 5e-5 * np.max(np.abs(ref))


@pytest.mark.parametrize("volts", [0.0, 12.0])
def test_second_order_under_step_halving(volts):
    """With steps forced to the engine step (tolerance 1e30) and a cubic deflection, which the
    Hermite interpolation reproduces at every dt, the error at the end falls 4× per halving."""
    def cubic(dt):
        t = np.arange(int(round(0.02 / dt)) + 1) * dt
        return 0.004 * t + 0.3 * t * t - 2.0 * t ** 3, 0.004 + 0.6 * t - 6.0 * t * t

    errs = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        x, xd = cubic(dt)
        v = np.full(x.size, volts)
        ref = forces(RK4, x, xd, v, dt, nsub=int(round(dt / 1e-6)))
        errs.append(abs(forces(ros(1e30), x, xd, v, dt)[-1] - ref[-1]))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.7) & (orders < 2.6)), orders


@pytest.mark.parametrize("volts", [0.0, 12.0])
def test_dissipates_over_a_cycle(volts):
    """∮F dx > 0 over the last of two 2 Hz cycles, and within 1e-4 of today's value."""
    t, x, xd = sine(2.0, 0.01, 1.0)
    v = np.full(t.size, volts)
    n = int(round(0.5 / DT))

    def energy(F):
        return float(np.sum(0.5 * (F[-n:] + F[-n - 1:-1]) * np.diff(x[-n - 1:])))

    e_ros, e_rk4 = energy(forces(ros(0.01), x, xd, v)), energy(forces(RK4, x, xd, v, nsub=10))
    assert e_ros > 0.0 and abs(e_ros - e_rk4) < 1e-4 * e_rk4


def test_spencer_dampers_wrapper_takes_the_integrator():
    d = SpencerDampers(P, n=2, integrator=DamperIntegratorParams("rosenbrock", 0.01))
    assert d.pk.shape == (PK_INTEGRATOR + 2,)
    d.reset(0.0, 12.0)
    d.step([0.0, 0.0], [0.05, -0.05], [2.5e-5, -2.5e-5], [0.05, -0.05], 12.0, DT)
    f = d.force([2.5e-5, -2.5e-5], [0.05, -0.05])
    assert f[0] - d.rest_force > 0.0 and f[0] - d.rest_force == pytest.approx(-(f[1] - d.rest_force))


@pytest.fixture(scope="module")
def runs():
    """1 s analytic Passive On with each scheme (seed 1, FRA class 6)."""
    spec = RunSpec(mode="passive-on", track="fra6", duration=1.0, seed=1, settle=0.2)
    base = spec.scenario()
    p = dataclasses.replace(base.params, damper_integrator=DamperIntegratorParams("rosenbrock", 0.01))
    return simulate(base), simulate(dataclasses.replace(base, params=p))


def test_engine_runs_it_close_to_today(runs):
    rk4, ros_ = runs
    a, b = rk4.metrics(0.2), ros_.metrics(0.2)
    rel = max(abs(b[k] - a[k]) / abs(a[k]) for k in a if math.isfinite(a[k]) and a[k] != 0)
    assert 0.0 < rel < 1e-4  # another scheme (not the same numbers), the same results


def test_mujoco_engine_runs_it_too():
    """The MuJoCo engine steps the same device kernels (``kernel_advance``): 0.3 s of Passive On
    with the Rosenbrock scheme ends within 1e-4 of the RK4 damper forces' scale, not equal."""
    base = RunSpec(mode="passive-on", track="fra6", duration=0.3, seed=1, engine="mujoco").scenario()
    p = dataclasses.replace(base.params, damper_integrator=DamperIntegratorParams("rosenbrock", 0.01))
    a = simulate(base, engine="mujoco").force
    b = simulate(dataclasses.replace(base, params=p), engine="mujoco").force
    gap = np.max(np.abs(b - a)) / np.max(np.abs(a))
    assert 0.0 < gap < 1e-4, gap
