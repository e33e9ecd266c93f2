"""The full vehicle (docs/model.md §11): the paper's vertical vehicle with lateral dynamics.

:func:`full_vehicle` builds a :class:`~railmr_mj.model.vehicle.Vehicle` from
:class:`FullVehicleParams`: the 9-DOF vehicle of :func:`~railmr_mj.model.vehicle_paper.paper_vehicle`
(the same bodies, the same 36 spring–dampers and damper slots in the same order, so its vertical
plane is the same physics and the same bits) with

- the car body and both bogies gaining lateral displacement y (slide along +y) and yaw ψ
  (hinge about +z): five DOFs each, their vertical three first;
- each wheelset gaining a free *lateral body* ``wheelset_<j>_lateral`` (y and ψ, the wheelset's
  mass and yaw inertia) on which its driven guide (heave) and axle (roll) are mounted, so the
  primary longitudinal and lateral springs, attached to the guide, see the wheelset's y and ψ;
- four yaw dampers (:class:`~railmr_mj.model.vehicle.MaxwellDamper`: a damper and its series
  stiffness), longitudinal between each bogie side and the car body at the secondary plane;
- a wheel–rail contact per wheelset (:class:`~railmr_mj.model.vehicle.WheelRailContactElement`,
  linear Kalker creep at the forward speed).

q = [car (zc φc θc y_c ψ_c), bogie 1 (5), bogie 2 (5), wheelsets 1–4 (y_w, ψ_w)]: 23 DOFs;
the vertical coordinates keep the names of docs/model.md §1.1 (φ pitch, θ roll).

:func:`full_vehicle_system` is the linear model at a forward speed: a
:class:`SecondOrderSystemWithForces` (a :class:`~railmr_mj.model.second_order.SecondOrderSystem`
whose :meth:`~SecondOrderSystemWithForces.state_matrix` also carries the yaw dampers' forces as
first-order states). The parameters come from ``data/lateral_vehicle.toml``
(:func:`load_full_params`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from railmr_mj.model.analytic import assemble_rolling
from railmr_mj.model.params import (
    DAMPER_SETS,
    DEFAULT_DAMPER,
    SECTIONS,
    Params,
    ParamsError,
    check_sections,
    damper_path,
    is_damper_file,
    load_params,
    read_toml,
)
from railmr_mj.model.second_order import SecondOrderSystem
from railmr_mj.model.textbook_lateral import nonlinear_contact
from railmr_mj.model.vehicle import (
    X_AXIS,
    Y_AXIS,
    Z_AXIS,
    Attachment,
    Dof,
    Line,
    MaxwellDamper,
    RigidBody,
    Vehicle,
    WheelRailContactElement,
)
from railmr_mj.model.vehicle_paper import (
    CAR_BODY,
    SIDES,
    TRUCK_BODY,
    TRUCK_TAG,
    WHEELSETS,
    paper_vehicle,
)
from railmr_mj.model.wheel_rail import WheelRailContact

__all__ = [
    "LATERAL_DATA_FILE",
    "LATERAL_DEVICE_KINDS",
    "NONLINEAR_SECTION",
    "LateralDevices",
    "LateralParams",
    "FullVehicleParams",
    "load_full_params",
    "full_vehicle",
    "SecondOrderSystemWithForces",
    "full_vehicle_system",
    "wheelset_lateral_body",
    "with_devices",
    "lateral_device_lines",
]

LATERAL_DATA_FILE = "lateral_vehicle.toml"
LATERAL_SECTION = "lateral"
NONLINEAR_SECTION = "nonlinear"  # read by vehicle_full_nonlinear, not here
DEVICES_SECTION = "lateral_devices"
# What sits in the secondary lateral positions and the yaw-damper positions (docs/lateral.md,
# "Semiactive lateral suspension"): the passive dampers csy and the Maxwell yaw dampers; an MR
# damper (or an ideal device) in each lateral position, the yaw dampers passive; or in both.
LATERAL_DEVICE_KINDS = ("passive", "mr", "mr+yaw")
# The sections that override the paper's keys (params.py validates them): the shipped file
# holds [vehicle] and [geometry]; a user's may hold any (a bending car body, a damper set's keys).
_PAPER_SECTIONS = tuple(SECTIONS)
MAX_FILE_BYTES = 1 << 20  # a parameter file is a few kB, as params.py's


@dataclass(frozen=True)
class LateralDevices:
    """The ``[lateral_devices]`` table: the devices in the secondary lateral (and yaw) positions
    and the gains of the lateral laws (docs/lateral.md, "Semiactive lateral suspension").

    Attributes
    ----------
    devices : {"passive", "mr", "mr+yaw"}
        ``passive``: the viscous lateral dampers csy and the Maxwell yaw dampers (today's full
        vehicle); ``mr``: an MR damper in each of the four secondary lateral positions (csy = 0
        there); ``mr+yaw``: also one in each of the four yaw-damper positions (the Maxwell yaw
        dampers removed; the MR damper acts on the line directly, no series stiffness).
    damper : str
        The MR damper set of the lateral devices (a ``--damper`` name or a damper file).
    law : str
        The lateral law when ``--mode`` is a vertical one: ``""`` (none: the lateral MR dampers at
        0 V, at Vmax with ``--mode passive-on``), ``passive-off``, ``passive-on`` or a lateral
        mode (``lateral-skyhook``, …). A lateral ``--mode`` takes precedence.
    c_sky, c_ground : float
        N·s/m per device: lateral skyhook and groundhook damping.
    c_sway : float
        N·s/m, modal skyhook on the car-body lateral velocity (total).
    c_yaw : float
        N·m·s/rad, modal skyhook on the car-body yaw rate (total).
    velocity_corner : float
        Hz, corner of the band-limited integration of the measured accelerations.
    rate_floor : float
        m/s, |δ̇| below which a device's rate has no usable sign.
    force_weight : float
        (m/s²)²/N², weight R/Q of the device forces in the ideal bounds' LQR objective.
    process_noise, sensor_noise : float
        The clipped-optimal law's Kalman design: intensity of the white rail inputs (their units
        squared per Hz) and of the acceleration sensors' noise ((m/s²)²/Hz).
    """

    devices: str = "passive"
    damper: str = DEFAULT_DAMPER
    law: str = ""
    c_sky: float = 2.0e5
    c_ground: float = 2.0e5
    c_sway: float = 8.0e5
    c_yaw: float = 6.5e7
    velocity_corner: float = 0.2
    rate_floor: float = 1.0e-5
    force_weight: float = 1.0e-8
    process_noise: float = 1.0
    sensor_noise: float = 1.0e-2

    RULES = {**dict.fromkeys(["c_sky", "c_ground", "c_sway", "c_yaw", "velocity_corner",
                              "rate_floor", "force_weight", "process_noise", "sensor_noise"],
                             "positive")}
    TEXT = ("devices", "damper", "law")

    @property
    def active(self) -> bool:
        """Whether any lateral position holds a device (not the passive vehicle)."""
        return self.devices != "passive"


@dataclass(frozen=True)
class LateralParams:
    """What only the lateral plane needs (SI): yaw inertias kg·m², wheelset mass kg, creep
    coefficients N (f23 N·m, f33 N·m²), conicity –, rolling radius m, axle load N, yaw dampers
    N·s/m, N/m, m. ``yaw_damping`` = 0: no yaw dampers."""

    Icz: float
    Itz: float
    mw: float
    Iwz: float
    f11: float
    f22: float
    f23: float
    f33: float
    conicity: float
    rolling_radius: float
    axle_load: float
    yaw_damping: float
    yaw_stiffness: float
    yaw_semi_spacing: float
    # Not a key of [lateral]: the [lateral_devices] table (the default: today's passive vehicle).
    devices: LateralDevices = LateralDevices()

    RULES = {
        **dict.fromkeys(["Icz", "Itz", "mw", "Iwz", "f11", "f22", "conicity", "rolling_radius",
                         "axle_load", "yaw_stiffness", "yaw_semi_spacing"], "positive"),
        **dict.fromkeys(["f23", "f33", "yaw_damping"], "nonneg"),
    }


@dataclass(frozen=True)
class FullVehicleParams:
    """The vertical parameters (the paper's sections, overridden by the data file) and the
    lateral ones."""

    params: Params
    lateral: LateralParams


def _check(key: str, value: Any, rule: str, source: str, section: str = LATERAL_SECTION) -> float:
    where = f"{source}: [{section}] {key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{where} must be a number, got {type(value).__name__}")
    try:
        x = float(value)
    except OverflowError:
        raise ParamsError(f"{where} is too large for a 64-bit float") from None
    if not math.isfinite(x):
        raise ParamsError(f"{where} must be finite, got {value!r}")
    if rule == "positive" and x <= 0:
        raise ParamsError(f"{where} must be > 0, got {value!r}")
    if rule == "nonneg" and x < 0:
        raise ParamsError(f"{where} must be >= 0, got {value!r}")
    return x


def _devices(table: Mapping[str, Any], source: str) -> LateralDevices:
    """The ``[lateral_devices]`` table over its defaults, checked (one-line ParamsError)."""
    keys = [f.name for f in fields(LateralDevices)]
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise ParamsError(f"{source}: unknown key {unknown[0]!r} in [{DEVICES_SECTION}] "
                          f"(valid: {', '.join(keys)})")
    values: dict[str, Any] = {}
    for k, v in table.items():
        where = f"{source}: [{DEVICES_SECTION}] {k}"
        if k in LateralDevices.TEXT:
            if not isinstance(v, str):
                raise ParamsError(f"{where} must be a string, got {type(v).__name__}")
            values[k] = v
        else:
            values[k] = _check(k, v, LateralDevices.RULES[k], source, DEVICES_SECTION)
    devices = LateralDevices(**values)
    if devices.devices not in LATERAL_DEVICE_KINDS:
        raise ParamsError(f"{source}: [{DEVICES_SECTION}] devices must be one of "
                          f"{', '.join(LATERAL_DEVICE_KINDS)}, got {devices.devices!r}")
    if is_damper_file(devices.damper):
        damper_path(devices.damper)  # a missing file: one line naming it
    elif devices.damper not in DAMPER_SETS:
        raise ParamsError(f"{source}: [{DEVICES_SECTION}] damper must be one of "
                          f"{', '.join(DAMPER_SETS)} or a damper file, got {devices.damper!r}")
    return devices


def _lateral(table: Mapping[str, Any], source: str,
             devices: LateralDevices = LateralDevices()) -> LateralParams:
    keys = [f.name for f in fields(LateralParams) if f.name != "devices"]
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise ParamsError(f"{source}: unknown key {unknown[0]!r} in [{LATERAL_SECTION}] "
                          f"(valid: {', '.join(keys)})")
    missing = [k for k in keys if k not in table]
    if missing:
        raise ParamsError(f"{source}: [{LATERAL_SECTION}] is missing {', '.join(missing)}")
    values = {k: _check(k, table[k], LateralParams.RULES[k], source) for k in keys}
    if not values["conicity"] < 1:
        raise ParamsError(f"{source}: [{LATERAL_SECTION}] conicity must be in (0, 1), "
                          f"got {values['conicity']!r}")
    return LateralParams(**values, devices=devices)


def load_full_params(path: str | Path | None = None,
                     overrides: Mapping[str, Mapping[str, Any]] | None = None) -> FullVehicleParams:
    """The full vehicle's parameters: the shipped ``data/lateral_vehicle.toml``, then the file
    ``path``, then ``overrides`` ({section: {key: value}}), each with any subset of sections
    and keys.

    The sections of the paper's parameter file (``[vehicle]``, ``[geometry]``, …,
    ``[flexible_car_body]``) override its keys through
    :func:`railmr_mj.model.params.load_params` (the same names, units and checks);
    ``[lateral]`` is :class:`LateralParams`, ``[lateral_devices]`` its ``devices``
    (:class:`LateralDevices`); ``[nonlinear]`` is read by
    :func:`railmr_mj.model.vehicle_full_nonlinear.load_full_nonlinear`; ``[source]`` is for people.

    Raises
    ------
    ParamsError
        An unknown section or key, a value that breaks its rule, an unreadable file.
    """
    with resources.files("railmr_mj.model.data").joinpath(LATERAL_DATA_FILE).open("rb") as fh:
        merged: dict[str, dict[str, Any]] = {k: dict(v) for k, v in tomllib.load(fh).items()}
    source = LATERAL_DATA_FILE
    layers = [] if path is None else [(str(path), read_toml(path))]
    layers += [("overrides", overrides)] if overrides else []
    valid = _PAPER_SECTIONS + (LATERAL_SECTION, DEVICES_SECTION, NONLINEAR_SECTION)
    for source, layer in layers:
        for section, table in layer.items():
            if section == "source":
                continue
            if section not in valid or not isinstance(table, Mapping):
                raise ParamsError(f"{source}: [{section}] is no table of the full vehicle's "
                                  f"(valid: {', '.join(valid)})")
            if section in _PAPER_SECTIONS:  # a bad value names the user's file, not "overrides"
                check_sections({section: table}, source)
            merged.setdefault(section, {}).update(table)
    merged.pop("source", None)
    # Checked here too, though only the nonlinear scans use it: a bad value is refused wherever
    # the file is read, not ignored by the linear runs.
    nonlinear_contact([(source, merged.pop(NONLINEAR_SECTION, {}))])
    devices = _devices(merged.pop(DEVICES_SECTION, {}), source)
    lateral = _lateral(merged.pop(LATERAL_SECTION, {}), source, devices)
    return FullVehicleParams(load_params(overrides=merged), lateral)


def _lateral_dofs(coord: tuple[str, str], joint_prefix: str, what: str) -> tuple[Dof, ...]:
    """[y, ψ]: y along +y (LEFT), ψ about +z (nose to the left)."""
    y, psi = coord
    return (Dof(y, f"{joint_prefix}_y", "slide", Y_AXIS, f"{what} lateral"),
            Dof(psi, f"{joint_prefix}_yaw", "hinge", Z_AXIS, f"{what} yaw"))


def wheelset_lateral_body(j: int) -> str:
    """The name of wheelset j's free lateral body (carries y_wj, ψ_wj)."""
    return f"wheelset_{j}_lateral"


