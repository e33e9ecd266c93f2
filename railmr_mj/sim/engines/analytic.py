"""Analytic engine: steps the state-space plant of ``model/analytic.py`` with the damper device.

The linear plant is advanced exactly over each step for a held damper force (zero-order hold)
and a track input that varies linearly inside the step (first-order hold), by one matrix
exponential computed once per run. The step loop is compiled with numba; the controller, a
Python object, is called between compiled segments at its own rate, or, for a compiled law
(``ControlPort.compiled_loop``), the compiled control step (``railmr_mj/sim/control_step.py``)
runs inside the compiled loop.
"""

from __future__ import annotations

import time
from typing import NamedTuple, Sequence

import numpy as np
import scipy.linalg
from numba import njit

from controllers.law import input_error
from railmr_mj.model.analytic import (
    COORDINATES,
    StateSpace,
    assemble_rolling,
    build_matrices,
    contact_matrices,
    floor_matrix,
    passenger_matrix,
    sensor_matrix,
    state_space,
    static_equilibrium,
)
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.model.track_lateral import lateral_wheelset_inputs
from railmr_mj.model.vehicle import Y_AXIS, Z_AXIS, Attachment, Dof, Vehicle
from railmr_mj.model.vehicle_full import FullVehicleParams, full_vehicle
from railmr_mj.model.vehicle_kinematics import attachment_rows, dof_index, rotation_row
from railmr_mj.model.wheel_rail import wheelset_creep_matrices
from railmr_mj.sim.control_port import ControlPort, progress_bar
from railmr_mj.sim.control_step import control_step
from railmr_mj.sim.devices import KERNEL_NONE, KERNEL_PYTHON, kernel_advance, kernel_force
from railmr_mj.sim.engine_registry import register_engine
from railmr_mj.sim.engines.analytic_lateral import lateral_plant, lateral_setup, run_devices
from railmr_mj.sim.scenario import MODELS, POSITION_LIMIT, RATE_LIMIT, Result, Scenario, SimulationDiverged
from railmr_mj.vocabulary import PASSENGER_POINTS

__all__ = ["IDLE_EVERY", "run", "discretize_foh", "make_result", "segment", "advance_steps", "step_buffers",
           "control_loop",
           "Outputs", "outputs", "FullPlant", "full_plant", "lateral_input_columns",
           "full_diverged_detail"]

# Engine steps per compiled call of a run without a controller (and so where its progress
# updates): chunked runs and batches step in the same segments, bit for bit.
IDLE_EVERY = 2000


def discretize_foh(A: np.ndarray, Bu: np.ndarray, Bw: np.ndarray, dt: float):
    """Exact discretization of ẋ = A x + Bu u + Bw w over dt (s), u held, w linear in the step.

    Returns Φ, Γu, Γw0, Γw1 with x⁺ = Φx + Γu·u + Γw0·w_k + Γw1·(w_{k+1} − w_k).
    """
    n, mu, mw = A.shape[0], Bu.shape[1], Bw.shape[1]
    m = mu + mw
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = A
    big[:n, n:n + mu] = Bu
    big[:n, n + mu:n + m] = Bw
    big[n:n + m, n + m:] = np.eye(m) / dt  # the input ramp's slope
    E = scipy.linalg.expm(big * dt)
    Phi = np.ascontiguousarray(E[:n, :n])
    G0 = E[:n, n:n + m]
    G1 = E[:n, n + m:]
    return Phi, G0[:, :mu].copy(), G0[:, mu:].copy(), G1[:, mu:].copy()


@njit(cache=True)
def step_buffers(X, W, S):
    """Work arrays of ``advance_steps`` for states X (T+1, 2n), rails W and damper Jacobian S
    (m, n): Φx, Γu·u, Γw0·w, Γw1·Δw; Δw; q and q̇ at both ends; δ and δ̇ at both ends."""
    n = S.shape[1]
    return (np.empty((4, X.shape[1])), np.empty(W.shape[1]), np.empty((4, n)), np.empty((4, S.shape[0])))


