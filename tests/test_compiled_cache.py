"""The kernel cache: user effects from files load from it in later processes, it stays bounded, and a
kernel numba cannot compile falls back to numpy with numba's reason (issue 15, item 5)."""

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from importlib.resources import files
import warnings

import numpy as np
import pytest

pytest.importorskip("numba")

from vehsim.maneuvers import make_maneuver  # noqa: E402
from vehsim.tires import FunctionEffect, KernelEffect, make_tire  # noqa: E402
from vehsim.vehicle import simulate  # noqa: E402
from vehsim.vehicle import compiled as cveh  # noqa: E402

# A user's script: the effect's file loaded without putting it in sys.modules, one short run on the
# compiled engine, and whether numba took the right-hand side from its on-disk cache.
SCRIPT = textwrap.dedent("""
    import importlib.util, json, sys
    spec = importlib.util.spec_from_file_location("users_effect", sys.argv[1])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from vehsim.maneuvers import make_maneuver
    from vehsim.tires import make_tire
    from vehsim.vehicle import simulate, compiled
    result = simulate(make_maneuver("sine-steer", duration_s=1.0), tire=make_tire("single").with_effect(
        module.ViscousShear()), engine="numba", contributions=False)
    (rhs, jac), = compiled._COMPILED.values()
    print(json.dumps({"success": result.success, "engine": result.attrs["engine"],
                      "cache_hits": sum(rhs.stats.cache_hits.values()),
                      "peak": result.metrics["peak_yaw_rate_radps"]}))
""")


def run_script(tmp_path, cache):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    effect = files("vehsim") / "data" / "examples" / "my_effect.py"
    env = dict(os.environ, VEHSIM_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, str(script), str(effect)], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_user_effect_from_a_file_runs_from_the_cache_in_later_processes_and_the_cache_is_pruned(tmp_path):
    cache = tmp_path / "cache"
    kernels = cache / "kernels"
    (kernels / "__pycache__").mkdir(parents=True)
    # a full cache of old entries, each with numba files: the new entry's write prunes them
    for k in range(cveh.CACHE_ENTRIES + 5):
        old = kernels / f"vehsim_rhs_old{k:03d}.py"
        old.write_text("# old\n")
        (kernels / "__pycache__" / f"vehsim_rhs_old{k:03d}.rhs-1.py311.nbi").write_text("")
        os.utime(old, ns=(10**18 + k, 10**18 + k))
    runs = [run_script(tmp_path, cache) for _ in range(3)]
    assert all(r["success"] and r["engine"] == "numba" for r in runs)
    assert runs[0]["cache_hits"] == 0 and runs[1]["cache_hits"] > 0 and runs[2]["cache_hits"] > 0
    assert runs[1]["peak"] == runs[0]["peak"] == runs[2]["peak"]
    modules = sorted(p.name for p in kernels.glob("vehsim_rhs_*.py"))
    assert len(modules) == cveh.CACHE_ENTRIES
    # the oldest went, with their numba files; the new one stays
    assert "vehsim_rhs_old000.py" not in modules and not any((kernels / "__pycache__").glob("vehsim_rhs_old000.*"))
    assert any(not m.startswith("vehsim_rhs_old") for m in modules)


def test_prune_cache_keeps_the_most_recently_used(tmp_path):
    (tmp_path / "__pycache__").mkdir()
    for k, stamp in enumerate((3, 1, 2, 5, 4)):
        path = tmp_path / f"vehsim_rhs_k{k}.py"
        path.write_text("")
        (tmp_path / "__pycache__" / f"vehsim_rhs_k{k}.jac-2.py311.1.nbc").write_text("")
        os.utime(path, ns=(stamp * 10**9, stamp * 10**9))
    assert sorted(cveh.prune_cache(tmp_path, keep=2)) == ["k0", "k1", "k2"]
    assert sorted(p.name for p in tmp_path.glob("*.py")) == ["vehsim_rhs_k3.py", "vehsim_rhs_k4.py"]
    assert sorted(p.name.split(".")[0] for p in (tmp_path / "__pycache__").iterdir()) == ["vehsim_rhs_k3",
                                                                                          "vehsim_rhs_k4"]


# -- a kernel numba cannot type -------------------------------------------------------------------------
_TABLE = {"gain": 0.02}      # a global dict: numba cannot type it, numpy reads it fine


def untypable(kin, gain=1.0):
    """A small drag ``-g Fz`` whose gain comes from a global dict (numba: untyped global)."""
    force = -_TABLE["gain"] * gain * kin.Fz
    return force, 0.0 * force


@dataclass(frozen=True)
class Untypable(KernelEffect):
    """The same law as a KernelEffect class (its field is the record)."""

    gain: float = 1.0
    name: str = "untypable"

    def kernel(kin, p):
        force = -_TABLE["gain"] * p.gain * kin.Fz
        return force, 0.0 * force


@pytest.mark.parametrize("effect", [FunctionEffect(untypable), Untypable()], ids=["FunctionEffect", "KernelEffect"])
def test_a_kernel_numba_cannot_type_falls_back_to_numpy_naming_the_reason(effect):
    tire = make_tire("single").with_effect(effect)
    maneuver = make_maneuver("sine-steer", duration_s=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        auto = simulate(maneuver, tire=tire, engine="auto", contributions=False)
    assert auto.success and auto.attrs["engine"] == "numpy"
    note = auto.attrs["engine_note"]
    assert "numba cannot compile" in note and ("_TABLE" in note or "untypable" in note), note
    assert any(isinstance(w.message, cveh.EngineFallbackWarning) and str(w.message).endswith(note) for w in caught)
    numpy = simulate(maneuver, tire=tire, engine="numpy", contributions=False)
    np.testing.assert_array_equal(auto.states["yaw_rate"], numpy.states["yaw_rate"])
    with pytest.raises(ValueError, match=r"engine='numba' cannot compile this case: .*numba cannot compile"):
        simulate(maneuver, tire=tire, engine="numba", contributions=False)
