"""The entities of a recording: which paths it holds, and which samples the 3D scene draws.

One job: name the entity paths of :mod:`railmr_mj.apps.recording` (the full-rate series, the
continuous comfort, the per-frame 3D scene; the full vehicle's lateral ones) and choose the 3D
frames, so that the logging code and the tests read one list.
"""

from __future__ import annotations

import math

import numpy as np

from railmr_mj.analysis import comfort
from railmr_mj.model.params import Params
from railmr_mj.model.vehicle_full_nonlinear import load_full_nonlinear
from railmr_mj.sim.mujoco.builder import TRUCK_BODY
from railmr_mj.sim.mujoco.model import load_model
from railmr_mj.vocabulary import DAMPERS, PASSENGER_POINTS, RAIL_INPUTS, TABLE3_KEYS, WHEELSET_NUMBERS

__all__ = ["DEFAULT_FPS", "CAR_AXES", "RAIL_TAGS", "BODY_ENTITIES", "DAMPER_SERIES", "FLOOR_TAGS", "frame_indices",
           "time_series_entities", "comfort_entities", "summary_entities", "scene_entities", "floor_entities",
           "bending_entities", "is_flexible", "RUNNING_RMS", "DIFFERENCE", "is_full", "lateral_entities",
           "lateral_scene_entities", "LATERAL_CAR", "LATERAL_DISPLACEMENT", "flange_clearance", "FLANGE_SIDES"]

DEFAULT_FPS = 50.0  # Hz, rate of the 3D scene (time series stay at the full engine rate)
CAR_AXES = TABLE3_KEYS[:3]  # "vertical", "pitch", "roll": car-body coordinates q[0:3]
RUNNING_RMS = "wb_running_rms"  # comfort/<location>/…: Wb RMS from the settle time to t
DIFFERENCE = "wb_difference"  # comfort/<location>/…: Wb-weighted acceleration, run − first run
RAIL_TAGS = tuple(name[1:] for name in RAIL_INPUTS)  # "1r", "1l", … "4l": Result.rails columns
# A flexible car body's floor positions (Result.floor's columns): "leading", "centre", "trailing"
FLOOR_TAGS = tuple(loc.removeprefix("floor_") for loc in comfort.FLOOR_LOCATIONS)


BODY_ENTITIES = {
    "car_body": "car_body",
    TRUCK_BODY[1]: "truck/leading",
    TRUCK_BODY[2]: "truck/trailing",
    **{f"wheelset_{j}_axle": f"wheelset/{j}" for j in WHEELSET_NUMBERS},
}


DAMPER_SERIES = {  # entity leaf: (legend, unit, Result attribute)
    "force": ("force", "N", "force"),
    "force_desired": ("desired force", "N", "force_desired"),
    "voltage_command": ("commanded voltage", "V", "voltage_command"),
    "voltage": ("filtered voltage", "V", "voltage"),
    "deflection": ("deflection", "m", "deflection"),
    "deflection_rate": ("deflection rate", "m/s", "deflection_rate"),
}


def frame_indices(n_samples: int, dt: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Rows of a Result drawn in 3D: every round(1/(fps·dt))-th sample from 0 (at least 1)."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be finite and > 0, got {fps!r}")
    step = max(1, int(round(1.0 / (fps * dt))))
    return np.arange(0, n_samples, step)


def is_flexible(params: Params | None) -> bool:
    """The parameters have a flexible car body (``[flexible_car_body] modes`` > 0)."""
    return params is not None and params.flexible_car_body.modes > 0


# The full vehicle's car-body lateral coordinates (Result.q[:, 9:11]) as displacement/car/<key>
LATERAL_DISPLACEMENT = {"lateral": ("m", 9), "yaw": ("rad", 10)}
LATERAL_CAR = "lateral"  # acceleration/car/lateral: Result.lateral[:, 0]
FLANGE_SIDES = ("left", "right")  # flange_clearance/<side>: +δ and −δ


def is_full(result) -> bool:
    """The run is of the full vehicle (``Result.lateral`` set, docs/model.md §11)."""
    return getattr(result, "lateral", None) is not None


