"""Reliability III (issue 25), property-based: generated inputs never give a traceback or NaN.

Hypothesis writes parameter files (the real keys with values of every type, huge, tiny,
negative and non-finite; unknown keys and sections), measured-track CSVs (headers, spacings,
lengths, heights of every size, unsorted or broken rows), sweep files and ``railmr run``
argument lists. Each goes through the command line in this process (``railmr_mj.apps.cli.main``, no
fresh interpreter per example), and the property is the promise of docs/reliability.md: exit 0
with finite numbers and no ``nan`` in the output, or one line on stderr with exit 2 (bad
input) or 3 (a diverging simulation); never a traceback, an internal error (exit 1) or a hang.
The examples are derandomized (the same on every run) and few, so the file takes seconds;
``RAILMR_PROPERTY_EXAMPLES=500`` runs a longer profile.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tomllib
from pathlib import Path

import pytest
from hostile import fingerprint
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from railmr_mj.apps.cli import main
from railmr_mj.apps.compare_spec import CompareSpec
from railmr_mj.apps.sweep_spec import SweepError, SweepSpec
from railmr_mj.model.params import default_params, load_params, params_to_toml

EXAMPLES = int(os.environ.get("RAILMR_PROPERTY_EXAMPLES", "12"))
PROFILE = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                   suppress_health_check=[HealthCheck.too_slow])
SCHEMA = tomllib.loads(params_to_toml(default_params(), "the schema"))  # section → key → value
NAN_WORD = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)
RUN = ["run", "--duration", "0.1", "--settle", "0", "--engine", "analytic"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(map(_toml_value, v)) + "]"
    return json.dumps(v) if isinstance(v, str) else str(v)


def _scaled(default: float):
    """Around a key's own value: scaled by huge and tiny factors, negated, zero."""
    return st.sampled_from([0.9, 1.1, 0.5, 2.0, 0.0, -1.0, 1e-300, 1e-12, 1e-3, 1e3, 1e12, 1e300]).map(
        lambda f: f * default if default else f)


VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                   st.booleans(), st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3))


@st.composite
def parameter_files(draw) -> str:
    """A TOML override: a few real keys (scaled, or of any type), maybe unknown keys/sections."""
    lines: dict[str, list[str]] = {}
    for _ in range(draw(st.integers(1, 3))):
        section = draw(st.sampled_from(sorted(SCHEMA)))
        key = draw(st.sampled_from(sorted(SCHEMA[section])))
        default = SCHEMA[section][key]
        plausible = isinstance(default, (int, float)) and draw(st.integers(0, 3)) > 0  # 3 in 4
        value = draw(_scaled(float(default))) if plausible else draw(VALUES)
        if isinstance(default, int) and not isinstance(default, bool) and isinstance(value, float) \
                and math.isfinite(value) and draw(st.booleans()):
            value = int(value) if abs(value) < 1e18 else value
        lines.setdefault(section, []).append(f"{key} = {_toml_value(value)}")
    if draw(st.integers(0, 4)) == 0:  # 1 in 5: an unknown key
        lines.setdefault(draw(st.sampled_from(["vehicle", "no_such_section"])), []).append("no_such_key = 1.0")
    return "\n".join(f"[{s}]\n" + "\n".join(dict.fromkeys(body)) for s, body in lines.items()) + "\n"


