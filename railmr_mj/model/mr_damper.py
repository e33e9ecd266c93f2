"""Spencer (Bouc–Wen) MR damper, Equations 10–14 of Liao & Wang (2003), for N dampers at once.

Per damper the state is ``y`` (m, internal displacement), ``z`` (m, Bouc–Wen evolutionary
variable) and ``u`` (V, filtered voltage); ``x`` (m) is the damper deflection, ``ẋ`` (m/s) its
rate and ``v`` (V) the commanded voltage::

    f  = c1·ẏ + k1·(x − x0)                                            (10)
    ż  = −γ·|ẋ − ẏ|·z·|z|ⁿ⁻¹ − β·(ẋ − ẏ)·|z|ⁿ + A·(ẋ − ẏ)                (11)
    ẏ  = [α·z + c0·ẋ + k0·(x − y)] / (c0 + c1)                          (12)
    α = αa + αb·u,  c1 = c1a + c1b·u,  c0 = c0a + c0b·u                 (13)
    u̇  = −η·(u − v)                                                     (14)

Integration scheme (``spencer_advance``)
----------------------------------------
The model is stiff for two different reasons, and each is removed separately:

1. **Bouc–Wen saturation** (rates up to ≈ 9e4·|ẋ − ẏ| s⁻¹, i.e. ~1e5 s⁻¹ at 1 m/s). Equation 11
   is rate independent: with the relative displacement r = x − y, dz/dr depends on z and on the
   direction of motion only. For n = 2 it has a closed form (tanh / linear / tan branches), so z is
   never integrated: it is mapped exactly from its value at the start of a piece by the travel
   Δr of that piece (``_bw_map``). |z| can never overshoot (A/(β+γ))^(1/n).
2. **The pre-yield x–y link** (≈ 1.5e-4 s at 12 V). What is left is one scalar ODE per damper,
   ṙ = W(t, r) = [c1·ẋ − α·z(r) − k0·r]/(c0 + c1), with real eigenvalue
   −λ, λ = (α·dz/dr + k0)/(c0 + c1) ≤ (α·S + k0)/(c0 + c1), S = A·max(1, 2γ/(β+γ)).
   It is integrated by classical RK4 with h·λ_max ≤ 1 enforced (RK4 is stable to 2.78), so any
   ``nsub`` is raised to a stable count automatically: stable for any dt.

A velocity reversal (ẋ − ẏ changing sign) inside a sub-step would break the one-direction map,
so such a sub-step is split at the reversal (linear estimate of its instant). The voltage filter
is integrated exactly: u(t) = v + (u0 − v)·e^(−η t) with v held, and enters every stage at its own
time (u is snapped to v once within 1e-9 V, to keep u − v out of slow denormal arithmetic).
The deflection inside the step is the cubic Hermite through (x0, ẋ0), (x1, ẋ1); only its rate is
used, and its integral over the step is exactly x1 − x0, so y = x1 − r is consistent.

An RK4 piece is a serial chain of four tanh calls and divisions. The dampers are independent, so
when they all have the same sub-step count (always, at the default settings) their stages are
evaluated side by side (``_advance_together``) and the CPU overlaps the chains. Each damper's
arithmetic and its order are those of the damper-by-damper loop (``_advance_each``): the two
agree bit for bit (tested).

Measured (tests/test_mr_damper.py; x = 0.01·sin(4πt), 0.02·sin(40t) and 0.025·sin(40t) m at 0 and
12 V, dt = 1e-3 s): the maximum force error falls ≈ 16× per halving of the sub-step (4th order);
with the default 5e-5 s sub-steps it is ≤ 8e-7 of the peak force against scipy Radau
(rtol 1e-10), and that residue is the Hermite interpolation of the input, not the integrator.
At 12 V any requested count is raised to ≥ 7 sub-steps per millisecond.

Only n = 2 (the paper's value, Spencer et al. 1997) has the closed form; ``pack_params`` rejects
other exponents.

Polynomial laws (docs/model.md §3.13): a packed vector longer than ``PK_ORDER`` carries the
quadratic and cubic terms of Eq. 13 (``POLY_ORDER``), c0 = c0a + c0b·u + c0c·u² + c0d·u³ and so
on (``_law``); the 14-entry vector of ``pack_params`` evaluates the linear law with exactly the
arithmetic it always had (the branch is not taken), so every existing number is unchanged.

Opt-in: a step set by accuracy (``[damper_integrator] method = "rosenbrock"``, docs/model.md §3.14)
--------------------------------------------------------------------------------------------------
The same scalar ODE in r (z still mapped exactly) through the L-stable Rosenbrock 2(3) pair of
Shampine & Reichelt (1997; MATLAB's ode23s) with the analytic Jacobian ∂W/∂r = −(α·dz/dr + k0)/
(c0 + c1), dz/dr = A − b·z², and the analytic ∂W/∂t (``_ros_step``). It is stable at any step, so
each step is the one its error estimate allows: the estimated local force error c1·|∂W/∂r|·e_r of
every step is at most the tolerance (N), packed after ``PK_ORDER`` and zero polynomial terms
(``pack_params``; the linear law only: a polynomial set's ``[damper_model]`` refuses the option). A reversal
inside a step whose one-direction map error would exceed the tolerance ends the step at the
reversal. ``spencer_advance_rows`` keeps each damper's proposed step in a fourth state row between
engine steps. The default (no integrator packed) is the RK4 scheme above, its arithmetic unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from railmr_mj.model.params import ROSENBROCK_METHOD, DamperIntegratorParams, MRDamperParams

__all__ = ["pack_params", "spencer_force", "spencer_advance", "spencer_replay", "SpencerDampers", "PK_ORDER",
           "POLY_ORDER", "rest_force", "substep_count", "spencer_advance_rows", "PK_INTEGRATOR", "PK_TOLERANCE",
           "ROSENBROCK"]

# Order of the packed parameter vector used by the kernels (units as in MRDamperParams).
PK_ORDER = ("c0a", "c0b", "k0", "c1a", "c1b", "k1", "x0", "alpha_a", "alpha_b",
            "gamma", "beta", "A", "n", "eta")
# The optional polynomial terms of Eq. 13 packed after PK_ORDER (``dampers/spencer_laws.py``):
# per law its u² and u³ coefficients (N·s/(m·V²), N·s/(m·V³); N/(m·V²), N/(m·V³) for α).
POLY_ORDER = ("c0c", "c0d", "c1c", "c1d", "alpha_c", "alpha_d")
_POLY = len(PK_ORDER)  # index of the first polynomial term
# The packed vector of the opt-in scheme: PK_ORDER, POLY_ORDER (zeros: the linear law, which a
# vector that carries them evaluates bit for bit as the 14-entry one), the integrator code and its
# tolerance. After the polynomial terms, so that ``_law`` reads those where it always does.
PK_INTEGRATOR = len(PK_ORDER) + len(POLY_ORDER)  # index of the integrator code (absent: RK4)
PK_TOLERANCE = PK_INTEGRATOR + 1  # index of the tolerance (N)
ROSENBROCK = 1.0  # integrator code of the Rosenbrock 2(3) scheme
_ROS_D = 1.0 / (2.0 + math.sqrt(2.0))  # γ of the L-stable second-order formula (Shampine–Reichelt)
_ROS_E32 = 6.0 + math.sqrt(2.0)
_ROS_MAX_TRIES = 200  # steps (accepted or not) per damper and engine step before one is forced


def pack_params(p: MRDamperParams, integrator: DamperIntegratorParams | None = None) -> np.ndarray:
    """Pack the damper parameters into the float64 vector the kernels read.

    Parameters
    ----------
    p : MRDamperParams
        Table 1 values (SI).
    integrator : DamperIntegratorParams, optional
        ``[damper_integrator]``; None or method ``rk4`` (the default) packs today's 14 values,
        so the RK4 path and its numbers are those of before the option existed.

    Returns
    -------
    np.ndarray
        Shape (14,), in the order of ``PK_ORDER``: c0a (N·s/m), c0b (N·s/(m·V)), k0 (N/m),
        c1a (N·s/m), c1b (N·s/(m·V)), k1 (N/m), x0 (m), alpha_a (N/m), alpha_b (N/(m·V)),
        gamma (m⁻²), beta (m⁻²), A (-), n (-), eta (s⁻¹); with method ``rosenbrock`` shape
        (22,): then the six ``POLY_ORDER`` terms at 0 (the linear law), ``ROSENBROCK`` and the
        tolerance (N) at ``PK_INTEGRATOR``, ``PK_TOLERANCE``.

    Raises
    ------
    ValueError
        n ≠ 2 (no closed-form Bouc–Wen map), or γ < 0 or β + γ ≤ 0 (z would be unbounded).
    """
    if p.n != 2.0:
        raise ValueError(f"mr_damper.n must be 2 (closed-form Bouc–Wen map), got {p.n!r}")
    if p.gamma < 0.0 or p.beta + p.gamma <= 0.0:
        raise ValueError(
            f"mr_damper needs gamma >= 0 and beta + gamma > 0 for a bounded z, "
            f"got gamma={p.gamma!r}, beta={p.beta!r}"
        )
    values = [float(getattr(p, name)) for name in PK_ORDER]
    if integrator is not None and integrator.method == ROSENBROCK_METHOD:
        values += [0.0] * len(POLY_ORDER) + [ROSENBROCK, float(integrator.tolerance)]
    return np.array(values, dtype=np.float64)


def rest_force(p: MRDamperParams) -> float:
    """Force (N) of a damper at rest, −k1·x0 (Eq. 10 with ẏ = 0, x = y). The preload k1·x0
    belongs to the static equilibrium, like gravity: the engines apply f − rest_force."""
    return -p.k1 * p.x0


def substep_count(dt: float, max_substep: float) -> int:
    """Sub-steps per engine step dt (s) so that none exceeds max_substep (s)."""
    return max(1, int(math.ceil(dt / max_substep - 1e-9)))


@njit(cache=True)
def _bw_constants(A: float, beta: float, gamma: float) -> tuple:
    """(β − γ, a₋, k₋, a₊, k₊) of ``_bw_map``: a = √(A/|b|), k = √(A·|b|) for the unloading
    (b = β − γ; 0, 0 when it is 0) and loading (b = β + γ) branches, computed once per step."""
    bm = beta - gamma
    am, km = (math.sqrt(A / abs(bm)), math.sqrt(A * abs(bm))) if bm != 0.0 else (0.0, 0.0)
    bp = beta + gamma
    return bm, am, km, math.sqrt(A / bp), math.sqrt(A * bp)


@njit(cache=True, inline="always")
def _bw_map(z0: float, dr: float, A: float, bw: tuple) -> float:
    """Exact z after a monotone relative travel ``dr`` (m) from ``z0`` (m), Eq. 11 with n = 2.

    With s = sgn(dr), w = s·z and ρ = |dr| ≥ 0, Eq. 11 becomes dw/dρ = A − b·w² with
    b = β + γ while w > 0 (loading) and b = β − γ while w < 0 (unloading). For b > 0 the
    solution w = a·tanh(kρ + atanh(w0/a)), a = √(A/b), k = √(A·b), is evaluated by the tanh
    addition formula, w = a·(w0 + a·t)/(a + w0·t) with t = tanh(kρ): one tanh, no atanh, and the
    same expression covers w0 > a (the coth branch). ``bw`` = ``_bw_constants(A, β, γ)``.
    """
    if dr == 0.0:
        return z0
    bm, am, km, ap, kp = bw
    s = 1.0 if dr > 0.0 else -1.0
    w = s * z0
    rho = abs(dr)
    if w < 0.0:
        if bm == 0.0:  # the paper's γ = β: unloading is linear, dw/dρ = A
            rho0 = -w / A
            if rho <= rho0:
                return s * (w + A * rho)
        elif bm > 0.0:
            if w <= -am:  # z = −a is a fixed point of Eq. 11 (A = b·a²); |z| < a unless γ = 0
                return s * w
            t = math.tanh(km * rho)
            wn = am * (w + am * t) / (am + w * t)
            if wn <= 0.0:
                return s * wn
            rho0 = math.atanh(min(-w / am, 1.0 - 1e-16)) / km
        else:
            th = math.atan(w / am)
            rho0 = -th / km
            if rho <= rho0:
                return s * am * math.tan(km * rho + th)
        rho = max(rho - rho0, 0.0)  # w reached 0: continue on the loading branch
        w = 0.0
    if w == ap:  # saturated: stays (common at large strokes, saves the tanh)
        return s * ap
    t = math.tanh(kp * rho)
    return s * ap * (w + ap * t) / (ap + w * t)


@njit(cache=True, inline="always")
def _law(pk, i, j, u):
    """Coefficient pk[i] + pk[i+1]·u of Eq. 13 at drive u (V), plus (c + d·u)·u² from the
    polynomial terms pk[_POLY + j], pk[_POLY + j + 1] when the vector carries them."""
    f = pk[i] + pk[i + 1] * u
    if pk.shape[0] > _POLY:
        f += _poly(pk, j, u)
    return f


@njit(cache=True, inline="always")
def _poly(pk, j, u):
    """The polynomial part (c + d·u)·u² of a law (0.0 for a linear-law vector): added to a sum
    the linear kernels always formed in their own order, where x + 0.0 is x bit for bit."""
    if pk.shape[0] > _POLY:
        return (pk[_POLY + j] + pk[_POLY + j + 1] * u) * (u * u)
    return 0.0


@njit(cache=True, inline="always")
def _hermite_rate(s: float, dt: float, x0: float, xd0: float, x1: float, xd1: float) -> float:
    """Rate (m/s) of the cubic Hermite deflection at fraction s ∈ [0, 1] of the step."""
    return ((6.0 * s * s - 6.0 * s) / dt * (x0 - x1) + (3.0 * s * s - 4.0 * s + 1.0) * xd0
            + (3.0 * s * s - 2.0 * s) * xd1)


@njit(cache=True, inline="always")
def _piece_coefficients(ta, hh, pk, dt, x0, xd0, x1, xd1, v, g, q):
    """W(t, r) = (c1·ẋ − α·z(r) − k0·r)/(c0 + c1) at the middle and the end of the RK4 piece
    from step time ``ta`` over ``hh`` (s), as (c1·ẋ, α, 1/(c0 + c1)) at each. ``g`` = u(ta) − v
    (V) and ``q`` = exp(−η·hh/2) give the exact filtered voltage there without calling exp."""
    um = v + g * q
    ue = v + g * q * q
    xdm = _hermite_rate((ta + 0.5 * hh) / dt, dt, x0, xd0, x1, xd1)
    xde = _hermite_rate((ta + hh) / dt, dt, x0, xd0, x1, xd1)
    c1m, c1e = _law(pk, 3, 2, um), _law(pk, 3, 2, ue)
    return (c1m * xdm, _law(pk, 7, 4, um), 1.0 / (_law(pk, 0, 0, um) + c1m),
            c1e * xde, _law(pk, 7, 4, ue), 1.0 / (_law(pk, 0, 0, ue) + c1e))


@njit(cache=True, inline="always")
def _rate(cx, al, inv, z, d, r, k0, A, bw):
    """W at the trial point r + d (z mapped exactly over d) with coefficients (c1·ẋ, α, 1/(c0 + c1))."""
    return (cx - al * _bw_map(z, d, A, bw) - k0 * (r + d)) * inv


@njit(cache=True, inline="always")
def _rk4_finish(r, z, hh, k1, k2, k3, k4, cxe, ale, ie, k0, A, bw):
    """(r, z, W) at the end of an RK4 piece from its four stage rates."""
    d = hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    zn = _bw_map(z, d, A, bw)
    rn = r + d
    return rn, zn, (cxe - ale * zn - k0 * rn) * ie


@njit(cache=True)
def _rk4_piece(r, z, ta, hh, pk, bw, dt, x0, xd0, x1, xd1, v, g, q, k1):
    """One RK4 piece of ṙ = W(t, r) from step time ``ta`` over ``hh`` (s); z mapped exactly.
    ``k1`` is W at the start (carried over from the previous piece). Returns (r, z, W) at the end."""
    k0, A = pk[2], pk[11]
    cxm, alm, im, cxe, ale, ie = _piece_coefficients(ta, hh, pk, dt, x0, xd0, x1, xd1, v, g, q)
    k2 = _rate(cxm, alm, im, z, 0.5 * hh * k1, r, k0, A, bw)
    k3 = _rate(cxm, alm, im, z, 0.5 * hh * k2, r, k0, A, bw)
    k4 = _rate(cxe, ale, ie, z, hh * k3, r, k0, A, bw)
    return _rk4_finish(r, z, hh, k1, k2, k3, k4, cxe, ale, ie, k0, A, bw)


@njit(cache=True)
def _split_at_reversal(r, z, ta, h, pk, bw, dt, x0, xd0, x1, xd1, v, g, k1, kn):
    """The sub-step redone as two pieces split at the (linearly estimated) instant where the
    relative velocity reversed (W went from ``k1`` to ``kn``), each one-directional."""
    eta = pk[13]
    th = k1 / (k1 - kn)
    qa = math.exp(-0.5 * eta * th * h)
    qb = math.exp(-0.5 * eta * (1.0 - th) * h)
    rm, zm, km = _rk4_piece(r, z, ta, th * h, pk, bw, dt, x0, xd0, x1, xd1, v, g, qa, k1)
    return _rk4_piece(rm, zm, ta + th * h, (1.0 - th) * h, pk, bw, dt, x0, xd0, x1, xd1, v,
                      g * qa * qa, qb, km)


@njit(cache=True)
def _substeps(pk, u0, v, dt, nsub):
    """Sub-steps of one damper over dt (s): ``nsub`` raised so that h·λ_max ≤ 1. λ(u) is a ratio
    of affine functions of u, so its maximum over the step is at an end, u0 or v (V); with
    polynomial laws it is not, and λ is also taken at 15 points between them (u moves
    monotonically from u0 toward v), with a 10 % margin for what falls between."""
    k0, gam, bet, A = pk[2], pk[9], pk[10], pk[11]
    slope = A * max(1.0, 2.0 * gam / (bet + gam))  # max dz/dr for |z| ≤ saturation
    lam = 0.0
    for uu in (u0, v):
        lam = max(lam, (_law(pk, 7, 4, uu) * slope + k0)
                  / (_law(pk, 0, 0, uu) + pk[3] + pk[4] * uu + _poly(pk, 2, uu)))
    if pk.shape[0] > _POLY:
        for i in range(1, 16):
            uu = u0 + (v - u0) * (i / 16.0)
            lam = max(lam, 1.1 * (_law(pk, 7, 4, uu) * slope + k0) / (_law(pk, 0, 0, uu) + _law(pk, 3, 2, uu)))
    return max(nsub, int(math.ceil(dt * lam)), 1)


@njit(cache=True)
def _common_substeps(pk, u, v, dt, nsub):
    """The sub-step count of every damper when they all have the same one, else 0 (or no damper)."""
    ns = 0
    for j in range(u.shape[0]):
        nj = _substeps(pk, u[j], v[j], dt, nsub)
        if j > 0 and nj != ns:
            return 0
        ns = nj
    return ns


@njit(cache=True)
def _start_rate(pk, r, z, xd, u):
    """W = ṙ (m/s) at relative displacement r (m), z (m), deflection rate xd (m/s), voltage u (V)."""
    k0 = pk[2]
    c1 = _law(pk, 3, 2, u)
    return (c1 * xd - _law(pk, 7, 4, u) * z - k0 * r) / (_law(pk, 0, 0, u) + pk[3] + pk[4] * u
                                                          + _poly(pk, 2, u))


@njit(cache=True)
def _filter_voltage(u, v, eta, dt):
    """Filtered voltages (V) after dt (s), exact for v held; snapped to v within 1e-9 V, or u − v
    decays into denormals, which are ~100× slower."""
    for j in range(u.shape[0]):
        un = v[j] + (u[j] - v[j]) * math.exp(-eta * dt)
        u[j] = v[j] if abs(un - v[j]) < 1e-9 else un


@njit(cache=True)
def _advance_each(y, z, u, pk, x0, xd0, x1, xd1, v, dt, nsub):
    """``spencer_advance``'s (r, z) update one damper after the other, each with its own count."""
    eta = pk[13]
    bw = _bw_constants(pk[11], pk[10], pk[9])
    for j in range(y.shape[0]):
        ns = _substeps(pk, u[j], v[j], dt, nsub)
        h = dt / ns
        r = x0[j] - y[j]
        zz = z[j]
        k1 = _start_rate(pk, r, zz, xd0[j], u[j])
        q = math.exp(-0.5 * eta * h)
        g = u[j] - v[j]  # u(t) − v, decays by q² per sub-step
        for i in range(ns):
            rn, zn, kn = _rk4_piece(r, zz, i * h, h, pk, bw, dt, x0[j], xd0[j], x1[j], xd1[j],
                                    v[j], g, q, k1)
            if k1 * kn < 0.0:
                rn, zn, kn = _split_at_reversal(r, zz, i * h, h, pk, bw, dt, x0[j], xd0[j], x1[j],
                                                xd1[j], v[j], g, k1, kn)
            r, zz, k1 = rn, zn, kn
            g *= q * q
        y[j] = x1[j] - r
        z[j] = zz


