"""Analytic model: structure of M, C, K, Fu, Fw; state space; modes; frequency response."""

import numpy as np
import pytest

from railmr_mj.model import analytic as an
from railmr_mj.model.params import load_params


@pytest.mark.parametrize("config", ["passive", "mr"])
@pytest.mark.parametrize("reading", ["paper", "rigid"])
def test_matrices_symmetric_and_definite(p, config, reading):
    m = an.build_matrices(p, config, reading)
    assert m.M.shape == m.C.shape == m.K.shape == (9, 9)
    assert m.Fu.shape == (9, 4) and m.Fw.shape == (9, 16)
    for X in (m.M, m.C, m.K):
        assert np.allclose(X, X.T, rtol=0, atol=1e-9 * np.abs(X).max())
    assert np.linalg.eigvalsh(m.K).min() > 0  # every coordinate is sprung
    assert np.linalg.eigvalsh(m.C).min() > -1e-6 * np.abs(m.C).max()


def test_passive_system_is_stable(p):
    for config in ("passive", "mr"):
        ss = an.state_space(an.build_matrices(p, config))
        assert np.linalg.eigvals(ss.A).real.max() < 0


def test_known_entries_from_the_equations(p):
    """Hand-derived entries of K and C (docs/model.md §1) for the paper vehicle."""
    v = p.vehicle
    m = an.build_matrices(p, "passive")
    assert m.K[0, 0] == pytest.approx(4 * v.ksz)
    assert m.C[0, 0] == pytest.approx(4 * v.csz)
    # Car pitch: four secondary vertical springs at ±l, four longitudinal at hcs.
    assert m.K[1, 1] == pytest.approx(4 * v.ksz * v.l**2 + 4 * v.ksx * v.hcs**2)
    # Car roll: vertical at ±ds, lateral at hcs.
    assert m.K[2, 2] == pytest.approx(4 * v.ksz * v.ds**2 + 4 * v.ksy * v.hcs**2)
    # Truck bounce: two secondary and four primary springs.
    assert m.K[3, 3] == pytest.approx(2 * v.ksz + 4 * v.kpz)
    # Truck pitch: primary vertical at ±b, primary longitudinal at htp, secondary longitudinal.
    assert m.K[4, 4] == pytest.approx(4 * v.kpz * v.b**2 + 4 * v.kpx * v.htp**2 + 2 * v.ksx * v.hts**2)
    # Truck roll.
    assert m.K[5, 5] == pytest.approx(
        2 * v.ksz * v.ds**2 + 4 * v.kpz * v.dp**2 + 4 * v.kpy * v.htp**2 + 2 * v.ksy * v.hts**2)
    # Couplings: bounce–pitch car/truck, pitch–pitch via longitudinal springs.
    assert m.K[0, 3] == pytest.approx(-2 * v.ksz)
    assert m.K[1, 3] == pytest.approx(2 * v.ksz * v.l)  # leading truck at +l: zc − l·φc − zt1
    assert m.K[1, 4] == pytest.approx(2 * v.ksx * v.hcs * v.hts)
    assert m.K[2, 5] == pytest.approx(-2 * v.ksz * v.ds**2 + 2 * v.ksy * v.hcs * v.hts)
    assert m.C[2, 5] == pytest.approx(-2 * v.csz * v.ds**2 + 2 * v.csy * v.hcs * v.hts)


def test_mr_config_drops_only_csz(p):
    a, b = an.build_matrices(p, "passive"), an.build_matrices(p, "mr")
    assert np.array_equal(a.K, b.K) and np.array_equal(a.Fu, b.Fu)
    assert b.C[0, 0] == 0.0 and a.C[0, 0] == pytest.approx(4 * p.vehicle.csz)


def test_fw_common_input_and_reading(p):
    """A common rail lift of every wheel is a rigid-body lift: q = K⁻¹Fw w1 lifts all bodies."""
    v = p.vehicle
    for reading, gain in (("paper", v.dp / v.a), ("rigid", 1.0)):
        m = an.build_matrices(p, "passive", reading)
        q = np.linalg.solve(m.K, m.Fw[:, :8] @ np.ones(8))
        assert q[[0, 3, 6]] == pytest.approx([gain] * 3, rel=1e-9)
        assert np.abs(q[[1, 2, 4, 5, 7, 8]]).max() < 1e-9


