"""Rolling resistance ``Fx = -f_r F_z tanh(v_x / v_fade)``: the one copy in vehsim.

Used by the vehicle (``VehicleParams.rolling_resistance_coefficient``) and, as the
:class:`RollingResistance` effect, by the diagnosis candidate ``rolling_resistance``. It acts through
the wheel centre (a motion resistance, :func:`vehsim.tires.is_motion_resistance`), opposes travel,
is proportional to the load, and fades out below :data:`FADE_SPEED_MPS` so that a car at rest is
not pushed backwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..kernels import law
from .base import KernelEffect
from .effects import speed_fade_law

__all__ = ["FADE_SPEED_MPS", "rolling_resistance_law", "RollingResistance", "rolling_resistance_kernel"]

#: Speed below which the rolling resistance fades out smoothly [m/s] (the vehicle's default
#: low-speed regularisation; at 0.5 m/s the force is 76 % of ``f_r F_z``, above 1.5 m/s > 99.5 %).
FADE_SPEED_MPS = 0.5


@law
def rolling_resistance_law(Fz, vx, coefficient, fade_speed_mps):
    """``Fx = -f_r F_z tanh(v_x / v_fade)`` [N]."""
    return -coefficient * Fz * speed_fade_law(vx, fade_speed_mps)


def rolling_resistance_kernel(kin, p):
    """Kernel of :class:`RollingResistance`: longitudinal only."""
    Fx = rolling_resistance_law(kin.Fz, kin.vx, p.coefficient, p.fade_speed_mps)
    return Fx, 0.0 * kin.Fz   # +0.0 (Fz >= 0)


@dataclass(frozen=True)
class RollingResistance(KernelEffect):
    """Rolling resistance as a tire effect, :func:`rolling_resistance_law`, a motion resistance.

    Parameters
    ----------
    coefficient : float
        f_r [-], >= 0 (about 0.01 on asphalt).
    """

    coefficient: float = 0.0
    name: str = "rolling_resistance"

    fit_bounds: ClassVar[dict] = {"coefficient": (0.0, 0.3)}
    #: Passenger-car tires from asphalt (0.01) to deep snow (docs/tires.md, "Plausible ranges").
    plausible_bounds: ClassVar[dict] = {"coefficient": (0.005, 0.1)}
    #: Acts on the car through the axle, not on the wheel spin (as the vehicle's own term).
    motion_resistance: ClassVar[bool] = True
    kernel = staticmethod(rolling_resistance_kernel)

    def __post_init__(self):
        if not (np.isfinite(self.coefficient) and self.coefficient >= 0):
            raise ValueError(f"RollingResistance.coefficient must be a finite number >= 0, got {self.coefficient!r}")

    def derived(self) -> dict:
        """The fade speed, :data:`FADE_SPEED_MPS` (the vehicle's, not a parameter of the effect)."""
        return {"fade_speed_mps": FADE_SPEED_MPS}
