"""Two-track model physics: symmetry, straight running, stops, energy, batch RHS, inputs."""


import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.maneuvers import make_maneuver
from vehsim.tires import FunctionEffect, make_tire, wheel_kinematics
from vehsim.vehicle import (Snow, SnowPatchRoad, SplitMuRoad, TwoTrackSystem, VehicleParams, load_vehicle,
                            simulate, thesis_braking_road)
from vehsim.vehicle.road import resolve_road
from vehsim.tires.kinematics import kinematics_unchecked as fast_kinematics


@pytest.fixture(scope="module")
def double():
    return make_tire("double")


@pytest.fixture(scope="module")
def multi():
    return make_tire("multi")


@pytest.fixture(scope="module")
def asphalt():
    return make_tire("asphalt")


def test_fast_kinematics_equals_checked_kinematics():
    rng = np.random.default_rng(1)
    s, a = rng.uniform(-1, 1, 50), rng.uniform(-1.2, 1.2, 50)
    Fz, vx = rng.uniform(0, 6000, 50), rng.uniform(0, 30, 50)
    s[:3] = 0.0
    a[:3] = 0.0
    fast, ref = fast_kinematics(s, a, Fz, vx), wheel_kinematics(s, a, Fz, vx)
    for name in ("sigma_x", "sigma_y", "cos_beta", "sin_beta"):
        assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-12, atol=1e-15)


def test_default_vehicle_carries_4kN_per_wheel():
    v = VehicleParams()
    assert_allclose(v.static_wheel_loads_N, 4000.0, rtol=1e-12)
    assert v.wheel_radius_m == 0.3215


def test_straight_running_stays_straight(double):
    r = simulate(make_maneuver("sine-steer", amplitude_deg=0.0, duration_s=3.0), tire=double)
    assert r.success
    assert np.max(np.abs(r.states["Y"])) < 1e-9
    assert np.max(np.abs(r.states["yaw_rate"])) < 1e-12
    assert np.max(np.abs(r.states["heading"])) < 1e-12
    # brush tires without resistances: free rolling keeps the speed
    assert_allclose(r.states["vx"], r.states["vx"][0], rtol=1e-6)


def test_left_and_right_steer_mirror(double):
    left = simulate(make_maneuver("sine-steer", amplitude_deg=3.0, duration_s=3.0), tire=double, rtol=1e-7, atol=1e-9)
    right = simulate(make_maneuver("sine-steer", amplitude_deg=-3.0, duration_s=3.0), tire=double, rtol=1e-7, atol=1e-9)
    scale = np.max(np.abs(left.states["yaw_rate"]))
    assert scale > 0.05
    assert_allclose(right.states["yaw_rate"], -left.states["yaw_rate"], atol=1e-4 * scale)
    assert_allclose(right.states["Y"], -left.states["Y"], atol=1e-4 * np.max(np.abs(left.states["Y"])))
    assert_allclose(right.states["vx"], left.states["vx"], rtol=1e-6)
    # wheel FL on the left run mirrors FR on the right run
    assert_allclose(right.wheels["Fy"][:, 1], -left.wheels["Fy"][:, 0], atol=1e-3 * np.max(np.abs(left.Fy)))


def test_batched_rhs_equals_column_by_column(multi):
    v = VehicleParams(load_transfer=True, relaxation_length_m=0.3)
    road = resolve_road(None, multi)
    m = make_maneuver("brake").prepare(v, road)
    system = TwoTrackSystem(v, road, m)
    rng = np.random.default_rng(3)
    y0 = system.initial_state(12.0)
    Y = y0[:, None] * (1 + 0.05 * rng.standard_normal((y0.size, 5))) + 0.01 * rng.standard_normal((y0.size, 5))
    batch = system.rhs(0.3, Y)
    for k in range(5):
        assert_allclose(batch[:, k], system.rhs(0.3, Y[:, k]), rtol=1e-12, atol=1e-12)


