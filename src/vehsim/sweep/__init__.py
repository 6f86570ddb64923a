"""Parameter sweeps: a declarative TOML spec, run locally or on Dask, resumable HDF5 results.

>>> from vehsim.sweep import load_spec, run_sweep, read_results      # doctest: +SKIP
>>> spec = load_spec("examples/sweeps/tire_void_ratio.toml")       # doctest: +SKIP
>>> report = run_sweep(spec, "results.h5")  # all cores, progress bar  # doctest: +SKIP
>>> cases = read_results("results.h5")                              # doctest: +SKIP

See ``docs/sweeps.md`` for the spec format and the crash-safe results file.
"""

from .._lazy import attach

_EXPORTS = {
    **dict.fromkeys(("CaseResult", "run_case", "tire_characteristics"), ".cases"),
    **dict.fromkeys(("SweepAborted", "SweepInterrupted", "SweepReport", "run_sweep"), ".runner"),
    **dict.fromkeys(("KINDS", "Case", "SpecError", "SweepSpec", "load_spec", "parameter_names", "parse_spec"), ".spec"),
    **dict.fromkeys(("ResultsFileError", "SpecMismatchError", "StoreError", "StoredCase", "StoreLockedError",
                     "SweepStore", "read_results"), ".store"),
}
# imported on first use (vehsim._lazy, SPEC 1): the CLI's parser reads the spec module only, and
# the runner's engines and Dask load when a sweep runs
__getattr__, __dir__ = attach(__name__, _EXPORTS)

__all__ = [
    "KINDS", "Case", "SpecError", "SweepSpec", "load_spec", "parse_spec", "parameter_names",
    "CaseResult", "run_case", "tire_characteristics", "SweepReport", "run_sweep", "SweepInterrupted",
    "SweepAborted", "StoredCase", "SweepStore", "read_results", "StoreError", "StoreLockedError",
    "ResultsFileError", "SpecMismatchError",
]
