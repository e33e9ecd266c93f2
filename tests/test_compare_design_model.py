"""``railmr compare --controllers LAW,LAW@flexible``: one study asks which design model makes a
model-based law better (docs/controllers.md): the spelling, its refusals, its own rows, cases,
table labels, reports, figures and spec, and a replay that reproduces the row."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from matplotlib.colors import to_rgba

from railmr_mj.analysis.passive_best import PassiveBest
from railmr_mj.apps import compare, compare_spec
from railmr_mj.apps.cli import main
from railmr_mj.apps.compare import recorded_rows
from railmr_mj.apps.compare_entry import entity_name, split_entry
from railmr_mj.apps.compare_report import figure_style
from railmr_mj.apps.compare_spec import PASSIVE_BEST, CompareSpec, Condition, nominal_cases
from railmr_mj.apps.compare_summary import Ranking, RankRow, Stat, is_bound, is_law, label
from railmr_mj.apps.run_args import parse_run_command
from railmr_mj.jsonable import dumps
from railmr_mj.sim.simulate import simulate

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "flexible_car_body.toml")
LAW = "semiactive-comfort"  # the law whose design model matters most (docs/controllers.md)
FLEX = f"{LAW}@flexible"
ARGS = ["compare", "--controllers", f"{LAW},{FLEX}", "--params", EXAMPLE, "--seeds", "1",
        "--duration", "1", "--workers", "1", "--no-progress"]


def test_the_suffix_makes_its_own_row_and_a_plain_study_keeps_its_cases():
    spec = CompareSpec.from_flags(f"{LAW},{FLEX},semiactive@rigid", params=EXAMPLE, seeds="1", duration=1.0)
    # @rigid in a rigid study is the plain row (one run is never two rows)
    assert spec.controllers == (LAW, FLEX, "semiactive", "passive-on", PASSIVE_BEST)
    assert spec.grid.modes == (LAW, "semiactive", "passive-on")
    cases = {c.controller: c.case for c in nominal_cases(spec)}
    assert cases[FLEX].mode == LAW and cases[FLEX].design_model == "flexible"
    assert cases[LAW].design_model == "rigid" and cases[FLEX].run_id != cases[LAW].run_id
    # without a suffix: exactly the grid's cases, in its order (ids and reports unchanged)
    plain = CompareSpec.from_flags(LAW, params=EXAMPLE, seeds="1", duration=1.0)
    assert [c.case for c in nominal_cases(plain)] == plain.grid.cases()
    # in a flexible study the plain row is flexible and @rigid the other design
    flexible = CompareSpec.from_flags(f"{LAW},{LAW}@rigid,{LAW}@flexible", params=EXAMPLE, design_model="flexible")
    assert flexible.controllers[:2] == (LAW, f"{LAW}@rigid")
    assert {c.controller: c.case.design_model for c in nominal_cases(flexible)}[f"{LAW}@rigid"] == "rigid"


@pytest.mark.parametrize("entry, words", [
    ("skyhook@flexible", ["only a model-based law", "semiactive-comfort", "lyapunov"]),
    (f"{LAW}@modal", ["unknown design model 'modal'", "valid: rigid, flexible"]),
    ("skyhok@flexible", ["unknown controller 'skyhok'", "did you mean 'skyhook'"]),
])
def test_a_wrong_suffix_is_a_one_line_error(entry, words, tmp_path, capsys):
    assert main(["compare", "--controllers", entry, "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words), err
    assert not (tmp_path / "c").exists()


def test_a_flexible_design_on_a_rigid_car_body_is_refused_before_any_file(tmp_path, capsys):
    assert main(["compare", "--controllers", FLEX, "--seeds", "1", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"controller {FLEX}" in err[0] and "flexible car body" in err[0]
    assert not (tmp_path / "c").exists()


def test_labels_checks_styles_and_recordings_follow_the_row():
    assert label(FLEX) == label(LAW) + " (flexible design model)" and is_law(FLEX) and not is_bound(FLEX)
    mine, law = figure_style(FLEX), figure_style(LAW)
    assert mine.marker == law.marker and to_rgba(mine.color) != to_rgba(law.color) and mine.ls != law.ls
    assert split_entry(FLEX) == (LAW, "flexible") and entity_name(FLEX) == f"{LAW}.flexible"

    def row(name):
        return RankRow(name, Stat(1.0, 0.0, 1), *(Stat(1.0, 0.0, 1),) * 3, {}, {})

    ranking = Ranking(Condition(None, "fra6", 1.0), tuple(map(row, [FLEX, "skyhook", LAW, "passive-on", PASSIVE_BEST])))
    assert recorded_rows(ranking) == [FLEX, LAW, "passive-on", PASSIVE_BEST]  # the best law, its twin


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """The tiny study on the flexible example. Not what is tested here, so left out: the best
    passive damper's search (32 runs; the paper's csz instead) and the figures (2 s; their
    styles are checked above, their drawing in tests/test_compare.py)."""
    out = tmp_path_factory.mktemp("design")
    with pytest.MonkeyPatch.context() as mp:
        _quick(mp)
        assert main(ARGS + ["--out", str(out)]) == 0
    return out


def _quick(mp: pytest.MonkeyPatch) -> None:
    mp.setattr(compare_spec, "best_viscous_damper",
               lambda base, params, seeds: PassiveBest(8e4, float("nan"), tuple(seeds), (), False))
    mp.setattr(compare, "write_figures", lambda summary, out: [])


@pytest.mark.slow
def test_the_two_designs_are_two_rows_that_differ(compared):
    data = json.loads((compared / "compare.json").read_text())
    rows = data["summary"]
    assert rows[FLEX]["label"].endswith("(flexible design model)")
    assert rows[FLEX]["comfort"]["car"]["wb_rms"] != rows[LAW]["comfort"]["car"]["wb_rms"]
    assert "floor_centre" in rows[FLEX]["comfort"]  # a flexible plant: the floor positions
    assert set(rows[FLEX]["wins_vs"][LAW]) == {"wins", "losses", "ties"}  # which design is better
    assert LAW not in rows[LAW]["wins_vs"]
    modes = {c["run_id"]: c["controller"] for c in data["cases"]}
    table = (compared / "results.csv").read_text().splitlines()
    assert sum(f",{FLEX}," in line for line in table) == 1 and len(set(modes)) == len(modes) == 4
    md = (compared / "compare.md").read_text()
    assert "## Design models" in md and "(flexible design model)" in md
    assert json.loads((compared / "compare_spec.json").read_text())["controllers"][:2] == [LAW, FLEX]


@pytest.mark.slow
def test_the_replay_reproduces_the_row_and_a_rerun_skips(compared, capsys, monkeypatch):
    data = json.loads((compared / "compare.json").read_text())
    run_id = next(c["run_id"] for c in data["cases"] if c["controller"] == FLEX)
    summary = json.loads((compared / "runs" / run_id / "summary.json").read_text())
    spec, _ = parse_run_command(shlex.split(summary["replay"]))
    assert spec.mode == LAW and spec.design_model == "flexible"
    res = simulate(spec.scenario(), engine=spec.engine, progress=False)
    assert json.loads(dumps(res.metrics(t_start=spec.t_start))) == summary["metrics"]  # bit for bit
    _quick(monkeypatch)
    assert main(ARGS + ["--out", str(compared)]) == 0  # the same study again: resumed
    assert "4 already done (skipped), 0 completed" in capsys.readouterr().out


@pytest.mark.slow
def test_a_folder_refuses_a_change_of_design_model(compared, capsys):
    for controllers, extra in (([LAW], []), ([FLEX], []), ([LAW, FLEX], ["--design-model", "flexible"])):
        args = [a if a != f"{LAW},{FLEX}" else ",".join(controllers) for a in ARGS] + extra
        assert main(args + ["--out", str(compared)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "holds another comparison" in err[0], err
    assert json.loads((compared / "compare_spec.json").read_text())["controllers"][:2] == [LAW, FLEX]
