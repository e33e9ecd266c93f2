"""What ``railmr damper map`` runs: bands × speeds × tracks × levels × seeds, as sweep cases.

At each operating point (speed, track, level) of the grid, over its seeds:

* **band** cases: the chosen law (``law``, default :data:`DEFAULT_LAW`) on the ideal
  semiactive device held inside (c_Off, c_On) for every c_Off ≤ c_On of the two axes
  (``RunSpec.device_band``); c_Off = c_On is the viscous damper c; with a τ axis
  (``response_times``, s) each band again for every τ > 0, the device's coefficient lagging
  with that time constant (``RunSpec.device_band`` = (c_Off, c_On, τ));
* **unbounded**: the same law on the ideal semiactive device with its own range 0 … ∞, the
  scale the band-limited gains are read against;
* **passive-best**: ``railmr compare``'s best viscous damper (found on its tuning seeds by
  :mod:`railmr_mj.analysis.passive_best`, cached in ``passive-best/``), run on the map's seeds;
* **markers**: Passive Off and Passive On of each marked damper set (``paper``, ``railway``
  and any ``--damper``), whose runs give the set's equivalent c_Off and c_On
  (:func:`railmr_mj.analysis.damper_map.equivalent_damping`).

Every case is a :class:`~railmr_mj.apps.sweep_spec.Case` (stable ids, one folder each,
resumable, pool or Dask), built from one :class:`~railmr_mj.apps.sweep_spec.SweepSpec`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.registry import MODES
from railmr_mj.apps.compare_spec import PASSIVE_BEST, CompareSpec, Condition, compare_cases
from railmr_mj.apps.sweep_spec import Case, SweepError, SweepSpec
from railmr_mj.messages import unknown_name
from railmr_mj.model.params import DEFAULT_DAMPER

__all__ = ["DEFAULT_LAW", "MARKED_DAMPERS", "DEVICE", "MapSpec", "MapCase", "map_cases", "band_cases",
           "realisable_laws",
           "KIND_BAND", "KIND_UNBOUNDED", "KIND_PASSIVE_BEST", "KIND_OFF", "KIND_ON"]

# The comfort LQG's desired force: compare ranks it and clipped-optimal first (docs/benchmarks.md,
# level 1), and on a force device the two are one law (clipped-optimal's is the same desired force,
# its voltage rule unused); it reads measured accelerations only.
DEFAULT_LAW = "semiactive-comfort"
MARKED_DAMPERS = (DEFAULT_DAMPER, "railway")  # always marked; --damper adds more
DEVICE = "ideal-semiactive"
KIND_BAND, KIND_UNBOUNDED, KIND_PASSIVE_BEST, KIND_OFF, KIND_ON = (
    "band", "unbounded", PASSIVE_BEST, "passive-off", "passive-on")


def realisable_laws() -> tuple[str, ...]:
    """The controlled modes that are not bounds: each gives a desired force the device applies."""
    return tuple(n for n, e in MODES.items() if e.factory is not None and not e.reference)


@dataclass(frozen=True)
class MapSpec:
    """A damper map: the ``law`` on the bands ``c_off`` × ``c_on`` (N·s/m) at every operating
    point of ``grid`` (its modes are unused: the map sets each case's), with ``dampers`` marked.
    ``response_times`` (s, ascending, 0 first; :func:`~railmr_mj.analysis.damper_map.parse_response_times`):
    the τ axis, a map per τ; empty (default): the instantaneous device only, the map as it was."""

    grid: SweepSpec
    c_off: tuple[float, ...]
    c_on: tuple[float, ...]
    law: str = DEFAULT_LAW
    dampers: tuple[str, ...] = MARKED_DAMPERS
    response_times: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.law not in realisable_laws():
            raise SweepError(unknown_name("--law", self.law, realisable_laws()))
        if not any(a <= b for a in self.c_off for b in self.c_on):
            raise SweepError(f"no band has c_Off <= c_On: --c-off from {min(self.c_off):g} and "
                             f"--c-on up to {max(self.c_on):g} N·s/m")
        # Each set checked (a file made absolute) as the sweep checks its --damper.
        resolved = [dataclasses.replace(self.grid, damper=d).damper for d in self.dampers]
        object.__setattr__(self, "dampers", tuple(dict.fromkeys(resolved)))
        object.__setattr__(self, "c_off", tuple(float(c) for c in self.c_off))
        object.__setattr__(self, "c_on", tuple(float(c) for c in self.c_on))
        taus = tuple(float(t) for t in self.response_times)
        if taus and (taus[0] != 0.0 or any(not (math.isfinite(t) and a < t) for a, t in zip(taus, taus[1:]))):
            raise SweepError(f"the response times must ascend from 0 s (finite), got {taus}")
        object.__setattr__(self, "response_times", taus)

    @property
    def bands(self) -> list[tuple[float, float]]:
        """Every (c_Off, c_On) of the axes with c_Off ≤ c_On (a damper's floor below its ceiling)."""
        return [(a, b) for a in self.c_off for b in self.c_on if a <= b]

    def to_dict(self) -> dict[str, Any]:
        """The fields; ``response_time`` (s) only with a τ axis (a map without one: as it was)."""
        d = {"grid": self.grid.to_dict(), "c_off": list(self.c_off), "c_on": list(self.c_on),
             "law": self.law, "dampers": list(self.dampers)}
        if self.response_times:
            d["response_time"] = list(self.response_times)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MapSpec":
        return cls(SweepSpec(**d["grid"]), tuple(d["c_off"]), tuple(d["c_on"]), d["law"],
                   tuple(d["dampers"]), tuple(d.get("response_time", ())))


@dataclass(frozen=True)
class MapCase:
    """One run of the map: what it is for (``kind``, the damper set of a marker, the band) and
    the case."""

    kind: str
    case: Case
    damper: str | None = None
    band: tuple[float, float] | None = None
    response_time: float = 0.0  # τ (s) of a band case

    @property
    def condition(self) -> Condition:
        return Condition(self.case.speed_kmh, self.case.track, self.case.level)


def _law_grid(spec: MapSpec) -> SweepSpec:
    return dataclasses.replace(spec.grid, modes=(spec.law,))


def band_cases(spec: MapSpec, law: list[Case]) -> list[MapCase]:
    """The band cases of the law's cases ``law``: every band at τ = 0 (the instantaneous device,
    ``device_band`` = (c_Off, c_On): the ids of a map without a τ axis), then every band again
    at each τ > 0 of the τ axis (``device_band`` = (c_Off, c_On, τ))."""
    out = []
    for band in spec.bands:
        out += [MapCase(KIND_BAND, dataclasses.replace(c, device=DEVICE, device_band=band), band=band)
                for c in law]
    for tau in spec.response_times[1:]:
        for band in spec.bands:
            out += [MapCase(KIND_BAND, dataclasses.replace(c, device=DEVICE, device_band=band + (tau,)),
                            band=band, response_time=tau) for c in law]
    return out


def map_cases(spec: MapSpec, out: Path, log=print) -> tuple[list[MapCase], dict]:
    """Every case of the map, and the passive-best search results by condition (searched once
    into ``out/passive-best/``, as ``railmr compare`` does, then read back)."""
    compare = CompareSpec((spec.law, PASSIVE_BEST), _law_grid(spec))
    cases, best = compare_cases(compare, out, log)
    law = [c.case for c in cases if c.controller == spec.law]
    out_cases = [MapCase(KIND_PASSIVE_BEST, c.case) for c in cases if c.controller == PASSIVE_BEST]
    out_cases += [MapCase(KIND_UNBOUNDED, dataclasses.replace(c, device=DEVICE)) for c in law]
    out_cases += band_cases(spec, law)
    for damper in spec.dampers:
        grid = dataclasses.replace(spec.grid, modes=(KIND_OFF, KIND_ON), damper=damper)
        out_cases += [MapCase(c.mode, c, damper=damper) for c in grid.cases()]
    return out_cases, best
