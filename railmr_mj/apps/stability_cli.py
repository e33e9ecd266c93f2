"""``railmr stability``: the linear critical speed of a lateral model (wired by :mod:`railmr_mj.apps.cli`).

One job: pick a model from :data:`MODELS` (a registry: the full vehicle is one more
registration), run :func:`railmr_mj.analysis.stability.critical_speed` over the ``--speeds``
grid (km/h on the command line, m/s inside), print or write the result. Bad input raises
``ValueError`` (or ``ParamsError``), which the CLI reports in one line with exit code 2.

``--nonlinear`` adds the nonlinear critical speed and the bifurcation diagram
(:func:`railmr_mj.analysis.bifurcation.nonlinear_critical_speed`) of the model's nonlinear form,
registered in :data:`NONLINEAR_MODELS` under the same name (``@register_nonlinear("full")``
for the full vehicle: params path → NonlinearLateralModel).

A model is one registration: a function of the ``--params`` path (None: the shipped
parameters) returning V (m/s) → SecondOrderSystem, as ``full`` below is registered; and, for
``--engine mujoco``, optionally a second such function whose systems are MuJoCo's
linearisation of the same model (docs/model.md §10.6, §11.6).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from railmr_mj.analysis.bifurcation import BifurcationResult, BifurcationSettings, nonlinear_critical_speed
from railmr_mj.analysis.stability import Model, StabilityResult, critical_speed
from railmr_mj.apps import atomic_io
from railmr_mj.apps.folder_lock import folder_lock
from railmr_mj.jsonable import dumps
from railmr_mj.messages import short, unknown_name
from railmr_mj.model import textbook_lateral as tl
from railmr_mj.model.lateral_time import NonlinearLateralModel
from railmr_mj.model.vehicle_full import full_vehicle_system
from railmr_mj.model.vehicle_full import load_full_params as full_vehicle_params
from railmr_mj.model.vehicle_full_nonlinear import load_full_nonlinear
from railmr_mj.sim.mujoco import lateral_textbook as lt
from railmr_mj.sim.mujoco.lateral_full import full_model

__all__ = ["StabilityModel", "MODELS", "register_model", "parse_speeds", "add_arguments",
           "cmd_stability", "report", "DEFAULT_MODEL", "DEFAULT_SPEEDS", "NONLINEAR_MODELS",
           "register_nonlinear", "nonlinear_report", "NONLINEAR_SETTINGS", "ENGINES",
           "DEFAULT_ENGINE"]

KMH = 3.6  # (km/h)/(m/s)
DEFAULT_MODEL = "bogie"
DEFAULT_SPEEDS = "50:600:5"  # km/h, START:STOP:STEP
MAX_SPEEDS = 10_000  # grid points: a longer grid is a typo, not a study
# The speeds a scan may take (km/h): below 1 km/h the creep damping (∝ 1/V) overflows the
# linear model (1e-300 km/h gave NaN damping ratios); 2000 km/h is over three times the
# wheel-on-rail record (574.8 km/h), beyond any vehicle these models describe.
MIN_SPEED_KMH, MAX_SPEED_KMH = 1.0, 2000.0
TOLERANCE_KMH = 0.05  # the bisection's final bracket (km/h)
NONLINEAR_TOLERANCE_KMH = 0.5  # the nonlinear critical speed's final bracket (km/h)
# Run lengths of --nonlinear: the defaults of analysis.bifurcation (about 3-7 s of computing
# for the bogie on 50:600:5 on a loaded 2-core machine; docs/model.md §10.7).
NONLINEAR_SETTINGS = BifurcationSettings()
UNBOUNDED_MM = 1000.0  # a wheelset amplitude beyond this is no limit cycle a track allows
ENGINES = ("analytic", "mujoco")  # who computes the linear system at each speed
DEFAULT_ENGINE = "analytic"


@dataclass(frozen=True)
class StabilityModel:
    """A registered model of ``railmr stability --model``.

    Attributes
    ----------
    name : str
        The ``--model`` value.
    description : str
        One line for the help and the printout.
    build : Callable[[Path | None], Model]
        ``--params`` file (or None: the shipped parameters) → a function of V (m/s) returning
        the SecondOrderSystem.
    mujoco : Callable[[Path | None], Model] or None
        The same for ``--engine mujoco``: V → MuJoCo's linearisation of the model. None: the
        model has no MuJoCo form.
    """

    name: str
    description: str
    build: Callable[[Path | None], Model]
    mujoco: Callable[[Path | None], Model] | None = None


MODELS: dict[str, StabilityModel] = {}


def register_model(name: str, description: str,
                   mujoco: Callable[[Path | None], Model] | None = None) -> Callable:
    """Decorator: ``build`` (params path → Model) becomes ``--model name``; ``mujoco`` (the
    same signature) its ``--engine mujoco`` form."""
    def decorate(build: Callable[[Path | None], Model]) -> Callable[[Path | None], Model]:
        if name in MODELS:
            raise ValueError(f"stability model {name!r} is already registered")
        MODELS[name] = StabilityModel(name, description, build, mujoco)
        return build
    return decorate


def _mujoco_wheelset(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lt.wheelset_model(p.contact, p.wheelset).system


def _mujoco_restrained_wheelset(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lt.wheelset_model(p.contact, p.wheelset, p.restraint).system


def _mujoco_bogie(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lt.bogie_model(p.contact, p.bogie, p.bogie_restraint).system


def _mujoco_full_vehicle(path: Path | None) -> Model:
    return full_model(full_vehicle_params(path)).system


@register_model("wheelset", "a free wheelset on the track, creep forces only (Klingel)",
                mujoco=_mujoco_wheelset)
def _free_wheelset(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lambda v: tl.free_wheelset(v, p.contact, p.wheelset)


@register_model("restrained-wheelset", "a wheelset sprung laterally and in yaw to a fixed frame",
                mujoco=_mujoco_restrained_wheelset)
def _restrained_wheelset(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lambda v: tl.restrained_wheelset(v, p.contact, p.wheelset, p.restraint)


@register_model("bogie", "a rigid two-axle bogie sprung to a fixed frame (Wickens)",
                mujoco=_mujoco_bogie)
def _rigid_bogie(path: Path | None) -> Model:
    p = tl.load_textbook(path)
    return lambda v: tl.rigid_bogie(v, p.contact, p.bogie, p.bogie_restraint)


@register_model("full", "the full vehicle: car body, two bogies, four wheelsets (docs/model.md §11)",
                mujoco=_mujoco_full_vehicle)
def _full_vehicle(path: Path | None) -> Model:
    p = full_vehicle_params(path)
    return lambda v: full_vehicle_system(p, v)


NONLINEAR_MODELS: dict[str, Callable[[Path | None], NonlinearLateralModel]] = {}


def register_nonlinear(name: str) -> Callable:
    """Decorator: ``build`` (params path → NonlinearLateralModel) is ``--model name``'s form
    for ``--nonlinear`` (the linear registration of the same name stays as it is)."""
    def decorate(build: Callable[[Path | None], NonlinearLateralModel]) -> Callable:
        if name in NONLINEAR_MODELS:
            raise ValueError(f"nonlinear stability model {name!r} is already registered")
        NONLINEAR_MODELS[name] = build
        return build
    return decorate


@register_nonlinear("wheelset")
def _free_wheelset_nonlinear(path: Path | None) -> NonlinearLateralModel:
    p = tl.load_textbook(path)
    return tl.free_wheelset_nonlinear(p.contact, p.wheelset, p.nonlinear)


@register_nonlinear("restrained-wheelset")
def _restrained_wheelset_nonlinear(path: Path | None) -> NonlinearLateralModel:
    p = tl.load_textbook(path)
    return tl.restrained_wheelset_nonlinear(p.contact, p.wheelset, p.restraint, p.nonlinear)


@register_nonlinear("bogie")
def _rigid_bogie_nonlinear(path: Path | None) -> NonlinearLateralModel:
    p = tl.load_textbook(path)
    return tl.rigid_bogie_nonlinear(p.contact, p.bogie, p.bogie_restraint, p.nonlinear)


register_nonlinear("full")(load_full_nonlinear)


# --- command line ---------------------------------------------------------------------------

def parse_speeds(text: str) -> np.ndarray:
    """``START:STOP:STEP`` (km/h) → the grid in m/s, STOP included when on the grid.

    Raises
    ------
    ValueError
        Not three numbers, START ≤ 0, STOP ≤ START, STEP ≤ 0, more than MAX_SPEEDS points.
    """
    form = f"--speeds must be START:STOP:STEP in km/h (e.g. {DEFAULT_SPEEDS}), got {short(text)}"
    parts = str(text).split(":")
    if len(parts) != 3:
        raise ValueError(form)
    try:
        start, stop, step = (float(x) for x in parts)
    except ValueError:
        raise ValueError(form) from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise ValueError(form)
    if start <= 0:
        raise ValueError(f"--speeds: the first speed must be > 0 km/h, got {start:g}")
    if stop <= start:
        raise ValueError(f"--speeds: the range {start:g} to {stop:g} km/h is empty or reversed")
    if step <= 0:
        raise ValueError(f"--speeds: the step must be > 0 km/h, got {step:g}")
    if start < MIN_SPEED_KMH or stop > MAX_SPEED_KMH:
        raise ValueError(f"--speeds: speeds from {MIN_SPEED_KMH:g} to at most {MAX_SPEED_KMH:g} "
                         f"km/h, got {start:g} to {stop:g} km/h")
    count = math.floor((stop - start) / step * (1 + 1e-12)) + 1
    if count > MAX_SPEEDS:
        raise ValueError(f"--speeds: {count} speeds; at most {MAX_SPEEDS} (use a larger step)")
    if count < 2:
        raise ValueError(f"--speeds: the step {step:g} km/h leaves one speed between "
                         f"{start:g} and {stop:g} km/h")
    return (start + step * np.arange(count)) / KMH


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``railmr stability`` flags."""
    p.add_argument("--model", default=DEFAULT_MODEL, choices=tuple(MODELS),
                   help=f"the model (default {DEFAULT_MODEL}): "
                        + "; ".join(f"{m.name}: {m.description}"
                                    + ("" if m.build else " (not available yet)")
                                    for m in MODELS.values()))
    p.add_argument("--speeds", "--speed-kmh", default=DEFAULT_SPEEDS, metavar="START:STOP:STEP",
                   help=f"speed grid in km/h (default {DEFAULT_SPEEDS}); the critical speed is "
                        f"bracketed on it, then bisected to {TOLERANCE_KMH:g} km/h")
    p.add_argument("--engine", default=DEFAULT_ENGINE, choices=ENGINES,
                   help=f"who linearises the model at each speed (default {DEFAULT_ENGINE}): "
                        "analytic: the assembled matrices; mujoco: the MuJoCo model, its "
                        "matrices by differences of its own forces (docs/model.md §10.6)")
    p.add_argument("--params", metavar="FILE",
                   help="TOML file overriding keys of railmr_mj/model/data/lateral_textbook.toml "
                        "(the textbook models)")
    p.add_argument("--nonlinear", action="store_true",
                   help="also the nonlinear critical speed (creep saturation and flange contact, "
                        "[nonlinear] of the parameter file): a hunting limit cycle at the top "
                        f"speed followed down until it dies, to {NONLINEAR_TOLERANCE_KMH:g} km/h, "
                        "and the bifurcation diagram (a few seconds)")
    p.add_argument("--json", action="store_true", help="print the result as JSON (stability.json's content)")
    p.add_argument("--out", metavar="DIR",
                   help="write stability.json, root_locus.png and damping_ratio.png there "
                        "(and bifurcation.png with --nonlinear)")


