"""Parameters: the paper's Tables 1–2 (SI) loaded into typed, immutable objects.

The shipped data files are the one source of numbers: ``data/liao_wang_2003.toml`` (vehicle,
controller, track, and the paper-level calibration target, :func:`calibration_target`), one
named vehicle, ``data/vehicles/<name>.toml`` (overrides of its
``[vehicle]``, ``[geometry]`` and ``[passenger]`` keys; ``paper`` = Table 2 as it is, ``manchester``
= the Manchester Benchmark coach, docs/vehicles.md), and one named MR damper set,
``data/dampers/<name>.toml`` (its ``[mr_damper]`` section; ``paper`` = Table 1, ``railway`` =
docs/model.md §3.7; a set of another model of the library adds a ``[damper_model]`` table,
:class:`DamperModelParams`, docs/model.md §3.8). A user file given with ``--params`` overrides any subset of their keys, the
vehicle's and the damper's included; every value is validated, and any problem raises
:class:`ParamsError` with a one-line message naming the section and key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, fields
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, Mapping

from railmr_mj.messages import clip, did_you_mean, short, unknown_name
from railmr_mj.model.dampers.registry import DRIVES, MODELS, SPENCER, model_keys
from railmr_mj.model.files import read_bounded

__all__ = [
    "ParamsError",
    "VehicleParams",
    "MRDamperParams",
    "DamperControllerParams",
    "PassengerParams",
    "PeriodicTrackParams",
    "GeometryParams",
    "SemiactiveLawParams",
    "FlexibleCarBodyParams",
    "MAX_BENDING_MODES",
    "Params",
    "load_params",
    "check_sections",
    "read_toml",
    "params_to_toml",
    "default_params",
    "DATA_FILE",
    "DAMPER_SETS",
    "DEFAULT_DAMPER",
    "damper_set_path",
    "damper_path",
    "is_damper_file",
    "DAMPER_FILE_SECTIONS",
    "damper_derivation",
    "CalibrationTarget",
    "calibration_target",
    "VEHICLES",
    "DEFAULT_VEHICLE",
    "VEHICLE_SECTIONS",
    "is_vehicle_file",
    "vehicle_path",
    "vehicle_source",
    "DamperModelParams",
    "DAMPER_MODEL_SECTION",
    "damper_set_model",
    "DamperIntegratorParams",
    "DAMPER_INTEGRATOR_SECTION",
    "INTEGRATOR_METHODS",
    "RK4_METHOD",
    "ROSENBROCK_METHOD",
]

DATA_FILE = "liao_wang_2003.toml"
DEFAULT_DAMPER = "paper"
DEFAULT_VEHICLE = "paper"
# The sections a vehicle file may override: what the vehicle is (masses, suspension, geometry)
# and where its passengers sit; not the damper, its controller, the track or the laws' gains.
VEHICLE_SECTIONS = ("vehicle", "geometry", "passenger")
MAX_FILE_BYTES = 1 << 20  # a parameter file is a few kB; a larger one is not one (or /dev/zero)
MAX_BENDING_MODES = 10  # "modes" keys: βL of the 10th free–free mode is 33.0; beyond it a
# 24 m car body is no Euler–Bernoulli beam (shear, section modes) and the MuJoCo chain would need
# segments shorter than its time step can carry
MAX_COUNT = 10_000  # "int_pos" keys (N comparisons): each control step costs O(N) and above
# 10⁴ steps of Vmax/N the command is continuous to 0.01 % of Vmax anyway


class ParamsError(ValueError):
    """A parameter file or override that cannot be used (message is one line)."""


# Validation rule per key: "positive" (> 0), "nonneg" (>= 0), "signed" (any finite),
# "int_pos" (integer >= 1), "modes" (integer 0 to MAX_BENDING_MODES).
@dataclass(frozen=True)
class VehicleParams:
    """Vehicle (Table 2). Masses kg, inertias kg·m², stiffness N/m, damping N·s/m, lengths m."""

    mc: float
    mt: float
    V: float
    Icx: float
    Icy: float
    Itx: float
    Ity: float
    kpx: float
    kpy: float
    kpz: float
    cpx: float
    cpy: float
    cpz: float
    ksx: float
    ksy: float
    ksz: float
    csx: float
    csy: float
    csz: float
    hts: float
    hcs: float
    htp: float
    hwp: float
    l: float
    a: float
    ds: float
    b: float
    dp: float

    RULES = {
        **dict.fromkeys(["mc", "mt", "Icx", "Icy", "Itx", "Ity"], "positive"),
        "V": "positive",
        **dict.fromkeys(["kpx", "kpy", "kpz", "ksx", "ksy", "ksz"], "positive"),
        **dict.fromkeys(["cpx", "cpy", "cpz", "csx", "csy", "csz"], "nonneg"),
        **dict.fromkeys(["hts", "hcs", "hwp", "l", "a", "ds", "b", "dp"], "positive"),
        "htp": "signed",  # sign unreadable in the paper; it enters squared
    }


@dataclass(frozen=True)
class MRDamperParams:
    """Spencer MR damper (Table 1): N·s/m, N·s/(m·V), N/m, N/(m·V), m, m⁻², s⁻¹."""

    c0a: float
    c0b: float
    k0: float
    c1a: float
    c1b: float
    k1: float
    x0: float
    alpha_a: float
    alpha_b: float
    gamma: float
    beta: float
    A: float
    n: float
    eta: float

    RULES = {
        "c0a": "positive",
        "c0b": "nonneg",
        "k0": "nonneg",
        "c1a": "positive",
        "c1b": "nonneg",
        "k1": "nonneg",
        "x0": "signed",
        "alpha_a": "nonneg",
        "alpha_b": "nonneg",
        "gamma": "signed",
        "beta": "signed",
        "A": "positive",
        "n": "positive",
        "eta": "positive",
    }


DAMPER_MODEL_SECTION = "damper_model"


@dataclass(frozen=True)
class DamperModelParams:
    """A damper set's model of the library other than Spencer's (``[damper_model]``; the
    registry ``model/dampers/registry.py`` lists each model's keys, units and rules).

    Attributes
    ----------
    model : str
        Registered model name (``bingham``, ``kwok-tanh``, ``bouc-wen``).
    drive : {"voltage", "current"}
        The field variable its coefficients are linear in: the filtered voltage (V) or the coil
        current (A, from the command by i_max/Vmax), docs/model.md §3.8.
    values : tuple of (key, value)
        The model's parameters (SI; slopes per V or per A), in the registry's order.
    """

    model: str
    drive: str
    values: tuple[tuple[str, float], ...]

    def __getitem__(self, key: str) -> float:
        return dict(self.values)[key]

    def as_dict(self) -> dict[str, Any]:
        """{model, drive, key: value …}: the ``[damper_model]`` table that reads back."""
        return {"model": self.model, "drive": self.drive, **dict(self.values)}


DAMPER_INTEGRATOR_SECTION = "damper_integrator"
RK4_METHOD, ROSENBROCK_METHOD = "rk4", "rosenbrock"
INTEGRATOR_METHODS = (RK4_METHOD, ROSENBROCK_METHOD)
DEFAULT_TOLERANCE = 0.01  # N, the Rosenbrock scheme's local force error per step when not given


@dataclass(frozen=True)
class DamperIntegratorParams:
    """How the Spencer damper's internal states are integrated (``[damper_integrator]``,
    docs/model.md §3.14); absent (None on :class:`Params`) means ``rk4``, today's scheme.

    Attributes
    ----------
    method : {"rk4", "rosenbrock"}
        ``rk4``: RK4 sub-steps of at most the run's damper sub-step, raised for stability (the
        default; the table is then left out of the parameters). ``rosenbrock``: the L-stable
        Rosenbrock 2(3) scheme whose steps are chosen by its error estimate.
    tolerance : float
        N, > 0: the largest estimated local error of the damper force in one Rosenbrock step
        (read by ``rosenbrock`` only).
    """

    method: str = RK4_METHOD
    tolerance: float = DEFAULT_TOLERANCE

    def as_dict(self) -> dict[str, Any]:
        """{method, tolerance}: the ``[damper_integrator]`` table that reads back."""
        return {"method": self.method, "tolerance": self.tolerance}


@dataclass(frozen=True)
class DamperControllerParams:
    """Equation 20: N comparisons, step k (dimensionless), maximum voltage vmax (V)."""

    N: int
    k: float
    vmax: float

    RULES = {"N": "int_pos", "k": "nonneg", "vmax": "positive"}


@dataclass(frozen=True)
class PassengerParams:
    """Equation 23 passenger points (m)."""

    xd: float
    yd: float
    zd: float

    RULES = {"xd": "nonneg", "yd": "nonneg", "zd": "signed"}


@dataclass(frozen=True)
class PeriodicTrackParams:
    """Equations 24–25: rail-joint amplitude A (m) and rail length L (m)."""

    amplitude: float
    rail_length: float

    RULES = {"amplitude": "nonneg", "rail_length": "positive"}


@dataclass(frozen=True)
class GeometryParams:
    """Visual sizes (m) for the MJCF bodies and recordings; no physics depends on them, except
    ``car_length`` as the default beam length of a flexible car body."""

    wheel_radius: float
    car_length: float
    car_width: float
    car_height: float
    truck_length: float
    truck_width: float
    truck_height: float

    RULES = dict.fromkeys(
        ["wheel_radius", "car_length", "car_width", "car_height", "truck_length",
         "truck_width", "truck_height"],
        "positive",
    )


@dataclass(frozen=True)
class SemiactiveLawParams:
    """Gains of the velocity-feedback semiactive laws (``controllers/``), and their velocity
    estimate: N·s/m, N·m·s/rad, Hz, m/s (docs/model.md §5.10)."""

    velocity_corner: float
    c_sky: float
    c_ground: float
    hybrid_alpha: float
    c_bounce: float
    c_pitch: float
    c_roll: float
    rate_floor: float

    RULES = {**dict.fromkeys(["velocity_corner", "c_sky", "c_ground", "c_bounce", "c_pitch",
                              "c_roll", "rate_floor"], "positive"), "hybrid_alpha": "nonneg"}


@dataclass(frozen=True)
class FlexibleCarBodyParams:
    """Vertical bending of the car body (docs/model.md §9): a free–free uniform Euler–Bernoulli
    beam superposed on the rigid car body. ``modes`` = 0 (the default) is the rigid car body;
    EI N·m², length m, mass per length kg/m, damping ratio dimensionless; ``length`` = 0 means
    the geometry's ``car_length``, ``mass_per_length`` = 0 means mc/length."""

    modes: int
    EI: float
    length: float
    mass_per_length: float
    damping_ratio: float

    RULES = {"modes": "modes", "EI": "positive", "length": "nonneg",
             "mass_per_length": "nonneg", "damping_ratio": "nonneg"}

    def beam_length(self, geometry: "GeometryParams") -> float:
        """L (m): ``length``, or the geometry's car-body length when it is 0."""
        return self.length if self.length > 0 else geometry.car_length

    def beam_mass_per_length(self, vehicle: VehicleParams, geometry: "GeometryParams") -> float:
        """ρA (kg/m): ``mass_per_length``, or mc/L when it is 0."""
        return (self.mass_per_length if self.mass_per_length > 0
                else vehicle.mc / self.beam_length(geometry))


