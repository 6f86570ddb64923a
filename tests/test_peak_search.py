"""The compiled candidate search of LazyBodySignals.peak_abs (vehsim.vehicle.peak_search) against
the numpy expressions it replaced, written out here: the same candidates, estimates and margin, to
the bit, on trajectories made by the test (smooth, stepped, noisy, short, broken)."""

from __future__ import annotations

import numpy as np
import pytest

from vehsim.vehicle.peak_search import BODY_SIGNAL_CODES, compiled_peak_candidates, peak_candidates

MARGIN_SHARE = 0.05


def numpy_candidates(t, vx, vy, r, name, inertia, share):
    """The search as numpy passes (vehsim before round 12): (inner indices, estimates, margin) or None."""
    if t.size < 3:
        return None
    dt = t[2:] - t[:-2]
    if not dt.min() > 0.0:
        return None
    with np.errstate(all="ignore"):
        if name == "ax":
            estimate = (vx[2:] - vx[:-2]) / dt - vy[1:-1] * r[1:-1]
        elif name == "ay":
            estimate = (vy[2:] - vy[:-2]) / dt + vx[1:-1] * r[1:-1]
        else:
            estimate = (r[2:] - r[:-2]) / dt * inertia
    if not np.isfinite(estimate).all():
        return None
    size = np.abs(estimate)
    wiggle = np.zeros(size.size + 2)
    wiggle[2:-2] = np.abs(estimate[2:] - 2.0 * estimate[1:-1] + estimate[:-2])
    wiggle = np.maximum(np.maximum(wiggle[2:], wiggle[:-2]), wiggle[1:-1])
    top = float(size.max())
    margin = share * top + 1e-12
    inner = np.flatnonzero(size + 4.0 * wiggle >= top - margin)
    return inner, estimate[inner], margin


def trajectories():
    rng = np.random.default_rng(12)
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    smooth = (20.0 + 0.1 * np.sin(t), 0.8 * np.sin(2.0 * np.pi * 0.5 * t), 0.3 * np.sin(2.0 * np.pi * 0.5 * t + 0.2))
    yield "smooth", t, smooth
    stepped = (np.full_like(t, 15.0), np.where(t > 3.0, 0.5 * (t - 3.0), 0.0), np.where(t > 3.005, 0.2, 0.0))
    yield "stepped", t, stepped
    for k in range(6):
        n = int(rng.integers(3, 400))
        tk = np.cumsum(rng.uniform(1e-4, 0.05, n))
        yield f"noisy{k}", tk, tuple(np.cumsum(rng.normal(0.0, 1.0, n)) for _ in range(3))
    yield "flat", t, (np.zeros_like(t), np.zeros_like(t), np.zeros_like(t))
    for n in (0, 1, 2, 3, 4):
        yield f"short{n}", t[:n], tuple(x[:n] for x in smooth)
    repeated = t.copy()
    repeated[500] = repeated[498]
    yield "not increasing", repeated, smooth
    broken = smooth[1].copy()
    broken[700] = np.inf
    yield "not finite", t, (smooth[0], broken, smooth[2])


@pytest.mark.parametrize("search", [peak_candidates, compiled_peak_candidates()], ids=["python", "numba"])
@pytest.mark.parametrize("name", list(BODY_SIGNAL_CODES))
def test_candidates_equal_the_numpy_search_to_the_bit(search, name):
    checked = 0
    for label, t, (vx, vy, r) in trajectories():
        want = numpy_candidates(t, vx, vy, r, name, 2750.0, MARGIN_SHARE)
        count, index, near, margin = search(t, vx, vy, r, BODY_SIGNAL_CODES[name], 2750.0, MARGIN_SHARE)
        if want is None:
            assert count == -1, label
            continue
        inner, estimate, want_margin = want
        assert count == inner.size >= 1, label
        assert np.array_equal(index, inner), label
        assert near.tobytes() == estimate.tobytes(), label
        assert margin == want_margin, label
        checked += 1
    assert checked >= 9                       # the well-formed trajectories were compared, not skipped


def test_a_fast_rise_is_among_few_candidates():
    # the yaw rate rises by 1 rad/s within a few ms at t = 2 s: the samples there are candidates,
    # and few others are (the search's point: the right-hand side is evaluated near the peak only)
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    r = np.where(t > 2.0, 1.0 - np.exp(-(t - 2.0) / 0.003), 0.0) + 0.3 * t
    vx, vy = np.full_like(t, 10.0), np.zeros_like(t)
    count, index, near, margin = compiled_peak_candidates()(t, vx, vy, r, BODY_SIGNAL_CODES["Mz"], 1.0, MARGIN_SHARE)
    assert 0 < count < t.size // 4
    assert np.any(np.abs(t[index + 1] - 2.0) < 0.015)