def _bodies(base: Vehicle, lat: LateralParams) -> tuple:
    """The paper's bodies with the lateral DOFs: car body and bogies gain (y, ψ) after their
    vertical three and their yaw inertia; each wheelset's guide is mounted on a new lateral
    body placed just before it (a parent precedes its children)."""
    out = []
    for body in base.bodies:
        if body.name == CAR_BODY:
            out.append(dataclasses.replace(
                body, inertia=(body.inertia[0], body.inertia[1], lat.Icz),
                dofs=body.dofs + _lateral_dofs(("y_c", "psi_c"), "car", "car")))
        elif body.name in TRUCK_BODY.values():
            t = next(k for k, name in TRUCK_BODY.items() if name == body.name)
            what = "leading truck" if t == 1 else "trailing truck"
            out.append(dataclasses.replace(
                body, inertia=(body.inertia[0], body.inertia[1], lat.Itz),
                dofs=body.dofs + _lateral_dofs((f"y_t{t}", f"psi_t{t}"), body.name, what)))
        elif body.name in {f"wheelset_{j}" for j in WHEELSETS}:
            j = int(body.name.removeprefix("wheelset_"))
            name = wheelset_lateral_body(j)
            # Roll and pitch inertia: the wheelset's roll is driven, its pitch (spin) no DOF;
            # only the mass (on y) and Iwz (on ψ) enter M.
            out.append(RigidBody(name, body.origin, lat.mw, (0.0, 0.0, lat.Iwz),
                                 _lateral_dofs((f"y_w{j}", f"psi_w{j}"), f"wheelset_{j}",
                                               f"wheelset {j}")))
            out.append(dataclasses.replace(body, parent=name))
        else:
            out.append(body)
    return tuple(out)