def flange_clearance(result) -> float:
    """δ (m): the lateral play of a wheelset before its flange touches a rail, that of the full
    vehicle's nonlinear contact (``lateral_vehicle.toml`` ``[nonlinear]``, overridden by the run's
    ``--params``: the value ``railmr stability --model full --nonlinear`` uses). The linear run
    has no flange: the recording draws ±δ beside the wheelsets' lateral displacement to show how
    close to it they run. A Result without a RunSpec takes the shipped file's."""
    spec = getattr(result, "spec", None)
    return float(load_full_nonlinear(None if spec is None else spec.params).nonlinear.flange_clearance)


def lateral_entities() -> list[str]:
    """The full vehicle's full-rate series (one row per Result sample each, but the flange
    clearance's two rows, at the first and last sample): lateral accelerations at the car
    centre and the passenger (floor) points, the car body's lateral displacement and yaw, each
    wheelset's lateral displacement from the track centreline with ±δ, its creep force, and
    the Wd-weighted lateral accelerations."""
    paths = [f"acceleration/car/{LATERAL_CAR}"]
    paths += [f"acceleration/passenger_lateral/{p}" for p in PASSENGER_POINTS]
    paths += [f"displacement/car/{k}" for k in LATERAL_DISPLACEMENT]
    paths += [f"wheelset_lateral/{j}" for j in WHEELSET_NUMBERS]
    paths += [f"flange_clearance/{side}" for side in FLANGE_SIDES]
    paths += [f"creep_force/{j}" for j in WHEELSET_NUMBERS]
    paths += [f"comfort/{loc}/wd" for loc in comfort.LOCATIONS]
    return paths


def lateral_scene_entities() -> list[str]:
    """The full vehicle's 3D entities besides the vertical model's (one row per 3D frame): the
    creep forces as arrows at the wheelsets."""
    return ["creep_force/arrows"]


def floor_entities() -> list[str]:
    """A flexible car body's floor accelerations (full rate, m/s²): ``Result.floor``'s columns."""
    return [f"acceleration/floor/{tag}" for tag in FLOOR_TAGS]


def bending_entities() -> list[str]:
    """A flexible car body's 3D entities drawn per frame besides a rigid one's: the bent car
    body's slices (on ``car_body`` itself), its bent floor line, the straight line of its rigid
    motion, the passenger points and the EN 12299 floor positions, all in the car body's frame."""
    return ["car_body/bending/floor_line", "car_body/bending/rigid_line", "car_body/floor_points"]


def time_series_entities(flexible: bool = False) -> list[str]:
    """Entity paths of the full-rate scalar series (one row per Result sample each); with
    ``flexible`` also the floor accelerations (:func:`floor_entities`)."""
    paths = [f"acceleration/car/{k}" for k in CAR_AXES]
    if flexible:
        paths += floor_entities()
    paths += [f"acceleration/passenger/{p}" for p in PASSENGER_POINTS]
    paths += [f"displacement/car/{k}" for k in CAR_AXES]
    for d in DAMPERS:
        paths += [f"damper/{d}/{leaf}" for leaf in DAMPER_SERIES]
    paths += [f"rail_height/{tag}" for tag in RAIL_TAGS]
    paths += [f"comfort/{loc}/wb" for loc in comfort.LOCATIONS]
    return paths


def comfort_entities() -> list[str]:
    """The continuous comfort C_Cz(t) series: one row per sample from the first full window."""
    return [f"comfort/{loc}/cc_z" for loc in comfort.LOCATIONS]


def summary_entities(reference: bool = True) -> list[str]:
    """The summary's own series of one run: the running Wb RMS (one row per sample from the
    settle time on) and, but for the reference (first) run of a comparison, the difference of
    its Wb-weighted acceleration to the reference's (one row per sample)."""
    leaves = (RUNNING_RMS,) if reference else (RUNNING_RMS, DIFFERENCE)
    return [f"comfort/{loc}/{leaf}" for leaf in leaves for loc in comfort.LOCATIONS]


def scene_entities(params: Params | None = None) -> list[str]:
    """Entity paths with one row per 3D frame (bodies, springs, dampers, rails, markers); a
    flexible car body adds :func:`bending_entities`, and its passenger points move with it."""
    _, layout = load_model(params)
    paths = list(BODY_ENTITIES.values())
    if is_flexible(params):
        paths += bending_entities() + ["car_body/passenger_points"]
    paths += [f"spring/{name}" for name in layout.element_tendons]
    paths += [f"damper/{d}/strut" for d in DAMPERS]
    paths += ["rail/right", "rail/left"]
    paths += [f"hysteresis/{d}/now" for d in DAMPERS]
    return paths
