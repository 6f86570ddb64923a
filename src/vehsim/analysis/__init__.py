"""Analysis of models and measurements: fitting, residuals, diagnosis, the ladder, linear analysis.

>>> from vehsim.analysis import fit_model, diagnose, make_synthetic     # doctest: +SKIP

Names are imported on first use (see :mod:`vehsim._lazy`). The function ``ladder`` is
``vehsim.ladder`` or ``vehsim.analysis.ladder.ladder``: here ``ladder`` is its module.
"""

from .._lazy import attach

_EXPORTS = {
    **dict.fromkeys(("fit_model", "FitProblem", "FitResult"), ".fit"),
    **dict.fromkeys(("noise_floor",), ".noise"),
    **dict.fromkeys(("residual_regions", "residual_structure", "plot_fit", "plot_residuals"), ".residuals"),
    **dict.fromkeys(("diagnose", "Diagnosis"), ".diagnosis"),
    **dict.fromkeys(("Ladder", "plot_ladder"), ".ladder"),
    **dict.fromkeys(("BUILTIN_CANDIDATES", "DEFAULT_CANDIDATES", "Candidate", "get_candidates", "load_user_effect",
                     "model_builder"), ".candidates"),
    **dict.fromkeys(("identifiability_report",), ".identifiability"),
    **dict.fromkeys(("make_synthetic", "HIDDEN_DEFAULTS"), ".synthetic"),
    **dict.fromkeys(("analyze", "LinearAnalysis", "single_track", "linearize_two_track", "cornering_stiffness",
                     "understeer_gradient", "steady_state_yaw_gain"), ".linear"),
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = attach(__name__, _EXPORTS)
