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
            argv += [action.option_strings[0], {"profile": "ttc"}.get(action.dest, _output_name(sub, action.dest))]
    return argv


def _count_type():
    """vehsim.options.Count (an empty tuple, matching nothing, on a vehsim without it)."""
    try:
        from vehsim.options import Count
    except ImportError:
        return ()
    return Count


def _output_name(sub, dest):
    """A new file name with a suffix the output ``dest`` of command ``sub`` writes."""
    kind = (sub.get_default("outputs") or {}).get(dest, "file")
    return f"out_{dest}" + {"hdf5": ".h5", "json": ".json", "figure": ".png"}.get(kind, ".csv")


def _numeric_cases():
    from vehsim.cli import finite_float
    Count = _count_type()
    cases = []
    for name, sub in _commands().items():
        for action in sub._actions:
            integer = action.type is int or isinstance(action.type, Count)
            if action.option_strings and (action.type is finite_float or integer):
                for bad in ("nan", "inf", "-inf", "x"):
                    if integer and bad != "x":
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
                for x in (a.option_strings[0], {"profile": "ttc"}.get(a.dest, _output_name(sub, a.dest)))]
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


# -- issue 16 (helper cli): outputs that are inputs, nothing silently ignored, bounded sweeps, messages ------
def _ttc_text(units=True, twice=None, bad_fx_row=None):
    """A small TTC-style rig file written here (title, names, units, data; SAE signs, FZ < 0)."""
    import numpy as np
    n = 24
    slip = np.linspace(-0.3, 0.3, n)
    fx = 3000 * np.tanh(5 * slip)
    cols = {"ET": (np.arange(n) * 0.01, "s"), "V": (np.full(n, 30.0), "kph"), "SA": (np.zeros(n), "deg"),
            "SL": (slip, "-"), "FX": (fx, "N"), "FY": (np.zeros(n), "N"), "FZ": (np.full(n, -4000.0), "N")}
    names, units_line = list(cols), [u for _, u in cols.values()]
    rows = [[f"{v[i]:.6g}" for v, _ in cols.values()] for i in range(n)]
    if twice:
        names.append(twice)
        units_line.append(cols[twice][1])
        rows = [r + [r[names.index(twice)]] for r in rows]
    if bad_fx_row is not None:
        rows[bad_fx_row][names.index("FX")] = "nan"
    lines = ["Run 1: written by the test", "\t".join(names)] + (["\t".join(units_line)] if units else [])
    return "\n".join(lines + ["\t".join(r) for r in rows]) + "\n"


def _tydex_text(blank_unit=None, zero_factor=None):
    """A small TYDEX 1.3 file written here (W axes, LONGSLIP in %, speed in km/h)."""
    import numpy as np
    n = 24
    slip = np.linspace(-0.3, 0.3, n)
    channels = [("MEASNUMB", "Measurement point number", "-", np.arange(1, n + 1)),
                ("LONGVEL", "Longitudinal velocity", "km/h", np.full(n, 30.0)),
                ("SLIPANGL", "Slip angle", "deg", np.zeros(n)),
                ("LONGSLIP", "Longitudinal slip", "%", 100 * slip),
                ("FX", "Longitudinal force", "N", 3000 * np.tanh(5 * slip)),
                ("FYW", "Lateral force W-axis", "N", np.zeros(n)),
                ("FZW", "Vertical force W-axis", "N", np.full(n, 4000.0))]
    lines = ["**HEADER", "RELEASE   Release of TYDEX-Format                  1.3", "**MEASURCHANNELS"]
    for name, desc, unit, _ in channels:
        unit = "" if name == blank_unit else unit
        lines.append(f"{name:<10}{desc:<30}{unit:<10}{0 if name == zero_factor else 1:g}")
    lines += ["**MEASURDATA"] + [" ".join(f"{c[3][i]:.6g}" for c in channels) for i in range(n)] + ["**END"]
    return "\n".join(lines) + "\n"