@njit(cache=True)
def advance_steps(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest,
                  qlim, vlim, buf):
    """Advance steps k0 → k1 in place with the work arrays ``buf`` (``step_buffers``); return the
    first bad step index, or −1.

    x⁺ = ((Φx + Γu·u) + Γw0·w) + Γw1·Δw, each product one BLAS call into its own work row: the
    operations and their order of ``Phi @ x + Gu @ u + ...``, without a temporary array per term.
    """
    parts, dw, qs, defl = buf
    for k in range(k0, k1):
        x = X[k]
        xn = X[k + 1]
        np.dot(Phi, x, parts[0])
        np.dot(Gu, U[k], parts[1])
        np.dot(Gw0, W[k], parts[2])
        for i in range(dw.shape[0]):
            dw[i] = W[k + 1, i] - W[k, i]
        np.dot(Gw1, dw, parts[3])
        ok = True
        for i in range(xn.shape[0]):
            xn[i] = parts[0, i] + parts[1, i] + parts[2, i] + parts[3, i]
            ok = ok and abs(xn[i]) < (qlim if i < qs.shape[1] else vlim)  # also catches NaN
        if not ok:
            return k + 1
        if kind != KERNEL_NONE and kind != KERNEL_PYTHON:
            n = qs.shape[1]
            for i in range(n):
                qs[0, i], qs[1, i], qs[2, i], qs[3, i] = x[i], x[n + i], xn[i], xn[n + i]
            for r in range(4):
                np.dot(S, qs[r], defl[r])
            kernel_advance(kind, st, pk, defl[0], defl[1], defl[2], defl[3], cmd, dt, nsub)
            kernel_force(kind, st, pk, defl[2], defl[3], cmd, f_rest, U[k + 1], Uf[k + 1])
    return -1


@njit(cache=True)
def segment(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest,
            qlim, vlim):
    """Advance steps k0 → k1 in place; return the first bad step index, or −1."""
    return advance_steps(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub,
                         f_rest, qlim, vlim, step_buffers(X, W, S))


@njit(cache=True, nogil=True)
def controlled_segment(k0, k1, X, U, Uf, W, disc, S, dev, limits, out, ctl):  # pragma: no cover
    """Steps k0 → k1 (k0 a control step) with the compiled control step ``ctl``
    (``railmr_mj.sim.control_step.CompiledControl``) every ``ctl.every`` steps. Without the GIL:
    the batch (``analytic_batch``) runs one call per run on several threads.

    ``disc`` = (Φ, Γu, Γw0, Γw1); ``dev`` = (kernel, state, params, dt, sub-steps, rest force);
    ``limits`` = (q, q̇); ``out`` = (Co, D, H, Sx): y = Co x + D u + H w, and the controller's
    state Sx·x (18,) when Sx has rows (a bending car body: its centre section's), else x itself.
    Returns (first bad step or −1, first step whose control input was not finite or −1); the
    command the device holds is ``ctl.law.v``.
    """
    Phi, Gu, Gw0, Gw1 = disc
    kind, st, pk, dt, nsub, f_rest = dev
    Co, D, H, Sx = out
    every, v = ctl.every, ctl.law.v
    buf = step_buffers(X, W, S)
    for a in range(k0, k1, every):
        b = min(a + every, k1)
        y = Co @ X[a] + D @ U[a] + H @ W[a]
        x = X[a] if Sx.shape[0] == 0 else Sx @ X[a]
        if not control_step(ctl, a, y, U[a], x):
            return -1, a
        bad = advance_steps(a, b, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, v, dt, nsub,
                            f_rest, limits[0], limits[1], buf)
        if bad >= 0:
            return bad, -1
    return -1, -1


