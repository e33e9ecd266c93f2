"""Where a recording draws the vehicle: MuJoCo kinematics of the recorded, exaggerated motion.

One job: from a :class:`~railmr_mj.sim.scenario.Result` and its parameters, the world positions
of the bodies, spring tendons and damper struts at each 3D frame (``mj_kinematics`` of the model
:func:`railmr_mj.sim.mujoco.builder.build_mjcf` generates: positions only, no dynamics), with
every motion exaggerated about the vehicle's quasi-static pose on the track plane; and the rail
profile the wheelsets ran over. A flexible car body is drawn bent: the points on it (spring and
damper ends) move by the drawn offsets of :mod:`railmr_mj.apps.recording_bending` along the car
body's vertical. The full vehicle (docs/model.md §11) also moves sideways and yaws: the MJCF is
the vertical model's, so its bodies (and every point on them) are then moved by their drawn
lateral displacement and turned by their drawn yaw about their own centres
(:func:`lateral_line`, :func:`drawn_lateral`), and its rails follow their lateral positions. No
Rerun here. Lengths in m, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from railmr_mj.apps.recording_bending import (
    BENDING_DRAWN,
    Bending,
    beam_of,
    bending_exaggeration,
    peak_bending,
)
from railmr_mj.apps.recording_entities import BODY_ENTITIES, frame_indices, is_flexible, is_full
from railmr_mj.model.params import Params
from railmr_mj.model.track import wheelset_offsets
from railmr_mj.sim.mujoco.builder import TRUCK_BODY
from railmr_mj.sim.mujoco.model import Layout, load_model, wheelset_map
from railmr_mj.sim.scenario import Result
from railmr_mj.vocabulary import DAMPERS

__all__ = ["DAMPER_DRAW_OFFSET", "bending_factor", "rail_profile", "track_plane", "contact_xy", "display_pose", "Scene",
           "scene_model", "Frames", "kinematics", "LATERAL_BODIES", "lateral_rail_profile", "lateral_line",
           "drawn_lateral"]

DAMPER_DRAW_OFFSET = 0.35  # m along the body x axis: the damper strut beside its spring


def tendon_sites(model, tendon: int) -> list[int]:
    adr, num = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
    sites = [int(model.wrap_objid[k]) for k in range(adr, adr + num)
             if model.wrap_type[k] == mujoco.mjtWrap.mjWRAP_SITE]
    if len(sites) != 2:
        raise ValueError(f"tendon {model.tendon(tendon).name!r} is not a two-site tendon")
    return sites


# The MJCF bodies that carry the full vehicle's lateral coordinates (with every body below
# them), in the order of Result.q's [y ψ] pairs after the nine vertical ones (Result.q).
LATERAL_BODIES = ("car_body", TRUCK_BODY[1], TRUCK_BODY[2], "wheelset_1", "wheelset_2", "wheelset_3", "wheelset_4")


def _profile(result: Result, params: Params, rails: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = params.vehicle.V
    back = float(wheelset_offsets(params.vehicle)[-1])
    s1 = V * result.t
    s4 = s1 - back
    behind = s4 < s1[0]
    sigma = np.concatenate((s4[behind], s1))
    values = np.concatenate((rails[behind][:, 6:8], rails[:, 0:2]))
    return sigma, values


def rail_profile(result: Result, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(σ, z (N, 2)): rail heights [right, left] against distance σ = V·t − offset_j.

    Every wheelset runs over the same rails with a delay (Equation 25), so wheelset 1's
    history gives the profile from σ = 0 on, and wheelset 4's the part behind it.
    """
    return _profile(result, params, np.asarray(result.rails, dtype=float))


