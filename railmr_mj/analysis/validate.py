"""Cross-validation of the two engines: the evidence that both are right.

Checks (tolerances from the issue "MuJoCo multibody engine"):
  * M, C, K, Fu, Fw recovered from MuJoCo equal the analytic ones: ‖ΔX‖_F/‖X‖_F < 1e-4;
  * eigenvalues of both configurations agree within 0.1 %;
  * the same track, 20 s (random: passive, MR at 0 V and at the maximum voltage; the same for
    the periodic input): car-body and passenger-point accelerations NRMSE < 1 % and RMS
    within 0.5 %; the paper's semiactive controller: RMS within 0.5 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.registry import CONTROLLERS, make_controller
from railmr_mj.model.analytic import build_matrices, state_space
from railmr_mj.model.paper_level import paper_level
from railmr_mj.model.params import Params
from railmr_mj.model.track import periodic_profile, random_track_for_run
from railmr_mj.sim.engines import ENGINES
from railmr_mj.sim.mujoco.linearize import mujoco_matrices
from railmr_mj.sim.scenario import Scenario
from railmr_mj.sim.simulate import simulate

__all__ = ["Check", "matrix_checks", "eigenvalue_checks", "time_domain_checks", "validate",
           "SIGNALS", "match_eigenvalues"]

MATRIX_TOL = 1e-4
EIG_TOL = 1e-3
NRMSE_TOL = 1e-2
RMS_TOL = 5e-3
ABSENT = 1e-9  # relative RMS below which a signal counts as not excited
SIGNALS = ("vertical", "pitch", "roll", "fr", "fl", "rr", "rl")


@dataclass(frozen=True)
class Check:
    name: str
    value: float
    tolerance: float
    detail: str = ""

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.value) and self.value < self.tolerance)

    def as_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "tolerance": self.tolerance,
                "passed": self.passed, "detail": self.detail}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.linalg.norm(b)
    return float(np.linalg.norm(a - b) / scale) if scale > 0 else float(np.linalg.norm(a))


def matrix_checks(params: Params, wheelset_input: str = "paper") -> list[Check]:
    """Each of M, C, K, Fu, Fw, both configurations: MuJoCo-recovered vs analytic."""
    out = []
    for config in ("passive", "mr"):
        an = build_matrices(params, config, wheelset_input)
        mj = mujoco_matrices(params, config, wheelset_input)
        for name in ("M", "C", "K", "Fu", "Fw"):
            out.append(Check(f"matrix {name} ({config})", _rel(getattr(mj, name), getattr(an, name)),
                             MATRIX_TOL))
    return out


def match_eigenvalues(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance from each eigenvalue of a to its nearest unused one in b."""
    left = list(b)
    worst = 0.0
    for lam in sorted(a, key=abs):
        j = int(np.argmin([abs(lam - m) for m in left]))
        worst = max(worst, abs(lam - left[j]) / abs(lam))
        left.pop(j)
    return worst


_match_eigenvalues = match_eigenvalues  # the name tests/test_validate.py knows


def eigenvalue_checks(params: Params, wheelset_input: str = "paper") -> list[Check]:
    out = []
    for config in ("passive", "mr"):
        ea = np.linalg.eigvals(state_space(build_matrices(params, config, wheelset_input)).A)
        em = np.linalg.eigvals(state_space(mujoco_matrices(params, config, wheelset_input)).A)
        out.append(Check(f"eigenvalues ({config})", match_eigenvalues(ea, em), EIG_TOL))
    return out


def _signals(res) -> np.ndarray:
    return np.column_stack([res.qdd[:, :3], res.passenger])


