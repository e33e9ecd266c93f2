"""``railmr damper fit`` and ``railmr damper check``: a damper identified from test records, or
scored against them (docs/model.md §3.12; wired by :mod:`railmr_mj.apps.cli`); and the flags of
``railmr damper map``, the force range a semiactive suspension needs
(:mod:`railmr_mj.apps.damper_map_run`).

``fit`` writes, into ``--out DIR``: ``fit.json`` (the model, its parameters in SI, the NRMSE on
the training and the validation records, the peak error, the relative uncertainty of each fitted
parameter, what was held and why), ``damper.toml`` (a damper set: every command that takes
``--damper`` accepts it, e.g. ``railmr compare --damper DIR/damper.toml``; a Spencer fit is its
``[mr_damper]``, a library model's a ``[damper_model]`` beside the paper set's ``[mr_damper]``,
the controllers' design model, docs/model.md §3.8) and one figure per record
(``fit_<record>.png``). ``--model`` takes any model of
:data:`railmr_mj.analysis.damper_fit.FIT_MODELS`. Bad input raises ``ValueError``, which the CLI reports
in one line with exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from railmr_mj import defaults
from railmr_mj.analysis.damper_fit import (
    FIT_MODELS,
    MAX_RESIDUAL_RATIO,
    Damper,
    DamperFit,
    FitExplainsNothing,
    fit_damper,
    nrmse,
    simulate_record,
)
from railmr_mj.analysis.damper_map import parse_axis, parse_response_times
from railmr_mj.apps import atomic_io
from railmr_mj.apps.damper_map_run import run_map
from railmr_mj.apps.damper_map_spec import DEFAULT_LAW, MARKED_DAMPERS, MapSpec, realisable_laws
from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.run_args import add_speeds, add_vehicle, warn_short_run
from railmr_mj.apps.sweep_spec import SweepSpec
from railmr_mj.jsonable import dumps
from railmr_mj.model.damper_record import (
    LENGTH_UNITS,
    DamperDataError,
    DamperRecord,
    check_force,
    read_damper_csv,
)
from railmr_mj.model.mr_damper import POLY_ORDER
from railmr_mj.model.params import DAMPER_SETS, DEFAULT_DAMPER, DamperModelParams, load_params
from railmr_mj.model.track_level import SPELLINGS
from railmr_mj.sim.bounds import check_seed
from railmr_mj.sim.engines import ENGINES

__all__ = ["add_fit_arguments", "add_check_arguments", "add_map_arguments", "cmd_fit", "cmd_check", "cmd_map",
           "MODELS", "fit_report", "damper_toml", "map_spec_from_args", "C_OFF", "C_ON"]

# Default axes of the map (N·s/m, A:B:N), those of docs/damper_map.md: the paper damper's 0 V
# floor is near 28 kN·s/m at ride rates and the railway damper's ceiling near 314 kN·s/m
# (docs/model.md §3.7), so both fit.
C_OFF = "0:60000:7"
C_ON = "20000:340000:6"

MODELS = tuple(FIT_MODELS)  # identifiable models: Spencer's and the library's


def add_fit_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", nargs="+", metavar="DATA.csv", help="training records: columns t,x,F,v (or i), "
                   "optionally xdot (docs/model.md §3.12)")
    p.add_argument("--model", default="spencer", choices=MODELS,
                   help="damper model to identify (default spencer; docs/model.md §3.8–§3.13)")
    p.add_argument("--validate", nargs="+", default=[], metavar="TEST.csv",
                   help="records scored but not fitted (the validation NRMSE)")
    _common(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the global stage's random starts (default 0)")
    p.add_argument("--max-residual-ratio", type=float, default=MAX_RESIDUAL_RATIO, metavar="R",
                   help="refuse a fit (exit 2, nothing written) whose RMS residual is above R times the "
                        "training force's standard deviation, what a constant force leaves (default "
                        f"{MAX_RESIDUAL_RATIO:g}: it explains under 19 %% of the force's variance; 1: "
                        "refuse only a fit no better than a constant force)")
    p.add_argument("--out", metavar="DIR", required=True, help="write fit.json, damper.toml and the figures here")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def add_check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", nargs="+", metavar="DATA.csv", help="records to score the damper against")
    p.add_argument("--damper", default=DEFAULT_DAMPER,
                   help=f"a damper set ({', '.join(DAMPER_SETS)}) or a damper.toml that `fit` wrote")
    _common(p)


def add_map_arguments(p: argparse.ArgumentParser) -> None:
    """``railmr damper map``: compare's flags where they overlap, and the band axes."""
    add_speeds(p)
    p.add_argument("--tracks", action="append", metavar="NAME[,NAME…]", help="default fra6")
    p.add_argument("--levels", action="append", metavar="X[,X…]",
                   help=f"{SPELLINGS} (default {defaults.LEVEL:g}, the spectrum's own amplitude)")
    p.add_argument("--seeds", action="append", metavar="N[,N…|A-B]", help=f"default {defaults.seeds_text()}")
    p.add_argument("--duration", type=float, default=defaults.DURATION,
                   help=f"s of each run (default {defaults.DURATION:g})")
    p.add_argument("--c-off", default=C_OFF, metavar="A:B:N",
                   help=f"the band's floor c_Off (a damper at 0 V as a viscous coefficient): N values "
                        f"from A to B N·s/m (default {C_OFF})")
    p.add_argument("--c-on", default=C_ON, metavar="A:B:N",
                   help=f"the band's ceiling c_On (at the maximum voltage), N·s/m (default {C_ON}); "
                        "bands with c_Off > c_On are skipped")
    p.add_argument("--response-time", metavar="S[,S…]", default=None,
                   help="the device's response time τ (s): its damping coefficient follows the command "
                        "through a first-order lag dc/dt = (c_cmd − c)/τ; a map per τ (0 always "
                        "included). Default none: the instantaneous device")
    p.add_argument("--law", default=DEFAULT_LAW, choices=realisable_laws(), metavar="NAME",
                   help=f"the law whose desired force the band-limited ideal semiactive device applies "
                        f"(default {DEFAULT_LAW}: the comfort LQG, which compare ranks first with "
                        f"clipped-optimal, the same desired force); any of {', '.join(realisable_laws())}")
    p.add_argument("--damper", action="append", nargs="+", default=[], metavar="NAME|FILE",
                   help=f"damper sets or damper.toml files to mark at their c_Off, c_On (always "
                        f"{' and '.join(MARKED_DAMPERS)}; {', '.join(DAMPER_SETS)})")
    p.add_argument("--engine", choices=ENGINES, default=defaults.ENGINE,
                   help=f"default {defaults.ENGINE} (docs/defaults.md)")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding parameters for every run")
    add_vehicle(p)
    p.add_argument("--out", default="damper-map-out", metavar="DIR",
                   help="output directory: map.json, map.md, map.png, runs/ (default damper-map-out)")
    p.add_argument("--replace", action="store_true",
                   help="the --out folder holds another study: move it into DIR/previous-<time>/ "
                        "and start afresh (nothing is deleted)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", dest="dask_scheduler", help="'local' or a scheduler address")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print map.json as JSON")


