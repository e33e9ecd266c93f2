"""``railmr sweep``: its flags and its command (wired by :mod:`railmr_mj.apps.cli`).

One job: turn the command line (a ``--spec`` file, then the flags) into a
:class:`~railmr_mj.apps.sweep_spec.SweepSpec`, run it (:func:`railmr_mj.apps.sweep_run.run_sweep`)
and report it, with the exit code: 0 if every run of the grid has a summary, 1 if some failed or
are missing, 128 + the signal if interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from railmr_mj import defaults
from railmr_mj.apps import signals
from railmr_mj.apps.export import add_export, export_folder
from railmr_mj.apps.run_args import add_damper, add_design_model, add_speeds, add_vehicle, warn_short_run
from railmr_mj.apps.study_folder import add_existing, existing_choice
from railmr_mj.apps.sweep_run import run_sweep
from railmr_mj.apps.sweep_spec import ENGINES, SPEC_KEYS, SweepSpec
from railmr_mj.model.analytic import WHEELSET_INPUTS
from railmr_mj.model.track_level import SPELLINGS
from railmr_mj.sim.scenario import MODELS

__all__ = ["add_arguments", "spec_from_args", "cmd_sweep"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``railmr sweep`` flags (all of them: do not add cli's common() flags as well)."""
    p.add_argument("--spec", metavar="FILE.toml", help=f"sweep file with keys {', '.join(SPEC_KEYS)}; "
                   "flags given on the command line override it")
    add_speeds(p)
    p.add_argument("--tracks", action="append", metavar="NAME[,NAME…]",
                   help="fra1…fra6 | erri-low | erri-high | periodic | FILE.csv (default fra6)")
    p.add_argument("--levels", action="append", metavar="X[,X…]",
                   help=f"random-track levels: {SPELLINGS} (default {defaults.LEVEL:g}, the spectrum's "
                        "own amplitude; paper = the level of railmr reproduce)")
    p.add_argument("--modes", action="append", metavar="MODE[,MODE…]",
                   help="passive | passive-off | passive-on | a controller name (default passive)")
    p.add_argument("--seeds", action="append", metavar="N[,N…|A-B]",
                   help=f"random seeds (default {defaults.seeds_text()})")
    p.add_argument("--duration", type=float, help=f"s of each run (default {defaults.DURATION:g})")
    p.add_argument("--engine", choices=ENGINES, help=f"default {defaults.ENGINE} (docs/defaults.md)")
    p.add_argument("--dt", type=float, help="engine step, s (default 5e-4)")
    p.add_argument("--settle", type=float, help="s discarded before the RMS (default 1)")
    p.add_argument("--sensor-noise", type=float, help="std of the acceleration sensor noise (default 0)")
    p.add_argument("--wheelset-input", choices=WHEELSET_INPUTS, help="default paper")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding parameters for every run")
    p.add_argument("--length-unit", choices=("m", "mm"), help="unit of the CSV tracks' columns (default m)")
    add_damper(p, default=None)
    add_vehicle(p, default=None)
    add_design_model(p, default=None)
    p.add_argument("--model", choices=MODELS, default=None,
                   help="vehicle model of every run: vertical (default, the paper's 9-DOF vehicle) or "
                        "full (with lateral dynamics, as railmr run --model full: analytic engine, its "
                        "own vehicle and the default damper set; the table gains a model column and "
                        "the lateral metrics' values). One model per sweep: sweep each into its own "
                        "--out (docs/lateral.md)")
    p.add_argument("--out", default="out", metavar="DIR", help="output directory (default out)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", dest="dask_scheduler",
                   help="'local' (a 2-worker LocalCluster) or a scheduler address (tcp://host:8786)")
    p.add_argument("--skip-failed", action="store_true", help="do not retry runs that have error.json")
    add_existing(p, "the table then lists the runs of every sweep made into the folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_export(p, "the results table as results.FMT: results.csv and results.parquet are always "
               "written, mat adds results.mat (railmr_mj.load_results reads the folder)")


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """The spec of a parsed ``railmr sweep`` command line (--spec file, then the flags)."""
    base = SweepSpec.from_toml(args.spec) if getattr(args, "spec", None) else None
    flags = {k: getattr(args, k, None) for k in SPEC_KEYS}
    return SweepSpec.from_flags(base, **flags)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``railmr sweep``: 0 if every run of the grid has a summary, 1 if some failed or are
    missing, 128 + the signal if interrupted (Ctrl-C 130, SIGTERM 143, SIGHUP 129: the pool is
    stopped, the runs in flight are lost, the finished ones kept)."""
    spec = spec_from_args(args)
    try:
        report = run_sweep(spec, args.out, workers=args.workers, dask_scheduler=args.dask_scheduler,
                           progress=not (args.no_progress or args.json),
                           retry_failed=not args.skip_failed, existing=existing_choice(args))
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: the pool is stopped by now
        kept = sum(1 for _ in Path(args.out).glob("runs/*/summary.json"))
        print(f"railmr: sweep interrupted ({signals.signal_name(exc)}); the pool is stopped, "
              f"{kept} finished runs are kept in {args.out}/runs and {args.out}/results.csv; "
              "run the same command again to resume", file=sys.stderr)
        return signals.exit_code(exc)
    warn_short_run(spec.duration, spec.settle)  # as railmr run does: after the runs
    exported = export_folder(args.out, args.export or [])
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(report)
        for path in exported:
            print(f"exported: {path}")
        for r in report.rows:
            if r["status"] == "failed":
                print(f"  failed {r['run_id']} ({r['mode']}, {r['track']}, level {r.get('level_label') or r['level']}, "
                      f"seed {r['seed']}): {r['error']}")
    return 0 if all(r["status"] == "ok" for r in report.rows) else 1
