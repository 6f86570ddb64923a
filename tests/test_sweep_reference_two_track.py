"""vehsim's vectorised two-track right-hand side against the plain per-wheel reference of
``benchmarks/reference_two_track.py`` (an independent transcription of the same equations)."""

import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("vehsim.maneuvers")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from reference_two_track import PlainTwoTrack, simulate_plain, sine_steer_angle  # noqa: E402

from vehsim.maneuvers import make_maneuver  # noqa: E402
from vehsim.tires import make_tire  # noqa: E402
from vehsim.vehicle import VehicleParams, simulate  # noqa: E402
from vehsim.vehicle.road import resolve_road  # noqa: E402
from vehsim.vehicle.two_track import TwoTrackSystem  # noqa: E402


@pytest.mark.parametrize("name", ["sine-steer", "brake"])
def test_right_hand_sides_agree_at_random_states(name):
    """Same equations: derivatives equal to rounding at states with slip, yaw and steer."""
    tire, vehicle = make_tire("multi"), VehicleParams()
    maneuver = make_maneuver(name, **({"mode": "open_loop"} if name == "brake" else {}))
    road = resolve_road(None, tire)
    system = TwoTrackSystem(vehicle, road, maneuver.prepare(vehicle, road))
    R = vehicle.wheel_radius_m
    if name == "sine-steer":
        m = maneuver
        plain = PlainTwoTrack(vehicle, tire, lambda t: sine_steer_angle(t, m.amplitude_deg, m.frequency_hz,
                                                                        m.start_s, m.cycles))
    else:
        torque = tuple(R * maneuver.brake_force_N * f for f in (0.25, 0.25, 0.25, 0.25))
        plain = PlainTwoTrack(vehicle, tire, lambda t: 0.0, torque, maneuver.brake_start_s)
    rng = np.random.default_rng(3)
    for _ in range(20):
        y = np.zeros(10)
        y[0] = rng.uniform(3.0, 25.0)
        y[1] = rng.uniform(-1.0, 1.0)
        y[2] = rng.uniform(-0.5, 0.5)
        y[3:6] = rng.uniform(-5.0, 5.0, 3)
        y[6:] = y[0] / R * rng.uniform(0.5, 1.2, 4)
        t = rng.uniform(0.0, 5.0)
        assert_allclose(system.rhs(t, y), plain(t, y), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name, kwargs", [("sine-steer", {"duration_s": 2.0}), ("brake", {"mode": "open_loop"})])
def test_trajectories_agree_within_solver_tolerance(name, kwargs):
    maneuver = make_maneuver(name, **kwargs)
    tire = make_tire("single")
    t, y, _ = simulate_plain(maneuver, tire)
    # the same solver as the reference (the manoeuvre's scipy method): the model is compared, not the loop
    result = simulate(maneuver, tire=tire, contributions=False, method=maneuver.default_method)
    assert result.success
    n = min(len(t), len(result.t))
    assert abs(len(t) - len(result.t)) <= 1
    assert_allclose(result.t[:n], t[:n], rtol=0, atol=1e-9)
    rtol = maneuver.default_rtol
    for i, state in enumerate(("vx", "vy", "yaw_rate", "X", "Y")):
        scale = np.max(np.abs(y[i, :n])) + 1e-12
        assert np.max(np.abs(result.states[state][:n] - y[i, :n])) <= 10 * (rtol * scale + maneuver.default_atol), state
