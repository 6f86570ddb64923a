"""The compiled (numba) tire kernel and right-hand side equal the numpy model (issue 5)."""

import dataclasses

import numpy as np
import pytest

from vehsim.vehicle.integrate import DEFAULT_METHOD
from numpy.testing import assert_allclose

pytest.importorskip("numba")

from vehsim.maneuvers import make_maneuver  # noqa: E402
from vehsim.tires import BrushEffect, FunctionEffect, make_tire  # noqa: E402
from vehsim.tires import compiled as ctire  # noqa: E402
from vehsim.tires.rolling_resistance import RollingResistance  # noqa: E402
from vehsim.vehicle import VehicleParams, simulate, thesis_braking_road  # noqa: E402
from vehsim.vehicle import compiled as cveh  # noqa: E402
from vehsim.vehicle.road import SnowPatchRoad, Snow, SplitMuRoad, resolve_road  # noqa: E402
from vehsim.vehicle.two_track import TwoTrackSystem  # noqa: E402

LAYERS = [("D7", 0.025), ("D0", 0.04), ("D14", 0.01), ("D3", 0.0)]

# Issue 10: Digging's phase-2 force now scales with the load (tires/effects.py, Digging.forces);
# the kernel (tires/compiled.py, being restructured on another branch) still has the
# load-independent law. Strict: this fails as soon as the kernel is ported - then remove it.