def _model(name: str) -> StabilityModel:
    if name not in MODELS:
        raise ValueError(unknown_name("stability model", name, MODELS))
    return MODELS[name]


def report(name: str, result: StabilityResult) -> dict[str, Any]:
    """The JSON document of a result (speeds in km/h, frequencies in Hz)."""
    h, locus = result.hunting, result.locus
    critical = result.status == "critical"
    lam = locus.eigenvalues
    return {
        "model": name,
        "status": result.status,
        "critical_speed_kmh": result.critical_speed * KMH if critical else None,
        "stable_to_kmh": result.stable_to * KMH,
        "tolerance_kmh": result.tolerance * KMH,
        "hunting_frequency_hz": h.frequency if critical else None,
        "dominant": list(h.dominant),
        "least_damped": {
            "speed_kmh": h.speed * KMH, "frequency_hz": h.frequency,
            "eigenvalue": [h.eigenvalue.real, h.eigenvalue.imag],
            "damping_ratio": float(-h.eigenvalue.real / abs(h.eigenvalue)),
            "mode_shape": [{"dof": d, "label": lab, "magnitude": float(abs(s)),
                            "phase_deg": float(np.degrees(np.angle(s))), "energy_share": float(e)}
                           for d, lab, s, e in zip(h.dofs, h.labels, h.shape, h.energy_share)]},
        "speeds": locus.speeds * KMH,  # km/h, as every speed of this document
        "damping_ratio": locus.damping_ratio,
        "eigenvalues_real": lam.real,
        "eigenvalues_imag": lam.imag,
    }


