"""``railmr compare``: which law, with which damper, on which track and speed, buys how much comfort.

Runs the benchmark of :mod:`railmr_mj.apps.compare_spec` on the sweep's machinery (process pool
or Dask, one folder per run, a rerun skips finished runs), then writes ``compare.json`` (every
case and the summary), ``compare.md`` (rankings and the verdict) and ``figures/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from controllers.lqg_design import DESIGN_MODELS
from controllers.registry import MODES
from railmr_mj import defaults
from railmr_mj.apps import atomic_io
from railmr_mj.apps.atomic_io import quiet_rerun
from railmr_mj.apps.compare_entry import SEPARATOR, entity_name, mode_of, model_based_laws
from railmr_mj.apps.compare_full import (
    DEFAULT_SPEEDS_KMH,
    full_json,
    full_markdown,
    full_summary,
    lateral_figure,
)
from railmr_mj.apps.compare_report import compare_markdown, write_figures
from railmr_mj.apps.compare_robustness import PERTURBATIONS, degradation, robust_laws, robustness_cases
from railmr_mj.apps.compare_spec import (
    NOMINAL,
    PASSIVE_BEST,
    CompareSpec,
    case_record,
    compare_cases,
    nominal_cases,
    settle_study,
)
from railmr_mj.apps.compare_stability import DIVERGED, is_diverged
from railmr_mj.apps.compare_summary import CompareSummary, is_law, summarize
from railmr_mj.apps.export import add_export, export_folder
from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.run_args import add_damper, add_design_model, add_speeds, add_vehicle, warn_short_run
from railmr_mj.apps.study_folder import EXISTING, add_existing, existing_choice
from railmr_mj.apps.sweep import SweepError, preflight, run_cases
from railmr_mj.apps.sweep_files import read_json, run_folder, table_row
from railmr_mj.apps.sweep_run import check_workers
from railmr_mj.jsonable import dumps
from railmr_mj.messages import unknown_name
from railmr_mj.model.track_level import SPELLINGS
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.scenario import MODELS
from railmr_mj.sim.simulate import simulate

__all__ = ["add_arguments", "cmd_compare", "run_compare", "compare_json"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controllers", required=True, action="append", metavar="A,B,…",
                   help=f"any of {', '.join(MODES)}, {PASSIVE_BEST} (railmr run --help describes "
                   f"them); passive-on and {PASSIVE_BEST} are always added. A model-based law "
                   f"({', '.join(model_based_laws())}) may carry its design model, "
                   f"LAW{SEPARATOR}{'|'.join(DESIGN_MODELS)}: its own row, the law designed on that "
                   "model (without it: --design-model's), so that one study asks which design is "
                   "better; on a flexible car body, e.g. --params examples/flexible_car_body.toml "
                   f"--controllers semiactive-comfort,semiactive-comfort{SEPARATOR}flexible "
                   "(docs/controllers.md)")
    add_speeds(p, default="the parameters' V; with --model full "
               + ", ".join(f"{v:g}" for v in DEFAULT_SPEEDS_KMH))
    p.add_argument("--tracks", action="append", metavar="NAME[,NAME…]", help="default fra6")
    p.add_argument("--levels", action="append", metavar="X[,X…]",
                   help=f"{SPELLINGS} (default {defaults.LEVEL:g}, the spectrum's own amplitude; "
                        "paper = the level of railmr reproduce)")
    p.add_argument("--seeds", action="append", metavar="N[,N…|A-B]",
                   help=f"default {defaults.seeds_text()}")
    p.add_argument("--duration", type=float, default=defaults.DURATION,
                   help=f"s of each run (default {defaults.DURATION:g})")
    p.add_argument("--engine", choices=ENGINES, default=defaults.ENGINE,
                   help=f"default {defaults.ENGINE} (docs/defaults.md)")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding parameters for every run")
    p.add_argument("--length-unit", choices=("m", "mm"), default="m",
                   help="unit of the CSV tracks' columns (default m)")
    add_damper(p)
    add_vehicle(p)
    add_design_model(p, note=f"; a --controllers entry LAW{SEPARATOR}MODEL names its own")
    p.add_argument("--model", choices=MODELS, default=None,
                   help="vehicle model of every run: vertical (default) or full (with lateral "
                        "dynamics, as railmr sweep --model full); full adds the lateral comfort, "
                        "N_MV and stability-margin tables, and a lateral mode puts MR dampers in "
                        "the lateral positions itself (docs/lateral.md, \"Comparing lateral laws\")")
    p.add_argument("--robustness", action="store_true",
                   help="rerun the best three laws and passive-on under perturbations")
    p.add_argument("--out", default="compare-out", metavar="DIR", help="output directory")
    p.add_argument("--rerun", metavar="DIR", help="write one Rerun comparison recording per operating "
                   "point (first seed): the best semiactive law (and its rows on other design models), "
                   "Passive On and the best passive damper")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", dest="dask_scheduler", help="'local' or a scheduler address")
    add_existing(p, "the same settings, more speeds, tracks, levels, seeds or controllers: the "
                 "report covers the union")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print compare.json's summary as JSON")
    add_export(p, "the results table as results.FMT (the best passive damper's rows have mode "
               f"passive-best, a law's on another design model LAW{SEPARATOR}MODEL): results.csv and "
               "results.parquet are always written, mat adds results.mat")


def spec_from_args(args: argparse.Namespace) -> CompareSpec:
    speeds = args.speed_kmh
    if speeds is None and args.model == "full":  # up to and beyond the passive critical speed
        speeds = list(DEFAULT_SPEEDS_KMH)
    return CompareSpec.from_flags(args.controllers, robustness=args.robustness, speed_kmh=speeds,
                                  tracks=args.tracks, levels=args.levels, seeds=args.seeds,
                                  duration=args.duration, engine=args.engine, params=args.params,
                                  damper=args.damper, length_unit=args.length_unit,
                                  vehicle=args.vehicle, design_model=args.design_model,
                                  model=args.model)


def compare_json(cases, summary: CompareSummary, best) -> dict:
    return {"cases": [case_record(c) for c in cases],
            "summary": {n: s.to_dict() for n, s in summary.controllers.items()},
            "rankings": [{"condition": r.condition, "controllers": [row.controller for row in r.rows]}
                         for r in summary.rankings],
            "passive_best": [{"condition": c, **b.to_dict()} for c, b in best.items()]}


def run_compare(spec: CompareSpec, out: str | Path, workers: int | None = None,
                dask_scheduler: str | None = None, progress: bool = True, log=print,
                existing: str = "refuse"):
    """Run (or resume) the benchmark into ``out``; returns (summary, sweep report).

    ``existing``: what to do when ``out`` holds a study of another spec, ``"refuse"`` (a
    one-line error naming the differing keys), ``"extend"`` or ``"replace"``
    (:func:`railmr_mj.apps.compare_spec.settle_study`). The folder is locked for the call.
    """
    if existing not in EXISTING:
        raise SweepError(unknown_name("existing", existing, EXISTING))
    nominal_cases(spec)  # a design model the car body cannot have fails before any file is written
    check_workers(workers, dask_scheduler)  # not after the best-passive search and its files
    with folder_lock(out):
        # Checked before the folder is touched: a comparison refused here (a step, a length,
        # a speed that aliases the track) neither moves an earlier study aside nor records its spec.
        preflight([c.case for c in nominal_cases(spec)])
        return _run_compare(settle_study(spec, Path(out), existing), Path(out), workers,
                            dask_scheduler, progress, log)


def _run_compare(spec: CompareSpec, out: Path, workers: int | None, dask_scheduler: str | None,
                 progress: bool, log):
    start = time.perf_counter()
    cases, best = compare_cases(spec, out, log)
    # Recorded once its search is done: a search that fails (a diverging run, exit 3) leaves
    # no spec behind to refuse the corrected command as "another comparison".
    atomic_io.write_text(out / "compare_spec.json", json.dumps(spec.to_dict(), indent=2) + "\n")
    # The best passive damper runs the registered mode "passive"; its table rows are labelled
    # passive-best, so that grouping by mode never mixes it with the paper's Passive. A row
    # MODE@MODEL's are labelled so too: never mixed with its law on the study's design model.
    labels = {c.case.run_id: c.controller for c in cases if c.controller != c.case.mode}
    full = spec.grid.model == "full"
    # A full-vehicle run that diverged is data (compare_full): kept, not run again on resume.
    kept = [c.case for c in cases if full and _diverged_before(out, c.case)]
    report = run_cases([c.case for c in cases if c.case not in kept], out, workers, dask_scheduler,
                       progress, table_cases=[c.case for c in cases], labels=labels)
    report.rows += [table_row(c, run_folder(out, c), out, labels.get(c.run_id)) for c in kept]
    summary = _summary(cases, report.rows, full)
    robust = None
    if spec.robustness:
        laws = robust_laws(summary)
        log(f"robustness: {', '.join(laws)} under {', '.join(p.name for p in PERTURBATIONS)}")
        cases += robustness_cases(spec, cases, laws, out)
        report = run_cases([c.case for c in cases], out, workers, dask_scheduler, progress, labels=labels)
        robust = degradation(cases, {r["run_id"]: r for r in report.rows})
        summary = dataclasses.replace(_summary(cases, report.rows, full), perturbed=robust)
    figures = write_figures(summary, out)
    lateral = full_summary(cases, report.rows) if full else None
    if lateral is not None:
        figures += [f for f in (lateral_figure(lateral, out),) if f is not None]
    wall = time.perf_counter() - start
    data = compare_json(cases, summary, best)
    if robust is not None:
        data["robustness"] = {"perturbations": {p.name: p.description for p in PERTURBATIONS},
                              "degradation_pct": robust}
    if lateral is not None:
        data["full"] = full_json(lateral)
    markdown = compare_markdown(spec, summary, best, wall, figures,
                                extra=[full_markdown(lateral)] if lateral is not None else [])
    write_reports(out, dumps(data, indent=2) + "\n", markdown)
    return summary, report


def _diverged_before(out: Path, case) -> bool:
    """Whether an earlier call left ``case`` diverged (its error.json): data, not a failure."""
    error = read_json(run_folder(out, case) / "error.json")
    return error is not None and error.get("error_type") == DIVERGED


def _diverged_count(rows) -> int:
    return sum(map(is_diverged, rows))


def _summary(cases, rows, full: bool) -> CompareSummary:
    """:func:`summarize`; on the full vehicle a diverged run is not missing (it finished, as data)."""
    summary = summarize(cases, rows)
    if not full:
        return summary
    by_id = {r["run_id"]: r for r in rows}
    missing = sum(1 for c in cases if by_id.get(c.case.run_id, {}).get("status") != "ok"
                  and not is_diverged(by_id.get(c.case.run_id, {})))
    return dataclasses.replace(summary, missing=missing)


def write_reports(out: Path, data_json: str, markdown: str) -> None:
    """compare.json, then compare.md, each atomic and verified (:mod:`railmr_mj.atomic_io`): an
    interruption or a full disk leaves the earlier report whole, never half of one."""
    atomic_io.write_text(out / "compare.json", data_json)
    atomic_io.write_text(out / "compare.md", markdown)


def record_comparisons(spec: CompareSpec, summary: CompareSummary, out: str | Path,
                       rerun_dir: str | Path) -> list[Path]:
    """One comparison recording per operating point, first seed: the runs are simulated again
    (the sweep keeps no time series) from their cases, bit for bit the benchmark's."""
    # Imported here: rerun's start-up only when recording.
    quiet_rerun()
    from railmr_mj.apps.recording import record_comparison

    cases, _ = compare_cases(spec, Path(out), log=lambda *a: None)
    seed, paths = spec.grid.seeds[0], []
    for r in summary.rankings:
        present = {row.controller for row in r.rows}  # a row whose runs all diverged has none
        chosen = [name for name in recorded_rows(r) if name in present]
        if "passive-on" not in chosen:
            continue
        picked = {c.controller: c.case for c in cases if c.perturbation == NOMINAL
                  and c.condition == r.condition and c.case.seed == seed and c.controller in chosen}
        results = {}
        for name in chosen:
            spec_run = picked[name].runspec()
            key = entity_name(name)  # a row MODE@MODEL: MODE.MODEL, a plain entity name
            results[key] = simulate(spec_run.scenario(), engine=spec_run.engine)
            results[key].spec = spec_run  # its level sets the 3D exaggeration (recording.py)
        params = picked["passive-on"].runspec().load_params()
        speed = "V" if r.condition.speed_kmh is None else f"{r.condition.speed_kmh:g}kmh"
        path = Path(rerun_dir) / f"{r.condition.track}_{speed}_seed{seed}.rrd"
        with atomic_io.replacing(path) as tmp:  # complete and read back, or absent
            record_comparison(results, params, tmp, t_start=spec_run.t_start)  # compare's --settle
        paths.append(path)
    return paths


