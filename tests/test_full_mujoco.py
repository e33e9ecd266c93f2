"""``railmr run --model full --engine mujoco`` (docs/lateral.md, "The MuJoCo full run"): the
full vehicle stepped by MuJoCo with its creep and yaw-damper callbacks, against the analytic
full run on the same track, dampers and inputs.

Measured 2026-12-21 (fra6 at its paper level, seed 1, 300 km/h, 0.5 s at 5e-4 s, passive-on: the
MR dampers at the maximum voltage in the vertical secondary positions, the yaw dampers as
MuJoCo's actuator states): NRMSE of the car-body vertical and lateral accelerations 5.8e-4 and
2.5e-4, RMS of every signal of validate_full.SIGNALS within 1.9e-4. The difference grows with the
amplitude (MuJoCo's exact geometry against the linear model): 3.2e-2 NRMSE of the lateral
acceleration at level 1 of fra5, 3.2e-3 at level 0.1.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from railmr_mj.analysis import validate_full
from railmr_mj.apps.cli import EXIT_DIVERGED, main
from railmr_mj.model.paper_level import paper_level
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.mujoco.diagnostics import MuJoCoFailed
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

SPEC = RunSpec(model="full", mode="passive-on", track="fra6", level=paper_level("fra6"),
               speed_kmh=300.0, duration=0.5, settle=0.25, seed=1)


@pytest.fixture(scope="module")
def runs():
    params = SPEC.load_params()
    return (simulate(SPEC.scenario(params), engine="analytic"),
            simulate(SPEC.scenario(params), engine="mujoco"))


@pytest.mark.slow
def test_the_engines_agree_on_a_short_full_run(runs):
    a, m = runs
    assert m.engine == "mujoco" and m.meta["model"] == "full"
    for name in ("q", "qd", "qdd", "passenger", "lateral", "wheelset_lateral", "creep_force",
                 "lateral_rails", "rails", "deflection", "force", "voltage"):
        assert getattr(m, name).shape == getattr(a, name).shape, name
    np.testing.assert_array_equal(m.lateral_rails, a.lateral_rails)  # the same lateral input
    cmp = validate_full.compare_runs(a, m, SPEC.t_start)
    assert not cmp.absent.any() and np.all(cmp.ra > 0)  # every signal is excited
    tracked = [validate_full.SIGNALS.index(s) for s in ("vertical", "lateral")]
    assert cmp.nrmse[tracked].max() < validate_full.NRMSE_TOL
    assert cmp.rms_err.max() < validate_full.RMS_TOL
    # measured 5.8e-4 and 1.9e-4: a regression far below the tolerances shows here
    assert cmp.nrmse[tracked].max() < 2e-3 and cmp.rms_err.max() < 1e-3
    # the yaw dampers and the MR dampers act: the same state, coordinate by coordinate
    w = a.window(SPEC.t_start)
    scale = np.sqrt(np.mean(a.q[w] ** 2, axis=0))
    assert np.max(np.sqrt(np.mean((m.q[w] - a.q[w]) ** 2, axis=0)) / scale) < 1e-2
    assert np.all(m.voltage[1:] > 0) and np.sqrt(np.mean(m.force ** 2)) > 10.0  # N; 46 measured


def test_both_engines_are_registered_for_the_full_model():
    assert {"analytic", "mujoco"} <= {n for n, e in ENGINES.items() if "full" in e.models}


def test_an_unphysical_wheelset_is_a_one_line_divergence(tmp_path, capsys):
    """A wheelset of 1 g: the creep damping 2·f22/(V·m) makes MuJoCo's step unstable at once;
    MuJoCo's warning becomes one line naming the joint, exit 3."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[lateral]\nmw = 1e-3\nIwz = 1e-3\n")
    code = main(["run", "--model", "full", "--engine", "mujoco", "--duration", "0.02",
                 "--settle", "0", "--params", str(bad)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_DIVERGED
    assert len(err) == 1 and "diverged" in err[0] and "wheelset_1_y" in err[0], err


def test_a_mujoco_error_is_a_python_exception_and_the_callbacks_are_restored(monkeypatch):
    """A MuJoCo error in a step (``mujoco.FatalError``, injected in ``mj_step1``) becomes
    ``MuJoCoFailed`` (a ``SimulationDiverged``: exit 3) at its step, and the run's process-global
    creep and yaw-damper callbacks are uninstalled on the way out."""
    sc = dataclasses.replace(SPEC, duration=0.01).scenario()
    calls = {"n": 0}
    step1 = mujoco.mj_step1

    def failing(m, d):
        calls["n"] += 1
        if calls["n"] == 3:
            raise mujoco.FatalError("injected")
        step1(m, d)

    monkeypatch.setattr(mujoco, "mj_step1", failing)
    with pytest.raises(MuJoCoFailed, match="MuJoCo failed in the step from t = 0.001 s: injected"):
        simulate(sc, engine="mujoco")
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_act_dyn() is None
