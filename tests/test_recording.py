"""Rerun recordings: written from a Result only, read back with Rerun's own reader."""

from __future__ import annotations

import json
from collections import defaultdict
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rerun")
import pyarrow as pa  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

from controllers.registry import make_controller  # noqa: E402
from railmr_mj.analysis import comfort, weighting  # noqa: E402
from railmr_mj.apps import cli  # noqa: E402
from railmr_mj.apps.layout import run_colors  # noqa: E402
from railmr_mj.apps.recording import (  # noqa: E402
    DEFAULT_EXAGGERATION,
    TIMELINE,
    comfort_entities,
    default_exaggeration,
    frame_indices,
    record,
    record_comparison,
    scene_entities,
    summary_entities,
    time_series_entities,
)
from railmr_mj.apps.recording_metrics import comfort_cell, metric_cell, run_metrics  # noqa: E402
from railmr_mj.manifest import manifest  # noqa: E402
from railmr_mj.model import track  # noqa: E402
from railmr_mj.model.paper_level import paper_level  # noqa: E402
from railmr_mj.model.params import default_params  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.scenario import Scenario  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402
from railmr_mj.vocabulary import DAMPERS  # noqa: E402

DURATION = 1.0


def _run(mode: str):
    params = default_params()
    profile = track.random_track_for_run("fra6", DURATION, params.vehicle, seed=3)
    controller = None
    if mode == "semiactive":
        controller, mode = make_controller("semiactive", params), "controlled"
    sc = Scenario(params=params, profile=profile, duration=DURATION, mode=mode, controller=controller)
    return params, simulate(sc, engine="analytic")


def _read(path):
    """entity → (temporal rows on sim_time, static rows, component column names)."""
    temporal, static, columns = defaultdict(int), defaultdict(int), defaultdict(set)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        ent = chunk.entity_path
        columns[ent].update(batch.schema.names)
        if chunk.is_static:
            static[ent] += batch.num_rows
        else:
            assert TIMELINE in batch.schema.names
            temporal[ent] += batch.num_rows
    return temporal, static, columns


@pytest.fixture(scope="module")
def passive_on(tmp_path_factory):
    params, res = _run("passive-on")
    path = tmp_path_factory.mktemp("rec") / "passive_on.rrd"
    man = manifest({"mode": "passive-on"}, "analytic", params, 3, len(res.t) - 1, res.dt, ["test"], res.wall_time)
    out = record(res, params, path, exaggeration=150.0, manifest=man)
    return params, res, out


def test_recording_has_every_entity_and_full_rate_series(passive_on):
    params, res, path = passive_on
    assert path.exists() and path.stat().st_size > 0
    temporal, static, columns = _read(path)
    n = len(res.t)
    for ent in time_series_entities():
        assert temporal[f"/{ent}"] == n, ent  # one row per Result sample, bulk-logged
        assert "Scalars:scalars" in columns[f"/{ent}"]
    frames = len(frame_indices(n, res.dt))
    assert frames == 51  # 1 s at 50 Hz from t = 0
    for ent in scene_entities(params):
        assert temporal[f"/{ent}"] == frames, ent
    for ent in ("car_body", "truck/leading", "truck/trailing", "wheelset/1", "wheelset/4"):
        assert "Transform3D:translation" in columns[f"/{ent}"]
    for ent in ("damper/lr/force", "damper/tl/voltage_command", "acceleration/car/vertical",
                "acceleration/passenger/fr", "spring/secondary_vertical_lr",
                "spring/primary_lateral_4l", "rail/right", "rail/left", "damper/ll/strut"):
        assert f"/{ent}" in temporal, ent
    for ent in ("description", "hysteresis/lr/loop", "car_body/passenger_points", "car_body"):
        assert static[f"/{ent}"] >= 1, ent


