"""A user's own effect, from a file: no built-in explains it, theirs does (docs/diagnosis.md)."""

import json
from pathlib import Path

import pytest

from vehsim.analysis.candidates import load_user_effect
from vehsim.analysis.diagnosis import diagnose
from vehsim.analysis.synthetic import make_synthetic
from vehsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
SPEC = f"{ROOT / 'src' / 'vehsim' / 'data' / 'examples' / 'my_effect.py'}:ViscousShear"
DATA = ROOT / "src" / "vehsim" / "data" / "measurements"


@pytest.fixture(scope="module")
def data():
    return make_synthetic("double", SPEC, hidden_params={"mu_v": 0.08, "v_ref_mps": 2.0},
                          tests=("longitudinal", "lateral"), speeds_mps=(3.0, 8.33, 15.0), n_per_sweep=30, seed=21)


def test_no_builtin_explains_a_speed_dependent_effect(data):
    result = diagnose(data, "double", starts=2)
    assert result.missing_effect is None
    assert not result.nothing_missing
    assert result.structured_residual["structured"]
    assert "speed" in result.structured_residual["summary"]


def test_the_user_effect_explains_it_to_the_noise_level(data):
    result = diagnose(data, "double", effects=[SPEC], starts=2)
    assert result.missing_effect == "viscous_shear"
    best = result.candidates[0]
    assert best["rmse_N"] < 1.2 * data.meta["noise_rms_N"]
    assert best["params"]["viscous_shear.mu_v"] == pytest.approx(0.08, rel=0.15)


def test_user_effect_loaded_from_a_module_path(tmp_path, monkeypatch):
    (tmp_path / "my_pkg_effects.py").write_text(
        "import numpy as np\n"
        "from vehsim.tires import FunctionEffect\n"
        "def _drag(kin, c):\n    return -c * kin.Fz, np.zeros(kin.shape)\n"
        "DRAG = FunctionEffect(_drag, 'drag', {'c': 0.0}, {'c': (0.0, 0.1)})\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cand = load_user_effect("my_pkg_effects:DRAG")
    assert cand.name == "drag" and cand.effect(None).fit_bounds == {"c": (0.0, 0.1)}
    with pytest.raises(ValueError, match="has no 'NOPE'"):
        load_user_effect("my_pkg_effects:NOPE")
    with pytest.raises(FileNotFoundError):
        load_user_effect(str(tmp_path / "missing.py") + ":X")


def test_cli_walkthrough_on_the_shipped_example(capsys):
    assert main(["diagnose", str(DATA / "viscous_shear_D7.csv"), "--base", "double", "--starts", "1",
                 "--json"]) == 0
    without = json.loads(capsys.readouterr().out)
    assert without["missing_effect"] is None
    assert main(["diagnose", str(DATA / "viscous_shear_D7.csv"), "--base", "double", "--starts", "1",
                 "--effect", SPEC, "--json"]) == 0
    with_effect = json.loads(capsys.readouterr().out)
    assert with_effect["missing_effect"] == "viscous_shear"
    assert with_effect["candidates"][0]["rmse_N"] < 0.6 * with_effect["base_rmse_N"]


def test_cli_reports_bad_columns_with_exit_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("test,tire,snow,snow_depth_m,vx_mps,Fz,slip_ratio,slip_angle_deg,Fx_N,Fy_N\n"
                   "longitudinal,nordic,D7,0.025,8,4000,-0.1,0,-900,0\n")
    assert main(["fit", str(bad)]) == 2
    assert "did you mean 'Fz'?" in capsys.readouterr().err


def test_example_data_command_copies_a_working_walkthrough(tmp_path, capsys):
    """`vehsim example-data` gives the files of the user-guide walkthrough, usable as they are."""
    from vehsim.cli import main
    from vehsim.measurements import read_measurements

    out = tmp_path / "walk"
    assert main(["example-data", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"viscous_shear_D7.csv", "snow_braking_D7.csv", "multi_D7.csv", "my_effect.py", "README.md"} <= names
    data = read_measurements(out / "viscous_shear_D7.csv")
    assert len(data) == 720
    from vehsim.analysis.candidates import _import_object
    effect = _import_object(f"{out / 'my_effect.py'}:ViscousShear")()
    assert effect.name == "viscous_shear" and "mu_v" in effect.fit_bounds
