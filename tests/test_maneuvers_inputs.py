"""Manoeuvre definitions: input profiles, controllers, metrics, bad input."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.maneuvers import MANEUVERS, design_slip_controller, make_maneuver, maneuver_from_attrs, peak_slip
from vehsim.maneuvers.double_lane_change import iso3888_2_lanes
from vehsim.tires import make_tire
from vehsim.vehicle import VehicleParams, linear_tire, simulate


def test_every_maneuver_roundtrips_through_attrs():
    for name in MANEUVERS:
        m = make_maneuver(name)
        assert maneuver_from_attrs(m.to_attrs()) == m


@pytest.mark.parametrize("name", ["step-steer", "sine-with-dwell", "double-lane-change"])
def test_maneuvers_run_and_report(name):
    r = simulate(make_maneuver(name), tire=make_tire("asphalt"))
    assert r.success, r.message
    assert r.metrics["peak_lateral_accel_mps2"] > 0.5
    assert r.metrics["peak_yaw_rate_radps"] > 0.05
    assert set(r.metrics) <= set(make_maneuver(name).metric_names)     # what sweeps check [summary] against


def test_sine_with_dwell_profile():
    m = make_maneuver("sine-with-dwell", steering_wheel_amplitude_deg=80.0).prepare(VehicleParams(), None)
    A = np.deg2rad(80.0) / 16.0
    f = m.frequency_hz
    t_dwell = m.start_s + 0.75 / f + 0.5 * m.dwell_s
    assert_allclose(m.steer(m.start_s + 0.25 / f, None), A)
    assert_allclose(m.steer(t_dwell, None), -A)
    assert_allclose(m.steer(m.completion_of_steer_s + 0.1, None), 0.0)
    t = np.linspace(0, 5, 5001)
    assert np.max(np.abs(np.diff(m.steer(t, None)))) < 2 * np.pi * f * A * 1e-3 * 1.01   # continuous


def test_sine_with_dwell_fmvss_metrics():
    """In the linear range the car settles (FMVSS 126 S5.2 ratios small); far beyond the snow
    tire's limit it keeps yawing (ratio ~1: the spin ESC exists to prevent)."""
    calm = simulate(make_maneuver("sine-with-dwell", steering_wheel_amplitude_deg=20.0), tire=make_tire("asphalt"))
    assert calm.success
    assert abs(calm.metrics["yaw_rate_ratio_1s"]) < 0.35
    assert abs(calm.metrics["yaw_rate_ratio_1_75s"]) < 0.20
    assert calm.metrics["lateral_displacement_1_07s_m"] > 0.3
    spin = simulate(make_maneuver("sine-with-dwell", steering_wheel_amplitude_deg=180.0), tire=make_tire("single"))
    assert spin.metrics["yaw_rate_ratio_1s"] > 0.35


def test_step_steer_reaches_steady_yaw_gain():
    r = simulate(make_maneuver("step-steer", steer_deg=0.5), tire=make_tire("asphalt"))
    assert r.success
    v = make_maneuver("step-steer").initial_speed_mps
    # neutral car (brush C_alpha ~ Fz): r / delta = v / L
    assert_allclose(r.metrics["yaw_rate_gain_per_s"], v / VehicleParams().wheelbase_m, rtol=0.03)
    assert 0 < r.metrics["yaw_rate_response_time_s"] < 0.5


def test_iso3888_2_lane_geometry():
    lanes = iso3888_2_lanes(1.8)
    (x0, x1, r1, l1), (x2, x3, r3, l3), (x4, x5, r5, l5) = lanes
    assert_allclose([x1 - x0, x2 - x1, x3 - x2, x4 - x3, x5 - x4], [12, 13.5, 11, 12.5, 12])
    assert_allclose(l1 - r1, 1.1 * 1.8 + 0.25)
    assert_allclose(r3 - l1, 1.0)
    assert_allclose(l3 - r3, 2.8)
    assert_allclose(r5, r1)
    assert_allclose(l5 - r5, 3.0)


def test_double_lane_change_driver_follows_course_on_asphalt():
    r = simulate(make_maneuver("double-lane-change"), tire=make_tire("asphalt"))
    assert r.metrics["course_completed"] == 1.0
    assert r.metrics["max_path_error_m"] < 0.5


def test_steady_state_circle_understeer_gradient_matches_linear_formula():
    """ISO 4138 constant radius with a linear tire: delta = L / R + K_us a_y."""
    v = VehicleParams(cg_to_front_axle_m=1.1, cg_to_rear_axle_m=1.6)
    C = 5.0e4
    tire = linear_tire(cornering_stiffness_N_per_rad=C)
    r = simulate(make_maneuver("steady-state-circle", duration_s=16.0, acceleration_mps2=0.4), tire=tire, vehicle=v)
    assert r.success
    Kus = v.mass_kg / v.wheelbase_m * (v.cg_to_rear_axle_m / (2 * C) - v.cg_to_front_axle_m / (2 * C))
    assert_allclose(r.metrics["understeer_gradient_rad_per_mps2"], Kus, rtol=0.1)
    assert set(r.metrics) <= set(make_maneuver("steady-state-circle").metric_names)