def _grid_spec(sizes):
    keys = ["operating.Fz_N", "operating.vx_mps", "snow.depth_m", "geometry.void_ratio", "operating.slip_ratio"]
    grid = "\n".join(f'"{k}" = {{start = 0.1, stop = 0.2, num = {n}}}' for k, n in zip(keys, sizes))
    return f'[sweep]\nkind = "tire"\n[grid]\n{grid}\n'


@pytest.fixture
def workdir16(workdir):
    import shutil
    for name, source in (("run.csv", VT), ("a.csv", VT), ("b.csv", VT2), ("rig.csv", RIG)):
        shutil.copy(source, workdir / name)
    (workdir / "data.png").write_bytes(Path(RIG).read_bytes())
    (workdir / "car.json").write_text('{"mass_kg": 1500.0}\n')
    (workdir / "car.toml").write_text("mass_kg = 1500.0\n")
    shutil.copy(ROOT / "src" / "vehsim" / "data" / "profiles" / "ttc.toml", workdir / "rig.toml")  # a valid profile
    (workdir / "fz_twice.dat").write_text(_ttc_text(twice="FZ"))
    (workdir / "no_units.dat").write_text(_ttc_text(units=False))
    (workdir / "nan_row.dat").write_text(_ttc_text(bad_fx_row=5))
    (workdir / "ok.dat").write_text(_ttc_text())
    (workdir / "blank_unit.tdx").write_text(_tydex_text(blank_unit="LONGVEL"))
    (workdir / "zero_factor.tdx").write_text(_tydex_text(zero_factor="LONGSLIP"))
    text = Path(RIG).read_text()
    (workdir / "latin1.csv").write_bytes(text.replace("\n", "\n# 25\xb0C\n", 1).encode("latin-1"))
    (workdir / "not_hdf5.h5").write_bytes(text.encode())
    (workdir / "grid_1e9.toml").write_text(_grid_spec([1000, 1000, 1000]))
    (workdir / "grid_1e10.toml").write_text(_grid_spec([100, 100, 100, 100, 100]))
    return workdir


SETS16 = ["--set", "tire=nordic", "--set", "snow=D7", "--set", "snow_depth_m=0.025"]

