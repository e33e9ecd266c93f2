"""The paper's 9-DOF vehicle (docs/model.md §1) as a :class:`~railmr_mj.model.vehicle.Vehicle`.

:func:`paper_vehicle` builds it from :class:`~railmr_mj.model.params.Params`: a car body and two
trucks (bounce, pitch, roll each), four wheelsets driven by the rails (a guidance body with a
heave slide, and its axle with a roll hinge), 36 spring–dampers of §1.3 and four MR damper
slots on the secondary vertical lines, the Equation-23 passenger points and the accelerometers.
Both engines read it: :func:`railmr_mj.model.analytic.build_matrices` and
:func:`railmr_mj.sim.mujoco.builder.build_spec`.

Geometry (x forward, y left, z up): the leading truck at x = +l; wheelset j of truck t at
x_t − sx·b (sx = −1 for a truck's front wheelset); heights from the axle (the wheel radius) up:
primary plane hwp above the axle, truck CG |htp| above it, secondary plane hts above the truck
CG, car CG hcs above that. Element order is part of the model (the MuJoCo tendon and site
numbering and the analytic summation order): secondary verticals, then per truck and side the
secondary longitudinal and lateral, then per wheel the primary vertical, longitudinal and
lateral, then the MR dampers.

With ``[flexible_car_body] modes`` > 0 the car body also bends: a
:class:`~railmr_mj.model.vehicle.BeamBody` ``car_body_flex`` on the rigid car body, added after
the wheelsets (so q keeps its nine coordinates first, then η_1 … η_n), carries the car-side ends
of the secondary elements and MR dampers, the passenger sites and the car's box; the rigid car
body keeps its centre site (docs/model.md §9). With modes = 0 the vehicle is the paper's, bit
for bit.
"""

from __future__ import annotations

import functools

from railmr_mj.model.params import Params, ParamsError
from railmr_mj.model.vehicle import (
    ROLL_AXIS,
    X_AXIS,
    Y_AXIS,
    Z_AXIS,
    Attachment,
    BeamBody,
    DamperDevice,
    Dof,
    Geom,
    Line,
    PassengerPoint,
    RigidBody,
    Scene,
    Sensor,
    Site,
    SpringDamper,
    Track,
    Vec3,
    Vehicle,
    WheelsetInput,
)

__all__ = [
    "paper_vehicle",
    "STANDARD_GRAVITY",
    "CAR_BODY",
    "CAR_BODY_FLEX",
    "TRUCK_BODY",
    "TRUCK_TAG",
    "DAMPERS",
    "SIDES",
    "WHEELSETS",
    "PASSENGERS",
    "FLOOR_POINTS",
    "RAIL_INPUTS",
]

STANDARD_GRAVITY = 9.81  # m/s², for the static loads a gravity-on model carries

CAR_BODY = "car_body"
CAR_BODY_FLEX = "car_body_flex"  # the car body's bending (a BeamBody), when it has modes
TRUCK_BODY = {1: "truck_leading", 2: "truck_trailing"}
TRUCK_TAG = {1: "l", 2: "t"}
DAMPERS = ("lr", "ll", "tr", "tl")
RAIL_INPUTS = ("z1r", "z1l", "z2r", "z2l", "z3r", "z3l", "z4r", "z4l")
SIDES = (("r", +1.0), ("l", -1.0))  # sy = +1 right (y < 0), −1 left (y > 0)
# Wheelsets 1–4 front to rear: (truck, sx) with sx = −1 for a truck's front wheelset (x = +b).
WHEELSETS = {1: (1, -1.0), 2: (1, +1.0), 3: (2, -1.0), 4: (2, +1.0)}
PASSENGERS = (("fr", 1, 1), ("fl", 1, -1), ("rr", -1, 1), ("rl", -1, -1))  # tag, sx (front +1), sy
# EN 12299's floor positions of a flexible car body: above each bogie centre and at the car
# centre, on the centre line (tag, x in units of l, front +1); sites floor_<tag>, sensors
# acc_floor_<tag>. A rigid car body has none (its outputs stay the paper's).
FLOOR_POINTS = (("leading", 1), ("centre", 0), ("trailing", -1))

# The MJCF's visual sizes, as fractions of the wheel radius (no physics depends on them).
AXLE_RADIUS = 0.25
WHEEL_WIDTH = 0.3


