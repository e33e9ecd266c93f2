"""The lateral laws' compiled step (``controllers/lateral_kernel.py``) inside the engine's
compiled loop (``analytic_lateral.law_segment``) against the Python laws it replaced.

The references are main's numbers at 265a878, when each lateral law ran in Python every 1 ms
between compiled segments: for each law a 0.3 s full run (dt = 5e-4 s, 200 km/h, seed 3, the
default FRA class 6 track), the RMS of the car-centre and passenger-point lateral accelerations
(m/s²), of each lateral device's force (N) and command (V, N for the ideal devices), and the
SHA-256 of the lateral accelerations, q, the devices' force, command and rate and the vertical
voltage commands. The arithmetic is the same (the same products, in the same order, on arrays
of the same memory order), so the compiled run is the same bit for bit; the RMS values are
checked first, to 1e-12 relative, so that a difference says how large it is. With
``[lateral_devices]`` ``mr+yaw`` (eight devices) and a vertical law beside the lateral one, the
run calls the loop once per vertical control step instead of once.
"""

from __future__ import annotations

import hashlib
from typing import NamedTuple

import numba
import numpy as np
import pytest

from controllers.lateral_kernel import CLIPPED, FIXED_VOLTAGE, IDEAL, VELOCITY
from controllers.lateral_laws import (
    LATERAL_LAWS,
    LateralClippedOptimal,
    LateralFixedLaw,
    LateralIdealLaw,
    LateralKinematics,
    LateralVelocityLaw,
)
from controllers.velocity_estimate import BandLimitedIntegrator
from controllers.velocity_kernel import VoltageLaw, voltages
from railmr_mj import simulate
from railmr_mj.model.vehicle_full import load_full_params
from railmr_mj.sim.control_step import classes, plain
from railmr_mj.sim.runspec import RunSpec

RUN = dict(model="full", duration=0.3, dt=5e-4, settle=0.0, speed_kmh=200.0, seed=3)
BOTH = '[lateral_devices]\ndevices = "mr+yaw"\nlaw = "lateral-modal-skyhook"\n'


class Reference(NamedTuple):
    """Main's numbers of one run (module docstring)."""

    ay_centre: float
    ay_front: float
    ay_rear: float
    force: tuple[float, ...]
    command: tuple[float, ...]
    digest: str


