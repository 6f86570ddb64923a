"""Every user mistake is one line on stderr, exit status 2, nothing of the user's overwritten (issue 10).

The table drives each command with bad input. For every row: exit status 2, exactly one line on
stderr starting ``vehsim: error:``, no ``Traceback``, the files that existed before are
byte-identical afterwards and no temporary file is left next to them. Removing the handler in
``vehsim.cli.main`` (or the output check) makes these fail.
"""

import subprocess
import sys
from pathlib import Path

import pytest

from vehsim.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "vehsim" / "data" / "measurements"
RIG = str(DATA / "multi_D7.csv")
RUN = str(DATA / "vehicle_braking_D7.csv")
EFFECT = str(ROOT / "src" / "vehsim" / "data" / "examples" / "my_effect.py")
VT = str(DATA / "vt_brake_25mm.csv")
VT2 = str(DATA / "vt_coast_25mm.csv")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("precious\n")
    (tmp_path / "bad_syntax.py").write_text("def broken(:\n")
    (tmp_path / "bad_import.py").write_text("import not_a_module_anywhere\n")
    (tmp_path / "not_effect.py").write_text("X = 3\n")
    (tmp_path / "binary.csv").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "semicolon.csv").write_text("test;tire;snow\nlateral;nordic;D7\n")
    (tmp_path / "heavy.toml").write_text('mass_kg = "heavy"\n')
    (tmp_path / "broken.toml").write_text("mass_kg = = 3\n")
    (tmp_path / "spec.toml").write_text("not a sweep spec\n")
    (tmp_path / "adir").mkdir()
    return tmp_path


