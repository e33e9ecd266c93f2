"""Choose the gains of the velocity-feedback laws on held-out seeds (docs/model.md §5.10).

    python benchmarks/tune_laws.py [--seeds 101,102] [--duration 10] [--workers N]

For each law, a grid over its gain (the others at their shipped values), analytic engine, FRA
class 6 at the paper level, 200 km/h; the criterion is the car-body Wb RMS, mean over the
seeds. Seeds 101 and 102 are not evaluated by ``railmr compare``'s default seeds nor by the
reproduction (1–5), so the benchmark does not see the data the gains were chosen on. Prints
the grid and the best value; the shipped ``[semiactive_laws]`` values come from its output.
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

from railmr_mj.model.params import default_params  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402

GRIDS = {  # law: (gain key, values)
    "skyhook": ("c_sky", (1e4, 2e4, 4e4, 8e4, 1.6e5, 3.2e5)),
    "skyhook-continuous": ("c_sky", (1e4, 2e4, 4e4, 8e4, 1.6e5, 3.2e5)),
    "groundhook": ("c_ground", (1e4, 2e4, 4e4, 8e4, 1.6e5)),
    "hybrid": ("hybrid_alpha", (0.25, 0.5, 0.75, 0.9, 0.97)),
    "modal-skyhook": ("c_bounce", (6e4, 1.2e5, 2.4e5, 4.8e5, 9.6e5)),
}


def _run(job: tuple[str, str, float, int, float]) -> float:
    law, key, value, seed, duration = job
    params = default_params().replace("semiactive_laws", **{key: value})
    if law == "modal-skyhook":  # one scale for the three modal gains: pitch, roll by the
        scale = value / default_params().semiactive_laws.c_bounce  # car-body inertia ratios
        g = default_params().semiactive_laws
        params = params.replace("semiactive_laws", c_pitch=g.c_pitch * scale, c_roll=g.c_roll * scale)
    spec = RunSpec(mode=law, seed=seed, duration=duration, engine="analytic")
    res = simulate(spec.scenario(params), engine="analytic")
    return res.metrics(spec.t_start)["comfort_car_wb_rms"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="101,102")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(law, key, v, s, args.duration) for law, (key, values) in GRIDS.items()
            for v, s in itertools.product(values, seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        wb = dict(zip(jobs, pool.map(_run, jobs)))
    for law, (key, values) in GRIDS.items():
        means = [np.mean([wb[(law, key, v, s, args.duration)] for s in seeds]) for v in values]
        cells = "  ".join(f"{v:g}: {1e3 * m:.4f}" for v, m in zip(values, means))
        print(f"{law:<20} {key:<13} {cells}   best {values[int(np.argmin(means))]:g}")
    print(f"(car-body Wb RMS, 10⁻³ m/s², mean over seeds {seeds}, {args.duration:g} s, fra6 paper "
          "level, 200 km/h, analytic engine)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
