"""Many cars in one ODE system (simulate_batch) against the same cars run one by one (simulate).

Tolerances, from the solver tolerance rtol: the global error of an adaptive solve is a few rtol
(a per-case sine steer at rtol = 1e-3 differs from an rtol = 1e-6 run by up to 3e-3 in its
metrics), and the batched and the per-case run make independent errors of that size, so
metrics that are states or integrals of states (peak yaw rate, side slip, path, stopping time and
distance) must agree within 10 rtol. Acceleration peaks are tire forces, i.e. functions of the
small difference R omega - v (the slip), which amplifies the state error: a per-case braking run at
rtol = 1e-4 is itself 2.4e-3 (~25 rtol) off its rtol = 1e-7 value, so they get 100 rtol.
"""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.maneuvers import SineSteer, make_maneuver
from vehsim.tires import make_tire
from vehsim.vehicle import VehicleParams, simulate
from vehsim.vehicle.batch import BatchError, simulate_batch

ACCEL_METRICS = {"peak_lateral_accel_mps2", "peak_deceleration_mps2", "mfdd_mps2"}


@pytest.fixture(scope="module")
def multi():
    return make_tire("multi")


def assert_metrics_match(batched, single, rtol):
    assert batched.success, batched.message
    assert set(batched.metrics) == set(single.metrics)
    for name, value in single.metrics.items():
        factor = 100 if name in ACCEL_METRICS else 10
        assert_allclose(batched.metrics[name], value, rtol=factor * rtol, atol=1e-12, err_msg=name)


def test_sine_steer_variants_match_individual_runs(multi):
    variants = [dict(amplitude_deg=1.0, frequency_hz=0.5, speed_kmh=30.0, duration_s=3.0),
                dict(amplitude_deg=3.0, frequency_hz=1.0, speed_kmh=50.0, duration_s=3.0),
                dict(amplitude_deg=5.0, frequency_hz=0.8, speed_kmh=75.0, duration_s=2.5),
                dict(amplitude_deg=-2.0, frequency_hz=0.3, speed_kmh=60.0, duration_s=3.0)]
    maneuvers = [make_maneuver("sine-steer", **v) for v in variants]
    # batching is compared at the tolerance the bounds above were measured at (BDF's global error
    # grows past 10 rtol at the sine steer's default rtol 1e-5: 1e-4 of the peak yaw rate, both ways)
    rtol = 1e-3
    batched = simulate_batch(maneuvers, tire=multi, contributions=False, rtol=rtol, atol=1e-6)
    for m, b in zip(maneuvers, batched):
        single = simulate(m, tire=multi, contributions=False, method=b.attrs["method"], rtol=rtol, atol=1e-6)
        assert np.array_equal(b.t, single.t)            # the same output samples, own duration
        same = {k: v for k, v in single.attrs.items() if k != "engine"}
        assert {k: b.attrs[k] for k in same} == same     # re-runnable as a plain run
        assert_metrics_match(b, single, rtol)
        peak = np.max(np.abs(single.states["yaw_rate"]))
        assert np.max(np.abs(b.states["yaw_rate"] - single.states["yaw_rate"])) <= 10 * rtol * peak
    # the mirrored steer gives the mirrored yaw (sign of the amplitude carried per car)
    assert batched[3].metrics["final_lateral_position_m"] < 0 < batched[1].metrics["final_lateral_position_m"]


