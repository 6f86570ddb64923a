"""Vehicle tests: file format and validation, compiled replay, fit and diagnosis through the vehicle (issue 11).

The diagnosis tests run on the shipped synthetic set (``vt_*.csv``: the double tire plus snow
braking 4x the thesis's, two braking runs at 25 and 10 mm of D7, a coast-down and a sine steer)
and on a control set made here with nothing hidden.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
from vehsim.analysis.vehicle_fit import fit_vehicle
from vehsim.analysis.vehicle_synthetic import make_vehicle_tests
from vehsim.measurements import MeasurementError
from vehsim.measurements.replay import ReplayInputs, replay, replay_residuals
from vehsim.measurements.vehicle_tests import read_vehicle_test
from vehsim.tires import make_tire

DATA = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
SET = sorted(DATA.glob("vt_*.csv"))
CANDIDATES = ["snow_braking", "rolling_resistance"]


def _truth(test):
    header = [line for line in Path(DATA / test.name).read_text().splitlines() if line.startswith("# truth:")][0]
    return json.loads(header.split(":", 1)[1])


@pytest.fixture(scope="module")
def shipped():
    return [read_vehicle_test(p) for p in SET]


def _rewrite(tmp_path, name, edit, header=True):
    """A copy of the shipped braking run with its columns changed by ``edit(columns)``."""
    from vehsim.measurements.io import read_csv_columns
    from vehsim.measurements.vehicle_tests import write_vehicle_test
    cols = {k: np.asarray(v, float) for k, v in read_csv_columns(DATA / "vt_brake_25mm.csv").items()}
    edit(cols)
    conditions = {"tire": "nordic", "snow": "D7", "snow_depth_m": 0.025} if header else {}
    path = tmp_path / name
    if header:
        write_vehicle_test(path, cols, conditions)
    else:
        from vehsim.measurements.vehicle import VehicleMeasurements, write_vehicle_measurements
        write_vehicle_measurements(path, VehicleMeasurements(cols))
    return path


# -- format -----------------------------------------------------------------------------------------
def test_header_line_gives_the_conditions_and_set_overrides_them(shipped):
    by_name = {t.name: t for t in shipped}
    assert tuple(by_name["vt_brake_10mm.csv"].condition) == ("nordic", "D7", 0.010)
    assert by_name["vt_brake_25mm.csv"].kind == "braking" and by_name["vt_sine_25mm.csv"].kind == "steering"
    other = read_vehicle_test(DATA / "vt_brake_10mm.csv", "snow_depth_m=0.02")
    assert other.condition[2] == 0.02
    # measured noise estimates are the documented synthetic sensor noise (0.02 m/s, 0.05 m/s^2)
    assert by_name["vt_coast_25mm.csv"].noise["speed_mps"] == pytest.approx(0.02, rel=0.15)
    assert by_name["vt_coast_25mm.csv"].noise["ax_mps2"] == pytest.approx(0.05, rel=0.15)


def test_no_conditions_is_an_error_naming_the_header_line(tmp_path):
    path = _rewrite(tmp_path, "plain.csv", lambda c: None, header=False)
    with pytest.raises(MeasurementError, match="# vehsim: tire=nordic"):
        read_vehicle_test(path)
    assert read_vehicle_test(path, {"tire": "nordic", "snow": "D7", "snow_depth_m": 0.025}).condition[1] == "D7"
    with pytest.raises(MeasurementError, match="did you mean 'snow_depth_m'"):
        read_vehicle_test(path, "tire=nordic snow=D7 snow_depth=0.025")


def test_brake_pressure_becomes_torque_with_the_documented_gain(tmp_path):
    def to_pressure(c):
        for w, gain in (("FL", 20.0), ("FR", 20.0), ("RL", 10.0), ("RR", 10.0)):
            c[f"brake_pressure_{w}_bar"] = -c.pop(f"torque_{w}_Nm") / gain
    path = _rewrite(tmp_path, "pressure.csv", to_pressure)
    with pytest.raises(MeasurementError, match="brake gain"):
        read_vehicle_test(path)
    test = read_vehicle_test(path, "brake_gain_front_Nm_per_bar=20 brake_gain_rear_Nm_per_bar=10")
    original = read_vehicle_test(DATA / "vt_brake_25mm.csv")
    np.testing.assert_allclose(test.torque, original.torque, atol=1e-6)


@pytest.mark.parametrize("edit, match", [
    (lambda c: [c.__setitem__(k, -c[k]) for k in list(c) if k.startswith("torque_")], "sign is flipped"),
    (lambda c: [c.__setitem__(k, c[k] * 60 / (2 * np.pi)) for k in list(c) if k.startswith("wheel_speed")], "rpm"),
    (lambda c: c.__setitem__("time_s", np.where(c["time_s"] > 1.0, c["time_s"] + 0.5, c["time_s"])), "time gap"),
    (lambda c: [c.__setitem__(k, c[k] / 1000) for k in list(c) if k.startswith("torque_")], "kN m"),
])
def test_bad_inputs_get_one_error_saying_the_fix(tmp_path, edit, match):
    path = _rewrite(tmp_path, "bad.csv", edit)
    with pytest.raises(MeasurementError, match=match):
        read_vehicle_test(path)


# -- replay ------------------------------------------------------------------------------------------
def test_replay_inputs_interpolate_the_measured_series_on_numpy_and_compiled(shipped):
    sine = next(t for t in shipped if t.kind == "steering")
    m = sine.maneuver
    t = np.array([0.0, 0.505, 1.2345, 2.99])
    expected = np.deg2rad(np.interp(t, sine.time, sine.data["steer_deg"]))
    np.testing.assert_allclose(m.steer(t, None), expected, atol=2e-4)    # resampled to 10 ms
    assert isinstance(m, ReplayInputs)


def test_replay_of_the_truth_tire_matches_to_the_noise_and_the_base_does_not(shipped):
    brake = next(t for t in shipped if t.name == "vt_brake_25mm.csv")
    truth = make_tire("double", tire_set="nordic", snow="D7", depth_m=0.025)
    from vehsim.analysis.candidates import BUILTIN_CANDIDATES, Condition
    hidden = truth.with_effect(BUILTIN_CANDIDATES["snow_braking"].effect(Condition("nordic", "D7", 0.025)))
    hidden = hidden.with_parameters({"snow_braking.scale": _truth(brake)["hidden_params"]["scale"]})
    r_truth = replay(brake, hidden)
    assert r_truth.attrs["engine"] in ("numba", "numpy")
    rms_truth = float(np.sqrt(np.mean(replay_residuals(brake, r_truth) ** 2)))
    rms_base = float(np.sqrt(np.mean(replay_residuals(brake, replay(brake, truth)) ** 2)))
    assert rms_truth < 1.3            # residuals in units of sensor noise
    assert rms_base > 10 * rms_truth  # the base model brakes too late: less deceleration
    assert replay(brake, truth).signals["speed"][-1] > r_truth.signals["speed"][-1]


def test_replay_runs_on_the_compiled_engine_when_numba_is_there(shipped):
    pytest.importorskip("numba")
    r = replay(shipped[0], make_tire("double"))
    assert r.attrs["engine"] == "numba"


# -- fit -----------------------------------------------------------------------------------------------
def test_fit_vehicle_recovers_the_hidden_snow_braking_scale(shipped):
    """The two braking runs (25 and 10 mm), their first 2 s: braking from 0.5 s on."""
    brakes = [_short(t, 2.0) for t in shipped if t.kind == "braking"]
    fit = fit_vehicle(brakes, "double", candidates=["snow_braking"], parameters=["snow_braking.scale"],
                      identifiability=False)
    truth = _truth(shipped[0])["hidden_params"]["scale"]
    assert fit.params["snow_braking.scale"] == pytest.approx(truth, rel=0.03)
    assert fit.stderr["snow_braking.scale"] is not None and fit.rmse < 1.5


# -- diagnosis -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hidden_diagnosis(shipped):
    """The shipped set, the first 2 s of each run (braking from 0.5 s; the transfer check, which
    does not decide, left out; the full set with all candidates: benchmarks/vehicle_verdicts.py)."""
    return diagnose_vehicle([_short(t, 2.0) for t in shipped], "double", CANDIDATES, starts=1, transfer=False)


def test_diagnosis_names_the_hidden_snow_braking_and_separates_its_look_alike(hidden_diagnosis):
    report = hidden_diagnosis.to_dict()
    assert report["missing_effect"] == "snow_braking"
    assert {"base", "base_rmse", "candidates", "missing_effect"} <= set(report)
    assert {"effect", "rmse", "cv_rmse", "params"} <= set(report["candidates"][0])
    best = report["candidates"][0]
    assert best["cv_rmse"] < 0.1 * report["base_cv_rmse"]
    assert best["params"]["snow_braking.scale"] == pytest.approx(4.0, rel=0.05)
    # two snow depths tell snow braking from rolling resistance, with margin (none borderline)
    assert report["ambiguous_with"] == [] and report["borderline"] == []
    assert [e["outcome"] for e in report["separation"]] == ["yes"]
    json.dumps(report)


def test_one_snow_depth_cannot_separate_snow_braking_from_rolling_resistance(shipped):
    """The 25 mm runs, their first 2 s (the transfer check, which does not decide, left out): at one
    depth and one load both effects are one constant resistance; the pair is reported ambiguous
    (here tied: CV 1.0811 each) with the run that separates them."""
    one_depth = [_short(t, 2.0) for t in shipped if t.condition[2] == 0.025]
    report = diagnose_vehicle(one_depth, "double", CANDIDATES, starts=1, transfer=False).to_dict()
    assert report["missing_effect"] in CANDIDATES and report["borderline"] == []
    other = ({"snow_braking", "rolling_resistance"} - {report["missing_effect"]}).pop()
    assert report["ambiguous_with"] == [other]
    suggestion = next(e["suggestion"] for e in report["separation"] if not e["separable"])
    assert "second snow depth" in suggestion and "loads" in suggestion


def test_control_set_without_a_hidden_effect_gets_null(tmp_path):
    runs = {"brake": ("braking", 0.025, 2.0), "coast": ("coast-down", 0.025, 2.0), "sine": ("sine-steer", 0.025, 2.0)}
    tests = [read_vehicle_test(p) for p in make_vehicle_tests(tmp_path, None, runs=runs, seed=5)]
    report = diagnose_vehicle(tests, "double", CANDIDATES, starts=1, transfer=False).to_dict()
    assert report["missing_effect"] is None
    assert report["nothing_missing"] and report["borderline"] == []
    assert all(c["significance"] == "no" for c in report["candidates"])
    # with margin: the base within noise (measured CV / floor 1.07, borderline from 1.42)
    assert report["base_cv_rmse"] < 1.2 * report["noise_floor"]


# -- issue 14: locked wheels, folds within runs, verdicts that do not depend on the engine --------------
def test_a_locked_wheel_stop_passes_the_unit_check_on_its_free_rolling_samples(tmp_path):
    """Wheel speeds 0 from 1.2 s on (the wheels lock under the brake torque): not a unit error."""
    def lock(c):
        for w in ("FL", "FR", "RL", "RR"):
            c[f"wheel_speed_{w}_radps"] = np.where(c["time_s"] > 1.2, 0.0, c[f"wheel_speed_{w}_radps"])
    test = read_vehicle_test(_rewrite(tmp_path, "locked.csv", lock))
    assert test.kind == "braking"
    # a wheel speed in rpm is still caught on the free-rolling part of the same run
    def rpm(c):
        lock(c)
        for w in ("FL", "FR", "RL", "RR"):
            c[f"wheel_speed_{w}_radps"] *= 60 / (2 * np.pi)
    with pytest.raises(MeasurementError, match="free-rolling.*rpm"):
        read_vehicle_test(_rewrite(tmp_path, "locked_rpm.csv", rpm))


def test_wheel_spin_law_holds_a_braked_wheel_at_standstill_and_releases_it():
    """Coulomb brake: at omega = 0 the wheel is held while the brake torque exceeds the friction
    torque R Fx, and spins up by the difference once it does not; rolling, the full brake acts."""
    from vehsim.vehicle.laws import wheel_spin_law
    R, inertia, reg = 0.3215, 1.0, 0.2
    friction_torque = 400.0                    # R Fx with Fx = -1244 N (braking force on the road)
    Fx = -friction_torque / R
    held, applied = wheel_spin_law(0.0, 1500.0, 0.0, reg, R, Fx, inertia)
    assert held == 0.0 and applied == pytest.approx(friction_torque)
    spin_up, _ = wheel_spin_law(0.0, 300.0, 0.0, reg, R, Fx, inertia)
    assert spin_up == pytest.approx((friction_torque - 300.0) / inertia)
    # omega = 0 attracts a held wheel from either side
    assert wheel_spin_law(0.0, 1500.0, 0.01, reg, R, Fx, inertia)[0] < 0
    assert wheel_spin_law(0.0, 1500.0, -0.01, reg, R, Fx, inertia)[0] > 0
    rolling, applied = wheel_spin_law(0.0, 1500.0, 40.0, reg, R, Fx, inertia)
    assert applied == pytest.approx(1500.0) and rolling == pytest.approx((friction_torque - 1500.0) / inertia)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_a_locked_wheel_is_replayed_at_standstill_on_both_engines(engine):
    """1500 / 1000 N m of brake from 0.3 s on snow (friction torque ~ 0.3 x 4 kN x 0.32 m = 400 N m):
    every wheel locks and stays at 0 rad/s while the car slides on."""
    if engine == "numba":
        pytest.importorskip("numba")
    from vehsim.vehicle import simulate
    t = np.arange(0.0, 1.5001, 0.01)
    ramp = np.clip((t - 0.3) / 0.15, 0.0, 1.0)
    torque = np.array([-1500 * ramp, -1500 * ramp, -1000 * ramp, -1000 * ramp])
    m = ReplayInputs.from_series(t, np.zeros_like(t), torque, initial_speed_mps=12.0)
    r = simulate(m, tire=make_tire("double"), contributions=False, engine=engine)
    late = r.t > 1.0
    assert r.attrs["engine"] == engine
    assert np.max(np.abs(np.column_stack([r.states[f"omega_{w}"][late] for w in ("FL", "FR", "RL", "RR")]))) < 1e-6
    assert np.min(r.signals["speed"][late]) > 5.0      # still sliding, not stopped


def test_block_statistic_sees_a_gain_that_grows_along_the_run():
    """A replay error that grows along a run (a missing resistance: the speed error grows with time):
    the candidate halves the error in every one of 8 blocks. The raw squared gain's t is held near 1
    by the last block, which carries most of it (1.1-1.25 over seeds 0-5); the per-block log MSE
    ratio's is not (23-41); it is ~0 when the two models are the same up to noise."""
    from vehsim.analysis.verdict import log_ratio_t, paired_gain_t
    rng = np.random.default_rng(1)
    blocks = np.repeat(np.arange(8), 200)
    size = np.exp(blocks)                                  # error x e per block: 1 ... 1100
    base = size * rng.standard_normal(blocks.size)
    better = 0.5 * size * rng.standard_normal(blocks.size)
    assert paired_gain_t(base, better, blocks) < 1.5
    assert log_ratio_t(base, better, blocks) > 10          # log 4 per block, scatter ~0.15
    same = size * rng.standard_normal(blocks.size)
    assert abs(log_ratio_t(base, same, blocks)) < 3


