"""Load sensitivity of the brushes as built-in candidates (issue 18 item 1).

The rig file of the diagnosis test is made here by a brush written for the test (thesis Eq.
4.22-4.29 with the slips of Eq. 4.7), not by vehsim's kernels: the double model whose rubber-snow
friction falls with load, mu(Fz) = 0.3105 (1 - 0.25 dfz), dfz = (Fz - 4 kN) / 4 kN.
"""

import csv

import numpy as np
import pytest

from vehsim.analysis.candidates import BUILTIN_CANDIDATES, Condition
from vehsim.analysis.diagnosis import diagnose
from vehsim.measurements.io import read_measurements
from vehsim.tires import make_tire
from vehsim.tires.load_sensitivity import LoadSensitiveBrush, load_sensitive
from vehsim.tires.models import rubber_snow, snow_snow

SLIPS = np.linspace(-0.9, 0.9, 37)
ANGLES = np.deg2rad(np.linspace(-14.0, 14.0, 29))


def _load_brush(e, **slopes):
    return make_tire("double").with_effect(load_sensitive(e, **slopes))


# -- physics -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("brush", [rubber_snow(), snow_snow()], ids=["rubber_snow", "snow_snow"])
def test_at_the_nominal_load_it_is_the_brush_exactly(brush):
    tire = _load_brush(brush, mu_load=-0.25, stiffness_load=0.3, mu_load_2=0.05, stiffness_load_2=-0.1)
    s, a = np.meshgrid(SLIPS, ANGLES)
    assert np.array_equal(tire.forces(s, a, 4000.0, 8.33), make_tire("double").forces(s, a, 4000.0, 8.33))


def test_without_slopes_it_is_the_brush_at_every_load():
    tire = _load_brush(rubber_snow())
    for Fz in (500.0, 2500.0, 7000.0):
        assert np.array_equal(tire.forces(SLIPS, 0.05, Fz, 8.33), make_tire("double").forces(SLIPS, 0.05, Fz, 8.33))


def test_friction_falls_with_load_for_a_negative_slope():
    tire = make_tire("single").with_effect(load_sensitive(rubber_snow(), mu_load=-0.2))
    mu = []
    for Fz in (2000.0, 4000.0, 6000.0):
        Fx, _ = tire.forces(-1.0, 0.0, Fz, 8.33)       # locked wheel: |Fx| = mu_k(Fz) Fz
        mu.append(-float(Fx) / Fz)
    dfz = np.array([-0.5, 0.0, 0.5])
    np.testing.assert_allclose(mu, 0.3105 * (1 - 0.2 * dfz), rtol=1e-6)
    assert mu[0] > mu[1] > mu[2]


def test_stiffness_slope_scales_the_initial_slope():
    tire = make_tire("single").with_effect(load_sensitive(rubber_snow(), stiffness_load=0.3))
    s = 1e-6
    for Fz, dfz in ((2000.0, -0.5), (6000.0, 0.5)):
        Fx, _ = tire.forces(s, 0.0, Fz, 8.33)
        # driving, sigma_x = -s: Fx = C_x(Fz) Fz s at vanishing slip (Eq. 4.28, psi -> 0)
        assert float(Fx) / (Fz * s) == pytest.approx(9.2756 * (1 + 0.3 * dfz), rel=1e-4)


def test_a_factor_never_changes_sign():
    e = load_sensitive(rubber_snow(), mu_load=-0.8)
    Fx, _ = make_tire("single").with_effect(e).forces(-1.0, 0.0, 40000.0, 8.33)   # dfz = 9: floor 0.05
    assert float(Fx) == pytest.approx(-0.05 * 0.3105 * 40000.0, rel=1e-9)


