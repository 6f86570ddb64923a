"""A compiled run's output signals (issue 19): the body accelerations from the compiled derivatives at
the samples equal the numpy model on the same samples; the per-wheel arrays are evaluated when
first read and are the numpy model's."""

import importlib
import pickle

import numpy as np
import pytest

pytest.importorskip("numba")

from vehsim.maneuvers import make_maneuver  # noqa: E402
from vehsim.tires import make_tire  # noqa: E402
from vehsim.vehicle import VehicleParams, simulate  # noqa: E402
from vehsim.vehicle.road import resolve_road  # noqa: E402
from vehsim.vehicle.two_track import TwoTrackSystem  # noqa: E402

simulate_module = importlib.import_module("vehsim.vehicle.simulate")

CASES = {"sine steer 2 Hz": make_maneuver("sine-steer", duration_s=1.5, frequency_hz=2.0, amplitude_deg=5.0),
         "open-loop stop": make_maneuver("brake", mode="open_loop", duration_s=2.0)}


@pytest.fixture(scope="module", params=sorted(CASES))
def run(request):
    maneuver = CASES[request.param]
    tire = make_tire("multi")
    result = simulate(maneuver, tire=tire, contributions=False, engine="numba")
    vehicle = VehicleParams()
    road = resolve_road(None, tire)
    system = TwoTrackSystem(vehicle, road, maneuver.prepare(vehicle, road))
    Y = np.vstack([result.states[name] for name in system.layout.names])
    return result, system, Y


def test_body_signals_equal_the_numpy_model_on_the_samples(run):
    result, system, Y = run
    _, out = system.evaluate(result.t, Y, full=True)          # the numpy model, independently
    peaks = {}
    for name in ("ax", "ay", "Mz"):
        reference = np.asarray(out[name], float)
        peaks[name] = np.max(np.abs(reference))         # 0 for ay and Mz of a straight stop: exactly 0 then
        assert np.max(np.abs(result.signals[name] - reference)) <= 1e-12 * peaks[name], name
    assert max(peaks["ax"], peaks["ay"]) > 1.0            # the case does accelerate the car


def test_wheels_are_evaluated_on_first_read_and_are_the_numpy_models(run):
    result, system, Y = run
    wheels = result.wheels
    assert isinstance(wheels, simulate_module.LazyWheels)
    assert "Fx" in wheels and "no_such" not in wheels and len(wheels) == len(simulate_module.WHEEL_QUANTITIES)
    _, out = system.evaluate(result.t, Y, full=True)
    for name in ("Fx", "Fy", "Fz", "slip_ratio", "brake_torque"):
        assert np.array_equal(wheels[name], np.asarray(out[name], float).T), name
    copy = pickle.loads(pickle.dumps(result))
    assert type(copy.wheels) is dict and np.array_equal(copy.wheels["Fy"], wheels["Fy"])


def test_contributions_keep_the_numpy_signals():
    maneuver = CASES["sine steer 2 Hz"]
    eager = simulate(maneuver, contributions=True, engine="numba")
    lazy = simulate(maneuver, contributions=False, engine="numba")
    assert type(eager.wheels) is dict
    for name in eager.wheels:
        assert np.array_equal(eager.wheels[name], lazy.wheels[name]), name
    for name, value in eager.metrics.items():
        assert lazy.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
