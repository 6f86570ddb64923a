"""The noise floor of a residual: the error a perfect model would still have (a leaf module).

Used by the fit (the robust loss's scale), the data reduction and both diagnoses (rig and vehicle);
:func:`correlation_length` sets the blocks of the rig diagnosis's held-out tests.
"""

from __future__ import annotations

import numpy as np

__all__ = ["noise_floor", "white_noise_level", "oscillation_variance", "correlation_length", "autocorrelation",
           "projection_inflation"]


def noise_floor(residual, sweep_ids, cells=None, load=None) -> float:
    """The noise floor of a residual [N]: the white noise and, given ``cells``, the slow rig oscillation.

    ``floor^2 = sigma_w^2 + sigma_c^2``: ``sigma_w`` the white noise (:func:`white_noise_level`, second
    differences), ``sigma_c^2`` the variance of the slow, correlated noise (:func:`oscillation_variance`:
    what stays of the residual about its fits ``a + b load`` per condition cell ``cells``, pooled over
    the sweeps, at most ``sigma_w^2``). Without ``cells`` (or with one sweep per cell, where an oscillation cannot be
    told from a model error) ``sigma_c = 0`` and the floor is the white noise. docs/diagnosis.md,
    "Noise floor".
    """
    white = white_noise_level(residual, sweep_ids)
    if cells is None:
        return white
    return float(np.sqrt(white**2 + oscillation_variance(residual, sweep_ids, cells, white, load)))


def oscillation_variance(residual, sweep_ids, cells, white: float | None = None, load=None) -> float:
    """Variance of the slow rig oscillation in a residual [N^2], at most the white noise's.

    ``cells`` group the samples by rig condition (slip bin and test, pooled over the sweeps at every
    load). A model error is a function of the condition: within a cell it is the same in every sweep,
    up to a trend in the load (an effect force grows with the load), so a fit ``a + b Fz`` per cell
    (with ``load``; ``a`` alone without) takes it out. A rig oscillation has another phase in every
    sweep: about the cell fits, ``dev`` keeps ``(1 - p/J)`` of its variance (``J`` sweeps per cell,
    ``p`` fitted coefficients; the oscillation is about constant over a cell's run of consecutive
    samples in one sweep) and white noise ``(1 - p K/n)`` of its own (``K`` cells, ``n`` samples).
    Hence

    ``sigma_c^2 = (mean(dev^2) - sigma_w^2 (1 - p K / n)) J / (J - p)``, clipped to ``[0, sigma_w^2]``.

    The upper clip is the stated assumption of the residual-structure test
    (:mod:`vehsim.analysis.residuals`): a rig oscillation at most as strong as the white noise; it keeps
    a model error whose shape changes with the load other than linearly from raising the floor by
    more than a factor sqrt(2). ``J <= p`` (too few sweeps per cell to tell an oscillation from a
    model error): ``p`` falls to 1 (the cell mean), and to 0 for ``J < 2``.
    """
    r = np.asarray(residual, float)
    s = np.asarray(sweep_ids)
    if r.size < 4:
        return 0.0
    w2 = (white_noise_level(r, s) if white is None else float(white)) ** 2
    _, c = np.unique(np.asarray(cells), return_inverse=True)
    pairs = np.unique(np.stack([c, s]), axis=1)[0]
    per_cell = np.bincount(pairs)
    J = float(np.median(per_cell[per_cell > 0]))
    p = 2 if load is not None and J >= 3 else 1
    if J < 2:
        return 0.0
    dev = np.empty_like(r)
    x = None if p == 1 else np.asarray(load, float)
    for k in range(int(c.max()) + 1):
        m = c == k
        if p == 1 or np.ptp(x[m]) <= 0:
            dev[m] = r[m] - r[m].mean()
        else:
            A = np.stack([np.ones(int(m.sum())), (x[m] - x[m].mean()) / np.ptp(x[m])], axis=1)
            coef, *_ = np.linalg.lstsq(A, r[m], rcond=None)
            dev[m] = r[m] - A @ coef
    K = int(c.max()) + 1
    excess = (float(np.mean(dev**2)) - w2 * (1.0 - p * K / r.size)) * J / (J - p)
    return float(np.clip(excess, 0.0, w2))


