"""A sweep's runs in batches: which cases are stepped together, and one batch, run.

One job: cut a sweep's pending cases into batches of at most ``batch_size`` runs that share a
vehicle, the analytic engine and a duration (:func:`batches`, in the sweep's process), and run
one batch in a worker (:func:`execute_cases`): every case that
:func:`railmr_mj.sim.engines.analytic_batch.run_batch` can step with others is stepped with
them, each outcome the same JSON-ready content :func:`railmr_mj.apps.sweep_case.execute_case`
gives for the case alone (``run_batch`` is bit for bit the single runs, ``tests/test_batch.py``;
``tests/test_sweep_batch.py`` checks the files).

Runs alone (through ``execute_case``): a case on another engine or model, a case whose scenario
cannot be built (its error.json is the single run's), one that
:func:`~railmr_mj.sim.engines.analytic_batch.batch_refusal` refuses, and the only case of its
group. A run that fails in a batch (it diverges) does not stop the others (``run_batch(...,
failed="none")``); it runs again alone, so that its error.json is the single run's.

The batch size bounds what an interruption loses: the outcomes of a batch reach the sweep's
process, which writes them, when the whole batch is done (:data:`BATCH_SIZE`).
"""

from __future__ import annotations

import shlex
import time
from typing import Any, NamedTuple, Sequence

from railmr_mj.apps.sweep_case import execute_case, prepare_case, summary_outcome
from railmr_mj.apps.sweep_spec import Case
from railmr_mj.sim.engines.analytic_batch import batch_mismatch, batch_refusal, run_batch
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Scenario

__all__ = ["BATCH_SIZE", "batches", "execute_cases"]

BATCH_SIZE = 12
"""Runs per batch by default. A batch gains its shared set-up and steps its fixed-voltage runs
side by side (docs/performance.md "batch"); its outcomes are written when it ends, so a killed
sweep loses at most the batches in flight (one per worker, 12 runs each: about 12 × 0.1–0.3 s of
10 s analytic runs)."""

# The Case fields a batch shares (the vehicle, engine, numerics and duration; the mode, track,
# level, seed and the controller's own settings may differ). The worker checks the scenarios
# again (batch_mismatch): two modes on one vehicle may still use different devices.
_SHARED_FIELDS = ("engine", "model", "duration", "dt", "params", "params_sha256", "speed_kmh",
                  "vehicle", "damper", "device_band", "wheelset_input", "length_unit", "settle")


def _group_key(case: Case) -> tuple | None:
    """The key of the cases ``case`` may batch with; None: it runs alone."""
    if case.engine != "analytic" or case.model != "vertical":
        return None
    return tuple(str(getattr(case, name)) for name in _SHARED_FIELDS)


def batches(pending: Sequence[Case], batch_size: int = BATCH_SIZE, workers: int = 1) -> list[list[Case]]:
    """``pending`` cut into lists of cases to run together, in the order of ``pending`` by group.

    Cases of one group (:func:`_group_key`) are split into ``ceil(n / batch_size)`` near-equal
    batches, and further (down to single runs) while there are fewer batches than ``workers``,
    so that no worker idles while another runs a long batch. A case that runs alone is a batch
    of one. ``batch_size`` 1 gives one case per batch (no batching).
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be ≥ 1, got {batch_size}")
    groups: dict[tuple, list[Case]] = {}
    alone: list[list[Case]] = []
    for c in pending:
        key = _group_key(c)
        if key is None or batch_size == 1:
            alone.append([c])
        else:
            groups.setdefault(key, []).append(c)
    counts = {k: -(-len(g) // batch_size) for k, g in groups.items()}
    while groups and sum(counts.values()) + len(alone) < workers:
        grow = [k for k in counts if counts[k] < len(groups[k])]
        if not grow:
            break
        k = max(grow, key=lambda k: len(groups[k]) / counts[k])
        counts[k] += 1
    out: list[list[Case]] = []
    for k, g in groups.items():
        # Mode-contiguous batches: the runs of one device then meet in one run_batch call.
        g = sorted(g, key=lambda c: c.mode)
        n, parts = len(g), counts[k]
        bounds = [round(i * n / parts) for i in range(parts + 1)]
        out += [g[a:b] for a, b in zip(bounds, bounds[1:])]
    return out + alone


class _Prepared(NamedTuple):
    """A case ready to batch: its scenario, the RunSpec and Params it was built from, and the
    wall time its preparation took (s)."""

    index: int
    case: Case
    spec: RunSpec
    params: Any
    scenario: Scenario
    wall: float


def execute_cases(case_dicts: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Run a batch of cases (in a worker); never raises for a failed run.

    Returns each case's outcome, in order, exactly what :func:`execute_case` returns for it
    alone but for the wall times: a batched run's ``wall_time_s`` is its own preparation and
    summary plus its share of the batch's stepping (the batch's time over its runs).
    """
    outcomes: list[dict[str, Any] | None] = [None] * len(case_dicts)
    ready: list[_Prepared] = []
    for i, d in enumerate(case_dicts):
        p = _prepare(i, d) if len(case_dicts) > 1 else None
        if p is None:
            outcomes[i] = execute_case(d)
        else:
            ready.append(p)
    for group in _scenario_groups(ready):
        if len(group) == 1:
            outcomes[group[0].index] = execute_case(case_dicts[group[0].index])
            continue
        start = time.perf_counter()
        results = run_batch([p.scenario for p in group], failed="none")
        share = (time.perf_counter() - start) / len(group)
        for p, res in zip(group, results):
            # A run that failed in the batch fails again alone, with the single run's error.json.
            outcomes[p.index] = (execute_case(case_dicts[p.index]) if res is None
                                 else _outcome(p, res, share))
    return outcomes  # type: ignore[return-value]


def _prepare(index: int, d: dict[str, Any]) -> _Prepared | None:
    """The case's scenario if it can batch; None when it runs alone (module docstring)."""
    start = time.perf_counter()
    case = Case.from_dict(d)
    if _group_key(case) is None:
        return None
    try:
        spec, params, sc = prepare_case(case)
    except Exception:  # run alone: its error.json is the one of the single run
        return None
    if batch_refusal(sc) is not None:
        return None
    return _Prepared(index, case, spec, params, sc, time.perf_counter() - start)


def _scenario_groups(ready: list[_Prepared]) -> list[list[_Prepared]]:
    """``ready`` split into the groups ``run_batch`` takes (scenarios that share its fields)."""
    groups: list[list[_Prepared]] = []
    for p in ready:
        for g in groups:
            if batch_mismatch(g[0].scenario, p.scenario) is None:
                g.append(p)
                break
        else:
            groups.append([p])
    return groups


def _outcome(p: _Prepared, res, share: float) -> dict[str, Any]:
    start = time.perf_counter()
    case = p.case
    base = {"run_id": case.run_id, "run": case.run_parameters(), "replay": shlex.join(case.command())}
    metrics = res.metrics(t_start=p.spec.t_start)
    wall = p.wall + share + (time.perf_counter() - start)
    return summary_outcome(case, base, res, p.params, metrics, p.spec.t_start, wall)
