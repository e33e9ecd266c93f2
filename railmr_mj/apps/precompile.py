"""Compile every kernel into numba's cache ahead of first use: ``railmr compile``.

numba compiles a kernel the first time it is called and keeps the machine code in the cache
folder of :mod:`railmr_mj.numba_cache`; a cold cache costs about a minute on the first run after
an install. ``make`` runs this once after
installing, the test suite before its workers start, and the ``railmr`` command line tells the
user when a command is about to pay for it (:func:`first_use_notice`).

Compiling means running each registered mode for a fraction of a second on each engine (a call
compiles the kernel for exactly the argument types a run passes), in this process by default:
numba's cache index is not safe for two processes adding overloads of one kernel at once (each
rewrites the index file, and one's entries can be lost, to be compiled again later), and two
processes gained little (the kernels they share compile twice). ``jobs`` > 1 runs on that many
processes, the two slowest law families first, one each. Measured on the 2-core machine: 76 s
in one process for the 50 warm runs.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Callable, TextIO

from controllers import lateral_laws
from controllers.registry import MODES, modes_for
from railmr_mj import numba_cache
from railmr_mj.analysis import running_metrics
from railmr_mj.model import damper_replay
from railmr_mj.model.dampers import library as damper_library
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.engines.analytic_batch import run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Result
from railmr_mj.sim.simulate import simulate

__all__ = ["PATHS", "WarmRun", "warm_runs", "warm_results", "compile_kernels", "first_use_notice", "NOTICE"]

NOTICE = "railmr: compiling kernels, once per install (~80 s; `railmr compile` does it ahead)"
_FIRST = ("semiactive", "skyhook")  # the slowest law families to compile (module docstring)
_WARM_DURATION = 0.3  # s: long enough to pass the control period and the metrics' settle time
_WARM_SETTLE = 0.1  # s
_WARM_NOISE = 0.01  # m/s²: any non-zero sensor noise sends the control step through the port


# How a warm run calls its kernels: the engine's compiled loop; the control step called from
# the control port (with sensor noise); the controller's Python ``step`` calling its law kernel
# (``Scenario(compiled_control=False)``); the batched analytic engine (analytic_batch).
PATHS = ("compiled", "port", "python", "batch", "full")
_FULL_MODE = {"analytic": "lateral-skyhook", "mujoco": "passive-on"}  # the warm full runs' modes


@dataclass(frozen=True)
class WarmRun:
    """One short run that compiles the kernels of ``mode`` on ``engine`` along ``path``
    (:data:`PATHS`)."""

    engine: str
    mode: str
    path: str = "compiled"

    def label(self) -> str:
        return f"{self.engine}{'' if self.path == 'compiled' else ' ' + self.path} {self.mode}"


def warm_runs(modes: list[str], engines: list[str]) -> list[WarmRun]:
    """The runs that compile every kernel: each mode on each engine, the slowest first
    (``_FIRST``); each controlled mode through the port and through its Python ``step`` (each a
    compilation of its own, the same on either engine); one batched passive run."""
    first = [m for m in _FIRST if m in modes]
    ordered = first + [m for m in modes if m not in first]
    runs = [WarmRun(e, m) for e in engines for m in first]  # one family per process at a time
    runs += [WarmRun(e, m) for m in ordered[len(first):] for e in engines]
    controlled = [m for m in ordered if MODES[m].factory is not None]
    runs += [WarmRun(engines[0], m, path) for path in ("port", "python") for m in controlled]
    runs += [WarmRun(engines[0], "passive", "batch")]
    # The full vehicle's own kernels: the lateral devices' compiled segment (a lateral law) and,
    # on MuJoCo, the compiled creep callback.
    return runs + [WarmRun(e, _FULL_MODE[e], "full") for e in engines if e in _FULL_MODE]


def warm_results(run: WarmRun) -> list[Result]:
    """Simulate ``run`` for a fraction of a second on its engine, and its metrics: every kernel
    it calls compiles (or loads from the cache)."""
    spec = RunSpec(mode=run.mode, track="fra5", duration=_WARM_DURATION, settle=_WARM_SETTLE,
                   engine=run.engine, sensor_noise=_WARM_NOISE if run.path == "port" else 0.0,
                   model="full" if run.path == "full" else "vertical")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a run this short is meant to be short
        scenario = spec.scenario()
        if run.path == "python":
            scenario = dataclasses.replace(scenario, compiled_control=False)
        results = (run_batch([scenario, scenario]) if run.path == "batch"
                   else [simulate(scenario, engine=run.engine)])
        if run.path == "batch":  # the opt-in vectorized path's kernel (any fixed voltage: one compile)
            run_batch([scenario, scenario], path="vectorized")
        for res in results:
            res.metrics(t_start=_WARM_SETTLE)  # the comfort filters' kernels
    return results


def _run_one(run: WarmRun) -> float:
    """:func:`warm_results` of ``run``, its wall time (s). With several jobs it runs in a spawned
    process, which inherits the configured cache folder (NUMBA_CACHE_DIR)."""
    t0 = time.perf_counter()
    warm_results(run)
    return time.perf_counter() - t0


def compile_kernels(jobs: int | None = None, progress: Callable[[str], None] | None = None,
                    force: bool = False) -> float:
    """Compile every kernel into the cache (module docstring) on ``jobs`` processes (default 1:
    this one), reporting each finished run to ``progress``; skipped
    when the cache is already warm (``numba_cache.is_warm``) unless ``force``. Returns the wall
    time (s)."""
    numba_cache.configure()
    if numba_cache.is_warm() and not force:
        return 0.0
    t0 = time.perf_counter()
    runs = warm_runs(list(modes_for("vertical")), list(ENGINES))  # the lateral modes' kernels are these
    jobs = max(1, min(jobs or 1, len(runs)))
    if jobs == 1:
        for i, run in enumerate(runs, 1):
            seconds = _run_one(run)
            if progress is not None:
                progress(f"[{i}/{len(runs)}] {run.label()} {seconds:.1f} s")
    else:
        _compile_on_processes(runs, jobs, progress)
    damper_library.warm()  # the damper models' own entry points (tests, demonstration, fits)
    damper_replay.warm()  # the identification's replay of a record (railmr damper fit)
    running_metrics.warm()  # the chunked runs' carried filters (railmr run --chunk)
    lateral_laws.warm()  # a lateral law object's own step (the engine's is in the full run)
    numba_cache.mark_warm()
    return time.perf_counter() - t0


def _compile_on_processes(runs: list[WarmRun], jobs: int,
                          progress: Callable[[str], None] | None) -> None:
    context = multiprocessing.get_context("spawn")  # fresh processes: no inherited numba state
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=context) as pool:
        futures = {pool.submit(_run_one, r): r for r in runs}
        for i, done in enumerate(concurrent.futures.as_completed(futures), 1):
            seconds = done.result()
            if progress is not None:
                progress(f"[{i}/{len(runs)}] {futures[done].label()} {seconds:.1f} s")


def first_use_notice(stream: TextIO | None = None) -> None:
    """Say in one line (on ``stream``, default stderr) that this command compiles the kernels
    first, when the cache is cold."""
    if not numba_cache.is_warm():
        print(NOTICE, file=sys.stderr if stream is None else stream, flush=True)