def _railmr(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's usage errors, as the interpreter would exit
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def _assert_promise(rc: int, out: str, err: str, json_out: bool) -> None:
    event(f"exit {rc}")  # pytest --hypothesis-show-statistics: how many ran, how many were refused
    assert "Traceback" not in err, err
    if rc == 0:
        assert not NAN_WORD.search(out), out
        if json_out:
            json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    else:
        lines = [ln for ln in err.splitlines() if not ln.startswith("railmr: warning:")]
        assert rc in (2, 3), (rc, err)
        assert len(lines) == 1 and lines[0].startswith("railmr") and "error:" in lines[0], err


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("properties")


@pytest.mark.slow
@PROFILE
@given(text=parameter_files(), mode=st.sampled_from(["passive", "skyhook"]), json_out=st.booleans())
def test_any_parameter_file_runs_or_fails_in_one_line(folder, text, mode, json_out):
    path = folder / "p.toml"
    path.write_text(text)
    _assert_promise(*_railmr([*RUN, "--params", str(path), "--mode", mode, *(["--json"] * json_out)]),
                    json_out)


EXTREMES = st.sampled_from([1e300, -1e300, math.nan, math.inf, 1e-300, 0.5, "x", ""])


@st.composite
def track_files(draw) -> str:
    """A measured track: a header (or none), rows every ``spacing`` m over ``length`` m; sometimes
    one cell huge, non-finite or no number, two rows swapped, or a short row."""
    header = draw(st.sampled_from(["distance_m,z_right_m,z_left_m"] * 3 + ["s,zr,zl", "", "distance_m;z_right_m"]))
    spacing = draw(st.sampled_from([0.05, 0.25, 0.25, 1.0, 5.0]))
    n = int(draw(st.sampled_from([2.0, 60.0, 120.0, 120.0])) / spacing) + 1
    rows = [[repr(i * spacing), repr(1e-3 * ((i * 7) % 5 - 2)), repr(1e-3 * ((i * 3) % 5 - 2))] for i in range(n)]
    damage = draw(st.sampled_from(["none", "none", "none", "cell", "swap", "short"]))
    k = draw(st.integers(0, n - 1))
    if damage == "cell":
        value = draw(EXTREMES)
        rows[k][draw(st.integers(0, 2))] = value if isinstance(value, str) else repr(value)
    elif damage == "swap" and n > 2:
        rows[k], rows[(k + 1) % n] = rows[(k + 1) % n], rows[k]
    elif damage == "short":
        rows[k] = rows[k][:2]
    return "\n".join(([header] if header else []) + [",".join(r) for r in rows]) + "\n"


@pytest.mark.slow
@PROFILE
@given(text=track_files(), unit=st.sampled_from(["m", "mm"]))
def test_any_track_csv_runs_or_fails_in_one_line(folder, text, unit):
    path = folder / "track.csv"
    path.write_text(text)
    _assert_promise(*_railmr([*RUN, "--track", str(path), "--length-unit", unit, "--json"]), True)


FLAG_VALUES = st.one_of(st.sampled_from(["0", "-1", "1e-300", "1e300", "nan", "inf", "", "x", "2.5", "1-3"]),
                        st.floats(-1e6, 1e6, width=32).map(repr))  # no --dt: a tiny step is a long run


@pytest.mark.slow
@PROFILE
@given(flags=st.lists(st.tuples(st.sampled_from(["--speed-kmh", "--level", "--seed", "--settle",
                                                 "--sensor-noise", "--mode", "--track", "--damper"]),
                                FLAG_VALUES), max_size=3))
def test_any_run_flags_run_or_fail_in_one_line(flags):
    argv = [*RUN, *[x for pair in flags for x in pair], "--json"]
    _assert_promise(*_railmr(argv), True)


@PROFILE
@given(data=st.dictionaries(st.sampled_from(["speed_kmh", "tracks", "levels", "modes", "seeds", "duration",
                                             "dt", "settle", "engine", "sensor_noise", "damper", "nope"]),
                            VALUES, max_size=4))
def test_any_sweep_file_is_a_spec_or_one_error(folder, data):
    path = folder / "s.toml"
    path.write_text("\n".join(f"{k} = {_toml_value(v)}" for k, v in data.items()) + "\n")
    try:
        spec = SweepSpec.from_toml(path)
    except SweepError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert spec.duration > 0 and math.isfinite(spec.duration) and spec.seeds


# --- damper test records (railmr damper check / fit) -------------------------------------------

DAMPER_FAULTS = ("header", "rows", "step", "stroke", "force", "command", "cell", "swap", "repeat", "short")


@st.composite
def damper_files(draw) -> str:
    """A damper test record (a sine stroke, a force and a command, rows every ``step`` s), whole
    in 1 of 3, else with one fault: a header with a column missing, extra or twice (or none), too
    few rows or none, a step huge or tiny, a stroke, force or command zero, tiny or absurd, one
    cell huge, non-finite or no number, two rows swapped (t not increasing), a row repeated, or
    a short row."""
    fault = draw(st.sampled_from(("none",) * 5 + DAMPER_FAULTS))
    header, n, step, stroke, force, command = "t,x,F,v", 60, 1e-3, 0.01, 1e3, 1.0
    if fault == "none":  # the whole records vary too: columns, step, command steps
        header = draw(st.sampled_from(["t,x,F,v", "t,x,F,i", "t,x,xdot,F,v", "F,v,x,t"]))
        step = draw(st.sampled_from([1e-3, 2e-3, 5e-4]))
        command = draw(st.sampled_from([1.0, 0.0, math.nan]))  # nan: three steps, 0, 1 and 2
    elif fault == "header":
        header = draw(st.sampled_from(["t,x,F", "t,x,F,v,w", "t,t,F,v", "t,x,F,v,i", "x,F,v", ""]))
    elif fault == "rows":
        n = draw(st.sampled_from([0, 1, 9]))
    elif fault == "step":
        step = draw(st.sampled_from([30.0, 1e3, 1e-300]))  # 30 s: a record of half an hour
    elif fault == "stroke":
        stroke = draw(st.sampled_from([10.0, 1e-300, 0.0]))  # m (10: mm read as m)
    elif fault == "force":
        force = draw(st.sampled_from([1e12, 1e-300, 0.0]))  # N
    elif fault == "command":
        command = draw(st.sampled_from([-1.0, 1e300, 5e3]))
    rows = _damper_rows(header, n, step, stroke, force, command)
    k = draw(st.integers(0, max(0, n - 2)))
    if fault == "cell":
        value = draw(EXTREMES)
        rows[k][draw(st.integers(0, len(rows[k]) - 1))] = value if isinstance(value, str) else repr(value)
    elif fault == "swap":
        rows[k], rows[k + 1] = rows[k + 1], rows[k]
    elif fault == "repeat":
        rows[k + 1] = rows[k]
    elif fault == "short":
        rows[k].pop()
    event(f"fault {fault}")
    return _damper_text(header, rows)


def _damper_rows(header: str, n: int, step: float, stroke: float, force: float, command: float) -> list[list[str]]:
    """``n`` rows every ``step`` s of a sine stroke (m), a force (N) of the same frequency a
    little ahead of it, and the command (nan: three steps, 0, 1 and 2), in the header's columns."""
    columns = header.split(",") if header else ["t", "x", "F", "v"]
    w = 0.1 * min(1.0, 1e-3 / step)  # rad per row: a stroke rate of 0.1·stroke per ms at most

    def cell(name: str, k: int) -> str:
        value = {"t": k * step, "x": stroke * math.sin(w * k), "xdot": stroke * w / step * math.cos(w * k),
                 "F": force * math.sin(w * k + 0.5), "v": command if command == command else k * 3 // n,
                 "i": command if command == command else k * 3 // n}.get(name, 1.0)
        return repr(float(value))

    return [[cell(c, k) for c in columns] for k in range(n)]


def _damper_text(header: str, rows: list[list[str]]) -> str:
    return "\n".join(([header] if header else []) + [",".join(r) for r in rows]) + "\n"


def _damper_record(**change) -> str:
    """A whole record (60 rows at 1 kHz, 10 mm, 1 kN, 1 V) with ``change`` to its arguments."""
    args = {"header": "t,x,F,v", "n": 60, "step": 1e-3, "stroke": 0.01, "force": 1e3, "command": 1.0, **change}
    return _damper_text(args["header"], _damper_rows(**args))


@pytest.fixture(scope="module")
def earlier_fit(folder) -> Path:
    """A folder holding an earlier fit's files, which a refused record must leave as they are."""
    out = folder / "fit"
    out.mkdir()
    (out / "fit.json").write_text('{"model": "spencer", "earlier": true}\n')
    (out / "damper.toml").write_text("# an earlier fit\n[mr_damper]\nc0a = 21000.0\n")
    return out


@PROFILE
@given(text=damper_files(), unit=st.sampled_from(["m", "mm"]), json_out=st.booleans())
# Found here (issue 25): a force zero throughout and a command of 1e300 V printed NRMSE inf (the
# JSON null), and 60 rows 1000 s apart replayed for minutes; all three are now refused.
@example(text=_damper_record(force=0.0), unit="m", json_out=False)
@example(text=_damper_record(command=1e300), unit="m", json_out=False)
@example(text=_damper_record(step=1e3), unit="m", json_out=True)
def test_any_damper_record_checks_or_fails_in_one_line(folder, text, unit, json_out):
    path = folder / "record.csv"
    path.write_text(text)
    before = fingerprint(folder)
    _assert_promise(*_railmr(["damper", "check", str(path), "--length-unit", unit, *(["--json"] * json_out)]),
                    json_out)
    assert fingerprint(folder) == before  # check writes nothing, and reads the record only


@pytest.mark.slow  # a fit that runs draws a figure (≈ 0.5 s)
@settings(PROFILE, max_examples=max(1, EXAMPLES // 6))
@given(text=damper_files(), model=st.sampled_from(["bingham", "spencer"]))
# Found here (issue 25): a plausible record the model cannot follow gave an internal error (a
# relative uncertainty e^σ − 1 overflowed); now inf, "not identifiable", as for a singular JᵀJ.
@example(text=_damper_record(), model="bingham")
def test_any_damper_record_fits_or_fails_in_one_line_and_keeps_the_earlier_fit(folder, earlier_fit, text, model):
    path = folder / "record.csv"
    path.write_text(text)
    before = fingerprint(earlier_fit)
    rc, out, err = _railmr(["damper", "fit", str(path), "--model", model, "--out", str(earlier_fit),
                            "--no-progress", "--json"])
    _assert_promise(rc, out, err, True)
    if rc != 0:
        assert fingerprint(earlier_fit) == before  # a refused record leaves the earlier fit whole
        return
    doc = json.loads(out)
    assert json.loads((earlier_fit / "fit.json").read_text()) == doc and doc["model"] == model
    assert math.isfinite(doc["nrmse"]["train"]) and math.isfinite(doc["peak_error_N"])
    load_params(damper=str(earlier_fit / "damper.toml"))  # what --damper FILE reads: a valid set
    (earlier_fit / "fit.json").write_text('{"model": "spencer", "earlier": true}\n')  # the next example's
    (earlier_fit / "damper.toml").write_text("# an earlier fit\n[mr_damper]\nc0a = 21000.0\n")


# --- compare specs (railmr compare flags, and the spec recorded in the folder) ------------------

COMPARE = ["compare", "--controllers", "skyhook", "--seeds", "1", "--duration", "0.1", "--engine", "analytic",
           "--workers", "1", "--no-progress"]  # a whole comparison: 3 runs and the passive-best search
COMPARE_FAULTS = {
    "--controllers": ["", "skyhoook", "skyhook,,passive-best", "passive-best", ",", "ideal-active,skyhook"],
    "--speed-kmh": ["0", "-1", "nan", "1e300", "x", "1e-300", "5000", "100,100"],
    "--seeds": ["0", "-1", "3-1", "x", "", "1e300", "9007199254740993", "1,1"],
    "--levels": ["-1", "nan", "1e5", "paper", "papr", "inf"],
    "--duration": ["0", "-1", "nan", "inf", "1e300", "1e-4", "x"],
    "--tracks": ["nope", "periodic", "/nonexistent/track.csv", ""],
    "--workers": ["0", "-1", "100000"],
    "--engine": ["x"],
    "--damper": ["nope", "/nonexistent/damper.toml"],
}
RECORDED = {  # what compare_spec.json of an earlier study in --out may hold
    "another study": None,  # a valid spec of other settings (below)
    "garbage": "{not json",
    "a list": "[1, 2]",
    "wrong types": '{"controllers": 3, "grid": {"seeds": "x", "duration": null}}',
    "empty": "",
}


def _earlier_comparison(out: Path, recorded: str | None) -> None:
    """``out`` as an earlier comparison left it: its spec (other settings: 0.2 s) and report."""
    out.mkdir(parents=True, exist_ok=True)
    if recorded is None:
        spec = CompareSpec.from_flags("skyhook", seeds="1", duration=0.2, engine="analytic")
        recorded = json.dumps(spec.to_dict(), indent=2) + "\n"
    (out / "compare_spec.json").write_text(recorded)
    (out / "compare.md").write_text("# the earlier study\n")


FAULT_PAIRS = [(flag, value) for flag, values in COMPARE_FAULTS.items() for value in values]


@pytest.mark.slow  # a comparison that runs takes about a second
@settings(PROFILE, max_examples=max(1, EXAMPLES // 6))
@given(faults=st.lists(st.sampled_from(FAULT_PAIRS), max_size=2, unique_by=lambda pair: pair[0]),
       earlier=st.sampled_from([None, None, *RECORDED]), choice=st.sampled_from([[], [], ["--extend"], ["--replace"]]),
       json_out=st.booleans())
# Found here (issue 25): a comparison refused by a bound (exit 2) or whose best-passive search
# diverged (exit 3) had already recorded its spec, so the corrected command was refused as
# "another comparison"; and --replace moved the earlier study aside before the refusal.
@example(faults=[("--duration", "1e300")], earlier=None, choice=[], json_out=False)
@example(faults=[("--levels", "1e5")], earlier=None, choice=[], json_out=False)
@example(faults=[("--speed-kmh", "5000")], earlier="another study", choice=["--replace"], json_out=True)
def test_any_compare_flags_run_or_fail_in_one_line_and_keep_the_earlier_study(folder, faults, earlier, choice,
                                                                               json_out):
    """A comparison of the base flags with up to two of them replaced by bad (or odd) values,
    into a fresh folder or one holding an earlier study (or a damaged spec of one), with or
    without --extend or --replace: it runs (no nan in what it prints or writes), or stops in one
    line (exit 2, or 3 for a diverging run) leaving the folder as it was."""
    argv = list(COMPARE)
    for flag, value in faults:
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    out = folder / f"compare-{len(list(folder.glob('compare-*')))}"
    if earlier is not None:
        _earlier_comparison(out, RECORDED[earlier])
    before = fingerprint(out) if out.exists() else {}
    rc, printed, err = _railmr([*argv, *choice, "--out", str(out), *(["--json"] * json_out)])
    event(f"exit {rc}")
    if rc == 1:  # some runs failed: the report says so and the folder holds it
        assert "internal error" not in err and "Traceback" not in err, err
        assert (out / "compare.json").is_file()
    else:
        _assert_promise(rc, printed, err, json_out)
    if rc in (2, 3):
        assert (fingerprint(out) if out.exists() else {}) == before  # a refusal changes nothing
    else:
        assert not NAN_WORD.search((out / "compare.md").read_text())
        json.loads((out / "compare.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in compare.json"))
        if earlier == "another study" and choice == ["--replace"]:
            (previous,) = out.glob("previous-*")
            assert fingerprint(previous) == before  # moved aside whole
