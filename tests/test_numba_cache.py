"""numba's cache folder follows the kernel sources (``railmr_mj/numba_cache.py``).

numba re-compiles a cached kernel only when its own file changes; railmr keeps the cache in a
folder named by a hash of every kernel file, so a change to any of them (or to a kernel another
kernel calls) cannot load stale machine code. These tests check the folder and the rule that
makes the hash complete: kernels read no module-level constant of a file outside the hash.
"""

from __future__ import annotations

import ast
import importlib
import os
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import numba
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

from railmr_mj import numba_cache

ROOT = Path(__file__).resolve().parents[1]


def _tree(tmp_path: Path) -> Path:
    pkg = tmp_path / "railmr_mj"
    pkg.mkdir()
    (pkg / "kernel.py").write_text("from numba import njit\n\n\n@njit\ndef f(x):\n    return x\n")
    (pkg / "plot.py").write_text("import numpy as np\n")
    return pkg


def test_hash_follows_kernel_files_only(tmp_path):
    pkg = _tree(tmp_path)
    h0 = numba_cache.source_hash([pkg])
    assert [p.name for p in numba_cache.kernel_sources([pkg])] == ["kernel.py"]
    (pkg / "plot.py").write_text("import numpy as np  # edited\n")
    assert numba_cache.source_hash([pkg]) == h0  # a file without kernels: same cache
    (pkg / "kernel.py").write_text("from numba import njit\n\n\n@njit\ndef f(x):\n    return 2 * x\n")
    assert numba_cache.source_hash([pkg]) != h0


def test_kernels_cache_in_the_hashed_folder():
    folder = Path(os.environ["NUMBA_CACHE_DIR"])
    assert folder.name == f"railmr-{numba_cache.source_hash()}" and folder.is_dir()
    assert numba.config.CACHE_DIR == str(folder) and numba_cache.configure() == folder  # idempotent
    from railmr_mj.model.mr_damper import spencer_force
    assert Path(spencer_force._cache._cache_path).is_relative_to(folder)


_PARENT_AND_CHILD = (
    "import os, subprocess, sys; import railmr_mj as rm; rm.Scenario; "
    "print(os.environ['NUMBA_CACHE_DIR'], flush=True); "
    "subprocess.run([sys.executable, '-c', 'import os; from railmr_mj import numba_cache; "
    "numba_cache.configure(); print(os.environ[\"NUMBA_CACHE_DIR\"])'])")


