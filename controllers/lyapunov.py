"""Lyapunov control (Jansen & Dyke 2000): v_i = Vmax·H(−x̂ᵀ P Bᵢ fᵢ).

V(x) = xᵀPx is a Lyapunov function of the vehicle without its MR dampers (the "mr" plant,
csz = 0), Aᵀ P + P A = −Q; each damper goes to Vmax when its measured force fᵢ makes V fall
faster (x̂ᵀ P Bᵢ fᵢ < 0), else to 0 V. Q = C_cᵀ C_c + ε·I weights what ride comfort measures, the
car-body and passenger-point accelerations (the outputs of ``controllers/comfort_lqg.py``), with
ε = 1e-6 of its largest eigenvalue to make it definite. x̂ is the correlated-noise Kalman
estimate of the comfort LQG (its desired force is computed and recorded, not used). The law runs
compiled like the LQG (``controllers/lqg_kernel.py``, rule LYAPUNOV) where the engines can.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from railmr_mj.model.analytic import passenger_matrix
from railmr_mj.model.params import Params

from .comfort_lqg import ComfortLQGController
from .lqg_kernel import LYAPUNOV, CompiledLQG

__all__ = ["LyapunovControl", "lyapunov_matrix", "make"]

CITATION = ("Jansen & Dyke (2000), Semiactive control strategies for MR dampers: comparative "
            "study, J. Eng. Mech. 126(8), 795–803 (after Leitmann 1994)")
REGULARIZATION = 1e-6  # ε, relative to the largest eigenvalue of C_cᵀ C_c


def lyapunov_matrix(ss, passenger: np.ndarray) -> np.ndarray:
    """P (18×18, symmetric positive definite) of Aᵀ P + P A = −Q (see the module)."""
    cc = np.vstack([ss.Co[:1], passenger @ ss.Co])
    q = cc.T @ cc
    q = q + REGULARIZATION * np.linalg.eigvalsh(q).max() * np.eye(q.shape[0])
    p = scipy.linalg.solve_continuous_lyapunov(ss.A.T, -q)
    return 0.5 * (p + p.T)


class LyapunovControl(ComfortLQGController):
    def __init__(self, params: Params, dt: float = 1e-3, wheelset_input: str = "paper", **kw) -> None:
        super().__init__(params, dt=dt, wheelset_input=wheelset_input, **kw)
        self.P = lyapunov_matrix(self.ss, passenger_matrix(params))
        self._PB = self.P @ self.ss.B  # (18, 4)

    def step(self, t: float, accelerations: np.ndarray, forces: np.ndarray) -> np.ndarray:
        super().step(t, accelerations, forces)
        f = np.asarray(forces, dtype=float)
        decrease = (self.estimate @ self._PB) * f  # x̂ᵀ P Bᵢ fᵢ per damper
        return np.where(decrease < 0, self._vmax, 0.0)

    def compiled_law(self, true_state: bool = False) -> CompiledLQG | None:
        """The comfort LQG's compiled law with this voltage rule (None where the LQG's would
        be, or ``step`` is not this class's)."""
        if type(self).estimate is not LyapunovControl.estimate:  # the rule reads x̂ through it
            return None
        law = self._compiled_law(LyapunovControl, true_state)
        return None if law is None else law._replace(rule=LYAPUNOV, PB=self._PB)


def make(params: Params, dt: float, wheelset_input: str) -> LyapunovControl:
    return LyapunovControl(params, dt=dt, wheelset_input=wheelset_input)
