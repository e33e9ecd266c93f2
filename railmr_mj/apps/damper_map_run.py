"""``railmr damper map``, run: the cases on the sweep's machinery, then the three files.

Runs the cases of :mod:`railmr_mj.apps.damper_map_spec` with
:func:`railmr_mj.apps.sweep.run_cases` (process pool or Dask, one folder per run under
``DIR/runs/``, a rerun skips finished runs and the cached passive-best searches), then writes
``map.json`` (:class:`~railmr_mj.apps.damper_map.DamperMap`), ``map.png`` and ``map.md``
(:mod:`railmr_mj.apps.damper_map_report`), each atomic and verified. One study per folder:
another map's settings, a sweep or a comparison in ``DIR`` are refused in one line (exit 2)
unless ``replace`` moves them aside.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from railmr_mj.apps import atomic_io
from railmr_mj.apps.compare_spec import PASSIVE_BEST
from railmr_mj.apps.damper_map import DamperMap, summarize_map
from railmr_mj.apps.damper_map_report import map_markdown, write_figure
from railmr_mj.apps.damper_map_spec import (
    KIND_BAND,
    KIND_PASSIVE_BEST,
    KIND_UNBOUNDED,
    MapCase,
    MapSpec,
    map_cases,
)
from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.apps.study_folder import StudyMismatch, differing_keys, jsonable_spec, move_aside
from railmr_mj.apps.sweep import SweepReport, run_cases
from railmr_mj.apps.sweep_run import check_workers
from railmr_mj.jsonable import dumps

__all__ = ["run_map", "settle_map", "SPEC_FILE"]

SPEC_FILE = "map_spec.json"


def settle_map(spec: MapSpec, out: Path, replace: bool = False) -> None:
    """One study per folder: the same map resumes; another map, a sweep or a comparison is
    refused (StudyMismatch naming what differs) unless ``replace`` moves it aside."""
    path = out / SPEC_FILE
    try:
        old = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        old = None  # unreadable: a map interrupted before its spec was whole
    other = next((f for f in ("sweep.json", "compare_spec.json") if (out / f).exists()), None)
    new = jsonable_spec(spec.to_dict())
    if other is None and (old is None or old == new):
        return
    if replace:
        move_aside(out)
        return
    what = f"a {'sweep' if other == 'sweep.json' else 'comparison'} ({other})" if other else \
        f"another map ({'; '.join(differing_keys(old, new))})"
    raise StudyMismatch(f"{out} holds {what}; nothing was run. Give --replace to move it aside "
                        f"into {out}/previous-<time>/, or another --out")


def run_map(spec: MapSpec, out: str | Path, workers: int | None = None, dask_scheduler: str | None = None,
            progress: bool = True, log=print, replace: bool = False) -> tuple[DamperMap, SweepReport]:
    """Run (or resume) the map into ``out``; write map.json, map.md and map.png. The folder is
    locked for the call."""
    out = Path(out)
    check_workers(workers, dask_scheduler)  # not after the passive-best searches and their files
    with folder_lock(out):
        settle_map(spec, out, replace)
        start = time.perf_counter()
        cases, best = map_cases(spec, out, log)
        # Recorded once its cases are built (a bad --params, a search that diverges): a refused
        # map leaves no spec to refuse the corrected command as "another map".
        atomic_io.write_text(out / SPEC_FILE, json.dumps(spec.to_dict(), indent=2) + "\n")
        labels = {c.case.run_id: _label(c, spec.law) for c in cases if c.kind in (KIND_PASSIVE_BEST, KIND_BAND, KIND_UNBOUNDED)}
        report = run_cases([c.case for c in cases], out, workers, dask_scheduler, progress, labels=labels)
        runs = {"total": report.total, "skipped": report.skipped, "completed": report.completed,
                "failed": report.failed, "missing": report.missing}
        result = summarize_map(spec, cases, report.rows, {k: b.csz for k, b in best.items()}, runs)
        text = dumps(result, indent=2) + "\n"
        same = (out / "map.png").is_file() and _read(out / "map.json") == text
        atomic_io.write_text(out / "map.json", text)
        # A resumed map with nothing new keeps its figure (the same numbers draw the same one).
        figure = "map.png" if same else write_figure(result, out / "map.png")
        atomic_io.write_text(out / "map.md", map_markdown(result, figure, time.perf_counter() - start))
    return result, report


def _label(c: MapCase, law: str) -> str:
    """The results table's mode column of a map case: which reference or band it is."""
    if c.kind == KIND_PASSIVE_BEST:
        return PASSIVE_BEST
    if c.kind == KIND_UNBOUNDED:
        return f"{law} ideal-semiactive"
    if c.response_time:
        return f"{law} band {c.band[0]:g}-{c.band[1]:g} tau {1e3 * c.response_time:g} ms"
    return f"{law} band {c.band[0]:g}-{c.band[1]:g}"


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
