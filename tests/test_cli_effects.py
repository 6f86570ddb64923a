"""``--effect FILE.py:NAME`` on the manoeuvre commands and ``vehsim compare`` (issue 18 item 4).

The example effect is my_effect.py's ViscousShear: a force against the sliding velocity, so the car
has more grip with it: a higher peak lateral acceleration in the sine steer, a shorter stop.
"""

import json
from pathlib import Path

import pytest

from vehsim.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "examples"
VISCOUS = f"{EXAMPLES / 'my_effect.py'}:ViscousShear"
SPEED_FRICTION = f"{EXAMPLES / 'speed_friction.py'}:SpeedFriction"


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_sine_steer_with_a_user_effect_runs_compiled_and_has_more_grip(capsys):
    base = _json(capsys, ["sine-steer", "--duration", "3", "--json"])
    with_effect = _json(capsys, ["sine-steer", "--duration", "3", "--json", "--effect", VISCOUS])
    assert with_effect["tire"] == "multi+viscous_shear" and base["tire"] == "multi"
    assert with_effect["engine"] == "numba"
    # mu_v = 0.05 of extra sliding resistance: the peak lateral acceleration rises, by a few percent
    ratio = with_effect["peak_lateral_accel_mps2"] / base["peak_lateral_accel_mps2"]
    assert 1.01 < ratio < 1.25


def test_a_replacing_effect_takes_the_place_of_the_brush(capsys):
    out = _json(capsys, ["brake", "--model", "single", "--json", "--duration", "3",
                         "--effect", SPEED_FRICTION])
    assert out["tire"] == "single[rubber_snow->speed_friction]" and out["success"]


def test_compare_with_a_user_effect_stops_shorter(capsys, tmp_path):
    argv = ["compare", "--maneuvers", "brake", "--models", "single", "--no-plots", "--no-progress", "--json"]
    base = _json(capsys, argv + ["--out", str(tmp_path / "a")])
    with_effect = _json(capsys, argv + ["--out", str(tmp_path / "b"), "--effect", VISCOUS])
    assert with_effect[0]["stopping_distance_m"] < 0.99 * base[0]["stopping_distance_m"]


@pytest.mark.parametrize("argv, message", [
    (["sine-steer", "--effect", f"{EXAMPLES / 'my_effect.py'}:Nope"], "has no 'Nope'"),
    (["sine-steer", "--effect", "no_such_file.py:X"], "does not exist"),
    (["sine-steer", "--effect", "my_effect"], "must be FILE.py:NAME"),
    (["sine-steer", "--model", "asphalt", "--effect", SPEED_FRICTION], "replaces 'rubber_snow'"),
    (["compare", "--models", "asphalt", "--no-plots", "--effect", SPEED_FRICTION], "replaces 'rubber_snow'"),
])
def test_a_bad_effect_exits_2_with_one_line(capsys, tmp_path, argv, message):
    if argv[0] == "compare":
        argv = argv + ["--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vehsim: error:") and message in err
