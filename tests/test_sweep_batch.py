"""Batched maneuver sweeps (--batch N): the same stored results as one case at a time.

Tolerances as in tests/test_vehicle_batch.py: 10 rtol for metrics that are states or their
integrals, 100 rtol for acceleration peaks (tire forces amplify the state error through the slip).
"""

import numpy as np
from numpy.testing import assert_allclose

from vehsim.sweep import parse_spec, read_results, run_sweep
from vehsim.sweep import cases as cases_module
from vehsim.sweep.cases import batch_key
from vehsim.sweep.runner import plan_tasks
from vehsim.vehicle import batch as batch_module

SPEC = """
[sweep]
name = "sine-batch"
kind = "maneuver"
[base]
"maneuver.name" = "sine-steer"
"maneuver.duration_s" = 2.0
"tire.model" = "double"
[grid]
"maneuver.amplitude_deg" = [1.0, 3.0, 5.0]
"maneuver.speed_kmh" = [40.0, 70.0]
[output]
series = ["yaw_rate"]
"""
RTOL = 1e-3                                # SineSteer.default_rtol
ACCEL = {"peak_lateral_accel_mps2"}


def stored(path):
    return {c.key: c for c in read_results(path, series=True)}


def assert_same_results(batched, plain):
    assert set(batched) == set(plain)
    for key, p in plain.items():
        b = batched[key]
        assert b.status == p.status == "done", b.error
        assert b.units == p.units
        assert set(b.metrics) == set(p.metrics)
        for name, value in p.metrics.items():
            if name == "rhs_evaluations_count":   # counts batched evaluations: not a result
                continue
            assert_allclose(b.metrics[name], value, rtol=(100 if name in ACCEL else 10) * RTOL, err_msg=name)
        assert np.array_equal(b.series["t"], p.series["t"])
        peak = np.max(np.abs(p.series["yaw_rate"]))
        assert np.max(np.abs(b.series["yaw_rate"] - p.series["yaw_rate"])) <= 10 * RTOL * peak


def test_batched_sweep_stores_the_same_metrics_as_the_unbatched_one(tmp_path):
    spec = parse_spec(SPEC)
    plain = run_sweep(spec, tmp_path / "plain.h5", workers=1, progress=False)
    batched = run_sweep(spec, tmp_path / "batched.h5", workers=1, progress=False, batch_size=4)
    assert (plain.done, batched.done, batched.failed) == (6, 6, 0)
    assert_same_results(stored(tmp_path / "batched.h5"), stored(tmp_path / "plain.h5"))
    # two tasks of three cars, each in one compiled call with its own step control (issue 19): every car
    # takes the evaluations of its own unbatched run
    counts = {c.key: c.metrics["rhs_evaluations_count"] for c in read_results(tmp_path / "batched.h5")}
    assert counts == {c.key: c.metrics["rhs_evaluations_count"] for c in read_results(tmp_path / "plain.h5")}
    assert stored(tmp_path / "batched.h5")[spec.cases[0].key].units["peak_yaw_rate_radps"] == "rad/s"
    again = run_sweep(spec, tmp_path / "batched.h5", workers=1, progress=False, batch_size=4)
    assert (again.ran, again.skipped) == (0, 6)               # resume unchanged


def test_tasks_group_batchable_cases_independent_of_what_is_done():
    spec = parse_spec(SPEC.replace('"tire.model" = "double"', '').replace(
        "[grid]", '[grid]\n"tire.model" = ["double", "single"]'))
    tasks = plan_tasks(spec.cases, batch_size=5)
    assert sorted(c.index for t in tasks for c in t) == list(range(12))
    assert all(len({batch_key(c) for c in t}) == 1 for t in tasks)     # one vehicle/tire per task
    assert sorted(len(t) for t in tasks) == [3, 3, 3, 3]                # 6 per tire: 2 equal tasks each
    assert plan_tasks(spec.cases, batch_size=1) == [[c] for c in spec.cases]
    # a resumed sweep reruns the whole task of a missing case, so its ODE system is the same
    missing = tasks[1][1]
    assert plan_tasks(spec.cases, batch_size=5, todo={missing.key}) == [tasks[1]]
    # stops restart a batch's solver: braking cases are not batched by default
    brake = parse_spec(SPEC.replace('"sine-steer"', '"brake"').replace('"maneuver.amplitude_deg" = [1.0, 3.0, 5.0]',
                                                                       '"maneuver.brake_force_N" = [2000.0, 4000.0]'))
    assert {batch_key(c) for c in brake.cases} == {None}