def _yaw_lines(p: Params, lat: LateralParams) -> list[tuple[str, Line]]:
    """Per bogie and side, the line of a longitudinal yaw damper at ±yaw_semi_spacing in the
    secondary plane (hts above the bogie CG, hcs below the car CG), measured bogie minus car
    (−x) as the secondary longitudinal springs are."""
    v = p.vehicle
    h_secondary = p.geometry.wheel_radius + v.hwp + abs(v.htp) + v.hts
    out = []
    for t, x_t in ((1, v.l), (2, -v.l)):
        for side, sy in SIDES:
            y = -sy * lat.yaw_semi_spacing
            line = Line(Attachment(TRUCK_BODY[t], (0.0, y, v.hts), "truck"),
                        Attachment(CAR_BODY, (x_t, y, -v.hcs), "car"),
                        (-X_AXIS[0], -X_AXIS[1], -X_AXIS[2]), (x_t, y, h_secondary))
            out.append((f"yaw_damper_{TRUCK_TAG[t]}{side}", line))
    return out


def _yaw_dampers(p: Params, lat: LateralParams) -> list[MaxwellDamper]:
    """The four Maxwell yaw dampers on :func:`_yaw_lines`."""
    return [MaxwellDamper(name, "secondary", line, lat.yaw_stiffness, lat.yaw_damping)
            for name, line in _yaw_lines(p, lat)]


