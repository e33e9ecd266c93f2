"""What ``railmr compare`` runs: controllers × speeds × tracks × levels × seeds, as sweep cases.

The grid is a :class:`~railmr_mj.apps.sweep_spec.SweepSpec` (the same validation, ids and
resumable run folders as ``railmr sweep``). Two reference rows are always added: ``passive-on``
and ``passive-best``, the viscous csz that minimises the car-body Wb RMS at each speed, track
and level (:mod:`railmr_mj.analysis.passive_best`), found on the tuning seeds and run as mode
``passive`` with a parameter file that holds it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.registry import MODES
from railmr_mj.analysis.passive_best import PassiveBest, best_viscous_damper
from railmr_mj.apps import atomic_io
from railmr_mj.apps.compare_entry import has_design_suffix, parse_entry, split_entry
from railmr_mj.apps.study_folder import (
    StudyMismatch,
    differing_keys,
    jsonable_spec,
    mismatch_message,
    move_aside,
)
from railmr_mj.apps.sweep_spec import Case, SweepError, SweepSpec
from railmr_mj.model.params import load_params, params_to_toml, read_toml
from railmr_mj.model.track import SPECTRA
from railmr_mj.model.track_level import describe_level
from railmr_mj.model.vehicle_full import DEVICES_SECTION, LATERAL_SECTION, NONLINEAR_SECTION, load_full_params
from railmr_mj.sim.runspec import RunSpec

__all__ = ["PASSIVE_BEST", "REFERENCES", "TUNING_SEEDS", "CompareSpec", "CompareCase",
           "Condition", "compare_cases", "settle_study"]

PASSIVE_BEST = "passive-best"
REFERENCES = ("passive-on", PASSIVE_BEST)  # always run: every law is judged against them
TUNING_SEEDS = (101, 102)  # the laws' gains and passive-best are chosen on these (held out)
NOMINAL = "nominal"


@dataclass(frozen=True)
class Condition:
    """One operating point of the benchmark: speed (km/h or None), track, level."""

    speed_kmh: float | None
    track: str
    level: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def label(self) -> str:
        speed = "V of the parameters" if self.speed_kmh is None else f"{self.speed_kmh:g} km/h"
        return f"{speed}, {self.track} (level {self.level_label()})"

    def level_label(self) -> str:
        """The level in both forms (``1 (= paper×26.24)``)."""
        return describe_level(self.level, self.track if self.track in SPECTRA else None)


@dataclass(frozen=True)
class CompareCase:
    """One run of the benchmark: the controller row it belongs to, its perturbation, the case."""

    controller: str
    perturbation: str
    case: Case

    @property
    def condition(self) -> Condition:
        return Condition(self.case.speed_kmh, self.case.track, self.case.level)


@dataclass(frozen=True)
class CompareSpec:
    """The benchmark: ``controllers`` (registered modes and/or ``passive-best``) on ``grid``.

    ``grid.modes`` holds the registered controllers (with the references added); ``robustness``
    adds the perturbed runs of :mod:`railmr_mj.apps.compare_robustness`. A controller
    ``MODE@MODEL`` (:mod:`railmr_mj.apps.compare_entry`) is a model-based law designed on
    another model than the grid's ``design_model``: its own row, its cases those of the grid
    with that design model (:func:`nominal_cases`), its mode absent from ``grid.modes`` unless
    the plain mode is a row too.
    """

    controllers: tuple[str, ...]
    grid: SweepSpec
    robustness: bool = False

    @classmethod
    def from_flags(cls, controllers: str | list[str], robustness: bool = False, **grid: Any) -> "CompareSpec":
        names = []
        for item in [controllers] if isinstance(controllers, str) else controllers:
            names += [n.strip() for n in item.split(",") if n.strip()]
        if not names:
            raise SweepError("--controllers is empty: give at least one controller")
        valid = tuple(MODES) + (PASSIVE_BEST,)
        study_design = grid.get("design_model") or SweepSpec.design_model
        names = [parse_entry(n, valid, study_design) for n in names]
        names = list(dict.fromkeys(names + list(REFERENCES)))
        modes = [n for n in names if n != PASSIVE_BEST and not has_design_suffix(n)]
        spec = cls(tuple(names), SweepSpec.from_flags(modes=modes, **grid), robustness)
        if robustness and spec.grid.model == "full":  # its perturbed plants are the vertical model's
            raise SweepError("--robustness perturbs the vertical model only: run it without --model full")
        lateral = [m for m in spec.grid.modes if "vertical" not in MODES[m].models]
        if lateral and spec.grid.engine != "analytic":  # each run would fail the same way: say it once
            raise SweepError(f"{', '.join(lateral)}: the lateral laws run on the analytic engine only: "
                             "use --engine analytic")
        return spec

    def to_dict(self) -> dict[str, Any]:
        return {"controllers": list(self.controllers), "grid": self.grid.to_dict(),
                "robustness": self.robustness}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "CompareSpec":
        """The spec of a ``compare_spec.json`` (keys added since it was written: their defaults)."""
        return cls(tuple(d["controllers"]), SweepSpec(**d["grid"]), bool(d.get("robustness", False)))


# The grid's lists: a comparison extended by another (--extend) runs the union of each. Every
# other setting is one per study: the rankings average seeds of one duration, engine, damper, …
_UNITED = ("speeds", "tracks", "levels", "modes", "seeds")
_DEFAULT = jsonable_spec({"controllers": [], "grid": SweepSpec().to_dict(), "robustness": False})


def _filled(d: dict[str, Any]) -> dict[str, Any]:
    """A recorded spec with the keys added since it was written at their defaults."""
    return {**_DEFAULT, **d, "grid": {**_DEFAULT["grid"], **d.get("grid", {})}}


def _union(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    grid = dict(old["grid"])
    for key in _UNITED:
        grid[key] = list(dict.fromkeys([*map(_hashable, old["grid"][key]), *map(_hashable, new["grid"][key])]))
    return {"controllers": list(dict.fromkeys([*old["controllers"], *new["controllers"]])), "grid": grid,
            "robustness": old["robustness"]}


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def settle_study(spec: CompareSpec, out: Path, existing: str = "refuse") -> CompareSpec:
    """The spec to run into ``out``, which may hold an earlier study (:mod:`railmr_mj.apps.study_folder`).

    The same spec, or a fresh folder: ``spec``. Another comparison: refused (``existing``
    ``"refuse"``, naming the differing keys); with ``"extend"``, the union of both (each list
    of the grid and the controllers united; the other settings must agree, since a ranking
    averages the seeds of one setting), so the report covers every run of both; with
    ``"replace"``, the earlier study is moved into ``out/previous-<time>/``. A sweep's folder
    is another study, which only ``"replace"`` moves aside. Call it holding the folder's lock.
    """
    new = jsonable_spec(spec.to_dict())
    path = out / "compare_spec.json"
    try:
        old = _filled(json.loads(path.read_text(encoding="utf-8"))) if path.is_file() else None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, TypeError):
        old = None  # unreadable: a comparison interrupted before its spec was complete
    sweep = (out / "sweep.json").exists()
    if (old is None and not sweep) or (old == new and not sweep):
        return spec
    if existing == "replace":
        move_aside(out)
        return spec
    if sweep:
        raise StudyMismatch(f"{out} holds a sweep (sweep.json), not a comparison; nothing was run. "
                            f"Give --replace to move it aside into {out}/previous-<time>/, or another --out")
    if existing != "extend":
        raise StudyMismatch(mismatch_message(out, "comparison", differing_keys(old, new, _SHOWN),
                                             " (the report then covers the runs of both)"))
    fixed = differing_keys({**old, "controllers": None, "grid": {k: v for k, v in old["grid"].items()
                                                                 if k not in _UNITED}},
                           {**new, "controllers": None, "grid": {k: v for k, v in new["grid"].items()
                                                                 if k not in _UNITED}}, _SHOWN)
    if fixed:
        raise StudyMismatch(f"{out}: --extend adds speeds, tracks, levels, seeds or controllers to a "
                            f"comparison, and these settings differ ({'; '.join(fixed)}): its rankings "
                            f"average the seeds of one setting. Give --replace to move the earlier study "
                            f"aside into {out}/previous-<time>/, or another --out")
    return CompareSpec.from_dict(_union(old, new))


_SHOWN = {"speeds": "speed_kmh"}  # the spelling of the flag


def _condition_name(cond: Condition) -> str:
    return f"{cond.track}_{cond.level:.6g}_{'V' if cond.speed_kmh is None else f'{cond.speed_kmh:g}'}".replace("/", "_")


def passive_best_params(spec: CompareSpec, out: Path, log=print) -> dict[Condition, tuple[Path, PassiveBest]]:
    """The passive-best parameter file of each condition (searched once, then read back)."""
    g = spec.grid
    full = g.model == "full"
    # The full vehicle: its vertical plane (the search runs the 9-DOF model on it: the planes do
    # not couple on straight track), and the file keeps the --params file's lateral tables.
    base_params = g.file_params() if full else load_params(g.params, damper=g.damper, vehicle=g.vehicle)
    lateral_text = _lateral_tables(g.params) if full else ""
    folder = out / PASSIVE_BEST
    folder.mkdir(parents=True, exist_ok=True)
    found = {}
    # What the search depends on: a cached result is reused only when all of it is the same.
    key = {"params": base_params.digest(), "duration": g.duration, "dt": g.dt, "settle": g.settle,
           "wheelset_input": g.wheelset_input, "seeds": list(TUNING_SEEDS)}
    if g.length_unit != "m":  # absent in metres, so searches cached before it stay valid
        key["length_unit"] = g.length_unit
    if full:  # absent on the vertical model, so its cached searches stay valid
        key["lateral_tables"] = lateral_text
    for cond in dict.fromkeys(c.condition for c in nominal_cases(spec)):
        path, record = folder / f"{_condition_name(cond)}.toml", folder / f"{_condition_name(cond)}.json"
        params = base_params if cond.speed_kmh is None else base_params.replace("vehicle", V=cond.speed_kmh / 3.6)
        data = json.loads(record.read_text()) if record.is_file() and path.is_file() else {}
        if data.get("key") == key:
            best = PassiveBest(data["csz"], data["wb_rms"], tuple(data["seeds"]),
                               tuple(tuple(e) for e in data["evaluations"]), data["at_bound"])
        else:
            base = RunSpec(mode="passive", track=cond.track, level=cond.level, duration=g.duration,
                           dt=g.dt, settle=g.settle, wheelset_input=g.wheelset_input,
                           length_unit=_length_unit(g, cond.track))
            best = best_viscous_damper(base, params, TUNING_SEEDS)
            log(f"passive-best at {cond.label()}: csz = {best.csz:.4g} N·s/m "
                f"(Wb RMS {1e3 * best.wb_rms:.4g}e-3 m/s², seeds {list(TUNING_SEEDS)})")
            # The file holds the base parameters with that csz; the case applies its speed.
            atomic_io.write_text(path, params_to_toml(base_params.replace("vehicle", csz=best.csz),
                                 f"passive-best for {cond.label()}: csz = {best.csz!r} N·s/m")
                                 + lateral_text)
            atomic_io.write_text(record, json.dumps({**best.to_dict(), "key": key}, indent=2))
        found[cond] = (path, best)
    return found


_FULL_TABLES = (LATERAL_SECTION, DEVICES_SECTION, NONLINEAR_SECTION)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (str, list)):
        return json.dumps(value)  # a basic string or an array of numbers: valid TOML as written
    return repr(value)


def _lateral_tables(params: str | None) -> str:
    """The full vehicle's own tables of a ``--params`` file (``[lateral]``,
    ``[lateral_devices]``, ``[nonlinear]``) as TOML text; "" without a file or such tables."""
    data = {} if params is None else read_toml(Path(params))
    lines = []
    for section in _FULL_TABLES:
        if isinstance(data.get(section), dict):
            lines += ["", f"[{section}]"] + [f"{k} = {_toml_value(v)}" for k, v in data[section].items()]
    return "\n".join(lines) + ("\n" if lines else "")


def _length_unit(grid: SweepSpec, track_name: str) -> str:
    """The grid's length unit on a CSV track, metres (the default) on any other."""
    return grid.length_unit if track_name.lower().endswith(".csv") else "m"


