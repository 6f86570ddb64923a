"""Verdicts stable by construction: decisions with margins, ties as ties, one noise floor, plausible parameters.

The rig files here are made by code written for the test (its own brush, Eq. 4.22-4.29 with the
theoretical slips of Eq. 4.7), not by vehsim's kernels or writers.
"""

import numpy as np
import pytest

from vehsim.analysis.diagnosis import diagnose
from vehsim.analysis.verdict import (EXPLAIN_FACTOR, MARGIN, PLAUSIBLE_Z, TIE_RTOL, combine, decide,
                                     plausibility, rank_with_ties)
from vehsim.measurements.schema import validate_columns


# -- a rig file from the test's own brush ------------------------------------------------------------
def own_brush(s, alpha, Fz, mu, cx=9.3, cy=8.2):
    """Parabolic-pressure brush, one contact, slip stiffness ``c Fz``, ``mu_s = mu_k = mu``."""
    braking = s < 0
    sx = np.where(braking, -s / (1 + s), -s)
    sy = np.where(braking, np.tan(alpha) / (1 + s), np.tan(alpha) * (1 - s))
    Cx, Cy = cx * Fz, cy * Fz
    psi = np.minimum(np.hypot(Cx * sx, Cy * sy) / (3 * mu * Fz), 1.0)
    beta = np.arctan2(sy, sx)
    sliding = mu * Fz * psi**2 * (3 - 2 * psi)
    return (-np.cos(beta) * sliding - Cx * sx * (1 - psi) ** 2,
            -np.sin(beta) * sliding - Cy * sy * (1 - psi) ** 2)


def rig_file(mu_of_load, *, loads=(2000.0, 4000.0, 6000.0), n=60, noise=0.003, seed=0, slow=0.0):
    """Longitudinal and lateral sweeps of the own brush, white noise ``noise`` x Fz and in both force
    channels a slow rig oscillation of amplitude ``slow`` x Fz (period 30-60 samples, random phase per
    sweep)."""
    rng = np.random.default_rng(seed)
    i = np.arange(n)

    def oscillation():          # no draws without it: the files of the other tests stay as they were
        return slow * np.sin(2 * np.pi * i / rng.uniform(30, 60) + rng.uniform(0, 2 * np.pi)) if slow else 0.0
    u = np.linspace(-1, 1, n)
    cols = {k: [] for k in ("test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio",
                            "slip_angle_deg", "Fx_N", "Fy_N", "sweep")}
    sweep = 0
    for test in ("longitudinal", "lateral"):
        for load in loads:
            Fz = np.full(n, load)
            s = 0.8 * np.sign(u) * u**2 if test == "longitudinal" else np.zeros(n)
            a_deg = np.zeros(n) if test == "longitudinal" else 20.0 * u
            Fx, Fy = own_brush(s, np.deg2rad(a_deg), Fz, mu_of_load(Fz))
            ex = load * (noise * rng.standard_normal(n) + oscillation())
            ey = load * (noise * rng.standard_normal(n) + oscillation())
            Fx, Fy = Fx + ex, Fy + ey
            for k, v in (("test", [test] * n), ("tire", ["nordic"] * n), ("snow", ["D7"] * n),
                         ("snow_depth_m", np.full(n, 0.025)), ("vx_mps", np.full(n, 8.33)), ("Fz_N", Fz),
                         ("slip_ratio", s), ("slip_angle_deg", a_deg), ("Fx_N", Fx), ("Fy_N", Fy),
                         ("sweep", np.full(n, sweep))):
                cols[k].append(np.asarray(v))
            sweep += 1
    return validate_columns({k: np.concatenate(v) for k, v in cols.items()}, "test rig")


def falling_mu(Fz):
    """Rubber friction falling with load, ``mu = 0.40 (Fz / 4 kN)^-0.35`` (0.51 at 2 kN, 0.35 at 6 kN)."""
    return 0.40 * (Fz / 4000.0) ** -0.35


# -- the margin rule -----------------------------------------------------------------------------
def test_decisions_inside_the_band_are_borderline_never_flipped():
    c = 1.7
    assert decide("t", 1.21 * c, c, "").outcome == "yes"
    assert decide("t", c / 1.21, c, "").outcome == "no"
    for s in (c / (1 + MARGIN) * 1.001, c, c * (1 + MARGIN) * 0.999):
        assert decide("t", s, c, "").outcome == "borderline"
    assert decide("x", 0.1, 0.5, "", higher_passes=False).outcome == "yes"
    assert combine([decide("a", 3, 1, ""), decide("b", 1.05, 1, "")]) == "borderline"
    assert combine([decide("a", 0.5, 1, ""), decide("b", 1.05, 1, "")]) == "no"


