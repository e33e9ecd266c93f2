"""Lateral ride comfort and EN 12299's full N_MV: closed forms for sines, bursts and shocks, a hand
computation of N_MV, and an independent frequency-domain computation (docs/comfort.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.fft import next_fast_len

from railmr_mj.analysis import comfort as cf
from railmr_mj.analysis import comfort_lateral as lat
from railmr_mj.analysis import weighting as w

DT = 5e-4
SETTLE = 4.0  # s: the filters' start-up, left out of every index


def _sine(amp: float, f: float, span: float, phase: float = 0.0) -> np.ndarray:
    t = np.arange(0.0, SETTLE + span, DT)
    return amp * np.sin(2 * np.pi * f * t + phase)


def _by(f: np.ndarray) -> np.ndarray:
    """UIC 513's lateral Sperling filter, written out again (not imported)."""
    f = np.asarray(f, dtype=float)
    return 0.737 * np.sqrt((1.911 * f**2 + (0.25 * f**2) ** 2)
                           / ((1 - 0.277 * f**2) ** 2 + (1.563 * f - 0.0368 * f**3) ** 2))


def _wd(f: np.ndarray) -> np.ndarray:
    """ISO 2631-1's Wd, W(j2πf) from the four-filter product written out again (complex: VDV
    and the peaks depend on the phase): f1 0.4, f2 100, f3 = f4 = 2 Hz, Q4 0.63, K 1, no step."""
    s = 2j * np.pi * np.maximum(f, 1e-9)
    om = lambda x: 2 * np.pi * x  # noqa: E731
    q = 1 / math.sqrt(2)
    hp = 1 / (1 + om(0.4) / (q * s) + (om(0.4) / s) ** 2)
    lp = 1 / (1 + s / (q * om(100.0)) + (s / om(100.0)) ** 2)
    tr = (1 + s / om(2.0)) / (1 + s / (0.63 * om(2.0)) + (s / om(2.0)) ** 2)
    return np.where(f > 0, hp * lp * tr, 0.0)


def _fft_weighted(a: np.ndarray, gain) -> np.ndarray:
    # Zero-padded to at least 4×: a linear convolution, the analogue filter from rest (at a
    # length with small prime factors, where FFTs are fast: tests/test_comfort.py).
    n = next_fast_len(4 * a.size, real=True)
    f = np.fft.rfftfreq(n, DT)
    return np.fft.irfft(np.fft.rfft(a, n) * gain(f), n)[: a.size]


@pytest.mark.parametrize("f", [0.5, 1.0, 2.0, 5.0, 10.0])
def test_sine_closed_forms(f):
    """a_w = A|Wd| sin: RMS, MTVV and C_Cy A|Wd|/√2, VDV A|Wd|(3T/8)^¼, Wy 4.42 (A/√2 B_y)^0.3."""
    amp, span = 0.4, 20.0
    li = lat.lateral_comfort_indices(_sine(amp, f, span), DT, SETTLE)
    awd = amp * float(w.magnitude("Wd", f))
    assert li.wd_rms == pytest.approx(awd / math.sqrt(2), rel=0.01)
    assert li.vdv_y == pytest.approx(awd * (3 * span / 8) ** 0.25, rel=0.01)
    assert li.mtvv_y == pytest.approx(awd / math.sqrt(2), rel=0.01)
    assert li.cc_y_max == pytest.approx(awd / math.sqrt(2), rel=0.01)
    assert li.sperling_wy == pytest.approx(4.42 * (amp / math.sqrt(2) * float(_by(f))) ** 0.3, rel=0.01)


