"""The analytic engine for many runs at once: one vehicle, many tracks or seeds, fixed voltages.

Monte-Carlo and robustness studies run the same vehicle on many tracks. Runs without a
controller that acts on measurements (``passive``, ``passive-off``, ``passive-on``) share
everything but their rail input: the matrices, their exponential and the damper parameters are
built once, and the runs are stepped in parallel threads (numba ``prange``) by the analytic
engine's own compiled step (:func:`railmr_mj.sim.engines.analytic.segment`). Each result is bit
for bit the one :func:`railmr_mj.sim.engines.analytic.run` gives (``tests/test_batch.py``).
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from numba import njit, prange

from controllers.passive import ConstantVoltage
from railmr_mj.model.analytic import build_matrices, state_space, static_equilibrium
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.devices import KERNEL_PYTHON, kernel_force
from railmr_mj.sim.engines.analytic import discretize_foh, make_result, segment
from railmr_mj.sim.scenario import POSITION_LIMIT, RATE_LIMIT, Result, Scenario, SimulationDiverged

__all__ = ["run_batch", "batchable", "BatchError"]


class BatchError(ValueError):
    """Scenarios that cannot be stepped together (one line: which field differs)."""


_SHARED = ("params", "duration", "dt", "wheelset_input", "damper_substep", "device", "device_options")


def batchable(sc: Scenario) -> bool:
    """True when ``sc`` needs no controller call during the run (a fixed voltage or none)."""
    ctl = sc.make_controller()
    return (ctl is None or isinstance(ctl, ConstantVoltage)) and sc.make_device().kernel != KERNEL_PYTHON \
        and sc.control_delay == 0.0


def _check(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise BatchError("run_batch needs at least one scenario")
    first = scenarios[0]
    for i, sc in enumerate(scenarios):
        if not batchable(sc):
            raise BatchError(f"scenario {i} ({sc.name or sc.mode}) calls a controller during the run; "
                             "only passive, passive-off and passive-on runs batch")
        for name in _SHARED:
            if getattr(sc, name) != getattr(first, name):
                raise BatchError(f"scenario {i} differs from scenario 0 in {name}: batched runs "
                                 "share the vehicle and the numerics")


@njit(cache=True, parallel=True)
def _step_all(X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest, qlim, vlim):  # pragma: no cover
    n, bad = X.shape[0], np.full(X.shape[0], -1)
    for i in prange(n):
        bad[i] = segment(0, X.shape[1] - 1, X[i], U[i], Uf[i], W[i], Phi, Gu, Gw0, Gw1, S, kind,
                         st[i], pk, cmd[i], dt, nsub, f_rest, qlim, vlim)
    return bad


def run_batch(scenarios: Sequence[Scenario]) -> list[Result]:
    """Simulate fixed-voltage scenarios of one vehicle together; Results in input order.

    Wall times are the batch's share per run (total / number of runs).
    """
    start = time.perf_counter()
    _check(scenarios)
    sc0 = scenarios[0]
    mat = build_matrices(sc0.params, sc0.config, sc0.wheelset_input)
    ss = state_space(mat)
    S = np.ascontiguousarray(mat.damper_jacobian)
    T, dt, n = sc0.n_steps, sc0.dt, len(scenarios)
    m = S.shape[1]  # coordinates: 9, or 9 + modes with a bending car body
    t = np.arange(T + 1) * dt
    disc = discretize_foh(ss.A, ss.B, ss.G, dt)
    X, U, Uf = np.zeros((n, T + 1, 2 * m)), np.zeros((n, T + 1, 4)), np.zeros((n, T + 1, 4))
    W = np.zeros((n, T + 1, 16))
    rails, devices, cmds = [], [], np.zeros((n, 4))
    for i, sc in enumerate(scenarios):
        w1, w1d = wheelset_inputs(sc.profile, t, sc.params.vehicle)
        W[i] = np.hstack([w1, w1d])
        rails.append(w1)
        X[i, 0, :m] = static_equilibrium(mat, w1[0])  # as the single-run engine: no start-up jolt
        dev = sc.make_device()
        dev.start(S @ X[i, 0, :m], S @ X[i, 0, m:])
        kernel_force(dev.kernel, dev.state, dev.params, S @ X[i, 0, :m], S @ X[i, 0, m:], cmds[i],
                     dev.f_rest, U[i, 0], Uf[i, 0])
        ctl = sc.make_controller()
        if ctl is not None:
            cmds[i] = dev.saturate(np.asarray(ctl.step(0.0, np.zeros(9), np.zeros(4)), dtype=float))
        devices.append(dev)
    d0 = devices[0]
    states = np.ascontiguousarray(np.stack([d.state for d in devices]))
    bad = _step_all(X, U, Uf, W, *disc, S, d0.kernel, states, d0.params, cmds, dt, d0.nsub, d0.f_rest,
                    POSITION_LIMIT, RATE_LIMIT)
    for i, k in enumerate(bad):
        if k >= 0:
            raise SimulationDiverged(float(t[k]), X[i, k].copy(), f"batched run {i}: check the track "
                                     "level and parameters")
    wall = (time.perf_counter() - start) / n
    return [make_result(sc, ss, S, t, X[i], U[i], Uf[i], W[i], rails[i], devices[i],
                        np.tile(cmds[i], (T + 1, 1)), np.full((T + 1, 4), np.nan), wall)
            for i, sc in enumerate(scenarios)]