def test_plausibility_is_judged_with_the_fits_standard_error():
    bounds = {"edge_density_per_m": (20.0, 80.0)}

    def judged(v, se):
        d, = plausibility("digging", {"digging.edge_density_per_m": v}, {"digging.edge_density_per_m": se}, bounds)
        return d
    d = judged(272.0, 5.0)                       # 38 SE outside: the data put it outside
    assert d.outcome == "no" and d.text == "edge density 272 +- 5 per m (plausible 20-80)"
    # 0.75 % outside, 0.2 SE: the 95 % interval straddles the edge, no evidence of "unphysical"
    assert judged(80.6, 3.0).outcome == "yes"
    # the margin rule on z = distance / SE against 1.96: borderline for 1.63 < z < 2.35
    assert judged(80.0 + 1.96 * 3.0, 3.0).outcome == "borderline"
    assert judged(80.0 + 1.6 * 3.0, 3.0).outcome == "yes"
    assert judged(80.0 + 2.4 * 3.0, 3.0).outcome == "no"
    assert judged(20.0 - 2.4 * 3.0, 3.0).outcome == "no"      # the lower edge alike
    # inside the range an uncertain value is plausible, even at the edge
    assert judged(36.0, 9.0).outcome == "yes" and judged(20.5, 0.1).outcome == "yes"
    # without a usable standard error the point estimate decides, borderline within 5 % of the edge
    assert judged(82.0, float("nan")).outcome == "borderline"
    assert judged(90.0, None).outcome == "no" and judged(90.0, 0.0).outcome == "no"


def test_equal_cv_errors_are_a_tie_ordered_by_the_stated_rule():
    rows = [{"effect": name, "cv": 42.5142 * (1 + e), "n_params": p, "_order": o}
            for name, e, p, o in (("rolling_resistance", 1e-9, 7, 2), ("offset", -1e-9, 7, 1),
                                  ("snow_braking", 0.0, 7, 0), ("digging", 0.01, 8, 3))]
    groups = rank_with_ties(rows, "cv")
    assert [r["effect"] for r in groups[0]] == ["snow_braking", "offset", "rolling_resistance"]
    assert [r["effect"] for r in groups[1]] == ["digging"] and TIE_RTOL < 0.01


def test_one_held_load_reports_the_three_look_alikes_as_a_tie():
    # one load, one snow, longitudinal only: snow braking, an Fx offset and rolling resistance are
    # all a constant force; the verdict names one by the tie rule and says it is a tie
    data = rig_file(lambda Fz: 0.35 + 0 * Fz, loads=(4000.0,), n=100, seed=3)
    data = data.subset(data["test"] == "longitudinal")
    fx = data.columns["Fx_N"] - 150.0                    # a constant force against travel
    data = validate_columns({**{k: data[k] for k in data.columns}, "Fx_N": fx}, "test rig")
    result = diagnose(data, "single", candidates=["snow_braking", "offset", "rolling_resistance"], starts=1)
    assert result.missing_effect == "snow_braking"       # first in the candidate order, same parameter count
    assert set(result.tied_with) == {"offset", "rolling_resistance"}
    assert "tied with" in result.verdict and "two or more loads" in result.verdict


# -- issue 14's look-alike: rubber friction falling with load ----------------------------------------
@pytest.fixture(scope="module")
def falling_mu_diagnosis():
    return diagnose(rig_file(falling_mu), "single", starts=2)


def test_look_alike_with_unphysical_parameters_is_refused(falling_mu_diagnosis):
    result = falling_mu_diagnosis
    top = result.candidates[0]
    # digging mimics a friction that falls with load only with an edge every few millimetres
    assert top["effect"] == "digging" and top["significance"] == "yes"
    from vehsim.tires.effects import Digging
    lo, hi = Digging.plausible_bounds["edge_density_per_m"]
    assert top["params"]["digging.edge_density_per_m"] > 2 * hi
    assert top["plausibility"] == "no"
    # refused because the data put it outside, with margin: its 95 % interval lies far outside the
    # range (z = distance / SE, against 1.96 and the band's upper end 2.35)
    z = next(d["statistic"] for d in top["plausible_ranges"] if d["name"] == "plausible:edge_density_per_m")
    assert z > 4 * PLAUSIBLE_Z * (1 + MARGIN)
    assert result.missing_effect is None                 # no effect named, and no wrong one
    assert result.verdict.startswith("no effect named: digging partly explains only with edge density")
    assert f"(plausible {lo:g}-{hi:g})" in result.verdict


