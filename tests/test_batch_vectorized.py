"""The batch's opt-in vectorized path (``run_batch(path="vectorized")``): the fixed-voltage runs
stepped together as arrays, within 1e-12 of the single runs; controlled runs beside them bit
for bit (they take the one-call-per-run path either way)."""

from __future__ import annotations

import numpy as np
import pytest

from railmr_mj.sim.engines.analytic_batch import run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

FIELDS = ("q", "qd", "qdd", "passenger", "deflection", "deflection_rate", "force", "voltage",
          "voltage_command", "rails")
TOLERANCE = 1e-12  # of each array's largest magnitude: the plant's sums are in another order than BLAS's


def _specs(mode, seeds, **kw):
    return [RunSpec(mode=mode, duration=0.5, settle=0.1, seed=s, **{"level": "paper", **kw}) for s in seeds]


def _largest_difference(got, want) -> float:
    """The largest difference of any output array, relative to that array's largest magnitude."""
    worst = 0.0
    for name in FIELDS:
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape, name
        scale = float(np.max(np.abs(b))) or 1.0
        worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    return worst


@pytest.fixture(scope="module")
def fixed_voltage():
    """Passive On and Passive Off on three seeds each, one vectorized batch, and their single runs."""
    specs = _specs("passive-on", (1, 2, 3)) + _specs("passive-off", (4, 5, 6))
    batch = run_batch([s.scenario() for s in specs], path="vectorized")
    return specs, batch, [simulate(s.scenario()) for s in specs]


@pytest.mark.slow
def test_fixed_voltage_runs_are_the_single_runs_within_1e_12(fixed_voltage):
    specs, batch, singles = fixed_voltage
    worst = [_largest_difference(got, want) for got, want in zip(batch, singles, strict=True)]
    assert max(worst) <= TOLERANCE, worst
    assert max(worst) > 0.0  # the plant's sums are not BLAS's: not bit for bit (the default path is)
    for got, want in zip(batch, singles):
        assert got.meta == want.meta and got.mode == want.mode
        np.testing.assert_array_equal(got.voltage_command, want.voltage_command)  # the held command
    on, off = batch[0].voltage[-1], batch[3].voltage[-1]
    assert np.all(on > 11.9) and np.all(off == 0.0)  # the filtered voltages reached their commands


def test_a_controlled_run_beside_them_stays_bit_for_bit():
    specs = _specs("semiactive-comfort", (7,)) + _specs("passive-on", (8,))
    got = run_batch([s.scenario() for s in specs], path="vectorized")
    want = [simulate(s.scenario()) for s in specs]
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(got[0], name), getattr(want[0], name), err_msg=name)
    assert _largest_difference(got[1], want[1]) <= TOLERANCE


def test_a_diverging_run_leaves_the_others_and_an_unknown_path_is_refused():
    specs = _specs("passive-on", (1,)) + _specs("passive-on", (2,), level=1e5)
    got = run_batch([s.scenario() for s in specs], path="vectorized", failed="none")
    assert got[1] is None and got[0] is not None
    assert _largest_difference(got[0], simulate(specs[0].scenario())) <= TOLERANCE
    with pytest.raises(ValueError, match="path must be one of prange, vectorized"):
        run_batch([specs[0].scenario()], path="fast")