def test_constant_deceleration_stop_matches_v2_over_2a(asphalt):
    """Open-loop 3000 N on asphalt: no lock, a = F / (m + 4 I / R^2); d = v0^2 / (2 a)."""
    v = VehicleParams()
    m = make_maneuver("brake", mode="open_loop", brake_force_N=3000.0)
    r = simulate(m, tire=asphalt, vehicle=v)
    assert r.success and r.metrics["stopped"] == 1.0
    a = 3000.0 / v.equivalent_mass_kg
    v0 = m.initial_speed_mps
    assert_allclose(r.metrics["stopping_distance_m"], v0 ** 2 / (2 * a), rtol=3e-3)
    assert_allclose(r.metrics["stopping_time_s"], v0 / a, rtol=1e-2)   # slip dynamics + smooth brake stop


def _energy(r, v):
    vx, vy, w = r.states["vx"], r.states["vy"], np.column_stack([r.states[f"omega_{k}"] for k in ("FL", "FR", "RL", "RR")])
    return 0.5 * v.mass_kg * (vx ** 2 + vy ** 2) + 0.5 * v.yaw_inertia_kgm2 * r.states["yaw_rate"] ** 2 \
        + 0.5 * v.wheel_inertia_kgm2 * np.sum(w ** 2, axis=1)


@pytest.mark.parametrize("mode", ["open_loop", "slip_control"])
def test_energy_removed_equals_brake_work_plus_tire_losses(multi, mode):
    v = VehicleParams()
    r = simulate(make_maneuver("brake", mode=mode), tire=multi, vehicle=v, output_step_s=0.001, rtol=1e-7, atol=1e-9)
    assert r.success
    w = np.column_stack([r.states[f"omega_{k}"] for k in ("FL", "FR", "RL", "RR")])
    W = r.wheels
    slip_velocity = W["vx_wheel"] - v.wheel_radius_m * w
    brake_power = np.sum(W["brake_torque"] * w, axis=1)
    shear_loss = -np.sum((W["Fx"] - W["Fx_resistance"]) * slip_velocity + W["Fy"] * W["vy_wheel"], axis=1)
    resistance_loss = -np.sum(W["Fx_resistance"] * W["vx_wheel"], axis=1)
    removed = _energy(r, v)[0] - _energy(r, v)[-1]
    dissipated = np.trapezoid(brake_power + shear_loss + resistance_loss, r.t)
    assert removed > 1e5
    assert_allclose(dissipated, removed, rtol=5e-3)
    assert np.all(shear_loss > -1e-6 * np.max(np.abs(shear_loss)))   # the tires never feed energy in


def test_car_stops_and_stays_stopped(asphalt):
    m = make_maneuver("brake", mode="open_loop", stop_at_standstill=False, duration_s=12.0)
    r = simulate(m, tire=asphalt)
    assert r.success
    late = r.t >= 10.0
    assert np.max(np.abs(r.states["vx"][late])) < 0.02
    assert np.ptp(r.states["X"][late]) < 0.02
    assert np.all(np.isfinite(r.wheels["Fx"]))


def test_slip_controlled_stop_ends_at_rest(multi):
    r = simulate(make_maneuver("brake"), tire=multi)
    assert r.success and r.metrics["stopped"] == 1.0
    assert r.states["vx"][-1] <= 0.0101
    assert "standstill" in r.events
    assert np.all(r.states["vx"] > -1e-3)


def test_solver_failure_keeps_partial_result_and_explains(double):
    def breaks_below_10mps(kin):
        bad = np.where(kin.vx < 10.0, np.nan, 0.0)
        return bad, np.zeros(kin.shape)

    tire = double.with_effect(FunctionEffect(breaks_below_10mps, "broken"))
    r = simulate(make_maneuver("brake", mode="open_loop", brake_force_N=6000.0), tire=tire, method="RK45")
    assert not r.success
    assert "t = " in r.message and "Hint" in r.message and "vx=" in r.message
    assert len(r.t) > 10
    assert r.states["vx"][-1] > 9.0     # kept up to where the tire broke (v = 10 m/s)


def test_load_transfer_moves_load_forward_when_braking(asphalt):
    v = VehicleParams(load_transfer=True)
    r = simulate(make_maneuver("brake", mode="open_loop", brake_force_N=8000.0), tire=asphalt, vehicle=v)
    assert r.success
    mid = (r.t > 1.0) & (r.t < 2.0)
    ax = np.mean(r.signals["ax"][mid])
    expected = -v.mass_kg * ax * v.cg_height_m / (2 * v.wheelbase_m)
    assert_allclose(np.mean(r.Fz[mid, 0]) - 4000.0, expected, rtol=0.02)
    assert_allclose(np.sum(r.Fz[mid], axis=1), v.weight_N, rtol=1e-9)


