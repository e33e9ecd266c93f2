"""The analytic engine's fixed-voltage runs stepped together, as arrays over runs.

Today's batch (:mod:`railmr_mj.sim.engines.analytic_batch`, path ``"prange"``) advances each
run by the single run's own loop, one run per thread: per step and run, four BLAS calls for
the plant x⁺ = ((Φx + Γu·u) + Γw0·w) + Γw1·Δw and four for the damper deflections, each a
matrix–vector product of 18 × 18 or smaller, where the call costs more than its arithmetic
(``benchmarks/bench_batch.py``, its step breakdown). This path (``"vectorized"``) steps a block
of runs at once (one block per thread): the plant as a matrix–matrix product over the block's
runs per step, written as loops with the runs innermost (contiguous, so the compiler vectorises
them),
and the Spencer dampers of all the block's runs as one set of runs × 4 dampers
(:func:`railmr_mj.model.mr_damper.spencer_advance_rows` on the whole set: each damper's
arithmetic and its order are those of a single run, only more of them side by side).

Equality. Each damper's arithmetic is the single run's, but the plant's sums are taken in
order over the columns, where BLAS takes them in its own order, so the states differ from the
single run's in the last bits; ``tests/test_batch_vectorized.py`` holds every output array
within 1e-12 relative of the single run's (passive-on, passive-off). Other compiled damper
models (the library's) are advanced per run by the single run's kernel.
"""

from __future__ import annotations

import concurrent.futures

import numpy as np
from numba import njit

from railmr_mj.model.mr_damper import spencer_advance_rows, spencer_force
from railmr_mj.sim.devices import KERNEL_NONE, KERNEL_PYTHON, KERNEL_SPENCER, kernel_advance, kernel_force

__all__ = ["step_together", "step_block", "blocks"]


def blocks(n: int, threads: int) -> np.ndarray:
    """Boundaries (int64, ``k + 1`` entries) of ``k = min(threads, n)`` near-equal blocks of n runs."""
    k = max(1, min(threads, n))
    return np.linspace(0, n, k + 1).round().astype(np.int64)


def step_together(runs, bounds, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub,
                  f_rest, qlim, vlim, threads: int = 1) -> np.ndarray:
    """All steps of the fixed-voltage runs ``runs`` (int64 indices on the run axis of X
    (N, T+1, 2n), U, Uf (N, T+1, 4), W (N, T+1, 16), the device states st (N, rows, 4) and the
    commands cmd (N, 4)), each block ``runs[bounds[b]:bounds[b+1]]`` one call of
    :func:`step_block` on one of ``threads`` threads (it releases the GIL). Returns each run's
    first bad step, or −1 (as ``analytic.segment``)."""
    bad = np.full(runs.size, -1)
    args = (X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest, qlim, vlim)
    calls = [(int(bounds[b]), int(bounds[b + 1])) for b in range(bounds.size - 1)]
    if threads <= 1 or len(calls) <= 1:
        for a, b in calls:
            step_block(runs, a, b, bad, *args)
    else:
        with concurrent.futures.ThreadPoolExecutor(min(threads, len(calls))) as pool:
            list(pool.map(lambda ab: step_block(runs, ab[0], ab[1], bad, *args), calls))
    return bad


@njit(cache=True)
def _product(M, V, out):
    """out[i, :] = Σ_j M[i, j]·V[j, :] (the sum in order over j), for every column (run) at once."""
    for i in range(M.shape[0]):
        for r in range(V.shape[1]):
            out[i, r] = 0.0
        for j in range(M.shape[1]):
            a = M[i, j]
            for r in range(V.shape[1]):
                out[i, r] += a * V[j, r]


@njit(cache=True)
def _deflections(S, Xw, lo, x, nc):
    """The dampers' deflections (or rates, lo = n) of every run, lane d·nc + r: Σ_j S[d, j]·Xw[lo + j, r]."""
    for d in range(S.shape[0]):
        for r in range(nc):
            x[d * nc + r] = 0.0
        for j in range(S.shape[1]):
            a = S[d, j]
            for r in range(nc):
                x[d * nc + r] += a * Xw[lo + j, r]


