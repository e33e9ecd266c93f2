"""The full vehicle's compiled paths (docs/performance.md, "Full vehicle") against their
references: the MuJoCo callback compiled in one call (``wheel_rail.contact_kernel``, the yaw
dampers' ḟ through ``ctrl``) against the Python callbacks it replaces, and the analytic
engine's compiled steps with lateral devices (``analytic_lateral.lateral_segment``) against
the product they compute."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from railmr_mj.sim.devices import KERNEL_FORCE, KERNEL_NONE
from railmr_mj.sim.engines.analytic_lateral import GROUP, lateral_segment
from railmr_mj.sim.mujoco.full_run import LateralTrack
from railmr_mj.sim.mujoco.lateral_full import full_model, maxwell_forces, rolling
from railmr_mj.sim.mujoco.wheel_rail import creep_forces

SPEED = 250.0 / 3.6  # m/s
DT = 1e-3  # s, the sampled rails' step


class _PythonTrack:
    """A track with the two methods only: the creep callback's Python path."""

    def __init__(self, track: LateralTrack) -> None:
        self.rails, self.record = track.rails, track.record


@pytest.fixture(scope="module")
def moving():
    """The shipped full vehicle moving: every free coordinate, rate and yaw-damper force off
    zero, at a time between two rail samples; the rails an alignment of a few mm."""
    fm = full_model()
    model = fm.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    data.qpos[:] = 1e-3 * rng.standard_normal(model.nq)
    data.qvel[:] = 1e-2 * rng.standard_normal(model.nv)
    data.act[:] = 1e3 * rng.standard_normal(model.na)
    y_rail = 3e-3 * rng.standard_normal((6, 8))
    return fm, data, y_rail


def _forward(model, data, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    data.time = time
    mujoco.mj_forward(model, data)
    return data.qfrc_passive.copy(), data.act_dot.copy(), data.qacc.copy()


@pytest.mark.parametrize("time", [2.0 * DT, 2.5 * DT])  # on a sample (recorded), between two
def test_the_compiled_callback_is_the_python_callbacks_bit_for_bit(moving, time):
    fm, data, y_rail = moving
    model = fm.model
    fast, slow = LateralTrack(y_rail, DT), LateralTrack(y_rail, DT)
    with rolling(model, fm.contacts, SPEED, track=fast):
        compiled = _forward(model, data, time)
    with creep_forces(model, fm.contacts, SPEED, track=_PythonTrack(slow)), maxwell_forces(model):
        python = _forward(model, data, time)
    for a, b in zip(compiled, python):
        assert np.array_equal(a, b)
    assert np.array_equal(fast.creep, slow.creep)
    assert np.abs(fast.creep[2]).min() > 0 if time == 2.0 * DT else not fast.creep.any()
    assert np.abs(compiled[1]).min() > 0  # the yaw dampers' ḟ is there
    # outside the block the model is as it was: user dynamics, no callback (ḟ = 0)
    assert np.all(model.actuator_dyntype[model.actuator_dyntype != 0] == mujoco.mjtDyn.mjDYN_USER)
    mujoco.mj_forward(model, data)
    assert not data.act_dot.any() and mujoco.get_mjcb_passive() is None


def test_the_compiled_callback_reads_a_rail_array_in_place(moving):
    fm, data, _y = moving
    model = fm.model
    rails = np.zeros((4, 2))
    with creep_forces(model, fm.contacts, SPEED, rails=rails):
        before = _forward(model, data, 0.0)[0]
        rails[1] = (2e-3, 1e-3)  # a stepping loop writes the rails before each step
        after = _forward(model, data, 0.0)[0]
    with creep_forces(model, fm.contacts, SPEED, rails=np.asfortranarray(rails)):  # Python path
        python = _forward(model, data, 0.0)[0]
    assert np.array_equal(after, python) and not np.array_equal(before, after)


def test_lateral_segment_steps_the_plant_product_and_holds_the_clipped_commands():
    rng = np.random.default_rng(3)
    n, nx, nu, m, nw, T = 3, 8, 4, GROUP, 5, 6
    big = 0.1 * rng.standard_normal((nx, nx + nu + m + 2 * nw))
    J, S = rng.standard_normal((m, n)), rng.standard_normal((4, n))
    X, U, Uf = np.zeros((T + 1, nx)), np.zeros((T + 1, nu)), np.zeros((T + 1, 4))
    X[0] = rng.standard_normal(nx)
    W = rng.standard_normal((T + 1, nw))
    force, volt, delta, rate = (np.zeros((T + 1, m)) for _ in range(4))
    cmd = np.array([-1.0, 0.5, 2.0, 3.0])
    state, params = np.zeros((1, 3, 4)), np.zeros((1, 1))
    args = (X, U, Uf, W, big, np.empty(big.shape[1]), np.full(nx, 1e9), J, S, KERNEL_NONE,
            state[0], params[0], np.zeros(4), 1, 0.0, np.array([KERNEL_FORCE]), state, params,
            np.array([1]), np.zeros(1), cmd, 2.0, force, volt, delta, rate, 1e-3)
    assert lateral_segment(0, T, *args) == -1
    for k in range(T):
        z = np.concatenate([X[k], U[k], force[k], W[k], W[k + 1] - W[k]])
        np.testing.assert_allclose(X[k + 1], big @ z, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(delta[k + 1], J @ X[k + 1, :n], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(rate[k + 1], J @ X[k + 1, n:2 * n], rtol=1e-13, atol=1e-15)
        assert np.array_equal(force[k + 1], [0.0, 0.5, 2.0, 2.0])  # the 0…Vmax clip
    assert np.array_equal(cmd, [-1.0, 0.5, 2.0, 3.0])  # the caller's command is not changed
    X[0, 0] = 1e12  # beyond the bound: the first bad step is reported with its state
    args = (X, U, Uf, W, big, np.empty(big.shape[1]), np.full(nx, 1e3)) + args[7:]
    bad = lateral_segment(0, T, *args)
    assert bad >= 1 and not np.all(np.abs(X[bad]) < 1e3)
