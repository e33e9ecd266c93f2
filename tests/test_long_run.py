"""Long runs (issue 27 item 4): chunked stepping bit for bit, incremental metrics within 1e-9,
timeseries.arrow streamed and checked, memory that does not grow with the duration, and the
stored timeseries.npz of a whole run."""

import hashlib
import json
import tracemalloc
import zipfile

import numpy as np
import pytest

import railmr_mj.analysis.weighting as weighting
from railmr_mj import atomic_io
from railmr_mj.analysis.running_metrics import RunningMetrics, sosfilt_carry, start_row
from railmr_mj.apps.cli import main
from railmr_mj.apps.long_run import SERIES, run_long
from railmr_mj.apps.series_stream import SERIES_FILE, read_series
from railmr_mj.sim import chunked_run
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.simulate import simulate

ARRAYS = SERIES + ("floor",)


def _scenario(mode: str, duration: float, **kw):
    spec = RunSpec(mode=mode, duration=duration, **kw)
    return spec, spec.scenario(spec.load_params())


@pytest.fixture(scope="module")
def passive_on():
    """A 5.3 s Passive On run (metrics from 0.2 s: one N_MV block), whole and in chunks of 1 s
    (the last one 0.3 s long): the 1 s and 5 s windows across chunk ends."""
    spec, sc = _scenario("passive-on", 5.3, settle=0.2)
    return spec, sc, simulate(sc), list(chunked_run.chunks(sc, 1.0))


def _joined(parts, name):
    pieces = [getattr(c.result, name) for c in parts]
    return None if pieces[0] is None else np.concatenate(pieces)