@njit(cache=True)
def _advance_together(y, z, u, pk, x0, xd0, x1, xd1, v, dt, ns):
    """The same update with ``ns`` sub-steps for every damper, stage by stage across dampers.

    Each damper's arithmetic is that of ``_advance_each``, in the same order, so the results are
    bit for bit the same; only the order between dampers changes. A piece is a serial chain of
    four tanh calls and divisions: the dampers' independent chains side by side let the CPU
    overlap them (about twice as fast for four dampers, ``benchmarks/bench_profile.py``).
    """
    k0, A, eta = pk[2], pk[11], pk[13]
    bw = _bw_constants(A, pk[10], pk[9])
    n = y.shape[0]
    R, Z, K1, G, K2, K3, K4, CXM, ALM, IM, CXE, ALE, IE = range(13)
    w = np.empty((13, n))  # per damper: r, z, W, u − v, stage rates, piece coefficients
    for j in range(n):
        w[R, j] = x0[j] - y[j]
        w[Z, j] = z[j]
        w[K1, j] = _start_rate(pk, w[R, j], z[j], xd0[j], u[j])
        w[G, j] = u[j] - v[j]
    h = dt / ns
    q = math.exp(-0.5 * eta * h)
    for i in range(ns):
        ta = i * h
        for j in range(n):
            (w[CXM, j], w[ALM, j], w[IM, j], w[CXE, j], w[ALE, j],
             w[IE, j]) = _piece_coefficients(ta, h, pk, dt, x0[j], xd0[j], x1[j], xd1[j], v[j], w[G, j], q)
        for j in range(n):
            w[K2, j] = _rate(w[CXM, j], w[ALM, j], w[IM, j], w[Z, j], 0.5 * h * w[K1, j], w[R, j], k0, A, bw)
        for j in range(n):
            w[K3, j] = _rate(w[CXM, j], w[ALM, j], w[IM, j], w[Z, j], 0.5 * h * w[K2, j], w[R, j], k0, A, bw)
        for j in range(n):
            w[K4, j] = _rate(w[CXE, j], w[ALE, j], w[IE, j], w[Z, j], h * w[K3, j], w[R, j], k0, A, bw)
        for j in range(n):
            k1 = w[K1, j]
            rn, zn, kn = _rk4_finish(w[R, j], w[Z, j], h, k1, w[K2, j], w[K3, j], w[K4, j], w[CXE, j],
                                     w[ALE, j], w[IE, j], k0, A, bw)
            if k1 * kn < 0.0:
                rn, zn, kn = _split_at_reversal(w[R, j], w[Z, j], ta, h, pk, bw, dt, x0[j], xd0[j],
                                                x1[j], xd1[j], v[j], w[G, j], k1, kn)
            w[R, j], w[Z, j], w[K1, j] = rn, zn, kn
            w[G, j] *= q * q
    for j in range(n):
        y[j] = x1[j] - w[R, j]
        z[j] = w[Z, j]


