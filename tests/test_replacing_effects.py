"""Effects that replace a built-in law instead of adding a force on top of it (issue 8 item 3).

The example law is ``speed_friction.py``: the rubber-snow brush with a sliding friction that
falls with sliding speed, ``mu_k = mu_0 / (1 + v_s / v_ref)``, declared ``replaces = "rubber_snow"``.
"""

import json
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from vehsim.analysis.diagnosis import diagnose
from vehsim.analysis.fit import fit_model
from vehsim.analysis.ladder import ladder
from vehsim.analysis.synthetic import make_synthetic
from vehsim.cli import main
from vehsim.tires import FunctionEffect, make_tire
from vehsim.tires.params import RUBBER_SNOW

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "src" / "vehsim" / "data" / "examples"
SPEC = f"{EXAMPLES / 'speed_friction.py'}:SpeedFriction"
TRUTH = {"mu_0": 0.36, "v_ref_mps": 8.0}


def _effect_class():
    from vehsim.analysis.candidates import _import_object
    return _import_object(SPEC)


@pytest.fixture(scope="module")
def data():
    return make_synthetic("double", SPEC, hidden_params=TRUTH, tests=("longitudinal", "lateral"),
                          speeds_mps=(3.0, 8.33, 15.0), n_per_sweep=24, seed=31)


# -- the tire interface ------------------------------------------------------------------------------
def test_with_effect_swaps_the_replaced_effect_in_place():
    law = _effect_class()()
    tire = make_tire("double").with_effect(law)
    assert tire.effect_names == ("speed_friction", "snow_snow")
    assert tire.name == "double[rubber_snow->speed_friction]"


def test_without_speed_dependence_the_replacing_law_is_the_thesis_brush():
    # v_ref -> infinity: mu_k = mu_0 everywhere, i.e. the constant-mu brush of Eq. (5.1)-(5.2)
    p = RUBBER_SNOW["nordic"]
    law = _effect_class()(mu_0=p.mu_kinetic, v_ref_mps=1e12, stiffness_x_per_load=p.stiffness_x_per_load,
                          stiffness_y_per_load=p.stiffness_y_per_load)
    s = np.linspace(-0.9, 0.9, 41)
    alpha = np.deg2rad(np.linspace(-15, 15, 41))
    swapped = make_tire("single").with_effect(law)
    np.testing.assert_allclose(swapped.forces(s, alpha, 4000.0, 8.33), make_tire("single").forces(s, alpha, 4000.0, 8.33),
                               atol=1e-6)


def test_friction_falls_with_sliding_speed_in_full_sliding():
    law = make_tire("single").with_effect(_effect_class()(**TRUTH))
    # locked wheel (s = -1): the whole patch slides at the travel speed, |Fx| = mu_k(v) Fz
    Fx_slow, _ = law.forces(-1.0, 0.0, 4000.0, 2.0)
    Fx_fast, _ = law.forces(-1.0, 0.0, 4000.0, 16.0)
    assert Fx_slow == pytest.approx(-0.36 / (1 + 2.0 / 8.0) * 4000.0, rel=1e-9)
    assert Fx_fast == pytest.approx(-0.36 / (1 + 16.0 / 8.0) * 4000.0, rel=1e-9)


def test_replacing_an_effect_the_tire_lacks_is_an_error():
    law = FunctionEffect(lambda kin: (0 * kin.Fz, 0 * kin.Fz), "wet_snow_shear", replaces="snow_snow")
    with pytest.raises(ValueError, match="replaces 'snow_snow', which tire 'single' does not have"):
        make_tire("single").with_effect(law)


def test_an_effect_named_like_a_base_effect_must_declare_replaces():
    law = FunctionEffect(lambda kin: (0 * kin.Fz, 0 * kin.Fz), "rubber_snow")
    with pytest.raises(ValueError, match="declare replaces = 'rubber_snow'"):
        make_tire("double").with_effect(law)