def lateral_rail_profile(result: Result, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(σ, y (N, 2)): the full vehicle's lateral rail positions [right, left] (m, positive left,
    from each rail's design position ∓a) against distance, as :func:`rail_profile`."""
    return _profile(result, params, np.asarray(result.lateral_rails, dtype=float))


def _wheelset_x(params: Params) -> np.ndarray:
    """x of the wheelsets 1–4 from the car centre (m, forward)."""
    v = params.vehicle
    return v.l + v.b - wheelset_offsets(v)


def lateral_line(result: Result, params: Params) -> np.ndarray:
    """(T, 2) [y0, s]: least-squares line y = y0 + s·x through the track's centreline
    (y_l + y_r)/2 under the four wheelsets at each sample (m, rad: s is the track's direction,
    the yaw of a body lying along it): the lateral counterpart of :func:`track_plane`, about
    which the lateral motions are exaggerated. The wheelsets are symmetric about x = 0, so
    y0 = mean and s = Σx·c/Σx²."""
    x = _wheelset_x(params)
    lat = np.asarray(result.lateral_rails, dtype=float)
    centre = 0.5 * (lat[:, 0::2] + lat[:, 1::2])  # (T, 4)
    return np.column_stack((centre.mean(axis=1), centre @ x / (x @ x)))


def drawn_lateral(result: Result, k: int, ex: float, body_x: np.ndarray, line: np.ndarray | None) -> np.ndarray:
    """(7, 2) [y, ψ] of :data:`LATERAL_BODIES` as drawn at sample ``k``: exaggerated by ``ex``
    about the track's line (:func:`lateral_line`: a body at x on it is at y0 + s·x, yawed by
    s), or about the design position without one; ``body_x`` (7,) the bodies' design x (m)."""
    q = np.asarray(result.q[k, 9:23], dtype=float).reshape(7, 2)
    if line is None:
        return ex * q
    y0, slope = line[k]
    ref = np.column_stack((y0 + slope * np.asarray(body_x, dtype=float), np.full(7, slope)))
    return ref + ex * (q - ref)


def _yaw_quat(psi: float) -> np.ndarray:
    return np.array([np.cos(0.5 * psi), 0.0, 0.0, np.sin(0.5 * psi)])  # wxyz about +z


def _shift_laterally(model, data, roots: np.ndarray, drawn: np.ndarray) -> None:
    """Move every body and site of root body ``roots[i]`` by ``drawn[i]`` = [y, ψ]: turned by
    ψ about +z around the root's centre, then moved by y along +y (after mj_kinematics, in
    place; the vertical motion's pose stays)."""
    centre = {int(r): data.xpos[r].copy() for r in roots}
    turn = {}
    for (y, psi), r in zip(drawn, roots):
        c, sn = np.cos(psi), np.sin(psi)
        turn[int(r)] = (np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]), np.array([0.0, y, 0.0]),
                        _yaw_quat(psi))

    def moved(point: np.ndarray, r: int) -> np.ndarray:
        rot, shift, _ = turn[r]
        return centre[r] + rot @ (point - centre[r]) + shift

    for b in range(1, model.nbody):
        r = int(model.body_rootid[b])
        if r not in turn:
            continue
        rot, _, qz = turn[r]
        data.xpos[b] = moved(data.xpos[b], r)
        data.xmat[b] = (rot @ data.xmat[b].reshape(3, 3)).ravel()
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qz, data.xquat[b])
        data.xquat[b] = quat
    for site in range(model.nsite):
        r = int(model.body_rootid[model.site_bodyid[site]])
        if r in turn:
            data.site_xpos[site] = moved(data.site_xpos[site], r)


def track_plane(result: Result, params: Params) -> np.ndarray:
    """(T, 3) [r0, g, h]: least-squares plane z = r0 + g·x + h·y through the 8 wheel–rail
    contact heights of each sample (x forward from the car centre, y left; m, rad).

    The wheel positions are symmetric (x = ±(l ± b), y = ∓a), so the fit decouples:
    r0 = mean height, g = Σxz/Σx², h = Σyz/Σy².
    """
    x, y = contact_xy(params)
    z = np.asarray(result.rails, dtype=float)
    return np.column_stack((z.mean(axis=1), z @ x / (x @ x), z @ y / (y @ y)))


def contact_xy(params: Params) -> tuple[np.ndarray, np.ndarray]:
    v = params.vehicle
    xw = v.l + v.b - wheelset_offsets(v)  # wheelsets 1-4
    x = np.repeat(xw, 2)
    y = np.tile([-v.a, v.a], 4)  # [right, left] per wheelset, as Result.rails
    return x, y


