"""Reliability III (issue 25, item 4), determinism: one study, one set of numbers.

The same ``railmr sweep`` or ``railmr compare`` gives the same results table, the same run
summaries and (for a comparison) the same ``compare.json``, ``compare.md``, best passive damper
files and ``--json`` output, bit for bit, when the study was interrupted and then resumed, and
whether its runs go to 1 worker (this process) or 2 (the process pool: the sweep is resumed on 2
workers against the uninterrupted one on 1; one pool only, since each pool's workers load the
compiled kernels anew, about a second each). Only what measures the machine differs: wall times
and the manifests' creation time.

Neither command runs its cases on the batch engine (``railmr_mj/sim/engines/analytic_batch.py``:
each case is one ``simulate`` call, :func:`railmr_mj.apps.sweep_case.simulate_case`); what is
tested is that :func:`run_batch` of a study's cases gives the numbers of its run summaries, so a
study moved to the batch engine would keep them. ``tests/test_batch.py`` proves the batch's
time series equal to the single runs'; here it is the study's own cases and files.

Tiny studies (0.3 s and 0.2 s runs, analytic engine), each run once per module.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from railmr_mj.apps.cli import main
from railmr_mj.apps.compare_spec import CompareSpec, compare_cases
from railmr_mj.apps.sweep_files import previous_cases
from railmr_mj.jsonable import dumps
from railmr_mj.sim.engines.analytic_batch import run_batch

# 2 modes × 2 levels × 2 seeds: level 1e5 diverges, so failed runs are part of the table too.
SWEEP = ["sweep", "--modes", "passive-on,skyhook", "--levels", "1,1e5", "--seeds", "1,2",
         "--duration", "0.3", "--settle", "0", "--engine", "analytic", "--no-progress", "--json"]
# 3 rows (skyhook and the two references) × 2 seeds; the metrics start at 0.1 s (half the run).
COMPARE = ["compare", "--controllers", "skyhook", "--seeds", "1,2", "--duration", "0.2",
           "--engine", "analytic", "--no-progress", "--json"]
MACHINE = ("wall_time_s", "created_utc")  # what measures the machine, not the study
WALL = re.compile(r"Wall time \d+ s\.")


def _railmr(argv: list[str]) -> tuple[int, str]:
    """``railmr argv…`` in this process: its exit code and stdout (stderr may hold warnings)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue()


def _without_machine(value):
    """``value`` (parsed JSON) without the keys that measure the machine, at any depth."""
    if isinstance(value, dict):
        return {k: _without_machine(v) for k, v in value.items() if k not in MACHINE}
    if isinstance(value, list):
        return [_without_machine(v) for v in value]
    return value


def _here(text: str, out: Path) -> str:
    """``text`` with the study's folder written as ``OUT``: the best passive damper's file is in
    the folder, and the runs and tables name it (the resumed folder's runs that were left whole
    name the folder they were copied from, a sibling)."""
    return re.sub(re.escape(str(out.parent)) + r"/(workers1|workers2|resumed)\b", "OUT", text)


def _csv_table(out: Path) -> list[dict[str, str]]:
    """results.csv as text cells (floats are written with repr: exact), no wall times."""
    with open(out / "results.csv", newline="") as fh:
        return [{k: _here(v, out) for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(fh)]


def _study(out: Path) -> dict[str, object]:
    """Everything a study's folder says about its results, the machine's measures left out."""
    runs = {p.relative_to(out).as_posix(): _without_machine(json.loads(_here(p.read_text(), out)))
            for p in sorted(out.glob("runs/*/*.json"))}
    texts = {p.relative_to(out).as_posix(): _here(p.read_text(), out)
             for pattern in ("compare.json", "compare_spec.json", "passive-best/*")
             for p in sorted(out.glob(pattern))}
    if "compare.md" in {p.name for p in out.iterdir()}:
        texts["compare.md"] = WALL.sub("Wall time – s.", _here((out / "compare.md").read_text(), out))
    parquet = [{k: _here(v, out) if isinstance(v, str) else v for k, v in row.items() if k != "wall_time_s"}
               for row in pq.read_table(out / "results.parquet").to_pylist()]
    return {"csv": _csv_table(out), "parquet": parquet, "runs": runs, "texts": texts}


def _assert_same_study(got: Path, want: Path) -> None:
    a, b = _study(got), _study(want)
    assert a["csv"] == b["csv"] and len(a["csv"]) > 0
    assert _same_numbers(a["parquet"], b["parquet"])
    assert a["runs"].keys() == b["runs"].keys()
    for name in a["runs"]:
        assert a["runs"][name] == b["runs"][name], name
    assert a["texts"].keys() == b["texts"].keys()
    for name in a["texts"]:
        assert a["texts"][name] == b["texts"][name], name


def _same_numbers(a: list[dict], b: list[dict]) -> bool:
    """Rows equal, a NaN equal to a NaN (the parquet table keeps the undefined metrics as NaN)."""
    return len(a) == len(b) and all(
        x.keys() == y.keys() and all(x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]) for k in x)
        for x, y in zip(a, b))