# -- fit, diagnose, ladder ---------------------------------------------------------------------------
def test_fit_refits_the_replacing_law_with_the_rest_of_the_base(data):
    fit = fit_model(data, "double", effects=[SPEC], starts=2)
    assert fit.model == "double[rubber_snow->speed_friction]"
    assert not any(k.startswith("rubber_snow.") for k in fit.params)
    assert fit.params["speed_friction.mu_0"] == pytest.approx(0.36, rel=0.05)
    assert fit.params["speed_friction.v_ref_mps"] == pytest.approx(8.0, rel=0.15)
    assert any(k.startswith("snow_snow.") for k in fit.params)


def test_diagnose_names_the_replacing_law_and_the_error_falls_to_the_noise_floor(data):
    result = diagnose(data, "double", effects=[SPEC], starts=2)
    assert result.missing_effect == "speed_friction"
    best = result.candidates[0]
    assert best["replaces"] == "rubber_snow"
    assert best["model"] == "double[rubber_snow->speed_friction]"
    assert best["f_test_p"] is None              # not nested in the base: judged by CV and BIC
    assert result.base_cv_rmse_N > 3 * result.noise_floor_N
    assert best["cv_rmse_N"] < 1.15 * result.noise_floor_N
    assert "in place of rubber_snow" in result.verdict


def test_without_the_replacing_law_no_builtin_explains_it(data):
    result = diagnose(data, "double", starts=2)
    assert result.missing_effect is None


def test_a_replacing_law_is_not_named_where_the_base_already_fits(data):
    control = make_synthetic("double", tests=("longitudinal", "lateral"), speeds_mps=(3.0, 8.33, 15.0),
                             n_per_sweep=24, seed=32)
    result = diagnose(control, "double", candidates=["offset"], effects=[SPEC], starts=2)
    assert result.missing_effect is None


def test_ladder_step_that_replaces(data):
    result = ladder(data, "double", add=[SPEC], starts=2)
    step = result.steps[1]
    assert step["replaces"] == "rubber_snow" and step["significant"]
    assert "~ rubber_snow->speed_friction" in result.table()


def test_ladder_refuses_to_replace_what_the_base_lacks(data):
    with pytest.raises(ValueError, match="which the base model 'single' does not have"):
        ladder(data, "single", add=[_SnowLaw()])


@dataclass(frozen=True)
class _SnowLaw:
    """A law for the snow-snow brush, which the single model does not have."""

    name: str = "other_snow_snow"
    replaces: ClassVar[str] = "snow_snow"

    def forces(self, kin):
        return 0 * kin.Fz, 0 * kin.Fz


def test_cli_rejects_a_user_effect_named_like_a_base_effect(tmp_path, capsys):
    path = tmp_path / "bad_effect.py"
    path.write_text("import numpy as np\n"
                    "class RubberSnow:\n"
                    "    name = 'rubber_snow'\n"
                    "    def forces(self, kin):\n"
                    "        return np.zeros(kin.shape), np.zeros(kin.shape)\n")
    csv = ROOT / "src" / "vehsim" / "data" / "measurements" / "speed_friction_D7.csv"
    for command in ("diagnose", "fit", "ladder"):
        flag = "--model" if command == "fit" else "--base"
        code = main([command, str(csv), flag, "double", "--effect", f"{path}:RubberSnow"]
                    + (["--add", f"{path}:RubberSnow"] if command == "ladder" else []))
        err = capsys.readouterr().err
        assert code == 2, command
        assert "replaces = 'rubber_snow'" in err and err.count("\n") == 1, (command, err)


def test_cli_diagnose_json_labels_the_swap(capsys):
    csv = ROOT / "src" / "vehsim" / "data" / "measurements" / "speed_friction_D7.csv"
    assert main(["diagnose", str(csv), "--base", "double", "--candidates", "offset", "--effect", SPEC,
                 "--starts", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["missing_effect"] == "speed_friction"
    assert report["candidates"][0]["model"] == "double[rubber_snow->speed_friction]"
