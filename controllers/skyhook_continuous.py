"""Continuous skyhook, per damper: f_d = −c_sky·v_c, clipped to what the damper can give.

The voltage makes the damper's low-rate damping c1a + c1b·v deliver |f_d| at the present
deflection rate, within [0, Vmax], where f_d·δ̇ < 0; 0 V elsewhere
(:class:`controllers.velocity_law.VelocityLaw`).
"""

from __future__ import annotations

import numpy as np

from railmr_mj.model.params import Params

from .velocity_law import DesiredTerms, VelocityLaw

__all__ = ["ContinuousSkyhook", "make"]

CITATION = ("Karnopp et al. (1974); continuous (clipped) form as in Savaresi, Poussot-Vassal, "
            "Spelta, Sename & Dugard (2010), Semi-Active Suspension Control Design for Vehicles, §5")


class ContinuousSkyhook(VelocityLaw):
    continuous = True

    def desired(self, qd: np.ndarray) -> np.ndarray:
        return -self.gains.c_sky * self.kin.car_velocity(qd)

    def terms(self) -> DesiredTerms:
        return DesiredTerms(a_car=-self.gains.c_sky)


def make(params: Params, dt: float, wheelset_input: str) -> ContinuousSkyhook:
    return ContinuousSkyhook(params, dt)
