"""The best viscous secondary damper: the csz that minimises the car-body Wb RMS (SI units).

A reference row of the controller benchmark (``railmr compare``): any semiactive law must be
judged against the best passive damper for the same track and speed, not only against the
paper's csz or Passive On (a damper too stiff at maximum voltage flatters every reduction).

The search is golden-section on log10(csz) over [``c_low``, ``c_high``], on the analytic engine
(the two engines agree to 1e-10 on the linear passive vehicle), mean car-body Wb RMS over the
given seeds, which should be seeds the benchmark does not evaluate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from railmr_mj.model.params import Params
from railmr_mj.sim.engines.analytic_batch import batchable, run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

__all__ = ["PassiveBest", "best_viscous_damper", "C_LOW", "C_HIGH"]

C_LOW, C_HIGH = 1.0e4, 1.0e6  # N·s/m: from a tenth to ten times the paper's 80 kN·s/m
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
CRITERION = "comfort_car_wb_rms"


@dataclass(frozen=True)
class PassiveBest:
    """The result of the search: csz (N·s/m), its mean car-body Wb RMS (m/s²), every point."""

    csz: float
    wb_rms: float
    seeds: tuple[int, ...]
    evaluations: tuple[tuple[float, float], ...]  # (csz N·s/m, mean Wb RMS m/s²)
    at_bound: bool  # the optimum is at an end of the interval (widen it)

    def to_dict(self) -> dict:
        return {"csz": self.csz, "wb_rms": self.wb_rms, "seeds": list(self.seeds),
                "evaluations": [list(e) for e in self.evaluations], "at_bound": self.at_bound}


def _wb_rms(base: RunSpec, params: Params, csz: float, seeds: Sequence[int]) -> float:
    p = params.replace("vehicle", csz=csz)
    specs = [RunSpec(mode="passive", track=base.track, level=base.level, speed_kmh=None,
                     seed=seed, duration=base.duration, engine="analytic", dt=base.dt,
                     settle=base.settle, wheelset_input=base.wheelset_input) for seed in seeds]
    scenarios = [spec.scenario(p) for spec in specs]
    # The seeds of a candidate in one batch (bit for bit the single runs, tests/test_batch.py).
    if len(scenarios) > 1 and all(batchable(sc) for sc in scenarios):
        results = run_batch(scenarios)
    else:
        results = [simulate(sc, engine="analytic") for sc in scenarios]
    values = [res.metrics(spec.t_start)[CRITERION] for spec, res in zip(specs, results)]
    return float(np.mean(values))


def best_viscous_damper(base: RunSpec, params: Params, seeds: Sequence[int],
                        c_low: float = C_LOW, c_high: float = C_HIGH,
                        iterations: int = 14) -> PassiveBest:
    """Golden-section search for csz on the track, level, speed (``params``' V), duration and
    step of ``base``; 14 iterations bracket log10(csz) to 0.6 % of the interval (±3 % in csz)."""
    if not 0 < c_low < c_high:
        raise ValueError(f"need 0 < c_low < c_high N·s/m, got {c_low}, {c_high}")
    evals: dict[float, float] = {}

    def f(log_c: float) -> float:
        c = 10.0**log_c
        if c not in evals:
            evals[c] = _wb_rms(base, params, c, seeds)
        return evals[c]

    a, b = math.log10(c_low), math.log10(c_high)
    x1, x2 = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    for _ in range(iterations):
        if f(x1) < f(x2):
            b, x2 = x2, x1
            x1 = b - GOLDEN * (b - a)
        else:
            a, x1 = x1, x2
            x2 = a + GOLDEN * (b - a)
    c_best = min(evals, key=evals.get)
    span = math.log10(c_high) - math.log10(c_low)
    at_bound = min(abs(math.log10(c_best) - math.log10(c_low)),
                   abs(math.log10(c_best) - math.log10(c_high))) < 0.02 * span
    return PassiveBest(csz=c_best, wb_rms=evals[c_best], seeds=tuple(seeds),
                       evaluations=tuple(sorted(evals.items())), at_bound=at_bound)
