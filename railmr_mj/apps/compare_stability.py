"""The stability margin of a ``railmr compare --model full`` row (docs/lateral.md, "Comparing lateral laws").

Two numbers per row:

* the **linear critical speed** (km/h, :func:`railmr_mj.analysis.stability.critical_speed` on
  :data:`STABILITY_GRID_KMH`) where the row is linear: every device viscous or an MR damper held
  at a fixed voltage. The vertical dampers enter (their roll damping couples to the lateral
  motion; the car body's heave and pitch do not): ``csz`` for ``passive``, ``passive-best`` and
  the lateral modes, an MR damper at 0 V / Vmax for ``passive-off`` / ``passive-on``. In the
  lateral positions: the passive ``csy`` and Maxwell yaw dampers, or MR dampers at a fixed
  voltage (``lateral-passive-off``/``-on``, or a vertical mode on a ``[lateral_devices]`` table
  with devices). Each MR damper at a fixed voltage is **linearised as its energy-equivalent
  viscous damper** c_eq = −∫F·δ̇ dt / ∫δ̇² dt over a sine of rate amplitude
  :data:`LINEARISATION_RATE` at :data:`LINEARISATION_FREQUENCY`, the passive vehicle's hunting
  frequency (``reproduction.investigation.equivalent_damping``): in the vertical positions as
  csz = c_eq, in the lateral ones added as c_eq·JᵢᵀJᵢ on each device's line. An MR damper is no
  linear element: c_eq depends on the amplitude (below its yield force the Spencer damper is
  its series dashpot), so the number is the critical speed of that viscous stand-in, not of
  the MR damper. A semiactive law, vertical or lateral, has no linear critical speed (None);
* the **highest grid speed at which every run of the row stayed bounded** (km/h,
  :func:`bounded_to`): a run that diverges (``SimulationDiverged``: a coordinate beyond 1 m) is
  data; a short run beyond the critical speed may not have diverged yet.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from controllers.lateral_laws import FIXED, LATERAL_LAWS
from railmr_mj.analysis.stability import critical_speed
from railmr_mj.model.params import load_params
from railmr_mj.model.vehicle_full import (
    full_vehicle,
    full_vehicle_system,
    lateral_device_lines,
    load_full_params,
    with_devices,
)
from railmr_mj.model.vehicle_kinematics import line_rows
from railmr_mj.reproduction.investigation import equivalent_damping

__all__ = ["Margin", "STABILITY_GRID_KMH", "LINEARISATION_RATE", "LINEARISATION_FREQUENCY",
           "DIVERGED", "is_diverged", "linear_margin", "bounded_to"]

KMH = 3.6
STABILITY_GRID_KMH = np.arange(50.0, 1000.0 + 1e-9, 50.0)  # km/h: bracket (ζ_min crosses once), then bisect
LINEARISATION_RATE = 0.05  # m/s, rate amplitude of the sine the fixed-voltage damper is linearised on
LINEARISATION_FREQUENCY = 3.777  # Hz, the passive full vehicle's hunting frequency (docs/lateral.md)
# The vertical modes whose MR dampers hold one voltage (share of Vmax), as FIXED for the lateral ones.
VERTICAL_FIXED = {"passive-off": 0.0, "passive-on": 1.0}
DIVERGED = "SimulationDiverged"  # a failed run's error type when it diverged (error.json)


def is_diverged(row: Mapping[str, Any]) -> bool:
    """Whether a results-table row is a run that diverged (data, not a failure to run)."""
    return row.get("status") == "failed" and str(row.get("error") or "").startswith(DIVERGED)


@dataclass(frozen=True)
class Margin:
    """A row's linear stability: ``critical_kmh`` (None: not defined for the row, or stable or
    unstable over the whole grid, as ``status`` says) and how its lateral plane was linearised."""

    critical_kmh: float | None
    status: str  # "critical", "stable", "unstable" or "semiactive"
    linearisation: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _lateral_law(mode: str, law: str, active: bool) -> str | None:
    """The lateral mode a run of ``mode`` applies (as ``analytic_lateral.lateral_setup``
    chooses it); None for the passive vehicle (no devices, no law)."""
    if mode in LATERAL_LAWS:
        return mode
    if law:
        return f"lateral-{law}" if law in FIXED else law
    if not active:
        return None
    return "lateral-passive-on" if mode == "passive-on" else "lateral-passive-off"


@functools.lru_cache(maxsize=64)
def linear_margin(mode: str, params: str | None) -> Margin:
    """The linear critical speed of the row ``mode`` on the full vehicle of ``params`` (module
    docstring); a ``[lateral_devices]`` law the run would refuse is a ValueError there, not here."""
    full = load_full_params(params)
    if mode in VERTICAL_FIXED:
        volts = VERTICAL_FIXED[mode]
        c_v = _c_eq(full.params, volts)
        full = dataclasses.replace(full, params=full.params.replace("vehicle", csz=c_v))
        vertical = f"vertical MR dampers at {_volts(volts)} as csz = {c_v:.4g} N·s/m"
    elif mode == "passive" or mode in LATERAL_LAWS:
        vertical = f"csz = {full.params.vehicle.csz:.4g} N·s/m"
    else:
        return Margin(None, "semiactive", f"{mode}: a semiactive vertical law, no linear model")
    table = full.lateral.devices
    law = _lateral_law(mode, table.law, table.active)
    if law is None:
        text = f"{vertical}; lateral: csy and the Maxwell yaw dampers"
        return _margin(lambda v: full_vehicle_system(full, v), text)
    entry = LATERAL_LAWS.get(law)
    if entry is None or entry.kind != "fixed":
        return Margin(None, "semiactive", f"{law}: a semiactive lateral law, no linear model")
    devices = table if table.active else dataclasses.replace(table, devices="mr")
    fp = with_devices(full, devices)
    vehicle = full_vehicle(fp)
    rows = np.array([line_rows(vehicle, line)[0] for _name, line in lateral_device_lines(fp)])
    c_eq = _c_eq(load_params(damper=devices.damper), FIXED[entry.fixed])
    added = c_eq * rows.T @ rows  # a viscous c_eq on each device's line: force −c_eq·δ̇

    def model(v: float):
        s = full_vehicle_system(fp, v)
        return dataclasses.replace(s, damping=s.damping + added)

    text = (f"{vertical}; lateral: MR dampers ({devices.devices}, damper {devices.damper}) at "
            f"{_volts(FIXED[entry.fixed])} as c_eq = {c_eq:.4g} N·s/m")
    return _margin(model, text)


def _volts(share: float) -> str:
    return "Vmax" if share > 0 else "0 V"


def _c_eq(damper, share: float) -> float:
    """The energy-equivalent viscous c (N·s/m) of the damper set ``damper`` at 0 V (share 0) or
    Vmax (share 1) on the linearisation sine (module docstring)."""
    eq = equivalent_damping(damper, np.array([LINEARISATION_RATE]), frequency=LINEARISATION_FREQUENCY)
    return float(eq["c_max" if share > 0 else "c_0V"][0])


def _margin(model, text: str) -> Margin:
    res = critical_speed(model, STABILITY_GRID_KMH / KMH)
    vc = None if res.critical_speed is None else KMH * res.critical_speed
    return Margin(vc, res.status, text)


def bounded_to(outcomes: Sequence[tuple[float | None, bool]]) -> float | None:
    """The highest speed (km/h) at which every run stayed bounded, from (speed, diverged) of a
    row's finished or diverged runs; None when no run names its speed or every speed had a
    diverged run."""
    speeds = {s for s, _ in outcomes if s is not None}
    bad = {s for s, d in outcomes if s is not None and d}
    good = sorted(speeds - bad)
    return good[-1] if good else None
