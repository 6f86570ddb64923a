"""Where a body signal's peak can be: the candidate search of
:meth:`vehsim.vehicle.simulate.LazyBodySignals.peak_abs`, in one compiled pass.

A compiled run's body signals (``ax, ay, Mz``) come from the right-hand side's derivatives. A
metric needs only their peak, so :meth:`~vehsim.vehicle.simulate.LazyBodySignals.peak_abs`
estimates every inner sample from the states' central differences and evaluates the right-hand
side at the candidates only. This module is that estimate and the choice of the candidates, the
same operations in the same order as the numpy expressions they replace (so the same candidates,
to the bit), in one loop compiled with numba: measured 55 us less per run of a sweep than the
~20 numpy passes over the samples (docs/performance.md, round 12).
"""

from __future__ import annotations

import numpy as np

__all__ = ["peak_candidates", "BODY_SIGNAL_CODES"]

#: The code of each body signal in :func:`peak_candidates` (``kind``).
BODY_SIGNAL_CODES = {"ax": 0, "ay": 1, "Mz": 2}


def peak_candidates(t, vx, vy, r, kind, yaw_inertia_kgm2, margin_share):
    """The inner samples where ``max |signal|`` can be, from the states' central differences.

    The estimate of inner sample ``j`` (1 to n - 2) inverts :func:`~vehsim.vehicle.laws.body_law`
    with central differences: ``ax = dvx/dt - vy r``, ``ay = dvy/dt + vx r``, ``Mz = I_z dr/dt``.
    A candidate is a sample whose ``|estimate|`` plus four times the largest second difference
    of the estimates at it and its neighbours is within ``margin`` of the largest ``|estimate|``,
    ``margin = margin_share * top + 1e-12``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    vx, vy, r : ndarray, shape (n,)
        Body velocities [m/s] and yaw rate [rad/s] at the samples.
    kind : int
        The signal, :data:`BODY_SIGNAL_CODES`.
    yaw_inertia_kgm2 : float
        ``I_z`` (for ``Mz``).
    margin_share : float
        The margin as a share of the largest estimate.

    Returns
    -------
    count : int
        Number of candidates; -1 when there is no estimate (fewer than three samples, samples
        not strictly increasing, an estimate not finite): then every sample must be evaluated.
    index : ndarray of int64, shape (count,)
        The candidates, as indices of the inner samples (sample ``index + 1``), increasing.
    estimate : ndarray, shape (count,)
        Their estimates.
    margin : float
    """
    n = t.shape[0]
    m = n - 2
    if m < 1:
        return -1, np.zeros(0, np.int64), np.zeros(0), 0.0
    for j in range(m):
        if not t[j + 2] - t[j] > 0.0:
            return -1, np.zeros(0, np.int64), np.zeros(0), 0.0
    estimate = np.empty(m)
    for j in range(m):
        dt = t[j + 2] - t[j]
        if kind == 0:
            value = (vx[j + 2] - vx[j]) / dt - vy[j + 1] * r[j + 1]
        elif kind == 1:
            value = (vy[j + 2] - vy[j]) / dt + vx[j + 1] * r[j + 1]
        else:
            value = (r[j + 2] - r[j]) / dt * yaw_inertia_kgm2
        if not np.isfinite(value):
            return -1, np.zeros(0, np.int64), np.zeros(0), 0.0
        estimate[j] = value
    # the second differences: wiggle[k] for k = 2 .. m - 1 (zero at 0, 1, m, m + 1), as an array
    # of m + 2 padded with zeros, then at each estimate j the largest of wiggle[j .. j + 2]
    wiggle = np.zeros(m + 2)
    for k in range(2, m):
        wiggle[k] = abs(estimate[k] - 2.0 * estimate[k - 1] + estimate[k - 2])
    top = abs(estimate[0])
    for j in range(1, m):
        top = max(top, abs(estimate[j]))
    margin = margin_share * top + 1e-12
    floor = top - margin
    index = np.empty(m, np.int64)
    count = 0
    for j in range(m):
        around = max(max(wiggle[j + 2], wiggle[j]), wiggle[j + 1])
        if abs(estimate[j]) + 4.0 * around >= floor:
            index[count] = j
            count += 1
    near = np.empty(count)
    for c in range(count):
        near[c] = estimate[index[c]]
    return count, index[:count].copy(), near, margin


_COMPILED = []


def compiled_peak_candidates():
    """:func:`peak_candidates` compiled with numba (cached on disk), or the Python function itself
    where numba cannot be imported (the same results, slower)."""
    if not _COMPILED:
        try:
            import numba  # lazy: numba only for a compiled run's signals
        except ImportError:  # pragma: no cover - numba is a dependency of the compiled engine
            _COMPILED.append(peak_candidates)
        else:
            _COMPILED.append(numba.njit(cache=True, nogil=True, error_model="numpy")(peak_candidates))
    return _COMPILED[0]
