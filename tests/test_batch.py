"""The batch path of the analytic engine: the same runs, stepped together, bit for bit."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from controllers.registry import MODES, modes_for
from railmr_mj.sim.control_step import plain
from railmr_mj.sim.engines.analytic_batch import BatchError, batch_refusal, batchable, run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

FIELDS = ("q", "qd", "qdd", "passenger", "deflection_rate", "force", "force_desired",
          "voltage_command", "voltage", "rails")
FLEXIBLE = str(Path(__file__).resolve().parents[1] / "examples" / "flexible_car_body.toml")


def _leaves(tree):
    """The arrays of a NamedTuple tree, depth first."""
    return [a for f in tree for a in (_leaves(f) if isinstance(f, tuple) else [f])
            if isinstance(a, np.ndarray)]


def _law_state(sc):
    law = getattr(sc.controller, "control_law", None)
    return [] if law is None else [a.copy() for a in _leaves(plain(law().state))]


def _assert_same(specs, batch, what, metrics=False):
    """Each batched Result is its single run's; returns the single runs' scenarios."""
    singles = [spec.scenario() for spec in specs]
    for spec, sc, got in zip(specs, singles, batch):
        want = simulate(sc)
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=f"{what} {name}")
        assert got.meta == want.meta
        if metrics:  # functions of the arrays above: once is enough
            assert got.metrics(spec.t_start) == pytest.approx(want.metrics(spec.t_start), nan_ok=True, rel=0)
    return singles


def _specs(mode, seeds=(1, 2, 3), **kw):
    return [RunSpec(level="paper", mode=mode, duration=0.5, settle=0.1, seed=s, **kw) for s in seeds]


@pytest.mark.parametrize("mode", modes_for("vertical"))
def test_every_mode_batches_bit_for_bit_or_says_why_not(mode):
    """Every registered mode on the Spencer dampers batches, bit for bit the single runs (and
    each controller ends in the state its single run leaves); the bounds on an ideal device are
    refused with the reason."""
    specs = _specs(mode)
    scs = [s.scenario() for s in specs]
    why = batch_refusal(scs[0])
    if MODES[mode].device == "ideal-force" or MODES[mode].device == "ideal-semiactive":
        assert why is not None and "desired force" in why and not batchable(scs[0])
        with pytest.raises(BatchError, match="cannot batch: .*desired force"):
            run_batch(scs)
        return
    assert why is None and batchable(scs[0])
    singles = _assert_same(specs, run_batch(scs), mode)
    for sc, single in zip(scs, singles):
        for a, b in zip(_law_state(sc), _law_state(single), strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"{mode} controller state")


@pytest.mark.slow
def test_a_mixed_batch_is_each_single_run():
    """Fixed voltages and laws of two families in one batch, in any order; a bending car body."""
    specs = (_specs("skyhook", (4,)) + _specs("passive-on", (5,)) + _specs("semiactive-comfort", (6,))
             + _specs("modal-skyhook", (7,)) + _specs("passive-off", (8,)))
    _assert_same(specs, run_batch([s.scenario() for s in specs]), "mixed", metrics=True)
    flexible = _specs("skyhook", (1,), params=FLEXIBLE) + _specs("semiactive-kf", (2,), params=FLEXIBLE)
    _assert_same(flexible, run_batch([s.scenario() for s in flexible]), "flexible")


def test_runs_that_need_python_or_differ_in_vehicle_are_refused():
    base = RunSpec(level="paper", mode="skyhook", duration=1.0)
    noisy = dataclasses.replace(base, sensor_noise=0.01).scenario()
    assert "sensor noise" in batch_refusal(noisy)
    assert "control delay" in batch_refusal(dataclasses.replace(base, control_delay=0.01).scenario())
    python = dataclasses.replace(base.scenario(), compiled_control=False)
    assert "compiled_control=False" in batch_refusal(python)
    with pytest.raises(BatchError, match="scenario 1 .*sensor noise"):
        run_batch([base.scenario(), noisy])
    shared = base.scenario()
    with pytest.raises(BatchError, match="share one controller object"):
        run_batch([shared, dataclasses.replace(shared, seed=2)])
    a = RunSpec(level="paper", mode="passive-on", duration=1.0).scenario()
    b = RunSpec(level="paper", mode="passive-on", duration=1.0, speed_kmh=150).scenario()
    with pytest.raises(BatchError, match="differs from scenario 0 in params"):
        run_batch([a, b])
    with pytest.raises(BatchError, match="at least one"):
        run_batch([])
