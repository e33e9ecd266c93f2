"""Named controllers: what ``--mode NAME`` builds, for the command line, sweeps and reproduction.

``semiactive`` is the paper's controller exactly as published (SPEC §5). Variants are added
here with a one-line reason; each keeps to signals a real vehicle measures.
"""

from __future__ import annotations

from typing import Callable

from railmr_mj.model.params import Params

from .base import Controller
from .comfort_lqg import make as _comfort
from .lqg import LQGController

__all__ = ["CONTROLLERS", "make_controller", "CONTROL_DT"]

CONTROL_DT = 1e-3  # s, control rate of the semiactive controllers (1 kHz)


def _paper(params: Params, dt: float, wheelset_input: str) -> Controller:
    return LQGController(params, dt=dt, wheelset_input=wheelset_input)


def _correlated_kf(params: Params, dt: float, wheelset_input: str) -> Controller:
    # The track reaches the measured truck accelerations directly (H w): an estimator that
    # models that correlation tracks the state; the paper's treats it as small sensor noise.
    return LQGController(params, dt=dt, wheelset_input=wheelset_input,
                         noise_correlation="include", hold="foh")


CONTROLLERS: dict[str, tuple[Callable[[Params, float, str], Controller], str]] = {
    "semiactive": (_paper, "paper LQG (Q, R, Qf, Rf of SPEC §5) + Equation 20"),
    "semiactive-kf": (_correlated_kf, "paper LQG weights, estimator with correlated track noise"),
    # Ride comfort is judged on accelerations: weight those, not displacements (see the module).
    "semiactive-comfort": (_comfort, "acceleration-weighted LQG (car body + passenger points), "
                                     "correlated-noise estimator + Equation 20"),
}


def make_controller(name: str, params: Params, dt: float = CONTROL_DT,
                    wheelset_input: str = "paper") -> Controller:
    """Build the controller ``name`` (see :data:`CONTROLLERS`)."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name][0](params, dt, wheelset_input)
