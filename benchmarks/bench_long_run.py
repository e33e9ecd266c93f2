"""Long runs (issue 27 item 4): a chunked run's speed against its engine's, its peak memory, and
a 10 s run's output write against its simulation.

Prints its figures; nothing here is asserted. Run: `make bench` or
`.venv/bin/python benchmarks/bench_long_run.py [--duration 600] [--hour] [--repeats 5]`.

1. **Output of a 10 s run** (Passive On, FRA 6, the default dt): the engine's time
   (``Result.wall_time``) and the time ``railmr run --out`` spends writing timeseries.npz and
   summary.json (``cli._write_run``: stored npz, read back and checked), and for comparison the
   zlib archive it wrote before (``np.savez_compressed`` through the same atomic write); medians.
2. **A long run in chunks** (``railmr run --chunk 10 --out``'s path: ``apps/long_run.run_long``),
   each case in a fresh process so its peak RSS (``ru_maxrss``) is its own: the engine's time
   inside the run (the chunks' stepping and outputs, ``Chunk.engine_time``), the whole run's
   time (engine + incremental metrics + timeseries.arrow written and checked), their ratio
   (the run's speed as a share of its engine's, both measured in that one run), the
   scenario's build time (the random track) and the process's peak RSS. Cases: FRA 6 with the
   series at full rate and decimated by 20, the periodic track (no track arrays), and the
   whole-array run (``simulate`` + ``Result.metrics``) of 60 s for its memory per step.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

import numpy as np  # noqa: E402

from railmr_mj import atomic_io  # noqa: E402
from railmr_mj.apps import cli  # noqa: E402
from railmr_mj.apps.long_run import run_long  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402

CHUNK = 10.0  # s of simulated time per chunk (railmr run --chunk 10)


def output_write(repeats: int) -> None:
    spec = RunSpec(mode="passive-on", duration=10.0)
    params = spec.load_params()
    sc = spec.scenario(params)
    simulate(sc)  # warm-up
    sims, writes, zlib = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            res = simulate(sc)
            report = cli.run_report(spec, res, params)
            sims.append(res.wall_time)
            t0 = time.perf_counter()
            cli._write_run(Path(tmp), res, report)
            writes.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            buf = io.BytesIO()
            np.savez_compressed(buf, **cli._series(res))
            atomic_io.write_bytes(Path(tmp) / "zlib.npz", buf.getvalue())
            zlib.append(time.perf_counter() - t0)
        size = (Path(tmp) / "timeseries.npz").stat().st_size / 1e6
        zsize = (Path(tmp) / "zlib.npz").stat().st_size / 1e6
    sim, write, z = (statistics.median(v) for v in (sims, writes, zlib))
    print(f"10 s Passive On, median of {repeats}: simulation {sim:.3f} s; run --out writes "
          f"timeseries.npz (stored, {size:.1f} MB) + summary.json in {write:.3f} s = "
          f"{100 * write / sim:.0f} % of the simulation (target <= 20 %); the zlib archive of "
          f"before ({zsize:.1f} MB, without its np.load check): {z:.3f} s = {100 * z / sim:.0f} %")


def child(duration: float, track: str, out: str, decimate: int, whole: bool) -> None:
    """One case in this process: JSON on stdout."""
    import resource

    t0 = time.perf_counter()
    spec = RunSpec(mode="passive-on", duration=duration, track=track)
    sc = spec.scenario(spec.load_params())
    built = time.perf_counter() - t0
    warm = RunSpec(mode="passive-on", duration=0.5, track=track)
    run_long(warm.scenario(warm.load_params()), 0.1, 0.2)  # kernels loaded before the clock
    t0 = time.perf_counter()
    if whole:
        res = simulate(sc)
        res.metrics(spec.t_start)
        engine = res.wall_time
    else:
        run = run_long(sc, spec.t_start, CHUNK, Path(out) if out != "-" else None, decimate)
        engine = run.last.wall_time
    total = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    print(json.dumps({"engine_s": engine, "run_s": total, "build_s": built, "rss_mb": rss}))


def case(label: str, duration: float, track: str, out: str, decimate: int = 1, whole: bool = False) -> None:
    cmd = [sys.executable, __file__, "--child", str(duration), track, out, str(decimate)] + (["--whole"] if whole else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ})
    if proc.returncode != 0:
        print(f"{label}: failed: {proc.stderr.strip().splitlines()[-1:]}")
        return
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    share = r["engine_s"] / r["run_s"]
    print(f"{label}: {duration:g} s simulated; engine {r['engine_s']:.1f} s ({duration / r['engine_s']:.0f}x real "
          f"time), whole run {r['run_s']:.1f} s ({duration / r['run_s']:.0f}x): {100 * share:.0f} % of the "
          f"engine's speed (target >= 80 %); scenario built in {r['build_s']:.1f} s; peak RSS "
          f"{r['rss_mb']:.0f} MB (target <= 400 MB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="s of the long runs (default 600)")
    ap.add_argument("--hour", action="store_true", help="the long runs last 3600 s")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--child", nargs=4, metavar=("DURATION", "TRACK", "OUT", "DECIMATE"), help=argparse.SUPPRESS)
    ap.add_argument("--whole", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        d, track, out, dec = args.child
        child(float(d), track, out, int(dec), args.whole)
        return
    duration = 3600.0 if args.hour else args.duration
    output_write(args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        case("chunked, FRA 6, series at full rate", duration, "fra6", tmp)
        case("chunked, FRA 6, series decimated by 20", duration, "fra6", tmp, 20)
        case("chunked, periodic track, series at full rate", duration, "periodic", tmp)
        case("chunked, FRA 6, no series (metrics only)", duration, "fra6", "-")
    case("whole-array run (simulate + metrics), FRA 6", 60.0, "fra6", "-", whole=True)


if __name__ == "__main__":
    main()
