"""The MuJoCo engine's step loop: MuJoCo's public functions with compiled kernels in between.

One engine step k, in the order of ``engines/mujoco.py``:

1. the wheelset joints hold the rails at t_k (written after step k − 1, by :func:`finish`);
2. ``mujoco.mj_step1``: MuJoCo's position and velocity stages (the damper tendons' lengths and
   rates at t_k);
3. :func:`actuate` (compiled): the tendons out, the damper device advanced from t_{k−1} to t_k,
   its forces u_k into ``ctrl``, the state at t_k recorded;
4. ``mujoco.mj_forwardSkip(m, d, mjSTAGE_VEL, 0)``: the acceleration stage and the sensors at t_k;
5. the integrator, as ``mujoco.mj_step`` calls it (``mj_RungeKutta(m, d, 4)``, ``mj_Euler`` or
   ``mj_implicit``), to t_{k+1}, unless k is the last step;
6. :func:`finish` (compiled): the sensors at t_k recorded (MuJoCo's integrators leave
   ``sensordata`` alone: after ``mj_step`` it describes the state before the step) and the rails
   at t_{k+1} into the wheelset joints;
7. at a control step, :func:`control`: the compiled law on those sensors (acts from step k + 1).

Steps 2, 4 and 5 are ``mujoco.mj_step`` split where the damper needs the tendons
(``tests/test_mujoco_stepping.py`` checks the states against ``mj_step`` bit for bit). MuJoCo is
called through its Python bindings, so a MuJoCo error raises ``mujoco.FatalError``, reported as
:class:`~railmr_mj.sim.mujoco.diagnostics.MuJoCoFailed` at its step. The loop
(:func:`steps`) is Python: two compiled calls per step (3 and 6, since MuJoCo runs between
them), their arguments bound once per segment. A Python device or the first step (the device
starts at rest there) goes through :func:`step_with`.

Argument bundles (NamedTuples; the kernels take their fields positionally, in that order, since
numba unboxes separate arguments about twice as fast as a tuple of them):

* :class:`Actuate`: the arguments of :func:`actuate` after k and ``cmd``;
* :class:`Finish`: the arguments of :func:`finish` after k;
* :class:`Law`: the control step as the loop calls it (:func:`law`): the compiled control step
  crosses from Python as plain tuples, rebuilt as its NamedTuples inside numba
  (``railmr_mj/sim/control_step.py``), since numba types a NamedTuple argument in Python at
  every call (10–30 µs against ~2 µs of law).
"""

from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple

import mujoco
import numpy as np
from numba import njit

from railmr_mj.sim.control_step import CompiledControl, as_named, classes, control_step, plain
from railmr_mj.sim.devices import kernel_advance, kernel_force
from railmr_mj.sim.mujoco import diagnostics

__all__ = ["Actuate", "Finish", "Loop", "Law", "law", "rails", "tendons", "device", "apply", "actuate",
           "finish", "control", "sensor_bundle", "steps", "step_with", "RK4", "EULER", "IMPLICIT"]

RK4, EULER, IMPLICIT = 0, 1, 2  # integrator codes

_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)  # the acceleration stage reuses positions and velocities


class Actuate(NamedTuple):
    """MjData views, index arrays (int64) and per-step records (row k = step k) of step 3."""

    forced: bool  # the device drives the actuators (MR configuration)
    ten_length: np.ndarray  # MjData views
    ten_velocity: np.ndarray
    ctrl: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    damper_tendons: np.ndarray  # indices
    actuators: np.ndarray
    vehicle_qpos: np.ndarray
    vehicle_dof: np.ndarray
    length: np.ndarray  # (T+1, 4) damper tendon lengths (m)
    rate: np.ndarray  # (T+1, 4) their rates (m/s)
    U: np.ndarray  # (T+1, 4) device forces (N)
    Uf: np.ndarray  # (T+1, 4) device's filtered command (V)
    X: np.ndarray  # (T+1, 2n) vehicle state [q; q̇] (n = 9, or 9 + the chain's hinges)
    kind: int  # the compiled device (railmr_mj/sim/devices.py): kernel, state, parameters
    state: np.ndarray
    params: np.ndarray
    rest: np.ndarray  # (4,) damper rest lengths (m)
    dt: float  # s
    nsub: int  # device sub-steps per engine step
    f_rest: np.ndarray  # rest force (N)


class Finish(NamedTuple):
    """MjData views, index arrays (int64) and per-step records of step 6."""

    n_steps: int
    sensordata: np.ndarray  # MjData views
    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_applied: np.ndarray
    wheelset_qpos: np.ndarray  # indices
    wheelset_dof: np.ndarray
    sens: np.ndarray  # (T+1, nsensordata) sensors
    wq: np.ndarray  # (T+1, ·) imposed wheelset positions, velocities and forces
    wv: np.ndarray
    wforce: np.ndarray


