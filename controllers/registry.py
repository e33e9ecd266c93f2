"""Named modes: what ``--mode NAME`` builds, for the command line, sweeps, the reproduction,
figures and recordings. One registration per mode; everything downstream reads it.

A mode is a controller (or none) and the damper device it drives by default. ``semiactive`` is
the paper's controller exactly as published (docs/model.md §5). Each realizable controller keeps
to signals a real vehicle measures; entries marked ``reference`` are bounds, never achievable.

To add a controller: write ``controllers/my_law.py`` with a class following
:class:`controllers.base.Controller` and a factory ``make(params, dt, wheelset_input)``, then
register it here with one :func:`register` call (name, description, label, style, marker,
citation). Every built-in mode has its own colour and its own marker (``tests/test_registries.py``):
in ``railmr compare``'s Pareto plot two rows at nearly the same point must both stay visible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

from railmr_mj.messages import unknown_name
from railmr_mj.model.params import Params

from . import clipped_optimal, groundhook, hybrid, lyapunov, modal_skyhook, skyhook
from .base import Controller
from .comfort_lqg import make as _comfort
from .lateral_laws import LATERAL_LAWS
from .lqg import LQGController
from .true_state_lqr import make_comfort as _true_state_comfort

__all__ = ["ModeEntry", "MODES", "CONTROLLERS", "register", "make_controller", "CONTROL_DT",
           "controller_names", "row_key", "modes_for"]

CONTROL_DT = 1e-3  # s, control rate of the semiactive controllers (1 kHz)

Factory = Callable[[Params, float, str], Controller]


@dataclass(frozen=True)
class ModeEntry:
    """A registered mode.

    Attributes
    ----------
    name : str
        ``--mode`` value.
    description : str
        One line for the CLI help and the tables.
    label : str
        Short label of tables, figure legends and recordings.
    style : Mapping
        Matplotlib line style (``color``, ``lw``, ``ls``); the colour is the mode's own.
    citation : str
        Where the law comes from.
    factory : callable or None
        ``factory(params, dt, wheelset_input) -> Controller``; None for a fixed mode.
    scenario_mode : str
        The engine-level mode: ``passive`` (viscous), ``passive-off``, ``passive-on`` (fixed
        voltage) or ``controlled``.
    device : str
        The damper device the mode drives unless a run names another (``railmr_mj.sim.devices``).
    reproduction : bool
        A row of ``railmr reproduce``'s Table 3.
    reference : bool
        A bound (reads the true state or uses an ideal device): never shown as achievable.
    marker : str
        Matplotlib marker of the mode's points (``railmr compare``'s figures), its own like the
        colour; ``""``: the figures pick one no other mode uses. Apart from ``style`` because
        the reproduction's spectra are lines of thousands of points, drawn without markers.
    model_based : bool
        The law is designed on a model of the vehicle (the LQG family): with
        ``--design-model flexible`` (``RunSpec.design_model``) that model includes the car
        body's bending modes; the other modes have no design model and are unaffected.
    models : tuple of str
        The vehicle models (``RunSpec.model``) the mode means something on: the lateral modes
        act on devices only the full vehicle has, so a vertical run refuses them.
    """

    name: str
    description: str
    label: str
    style: Mapping = field(default_factory=dict)
    citation: str = ""
    factory: Factory | None = None
    scenario_mode: str = "controlled"
    device: str = "spencer-mr"
    reproduction: bool = False
    reference: bool = False
    marker: str = ""
    model_based: bool = False
    models: tuple[str, ...] = ("vertical", "full")

    @property
    def row(self) -> str:
        """Key of the mode's row in tables (``table3.json``): the name with ``_`` for ``-``."""
        return row_key(self.name)


MODES: dict[str, ModeEntry] = {}


def row_key(name: str) -> str:
    return name.replace("-", "_")