# --------------------------------------------------------------------------------------------
# Opt-in integrator: Rosenbrock 2(3) with the step chosen by an error estimate
# --------------------------------------------------------------------------------------------



@njit(cache=True, inline="always")
def _hermite_accel(s: float, dt: float, x0: float, xd0: float, x1: float, xd1: float) -> float:
    """Second derivative (m/s²) of the cubic Hermite deflection at fraction s ∈ [0, 1]."""
    return ((12.0 * s - 6.0) / dt * (x0 - x1) + (6.0 * s - 4.0) * xd0 + (6.0 * s - 2.0) * xd1) / dt


@njit(cache=True, inline="always")
def _ros_rate(pk, bw, z0, dr, r0, xd, u):
    """W = ṙ (m/s) at r0 + dr with z mapped exactly from z0 over dr, deflection rate xd, voltage u."""
    c0a, c0b, k0, c1a, c1b, aa, ab, A = pk[0], pk[1], pk[2], pk[3], pk[4], pk[7], pk[8], pk[11]
    c1 = c1a + c1b * u
    return (c1 * xd - (aa + ab * u) * _bw_map(z0, dr, A, bw) - k0 * (r0 + dr)) / (c0a + c0b * u + c1)


@njit(cache=True)
def _ros_step(pk, bw, r, z, f0, ta, h, dt, x0, xd0, x1, xd1, v, g, q):
    """One Rosenbrock 2(3) step of ṙ = W(t, r) from step time ``ta`` over ``h`` (s).

    ``f0`` = W(ta, r), ``g`` = u(ta) − v (V), ``q`` = exp(−η·h/2). Returns (r, z, W) at the end,
    the local error estimate of r (m), the force's sensitivity c1·|∂W/∂r| (N/m) and that
    sensitivity's larger value of the two directions of motion (N/m; after a reversal).
    """
    c0a, c0b, k0, c1a, c1b, aa, ab = pk[0], pk[1], pk[2], pk[3], pk[4], pk[7], pk[8]
    gam, bet, A, eta = pk[9], pk[10], pk[11], pk[13]
    u0 = v + g
    c1 = c1a + c1b * u0
    den = c0a + c0b * u0 + c1
    # The Jacobian: z = z(r) along the one-directional map, dz/dr = A − b·z², b = β ± γ by the
    # sign of z times the direction of motion (that of W).
    s = 1.0 if f0 >= 0.0 else -1.0
    b = bet + gam if s * z > 0.0 else bet - gam
    jac = -((aa + ab * u0) * (A - b * z * z) + k0) / den
    # ∂W/∂t through the deflection rate (Hermite) and the filtered voltage (u̇ = −η·g).
    sa = ta / dt
    xd = _hermite_rate(sa, dt, x0, xd0, x1, xd1)
    ud = -eta * g
    dwdt = (c1b * ud * xd + c1 * _hermite_accel(sa, dt, x0, xd0, x1, xd1) - ab * ud * z
            - f0 * (c0b + c1b) * ud) / den
    hd = h * _ROS_D
    wi = 1.0 / (1.0 - hd * jac)  # the 1×1 "W = I − h·d·J" of the linear solves
    k1 = (f0 + hd * dwdt) * wi
    xdm = _hermite_rate((ta + 0.5 * h) / dt, dt, x0, xd0, x1, xd1)
    f1 = _ros_rate(pk, bw, z, 0.5 * h * k1, r, xdm, v + g * q)
    k2 = (f1 - k1) * wi + k1
    d = h * k2
    zn = _bw_map(z, d, A, bw)
    rn = r + d
    ue = v + g * q * q
    c1e = c1a + c1b * ue
    xde = _hermite_rate((ta + h) / dt, dt, x0, xd0, x1, xd1)
    f2 = (c1e * xde - (aa + ab * ue) * zn - k0 * rn) / (c0a + c0b * ue + c1e)
    k3 = (f2 - _ROS_E32 * (k2 - f1) - 2.0 * (k1 - f0) + hd * dwdt) * wi
    # dz/dr is largest in the direction of unloading (b = β − γ ≤ β + γ): after a reversal.
    jrev = ((aa + ab * u0) * (A - (bet - gam) * z * z) + k0) / den
    return rn, zn, f2, h / 6.0 * abs(k1 - 2.0 * k2 + k3), c1 * abs(jac), c1 * max(abs(jac), jrev)