class _Heights:
    """Absolute heights (m) of the design geometry, from the parameters."""

    def __init__(self, params: Params) -> None:
        v, g = params.vehicle, params.geometry
        self.axle = g.wheel_radius  # wheelset axle centre
        self.primary = self.axle + v.hwp  # primary suspension plane
        self.truck = self.primary + abs(v.htp)  # truck centre of gravity
        self.secondary = self.truck + v.hts  # secondary suspension plane
        self.car = self.secondary + v.hcs  # car body centre of gravity


def _rigid_dofs(coord: tuple[str, str, str], joint_prefix: str, what: str) -> tuple[Dof, ...]:
    """[z, pitch, roll] of docs/model.md §1.1–§1.2: z up, pitch about +y (lowers the front),
    roll about −x (raises the right side)."""
    z, phi, theta = coord
    return (Dof(z, f"{joint_prefix}_z", "slide", Z_AXIS, f"{what} bounce"),
            Dof(phi, f"{joint_prefix}_pitch", "hinge", Y_AXIS, f"{what} pitch"),
            Dof(theta, f"{joint_prefix}_roll", "hinge", ROLL_AXIS, f"{what} roll"))


def _car_body(params: Params, h: _Heights) -> tuple[RigidBody, BeamBody | None]:
    """The rigid car body and, with bending modes, its :class:`BeamBody` (else None), which
    then holds the passenger sites and the box."""
    v, geo, pas = params.vehicle, params.geometry, params.passenger
    origin = (0.0, 0.0, h.car)
    centre = Site("car_center", (0.0, 0.0, 0.0), origin)
    sites = []
    for tag, sx, sy in PASSENGERS:  # front +x, right −y (docs/model.md §1.7)
        sites.append(Site(f"passenger_{tag}", (sx * pas.xd, -sy * pas.yd, pas.zd),
                          (sx * pas.xd, -sy * pas.yd, h.car + pas.zd)))
    # The box's floor is at the secondary plane (hcs below the CG).
    box = Geom("car_box", "box", (geo.car_length / 2, geo.car_width / 2, geo.car_height / 2),
               "car", pos=(0.0, 0.0, -v.hcs + geo.car_height / 2))
    # Yaw is no DOF and no parameter: Iz = Ix + Iy is an arbitrary valid value (triangle
    # inequality), needed only because a body has three principal moments.
    dofs = _rigid_dofs(("zc", "phic", "thetac"), "car", "car")
    inertia = (v.Icx, v.Icy, v.Icx + v.Icy)
    flex = params.flexible_car_body
    if flex.modes == 0:
        return RigidBody(CAR_BODY, origin, v.mc, inertia, dofs, sites=(centre, *sites),
                         geoms=(box,)), None
    modal = tuple(Dof(f"eta{k}", f"car_bending_{k}", "modal", Z_AXIS, f"car bending {k}")
                  for k in range(1, flex.modes + 1))
    for tag, sx in FLOOR_POINTS:  # on the floor, the secondary plane (hcs below the CG)
        sites.append(Site(f"floor_{tag}", (sx * v.l, 0.0, -v.hcs), (sx * v.l, 0.0, h.car - v.hcs)))
    bending = BeamBody(CAR_BODY_FLEX, CAR_BODY, origin, flex.beam_length(geo),
                       flex.beam_mass_per_length(v, geo), flex.EI, flex.damping_ratio, modal,
                       sites=tuple(sites), geoms=(box,))
    return RigidBody(CAR_BODY, origin, v.mc, inertia, dofs, sites=(centre,)), bending


def _truck(params: Params, h: _Heights, t: int) -> RigidBody:
    v, geo = params.vehicle, params.geometry
    name = TRUCK_BODY[t]
    origin = (_truck_x(params)[t], 0.0, h.truck)
    box = Geom(f"{name}_box", "box",
               (geo.truck_length / 2, geo.truck_width / 2, geo.truck_height / 2), "truck")
    what = "leading truck" if t == 1 else "trailing truck"
    return RigidBody(name, origin, v.mt, (v.Itx, v.Ity, v.Itx + v.Ity),
                     _rigid_dofs((f"zt{t}", f"phit{t}", f"thetat{t}"), name, what),
                     sites=(Site(f"{name}_center", (0.0, 0.0, 0.0), origin),), geoms=(box,))