def _contacts(p: Params, lat: LateralParams) -> list[WheelRailContactElement]:
    """One linear contact per wheelset; gravitational stiffnesses W·λe/b0 and W·λe·b0."""
    b0 = p.vehicle.a
    contact = WheelRailContact(
        f11=lat.f11, f22=lat.f22, conicity=lat.conicity, rolling_radius=lat.rolling_radius,
        semi_gauge=b0, axle_load=lat.axle_load, f23=lat.f23, f33=lat.f33,
        gravitational_stiffness=None,
        gravitational_yaw_stiffness=lat.axle_load * lat.conicity * b0)
    return [WheelRailContactElement(f"contact_{j}", wheelset_lateral_body(j), contact)
            for j in WHEELSETS]


@functools.lru_cache(maxsize=16)
def full_vehicle(params: FullVehicleParams, config: str = "passive",
                 wheelset_input: str = "paper") -> Vehicle:
    """The full vehicle's description (immutable, cached per argument set).

    The paper's vehicle for ``params.params`` (``config`` and ``wheelset_input`` as in
    :func:`~railmr_mj.model.vehicle_paper.paper_vehicle`), its elements first in their order,
    then the yaw dampers (if ``yaw_damping`` > 0), then the four wheel–rail contacts. With
    lateral devices (``params.lateral.devices``, :class:`LateralDevices`) the secondary lateral
    dampers have csy = 0 (the devices act there, :func:`lateral_device_lines`), and with
    ``mr+yaw`` the Maxwell yaw dampers are left out (devices on their lines instead).
    """
    p, lat = params.params, params.lateral
    if lat.devices.active:  # MR dampers (or ideal devices) in the lateral positions: no csy there
        p = p.replace("vehicle", csy=0.0)
    base = paper_vehicle(p, config, wheelset_input)
    elements = list(base.elements)
    if lat.yaw_damping > 0 and lat.devices.devices != "mr+yaw":
        elements += _yaw_dampers(p, lat)
    elements += _contacts(p, lat)
    return dataclasses.replace(base, name="full", bodies=_bodies(base, lat),
                               elements=tuple(elements))