def register(name: str, description: str, label: str, style: Mapping | None = None,
             citation: str = "", scenario_mode: str = "controlled", device: str = "spencer-mr",
             reproduction: bool = False, reference: bool = False, marker: str = "",
             model_based: bool = False, models: tuple[str, ...] = ("vertical", "full")):
    """Decorator: register a controller factory (or None, via ``register(...)(None)``)."""
    def wrap(factory: Factory | None) -> Factory | None:
        if name in MODES:
            raise ValueError(f"mode {name!r} is registered already")
        if (factory is None) != (scenario_mode != "controlled"):
            raise ValueError(f"mode {name!r}: a controlled mode needs a factory, a fixed one none")
        MODES[name] = ModeEntry(name, description, label, dict(style or {}), citation, factory,
                                scenario_mode, device, reproduction, reference, marker, model_based,
                                tuple(models))
        return factory
    return wrap


_PAPER = "Liao & Wang (2003), J. Intell. Mater. Syst. Struct. 14, 161–172"

register("passive", "viscous secondary dampers csz (no MR damper)", "Passive",
         dict(color="0.35", lw=1.2), _PAPER + ", Table 3", scenario_mode="passive",
         device="viscous", reproduction=True, marker="s")(None)
register("passive-off", "MR dampers at 0 V", "Passive Off", dict(color="tab:blue", lw=1.0),
         _PAPER + ", Table 3", scenario_mode="passive-off", reproduction=True, marker="v")(None)
register("passive-on", "MR dampers at the maximum voltage", "Passive On",
         dict(color="tab:orange", lw=1.0), _PAPER + ", Table 3", scenario_mode="passive-on",
         reproduction=True, marker="^")(None)


@register("semiactive", "paper LQG (Q, R, Qf, Rf of docs/model.md §5) + Equation 20",
          "Semiactive (paper)", dict(color="tab:red", lw=1.2), _PAPER + ", Eqs. 17–20",
          reproduction=True, marker="o", model_based=True)
def _paper(params: Params, dt: float, wheelset_input: str) -> Controller:
    return LQGController(params, dt=dt, wheelset_input=wheelset_input)


@register("semiactive-kf", "paper LQG weights, estimator with correlated track noise",
          "Semiactive, correlated KF", dict(color="tab:purple", lw=1.0, ls="--"),
          _PAPER + ", with the correlated-noise Kalman filter (docs/model.md §5)",
          reproduction=True, marker="D", model_based=True)
def _correlated_kf(params: Params, dt: float, wheelset_input: str) -> Controller:
    # The track reaches the measured truck accelerations directly (H w): an estimator that
    # models that correlation tracks the state; the paper's treats it as small sensor noise.
    return LQGController(params, dt=dt, wheelset_input=wheelset_input,
                         noise_correlation="include", hold="foh")


# Ride comfort is judged on accelerations: weight those, not displacements (see the module).
register("semiactive-comfort", "acceleration-weighted LQG (car body + passenger points), "
         "correlated-noise estimator + Equation 20", "Semiactive, comfort LQG",
         dict(color="tab:green", lw=1.2, ls="--"),
         "railmr (controllers/comfort_lqg.py); output-weighted LQR, Anderson & Moore §3.4",
         reproduction=True, marker="P", model_based=True)(_comfort)


# A bound: the comfort LQR on the true state with an ideal actuator (any force).
register("ideal-active", "comfort LQR on the true state, ideal force device (bound)",
         "Ideal active (bound)", dict(color="0.6", lw=1.0, ls=":"),
         "railmr; Karnopp-style reference: the comfort LQR of controllers/comfort_lqg.py",
         device="ideal-force", reference=True, marker="*")(_true_state_comfort)


# The semiactive laws of the benchmark (railmr compare): measured signals only.
register("skyhook", "two-state skyhook per damper on the car-body velocity above it",
         "Skyhook (on-off)", dict(color="tab:brown", lw=1.0), skyhook.CITATION, marker="<")(skyhook.make)