class Outputs(NamedTuple):
    """What a run's controller and Result read from the state x = [q; q̇] (n coordinates):
    y = Co x + D u + H w the nine accelerations the centre sensors measure (q̈ itself for the
    rigid vehicle), Sx (18 × 2n) the state the controller sees (the centre sections' [q; q̇];
    no rows for the rigid vehicle: x itself), Cs (9 × n) the sensors' rows on q (None: the
    identity, never multiplied), P and F the passenger and floor rows (F None: rigid)."""

    Co: np.ndarray
    D: np.ndarray
    H: np.ndarray
    Sx: np.ndarray
    Cs: np.ndarray | None
    P: np.ndarray
    F: np.ndarray | None


def outputs(sc: Scenario, ss) -> Outputs:
    """The run's :class:`Outputs` (docs/model.md §9: a bending car body's sensors measure its
    bending; the rigid vehicle's matrices are the state space's own, so its numbers stay)."""
    Cs = sensor_matrix(sc.params)
    P, F = passenger_matrix(sc.params), floor_matrix(sc.params)
    if Cs is None:
        return Outputs(ss.Co, ss.D, ss.H, np.zeros((0, ss.A.shape[0])), None, P, F)
    Sx = np.kron(np.eye(2), Cs)
    return Outputs(np.ascontiguousarray(Cs @ ss.Co), np.ascontiguousarray(Cs @ ss.D),
                   np.ascontiguousarray(Cs @ ss.H), np.ascontiguousarray(Sx), Cs, P, F)


@register_engine("analytic", "exact FOH state-space stepping of docs/model.md §1.6 (compiled)",
                 models=MODELS)
def run(sc: Scenario, progress: bool = False) -> Result:
    """Simulate ``sc`` on the analytic engine; see :class:`railmr_mj.sim.scenario.Result`.

    The state has 2n entries, n = 9 for the rigid vehicle and 9 + modes with a bending car body
    (docs/model.md §9)."""
    if sc.model == "full":
        return _run_full(sc, progress)
    start = time.perf_counter()
    p = sc.params
    mat = build_matrices(p, sc.config, sc.wheelset_input)
    ss = state_space(mat)
    out = outputs(sc, ss)
    S = np.ascontiguousarray(mat.damper_jacobian)
    n = S.shape[1]
    T, dt = sc.n_steps, sc.dt
    t = np.arange(T + 1) * dt
    w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
    W = np.ascontiguousarray(np.hstack([w1, w1d]))
    Phi, Gu, Gw0, Gw1 = discretize_foh(ss.A, ss.B, ss.G, dt)

    X = np.zeros((T + 1, 2 * n))
    # Start in static equilibrium under the initial rail heights (no start-up jolt).
    X[0, :n] = static_equilibrium(mat, w1[0])
    U = np.zeros((T + 1, 4))
    Uf = np.zeros((T + 1, 4))
    dev = sc.make_device()
    dev.start(S @ X[0, :n], S @ X[0, n:])
    port = ControlPort(sc, dev, idle_every=IDLE_EVERY)
    kernel_force(dev.kernel, dev.state, dev.params, S @ X[0, :n], S @ X[0, n:], port.command,
                 dev.f_rest, U[0], Uf[0])
    ctl = port.compiled_loop()
    if ctl is None:
        control_loop(sc, out, S, t, X, U, Uf, W, (Phi, Gu, Gw0, Gw1), dev, port, progress)
    else:
        _loop_compiled_control(sc, out, S, t, X, U, Uf, W, (Phi, Gu, Gw0, Gw1), dev, ctl, progress)
    port.finish()

    return make_result(sc, ss, S, t, X, U, Uf, W, w1, dev, port.voltage_command, port.force_desired,
                       time.perf_counter() - start, out)


