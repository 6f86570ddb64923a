"""A compiled run's output signals (issue 19): the body accelerations from the compiled derivatives at
the samples equal the numpy model on the same samples; the per-wheel arrays are evaluated when
first read and are the numpy model's, and so are the effects' contributions."""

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


def test_contributions_are_evaluated_on_first_read_and_are_each_effects_force():
    """contributions=True on the compiled engine: nothing is evaluated until the mapping is read;
    then each effect's force is the tire's own component at the wheel's slips and load (its public
    ``components``, on the numpy model's wheel quantities), they add up to the wheel forces, and
    the run's metrics are those of a run without contributions."""
    maneuver = CASES["sine steer 2 Hz"]
    tire = make_tire("multi")
    with_parts = simulate(maneuver, tire=tire, contributions=True, engine="numba")
    without = simulate(maneuver, tire=tire, contributions=False, engine="numba")
    parts = with_parts.contributions
    assert isinstance(parts, simulate_module.LazyContributions) and "not evaluated" in repr(parts)
    assert without.contributions == {}
    wheels = with_parts.wheels
    names = [effect.name for effect in tire.effects]
    assert sorted(parts) == sorted(names) and len(names) >= 3
    for i in range(4):
        own = tire.components(wheels["slip_ratio"][:, i], wheels["slip_angle"][:, i], wheels["Fz"][:, i],
                              wheels["vx_wheel"][:, i])
        for name in names:
            for k in range(2):
                scale = np.max(np.abs(own[name][k])) + 1.0
                assert np.max(np.abs(parts[name][k][:, i] - own[name][k])) <= 1e-9 * scale, (name, i, k)
    for k, total in enumerate(("Fx", "Fy")):
        summed = sum(parts[name][k] for name in names)
        assert np.max(np.abs(summed - wheels[total])) <= 1e-9 * np.max(np.abs(wheels[total])), total
    assert np.max(np.abs(wheels["Fy"])) > 500.0             # the case does load the tires sideways
    for name in without.wheels:
        assert np.array_equal(with_parts.wheels[name], without.wheels[name]), name
    for name, value in with_parts.metrics.items():
        assert without.metrics[name] == value, name
    copy = pickle.loads(pickle.dumps(with_parts))
    assert type(copy.contributions) is dict and np.array_equal(copy.contributions[names[0]][1], parts[names[0]][1])
