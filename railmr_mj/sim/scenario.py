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
from railmr_mj.model.analytic import check_wheelset_input
from railmr_mj.model.params import Params
from railmr_mj.model.track import RailProfile

__all__ = ["MODES", "Scenario", "Result", "SimulationDiverged", "state_ok", "POSITION_LIMIT", "RATE_LIMIT", "simulate", "progress_bar", "ControlPort", "RMS_KEYS"]

MODES = ("passive", "passive-off", "passive-on", "controlled")
ENGINES = ("analytic", "mujoco")
RMS_KEYS = ("vertical", "pitch", "roll", "fr", "fl", "rr", "rl")


MAX_DT = 2e-3  # s: the largest step the convergence study covers (1e-3 s: within 1 %)
POSITION_LIMIT = 1.0  # m or rad: far beyond any suspension travel; beyond it the run diverged
RATE_LIMIT = 50.0  # m/s or rad/s: likewise for the rates
_STATE_NAMES = ("zc", "phic", "thetac", "zt1", "phit1", "thetat1", "zt2", "phit2", "thetat2")


def state_ok(q: np.ndarray, qd: np.ndarray) -> bool:
    """True while positions and rates are finite and inside the physical limits."""
    return bool(np.all(np.abs(q) < POSITION_LIMIT) and np.all(np.abs(qd) < RATE_LIMIT))


class SimulationDiverged(RuntimeError):
    """The state left a physical bound (POSITION_LIMIT, RATE_LIMIT) or became non-finite."""

    def __init__(self, t: float, state: np.ndarray, hint: str = "") -> None:
        self.t = t
        self.state = state
        limits = np.r_[np.full(9, POSITION_LIMIT), np.full(9, RATE_LIMIT)]
        ratio = np.where(np.isfinite(state), np.abs(state) / limits, np.inf)
        worst = int(np.argmax(ratio))
        name = _STATE_NAMES[worst % 9] + (" rate" if worst >= 9 else "")
        unit = ("m" if worst % 3 == 0 else "rad") + ("/s" if worst >= 9 else "")
        bound = f"limit {limits[worst]:g} {unit}"
        super().__init__(
            f"simulation diverged at t = {t:.6g} s: {name} = {float(state[worst]):.4g} {unit} "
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

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; valid: {', '.join(MODES)}")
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
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ValueError(f"sensor_noise must be >= 0, got {self.sensor_noise!r}")
        if self.mode == "controlled" and self.controller is None:
            raise ValueError("mode 'controlled' needs a controller")
        if self.mode != "controlled" and self.controller is not None:
            raise ValueError(f"mode {self.mode!r} takes no controller (use mode='controlled')")

    @property
    def config(self) -> str:
        """Matrix configuration: ``passive`` (viscous csz) or ``mr`` (csz = 0)."""
        return "passive" if self.mode == "passive" else "mr"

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

    q, qd, qdd : (T, 9) coordinates, rates and accelerations in SPEC order.
    passenger : (T, 4) vertical accelerations at [fr fl rr rl] (m/s², Equation 23).
    deflection, deflection_rate : (T, 4) MR damper / secondary vertical deflections δ (m, m/s).
    force : (T, 4) secondary vertical damper force on the car body, positive up (N): the MR
        dampers', or for ``passive`` the viscous −csz·δ̇.
    force_desired : (T, 4) the controller's desired force (N), NaN where it has none.
    voltage_command, voltage : (T, 4) commanded and filtered damper voltages (V).
    rails : (T, 8) rail heights under the wheels w1 (m).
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

    def window(self, t_start: float = 0.0) -> slice:
        """Rows with t ≥ t_start (s)."""
        return slice(int(np.searchsorted(self.t, t_start - 1e-12)), None)

    def rms(self, t_start: float = 0.0) -> dict[str, float]:
        """RMS car-body accelerations (vertical m/s², pitch and roll rad/s²) and passenger
        points (m/s²), plus damper force (N) and deflection (m) RMS, from t_start (s)."""
        w = self.window(t_start)
        rms = lambda a: float(np.sqrt(np.mean(np.square(a[w]))))  # noqa: E731
        out = {
            "vertical": rms(self.qdd[:, 0]),
            "pitch": rms(self.qdd[:, 1]),
            "roll": rms(self.qdd[:, 2]),
        }
        for i, key in enumerate(("fr", "fl", "rr", "rl")):
            out[key] = rms(self.passenger[:, i])
        out["damper_force"] = rms(self.force)
        out["damper_deflection"] = rms(self.deflection)
        return out

    def damper_power(self) -> np.ndarray:
        """Power (W) the dampers deliver to the vehicle, (T, 4): u·δ̇ (negative = dissipating)."""
        return self.force * self.deflection_rate


class ControlPort:
    """The controller block as both engines step it: rate, sensor noise, saturation, records.

    ``every`` is the number of engine steps per control step (a fixed-voltage mode or no
    controller uses long segments). ``voltage_command`` and ``force_desired`` are (T+1, 4).
    """

    def __init__(self, sc: Scenario, idle_every: int) -> None:
        self.controller = sc.make_controller()
        self.every = sc.control_every(self.controller) if self.controller is not None else idle_every
        if self.controller is not None:
            self.controller.reset()
        self._rng = np.random.default_rng(sc.seed)
        self._noise = sc.sensor_noise
        self._vmax = sc.params.damper_controller.vmax
        self.v = np.zeros(4)
        T = sc.n_steps
        self.voltage_command = np.zeros((T + 1, 4))
        self.force_desired = np.full((T + 1, 4), np.nan)

    def due(self, k: int) -> bool:
        return self.controller is not None and k % self.every == 0

    def update(self, k: int, t: float, accelerations: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Call the controller at step k with the true accelerations (noise added here)."""
        meas = accelerations
        if self._noise > 0:
            meas = meas + self._rng.normal(0.0, self._noise, 9)
        cmd = np.asarray(self.controller.step(t, meas, forces.copy()), dtype=float)
        if cmd.shape != (4,) or not np.all(np.isfinite(cmd)):
            raise ValueError(f"controller returned {cmd!r} at t = {t:.6g} s; need 4 finite voltages")
        self.v = np.clip(cmd, 0.0, self._vmax)  # the amplifier saturates
        end = k + self.every
        fd = self.controller.desired_force
        if fd is not None:
            self.force_desired[k:end] = fd
        self.voltage_command[k:end] = self.v
        return self.v

    def finish(self) -> None:
        self.voltage_command[-1] = self.v
        self.force_desired[-1] = self.force_desired[-2]


def progress_bar(sc: Scenario, engine: str, enabled: bool):
    """A bar counting simulated seconds (tqdm, on stderr); a no-op when disabled."""
    import sys

    from tqdm import tqdm

    what = type(sc.controller).__name__ if sc.controller is not None else sc.mode
    return tqdm(total=round(sc.duration, 6), desc=f"{engine} {what}", unit="sim s",
                disable=not enabled or not sys.stderr.isatty(), leave=False, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]")


def simulate(scenario: Scenario, engine: str = "analytic", progress: bool = False) -> Result:
    """Run a scenario on the chosen engine ("analytic" or "mujoco")."""
    if engine == "analytic":
        from railmr_mj.sim.engines.analytic import run
    elif engine == "mujoco":
        from railmr_mj.sim.engines.mujoco import run  # type: ignore[no-redef]
    else:
        raise ValueError(f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}")
    return run(scenario, progress=progress)