def test_recording_holds_exactly_the_listed_entities(passive_on):
    """Nothing temporal beyond the two lists; every temporal entity has its static style, and
    the static-only entities are the documented ones."""
    params, res, path = passive_on
    temporal, static, _ = _read(path)
    listed = {f"/{e}" for e in time_series_entities() + scene_entities(params)}
    summary = {f"/{e}" for e in summary_entities()}  # the running Wb RMS, from the settle time
    assert set(temporal) == listed | summary
    assert all(temporal[e] == len(res.t) - res.window(0.5).start for e in summary)  # 1 s run: t ≥ 0.5 s
    static_only = {"/", "/__properties", "/description", "/details", "/car_body/passenger_points",
                   "/summary/metrics"}
    static_only |= {f"/hysteresis/{d}/{leaf}" for d in DAMPERS for leaf in ("loop", "axes", "axes/labels")}
    assert set(static) == listed | summary | static_only


def _blueprint(path):
    """{blueprint entity: {component column: first value}} of the file's blueprint."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    out = defaultdict(dict)
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        ent = chunk.entity_path
        if ent.startswith("/view/"):
            ent = "/view/" + ent.split("/")[2]  # a view's properties are child entities
        for name in batch.schema.names:
            if ":" in name:
                out[ent][name] = batch.column(name).to_pylist()[0]
    return out


def _blueprint_views(path):
    """[(class, origin, content rules)] of every view of the file's blueprint."""
    return [(v["ViewBlueprint:class_identifier"][0], v["ViewBlueprint:space_origin"][0],
             v.get("ViewContents:query", ["$origin/**"]))
            for e, v in _blueprint(path).items() if e.startswith("/view/")]


def _matches(rule: str, origin: str, entity: str) -> bool:
    path = rule.removeprefix("+ ").replace("$origin", origin.rstrip("/"))
    if path.endswith("/**"):
        base = path[:-3]
        return entity == base or entity.startswith(base + "/") or base == ""
    return entity == path


def _logged_and_views(path):
    """(every logged entity, the blueprint's views, their kinds sorted)."""
    temporal, static, _ = _read(path)
    views = _blueprint_views(path)
    return set(temporal) | set(static), views, sorted(kind for kind, _, _ in views)


def test_blueprint_views_show_logged_entities(passive_on):
    """Every view's origin and every inclusion rule of the blueprint finds a logged entity, and
    every logged series and 3D entity is shown by some view."""
    params, _, path = passive_on
    logged, views, kinds = _logged_and_views(path)
    # Summary: the whole vehicle, the metrics table, Wb and its running RMS at 5 locations (no
    # C_Cz in 1 s). Mechanism: close-up and vehicle from ahead; About and Details; one plot per
    # quantity (layout.py).
    assert kinds == ["2D"] * 4 + ["3D"] * 3 + ["TextDocument"] * 3 + ["TimeSeries"] * (35 + 10)
    assert not any("cc_z" in r for _, _, rules in views for r in rules)  # no C_Cz in 1 s
    for kind, origin, rules in views:
        for rule in rules:
            assert rule.startswith(("+ ", "$origin")), rule
            assert any(_matches(rule, origin, e) for e in logged), (kind, origin, rule)
    shown = {e for e in logged for kind, origin, rules in views
             if any(_matches(r, origin, e) for r in rules)}
    for ent in time_series_entities() + scene_entities(params) + summary_entities():
        assert f"/{ent}" in shown, ent
    assert {"/description", "/hysteresis/tl/loop", "/summary/metrics"} <= shown


