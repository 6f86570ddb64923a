"""`vehsim import`: TTC and TYDEX files made from synthetic data come back as the original data."""

import numpy as np
import pytest

from vehsim.analysis.synthetic import make_synthetic
from vehsim.cli import main
from vehsim.measurements import MeasurementError, read_measurements
from vehsim.measurements.profiles import UNITS, load_profile, unit_factor

SETS = ["--set", "tire=nordic", "--set", "snow=D7", "--set", "snow_depth_m=0.025"]


@pytest.fixture(scope="module")
def original():
    return make_synthetic("single", tests=("lateral", "longitudinal"), n_per_sweep=30, seed=7)


def sae_kappa(s):
    """Eq. (4.3) slip -> SAE slip ratio kappa: R_e w = V (1 + kappa) = V / (1 - s) in traction."""
    return np.where(s > 0, s / (1.0 - np.where(s > 0, s, 0.0)), s)


def write_ttc(path, data, standstill=3, rename=None, units=None):
    """A TTC-style file: SAE J670 signs (FZ < 0, FY and SA reversed), V in kph, SL = kappa, plus
    channels vehsim does not use and a few standstill rows before the data."""
    c = data.columns
    n = len(data)
    channels = {
        "ET": (np.arange(n + standstill) * 0.01, "s"),
        "V": (np.r_[np.zeros(standstill), c["vx_mps"] * 3.6], "kph"),
        "SA": (np.r_[np.zeros(standstill), -c["slip_angle_deg"]], "deg"),
        "IA": (np.zeros(n + standstill), "deg"),
        "SL": (np.r_[np.zeros(standstill), sae_kappa(c["slip_ratio"])], "-"),
        "FX": (np.r_[np.zeros(standstill), c["Fx_N"]], "N"),
        "FY": (np.r_[np.zeros(standstill), -c["Fy_N"]], "N"),
        "FZ": (np.r_[np.full(standstill, -c["Fz_N"][0]), -c["Fz_N"]], "N"),
        "P": (np.full(n + standstill, 82.7), "kPa"),
    }
    for old, new in (rename or {}).items():
        channels[new] = channels.pop(old)
    for name, unit in (units or {}).items():
        channels[name] = (channels[name][0], unit)
    lines = ["Run 12: synthetic snow test (TTC layout)", "\t".join(channels), "\t".join(u for _, u in channels.values())]
    lines += ["\t".join(f"{v:.12g}" for v in row) for row in zip(*[v for v, _ in channels.values()])]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_tydex(path, data):
    """A TYDEX 1.3 file in the W-axis system (ISO signs): LONGSLIP in %, FZW stored in 0.1 N with
    conversion factor 0.1, speed in km/h."""
    c = data.columns
    n = len(data)
    channels = [("MEASNUMB", "Measurement point number", "-", 1, np.arange(1, n + 1)),
                ("RUNTIME", "Running time", "s", 1, np.arange(n) * 0.02),
                ("LONGVEL", "Longitudinal velocity", "km/h", 1, c["vx_mps"] * 3.6),
                ("SLIPANGL", "Slip angle", "deg", 1, c["slip_angle_deg"]),
                ("LONGSLIP", "Longitudinal slip", "%", 1, 100 * sae_kappa(c["slip_ratio"])),
                ("FX", "Longitudinal force", "N", 1, c["Fx_N"]),
                ("FYW", "Lateral force W-axis", "N", 1, c["Fy_N"]),
                ("FZW", "Vertical force W-axis", "N", 0.1, c["Fz_N"] / 0.1)]
    lines = ["**HEADER", "RELEASE   Release of TYDEX-Format                  1.3",
             "MEASID    Measurement id                           synthetic-1", "**COMMENTS",
             "synthetic snow measurement for vehsim's tests", "**CONSTANTS",
             "NOMPRES   Nominal inflation pressure      kPa      220", "**MEASURCHANNELS",
             "! name   description   unit   factor"]
    lines += [f"{name:<10}{desc:<30}{unit:<10}{factor:g}" for name, desc, unit, factor, _ in channels]
    lines += ["**MEASURDATA"]
    lines += [" ".join(f"{v:.12g}" for v in row) for row in zip(*[v for *_, v in channels])]
    lines += ["**END"]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_equal_to(back, original, rtol=1e-8):   # vehsim writes 9 significant digits
    for name in ("test", "tire", "snow"):
        assert list(back[name]) == list(original[name])
    for name in ("snow_depth_m", "vx_mps", "Fz_N", "slip_ratio", "slip_angle_deg", "Fx_N", "Fy_N", "sweep"):
        np.testing.assert_allclose(back[name], original[name], rtol=rtol, atol=1e-9, err_msg=name)


