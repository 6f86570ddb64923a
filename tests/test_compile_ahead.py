"""Compiling a job's structures ahead, a share in a helper process (vehsim.vehicle.compile_ahead).

The helper and the job share nothing but the kernel cache: what the helper compiled must be found
there, and the runs must equal, to the bit, the runs of the same cases compiled in the job.
"""

import numpy as np
import pytest

from vehsim.maneuvers import make_maneuver
from vehsim.tires import make_tire
from vehsim.vehicle import VehicleParams, simulate
from vehsim.vehicle import compile_ahead as ahead
from vehsim.vehicle import compiled

pytest.importorskip("numba")


def _cases():
    # two structures no other test file builds: load transfer on, and relaxation on
    tire = make_tire("single")
    return [(make_maneuver("sine-steer", duration_s=1.0), tire, VehicleParams(load_transfer=True), None),
            (make_maneuver("step-steer", duration_s=2.0), tire, VehicleParams(relaxation_length_m=0.3), None)]


def _states(cases):
    return [simulate(m, tire=t, vehicle=v).states for m, t, v, _ in cases]


def test_the_helper_compiles_its_share_into_the_cache_and_the_runs_are_unchanged(tmp_path, monkeypatch):
    monkeypatch.setenv("VEHSIM_CACHE_DIR", str(tmp_path / "ahead"))
    monkeypatch.setattr(compiled, "_COMPILED", {})
    monkeypatch.setattr(ahead, "_helper_share", lambda missing: 1)      # the split itself is tuned, not tested
    cases = _cases()
    keys = [compiled.structure_key(ahead._system(c)) for c in cases]
    assert all(key and not cached for key, cached in keys)
    report = ahead.compile_ahead(cases)
    assert report["structures"] == report["missing"] == 2 and report["helper"] == 1
    helped = keys[-1][0]                      # the helper takes the last ones
    assert helped not in compiled._COMPILED   # not compiled here ...
    assert compiled.structure_key(ahead._system(cases[-1])) == (helped, True)    # ... but in the cache
    with_helper = _states(cases)

    monkeypatch.setenv("VEHSIM_CACHE_DIR", str(tmp_path / "alone"))
    monkeypatch.setattr(compiled, "_COMPILED", {})
    alone = _states(cases)                    # compiled in this process, as without compile_ahead
    for a, b in zip(with_helper, alone):
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_nothing_missing_starts_no_helper(monkeypatch):
    cases = _cases()[:1]
    for m, t, v, _ in cases:
        simulate(m, tire=t, vehicle=v)        # compiled (or loaded) here: nothing left to do
    monkeypatch.setattr(ahead, "_start_helper", lambda cases: pytest.fail("a helper for nothing"))
    report = ahead.compile_ahead(cases)
    assert report["structures"] == 1 and report["missing"] == report["helper"] == 0


def test_cases_that_do_not_pickle_get_no_helper():
    assert ahead._start_helper([lambda: None]) is None
