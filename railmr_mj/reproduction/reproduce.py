"""``railmr reproduce``: Table 3, Figures 4–10 and the paper's claims, with an investigation.

What it runs (SI units throughout):

1. **Calibration** (the one calibrated quantity). Random input is the FRA class 6 spectrum
   ("fra6", :mod:`railmr_mj.model.track`; independent vertical profile and cross-level, wavelengths
   1–200 m). Its level is set so that the Passive car-body vertical RMS, averaged over this
   run's seeds, is the paper's 6.9e-3 m/s² (:data:`railmr_mj.reproduction.paper_table3.TARGET_VERTICAL`):
   the analytic engine's passive runs at level 1 give the mean RMS, and as the passive model
   is linear in the level one scaling hits the target exactly.
   The exact ensemble level from the spectral integral (:func:`investigation.spectral_rms`) is
   reported beside it.
2. **Table 3** on the chosen engine: Passive, Passive Off, Passive On, Semiactive (the paper's
   LQG exactly, registry ``semiactive``) and further controller rows (``semiactive-kf``:
   correlated-noise Kalman filter; ``semiactive-comfort``: acceleration-weighted LQG), over
   several seeds; mean and spread (standard deviation over seeds).
3. **Periodic input** (Equations 24–25): one run per row.
4. **Claims** (:mod:`railmr_mj.reproduction.claims`) and the **investigation** (:mod:`railmr_mj.reproduction.investigation`,
   analytic engine, first seed): estimator vs truth, observability, closed-loop damping, input
   level, force sizes, ideal devices; on the table's engine, the estimator started at the true
   initial state instead of x̂ = 0; the two readings of the wheelset input (spectral).
5. Files: ``table3.json``, ``table3.md``, ``figures/*.png``, ``report.md``, ``results.json``
   (every number of the report), ``manifest.json``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from controllers.comfort_lqg import ComfortLQGController, comfort_gain
from controllers.lqg import LQGController, lqr_gain, paper_weights
from controllers.registry import CONTROL_DT, ModeEntry
from railmr_mj.analysis import metrics as mt
from railmr_mj.apps.manifest import manifest
from railmr_mj.model.analytic import build_matrices, passenger_matrix, state_space
from railmr_mj.model.params import Params, default_params
from railmr_mj.model.track import periodic_profile, random_track_for_run
from railmr_mj.reproduction import claims as cl
from railmr_mj.reproduction import figures as fg
from railmr_mj.reproduction import investigation as inv
from railmr_mj.reproduction import report
from railmr_mj.reproduction.damper_demo import figure4_demo
from railmr_mj.reproduction.paper_table3 import PAPER_ROWS, TARGET_VERTICAL
from railmr_mj.reproduction.rows import (
    controlled_rows,
    make_row_controller,
    mode_of_row,
    reproduction_rows,
    row_keys,
)
from railmr_mj.sim.scenario import Scenario
from railmr_mj.sim.simulate import simulate
from railmr_mj.vocabulary import TABLE3_KEYS

__all__ = ["reproduce", "Settings", "QUICK", "FULL", "PAPER_ROWS", "BEST_ROW", "TARGET_VERTICAL",
           "make_row_controller", "reproduction_rows"]

# TARGET_VERTICAL (m/s², the Passive car-body vertical RMS of Table 3: the calibration) comes
# from paper_table3, the one place the paper's numbers are typed; CONTROL_DT (s) from the
# controller registry.


@dataclass(frozen=True)
class Settings:
    """Run sizes. Times in s; ``sweep_levels`` are multiples of the calibrated level."""

    seeds: tuple[int, ...]
    duration: float
    periodic_duration: float
    sweep_levels: tuple[float, ...]
    sweep_duration: float
    t_start: float = 1.0
    dt: float = 5e-4
    spectrum: str = "fra6"
    figures: bool = True
    investigation: bool = True


QUICK = Settings(seeds=(1, 2), duration=8.0, periodic_duration=5.0, sweep_levels=(1.0, 3.0, 10.0),
                 sweep_duration=6.0)
FULL = Settings(seeds=(1, 2, 3, 4, 5), duration=20.0, periodic_duration=10.0,
                sweep_levels=(1.0, 2.0, 5.0, 10.0), sweep_duration=20.0)

# The rows of Table 3 are the registry's modes with reproduction=True (rows.reproduction_rows);
# PAPER_ROWS (paper_table3) are the four the paper reports.
BEST_ROW = "semiactive_comfort"


class _Log:
    def __init__(self, enabled: bool) -> None:
        self.enabled, self.t0 = enabled, time.perf_counter()

    def __call__(self, msg: str) -> None:
        if self.enabled:
            print(f"[reproduce {time.perf_counter() - self.t0:6.1f} s] {msg}", file=sys.stderr, flush=True)


def _run(params: Params, profile, duration: float, engine: str, dt: float,
         mode: str = "controlled", controller=None):
    sc = Scenario(params=params, profile=profile, duration=duration, mode=mode,
                  controller=controller, dt=dt)
    return simulate(sc, engine=engine)


def _run_row(params: Params, entry: ModeEntry, profile, duration: float, engine: str, dt: float):
    """One run of a Table 3 row: its registry mode, with a fresh controller if it has one."""
    controller = make_row_controller(entry.name, params) if entry.factory is not None else None
    return _run(params, profile, duration, engine, dt, entry.scenario_mode, controller)


def _summary(res, params: Params, t_start: float) -> dict:
    """RMS table, power, infeasibility and force sizes of one run."""
    w = res.window(t_start)
    rate = res.deflection_rate[w]
    out = {"rms": mt.rms_table(res, t_start), "wall_time_s": res.wall_time,
           "rate_rms": float(np.sqrt(np.mean(rate**2))),
           "deflection_rms": float(np.sqrt(np.mean(res.deflection[w] ** 2)))}
    if res.mode == "passive":
        fv = mt.viscous_force(rate, params.vehicle.csz)
        out.update(force_rms=float(np.sqrt(np.mean(fv**2))), power=np.mean(fv * rate, axis=0).tolist(),
                   infeasible=mt.infeasible_share(fv, rate), mr=False)
    else:
        fd = res.force_desired[w]
        own = not np.all(np.isfinite(fd))
        out.update(force_rms=float(np.sqrt(np.mean(res.force[w] ** 2))),
                   power=mt.mean_damper_power(res, t_start).tolist(),
                   infeasible=mt.infeasible_share(res.force[w] if own else fd, rate), mr=True,
                   infeasible_of="own force" if own else "desired force")
        if not own:
            out["desired_rms"] = float(np.sqrt(np.mean(fd**2)))
            out["mean_voltage"] = float(np.mean(res.voltage_command[w]))
    return out


def _psds(res, t_start: float) -> tuple[np.ndarray, dict]:
    sig = mt.signals(res, t_start)
    f, pxx = mt.psd(np.column_stack([sig[k] for k in TABLE3_KEYS]), res.dt)
    return f, {k: pxx[:, i] for i, k in enumerate(TABLE3_KEYS)}


def _calibrate(params: Params, s: Settings, log) -> dict:
    rms1 = []
    for seed in s.seeds:
        prof = random_track_for_run(s.spectrum, s.duration, params.vehicle, seed=seed, level=1.0)
        rms1.append(mt.rms_table(_run(params, prof, s.duration, "analytic", s.dt, "passive"),
                                 s.t_start)["vertical"])
    level = TARGET_VERTICAL / float(np.mean(rms1))
    spectral = inv.calibrated_level_spectral(params, TARGET_VERTICAL, s.spectrum)
    log(f"calibrated {s.spectrum} level {level:.5f} (spectral ensemble level {spectral:.5f})")
    return {"spectrum": s.spectrum, "level": level, "level_spectral": spectral,
            "target_vertical": TARGET_VERTICAL, "method": "analytic passive runs, same seeds and "
            "durations, mean over seeds, linear scaling",
            "passive_vertical_at_level_1": [float(v) for v in rms1]}


def _random_table(params: Params, s: Settings, level: float, engine: str, log) -> dict:
    rows = reproduction_rows()
    per_seed: dict[str, list] = {e.row: [] for e in rows}
    keep: dict[str, object] = {}
    psd_sum: dict[str, list] = {}
    for n, seed in enumerate(s.seeds):
        prof = random_track_for_run(s.spectrum, s.duration, params.vehicle, seed=seed, level=level)
        for e in rows:
            key = e.row
            res = _run_row(params, e, prof, s.duration, engine, s.dt)
            per_seed[key].append(_summary(res, params, s.t_start))
            f, p = _psds(res, s.t_start)
            if key in psd_sum:
                psd_sum[key][1] = {k: psd_sum[key][1][k] + p[k] for k in p}
            else:
                psd_sum[key] = [f, p]
            if n == 0:
                keep[key] = res
        log(f"random seed {seed}: {len(rows)} rows done")
    psds = {k: (f, {q: v / len(s.seeds) for q, v in p.items()}) for k, (f, p) in psd_sum.items()}
    rms, spread = {}, {}
    for key in per_seed:
        rms[key], spread[key] = mt.mean_and_spread([r["rms"] for r in per_seed[key]])
    return {"per_seed": per_seed, "rms": rms, "spread": spread, "results": keep, "psds": psds}


def _periodic(params: Params, s: Settings, engine: str, log) -> dict:
    prof = periodic_profile(params.periodic_track)
    out, keep = {}, {}
    for e in reproduction_rows():
        res = _run_row(params, e, prof, s.periodic_duration, engine, s.dt)
        out[e.row] = _summary(res, params, s.t_start)
        keep[e.row] = res
    log("periodic input: done")
    return {"summary": out, "rms": {k: v["rms"] for k, v in out.items()}, "results": keep,
            "profile": prof.description}


# --------------------------------------------------------------------------------------------
# Investigation (analytic engine, first seed)
# --------------------------------------------------------------------------------------------

def _investigate(params: Params, s: Settings, level: float, level_spectral: float, periodic: dict,
                log) -> dict:
    seed, dur, eng = s.seeds[0], s.sweep_duration, "analytic"
    ss = state_space(build_matrices(params, "mr"))
    K_paper = lqr_gain(ss, *paper_weights()[:2])
    K_comfort = comfort_gain(ss, passenger_matrix(params))
    out: dict = {"engine": eng, "seed": seed, "duration": dur}

    # Level sweep: Off / On / controllers / true-state LQG at multiples of the calibrated level.
    sweep_rows = row_keys()
    sweep = {"levels": list(s.sweep_levels), "rms": {}, "summary": {}}
    base: dict = {}
    for m in s.sweep_levels:
        prof = random_track_for_run(s.spectrum, dur, params.vehicle, seed=seed, level=m * level)
        runs = {}
        for e in reproduction_rows():
            runs[e.row] = _run_row(params, e, prof, dur, eng, s.dt)
        for key, cls in (("true-state LQG (paper weights)", LQGController),
                         ("true-state LQG (comfort weights)", ComfortLQGController)):
            oc = inv.OracleLQG(cls, params, prof, dur, s.dt)
            runs[key] = _run(params, prof, dur, eng, s.dt, controller=oc)
        for key, res in runs.items():
            sm = _summary(res, params, s.t_start)
            sweep["rms"].setdefault(key, []).append(sm["rms"])
            sweep["summary"].setdefault(key, []).append(
                {k: sm.get(k) for k in ("force_rms", "rate_rms", "desired_rms", "infeasible")})
        if m == s.sweep_levels[0]:
            base = {"profile": prof, "runs": runs}
        log(f"investigation: level ×{m:g} done")
    out["level_sweep"] = sweep

    runs, prof = base["runs"], base["profile"]
    # Estimator against the true state (replayed on the loop's own inputs).
    tracks = {}
    for key, name in (("semiactive", "paper Kalman filter (Rf = I, H w ignored)"),
                      ("semiactive_kf", "correlated-noise Kalman filter")):
        ctrl = make_row_controller(mode_of_row(key).name, params)
        tracks[name] = inv.estimator_tracking(runs[key], ctrl, s.t_start)
    out["estimator"] = {k: {"groups": v["groups"], "rel_error": v["rel_error"]} for k, v in tracks.items()}
    out["feedthrough"] = inv.feedthrough_share(runs["passive"], prof, params, s.t_start)
    out["observability"] = inv.observability(params)

    # What the weights do.
    c_on = runs["passive_on"]
    w = c_on.window(s.t_start)
    c_eff = {key: float(np.sqrt(np.mean(runs[key].force[w] ** 2)) /
                        np.sqrt(np.mean(runs[key].deflection_rate[w] ** 2)))
             for key in ("passive_off", "passive_on")}
    out["effective_damping"] = c_eff
    out["modes"] = {
        "passive (csz = 80 kN·s/m)": inv.closed_loop_modes(params, None, "passive"),
        "MR frame, no damper (csz = 0)": inv.closed_loop_modes(params, None, "mr"),
        f"viscous c = {c_eff['passive_on'] / 1e3:.1f} kN·s/m (≈ Passive On)":
            inv.closed_loop_modes(params.replace("vehicle", csz=c_eff["passive_on"]), None, "passive"),
        "paper LQR (ideal actuator)": inv.closed_loop_modes(params, K_paper),
        "comfort LQR (ideal actuator)": inv.closed_loop_modes(params, K_comfort),
    }

    # Force sizes and the damper's range at the calibrated level.
    out["forces"] = {key: {"force_rms": sweep["summary"][key][0]["force_rms"],
                           "rate_rms": sweep["summary"][key][0]["rate_rms"],
                           "desired_rms": sweep["summary"][key][0]["desired_rms"]}
                     for key in sweep_rows}
    out["envelope"] = {}
    for key in controlled_rows():
        env = inv.damper_envelope(runs[key], params, s.t_start)
        out["envelope"][key] = {k: v for k, v in env.items() if not isinstance(v, np.ndarray)}
    rates = np.geomspace(3e-4, 0.5, 14)
    eq = inv.equivalent_damping(params, rates, dt=2e-4, cycles=2)
    out["equivalent_damping"] = {k: np.asarray(v).tolist() for k, v in eq.items()}

    # Ideal devices with the same gains, true state: what a force of this size could do.
    # Reference: the same profile's Passive On and real comfort row (time domain).
    ideal = {"reference Passive On (same track)": sweep["rms"]["passive_on"][0],
             "real damper, comfort LQG (same track)": sweep["rms"]["semiactive_comfort"][0]}
    for gname, K in (("paper LQR", K_paper), ("comfort LQR", K_comfort)):
        for law, lo, hi, label in (("active", 0, math.inf, "ideal actuator"),
                                   ("semiactive", 0, math.inf, "ideal semiactive (0 N when off)"),
                                   ("band", 0.0, c_eff["passive_on"], "semiactive band 0 … c_On"),
                                   ("band", c_eff["passive_off"], c_eff["passive_on"],
                                    "semiactive band c_Off … c_On")):
            ideal[f"{gname}, {label}"] = inv.force_law_run(params, prof, dur, K, law, lo, hi,
                                                           t_start=s.t_start)
    out["ideal_devices"] = ideal
    # Exact ensemble values (spectral, at the ensemble-calibrated level): ideal actuators against
    # the viscous c_On dashpot.
    ls = level_spectral
    spec = {"viscous c_On dashpot (≈ Passive On)": inv.spectral_rms(
        params.replace("vehicle", csz=c_eff["passive_on"]), s.spectrum, ls, "passive")}
    for gname, K in (("paper LQR", K_paper), ("comfort LQR", K_comfort)):
        spec[f"{gname}, ideal actuator"] = inv.spectral_rms(params, s.spectrum, ls, "mr", K)
    out["ideal_spectral"] = spec
    # No viscous secondary damper of any size gives the paper's Passive On (ensemble values).
    cs = [5e3, 1e4, 2e4, 3e4, 4e4, 6e4, 8e4, 1.2e5, 2e5]
    vs = [inv.spectral_rms(params.replace("vehicle", csz=c), s.spectrum, ls, "passive",
                           n_freq=1500) for c in cs]
    out["viscous_sweep"] = {"csz": cs, "rms": vs}
    out["_tracks"] = tracks
    out["_eq"] = eq
    out["_marks"] = {
        "Passive On, calibrated level (√2·RMS)": math.sqrt(2) * sweep["summary"]["passive_on"][0]["rate_rms"],
        f"Passive On, ×{s.sweep_levels[-1]:g} level": math.sqrt(2) * sweep["summary"]["passive_on"][-1]["rate_rms"],
        "Passive On, periodic input": math.sqrt(2) * periodic["summary"]["passive_on"]["rate_rms"],
    }
    log("investigation: diagnostics done")
    return out


def _initial_estimate(params: Params, s: Settings, level: float, engine: str, per: dict,
                      rnd: dict, log) -> dict:
    """x̂(0) = 0 (the controllers as built) against x̂(0) = the plant's true x(0), on the table's
    engine, paired with the table's own runs (periodic input, and the first random seed)."""
    ctrl_rows = [(e.row, e.name) for e in reproduction_rows() if e.factory is not None]
    prof_p = periodic_profile(params.periodic_track)
    prof_r = random_track_for_run(s.spectrum, s.duration, params.vehicle, seed=s.seeds[0], level=level)
    x0 = {"periodic": inv.true_initial_state(params, prof_p),
          "random": inv.true_initial_state(params, prof_r)}
    out: dict = {"engine": engine, "seed": s.seeds[0], "x0_periodic": x0["periodic"].tolist(),
                 "x0_random_max": float(np.max(np.abs(x0["random"]))), "durations_s":
                 {"periodic": s.periodic_duration, "random": s.duration},
                 "periodic": {}, "random": {}, "time_constants_s": {}}
    cases = [("periodic", prof_p, s.periodic_duration, per["rms"])]
    if np.any(x0["random"] != 0):  # the random track fades in from 0: then x(0) = 0 = x̂(0)
        cases.append(("random", prof_r, s.duration, {k: v[0]["rms"] for k, v in rnd["per_seed"].items()}))
    for key, ctrl in ctrl_rows:
        out["time_constants_s"][key] = inv.estimator_time_constants(make_row_controller(ctrl, params))
        for inp, prof, dur, refs in cases:
            ref = refs[key]
            c = inv.InitialEstimate(make_row_controller(ctrl, params), x0[inp])
            rms = mt.rms_table(_run(params, prof, dur, engine, s.dt, controller=c),
                               s.t_start)
            change = {k: 100.0 * (rms[k] / ref[k] - 1.0) for k in TABLE3_KEYS}
            if inp == "periodic":
                change["roll"] = None  # roll ≡ 0 up to round-off (z_r = z_l): no meaningful ratio
            out[inp][key] = {"rms_x0_zero": ref, "rms_x0_true": rms, "change_pct": change}
    # Claim 7 (periodic: Semiactive about 50 % below Passive On) with the true initial estimate.
    claim7 = {}
    for key, _ in ctrl_rows:
        cid = f"periodic-{key}-half-of-on"
        before = next(c for c in cl.periodic_claims(per["rms"], key) if c["id"] == cid)
        after = next(c for c in cl.periodic_claims(
            {**per["rms"], key: out["periodic"][key]["rms_x0_true"]}, key) if c["id"] == cid)
        claim7[key] = {"id": cid, "status_x0_zero": before["status"], "status_x0_true": after["status"],
                       "reductions_x0_zero": before["numbers"]["reductions"],
                       "reductions_x0_true": after["numbers"]["reductions"]}
    out["claim7"] = claim7
    log("investigation: initial estimate done")
    return out


