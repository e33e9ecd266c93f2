"""The lateral laws of the full vehicle: semiactive and ideal devices in the secondary lateral
(and yaw) positions (docs/lateral.md, "Semiactive lateral suspension").

Each lateral device i acts on a line with elongation δ_i = J_i·q (m); its force U_i (N) loads the
coordinates with J_iᵀ·U_i, so the power it delivers is U_i·δ̇_i and a dissipative device has
U_i·δ̇_i ≤ 0. J_i splits into the car body's columns and the bogie's, δ̇_i = v_i + w_i with
v_i = J_i,car·q̇ (the car end's velocity along the line) and w_i = J_i,bogie·q̇; U_i·v_i is the
power into the car body, U_i·w_i the power into the bogie. The laws, as desired forces f_d (N):

* **lateral skyhook** (``lateral-skyhook`` on–off, ``lateral-skyhook-continuous``):
  f_d,i = −c_sky·v_i, a damper to the sky on the car body's velocity at each device (at each
  bogie for the lateral devices, along the yaw-damper lines for the yaw devices);
* **lateral groundhook** (``lateral-groundhook``): f_d,i = −c_ground·w_i, on the bogie's;
* **modal skyhook** (``lateral-modal-skyhook``): the car-body forces F = −[c_sway·ẏ_c,
  c_yaw·ψ̇_c] (N, N·m) shared among the devices by the least-norm f_d with G·f_d = F,
  G = J[:, (y_c, ψ_c)]ᵀ (2 × m); continuous;
* **clipped optimal** (``lateral-clipped-optimal``): the ideal bounds' LQR force f_d = −K·x̂ on
  a steady-state Kalman estimate x̂ of the full model's state from the measured accelerations
  (the track's rail positions and rates as white process noise, :func:`estimator`), followed by
  Dyke's rule: Vmax where (f_d − f)·f > 0, f the measured device force, else 0 V;
* **ideal bounds** (``lateral-ideal-active``, ``lateral-ideal-semiactive``): f_d = −K·x, the LQR
  of the full linear model on the true state x minimising E[|a_y|² + r·|U|²] (a_y the lateral
  accelerations at the car centre and the passenger points, r = ``force_weight``), applied by an
  ideal actuator or clipped to dissipative (the ``ideal-force`` and ``ideal-semiactive`` kernels).

The realizable laws see what a vehicle measures: the accelerations of the car body's and the
bogies' coordinates (m/s², rad/s²), integrated band-limited into velocities
(:func:`controllers.velocity_estimate.integrate`, the vertical laws' filter), and turn f_d into MR
voltages by the vertical laws' rule (:func:`controllers.velocity_kernel.voltages`: Vmax, or the
voltage whose c1a + c1b·v gives |f_d|, where f_d·δ̇ < 0; else 0 V).

Each law object here holds a typed spec and state and has one step, the compiled
:func:`controllers.lateral_kernel.lateral_step`; the engine runs that step at the control rate
inside its compiled loop (``railmr_mj/sim/engines/analytic_lateral.py``), not in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, NamedTuple

import numpy as np
import scipy.linalg

from .lateral_kernel import (
    CLIPPED,
    FIXED_VOLTAGE,
    GROUNDHOOK,
    IDEAL,
    MODAL,
    SKYHOOK,
    VELOCITY,
    LateralSpec,
    LateralState,
    LateralVelocitySpec,
    call_lateral,
    lateral_spec,
    lateral_state,
    reset_state,
)
from .velocity_estimate import integrator_spec
from .velocity_kernel import VoltageLaw

__all__ = ["LateralLawEntry", "LATERAL_LAWS", "FIXED", "LateralKinematics", "LateralLaw",
           "LateralVelocityLaw", "LateralIdealLaw", "LateralFixedLaw", "LateralClippedOptimal",
           "warm", "lqr_gain", "estimator", "CITATION_LQR"]

CITATION_SKY = ("Karnopp, Crosby & Harwood (1974), J. Eng. Ind. 96(2), 619–626, on the car body's "
                "lateral motion as in Stribersky, Kienberger, Wagner & Müller (1998), Design and "
                "evaluation of a semi-active damping system for rail vehicles, Veh. Syst. Dyn. 29(S1)")
CITATION_GROUND = ("Valášek, Novák, Šika & Vaculín (1997), Veh. Syst. Dyn. 27(S1), 289–303, on the "
                   "bogies' lateral motion")
CITATION_MODAL = ("modal skyhook on car-body sway and yaw (Savaresi et al. (2010), §5; Orvnäs, "
                  "Stichel & Persson (2011), Active lateral secondary suspension with H∞ control "
                  "to improve ride comfort: simulations on a full-scale model, Veh. Syst. Dyn. 49(9))")
CITATION_CLIPPED = ("Dyke, Spencer, Sain & Carlson (1996), Modeling and control of magnetorheological "
                    "dampers for seismic response reduction, Smart Mater. Struct. 5, 565–575; the "
                    "LQR of the ideal bounds on a steady-state Kalman estimate of the full model")
CITATION_LQR = ("railmr; LQR on the true state of the full linear model (Anderson & Moore §3.4), "
                "the ideal semiactive device of Karnopp et al. (1974)")

# The fixed lateral commands: 0 V, Vmax.
FIXED = {"passive-off": 0.0, "passive-on": 1.0}
_FORCES = {"skyhook": SKYHOOK, "groundhook": GROUNDHOOK, "modal": MODAL}  # the velocity laws' f_d


@dataclass(frozen=True)
class LateralLawEntry:
    """A lateral mode: registered in ``controllers.registry.MODES`` under ``name`` (its vertical
    part the passive viscous dampers).

    Attributes
    ----------
    name, description, label, citation : str
    style : Mapping
        Matplotlib line style, the mode's own colour.
    marker : str
        The mode's own marker.
    kind : {"fixed", "skyhook", "groundhook", "modal", "ideal", "lqg"}
    continuous : bool
        Continuous voltage law (else on–off).
    fixed : str
        For ``kind`` fixed: ``passive-off`` or ``passive-on``.
    device : {"spencer-mr", "ideal-force", "ideal-semiactive"}
        What sits in the lateral positions.
    reference : bool
        A bound (true state, ideal device).
    """

    name: str
    description: str
    label: str
    citation: str
    style: Mapping = field(default_factory=dict)
    marker: str = ""
    kind: str = "skyhook"
    continuous: bool = False
    fixed: str = ""
    device: str = "spencer-mr"
    reference: bool = False


LATERAL_LAWS: dict[str, LateralLawEntry] = {e.name: e for e in (
    LateralLawEntry("lateral-passive-off", "full model: lateral MR dampers at 0 V (vertical: "
                    "viscous)", "Lateral Passive Off", "railmr", dict(color="lightsteelblue", lw=1.0),
                    "1", kind="fixed", fixed="passive-off"),
    LateralLawEntry("lateral-passive-on", "full model: lateral MR dampers at the maximum voltage "
                    "(vertical: viscous)", "Lateral Passive On", "railmr",
                    dict(color="sandybrown", lw=1.0), "2", kind="fixed", fixed="passive-on"),
    LateralLawEntry("lateral-skyhook", "full model: two-state skyhook per lateral device on the "
                    "car-body lateral velocity at it", "Lateral skyhook (on-off)", CITATION_SKY,
                    dict(color="crimson", lw=1.0), "3", kind="skyhook"),
    LateralLawEntry("lateral-skyhook-continuous", "full model: continuous lateral skyhook per "
                    "device, force clipped to the damper's range", "Lateral skyhook (continuous)",
                    CITATION_SKY, dict(color="darkslateblue", lw=1.0, ls="--"), "4", kind="skyhook",
                    continuous=True),
    LateralLawEntry("lateral-groundhook", "full model: two-state groundhook per lateral device on "
                    "the bogie's lateral velocity", "Lateral groundhook", CITATION_GROUND,
                    dict(color="darkkhaki", lw=1.0), "+", kind="groundhook"),
    LateralLawEntry("lateral-modal-skyhook", "full model: skyhook on car-body sway and yaw, shared "
                    "among the lateral devices", "Lateral modal skyhook", CITATION_MODAL,
                    dict(color="orchid", lw=1.0), "$m$", kind="modal", continuous=True),
    LateralLawEntry("lateral-clipped-optimal", "full model: lateral LQR force on a Kalman estimate "
                    "from the measured accelerations, Vmax·H((f_d − f)·f)", "Lateral clipped optimal",
                    CITATION_CLIPPED, dict(color="seagreen", lw=1.0, ls="-."), "$c$", kind="lqg"),
    LateralLawEntry("lateral-ideal-active", "full model: lateral LQR on the true state, ideal "
                    "force devices (bound)", "Lateral ideal active (bound)", CITATION_LQR,
                    dict(color="silver", lw=1.0, ls=":"), "|", kind="ideal", device="ideal-force",
                    reference=True),
    LateralLawEntry("lateral-ideal-semiactive", "full model: lateral LQR on the true state, ideal "
                    "semiactive devices (bound)", "Lateral ideal semiactive (bound)", CITATION_LQR,
                    dict(color="deeppink", lw=1.0, ls="-."), "_", kind="ideal",
                    device="ideal-semiactive", reference=True),
)}


class LateralKinematics(NamedTuple):
    """The lateral devices on the measured coordinates (the car body's and bogies' s
    coordinates, velocities r (s,) m/s, rad/s).

    Attributes
    ----------
    car, bogie : np.ndarray
        (m, s): v = car·r, w = bogie·r (m/s), δ̇ = v + w.
    modal : np.ndarray
        (m, 2) pseudo-inverse of G = J[:, (y_c, ψ_c)]ᵀ: the least-norm device forces per unit
        car-body force (N/N) and moment (N/(N·m)).
    sway, yaw : int
        Indices of ẏ_c and ψ̇_c in r.
    """

    car: np.ndarray
    bogie: np.ndarray
    modal: np.ndarray
    sway: int
    yaw: int


class LateralLaw:
    """A lateral law as a Python object: its :class:`~controllers.lateral_kernel.LateralSpec`
    ``spec`` and :class:`~controllers.lateral_kernel.LateralState` ``state``, stepped by the one
    compiled step (:func:`controllers.lateral_kernel.lateral_step`, through ``call_lateral``).
    The engine runs the same spec and state inside its compiled loop (:meth:`control_law`), so
    the state after a run is the law's own."""

    def __init__(self, spec: LateralSpec, m: int) -> None:
        self.spec = spec
        self.state = lateral_state(spec, m)

    @property
    def fd(self) -> np.ndarray:
        """The desired forces (N, (m,)) of the last step."""
        return self.state.fd

    def reset(self) -> None:
        reset_state(self.spec, self.state)

    def control_law(self) -> tuple[LateralSpec, LateralState]:
        """(spec, state) for the engine's compiled loop."""
        return self.spec, self.state

    def _step(self, y: np.ndarray, u: np.ndarray, f: np.ndarray, x: np.ndarray) -> np.ndarray:
        return call_lateral(self.spec, self.state, _f64(y), _f64(u), _f64(f), _f64(x))


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


