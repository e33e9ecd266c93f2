"""A comparison's throughput against the engine's: issue 27's 0.7 criterion.

    python benchmarks/bench_compare.py [--controllers semiactive,skyhook,groundhook]
                                       [--speeds 100,200] [--seeds 1-4] [--duration 10]
                                       [--workers 2] [--batch-sizes 1,12] [--repeats 1]

A ``railmr compare`` (``run_compare``, in this process: 3 laws + Passive On + passive-best,
2 speeds, 4 seeds = 40 runs of 10 s, analytic, a process pool of ``--workers``) into a fresh
folder per repeat, once per batch size (``run_cases``' ``batch_size``; 1 is every run alone,
as before batches; 0 leaves ``run_cases`` as it is, for a tree without the parameter),
alternated. Its aggregate rate (simulated seconds of the 40 runs per second) is set against
``workers ×`` the single-run engine rate measured in this process (``simulate`` alone, its
scenario built before the clock starts, one 10 s run of each of the comparison's modes).

Both clocks: wall seconds, and CPU seconds (this process and its pool workers, sampled with
psutil: the machine is shared, and CPU time is what a loaded machine does not inflate). The
CPU rate of the comparison is simulated seconds / (CPU seconds / workers): its rate on
``workers`` idle cores. Two spans: the whole comparison (passive-best search, runs, reports)
and its runs alone (``run_cases``). Prints the figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import tempfile
import threading
import time
from pathlib import Path

import psutil

from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

from railmr_mj.apps import compare as compare_mod  # noqa: E402
from railmr_mj.apps.compare import run_compare  # noqa: E402
from railmr_mj.apps.compare_spec import CompareSpec  # noqa: E402
from railmr_mj.apps.sweep import run_cases  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402


class CpuClock:
    """CPU seconds of this process and of its descendants (pool workers), sampled every
    ``period`` s: a worker's last sample before it exits is what it counts (≤ ``period`` lost)."""

    def __init__(self, period: float = 0.1) -> None:
        self.period, self.seen, self._stop = period, {}, threading.Event()
        self.me = psutil.Process()

    def _sample(self) -> None:
        for p in self.me.children(recursive=True):
            try:
                t = p.cpu_times()
                self.seen[p.pid] = t.user + t.system
            except psutil.Error:
                pass

    def __enter__(self) -> "CpuClock":
        self._stop.clear()
        self.seen = {}
        base = self.me.cpu_times()
        self.start_own = base.user + base.system
        self._sample()
        self.start_children = dict(self.seen)  # the forkserver, running before: its CPU since
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __exit__(self, *exc) -> None:
        self._sample()
        self._stop.set()
        self.thread.join()
        own = self.me.cpu_times()
        children = sum(v - self.start_children.get(pid, 0.0) for pid, v in self.seen.items())
        self.cpu = own.user + own.system - self.start_own + children


def engine_rate(modes: list[str], speeds: list[float], duration: float) -> tuple[float, float, dict]:
    """(wall rate, CPU rate, CPU rate per mode) of single runs: simulated s per s of simulate."""
    sim, wall, cpu, per_mode = 0.0, 0.0, 0.0, {}
    for mode in modes:
        m_sim, m_cpu = 0.0, 0.0
        for v in speeds:
            sc = RunSpec(mode=mode, speed_kmh=v, duration=duration, seed=1).scenario()
            t0, c0 = time.perf_counter(), time.process_time()
            simulate(sc)
            wall += time.perf_counter() - t0
            m_cpu += time.process_time() - c0
            m_sim += duration
        sim, cpu = sim + m_sim, cpu + m_cpu
        per_mode[mode] = m_sim / m_cpu
    return sim / wall, sim / cpu, per_mode


def one_compare(spec: CompareSpec, folder: Path, workers: int, batch_size: int) -> dict[str, float]:
    """Wall and CPU seconds of the whole comparison and of its run_cases calls."""
    spans = {"runs_wall": 0.0, "runs_cpu": 0.0}
    accepts = "batch_size" in inspect.signature(run_cases).parameters

    def timed_run_cases(*a, **kw):
        if batch_size > 0 and accepts:
            kw["batch_size"] = batch_size
        t0 = time.perf_counter()
        with CpuClock() as clock:
            report = run_cases(*a, **kw)
        spans["runs_wall"] += time.perf_counter() - t0
        spans["runs_cpu"] += clock.cpu
        return report

    compare_mod.run_cases = timed_run_cases
    try:
        t0 = time.perf_counter()
        with CpuClock() as clock:
            run_compare(spec, folder, workers=workers, progress=False, log=lambda *_: None)
        spans["wall"], spans["cpu"] = time.perf_counter() - t0, clock.cpu
    finally:
        compare_mod.run_cases = run_cases
    return spans


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", default="semiactive,skyhook,groundhook")
    ap.add_argument("--speeds", default="100,200")
    ap.add_argument("--seeds", default="1-4")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch-sizes", default="1,12", help="run_cases batch sizes (0: as run_cases is)")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args(argv)
    spec = CompareSpec.from_flags(args.controllers, speeds=args.speeds, seeds=args.seeds,
                                  duration=args.duration, engine="analytic")
    n_runs = len(spec.grid.cases()) + len(spec.grid.speeds) * len(spec.grid.seeds)  # + passive-best
    simulated = n_runs * args.duration
    sizes = [int(b) for b in args.batch_sizes.split(",")]
    speeds = list(spec.grid.speeds)
    modes = list(spec.grid.modes) + ["passive"]
    engine_rate(modes, speeds[:1], 0.5)  # warm-up: the kernels loaded from the cache
    res: dict[int, list[dict[str, float]]] = {b: [] for b in sizes}
    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            rates.append(engine_rate(modes, speeds, args.duration))
            for b in sizes:
                res[b].append(one_compare(spec, Path(tmp) / f"c{r}-{b}", args.workers, b))
    wall_rate = statistics.median(x[0] for x in rates)
    cpu_rate = statistics.median(x[1] for x in rates)
    print(f"compare of {n_runs} analytic runs of {args.duration:g} s ({', '.join(spec.controllers)}; "
          f"{len(speeds)} speeds × {len(spec.grid.seeds)} seeds), {args.workers} workers, "
          f"median of {args.repeats}")
    print(f"  single-run engine (this process, mean over the modes): {wall_rate:6.1f}× real time wall, "
          f"{cpu_rate:6.1f}× per CPU second; per mode (CPU): "
          + ", ".join(f"{m} {v:.0f}×" for m, v in rates[-1][2].items()))
    target_wall, target_cpu = args.workers * wall_rate, args.workers * cpu_rate
    for b in sizes:
        label = "as run_cases is" if b == 0 else ("every run alone" if b == 1 else f"batches of ≤ {b}")
        m = {k: statistics.median(x[k] for x in res[b]) for k in res[b][0]}
        print(f"  {label}:")
        for span, wall, cpu in (("whole compare", m["wall"], m["cpu"]), ("its runs", m["runs_wall"], m["runs_cpu"])):
            agg_wall, agg_cpu = simulated / wall, simulated / (cpu / args.workers)
            print(f"    {span:<14} {wall:6.2f} s wall ({agg_wall:6.1f}× aggregate, "
                  f"{agg_wall / target_wall:.2f} of {args.workers} × engine), {cpu:6.2f} CPU s "
                  f"({agg_cpu:6.1f}× per {args.workers} CPU, {agg_cpu / target_cpu:.2f} of {args.workers} × engine)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