#: (id, argv, text the one line must hold, text it must not hold). Each: exit 2, one line, files intact.
BAD16 = [
    # outputs that are inputs (the issue's list; the generated pairs are in test_cli_output_is_not_input.py)
    ("fit-vehicle-out-is-the-run", ["fit-vehicle", "run.csv", "--base", "double", "--out", "run.csv"],
     "would overwrite the input RUN run.csv", None),
    ("fit-vehicle-out-is-the-vehicle", ["fit-vehicle", "run.csv", "--vehicle", "car.json", "--out", "car.json"],
     "would overwrite the input --vehicle car.json", None),
    ("diagnose-vehicle-out-is-a-run", ["diagnose-vehicle", "a.csv", "b.csv", "--out", "b.csv"],
     "would overwrite the input RUN b.csv", None),
    ("diagnose-vehicle-out-is-the-vehicle", ["diagnose-vehicle", "a.csv", "b.csv", "--vehicle", "car.toml",
                                             "--out", "car.toml"], "would overwrite the input --vehicle car.toml", None),
    ("import-out-is-the-profile", ["import", "ok.dat", "--profile", "rig.toml", *SETS16, "--out", "rig.toml"],
     "would overwrite the input --profile rig.toml", None),
    ("brake-h5-is-the-vehicle", ["brake", "--vehicle", "car.toml", "--h5", "car.toml"], "would overwrite the input --vehicle car.toml", None),
    ("fit-plot-is-the-data", ["fit", "data.png", "--plot", "data.png"], "would overwrite the input DATA data.png",
     None),
    ("import-out-is-the-file", ["import", "rig.csv", "--profile", "ttc", "--out", "rig.csv"],
     "would overwrite the input FILE rig.csv", None),
    # nothing silently ignored
    ("import-channel-twice", ["import", "fz_twice.dat", "--profile", "ttc", *SETS16, "--out", "o.csv"],
     "'FZ' appears twice", None),
    ("out-xlsx", ["import", "ok.dat", "--profile", "ttc", *SETS16, "--out", "out.xlsx"], "must end in .csv", None),
    ("fit-vehicle-starts-0", ["fit-vehicle", "run.csv", "--starts", "0"], "--starts", None),
    ("fit-vehicle-starts-negative", ["fit-vehicle", "run.csv", "--starts", "-2"], "--starts", None),
    ("fit-starts-0", ["fit", RIG, "--starts", "0"], "--starts", None),
    ("fit-vehicle-params-unknown", ["fit-vehicle", "run.csv", "--params", '{"rubber_snow.mu": 0.3}'],
     "unknown parameter 'rubber_snow.mu'", None),
    ("fit-vehicle-params-out-of-bounds", ["fit-vehicle", "run.csv", "--params", '{"rubber_snow.mu_kinetic": -1}'],
     "outside its bounds", None),
    ("diagnose-vehicle-params-unknown", ["diagnose-vehicle", "a.csv", "b.csv", "--params",
                                         '{"rubber_snow.mu": 0.3}'], "unknown parameter", None),
    ("diagnose-candidates-empty", ["diagnose", RIG, "--candidates", ""], "names nothing", None),
    ("diagnose-vehicle-candidates-empty", ["diagnose-vehicle", "a.csv", "b.csv", "--candidates", ""],
     "names nothing", None),
    ("fit-vehicle-parameters-empty", ["fit-vehicle", "run.csv", "--parameters", ""], "names nothing", None),
    ("ladder-add-empty-item", ["ladder", RIG, "--add", "snow_snow,,digging"], "empty item", None),
    ("compare-measured-models-empty", ["compare-measured", RUN, "--models", ""], "names nothing", "max()"),
    ("compare-models-empty", ["compare", "--models", "", "--out", "cmp"], "names nothing", None),
    # bounded before running
    ("sweep-check-1e9-cases", ["sweep", "grid_1e9.toml", "--out", "r.h5", "--check"], "1,000,000,000 cases",
     None),
    ("sweep-check-1e10-cases", ["sweep", "grid_1e10.toml", "--out", "r.h5", "--check"], "10,000,000,000 cases",
     None),
    ("sweep-max-cases", ["sweep", "grid_1e9.toml", "--out", "r.h5", "--max-cases", "10"], "more than the limit of 10",
     None),
    ("sweep-max-cases-0", ["sweep", "grid_1e9.toml", "--out", "r.h5", "--max-cases", "0"], "--max-cases", None),
    # messages that do not mislead
    ("import-invalid-row", ["import", "nan_row.dat", "--profile", "ttc", *SETS16, "--out", "o.csv"],
     "Fix those rows in the rig file", "--exclude-invalid"),
    ("import-bad-snow-depth", ["import", "ok.dat", "--profile", "ttc", "--set", "tire=nordic", "--set", "snow=D7",
                               "--set", "snow_depth_m=deep", "--out", "o.csv"], "--set snow_depth_m=deep", "rows"),
    ("latin1-rig-file", ["fit", "latin1.csv"], "latin1.csv: not UTF-8 text", "codec"),
    ("latin1-import", ["import", "latin1.csv", "--profile", "ttc", "--out", "o.csv"], "latin1.csv: not UTF-8",
     "codec"),
    ("ttc-without-unit-line", ["import", "no_units.dat", "--profile", "ttc", *SETS16, "--out", "o.csv"],
     "add the unit line", "unknown time unit"),
    ("tydex-blank-unit", ["import", "blank_unit.tdx", "--profile", "tydex", *SETS16, "--out", "o.csv"],
     "description's last word", None),
    ("tydex-factor-0", ["import", "zero_factor.tdx", "--profile", "tydex", *SETS16, "--out", "o.csv"],
     "conversion factor 0", "no sweep is"),
    ("sweep-spec-is-a-folder", ["sweep", "adir", "--out", "r.h5"], "is a folder", "not found"),
    ("h5-not-hdf5", ["fit", "not_hdf5.h5"], "not_hdf5.h5: not an HDF5 file", "synchronously"),
    ("h5-not-hdf5-vehicle", ["compare-measured", "not_hdf5.h5"], "not an HDF5 file", "synchronously"),
]


