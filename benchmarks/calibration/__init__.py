"""Calibration of ``vehsim.diagnose`` (issue 14, item 6): rig-file ensembles from independent
physics (:mod:`.physics`, no vehsim import), the rig and its noise (:mod:`.rig`), and the oracle
likelihood-ratio test within the true model family (:mod:`.oracle`). Driver:
``benchmarks/diagnosis_calibration.py``."""
