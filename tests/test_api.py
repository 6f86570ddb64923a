"""The public API: flat top-level names, documented, cheap to import; ``tire`` vs ``tire_set``."""

import ast
import importlib
import importlib.util
import inspect
import pkgutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import vehsim

ROOT = Path(__file__).resolve().parents[1]
NUMPYDOC_SECTIONS = ("Parameters\n----------", "Returns\n-------")
#: Docstrings in src/vehsim/sweep/ belong to the sweep-store rewrite going on in parallel.
SWEEP_OWNED = {"load_spec"}


def _api_doc():
    spec = importlib.util.spec_from_file_location("api_doc", ROOT / "scripts" / "api_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _public_modules():
    """Every public module of the library (the CLI's command modules are not Python API)."""
    for info in pkgutil.walk_packages(vehsim.__path__, "vehsim."):
        parts = info.name.split(".")[1:]
        if any(p.startswith("_") for p in parts) or parts[0] in ("cli", "commands"):
            continue
        yield importlib.import_module(info.name)


def test_top_level_functions_have_numpydoc_parameters_and_returns():
    for name in vehsim.__all__:
        obj = getattr(vehsim, name)
        if name in SWEEP_OWNED or not callable(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        if inspect.isclass(obj):
            assert doc, f"vehsim.{name} has no docstring"
            continue
        for section in NUMPYDOC_SECTIONS:
            assert section in doc, f"vehsim.{name}'s docstring lacks a numpydoc {section.splitlines()[0]} section"


def test_every_name_in_every_public_all_exists_and_is_documented():
    api_doc = _api_doc()
    undocumented = []
    for module in _public_modules():
        for name in getattr(module, "__all__", ()):
            assert hasattr(module, name), f"{module.__name__}.__all__ names {name!r}, which does not exist"
            if name == "__version__":
                continue
            kind, text = api_doc.describe(module, name)
            if not text and not (kind == "constant" and module.__name__.startswith("vehsim.sweep")):
                undocumented.append(f"{module.__name__}.{name} ({kind})")
    assert not undocumented, ("no docstring (functions, classes) or '#:' comment (constants): "
                              + ", ".join(undocumented))


def test_every_top_level_name_is_the_subpackage_object():
    assert vehsim.simulate is importlib.import_module("vehsim.vehicle").simulate
    assert vehsim.simulate_batch is importlib.import_module("vehsim.vehicle.batch").simulate_batch
    assert vehsim.ladder is importlib.import_module("vehsim.analysis.ladder").ladder
    assert set(vehsim.__all__) <= set(dir(vehsim))
    namespace = {}
    exec("from vehsim import *", namespace)
    assert {n for n in vehsim.__all__} <= set(namespace)
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        vehsim.simulat


def test_import_vehsim_loads_no_numerical_library_until_a_name_is_used():
    code = ("import sys, vehsim; heavy = [m for m in ('numpy', 'scipy', 'numba', 'h5py', 'matplotlib') "
            "if m in sys.modules]; print(heavy); vehsim.make_tire; print('numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]", "True"]


def test_subpackage_imports_existing_code_uses_still_work():
    from vehsim.analysis import fit, ladder                  # the modules, as before
    from vehsim.vehicle import simulate_from_attrs, tire_from_spec, tire_spec  # noqa: F401
    assert inspect.ismodule(fit) and inspect.ismodule(ladder)
    assert importlib.import_module("vehsim.analysis").fit_model is fit.fit_model
    assert importlib.import_module("vehsim.io").save_results is importlib.import_module("vehsim.io.results").save_results


def test_tire_set_picks_the_table_5_1_parameters():
    from vehsim.tires.params import RUBBER_SNOW, SNOW_SNOW
    nordic, european = (vehsim.make_tire("double", tire_set=s) for s in ("nordic", "european"))
    assert nordic.effects[0].params == RUBBER_SNOW["nordic"]
    assert european.effects[0].params == RUBBER_SNOW["european"]
    assert european.effects[1].params == SNOW_SNOW["european"]
    assert vehsim.make_tire("double").effects[0].params == RUBBER_SNOW["nordic"]   # the default set


def test_old_tire_keyword_warns_and_builds_the_same_tire():
    with pytest.warns(DeprecationWarning, match="tire_set='european'"):
        old = vehsim.make_tire("double", tire="european")
    assert old.effects[0].params == vehsim.make_tire("double", tire_set="european").effects[0].params
    with pytest.raises(TypeError, match="pass only tire_set"):
        vehsim.make_tire("double", tire="nordic", tire_set="european")
    with pytest.warns(DeprecationWarning, match="make_synthetic"):
        data = vehsim.make_synthetic("single", tire="european", n_per_sweep=4)
    assert set(data.columns["tire"]) == {"european"}      # the CSV column keeps its name
    with pytest.warns(DeprecationWarning, match="tire_type"):
        vehsim.run_comparison(maneuvers=(), models=(), tire_type="european", progress=False)
    with pytest.raises(TypeError, match="tyre_set"):
        vehsim.make_synthetic("single", tyre_set="nordic")


def test_new_name_raises_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data = vehsim.make_synthetic("single", tire_set="european", n_per_sweep=4)
    assert set(data.columns["tire"]) == {"european"}


def test_example_script_uses_only_top_level_names_and_names_the_hidden_effect():
    script = ROOT / "examples" / "script.py"
    tree = ast.parse(script.read_text())
    imports = [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    assert [(type(i).__name__, [a.name for a in i.names]) for i in imports] == [("Import", ["vehsim"])]
    used = {node.attr for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "vehsim"}
    assert used and used <= set(vehsim.__all__)
    out = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", str(script)], capture_output=True,
                         text=True, check=True, cwd=ROOT).stdout
    # snow_braking_D7.csv is the double model plus a hidden snow braking effect (its README)
    assert "missing effect: snow_braking" in out


def test_measurements_answer_in_and_iterate_their_columns():
    """``"ax_mps2" in test`` and ``for name in data`` (as a pandas DataFrame answers them: ``len``
    counts rows, ``in`` and iteration go over the columns) used to fall back on ``__getitem__(0)``
    and raise KeyError (vehicle tests) or TypeError (rig measurements)."""
    from pathlib import Path

    from vehsim.measurements import read_measurements
    from vehsim.measurements.vehicle_tests import read_vehicle_test

    data = Path(__file__).resolve().parents[1] / "src" / "vehsim" / "data" / "measurements"
    test = read_vehicle_test(data / "vt_brake_25mm.csv").data
    rig = read_measurements(data / "snow_braking_D7.csv")
    for table, present in ((test, "time_s"), (rig, "Fz_N")):
        assert present in table and "no_such_column" not in table and 0 not in table
        assert list(table) == list(table.columns)
        assert len(table) == len(table[present]) != len(list(table))
