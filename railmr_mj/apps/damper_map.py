"""The numbers of ``railmr damper map``: from the results table of its runs, the typed map.

:func:`summarize_map` turns the table rows of the cases of :mod:`railmr_mj.apps.damper_map_spec`
into a :class:`DamperMap` (what ``map.json`` holds): per operating point, the Wb RMS and the
comfort gain of every band over the best passive damper, the unbounded device's gain, where the
gain crosses zero, and the marked dampers at their equivalent c_Off, c_On
(:mod:`railmr_mj.analysis.damper_map`), and with a τ axis the same per response time
(:class:`ResponseMap`). :mod:`railmr_mj.apps.damper_map_run` runs the map.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from railmr_mj.analysis.comfort import LOCATIONS, metric_name
from railmr_mj.analysis.damper_map import equivalent_damping, gain_pct, interpolate, zero_crossing
from railmr_mj.apps.compare_spec import Condition
from railmr_mj.apps.damper_map_spec import (
    KIND_BAND,
    KIND_OFF,
    KIND_ON,
    KIND_PASSIVE_BEST,
    KIND_UNBOUNDED,
    MapCase,
    MapSpec,
)

__all__ = ["Marker", "ResponseMap", "ConditionMap", "DamperMap", "summarize_map", "RESPONSE_MODEL"]

POWER, FORCE = "damper_power", "rms_damper_force"  # the results table's columns (W, N)
RESPONSE_MODEL = ("dc/dt = (c_cmd − c)/τ: the device's coefficient c (N·s/m, in [c_Off, c_On]) lags "
                  "the instantaneous band device's c_cmd with time constant τ (s); force −c·δ̇")


@dataclass(frozen=True)
class Marker:
    """A damper set on the map: its equivalent c_Off and c_On (N·s/m, mean over the seeds of
    its Passive Off and Passive On runs here) and the car-body gain (%) the map gives at that
    band (bilinear; NaN outside the grid)."""

    damper: str
    c_off: float
    c_on: float
    gain_pct: float

    def to_dict(self) -> dict[str, Any]:
        return {"damper": self.damper, "c_off": self.c_off, "c_on": self.c_on, "gain_pct": self.gain_pct}


def _best(g: np.ndarray) -> tuple[int, int, float] | None:
    if not np.isfinite(g).any():
        return None
    i, j = np.unravel_index(np.nanargmax(g), g.shape)
    return int(i), int(j), float(g[i, j])


def _grid_dict(grid: "ResponseMap | ConditionMap") -> dict[str, Any]:
    """The band grid's JSON keys, shared by a map and each of its response times' maps."""
    best = grid.best_band()
    return {"wb_rms": {k: v.tolist() for k, v in grid.wb.items()},
            "gain_pct": {k: v.tolist() for k, v in grid.gain_pct.items()},
            "zero_crossing_c_on": list(grid.zero_crossing),
            "floor_limit_c_off": list(grid.floor_limit),
            "best_band": None if best is None else {"c_off_index": best[0], "c_on_index": best[1],
                                                    "gain_pct": best[2]}}


@dataclass(frozen=True)
class ResponseMap:
    """The map at one operating point and one response time ``tau`` (s): as
    :class:`ConditionMap`'s grids (Wb RMS in m/s², gains in %, zero crossings in N·s/m), and
    ``marker_gain_pct`` the car-body gain at each marked damper's band (the markers' order)."""

    tau: float
    wb: Mapping[str, np.ndarray]
    gain_pct: Mapping[str, np.ndarray]
    zero_crossing: tuple[float | None, ...]
    floor_limit: tuple[float | None, ...]
    marker_gain_pct: tuple[float, ...]

    def best_band(self) -> tuple[int, int, float] | None:
        """(i, j, car-body gain %) of the best band at this τ; None if none ran."""
        return _best(self.gain_pct["car"])

    def to_dict(self) -> dict[str, Any]:
        return {"tau_s": self.tau, **_grid_dict(self), "marker_gain_pct": list(self.marker_gain_pct)}


@dataclass(frozen=True)
class ConditionMap:
    """The map at one operating point (means over seeds; Wb RMS in m/s², gains in %).

    ``gain_pct[location][i][j]`` is the gain of band (c_off[i], c_on[j]) over the best passive
    damper at that location (``car`` and the passenger points ``fr fl rr rl``), NaN where
    c_Off > c_On or a run failed; ``zero_crossing`` per c_off[i] the c_On (N·s/m) at which the
    car-body gain turns positive, ``floor_limit`` per c_on[j] the c_Off at which it turns
    ≤ 0 as the floor rises (None: it does not on the grid). ``responses``: the map per
    response time of the τ axis (τ = 0 first, the numbers above), empty without one.
    """

    condition: Condition
    passive_best_csz: float
    passive_best_wb: Mapping[str, float]
    unbounded_wb: Mapping[str, float]
    unbounded_gain_pct: Mapping[str, float]
    wb: Mapping[str, np.ndarray]
    gain_pct: Mapping[str, np.ndarray]
    zero_crossing: tuple[float | None, ...]
    floor_limit: tuple[float | None, ...]
    markers: tuple[Marker, ...]
    responses: tuple[ResponseMap, ...] = ()

    def best_band(self) -> tuple[int, int, float] | None:
        """(i, j, car-body gain %) of the best band of the grid, (c_off[i], c_on[j]); None if
        none ran."""
        return _best(self.gain_pct["car"])

    def to_dict(self) -> dict[str, Any]:
        d = self._base_dict()
        if self.responses:  # a new key; the others hold τ = 0 as without a τ axis
            d["response_time"] = [r.to_dict() for r in self.responses]
        return d

    def _base_dict(self) -> dict[str, Any]:
        return {"condition": {**self.condition.to_dict(), "level_label": self.condition.level_label()},
                "passive_best": {"csz": self.passive_best_csz, "wb_rms": dict(self.passive_best_wb)},
                "unbounded": {"wb_rms": dict(self.unbounded_wb), "gain_pct": dict(self.unbounded_gain_pct)},
                **_grid_dict(self),
                "markers": [m.to_dict() for m in self.markers]}


@dataclass(frozen=True)
class DamperMap:
    """What ``map.json`` holds: the spec, the axes (N·s/m), one :class:`ConditionMap` per
    operating point. ``runs`` (the counts of this call: total, skipped, completed, failed,
    missing) goes to map.md, not map.json, so a resumed map's file is the same bytes."""

    spec: MapSpec
    conditions: tuple[ConditionMap, ...]
    runs: Mapping[str, int]

    def to_dict(self) -> dict[str, Any]:
        d = self._base_dict()
        if self.spec.response_times:  # new keys only: a map without a τ axis is as it was
            d["response_time_s"] = list(self.spec.response_times)
            d["response_model"] = RESPONSE_MODEL
        return d

    def _base_dict(self) -> dict[str, Any]:
        return {"law": self.spec.law, "device": "ideal-semiactive", "criterion": "comfort_car_wb_rms",
                "units": {"c": "N·s/m", "wb_rms": "m/s²", "gain_pct": "%"},
                "gain": "100·(1 − Wb RMS of the band / Wb RMS of the best passive damper), mean "
                        "over seeds; > 0: the band-limited law is better",
                "marker_c": "c_eq = F_rms² / (−P̄) of the damper's Passive Off (c_off) and Passive "
                            "On (c_on) runs here: the viscous damper with the same RMS force and "
                            "dissipated power",
                "c_off": list(self.spec.c_off), "c_on": list(self.spec.c_on),
                "locations": list(LOCATIONS), "conditions": [c.to_dict() for c in self.conditions],
                "spec": self.spec.to_dict()}