def with_devices(params: FullVehicleParams, devices: LateralDevices) -> FullVehicleParams:
    """``params`` with other lateral devices."""
    return dataclasses.replace(params, lateral=dataclasses.replace(params.lateral, devices=devices))


def lateral_device_lines(params: FullVehicleParams) -> tuple[tuple[str, Line], ...]:
    """(name, line) of each lateral device of ``params.lateral.devices``: the four secondary
    lateral positions (per bogie and side, the lines of ``secondary_lateral_*``: δ = y_bogie −
    y_car at the secondary plane, m), then with ``mr+yaw`` the four yaw-damper positions
    (δ = x_bogie − x_car at ±yaw_semi_spacing, m); none for ``passive``."""
    devices = params.lateral.devices
    if not devices.active:
        return ()
    base = full_vehicle(params)
    out = [(e.name.replace("secondary_lateral_", "lateral_device_"), e.line)
           for e in base.elements if e.name.startswith("secondary_lateral_")]
    if devices.devices == "mr+yaw":
        out += [(name.replace("yaw_damper_", "yaw_device_"), line)
                for name, line in _yaw_lines(params.params, params.lateral)]
    return tuple(out)


def _empty() -> np.ndarray:
    return np.zeros((0, 0))


@dataclass(frozen=True)
class SecondOrderSystemWithForces(SecondOrderSystem):
    """M q̈ + C q̇ + K q + Jᵀf = 0 with first-order force states f (N) of Maxwell elements,
    ḟ = diag(k)·J·q̇ − diag(k/c)·f (docs/model.md §11).

    ``mass``, ``damping``, ``stiffness`` hold everything but the Maxwell elements (the vehicle
    without its yaw dampers); :meth:`state_matrix` holds everything: x = [q, q̇, f], 2n + m
    states, its first n entries the coordinates, so a mode's shape is x[:n] as for the base
    class. A reader that needs the whole vehicle must read eigenvalues from
    :meth:`state_matrix`, not from the three matrices alone.

    Attributes
    ----------
    force_rows : np.ndarray
        J (m × n): each Maxwell element's elongation per coordinate (m per m or rad).
    force_stiffness, force_damping : np.ndarray
        k (N/m) and c (N·s/m) of each, shape (m,).
    force_names : tuple[str, ...]
        The elements' names.
    """

    force_rows: np.ndarray = field(default_factory=_empty)
    force_stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    force_damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    force_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        n, m = len(self.dofs), len(self.force_names)
        rows = self.force_rows if m else np.zeros((0, n))
        object.__setattr__(self, "force_rows", rows)
        if rows.shape != (m, n) or self.force_stiffness.shape != (m,) or \
                self.force_damping.shape != (m,):
            raise ValueError(f"force rows {rows.shape}, stiffness {self.force_stiffness.shape}, "
                             f"damping {self.force_damping.shape}: expected ({m}, {n}), ({m},)")
        if np.any(self.force_stiffness <= 0) or np.any(self.force_damping <= 0):
            raise ValueError("a Maxwell element needs k > 0 and c > 0")

    def state_matrix(self) -> np.ndarray:
        """A of ẋ = A x, x = [q, q̇, f] ((2n + m)², 1/s, 1/s², N/m·s⁻¹…)."""
        base = super().state_matrix()
        n, m = len(self.dofs), len(self.force_names)
        if m == 0:
            return base
        J, k, c = self.force_rows, self.force_stiffness, self.force_damping
        A = np.zeros((2 * n + m, 2 * n + m))
        A[:2 * n, :2 * n] = base
        A[n:2 * n, 2 * n:] = -np.linalg.solve(self.mass, J.T)
        A[2 * n:, n:2 * n] = k[:, None] * J
        A[2 * n:, 2 * n:] = np.diag(-k / c)
        return A


