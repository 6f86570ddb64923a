"""vehsim: vehicle dynamics on winter roads with physical snow tire models.

The entry points of every job are flat at the top, as in scipy, python-control and lmfit::

    import vehsim

    tire = vehsim.make_tire("double", tire_set="nordic")
    run = vehsim.simulate(vehsim.make_maneuver("sine-steer"), tire=tire)
    data = vehsim.read_measurements("rig.csv")
    print(vehsim.diagnose(data, base="double").verdict)

``docs/api.md`` lists them (it is generated from ``__all__`` by ``scripts/api_doc.py``). Each name
is imported on first use, so ``import vehsim`` itself loads no numerical library; the subpackages
(``vehsim.tires``, ``vehsim.vehicle``, ``vehsim.analysis``, ...) hold the rest of the API.
"""

from ._lazy import attach
from ._version import __version__

#: (section of docs/api.md, module, names): where each top-level name comes from.
_API_SECTIONS = (
    ("Tires and snow", ".tires", ("make_tire", "TireModel")),
    ("Tires and snow", ".snow", ("get_snow", "SnowMaterial", "SNOW_TYPES")),
    ("Manoeuvres", ".maneuvers", ("make_maneuver", "MANEUVERS")),
    ("Vehicle and simulation", ".vehicle", ("VehicleParams", "load_vehicle", "simulate")),
    ("Vehicle and simulation", ".vehicle.batch", ("simulate_batch",)),
    ("Vehicle and simulation", ".compare", ("run_comparison",)),
    ("Measurements in", ".measurements", ("read_measurements", "write_measurements", "MeasurementError")),
    ("Measurements in", ".measurements.importers", ("import_rig_file",)),
    ("Measurements in", ".measurements.vehicle", ("read_vehicle_measurements",)),
    ("Measurements in", ".analysis.synthetic", ("make_synthetic",)),
    ("Measurements in", ".measurements.examples", ("example_path",)),
    ("Fit, residuals, diagnosis", ".analysis.fit", ("fit_model",)),
    ("Fit, residuals, diagnosis", ".analysis.residuals", ("residual_structure", "residual_regions")),
    ("Fit, residuals, diagnosis", ".analysis.diagnosis", ("diagnose",)),
    ("Fit, residuals, diagnosis", ".analysis.ladder", ("ladder",)),
    ("Vehicle against measurements", ".measurements.vehicle", ("compare_vehicle",)),
    ("Sweeps", ".sweep", ("load_spec", "run_sweep", "read_results")),
    ("Linear analysis", ".analysis.linear", ("analyze",)),
    ("Results and files", ".io.results", ("save_results", "load_results")),
    ("Results and files", ".io.tir", ("read_tir",)),
)

_EXPORTS = {name: module for _, module, names in _API_SECTIONS for name in names}
_SUBPACKAGES = ("analysis", "io", "maneuvers", "measurements", "snow", "sweep", "tires", "vehicle")

__all__ = [*_EXPORTS, "__version__"]
__getattr__, __dir__ = attach(__name__, _EXPORTS, _SUBPACKAGES)