def _fresh_env(**env: str) -> dict[str, str]:
    """This process's environment without its cache choice, plus ``env``."""
    base = {k: v for k, v in os.environ.items()
            if k not in (numba_cache.BASE_VARIABLE, "NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return {**base, **env}


def _python(code: str, **env: str) -> str:
    """stdout of ``python -c code`` in a fresh environment (:func:`_fresh_env`)."""
    return subprocess.run([sys.executable, "-c", code], env=_fresh_env(**env), cwd=ROOT,
                          capture_output=True, text=True, check=True).stdout


def _folders(**env: str) -> list[Path]:
    """The cache folder of a fresh process (set by the public API) and of its child (by an
    explicit configure()), with ``env``."""
    return [Path(p) for p in _python(_PARENT_AND_CHILD, **env).split()]


# Where the kernel of mr_damper.py (imported by every engine) caches, and NUMBA_CACHE_DIR.
_WHERE = ("import os, sys; k = sys.modules['railmr_mj.model.mr_damper'].spencer_force; "
          "print(k._cache._cache_path); print(os.environ.get('NUMBA_CACHE_DIR', '-'))")


@pytest.mark.slow
def test_importing_railmr_changes_no_environment(tmp_path):
    """No import side effect: importing the packages and the kernels leaves NUMBA_CACHE_DIR and
    numba's own cache choice alone (numba's default: next to the source)."""
    out = _python("import controllers, railmr_mj, controllers.registry, railmr_mj.sim.simulate; "
                  + _WHERE, XDG_CACHE_HOME=str(tmp_path)).split()
    assert out[1] == "-" and not Path(out[0]).is_relative_to(tmp_path)


@pytest.mark.slow
def test_the_public_api_configures_before_it_imports_kernels(tmp_path):
    out = _python("import railmr_mj as rm; rm.ENGINES; " + _WHERE, XDG_CACHE_HOME=str(tmp_path))
    cache, folder = map(Path, out.split())
    assert folder == tmp_path / "railmr" / "numba" / f"railmr-{numba_cache.source_hash()}"
    assert cache.is_relative_to(folder)


@pytest.mark.slow
def test_the_entry_point_configures_before_it_imports_kernels(tmp_path):
    code = ("import sys; sys.argv = ['railmr', '--help']; from railmr_mj.apps import launch\n"
            "try:\n    launch.main()\nexcept SystemExit:\n    pass\n" + _WHERE.replace("; ", "\n"))
    cache, folder = map(Path, _python(code, XDG_CACHE_HOME=str(tmp_path)).splitlines()[-2:])
    assert folder == tmp_path / "railmr" / "numba" / f"railmr-{numba_cache.source_hash()}"
    assert cache.is_relative_to(folder)


@pytest.mark.slow
def test_a_users_folder_holds_the_cache_in_parent_and_child(tmp_path):
    user = tmp_path / "railmr-cache"  # a name like railmr's own must not confuse it
    parent, child = _folders(NUMBA_CACHE_DIR=str(user))
    assert parent == child == user / f"railmr-{numba_cache.source_hash()}"


@pytest.mark.slow
def test_without_a_usable_home_the_cache_is_private_and_shared_with_children(tmp_path):
    home = tmp_path / "home"
    home.write_text("")  # a file: no cache folder can be made below it
    parent, child = _folders(HOME=str(home))
    assert parent == child and parent.parent.parent == Path(tempfile.gettempdir())
    st = parent.parent.stat()
    assert st.st_uid == os.getuid() and not st.st_mode & 0o077


def test_no_home_at_all_is_not_an_error(monkeypatch):
    for var in (numba_cache.BASE_VARIABLE, "NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "HOME"):
        monkeypatch.delenv(var, raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert numba_cache.cache_base().parent == Path(tempfile.gettempdir())


def _module_constants(path: Path, hashed: set[str]) -> set[str]:
    """Names a module of the hash may let its kernels read: its own module-level assignments
    and what it imports from other modules of the hash."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module in hashed:
            names |= {a.asname or a.name for a in node.names}
        targets = node.targets if isinstance(node, ast.Assign) else \
            [node.target] if isinstance(node, ast.AnnAssign) else []
        for t in targets:
            names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
    return names


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


HASHED = {_module_name(p) for p in numba_cache.kernel_sources()}


@pytest.mark.parametrize("path", numba_cache.kernel_sources(), ids=lambda p: p.name)
def test_kernels_read_constants_only_of_hashed_files(path):
    mod = importlib.import_module(_module_name(path))
    allowed = _module_constants(path, HASHED)
    kernels = [v for v in vars(mod).values() if isinstance(v, CPUDispatcher) and v.__module__ == mod.__name__]
    for k in kernels:
        for name in k.py_func.__code__.co_names:
            value = k.py_func.__globals__.get(name)
            if isinstance(value, types.ModuleType):
                if value.__name__.split(".")[0] in numba_cache.PACKAGES:
                    assert value.__name__ in HASHED, f"{k.__name__} reads module {value.__name__}"
            elif isinstance(value, (int, float, complex, str, bytes, tuple, np.ndarray, np.generic)):
                assert name in allowed, f"{k.__name__} reads constant {name} from outside the hashed files"


def test_the_rule_sees_the_kernels():
    """The check above covers the kernels that call across files (or it would prove nothing)."""
    assert {"railmr_mj.model.mr_damper", "railmr_mj.sim.devices", "railmr_mj.sim.engines.analytic",
            "railmr_mj.sim.mujoco.stepping", "controllers.lqg_kernel"} <= HASHED
    analytic = importlib.import_module("railmr_mj.sim.engines.analytic")
    step = analytic.advance_steps
    assert isinstance(step, CPUDispatcher) and "KERNEL_NONE" in step.py_func.__code__.co_names


@pytest.mark.slow
def test_the_dask_task_configures_before_it_imports_kernels(tmp_path):
    """A remote Dask worker unpickles ``dask_task.execute_case`` without railmr's entry points:
    importing it defines no kernel, and calling it points the cache at railmr's folder first."""
    code = ("import sys\nimport railmr_mj.apps.dask_task as t\n"
            "assert 'railmr_mj.model.mr_damper' not in sys.modules\n"
            "try:\n    t.execute_case({})  # not a case: fails after configuring\n"
            "except Exception:\n    pass\n"
            "from railmr_mj.model.mr_damper import spencer_force\n"
            "print(spencer_force._cache._cache_path)")
    cache = Path(_python(code, XDG_CACHE_HOME=str(tmp_path)).splitlines()[-1])
    assert cache.is_relative_to(tmp_path / "railmr" / "numba")