def test_unit_table():
    assert unit_factor("kph", "speed")[1] * 100 == pytest.approx(27.7777778)
    assert unit_factor("mph", "speed")[1] == pytest.approx(1609.344 / 3600)
    assert unit_factor("lbf", "force")[1] == pytest.approx(0.45359237 * 9.80665)
    assert unit_factor("[kN]", "force")[1] == 1000
    assert unit_factor("rad", "angle")[1] == pytest.approx(57.29577951)
    assert unit_factor("%", "slip")[1] == 0.01
    with pytest.raises(MeasurementError, match="known speed units: " + ", ".join(UNITS["speed"])):
        unit_factor("furlong/fortnight", "speed")


def test_tydex_import_applies_the_conversion_factor(tmp_path, original, capsys):
    src = write_tydex(tmp_path / "run.tdx", original)
    out = tmp_path / "run.csv"
    assert main(["import", str(src), "--profile", "tydex", *SETS, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "FZW: TYDEX conversion factor 0.1 applied" in printed and "LONGSLIP: % -> 1 (/100)" in printed
    back = read_measurements(out)
    assert_equal_to(back, original)
    assert "NOMPRES" in back.extra_columns and np.all(back["NOMPRES"] == 220)


def test_set_test_that_agrees_with_the_inputs_is_accepted(tmp_path, original):
    lateral = original.select(test="lateral")
    src = write_ttc(tmp_path / "lat.dat", lateral, standstill=0)
    out = tmp_path / "lat.csv"
    assert main(["import", str(src), "--profile", "ttc", *SETS, "--set", "test=lateral", "--out", str(out)]) == 0
    assert set(read_measurements(out)["test"]) == {"lateral"}


def test_import_errors_name_the_fix(tmp_path, original, capsys):
    src = write_ttc(tmp_path / "a.dat", original, rename={"FZ": "FZZ"})
    assert main(["import", str(src), "--profile", "ttc", *SETS, "--out", str(tmp_path / "a.csv")]) == 2
    assert "channel 'FZ' for Fz_N is not in the file (did you mean 'FZZ'?)" in capsys.readouterr().err
    src = write_ttc(tmp_path / "b.dat", original, units={"V": "furlong/h"})
    assert main(["import", str(src), "--profile", "ttc", *SETS, "--out", str(tmp_path / "b.csv")]) == 2
    assert "unknown speed unit 'furlong/h'; known speed units: m/s" in capsys.readouterr().err
    src = write_ttc(tmp_path / "c.dat", original)
    assert main(["import", str(src), "--profile", "ttc", "--set", "snow=D7", "--set", "snow_depth_m=0.025",
                 "--out", str(tmp_path / "c.csv")]) == 2
    assert "pass --set tire=nordic" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.csv"))


def test_user_profile_is_validated(tmp_path):
    bad = tmp_path / "rig.toml"
    bad.write_text('[profile]\nlayout = "csv"\n[chanels]\nFz_N = "Fz"\n')
    with pytest.raises(MeasurementError, match=r"unknown key 'chanels'.*did you mean 'channels'"):
        load_profile(bad)
    bad.write_text('[profile]\nlayout = "csv"\nconvention = "SAE"\n')
    with pytest.raises(MeasurementError, match=r"did you mean 'sae'"):
        load_profile(bad)
    bad.write_text('[profile]\nlayout = "csv"\n[channels]\nFz_N = {channel = "Fz", unit = "meganewton"}\n')
    with pytest.raises(MeasurementError, match="known force units: N, kN, lbf"):
        load_profile(bad)


def test_the_profile_in_docs_import_md_loads(tmp_path):
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "import.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "rig.toml").write_text(block)
    profile = load_profile(tmp_path / "rig.toml")
    assert profile.layout == "csv" and profile.delimiter == ";" and profile.channels["Fz_N"].unit == "kN"
    assert profile.set == {"tire": "nordic", "snow": "D7", "snow_depth_m": "0.025"}


def test_csv_layout_with_the_docs_profile(tmp_path, original):
    """kN, rad, %, km/h and a sweep channel, ISO signs (only kappa differs from vehsim)."""
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "import.md").read_text()
    (tmp_path / "rig.toml").write_text(text.split("```toml\n", 1)[1].split("```", 1)[0])
    c = original.columns
    cols = {"run": c["sweep"], "t": np.arange(len(original)) * 0.01, "v_kmh": c["vx_mps"] * 3.6,
            "alpha": np.deg2rad(c["slip_angle_deg"]), "kappa": 100 * sae_kappa(c["slip_ratio"]),
            "Fx": c["Fx_N"] / 1e3, "Fy": c["Fy_N"] / 1e3, "Fz": c["Fz_N"] / 1e3}
    lines = [";".join(cols)] + [";".join(repr(float(v)) for v in row) for row in zip(*cols.values())]
    (tmp_path / "rig.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    assert main(["import", str(tmp_path / "rig.csv"), "--profile", str(tmp_path / "rig.toml"), "--out", str(out)]) == 0
    assert_equal_to(read_measurements(out), original)
