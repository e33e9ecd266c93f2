"""Shared fixtures: the paper vehicle's parameters (immutable, so one per session), and through
the plugin tests/artefacts.py the expensive artefacts every test run computes once."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from hostile import Runner

from railmr_mj import numba_cache
from railmr_mj.model.params import Params, default_params

numba_cache.configure()  # before any test module imports a kernel (railmr_mj/numba_cache.py)

from railmr_mj.apps import precompile  # noqa: E402 (after configure: it imports the kernels)

# Loaded after this module, so after configure(): its imports reach the kernels.
pytest_plugins = ("artefacts",)


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session: pytest.Session) -> None:
    """On a cold cache, compile every kernel once before pytest-xdist starts its workers:
    otherwise each worker compiles all of them itself (about a minute each), and two writers of
    one kernel's cache index can lose each other's entries (railmr_mj/apps/precompile.py)."""
    if hasattr(session.config, "workerinput") or numba_cache.is_warm():
        return  # a worker (the controller did it), or nothing to do
    print(f"\n{precompile.NOTICE}", file=sys.stderr, flush=True)
    seconds = precompile.compile_kernels()
    print(f"railmr: kernels compiled in {seconds:.0f} s", file=sys.stderr, flush=True)


@pytest.fixture(scope="session")
def p() -> Params:
    """The paper vehicle (railmr_mj/model/data/liao_wang_2003.toml), SI units."""
    return default_params()


@pytest.fixture(scope="session")
def warm_railmr(tmp_path_factory):
    """``railmr argv…`` in a process forked from one warm server (tests/hostile.py ``Runner``):
    a command's own exit code, stdout and stderr without a fresh interpreter's ~2 s of imports."""
    runner = Runner(tmp_path_factory.mktemp("warm_railmr"))
    yield runner
    runner.close()


@pytest.fixture
def railmr_cli(warm_railmr):
    """``railmr args…`` in the working folder (:func:`warm_railmr`), as a
    ``subprocess.CompletedProcess``: its returncode, stdout and stderr."""
    def run(*args) -> subprocess.CompletedProcess:
        proc = warm_railmr(*map(str, args), cwd=os.getcwd())
        return subprocess.CompletedProcess(args, proc.rc, proc.out, proc.err)
    return run
