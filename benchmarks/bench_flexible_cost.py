"""What a flexible car body costs (issue 22 item 7; docs/performance.md).

1. The analytic engine: a run with the 3 bending modes of examples/flexible_car_body.toml
   against the same run of today's rigid 9-DOF vehicle (target ≤ 1.5×), per mode.
2. The MuJoCo engine: the chain's run cost per engine step against bare ``mujoco.mj_step`` of
   the same compiled model (same step, integrator and state), and the rigid model's ratio.

Wall times are the engine's (``simulate`` of a built Scenario: the track, parameters and
controller are made once, outside the timing), after one warm-up run (numba compiled, caches
warm), so they measure stepping and outputs, not start-up; rigid and flexible runs alternate, so
a busy machine slows both alike. Run from the repository root:

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_flexible_cost.py [--duration 20] [--repeat 7]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from railmr_mj.model.params import load_params
from railmr_mj.sim.mujoco.model import load_model
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

EXAMPLE = "examples/flexible_car_body.toml"
MODES = ("passive", "passive-on", "skyhook", "semiactive-kf")


def paired_walls(specs: tuple[RunSpec, RunSpec], repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU times (s), each (repeat, 2), of the two specs' Scenarios run in turn (one
    warm-up each first): interleaved, so the machine's load falls on both alike. CPU time is
    the process's (every thread's): with ``OPENBLAS_NUM_THREADS=1`` it is the run's own work,
    the steadiest figure on a shared machine."""
    scenarios = [spec.scenario() for spec in specs]
    for spec, sc in zip(specs, scenarios):
        simulate(sc, spec.engine)
    wall, cpu = np.zeros((repeat, 2)), np.zeros((repeat, 2))
    for i in range(repeat):
        for j, (spec, sc) in enumerate(zip(specs, scenarios)):
            start, start_cpu = time.perf_counter(), time.process_time()
            simulate(sc, spec.engine)
            wall[i, j] = time.perf_counter() - start
            cpu[i, j] = time.process_time() - start_cpu
    return wall, cpu


def bare_step_cost(params_path: str | None, dt: float, steps: int, repeat: int) -> float:
    """Median time (s) per ``mujoco.mj_step`` of the engine's model (RK4 at ``dt``) from rest."""
    p = load_params(params_path) if params_path else load_params()
    model, _lay = load_model(p, config="mr")
    model.opt.timestep = dt
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    out = []
    for _ in range(repeat + 1):
        mujoco.mj_resetData(model, data)
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        out.append((time.perf_counter() - start) / steps)
    return float(np.median(out[1:]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="analytic run length (s)")
    ap.add_argument("--mujoco-duration", type=float, default=5.0, help="MuJoCo run length (s)")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()

    print(f"1. analytic engine, {args.duration:g} s runs (fra6, dt 5e-4 s), {args.repeat} interleaved "
          "pairs; medians (wall and CPU time) and their ratio, flexible / rigid:")
    print(f"   {'mode':<15} {'rigid wall':>11} {'3 modes wall':>13} {'ratio':>7} {'rigid CPU':>10} "
          f"{'3 modes CPU':>12} {'ratio':>7}")
    for mode in MODES:
        wall, cpu = paired_walls((RunSpec(mode=mode, duration=args.duration),
                                  RunSpec(mode=mode, duration=args.duration, params=EXAMPLE)),
                                 args.repeat)
        w, c = np.median(wall, axis=0), np.median(cpu, axis=0)
        print(f"   {mode:<15} {w[0]:>10.3f}s {w[1]:>12.3f}s {w[1] / w[0]:>6.2f}× {c[0]:>9.3f}s "
              f"{c[1]:>11.3f}s {c[1] / c[0]:>6.2f}×")

    T = args.mujoco_duration
    print(f"\n2. MuJoCo engine, {T:g} s passive-on runs (RK4, dt 5e-4 s) against bare mj_step:")
    print(f"   {'model':<22} {'run per step (µs)':>18} {'mj_step (µs)':>13} {'ratio':>7}")
    for label, path in (("rigid (9 DOF)", None), ("chain (9 segments)", EXAMPLE)):
        spec = RunSpec(mode="passive-on", duration=T, engine="mujoco", params=path)
        run = float(np.median(paired_walls((spec, spec), args.repeat)[0][:, 0])) / round(T / spec.dt)
        bare = bare_step_cost(path, spec.dt, round(T / spec.dt), args.repeat)
        print(f"   {label:<22} {run * 1e6:>18.1f} {bare * 1e6:>13.1f} {run / bare:>6.2f}×")


if __name__ == "__main__":
    main()