@njit(cache=True)
def _ros_advance(y, z, u, pk, x0, xd0, x1, xd1, v, dt, hint):
    """``spencer_advance``'s (r, z) update by the opt-in Rosenbrock 2(3) scheme (module
    docstring): per damper, steps chosen so that the estimated local force error of each is at
    most ``pk[PK_TOLERANCE]`` (N). The first trial step is ``hint[j]`` (s; the whole engine
    step when it is 0), and ``hint[j]`` is left at the step the error control proposes next."""
    tol, eta = pk[PK_TOLERANCE], pk[13]
    bw = _bw_constants(pk[11], pk[10], pk[9])
    for j in range(y.shape[0]):
        r = x0[j] - y[j]
        zz = z[j]
        f0 = _start_rate(pk, r, zz, xd0[j], u[j])
        g = u[j] - v[j]
        t = 0.0
        h = hint[j] if 0.0 < hint[j] < dt else dt  # the step proposed, before the clip below
        tries = 0
        while dt - t > 1e-12 * dt:
            last = h >= dt - t
            hc = dt - t if last else h  # the step tried: the proposal, clipped at the step's end
            q = math.exp(-0.5 * eta * hc) if g != 0.0 else 1.0  # settled (u = v): no exp
            rn, zn, fn, err, sens, srev = _ros_step(pk, bw, r, zz, f0, t, hc, dt, x0[j], xd0[j],
                                                    x1[j], xd1[j], v[j], g, q)
            tries += 1
            forced = tries >= _ROS_MAX_TRIES
            if f0 * fn < 0.0 and not forced:
                # W changed sign: the travel reversed inside the step and the one-directional map
                # is off by about the shorter leg's travel, at the stiffer side's sensitivity.
                # Too much: end the step at the (linearly estimated) reversal.
                th = f0 / (f0 - fn)
                if srev * hc * min(th * abs(f0), (1.0 - th) * abs(fn)) > tol:
                    h = hc * th
                    continue
            ratio = err * sens / tol
            # The next step: 0.9·ratio^(−1/4), within 0.2…5× — the error is O(h³), so the
            # exponent 1/4 (two square roots, cheaper than a cube root) under-corrects, safely.
            fac = min(5.0, max(0.2, 0.9 / math.sqrt(math.sqrt(ratio)))) if ratio > 0.0 else 5.0
            if ratio <= 1.0 or forced:
                t = dt if last else t + hc
                r, zz, f0 = rn, zn, fn
                g *= q * q
                tries = 0
                # A step clipped short by the end of the engine step says little about the next
                # one: the proposal before the clip stands unless the error asks for less.
                h = min(h, hc * fac) if (last and fac < 1.0) else max(hc * fac, h if last else 0.0)
            else:
                h = hc * fac
        hint[j] = min(h, dt)
        y[j] = x1[j] - r
        z[j] = zz


