"""``railmr validate --model full`` (docs/lateral.md): the full vehicle's eigenvalues and time
runs on both engines, their RMS side by side, in the keys of ``railmr validate``."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from railmr_mj.analysis import validate_full
from railmr_mj.apps.cli import EXIT_BAD_INPUT, main


@pytest.fixture(scope="module")
def report():
    """The CLI's JSON of a short validation at one speed (module-scoped: capsys is per test)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["validate", "--model", "full", "--json", "--duration", "0.3",
                     "--speed-kmh", "300"])
    return code, json.loads(out.getvalue())


@pytest.mark.slow
def test_validate_full_json_passes_with_its_keys(report):
    code, result = report
    assert code == 0 and result["passed"] is True
    assert set(result) == {"passed", "model", "checks", "rms", "units"} and result["model"] == "full"
    names = [c["name"] for c in result["checks"]]
    assert names[0] == "eigenvalues (300 km/h)"
    assert sum(n.startswith("NRMSE") for n in names) == 2  # passive, passive-on: no controller
    assert sum(n.startswith("RMS difference") for n in names) == len(validate_full.VALIDATE_MODES)
    for c in result["checks"]:
        assert set(c) == {"name", "value", "tolerance", "passed", "detail"} and c["passed"]
        assert 0 < c["value"] < c["tolerance"]
    assert [r["mode"] for r in result["rms"]] == list(validate_full.VALIDATE_MODES)
    for r in result["rms"]:
        assert set(r["analytic"]) == set(r["mujoco"]) == set(validate_full.SIGNALS)
        assert r["not_excited"] == []
    text = validate_full.format_report(result)
    assert text.endswith("PASSED") and "creep_4" in text


def test_a_speed_above_the_critical_one_is_refused_in_one_line(capsys):
    assert main(["validate", "--model", "full", "--speed-kmh", "200,600"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "600" in err and "unstable" in err, err
    assert main(["validate", "--speed-kmh", "200"]) == EXIT_BAD_INPUT  # vertical: no speeds
    assert "--model full" in capsys.readouterr().err