def _interrupt(out: Path) -> tuple[str, str]:
    """Leave ``out`` as an interrupted study leaves it: one finished run's folder gone (it
    was in flight), another's summary.json cut short (written by an older railmr without the
    atomic writes), no results table and no report. Returns the two run ids."""
    done = sorted(out.glob("runs/*/summary.json"))
    assert len(done) >= 2
    shutil.rmtree(done[0].parent)
    done[1].write_text(done[1].read_text()[:100])
    for name in ("results.csv", "results.parquet", "compare.json", "compare.md"):
        (out / name).unlink(missing_ok=True)
    return done[0].parent.name, done[1].parent.name


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> dict[str, Path]:
    """The sweep, run into two folders: on 1 worker; and interrupted (a copy of the first, as
    :func:`_interrupt` leaves it), then resumed on 2 workers (the pool runs 6 of the 8 runs)."""
    base = tmp_path_factory.mktemp("determinism_sweep")
    one, resumed = base / "workers1", base / "resumed"
    rc, out = _railmr([*SWEEP, "--workers", 1, "--out", one])
    report = json.loads(out)
    assert rc == 1 and (report["completed"], report["failed"]) == (4, 4)  # 1: failed runs
    shutil.copytree(one, resumed)
    _interrupt(resumed)
    rc, out = _railmr([*SWEEP, "--workers", 2, "--out", resumed])
    report = json.loads(out)
    # The 2 finished runs left whole are skipped; the 2 damaged and the 4 failed runs run again.
    assert rc == 1 and (report["skipped"], report["completed"], report["failed"]) == (2, 2, 4)
    assert report["backend"] == "process pool (2 workers)"
    return {1: one, "resumed": resumed}


@pytest.mark.slow  # a process pool's start and 2 small sweeps
def test_a_sweep_resumed_on_two_workers_gives_the_table_of_one_uninterrupted_on_one(sweeps):
    _assert_same_study(sweeps["resumed"], sweeps[1])
    assert {r["status"] for r in _csv_table(sweeps[1])} == {"ok", "failed"}


@pytest.fixture(scope="module")
def comparisons(tmp_path_factory) -> dict[str, Path]:
    """The comparison, run into two folders: uninterrupted; and interrupted (a copy of the
    first, as :func:`_interrupt` leaves it, with one more run lost), then resumed. Both on 1 worker: a comparison's runs go
    through the sweep's machinery (``run_cases``), whose pool the sweep above proves, and its
    reports are built from the table's rows in the grid's order, not in the order runs finish."""
    base = tmp_path_factory.mktemp("determinism_compare")
    one, resumed = base / "workers1", base / "resumed"
    rc, printed = _railmr([*COMPARE, "--workers", 1, "--out", one])
    assert rc == 0 and json.loads(printed)["skyhook"]["comfort"]["car"]["wb_rms"] > 0
    shutil.copytree(one, resumed)
    _interrupt(resumed)
    shutil.rmtree(sorted(resumed.glob("runs/*/summary.json"))[-1].parent)
    rc, out = _railmr([*COMPARE, "--workers", 1, "--out", resumed])
    assert rc == 0 and out == printed
    return {1: one, "resumed": resumed}


@pytest.mark.slow  # 2 small comparisons
def test_a_resumed_comparison_gives_the_reports_of_an_uninterrupted_one(comparisons):
    _assert_same_study(comparisons["resumed"], comparisons[1])
    assert len(_csv_table(comparisons[1])) == 3 * 2


def _batches(cases) -> list[list]:
    """The cases in groups :func:`run_batch` takes: one vehicle (parameter values) each."""
    groups: dict[str, list] = {}
    for c in cases:
        groups.setdefault(c.params_sha256 + repr(c.speed_kmh), []).append(c)
    return list(groups.values())


def _assert_batch_gives_the_summaries(cases, out: Path) -> int:
    """run_batch of the finished cases of ``out`` gives their summaries' metrics, bit for bit
    (through the same JSON writer: an undefined metric is null in both)."""
    checked = 0
    for group in _batches(cases):
        summaries = [json.loads((out / "runs" / c.run_id / "summary.json").read_text()) for c in group]
        specs = [c.runspec() for c in group]
        for spec, res, summary in zip(specs, run_batch([s.scenario() for s in specs]), summaries, strict=True):
            assert json.loads(dumps(res.metrics(spec.t_start))) == summary["metrics"], summary["run_id"]
            checked += 1
    return checked


@pytest.mark.slow  # its fixture's sweeps, when it runs alone
def test_the_batch_engine_gives_a_sweeps_numbers(sweeps):
    cases = [c for c in previous_cases(sweeps[1]) if (sweeps[1] / "runs" / c.run_id / "summary.json").exists()]
    assert len(cases) == 4  # the diverging runs have no summary
    assert _assert_batch_gives_the_summaries(cases, sweeps[1]) == 4


@pytest.mark.slow  # its fixture's comparisons, when it runs alone
def test_the_batch_engine_gives_a_comparisons_numbers(comparisons):
    out = comparisons[1]
    spec = CompareSpec.from_dict(json.loads((out / "compare_spec.json").read_text()))
    cases, _ = compare_cases(spec, out, log=lambda *a: None)  # the recorded search: no new runs
    assert len(_batches([c.case for c in cases])) == 2  # the paper's damper, the best passive one
    assert _assert_batch_gives_the_summaries([c.case for c in cases], out) == 6
