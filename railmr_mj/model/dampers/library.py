"""The library's dampers in Python: packing, and a drop-in for ``SpencerDampers``.

``pack_model`` turns a set's ``[damper_model]`` (:class:`~railmr_mj.model.params.DamperModelParams`)
into the packed vector its kernels read and its rest force; the devices use it
(``sim/devices.model_device``). :func:`make_dampers` gives the dampers of any parameter set with
the interface of :class:`~railmr_mj.model.mr_damper.SpencerDampers` (``reset``, ``force``,
``step``, ``replay``, ``rest_force``): the Spencer dampers themselves for a Spencer set, else
:class:`ModelDampers` over the model module's kernels, so code that drives dampers along a
motion (the damper demonstration, the equivalent damping) reads any model.
"""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from railmr_mj.model.dampers import bingham, bouc_wen, kwok_tanh, spencer_laws
from railmr_mj.model.dampers.drive import pack
from railmr_mj.model.dampers.registry import MODELS, SPENCER_LAWS, law_problem
from railmr_mj.model.mr_damper import SpencerDampers, _as_vector, replay_inputs, substep_count
from railmr_mj.model.params import DamperModelParams, Params

__all__ = ["KERNELS", "pack_model", "ModelDampers", "make_dampers", "warm"]

# Each registered model's module (its KIND, advance, force, replay).
KERNELS: dict[str, ModuleType] = {"bingham": bingham, "kwok-tanh": kwok_tanh, "bouc-wen": bouc_wen,
                                   "spencer-quadratic": spencer_laws, "spencer-cubic": spencer_laws}


def pack_model(model: DamperModelParams, vmax: float) -> tuple[np.ndarray, float]:
    """(packed vector, rest force N) of ``model`` with the amplifier's full command ``vmax`` (V):
    g = 1 for a voltage drive, i_max/vmax (A/V) for a current drive (docs/model.md §3.8). The
    Spencer models with polynomial laws pack the Spencer kernels' vector, g folded into their
    coefficients (``spencer_laws.pack_laws``); ValueError when a law turns negative in range."""
    values = dict(model.values)
    gain = values["i_max"] / vmax if model.drive == "current" else 1.0
    spec = MODELS[model.model]
    if model.model in SPENCER_LAWS:
        problem = law_problem(values, gain * vmax)
        if problem:
            raise ValueError(f"damper model {model.model!r} {problem}")
        return spencer_laws.pack_laws(values, gain), float(spec.rest_force(values))
    pk = pack(gain, values["eta"], tuple(values[k.name] for k in spec.keys))
    return pk, float(spec.rest_force(values))


