"""``compare.md`` and the figures of ``railmr compare`` (read from a :class:`CompareSummary`).

Bounds (true state or ideal device) are marked "(bound)" in every table and drawn hollow or
dotted in every figure: they show what no realizable law can reach, never a result.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Mapping, NamedTuple, Sequence

import numpy as np

from controllers.registry import MODES
from railmr_mj.analysis.comfort import FLOOR_LOCATIONS, sperling_band
from railmr_mj.apps import atomic_io
from railmr_mj.apps.compare_entry import has_design_suffix, split_entry
from railmr_mj.apps.compare_robustness import PERTURBATIONS
from railmr_mj.apps.compare_spec import PASSIVE_BEST, TUNING_SEEDS, CompareSpec, Condition
from railmr_mj.apps.compare_summary import CompareSummary, Ranking, Stat, is_bound, is_law, label
from railmr_mj.model.params import DEFAULT_VEHICLE

__all__ = ["compare_markdown", "verdict", "overview_table", "design_table", "write_figures", "speed_figure", "pareto_figure",
           "infeasible_figure", "figure_style", "FigureStyle", "SLIDE", "ERROR_BARS"]


def _name(controller: str) -> str:
    text = label(controller)
    return text + (" (bound)" if is_bound(controller) and "bound" not in text else "")


UNDEFINED_NOTE = ("–: undefined (null in compare.json): no finished run of that row, or a metric "
                  "the row does not define")


def _num(x: float, fmt: str, scale: float = 1.0) -> str:
    """``x·scale`` in ``fmt``, or ``–`` when it is undefined (a person never reads nan)."""
    return f"{scale * x:{fmt}}" if x is not None and np.isfinite(x) else "–"


def _delta(row, ref: str) -> str:
    """Change (%) of the row's mean Wb RMS against reference ``ref`` (negative: better)."""
    x = -row.reduction.get(ref, np.nan)
    return "–" if row.controller == ref or not np.isfinite(x) else f"{x:+.1f} %"


def _against(row, ref: str, name: str) -> str:
    x = row.reduction.get(ref, np.nan)
    if not np.isfinite(x) or row.controller == ref:
        return f"it is {name}"
    return f"{abs(x):.1f} % {'below' if x > 0 else 'above'} {name}"


def _ranking_table(r: Ranking) -> str:
    head = ("| rank | controller | Wb RMS car (10⁻³ m/s²) | Wz car | Δ vs Passive On | Δ vs best passive "
            "| Δ vs Passive | paired vs Passive On (W/L) | paired vs best passive (W/L) | travel RMS (mm) "
            "| force RMS (N) |")
    lines = [head, "|" + "---|" * 11]
    for i, row in enumerate(r.rows, 1):
        pair = {k: f"{v.wins}/{v.losses}" for k, v in row.paired.items()}
        lines.append(
            f"| {i} | {_name(row.controller)} | {_num(row.wb.mean, '.3f', 1e3)} ± {_num(row.wb.std, '.3f', 1e3)} "
            f"| {_num(row.wz.mean, '.3f')} | {_delta(row, 'passive-on')} "
            f"| {_delta(row, PASSIVE_BEST)} | {_delta(row, 'passive')} "
            f"| {pair.get('passive-on', '–')} | {pair.get(PASSIVE_BEST, '–')} "
            f"| {_num(row.travel.mean, '.2f', 1e3)} | {_num(row.force.mean, '.0f')} |")
    note = f"\n{UNDEFINED_NOTE}\n" if any("–" in line for line in lines[2:]) else ""
    return "\n".join(lines) + "\n" + note


def _paired_text(row, ref: str, name: str) -> str:
    p = row.paired.get(ref)
    return "" if p is None else f" (lower in {p.wins} of {p.wins + p.losses + p.ties} paired seeds)"


