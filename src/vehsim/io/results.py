"""Simulation results in HDF5: every time series with its unit, all parameters as attributes.

Layout (one file holds one or many runs)::

    /                       attrs: format = "vehsim.results", version = 1, wheel_order = "FL,FR,RL,RR"
    /runs/<key>/            attrs: maneuver, vehicle, tire, road (JSON), method, rtol, atol,
                                   success, message, nfev, wall_time_s
        t                   (n,)   unit "s"
        states/<name>       (n,)   unit per state
        signals/<name>      (n,)   ax, ay, Mz, speed, sideslip
        wheels/<quantity>   (n, 4) Fx, Fy, Fz, slip_ratio, ... (columns FL, FR, RL, RR)
        contributions/<effect>/Fx, Fy   (n, 4) [N]
        events/<name>       event times [s]
        metrics             attrs: name -> float

The attributes of a run group are enough to run it again (:func:`rerun`), provided its tire is a
built-in composition. Files are written under a temporary name in the target folder and then
``os.replace``-d, so a reader never sees a half-written file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import h5py
import numpy as np

from .atomic import atomic_path
from .hdf5 import read_hdf5

__all__ = ["save_results", "load_results", "rerun", "atomic_path"]

FORMAT = "vehsim.results"
VERSION = 1
_JSON_ATTRS = ("maneuver", "vehicle", "tire", "road")


def _units():
    from ..vehicle.simulate import SIGNAL_UNITS, WHEEL_QUANTITIES  # lazy: vehsim.io does not load the simulator
    from ..vehicle.two_track import STATE_UNITS  # lazy: vehsim.io does not load the simulator
    return STATE_UNITS, SIGNAL_UNITS, WHEEL_QUANTITIES


def _write_run(group, result):
    state_units, signal_units, wheel_units = _units()
    for key, value in result.attrs.items():
        group.attrs[key] = json.dumps(value) if key in _JSON_ATTRS else value
    group.attrs["success"] = bool(result.success)
    group.attrs["message"] = str(result.message)
    group.attrs["nfev"] = int(result.nfev)
    group.attrs["wall_time_s"] = float(result.wall_time_s)
    group.create_dataset("t", data=result.t).attrs["unit"] = "s"
    for sub, data, units in (("states", result.states, state_units), ("signals", result.signals, signal_units),
                             ("wheels", result.wheels, wheel_units)):
        g = group.create_group(sub)
        for name, values in data.items():
            ds = g.create_dataset(name, data=np.asarray(values, float), compression="gzip", compression_opts=4)
            ds.attrs["unit"] = units.get(name, "1")
    g = group.create_group("contributions")
    for effect, (fx, fy) in result.contributions.items():
        ge = g.create_group(effect)
        for comp, values in (("Fx", fx), ("Fy", fy)):
            ds = ge.create_dataset(comp, data=np.asarray(values, float), compression="gzip", compression_opts=4)
            ds.attrs["unit"] = "N"
    g = group.create_group("events")
    for name, times in result.events.items():
        g.create_dataset(name, data=np.asarray(times, float)).attrs["unit"] = "s"
    m = group.create_group("metrics")
    for name, value in result.metrics.items():
        m.attrs[name] = float(value)


def save_results(path, results, metadata: Mapping | None = None) -> Path:
    """Write one :class:`~vehsim.vehicle.SimulationResult` or a ``{key: result}`` mapping to HDF5.

    Parameters
    ----------
    path : str or Path
        Target file; written atomically.
    results : SimulationResult or mapping of str -> SimulationResult
        A single result is stored under the key ``"run"``. Keys may contain ``/`` to nest
        (e.g. ``"sine-steer/multi"``).
    metadata : mapping, optional
        Extra file attributes (JSON-encoded if not scalar).

    Returns
    -------
    Path
        ``path``.
    """
    if not isinstance(results, Mapping):
        results = {"run": results}
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = VERSION
            f.attrs["wheel_order"] = "FL,FR,RL,RR"
            for key, value in dict(metadata or {}).items():
                f.attrs[key] = value if isinstance(value, (int, float, str, bool)) else json.dumps(value)
            runs = f.create_group("runs")
            for key, result in results.items():
                _write_run(runs.create_group(key), result)
    return path


def _read_group(g):
    return {name: g[name][()] for name in g}


def _read_run(group):
    from ..vehicle.simulate import SimulationResult  # lazy: vehsim.io does not load the simulator

    attrs = {}
    for key, value in group.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        if key in _JSON_ATTRS and isinstance(value, str):
            value = json.loads(value)
        elif isinstance(value, np.generic):
            value = value.item()
        attrs[key] = value
    run_attrs = {k: attrs[k] for k in ("maneuver", "vehicle", "tire", "road", "method", "rtol", "atol") if k in attrs}
    contributions = {e: (group["contributions"][e]["Fx"][()], group["contributions"][e]["Fy"][()])
                     for e in group["contributions"]}
    return SimulationResult(
        t=group["t"][()], states=_read_group(group["states"]), wheels=_read_group(group["wheels"]),
        contributions=contributions, signals=_read_group(group["signals"]),
        metrics={k: float(v) for k, v in group["metrics"].attrs.items()}, success=bool(attrs["success"]),
        message=str(attrs["message"]), events=_read_group(group["events"]), attrs=run_attrs,
        nfev=int(attrs.get("nfev", 0)), wall_time_s=float(attrs.get("wall_time_s", 0.0)))


def _run_keys(group, prefix=""):
    keys = []
    for name, item in group.items():
        key = f"{prefix}{name}"
        if "t" in item and isinstance(item["t"], h5py.Dataset):
            keys.append(key)
        else:
            keys.extend(_run_keys(item, key + "/"))
    return keys


def load_results(path) -> dict:
    """Read every run of a file written by :func:`save_results`: ``{key: SimulationResult}``.

    Parameters
    ----------
    path : str or Path
        A file written by :func:`save_results` (``vehsim compare`` writes ``results.h5``).

    Returns
    -------
    dict of str to SimulationResult
        Every stored run, keyed as it was saved (``"sine-steer/D7/multi"``); :func:`rerun`
        repeats one from its attributes.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {str(path)!r} does not exist")
    with read_hdf5(path, ValueError, "results file") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{str(path)!r} is not a vehsim results file (format attribute {f.attrs.get('format')!r})")
        return {key: _read_run(f["runs"][key]) for key in _run_keys(f["runs"])}


def rerun(path, key: str | None = None):
    """Run the simulation stored under ``key`` again from the file's attributes alone."""
    from ..vehicle.simulate import simulate_from_attrs  # lazy: vehsim.io does not load the simulator

    runs = load_results(path)
    if key is None:
        if len(runs) != 1:
            raise ValueError(f"{str(path)!r} holds {len(runs)} runs; name one of {sorted(runs)}")
        key = next(iter(runs))
    if key not in runs:
        raise KeyError(f"no run {key!r} in {str(path)!r}; it has {sorted(runs)}")
    return simulate_from_attrs(runs[key].attrs)