def nonlinear_report(result: BifurcationResult) -> dict[str, Any]:
    """The ``--nonlinear`` keys of the JSON document (speeds in km/h, amplitudes in mm)."""
    critical = result.status == "critical"
    return {
        "nonlinear_status": result.status,
        "nonlinear_critical_speed_kmh": result.nonlinear_critical_speed * KMH if critical else None,
        "nonlinear_tolerance_kmh": result.tolerance * KMH,
        "hunting_to_kmh": None if math.isnan(result.hunting_to) else result.hunting_to * KMH,
        "bifurcation": {"speeds_kmh": result.speeds * KMH,
                        "amplitudes_mm": result.branch * 1e3,
                        "alive": [bool(a) for a in result.alive]},
    }


def _nonlinear_summary(doc: dict[str, Any]) -> list[str]:
    bif = doc["bifurcation"]
    if doc["nonlinear_status"] == "no-hunting":
        return [f"nonlinear: no hunting limit cycle at {bif['speeds_kmh'][-1]:g} km/h "
                "(the motion decays there)"]
    living = [(v, a) for v, a, alive in zip(bif["speeds_kmh"], bif["amplitudes_mm"], bif["alive"])
              if alive]
    low, high = living[0], living[-1]
    if max(a for _, a in living) > UNBOUNDED_MM:
        branch = (f"amplitudes beyond {UNBOUNDED_MM / 1000:g} m: nothing bounds the motion "
                  "(no flange; without saturation the model is linear)")
    else:
        branch = (f"limit-cycle amplitude {low[1]:.2f} mm at {low[0]:.1f} km/h, "
                  f"{high[1]:.2f} mm at {high[0]:.1f} km/h")
    if doc["nonlinear_status"] == "hunting":
        return [f"nonlinear: the hunting limit cycle lives down to {low[0]:g} km/h ({branch})"]
    return [f"nonlinear critical speed: {doc['nonlinear_critical_speed_kmh']:.1f} km/h (the "
            f"limit cycle followed down from {high[0]:g} km/h dies; bracket "
            f"{doc['nonlinear_tolerance_kmh']:.2g} km/h)", branch]