def _condition_verdict(r: Ranking) -> str:
    best = r.best_realizable()
    if best is None:  # every run here failed, diverged or is missing: nothing to rank
        return (f"- **{r.condition.label()}**: no realizable row has a finished run (they "
                "failed, diverged or are missing; the same command runs the missing ones again).")
    laws = [row for row in r.rows if is_law(row.controller)]
    text = (f"- **{r.condition.label()}**: the most comfortable realizable row is "
            f"**{_name(best.controller)}** (car-body Wb RMS {_num(best.wb.mean, '.3f', 1e3)}e-3 m/s²).")
    if laws:
        law = laws[0]
        text += (f" The best semiactive law, **{_name(law.controller)}**, is "
                 f"{_against(law, PASSIVE_BEST, 'the best passive damper')}"
                 f"{_paired_text(law, PASSIVE_BEST, 'the best passive damper')} and "
                 f"{_against(law, 'passive-on', 'Passive On')}"
                 f"{_paired_text(law, 'passive-on', 'Passive On')}.")
    bounds = [row for row in r.rows if is_bound(row.controller)]
    if bounds:
        text += " Bounds: " + "; ".join(f"{_name(b.controller)} {_against(b, PASSIVE_BEST, 'the best passive damper')}"
                                         for b in bounds) + "."
    return text


def verdict(summary: CompareSummary) -> list[str]:
    """The result in words: per condition the best row, the best semiactive law and the bounds."""
    out = [_condition_verdict(r) for r in summary.rankings]
    laws = [next((row.controller for row in r.rows if is_law(row.controller)), None) for r in summary.rankings]
    laws = [x for x in laws if x is not None]
    if laws:
        count = {n: laws.count(n) for n in dict.fromkeys(laws)}
        top = max(count, key=count.get)
        beat = sum(1 for r in summary.rankings for row in r.rows
                   if row.controller == top and row.reduction.get(PASSIVE_BEST, -1) > 0)
        out.append(f"- Over the {len(summary.rankings)} operating points the best semiactive law is "
                   f"**{_name(top)}** at {count[top]}"
                   + "".join(f", {_name(k)} at {v}" for k, v in count.items() if k != top)
                   + f"; {_name(top)} beats the best passive damper at {beat} of them.")
    return out


def overview_table(summary: CompareSummary) -> str:
    """Controllers × operating points: mean car-body Wb RMS (10⁻³ m/s²) and its change against
    the best passive damper, rows in the order of their mean over all points."""
    conds = [r.condition for r in summary.rankings]
    cell: dict[tuple[str, Condition], object] = {(row.controller, r.condition): row
                                                for r in summary.rankings for row in r.rows}
    order = sorted(summary.controllers, key=lambda n: summary.controllers[n].comfort["car"]["wb_rms"])
    head = "| controller | " + " | ".join(
        f"{'V' if c.speed_kmh is None else f'{c.speed_kmh:g} km/h'} {c.track} level {c.level_label()}"
        for c in conds) + " |"
    lines = [head, "|" + "---|" * (len(conds) + 1)]
    for name in order:
        cells = []
        for c in conds:
            row = cell.get((name, c))
            cells.append("–" if row is None else f"{_num(row.wb.mean, '.3f', 1e3)} ({_delta(row, PASSIVE_BEST)})")
        lines.append(f"| {_name(name)} | " + " | ".join(cells) + " |")
    return ("Car-body Wb RMS, 10⁻³ m/s², mean over seeds (Δ against the best passive damper at the "
            "same point):\n\n" + "\n".join(lines) + "\n")


