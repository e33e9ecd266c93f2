"""Markdown of the reproduction: ``table3.md`` and ``report.md`` from the measured numbers.

One job: format. Every number comes from the :class:`~railmr_mj.reproduction.results.ReproductionResult`
of :func:`railmr_mj.reproduction.reproduce.reproduce`, read by attribute; sentences that interpret
a number are chosen by that number, never written in advance. Row labels are the mode
registry's (:mod:`railmr_mj.reproduction.rows`).
"""

from __future__ import annotations

from typing import Mapping

from railmr_mj.analysis.metrics import METRICS, reduction
from railmr_mj.model.params import DEFAULT_VEHICLE
from railmr_mj.reproduction.claims import MODEL_PROPERTY
from railmr_mj.reproduction.comfort_report import comfort_markdown
from railmr_mj.reproduction.damper_report import damper_section
from railmr_mj.reproduction.paper_table3 import PAPER_REDUCTIONS, PAPER_RMS, PAPER_ROWS
from railmr_mj.reproduction.results import (
    ACTUATOR,
    BAND_0_ON,
    BAND_OFF_ON,
    COMFORT_GAINS,
    IDEAL_SEMIACTIVE,
    ORACLE_COMFORT,
    PAPER_GAINS,
    Calibration,
    Claim,
    IdealDevices,
    InitialEstimateCheck,
    Investigation,
    ReproductionResult,
    Settings,
    Table3,
)
from railmr_mj.reproduction.rows import controlled_rows, row_label
from railmr_mj.vocabulary import PASSENGER_POINTS, TABLE3_KEYS, TABLE3_NAMES, TABLE3_UNITS

__all__ = ["table3_markdown", "reductions_markdown", "report_markdown"]


def _symbol(key: str) -> str:
    """Short table label of a Table 3 quantity: "vertical z̈c", …, "z̈fr"."""
    return f"z̈{key}" if key in PASSENGER_POINTS else TABLE3_NAMES[key].removeprefix("car-body ")


QTY = {k: f"{_symbol(k)} ({TABLE3_UNITS[k]})" for k in TABLE3_KEYS}
# The same labels for cells printed by _m (values ×1e3): the unit says 10⁻³.
QTY_MILLI = {k: f"{_symbol(k)} (10⁻³ {TABLE3_UNITS[k]})" for k in TABLE3_KEYS}
CAR_BODY = TABLE3_KEYS[:3]  # vertical, pitch, roll
SHOWN = CAR_BODY + (PASSENGER_POINTS[0], PASSENGER_POINTS[-1])  # + fr, rl (Figures 6–7)
PAPER_REFERENCES = ("passive", "passive_off", "passive_on")  # the paper's reductions are against these
_label = row_label