_NONE = np.zeros(0)


class LateralVelocityLaw(LateralLaw):
    """A realizable lateral law (module docstring): band-limited velocity estimate from the
    measured accelerations, desired forces, MR voltages.

    Parameters
    ----------
    entry : LateralLawEntry
        Its kind and voltage rule.
    kin : LateralKinematics
    gains : object
        ``c_sky``, ``c_ground``, ``c_sway``, ``c_yaw`` (N·s/m, N·m·s/rad), ``velocity_corner``
        (Hz), ``rate_floor`` (m/s): the ``[lateral_devices]`` table.
    vmax, c1a, c1b : float
        The lateral damper set's Vmax (V) and low-rate damping c1a (N·s/m), c1b (N·s/(m·V)).
    dt : float
        Control step (s).
    """

    def __init__(self, entry: LateralLawEntry, kin: LateralKinematics, gains, vmax: float,
                 c1a: float, c1b: float, dt: float) -> None:
        if entry.kind not in _FORCES:
            raise ValueError(f"{entry.name!r} is no velocity law")
        self.entry, self.kin, self.gains, self.dt = entry, kin, gains, float(dt)
        voltage = VoltageLaw(bool(entry.continuous), float(gains.rate_floor), float(vmax),
                             float(c1a), float(c1b))
        velocity = LateralVelocitySpec(
            integrator_spec(gains.velocity_corner, self.dt), _FORCES[entry.kind], kin.car,
            kin.bogie, kin.car + kin.bogie, kin.modal, int(kin.sway), int(kin.yaw),
            float(gains.c_sky), float(gains.c_ground), float(gains.c_sway), float(gains.c_yaw),
            voltage)
        m = kin.car.shape[0]
        super().__init__(lateral_spec(VELOCITY, m, velocity=velocity), m)

    def step(self, accelerations: np.ndarray) -> np.ndarray:
        """Voltages (V, (m,)) from the measured accelerations (s,) of one control step."""
        return self._step(accelerations, _NONE, _NONE, _NONE)