def compare_markdown(spec: CompareSpec, summary: CompareSummary, best_passive: Mapping[Condition, object],
                     wall_s: float, figures: list[str], extra: Sequence[str] = ()) -> str:
    """The report; ``extra``: sections placed before the robustness and figure sections (the
    full vehicle's lateral tables, :mod:`railmr_mj.apps.compare_full`)."""
    g = spec.grid
    overlap = sorted(set(g.seeds) & set(TUNING_SEEDS))
    txt = [
        "# Controller benchmark (railmr compare)\n",
        f"{len(spec.controllers)} controllers × {len(summary.rankings)} operating points × "
        f"{len(g.seeds)} seeds ({', '.join(map(str, g.seeds))}) × {g.duration:g} s, damper "
        f"**{g.damper}**, " + ("" if g.vehicle == DEFAULT_VEHICLE else f"vehicle **{g.vehicle}**, ") + "engine "
        f"**{g.engine}**, metrics after {g.settle:g} s; criterion: car-body Wb RMS (ISO 2631-4 / "
        f"EN 12299), lower is better. Wall time {wall_s:.0f} s. Runs missing: {summary.missing}.\n",
        "Δ: change of the mean car-body Wb RMS against each reference at the same operating point "
        "(negative = more comfortable); paired W/L counts seeds where the row is below / above the reference. "
        "Rows marked (bound) read the true state or use an ideal device: they are limits, not "
        "results.\n",
        *([f"**Design models.** A row \"(flexible design model)\" or \"(rigid design model)\" "
           f"(`--controllers MODE@MODEL`) is its law designed on that model; the other model-based "
           f"laws are designed on the **{g.design_model}** model (`--design-model`). "
           f"*Design models* below says which design is better.\n"]
          if any(map(has_design_suffix, spec.controllers)) else []),
        f"**Honest tuning.** The laws' gains (`[semiactive_laws]`, `benchmarks/tune_laws.py`), the "
        f"comfort LQG's ρ and the best passive csz were chosen on seeds {list(TUNING_SEEDS)}"
        + (f"; **these seeds overlap the evaluated ones: {overlap}**, so this ranking is not "
           "held-out." if overlap else ", which this benchmark does not evaluate.") + "\n",
        "## Verdict\n", *verdict(summary), "", "## Overview\n", overview_table(summary),
    ]
    for r in summary.rankings:
        pb = best_passive.get(r.condition)
        txt += [f"\n## {r.condition.label()}\n",
                (f"Best viscous csz {pb.csz:.4g} N·s/m (paper: {8e4:.4g}), by golden-section search "
                 f"on seeds {list(pb.seeds)}{' — at the end of the searched interval' if pb.at_bound else ''}.\n"
                 if pb is not None else ""), _ranking_table(r)]
    txt += ["\n## Sperling's scale\n",
            "Car-body Wz of the best realizable law per operating point: " + "; ".join(
                f"{r.condition.label()}: {_wz(_best_wz(r))}"
                for r in summary.rankings) + ".\n"]
    design = design_table(summary, g.design_model)
    if design:
        txt += ["\n## Design models\n", design]
    txt += list(extra)
    if summary.perturbed:
        txt += ["\n## Robustness\n", _robustness_table(summary.perturbed)]
    if figures:
        shade = ("; a law on another design model (`MODE@MODEL`) has its law's marker in a darker "
                 "shade of its law's colour, its line dashed where its law's is solid (solid where not)"
                 if any(map(has_design_suffix, spec.controllers)) else "")
        txt += ["\n## Figures\n", f"Each row has its own colour and marker{shade}; {ERROR_BARS}.\n"] + [
            f"![{f}]({f})\n" for f in figures]
    return "\n".join(txt)


def design_table(summary: CompareSummary, study_design_model: str) -> str:
    """Each law of a row ``MODE@MODEL`` against its own row on the study's design model: the
    mean Wb RMS (10⁻³ m/s²) over every run at the car centre and at the floor positions a
    flexible car body has, the change against the study's design, and the paired counts; ``""``
    when the study has no such row."""
    pairs = [(split_entry(n)[0], n) for n in summary.controllers
             if has_design_suffix(n) and split_entry(n)[0] in summary.controllers]
    if not pairs:
        return ""
    where = ["car"] + [loc for loc in FLOOR_LOCATIONS
                       if any(loc in summary.controllers[n].comfort for pair in pairs for n in pair)]
    lines = ["Mean Wb RMS over every run, 10⁻³ m/s² (Δ against the same law designed on the "
             f"{study_design_model} model; negative = more comfortable); paired W/L: seeds where "
             "the row's car-body Wb RMS is below / above that design's.\n",
             "| law | design model | " + " | ".join(w.replace("_", " ") for w in where) + " | paired (W/L) |",
             "|" + "---|" * (len(where) + 3)]
    for base, other in pairs:
        ref = summary.controllers[base].comfort
        for name, model in ((base, study_design_model), (other, split_entry(other)[1])):
            mine = summary.controllers[name].comfort
            cells = []
            for w in where:
                x = mine.get(w, {}).get("wb_rms", float("nan"))
                m = ref.get(w, {}).get("wb_rms", float("nan"))
                change = 100.0 * (x / m - 1.0) if name != base and np.isfinite(m) and m > 0 else float("nan")
                cells.append(_num(x, ".3f", 1e3) + ("" if name == base else f" ({_num(change, '+.1f')} %)"))
            p = summary.controllers[name].wins_vs.get(base)
            lines.append(f"| {label(base)} | {model} | " + " | ".join(cells)
                         + f" | {'–' if p is None else f'{p.wins}/{p.losses}'} |")
    return "\n".join(lines) + "\n"


