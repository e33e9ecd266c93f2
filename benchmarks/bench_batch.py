"""The batch engine: aggregate real-time factor per mode, damper integrator and path, where a
step's time goes, and the memory per 1000 runs (issue 27 item 1).

    python benchmarks/bench_batch.py [--runs 64,256] [--duration 10]
                                     [--modes passive-on,semiactive-comfort]
                                     [--integrators rk4,rosenbrock] [--paths prange,vectorized]
                                     [--repeats 1] [--parts profile,aggregate] [--no-loop]

1. **Aggregate.** N runs of one vehicle on N seeds (FRA class 6, paper level, analytic engine)
   stepped by ``railmr_mj.sim.engines.analytic_batch.run_batch`` on each path (``prange``:
   one run per thread through the single run's loop, the default; ``vectorized``: blocks of
   runs as arrays, ``analytic_vectorized``; a controlled run takes the one-call-per-run path
   either way, so it is timed once), and, for the smallest N, one by one (``simulate``), on the
   same built scenarios (tracks and controller designs built before the clocks start), median
   of ``--repeats``. Each rate is simulated seconds per wall second, and per CPU second of the
   process times the cores (``CPU ×``: what the cores would give if this process had them to
   itself; the machine is shared). Then the peak of the traced heap (``tracemalloc``: numpy's
   arrays, the batch's and its Results') while one more, untimed batch runs, per 1000 runs.
2. **Where a step goes** (one thread, CPU µs per run and engine step, one 10 s run of each mode,
   seed 1): the single run's compiled loop; its plant update alone (the same loop with the
   dampers off: four BLAS products and the sums); the four damper deflections (four BLAS
   products); the dampers alone, replayed on the run's own deflections and commands (the mean
   RK4 sub-steps per damper and step, or the Rosenbrock steps, estimated as dt over each step's
   proposed next step); the rest of the loop (for a controlled run: the law and its records;
   it is the residue of a subtraction, so it holds the noise too); the run's set-up (track
   inputs, matrices, their exponential) and its Result (outputs, per run). The vectorized block (64 runs in one thread): its plant and
   deflections alone (dampers off), and the whole step. And the floors: one ``tanh``, one
   BLAS call of an 18 × 18 matrix–vector product, in ns.

Prints the figures, the load average and the commit; asserts nothing. The Rosenbrock runs read
``[damper_integrator] method = "rosenbrock"`` at its default tolerance from a temporary file.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import tempfile
import time
import tracemalloc
from pathlib import Path

import numba
import numpy as np
from numba import njit

from controllers.passive import ConstantVoltage
from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

from railmr_mj.model.analytic import build_matrices, state_space, static_equilibrium  # noqa: E402
from railmr_mj.model.mr_damper import _substeps  # noqa: E402
from railmr_mj.model.track import wheelset_inputs  # noqa: E402
from railmr_mj.sim.devices import KERNEL_NONE, kernel_advance, kernel_force  # noqa: E402
from railmr_mj.sim.engines.analytic import discretize_foh, make_result, outputs, segment  # noqa: E402
from railmr_mj.sim.engines.analytic_batch import run_batch  # noqa: E402
from railmr_mj.sim.engines.analytic_vectorized import step_block  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.scenario import POSITION_LIMIT, RATE_LIMIT  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402

BLOCK = 64  # runs of the vectorized block in the profile


def _cpu_wall(call) -> tuple[float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    call()
    return time.process_time() - c0, time.perf_counter() - t0


def _peak_per_1000(scs, path: str) -> float:
    """Peak traced heap (GB) of ``run_batch(scs)`` with its Results alive, per 1000 runs."""
    tracemalloc.start()
    tracemalloc.reset_peak()
    results = run_batch(scs, path=path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del results
    return peak / len(scs) * 1000 / 1e9


def _specs(mode: str, duration: float, seeds, params: str | None) -> list:
    return [RunSpec(mode=mode, duration=duration, seed=s, params=params).scenario() for s in seeds]


def aggregate(mode: str, integrator: str, params: str | None, runs: list[int], paths: list[str],
              duration: float, repeats: int, loop: bool) -> None:
    """Part 1 for one mode and integrator (module docstring)."""
    warm = _specs(mode, 0.2, (1, 2), params)
    for path in paths:
        run_batch(warm, path=path)  # warm-up: the cache's kernels loaded
    simulate(warm[0])
    cores = os.cpu_count() or 1
    for n in runs:
        scs = _specs(mode, duration, range(1, n + 1), params)
        ctl = scs[0].make_controller()
        controlled = not (ctl is None or isinstance(ctl, ConstantVoltage))
        todo = paths[:1] if controlled else paths
        timing: dict[str, list[tuple[float, float]]] = {p: [] for p in todo}
        one = []
        for _ in range(repeats):
            for path in todo:
                timing[path].append(_cpu_wall(lambda: run_batch(scs, path=path)))
            if loop and n == runs[0]:
                one.append(_cpu_wall(lambda: [simulate(sc) for sc in scs]))
        total = n * duration
        for path in todo:
            cpu = statistics.median(c for c, _ in timing[path])
            wall = statistics.median(w for _, w in timing[path])
            label = "per run (law)" if controlled else path
            print(f"{mode:<19} {integrator:<10} {n:5d} × {duration:g} s  {label:<13} "
                  f"wall {total / wall:6.0f}×  CPU × {cores}: {total / cpu * cores:6.0f}×  "
                  f"peak {_peak_per_1000(scs, path):5.2f} GB per 1000 runs  "
                  f"(load {os.getloadavg()[0]:.1f})", flush=True)
        if one:
            cpu, wall = statistics.median(c for c, _ in one), statistics.median(w for _, w in one)
            print(f"{mode:<19} {integrator:<10} {n:5d} × {duration:g} s  {'one by one':<13} "
                  f"wall {total / wall:6.0f}×  CPU × {cores}: {total / cpu * cores:6.0f}×", flush=True)


# --------------------------------------------------------------------------------------------
# 2. Where a step goes
# --------------------------------------------------------------------------------------------

@njit(cache=True)
def _dampers(kind, st, pk, x, xd, cmd, dt, nsub, f_rest, U, Uf):  # pragma: no cover
    """The run's damper kernels alone along its deflections x, rates xd and commands cmd; for
    the Rosenbrock scheme's devices (a fourth state row: each damper's proposed next step), the
    mean of dt / that step after each engine step (≈ the steps it takes per engine step), else 0."""
    steps = 0.0
    for k in range(x.shape[0] - 1):
        kernel_advance(kind, st, pk, x[k], xd[k], x[k + 1], xd[k + 1], cmd[k], dt, nsub)
        kernel_force(kind, st, pk, x[k + 1], xd[k + 1], cmd[k], f_rest, U[k + 1], Uf[k + 1])
        if st.shape[0] > 3:
            for j in range(st.shape[1]):
                steps += dt / st[3, j] if st[3, j] > 0.0 else 1.0
    return steps / ((x.shape[0] - 1) * st.shape[1])


@njit(cache=True)
def _deflection_products(X, S, defl):  # pragma: no cover
    """The loop's four damper products per step (δ, δ̇ at both ends), as ``advance_steps``."""
    n = S.shape[1]
    qs = np.empty((4, n))
    for k in range(X.shape[0] - 1):
        for i in range(n):
            qs[0, i], qs[1, i], qs[2, i], qs[3, i] = X[k, i], X[k, n + i], X[k + 1, i], X[k + 1, n + i]
        for r in range(4):
            np.dot(S, qs[r], defl[r])