SECTIONS: dict[str, type] = {
    "vehicle": VehicleParams,
    "mr_damper": MRDamperParams,
    "damper_controller": DamperControllerParams,
    "passenger": PassengerParams,
    "periodic_track": PeriodicTrackParams,
    "geometry": GeometryParams,
    "semiactive_laws": SemiactiveLawParams,
    "flexible_car_body": FlexibleCarBodyParams,
}
# A section that leaves the model as it was when it holds these values: the digest skips it
# then, so every run's parameter digest of before the section existed stays valid (the rigid car
# body does not depend on EI, length, mass per length or damping ratio).
_INERT_WHEN = {"flexible_car_body": ("modes", 0)}


@dataclass(frozen=True)
class Params:
    """The whole parameter set, one immutable object per section."""

    vehicle: VehicleParams
    mr_damper: MRDamperParams
    damper_controller: DamperControllerParams
    passenger: PassengerParams
    periodic_track: PeriodicTrackParams
    geometry: GeometryParams
    semiactive_laws: SemiactiveLawParams
    flexible_car_body: FlexibleCarBodyParams
    # The damper set's model when it is not the Spencer model of ``mr_damper`` (None: Spencer).
    # Not in SECTIONS: a set of the Spencer model has no such table, so its dict and digest
    # stay what they were; ``mr_damper`` stays the controllers' design model either way.
    damper_model: DamperModelParams | None = None
    # The Spencer damper's integrator when it is not RK4 (None: RK4). Not in SECTIONS either, so
    # the dicts and digests of every run with the default scheme stay what they were.
    damper_integrator: DamperIntegratorParams | None = None

    def to_dict(self) -> dict[str, dict[str, float]]:
        """Plain nested dict {section: {key: value}} (with ``damper_model`` and
        ``damper_integrator`` when there are)."""
        out = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        if self.damper_model is not None:
            out[DAMPER_MODEL_SECTION] = self.damper_model.as_dict()
        if self.damper_integrator is not None:
            out[DAMPER_INTEGRATOR_SECTION] = self.damper_integrator.as_dict()
        return out

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of all values (for manifests); a section that changes
        nothing (``[flexible_car_body]`` with modes = 0) is left out, so a rigid car body's digest
        is the one it had before that section existed."""
        values = self.to_dict()
        for section, (key, inert) in _INERT_WHEN.items():
            if values[section][key] == inert:
                del values[section]
        text = json.dumps(values, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def replace(self, section: str, **values: float) -> "Params":
        """A copy with some keys of one section changed (validated)."""
        merged = self.to_dict()
        _merge(merged, {section: values}, source="replace()")
        return _build(merged, source="replace()")


def _closest(name: str, choices: list[str]) -> str:
    # Any key is nearer than none (cutoff 0), compared case-insensitively: 'MC' suggests 'mc'.
    return did_you_mean(name, choices, cutoff=0.0)


def _check_value(section: str, key: str, value: Any, rule: str, source: str) -> float | int:
    where = f"{source}: [{section}] {key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{where} must be a number, got {type(value).__name__} {short(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise ParamsError(f"{where} = {short(value)} is too large for a 64-bit float "
                          "(|x| < 1.8e308)") from None
    if not math.isfinite(x):
        raise ParamsError(f"{where} must be finite, got {short(value)}")
    if rule == "modes":
        if x != int(x) or x < 0 or x > MAX_BENDING_MODES:
            raise ParamsError(f"{where} must be a whole number from 0 (a rigid car body) to "
                              f"{MAX_BENDING_MODES}, got {short(value)}")
        return int(x)
    if rule == "int_pos":
        if x != int(x) or x < 1 or x > MAX_COUNT:
            raise ParamsError(f"{where} must be a whole number from 1 to {MAX_COUNT} (each control "
                              f"step costs O({key})), got {short(value)}")
        return int(x)
    if rule == "positive" and x <= 0:
        raise ParamsError(f"{where} must be > 0, got {short(value)}")
    if rule == "nonneg" and x < 0:
        raise ParamsError(f"{where} must be >= 0, got {short(value)}")
    return x


def _merge(base: dict[str, dict[str, Any]], override: Mapping[str, Any], source: str) -> None:
    for section, table in override.items():
        if section == DAMPER_MODEL_SECTION:
            # Its keys depend on its model (checked by _build_damper_model); another model
            # replaces the table instead of mixing two models' keys.
            if not isinstance(table, Mapping):
                raise ParamsError(f"{source}: [{section}] must be a table of key = value")
            old = base.get(section, {})
            if "model" in table and table["model"] != old.get("model"):
                old = {}
            base[section] = {**old, **table}
            continue
        if section == DAMPER_INTEGRATOR_SECTION:  # its keys are checked by _build_damper_integrator
            if not isinstance(table, Mapping):
                raise ParamsError(f"{source}: [{section}] must be a table of key = value")
            base[section] = {**base.get(section, {}), **table}
            continue
        if section not in SECTIONS:
            raise ParamsError(
                f"{source}: unknown section [{clip(section)}]"
                f"{_closest(section, list(SECTIONS) + [DAMPER_MODEL_SECTION])}"
                f" (valid: {', '.join(SECTIONS)}, {DAMPER_MODEL_SECTION})"
            )
        if not isinstance(table, Mapping):
            raise ParamsError(f"{source}: [{section}] must be a table of key = value")
        keys = [f.name for f in fields(SECTIONS[section])]
        for key, value in table.items():
            if key not in keys:
                raise ParamsError(
                    f"{source}: unknown key {short(key)} in [{section}]{_closest(key, keys)}"
                )
            # Checked here too, so that a bad value names the file it came from (_build checks
            # the merged values again, naming the run's parameter file).
            _check_value(section, key, value, SECTIONS[section].RULES[key], source)
            base[section][key] = value


def check_sections(override: Mapping[str, Any], source: str) -> None:
    """Check ``override`` ({section: {key: value}} of the shipped file's sections) as
    :func:`load_params` would, naming ``source`` (a file of the user's) in the error.

    Raises
    ------
    ParamsError
        An unknown section or key, a value that breaks its rule.
    """
    _merge({section: {} for section in SECTIONS}, override, source)  # the checks only: no values kept


def _build(values: Mapping[str, Mapping[str, Any]], source: str) -> Params:
    sections = {}
    for section, cls in SECTIONS.items():
        table = values.get(section, {})
        missing = [f.name for f in fields(cls) if f.name not in table]
        if missing:
            raise ParamsError(f"{source}: [{section}] is missing {', '.join(missing)}")
        checked = {
            f.name: _check_value(section, f.name, table[f.name], cls.RULES[f.name], source)
            for f in fields(cls)
        }
        sections[section] = cls(**checked)
    model = _build_damper_model(values.get(DAMPER_MODEL_SECTION), source)
    integrator = _build_damper_integrator(values.get(DAMPER_INTEGRATOR_SECTION), source)
    if integrator is not None and model is not None:
        raise ParamsError(f"{source}: [{DAMPER_INTEGRATOR_SECTION}] method {integrator.method!r} "
                          f"integrates the Spencer model only, not the [{DAMPER_MODEL_SECTION}] "
                          f"model {model.model!r}")
    return Params(**sections, damper_model=model, damper_integrator=integrator)


def _build_damper_integrator(table: Mapping[str, Any] | None, source: str) -> DamperIntegratorParams | None:
    """The validated ``[damper_integrator]`` table (None for ``rk4``, the default scheme)."""
    section = DAMPER_INTEGRATOR_SECTION
    if not table:
        return None
    keys = [f.name for f in fields(DamperIntegratorParams)]
    for key in table:
        if key not in keys:
            raise ParamsError(f"{source}: unknown key {short(key)} in [{section}]{_closest(key, keys)}")
    method = table.get("method", RK4_METHOD)
    if not isinstance(method, str) or method not in INTEGRATOR_METHODS:
        raise ParamsError(f"{source}: [{section}] method must be one of "
                          f"{', '.join(INTEGRATOR_METHODS)}, got {short(method)}")
    tolerance = _check_value(section, "tolerance", table.get("tolerance", DEFAULT_TOLERANCE),
                             "positive", source)
    if method == RK4_METHOD:  # its sub-steps are the run's damper sub-step: no tolerance to keep
        return None
    return DamperIntegratorParams(method, float(tolerance))


def _build_damper_model(table: Mapping[str, Any] | None, source: str) -> DamperModelParams | None:
    """The validated ``[damper_model]`` table (None for the Spencer model of ``[mr_damper]``)."""
    section = DAMPER_MODEL_SECTION
    if not table or table.get("model", SPENCER) == SPENCER:
        extra = sorted(set(table or {}) - {"model"})
        if extra:
            raise ParamsError(f"{source}: [{section}] model {SPENCER!r} takes its parameters from "
                              f"[mr_damper], not {', '.join(short(k) for k in extra)}")
        return None
    name, drive = table["model"], table.get("drive", DRIVES[0])
    if not isinstance(name, str) or name not in MODELS:
        raise ParamsError(f"{source}: [{section}] " + unknown_name("model", str(name), [SPENCER, *MODELS]))
    if not isinstance(drive, str) or drive not in DRIVES:
        raise ParamsError(f"{source}: [{section}] drive must be one of {', '.join(DRIVES)}, "
                          f"got {short(drive)}")
    keys = model_keys(MODELS[name], drive)
    names = [k.name for k in keys]
    for key in table:
        if key not in names and key not in ("model", "drive"):
            raise ParamsError(f"{source}: unknown key {short(key)} in [{section}] of model "
                              f"{name!r}{_closest(key, names)}")
    missing = [k for k in names if k not in table]
    if missing:
        raise ParamsError(f"{source}: [{section}] model {name!r} is missing {', '.join(missing)}")
    values = {k.name: _check_value(section, k.name, table[k.name], k.rule, source) for k in keys}
    check = MODELS[name].check
    reason = check(values) if check is not None else ""
    if reason:
        raise ParamsError(f"{source}: [{section}] model {name!r} {reason}")
    return DamperModelParams(name, drive, tuple(values.items()))


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML table of ``path``: at most MAX_FILE_BYTES of UTF-8 text (ParamsError otherwise)."""
    try:
        data = read_bounded(path, MAX_FILE_BYTES, "parameter file", ParamsError)
    except FileNotFoundError:
        raise ParamsError(f"parameter file not found: {path}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ParamsError(f"{path}: not UTF-8 text, so not a parameter file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamsError(f"{path}: not valid TOML ({exc})") from None


def _shipped_values() -> dict[str, Any]:
    with resources.files("railmr_mj.model.data").joinpath(DATA_FILE).open("rb") as fh:
        return tomllib.load(fh)


def _damper_dir() -> Traversable:
    return resources.files("railmr_mj.model.data.dampers")


# The named damper sets: every data/dampers/<name>.toml.
DAMPER_SETS: tuple[str, ...] = tuple(sorted(
    f.name[:-5] for f in _damper_dir().iterdir() if f.name.endswith(".toml")))


def damper_set_path(name: str) -> Traversable:
    """The shipped file of damper set ``name`` (ParamsError listing the valid names if unknown)."""
    if name not in DAMPER_SETS:
        raise ParamsError(unknown_name("damper", name, DAMPER_SETS))
    return _damper_dir().joinpath(f"{name}.toml")


# What a damper file (``--damper FILE.toml``) may hold: a damper set's tables, as the shipped ones.
DAMPER_FILE_SECTIONS = ("mr_damper", DAMPER_MODEL_SECTION, "derivation")


def is_damper_file(damper: str) -> bool:
    """Whether ``damper`` names a file (ends in ``.toml`` or holds a path separator) rather than
    one of :data:`DAMPER_SETS` (the rule of :func:`is_vehicle_file`)."""
    return is_vehicle_file(damper)


def damper_path(damper: str) -> Traversable | Path:
    """The file of damper set ``damper``: a shipped one by name, or a user's damper file (a
    ``damper.toml`` that ``railmr damper fit`` wrote, or one of the same form).

    Raises
    ------
    ParamsError
        An unknown name (one line, listing the valid ones) or a file that does not exist.
    """
    if is_damper_file(damper):
        path = Path(damper).expanduser()
        if not path.is_file():
            raise ParamsError(f"damper file not found: {damper}")
        return path
    return damper_set_path(damper)


def _damper_file(name: str) -> dict[str, Any]:
    path = damper_path(name)
    if not isinstance(path, Path):
        with path.open("rb") as fh:
            return tomllib.load(fh)
    # A user's file: bounded, and each of its errors one line naming the file, as --params.
    data = read_toml(path)
    for section in data:
        if section not in DAMPER_FILE_SECTIONS:
            raise ParamsError(f"{name}: a damper file holds only [mr_damper], [{DAMPER_MODEL_SECTION}] "
                              f"(and [derivation]), not [{clip(section)}]; put it in --params")
    table = data.get("mr_damper")
    if not isinstance(table, Mapping):
        raise ParamsError(f"{name}: a damper file needs a whole [mr_damper] table (the Spencer model "
                          "of the set, also the controllers' design model, docs/model.md §3.8)")
    _merge({"mr_damper": {}}, {"mr_damper": table}, source=name)  # unknown keys, did you mean
    missing = [f.name for f in fields(MRDamperParams) if f.name not in table]
    if missing:
        raise ParamsError(f"{name}: [mr_damper] is missing {', '.join(missing)} (a damper file is a "
                          "whole damper set; --params overrides a few keys)")
    for key, rule in MRDamperParams.RULES.items():
        _check_value("mr_damper", key, table[key], rule, name)
    model = data.get(DAMPER_MODEL_SECTION)
    if model is not None:
        if not isinstance(model, Mapping):
            raise ParamsError(f"{name}: [{DAMPER_MODEL_SECTION}] must be a table of key = value")
        _build_damper_model(model, name)
    return data


def damper_set_model(name: str) -> str:
    """The model of damper set ``name``: its ``[damper_model]`` model, else ``spencer``."""
    return str(_damper_file(name).get(DAMPER_MODEL_SECTION, {}).get("model", SPENCER))


def damper_derivation(name: str) -> dict[str, Any]:
    """The ``[derivation]`` table of a damper set ({} for a set taken as published)."""
    return dict(_damper_file(name).get("derivation", {}))


def _vehicle_dir() -> Traversable:
    return resources.files("railmr_mj.model.data.vehicles")


# The named vehicles: every data/vehicles/<name>.toml.
VEHICLES: tuple[str, ...] = tuple(sorted(
    f.name[:-5] for f in _vehicle_dir().iterdir() if f.name.endswith(".toml")))


def is_vehicle_file(vehicle: str) -> bool:
    """Whether ``vehicle`` names a file (ends in ``.toml`` or holds a path separator) rather than
    one of :data:`VEHICLES`."""
    return vehicle.lower().endswith(".toml") or "/" in vehicle or "\\" in vehicle


def vehicle_path(vehicle: str) -> Traversable | Path:
    """The file of vehicle ``vehicle``: a shipped one by name, or a user's TOML file.

    Raises
    ------
    ParamsError
        An unknown name (one line, with the closest valid name) or a file that does not exist.
    """
    if is_vehicle_file(vehicle):
        path = Path(vehicle).expanduser()
        if not path.exists():
            raise ParamsError(f"vehicle file not found: {vehicle}")
        if not path.is_file():
            raise ParamsError(f"{vehicle}: not a regular file, so not a vehicle file")
        return path
    if vehicle not in VEHICLES:
        raise ParamsError(f"unknown vehicle {short(vehicle)}{_closest(vehicle, list(VEHICLES))} "
                          f"(valid: {', '.join(VEHICLES)}, or a FILE.toml)")
    return _vehicle_dir().joinpath(f"{vehicle}.toml")


def _vehicle_toml(vehicle: str) -> dict[str, Any]:
    path = vehicle_path(vehicle)
    if isinstance(path, Path):  # a user's file: bounded, and its errors in one line
        return read_toml(path)
    with path.open("rb") as fh:
        return tomllib.load(fh)


def _vehicle_file(vehicle: str) -> dict[str, Any]:
    """The overrides of a vehicle (ParamsError for a section no vehicle file may hold)."""
    data = _vehicle_toml(vehicle)
    data.pop("source", None)  # where the values come from: for people, not for the model
    for section in data:
        if section not in VEHICLE_SECTIONS:
            raise ParamsError(f"{vehicle}: a vehicle file holds only [{'], ['.join(VEHICLE_SECTIONS)}] "
                              f"(and [source]), not [{clip(section)}]; put it in --params")
    return data


def vehicle_source(vehicle: str) -> dict[str, Any]:
    """The ``[source]`` table of a vehicle file (where its values come from; {} if none)."""
    return dict(_vehicle_toml(vehicle).get("source", {}))


def load_params(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
                damper: str = DEFAULT_DAMPER, vehicle: str = DEFAULT_VEHICLE) -> Params:
    """Load the paper's parameters with a named vehicle and damper set, optionally overridden.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file with any subset of the sections and keys of the shipped file.
    overrides : mapping, optional
        ``{section: {key: value}}`` applied after ``path``.
    damper : str
        Named MR damper set (``DAMPER_SETS``) or the path of a damper file of the same form (a
        whole ``[mr_damper]``, optionally ``[damper_model]``, e.g. the ``damper.toml`` of
        ``railmr damper fit``): its ``[mr_damper]`` (and ``[damper_model]``, a set of another
        model) comes before ``path``, so a section of the same name in the file overrides any
        of its keys.
    vehicle : str
        Named vehicle (``VEHICLES``; default ``paper``, Table 2 unchanged) or the path of a
        TOML file of the same form: its ``[vehicle]``, ``[geometry]`` and ``[passenger]`` keys
        override the shipped ones before ``path``, so ``path`` overrides any of them in turn.

    Returns
    -------
    Params
        Validated, immutable parameters (SI units).

    Raises
    ------
    ParamsError
        Unknown section or key (with the closest valid name), unknown damper set or vehicle,
        missing or bad damper or vehicle file,
        wrong type, non-finite value, non-positive mass, inertia, stiffness or length, negative
        damping.
    """
    values = _shipped_values()
    _merge(values, _vehicle_file(vehicle), source=str(vehicle))  # paper: no keys, Table 2 as is
    damper_file = _damper_file(damper)
    values["mr_damper"] = dict(damper_file["mr_damper"])
    if DAMPER_MODEL_SECTION in damper_file:  # a set of another model of the library
        values[DAMPER_MODEL_SECTION] = dict(damper_file[DAMPER_MODEL_SECTION])
    if path is not None:
        _merge(values, read_toml(Path(path)), source=str(path))
    if overrides:
        _merge(values, overrides, source="overrides")
    return _build(values, source=str(path) if path is not None else DATA_FILE)


def params_to_toml(params: Params, header: str = "") -> str:
    """The whole parameter set as a TOML file that :func:`load_params` reads back exactly
    (``repr`` of each float round-trips); ``header`` becomes comment lines at the top."""
    lines = [f"# {h}" for h in header.splitlines()]
    for section, table in params.to_dict().items():
        lines += ["", f"[{section}]"] + [f"{k} = {v!r}" for k, v in table.items()]
    return "\n".join(lines).lstrip("\n") + "\n"


@dataclass(frozen=True)
class CalibrationTarget:
    """The paper-level calibration target (docs/model.md §4.9): the Passive car-body vertical
    RMS (m/s²) that a spectrum's paper level gives the paper vehicle (Table 3's value).

    Not a section of :class:`Params`: it belongs to the track, not to the vehicle being studied,
    so a user's parameter file cannot change it (and parameter digests do not depend on it).
    """

    passive_vertical_rms: float

    RULES = {"passive_vertical_rms": "positive"}


CALIBRATION_SECTION = "calibration"


def calibration_target() -> CalibrationTarget:
    """The ``[calibration]`` table of the shipped data file, validated."""
    table = _shipped_values().get(CALIBRATION_SECTION, {})
    cls = CalibrationTarget
    missing = [f.name for f in fields(cls) if f.name not in table]
    if missing:
        raise ParamsError(f"{DATA_FILE}: [{CALIBRATION_SECTION}] is missing {', '.join(missing)}")
    return cls(**{f.name: _check_value(CALIBRATION_SECTION, f.name, table[f.name], cls.RULES[f.name],
                                       DATA_FILE) for f in fields(cls)})


_DEFAULT: Params | None = None


def default_params() -> Params:
    """The paper's parameters (cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_params()
    return _DEFAULT