_DEFAULT: FullVehicleParams | None = None


def _default() -> FullVehicleParams:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_full_params()
    return _DEFAULT


def full_vehicle_system(params: FullVehicleParams | None, speed_m_s: float) -> SecondOrderSystemWithForces:
    """The full vehicle's linear model at forward speed ``speed_m_s`` (m/s, > 0) on straight,
    perfect track: 23 coordinates (dofs ``zc, phic, thetac, y_c, psi_c, zt1, …, y_w4, psi_w4``,
    labels in plain language) and the four yaw dampers' forces as states.

    Parameters
    ----------
    params : FullVehicleParams or None
        None: the shipped set (:func:`load_full_params`).
    speed_m_s : float
    """
    vehicle = full_vehicle(params if params is not None else _default())
    rolling = assemble_rolling(vehicle, speed_m_s)
    mat = rolling.matrices
    dofs = vehicle.free_dofs
    m = len(rolling.maxwell)
    return SecondOrderSystemWithForces(
        mat.M, mat.C, mat.K, tuple(d.name for d in dofs), tuple(d.label for d in dofs),
        force_rows=np.array([r.J for r in rolling.maxwell]) if m else _empty(),
        force_stiffness=np.array([r.k for r in rolling.maxwell]),
        force_damping=np.array([r.c for r in rolling.maxwell]),
        force_names=tuple(r.name for r in rolling.maxwell))
