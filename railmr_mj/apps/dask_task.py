"""The functions a Dask worker runs for one sweep case or one batch of cases.

A remote worker (``--dask tcp://…``) never passes through railmr's entry points, so nothing has
pointed numba's cache at railmr's folder (:mod:`railmr_mj.numba_cache`): importing the
simulation modules there would define the kernels with numba's own cache locations and its
stale-kernel limitation. This module imports no kernel; :func:`execute_case` configures the
cache first and imports the simulation stack after.
"""

from __future__ import annotations

import importlib
from typing import Any

from railmr_mj import numba_cache

__all__ = ["execute_case", "execute_cases"]


def execute_case(case_dict: dict[str, Any]) -> dict[str, Any]:
    """``railmr_mj.apps.sweep_case.execute_case`` on a worker whose cache is configured first."""
    numba_cache.configure()  # before the kernels' modules are imported (module docstring)
    return importlib.import_module("railmr_mj.apps.sweep_case").execute_case(case_dict)


def execute_cases(case_dicts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``railmr_mj.apps.sweep_batch.execute_cases`` (a batch) on a worker whose cache is
    configured first."""
    numba_cache.configure()  # before the kernels' modules are imported (module docstring)
    return importlib.import_module("railmr_mj.apps.sweep_batch").execute_cases(case_dicts)
