"""``railmr compile``: which runs compile the kernels, the warm marker, the first-use notice."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.registry import MODES, modes_for
from railmr_mj import numba_cache
from railmr_mj.apps import cli, precompile
from railmr_mj.sim.engines import ENGINES


def test_warm_runs_cover_every_mode_on_every_engine_and_the_other_paths():
    vertical = modes_for("vertical")  # the lateral modes run these modes' kernels
    runs = precompile.warm_runs(list(vertical), list(ENGINES))
    plain = {(r.engine, r.mode) for r in runs if r.path == "compiled"}
    assert plain == {(e, m) for e in ENGINES for m in vertical}
    assert len(runs) == len(set(runs)) and {r.path for r in runs} == set(precompile.PATHS)
    controlled = {m for m, entry in MODES.items() if entry.factory is not None}
    for path in ("port", "python"):
        assert {r.mode for r in runs if r.path == path} == controlled and "passive" not in controlled
    assert [r for r in runs if r.path == "batch"] == [precompile.WarmRun("analytic", "passive", "batch")]
    assert [r for r in runs if r.path == "full"] == [precompile.WarmRun("analytic", "lateral-skyhook", "full"),
                                                     precompile.WarmRun("mujoco", "passive-on", "full")]
    # With several jobs, the two slowest families go first, on different processes.
    assert [r.mode for r in runs[:2]] == ["semiactive", "skyhook"]


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p == "full" else p
                                  for p in precompile.PATHS])  # the full vehicle's set-up: ~2 s
def test_a_warm_run_runs_on_its_engine_along_its_path(path):
    """(A warm run that silently ran the analytic engine left the MuJoCo kernels to the tests.)"""
    engine = "analytic" if path == "batch" else "mujoco"
    run = precompile.WarmRun(engine, "passive" if path == "batch" else "skyhook", path)
    results = precompile.warm_results(run)
    assert len(results) == (2 if path == "batch" else 1)
    assert all(r.engine == engine and np.isfinite(r.q).all() for r in results)


def test_warm_marker_names_the_sources_modification_times(tmp_path, monkeypatch):
    kernel = tmp_path / "kernel.py"
    kernel.write_text("import numba\n")
    monkeypatch.setattr(numba_cache, "kernel_sources", lambda: [kernel])
    monkeypatch.setattr(numba_cache, "configure", lambda: tmp_path)
    assert not numba_cache.is_warm()
    numba_cache.mark_warm()
    assert numba_cache.is_warm() and numba_cache.warm_marker().parent == tmp_path
    kernel.write_text("import numba  # edited\n")  # numba would compile it again: so do we
    assert not numba_cache.is_warm()


def test_a_cold_cache_is_announced_in_one_line_before_a_simulating_command(monkeypatch, capsys):
    monkeypatch.setattr(numba_cache, "is_warm", lambda: False)
    assert cli.main(["run", "--mode", "passive", "--duration", "0.3", "--settle", "0.1"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [precompile.NOTICE]
    assert cli.main(["matrices"]) == 0  # compiles nothing: says nothing
    assert capsys.readouterr().err == ""


def test_compile_on_a_warm_cache_does_nothing(monkeypatch, capsys):
    monkeypatch.setattr(numba_cache, "is_warm", lambda: True)
    monkeypatch.setattr(precompile, "compile_kernels", pytest.fail)
    assert cli.main(["compile"]) == 0
    assert "already compiled" in capsys.readouterr().out
    assert cli.main(["compile", "--jobs", "0"]) == 2
