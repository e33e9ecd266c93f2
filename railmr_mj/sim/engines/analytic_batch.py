"""The analytic engine for many runs at once: one vehicle, many tracks, seeds or laws.

Monte-Carlo and robustness studies run the same vehicle on many tracks. Runs of one vehicle
share the matrices, their exponential and the damper parameters: those are built once, and
each run's own arrays (states, forces, rail inputs, the dampers' states) are stacked along a
leading run axis. No step is computed differently from a single run: each run is advanced by
the analytic engine's own compiled loop, so each result is bit for bit the one
:func:`railmr_mj.sim.engines.analytic.run` gives (``tests/test_batch.py``).

* Fixed voltages (``passive``, ``passive-off``, ``passive-on``): the runs are stepped in
  parallel threads (numba ``prange``) by :func:`railmr_mj.sim.engines.analytic.segment`. Opt-in
  (``path="vectorized"``): blocks of runs stepped together as arrays
  (:mod:`railmr_mj.sim.engines.analytic_vectorized`), within 1e-12 of the single runs but not
  bit for bit, so not the default (docs/performance.md, "Batch engine: where the time goes").
* A compiled law (the velocity laws and the steady-estimator LQG family, ``controllers/law.py``):
  each run has its own controller, control port and records, as a single run; its whole run is
  one call of :func:`railmr_mj.sim.engines.analytic.controlled_segment` (the single run's
  compiled loop, which releases the GIL), the runs spread over ``numba.get_num_threads()``
  threads. A call per run rather than a ``prange``: a run's law is a tree of NamedTuples whose
  type differs from law to law, so a parallel loop would need a typed list and a compilation of
  its own per law type, where a call per run types the tree once (a few µs against a run's
  seconds) and uses the kernels the single runs compiled.

What cannot batch, and why, is :func:`batch_refusal`'s answer: everything the single run does
in Python between the compiled steps (a Python device, sensor noise, a control delay, a law
without a kernel, a device that takes a desired force).
"""

from __future__ import annotations

import concurrent.futures
import time
from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
from numba import njit, prange

from controllers.law import input_error
from controllers.passive import ConstantVoltage
from railmr_mj.model.analytic import build_matrices, state_space, static_equilibrium
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.control_port import ControlPort
from railmr_mj.sim.devices import KERNEL_PYTHON, Device, kernel_force
from railmr_mj.sim.engines.analytic import (
    IDLE_EVERY,
    controlled_segment,
    discretize_foh,
    make_result,
    outputs,
    segment,
)
from railmr_mj.sim.engines.analytic_vectorized import blocks, step_together
from railmr_mj.sim.scenario import POSITION_LIMIT, RATE_LIMIT, Result, Scenario, SimulationDiverged

__all__ = ["run_batch", "batchable", "batch_refusal", "batch_mismatch", "BatchError", "RunFailure",
           "FAILED", "PATHS"]

FAILED = ("raise", "none", "error")  # run_batch's choices for a run that fails (its docstring)
# How the fixed-voltage runs are stepped: "prange", one run per thread through the single run's
# own loop (bit for bit, the default); "vectorized", blocks of runs as arrays
# (``analytic_vectorized``: within 1e-12 relative of the single runs, not bit for bit).
PATHS = ("prange", "vectorized")


class BatchError(ValueError):
    """Scenarios that cannot be stepped together (one line: which field differs, or why)."""


@dataclass(frozen=True)
class RunFailure:
    """A run of a batch that failed alone (``run_batch(..., failed="error")``), in its place.

    Attributes
    ----------
    index : int
        The run's position in the batch.
    error : Exception
        Why: the exception its set-up raised (a track too short, a device or controller that
        cannot be built: the single run's), a :class:`BatchError` (it cannot batch, or not with
        the batch's first run that can), or its :class:`SimulationDiverged` / ``ValueError``
        (a non-finite input) while stepping.
    """

    index: int
    error: Exception

    @property
    def message(self) -> str:
        """The error in one line, naming the run."""
        return f"batched run {self.index}: {type(self.error).__name__}: {self.error}"


_SHARED = ("params", "duration", "dt", "wheelset_input", "damper_substep", "device_name", "device_options")


