"""MJCF model: generated from the parameters; loads; the SPEC's masses, DOFs and geometry."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from railmr_mj.model import analytic as an
from railmr_mj.model.params import default_params, load_params
from railmr_mj.sim.mujoco.builder import GRAVITY, build_mjcf
from railmr_mj.sim.mujoco.model import (
    VEHICLE_JOINTS,
    load_model,
    set_wheelsets,
    vehicle_state,
    wheelset_qpos,
)

REPO = Path(__file__).resolve().parents[1]

CHANGED = {"vehicle": {"mc": 3.1e4, "mt": 2.8e3, "Icx": 7.1e4, "Icy": 2.0e6, "Itx": 2.5e3,
                       "Ity": 3.6e3, "l": 8.2, "ds": 1.1, "b": 1.4, "dp": 0.95, "a": 0.7175,
                       "hcs": 1.05, "hts": 0.30, "htp": 0.38, "hwp": 0.21, "kpz": 9.0e5,
                       "csy": 3.0e4, "cpx": 2.0e3, "cpy": 3.0e3, "csx": 4.0e3, "ksx": 2.2e5},
           "geometry": {"wheel_radius": 0.46}}


@pytest.fixture(scope="module", params=["paper", "changed"])
def params(request):
    return default_params() if request.param == "paper" else load_params(overrides=CHANGED)


def _forward(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def test_committed_xml_is_the_builders_output():
    committed = (REPO / "mjcf" / "liao_wang_2003.xml").read_text()
    assert committed == build_mjcf(default_params()), (
        "mjcf/liao_wang_2003.xml is stale: run python -m railmr_mj.sim.mujoco.builder")


def test_committed_xml_loads_with_the_paper_layout():
    model = mujoco.MjModel.from_xml_path(str(REPO / "mjcf" / "liao_wang_2003.xml"))
    assert (model.nq, model.nv, model.nu) == (17, 17, 4)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.array_equal(model.opt.gravity, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("config", ["passive", "mr"])
@pytest.mark.parametrize("gravity", [False, True])
def test_every_variant_loads(params, config, gravity):
    model, lay = load_model(params, config=config, gravity=gravity)
    assert model.nq == model.nv == 17 and model.nu == 4
    assert len(lay.vehicle_qpos) == 9 and len(lay.wheelset_qpos) == 8


def test_masses_and_inertias_are_the_parameters(params):
    v = params.vehicle
    model, _ = load_model(params)
    for name, mass, ix, iy in (("car_body", v.mc, v.Icx, v.Icy),
                               ("truck_leading", v.mt, v.Itx, v.Ity),
                               ("truck_trailing", v.mt, v.Itx, v.Ity)):
        b = model.body(name)
        assert b.mass[0] == mass
        assert b.inertia[0] == pytest.approx(ix, rel=1e-12)  # roll axis x
        assert b.inertia[1] == pytest.approx(iy, rel=1e-12)  # pitch axis y
        assert np.allclose(b.ipos, 0.0) and np.allclose(b.iquat, [1, 0, 0, 0])
    # Nothing else carries vehicle mass: the eight wheelset bodies are placeholders.
    moving = sum(model.body_mass[1:]) - v.mc - 2 * v.mt
    assert moving == pytest.approx(8 * model.body("wheelset_1").mass[0])


def test_dof_order_is_spec_order(params):
    """Each vehicle coordinate moves the attachment points as docs/model.md §1.3 says."""
    v = params.vehicle
    model, lay = load_model(params)
    assert [model.joint(i).name for i in range(9)] == list(VEHICLE_JOINTS)
    assert list(lay.vehicle_qpos) == list(range(9)) and list(lay.vehicle_dof) == list(range(9))
    data = mujoco.MjData(model)
    h = 1e-7
    site = {n: model.site(n).id for n in ("passenger_fr", "passenger_rl",
                                          "secondary_vertical_lr_truck",
                                          "primary_vertical_1r_truck", "primary_vertical_4l_truck")}

    def dz(i, name):
        mujoco.mj_resetData(model, data)
        mujoco.mj_forward(model, data)
        z0 = data.site_xpos[site[name], 2]
        data.qpos[lay.vehicle_qpos[i]] = h
        mujoco.mj_forward(model, data)
        return (data.site_xpos[site[name], 2] - z0) / h

    p = params.passenger
    assert dz(0, "passenger_fr") == pytest.approx(1.0)
    assert dz(1, "passenger_fr") == pytest.approx(-p.xd)  # positive pitch lowers the front
    assert dz(2, "passenger_fr") == pytest.approx(p.yd)  # positive roll raises the right
    assert dz(1, "passenger_rl") == pytest.approx(p.xd)
    assert dz(2, "passenger_rl") == pytest.approx(-p.yd)
    assert dz(3, "secondary_vertical_lr_truck") == pytest.approx(1.0)
    assert dz(5, "secondary_vertical_lr_truck") == pytest.approx(v.ds)
    assert dz(4, "primary_vertical_1r_truck") == pytest.approx(-v.b)  # wheelset 1 is at +b
    assert dz(7, "primary_vertical_4l_truck") == pytest.approx(v.b)
    assert dz(8, "primary_vertical_4l_truck") == pytest.approx(-v.dp)


def test_tendon_geometry_is_the_spec_deflections(params):
    """Each element's tendons have the analytic δ row J as Jacobian (up to their direction),
    and their stiffness and damping add up to the element's (horizontal ones: two halves)."""
    model, lay = load_model(params)
    data = _forward(model)
    J = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(J, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr,
                            model.ten_J_colind)
    elements = an.suspension_elements(params)
    assert set(lay.element_tendons) == {e.name for e in elements}
    covered = sorted(np.concatenate(list(lay.element_tendons.values())).tolist()
                     + lay.damper_tendons.tolist())
    assert covered == list(range(model.ntendon))
    for e in elements:
        ids = lay.element_tendons[e.name]
        assert len(ids) == (1 if "vertical" in e.name else 2)
        directions = []
        for i in ids:
            row = J[i, lay.vehicle_dof]
            sign = 1.0 if row @ e.J >= 0 else -1.0  # tendons run either way along the element
            directions.append(sign)
            np.testing.assert_allclose(sign * row, e.J, atol=1e-12, err_msg=model.tendon(i).name)
        if len(ids) == 2:
            assert directions[0] == -directions[1]  # antiparallel halves
        assert model.tendon_stiffness[ids].sum() == pytest.approx(e.k, rel=1e-15)
        assert model.tendon_damping[ids].sum() == pytest.approx(e.c, rel=1e-15)
    Fu = an.build_matrices(params).Fu
    for k, d in enumerate(an.DAMPERS):  # MR damper lines: the secondary vertical δ, same sign
        np.testing.assert_array_equal(J[lay.damper_tendons[k]],
                                      J[model.tendon(f"secondary_vertical_{d}").id])
        np.testing.assert_allclose(J[lay.damper_tendons[k], lay.vehicle_dof], Fu[:, k],
                                   atol=1e-12)


