"""A fit's replays set up once per run (analysis/replay_plan.py) give what replay_on_grid gives, bit for
bit; a tire of another structure, or a changed effect contract, goes the full way (issue 19)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from vehicle_inputs import first_seconds

from vehsim.measurements.vehicle_tests import read_vehicle_test
from vehsim.tires import make_tire
from vehsim.tires.base import TireModel, _same_contract

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"


@pytest.fixture(scope="module")
def problem():
    pytest.importorskip("numba")
    from vehsim.analysis.candidates import model_builder
    from vehsim.analysis.vehicle_fit import VehicleFitProblem
    brakes = [t for t in (read_vehicle_test(p) for p in sorted(DATA.glob("vt_*.csv"))) if t.kind == "braking"]
    return VehicleFitProblem([first_seconds(t, 1.6) for t in brakes], model_builder("double"))


def _signals(test, result):
    from vehsim.measurements.replay import simulated_signals
    sim = simulated_signals(test, result)
    return np.concatenate([sim[c] / test.noise[c] for c in test.compared])


def test_planned_replays_equal_replay_on_grid_bit_for_bit(problem):
    from vehsim.analysis.replay_grid import replay_many_on_grid, replay_on_grid
    from vehsim.analysis.replay_plan import GridReplayPlan
    defaults = problem.defaults()
    sets = [{k: v * (1 + 0.02 * j) for k, v in defaults.items()} for j in range(3)]
    for i, test in enumerate(problem.tests):
        problem.prefetch(sets, runs=[i])                       # the batched plan call (ros2_grid_batch)
        assert isinstance(problem._plans[i], GridReplayPlan)
        many = replay_many_on_grid(test, [problem.model(test.condition, v) for v in sets])
        for values, full in zip(sets, many):
            single = replay_on_grid(test, problem.model(test.condition, values))
            np.testing.assert_array_equal(problem.predict_run(i, values), _signals(test, single))
            np.testing.assert_array_equal(_signals(test, full), _signals(test, single))
        fresh = {k: v * 0.97 for k, v in defaults.items()}       # one set alone (ros2_grid)
        np.testing.assert_array_equal(problem.predict_run(i, fresh),
                                      _signals(test, replay_on_grid(test, problem.model(test.condition, fresh))))


def test_a_tire_of_another_structure_is_not_laid_into_the_plan(problem):
    from vehsim.tires.rolling_resistance import RollingResistance
    problem.predict_run(0, problem.defaults())
    plan = problem._plans[0]
    base = problem.base_models[next(iter(problem.base_models))]
    assert plan.buffer(base) is not None
    assert plan.buffer(base.with_effect(RollingResistance())) is None


def test_with_parameters_skips_only_checks_whose_inputs_did_not_change():
    tire = make_tire("double")
    values = {k: v * 1.1 for k, (v, _) in tire.fit_parameters().items()}
    fast = tire.with_parameters(values)
    full = TireModel(fast.effects, tire.name)               # every effect checked again
    assert fast == full and fast._resistance == full._resistance and fast._plugin == full._plugin
    assert fast.fit_parameters() == full.fit_parameters()
    assert all(_same_contract(e, old) for e, old in zip(fast.effects, tire.effects))
    renamed = dataclasses.replace(tire.effects[0], name="other")
    assert not _same_contract(renamed, tire.effects[0])
    with pytest.raises(KeyError, match="no fittable parameter"):
        tire.with_parameters({f"{tire.effects[0].name}.no_such": 1.0})


def test_copies_taken_run_by_run_in_threads_equal_the_batch_and_one_thread(problem, monkeypatch):
    """A Jacobian's sensitivity copies taken in the two replay threads, each run's copies one after
    the other (``serial``), are the batch loop's (``ros2_grid_frozen_batch``) and a one-thread
    fit's, bit for bit, stored in run order (vehicle_fit.copy_predictions)."""
    from vehsim.analysis import vehicle_fit
    values = problem.defaults()
    names = ("rubber_snow.mu_kinetic", "rubber_snow.stiffness_x_per_load", "snow_snow.mu_kinetic")
    points = [values | {n: values[n] + 1e-3 * (problem.table[n][1][1] - problem.table[n][1][0])} for n in names]

    problem.predict(values)
    i = 0
    plan, (_, _, frozen, tire) = problem._plan_of(i), problem._kept[i]
    buffers = [plan.buffer(problem.model(problem.tests[i].condition, p), problem._layouts) for p in points]
    serial, batch = plan.copies(frozen, buffers, serial=True), plan.copies(frozen, buffers)
    for a, b in zip(serial, batch):
        np.testing.assert_array_equal(_signals(problem.tests[i], a), _signals(problem.tests[i], b))

    def copies(threads):
        monkeypatch.setattr(vehicle_fit, "_replay_threads", lambda: threads)
        fresh = problem.subset(range(len(problem.tests)))
        return fresh.copy_predictions(values, points)

    (base2, copies2), (base1, copies1) = copies(2), copies(1)
    assert len(problem.tests) > 1
    np.testing.assert_array_equal(base2, base1)
    for a, b in zip(copies2, copies1):
        np.testing.assert_array_equal(a, b)
