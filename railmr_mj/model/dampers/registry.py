"""The MR damper model library: one entry per model (its parameters, units, rules, citation).

A damper set (``model/data/dampers/<name>.toml``) names its model in a ``[damper_model]`` table,
``model = "bingham"`` with that model's keys; a set without one is the Spencer model of its
``[mr_damper]`` table (today's, docs/model.md §3.1). This module is the registration: plain
data, no numba and no import of ``params`` (which reads it to validate a set), so that a model's
physics and compiled kernels live in a module of their own (``bingham.py``, ``kwok_tanh.py``,
``bouc_wen.py``) and the devices dispatch on its ``KIND`` (``sim/devices.py``).

Every model has the same drive (docs/model.md §3.8): a first-order filter of rate ``eta``
(s⁻¹) from the amplifier's command to the field variable u its coefficients are linear in,
    u̇ = −η·(u − g·v),    v the command voltage (V, 0 … Vmax),
with ``drive = "voltage"`` (default: g = 1, u in V, slopes per volt, as Spencer's Eq. 14) or
``drive = "current"`` (g = i_max/Vmax A/V, u in A, slopes per ampere, ``i_max`` the current at
full command): the shape of a data set measured against coil current. The Spencer models with
polynomial laws (``spencer-quadratic``, ``spencer-cubic``: c0, c1, α polynomial in u, their u²
and u³ coefficients per V² and V³, or per A² and A³) run on the Spencer kernels with the drive
folded into their coefficients (``spencer_laws.py``, docs/model.md §3.13).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

__all__ = ["ModelKey", "DamperModel", "MODELS", "SPENCER", "DRIVES", "register_model",
           "drive_keys", "model_keys", "SPENCER_LAWS", "law_problem"]

SPENCER = "spencer"  # the model of a set without [damper_model]: its [mr_damper] (Eqs. 10–14)
DRIVES = ("voltage", "current")


@dataclass(frozen=True)
class ModelKey:
    """One parameter of a model: name, validation rule (``params`` rules: "positive",
    "nonneg", "signed"), SI unit (``/V`` becomes ``/A`` for a current drive) and meaning."""

    name: str
    rule: str
    unit: str
    meaning: str


@dataclass(frozen=True)
class DamperModel:
    """A registered damper model.

    Attributes
    ----------
    name : str
        ``model = NAME`` in a set's ``[damper_model]``.
    description, citation : str
        One line each (the published form the module implements).
    keys : tuple of ModelKey
        The model's parameters, in the order its kernels read them (after ``drive.HEADER``).
    rest_force : callable
        Force (N) of the damper at rest (x = 0, ẋ = 0, z = 0) from {key: value}: the preload
        the engines subtract (like k1·x0 of the Spencer model, docs/model.md §3.2).
    check : callable, optional
        Extra validation of {key: value}: "" when usable, else the reason (one line).
    """

    name: str
    description: str
    citation: str
    keys: tuple[ModelKey, ...]
    rest_force: Callable[[Mapping[str, float]], float]
    check: Callable[[Mapping[str, float]], str] | None = None


MODELS: dict[str, DamperModel] = {}


def register_model(model: DamperModel) -> DamperModel:
    """Add ``model`` to :data:`MODELS` (once per name)."""
    if model.name in MODELS or model.name == SPENCER:
        raise ValueError(f"damper model {model.name!r} is registered already")
    MODELS[model.name] = model
    return model


_ETA = ModelKey("eta", "positive", "s⁻¹", "rate η of the first-order drive filter")
_I_MAX = ModelKey("i_max", "positive", "A", "coil current at the full command Vmax (current drive)")


def drive_keys(drive: str) -> tuple[ModelKey, ...]:
    """The keys every model has for ``drive``: η, and i_max for a current drive."""
    return (_ETA, _I_MAX) if drive == "current" else (_ETA,)


def model_keys(model: DamperModel, drive: str) -> tuple[ModelKey, ...]:
    """All keys of ``model`` with ``drive``, in the order they are validated."""
    return drive_keys(drive) + model.keys


def _bouc_wen_check(p: Mapping[str, float]) -> str:
    if p["n"] < 1.0:
        return f"n must be >= 1 (|z|^(n−1) is unbounded at z = 0 below it), got {p['n']!r}"
    if p["gamma"] < 0.0 or p["beta"] + p["gamma"] <= 0.0:
        return ("needs gamma >= 0 and beta + gamma > 0 for a bounded z, "
                f"got gamma={p['gamma']!r}, beta={p['beta']!r}")
    return ""


# --- the registrations: one per model ------------------------------------------------------

register_model(DamperModel(
    "bingham", "Bingham: Coulomb (smoothed sign) + viscous + offset, linear in the drive",
    "Stanway, Sproston & Stevens (1987), J. Electrostatics 20, 167–184 (form as in Spencer et "
    "al. 1997, Eq. 1); the sign smoothed as tanh(ẋ/ε)",
    (ModelKey("fc_a", "nonneg", "N", "Coulomb (yield) force f_c at zero drive"),
     ModelKey("fc_b", "nonneg", "N/V", "drive slope of f_c"),
     ModelKey("c0a", "nonneg", "N·s/m", "post-yield viscous damping c0 at zero drive"),
     ModelKey("c0b", "nonneg", "N·s/(m·V)", "drive slope of c0"),
     ModelKey("eps", "positive", "m/s", "velocity scale ε of the smoothed sign tanh(ẋ/ε)"),
     ModelKey("f0", "signed", "N", "force offset f0 (accumulator preload)")),
    rest_force=lambda p: p["f0"]))

register_model(DamperModel(
    "kwok-tanh", "hyperbolic tangent (Kwok et al. 2006): viscous + stiffness + tanh hysteresis",
    "Kwok, Ha, Nguyen, Li & Samali (2006), Sens. Actuators A 132, 441–451: "
    "F = c·ẋ + k·x + α·tanh(β·ẋ + δ·sgn(x)) + f0; sgn smoothed as tanh(x/x_eps)",
    (ModelKey("c_a", "nonneg", "N·s/m", "viscous damping c at zero drive"),
     ModelKey("c_b", "nonneg", "N·s/(m·V)", "drive slope of c"),
     ModelKey("k_a", "nonneg", "N/m", "stiffness k at zero drive"),
     ModelKey("k_b", "signed", "N/(m·V)", "drive slope of k"),
     ModelKey("alpha_a", "nonneg", "N", "hysteresis force scale α at zero drive"),
     ModelKey("alpha_b", "nonneg", "N/V", "drive slope of α"),
     ModelKey("beta", "positive", "s/m", "hysteresis slope β on the velocity"),
     ModelKey("delta", "nonneg", "dimensionless", "hysteresis width δ (the sgn(x) shift)"),
     ModelKey("x_eps", "positive", "m", "displacement scale of the smoothed sgn(x)"),
     ModelKey("f0", "signed", "N", "force offset f0")),
    rest_force=lambda p: p["f0"]))

register_model(DamperModel(
    "bouc-wen", "simple Bouc–Wen with exponent n (Spencer et al. 1997, Eqs. 2–3)",
    "Spencer, Dyke, Sain & Carlson (1997), J. Eng. Mech. 123(3), 230–238, Eqs. 2–3: "
    "F = c0·ẋ + k0·(x − x0) + α·z, ż = −γ|ẋ|z|z|ⁿ⁻¹ − βẋ|z|ⁿ + Aẋ",
    (ModelKey("c0a", "nonneg", "N·s/m", "viscous damping c0 at zero drive"),
     ModelKey("c0b", "nonneg", "N·s/(m·V)", "drive slope of c0"),
     ModelKey("k0", "nonneg", "N/m", "stiffness k0"),
     ModelKey("x0", "signed", "m", "initial displacement x0 of the stiffness k0"),
     ModelKey("alpha_a", "nonneg", "N/m", "Bouc–Wen gain α at zero drive"),
     ModelKey("alpha_b", "nonneg", "N/(m·V)", "drive slope of α"),
     ModelKey("gamma", "signed", "m⁻ⁿ", "Bouc–Wen shape parameter γ"),
     ModelKey("beta", "signed", "m⁻ⁿ", "Bouc–Wen shape parameter β"),
     ModelKey("A", "positive", "dimensionless", "Bouc–Wen parameter A"),
     ModelKey("n", "positive", "dimensionless", "Bouc–Wen exponent n (>= 1; n = 2 exact map)")),
    rest_force=lambda p: -p["k0"] * p["x0"], check=_bouc_wen_check))


# --- Spencer's model with polynomial laws in the drive (``spencer_laws.py``, §3.13) ---------

_SPENCER_KEYS = (
    ModelKey("c0a", "positive", "N·s/m", "viscous damping c0 at zero drive (Eq. 13)"),
    ModelKey("c0b", "nonneg", "N·s/(m·V)", "drive slope of c0"),
    ModelKey("k0", "nonneg", "N/m", "accumulator stiffness k0"),
    ModelKey("c1a", "positive", "N·s/m", "pre-yield damping c1 at zero drive"),
    ModelKey("c1b", "nonneg", "N·s/(m·V)", "drive slope of c1"),
    ModelKey("k1", "nonneg", "N/m", "stiffness k1"),
    ModelKey("x0", "signed", "m", "initial displacement x0 of k1"),
    ModelKey("alpha_a", "nonneg", "N/m", "Bouc–Wen gain α at zero drive"),
    ModelKey("alpha_b", "nonneg", "N/(m·V)", "drive slope of α"),
    ModelKey("gamma", "signed", "m⁻²", "Bouc–Wen shape parameter γ"),
    ModelKey("beta", "signed", "m⁻²", "Bouc–Wen shape parameter β"),
    ModelKey("A", "positive", "dimensionless", "Bouc–Wen parameter A"),
    ModelKey("n", "positive", "dimensionless", "Bouc–Wen exponent n (must be 2: the closed-form map)"))
_QUADRATIC_KEYS = (
    ModelKey("c0c", "signed", "N·s/(m·V²)", "u² coefficient of c0"),
    ModelKey("c1c", "signed", "N·s/(m·V²)", "u² coefficient of c1"),
    ModelKey("alpha_c", "signed", "N/(m·V²)", "u² coefficient of α"))
_CUBIC_KEYS = (
    ModelKey("c0d", "signed", "N·s/(m·V³)", "u³ coefficient of c0"),
    ModelKey("c1d", "signed", "N·s/(m·V³)", "u³ coefficient of c1"),
    ModelKey("alpha_d", "signed", "N/(m·V³)", "u³ coefficient of α"))
SPENCER_LAWS = ("spencer-quadratic", "spencer-cubic")  # packed for the Spencer kernels


def law_problem(p: Mapping[str, float], u_max: float) -> str:
    """"" when c0(u) > 0, c1(u) > 0 and α(u) ≥ 0 at every drive u in [0, u_max] (V or A; 201
    points), else the reason (one line): a polynomial law may turn over inside the range."""
    for a, b, c, d in (("c0a", "c0b", "c0c", "c0d"), ("c1a", "c1b", "c1c", "c1d"),
                       ("alpha_a", "alpha_b", "alpha_c", "alpha_d")):
        for i in range(201):
            u = u_max * i / 200.0
            f = p[a] + p[b] * u + (p.get(c, 0.0) + p.get(d, 0.0) * u) * u * u
            if f < 0.0 or (f == 0.0 and a != "alpha_a"):
                return (f"has {a[:-2] if a.endswith('_a') else a[:-1]}(u) = {f:.4g} at u = {u:.4g} "
                        f"(drive range 0 … {u_max:g}): its law must stay positive")
    return ""


def _spencer_law_check(p: Mapping[str, float]) -> str:
    if p["n"] != 2.0:
        return f"n must be 2 (the closed-form Bouc–Wen map of the Spencer kernels), got {p['n']!r}"
    if p["gamma"] < 0.0 or p["beta"] + p["gamma"] <= 0.0:
        return ("needs gamma >= 0 and beta + gamma > 0 for a bounded z, "
                f"got gamma={p['gamma']!r}, beta={p['beta']!r}")
    return law_problem(p, p["i_max"]) if "i_max" in p else ""  # a voltage range is checked at packing


register_model(DamperModel(
    "spencer-quadratic", "Spencer modified Bouc–Wen, c0, c1, α quadratic in the drive",
    "Spencer, Dyke, Sain & Carlson (1997), J. Eng. Mech. 123(3), 230–238, Eqs. 10–14 with "
    "Eq. 13 quadratic in the drive",
    _SPENCER_KEYS + _QUADRATIC_KEYS, rest_force=lambda p: -p["k1"] * p["x0"], check=_spencer_law_check))

register_model(DamperModel(
    "spencer-cubic", "Spencer modified Bouc–Wen, c0, c1, α cubic in the drive",
    "Spencer, Dyke, Sain & Carlson (1997), J. Eng. Mech. 123(3), 230–238, Eqs. 10–14 with "
    "Eq. 13 cubic in the drive",
    _SPENCER_KEYS + _QUADRATIC_KEYS + _CUBIC_KEYS, rest_force=lambda p: -p["k1"] * p["x0"],
    check=_spencer_law_check))
