"""Typed results of ``railmr reproduce``: what :mod:`.reproduce` measures, and what
:mod:`.report`, :mod:`.claims` and :mod:`.figures` read (SI units throughout).

Frozen dataclasses, one per stage: :class:`Calibration`, :class:`RandomTable` (Table 3 runs),
:class:`PeriodicResult`, the parts of the :class:`Investigation` and the whole
:class:`ReproductionResult`. Readers use attributes; labels that used to be dictionary keys built
with f-strings (``"paper LQR, ideal actuator"``) are built here, once, by the ``to_dict``
methods, for the JSON files only.

JSON: ``to_dict()`` gives the record's fields as plain containers (one level deep, in the order
of ``results.json``); :func:`jsonable` converts a record, recursively, to what ``json.dumps``
writes. ``table3.json``, ``results.json`` and the return value of ``reproduce`` keep the keys and
values they had when these were dicts.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from railmr_mj.jsonable import jsonable
from railmr_mj.vocabulary import TABLE3_KEYS

__all__ = [
    "jsonable", "Settings", "Claim", "RowSummary", "Calibration", "Table3", "RandomTable",
    "PeriodicResult", "LevelSweep", "EstimatorTrack", "EffectiveDamping", "CarBodyModes",
    "DeviceRun", "IdealDevices", "IdealSpectral", "ViscousSweep", "EstimateChange",
    "Claim7Check", "InitialEstimateCheck", "Investigation", "DamperSide", "DamperComparison",
    "ReproductionResult",
    "ORACLE_PAPER", "ORACLE_COMFORT", "PAPER_GAINS", "COMFORT_GAINS", "ACTUATOR",
    "IDEAL_SEMIACTIVE", "BAND_0_ON", "BAND_OFF_ON",
]

Rms = Mapping[str, float]
"""RMS of the Table 3 quantities: {key of :data:`railmr_mj.vocabulary.TABLE3_KEYS`: value}."""


class _Record:
    """``to_dict``: the fields in declaration order (the JSON keys)."""

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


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
    damper: str = "paper"  # the named MR damper set of the MR rows (params.DAMPER_SETS)
    vehicle: str = "paper"  # the named vehicle or vehicle file of every run (params.VEHICLES)


# --------------------------------------------------------------------------------------------
# Claims, runs, calibration, Table 3
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Claim(_Record):
    """One claim checked against measured numbers (:mod:`.claims`).

    ``status`` is PASS, FAIL or REPORTED (no threshold); ``passed`` the same as True, False or
    None; ``kind`` "paper claim" or "model property"; ``numbers`` the measured values behind it.
    """

    id: str
    claim: str
    status: str
    kind: str
    note: str
    passed: bool | None
    evidence: str
    numbers: Mapping[str, Any]


_OPTIONAL = ("infeasible_of", "desired_rms", "mean_voltage")


@dataclass(frozen=True)
class RowSummary(_Record):
    """One run of one row: Table 3 RMS, force sizes, damper power and infeasibility.

    ``force_rms`` (N) is the viscous force csz·δ̇ for the Passive row (``mr`` False), the MR
    force otherwise; ``power`` (W) is the mean f·δ̇ per damper; ``infeasible`` the share of time
    the desired force (or, for the fixed-voltage rows, the damper's own force: ``infeasible_of``)
    has f·δ̇ > 0. ``desired_rms`` (N) and ``mean_voltage`` (V) only for controlled rows.
    """

    rms: Rms
    wall_time_s: float
    rate_rms: float
    deflection_rms: float
    force_rms: float
    power: tuple[float, ...]
    infeasible: float
    mr: bool
    infeasible_of: str | None = None
    desired_rms: float | None = None
    mean_voltage: float | None = None

    def to_dict(self) -> dict:
        d = super().to_dict()
        d["power"] = list(self.power)
        return {k: v for k, v in d.items() if not (k in _OPTIONAL and v is None)}


@dataclass(frozen=True)
class Calibration(_Record):
    """The track level: the one calibrated quantity (``level`` from the analytic passive runs of
    these seeds, ``level_spectral`` the exact ensemble level)."""

    spectrum: str
    level: float
    level_spectral: float
    target_vertical: float
    method: str
    passive_vertical_at_level_1: tuple[float, ...]

    def to_dict(self) -> dict:
        return {**super().to_dict(), "passive_vertical_at_level_1": list(self.passive_vertical_at_level_1)}


@dataclass(frozen=True)
class Table3(_Record):
    """``table3.json``: {row: RMS} mean over seeds, the paper's, and the spread (std over seeds);
    ``metrics``: {row: every registered metric, mean over seeds} with their ``units``."""

    rms: Mapping[str, Rms]
    paper: Mapping[str, Rms]
    spread: Mapping[str, Rms]
    metrics: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class RandomTable:
    """Table 3 runs (random input), every row and seed.

    ``results`` (the first seed's run of each row) and ``psds`` ({row: (f Hz, {key: PSD})},
    averaged over seeds) are for the figures and not written to JSON; ``metrics`` holds every
    registered metric of each row, mean over seeds.
    """

    per_seed: Mapping[str, tuple[RowSummary, ...]]
    rms: Mapping[str, Rms]
    spread: Mapping[str, Rms]
    results: Mapping[str, Any]
    metrics: Mapping[str, Mapping[str, float]]
    psds: Mapping[str, tuple[np.ndarray, Mapping[str, np.ndarray]]]

    @property
    def seed_rms(self) -> dict[str, list[Rms]]:
        """{row: [RMS of each seed]}, the same seed order for every row (paired claims)."""
        return {k: [r.rms for r in v] for k, v in self.per_seed.items()}


@dataclass(frozen=True)
class PeriodicResult:
    """One periodic-input run per row; ``results`` (the runs) are for the figures."""

    summary: Mapping[str, RowSummary]
    results: Mapping[str, Any]
    profile: str
    metrics: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    @property
    def rms(self) -> dict[str, Rms]:
        return {k: v.rms for k, v in self.summary.items()}


# --------------------------------------------------------------------------------------------
# The investigation
# --------------------------------------------------------------------------------------------

ORACLE_PAPER = "true-state LQG (paper weights)"
ORACLE_COMFORT = "true-state LQG (comfort weights)"
PAPER_GAINS, COMFORT_GAINS = "paper LQR", "comfort LQR"
ACTUATOR = "ideal actuator"
IDEAL_SEMIACTIVE = "ideal semiactive (0 N when off)"
BAND_0_ON = "semiactive band 0 … c_On"
BAND_OFF_ON = "semiactive band c_Off … c_On"


@dataclass(frozen=True)
class LevelSweep:
    """Runs at multiples of the calibrated level (same seed): one summary per level, for each
    Table 3 row (``rows``) and for the true-state LQG controllers (``oracle``: :data:`ORACLE_PAPER`,
    :data:`ORACLE_COMFORT`)."""

    levels: tuple[float, ...]
    rows: Mapping[str, tuple[RowSummary, ...]]
    oracle: Mapping[str, tuple[RowSummary, ...]]

    @property
    def runs(self) -> dict[str, tuple[RowSummary, ...]]:
        """Rows, then the true-state controllers."""
        return {**self.rows, **self.oracle}

    def forces(self) -> dict[str, dict]:
        """Force and deflection-rate sizes of each row at the calibrated level (the first)."""
        return {k: {"force_rms": v[0].force_rms, "rate_rms": v[0].rate_rms,
                    "desired_rms": v[0].desired_rms} for k, v in self.rows.items()}

    def to_dict(self) -> dict:
        runs = self.runs
        return {"levels": list(self.levels),
                "rms": {k: [s.rms for s in v] for k, v in runs.items()},
                "summary": {k: [{"force_rms": s.force_rms, "rate_rms": s.rate_rms,
                                 "desired_rms": s.desired_rms, "infeasible": s.infeasible}
                                for s in v] for k, v in runs.items()}}


@dataclass(frozen=True)
class EstimatorTrack:
    """A controller's estimator replayed on a run (``investigation.estimator_tracking``);
    ``t``, ``xhat``, ``x`` (figure only) at the control samples."""

    groups: Mapping[str, float]
    rel_error: Mapping[str, float]
    t: np.ndarray
    xhat: np.ndarray
    x: np.ndarray

    def to_dict(self) -> dict:
        return {"groups": self.groups, "rel_error": self.rel_error}


@dataclass(frozen=True)
class EffectiveDamping:
    """RMS(f)/RMS(δ̇) of the Passive Off and Passive On runs (N·s/m): c_Off and c_On."""

    passive_off: float
    passive_on: float

    def to_dict(self) -> dict:
        return {"passive_off": self.passive_off, "passive_on": self.passive_on}


@dataclass(frozen=True)
class CarBodyModes:
    """Car-body modes (``investigation.closed_loop_modes``) of the open-loop configurations and
    of the ideal-actuator closed loops; ``c_on`` (N·s/m) names the viscous ≈ Passive On one."""

    passive: list
    mr_frame: list
    c_on: float
    viscous_on: list
    paper_lqr: list
    comfort_lqr: list

    def labelled(self) -> dict[str, list]:
        """{system label: modes}, in table order."""
        return {"passive (csz = 80 kN·s/m)": self.passive,
                "MR frame, no damper (csz = 0)": self.mr_frame,
                f"viscous c = {self.c_on / 1e3:.1f} kN·s/m (≈ Passive On)": self.viscous_on,
                f"{PAPER_GAINS} (ideal actuator)": self.paper_lqr,
                f"{COMFORT_GAINS} (ideal actuator)": self.comfort_lqr}

    def to_dict(self) -> dict:
        return self.labelled()


@dataclass(frozen=True)
class DeviceRun:
    """A run with an ideal damper device (``investigation.device_run``): gains
    (:data:`PAPER_GAINS`, :data:`COMFORT_GAINS`) and device (:data:`ACTUATOR`, …); ``result`` is
    device_run's dict (Table 3 RMS, ``force``, ``power``, ``infeasible``)."""

    gains: str
    device: str
    result: Mapping[str, Any]

    @property
    def name(self) -> str:
        return f"{self.gains}, {self.device}"

    @property
    def rms(self) -> dict[str, float]:
        return {k: self.result[k] for k in TABLE3_KEYS}


@dataclass(frozen=True)
class IdealDevices:
    """Ideal devices with the paper's and the comfort gains on the true state (same track), with
    the references of the same track: Passive On and the real damper with the comfort LQG."""

    passive_on: Rms
    real_comfort: Rms
    runs: tuple[DeviceRun, ...]

    PASSIVE_ON = "reference Passive On (same track)"
    REAL_COMFORT = "real damper, comfort LQG (same track)"

    def run(self, gains: str, device: str) -> DeviceRun:
        return next(r for r in self.runs if r.gains == gains and r.device == device)

    def to_dict(self) -> dict:
        return {self.PASSIVE_ON: self.passive_on, self.REAL_COMFORT: self.real_comfort,
                **{r.name: r.result for r in self.runs}}


@dataclass(frozen=True)
class IdealSpectral:
    """Exact ensemble values (``investigation.spectral_rms``, ensemble-calibrated level): the
    viscous c_On dashpot, and an ideal actuator with each gain ({gains: values})."""

    dashpot: Mapping[str, float]
    actuators: Mapping[str, Mapping[str, float]]

    DASHPOT = "viscous c_On dashpot (≈ Passive On)"

    def labelled(self) -> dict[str, Mapping[str, float]]:
        """{device label: values}: the dashpot, then "<gains>, ideal actuator"."""
        return {self.DASHPOT: self.dashpot, **{f"{g}, {ACTUATOR}": v for g, v in self.actuators.items()}}

    def to_dict(self) -> dict:
        return self.labelled()


@dataclass(frozen=True)
class ViscousSweep(_Record):
    """Ensemble Passive RMS for viscous secondary dampers csz (N·s/m)."""

    csz: tuple[float, ...]
    rms: tuple[Rms, ...]


@dataclass(frozen=True)
class EstimateChange(_Record):
    """RMS with x̂(0) = 0 (the table's run) and x̂(0) = x(0), and the change (%; None: no ratio)."""

    rms_x0_zero: Rms
    rms_x0_true: Rms
    change_pct: Mapping[str, float | None]


@dataclass(frozen=True)
class Claim7Check(_Record):
    """The periodic half-of-On claim of one row with x̂(0) = 0 and with x̂(0) = x(0)."""

    id: str
    status_x0_zero: str
    status_x0_true: str
    reductions_x0_zero: Mapping[str, float]
    reductions_x0_true: Mapping[str, float]


@dataclass(frozen=True)
class InitialEstimateCheck(_Record):
    """x̂(0) = 0 against x̂(0) = x(0) on the table's engine, per controlled row and input."""

    engine: str
    seed: int
    x0_periodic: list
    x0_random_max: float
    durations_s: Mapping[str, float]
    periodic: Mapping[str, EstimateChange]
    random: Mapping[str, EstimateChange]
    time_constants_s: Mapping[str, list]
    claim7: Mapping[str, Claim7Check]


@dataclass(frozen=True)
class Investigation(_Record):
    """Why the semiactive result is what it is (analytic engine, first seed; see the report)."""

    engine: str
    seed: int
    duration: float
    level_sweep: LevelSweep
    estimator: Mapping[str, EstimatorTrack]
    feedthrough: Mapping[str, Any]
    observability: Mapping[str, Any]
    effective_damping: EffectiveDamping
    modes: CarBodyModes
    envelope: Mapping[str, Mapping[str, float]]
    equivalent_damping: Mapping[str, np.ndarray]
    ideal_devices: IdealDevices
    ideal_spectral: IdealSpectral
    viscous_sweep: ViscousSweep
    initial_estimate: InitialEstimateCheck
    wheelset_readings: Mapping[str, Any]
    wheelset_dp_over_a: float

    def to_dict(self) -> dict:
        out = {}
        for k, v in super().to_dict().items():
            out[k] = v
            if k == "modes":
                out["forces"] = self.level_sweep.forces()
        return out


# --------------------------------------------------------------------------------------------
# A second damper set against the paper's
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DamperSide(_Record):
    """One damper set on the reproduction's tracks (same rows, controllers, level and seeds).

    ``rms`` and ``metrics``: {row: mean over seeds}; ``seed1``: {row: RMS on the first seed's
    track}; ``c_off``/``c_on`` (N·s/m): RMS(f)/RMS(δ̇) of its Passive Off / On runs (first seed);
    ``ideal_band``: RMS of the ideal semiactive device held inside c_off … c_on (comfort gains,
    true state, first seed's track) — the bound of any controller of this damper.
    """

    damper: str
    rms: Mapping[str, Rms]
    metrics: Mapping[str, Mapping[str, float]]
    seed1: Mapping[str, Rms]
    c_off: float
    c_on: float
    ideal_band: Rms


@dataclass(frozen=True)
class DamperComparison(_Record):
    """The paper damper and this run's damper side by side (report: "With a railway-size damper").

    ``ideal_free``: the ideal semiactive device with no floor and no ceiling (first seed's track;
    it does not depend on the damper). ``best_viscous_csz`` (N·s/m): the investigation's viscous
    sweep minimum of the ensemble vertical RMS; ``best_viscous``: Passive with that csz, mean over
    seeds, and ``best_viscous_seed1`` on the first seed's track (the table's engine).
    """

    sides: tuple[DamperSide, ...]
    ideal_free: Rms
    best_viscous_csz: float
    best_viscous: Rms
    best_viscous_seed1: Rms
    best_row: str


# --------------------------------------------------------------------------------------------
# The whole reproduction
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ReproductionResult:
    """Everything ``reproduce`` measured; :meth:`to_dict` is ``results.json``.

    ``result[key]`` reads :meth:`summary` (the dict ``reproduce`` returned before these
    records: ``rms``, ``paper``, ``spread``, ``claims`` as dicts, ``calibration``, ``periodic``
    as {row: RMS}, ``best_row``, ``best_vs_on``, ``wall_time_s``, ``out``), as the CLI does.
    """

    settings: Settings
    engine: str
    calibration: Calibration
    table3: Table3
    random: RandomTable
    periodic: PeriodicResult
    claims: tuple[Claim, ...]
    claims_further_rows: Mapping[str, tuple[Claim, ...]]
    claims_summary: Mapping[str, Any]
    best_row: str
    best_vs_on: Mapping[str, float]
    figure4: Mapping[str, Any]
    investigation: Investigation | None
    figures: tuple[str, ...]
    wall_time_s: float
    out: str
    damper_comparison: DamperComparison | None = None

    def to_dict(self) -> dict:
        return {
            "settings": asdict(self.settings), "engine": self.engine,
            "calibration": self.calibration, "table3": self.table3,
            "per_seed": self.random.per_seed, "periodic": self.periodic.summary,
            "periodic_profile": self.periodic.profile, "claims": self.claims,
            "claims_further_rows": self.claims_further_rows,
            "claims_summary": self.claims_summary, "best_row": self.best_row,
            "best_vs_on": self.best_vs_on, "figure4_rms_error": self.figure4["rms_error"],
            "investigation": self.investigation, "figures": list(self.figures),
            "wall_time_s": self.wall_time_s, "damper": self.settings.damper,
            "damper_comparison": self.damper_comparison,
        }

    def summary(self) -> dict:
        """The headline numbers as plain containers (see the class)."""
        return {**jsonable(self.table3), "claims": jsonable(self.claims),
                "calibration": self.calibration.to_dict(), "periodic": jsonable(self.periodic.rms),
                "best_row": self.best_row, "best_vs_on": self.best_vs_on,
                "wall_time_s": self.wall_time_s, "out": self.out}

    def __getitem__(self, key: str):
        return self.summary()[key]