@pytest.mark.parametrize("mode, variants", [
    ("open_loop", [dict(brake_force_N=3000.0, speed_kmh=50.0), dict(brake_force_N=5000.0, speed_kmh=30.0),
                   dict(brake_force_N=4000.0, speed_kmh=60.0, brake_bias_front=0.7)]),
    ("slip_control", [dict(target_slip=-0.1, speed_kmh=50.0), dict(target_slip=-0.3, speed_kmh=30.0),
                      dict(target_slip=-0.2, speed_kmh=40.0)]),
])
def test_braking_to_standstill_matches_individual_runs(multi, mode, variants):
    maneuvers = [make_maneuver("brake", mode=mode, **v) for v in variants]
    batched = simulate_batch(maneuvers, tire=multi, contributions=False)
    rtol = maneuvers[0].default_rtol
    for m, b in zip(maneuvers, batched):
        single = simulate(m, tire=multi, contributions=False, method=b.attrs["method"])
        assert b.metrics["stopped"] == 1.0
        assert_metrics_match(b, single, rtol)
        # the run ends at the car's own standstill event, the event state appended as simulate does
        assert b.t[-1] == b.events["standstill"][0]
        assert_allclose(b.states["vx"][-1], m.stop_speed_mps, rtol=1e-6)


def test_stopped_car_stays_stopped_while_the_others_go_on(multi):
    slow, fast = (make_maneuver("brake", mode="open_loop", brake_force_N=6000.0, speed_kmh=v) for v in (20.0, 70.0))
    early, late = simulate_batch([slow, fast], tire=multi, contributions=False)
    t_stop = early.events["standstill"][0]
    assert late.t[-1] > 2 * t_stop                         # the batch went on well past the first stop
    assert early.t[-1] == t_stop and np.all(early.t <= t_stop)
    # frozen at its event state: no motion after the stop, and the same stop as on its own
    assert_allclose(early.states["vx"][-1], slow.stop_speed_mps, rtol=1e-6)
    alone = simulate(slow, tire=multi, contributions=False)
    assert_allclose(early.metrics["stopping_distance_m"], alone.metrics["stopping_distance_m"],
                    rtol=10 * slow.default_rtol)
    assert_allclose(late.metrics["stopping_distance_m"],
                    simulate(fast, tire=multi, contributions=False).metrics["stopping_distance_m"],
                    rtol=10 * fast.default_rtol)


def test_bad_mixes_are_rejected_with_clear_errors(multi):
    sine = make_maneuver("sine-steer", duration_s=1.0)
    with pytest.raises(BatchError, match="one class.*SineSteer.*StraightBraking"):
        simulate_batch([sine, make_maneuver("brake")], tire=multi)
    with pytest.raises(BatchError, match="differ in mode"):
        simulate_batch([make_maneuver("brake", mode="open_loop"), make_maneuver("brake", mode="slip_control")],
                       tire=multi)
    with pytest.raises(BatchError, match="differ in cycles"):
        simulate_batch([sine, sine.replace(cycles=1.0)], tire=multi)
    with pytest.raises(BatchError, match="one vehicle.*mass_kg"):
        simulate_batch([sine, sine], tire=multi, vehicle=[VehicleParams(), VehicleParams(mass_kg=1200.0)])
    with pytest.raises(BatchError, match="at least one"):
        simulate_batch([], tire=multi)


@dataclasses.dataclass(frozen=True)
class _ScalarOnlySteer(SineSteer):
    """A user manoeuvre whose steer formula only works for scalar parameters."""

    def steer(self, t, state):
        return float(np.deg2rad(self.amplitude_deg)) * np.sin(2 * np.pi * float(self.frequency_hz) * t)


def test_a_manoeuvre_that_does_not_vectorise_is_rejected_not_integrated_wrongly(multi):
    maneuvers = [_ScalarOnlySteer(amplitude_deg=a, duration_s=1.0) for a in (1.0, 2.0)]
    with pytest.raises(BatchError, match="_ScalarOnlySteer.*not vectorised"):
        simulate_batch(maneuvers, tire=multi)
    # equal parameters stay scalars, so the same class batches fine
    runs = simulate_batch([maneuvers[0], maneuvers[0]], tire=multi, contributions=False)
    assert_allclose(runs[0].states["yaw_rate"], runs[1].states["yaw_rate"], rtol=0, atol=1e-10)   # rounding of the stacked LU solve


