"""The shared loop contract: a Scenario goes in, a Result comes out, whichever engine runs it.

Both engines step the same blocks in the same order each step k → k+1 (dt):
  1. outputs at t_k: accelerations q̈_k and the damper forces u_k of the present damper state;
  2. the controller, at its own rate, turns (q̈_k + sensor noise, u_k) into command voltages;
  3. the vehicle advances one step with u_k held and the track input moving on;
  4. each MR damper advances across the step with its deflection interpolated between the
     two ends (sub-stepped), and gives u_{k+1}.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.base import Controller
from controllers.passive import ConstantVoltage
from railmr_mj.messages import unknown_name
from railmr_mj.metric_registry import evaluate
from railmr_mj.model.analytic import check_wheelset_input
from railmr_mj.model.params import Params
from railmr_mj.model.track import RailProfile
from railmr_mj.model.track_lateral import LateralProfile
from railmr_mj.model.vehicle_full import LateralParams
from railmr_mj.sim.devices import DEVICES, Device, DeviceError, make_device
from railmr_mj.vocabulary import STATE_NAMES

__all__ = ["SCENARIO_MODES", "MODELS", "Scenario", "Result", "SimulationDiverged", "state_ok", "POSITION_LIMIT",
           "RATE_LIMIT", "MAX_DT"]

SCENARIO_MODES = ("passive", "passive-off", "passive-on", "controlled")
"""Values of ``Scenario.mode`` (how the engine drives the dampers); not the registry of named
controllers, ``controllers.registry.MODES``, that a RunSpec's ``mode`` names."""


MODELS = ("vertical", "full")
"""Values of ``Scenario.model``: the paper's 9-DOF vertical vehicle (docs/model.md §1), or the
full vehicle with lateral dynamics (docs/model.md §11; both engines: each engine's registered
``models``)."""


MAX_DT = 2e-3  # s: the largest step the convergence study covers (1e-3 s: within 1 %)
POSITION_LIMIT = 1.0  # m or rad: far beyond any suspension travel; beyond it the run diverged
RATE_LIMIT = 50.0  # m/s or rad/s: likewise for the rates


def state_ok(q: np.ndarray, qd: np.ndarray) -> bool:
    """True while positions and rates are finite and inside the physical limits."""
    return bool(np.all(np.abs(q) < POSITION_LIMIT) and np.all(np.abs(qd) < RATE_LIMIT))


class SimulationDiverged(RuntimeError):
    """The state left a physical bound (POSITION_LIMIT, RATE_LIMIT) or became non-finite."""

    def __init__(self, t: float, state: np.ndarray, hint: str = "", detail: str = "") -> None:
        """``detail`` replaces the description of the worst state (used when the engine knows
        better, e.g. MuJoCo's own report of the first bad value before it reset the state)."""
        self.t = t
        self.state = state
        if detail:
            super().__init__(f"simulation diverged at t = {t:.6g} s: {detail}"
                             f"{'; ' + hint if hint else ''}")
            return
        n = len(state) // 2  # 9, or 9 + the bending coordinates of a flexible car body
        limits = np.r_[np.full(n, POSITION_LIMIT), np.full(n, RATE_LIMIT)]
        ratio = np.where(np.isfinite(state), np.abs(state) / limits, np.inf)
        worst = int(np.argmax(ratio))
        i = worst % n
        name = (STATE_NAMES[i] if i < 9 else f"car bending coordinate {i - 8}") + (" rate" if worst >= n else "")
        unit = "" if i >= 9 else ("m" if i % 3 == 0 else "rad") + ("/s" if worst >= n else "")
        unit = f" {unit}" if unit else ""  # a bending coordinate's unit is the engine's
        bound = f"limit {limits[worst]:g}{unit}"
        super().__init__(
            f"simulation diverged at t = {t:.6g} s: {name} = {float(state[worst]):.4g}{unit} "
            f"({bound} or non-finite){'; ' + hint if hint else ''}"
        )


