"""Cross-validation of the two engines on the full vehicle (``railmr validate --model full``).

The full vehicle's counterpart of :mod:`railmr_mj.analysis.validate` (docs/lateral.md, "The
MuJoCo full run and its validation"). At each speed, below the linear critical speed:

  * eigenvalues of MuJoCo's linearisation (``lateral_full.full_model``: its own creep forces and
    yaw-damper states, differenced) against the analytic state matrix: relative ≤ 1e-6
    (issue 23's tolerance; measured ~1e-9, the creep's position differences);
  * the same track (vertical and lateral irregularities, the wheelsets' delays) and the same
    modes on both engines (RunSpec's scenario, so the same dampers, controller and inputs):
    NRMSE ≤ 1e-2 of the car-body vertical and lateral accelerations for the modes without a
    controller (issue 23's tolerance), and the relative RMS difference ≤ 5e-3 of every signal
    of :data:`SIGNALS` (validate's RMS tolerance) for every mode. A controlled mode switches its
    dampers on estimates of the motion, so tiny differences move its switching instants: its
    RMS values are checked, its time histories not (as in ``validate``).

Why these hold and what limits them: both engines hold the damper forces over a step and take
the lateral rails linear inside it; what remains is MuJoCo's exact geometry (finite rotations,
tendons of finite length) against the linear model, a relative difference proportional to the
motion's amplitude (measured: 3.2e-2 NRMSE of the car-body lateral acceleration at level 1 of
fra5 and 160 km/h, 3.2e-3 at level 0.1). The default track is therefore the vertical
validation's: fra6 at its paper level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.registry import CONTROLLERS
from railmr_mj.analysis.validate import Check, match_eigenvalues
from railmr_mj.model.paper_level import paper_level
from railmr_mj.model.vehicle_full import full_vehicle_system, load_full_params
from railmr_mj.sim.mujoco.lateral_full import full_model
from railmr_mj.sim.runspec import RunSpec
from railmr_mj.sim.scenario import Result
from railmr_mj.sim.simulate import simulate

__all__ = ["SIGNALS", "SIGNAL_UNITS", "VALIDATE_MODES", "SPEEDS_KMH", "EIG_TOL", "NRMSE_TOL",
           "RMS_TOL",
           "DURATION", "Comparison", "compare_runs", "least_damping", "eigenvalue_checks", "time_domain_checks",
           "validate_full", "format_report"]

EIG_TOL = 1e-6
NRMSE_TOL = 1e-2
RMS_TOL = 5e-3
ABSENT = 1e-9  # relative RMS below which a signal counts as not excited (as validate's)
VALIDATE_MODES = ("passive", "passive-on", "semiactive")
SPEEDS_KMH = (200.0, 400.0)  # below the shipped vehicle's linear critical speed, 520.9 km/h
DURATION = 5.0  # s of each time-domain run (each MuJoCo second costs ~2 s: docs/performance.md)
SIGNALS = ("vertical", "lateral", "wheelset_y1", "wheelset_y2", "wheelset_y3", "wheelset_y4",
           "creep_1", "creep_2", "creep_3", "creep_4")
SIGNAL_UNITS = ("m/s²", "m/s²", "m", "m", "m", "m", "N", "N", "N", "N")
_TRACKED = ("vertical", "lateral")  # the time histories issue 23 compares (NRMSE)


def _signals(res: Result) -> np.ndarray:
    """(T, 10): car-body vertical and lateral accelerations at its centre of gravity, the
    wheelsets' lateral displacements from the track centreline, their lateral contact forces."""
    return np.column_stack([res.qdd[:, 0], res.lateral[:, 0], res.wheelset_lateral,
                            res.creep_force])


def least_damping(params_path: str | None, speed_kmh: float) -> float:
    """The least damping ratio of the full vehicle's linear model at ``speed_kmh`` (km/h):
    negative above the linear critical speed, where a time run grows until it diverges."""
    A = full_vehicle_system(load_full_params(params_path), speed_kmh / 3.6).state_matrix()
    lam = np.linalg.eigvals(A)
    lam = lam[np.abs(lam) > 1e-9]
    return float(np.min(-lam.real / np.abs(lam)))


def eigenvalue_checks(params_path: str | None, speeds_kmh: tuple[float, ...]) -> list[Check]:
    """MuJoCo's linearised full vehicle against the analytic one at each speed (eigenvalues of
    the state matrices, 50 states: q, q̇ and the yaw dampers' forces)."""
    params = load_full_params(params_path)
    fm = full_model(params)
    out = []
    for v in speeds_kmh:
        ea = np.linalg.eigvals(full_vehicle_system(params, v / 3.6).state_matrix())
        em = np.linalg.eigvals(fm.system(v / 3.6).state_matrix())
        out.append(Check(f"eigenvalues ({v:g} km/h)", match_eigenvalues(ea, em), EIG_TOL))
    return out


@dataclass(frozen=True)
class Comparison:
    """Per signal: reference and engine RMS, NRMSE and relative RMS difference (-)."""

    ra: np.ndarray
    rm: np.ndarray
    nrmse: np.ndarray
    rms_err: np.ndarray
    absent: np.ndarray