def test_batched_defaults_keep_every_metric_within_one_percent_of_converged(multi):
    # issue 10: the accuracy target holds for sweeps too (BATCH_DEFAULT_RTOL and the step bound)
    rng = np.random.default_rng(7)
    maneuvers = [make_maneuver("sine-steer", speed_kmh=float(rng.uniform(20, 120)),
                               amplitude_deg=float(rng.uniform(0.5, 8)), frequency_hz=float(rng.uniform(0.3, 2.5)),
                               start_s=float(rng.uniform(0.5, 2.0)), duration_s=4.0) for _ in range(8)]
    floors = {"peak_lateral_accel_mps2": 0.02, "peak_yaw_rate_radps": 0.002, "peak_sideslip_rad": 1e-3,
              "final_speed_mps": 0.02, "final_lateral_position_m": 0.02}
    batched = simulate_batch(maneuvers, tire=multi, contributions=False)
    for m, run in zip(maneuvers, batched):
        converged = simulate(m, tire=multi, rtol=1e-9, atol=1e-11, contributions=False).metrics
        for key, floor in floors.items():
            assert abs(run.metrics[key] - converged[key]) <= 0.01 * max(abs(converged[key]), floor), (m, key)


@pytest.mark.parametrize("name, variants, stacks", [
    ("sine-steer", [dict(amplitude_deg=1.0, frequency_hz=0.5, speed_kmh=30.0), dict(amplitude_deg=-3.0, frequency_hz=1.1,
                                                                                     speed_kmh=75.0, duration_s=4.0)], True),
    ("brake", [dict(mode="open_loop", brake_force_N=3000.0, speed_kmh=50.0),
               dict(mode="open_loop", brake_force_N=4000.0, speed_kmh=60.0, brake_bias_front=0.7)], True),
    # the slip controller's record is not built for arrays over the cars: packed car by car
    ("brake", [dict(mode="slip_control", target_slip=-0.1, speed_kmh=50.0),
               dict(mode="slip_control", target_slip=-0.3, speed_kmh=30.0)], False),
])
def test_stacked_input_values_equal_each_cars_own_packing(multi, name, variants, stacks):
    """The compiled batch's leading buffer values of all cars from the stacked manoeuvre in one pass
    (batch._stacked_heads) are each car's own packing, bit for bit, or None (then each car is packed
    on its own), and the cars' systems built from the first car's (TwoTrackSystem.with_maneuver)
    start where their own would."""
    from vehsim.vehicle import compiled as engine
    from vehsim.vehicle.batch import BatchManeuver, _stacked_heads
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem
    vehicle, road = VehicleParams(), resolve_road(None, multi)
    prepared = [make_maneuver(name, **v).prepare(vehicle, road) for v in variants]
    own = [TwoTrackSystem(vehicle, road, p) for p in prepared]
    heads = _stacked_heads(engine, BatchManeuver(prepared), own[0], engine._input_values(own[0])[1])
    assert (heads is not None) == stacks
    for system, row in zip(own, heads if stacks else ()):
        np.testing.assert_array_equal(row, engine._input_values(system)[1])
    for system, p in zip(own, prepared):
        shared = own[0].with_maneuver(p)
        assert shared.layout == system.layout
        assert shared.maneuver is p and shared.record(1) is own[0].record(1)      # the constants shared
        np.testing.assert_array_equal(shared.initial_state(p.initial_speed_mps), system.initial_state(p.initial_speed_mps))


def test_with_maneuver_rebuilds_the_layout_for_other_controller_states(multi):
    """A manoeuvre with other controller states gets its own layout, as a system built for it."""
    from vehsim.vehicle.road import resolve_road
    from vehsim.vehicle.two_track import TwoTrackSystem
    vehicle, road = VehicleParams(), resolve_road(None, multi)
    steer = make_maneuver("sine-steer").prepare(vehicle, road)
    slip = make_maneuver("brake", mode="slip_control", target_slip=-0.2).prepare(vehicle, road)
    other = TwoTrackSystem(vehicle, road, steer).with_maneuver(slip)
    assert other.layout == TwoTrackSystem(vehicle, road, slip).layout
    assert other.layout.size == TwoTrackSystem(vehicle, road, steer).layout.size + 4