def map_spec_from_args(args: argparse.Namespace) -> MapSpec:
    """The map of parsed ``railmr damper map`` flags (ValueError, one line, for a bad grid)."""
    grid = SweepSpec.from_flags(speed_kmh=args.speed_kmh, tracks=args.tracks, levels=args.levels,
                                seeds=args.seeds, duration=args.duration, engine=args.engine,
                                params=args.params, vehicle=args.vehicle)
    dampers = [d for group in args.damper for d in group]
    taus = () if args.response_time is None else parse_response_times(args.response_time, "--response-time")
    return MapSpec(grid, parse_axis(args.c_off, "--c-off"), parse_axis(args.c_on, "--c-on"), args.law,
                   MARKED_DAMPERS + tuple(dampers), taus)


def cmd_map(args: argparse.Namespace) -> int:
    """0 when every run finished, 1 when some failed or are missing, 130 when interrupted."""
    spec = map_spec_from_args(args)
    quiet = args.json
    try:
        result, report = run_map(spec, args.out, args.workers, args.dask_scheduler,
                                 progress=not (args.no_progress or quiet),
                                 log=(lambda *a: None) if quiet else print, replace=args.replace)
    except KeyboardInterrupt:
        print(f"railmr: damper map interrupted; finished runs are kept in {args.out}/runs; run the "
              "same command again to resume", file=sys.stderr)
        return 130
    warn_short_run(spec.grid.duration, spec.grid.settle)
    if quiet:
        print(dumps(result))
    else:
        print(f"damper map: {report.total} runs, {report.skipped} already done (skipped), "
              f"{report.completed} completed, {report.failed} failed, {report.missing} not run; "
              f"{report.wall_time:.0f} s")
        for m in result.conditions:
            best = m.best_band()
            text = "no band ran" if best is None else (
                f"best band c_Off {spec.c_off[best[0]]:g}, c_On {spec.c_on[best[1]]:g} N·s/m: {best[2]:+.1f} %")
            print(f"  {m.condition.label()}: {text}; unbounded {m.unbounded_gain_pct['car']:+.1f} %")
            for r in m.responses[1:]:
                rb = r.best_band()
                print(f"    response time {1e3 * r.tau:g} ms: " + ("no band ran" if rb is None else
                      f"best band c_Off {spec.c_off[rb[0]]:g}, c_On {spec.c_on[rb[1]]:g} N·s/m: {rb[2]:+.1f} %"))
        print(Path(args.out) / "map.md")
    return 0 if report.failed == 0 and report.missing == 0 else 1


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--length-unit", default="m", choices=tuple(LENGTH_UNITS),
                   help="unit of the x (and xdot) columns (default m)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def _records(paths: list[str], unit: str) -> list[DamperRecord]:
    records = [read_damper_csv(p, unit) for p in paths]
    for path, r in zip(paths, records):
        if not np.any(r.force):  # else NRMSE = rms(F_model − F)/rms(F) is inf, and a fit divides by 0
            raise DamperDataError(f"{path}: the force is zero at every sample; nothing to identify or "
                                  "score (the NRMSE is relative to the force's RMS)")
        check_force(r)  # nor a constant force, or one whose square underflows to 0
    return records


