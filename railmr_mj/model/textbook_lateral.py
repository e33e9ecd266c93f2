"""The textbook lateral models: a free wheelset, a restrained wheelset, a rigid two-axle bogie.

docs/model.md §10. Each factory returns the :class:`SecondOrderSystem` M q̈ + C q̇ + K q = 0 of
the model at forward speed V (m/s), its creep and gravitational forces taken from
:func:`railmr_mj.model.wheel_rail.wheelset_creep_matrices` (never re-derived here), so the
stability analysis (``railmr_mj.analysis.stability``) and the closed forms below test the one
contact law the full vehicle uses. Coordinates: y lateral (m, positive left), ψ yaw (rad,
positive about +z), as in ``wheel_rail``.

Closed forms (``*_critical_speed``): every model here has M = diag(m, I), a damping matrix
C = diag(c_y, c_ψ)/V and a stiffness matrix K with constant entries (spin creep f23 = 0), so its
characteristic polynomial det(M λ² + C λ + K) = a4 λ⁴ + a3 λ³ + a2 λ² + a1 λ + a0 has

    a4 = m·I,  a3 = α3/V,  a2 = β + γ/V²,  a1 = α1/V,  a0 = K_yy·K_ψψ − K_yψ·K_ψy
    α3 = m·c_ψ + I·c_y,  α1 = c_y·K_ψψ + c_ψ·K_yy,  β = m·K_ψψ + I·K_yy,  γ = c_y·c_ψ

and the Routh–Hurwitz condition of a quartic, a_i > 0 and Δ3 = a3·a2·a1 − a4·a1² − a3²·a0 > 0,
becomes (Δ3 = [α1·α3·γ/V² − (a4·α1² + a0·α3² − α1·α3·β)]/V²) one threshold:

    V_c² = α1·α3·γ / (a4·α1² + a0·α3² − α1·α3·β)

(stable below V_c; no threshold when the denominator is ≤ 0), with the hunting frequency there
ω_c² = α1/α3 (a purely imaginary root of the quartic). This is railmr's own derivation, checked
against the eigenvalues in ``tests/test_lateral_anchors.py``. In the limit of large creep
coefficients (creep forces ≫ suspension forces) it tends to Wickens' published forms, kept as
``wickens_*`` for comparison (docs/model.md §10.3).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from railmr_mj.messages import unknown_name
from railmr_mj.model.lateral_time import ContactAxle, NonlinearLateralModel
from railmr_mj.model.params import ParamsError, read_toml
from railmr_mj.model.second_order import SecondOrderSystem
from railmr_mj.model.wheel_rail import WheelRailContact, wheelset_creep_matrices
from railmr_mj.model.wheel_rail_nonlinear import NonlinearContact

__all__ = ["nonlinear_contact", "Wheelset", "Restraint", "Bogie", "free_wheelset", "restrained_wheelset",
           "rigid_bogie", "QuarticThreshold", "quartic_threshold",
           "restrained_wheelset_critical_speed", "rigid_bogie_critical_speed",
           "wickens_wheelset_critical_speed", "wickens_bogie_critical_speed",
           "without_gravitational_stiffness", "TextbookParams", "load_textbook", "DATA_FILE",
           "free_wheelset_nonlinear", "restrained_wheelset_nonlinear", "rigid_bogie_nonlinear"]

DATA_FILE = "lateral_textbook.toml"  # in railmr_mj/model/data


@dataclass(frozen=True)
class Wheelset:
    """A wheelset's inertia.

    Attributes
    ----------
    mass : float
        m (kg).
    yaw_inertia : float
        I, about the vertical axis through its centre (kg·m²).
    """

    mass: float
    yaw_inertia: float

    def __post_init__(self) -> None:
        _positive(self, "mass", "yaw_inertia")


@dataclass(frozen=True)
class Restraint:
    """Springs from a body to a fixed frame (the "car body held still" of the textbooks).

    Attributes
    ----------
    lateral : float
        k_y (N/m), ≥ 0.
    yaw : float
        k_ψ (N·m/rad), ≥ 0.
    """

    lateral: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lateral", "yaw"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"restraint {name} stiffness must be >= 0, got {value!r}")


@dataclass(frozen=True)
class Bogie:
    """A rigid two-axle bogie: a frame carrying two wheelsets at x = ±a.

    Attributes
    ----------
    frame_mass : float
        Bogie-frame mass (kg), without the wheelsets.
    frame_yaw_inertia : float
        Bogie-frame yaw inertia about its centre (kg·m²), without the wheelsets.
    semi_wheelbase : float
        a, half the distance between the axles (m); the wheelbase is 2a.
    wheelset : Wheelset
        Each of the two wheelsets (they add 2m to the mass and 2(I + m·a²) to the yaw inertia).
    """

    frame_mass: float
    frame_yaw_inertia: float
    semi_wheelbase: float
    wheelset: Wheelset

    def __post_init__(self) -> None:
        _positive(self, "frame_mass", "frame_yaw_inertia", "semi_wheelbase")

    @property
    def mass(self) -> float:
        """Total mass of frame and wheelsets (kg)."""
        return self.frame_mass + 2.0 * self.wheelset.mass

    @property
    def yaw_inertia(self) -> float:
        """Total yaw inertia about the bogie centre (kg·m²), the wheelsets by parallel axes."""
        w = self.wheelset
        return self.frame_yaw_inertia + 2.0 * (w.yaw_inertia + w.mass * self.semi_wheelbase ** 2)


def _positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{type(obj).__name__.lower()} {name} must be > 0, got {value!r}")


def _no_creep(contact: WheelRailContact) -> tuple[np.ndarray, np.ndarray]:
    """(C, K) of the contact with its creep forces removed: only the gravitational stiffness,
    the conservative part (docs/model.md §10.1)."""
    return np.zeros((2, 2)), np.diag([contact.lateral_gravitational_stiffness,
                                      -contact.gravitational_yaw_stiffness])


def _contact(speed: float, contact: WheelRailContact, creep: bool) -> tuple[np.ndarray, np.ndarray]:
    if not creep:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"forward speed must be > 0 m/s, got {speed!r}")
        return _no_creep(contact)
    return wheelset_creep_matrices(speed, contact)


def free_wheelset(speed: float, contact: WheelRailContact, wheelset: Wheelset,
                  creep: bool = True) -> SecondOrderSystem:
    """A single wheelset on the track, held by its creep forces only (Klingel's wheelset).

    Parameters
    ----------
    speed : float
        Forward speed V (m/s, > 0).
    contact : WheelRailContact
        The wheel–rail contact.
    wheelset : Wheelset
        Mass (kg) and yaw inertia (kg·m²).
    creep : bool
        False: the creep forces removed (only the gravitational stiffness remains).

    Returns
    -------
    SecondOrderSystem
        q = (y, ψ) in (m, rad).
    """
    return restrained_wheelset(speed, contact, wheelset, Restraint(), creep)


def restrained_wheelset(speed: float, contact: WheelRailContact, wheelset: Wheelset,
                        restraint: Restraint, creep: bool = True) -> SecondOrderSystem:
    """A single wheelset held to a fixed frame by a lateral and a yaw spring (Wickens).

    Parameters
    ----------
    speed : float
        Forward speed V (m/s, > 0).
    contact : WheelRailContact
        The wheel–rail contact.
    wheelset : Wheelset
        Mass (kg) and yaw inertia (kg·m²).
    restraint : Restraint
        k_y (N/m) and k_ψ (N·m/rad) to the fixed frame.
    creep : bool
        False: the creep forces removed (springs and gravitational stiffness remain).

    Returns
    -------
    SecondOrderSystem
        q = (y, ψ) in (m, rad).
    """
    c, k = _contact(speed, contact, creep)
    return SecondOrderSystem(
        mass=np.diag([wheelset.mass, wheelset.yaw_inertia]),
        damping=c,
        stiffness=k + np.diag([restraint.lateral, restraint.yaw]),
        dofs=("y_w", "psi_w"),
        labels=("wheelset lateral", "wheelset yaw"))


def _axle_transform(x: float) -> np.ndarray:
    """T of (y_i, ψ_i) = T·(y, ψ) for an axle at x (m, forward) on a rigid frame: a point
    ahead of the centre moves left by x·ψ when the frame yaws by ψ about +z."""
    return np.array([[1.0, x], [0.0, 1.0]])


def rigid_bogie(speed: float, contact: WheelRailContact, bogie: Bogie,
                restraint: Restraint = Restraint(), creep: bool = True) -> SecondOrderSystem:
    """A rigid two-axle bogie (both wheelsets fixed in one frame), optionally sprung to a
    fixed frame at its centre (Wickens' rigid bogie).

    Each wheelset's contact forces (``wheelset_creep_matrices``) are carried to the bogie
    centre by the axle transform T(x) at x = ±a: C = Σ Tᵀ·C_w·T, K = Σ Tᵀ·K_w·T.

    Parameters
    ----------
    speed : float
        Forward speed V (m/s, > 0).
    contact : WheelRailContact
        The wheel–rail contact of each wheelset.
    bogie : Bogie
        Frame, wheelsets and semi-wheelbase a (m).
    restraint : Restraint
        k_y (N/m) and k_ψ (N·m/rad) from the bogie centre to the fixed frame.
    creep : bool
        False: the creep forces removed.

    Returns
    -------
    SecondOrderSystem
        q = (y, ψ) of the bogie centre in (m, rad).
    """
    c_w, k_w = _contact(speed, contact, creep)
    damping = np.zeros((2, 2))
    stiffness = np.diag([restraint.lateral, restraint.yaw])
    for x in (bogie.semi_wheelbase, -bogie.semi_wheelbase):
        t = _axle_transform(x)
        damping = damping + t.T @ c_w @ t
        stiffness = stiffness + t.T @ k_w @ t
    return SecondOrderSystem(
        mass=np.diag([bogie.mass, bogie.yaw_inertia]),
        damping=damping, stiffness=stiffness,
        dofs=("y_b", "psi_b"), labels=("bogie lateral", "bogie yaw"))


# --- the same models with nonlinear contact (docs/model.md §10.7) ----------------------------

def restrained_wheelset_nonlinear(contact: WheelRailContact, wheelset: Wheelset,
                                  restraint: Restraint,
                                  nonlinear: NonlinearContact) -> NonlinearLateralModel:
    """:func:`restrained_wheelset` with saturated creep and flange contact: its springs as the
    suspension, the contact on (y, ψ) itself (T = I). ``linearised(V)`` is
    ``restrained_wheelset(V, …)``'s system.

    Parameters
    ----------
    contact : WheelRailContact
        The linear contact (Kalker coefficients, conicity, gravitational stiffness).
    wheelset : Wheelset
        Mass (kg) and yaw inertia (kg·m²).
    restraint : Restraint
        k_y (N/m) and k_ψ (N·m/rad) to the fixed frame.
    nonlinear : NonlinearContact
        μ, flange clearance (m), stiffness (N/m) and damping (N·s/m).
    """
    suspension = SecondOrderSystem(
        mass=np.diag([wheelset.mass, wheelset.yaw_inertia]), damping=np.zeros((2, 2)),
        stiffness=np.diag([restraint.lateral, restraint.yaw]),
        dofs=("y_w", "psi_w"), labels=("wheelset lateral", "wheelset yaw"))
    return NonlinearLateralModel(suspension, (ContactAxle("wheelset", np.eye(2), contact),),
                                 nonlinear)


def free_wheelset_nonlinear(contact: WheelRailContact, wheelset: Wheelset,
                            nonlinear: NonlinearContact) -> NonlinearLateralModel:
    """:func:`free_wheelset` with saturated creep and flange contact (no springs)."""
    return restrained_wheelset_nonlinear(contact, wheelset, Restraint(), nonlinear)


def rigid_bogie_nonlinear(contact: WheelRailContact, bogie: Bogie, restraint: Restraint,
                          nonlinear: NonlinearContact) -> NonlinearLateralModel:
    """:func:`rigid_bogie` with saturated creep and flange contact on each wheelset: the
    springs at the centre as the suspension, the two contacts on T(±a)·(y, ψ). The flange acts
    on each wheelset's own lateral displacement y ± a·ψ.

    Parameters
    ----------
    contact : WheelRailContact
        The linear contact of each wheelset.
    bogie : Bogie
        Frame, wheelsets and semi-wheelbase a (m).
    restraint : Restraint
        k_y (N/m) and k_ψ (N·m/rad) from the bogie centre to the fixed frame.
    nonlinear : NonlinearContact
        μ, flange clearance (m), stiffness (N/m) and damping (N·s/m).
    """
    suspension = SecondOrderSystem(
        mass=np.diag([bogie.mass, bogie.yaw_inertia]), damping=np.zeros((2, 2)),
        stiffness=np.diag([restraint.lateral, restraint.yaw]),
        dofs=("y_b", "psi_b"), labels=("bogie lateral", "bogie yaw"))
    a = bogie.semi_wheelbase
    axles = (ContactAxle("leading", _axle_transform(a), contact),
             ContactAxle("trailing", _axle_transform(-a), contact))
    return NonlinearLateralModel(suspension, axles, nonlinear)


# --- closed forms ---------------------------------------------------------------------------

@dataclass(frozen=True)
class QuarticThreshold:
    """The Routh–Hurwitz threshold of a (y, ψ) model (module docstring).

    Attributes
    ----------
    critical_speed : float
        V_c (m/s); ``math.inf`` when the model is stable at every speed, 0 when at none.
    frequency : float
        Hunting frequency at V_c, ω_c/2π = √(α1/α3)/2π (Hz).
    """

    critical_speed: float
    frequency: float


def quartic_threshold(system_at_unit_speed: SecondOrderSystem) -> QuarticThreshold:
    """V_c and the hunting frequency of a 2-DOF model whose C ∝ 1/V and K is constant.

    Parameters
    ----------
    system_at_unit_speed : SecondOrderSystem
        The model at V = 1 m/s (so its damping matrix is V·C). M and C must be diagonal
        (no spin creep f23, which couples ẏ and ψ̇).

    Returns
    -------
    QuarticThreshold
    """
    s = system_at_unit_speed
    for name in ("mass", "damping"):
        m = getattr(s, name)
        if m.shape != (2, 2) or m[0, 1] != 0 or m[1, 0] != 0:
            raise ValueError(f"the closed form needs a diagonal 2x2 {name} matrix (f23 = 0)")
    m, inertia = s.mass[0, 0], s.mass[1, 1]
    cy, cpsi = s.damping[0, 0], s.damping[1, 1]
    k = s.stiffness
    a4 = m * inertia
    a0 = k[0, 0] * k[1, 1] - k[0, 1] * k[1, 0]
    alpha3 = m * cpsi + inertia * cy
    alpha1 = cy * k[1, 1] + cpsi * k[0, 0]
    beta = m * k[1, 1] + inertia * k[0, 0]
    gamma = cy * cpsi
    if alpha1 <= 0 or a0 <= 0:
        return QuarticThreshold(0.0, 0.0)  # a1 or a0 not positive: unstable at every speed
    frequency = math.sqrt(alpha1 / alpha3) / (2.0 * math.pi)
    denominator = a4 * alpha1 ** 2 + a0 * alpha3 ** 2 - alpha1 * alpha3 * beta
    if denominator <= 0:
        return QuarticThreshold(math.inf, frequency)
    return QuarticThreshold(math.sqrt(alpha1 * alpha3 * gamma / denominator), frequency)


def restrained_wheelset_critical_speed(contact: WheelRailContact, wheelset: Wheelset,
                                       restraint: Restraint) -> QuarticThreshold:
    """The restrained wheelset's V_c (m/s) and hunting frequency (Hz) in closed form."""
    return quartic_threshold(restrained_wheelset(1.0, contact, wheelset, restraint))


def rigid_bogie_critical_speed(contact: WheelRailContact, bogie: Bogie,
                               restraint: Restraint) -> QuarticThreshold:
    """The rigid bogie's V_c (m/s) and hunting frequency (Hz) in closed form."""
    return quartic_threshold(rigid_bogie(1.0, contact, bogie, restraint))


def wickens_wheelset_critical_speed(contact: WheelRailContact, wheelset: Wheelset,
                                    restraint: Restraint) -> float:
    """Wickens' restrained wheelset in the large-creep limit (m/s), no gravitational stiffness:

        V_c² = (r0·b0/λe) · (f22·k_ψ + f11·b0²·k_y) / (f11·b0²·m + f22·I)
    """
    c, w, r = contact, wheelset, restraint
    b0 = c.semi_gauge
    value = (c.rolling_radius * b0 / c.conicity) * (c.f22 * r.yaw + c.f11 * b0 ** 2 * r.lateral) \
        / (c.f11 * b0 ** 2 * w.mass + c.f22 * w.yaw_inertia)
    return math.sqrt(value)


def wickens_bogie_critical_speed(contact: WheelRailContact, bogie: Bogie,
                                 restraint: Restraint) -> float:
    """Wickens' rigid bogie in the large-creep limit (m/s), no gravitational stiffness:

        V_c² = (r0/(λe·b0·f11)) · F·(f22·k_ψ + F·k_y) / (m·F + I·f22),  F = f11·b0² + f22·a²

    with m and I the bogie's total mass and yaw inertia.
    """
    c, r = contact, restraint
    big_f = c.f11 * c.semi_gauge ** 2 + c.f22 * bogie.semi_wheelbase ** 2
    value = (c.rolling_radius / (c.conicity * c.semi_gauge * c.f11)) * big_f \
        * (c.f22 * r.yaw + big_f * r.lateral) / (bogie.mass * big_f + bogie.yaw_inertia * c.f22)
    return math.sqrt(value)


def without_gravitational_stiffness(contact: WheelRailContact) -> WheelRailContact:
    """The contact with k_gy = k_gψ = 0 (the textbooks' closed forms neglect them)."""
    return replace(contact, gravitational_stiffness=0.0, gravitational_yaw_stiffness=0.0)


# --- parameters -----------------------------------------------------------------------------

@dataclass(frozen=True)
class TextbookParams:
    """The textbook models' parameters (``model/data/lateral_textbook.toml``).

    Attributes
    ----------
    contact : WheelRailContact
        The wheel–rail contact of every wheelset.
    wheelset : Wheelset
        The wheelset (also the bogie's two).
    restraint : Restraint
        The restrained wheelset's springs.
    bogie : Bogie
        The rigid bogie.
    bogie_restraint : Restraint
        The bogie's springs to the fixed frame.
    nonlinear : NonlinearContact
        Creep saturation and flange contact of every wheelset (the ``[nonlinear]`` section).
    """

    contact: WheelRailContact
    wheelset: Wheelset
    restraint: Restraint
    bogie: Bogie
    bogie_restraint: Restraint
    nonlinear: NonlinearContact


# TOML section → its keys (the file's [bogie] holds both the Bogie and its Restraint).
_KEYS = {
    "contact": ("f11", "f22", "conicity", "rolling_radius", "semi_gauge", "axle_load"),
    "wheelset": ("mass", "yaw_inertia"),
    "restraint": ("lateral", "yaw"),
    "bogie": ("frame_mass", "frame_yaw_inertia", "semi_wheelbase", "lateral", "yaw"),
    "nonlinear": ("friction", "flange_clearance", "flange_stiffness", "flange_damping",
                  "normal_load"),
}


_REQUIRED_NONLINEAR = ("friction", "flange_clearance", "flange_stiffness")  # the others have defaults


def _merge(values: dict[str, dict[str, float]], overrides: dict[str, Any], source: str) -> None:
    for section, table in overrides.items():
        if section not in _KEYS:
            raise ParamsError(f"{source}: " + unknown_name("section", section, _KEYS))
        if not isinstance(table, dict):
            raise ParamsError(f"{source}: [{section}] must be a table of numbers")
        for key, value in table.items():
            if key not in _KEYS[section]:
                raise ParamsError(f"{source}: " + unknown_name(f"key in [{section}]", key,
                                                                _KEYS[section]))
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParamsError(f"{source}: [{section}] {key} must be a number, got {value!r}")
            values.setdefault(section, {})[key] = float(value)


def nonlinear_contact(layers: Sequence[tuple[str, Mapping[str, Any]]]) -> NonlinearContact:
    """The ``[nonlinear]`` table of ``layers`` ((source, table) in order, later keys winning),
    checked as :func:`load_textbook` checks its own (any other model's file can hold one).

    Raises
    ------
    ParamsError
        An unknown key, a value that is not a number or out of its range, a missing key.
    """
    values: dict[str, dict[str, float]] = {}
    source = "[nonlinear]"
    for source, table in layers:
        _merge(values, {"nonlinear": table}, source)
    table = values.get("nonlinear", {})
    missing = [k for k in _REQUIRED_NONLINEAR if k not in table]
    if missing:
        raise ParamsError(f"{source}: [nonlinear] is missing {', '.join(missing)}")
    try:
        return NonlinearContact(**table)
    except ValueError as exc:
        raise ParamsError(f"{source}: [nonlinear] {exc}") from None


def load_textbook(path: str | Path | None = None) -> TextbookParams:
    """The shipped textbook parameters, with ``path``'s keys (same sections) overriding them.

    Raises
    ------
    ParamsError
        An unreadable file, an unknown section or key, a value that is not a number or out of
        its range.
    """
    shipped = tomllib.loads(resources.files("railmr_mj.model.data").joinpath(DATA_FILE)
                            .read_text(encoding="utf-8"))
    values: dict[str, dict[str, float]] = {}
    _merge(values, shipped, DATA_FILE)
    source = DATA_FILE
    if path is not None:
        source = str(path)
        _merge(values, read_toml(Path(path)), source)
    b = dict(values["bogie"])
    try:
        wheelset = Wheelset(**values["wheelset"])
        return TextbookParams(
            contact=WheelRailContact(**values["contact"]),
            wheelset=wheelset,
            restraint=Restraint(**values["restraint"]),
            bogie=Bogie(b["frame_mass"], b["frame_yaw_inertia"], b["semi_wheelbase"], wheelset),
            bogie_restraint=Restraint(b["lateral"], b["yaw"]),
            nonlinear=NonlinearContact(**values["nonlinear"]))
    except ValueError as exc:
        raise ParamsError(f"{source}: {exc}") from None