def _assert_same_run(whole, parts):
    assert [c.row0 for c in parts] == list(np.cumsum([0] + [len(c.result.t) for c in parts[:-1]]))
    for name in ARRAYS:
        a, b = getattr(whole, name), _joined(parts, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name


def _assert_metrics_close(batch, incremental, rtol=1e-9):
    assert list(incremental) == list(batch)
    for key, value in batch.items():
        got, value = (np.nan if v is None else v for v in (incremental[key], value))  # JSON: null
        if np.isnan(value):
            assert np.isnan(got), key
        else:
            assert abs(got - value) <= rtol * abs(value), (key, got, value)


def test_chunked_passive_on_is_the_whole_run_bit_for_bit(passive_on):
    _spec, _sc, whole, parts = passive_on
    assert len(parts) == 6 and len(parts[-1].result.t) == 601  # 5 × 2000 rows, then 600 + the end
    _assert_same_run(whole, parts)


def test_incremental_metrics_equal_the_batch_ones(passive_on):
    spec, sc, whole, parts = passive_on
    metrics = RunningMetrics(sc.dt, start_row(spec.t_start, sc.dt, len(whole.t)))
    for c in parts:
        r = c.result
        metrics.add(r.qdd, r.passenger, r.force, r.deflection, r.deflection_rate, r.force_desired)
    batch = whole.metrics(spec.t_start)
    assert np.isfinite(batch["comfort_car_n_mv_z"]) and np.isnan(batch["desired_infeasible"])
    _assert_metrics_close(batch, metrics.values())


def test_chunked_passive_and_bending_car_body(tmp_path):
    """The viscous passive run (its 2000-step segments) and a flexible car body (floor rows)."""
    spec, sc = _scenario("passive", 3.0)
    whole = simulate(sc)
    parts = list(chunked_run.chunks(sc, 1.0))
    _assert_same_run(whole, parts)
    run = run_long(sc, spec.t_start, 1.0)
    _assert_metrics_close(whole.metrics(spec.t_start), run.metrics)
    flexible = tmp_path / "flexible.toml"
    flexible.write_text("[flexible_car_body]\nmodes = 2\n")
    spec, sc = _scenario("passive-on", 2.0, params=str(flexible))
    whole = simulate(sc)
    assert whole.floor is not None
    _assert_same_run(whole, list(chunked_run.chunks(sc, 1.0)))
    _assert_metrics_close(whole.metrics(spec.t_start), run_long(sc, spec.t_start, 1.0).metrics)


def test_sosfilt_carry_is_the_whole_filter_bit_for_bit():
    x = np.random.default_rng(3).standard_normal(5000)
    coeffs = weighting.sos("Wb", 5e-4)
    state = np.zeros((coeffs.shape[0], 2))
    pieces = [sosfilt_carry(coeffs, x[a:b], state) for a, b in ((0, 1), (1, 1777), (1777, 5000))]
    assert np.array_equal(np.concatenate(pieces), weighting.apply("Wb", x, 5e-4))


def test_start_row_is_the_window_start(passive_on):
    _spec, _sc, whole, _parts = passive_on
    for t_start in (0.0, 1.0, 0.99975, 2.65, 5.3):
        assert start_row(t_start, 5e-4, len(whole.t)) == whole.window(t_start).start


def test_refusals_name_the_reason():
    _spec, sc = _scenario("skyhook", 1.0)
    assert "fixed voltage" in chunked_run.refusal(sc, "analytic")
    _spec, sc = _scenario("passive", 1.0)
    assert "analytic" in chunked_run.refusal(sc, "mujoco")
    with pytest.raises(ValueError, match="fixed voltage"):
        next(chunked_run.chunks(_scenario("skyhook", 1.0)[1]))


def test_run_chunk_out_streams_the_series_and_its_digest(tmp_path, capsys):
    args = ["run", "--mode", "passive-on", "--duration", "1.5", "--settle", "0.2", "--json"]
    assert main(args + ["--out", str(tmp_path / "whole")]) == 0
    whole = json.loads(capsys.readouterr().out)
    assert main(args + ["--chunk", "0.5", "--out", str(tmp_path / "chunked")]) == 0
    chunked = json.loads(capsys.readouterr().out)
    assert set(chunked) == set(whole)
    _assert_metrics_close(whole["metrics"], chunked["metrics"])
    folder = tmp_path / "chunked"
    summary = json.loads((folder / "summary.json").read_text())
    digest = hashlib.sha256((folder / SERIES_FILE).read_bytes()).hexdigest()
    assert summary["files"] == {SERIES_FILE: {"sha256": digest}}
    assert not (folder / "timeseries.npz").exists()
    series = read_series(folder / SERIES_FILE)
    with np.load(tmp_path / "whole" / "timeseries.npz") as npz:
        assert list(series) == list(npz.files)
        for name in npz.files:
            assert np.array_equal(series[name], npz[name], equal_nan=True), name
        assert main(args + ["--chunk", "0.5", "--decimate", "7", "--out", str(folder)]) == 0
        assert np.array_equal(read_series(folder / SERIES_FILE)["qdd"], npz["qdd"][::7])
    # One series per folder: a whole run into the chunked run's folder replaces its series, and
    # back (a summary always describes the one series beside it).
    assert main(args + ["--out", str(folder)]) == 0
    assert sorted(p.name for p in folder.glob("timeseries.*")) == ["timeseries.npz"]
    assert main(args + ["--chunk", "0.5", "--out", str(folder)]) == 0
    assert sorted(p.name for p in folder.glob("timeseries.*")) == [SERIES_FILE]
    capsys.readouterr()


@pytest.mark.parametrize("extra, words", [
    (["--mode", "skyhook", "--chunk", "1"], "--chunk: chunked runs hold a fixed voltage"),
    (["--chunk", "1", "--engine", "mujoco"], "analytic-engine runs"),
    (["--chunk", "0"], "--chunk must be a number of seconds > 0"),
    (["--decimate", "3"], "--decimate goes with --chunk"),
    (["--chunk", "1", "--decimate", "3"], "give --out DIR too"),
    (["--chunk", "1", "--rerun", "x.rrd"], "no --rerun or --export"),
])
def test_run_chunk_refusals_are_one_line_exit_2(extra, words, capsys):
    assert main(["run", "--duration", "1"] + extra) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def _peak(duration: float, tmp_path) -> int:
    spec, sc = _scenario("passive", duration, track="periodic")
    tracemalloc.start()
    try:
        run_long(sc, spec.t_start, 1.0, tmp_path)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_chunked_memory_does_not_grow_with_the_duration(tmp_path):
    """Peak Python-heap allocations (numpy's included) of a run with its series streamed in
    1 s chunks: 20 s needs no more than 10 s (a whole run's arrays would double: 0.7 kB per
    step)."""
    short, long = _peak(10.0, tmp_path), _peak(20.0, tmp_path)
    assert long < 1.1 * short + (1 << 20)
    assert long < 10 << 20  # against the whole 20 s run's 40 000 steps × 0.7 kB = 28 MB


def test_write_npz_is_stored_and_checked(tmp_path):
    arrays = {"t": np.arange(5.0), "q": np.full((5, 2), np.nan), "n": np.arange(3)}
    digest = atomic_io.write_npz(tmp_path / "a.npz", arrays)
    with zipfile.ZipFile(tmp_path / "a.npz") as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    assert atomic_io.npz_headers(tmp_path / "a.npz") == {
        "t.npy": (np.dtype(float), (5,)), "q.npy": (np.dtype(float), (5, 2)),
        "n.npy": (np.dtype(int), (3,))}
    assert digest == hashlib.sha256((tmp_path / "a.npz").read_bytes()).hexdigest()
    with np.load(tmp_path / "a.npz") as data:
        assert all(np.array_equal(data[k], v, equal_nan=True) for k, v in arrays.items())
