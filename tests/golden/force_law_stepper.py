"""TEST REFERENCE, frozen: the investigation's former ideal-device stepper (force_law_run).

Kept word for word from before the damper devices existed, as an implementation independent of
the engines and of ``railmr_mj.sim.devices``: ``tests/test_devices.py`` checks that ordinary runs
with the ideal devices reproduce it. It applies each force at once; the devices a step later.
"""

from __future__ import annotations

import math

import numpy as np

from railmr_mj.model.analytic import build_matrices, passenger_matrix, state_space
from railmr_mj.model.params import Params
from railmr_mj.model.track import RailProfile, wheelset_inputs
from railmr_mj.sim.engines.analytic import discretize_foh
from railmr_mj.vocabulary import TABLE3_KEYS


def force_law_run(params: Params, profile: RailProfile, duration: float, K: np.ndarray,
                  law: str = "active", c_lo: float = 0.0, c_hi: float = math.inf,
                  dt: float = 1e-3, t_start: float = 1.0) -> dict:
    """DIAGNOSTIC: the linear "mr" vehicle with an ideal force device, u_d = −K x (true state).

    Laws (force on the car body, held over each step):
    * ``"active"``: u = u_d (an actuator that can also inject energy);
    * ``"semiactive"``: u = u_d where u_d·δ̇ < 0, else 0 (ideal semiactive: any dissipative
      force, zero force when off);
    * ``"band"``: a semiactive device whose force lies between c_lo·|δ̇| and c_hi·|δ̇| (N·s/m),
      opposing δ̇, as close to u_d as that band allows.

    Returns
    -------
    dict
        Table 3 RMS (m/s², rad/s²), ``force`` RMS (N), ``power`` (mean u·δ̇, W, per damper) and
        ``infeasible`` (share of samples with u_d·δ̇ > 0).
    """
    mat = build_matrices(params, "mr")
    ss = state_space(mat)
    Phi, Gu, Gw0, Gw1 = discretize_foh(ss.A, ss.B, ss.G, dt)
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    w1, w1d = wheelset_inputs(profile, t, params.vehicle)
    W = np.hstack([w1, w1d])
    S = mat.Fu.T
    X = np.zeros((n + 1, 18))
    X[0, :9] = np.linalg.solve(mat.K, mat.Fw[:, :8] @ w1[0])
    U = np.zeros((n + 1, 4))
    Ud = np.zeros((n + 1, 4))
    K = np.asarray(K, float)
    for k in range(n + 1):
        x = X[k]
        ud = -(K @ x)
        rate = S @ x[9:]
        if law == "active":
            u = ud
        elif law == "semiactive":
            u = np.where(ud * rate < 0, ud, 0.0)
        elif law == "band":
            mag = np.clip(np.abs(ud) * (ud * rate < 0), c_lo * np.abs(rate), c_hi * np.abs(rate))
            u = -np.sign(rate) * mag
        else:
            raise ValueError(f"unknown law {law!r}")
        U[k], Ud[k] = u, ud
        if k < n:
            X[k + 1] = Phi @ x + Gu @ u + Gw0 @ W[k] + Gw1 @ (W[k + 1] - W[k])
    qdd = X @ ss.Co.T + U @ ss.D.T + W @ ss.H.T
    pas = qdd @ passenger_matrix(params).T
    keep = t >= t_start - 1e-12
    sig = np.column_stack([qdd[:, :3], pas])[keep]
    out = dict(zip(TABLE3_KEYS, map(float, np.sqrt(np.mean(sig**2, axis=0)))))
    rate = X[:, 9:] @ S.T
    out["force"] = float(np.sqrt(np.mean(U[keep] ** 2)))
    out["power"] = np.mean(U[keep] * rate[keep], axis=0).tolist()
    out["infeasible"] = float(np.mean(Ud[keep] * rate[keep] > 0))
    return out
