"""The ``railmr run`` flags, in one place: the CLI's ``run`` and the sweep's replay parse them.

:func:`runspec_from_args` turns them into a :class:`~railmr_mj.sim.runspec.RunSpec`;
:func:`parse_run_command` reads a ``railmr run …`` argv (a manifest's replay command).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from controllers.lqg_design import DESIGN_MODELS
from controllers.registry import MODES
from railmr_mj import defaults
from railmr_mj.messages import choice_hint
from railmr_mj.model.analytic import WHEELSET_INPUTS
from railmr_mj.model.params import DAMPER_SETS, DEFAULT_DAMPER, DEFAULT_VEHICLE, VEHICLES
from railmr_mj.model.track import LENGTH_UNITS, MAX_CSV_AMPLITUDE, MAX_CSV_SLOPE
from railmr_mj.model.track_level import SPELLINGS, parse_level
from railmr_mj.sim.bounds import settle_warning
from railmr_mj.sim.devices import DEVICES
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.runspec import TRACK_CHOICES, RunSpec
from railmr_mj.sim.scenario import MODELS

__all__ = ["add_common", "add_damper", "add_vehicle", "add_run_arguments", "runspec_from_args", "parse_run_command",
           "level_value", "add_speeds", "add_old_spelling", "warn_short_run",
           "mode_help", "run_modes", "CommandError", "add_design_model"]


class CommandError(ValueError):
    """Not a valid ``railmr run`` command line (one-line message)."""


def mode_help() -> str:
    """``--mode`` help: every registered mode with its description."""
    return "; ".join(f"{n}: {e.description}" + (" [bound]" if e.reference else "")
                     for n, e in MODES.items())


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE", help="TOML file overriding any parameters")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--wheelset-input", choices=WHEELSET_INPUTS, default="paper",
                   help="wheelset input reading (docs/model.md §4.6; default paper)")
    add_damper(p)
    add_vehicle(p)


def add_vehicle(p: argparse.ArgumentParser, default: str | None = DEFAULT_VEHICLE) -> None:
    """``--vehicle NAME|FILE``: the named vehicle or a vehicle file (checked by the parameter
    loader, so an unknown name is the one-line error with the closest valid one)."""
    p.add_argument("--vehicle", default=default, metavar="NAME|FILE",
                   help=f"vehicle: {', '.join(VEHICLES)} or a TOML file of [vehicle], [geometry], "
                        f"[passenger] keys (default {default or DEFAULT_VEHICLE}; docs/vehicles.md); "
                        "--params overrides its keys")


def add_damper(p: argparse.ArgumentParser, default: str | None = DEFAULT_DAMPER) -> None:
    """``--damper NAME|FILE``: the named MR damper set or a damper file (checked by the
    parameter loader, so an unknown name is the one-line error listing the valid ones, and a
    missing or bad file one line naming it)."""
    p.add_argument("--damper", default=default, metavar="NAME|FILE",
                   help=f"MR damper parameter set: {', '.join(DAMPER_SETS)} (default "
                        f"{default or DEFAULT_DAMPER}; docs/model.md §3.7), or a damper file "
                        "FILE.toml of [mr_damper] (and [damper_model]) such as the damper.toml of "
                        "`railmr damper fit`; a [mr_damper] section in --params overrides its keys")


def add_old_spelling(p: argparse.ArgumentParser, old: str, dest: str, **kwargs) -> None:
    """Accept ``old``, a flag's former spelling, without showing it: hidden from ``--help``
    and the CLI reference (``help=SUPPRESS``), so a script or a replay command written with it
    still runs while the documented spelling stays the only one users see."""
    p.add_argument(old, dest=dest, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs)


def add_speeds(p: argparse.ArgumentParser, default: str = "the parameters' V") -> None:
    """``--speed-kmh KMH[,KMH…]`` of ``sweep`` and ``compare`` (``--speeds``: the old spelling)."""
    p.add_argument("--speed-kmh", action="append", dest="speed_kmh", metavar="KMH[,KMH…]",
                   help=f"running speeds, km/h (default: {default}, m/s in the parameter file)")
    add_old_spelling(p, "--speeds", "speed_kmh", action="append")


def warn_short_run(duration: float, settle: float) -> None:
    """``run``, ``sweep`` and ``compare``: the one-line warning of a run shorter than twice
    its settle time (:func:`railmr_mj.sim.bounds.settle_warning`, the API's SettleWarning
    text), on stderr; nothing for a long enough run."""
    note = settle_warning(duration, settle)
    if note:
        print(f"railmr: warning: {note}", file=sys.stderr)


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Every flag of ``railmr run``."""
    add_common(p)
    p.add_argument("--mode", default="passive", metavar="MODE[,MODE…]",
                   help=mode_help() + ". Several, comma-separated: each on the same track "
                        "(with --rerun, one comparison recording)")
    p.add_argument("--device", choices=tuple(DEVICES), default=None,
                   help="damper device (default: the mode's); " +
                        "; ".join(f"{n}: {e.description}" for n, e in DEVICES.items()))
    p.add_argument("--device-band", type=_band, default=None, metavar="C_OFF,C_ON[,TAU]",
                   help="with --device ideal-semiactive: hold its force inside C_OFF·|δ̇| … C_ON·|δ̇| "
                        "(N·s/m; a damper's 0 V floor and maximum-voltage ceiling; default 0 … ∞; "
                        "railmr damper map runs these); TAU: its response time (s, the coefficient "
                        "lags the command; default 0, instantaneous)")
    p.add_argument("--sensor-noise", type=float, default=0.0,
                   help="std of white noise on each measured acceleration (m/s², rad/s²)")
    p.add_argument("--control-delay", type=float, default=0.0, metavar="S",
                   help="s between a controller's output and the damper receiving it (default 0)")
    p.add_argument("--controller-params", metavar="FILE", default=None,
                   help="TOML the controller is designed with (default: the run's --params); "
                        "a plant that differs from its controller's model")
    add_design_model(p)
    p.add_argument("--model", choices=MODELS, default="vertical",
                   help="vehicle model: vertical (default, the paper's 9-DOF vehicle) or full (car "
                        "body, bogies and wheelsets with lateral and yaw motion on linear creep, "
                        "lateral track irregularities; both engines; laws designed on the 9-DOF "
                        "model of its vertical plane; the lateral-* modes act on devices in its "
                        "lateral positions, [lateral_devices] in --params; docs/model.md §11.7, "
                        "docs/lateral.md)")
    p.add_argument("--params-sha256", metavar="HEX", default=None,
                   help="refuse to run unless the parameters (--params loaded, before --speed-kmh) have "
                        "this SHA-256: replay commands carry it")
    p.add_argument("--controller-params-sha256", metavar="HEX", default=None,
                   help="the same for --controller-params")
    p.add_argument("--track", default="fra6", help=" | ".join(TRACK_CHOICES))
    p.add_argument("--level", default=None, metavar="X|paper|paper×K",
                   help=f"level of a random track: {SPELLINGS}. Default {defaults.LEVEL:g}, the "
                        "standard spectrum's own amplitude; paper = the spectrum's paper level (the "
                        "level of railmr reproduce, at which the paper vehicle's Passive vertical RMS "
                        "is 6.9e-3 m/s²). On a CSV track, a factor on its rail heights (default 1); "
                        "the periodic track has no level and ignores it")
    p.add_argument("--length-unit", choices=tuple(LENGTH_UNITS), default="m",
                   help="unit of all three columns of a CSV track (default m); heights above "
                        f"{MAX_CSV_AMPLITUDE:g} m or slopes above {100 * MAX_CSV_SLOPE:g} % are refused "
                        "as a likely unit mistake")
    p.add_argument("--speed-kmh", type=float, default=None, dest="speed_kmh", metavar="KMH",
                   help="running speed, km/h (default: the parameters' V, which is in m/s)")
    add_old_spelling(p, "--speed", "speed_kmh", type=float)  # older replay commands and scripts
    p.add_argument("--duration", type=float, default=defaults.DURATION,
                   help=f"s (default {defaults.DURATION:g}; docs/defaults.md)")
    p.add_argument("--seed", type=int, default=defaults.SEED,
                   help=f"default {defaults.SEED}: one run takes one seed (sweep and compare "
                        f"default to seeds {defaults.seeds_text()})")
    p.add_argument("--dt", type=float, default=defaults.DT, help="engine step, s")
    p.add_argument("--settle", type=float, default=defaults.SETTLE,
                   help="s discarded before the metrics (default 1; at most half the run: a run "
                        "shorter than twice it is warned about in one line)")
    p.add_argument("--engine", choices=tuple(ENGINES), default=defaults.ENGINE,
                   help=f"default {defaults.ENGINE}; " +
                        "; ".join(f"{n}: {e.description}" for n, e in ENGINES.items()))
    p.add_argument("--out", metavar="DIR", help="write timeseries.npz and summary.json here")
    p.add_argument("--rerun", metavar="FILE.rrd", help="write a Rerun recording of the run")
    p.add_argument("--rerun-exaggeration", type=float, default=None,
                   help="factor on the motions in the recording's 3D scene (default: 200 at the "
                        "paper level, divided by how much rougher the track is, at least 1)")
    p.add_argument("--rerun-fps", type=float, default=50.0,
                   help="rate of the recording's 3D scene, Hz (time series stay at full rate)")