def test_braking_cases_batch_when_enabled_with_the_same_results(tmp_path, monkeypatch):
    spec = parse_spec(SPEC.replace('"sine-steer"', '"brake"').replace(
        '"maneuver.amplitude_deg" = [1.0, 3.0, 5.0]', '"maneuver.brake_force_N" = [3000.0, 5000.0]\n'
        '"maneuver.mode" = ["open_loop"]').replace('"maneuver.duration_s" = 2.0', '"maneuver.duration_s" = 15.0'))
    plain = run_sweep(spec, tmp_path / "plain.h5", workers=1, progress=False)
    monkeypatch.setattr(cases_module, "BATCH_STOPPING_MANEUVERS", True)
    assert len({batch_key(c) for c in spec.cases}) == 1
    real, calls = batch_module.simulate_batch, []

    def counted(maneuvers, **kwargs):
        runs = real(maneuvers, **kwargs)
        calls.append([r.success for r in runs])
        return runs

    monkeypatch.setattr(batch_module, "simulate_batch", counted)
    batched = run_sweep(spec, tmp_path / "batched.h5", workers=1, progress=False, batch_size=4)
    assert plain.done == batched.done == 4
    assert calls == [[True] * 4]                          # one batch of four stops, none fell back
    rtol = 1e-4                                          # StraightBraking.default_rtol
    b, p = stored(tmp_path / "batched.h5"), stored(tmp_path / "plain.h5")
    for key in p:
        for name in ("stopping_distance_m", "stopping_time_s"):
            assert_allclose(b[key].metrics[name], p[key].metrics[name], rtol=10 * rtol, err_msg=name)


def test_a_failing_batch_falls_back_to_per_case_runs(tmp_path, monkeypatch):
    spec = parse_spec(SPEC)
    plain = run_sweep(spec, tmp_path / "plain.h5", workers=1, progress=False)
    assert plain.done == 6

    def broken(*args, **kwargs):
        raise FloatingPointError("the batch diverged")

    monkeypatch.setattr(batch_module, "simulate_batch", broken)
    report = run_sweep(spec, tmp_path / "fallback.h5", workers=1, progress=False, batch_size=6)
    assert (report.done, report.failed) == (6, 0)
    fallback = stored(tmp_path / "fallback.h5")
    for key, p in stored(tmp_path / "plain.h5").items():      # per-case runs: identical results
        assert fallback[key].metrics == p.metrics


def test_one_bad_case_does_not_sink_the_others(tmp_path, monkeypatch):
    spec = parse_spec(SPEC)
    bad = spec.cases[2].key
    real_batch, real_runner = batch_module.simulate_batch, cases_module._RUNNERS["maneuver"]

    def batch_with_a_failure(maneuvers, **kwargs):
        runs = real_batch(maneuvers, **kwargs)
        runs[2].success, runs[2].message = False, "solver failed at t = 1 s"
        return runs

    def runner(case):
        if case.key == bad:
            raise RuntimeError("solver failed at t = 1 s, also alone")
        return real_runner(case)

    monkeypatch.setattr(batch_module, "simulate_batch", batch_with_a_failure)
    monkeypatch.setitem(cases_module._RUNNERS, "maneuver", runner)
    report = run_sweep(spec, tmp_path / "r.h5", workers=1, progress=False, batch_size=6)
    assert (report.done, report.failed) == (5, 1)
    results = stored(tmp_path / "r.h5")
    assert "also alone" in results[bad].error           # its own per-case error is recorded
    assert all(r.status == "done" and r.metrics["peak_yaw_rate_radps"] > 0 for k, r in results.items() if k != bad)


def test_batched_results_do_not_depend_on_the_worker_count_or_on_a_resume(tmp_path, monkeypatch):
    """The batch plan is a function of the spec and --batch only: two workers store exactly what one
    does, and a case rerun after a failure is integrated with the same cars as in one go."""
    spec = parse_spec(SPEC)
    one = run_sweep(spec, tmp_path / "one.h5", workers=1, progress=False, batch_size=6)
    two = run_sweep(spec, tmp_path / "two.h5", workers=2, progress=False, batch_size=6)
    assert one.done == two.done == 6
    reference = stored(tmp_path / "one.h5")
    assert {k: c.metrics for k, c in stored(tmp_path / "two.h5").items()} == {k: c.metrics for k, c in reference.items()}
    bad = spec.cases[1].key
    real_outputs, real_runner = cases_module._maneuver_outputs, cases_module._RUNNERS["maneuver"]

    def outputs(case, result):
        if case.key == bad:
            raise RuntimeError("failed once")
        return real_outputs(case, result)

    def runner(case):
        if case.key == bad:
            raise RuntimeError("failed once, also alone")
        return real_runner(case)

    monkeypatch.setattr(cases_module, "_maneuver_outputs", outputs)
    monkeypatch.setitem(cases_module._RUNNERS, "maneuver", runner)
    first = run_sweep(spec, tmp_path / "resumed.h5", workers=1, progress=False, batch_size=6)
    assert (first.done, first.failed) == (5, 1)
    monkeypatch.undo()
    again = run_sweep(spec, tmp_path / "resumed.h5", workers=1, progress=False, batch_size=6)
    assert (again.ran, again.done) == (1, 6)
    resumed = stored(tmp_path / "resumed.h5")
    assert resumed[bad].metrics == reference[bad].metrics          # exactly: the same six-car system
    assert resumed[bad].attempts == 2