def _mean(rows: Sequence[Mapping[str, Any]], column: str) -> float:
    values = [r[column] for r in rows if r["status"] == "ok" and r[column] is not None]
    return float(np.mean(values)) if values else float("nan")


def summarize_map(spec: MapSpec, cases: Sequence[MapCase], rows: Sequence[Mapping[str, Any]],
                  csz: Mapping[Condition, float], runs: Mapping[str, int]) -> DamperMap:
    """The map from the results table's rows (one per case, every metric a column)."""
    by_id = {r["run_id"]: r for r in rows}
    groups: dict[tuple, list] = defaultdict(list)
    for c in cases:
        groups[(c.condition, c.kind, c.band, c.damper, c.response_time)].append(by_id[c.case.run_id])
    conditions = list(dict.fromkeys(c.condition for c in cases))
    out = []
    for cond in conditions:
        def wb(kind, band=None, location="car", tau=0.0):
            return _mean(groups.get((cond, kind, band, None, tau), []), metric_name(location, "wb_rms"))

        ref = {loc: wb(KIND_PASSIVE_BEST, location=loc) for loc in LOCATIONS}
        unb = {loc: wb(KIND_UNBOUNDED, location=loc) for loc in LOCATIONS}
        grid_wb, gains, crossing, floor = _grids(spec, wb, ref, 0.0)
        markers = []
        for damper in spec.dampers:
            c_eq = []
            for kind in (KIND_OFF, KIND_ON):
                rs = [r for r in groups.get((cond, kind, None, damper, 0.0), []) if r["status"] == "ok"]
                c_eq.append(float(np.mean([equivalent_damping(r[FORCE], r[POWER]) for r in rs]))
                            if rs else float("nan"))
            markers.append(Marker(damper, c_eq[0], c_eq[1],
                                  interpolate(spec.c_off, spec.c_on, gains["car"], c_eq[0], c_eq[1])))
        responses = []
        for tau in spec.response_times:
            r_wb, r_gains, r_crossing, r_floor = _grids(spec, wb, ref, tau)
            responses.append(ResponseMap(tau, r_wb, r_gains, r_crossing, r_floor, tuple(
                interpolate(spec.c_off, spec.c_on, r_gains["car"], mk.c_off, mk.c_on) for mk in markers)))
        out.append(ConditionMap(cond, csz[cond], ref, unb, {loc: gain_pct(unb[loc], ref[loc]) for loc in LOCATIONS},
                                grid_wb, gains, crossing, floor, tuple(markers), tuple(responses)))
    return DamperMap(spec, tuple(out), dict(runs))


def _grids(spec: MapSpec, wb, ref: Mapping[str, float], tau: float):
    """The band grids at response time ``tau`` (s): Wb RMS and gains per location (NaN where
    c_Off > c_On), the car-body gain's zero crossings along c_On and along c_Off."""
    shape = (len(spec.c_off), len(spec.c_on))
    grid_wb = {loc: np.full(shape, np.nan) for loc in LOCATIONS}
    for i, a in enumerate(spec.c_off):
        for j, b in enumerate(spec.c_on):
            if a <= b:
                for loc in LOCATIONS:
                    grid_wb[loc][i, j] = wb(KIND_BAND, (a, b), loc, tau)
    gains = {loc: 100.0 * (1.0 - grid_wb[loc] / ref[loc]) for loc in LOCATIONS}
    crossing = tuple(zero_crossing(spec.c_on, gains["car"][i]) for i in range(len(spec.c_off)))
    floor = tuple(zero_crossing(spec.c_off, gains["car"][:, j], rising=False) for j in range(len(spec.c_on)))
    return grid_wb, gains, crossing, floor
