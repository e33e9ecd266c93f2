"""Bounds on a run's numbers, each with its reason, checked before anything is computed.

:func:`check_fields` covers what a :class:`~railmr_mj.sim.runspec.RunSpec` holds by itself
(seed, level, settle); :func:`check_rate_and_size` what needs the parameters (the speed
against the step and the track's shortest wavelength, and the memory of the time series);
:func:`check_scenario` what needs the built track and controller (a measured track long
enough, a controller step that is a whole number of engine steps). Each raises
``ValueError`` with a one-line message (exit 2 on the command line).
"""

from __future__ import annotations

import inspect
import math
import os
import warnings
from pathlib import Path

import numpy as np

from railmr_mj.messages import short
from railmr_mj.model import track
from railmr_mj.model.params import Params
from railmr_mj.sim.scenario import MAX_DT, Scenario

__all__ = ["MAX_SEED", "STEPS_PER_WAVELENGTH", "BYTES_PER_STEP", "check_fields", "check_seed", "settle_warning",
           "SettleWarning", "warn_settle",
           "shortest_wavelength", "check_rate_and_size", "check_scenario", "memory_limit"]

# Seeds go into JSON and the results tables; JSON readers that hold numbers as doubles
# (JavaScript, many dataframe loaders) round integers above 2**53.
MAX_SEED = 2**53
# The track input is sampled once per engine step: at fewer than 4 steps per wavelength the
# shortest wavelengths alias (at 2 they are lost, beyond they fold onto long wavelengths).
STEPS_PER_WAVELENGTH = 4
# Peak memory per engine step, bytes: measured 0.73 kB (analytic) and 1.16 kB (MuJoCo) per
# step on 60 s runs (README, Reliability), rounded up.
BYTES_PER_STEP = 1500
BYTES_PER_TRACK_NODE = 100  # random track: values, slopes and FFT work per 5 cm node
_RANDOM_BAND = inspect.signature(track.random_profile).parameters["wavelength_band"].default
_RANDOM_SPACING = inspect.signature(track.random_profile).parameters["spacing"].default