def add_design_model(p: argparse.ArgumentParser, default: str | None = "rigid", note: str = "") -> None:
    """``--design-model rigid|flexible`` of ``run``, ``sweep`` and ``compare``: the vehicle model
    the model-based laws are designed on (``RunSpec.design_model``); ``note`` ends its help."""
    laws = ", ".join(n for n, e in MODES.items() if e.model_based)
    p.add_argument("--design-model", choices=DESIGN_MODELS, default=default, dest="design_model",
                   help=f"vehicle model of the model-based laws ({laws}): rigid (default, the 9-DOF) "
                        "or flexible (with the car body's bending modes; needs [flexible_car_body] "
                        "modes >= 1); the other modes have none (docs/controllers.md)" + note)


def _band(text: str) -> tuple[float, ...]:
    """``--device-band C_OFF,C_ON[,TAU]``: two numbers (N·s/m) and optionally the response time
    (s; RunSpec checks their order and range)."""
    parts = text.split(",")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        return tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes two numbers C_OFF,C_ON (N·s/m), optionally a third "
                                         f"TAU (s), got {text!r}") from None


def run_modes(text: str) -> list[str]:
    """The modes of ``--mode A[,B…]`` (ValueError for an empty or repeated one)."""
    modes = [m.strip() for m in text.split(",")]
    if "" in modes or len(set(modes)) != len(modes):
        raise ValueError(f"--mode takes distinct comma-separated modes, got {text!r}")
    return modes


