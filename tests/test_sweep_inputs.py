"""A sweep's runs read their input files where the client planned them (a Dask worker on
another machine, or after an edit during the sweep): a file that differs fails that run with
one line, before any computing (docs/cluster.md)."""

from __future__ import annotations

from railmr_mj.apps.sweep_case import execute_case
from railmr_mj.apps.sweep_spec import SweepSpec


def _csv_case(tmp_path):
    track = tmp_path / "measured.csv"
    track.write_text("distance_m,z_right_m,z_left_m\n0.0,0.0,0.0\n50.0,0.001,0.0\n100.0,0.0,0.001\n")
    spec = SweepSpec(tracks=[str(track)], modes=["passive"], duration=0.2, speeds=[100.0], seeds=[1])
    (case,) = spec.cases()
    assert case.track_sha256 is not None
    return track, case


def test_a_track_file_that_differs_from_the_plan_fails_its_run(tmp_path):
    track, case = _csv_case(tmp_path)
    track.write_text(track.read_text().replace("0.001,0.0\n", "0.002,0.0\n"))
    out = execute_case(case.to_dict())
    assert out["status"] == "failed" and out["error_type"] == "SweepError"
    assert "differs from the one the sweep was planned with" in out["error"]
    assert out["error"].count("\n") == 0


def test_a_track_file_missing_on_the_worker_fails_its_run(tmp_path):
    track, case = _csv_case(tmp_path)
    track.unlink()
    out = execute_case(case.to_dict())
    assert out["status"] == "failed" and "cannot be read here" in out["error"]
    assert "same paths" in out["error"]
