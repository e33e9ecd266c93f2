"""Cross-validation of the engines (railmr validate): every check, paper and changed vehicle."""


import numpy as np
import pytest

from railmr_mj.analysis import validate as val
from railmr_mj.model.params import default_params, load_params

CHANGED = {"vehicle": {"mc": 4.3e4, "mt": 2.9e3, "Icx": 9.5e4, "Icy": 2.2e6, "l": 8.5, "ds": 1.05,
                       "b": 1.35, "dp": 0.95, "hcs": 1.1, "hts": 0.25, "htp": 0.4, "kpz": 8.1e5,
                       "ksz": 3.3e5, "csy": 4.0e4, "csz": 6.5e4, "V": 44.0}}


def assert_all_pass(result):
    failed = [c for c in result["checks"] if not c["passed"]]
    assert result["passed"] and not failed, failed


@pytest.mark.slow
def test_paper_vehicle_passes_every_check(paper_validation):
    """``railmr validate`` of the paper vehicle (20 s runs, the run tests/test_golden.py reads)."""
    assert paper_validation.code == 0
    result = paper_validation.report
    names = [c["name"] for c in result["checks"]]
    for m in ("M", "C", "K", "Fu", "Fw"):
        assert f"matrix {m} (passive)" in names and f"matrix {m} (mr)" in names
    assert "eigenvalues (passive)" in names and "eigenvalues (mr)" in names
    for track in ("random fra6", "periodic"):
        for mode in ("passive", "passive-off", "passive-on"):
            assert f"NRMSE accelerations ({track}, {mode})" in names
            assert f"RMS difference ({track}, {mode})" in names
    assert_all_pass(result)
    periodic = [r for r in result["rms"] if r["track"] == "periodic"]
    assert all(r["not_excited"] == ["roll"] for r in periodic)  # no cross-level in Eq. 24


@pytest.mark.slow
def test_changed_vehicle_passes_every_check():
    result = val.validate(load_params(overrides=CHANGED), duration=3.0)  # 2 s of metrics after the settle
    assert_all_pass(result)


def test_checks_detect_a_wrong_matrix(monkeypatch):
    """A 1 % error in MuJoCo's stiffness must fail the matrix and eigenvalue checks."""
    real = val.mujoco_matrices

    def off(params, config, wheelset_input="paper"):
        m = real(params, config, wheelset_input)
        return type(m)(m.M, m.C, 1.01 * m.K, m.Fu, m.Fw, m.config, m.wheelset_input)

    monkeypatch.setattr(val, "mujoco_matrices", off)
    p = default_params()
    failed = {c.name for c in val.matrix_checks(p) + val.eigenvalue_checks(p) if not c.passed}
    assert {"matrix K (passive)", "matrix K (mr)", "eigenvalues (passive)", "eigenvalues (mr)"} <= failed
    assert "matrix M (passive)" not in failed


def test_eigenvalue_matching_and_nan_fails():
    lam = np.array([-1 + 5j, -1 - 5j, -3.0])
    assert val._match_eigenvalues(lam, lam[::-1]) == 0.0
    assert val._match_eigenvalues(lam, lam * 1.01) == pytest.approx(0.01)
    assert not val.Check("x", float("nan"), 1.0).passed


@pytest.mark.slow
def test_cli_json_and_exit_code(paper_validation):
    """``railmr validate --json`` as the command line runs it (the session's one validation,
    tests/artefacts.py): exit 0 and a JSON report whose checks carry their numbers."""
    assert paper_validation.code == 0
    out = paper_validation.report
    assert out["passed"] is True
    assert {"name", "value", "tolerance", "passed"} <= set(out["checks"][0])
