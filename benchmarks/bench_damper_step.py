"""The damper integrator whose step is set by accuracy (issue 27 item 3): the opt-in Rosenbrock
scheme (``[damper_integrator] method = "rosenbrock"``, docs/model.md §3.14) against today's RK4.

    python benchmarks/bench_damper_step.py [--duration 10] [--repeats 3] [--tolerances 0.1,0.01,0.001]

Two parts, each figure measured in this one run:

1. **Prescribed deflections** (one damper, the paper set, dt = 5e-4 s, 0.5 s): sines of 1 and 5 Hz
   and a random record, at 0 V, 12 V and a voltage switching 0 ↔ 12 V every 50 ms. The largest
   force error (N) of each scheme against two tight references of the same equations: scipy
   ``solve_ivp(method="Radau", rtol=1e-10)`` on (y, z, u) with the same Hermite deflection, and
   today's RK4 at 5e-6 s sub-steps; the Rosenbrock steps taken per engine step; the energy
   ∮F dx (J) the damper dissipates over the last whole cycle of each sine.
2. **The vehicle** (analytic engine, FRA class 6 at the paper level, seed 1, 200 km/h): Passive
   On and the comfort LQG (``semiactive-comfort``): the process CPU time of ``simulate`` (median
   of ``--repeats``; CPU, not wall, time: this machine is shared) and its ratio to today's scheme
   at its default 5e-5 s sub-steps, the damper kernels' own CPU time replayed alone on the run's
   deflections, and the largest relative change of Table 3's RMS values and of every other
   metric of the run (the comfort indices, …) against the tight reference: today's RK4 with
   5e-6 s sub-steps.

Prints its figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from railmr_mj import numba_cache

numba_cache.configure()  # before the modules with kernels are imported (railmr_mj/numba_cache.py)

from railmr_mj.model.mr_damper import pack_params, spencer_replay  # noqa: E402
from railmr_mj.model.params import DamperIntegratorParams, default_params  # noqa: E402
from railmr_mj.sim.devices import kernel_advance, kernel_force  # noqa: E402
from railmr_mj.sim.runspec import RunSpec  # noqa: E402
from railmr_mj.sim.simulate import simulate  # noqa: E402

DT = 5e-4  # s, the engine step
TIGHT_SUBSTEP = 5e-6  # s, the reference RK4 sub-step


# --------------------------------------------------------------------------------------------
# 1. Prescribed deflections
# --------------------------------------------------------------------------------------------

def motions(duration: float) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Deflection x (m), its rate (m/s) at the samples, and the period (s; 0: not periodic)."""
    t = np.arange(int(round(duration / DT)) + 1) * DT
    out = {}
    for f, X in ((1.0, 0.01), (5.0, 0.004)):
        w = 2 * math.pi * f
        out[f"sine {f:g} Hz"] = (X * np.sin(w * t), X * w * np.cos(w * t), 1.0 / f)
    rng = np.random.default_rng(7)  # a band-limited random rate (≈ 0–20 Hz), 0.02 m/s RMS
    n = t.size + 400
    white = rng.standard_normal(n)
    kernel = np.exp(-0.5 * (np.arange(-200, 201) * DT / 0.004) ** 2)
    rate = np.convolve(white, kernel / np.sqrt(np.sum(kernel ** 2)), mode="same")[200:200 + t.size] * 0.02
    x = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * DT)])
    out["random"] = (x, rate, 0.0)
    return out


