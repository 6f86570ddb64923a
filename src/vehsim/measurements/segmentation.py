"""Split a rig file's rows into sweeps by what sweeps: one input ramps while the others hold.

A **sweep** is a stretch of consecutive rows in which

* every held input (load ``Fz_N``, speed ``vx_mps`` and the condition columns that have a
  tolerance, e.g. ``camber_deg``, ``pressure_Pa``) stays within +-tol of its mid-range value, and
* exactly one slip input ramps: the slip ratio (range >= ``slip_ratio_range``) while the slip
  angle holds within +-``tol``, or the slip angle (range >= ``slip_angle_range_deg``) while the
  slip ratio holds, for at least ``min_rows`` rows.

Its kind follows from the held value of the other slip: a slip-ratio sweep at ``|slip angle| <
combined_slip_angle_deg`` is ``longitudinal``, at a larger held slip angle ``combined`` (the way
rigs run combined slip: slip-ratio ramps at held steps of slip angle); a slip-angle sweep at
``|slip ratio| < combined_slip_ratio`` is ``lateral``, otherwise ``combined``. Leading and
trailing rows in which the swept input has not yet left (or has come back to) its end value
within +-tol are not part of the sweep. Every other row is excluded with its reason: a
transition (a held input changes: load step, speed change, ...), warm-up (held rows before the
first sweep), a transient (both slips move) or a hold in which nothing sweeps.

The held stretches are found greedily from the first row: a stretch ends at the first row that
takes one held input beyond ``2 tol`` of range (:func:`held_stretches`), so a ramp becomes many
short stretches and a plateau one long one; each stretch costs O(its length).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Sweep", "Excluded", "held_stretches", "segment_sweeps"]

#: Name used in messages for each input.
_WHAT = {"Fz_N": "load", "vx_mps": "speed", "camber_deg": "camber", "pressure_Pa": "pressure",
         "slip_angle_deg": "slip angle", "slip_ratio": "slip ratio"}
_SLIPS = ("slip_angle_deg", "slip_ratio")


@dataclass(frozen=True)
class Sweep:
    """One recognised sweep: rows ``start:stop`` (indices into the segmented arrays)."""

    kind: str
    swept: str
    start: int
    stop: int
    held: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class Excluded:
    """Rows ``start:stop`` left out of every sweep, and why."""

    start: int
    stop: int
    reason: str


def _extent(x: np.ndarray, tol: np.ndarray, a: int) -> int:
    """First index >= a+1 at which some row of ``x`` (k x n) spans more than ``2 tol`` from ``a``."""
    n = x.shape[1]
    length = 64
    while True:
        seg = x[:, a:a + length]
        span = np.maximum.accumulate(seg, axis=1) - np.minimum.accumulate(seg, axis=1)
        bad = np.any(span > 2 * tol[:, None], axis=0)
        if bad.any():
            return a + max(int(np.argmax(bad)), 1)
        if a + length >= n:
            return n
        length *= 2


def held_stretches(x, tol, start: int = 0, stop: int | None = None) -> list[tuple[int, int]]:
    """Greedy partition of rows ``start:stop`` into stretches in which every row of ``x`` (k x n,
    or one signal) spans at most ``2 tol`` (NaN counts as held)."""
    x = np.atleast_2d(np.asarray(x, float))
    x = np.where(np.isfinite(x), x, np.nanmedian(x, axis=1, keepdims=True) if np.isfinite(x).any() else 0.0)
    tol = np.broadcast_to(np.asarray(tol, float), (x.shape[0],))
    stop = x.shape[1] if stop is None else stop
    out, a = [], start
    sub = x[:, :stop]
    while a < stop:
        b = _extent(sub, tol, a)
        out.append((a, b))
        a = b
    return out


def _trim(x, a, b, tol):
    """Rows ``a:b`` without leading/trailing rows still within ``tol`` of the end values."""
    head = np.median(x[a:min(a + 5, b)])
    moved = np.flatnonzero(np.abs(x[a:b] - head) > tol)
    if moved.size == 0:
        return a, a
    a2 = a + max(int(moved[0]) - 1, 0)
    tail = np.median(x[max(b - 5, a2):b])
    moved = np.flatnonzero(np.abs(x[a2:b] - tail) > tol)
    b2 = a2 + int(moved[-1]) + 2 if moved.size else b
    return a2, min(b2, b)


def segment_sweeps(columns: dict, hold: dict, *, slip_angle_range_deg: float = 1.0, slip_ratio_range: float = 0.02,
                   min_rows: int = 20, combined_slip_angle_deg: float = 0.5, combined_slip_ratio: float = 0.02,
                   breaks=None) -> tuple[list[Sweep], list[Excluded]]:
    """Sweeps and excluded stretches of the rows of ``columns`` (module docstring).

    Parameters
    ----------
    columns : mapping
        Column -> float array (vehsim units): ``slip_angle_deg``, ``slip_ratio`` and the held
        inputs named in ``hold`` that are present.
    hold : mapping
        Column -> tolerance (vehsim units); ``slip_angle_deg`` and ``slip_ratio`` give the
        tolerance within which the slip that is not swept holds.
    breaks : array_like of int, optional
        Row indices where a new sweep must start (e.g. a sweep-number channel changes).

    Returns
    -------
    sweeps : list of Sweep
    excluded : list of Excluded
        In row order; together with the sweeps they cover every row.
    """
    n = len(columns["slip_ratio"])
    held_names = [c for c in hold if c in columns and c not in _SLIPS]
    held = np.array([np.asarray(columns[c], float) for c in held_names]).reshape(len(held_names), n)
    tol = np.array([hold[c] for c in held_names])
    sa, sl = (np.asarray(columns[c], float) for c in _SLIPS)
    tol_sa, tol_sl = hold["slip_angle_deg"], hold["slip_ratio"]
    cuts = sorted({0, n, *[int(b) for b in (breaks if breaks is not None else ())]})
    runs = []
    for a0, b0 in zip(cuts[:-1], cuts[1:]):
        runs += held_stretches(held, tol, a0, b0) if held_names else [(a0, b0)]
    label = np.full(n, -1)              # sweep index per row
    sweeps: list[Sweep] = []
    in_run = np.zeros(n, dtype=bool)
    for a, b in runs:
        if b - a < min_rows:
            continue
        in_run[a:b] = True
        candidates = []
        for swept, other, other_tol, rng in (("slip_ratio", sa, tol_sa, slip_ratio_range),
                                             ("slip_angle_deg", sl, tol_sl, slip_angle_range_deg)):
            x = sl if swept == "slip_ratio" else sa
            for c, d in held_stretches(other, other_tol, a, b):
                if d - c >= min_rows and np.ptp(x[c:d]) >= rng:
                    candidates.append((swept, c, d))
        cover = np.zeros(n, dtype=int)
        for _, c, d in candidates:
            cover[c:d] += 1
        for swept, c, d in candidates:
            alone = np.flatnonzero(cover[c:d] == 1) + c        # overlaps: neither input ramps alone
            if alone.size == 0:
                continue
            c, d = int(alone[0]), int(alone[-1]) + 1
            x = sl if swept == "slip_ratio" else sa
            c, d = _trim(x, c, d, tol_sl if swept == "slip_ratio" else tol_sa)
            if d - c < min_rows or np.ptp(x[c:d]) < (slip_ratio_range if swept == "slip_ratio" else slip_angle_range_deg):
                continue
            if swept == "slip_ratio":
                other_value = float(np.median(sa[c:d]))
                kind = "combined" if abs(other_value) >= combined_slip_angle_deg else "longitudinal"
                values = {"slip_angle_deg": other_value}
            else:
                other_value = float(np.median(sl[c:d]))
                kind = "combined" if abs(other_value) >= combined_slip_ratio else "lateral"
                values = {"slip_ratio": other_value}
            values.update({name: float(np.nanmean(held[i, c:d])) for i, name in enumerate(held_names)})
            sweeps.append(Sweep(kind, swept, c, d, values))
    sweeps.sort(key=lambda s: s.start)
    for k, s in enumerate(sweeps):
        label[s.start:s.stop] = k
    excluded = _excluded(label, in_run, held, held_names, tol, sa, sl, tol_sa, tol_sl,
                         sweeps[0].start if sweeps else n)
    return sweeps, excluded


def _excluded(label, in_run, held, held_names, tol, sa, sl, tol_sa, tol_sl, first_sweep):
    out = []
    free = label < 0
    change = np.flatnonzero(np.diff(np.r_[0, free.astype(int), 0]))
    for a, b in zip(change[::2], change[1::2]):
        # split a free stretch where it enters or leaves a held run
        edges = np.flatnonzero(np.diff(in_run[a:b].astype(int))) + a + 1
        for c, d in zip(np.r_[a, edges], np.r_[edges, b]):
            c, d = int(c), int(d)
            lo, hi = max(c - 1, 0), min(d + 1, len(label))
            if not in_run[c]:
                moved = [name for i, name in enumerate(held_names) if np.ptp(held[i, lo:hi]) > 2 * tol[i]]
                if moved:
                    words = [_WHAT.get(name, name) for name in moved]
                    what = "load step" if moved == ["Fz_N"] else " and ".join(words) + " change"
                    reason = f"transition ({what}: {', '.join(moved)} not held)"
                else:
                    reason = "held for fewer rows than a sweep needs"
            elif d <= first_sweep:
                reason = "warm-up (held rows before the first sweep)"
            elif np.ptp(sa[c:d]) > 2 * tol_sa and np.ptp(sl[c:d]) > 2 * tol_sl:
                reason = "transient (slip angle and slip ratio both move)"
            elif np.ptp(sa[c:d]) > 2 * tol_sa or np.ptp(sl[c:d]) > 2 * tol_sl:
                reason = "between sweeps (a slip moves too briefly or too little for a sweep)"
            else:
                reason = "hold (no input sweeps)"
            out.append(Excluded(c, d, reason))
    return out
