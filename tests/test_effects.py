"""Snow braking, bulldozing and digging (Sec. 5.3-5.5) as effects, and the composed models."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.snow import get_snow
from vehsim.tires import Bulldozing, Digging, SnowBraking, make_tire
from vehsim.tires.hegedus import blade_resistance_per_slip, buildup_height, destructive_angle
from vehsim.tires.kinematics import wheel_kinematics
from vehsim.tires.params import RUBBER_SNOW, SNOW_SNOW, snow_contact_length_ratio, void_fill_distance, void_fill_time
from vehsim.tires.params import DEFAULT_GEOMETRY as GEOM

FZ, VX = 4000.0, 8.33


def kin(s=0.0, alpha=0.0, Fz=FZ, vx=VX):
    return wheel_kinematics(s, alpha, Fz, vx)


class TestSnowBraking:
    def test_opposes_travel_in_braking_traction_and_free_rolling(self):
        effect = SnowBraking(snow="D1", depth_m=0.025)
        Fx, Fy = effect.forces(kin(s=np.array([-0.5, -0.05, 0.0, 0.05, 0.5])))
        assert np.all(Fx < 0) and np.all(Fy == 0)
        assert_allclose(Fx, Fx[0])  # independent of slip: Eq. (6.1)/(6.2) add it with a fixed sign

    def test_vanishes_smoothly_at_standstill(self):
        effect = SnowBraking(snow="D1", depth_m=0.025)
        v = np.array([0.0, 1e-4, 0.01, 0.1, 1.0, 10.0])
        Fx = effect.forces(kin(vx=v))[0]
        assert Fx[0] == 0.0
        assert np.all(np.diff(np.abs(Fx)) > 0)
        assert_allclose(Fx[-1], Fx[-2], rtol=1e-6)

    def test_no_snow_no_force(self):
        assert SnowBraking(snow="D7", depth_m=0.0).forces(kin())[0] == 0.0

    def test_force_matches_eq_5_8_to_5_16_worked_by_hand(self):
        """Snow braking on a snow whose plate curve is linear, sigma_c(h) = k h, k = 1e7 Pa/m, where
        every integral of Sec. 5.3 is closed-form (geometry of the appendix: L = 0.16 m, b = 0.175 m,
        R = 0.3215 m, H = 8.5 mm, r_vc = 0.1875), at a sinkage h0 = 12 mm > H (both terms on).

        Eq. (5.8)-(5.12), support: over the leading-edge arc ``int_0^l h(xi) dxi`` with ``h(xi) =
        sqrt(R^2 - xi^2) - (R - h0)`` and ``l = sqrt(2 R h0 - h0^2)`` is the half circular segment
        ``S(h0) = (R^2 asin(l / R) - l (R - h0)) / 2``:
          blocks: l = sqrt(2 * 0.3215 * 0.012 - 0.012^2) = 0.0870172 m, S = 6.98779e-4 m^2;
                  L b k h0 = 0.028 * 1e7 * 0.012 = 3360.0 N; b cos45 k S = 0.123744 * 1e7 * 6.98779e-4
                  = 864.69 N; together 4224.69 N;
          voids (compression h0 - H = 3.5 mm): l = 0.0473101 m, S = 1.10511e-4 m^2;
                  0.028 * 1e7 * 0.0035 = 980.0 N; 0.123744 * 1e7 * 1.10511e-4 = 136.75 N; together 1116.75 N;
          Fz = 0.8125 * 4224.69 + 0.1875 * 1116.75 = 3641.95 N.
        Eq. (5.13)-(5.16), the step: ``F_b = b cos45 [(1 - r_vc) k h0^2 / 2 + r_vc k (h0 - H)^2 / 2]``
          = 0.123744 * (0.8125 * 1e7 * 0.012^2 / 2 + 0.1875 * 1e7 * 0.0035^2 / 2)
          = 0.123744 * (585.0 + 11.484) = 73.81 N.
        So at Fz = 3641.95 N the tire sinks 12.0 mm and the step holds it back with 73.81 N.
        """
        from vehsim.snow import SnowMaterial
        from vehsim.tires.penetration import solve_penetration_depth
        linear = SnowMaterial("linear", cohesion_Pa=17.3e3, friction_angle_rad=0.335, density_kg_m3=398.0,
                              penetration_h_m=(0.0, 0.04), penetration_sigma_Pa=(0.0, 4e5))
        Fz_by_hand, h0_by_hand, Fb_by_hand = 3641.95, 0.012, 73.81
        assert_allclose(solve_penetration_depth(Fz_by_hand, linear, GEOM, 0.04), h0_by_hand, rtol=2e-5)
        Fx, Fy = SnowBraking(snow=linear, depth_m=0.04).forces(kin(Fz=Fz_by_hand, vx=10.0))
        assert_allclose(-Fx, Fb_by_hand, rtol=2e-4)       # the table of 4097 loads interpolates to ~1e-6
        assert Fy == 0.0

    def test_soft_deep_snow_brakes_more_than_hard_packed(self):
        soft = SnowBraking(snow="D1", depth_m=0.04).forces(kin())[0]
        hard = SnowBraking(snow="D7", depth_m=0.04).forces(kin())[0]
        assert soft < hard < 0


class TestBulldozing:
    def test_hegedus_special_case_eq_5_19(self):
        """a' = 0: Eq. (5.18) reduces to Eq. (5.19)."""
        snow = get_snow("D7")
        h0 = 0.012
        Xc, phi = destructive_angle(snow), snow.friction_angle_rad
        cot = lambda x: 1 / np.tan(x)
        expected = (cot(Xc) + np.tan(Xc + phi)) * (
            h0 * snow.cohesion_Pa + 0.5 * snow.density_kg_m3 * 9.81 * h0**2 * (cot(Xc) + cot(Xc) ** 2 / cot(phi)))
        assert_allclose(blade_resistance_per_slip(h0, snow, 0.0), expected)
        assert_allclose(np.rad2deg(Xc), 45 - np.rad2deg(phi) / 2)                          # Eq. (5.23)
        assert_allclose(buildup_height(h0, snow), h0 * cot(Xc) / cot(phi))                  # Eq. (5.22)

    def test_linear_in_slip_angle_and_opposing_it(self):
        effect = Bulldozing(snow="D7", depth_m=0.025)
        alpha = np.deg2rad(np.array([-10.0, -2.0, 2.0, 10.0]))
        Fx, Fy = effect.forces(kin(alpha=alpha))
        assert np.all(Fx == 0)
        assert np.all(np.sign(Fy) == -np.sign(alpha))
        assert_allclose(Fy / alpha, Fy[0] / alpha[0])

    def test_grows_with_sinkage(self):
        shallow = Bulldozing(snow="D1", depth_m=0.005).per_slip(FZ)
        deep = Bulldozing(snow="D1", depth_m=0.04).per_slip(FZ)
        assert deep > shallow > 0
        assert Bulldozing(snow="D1", depth_m=0.0).per_slip(FZ) == 0.0


