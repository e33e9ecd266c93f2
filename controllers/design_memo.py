"""A per-process memo for the pure design functions (Riccati gains, estimator discretisations).

A sweep's worker builds one controller per run, and runs of one vehicle, mode and step design the
same gains: each CARE solution and matrix exponential costs as much as a short run's stepping.
:func:`memoized` keys a call by its arguments' values (arrays by dtype, shape and bytes; a
NamedTuple or dataclass of arrays by its fields), so an equal call returns what the first one
computed — bit for bit what computing it again gives — as fresh copies (a caller may write into
its gain). At most :data:`MAX_ENTRIES` results per function (the oldest go first).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, TypeVar

import numpy as np

__all__ = ["memoized", "MAX_ENTRIES"]

MAX_ENTRIES = 64
F = TypeVar("F", bound=Callable[..., Any])


class _Unkeyable(Exception):
    """An argument without a value key (the call is then computed, not memoized)."""


def _key(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return ("a", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (str, int, float, bool, type(None))):
        return (type(value).__name__, value)
    if isinstance(value, tuple):  # NamedTuples too: their type is part of the key
        return (type(value).__qualname__, tuple(_key(v) for v in value))
    if isinstance(value, list):
        return ("l", tuple(_key(v) for v in value))
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__qualname__,
                tuple(_key(getattr(value, f.name)) for f in dataclasses.fields(value)))
    raise _Unkeyable


def _copy(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        return tuple(_copy(v) for v in value)
    return value


def memoized(fn: F) -> F:
    """``fn`` with a per-process memo of its results (module docstring)."""
    memo: dict[Any, Any] = {}

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            key = (_key(args), _key(sorted(kwargs.items())))
        except _Unkeyable:
            return fn(*args, **kwargs)
        if key not in memo:
            if len(memo) >= MAX_ENTRIES:
                memo.pop(next(iter(memo)))
            memo[key] = fn(*args, **kwargs)
        return _copy(memo[key])

    wrapper.cache_clear = memo.clear  # type: ignore[attr-defined]
    return wrapper  # type: ignore[return-value]
