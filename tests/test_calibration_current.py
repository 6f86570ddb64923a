"""The stored calibrations were made with the code's physics.

Every calibration JSON under docs/figures (a file with ``summary`` and ``cases``) either carries the
probe of the physics and rules it was made with (``physics``, ``benchmarks/calibration_probe.py``)
and that probe matches the code's, or is listed in :data:`HISTORICAL` as a past round's record.
A physics change that moves a stored calibration's numbers (a snow curve, a tire law, a threshold
of the rules) fails here with what moved and the command that re-makes the calibration, instead of
leaving the docs' figures stale. The comparison itself is tested on probes perturbed here: it
reports a moved force, a changed constant and a missing entry, and not a rounding-size wiggle.
"""

import copy
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
FIGURES = ROOT / "docs" / "figures"
sys.path.insert(0, str(BENCH))

import calibration_probe as CP  # noqa: E402  (benchmarks/ on sys.path)

#: Calibration JSONs kept as the record of a past round (made before a calibration carried its probe),
#: with where the docs say so: not checked against today's physics. A JSON that is neither probed nor
#: listed here fails :func:`test_every_calibration_is_probed_or_a_listed_record`.
HISTORICAL = {
    "vehicle_calibration.json": "docs/vehicle-diagnosis.md, 'Full mode (base fitted, the defaults, partial)': "
                                "16 cases, issue 14 round 3's code",
    "vehicle_calibration_full_cases.json": "docs/vehicle-diagnosis.md, 'Re-run in full mode with the block z': "
                                           "6 cases, round 4's code",
}
#: Where the docs describe each calibration script's results.
DOCS = {"diagnosis_calibration.py": "docs/diagnosis.md, 'Calibration'",
        "vehicle_calibration.py": "docs/vehicle-diagnosis.md, 'Calibration on the independent car'"}