class TestDigging:
    def test_ploughing_grows_with_sliding_region_and_saturates(self):
        effect = Digging(snow="D7", excavation_length_m=0.0)
        s = -np.array([0.0, 0.02, 0.05, 0.2, 0.6])
        Fx = effect.forces(kin(s=s))[0]
        assert Fx[0] == 0 and np.all((np.diff(Fx) < 0) | np.isclose(np.diff(Fx), 0))
        assert np.diff(Fx)[0] < 0
        assert_allclose(Fx[-1], -effect.ploughing_force_full_sliding_N)

    def test_excavation_acts_in_traction_only(self):
        """Sec. 5.5 / Fig. 5.18: phase 3 does not aid braking."""
        with_exc = Digging(snow="D7")
        without = Digging(snow="D7", excavation_length_m=0.0)
        s = np.array([-0.3, -0.05, 0.05, 0.3])
        diff = with_exc.forces(kin(s=s))[0] - without.forces(kin(s=s))[0]
        assert np.all(diff[:2] == 0) and np.all(diff[2:] > 0)

    def test_excavation_limited_by_eq_5_28(self):
        d = Digging(snow="D7")
        a, le = GEOM.half_length_m, d.excavation_length_m
        cap = d.mu * FZ * le / (2 * a)  # c_px l_e delta_max with delta_max = mu F_z / (2 a c_px)
        no_exc = replace(d, excavation_length_m=0.0)
        extra = d.forces(kin(s=0.9))[0] - no_exc.forces(kin(s=0.9))[0]
        assert_allclose(extra, cap)

    def test_lifted_wheel_does_not_dig(self):
        """Sec. 5.5: the claws dig only where the tire touches the snow; Fz = 0 is no contact."""
        d = Digging(snow="D7")
        s = np.array([-1.0, -0.3, 0.05, 0.3, 1.0, 0.0])
        alpha = np.array([0.0, 0.2, 0.0, -0.3, 0.5, 0.6])
        Fx, Fy = d.forces(kin(s=s, alpha=alpha, Fz=0.0))
        assert np.all(Fx == 0.0) and np.all(Fy == 0.0)

    def test_ploughing_follows_the_contact_length(self):
        """F_D2 = n_e b (1 - r_vc) R_b 2 a(Fz) psi with a ~ sqrt(Fz) (C Fz = 2 a^2 c_p, Table 5.1):
        at full sliding the appendix's 160 mm contact holds at 4 kN, a quarter of the load halves it."""
        d = Digging(snow="D7", excavation_length_m=0.0)
        loads = np.array([50.0, 100.0, 1000.0, 4000.0, 8000.0])
        Fx = d.forces(kin(s=-0.9, Fz=loads))[0]
        assert_allclose(Fx, -d.ploughing_force_full_sliding_N * np.sqrt(loads / d.reference_load_N), rtol=1e-12)
        assert_allclose(Fx[3], -d.ploughing_force_full_sliding_N)
        assert_allclose(Fx[2] / Fx[3], 0.5)

    def test_multi_tire_at_light_load(self):
        """Was: a lifted wheel got 20-76 N and |F| / Fz reached 1.3 at 100 N (digging only)."""
        tire = make_tire("multi")
        s, alpha = np.meshgrid(np.linspace(-1, 1, 41), np.linspace(-0.6, 0.6, 13))
        assert np.all(np.hypot(*tire.forces(s, alpha, 0.0, VX)) == 0.0)
        ratio = np.hypot(*tire.forces(s, alpha, 100.0, VX)) / 100.0
        assert ratio.max() < 0.8

    def test_ploughing_depends_on_snow_strength(self):
        assert Digging(snow="D7").ploughing_force_full_sliding_N > Digging(snow="D0").ploughing_force_full_sliding_N