REFERENCE = {
    "lateral-passive-off": Reference(
        0.007483053176504425, 0.012787883216116803, 0.0030107628947634454,
        (60.84912545403423, 60.84912545403423, 17.624225661520708, 17.624225661520708),
        (0.0, 0.0, 0.0, 0.0),
        "f51cd1083263cfca61781298f4ba80386d47e582179c7787fb37f9f84c68bf1c"),
    "lateral-passive-on": Reference(
        0.012018868430583989, 0.023161459727413746, 0.003493098073334992,
        (153.84849452781208, 153.84849452781208, 20.67839597497836, 20.67839597497836),
        (12.0, 12.0, 12.0, 12.0),
        "a4ab80e7882ed7bdd892698b936c83f4815b05ab3b673027af11375368ba4bfd"),
    "lateral-skyhook": Reference(
        0.0076719921955976985, 0.012803884542043545, 0.0026580857500519716,
        (61.738456379179226, 61.738456379179226, 21.50854691716068, 21.50854691716068),
        (3.1722591245689533, 3.1722591245689533, 10.600599612589027, 10.600599612589027),
        "0e5a34c26b791b9bd80fece5503461cb5c3fe9d48f04733fb0c049bb750d5e95"),
    "lateral-skyhook-continuous": Reference(
        0.00767214343927812, 0.012804447988650559, 0.002658184171540788,
        (61.742503680485356, 61.742503680485356, 21.508600654028296, 21.508600654028296),
        (2.7689747737812525, 2.7689747737812525, 10.600599612589027, 10.600599612589027),
        "07abf7026054e3fbee9f76230212e16391b2084ea606ac857d1134331d712619"),
    "lateral-groundhook": Reference(
        0.012002662241330899, 0.023167603945784484, 0.0035797073311995974,
        (153.8568461008187, 153.8568461008187, 20.499568173107303, 20.499568173107303),
        (11.172821790192828, 11.172821790192828, 6.287615590744373, 6.287615590744373),
        "30fc03e7bd53d02e329d433fb93f672a12b9e3caa240d167a060bfb92a842ef0"),
    "lateral-modal-skyhook": Reference(
        0.007481359520664826, 0.01284237382500022, 0.0029265774590773166,
        (61.74359390148276, 61.74359390148276, 17.264452905135716, 17.264452905135716),
        (2.7689747737812525, 2.7689747737812525, 9.431429168423549, 9.431429168423549),
        "94369da617de65dfd9c08047bf7cd44f8e1fae40f6e8f0155a4a78ecc47e99f5"),
    "lateral-clipped-optimal": Reference(
        0.007464286928709993, 0.01280337558032756, 0.0029749980187359854,
        (61.113411788809, 61.113411788809, 17.372318827200402, 17.372318827200402),
        (1.6956438266006373, 1.6956438266006373, 8.972503754654431, 8.972503754654431),
        "4fccce866b82abed2152456bd4633846d1e2ca87aeeb69bbe9a105265e22461c"),
    "lateral-ideal-active": Reference(
        0.003045074145729563, 0.0017825365540042161, 0.0013030857814889899,
        (55.42335450609521, 55.423354506095194, 22.089632560782327, 22.089632560782324),
        (55.81407958724852, 55.81407958724851, 22.14749797274496, 22.147497972744958),
        "24fed7a1e2059019a2dc7c405158532fdac00c5f61cc65368cbc27ade56323d0"),
    "lateral-ideal-semiactive": Reference(
        0.005436611661770854, 0.007421317109904779, 0.0016506623738558736,
        (5.031670980238047, 5.031670980238047, 23.14297701306874, 23.14297701306874),
        (61.68527313432391, 61.6852731343239, 23.21387254390943, 23.21387254390943),
        "704d7ae2a812c65399c0a8192b31e8ba3cd264d5002dc24f7ab8c42dc196727a"),
    "skyhook+mr+yaw": Reference(
        0.007391415405028355, 0.014485474668854723, 0.002490588352908737,
        (63.80513734498391, 63.80513734498391, 10.60290274100546, 10.60290274100546, 37.9966454153381, 48.39463169400787, 13.614655160975092, 21.71233994665855),
        (2.936941259212815, 2.936941259212815, 9.604491461790191, 9.604491461790191, 2.1984527137169403, 1.8849019595462932, 0.0, 7.625371820459624),
        "6c2c91c50e0cdf91173caa8a7be24e7ad874283ff261bc04442f8decae948b5e"),
    "passive-on+mr+yaw": Reference(
        0.0074975271835250315, 0.014161478881601573, 0.002243212201826081,
        (63.65603549757295, 63.65603549757295, 12.55307303052855, 12.55307303052855, 41.82933484798765, 47.348236671167996, 20.43069394742503, 28.54976559588772),
        (2.8541938667427176, 2.8541938667427176, 10.105851049814456, 10.105851049814456, 2.590138729027332, 2.0767310803359393, 0.0, 1.8298248617052948),
        "1afc6f6bf77ea454b5d5e650cc9e8e80c4e4c20b6dd3263a4581d8c6b6083401"),
}


def _rms(a) -> np.ndarray:
    return np.sqrt(np.mean(np.asarray(a) ** 2, axis=0))


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    path = tmp_path_factory.mktemp("lateral_kernel") / "mr_yaw.toml"
    path.write_text(BOTH)
    return str(path)


@pytest.mark.parametrize("name", list(REFERENCE))
def test_a_compiled_lateral_law_is_the_python_law_bit_for_bit(name, both):
    if "+" in name:  # a vertical law (or voltage) and the modal lateral law on eight devices
        res = simulate(RunSpec(mode=name.split("+")[0], params=both, **RUN))
    else:
        res = simulate(RunSpec(mode=name, **RUN))
    ref, tr = REFERENCE[name], res.meta["lateral_device_trace"]
    ay = _rms(res.lateral)
    np.testing.assert_allclose([ay[0], ay[1], ay[3]], [ref.ay_centre, ref.ay_front, ref.ay_rear],
                               rtol=1e-12, atol=0)
    np.testing.assert_allclose(_rms(tr.force), ref.force, rtol=1e-12, atol=0)
    np.testing.assert_allclose(_rms(tr.command), ref.command, rtol=1e-12, atol=0)
    h = hashlib.sha256()
    for a in (res.lateral, res.q, tr.force, tr.command, tr.rate, res.voltage_command):
        h.update(np.ascontiguousarray(a).tobytes())
    assert h.hexdigest() == ref.digest
    assert tr.law == (name if "+" not in name else "lateral-modal-skyhook")


def test_every_lateral_law_has_a_reference():
    assert set(LATERAL_LAWS) <= set(REFERENCE)


