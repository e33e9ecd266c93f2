"""M, C, K, Fu, Fw recovered from MuJoCo itself, about the design equilibrium.

Nothing here reads the analytic model's element list: the matrices come from the compiled
multibody (spatial tendons between attachment sites):

- M = ``mj_fullM`` restricted to the 9 vehicle DOFs;
- K = −∂f/∂q and C = −∂f/∂q̇ by central differences of the generalised force
  f = ``qfrc_smooth`` = qfrc_passive (tendon springs and dampers) + qfrc_actuator
  − qfrc_bias after ``mj_forward``, over the vehicle DOFs;
- Fu = ∂f/∂ctrl (the four MR motors);
- Fw = ∂f/∂[w1; ẇ1], perturbing the rail heights through
  :func:`railmr_mj.sim.mujoco.model.wheelset_qpos` (so the wheelset reading is MuJoCo's too).

:func:`mujoco_modes` then builds the state space with :func:`railmr_mj.model.analytic.state_space`
and returns :func:`railmr_mj.model.analytic.modes` of it: the same structure as the analytic engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from railmr_mj.model import analytic
from railmr_mj.model.params import Params
from railmr_mj.sim.mujoco.model import Layout, load_model, wheelset_qpos

__all__ = ["mujoco_matrices", "mujoco_modes", "generalized_force"]

# Central-difference steps: the forces are smooth in q with geometric curvature on length
# scales ≳ 0.2 m (site spacings, lever arms), so the truncation error is ~(h/0.2 m)² and the
# round-off on positions of ~10 m is ~1e-15 m / h: h = 1e-6 keeps both near 1e-9 relative.
STEP_Q = 1e-6  # m or rad
STEP_QD = 1e-3  # m/s or rad/s (forces are exactly linear in velocity at rest)
STEP_U = 1.0  # N (exactly linear)
STEP_W = 1e-6  # m (rail height); rail rate uses STEP_QD


def generalized_force(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    layout: Layout,
) -> np.ndarray:
    """Generalised force on the 9 vehicle DOFs (the order of docs/model.md §1.1) at data's state: mj_forward."""
    mujoco.mj_forward(model, data)
    return data.qfrc_smooth[layout.vehicle_dof].copy()


def mujoco_matrices(
    params: Params,
    config: str = "passive",
    wheelset_input: str = "paper",
    gravity: bool = False,
) -> analytic.Matrices:
    """Linearise the MuJoCo vehicle about its design geometry.

    Parameters
    ----------
    params : Params
    config : {"passive", "mr"}
    wheelset_input : {"paper", "rigid"}
        Rail-to-wheelset mapping used for Fw.
    gravity : bool
        Linearise the gravity-on model (preloaded springs) instead; the paper's linear model
        is the gravity-off one (default).

    Returns
    -------
    railmr_mj.model.analytic.Matrices
        M, C, K (9×9), Fu (9×4), Fw (9×16), as MuJoCo computes them (not symmetrised).
    """
    model, lay = load_model(params, config=config, gravity=gravity, wheelset_input=wheelset_input)
    lin = _Linearizer(model, mujoco.MjData(model), lay, params, wheelset_input)
    K = -lin.central(lin.set_q, 9, STEP_Q)
    C = -lin.central(lin.set_qd, 9, STEP_QD)
    Fu = lin.central(lin.set_u, 4, STEP_U)
    Fw = np.hstack([
        lin.central(lin.set_w, 8, STEP_W),  # ∂f/∂w1
        lin.central(lambda i, dx: lin.set_w(8 + i, dx), 8, STEP_QD),  # ∂f/∂ẇ1
    ])
    return analytic.Matrices(lin.mass(), C, K, Fu, Fw, config, wheelset_input)


@dataclass
class _Linearizer:
    """Central differences of the generalized force about the rest state (design geometry)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    lay: Layout
    params: Params
    wheelset_input: str

    def mass(self) -> np.ndarray:
        """M of the 9 vehicle DOFs (kg, kg·m²) from MuJoCo's full mass matrix."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self.lay.vehicle_dof, self.lay.vehicle_dof)].copy()

    def central(self, apply, n: int, h: float) -> np.ndarray:
        """Columns ∂f/∂x_i by central differences; apply(i, dx) sets the perturbed state."""
        out = np.zeros((9, n))
        for i in range(n):
            f = []
            for dx in (+h, -h):
                mujoco.mj_resetData(self.model, self.data)
                apply(i, dx)
                f.append(generalized_force(self.model, self.data, self.lay))
            out[:, i] = (f[0] - f[1]) / (2.0 * h)
        return out

    def set_q(self, i: int, dx: float) -> None:
        self.data.qpos[self.lay.vehicle_qpos[i]] += dx

    def set_qd(self, i: int, dx: float) -> None:
        self.data.qvel[self.lay.vehicle_dof[i]] += dx

    def set_u(self, i: int, dx: float) -> None:
        self.data.ctrl[self.lay.actuators[i]] += dx

    def set_w(self, i: int, dx: float) -> None:
        """Rail height (i < 8, m) or rate (i ≥ 8, m/s) of one wheel, through the wheelsets."""
        w1, w1d = np.zeros(8), np.zeros(8)
        if i < 8:
            w1[i] = dx
        else:
            w1d[i - 8] = dx
        qpos, qvel = wheelset_qpos(w1, w1d, self.params, self.wheelset_input)
        self.data.qpos[self.lay.wheelset_qpos] = qpos
        self.data.qvel[self.lay.wheelset_dof] = qvel


def mujoco_modes(params: Params, config: str = "passive", wheelset_input: str = "paper") -> dict:
    """Modes of the MuJoCo-recovered matrices, in the structure of :func:`analytic.modes`."""
    mat = mujoco_matrices(params, config, wheelset_input)
    return analytic.modes(analytic.state_space(mat), mat)
