"""No output may be an input (issue 16): generated from the parser, so a new command is covered.

For every command, every pair (output option, file argument it reads) is tried with one file given
to both, directly, through a symlink and through a hard link: exit 2, one line naming the clash,
the file byte-identical, no temporary file left. The arguments are found by walking the argparse
parser: outputs are the command's declared ``outputs``, inputs the arguments whose ``type`` is a
:class:`vehsim.commands.outputs.InputFiles` (recorded by :class:`vehsim.cli.Parser`).
"""

import os
import re
from pathlib import Path

import pytest

from vehsim.cli import build_parser, main
from vehsim.commands.outputs import EFFECT_LIST, EFFECT_SPEC, InputFiles, written_paths

ROOT = Path(__file__).resolve().parents[1]
RIG = str(ROOT / "src" / "vehsim" / "data" / "measurements" / "multi_D7.csv")
PRECIOUS = b"precious bytes\n"
SUFFIX = {"figure": ".png", "figure-stem": ".png", "hdf5": ".h5", "table": ".csv", "json": ".json",
          "file": ".dat", "dir": ".d"}
MODES = ("direct", "symlink", "hardlink")


def _commands():
    return build_parser()._subparsers._group_actions[0].choices


def _pairs():
    pairs = []
    for name, sub in _commands().items():
        outputs = sub.get_default("outputs") or {}
        inputs = sub.get_default("input_files") or {}
        for out_dest, kind in outputs.items():
            for in_dest, (_, in_type) in inputs.items():
                pairs.append((name, out_dest, kind, in_dest, in_type))
    return pairs


PAIRS = _pairs()


def _input_value(in_type: InputFiles, path: str) -> str:
    return f"{path}:Name" if in_type in (EFFECT_SPEC, EFFECT_LIST) else path


def _argv(name, out_dest, out_value, in_dest, in_value):
    """The command with valid values everywhere but the output and the input under test."""
    sub = _commands()[name]
    argv = [name]
    for action in sub._actions:
        if action.option_strings or action.dest == "help":
            continue
        argv.append(in_value if action.dest == in_dest else {"sweep": "spec.toml"}.get(name, RIG))
    for action in sub._actions:
        if not action.option_strings:
            continue
        flag = action.option_strings[0]
        if action.dest == out_dest:
            argv += [flag, out_value]
        elif action.dest == in_dest:
            argv += [flag, in_value]
        elif action.required:
            argv += [flag, {"profile": "ttc", "map": "vehsim", "out": "other" + SUFFIX[(sub.get_default("outputs") or {})
                                                                      .get(action.dest, "file")]}[action.dest]]
    return argv


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("pair", PAIRS, ids=[f"{p[0]}--{p[1]}={p[3]}" for p in PAIRS])
def test_an_output_that_is_an_input_is_refused(pair, mode, tmp_path, monkeypatch, capsys):
    name, out_dest, kind, in_dest, in_type = pair
    monkeypatch.chdir(tmp_path)
    suffix = SUFFIX[kind]
    # the file the output would write (``w``) and the input (``i``): one file, three ways
    w_name = f"w_overlay{suffix}" if kind == "figure-stem" else f"w{suffix}"
    out_value = f"w{suffix}" if kind == "figure-stem" else w_name
    if mode == "direct":
        i_name = w_name
        (tmp_path / i_name).write_bytes(PRECIOUS)
    else:
        i_name = f"input{suffix}"
        (tmp_path / i_name).write_bytes(PRECIOUS)
        (os.symlink if mode == "symlink" else os.link)(i_name, tmp_path / w_name)
    if kind != "figure-stem":
        assert [str(p) for p in written_paths(out_value, kind)] in ([w_name], [])
    argv = _argv(name, out_dest, out_value, in_dest, _input_value(in_type, i_name))
    before = sorted(os.listdir(tmp_path))
    assert main(argv) == 2, argv
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("vehsim: error:"), lines
    if kind == "dir":
        assert "is a file" in lines[0], lines[0]
    else:
        assert "would overwrite the input" in lines[0] and i_name in lines[0], lines[0]
    assert (tmp_path / i_name).read_bytes() == PRECIOUS
    assert sorted(os.listdir(tmp_path)) == before, "a file was added (a temporary file left?)"


def test_every_command_with_an_output_and_an_input_is_covered():
    covered = {p[0] for p in PAIRS}
    for name, sub in _commands().items():
        if (sub.get_default("outputs") or {}) and (sub.get_default("input_files") or {}):
            assert name in covered
    # the commands the issue names, each with the inputs it reads
    expected = {("fit-vehicle", "out", "runs"), ("fit-vehicle", "out", "vehicle"), ("diagnose-vehicle", "out", "runs"),
                ("import", "out", "profile"), ("import", "out", "file"), ("brake", "h5", "vehicle"),
                ("fit", "plot", "data"), ("sweep", "out", "spec"), ("fit", "plot", "effect"),
                ("fit", "plot", "params"), ("ladder", "plot", "add"), ("residuals", "plot", "data")}
    assert expected <= {(p[0], p[1], p[3]) for p in PAIRS}


#: An argument that names a file: its metavar says so (FILE, DATA, RUN, a suffix), or it is a positional.
_FILE_LIKE = re.compile(r"FILE|DATA|RUN|SPEC|PROFILE|\.(csv|h5|toml|json|py|tir)\b")


def test_every_argument_naming_a_file_is_an_input_or_an_output():
    # so that a new command's file argument cannot escape the rule by not being tagged
    for name, sub in _commands().items():
        outputs = sub.get_default("outputs") or {}
        for action in sub._actions:
            if action.dest in ("help", "version") or action.dest in outputs:
                continue
            file_like = (not action.option_strings) or bool(_FILE_LIKE.search(str(action.metavar or "")))
            if file_like:
                assert isinstance(action.type, InputFiles), f"vehsim {name} {action.metavar or action.dest}"


def test_two_outputs_may_not_be_one_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["fit", RIG, "--plot", "a.png", "--plot-identifiability", "a.png"]) == 2
    assert "are the same file" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv, written", [
    (["import", RIG, "--profile", "ttc", "--out", "out.xlsx"], "CSV or HDF5"),
    (["fit-vehicle", RIG, "--out", "report.csv"], "JSON"),
    (["sweep", "spec.toml", "--out", "results.csv"], "HDF5"),
    (["brake", "--h5", "run.json"], "HDF5"),
])
def test_an_output_suffix_must_match_what_is_written(argv, written, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"written as {written}" in err and "must end in" in err, err
    assert not list(tmp_path.iterdir())