@pytest.mark.parametrize("case", BAD16, ids=[c[0] for c in BAD16])
def test_issue16_bad_input_is_named_in_one_line(case, workdir16, capsys):
    _, argv, wanted, unwanted = case
    test_bad_input_is_one_line_exit_2_and_nothing_is_lost((case[0], argv), workdir16, capsys)
    # the helper consumed stderr: run again for the text (nothing was written the first time)
    with pytest.raises(SystemExit) if _is_usage_error(argv) else _no_exit():
        main(argv)
    line = capsys.readouterr().err.strip()
    assert wanted in line, line
    assert unwanted is None or unwanted not in line, line


def _count_options():
    Count = _count_type()
    return [(name, action.option_strings[0], action.type.minimum)
            for name, sub in _commands().items() for action in sub._actions
            if action.option_strings and isinstance(action.type, Count)]


COUNTS = _count_options()


@pytest.mark.parametrize("case", COUNTS, ids=[f"{c[0]} {c[1]}" for c in COUNTS])
def test_every_count_option_refuses_values_below_its_minimum(case, workdir, capsys):
    name, flag, minimum = case
    sub = _commands()[name]
    for bad in (minimum - 1, -2):
        with pytest.raises(SystemExit) as exc:
            main([name] + _required(name, sub) + [flag, str(bad)])
        assert exc.value.code == 2
        line = capsys.readouterr().err.strip()
        assert flag in line and f">= {minimum}" in line, line


def test_count_options_cover_starts_folds_and_workers():
    found = {(c[0], c[1]) for c in COUNTS}
    assert {("fit", "--starts"), ("fit-vehicle", "--starts"), ("diagnose", "--folds"), ("diagnose-vehicle", "--folds"),
            ("sweep", "--workers"), ("sweep", "--max-cases"), ("slip-curve", "--points")} <= found


def test_the_api_validates_as_the_cli_does():
    from vehsim.analysis.diagnosis import diagnose
    from vehsim.analysis.fit import fit_model
    from vehsim.analysis.ladder import ladder
    from vehsim.measurements import MeasurementError, read_measurements
    from vehsim.measurements.importers import import_rig_file
    data = read_measurements(RIG)
    with pytest.raises(ValueError, match="starts must be an integer >= 1, got 0"):
        fit_model(data, "single", starts=0)
    with pytest.raises(ValueError, match="starts must be an integer >= 1, got -1"):
        diagnose(data, starts=-1)
    with pytest.raises(ValueError, match="folds must be an integer >= 2, got 1"):
        ladder(data, folds=1)
    with pytest.raises(TypeError, match="starts must be an integer"):
        fit_model(data, "single", starts=1.5)
    with pytest.raises(TypeError, match="data must be TireMeasurements"):
        fit_model(None)
    with pytest.raises(ValueError, match="candidates '' names nothing"):
        diagnose(data, candidates="")
    with pytest.raises(MeasurementError, match="no profile 'ttx'.*did you mean 'ttc'"):
        import_rig_file(RIG, "ttx")
    with pytest.raises(TypeError, match="profile must be a Profile"):
        import_rig_file(RIG, 3)