def cmd_fit(args: argparse.Namespace) -> int:
    check_seed(args.seed)  # a negative one was numpy's unnamed "expected non-negative integer"
    limit = args.max_residual_ratio
    if not 0 < limit <= 1:  # above 1 a fit worse than a constant force would count as one
        raise ValueError(f"--max-residual-ratio must be in (0, 1], got {limit!r}")
    out = Path(args.out)
    _check_folder(out)
    train, test = _records(args.data, args.length_unit), _records(args.validate, args.length_unit)
    progress = None if args.no_progress else (
        lambda line: print(f"railmr damper fit: {line}", file=sys.stderr, flush=True))
    try:
        fit = fit_damper(args.model, train, test, seed=args.seed, progress=progress, max_residual_ratio=limit)
    except FitExplainsNothing as exc:  # before --out is touched: no file is taken for a fit
        raise ValueError(f"{exc}; no fit.json or damper.toml written (--max-residual-ratio sets "
                         "the limit)") from None
    with folder_lock(out):
        doc = fit_report(fit, train, test)
        # The figures first, the result files last: a failure while drawing leaves no fit.json
        # or damper.toml that could be taken for a finished fit.
        _figures(fit.params, train + test, out)
        atomic_io.write_text(out / "fit.json", dumps(doc) + "\n")
        atomic_io.write_text(out / "damper.toml", damper_toml(fit.params, doc))
    print(dumps(doc) if args.json else _summary(fit, out))
    return 0


def _check_folder(out: Path) -> None:
    """``--out`` can be a folder: checked before a fit of minutes, not when its files are due."""
    existing = next(p for p in (out.absolute(), *out.absolute().parents) if p.exists())
    if not existing.is_dir():
        raise ValueError(f"--out {out}: {existing} is a file, not a folder")


def cmd_check(args: argparse.Namespace) -> int:
    damper = _damper(args.damper)  # a bad --damper is named before anything of the records
    records = _records(args.data, args.length_unit)
    scores = {r.name: nrmse(damper, [r]) for r in records}
    total = nrmse(damper, records)
    if args.json:
        print(dumps({"damper": args.damper, "nrmse": total, "records": scores}))
    else:
        print(f"damper {args.damper} against {len(records)} record(s): NRMSE {total:.4f}")
        for name, value in scores.items():
            print(f"  {name}: {value:.4f}")
    return 0


def _damper(name: str) -> Damper:
    """The damper of set or damper file ``name`` (``--damper`` of every command): its library
    model if it has one, else its Spencer ``[mr_damper]``."""
    params = load_params(damper=name)
    return params.mr_damper if params.damper_model is None else params.damper_model


