"""The full vehicle's run with devices in its lateral positions (docs/lateral.md, "Semiactive
lateral suspension"): MR dampers or ideal devices in the four secondary lateral positions and,
with ``mr+yaw``, the four yaw-damper positions, driven by a lateral law beside the vertical one.

The plant is the full vehicle's (``analytic.full_plant``) with csy = 0 where the devices sit and
one input column per device: the device force U_i (N) loads q with J_iᵀU_i, δ_i = J_i·q its
elongation (``vehicle_full.lateral_device_lines``), so q̈ gains M⁻¹JᵀU. It is stepped by the same
exact discretization (a held force, the track linear in the step) as every analytic run, in a
Python step loop (:func:`run_devices`): each step advances the plant, then the vertical device
and each group of four lateral devices in their compiled kernels (``devices.kernel_advance``,
``kernel_force``), so a force takes effect from the next step, as everywhere. The vertical law
runs through the run's :class:`~railmr_mj.sim.control_port.ControlPort` as on the vertical
model; the lateral law (``controllers/lateral_laws.py``) every ``LATERAL_CONTROL_DT`` in Python.
About 0.1 ms of CPU per step: a 10 s run at dt = 5e-4 s in about 2 s.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from controllers.lateral_laws import (
    FIXED,
    LATERAL_LAWS,
    LateralClippedOptimal,
    LateralIdealLaw,
    LateralKinematics,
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
from railmr_mj.sim.devices import (
    KERNEL_NONE,
    KERNEL_PYTHON,
    Device,
    kernel_advance,
    kernel_force,
    make_device,
)
from railmr_mj.sim.scenario import POSITION_LIMIT, RATE_LIMIT, Scenario, SimulationDiverged

__all__ = ["LATERAL_CONTROL_DT", "LateralSetup", "LateralPlant", "LateralTrace", "lateral_setup",
           "lateral_plant", "run_devices"]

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
         vmax: float):
    """The lateral law object (None for a fixed voltage)."""
    e = setup.entry
    if e.kind == "fixed":
        return None
    if e.kind in ("ideal", "lqg"):
        m = len(lp.names)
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
    fixed = vmax * FIXED[setup.entry.fixed] if setup.entry.kind == "fixed" else 0.0
    every = max(1, int(round(LATERAL_CONTROL_DT / dt)))
    J = lp.J
    big = np.ascontiguousarray(np.hstack([Phi, Gu, Gw0, Gw1]))
    mcoef = lp.measured @ ss.Co, lp.measured @ lp.D, lp.measured @ ss.H
    force = np.zeros((T + 1, m))
    volt = np.zeros((T + 1, m))
    command = np.zeros((T + 1, m))
    cmd = np.full(m, fixed)
    delta = np.empty((T + 1, m))
    rate = np.empty((T + 1, m))
    delta[0], rate[0] = J @ X[0, :n], J @ X[0, n:2 * n]
    for g, dev in enumerate(devs):
        sl = slice(GROUP * g, GROUP * (g + 1))
        dev.start(delta[0, sl], rate[0, sl])
        kernel_force(dev.kernel, dev.state, dev.params, delta[0, sl], rate[0, sl], cmd[sl],
                     dev.f_rest, force[0, sl], volt[0, sl])
    if law is not None:
        law.reset()
    python_vertical = vdev.kernel == KERNEL_PYTHON
    compiled_vertical = vdev.kernel not in (KERNEL_NONE, KERNEL_PYTHON)
    limits = np.r_[np.full(n, POSITION_LIMIT), np.full(X.shape[1] - n, RATE_LIMIT)]
    nw = W.shape[1]
    z = np.empty(big.shape[1])
    nx = X.shape[1]
    for k in range(T):
        x = X[k]
        u_all = np.concatenate([U[k], force[k]])
        if port.due(k):
            xc = out.Sx @ x
            port.update(k, float(t[k]), out.Co @ x + out.D @ U[k] + out.H @ W[k], U[k], xc)
        if law is not None and k % every == 0:
            if isinstance(law, LateralIdealLaw):
                cmd = law.step(x)
            else:
                acc = mcoef[0] @ x + mcoef[1] @ u_all + mcoef[2] @ W[k]
                cmd = (law.step(acc, u_all, force[k]) if isinstance(law, LateralClippedOptimal)
                       else law.step(acc))
        command[k] = cmd
        z[:nx] = x
        z[nx:nx + u_all.size] = u_all
        z[nx + u_all.size:nx + u_all.size + nw] = W[k]
        z[nx + u_all.size + nw:] = W[k + 1] - W[k]
        xn = big @ z
        if not np.all(np.abs(xn) < limits):  # also catches NaN
            raise SimulationDiverged(float(t[k + 1]), xn.copy(), "check the track level and parameters")
        X[k + 1] = xn
        delta[k + 1], rate[k + 1] = J @ xn[:n], J @ xn[n:2 * n]
        if compiled_vertical:
            d0, d1 = S @ x[:n], S @ xn[:n]
            r0, r1 = S @ x[n:2 * n], S @ xn[n:2 * n]
            kernel_advance(vdev.kernel, vdev.state, vdev.params, d0, r0, d1, r1, port.command, dt,
                           vdev.nsub)
            kernel_force(vdev.kernel, vdev.state, vdev.params, d1, r1, port.command, vdev.f_rest,
                         U[k + 1], Uf[k + 1])
        elif python_vertical:
            U[k + 1] = vdev.advance(S @ x[:n], S @ x[n:2 * n], S @ xn[:n], S @ xn[n:2 * n],
                                    port.command, dt)
        for g, dev in enumerate(devs):
            sl = slice(GROUP * g, GROUP * (g + 1))
            c = np.ascontiguousarray(cmd[sl])
            if setup.device == "spencer-mr":
                c = dev.saturate(c)
            kernel_advance(dev.kernel, dev.state, dev.params, delta[k, sl].copy(), rate[k, sl].copy(),
                           delta[k + 1, sl].copy(), rate[k + 1, sl].copy(), c, dt, dev.nsub)
            kernel_force(dev.kernel, dev.state, dev.params, delta[k + 1, sl].copy(),
                         rate[k + 1, sl].copy(), c, dev.f_rest, force[k + 1, sl], volt[k + 1, sl])
    command[T] = cmd
    return LateralTrace(lp.names, force, rate, delta, command, setup.entry.name, setup.device)