def _m(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else f"{1e3 * x:.{digits}f}"


def _pct(x: float) -> str:
    return f"{x:+.1f} %"


def _table_head(lead, columns) -> str:
    """Markdown table header: the ``lead`` column names (str or tuple), then ``columns``."""
    names = ((lead,) if isinstance(lead, str) else tuple(lead)) + tuple(columns)
    return "| " + " | ".join(names) + " |\n|" + "---|" * len(names)


# --------------------------------------------------------------------------------------------
# Table 3 (table3.md and the report's Table 3 section)
# --------------------------------------------------------------------------------------------

def reductions_markdown(rms: Mapping, row: str = "semiactive", paper: bool = True) -> str:
    """The 21 reductions (%) of ``row`` vs Passive, Off and On, ours (and the paper's)."""
    head = "| quantity | vs Passive | vs Passive Off | vs Passive On |\n|---|---|---|---|\n"
    lines = []
    for k in TABLE3_KEYS:
        cells = []
        for ref in PAPER_REFERENCES:
            ours = reduction(rms[row][k], rms[ref][k])
            cells.append(f"{ours:.1f} % (paper {PAPER_REDUCTIONS[ref][k]:.2f} %)" if paper
                         else f"{ours:.1f} %")
        lines.append(f"| {QTY[k]} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def _table3_cells(table3: Table3) -> str:
    rms, spread = table3.rms, table3.spread
    lines = []
    for k in TABLE3_KEYS:
        cells = []
        for r in PAPER_ROWS:
            ours, sd, pap = rms[r][k], spread[r][k], PAPER_RMS[r][k]
            cells.append(f"{_m(ours)} ± {_m(sd)} / {_m(pap)} (×{ours / pap:.2f})")
        lines.append(f"| {QTY[k]} | " + " | ".join(cells) + " |")
    return (_table_head("quantity (×10⁻³)", map(_label, PAPER_ROWS)) + "\n" + "\n".join(lines)
            + "\n")


def _further_rows(table3: Table3) -> str:
    rms, spread = table3.rms, table3.spread
    rows = [r for r in rms if r not in PAPER_ROWS]
    if not rows:
        return ""
    lines = [f"| {QTY[k]} | " + " | ".join(f"{_m(rms[r][k])} ± {_m(spread[r][k])}" for r in rows) + " |"
             for k in TABLE3_KEYS]
    return _table_head("quantity (×10⁻³)", map(_label, rows)) + "\n" + "\n".join(lines) + "\n"


def _metrics_table(table3: Table3) -> str:
    """Rows × every registered metric but the comfort group (its own table), in its unit."""
    rows = list(table3.metrics)
    names = [n for n in table3.metrics[rows[0]] if METRICS.get(n) is None or METRICS[n].group != "comfort"]
    lines = [f"| {n} ({table3.units.get(n, '?')}) | " +
             " | ".join(f"{table3.metrics[r][n]:.4g}" for r in rows) + " |" for n in names]
    return _table_head("metric", map(_label, rows)) + "\n" + "\n".join(lines) + "\n"


def comfort_inputs(r: ReproductionResult) -> dict[str, Mapping[str, Mapping[str, float]]]:
    """{input: {row: metrics}} for the comfort table: random (mean over seeds) and periodic."""
    return {"random": r.table3.metrics, "periodic": r.periodic.metrics}


def _on_vehicle(s: Settings) -> str:
    """The title's tail: which vehicle, when it is not the paper's (the paper's own numbers
    beside ours are then those of another vehicle)."""
    return "" if s.vehicle == DEFAULT_VEHICLE else f", vehicle {s.vehicle}"


def table3_markdown(table3: Table3, calibration: Calibration, engine: str, settings: Settings,
                    comfort: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None) -> str:
    """``table3.md``: every cell ours vs paper with the ratio, the 21 reductions, and the
    ride-comfort table of ``comfort`` ({input: {row: metrics}}, :func:`comfort_inputs`)."""
    s, cal = settings, calibration
    txt = [
        "# Table 3 — car-body RMS acceleration, random input" + _on_vehicle(s) + "\n",
        f"Vehicle **{s.vehicle}**, engine **{engine}**; {len(s.seeds)} seeds × {s.duration:g} s (RMS from t = {s.t_start:g} s), "
        f"track **{cal.spectrum}** (FRA class 6, independent vertical profile and "
        f"cross-level) at level **{cal.level:.5f}**, calibrated so that the Passive "
        f"car-body vertical RMS is {1e3 * cal.target_vertical:.1f}e-3 m/s² "
        f"(analytic passive runs, linear scaling; the exact spectral-integral level is "
        f"{cal.level_spectral:.5f}).\n",
        "Cells: ours (mean ± standard deviation over seeds) / paper (ratio ours/paper), in 10⁻³ "
        "m/s² or 10⁻³ rad/s².\n",
        _table3_cells(table3),
        "\n## Further controller rows (ours only)\n",
        _further_rows(table3),
        "\n## Reductions of Semiactive (paper-exact LQG), % — ours (paper)\n",
        reductions_markdown(table3.rms, "semiactive"),
    ]
    comfort_table = comfort_markdown(comfort or {"random": table3.metrics})
    if comfort_table:
        txt += ["\n## Ride comfort of the same runs (ours only)\n", comfort_table]
    if table3.metrics:
        txt += ["\n## Every registered metric (mean over seeds, ours only)\n",
                _metrics_table(table3)]
    for row in table3.rms:
        if row not in PAPER_ROWS:
            txt += [f"\n## Reductions of {_label(row)}, % (for information; paper's Semiactive in brackets)\n",
                    reductions_markdown(table3.rms, row)]
    return "\n".join(txt)


# --------------------------------------------------------------------------------------------
# report.md: claims, periodic input, figures
# --------------------------------------------------------------------------------------------

def _claims_table(claims: tuple[Claim, ...]) -> str:
    lines = ["| # | claim | kind | result | evidence |", "|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        kind = c.kind
        if kind == MODEL_PROPERTY:
            kind = f"**model property** — not a reproduction: {c.note}"
        lines.append(f"| {i} | {c.claim} | {kind} | **{c.status}** | {c.evidence} |")
    return "\n".join(lines) + "\n"


def _further_claims(row: str, claims: list[Claim]) -> str:
    """One sentence: the paper's claims checked on a further controller row."""
    paper = [c for c in claims if c.kind != MODEL_PROPERTY]
    n_pass = sum(c.status == "PASS" for c in paper)
    return (f"\nThe same claims for **{_label(row)}**: {n_pass}/{len(paper)} paper claims pass — "
            + "; ".join(f"{c.id}: {c.status}" + (" (model property)" if c.kind == MODEL_PROPERTY else "")
                        for c in claims) + ".\n")


def _periodic_table(per: Mapping) -> str:
    lines = ["| row | " + " | ".join(QTY_MILLI[k] for k in SHOWN) + " | MR force RMS (N) | mean power (W) |",
             "|---|" + "---|" * (len(SHOWN) + 2)]
    for row, v in per.items():
        pw = sum(v.power) if v.mr else None
        lines.append(f"| {_label(row)} | " + " | ".join(_m(v.rms[k], 2) for k in SHOWN)
                     + f" | {v.force_rms:.0f}{'' if v.mr else ' (viscous csz·δ̇)'} | "
                     + ("–" if pw is None else f"{pw:.1f}") + " |")
    return "\n".join(lines) + "\n"


def _model_property_sentence(cs: Mapping) -> str:
    mp = cs.get("model_properties")
    if not mp or not (mp["PASS"] + mp["FAIL"]):
        return ""
    return (f"Also {mp['PASS'] + mp['FAIL']} **model properties** ({mp['PASS']} PASS, {mp['FAIL']} "
            "FAIL): statements that follow from the model whatever the data (periodic roll ≡ 0 on a "
            "symmetric vehicle with z_r = z_l; a passive Spencer damper cannot inject energy). They "
            "check the implementation and are not counted as reproductions.")


def _figure_list(figure4_rms_error: Mapping[str, float]) -> list[str]:
    return [
        "\n## Figures\n",
        "| file | content |\n|---|---|",
        "| figures/fig4_damper_controller.png | Figure 4: Eq. 20 damper controller vs Passive Off/On "
        f"(RMS errors {', '.join(f'{k} {v:.0f} N' for k, v in figure4_rms_error.items())}) |",
        "| figures/fig5_psd_carbody.png | Figure 5: PSD of car-body vertical, pitch, roll (random; "
        "Welch, one-sided, (m/s²)²/Hz or (rad/s²)²/Hz, averaged over seeds) |",
        "| figures/fig6_passenger_fr.png | Figure 6: PSD and time history of z̈fr |",
        "| figures/fig7_passenger_rl.png | Figure 7: PSD and time history of z̈rl |",
        "| figures/fig8_force_voltage_random.png | Figure 8: damper lr desired vs actual force, "
        "voltage (random) |",
        "| figures/fig9_periodic_carbody.png | Figure 9: car-body vertical and pitch (periodic) |",
        "| figures/fig10_force_voltage_periodic.png | Figure 10: damper lr force and voltage (periodic) |",
        "| figures/figA_level_sweep.png, figB_damper_range.png, figC_estimator.png | investigation |",
        "",
        "![fig5](figures/fig5_psd_carbody.png)\n",
        "![fig8](figures/fig8_force_voltage_random.png)\n",
        "![fig9](figures/fig9_periodic_carbody.png)\n",
    ]


# --------------------------------------------------------------------------------------------
# report.md: the investigation, §1–§7
# --------------------------------------------------------------------------------------------

def _investigation(inv: Investigation) -> str:
    out = (_estimator_section(inv) + _weights_section(inv) + _level_section(inv)
           + _forces_section(inv) + _devices_section(inv))
    out.append(_initial_estimate_section(inv.initial_estimate))
    out.append(_wheelset_section(inv.wheelset_readings, inv.wheelset_dp_over_a))
    return "\n".join(out)


def _range(values) -> str:
    values = list(values)
    return f"{min(values):.2g}–{max(values):.2g}"


def _estimator_section(inv: Investigation) -> list[str]:
    """§1: the Kalman estimate against the true state, the rail feed-through, observability."""
    est = inv.estimator
    out = ["### 1. Kalman estimate against the true state\n"]
    out.append("Measured in this run (analytic engine, seed "
               f"{inv.seed}, {inv.duration:g} s, calibrated level): the estimator of each "
               "controller was replayed on the loop's own measured accelerations and forces "
               "(`investigation.estimator_tracking`) and compared with the true q, q̇. Median over "
               "each group of RMS(x̂ − x)/RMS(x):\n")
    groups = list(next(iter(est.values())).groups)
    out.append(_table_head("estimator", groups))
    for name, v in est.items():
        out.append(f"| {name} | " + " | ".join(f"{v.groups[g]:.3f}" for g in groups) + " |")
    out.append(_feedthrough_paragraph(inv.feedthrough))
    out.append(_observability_paragraph(inv.observability))
    out.append("![estimator](figures/figC_estimator.png)\n")
    return out


def _feedthrough_paragraph(fe: Mapping) -> str:
    truck = [fe["HQfH_diag"][k] for k in fe["rms_ratio"] if k[-1] in "12"]
    n_dom = sum(v > 1 for v in fe["rms_ratio"].values())
    return ("\nWhy: the rails reach the truck accelerations directly (y = Co x + D u + H w). "
            "RMS(H w)/RMS(y) per measured channel (Passive run): "
            + ", ".join(f"{k} {v:.2f}" for k, v in fe["rms_ratio"].items())
            + f" — {n_dom} of 9 channels have a rail term larger than the signal itself. The "
            f"paper's filter treats H w as sensor noise of intensity Rf = I, while the diagonal of "
            f"H Qf Hᵀ is {min(truck):.2e}–{max(truck):.2e} (m/s²)²·s for the truck channels "
            "(the same Qf = 20 I the paper uses for the track).\n")


def _observability_paragraph(ob: Mapping) -> str:
    post, paper = list(ob["posterior_ratio"].values()), list(ob["posterior_ratio_paper"].values())
    return (f"Observability (`investigation.observability`): the scaled observability matrix of "
            f"(A, Co) has rank {ob['rank']} of 18 (condition number {ob['condition']:.2e}), so "
            "without the rail term every state is determined. With it, the steady Kalman error "
            "standard deviation over the prior standard deviation (correct correlated-noise "
            f"model) is: car displacements {_range(post[0:3])}, truck "
            f"displacements {_range(post[3:9])}, car velocities "
            f"{_range(post[9:12])}, truck velocities "
            f"{_range(post[12:18])} — displacements (roll above all) are "
            "the weakly observable states, velocities are well observed. The paper's filter "
            f"*believes* ratios of {_range(paper[0:9])} "
            f"(displacements) and {_range(paper[9:18])} (velocities), "
            "i.e. it trusts the accelerations far more than they deserve.\n")


def _weights_section(inv: Investigation) -> list[str]:
    """§2: car-body modes of each configuration and closed loop; the paper's gains, ideal."""
    out = ["### 2. What the weights do\n"]
    out.append("Car-body modes (frequency, damping ratio ζ) of the open-loop configurations and of "
               "the closed loop A − B K with an ideal actuator (`investigation.closed_loop_modes`):\n")
    out.append("| system | bounce | pitch | roll |\n|---|---|---|---|")
    for name, modes in inv.modes.labelled().items():
        cells = {m["mode"]: f"{m['frequency_hz']:.2f} Hz, ζ = {m['damping_ratio']:.3f}" for m in modes}
        out.append(f"| {name} | " + " | ".join(cells.get(k, "–") for k in ("bounce", "pitch", "roll")) + " |")
    pz = {m["mode"]: m["damping_ratio"] for m in inv.modes.paper_lqr}
    out.append(f"\nThe paper's Q weights car-body *displacements* (8e8) and two truck rates; the "
               f"resulting closed loop damps pitch with ζ = {pz.get('pitch', float('nan')):.3f} "
               "only. The comfort LQG weights what Table 3 measures (car-body and passenger-point "
               "accelerations) and damps all three car-body modes.")
    ref = inv.ideal_devices.passive_on
    pa = inv.ideal_devices.run(PAPER_GAINS, ACTUATOR).result
    out.append(f"Even with an ideal force actuator and the true state, the paper's gains give "
               f"reductions against Passive On (same track) of "
               f"{_pct(reduction(pa['vertical'], ref['vertical']))} in vertical, "
               f"{_pct(reduction(pa['pitch'], ref['pitch']))} in pitch and "
               f"{_pct(reduction(pa['fr'], ref['fr']))} at z̈fr (negative = worse; §5).")
    out.append("\n")
    return out


def _level_section(inv: Investigation) -> list[str]:
    """§3: RMS at multiples of the calibrated level; the damper's equivalent damping."""
    sw = inv.level_sweep
    lv = sw.levels
    out = ["### 3. How the input level changes the MR damper\n"]
    out.append("RMS (×10⁻³) at multiples of the calibrated level (analytic engine, seed "
               f"{inv.seed}); divide by the multiple to compare shapes:\n")
    out.append(_table_head("row", (f"×{m:g} {k}" for m in lv for k in CAR_BODY)))
    for row, vals in sw.runs.items():
        out.append(f"| {_label(row)} | " + " | ".join(_m(v.rms[k], 2) for v in vals for k in CAR_BODY) + " |")
    controlled = [r for r in sw.runs if r in sw.oracle or r in controlled_rows()]
    spread = []
    for i, m in enumerate(lv):
        on, off = sw.rows["passive_on"][i].rms["vertical"], sw.rows["passive_off"][i].rms["vertical"]
        best = min(sw.runs[r][i].rms["vertical"] for r in controlled)
        spread.append(f"×{m:g}: Off/On = {off / on:.2f}, best controlled row / On = {best / on:.2f}")
    out.append("\nSpread of the vertical RMS: " + "; ".join(spread) + ".\n")
    out.append(_equivalent_damping_paragraph(inv.equivalent_damping))
    out.append("![level sweep](figures/figA_level_sweep.png)\n\n![damper range](figures/figB_damper_range.png)\n")
    return out


def _equivalent_damping_paragraph(eq: Mapping) -> str:
    lo = eq["c_0V"][0], eq["c_max"][0]
    # Chosen by the numbers: a range that is shut at the smallest rates is the series dashpot c1.
    shut = lo[1] / lo[0] < 1.5
    return (f"The damper's energy-equivalent damping (1 Hz sine, `investigation.equivalent_damping`) "
            f"is {lo[0] / 1e3:.1f} kN·s/m at 0 V and {lo[1] / 1e3:.1f} kN·s/m at 12 V for a rate "
            f"amplitude of {eq['rate_amplitude'][0] * 1e3:.1f} mm/s"
            + (": below its yield force the Spencer model is its series dashpot c1 whatever the "
               "voltage. The range opens only where the 0 V force yields: " if shut else
               ": its 0 V force has already yielded there. Further up: ")
            + ", ".join(f"{r * 1e3:.1f} mm/s → {a / 1e3:.1f} / {b / 1e3:.1f} kN·s/m"
                        for r, a, b in list(zip(eq["rate_amplitude"], eq["c_0V"], eq["c_max"]))[4::3])
            + " (0 V / 12 V).\n")


def _forces_section(inv: Investigation) -> list[str]:
    """§4: force sizes, effective damping and where the desired force lies (damper envelope)."""
    out = ["### 4. Damper forces against the passive viscous one\n"]
    out.append("| row | force RMS (N) | deflection-rate RMS (mm/s) | desired force RMS (N) |\n|---|---|---|---|")
    for row, v in inv.level_sweep.rows.items():
        v = v[0]  # the calibrated level
        extra = " (viscous csz·δ̇)" if row == "passive" else ""
        out.append(f"| {_label(row)} | {v.force_rms:.1f}{extra} | {1e3 * v.rate_rms:.2f} | "
                   + ("–" if v.desired_rms is None else f"{v.desired_rms:.1f}") + " |")
    ce = inv.effective_damping
    out.append(f"\nEffective damping RMS(f)/RMS(δ̇): Off {ce.passive_off / 1e3:.1f} kN·s/m, On "
               f"{ce.passive_on / 1e3:.1f} kN·s/m, against the passive csz = 80 kN·s/m.\n")
    out.append("Where the desired force lies against what the damper gives at 0 V and at 12 V along "
               "the same motion (`investigation.damper_envelope`, share of time):\n")
    out.append("| row | f_d RMS (N) | f(0 V) RMS | f(12 V) RMS | wrong sign | below 0 V force | in range | above 12 V force |\n|---|---|---|---|---|---|---|---|")
    for row, e in inv.envelope.items():
        out.append(f"| {_label(row)} | {e['rms_fd']:.1f} | {e['rms_f0']:.1f} | {e['rms_fmax']:.1f} | "
                   f"{100 * e['wrong_sign']:.1f} % | {100 * e['below_0V']:.1f} % | "
                   f"{100 * e['in_range']:.1f} % | {100 * e['above_max']:.1f} % |")
    out.append("")
    return out


def _devices_section(inv: Investigation) -> list[str]:
    """§5: ideal devices with the same gains (time domain and ensemble); viscous dampers."""
    dev = inv.ideal_devices
    ref = dev.passive_on
    out = ["### 5. Could any device of this size reach the paper's reductions?\n"]
    out.append("Same gains, true state, ordinary analytic runs with an ideal damper device "
               "(`--device ideal-force` / `ideal-semiactive`, `investigation.device_run`; seed "
               f"{inv.seed}, {inv.duration:g} s, calibrated level). Bands: a semiactive device "
               "whose force opposes δ̇ with magnitude between the lower and upper coefficient times "
               "|δ̇|, where c_Off and c_On are the effective damping RMS(f)/RMS(δ̇) of our Passive Off "
               "and Passive On runs. Reductions against Passive On on the same track:\n")
    out.append(_table_head("device", (*SHOWN, "force RMS (N)", "f_d infeasible")))
    out.append("| paper's Semiactive vs its On (Table 3) | " + " | ".join(
        f"{PAPER_REDUCTIONS['passive_on'][k]:.1f} %" for k in SHOWN) + " | – | – |")
    out.append(f"| {IdealDevices.REAL_COMFORT} | "
               + " | ".join(_pct(reduction(dev.real_comfort[k], ref[k])) for k in SHOWN) + " | – | – |")
    for run in dev.runs:
        v = run.result
        out.append(f"| {run.name} | " + " | ".join(_pct(reduction(v[k], ref[k])) for k in SHOWN)
                   + f" | {v['force']:.1f} | {100 * v['infeasible']:.0f} % |")
    out.append(_spectral_paragraph(inv))
    out.append(_viscous_paragraph(inv))
    return out


def _spectral_paragraph(inv: Investigation) -> str:
    spec = inv.ideal_spectral
    sref = spec.dashpot
    return ("\nExact ensemble values (spectral integral at the ensemble-calibrated level, "
            "`investigation.spectral_rms`), against a "
            "viscous dashpot of coefficient c_On in place of the MR dampers: "
            + "; ".join(f"{name}: " + ", ".join(f"{k} {_pct(reduction(v[k], sref[k]))}" for k in SHOWN)
                        + f" (force RMS {v['force']:.1f} N)"
                        for name, v in spec.labelled().items() if v is not sref) + ".\n")


def _viscous_paragraph(inv: Investigation) -> str:
    vs = inv.viscous_sweep
    best_i = min(range(len(vs.csz)), key=lambda i: vs.rms[i]["vertical"])
    best = vs.rms[best_i]["vertical"]
    paper_on = PAPER_RMS["passive_on"]["vertical"]
    return ("No viscous secondary damper gives the paper's Passive On: over csz = "
            + ", ".join(f"{c / 1e3:g}" for c in vs.csz) + " kN·s/m the ensemble car-body "
            "vertical RMS is " + ", ".join(_m(v["vertical"], 2) for v in vs.rms)
            + f" ×10⁻³ m/s²; the minimum, {_m(best, 2)} at "
            f"{vs.csz[best_i] / 1e3:g} kN·s/m, is {best / paper_on:.2f}× "
            f"the paper's {_m(paper_on, 1)}e-3.\n")


def _initial_estimate_section(ie: InitialEstimateCheck) -> str:
    """§6: x̂(0) = 0 against x̂(0) = x(0), and what it does to claim 7."""
    x0 = ie.x0_periodic
    out = ["### 6. The estimator's initial state\n"]
    out.append(
        "Every LQG controller starts its estimator at x̂ = 0, while the engines start the plant in "
        "static equilibrium on the rail heights at t = 0. Under the periodic input that is "
        f"z_c(0) = {1e3 * x0[0]:.2f} mm, φ_c(0) = {1e3 * x0[1]:.3f} mrad and truck bounces "
        f"{1e3 * x0[3]:.2f} / {1e3 * x0[6]:.2f} mm. A displacement offset is nearly unobservable "
        "from accelerations; the slowest poles of the estimator A − Kf Co have time constants "
        + ", ".join(f"{_label(k)} {v[0]:.1f} s" for k, v in ie.time_constants_s.items())
        + f" (e-fold), against a periodic run of {ie.durations_s['periodic']:g} s: the initial "
        "error decays only slowly. Measured: the same runs with x̂(0) = x(0) "
        f"(`investigation.InitialEstimate`; engine **{ie.engine}**, paired with this report's "
        "own runs). Change of RMS (%, negative = lower with the true initial estimate):\n")
    out.append(_table_head(("controller", "input"), SHOWN))
    for inp, changes in (("periodic", ie.periodic), ("random", ie.random)):
        for row, v in changes.items():
            cells = ["–" if (inp == "periodic" and k == "roll") else _pct(v.change_pct[k]) for k in SHOWN]
            out.append(f"| {_label(row)} | {inp} | " + " | ".join(cells) + " |")
    out.append("\n(Periodic roll is ≡ 0 up to round-off: no ratio.)"
               + (f" Random input: the track fades in from zero rail height, so x(0) = 0 = x̂(0) "
                  f"(largest |x(0)| of seed {ie.seed}: {ie.x0_random_max:.1e}) and nothing "
                  "changes." if not ie.random else "") + "\n")
    out.append(_claim7_paragraph(ie))
    return "\n".join(out)


def _claim7_paragraph(ie: InitialEstimateCheck) -> str:
    lines = []
    for row, c in ie.claim7.items():
        a, b = c.reductions_x0_zero, c.reductions_x0_true
        lines.append(f"{_label(row)}: vertical / pitch {a['vertical']:.1f} / {a['pitch']:.1f} % below "
                     f"Passive On with x̂(0) = 0 (**{c.status_x0_zero}**) → {b['vertical']:.1f} / "
                     f"{b['pitch']:.1f} % with x̂(0) = x(0) (**{c.status_x0_true}**)")
    changed = [r for r, c in ie.claim7.items() if c.status_x0_zero != c.status_x0_true]
    return ("Effect on claim 7 (periodic: about 50 % below Passive On, the `periodic-*-half-of-on` "
            "claim): " + "; ".join(lines) + ". "
            + ("The initial estimate changes the verdict for " + ", ".join(_label(r) for r in changed)
               + "." if changed else "The initial estimate moves the numbers but no verdict.")
            + "\n")


def _wheelset_section(wr: Mapping, ratio: float | None) -> str:
    """§7: the two readings of the wheelset input, calibrated and compared with the paper's Passive."""
    out = ["### 7. The wheelset-input reading\n"]
    out.append(
        "The printed Appendix II puts (dp/a)·z_side at each axle box (reading `paper`, used for "
        "every run of this report), so a common rise of both rails reaches the axle boxes "
        + (f"multiplied by dp/a = {ratio:.2f}" if ratio else "multiplied by dp/a")
        + "; a rigid wheelset on two rails (reading `rigid`) gives (z_r + z_l)/2 ± (dp/a)(z_r − "
        "z_l)/2 — the same cross-level input, a smaller vertical one. Each reading calibrated to the "
        "paper's Passive vertical RMS (ensemble values, `investigation.spectral_rms`; calibrated "
        "level, then the Passive RMS ×10⁻³ and the ratio ours/paper):\n")
    out.append(_table_head(("reading", "calibrated level"), (QTY_MILLI[k] for k in SHOWN)))
    for reading, v in wr.items():
        out.append(f"| {reading} | {v['level']:.5f} | " + " | ".join(
            f"{_m(v['rms'][k])} (×{v['ratio_to_paper'][k]:.2f})" for k in SHOWN) + " |")
    out.append("| paper, Table 3 Passive | – | " + " | ".join(_m(PAPER_RMS['passive'][k]) for k in SHOWN)
               + " |")
    if "paper" in wr and "rigid" in wr:
        a, b = wr["paper"], wr["rigid"]
        out.append(f"\nThe `rigid` reading needs a {b['level'] / a['level']:.2f}× higher level for the "
                   f"same vertical RMS, so its roll (driven by the cross-level alone) rises with it: "
                   f"Passive roll ×{a['ratio_to_paper']['roll']:.2f} → ×{b['ratio_to_paper']['roll']:.2f} "
                   f"the paper's; pitch and the passenger points move by ≤ "
                   f"{100 * max(abs(b['rms'][k] / a['rms'][k] - 1) for k in ('pitch', 'fr', 'rl')):.1f} %.\n")
    return "\n".join(out)


# --------------------------------------------------------------------------------------------
# report.md: the best variant against the paper's goal
# --------------------------------------------------------------------------------------------

def _limit_sentence(inv: Investigation | None, goal: Mapping) -> str:
    """Where the limit is, from the ideal-device rows of this run (chosen by the numbers)."""
    if inv is None:
        return ""
    dev = inv.ideal_devices
    ref = dev.passive_on

    def red(rms):
        return {k: reduction(rms[k], ref[k]) for k in SHOWN}

    rows = {"ideal semiactive, 0 N when off": red(dev.run(COMFORT_GAINS, IDEAL_SEMIACTIVE).result),
            "semiactive capped at c_On, no floor": red(dev.run(COMFORT_GAINS, BAND_0_ON).result),
            "semiactive inside c_Off … c_On": red(dev.run(COMFORT_GAINS, BAND_OFF_ON).result),
            "real damper (Kalman estimate)": red(dev.real_comfort)}
    text = ("Same comfort gains, true state, same track, reductions vs Passive On: "
            + "; ".join(f"{n}: " + ", ".join(f"{k} {v[k]:.0f} %" for k in SHOWN) for n, v in rows.items())
            + ". ")
    ideal, band = rows["ideal semiactive, 0 N when off"], rows["semiactive inside c_Off … c_On"]
    met = [k for k in SHOWN if ideal[k] >= goal[k]]
    if not (len(met) >= 3 and all(band[k] < 0.5 * goal[k] for k in met)):
        return text + ("These rows do not isolate a single limiting factor; see §3–§5 of the "
                       "investigation.\n")
    return text + _damper_limit(inv, rows, met) + "\n"


def _damper_limit(inv: Investigation, rows: Mapping, met: list[str]) -> str:
    """The damper's floor and ceiling limit the result (and the estimator does not)."""
    missed = [k for k in SHOWN if k not in met]
    ideal, band = rows["ideal semiactive, 0 N when off"], rows["semiactive inside c_Off … c_On"]

    def avg(d):
        return sum(d[k] for k in met) / len(met)

    text = (f"A dissipative device with no force floor and no ceiling reaches the paper's "
            f"reduction in {', '.join(met)}" + (f" (not in {', '.join(missed)})" if missed else "")
            + f" (mean {avg(ideal):.0f} % over those), while the same law held inside this "
            f"damper's measured band gives {avg(band):.0f} %. The damper's 0 V force is the "
            "first limit — at these deflection rates its effective damping is c_Off ≈ "
            f"{inv.effective_damping.passive_off / 1e3:.0f} kN·s/m — removing only the floor "
            "(band 0 … c_On) gives "
            f"{avg(rows['semiactive capped at c_On, no floor']):.0f} %; its 12 V ceiling "
            "c_On is the second.")
    oracle = inv.level_sweep.oracle.get(ORACLE_COMFORT)
    if oracle is not None:
        on_same = inv.ideal_devices.passive_on
        o = {k: reduction(oracle[0].rms[k], on_same[k]) for k in met}
        text += (" The estimator is not the limit: the same controller on the true state gives "
                 f"{sum(o.values()) / len(o):.0f} % on the real damper.")
    return text


def _best_section(r: ReproductionResult) -> list[str]:
    bvo, goal = r.best_vs_on, PAPER_REDUCTIONS["passive_on"]
    worst = min(bvo[k] for k in TABLE3_KEYS)
    met = [k for k in bvo if bvo[k] >= goal[k]]
    return [
        "\n## Best variant against the paper's goal\n",
        f"Best physically realisable row: **{_label(r.best_row)}** (measured accelerations and damper "
        "forces only; Equation 20 damper controller). Reductions vs Passive On, ours (paper's "
        "Semiactive vs On): "
        + ", ".join(f"{k} {bvo[k]:.1f} % ({goal[k]:.1f} %)" for k in bvo) + ".\n",
        ("It reaches the paper's reduction in: " + ", ".join(met) + ".\n") if met else
        f"It reaches none of the paper's reductions (smallest of ours {worst:.1f} %).\n",
        _limit_sentence(r.investigation, goal),
    ]


# --------------------------------------------------------------------------------------------
# report.md
# --------------------------------------------------------------------------------------------

def _run_and_calibration(r: ReproductionResult) -> list[str]:
    cal, s = r.calibration, r.settings
    return [
        "# Reproduction of Liao & Wang (2003), Table 3 and Figures 4–10" + _on_vehicle(s) + "\n",
        f"Engine **{r.engine}** for Table 3 and the periodic runs; analytic engine for "
        f"calibration and the investigation. {len(s.seeds)} seeds × {s.duration:g} s random, "
        f"{s.periodic_duration:g} s periodic, RMS from t = {s.t_start:g} s, engine step "
        f"{s.dt:g} s, control step 1 ms. Vehicle **{s.vehicle}** (docs/vehicles.md), MR damper "
        f"set **{s.damper}** (docs/model.md §2.3, §3.7). Wall time {r.wall_time_s:.1f} s.\n",
        "## Input and calibration\n",
        f"Random input: **{cal.spectrum}** — FRA class 6 (Hamid & Yang 1981), independent "
        "vertical-profile and cross-level components, wavelengths 1–200 m, rails "
        "z_r = z_v + c/2, z_l = z_v − c/2. The paper states no spectrum or level, so the level is "
        "the one calibrated quantity: it is set so that the **Passive car-body vertical RMS is "
        f"{1e3 * cal.target_vertical:.1f}e-3 m/s²** (Table 3). Method: {cal.method} → level "
        f"**{cal.level:.5f}**. Cross-check: the exact spectral integral "
        "(`investigation.spectral_rms` with `analytic.track_frequency_response`-style transfer "
        f"functions) gives the ensemble level {cal.level_spectral:.5f} "
        f"({100 * (cal.level / cal.level_spectral - 1):+.1f} %: the finite-sample spread of "
        "these seeds). Nothing else is fitted.\n",
        f"Periodic input: {r.periodic.profile}.\n",
    ]


def _table3_section(t3: Table3) -> list[str]:
    return [
        "## Table 3\n",
        "Cells: ours (mean ± std over seeds) / paper (ratio), ×10⁻³ m/s² or rad/s².\n",
        _table3_cells(t3),
        "\nFurther rows (same runs):\n",
        _further_rows(t3),
        "\nReductions of the paper-exact Semiactive, % — ours (paper):\n",
        reductions_markdown(t3.rms, "semiactive"),
    ]


def _comfort_section(r: ReproductionResult) -> list[str]:
    table = comfort_markdown(comfort_inputs(r))
    return ["\n## Ride comfort (ISO 2631 / EN 12299 Wb, Sperling Wz)\n", table] if table else []


def _claims_section(r: ReproductionResult) -> list[str]:
    cs = r.claims_summary
    return [
        "\n## The paper's claims\n",
        f"Paper claims: {cs['PASS']} PASS, {cs['FAIL']} FAIL, {cs['REPORTED']} reported (no "
        "threshold in the paper). Claims are checked on the paper-exact Semiactive row; random-"
        "input \"below\" claims are paired over seeds (mean lower AND lower in every seed). "
        + _model_property_sentence(cs) + "\n",
        _claims_table(r.claims),
        *(_further_claims(row, claims) for row, claims in r.claims_further_rows.items()),
    ]


def report_markdown(r: ReproductionResult) -> str:
    """``report.md``: what was run, Table 3, the claims, the figures and the investigation."""
    txt = (_run_and_calibration(r) + _table3_section(r.table3) + _comfort_section(r)
           + _claims_section(r))
    txt += ["\n## Periodic input\n", _periodic_table(r.periodic.summary)]
    txt += _figure_list(r.figure4["rms_error"])
    if r.investigation is not None:
        txt += ["\n## Investigation: why the semiactive result is what it is\n",
                _investigation(r.investigation)]
    txt += _best_section(r)
    txt += damper_section(r.damper_comparison)
    txt += [
        "\n## Reproduce\n",
        "`railmr reproduce --out DIR [--engine mujoco|analytic] [--quick] [--damper NAME]`; the manifest "
        "(`manifest.json`) records versions, seeds, parameter digest, engine, dt, steps and wall "
        "time; `results.json` holds every number above.\n",
    ]
    return "\n".join(txt)
