"""Every docstring example in src/vehsim runs and prints what it shows (doctest), and the package's
own usage example names only things that exist."""

import dataclasses
import doctest
import importlib
import re
from pathlib import Path

import pytest

import vehsim

SRC = Path(__file__).resolve().parents[1] / "src"


def _module(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


#: Modules with at least one example (shipped example effects under data/ are files, not API).
MODULES = sorted(_module(p) for p in (SRC / "vehsim").rglob("*.py")
                 if ">>>" in p.read_text() and "data" not in p.relative_to(SRC / "vehsim").parts[:1])


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)              # an example that writes a file writes it here
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(module, name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (output above)"


def test_the_examples_are_found():
    assert len(MODULES) >= 15 and "vehsim.units" in MODULES and "vehsim.vehicle" in MODULES


def test_the_package_example_uses_existing_names():
    """The ``::`` example of ``vehsim/__init__.py`` (not run: it reads a file) names real API."""
    example = vehsim.__doc__
    for name in re.findall(r"vehsim\.(\w+)\(", example):
        assert hasattr(vehsim, name), name
    from vehsim.analysis.diagnosis import Diagnosis
    for attribute in re.findall(r"diagnose\([^)]*\)\.(\w+)", example):
        assert attribute in {f.name for f in dataclasses.fields(Diagnosis)} or hasattr(Diagnosis, attribute), attribute
