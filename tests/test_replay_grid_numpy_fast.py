"""The numpy engine's fast grid paths change no number: a replay with its inputs tabulated and each
step's two evaluations at one state in one call, and sensitivity copies evaluated in one stacked
right-hand-side call, equal the plain loops (one call per evaluation, per copy) bit for bit; copies
that cannot be stacked run one by one, counted."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from vehicle_inputs import first_seconds

from vehsim.measurements.vehicle_tests import read_vehicle_test

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"


@pytest.fixture(scope="module")
def brake():
    """The shipped 10 mm braking run's first 0.4 s (the wheels slip under the brake)."""
    return first_seconds(read_vehicle_test(DATA / "vt_brake_10mm.csv"), 0.4)


@pytest.fixture(scope="module")
def tire(brake):
    from vehsim.analysis.candidates import Condition, model_builder
    return model_builder("double")(Condition(*brake.condition))


def _plain_replay(test, tire, substeps):
    """The grid replay by the plain loop: one right-hand-side call per evaluation, inputs by their laws."""
    from vehsim.analysis import replay_grid as rg
    system, prepared, f, jac, _ = rg._system(test, tire, "numpy")
    y0 = system.initial_state(prepared.initial_speed_mps)
    return rg._ros2_numpy(f, jac, y0, float(prepared.step_s), len(prepared.steer_rad), substeps, rg.GAMMA, store=True)


@pytest.mark.parametrize("substeps", [2, 8])
def test_the_fast_replay_is_the_plain_loops_bit_for_bit(brake, tire, substeps):
    """At 2 steps per sample (a Jacobian per sample) and 8 (the locked grid: one per step)."""
    from vehsim.analysis.replay_grid import replay_on_grid_kept
    result, frozen = replay_on_grid_kept(brake, tire, engine="numpy", substeps=substeps)
    Y, good, plain = _plain_replay(brake, tire, substeps)
    assert good == len(brake)
    np.testing.assert_array_equal(np.array([result.states[k] for k in result.states]), Y)
    np.testing.assert_array_equal(frozen.LU, plain.LU)
    np.testing.assert_array_equal(frozen.FT, plain.FT)


def _copy_tires(tire, names):
    params = tire.fit_parameters()
    return [tire.with_parameters({k: params[k][0] * (1 + 1e-3)}) for k in names]


def _per_copy(test, tires, frozen):
    from vehsim.analysis import replay_grid as rg
    setups = [rg._system(test, t, "numpy") for t in tires]
    return rg._ros2_numpy_frozen([s[2] for s in setups], np.tile(frozen.y0[:, None], (1, len(tires))), frozen,
                                 rg.GAMMA)


def test_stacked_copies_are_the_per_copy_loops_bit_for_bit(brake, tire):
    """Copies moving the rubber and the snow-snow brush (the digging-free double tire), stacked."""
    from vehsim.analysis import replay_grid as rg
    _, frozen = rg.replay_on_grid_kept(brake, tire, engine="numpy")
    tires = _copy_tires(tire, ["rubber_snow.mu_kinetic", "rubber_snow.stiffness_x_per_load",
                               "snow_snow.mu_kinetic", "snow_snow.stiffness_y_per_load"])
    before = dict(rg.COPY_EVALUATIONS)
    results = rg.replay_copies_on_grid(brake, tires, frozen, engine="numpy")
    assert rg.COPY_EVALUATIONS["stacked"] == before["stacked"] + 1
    assert all(r.attrs["copy_evaluation"] == "stacked" for r in results)
    Y, good = _per_copy(brake, tires, frozen)
    assert np.all(good == len(brake))
    for c, r in enumerate(results):
        np.testing.assert_array_equal(np.array([r.states[k] for k in r.states]), Y[c])


@dataclass(frozen=True)
class _Switch:
    """A user effect (numpy only) whose law branches on its parameter in Python: it cannot run with the
    parameter an array over copies."""

    gain: float = 0.01
    name: str = "switch"
    fit_bounds = {"gain": (0.0, 1.0)}

    def forces(self, kin):
        scale = 2.0 if self.gain > 0.5 else 1.0
        return -scale * self.gain * kin.Fz * np.tanh(kin.vx), 0.0 * kin.Fz


def test_copies_that_do_not_stack_run_one_by_one_counted(brake, tire):
    from vehsim.analysis import replay_grid as rg
    from vehsim.vehicle.stacked import stacked_system
    user = tire.with_effect(_Switch())
    tires = [user.with_parameters({"switch.gain": g}) for g in (0.02, 0.03)]
    reason = stacked_system([rg._system(brake, t, "numpy")[0] for t in tires])[1]
    assert "switch" in reason
    _, frozen = rg.replay_on_grid_kept(brake, user, engine="numpy")
    before = dict(rg.COPY_EVALUATIONS)
    results = rg.replay_copies_on_grid(brake, tires, frozen, engine="numpy")
    assert rg.COPY_EVALUATIONS["per-copy"] == before["per-copy"] + 1
    assert results[0].attrs["copy_evaluation"].startswith("per-copy")
    Y, _ = _per_copy(brake, tires, frozen)
    np.testing.assert_array_equal(np.array([results[1].states[k] for k in results[1].states]), Y[1])


def test_a_stack_whose_law_does_not_broadcast_is_refused(brake, tire):
    """A kernel that branches on a parameter in Python raises on the stacked record: the probe
    comparison refuses it (the guard, not the structure, catches it). The effect is made to look
    built in (its module), as a user's differing effect is refused before the guard."""
    from vehsim.analysis import replay_grid as rg
    from vehsim.tires.base import KernelEffect

    @dataclass(frozen=True)
    class Branching(KernelEffect):
        gain: float = 0.01
        name: str = "branching"
        fit_bounds = {"gain": (0.0, 1.0)}

        def kernel(kin, p):
            return -(2.0 if p.gain > 0.5 else 1.0) * p.gain * kin.Fz, 0.0 * kin.Fz

    Branching.__module__ = "vehsim.branching_for_the_test"
    user = tire.with_effect(Branching())
    assert not any(user._plugin)
    tires = [user.with_parameters({"branching.gain": g}) for g in (0.02, 0.03)]
    setups = [rg._system(brake, t, "numpy") for t in tires]
    _, frozen = rg.replay_on_grid_kept(brake, user, engine="numpy")
    rhs, how = rg._stacked_rhs([s[0] for s in setups], [s[1] for s in setups],
                               np.tile(frozen.y0[:, None], (1, 2)), frozen)
    assert rhs is None and how == "per-copy: the stacked right-hand side differs from a copy's own"
