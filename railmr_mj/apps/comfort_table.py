"""The ride-comfort table that ``railmr run`` prints (indices of docs/model.md §8)."""

from __future__ import annotations

from typing import Mapping, Sequence

from railmr_mj.analysis.comfort import INDEX_UNITS, INDICES, sperling_band

__all__ = ["comfort_table"]


def _cell(value: float | None) -> str:
    return f"{value:11.4g}" if value is not None else f"{'–':>11}"


def comfort_table(block: Mapping[str, Mapping[str, float | None]], notes: Sequence[str]) -> str:
    """Locations as rows, indices as columns (units in the header), Wz with its rating band."""
    head = "  ".join(f"{i:>11}" for i in INDICES)
    units = "  ".join(f"{'(' + INDEX_UNITS[i] + ')':>11}" for i in INDICES)
    w = max([5, *map(len, block)])  # the floor positions of a flexible car body are longer
    lines = ["ride comfort (Wb weighting unless named; docs/model.md §8):",
             f"  {'':<{w}}{head}", f"  {'':<{w}}{units}"]
    for loc, values in block.items():
        lines.append(f"  {loc:<{w}}" + "  ".join(_cell(values[i]) for i in INDICES))
    lines.append("  Sperling Wz: " + "; ".join(
        f"{loc} {v['sperling_wz']:.2f} {sperling_band(v['sperling_wz'])}" for loc, v in block.items()
        if v["sperling_wz"] is not None))
    lines += [f"  note: {n}" for n in notes]
    return "\n".join(lines)