@njit(cache=True)
def _mean_substeps(pk, Uf, cmd, dt, nsub):  # pragma: no cover
    """Mean RK4 sub-steps per damper and engine step (the kernel's stability rule)."""
    total = 0
    for k in range(Uf.shape[0] - 1):
        for j in range(Uf.shape[1]):
            total += _substeps(pk, Uf[k, j], cmd[k, j], dt, nsub)
    return total / ((Uf.shape[0] - 1) * Uf.shape[1])


@njit(cache=True)
def _tanh_loop(a, out):  # pragma: no cover
    for i in range(a.size):
        out[i] = math.tanh(a[i])


@njit(cache=True)
def _gemv_loop(M, x, out, reps):  # pragma: no cover
    for _ in range(reps):
        np.dot(M, x, out)
        x[0] = out[0] * 1e-3  # a dependence, so that no call is hoisted


def _cpu(call, repeats: int = 3) -> float:
    """Median CPU time (s) of ``call()``, after one untimed call (compilation, caches)."""
    call()
    out = []
    for _ in range(repeats):
        t0 = time.process_time()
        call()
        out.append(time.process_time() - t0)
    return statistics.median(out)


def floors() -> tuple[float, float]:
    """(ns per ``tanh``, ns per BLAS call of an 18 × 18 matrix–vector product), one thread."""
    rng = np.random.default_rng(1)
    a = rng.uniform(-3.0, 3.0, 1_000_000)
    o = np.empty_like(a)
    tanh = _cpu(lambda: _tanh_loop(a, o)) / a.size * 1e9
    M, x, y = rng.standard_normal((18, 18)), rng.standard_normal(18), np.empty(18)
    gemv = _cpu(lambda: _gemv_loop(M, x, y, 100_000)) / 100_000 * 1e9
    return tanh, gemv