class ModelDampers:
    """N dampers of a library model sharing one parameter set (the ``SpencerDampers`` interface).

    Parameters
    ----------
    model : DamperModelParams
        The set's ``[damper_model]``.
    vmax : float
        Full command (V): the current drive's scale.
    n : int
        Number of dampers.
    max_substep : float
        Largest sub-step (s) of a model with an integrated state (the Bouc–Wen map's ``nsub``).
    """

    def __init__(self, model: DamperModelParams, vmax: float, n: int = 4,
                 max_substep: float = 5e-5) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a whole number >= 1, got {n!r}")
        if not (math.isfinite(max_substep) and max_substep > 0):
            raise ValueError(f"max_substep must be finite and > 0 s, got {max_substep!r}")
        self.params = model
        self.pk, self._rest = pack_model(model, vmax)
        self.kernels = KERNELS[model.model]
        # u per command volt in the state: the header's g, or 1 where it is folded in (Spencer laws)
        self._gain = 1.0 if model.model in SPENCER_LAWS else float(self.pk[0])
        self.n = int(n)
        self.max_substep = float(max_substep)
        self._st = np.zeros((3, self.n))

    @property
    def rest_force(self) -> float:
        """Force at rest (N): removed by the engines, like the Spencer preload."""
        return self._rest

    @property
    def state(self) -> np.ndarray:
        """Copy of the state, shape (n, 3): two model rows (Bouc–Wen: z in column 1, m) and the
        drive u (V or A)."""
        return self._st.T.copy()

    def reset(self, x: float | np.ndarray = 0.0, u: float | np.ndarray = 0.0) -> None:
        """Rest state at deflection ``x`` (m) and settled command ``u`` (V): z = 0."""
        self._st = np.zeros((3, self.n))
        self._st[0] = _as_vector("x", x, self.n)
        u = _as_vector("u", u, self.n)
        if np.any(u < 0):
            raise ValueError(f"u must be >= 0 V, got {u}")
        self._st[2] = u * self._gain

    def force(self, x: float | np.ndarray, xdot: float | np.ndarray) -> np.ndarray:
        """Force each damper resists with (N, shape (n,)) at deflection x (m), rate ẋ (m/s)."""
        out = np.empty(self.n)
        self.kernels.force(self._st, self.pk, _as_vector("x", x, self.n),
                           _as_vector("xdot", xdot, self.n), out)
        return out

    def step(self, x0: ArrayLike, xd0: ArrayLike, x1: ArrayLike, xd1: ArrayLike, v: ArrayLike,
             dt: float) -> None:
        """Advance over ``dt`` (s) between deflections (x0, ẋ0) and (x1, ẋ1), command v (V)."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        v = _as_vector("v", v, self.n)
        if np.any(v < 0):
            raise ValueError(f"voltage v must be >= 0 V, got {v}")
        self.kernels.advance(self._st, self.pk, _as_vector("x0", x0, self.n),
                             _as_vector("xd0", xd0, self.n), _as_vector("x1", x1, self.n),
                             _as_vector("xd1", xd1, self.n), v, float(dt),
                             substep_count(dt, self.max_substep))

    def replay(self, x: ArrayLike, xdot: ArrayLike, v: ArrayLike, dt: float) -> np.ndarray:
        """Forces (N, shape (T, n)) along a prescribed motion sampled every ``dt`` (s) under the
        held command v (V): ``force`` then ``step`` at each sample, in one compiled loop."""
        x, xdot, v = replay_inputs(x, xdot, v, dt, self.n)
        return self.kernels.replay(self._st, self.pk, x, xdot, v, float(dt),
                                   substep_count(dt, self.max_substep))


def make_dampers(params: Params, n: int = 4, max_substep: float = 5e-5) -> SpencerDampers | ModelDampers:
    """The n dampers of ``params``' damper set: Spencer's for a Spencer set (``mr_damper``),
    else its library model's."""
    if params.damper_model is None:
        return SpencerDampers(params.mr_damper, n=n, max_substep=max_substep)
    return ModelDampers(params.damper_model, params.damper_controller.vmax, n=n, max_substep=max_substep)


def warm() -> None:
    """Compile (or load from the cache) every library kernel called from Python: each model's
    ``replay``, ``force`` and ``advance`` with the argument types ``ModelDampers`` passes, and
    the Bouc–Wen maps. The engines' device path compiles them inside ``sim/devices``'s dispatch
    (``railmr compile``'s runs); this covers the entry points a run does not call."""
    x = np.zeros((2, 1))
    for name, module in KERNELS.items():
        values = [1.0] * len(MODELS[name].keys)
        pk = pack(1.0, 190.0, tuple(values))
        if name in SPENCER_LAWS:  # the Spencer kernels' vector: n = 2, bounded z
            pk = spencer_laws.pack_laws(dict(zip((k.name for k in MODELS[name].keys), values),
                                             n=2.0, eta=190.0), 1.0)
        st = np.zeros((3, 1))
        module.replay(st, pk, x, x, np.zeros(1), 1e-3, 1)
        module.force(st, pk, x[0], x[0], np.empty(1))
        module.advance(st, pk, x[0], x[0], x[1], x[1], np.zeros(1), 1e-3, 1)
    bouc_wen.z_map_exact(0.0, 1e-3, 301.0, 1e6, 1e6)
    bouc_wen.z_map_rk4(0.0, 1e-3, 301.0, 1e6, 1e6, 3.0, 1)
