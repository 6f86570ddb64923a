"""The shipped example data are what `scripts/make_example_data.py` writes from today's code.

The provenance of `src/vehsim/data/measurements/`: a fresh write of every shipped file must equal
the committed one within the script's ``CHECK_TOLERANCE`` (1e-3 noise units of each column: the
rig file's noise RMS for forces, the sensor noise for vehicle signals). Bit identity is not
asked: across engines and integrators the vehicle truths (integrated at rtol 1e-8) differ by up
to 4.2e-5 noise units, and another machine's libm may differ in the last digits. The committed
files of before the rewrite (LSODA at rtol 1e-5, the old D7 plate curve) were 0.02-4.6 noise
units away, so the check can fail.
"""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("make_example_data", ROOT / "scripts" / "make_example_data.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fresh(script, tmp_path_factory):
    out = tmp_path_factory.mktemp("examples")
    script.write_examples(out)
    return out


def test_every_shipped_example_is_what_the_script_writes(script, fresh):
    shipped = sorted(p.name for p in script.OUT.iterdir() if p.suffix == ".csv")
    assert shipped == sorted(script.ALL_FILES), "a shipped file the script does not write (or the reverse)"
    differences = {n: script.difference(fresh / n, script.OUT / n) for n in script.ALL_FILES}
    stale = {n: d for n, d in differences.items() if not d <= script.CHECK_TOLERANCE}
    assert not stale, (f"shipped files differ from a fresh write (noise units): {stale}; "
                       "run: python scripts/make_example_data.py")
    assert (fresh / "README.md").read_text() == (script.OUT / "README.md").read_text()


def test_the_comparison_sees_a_hundredth_of_the_noise(script, fresh, tmp_path):
    """A change of 0.01 sensor-noise units in one sample of one signal is reported as 0.01."""
    name = "vt_brake_25mm.csv"
    lines = (fresh / name).read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    column = lines[header].split(",").index("speed_mps")
    row = lines[header + 100].split(",")
    row[column] = repr(float(row[column]) + 0.01 * script.SENSOR_NOISE["speed_mps"])
    lines[header + 100] = ",".join(row)
    (tmp_path / name).write_text("\n".join(lines) + "\n")
    assert script.difference(tmp_path / name, fresh / name) == pytest.approx(0.01, rel=1e-6)
    lines[header + 100] = lines[header + 100].replace(row[0], repr(float(row[0]) + 0.5), 1)
    (tmp_path / name).write_text("\n".join(lines) + "\n")
    assert script.difference(tmp_path / name, fresh / name) > 10     # time is compared in sample steps


def test_a_failed_write_leaves_the_folder_as_it_was(script, tmp_path, monkeypatch):
    out = tmp_path / "measurements"
    out.mkdir()
    (out / "snow_braking_D7.csv").write_text("old\n")

    def fail(*args, **kwargs):
        raise RuntimeError("simulated failure")
    monkeypatch.setattr(script, "write_vehicle_test_set", fail)
    with pytest.raises(RuntimeError, match="simulated failure"):
        script.replace_examples(out)
    assert (out / "snow_braking_D7.csv").read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["measurements"]     # no staging folder left
    assert [p.name for p in out.iterdir()] == ["snow_braking_D7.csv"]
