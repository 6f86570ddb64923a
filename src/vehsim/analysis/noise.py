"""The noise floor of a residual: the error a perfect model would still have (a leaf module).

Used by the fit (the robust loss's scale), the data reduction and both diagnoses (rig and vehicle);
:func:`correlation_length` sets the blocks of the rig diagnosis's held-out tests.
"""

from __future__ import annotations

import numpy as np

__all__ = ["noise_floor", "white_noise_level", "oscillation_share", "mirrored_oscillation_share",
           "correlation_length", "autocorrelation", "projection_inflation"]


def noise_floor(residual, sweep_ids, oscillation_share: float = 0.0) -> float:
    """The noise floor of a residual [N]: white noise and slow rig oscillation.

    ``floor = sigma_w sqrt(1 + c)``: ``sigma_w`` the white noise (:func:`white_noise_level`, second
    differences within sweeps), ``c`` the slow oscillation's variance over the white noise's
    (:func:`oscillation_share`, measured where the rig's force is known to be zero; 0 where no
    such samples are). docs/diagnosis.md, "Noise floor".
    """
    return white_noise_level(residual, sweep_ids) * float(np.sqrt(1.0 + max(float(oscillation_share), 0.0)))


def oscillation_share(force, sweep_ids, min_samples: int = 8) -> float:
    """Variance of the slow noise over the white noise's, in a force channel whose true value is
    constant along each sweep (the lateral force of a slip-ratio sweep at zero slip angle).

    In sweep ``j`` (``n_j`` samples, white level ``w_j`` from second differences) the force about its
    mean keeps white noise ``(n_j - 1) w_j^2`` and a slow oscillation (period shorter than the sweep)
    almost whole, so ``c = (sum_j sum_i (f_ij - mean_j)^2 - sum_j (n_j - 1) w_j^2) / sum_j n_j w_j^2``
    (pooled over the sweeps: white noise that grows with the load weighs as much as it is),
    clipped to ``[0, 1]`` (the residual-structure test's assumption: a rig oscillation at most as
    strong as the white noise). The sweep mean takes the constant (conicity, ply steer); an
    oscillation's part in it (a few % of its variance for a period of half to one sweep) is not
    counted. Sweeps shorter than ``min_samples`` are left out; none left, or no white noise: 0.
    """
    f = np.asarray(force, float)
    s = np.asarray(sweep_ids)
    about, white, weight = 0.0, 0.0, 0.0
    for j in np.unique(s):
        x = f[s == j]
        if x.size < min_samples or not np.all(np.isfinite(x)):
            continue
        w2 = white_noise_level(x, np.zeros(x.size)) ** 2
        about += float(np.sum((x - x.mean()) ** 2))
        white += (x.size - 1) * w2
        weight += x.size * w2
    if weight <= 0:
        return 0.0
    return float(np.clip((about - white) / weight, 0.0, 1.0))


