"""Reliability III (issue 25): a person never reads ``nan``. An undefined value is printed as
``–`` with the note that says why (the comfort table's convention); the JSON keeps ``null``."""

from __future__ import annotations

import json
import math
import re

from railmr_mj.apps.compare_report import UNDEFINED_NOTE, compare_markdown
from railmr_mj.apps.compare_spec import PASSIVE_BEST, CompareSpec, Condition
from railmr_mj.apps.compare_summary import CompareSummary, ControllerSummary, Ranking, RankRow, Stat

NAN_WORD = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)
RUN = ("run", "--duration", "0.3", "--settle", "0", "--engine", "analytic")


def test_run_prints_a_dash_and_the_reason_for_an_undefined_metric(warm_railmr, tmp_path):
    # Passive has no desired force, so desired_infeasible is undefined; the short span leaves
    # mtvv, cc_z_max and n_mv_z undefined as well.
    proc = warm_railmr(*RUN, "--mode", "passive,semiactive", cwd=tmp_path)
    assert proc.rc == 0, proc.err
    assert not NAN_WORD.search(proc.out), proc.out
    line = next(ln for ln in proc.out.splitlines() if ln.strip().startswith("desired_infeasible"))
    assert line.split()[1] == "–"
    assert proc.out.count("note: desired_infeasible is undefined (null): the run has no desired force") == 1
    data = json.loads(warm_railmr(*RUN, "--mode", "passive", "--json", cwd=tmp_path).out)
    assert data["metrics"]["desired_infeasible"] is None  # the JSON stays null


def test_compare_md_prints_a_dash_for_a_row_without_runs():
    spec = CompareSpec.from_flags("skyhook", seeds="1", duration=1.0, engine="analytic")
    cond = Condition(None, "fra6", 1.0)
    nan = Stat(math.nan, math.nan, 0)

    def row(name, stat):
        return RankRow(name, stat, stat, stat, stat, {}, {})

    good = Stat(4e-3, 1e-4, 1)
    rows = (row("passive-on", good), row(PASSIVE_BEST, good), row("skyhook", nan))
    ctrl = {r.controller: ControllerSummary(r.controller, {"car": {"wb_rms": r.wb.mean}}, {}, 1e-3, 500.0,
                                            -10.0, 0.1, {}) for r in rows}
    md = compare_markdown(spec, CompareSummary(ctrl, (Ranking(cond, rows),), 1), {}, 1.0, [])
    assert not NAN_WORD.search(md), md
    assert UNDEFINED_NOTE in md and "| – ± – |" in md


def test_compare_md_of_a_condition_without_any_finished_run():
    """Every run of a condition failed or was lost (a worker killed): the report says so; before,
    best_realizable's StopIteration was an internal error (exit 1)."""
    spec = CompareSpec.from_flags("skyhook", seeds="1", duration=1.0, engine="analytic")
    summary = CompareSummary({}, (Ranking(Condition(None, "fra6", 1.0), ()),), 3)
    md = compare_markdown(spec, summary, {}, 1.0, [])
    assert not NAN_WORD.search(md), md
    assert "no realizable row has a finished run" in md and "(level 1 (= paper×26.24)): –." in md
