"""The tire interface: conventions, shapes, errors, composition and user effects."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.tires import FunctionEffect, TireModel, make_tire, theoretical_slip, wheel_kinematics

MODELS = ["single", "double", "multi", "asphalt"]


def test_slip_conversion_follows_eq_4_3_and_4_7():
    """From wheel velocities: practical slip (Eq. 4.3) -> theoretical slip (Eq. 4.7)."""
    vx, vy = 10.0, 0.7
    for vc in [0.0, 3.0, 9.5, 10.0, 10.5, 14.0]:
        s = (vc - vx) / vx if vc < vx else (vc - vx) / vc  # Eq. (4.3) braking / driving
        alpha = np.arctan(vy / vx)                          # Eq. (4.4)
        sx, sy = theoretical_slip(s, alpha)
        if vc > 0:
            assert_allclose([sx, sy], [(vx - vc) / vc, vy / vc], rtol=1e-9, atol=1e-12)
        else:
            assert sx > 1e9 and sy > 1e8                   # locked: full sliding, still finite


@pytest.mark.parametrize("model", MODELS)
def test_sae_signs(model):
    """Braking slip -> Fx < 0, driving -> Fx > 0; slip angle > 0 -> Fy < 0 (force opposes v_y)."""
    tire = make_tire(model)
    Fx, _ = tire.forces(np.array([-0.1, 0.1]), 0.0, 4000.0, 10.0)
    _, Fy = tire.forces(0.0, np.array([0.05, -0.05]), 4000.0, 10.0)
    assert Fx[0] < 0 < Fx[1]
    assert Fy[0] < 0 < Fy[1]


@pytest.mark.parametrize("model", MODELS)
def test_lateral_mirror_symmetry(model):
    tire = make_tire(model)
    s = np.linspace(-1, 1, 21)[:, None]
    a = np.linspace(-0.4, 0.4, 17)[None, :]
    Fx1, Fy1 = tire.forces(s, a, 4000.0, 10.0)
    Fx2, Fy2 = tire.forces(s, -a, 4000.0, 10.0)
    assert_allclose(Fx1, Fx2, atol=1e-9)
    assert_allclose(Fy1, -Fy2, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_broadcasting_and_elementwise_agree(model):
    tire = make_tire(model)
    rng = np.random.default_rng(3)
    s = rng.uniform(-1, 1, (3, 5))
    a = rng.uniform(-0.3, 0.3, (3, 5))
    Fz = rng.uniform(1000, 6000, (3, 5))
    Fx, Fy = tire.forces(s, a, Fz, 12.0)
    assert Fx.shape == Fy.shape == (3, 5)
    for idx in np.ndindex(3, 5):
        fx, fy = tire.forces(s[idx], a[idx], Fz[idx], 12.0)
        assert_allclose([fx, fy], [Fx[idx], Fy[idx]], rtol=1e-12)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("field, value, match", [
    ("Fz", -1.0, "Fz"), ("vx", -2.0, "vx"), ("slip_ratio", np.nan, "slip_ratio"),
    ("slip_angle", np.nan, "slip_angle"), ("slip_ratio", 1.5, "slip_ratio"), ("slip_angle", 5.0, "radians"),
    ("Fz", np.inf, "Fz"),
])
def test_bad_input_is_a_clear_error(model, field, value, match):
    kwargs = dict(slip_ratio=-0.1, slip_angle=0.02, Fz=4000.0, vx=10.0)
    kwargs[field] = value
    with pytest.raises(ValueError, match=match):
        make_tire(model).forces(**kwargs)


@pytest.mark.parametrize("model", MODELS)
def test_finite_everywhere_including_locked_wheel_standstill_and_no_load(model):
    tire = make_tire(model)
    s = np.array([-1.0, -1.0, 0.0, 1.0, 0.0])
    a = np.array([0.0, 0.3, 0.0, -0.3, 0.0])
    Fz = np.array([4000.0, 4000.0, 0.0, 4000.0, 4000.0])
    vx = np.array([10.0, 10.0, 10.0, 0.0, 0.0])
    Fx, Fy = tire.forces(s, a, Fz, vx)
    assert np.all(np.isfinite(Fx)) and np.all(np.isfinite(Fy))
    assert Fx[2] == 0 and Fy[2] == 0  # lifted wheel


def test_unknown_names_are_errors_listing_the_choices():
    with pytest.raises(ValueError, match="multi"):
        make_tire("triple")
    with pytest.raises(ValueError, match="nordic"):
        make_tire("single", tire_set="summer")
    with pytest.raises(ValueError, match="D14"):
        make_tire("multi", snow="slush")


def test_user_effect_composes_without_touching_vehsim():
    def drag(kin, coefficient):
        return -coefficient * kin.Fz * np.tanh(kin.vx), np.zeros(kin.shape)

    base = make_tire("double")
    tire = base.with_effect(FunctionEffect(drag, "drag", {"coefficient": 0.01}, {"coefficient": (0.0, 0.1)}))
    Fx0 = base.forces(-0.05, 0.0, 4000.0, 10.0)[0]
    Fx1 = tire.forces(-0.05, 0.0, 4000.0, 10.0)[0]
    assert_allclose(Fx1 - Fx0, -0.01 * 4000.0 * np.tanh(10.0))
    assert tire.fit_parameters()["drag.coefficient"] == (0.01, (0.0, 0.1))
    refit = tire.with_parameters({"drag.coefficient": 0.02})
    assert_allclose(refit.forces(-0.05, 0.0, 4000.0, 10.0)[0] - Fx0, -0.02 * 4000.0 * np.tanh(10.0))


def test_plain_class_effect_works_too():
    class Offset:
        name = "offset"

        def forces(self, kin):
            return np.full(kin.shape, 25.0), np.zeros(kin.shape)

    tire = TireModel((Offset(),) + make_tire("single").effects)
    assert_allclose(tire.forces(0.0, 0.0, 4000.0, 10.0)[0], 25.0)


def test_with_parameters_validates_names_and_rebuilds_physics():
    tire = make_tire("multi")
    params = tire.fit_parameters()
    assert "rubber_snow.mu_kinetic" in params and "snow_braking.scale" in params
    faster = tire.with_parameters({"rubber_snow.mu_kinetic": 0.4})
    assert faster.effect("rubber_snow").params.mu_static == 0.4  # mu_s follows mu_k when they were equal
    with pytest.raises(KeyError, match="no fittable"):
        tire.with_parameters({"rubber_snow.radius": 1.0})
    with pytest.raises(KeyError, match="no effect"):
        tire.with_parameters({"wings.lift": 1.0})


def test_effect_names_must_be_unique_and_effects_well_formed():
    rs = make_tire("single").effects[0]
    with pytest.raises(ValueError, match="unique"):
        TireModel((rs, rs))
    with pytest.raises(TypeError, match="forces"):
        TireModel((object(),))


def test_kinematics_shared_fields_have_one_shape():
    kin = wheel_kinematics([-0.1, 0.0, 0.2, 0.05], 0.01, 4000.0, [10.0, 10.0, 10.0, 0.0])
    assert kin.shape == (4,)
    assert_allclose(kin.cos_beta**2 + kin.sin_beta**2, [1, 1, 1, 1])


def test_resistance_split_is_the_snow_braking_share_of_fx():
    """forces_and_resistance splits off exactly the motion-resistance effects (snow braking)."""
    tire = make_tire("multi", snow="D1", depth_m=0.03)
    kin = wheel_kinematics([-0.3, 0.0, 0.2], [0.0, 0.05, -0.1], 4000.0, 10.0)
    Fx, Fy, Fr = tire.forces_and_resistance(kin)
    assert_allclose(Fr, tire.components_from_kinematics(kin)["snow_braking"][0])
    assert_allclose((Fx, Fy), tire.forces_from_kinematics(kin))
    assert make_tire("double").forces_and_resistance(kin)[2] == 0.0