def _wheelset(params: Params, h: _Heights, j: int) -> tuple[RigidBody, RigidBody]:
    """Wheelset j: a guidance body (heave slide; the primary horizontal elements attach to it,
    so wheelset roll does not feed them) and its axle (roll hinge; the axle boxes)."""
    v, r = params.vehicle, params.geometry.wheel_radius
    name = f"wheelset_{j}"
    origin = (_wheel_x(params)[j], 0.0, h.axle)
    guide = RigidBody(name, origin, 0.0, (0.0, 0.0, 0.0),
                      (Dof(f"{name}_z", f"{name}_z", "slide", Z_AXIS, f"wheelset {j} heave"),),
                      driven=True)
    geoms = [Geom(f"{name}_axle_geom", "cylinder", (AXLE_RADIUS * r, 0.0, 0.0), "wheel",
                  fromto=(0.0, -v.a, 0.0, 0.0, v.a, 0.0))]
    wheel_w = WHEEL_WIDTH * r  # m, the wheel's width; it is centred on the contact point (y = ±a)
    for side, sy in SIDES:
        geoms.append(Geom(f"wheel_{j}{side}", "cylinder", (r, 0.0, 0.0), "wheel",
                          fromto=(0.0, -sy * (v.a - wheel_w / 2), 0.0,
                                  0.0, -sy * (v.a + wheel_w / 2), 0.0)))
    axle = RigidBody(f"{name}_axle", origin, 0.0, (0.0, 0.0, 0.0),
                     (Dof(f"{name}_roll", f"{name}_roll", "hinge", ROLL_AXIS,
                          f"wheelset {j} roll"),),
                     parent=name, driven=True, geoms=tuple(geoms))
    return guide, axle


def _truck_x(params: Params) -> dict[int, float]:
    """x (m) of each truck's centre: the leading truck in front."""
    return {1: params.vehicle.l, 2: -params.vehicle.l}


def _wheel_x(params: Params) -> dict[int, float]:
    """x (m) of each wheelset's axle: a truck's front wheelset (sx = −1) at +b from it."""
    truck_x = _truck_x(params)
    return {j: truck_x[t] - sx * params.vehicle.b for j, (t, sx) in WHEELSETS.items()}


def _static_loads(params: Params) -> tuple[float, float]:
    """Static compressive force (N) on each secondary and each primary vertical spring."""
    v = params.vehicle
    f_secondary = v.mc * STANDARD_GRAVITY / 4.0  # car CG midway between (±l, ±ds)
    f_primary = (v.mt + 2.0 * f_secondary / STANDARD_GRAVITY) * STANDARD_GRAVITY / 4.0
    return f_secondary, f_primary


def _secondary(params: Params, h: _Heights, csz: float, car: str) -> list[SpringDamper]:
    """At (±l, ±ds): the four verticals (truck to car), then per truck and side the
    longitudinal and lateral elements in the secondary plane (hcs below the car CG, hts above
    the truck CG), measured truck minus car (direction −x, −y) as the paper's equations do.
    ``car`` is the body of their car-side ends (the rigid car body, or its bending)."""
    v, truck_x = params.vehicle, _truck_x(params)
    f_sec, _ = _static_loads(params)
    out = []
    for t in (1, 2):
        for side, sy in SIDES:
            tag, truck = f"{TRUCK_TAG[t]}{side}", TRUCK_BODY[t]
            line = Line(Attachment(truck, (0.0, -sy * v.ds, v.hts), "truck"),
                        Attachment(car, (truck_x[t], -sy * v.ds, -v.hcs), "car"),
                        Z_AXIS, (truck_x[t], -sy * v.ds, h.secondary))
            out.append(SpringDamper(f"secondary_vertical_{tag}", "secondary", line, v.ksz, csz,
                                    f_sec))
    for t in (1, 2):
        for side, sy in SIDES:
            tag, truck = f"{TRUCK_TAG[t]}{side}", TRUCK_BODY[t]
            ends = (Attachment(truck, (0.0, -sy * v.ds, v.hts), "truck"),
                    Attachment(car, (truck_x[t], -sy * v.ds, -v.hcs), "car"))
            point = (truck_x[t], -sy * v.ds, h.secondary)
            for kind, axis, k, c in (("longitudinal", X_AXIS, v.ksx, v.csx),
                                     ("lateral", Y_AXIS, v.ksy, v.csy)):
                out.append(SpringDamper(f"secondary_{kind}_{tag}", "secondary",
                                        Line(*ends, _neg(axis), point), k, c))
    return out