def test_lateral_sperling_is_the_vertical_formula_with_the_lateral_filter():
    # B_y/B_z = 0.737/0.588 at every f, so Wy/Wz = (0.737/0.588)^0.3 for one signal.
    a = _sine(0.3, 1.6, 10.0)
    wy = lat.lateral_comfort_indices(a, DT, SETTLE).sperling_wy
    wz = cf.comfort_indices(a, DT, int(round(SETTLE / DT))).sperling_wz
    assert wy / wz == pytest.approx((0.737 / 0.588) ** 0.3, rel=1e-9)
    np.testing.assert_allclose(w.magnitude(w.SPERLING_Y, np.geomspace(0.2, 100, 50)),
                               _by(np.geomspace(0.2, 100, 50)), rtol=1e-12)


def test_continuous_comfort_of_a_stationary_sine_is_constant():
    amp, f = 0.5, 2.0  # 5 s hold 10 whole periods wherever the window starts
    cc = lat.continuous_comfort_y(_sine(amp, f, 15.0), DT, SETTLE)
    assert cc.size == int(round(15.0 / DT)) - int(round(5.0 / DT)) + 1
    target = amp * float(w.magnitude("Wd", f)) / math.sqrt(2)
    assert np.all(np.abs(cc / target - 1) < 0.005), (cc.min(), cc.max(), target)
    assert cc.max() == pytest.approx(lat.lateral_comfort_indices(_sine(amp, f, 15.0), DT, SETTLE).cc_y_max,
                                     rel=1e-12)


def test_burst_closed_forms():
    """A d = 8 s burst A cos(2π·10 Hz t) in a quiet T = 30 s span: a_w ≈ A|Wd| cos inside it, so
    VDV = A|Wd|(3d/8)^¼, MTVV = max C_Cy = A|Wd|/√2 (both windows fit in the burst) and the Wd
    RMS A|Wd|/√2·√(d/T); the filter's edge transients are the tolerance. A cosine, not a sine:
    above f4 = 2 Hz Wd integrates (velocity), and the integral of a sine switched on at zero
    carries an offset 1/ω that its 0.4 Hz high-pass takes a second to remove (MTVV +5 %)."""
    amp, f, d, span = 0.6, 10.0, 8.0, 30.0
    t = np.arange(0.0, SETTLE + span, DT)
    on = (t >= 14.0) & (t < 14.0 + d)
    a = np.where(on, amp * np.cos(2 * np.pi * f * (t - 14.0)), 0.0)
    li = lat.lateral_comfort_indices(a, DT, SETTLE)
    awd = amp * float(w.magnitude("Wd", f))
    assert li.vdv_y == pytest.approx(awd * (3 * d / 8) ** 0.25, rel=0.01)
    assert li.mtvv_y == pytest.approx(awd / math.sqrt(2), rel=0.01)
    assert li.cc_y_max == pytest.approx(awd / math.sqrt(2), rel=0.01)
    assert li.wd_rms == pytest.approx(awd / math.sqrt(2) * math.sqrt(d / span), rel=0.01)


def test_shock_against_the_analogue_wd_applied_by_fft():
    """A 0.1 s rectangular lateral shock of 3 m/s²: no closed form through Wd, so VDV, MTVV and
    the peak-sensitive max C_Cy are checked against the test's own Wd applied in the frequency
    domain; and MTVV/RMS > 1.5 and VDV/(RMS·T^¼) > 1.75, ISO 2631-1's tests for a shock."""
    span = 20.0
    t = np.arange(0.0, SETTLE + span, DT)
    a = np.where((t >= 10.0) & (t < 10.1), 3.0, 0.0)
    li = lat.lateral_comfort_indices(a, DT, SETTLE)
    start = int(round(SETTLE / DT))
    ref = _fft_weighted(a, _wd)[start:]
    assert li.vdv_y == pytest.approx(float((np.sum(ref**4) * DT) ** 0.25), rel=0.01)
    assert li.mtvv_y == pytest.approx(float(cf.running_rms(ref, DT, 1.0).max()), rel=0.01)
    assert li.cc_y_max == pytest.approx(float(cf.running_rms(ref, DT, 5.0).max()), rel=0.01)
    assert li.mtvv_y / li.wd_rms > 1.5 and li.vdv_y / (li.wd_rms * span**0.25) > 1.75


