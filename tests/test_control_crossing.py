"""The control step's crossing from Python (``railmr_mj/sim/control_step.py``): plain tuples
rebuilt as the NamedTuples inside numba give the NamedTuple call's numbers bit for bit."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit, typeof, types
from numba.core.errors import TypingError

from railmr_mj.sim import control_port
from railmr_mj.sim.control_step import as_named, classes, control_step, from_python, plain
from railmr_mj.sim.mujoco import stepping
from railmr_mj.sim.runspec import RunSpec

LAWS = ["semiactive", "semiactive-comfort", "skyhook", "skyhook-continuous", "groundhook", "hybrid",
        "modal-skyhook", "clipped-optimal", "lyapunov"]
T = 40  # engine steps of the records


def _control(mode: str):
    """A fresh compiled control step of ``mode`` (its own controller and arrays)."""
    sc = RunSpec(mode=mode, track="fra6", duration=1.0, seed=3).scenario()
    return control_port.ControlPort(sc, sc.make_device(), 1).compiled


def _named_types(ty: types.Type) -> list[types.Type]:
    """The NamedTuple types in the numba type ``ty``."""
    found = [ty] if isinstance(ty, types.BaseNamedTuple) else []
    for t in getattr(ty, "types", ()) if isinstance(ty, types.BaseTuple) else ():
        found += _named_types(t)
    return found


def _leaves(value) -> list:
    return [x for f in value for x in _leaves(f)] if isinstance(value, tuple) else [value]


def _inputs(seed: int, n: int):
    rng = np.random.default_rng(seed)
    return [(rng.normal(0.0, 0.5, 9), rng.normal(0.0, 800.0, 4), rng.normal(0.0, 1e-3, 18))
            for _ in range(n)]


def _identical(a, b) -> None:
    """Two trees of arrays and numbers equal bit for bit."""
    for x, y in zip(_leaves(a), _leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), strict=True)


@functools.cache
def _rebuilder(shape):
    """A compiled ``as_named(value, shape)``, ``shape`` a constant, as the entries do; one per
    shape (the nine laws have two), not one compilation per call."""
    @njit
    def rebuild(value):
        return as_named(value, shape)
    return rebuild


def _roundtrip(value, shape):
    """``as_named(value, shape)`` compiled with ``shape`` a constant, as the entries do."""
    return _rebuilder(shape)(value)


@pytest.mark.parametrize("mode", LAWS)
def test_the_crossing_is_plain_and_shares_the_arrays(mode):
    cc = _control(mode)
    p = plain(cc)
    assert _named_types(typeof(cc)) and not _named_types(typeof(p))  # typed in C by numba
    assert all(x is y for x, y in zip(_leaves(p), _leaves(cc), strict=True))
    back = _roundtrip(p, classes(cc))
    assert typeof(back) == typeof(cc) and back.law.spec._fields == cc.law.spec._fields
    for x, y in zip(_leaves(back), _leaves(cc), strict=True):
        assert type(x) is type(y) and (np.shares_memory(x, y) if isinstance(x, np.ndarray) else x == y)


@pytest.mark.parametrize("mode", LAWS)
def test_control_step_from_python_equals_the_named_call(mode):
    named, crossed = _control(mode), _control(mode)
    step = from_python(crossed)
    assert T // named.every >= 2
    for k, (y, u, x) in enumerate(_inputs(1, T // named.every)):
        assert control_step(named, k * named.every, y, u, x) == step(k * named.every, y, u, x)
    _identical(named, crossed)  # law state, fd, v and records


@pytest.mark.parametrize("mode", LAWS)
def test_stepping_control_from_python_equals_the_named_call(mode):
    named, crossed = _control(mode), _control(mode)
    rng = np.random.default_rng(2)
    rec = (rng.normal(0.0, 800.0, (T + 1, 4)), rng.normal(0.0, 1e-3, (T + 1, 18)),
           rng.normal(0.0, 0.5, (T + 1, 30)))
    sensors = stepping.sensor_bundle(np.arange(3, 12), np.where(np.arange(9) % 2 == 0, 1.0, -1.0))
    law = stepping.law(crossed, sensors)
    assert law.every == named.every and law.v is crossed.law.v
    for k in range(T):
        assert stepping.control(k, T, rec, named, sensors) == law.control(k, T, rec, law.cc, law.sensors)
    _identical(named, crossed)


def test_refused_input_is_refused_across_the_crossing():
    named, crossed = _control("semiactive"), _control("semiactive")
    y, u, x = _inputs(3, 1)[0]
    u[0] = np.nan
    assert not control_step(named, 0, y, u, x) and not from_python(crossed)(0, y, u, x)
    _identical(named, crossed)


class _Pair(NamedTuple):
    a: np.ndarray
    b: float


def test_a_tree_of_another_shape_is_a_typing_error():
    with pytest.raises(TypingError, match="shape"):
        _roundtrip((np.zeros(2),), classes(_Pair(np.zeros(2), 1.0)))
    a = np.arange(2.0)
    back = _roundtrip((a, 1.0), classes(_Pair(a, 1.0)))
    assert type(back) is _Pair and np.shares_memory(back.a, a) and back.b == 1.0