@njit(cache=True)
def spencer_force(y: np.ndarray, z: np.ndarray, u: np.ndarray, pk: np.ndarray, x: np.ndarray,
                  xdot: np.ndarray) -> np.ndarray:
    """Damper force f = c1·ẏ + k1·(x − x0) (N), Eq. 10, with ẏ from Eq. 12.

    Parameters
    ----------
    y, z, u : np.ndarray
        State, shape (N,): internal displacement (m), evolutionary variable (m), filtered
        voltage (V).
    pk : np.ndarray
        Packed parameters (``pack_params``).
    x, xdot : np.ndarray
        Deflection (m) and deflection rate (m/s), shape (N,).

    Returns
    -------
    np.ndarray
        Shape (N,): the force the damper resists with (N), positive when it resists a positive
        deflection rate; it includes the preload −k1·x0 (N) at rest.
    """
    k0, k1, xp = pk[2], pk[5], pk[6]
    out = np.empty(y.shape[0])
    for j in range(y.shape[0]):
        c0 = _law(pk, 0, 0, u[j])
        c1 = _law(pk, 3, 2, u[j])
        ydot = (_law(pk, 7, 4, u[j]) * z[j] + c0 * xdot[j] + k0 * (x[j] - y[j])) / (c0 + c1)
        out[j] = c1 * ydot + k1 * (x[j] - xp)
    return out