def _primary(params: Params, h: _Heights) -> list[SpringDamper]:
    """Per wheel (±b, ±dp), wheel by wheel: the vertical from the axle box to the truck, the
    longitudinal and lateral in the primary plane (|htp| below the truck CG, hwp above the
    axle) from the truck to the guidance body, measured truck minus wheelset (−x, −y)."""
    v, wheel_x = params.vehicle, _wheel_x(params)
    _, f_pri = _static_loads(params)
    below = -abs(v.htp)
    out = []
    for j, (t, sx) in WHEELSETS.items():
        truck = TRUCK_BODY[t]
        for side, sy in SIDES:
            tag = f"{j}{side}"
            point = (wheel_x[j], -sy * v.dp, h.primary)
            at_truck = Attachment(truck, (-sx * v.b, -sy * v.dp, below), "truck")
            line = Line(Attachment(f"wheelset_{j}_axle", (0.0, -sy * v.dp, v.hwp), "axlebox"),
                        at_truck, Z_AXIS, point)
            out.append(SpringDamper(f"primary_vertical_{tag}", "primary", line, v.kpz, v.cpz,
                                    f_pri))
            guide = Attachment(f"wheelset_{j}", (0.0, -sy * v.dp, v.hwp), "guide")
            for kind, axis, k, c in (("longitudinal", X_AXIS, v.kpx, v.cpx),
                                     ("lateral", Y_AXIS, v.kpy, v.cpy)):
                out.append(SpringDamper(f"primary_{kind}_{tag}", "primary",
                                        Line(at_truck, guide, _neg(axis), point), k, c))
    return out


def _dampers(vertical: list[SpringDamper]) -> list[DamperDevice]:
    """The MR damper slots: on the secondary vertical lines, in :data:`DAMPERS` order; u > 0
    pushes the car body up (docs/model.md §1.2)."""
    by_tag = {e.name.removeprefix("secondary_vertical_"): e.line for e in vertical}
    return [DamperDevice(f"mr_damper_{d}", f"mr_{d}", d, by_tag[d]) for d in DAMPERS]


def _neg(axis: Vec3) -> Vec3:
    return (-axis[0], -axis[1], -axis[2])


def _track(params: Params, wheelset_input: str) -> Track:
    v = params.vehicle
    gain = v.dp / v.a if wheelset_input == "paper" else 1.0
    wheelsets = tuple(WheelsetInput(j, f"wheelset_{j}_z", f"wheelset_{j}_roll",
                                    (2 * (j - 1), 2 * (j - 1) + 1), gain, v.a)
                      for j in WHEELSETS)
    return Track(RAIL_INPUTS, wheelsets, wheelset_input)


def _sensors(flexible: bool = False) -> tuple[Sensor, ...]:
    """Linear accelerations at the centres and passenger points, angular ones at the centres;
    with a bending car body also at its floor positions (:data:`FLOOR_POINTS`), last."""
    lin, ang = "linear_acceleration", "angular_acceleration"
    sensors = [Sensor("acc_car", lin, "car_center")]
    sensors += [Sensor(f"acc_{tag}", lin, f"passenger_{tag}") for tag, _sx, _sy in PASSENGERS]
    sensors += [Sensor(f"acc_{TRUCK_BODY[t]}", lin, f"{TRUCK_BODY[t]}_center") for t in (1, 2)]
    sensors += [Sensor("angacc_car", ang, "car_center")]
    sensors += [Sensor(f"angacc_{TRUCK_BODY[t]}", ang, f"{TRUCK_BODY[t]}_center") for t in (1, 2)]
    if flexible:
        sensors += [Sensor(f"acc_floor_{tag}", lin, f"floor_{tag}") for tag, _sx in FLOOR_POINTS]
    return tuple(sensors)


def _scene(params: Params, h: _Heights) -> Scene:
    """Ground and rails (the rails' heights are the input; their boxes are visual)."""
    v, r = params.vehicle, params.geometry.wheel_radius
    axle_r = AXLE_RADIUS * r  # m, also the rail's half height
    span = 2 * (v.l + v.b) + 2 * params.geometry.car_length  # m
    geoms = [Geom("ground", "plane", (span, span, 0.1), "grid")]
    for side, sy in SIDES:
        geoms.append(Geom(f"rail_{side}", "box", (span / 2, axle_r / 2, axle_r / 2), "rail",
                          pos=(0.0, -sy * v.a, -axle_r / 2)))
    return Scene(tuple(geoms), (0.0, 0.0, 4 * h.car), r)


