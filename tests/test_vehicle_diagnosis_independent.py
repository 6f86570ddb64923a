"""Issue 14: ``diagnose_vehicle`` on runs from a car vehsim did not make.

The runs come from ``benchmarks/calibration/vehicle.py``: its own two-track, its own brush (closed
form along the patch), a brake that locks a wheel as a hybrid state, its own integration
(``solve_ivp`` with events) and its own CSV writer; it imports nothing from vehsim. A set in which
every run is a different manoeuvre (sine steer, step steer, braking on 10 mm of snow, a
locked-wheel stop, a drive-off) and whose truth has snow braking the base lacks is diagnosed
right, as read and with every input value multiplied by (1 + 1e-9 e), on the numba engine (the
numpy engine is ~30x slower: ``benchmarks/vehicle_calibration.py`` and the docs hold its figures).
The run length is the shortest at which the verdict holds with margin (docs/vehicle-diagnosis.md,
"Independent car").
"""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

from calibration import physics as P  # noqa: E402
from calibration import vehicle as V  # noqa: E402
from vehicle_inputs import perturbed  # noqa: E402

#: Run length [s] of the diagnosed set (see the module docstring).
DURATION_S = 1.5
#: Snow braking at 2x the thesis's force (vehsim's ``scale``; plausible 0.2-5).
STRENGTH = 2.0