class Loop(NamedTuple):
    """One run's model and data, integrator code, and kernel bundles."""

    model: mujoco.MjModel
    data: mujoco.MjData
    integrator: int
    act: Actuate
    fin: Finish


class Law(NamedTuple):
    """A compiled control step as the loop calls it from Python (:func:`law`)."""

    control: Callable  # control(k, n_steps, rec, cc, sensors), cc the plain tree below
    cc: tuple  # the control step's NamedTuples as plain tuples (the same arrays)
    sensors: tuple  # sensor_bundle(): sensor indices, signs and the control step's buffers
    every: int  # engine steps per control step
    v: np.ndarray  # (4,) the voltages the control step writes in place (V)


@njit(cache=True)
def rails(k, qpos, qvel, qfrc_applied, wheelset_qpos, wheelset_dof, wq, wv, wforce):  # pragma: no cover
    """The rails at t_k into the wheelset joints (qpos, qvel, and the force that makes them
    follow the rails inside the step)."""
    for i in range(wheelset_qpos.size):
        qpos[wheelset_qpos[i]] = wq[k, i]
    for i in range(wheelset_dof.size):
        qvel[wheelset_dof[i]] = wv[k, i]
        qfrc_applied[wheelset_dof[i]] = wforce[k, i]


@njit(cache=True)
def tendons(k, ten_length, ten_velocity, damper_tendons, length, rate):  # pragma: no cover
    """The damper tendons' lengths and rates at t_k (after ``mj_step1``) into the records."""
    for i in range(damper_tendons.size):
        length[k, i] = ten_length[damper_tendons[i]]
        rate[k, i] = ten_velocity[damper_tendons[i]]


@njit(cache=True)
def device(k, length, rate, U, Uf, kind, state, params, rest, dt, nsub, f_rest, cmd):  # pragma: no cover
    """Advance a compiled device from t_{k−1} to t_k (not at k = 0) and write u_k into U."""
    x1 = length[k] - rest
    if k > 0:
        kernel_advance(kind, state, params, length[k - 1] - rest, rate[k - 1], x1, rate[k], cmd, dt, nsub)
    kernel_force(kind, state, params, x1, rate[k], cmd, f_rest, U[k], Uf[k])


@njit(cache=True)
def apply(k, forced, ctrl, actuators, U, qpos, qvel, vehicle_qpos, vehicle_dof, X):  # pragma: no cover
    """u_k into ctrl (``forced``) and the state at t_k into X."""
    if forced:
        for i in range(actuators.size):
            ctrl[actuators[i]] = U[k, i]
    n = vehicle_qpos.size
    for i in range(n):
        X[k, i] = qpos[vehicle_qpos[i]]
        X[k, n + i] = qvel[vehicle_dof[i]]


@njit(cache=True)
def actuate(k, cmd, forced, ten_length, ten_velocity, ctrl, qpos, qvel, damper_tendons, actuators,
            vehicle_qpos, vehicle_dof, length, rate, U, Uf, X, kind, state, params, rest, dt, nsub,
            f_rest):  # pragma: no cover (compiled)
    """Step 3 with a compiled device: tendons, device (command ``cmd``, V), ctrl, state."""
    tendons(k, ten_length, ten_velocity, damper_tendons, length, rate)
    if forced:
        device(k, length, rate, U, Uf, kind, state, params, rest, dt, nsub, f_rest, cmd)
    apply(k, forced, ctrl, actuators, U, qpos, qvel, vehicle_qpos, vehicle_dof, X)


@njit(cache=True)
def finish(k, n_steps, sensordata, qpos, qvel, qfrc_applied, wheelset_qpos, wheelset_dof, sens, wq, wv,
           wforce):  # pragma: no cover (compiled)
    """Step 6: the sensors at t_k into ``sens``; the rails at t_{k+1} (not after the last step)."""
    for i in range(sensordata.size):
        sens[k, i] = sensordata[i]
    if k < n_steps:
        rails(k + 1, qpos, qvel, qfrc_applied, wheelset_qpos, wheelset_dof, wq, wv, wforce)


@njit(cache=True)
def control(k, n_steps, rec, cc, sensors):  # pragma: no cover (compiled)
    """After step k, a control step (k a multiple of ``cc.every``, not the last step): the
    compiled control step ``cc`` (``railmr_mj/sim/control_step.py``: law, saturation, records)
    on the sensors at t_k; its voltages ``cc.law.v`` act from step k + 1. ``rec`` = (U, X,
    sens) records; ``sensors`` = :func:`sensor_bundle`. Returns False when the law's input was
    not finite."""
    if k >= n_steps or k % cc.every != 0:
        return True
    acc_i, acc_sign, y, x9 = sensors
    U, X, sens = rec
    for i in range(acc_i.size):
        y[i] = acc_sign[i] * sens[k, acc_i[i]]
    n = X.shape[1] // 2  # 9, or 9 + the chain's hinges: the law sees the nine (the centre's)
    if n == 9:
        return control_step(cc, k, y, U[k], X[k])
    x9[:9] = X[k, :9]
    x9[9:] = X[k, n:n + 9]
    return control_step(cc, k, y, U[k], x9)


