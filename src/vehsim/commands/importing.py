"""``vehsim import``: convert a rig file vehsim did not write into the documented vehsim format.

See ``docs/import.md`` for a walkthrough and ``docs/conventions.md`` for the sign conventions.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..errors import UserError
from .outputs import INPUT_FILE, PROFILE_SOURCE

__all__ = ["register"]


def _settings(pairs) -> dict:
    out = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--set needs KEY=VALUE (e.g. --set tire=nordic), got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def _run_import(args):
    # lazy: `vehsim --help` imports every command module
    from ..measurements import MeasurementError, write_measurements
    from ..measurements.importers import import_rig_file  # lazy: `vehsim --help` imports every command module
    from ..measurements.profiles import load_profile  # lazy: `vehsim --help` imports every command module
    out = Path(args.out)     # not an input: vehsim.commands.outputs.check_outputs
    try:
        profile = load_profile(args.profile)
        if args.group is not None:
            profile = dataclasses.replace(profile, group=args.group)
        result = import_rig_file(args.file, profile, _settings(args.set))
    except MeasurementError as exc:
        raise UserError(str(exc)) from None
    comment = "\n".join([f"imported by vehsim import from {args.file} (profile {profile.name})",
                         *result.conversions])
    write_measurements(out, result.data, comment=comment)
    for line in result.conversions:
        print(line)
    print(result.data.report)
    print(f"wrote {out}")
    return 0


def register(subparsers) -> None:
    """Add ``import``."""
    p = subparsers.add_parser(
        "import", help="convert a rig file (TTC text or .mat, TYDEX, HDF5, CSV) into vehsim's measurement format",
        description="Read a rig file with a profile (shipped: ttc, tydex; or your PROFILE.toml) that maps its "
                    "channels, units and sign convention onto vehsim's columns; write the documented vehsim "
                    "format and print every conversion (units, signs, slip definition, dropped rows).")
    p.add_argument("file", metavar="FILE", type=INPUT_FILE, help="the rig file")
    p.add_argument("--profile", required=True, metavar="NAME|PROFILE.toml", type=PROFILE_SOURCE,
                   help="shipped profile name (ttc, tydex) or a TOML profile (docs/import.md)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a column the file does not hold: tire=nordic, snow=D7, snow_depth_m=0.025, "
                        "test=longitudinal|lateral (overrides the per-sweep recognition); repeatable")
    p.add_argument("--group", default=None, metavar="PATH",
                   help="MAT/HDF5 files: the struct or group holding the channels (e.g. rig/channels); "
                        "overrides the profile's [profile] group")
    p.add_argument("--out", required=True, metavar="DATA.csv", help="output, .csv or .h5 (written atomically)")
    p.set_defaults(func=_run_import, outputs={"out": "table"})
