"""Sweep specification: the grid of runs (:class:`SweepSpec`) and one run of it (:class:`Case`).

A spec comes from flags or a TOML file; :meth:`SweepSpec.cases` expands the cartesian product
into cases with stable ids (a hash of everything that determines a result, including the values
of the parameter file and of a CSV track). :mod:`railmr_mj.apps.sweep` runs them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from controllers.lqg_design import DESIGN_MODELS
from controllers.registry import MODES
from railmr_mj import defaults
from railmr_mj.messages import short, unknown_name
from railmr_mj.model.analytic import WHEELSET_INPUTS
from railmr_mj.model.files import read_bounded
from railmr_mj.model.params import (
    DAMPER_SETS,
    DEFAULT_DAMPER,
    DEFAULT_VEHICLE,
    MAX_FILE_BYTES,
    ParamsError,
    damper_path,
    is_damper_file,
    is_vehicle_file,
    vehicle_path,
)
from railmr_mj.model.track import LENGTH_UNITS, SPECTRA
from railmr_mj.model.track_level import LevelError, describe_level, parse_level, resolve_level
from railmr_mj.sim.bounds import check_seed
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import MODELS

__all__ = ["SweepError", "SweepSpec", "Case", "SPEC_KEYS", "KEY_ALIASES", "ENGINES", "valid_modes", "MAX_RUNS"]

# One directory per run under <out>/runs/, and the tables hold every run in memory: beyond
# this, split the grid into several sweeps (several --out folders).
MAX_RUNS = 100_000


class SweepError(ValueError):
    """A sweep specification that cannot be used (one-line message)."""


def valid_modes() -> tuple[str, ...]:
    """Every registered mode (``controllers.registry.MODES``)."""
    return tuple(MODES)


def _valid_tracks() -> tuple[str, ...]:
    return tuple(SPECTRA) + ("periodic",)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    """One run of the grid (all that determines its result). Paths are absolute.

    ``speed_kmh`` None means the parameters' V. ``params_sha256`` is the digest of the loaded
    parameter file (before the speed override); ``track_sha256`` that of a CSV track's bytes.
    """

    mode: str
    track: str
    level: float
    speed_kmh: float | None
    seed: int
    duration: float
    engine: str
    dt: float
    params: str | None
    settle: float
    wheelset_input: str
    sensor_noise: float
    params_sha256: str
    track_sha256: str | None = None
    device: str | None = None
    damper: str = DEFAULT_DAMPER
    controller_params: str | None = None
    controller_params_sha256: str | None = None
    control_delay: float = 0.0
    length_unit: str = "m"
    vehicle: str = DEFAULT_VEHICLE
    design_model: str = "rigid"
    device_band: tuple[float, ...] | None = None  # RunSpec.device_band: (c_Off, c_On[, τ]) (railmr damper map)
    model: str = "vertical"

    def key(self) -> dict[str, Any]:
        """What the id hashes: values, not file locations (no device: the mode's default, and
        no damper, vehicle or model when it is the default, so ids of earlier sweeps stay)."""
        d = dataclasses.asdict(self)
        d.pop("params")
        d.pop("controller_params")
        for key, default in (("device", None), ("damper", DEFAULT_DAMPER), ("controller_params_sha256", None),
                             ("control_delay", 0.0), ("length_unit", "m"), ("vehicle", DEFAULT_VEHICLE),
                             ("design_model", "rigid"), ("device_band", None),
                             ("model", "vertical")):
            if d[key] == default:  # absent unless used, so ids of earlier sweeps stay
                d.pop(key)
        if is_vehicle_file(self.vehicle):  # a vehicle file: its values are in params_sha256
            d["vehicle"] = Path(self.vehicle).name
        if is_damper_file(self.damper):  # a damper file: the same
            d["damper"] = Path(self.damper).name
        if self.track_sha256 is not None:  # a CSV track is identified by its content
            d["track"] = Path(self.track).name
            if self.level != 1.0:  # a level now scales a CSV (it was ignored): not an earlier run
                d["csv_heights_scaled"] = True
        return d

    @property
    def run_id(self) -> str:
        text = json.dumps(self.key(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def run_parameters(self) -> dict[str, Any]:
        """The run's parameters as table columns (JSON-ready); ``model`` only when it is not
        ``vertical`` (a vertical run's summary.json and table row keep the keys they had)."""
        out = {
            "mode": self.mode, "track": self.track, "level": self.level,
            "level_label": self.level_label(),
            "speed_kmh": self.speed_kmh, "seed": self.seed, "duration": self.duration,
            "engine": self.engine, "dt": self.dt, "params": self.params, "settle": self.settle,
            "wheelset_input": self.wheelset_input, "sensor_noise": self.sensor_noise,
            "damper": self.damper, "vehicle": self.vehicle,
        }
        if self.model != "vertical":
            out["model"] = self.model
        return out

    def level_label(self) -> str | None:
        """The level in both forms (``1 (= paper×26.24)``); None on the periodic track."""
        if self.track == "periodic":
            return None
        return describe_level(self.level, self.track if self.track in SPECTRA else None)

    def runspec(self) -> RunSpec:
        """The run this case is (the same RunSpec ``railmr run`` builds from its replay)."""
        return RunSpec(mode=self.mode, track=self.track, level=self.level, speed_kmh=self.speed_kmh,
                       seed=self.seed, duration=self.duration, engine=self.engine, dt=self.dt,
                       settle=self.settle, params=self.params, wheelset_input=self.wheelset_input,
                       sensor_noise=self.sensor_noise, device=self.device, damper=self.damper,
                       controller_params=self.controller_params, control_delay=self.control_delay,
                       params_sha256=self.params_sha256,
                       controller_params_sha256=self.controller_params_sha256,
                       length_unit=self.length_unit, vehicle=self.vehicle, design_model=self.design_model,
                       device_band=self.device_band, model=self.model)

    def command(self) -> list[str]:
        """The ``railmr run`` argv that replays this case exactly (every flag explicit)."""
        return self.runspec().command()

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict; ``device_band`` only when set and ``model`` only when it is not
        ``vertical`` (the files of other runs stay what they were; :meth:`from_dict` round-trips)."""
        d = dataclasses.asdict(self)
        if d["device_band"] is None:
            del d["device_band"]
        if d["model"] == "vertical":
            del d["model"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Case":
        if d.get("device_band") is not None:  # a JSON list reads back as the tuple it was
            d = {**d, "device_band": tuple(d["device_band"])}
        return cls(**d)


# ---------------------------------------------------------------------------------------------
# The grid
# ---------------------------------------------------------------------------------------------

SPEC_KEYS = ("speed_kmh", "tracks", "levels", "modes", "seeds", "duration", "engine", "dt", "params",
             "settle", "wheelset_input", "sensor_noise", "damper", "length_unit", "vehicle", "design_model",
             "model")
_LIST_KEYS = ("speeds", "tracks", "levels", "modes", "seeds")
# The speed is spelled speed_kmh wherever a user types it (RunSpec, --speed-kmh, the tables'
# column); the field keeps its name ``speeds`` (sweep.json, SweepSpec(speeds=…)), which sweep
# files and flags still accept as the old spelling.
KEY_ALIASES = {"speed_kmh": "speeds"}
_ACCEPTED_KEYS = SPEC_KEYS + tuple(KEY_ALIASES.values())
_SHOWN = {field: key for key, field in KEY_ALIASES.items()}  # field → the name messages give


def _fields(values: dict[str, Any], where: str = "") -> dict[str, Any]:
    """``values`` with each key under its field's name (``speed_kmh`` → ``speeds``)."""
    out = dict(values)
    for key, field_name in KEY_ALIASES.items():
        if key in out:
            if out.get(field_name) is not None and out[key] is not None:
                raise SweepError(f"{where}give '{key}' or its old spelling '{field_name}', not both")
            value = out.pop(key)
            if value is not None or field_name not in out:
                out[field_name] = value
    return out


@dataclass(frozen=True)
class SweepSpec:
    """A grid of runs (the cartesian product of the five lists) and their common settings.

    Attributes
    ----------
    speeds : tuple of float or None
        Running speeds, km/h (the key ``speed_kmh`` of sweep files, ``--speed-kmh`` and
        :meth:`from_flags`; ``speeds`` there too as the old spelling); ``None`` = the
        parameters' ``V`` (the model's speed in m/s).
    tracks : tuple of str
        ``fra1``…``fra6``, ``erri-low``, ``erri-high``, ``periodic`` or a CSV file path.
    levels : tuple of float or str
        Levels of the random tracks (``railmr_mj.model.track_level``): a factor on the standard
        amplitude, ``"paper"`` (the spectrum's paper level, as ``railmr reproduce``) or
        ``"paper×3"`` (also ``"paperx3"``, ``"paper*3"``); default 1, the spectrum's own
        amplitude. On a CSV track a factor on its heights (default 1); the periodic track
        ignores them, as ``railmr run`` does.
    modes : tuple of str
        ``passive``, ``passive-off``, ``passive-on`` or a controller name of
        :data:`controllers.registry.CONTROLLERS`.
    seeds : tuple of int
        Random seeds (track profile and sensor noise).
    duration, dt, settle : float
        Simulated time, engine step, and time discarded before the RMS (s), as ``railmr run``.
    engine : str
        ``analytic`` or ``mujoco``.
    params : str or None
        Parameter override file (TOML) for every run.
    wheelset_input : str
        ``paper`` or ``rigid``.
    sensor_noise : float
        Standard deviation of the acceleration sensor noise (m/s², rad/s²).
    damper : str
        Named MR damper set for every run (``railmr_mj.model.params.DAMPER_SETS``).
    length_unit : {"m", "mm"}
        Unit of the columns of the CSV tracks (``railmr_mj.model.track.LENGTH_UNITS``).
    vehicle : str
        Named vehicle (``railmr_mj.model.params.VEHICLES``) or a vehicle TOML file for every run.
    design_model : {"rigid", "flexible"}
        The model the model-based laws are designed on (``RunSpec.design_model``); the cases of
        the other modes keep ``"rigid"`` (they have none, so their ids stay).
    model : {"vertical", "full"}
        The vehicle model of every run (``RunSpec.model``): ``vertical`` (default, the paper's
        9-DOF vehicle) or ``full`` (docs/lateral.md, "Sweeps and recordings of the full
        vehicle"). One per sweep: a list of models is refused in one line (the grid's runs
        share one parameter set and one table's meaning; sweep each model into its folder).
    """

    speeds: tuple[float | None, ...] = (None,)
    tracks: tuple[str, ...] = ("fra6",)
    levels: tuple[float | str | None, ...] = (None,)  # None: railmr_mj.defaults.LEVEL
    modes: tuple[str, ...] = ("passive",)
    seeds: tuple[int, ...] = defaults.SEEDS
    duration: float = defaults.DURATION
    engine: str = defaults.ENGINE
    dt: float = defaults.DT
    params: str | None = None
    settle: float = defaults.SETTLE
    wheelset_input: str = "paper"
    sensor_noise: float = 0.0
    damper: str = DEFAULT_DAMPER
    length_unit: str = "m"
    vehicle: str = DEFAULT_VEHICLE
    design_model: str = "rigid"
    model: str = "vertical"

    def __post_init__(self) -> None:
        for key in _LIST_KEYS:
            value = getattr(self, key)
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                value = (value,)
            value = tuple(value)
            if not value:
                raise SweepError(f"'{_SHOWN.get(key, key)}' is empty: give at least one value")
            object.__setattr__(self, key, value)
        n_runs = math.prod(len(getattr(self, k)) for k in _LIST_KEYS)
        if n_runs > MAX_RUNS:
            raise SweepError(f"the grid has {n_runs} runs, more than the {MAX_RUNS} one sweep "
                             f"folder holds (one directory each): split it into several sweeps")
        object.__setattr__(self, "speeds", tuple(
            None if s is None else _number("speed_kmh", s, positive=True) for s in self.speeds))
        object.__setattr__(self, "levels", tuple(_level(x) for x in self.levels))
        object.__setattr__(self, "seeds", tuple(_integer("seeds", s) for s in self.seeds))
        object.__setattr__(self, "modes", tuple(str(m) for m in self.modes))
        object.__setattr__(self, "tracks", tuple(str(t) for t in self.tracks))
        for key in ("duration", "dt"):
            object.__setattr__(self, key, _number(key, getattr(self, key), positive=True))
        object.__setattr__(self, "settle", _number("settle", self.settle, nonneg=True))
        object.__setattr__(self, "sensor_noise", _number("sensor_noise", self.sensor_noise, nonneg=True))
        if self.dt > self.duration:
            raise SweepError(f"dt = {self.dt} s exceeds the duration {self.duration} s")
        modes = valid_modes()
        for m in self.modes:
            if m not in modes:
                raise SweepError(unknown_name("mode", m, modes))
            if self.model in MODELS and self.model not in MODES[m].models:
                raise SweepError(f"mode {m} acts on devices of the {' or '.join(MODES[m].models)} "
                                 f"vehicle model only: add --model {MODES[m].models[0]} (model = "
                                 f"{MODES[m].models[0]!r} in a sweep file)")
        if self.engine not in ENGINES:
            raise SweepError(unknown_name("engine", self.engine, ENGINES))
        if not isinstance(self.damper, str):
            raise SweepError(f"'damper': {short(self.damper)} is not a name or a file path")
        if is_damper_file(self.damper):  # absolute, as params: a case replays from any folder
            try:
                damper_path(self.damper)
            except ParamsError as exc:
                raise SweepError(str(exc)) from None
            object.__setattr__(self, "damper", str(Path(self.damper).expanduser().resolve()))
        elif self.damper not in DAMPER_SETS:
            raise SweepError(unknown_name("damper", self.damper, DAMPER_SETS))
        if self.length_unit not in LENGTH_UNITS:
            raise SweepError(unknown_name("length_unit", self.length_unit, LENGTH_UNITS))
        if not isinstance(self.vehicle, str):
            raise SweepError(f"'vehicle': {short(self.vehicle)} is not a name or a file path")
        try:
            vehicle_path(self.vehicle)
        except ParamsError as exc:
            raise SweepError(str(exc)) from None
        if is_vehicle_file(self.vehicle):  # absolute, as params: a case replays from any folder
            object.__setattr__(self, "vehicle", str(Path(self.vehicle).expanduser().resolve()))
        if self.wheelset_input not in WHEELSET_INPUTS:
            raise SweepError(unknown_name("wheelset_input", self.wheelset_input, WHEELSET_INPUTS))
        if self.design_model not in DESIGN_MODELS:
            raise SweepError(unknown_name("design_model", self.design_model, DESIGN_MODELS))
        _check_model(self.model)
        tracks = []
        for t in self.tracks:
            if t.lower().endswith(".csv"):
                p = Path(t).expanduser().resolve()
                if not p.is_file():
                    raise SweepError(f"track file not found: {t}")
                tracks.append(str(p))
            elif t in _valid_tracks():
                tracks.append(t)
            else:
                raise SweepError(unknown_name("track", t, _valid_tracks(), extra=" or FILE.csv"))
        object.__setattr__(self, "tracks", tuple(tracks))
        if self.params is not None:
            p = Path(self.params).expanduser().resolve()
            if not p.is_file():
                raise SweepError(f"parameter file not found: {self.params}")
            object.__setattr__(self, "params", str(p))

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_flags(cls, base: "SweepSpec | None" = None, **flags: Any) -> "SweepSpec":
        """A spec from command-line values; ``None`` values keep ``base``'s (or the default).

        List keys (speed_kmh, tracks, levels, modes, seeds) take a list, a comma-separated
        string or a list of such strings (``--seeds 1,2 --seeds 3``); seeds also take ranges
        ``1-5``. ``speeds`` is accepted for ``speed_kmh`` (:data:`KEY_ALIASES`).
        """
        unknown = sorted(set(flags) - set(_ACCEPTED_KEYS))
        if unknown:
            raise SweepError(f"unknown sweep key(s) {', '.join(unknown)}; valid: {', '.join(SPEC_KEYS)}")
        values = dataclasses.asdict(base) if base is not None else {}
        for key, value in _fields(flags).items():
            if value is None:
                continue
            if key in _LIST_KEYS:
                value = _split(key, value)
            values[key] = value
        return cls(**values)

    @classmethod
    def from_toml(cls, path: str | Path) -> "SweepSpec":
        """A spec from a TOML file with the keys of :data:`SPEC_KEYS` (top level; ``speeds`` is
        accepted for ``speed_kmh``).

        Relative paths (``params``, CSV tracks) are relative to the TOML file's directory.
        """
        path = Path(path)
        try:
            data = tomllib.loads(read_bounded(path, MAX_FILE_BYTES, "sweep file", SweepError).decode("utf-8"))
        except FileNotFoundError:
            raise SweepError(f"sweep file not found: {path}") from None
        except UnicodeDecodeError:
            raise SweepError(f"{path}: not UTF-8 text, so not a sweep file") from None
        except tomllib.TOMLDecodeError as exc:
            raise SweepError(f"{path}: not valid TOML ({exc})") from None
        unknown = sorted(set(data) - set(_ACCEPTED_KEYS))
        if unknown:
            raise SweepError(f"{path}: unknown key(s) {', '.join(unknown)}; valid keys: "
                             f"{', '.join(SPEC_KEYS)}")
        data = _fields(data, f"{path}: ")
        here = path.resolve().parent

        def rel(p: str) -> str:
            q = Path(p).expanduser()
            return str(q if q.is_absolute() else here / q)

        if isinstance(data.get("params"), str):
            data["params"] = rel(data["params"])
        if isinstance(data.get("vehicle"), str) and is_vehicle_file(data["vehicle"]):
            data["vehicle"] = rel(data["vehicle"])
        if isinstance(data.get("damper"), str) and is_damper_file(data["damper"]):
            data["damper"] = rel(data["damper"])
        if "tracks" in data:
            tracks = data["tracks"] if isinstance(data["tracks"], list) else [data["tracks"]]
            data["tracks"] = [rel(t) if isinstance(t, str) and t.lower().endswith(".csv") else t
                              for t in tracks]
        try:
            return cls(**data)
        except SweepError as exc:
            raise SweepError(f"{path}: {exc}") from None

    # -- the grid ----------------------------------------------------------------------------
    def cases(self) -> list[Case]:
        """The grid: product(speeds, tracks, levels, modes, seeds), duplicates removed."""

        params = self.file_params()
        digest = params.digest()
        if self.design_model == "flexible" and not params.flexible_car_body.modes:
            raise SweepError("design_model flexible needs a flexible car body ([flexible_car_body] "
                             "modes >= 1 in params); this one is rigid")
        track_sha = {t: _sha256_file(Path(t)) for t in self.tracks if t.lower().endswith(".csv")}
        out, seen = [], set()
        for speed, trk, level, mode, seed in itertools.product(
                self.speeds, self.tracks, self.levels, self.modes, self.seeds):
            level = _case_level(level, trk)
            case = Case(mode=mode, track=trk, level=level, speed_kmh=speed, seed=seed,
                        duration=self.duration, engine=self.engine, dt=self.dt, params=self.params,
                        settle=self.settle, wheelset_input=self.wheelset_input,
                        sensor_noise=self.sensor_noise, params_sha256=digest,
                        track_sha256=track_sha.get(trk), damper=self.damper,
                        length_unit=self.length_unit if trk in track_sha else "m", vehicle=self.vehicle,
                        design_model=self.design_model if MODES[mode].model_based else "rigid",
                        model=self.model)
            if case.run_id not in seen:
                seen.add(case.run_id)
                out.append(case)
        return out

    def file_params(self):
        """The parameters every run loads (before its speed), as ``railmr run`` loads them
        (``RunSpec.file_params``: the vehicle and damper set, or the full vehicle's vertical
        plane); a model the settings do not allow (``--model full`` with another engine,
        vehicle or damper set, as ``RunSpec`` checks it) or a bad file is a SweepError."""
        try:
            return RunSpec(engine=self.engine, damper=self.damper, vehicle=self.vehicle,
                           params=self.params, model=self.model).file_params()
        except (ParamsError, ValueError) as exc:
            raise SweepError(str(exc)) from None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict; ``model`` only when it is not ``vertical`` (a vertical sweep's
        sweep.json keeps the keys it had; ``SweepSpec(**d)`` round-trips)."""
        d = dataclasses.asdict(self)
        if d["model"] == "vertical":
            del d["model"]
        return d


def _check_model(model: Any) -> None:
    """``model``: one of :data:`MODELS`; a list (several models in one grid) is refused."""
    if isinstance(model, (list, tuple)):
        raise SweepError(f"'model': a sweep runs one model, not {short(list(model))}: sweep each of "
                         f"{', '.join(MODELS)} into its own --out folder")
    if model not in MODELS:
        raise SweepError(unknown_name("model", model, MODELS))


def _level(value: Any) -> float | str | None:
    """A ``levels`` entry: None, a factor (float) or a paper multiple's canonical text."""
    if value is None:
        return None
    try:
        req = parse_level(value, "'levels'")
    except LevelError as exc:
        raise SweepError(str(exc)) from None
    return req.text if req.paper else req.value


def _case_level(level: float | str | None, trk: str) -> float:
    """The factor of ``level`` on track ``trk`` (the periodic track ignores it: 1, as before)."""
    if trk == "periodic":
        return 1.0 if level is None or isinstance(level, str) else level
    try:
        return resolve_level(level, trk if trk in SPECTRA else None, "'levels'").factor
    except LevelError as exc:
        raise SweepError(str(exc)) from None


def _number(key: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    try:
        if isinstance(value, bool):
            raise ValueError
        x = float(value)
    except (TypeError, ValueError):
        raise SweepError(f"'{key}': {short(value)} is not a number") from None
    if not math.isfinite(x):
        raise SweepError(f"'{key}': {short(value)} must be finite")
    if positive and x <= 0:
        raise SweepError(f"'{key}': {short(value)} must be > 0")
    if nonneg and x < 0:
        raise SweepError(f"'{key}': {short(value)} must be >= 0")
    return x


def _integer(key: str, value: Any) -> int:
    """A seed: an int, an integral float or a decimal string, exactly (never via a float)."""
    x: Any = value
    if isinstance(value, str):
        try:
            x = int(value.strip())
        except ValueError:
            x = value
    if isinstance(x, float) and math.isfinite(x) and x == int(x) and abs(x) <= 2**53:
        x = int(x)
    if isinstance(x, bool) or not isinstance(x, int):
        raise SweepError(f"'{key}': {short(value)} is not a whole number")
    try:
        return check_seed(x, flag=f"'{key}'")
    except ValueError as exc:
        raise SweepError(str(exc)) from None


def _split(key: str, value: Any) -> list[Any]:
    items = value if isinstance(value, (list, tuple)) else [value]
    out: list[Any] = []
    for item in items:
        if not isinstance(item, str):
            out.append(item)
            continue
        for part in (p.strip() for p in item.split(",")):
            if not part:
                raise SweepError(f"'{key}': empty item in {short(item)}")
            if key == "seeds" and "-" in part.lstrip("-"):
                lo, hi = part.split("-", 1)
                a, b = _integer(key, lo), _integer(key, hi)
                if b < a:
                    raise SweepError(f"'{key}': range {short(part)} is empty")
                if b - a >= MAX_RUNS:
                    raise SweepError(f"'{key}': range {short(part)} has {b - a + 1} seeds, more "
                                     f"than the {MAX_RUNS} runs one sweep folder holds")
                out.extend(range(a, b + 1))
            else:
                out.append(part)
    return out