def check_seed(seed: object, flag: str = "--seed") -> int:
    """``seed`` as an int in [0, MAX_SEED] (exact: never through a float)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{flag} must be a whole number, got {short(seed)}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"{flag} must be from 0 to 2**53 = {MAX_SEED} (seeds are stored in JSON, "
                         f"whose readers round larger integers), got {short(seed)}")
    return int(seed)


def check_fields(seed: object, level: float | None, settle: float, duration: float) -> None:
    """The run's own numbers: seed (see :func:`check_seed`), level >= 0 (an amplitude factor:
    a negative one flips the track, which is the same track with other seeds), settle >= 0 s."""
    check_seed(seed)
    if level is not None and not (isinstance(level, (int, float)) and math.isfinite(level) and level >= 0):
        raise ValueError(f"--level must be a finite number >= 0 (a factor on the track's "
                         f"amplitude), got {short(level)}")
    if not (isinstance(settle, (int, float)) and math.isfinite(settle) and settle >= 0):
        raise ValueError(f"--settle must be a finite number >= 0 s (time discarded before the "
                         f"metrics), got {short(settle)}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration)):
        raise ValueError(f"--duration must be a finite number of seconds, got {short(duration)}")


class SettleWarning(UserWarning):
    """A run shorter than twice its settle time: its metrics start at half the run, not at the
    settle time (the API's form of the command line's one-line warning)."""


def settle_warning(duration: float, settle: float, flags: bool = True) -> str:
    """The one-line warning of a run too short for its settle time (s), or ``""``.

    The metrics start at min(settle, duration/2) (``RunSpec.t_start``), so a run keeps half of
    itself to measure. A run shorter than twice the settle time is warned about, not refused:
    its numbers stay what they were, and the warning says where the metrics start instead.
    ``flags``: name the command line's ``--duration``/``--settle``, else the fields
    ``duration``/``settle`` (RunSpec, SweepSpec). ``railmr run``, ``sweep`` and ``compare``
    print it, the API warns with it (:func:`warn_settle`).
    """
    if duration >= 2 * settle:
        return ""
    d, s = ("--duration", "--settle") if flags else ("duration", "settle")
    return (f"{d} {duration:g} s is shorter than twice {s} {settle:g} s: the metrics "
            f"start at t = {0.5 * duration:g} s (half the run), not at the settle time; "
            f"give {d} {2 * settle:g} s or more, or a {s} of at most {0.5 * duration:g} s")


def warn_settle(duration: float, settle: float, stacklevel: int = 3) -> None:
    """:func:`settle_warning` as a :class:`SettleWarning` (``warnings.warn``), for the API."""
    note = settle_warning(duration, settle, flags=False)
    if note:
        warnings.warn(note, SettleWarning, stacklevel=stacklevel)


def shortest_wavelength(track_name: str, params: Params, length_unit: str = "m") -> float:
    """Shortest wavelength (m) of the track's input: the random band's lower end, a third of
    the rail length for the rail joints (Equation 24 has harmonics up to 3Ω), twice the median
    row spacing of a measured profile (the shortest wavelength its rows describe; its columns in
    ``length_unit``)."""
    if track_name == "periodic":
        return params.periodic_track.rail_length / 3.0
    if track_name.lower().endswith(".csv"):
        rows = track.csv_rows_m(Path(track_name), length_unit)
        return 2.0 * float(np.median(np.diff(rows[:, 0])))
    return float(_RANDOM_BAND[0])


def memory_limit() -> int:
    """Bytes a run may plan to use: half of the machine's physical memory."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def check_rate_and_size(speed: float, dt: float, duration: float, wavelength: float,
                        random_track: bool) -> None:
    """Refuse a speed (m/s) that moves the track more than 1/STEPS_PER_WAVELENGTH of its
    shortest ``wavelength`` (m) per step ``dt`` (s), and a run whose time series (and random
    track) would not fit in :func:`memory_limit`."""
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"the speed must be a finite number > 0, got {short(speed)} m/s")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"--dt must be a finite number > 0 s, got {short(dt)}")
    if dt > MAX_DT:
        raise ValueError(f"dt = {dt:g} s is above {MAX_DT} s, beyond the convergence study "
                         f"(README): the answers would be wrong without warning")
    per_step = speed * dt
    if per_step > wavelength / STEPS_PER_WAVELENGTH:
        v_max = wavelength / STEPS_PER_WAVELENGTH / dt
        raise ValueError(
            f"at {speed * 3.6:.4g} km/h the track moves {per_step:.3g} m per step of {dt:g} s, more "
            f"than 1/{STEPS_PER_WAVELENGTH} of its shortest wavelength {wavelength:g} m (the input "
            f"would alias): use at most {v_max * 3.6:.4g} km/h at this --dt, or a smaller --dt")
    steps = duration / dt
    nodes = speed * duration / _RANDOM_SPACING if random_track else 0.0
    need = steps * BYTES_PER_STEP + nodes * BYTES_PER_TRACK_NODE
    if need > memory_limit():
        raise ValueError(
            f"{duration:g} s at dt = {dt:g} s is {steps:.3g} steps, about {need / 1e9:.3g} GB of "
            f"time series, more than half of this machine's memory ({memory_limit() / 1e9:.3g} GB): "
            f"shorten --duration or use a larger --dt")


def check_scenario(sc: Scenario) -> None:
    """A finite (measured) track long enough for the whole run, and a controller step that is
    a whole number of engine steps (both would otherwise fail only after the run started)."""
    length = sc.profile.length
    if math.isfinite(length):
        need = track.required_length(sc.duration, sc.params.vehicle, margin=0.0)
        if length < need - 1e-9 * max(1.0, need):
            v = sc.params.vehicle.V
            longest = (length - float(track.wheelset_offsets(sc.params.vehicle)[-1])) / v
            raise ValueError(
                f"track '{sc.profile.description}' covers {length:.6g} m, but {sc.duration:g} s at "
                f"{v:.4g} m/s with the wheelbase needs {need:.6g} m: at most {max(longest, 0):.4g} s "
                f"on this track at this speed")
    controller = sc.make_controller()
    if controller is not None:
        sc.control_every(controller)