def test_compiled_kernel_equals_numpy():
    """The kernel compiled and called per wheel state gives the numpy forces over slip, angle and
    load (no load, nominal, three times nominal)."""
    numba = pytest.importorskip("numba")
    from vehsim import kernels
    from vehsim.tires.kinematics import kinematics_unchecked, point_kinematics
    from vehsim.tires.load_sensitivity import load_sensitive_brush_kernel

    kernels.register_with_numba()

    @numba.njit
    def compiled_forces(s, alpha, Fz, vx, p):
        out = np.empty((2, s.size))
        for j in range(s.size):
            out[0, j], out[1, j] = load_sensitive_brush_kernel(point_kinematics(s[j], alpha[j], Fz[j], vx[j]), p)
        return out

    grid = np.meshgrid(np.linspace(-1.0, 1.0, 21), np.deg2rad(np.linspace(-30.0, 30.0, 13)),
                       np.array([0.0, 1500.0, 4000.0, 12000.0]), np.array([0.5, 14.0]), indexing="ij")
    s, alpha, Fz, vx = (np.ascontiguousarray(g.ravel()) for g in grid)
    kin = kinematics_unchecked(s, alpha, Fz, vx)
    e = load_sensitive(snow_snow(), mu_load=-0.25, stiffness_load=0.2, mu_load_2=0.03)
    expected = np.array(e.forces(kin))
    assert np.max(np.abs(expected)) > 500.0
    from vehsim.kernels import as_record
    assert np.max(np.abs(compiled_forces(s, alpha, Fz, vx, as_record(e.record())) - expected)) <= 1e-10


def test_sine_steer_engines_agree_within_the_solver_tolerance():
    pytest.importorskip("numba")
    import dataclasses
    from vehsim.maneuvers import make_maneuver
    from vehsim.vehicle import VehicleParams, simulate
    tire = make_tire("double").with_effect(load_sensitive(rubber_snow(), mu_load=-0.25, stiffness_load=0.2))
    man = make_maneuver("sine-steer", duration_s=2.0)
    vehicle = dataclasses.replace(VehicleParams(), load_transfer=True)   # loads away from 4 kN
    a = simulate(man, tire=tire, vehicle=vehicle, engine="numpy", contributions=False)
    b = simulate(man, tire=tire, vehicle=vehicle, engine="numba", contributions=False)
    assert b.attrs["engine"] == "numba" and a.attrs["engine"] == "numpy"
    for name in ("vx", "vy", "yaw_rate"):
        scale = np.max(np.abs(a.states[name]))
        assert np.max(np.abs(b.states[name] - a.states[name])) <= 10 * man.default_rtol * scale, name


def test_registered_as_candidates_that_replace_the_brush():
    for name, replaced in (("rubber_snow_load", "rubber_snow"), ("snow_snow_load", "snow_snow")):
        c = BUILTIN_CANDIDATES[name]
        e = c.effect(Condition("european", "D7", 0.025))
        assert isinstance(e, LoadSensitiveBrush) and c.replaces == replaced == e.replaces
        assert e.plausible_bounds["mu_load"] == (-0.3, 0.05)
    assert BUILTIN_CANDIDATES["rubber_snow_load"].effect(Condition("european")).params.stiffness_x_per_load == 12.6121


# -- diagnosis on a file made here ----------------------------------------------------------------------
def _test_brush(sx, sy, Fz, mu, Cx, Cy):
    """Parabolic-pressure brush (Eq. 4.22-4.29), written for the test: psi the sliding fraction."""
    psi = np.minimum(np.sqrt((Cx * sx) ** 2 + (Cy * sy) ** 2) / (3 * mu), 1.0)
    norm = np.sqrt(sx ** 2 + sy ** 2)
    norm = np.where(norm > 0, norm, 1.0)
    slide = mu * Fz * psi ** 2 * (3 - 2 * psi)
    stick = Fz * (1 - psi) ** 2
    return -sx / norm * slide - Cx * sx * stick, -sy / norm * slide - Cy * sy * stick


