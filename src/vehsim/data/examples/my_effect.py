"""A user's own tire effect for vehsim, in one function: viscous (rate-dependent) shear of the snow.

Snow is a viscoplastic material: its shear strength rises with the shear rate. The thesis's
future-work section asks for speed-dependent snow properties; none of vehsim's built-in effects
depends on speed (snow braking, bulldozing and digging are rate-independent, the brushes use a
single mu). This effect adds a force against the sliding velocity that grows with the sliding
speed and saturates:

    F = -mu_v * Fz * tanh(v_s / v_ref) * (cos beta, sin beta)

with ``v_s = |sigma| * R_e w`` the sliding speed of the contact (thesis Eq. 4.5-4.7) and ``beta``
its direction (Eq. 4.6). It vanishes at free rolling and at standstill.

Use it without editing vehsim::

    vehsim diagnose data.csv --base double --effect my_effect.py:ViscousShear --json
    vehsim ladder data.csv --base double --add my_effect.py:ViscousShear

or in Python: ``make_tire("double").with_effect(ViscousShear(mu_v=0.05))``.

The effect is one function (docs/tires.md, "Write your own effect"): its keyword defaults are its
parameters, ``FunctionEffect`` makes it an effect, and because it uses only arithmetic, numpy
ufuncs and vehsim's laws, the vehicle's compiled engine runs the same function per wheel
(``simulate(..., engine="numba")``).
"""

import numpy as np

from vehsim.tires import FunctionEffect
from vehsim.tires.kinematics import rolling_speed_law


def viscous_shear(kin, mu_v=0.05, v_ref_mps=2.0):
    """F = -mu_v Fz tanh(v_s / v_ref) against the sliding velocity (v_s: sliding speed, Eq. 4.5-4.7).

    mu_v: friction share gained at high sliding speed [-]; v_ref_mps: sliding speed at which 76 % of
    it is reached [m/s]. The rolling speed R_e w comes from the practical slip, Eq. (4.3).
    """
    sliding_speed = np.hypot(kin.sigma_x, kin.sigma_y) * rolling_speed_law(kin.slip_ratio, kin.vx)
    magnitude = mu_v * kin.Fz * np.tanh(sliding_speed / v_ref_mps)
    return -kin.cos_beta * magnitude, -kin.sin_beta * magnitude


# the effect: the parameters vehsim may fit, with their bounds, and the range real snow has
ViscousShear = FunctionEffect(viscous_shear, bounds={"mu_v": (0.0, 0.5), "v_ref_mps": (0.2, 20.0)},
                              plausible_bounds={"mu_v": (0.0, 0.2), "v_ref_mps": (0.5, 10.0)})
