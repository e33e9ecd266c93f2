"""Convergence study of the MuJoCo chain that discretises the flexible car body (docs/model.md §9).

The MuJoCo engine does not use the beam's mode shapes: it cuts the car body into N rigid
segments joined by hinges with rotational springs EI/ℓ (railmr_mj/sim/mujoco/builder.py). This
script measures how its bending frequencies approach the beam's as N grows:

1. free–free: the example car body (examples/flexible_car_body.toml, made an exact uniform beam:
   Icy = mc·L²/12) on a suspension a million times softer than the paper's, against the closed
   form f_k = (β_kL)²/(2πL²)·√(EI/ρA); the observed order p from successive N;
2. on its suspension: the example vehicle as it is, against the analytic engine's undamped
   frequencies of the same vehicle description with 3 modes (and with 6, to show that the
   analytic side's modal truncation is below the chain's error);
3. the chain's highest frequency against RK4's stability limit 2.83/dt at the default step;
4. RK4's worst amplification max|R(λ·dt)| over the chain's damped eigenvalues, for several ζ
   and steps (> 1: the run blows up). The hinge dampers are stiffness-proportional, so the top
   mode's damping grows like ζ·N² and bounds N (railmr_mj/sim/mujoco/builder.py BEAM_SEGMENTS).

Run: `.venv/bin/python benchmarks/bench_flexible_convergence.py` (a few seconds).
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.linalg as sl

from railmr_mj.model import analytic, beam
from railmr_mj.model.params import load_params
from railmr_mj.model.vehicle_paper import paper_vehicle
from railmr_mj.sim.mujoco.builder import BEAM_SEGMENTS, TIMESTEP, spec_from_vehicle
from railmr_mj.sim.mujoco.linearize import free_frequencies, free_matrices

EXAMPLE = "examples/flexible_car_body.toml"
SEGMENTS = (3, 5, 7, 9, 11, 15, 21, 31)
RIGID = 9  # the rigid coordinates come first in both engines' frequency lists (lowest)
SOFT = 1e-6  # suspension stiffness factor of the free–free case
RK4_LIMIT = 2.83  # |λ|·dt of RK4's stability boundary on the imaginary axis (2√2)
ZETAS = (0.0, 0.02, 0.05, 0.1)
STEPS = (5e-4, 1e-3)


def rk4_amplification(p, segments: int, dt: float) -> float:
    """max |R(λ·dt)| of RK4 (R(z) = 1 + z + z²/2 + z³/6 + z⁴/24) over the chain's eigenvalues."""
    v = paper_vehicle(p)
    model = spec_from_vehicle(v, beam_segments=segments).compile()
    M, C, K = free_matrices(model, tuple(d.joint for d in v.driven_dofs))
    n = len(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    z = np.linalg.eigvals(A) * dt
    return float(np.max(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)))


def soft_uniform(path: str = EXAMPLE):
    """The example's parameters as an exact uniform beam on a very soft suspension."""
    p = load_params(path)
    v, f = p.vehicle, p.flexible_car_body
    L = f.beam_length(p.geometry)
    return p.replace("vehicle", Icy=v.mc * L**2 / 12, ksz=v.ksz * SOFT, ksx=v.ksx * SOFT,
                     ksy=v.ksy * SOFT, kpz=v.kpz * SOFT, kpx=v.kpx * SOFT, kpy=v.kpy * SOFT)


def closed_form(p, modes: int) -> np.ndarray:
    f = p.flexible_car_body
    L, rho_a = f.beam_length(p.geometry), f.beam_mass_per_length(p.vehicle, p.geometry)
    return np.array([beam.frequency_hz(k, L, rho_a, f.EI) for k in range(1, modes + 1)])


def analytic_bending(p, modes: int) -> np.ndarray:
    """The analytic engine's undamped frequencies above the nine rigid ones (Hz)."""
    mat = analytic.assemble(paper_vehicle(p.replace("flexible_car_body", modes=modes)))
    lam = sl.eigh(mat.K, mat.M, eigvals_only=True)
    return np.sort(np.sqrt(np.clip(lam, 0, None)))[RIGID:] / (2 * np.pi)


def chain_bending(p, segments: int, modes: int) -> np.ndarray:
    """The chain's frequencies above the nine rigid ones (Hz), NaN where it has fewer."""
    fr = free_frequencies(paper_vehicle(p), segments)[RIGID:RIGID + modes]
    return np.concatenate([fr, np.full(modes - len(fr), np.nan)])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=3, help="bending modes compared")
    args = ap.parse_args()
    n = args.modes

    p = soft_uniform()
    exact = closed_form(p, n)
    print(f"1. free-free (suspension x{SOFT:g}): closed form f = "
          + ", ".join(f"{x:.4f}" for x in exact) + " Hz")
    print("   N   " + "".join(f"  err f{k} (%)" for k in range(1, n + 1)) + "   order p (f1)")
    prev = None
    for N in SEGMENTS:
        fr = chain_bending(p, N, n)
        err = (fr - exact) / exact
        order = "" if prev is None else f"{np.log(abs(prev[1] / err[0])) / np.log(N / prev[0]):8.2f}"
        print(f"  {N:3d} " + "".join(f"  {100 * e:+10.4f}" for e in err) + f"   {order}")
        prev = (N, err[0])
    an = analytic_bending(p, n)[:n]
    print("   analytic (modal, same description): "
          + ", ".join(f"{100 * (a - e) / e:+.4f} %" for a, e in zip(an, exact)))

    q = load_params(EXAMPLE)
    ref3, ref6 = analytic_bending(q, 3)[:n], analytic_bending(q, 6)[:n]
    print(f"\n2. on its suspension ({EXAMPLE}): analytic, 3 modes: "
          + ", ".join(f"{x:.4f}" for x in ref3) + " Hz; 6 modes: "
          + ", ".join(f"{x:.4f}" for x in ref6) + " Hz")
    print("   N   " + "".join(f"  chain-analytic f{k} (%)" for k in range(1, n + 1)))
    for N in SEGMENTS:
        fr = chain_bending(q, N, n)
        print(f"  {N:3d} " + "".join(f"  {100 * (a - b) / b:+21.4f}" for a, b in zip(fr, ref3)))

    print(f"\n3. highest chain frequency vs RK4's limit at dt = {TIMESTEP:g} s "
          f"({RK4_LIMIT / TIMESTEP / (2 * np.pi):.0f} Hz):")
    for N in SEGMENTS:
        top = free_frequencies(paper_vehicle(q), N)[-1]
        print(f"  {N:3d}  {top:8.1f} Hz  |λ|·dt = {2 * np.pi * top * TIMESTEP:.2f}"
              + ("   <- default" if N == BEAM_SEGMENTS else ""))

    print("\n4. RK4 amplification max|R(λ·dt)| of the damped chain (> 1: unstable), "
          + ", ".join(f"dt = {dt:g} s" for dt in STEPS) + ":")
    print("   N  " + "".join(f"   ζ = {z:<13g}" for z in ZETAS))
    for N in (7, 9, 11, 13, 15):
        cells = []
        for z in ZETAS:
            qz = q.replace("flexible_car_body", damping_ratio=z)
            cells.append("/".join(f"{rk4_amplification(qz, N, dt):.4g}" for dt in STEPS))
        print(f"  {N:3d} " + "".join(f"  {c:<17s}" for c in cells)
              + ("   <- default" if N == BEAM_SEGMENTS else ""))


if __name__ == "__main__":
    main()