def _best_wz(r: Ranking) -> float:
    best = r.best_realizable()
    return math.nan if best is None else best.wz.mean


def _wz(wz: float) -> str:
    return f"{wz:.2f} ({sperling_band(wz)})" if np.isfinite(wz) else "–"


def _robustness_table(degradation: Mapping[str, Mapping[str, float]]) -> str:
    perts = [p for p in PERTURBATIONS if any(p.name in d for d in degradation.values())]
    lines = ["Change of the mean car-body Wb RMS against the same law's nominal runs (positive = "
             "worse); the plant changes, each controller keeps its nominal design.\n",
             "| controller | " + " | ".join(p.description for p in perts) + " |",
             "|" + "---|" * (len(perts) + 1)]
    for law, d in degradation.items():
        lines.append(f"| {_name(law)} | " + " | ".join(f"{_num(d[p.name], '+.1f')} %" if p.name in d else "–"
                                                      for p in perts) + " |")
    return "\n".join(lines) + "\n"


# Figures: one size, a 16:9 slide (inches at 110 dpi: 1320 × 742 px), legends below the panels.
SLIDE = (12.0, 6.75)
DPI = 110
_SPARE_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*", "h", "p", "<", ">", "d", "H", "8")
_PASSIVE_BEST_STYLE = dict(color="black", lw=1.2, ls="--")
_PASSIVE_BEST_MARKER = "x"
ERROR_BARS = ("error bars: ±1 standard deviation over seeds (sample, ddof = 1); in the Pareto "
              "plot pooled over the operating points; against speed, the rows are drawn a little "
              "apart along the speed axis (at most ±1.5 % of its span) so that their bars do not "
              "cover each other")
DODGE = 0.03  # total sideways spread of the rows in the speed figure, share of the speed span


class FigureStyle(NamedTuple):
    """How one row is drawn in every figure of ``railmr compare``: its registered colour, line
    and marker; ``hollow`` for a bound (never a result)."""

    color: str
    marker: str
    ls: str
    lw: float
    hollow: bool


def _marker(controller: str) -> str:
    """The row's registered marker; for a mode registered without one, a marker that no other
    registered mode uses (the same one in every figure: the registration order decides)."""
    if controller == PASSIVE_BEST:
        return _PASSIVE_BEST_MARKER
    if MODES[controller].marker:
        return MODES[controller].marker
    used = {e.marker for e in MODES.values()} | {_PASSIVE_BEST_MARKER}
    free = [m for m in _SPARE_MARKERS if m not in used] or list(_SPARE_MARKERS)
    unmarked = [n for n, e in MODES.items() if not e.marker]
    return free[unmarked.index(controller) % len(free)]


DESIGN_SHADE = 0.55  # a row MODE@MODEL: its law's colour times this (darker), its line the other kind


def figure_style(controller: str) -> FigureStyle:
    """The :class:`FigureStyle` of a row (a registered mode or ``passive-best``). A row
    ``MODE@MODEL`` (the law on another design model) keeps its law's marker, in a darker shade
    of its law's colour (:data:`DESIGN_SHADE`), dashed where its law is solid and solid where
    not: the same law, told apart."""
    mode, model = split_entry(controller)
    style = _PASSIVE_BEST_STYLE if mode == PASSIVE_BEST else MODES[mode].style
    color, ls = str(style.get("color", "k")), str(style.get("ls", "-"))
    if model is not None:
        # Imported here, as matplotlib in _new_figure: only the figures need it.
        from matplotlib.colors import to_hex, to_rgb

        color = to_hex(tuple(DESIGN_SHADE * c for c in to_rgb(color)))
        ls = "--" if ls == "-" else "-"
    return FigureStyle(color, _marker(mode), ls, float(style.get("lw", 1.0)), is_bound(controller))