def test_n_mv_of_sinusoids_against_a_hand_computation():
    """x 0.2 m/s² at 2 Hz, y 0.3 at 1 Hz, z 0.5 at 6.3 Hz over six 5 s blocks. With ISO 2631-1's
    |Wd(2 Hz)| = 0.890, |Wd(1 Hz)| = 1.011 and |Wb(6.3 Hz)| = 1.054, each block's RMS is A|W|/√2:
    a_XP95 = 0.1259, a_YP95 = 0.2145, a_ZP95 = 0.3726 m/s², and
    N_MV = 6·√(0.1259² + 0.2145² + 0.3726²) = 6·0.4480 = 2.688."""
    span = 30.0
    ax, ay, az = _sine(0.2, 2.0, span), _sine(0.3, 1.0, span, 0.4), _sine(0.5, 6.3, span, 1.1)
    m = lat.mean_comfort_index(ax, ay, az, DT, SETTLE)
    assert m.blocks == 6 and m.longitudinal_modelled
    assert m.a_xp95 == pytest.approx(0.1259, rel=0.005)
    assert m.a_yp95 == pytest.approx(0.2145, rel=0.005)
    assert m.a_zp95 == pytest.approx(0.3726, rel=0.005)
    assert m.n_mv == pytest.approx(2.688, rel=0.005)
    no_x = lat.mean_comfort_index(None, ay, az, DT, SETTLE)  # the model: no longitudinal motion
    assert no_x.a_xp95 == 0.0 and not no_x.longitudinal_modelled
    assert no_x.n_mv == pytest.approx(6 * math.hypot(m.a_yp95, m.a_zp95), rel=1e-12)


def test_n_mv_is_undefined_without_a_lateral_signal_and_is_n_mv_z_without_lateral_motion():
    span = 12.0
    az = _sine(0.5, 3.0, span)
    start = int(round(SETTLE / DT))
    n_mv_z = cf.comfort_indices(az, DT, start).n_mv_z
    none = lat.mean_comfort_index(None, None, az, DT, SETTLE)
    assert math.isnan(none.n_mv) and math.isnan(none.a_yp95) and none.a_zp95 > 0
    quiet = lat.mean_comfort_index(None, np.zeros_like(az), az, DT, SETTLE)
    assert quiet.n_mv == pytest.approx(n_mv_z, rel=1e-15)  # the same blocks and percentile
    assert quiet.blocks == 2
    # Shorter than one block: undefined, whatever the signals.
    short = lat.mean_comfort_index(az[:8000], az[:8000], az[:8000], DT, 0.5)
    assert short.blocks == 0 and math.isnan(short.n_mv)
    with pytest.raises(cf.ComfortError, match="share their samples"):
        lat.mean_comfort_index(None, az[:-1], az, DT, SETTLE)


def test_each_axis_takes_its_own_95th_percentile():
    """The percentiles are per axis, then combined: not the percentile of the combined RMS.
    Six blocks; y is 1 m/s² (RMS) in block 0 only, z in block 5 only: each P95 interpolates to
    0.75 of its loud block (linear, 0.95·5 = 4.75), so N_MV = 6·√(0.75² + 0.75²)."""
    n = int(round(5.0 / DT))
    y, z = np.zeros(6 * n), np.zeros(6 * n)
    y[:n], z[5 * n:] = 1.0, 1.0
    p_y, blocks = lat.p95_block_rms(y, DT)
    p_z, _ = lat.p95_block_rms(z, DT)
    assert blocks == 6 and p_y == pytest.approx(0.75, rel=1e-12) and p_z == pytest.approx(0.75, rel=1e-12)
    combined, _ = lat.p95_block_rms(np.hypot(y, z), DT)  # [1, 0, 0, 0, 0, 1]: P95 = 1
    assert 6 * math.hypot(p_y, p_z) == pytest.approx(6 * 0.75 * math.sqrt(2), rel=1e-12)
    assert combined == pytest.approx(1.0, rel=1e-12)
    # n_mv_z uses the very same blocks and percentile (its vertical definition).
    assert 6 * p_z == cf.dose_indices(z, DT).n_mv_z