def _summary(entry: StabilityModel, doc: dict[str, Any]) -> str:
    speeds = doc["speeds"]
    lines = [f"railmr stability: {entry.name} ({speeds[0]:g}-{speeds[-1]:g} km/h, "
             f"{len(speeds)} speeds): {entry.description}"]
    ld = doc["least_damped"]
    dominant = ", ".join(f"{m['label']} ({100 * m['energy_share']:.0f} %)"
                         for m in sorted(ld["mode_shape"], key=lambda m: -m["energy_share"])
                         if m["label"] in doc["dominant"])
    if doc["status"] == "critical":
        lines += [f"linear critical speed: {doc['critical_speed_kmh']:.1f} km/h "
                  f"(least damping ratio crosses zero; bisected to {doc['tolerance_kmh']:.2g} km/h)",
                  f"hunting frequency: {doc['hunting_frequency_hz']:.3f} Hz",
                  f"dominant motion: {dominant}"]
    elif doc["status"] == "stable":
        lines += [f"stable to {speeds[-1]:g} km/h (least damping ratio {ld['damping_ratio']:.4f} "
                  f"there, {ld['frequency_hz']:.3f} Hz: {dominant})"]
    else:
        lines += [f"unstable at every speed from {speeds[0]:g} km/h (least damping ratio "
                  f"{ld['damping_ratio']:.4f} there, {ld['frequency_hz']:.3f} Hz: {dominant})"]
    if "nonlinear_status" in doc:
        lines += _nonlinear_summary(doc)
    return "\n".join(lines)


