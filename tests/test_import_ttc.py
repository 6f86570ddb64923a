"""`vehsim import` on TTC files as rig software writes them (issue 17): title, names, units with
`none`, SI and US units, back-to-back sweeps with load steps, warm-up and transients, combined slip.

The files come from tests/ttc_rig.py (a brush and string formatting, no vehsim code).
"""

import json

import numpy as np
import pytest

from ttc_rig import SI, US, schedule, write_ttc
from vehsim.analysis.fit import fit_model
from vehsim.cli import main
from vehsim.measurements import MeasurementError, read_measurements, validate_columns
from vehsim.measurements.importers import import_rig_file
from vehsim.measurements.profiles import load_profile, unit_factor

SETS = {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}
CLI_SETS = [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]
PARAMS = ("rubber_snow.mu_kinetic", "rubber_snow.stiffness_x_per_load", "rubber_snow.stiffness_y_per_load")


@pytest.fixture(scope="module")
def rig():
    return schedule(combined_steps_deg=(3.0, 6.0), seed=3)


@pytest.fixture(scope="module")
def imported(rig, tmp_path_factory):
    rows, _ = rig
    folder = tmp_path_factory.mktemp("ttc")
    out = {}
    for name, units in (("si", SI), ("us", US)):
        out[name] = import_rig_file(write_ttc(folder / f"{name}.dat", rows, units), load_profile("ttc"), SETS)
    return out


def _truth_rows(truth, kinds):
    return np.concatenate([np.arange(a, b) for kind, a, b in truth if kind in kinds])


def test_every_dimensionless_spelling_is_a_slip_unit():
    for spelling in ("none", "unitless", "[-]", "SAE", "-", "1", "", "None", "(-)"):
        assert unit_factor(spelling, "slip")[1] == 1.0


@pytest.mark.parametrize("units", ["si", "us"])
def test_every_sweep_is_recovered_with_its_kind_and_conditions(imported, rig, units):
    rows, truth = rig
    result = imported[units]
    assert [s.kind for s in result.sweeps] == [kind for kind, *_ in truth]
    sweep_rows = set(_truth_rows(truth, ("longitudinal", "lateral", "combined")))
    for sweep, (kind, a, b) in zip(result.sweeps, truth):
        got = result.kept_rows[sweep.start:sweep.stop]
        assert len(set(got) & set(range(a, b))) >= 0.95 * (b - a)        # the sweep, nearly to its last row
        assert len(set(got) - sweep_rows) <= 3                             # and no load step or warm-up
        load = np.median(rows["Fz_N"][a:b])
        assert sweep.held["Fz_N"] == pytest.approx(load, abs=20)
        assert sweep.held["pressure_Pa"] == pytest.approx(82.7e3, abs=300)
        if kind == "combined":
            assert sweep.held["slip_angle_deg"] == pytest.approx(np.median(rows["slip_angle_deg"][a:b]), abs=0.05)
    reasons = " ".join(e.reason for e in result.excluded)
    assert "load step" in reasons and "warm-up" in reasons and "transient" in reasons
    data = result.data
    assert {"camber_deg", "pressure_Pa", "camber_deg_measured", "tread_temp_centre_degC", "response_Mz_Nm"} <= set(data.extra_columns)
    assert set(data["camber_deg"]) == {0.0} and set(data["pressure_Pa"]) == {82700.0}     # --where camber_deg=0


def test_us_units_give_the_si_columns_to_the_file_digits(imported):
    si, us = imported["si"].data, imported["us"].data
    assert len(si) == len(us)
    for name in ("vx_mps", "Fz_N", "Fx_N", "Fy_N", "slip_ratio", "slip_angle_deg", "pressure_Pa",
                 "tread_temp_centre_degC", "response_loaded_radius_m", "response_Mz_Nm"):
        np.testing.assert_allclose(us[name], si[name], rtol=2e-5, atol=1e-5 * np.max(np.abs(si[name])))


@pytest.mark.parametrize("units", ["si", "us"])
def test_fit_equals_the_fit_of_the_original_si_rows(imported, rig, units):
    """The file holds 6 significant digits: the fit of the import equals the fit of the generator's
    own SI values of the same rows (same tests) to the effect of that rounding (~1e-5)."""
    rows, _ = rig
    result = imported[units]
    index = np.concatenate([np.arange(s.start, s.stop) for s in result.sweeps])
    file_rows = result.kept_rows[index]
    tests = np.concatenate([np.full(s.n, s.kind) for s in result.sweeps])
    m = len(index)
    original = validate_columns({"test": tests, "tire": np.full(m, "nordic"), "snow": np.full(m, "D7"),
                                 "snow_depth_m": np.full(m, 0.025),
                                 **{c: rows[c][file_rows] for c in ("vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg",
                                                                    "Fx_N", "Fy_N")}})
    assert len(original) == len(result.data)
    a = fit_model(result.data, "single", starts=1, identifiability=False)
    b = fit_model(original, "single", starts=1, identifiability=False)
    for name in PARAMS:
        assert a.params[name] == pytest.approx(b.params[name], rel=1e-4), name
    assert a.rmse_N == pytest.approx(b.rmse_N, rel=1e-4)


