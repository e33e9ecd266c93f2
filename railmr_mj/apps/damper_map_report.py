"""``map.md`` and ``map.png`` of ``railmr damper map``, drawn from a :class:`DamperMap` (no physics).

The table per operating point: the car-body Wb gain (%) of every band over the best passive
damper, rows c_Off, columns c_On (kN·s/m); the text says where the gain crosses zero, where it
is largest and how that compares to the unbounded ideal semiactive gain, and where the marked
dampers sit. The figure: one contour panel per operating point (matplotlib's object API on the
Agg canvas, as the other figures), the zero contour drawn bold, the markers on it. With a τ axis
(a response time) a section per operating point gains the gain table with a τ column and how
the zero-gain line moves with τ, and the figure a panel per operating point and τ.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from PIL import Image

from controllers.registry import MODES
from railmr_mj.analysis.comfort import PASSENGER_POINTS
from railmr_mj.apps import atomic_io
from railmr_mj.apps.damper_map import RESPONSE_MODEL, ConditionMap, DamperMap, ResponseMap
from railmr_mj.model.params import is_damper_file

__all__ = ["map_markdown", "write_figure", "DPI"]

DPI = 110
KN = 1e-3  # N·s/m → kN·s/m in tables and axes
MS = 1e3  # s → ms (response times)
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def _kn(c: float | None) -> str:
    return "—" if c is None or not math.isfinite(c) else f"{KN * c:.4g}"


def _pct(g: float) -> str:
    return "—" if g is None or not math.isfinite(g) else f"{g:+.1f} %"


def _name(damper: str) -> str:
    return Path(damper).name if is_damper_file(damper) else damper


def _crossings(m: ConditionMap, c_off: tuple[float, ...], c_on: tuple[float, ...]) -> list[str]:
    """One line per c_Off: where the car-body gain turns positive along c_On."""
    lines = []
    for i, a in enumerate(c_off):
        g = m.gain_pct["car"][i]
        ok = np.isfinite(g)
        if not ok.any():
            continue
        where = m.zero_crossing[i]
        if where is not None:
            lines.append(f"- c_Off = {_kn(a)} kN·s/m: the gain crosses zero at c_On ≈ {_kn(where)} kN·s/m "
                         f"(linear between grid points) and is {_pct(np.nanmax(g))} at best on the grid")
        elif (g[ok] > 0).all():
            lines.append(f"- c_Off = {_kn(a)} kN·s/m: positive over the whole c_On range "
                         f"({_pct(np.nanmin(g))} … {_pct(np.nanmax(g))})")
        elif (g[ok] <= 0).all():
            lines.append(f"- c_Off = {_kn(a)} kN·s/m: never positive up to c_On = {_kn(max(c_on))} kN·s/m "
                         f"(best {_pct(np.nanmax(g))})")
        else:
            lines.append(f"- c_Off = {_kn(a)} kN·s/m: positive, then ≤ 0 at the highest c_On "
                         f"({_pct(np.nanmax(g))} at best)")
    return lines


def _floor_lines(m: ConditionMap, c_off: tuple[float, ...], c_on: tuple[float, ...]) -> list[str]:
    """One line per c_On: the highest 0 V floor at which the car-body gain is still positive."""
    lines = []
    for j, b in enumerate(c_on):
        g = m.gain_pct["car"][:, j]
        ok = np.isfinite(g)
        if not ok.any():
            continue
        where = m.floor_limit[j]
        if where is not None:
            lines.append(f"- c_On = {_kn(b)} kN·s/m: the gain falls to zero at c_Off ≈ {_kn(where)} kN·s/m")
        elif (g[ok] > 0).all():
            lines.append(f"- c_On = {_kn(b)} kN·s/m: positive up to the highest c_Off of the grid here "
                         f"({_kn(np.asarray(c_off)[ok].max())} kN·s/m)")
        else:
            lines.append(f"- c_On = {_kn(b)} kN·s/m: not positive at any c_Off of the grid")
    return lines


def _table(grid: np.ndarray, c_off: tuple[float, ...], c_on: tuple[float, ...]) -> list[str]:
    rows = ["| c_Off \\ c_On (kN·s/m) | " + " | ".join(_kn(b) for b in c_on) + " |",
            "|---|" + "---|" * len(c_on)]
    for i, a in enumerate(c_off):
        rows.append(f"| {_kn(a)} | " + " | ".join(_pct(grid[i, j]) for j in range(len(c_on))) + " |")
    return rows


def _condition_section(m: ConditionMap, dm: DamperMap) -> list[str]:
    spec = dm.spec
    unb = m.unbounded_gain_pct
    out = [f"## {m.condition.label()}", "",
           f"Best passive damper: csz = {_kn(m.passive_best_csz)} kN·s/m, car-body Wb RMS "
           f"{1e3 * m.passive_best_wb['car']:.4g}e-3 m/s². The unbounded ideal semiactive device "
           f"(the same law, 0 … ∞): Wb RMS {1e3 * m.unbounded_wb['car']:.4g}e-3 m/s², a gain of "
           f"{_pct(unb['car'])} at the car body and "
           + ", ".join(f"{p} {_pct(unb[p])}" for p in PASSENGER_POINTS) + " at the passenger points.", "",
           "Car-body Wb gain over the best passive damper (— : c_Off > c_On, no such damper):", ""]
    out += _table(m.gain_pct["car"], spec.c_off, spec.c_on)
    # Mean of the four passenger points where the band ran (NaN where c_Off > c_On).
    passengers = np.mean(np.stack([m.gain_pct[p] for p in PASSENGER_POINTS]), axis=0)
    out += ["", "The same, mean of the four passenger points' Wb gains:", ""]
    out += _table(passengers, spec.c_off, spec.c_on)
    out += ["", "Where the car-body gain crosses zero, along the ceiling c_On at each floor:", ""]
    out += _crossings(m, spec.c_off, spec.c_on) or ["- no band ran"]
    out += ["", "and along the floor c_Off at each ceiling (the highest 0 V floor that still pays):", ""]
    out += _floor_lines(m, spec.c_off, spec.c_on) or ["- no band ran"]
    best = m.best_band()
    if best is not None:
        i, j, g = best
        share = g / unb["car"] if math.isfinite(unb["car"]) and unb["car"] > 0 else float("nan")
        share_text = f"{100 * share:.0f} % of the unbounded gain ({_pct(unb['car'])})" if math.isfinite(share) \
            else f"the unbounded gain is {_pct(unb['car'])}: no gain to reach here"
        out += ["", f"The best band on the grid, c_Off = {_kn(spec.c_off[i])} and c_On = {_kn(spec.c_on[j])} "
                f"kN·s/m, gains {_pct(g)}: {share_text}."]
    out += ["", "| damper | c_Off (kN·s/m) | c_On (kN·s/m) | car-body gain at its band |", "|---|---|---|---|"]
    for mk in m.markers:
        gain = _pct(mk.gain_pct) if math.isfinite(mk.gain_pct) else \
            "— (outside the grid, or beside a band with c_Off > c_On)"
        out.append(f"| {_name(mk.damper)} | {_kn(mk.c_off)} | {_kn(mk.c_on)} | {gain} |")
    if m.responses:
        out += [""] + _response_section(m, dm)
    return out + [""]


def _ms(tau: float) -> str:
    return f"{MS * tau:.4g}"


def _response_section(m: ConditionMap, dm: DamperMap) -> list[str]:
    """The map per response time τ: the car-body gain table with a τ column, the best band per
    τ, and where the gain falls to zero along c_Off at each c_On per τ (how the line moves)."""
    spec = dm.spec
    unb = m.unbounded_gain_pct["car"]
    out = [f"### Response time τ: {RESPONSE_MODEL}", "",
           "Car-body Wb gain over the best passive damper per τ (the unbounded device stays "
           f"instantaneous, {_pct(unb)}):", "",
           "| τ (ms) | c_Off \\ c_On (kN·s/m) | " + " | ".join(_kn(b) for b in spec.c_on) + " |",
           "|---|---|" + "---|" * len(spec.c_on)]
    for r in m.responses:
        for i, a in enumerate(spec.c_off):
            out.append(f"| {_ms(r.tau)} | {_kn(a)} | "
                       + " | ".join(_pct(r.gain_pct["car"][i, j]) for j in range(len(spec.c_on))) + " |")
    out += ["", "Per τ: the best band, its gain, and the floor c_Off (kN·s/m) at which the gain falls "
            "to zero at each ceiling c_On (— : it does not on the grid):", "",
            "| τ (ms) | best band (kN·s/m) | its gain | " + " | ".join(f"c_On {_kn(b)}" for b in spec.c_on) + " |",
            "|---|---|---|" + "---|" * len(spec.c_on)]
    for r in m.responses:
        best = r.best_band()
        band, gain = ("—", "—") if best is None else (
            f"({_kn(spec.c_off[best[0]])}, {_kn(spec.c_on[best[1]])})", _pct(best[2]))
        out.append(f"| {_ms(r.tau)} | {band} | {gain} | " + " | ".join(_kn(f) for f in r.floor_limit) + " |")
    out += [""] + _zero_line_moves(m.responses, spec.c_on)
    if m.markers:
        out += ["", "| damper | " + " | ".join(f"gain at τ = {_ms(r.tau)} ms" for r in m.responses) + " |",
                "|---|" + "---|" * len(m.responses)]
        for k, mk in enumerate(m.markers):
            out.append(f"| {_name(mk.damper)} | " + " | ".join(_pct(r.marker_gain_pct[k]) for r in m.responses) + " |")
    return out


def _zero_line_moves(responses: tuple[ResponseMap, ...], c_on: tuple[float, ...]) -> list[str]:
    """One sentence: the zero-gain floor's mean shift from τ = 0 to each τ, over the ceilings
    where it crosses at both; and the best gain at each τ."""
    base = responses[0]
    parts = []
    for r in responses[1:]:
        shifts = [f - f0 for f, f0 in zip(r.floor_limit, base.floor_limit) if f is not None and f0 is not None]
        if shifts:
            parts.append(f"by {_kn(float(np.mean(shifts)))} kN·s/m at τ = {_ms(r.tau)} ms "
                         f"({len(shifts)} of {len(c_on)} ceilings)")
        else:
            parts.append(f"not measurable at τ = {_ms(r.tau)} ms (no ceiling where it crosses at both τ)")
    best = [r.best_band() for r in responses]
    bests = ", ".join(f"{_pct(b[2]) if b else '—'} at τ = {_ms(r.tau)} ms" for r, b in zip(responses, best))
    if not parts:
        return [f"Best gain on the grid: {bests}."]
    return [f"How the zero-gain line moves with τ: the floor at which the gain falls to zero moves "
            f"(mean over the ceilings; negative: a lower floor is needed) {'; '.join(parts)}. "
            f"Best gain on the grid: {bests}."]


def map_markdown(dm: DamperMap, figure: str | None, wall: float) -> str:
    """``map.md``: the definitions, then one section per operating point."""
    spec, g = dm.spec, dm.spec.grid
    law = MODES[spec.law]
    runs = dm.runs
    lines = ["# Damper map: the force range a semiactive suspension needs", "",
             f"Law: `{spec.law}` ({law.label}) on the ideal semiactive device held inside a band: its force "
             "magnitude between c_Off·|δ̇| (the 0 V floor) and c_On·|δ̇| (the maximum-voltage ceiling), "
             "no force that injects energy. Reference: the best viscous damper (`passive-best` of "
             "`railmr compare`, found on its tuning seeds). Gain = 100·(1 − Wb RMS of the band / Wb RMS of "
             "the best passive damper), mean over seeds; > 0: the semiactive damper is better.", "",
             f"Seeds {', '.join(map(str, g.seeds))}; {g.duration:g} s runs ({g.settle:g} s settle); "
             f"{g.engine} engine; vehicle {_name(g.vehicle)}. Runs: {runs['total']} ({runs['skipped']} "
             f"already done, {runs['completed']} completed, {runs['failed']} failed, {runs['missing']} "
             f"not run); {wall:.0f} s.", "",
             "The dampers are marked at their equivalent viscous coefficients at this vehicle's "
             "deflection rates: c = F_rms² / (−P̄) of their Passive Off (c_Off) and Passive On (c_On) "
             "runs here (F_rms the RMS damper force, P̄ the mean power delivered: the viscous damper "
             "with the same RMS force and dissipated power).", ""]
    if figure:
        lines += [f"![Damper map]({figure})", ""]
    for m in dm.conditions:
        lines += _condition_section(m, dm)
    return "\n".join(lines)


def _panel(ax, m: ConditionMap, dm: DamperMap, norm_class, response: ResponseMap | None = None,
           locator_class=None):
    x = KN * np.asarray(dm.spec.c_off)
    y = KN * np.asarray(dm.spec.c_on)
    grid = m.gain_pct["car"] if response is None else response.gain_pct["car"]
    z = np.ma.masked_invalid(grid.T)  # rows c_On, columns c_Off
    own = z.compressed()
    finite = own
    if response is not None:  # one colour scale for every τ of the operating point
        finite = np.ma.masked_invalid(np.stack([r.gain_pct["car"] for r in m.responses])).compressed()
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    norm = norm_class(0.0, min(lo, -1e-6), max(hi, 1e-6))
    mappable = None
    if x.size >= 2 and y.size >= 2 and own.size >= 3:
        # The same colour bands at every τ (round values; 0 among them where the range spans it).
        levels = 10 if response is None else locator_class(12).tick_values(lo, hi)
        mappable = ax.contourf(x, y, z, levels=levels, cmap="RdBu", norm=norm)
        if own.min() < 0.0 < own.max():  # this panel's own range
            zero = ax.contour(x, y, z, levels=[0.0], colors="k", linewidths=2.0)
            ax.clabel(zero, fmt="0 %%")
    X, Y = np.meshgrid(x, y)
    pts = ax.scatter(X[~z.mask], Y[~z.mask], c=z.compressed(), cmap="RdBu", norm=norm, s=14,
                     edgecolors="0.3", linewidths=0.4, zorder=3)
    mappable = mappable or pts
    for k, mk in enumerate(m.markers):
        if math.isfinite(mk.c_off) and math.isfinite(mk.c_on):
            ax.plot(KN * mk.c_off, KN * mk.c_on, _MARKERS[k % len(_MARKERS)], color="k", mfc="gold", ms=9,
                    label=f"{_name(mk.damper)} ({_kn(mk.c_off)}, {_kn(mk.c_on)})", zorder=4)
    span = min(float(y.max()), float(x.max()))
    if span > 0:
        ax.plot([0, span], [0, span], color="0.5", lw=0.8, ls="--", label="c_Off = c_On (viscous)")
    title = f"{m.condition.label()}\nunbounded ideal semiactive: {_pct(m.unbounded_gain_pct['car'])}"
    if response is not None:
        title = f"{m.condition.label()}\nresponse time τ = {_ms(response.tau)} ms " \
                f"(unbounded, τ = 0: {_pct(m.unbounded_gain_pct['car'])})"
    ax.set(xlabel="c_Off, 0 V floor (kN·s/m)", ylabel="c_On, maximum-voltage ceiling (kN·s/m)", title=title)
    ax.legend(loc="lower right", fontsize=7)
    return mappable


def write_figure(dm: DamperMap, path: Path) -> str:
    """``map.png``: car-body gain contours, one panel per operating point; written atomically
    and read back (a PNG that decodes) before it replaces an earlier one. Returns its name."""
    # Imported here: matplotlib costs start-up that the other commands need not pay (as
    # compare_report); a bare Figure on the Agg canvas, no pyplot state.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    # With a τ axis a row per operating point, a panel per τ; else up to three panels a row.
    taus = dm.spec.response_times
    panels = [(m, r) for m in dm.conditions for r in m.responses] if taus else [(m, None) for m in dm.conditions]
    n = len(panels)
    cols = len(taus) if taus else min(n, 3)
    rows = math.ceil(n / cols)
    # Fixed margins, not the constrained layout: it costs more than the drawing itself.
    fig = Figure(figsize=(6.2 * cols, 5.2 * rows + 0.6), dpi=DPI)
    if taus:  # the margins in inches (the axis label and a long title need them at any width)
        fig.subplots_adjust(left=0.8 / (6.2 * cols), right=1 - 0.45 / (6.2 * cols), bottom=0.1 / rows,
                            top=1 - 0.16 / rows, wspace=0.4, hspace=0.45)
    else:
        fig.subplots_adjust(left=0.1 / cols, right=1 - 0.02 / cols, bottom=0.1 / rows, top=1 - 0.16 / rows,
                            wspace=0.35, hspace=0.45)
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, (m, response) in zip(axes, panels):
        mappable = _panel(ax, m, dm, TwoSlopeNorm, response, MaxNLocator)
        fig.colorbar(mappable, ax=ax, label="car-body Wb gain over the best passive damper (%)")
    for ax in axes[n:]:
        ax.set_visible(False)
    lag = ", its coefficient lagging with response time τ" if taus else ""
    fig.suptitle(f"Damper map: {dm.spec.law}, ideal semiactive device inside c_Off … c_On{lag}\n"
                 f"(mean over {len(dm.spec.grid.seeds)} seed(s))")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_io.write_bytes(path, buf.getvalue(), verify=_decodes)
    return path.name


def _decodes(tmp: str) -> None:
    with Image.open(tmp) as im:
        im.verify()
