"""A user's own law that *replaces* a built-in effect: rubber-snow friction that falls with sliding speed.

The thesis's rubber-snow brush (Eq. 5.1-5.2) has one friction coefficient. Measured rubber-snow
friction falls as the sliding speed rises (frictional heating melts a water film), so a tire
engineer may want to test a brush whose sliding friction depends on the sliding speed ``v_s``:

    mu_k(v_s) = mu_0 / (1 + v_s / v_ref),   mu_s = mu_0 (adhesion limit, Eq. 4.20)

This is not a force on top of the rubber-snow brush but a different law for it, so the effect
declares ``replaces = "rubber_snow"``: vehsim swaps it in for the built-in brush, labels the model
``double[rubber_snow->speed_friction]`` and refits its parameters with the rest of the base. As
``v_ref -> inf`` it is the thesis's brush again. The brush formulas are vehsim's own
(:func:`vehsim.tires.brush_law`, Eq. 4.24-4.29), called with one friction coefficient per state.

It is written as a :class:`vehsim.tires.KernelEffect`: the dataclass's numeric fields are the
parameters, ``kernel(kin, p)`` is the force law (it reads them as ``p.mu_0``, ...), and both the
numpy and the compiled engine run that one function.

Use it without editing vehsim::

    vehsim diagnose data.csv --base double --effect speed_friction.py:SpeedFriction
    vehsim fit data.csv --model double --effect speed_friction.py:SpeedFriction

or in Python: ``make_tire("double").with_effect(SpeedFriction())``.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vehsim.tires import KernelEffect, brush_law
from vehsim.tires.kinematics import rolling_speed_law


@dataclass(frozen=True)
class SpeedFriction(KernelEffect):
    """Rubber-snow brush with ``mu_k = mu_0 / (1 + v_s / v_ref)``; replaces ``rubber_snow``.

    Parameters
    ----------
    mu_0 : float
        Friction coefficient at vanishing sliding speed [-], > 0 (Table 5.1 Nordic: 0.3105).
    v_ref_mps : float
        Sliding speed at which the sliding friction has halved [m/s], > 0.
    stiffness_x_per_load, stiffness_y_per_load : float
        Lumped slip stiffness ``2 a^2 c_p / F_z`` of the rubber-snow contact [-] (Table 5.1).
    """

    mu_0: float = 0.3105
    v_ref_mps: float = 20.0
    stiffness_x_per_load: float = 9.2756
    stiffness_y_per_load: float = 8.2018
    name: str = "speed_friction"

    # the built-in effect this law takes the place of
    replaces: ClassVar[str] = "rubber_snow"
    # the parameters vehsim may fit, with their physical bounds
    fit_bounds: ClassVar[dict] = {"mu_0": (0.01, 1.5), "v_ref_mps": (0.5, 500.0),
                                  "stiffness_x_per_load": (0.1, 60.0), "stiffness_y_per_load": (0.1, 60.0)}
    # optional: the range a real rubber-snow contact has (as the built-in rubber_snow's)
    plausible_bounds: ClassVar[dict] = {"mu_0": (0.1, 0.6), "v_ref_mps": (1.0, 500.0),
                                        "stiffness_x_per_load": (3.0, 30.0), "stiffness_y_per_load": (3.0, 25.0)}

    def __post_init__(self):
        for field in ("mu_0", "v_ref_mps", "stiffness_x_per_load", "stiffness_y_per_load"):
            if not getattr(self, field) > 0:
                raise ValueError(f"SpeedFriction.{field} must be > 0, got {getattr(self, field)!r}")

    def kernel(kin, p):
        """Forces [N] for a wheel state ``kin`` (arrays, or one wheel when compiled)."""
        rolling = rolling_speed_law(kin.slip_ratio, kin.vx)                   # R_e w, Eq. (4.3)
        sliding_speed = np.hypot(kin.sigma_x, kin.sigma_y) * rolling         # |v_s|, Eq. (4.5)-(4.7)
        mu_kinetic = p.mu_0 / (1.0 + sliding_speed / p.v_ref_mps)
        return brush_law(kin.sigma_x, kin.sigma_y, kin.Fz, kin.cos_beta, kin.sin_beta, p.mu_0, mu_kinetic,
                         p.stiffness_x_per_load, p.stiffness_y_per_load)
