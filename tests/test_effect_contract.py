"""The effect contract (issue 15 item 1, issue 14 item 3): an effect is its fields, its bounds and one
kernel; FunctionEffect builds one from a function's signature; built-ins declare plausible ranges;
digging digs with the tire's own (fitted) rubber contact."""

import dataclasses
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.tires import BrushEffect, Digging, FunctionEffect, KernelEffect, make_tire
from vehsim.tires import compiled as ctire
from vehsim.tires.kinematics import kinematics_unchecked, point_kinematics
from vehsim.tires.rolling_resistance import RollingResistance


def states(n=200, seed=3):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(0, 8000, n), rng.uniform(0, 30, n))


def test_a_fitted_multi_tire_digs_with_its_fitted_rubber_contact():
    """with_parameters changes rubber_snow; digging's phase 2 region (limit slips) and phase 3 cap
    (mu, C_x) must follow, as the thesis's digging uses the rubber contact's own values (Sec. 5.5)."""
    tire = make_tire("multi").with_parameters({"rubber_snow.mu_kinetic": 0.5, "rubber_snow.stiffness_x_per_load": 15.0})
    dig = tire.effect("digging")
    mu, cx, cy = 0.5, 15.0, 8.2018          # mu_static follows mu_kinetic; C_y of Table 5.1 kept
    assert (dig.mu, dig.stiffness_x_per_load) == (mu, cx)
    assert_allclose([dig.limit_slip_x, dig.limit_slip_y], [3 * mu / cx, 3 * mu / cy], rtol=1e-12)
    expected = Digging(limit_slip_x=3 * mu / cx, limit_slip_y=3 * mu / cy, stiffness_x_per_load=cx, mu=mu, rubber=None)
    kin = kinematics_unchecked(*states())
    assert_allclose(dig.forces(kin), expected.forces(kin), rtol=1e-12, atol=1e-12)
    table_51 = make_tire("multi").effect("digging").forces(kin)
    assert np.max(np.abs(np.array(dig.forces(kin)) - np.array(table_51))) > 1.0     # it did change [N]


def test_digging_keeps_its_own_values_without_a_rubber_contact_or_when_untied():
    custom = Digging(mu=0.7, rubber=None)
    assert make_tire("single").with_effect(custom).effect("digging").mu == 0.7
    assert make_tire("asphalt").with_effect(Digging(mu=0.7)).effect("digging").mu == 0.7   # no rubber_snow


BUILTINS = {
    "rubber_snow": (make_tire("multi").effect("rubber_snow"), {"mu_kinetic": 0.3105, "stiffness_x_per_load": 9.2756,
                                                               "stiffness_y_per_load": 8.2018}),      # Table 5.1
    "snow_snow": (make_tire("multi").effect("snow_snow"), {"mu_kinetic": 0.2103, "stiffness_x_per_load": 1.4637,
                                                           "stiffness_y_per_load": 0.9697}),          # Table 5.2
    "asphalt": (make_tire("asphalt").effects[0], {"mu_kinetic": 1.0}),
    "snow_braking": (make_tire("multi").effect("snow_braking"), {"scale": 1.0}),   # the thesis's model
    "bulldozing": (make_tire("multi").effect("bulldozing"), {"scale": 1.0}),
    "digging": (make_tire("multi").effect("digging"), {"edge_density_per_m": 40.0, "excavation_length_m": 0.03}),
    "rolling_resistance": (RollingResistance(), {"coefficient": 0.015}),          # a car tire on asphalt
    "magic_formula": (make_tire("magic_formula").effects[0], {"LMUX": 1.0, "LKY": 1.0}),
}