def test_vehicle_generator_does_not_use_vehsim():
    tree = ast.parse((BENCH / "calibration" / "vehicle.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            assert not any(n.split(".")[0] == "vehsim" for n in names)
    code = (f"import sys; sys.path.insert(0, {str(BENCH)!r}); from calibration import vehicle as V; "
            "V.simulate(V.Run('locked-braking', duration_s=1.0), V.Truth(effect='snow_braking', strength=1.0)); "
            "print(any(m.split('.')[0] == 'vehsim' for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("pressure", ["parabolic", "flat"])
def test_closed_form_brush_is_the_numerical_integral(pressure):
    # the generator's brush (break point in closed form) against the calibration's node-by-node integral
    sx, sy = np.meshgrid(np.linspace(-0.3, 0.6, 19), np.linspace(-0.2, 0.2, 9))
    for brush in (P.rubber_brush(pressure), P.snow_brush(pressure)):
        fast = np.array(V.brush_forces(brush, sx, sy, 4000.0))
        nodes = np.array(brush.forces(sx, sy, 4000.0))
        assert np.max(np.abs(fast - nodes)) < 2e-4 * brush.mu * 4000.0 + 0.2   # the 400-node midpoint error


def test_locked_wheel_stop_holds_the_wheels_and_decelerates_at_the_friction_limit():
    tr = V.simulate(V.Run("locked-braking", duration_s=2.0), V.Truth())
    assert np.all(tr.locked_share > 0.5)                       # every wheel held at 0 for most of the run
    held = tr.t > 1.0
    for w in V.WHEELS:
        assert np.all(tr.signals[f"wheel_speed_{w}_radps"][held] == 0.0)
    # sliding rubber + snow-snow: ax = -(mu_rubber + mu_snow) g, Eq. (4.25) for the two contacts
    mu = P.RUBBER_NORDIC[0] + P.SNOW_NORDIC[0]
    assert np.median(tr.signals["ax_mps2"][held]) == pytest.approx(-mu * 9.81, rel=0.01)


@pytest.fixture(scope="module")
def independent_verdicts(tmp_path_factory):
    """The heterogeneous independent set (truth double + snow braking x 2), diagnosed with base
    double and the default candidates as read and perturbed, on numba. Lean: the base held at
    Table 5.1/5.2 (the truth's values; only each candidate's own parameters fitted), one start,
    ``transfer=False`` (leave-one-run-out never decides): ~8 s per diagnosis once compiled. The
    same set with the base fitted at the defaults (``starts=2``) gives the same verdict as read and
    perturbed (docs/vehicle-diagnosis.md, "Independent car"), at ~2 CPU-minutes per diagnosis."""
    pytest.importorskip("numba")
    import vehicle_calibration as VC

    from vehsim.analysis.vehicle_diagnosis import diagnose_vehicle
    from vehsim.measurements.vehicle_tests import read_vehicle_test
    folder = tmp_path_factory.mktemp("independent_car")
    paths, info = V.make_run_set(folder, VC.runs_for(0, DURATION_S), V.Truth(effect="snow_braking",
                                                                              strength=STRENGTH), seed=11,
                                 with_effect_size=False)
    tests = [read_vehicle_test(p) for p in paths]
    out = {"info": info, "kinds": [t.kind for t in tests]}
    held = VC.held_base("double")
    for label, runs in (("as_read", tests), ("perturbed", [perturbed(t, 40 + i) for i, t in enumerate(tests)])):
        out[label] = diagnose_vehicle(runs, "double", base_params=held, fit_base=False, starts=1, engine="numba",
                                      transfer=False).to_dict()
    return out


def test_heterogeneous_independent_set_is_diagnosed_right(independent_verdicts):
    info = independent_verdicts["info"]
    assert sorted(independent_verdicts["kinds"]) == ["braking", "braking", "driving", "steering", "steering"]
    assert min(info["locked_share"]["locked"]) > 0.3               # the stop's wheels are locked
    for label in ("as_read", "perturbed"):
        r = independent_verdicts[label]
        assert r["missing_effect"] == "snow_braking", r["verdict"]
        assert r["ambiguous_with"] == [] and not r["verdict"].lower().startswith("borderline")
        best = next(c for c in r["candidates"] if c["effect"] == "snow_braking")
        assert best["explains"] and best["cv_rmse"] < 1.5 * r["noise_floor"]
        # the fitted scale is the truth's: vehsim's compaction force and the generator's (both
        # Eq. 5.8-5.17, written twice) agree to ~15 % at 4 kN on D7
        assert best["params"]["snow_braking.scale"] == pytest.approx(STRENGTH, rel=0.25)
        # with margin: the block z (verdict.block_gain_z) far above its band (up to 1.645 x 1.2), the base far from the
        # noise, the look-alike rolling resistance far worse (the 10 mm braking run separates the two)
        assert best["cv_block_t"] > 2 * 1.7 and r["base_cv_rmse"] > 3 * best["cv_rmse"]
        rr = next(c for c in r["candidates"] if c["effect"] == "rolling_resistance")
        assert rr["cv_rmse"] > 2 * best["cv_rmse"] and not rr["explains"]


def test_independent_verdict_survives_input_rounding(independent_verdicts):
    a, b = independent_verdicts["as_read"], independent_verdicts["perturbed"]
    assert [(c["effect"], c["significant"], c["explains"]) for c in a["candidates"]] == \
        [(c["effect"], c["significant"], c["explains"]) for c in b["candidates"]]
    # the deciding numbers move by rounding only (1e-9 inputs); a badly misfitting candidate
    # (digging) may stop elsewhere and is not compared
    assert b["base_cv_rmse"] == pytest.approx(a["base_cv_rmse"], rel=1e-6)
    ca, cb = ({c["effect"]: c for c in x["candidates"]} for x in (a, b))
    for eff in ("snow_braking", "rolling_resistance"):
        assert cb[eff]["cv_rmse"] == pytest.approx(ca[eff]["cv_rmse"], rel=1e-5)
        assert cb[eff]["cv_block_t"] == pytest.approx(ca[eff]["cv_block_t"], rel=1e-5)


# -- locked wheels on the fixed replay grid (base single) -------------------------------------------
#: Length of the locked stop [s]: the wheels lock at ~0.62 s; short, for the numpy engine's replay.
LOCKED_S = 0.85


@pytest.fixture(scope="module")
def locked_single(tmp_path_factory):
    """A locked-wheel stop of the independent car (truth single + snow braking x 2, 1500 / 1000 N m
    per front / rear wheel from 0.5 s on; the wheels reach 0 at ~0.62 s), read as a vehicle test,
    and the car's own trace."""
    from vehsim.measurements.vehicle_tests import read_vehicle_test
    folder = tmp_path_factory.mktemp("locked_single")
    paths, info = V.make_run_set(folder, [V.Run("locked-braking", 50 / 3.6, LOCKED_S, name="locked")],
                                 V.Truth(base="single", effect="snow_braking", strength=STRENGTH), seed=5,
                                 with_effect_size=False)
    trace = V.simulate(V.Run("locked-braking", 50 / 3.6, LOCKED_S), V.Truth(base="single", effect="snow_braking",
                                                                         strength=STRENGTH))
    return read_vehicle_test(paths[0]), trace, info


def test_locked_wheel_is_held_at_zero_on_the_brake_law_grid(locked_single):
    """With base single (+ snow braking) a locked wheel stays at 0 rad/s (|omega| <= 1e-3 omega_reg)
    wherever the independent car holds it, on the grid whose step keeps the Coulomb hold stable,
    ``h <= omega_reg I_w / T_b,max`` (76 steps per 10 ms sample for 1500 N m, 1 kg m^2, 0.2 rad/s);
    on the old locked grid of 8 steps (1.25 ms) a wheel stuck at 1.46 rad/s instead. Numba only:
    the numpy engine runs the same loop in Python (``_ros2_numpy``, same schedule), 11 s for this
    replay; it holds the wheels at 2e-17 rad/s (docs/vehicle-diagnosis.md, "Locked wheels")."""
    pytest.importorskip("numba")
    engine = "numba"
    from vehsim.analysis.candidates import Condition, add_candidates, get_candidates, model_builder
    from vehsim.analysis.replay_grid import brake_law_substeps, grid_substeps, replay_on_grid
    test, trace, info = locked_single
    v = test.vehicle
    assert min(info["locked_share"]["locked"]) > 0.2                   # the car's own wheels lock
    n = brake_law_substeps(test)
    assert test.maneuver.step_s / n <= v.brake_smoothing_radps * v.wheel_inertia_kgm2 / 1500.0
    assert grid_substeps(test) == n
    # the tire the fit below replays: base single with snow braking (its default scale 1)
    tire = add_candidates(model_builder("single"), get_candidates(["snow_braking"], ()))(Condition(*test.condition))
    held = np.all([trace.signals[f"wheel_speed_{w}_radps"] == 0.0 for w in V.WHEELS], axis=0)
    held &= trace.t > 0.7                                              # all four held from here on
    assert held.sum() >= 10
    bound = 1e-3 * v.brake_smoothing_radps
    r = replay_on_grid(test, tire, engine=engine)
    assert r.success and r.attrs["engine"] == engine
    omega = np.array([np.interp(trace.t[held], r.t, r.states[f"omega_{w}"]) for w in V.WHEELS])
    assert np.max(np.abs(omega)) <= bound
    old = replay_on_grid(test, tire, engine=engine, substeps=8)          # the check can fail: the old grid
    creep = np.array([np.interp(trace.t[held], old.t, old.states[f"omega_{w}"]) for w in V.WHEELS])
    assert np.max(np.abs(creep)) > 100 * bound


def test_fit_on_a_locked_run_leaves_its_start(locked_single, monkeypatch):
    """``fit_vehicle(single + snow_braking)`` on the locked stop moves from its start (scale 1) to the
    truth's 2 (within the 25 % the two snow-braking codes differ by) and converges; on the old 8-step
    grid it stalled near its start (scale 1.0001) and is now reported so, not "converged"."""
    pytest.importorskip("numba")
    from vehsim.analysis import replay_grid
    from vehsim.analysis.vehicle_fit import fit_vehicle
    test = locked_single[0]
    kw = dict(candidates=["snow_braking"], parameters=["snow_braking.scale"], identifiability=False, engine="numba")
    fit = fit_vehicle([test], "single", **kw)
    assert fit.success, fit.message
    assert fit.params["snow_braking.scale"] == pytest.approx(STRENGTH, rel=0.25)
    monkeypatch.setattr(replay_grid, "grid_substeps", lambda t: 8)
    stalled = fit_vehicle([test], "single", **kw)
    assert not stalled.success and stalled.message.startswith("stalled near its start"), stalled.message
    assert abs(stalled.params["snow_braking.scale"] - 1.0) < 0.1 and stalled.rmse > 2 * fit.rmse
    # the held-matrix sensitivity copies do not describe the chattering replay: its columns came from replays
    assert stalled.problem.copies_refused == [test.name] and not fit.problem.copies_refused
