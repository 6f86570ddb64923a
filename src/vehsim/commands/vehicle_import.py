"""``vehsim import-vehicle``: a vehicle log (MDF4, MAT, HDF5 or CSV) -> a vehsim vehicle test (docs/import.md section 7)."""

from __future__ import annotations

import dataclasses

from ..errors import UserError
from .importing import _settings
from .outputs import INPUT_FILE, PROFILE_SOURCE

__all__ = ["register"]


def _run(args):
    from ..measurements import MeasurementError  # lazy: `vehsim --help` imports every command module
    # lazy: `vehsim --help` imports every command module
    from ..measurements.vehicle_import import import_vehicle_log, load_vehicle_map
    try:
        vmap = load_vehicle_map(args.map)
        if args.group is not None:
            vmap = dataclasses.replace(vmap, group=args.group)
        out, done = import_vehicle_log(args.file, vmap, args.out, _settings(args.set))
    except (MeasurementError, ValueError) as exc:
        raise UserError(str(exc)) from None
    for line in done:
        print(line)
    print(f"wrote {out}")
    return 0


def register(subparsers) -> None:
    """Add ``import-vehicle``."""
    p = subparsers.add_parser(
        "import-vehicle", help="convert a vehicle log (MDF4 .mf4, MAT, HDF5 or CSV) into a vehsim vehicle test",
        description="Map a logger's channels onto vehsim's vehicle-test columns, convert units, resample every "
                    "channel onto one time base (method printed), validate signs and units as read_vehicle_test "
                    "does, and write the test atomically.")
    p.add_argument("file", metavar="FILE", type=INPUT_FILE, help="the log: .mf4 (needs asammdf: pip install 'vehsim[mdf]'), .mat, .h5 or .csv")
    p.add_argument("--map", required=True, metavar="MAP.toml|vehsim", type=PROFILE_SOURCE,
                   help="channel map (TOML; shipped example: example_logger) or 'vehsim' for vehsim's own layout")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="run conditions: tire=nordic snow=D7 snow_depth_m=0.025 brake_gain_front_Nm_per_bar=20 ...")
    p.add_argument("--group", default=None, metavar="PATH",
                   help="MAT/HDF5 logs: the struct or group holding the channels; overrides the map's [map] group")
    p.add_argument("--out", required=True, metavar="RUN.csv", help="output vehicle test, .csv or .h5")
    p.set_defaults(func=_run, outputs={"out": "table"})