@njit(cache=True)
def spencer_advance(y: np.ndarray, z: np.ndarray, u: np.ndarray, pk: np.ndarray, x0: np.ndarray,
                    xd0: np.ndarray, x1: np.ndarray, xd1: np.ndarray, v: np.ndarray, dt: float,
                    nsub: int) -> None:
    """Advance the state of N dampers in place over one engine step (see module docstring).

    Parameters
    ----------
    y, z, u : np.ndarray
        State, shape (N,), overwritten with the state at the end of the step: y (m), z (m),
        u (V).
    pk : np.ndarray
        Packed parameters (``pack_params``); packed with a Rosenbrock integrator, the opt-in
        scheme advances the state instead of RK4 (``nsub`` is then not used).
    x0, xd0 : np.ndarray
        Deflection (m) and its rate (m/s) at the start of the step, shape (N,).
    x1, xd1 : np.ndarray
        Deflection (m) and its rate (m/s) at the end of the step, shape (N,).
    v : np.ndarray
        Commanded voltage (V), shape (N,), held over the step.
    dt : float
        Step (s), ≥ 0.
    nsub : int
        Requested number of RK4 sub-steps; raised where needed so that h·λ_max ≤ 1.
    """
    if dt > 0.0 and pk.shape[0] > PK_INTEGRATOR and pk[PK_INTEGRATOR] == ROSENBROCK:
        _ros_advance(y, z, u, pk, x0, xd0, x1, xd1, v, dt, np.zeros(y.shape[0]))  # nsub unused
    elif dt > 0.0:
        ns = _common_substeps(pk, u, v, dt, nsub)
        if ns > 0:
            _advance_together(y, z, u, pk, x0, xd0, x1, xd1, v, dt, ns)
        else:
            _advance_each(y, z, u, pk, x0, xd0, x1, xd1, v, dt, nsub)
    _filter_voltage(u, v, pk[13], dt)


