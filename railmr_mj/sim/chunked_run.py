"""A long analytic run stepped in chunks: memory set by the chunk, not by the run's duration.

One job: the run of ``engines/analytic.py`` (vertical model, fixed-voltage modes) as a
sequence of pieces of its :class:`~railmr_mj.sim.scenario.Result`, each chunk's arrays freed
before the next is stepped. The engine's own loop (``analytic.control_loop``, the compiled
``segment``) steps each chunk from the state, damper forces and voltages the previous chunk
ended with, and the damper device and the control port carry their state in place, so the
states, forces and voltages are the single call's bit for bit (``tests/test_long_run.py``);
the track input of a chunk is the profile evaluated at that chunk's times (the same products
k·dt). The outputs (q̈, passenger points) are the same products on each chunk's rows.

Scope (docs/performance.md, "Long runs"): the analytic engine, the vertical model (rigid or
bending car body), the modes that hold a fixed voltage or none (``passive``, ``passive-off``,
``passive-on``), no control delay. Controlled modes, the full vehicle and MuJoCo keep the
whole-array run (:func:`refusal` says why a scenario is not chunked).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Iterator, NamedTuple

import numpy as np

from railmr_mj.model.analytic import build_matrices, state_space, static_equilibrium
from railmr_mj.model.track import wheelset_inputs
from railmr_mj.sim.control_port import ControlPort, progress_bar
from railmr_mj.sim.devices import kernel_force
from railmr_mj.sim.engines import analytic
from railmr_mj.sim.scenario import Result, Scenario

__all__ = ["CHUNK_SECONDS", "CHUNK_MODES", "Chunk", "refusal", "chunk_steps", "chunks"]

CHUNK_SECONDS = 10.0
"""Default simulated time per chunk (s): 20 000 steps at dt = 5e-4 s, about 10 MB of arrays."""

CHUNK_MODES = ("passive", "passive-off", "passive-on")
"""The Scenario modes a chunked run steps (no controller, or a fixed voltage)."""



class Chunk(NamedTuple):
    """One piece of a chunked run: ``result`` holds rows ``row0`` … ``row0 + len(result.t) − 1``
    of the whole run's Result (each row in exactly one chunk; the last chunk ends at t = T·dt);
    ``engine_time`` is the wall time (s) the engine has spent so far, outputs included."""

    row0: int
    result: Result
    engine_time: float


def refusal(sc: Scenario, engine: str) -> str:
    """Why ``sc`` on ``engine`` cannot run in chunks ("" when it can)."""
    if engine != "analytic":
        return f"chunked runs are analytic-engine runs (not {engine})"
    if sc.model != "vertical":
        return f"chunked runs are of the vertical model (not {sc.model})"
    if sc.mode not in CHUNK_MODES:
        return f"chunked runs hold a fixed voltage or none ({', '.join(CHUNK_MODES)}), not mode {sc.mode}"
    if sc.control_delay > 0:
        return "chunked runs have no control delay"
    return ""


def _every(sc: Scenario) -> int:
    """Engine steps per control step of the whole run (ControlPort's ``every``)."""
    controller = sc.make_controller()
    return analytic.IDLE_EVERY if controller is None else sc.control_every(controller)


def chunk_steps(sc: Scenario, seconds: float = CHUNK_SECONDS) -> int:
    """Engine steps per chunk: ``seconds`` rounded to a whole number of control steps (at
    least one), so that every chunk starts on a control step of the whole run."""
    every = _every(sc)
    return max(every, int(round(seconds / sc.dt)) // every * every)


def _rows(res: Result, rows: int) -> Result:
    """``res`` cut to its first ``rows`` rows."""
    cut = {f.name: getattr(res, f.name)[:rows] for f in dataclasses.fields(res)
           if isinstance(getattr(res, f.name), np.ndarray)}
    return dataclasses.replace(res, **cut)


def chunks(sc: Scenario, seconds: float = CHUNK_SECONDS, progress: bool = False) -> Iterator[Chunk]:
    """The run of ``sc`` on the analytic engine, chunk by chunk (:class:`Chunk`).

    Raises ValueError (:func:`refusal`) for a scenario this does not step, and
    :class:`~railmr_mj.sim.scenario.SimulationDiverged` as the whole run does.
    """
    why = refusal(sc, "analytic")
    if why:
        raise ValueError(why)
    start = time.perf_counter()
    p = sc.params
    mat = build_matrices(p, sc.config, sc.wheelset_input)
    ss = state_space(mat)
    out = analytic.outputs(sc, ss)
    S = np.ascontiguousarray(mat.damper_jacobian)
    n = S.shape[1]
    T, dt = sc.n_steps, sc.dt
    size = min(chunk_steps(sc, seconds), T)
    disc = analytic.discretize_foh(ss.A, ss.B, ss.G, dt)
    dev = sc.make_device()
    # The port's records are one chunk long; its controller is the whole run's (the same
    # control step: checked, since a fixed voltage's hold depends on the run's length).
    port = ControlPort(dataclasses.replace(sc, duration=size * dt), dev, idle_every=analytic.IDLE_EVERY)
    if port.every != _every(sc):
        raise ValueError(f"a chunk of {size} steps changes the control step ({port.every} against "
                         f"{_every(sc)} steps): use longer chunks")
    x0 = u0 = uf0 = None
    bar = progress_bar(sc, "analytic", progress)
    engine = 0.0
    for k0 in range(0, T, size):
        c = min(size, T - k0)
        t = np.arange(k0, k0 + c + 1) * dt  # the whole run's t[k0 : k0 + c + 1], bit for bit
        w1, w1d = wheelset_inputs(sc.profile, t, p.vehicle)
        W = np.ascontiguousarray(np.hstack([w1, w1d]))
        X = np.zeros((c + 1, 2 * n))
        U = np.zeros((c + 1, 4))
        Uf = np.zeros((c + 1, 4))
        if k0 == 0:  # analytic.run's start: static equilibrium, the device's rest force
            X[0, :n] = static_equilibrium(mat, w1[0])
            dev.start(S @ X[0, :n], S @ X[0, n:])
            kernel_force(dev.kernel, dev.state, dev.params, S @ X[0, :n], S @ X[0, n:],
                         port.command, dev.f_rest, U[0], Uf[0])
        else:
            X[0], U[0], Uf[0] = x0, u0, uf0
        port.voltage_command[:] = 0.0
        port.force_desired[:] = np.nan
        piece = dataclasses.replace(sc, duration=c * dt)
        analytic.control_loop(piece, out, S, t, X, U, Uf, W, disc, dev, port, False)
        x0, u0, uf0 = X[c].copy(), U[c].copy(), Uf[c].copy()  # before make_result reuses X
        last = k0 + c == T
        vc, fd = port.voltage_command[:c + 1].copy(), port.force_desired[:c + 1].copy()
        if last:  # ControlPort.finish on the whole run's last row
            vc[c] = port.v
            fd[c] = fd[c - 1]
        res = analytic.make_result(piece, ss, S, t, X, U, Uf, W, w1, dev, vc, fd, 0.0, out)
        res.meta["n_steps"] = T
        engine = time.perf_counter() - start
        res.wall_time = engine
        bar.update(c * dt)
        yield Chunk(k0, res if last else _rows(res, c), engine)
        start = time.perf_counter() - engine  # the consumer's time is not the engine's
    bar.close()