def voltages(n: int) -> dict[str, np.ndarray]:
    t = np.arange(n) * DT
    return {"0 V": np.zeros(n), "12 V": np.full(n, 12.0),
            "switching": np.where((t // 0.05) % 2 == 0, 0.0, 12.0)}


def kernel_forces(pk: np.ndarray, x: np.ndarray, xd: np.ndarray, v: np.ndarray, nsub: int) -> np.ndarray:
    """Force (N) of one damper at the samples, the command v[k] held over step k (V)."""
    y, z, u = np.array([x[0]]), np.zeros(1), np.array([v[0]])
    F = np.empty(x.size)
    for k in range(x.size - 1):  # one replay per held command: v changes between samples
        F[k] = spencer_replay(y, z, u, pk, x[k:k + 2, None], xd[k:k + 2, None], v[k:k + 1], DT, nsub)[0, 0]
    F[-1] = spencer_replay(y, z, u, pk, x[-1:, None], xd[-1:, None], v[-1:], DT, nsub)[0, 0]
    return F


def radau_forces(x: np.ndarray, xd: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The same equations (Eqs. 10–14 in y, z, u) through scipy Radau, rtol 1e-10, along the
    same cubic Hermite deflection; v[k] held over step k."""
    p = default_params().mr_damper
    t = np.arange(x.size) * DT
    spline = CubicHermiteSpline(t, x, xd)
    rate = spline.derivative()

    def rhs(tt, s):
        y, z, u = s
        k = min(int(tt / DT), x.size - 2)
        a, c0, c1 = p.alpha_a + p.alpha_b * u, p.c0a + p.c0b * u, p.c1a + p.c1b * u
        xt, xdt = spline(tt), rate(tt)
        yd = (a * z + c0 * xdt + p.k0 * (xt - y)) / (c0 + c1)
        w = xdt - yd
        zd = -p.gamma * abs(w) * z * abs(z) - p.beta * w * z * z + p.A * w
        return [yd, zd, -p.eta * (u - v[k])]

    sol = solve_ivp(rhs, (0.0, t[-1]), [x[0], 0.0, v[0]], method="Radau", rtol=1e-10,
                    atol=[1e-13, 1e-13, 1e-11], t_eval=t, max_step=DT)
    y, z, u = sol.y
    a, c0, c1 = p.alpha_a + p.alpha_b * u, p.c0a + p.c0b * u, p.c1a + p.c1b * u
    return c1 * (a * z + c0 * xd + p.k0 * (x - y)) / (c0 + c1) + p.k1 * (x - p.x0)


def cycle_energy(F: np.ndarray, x: np.ndarray, period: float) -> float:
    """∮F dx (J) over the last whole cycle (trapezoidal); > 0: the damper dissipates."""
    n = int(round(period / DT))
    f, d = F[-n - 1:], np.diff(x[-n - 1:])
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * d))


def prescribed(tolerances: list[float], duration: float) -> None:
    p = default_params().mr_damper
    rk4 = pack_params(p)
    schemes = [("rk4 5e-5 s", rk4, 10)] + [
        (f"ros {tol:g} N", pack_params(p, DamperIntegratorParams("rosenbrock", tol)), 1) for tol in tolerances]
    print(f"1. Prescribed deflections, one damper (paper set), dt = {DT:g} s, {duration:g} s: largest force "
          f"error (N) against Radau rtol 1e-10 / against RK4 at {TIGHT_SUBSTEP:g} s; ∮F dx (J) of the last cycle")
    print(f"   {'motion':<11} {'voltage':<10} {'peak N':>7} {'Radau vs tight':>14}  "
          + "  ".join(f"{name:>21}" for name, _, _ in schemes))
    for mname, (x, xd, period) in motions(duration).items():
        for vname, v in voltages(x.size).items():
            tight = kernel_forces(rk4, x, xd, v, int(round(DT / TIGHT_SUBSTEP)))
            radau = radau_forces(x, xd, v)
            cells = []
            for name, pk, nsub in schemes:
                F = kernel_forces(pk, x, xd, v, nsub)
                cell = f"{np.max(np.abs(F - radau)):.1e}/{np.max(np.abs(F - tight)):.1e}"
                if period:
                    cell += f" {cycle_energy(F, x, period):+.2f}"
                cells.append(f"{cell:>21}")
            print(f"   {mname:<11} {vname:<10} {np.max(np.abs(tight)):7.0f} {np.max(np.abs(radau - tight)):14.1e}  "
                  + "  ".join(cells), flush=True)


# --------------------------------------------------------------------------------------------
# 2. The vehicle
# --------------------------------------------------------------------------------------------

@njit(cache=True)
def _device_replay(kind, st, pk, x, xd, cmd, dt, nsub, f_rest, U, Uf):  # pragma: no cover
    for k in range(x.shape[0] - 1):
        kernel_advance(kind, st, pk, x[k], xd[k], x[k + 1], xd[k + 1], cmd[k], dt, nsub)
        kernel_force(kind, st, pk, x[k + 1], xd[k + 1], cmd[k], f_rest, U[k + 1], Uf[k + 1])


def device_time(sc, res) -> float:
    """CPU time (s) of the run's damper kernels alone on its recorded deflections (the second
    of two replays: the first may compile)."""
    dev = sc.make_device()
    x, xd = np.ascontiguousarray(res.deflection), np.ascontiguousarray(res.deflection_rate)
    cmd = np.ascontiguousarray(res.voltage_command)
    U, Uf = np.zeros_like(x), np.zeros_like(x)
    for _ in range(2):
        dev.start(x[0], xd[0])
        t0 = time.process_time()
        _device_replay(dev.kernel, dev.state, dev.params, x, xd, cmd, sc.dt, dev.nsub, dev.f_rest, U, Uf)
        cpu = time.process_time() - t0
    return cpu


def scenario(mode: str, duration: float, params_file: str | None, substep: float):
    sc = RunSpec(mode=mode, track="fra6", duration=duration, seed=1, speed_kmh=200.0,
                 params=params_file).scenario()
    return dataclasses.replace(sc, damper_substep=substep)


def vehicle(tolerances: list[float], duration: float, repeats: int, tmp: Path, modes: list[str]) -> None:
    files: list[tuple[str, str | None, float]] = [("rk4 5e-5 s (today)", None, 5e-5),
                                                  ("rk4 5e-4 s", None, 5e-4)]
    for tol in tolerances:
        f = tmp / f"ros_{tol:g}.toml"
        f.write_text(f'[damper_integrator]\nmethod = "rosenbrock"\ntolerance = {tol!r}\n')
        files.append((f"rosenbrock {tol:g} N", str(f), 5e-5))
    print(f"\n2. The vehicle: analytic, {duration:g} s, FRA class 6, seed 1, 200 km/h; CPU time median of "
          f"{repeats} (CPU s); largest relative change against RK4 at {TIGHT_SUBSTEP:g} s")
    for mode in modes:
        ref_sc = scenario(mode, duration, None, TIGHT_SUBSTEP)
        ref = simulate(ref_sc, engine="analytic")
        t_start = min(1.0, 0.5 * duration)
        ref_m = ref.metrics(t_start)
        keys = [k for k, val in ref_m.items() if math.isfinite(val) and val != 0.0]
        table3 = [k for k in ref.rms(t_start) if k in keys]  # Table 3's RMS values
        base_cpu = None
        print(f"   {mode}: {len(table3)} Table 3 RMS values, {len(keys) - len(table3)} other metrics "
              "(comfort indices, …)")
        print(f"     {'scheme':<22} {'CPU s':>6} {'× real':>7} {'speed-up':>8} {'device s':>8} "
              f"{'Table 3: max rel change':>24} {'others: max rel change':>24}")
        for name, params_file, substep in files:
            sc = scenario(mode, duration, params_file, substep)
            res = simulate(sc, engine="analytic")  # warm-up (compilation, caches)
            cpus = []
            for _ in range(repeats):
                t0 = time.process_time()
                res = simulate(sc, engine="analytic")
                cpus.append(time.process_time() - t0)
            cpu = statistics.median(cpus)
            base_cpu = cpu if base_cpu is None else base_cpu
            m = res.metrics(t_start)
            rel = {k: abs(m[k] - ref_m[k]) / abs(ref_m[k]) for k in keys}
            t3 = max(table3, key=rel.get)
            other = max((k for k in keys if k not in table3), key=rel.get)
            print(f"     {name:<22} {cpu:6.3f} {duration / cpu:7.1f} {base_cpu / cpu:8.2f} "
                  f"{device_time(sc, res):8.3f} {rel[t3]:9.1e} {t3:<8} {rel[other]:9.1e} {other}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s of each vehicle run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tolerances", default="0.1,0.01,0.001", help="Rosenbrock tolerances (N)")
    ap.add_argument("--modes", default="passive-on,semiactive-comfort")
    ap.add_argument("--skip-prescribed", action="store_true")
    args = ap.parse_args()
    tolerances = [float(s) for s in args.tolerances.split(",")]
    if not args.skip_prescribed:
        prescribed(tolerances, 0.5)
    with tempfile.TemporaryDirectory() as tmp:
        vehicle(tolerances, args.duration, args.repeats, Path(tmp), args.modes.split(","))


if __name__ == "__main__":
    main()