@njit(cache=True)
def spencer_advance_rows(st: np.ndarray, pk: np.ndarray, x0: np.ndarray, xd0: np.ndarray,
                         x1: np.ndarray, xd1: np.ndarray, v: np.ndarray, dt: float, nsub: int) -> None:
    """``spencer_advance`` on a device's state rows y (m), z (m), u (V), shape (3 or 4, N).

    A fourth row, which the devices of the Rosenbrock scheme carry, holds each damper's next
    proposed step (s; 0: none yet), so that an engine step starts from the step the error
    control last asked for instead of trying the whole engine step first. Without it, or with
    RK4, this is ``spencer_advance`` itself.
    """
    if st.shape[0] > 3 and dt > 0.0 and pk.shape[0] > PK_INTEGRATOR and pk[PK_INTEGRATOR] == ROSENBROCK:
        _ros_advance(st[0], st[1], st[2], pk, x0, xd0, x1, xd1, v, dt, st[3])
        _filter_voltage(st[2], v, pk[13], dt)
    else:
        spencer_advance(st[0], st[1], st[2], pk, x0, xd0, x1, xd1, v, dt, nsub)


@njit(cache=True)
def spencer_replay(y: np.ndarray, z: np.ndarray, u: np.ndarray, pk: np.ndarray, x: np.ndarray,
                   xdot: np.ndarray, v: np.ndarray, dt: float, nsub: int) -> np.ndarray:
    """Forces (N, shape (T, N)) of N dampers driven along a given motion: ``spencer_force`` at
    each sample x[k], ẋ[k] ((T, N), m and m/s), then ``spencer_advance`` to the next one under the
    held command v (V, shape (N,)). The state (y, z, u) is left at the last sample."""
    T = x.shape[0]
    F = np.empty((T, y.shape[0]))
    for k in range(T):
        F[k] = spencer_force(y, z, u, pk, x[k], xdot[k])
        if k + 1 < T:
            spencer_advance(y, z, u, pk, x[k], xdot[k], x[k + 1], xdot[k + 1], v, dt, nsub)
    return F