def fit_report(fit: DamperFit, train: list[DamperRecord], test: list[DamperRecord]) -> dict[str, Any]:
    """fit.json's document (SI units; NRMSE = rms(F_model − F)/rms(F))."""
    library = isinstance(fit.params, DamperModelParams)
    model = fit.params.model if library else "spencer"
    notes = FIT_MODELS[model].held
    return {
        "model": model,
        "params": dict(fit.params.values) if library else dataclasses.asdict(fit.params),
        "nrmse": {"train": fit.nrmse_train, "validate": fit.nrmse_validate if test else None},
        "peak_error_N": fit.peak_error,
        "uncertainty": fit.uncertainty,
        "held": {k: notes[k] if k in notes else _why_held(k) for k in (*notes, *fit.held)},
        "converged": fit.converged,
        "starts": fit.starts,
        "seconds": fit.seconds,
        "records": {"train": [r.name for r in train], "validate": [r.name for r in test]},
    }


def _why_held(name: str) -> str:
    if name == "eta":
        return "no command change inside a record: the voltage filter's rate is not seen"
    if name in POLY_ORDER:  # damper_fit holds u² terms below three levels, u³ terms below four
        power, needed = ("u²", 3) if name.endswith("c") else ("u³", 4)
        return f"fewer than {needed} command levels: the law's {power} term is not seen"
    return "one command level only: the voltage slopes are not seen"


def damper_toml(p: Damper, doc: dict[str, Any]) -> str:
    """A damper set file (``--damper FILE``): ``[mr_damper]`` in SI for a Spencer fit; for a
    library model its ``[damper_model]`` and the paper set's ``[mr_damper]`` (the Spencer model
    the model-based controllers are designed with, as in the shipped library sets), with where
    it came from in comments."""
    # An unconverged fit is marked where a user of --damper FILE reads, not only in fit.json.
    lines = ["# NOT CONVERGED: the fit's last refinement stopped at its iteration limit; check its "
             "NRMSE in fit.json before using this damper."] if not doc["converged"] else []
    lines += ["# A damper identified by `railmr damper fit` (docs/model.md §3.12, §3.13). SI units.",
             f"# Training records: {', '.join(doc['records']['train'])}; NRMSE {doc['nrmse']['train']:.4g}"
             + (f", validation {doc['nrmse']['validate']:.4g}" if doc["nrmse"]["validate"] is not None else ""),
             "# Use it with --damper FILE (it replaces the damper set).", ""]
    if isinstance(p, DamperModelParams):
        lines += ["[damper_model]", f'model = "{p.model}"', f'drive = "{p.drive}"']
        lines += [f"{k} = {float(v)!r}" for k, v in p.values]
        lines += ["", f"# The Spencer damper of the `{DEFAULT_DAMPER}` set: the model-based controllers' "
                  "design model (docs/model.md §3.8), not fitted.", "[mr_damper]"]
        lines += [f"{k} = {float(v)!r}" for k, v in dataclasses.asdict(load_params(damper=DEFAULT_DAMPER).mr_damper).items()]
        return "\n".join(lines) + "\n"
    lines += ["[mr_damper]"] + [f"{k} = {float(v)!r}" for k, v in dataclasses.asdict(p).items()]
    return "\n".join(lines) + "\n"


def _summary(fit: DamperFit, out: Path) -> str:
    val = "" if math.isnan(fit.nrmse_validate) else f", validation {fit.nrmse_validate:.4f}"
    held = f"; held: {', '.join(fit.held)}" if fit.held else ""
    conv = "" if fit.converged else " (the last refinement stopped at its iteration limit)"
    return (f"railmr damper fit: NRMSE {fit.nrmse_train:.4f}{val}, peak error {fit.peak_error:.4g} N, "
            f"{fit.seconds:.0f} s{conv}{held}\n  wrote {out / 'fit.json'}, {out / 'damper.toml'} and the figures")


def _figures(params: Damper, records: list[DamperRecord], out: Path) -> None:
    from railmr_mj.apps.damper_fit_figures import record_figure  # matplotlib only when writing

    for r in records:
        record_figure(r, simulate_record(params, r), out / f"fit_{Path(r.name).stem}.png")