def compare_runs(a: Result, m: Result, settle: float) -> Comparison:
    """The :data:`SIGNALS` of a reference run ``a`` and an engine's run ``m`` from ``settle`` (s)."""
    w = a.window(settle)
    sa, sm = _signals(a)[w], _signals(m)[w]
    ra = np.sqrt(np.mean(sa**2, axis=0))
    rm = np.sqrt(np.mean(sm**2, axis=0))
    # Signals of different units: a signal counts as not excited against its own kind's scale
    # (the largest RMS of the same unit), and must then stay at round-off in both engines.
    units = np.array(SIGNAL_UNITS)
    top = np.array([ra[units == u].max() for u in units])
    absent = ra <= ABSENT * top
    scale = np.where(absent, top, ra)
    nrmse = np.sqrt(np.mean((sm - sa) ** 2, axis=0)) / scale
    rms_err = np.where(absent, rm / scale, np.abs(rm / scale - 1.0))
    return Comparison(ra, rm, nrmse, rms_err, absent)


def time_domain_checks(params_path: str | None, speeds_kmh: tuple[float, ...],
                       duration: float = DURATION, spectrum: str = "fra6",
                       level: float | None = None, seed: int = 1, dt: float = 5e-4,
                       settle: float = 1.0, modes: tuple[str, ...] = VALIDATE_MODES,
                       engine: str = "mujoco",
                       wheelset_input: str = "paper") -> tuple[list[Check], list[dict]]:
    """Run ``engine`` and the analytic reference on the same full-vehicle runs; return the
    checks and the side-by-side RMS rows (one per speed and mode). ``settle`` is capped at half
    the run, as ``railmr run``'s."""
    level = paper_level(spectrum) if level is None else level
    checks, rows = [], []
    for v in speeds_kmh:
        for mode in modes:
            spec = RunSpec(model="full", mode=mode, track=spectrum, level=level, speed_kmh=v,
                           seed=seed, duration=duration, dt=dt, settle=settle, params=params_path,
                           wheelset_input=wheelset_input)
            params = spec.load_params()
            a = simulate(spec.scenario(params), engine="analytic")
            m = simulate(spec.scenario(params), engine=engine)
            cmp = compare_runs(a, m, spec.t_start)
            tag = f"{v:g} km/h, {mode}"
            if mode not in CONTROLLERS:
                tracked = [SIGNALS.index(s) for s in _TRACKED]
                worst = tracked[int(np.argmax(cmp.nrmse[tracked]))]
                checks.append(Check(f"NRMSE car-body accelerations ({tag})",
                                    float(cmp.nrmse[worst]), NRMSE_TOL, f"worst: {SIGNALS[worst]}"))
            checks.append(Check(f"RMS difference ({tag})", float(cmp.rms_err.max()), RMS_TOL,
                                f"worst: {SIGNALS[int(np.argmax(cmp.rms_err))]}"))
            rows.append({"speed_kmh": v, "mode": mode,
                         "analytic": dict(zip(SIGNALS, cmp.ra.tolist())),
                         engine: dict(zip(SIGNALS, cmp.rm.tolist())),
                         "nrmse": dict(zip(SIGNALS, cmp.nrmse.tolist())),
                         "rms_difference": dict(zip(SIGNALS, cmp.rms_err.tolist())),
                         "not_excited": [s for s, x in zip(SIGNALS, cmp.absent) if x]})
    return checks, rows


def validate_full(params_path: str | None = None, speeds_kmh: tuple[float, ...] = SPEEDS_KMH,
                  duration: float = DURATION, level: float | None = None, seed: int = 1,
                  wheelset_input: str = "paper") -> dict:
    """Every check of the full vehicle: eigenvalues, then the MuJoCo runs against the analytic
    ones. Returns ``{"passed", "model", "checks": [...], "rms": [...], "units"}``, the keys of
    ``validate.validate`` and the model and units of the RMS rows."""
    checks = eigenvalue_checks(params_path, speeds_kmh)
    td, rows = time_domain_checks(params_path, speeds_kmh, duration=duration, level=level, seed=seed,
                                  wheelset_input=wheelset_input)
    checks += td
    return {"passed": all(c.passed for c in checks), "model": "full",
            "checks": [c.as_dict() for c in checks], "rms": rows,
            "units": dict(zip(SIGNALS, SIGNAL_UNITS))}


def format_report(result: dict) -> str:
    """Text of a :func:`validate_full` result: the checks, then per run each signal's RMS on
    both engines, their relative difference and the NRMSE of the time histories."""
    lines = [f"{'check':<52} {'value':>10} {'tolerance':>10}  result"]
    for c in result["checks"]:
        flag = "ok" if c["passed"] else "FAIL"
        extra = f"  ({c['detail']})" if c.get("detail") else ""
        lines.append(f"{c['name']:<52} {c['value']:10.2e} {c['tolerance']:10.1e}  {flag}{extra}")
    for r in result["rms"]:
        other = next(k for k in r if k not in ("speed_kmh", "mode", "analytic", "nrmse",
                                               "rms_difference", "not_excited"))
        lines += ["", f"{r['speed_kmh']:g} km/h, {r['mode']}: RMS analytic | {other}, "
                      "relative difference, NRMSE"]
        for s in SIGNALS:
            lines.append(f"  {s:<12} {r['analytic'][s]:11.4e} | {r[other][s]:<11.4e} "
                         f"{result['units'][s]:<5} {r['rms_difference'][s]:9.2e} {r['nrmse'][s]:9.2e}")
    lines += ["", "PASSED" if result["passed"] else "FAILED"]
    return "\n".join(lines)