def display_pose(result: Result, params: Params, k: int, ex: float, plane: np.ndarray | None,
                 heave_scale: float = 1.0):
    """Exaggerated vehicle coordinates (9,) and rail heights (8,) of sample k.

    With a plane [r0, g, h], motions are exaggerated about the vehicle's quasi-static pose
    on that plane (kept at true scale); without, about the design position. ``heave_scale``
    is the wheelset input's factor on the mean rail height (dp/a for the paper's reading,
    1 for a rigid wheelset): the vehicle follows a rail plane with heave and pitch scaled by
    it and roll unscaled (the wheelset map of :func:`railmr_mj.sim.mujoco.model.wheelset_qpos`).
    """
    q, rails = result.q[k, :9], result.rails[k]  # a flexible car body: its centre section (its bending: recording_bending)
    if plane is None:
        return ex * q, ex * rails
    r0, g, h = plane[k]
    v = params.vehicle
    r0s, gs = heave_scale * r0, heave_scale * g
    # docs/model.md §1.2 signs: z(x) = z_c − x·φ (pitch lowers the front),
    # z(y) = z_c − y·θ (roll raises right).
    q_ref = np.array([r0s, -gs, -h, r0s + gs * v.l, -gs, -h, r0s - gs * v.l, -gs, -h])
    x, y = contact_xy(params)
    rails_ref = r0 + g * x + h * y
    return q_ref + ex * (q - q_ref), rails_ref + ex * (rails - rails_ref)


@dataclass
class Scene:
    """The MuJoCo model the 3D scene is drawn from, with the sites and bodies it reads."""

    model: mujoco.MjModel
    data: mujoco.MjData
    layout: Layout
    wheelset_map: np.ndarray  # (8, 8): rail heights → wheelset qpos
    heave_scale: float  # the wheelset input's factor on the mean rail height
    spring_sites: dict[str, list[list[int]]]  # element group → [site 1, site 2] per tendon
    damper_sites: dict[str, list[int]]  # damper → [site 1, site 2]
    bodies: dict[str, int]  # MJCF body name → body id
    car_sites: dict[int, float]  # a flexible car body's sites → x (m) from its centre; empty if rigid
    hinge_x: np.ndarray  # a flexible car body's chain: each hinge's x (m), in Result.q's bending order
    lateral_roots: np.ndarray  # body ids of LATERAL_BODIES (each a root of the MJCF's tree)
    lateral_x: np.ndarray  # their design x (m) from the car centre


def _car_body_points(model: mujoco.MjModel, layout: Layout) -> tuple[dict[int, float], np.ndarray]:
    """The sites on a flexible car body's chain and its hinges, by x (m) from the car body's
    centre at the design geometry (none for a rigid car body)."""
    if not layout.bending_qpos.size:
        return {}, np.zeros(0)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    car = int(model.body("car_body").id)
    chain = {b for b in range(model.nbody) if model.body_rootid[b] == model.body_rootid[car]}
    x0 = float(data.xpos[car][0])
    sites = {s: float(data.site_xpos[s][0]) - x0 for s in range(model.nsite) if model.site_bodyid[s] in chain}
    joints = [int(model.dof_jntid[d]) for d in layout.bending_dof]
    return sites, np.array([float(data.xanchor[j][0]) - x0 for j in joints])


def scene_model(result: Result, params: Params) -> Scene:
    """The MJCF model of the run's configuration (passive or MR) and its scene mapping."""
    config = "passive" if result.mode == "passive" else "mr"
    model, layout = load_model(params, config=config)
    T = wheelset_map(params, result.meta.get("wheelset_input", "paper"))
    car_sites, hinge_x = _car_body_points(model, layout)
    return Scene(
        model=model,
        data=mujoco.MjData(model),
        layout=layout,
        wheelset_map=T,
        heave_scale=2.0 * float(T[0, 0]),  # z_w = scale·(z_r + z_l)/2
        spring_sites={g: [tendon_sites(model, int(i)) for i in ids]
                      for g, ids in layout.element_tendons.items()},
        damper_sites={d: tendon_sites(model, int(model.tendon(f"mr_damper_{d}").id))
                      for d in DAMPERS},
        bodies={name: int(model.body(name).id) for name in BODY_ENTITIES},
        car_sites=car_sites,
        hinge_x=hinge_x,
        lateral_roots=np.array([int(model.body(name).id) for name in LATERAL_BODIES]),
        lateral_x=np.array([float(model.body_pos[model.body(name).id][0]) for name in LATERAL_BODIES]),
    )


@dataclass
class Frames:
    """World positions of the drawn motion at each 3D frame (MuJoCo kinematics)."""

    pos: dict[str, np.ndarray]  # body → (nf, 3)
    quat: dict[str, np.ndarray]  # body → (nf, 4), Rerun xyzw
    springs: dict[str, np.ndarray]  # element group → (nf, tendons, 2, 3)
    struts: dict[str, np.ndarray]  # damper → (nf, 2, 3)