def _calibrations() -> dict:
    """``{file name: {"physics", "command", "figure"}}`` of the calibration JSONs under docs/figures."""
    out = {}
    for path in sorted(FIGURES.glob("*.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict) and "summary" in data and "cases" in data:
            out[path.name] = {k: data.get(k) for k in ("physics", "command", "figure")}
    return out


CALIBRATIONS = _calibrations()
PROBED = sorted(name for name, c in CALIBRATIONS.items() if c["physics"] is not None)


@pytest.fixture(scope="module")
def current():
    return CP.probe()


def test_every_calibration_is_probed_or_a_listed_record():
    assert CALIBRATIONS, f"no calibration JSON (with 'summary' and 'cases') found under {FIGURES}"
    for name, c in CALIBRATIONS.items():
        probed = c["physics"] is not None
        assert probed or name in HISTORICAL, (
            f"docs/figures/{name} is a calibration (it has 'summary' and 'cases') without a physics probe and is not "
            f"listed in HISTORICAL of {Path(__file__).name}: re-make it with its script (benchmarks/"
            f"diagnosis_calibration.py or vehicle_calibration.py write the probe), or, if the docs describe it as a "
            f"past round's record, add it to HISTORICAL with the round")
        assert not (probed and name in HISTORICAL), (
            f"docs/figures/{name} carries a physics probe: take it out of HISTORICAL, the test checks it now")
    for name in HISTORICAL:
        assert name in CALIBRATIONS, f"HISTORICAL lists docs/figures/{name}, which is not a calibration JSON there"


@pytest.mark.parametrize("name", PROBED)
def test_calibration_was_made_with_the_code_s_physics(name, current):
    c = CALIBRATIONS[name]
    differences = CP.compare(c["physics"], current)
    if not differences:
        return
    command = c["command"] or "(no command recorded: see the docs)"
    script = next((s for s in DOCS if c["command"] and s in c["command"]), None)
    shown = differences[:25] + ([f"... and {len(differences) - 25} more"] if len(differences) > 25 else [])
    pytest.fail(
        f"docs/figures/{name} was made with other physics or rules than the code's "
        f"({len(differences)} difference(s), stored -> current):\n  - " + "\n  - ".join(shown) +
        f"\nIts verdicts may no longer be the code's. Re-run the calibration from the repository root,\n"
        f"    nice -n 10 {command}\n"
        f"then commit the new docs/figures/{name} and its figure ({c['figure'] or 'see the command'}), and update "
        f"the figures the docs quote from it ({DOCS.get(script, 'the calibration section of the docs')}).",
        pytrace=False)


# -- the comparison ---------------------------------------------------------------------------------
def _scaled(value, factor):
    """``value`` (a probe's section) with every float multiplied by ``factor``."""
    if isinstance(value, dict):
        return {k: _scaled(v, factor) for k, v in value.items()}
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    if isinstance(value, float):
        return value * factor
    return value


SNOW_BRAKING = "multi.snow_braking (nordic, D7, 25 mm)"


def test_probe_is_deterministic_small_and_survives_json(current):
    again = json.loads(json.dumps(CP.probe()))
    assert CP.compare(current, again) == []
    assert CP.compare(current, again, tol=0.0) == [], "two probes in one process differ: something is not deterministic"
    assert len(json.dumps(current)) < 80_000
    assert set(current["tire_forces"]) >= {"single (nordic, D7, 25 mm)", "double (nordic, D7, 25 mm)",
                                           "multi (nordic, D7, 10 mm)", SNOW_BRAKING,
                                           "candidate.rolling_resistance (nordic, D7, 25 mm)"}


def test_a_rounding_wiggle_is_not_reported(current):
    wiggled = copy.deepcopy(current)
    for key in ("tire_forces", "vehicle_rhs", "constants", "generator"):
        wiggled[key] = _scaled(current[key], 1 + 1e-13)
    assert CP.compare(current, wiggled) == []
    # and just above the tolerance it is, entry by entry
    moved = copy.deepcopy(current)
    moved["tire_forces"] = _scaled(current["tire_forces"], 1 + 1e-8)
    assert len(CP.compare(current, moved)) == sum(
        any(abs(v) > CP.SCALE_FLOOR for v in values) for entry in current["tire_forces"].values()
        for values in entry.values())


def test_a_moved_tire_force_is_reported(current):
    moved = copy.deepcopy(current)
    point = [list(p) for p in CP.TIRE_POINTS].index([-0.05, 0.0, 4000.0, 8.33])
    old = current["tire_forces"][SNOW_BRAKING]["Fx"][point]
    assert old < -10.0                                        # a snow-braking force to move
    moved["tire_forces"][SNOW_BRAKING]["Fx"][point] = 1.05 * old
    differences = CP.compare(current, moved)
    assert len(differences) == 1, differences
    text = differences[0]
    scale = max(abs(v) for v in current["tire_forces"][SNOW_BRAKING]["Fx"] + moved["tire_forces"][SNOW_BRAKING]["Fx"])
    assert f"'{SNOW_BRAKING}' Fx moved by {0.05 * abs(old) / scale:.1e} of its scale" in text, text
    assert "slip ratio -0.05, slip angle 0 deg, Fz 4000 N, vx 8.33 m/s" in text, text


def test_a_moved_vehicle_derivative_is_reported(current):
    moved = copy.deepcopy(current)
    label = "double (nordic, D7, 25 mm)"
    moved["vehicle_rhs"][label]["d vx/dt"][1] += 0.01          # the braking state, m/s^2
    differences = CP.compare(current, moved)
    assert len(differences) == 1 and f"'{label}' d vx/dt moved" in differences[0], differences
    assert "state 'braking'" in differences[0], differences


def test_a_changed_generator_is_reported(current):
    """The oracle's side: the files a calibration diagnoses would come out differently."""
    changed = copy.deepcopy(current)
    rig = changed["generator"]["rig_forces"]["B effect bulldozing"]["Fy"]
    point = [list(p) for p in CP.TIRE_POINTS].index([0.0, 20.0, 4000.0, 8.33])
    assert abs(rig[point]) > 1.0                               # a bulldozing force to move [N]
    rig[point] *= 1.5
    car = changed["generator"]["vehicle_tire"]["parabolic double + snow_braking x1, 10 mm"]["Fx_resistance"]
    assert min(car) < -10.0
    car[:] = [0.9 * v for v in car]
    changed["generator"]["constants"]["rig.SNOW_BRAKING_SCALE"] = 3.0
    differences = CP.compare(current, changed)
    assert len(differences) == 3, differences
    assert differences[0].startswith("generator rig_forces 'B effect bulldozing' Fy moved by"), differences
    assert "slip angle 20 deg" in differences[0], differences
    assert differences[1].startswith("generator vehicle_tire 'parabolic double + snow_braking x1, 10 mm' "
                                     "Fx_resistance moved by 1.0e-01"), differences
    assert differences[2] == "constant generator rig.SNOW_BRAKING_SCALE: 4.0 -> 3.0", differences


def test_a_changed_constant_is_reported(current):
    changed = copy.deepcopy(current)
    changed["constants"]["vehsim.analysis.verdict.MARGIN"] = 0.25
    changed["constants"]["candidate.snow_braking plausible_bounds"] = {"scale": [0.2, 4.0]}
    changed["constants"]["vehsim.analysis.diagnosis.diagnose(loss)"] = "soft_l1"
    assert CP.compare(current, changed) == [
        "constant candidate.snow_braking plausible_bounds: {\"scale\": [0.2, 5.0]} -> {\"scale\": [0.2, 4.0]}",
        "constant vehsim.analysis.diagnosis.diagnose(loss): \"linear\" -> \"soft_l1\"",
        "constant vehsim.analysis.verdict.MARGIN: 0.2 -> 0.25"]


def test_a_missing_or_new_entry_is_reported(current):
    fewer = copy.deepcopy(current)
    del fewer["tire_forces"][SNOW_BRAKING]
    del fewer["vehicle_rhs"]["single (nordic, D7, 25 mm)"]["d omega_FL/dt"]
    del fewer["constants"]["vehsim.analysis.verdict.BLOCK_Z_CRIT"]
    assert CP.compare(current, fewer) == [
        f"tire_forces '{SNOW_BRAKING}': entry missing from the current probe",
        "vehicle_rhs 'single (nordic, D7, 25 mm)' d omega_FL/dt: entry missing from the current probe",
        "constant vehsim.analysis.verdict.BLOCK_Z_CRIT: entry missing from the current probe"]
    assert CP.compare(fewer, current)[0] == f"tire_forces '{SNOW_BRAKING}': new entry, not in the stored probe"


def test_another_probe_definition_is_reported_not_compared(current):
    other = copy.deepcopy(current)
    other["version"] = CP.PROBE_VERSION + 1
    assert len(CP.compare(current, other)) == 1 and "definition changed" in CP.compare(current, other)[0]
    regridded = copy.deepcopy(current)
    regridded["tire_points"][0][2] = 5000.0
    assert CP.compare(current, regridded)[0].startswith("the probe's inputs tire_points changed")


def test_probe_of_results_only_for_results_of_the_running_code():
    assert CP.probe_of_results([], "abc") is None
    assert CP.probe_of_results([{"fingerprint": "abc"}, {"fingerprint": "old"}], "abc") is None
    assert CP.probe_of_results([{"fingerprint": "abc"}], "abc")["version"] == CP.PROBE_VERSION


def test_the_probe_docstring_lists_what_it_collects():
    names = [n for names in CP.CONSTANTS.values() for n in names] + [f for fs in CP.DEFAULTS_OF.values() for f in fs]
    missing = [n for n in names + list(CP.CONSTANTS) + list(CP.DEFAULTS_OF) if n not in CP.__doc__]
    assert not missing, f"benchmarks/calibration_probe.py's docstring does not list {missing}"


def test_command_line_is_relative_to_the_repository():
    from common import command_line
    line = command_line(BENCH / "vehicle_calibration.py",
                        ["--hold-base", "--json", str(FIGURES / "x.json"), f"--figure={FIGURES / 'x.png'}",
                         "--work", "/tmp/vc work"])
    assert line == ("python benchmarks/vehicle_calibration.py --hold-base --json docs/figures/x.json "
                    "--figure=docs/figures/x.png --work '/tmp/vc work'")
