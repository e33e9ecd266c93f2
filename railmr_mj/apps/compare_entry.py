"""A row of ``railmr compare``: a registered mode, and for a model-based law its design model.

``--controllers semiactive-comfort,semiactive-comfort@flexible`` asks one study which design
model (``RunSpec.design_model``, docs/controllers.md) makes the law better: each entry
``MODE[@MODEL]`` is a row of its own. An entry without a suffix is the mode as before, designed
on the study's ``--design-model`` (its name, run ids and numbers unchanged); a suffix equal to
the study's design model is dropped (``semiactive@rigid`` in a rigid study is ``semiactive``),
so one run is never two rows. Only the model-based laws (``ModeEntry.model_based``) take a
suffix. A row's name (``MODE@MODEL``) is what ``compare_spec.json``, ``compare.json``, the
results table's ``mode`` column and the reports key it by; :func:`mode_of` gives the
registered mode behind it wherever the registry is asked.
"""

from __future__ import annotations

from typing import Sequence

from controllers.lqg_design import DESIGN_MODELS
from controllers.registry import MODES
from railmr_mj.apps.sweep_spec import SweepError
from railmr_mj.messages import short, unknown_name

__all__ = ["SEPARATOR", "split_entry", "mode_of", "design_of", "entry_name", "parse_entry",
           "model_based_laws", "entity_name", "has_design_suffix"]

SEPARATOR = "@"


def split_entry(entry: str) -> tuple[str, str | None]:
    """``("semiactive", "flexible")`` of ``"semiactive@flexible"``; ``(entry, None)`` without a suffix."""
    mode, sep, model = entry.partition(SEPARATOR)
    return (mode, model) if sep else (entry, None)


def mode_of(entry: str) -> str:
    """The registered mode (or ``passive-best``) of a row."""
    return split_entry(entry)[0]


def design_of(entry: str, study_design_model: str) -> str:
    """The design model a row's model-based law is designed on (the study's without a suffix)."""
    return split_entry(entry)[1] or study_design_model


def has_design_suffix(entry: str) -> bool:
    """Whether the row names its own design model (one the study's ``--design-model`` is not)."""
    return split_entry(entry)[1] is not None


def model_based_laws() -> tuple[str, ...]:
    """The modes that take a design model (``ModeEntry.model_based``)."""
    return tuple(n for n, e in MODES.items() if e.model_based)


def entry_name(mode: str, design_model: str, study_design_model: str) -> str:
    """The row's canonical name: ``mode`` on the study's design model, else ``mode@design_model``."""
    return mode if design_model == study_design_model else f"{mode}{SEPARATOR}{design_model}"


def parse_entry(text: str, valid: Sequence[str], study_design_model: str) -> str:
    """The canonical row name of one ``--controllers`` item (SweepError, one line, if wrong).

    ``valid``: the names without a suffix (the registered modes and ``passive-best``).
    """
    mode, model = split_entry(text)
    if mode not in valid:
        raise SweepError(unknown_name("controller", mode, valid))
    if model is None:
        return mode
    laws = model_based_laws()
    if mode not in laws:
        raise SweepError(f"controller {short(text)}: only a model-based law takes a design model "
                         f"(@MODEL): {', '.join(laws)}")
    if model not in DESIGN_MODELS:
        raise SweepError(f"controller {short(text)}: " + unknown_name("design model", model, DESIGN_MODELS))
    return entry_name(mode, model, study_design_model)


def entity_name(entry: str) -> str:
    """The row as a Rerun entity-path segment (letters, digits, ``-``, ``_``, ``.``):
    ``semiactive.flexible`` for ``semiactive@flexible``."""
    return entry.replace(SEPARATOR, ".")