def test_comfort_series_are_the_weighted_accelerations_and_c_cz(tmp_path):
    """A run longer than the 5 s C_Cz window logs C_Cz(t) from its first full window, and its
    blueprint shows it; the values are the comfort module's."""
    params = default_params()
    profile = track.random_track_for_run("fra6", 6.0, params.vehicle, seed=3)
    res = simulate(Scenario(params=params, profile=profile, duration=6.0, mode="passive"), engine="analytic")
    path = record(res, params, tmp_path / "comfort.rrd", fps=5.0)
    temporal, _, _ = _read(path)
    window = int(round(comfort.CC_WINDOW / res.dt))
    for ent in comfort_entities():
        assert temporal[f"/{ent}"] == len(res.t) - window + 1, ent
    views = _blueprint_views(path)
    assert sum(kind == "TimeSeries" for kind, _, _ in views) == 35 + 15  # the summary's C_Cz(t) too
    cc_views = [rules for _, _, rules in views if any("cc_z" in r for r in rules)]
    # the mechanism's comfort cells with their Wb line; the summary's C_Cz(t) plots alone
    assert sorted(len(rules) for rules in cc_views) == [1] * 5 + [2] * 5
    got = {}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path in ("/comfort/rr/wb", "/comfort/rr/cc_z") and not chunk.is_static:
            got[chunk.entity_path] = np.concatenate(
                [np.asarray(v, dtype=float).ravel()
                 for v in chunk.to_record_batch().column("Scalars:scalars").to_pylist()])
    wb = weighting.apply("Wb", res.passenger[:, 2], res.dt)
    np.testing.assert_allclose(got["/comfort/rr/wb"], wb, rtol=1e-12, atol=1e-15)
    cc = comfort.running_rms(wb, res.dt, comfort.CC_WINDOW)
    np.testing.assert_allclose(got["/comfort/rr/cc_z"], cc, rtol=1e-12, atol=1e-15)
    assert got["/comfort/rr/cc_z"].max() == pytest.approx(
        comfort.comfort_of(res, 0.0)["rr"].cc_z_max, rel=1e-12)


def test_recorded_values_are_the_results(passive_on):
    """The series hold the Result's numbers; 3D motions are exaggerated kinematics."""
    params, res, path = passive_on
    got = {}
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            continue
        if chunk.entity_path in ("/damper/lr/force", "/acceleration/passenger/rl", "/car_body"):
            got.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())

    def col(ent, name):
        table = pa.Table.from_batches(got[ent]).sort_by(TIMELINE)
        return np.array(table.column(name).combine_chunks().flatten().to_pylist(), dtype=float)

    np.testing.assert_array_equal(col("/damper/lr/force", "Scalars:scalars"), res.force[:, 0])
    np.testing.assert_array_equal(col("/acceleration/passenger/rl", "Scalars:scalars"), res.passenger[:, 3])
    z = col("/car_body", "Transform3D:translation").reshape(-1, 3)[:, 2]
    idx = frame_indices(len(res.t), res.dt)
    v = params.vehicle
    design = params.geometry.wheel_radius + v.hwp + abs(v.htp) + v.hts + v.hcs
    # Exaggerated ×150 about the vehicle's quasi-static pose on the rail plane of the frame:
    # heave s·mean(rails), s = dp/a for the paper's wheelset reading.
    ref = v.dp / v.a * res.rails[idx].mean(axis=1)
    np.testing.assert_allclose(z, design + ref + 150.0 * (res.q[idx, 0] - ref), rtol=1e-6, atol=1e-6)


def test_controlled_run_records_desired_force(tmp_path):
    params, res = _run("semiactive")
    path = record(res, params, tmp_path / "semi.rrd", fps=25.0, exaggeration=100.0, about_track=False)
    temporal, _, _ = _read(path)
    assert temporal["/damper/tr/force_desired"] == len(res.t)
    assert temporal["/car_body"] == len(frame_indices(len(res.t), res.dt, 25.0)) == 26
    assert np.isfinite(res.force_desired[-1]).all()
    assert RrdReader(path).blueprints()  # the layout travels with the file
    batches = [c.to_record_batch() for c in RrdReader(path).stream()
               if c.entity_path == "/truck/trailing" and not c.is_static]
    table = pa.Table.from_batches(batches).sort_by(TIMELINE)
    xyz = np.array(table.column("Transform3D:translation").combine_chunks().flatten().to_pylist())
    v = params.vehicle
    idx = frame_indices(len(res.t), res.dt, 25.0)
    design = params.geometry.wheel_radius + v.hwp + abs(v.htp)
    # about_track=False: absolute motions ×100 about the design position (zt2 = q[6]).
    np.testing.assert_allclose(xyz.reshape(-1, 3)[:, 2], design + 100.0 * res.q[idx, 6], atol=1e-6)