def _as_vector(name: str, value: ArrayLike, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or shape ({n},), got shape {arr.shape}")
    else:
        arr = np.ascontiguousarray(arr)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def replay_inputs(x: ArrayLike, xdot: ArrayLike, v: ArrayLike, dt: float,
                  n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The checked inputs of a replay of n dampers (any model): x, ẋ as contiguous (T, n)
    arrays (m, m/s), the command v as (n,) (V, ≥ 0); ValueError in one line otherwise."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
    x, xdot = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, xdot))
    if x.ndim != 2 or x.shape[1] != n or xdot.shape != x.shape:
        raise ValueError(f"x and xdot must both have shape (T, {n}), got {x.shape} and {xdot.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(xdot))):
        raise ValueError("x and xdot must be finite")
    v = _as_vector("v", v, n)
    if np.any(v < 0):
        raise ValueError(f"voltage v must be >= 0 V, got {v}")
    return x, xdot, v


class SpencerDampers:
    """N Spencer MR dampers sharing one parameter set (thin checked wrapper of the kernels).

    Parameters
    ----------
    params : MRDamperParams
        Table 1 values.
    n : int
        Number of dampers.
    max_substep : float
        Largest RK4 sub-step (s); ``step`` uses ceil(dt / max_substep) sub-steps (raised further
        by the kernel where stability needs it).
    integrator : DamperIntegratorParams, optional
        ``[damper_integrator]``: None (RK4, the default) or the opt-in Rosenbrock scheme, whose
        steps are set by its tolerance (``max_substep`` is then not used).
    """

    def __init__(self, params: MRDamperParams, n: int = 4, max_substep: float = 5e-5,
                 integrator: DamperIntegratorParams | None = None) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a whole number >= 1, got {n!r}")
        if not (math.isfinite(max_substep) and max_substep > 0):
            raise ValueError(f"max_substep must be finite and > 0 s, got {max_substep!r}")
        self.params = params
        self.pk = pack_params(params, integrator)
        self.n = int(n)
        self.max_substep = float(max_substep)
        self._y = np.zeros(self.n)
        self._z = np.zeros(self.n)
        self._u = np.zeros(self.n)

    @property
    def rest_force(self) -> float:
        """Force at rest, −k1·x0 (N).

        Engines subtract it: the preload k1·x0 belongs to the static equilibrium, like gravity.
        """
        return rest_force(self.params)

    @property
    def state(self) -> np.ndarray:
        """Copy of the state, shape (n, 3): columns y (m), z (m), u (V)."""
        return np.column_stack([self._y, self._z, self._u])

    def reset(self, x: float | np.ndarray = 0.0, u: float | np.ndarray = 0.0) -> None:
        """Rest state at deflection ``x`` (m) and filtered voltage ``u`` (V): y = x, z = 0."""
        self._y = _as_vector("x", x, self.n).copy()
        self._z = np.zeros(self.n)
        u = _as_vector("u", u, self.n)
        if np.any(u < 0):
            raise ValueError(f"u must be >= 0 V, got {u}")
        self._u = u.copy()

    def force(self, x: float | np.ndarray, xdot: float | np.ndarray) -> np.ndarray:
        """Force each damper resists with (N, shape (n,)) at deflection x (m), rate ẋ (m/s)."""
        return spencer_force(self._y, self._z, self._u, self.pk, _as_vector("x", x, self.n),
                             _as_vector("xdot", xdot, self.n))

    def step(self, x0: ArrayLike, xd0: ArrayLike, x1: ArrayLike, xd1: ArrayLike, v: ArrayLike,
             dt: float) -> None:
        """Advance over ``dt`` (s) between deflections (x0, ẋ0) and (x1, ẋ1), command v (V)."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        v = _as_vector("v", v, self.n)
        if np.any(v < 0):
            raise ValueError(f"voltage v must be >= 0 V, got {v}")
        nsub = substep_count(dt, self.max_substep)
        spencer_advance(self._y, self._z, self._u, self.pk, _as_vector("x0", x0, self.n),
                        _as_vector("xd0", xd0, self.n), _as_vector("x1", x1, self.n),
                        _as_vector("xd1", xd1, self.n), v, float(dt), nsub)

    def replay(self, x: ArrayLike, xdot: ArrayLike, v: ArrayLike, dt: float) -> np.ndarray:
        """Forces (N, shape (T, n)) along a prescribed motion sampled every ``dt`` (s): x and ẋ
        (T, n) (m, m/s), command v (V, scalar or (n,)) held throughout; the same as ``force``
        then ``step`` at each sample, in one compiled loop. The state ends at the last sample."""
        x, xdot, v = replay_inputs(x, xdot, v, dt, self.n)
        return spencer_replay(self._y, self._z, self._u, self.pk, x, xdot, v, float(dt),
                              substep_count(dt, self.max_substep))
