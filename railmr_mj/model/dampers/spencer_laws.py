"""Spencer MR damper with polynomial laws in the drive (docs/model.md §3.13).

Equations 10–12 and 14 of the Spencer model (``railmr_mj/model/mr_damper.py``) with Eq. 13
quadratic (``spencer-quadratic``) or cubic (``spencer-cubic``) in the drive u (V, or A for a
current drive)::

    c0(u) = c0a + c0b·u + c0c·u² + c0d·u³      (N·s/m)
    c1(u) = c1a + c1b·u + c1c·u² + c1d·u³      (N·s/m)
    α(u)  = αa  + αb·u  + αc·u²  + αd·u³       (N/m)

(the quadratic model has c0d = c1d = αd = 0). All coefficients 0 beyond the linear ones is
the linear Table 1 law, computed by the same kernels with the same arithmetic (tested).

Drive: the kernels filter the command voltage, u̇ = −η·(u − v). A current-driven set
(``drive = "current"``, coefficients per A, per A², per A³) has the linear driver
i = g·v, g = i_max/Vmax (A/V); the filter is linear, so its filtered current is g times the
filtered voltage, and a law in i is the same law in the voltage with its k-th coefficient
times gᵏ (``pack_laws``). The kernels then run in volts and the recorded filtered command
stays in V, as for every device.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from railmr_mj.model.mr_damper import PK_ORDER, POLY_ORDER, spencer_advance, spencer_force, spencer_replay

__all__ = ["KIND", "polynomial_law", "pack_laws", "advance", "force", "replay"]

KIND = 1  # the Spencer kernel of the devices (``sim/devices.KERNEL_SPENCER``): same state rows

# Per law: (constant, slope) keys of PK_ORDER and (u², u³) keys of POLY_ORDER.
_LAWS = (("c0a", "c0b", "c0c", "c0d"), ("c1a", "c1b", "c1c", "c1d"),
         ("alpha_a", "alpha_b", "alpha_c", "alpha_d"))


def polynomial_law(u: np.ndarray, a: float, b: float, c: float = 0.0, d: float = 0.0) -> np.ndarray:
    """a + b·u + c·u² + d·u³ (NumPy): one of the three laws at drive ``u`` (V or A)."""
    u = np.asarray(u, dtype=float)
    return a + b * u + (c + d * u) * (u * u)


def pack_laws(values: dict[str, float], gain: float) -> np.ndarray:
    """The Spencer kernels' vector (``PK_ORDER`` then ``POLY_ORDER``, 20 entries) of a set with
    drive gain ``gain`` (u per command volt: 1 for a voltage drive, i_max/Vmax A/V for a
    current one); the k-th power's coefficient is scaled by gainᵏ so the kernels run in volts.
    Absent cubic keys (the quadratic model) are 0."""
    scale = {}
    for a, b, c, d in _LAWS:
        scale.update({a: 1.0, b: gain, c: gain ** 2, d: gain ** 3})
    return np.array([float(values.get(k, 0.0)) * scale.get(k, 1.0) for k in PK_ORDER + POLY_ORDER],
                    dtype=np.float64)


@njit(cache=True)
def advance(st, pk, x0, xd0, x1, xd1, v, dt, nsub):
    """The state (3, N) — y (m), z (m), filtered voltage (V) — over one step (``spencer_advance``)."""
    spencer_advance(st[0], st[1], st[2], pk, x0, xd0, x1, xd1, v, dt, nsub)


@njit(cache=True)
def force(st, pk, x, xd, out):
    """The force each damper resists with (N, into ``out``), preload −k1·x0 included."""
    out[:] = spencer_force(st[0], st[1], st[2], pk, x, xd)


@njit(cache=True)
def replay(st, pk, x, xd, v, dt, nsub):
    """Forces (N, (T, N)) along a motion x, ẋ ((T, N), m and m/s) under the held command v (V)."""
    return spencer_replay(st[0], st[1], st[2], pk, x, xd, v, dt, nsub)
