"""A damper test record read from CSV: what a test rig measured (docs/model.md §3.12).

Columns, with a header line naming them (any order, extra columns refused):

- ``t``: time (s), strictly increasing with a constant step (within 1 % of the median step:
  the identification replays the record at that step);
- ``x``: damper displacement (m, or the unit given by ``length_unit``);
- ``F``: measured force (N);
- ``v``: command voltage (V) — or ``i``: command current (A) for a current-driven damper;
- ``xdot`` (optional): displacement rate (m/s, or length unit per s). Without it the rate is the
  derivative of a Savitzky–Golay fit (cubic, a window of :data:`RATE_WINDOW_S` seconds, at least
  5 samples): the least-squares slope of a local cubic, which differentiates measured
  displacement without amplifying its noise as a difference quotient does.

Every value must be finite; a record whose rates, forces, commands or length are absurd for a
damper (|ẋ| above :data:`MAX_RATE`, |F| above :data:`MAX_FORCE`, a command above
:data:`MAX_COMMAND`, longer than :data:`MAX_DURATION`) is refused with the likely unit mistake
named.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.signal import savgol_filter

from railmr_mj.messages import clip, unknown_name
from railmr_mj.model.files import open_regular

__all__ = ["DamperRecord", "DamperDataError", "read_damper_csv", "LENGTH_UNITS", "RATE_WINDOW_S",
           "MAX_RATE", "MAX_FORCE", "MAX_COMMAND", "MAX_DURATION", "check_force"]

LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}  # units per metre
RATE_WINDOW_S = 0.01  # s: the differentiator's window, short against a damper test's cycles (≥ 10 ms)
MAX_RATE = 10.0  # m/s: no hydraulic damper test runs faster; above it x is likely in mm read as m
MAX_FORCE = 1e7  # N: 10 MN; above it F is likely not in newtons
MAX_COMMAND = 1e3  # V or A: MR dampers are driven at a few volts or amperes; above it, mV or mA
# s: no damper test runs this long at one go, and the replay's cost grows with the length, not
# the samples (5e-5 s damper sub-steps): rows 1000 s apart took minutes per replay
MAX_DURATION = 600.0
MIN_STROKE = 1e-9  # m: a displacement span below a nanometre is no motion a test rig makes
MIN_FORCE_SPAN = 1e-6  # N: a force span below a micronewton is no damper force a load cell reads
MAX_SAMPLES = 20_000_000  # a bound on memory (about 1 GB of columns)
MAX_BYTES = 4 << 30  # a file's size: MAX_SAMPLES rows of five 25-character numbers fit (2.5 GB)
_STEP_TOLERANCE = 0.01  # relative spread of the sample step accepted as constant


class DamperDataError(ValueError):
    """A damper record that cannot be used (one line: the file and what is wrong)."""


@dataclass(frozen=True)
class DamperRecord:
    """One test record, SI units, sampled every ``dt`` s.

    Attributes
    ----------
    name : str
        Where it came from (the file name).
    dt : float
        Sample step (s).
    x, xdot, force, command : np.ndarray
        Displacement (m), its rate (m/s), the measured force (N) and the command (V or A), (T,).
    command_kind : {"voltage", "current"}
        What ``command`` holds.
    rate_measured : bool
        Whether ``xdot`` was a column (else it is the Savitzky–Golay derivative of ``x``).
    """

    name: str
    dt: float
    x: np.ndarray
    xdot: np.ndarray
    force: np.ndarray
    command: np.ndarray
    command_kind: Literal["voltage", "current"]
    rate_measured: bool

    @property
    def duration(self) -> float:
        """Length of the record (s)."""
        return self.dt * (self.x.size - 1)

    @property
    def levels(self) -> np.ndarray:
        """The distinct command levels (V or A), rounded to 1e-6."""
        return np.unique(np.round(self.command, 6))

    def decimated(self, factor: int) -> "DamperRecord":
        """Every ``factor``-th sample (contiguous arrays): a cheaper record for a first search."""
        if factor <= 1:
            return self
        pick = slice(None, None, int(factor))
        return DamperRecord(self.name, self.dt * factor, *(np.ascontiguousarray(a[pick]) for a in (
            self.x, self.xdot, self.force, self.command)), self.command_kind, self.rate_measured)


def read_damper_csv(path: str | Path, length_unit: str = "m") -> DamperRecord:
    """Read and check a damper test record (module docstring); DamperDataError in one line."""
    path = Path(path)
    if length_unit not in LENGTH_UNITS:
        raise DamperDataError(unknown_name("length unit", length_unit, LENGTH_UNITS))
    columns = _read_columns(path)
    t = columns["t"]
    dt = _constant_step(path, t)
    if t[-1] - t[0] > MAX_DURATION:
        raise DamperDataError(f"{path}: the record lasts {t[-1] - t[0]:.3g} s, longer than {MAX_DURATION:g} s, "
                              "which no damper test runs at one go; is t in ms (it is read in s)? Else cut it")
    scale = 1.0 / LENGTH_UNITS[length_unit]
    x = columns["x"] * scale
    measured = "xdot" in columns
    xdot = columns["xdot"] * scale if measured else _rate(x, dt)
    kind: Literal["voltage", "current"] = "voltage" if "v" in columns else "current"
    command = columns["v" if kind == "voltage" else "i"]
    record = DamperRecord(path.name, dt, x, xdot, columns["F"], command, kind, measured)
    _check_plausible(path, record, length_unit)
    return record


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    try:
        # A regular file only (/dev/zero would be read until memory runs out, a FIFO waited on);
        # utf-8-sig: a spreadsheet's byte-order mark.
        with open(open_regular(path, "damper record", DamperDataError), newline="",
                  encoding="utf-8-sig") as fh:
            if os.fstat(fh.fileno()).st_size > MAX_BYTES:
                raise DamperDataError(f"{path}: larger than {MAX_BYTES} bytes, so not a damper record; "
                                      "decimate it")
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise DamperDataError(f"damper record not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DamperDataError(f"{path}: cannot be read as a CSV text file ({exc.__class__.__name__})") from None
    if not rows:
        raise DamperDataError(f"{path}: empty file; expected a header t,x,F,v (or i), optionally xdot")
    header = [h.strip() for h in rows[0]]
    _check_header(path, header)
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if len(body) < 10:
        raise DamperDataError(f"{path}: {len(body)} data rows; a fit needs at least 10")
    if len(body) > MAX_SAMPLES:
        raise DamperDataError(f"{path}: {len(body)} rows is more than {MAX_SAMPLES}; decimate the record")
    values = np.empty((len(body), len(header)))
    for n, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise DamperDataError(f"{path}: line {n} has {len(row)} values, the header {len(header)}")
        try:
            values[n - 2] = [float(c) for c in row]
        except ValueError:
            raise DamperDataError(f"{path}: line {n} holds a value that is not a number: {clip(','.join(row))}") from None
    bad = ~np.isfinite(values)
    if bad.any():
        n, j = np.argwhere(bad)[0]
        raise DamperDataError(f"{path}: line {n + 2}, column {header[j]} is not finite ({values[n, j]})")
    return {h: np.ascontiguousarray(values[:, j]) for j, h in enumerate(header)}


def _check_header(path: Path, header: list[str]) -> None:
    allowed = {"t", "x", "F", "v", "i", "xdot"}
    extra = [h for h in header if h not in allowed]
    if extra:
        raise DamperDataError(f"{path}: unknown column {clip(extra[0])!r}; the columns are t, x, F, "
                              "v (V) or i (A), and optionally xdot")
    if len(set(header)) != len(header):
        raise DamperDataError(f"{path}: a column is named twice in the header")
    missing = [h for h in ("t", "x", "F") if h not in header]
    if missing:
        raise DamperDataError(f"{path}: missing column {missing[0]!r} (header: {clip(','.join(header))})")
    if ("v" in header) == ("i" in header):
        raise DamperDataError(f"{path}: give the command as one column, v (V) or i (A), not "
                              f"{'both' if 'v' in header else 'neither'}")


def _constant_step(path: Path, t: np.ndarray) -> float:
    steps = np.diff(t)
    if np.any(steps <= 0):
        n = int(np.argmax(steps <= 0))
        raise DamperDataError(f"{path}: t must increase at every row; it does not at line {n + 3} "
                              f"(t = {t[n + 1]:.6g} s after {t[n]:.6g} s)")
    dt = float(np.median(steps))
    spread = float(np.max(np.abs(steps - dt))) / dt
    if spread > _STEP_TOLERANCE:
        n = int(np.argmax(np.abs(steps - dt)))
        raise DamperDataError(f"{path}: the sample step is not constant (median {dt:.6g} s, "
                              f"{steps[n]:.6g} s at line {n + 3}); resample the record to one step")
    return dt


def _rate(x: np.ndarray, dt: float) -> np.ndarray:
    window = max(5, 2 * int(round(RATE_WINDOW_S / dt / 2)) + 1)
    window = min(window, x.size - 1 if x.size % 2 == 0 else x.size)
    return np.ascontiguousarray(savgol_filter(x, window, 3, deriv=1, delta=dt))


def _check_plausible(path: Path, r: DamperRecord, length_unit: str) -> None:
    rate = float(np.max(np.abs(r.xdot)))
    if rate > MAX_RATE:
        raise DamperDataError(f"{path}: displacement rate up to {rate:.3g} m/s with x in {length_unit}: "
                              f"above {MAX_RATE:g} m/s no damper is tested; is x in other units "
                              "(--length-unit cm or mm)?")
    force = float(np.max(np.abs(r.force)))
    if force > MAX_FORCE:
        raise DamperDataError(f"{path}: force up to {force:.3g} N: is F in newtons?")
    if not np.any(np.abs(r.xdot) > 0) or not float(np.ptp(r.x)) > MIN_STROKE:
        raise DamperDataError(f"{path}: the displacement does not move (a stroke below "
                              f"{MIN_STROKE:g} m); nothing to identify")
    command = float(np.max(np.abs(r.command)))
    unit = "V" if r.command_kind == "voltage" else "A"
    if command > MAX_COMMAND:
        raise DamperDataError(f"{path}: a command of {command:.3g} {unit}: above {MAX_COMMAND:g} {unit} no MR "
                              f"damper is driven; is the command in m{unit}?")
    if r.command_kind == "voltage" and np.any(r.command < 0):
        raise DamperDataError(f"{path}: a negative command voltage ({float(r.command.min()):.3g} V)")
    if r.command_kind == "current" and np.any(r.command < 0):
        # The models' laws are in the coil current's magnitude (the field does not depend on
        # its sign), and a current driver's output is ≥ 0: a negative one is a sign or unit error.
        n = int(np.argmax(r.command < 0))
        raise DamperDataError(f"{path}: a negative coil current ({float(r.command[n]):.3g} A at line "
                              f"{n + 2}); give its magnitude (column i, A >= 0)")


def check_force(record: DamperRecord) -> None:
    """Refuse a record whose force does not vary (zero, constant, or so small its square is 0):
    it has no NRMSE, rms(F) being its denominator (a constant force was an OverflowError of the
    fit, a 1e-300 N one a ZeroDivisionError). Used by ``damper fit`` and ``damper check``; a
    record read for its motion alone may have any force."""
    if not float(np.ptp(record.force)) > MIN_FORCE_SPAN or not float(np.mean(record.force ** 2)) > 0:
        raise DamperDataError(f"{record.name}: the force does not vary (a span below "
                              f"{MIN_FORCE_SPAN:g} N); nothing to identify")


def write_damper_csv(record: DamperRecord, path: str | Path) -> None:
    """Write ``record`` in the format :func:`read_damper_csv` reads (SI, with ``xdot`` when it
    was measured); 17 significant digits, so a record read back is the same record."""
    cols = ["t", "x", "xdot", "F", "v" if record.command_kind == "voltage" else "i"]
    t = np.arange(record.x.size) * record.dt
    data = np.column_stack([t, record.x, record.xdot, record.force, record.command])
    if not record.rate_measured:
        cols.remove("xdot")
        data = np.delete(data, 2, axis=1)
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