def _truth(s, alpha, Fz, mu_slope):
    braking = s < 0
    ratio = np.where(braking, 1 / (1 + s), 1 - s)                     # Eq. 4.7
    sx, sy = np.where(braking, -s * ratio, -s), np.tan(alpha) * ratio
    mu = 0.3105 * (1 + mu_slope * (Fz - 4000.0) / 4000.0)
    r = (1 - 0.0085 / 0.16) ** 2                                       # snow contact (a_s / a)^2, Eq. 5.7
    F1 = _test_brush(sx, sy, Fz, mu, 9.2756, 8.2018)
    F2 = _test_brush(sx, sy, Fz, 0.2103, 1.4637 * r, 0.9697 * r)
    return F1[0] + F2[0], F1[1] + F2[1]


def _write_rig_file(path, mu_slope, seed, noise_N=30.0):
    rng = np.random.default_rng(seed)
    rows, sweep = [], 0
    for Fz in (2000.0, 3000.0, 4000.0, 5000.0, 6000.0):
        for test, s, a in (("longitudinal", np.linspace(-0.8, 0.8, 25), np.zeros(25)),
                           ("lateral", np.zeros(25), np.deg2rad(np.linspace(-12, 12, 25)))):
            Fx, Fy = _truth(s, a, np.full(s.shape, Fz), mu_slope)
            Fx, Fy = Fx + noise_N * rng.standard_normal(s.shape), Fy + noise_N * rng.standard_normal(s.shape)
            rows += [[test, "nordic", "D7", 0.025, 8.33, Fz, si, np.rad2deg(ai), fx, fy, sweep]
                     for si, ai, fx, fy in zip(s, a, Fx, Fy)]
            sweep += 1
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg",
                    "Fx_N", "Fy_N", "sweep"])
        w.writerows(rows)
    return read_measurements(path)


CANDIDATES = ["rubber_snow_load", "snow_snow_load", "snow_braking", "rolling_resistance", "offset"]


def test_diagnose_names_the_load_sensitive_rubber_brush(tmp_path):
    data = _write_rig_file(tmp_path / "load.csv", mu_slope=-0.25, seed=5)
    result = diagnose(data, "double", candidates=CANDIDATES, starts=2)
    best = result.candidates[0]
    print(result.verdict, [(c["effect"], round(c["cv_rmse_N"], 1)) for c in result.candidates],
          result.base_cv_rmse_N, result.noise_floor_N, result.fits[best["effect"]].params)
    assert result.missing_effect == "rubber_snow_load"
    assert result.base_cv_rmse_N > 2 * result.noise_floor_N
    assert best["cv_rmse_N"] < 1.2 * result.noise_floor_N
    assert result.fits["rubber_snow_load"].params["rubber_snow_load.mu_load"] == pytest.approx(-0.25, abs=0.03)


def test_diagnose_does_not_name_it_on_a_load_proportional_tire(tmp_path):
    data = _write_rig_file(tmp_path / "control.csv", mu_slope=0.0, seed=6)
    result = diagnose(data, "double", candidates=CANDIDATES[:2], starts=2)
    assert result.missing_effect is None


@pytest.mark.parametrize("name", ["rubber_snow_load", "snow_snow_load"])
def test_plausible_ranges_inside_the_fit_bounds_around_the_thesis_values(name):
    e = BUILTIN_CANDIDATES[name].effect(Condition())
    plausible, fit = e.plausible_bounds, e.fit_bounds
    assert set(plausible) == set(fit)
    for key, (low, high) in plausible.items():
        assert fit[key][0] <= low < high <= fit[key][1] and (low, high) != tuple(fit[key]), key
    reference = {"mu_load": 0.0, "stiffness_load": 0.0, "mu_kinetic": e.params.mu_kinetic,
                 "stiffness_x_per_load": e.params.stiffness_x_per_load}
    for key, value in reference.items():
        assert plausible[key][0] < value < plausible[key][1], key