def test_heights_follow_the_parameters(params):
    v, g = params.vehicle, params.geometry
    model, _ = load_model(params)
    data = _forward(model)

    def pos(kind, name):
        return (data.xpos if kind == "body" else data.site_xpos)[getattr(model, kind)(name).id]

    axle = g.wheel_radius
    truck = axle + v.hwp + abs(v.htp)
    car = truck + v.hts + v.hcs
    for j, x in ((1, v.l + v.b), (2, v.l - v.b), (3, -v.l + v.b), (4, -v.l - v.b)):
        assert np.allclose(pos("body", f"wheelset_{j}"), [x, 0, axle])
    assert np.allclose(pos("body", "truck_leading"), [v.l, 0, truck])
    assert np.allclose(pos("body", "truck_trailing"), [-v.l, 0, truck])
    assert np.allclose(pos("body", "car_body"), [0, 0, car])
    for tag in ("lr", "ll", "tr", "tl"):
        # Secondary plane: hcs below the car CG, hts above the truck CG.
        for kind in ("longitudinal", "lateral"):
            for half in ("a", "b"):
                name = f"secondary_{kind}_{tag}_{half}"
                assert pos("site", f"{name}_car")[2] == pytest.approx(car - v.hcs)
                assert pos("site", f"{name}_truck")[2] == pytest.approx(truck + v.hts)
        # Vertical: on the line (±l, ±ds), between the two centre-of-gravity levels.
        lo = pos("site", f"secondary_vertical_{tag}_truck")
        hi = pos("site", f"secondary_vertical_{tag}_car")
        assert np.allclose(lo[:2], hi[:2]) and abs(lo[0]) == pytest.approx(v.l)
        assert abs(lo[1]) == pytest.approx(v.ds) and (lo[1] < 0) == tag.endswith("r")
        assert (lo[2], hi[2]) == (pytest.approx(truck), pytest.approx(car))
    for tag in ("1r", "2l", "3r", "4l"):
        # Primary plane: |htp| below the truck CG, hwp above the axle.
        for kind in ("longitudinal", "lateral"):
            for half in ("a", "b"):
                name = f"primary_{kind}_{tag}_{half}"
                assert pos("site", f"{name}_truck")[2] == pytest.approx(axle + v.hwp)
                assert pos("site", f"{name}_guide")[2] == pytest.approx(axle + v.hwp)
        box = pos("site", f"primary_vertical_{tag}_axlebox")
        top = pos("site", f"primary_vertical_{tag}_truck")
        assert abs(box[1]) == pytest.approx(v.dp) and (box[1] < 0) == tag.endswith("r")
        assert np.allclose(box[:2], top[:2]) and (box[2], top[2]) == (
            pytest.approx(axle), pytest.approx(truck))
    p = params.passenger
    assert np.allclose(pos("site", "passenger_fr"), [p.xd, -p.yd, car + p.zd])


