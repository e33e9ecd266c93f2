"""Two-state (on–off) skyhook, per damper (Karnopp, Crosby & Harwood 1974).

f_d = −c_sky·v_c, v_c the absolute velocity of the car body above the damper; the damper is at
Vmax when f_d·δ̇ < 0 (v_c·δ̇ > 0), else at 0 V. Velocities from band-limited integration of the
measured accelerations (:mod:`controllers.velocity_estimate`).
"""

from __future__ import annotations

import numpy as np

from railmr_mj.model.params import Params

from .velocity_law import DesiredTerms, VelocityLaw

__all__ = ["Skyhook", "make"]

CITATION = ("Karnopp, Crosby & Harwood (1974), Vibration control using semi-active force "
            "generators, J. Eng. Ind. 96(2), 619–626")


class Skyhook(VelocityLaw):
    def desired(self, qd: np.ndarray) -> np.ndarray:
        return -self.gains.c_sky * self.kin.car_velocity(qd)

    def terms(self) -> DesiredTerms:
        return DesiredTerms(a_car=-self.gains.c_sky)


def make(params: Params, dt: float, wheelset_input: str) -> Skyhook:
    return Skyhook(params, dt)