def test_time_block_folds_put_every_run_in_every_fold(shipped):
    from vehsim.analysis.candidates import model_builder
    from vehsim.analysis.vehicle_diagnosis import time_block_folds
    from vehsim.analysis.vehicle_fit import VehicleFitProblem
    problem = VehicleFitProblem(shipped, model_builder("double"))
    fold = time_block_folds(problem, 5)
    assert fold.shape == (problem.n,)
    for i in range(len(shipped)):
        assert set(fold[problem.run_of == i]) == set(range(5))


def _short(test, seconds, seed=None):
    """The first ``seconds`` of a run; with ``seed`` every value times (1 + 1e-9 e), e standard normal."""
    import dataclasses
    from vehsim.measurements.vehicle import VehicleMeasurements
    n = int(np.sum(test.time <= seconds))
    rng = np.random.default_rng(seed)
    scale = (lambda v: v * (1 + 1e-9 * rng.standard_normal(v.shape))) if seed is not None else (lambda v: v)
    cols = {k: (np.asarray(v)[:n] if k == "time_s" else scale(np.asarray(v, float)[:n]))
            for k, v in test.data.columns.items()}
    torque = None if test.torque is None else scale(test.torque[:, :n])
    return dataclasses.replace(test, data=VehicleMeasurements(cols, test.data.source), torque=torque)


