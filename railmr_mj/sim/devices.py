"""Secondary vertical damper devices: what turns a command into the four damper forces.

A device is chosen per scenario; both engines accept any registered device. Each gives the
force u on the car body (N, positive up) of the four secondary vertical dampers
(``vocabulary.DAMPERS``) from the deflection δ (m) and its rate δ̇ (m/s) and its command. One
rule for every device and both engines: **a command takes effect from the next engine step**
(the MR damper's voltage, an actuator's force), the sampled-data delay of a real controller.

Built-in devices (docs/model.md §3, §5):

* ``spencer-mr``: the MR damper of the run's damper set with its drive filter; command = voltage
  (V), saturated to 0…Vmax by the amplifier. The Spencer (Bouc–Wen) model of ``[mr_damper]``,
  or the set's ``[damper_model]`` of the library (``model/dampers/``: Bingham, Kwok's tanh, the
  simple Bouc–Wen; docs/model.md §3.8–§3.11), each with its compiled kernel (``KERNEL_*``).
* ``viscous``: the passive viscous damper csz; it lives in the plant's damping matrix C (as in the
  paper), so it takes no command and adds no force input; its reported force is −csz·δ̇.
* ``ideal-force``: an ideal actuator: u = the controller's desired force, any sign (a bound: it
  can inject energy).
* ``ideal-semiactive``: any dissipative force, none that injects energy, no 0 V floor: u = f_d
  where f_d·δ̇ < 0, else 0; with ``c_min``/``c_max`` (N·s/m) the force magnitude is kept inside
  c_min·|δ̇| … c_max·|δ̇| (a semiactive damper with a viscous band). A bound, not a real damper.
  With a response time ``tau`` > 0 (s) its damping coefficient c lags the band device's:
  dc/dt = (c_cmd − c)/τ, c_cmd = the instantaneous band device's |u|/|δ̇| (c_min where it gives
  no force), u = −c·δ̇ (dissipative: c ≥ c_min ≥ 0); ``tau`` = 0 is the instantaneous device.

Built-in devices run inside the engines' compiled loops (``kernel``); a device registered with
``kernel = KERNEL_PYTHON`` is stepped through its :meth:`Device.advance` method instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol

import numpy as np
from numba import njit

from railmr_mj.messages import unknown_name
from railmr_mj.model.dampers import bingham, bouc_wen, kwok_tanh
from railmr_mj.model.dampers.drive import recorded_command
from railmr_mj.model.dampers.library import KERNELS, pack_model
from railmr_mj.model.mr_damper import (
    pack_params,
    rest_force,
    spencer_advance_rows,
    spencer_force,
    substep_count,
)
from railmr_mj.model.params import DamperModelParams, Params

__all__ = [
    "Device", "DeviceEntry", "DEVICES", "register_device", "make_device",
    "KERNEL_PYTHON", "KERNEL_NONE", "KERNEL_SPENCER", "KERNEL_FORCE", "KERNEL_SEMIACTIVE",
    "KERNEL_BINGHAM", "KERNEL_TANH", "KERNEL_BOUC_WEN", "MODEL_KERNELS",
    "kernel_advance", "kernel_force", "semiactive_lag", "saturate_voltage", "DeviceError", "model_device",
]

KERNEL_PYTHON = -1  # stepped in Python through Device.advance
KERNEL_NONE = 0  # no force input (the viscous damper lives in the plant)
KERNEL_SPENCER = 1
KERNEL_FORCE = 2
KERNEL_SEMIACTIVE = 3
# The damper model library (docs/model.md §3.8): each model module's own kind.
KERNEL_BINGHAM = bingham.KIND
KERNEL_TANH = kwok_tanh.KIND
KERNEL_BOUC_WEN = bouc_wen.KIND
MODEL_KERNELS = {name: module.KIND for name, module in KERNELS.items()}


class DeviceError(ValueError):
    """A device that cannot be used with this scenario (one-line message)."""


class Device(Protocol):
    """The damper block of a scenario (one per run; it holds the dampers' state).

    Attributes
    ----------
    name : str
        Registry name.
    plant_config : {"passive", "mr"}
        ``passive``: the device's damping is in the plant (C holds csz) and it adds no force;
        ``mr``: the plant has csz = 0 and the device's forces are its input u.
    command : {"none", "voltage", "force"}
        What the device takes from the controller: nothing, a voltage (V), or the controller's
        desired force (N).
    kernel : int
        Compiled kernel (``KERNEL_*``), or ``KERNEL_PYTHON``.
    params : np.ndarray
        Packed parameters of the compiled kernel.
    state : np.ndarray, (3, 4)
        Kernel state; for the Spencer damper y (m), z (m) and the filtered voltage (V) (with the
        opt-in Rosenbrock integrator a fourth row, each damper's next step, s); for a
        library model its own rows (the Bouc–Wen z in row 1, m) and the drive u in row 2 (V, or
        A for a current drive).
    """

    name: str
    plant_config: str
    command: str
    kernel: int
    params: np.ndarray
    state: np.ndarray
    nsub: int
    f_rest: float

    def start(self, deflection: np.ndarray, rate: np.ndarray) -> None:
        """Reset the state at t = 0 with the dampers at rest at ``deflection`` (m)."""

    def saturate(self, command: np.ndarray) -> np.ndarray:
        """The command the device can take (e.g. voltages clipped to 0…Vmax)."""

    def advance(self, x0: np.ndarray, xd0: np.ndarray, x1: np.ndarray, xd1: np.ndarray,
                command: np.ndarray, dt: float) -> np.ndarray:
        """Python path: advance over one step and return the forces u at its end (N)."""

    def reported_force(self, rate: np.ndarray) -> np.ndarray | None:
        """For ``plant_config == "passive"``: the force on the car body the plant applies."""


@njit(cache=True)
def saturate_voltage(v, vmax):
    """The amplifier: each command voltage v (V) clipped to [0, vmax] in place (the one copy:
    compiled control steps and :meth:`_Compiled.saturate` both call it)."""
    for i in range(v.size):
        v[i] = min(max(v[i], 0.0), vmax)


@njit(cache=True)
def semiactive_lag(st, pk, xd, cmd, dt):
    """The banded ideal semiactive device with response time τ = pk[2] (s): each damper's
    coefficient c (N·s/m, stored as c − c_min in st[1], so a zeroed state starts at the floor)
    over one step of dt (s) toward c_cmd, exactly for c_cmd held over the step:
    c ← c_cmd + (c − c_cmd)·exp(−dt/τ). The lag acts on the coefficient, not the force (the MR
    reading: the field, hence the viscous coefficient, follows the command with a time constant),
    so u = −c·δ̇ always dissipates. c_cmd is the instantaneous band device's coefficient at the
    step's end rate δ̇ (so τ → 0 tends to that device): |f_d|/|δ̇| clipped to [c_min, c_max] where
    f_d opposes δ̇, else c_min."""
    c_lo, c_hi = pk[0], pk[1]
    a = math.exp(-dt / pk[2])
    for i in range(4):
        fd, v = cmd[i], xd[i]
        target = min(max(abs(fd) / abs(v), c_lo), c_hi) if fd * v < 0.0 else c_lo
        c = target + (c_lo + st[1, i] - target) * a
        st[1, i] = min(max(c, c_lo), c_hi) - c_lo


@njit(cache=True)
def kernel_advance(kind, st, pk, x0, xd0, x1, xd1, cmd, dt, nsub):
    """Advance a compiled device's state over one step (δ, δ̇ at both ends; command held)."""
    if kind == KERNEL_SEMIACTIVE:
        if pk.size > 2:  # a response time: the coefficient lags (no state otherwise)
            semiactive_lag(st, pk, xd1, cmd, dt)
    elif kind == KERNEL_SPENCER:
        spencer_advance_rows(st, pk, x0, xd0, x1, xd1, cmd, dt, nsub)
    elif kind == KERNEL_BINGHAM:
        bingham.advance(st, pk, x0, xd0, x1, xd1, cmd, dt, nsub)
    elif kind == KERNEL_TANH:
        kwok_tanh.advance(st, pk, x0, xd0, x1, xd1, cmd, dt, nsub)
    elif kind == KERNEL_BOUC_WEN:
        bouc_wen.advance(st, pk, x0, xd0, x1, xd1, cmd, dt, nsub)


@njit(cache=True)
def kernel_force(kind, st, pk, x, xd, cmd, f_rest, U, Uf):
    """Write the force on the car body u (N, into U) and the filtered voltage (V, into Uf) of a
    compiled device at deflection x (m) and rate xd (m/s)."""
    if kind == KERNEL_SPENCER:
        f = spencer_force(st[0], st[1], st[2], pk, x, xd)
        for i in range(4):
            # The damper resists with f; on the car body it acts as −f (preload removed).
            U[i] = -(f[i] - f_rest)
            Uf[i] = st[2, i]
    elif kind == KERNEL_FORCE:
        for i in range(4):
            U[i] = cmd[i]
    elif kind == KERNEL_SEMIACTIVE and pk.size > 2:  # with a response time (semiactive_lag)
        for i in range(4):
            U[i] = -(pk[0] + st[1, i]) * xd[i]
    elif kind == KERNEL_SEMIACTIVE:
        c_lo, c_hi = pk[0], pk[1]
        for i in range(4):
            fd = cmd[i]
            mag = abs(fd) if fd * xd[i] < 0.0 else 0.0  # only a force that opposes δ̇
            mag = min(max(mag, c_lo * abs(xd[i])), c_hi * abs(xd[i]))
            U[i] = -math.copysign(mag, xd[i]) if xd[i] != 0.0 else 0.0
    elif kind == KERNEL_BINGHAM or kind == KERNEL_TANH or kind == KERNEL_BOUC_WEN:
        if kind == KERNEL_BINGHAM:
            bingham.force(st, pk, x, xd, U)
        elif kind == KERNEL_TANH:
            kwok_tanh.force(st, pk, x, xd, U)
        else:
            bouc_wen.force(st, pk, x, xd, U)
        for i in range(4):
            U[i] = -(U[i] - f_rest)  # on the car body, preload removed (as the Spencer damper)
            Uf[i] = recorded_command(st[2, i], pk)


# --------------------------------------------------------------------------------------------
# Built-in devices
# --------------------------------------------------------------------------------------------

@dataclass
class _Compiled:
    """Shared bookkeeping of the compiled built-in devices."""

    name: str
    plant_config: str
    command: str
    kernel: int
    params: np.ndarray = field(default_factory=lambda: np.zeros(1))
    state: np.ndarray = field(default_factory=lambda: np.zeros((3, 4)))
    nsub: int = 1
    f_rest: float = 0.0
    vmax: float = math.inf

    def start(self, deflection: np.ndarray, rate: np.ndarray) -> None:
        self.state[:] = 0.0
        self.state[0] = deflection  # the Spencer damper starts at rest: y = x

    def saturate(self, command: np.ndarray) -> np.ndarray:
        if self.command == "voltage":
            v = np.array(command, dtype=float)
            saturate_voltage(v.reshape(-1), self.vmax)
            return v
        return np.asarray(command, dtype=float)

    def advance(self, x0, xd0, x1, xd1, command, dt):  # the compiled path is used instead
        raise NotImplementedError(f"device {self.name!r} runs in the compiled kernel")

    def reported_force(self, rate: np.ndarray) -> np.ndarray | None:
        return None


@dataclass
class _Viscous(_Compiled):
    c: float = 0.0

    def reported_force(self, rate: np.ndarray) -> np.ndarray:
        return -self.c * rate  # the viscous secondary dampers' force (it is in C, not in u)


def model_device(model: DamperModelParams, vmax: float, nsub: int) -> Device:
    """The compiled device of a library damper model (``params.damper_model``): its kind, its
    packed parameters and rest force (``library.pack_model``)."""
    pk, f_rest = pack_model(model, vmax)
    return _Compiled("spencer-mr", "mr", "voltage", MODEL_KERNELS[model.model], params=pk, nsub=nsub,
                     f_rest=f_rest, vmax=vmax)


def _spencer(params: Params, dt: float, substep: float, options: Mapping[str, float]) -> Device:
    _no_options("spencer-mr", options)
    if params.damper_model is not None:  # the set's model of the library
        return model_device(params.damper_model, params.damper_controller.vmax,
                            substep_count(dt, substep))
    # The Rosenbrock scheme's devices carry a fourth state row: each damper's next step (s).
    rows = 3 if params.damper_integrator is None else 4
    return _Compiled("spencer-mr", "mr", "voltage", KERNEL_SPENCER,
                     params=pack_params(params.mr_damper, params.damper_integrator),
                     state=np.zeros((rows, 4)), nsub=substep_count(dt, substep),
                     f_rest=rest_force(params.mr_damper), vmax=params.damper_controller.vmax)


def _viscous(params: Params, dt: float, substep: float, options: Mapping[str, float]) -> Device:
    _no_options("viscous", options)
    return _Viscous("viscous", "passive", "none", KERNEL_NONE, c=params.vehicle.csz)


def _ideal_force(params: Params, dt: float, substep: float, options: Mapping[str, float]) -> Device:
    _no_options("ideal-force", options)
    return _Compiled("ideal-force", "mr", "force", KERNEL_FORCE)


def _ideal_semiactive(params: Params, dt: float, substep: float,
                      options: Mapping[str, float]) -> Device:
    unknown = set(options) - {"c_min", "c_max", "tau"}
    if unknown:
        raise DeviceError(f"device 'ideal-semiactive' takes options c_min, c_max (N·s/m), tau (s), "
                          f"not {', '.join(sorted(unknown))}")
    c_lo, c_hi = float(options.get("c_min", 0.0)), float(options.get("c_max", math.inf))
    if not (math.isfinite(c_lo) and 0.0 <= c_lo <= c_hi) or math.isnan(c_hi):
        raise DeviceError(f"ideal-semiactive needs 0 <= c_min <= c_max N·s/m, got {c_lo}, {c_hi}")
    tau = float(options.get("tau", 0.0))
    if not (math.isfinite(tau) and tau >= 0.0):
        raise DeviceError(f"ideal-semiactive needs a response time 0 <= tau < inf s, got {tau}")
    if tau > 0.0 and not math.isfinite(c_hi):  # the lagging c is not capped by |f_d| (docs/damper_map.md)
        raise DeviceError("ideal-semiactive with a response time tau > 0 needs a finite c_max")
    # τ = 0: the instantaneous device, its parameters (and so its kernel branch) as they were.
    params = np.array([c_lo, c_hi]) if tau == 0.0 else np.array([c_lo, c_hi, tau])
    return _Compiled("ideal-semiactive", "mr", "force", KERNEL_SEMIACTIVE, params=params)


def _no_options(name: str, options: Mapping[str, float]) -> None:
    if options:
        raise DeviceError(f"device {name!r} takes no options, got {', '.join(sorted(options))}")


# --------------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------------

Factory = Callable[[Params, float, float, Mapping[str, float]], Device]


@dataclass(frozen=True)
class DeviceEntry:
    """A registered device: ``factory(params, dt (s), damper_substep (s), options) -> Device``."""

    name: str
    factory: Factory
    description: str
    reference: bool = False  # an ideal device: its rows are bounds, never achievable


DEVICES: dict[str, DeviceEntry] = {}


def register_device(name: str, description: str, reference: bool = False):
    """Decorator: register a device factory under ``name``."""
    def wrap(factory: Factory) -> Factory:
        if name in DEVICES:
            raise ValueError(f"device {name!r} is registered already")
        DEVICES[name] = DeviceEntry(name, factory, description, reference)
        return factory
    return wrap


register_device("spencer-mr", "MR damper of the damper set (Spencer Bouc–Wen, or the set's "
                "[damper_model]), command = voltage (V)")(_spencer)
register_device("viscous", "passive viscous damper csz inside the plant")(_viscous)
register_device("ideal-force", "ideal actuator: the desired force, any sign (bound)",
                reference=True)(_ideal_force)
register_device("ideal-semiactive", "ideal semiactive: any dissipative force, no 0 V floor "
                "(bound; options c_min, c_max N·s/m, tau s)", reference=True)(_ideal_semiactive)


def make_device(name: str, params: Params, dt: float, substep: float,
                options: Mapping[str, float] | None = None) -> Device:
    """Build device ``name`` for one run (engine step ``dt`` and damper sub-step, s)."""
    if name not in DEVICES:
        raise DeviceError(unknown_name("device", name, DEVICES))
    return DEVICES[name].factory(params, dt, substep, dict(options or {}))