def _builder(entry: StabilityModel, engine: str) -> Callable[[Path | None], Model]:
    if engine not in ENGINES:
        raise ValueError(unknown_name("engine", engine, ENGINES))
    if engine == "analytic":
        return entry.build
    if entry.mujoco is None:
        raise ValueError(f"stability model {entry.name!r} has no MuJoCo form (--engine analytic)")
    return entry.mujoco


def cmd_stability(args: argparse.Namespace) -> int:
    entry = _model(args.model)
    nonlinear = getattr(args, "nonlinear", False)
    if nonlinear and entry.name not in NONLINEAR_MODELS:
        raise ValueError(f"--nonlinear is not available for --model {entry.name}: it has no "
                         f"nonlinear form yet (use {', '.join(NONLINEAR_MODELS)})")
    speeds = parse_speeds(args.speeds)
    engine = getattr(args, "engine", DEFAULT_ENGINE)
    if nonlinear and engine != DEFAULT_ENGINE:
        raise ValueError(f"--nonlinear runs on the analytic engine only, not --engine {engine}")
    params = Path(args.params) if args.params else None
    model = _builder(entry, engine)(params)
    # The file's [nonlinear] values are checked even when this scan does not use them: an
    # impossible clearance or friction is refused wherever the file is given, not accepted.
    nonlinear_model = NONLINEAR_MODELS[entry.name](params) if entry.name in NONLINEAR_MODELS else None
    result = critical_speed(model, speeds, tolerance=TOLERANCE_KMH / KMH)
    doc = report(entry.name, result)
    bifurcation = None
    if nonlinear:
        bifurcation = nonlinear_critical_speed(nonlinear_model, speeds,
                                               NONLINEAR_TOLERANCE_KMH / KMH, NONLINEAR_SETTINGS)
        doc.update(nonlinear_report(bifurcation))
    if args.out:
        _write(Path(args.out), entry, result, doc, bifurcation)
    print(dumps(doc) if args.json else _summary(entry, doc))
    return 0


def _write(out: Path, entry: StabilityModel, result: StabilityResult, doc: dict[str, Any],
           bifurcation: BifurcationResult | None = None) -> None:
    # matplotlib only when figures are asked for (the CLI starts without it), as cmd_reproduce.
    from railmr_mj.apps.stability_figures import bifurcation_png, damping_ratio_png, root_locus_png

    with folder_lock(out):
        speeds = doc["speeds"]  # a short title: the description is the printout's
        title = f"model {entry.name}, {speeds[0]:g}–{speeds[-1]:g} km/h"
        atomic_io.write_bytes(out / "root_locus.png", root_locus_png(result, title))
        atomic_io.write_bytes(out / "damping_ratio.png", damping_ratio_png(result, title))
        if bifurcation is not None:
            atomic_io.write_bytes(out / "bifurcation.png", bifurcation_png(bifurcation, result, title))
        atomic_io.write_text(out / "stability.json", dumps(doc, indent=2))
