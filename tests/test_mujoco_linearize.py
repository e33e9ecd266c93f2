"""MuJoCo against the analytic model: matrices, eigenvalues, modes and time responses agree."""

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import linear_sum_assignment

from railmr_mj.model import analytic as an
from railmr_mj.model.params import default_params, load_params
from railmr_mj.sim.mujoco.linearize import mujoco_matrices, mujoco_modes
from railmr_mj.sim.mujoco.model import load_model, set_wheelsets

# A different vehicle: every geometric and most dynamic values changed, the paper's zero
# dampings (cpx, cpy, csx) made non-zero, htp given the other sign.
CHANGED = {"vehicle": {"mc": 3.1e4, "mt": 2.8e3, "Icx": 7.1e4, "Icy": 2.0e6, "Itx": 2.5e3,
                       "Ity": 3.6e3, "l": 8.2, "ds": 1.1, "b": 1.4, "dp": 0.95, "a": 0.7175,
                       "hcs": 1.05, "hts": 0.30, "htp": 0.38, "hwp": 0.21, "kpz": 9.0e5,
                       "kpy": 2.9e6, "ksx": 2.2e5, "ksz": 3.3e5, "csy": 3.0e4, "cpx": 2.0e3,
                       "cpy": 3.0e3, "csx": 4.0e3, "csz": 6.0e4}}
VEHICLES = {"paper": default_params(), "changed": load_params(overrides=CHANGED)}
TOL_MATRIX = 1e-4
TOL_EIG = 1e-3


def rel(x, ref):
    return np.linalg.norm(x - ref) / np.linalg.norm(ref)


def matched_eigenvalues(a, b):
    """Pair two spectra by least total distance; return the worst relative difference."""
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return np.max(np.abs(a[i] - b[j]) / np.abs(a[i]))


@pytest.fixture(scope="module", params=[(v, c, w) for v in VEHICLES for c in ("passive", "mr")
                                        for w in ("paper", "rigid")],
                ids=lambda p: "-".join(p))
def pair(request):
    vehicle, config, reading = request.param
    params = VEHICLES[vehicle]
    return (an.build_matrices(params, config, reading),
            mujoco_matrices(params, config, reading), params)


@pytest.mark.parametrize("name", ["M", "C", "K", "Fu", "Fw"])
def test_matrix_matches_analytic(pair, name):
    ref, mj, _ = pair
    assert getattr(mj, name).shape == getattr(ref, name).shape
    assert rel(getattr(mj, name), getattr(ref, name)) < TOL_MATRIX


def test_rail_rate_columns_are_seen(pair):
    """Dampers see the wheelset velocity (a mocap wheelset would have no velocity, so its dampers would not see it): ∂f/∂ẇ1 = ΣcJᵀJw."""
    ref, mj, _ = pair
    assert np.abs(ref.Fw[:, 8:]).max() > 0
    assert rel(mj.Fw[:, 8:], ref.Fw[:, 8:]) < TOL_MATRIX


def test_eigenvalues_agree(pair):
    ref, mj, _ = pair
    lam_ref = np.linalg.eigvals(an.state_space(ref).A)
    lam_mj = np.linalg.eigvals(an.state_space(mj).A)
    assert lam_mj.real.max() < 0
    assert matched_eigenvalues(lam_ref, lam_mj) < TOL_EIG


@pytest.mark.parametrize("vehicle", list(VEHICLES))
@pytest.mark.parametrize("config", ["passive", "mr"])
def test_modes_have_the_analytic_structure(vehicle, config):
    params = VEHICLES[vehicle]
    ref_mat = an.build_matrices(params, config)
    ref = an.modes(an.state_space(ref_mat), ref_mat)
    got = mujoco_modes(params, config)
    assert got.keys() == ref.keys()
    assert len(got["modes"]) == len(ref["modes"]) and len(got["eigenvalues"]) == 18
    for a, b in zip(got["modes"], ref["modes"]):
        assert a.keys() == b.keys()
        assert a["frequency_hz"] == pytest.approx(b["frequency_hz"], rel=TOL_EIG)
        assert a["damping_ratio"] == pytest.approx(b["damping_ratio"], rel=TOL_EIG, abs=1e-6)
        assert a["kind"] == b["kind"]


def test_gravity_on_linearises_to_the_same_model():
    """Preloaded springs add no geometric stiffness: gravity on gives the paper's matrices."""
    for params in VEHICLES.values():
        ref = an.build_matrices(params, "passive")
        mj = mujoco_matrices(params, "passive", gravity=True)
        for name in ("M", "C", "K", "Fu", "Fw"):
            assert rel(getattr(mj, name), getattr(ref, name)) < TOL_MATRIX, name