def white_noise_level(residual, sweep_ids) -> float:
    """White-noise level of a residual from second differences within sweeps [N].

    ``sigma^2 ~= mean((r_i+1 - 2 r_i + r_i-1)^2) / 6`` over consecutive samples of each sweep (file
    order), leaving out differences beyond 5 robust standard deviations (outliers). For white noise
    this is its variance; a model error that is smooth from sample to sample (linear over three
    samples) cancels, so the figure hardly depends on the model whose residual it is (on the
    shipped examples single, double and multi give it within 1 %). A sinusoidal disturbance of
    period P samples counts with the fraction ``(2 - 2 cos(2 pi / P))^2 / 6`` of its power: a slow
    rig oscillation (P of tens of samples) is not in this figure; :func:`noise_floor` adds it.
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


#: Lags at most: on a densely sampled sweep (thousands of rows) the partial sums of white noise's
#: autocorrelation wander for thousands of lags, and their peak would make a few huge blocks.
MAX_LAGS = 64


def correlation_length(residual, sweep_ids, max_length: int | None = None) -> int:
    """Samples over which a residual stays correlated: one more than the lag at which its
    cumulated autocorrelation within sweeps peaks.

    ``rho_k`` is pooled over sweeps (pairs of samples ``k`` apart in file order within one sweep),
    uncentred (a per-sweep offset counts as correlation); ``L = 1 + argmax_k sum_{j <= k} rho_j``
    (1 when no partial sum is positive). For a rig oscillation of period P samples this is about
    P / 4, the end of the positive lobe (the negative lobe beyond only lowers the variance of a
    block sum, so blocks of this length are conservative); the peak of the partial sums, unlike the
    first lag with ``rho_k <= 0``, is not cut short when white noise makes each ``rho_k`` small and
    noisy (an oscillation with a tenth of the noise's power). A smooth model error in the residual
    lengthens it. Lags up to ``max_length`` (default half the median sweep length, so every sweep
    keeps two blocks; at most :data:`MAX_LAGS`).
    """
    rho = autocorrelation(residual, sweep_ids, max_length)
    if rho.size == 0:
        return 1
    partial = np.cumsum(rho)
    k = int(np.argmax(partial))
    return k + 2 if partial[k] > 0 else 1


def autocorrelation(residual, sweep_ids, max_length: int | None = None) -> np.ndarray:
    """``rho_k``, ``k = 1 .. K``, of a residual within sweeps (file order; uncentred, pooled over the
    sweeps; ``K`` = ``max_length`` or half the median sweep length, at most :data:`MAX_LAGS`)."""
    r = np.asarray(residual, float)
    s = np.asarray(sweep_ids)
    if r.size < 4:
        return np.zeros(0)
    _, counts = np.unique(s, return_counts=True)
    cap = int(max_length) if max_length is not None else max(1, min(int(np.median(counts)) // 2, MAX_LAGS))
    energy = float(r @ r) / r.size
    if energy <= 0:
        return np.zeros(0)
    out = []
    for k in range(1, min(cap, r.size - 1) + 1):
        same = s[k:] == s[:-k]
        if not same.any():
            break
        out.append(float(np.mean(r[k:][same] * r[:-k][same])) / energy)
    return np.asarray(out)


def projection_inflation(residual, direction, sweep_ids) -> float:
    """Variance inflation of the noise's projection on ``direction`` by its correlation within sweeps.

    ``Var(d . e) = sigma^2 d^T R d`` for noise ``e`` of correlation matrix ``R``; white noise has
    ``d^T d``. Returns ``d^T R d / d^T d`` (at least 1), ``R`` from the residual's autocorrelation
    ``rho_k`` within sweeps (:func:`autocorrelation`) up to its :func:`correlation_length`. The nested
    F-test of a candidate whose fitted change is ``d`` divides its F by this: a slow rig oscillation
    projects onto a smooth effect far more than white noise of the same power.
    """
    r = np.asarray(residual, float)
    d = np.asarray(direction, float)
    s = np.asarray(sweep_ids)
    dd = float(d @ d)
    energy = float(r @ r) / max(r.size, 1)
    if dd <= 0 or energy <= 0 or r.size < 4:
        return 1.0
    total = dd
    rho = autocorrelation(r, s)[: correlation_length(r, s) - 1]
    for k, rho_k in enumerate(rho, start=1):
        same = s[k:] == s[:-k]
        total += 2.0 * rho_k * float(np.sum(d[k:][same] * d[:-k][same]))
    return float(max(total / dd, 1.0))
