"""Speed of the full vehicle (issue 23, item 7): the analytic engine's 10 s runs against real
time, and the MuJoCo engine against a bare ``mj_step`` of the same compiled model.

Process CPU time (``time.process_time``; the machine is shared), each configuration warmed by a
0.1 s run first, all figures of one invocation. Printed, nothing asserted. For the analytic
engine, each mode of ``ANALYTIC_MODES`` (every lateral law: issue 23's ≥ 50× applies to runs
with a lateral law too): the CPU time of the whole 10 s run (its design and setup included) and
its real-time factor. For MuJoCo, per
step of the run's 20 000:

- bare: ``mujoco.mj_step`` of the model ``full_run.prepare`` compiles, from rest, no callbacks;
- compiled callbacks: the same inside ``lateral_full.rolling`` with the run's lateral track
  (the compiled creep and yaw-damper callback);
- Python callbacks: the same with the reference path (``wheel_rail.apply_contact_forces`` per
  evaluation and ``lateral_full.maxwell_forces``' per-actuator ``mjcb_act_dyn``), what the
  engine ran before the compiled callback;
- engine: ``railmr run --model full --engine mujoco`` (the whole run, its setup included);
- set-up: the engine's preparation of the run, timed alone (``full_run.prepare``: the vehicle
  description, MjSpec and its compilation, the track inputs, the wheelsets' imposed motion;
  ``full_run.static_equilibrium``), so that the engine is also given without it.

The MuJoCo figures are medians of ``--repeat`` rounds (bare, compiled callbacks, set-up and
engine in turn in each round, the ratios taken round by round: the machine's speed drifts), the
Python callbacks once (they are the slow reference).

Run: ``.venv/bin/python benchmarks/bench_full_vehicle.py [--duration 10] [--modes passive,passive-on]
[--repeat 3]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: the process time is the run's own, as `railmr` runs

from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

import mujoco  # noqa: E402

from railmr_mj.sim.engines.mujoco import INTEGRATORS  # noqa: E402
from railmr_mj.sim.mujoco import full_run, lateral_full, wheel_rail  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402

# The lateral laws run compiled inside the loop (controllers/lateral_kernel.py): each is here.
ANALYTIC_MODES = ("passive", "passive-on", "skyhook", "lateral-passive-on", "lateral-skyhook",
                  "lateral-skyhook-continuous", "lateral-groundhook", "lateral-modal-skyhook",
                  "lateral-clipped-optimal", "lateral-ideal-active", "lateral-ideal-semiactive")


class PythonTrack:
    """The run's lateral track behind its two methods only: the creep callback's Python path."""

    def __init__(self, track: full_run.LateralTrack) -> None:
        self.rails, self.record = track.rails, track.record


def spec(mode: str, duration: float) -> RunSpec:
    return RunSpec(model="full", mode=mode, track="fra6", duration=duration, seed=1)


def cpu(call) -> float:
    t0 = time.process_time()
    call()
    return time.process_time() - t0


def engine_run(mode: str, duration: float, engine: str) -> float:
    simulate(spec(mode, 0.1).scenario(), engine=engine)  # warm-up: kernels, model building
    sc = spec(mode, duration).scenario()
    return cpu(lambda: simulate(sc, engine=engine))


def mj_steps(mode: str, duration: float, repeat: int = 1) -> dict[str, list[float]]:
    """CPU s of the run's steps (bare, with the compiled callbacks, with the Python ones), of
    the engine's set-up and of the whole engine run: ``repeat`` rounds of each in turn (the
    Python callbacks once)."""
    sc = spec(mode, duration).scenario()
    integrator = INTEGRATORS[sc.integrator]
    fr = full_run.prepare(sc, integrator)
    m, d, n = fr.model, fr.data, sc.n_steps

    def steps() -> None:
        mujoco.mj_resetData(m, d)
        for _ in range(n):
            mujoco.mj_step(m, d)

    def compiled() -> None:
        with lateral_full.rolling(m, fr.contacts, fr.speed, track=fr.track):
            steps()

    def setup() -> None:  # what the engine does before its first step
        run = full_run.prepare(sc, integrator)
        with lateral_full.rolling(run.model, run.contacts, run.speed, track=run.track):
            full_run.static_equilibrium(run)

    def python_callbacks():
        stack = contextlib.ExitStack()
        stack.enter_context(wheel_rail.creep_forces(m, fr.contacts, fr.speed, track=PythonTrack(fr.track)))
        stack.enter_context(lateral_full.maxwell_forces(m))
        return stack

    with lateral_full.rolling(m, fr.contacts, fr.speed, track=fr.track):
        mujoco.mj_step(m, d)  # the kernel's first call
    simulate(spec(mode, 0.1).scenario(), engine="mujoco")  # warm-up of the engine's kernels
    out: dict[str, list[float]] = {"bare": [], "compiled callbacks": [], "set-up": [], "engine": []}
    for _ in range(repeat):
        out["bare"].append(cpu(steps))
        out["compiled callbacks"].append(cpu(compiled))
        out["set-up"].append(cpu(setup))
        out["engine"].append(cpu(lambda: simulate(sc, engine="mujoco")))
    with python_callbacks():
        out["Python callbacks"] = [cpu(steps)]
    return out


def print_mj(mode: str, duration: float, repeat: int) -> None:
    """The MuJoCo figures of one mode: medians, and the ratios to bare ``mj_step`` round by
    round (median), the engine with and without its set-up."""
    load = os.getloadavg()[0]
    s = mj_steps(mode, duration, repeat)
    n = spec(mode, duration).scenario().n_steps
    med = {key: statistics.median(v) for key, v in s.items()}
    bare = med["bare"]

    def ratio(key: str) -> float:
        if len(s[key]) != len(s["bare"]):
            return med[key] / bare
        return statistics.median(x / b for x, b in zip(s[key], s["bare"]))

    steady = [e - u for e, u in zip(s["engine"], s["set-up"])]
    steady_ratio = statistics.median(x / b for x, b in zip(steady, s["bare"]))
    e = med["engine"]
    print(f"  {mode}: engine {e:.2f} s ({duration / e:.2f}x real time), {n} steps, median of "
          f"{repeat} (load average {load:.1f} -> {os.getloadavg()[0]:.1f})")
    for key in ("bare", "compiled callbacks", "Python callbacks"):
        print(f"    mj_step {key:20s} {med[key]:6.2f} s  {1e6 * med[key] / n:6.1f} us/step  "
              f"{ratio(key):5.2f}x bare")
    print(f"    engine set-up                {med['set-up']:6.3f} s")
    print(f"    engine / bare mj_step                          {ratio('engine'):5.2f}x  (the whole run)")
    print(f"    engine without set-up / bare mj_step           {steady_ratio:5.2f}x  (its steps)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s per run")
    ap.add_argument("--modes", default="passive,passive-on", help="the MuJoCo runs' modes")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the MuJoCo figures (median)")
    ap.add_argument("--analytic-modes", default=",".join(ANALYTIC_MODES))
    args = ap.parse_args()
    T = args.duration
    print(f"full vehicle, {T:g} s runs (fra6, seed 1, the file's speed), process CPU time")
    print("analytic engine:")
    for mode in args.analytic_modes.split(","):
        c = engine_run(mode, T, "analytic")
        print(f"  {mode:26s} {c:7.3f} s   {T / c:7.1f}x real time")
    print("MuJoCo engine:")
    for mode in args.modes.split(","):
        print_mj(mode, T, args.repeat)


if __name__ == "__main__":
    main()