def test_set_test_never_relabels_a_sweep_whose_inputs_contradict_it(tmp_path):
    rows, _ = schedule(loads=(3000.0,), seed=5)
    path = write_ttc(tmp_path / "lon_lat.dat", rows)
    with pytest.raises(MeasurementError, match=r"--set test=longitudinal contradicts .* the slip angle sweeps .* "
                                               r"a lateral sweep"):
        import_rig_file(path, load_profile("ttc"), {**SETS, "test": "longitudinal"})
    # back-to-back longitudinal then lateral at one load and speed: two sweeps
    result = import_rig_file(path, load_profile("ttc"), SETS)
    assert [s.kind for s in result.sweeps] == ["longitudinal", "lateral"]


def test_repeated_channel_is_refused(tmp_path):
    rows, _ = schedule(loads=(3000.0,), seed=5)
    order = ("ET", "V", "SA", "SL", "FX", "FY", "FZ", "FZ")
    path = write_ttc(tmp_path / "twice.dat", rows, order=order)
    with pytest.raises(MeasurementError, match=r"'FZ' appears twice in line 2 \(columns 7 and 8\)"):
        import_rig_file(path, load_profile("ttc"), SETS)


def test_profile_unit_overrides_the_file_only_when_told(tmp_path):
    rows, _ = schedule(loads=(3000.0,), seed=5)
    path = write_ttc(tmp_path / "odd.dat", rows, units={**SI, "SL": "fraction of R_e"})
    with pytest.raises(MeasurementError, match="write override = true"):
        import_rig_file(path, load_profile("ttc"), SETS)
    text = load_profile("ttc").source
    profile = tmp_path / "mine.toml"
    profile.write_text(open(text).read().replace('slip_ratio = {channel = "SL", unit = "1"}',
                                                 'slip_ratio = {channel = "SL", unit = "1", override = true}'))
    result = import_rig_file(path, load_profile(profile), SETS)
    assert any("SL: 1 (profile unit, override = true; the file says 'fraction of R_e')" in c for c in result.conversions)