def make_result(sc: Scenario, ss, S, t, X, U, Uf, W, w1, dev, voltage_command, force_desired,
                wall: float, out: Outputs | None = None) -> Result:
    """The Result of a finished run: outputs from the stepped states (shared with the batch).

    With a bending car body (``out.Cs``) q and q̇ hold the centre sections' nine coordinates
    (what MuJoCo's middle segment holds) then η; q̈ the nine centre sensors' accelerations.
    Then X is overwritten (the caller's run is done with it)."""
    out = outputs(sc, ss) if out is None else out
    n = S.shape[1]
    q, qd = X[:, :n], X[:, n:]
    viscous = dev.reported_force(qd @ S.T)
    floor = None
    if out.Cs is None:
        q_out, qd_out = q, qd
        qdd_out = X @ ss.Co.T + U @ ss.D.T + W @ ss.H.T
        passenger = qdd_out @ out.P.T
    else:
        # Centre sensors, passenger points and floor in one product per input (the rigid
        # run's count): rows [Cs; P; F] of q̈ = Co x + D u + H w, composed once per run.
        rows = np.vstack([out.Cs, out.P, out.F])
        y = X @ (rows @ ss.Co).T + U @ (rows @ ss.D).T + W @ (rows @ ss.H).T
        qdd_out, passenger, floor = y[:, :9], y[:, 9:13], y[:, 13:]
    deflection, deflection_rate = q @ S.T, qd @ S.T
    if out.Cs is not None:
        # q, q̇ to the centre sections' coordinates in place (X is the run's own, done with):
        # Cs = [I | bend], so only the nine gain the centre's share of η.
        bend = out.Cs[:, 9:].T
        q[:, :9] += q[:, 9:] @ bend
        qd[:, :9] += qd[:, 9:] @ bend
        q_out, qd_out = q, qd
    return Result(
        t=t, q=q_out, qd=qd_out, qdd=qdd_out, passenger=passenger,
        deflection=deflection, deflection_rate=deflection_rate,
        force=U if viscous is None else viscous, force_desired=force_desired,
        voltage_command=voltage_command, voltage=Uf, rails=w1,
        engine="analytic", mode=sc.mode, dt=sc.dt, wall_time=wall,
        meta={"n_steps": sc.n_steps, "damper_substeps": dev.nsub, "wheelset_input": sc.wheelset_input,
              "profile": sc.profile.description, "device": dev.name,
              "mode_name": sc.name or sc.mode},
        floor=floor,
    )


_CHUNK = 2000  # engine steps per compiled call of a run with a compiled law (progress updates)


