"""Nonlinear critical speed: where a hunting limit cycle, followed down in speed, dies.

docs/model.md §10.7. A model with nonlinear wheel–rail contact
(:class:`~railmr_mj.model.lateral_time.NonlinearLateralModel`) can keep hunting below its linear
critical speed when its bifurcation is subcritical: a large limit cycle survives where small
motions decay. The nonlinear critical speed is the lowest speed at which a hunting limit cycle,
followed down from a high speed, still lives.

The method (a sequence of constant-speed runs, each started from a limit cycle at a higher
speed, rather than one slow ramp, whose lag would bias the answer by the ramp rate):

1. At the top speed of the grid, a run from every wheelset displaced laterally (by the flange
   clearance, or 1 mm without a flange) for ``start_duration`` settles onto the hunting cycle.
   No cycle there (the motion decays): status ``"no-hunting"``.
2. Every lower grid speed is run, as one batch, from the top speed's final state, for
   ``settle`` + 3·``window`` seconds, measured over its last three windows: A0, A1, A2 are the
   largest |y| of any wheelset in each (m). A run is *dying* when its amplitude is below
   ``amplitude_floor``, or when it decays steadily: A1 < A0 and σ = ln(A2/A1)/window below
   −``growth_tolerance`` (1/s). Otherwise it *lives* (grows, holds, or wanders: flange-to-flange
   motion need not be periodic, and one falling window is not a decay). A run at a speed where
   the linearised model is unstable always lives: the motion cannot die into an equilibrium
   that repels it (the free wheelset hunts at every speed).
3. The highest dying speed and the grid speed above it (living) bracket the nonlinear critical
   speed. Speeds inside the bracket, spaced to ``tolerance``, run from the living speed's final
   state (continuation along the branch) and narrow it, until it is below ``tolerance``. The
   critical speed is the bracket's midpoint. No dying speed: status ``"hunting"`` (the cycle
   lives down to the grid's first speed).

Every run's final-window amplitude against its speed, the dying ones at 0, is the stable branch
of the bifurcation diagram (:attr:`BifurcationResult.branch`). On a linear model (no flange, no
saturation) a run lives exactly when its least-damped mode grows, so the method returns the
linear critical speed (to σ's tolerance over dσ/dV): the sanity check of the tests.

Pure functions; speeds in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from railmr_mj.analysis.stability import least_damped
from railmr_mj.model.lateral_time import (
    NonlinearLateralModel,
    lateral_offset_state,
    simulate,
    stable_step,
    wheelset_motion,
)

__all__ = ["BifurcationSettings", "BifurcationResult", "RunVerdict", "nonlinear_critical_speed",
           "judge_runs", "DEFAULT_TOLERANCE"]

DEFAULT_TOLERANCE = 0.5 / 3.6  # m/s: the final bracket, 0.5 km/h
MAX_REFINE = 20  # speeds per refinement batch
# RK4 steps of the top-speed run at most (about 10 s of Python stepping): 6 times the default
# grid's (the models from 50 km/h need 4 800); a slower start is refused with the speed that fits.
MAX_RUN_STEPS = 30_000
UNFLANGED_OFFSET = 1e-3  # m: the starting lateral displacement without a flange

Status = Literal["critical", "hunting", "no-hunting"]


@dataclass(frozen=True)
class BifurcationSettings:
    """How long each run is and when it counts as living (module docstring).

    Attributes
    ----------
    start_duration : float
        s at the top speed from the initial displacement.
    settle : float
        s each lower speed runs before it is measured.
    window : float
        s of each of the three measuring windows (several hunting periods).
    growth_tolerance : float
        1/s: a run whose amplitude decays faster than this is dying.
    amplitude_floor : float
        m: a run below this amplitude at the end is dying.
    max_step : float
        The largest RK4 step (s); :func:`~railmr_mj.model.lateral_time.stable_step` may take
        a smaller one for the grid's slowest speed.
    initial_offset : float | None
        The starting lateral displacement of every wheelset (m); None: the flange clearance
        with a flange, else 1 mm.
    linear_rule : bool
        A run at a speed where the linearised model is unstable lives (module docstring).
        False: every run is judged by its motion alone (the tests, to show the two agree).
    """

    start_duration: float = 8.0
    settle: float = 2.0
    window: float = 2.0
    growth_tolerance: float = 2e-3
    amplitude_floor: float = 1e-6
    max_step: float = 5e-3
    initial_offset: float | None = None
    linear_rule: bool = True

    def __post_init__(self) -> None:
        for name in ("start_duration", "window", "growth_tolerance", "amplitude_floor", "max_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"bifurcation {name} must be > 0, got {value!r}")
        if not (math.isfinite(self.settle) and self.settle >= 0):
            raise ValueError(f"bifurcation settle must be >= 0 s, got {self.settle!r}")
        if self.initial_offset is not None and not (math.isfinite(self.initial_offset)
                                                    and self.initial_offset != 0):
            raise ValueError(f"initial offset must be a nonzero number of m, got {self.initial_offset!r}")

    @property
    def run_duration(self) -> float:
        """s of each lower-speed run: settle + three windows."""
        return self.settle + 3.0 * self.window


@dataclass(frozen=True)
class RunVerdict:
    """The end of a batch of runs, one entry per run.

    Attributes
    ----------
    amplitude : np.ndarray
        A2 (m), the largest |y| of any wheelset over the last window.
    growth_rate : np.ndarray
        σ = ln(A2/A1)/window (1/s).
    alive : np.ndarray
        bool: living (module docstring).
    """

    amplitude: np.ndarray
    growth_rate: np.ndarray
    alive: np.ndarray


def judge_runs(model: NonlinearLateralModel, time: np.ndarray, state: np.ndarray,
               settings: BifurcationSettings, unstable: np.ndarray | None = None) -> RunVerdict:
    """Living or dying (module docstring), from a batch's samples: ``time`` (s,) and ``state``
    (s, B, N); ``unstable`` (B,) bool marks the speeds whose linearised model is unstable (they
    live)."""
    y = np.abs(wheelset_motion(model, state)).max(axis=-1)  # (s, B): the largest wheelset |y|
    end, w = time[-1], settings.window
    windows = [(time > end - (k + 1) * w) & (time <= end - k * w) for k in (2, 1, 0)]
    a0, a1, a2 = (y[sel].max(axis=0) for sel in windows)
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.log(a2 / a1) / w
    sigma = np.where(np.isfinite(sigma), sigma, -np.inf)
    decaying = (a1 < a0) & (sigma < -settings.growth_tolerance)
    alive = (a2 > settings.amplitude_floor) & ~decaying
    if unstable is not None:
        alive = alive | np.asarray(unstable, dtype=bool)
    return RunVerdict(a2, sigma, alive)


def _linearly_unstable(model: NonlinearLateralModel, speeds: np.ndarray,
                       settings: BifurcationSettings) -> np.ndarray | None:
    if not settings.linear_rule:
        return None
    return np.array([least_damped(model.linearised(float(v))).damping_ratio < 0 for v in speeds])


@dataclass(frozen=True)
class BifurcationResult:
    """The nonlinear critical speed and the limit-cycle amplitude against speed.

    Attributes
    ----------
    status : {"critical", "hunting", "no-hunting"}
        ``critical``: the cycle dies inside the range; ``hunting``: it lives down to the first
        speed; ``no-hunting``: there is no cycle at the top speed.
    nonlinear_critical_speed : float | None
        m/s, the final bracket's midpoint; None unless ``critical``.
    tolerance : float
        Width of that bracket (m/s); 0 unless ``critical``.
    speeds : np.ndarray
        Every run's speed (m/s), increasing (the grid and the refinements).
    amplitudes : np.ndarray
        Each run's final-window amplitude (m): the largest wheelset |y|.
    growth_rates : np.ndarray
        Each run's σ (1/s).
    alive : np.ndarray
        bool, each run living.
    step : float
        The RK4 step used (s).
    settings : BifurcationSettings
    """

    status: Status
    nonlinear_critical_speed: float | None
    tolerance: float
    speeds: np.ndarray
    amplitudes: np.ndarray
    growth_rates: np.ndarray
    alive: np.ndarray
    step: float
    settings: BifurcationSettings

    @property
    def branch(self) -> np.ndarray:
        """The stable branch (m): the amplitude where the cycle lives, 0 where it dies."""
        return np.where(self.alive, self.amplitudes, 0.0)

    @property
    def hunting_to(self) -> float:
        """The lowest speed with a living cycle (m/s); NaN without one."""
        living = self.speeds[self.alive]
        return float(living.min()) if living.size else math.nan


def _grid(speeds: np.ndarray) -> np.ndarray:
    v = np.asarray(speeds, dtype=float)
    if v.ndim != 1 or v.size < 2:
        raise ValueError(f"the speed range needs at least two speeds, got {v.size}")
    if not np.all(np.isfinite(v)) or v[0] <= 0:
        raise ValueError(f"speeds must be finite and > 0 m/s, got {v[0]!r} first")
    if not np.all(np.diff(v) > 0):
        raise ValueError("speeds must be strictly increasing (the range is empty or reversed)")
    return v


def _bracket(speeds: np.ndarray, alive: np.ndarray) -> tuple[int, int] | None:
    """(dying, living) indices into ascending ``speeds``: the highest dying speed and the one
    above it, following the branch down from the top (which lives); None if none dies."""
    for i in range(speeds.size - 2, -1, -1):
        if not alive[i]:
            return i, i + 1
    return None


def nonlinear_critical_speed(model: NonlinearLateralModel, speeds: np.ndarray,
                             tolerance: float = DEFAULT_TOLERANCE,
                             settings: BifurcationSettings = BifurcationSettings()) -> BifurcationResult:
    """The nonlinear critical speed of ``model`` and its bifurcation diagram (module docstring).

    Parameters
    ----------
    model : NonlinearLateralModel
    speeds : np.ndarray
        The grid (m/s, increasing, ≥ 2): its last speed is where the cycle is sought, the rest
        are followed down from it.
    tolerance : float
        The final bracket's width (m/s, > 0).
    settings : BifurcationSettings
        Run lengths and the living test.

    Returns
    -------
    BifurcationResult

    Raises
    ------
    ValueError
        A bad grid or tolerance; a run that leaves the finite numbers.
    """
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be > 0 m/s, got {tolerance!r}")
    v = _grid(speeds)
    s = settings
    h = stable_step(model, float(v[0]), s.max_step)
    steps = (s.start_duration + 3.0 * s.window) / h
    if steps > MAX_RUN_STEPS:  # the step shrinks as V: a crawl would run for minutes, not hang silently
        slowest = float(v[0]) * steps / MAX_RUN_STEPS
        raise ValueError(f"the nonlinear scan from {v[0] * 3.6:.3g} km/h needs an RK4 step of "
                         f"{h:.2g} s there (creep damping grows as 1/V), {steps:.0f} steps a run, "
                         f"more than {MAX_RUN_STEPS}: start the speeds at {slowest * 3.6:.3g} km/h "
                         "or above")
    offset = s.initial_offset
    if offset is None:
        offset = model.nonlinear.flange_clearance if model.nonlinear.has_flange else UNFLANGED_OFFSET
    top = simulate(model, float(v[-1]), lateral_offset_state(model, offset)[None, :],
                   s.start_duration + 3.0 * s.window, h)
    verdict = judge_runs(model, top.time, top.state, s, _linearly_unstable(model, v[-1:], s))
    runs = {float(v[-1]): (verdict.amplitude[0], verdict.growth_rate[0], bool(verdict.alive[0]),
                           top.state[-1, 0])}

    def finish(status: Status, critical: float | None, width: float) -> BifurcationResult:
        keys = sorted(runs)
        amp, sigma, alive, _ = zip(*(runs[k] for k in keys))
        return BifurcationResult(status, critical, width, np.array(keys), np.array(amp),
                                 np.array(sigma), np.array(alive, dtype=bool), h, s)

    if not runs[float(v[-1])][2]:
        return finish("no-hunting", None, 0.0)

    def batch(batch_speeds: np.ndarray, start: np.ndarray) -> None:
        hist = simulate(model, batch_speeds, np.tile(start, (batch_speeds.size, 1)),
                        s.run_duration, h)
        verdict = judge_runs(model, hist.time, hist.state, s,
                             _linearly_unstable(model, batch_speeds, s))
        for j, speed in enumerate(batch_speeds):
            runs[float(speed)] = (verdict.amplitude[j], verdict.growth_rate[j],
                                  bool(verdict.alive[j]), hist.state[-1, j])

    batch(v[:-1], top.state[-1, 0])
    while True:
        keys = np.array(sorted(runs))
        alive = np.array([runs[k][2] for k in keys])
        found = _bracket(keys, alive)
        if found is None:
            return finish("hunting", None, 0.0)
        lo, hi = float(keys[found[0]]), float(keys[found[1]])
        if hi - lo <= tolerance:
            return finish("critical", 0.5 * (lo + hi), hi - lo)
        count = min(MAX_REFINE, math.ceil((hi - lo) / tolerance) - 1)
        inside = np.linspace(lo, hi, count + 2)[1:-1]
        batch(inside, runs[hi][3])