def wheel_inputs(n=4000, seed=0):
    """Random wheel states over the whole valid domain, with the edges (locked, free rolling,
    no load, standstill, bottomed-out loads) included."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(-1.0, 1.0, n)
    alpha = rng.uniform(-1.5, 1.5, n)
    Fz = rng.uniform(0.0, 9000.0, n)
    vx = rng.uniform(0.0, 40.0, n)
    s[:50], s[50:100], alpha[75:150], Fz[:20], vx[:30] = -1.0, 0.0, 0.0, 0.0, 0.0
    Fz[200:300] = rng.uniform(1e4, 1e5, 100)            # beyond the penetration tables
    s[300:400] = rng.uniform(-1e-6, 1e-6, 100)          # across the slip-ratio branch switch
    return s, alpha, Fz, vx


def test_unknown_effects_are_not_compiled():
    drag = FunctionEffect(lambda kin: (-20.0 * np.ones(kin.shape), np.zeros(kin.shape)), "drag")
    assert ctire.unsupported_effects(make_tire("double").with_effect(drag))
    assert ctire.unsupported_effects(make_tire("multi")) == []
    assert ctire.unsupported_effects(make_tire("magic_formula")) == []

    @dataclasses.dataclass(frozen=True)
    class StickyBrush(BrushEffect):          # a subclass may change forces: not the kernel's formula
        def forces(self, kin):
            fx, fy = super().forces(kin)
            return 2 * fx, 2 * fy
    sticky = make_tire("single")
    sticky = type(sticky)((StickyBrush("rubber_snow", sticky.effects[0].params),), "sticky")
    (reason,) = ctire.unsupported_effects(sticky)
    assert reason.startswith("rubber_snow (StickyBrush): StickyBrush overrides forces()")


def viscous_shear():
    from importlib.resources import files

    from vehsim.analysis.candidates import Condition, load_user_effect
    return load_user_effect(f"{files('vehsim') / 'data' / 'examples' / 'my_effect.py'}:ViscousShear").effect(Condition())


# -- right-hand side ---------------------------------------------------------------------------------
RHS_CASES = {
    "sine-steer multi": (make_maneuver("sine-steer", cycles=2.0), VehicleParams(), None, "multi"),
    "step-steer, load transfer, relaxation, drag": (
        make_maneuver("step-steer"),
        VehicleParams(load_transfer=True, relaxation_length_m=0.3, drag_area_m2=0.7,
                      rolling_resistance_coefficient=0.012), None, "double"),
    "open-loop brake, thesis road": (make_maneuver("brake", mode="open_loop", brake_start_s=0.2),
                                     VehicleParams(), thesis_braking_road("D3", 0.03), "multi"),
    "sine with dwell, double": (make_maneuver("sine-with-dwell"), VehicleParams(), None, "double"),
    "swept sine with speed hold, asphalt": (make_maneuver("swept-sine"), VehicleParams(), None, "asphalt"),
    "sine-steer over a deep snow patch": (make_maneuver("sine-steer"), VehicleParams(),
                                          SnowPatchRoad(Snow("D0", 0.04), x_start_m=5.0, x_end_m=25.0,
                                                        transition_m=3.0), "multi"),
    "open-loop brake on split mu (asphalt left, D7 right)": (
        make_maneuver("brake", mode="open_loop"), VehicleParams(),
        SplitMuRoad(make_tire("asphalt"), Snow("D7", 0.025), y_split_m=0.2, transition_m=0.5), "multi"),
    "slip-controlled brake, relaxation, load transfer": (
        make_maneuver("brake", brake_start_s=0.1), VehicleParams(relaxation_length_m=0.25, load_transfer=True),
        None, "multi"),
    "sine-steer, fitted multi on D0": (make_maneuver("sine-steer"), VehicleParams(), None,
                                       make_tire("multi", snow="D0", depth_m=0.04).with_parameters(
                                           {"rubber_snow.mu_kinetic": 0.21, "snow_braking.scale": 3.0,
                                            "bulldozing.scale": 7.0, "digging.excavation_length_m": 0.0})),
    "sine-steer, user effect + rolling resistance": (
        make_maneuver("sine-steer"), VehicleParams(), None,
        make_tire("multi").with_effect(viscous_shear()).with_effect(RollingResistance(0.015))),
    "sine-steer, magic formula (mirrored on the right), relaxation": (
        make_maneuver("sine-steer"), VehicleParams(relaxation_length_m=0.3), None, "magic_formula"),
    "double lane change (driver state), load transfer, scaled magic formula": (
        make_maneuver("double-lane-change", hold_speed=True), VehicleParams(load_transfer=True), None,
        make_tire("magic_formula").with_parameters({"magic_formula.LMUY": 0.4, "magic_formula.LKX": 1.5})),
    "sine-steer, asphalt front, european double rear": (
        make_maneuver("sine-steer"), VehicleParams(), None,
        {"FL": make_tire("asphalt"), "FR": make_tire("asphalt"), "RL": make_tire("double", tire_set="european"),
         "RR": make_tire("double", tire_set="european")}),
}


def build(maneuver, vehicle, road, tire):
    resolved = resolve_road(road, make_tire(tire) if isinstance(tire, str) else tire)
    return TwoTrackSystem(vehicle, resolved, maneuver.prepare(vehicle, resolved))


def random_states(system, n, seed):
    rng = np.random.default_rng(seed)
    size = system.layout.size
    Y = np.zeros((n, size))
    Y[:, 0] = rng.uniform(0.05, 30.0, n)
    Y[:, 1] = rng.uniform(-2.0, 2.0, n)
    Y[:, 2] = rng.uniform(-1.0, 1.0, n)
    Y[:, 3:6] = rng.uniform(-50.0, 50.0, (n, 3))
    Y[:, 6:10] = Y[:, :1] / system.vehicle.wheel_radius_m * rng.uniform(0.0, 1.6, (n, 4))
    Y[:, 10:] = rng.uniform(-0.4, 0.4, (n, size - 10))
    if system.layout.load_transfer:
        Y[:, -2:] = rng.uniform(-6.0, 6.0, (n, 2))
    return Y, rng.uniform(0.0, 3.0, n)


@pytest.mark.parametrize("case", list(RHS_CASES))
def test_compiled_rhs_equals_numpy_evaluate(case):
    system = build(*RHS_CASES[case])
    rhs = cveh.compile_system(system)
    assert isinstance(rhs, cveh.CompiledRhs), rhs
    Y, T = random_states(system, 300, seed=4)
    for y, t in zip(Y, T):
        expected = system.evaluate(t, y)
        assert_allclose(rhs(t, y), expected, rtol=1e-10, atol=1e-10 * np.max(np.abs(expected)))
    # batched call (what BDF/Radau use without a Jacobian) = column by column
    assert_allclose(rhs(T[0], Y[:5].T), system.evaluate(T[0], Y[:5].T), rtol=1e-10, atol=1e-9)


def test_compiled_jacobian_is_the_derivative():
    system = build(*RHS_CASES["step-steer, load transfer, relaxation, drag"])
    rhs = cveh.compile_system(system)
    y = system.initial_state(20.0)
    y[1], y[2], y[10:] = 0.3, 0.1, 0.02
    J = rhs.jac(1.0, y)
    for j in range(len(y)):                    # central differences of the numpy model
        h = 1e-6 * max(abs(y[j]), 1e-2)
        e = np.zeros_like(y)
        e[j] = h
        column = (system.evaluate(1.0, y + e) - system.evaluate(1.0, y - e)) / (2 * h)
        assert_allclose(J[:, j], column, rtol=1e-4, atol=1e-5 * np.max(np.abs(J)), err_msg=f"column {j}")


def test_non_finite_derivative_is_recorded():
    system = build(*RHS_CASES["sine-steer multi"])
    rhs = cveh.compile_system(system)
    y = system.initial_state(10.0)
    y[1] = np.inf
    assert np.all(np.isnan(rhs(0.0, y)))
    assert rhs.problem[2] == "non-finite derivative"


# -- whole manoeuvres ---------------------------------------------------------------------------------
def series_close(a, b, name, rtol):
    """States of two runs on the same output times agree to ``rtol`` of each state's range."""
    assert np.array_equal(a.t, b.t)
    x, y = a.states[name], b.states[name]
    assert np.max(np.abs(x - y)) <= rtol * np.max(np.abs(y)), name