class TestVoidFill:
    def test_fill_time_has_units_of_time_and_scales_inversely_with_speed(self):
        assert_allclose(void_fill_time(GEOM, 8.33), GEOM.void_depth_m / 8.33)
        assert_allclose(void_fill_time(GEOM, 16.66), void_fill_time(GEOM, 8.33) / 2)

    def test_fill_distance_is_the_appendix_8_5_mm(self):
        assert_allclose(void_fill_distance(GEOM, 8.33), 0.0085)
        assert_allclose(snow_contact_length_ratio(GEOM), (0.16 - 0.0085) / 0.16)

    def test_speed_must_be_positive(self):
        with pytest.raises(ValueError, match="speed"):
            void_fill_time(GEOM, 0.0)
        with pytest.raises(ValueError, match="speed"):
            void_fill_time(GEOM, -3.0)


class TestComposedModels:
    def test_double_peak_is_sum_of_mu(self):
        """Both brushes fully sliding: Fx/Fz -> mu_r + mu_s = 0.3105 + 0.2103 (Nordic)."""
        s = -np.linspace(0.0, 1.0, 2001)
        Fx = make_tire("double", tire_set="nordic").forces(s, 0.0, FZ, VX)[0]
        expected = RUBBER_SNOW["nordic"].mu_kinetic + SNOW_SNOW["nordic"].mu_kinetic
        assert_allclose(-Fx.min() / FZ, expected, rtol=1e-9)
        assert round(expected, 2) == 0.52

    def test_single_stops_following_double_beyond_small_slip(self):
        """Thesis Sec. 6.1.1: the single model saturates at its limit slip (~0.1) while the
        snow-snow contact keeps adding force; below that the two differ only by the snow stiffness."""
        s = -np.array([0.005, 0.01, 0.02, 0.1, 0.15, 0.3])
        single = make_tire("single").forces(s, 0.0, FZ, VX)[0]
        double = make_tire("double").forces(s, 0.0, FZ, VX)[0]
        rel = (single - double) / double
        assert np.all(np.abs(rel[:3]) < 0.16)
        assert np.all(np.abs(rel[3:]) > 0.25)
        assert_allclose(single[3:], -RUBBER_SNOW["nordic"].mu_kinetic * FZ, rtol=1e-6)  # flat
        assert np.all(np.diff(double[3:]) < 0)  # still rising in magnitude

    def test_multi_brakes_harder_than_double_at_high_slip(self):
        s = -np.array([0.2, 0.5, 1.0])
        assert np.all(make_tire("multi").forces(s, 0.0, FZ, VX)[0] < make_tire("double").forces(s, 0.0, FZ, VX)[0])

    def test_asphalt_far_above_snow(self):
        alpha = np.deg2rad(6.0)
        assert make_tire("asphalt").forces(0.0, alpha, FZ, VX)[1] < 2 * make_tire("multi").forces(0.0, alpha, FZ, VX)[1]

    @pytest.mark.parametrize("model", ["single", "double", "multi", "asphalt"])
    def test_components_sum_to_forces(self, model):
        tire = make_tire(model, snow="D1", depth_m=0.03)
        rng = np.random.default_rng(0)
        s, a = rng.uniform(-1, 1, 100), rng.uniform(-0.3, 0.3, 100)
        Fx, Fy = tire.forces(s, a, FZ, VX)
        parts = tire.components(s, a, FZ, VX)
        assert_allclose(sum(p[0] for p in parts.values()), Fx)
        assert_allclose(sum(p[1] for p in parts.values()), Fy)


def test_bulldozing_table_matches_direct_evaluation():
    """The tabulated F_br/alpha_y equals Eq. (5.18)-(5.24) evaluated at the exact sinkage."""
    from vehsim.tires.hegedus import sidewall_bulldozing_per_slip
    from vehsim.tires.penetration import solve_penetration_depth

    effect = Bulldozing(snow="D3", depth_m=0.03)
    for Fz in (800.0, 2500.0, 4000.0, 7000.0):
        h0 = solve_penetration_depth(Fz, effect.snow, GEOM, 0.03)
        exact = sidewall_bulldozing_per_slip(h0, effect.snow, GEOM.unloaded_radius_m)
        assert_allclose(effect.per_slip(Fz), exact, rtol=5e-3)