@dataclass(frozen=True)
class Scenario:
    """One run: vehicle, track, suspension mode, control, and numerical settings (SI).

    Attributes
    ----------
    mode : {"passive", "passive-off", "passive-on", "controlled"}
        ``passive`` uses the viscous csz and no MR damper; the others have csz = 0 and four MR
        dampers, at 0 V, at the maximum voltage, or driven by ``controller``.
    dt : float
        Engine step (s). ``control_dt`` of the controller must be a whole multiple of it.
    damper_substep : float
        Largest sub-step (s) of the stiff MR damper integration inside one engine step.
    sensor_noise : float
        Standard deviation of white noise added to each measured acceleration (m/s², rad/s²),
        drawn from ``seed``.
    integrator : str
        MuJoCo engine only: "RK4" (default, chosen by the convergence study in the README),
        "Euler", "implicit" or "implicitfast".
    device : str, optional
        The damper device (``railmr_mj.sim.devices``): by default ``viscous`` for ``passive``
        and ``spencer-mr`` otherwise. An ideal device (``ideal-force``, ``ideal-semiactive``)
        takes the controller's desired force, so it needs mode ``controlled``.
    device_options : tuple of (name, value)
        Options of the device (e.g. ``(("c_max", 4e4),)`` N·s/m for ``ideal-semiactive``).
    name : str
        The registered mode the scenario was built from (``controllers.registry``), for
        reports and recordings; empty for a scenario built by hand.
    control_delay : float
        Transport delay (s) between the controller's output and the device: a whole number of
        control steps (rounded); the device holds 0 V / 0 N until the first delayed command.
    compiled_control : bool
        True (default): a controller whose law is compiled (``controllers/law.py``) runs through
        the compiled control step, inside the engine's compiled loop where the port adds
        nothing. False: its ``step`` is called from Python at each control step, like any
        controller's (the same numbers; for tests and debugging).
    model : {"vertical", "full"}
        ``vertical`` (default): the paper's 9-DOF vehicle. ``full``: the full vehicle of
        docs/model.md §11 (23 coordinates, yaw dampers, wheel–rail contacts at the speed
        ``params.vehicle.V``) on ``params`` (its vertical plane) and ``lateral``; both
        engines; a controller measures the vertical plane as on the 9-DOF vehicle.
    lateral : LateralParams, optional
        The full vehicle's lateral parameters (required by, and only taken with, ``full``).
    lateral_profile : LateralProfile, optional
        The track's lateral rail positions (docs/model.md §4.10); None: no lateral input.
    """

    params: Params
    profile: RailProfile
    duration: float
    mode: str = "passive"
    controller: Controller | None = None
    dt: float = 5e-4
    wheelset_input: str = "paper"
    damper_substep: float = 5e-5
    sensor_noise: float = 0.0
    seed: int = 0
    integrator: str = "RK4"
    device: str | None = None
    device_options: tuple[tuple[str, float], ...] = ()
    name: str = ""
    control_delay: float = 0.0
    compiled_control: bool = True
    model: str = "vertical"
    lateral: LateralParams | None = None
    lateral_profile: LateralProfile | None = None

    def __post_init__(self) -> None:
        if self.mode not in SCENARIO_MODES:
            raise ValueError(unknown_name("mode", self.mode, SCENARIO_MODES))
        self._check_model()
        check_wheelset_input(self.wheelset_input)
        for name in ("duration", "dt", "damper_substep"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {value!r}")
        if self.dt > self.duration:
            raise ValueError(f"dt = {self.dt} s exceeds the duration {self.duration} s")
        if self.dt > MAX_DT:
            raise ValueError(f"dt = {self.dt} s is above {MAX_DT} s, beyond the convergence study "
                             f"(README): the answers would be wrong without warning")
        if not (math.isfinite(self.control_delay) and 0 <= self.control_delay <= self.duration):
            raise ValueError(f"control_delay must be between 0 and the duration, got {self.control_delay!r} s")
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ValueError(f"sensor_noise must be >= 0, got {self.sensor_noise!r}")
        if self.mode == "controlled" and self.controller is None:
            raise ValueError("mode 'controlled' needs a controller")
        if self.mode != "controlled" and self.controller is not None:
            raise ValueError(f"mode {self.mode!r} takes no controller (use mode='controlled')")
        self._check_device()

    def _check_model(self) -> None:
        if self.model not in MODELS:
            raise ValueError(unknown_name("model", self.model, MODELS))
        if self.model == "vertical":
            if self.lateral is not None or self.lateral_profile is not None:
                raise ValueError("lateral parameters and a lateral profile go with model 'full'")
            return
        if self.lateral is None:
            raise ValueError("model 'full' needs the lateral parameters (vehicle_full.load_full_params)")
        if self.params.flexible_car_body.modes:
            raise ValueError("model 'full' has a rigid car body here ([flexible_car_body] modes = 0)")

    def _check_device(self) -> None:
        name = self.device_name
        if name not in DEVICES:
            raise DeviceError(unknown_name("device", name, DEVICES))
        if (name == "viscous") != (self.mode == "passive"):
            raise DeviceError("mode 'passive' is the viscous damper and the viscous damper takes "
                              f"no command: device {name!r} with mode {self.mode!r} is not a run")
        if DEVICES[name].reference and self.mode != "controlled":
            raise DeviceError(f"device {name!r} applies a controller's desired force: it needs a "
                              f"controller, not mode {self.mode!r}")

    @property
    def device_name(self) -> str:
        """The damper device of the run (its default follows the mode)."""
        if self.device is not None:
            return self.device
        return "viscous" if self.mode == "passive" else "spencer-mr"

    def make_device(self) -> Device:
        """A fresh device for one run (it holds the dampers' state)."""
        return make_device(self.device_name, self.params, self.dt, self.damper_substep,
                           dict(self.device_options))

    @property
    def config(self) -> str:
        """Matrix configuration: ``passive`` (viscous csz in C) or ``mr`` (csz = 0, the device's
        forces are the input u)."""
        return "passive" if self.device_name == "viscous" else "mr"

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def make_controller(self) -> Controller | None:
        """The controller the mode implies (None for the viscous passive suspension)."""
        vmax = self.params.damper_controller.vmax
        # A fixed voltage needs no fast control loop: long segments keep the engines quick.
        hold = self.dt * max(1, min(self.n_steps, 200))
        if self.mode == "passive":
            return None
        if self.mode == "passive-off":
            return ConstantVoltage(0.0, dt=hold)
        if self.mode == "passive-on":
            return ConstantVoltage(vmax, dt=hold)
        return self.controller

    def control_every(self, controller: Controller) -> int:
        """Engine steps per control step (validated)."""
        ratio = controller.dt / self.dt
        every = int(round(ratio))
        if every < 1 or abs(ratio - every) > 1e-6 * ratio:
            raise ValueError(
                f"controller dt = {controller.dt} s must be a whole multiple of the engine dt = {self.dt} s"
            )
        return every


@dataclass
class Result:
    """Time series of one run (SI). Arrays have one row per engine step, t = 0 … duration.

    q, qd, qdd : (T, 9) coordinates, rates and accelerations in the order of docs/model.md §1.1.
        With a flexible car body (docs/model.md §9) q and qd have 9 + m columns: the nine as
        the bodies' centre sections move (the car body's bending included), then the engine's
        own bending coordinates (analytic: the modal η_k; MuJoCo: the chain's hinge angles,
        rad); qdd stays (T, 9), what the centre accelerometers measure.
    passenger : (T, 4) vertical accelerations at [fr fl rr rl] (m/s², Equation 23), bending
        included.
    deflection, deflection_rate : (T, 4) MR damper / secondary vertical deflections δ (m, m/s).
    force : (T, 4) secondary vertical damper force on the car body, positive up (N): the MR
        dampers', or for ``passive`` the viscous −csz·δ̇.
    force_desired : (T, 4) the controller's desired force (N), NaN where it has none.
    voltage_command, voltage : (T, 4) commanded and filtered damper voltages (V).
    rails : (T, 8) rail heights under the wheels w1 (m).
    floor : (T, 3) or None
        A flexible car body's vertical floor accelerations (m/s²) at EN 12299's positions
        [above the leading bogie, car centre, above the trailing bogie]; None for a rigid car
        body (its outputs stay the paper's). Their comfort indices join ``metrics()``.

    The full vehicle (``Scenario.model`` ``full``, docs/model.md §11) fills the fields below
    (None otherwise, so a vertical run's arrays and files are what they were); its q and qd
    then have 23 columns, the nine above in their order and then the lateral coordinates
    [y_c ψ_c y_t1 ψ_t1 y_t2 ψ_t2 y_w1 ψ_w1 … y_w4 ψ_w4] (m, rad, positive left), and qdd stays
    the nine vertical accelerations.

    lateral : (T, 5) or None
        Lateral accelerations a_y (m/s², positive left) at the car-body centre of gravity and
        the passenger points, in the order of ``comfort.LOCATIONS`` (car, fr, fl, rr, rl):
        a_y = ÿ_c + x_p·ψ̈_c + z_p·θ̈c (docs/model.md §11.7).
    wheelset_lateral : (T, 4) or None
        Wheelset lateral displacement relative to the track centreline, y_wj − (y_l + y_r)/2 (m).
    creep_force : (T, 4) or None
        Lateral force of each wheelset's contact on it (N, positive left): creep and
        gravitational stiffness, −[C_e·Tq̇ + K_e·(Tq − track)]_y.
    lateral_rails : (T, 8) or None
        Lateral rail positions under the wheels [y1r y1l … y4r y4l] (m, positive left).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    passenger: np.ndarray
    deflection: np.ndarray
    deflection_rate: np.ndarray
    force: np.ndarray
    force_desired: np.ndarray
    voltage_command: np.ndarray
    voltage: np.ndarray
    rails: np.ndarray
    engine: str
    mode: str
    dt: float
    wall_time: float
    meta: dict[str, Any] = field(default_factory=dict)
    # The resolved RunSpec of a run started from one (``railmr_mj.simulate``, ``railmr run``):
    # level, seed, damper, device and every default filled; None for a bare Scenario.
    spec: Any = None
    floor: np.ndarray | None = None
    lateral: np.ndarray | None = None
    wheelset_lateral: np.ndarray | None = None
    creep_force: np.ndarray | None = None
    lateral_rails: np.ndarray | None = None

    @property
    def mode_name(self) -> str:
        """The registered mode (``skyhook``, …) when known; ``mode`` is the engine's own
        (``controlled`` for every controller)."""
        return self.spec.mode if self.spec is not None else self.meta.get("mode_name", self.mode)

    def window(self, t_start: float = 0.0) -> slice:
        """Rows with t ≥ t_start (s)."""
        return slice(int(np.searchsorted(self.t, t_start - 1e-12)), None)

    def rms(self, t_start: float = 0.0) -> dict[str, float]:
        """RMS car-body accelerations (vertical m/s², pitch and roll rad/s²) and passenger
        points (m/s²), plus damper force (N) and deflection (m) RMS, from t_start (s): the
        registered metrics of group ``rms`` (``railmr_mj.metric_registry``)."""
        return evaluate(self, t_start, group="rms")

    def metrics(self, t_start: float = 0.0) -> dict[str, float]:
        """Every registered metric that applies to this run, from t_start (s), in its unit
        (``metric_units()``): with a flexible car body the comfort indices at its floor
        positions too (``comfort_floor_<position>_<index>``, registered to apply where
        ``floor`` is not None)."""
        return evaluate(self, t_start)

    def damper_power(self) -> np.ndarray:
        """Power (W) the dampers deliver to the vehicle, (T, 4): u·δ̇ (negative = dissipating)."""
        return self.force * self.deflection_rate
