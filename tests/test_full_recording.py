"""A Rerun recording of a full-vehicle run (``railmr run --model full --rerun``): the lateral
entities, the lateral motion drawn in 3D by the scene's factor about the track's line, and the
lateral comfort indices in the metrics table (docs/lateral.md, "Sweeps and recordings of the
full vehicle"). One 0.5 s run, recorded at 10 Hz, read back with Rerun's reader."""

from __future__ import annotations

import json
from collections import defaultdict
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from railmr_mj.analysis import comfort  # noqa: E402
from railmr_mj.apps import cli  # noqa: E402
from railmr_mj.apps.recording import default_exaggeration, lateral_entities, lateral_scene_entities  # noqa: E402
from railmr_mj.apps.recording_entities import flange_clearance, frame_indices  # noqa: E402
from railmr_mj.apps.recording_metrics import comfort_cell, metric_cell  # noqa: E402
from railmr_mj.model.track import wheelset_offsets  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.vocabulary import WHEELSET_NUMBERS  # noqa: E402

FPS = 10.0
SPEC = RunSpec(model="full", duration=0.5, settle=0.2, seed=3)
ARGS = ["run", "--model", "full", "--duration", "0.5", "--settle", "0.2", "--seed", "3",
        "--rerun-fps", str(FPS)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The recording `railmr run --model full --rerun` writes, with the run's arrays and report
    (its --out: timeseries.npz and summary.json, so the run is simulated once)."""
    folder = tmp_path_factory.mktemp("full_rec")
    path = folder / "full.rrd"
    assert cli.main(ARGS + ["--rerun", str(path), "--out", str(folder)]) == 0
    with np.load(folder / "timeseries.npz") as npz:
        res = SimpleNamespace(**{k: npz[k] for k in npz.files}, spec=SPEC)
    res.dt = float(res.t[1] - res.t[0])
    report = json.loads((folder / "summary.json").read_text())
    return path, SPEC.load_params(), res, report


READ = {"/flange_clearance/left", "/wheelset_lateral/2", "/creep_force/4", "/acceleration/passenger_lateral/rl",
        "/car_body", "/summary/metrics", *(f"/wheelset/{j}" for j in WHEELSET_NUMBERS)}


def _chunks(path):
    """entity → temporal row count, entity of :data:`READ` → {column: values of its rows}
    (temporal and static), and the blueprint's content as text."""
    reader = RrdReader(path)
    temporal, values = defaultdict(int), defaultdict(lambda: defaultdict(list))
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        if not chunk.is_static:
            temporal[chunk.entity_path] += batch.num_rows
        if chunk.entity_path not in READ:
            continue
        for name in batch.schema.names:
            values[chunk.entity_path][name] += batch.column(name).to_pylist()
    (store,) = reader.blueprints()
    blueprint = json.dumps([c.to_record_batch().to_pylist() for c in reader.stream(store=store)], default=str)
    return temporal, values, blueprint


@pytest.mark.slow  # a full run and its recording: about 1.5 s
def test_a_full_run_recording_has_the_lateral_entities_and_motion(recorded):
    path, params, res, report = recorded
    temporal, values, blueprint = _chunks(path)
    n = len(res.t)
    for ent in lateral_entities():
        rows = 2 if ent.startswith("flange_clearance/") else n  # ±δ: its first and last sample
        assert temporal[f"/{ent}"] == rows, ent
    assert values["/flange_clearance/left"]["Scalars:scalars"] == [[flange_clearance(res)]] * 2 == [[0.0075]] * 2
    np.testing.assert_array_equal(np.ravel(values["/wheelset_lateral/2"]["Scalars:scalars"]),
                                  res.wheelset_lateral[:, 1])
    np.testing.assert_array_equal(np.ravel(values["/creep_force/4"]["Scalars:scalars"]), res.creep_force[:, 3])
    np.testing.assert_array_equal(np.ravel(values["/acceleration/passenger_lateral/rl"]["Scalars:scalars"]),
                                  res.lateral[:, 4])
    idx = frame_indices(n, res.dt, FPS)
    for ent in lateral_scene_entities():
        assert temporal[f"/{ent}"] == len(idx), ent

    # 3D: each body's drawn lateral position is ex·(its y − the track's line) + the line, the
    # line fitted here independently through the track centreline under the four wheelsets.
    ex = default_exaggeration([res])
    assert ex == 5.0  # level 1 of fra6: ×200 over paper×26.24, rounded down to 1-2-5
    v = params.vehicle
    x_w = v.l + v.b - wheelset_offsets(v)
    centre = 0.5 * (res.lateral_rails[:, 0::2] + res.lateral_rails[:, 1::2])
    slope, y0 = np.polyfit(x_w, centre[idx].T, 1)  # (F,) each
    car = np.array(values["/car_body"]["Transform3D:translation"]).reshape(-1, 3)
    np.testing.assert_allclose(car[:, 1], y0 + ex * (res.q[idx, 9] - y0), rtol=0, atol=1e-9)
    yaw = np.array(values["/car_body"]["Transform3D:quaternion"]).reshape(-1, 4)[:, 2]  # xyzw: z ≈ ψ/2 (small pitch, roll)
    np.testing.assert_allclose(2 * yaw, slope + ex * (res.q[idx, 10] - slope), rtol=0, atol=2e-5)
    for j in WHEELSET_NUMBERS:
        ws = np.array(values[f"/wheelset/{j}"]["Transform3D:translation"]).reshape(-1, 3)
        ref = y0 + slope * x_w[j - 1]
        drawn = ref + ex * (res.q[idx, 15 + 2 * (j - 1)] - ref)
        np.testing.assert_allclose(ws[:, 1], drawn, rtol=0, atol=1e-9)
    assert np.ptp(car[:, 1]) > 0 and np.ptp(yaw) > 0  # it moves

    # The metrics table lists the lateral comfort indices and RMS set as `railmr run` prints them.
    (table,) = values["/summary/metrics"]["TextDocument:text"][0]
    metrics = report["metrics"]
    for loc in comfort.LOCATIONS:
        value = metrics[comfort.metric_name(loc, "wd_rms")]
        assert f"| {loc} wd_rms | m/s² | {comfort_cell(value)} |" in table
    assert f"| lateral_car | m/s² | {metric_cell(metrics['lateral_car'])} |" in table
    assert "| car n_mv | 1 | – |" in table and "longitudinal part a_XP95 is zero" in table

    # The blueprint shows them: the lateral tabs and the creep arrows in the 3D views.
    for name in ("Wheelset lateral (m)", "wheelset 1 lateral", "Creep forces (N)", "car lateral",
                 "Wd-weighted lateral acceleration", "/creep_force/arrows"):
        assert name in blueprint, name
