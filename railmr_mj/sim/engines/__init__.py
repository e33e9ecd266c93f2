"""The built-in engines; importing this package registers them (``ENGINES``)."""

from railmr_mj.sim.engine_registry import ENGINES, get_engine, register_engine
from railmr_mj.sim.engines import analytic, mujoco

__all__ = ["ENGINES", "get_engine", "register_engine", "analytic", "mujoco"]
