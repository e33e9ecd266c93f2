"""railmr: railway vehicle with semiactive MR dampers (Liao & Wang 2003).

The Python API a notebook reaches for first::

    import railmr_mj as rm
    res = rm.simulate(rm.RunSpec(mode="semiactive", track="fra6", duration=10.0))
    res.metrics(t_start=1.0)          # every registered metric, SI units (rm.metric_units())
    df = rm.sweep("study", modes="passive,skyhook", seeds="1-3")  # a pandas DataFrame, one row per run
    df = rm.load_results("study")     # the same, from a sweep's or a comparison's folder

``simulate`` takes a :class:`RunSpec` (or an engine-level ``Scenario``) and returns a
``Result`` (time series, SI). The names below are loaded on first use (PEP 562), so importing a
submodule such as ``railmr_mj.model.params`` does not import the whole simulation stack.

numba's cache folder (:mod:`railmr_mj.numba_cache`) is configured by these entry points, just
before they import the modules that define kernels, never by importing a module. Code that
imports the simulation modules directly calls ``railmr_mj.numba_cache.configure()`` first.
"""

from __future__ import annotations

import dataclasses
import importlib

from railmr_mj import defaults, numba_cache
from railmr_mj._version import __version__ as __version__  # pyproject.toml reads it too

_API = {
    "RunSpec": "railmr_mj.sim.runspec",
    "Scenario": "railmr_mj.sim.scenario",
    "Result": "railmr_mj.sim.scenario",
    "SimulationDiverged": "railmr_mj.sim.scenario",
    "SettleWarning": "railmr_mj.sim.bounds",
    "METRICS": "railmr_mj.analysis.metrics",
    "register_metric": "railmr_mj.analysis.metrics",
    "metric_units": "railmr_mj.analysis.metrics",
    "psd": "railmr_mj.analysis.metrics",
    "rms_table": "railmr_mj.analysis.metrics",
    "comfort_of": "railmr_mj.analysis.comfort",
    "comfort_indices": "railmr_mj.analysis.comfort",
    "sperling_wz": "railmr_mj.analysis.comfort",
    "DEVICES": "railmr_mj.sim.devices",
    "ENGINES": "railmr_mj.sim.engines",
    "load_params": "railmr_mj.model.params",
    "load_results": "railmr_mj.apps.results_frame",
    "sweep": "railmr_mj.apps.study",
    "compare": "railmr_mj.apps.study",
    "parse_level": "railmr_mj.model.track_level",
    "TrackLevel": "railmr_mj.model.track_level",
}
__all__ = ["simulate", *_API]


def simulate(run, engine: str | None = None, progress: bool = False):
    """Simulate a :class:`RunSpec` (on its engine) or a ``Scenario`` (on ``engine``, default
    analytic) and return the ``Result``; a RunSpec's Result carries it resolved
    (``Result.spec``: the level's factor, the device and every default filled; ``RunSpec.track_level()``
    labels the level in both forms). A RunSpec shorter than twice its settle time warns with
    :class:`SettleWarning` (its metrics start at half the run), as ``railmr run`` does."""
    numba_cache.configure()  # before the kernels' modules are imported (numba_cache docstring)
    runspec = importlib.import_module("railmr_mj.sim.runspec")
    sim = importlib.import_module("railmr_mj.sim.simulate")
    if isinstance(run, runspec.RunSpec):
        params = run.load_params()
        result = sim.simulate(run.scenario(params), engine=engine or run.engine, progress=progress)
        # The run as resolved (level factor, device, speed): what produced these numbers.
        result.spec = run.resolved(params)
        if engine is not None:
            result.spec = dataclasses.replace(result.spec, engine=engine)
        importlib.import_module("railmr_mj.sim.bounds").warn_settle(run.duration, run.settle)
        return result
    return sim.simulate(run, engine=engine or defaults.ENGINE, progress=progress)


def __dir__() -> list[str]:
    """The lazy names too, so tab completion and ``dir(railmr_mj)`` show the whole API."""
    return sorted(set(globals()) | set(_API))


def __getattr__(name: str):
    if name in _API:
        numba_cache.configure()  # before the kernels' modules are imported (numba_cache docstring)
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'railmr_mj' has no attribute {name!r}")
