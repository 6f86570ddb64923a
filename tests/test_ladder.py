"""The ladder: adding the right effects one at a time takes the error down to the noise."""

import json

import pytest

from vehsim.analysis.ladder import ladder
from vehsim.analysis.synthetic import make_synthetic
from vehsim.cli import main


@pytest.fixture(scope="module")
def data():
    # the thesis's multi model with snow braking large enough to matter on the rig
    return make_synthetic("multi", tests=("longitudinal", "lateral"), n_per_sweep=50, seed=9,
                          truth_params={"snow_braking.scale": 4.0, "bulldozing.scale": 250.0})


def test_given_order_single_double_multi(data):
    result = ladder(data, "single", add="snow_snow,snow_braking,bulldozing,digging", starts=2)
    assert [s["added"] for s in result.steps] == [None, "snow_snow", "snow_braking", "bulldozing", "digging"]
    cv = [s["cv_rmse_N"] for s in result.steps]
    assert all(b < a for a, b in zip(cv, cv[1:]))             # every true effect lowers the held-out error
    # each true step is clearly significant by the diagnosis's rules with their margins (none borderline)
    assert all(s["significant"] and s["significance"] == "yes" and not s["not_significant_because"]
               for s in result.steps[1:])
    assert result.steps[-1]["rmse_N"] < 1.2 * data.meta["noise_rms_N"]
    assert result.steps[0]["rmse_N"] > 2 * data.meta["noise_rms_N"]


def test_greedy_stops_when_nothing_helps(data):
    result = ladder(data, "double", starts=1)
    added = [s["added"] for s in result.steps[1:]]
    assert set(added) == {"snow_braking", "bulldozing", "digging"}
    assert result.stopped and "no remaining effect" in result.stopped
    assert result.steps[-1]["rmse_N"] < 1.2 * data.meta["noise_rms_N"]


def test_plot_and_cli(data, tmp_path, capsys):
    from vehsim.measurements import write_measurements
    path = write_measurements(tmp_path / "m.csv", data)
    fig = tmp_path / "ladder.png"
    assert main(["ladder", str(path), "--base", "single", "--add", "snow_snow,digging", "--starts", "1",
                 "--plot", str(fig), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["added"] for s in out["steps"]] == [None, "snow_snow", "digging"]
    assert fig.stat().st_size > 10_000