def test_every_lateral_law_is_one_numba_type_so_the_loop_compiles_once():
    """The engine's loop is compiled for the type of (spec, state): every family must give the
    same (a family's unused arrays are empty, every array C-ordered and float), or each would
    compile the loop again."""
    rng = np.random.default_rng(1)
    m, s, n = 4, 9, 50
    kin = LateralKinematics(rng.standard_normal((m, s)), rng.standard_normal((m, s)),
                            np.asfortranarray(rng.standard_normal((m, 2))), 3, 4)
    gains = load_full_params().lateral.devices
    laws = [LateralVelocityLaw(LATERAL_LAWS[name], kin, gains, 2.25, 4e3, 3e4, 1e-3)
            for name in ("lateral-skyhook", "lateral-skyhook-continuous", "lateral-groundhook",
                         "lateral-modal-skyhook")]
    gain = rng.standard_normal((m, n))
    laws += [LateralIdealLaw(gain), LateralFixedLaw(2.25, m),
             LateralClippedOptimal(gain, (rng.standard_normal((n, n)),
                                          rng.standard_normal((n, 4 + m + s))), 2.25)]
    assert [law.spec.kind for law in laws] == [VELOCITY] * 4 + [IDEAL, FIXED_VOLTAGE, CLIPPED]
    trees = [plain(law.control_law()) for law in laws]
    assert len({numba.typeof(t) for t in trees}) == 1
    assert len({classes(law.control_law()) for law in laws}) == 1
    assert laws[5].state.cmd.tolist() == [2.25] * m  # the fixed law holds its voltage from rest
    assert laws[3].spec.velocity.modal.flags.c_contiguous
    assert isinstance(laws[0].spec.velocity.voltage, VoltageLaw)


def test_a_law_objects_step_is_the_python_laws_arithmetic_bit_for_bit():
    """A law object's ``step`` (the one compiled step, from Python) against main's Python laws
    written out: the band-limited velocities, f_d, the voltages; Dyke's rule and the Kalman
    predictor; the LQR on the true state."""
    rng = np.random.default_rng(2)
    m, s, n, vmax, c1a, c1b = 4, 9, 12, 2.25, 4e3, 3e4
    kin = LateralKinematics(rng.standard_normal((m, s)), rng.standard_normal((m, s)),
                            rng.standard_normal((m, 2)), 3, 4)
    g = load_full_params().lateral.devices
    for name in ("lateral-skyhook", "lateral-skyhook-continuous", "lateral-groundhook",
                 "lateral-modal-skyhook"):
        e = LATERAL_LAWS[name]
        law = LateralVelocityLaw(e, kin, g, vmax, c1a, c1b, 1e-3)
        integ = BandLimitedIntegrator(g.velocity_corner, 1e-3, s)
        rule = VoltageLaw(e.continuous, g.rate_floor, vmax, c1a, c1b)
        switched = 0
        for _ in range(20):
            a = rng.standard_normal(s)
            got = law.step(a)
            r = integ.step(a)
            fd = {"skyhook": lambda: -g.c_sky * (kin.car @ r),
                  "groundhook": lambda: -g.c_ground * (kin.bogie @ r),
                  "modal": lambda: kin.modal @ np.array([-g.c_sway * r[3], -g.c_yaw * r[4]])}[e.kind]()
            v = np.zeros(m)
            voltages(rule, fd, np.ascontiguousarray((kin.car + kin.bogie) @ r), v)
            assert np.array_equal(got, v) and np.array_equal(law.fd, fd), name
            switched += int(np.count_nonzero(v))
        assert switched > 0, name  # the rule did switch
    gain = rng.standard_normal((m, n))
    phi, gamma = 0.1 * rng.standard_normal((n, n)), rng.standard_normal((n, 4 + m + s))
    law, x = LateralClippedOptimal(gain, (phi, gamma), vmax), np.zeros(n)
    for _ in range(20):
        a, u, f = rng.standard_normal(s), rng.standard_normal(4 + m), rng.standard_normal(m)
        got = law.step(a, u, f)
        fd = -(gain @ x)
        assert np.array_equal(got, np.where((fd - f) * f > 0.0, vmax, 0.0))
        x = phi @ x + gamma @ np.concatenate([u, a])
        assert np.array_equal(law.state.xhat, x)
    law.reset()
    assert not law.state.xhat.any() and not law.fd.any()
    state = rng.standard_normal(n)
    assert np.array_equal(LateralIdealLaw(gain).step(state), -(gain @ state))
