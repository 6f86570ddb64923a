"""Parameter sweeps: a declarative TOML spec, run locally or on Dask, resumable HDF5 results.

>>> from vehsim.sweep import load_spec, run_sweep, read_results      # doctest: +SKIP
>>> spec = load_spec("examples/sweeps/tire_void_ratio.toml")       # doctest: +SKIP
>>> report = run_sweep(spec, "results.h5")  # all cores, progress bar  # doctest: +SKIP
>>> cases = read_results("results.h5")                              # doctest: +SKIP

See ``docs/sweeps.md`` for the spec format and the crash-safe results file.
"""

from .cases import CaseResult, run_case, tire_characteristics
from .runner import SweepAborted, SweepInterrupted, SweepReport, run_sweep
from .spec import KINDS, Case, SpecError, SweepSpec, load_spec, parameter_names, parse_spec
from .store import ResultsFileError, SpecMismatchError, StoreError, StoredCase, StoreLockedError, SweepStore, read_results

__all__ = [
    "KINDS", "Case", "SpecError", "SweepSpec", "load_spec", "parse_spec", "parameter_names",
    "CaseResult", "run_case", "tire_characteristics", "SweepReport", "run_sweep", "SweepInterrupted",
    "SweepAborted", "StoredCase", "SweepStore", "read_results", "StoreError", "StoreLockedError",
    "ResultsFileError", "SpecMismatchError",
]