@pytest.mark.parametrize("name", list(BUILTINS))
def test_every_builtin_declares_a_plausible_range_inside_its_fit_bounds_around_the_reference(name):
    effect, reference = BUILTINS[name]
    plausible, fit = effect.plausible_bounds, effect.fit_bounds
    assert set(plausible) == set(fit), name                   # every fitted parameter has one
    for key, (low, high) in plausible.items():
        assert fit[key][0] <= low < high <= fit[key][1], (name, key)
        assert (low, high) != tuple(fit[key]), (name, key)    # narrower than the fit's range
    for key, value in reference.items():
        assert plausible[key][0] < value < plausible[key][1], (name, key, value)


def test_function_effect_takes_its_parameters_from_the_signature_and_compiles():
    def drag(kin, coefficient=0.02, speed_mps=3.0):
        return -coefficient * kin.Fz * np.tanh(kin.vx / speed_mps), 0.0 * kin.Fz

    effect = FunctionEffect(drag, bounds={"coefficient": (0.0, 0.1)})
    assert effect.name == "drag" and effect.params == {"coefficient": 0.02, "speed_mps": 3.0}
    assert effect.fit_bounds == {"coefficient": (0.0, 0.1)} and effect.coefficient == 0.02
    assert effect(coefficient=0.05).params["coefficient"] == 0.05
    s, a, Fz, vx = states()
    Fx, _ = effect.forces(kinematics_unchecked(s, a, Fz, vx))
    assert_allclose(Fx, -0.02 * Fz * np.tanh(vx / 3.0), rtol=1e-14)
    pytest.importorskip("numba")
    kernel, record = ctire.effect_kernel(effect)
    assert record._fields == ("coefficient", "speed_mps")
    fx, _ = kernel(point_kinematics(0.1, 0.0, 4000.0, 6.0), record)
    assert fx == pytest.approx(-0.02 * 4000.0 * np.tanh(2.0), rel=1e-14)


def test_function_effect_refuses_parameters_it_cannot_name():
    with pytest.raises(TypeError, match="has no default"):
        FunctionEffect(lambda kin, k: (k * kin.Fz, 0 * kin.Fz), name="k")
    with pytest.raises(ValueError, match="unknown params"):
        FunctionEffect(lambda kin, k=1.0: (k * kin.Fz, 0 * kin.Fz), name="k", bounds={"c": (0, 1)})


def test_a_kernel_effect_is_its_fields_and_its_kernel():
    @dataclasses.dataclass(frozen=True)
    class Drag(KernelEffect):
        coefficient: float = 0.01
        name: str = "drag"

        def kernel(kin, p):
            return -p.coefficient * kin.Fz, 0.0 * kin.Fz

    kernel, record = ctire.effect_kernel(Drag(0.03)) if ctire.numba_available() else (Drag.kernel, Drag(0.03).record())
    assert record._fields == ("coefficient",) and record.coefficient == 0.03
    assert Drag(0.03).forces(kinematics_unchecked(0.0, 0.0, 1000.0, 5.0))[0] == pytest.approx(-30.0)

    @dataclasses.dataclass(frozen=True)
    class Sticky(BrushEffect):               # overrides forces, inherits the kernel: numpy only
        def forces(self, kin):
            fx, fy = super().forces(kin)
            return 2 * fx, 2 * fy
    sticky = Sticky("rubber_snow", make_tire("single").effects[0].params)
    assert "overrides forces()" in ctire.effect_kernel(sticky)


def test_an_effect_written_the_old_way_works_with_a_deprecation_warning():
    from typing import NamedTuple

    class P(NamedTuple):
        k: float

    def old_kernel(kin, p):
        return -p.k * kin.Fz, 0.0 * kin.Fz

    @dataclasses.dataclass(frozen=True)
    class Old:
        name: str = "old"
        kernel = staticmethod(old_kernel)

        def kernel_params(self):
            return P(0.5)

        def forces(self, kin):
            return old_kernel(kin, self.kernel_params())

    pytest.importorskip("numba")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = ctire.effect_kernel(Old())
    assert any(issubclass(w.category, DeprecationWarning) and "kernel_params" in str(w.message) for w in caught)
    assert found[1].k == 0.5