def batch_refusal(sc: Scenario) -> str | None:
    """Why ``sc`` cannot run in a batch, or None when it can.

    A run batches when nothing of it runs in Python between the compiled steps: a fixed voltage
    (or none), or a controller whose compiled law the single run steps inside its compiled loop
    (``ControlPort.compiled_loop``) — the velocity laws and the steady-estimator LQG family.
    """
    if sc.model != "vertical":
        return f"model {sc.model!r}: the batch builds the vertical vehicle's matrices"
    dev = sc.make_device()
    if dev.kernel == KERNEL_PYTHON:
        return f"device {dev.name!r} is stepped in Python (Device.advance)"
    if sc.control_delay > 0:
        return "a control delay: its delay line is the control port's, in Python"
    ctl = sc.make_controller()
    if ctl is None or isinstance(ctl, ConstantVoltage):
        return None
    what = sc.name or type(ctl).__name__
    if sc.sensor_noise > 0:
        return f"{what}: sensor noise is drawn in Python at each control step (the control port)"
    if not sc.compiled_control:
        return f"{what}: compiled_control=False calls the controller's step from Python"
    if dev.command != "voltage":
        return f"{what}: device {dev.name!r} takes the controller's desired force, set from Python"
    offer = getattr(ctl, "control_law", None)
    if offer is None or offer() is None:
        return f"{what}: {type(ctl).__name__} has no compiled law (controllers/law.py), its step is Python"
    return None


def batchable(sc: Scenario) -> bool:
    """True when ``sc`` can run in a batch (:func:`batch_refusal` says why not)."""
    return batch_refusal(sc) is None


def batch_mismatch(a: Scenario, b: Scenario) -> str | None:
    """The first field batched runs share in which ``a`` and ``b`` differ (None: they may batch
    together, each if :func:`batch_refusal` allows it)."""
    for name in _SHARED:
        if getattr(a, name) != getattr(b, name):
            return name
    return None


