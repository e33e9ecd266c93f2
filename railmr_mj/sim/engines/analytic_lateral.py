"""The full vehicle's run with devices in its lateral positions (docs/lateral.md, "Semiactive
lateral suspension"): MR dampers or ideal devices in the four secondary lateral positions and,
with ``mr+yaw``, the four yaw-damper positions, driven by a lateral law beside the vertical one.

The plant is the full vehicle's (``analytic.full_plant``) with csy = 0 where the devices sit and
one input column per device: the device force U_i (N) loads q with J_iᵀU_i, δ_i = J_i·q its
elongation (``vehicle_full.lateral_device_lines``), so q̈ gains M⁻¹JᵀU. It is stepped by the same
exact discretization (a held force, the track linear in the step) as every analytic run: each
step advances the plant, then the vertical device and each group of four lateral devices in
their compiled kernels (``devices.kernel_advance``, ``kernel_force``), so a force takes effect
from the next step, as everywhere. The vertical law runs through the run's
:class:`~railmr_mj.sim.control_port.ControlPort` as on the vertical model; the lateral law
(``controllers/lateral_laws.py``, its one compiled step in ``controllers/lateral_kernel.py``)
every ``LATERAL_CONTROL_DT`` inside the compiled loop (:func:`law_segment`, which runs the steps
between its control steps in :func:`lateral_segment`). Without a vertical law a run is one
compiled call; with one, a call per vertical control step (the port is Python). A 10 s run at
dt = 5e-4 s, with a fixed voltage or a lateral law, costs about 0.1 s of stepping
(docs/performance.md, "Full vehicle").
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, NamedTuple

import numpy as np
from numba import njit

from controllers.lateral_kernel import FIXED_VOLTAGE, lateral_step, measures
from controllers.lateral_laws import (
    FIXED,
    LATERAL_LAWS,
    LateralClippedOptimal,
    LateralFixedLaw,
    LateralIdealLaw,
    LateralKinematics,
    LateralLaw,
    LateralLawEntry,
    LateralVelocityLaw,
    estimator,
    lqr_gain,
)
from railmr_mj.model.analytic import StateSpace
from railmr_mj.model.params import Params, load_params
from railmr_mj.model.vehicle import Vehicle
from railmr_mj.model.vehicle_full import FullVehicleParams, LateralParams, lateral_device_lines
from railmr_mj.model.vehicle_kinematics import dof_index, line_rows
from railmr_mj.model.vehicle_paper import CAR_BODY, TRUCK_BODY
from railmr_mj.sim.control_step import as_named, classes, plain
from railmr_mj.sim.devices import (
    KERNEL_NONE,
    KERNEL_PYTHON,
    Device,
    kernel_advance,
    kernel_force,
    make_device,
    saturate_voltage,
)
from railmr_mj.sim.scenario import POSITION_LIMIT, RATE_LIMIT, Scenario, SimulationDiverged

__all__ = ["LATERAL_CONTROL_DT", "LateralSetup", "LateralPlant", "LateralTrace", "lateral_setup",
           "lateral_plant", "run_devices", "lateral_segment", "law_segment"]

LATERAL_CONTROL_DT = 1e-3  # s, the lateral laws' control step (as the vertical laws')
GROUP = 4  # devices per compiled kernel call (the kernels' width)


class LateralSetup(NamedTuple):
    """What a full run puts in its lateral positions.

    Attributes
    ----------
    lateral : LateralParams
        The run's lateral parameters with the devices in effect (a lateral mode on the
        ``passive`` table puts MR dampers there).
    entry : LateralLawEntry
        The lateral law (a fixed voltage is one too: ``lateral-passive-off``/``-on``).
    device : str
        The device registry name in the lateral positions.
    damper : Params
        The lateral damper set's parameters (``mr_damper``, ``damper_model``, Vmax).
    """

    lateral: LateralParams
    entry: LateralLawEntry
    device: str
    damper: Params


def lateral_setup(sc: Scenario) -> LateralSetup | None:
    """The lateral devices and law of a full run; None for today's passive full vehicle (no
    devices, no lateral law: its run stays bit for bit what it was).

    The law: ``sc.name`` if it is a lateral mode; else the ``[lateral_devices]`` table's
    ``law``; else a fixed voltage, Vmax with the vertical mode ``passive-on`` and 0 V otherwise.
    ValueError (one line) for an unknown law in the table."""
    table = sc.lateral.devices
    if sc.name in LATERAL_LAWS:
        entry = LATERAL_LAWS[sc.name]
    elif table.law:
        name = f"lateral-{table.law}" if table.law in FIXED else table.law
        if name not in LATERAL_LAWS:
            valid = ", ".join(list(FIXED) + list(LATERAL_LAWS))
            raise ValueError(f"[lateral_devices] law must be one of {valid}, got {table.law!r}")
        entry = LATERAL_LAWS[name]
    else:
        if not table.active:
            return None
        entry = LATERAL_LAWS["lateral-passive-on" if sc.mode == "passive-on" else "lateral-passive-off"]
    devices = table if table.active else dataclasses.replace(table, devices="mr")
    lateral = dataclasses.replace(sc.lateral, devices=devices)
    return LateralSetup(lateral, entry, entry.device, load_params(damper=devices.damper))


class LateralPlant(NamedTuple):
    """The device columns of a full plant.

    Attributes
    ----------
    names : tuple[str, ...]
        The devices (``lateral_device_lr``, …, ``yaw_device_tl``).
    J : np.ndarray
        (m, n): δ = J·q (m).
    B, D : np.ndarray
        The plant's input matrices with the m device columns after the vertical four.
    measured : np.ndarray
        (s, n) rows of the coordinates the realizable laws measure: the car body's and the
        bogies' (m/s², rad/s² of q̈).
    kin : LateralKinematics
    """

    names: tuple[str, ...]
    J: np.ndarray
    B: np.ndarray
    D: np.ndarray
    measured: np.ndarray
    kin: LateralKinematics


def lateral_plant(params: FullVehicleParams, vehicle: Vehicle, ss: StateSpace,
                  minv: np.ndarray) -> LateralPlant:
    """:class:`LateralPlant` of the full vehicle ``vehicle`` (built from ``params``) with state
    space ``ss`` and inverse mass matrix ``minv`` (the plant's own M⁻¹)."""
    lines = lateral_device_lines(params)
    J = np.array([line_rows(vehicle, line)[0] for _name, line in lines])
    n = minv.shape[0]
    extra = minv @ J.T  # q̈ per unit device force
    D = np.hstack([ss.D, extra])
    B = np.vstack([np.hstack([ss.B[:n], np.zeros((n, len(lines)))]), np.hstack([ss.B[n:2 * n], extra]),
                   np.hstack([ss.B[2 * n:], np.zeros((ss.B.shape[0] - 2 * n, len(lines)))])])
    index = dof_index(vehicle)
    car = [index[d.name] for d in vehicle.body(CAR_BODY).dofs]
    bogies = [index[d.name] for t in (1, 2) for d in vehicle.body(TRUCK_BODY[t]).dofs]
    picked = car + bogies
    measured = np.eye(n)[picked]
    jm = J[:, picked]
    car_part = jm.copy()
    car_part[:, len(car):] = 0.0
    bogie_part = jm - car_part
    g = J[:, [index["y_c"], index["psi_c"]]].T  # (2, m): car-body force and moment per device force
    kin = LateralKinematics(car_part, bogie_part, np.linalg.pinv(g), picked.index(index["y_c"]),
                            picked.index(index["psi_c"]))
    return LateralPlant(tuple(name for name, _line in lines), J, B, D, measured, kin)


class LateralTrace(NamedTuple):
    """A run's lateral devices, per sample (T+1 rows, one column per device).

    force : U (N, the force on the coordinates' side: power U·δ̇); rate : δ̇ (m/s);
    deflection : δ (m); command : the device's command (V for an MR damper, N for an ideal one);
    law : the lateral mode's name; device : the device registry name."""

    names: tuple[str, ...]
    force: np.ndarray
    rate: np.ndarray
    deflection: np.ndarray
    command: np.ndarray
    law: str
    device: str


def _law(setup: LateralSetup, lp: LateralPlant, ss: StateSpace, lateral_rows: np.ndarray,
         vmax: float) -> LateralLaw:
    """The lateral law object (a fixed voltage is one too)."""
    e = setup.entry
    m = len(lp.names)
    if e.kind == "fixed":
        return LateralFixedLaw(vmax * FIXED[e.fixed], m)
    if e.kind in ("ideal", "lqg"):
        b_dev = lp.B[:, -m:]
        cz = lateral_rows @ ss.Co
        dz = lateral_rows @ lp.D[:, -m:]
        gain = lqr_gain(ss.A, b_dev, cz, dz, setup.lateral.devices.force_weight)
        if e.kind == "ideal":
            return LateralIdealLaw(gain)
        t = setup.lateral.devices
        est = estimator(ss.A, lp.B, ss.G, lp.measured @ ss.Co, lp.measured @ lp.D,
                        t.process_noise, t.sensor_noise, LATERAL_CONTROL_DT)
        return LateralClippedOptimal(gain, est, vmax)
    d = setup.damper.mr_damper
    return LateralVelocityLaw(e, lp.kin, setup.lateral.devices, vmax, d.c1a, d.c1b, LATERAL_CONTROL_DT)


@njit(cache=True)
def lateral_segment(k0, k1, X, U, Uf, W, big, z, limits, J, S, vkind, vst, vpk, vcmd, vnsub,
                    vf_rest, lkind, lst, lpk, lnsub, lf_rest, cmd, vmax, force, volt, delta, rate,
                    dt):  # pragma: no cover
    """Steps k0 → k1 of :func:`run_devices` in place with the commands held; return the first
    bad step index (its state in X), or −1.

    Per step: x⁺ = [Φ Γu Γw0 Γw1]·[x; u; w_k; w_(k+1) − w_k] (one product, as before), the
    lateral devices' δ, δ̇ = J·q, J·q̇; the vertical device (kernel ``vkind``, state, params,
    command, sub-steps, rest force; ``KERNEL_NONE``: none here) and each group of ``GROUP``
    lateral devices (kernel, state ``lst[g]``, params ``lpk[g]``, sub-steps, rest force; the
    command ``cmd`` clipped to 0…``vmax`` V first when ``vmax`` ≥ 0, as the device's
    ``saturate``) advanced over the step, their forces at its end into U, Uf and force, volt.
    Plain arrays only: a tuple argument costs numba's dispatcher more than the steps."""
    n = S.shape[1]
    nx, nu, m, nw = X.shape[1], U.shape[1], force.shape[1], W.shape[1]
    held = cmd.copy()
    if vmax >= 0.0:
        saturate_voltage(held, vmax)
    xn = np.empty(nx)
    dv = np.empty((4, S.shape[0]))
    dl = np.empty((4, GROUP))
    for k in range(k0, k1):
        x = X[k]
        z[:nx] = x
        z[nx:nx + nu] = U[k]
        z[nx + nu:nx + nu + m] = force[k]
        base = nx + nu + m
        for i in range(nw):
            z[base + i] = W[k, i]
            z[base + nw + i] = W[k + 1, i] - W[k, i]
        np.dot(big, z, xn)
        X[k + 1] = xn
        for i in range(nx):
            if not abs(xn[i]) < limits[i]:  # also catches NaN
                return k + 1
        np.dot(J, X[k + 1, :n], delta[k + 1])
        np.dot(J, X[k + 1, n:2 * n], rate[k + 1])
        if vkind != KERNEL_NONE:
            np.dot(S, X[k, :n], dv[0])
            np.dot(S, X[k, n:2 * n], dv[1])
            np.dot(S, X[k + 1, :n], dv[2])
            np.dot(S, X[k + 1, n:2 * n], dv[3])
            kernel_advance(vkind, vst, vpk, dv[0], dv[1], dv[2], dv[3], vcmd, dt, vnsub)
            kernel_force(vkind, vst, vpk, dv[2], dv[3], vcmd, vf_rest, U[k + 1], Uf[k + 1])
        for g in range(lkind.shape[0]):
            a = GROUP * g
            for i in range(GROUP):
                dl[0, i], dl[1, i] = delta[k, a + i], rate[k, a + i]
                dl[2, i], dl[3, i] = delta[k + 1, a + i], rate[k + 1, a + i]
            c = held[a:a + GROUP]
            kernel_advance(lkind[g], lst[g], lpk[g], dl[0], dl[1], dl[2], dl[3], c, dt, lnsub[g])
            kernel_force(lkind[g], lst[g], lpk[g], dl[2], dl[3], c, lf_rest[g],
                         force[k + 1, a:a + GROUP], volt[k + 1, a:a + GROUP])
    return -1


@njit(cache=True)
def law_segment(k0, k1, spec, st, every, meas, u_all, y, command, X, U, Uf, W, big, z, limits,
                J, S, vkind, vst, vpk, vcmd, vnsub, vf_rest, lkind, lst, lpk, lnsub, lf_rest, clip,
                force, volt, delta, rate, dt):  # pragma: no cover
    """Steps k0 → k1 of :func:`run_devices` in place with the lateral law ``spec`` (state ``st``,
    ``controllers/lateral_kernel.py``) stepped at every step k with k % ``every`` = 0; return the
    first bad step index (its state in X), or −1.

    At a control step: the plant's inputs u = [U_k; f_k] into ``u_all``, the measured
    accelerations y = Cm·x + Dm·u + Hm·w_k into ``y`` when the law reads them (``meas`` = (Cm,
    Dm, Hm)), :func:`~controllers.lateral_kernel.lateral_step` on them, the true state x_k and
    the devices' forces f_k. Its command ``st.cmd`` is recorded in ``command`` for each step
    and held by :func:`lateral_segment` (the rest of the arguments) up to the next."""
    nv = U.shape[1]
    cm, dm, hm = meas
    k = k0
    while k < k1:
        if k % every == 0 and spec.kind != FIXED_VOLTAGE:
            u_all[:nv] = U[k]
            u_all[nv:] = force[k]
            if measures(spec):
                y[:] = cm @ X[k] + dm @ u_all + hm @ W[k]
            lateral_step(spec, st, y, u_all, force[k], X[k])
        b = min((k // every + 1) * every, k1)
        for j in range(k, b):
            command[j] = st.cmd
        bad = lateral_segment(k, b, X, U, Uf, W, big, z, limits, J, S, vkind, vst, vpk, vcmd,
                              vnsub, vf_rest, lkind, lst, lpk, lnsub, lf_rest, st.cmd, clip,
                              force, volt, delta, rate, dt)
        if bad >= 0:
            return bad
        k = b
    return -1


@functools.cache
def _law_segment_entry(shape) -> Callable:
    """:func:`law_segment` with the law's (spec, state) as the plain tree of the classes
    ``shape`` (``control_step.plain``: numba types a plain tuple in C, a NamedTuple argument
    slowly, and a run with a vertical law calls this every control step). One shape for every
    lateral law (``controllers/lateral_kernel.py``), so one compilation, cached."""
    @njit(cache=True)
    def entry(law, k0, k1, every, meas, u_all, y, command, X, U, Uf, W, big, z, limits, J, S,
              vkind, vst, vpk, vcmd, vnsub, vf_rest, lkind, lst, lpk, lnsub, lf_rest, clip, force,
              volt, delta, rate, dt):  # pragma: no cover - compiled
        spec, st = as_named(law, shape)
        return law_segment(k0, k1, spec, st, every, meas, u_all, y, command, X, U, Uf, W, big, z,
                           limits, J, S, vkind, vst, vpk, vcmd, vnsub, vf_rest, lkind, lst, lpk,
                           lnsub, lf_rest, clip, force, volt, delta, rate, dt)
    return entry


def run_devices(sc: Scenario, setup: LateralSetup, lp: LateralPlant, ss: StateSpace, disc: tuple,
                lateral_rows: np.ndarray, vertical: tuple, t: np.ndarray, X: np.ndarray,
                U: np.ndarray, Uf: np.ndarray, W: np.ndarray) -> LateralTrace:
    """Step the run (module docstring) in place: X (T+1, N) from its first row, U and Uf the
    vertical forces and filtered voltages (T+1, 4); returns the lateral devices' trace.

    ``disc`` = (Φ, Γu, Γw0, Γw1) with the device columns in Γu; ``vertical`` = (S, device, port,
    out) of the vertical dampers (``analytic._run_full``); ``lateral_rows`` (5, n) the lateral
    acceleration rows of the car centre and passenger points (the ideal bounds' objective).

    Raises
    ------
    SimulationDiverged
        A state beyond the engine's bounds.
    """
    S, vdev, port, out = vertical
    Phi, Gu, Gw0, Gw1 = disc
    T, dt = sc.n_steps, sc.dt
    n = S.shape[1]
    m = len(lp.names)
    groups = m // GROUP
    devs: list[Device] = [make_device(setup.device, setup.damper, dt, sc.damper_substep)
                          for _ in range(groups)]
    vmax = float(setup.damper.damper_controller.vmax)
    law = _law(setup, lp, ss, lateral_rows, vmax)
    law.reset()
    spec, st = law.control_law()
    every = max(1, int(round(LATERAL_CONTROL_DT / dt)))
    J = lp.J
    big = np.ascontiguousarray(np.hstack([Phi, Gu, Gw0, Gw1]))
    meas = lp.measured @ ss.Co, lp.measured @ lp.D, lp.measured @ ss.H
    force = np.zeros((T + 1, m))
    volt = np.zeros((T + 1, m))
    command = np.zeros((T + 1, m))
    delta = np.empty((T + 1, m))
    rate = np.empty((T + 1, m))
    delta[0], rate[0] = J @ X[0, :n], J @ X[0, n:2 * n]
    for g, dev in enumerate(devs):
        sl = slice(GROUP * g, GROUP * (g + 1))
        dev.start(delta[0, sl], rate[0, sl])
        kernel_force(dev.kernel, dev.state, dev.params, delta[0, sl], rate[0, sl], st.cmd[sl],
                     dev.f_rest, force[0, sl], volt[0, sl])
    python_vertical = vdev.kernel == KERNEL_PYTHON
    compiled_vertical = vdev.kernel not in (KERNEL_NONE, KERNEL_PYTHON)
    limits = np.r_[np.full(n, POSITION_LIMIT), np.full(X.shape[1] - n, RATE_LIMIT)]
    z = np.empty(big.shape[1])
    # The lateral devices' states and parameters stacked (the devices are one kind): copies the
    # compiled steps advance; these Device objects are not read after the run.
    lkind = np.array([d.kernel for d in devs], dtype=np.int64)
    lst = np.ascontiguousarray(np.stack([d.state for d in devs]))
    lpk = np.ascontiguousarray(np.stack([d.params for d in devs]))
    lnsub = np.array([d.nsub for d in devs], dtype=np.int64)
    lf_rest = np.array([d.f_rest for d in devs], dtype=float)
    # spencer-mr takes its voltages clipped to 0…Vmax (Device.saturate), the ideal devices as given
    clip = float(devs[0].vmax) if setup.device == "spencer-mr" and devs[0].command == "voltage" else -1.0
    vkind = vdev.kernel if compiled_vertical else KERNEL_NONE
    u_all, y = np.empty(U.shape[1] + m), np.empty(lp.measured.shape[0])
    segment_of_law = functools.partial(_law_segment_entry(classes((spec, st))), plain((spec, st)))
    # The lateral law runs inside the compiled segments; Python runs only the vertical law at
    # its control steps (none: the whole run is one call) and a Python vertical device (a call
    # per step).
    period = 1 if python_vertical else (port.every if port.controller is not None else max(T, 1))
    for k0 in range(0, T, period):
        k1 = min(k0 + period, T)
        x = X[k0]
        if port.due(k0):
            xc = out.Sx @ x
            port.update(k0, float(t[k0]), out.Co @ x + out.D @ U[k0] + out.H @ W[k0], U[k0], xc)
        bad = segment_of_law(k0, k1, every, meas, u_all, y, command, X, U, Uf, W, big, z, limits,
                             J, S, vkind, vdev.state, vdev.params, port.command, vdev.nsub,
                             vdev.f_rest, lkind, lst, lpk, lnsub, lf_rest, clip, force, volt, delta,
                             rate, dt)
        if bad >= 0:
            raise SimulationDiverged(float(t[bad]), X[bad].copy(), "check the track level and parameters")
        if python_vertical:
            xn = X[k1]
            U[k1] = vdev.advance(S @ x[:n], S @ x[n:2 * n], S @ xn[:n], S @ xn[n:2 * n],
                                 port.command, dt)
    command[T] = st.cmd
    return LateralTrace(lp.names, force, rate, delta, command, setup.entry.name, setup.device)