#: (id, argv). Every entry must fail with exit 2 and one line.
BAD = [
    # output paths, checked before the work
    ("compare-out-is-file", ["compare", "--out", "afile"]),
    ("curves-out-is-file", ["curves", "--out", "afile"]),
    ("sweep-summary-is-file", ["sweep", "spec.toml", "--out", "r.h5", "--summary", "afile"]),
    ("sweep-out-is-dir", ["sweep", "spec.toml", "--out", "."]),
    ("h5-is-dir", ["sine-steer", "--h5", "."]),
    ("h5-under-a-file", ["sine-steer", "--h5", "afile/run.h5"]),
    ("plot-under-a-file", ["brake", "--plot", "afile/x.png"]),
    ("plot-not-a-figure-format", ["slip-curve", "--plot", "curve.foo"]),
    ("fit-plot-is-dir", ["fit", RIG, "--plot", "adir"]),
    ("residuals-plot-under-file", ["residuals", RIG, "--plot", "afile/r.png"]),
    ("diagnose-plot-is-dir", ["diagnose", RIG, "--plot", "adir"]),
    ("ladder-plot-is-dir", ["ladder", RIG, "--plot", "adir"]),
    ("compare-measured-plot-is-dir", ["compare-measured", RUN, "--plot", "adir"]),
    ("example-data-out-is-file", ["example-data", "--out", "afile"]),
    ("import-out-is-dir", ["import", RIG, "--profile", "ttc", "--out", "adir"]),
    ("empty-output-name", ["sine-steer", "--plot", ""]),
    # numbers
    ("set-not-a-number", ["sine-steer", "--set", "amplitude_deg=abc"]),
    ("set-without-equals", ["sine-steer", "--set", "amplitude_deg"]),
    ("set-unknown-parameter", ["sine-steer", "--set", "amplitude=3"]),
    ("duration-nan", ["sine-steer", "--duration", "nan"]),
    ("duration-negative", ["sine-steer", "--duration", "-1"]),
    ("duration-zero", ["brake", "--duration", "0"]),
    ("duration-unbounded", ["sine-steer", "--duration", "1e5"]),
    ("speed-inf", ["sine-steer", "--speed-kmh", "inf"]),
    ("speed-negative", ["brake", "--speed-kmh", "-30"]),
    ("speed-text", ["sine-steer", "--speed-kmh", "fast"]),
    ("depth-negative", ["sine-steer", "--depth", "-0.01"]),
    ("starts-text", ["fit", RIG, "--starts", "many"]),
    ("slip-angle-90-deg", ["slip-curve", "--direction", "lateral", "--max-slip-angle-deg", "90"]),
    ("slip-angle-negative", ["slip-curve", "--direction", "lateral", "--max-slip-angle-deg", "-5"]),
    ("points-too-few", ["slip-curve", "--points", "1"]),
    ("load-nan", ["slip-curve", "--load", "nan"]),
    ("empty-vehicle-file", ["compare-measured", "empty.csv"]),
    ("tir-without-magic-formula", ["sine-steer", "--model", "double", "--tir", "x.tir"]),
    ("tir-missing", ["sine-steer", "--model", "magic_formula", "--tir", "nothere.tir"]),
    # CLI shape
    ("prefix-is-not-an-option", ["sine-steer", "--tir", "x.tir"]),
    ("unknown-command", ["sine-stear"]),
    ("unknown-model", ["sine-steer", "--model", "slick"]),
    # files
    ("missing-file", ["fit", "nothere.csv"]),
    ("directory-as-file", ["fit", "adir"]),
    ("binary-file", ["fit", "binary.csv"]),
    ("empty-file", ["fit", "empty.csv"]),
    ("semicolon-file", ["fit", "semicolon.csv"]),
    ("vehicle-wrong-type", ["sine-steer", "--vehicle", "heavy.toml"]),
    ("vehicle-toml-syntax", ["sine-steer", "--vehicle", "broken.toml"]),
    ("vehicle-missing", ["sine-steer", "--vehicle", "nothere.toml"]),
    ("sweep-spec-not-toml", ["sweep", "spec.toml", "--out", "r.h5"]),
    ("vehicle-run-as-rig-file", ["fit", RUN]),
    ("rig-file-as-vehicle-run", ["compare-measured", RIG]),
    # user effects
    ("effect-syntax-error", ["fit", RIG, "--effect", "bad_syntax.py:X"]),
    ("effect-failing-import", ["fit", RIG, "--effect", "bad_import.py:X"]),
    ("effect-missing-name", ["fit", RIG, "--effect", f"{EFFECT}:Nope"]),
    ("effect-not-an-effect", ["fit", RIG, "--effect", "not_effect.py:X"]),
    ("effect-numpy-function", ["diagnose", RIG, "--effect", "numpy:sin"]),
    ("effect-numpy-constant", ["fit", RIG, "--effect", "numpy:pi"]),
    ("effect-no-colon", ["fit", RIG, "--effect", "my_effect.py"]),
    ("effect-not-python", ["fit", RIG, "--effect", "afile:X"]),
    ("compare-measured-effect-missing", ["compare-measured", RUN, "--effect", f"{EFFECT}:Nope"]),
    # parameters
    ("params-misspelt", ["fit", RIG, "--params", '{"rubber_snow.mu": 0.3}']),
    ("params-out-of-bounds", ["fit", RIG, "--params", '{"rubber_snow.mu_kinetic": -1}']),
    ("params-not-json", ["fit", RIG, "--params", "{mu: 1"]),
    ("where-no-equals", ["fit", RIG, "--where", "tire"]),
    ("where-no-rows", ["fit", RIG, "--where", "tire=european"]),
    ("candidate-unknown", ["diagnose", RIG, "--candidates", "snow_brakin"]),
    ("folds-one", ["diagnose", RIG, "--folds", "1"]),
    # vehicle tests (fit-vehicle, diagnose-vehicle)
    ("fit-vehicle-out-is-dir", ["fit-vehicle", VT, "--out", "adir"]),
    ("fit-vehicle-missing-run", ["fit-vehicle", "nothere.csv"]),
    ("fit-vehicle-rig-file", ["fit-vehicle", RIG]),
    ("fit-vehicle-no-conditions", ["fit-vehicle", RUN]),
    ("fit-vehicle-set-misspelt", ["fit-vehicle", VT, "--set", "snow_depth=0.01"]),
    ("fit-vehicle-set-not-a-number", ["fit-vehicle", VT, "--set", "snow_depth_m=deep"]),
    ("fit-vehicle-unknown-snow", ["fit-vehicle", VT, "--set", "snow=D99"]),
    ("fit-vehicle-depth-in-mm", ["fit-vehicle", VT, "--set", "snow_depth_m=25"]),
    ("fit-vehicle-vehicle-missing", ["fit-vehicle", VT, "--vehicle", "nothere.toml"]),
    ("fit-vehicle-vehicle-wrong-type", ["fit-vehicle", VT, "--vehicle", "heavy.toml"]),
    ("fit-vehicle-unknown-parameter", ["fit-vehicle", VT, "--parameters", "snow_braking.scal"]),
    ("fit-vehicle-effect-missing", ["fit-vehicle", VT, "--effect", f"{EFFECT}:Nope"]),
    ("diagnose-vehicle-one-run", ["diagnose-vehicle", VT]),
    ("diagnose-vehicle-same-run-twice", ["diagnose-vehicle", VT, VT]),
    ("diagnose-vehicle-candidate-unknown", ["diagnose-vehicle", VT, VT2, "--candidates", "snow_brakin"]),
    ("diagnose-vehicle-folds-one", ["diagnose-vehicle", VT, VT2, "--folds", "1"]),
    ("diagnose-vehicle-params-not-json", ["diagnose-vehicle", VT, VT2, "--params", "{mu: 1"]),
]


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_one_line_exit_2_and_nothing_is_lost(case, workdir, capsys):
    _, argv = case
    before = _snapshot(workdir)
    with pytest.raises(SystemExit) if _is_usage_error(argv) else _no_exit():
        code = main(argv)
        assert code == 2, f"exit status {code}"
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("vehsim"), lines[0]
    assert "error" in lines[0] and "Traceback" not in captured.err
    after = _snapshot(workdir)
    assert {k: v for k, v in after.items() if k in before} == before, "a pre-existing file changed"
    assert not [k for k in after if k.name.startswith(".") and ".tmp" in k.name], "a temporary file was left"


