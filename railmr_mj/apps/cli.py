"""The ``railmr`` command line. Bad input → one-line message on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from railmr_mj.model.params import Params, ParamsError, load_params

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


class UsageError(ValueError):
    """Bad command-line input (reported in one line, exit 2)."""


def _params(args: argparse.Namespace) -> Params:
    params = load_params(args.params)
    speed = getattr(args, "speed", None)
    if speed is not None:
        if not speed > 0:
            raise UsageError(f"--speed must be > 0 km/h, got {speed}")
        params = params.replace("vehicle", V=speed / 3.6)
    return params


def _choice(value: str, valid: tuple[str, ...], flag: str) -> str:
    if value not in valid:
        raise UsageError(f"unknown {flag} {value!r}; valid: {', '.join(valid)}")
    return value


# --- matrices / modes ---------------------------------------------------------------------

def cmd_matrices(args: argparse.Namespace) -> int:
    from railmr_mj.model.analytic import build_matrices

    mat = build_matrices(_params(args), args.config, args.wheelset_input)
    names = ("M", "C", "K", "Fu", "Fw")
    if args.json:
        print(json.dumps({n: getattr(mat, n).tolist() for n in names}))
        return 0
    with np.printoptions(precision=4, linewidth=200, suppress=False):
        for n in names:
            print(f"{n} ({args.config}, SI):\n{getattr(mat, n)}\n")
    return 0


def _print_modes(result: dict, title: str) -> None:
    print(title)
    print(f"{'mode':>4}  {'f (Hz)':>8}  {'zeta':>6}  dominant motion")
    for i, m in enumerate(result["modes"], 1):
        over = " (overdamped)" if m.get("kind") == "overdamped" else ""
        print(f"{i:>4}  {m['frequency_hz']:8.3f}  {m['damping_ratio']:6.3f}  {m['dominant']}{over}")


def cmd_modes(args: argparse.Namespace) -> int:
    params = _params(args)
    if args.engine == "mujoco":
        from railmr_mj.sim.mujoco.linearize import mujoco_modes

        result = mujoco_modes(params, args.config, args.wheelset_input)
    else:
        from railmr_mj.model.analytic import build_matrices, modes, state_space

        mat = build_matrices(params, args.config, args.wheelset_input)
        result = modes(state_space(mat), mat)
    if args.json:
        print(json.dumps(result))
    else:
        _print_modes(result, f"Modes of the {args.config} vehicle ({args.engine} engine):")
    return 0


# --- run --------------------------------------------------------------------------------

def _profile(args: argparse.Namespace, params: Params):
    from railmr_mj.model import track

    name = args.track
    if name == "periodic":
        return track.periodic_profile(params.periodic_track)
    if name.lower().endswith(".csv"):
        return track.csv_profile(Path(name), vehicle=params.vehicle)
    _choice(name, tuple(track.SPECTRA) + ("periodic", "FILE.csv"), "--track")
    if args.level is None:
        from railmr_mj.analysis.calibration import paper_level

        args.level = paper_level(name)
    if not (np.isfinite(args.level) and args.level >= 0):
        raise UsageError(f"--level must be a finite number >= 0, got {args.level}")
    return track.random_track_for_run(name, args.duration, params.vehicle, seed=args.seed, level=args.level)


def scenario_from_args(args: argparse.Namespace):
    """The Scenario a ``railmr run`` command line describes (also used to replay sweep runs).

    Returns (Scenario, Params, RailProfile).
    """
    from controllers.registry import CONTROLLERS, make_controller
    from railmr_mj.sim.scenario import MODES, Scenario

    modes = tuple(m for m in MODES if m != "controlled") + tuple(CONTROLLERS)
    _choice(args.mode, modes, "--mode")
    params = _params(args)
    if not args.duration > 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    profile = _profile(args, params)
    controller, mode = None, args.mode
    if args.mode in CONTROLLERS:
        controller = make_controller(args.mode, params, wheelset_input=args.wheelset_input)
        mode = "controlled"
    sc = Scenario(params=params, profile=profile, duration=args.duration, mode=mode,
                  controller=controller, dt=args.dt, wheelset_input=args.wheelset_input,
                  seed=args.seed, sensor_noise=args.sensor_noise)
    return sc, params, profile


def cmd_run(args: argparse.Namespace) -> int:
    from railmr_mj.sim.scenario import simulate

    sc, params, profile = scenario_from_args(args)
    res = simulate(sc, engine=args.engine, progress=args.duration >= 5 and not args.json)
    summary = res.rms(t_start=min(args.settle, 0.5 * args.duration))
    report = {"mode": args.mode, "track": args.track, "engine": args.engine, "duration_s": args.duration,
              "speed_m_s": params.vehicle.V, "seed": args.seed, "level": args.level,
              "rms": summary, "wall_time_s": res.wall_time}
    if args.rerun or args.out:
        from railmr_mj.apps.manifest import manifest

        run = {"mode": args.mode, "track": args.track, "level": args.level, "speed_kmh": args.speed,
               "duration": args.duration, "settle": args.settle, "wheelset_input": args.wheelset_input,
               "sensor_noise": args.sensor_noise, "profile": profile.description}
        report["manifest"] = manifest(run, args.engine, params, args.seed, sc.n_steps, args.dt, None,
                                      res.wall_time)
    if args.rerun:
        from railmr_mj.apps.recording import record

        record(res, params, args.rerun, exaggeration=args.rerun_exaggeration, fps=args.rerun_fps,
               manifest=report["manifest"])
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "timeseries.npz", t=res.t, q=res.q, qd=res.qd, qdd=res.qdd,
                            passenger=res.passenger, deflection=res.deflection,
                            deflection_rate=res.deflection_rate, force=res.force,
                            force_desired=res.force_desired, voltage_command=res.voltage_command,
                            voltage=res.voltage, rails=res.rails)
        (out / "summary.json").write_text(json.dumps(report, indent=2))
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "manifest"}))
        return 0
    units = {"vertical": "m/s²", "pitch": "rad/s²", "roll": "rad/s²", "damper_force": "N",
             "damper_deflection": "m"}
    print(f"{args.mode} on {profile.description}, {args.duration:g} s at {params.vehicle.V:.2f} m/s "
          f"({args.engine} engine, {res.wall_time:.2f} s wall); RMS from t = {min(args.settle, 0.5 * args.duration):g} s:")
    for key, value in summary.items():
        print(f"  {key:<18} {value:11.4e} {units.get(key, 'm/s²')}")
    return 0


# --- reproduce --------------------------------------------------------------------------

def cmd_reproduce(args: argparse.Namespace) -> int:
    from railmr_mj.reproduction.reproduce import reproduce

    result = reproduce(Path(args.out), engine=args.engine, quick=args.quick, params=_params(args))
    if args.json:
        print(json.dumps({k: result[k] for k in ("rms", "paper", "spread")}))
        return 0
    paper = [c for c in result["claims"] if c.get("kind") != "model property"]
    model = [c for c in result["claims"] if c.get("kind") == "model property"]
    passed = sum(1 for c in paper if c.get("passed") is True)
    failed = sum(1 for c in paper if c.get("passed") is False)
    print(f"reproduction written to {args.out} ({result['wall_time_s']:.0f} s wall, {args.engine} engine): "
          f"table3.json, table3.md, report.md, figures/, manifest.json")
    print(f"paper's claims: {passed} hold, {failed} do not (see {args.out}/report.md); "
          f"model properties checked: {sum(1 for c in model if c.get('passed') is True)}/{len(model)} hold")
    return 0


# --- damper demo ------------------------------------------------------------------------

def cmd_damper_demo(args: argparse.Namespace) -> int:
    from railmr_mj.reproduction.damper_demo import figure4_demo

    demo = figure4_demo(_params(args))
    errors = demo["rms_error"]
    if args.json:
        print(json.dumps({"rms_error": errors}))
    else:
        print("Figure 4 demonstration: RMS error of the damper force against f_d = 3600 sin(40t) N")
        for key, value in errors.items():
            print(f"  {key:<12} {value:8.1f} N")
    return 0


# --- validate ---------------------------------------------------------------------------

def cmd_validate(args: argparse.Namespace) -> int:
    from railmr_mj.analysis.validate import format_report, validate

    if not args.duration > 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    level = args.level
    result = validate(_params(args), duration=args.duration, level=level, seed=args.seed,
                      wheelset_input=args.wheelset_input)
    print(json.dumps(result) if args.json else format_report(result))
    return 0 if result["passed"] else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="railmr", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--params", metavar="FILE", help="TOML file overriding any parameters")
        p.add_argument("--json", action="store_true", help="machine-readable output")
        p.add_argument("--wheelset-input", choices=("paper", "rigid"), default="paper",
                       help="wheelset input reading (SPEC §4; default paper)")

    p = sub.add_parser("matrices", help="print M, C, K, Fu, Fw")
    common(p)
    p.add_argument("--config", choices=("passive", "mr"), default="passive")
    p.set_defaults(func=cmd_matrices)

    p = sub.add_parser("modes", help="natural frequencies, damping ratios and mode names")
    common(p)
    p.add_argument("--config", choices=("passive", "mr"), default="passive")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("run", help="simulate one run and print its RMS summary")
    common(p)
    p.add_argument("--mode", default="passive",
                   help="passive | passive-off | passive-on | semiactive | semiactive-kf | "
                        "semiactive-comfort")
    p.add_argument("--sensor-noise", type=float, default=0.0,
                   help="std of white noise on each measured acceleration (m/s², rad/s²)")
    p.add_argument("--track", default="fra6", help="fra1…fra6 | erri-low | erri-high | periodic | FILE.csv")
    p.add_argument("--level", type=float, default=None,
                   help="amplitude factor of a random track (default: the paper level of the "
                        "spectrum, at which the paper vehicle's Passive vertical RMS is 6.9e-3 m/s²)")
    p.add_argument("--speed", type=float, default=None, help="km/h (default: the parameters' V)")
    p.add_argument("--duration", type=float, default=10.0, help="s")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--dt", type=float, default=5e-4, help="engine step, s")
    p.add_argument("--settle", type=float, default=1.0, help="s discarded before the RMS")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--out", metavar="DIR", help="write timeseries.npz and summary.json here")
    p.add_argument("--rerun", metavar="FILE.rrd", help="write a Rerun recording of the run")
    p.add_argument("--rerun-exaggeration", type=float, default=200.0,
                   help="factor on the motions in the recording's 3D scene (default 200)")
    p.add_argument("--rerun-fps", type=float, default=50.0,
                   help="rate of the recording's 3D scene, Hz (time series stay at full rate)")
    p.set_defaults(func=cmd_run)

    from railmr_mj.apps import sweep as _sweep

    p = sub.add_parser("sweep", help="grid of runs on a local process pool or Dask (resumable)")
    _sweep.add_arguments(p)
    p.set_defaults(func=_sweep.cmd_sweep)

    p = sub.add_parser("validate", help="cross-check the MuJoCo engine against the analytic one")
    common(p)
    p.add_argument("--duration", type=float, default=20.0, help="s of each time-domain run")
    p.add_argument("--level", type=float, default=None,
                   help="amplitude factor of the random track (default: the paper level of fra6)")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("reproduce", help="the paper's Table 3 and Figures 4-10, with a report")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding any parameters")
    p.add_argument("--json", action="store_true", help="print table3.json's content")
    p.add_argument("--out", metavar="DIR", default="out/reproduction")
    p.add_argument("--engine", choices=("mujoco", "analytic"), default="mujoco")
    p.add_argument("--quick", action="store_true", help="fewer seeds, shorter runs (< 2 min)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("damper-demo", help="Figure 4: damper controller tracking a desired force")
    p.add_argument("--params", metavar="FILE")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_damper_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from railmr_mj.model.track import TrackError
    from railmr_mj.sim.scenario import SimulationDiverged

    try:
        return args.func(args)
    except (ParamsError, TrackError, UsageError, ValueError) as exc:
        print(f"railmr: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SimulationDiverged as exc:
        print(f"railmr: error: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except OSError as exc:  # unwritable --out, unreachable Dask scheduler, …
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"railmr: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
