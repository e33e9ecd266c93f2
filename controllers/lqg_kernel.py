"""The paper's LQG law as one compiled step, for the engines' compiled loops.

The same operations, in the same order, as :meth:`controllers.lqg.LQGController.step` with the
``"steady"`` estimator (either hold of :class:`controllers.lqg.SteadyStateEstimator`), then
u_d = −K x̂ (or −K x with the true state x, for the investigation's bounds) and the voltage rule:
Equation 20 (the paper's LQG, and clipped-optimal control with N = 1, k = 0) or Lyapunov control's
v_i = Vmax·H(−x̂ᵀ P Bᵢ fᵢ) (``controllers/lyapunov.py``). The voltages are bit for bit those of
the Python path (``tests/test_compiled_law.py``). An engine uses it when the controller offers it
(``LQGController.compiled_law``) and the run has no sensor noise, no control delay and a
voltage device (``ControlPort.compiled_law``); otherwise it calls the controller from Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from controllers.damper_controller import _signum_1d

__all__ = ["CompiledLQG", "lqg_step", "input_error", "ZOH", "FOH", "SIGNUM", "LYAPUNOV", "N_FIELDS"]

ZOH, FOH = 0, 1  # holds of the steady estimator
SIGNUM, LYAPUNOV = 0, 1  # voltage rules: Equation 20, or Lyapunov control's on–off rule
N_FIELDS = 13  # length of CompiledLQG.as_kernel(): how controllers/law_kernel.py tells it apart


class CompiledLQG(NamedTuple):
    """A steady-estimator LQG law.

    ``hold`` ZOH: x̂ ← Ad x̂ + Bd [u; y] with Bd (18, 13). FOH: z = y − D u and
    x̂ ← Ad x̂ + Bd u₀ + Bz0 z₀ + Bz1 (z − z₀) with Bd (18, 4), Bz0, Bz1 (18, 9), D (9, 4) (for
    ZOH those three are unused zeros). K (4, 18), Equation 20's vmax (V), N (-), k (-), the
    initial estimate x0 (18,), and ``true_state``: u_d = −K x on the engine's true state x
    (``controllers.true_state_lqr.TrueStateLQG``, a bound) instead of −K x̂; x̂ is still updated.
    ``rule`` SIGNUM: Equation 20 with N and k; LYAPUNOV: v_i = vmax where (x̂ᵀ PB)_i·f_i < 0, else
    0, with PB = P·B (18, 4) of ``controllers/lyapunov.py``.
    """

    hold: int
    Ad: np.ndarray
    Bd: np.ndarray
    Bz0: np.ndarray
    Bz1: np.ndarray
    D: np.ndarray
    K: np.ndarray
    vmax: float
    N: int
    k: float
    x0: np.ndarray
    true_state: bool = False
    rule: int = SIGNUM
    PB: np.ndarray | None = None

    def start_state(self) -> tuple:
        """A fresh estimator state for :func:`lqg_step`: (x̂ = x0, s, started, fd, v)."""
        return self.x0.copy(), np.zeros(13), np.zeros(1, dtype=np.bool_), np.zeros(4), np.zeros(4)

    def as_kernel(self) -> tuple:
        """The law as :func:`lqg_step` takes it (no x0; plain scalars)."""
        PB = np.zeros((self.K.shape[1], self.K.shape[0])) if self.PB is None else self.PB
        return (int(self.hold), self.Ad, self.Bd, self.Bz0, self.Bz1, self.D, self.K,
                float(self.vmax), int(self.N), float(self.k), bool(self.true_state), int(self.rule), PB)


def input_error(t: float) -> ValueError:
    """The error of a compiled law whose input was not finite at t (s): the Python path's."""
    return ValueError(f"controller input not finite at t = {t:.6g} s (f_desired and f_measured must be finite)")


@njit(cache=True)
def lqg_step(law, xhat, s, started, u, y, x, fd, v):  # pragma: no cover - compiled
    """One control step on measured forces u (N, 4) and accelerations y (9); writes the desired
    forces fd (N) and voltages v (V). ``law`` = (hold, Ad, Bd, Bz0, Bz1, D, K, vmax, N, k,
    true_state, rule, PB); ``xhat`` (18), ``s`` (13: the last [u; y], or [u; z] for FOH) and ``started``
    (1, bool) are the estimator's state; x (18) is the true state, read only with true_state.
    Returns False for a non-finite fd or u (v is then not written)."""
    hold, Ad, Bd, Bz0, Bz1, D, K, vmax, N, k, true_state, rule, PB = law
    if hold == ZOH:
        if started[0]:
            xhat[:] = Ad @ xhat + Bd @ s
        s[4:] = y
    else:
        z = y - D @ u
        if started[0]:
            z0 = s[4:]  # read before s is overwritten below
            xhat[:] = Ad @ xhat + Bd @ s[:4] + Bz0 @ z0 + Bz1 @ (z - z0)
        s[4:] = z
    s[:4] = u
    started[0] = True
    f = -(K @ x) if true_state else -(K @ xhat)
    fd[:] = f
    if not math.isfinite(f.sum() + u.sum()):
        return False
    if rule == LYAPUNOV:
        decrease = (xhat @ PB) * u  # x̂ᵀ P Bᵢ fᵢ per damper
        for i in range(v.size):
            v[i] = vmax if decrease[i] < 0.0 else 0.0
    else:
        v[:] = _signum_1d(f, u, vmax, N, k)
    return True
