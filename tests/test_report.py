"""Typed reproduction results and their Markdown: JSON shape of the records, registry rows.

No simulation: synthetic records only (tests/test_reproduce.py runs the pipeline).
"""

from __future__ import annotations

import json

from controllers.registry import MODES, ModeEntry
from railmr_mj.reproduction import report
from railmr_mj.reproduction.paper_table3 import PAPER_RMS
from railmr_mj.reproduction.results import (
    Calibration,
    Claim,
    LevelSweep,
    RowSummary,
    Settings,
    Table3,
    jsonable,
)
from railmr_mj.reproduction.rows import row_keys
from railmr_mj.vocabulary import TABLE3_KEYS

RMS = dict.fromkeys(TABLE3_KEYS, 1e-3)


def _summary(**kw) -> RowSummary:
    base = dict(rms=RMS, wall_time_s=0.5, rate_rms=0.01, deflection_rms=0.002, force_rms=100.0,
                power=(-1.0, -2.0, -3.0, -4.0), infeasible=0.0, mr=False)
    return RowSummary(**{**base, **kw})


def test_row_summary_json_keys_in_order():
    passive = jsonable(_summary())
    assert list(passive) == ["rms", "wall_time_s", "rate_rms", "deflection_rms", "force_rms",
                             "power", "infeasible", "mr"]
    assert passive["power"] == [-1.0, -2.0, -3.0, -4.0]
    on = jsonable(_summary(mr=True, infeasible_of="own force"))
    assert list(on)[-2:] == ["mr", "infeasible_of"]
    ctrl = jsonable(_summary(mr=True, infeasible_of="desired force", desired_rms=50.0,
                             mean_voltage=3.0))
    assert list(ctrl)[-3:] == ["infeasible_of", "desired_rms", "mean_voltage"]


def test_level_sweep_json_rows_then_true_state_runs():
    s = _summary(mr=True, infeasible_of="own force")
    sweep = LevelSweep(levels=(1.0, 3.0), rows={"passive_on": (s, s)},
                       oracle={"true-state LQG (paper weights)": (s, s)})
    d = jsonable(sweep)
    assert list(d) == ["levels", "rms", "summary"]
    assert list(d["rms"]) == ["passive_on", "true-state LQG (paper weights)"]
    assert d["summary"]["passive_on"][0] == {"force_rms": 100.0, "rate_rms": 0.01,
                                             "desired_rms": None, "infeasible": 0.0}
    assert sweep.forces() == {"passive_on": {"force_rms": 100.0, "rate_rms": 0.01, "desired_rms": None}}


def test_claim_json_and_nonfinite():
    c = Claim(id="x", claim="text", status="PASS", kind="paper claim", note="", passed=True,
              evidence="e", numbers={"ratio": float("inf")})
    assert list(jsonable(c)) == ["id", "claim", "status", "kind", "note", "passed", "evidence",
                                 "numbers"]
    assert json.loads(json.dumps(jsonable(c)))["numbers"]["ratio"] is None


def test_a_registered_row_appears_in_table3_md(monkeypatch):
    new = ModeEntry("semiactive-test", "a test row", "Test row", {"color": "k"},
                    factory=MODES["semiactive"].factory, reproduction=True)
    monkeypatch.setitem(MODES, new.name, new)
    rows = row_keys()
    assert rows[-1] == "semiactive_test"
    t3 = Table3(rms={r: RMS for r in rows}, paper=PAPER_RMS, spread={r: RMS for r in rows})
    cal = Calibration("fra6", 0.04, 0.038, 6.9e-3, "method", (0.17, 0.18))
    md = report.table3_markdown(t3, cal, "analytic", Settings((1,), 3.0, 2.0, (1.0,), 3.0))
    further = md.split("## Further controller rows (ours only)")[1].split("\n## ")[0]
    assert "Test row" in further.splitlines()[2]  # the header row of the further-rows table
    assert "## Reductions of Test row, %" in md
    assert list(jsonable(t3)["rms"])[-1] == "semiactive_test"


def test_every_registered_metric_appears_in_table3(monkeypatch):
    """A metric registered at run time is a row of table3.md's metric table, in its unit."""
    rows = row_keys()
    metrics = {r: {"vertical": 6.9e-3, "toy_metric": 1.5} for r in rows}
    t3 = Table3(rms={r: RMS for r in rows}, paper=PAPER_RMS, spread={r: RMS for r in rows},
                metrics=metrics, units={"vertical": "m/s²", "toy_metric": "furlong"})
    cal = Calibration("fra6", 0.04, 0.038, 6.9e-3, "method", (0.17, 0.18))
    md = report.table3_markdown(t3, cal, "analytic", Settings((1,), 3.0, 2.0, (1.0,), 3.0))
    table = md.split("## Every registered metric")[1]
    assert "| toy_metric (furlong) | 1.5 |" in table
    assert jsonable(t3)["metrics"]["passive"]["toy_metric"] == 1.5


def test_table3_md_names_the_vehicle():
    """``railmr reproduce --vehicle X``: the report says which vehicle its numbers are of."""
    rows = row_keys()
    t3 = Table3(rms={r: RMS for r in rows}, paper=PAPER_RMS, spread={r: RMS for r in rows})
    cal = Calibration("fra6", 0.04, 0.038, 6.9e-3, "method", (0.17, 0.18))
    paper = report.table3_markdown(t3, cal, "analytic", Settings((1,), 3.0, 2.0, (1.0,), 3.0))
    other = report.table3_markdown(t3, cal, "analytic", Settings((1,), 3.0, 2.0, (1.0,), 3.0,
                                                                 vehicle="manchester"))
    assert paper.splitlines()[0] == "# Table 3 — car-body RMS acceleration, random input"
    assert "Vehicle **paper**" in paper
    assert other.splitlines()[0].endswith(", vehicle manchester") and "Vehicle **manchester**" in other
