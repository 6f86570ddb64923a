"""Large measurement files: the stratified subsample, fits judged on all rows, and the fast reader."""

import json

import numpy as np
import pytest

from vehsim.analysis.diagnosis import diagnose, sample_blocks
from vehsim.analysis.fit import fit_model
from vehsim.analysis.reduction import block_length, plan_reduction
from vehsim.analysis.synthetic import make_synthetic
from vehsim.cli import main
from vehsim.measurements import read_measurements, write_measurements
from vehsim.measurements.csvfast import read_csv_arrays
from vehsim.measurements.io import read_csv_columns


def _lon(hidden="snow_braking", n_per_sweep=3400, seed=0):
    # 3 loads x 2 speeds = 6 longitudinal sweeps
    return make_synthetic("double", hidden, tests=("longitudinal",), loads_N=(2000.0, 4000.0, 6000.0),
                          speeds_mps=(5.0, 10.0), n_per_sweep=n_per_sweep, seed=seed)


def test_subsample_keeps_every_sweep_and_its_slip_range():
    data = make_synthetic("double", None, tests=("longitudinal", "lateral"), n_per_sweep=1000, seed=1)
    red = plan_reduction(data, 600)
    assert red.n_rows == len(data) == 6000
    rows = red.rows
    assert np.all(np.diff(rows) > 0)                       # sorted, no repeats
    sweeps = data.sweep_ids()
    slip = np.where(data.longitudinal, data["slip_ratio"], data["slip_angle_deg"])
    for k in np.unique(sweeps):
        mine = rows[sweeps[rows] == k]
        assert mine.size == 100                            # its share: 600 * 1000 / 6000
        own = np.sort(slip[sweeps == k])
        picked = np.sort(slip[mine])
        # spread along slip: evenly spaced ranks, so the extremes are within one rank step of the ends
        step = own.size // mine.size
        assert picked[0] <= own[step] and picked[-1] >= own[-1 - step]
        assert np.allclose(np.searchsorted(own, picked), np.arange(mine.size) * step + step // 2, atol=1)
    assert plan_reduction(data, 0) is None and plan_reduction(data, len(data)) is None
    with pytest.raises(ValueError, match="max_samples"):
        plan_reduction(data, -5)


def test_fit_reports_reduction_and_errors_on_all_rows():
    data = _lon(n_per_sweep=1000)
    fit = fit_model(data, "double", starts=1, max_samples=1200)
    assert fit.reduction["rows"] == len(data) == 6000 and fit.reduction["fit_samples"] == 1200
    assert fit.n == len(data) and fit.residual.shape == (len(data),)
    assert fit.rmse_N == pytest.approx(np.sqrt(np.mean((data.measured_force - fit.predicted) ** 2)))
    # information criteria on the fit samples: n = 1200, RSS of the fitted parameters on them
    rows = plan_reduction(data, 1200).rows
    rss = float(np.sum(fit.residual[rows] ** 2))
    assert fit.fit_n == 1200 and fit.fit_rss == pytest.approx(rss)
    assert fit.bic == pytest.approx(1200 * np.log(rss / 1200) + fit.n_params * np.log(1200))
    assert fit_model(data, "double", starts=1, max_samples=0).reduction is None


def test_reduced_diagnosis_agrees_with_the_full_data_one():
    # 20,400 rows; the reduction forced on at 2,000 fit samples against the unreduced algorithm
    data = _lon()
    kw = dict(candidates=["snow_braking", "offset"], starts=1)
    reduced = diagnose(data, "double", max_samples=2000, **kw)
    full = diagnose(data, "double", max_samples=0, **kw)
    assert reduced.reduction["fit_samples"] == pytest.approx(2000, abs=6) and full.reduction is None
    assert reduced.missing_effect == full.missing_effect == "snow_braking"
    assert reduced.base_fit.rmse_N == pytest.approx(full.base_fit.rmse_N, rel=0.02)
    assert reduced.base_cv_rmse_N == pytest.approx(full.base_cv_rmse_N, rel=0.02)
    assert reduced.noise_floor_N == pytest.approx(full.noise_floor_N, rel=0.02)
    by_name = {c["effect"]: c for c in full.candidates}
    for c in reduced.candidates:
        assert c["rmse_N"] == pytest.approx(by_name[c["effect"]]["rmse_N"], rel=0.02)
        assert c["cv_rmse_N"] == pytest.approx(by_name[c["effect"]]["cv_rmse_N"], rel=0.02)
        assert c["significant"] == by_name[c["effect"]]["significant"]


def test_large_control_set_gets_nothing_missing():
    # 60,000 rows without a hidden effect: the tests on 2,000 fit samples and 200 blocks of the held-out
    # gains do not turn the file's length into significance
    data = make_synthetic("double", None, tests=("longitudinal", "lateral"), n_per_sweep=10000, seed=2)
    result = diagnose(data, "double", starts=1, max_samples=2000)
    assert result.reduction["rows"] == 60000
    assert result.missing_effect is None
    assert result.nothing_missing
    assert not any(c["significant"] for c in result.candidates)


def test_block_length_gives_the_fit_samples_number_of_blocks():
    data = _lon(None, n_per_sweep=1000)
    red = plan_reduction(data, 600)
    blocks = sample_blocks(data, block_length(len(data), red))
    assert blocks.max() + 1 == 60                          # 600 fit samples / 10 per block
    sweeps = data.sweep_ids()
    for b in np.unique(blocks):                            # runs of consecutive samples within one sweep
        rows = np.flatnonzero(blocks == b)
        assert np.all(np.diff(rows) == 1) and np.unique(sweeps[rows]).size == 1
    assert block_length(len(data), None) == 10


def test_fast_csv_reader_reads_what_the_csv_module_reads(tmp_path):
    data = make_synthetic("double", "snow_braking", tests=("longitudinal", "lateral"), n_per_sweep=30, seed=3)
    path = write_measurements(tmp_path / "m.csv", data, comment="a comment line")
    fast = read_csv_arrays(path)
    slow = read_csv_columns(path)
    assert list(fast) == list(slow)
    for name, values in slow.items():
        if fast[name].dtype.kind == "f":
            np.testing.assert_array_equal(fast[name], np.array(values, dtype=float))
        else:
            np.testing.assert_array_equal(fast[name], np.array(values))
    # a quoted field is outside the fast path: read by the csv module, same measurements
    text = path.read_text().replace("longitudinal,nordic", '"longitudinal",nordic', 1)
    (tmp_path / "q.csv").write_text(text)
    a, b = read_measurements(path), read_measurements(tmp_path / "q.csv")
    for name in a.columns:
        np.testing.assert_array_equal(a[name], b[name])


@pytest.mark.filterwarnings("error::UserWarning")
def test_fast_csv_reader_reads_windows_line_ends_as_the_same_numbers(tmp_path):
    """A CSV saved on Windows (CRLF line ends, a blank CRLF line inside) gives the fast reader the
    same columns, to the bit, as the file with plain line ends. No warning reaches the user
    (numpy's loadtxt warns of each empty line it is handed)."""
    data = make_synthetic("double", "snow_braking", tests=("longitudinal",), n_per_sweep=30, seed=5)
    path = write_measurements(tmp_path / "m.csv", data)
    lines = path.read_text().splitlines()
    windows = tmp_path / "windows.csv"
    windows.write_bytes(("\r\n".join(lines[:20] + [""] + lines[20:]) + "\r\n").encode())
    plain, crlf = read_csv_arrays(path), read_csv_arrays(windows)
    assert list(plain) == list(crlf)
    for name, values in plain.items():
        np.testing.assert_array_equal(values, crlf[name], err_msg=name)


def test_fast_reader_keeps_the_row_errors(tmp_path):
    data = make_synthetic("double", None, n_per_sweep=20, seed=4)
    path = write_measurements(tmp_path / "m.csv", data)
    lines = path.read_text().splitlines()
    fields = lines[5].split(",")
    fields[5] = "abc"                                      # Fz_N of data row 5
    lines[5] = ",".join(fields)
    lines[8] = lines[8] + ",1"                             # data row 8 (file line 9) has one field too many
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(Exception, match=r"rows \[9\] have a different number of fields"):
        read_measurements(bad)
    del lines[8]
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(Exception, match=r"Fz_N is not a finite number: rows 5\n"):
        read_measurements(bad)


def test_cli_max_samples_quiet_and_reduction_in_json(tmp_path, capsys, monkeypatch):
    data = _lon(n_per_sweep=300)
    path = write_measurements(tmp_path / "m.csv", data)
    assert main(["fit", str(path), "--starts", "1", "--max-samples", "-1"]) == 2
    assert "--max-samples must be >= 0" in capsys.readouterr().err
    # a terminal on stderr shows the bar there; stdout stays pure JSON
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    assert main(["fit", str(path), "--starts", "2", "--max-samples", "600", "--json"]) == 0
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report["reduction"]["fit_samples"] == 600 and report["reduction"]["rows"] == 1800
    assert out.err.lstrip("\r").startswith("fit:") and "/2 " in out.err     # the bar, on stderr
    assert main(["fit", str(path), "--starts", "1", "--max-samples", "600", "--quiet"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and "fitted on 600 of 1800 rows" in out.out


def test_fixed_base_with_a_one_parameter_candidate_on_many_samples():
    # a fit sample count above EXACT_TR_MAX_SAMPLES is the rule for large files; scipy's lsmr branch
    # of "trf" raised IndexError for a single free parameter (--fixed-base + snow_braking.scale)
    data = make_synthetic("double", "snow_braking", tests=("longitudinal", "lateral"), n_per_sweep=300, seed=3)
    base = diagnose(data, "double", starts=1, candidates=["snow_braking"]).base_fit.params
    result = diagnose(data, "double", starts=1, candidates=["snow_braking"], base_params=base, fit_base=False)
    assert list(result.candidates[0]["params"]) == ["snow_braking.scale"]      # the base held
    assert result.candidates[0]["significance"] == "yes"
    # the base held at the optimum fitted without snow braking: the effect alone leaves a residual
    # (CV 2.2x the floor, beyond the 1.5x + 20 % band), so it partly explains and is not named
    assert result.candidates[0]["cv_over_floor"] > 1.2 * 1.5
    assert result.missing_effect is None and result.verdict.startswith("partly explains, a residual remains")