def test_partly_explains_is_said_with_the_cv_against_the_floor(falling_mu_diagnosis):
    top = falling_mu_diagnosis.candidates[0]
    assert top["cv_over_floor"] > 2 * EXPLAIN_FACTOR      # far outside the band: a residual remains
    assert top["explanation"] == "no" and not top["explains"]


def test_one_noise_floor_with_the_slow_oscillation_in_header_verdict_and_json(tmp_path, capsys):
    # white noise 0.3 % of Fz and a slow oscillation of amplitude 0.3 % (period 30-60 samples): a
    # perfect model's error has RMS 0.003 sqrt(1 + 1/2) sqrt(mean Fz^2), the white noise alone 0.82 of it
    data = rig_file(lambda Fz: 0.35 + 0 * Fz, seed=5, slow=0.003)
    truth = 0.003 * np.sqrt(1.5 * np.mean(data["Fz_N"] ** 2))
    plain = diagnose(data, "single", candidates=["offset"], starts=1)
    user = diagnose(data, "single", candidates=["offset"], starts=1,
                    effects=["src/vehsim/data/examples/my_effect.py:ViscousShear"])
    assert plain.noise_floor_N == user.noise_floor_N
    assert plain.noise_floor_N == pytest.approx(truth, rel=0.15)   # one file: the oscillation from 180 samples
    from vehsim.analysis.noise import white_noise_level
    white = white_noise_level(plain.base_fit.residual, data.sweep_ids())
    assert abs(white / truth - 0.82) < 0.08 and abs(plain.noise_floor_N - truth) < abs(white - truth) / 2
    assert f"noise floor {plain.noise_floor_N:.0f} N" in plain.verdict or plain.verdict.startswith("borderline")
    assert plain.to_dict()["noise_floor_N"] == plain.noise_floor_N
    # the command's header prints the same figure (file written here, not by vehsim's writers)
    import csv
    path = tmp_path / "oscillating.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(data.columns))
        for j in range(len(data)):
            w.writerow([data[c][j] if isinstance(data[c][j], str) else repr(float(data[c][j])) for c in data.columns])
    from vehsim.cli import main
    assert main(["diagnose", str(path), "--base", "single", "--starts", "1", "--candidates", "offset"]) == 0
    assert f"noise floor {plain.noise_floor_N:.1f} N" in capsys.readouterr().out


# -- the same verdict under last-bit perturbations and BLAS threads ---------------------------------
EXAMPLES = "src/vehsim/data/measurements/"
SHIPPED = [("snow_braking_D7.csv", "double", ()), ("multi_D7.csv", "multi", ()),
           ("viscous_shear_D7.csv", "double", ("src/vehsim/data/examples/my_effect.py:ViscousShear",)),
           ("speed_friction_D7.csv", "double", ("src/vehsim/data/examples/speed_friction.py:SpeedFriction",))]
PERTURBED = ("Fz_N", "vx_mps", "slip_ratio", "slip_angle_deg", "Fx_N", "Fy_N")


def verdict_key(result):
    """Every decision of a diagnosis, without the figures (which move in their last digits)."""
    return (result.missing_effect, result.nothing_missing, result.verdict.split(":")[0],
            tuple(sorted(result.ambiguous_with)), tuple(sorted(result.tied_with)),
            tuple(sorted((str(b["effect"]), b["name"]) for b in result.borderline)),
            tuple(sorted((r["effect"], r["significance"], r["explanation"], r["plausibility"])
                         for r in result.candidates)))


def perturbed(data, seed):
    """Every measured value times (1 + 1e-9 e), e standard normal (condition labels kept)."""
    rng = np.random.default_rng(seed)
    columns = {k: data[k] for k in data.columns}
    for k in PERTURBED:
        columns[k] = columns[k] * (1 + 1e-9 * rng.standard_normal(len(data)))
    return validate_columns(columns, "perturbed")


FALLING_MU = "falling mu (own brush)"


