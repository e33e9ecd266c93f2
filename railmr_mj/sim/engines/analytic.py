"""Analytic engine: steps the state-space plant of ``analytic.py`` with the MR dampers.

The linear plant is advanced exactly over each step for a held damper force (zero-order hold)
and a track input that varies linearly inside the step (first-order hold), by one matrix
exponential computed once per run. The step loop is compiled with numba; the controller, a
Python object, is called between compiled segments at its own rate.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg
from numba import njit

from railmr_mj.model.analytic import build_matrices, passenger_matrix, state_space, static_equilibrium
from railmr_mj.model.mr_damper import pack_params, rest_force, spencer_advance, spencer_force, substep_count
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.scenario import (
    POSITION_LIMIT,
    RATE_LIMIT,
    ControlPort,
    Result,
    Scenario,
    SimulationDiverged,
    progress_bar,
)

__all__ = ["run", "discretize_foh"]


def discretize_foh(A: np.ndarray, Bu: np.ndarray, Bw: np.ndarray, dt: float):
    """Exact discretization of ẋ = A x + Bu u + Bw w over dt (s), u held, w linear in the step.

    Returns Φ, Γu, Γw0, Γw1 with x⁺ = Φx + Γu·u + Γw0·w_k + Γw1·(w_{k+1} − w_k).
    """
    n, mu, mw = A.shape[0], Bu.shape[1], Bw.shape[1]
    m = mu + mw
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = A
    big[:n, n:n + mu] = Bu
    big[:n, n + mu:n + m] = Bw
    big[n:n + m, n + m:] = np.eye(m) / dt  # the input ramp's slope
    E = scipy.linalg.expm(big * dt)
    Phi = np.ascontiguousarray(E[:n, :n])
    G0 = E[:n, n:n + m]
    G1 = E[:n, n + m:]
    return Phi, G0[:, :mu].copy(), G0[:, mu:].copy(), G1[:, mu:].copy()


@njit(cache=True)
def _segment(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, mr, y, z, uf, pk, v, dt, nsub, f_rest,
             qlim, vlim):
    """Advance steps k0 → k1 in place; return the first bad step index, or −1."""
    for k in range(k0, k1):
        x = X[k]
        xn = Phi @ x + Gu @ U[k] + Gw0 @ W[k] + Gw1 @ (W[k + 1] - W[k])
        for i in range(xn.shape[0]):
            if not (abs(xn[i]) < (qlim if i < 9 else vlim)):  # also catches NaN
                X[k + 1] = xn
                return k + 1
        X[k + 1] = xn
        if mr:
            q0 = x[:9].copy()
            qd0 = x[9:].copy()
            q1 = xn[:9].copy()
            qd1 = xn[9:].copy()
            spencer_advance(y, z, uf, pk, S @ q0, S @ qd0, S @ q1, S @ qd1, v, dt, nsub)
            f = spencer_force(y, z, uf, pk, S @ q1, S @ qd1)
            for i in range(4):
                # The damper resists with f; on the car body it acts as −f (preload removed).
                U[k + 1, i] = -(f[i] - f_rest)
                Uf[k + 1, i] = uf[i]
    return -1


def run(sc: Scenario, progress: bool = False) -> Result:
    """Simulate ``sc`` on the analytic engine; see :class:`railmr_mj.sim.scenario.Result`."""
    start = time.perf_counter()
    p = sc.params
    mat = build_matrices(p, sc.config, sc.wheelset_input)
    ss = state_space(mat)
    P = passenger_matrix(p)
    S = np.ascontiguousarray(mat.damper_jacobian)
    T, dt = sc.n_steps, sc.dt
    t = np.arange(T + 1) * dt
    w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
    W = np.ascontiguousarray(np.hstack([w1, w1d]))
    Phi, Gu, Gw0, Gw1 = discretize_foh(ss.A, ss.B, ss.G, dt)

    X = np.zeros((T + 1, 18))
    # Start in static equilibrium under the initial rail heights (no start-up jolt).
    X[0, :9] = static_equilibrium(mat, w1[0])
    U = np.zeros((T + 1, 4))
    Uf = np.zeros((T + 1, 4))
    mr = sc.config == "mr"
    pk = pack_params(p.mr_damper)
    f_rest = rest_force(p.mr_damper)
    y = S @ X[0, :9]
    z = np.zeros(4)
    uf = np.zeros(4)
    nsub = substep_count(dt, sc.damper_substep)
    if mr:
        U[0] = -(spencer_force(y, z, uf, pk, S @ X[0, :9], S @ X[0, 9:]) - f_rest)

    port = ControlPort(sc, idle_every=2000)
    bar = progress_bar(sc, "analytic", progress)
    for k0 in range(0, T, port.every):
        k1 = min(k0 + port.every, T)
        bar.update((k1 - k0) * dt)
        if port.due(k0):
            port.update(k0, float(t[k0]), ss.Co @ X[k0] + ss.D @ U[k0] + ss.H @ W[k0], U[k0])
        v = port.v
        bad = _segment(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, mr, y, z, uf, pk, v, dt, nsub,
                       f_rest, POSITION_LIMIT, RATE_LIMIT)
        if bad >= 0:
            bar.close()
            # The plant update is exact: a smaller dt will not help; the input or the
            # parameters drive the vehicle beyond any physical motion.
            raise SimulationDiverged(float(t[bad]), X[bad].copy(), "check the track level and parameters")
    bar.close()
    port.finish()
    if not mr:
        Uf[:] = 0.0

    q, qd = X[:, :9], X[:, 9:]
    qdd = X @ ss.Co.T + U @ ss.D.T + W @ ss.H.T
    if not mr:  # report the viscous secondary dampers' force (it is in C, not in u)
        U = -p.vehicle.csz * (qd @ S.T)
    return Result(
        t=t, q=q, qd=qd, qdd=qdd, passenger=qdd @ P.T,
        deflection=q @ S.T, deflection_rate=qd @ S.T,
        force=U, force_desired=port.force_desired, voltage_command=port.voltage_command, voltage=Uf, rails=w1,
        engine="analytic", mode=sc.mode, dt=dt, wall_time=time.perf_counter() - start,
        meta={"n_steps": T, "damper_substeps": nsub, "wheelset_input": sc.wheelset_input,
              "profile": sc.profile.description},
    )