def _is_usage_error(argv) -> bool:
    """argparse's own errors (unknown option, bad type, bad choice) leave through SystemExit(2)."""
    import contextlib
    import io
    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            build_parser().parse_args(argv)
    except SystemExit:
        return True
    return False


class _no_exit:
    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is SystemExit:
            assert exc.code == 2, exc.code
            return True
        return False


def test_every_output_option_is_declared_and_so_checked_before_the_work():
    # the property: any option that names a file or folder vehsim writes is in `outputs`
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    output_dests = {"out", "plot", "h5", "summary", "plot_identifiability"}
    for name, sub in commands.items():
        declared = sub.get_default("outputs") or {}
        for action in sub._actions:
            if action.dest in output_dests:
                assert action.dest in declared, f"vehsim {name} --{action.dest} is not declared in outputs"


def test_a_closed_pipe_ends_quietly():
    cmd = [sys.executable, "-c", "import sys; from vehsim.cli import main; sys.exit(main(['slip-curve']))"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()                      # the reader goes away, as `| head` does
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_debug_shows_the_traceback(workdir):
    with pytest.raises(FileNotFoundError):
        main(["--debug", "fit", "nothere.csv"])


def test_example_data_keeps_an_edited_file(workdir, capsys):
    assert main(["example-data", "--out", "ex"]) == 0
    edited = workdir / "ex" / "my_effect.py"
    edited.write_text(edited.read_text() + "\n# my change\n")
    assert main(["example-data", "--out", "ex"]) == 0
    assert "# my change" in edited.read_text()
    assert "kept" in capsys.readouterr().out
    assert main(["example-data", "--out", "ex", "--force"]) == 0
    assert "# my change" not in edited.read_text()


def test_semicolon_file_is_named_as_such(workdir, capsys):
    assert main(["fit", "semicolon.csv"]) == 2
    assert "separated by ';'" in capsys.readouterr().err


def test_an_unbounded_run_is_refused_before_it_fills_memory(capsys):
    assert main(["sine-steer", "--duration", "1e5"]) == 2
    err = capsys.readouterr().err
    assert "1e+07 output samples" in err and "limit" in err


def test_messages_name_the_flag_and_the_right_format(workdir, capsys):
    assert main(["slip-curve", "--direction", "lateral", "--max-slip-angle-deg", "90"]) == 2
    err = capsys.readouterr().err
    assert "--max-slip-angle-deg must be in (0, 90) deg" in err and "radians" not in err
    assert main(["compare-measured", "empty.csv"]) == 2
    err = capsys.readouterr().err
    assert "time_s" in err and "Fz_N" not in err          # the vehicle header, not the tire-rig one


def test_a_manoeuvre_runs_a_custom_tir_file(workdir, capsys):
    import json
    shipped = ROOT / "src" / "vehsim" / "data" / "example_205_60R16_snow.tir"
    text = shipped.read_text()
    scaled = workdir / "low_mu.tir"
    import re
    scaled.write_text(re.sub(r"(?m)^LMUY\s*=\s*[-+0-9.eE]+", "LMUY = 0.5", text))
    assert "LMUY = 0.5" in scaled.read_text()
    peaks = {}
    for name, path in (("shipped", shipped), ("low", scaled)):
        assert main(["sine-steer", "--model", "magic_formula", "--tir", str(path), "--duration", "3", "--json"]) == 0
        peaks[name] = json.loads(capsys.readouterr().out)["peak_lateral_accel_mps2"]
    assert peaks["low"] < 0.9 * peaks["shipped"]        # halving the lateral friction scaling is felt


# -- generated: every numeric flag of every command, every file argument --------------------------------
def _commands():
    return build_parser()._subparsers._group_actions[0].choices


def _required(name, sub):
    """Valid values for a command's positionals and required options (so the bad one is the error)."""
    argv = []
    for action in sub._actions:
        if action.option_strings or action.dest in ("help",):
            continue
        argv.append({"sweep": "spec.toml", "compare-measured": RUN}.get(name, RIG))
    for action in sub._actions:
        if action.option_strings and action.required:
            argv += [action.option_strings[0], {"profile": "ttc"}.get(action.dest, f"out_{action.dest}.csv")]
    return argv


def _numeric_cases():
    from vehsim.cli import finite_float
    cases = []
    for name, sub in _commands().items():
        for action in sub._actions:
            if action.option_strings and action.type in (finite_float, int):
                for bad in ("nan", "inf", "-inf", "x"):
                    if action.type is int and bad != "x":
                        bad = "1.5"
                    cases.append((f"{name} {action.option_strings[0]} {bad}",
                                  [name] + _required(name, sub) + [action.option_strings[0], bad]))
    return cases


NUMERIC = _numeric_cases()


@pytest.mark.parametrize("case", NUMERIC, ids=[c[0] for c in NUMERIC])
def test_every_numeric_flag_rejects_non_finite_and_non_numbers(case, workdir, capsys):
    _, argv = case
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "error" in lines[0] and argv[-2] in lines[0], lines


def _file_cases():
    cases = []
    for name, sub in _commands().items():
        positionals = [a for a in sub._actions if not a.option_strings and a.dest != "help"]
        if not positionals:
            continue
        rest = [x for a in sub._actions if a.option_strings and a.required
                for x in (a.option_strings[0], {"profile": "ttc"}.get(a.dest, "out.csv"))]
        for bad in ("nothere.csv", "adir", "binary.csv", "empty.csv"):
            cases.append((f"{name} {bad}", [name, bad] + rest))
    return cases


FILES = _file_cases()


@pytest.mark.parametrize("case", FILES, ids=[c[0] for c in FILES])
def test_every_file_argument_rejects_missing_directory_binary_and_empty_files(case, workdir, capsys):
    test_bad_input_is_one_line_exit_2_and_nothing_is_lost(case, workdir, capsys)


# -- the plug-in boundary (issue 16 item 2): a user effect's mistake is named as the plug-in's -------------
_PLUGIN_HEAD = """
import sys
from dataclasses import dataclass
from typing import ClassVar
import numpy as np
from vehsim.tires import FunctionEffect, KernelEffect
"""


def _plugin_class(body, base="", fields="    k: float = 1.0\n    name: str = 'claw'\n"):
    return _PLUGIN_HEAD + f"\n@dataclass(frozen=True)\nclass Claw({base}):\n{fields}{body}"


_FORCES = "    def forces(self, kin):\n        {}\n"
_KERNEL = "    def kernel(kin, p):\n        {}\n"

#: (id, plug-in file text, command, a phrase the one line must contain). Every row: exit 2, one line
#: naming the file claw.py, the class (or function) and the method.
PLUGIN_BAD = [
    ("forces-raises", _plugin_class(_FORCES.format("raise RuntimeError('boom')")), "fit",
     "claw.py:Claw.forces raised RuntimeError: boom"),
    ("forces-returns-none", _plugin_class(_FORCES.format("return None")), "fit",
     "claw.py:Claw.forces returned NoneType, not a pair"),
    ("forces-returns-three", _plugin_class(_FORCES.format("return kin.Fz, kin.Fz, kin.Fz")), "fit",
     "claw.py:Claw.forces returned 3 values; it must return (Fx, Fy) arrays of the input's length"),
    ("forces-returns-one", _plugin_class(_FORCES.format("return (kin.Fz,)")), "fit", "returned 1 values"),
    ("forces-returns-strings", _plugin_class(_FORCES.format("return 'a', 'b'")), "fit",
     "claw.py:Claw.forces returned Fx of type str"),
    ("forces-wrong-length", _plugin_class(_FORCES.format("return np.zeros(3), np.zeros(3)")), "fit",
     "claw.py:Claw.forces returned Fx of shape (3,)"),
    ("forces-exits", _plugin_class(_FORCES.format("sys.exit(3)")), "fit", "claw.py:Claw.forces raised SystemExit"),
    ("kernel-raises", _plugin_class(_KERNEL.format("raise ZeroDivisionError('k')"), "KernelEffect"), "fit",
     "claw.py:Claw.kernel raised ZeroDivisionError"),
    ("kernel-returns-nan", _plugin_class(_KERNEL.format("return np.nan * kin.Fz, 0.0 * kin.Fz"), "KernelEffect"),
     "fit", "claw.py:Claw.kernel returned a non-finite Fx"),
    ("function-raises", _PLUGIN_HEAD + "def claw(kin, k=1.0):\n    raise KeyError('x')\nClaw = FunctionEffect(claw)\n",
     "fit", "claw.py:claw raised KeyError"),
    ("fit-bounds-unknown", _plugin_class("    fit_bounds: ClassVar[dict] = {'nope': (0, 1)}\n"
                                         + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")), "fit",
     "claw.py:Claw.fit_bounds names 'nope', which is not a parameter of the effect"),
    ("fit-bounds-list", _plugin_class("    fit_bounds: ClassVar[list] = ['k']\n"
                                      + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")), "fit",
     "claw.py:Claw.fit_bounds is a list; it must be a dict"),
    ("fit-bounds-empty-range", _plugin_class("    fit_bounds: ClassVar[dict] = {'k': (1, 0)}\n"
                                             + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")), "fit",
     "claw.py:Claw.fit_bounds['k'] = (1, 0) is empty"),
    ("replaces-not-a-name", _plugin_class("    replaces: ClassVar[int] = 3\n"
                                          + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")), "fit",
     "claw.py:Claw.replaces = 3"),
    ("name-empty", _plugin_class(_FORCES.format("return 0 * kin.Fz, 0 * kin.Fz"),
                                 fields="    k: float = 1.0\n    name: str = ''\n"), "fit", "claw.py:Claw.name = ''"),
    ("import-exits", "import sys\nsys.exit(3)\n", "fit", "claw.py failed to load: SystemExit: 3"),
    ("replaces-unknown-compare-measured",
     _plugin_class("    replaces: ClassVar[str] = 'rubber_snowy'\n" + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")),
     "compare-measured", "replaces 'rubber_snowy', which the base model 'single' does not have (did you mean "
                         "'rubber_snow'?)"),
    ("replaces-unknown-diagnose",
     _plugin_class("    replaces: ClassVar[str] = 'rubber_snowy'\n" + _FORCES.format("return 0 * kin.Fz, 0 * kin.Fz")),
     "diagnose", "replaces 'rubber_snowy', which the base model 'single' does not have"),
]

_PLUGIN_COMMANDS = {
    "fit": ["fit", RIG, "--model", "single", "--starts", "1", "--effect", "claw.py:Claw"],
    "diagnose": ["diagnose", RIG, "--base", "single", "--candidates", "offset", "--effect", "claw.py:Claw"],
    "compare-measured": ["compare-measured", RUN, "--models", "single", "--effect", "claw.py:Claw"],
}


@pytest.mark.parametrize("case", PLUGIN_BAD, ids=[c[0] for c in PLUGIN_BAD])
def test_a_plugin_mistake_is_named_as_the_plugins_in_one_line_exit_2(case, workdir, capsys):
    _, text, command, phrase = case
    (workdir / "claw.py").write_text(text)
    before = _snapshot(workdir)
    code = main(_PLUGIN_COMMANDS[command])
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, (code, captured.err)
    assert len(lines) == 1 and lines[0].startswith("vehsim: error:"), captured.err
    assert phrase in lines[0], lines[0]
    assert "claw.py" in lines[0] and "internal error" not in lines[0] and "Traceback" not in captured.err
    assert _snapshot(workdir) == before
