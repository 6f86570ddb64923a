"""Vehicle-fit Jacobians from sensitivity copies on the base replay's step matrices (issue 19):
a copy's column is the independent replays' column to O(h), the same on both engines and under
inputs perturbed by (1 + 1e-9 e), and a copy is never taken for a replay of its parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from vehicle_inputs import first_seconds, perturbed

from vehsim.measurements.vehicle_tests import read_vehicle_test

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
NAME = "rubber_snow.mu_kinetic"


@pytest.fixture(scope="module")
def brake():
    """The shipped 10 mm braking run's first 1.2 s (wheels slip under the brake: stiff tire modes)."""
    return first_seconds(read_vehicle_test(DATA / "vt_brake_10mm.csv"), 1.2)


def _signals(test, result):
    from vehsim.measurements.replay import simulated_signals
    sim = simulated_signals(test, result)
    return np.concatenate([sim[c] / test.noise[c] for c in test.compared])


def _columns(test, engine, substeps=None, h=1e-6):
    """``(copy column, independent forward column, central column)`` of ``NAME`` (per unit of the
    parameter's bounds) on ``substeps`` steps per sample."""
    from vehsim.analysis.candidates import Condition, model_builder
    from vehsim.analysis.replay_grid import (
        replay_copies_on_grid,
        replay_on_grid,
        replay_on_grid_kept,
    )
    tire = model_builder("double")(Condition(*test.condition))
    v, (lo, hi) = tire.fit_parameters()[NAME]
    up, down = (tire.with_parameters({NAME: v + s * h * (hi - lo)}) for s in (1, -1))
    base, frozen = replay_on_grid_kept(test, tire, engine=engine, substeps=substeps)
    b = _signals(test, base)
    copy = (_signals(test, replay_copies_on_grid(test, [up], frozen, engine=engine)[0]) - b) / h
    plus, minus = (_signals(test, replay_on_grid(test, t, engine=engine, substeps=substeps)) for t in (up, down))
    return copy, (plus - b) / h, (plus - minus) / (2 * h)


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def columns(brake):
    pytest.importorskip("numba")
    return {s: _columns(brake, "numba", s) for s in (2, 4)}


def test_copy_column_is_the_replays_column_to_first_order_in_the_step(columns):
    """The held matrix misses the stiff modes' change with the parameter: the copy's column differs
    from the independent replays' (central difference) by O(h). Measured on this run: 1.20 % at
    2 steps per sample (5 ms), 0.49 % at 4, 0.19 % at 8 (2.4-2.6x per halving); a central and a
    forward difference of the replays agree to 7e-6 (smooth in the parameter). Asserted: within
    3 % at 5 ms, and the error falls by more than 1.8x when the step halves (first order or
    better), while the replays' own difference quotients agree to 1e-4."""
    errors = {}
    for s, (copy, forward, central) in columns.items():
        assert _rel(forward, central) < 1e-4
        errors[s] = _rel(copy, central)
    assert errors[2] < 0.03
    assert errors[2] / errors[4] > 1.8


def test_the_base_replay_is_unchanged_by_keeping_its_matrices(brake):
    pytest.importorskip("numba")
    from vehsim.analysis.candidates import Condition, model_builder
    from vehsim.analysis.replay_grid import replay_on_grid, replay_on_grid_kept
    tire = model_builder("double")(Condition(*brake.condition))
    kept, frozen = replay_on_grid_kept(brake, tire, engine="numba")
    np.testing.assert_array_equal(_signals(brake, kept), _signals(brake, replay_on_grid(brake, tire, engine="numba")))
    assert frozen.LU.shape[0] == len(brake) - 1 and frozen.FT.shape[0] == 2 * (len(brake) - 1)


def test_copy_columns_agree_across_engines_and_perturbed_inputs(brake, columns):
    """numpy runs the same scheme (the copies in lockstep, one solve per stage for all): on 0.3 s
    its copy column equals numba's to 1.7e-6 relative at the fits' step 1e-6, as the independent
    replays' columns do (1.7e-6: the engines' replays differ by rounding, divided by the step);
    the column of inputs times (1 + 1e-9 e) moves by 5e-8 (rounding is not amplified). Asserted:
    2e-5 across engines, 1e-6 under the perturbation."""
    short = first_seconds(brake, 0.3)
    assert _rel(_columns(short, "numpy")[0], _columns(short, "numba")[0]) < 2e-5
    assert _rel(_columns(perturbed(brake, 3), "numba")[0], columns[2][0]) < 1e-6


def test_a_copy_is_never_returned_as_a_prediction(brake):
    """copy_predictions caches real replays only (the base, and the one independent replay that
    checks the run's copies): every cached prediction is replay_on_grid's bit for bit, and
    predicting at a copy's point replays it, which differs from the copy."""
    pytest.importorskip("numba")
    from vehsim.analysis.candidates import model_builder
    from vehsim.analysis.replay_grid import replay_on_grid
    from vehsim.analysis.vehicle_fit import VehicleFitProblem
    problem = VehicleFitProblem([brake], model_builder("double"))
    values = problem.defaults()
    points = []
    for name in (NAME, "rubber_snow.stiffness_x_per_load"):
        lo, hi = problem.table[name][1]
        points.append(values | {name: values[name] + 1e-3 * (hi - lo)})
    base, copies = problem.copy_predictions(values, points)
    assert problem.copies == 2 and not problem.copies_refused
    assert problem._key(0, values) in problem._cache and len(problem._cache) <= 2

    def real(v):
        return _signals(brake, replay_on_grid(brake, problem.model(brake.condition, v)))

    for key, cached in problem._cache.items():
        np.testing.assert_array_equal(cached, real(dict(key[1])))
    np.testing.assert_array_equal(base, real(values))
    for point, copy in zip(points, copies):
        replayed = problem.predict(point)
        np.testing.assert_array_equal(replayed, real(point))
        assert not np.array_equal(replayed, copy)