def sensor_bundle(indices: np.ndarray, signs: np.ndarray) -> tuple:
    """The ``sensors`` of :func:`control`: the acceleration sensors' sensordata indices and signs
    (q̈ = signs · sensordata[indices]), and the buffers it fills at every control step (the
    measured accelerations; the nine centre coordinates of a flexible body's state), allocated
    once per run."""
    indices = np.ascontiguousarray(indices, dtype=np.int64)
    return (indices, np.ascontiguousarray(signs, dtype=float), np.empty(indices.size),
            np.empty(18))


@functools.cache
def _control_entry(shape: Any) -> Callable:
    """:func:`control` on the plain tree of a control step with the classes ``shape``
    (compiled and cached once per shape: the key of numba's cache holds ``shape``)."""
    @njit(cache=True)
    def entry(k, n_steps, rec, cc, sensors):  # pragma: no cover (compiled)
        return control(k, n_steps, rec, as_named(cc, shape), sensors)
    return entry


def law(cc: CompiledControl, sensors: tuple) -> Law:
    """The bundle of :func:`steps` for the compiled control step ``cc`` (once per run)."""
    return Law(_control_entry(classes(cc)), plain(cc), sensors, cc.every, cc.law.v)


def _integrate(lp: Loop) -> tuple[Callable, tuple]:
    """The integrator call as ``mj_step`` makes it (mj_implicit covers both implicit variants:
    it reads the model's integrator)."""
    m, d = lp.model, lp.data
    if lp.integrator == RK4:
        return mujoco.mj_RungeKutta, (m, d, 4)
    return (mujoco.mj_Euler if lp.integrator == EULER else mujoco.mj_implicit), (m, d)


def steps(k0: int, k1: int, lp: Loop, cmd: np.ndarray, law: Law | None = None) -> int:
    """Whole steps k0 … k1 − 1 with the compiled device (command ``cmd``, V); with a compiled
    ``law`` (:func:`law`), a control step after every ``law.every``-th step.

    Returns the first step whose law input was not finite, or −1. A MuJoCo error raises
    :class:`~railmr_mj.sim.mujoco.diagnostics.MuJoCoFailed` at the step it happened in."""
    # Everything the loop touches is a local bound here: per step, the loop costs three calls
    # into MuJoCo and two into numba, with no allocation.
    m, d = lp.model, lp.data
    step1, accelerate = mujoco.mj_step1, mujoco.mj_forwardSkip
    integrate, integrate_args = _integrate(lp)
    act_args = (cmd,) + tuple(lp.act)
    fin_args = tuple(lp.fin)
    n_steps = lp.fin.n_steps
    stage = _STAGE_VEL
    every = 0
    if law is not None:
        every, entry = law.every, law.control
        control_args = (n_steps, (lp.act.U, lp.act.X, lp.fin.sens), law.cc, law.sensors)
    k = k0
    try:
        for k in range(k0, k1):
            step1(m, d)
            actuate(k, *act_args)
            accelerate(m, d, stage, 0)
            if k < n_steps:
                integrate(*integrate_args)
            finish(k, *fin_args)
            # The compiled control step, the loop's only call of the law; called from here at
            # control steps only, since its bundles cost more to pass than the others.
            if law is not None and k % every == 0 and k < n_steps and not entry(k, *control_args):
                return k
    except mujoco.FatalError as exc:
        raise _failed(exc, k, lp) from exc
    return -1


def step_with(k: int, lp: Loop, between: Callable[[int], None]) -> None:
    """Step k with ``between(k)`` (a Python device, or the device's start) in place of the
    compiled device: it reads ``lp.act.length``/``rate`` and writes ``lp.act.U`` row k."""
    a, m, d = lp.act, lp.model, lp.data
    integrate, integrate_args = _integrate(lp)
    try:
        mujoco.mj_step1(m, d)
        tendons(k, a.ten_length, a.ten_velocity, a.damper_tendons, a.length, a.rate)
        between(k)
        apply(k, a.forced, a.ctrl, a.actuators, a.U, a.qpos, a.qvel, a.vehicle_qpos, a.vehicle_dof, a.X)
        mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 0)
        if k < lp.fin.n_steps:
            integrate(*integrate_args)
        finish(k, *lp.fin)
    except mujoco.FatalError as exc:
        raise _failed(exc, k, lp) from exc


def _failed(exc: mujoco.FatalError, k: int, lp: Loop) -> diagnostics.MuJoCoFailed:
    """MuJoCo's error in step k, with the vehicle state MuJoCo held then."""
    a = lp.act
    state = np.concatenate([a.qpos[a.vehicle_qpos], a.qvel[a.vehicle_dof]])
    return diagnostics.MuJoCoFailed(k * a.dt, state, str(exc))
