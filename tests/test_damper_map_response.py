"""The banded ideal semiactive device with a response time τ, and ``railmr damper map``'s τ axis.

The device's coefficient follows the band device's command through dc/dt = (c_cmd − c)/τ,
discretized exactly (``sim/devices.semiactive_lag``). Checked here: τ = 0 is the band device bit
for bit; a step in command follows the closed form of the first-order lag; the force never
injects energy; the comfort of a band does not improve as τ grows; the map's τ axis adds new
keys only (the instantaneous map's cases, ids and keys stay); a bad τ is one line, exit 2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from railmr_mj.analysis.comfort import LOCATIONS, metric_name
from railmr_mj.analysis.damper_map import parse_response_times
from railmr_mj.apps import cli
from railmr_mj.apps.damper_map import summarize_map
from railmr_mj.apps.damper_map_report import map_markdown
from railmr_mj.apps.damper_map_spec import (
    DEFAULT_LAW,
    DEVICE,
    KIND_PASSIVE_BEST,
    KIND_UNBOUNDED,
    MapCase,
    MapSpec,
    band_cases,
)
from railmr_mj.apps.run_args import parse_run_command
from railmr_mj.apps.sweep_spec import Case, SweepSpec
from railmr_mj.jsonable import jsonable
from railmr_mj.sim.devices import DeviceError, kernel_advance, kernel_force, make_device
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

C_LO, C_HI, DT = 2000.0, 80000.0, 1e-3  # N·s/m, N·s/m, s
RUN = dict(mode=DEFAULT_LAW, device=DEVICE, speed_kmh=200.0, seed=1, duration=1.0, settle=0.25, dt=DT)


@pytest.fixture(scope="module")
def p():
    """The parameters of the runs here (the paper vehicle at 200 km/h)."""
    return RunSpec(**RUN).load_params()


def _device(p, tau: float):
    dev = make_device(DEVICE, p, DT, DT, {"c_min": C_LO, "c_max": C_HI, "tau": tau})
    dev.start(np.zeros(4), np.zeros(4))
    return dev


def _step(dev, xd0, xd1, cmd) -> np.ndarray:
    """One engine step of the device at rates xd0 → xd1 (m/s), command cmd (N): the force (N)."""
    U, Uf, x = np.zeros(4), np.zeros(4), np.zeros(4)
    kernel_advance(dev.kernel, dev.state, dev.params, x, xd0, x, xd1, cmd, DT, dev.nsub)
    kernel_force(dev.kernel, dev.state, dev.params, x, xd1, cmd, dev.f_rest, U, Uf)
    return U


def _run(p, band) -> object:
    spec = RunSpec(**RUN, device_band=band)
    return simulate(spec.scenario(p), engine="analytic")


@pytest.mark.slow  # two runs, the law's design included: 1–2 s
def test_tau_zero_is_the_band_device_bit_for_bit(p):
    short = {**RUN, "duration": 0.5}
    band = RunSpec(**short, device_band=(C_LO, C_HI))
    zero = RunSpec(**short, device_band=(C_LO, C_HI, 0.0))
    assert zero.device_band == (C_LO, C_HI) and zero.command() == band.command()
    assert band.scenario(p).device_options == (("c_min", C_LO), ("c_max", C_HI))
    with_option = dataclasses.replace(band.scenario(p), device_options=(("c_min", C_LO), ("c_max", C_HI),
                                                                        ("tau", 0.0)))
    a, b = simulate(band.scenario(p), engine="analytic"), simulate(with_option, engine="analytic")
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.passenger, b.passenger)
    # The lagged branch itself tends to the band device: at τ ≪ dt, exp(−dt/τ) = 0 and
    # c = c_cmd, the band device's |u|/|δ̇| (equal to rounding, not bit for bit).
    rng = np.random.default_rng(3)
    inst, lag = _device(p, 0.0), _device(p, 1e-9)
    assert inst.params.size == 2 and lag.params.size == 3
    xd = rng.normal(0.0, 0.05, (100, 4))
    cmd = rng.normal(0.0, 2000.0, (100, 4))
    for k in range(1, 100):
        u0, u1 = _step(inst, xd[k - 1], xd[k], cmd[k]), _step(lag, xd[k - 1], xd[k], cmd[k])
        np.testing.assert_allclose(u1, u0, rtol=1e-12, atol=1e-9)


def test_a_step_in_command_follows_the_first_order_lag(p):
    tau, v = 0.02, 0.1  # s, m/s
    dev = _device(p, tau)
    xd = np.full(4, v)
    # Commands (N): a step up to c = 50 kN·s/m, one beyond the ceiling (c_cmd = C_HI), then off
    # (no force wanted: c_cmd = C_LO); 150 steps each, from the floor at t = 0.
    targets = (50000.0, C_HI, C_LO)
    cmds = (-50000.0 * v, -1e9 * v, 0.0)
    c0, worst = C_LO, 0.0
    for target, f in zip(targets, cmds):
        cmd = np.full(4, f)
        for k in range(1, 151):
            c = -_step(dev, xd, xd, cmd) / v
            exact = target + (c0 - target) * math.exp(-k * DT / tau)
            worst = max(worst, float(np.max(np.abs(c - exact))) / C_HI)
        c0 = exact
    assert worst <= 1e-12


def test_the_lagged_device_never_injects_energy(p):
    rng = np.random.default_rng(7)
    dev = _device(p, 0.01)
    xd = rng.normal(0.0, 0.05, (2000, 4))
    xd[::50] = 0.0  # rates exactly zero, too
    cmd = rng.normal(0.0, 3000.0, (2000, 4))
    for k in range(1, 2000):
        u = _step(dev, xd[k - 1], xd[k], cmd[k])
        assert np.all(u * xd[k] <= 0.0)
        c = C_LO + dev.state[1]
        assert np.all((C_LO <= c) & (c <= C_HI))
    res = _run(p, (C_LO, C_HI, 0.03))  # and in a run of the vehicle
    assert np.all(res.force * res.deflection_rate <= 0.0)
    assert np.any(res.force != 0.0)


@pytest.mark.slow
def test_the_comfort_of_a_band_does_not_improve_as_tau_grows(p):
    taus = (0.0, 0.01, 0.03)
    for band in ((0.0, 40000.0), (10000.0, 80000.0)):
        wb = [_run(p, band + (tau,)).metrics(RUN["settle"])[metric_name("car", "wb_rms")] for tau in taus]
        assert all(math.isfinite(w) for w in wb)
        # Measured (1 s runs, seed 1): strictly increasing, by 3–10 % (band (0, 40 kN·s/m):
        # 0.03462, 0.03572, 0.03826 m/s²); 0.1 % tolerance for a near tie.
        assert wb[0] <= wb[1] * 1.001 and wb[1] <= wb[2] * 1.001, (band, wb)
        assert wb[2] > wb[0]  # 30 ms is not free


def _spec(response_times=()) -> MapSpec:
    grid = SweepSpec(speeds=(200.0,), seeds=(1,), duration=0.5, settle=0.25, dt=DT)
    return MapSpec(grid, (0.0, 40000.0), (20000.0, 40000.0), dampers=(), response_times=response_times)


def test_the_tau_axis_adds_new_keys_only():
    plain, lagged = _spec(), _spec(parse_response_times("0.03,0.01"))
    assert lagged.response_times == (0.0, 0.01, 0.03) and "response_time" not in plain.to_dict()
    assert MapSpec.from_dict(lagged.to_dict()) == lagged and MapSpec.from_dict(plain.to_dict()) == plain
    law = dataclasses.replace(plain.grid, modes=(DEFAULT_LAW,)).cases()
    base, more = band_cases(plain, law), band_cases(lagged, law)
    # τ = 0: the same cases (the same run ids: a map resumes); then every band at each τ > 0.
    assert [c.case.run_id for c in more[:len(base)]] == [c.case.run_id for c in base]
    assert [c.case.device_band[2] for c in more[len(base):]] == [0.01] * 3 + [0.03] * 3
    assert len({c.case.run_id for c in more}) == 9

    def summary(spec, cases):  # synthetic Wb RMS: the band's c_Off, slowed by τ
        ref = MapCase(KIND_PASSIVE_BEST, law[0])
        unb = MapCase(KIND_UNBOUNDED, dataclasses.replace(law[0], mode="passive"))
        rows = {ref.case.run_id: 1.0, unb.case.run_id: 0.6}
        rows.update({c.case.run_id: 0.7 + c.band[0] / 1e5 + 10 * c.response_time for c in cases})
        table = [{"run_id": k, "status": "ok", **{metric_name(loc, "wb_rms"): w for loc in LOCATIONS}}
                 for k, w in rows.items()]
        return summarize_map(spec, [ref, unb, *cases], table, {ref.condition: 2e4}, {
            "total": 0, "skipped": 0, "completed": 0, "failed": 0, "missing": 0})

    old, new = jsonable(summary(plain, base)), jsonable(summary(lagged, more))  # NaN → None
    assert set(new) - set(old) == {"response_time_s", "response_model"}
    assert new["response_time_s"] == [0.0, 0.01, 0.03]
    (c_old,), (c_new,) = old["conditions"], new["conditions"]
    assert set(c_new) - set(c_old) == {"response_time"}
    assert {k: c_new[k] for k in c_old} == c_old  # the existing keys hold τ = 0, as before
    r0, r1, r2 = c_new["response_time"]
    assert r0["gain_pct"] == c_old["gain_pct"] and r2["tau_s"] == 0.03
    assert r1["gain_pct"]["car"][0][0] == pytest.approx(100 * (1 - 0.8))
    md = map_markdown(summary(lagged, more), None, 0.0)
    assert "| τ (ms) | c_Off \\ c_On (kN·s/m) |" in md and "How the zero-gain line moves with τ" in md
    assert "τ (ms)" not in map_markdown(summary(plain, base), None, 0.0)


@pytest.mark.parametrize("value", ["-0.01", "nan", "inf", "0.01,x"])
def test_a_bad_response_time_is_one_line_and_exit_2(value, tmp_path, capsys):
    code = cli.main(["damper", "map", f"--response-time={value}", "--out", str(tmp_path / "m"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--response-time" in err[0]
    assert not (tmp_path / "m").exists()


def test_a_bad_tau_of_the_device_and_the_run_is_refused(p):
    for tau in (-1.0, math.nan, math.inf):
        with pytest.raises(DeviceError, match="response time"):
            make_device(DEVICE, p, DT, DT, {"tau": tau})
        with pytest.raises(ValueError, match="response time"):
            RunSpec(**RUN, device_band=(C_LO, C_HI, tau))
    assert cli.main(["run", "--mode", DEFAULT_LAW, "--device", DEVICE, "--device-band", "0,1e4,-1"]) == 2


def test_the_response_time_travels_with_the_run(p):
    spec = RunSpec(**RUN, device_band=(1e4, 2e5, 0.02))
    replayed, _ = parse_run_command(spec.command())
    assert replayed.device_band == (1e4, 2e5, 0.02) and replayed.command() == spec.command()
    assert "--device-band 10000.0,200000.0,0.02" in " ".join(spec.command())
    assert spec.scenario(p).device_options == (("c_min", 1e4), ("c_max", 2e5), ("tau", 0.02))
    law = dataclasses.replace(_spec(parse_response_times("0.02")).grid, modes=(DEFAULT_LAW,)).cases()
    case = band_cases(_spec(parse_response_times("0.02")), law)[-1].case
    assert Case.from_dict(case.to_dict()) == case and case.runspec().device_band[2] == 0.02


def test_a_response_time_needs_a_finite_ceiling():
    """A lagging coefficient is not capped by |f_d|: with τ > 0 an unbounded c_On is refused
    (a run with it diverged at t = 0.024 s), without τ it is the unbounded device as before."""
    with pytest.raises(ValueError, match="finite C_ON"):
        RunSpec(**RUN, device_band=(0.0, math.inf, 0.01))
    assert RunSpec(**RUN, device_band=(0.0, math.inf)).device_band == (0.0, math.inf)