class LateralIdealLaw(LateralLaw):
    """A bound: f_d = −K·x on the true state x (N, (m,)); the device is ideal."""

    def __init__(self, gain: np.ndarray) -> None:
        gain = np.ascontiguousarray(gain, dtype=float)
        super().__init__(lateral_spec(IDEAL, gain.shape[0], gain=gain), gain.shape[0])

    def step(self, state: np.ndarray) -> np.ndarray:
        return self._step(_NONE, _NONE, _NONE, state)


class LateralFixedLaw(LateralLaw):
    """A fixed command ``voltage`` (V) on ``m`` devices (``lateral-passive-off``/``-on``)."""

    def __init__(self, voltage: float, m: int) -> None:
        super().__init__(lateral_spec(FIXED_VOLTAGE, m, fixed=voltage), m)

    def step(self) -> np.ndarray:
        return self._step(_NONE, _NONE, _NONE, _NONE)


def warm() -> None:
    """Compile a law object's Python step (``call_lateral``) into numba's cache, for ``railmr
    compile``: every law has the one spec type, so one step compiles it for all (the engine's
    loop is compiled by a full run)."""
    LateralIdealLaw(np.zeros((1, 1))).step(np.zeros(1))


def lqr_gain(A: np.ndarray, B: np.ndarray, Cz: np.ndarray, Dz: np.ndarray, r: float) -> np.ndarray:
    """K (m × N) of u = −K·x minimising ∫ (|z|² + r·|u|²) dt, z = Cz·x + Dz·u, for ẋ = A x + B u.

    Q̄ = CzᵀCz, N = CzᵀDz, R̄ = DzᵀDz + r·I; P of the continuous Riccati equation with the cross
    term; K = R̄⁻¹(BᵀP + Nᵀ). Raises ValueError when the design fails (A unstable and not
    stabilisable: above the critical speed)."""
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"force weight must be > 0, got {r!r}")
    q = Cz.T @ Cz
    n = Cz.T @ Dz
    rr = Dz.T @ Dz + r * np.eye(B.shape[1])
    try:
        p = scipy.linalg.solve_continuous_are(A, B, q, rr, s=n)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"the lateral LQR design failed ({exc})") from None
    return np.linalg.solve(rr, B.T @ p + n.T)


