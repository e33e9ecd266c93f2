"""Control laws for railmr: fixed voltage, LQG, and the Equation 20 damper controller."""

import railmr_mj  # noqa: F401  (numba's cache folder is set there, before the kernels here)
