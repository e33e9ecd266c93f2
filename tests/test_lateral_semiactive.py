"""Semiactive lateral suspension of the full vehicle (docs/lateral.md, "Semiactive lateral
suspension"): devices in the secondary lateral and yaw positions, the lateral laws, their physics.

Short runs (2 s at dt = 1e-3 s, 200 km/h, well below the linear critical speed of 520.9 km/h)
on the default FRA class 6 track, built once per module (about 4 s single-core: the tests
that read them are marked slow)."""

from __future__ import annotations

import hashlib
import importlib.util
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from controllers.lateral_laws import LATERAL_LAWS
from controllers.registry import modes_for
from railmr_mj import simulate
from railmr_mj.apps.run_args import mode_help
from railmr_mj.model.params import ParamsError
from railmr_mj.model.vehicle_full import LateralDevices, load_full_params
from railmr_mj.sim.runspec import RunSpec

SETTLE = 0.5
RUN = dict(model="full", duration=2.0, dt=1e-3, settle=SETTLE, speed_kmh=200.0, seed=3)


def _run(mode: str, params: str | None = None, **kw):
    return simulate(RunSpec(mode=mode, params=params, **{**RUN, **kw}))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    both = tmp_path_factory.mktemp("lateral") / "mr_yaw.toml"
    both.write_text('[lateral_devices]\ndevices = "mr+yaw"\nlaw = "lateral-skyhook"\n')
    modes = ("lateral-passive-off", "lateral-skyhook", "lateral-clipped-optimal",
             "lateral-ideal-active", "lateral-ideal-semiactive")
    out = {m: _run(m) for m in modes}
    out["skyhook+lateral"] = _run("skyhook", str(both), duration=1.0)
    return out


def _ay_rms(res) -> float:
    a = res.lateral[res.window(SETTLE), 0]
    return float(np.sqrt(np.mean(a ** 2)))


def _power(res) -> np.ndarray:
    tr = res.meta["lateral_device_trace"]
    return (tr.force * tr.rate)[res.window(SETTLE)]


@pytest.mark.slow  # the module's six runs: about 4 s single-core, once
def test_the_ideal_semiactive_device_never_injects_energy(runs):
    tr = runs["lateral-ideal-semiactive"].meta["lateral_device_trace"]
    p = tr.force * tr.rate
    assert np.all(p <= 0.0)  # every sample, every device, exactly
    assert p.min() < -10.0  # and it does work (W)
    assert tr.device == "ideal-semiactive" and len(tr.names) == 4


@pytest.mark.slow  # the module's six runs: about 4 s single-core, once
def test_mr_lateral_dampers_dissipate_on_average(runs):
    for name in ("lateral-passive-off", "lateral-skyhook", "lateral-clipped-optimal"):
        p = _power(runs[name])
        assert np.all(p.mean(axis=0) < 0), name
        # Spencer's hysteresis (its series spring k1 and Bouc–Wen z) gives back a little energy
        # at a velocity reversal: within 2 % of what each device dissipates.
        assert np.all(np.clip(p, 0, None).sum(axis=0) < 0.02 * -np.clip(p, None, 0).sum(axis=0)), name


@pytest.mark.slow  # the module's six runs: about 4 s single-core, once
def test_lateral_skyhook_beats_passive_off(runs):
    off, sky = _ay_rms(runs["lateral-passive-off"]), _ay_rms(runs["lateral-skyhook"])
    assert sky < 0.85 * off  # measured: 0.0594 against 0.0805 m/s² (−26 %; unweighted a_y, 1.5 s)
    assert _ay_rms(runs["lateral-clipped-optimal"]) < 0.85 * off  # measured: 0.0598 (−26 %)


