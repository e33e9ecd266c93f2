"""A sweep's batches (railmr_mj.apps.sweep_batch): the same files as runs one by one, failures
alone, resume (analytic engine, 0.3 s runs, in-process); the per-process design memo."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from controllers.design_memo import memoized
from railmr_mj.apps import sweep_batch
from railmr_mj.apps.sweep import SweepError, SweepSpec, run_cases
from railmr_mj.apps.sweep_batch import batches

# 2 modes × 2 levels × 2 seeds; level 1e5 makes the runs diverge (SimulationDiverged) in the
# middle of their batches; one semiactive run with sensor noise, which cannot batch.
GRID = dict(modes=["passive-on", "semiactive"], levels=[1.0, 1e5], seeds=[1, 2],
            tracks=["fra6"], duration=0.3, engine="analytic")
WALL = ("wall_time_s", "created_utc")  # the only values that differ from one call to the next


def _cases():
    cases = SweepSpec(**GRID).cases()
    noisy = next(c for c in cases if c.mode == "semiactive" and c.level == 1.0)
    return cases + [dataclasses.replace(noisy, sensor_noise=0.01)]


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in WALL}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _files(out: Path) -> dict[str, object]:
    """Each run file's content without wall times, and the results table without its column."""
    found: dict[str, object] = {}
    for path in sorted((out / "runs").glob("*/*.json")):
        found[str(path.relative_to(out))] = _strip(json.loads(path.read_text()))
    rows = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    found["results.csv"] = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    return found


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The sweep one run at a time and in batches of 5; the batches' run_batch sizes."""
    cases = _cases()
    alone, batched = tmp_path_factory.mktemp("alone"), tmp_path_factory.mktemp("batched")
    sizes: list[int] = []
    real = sweep_batch.run_batch

    def counting(scenarios, **kw):
        sizes.append(len(scenarios))
        return real(scenarios, **kw)

    run_cases(cases, alone, workers=1, progress=False, batch_size=1)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep_batch, "run_batch", counting)
        report = run_cases(cases, batched, workers=1, progress=False, batch_size=5)
    return cases, alone, batched, report, sizes


@pytest.mark.slow
def test_batched_sweep_writes_the_files_of_single_runs(swept):
    cases, alone, batched, report, sizes = swept
    assert (report.completed, report.failed, report.missing) == (5, 4, 0)
    # Batches of one vehicle and numerics: 9 cases, 8 batchable (the noisy one runs alone).
    assert sizes and max(sizes) <= 5 and sum(sizes) == 8
    a, b = _files(alone), _files(batched)
    assert a == b
    assert sum(k.endswith("error.json") for k in a) == 4
    errors = [v for k, v in b.items() if k.endswith("error.json")]
    assert all(e["error_type"] == "SimulationDiverged" for e in errors)
    # The results table is byte for byte the same but for the wall time column.
    assert len(b["results.csv"]) == len(cases)


@pytest.mark.slow
def test_batched_sweep_resumes_after_lost_runs(swept, tmp_path):
    cases, alone, batched, _, _ = swept
    out = tmp_path / "resume"
    shutil.copytree(batched, out)
    gone = sorted((out / "runs").iterdir())[::3]  # ok and failed runs alike
    for d in gone:
        shutil.rmtree(d)
    report = run_cases(cases, out, workers=1, progress=False, batch_size=5)
    # Failed runs are retried (retry_failed): the skipped ones are the finished, kept runs.
    kept_ok = sum((d / "summary.json").exists() for d in (batched / "runs").iterdir()
                  if d.name not in {g.name for g in gone})
    assert report.skipped == kept_ok
    assert report.missing == 0
    assert _files(out) == _files(alone)


def test_batches_share_vehicle_engine_and_duration(tmp_path):
    cases = _cases()
    other = [dataclasses.replace(c, duration=0.4) for c in cases[:3]]
    mujoco = dataclasses.replace(cases[0], engine="mujoco")
    jobs = batches(cases + other + [mujoco], batch_size=4, workers=1)
    assert sorted(c.run_id for j in jobs for c in j) == sorted(c.run_id for c in cases + other + [mujoco])
    assert all(len(j) <= 4 for j in jobs)
    for j in jobs:
        assert len({(c.duration, c.engine, c.speed_kmh, c.params_sha256) for c in j}) == 1
    assert [mujoco] in jobs  # another engine runs alone
    # 9 cases of 0.3 s in near-equal batches of ≤ 4: 3, 3, 3 (not 4, 4, 1).
    assert sorted(len(j) for j in jobs if j[0].duration == 0.3 and j[0].engine == "analytic") == [3, 3, 3]
    # No idle worker: more batches than workers when the runs allow it.
    assert len(batches(other, batch_size=16, workers=2)) == 2
    assert [len(j) for j in batches(cases, batch_size=1)] == [1] * len(cases)
    with pytest.raises(ValueError, match="batch_size"):
        batches(cases, batch_size=0)
    with pytest.raises(SweepError, match="batch_size"):
        run_cases(cases, tmp_path / "never-written", batch_size=0)
    assert not (tmp_path / "never-written").exists()


def test_design_memo_returns_fresh_copies_of_the_first_result():
    """Runs of one design share its gains (controllers/design_memo.py): equal calls, equal bits,
    and a caller that writes into its gain does not change the next one's."""
    calls = []

    @memoized
    def gain(a, scale=1.0):
        calls.append(1)
        return a * scale, (a + 1.0,)

    a = np.arange(4.0)
    k1, (m1,) = gain(a, scale=2.0)
    k1[:] = -1.0
    m1[:] = -1.0
    k2, (m2,) = gain(a.copy(), scale=2.0)
    assert len(calls) == 1 and np.array_equal(k2, a * 2.0) and np.array_equal(m2, a + 1.0)
    gain(a, scale=3.0)
    gain(a.astype(np.float32), scale=2.0)  # another dtype, another key
    assert len(calls) == 3