@pytest.fixture(scope="module")
def small_set_verdicts(shipped):
    """One small set (the two braking runs, 1.6 s; the base's parameters held at Table 5.1/5.2, so
    only each candidate's own is fitted) diagnosed on both engines and with perturbed inputs
    (benchmarks/vehicle_verdicts.py does the shipped and heterogeneous sets). The leave-one-run-out
    transfer check, reported and not deciding, runs on the first only."""
    pytest.importorskip("numba")
    from vehsim.analysis.candidates import Condition, model_builder
    brakes = [t for t in shipped if t.kind == "braking"]
    held = {k: v for k, (v, _) in model_builder("double")(Condition(*brakes[0].condition)).fit_parameters().items()}
    out = {}
    for engine, seed in (("numba", None), ("numba", 3), ("numpy", None)):   # numpy: ~30x slower, once
        runs = [_short(t, 1.6, None if seed is None else seed + i) for i, t in enumerate(brakes)]
        out[engine, seed] = diagnose_vehicle(runs, "double", CANDIDATES, base_params=held, fit_base=False, starts=1,
                                             engine=engine, transfer=not out).to_dict()
    return out


def test_small_set_verdict_is_the_same_on_both_engines_and_perturbed_inputs(small_set_verdicts):
    reports = list(small_set_verdicts.values())
    for r in reports:
        assert r["missing_effect"] == "snow_braking" and r["ambiguous_with"] == []
        assert r["convergence"]["fits_converged"]
        # decided with margin, not at a threshold: no decision inside its band, the held-out gain's
        # block z (verdict.block_gain_z of the per-block log MSE ratios: log-ratio t 7.8 on 6 blocks,
        # z 3.26) far beyond the band's top (1.645 x 1.2), the CV error clear of the explain band
        # (1.06 x the floor; borderline from 1.42)
        assert r["borderline"] == []
        block_t = next(d for d in r["decisions"] if d["effect"] == "snow_braking" and d["name"] == "block_t")
        assert block_t["outcome"] == "yes" and block_t["statistic"] > 1.5 * block_t["threshold"]
        # plausibility is judged with the SEs corrected for the residuals' correlation (never below the fit's)
        for c in r["candidates"]:
            assert c["plausibility_stderr"].keys() == c["stderr"].keys()
            assert all(c["plausibility_stderr"][k] >= (1 - 1e-12) * c["stderr"][k] for k in c["stderr"])
        best = r["candidates"][0]
        assert best["effect"] == "snow_braking" and best["cv_over_floor"] < 1.2
    first = reports[0]
    # the transfer to an unseen run is reported beside the verdict (it does not decide)
    assert first["base_transfer_cv_rmse"] > first["candidates"][0]["transfer_cv_rmse"] > 0
    for r in reports[1:]:
        assert [(c["effect"], c["significant"], c["explains"]) for c in r["candidates"]] == \
            [(c["effect"], c["significant"], c["explains"]) for c in first["candidates"]]
        # the numbers behind the verdict agree far inside any margin (they differ by rounding only)
        assert r["base_cv_rmse"] == pytest.approx(first["base_cv_rmse"], rel=1e-6)
        for a, b in zip(r["candidates"], first["candidates"]):
            assert a["cv_rmse"] == pytest.approx(b["cv_rmse"], rel=1e-6)
