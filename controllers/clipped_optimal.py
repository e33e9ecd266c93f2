"""Clipped-optimal control (Dyke, Spencer, Sain & Carlson 1996) with the comfort LQG's force.

v = Vmax·H((f_d − f)·f): full voltage when the damper should push harder in the direction it is
already pushing, else 0 V. f_d is the comfort LQG's desired force (``controllers/comfort_lqg.py``:
acceleration-weighted LQR on the correlated-noise Kalman estimate), f the measured damper force.
It is Equation 20 with one comparison (N = 1, k = 0), zero cases included, and runs compiled
like the paper's LQG (``controllers/lqg_kernel.py``) where the engines can.
"""

from __future__ import annotations

import numpy as np

from railmr_mj.model.params import Params

from .comfort_lqg import ComfortLQGController
from .damper_controller import signum_voltage
from .lqg_kernel import CompiledLQG

__all__ = ["ClippedOptimal", "make"]

CITATION = ("Dyke, Spencer, Sain & Carlson (1996), Modeling and control of magnetorheological "
            "dampers for seismic response reduction, Smart Mater. Struct. 5(5), 565–575")
N_COMPARISONS, STEP = 1, 0.0  # Equation 20's N and k that make it the clipped-optimal rule


class ClippedOptimal(ComfortLQGController):
    def step(self, t: float, accelerations: np.ndarray, forces: np.ndarray) -> np.ndarray:
        super().step(t, accelerations, forces)
        return signum_voltage(self._fd, np.asarray(forces, dtype=float), self._vmax, N_COMPARISONS, STEP)

    def compiled_law(self, true_state: bool = False) -> CompiledLQG | None:
        """The comfort LQG's compiled law with Equation 20 at N = 1, k = 0 (None where the
        LQG's would be, or ``step`` is not this class's)."""
        law = self._compiled_law(ClippedOptimal, true_state)
        return None if law is None else law._replace(N=N_COMPARISONS, k=STEP)


def make(params: Params, dt: float, wheelset_input: str) -> ClippedOptimal:
    return ClippedOptimal(params, dt=dt, wheelset_input=wheelset_input)