@pytest.mark.slow  # the module's six runs: about 4 s single-core, once
def test_ideal_active_is_at_least_as_good_as_ideal_semiactive_on_its_objective(runs):
    r = load_full_params().lateral.devices.force_weight

    def objective(res) -> float:
        i = res.window(SETTLE)
        f = res.meta["lateral_device_trace"].force[i]
        return float(np.mean(np.sum(res.lateral[i] ** 2, axis=1)) + r * np.mean(np.sum(f ** 2, axis=1)))

    active, semi = objective(runs["lateral-ideal-active"]), objective(runs["lateral-ideal-semiactive"])
    assert active <= semi
    assert objective(runs["lateral-ideal-semiactive"]) < objective(runs["lateral-passive-off"])


@pytest.mark.slow  # the module's six runs: about 4 s single-core, once
def test_vertical_and_lateral_laws_run_together_with_yaw_devices(runs):
    res = runs["skyhook+lateral"]
    tr = res.meta["lateral_device_trace"]
    assert tr.law == "lateral-skyhook" and len(tr.names) == 8
    assert tr.names[4:] == ("yaw_device_lr", "yaw_device_ll", "yaw_device_tr", "yaw_device_tl")
    assert np.any(res.voltage_command[res.window(SETTLE)] > 0)  # the vertical skyhook switches
    assert np.any(tr.command[:, 4:] > 0) and np.all(_power(res).mean(axis=0) < 0)


# The default full run (passive lateral positions) before the lateral devices existed: the
# SHA-256 of its lateral accelerations, creep forces and vertical accelerations (main at 3375e7d).
DEFAULT_DIGEST = "010cb1a8d855af4ee0f6e8a562584119c877cb905883b03f32c5edaba6c4bdf2"


def test_the_default_full_run_is_unchanged_bit_for_bit():
    res = simulate(RunSpec(mode="passive", model="full", duration=0.5, dt=1e-3, settle=0.1, seed=2))
    h = hashlib.sha256()
    for a in (res.lateral, res.creep_force, res.qdd, res.q):
        h.update(np.ascontiguousarray(a).tobytes())
    assert h.hexdigest() == DEFAULT_DIGEST
    assert "lateral_device_trace" not in res.meta


DOCS = Path(__file__).resolve().parents[1] / "docs"


def _reference():
    spec = importlib.util.spec_from_file_location("docs_reference", DOCS / "_gen" / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_lateral_mode_and_key_is_documented():
    """``--help`` and the generated CLI reference list every lateral mode; docs/lateral.md's
    tables have a row for each mode and each [lateral_devices] key (a new one fails here)."""
    cli = _reference().cli_markdown().split("\n## railmr run\n")[1].split("\n## railmr ")[0]
    page = (DOCS / "lateral.md").read_text(encoding="utf-8")
    for name in LATERAL_LAWS:
        assert name in mode_help() and name in cli, name
        assert f"| `{name}` |" in page, name
    for f in fields(LateralDevices):
        assert f"| `{f.name}`" in page or f"`, `{f.name}` |" in page, f.name


def test_a_bad_lateral_devices_table_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[lateral_devices]\ndevices = "hydraulic"\n')
    with pytest.raises(ParamsError, match=r"\[lateral_devices\] devices must be one of passive, mr, mr\+yaw"):
        load_full_params(bad)
    law = tmp_path / "law.toml"
    law.write_text('[lateral_devices]\nlaw = "sky"\n')
    with pytest.raises(ValueError, match=r"\[lateral_devices\] law must be one of"):
        simulate(RunSpec(mode="passive", params=str(law), **RUN))


def test_a_lateral_mode_on_the_vertical_model_is_refused():
    """The vertical model has no lateral devices for the law to act on: one line naming the
    model it needs, not a Passive run under the lateral mode's name."""
    with pytest.raises(ValueError, match="add --model full") as exc:
        RunSpec(mode="lateral-skyhook", duration=0.3)
    assert "\n" not in str(exc.value)
    assert "lateral-skyhook" not in modes_for("vertical") and "lateral-skyhook" in modes_for("full")
    assert "passive" in modes_for("vertical") and "passive" in modes_for("full")