"""Extension seams: a controller and a metric registered at run time reach a ``run`` summary
and a sweep table with no other edit; engines and devices are read from their registries."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from controllers.passive import ConstantVoltage
from controllers.registry import MODES, register
from railmr_mj.analysis.metrics import METRICS, register_metric
from railmr_mj.apps import cli
from railmr_mj.apps.run_args import mode_help
from railmr_mj.apps.sweep import SweepSpec, column_types, run_sweep
from railmr_mj.sim.devices import DEVICES
from railmr_mj.sim.engines import ENGINES


@pytest.fixture
def toy_registrations():
    """A 6 V controller and a peak-vertical-acceleration metric, removed afterwards."""
    register("toy-6v", "constant 6 V (test)", "Toy 6 V", dict(color="k"), "test")(
        lambda params, dt, wheelset_input: ConstantVoltage(6.0, dt=dt))

    @register_metric("toy_peak_vertical", "m/s²", "largest |z̈c| (test)")
    def _peak(result, t_start):
        return float(np.max(np.abs(result.qdd[result.window(t_start), 0])))

    yield
    MODES.pop("toy-6v")
    METRICS.pop("toy_peak_vertical")


def test_toy_controller_and_metric_in_run_summary(toy_registrations, tmp_path, capsys):
    assert "toy-6v" in mode_help()
    out = tmp_path / "run"
    assert cli.main(["run", "--mode", "toy-6v", "--duration", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    peak = summary["metrics"]["toy_peak_vertical"]
    assert summary["units"]["toy_peak_vertical"] == "m/s²"
    # The peak of a signal is at least its RMS: the metric was computed on this run.
    assert peak >= summary["rms"]["vertical"] > 0
    assert "toy_peak_vertical" in capsys.readouterr().out  # the printout lists it too
    # 6 V lies between 0 V and 12 V: its damper force RMS lies between theirs.
    f = {}
    for mode in ("passive-off", "passive-on"):
        cli.main(["run", "--mode", mode, "--duration", "1", "--json"])
        f[mode] = json.loads(capsys.readouterr().out)["rms"]["damper_force"]
    assert f["passive-off"] < summary["rms"]["damper_force"] < f["passive-on"]


def test_toy_controller_and_metric_in_sweep_table(toy_registrations, tmp_path):
    assert "toy_peak_vertical" in column_types()
    spec = SweepSpec(modes=["toy-6v", "passive"], seeds=[2], duration=1.0, engine="analytic")
    # In-process: a run-time registration lives in this process only (pool workers import
    # the registries afresh; register there from a module they import).
    report = run_sweep(spec, tmp_path, workers=1, progress=False)
    rows = list(csv.DictReader(open(report.results_csv)))
    assert {r["mode"] for r in rows} == {"toy-6v", "passive"}
    for r in rows:
        assert r["status"] == "ok"
        assert float(r["toy_peak_vertical"]) >= float(r["rms_vertical"]) > 0


def test_choices_come_from_the_registries(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    text = re.sub(r"-\s+", "-", " ".join(capsys.readouterr().out.split()))  # argparse wraps at "-"
    for name in (*ENGINES, *DEVICES, *MODES):
        assert name in text
    assert set(ENGINES) == {"analytic", "mujoco"}
    assert {"spencer-mr", "viscous", "ideal-force", "ideal-semiactive"} <= set(DEVICES)
