"""Identify a Spencer MR damper from test records: least squares on the simulated force.

docs/model.md §3.12. The damper of parameters θ is simulated over each whole record from its
measured displacement, rate and command (:func:`railmr_mj.model.damper_replay.replay_record`),
and θ minimises Σ (F_model − F_measured)² over all samples of all training records:

- **Fitted** (11, in log space, so each stays positive and is scaled by its own size): c0a,
  c0b, k0, c1a, c1b, k1, αa, αb, γ, β, η. A voltage slope (c0b, c1b, αb) is held at its start
  when the records hold one command level only, and η when no command changes inside a record:
  the data cannot tell them (say so: ``DamperFit.held``).
- **Held:** n = 2 (the closed-form map is for n = 2) and A, because (α, A, β, γ) →
  (α/s, A·s, β/s, γ/s) gives the same force for every s > 0 (z scales by s): one of them must be
  fixed, and Spencer et al. (1997) fix A.
- **Force offset:** x0 enters only as the constant force −k1·x0, which is also what a load cell's
  offset does; it is solved in closed form for every θ (the mean residual), so the fitted x0
  carries the rig's offset. A displacement offset changes nothing in this model (y starts at x).

The library's models (Bingham, kwok-tanh, Bouc–Wen, and Spencer's with quadratic or cubic laws;
docs/model.md §3.13) are identified the same way (:func:`fit_damper`, :data:`FIT_MODELS`: one
entry per model with its log-space and linear parameters, drive slopes, held keys and offset
key), each replayed by its own kernels (:func:`railmr_mj.model.damper_replay.replay_model_record`,
the Spencer kernels for the polynomial laws). Records in amperes (column ``i``) give a
current-driven damper of these models (``drive = "current"``): its coefficients per A, replayed
with the recorded current as the drive's target, and ``i_max`` — the current of the linear
driver i = v·i_max/Vmax at the controllers' full command Vmax — the largest recorded current.
A polynomial law's u² terms are held below three command levels, its u³ terms below four.

Global stage, then local: a multi-start of bounded trust-region least squares
(:func:`scipy.optimize.least_squares`) on the records decimated to about
:data:`SEARCH_RATE_HZ`, from a start read off the records (a Bingham regression: Coulomb force
and post-yield damping per level) and from :data:`STARTS` − 1 seeded random starts around it, a
few iterations each; the best start is continued to convergence there and then refined on the
full records. NRMSE = rms(F_model − F)/rms(F).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from railmr_mj.model.damper_record import DamperRecord
from railmr_mj.model.damper_replay import replay_model_record, replay_record
from railmr_mj.model.dampers import bingham, bouc_wen, kwok_tanh
from railmr_mj.model.dampers.drive import pack
from railmr_mj.model.dampers.registry import MODELS, SPENCER, SPENCER_LAWS, law_problem, model_keys
from railmr_mj.model.dampers.spencer_laws import pack_laws
from railmr_mj.model.mr_damper import POLY_ORDER, pack_params
from railmr_mj.model.params import DamperModelParams, MRDamperParams

__all__ = ["DamperFit", "FitError", "FitExplainsNothing", "MAX_RESIDUAL_RATIO", "residual_ratio", "FITTED", "fit_spencer", "simulate_record", "nrmse", "STARTS",
           "SEARCH_RATE_HZ", "FitModel", "FIT_MODELS", "fit_damper", "fit_library_model"]

Damper = MRDamperParams | DamperModelParams  # a Spencer damper or one of the library's

FITTED = ("c0a", "c0b", "k0", "c1a", "c1b", "k1", "alpha_a", "alpha_b", "gamma", "beta", "eta")
_SLOPES = ("c0b", "c1b", "alpha_b")
STARTS = 3  # the global stage's starts: the data's own and two random ones
SEARCH_RATE_HZ = 500.0  # Hz: the global stage's sample rate (the full rate for the refinement)
SEARCH_SUBSTEP = 2.5e-4  # s: its damper sub-step (force error ~1e-4 of peak, below any rig's noise)
# Iterations of the trust-region solver (each costs one simulation per fitted parameter for its
# finite-difference Jacobian, plus one; scipy counts only the latter as max_nfev).
SEARCH_ITERATIONS = 8  # per start
CONTINUE_ITERATIONS = 40  # the best start's, still on the search records
REFINE_ITERATIONS = 3  # on the full records, from there
_SPREAD = 1.0  # natural-log half-width of the random starts around the data's start (×e^±1)
_MAX_SUBSTEP = 5e-5  # s: the engines' default damper sub-step (docs/model.md §3.5)
_LOG_MAX = math.log(sys.float_info.max)  # the largest x with a finite e^x
_A_START = 301.0  # Spencer et al.'s A (held; see the module docstring)
# A fit is refused when its RMS residual is above this fraction of the training force's standard
# deviation (what the best constant force leaves): it explains < 19 % of the force's variance
# about its mean. Pure noise fits at ≈ 1.0 (a load-cell offset cannot hide it, as it would a raw
# NRMSE threshold: 500 N of noise on a 2 kN offset fits at NRMSE 0.23); a damper's record
# with 1 % noise fits at about 0.01.
MAX_RESIDUAL_RATIO = 0.9


class FitError(ValueError):
    """A fit that cannot be made or did not converge (one line)."""


class FitExplainsNothing(FitError):
    """A fit no better than a constant force (:data:`MAX_RESIDUAL_RATIO`): no damper in the
    records. ``nrmse`` and ``ratio`` are the fit's training NRMSE and its residual ratio
    (:func:`residual_ratio`), ``limit`` the ratio it had to stay below."""

    def __init__(self, nrmse: float, ratio: float, limit: float) -> None:
        self.nrmse, self.ratio, self.limit = nrmse, ratio, limit
        super().__init__(f"the fit explains nothing of the force: NRMSE {nrmse:.4f}, its residual "
                         f"{ratio:.3f} of the force's standard deviation (a constant force's), above "
                         f"{limit:g}: the force looks unrelated to the motion and the command "
                         "(noise, or the wrong column?)")


@dataclass(frozen=True)
class DamperFit:
    """The identified damper and how well it reproduces the records.

    Attributes
    ----------
    params : MRDamperParams or DamperModelParams
        The damper (SI): a Spencer damper, or a ``[damper_model]`` of the library.
    nrmse_train, nrmse_validate : float
        rms(F_model − F)/rms(F) over the training and the validation records (NaN: none given).
    peak_error : float
        Largest |F_model − F| over the training records (N).
    uncertainty : dict[str, float]
        One standard deviation of each fitted parameter, relative (from the Gauss–Newton
        covariance at the optimum: σ² (JᵀJ)⁻¹ in log space); inf where not identifiable.
    held : tuple[str, ...]
        Parameters held at their start because the records cannot tell them.
    converged : bool
        Whether the local solver met its tolerance.
    starts : int
        Starts of the global stage.
    seconds : float
        Wall time of the fit (s).
    """

    params: Damper
    nrmse_train: float
    nrmse_validate: float
    peak_error: float
    uncertainty: dict[str, float]
    held: tuple[str, ...]
    converged: bool
    starts: int
    seconds: float


def simulate_record(params: Damper, record: DamperRecord, substep: float = _MAX_SUBSTEP) -> np.ndarray:
    """The force (N, (T,)) of damper ``params`` (a Spencer damper or one of the library, driven
    in the record's unit: V, or A for a current-driven one) along ``record``'s displacement and
    command, with damper sub-steps of at most ``substep`` s (raised where stability needs it)."""
    nsub = max(1, math.ceil(record.dt / substep - 1e-9))
    if isinstance(params, DamperModelParams):
        pk = _pack_model(params, record.command_kind)
        if params.model in SPENCER_LAWS:
            return replay_record(pk, record.x, record.xdot, record.command, record.dt, nsub)
        return replay_model_record(_KINDS[params.model], pk, record.x, record.xdot,
                                   record.command, record.dt, nsub)
    if record.command_kind != "voltage":
        raise FitError(f"{record.name}: the Spencer damper of [mr_damper] is voltage-driven; a "
                       "record in amperes (column i) needs a current-driven damper model")
    return replay_record(pack_params(params), record.x, record.xdot, record.command, record.dt, nsub)


def nrmse(params: Damper, records: Sequence[DamperRecord]) -> float:
    """rms(F_model − F)/rms(F) over all samples of ``records`` (NaN for none)."""
    if not records:
        return math.nan
    res = np.concatenate([simulate_record(params, r) - r.force for r in records])
    ref = np.concatenate([r.force for r in records])
    return float(np.sqrt(np.mean(res ** 2) / np.mean(ref ** 2)))


def fit_spencer(records: Sequence[DamperRecord], validate: Sequence[DamperRecord] = (), seed: int = 0,
                starts: int = STARTS, progress: Callable[[str], None] | None = None) -> DamperFit:
    """Identify a Spencer damper from ``records`` (module docstring); FitError in one line."""
    began = time.perf_counter()
    _check_records(records)
    start = _start_from_data(records)
    held = _held(records)
    free = [k for k in FITTED if k not in held]
    search = [r.decimated(max(1, int(round(1.0 / (r.dt * SEARCH_RATE_HZ))))) for r in records]
    rng = np.random.default_rng(seed)
    best = None
    for n in range(starts):
        theta0 = _log(start, free) + (0.0 if n == 0 else rng.uniform(-_SPREAD, _SPREAD, len(free)))
        sol = _local(theta0, free, start, search, SEARCH_ITERATIONS, SEARCH_SUBSTEP)
        if progress:  # the cost is ½Σ(r/‖F‖)²: √(2·cost) is the NRMSE
            progress(f"start {n + 1}/{starts}: NRMSE {math.sqrt(2 * sol.cost):.4f}")
        if best is None or sol.cost < best.cost:
            best = sol
    best = _local(best.x, free, start, search, CONTINUE_ITERATIONS, SEARCH_SUBSTEP)
    if progress:
        progress(f"best start continued: NRMSE {math.sqrt(2 * best.cost):.4f}")
    final = _local(best.x, free, start, records, REFINE_ITERATIONS, _MAX_SUBSTEP)
    params = _params(final.x, free, start, records)
    if not np.isfinite(final.cost):
        raise FitError("the fit did not converge: the simulated force is not finite at the optimum")
    res = np.concatenate([simulate_record(params, r) - r.force for r in records])
    return DamperFit(params, nrmse(params, records), nrmse(params, validate), float(np.max(np.abs(res))),
                     _uncertainty(final, free, res.size), tuple(held), bool(final.success), starts,
                     time.perf_counter() - began)


def _check_records(records: Sequence[DamperRecord]) -> None:
    if not records:
        raise FitError("no training record given")
    kinds = {r.command_kind for r in records}
    if kinds != {"voltage"}:
        raise FitError("the Spencer model is voltage-driven: a record in amperes (column i) needs a "
                       "current-driven damper model (--model spencer-quadratic, spencer-cubic, bingham, "
                       "kwok-tanh or bouc-wen)")


def _held(records: Sequence[DamperRecord]) -> list[str]:
    levels = np.unique(np.concatenate([r.levels for r in records]))
    held = list(_SLOPES) if levels.size < 2 else []
    if not any(np.any(np.diff(r.command) != 0) for r in records):
        held.append("eta")
    return held


def _start_from_data(records: Sequence[DamperRecord]) -> MRDamperParams:
    """A Bingham regression per command level — F ≈ f_c·sign(ẋ) + c·ẋ + k·x + b — read as the
    Spencer model's post-yield part (c0 = c, α·z_max = f_c), with the yield scale z_max half the
    largest displacement amplitude and the pre-yield dashpot c1 ten times c0."""
    x = np.concatenate([r.x for r in records])
    xd = np.concatenate([r.xdot for r in records])
    f = np.concatenate([r.force for r in records])
    v = np.concatenate([r.command for r in records])
    fast = np.abs(xd) > 0.2 * np.max(np.abs(xd))  # post-yield samples
    lo, hi = float(np.min(v)), float(np.max(v))
    coef = {}
    for level, pick in (("lo", fast & (v <= lo + 1e-9)), ("hi", fast & (v >= hi - 1e-9))):
        if pick.sum() < 8:
            pick = fast
        X = np.column_stack([np.sign(xd[pick]), xd[pick], x[pick], np.ones(pick.sum())])
        coef[level] = np.linalg.lstsq(X, f[pick], rcond=None)[0]
    z_max = 0.5 * float(np.max(np.abs(x - np.mean(x))))
    beta = _A_START / (2.0 * z_max ** 2)  # γ = β and z_max = √(A/(β + γ))
    span = max(hi - lo, 1e-9)
    fc_lo, fc_hi = (max(abs(coef[k][0]), 1e-3) for k in ("lo", "hi"))
    c_lo, c_hi = (max(abs(coef[k][1]), 1e-3) for k in ("lo", "hi"))
    k = max(abs(coef["lo"][2]), 1e-3)
    slope = (lambda a, b: max((b - a) / span, 1e-3 * a)) if hi > lo else (lambda a, b: 1e-3 * a)
    return MRDamperParams(c0a=c_lo, c0b=slope(c_lo, c_hi), k0=k, c1a=10.0 * c_lo, c1b=10.0 * slope(c_lo, c_hi),
                          k1=0.1 * k, x0=0.0, alpha_a=fc_lo / z_max, alpha_b=slope(fc_lo, fc_hi) / z_max,
                          gamma=beta, beta=beta, A=_A_START, n=2.0, eta=100.0)


def _log(p: MRDamperParams, free: list[str]) -> np.ndarray:
    return np.log([getattr(p, k) for k in free])


def _params(theta: np.ndarray, free: list[str], start: MRDamperParams, records: Sequence[DamperRecord],
            substep: float = _MAX_SUBSTEP) -> MRDamperParams:
    """The damper of ``theta``, its x0 set so that −k1·x0 takes the mean residual."""
    p = _unloaded(theta, free, start)
    return dataclasses.replace(p, x0=float(np.mean(_residual(p, records, substep)) / p.k1))


def _unloaded(theta: np.ndarray, free: list[str], start: MRDamperParams) -> MRDamperParams:
    return dataclasses.replace(start, **{k: float(np.exp(t)) for k, t in zip(free, theta)}, x0=0.0)


def _residual(p: MRDamperParams, records: Sequence[DamperRecord], substep: float) -> np.ndarray:
    return np.concatenate([simulate_record(p, r, substep) - r.force for r in records])


def _energy(records: Sequence[DamperRecord]) -> float:
    return float(sum(np.sum(r.force ** 2) for r in records))


def _local(theta0, free, start, records, max_nfev, substep):
    scale = math.sqrt(_energy(records))

    def residual(theta):
        # x0 adds the constant −k1·x0 to the force and nothing else: one simulation at x0 = 0,
        # less its mean, is the residual at the best x0.
        res = _residual(_unloaded(theta, free, start), records, substep)
        res = (res - np.mean(res)) / scale
        return np.where(np.isfinite(res), res, 1e3)  # a diverging trial is a bad one, not a crash

    lb, ub = theta0 - 6.0, theta0 + 6.0  # ±6 in log: a factor 400 either way of the start
    return least_squares(residual, np.clip(theta0, lb + 1e-9, ub - 1e-9), bounds=(lb, ub), method="trf",
                         x_scale=1.0, diff_step=1e-4, max_nfev=max_nfev, xtol=1e-10, ftol=1e-12)


def _uncertainty(sol, free: list[str], samples: int) -> dict[str, float]:
    sigma2 = 2.0 * sol.cost / max(samples - len(free), 1)  # residual variance (the cost is ½Σr²)
    try:
        sd = np.sqrt(np.clip(np.diag(np.linalg.inv(sol.jac.T @ sol.jac)) * sigma2, 0.0, None))
    except np.linalg.LinAlgError:
        sd = np.full(len(free), math.inf)
    # A σ whose factor e^σ overflows is a parameter the records cannot tell: inf, as for a
    # singular JᵀJ (math.expm1 raises OverflowError above ln(float max) ≈ 709.8).
    return {k: float(math.expm1(s)) if math.isfinite(s) and s < _LOG_MAX else math.inf for k, s in zip(free, sd)}


# --- the library's models (docs/model.md §3.13) ---------------------------------------------

_KINDS = {"bingham": bingham.KIND, "kwok-tanh": kwok_tanh.KIND, "bouc-wen": bouc_wen.KIND}
_DRIVE_OF = {"voltage": "voltage", "current": "current"}  # a record's command kind → the drive


def _pack_model(p: DamperModelParams, kind: str = "voltage") -> np.ndarray:
    """The packed vector replaying ``p`` against a record of command ``kind``: the drive's gain is
    1 in both cases (the record's command, V or A, is the drive's own unit)."""
    if p.drive != _DRIVE_OF[kind]:
        unit = "volts (column v)" if kind == "voltage" else "amperes (column i)"
        raise FitError(f"a {p.drive}-driven damper cannot be replayed against a record in {unit}")
    values = dict(p.values)
    if p.model in SPENCER_LAWS:
        return pack_laws(values, 1.0)
    return pack(1.0, values["eta"], tuple(values[k.name] for k in MODELS[p.model].keys))


@dataclass(frozen=True)
class FitModel:
    """A damper model ``railmr damper fit --model NAME`` identifies.

    Attributes
    ----------
    name : str
        The model (``--model``): ``spencer`` or a library model of ``dampers/registry.py``.
    log : tuple[str, ...]
        Positive parameters fitted in log space (each scaled by its own size, and kept > 0).
    linear : tuple[str, ...]
        Signed parameters fitted linearly (scaled by the size of their start).
    slopes : tuple[str, ...]
        The voltage slopes among them: held at their start when the records hold one level.
    held : dict[str, str]
        Parameters never fitted, with why.
    offset : str
        The key that carries the force offset, solved in closed form for every trial (the mean
        residual): ``f0`` (N), or ``x0`` (m) of a stiffness k·(x − x0).
    start : callable
        The start read off the records: {key: value} of every key of the model but ``eta``.
    scales : callable, optional
        {key: scale} of linear keys whose start is 0, from the start and the largest drive
        level u_max (V or A): a polynomial term's natural size (default 1e-3 of the largest start).
    """

    name: str
    log: tuple[str, ...]
    linear: tuple[str, ...]
    slopes: tuple[str, ...]
    held: dict[str, str]
    offset: str
    start: Callable[[Sequence[DamperRecord]], dict[str, float]]
    scales: Callable[[dict[str, float], float], dict[str, float]] | None = None


def _regression(records: Sequence[DamperRecord]) -> dict[str, float]:
    """The Bingham regression of :func:`_start_from_data` — F ≈ f_c·sign(ẋ) + c·ẋ + k·x + b on
    the post-yield samples of the lowest and the highest command — as {fc_lo, fc_slope, c_lo,
    c_slope, k, b, x_amp, v_max}: the Coulomb force and damping at the low level and their slopes
    per volt (a small positive slope for one level), the stiffness, the offset, the displacement
    amplitude (m) and the largest rate (m/s)."""
    x = np.concatenate([r.x for r in records])
    xd = np.concatenate([r.xdot for r in records])
    f = np.concatenate([r.force for r in records])
    v = np.concatenate([r.command for r in records])
    fast = np.abs(xd) > 0.2 * np.max(np.abs(xd))
    lo, hi = float(np.min(v)), float(np.max(v))
    coef = {}
    for level, pick in (("lo", fast & (v <= lo + 1e-9)), ("hi", fast & (v >= hi - 1e-9))):
        if pick.sum() < 8:
            pick = fast
        X = np.column_stack([np.sign(xd[pick]), xd[pick], x[pick], np.ones(pick.sum())])
        coef[level] = np.linalg.lstsq(X, f[pick], rcond=None)[0]
    span = hi - lo
    fc_lo, fc_hi = (max(abs(coef[k][0]), 1e-3) for k in ("lo", "hi"))
    c_lo, c_hi = (max(abs(coef[k][1]), 1e-3) for k in ("lo", "hi"))

    def slope(a: float, b: float) -> float:
        return max((b - a) / span, 1e-3 * a) if span > 0 else 1e-3 * a

    return {"fc_lo": fc_lo, "fc_slope": slope(fc_lo, fc_hi), "c_lo": c_lo, "c_slope": slope(c_lo, c_hi),
            "k": max(abs(coef["lo"][2]), 1e-3), "b": float(coef["lo"][3]),
            "x_amp": float(np.max(np.abs(x - np.mean(x)))), "v_max": float(np.max(np.abs(xd)))}


def _bingham_start(records: Sequence[DamperRecord]) -> dict[str, float]:
    g = _regression(records)
    return {"fc_a": g["fc_lo"], "fc_b": g["fc_slope"], "c0a": g["c_lo"], "c0b": g["c_slope"],
            "eps": 0.02 * g["v_max"], "f0": 0.0}


def _kwok_start(records: Sequence[DamperRecord]) -> dict[str, float]:
    """α = f_c, the tanh's slope β 50/max|ẋ| (a sign at 2 % of the largest rate), a small
    shift δ, x_eps 1 % of the stroke and k_b = 0."""
    g = _regression(records)
    return {"c_a": g["c_lo"], "c_b": g["c_slope"], "k_a": g["k"], "k_b": 0.0, "alpha_a": g["fc_lo"],
            "alpha_b": g["fc_slope"], "beta": 50.0 / g["v_max"], "delta": 0.3, "x_eps": 0.01 * g["x_amp"],
            "f0": 0.0}


def _bouc_wen_start(records: Sequence[DamperRecord]) -> dict[str, float]:
    """As the Spencer start: α·z_max = f_c with z_max half the stroke, γ = β, A = 301, n = 2."""
    g = _regression(records)
    z_max = 0.5 * g["x_amp"]
    beta = _A_START / (2.0 * z_max ** 2)
    return {"c0a": g["c_lo"], "c0b": g["c_slope"], "k0": g["k"], "x0": 0.0, "alpha_a": g["fc_lo"] / z_max,
            "alpha_b": g["fc_slope"] / z_max, "gamma": beta, "beta": beta, "A": _A_START, "n": 2.0}


def _spencer_law_start(records: Sequence[DamperRecord]) -> dict[str, float]:
    """The Spencer start (:func:`_start_from_data`) with every polynomial term 0: the linear law."""
    return {**dataclasses.asdict(_start_from_data(records)), **dict.fromkeys(POLY_ORDER, 0.0)}


def _law_scales(start: dict[str, float], u_max: float) -> dict[str, float]:
    """A u^k term's scale: the law's span over the drive range, (a + b·u_max)/u_maxᵏ."""
    u = max(u_max, 1e-9)
    out = {}
    for a, b, c, d in (("c0a", "c0b", "c0c", "c0d"), ("c1a", "c1b", "c1c", "c1d"),
                       ("alpha_a", "alpha_b", "alpha_c", "alpha_d")):
        span = start[a] + start[b] * u
        out[c], out[d] = span / u ** 2, span / u ** 3
    return out


_ETA_HELD = "no command change inside a record: the voltage filter's rate is not seen"
_SLOPE_HELD = "one command level only: the voltage slopes are not seen"

# One entry per model ``--model`` offers; Spencer's is fit_spencer (its docstring).
FIT_MODELS: dict[str, FitModel] = {
    SPENCER: FitModel(SPENCER, FITTED, (), _SLOPES, {
        "A": "α, A, β, γ give the same force up to one scale: A is held at Spencer et al.'s 301",
        "n": "n = 2: the closed-form Bouc–Wen map (docs/model.md §3.5)"}, "x0",
        lambda records: dataclasses.asdict(_start_from_data(records))),
    "bingham": FitModel("bingham", ("fc_a", "fc_b", "c0a", "c0b", "eps", "eta"), (), ("fc_b", "c0b"), {},
                        "f0", _bingham_start),
    "kwok-tanh": FitModel("kwok-tanh", ("c_a", "c_b", "k_a", "alpha_a", "alpha_b", "beta", "delta", "eta"),
                          ("k_b",), ("c_b", "k_b", "alpha_b"), {
        "x_eps": "the smoothing of sgn(x) (x_eps → 0 is the published form): held at 1 % of the "
                 "stroke; the few samples near x = 0 do not tell it"}, "f0", _kwok_start),
    "bouc-wen": FitModel("bouc-wen", ("c0a", "c0b", "k0", "alpha_a", "alpha_b", "gamma", "beta", "eta"), (),
                         ("c0b", "alpha_b"), {
        "A": "α, A, β, γ give the same force up to one scale (z scales by it): A is held at 301",
        "n": "n = 2: the exact map (docs/model.md §3.11); another n is a choice of the model, not a fit"},
                         "x0", _bouc_wen_start),
    **{name: FitModel(name, FITTED, terms, _SLOPES + terms, {
        "A": "α, A, β, γ give the same force up to one scale: A is held at Spencer et al.'s 301",
        "n": "n = 2: the closed-form Bouc–Wen map (docs/model.md §3.5)"}, "x0", _spencer_law_start, _law_scales)
       for name, terms in (("spencer-quadratic", ("c0c", "c1c", "alpha_c")),
                           ("spencer-cubic", ("c0c", "c1c", "alpha_c", "c0d", "c1d", "alpha_d")))},
}


def fit_damper(model: str, records: Sequence[DamperRecord], validate: Sequence[DamperRecord] = (),
               seed: int = 0, starts: int = STARTS, progress: Callable[[str], None] | None = None,
               max_residual_ratio: float | None = MAX_RESIDUAL_RATIO) -> DamperFit:
    """Identify a damper of ``model`` (:data:`FIT_MODELS`) from ``records``; FitError in one line.

    A fit whose :func:`residual_ratio` on ``records`` is above ``max_residual_ratio`` (None: no
    limit) raises :class:`FitExplainsNothing`: it explains next to nothing of the force.
    """
    if model == SPENCER:
        fit = fit_spencer(records, validate, seed=seed, starts=starts, progress=progress)
    elif model not in FIT_MODELS:
        raise FitError(f"no fit for damper model {model!r} (models: {', '.join(FIT_MODELS)})")
    else:
        fit = fit_library_model(FIT_MODELS[model], records, validate, seed, starts, progress)
    ratio = residual_ratio(fit, records)
    if max_residual_ratio is not None and not ratio <= max_residual_ratio:
        raise FitExplainsNothing(fit.nrmse_train, ratio, max_residual_ratio)
    return fit


def residual_ratio(fit: DamperFit, records: Sequence[DamperRecord]) -> float:
    """rms(F_model − F)/std(F) over all samples of the training ``records``: the fit's residual
    against the best constant force's (1: the fit explains nothing; 1 − ratio² is the share of
    the force's variance about its mean that it explains). From the fit's NRMSE, whose reference
    is rms(F): ratio = NRMSE·rms(F)/std(F)."""
    f = np.concatenate([r.force for r in records])
    spread = float(np.std(f))
    return float(fit.nrmse_train * math.sqrt(np.mean(f ** 2)) / spread) if spread > 0 else math.inf


class _Coordinates:
    """θ ↔ the model's parameters: log for ``log`` keys, value/scale for ``linear`` ones; the
    offset key is 0 in every trial (its force is the mean residual)."""

    def __init__(self, fm: FitModel, start: dict[str, float], free: list[str], drive: str = "voltage",
                 u_max: float = 1.0) -> None:
        self.fm, self.start, self.free = fm, start, free
        self.drive, self.u_max = drive, u_max
        size = max(abs(v) for k, v in start.items() if k not in (fm.offset, "eta", "i_max"))
        named = fm.scales(start, u_max) if fm.scales is not None else {}
        self.scale = {k: abs(start[k]) or named.get(k, 1e-3 * size) for k in fm.linear}

    def theta(self, values: dict[str, float]) -> np.ndarray:
        return np.array([math.log(values[k]) if k in self.fm.log else values[k] / self.scale[k]
                         for k in self.free])

    def values(self, theta: np.ndarray) -> dict[str, float]:
        out = dict(self.start, **{self.fm.offset: 0.0})
        for k, t in zip(self.free, theta):
            out[k] = float(math.exp(t)) if k in self.fm.log else float(t) * self.scale[k]
        return out

    def params(self, values: dict[str, float]) -> DamperModelParams:
        keys = [k.name for k in model_keys(MODELS[self.fm.name], self.drive)]
        return DamperModelParams(self.fm.name, self.drive, tuple((k, float(values[k])) for k in keys))

    def infeasible(self, values: dict[str, float]) -> bool:
        """Whether a polynomial law of ``values`` turns negative over the records' drive range."""
        return self.fm.name in SPENCER_LAWS and bool(law_problem(values, self.u_max))


def fit_library_model(fm: FitModel, records: Sequence[DamperRecord], validate: Sequence[DamperRecord] = (),
                      seed: int = 0, starts: int = STARTS,
                      progress: Callable[[str], None] | None = None) -> DamperFit:
    """A library model identified as :func:`fit_spencer` identifies Spencer's (module docstring):
    the same global stage (the data's start and seeded random ones, ×e^±1 in log space, ±1 of
    its scale for a linear parameter), continuation and refinement; the force offset
    (``fm.offset``) in closed form."""
    began = time.perf_counter()
    if not records:
        raise FitError("no training record given")
    kinds = {r.command_kind for r in records + list(validate)}
    if len(kinds) != 1:
        raise FitError("the records mix a command voltage (column v) and a current (column i); "
                       "give every record in one unit")
    drive = _DRIVE_OF[kinds.pop()]
    u_max = float(max(np.max(r.command) for r in records))
    start = dict(fm.start(records), eta=100.0)
    if drive == "current":
        if not u_max > 0.0:
            raise FitError("every recorded current is 0 A: the driver's i_max (the current at the "
                           "full command) is not seen")
        start["i_max"] = u_max  # the linear driver i = v·i_max/Vmax reaches the largest recorded current
    held = [k for k in _held(records) if k == "eta" or k in fm.slopes]
    levels = np.unique(np.concatenate([r.levels for r in records])).size
    held += [k for k in fm.linear if k in POLY_ORDER and k not in held
             and levels < (3 if k.endswith("c") else 4)]  # u² needs three levels, u³ four
    free = [k for k in (*fm.log, *fm.linear) if k not in held]
    co = _Coordinates(fm, start, free, drive, u_max)
    search = [r.decimated(max(1, int(round(1.0 / (r.dt * SEARCH_RATE_HZ))))) for r in records]
    rng = np.random.default_rng(seed)
    best = None
    for n in range(starts):
        theta0 = co.theta(start) + (0.0 if n == 0 else rng.uniform(-_SPREAD, _SPREAD, len(free)))
        sol = _local_model(theta0, co, search, SEARCH_ITERATIONS, SEARCH_SUBSTEP)
        if progress:
            progress(f"start {n + 1}/{starts}: NRMSE {math.sqrt(2 * sol.cost):.4f}")
        if best is None or sol.cost < best.cost:
            best = sol
    best = _local_model(best.x, co, search, CONTINUE_ITERATIONS, SEARCH_SUBSTEP)
    if progress:
        progress(f"best start continued: NRMSE {math.sqrt(2 * best.cost):.4f}")
    final = _local_model(best.x, co, records, REFINE_ITERATIONS, _MAX_SUBSTEP)
    if not np.isfinite(final.cost):
        raise FitError("the fit did not converge: the simulated force is not finite at the optimum")
    values = co.values(final.x)
    res0 = np.concatenate([simulate_record(co.params(values), r) - r.force for r in records])
    rest = -float(np.mean(res0))  # the force at rest that takes the mean residual
    stiffness = "k1" if fm.name in SPENCER_LAWS else "k0"  # F ∋ −k·x0 (Spencer: k1, Eq. 10)
    values[fm.offset] = rest if fm.offset == "f0" else -rest / values[stiffness]
    params = co.params(values)
    res = np.concatenate([simulate_record(params, r) - r.force for r in records])
    sd = _uncertainty(final, free, res.size)  # expm1 of the log-space σ; for linear keys see below
    for k, t in zip(free, final.x):
        if k in fm.linear and math.isfinite(sd[k]):
            sd[k] = float(math.log1p(sd[k]) * co.scale[k] / max(abs(t * co.scale[k]), 1e-300))
    return DamperFit(params, nrmse(params, records), nrmse(params, validate), float(np.max(np.abs(res))),
                     sd, tuple(held), bool(final.success), starts, time.perf_counter() - began)


def _local_model(theta0, co: _Coordinates, records, max_nfev, substep):
    scale = math.sqrt(_energy(records))

    def residual(theta):
        values = co.values(theta)
        if co.infeasible(values):  # a law negative in range is not a damper: a bad trial
            return np.full(sum(r.x.size for r in records), 1e3)
        p = co.params(values)
        res = np.concatenate([simulate_record(p, r, substep) - r.force for r in records])
        res = (res - np.mean(res)) / scale  # the offset at its best: the mean residual
        return np.where(np.isfinite(res), res, 1e3)

    lb, ub = theta0 - 6.0, theta0 + 6.0
    return least_squares(residual, np.clip(theta0, lb + 1e-9, ub - 1e-9), bounds=(lb, ub), method="trf",
                         x_scale=1.0, diff_step=1e-4, max_nfev=max_nfev, xtol=1e-10, ftol=1e-12)