# --------------------------------------------------------------------------------------------

def _figures(out: Path, rnd: dict, per: dict, demo: dict, invest: dict | None) -> list[str]:
    d = out / "figures"
    four = {k: rnd["psds"][k] for k in PAPER_ROWS}
    four_best = {**four, BEST_ROW: rnd["psds"][BEST_ROW]}
    res4 = {k: rnd["results"][k] for k in PAPER_ROWS}
    files = [
        fg.figure4(demo, d / "fig4_damper_controller.png"),
        fg.figure_psd_carbody(four_best, d / "fig5_psd_carbody.png"),
        fg.figure_passenger(four_best, res4, "fr", d / "fig6_passenger_fr.png", fig_no=6),
        fg.figure_passenger(four_best, res4, "rl", d / "fig7_passenger_rl.png", fig_no=7),
        fg.figure_force_voltage({k: rnd["results"][k] for k in ("semiactive", BEST_ROW)},
                                d / "fig8_force_voltage_random.png",
                                "Figure 8 — damper lr (MRD_szlr), random input"),
        fg.figure_periodic_carbody({k: per["results"][k] for k in (*PAPER_ROWS, BEST_ROW)},
                                   d / "fig9_periodic_carbody.png"),
        fg.figure_force_voltage({k: per["results"][k] for k in ("semiactive", BEST_ROW)},
                                d / "fig10_force_voltage_periodic.png",
                                "Figure 10 — damper lr (MRD_szlr), periodic input"),
    ]
    if invest is not None:
        files += [
            fg.figure_level_sweep(invest["level_sweep"], d / "figA_level_sweep.png"),
            fg.figure_damper_range(invest["_eq"], invest["_marks"], d / "figB_damper_range.png"),
            fg.figure_estimator(invest["_tracks"], d / "figC_estimator.png"),
        ]
    return [str(Path(f).relative_to(out)) for f in files]


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def reproduce(out: Path, engine: str = "mujoco", quick: bool = False, params: Params | None = None,
              progress: bool = True, settings: Settings | None = None) -> dict:
    """Reproduce Table 3 and Figures 4–10 of Liao & Wang (2003) and check the paper's claims.

    Parameters
    ----------
    out : Path
        Output directory (created): ``table3.json``, ``table3.md``, ``report.md``,
        ``results.json``, ``manifest.json``, ``figures/*.png``.
    engine : {"mujoco", "analytic"}
        Engine of the Table 3 and periodic runs. Calibration and the investigation always use
        the analytic engine (the true-state diagnostics need its exact discretisation).
    quick : bool
        :data:`QUICK` sizes (2 seeds × 8 s) instead of :data:`FULL` (5 seeds × 20 s).
    params : Params, optional
        Default: the paper's.
    progress : bool
        One line per stage on stderr.
    settings : Settings, optional
        Overrides ``quick`` (tests use tiny runs).

    Returns
    -------
    dict
        The table3 dict (``rms``, ``paper``, ``spread``; SI) plus ``claims`` (list of records
        with ``id``, ``claim``, ``status`` PASS/FAIL/REPORTED, ``evidence``), ``calibration``,
        ``periodic`` (RMS per row), ``best_row``, ``best_vs_on`` (%), ``wall_time_s``.
    """
    t0 = time.perf_counter()
    s = settings or (QUICK if quick else FULL)
    params = params or default_params()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = _Log(progress)
    log(f"engine {engine}, {len(s.seeds)} seeds × {s.duration:g} s ({'quick' if quick else 'full'})")

    cal = _calibrate(params, s, log)
    level = cal["level"]
    rnd = _random_table(params, s, level, engine, log)
    per = _periodic(params, s, engine, log)
    demo = figure4_demo(params)
    invest = (_investigate(params, s, level, cal["level_spectral"], per, log)
              if s.investigation else None)
    if invest is not None:
        invest["initial_estimate"] = _initial_estimate(params, s, level, engine, per, rnd, log)
        invest["wheelset_readings"] = inv.wheelset_readings(params, s.spectrum)
        invest["wheelset_dp_over_a"] = params.vehicle.dp / params.vehicle.a

    table3 = {"rms": rnd["rms"], "paper": cl.PAPER_RMS, "spread": rnd["spread"]}
    seeds_rms = {k: [r["rms"] for r in v] for k, v in rnd["per_seed"].items()}
    claims = cl.random_claims(rnd["rms"], seeds_rms, "semiactive")
    claims += cl.periodic_claims(per["rms"], "semiactive")
    power = {"random": {k: list(np.max([r["power"] for r in v], axis=0))
                        for k, v in rnd["per_seed"].items() if v[0]["mr"]},
             "periodic": {k: v["power"] for k, v in per["summary"].items() if v["mr"]}}
    infeas = {"random": {k: float(np.mean([r["infeasible"] for r in v]))
                         for k, v in rnd["per_seed"].items() if v[0]["mr"]},
              "periodic": {k: v["infeasible"] for k, v in per["summary"].items() if v["mr"]}}
    viscous = float(np.mean([r["infeasible"] for r in rnd["per_seed"]["passive"]]))
    claims += cl.energy_claims(power, infeas, viscous)
    claims.append(cl.figure4_claim(demo["rms_error"]))
    # The further rows against the same claims, for information.
    extra_claims = {row: cl.random_claims(rnd["rms"], seeds_rms, row) + cl.periodic_claims(per["rms"], row)
                    for row in controlled_rows() if row != "semiactive"}

    best_vs_on = {k: mt.reduction(rnd["rms"][BEST_ROW][k], rnd["rms"]["passive_on"][k])
                  for k in TABLE3_KEYS}
    log("claims checked")
    figs = _figures(out, rnd, per, demo, invest) if s.figures else []
    log(f"{len(figs)} figures written")

    wall = time.perf_counter() - t0
    results = {
        "settings": asdict(s), "engine": engine, "calibration": cal, "table3": table3,
        "per_seed": {k: [{kk: vv for kk, vv in r.items()} for r in v] for k, v in rnd["per_seed"].items()},
        "periodic": per["summary"], "periodic_profile": per["profile"],
        "claims": claims, "claims_further_rows": extra_claims, "claims_summary": cl.summary(claims),
        "best_row": BEST_ROW, "best_vs_on": best_vs_on, "figure4_rms_error": demo["rms_error"],
        "investigation": invest, "figures": figs, "wall_time_s": wall,
    }
    (out / "table3.json").write_text(json.dumps(_jsonable(table3), indent=2))
    (out / "table3.md").write_text(report.table3_markdown(table3, cal, engine, s))
    (out / "report.md").write_text(report.report_markdown(_jsonable(results)))
    (out / "results.json").write_text(json.dumps(_jsonable(results), indent=2))
    rows = row_keys()
    n_steps = int(round(s.duration / s.dt)) * len(s.seeds) * len(rows) + \
        int(round(s.periodic_duration / s.dt)) * len(rows)
    man = manifest({"command": "reproduce", "quick": quick, "rows": list(rows),
                    "seeds": list(s.seeds), "spectrum": s.spectrum, "level": level,
                    "level_spectral": cal["level_spectral"], "duration_s": s.duration,
                    "periodic_duration_s": s.periodic_duration, "control_dt_s": CONTROL_DT,
                    "settle_s": s.t_start, "investigation_engine": "analytic"},
                   engine=engine, params=params, seed=None, n_steps=n_steps, dt=s.dt,
                   command=None, wall_time=wall)
    (out / "manifest.json").write_text(json.dumps(_jsonable(man), indent=2))
    log(f"wrote {out} in {wall:.1f} s")
    return {**_jsonable(table3), "claims": _jsonable(claims), "calibration": cal,
            "periodic": _jsonable(per["rms"]), "best_row": BEST_ROW, "best_vs_on": best_vs_on,
            "wall_time_s": wall, "out": str(out)}