@njit(cache=True, nogil=True)
def step_block(runs, a, b, bad, X, U, Uf, W, Phi, Gu, Gw0, Gw1, S, kind, st, pk, cmd, dt, nsub, f_rest,
           qlim, vlim):  # pragma: no cover
    """All steps of the runs ``runs[a:b]`` together (one thread, without the GIL); each one's
    first bad step, or −1, into ``bad[a:b]``. Arguments as :func:`step_together`'s."""
    nc = b - a
    T, n2, m, nd = X.shape[1] - 1, X.shape[2], S.shape[1], S.shape[0]
    nu, nw, rows = U.shape[2], W.shape[2], st.shape[1]
    xw, xn = np.empty((n2, nc)), np.empty((n2, nc))
    uw, wk, wn, dw = np.empty((nu, nc)), np.empty((nw, nc)), np.empty((nw, nc)), np.empty((nw, nc))
    parts = np.empty((4, n2, nc))
    lanes = nd * nc  # damper d of run r is lane d·nc + r
    x0, xd0, x1, xd1 = np.empty(lanes), np.empty(lanes), np.empty(lanes), np.empty(lanes)
    v = np.empty(lanes)
    sl = np.empty((rows, lanes))
    live = np.ones(nc, dtype=np.bool_)
    spencer = kind == KERNEL_SPENCER
    damped = kind != KERNEL_NONE and kind != KERNEL_PYTHON
    for r in range(nc):
        i = runs[a + r]
        xw[:, r] = X[i, 0]
        uw[:, r] = U[i, 0]
        wk[:, r] = W[i, 0]
        for d in range(nd):
            v[d * nc + r] = cmd[i, d]
            for q in range(rows):
                sl[q, d * nc + r] = st[i, q, d]
    _deflections(S, xw, 0, x1, nc)
    _deflections(S, xw, m, xd1, nc)
    for k in range(T):
        for r in range(nc):
            i = runs[a + r]
            for j in range(nw):
                wn[j, r] = W[i, k + 1, j]
                dw[j, r] = wn[j, r] - wk[j, r]
        _product(Phi, xw, parts[0])
        _product(Gu, uw, parts[1])
        _product(Gw0, wk, parts[2])
        _product(Gw1, dw, parts[3])
        for r in range(nc):
            i = runs[a + r]
            ok = live[r]
            for j in range(n2):
                xn[j, r] = parts[0, j, r] + parts[1, j, r] + parts[2, j, r] + parts[3, j, r]
                ok = ok and abs(xn[j, r]) < (qlim if j < m else vlim)  # also catches NaN
            if live[r]:
                X[i, k + 1] = xn[:, r]
                if not ok:
                    bad[a + r] = k + 1
                    live[r] = False
                    for q in range(rows * nd):  # its dampers at rest, so they stay finite
                        sl[q // nd, (q % nd) * nc + r] = 0.0
            if not live[r]:  # a failed run rests at zero from here (its Result is not made)
                xn[:, r] = 0.0
        x0, x1 = x1, x0
        xd0, xd1 = xd1, xd0
        _deflections(S, xn, 0, x1, nc)
        _deflections(S, xn, m, xd1, nc)
        if spencer:
            spencer_advance_rows(sl, pk, x0, xd0, x1, xd1, v, dt, nsub)
            f = spencer_force(sl[0], sl[1], sl[2], pk, x1, xd1)
            for r in range(nc):
                i = runs[a + r]
                for d in range(nd):
                    # The damper resists with f; on the car body it acts as −f (preload removed).
                    uw[d, r] = -(f[d * nc + r] - f_rest) if live[r] else 0.0
                    if live[r]:
                        U[i, k + 1, d] = uw[d, r]
                        Uf[i, k + 1, d] = sl[2, d * nc + r]
        elif damped:
            e0, e1, e2, e3, c = np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd), np.empty(nd)
            for r in range(nc):
                i = runs[a + r]
                if not live[r]:
                    uw[:, r] = 0.0
                    continue
                for d in range(nd):
                    e0[d], e1[d], e2[d], e3[d] = x0[d * nc + r], xd0[d * nc + r], x1[d * nc + r], xd1[d * nc + r]
                    c[d] = cmd[i, d]
                kernel_advance(kind, st[i], pk, e0, e1, e2, e3, c, dt, nsub)
                kernel_force(kind, st[i], pk, e2, e3, c, f_rest, U[i, k + 1], Uf[i, k + 1])
                uw[:, r] = U[i, k + 1]
        xw, xn = xn, xw
        wk, wn = wn, wk
    if spencer:
        for r in range(nc):
            i = runs[a + r]
            for d in range(nd):
                for q in range(rows):
                    st[i, q, d] = sl[q, d * nc + r]