register("skyhook-continuous", "continuous skyhook per damper, force clipped to the damper's range",
         "Skyhook (continuous)", dict(color="navy", lw=1.0, ls="--"),
         skyhook.CITATION_CONTINUOUS, marker=">")(skyhook.make_continuous)
register("modal-skyhook", "skyhook on car-body bounce, pitch and roll, shared among the dampers",
         "Modal skyhook", dict(color="tab:pink", lw=1.0), modal_skyhook.CITATION,
         marker="h")(modal_skyhook.make)
register("groundhook", "two-state groundhook per damper on the truck velocity below it",
         "Groundhook", dict(color="tab:olive", lw=1.0), groundhook.CITATION, marker="p")(groundhook.make)
register("hybrid", "skyhook–groundhook blend per damper (hybrid_alpha)", "Hybrid",
         dict(color="tab:cyan", lw=1.0), hybrid.CITATION, marker="d")(hybrid.make)
# Its desired force is the comfort LQG's, so its point often lies on that mode's: another hue.
register("clipped-optimal", "comfort LQG desired force, Vmax·H((f_d − f)·f)", "Clipped optimal",
         dict(color="goldenrod", lw=1.0, ls="-."), clipped_optimal.CITATION, marker="X",
         model_based=True)(clipped_optimal.make)
register("lyapunov", "Vmax·H(−x̂ᵀ P Bᵢ fᵢ), V = xᵀPx on ride-comfort accelerations", "Lyapunov",
         dict(color="teal", lw=1.0, ls="-."), lyapunov.CITATION, marker="H",
         model_based=True)(lyapunov.make)

# A bound: the same desired force clipped to dissipative, no 0 V floor, on the true state.
register("ideal-semiactive", "comfort LQR on the true state, ideal semiactive device (bound)",
         "Ideal semiactive (bound)", dict(color="magenta", lw=1.0, ls="-."),
         "railmr; the ideal semiactive damper of Karnopp et al. (1974) with the comfort LQR force",
         device="ideal-semiactive", reference=True, marker="8")(_true_state_comfort)


# The lateral modes of the full vehicle (controllers/lateral_laws.py): their law acts on the
# lateral devices (docs/lateral.md, "Semiactive lateral suspension"); their vertical part is the
# passive viscous dampers, so to the vertical machinery they are Passive; a vertical run
# refuses them (models), since it has no lateral device for their law to act on.
for _entry in LATERAL_LAWS.values():
    register(_entry.name, _entry.description, _entry.label, _entry.style, _entry.citation,
             scenario_mode="passive", device="viscous", reference=_entry.reference,
             marker=_entry.marker, models=("full",))(None)


def modes_for(model: str) -> tuple[str, ...]:
    """The modes a run of vehicle model ``model`` (``vertical`` or ``full``) accepts."""
    return tuple(n for n, e in MODES.items() if model in e.models)


def controller_names() -> tuple[str, ...]:
    return tuple(n for n, e in MODES.items() if e.factory is not None)


class _ControllersView(Mapping):
    """``CONTROLLERS[name] -> (factory, description)`` of the controlled modes (compatibility)."""

    def __getitem__(self, name: str):
        e = MODES[name]
        if e.factory is None:
            raise KeyError(name)
        return e.factory, e.description

    def __iter__(self):
        return iter(controller_names())

    def __len__(self) -> int:
        return len(controller_names())


CONTROLLERS: Mapping[str, tuple[Factory, str]] = _ControllersView()


def make_controller(name: str, params: Params, dt: float = CONTROL_DT,
                    wheelset_input: str = "paper") -> Controller:
    """Build the controller of mode ``name`` (see :data:`MODES`)."""
    if name not in CONTROLLERS:
        raise ValueError(unknown_name("controller", name, CONTROLLERS))
    return MODES[name].factory(params, dt, wheelset_input)