def mirrored_oscillation_share(Fx, Fy, slip_angle, slip_ratio, load, sweep_ids, min_pairs: int = 8) -> float:
    """Variance of the slow noise over the white noise's, from the symmetry of a tire in slip angle.

    A tire (no camber) has ``Fy(s, -alpha) = -Fy(s, alpha) + 2 F_0`` (``F_0`` conicity and ply-steer
    force, constant along a sweep) and ``Fx(s, -alpha) = Fx(s, alpha)``. So in every sweep the samples at
    mirrored slip angles (``alpha_j = -alpha_i != 0``, the same slip ratio) give sequences whose true
    value is a constant: the even part ``(Fy_i + Fy_j) / 2`` and the odd part ``(Fx_i - Fx_j) / 2``.
    Where the recorded load differs between the two samples, the force's change with load adds about
    ``(z_i - z_j) / z_mean`` times the pair's other part ``(Fy_i - Fy_j) / 2`` (``(Fx_i + Fx_j) / 2``)
    times a load exponent; that product is a regressor per sweep, its coefficient fitted (1 for a
    force proportional to the load). What varies beyond is noise: white, ``w^2 / 2``
    of the force's, and the part of a slow oscillation that is even (Fy) or odd (Fx) about the
    sweep's middle, on average half of it (``sin(w T) / (w T)`` of it more or less for a period
    near the sweep's length T). ``c`` is then :func:`oscillation_share`'s formula over these
    sequences (ordered by ``|alpha|``; the white level from their second differences), pooled over
    sweeps and both forces, less the degrees of freedom of the fitted constant and load term.

    A ply steer that shifts the curve in slip angle (``Fy(alpha + delta)``, not a force offset) adds
    ``delta dFy/dalpha`` to the even part, which this counts as oscillation. Sweeps without mirrored
    pairs (within 1e-3 of the sweep's largest angle) give nothing; none in the file: 0.
    """
    Fx, Fy, a, s, z, ids = (np.asarray(v, float if k < 5 else None) for k, v in
                            enumerate((Fx, Fy, slip_angle, slip_ratio, load, sweep_ids)))
    about, white, weight = 0.0, 0.0, 0.0
    order = np.argsort(ids, kind="stable")                  # each sweep's rows in file order
    _, starts = np.unique(ids[order], return_index=True)
    for idx in np.split(order, starts[1:]):
        i, k = _mirrored_pairs(a[idx], s[idx])
        if i.size < min_pairs:
            continue
        i, k = idx[i], idx[k]
        zbar = float(np.mean(z[idx]))
        if not (zbar > 0 and np.all(z[i] > 0) and np.all(z[k] > 0)):
            continue
        dz = (z[i] - z[k]) / zbar
        for f, sign in ((Fy, 1.0), (Fx, -1.0)):
            h = 0.5 * (f[i] + sign * f[k])                  # constant for a symmetric tire at one load
            if not np.all(np.isfinite(h)):
                continue
            basis = [np.ones(h.size)]
            if np.ptp(dz) > 1e-9:                           # F(alpha, z_i) - F(alpha, z_k) ~ dF/dz (z_i - z_k)
                basis.append(0.5 * (f[i] - sign * f[k]) * dz)
            X = np.column_stack(basis)
            fit = h - X @ np.linalg.lstsq(X, h, rcond=None)[0]
            w2 = white_noise_level(fit, np.zeros(h.size)) ** 2
            about += float(fit @ fit)
            white += (h.size - X.shape[1]) * w2
            weight += h.size * w2
    if weight <= 0:
        return 0.0
    return float(np.clip((about - white) / weight, 0.0, 1.0))


def _mirrored_pairs(alpha, slip_ratio):
    """Indices ``(i, k)`` of sample pairs with ``alpha_i > 0`` and ``alpha_k = -alpha_i`` (within 1e-3
    of the largest |alpha|) at the same slip ratio (within 1e-3 of the largest |s|, or 1e-6), each
    sample used once, ordered by ``alpha_i``."""
    top = float(np.max(np.abs(alpha))) if alpha.size else 0.0
    if top <= 0:
        return np.zeros(0, int), np.zeros(0, int)
    tol = 1e-3 * top
    tol_s = max(1e-3 * float(np.max(np.abs(slip_ratio))), 1e-6)
    pos = np.flatnonzero(alpha > tol)
    neg = np.flatnonzero(alpha < -tol)
    if pos.size == 0 or neg.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    pos = pos[np.argsort(alpha[pos], kind="stable")]
    order = np.argsort(-alpha[neg], kind="stable")
    mirror = -alpha[neg][order]                                     # ascending
    at = np.clip(np.searchsorted(mirror, alpha[pos]), 1, mirror.size - 1) if mirror.size > 1 else np.zeros(pos.size, int)
    lo = np.clip(at - 1, 0, mirror.size - 1)
    best = np.where(np.abs(mirror[lo] - alpha[pos]) <= np.abs(mirror[at] - alpha[pos]), lo, at)
    k = neg[order][best]
    ok = (np.abs(alpha[k] + alpha[pos]) <= tol) & (np.abs(slip_ratio[k] - slip_ratio[pos]) <= tol_s)
    i, k = pos[ok], k[ok]
    _, first = np.unique(k, return_index=True)                      # each mirror sample once
    keep = np.sort(first)
    return i[keep], k[keep]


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