def test_combined_file_is_fitted_and_diagnosed_with_fx_and_fy_together(tmp_path, capsys):
    rows, _ = schedule(loads=(2000.0, 4000.0), combined_steps_deg=(2.0, 4.0, 8.0), seed=11)
    src = write_ttc(tmp_path / "combined.dat", rows)
    out = tmp_path / "combined.csv"
    assert main(["import", str(src), "--profile", "ttc", *CLI_SETS, "--out", str(out)]) == 0
    assert "recognised 2 longitudinal, 2 lateral, 6 combined sweep(s)" in capsys.readouterr().out
    data = read_measurements(out)
    only = data.subset(data["test"] == "combined")
    # each combined row is two samples: Fx compared once, Fy once
    assert np.sum(only.longitudinal) == np.sum(~only.longitudinal) > 0
    fit = fit_model(only, "single", starts=1, identifiability=False)
    # the generator's friction and both slip stiffnesses from combined slip alone (mu 0.42, cx 9, cy 7;
    # vehsim's brush has other theoretical slips, so the stiffnesses agree only roughly)
    assert fit.params["rubber_snow.mu_kinetic"] == pytest.approx(0.42, rel=0.03)
    assert fit.params["rubber_snow.stiffness_x_per_load"] == pytest.approx(9.0, rel=0.1)
    assert fit.params["rubber_snow.stiffness_y_per_load"] == pytest.approx(7.0, rel=0.1)
    figure = tmp_path / "residuals.png"
    assert main(["residuals", str(out), "--model", "single", "--starts", "1", "--plot", str(figure)]) == 0
    printed = capsys.readouterr().out
    for name in ("residuals_overlay.png", "residuals_residuals.png"):
        assert (tmp_path / name).stat().st_size > 20_000
    assert "compared       Fx" in printed and "compared       Fy" in printed    # both forces in the residual table
    assert main(["diagnose", str(out), "--where", "test=combined", "--base", "single", "--candidates", "snow_snow",
                 "--starts", "1", "--folds", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["n_samples"] == 2 * np.sum(data.combined & data.longitudinal)          # Fx and Fy of every row


def test_combined_rows_are_written_once_and_read_back_as_two_samples(tmp_path):
    from vehsim.measurements import write_measurements
    rows, _ = schedule(loads=(3000.0,), combined_steps_deg=(4.0,), seed=2)
    data = import_rig_file(write_ttc(tmp_path / "c.dat", rows), load_profile("ttc"), SETS).data
    n_file = {k: int(np.sum((data["test"] == k) & (data["compared"] == ("Fy" if k == "lateral" else "Fx"))))
              for k in ("longitudinal", "lateral", "combined")}
    write_measurements(tmp_path / "c.csv", data)
    lines = [ln for ln in (tmp_path / "c.csv").read_text().splitlines() if not ln.startswith("#")]
    assert len(lines) - 1 == sum(n_file.values()) and "compared" not in lines[0]
    back = read_measurements(tmp_path / "c.csv")
    for k, n in n_file.items():
        assert np.sum(back["test"] == k) == (2 * n if k == "combined" else n)
    np.testing.assert_array_equal(back.measured_force, data.measured_force)


def test_sweep_recognition_holds_under_a_1e9_perturbation(rig):
    from vehsim.measurements.profiles import DEFAULT_HOLD
    from vehsim.measurements.segmentation import segment_sweeps
    rows, _ = rig
    names = ("Fz_N", "vx_mps", "slip_angle_deg", "slip_ratio", "camber_deg", "pressure_Pa")
    keep = rows["vx_mps"] > 0.5
    cols = {c: rows[c][keep] for c in names}
    base, _ = segment_sweeps(cols, DEFAULT_HOLD)
    e = np.random.default_rng(1).standard_normal(len(cols["Fz_N"]))
    for sign in (1, -1):
        moved, _ = segment_sweeps({c: v * (1 + sign * 1e-9 * e) for c, v in cols.items()}, DEFAULT_HOLD)
        assert [(s.kind, s.start, s.stop) for s in moved] == [(s.kind, s.start, s.stop) for s in base]


def test_the_fast_and_the_line_by_line_reader_read_the_same_numbers(rig, tmp_path):
    """A TTC body of numbers only goes to numpy's C reader; one text channel sends the file to the
    line-by-line reader. Both must give the numbers to the last bit (17 digits written)."""
    from vehsim.measurements.importers import read_ttc

    rows, _ = rig
    fast = write_ttc(tmp_path / "numbers.dat", rows, SI, digits=17)
    lines = fast.read_text().splitlines()
    lines[1] += "\tNOTE"
    lines[2] += "\tnone"
    lines[3:] = [line + ("\tok" if i % 3 else "\twarm") for i, line in enumerate(lines[3:])]
    slow = tmp_path / "with_text.dat"
    slow.write_text("\n".join(lines) + "\n")
    a, b = read_ttc(fast), read_ttc(slow)
    assert set(b.values["NOTE"]) == {"ok", "warm"}
    for name, values in a.values.items():
        np.testing.assert_array_equal(values, b.values[name], err_msg=name)


@pytest.mark.filterwarnings("error::UserWarning")
@pytest.mark.parametrize("how", ["crlf", "blank lines", "no final line end"])
def test_line_ends_as_editors_write_them_read_the_same_numbers(rig, tmp_path, how):
    """Windows line ends, blank lines between the data rows and a last row without a line end (a
    file edited by hand) reach the C reader as the same rows: equal to the plain file to the bit.
    No warning reaches the user (numpy's loadtxt warns of each empty line it is handed)."""
    from vehsim.measurements.importers import read_ttc

    rows, _ = rig
    plain = write_ttc(tmp_path / "plain.dat", rows, SI, digits=17)
    lines = plain.read_text().splitlines()
    if how == "crlf":
        text = "\r\n".join(lines) + "\r\n"
    elif how == "blank lines":
        text = "\n".join(lines[:3] + [x for i, line in enumerate(lines[3:]) for x in ((line, "") if i % 50 else
                                                                                       (line, "  ", ""))]) + "\n"
    else:
        text = "\n".join(lines)
    edited = tmp_path / "edited.dat"
    edited.write_bytes(text.encode())
    a, b = read_ttc(plain), read_ttc(edited)
    assert len(b.values["ET"]) == len(a.values["ET"]) == len(lines) - 3
    for name, values in a.values.items():
        np.testing.assert_array_equal(values, b.values[name], err_msg=name)
