"""HDF5 results: units, round trip, re-run from the file's own attributes, atomic writes."""

import h5py
import numpy as np
import pytest
from numpy.testing import assert_allclose

from vehsim.io.results import load_results, rerun, save_results
from vehsim.maneuvers import make_maneuver
from vehsim.tires import FunctionEffect, make_tire
from vehsim.vehicle import VehicleParams, simulate, thesis_braking_road


@pytest.fixture(scope="module")
def braking():
    return simulate(make_maneuver("brake", initial_speed_mps=8.0), tire=make_tire("multi", snow="D1", depth_m=0.03),
                    vehicle=VehicleParams(load_transfer=True), road=thesis_braking_road("D1", 0.03))


def test_round_trip_and_units(tmp_path, braking):
    path = save_results(tmp_path / "run.h5", {"brake/multi": braking})
    with h5py.File(path) as f:
        g = f["runs/brake/multi"]
        assert g["t"].attrs["unit"] == "s"
        assert g["states/vx"].attrs["unit"] == "m/s"
        assert g["wheels/Fx"].attrs["unit"] == "N" and g["wheels/Fx"].shape == (len(braking.t), 4)
        assert g["contributions/snow_braking/Fx"].attrs["unit"] == "N"
        assert all("unit" in g["signals"][k].attrs for k in g["signals"])
    back = load_results(path)["brake/multi"]
    assert_allclose(back.t, braking.t)
    assert_allclose(back.wheels["slip_ratio"], braking.wheels["slip_ratio"])
    assert back.metrics == braking.metrics
    assert list(tmp_path.iterdir()) == [path]          # no temporary file left behind


def test_rerun_from_file_attributes_alone(tmp_path, braking):
    path = save_results(tmp_path / "run.h5", braking)
    again = rerun(path)
    assert_allclose(again.metrics["stopping_distance_m"], braking.metrics["stopping_distance_m"], rtol=1e-9)
    assert again.attrs == braking.attrs


def test_magic_formula_run_reruns_from_its_file(tmp_path):
    """The shipped .tir is a built-in: a Magic Formula run is re-runnable like the brush models."""
    r = simulate(make_maneuver("sine-steer", duration_s=2.0), tire=make_tire("magic_formula"))
    assert r.attrs["tire"]["spec"]["model"] == "magic_formula"
    again = rerun(save_results(tmp_path / "mf.h5", r))
    assert_allclose(again.states["yaw_rate"], r.states["yaw_rate"], rtol=1e-9, atol=1e-12)


def test_custom_tire_saves_but_does_not_rerun(tmp_path):
    tire = make_tire("double").with_effect(FunctionEffect(lambda kin: (-20.0 * np.ones(kin.shape), np.zeros(kin.shape)), "drag"))
    r = simulate(make_maneuver("sine-steer", duration_s=1.0), tire=tire)
    path = save_results(tmp_path / "custom.h5", r)
    with pytest.raises(ValueError, match="custom tire"):
        rerun(path)


def test_failed_write_leaves_no_file(tmp_path, braking):
    with pytest.raises(TypeError):
        save_results(tmp_path / "bad.h5", {"run": braking}, metadata={"x": object()})
    assert list(tmp_path.iterdir()) == []


def test_not_a_results_file(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(ValueError, match="not a vehsim results file"):
        load_results(tmp_path / "other.h5")