def test_motor_pushes_the_car_body_up():
    model, lay = load_model(config="mr")
    data = mujoco.MjData(model)
    data.ctrl[lay.actuators[0]] = 1000.0  # mr_lr
    mujoco.mj_forward(model, data)
    f = data.qfrc_actuator[lay.vehicle_dof]
    assert f[0] == pytest.approx(1000.0) and f[3] == pytest.approx(-1000.0)
    assert data.actuator_force[lay.actuators[0]] == pytest.approx(1000.0)


def _rails(t, params, zv_amp=1e-4, c_amp=4e-5):
    """Smooth test input: 6 Hz profile plus 9 Hz cross-level, delayed per wheelset (m, m/s).

    Amplitudes of a ride-comfort run at these wavelengths (9 m, 6 m at 55 m/s); the engines
    differ by geometric nonlinearity in proportion to the amplitude (≈ 4e-3 at 1 mm here)."""
    v = params.vehicle
    delays = np.array([0.0, 2 * v.b, 2 * v.l, 2 * (v.b + v.l)]) / v.V
    w = np.zeros(8)
    wd = np.zeros(8)
    for j, tau in enumerate(delays):
        s = t - tau
        zv = zv_amp * np.sin(2 * np.pi * 6 * s)
        zvd = zv_amp * 2 * np.pi * 6 * np.cos(2 * np.pi * 6 * s)
        c = c_amp * np.sin(2 * np.pi * 9 * s)
        cd = c_amp * 2 * np.pi * 9 * np.cos(2 * np.pi * 9 * s)
        w[2 * j], w[2 * j + 1] = zv + c / 2, zv - c / 2
        wd[2 * j], wd[2 * j + 1] = zvd + cd / 2, zvd - cd / 2
    return w, wd


@pytest.mark.parametrize("vehicle", list(VEHICLES))
@pytest.mark.parametrize("reading", ["paper", "rigid"])
def test_rk4_time_response_matches_analytic(vehicle, reading):
    """0.5 s driven by the track (MR config, constant motor forces): MuJoCo's RK4 at the XML's
    step, wheelsets prescribed with their acceleration across each step, against a tight ODE
    solution of the analytic state space. (Holding the wheelset velocity constant across the
    step instead gives 0.5–1 % here: the dampers would see the rail rate dt/2 late.)"""
    params = VEHICLES[vehicle]
    mat = an.build_matrices(params, "mr", reading)
    ss = an.state_space(mat)
    u = np.array([30.0, -20.0, 15.0, -10.0])
    T = 0.5

    def rhs(t, x):
        w, wd = _rails(t, params)
        return ss.A @ x + ss.B @ u + ss.G @ np.concatenate([w, wd])

    model, lay = load_model(params, config="mr", wheelset_input=reading)
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    n = int(round(T / dt))
    t_grid = np.arange(n + 1) * dt
    ref = solve_ivp(rhs, (0, T), np.zeros(18), t_eval=t_grid, rtol=1e-10, atol=1e-13,
                    method="DOP853").y.T
    q = np.zeros((n + 1, 9))
    data.ctrl[lay.actuators] = u
    for k in range(n):
        w, wd = _rails(k * dt, params)
        _, wd_next = _rails((k + 1) * dt, params)
        set_wheelsets(model, data, lay, w, wd, params, reading, w1ddot=(wd_next - wd) / dt)
        mujoco.mj_step(model, data)
        q[k + 1] = data.qpos[lay.vehicle_qpos]
    for i in range(9):
        err = np.sqrt(np.mean((q[:, i] - ref[:, i]) ** 2)) / np.sqrt(np.mean(ref[:, i] ** 2))
        assert err < 1e-3, (an.COORDINATES[i], err)


def test_sensors_read_the_spec_accelerations():
    """framelinacc/frameangacc give q̈ (the order of docs/model.md §1.1) and the Equation-23 passenger points."""
    params = default_params()
    model, lay = load_model(params, config="mr")
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    data.qpos[lay.vehicle_qpos] = rng.normal(size=9) * 1e-4
    data.qvel[lay.vehicle_dof] = rng.normal(size=9) * 1e-3
    data.ctrl[lay.actuators] = rng.normal(size=4) * 1e3
    mujoco.mj_forward(model, data)
    qdd = data.qacc[lay.vehicle_dof]
    meas = lay.vehicle_acc_signs * data.sensordata[lay.vehicle_acc_sensors]
    # First-order agreement (centripetal terms ~ q̇² are 1e-6 of the accelerations here).
    np.testing.assert_allclose(meas, qdd, rtol=1e-4, atol=1e-8 * np.abs(qdd).max())
    P = an.passenger_matrix(params)
    np.testing.assert_allclose(data.sensordata[lay.passenger_sensors], P @ qdd, rtol=1e-3,
                               atol=1e-6 * np.abs(qdd).max())