def test_readings_agree_for_pure_cross_level(p):
    cross = np.tile([0.5, -0.5], 4)
    a = an.build_matrices(p, "passive", "paper").Fw[:, :8] @ cross
    b = an.build_matrices(p, "passive", "rigid").Fw[:, :8] @ cross
    assert np.allclose(a, b)


def test_state_space_blocks_exactly_as_spec(p):
    m = an.build_matrices(p, "mr")
    ss = an.state_space(m)
    Minv = np.linalg.inv(m.M)
    assert np.allclose(ss.A[:9, 9:], np.eye(9)) and np.allclose(ss.A[9:], ss.Co)
    assert np.allclose(ss.Co, np.hstack([-Minv @ m.K, -Minv @ m.C]))
    assert np.allclose(ss.B[9:], Minv @ m.Fu) and np.allclose(ss.D, Minv @ m.Fu)
    assert np.allclose(ss.G[9:], Minv @ m.Fw) and np.allclose(ss.H, Minv @ m.Fw)


def test_damper_forces_are_internal(p):
    """Equal and opposite forces on car and truck: total vertical force zero, pitch moment about
    the car from a leading damper is −l·f."""
    m = an.build_matrices(p, "mr")
    f = m.Fu @ np.array([1.0, 0, 0, 0])
    assert f[0] + f[3] + f[6] == pytest.approx(0.0)
    assert f[1] == pytest.approx(-p.vehicle.l) and f[2] == pytest.approx(p.vehicle.ds)


def test_modes_table(p):
    m = an.build_matrices(p, "mr")
    r = an.modes(an.state_space(m), m)
    assert len(r["eigenvalues"]) == 18
    labels = [md["dominant"] for md in r["modes"]]
    assert len(r["modes"]) == 9
    # Car body modes are the lowest, near 1 Hz: sqrt(4·ksz/mc)/2π for bounce.
    bounce = next(md for md in r["modes"] if md["dominant"] == "car bounce")
    assert bounce["frequency_hz"] == pytest.approx(
        np.sqrt(4 * p.vehicle.ksz / p.vehicle.mc) / (2 * np.pi), rel=0.1)
    assert {"car bounce", "car pitch", "car roll"} <= set(labels)
    assert all(0 <= md["damping_ratio"] <= 1 for md in r["modes"])


def test_frequency_response_static_limit_and_passenger(p):
    """At low frequency the body follows the rails quasi-statically: acceleration → (2πf)²·gain."""
    m = an.build_matrices(p, "passive", "rigid")
    ss = an.state_space(m)
    P = an.passenger_matrix(p)
    f = 0.01
    H = an.frequency_response(ss, P, [f])[0]
    common = H[0] @ np.ones(8)  # car vertical per metre of common lift
    assert common == pytest.approx(-(2 * np.pi * f) ** 2, rel=1e-3)
    # Passenger points are the car-body kinematics of Equation 23.
    assert np.allclose(H[9:], P @ H[:9])


def test_track_frf_delays(p):
    """The trailing truck sees the leading truck's input 2l/V later: at f = V/(4l) the two trucks'
    bounce inputs are in quadrature, so pitch appears for a pure vertical profile."""
    m = an.build_matrices(p, "passive")
    ss = an.state_space(m)
    P = an.passenger_matrix(p)
    f = np.array([p.vehicle.V / (4 * p.vehicle.l)])
    Hv, Hc = an.track_frequency_response(ss, P, p.vehicle, f)
    assert abs(Hv[0, 1]) > 0 and abs(Hc[0, 2]) > 0
    assert abs(Hc[0, 0]) < 1e-9 * abs(Hv[0, 0])  # cross-level does not excite bounce


def test_changed_vehicle_changes_matrices():
    q = load_params(overrides={"vehicle": {"l": 8.0, "ds": 1.1}})
    m = an.build_matrices(q, "passive")
    v = q.vehicle
    assert m.K[1, 1] == pytest.approx(4 * v.ksz * v.l**2 + 4 * v.ksx * v.hcs**2)