# The lightest beam accepted, a share of mc: a lighter one's modal masses vanish beside the
# rigid body's in float64 (1e-300 kg/m gave "Singular matrix"), and no car body is that light.
MIN_BEAM_MASS_SHARE = 1e-6


def _check_beam(params: Params, bending: BeamBody) -> None:
    """The beam must fit its car body: no heavier than mc and with no more pitch inertia than
    Icy (the rest of the car body's mass sits at its centre, docs/model.md §9), and long enough
    to reach the secondary suspension and the passenger points."""
    v, p = params.vehicle, params.passenger
    L, rho_a = bending.length, bending.mass_per_length
    where = "[flexible_car_body]"
    if rho_a * L > v.mc * (1 + 1e-9):
        raise ParamsError(f"{where} mass_per_length × length = {rho_a * L:.6g} kg exceeds the car "
                          f"body's mass mc = {v.mc:.6g} kg")
    if rho_a * L**3 / 12 > v.Icy * (1 + 1e-9):
        raise ParamsError(f"{where}: a uniform beam of {rho_a * L:.6g} kg over {L:.6g} m has pitch "
                          f"inertia {rho_a * L**3 / 12:.6g} kg·m², more than the car body's Icy = "
                          f"{v.Icy:.6g} kg·m²; give a shorter length or a smaller mass_per_length")
    if rho_a * L < MIN_BEAM_MASS_SHARE * v.mc:
        raise ParamsError(f"{where} mass_per_length × length = {rho_a * L:.6g} kg is less than "
                          f"{MIN_BEAM_MASS_SHARE:g} of the car body's mass mc = {v.mc:.6g} kg: "
                          "its bending modes would have no mass (a singular mass matrix)")
    zeta = params.flexible_car_body.damping_ratio
    if zeta >= 1:
        raise ParamsError(f"{where} damping_ratio must be < 1, got {zeta:g}: a mode damped "
                          "critically or more does not oscillate, so it is no bending mode")
    reach = max(v.l, p.xd)
    if L / 2 < reach:
        raise ParamsError(f"{where} length = {L:.6g} m does not reach the secondary suspension "
                          f"and passenger points at ±{reach:.6g} m")


@functools.lru_cache(maxsize=64)
def paper_vehicle(params: Params, config: str = "passive", wheelset_input: str = "paper") -> Vehicle:
    """The paper's vehicle for ``params`` (immutable, cached per argument set).

    Parameters
    ----------
    params : Params
    config : {"passive", "mr"}
        ``"mr"``: the secondary vertical viscous damping csz is 0 (the MR dampers in its place).
    wheelset_input : {"paper", "rigid"}
        The wheelsets' reading of the rail heights (docs/model.md §4.6).
    """
    if config not in ("passive", "mr"):
        raise ValueError(f"config must be 'passive' or 'mr', got {config!r}")
    if wheelset_input not in ("paper", "rigid"):
        raise ValueError(f"wheelset_input must be 'paper' or 'rigid', got {wheelset_input!r}")
    h = _Heights(params)
    car, bending = _car_body(params, h)
    bodies: list = [car, _truck(params, h, 1), _truck(params, h, 2)]
    for j in WHEELSETS:
        bodies.extend(_wheelset(params, h, j))
    car_side = CAR_BODY
    if bending is not None:  # last: q = [the nine of §1.1, η_1 … η_n]
        _check_beam(params, bending)
        bodies.append(bending)
        car_side = CAR_BODY_FLEX
    csz = params.vehicle.csz if config == "passive" else 0.0
    secondary = _secondary(params, h, csz, car_side)
    elements = secondary + _primary(params, h) + _dampers(secondary[:4])
    passengers = tuple(PassengerPoint(tag, car_side, f"passenger_{tag}")
                       for tag, _sx, _sy in PASSENGERS)
    return Vehicle("liao_wang_2003", tuple(bodies), tuple(elements),
                   _track(params, wheelset_input), _sensors(bending is not None), passengers,
                   _scene(params, h), config)
