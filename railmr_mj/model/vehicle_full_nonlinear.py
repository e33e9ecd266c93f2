"""The full vehicle (docs/model.md §11) with nonlinear wheel–rail contact (§10.7).

One job: the adapter from the full vehicle's description to a
:class:`~railmr_mj.model.lateral_time.NonlinearLateralModel`, by the route the textbook models
take. The suspension is :func:`~railmr_mj.model.vehicle_full.full_vehicle_system` without its
contacts' blocks (:func:`~railmr_mj.model.analytic.contact_matrices` subtracted: what is left
does not depend on speed), its yaw dampers' force states kept; each contact's rows T = [J_y; J_ψ]
are the wheelset centre's lateral attachment row and yaw rotation row, as the contact rule of
``analytic`` builds them. ``linearised(V)`` is then ``full_vehicle_system(params, V)``'s system
(tests/test_lateral_nonlinear.py: equal matrices).
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from railmr_mj.model.analytic import contact_matrices
from railmr_mj.model.lateral_time import ContactAxle, NonlinearLateralModel
from railmr_mj.model.params import read_toml
from railmr_mj.model.textbook_lateral import nonlinear_contact
from railmr_mj.model.vehicle import Y_AXIS, Z_AXIS, Attachment
from railmr_mj.model.vehicle_full import (
    LATERAL_DATA_FILE,
    NONLINEAR_SECTION,
    FullVehicleParams,
    full_vehicle,
    full_vehicle_system,
    load_full_params,
)
from railmr_mj.model.vehicle_kinematics import attachment_rows, rotation_row
from railmr_mj.model.wheel_rail_nonlinear import NonlinearContact

__all__ = ["full_vehicle_nonlinear", "load_full_nonlinear"]

_REFERENCE_SPEED = 50.0  # m/s: any speed; its contact blocks are subtracted again


def full_vehicle_nonlinear(params: FullVehicleParams, nonlinear: NonlinearContact) -> NonlinearLateralModel:
    """The full vehicle with saturated creep and flange contact on each of its four wheelsets.

    Parameters
    ----------
    params : FullVehicleParams
        The full vehicle (``vehicle_full.load_full_params``).
    nonlinear : NonlinearContact
        μ, flange clearance (m), stiffness (N/m), damping (N·s/m), the same on every wheelset.
    """
    vehicle = full_vehicle(params)
    system = full_vehicle_system(params, _REFERENCE_SPEED)
    c_roll, k_roll = contact_matrices(vehicle, _REFERENCE_SPEED)
    suspension = dataclasses.replace(system, damping=system.damping - c_roll,
                                     stiffness=system.stiffness - k_roll)
    axles = []
    for e in vehicle.contacts:
        centre = Attachment(e.wheelset, (0.0, 0.0, 0.0), e.name)
        rows = np.vstack([attachment_rows(vehicle, centre, Y_AXIS)[0],
                          rotation_row(vehicle, e.wheelset, centre.arm, Z_AXIS)])
        axles.append(ContactAxle(e.name, rows, e.contact))
    return NonlinearLateralModel(suspension, tuple(axles), nonlinear)


def load_full_nonlinear(path: str | Path | None = None) -> NonlinearLateralModel:
    """The full vehicle of ``load_full_params(path)`` with the ``[nonlinear]`` contact of the
    shipped ``data/lateral_vehicle.toml``, its keys overridden by ``path``'s ``[nonlinear]``.

    Raises
    ------
    ParamsError
        As ``load_full_params``; an unknown ``[nonlinear]`` key or a value out of its range.
    """
    params = load_full_params(path)  # first: it refuses an unreadable or unknown file
    shipped = tomllib.loads(resources.files("railmr_mj.model.data").joinpath(LATERAL_DATA_FILE)
                            .read_text(encoding="utf-8"))
    layers = [(LATERAL_DATA_FILE, shipped[NONLINEAR_SECTION])]
    if path is not None:
        layers.append((str(path), read_toml(Path(path)).get(NONLINEAR_SECTION, {})))
    return full_vehicle_nonlinear(params, nonlinear_contact(layers))