def nominal_cases(spec: CompareSpec) -> list[CompareCase]:
    """The grid's cases of the registered controllers (no perturbation), then those of each
    ``MODE@MODEL`` row: the grid's cases of its mode, designed on its model (after the grid's,
    so that a study without such rows has the cases, order and ids it always had)."""
    cases = [CompareCase(c.mode, NOMINAL, c) for c in spec.grid.cases()]
    for entry in spec.controllers:
        mode, model = split_entry(entry)
        if model is not None:
            try:
                grid = dataclasses.replace(spec.grid, modes=(mode,), design_model=model).cases()
            except SweepError as exc:  # a flexible design on a rigid car body: name the row
                raise SweepError(f"controller {entry}: {exc}") from None
            cases += [CompareCase(entry, NOMINAL, c) for c in grid]
    return cases


def compare_cases(spec: CompareSpec, out: Path, log=print) -> tuple[list[CompareCase], dict]:
    """Every case of the benchmark, and the passive-best search results by condition."""
    cases = nominal_cases(spec)
    best = passive_best_params(spec, out, log)
    g = spec.grid
    digest = {cond: (load_full_params(path).params if g.model == "full"
                     else load_params(path, damper=g.damper, vehicle=g.vehicle)).digest()
              for cond, (path, _) in best.items()}
    for cond, (path, _) in best.items():
        for seed in g.seeds:
            case = Case(mode="passive", track=cond.track, level=cond.level, speed_kmh=cond.speed_kmh,
                        seed=seed, duration=g.duration, engine=g.engine, dt=g.dt, params=str(path),
                        settle=g.settle, wheelset_input=g.wheelset_input,
                        sensor_noise=g.sensor_noise, params_sha256=digest[cond], damper=g.damper,
                        length_unit=_length_unit(g, cond.track), vehicle=g.vehicle, model=g.model)
            cases.append(CompareCase(PASSIVE_BEST, NOMINAL, case))
    return cases, {cond: b for cond, (_, b) in best.items()}


def case_record(c: CompareCase) -> dict[str, Any]:
    return {"controller": c.controller, "perturbation": c.perturbation, "run_id": c.case.run_id,
            **dataclasses.asdict(c.condition), "seed": c.case.seed}