def kinematics(scene: Scene, result: Result, params: Params, idx: np.ndarray, ex: float,
               plane: np.ndarray | None, bending: Bending | None = None) -> Frames:
    """Place the bodies, springs and damper struts of the exaggerated motion at rows ``idx``;
    with ``bending`` (a flexible car body) the points on the car body follow its drawn bend;
    a full-vehicle run's bodies also move sideways and yaw (:func:`drawn_lateral`, about the
    track's line when ``plane`` is given: the motions are then exaggerated about the track)."""
    model, data, layout = scene.model, scene.data, scene.layout
    line = None
    if is_full(result) and plane is not None:
        line = lateral_line(result, params)
    bend = _site_offsets(scene, bending)
    off = np.array([DAMPER_DRAW_OFFSET, 0.0, 0.0])
    nf = len(idx)
    out = Frames(pos={name: np.empty((nf, 3)) for name in scene.bodies},
                  quat={name: np.empty((nf, 4)) for name in scene.bodies},
                  springs={g: np.empty((nf, len(s), 2, 3)) for g, s in scene.spring_sites.items()},
                  struts={d: np.empty((nf, 2, 3)) for d in DAMPERS})
    for f, k in enumerate(idx):
        data.qpos[:] = 0.0
        q_disp, rails_disp = display_pose(result, params, k, ex, plane, scene.heave_scale)
        data.qpos[layout.vehicle_qpos] = q_disp
        data.qpos[layout.wheelset_qpos] = scene.wheelset_map @ rails_disp
        mujoco.mj_kinematics(model, data)
        if is_full(result):
            _shift_laterally(model, data, scene.lateral_roots,
                             drawn_lateral(result, k, ex, scene.lateral_x, line))
        for name, b in scene.bodies.items():
            out.pos[name][f] = data.xpos[b]
            w, x, y, z = data.xquat[b]
            out.quat[name][f] = (x, y, z, w)  # MuJoCo wxyz → Rerun xyzw
        up = data.xmat[scene.bodies["car_body"]].reshape(3, 3)[:, 2]  # the car body's vertical

        def lift(s: int, strut: bool = False) -> np.ndarray:
            if s not in bend:
                return 0.0
            return bend[s][1 if strut else 0][f] * up

        for g, pairs in scene.spring_sites.items():
            for e, (s1, s2) in enumerate(pairs):
                out.springs[g][f, e, 0] = data.site_xpos[s1] + lift(s1)
                out.springs[g][f, e, 1] = data.site_xpos[s2] + lift(s2)
        for d, sites in scene.damper_sites.items():
            for e, s in enumerate(sites):
                b = model.site_bodyid[s]
                out.struts[d][f, e] = (data.xpos[b] + data.xmat[b].reshape(3, 3) @ (model.site_pos[s] + off)
                                       + lift(s, strut=True))
    return out


def _site_offsets(scene: Scene, bending: Bending | None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each car-body site's drawn offset per frame (m): at the site, and at its damper strut's
    point DAMPER_DRAW_OFFSET ahead; empty without bending."""
    if bending is None or not scene.car_sites:
        return {}
    sites = list(scene.car_sites)
    x = np.array([scene.car_sites[s] for s in sites])
    at, ahead = bending.at(x), bending.at(x + DAMPER_DRAW_OFFSET)
    return {s: (at[:, i], ahead[:, i]) for i, s in enumerate(sites)}


def bending_factor(results: Sequence[Result], params: Params, exaggeration: float, fps: float) -> float | None:
    """The factor on a flexible car body's bending in the 3D scene (None for a rigid one): the
    rigid motion's ``exaggeration`` or more, so that the largest bending of the runs' 3D frames
    (at ``fps``) over the drawn car body is drawn :data:`BENDING_DRAWN` × its height at most
    (:func:`railmr_mj.apps.recording_bending.bending_exaggeration`)."""
    if not is_flexible(params) or not any(np.shape(r.q)[1] > 9 for r in results):
        return None
    model, layout = load_model(params)
    _, hinge_x = _car_body_points(model, layout)
    bm = beam_of(params, hinge_x)
    half = 0.5 * params.geometry.car_length
    peaks = [peak_bending(r, bm, frame_indices(len(r.t), r.dt, fps), half) for r in results if np.shape(r.q)[1] > 9]
    return bending_exaggeration(peaks, exaggeration, BENDING_DRAWN * params.geometry.car_height)