def test_thesis_road_front_compacts_rear_in_ruts(multi):
    r = simulate(make_maneuver("brake", target_slip=-0.5), tire=multi, road=thesis_braking_road("D7", 0.025))
    assert r.success
    fx_snow = r.contributions["snow_braking"][0]
    assert np.all(fx_snow[:, 2:] == 0.0)
    assert np.min(fx_snow[5, :2]) < -10.0
    assert_allclose(sum(c[0] for c in r.contributions.values()), r.Fx, atol=1e-6)


def test_snow_patch_lengthens_an_asphalt_stop(asphalt, double):
    brake = make_maneuver("brake")
    on_asphalt = simulate(brake, tire=asphalt).metrics["stopping_distance_m"]
    on_snow = simulate(brake, tire=double).metrics["stopping_distance_m"]
    patch = SnowPatchRoad(patch=double, x_start_m=3.0, x_end_m=6.0)
    patched = simulate(brake, tire=asphalt, road=patch).metrics["stopping_distance_m"]
    assert on_asphalt < patched < on_snow


def test_split_mu_braking_yaws_towards_high_mu_side(asphalt, double):
    road = SplitMuRoad(left=asphalt, right=double)
    r = simulate(make_maneuver("brake"), tire=asphalt, road=road)
    assert r.success
    assert np.mean(r.Fx[:, 0] - r.Fx[:, 1]) < 0       # left wheels brake harder
    assert r.states["heading"][-1] > 0.0               # the car turns left, towards the asphalt


def test_per_wheel_snow_surfaces(multi):
    road = thesis_braking_road("D1", 0.04)
    r = simulate(make_maneuver("brake", duration_s=30.0), tire=multi, road=road)
    assert r.success
    assert "snow_braking" in r.contributions


@pytest.mark.parametrize("field, value", [("mass_kg", -1500.0), ("cg_to_front_axle_m", 0.0),
                                          ("wheel_radius_m", float("nan")), ("roll_stiffness_front_share", 1.5)])
def test_bad_vehicle_parameter_is_named(field, value):
    with pytest.raises(ValueError, match=field):
        VehicleParams(**{field: value})


def test_vehicle_from_toml_and_json(tmp_path):
    (tmp_path / "car.toml").write_text("[vehicle]\nmass_kg = 1500.0\nload_transfer = true\n")
    (tmp_path / "car.json").write_text('{"cg_to_front_axle_m": 1.2}')
    assert load_vehicle(tmp_path / "car.toml") == VehicleParams(mass_kg=1500.0, load_transfer=True)
    assert load_vehicle(tmp_path / "car.json").cg_to_front_axle_m == 1.2
    (tmp_path / "bad.json").write_text('{"mass": 1500}')
    with pytest.raises(ValueError, match="mass"):
        load_vehicle(tmp_path / "bad.json")


def test_snow_surface_needs_a_built_in_tire(double):
    custom = double.with_effect(FunctionEffect(lambda kin: (-10.0 * np.ones(kin.shape), np.zeros(kin.shape)), "drag"))
    with pytest.raises(ValueError, match="built-in"):
        simulate(make_maneuver("brake"), tire=custom, road=thesis_braking_road())
    with pytest.raises(ValueError, match="snow"):
        Snow("D99")


def test_relaxation_length_delays_the_lateral_response(double):
    base = simulate(make_maneuver("step-steer", duration_s=2.0), tire=double)
    relaxed = simulate(make_maneuver("step-steer", duration_s=2.0), tire=double,
                       vehicle=VehicleParams(relaxation_length_m=0.5))
    assert relaxed.success
    early = (base.t > 0.5) & (base.t < 0.7)
    assert np.all(np.abs(relaxed.signals["ay"][early]) <= np.abs(base.signals["ay"][early]) + 1e-9)
    assert_allclose(relaxed.states["yaw_rate"][-1], base.states["yaw_rate"][-1], rtol=0.01)