def test_slip_controller_design_places_the_poles():
    d = design_slip_controller(40.0, 0.9)
    poles = np.array(d.closed_loop_poles)
    assert_allclose(np.abs(poles), 40.0, rtol=1e-6)
    assert_allclose(-poles.real / np.abs(poles), 0.9, rtol=1e-6)
    assert d.phase_margin_deg > 45


@pytest.mark.parametrize("wn, zeta, a", [(40.0, 0.9, 0.0), (25.0, 0.6, 3.0), (60.0, 0.3, 12.0)])
def test_slip_controller_gains_are_those_control_place_finds(wn, zeta, a):
    """The closed-form gains (matching the closed-loop polynomial) against python-control's own
    pole placement on the integrator-augmented plant x = [ds, z], u = -K x."""
    import control as ct
    from vehsim.maneuvers.controllers import slip_controller_gains

    root = np.sqrt(1.0 - zeta ** 2)
    K = ct.place(np.array([[-a, 0.0], [1.0, 0.0]]), np.array([[-1.0], [0.0]]),
                 [complex(-zeta * wn, wn * root), complex(-zeta * wn, -wn * root)])
    assert_allclose(slip_controller_gains(wn, zeta, a), (-K[0, 0], -K[0, 1]), rtol=1e-12)


@pytest.mark.parametrize("zeta", [1.0, 1.5])
def test_slip_controller_at_and_above_critical_damping_has_the_asked_polynomial(zeta):
    """zeta >= 1: real poles whose sum is -2 zeta omega_n and product omega_n^2 (python-control's
    poles of the closed loop, built from the plant and the PI law)."""
    d = design_slip_controller(40.0, zeta)
    poles = np.array(d.closed_loop_poles)
    assert_allclose(poles.imag, 0.0, atol=1e-9)
    assert_allclose(poles.real.sum(), -2 * zeta * 40.0, rtol=1e-9)
    assert_allclose(np.prod(poles.real), 1600.0, rtol=1e-9)


def test_slip_controller_holds_the_target_slip():
    tire = make_tire("multi")
    r = simulate(make_maneuver("brake", target_slip=-0.2), tire=tire)
    mid = (r.t > 0.5) & (r.states["vx"] > 3.0)
    assert_allclose(np.median(r.slip_ratio[mid], axis=0), -0.2, atol=0.01)


def test_default_target_is_near_the_peak():
    tire = make_tire("asphalt")
    s = peak_slip(tire, 4000.0, 13.9)
    assert -0.2 < s < -0.03
    Fx = -tire.forces(np.array([s, -1.0]), 0.0, 4000.0, 13.9)[0]
    assert Fx[0] >= 0.95 * Fx[1]


def test_open_loop_brake_split_by_bias():
    m = make_maneuver("brake", mode="open_loop", brake_force_N=3000.0, brake_bias_front=0.7)
    r = simulate(m, tire=make_tire("asphalt"), contributions=False)
    R = VehicleParams().wheel_radius_m
    torque = r.wheels["brake_torque"][5]
    assert_allclose(torque, 3000.0 * R * np.array([0.35, 0.35, 0.15, 0.15]), rtol=1e-6)


@pytest.mark.parametrize("name, kwargs, match", [
    ("sine-steer", {"initial_speed_mps": 0.0}, "initial_speed_mps"),
    ("sine-steer", {"speed_kmh": 0.0}, "initial_speed_mps"),
    ("step-steer", {"steer_deg": 90.0}, "steer_deg"),
    ("brake", {"target_slip": 0.5}, "target_slip"),
    ("brake", {"mode": "abs"}, "mode"),
    ("sine-steer", {"amplitude": 3.0}, "amplitude_deg"),
    ("bogus", {}, "unknown manoeuvre"),
])
def test_bad_maneuver_input_is_named(name, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_maneuver(name, **kwargs)


def test_unknown_tire_model_is_named():
    from vehsim.compare import run_comparison
    with pytest.raises(ValueError, match="tire model 'bogus'"):
        run_comparison(models=("bogus",), progress=False)


def test_braking_metrics_when_the_run_goes_on_past_the_stop():
    # issue 10: with stop_at_standstill=False the car stops all the same; the metrics must say so
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate
    stopping = simulate(make_maneuver("brake", mode="open_loop"), tire=make_tire("double"))
    going_on = simulate(make_maneuver("brake", mode="open_loop", stop_at_standstill=False,
                                      duration_s=stopping.t[-1] + 1.0), tire=make_tire("double"))
    assert going_on.metrics["stopped"] == 1.0
    assert set(stopping.metrics) == set(make_maneuver("brake").metric_names)
    for key in ("stopping_time_s", "stopping_distance_m", "mean_deceleration_mps2"):
        assert going_on.metrics[key] == pytest.approx(stopping.metrics[key], rel=0.01), key


def test_make_maneuver_rejects_text_for_a_numeric_parameter():
    # one check for the Python API and the CLI's --set (which reaches it through make_maneuver)
    with pytest.raises(ValueError, match="amplitude_deg takes a number"):
        make_maneuver("sine-steer", amplitude_deg="abc")
    assert make_maneuver("sine-steer", amplitude_deg=np.float64(2.0), duration_s=np.int64(3)).duration_s == 3