def recorded_rows(ranking) -> list[str]:
    """The rows of an operating point's recording: the best semiactive law, that law on its
    other design models when the study has them as rows (``MODE@MODEL``), Passive On and the
    best passive damper."""
    laws = [row.controller for row in ranking.rows if is_law(row.controller)]
    best = laws[:1]
    twins = [law for law in laws[1:] if best and mode_of(law) == mode_of(best[0])]
    return best + twins + ["passive-on", PASSIVE_BEST]


def cmd_compare(args: argparse.Namespace) -> int:
    """0 when every run finished, 1 when some failed or are missing, 130 when interrupted."""
    spec = spec_from_args(args)
    quiet = args.json
    try:
        summary, report = run_compare(spec, args.out, args.workers, args.dask_scheduler,
                                      progress=not (args.no_progress or quiet),
                                      log=(lambda *a: None) if quiet else print,
                                      existing=existing_choice(args))
    except KeyboardInterrupt:
        print(f"railmr: compare interrupted; finished runs are kept in {args.out}/runs; run the "
              "same command again to resume", file=sys.stderr)
        return 130
    warn_short_run(spec.grid.duration, spec.grid.settle)  # as railmr run does: after the runs
    for path in export_folder(args.out, args.export or []):
        if not quiet:
            print(f"exported: {path}")
    if args.rerun:
        for path in record_comparisons(spec, summary, args.out, args.rerun):
            if not quiet:
                print(f"recording: {path}")
    if quiet:
        print(dumps({n: s.to_dict() for n, s in summary.controllers.items()}))
    else:
        print(f"compare: {report.total} runs, {report.skipped} already done (skipped), "
              f"{report.completed} completed, {report.failed} failed, {report.missing} not run; "
              f"{report.wall_time:.0f} s"
              + (f"; {_diverged_count(report.rows)} diverged (data: counted in compare.md, left out "
                 "of the means)" if spec.grid.model == "full" else ""))
        print(Path(args.out) / "compare.md")
        print((Path(args.out) / "compare.md").read_text().split("## Verdict\n", 1)[1].split("\n\n")[0])
    return 0 if summary.missing == 0 else 1
