"""The noise floor of a residual: the error a perfect model would still have (a leaf module).

Used by the fit (the robust loss's scale), the data reduction and both diagnoses (rig and vehicle).
"""

from __future__ import annotations

import numpy as np

__all__ = ["noise_floor"]


def noise_floor(residual, sweep_ids) -> float:
    """Noise level of a residual from second differences within sweeps [N].

    ``sigma^2 ~= mean((r_i+1 - 2 r_i + r_i-1)^2) / 6`` over consecutive samples of each sweep (file
    order), leaving out differences beyond 5 robust standard deviations (outliers). For white noise
    this is its variance; a model error that is smooth from sample to sample (linear over three
    samples) cancels, so the figure hardly depends on the model whose residual it is (on the
    shipped examples single, double and multi give it within 1 %). A sinusoidal disturbance of
    period P samples counts with the fraction ``(2 - 2 cos(2 pi / P))^2 / 6`` of its power: a slow
    rig oscillation (P of tens of samples) counts as model error, not as noise.
    """
    r = np.asarray(residual, float)
    s = np.asarray(sweep_ids)
    if r.size < 3:
        return float(np.std(r))
    same = (s[2:] == s[1:-1]) & (s[1:-1] == s[:-2])
    d = (r[2:] - 2.0 * r[1:-1] + r[:-2])[same]
    if d.size < 3:
        return float(np.std(r))
    robust = 1.4826 * np.median(np.abs(d - np.median(d)))
    kept = d[np.abs(d) <= 5 * robust] if robust > 0 else d
    return float(np.sqrt(np.mean(kept**2) / 6.0))
