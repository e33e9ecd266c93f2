# Reference for tests/test_mjcf_equivalence.py: the MJCF text builder that
# railmr_mj/sim/mujoco/builder.py was before it was rebuilt on mujoco.MjSpec, verbatim from
# commit d8291de (git show d8291de:railmr_mj/sim/mujoco/builder.py). It is not used by railmr;
# the test compiles its XML and checks that the MjSpec builder gives the same MjModel. Change
# it only together with an intended change of the model, and say so in the commit.
"""MJCF text of the 9-DOF vehicle (SPEC §1), generated from the parameters only.

Every physical number in the XML is computed here from :class:`~railmr_mj.model.params.Params`
(masses, inertias, stiffness, damping, attachment points and heights); visual sizes come from
``params.geometry``. Nothing is typed twice: change the parameter file and the model follows.

Frame: x forward, y LEFT, z up; the leading truck is at x = +l. Bodies ``car_body``,
``truck_leading``, ``truck_trailing`` each carry three joints in SPEC order [z, φ, θ]:
slide z, hinge pitch (axis 0 1 0: positive lowers the front, as SPEC's φ) and hinge roll
(axis −1 0 0: positive raises the RIGHT side, y < 0, as SPEC's θ). The four wheelsets are
driven by the engine (see :func:`railmr_mj.sim.mujoco.model.wheelset_qpos`): a guidance body
with a slide-z joint (primary longitudinal and lateral springs attach to it, so wheelset roll
does not feed them) and a child with a roll hinge carrying the axle boxes (primary vertical
springs attach there at y = ∓dp).

Each spring–damper of SPEC §1 is a spatial tendon between sites on the real line of action,
with ``stiffness``, ``damping`` and ``springlength`` equal to its site distance (zero rest
force). A vertical element is one tendon named as in
:func:`railmr_mj.model.analytic.suspension_elements` (``secondary_vertical_lr``,
``primary_vertical_3l``, …); its sites sit at the two bodies' centre-of-gravity levels on the
vertical line through the attachment point, so a gravity preload adds no geometric stiffness.
A longitudinal or lateral element, in its plane (secondary: hcs below the car CG and hts above
the truck CG; primary: |htp| below the truck CG and hwp above the axle), is a pair of
antiparallel half tendons ``<name>_a`` and ``<name>_b`` (k/2, c/2 each), which cancels the
second-order length change a single finite tendon has under motion across its axis. The MR
dampers are motors on the tendons ``mr_damper_lr … mr_damper_tl`` along the secondary
vertical lines.

Run ``python -m railmr_mj.sim.mujoco.builder [PATH]`` to write the paper vehicle (passive
configuration, gravity off) to ``mjcf/liao_wang_2003.xml``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from railmr_mj.model.analytic import check_wheelset_input
from railmr_mj.model.params import Params, default_params

__all__ = [
    "build_mjcf",
    "write_paper_mjcf",
    "PAPER_MJCF",
    "GRAVITY",
    "WHEELSET_ARMATURE",
    "WHEELSET_PLACEHOLDER_MASS",
    "HORIZONTAL_SITE_SPACING",
    "DAMPERS",
    "WHEELSETS",
    "TIMESTEP",
]

# --- Modelling constants (not parameters of the paper; none of them enters the linear model) ---
GRAVITY = 9.81  # m/s², standard gravity (MuJoCo's default), used only when gravity=True
TIMESTEP = 5e-4  # s, default step in <option>; an engine may override it
# Prescribed wheelsets: an armature this large makes suspension forces (≲ 1e6 N) move a
# wheelset joint by ≲ 1e-3 m/s² · dt² within a step; the engine resets qpos/qvel every step.
WHEELSET_ARMATURE = 1e9  # kg (slide) and kg·m² (roll hinge)
# A moving body needs positive mass; the wheelset's motion is prescribed, so its mass enters
# nothing (gravcomp="1" cancels its weight when gravity is on). Not a paper parameter.
WHEELSET_PLACEHOLDER_MASS = 1.0  # kg (and kg·m² on each principal axis)
# Distance between the two sites of each half tendon of a horizontal (longitudinal or lateral)
# element, centred on the attachment point along the element's axis. It does not enter the
# linear model; with the antiparallel pair (see build_mjcf) it enters the forces only at third
# order in the motion, ~ (Δ/s)² relative for a motion Δ across the axis.
HORIZONTAL_SITE_SPACING = 0.5  # m

DAMPERS = ("lr", "ll", "tr", "tl")
SIDES = (("r", +1.0), ("l", -1.0))  # sy = +1 right (y < 0), −1 left (y > 0)
# Wheelsets 1–4 front to rear: (truck, sx) with sx = −1 for a truck's front wheelset (x = +b).
WHEELSETS = {1: (1, -1.0), 2: (1, +1.0), 3: (2, -1.0), 4: (2, +1.0)}
TRUCK_BODY = {1: "truck_leading", 2: "truck_trailing"}
TRUCK_TAG = {1: "l", 2: "t"}

PAPER_MJCF = Path("mjcf") / "liao_wang_2003.xml"


def _f(x: float) -> str:
    """Shortest round-trip text of a float (exact value in the XML)."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