def _loop_compiled_control(sc, out: Outputs, S, t, X, U, Uf, W, disc, dev, ctl, progress) -> None:
    """The run with the compiled control step inside the compiled loop (``controlled_segment``)."""
    T, every = sc.n_steps, ctl.every
    chunk = max(every, _CHUNK // every * every)
    args = (disc, S, (dev.kernel, dev.state, dev.params, sc.dt, dev.nsub, dev.f_rest),
            (POSITION_LIMIT, RATE_LIMIT), (out.Co, out.D, out.H, out.Sx), ctl)
    bar = progress_bar(sc, "analytic", progress)
    for k0 in range(0, T, chunk):
        k1 = min(k0 + chunk, T)
        bad, nonfinite = controlled_segment(k0, k1, X, U, Uf, W, *args)
        bar.update((k1 - k0) * sc.dt)
        if nonfinite >= 0:
            bar.close()
            raise input_error(float(t[nonfinite]))
        if bad >= 0:
            bar.close()
            raise SimulationDiverged(float(t[bad]), X[bad].copy(), "check the track level and parameters")
    bar.close()


def control_loop(sc, out: Outputs, S, t, X, U, Uf, W, disc, dev, port, progress) -> None:
    """Control steps between compiled segments (one engine step each for a Python device).

    Steps rows 0 → ``sc.n_steps`` of X, U, Uf, W (``t`` their times); a chunked run
    (``sim/chunked_run.py``) calls it on each chunk's rows with the state carried over."""
    Phi, Gu, Gw0, Gw1 = disc
    T, dt = sc.n_steps, sc.dt
    python_device = dev.kernel == KERNEL_PYTHON
    every = 1 if python_device else port.every
    n = S.shape[1]
    bar = progress_bar(sc, "analytic", progress)
    for k0 in range(0, T, every):
        k1 = min(k0 + every, T)
        bar.update((k1 - k0) * dt)
        if port.due(k0):
            x = X[k0] if out.Cs is None else out.Sx @ X[k0]
            port.update(k0, float(t[k0]), out.Co @ X[k0] + out.D @ U[k0] + out.H @ W[k0], U[k0], x)
        bad = segment(k0, k1, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, dev.kernel, dev.state,
                       dev.params, port.command, dt, dev.nsub, dev.f_rest, POSITION_LIMIT, RATE_LIMIT)
        if bad >= 0:
            bar.close()
            # The plant update is exact: a smaller dt will not help; the input or the
            # parameters drive the vehicle beyond any physical motion.
            raise SimulationDiverged(float(t[bad]), X[bad].copy(), "check the track level and parameters")
        if python_device:
            x0, x1 = X[k0], X[k1]
            # x[n:2n]: q̇ (the full vehicle's state also holds its yaw dampers' states after it)
            U[k1] = dev.advance(S @ x0[:n], S @ x0[n:2 * n], S @ x1[:n], S @ x1[n:2 * n],
                                port.command, dt)
    bar.close()


# --------------------------------------------------------------------------------------------
# The full vehicle (docs/model.md §11.7): the same discretization and step loop, a wider state
# --------------------------------------------------------------------------------------------

class FullPlant(NamedTuple):
    """The full vehicle at one speed as the engine steps it (SI).

    State x = [q (n = 23); q̇ (n); e (m = 4)], e the yaw dampers' series-spring elongations f/k
    (m; a length, so the engine's rate bound of 50 is no false alarm on forces of kN), input
    w = [w1 (8); ẇ1 (8); y_rail (8)] (m, m/s, m: the vertical rails as the 9-DOF model's, then
    the lateral rail positions [y1r y1l … y4r y4l]). ẋ = A x + B u + G w, q̈ = Co x + D u + H w
    (``ss``, :class:`~railmr_mj.model.analytic.StateSpace`).

    ``K`` and ``Fw`` (n × 24) give the static equilibrium K q0 = Fw·[w1(0); 0; y_rail(0)];
    ``S`` (4 × n) the vertical damper deflections; ``order`` the Result's column order of q
    (the nine vertical coordinates of docs/model.md §1.1, then the 14 lateral ones);
    ``outputs`` (9 + 5 + 4) rows on q̈: the nine vertical accelerations, the lateral ones at
    car centre and passenger points (``Result.lateral``), the passenger vertical ones;
    ``contacts`` each wheelset's (T (2 × n), C_e, K_e, index of y_wj).
    """

    vehicle: Vehicle
    ss: StateSpace
    K: np.ndarray
    Fw: np.ndarray
    S: np.ndarray
    order: np.ndarray
    outputs: np.ndarray
    contacts: tuple


def lateral_input_columns(vehicle: Vehicle, speed: float) -> np.ndarray:
    """Fw's columns (n × 8) of the lateral rail positions [y1r y1l … y4r y4l] (m).

    A contact acts on the wheelset's displacement from the track centreline, y_wj − (y_l + y_r)/2
    (rolling radii and gravitational stiffness follow the rails; the creepages are slip velocities
    against rails at rest, so no rail rate enters): the generalised force −Tᵀ·K_e·(T·q − [ȳ, 0])
    puts **+K_c[:, y_wj]/2** on each rail of wheelset j, K_c the contacts' stiffness
    (:func:`~railmr_mj.model.analytic.contact_matrices`), since T·e_(y_wj) = [1, 0]: a rail shift
    to the left pulls the wheelset left as the wheelset moved right by as much would.
    """
    _c, k_c = contact_matrices(vehicle, speed)
    index = dof_index(vehicle)
    cols = np.zeros((k_c.shape[0], 8))
    for j in range(1, 5):
        column = k_c[:, index[f"y_w{j}"]]
        cols[:, 2 * j - 2] = 0.5 * column
        cols[:, 2 * j - 1] = 0.5 * column
    return cols


def _contact_blocks(vehicle: Vehicle, speed: float) -> tuple:
    """Each contact's (T = [J_y; J_ψ] of its wheelset centre, C_e, K_e, index of y_wj): the rows
    of ``analytic.contact_matrices``, for the Result's creep forces."""
    index = dof_index(vehicle)
    out = []
    for j, e in enumerate(vehicle.contacts, start=1):
        centre = Attachment(e.wheelset, (0.0, 0.0, 0.0), e.name)
        T = np.vstack([attachment_rows(vehicle, centre, Y_AXIS)[0],
                       rotation_row(vehicle, e.wheelset, centre.arm, Z_AXIS)])
        c_e, k_e = wheelset_creep_matrices(speed, e.contact)
        out.append((T, c_e, k_e, index[f"y_w{j}"]))
    return tuple(out)


def _point_rows(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """(L (5 × n), Pz (4 × n)): lateral rows at the car-body CG and the passenger points
    (``PASSENGER_POINTS`` order), vertical rows at the passenger points (Equation 23's P)."""
    car = vehicle.body("car_body")
    lateral = [attachment_rows(vehicle, Attachment(car.name, (0.0, 0.0, 0.0), "car_cg"), Y_AXIS)[0]]
    vertical = []
    by_tag = {p.tag: p for p in vehicle.passengers}
    for tag in PASSENGER_POINTS:
        point = by_tag[tag]
        body = vehicle.body(point.body)
        site = next(s for s in body.sites if s.name == point.site)
        end = Attachment(body.name, site.arm, site.name)
        lateral.append(attachment_rows(vehicle, end, Y_AXIS)[0])
        vertical.append(attachment_rows(vehicle, end, Z_AXIS)[0])
    return np.array(lateral), np.array(vertical)


def full_plant(params: FullVehicleParams, config: str, wheelset_input: str) -> FullPlant:
    """The :class:`FullPlant` of ``params`` at its speed ``params.params.vehicle.V`` (m/s)."""
    speed = params.params.vehicle.V
    vehicle = full_vehicle(params, config, wheelset_input)
    rolling = assemble_rolling(vehicle, speed)
    mat = rolling.matrices
    n, m = mat.M.shape[0], len(rolling.maxwell)
    Fw = np.hstack([mat.Fw, lateral_input_columns(vehicle, speed)])
    Minv = np.linalg.inv(mat.M)
    J = np.array([r.J for r in rolling.maxwell]).reshape(m, n)
    Jw = np.array([r.Jw for r in rolling.maxwell]).reshape(m, 8)
    k = np.array([r.k for r in rolling.maxwell])
    c = np.array([r.c for r in rolling.maxwell])
    Co = np.hstack([-Minv @ mat.K, -Minv @ mat.C, -Minv @ (J.T * k)])  # a yaw damper loads −Jᵀ·k·e
    A = np.zeros((2 * n + m, 2 * n + m))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n] = Co
    A[2 * n:, n:2 * n] = J  # ė = J·q̇ − Jw·ẇ1 − (k/c)·e
    A[2 * n:, 2 * n:] = np.diag(-k / c)
    D = Minv @ mat.Fu
    H = Minv @ Fw
    B = np.vstack([np.zeros((n, D.shape[1])), D, np.zeros((m, D.shape[1]))])
    G = np.vstack([np.zeros((n, H.shape[1])), H, np.zeros((m, H.shape[1]))])
    G[2 * n:, 8:16] = -Jw
    index = dof_index(vehicle)
    vertical = [index[name] for name in COORDINATES]
    order = np.array(vertical + [i for i in range(n) if i not in vertical])
    L, Pz = _point_rows(vehicle)
    rows = np.vstack([np.eye(n)[vertical], L, Pz])
    return FullPlant(vehicle, StateSpace(A, B, G, Co, D, H), mat.K, Fw,
                     np.ascontiguousarray(mat.Fu.T), order, rows, _contact_blocks(vehicle, speed))


def full_diverged_detail(dofs: Sequence[Dof], state: np.ndarray, speed: float) -> str:
    """The worst coordinate of a full-vehicle state [q; q̇; …] (q in the order of ``dofs``)
    against its bound, named (one line); shared with the MuJoCo engine's full run."""
    n = len(dofs)
    limits = np.r_[np.full(n, POSITION_LIMIT), np.full(n, RATE_LIMIT)]
    x = state[:2 * n]
    ratio = np.where(np.isfinite(x), np.abs(x) / limits, np.inf)
    worst = int(np.argmax(ratio))
    dof = dofs[worst % n]
    unit = ("m" if dof.kind == "slide" else "rad") + ("/s" if worst >= n else "")
    what = dof.label + (" rate" if worst >= n else "")
    return (f"{what} = {float(x[worst]):.4g} {unit} (limit {limits[worst]:g} {unit} or non-finite): "
            f"the full vehicle is unstable at {speed * 3.6:.4g} km/h (above its critical speed) "
            f"or the track input is too large")


def _run_full(sc: Scenario, progress: bool) -> Result:
    """The full vehicle on the analytic engine: :func:`discretize_foh` and the step loop of the
    vertical model (``control_loop``: the same compiled ``segment``, the same devices) on the
    :class:`FullPlant`'s state; then its Result (docs/model.md §11.7)."""
    start = time.perf_counter()
    p = sc.params
    setup = lateral_setup(sc)  # None: the passive lateral positions (the run as it always was)
    params = FullVehicleParams(p, sc.lateral if setup is None else setup.lateral)
    plant = full_plant(params, sc.config, sc.wheelset_input)
    ss, S = plant.ss, plant.S
    n = S.shape[1]
    T, dt = sc.n_steps, sc.dt
    t = np.arange(T + 1) * dt
    w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
    y_rail = lateral_wheelset_inputs(sc.lateral_profile, t, p.vehicle).stacked()[0]
    W = np.ascontiguousarray(np.hstack([w1, w1d, y_rail]))

    X = np.zeros((T + 1, ss.A.shape[0]))
    # Static equilibrium under the initial rails (a yaw damper carries no static force).
    X[0, :n] = np.linalg.solve(plant.K, plant.Fw[:, :8] @ w1[0] + plant.Fw[:, 16:] @ y_rail[0])
    U = np.zeros((T + 1, 4))
    Uf = np.zeros((T + 1, 4))
    dev = sc.make_device()
    dev.start(S @ X[0, :n], S @ X[0, n:2 * n])
    port = ControlPort(sc, dev, idle_every=IDLE_EVERY)
    kernel_force(dev.kernel, dev.state, dev.params, S @ X[0, :n], S @ X[0, n:2 * n], port.command,
                 dev.f_rest, U[0], Uf[0])
    # The controller sees what it sees on the 9-DOF vehicle: the nine centre accelerations, and
    # as its state the nine vertical coordinates and rates (Sx selects them from x).
    rows9 = plant.outputs[:9]
    select = np.zeros((2 * 9, X.shape[1]))
    select[:9, :n] = rows9
    select[9:, n:2 * n] = rows9
    out = Outputs(np.ascontiguousarray(rows9 @ ss.Co), np.ascontiguousarray(rows9 @ ss.D),
                  np.ascontiguousarray(rows9 @ ss.H), select, rows9, np.zeros((4, n)), None)
    trace, inputs = None, None
    try:
        if setup is not None:  # devices in the lateral positions (analytic_lateral.py)
            minv = np.linalg.inv(assemble_rolling(plant.vehicle, p.vehicle.V).matrices.M)
            lp = lateral_plant(params, plant.vehicle, ss, minv)
            disc = discretize_foh(ss.A, lp.B, ss.G, dt)
            trace = run_devices(sc, setup, lp, ss, disc, plant.outputs[9:14], (S, dev, port, out),
                                t, X, U, Uf, W)
            inputs = (np.hstack([U, trace.force]), lp.D)
        else:
            disc = discretize_foh(ss.A, ss.B, ss.G, dt)  # (lateral devices: their own, above)
            ctl = port.compiled_loop()
            if ctl is None:
                control_loop(sc, out, S, t, X, U, Uf, W, disc, dev, port, progress)
            else:
                _loop_compiled_control(sc, out, S, t, X, U, Uf, W, disc, dev, ctl, progress)
    except SimulationDiverged as exc:
        detail = full_diverged_detail(plant.vehicle.free_dofs, exc.state, p.vehicle.V)
        raise SimulationDiverged(exc.t, exc.state, "check the speed, the track level and the "
                                 "parameters", detail=detail) from None
    port.finish()
    res = _full_result(sc, plant, t, X, U, Uf, W, w1, y_rail, dev, port,
                       time.perf_counter() - start, inputs)
    if trace is not None:
        res.meta["lateral_devices"] = f"{setup.lateral.devices.devices}: {trace.device}, {trace.law}"
        res.meta["lateral_device_trace"] = trace
    return res


def _full_result(sc: Scenario, plant: FullPlant, t, X, U, Uf, W, w1, y_rail, dev, port,
                 wall: float, inputs: tuple | None = None) -> Result:
    """The Result of a finished full-vehicle run (fields of :class:`Result`); ``inputs`` =
    (every input u (T+1, 4 + m), its D) of a run with lateral devices (their forces reach q̈)."""
    ss, S = plant.ss, plant.S
    n = S.shape[1]
    q, qd = X[:, :n], X[:, n:2 * n]
    rows = plant.outputs
    u_all, d_all = (U, ss.D) if inputs is None else inputs
    y = X @ (rows @ ss.Co).T + u_all @ (rows @ d_all).T + W @ (rows @ ss.H).T
    qdd, lateral, passenger = y[:, :9], y[:, 9:14], y[:, 14:18]
    centre = 0.5 * (y_rail[:, 0::2] + y_rail[:, 1::2])  # (T, 4) track centreline under each wheelset
    creep = np.empty((len(t), 4))
    for j, (Tj, c_e, k_e, _iy) in enumerate(plant.contacts):
        rel = q @ Tj.T
        rel[:, 0] -= centre[:, j]
        creep[:, j] = -(qd @ Tj.T @ c_e[0] + rel @ k_e[0])
    wheelset_y = np.column_stack([q[:, iy] for (_T, _c, _k, iy) in plant.contacts]) - centre
    viscous = dev.reported_force(qd @ S.T)
    return Result(
        t=t, q=q[:, plant.order].copy(), qd=qd[:, plant.order].copy(), qdd=qdd,
        passenger=passenger, deflection=q @ S.T, deflection_rate=qd @ S.T,
        force=U if viscous is None else viscous, force_desired=port.force_desired,
        voltage_command=port.voltage_command, voltage=Uf, rails=w1,
        engine="analytic", mode=sc.mode, dt=sc.dt, wall_time=wall,
        meta={"n_steps": sc.n_steps, "damper_substeps": dev.nsub, "wheelset_input": sc.wheelset_input,
              "profile": sc.profile.description, "device": dev.name,
              "mode_name": sc.name or sc.mode, "model": "full",
              "lateral_profile": (None if sc.lateral_profile is None
                                  else sc.lateral_profile.description)},
        lateral=lateral, wheelset_lateral=wheelset_y, creep_force=creep, lateral_rails=y_rail)