def test_vehicle_column_names_are_matched_ignoring_case(workdir):
    # lower-case torque and wheel-speed columns are the documented ones, not dropped (a coast-down)
    import numpy as np
    from vehsim.measurements.vehicle_tests import read_vehicle_test
    lines = Path(VT).read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if not line.startswith("#"))
    lines[i] = lines[i].lower()
    (workdir / "lower.csv").write_text("\n".join(lines) + "\n")
    given, lower = read_vehicle_test(VT), read_vehicle_test(workdir / "lower.csv")
    assert given.torque is not None and lower.torque is not None
    np.testing.assert_array_equal(lower.torque, given.torque)
    assert sorted(lower.data.columns) == sorted(given.data.columns)


def test_a_bom_in_a_sweep_spec_is_accepted(workdir, capsys):
    (workdir / "bom.toml").write_bytes(b"\xef\xbb\xbf" + _grid_spec([3, 2]).encode())
    assert main(["sweep", "bom.toml", "--out", "r.h5", "--check"]) == 0
    assert "6 tire cases" in capsys.readouterr().out


def test_check_of_a_huge_grid_builds_no_case(workdir, monkeypatch, capsys):
    # the count is a product: no Case is made (and no range expanded) before the refusal
    import vehsim.sweep.spec as spec_module
    built = []
    real = spec_module.Case

    def counting(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)
    monkeypatch.setattr(spec_module, "Case", counting)
    monkeypatch.setattr(spec_module, "_expand_range", lambda *a: pytest.fail("a range was expanded"))
    (workdir / "huge.toml").write_text(_grid_spec([100, 100, 100, 100, 100]))
    assert main(["sweep", "huge.toml", "--out", "r.h5", "--check"]) == 2
    assert "10,000,000,000 cases" in capsys.readouterr().err
    assert built == []


def test_check_builds_each_distinct_tire_once_not_each_case(workdir, monkeypatch, capsys):
    # 10 000 cases = 100 snow depths x 100 loads: the spec is checked by building the 100 tires and
    # the 100 operating points (a product over the keys each depends on), and --check lists 20
    import vehsim.sweep.spec as spec_module
    built = []
    real = spec_module.Case

    def counting(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)
    monkeypatch.setattr(spec_module, "Case", counting)
    (workdir / "wide.toml").write_text('[sweep]\nkind = "tire"\n[grid]\n'
                                       '"snow.depth_m" = {start = 0.01, stop = 0.03, num = 100}\n'
                                       '"operating.Fz_N" = {start = 1000, stop = 6000, num = 100}\n')
    assert main(["sweep", "wide.toml", "--out", "r.h5", "--check"]) == 0
    assert "10000 tire cases" in capsys.readouterr().out
    assert len(built) <= 100 + 100 + 20


def test_summary_metrics_are_checked_at_load(workdir, capsys):
    (workdir / "brake.toml").write_text('[sweep]\nkind = "maneuver"\n[base]\n"maneuver.name" = "brake"\n[grid]\n'
                                        '"snow.depth_m" = [0.01, 0.02]\n[summary]\nmetrics = ["stoping_distance_m"]\n')
    assert main(["sweep", "brake.toml", "--out", "r.h5"]) == 2
    err = capsys.readouterr().err
    assert "'stoping_distance_m' is not a metric" in err and "did you mean 'stopping_distance_m'" in err
    assert not (workdir / "r.h5").exists()          # refused at load, before any case ran


def test_declared_metric_names_are_what_the_cases_record():
    from vehsim.maneuvers import make_maneuver
    from vehsim.sweep.cases import tire_characteristics, tire_metric_names
    from vehsim.tires import make_tire
    from vehsim.vehicle import linear_tire, simulate
    for model in ("single", "multi"):
        tire = make_tire(model)
        assert set(tire_characteristics(tire, points=41)[0]) == set(tire_metric_names(tire))
    for name, duration in (("swept-sine", 3.0), ("sine-steer", 1.5)):
        m = make_maneuver(name, duration_s=duration)
        r = simulate(m, tire=linear_tire())
        assert set(r.metrics) == set(m.metric_names), name