class _Heights:
    """Absolute heights (m) of the design geometry, from the parameters."""

    def __init__(self, params: Params) -> None:
        v, g = params.vehicle, params.geometry
        self.axle = g.wheel_radius  # wheelset axle centre
        self.primary = self.axle + v.hwp  # primary suspension plane
        self.truck = self.primary + abs(v.htp)  # truck centre of gravity
        self.secondary = self.truck + v.hts  # secondary suspension plane
        self.car = self.secondary + v.hcs  # car body centre of gravity


def _static_loads(params: Params) -> tuple[float, float]:
    """Static compressive force (N) on each secondary and each primary vertical spring."""
    v = params.vehicle
    f_secondary = v.mc * GRAVITY / 4.0  # car CG midway between (±l, ±ds)
    f_primary = (v.mt + 2.0 * f_secondary / GRAVITY) * GRAVITY / 4.0  # truck + half the car
    return f_secondary, f_primary


def build_mjcf(
    params: Params,
    config: str = "passive",
    gravity: bool = False,
    wheelset_input: str = "paper",
) -> str:
    """MJCF text of the vehicle.

    Parameters
    ----------
    params : Params
        Every physical value of the model comes from here (visual sizes from ``geometry``).
    config : {"passive", "mr"}
        ``"mr"`` sets the secondary vertical viscous damping to 0 (MR dampers in its place,
        driven by the motors ``mr_lr … mr_tl``). Both configurations have the same four
        motors on the tendons ``mr_damper_lr … mr_damper_tl``; in ``"passive"`` their ctrl
        stays 0.
    gravity : bool
        Off (default): ``gravity="0 0 0"``, the paper's linear model about equilibrium. On:
        standard gravity, and each vertical spring's ``springlength`` is preloaded so its
        static force carries the weight above it: the vehicle rests at its design geometry.
    wheelset_input : {"paper", "rigid"}
        Accepted for symmetry with the other builders: the XML does not depend on it (the
        reading is the mapping from rail heights to wheelset joints, applied by the engine:
        :func:`railmr_mj.sim.mujoco.model.wheelset_qpos`).

    Returns
    -------
    str
        The MJCF document.
    """
    if config not in ("passive", "mr"):
        raise ValueError(f"config must be 'passive' or 'mr', got {config!r}")
    check_wheelset_input(wheelset_input)
    v, geo, pas = params.vehicle, params.geometry, params.passenger
    h = _Heights(params)
    csz = v.csz if config == "passive" else 0.0
    f_sec, f_pri = _static_loads(params) if gravity else (0.0, 0.0)
    e = HORIZONTAL_SITE_SPACING

    # Visual sizes (fractions of the geometry section; no physics depends on them).
    site_r = 0.06 * geo.wheel_radius
    ten_w = 0.03 * geo.wheel_radius
    wheel_w = 0.3 * geo.wheel_radius
    axle_r = 0.25 * geo.wheel_radius

    # Body origins (world, design geometry) = centres of gravity; wheelsets at the axle centre.
    truck_x = {1: v.l, 2: -v.l}
    wheel_x = {j: truck_x[t] - sx * v.b for j, (t, sx) in WHEELSETS.items()}  # sx = −1 → +b
    origin = {"car_body": (0.0, 0.0, h.car)}
    for t in (1, 2):
        origin[TRUCK_BODY[t]] = (truck_x[t], 0.0, h.truck)
    for j in WHEELSETS:
        origin[f"wheelset_{j}"] = origin[f"wheelset_{j}_axle"] = (wheel_x[j], 0.0, h.axle)

    sites: dict[str, list[tuple[str, tuple[float, float, float]]]] = {b: [] for b in origin}
    tendons: list[tuple[str, str, float, float, float, str, str]] = []  # name cls k c L0 s1 s2

    def site(body: str, name: str, world: tuple[float, float, float]) -> str:
        o = origin[body]
        sites[body].append((name, (world[0] - o[0], world[1] - o[1], world[2] - o[2])))
        return name

    # Vertical elements carry the static load when gravity is on. Their two sites are put at
    # the centre-of-gravity levels of the bodies they join (truck CG / car CG for the secondary,
    # axle centre / truck CG for the primary), on the vertical line through the attachment
    # point (x, y): a vertical force's moment does not depend on where along its line it acts,
    # and at these heights a body's pitch or roll moves its site only along the line, so a
    # preload adds no geometric stiffness (a short compressed strut of length s would add
    # −F/s of lateral stiffness and, with the paper's numbers, tip the car over in roll).
    L_sv = h.car - h.truck  # = hts + hcs
    L_pz = h.truck - h.axle  # = hwp + |htp|
    # Tendon force = −k(L − L0); a compressive static force F needs L0 = L + F/k.
    L0_sv = L_sv + f_sec / v.ksz
    L0_pz = L_pz + f_pri / v.kpz

    def horizontal(name: str, cls: str, k: float, c: float, point: tuple[float, float, float],
                   axis: int, body_a: str, role_a: str, body_b: str, role_b: str) -> None:
        """A horizontal element as two antiparallel half tendons ``name_a``, ``name_b``.

        Half a runs from body_a's site at P − (s/2)·axis to body_b's at P + (s/2)·axis, half b
        the other way round, each with k/2 and c/2. Their linear forces add up to the element;
        the second-order length change of one tendon under motion across its axis (Δ²/2s)
        pulls one way in half a and the other way in half b, so the pair keeps only the
        geometric terms an ideal zero-length spring would have (no dependence on s).
        """
        for half, sgn in (("a", -1.0), ("b", +1.0)):
            pa = list(point)
            pb = list(point)
            pa[axis] += sgn * e / 2
            pb[axis] -= sgn * e / 2
            sa = site(body_a, f"{name}_{half}_{role_a}", tuple(pa))
            sb = site(body_b, f"{name}_{half}_{role_b}", tuple(pb))
            tendons.append((f"{name}_{half}", cls, k / 2, c / 2, e, sa, sb))

    # Car body reference sites: centre and the Equation-23 passenger points (front +x, right −y).
    site("car_body", "car_center", origin["car_body"])
    for tag, sx, sy in (("fr", 1, 1), ("fl", 1, -1), ("rr", -1, 1), ("rl", -1, -1)):
        site("car_body", f"passenger_{tag}", (sx * pas.xd, -sy * pas.yd, h.car + pas.zd))
    for t in (1, 2):
        site(TRUCK_BODY[t], f"{TRUCK_BODY[t]}_center", origin[TRUCK_BODY[t]])

    # Secondary suspension, at (±l, ±ds): vertical, then longitudinal and lateral in the
    # secondary plane (hcs below the car CG, hts above the truck CG).
    mr_sites = {}
    for t in (1, 2):
        truck = TRUCK_BODY[t]
        for side, sy in SIDES:
            tag = f"{TRUCK_TAG[t]}{side}"
            x, y = truck_x[t], -sy * v.ds
            s_t = site(truck, f"secondary_vertical_{tag}_truck", (x, y, h.truck))
            s_c = site("car_body", f"secondary_vertical_{tag}_car", (x, y, h.car))
            tendons.append((f"secondary_vertical_{tag}", "secondary", v.ksz, csz, L0_sv, s_t, s_c))
            mr_sites[tag] = (s_t, s_c)
    for t in (1, 2):
        truck = TRUCK_BODY[t]
        for side, sy in SIDES:
            tag = f"{TRUCK_TAG[t]}{side}"
            point = (truck_x[t], -sy * v.ds, h.secondary)
            horizontal(f"secondary_longitudinal_{tag}", "secondary", v.ksx, v.csx, point, 0,
                       truck, "truck", "car_body", "car")
            horizontal(f"secondary_lateral_{tag}", "secondary", v.ksy, v.csy, point, 1,
                       truck, "truck", "car_body", "car")
    # Primary suspension at each wheel (±b, ±dp): vertical from the axle box (on the rolling
    # axle) to the truck; longitudinal and lateral in the primary plane (|htp| below the truck
    # CG, hwp above the axle) to the wheelset guidance body, which does not roll.
    for j, (t, _sx) in WHEELSETS.items():
        truck = TRUCK_BODY[t]
        for side, sy in SIDES:
            tag = f"{j}{side}"
            x, y = wheel_x[j], -sy * v.dp
            s_a = site(f"wheelset_{j}_axle", f"primary_vertical_{tag}_axlebox", (x, y, h.axle))
            s_t = site(truck, f"primary_vertical_{tag}_truck", (x, y, h.truck))
            tendons.append((f"primary_vertical_{tag}", "primary", v.kpz, v.cpz, L0_pz, s_a, s_t))
            point = (x, y, h.primary)
            horizontal(f"primary_longitudinal_{tag}", "primary", v.kpx, v.cpx, point, 0,
                       truck, "truck", f"wheelset_{j}", "guide")
            horizontal(f"primary_lateral_{tag}", "primary", v.kpy, v.cpy, point, 1,
                       truck, "truck", f"wheelset_{j}", "guide")

    def site_lines(body: str, indent: str) -> None:
        for name, pos in sites[body]:
            w(f'{indent}<site name="{name}" pos="{_v(*pos)}"/>')

    lines: list[str] = []
    w = lines.append

    w('<mujoco model="liao_wang_2003">')
    w("  <!-- Generated by railmr_mj.sim.mujoco.builder from the parameters (railmr_mj/model/data/")
    w("       liao_wang_2003.toml): do not edit; python -m railmr_mj.sim.mujoco.builder rewrites it. -->")
    w('  <compiler angle="radian" autolimits="true"/>')
    g_vec = _v(0.0, 0.0, -GRAVITY) if gravity else "0 0 0"
    w("  <!-- RK4: implicit integrators drop the cross-tree damping of the tendons (NOTES). -->")
    w(f'  <option timestep="{_f(TIMESTEP)}" integrator="RK4" gravity="{g_vec}">')
    w('    <flag contact="disable"/>')
    w("  </option>")
    w("  <visual>")
    w('    <global azimuth="-130" elevation="-20"/>')
    w('    <map znear="0.01"/>')
    w("  </visual>")
    w("  <default>")
    w('    <geom contype="0" conaffinity="0" group="1"/>')
    w(f'    <site size="{_f(site_r)}" group="3"/>')
    w(f'    <tendon width="{_f(ten_w)}"/>')
    for cls, rgba in (("secondary", "0.2 0.6 1 1"), ("primary", "1 0.6 0.1 1"),
                      ("mr", "0.9 0.1 0.1 1")):
        w(f'    <default class="{cls}">')
        w(f'      <tendon rgba="{rgba}"/>')
        w("    </default>")
    w("  </default>")
    w("  <asset>")
    w('    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" '
      'rgb2="0.2 0.25 0.3" width="512" height="512"/>')
    w('    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>')
    w('    <material name="car" rgba="0.75 0.78 0.82 0.35"/>')
    w('    <material name="truck" rgba="0.25 0.25 0.28 0.6"/>')
    w('    <material name="wheel" rgba="0.55 0.55 0.6 1"/>')
    w('    <material name="rail" rgba="0.6 0.6 0.65 1"/>')
    w("  </asset>")
    w("  <worldbody>")
    w(f'    <light pos="0 0 {_f(4 * h.car)}" dir="0 0 -1" directional="true"/>')
    span = 2 * (v.l + v.b) + 2 * geo.car_length
    w(f'    <geom name="ground" type="plane" size="{_v(span, span, 0.1)}" material="grid"/>')
    for side, sy in SIDES:
        w(f'    <geom name="rail_{side}" type="box" pos="{_v(0, -sy * v.a, -axle_r / 2)}" '
          f'size="{_v(span / 2, axle_r / 2, axle_r / 2)}" material="rail"/>')

    # ---- car body ---------------------------------------------------------------------------
    w(f'    <body name="car_body" pos="{_v(*origin["car_body"])}">')
    w("      <!-- qpos order [z, phi, theta] = SPEC's [zc, phic, thetac] -->")
    w('      <joint name="car_z" type="slide" axis="0 0 1"/>')
    w('      <joint name="car_pitch" type="hinge" axis="0 1 0"/>')
    w('      <joint name="car_roll" type="hinge" axis="-1 0 0"/>')
    w("      <!-- diaginertia = [Icx, Icy, Icz]; yaw is no DOF, so Icz (not a parameter) is "
      "set to Icx + Icy -->")
    w(f'      <inertial pos="0 0 0" mass="{_f(v.mc)}" '
      f'diaginertia="{_v(v.Icx, v.Icy, v.Icx + v.Icy)}"/>')
    w(f'      <geom name="car_box" type="box" pos="{_v(0, 0, -v.hcs + geo.car_height / 2)}" '
      f'size="{_v(geo.car_length / 2, geo.car_width / 2, geo.car_height / 2)}" material="car"/>')
    site_lines("car_body", "      ")
    w("    </body>")

    # ---- trucks -----------------------------------------------------------------------------
    for t in (1, 2):
        name = TRUCK_BODY[t]
        w(f'    <body name="{name}" pos="{_v(*origin[name])}">')
        w(f'      <joint name="{name}_z" type="slide" axis="0 0 1"/>')
        w(f'      <joint name="{name}_pitch" type="hinge" axis="0 1 0"/>')
        w(f'      <joint name="{name}_roll" type="hinge" axis="-1 0 0"/>')
        w("      <!-- diaginertia = [Itx, Ity, Itz]; Itz (not a parameter, no yaw DOF) = "
          "Itx + Ity -->")
        w(f'      <inertial pos="0 0 0" mass="{_f(v.mt)}" '
          f'diaginertia="{_v(v.Itx, v.Ity, v.Itx + v.Ity)}"/>')
        w(f'      <geom name="{name}_box" type="box" '
          f'size="{_v(geo.truck_length / 2, geo.truck_width / 2, geo.truck_height / 2)}" '
          f'material="truck"/>')
        site_lines(name, "      ")
        w("    </body>")

    # ---- wheelsets (prescribed by the engine) ----------------------------------------------
    w("    <!-- Wheelsets follow the rails: the engine writes their joints' qpos and qvel every")
    w("         step (railmr_mj.sim.mujoco.model.set_wheelsets). Joints, not mocap bodies, so the")
    w("         dampers see the wheelset velocity. The huge armature keeps the suspension forces")
    w("         from moving them within a step; gravcomp cancels their own weight. -->")
    mw = WHEELSET_PLACEHOLDER_MASS
    for j in WHEELSETS:
        w(f'    <body name="wheelset_{j}" pos="{_v(*origin[f"wheelset_{j}"])}" gravcomp="1">')
        w(f'      <joint name="wheelset_{j}_z" type="slide" axis="0 0 1" '
          f'armature="{_f(WHEELSET_ARMATURE)}"/>')
        w(f'      <inertial pos="0 0 0" mass="{_f(mw)}" diaginertia="{_v(mw, mw, mw)}"/>')
        site_lines(f"wheelset_{j}", "      ")
        w(f'      <body name="wheelset_{j}_axle" gravcomp="1">')
        w(f'        <joint name="wheelset_{j}_roll" type="hinge" axis="-1 0 0" '
          f'armature="{_f(WHEELSET_ARMATURE)}"/>')
        w(f'        <inertial pos="0 0 0" mass="{_f(mw)}" diaginertia="{_v(mw, mw, mw)}"/>')
        w(f'        <geom name="wheelset_{j}_axle_geom" type="cylinder" '
          f'fromto="{_v(0, -v.a, 0, 0, v.a, 0)}" size="{_f(axle_r)}" material="wheel"/>')
        for side, sy in SIDES:
            w(f'        <geom name="wheel_{j}{side}" type="cylinder" '
              f'fromto="{_v(0, -sy * (v.a - wheel_w / 2), 0, 0, -sy * (v.a + wheel_w / 2), 0)}" '
              f'size="{_f(geo.wheel_radius)}" material="wheel"/>')
        site_lines(f"wheelset_{j}_axle", "        ")
        w("      </body>")
        w("    </body>")
    w("  </worldbody>")

    # ---- tendons ----------------------------------------------------------------------------
    w("  <!-- One spatial tendon per vertical spring-damper of SPEC section 1, two antiparallel")
    w("       half tendons (_a, _b) per horizontal one. springlength = site distance (zero rest")
    w("       force) or, with gravity on, the vertical ones preloaded to carry the weight. -->")
    w("  <tendon>")
    for name, cls, k, c, L0, s1, s2 in tendons:
        w(f'    <spatial name="{name}" class="{cls}" stiffness="{_f(k)}" damping="{_f(c)}" '
          f'springlength="{_f(L0)}">')
        w(f'      <site site="{s1}"/><site site="{s2}"/>')
        w("    </spatial>")
    w("    <!-- MR damper lines of action (the secondary vertical springs' sites); the force")
    w("         comes from the motors below, so no stiffness or damping here. -->")
    for d in DAMPERS:
        s1, s2 = mr_sites[d]
        w(f'    <spatial name="mr_damper_{d}" class="mr" springlength="{_f(L_sv)}">')
        w(f'      <site site="{s1}"/><site site="{s2}"/>')
        w("    </spatial>")
    w("  </tendon>")

    # ---- actuators --------------------------------------------------------------------------
    w("  <!-- ctrl = MR damper force pushing the two ends apart = force on the car body, upward")
    w("       (analytic u). Present in both configurations; ctrl stays 0 in 'passive'. -->")
    w("  <actuator>")
    for d in DAMPERS:
        w(f'    <motor name="mr_{d}" tendon="mr_damper_{d}" gear="1"/>')
    w("  </actuator>")

    # ---- sensors ----------------------------------------------------------------------------
    w("  <!-- World-frame accelerations (proper acceleration a - g when gravity is on). -->")
    w("  <sensor>")
    w('    <framelinacc name="acc_car" objtype="site" objname="car_center"/>')
    for tag in ("fr", "fl", "rr", "rl"):
        w(f'    <framelinacc name="acc_{tag}" objtype="site" objname="passenger_{tag}"/>')
    w('    <framelinacc name="acc_truck_leading" objtype="site" objname="truck_leading_center"/>')
    w('    <framelinacc name="acc_truck_trailing" objtype="site" objname="truck_trailing_center"/>')
    w('    <frameangacc name="angacc_car" objtype="site" objname="car_center"/>')
    w('    <frameangacc name="angacc_truck_leading" objtype="site" '
      'objname="truck_leading_center"/>')
    w('    <frameangacc name="angacc_truck_trailing" objtype="site" '
      'objname="truck_trailing_center"/>')
    w("  </sensor>")
    w("</mujoco>")
    return "\n".join(lines) + "\n"


def write_paper_mjcf(path: str | Path = PAPER_MJCF) -> Path:
    """Write the paper vehicle (default parameters, passive configuration, gravity off)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_mjcf(default_params(), config="passive", gravity=False))
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv:
        target = Path(argv[0])
    else:
        # The repository's mjcf/ directory (this file lives in <repo>/railmr_mj/).
        target = Path(__file__).resolve().parents[3] / PAPER_MJCF
    out = write_paper_mjcf(target)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