def test_rest_tension_is_zero_without_gravity(params):
    model, lay = load_model(params)
    data = _forward(model)
    np.testing.assert_allclose(data.ten_length, model.tendon_lengthspring[:, 0], atol=1e-12)
    assert np.abs(data.qfrc_smooth[lay.vehicle_dof]).max() < 1e-6


@pytest.mark.parametrize("config", ["passive", "mr"])
def test_gravity_on_model_rests_at_design_geometry(params, config):
    """Preloaded springs carry the weight: 2 s from the design geometry, no drift."""
    v = params.vehicle
    model, lay = load_model(params, config=config, gravity=True)
    data = _forward(model)
    # Static forces really are there: the secondary springs push the car up by mc·g.
    assert data.qfrc_passive[lay.vehicle_dof[0]] == pytest.approx(v.mc * GRAVITY, rel=1e-9)
    # Each truck: primary springs push up (mt + mc/2)·g, secondary springs down mc/2·g.
    assert data.qfrc_passive[lay.vehicle_dof[3]] == pytest.approx(v.mt * GRAVITY, rel=1e-9)
    # Horizontal elements carry nothing; MR dampers and vertical springs share their lines.
    assert np.abs(data.qfrc_passive[lay.vehicle_dof[[1, 2, 4, 5, 7, 8]]]).max() < 1e-6
    zeros = np.zeros(8)
    worst = 0.0
    for _ in range(int(round(2.0 / model.opt.timestep))):
        set_wheelsets(model, data, lay, zeros, zeros, params)
        mujoco.mj_step(model, data)
        worst = max(worst, np.abs(data.qpos[lay.vehicle_qpos]).max())
    assert worst < 1e-6
    q, qd = vehicle_state(data, lay)
    assert np.abs(qd).max() < 1e-6


def test_wheelset_mapping_moves_the_axle_boxes_as_spec(params):
    """Axle box on side sy moves (dp/a)·z_side (paper) or the rigid-wheelset formula (docs/model.md §4.6)."""
    v = params.vehicle
    rng = np.random.default_rng(3)
    w1 = rng.normal(size=8) * 1e-5  # small: the hinge is exact only to first order
    for reading in ("paper", "rigid"):
        model, lay = load_model(params, wheelset_input=reading)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        z0 = data.site_xpos.copy()
        set_wheelsets(model, data, lay, w1, np.zeros(8), params, reading)
        mujoco.mj_forward(model, data)
        for j in range(1, 5):
            zr, zl = w1[2 * j - 2], w1[2 * j - 1]
            for side, sy, z_side in (("r", 1, zr), ("l", -1, zl)):
                sid = model.site(f"primary_vertical_{j}{side}_axlebox").id
                moved = data.site_xpos[sid, 2] - z0[sid, 2]
                if reading == "paper":
                    expect = v.dp / v.a * z_side
                else:
                    expect = (zr + zl) / 2 + sy * v.dp / v.a * (zr - zl) / 2
                assert moved == pytest.approx(expect, rel=1e-6, abs=1e-12)
    qpos, qvel = wheelset_qpos(np.tile(w1, (3, 1)), np.zeros((3, 8)), params)
    assert qpos.shape == qvel.shape == (3, 8)
    with pytest.raises(ValueError, match="wheelset_input"):
        wheelset_qpos(w1, w1, params, "flexible")


def test_actuators_and_sensors_are_named():
    model, lay = load_model()
    assert [model.actuator(i).name for i in lay.actuators] == ["mr_lr", "mr_ll", "mr_tr", "mr_tl"]
    assert [model.tendon(i).name for i in lay.damper_tendons] == [
        "mr_damper_lr", "mr_damper_ll", "mr_damper_tr", "mr_damper_tl"]
    assert np.all(model.actuator_ctrllimited == 0)
    for name in ("acc_car", "acc_fr", "acc_fl", "acc_rr", "acc_rl", "acc_truck_leading",
                 "acc_truck_trailing", "angacc_car", "angacc_truck_leading",
                 "angacc_truck_trailing"):
        assert len(lay.sensors[name]) == 3


@pytest.mark.parametrize("gravity", [False, True])
def test_constraint_stage_is_empty_so_skipping_it_changes_nothing(params, gravity):
    """The builder disables MuJoCo's constraint stage (speed). That is exact only while the
    model has nothing for it: with the stage on, no constraint row appears, and a second of
    motion steps to bit-equal states."""
    model, _ = load_model(params, config="mr", gravity=gravity)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    on = mujoco.MjModel.from_xml_string(build_mjcf(params, config="mr", gravity=gravity))
    on.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    runs = []
    for m in (model, on):
        d = mujoco.MjData(m)
        d.qvel[:] = 0.05 * np.sin(np.arange(m.nv) + 1.0)  # every joint moving
        for k in range(2000):
            d.ctrl[:] = 500.0 * np.sin(0.01 * k + np.arange(m.nu))
            mujoco.mj_step(m, d)
            assert d.nefc == 0
        runs.append((d.qpos.copy(), d.qvel.copy(), d.qacc.copy()))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