def breakdown(mode: str, integrator: str, params: str | None, duration: float) -> None:
    """Part 2 for one mode and integrator (module docstring); µs of CPU per run and step."""
    sc = _specs(mode, duration, (1,), params)[0]
    T, dt = sc.n_steps, sc.dt
    us = 1e6 / T
    run = _cpu(lambda: simulate(sc))
    res = simulate(sc)
    # Set-up: what run() computes before its first step.
    def setup():
        mat = build_matrices(sc.params, sc.config, sc.wheelset_input)
        ss = state_space(mat)
        wheelset_inputs(sc.profile, np.arange(T + 1) * dt, sc.params.vehicle)
        return mat, ss, discretize_foh(ss.A, ss.B, ss.G, dt)
    t_setup = _cpu(setup)
    mat, ss, disc = setup()
    S = np.ascontiguousarray(mat.damper_jacobian)
    t = np.arange(T + 1) * dt
    w1, w1d = wheelset_inputs(sc.profile, t, sc.params.vehicle)
    W = np.ascontiguousarray(np.hstack([w1, w1d]))
    X = np.ascontiguousarray(np.hstack([res.q, res.qd]))
    U, Uf = np.ascontiguousarray(res.force), np.ascontiguousarray(res.voltage)
    dev = sc.make_device()
    out = outputs(sc, ss)
    t_result = _cpu(lambda: make_result(sc, ss, S, t, X.copy(), U, Uf, W, w1, dev, res.voltage_command,
                                        res.force_desired, 0.0, out))
    cmd = np.ascontiguousarray(res.voltage_command)
    # The plant alone: the loop with the dampers off, on the run's own forces (held as inputs).
    Xp = X.copy()
    t_plant = _cpu(lambda: segment(0, T, Xp, U.copy(), Uf.copy(), W, *disc, S, KERNEL_NONE, dev.state,
                                   dev.params, cmd[0].copy(), dt, dev.nsub, dev.f_rest, POSITION_LIMIT,
                                   RATE_LIMIT))
    defl = np.empty((4, 4))
    t_defl = _cpu(lambda: _deflection_products(X, S, defl))
    x, xd = np.ascontiguousarray(res.deflection), np.ascontiguousarray(res.deflection_rate)
    def dampers():
        dev.start(x[0], xd[0])
        return _dampers(dev.kernel, dev.state, dev.params, x, xd, cmd, dt, dev.nsub, dev.f_rest,
                        U.copy(), Uf.copy())
    t_damp = _cpu(dampers)
    sub = (f"{_mean_substeps(dev.params, Uf, cmd, dt, dev.nsub):.2f} RK4 sub-steps" if
           integrator == "rk4" else f"≈ {dampers():.2f} Rosenbrock steps")
    loop = run - t_setup - t_result
    rest = loop - t_plant - t_damp - t_defl
    print(f"{mode:<19} {integrator:<10} single run {run * us:5.2f} µs/step: set-up {t_setup * us:4.2f}, "
          f"result {t_result * us:4.2f}, loop {loop * us:4.2f} = plant {t_plant * us:4.2f} + "
          f"deflections {t_defl * us:4.2f} + dampers {t_damp * us:4.2f} ({sub}) + "
          f"rest {rest * us:5.2f}" + (" (law, records)" if mode not in ("passive-on", "passive-off") else ""),
          flush=True)
    if mode in ("passive-on", "passive-off"):
        vectorized_block(_specs(mode, duration, range(1, BLOCK + 1), params), mat, disc, S, dev)