def _point_kw(controller: str) -> dict:
    """``errorbar`` keywords of a row's markers (hollow for a bound)."""
    st = figure_style(controller)
    return dict(color=st.color, marker=st.marker, ms=7, mec=st.color, mew=1.3,
                mfc="none" if st.hollow else st.color, capsize=3, elinewidth=0.9, label=_name(controller))


def _pooled_std(stats: Sequence[Stat]) -> float:
    """Standard deviation over seeds pooled over operating points, √(Σ(nᵢ−1)sᵢ² / Σ(nᵢ−1));
    NaN with one seed (no spread to show)."""
    dof = sum(s.n - 1 for s in stats if s.n > 1)
    if dof == 0:
        return float("nan")
    return float(np.sqrt(sum((s.n - 1) * s.std ** 2 for s in stats if s.n > 1) / dof))


def _spread(values: Sequence[float]) -> Sequence[float] | None:
    """Error-bar half-lengths, or None when there is no spread (one seed): no bars drawn."""
    return None if not np.all(np.isfinite(values)) else values


def _legend_below(fig, ax) -> None:
    handles, labels = ax.get_legend_handles_labels()
    rows = max(1, math.ceil(len(labels) / 5))  # at most 5 columns, the rows evenly filled
    fig.legend(handles, labels, loc="outside lower center", ncol=max(1, math.ceil(len(labels) / rows)),
               fontsize=8, frameon=False)


def _new_figure(nrows: int, ncols: int):
    # Imported here: matplotlib costs start-up that the other commands need not pay. A bare
    # Figure (no pyplot): no global state, nothing to close, the Agg canvas writes the PNG.
    from matplotlib.figure import Figure

    fig = Figure(figsize=SLIDE, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def write_figures(summary: CompareSummary, out: Path) -> list[str]:
    """Comfort against speed, Pareto plots and the infeasible share; returns relative paths."""
    (out / "figures").mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, fig in (("comfort_vs_speed", speed_figure(summary)), ("pareto", pareto_figure(summary)),
                      ("infeasible", infeasible_figure(summary))):
        if fig is not None:
            path = f"figures/{stem}.png"
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=DPI)
            atomic_io.write_bytes(out / path, buf.getvalue())  # whole or the earlier figure
            paths.append(path)
    return paths


def speed_figure(summary: CompareSummary):
    """Car-body Wb RMS and Sperling Wz against speed, one column per track and level (one row
    of two panels for a single track): mean over seeds, ±1 standard deviation as error bars.
    None when no operating point names its speed."""
    if not any(r.condition.speed_kmh is not None for r in summary.rankings):
        return None
    tracks = list(dict.fromkeys((r.condition.track, r.condition.level) for r in summary.rankings))
    fig, axes = _new_figure(1, 2) if len(tracks) == 1 else _new_figure(2, len(tracks))
    panels = [(axes[0, 0], axes[0, 1])] if len(tracks) == 1 else [(axes[0, j], axes[1, j])
                                                                  for j in range(len(tracks))]
    n_seeds = max((row.wb.n for r in summary.rankings for row in r.rows), default=1)
    for (trk, lvl), (top, bottom) in zip(tracks, panels):
        here = sorted((r for r in summary.rankings if (r.condition.track, r.condition.level) == (trk, lvl)),
                      key=lambda r: r.condition.speed_kmh or 0)
        speeds = [r.condition.speed_kmh or 0.0 for r in here]
        span = (max(speeds) - min(speeds)) or 0.2 * max(speeds) or 1.0
        order = list(summary.controllers)
        for name in order:
            pts = [(r.condition.speed_kmh, row) for r in here for row in r.rows if row.controller == name]
            if not pts:
                continue
            # Each row a little apart (same offset at every speed): bars at one speed stay apart.
            shift = DODGE * span * (order.index(name) / max(1, len(order) - 1) - 0.5)
            v = [p[0] + shift for p in pts]
            st = figure_style(name)
            kw = dict(_point_kw(name), ls=st.ls, lw=st.lw, ms=5)
            top.errorbar(v, [1e3 * row.wb.mean for _, row in pts],
                         yerr=[1e3 * row.wb.std for _, row in pts] if n_seeds > 1 else None, **kw)
            bottom.errorbar(v, [row.wz.mean for _, row in pts],
                            yerr=[row.wz.std for _, row in pts] if n_seeds > 1 else None, **kw)
        level = here[0].condition.level_label()
        top.set(title=f"{trk} (level {level}): car-body Wb RMS", ylabel="car-body Wb RMS (10⁻³ m/s²)")
        bottom.set(title=f"{trk} (level {level}): Sperling Wz", ylabel="car-body Sperling Wz")
        for ax in (top, bottom):
            ax.set(xlabel="speed (km/h; the rows a little apart)")
            ax.set_xticks(sorted(set(speeds)))  # the operating points, not the offsets
            ax.grid(alpha=0.3)
    fig.suptitle("Ride comfort against speed: mean over " + (
        f"{n_seeds} seeds; error bars ±1 standard deviation over seeds" if n_seeds > 1 else "one seed"))
    _legend_below(fig, panels[0][0])
    return fig