def time_domain_checks(
    params: Params,
    duration: float = 20.0,
    spectrum: str = "fra6",
    level: float | None = None,
    seed: int = 1,
    dt: float = 5e-4,
    settle: float = 1.0,
    modes: tuple[str, ...] = ("passive", "passive-off", "passive-on", "semiactive"),
    wheelset_input: str = "paper",
    engine: str = "mujoco",
) -> tuple[list[Check], list[dict]]:
    """Run ``engine`` and the analytic reference on the same tracks; return checks and the
    side-by-side RMS rows.

    A controlled mode (a name of ``controllers.registry``) switches its dampers on and off from
    estimates of the motion, so tiny differences move its switching instants: its time histories
    are compared for information only, its RMS values are checked.
    """
    # Default: the paper level (model.paper_level). The engines differ by MuJoCo's exact
    # rotations, which grow with amplitude (README: "Cross-validation").
    level = paper_level(spectrum) if level is None else level
    checks, rows = [], []
    tracks = {
        f"random {spectrum}": random_track_for_run(spectrum, duration, params.vehicle, seed=seed, level=level),
        "periodic": periodic_profile(params.periodic_track),
    }
    for track_name, profile in tracks.items():
        for mode in modes:
            controlled = mode in CONTROLLERS

            def scenario():
                ctrl = make_controller(mode, params, wheelset_input=wheelset_input) if controlled else None
                return Scenario(params=params, profile=profile, duration=duration, dt=dt,
                                mode="controlled" if controlled else mode, controller=ctrl,
                                wheelset_input=wheelset_input)

            a, m = simulate(scenario(), engine="analytic"), simulate(scenario(), engine=engine)
            tag = f"{track_name}, {mode}" + ("" if engine == "mujoco" else f", {engine}")
            cmp = _compare(a, m, settle)
            if not controlled:
                checks.append(Check(f"NRMSE accelerations ({tag})", float(cmp.nrmse.max()), NRMSE_TOL,
                                    f"worst: {SIGNALS[int(np.argmax(cmp.nrmse))]}"))
            checks.append(Check(f"RMS difference ({tag})", float(cmp.rms_err.max()), RMS_TOL,
                                f"worst: {SIGNALS[int(np.argmax(cmp.rms_err))]}"))
            rows.append({"track": track_name, "mode": mode,
                         "analytic": dict(zip(SIGNALS, cmp.ra.tolist())),
                         engine: dict(zip(SIGNALS, cmp.rm.tolist())),
                         "nrmse": dict(zip(SIGNALS, cmp.nrmse.tolist())),
                         "not_excited": [sig for sig, x in zip(SIGNALS, cmp.absent) if x]})
    return checks, rows


@dataclass(frozen=True)
class _Comparison:
    """Per Table 3 signal: reference and engine RMS, NRMSE and relative RMS error (-)."""

    ra: np.ndarray
    rm: np.ndarray
    nrmse: np.ndarray
    rms_err: np.ndarray
    absent: np.ndarray


def _compare(a, m, settle: float) -> _Comparison:
    w = a.window(settle)
    sa, sm = _signals(a)[w], _signals(m)[w]
    ra = np.sqrt(np.mean(sa**2, axis=0))
    rm = np.sqrt(np.mean(sm**2, axis=0))
    # A signal the input does not excite (roll under the periodic input, which has no
    # cross-level) has no scale of its own: it must stay at round-off in both engines.
    absent = ra < ABSENT * ra.max()
    scale = np.where(absent, ra.max(), ra)
    nrmse = np.sqrt(np.mean((sm - sa) ** 2, axis=0)) / scale
    rms_err = np.where(absent, rm / scale, np.abs(rm / scale - 1.0))
    return _Comparison(ra, rm, nrmse, rms_err, absent)


def validate(params: Params, duration: float = 20.0, level: float | None = None, seed: int = 1,
             wheelset_input: str = "paper") -> dict:
    """All checks: MuJoCo's matrices and eigenvalues, then every registered engine's runs
    against the analytic engine. Returns ``{"passed", "checks": [...], "rms": [...]}``."""
    checks = matrix_checks(params, wheelset_input) + eigenvalue_checks(params, wheelset_input)
    rows = []
    for engine in ENGINES:  # every registered engine against the analytic reference
        if engine == "analytic":
            continue
        td, r = time_domain_checks(params, duration=duration, level=level, seed=seed,
                                   wheelset_input=wheelset_input, engine=engine)
        checks += td
        rows += r
    return {"passed": all(c.passed for c in checks), "checks": [c.as_dict() for c in checks],
            "rms": rows}


def format_report(result: dict) -> str:
    """Side-by-side text table of a :func:`validate` result."""
    lines = [f"{'check':<52} {'value':>10} {'tolerance':>10}  result"]
    for c in result["checks"]:
        flag = "ok" if c["passed"] else "FAIL"
        extra = f"  ({c['detail']})" if c.get("detail") else ""
        lines.append(f"{c['name']:<52} {c['value']:10.2e} {c['tolerance']:10.1e}  {flag}{extra}")
    lines.append("")
    lines.append("RMS accelerations, analytic | engine (m/s², rad/s² for pitch and roll):")
    lines.append(f"{'track, mode':<28}" + "".join(f"{s:>22}" for s in SIGNALS))
    for r in result["rms"]:
        other = next(k for k in r if k not in ("track", "mode", "analytic", "nrmse", "not_excited"))
        cells = "".join(f"{r['analytic'][s]:>10.4e}|{r[other][s]:<10.4e} " for s in SIGNALS)
        lines.append(f"{r['track'] + ', ' + r['mode']:<28}" + cells)
    lines.append("")
    lines.append("PASSED" if result["passed"] else "FAILED")
    return "\n".join(lines)
