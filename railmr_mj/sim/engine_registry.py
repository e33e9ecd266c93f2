"""The engine contract and its registry: a Scenario goes in, a Result comes out.

An engine is a function ``run(scenario, progress=False) -> Result`` registered with
:func:`register_engine`; ``railmr_mj.sim.engines`` imports the built-in ones. The command line's
``--engine`` choices, the sweep's validation and ``railmr validate`` read :data:`ENGINES`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from railmr_mj.messages import unknown_name
from railmr_mj.sim.scenario import Result, Scenario

__all__ = ["Engine", "EngineEntry", "ENGINES", "register_engine", "get_engine", "engines_for",
           "check_engine_model"]


class Engine(Protocol):
    def __call__(self, sc: Scenario, progress: bool = False) -> Result:
        """Simulate ``sc`` (SI units throughout)."""


@dataclass(frozen=True)
class EngineEntry:
    """A registered engine; ``models`` the values of ``Scenario.model`` it runs."""

    name: str
    run: Engine
    description: str
    models: tuple[str, ...] = ("vertical",)


ENGINES: dict[str, EngineEntry] = {}


def register_engine(name: str, description: str, models: tuple[str, ...] = ("vertical",)):
    """Decorator: register an engine's ``run`` function under ``name``, for the vehicle models
    ``models`` (``Scenario.model`` values; default the 9-DOF vertical one only)."""
    def wrap(run: Engine) -> Engine:
        if name in ENGINES:
            raise ValueError(f"engine {name!r} is registered already")
        ENGINES[name] = EngineEntry(name, run, description, tuple(models))
        return run
    return wrap


def engines_for(model: str) -> tuple[str, ...]:
    """The engines that run the vehicle model ``model``."""
    return tuple(n for n, e in ENGINES.items() if model in e.models)


def check_engine_model(engine: str, model: str) -> None:
    """ValueError (one line) unless ``engine`` runs the vehicle model ``model``."""
    if model not in get_engine(engine).models:
        raise ValueError(f"model {model!r} runs on the engines {', '.join(engines_for(model))}, "
                         f"not {engine!r}")


def get_engine(name: str) -> EngineEntry:
    if name not in ENGINES:
        raise ValueError(unknown_name("engine", name, ENGINES))
    return ENGINES[name]
