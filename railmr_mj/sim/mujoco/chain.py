"""A flexible car body's MuJoCo chain before a run: its stability at the run's step, and the
static equilibrium over every free DOF (docs/model.md §9).

The chain's hinge dampers are stiffness-proportional, so its highest mode is stiff (ζ·ω_top/ω_1
grows like N²): a step that keeps the rigid vehicle stable can make RK4 blow up the chain. A run
checks that up front (:func:`check_rk4_stable`) and refuses in one line, naming the largest
stable step, rather than diverging mid-run. The linearisation is MuJoCo's own
(:func:`railmr_mj.sim.mujoco.linearize.free_matrices`), about the design geometry.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from railmr_mj.model.params import Params, ParamsError
from railmr_mj.sim.mujoco.linearize import free_matrices
from railmr_mj.sim.mujoco.model import WHEELSET_JOINTS, Layout, wheelset_qpos

__all__ = ["FreeModel", "free_model", "rk4_growth", "largest_stable_dt", "check_rk4_stable",
           "static_equilibrium", "STABILITY_TOLERANCE"]

# RK4's amplification of an undamped mode is 1 − y⁶/72 + … < 1 for small y = ω·dt; the finite
# differences leave eigenvalues' real parts of ~1e-9·|λ|, so "stable" allows that much.
STABILITY_TOLERANCE = 1e-6


class FreeModel(NamedTuple):
    """M, C, K over every DOF but the wheelsets' (MuJoCo's DOF order), and those DOFs."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    dofs: np.ndarray  # qvel addresses (int)
    qpos: np.ndarray  # their qpos addresses (int; one per DOF: slides and hinges)


def free_model(model: mujoco.MjModel) -> FreeModel:
    """:func:`free_matrices` of ``model`` with its wheelsets held, and the DOFs it covers."""
    M, C, K = free_matrices(model, WHEELSET_JOINTS)
    held = {int(model.jnt_dofadr[model.joint(n).id]) for n in WHEELSET_JOINTS}
    dofs = np.array([d for d in range(model.nv) if d not in held], dtype=int)
    qpos = np.array([model.jnt_qposadr[model.dof_jntid[d]] for d in dofs], dtype=int)
    return FreeModel(M, C, K, dofs, qpos)


def _eigenvalues(fm: FreeModel) -> np.ndarray:
    n = len(fm.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(fm.M, fm.K), -np.linalg.solve(fm.M, fm.C)]])
    return np.linalg.eigvals(A)


def rk4_growth(eigenvalues: np.ndarray, dt: float) -> float:
    """max |R(λ·dt)| over the eigenvalues (1/s) with R(z) = 1 + z + z²/2 + z³/6 + z⁴/24, the
    classical RK4's amplification per step dt (s): > 1 means a mode grows."""
    z = np.asarray(eigenvalues) * dt
    return float(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max())


def largest_stable_dt(eigenvalues: np.ndarray, dt: float) -> float:
    """The largest step ≤ dt (s) at which RK4 keeps every mode from growing (bisection; RK4's
    stability region is star-shaped about 0 along each eigenvalue's ray, so it is one interval)."""
    lo, hi = 0.0, dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if rk4_growth(eigenvalues, mid) <= 1 + STABILITY_TOLERANCE:
            lo = mid
        else:
            hi = mid
    return lo


def check_rk4_stable(fm: FreeModel, dt: float, params: Params) -> None:
    """Refuse (ParamsError, one line, exit 2) a step ``dt`` (s) at which RK4 makes a mode of the
    chain grow, with the largest step that would not and the other ways out."""
    lam = _eigenvalues(fm)
    growth = rk4_growth(lam, dt)
    if growth <= 1 + STABILITY_TOLERANCE:
        return
    z = np.asarray(lam) * dt
    worst = lam[int(np.argmax(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)))]
    f = params.flexible_car_body
    limit = _round_down(largest_stable_dt(lam, dt))
    raise ParamsError(
        f"[flexible_car_body] the MuJoCo chain is unstable under RK4 at dt = {dt:g} s (its mode at "
        f"|λ|/2π = {abs(worst) / (2 * np.pi):.4g} Hz grows ×{growth:.4g} per step): use --dt "
        f"{limit:g} or smaller, a smaller damping_ratio (now {f.damping_ratio:g}), a smaller EI "
        f"(now {f.EI:g} N·m²), or the analytic engine")


def _round_down(dt: float) -> float:
    """dt (s) rounded down to two significant digits (the advice must itself be stable)."""
    scale = 10.0 ** (np.floor(np.log10(dt)) - 1)
    return float(np.floor(dt / scale) * scale)


def static_equilibrium(model: mujoco.MjModel, lay: Layout, fm: FreeModel, params: Params,
                       wheelset_input: str, w1: np.ndarray) -> np.ndarray:
    """The free DOFs' positions at rest on rail heights w1 (8,), as ``data.qpos[fm.qpos]``:
    K·Δq = f with f MuJoCo's generalised force at the design geometry on those rails (gravity
    off; the linear model's equilibrium, as the rigid run's ``static_equilibrium``)."""
    data = mujoco.MjData(model)
    qpos, qvel = wheelset_qpos(np.asarray(w1, dtype=float), np.zeros(8), params, wheelset_input)
    data.qpos[lay.wheelset_qpos] = qpos
    data.qvel[lay.wheelset_dof] = qvel
    mujoco.mj_forward(model, data)
    return np.linalg.solve(fm.K, data.qfrc_smooth[fm.dofs])
