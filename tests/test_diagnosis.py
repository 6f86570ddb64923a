"""diagnose on synthetic data with a hidden effect: it names what was hidden, and only that."""

import json

import numpy as np
import pytest

from vehsim.analysis.diagnosis import diagnose, signature, sweep_folds
from vehsim.analysis.candidates import BUILTIN_CANDIDATES, Condition
from vehsim.analysis.synthetic import HIDDEN_DEFAULTS, make_synthetic

SEEDS = (1, 2)
# hidden effect -> base model diagnosed (snow_snow is what separates double from single)
HIDDEN = {"snow_snow": "single", "snow_braking": "double", "bulldozing": "double", "digging": "double",
          "offset": "double", "rolling_resistance": "double"}


def synthetic(hidden, seed, **kw):
    # truth is double: with base single, the hidden effect is the snow-snow brush itself
    return make_synthetic("double", None if hidden in (None, "snow_snow") else hidden,
                          tests=("longitudinal", "lateral"), n_per_sweep=50, seed=seed, **kw)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("hidden", list(HIDDEN))
def test_names_the_hidden_effect(hidden, seed):
    data = synthetic(hidden, seed)
    result = diagnose(data, HIDDEN[hidden], starts=2, seed=seed)
    best = result.candidates[0]
    assert best["effect"] == hidden and best["significant"]
    # hidden at a strength no real tire has (bulldozing 250x the thesis's, 120 claw edges per m), the
    # effect explains the data but is refused by name, with the value and the plausible range
    effect = BUILTIN_CANDIDATES[hidden].effect(Condition())
    plausible = getattr(effect, "plausible_bounds", {}) or {}
    outside = [k for k, v in HIDDEN_DEFAULTS[hidden].items()
               if k in plausible and not plausible[k][0] <= v <= plausible[k][1]]
    if outside:
        assert result.missing_effect is None and best["plausibility"] == "no"
        assert result.verdict.startswith(f"no effect named: {hidden} explains only with")
    else:
        assert result.missing_effect == hidden
    # adding the right effect brings the error down to the noise level (within 20 %)
    assert best["rmse_N"] < 1.2 * data.meta["noise_rms_N"]
    assert result.base_fit.rmse_N > 1.3 * data.meta["noise_rms_N"]


@pytest.mark.parametrize("seed", SEEDS)
def test_control_set_gets_nothing_missing(seed):
    data = synthetic(None, seed)
    result = diagnose(data, "double", starts=2, seed=seed)
    assert result.missing_effect is None
    assert result.nothing_missing
    assert not any(c["significant"] for c in result.candidates)
    assert result.verdict.startswith("nothing missing")


@pytest.mark.parametrize("hidden, other", [("snow_braking", "offset"), ("offset", "snow_braking")])
def test_offset_and_snow_braking_separated_when_loads_vary(hidden, other):
    data = make_synthetic("double", hidden, tests=("longitudinal",), loads_N=(2000.0, 4000.0, 6000.0),
                          hidden_params={"offset_x_N": -230.0} if hidden == "offset" else None,
                          n_per_sweep=60, seed=4)
    result = diagnose(data, "double", starts=2)
    assert result.missing_effect == hidden
    assert other not in result.ambiguous_with
    entry = next(e for e in result.separation if other in e["effects"])
    assert entry["separable"]


def test_single_load_cannot_separate_offset_from_snow_braking():
    data = make_synthetic("double", "snow_braking", tests=("longitudinal",), loads_N=(4000.0,),
                          load_oscillation=0.0, n_per_sweep=120, seed=4)
    result = diagnose(data, "double", starts=2)
    assert result.missing_effect in ("snow_braking", "offset", "rolling_resistance")
    involved = {result.missing_effect, *result.ambiguous_with}
    assert {"snow_braking", "offset"} <= involved
    pair = next(e for e in result.separation if set(e["effects"]) & {"offset"} and not e["separable"])
    assert "two or more loads" in pair["suggestion"]


def test_signatures_state_the_physics():
    assert signature(BUILTIN_CANDIDATES["offset"]) == {"longitudinal", "lateral", "asymmetric"}
    sb = signature(BUILTIN_CANDIDATES["snow_braking"])
    assert {"load", "load_shape", "snow", "longitudinal"} <= sb and "slip" not in sb and "lateral" not in sb
    assert "load_shape" not in signature(BUILTIN_CANDIDATES["rolling_resistance"])
    assert signature(BUILTIN_CANDIDATES["bulldozing"]) >= {"lateral", "slip", "load"}


def test_folds_keep_sweeps_whole():
    data = synthetic(None, 1)
    folds, grouping = sweep_folds(data, 5)
    assert grouping == "sweeps"
    sweeps = data.sweep_ids()
    for s in np.unique(sweeps):
        assert np.unique(folds[sweeps == s]).size == 1
    assert np.unique(folds).size == 5


def test_json_report_has_the_documented_keys():
    data = synthetic("snow_braking", 3)
    report = json.loads(json.dumps(diagnose(data, "double", starts=1, candidates=["snow_braking", "offset"]).to_dict()))
    for key in ("base", "base_rmse_N", "candidates", "missing_effect", "structured_residual"):
        assert key in report
    for c in report["candidates"]:
        assert {"effect", "rmse_N", "cv_rmse_N", "params"} <= set(c)
    assert report["candidates"][0]["params"]["snow_braking.scale"] == pytest.approx(4.0, rel=0.1)
    assert report["structured_residual"]["structured"]