def vectorized_block(scs, mat, disc, S, dev) -> None:
    """The vectorized path's block of the runs ``scs`` (their own tracks) in one thread: plant
    and deflections alone (the dampers off), and the whole step; µs of CPU per run and step."""
    n, T, dt = len(scs), scs[0].n_steps, scs[0].dt
    t = np.arange(T + 1) * dt
    Xb, Ub, Ufb = np.zeros((n, T + 1, 2 * S.shape[1])), np.zeros((n, T + 1, 4)), np.zeros((n, T + 1, 4))
    Wb = np.zeros((n, T + 1, 16))
    for i, sc in enumerate(scs):
        w1, w1d = wheelset_inputs(sc.profile, t, sc.params.vehicle)
        Wb[i] = np.hstack([w1, w1d])
        Xb[i, 0, :S.shape[1]] = static_equilibrium(mat, w1[0])
    st = np.zeros((n,) + dev.state.shape)
    runs, bad = np.arange(n, dtype=np.int64), np.full(n, -1)
    cmds = np.ascontiguousarray(np.broadcast_to(scs[0].make_device().saturate(
        np.asarray(scs[0].make_controller().step(0.0, np.zeros(9), np.zeros(4)), dtype=float)), (n, 4)))

    def go(kind):
        st[:] = 0.0
        st[:, 0] = Xb[:, 0, :S.shape[1]] @ S.T  # the dampers at rest (Device.start)
        step_block(runs, 0, n, bad, Xb, Ub, Ufb, Wb, *disc, S, kind, st, dev.params, cmds, dt,
                   dev.nsub, dev.f_rest, POSITION_LIMIT, RATE_LIMIT)
    us = 1e6 / (T * n)
    plant = _cpu(lambda: go(KERNEL_NONE), 1)
    whole = _cpu(lambda: go(dev.kernel), 1)
    print(f"{'':<30} vectorized block of {n}: {whole * us:5.2f} µs/step = plant and deflections "
          f"{plant * us:4.2f} + dampers {(whole - plant) * us:4.2f}", flush=True)


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="64,256", help="batch sizes, comma-separated")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--modes", default="passive-on,semiactive-comfort")
    ap.add_argument("--integrators", default="rk4,rosenbrock")
    ap.add_argument("--paths", default="prange,vectorized")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--parts", default="profile,aggregate", help="profile (the step breakdown), aggregate")
    ap.add_argument("--no-loop", action="store_true", help="skip the one-by-one runs")
    args = ap.parse_args(argv)
    runs = [int(r) for r in args.runs.split(",")]
    paths = args.paths.split(",")
    print(f"commit {_commit()}; {numba.get_num_threads()} threads, {os.cpu_count()} cores; runs of "
          f"{args.duration:g} s; medians of {args.repeats}; load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        ros = Path(tmp) / "rosenbrock.toml"
        ros.write_text('[damper_integrator]\nmethod = "rosenbrock"\n')
        files = {"rk4": None, "rosenbrock": str(ros)}
        integrators = args.integrators.split(",")
        parts = args.parts.split(",")
        if "profile" in parts:
            tanh, gemv = floors()
            print(f"floors (one thread): tanh {tanh:.1f} ns; BLAS 18 × 18 matrix–vector product "
                  f"{gemv:.0f} ns a call", flush=True)
            for integrator in integrators:
                for mode in args.modes.split(","):
                    breakdown(mode, integrator, files[integrator], args.duration)
        for integrator in integrators if "aggregate" in parts else ():
            for mode in args.modes.split(","):
                aggregate(mode, integrator, files[integrator], runs, paths, args.duration,
                          args.repeats, not args.no_loop)
    print(f"load average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
