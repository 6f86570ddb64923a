"""The channels a reader found in a file: a leaf module, imported by every reader of rig files
(:mod:`vehsim.measurements.importers` for text, :mod:`vehsim.measurements.containers` for MAT and
HDF5) and by nothing they import."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RigChannels"]


@dataclass(frozen=True)
class RigChannels:
    """Channels read from a rig file: name -> values (float, or str for text) and name -> unit
    (``None`` where the file does not say)."""

    values: dict
    units: dict
    source: str
    notes: tuple[str, ...] = ()
    #: what the file was read as, where not the profile's text layout (a MAT or HDF5 container)
    layout: str = ""