def test_same_steps_same_trajectory():
    """With an explicit method both engines take the same steps: equal to rounding."""
    m = make_maneuver("sine-steer", duration_s=2.0, start_s=0.2)
    a = simulate(m, tire="multi", method="RK45", engine="numba", contributions=False)
    b = simulate(m, tire="multi", method="RK45", engine="numpy", contributions=False)
    assert (a.attrs["engine"], b.attrs["engine"]) == ("numba", "numpy")
    assert a.nfev == b.nfev
    for name in ("vx", "vy", "yaw_rate", "Y", "omega_FL", "omega_RR"):
        series_close(a, b, name, 1e-9)


ENGINE_CASES = [make_maneuver("sine-steer", duration_s=4.0),
                make_maneuver("step-steer", duration_s=3.0, steer_deg=2.0),
                make_maneuver("brake", mode="open_loop"),
                make_maneuver("brake", initial_speed_mps=10.0),
                make_maneuver("swept-sine"),
                make_maneuver("sine-with-dwell"),
                make_maneuver("steady-state-circle", duration_s=8.0)]


@dataclasses.dataclass(frozen=True)
class _OwnSteer(type(make_maneuver("sine-steer"))):
    """A sine steer whose steer() is overridden without a kernel next to it: no compiled input law."""

    def steer(self, t, state):
        return 0.01 * np.sin(t)


def test_every_shipped_manoeuvre_is_compared_on_both_engines():
    """Every manoeuvre compiles, events included, and is compared below (the double lane change in
    its own test), so each runs on the compiled loop (issue 19)."""
    from vehsim.maneuvers import MANEUVERS
    compared = {m.name for m in ENGINE_CASES} | {"double-lane-change"}
    assert compared == set(MANEUVERS)
    for name in MANEUVERS:
        compiled = cveh.compile_system(build(make_maneuver(name), VehicleParams(), None, "multi"))
        assert not isinstance(compiled, str), compiled
        assert compiled.events_supported, name


@pytest.mark.parametrize("maneuver", ENGINE_CASES, ids=lambda m: m.name)
def test_default_engines_agree_within_solver_tolerance(maneuver):
    """The engine picks the right-hand side only: the same method and tolerances, and the results
    agree within 10 rtol of each signal's range (the bound tests/test_vehicle_batch.py uses; the two
    right-hand sides differ by rounding, which the adaptive steps amplify). Times read off the output
    samples (response times) may move by one sample."""
    fast = simulate(maneuver, tire="multi", engine="numba")
    ref = simulate(maneuver, tire="multi", engine="numpy")
    assert fast.success and ref.success
    assert fast.attrs["engine"] == "numba" and ref.attrs["engine"] == "numpy"
    assert fast.attrs["method"] == ref.attrs["method"] == DEFAULT_METHOD     # the engines' own loop (issue 19)
    rtol = maneuver.default_rtol
    assert set(fast.metrics) == set(ref.metrics)
    for name, value in ref.metrics.items():
        sample = 1.01 * maneuver.output_step_s if name.startswith("yaw_rate_") and "time" in name else 1e-9
        assert_allclose(fast.metrics[name], value, rtol=10 * rtol, atol=sample, err_msg=name)
    n = min(len(fast.t), len(ref.t))              # braking: the stop sample is appended at the event
    for name in ("vx", "yaw_rate", "vy"):
        scale = max(np.max(np.abs(ref.states[name])), 1e-3)
        assert np.max(np.abs(fast.states[name][:n] - ref.states[name][:n])) <= 10 * rtol * scale, name
    for effect in ref.contributions:             # post-processing is shared: same signals
        assert_allclose(fast.contributions[effect][0][:n], ref.contributions[effect][0][:n],
                        rtol=0.1, atol=10 * rtol * 4000)