def rig_sets():
    from vehsim.analysis.synthetic import make_synthetic
    from vehsim.measurements import read_measurements
    sets = [(name, read_measurements(EXAMPLES + name), base, effects) for name, base, effects in SHIPPED]
    sets.append((FALLING_MU, rig_file(falling_mu), "single", ()))
    sets.append(("hidden bulldozing", make_synthetic("double", "bulldozing", tests=("longitudinal", "lateral"),
                                                     n_per_sweep=50, seed=1), "double", ()))
    return sets


def test_verdicts_identical_under_perturbation_and_blas_threads(falling_mu_diagnosis):
    """Each set diagnosed with 1 BLAS thread as read and with 2 perturbed; the falling-mu set's
    diagnosis as read is the module fixture's (the same call, BLAS at its default: 2 threads on 2
    cores), so its perturbed twin runs with 1 thread (this set was diagnosed twice as read before)."""
    from threadpoolctl import threadpool_limits
    borderline = 0
    for name, data, base, effects in rig_sets():
        if name == FALLING_MU:
            a = falling_mu_diagnosis
            with threadpool_limits(limits=1, user_api="blas"):
                b = diagnose(perturbed(data, 7), base, effects=effects, starts=2)
        else:
            with threadpool_limits(limits=1, user_api="blas"):
                a = diagnose(data, base, effects=effects, starts=2)
            with threadpool_limits(limits=2, user_api="blas"):
                b = diagnose(perturbed(data, 7), base, effects=effects, starts=2)
        assert verdict_key(a) == verdict_key(b), name
        borderline += a.verdict.startswith("borderline")
    assert borderline <= 1                      # "borderline" cannot absorb the verdicts


# -- residual summary consistent with its tables ----------------------------------------------------
def test_residual_summary_cites_the_tables_figures_at_nominal_loads():
    from vehsim.analysis.fit import fit_model
    from vehsim.analysis.residuals import residual_regions, residual_structure
    data = rig_file(falling_mu)
    # a rig time column is not a rig condition; a tire pressure held per sweep is one
    columns = {k: data[k] for k in data.columns}
    columns["time_s"] = np.arange(len(data)) * 0.01
    columns["pressure_bar"] = np.repeat([2.2, 2.2, 2.2, 2.4, 2.4, 2.4], 60)
    columns["Fz_N"] = columns["Fz_N"] * (1 + 0.01 * np.sin(np.arange(len(data))))   # 6000 N held within 1 %
    data = validate_columns(columns, "test rig")
    fit = fit_model(data, "single", starts=1)
    rows = residual_regions(data, fit.residual, fit.models())
    structure = residual_structure(data, fit.residual)
    loads = [r["level"] for r in rows if r["variable"] == "Fz_N"]
    assert loads == ["2000", "4000", "6000"]
    assert not any("time_s" in r["variable"] for r in rows) and not any(
        "time_s" in v["variable"] for v in structure["variables"])
    assert any(r["variable"] == "pressure_bar" for r in rows)
    # every "RMS x N at L N" of the summary is a row of the table
    import re
    table = {(r["variable"], r["level"]): r["rmse_N"] for r in rows}
    cited = re.findall(r"(longitudinal|lateral) tests: (RMS [^)]*)", structure["summary"])
    assert cited
    for test, text in cited:
        for value, level in re.findall(r"(\d+) N at (\d+) N", text):
            assert float(value) == pytest.approx(table[(f"Fz_N ({test})", level)], abs=0.5)
    # the parts in slip: friction falling with load changes the force's size, odd in slip
    odd = [r["rmse_N"] for r in rows if r["variable"] == "odd in slip"]
    even = [r["rmse_N"] for r in rows if r["variable"] == "even in slip"]
    assert sum(o**2 for o in odd) > 4 * sum(e**2 for e in even)
    assert "mostly odd" in structure["summary"] and "bias" not in structure["summary"].split(";")[0]


def test_diagnose_plot_draws_the_residual_with_the_noise_band(tmp_path):
    from vehsim.cli import main
    out = tmp_path / "where.png"
    assert main(["diagnose", EXAMPLES + "snow_braking_D7.csv", "--base", "double", "--starts", "1",
                 "--candidates", "snow_braking,offset", "--plot", str(out), "--quiet"]) == 0
    import matplotlib.image
    image = matplotlib.image.imread(out)
    assert image.shape[1] > 3 * 300                       # one panel per nominal load (three)
    green = (image[..., 1] > image[..., 0] + 0.05) & (image[..., 1] > image[..., 2] + 0.05)
    assert green.mean() > 0.01                           # the noise band is drawn
