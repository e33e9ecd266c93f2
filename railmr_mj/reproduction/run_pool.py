"""The reproduction's independent runs, over a process pool: same numbers, less wall time.

A :class:`RunJob` names one run completely (parameters, controller by name, track by its
recipe, duration, engine, step), so a worker process rebuilds it exactly: the random track from
its seed, a fresh controller from the registry. :class:`RunPool` maps jobs to Results in job
order; with one worker (or one job) it runs them in this process. Each run is deterministic, so
the results are bit for bit those of the sequential loop (``tests/test_golden.py``).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections import deque
from dataclasses import dataclass
from typing import Callable, Generic, Iterator, Sequence, TypeVar

from controllers.comfort_lqg import ComfortLQGController
from controllers.lqg import LQGController
from controllers.registry import MODES
from controllers.true_state_lqr import TrueStateLQG
from railmr_mj import forkserver
from railmr_mj.model.params import Params
from railmr_mj.model.track import periodic_profile, random_track_for_run
from railmr_mj.reproduction.investigation import InitialEstimate
from railmr_mj.reproduction.results import ORACLE_COMFORT, ORACLE_PAPER
from railmr_mj.reproduction.rows import make_row_controller
from railmr_mj.sim.scenario import Result, Scenario
from railmr_mj.sim.simulate import simulate

__all__ = ["RunJob", "RunPool", "Deferred", "run_job", "RandomTrack", "PERIODIC"]

# The true-state LQGs of the investigation (bounds): their controller class, stepped at the engine dt.
_ORACLES = {ORACLE_PAPER: LQGController, ORACLE_COMFORT: ComfortLQGController}
PERIODIC = ("periodic",)
T = TypeVar("T")


@dataclass(frozen=True)
class RandomTrack:
    """A random track by its recipe: spectrum, length in time (s) at the vehicle's V, seed, level."""

    spectrum: str
    duration: float
    seed: int
    level: float


@dataclass(frozen=True)
class RunJob:
    """One run: ``controller`` is a registry mode name or one of the investigation's oracles;
    ``x0`` (18 floats), when given, starts that controller's estimate there instead of at 0
    (``investigation.InitialEstimate``)."""

    params: Params
    controller: str
    track: RandomTrack | tuple
    duration: float
    engine: str
    dt: float
    x0: tuple[float, ...] | None = None


def _profile(job: RunJob):
    if job.track == PERIODIC:
        return periodic_profile(job.params.periodic_track)
    t = job.track
    return random_track_for_run(t.spectrum, t.duration, job.params.vehicle, seed=t.seed, level=t.level)


def run_job(job: RunJob) -> Result:
    """Simulate ``job`` (in whichever process calls it)."""
    if job.controller in _ORACLES:
        controller, mode = TrueStateLQG(_ORACLES[job.controller](job.params, dt=job.dt)), "controlled"
    else:
        entry = MODES[job.controller]
        mode = entry.scenario_mode
        controller = make_row_controller(job.controller, job.params) if entry.factory is not None else None
        if job.x0 is not None:
            controller, mode = InitialEstimate(controller, job.x0), "controlled"
    sc = Scenario(params=job.params, profile=_profile(job), duration=job.duration, mode=mode,
                  controller=controller, dt=job.dt)
    return simulate(sc, engine=job.engine)


class Deferred(Generic[T]):
    """A call of the one-process pool, made on the first ``result()`` (the Future's method:
    later calls give the same value, or raise the same error)."""

    def __init__(self, fn: Callable[..., T], args: tuple) -> None:
        self._call: tuple | None = (fn, args)
        self._value: T | None = None
        self._error: BaseException | None = None

    def result(self) -> T:
        if self._call is not None:
            fn, args = self._call
            self._call = None
            try:
                self._value = fn(*args)
            except Exception as e:
                self._error = e
        if self._error is not None:
            raise self._error
        return self._value


def _in_order(futures: deque) -> Iterator:
    """The futures' results in order, each future dropped once read (its Result with it)."""
    while futures:
        yield futures.popleft().result()


class RunPool:
    """``with RunPool(workers) as pool: pool.map(jobs)``; workers None = every core.

    ``prefetch(jobs)`` queues runs ahead of the stage that needs them, so the workers go on
    while this process summarises the previous stage; ``map`` then takes the queued run of an
    equal job instead of starting it again. With one worker both run in this process, in
    ``map``'s order. Either way the results are those of the sequential loop.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, int(os.cpu_count() or 1) if workers is None else int(workers))
        self._pool: cf.ProcessPoolExecutor | None = None
        self._queued: dict[RunJob, list[cf.Future]] = {}

    def __enter__(self) -> "RunPool":
        if self.workers > 1:
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=forkserver.context())
        return self

    def __exit__(self, *exc) -> None:
        self._queued.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=exc[0] is not None)

    def prefetch(self, jobs: Sequence[RunJob]) -> None:
        """Queue ``jobs`` on the workers now (nothing with one worker)."""
        if self._pool is not None:
            for j in jobs:
                self._queued.setdefault(j, []).append(self._pool.submit(run_job, j))

    def call(self, fn: Callable[..., T], *args) -> "cf.Future[T] | Deferred[T]":
        """``fn(*args)`` on a worker, behind the queued runs (``fn`` and ``args`` picklable;
        ``fn`` pure); with one worker, a :class:`Deferred` that calls it here on ``result()``."""
        return Deferred(fn, args) if self._pool is None else self._pool.submit(fn, *args)

    def map(self, jobs: Sequence[RunJob]) -> Iterator[Result]:
        """Results in the order of ``jobs``, each as soon as it is there. With workers every job
        is queued by this call and each result is let go once read; in one process each job runs
        when its result is read."""
        if self._pool is None or (len(jobs) < 2 and not any(j in self._queued for j in jobs)):
            return (run_job(j) for j in jobs)
        return _in_order(deque(self._take(j) for j in jobs))

    def _take(self, job: RunJob) -> cf.Future:
        queued = self._queued.get(job)
        if not queued:
            return self._pool.submit(run_job, job)
        future = queued.pop(0)
        if not queued:
            del self._queued[job]
        return future
