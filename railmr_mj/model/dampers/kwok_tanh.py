"""Hyperbolic-tangent MR damper of Kwok et al. (2006) (docs/model.md §3.10).

    F = c(u)·ẋ + k(u)·x + α(u)·z + f0,   z = tanh(β·ẋ + δ·S(x)),   S(x) = tanh(x/x_eps)   (N)
    c = c_a + c_b·u,  k = k_a + k_b·u,  α = alpha_a + alpha_b·u

Kwok, Ha, Nguyen, Li & Samali (2006), "A novel hysteretic model for magnetorheological fluid
dampers and parameter identification using particle swarm optimization", Sens. Actuators A 132,
441–451: F = c·ẋ + k·x + α·z + f0 with z = tanh(β·ẋ + δ·sgn(x)) — c the viscous coefficient, k
the stiffness, α the scale of the hysteretic force, β the slope of the tanh in velocity, δ its
shift between the two halves of the stroke, f0 the force offset. This form is **not verified
against the paper's text**: neither the paper nor a restatement showing its equations could be
read here (searched 2026-12-21, docs/model.md §3.10), so it stands as recalled. What is checked
instead is the sign convention: with δ > 0 the hysteretic term at a given ẋ > 0 is lower
while x < 0 (the accelerating half of a stroke from −A) than while x > 0, as the Bouc–Wen term
α·z of the paper damper is (§3.10). Their c, k, α depend on the coil current; here they are
linear in the drive u (V or A, ``drive.py``), in the style of Spencer's Table 1; β and δ are
constants. sgn(x) is smoothed as tanh(x/x_eps) (x_eps ≪ the stroke) so that the force is
Lipschitz in x; x_eps → 0 is the published form. x (m) is the deflection from the static
equilibrium, ẋ (m/s) its rate. No internal state; the drive filter is exact, so the scheme is
exact.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from railmr_mj.model.dampers.drive import HEADER, filter_drive

__all__ = ["KIND", "tanh_force", "advance", "force", "replay"]

KIND = 5  # compiled device kind (``sim/devices.py``)


def tanh_force(x: np.ndarray, xdot: np.ndarray, u: np.ndarray, c_a: float, c_b: float,
               k_a: float, k_b: float, alpha_a: float, alpha_b: float, beta: float, delta: float,
               x_eps: float, f0: float) -> np.ndarray:
    """The force (N) at deflection ``x`` (m), rate ``xdot`` (m/s) and drive ``u`` (V or A): the
    formula of the module docstring (NumPy), the reference of the compiled kernel."""
    x, xdot, u = (np.asarray(a, dtype=float) for a in (x, xdot, u))
    return ((c_a + c_b * u) * xdot + (k_a + k_b * u) * x
            + (alpha_a + alpha_b * u) * np.tanh(beta * xdot + delta * np.tanh(x / x_eps)) + f0)


@njit(cache=True)
def advance(st, pk, x0, xd0, x1, xd1, v, dt, nsub):
    """The state (3, N) over one step: only the drive u (row 2) evolves (exactly)."""
    filter_drive(st[2], pk, v, dt)


@njit(cache=True)
def force(st, pk, x, xd, out):
    """The force each damper resists with (N, into ``out``), offset f0 included."""
    o = HEADER
    c_a, c_b, k_a, k_b, aa, ab = pk[o], pk[o + 1], pk[o + 2], pk[o + 3], pk[o + 4], pk[o + 5]
    beta, delta, x_eps, f0 = pk[o + 6], pk[o + 7], pk[o + 8], pk[o + 9]
    for j in range(out.shape[0]):
        u = st[2, j]
        z = math.tanh(beta * xd[j] + delta * math.tanh(x[j] / x_eps))
        out[j] = (c_a + c_b * u) * xd[j] + (k_a + k_b * u) * x[j] + (aa + ab * u) * z + f0


@njit(cache=True)
def replay(st, pk, x, xd, v, dt, nsub):
    """Forces (N, (T, N)) along a motion x, ẋ ((T, N), m and m/s) under the held command v (V):
    ``force`` at each sample, then ``advance`` to the next; the state ends at the last sample."""
    T = x.shape[0]
    F = np.empty((T, x.shape[1]))
    for k in range(T):
        force(st, pk, x[k], xd[k], F[k])
        if k + 1 < T:
            advance(st, pk, x[k], xd[k], x[k + 1], xd[k + 1], v, dt, nsub)
    return F
