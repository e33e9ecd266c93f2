"""The reproduction's rows, read from the mode registry (``controllers/registry.py``).

A row of Table 3 is a registered mode with ``reproduction=True``, in registration order. Its key
(in ``table3.json``) is the mode's name with ``_`` for ``-`` (:attr:`ModeEntry.row`); its label
and line style are the registration's. Registering a new mode with ``reproduction=True`` adds a
row to every table and figure of the reproduction, with no edit here.

The registry is read when a function is called, not at import, so a mode registered later is
seen too.
"""

from __future__ import annotations

from controllers.registry import CONTROL_DT, MODES, ModeEntry, make_controller
from railmr_mj.model.params import Params

__all__ = ["reproduction_rows", "row_keys", "controlled_rows", "mode_of_row", "row_label",
           "row_style", "make_row_controller"]


def reproduction_rows() -> tuple[ModeEntry, ...]:
    """The registered modes that are rows of Table 3 (``reproduction=True``), in order."""
    return tuple(e for e in MODES.values() if e.reproduction)


def row_keys() -> tuple[str, ...]:
    """Table 3 row keys (``passive``, ``passive_off``, …), in order."""
    return tuple(e.row for e in reproduction_rows())


def controlled_rows() -> tuple[str, ...]:
    """Row keys of the rows driven by a controller (the registry entry has a factory)."""
    return tuple(e.row for e in reproduction_rows() if e.factory is not None)


def mode_of_row(row: str) -> ModeEntry:
    """The registry entry whose row key is ``row`` (KeyError if none)."""
    for e in MODES.values():
        if e.row == row:
            return e
    raise KeyError(row)


def row_label(row: str) -> str:
    """Label of a row in tables and legends; a key that is not a registered row is its own."""
    try:
        return mode_of_row(row).label
    except KeyError:
        return row


def row_style(row: str) -> dict:
    """Matplotlib keyword arguments of a row's line: the registry's style and ``label``."""
    try:
        e = mode_of_row(row)
    except KeyError:
        return dict(lw=1.0, label=row)
    return {**e.style, "label": e.label}


def make_row_controller(name: str, params: Params):
    """Controller of registry mode ``name`` at the control rate (:data:`CONTROL_DT`)."""
    return make_controller(name, params, dt=CONTROL_DT)