def level_value(text: str | None) -> float | str | None:
    """``--level`` as RunSpec takes it: a number as a float (so a replayed ``--level 0.5`` is the
    RunSpec it came from), ``paper``/``paper×K`` in its canonical spelling; LevelError (one line,
    with the nearest spelling) for anything else."""
    if text is None:
        return None
    req = parse_level(text)
    return req.text if req.paper else req.value


def runspec_from_args(args: argparse.Namespace, mode: str | None = None) -> RunSpec:
    """The RunSpec of parsed ``railmr run`` flags (``mode``: one of several ``--mode`` values)."""
    return RunSpec(mode=args.mode if mode is None else mode, track=args.track, level=level_value(args.level),
                   speed_kmh=args.speed_kmh, seed=args.seed, duration=args.duration, engine=args.engine, dt=args.dt,
                   settle=args.settle, params=args.params, wheelset_input=args.wheelset_input,
                   sensor_noise=args.sensor_noise, device=args.device, damper=args.damper,
                   vehicle=args.vehicle,
                   controller_params=args.controller_params, control_delay=args.control_delay,
                   params_sha256=args.params_sha256,
                   controller_params_sha256=args.controller_params_sha256,
                   length_unit=args.length_unit, design_model=args.design_model,
                   model=args.model, device_band=args.device_band)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise CommandError(f"{message}{choice_hint(message)}")


_RUN_PARSER = _Parser(prog="railmr run", add_help=False)
add_run_arguments(_RUN_PARSER)


def parse_run_command(command: Sequence[str]) -> tuple[RunSpec, argparse.Namespace]:
    """Parse a ``railmr run …`` argv (``railmr`` and ``run`` may lead) into a RunSpec."""
    argv = list(command)
    if argv and Path(argv[0]).name == "railmr":
        argv = argv[1:]
    if not argv or argv[0] != "run":
        raise CommandError(f"replay takes a 'railmr run' command, got {' '.join(argv)!r}")
    args = _RUN_PARSER.parse_args(argv[1:])
    return runspec_from_args(args), args
