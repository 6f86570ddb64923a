"""docs/tires.md, "Write your own effect": the documented one-function effect runs as written, on both
engines, and is the function shipped as vehsim/data/examples/my_effect.py."""

import re
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from vehsim.maneuvers import make_maneuver
from vehsim.vehicle import simulate

DOC = Path(__file__).resolve().parents[1] / "docs" / "tires.md"


def _blocks():
    text = DOC.read_text()
    section = text[text.index("## Write your own effect"):text.index("## Plausible ranges")]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_documented_function_is_the_shipped_example():
    """Same bytecode and names (docstrings and comments may differ)."""
    doc, shipped = {}, {}
    exec(compile(_blocks()[0], str(DOC), "exec"), doc)           # noqa: S102 - the doc's own code
    path = files("vehsim") / "data" / "examples" / "my_effect.py"
    exec(compile(path.read_text(), str(path), "exec"), shipped)  # noqa: S102
    a, b = doc["viscous_shear"].__code__, shipped["viscous_shear"].__code__
    assert (a.co_code, a.co_names, a.co_varnames) == (b.co_code, b.co_names, b.co_varnames)
    assert doc["viscous_shear"].__defaults__ == shipped["viscous_shear"].__defaults__
    assert doc["ViscousShear"].fit_bounds == shipped["ViscousShear"].fit_bounds


def test_the_documented_effect_runs_on_both_engines_and_they_agree():
    pytest.importorskip("numba")
    scope = {}
    exec(compile(_blocks()[0], str(DOC), "exec"), scope)       # noqa: S102 - the doc's own code
    tire = scope["tire"]
    assert tire.effect_names == ("rubber_snow", "snow_snow", "viscous_shear")
    assert tire.effect("viscous_shear").params == {"mu_v": 0.08, "v_ref_mps": 2.0}
    maneuver = make_maneuver("sine-steer", duration_s=1.5)
    fast = simulate(maneuver, tire=tire, engine="numba", contributions=False)
    ref = simulate(maneuver, tire=tire, engine="numpy", contributions=False)
    assert fast.attrs["engine"] == "numba" and ref.attrs["engine"] == "numpy"
    yaw = ref.states["yaw_rate"]
    n = min(len(yaw), len(fast.states["yaw_rate"]))
    assert np.max(np.abs(yaw)) > 0.05                                        # it steered
    assert np.max(np.abs(fast.states["yaw_rate"][:n] - yaw[:n])) <= 1e-3 * np.max(np.abs(yaw))
    Fx, Fy = tire.components(-0.2, 0.1, 4000.0, 10.0)["viscous_shear"]
    assert float(Fx) < 0 and float(Fy) < 0            # against the sliding velocity: braking slip, positive slip angle


def test_the_documented_dataclass_effect_runs():
    scope = {}
    exec(compile(_blocks()[1], str(DOC), "exec"), scope)       # noqa: S102
    claw = scope["Claw"]()
    assert claw.record()._fields == ("edges_per_m", "depth_m", "strength_N_per_m")
    from vehsim.tires import make_tire
    Fx, _ = make_tire("single").with_effect(claw).components(-0.1, 0.0, 4000.0, 10.0)["claw"]
    assert float(Fx) == pytest.approx(-40.0 * 0.0015 * 2.0e4 * np.tanh(0.1 / 0.9), rel=1e-12)
