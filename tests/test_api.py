"""The Python API: examples/notebook_api.py runs, and a RunSpec replays through the CLI exactly.

The README's own snippet is run by tests/test_docs.py.
"""

from __future__ import annotations

import json
import runpy
import warnings
from pathlib import Path

import numpy as np
import pytest

import railmr_mj as rm
from railmr_mj.apps import cli
from railmr_mj.apps.run_args import parse_run_command

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "notebook_api.py"


def test_example_runs(capsys):
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert "vertical" in out and "replay: railmr run --mode semiactive-comfort" in out


def test_runspec_replays_bit_for_bit(capsys):
    spec = rm.RunSpec(mode="semiactive", track="periodic", duration=1.5, seed=4, settle=0.5)
    res = rm.simulate(spec)
    again, _ = parse_run_command(spec.command())
    assert again == rm.RunSpec(**{**spec.to_dict(), "level": None})  # periodic: no level
    assert cli.main(spec.command()[1:] + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rms"] == res.rms(spec.t_start)


def test_a_run_shorter_than_twice_its_settle_time_warns_and_metrics_have_one_spelling():
    with pytest.warns(rm.SettleWarning, match="^duration 1 s is shorter than twice settle 1 s: the metrics "
                                              "start at t = 0.5 s"):
        res = rm.simulate(rm.RunSpec(track="periodic", duration=1.0))
    metrics = res.metrics(t_start=0.5)
    assert "comfort_car_wb_rms" in metrics and not [k for k in metrics if "." in k]  # the tables' names
    assert metrics["comfort.car.wb_rms"] == metrics["comfort_car_wb_rms"]  # the old spelling still reads
    with warnings.catch_warnings():
        warnings.simplefilter("error", rm.SettleWarning)
        rm.simulate(rm.RunSpec(track="periodic", duration=1.0, settle=0.5))  # long enough: silent


def test_runspec_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown --mode"):
        rm.RunSpec(mode="magic")
    with pytest.raises(ValueError, match="--duration"):
        rm.RunSpec(duration=0.0)
    with pytest.raises(ValueError, match="unknown --track"):
        rm.RunSpec(track="fra9")


def test_dir_lists_every_lazy_name_and_each_resolves():
    names = dir(rm)
    for name in rm.__all__:
        assert name in names, name
        assert getattr(rm, name) is not None
    for name in ("RunSpec", "Result", "load_params", "psd", "comfort_of", "load_results"):
        assert name in names
    f, pxx = rm.psd(np.sin(2 * np.pi * 5.0 * np.arange(0, 8, 1e-3)), 1e-3)
    assert abs(f[np.argmax(pxx)] - 5.0) < 0.5  # a 5 Hz sine peaks at 5 Hz