def test_bad_arguments(tmp_path, passive_on):
    params, res, _ = passive_on
    with pytest.raises(ValueError, match="exaggeration"):
        record(res, params, tmp_path / "x.rrd", exaggeration=0.0)
    with pytest.raises(ValueError, match="fps"):
        record(res, params, tmp_path / "x.rrd", fps=-1)
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OSError):  # a recording under a regular file cannot be written
        record(res, params, tmp_path / "a_file" / "x.rrd")


def test_blueprint_fixes_grids_panels_and_cameras(passive_on):
    """What keeps the layout readable at any window size: every grid has fixed columns, the
    blueprint and selection panels are collapsed and the time panel compact, every plot's
    legend is off, and the two 3D views have their own cameras (close-up, whole vehicle)."""
    params, _, path = passive_on
    bp = _blueprint(path)
    grids = [c for e, c in bp.items() if e.startswith("/container/") and c["ContainerBlueprint:container_kind"] == [4]]
    assert len(grids) == 10 and all(c.get("ContainerBlueprint:grid_columns") for c in grids)
    assert sorted(c["ContainerBlueprint:grid_columns"][0] for c in grids) == [2, 2, 2, 2, 2, 3, 3, 3, 4, 4]
    for panel in ("/blueprint_panel", "/selection_panel"):
        assert bp[panel]["PanelBlueprint:state"] == [2]  # Collapsed
    assert bp["/time_panel"]["TimePanelBlueprint:state"] == [2]  # the compact bar
    series = [v for e, v in bp.items() if v.get("ViewBlueprint:class_identifier") == ["TimeSeries"]]
    legends = [v["PlotLegend:visible"] == [True] for v in series]
    assert legends.count(True) == 10 and legends.count(False) == 35  # legends on in the summary only
    targets = sorted(v["EyeControls3D:look_target"][0][0] for v in bp.values() if "EyeControls3D:look_target" in v)
    assert targets == [0.0, 0.0, pytest.approx(params.vehicle.l + 1.0)]  # the whole car twice, the leading truck


@pytest.fixture(scope="module")
def comparison(tmp_path_factory, passive_on):
    params, res_on, _ = passive_on
    _, res_semi = _run("semiactive")
    path = tmp_path_factory.mktemp("cmp") / "cmp.rrd"
    runs = {"passive-on": res_on, "semiactive": res_semi}
    return params, runs, record_comparison(runs, params, path, fps=25.0, manifests={"semiactive": {"seed": 3}})


def test_comparison_holds_every_run_under_its_name(comparison):
    params, runs, path = comparison
    temporal, static, _ = _read(path)
    n = len(next(iter(runs.values())).t)
    frames = len(frame_indices(n, runs["semiactive"].dt, 25.0))
    listed = set()
    for i, name in enumerate(runs):
        listed |= {f"/{name}/{e}" for e in summary_entities(reference=i == 0)}
        for ent in time_series_entities():
            assert temporal[f"/{name}/{ent}"] == n, (name, ent)
        for ent in scene_entities(params):
            assert temporal[f"/{name}/{ent}"] == frames, (name, ent)
        listed |= {f"/{name}/{e}" for e in time_series_entities() + scene_entities(params)}
        assert static[f"/{name}/details"] == 1 and static[f"/{name}/hysteresis/lr/loop"] == 1
    assert set(temporal) == listed  # nothing at the root but the documents
    assert static["/description"] == 1 and static["/summary/metrics"] == 1 and "/details" not in static


def test_comparison_values_and_colours_are_each_runs(comparison):
    """Each run's lines hold its own Result, in its run colour, named after it."""
    _, runs, path = comparison
    values, styles = defaultdict(list), {}
    for chunk in RrdReader(path).stream():
        ent, batch = chunk.entity_path, chunk.to_record_batch()
        if ent.endswith("/damper/tr/force"):
            if chunk.is_static:
                styles[ent] = (batch.column("SeriesLines:names").to_pylist()[0],
                               batch.column("SeriesLines:colors").to_pylist()[0])
            else:
                values[ent] += [x for v in batch.column("Scalars:scalars").to_pylist() for x in v]
    colors = run_colors(list(runs))
    for name, res in runs.items():
        np.testing.assert_array_equal(values[f"/{name}/damper/tr/force"], res.force[:, 2])
        label, (rgba,) = styles[f"/{name}/damper/tr/force"]
        assert label == [f"{name}: tr force (N)"]
        r, g, b, a = colors[name]
        assert rgba == (r << 24) | (g << 16) | (b << 8) | a
    assert not np.array_equal(runs["passive-on"].force, runs["semiactive"].force)


