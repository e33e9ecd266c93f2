"""The sign of Kwok's hysteresis shift δ (docs/model.md §3.10): with δ > 0 the tanh model's
hysteretic term runs the way the paper damper's Bouc–Wen term α·z does, with δ < 0 backwards.

The form of the tanh model is not verified against its paper (§3.10); what is checked here is
the direction of its hysteresis, which the form must get right: on a stroke from −A the
hysteretic force at a given ẋ > 0 is lower on the accelerating half (x < 0) than on the
decelerating half (x > 0). The hysteretic terms are compared, not the total forces: their
stiffness terms differ between the halves by some 90 N the same way and would hide a wrong δ.
The numbers are the ones §3.10 quotes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from railmr_mj.model.dampers import kwok_tanh
from railmr_mj.model.mr_damper import pack_params, spencer_advance
from railmr_mj.model.params import load_params

DT = 2e-4  # s: 5 kHz, the paper damper advanced with 4 RK4 sub-steps a sample
AMPLITUDE, FREQUENCY = 0.01, 1.0  # m, Hz: three cycles, the last one read
# mean decelerating-half − accelerating-half hysteretic force (N) at rates below 30 % of the
# peak, as docs/model.md §3.10 quotes them: the paper damper's α·z at 0 and 12 V; the tanh term
# of spencer-fit-kwok-tanh (alpha_b = 0: one value at both)
PAPER_GAPS = {0.0: 9.6, 12.0: 2.5}
KWOK_GAP = 4.7


@pytest.fixture(scope="module")
def sine():
    """x, ẋ of the sine and the masks of its two halves at slow positive rates."""
    t = np.arange(int(round(3 / FREQUENCY / DT)) + 1) * DT
    w = 2 * math.pi * FREQUENCY
    x, xd = AMPLITUDE * np.sin(w * t), AMPLITUDE * w * np.cos(w * t)
    slow = (t >= 2 / FREQUENCY) & (xd > 0) & (xd < 0.3 * AMPLITUDE * w)
    return x, xd, slow & (x < 0), slow & (x > 0)


def _gap(force, accelerating, decelerating) -> float:
    return float(force[decelerating].mean() - force[accelerating].mean())


def _paper_alpha_z(x, xd, volts):
    """α(v)·z (N) of the paper damper along x, ẋ under a held v, from rest (y = x[0], z = 0)."""
    mr = load_params(damper="paper").mr_damper
    pk = pack_params(mr)
    y, z, u = np.array([x[0]]), np.zeros(1), np.array([volts])
    x0, xd0, x1, xd1 = (np.empty(1) for _ in range(4))
    v = np.array([volts])
    zs = np.empty_like(x)
    for k in range(x.size):
        zs[k] = z[0]
        if k + 1 < x.size:
            x0[0], xd0[0], x1[0], xd1[0] = x[k], xd[k], x[k + 1], xd[k + 1]
            spencer_advance(y, z, u, pk, x0, xd0, x1, xd1, v, DT, 4)
    return (mr.alpha_a + mr.alpha_b * volts) * zs


def _kwok_tanh_term(values, x, xd, volts):
    alpha = values["alpha_a"] + values["alpha_b"] * volts
    return alpha * np.tanh(values["beta"] * xd + values["delta"] * np.tanh(x / values["x_eps"]))


@pytest.mark.parametrize("volts", [0.0, 12.0])
def test_a_positive_delta_runs_the_hysteresis_the_paper_dampers_way(sine, volts):
    x, xd, acc, dec = sine
    assert _gap(_paper_alpha_z(x, xd, volts), acc, dec) == pytest.approx(PAPER_GAPS[volts], abs=0.2)
    values = dict(load_params(damper="spencer-fit-kwok-tanh").damper_model.values)
    assert values["delta"] > 0
    # the tanh term is the hysteresis of the model: the force less c·ẋ + k·x + f0
    force = kwok_tanh.tanh_force(x, xd, np.full_like(x, volts), *(values[k] for k in (
        "c_a", "c_b", "k_a", "k_b", "alpha_a", "alpha_b", "beta", "delta", "x_eps", "f0")))
    rest = ((values["c_a"] + values["c_b"] * volts) * xd + (values["k_a"] + values["k_b"] * volts) * x
            + values["f0"])
    np.testing.assert_allclose(force - rest, _kwok_tanh_term(values, x, xd, volts), atol=1e-9)
    assert _gap(force - rest, acc, dec) == pytest.approx(KWOK_GAP, abs=0.2)
    # δ < 0 runs it backwards: the accelerating half above the decelerating one
    backwards = _gap(_kwok_tanh_term({**values, "delta": -values["delta"]}, x, xd, volts), acc, dec)
    assert backwards == pytest.approx(-5.0, abs=0.2)
