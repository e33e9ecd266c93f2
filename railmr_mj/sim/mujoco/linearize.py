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
from railmr_mj.model.vehicle import Vehicle
from railmr_mj.sim.mujoco.builder import BEAM_SEGMENTS, spec_from_vehicle
from railmr_mj.sim.mujoco.model import Layout, load_model, wheelset_qpos

__all__ = ["mujoco_matrices", "mujoco_modes", "generalized_force", "free_matrices",
           "free_frequencies"]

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
    """Modes of the MuJoCo-recovered matrices, in the structure of :func:`analytic.modes`.

    With a flexible car body the matrices are over every free DOF (:func:`free_matrices`):
    the nine of docs/model.md §1.1 first, then the chain's hinges. A mode whose strain energy
    lies mostly in the hinges' springs is "car bending k", k counting such modes by frequency
    (the chain has N − 1 of them, the first few the beam's, docs/model.md §9); kinetic energy
    would not tell, since the middle segment's joints carry the rigid coordinates.
    """
    if params.flexible_car_body.modes:
        return _chain_modes(params, config)
    mat = mujoco_matrices(params, config, wheelset_input)
    return analytic.modes(analytic.state_space(mat), mat)


def _chain_modes(params: Params, config: str) -> dict:
    """:func:`mujoco_modes` of a flexible car body (the rail input does not enter the modes)."""
    model, lay = load_model(params, config=config)
    wheelsets = [model.joint(int(model.dof_jntid[d])).name for d in lay.wheelset_dof]
    M, C, K = free_matrices(model, tuple(wheelsets))
    held = set(int(d) for d in lay.wheelset_dof)
    dofs = [d for d in range(model.nv) if d not in held]
    rigid = [dofs.index(int(d)) for d in lay.vehicle_dof]
    order = rigid + [i for i in range(len(dofs)) if i not in rigid]
    ix = np.ix_(order, order)
    n = len(order)
    mat = analytic.Matrices(M[ix], C[ix], K[ix], np.zeros((n, 0)), np.zeros((n, 0)), config, "paper")
    ss = analytic.state_space(mat)
    result = analytic.modes(ss, mat)
    joints = [int(model.dof_jntid[dofs[i]]) for i in order]
    names = list(analytic.COORDINATES) + [model.joint(j).name for j in joints[len(rigid):]]
    hinge_k = np.array([0.0] * len(rigid) + [float(model.jnt_stiffness[j]) for j in joints[len(rigid):]])
    lam, vec = np.linalg.eig(ss.A)

    def strain_share(mode: dict) -> float:
        """Share of the hinges' springs in the strain energy of the mode's eigenvector(s)."""
        if mode["kind"] == "oscillatory":
            picks = [int(np.argmin(np.abs(np.abs(lam) / (2 * np.pi) - mode["frequency_hz"])))]
        else:
            picks = [int(np.argmin(np.abs(-lam.real - r) + np.abs(lam.imag)))
                     for r in mode["decay_rates"]]
        v = vec[:n, picks[-1]]
        total = float(np.real(np.conj(v) @ mat.K @ v))
        return float(hinge_k @ np.abs(v) ** 2) / total if total > 0 else 0.0

    bending = 0
    for mode in result["modes"]:
        mode["energy_share"] = dict(zip(names, mode["energy_share"].values()))
        if strain_share(mode) > 0.5:
            bending += 1
            mode["dominant"] = f"car bending {bending}"
    return result


def free_matrices(model: mujoco.MjModel, driven_joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K over every DOF of ``model`` but the joints ``driven_joints`` (held at rest), in
    MuJoCo's DOF order, about qpos0 at rest: ``mj_fullM`` and central differences of
    ``qfrc_smooth``. For a model whose DOFs are not the paper's nine (a bending car body's
    chain, docs/model.md §9); every joint must be a slide or a hinge (one qpos per DOF)."""
    driven = {int(model.jnt_dofadr[model.joint(n).id]) for n in driven_joints}
    dofs = np.array([d for d in range(model.nv) if d not in driven], dtype=int)
    qadr = np.array([model.jnt_qposadr[model.dof_jntid[d]] for d in dofs], dtype=int)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)

    def force(index: np.ndarray, i: int, h: float) -> np.ndarray:
        mujoco.mj_resetData(model, data)
        target = data.qpos if index is qadr else data.qvel
        target[index[i]] += h
        mujoco.mj_forward(model, data)
        return data.qfrc_smooth[dofs].copy()

    n = len(dofs)
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        K[:, i] = -(force(qadr, i, STEP_Q) - force(qadr, i, -STEP_Q)) / (2 * STEP_Q)
        C[:, i] = -(force(dofs, i, STEP_QD) - force(dofs, i, -STEP_QD)) / (2 * STEP_QD)
    return full[np.ix_(dofs, dofs)].copy(), C, K


def free_frequencies(vehicle: Vehicle, beam_segments: int = BEAM_SEGMENTS) -> np.ndarray:
    """Undamped natural frequencies (Hz, ascending) of the MuJoCo model of ``vehicle`` (gravity
    off, wheelsets held): √eig(K, M)/2π of :func:`free_matrices`, K symmetrised (it is
    symmetric to the differences' rounding)."""
    model = spec_from_vehicle(vehicle, gravity=False, beam_segments=beam_segments).compile()
    M, _C, K = free_matrices(model, tuple(d.joint for d in vehicle.driven_dofs))
    lam = np.linalg.eigvals(np.linalg.solve(M, 0.5 * (K + K.T))).real
    return np.sort(np.sqrt(np.clip(lam, 0.0, None))) / (2.0 * np.pi)
