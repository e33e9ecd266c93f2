"""Run a Scenario on a registered engine: the one entry point of every run."""

from __future__ import annotations

from railmr_mj.sim.engine_registry import check_engine_model
from railmr_mj.sim.engines import get_engine
from railmr_mj.sim.scenario import Result, Scenario

__all__ = ["simulate"]


def simulate(scenario: Scenario, engine: str = "analytic", progress: bool = False) -> Result:
    """Run ``scenario`` on ``engine`` (a name of ``railmr_mj.sim.engines.ENGINES``); an engine
    that does not run ``Scenario.model`` (its registered ``models``) is a ValueError, one line."""
    check_engine_model(engine, scenario.model)
    return get_engine(engine).run(scenario, progress=progress)