def test_wd_rms_of_a_random_signal_agrees_with_the_frequency_domain_within_1_percent():
    """Band-limited random lateral acceleration (0.3–30 Hz): Wd RMS and Wy against the test's own
    Wd and B_y applied by FFT; VDV within 3 % (the time-domain phase near 100 Hz)."""
    rng = np.random.default_rng(24)
    n = int(round((SETTLE + 40.0) / DT))
    f = np.fft.rfftfreq(n, DT)
    spec = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    spec[(f < 0.3) | (f > 30.0)] = 0.0
    a = np.fft.irfft(spec, n)
    a *= 0.3 / np.std(a)
    start = int(round(SETTLE / DT))
    li = lat.lateral_comfort_indices(a, DT, SETTLE)
    ref = _fft_weighted(a, _wd)[start:]
    assert li.wd_rms == pytest.approx(float(np.sqrt(np.mean(ref**2))), rel=0.01)
    assert li.vdv_y == pytest.approx(float((np.sum(ref**4) * DT) ** 0.25), rel=0.03)
    a_by = float(np.sqrt(np.mean(_fft_weighted(a, _by)[start:] ** 2)))
    assert li.sperling_wy == pytest.approx(4.42 * a_by**0.3, rel=0.01)


def test_location_metrics_keys_and_undefined_locations():
    az = {"car": _sine(0.4, 2.0, 6.0), "fr": _sine(0.4, 3.0, 6.0)}
    out = lat.location_metrics({"car": _sine(0.2, 1.0, 6.0)}, az, DT, SETTLE)
    keys = [f"comfort_{loc}_{i}" for loc in ("car", "fr") for i in lat.LATERAL_INDICES + ("n_mv",)]
    assert list(out) == keys
    members = lat.metric_members(("car", "fr"))  # what register_metric_family takes
    assert [m[0] for m in members] == keys and [m[3] for m in members] == keys
    assert dict((m[0], m[1]) for m in members)["comfort_fr_vdv_y"] == "m/s^1.75"
    assert all(math.isfinite(out[f"comfort_car_{i}"]) for i in lat.LATERAL_INDICES)
    assert math.isfinite(out["comfort_car_n_mv"])  # 6 s after the settle: one whole 5 s block
    assert all(math.isnan(out[f"comfort_fr_{i}"]) for i in lat.LATERAL_INDICES + ("n_mv",))
    # No lateral key collides with a vertical one: the vertical block stays as it is.
    assert not set(lat.LATERAL_INDICES + (lat.N_MV_KEY,)) & set(cf.INDICES)


def test_start_sample_is_result_window_and_notes():
    t = np.arange(2001) * DT  # the engines' time column
    for t_start in (0.0, 0.5, 1.0, 0.31, 1e-4):
        assert lat.start_sample(t.size, DT, t_start) == int(np.searchsorted(t, t_start - 1e-12))
    with pytest.raises(cf.ComfortError, match="span is empty"):
        lat.lateral_comfort_indices(np.zeros(100), DT, 1.0)
    text = " ".join(lat.lateral_notes(3.0))
    assert "longitudinal" in text and "cc_y_max is undefined" in text and "n_mv is undefined" in text
    assert "undefined" in lat.lateral_notes(30.0, lateral=False)[0]
    short = lat.lateral_comfort_indices(_sine(0.2, 2.0, 3.0)[: int(round(3.0 / DT))], DT, 0.0)
    assert math.isnan(short.cc_y_max) and math.isfinite(short.mtvv_y)
