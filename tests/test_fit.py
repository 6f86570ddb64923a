"""Fitting recovers known parameters from seeded synthetic data (cf. lmfit's check_fit)."""

import numpy as np
import pytest

from vehsim.analysis.fit import fit_model, noise_floor
from vehsim.analysis.synthetic import make_synthetic
from vehsim.tires import FunctionEffect

TRUTH = {"rubber_snow.mu_kinetic": 0.35, "rubber_snow.stiffness_x_per_load": 11.0,
         "rubber_snow.stiffness_y_per_load": 7.0}


@pytest.fixture(scope="module")
def data():
    return make_synthetic("single", truth_params=TRUTH, tests=("longitudinal", "lateral"), n_per_sweep=60, seed=5)


def test_recovers_truth_within_standard_errors(data):
    fit = fit_model(data, "single", starts=2)
    for k, true in TRUTH.items():
        assert fit.stderr[k] is not None and fit.stderr[k] > 0
        assert abs(fit.params[k] - true) < 4 * fit.stderr[k] + 0.01 * true, k
    # a perfect model leaves the noise: RMSE equals the added noise to a few per cent
    assert fit.rmse_N == pytest.approx(data.meta["noise_rms_N"], rel=0.05)


def test_noise_floor_estimates_the_added_noise(data):
    fit = fit_model(data, "single", starts=1)
    assert noise_floor(fit.residual, data.sweep_ids()) == pytest.approx(data.meta["noise_rms_N"], rel=0.25)


def test_parameter_without_data_is_held_and_reported():
    lon = make_synthetic("single", truth_params=TRUTH, tests=("longitudinal",), n_per_sweep=40, seed=6)
    fit = fit_model(lon, "single", starts=1)
    assert fit.unidentified == ["rubber_snow.stiffness_y_per_load"]
    assert "rubber_snow.stiffness_y_per_load" not in fit.params
    assert fit.params["rubber_snow.mu_kinetic"] == pytest.approx(0.35, rel=0.03)


def test_robust_loss_resists_outliers(data):
    cols = dict(data.columns)
    y = cols["Fx_N"].copy()
    rng = np.random.default_rng(0)
    rows = rng.choice(np.flatnonzero(data.longitudinal & (np.abs(cols["slip_ratio"]) > 0.3)), 12, replace=False)
    y[rows] += 3000.0 * np.sign(cols["slip_ratio"][rows])   # load-cell spikes, all adding to |Fx|
    cols["Fx_N"] = y
    spiky = type(data)(cols, data.report, data.meta)
    plain = fit_model(spiky, "single", starts=1)
    robust = fit_model(spiky, "single", starts=1, loss="soft_l1")
    true = TRUTH["rubber_snow.mu_kinetic"]
    assert abs(robust.params["rubber_snow.mu_kinetic"] - true) < 0.01
    assert abs(plain.params["rubber_snow.mu_kinetic"] - true) > 2 * abs(robust.params["rubber_snow.mu_kinetic"] - true)


def test_user_function_effect_is_fitted():
    def drag(kin, coefficient):
        return -coefficient * kin.Fz, np.zeros(kin.shape)
    effect = FunctionEffect(drag, "drag", {"coefficient": 0.0}, {"coefficient": (0.0, 0.2)})
    truth = FunctionEffect(drag, "drag", {"coefficient": 0.04}, {"coefficient": (0.0, 0.2)})
    d = make_synthetic("single", hidden=truth, tests=("longitudinal",), n_per_sweep=50, seed=8)
    fit = fit_model(d, "single", effects=[effect], starts=1)
    assert fit.params["drag.coefficient"] == pytest.approx(0.04, abs=3 * fit.stderr["drag.coefficient"] + 1e-3)


def test_unknown_parameter_is_a_clear_error(data):
    with pytest.raises(KeyError, match="rubber_snow.mu_kinetic"):
        fit_model(data, "single", parameters=["rubber_snow.mu"])


# -- parameter values given by the user (issue 8 item 7) --------------------------------------------
def _csv():
    from pathlib import Path
    return Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements" / "multi_D7.csv"


@pytest.mark.parametrize("command", ["fit", "diagnose", "residuals"])
def test_misspelt_params_key_is_an_error_with_the_nearest_name(command, capsys):
    from vehsim.cli import main
    flag = "--base" if command == "diagnose" else "--model"
    extra = ["--no-fit"] if command == "residuals" else []
    code = main([command, str(_csv()), flag, "double", "--params", '{"rubber_snow.mu_kinetc": 0.3}'] + extra)
    err = capsys.readouterr().err
    assert code == 2
    assert "unknown parameter 'rubber_snow.mu_kinetc' (did you mean 'rubber_snow.mu_kinetic'?)" in err


def test_out_of_bounds_params_value_is_an_error_naming_the_bounds(capsys):
    from vehsim.cli import main
    for extra in ([], ["--fixed-base"]):
        code = main(["diagnose", str(_csv()), "--base", "double", "--params", '{"rubber_snow.mu_kinetic": 3.0}']
                    + extra)
        err = capsys.readouterr().err
        assert code == 2 and "rubber_snow.mu_kinetic = 3.0 is outside its bounds [0.01, 1.5]" in err, err


def test_parameters_of_an_effect_without_fit_bounds_are_listed_as_held():
    import numpy as np

    from vehsim.analysis.synthetic import make_synthetic
    from vehsim.tires import FunctionEffect

    drag = FunctionEffect(lambda kin, coefficient=0.02: (-coefficient * kin.Fz, np.zeros(kin.shape)), "drag")
    data = make_synthetic("single", n_per_sweep=30, seed=4)
    fit = fit_model(data, "single", effects=[drag], starts=1)
    assert fit.held_no_bounds == {"drag.coefficient": 0.02}
    assert fit.to_dict()["held_no_fit_bounds"] == {"drag.coefficient": 0.02}
    assert not any(k.startswith("drag.") for k in fit.params)