def test_auto_falls_back_for_effects_roads_and_manoeuvres_without_kernels():
    drag = FunctionEffect(lambda kin: (-20.0 * np.ones(kin.shape), np.zeros(kin.shape)), "drag")
    short = make_maneuver("sine-steer", duration_s=0.5)
    assert simulate(short, tire=make_tire("single").with_effect(drag)).attrs["engine"] == "numpy"
    assert simulate(short, tire="single").attrs["engine"] == "numba"
    own = _OwnSteer(duration_s=0.5)
    assert simulate(own, tire="single", contributions=False).attrs["engine"] == "numpy"


def test_numba_engine_on_an_uncompilable_case_says_why():
    drag = FunctionEffect(lambda kin: (-20.0 * np.ones(kin.shape), np.zeros(kin.shape)), "drag")
    with pytest.raises(ValueError, match=r"drag \(FunctionEffect\)"):
        simulate(make_maneuver("sine-steer", duration_s=0.5), tire=make_tire("single").with_effect(drag),
                 engine="numba")
    with pytest.raises(ValueError, match="_OwnSteer .* defines steer"):
        simulate(_OwnSteer(duration_s=0.5), tire="single", engine="numba")
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate(make_maneuver("sine-steer", duration_s=0.5), engine="fortran")


def test_without_numba_auto_uses_numpy(monkeypatch):
    monkeypatch.setattr(ctire, "numba_available", lambda: False)
    short = make_maneuver("sine-steer", duration_s=0.5)
    assert simulate(short, tire="single", contributions=False).attrs["engine"] == "numpy"
    with pytest.raises(ImportError, match="numba"):
        simulate(short, tire="single", engine="numba")


def test_one_compiled_loop_serves_every_model_structure():
    """The integration loops are compiled once for all model structures (issue 19): the model's
    functions are first-class arguments, so two structures run one dispatcher with one signature."""
    from vehsim.vehicle.ode_compiled import compiled_loop
    a = cveh.compile_system(build(make_maneuver("sine-steer"), VehicleParams(), None, "single"))
    b = cveh.compile_system(build(make_maneuver("brake"), VehicleParams(), None, "multi"))
    assert a.source != b.source
    for rhs, maneuver in ((a, make_maneuver("sine-steer", duration_s=0.3)), (b, make_maneuver("brake"))):
        assert simulate(maneuver, tire="single" if rhs is a else "multi", engine="numba",
                        contributions=False).success
    loop = compiled_loop("bdf_solve")
    assert len(loop.signatures) == 1 and len(loop.overloads) == 1


def test_user_effect_with_a_kernel_runs_compiled_and_agrees():
    m = make_maneuver("sine-steer", duration_s=3.0)
    tire = make_tire("multi").with_effect(viscous_shear())
    fast = simulate(m, tire=tire, engine="numba", contributions=False)
    ref = simulate(m, tire=tire, engine="numpy", contributions=False)
    assert fast.attrs["engine"] == "numba"
    scale = np.max(np.abs(ref.states["yaw_rate"]))
    assert np.max(np.abs(fast.states["yaw_rate"] - ref.states["yaw_rate"])) <= 10 * m.default_rtol * scale
    # and the effect acts: without it the yaw response differs by far more than the tolerance
    base = simulate(m, tire="multi", engine="numba", contributions=False)
    assert np.max(np.abs(base.states["yaw_rate"] - fast.states["yaw_rate"])) > 3 * 10 * m.default_rtol * scale


def test_odeint_method_refuses_events():
    with pytest.raises(ValueError, match="method='odeint' cannot locate"):
        simulate(make_maneuver("brake", mode="open_loop"), tire="single", method="odeint")


KERNEL_FILE = """
from dataclasses import dataclass
import numpy as np
from vehsim.tires import KernelEffect

@dataclass(frozen=True)
class Drag(KernelEffect):
    k: float = 1.0
    name: str = "drag"

    def kernel(kin, p):
        Fx = -{coefficient} * p.k * kin.Fz * np.tanh(kin.vx)
        return Fx, 0.0 * Fx
"""


