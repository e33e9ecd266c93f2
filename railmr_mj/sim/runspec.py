"""A run as a library object: what to simulate, in SI units and names, with its replay command.

:class:`RunSpec` is the one definition of a run for ``railmr run``, ``railmr sweep``, replay and
the Python API (``railmr_mj.simulate(RunSpec(...))``). It loads the parameters, builds the
track, the controller and the :class:`~railmr_mj.sim.scenario.Scenario`, and writes the
``railmr run`` command line that replays it exactly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.lqg_design import DESIGN_MODELS
from controllers.registry import MODES, make_controller
from railmr_mj import defaults
from railmr_mj.messages import short, unknown_name
from railmr_mj.model import track
from railmr_mj.model.params import (
    DAMPER_SETS,
    DEFAULT_DAMPER,
    DEFAULT_VEHICLE,
    Params,
    ParamsError,
    damper_path,
    is_damper_file,
    is_vehicle_file,
    load_params,
    vehicle_path,
)
from railmr_mj.model.track import RailProfile
from railmr_mj.model.track_lateral import LateralProfile, lateral_profile_for_run
from railmr_mj.model.track_level import TrackLevel, parse_level, resolve_level
from railmr_mj.model.vehicle_full import LateralParams, load_full_params
from railmr_mj.sim import bounds
from railmr_mj.sim.devices import DEVICES
from railmr_mj.sim.engine_registry import engines_for
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.scenario import MODELS, Scenario

__all__ = ["RunSpec", "TRACK_CHOICES"]

TRACK_CHOICES = tuple(track.SPECTRA) + ("periodic", "FILE.csv")


@dataclass(frozen=True)
class RunSpec:
    """One run.

    Attributes
    ----------
    mode : str
        A registered mode (``controllers.registry.MODES``): passive, passive-off, passive-on or
        a controller name.
    track : str
        ``fra1``…``fra6``, ``erri-low``, ``erri-high``, ``periodic`` or a CSV file path.
    level : float or str, optional
        Level of a random track (``railmr_mj.model.track_level``): a number is a factor on the
        standard spectrum's amplitude, ``"paper"`` the spectrum's paper level (the level of
        ``railmr reproduce``, ``railmr_mj.model.paper_level.paper_level``), ``"paper×3"`` (also
        ``"paperx3"``, ``"paper*3"``) a multiple of it; None = 1
        (``railmr_mj.defaults.LEVEL``), the spectrum's own amplitude. On a CSV track, a factor
        on its rail heights (None = 1, the file as it is). The periodic track has no level: it
        ignores this one. :meth:`track_level` gives the factor used with its label.
    speed_kmh : float, optional
        Running speed (km/h); None = the parameters' V.
    seed : int
        Seed of the random track and of the sensor noise.
    duration, dt, settle : float
        Run length, engine step and the time discarded before metrics (s).
    engine : str
        A registered engine (``railmr_mj.sim.engines.ENGINES``).
    params : str, optional
        TOML file overriding any parameters.
    wheelset_input : {"paper", "rigid"}
        Reading of the wheelset input (docs/model.md §4.6).
    sensor_noise : float
        Standard deviation of the noise on each measured acceleration (m/s², rad/s²).
    device : str, optional
        Damper device (``railmr_mj.sim.devices.DEVICES``); None = the mode's device.
    controller_params : str, optional
        TOML file the controller is designed with (its model of the vehicle and damper); None =
        ``params``. A robustness run perturbs the plant and keeps the controller nominal.
    control_delay : float
        Time (s) between the controller's output and the damper receiving it.
    damper : str
        Named MR damper parameter set (``railmr_mj.model.params.DAMPER_SETS``) or the path of a
        damper file (``params.damper_path``; its values are in ``params_sha256``); a
        ``[mr_damper]`` section in ``params`` overrides any of its keys.
    params_sha256 : str, optional
        Expected SHA-256 of the parameters (``Params.digest`` of ``params`` loaded, before the
        speed): loading other values is refused. Replay commands carry it, so a replay after
        the file was edited fails with a clear message instead of running other values.
    controller_params_sha256 : str, optional
        The same for ``controller_params``.
    length_unit : {"m", "mm"}
        Unit of a CSV track's columns (``railmr_mj.model.track.LENGTH_UNITS``); only for CSV.
    vehicle : str
        Named vehicle (``railmr_mj.model.params.VEHICLES``; default ``paper``) or the path of a
        vehicle TOML file (docs/vehicles.md); ``params`` overrides any of its keys.
    design_model : {"rigid", "flexible"}
        The vehicle model a model-based law (``MODES[mode].model_based``: the LQG family) is
        designed on: ``"rigid"`` (default), the 9-DOF vehicle whatever the car body;
        ``"flexible"``, the car body's bending modes included (the design parameters must
        have a flexible car body; docs/controllers.md). Modes without a design model ignore it.
    model : {"vertical", "full"}
        ``vertical`` (default): the paper's 9-DOF vehicle. ``full``: the full vehicle with
        lateral dynamics (docs/model.md §11; its parameters ``model/data/lateral_vehicle.toml``,
        which ``params`` overrides, sections ``[lateral]`` included) on the track's vertical and
        lateral irregularities (§4.10); both engines, every mode (a law is designed on the
        rigid 9-DOF model of the full vehicle's vertical plane), the default vehicle and
        damper set.
    device_band : (float, float), optional
        (c_Off, c_On) in N·s/m: the ``ideal-semiactive`` device held inside that viscous band,
        its force magnitude between c_Off·|δ̇| and c_On·|δ̇| (the device's ``c_min``, ``c_max``;
        ``railmr damper map``). None (default): the device's own range, 0 … ∞. Only with the
        ``ideal-semiactive`` device (the run's or its mode's). An optional third number is the
        device's response time τ (s, its ``tau``: the coefficient lags the command with time
        constant τ); τ = 0 is the instantaneous device and is stored as the pair.
    """

    mode: str = "passive"
    track: str = "fra6"
    level: float | str | None = None
    speed_kmh: float | None = None
    seed: int = defaults.SEED
    duration: float = defaults.DURATION
    engine: str = defaults.ENGINE
    dt: float = defaults.DT
    settle: float = defaults.SETTLE
    params: str | None = None
    wheelset_input: str = "paper"
    sensor_noise: float = 0.0
    device: str | None = None
    damper: str = DEFAULT_DAMPER
    controller_params: str | None = None
    control_delay: float = 0.0
    params_sha256: str | None = None
    controller_params_sha256: str | None = None
    length_unit: str = "m"
    vehicle: str = DEFAULT_VEHICLE
    design_model: str = "rigid"
    model: str = "vertical"
    device_band: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(unknown_name("--mode", self.mode, MODES))
        if self.model not in MODES[self.mode].models:
            raise ValueError(f"--mode {self.mode} acts on devices of the "
                             f"{' or '.join(MODES[self.mode].models)} vehicle model only: add "
                             f"--model {MODES[self.mode].models[0]}")
        if not self.duration > 0:
            raise ValueError(f"--duration must be > 0 s, got {self.duration}")
        if self.speed_kmh is not None and not self.speed_kmh > 0:
            raise ValueError(f"--speed-kmh must be > 0 km/h, got {self.speed_kmh}")
        if self.is_random and self.track not in track.SPECTRA:
            raise ValueError(unknown_name("--track", self.track, TRACK_CHOICES))
        if self.engine not in ENGINES:
            raise ValueError(unknown_name("--engine", self.engine, ENGINES))
        if self.device is not None and self.device not in DEVICES:
            raise ValueError(unknown_name("--device", self.device, DEVICES))
        if is_damper_file(self.damper):
            damper_path(self.damper)  # ParamsError: a missing file (a bad one: when loaded)
        elif self.damper not in DAMPER_SETS:
            raise ValueError(unknown_name("--damper", self.damper, DAMPER_SETS))
        vehicle_path(self.vehicle)  # ParamsError: unknown name (did you mean …) or missing file
        # A number keeps bounds' message; a string is read by the one level parser.
        bounds.check_fields(self.seed, None if isinstance(self.level, str) else self.level,
                            self.settle, self.duration)
        if self.track == "periodic":  # no level there: ignored, as before (but well spelled)
            parse_level(self.level)
        else:
            resolve_level(self.level, self._spectrum)  # LevelError: bad spelling, paper on a CSV
        if self.length_unit not in track.LENGTH_UNITS:
            raise ValueError(unknown_name("--length-unit", self.length_unit, track.LENGTH_UNITS))
        if self.length_unit != "m" and not self.track.lower().endswith(".csv"):
            raise ValueError(f"--length-unit {self.length_unit} is the unit of a CSV track's columns; "
                             f"track {short(self.track)} is not one")
        if self.design_model not in DESIGN_MODELS:
            raise ValueError(unknown_name("--design-model", self.design_model, DESIGN_MODELS))
        if self.controller_params_sha256 is not None and self.controller_params is None:
            raise ValueError("--controller-params-sha256 checks the --controller-params file: give both")
        self._check_model()
        self._check_band()

    def _check_band(self) -> None:
        """``device_band``: two numbers 0 ≤ c_Off ≤ c_On (N·s/m; c_On may be ∞), on the
        ``ideal-semiactive`` device; stored as a tuple of floats (a JSON list reads back)."""
        if self.device_band is None:
            return
        try:
            lo, hi, *tau = (float(c) for c in self.device_band)
            if len(tau) > 1:
                raise ValueError
        except (TypeError, ValueError):
            raise ValueError(f"--device-band takes two numbers C_OFF,C_ON (N·s/m), optionally a "
                             f"third TAU (s), got {short(self.device_band)}") from None
        if not (math.isfinite(lo) and 0.0 <= lo <= hi) or math.isnan(hi):
            raise ValueError(f"--device-band needs 0 <= C_OFF <= C_ON N·s/m, got {lo:g}, {hi:g}")
        if tau and not (math.isfinite(tau[0]) and tau[0] >= 0.0):
            raise ValueError(f"--device-band needs a response time 0 <= TAU < inf s, got {tau[0]:g}")
        if tau and tau[0] > 0.0 and not math.isfinite(hi):
            raise ValueError("--device-band with a response time needs a finite C_ON: a lagging "
                             "coefficient is not capped by the desired force, and an unbounded "
                             "one makes the held force's step diverge (docs/damper_map.md)")
        device = self.device if self.device is not None else MODES[self.mode].device
        if device != "ideal-semiactive":
            raise ValueError(f"--device-band bounds the ideal-semiactive device, not {device!r} "
                             "(give --device ideal-semiactive with a controlled mode)")
        # τ = 0 is the instantaneous device: the pair, so its id, command and run are as they were.
        object.__setattr__(self, "device_band", (lo, hi) + tuple(t for t in tau if t > 0.0))

    def _check_model(self) -> None:
        """``--model full``: what runs on it today, refused otherwise in one line."""
        if self.model not in MODELS:
            raise ValueError(unknown_name("--model", self.model, MODELS))
        if self.model == "vertical":
            return
        if self.model not in ENGINES[self.engine].models:
            raise ValueError(f"--model {self.model} runs on the engines "
                             f"{', '.join(engines_for(self.model))}, not --engine {self.engine}")
        if self.vehicle != DEFAULT_VEHICLE or self.damper != DEFAULT_DAMPER:
            raise ValueError("--model full has its own vehicle (model/data/lateral_vehicle.toml, "
                             "overridden by --params) and the default damper set: no --vehicle "
                             "or --damper")
        if self.design_model != "rigid":
            raise ValueError("--model full designs its laws on the rigid 9-DOF model of its vertical "
                             "plane: no --design-model flexible")

    @property
    def is_random(self) -> bool:
        return self.track != "periodic" and not self.track.lower().endswith(".csv")

    @property
    def t_start(self) -> float:
        """Start of the metrics window (s): ``settle``, at most half the run (``railmr run`` then
        warns in one line: ``bounds.settle_warning``)."""
        return min(self.settle, 0.5 * self.duration)

    @property
    def _spectrum(self) -> str | None:
        return self.track if self.is_random else None

    def track_level(self) -> TrackLevel | None:
        """The level used, its factor and its label in both forms (``1 (= paper×26.24)``,
        ``paper×3 (= 0.1143)``); None on the periodic track, which has no level."""
        if self.track == "periodic":
            return None
        return resolve_level(self.level, self._spectrum)

    def resolved_level(self) -> float | None:
        """The level's factor on the track's amplitude (:meth:`track_level`); on a CSV track
        ``level`` as a number (None stays None: the file as it is), None on the periodic track
        unless one was given (it is ignored)."""
        if not self.is_random:
            if self.level is None:
                return None
            return parse_level(self.level).value
        level = resolve_level(self.level, self.track).factor
        if not (math.isfinite(level) and level >= 0):
            raise ValueError(f"--level must be a finite number >= 0, got {level}")
        return level

    def resolved(self, params: Params | None = None) -> "RunSpec":
        """This run with every default filled: the level's factor, the mode's device, and the
        speed when the parameters' V converts to km/h and back exactly (else None, V kept)."""
        if params is None:
            params = self.load_params()
        speed = self.speed_kmh
        if speed is None and (params.vehicle.V * 3.6) / 3.6 == params.vehicle.V:
            speed = params.vehicle.V * 3.6
        device = self.device if self.device is not None else MODES[self.mode].device
        return dataclasses.replace(self, level=self.resolved_level(), device=device, speed_kmh=speed)

    def file_params(self, path: str | None = None) -> Params:
        """The parameters of ``path`` (default ``params``) as loaded, before the speed: on the
        vehicle and the damper set, or with ``model`` full the full vehicle's vertical plane
        (``vehicle_full.load_full_params``). ``params_sha256`` is their SHA-256."""
        path = self.params if path is None else path
        if self.model == "full":
            return load_full_params(path).params
        return load_params(path, damper=self.damper, vehicle=self.vehicle)

    def lateral_params(self) -> LateralParams | None:
        """The full vehicle's lateral parameters (``params`` over the shipped file); None for
        the vertical model."""
        return load_full_params(self.params).lateral if self.model == "full" else None

    def lateral_profile(self, params: Params) -> LateralProfile | None:
        """The track's lateral rail positions for the full model (docs/model.md §4.10: the same
        seed, level and CSV routes as :meth:`profile`); None for the vertical model, the
        periodic track and a CSV without lateral columns."""
        if self.model != "full":
            return None
        level = self.resolved_level()
        return lateral_profile_for_run(self.track, self.duration, params.vehicle, self.seed,
                                       level=1.0 if level is None else level,
                                       length_unit=self.length_unit)

    def load_params(self, path: str | None = None) -> Params:
        """The parameters of the run (``path``, default ``params``, on the vehicle and the damper
        set; then the speed)."""
        params = self.file_params(path)
        if path is None:
            _check_digest(params, self.params_sha256, self.params, "--params-sha256")
        elif path == self.controller_params:
            _check_digest(params, self.controller_params_sha256, path, "--controller-params-sha256")
        if self.speed_kmh is not None:
            params = params.replace("vehicle", V=self.speed_kmh / 3.6)
        return params

    def profile(self, params: Params) -> RailProfile:
        if self.track == "periodic":
            return track.periodic_profile(params.periodic_track)
        if self.track.lower().endswith(".csv"):
            # --level on a CSV scales its heights, as it scales a random track's amplitude.
            level = self.resolved_level()
            return track.csv_profile(Path(self.track), vehicle=params.vehicle,
                                     level=1.0 if level is None else level,
                                     length_unit=self.length_unit)
        return track.random_track_for_run(self.track, self.duration, params.vehicle, seed=self.seed,
                                          level=self.resolved_level())

    def scenario(self, params: Params | None = None) -> Scenario:
        """The engine-level Scenario (parameters loaded unless given)."""
        params = self.load_params() if params is None else params
        bounds.check_rate_and_size(params.vehicle.V, self.dt, self.duration,
                                   bounds.shortest_wavelength(self.track, params, self.length_unit),
                                   self.is_random)
        entry = MODES[self.mode]
        controller = None
        if entry.factory is not None or self.design_model != "rigid":
            design = params if self.controller_params is None else self.load_params(self.controller_params)
            if self.design_model == "flexible" and not design.flexible_car_body.modes:
                raise ValueError("--design-model flexible needs a flexible car body ([flexible_car_body] "
                                 "modes >= 1 in --params or --controller-params); this one is rigid")
        if entry.factory is not None:
            if design.flexible_car_body.modes and not (self.design_model == "flexible" and entry.model_based):
                # the rigid 9-DOF design model (docs/model.md §9), whatever the plant
                design = design.replace("flexible_car_body", modes=0)
            controller = make_controller(self.mode, design, wheelset_input=self.wheelset_input)
        sc = Scenario(params=params, profile=self.profile(params), duration=self.duration,
                      mode=entry.scenario_mode, controller=controller, dt=self.dt,
                      wheelset_input=self.wheelset_input, seed=self.seed,
                      sensor_noise=self.sensor_noise,
                      device=self.device if self.device is not None else entry.device,
                      name=self.mode, control_delay=self.control_delay,
                      **self._full_fields(params), **self._band_fields())
        bounds.check_scenario(sc)
        return sc

    def _band_fields(self) -> dict[str, Any]:
        """Scenario's device options of ``device_band`` (none without one: the Scenario is what
        it was)."""
        if self.device_band is None:
            return {}
        options = (("c_min", self.device_band[0]), ("c_max", self.device_band[1]))
        if len(self.device_band) > 2:  # the response time (s)
            options += (("tau", self.device_band[2]),)
        return {"device_options": options}

    def _full_fields(self, params: Params) -> dict[str, Any]:
        """Scenario's model fields (none for the vertical model: its Scenario is what it was)."""
        if self.model == "vertical":
            return {}
        return {"model": self.model, "lateral": self.lateral_params(),
                "lateral_profile": self.lateral_profile(params)}

    def command(self) -> list[str]:
        """The ``railmr run`` argv that replays this run exactly (every flag explicit; file
        paths absolute, so it replays from any folder; ``--params-sha256`` when known)."""
        level = self.resolved_level()
        trk = _absolute(self.track) if self.track.lower().endswith(".csv") else self.track
        cmd = ["railmr", "run", "--mode", self.mode, "--track", trk]
        if self.length_unit != "m":  # absent in the default unit: replay commands stay as they were
            cmd += ["--length-unit", self.length_unit]
        if level is not None:
            cmd += ["--level", repr(level)]
        if self.speed_kmh is not None:
            cmd += ["--speed-kmh", repr(self.speed_kmh)]
        cmd += ["--duration", repr(self.duration), "--seed", str(self.seed),
                "--engine", self.engine, "--dt", repr(self.dt), "--settle", repr(self.settle),
                "--wheelset-input", self.wheelset_input, "--sensor-noise", repr(self.sensor_noise)]
        if self.device is not None:
            cmd += ["--device", self.device]
        cmd += ["--damper", _absolute(self.damper) if is_damper_file(self.damper) else self.damper]
        if self.vehicle != DEFAULT_VEHICLE:  # absent for the paper vehicle: replays stay as they were
            cmd += ["--vehicle", _absolute(self.vehicle) if is_vehicle_file(self.vehicle) else self.vehicle]
        if self.params is not None:
            cmd += ["--params", _absolute(self.params)]
        if self.params_sha256 is not None:
            cmd += ["--params-sha256", self.params_sha256]
        if self.controller_params is not None:
            cmd += ["--controller-params", _absolute(self.controller_params)]
        if self.controller_params_sha256 is not None:
            cmd += ["--controller-params-sha256", self.controller_params_sha256]
        if self.control_delay:
            cmd += ["--control-delay", repr(self.control_delay)]
        if self.design_model != "rigid":  # absent by default: replay commands stay as they were
            cmd += ["--design-model", self.design_model]
        if self.model != "vertical":  # likewise
            cmd += ["--model", self.model]
        if self.device_band is not None:  # likewise
            cmd += ["--device-band", ",".join(repr(c) for c in self.device_band)]
        return cmd

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict; ``model`` only when it is not ``vertical`` and ``device_band``
        only when set (so a vertical run's manifests and summaries hold the keys they always
        had; ``RunSpec(**d)`` round-trips)."""
        d = dataclasses.asdict(self)
        if d["model"] == "vertical":
            del d["model"]
        if d["device_band"] is None:
            del d["device_band"]
        return d


def _absolute(path: str) -> str:
    """``path`` made absolute (the manifest's replay must not depend on the current folder)."""
    return str(Path(path).expanduser().resolve())


def _check_digest(params: Params, expected: str | None, path: str | None, flag: str) -> None:
    """Refuse parameters whose SHA-256 is not the one a replay command expects."""
    if expected is None or params.digest() == expected:
        return
    raise ParamsError(
        f"{path or 'the shipped parameters'}: the values have changed since the run was recorded "
        f"(SHA-256 {params.digest()[:12]}…, the replay expects {expected[:12]}…); restore the "
        f"file, or write the manifest's parameter values to a file and replay with it (without {flag})")