class LateralClippedOptimal(LateralLaw):
    """Clipped-optimal law on a Kalman estimate (module docstring).

    Parameters
    ----------
    gain : np.ndarray
        K (m × N) of the LQR.
    est : tuple
        (Φe, Γe) of the discrete estimator x̂⁺ = Φe·x̂ + Γe·[u; y] (:func:`estimator`).
    vmax : float
        V.
    """

    def __init__(self, gain: np.ndarray, est: tuple[np.ndarray, np.ndarray], vmax: float) -> None:
        gain = np.ascontiguousarray(gain, dtype=float)
        phi, gamma = (np.ascontiguousarray(a) for a in est)
        super().__init__(lateral_spec(CLIPPED, gain.shape[0], gain=gain, phi=phi, gamma=gamma,
                                      vmax=vmax), gain.shape[0])

    def step(self, accelerations: np.ndarray, inputs: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Voltages (V, (m,)) from the measured accelerations (s,), the plant's inputs u (N, the
        vertical and lateral forces, all measured) and the lateral device forces f (N, (m,))."""
        return self._step(accelerations, inputs, forces, _NONE)


def _dare(a: np.ndarray, g: np.ndarray, h: np.ndarray, max_iter: int = 100) -> np.ndarray:
    """X of X = aᵀXa − aᵀXb(r + bᵀXb)⁻¹bᵀXa + h with g = b r⁻¹ bᵀ, by the structure-preserving
    doubling algorithm (Chu, Fan & Lin 2005): quadratic convergence, no Schur reordering (which
    failed on this model's widely spread eigenvalues with single-threaded BLAS)."""
    n = a.shape[0]
    eye = np.eye(n)
    for _ in range(max_iter):
        w = np.linalg.solve(eye + g @ h, np.hstack([a, g]))
        wa, wg = w[:, :n], w[:, n:]
        h_next = h + a.T @ h @ wa
        g, a = g + a @ wg @ a.T, a @ wa
        if not np.all(np.isfinite(h_next)):
            break
        if np.linalg.norm(h_next - h) <= 1e-13 * np.linalg.norm(h_next):
            return 0.5 * (h_next + h_next.T)
        h = h_next
    raise ValueError("the lateral Kalman design failed (the Riccati iteration did not converge)")


def estimator(A: np.ndarray, B: np.ndarray, G: np.ndarray, Cm: np.ndarray, Dm: np.ndarray,
              noise: float, sensor: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The steady-state Kalman predictor of ẋ = A x + B u + G ξ, y = Cm x + Dm u + ε sampled at
    ``dt`` (s), with white ξ (intensity ``noise``·I, the rail inputs' units squared per Hz) and ε
    (``sensor``·I, (m/s²)²/Hz): Φ, Γ the ZOH discretisation, Qd = noise·G·Gᵀ·dt, Rd = sensor/dt,
    P of the filter's Riccati equation (:func:`_dare` on the dual), L = Φ·P·Cmᵀ(Cm·P·Cmᵀ + Rd)⁻¹.
    Returns (Φe, Γe) with x̂⁺ = Φe·x̂ + Γe·[u; y]: Φe = Φ − L·Cm, Γe = [Γ − L·Dm, L]. Raises
    ValueError when the design fails."""
    n, k = A.shape[0], B.shape[1]
    big = np.zeros((n + k, n + k))
    big[:n, :n], big[:n, n:] = A, B
    e = scipy.linalg.expm(big * dt)
    phi, gam = e[:n, :n], e[:n, n:]
    rd = sensor / dt
    p = _dare(phi.T, Cm.T @ Cm / rd, noise * dt * (G @ G.T))
    gain = phi @ p @ Cm.T @ np.linalg.inv(Cm @ p @ Cm.T + rd * np.eye(Cm.shape[0]))
    return phi - gain @ Cm, np.hstack([gam - gain @ Dm, gain])