def test_comparison_blueprint_overlays_the_runs(comparison):
    """One 3D close-up per run side by side; every plot and loop has one line per run."""
    _, runs, path = comparison
    logged, views, kinds = _logged_and_views(path)
    # the summary adds a whole-vehicle view per run, the metrics table and, at each of the 5
    # locations, Wb, its difference to the first run and its running RMS
    assert kinds == ["2D"] * 4 + ["3D"] * 4 + ["TextDocument"] * 4 + ["TimeSeries"] * (35 + 15)
    for kind, origin, rules in views:
        assert all(any(_matches(r, origin, e) for e in logged) for r in rules), (kind, origin, rules)
        if kind in ("TimeSeries", "2D") and not any("wb_difference" in r for r in rules):
            for name in runs:
                assert any(r.startswith(f"+ /{name}/") for r in rules), (kind, rules)
    scenes = sorted(origin for kind, origin, _ in views if kind == "3D")
    assert scenes == ["/passive-on", "/passive-on", "/semiactive", "/semiactive"]
    differences = [rules for _, _, rules in views if any("wb_difference" in r for r in rules)]
    assert len(differences) == 5 and all(r == [r[0]] and r[0].startswith("+ /semiactive/") for r in differences)


def test_comparison_rejects_bad_runs(comparison, tmp_path):
    params, runs, _ = comparison
    with pytest.raises(ValueError, match="two or more"):
        record_comparison({"a": runs["semiactive"]}, params, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="plain entity name"):
        record_comparison({"a/b": runs["semiactive"], "c": runs["passive-on"]}, params, tmp_path / "x.rrd")
    other = track.random_track_for_run("fra6", DURATION, params.vehicle, seed=4)
    res4 = simulate(Scenario(params=params, profile=other, duration=DURATION, mode="passive"), engine="analytic")
    with pytest.raises(ValueError, match="same track"):
        record_comparison({"a": runs["semiactive"], "b": res4}, params, tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()


# ---- the summary tab -------------------------------------------------------------------------

def _containers_and_views(path):
    """({"container/<id>": fields}, {"view/<id>": fields}) of the file's blueprint."""
    bp = _blueprint(path)
    return ({e[1:]: v for e, v in bp.items() if e.startswith("/container/")},
            {e[1:]: v for e, v in bp.items() if e.startswith("/view/")})


def _root_tabs(containers):
    inner = {c for v in containers.values() for c in v["ContainerBlueprint:contents"]}
    (root,) = [c for c in containers if c not in inner]
    return containers[root]


def _views_under(key, containers, views):
    """The views of container ``key`` and of the containers in it, in order."""
    if key in views:
        return [views[key]]
    return [v for k in containers[key]["ContainerBlueprint:contents"] for v in _views_under(k, containers, views)]


def test_summary_tab_opens_first_and_every_view_has_a_title(comparison):
    """The root is two tabs, Summary (open) then Mechanism; the summary's plots are the car
    body's column and one tab per passenger point (the highest Wb RMS open), a line per run named
    and coloured after it; every view and tab has a title."""
    params, runs, path = comparison
    containers, views = _containers_and_views(path)
    root = _root_tabs(containers)
    summary, mechanism = root["ContainerBlueprint:contents"]
    assert root["ContainerBlueprint:container_kind"] == [1] and root["ContainerBlueprint:active_tab"] == [summary]
    assert containers[summary]["ContainerBlueprint:display_name"] == ["Summary: passive-on, semiactive"]
    assert containers[mechanism]["ContainerBlueprint:display_name"] == ["Mechanism: 3D, motions, dampers"]
    assert all(v.get("ViewBlueprint:display_name", [""])[0] for v in views.values())  # a title on every view
    names = [v["ViewBlueprint:display_name"][0] for v in _views_under(summary, containers, views)]
    assert names[:3] == ["Metrics from t = 0.5 s (as railmr run prints them)",
                         "passive-on (blue): whole vehicle", "semiactive (orange): whole vehicle"]
    assert names[3:6] == ["car body: Wb-weighted vertical acceleration (m/s²)",
                          "car body: Wb-weighted, run − passive-on (m/s²)",
                          "car body: running Wb RMS from t = 0.5 s (m/s²)"]
    assert len(names) == 3 + 5 * 3 and len(set(names)) == len(names)
    tabs = [c for c in containers.values() if c.get("ContainerBlueprint:display_name") == ["Passenger points"]]
    (points,) = tabs
    worst = max(("fr", "fl", "rr", "rl"),
                key=lambda p: comfort.comfort_of(runs["passive-on"], 0.5)[p].wb_rms)
    assert containers[points["ContainerBlueprint:active_tab"][0]]["ContainerBlueprint:display_name"] == [
        f"Passenger {worst}"]
    # The Wb lines are the comfort series, named after the run and in its colour in the summary.
    colors = run_colors(list(runs))
    (wb_view,) = [v for v in views.values()
                  if v["ViewBlueprint:display_name"] == ["car body: Wb-weighted vertical acceleration (m/s²)"]]
    assert wb_view["ViewContents:query"] == ["+ /passive-on/comfort/car/wb", "+ /semiactive/comfort/car/wb"]
    view_id = next(k for k, v in views.items() if v is wb_view)
    overrides = _overrides(path, view_id)
    assert set(overrides) == {f"/{name}/comfort/car/wb" for name in runs}
    for name in runs:
        r, g, b, a = colors[name]
        assert overrides[f"/{name}/comfort/car/wb"] == ([name], [(r << 24) | (g << 16) | (b << 8) | a])


def _overrides(path, view_id):
    """{entity: (SeriesLines names, colours)} of the overrides of view ``view/<id>``."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    out = {}
    for chunk in reader.stream(store=store):
        ent, batch = chunk.entity_path, chunk.to_record_batch()
        if ent.startswith(f"/{view_id}/ViewContents/overrides/") and "SeriesLines:names" in batch.schema.names:
            target = "/" + ent.split("/overrides/")[1].split("/visualizers")[0]
            out[target] = (batch.column("SeriesLines:names").to_pylist()[0],
                           batch.column("SeriesLines:colors").to_pylist()[0])
    return out


def _values(path, ent):
    """The scalars of a temporal series, in time order, and its first time (s)."""
    batches = [c.to_record_batch() for c in RrdReader(path).stream() if c.entity_path == ent and not c.is_static]
    table = pa.Table.from_batches(batches).sort_by(TIMELINE)
    t0 = table.column(TIMELINE).combine_chunks()[0].value * 1e-9  # durations in nanoseconds
    return np.array(table.column("Scalars:scalars").combine_chunks().flatten().to_pylist(), dtype=float), t0


def test_summary_series_are_the_difference_and_the_running_rms(comparison):
    """wb_difference is the run's Wb-weighted acceleration minus the first run's; the running
    RMS starts at the settle time and ends at the wb_rms of the metrics."""
    _, runs, path = comparison
    wb = {n: weighting.apply("Wb", r.passenger[:, 1], r.dt) for n, r in runs.items()}
    diff, t0 = _values(path, "/semiactive/comfort/fl/wb_difference")
    np.testing.assert_array_equal(diff, wb["semiactive"] - wb["passive-on"])
    assert t0 == 0.0
    for name, res in runs.items():
        rms, t0 = _values(path, f"/{name}/comfort/fl/wb_running_rms")
        assert t0 == pytest.approx(0.5) and rms.size == len(res.t) - res.window(0.5).start
        assert rms[-1] == pytest.approx(res.metrics(0.5)["comfort_fl_wb_rms"], rel=1e-12)
        np.testing.assert_allclose(rms[99], np.sqrt(np.mean(wb[name][res.window(0.5)][:100] ** 2)), rtol=1e-12)


def _document(path, ent):
    (text,) = [c.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
               for c in RrdReader(path).stream() if c.entity_path == ent]
    return text


def _table_cells(text):
    """{row name: [cells after the unit]} of the Markdown tables of ``text``."""
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines() if line.startswith("| ")]
    return {r[0]: r[2:] for r in rows}


def test_metrics_table_is_what_run_reports(tmp_path, capsys):
    """The summary's table holds the numbers ``railmr run`` prints (from the settle time), as it
    prints them; the recording and the command evaluate them with the same functions."""
    path = tmp_path / "run.rrd"
    assert cli.main(["run", "--mode", "passive-on", "--duration", "1.5", "--settle", "0.4", "--json",
                     "--rerun", str(path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["metrics_from_s"] == 0.4
    text = _document(path, "/summary/metrics")
    assert "t ≥ 0.4 s" in text
    cells = _table_cells(text)
    for key, value in report["metrics"].items():
        if key.startswith("comfort_"):  # comfort_<location>_<index>: no location has an "_"
            _, loc, index = key.split("_", 2)
            assert cells[f"{loc} {index}"] == [comfort_cell(report["comfort"][loc][index])], key
        else:
            assert cells[key] == [metric_cell(float("nan") if value is None else value)], key
    assert float(cells["car wb_rms"][0]) == pytest.approx(report["comfort"]["car"]["wb_rms"], rel=1e-3)
    # The numbers themselves, not only their print: run_metrics is railmr run's report.
    spec = cli.runspec_from_args(cli.build_parser().parse_args(
        ["run", "--mode", "passive-on", "--duration", "1.5", "--settle", "0.4"]), mode="passive-on")
    params = spec.load_params()
    res = simulate(spec.scenario(params), engine=spec.engine)
    res.spec = spec.resolved(params)
    mine, run = run_metrics(res, "passive-on"), cli.run_report(spec, res, params)
    assert mine.t_start == run["metrics_from_s"] == 0.4
    assert mine.metrics.keys() == run["metrics"].keys()
    np.testing.assert_array_equal(list(mine.metrics.values()), list(run["metrics"].values()))
    assert mine.comfort == run["comfort"] and mine.notes == run["comfort_notes"]


def test_comparison_about_gives_the_metrics_from_the_settle_time(comparison):
    """The About table's numbers are the summary's (from the settle time), not the whole run's."""
    _, runs, path = comparison
    cells = _table_cells(_document(path, "/description"))
    for name, res in runs.items():
        m = res.metrics(0.5)
        assert cells[f"`{name}`"][-2:] == [f"{m['comfort.car.wb_rms']:.4e} m/s²", f"{m['vertical']:.4e} m/s²"]
        whole = np.sqrt(np.mean(res.qdd[:, 0] ** 2))
        assert f"{whole:.4e}" not in cells[f"`{name}`"][-1]


def test_default_exaggeration_draws_the_motion_about_as_large_at_every_level():
    """×200 at the paper level; on a rougher track divided by how much rougher, rounded down
    to 1-2-5 (fra5 at level 1 is the paper level × 65: ×3.07 → ×2); the roughest run governs."""
    def run(**kw):
        return SimpleNamespace(spec=RunSpec(**kw))

    assert default_exaggeration([run(track="fra5", level="paper")]) == DEFAULT_EXAGGERATION
    assert default_exaggeration([run(track="fra5", level="paper×0.5")]) == DEFAULT_EXAGGERATION
    rougher = 1.0 / paper_level("fra5")
    assert 10 < rougher < 200  # the study default is much rougher than the paper level
    want = DEFAULT_EXAGGERATION / rougher
    got = default_exaggeration([run(track="fra5", level="paper"), run(track="fra5", level=1)])
    assert got <= want < 2.5 * got and got in (1, 2, 5, 10, 20, 50, 100)
    assert default_exaggeration([run(track="periodic"), SimpleNamespace(spec=None)]) == DEFAULT_EXAGGERATION
    assert default_exaggeration([run(track="fra6", level=1e6)]) == 1.0