def test_editing_a_kernel_file_recompiles(tmp_path, monkeypatch):
    """The compiled right-hand side is keyed on the text of every kernel's file: an edit is seen."""
    from vehsim.analysis.candidates import Condition, load_user_effect

    monkeypatch.setenv("VEHSIM_CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / "drag_effect.py"
    results = []
    for coefficient in (0.01, 0.05):
        path.write_text(KERNEL_FILE.format(coefficient=coefficient))
        effect = load_user_effect(f"{path}:Drag").effect(Condition())
        system = build(make_maneuver("sine-steer"), VehicleParams(), None, make_tire("single").with_effect(effect))
        y = system.initial_state(10.0)
        compiled = cveh.compile_system(system)
        assert_allclose(compiled(0.0, y), system.evaluate(0.0, y), rtol=1e-12, atol=1e-12)
        results.append(compiled(0.0, y)[0])
    assert results[1] < results[0] - 1e-3              # five times the drag decelerates more
    assert len(list((tmp_path / "cache" / "kernels").glob("vehsim_rhs_*.py"))) == 2


def test_patch_and_split_mu_roads_run_compiled_and_agree():
    """The road's blend law is a kernel too: a snow patch under a sine steer runs on numba and
    agrees with numpy; the patch changes the response (it is really crossed)."""
    m = make_maneuver("sine-steer", duration_s=4.0)
    patch = SnowPatchRoad(Snow("D0", 0.04), x_start_m=10.0, x_end_m=30.0)
    fast = simulate(m, tire="multi", road=patch, engine="numba", contributions=False)
    ref = simulate(m, tire="multi", road=patch, engine="numpy", contributions=False)
    plain = simulate(m, tire="multi", engine="numba", contributions=False)
    assert fast.attrs["engine"] == "numba" and ref.attrs["engine"] == "numpy"
    scale = np.max(np.abs(ref.states["yaw_rate"]))
    deviation = np.max(np.abs(fast.states["yaw_rate"] - ref.states["yaw_rate"]))
    assert deviation <= 10 * m.default_rtol * scale
    assert np.max(np.abs(plain.states["yaw_rate"] - fast.states["yaw_rate"])) > 10 * deviation


# -- Magic Formula and the double-lane-change driver (issue 9, item 2) ---------------------------------
def magic_formula_variants():
    """The shipped .tir (MF 6.1, LEFT) and its mirror image; an MF 5.2 tire with snow scaling and every
    optional shift, curvature asymmetry and load term switched on (all branches of the law), and its
    mirror image."""
    from vehsim.tires.magic_formula import MagicFormula

    shipped = MagicFormula.from_tir()
    every_term = dataclasses.replace(
        shipped, FITTYP=6, LMUX=0.6, LMUY=0.3, LKX=1.4, LKY=0.8, PKX3=0.2, PEX3=0.1, PEX4=0.15, PHX1=0.002,
        PHX2=0.001, PVX1=0.01, PVX2=0.005, PEY3=0.1, PKY4=1.8, PHY1=0.004, PHY2=0.002, PVY1=0.03, PVY2=0.01,
        RHX1=0.01, RHY1=0.01, RHY2=0.005, RVY1=0.02, RVY2=0.01, RVY4=5.0, RVY5=1.9, RVY6=10.0)
    return {"shipped .tir": shipped, "shipped, mirrored": shipped.mirrored(), "MF 5.2, every term": every_term,
            "MF 5.2, every term, mirrored": every_term.mirrored()}


def test_compiled_magic_formula_equals_numpy_to_1e_10_N():
    """The Magic Formula is one law: its kernel compiled and called per wheel state gives the forces
    of the numpy effect over a slip ratio / slip angle / load grid (locked, free rolling, no load and
    three times the nominal load included), for MF 6.1 and 5.2 and both tire sides."""
    import numba

    from vehsim import kernels
    from vehsim.tires.kinematics import kinematics_unchecked, point_kinematics
    from vehsim.tires.magic_formula import magic_formula_kernel

    kernels.law(magic_formula_kernel)
    kernels.register_with_numba()

    @numba.njit
    def compiled_forces(s, alpha, Fz, vx, p):
        out = np.empty((2, s.size))
        for j in range(s.size):
            out[0, j], out[1, j] = magic_formula_kernel(point_kinematics(s[j], alpha[j], Fz[j], vx[j]), p)
        return out

    grid = np.meshgrid(np.linspace(-1.0, 1.0, 41), np.deg2rad(np.linspace(-60.0, 60.0, 25)),
                       np.array([0.0, 1500.0, 4000.0, 7000.0, 12000.0]), np.array([0.5, 14.0]), indexing="ij")
    s, alpha, Fz, vx = (np.ascontiguousarray(g.ravel()) for g in grid)
    kin = kinematics_unchecked(s, alpha, Fz, vx)
    for label, mf in magic_formula_variants().items():
        expected = np.array(mf.forces(kin))
        assert np.max(np.abs(expected)) > 1000.0, label            # a real force, not zeros
        got = compiled_forces(s, alpha, Fz, vx, ctire.as_record(mf.record()))
        assert np.max(np.abs(got - expected)) <= 1e-10, label
    # the mirrored record is another tire (the shipped file has no odd-in-alpha terms: its mirror is itself)
    forces = {label: np.array(mf.forces(kin)) for label, mf in magic_formula_variants().items()}
    assert np.max(np.abs(forces["MF 5.2, every term"] - forces["MF 5.2, every term, mirrored"])) > 10.0


def test_magic_formula_sine_steer_engines_agree():
    """A Magic Formula car (mirrored tires on the right) runs compiled and agrees with numpy within
    the solver tolerance."""
    m = make_maneuver("sine-steer", duration_s=4.0)
    fast = simulate(m, tire="magic_formula", engine="numba", contributions=False)
    ref = simulate(m, tire="magic_formula", engine="numpy", contributions=False)
    assert fast.attrs["engine"] == "numba" and ref.attrs["engine"] == "numpy"
    assert fast.attrs["method"] == ref.attrs["method"]
    rtol = m.default_rtol
    for name in ("vx", "vy", "yaw_rate"):
        scale = np.max(np.abs(ref.states[name]))
        assert np.max(np.abs(fast.states[name] - ref.states[name])) <= 10 * rtol * scale, name
    for name, value in ref.metrics.items():
        assert_allclose(fast.metrics[name], value, rtol=10 * rtol, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("tire, speed_kmh", [("asphalt", 60.0), ("multi", 50.0)])
def test_double_lane_change_runs_compiled_and_engines_agree(tire, speed_kmh):
    """The path-following driver is a steer-controller kernel: the ISO 3888-2 run compiles. Both
    engines give the same verdict (course completed, passed, first cone line touched: section, side
    and place) and the same steering within the tolerance. On snow at 50 km/h the car leaves the lane
    in section 3, on asphalt at 60 km/h it passes (tests/test_double_lane_change.py)."""
    m = make_maneuver("double-lane-change", speed_kmh=speed_kmh)
    fast = simulate(m, tire=tire, engine="numba", contributions=False)
    ref = simulate(m, tire=tire, engine="numpy", contributions=False)
    assert fast.attrs["engine"] == "numba" and ref.attrs["engine"] == "numpy"
    assert fast.success and ref.success
    a, b = fast.metrics, ref.metrics
    for name in ("course_completed", "passed", "first_cone_section", "first_cone_side"):
        assert_allclose(a[name], b[name], err_msg=name)            # identical (NaN on a clean run)
    rtol = m.default_rtol
    assert_allclose(a["first_cone_x_m"], b["first_cone_x_m"], atol=0.05)
    for name in ("max_steer_rad", "max_steer_rate_radps", "peak_lateral_accel_mps2", "distance_reached_m"):
        assert_allclose(a[name], b[name], rtol=10 * rtol, err_msg=name)
    if tire == "asphalt":
        assert a["passed"] == 1.0 and np.isnan(a["first_cone_x_m"])
    else:
        assert a["passed"] == 0.0 and a["first_cone_section"] == 3.0


def test_a_driver_that_overrides_its_derivatives_stays_numpy():
    """A subclass that changes the driver's law but inherits the kernel would compute something else
    compiled: it runs on numpy and engine='numba' says why."""
    from vehsim.maneuvers.double_lane_change import DoubleLaneChange

    @dataclasses.dataclass(frozen=True)
    class LazyDriver(DoubleLaneChange):
        def controller_derivatives(self, t, state, wheels):
            return 0.5 * super().controller_derivatives(t, state, wheels)

    m = LazyDriver(duration_s=0.5)
    assert simulate(m, tire="asphalt", contributions=False).attrs["engine"] == "numpy"
    with pytest.raises(ValueError, match="LazyDriver"):
        simulate(m, tire="asphalt", engine="numba")