def pareto_figure(summary: CompareSummary):
    """Car-body Wb RMS against suspension travel and against damper force, one point per row
    (mean over every run); error bars: ±1 standard deviation over seeds, pooled over the
    operating points (:func:`_pooled_std`)."""
    fig, axes = _new_figure(1, 2)
    travel_ax, force_ax = axes[0]
    stats = {name: [row for r in summary.rankings for row in r.rows if row.controller == name]
             for name in summary.controllers}
    several = any(row.wb.n > 1 for rows in stats.values() for row in rows)
    for name, s in summary.controllers.items():
        rows = stats[name]
        wb = 1e3 * s.comfort["car"]["wb_rms"]
        wb_err = 1e3 * _pooled_std([row.wb for row in rows])
        kw = dict(_point_kw(name), ls="none")
        travel_ax.errorbar(1e3 * s.travel_rms, wb, xerr=_spread([1e3 * _pooled_std([r.travel for r in rows])]),
                           yerr=_spread([wb_err]), **kw)
        force_ax.errorbar(s.force_rms, wb, xerr=_spread([_pooled_std([r.force for r in rows])]),
                          yerr=_spread([wb_err]), **kw)
    travel_ax.set(xlabel="secondary suspension travel RMS (mm)", ylabel="car-body Wb RMS (10⁻³ m/s²)",
                  title="comfort against travel")
    force_ax.set(xlabel="damper force RMS (N)", ylabel="car-body Wb RMS (10⁻³ m/s²)",
                 title="comfort against damper force")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
    fig.suptitle("Comfort, travel and force: mean over every run; hollow markers: a bound, not a result"
                 + ("\nerror bars: ±1 standard deviation over seeds, pooled over the operating points"
                    if several else ""))
    _legend_below(fig, travel_ax)
    return fig


def infeasible_figure(summary: CompareSummary):
    """Share of time each row's desired force is infeasible (mean over every run), one bar per
    row with a desired force; None when no row has one."""
    names = [n for n, s in summary.controllers.items() if np.isfinite(s.infeasible)]
    if not names:
        return None
    fig, axes = _new_figure(1, 1)
    ax = axes[0, 0]
    for i, n in enumerate(names):
        st = figure_style(n)
        ax.barh(i, 100 * summary.controllers[n].infeasible, color="none" if st.hollow else st.color,
                edgecolor=st.color, hatch="//" if st.hollow else None, lw=1.2)
    ax.set_yticks(range(len(names)), [_name(n) for n in names])
    ax.invert_yaxis()
    ax.set(xlabel="share of time the desired force is infeasible (f_d·δ̇ > 0), %",
           title="What the semiactive constraint takes away (mean over every run; hatched: a bound)")
    ax.grid(alpha=0.3, axis="x")
    return fig
