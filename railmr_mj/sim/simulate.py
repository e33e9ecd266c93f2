"""Run a Scenario on a registered engine: the one entry point of every run."""

from __future__ import annotations

from railmr_mj.sim.engines import get_engine
from railmr_mj.sim.scenario import Result, Scenario

__all__ = ["simulate"]


def simulate(scenario: Scenario, engine: str = "analytic", progress: bool = False) -> Result:
    """Run ``scenario`` on ``engine`` (a name of ``railmr_mj.sim.engines.ENGINES``)."""
    return get_engine(engine).run(scenario, progress=progress)