def _check(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise BatchError("run_batch needs at least one scenario")
    errors = _refusals(scenarios, alone=False)
    if errors:
        raise next(iter(errors.values()))


def _refusals(scenarios: Sequence[Scenario], alone: bool) -> dict[int, Exception]:
    """The runs of ``scenarios`` that cannot be stepped in this batch, each with its BatchError
    (in run order). ``alone=False``: against scenario 0, stopping at the first (the default's
    error); ``alone=True``: every such run, against the first run that can batch, so that each
    refusal is one run's and the others go on."""
    out: dict[int, Exception] = {}
    ref = None if alone else 0  # the run the others must match (batch_mismatch)
    owners: dict[int, int] = {}
    for i, sc in enumerate(scenarios):
        try:
            why = batch_refusal(sc)  # builds the run's device and controller: may raise itself
        except Exception as exc:  # alone: any set-up error is this run's own failure
            if not alone:
                raise
            out[i] = exc
            continue
        if why is None and ref is None:
            ref = i
        if why is not None:
            out[i] = BatchError(f"scenario {i} ({sc.name or sc.mode}) cannot batch: {why}")
        elif (name := batch_mismatch(scenarios[ref], sc)) is not None:
            out[i] = BatchError(f"scenario {i} differs from scenario {ref} in {name}: batched runs "
                                "share the vehicle and the numerics")
        elif sc.controller is not None and (j := owners.setdefault(id(sc.controller), i)) != i:
            out[i] = BatchError(f"scenarios {j} and {i} share one controller object (its state is "
                                "the run's): build one controller per run")
        if out and not alone:
            break
    return out


@njit(cache=True, parallel=True)
def _step_all(runs, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest, qlim,
              vlim):  # pragma: no cover
    """The fixed-voltage runs ``runs`` (indices on the run axis), all steps, in parallel."""
    bad = np.full(runs.size, -1)
    for j in prange(runs.size):
        i = runs[j]
        bad[j] = segment(0, X.shape[1] - 1, X[i], U[i], Uf[i], W[i], Phi, Gu, Gw0, Gw1, S, kind,
                         st[i], pk, cmd[i], dt, nsub, f_rest, qlim, vlim)
    return bad


def _run_threads(calls, threads: int) -> list:
    """``call()`` of each of ``calls`` on ``threads`` threads (inline for one); results in order."""
    if threads <= 1 or len(calls) <= 1:
        return [c() for c in calls]
    with concurrent.futures.ThreadPoolExecutor(min(threads, len(calls))) as pool:
        return list(pool.map(lambda c: c(), calls))


def run_batch(scenarios: Sequence[Scenario], failed: str = "raise",
              path: str = "prange") -> list[Result | RunFailure | None]:
    """Simulate scenarios of one vehicle together (module docstring); Results in input order.

    Fixed-voltage and controlled runs may be mixed. Wall times are the batch's share per run
    (total / number of runs stepped).

    Parameters
    ----------
    scenarios : sequence of Scenario
        At least one.
    failed : {"raise", "none", "error"}
        What a run that fails gives. ``"raise"`` (default): the first failure raises for the
        whole batch: a run that cannot batch or not with scenario 0 (BatchError), its set-up's
        own exception (e.g. a TrackError: a track too short), or, naming the run, its
        SimulationDiverged or ValueError (a non-finite input). ``"none"``: None in the failed
        run's place (a sweep then runs it alone, for the single run's own error). ``"error"``: a
        :class:`RunFailure` (the run's index and its error) in its place. With ``"none"`` and
        ``"error"`` every failure is one run's: the others finish, each Result bit for bit what a
        batch without the failed runs gives (``tests/test_hostile_surfaces.py``); the runs must
        match the first run that can batch.
    path : {"prange", "vectorized"}
        How the fixed-voltage runs are stepped (:data:`PATHS`); controlled runs take the
        one-call-per-run path either way.
    """
    if failed not in FAILED:
        raise ValueError(f"failed must be one of {', '.join(map(repr, FAILED))}, got {failed!r}")
    if path not in PATHS:
        raise ValueError(f"path must be one of {', '.join(PATHS)}, got {path!r}")
    start = time.perf_counter()
    if failed == "raise":
        _check(scenarios)
        errors: dict[int, Exception] = {}
    elif not scenarios:
        raise BatchError("run_batch needs at least one scenario")
    else:
        errors = _refusals(scenarios, alone=True)
    n = len(scenarios)
    live = [i for i in range(n) if i not in errors]
    if not live:
        return [_failure(i, errors[i], failed) for i in range(n)]
    sc0 = scenarios[live[0]]
    mat = build_matrices(sc0.params, sc0.config, sc0.wheelset_input)
    ss = state_space(mat)
    out = outputs(sc0, ss)
    S = np.ascontiguousarray(mat.damper_jacobian)
    T, dt = sc0.n_steps, sc0.dt
    m = S.shape[1]  # coordinates: 9, or 9 + modes with a bending car body
    t = np.arange(T + 1) * dt
    disc = discretize_foh(ss.A, ss.B, ss.G, dt)
    X, U, Uf = np.zeros((n, T + 1, 2 * m)), np.zeros((n, T + 1, 4)), np.zeros((n, T + 1, 4))
    W = np.zeros((n, T + 1, 16))
    cmds = np.zeros((n, 4))
    rails, devices, ports = _set_up_all(live, scenarios, mat, t, X, U, Uf, W, S, cmds, failed, errors)
    live = [i for i in live if i not in errors]
    if not live:
        return [_failure(i, errors[i], failed) for i in range(n)]
    d0 = devices[live[0]]
    # Rows of runs that failed to set up are never stepped (zeros, in their places).
    states = np.ascontiguousarray(np.stack([devices[i].state if i in devices else np.zeros_like(d0.state)
                                            for i in range(n)]))
    fixed = np.array([i for i in live if i not in ports], dtype=np.int64)
    bad = np.full(n, -1)
    if fixed.size:
        bad[fixed] = _step_fixed(fixed, path, X, U, Uf, W, disc, S, d0, states, cmds, dt)
    for i, (b, nonfinite) in _step_controlled(ports, T, X, U, Uf, W, disc, S, d0, states, out, dt):
        if nonfinite >= 0:
            error = ValueError(f"batched run {i}: {input_error(float(t[nonfinite]))}")
            if failed == "raise":
                raise error
            errors[i] = error
        bad[i] = 0 if nonfinite >= 0 else b
    for i, k in enumerate(bad):
        if k >= 0 and i not in errors:
            error = SimulationDiverged(float(t[k]), X[i, k].copy(), f"batched run {i}: check the track "
                                       "level and parameters")
            if failed == "raise":
                raise error
            errors[i] = error
    for i, dev in devices.items():
        dev.state[...] = states[i]  # each device ends in its run's state, as after a single run
    wall = (time.perf_counter() - start) / len(live)

    def result(i: int, sc: Scenario) -> Result:
        if i in ports:
            ports[i].finish()
            vc, fd = ports[i].voltage_command, ports[i].force_desired
        else:
            vc, fd = np.tile(cmds[i], (T + 1, 1)), np.full((T + 1, 4), np.nan)
        return make_result(sc, ss, S, t, X[i], U[i], Uf[i], W[i], rails[i], devices[i], vc, fd,
                           wall, out)
    return [_failure(i, errors[i], failed) if i in errors else result(i, sc)
            for i, sc in enumerate(scenarios)]


def _set_up_all(live: list[int], scenarios: Sequence[Scenario], mat, t, X, U, Uf, W, S, cmds,
                failed: str, errors: dict[int, Exception]):
    """Each live run's rails, device and (a controlled run's) control port, its rows of the
    stacked arrays filled; a run whose set-up fails goes to ``errors`` (or raises, ``"raise"``)."""
    rails: dict[int, np.ndarray] = {}
    devices: dict[int, Device] = {}
    ports: dict[int, ControlPort] = {}
    for i in live:
        try:
            rails[i], devices[i], port = _set_up(i, scenarios[i], mat, t, X, U, Uf, W, S, cmds)
        except Exception as exc:  # "raise": the error as it is; else this run's own failure
            if failed == "raise":
                raise
            errors[i] = exc
            continue
        if port is not None:
            ports[i] = port
    return rails, devices, ports


def _step_fixed(fixed: np.ndarray, path: str, X, U, Uf, W, disc, S, d0: Device, states, cmds,
                dt: float) -> np.ndarray:
    """Step the fixed-voltage runs ``fixed`` (their rows of the stacked arrays, in place) by
    ``path``; per run the step where it diverged, else -1."""
    if path == "vectorized":
        threads = numba.get_num_threads()
        return step_together(fixed, blocks(fixed.size, threads), X, U, Uf, W, *disc, S, d0.kernel,
                             states, d0.params, cmds, dt, d0.nsub, d0.f_rest, POSITION_LIMIT,
                             RATE_LIMIT, threads)
    return _step_all(fixed, X, U, Uf, W, *disc, S, d0.kernel, states, d0.params, cmds, dt, d0.nsub,
                     d0.f_rest, POSITION_LIMIT, RATE_LIMIT)


def _step_controlled(ports: dict[int, ControlPort], T: int, X, U, Uf, W, disc, S, d0: Device,
                     states, out, dt: float) -> list[tuple[int, tuple[int, int]]]:
    """Each controlled run's whole run, one compiled call per run over the numba threads:
    (run, (step where it diverged or -1, step of a non-finite input or -1)) in ``ports``' order."""
    limits, plant_out = (POSITION_LIMIT, RATE_LIMIT), (out.Co, out.D, out.H, out.Sx)

    def call(i: int):
        dev = (d0.kernel, states[i], d0.params, dt, d0.nsub, d0.f_rest)
        return lambda: controlled_segment(0, T, X[i], U[i], Uf[i], W[i], disc, S, dev, limits,
                                          plant_out, ports[i].compiled)
    controlled = list(ports)
    return list(zip(controlled, _run_threads([call(i) for i in controlled], numba.get_num_threads())))


def _failure(i: int, error: Exception, failed: str) -> RunFailure | None:
    """What a failed run gives in its place: None (``failed="none"``) or its RunFailure."""
    return RunFailure(i, error) if failed == "error" else None


def _set_up(i: int, sc: Scenario, mat, t, X, U, Uf, W, S, cmds) -> tuple[np.ndarray, Device, ControlPort | None]:
    """Run ``i``'s inputs (row i of W), start state (X[i, 0]), device, first force (U[i, 0],
    Uf[i, 0]) and command (cmds[i]) or control port: the single run's own sequence. Returns
    its rail heights, its device and its port (None for a fixed voltage)."""
    m = S.shape[1]
    w1, w1d = wheelset_inputs(sc.profile, t, sc.params.vehicle)
    W[i] = np.hstack([w1, w1d])
    X[i, 0, :m] = static_equilibrium(mat, w1[0])  # as the single-run engine: no start-up jolt
    dev = sc.make_device()
    dev.start(S @ X[i, 0, :m], S @ X[i, 0, m:])
    ctl = sc.make_controller()
    if ctl is None or isinstance(ctl, ConstantVoltage):
        kernel_force(dev.kernel, dev.state, dev.params, S @ X[i, 0, :m], S @ X[i, 0, m:], cmds[i],
                     dev.f_rest, U[i, 0], Uf[i, 0])
        if ctl is not None:
            cmds[i] = dev.saturate(np.asarray(ctl.step(0.0, np.zeros(9), np.zeros(4)), dtype=float))
        return w1, dev, None
    # The single run's own sequence: port (controller reset, records), first force, law.
    port = ControlPort(sc, dev, idle_every=IDLE_EVERY)
    kernel_force(dev.kernel, dev.state, dev.params, S @ X[i, 0, :m], S @ X[i, 0, m:],
                 port.command, dev.f_rest, U[i, 0], Uf[i, 0])
    if port.compiled_loop() is None:  # batch_refusal and the port disagree: a bug
        raise BatchError(f"scenario {i} ({sc.name or sc.mode}): the control port offers no "
                         "compiled loop")
    return w1, dev, port
