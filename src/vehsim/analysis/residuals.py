"""Where a model fails: residuals by region, the variables along which they are structured, figures.

The residual is measured minus predicted compared force (``Fx_N`` in longitudinal tests,
``Fy_N`` in lateral ones) [N]. Two views:

* :func:`residual_regions`: a table of bias (mean residual) and RMSE per region: adhesion vs
  sliding (the rubber contact's sliding fraction psi of Eq. 4.25-4.27 below or at 1), braking vs
  traction (and the two lateral directions), per load level, speed level, snow, depth, test, and
  per level (or quartile) of any extra numeric column.
* :func:`residual_structure`: for each variable, how much of the residual is a *systematic* bias
  along it. The residual is binned along the variable; the share of the residual sum of squares
  carried by the bin means, ``eta = sum_b n_b mean_b^2 / sum r^2``, and a one-way F-test of the bin
  means against the within-bin scatter, its F divided by the bin means' variance inflation and its
  degrees of freedom reduced (Box 1954), both from the residual's autocorrelation within sweeps (a
  slow rig oscillation correlates neighbouring samples, which fall into the same and neighbouring
  bins: without this the test rejected far more often than ``alpha`` on pure rig noise). Pure noise gives ``eta ~ bins / n``; a variable is called
  structured when ``eta >= min_share`` (5 %) and ``p < alpha``. Noise that grows with load is not
  structure: it raises the RMSE at high load but not the bin means.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..measurements.helpers import level_ids as _level_ids
from ..measurements.schema import TireMeasurements
from ..plots import save_figure
from ..tires.brush import BrushEffect
from ..tires.kinematics import theoretical_slip
from ..tires.params import RUBBER_SNOW
from .noise import autocorrelation, mirrored_oscillation_share, noise_floor, oscillation_share, white_noise_level
from .verdict import combine, decide

__all__ = ["residual_regions", "residual_structure", "sliding_mask", "plot_fit", "plot_residuals",
           "plot_residual_change", "slip_parts", "nominal_labels", "condition_columns", "slip_cells",
           "rig_noise_floor"]

_SKIP_EXTRA = ("sweep",)   # and response_* columns (measured outputs, vehsim import: docs/import.md)
_UNITS = {"Fz_N": " N", "vx_mps": " m/s", "snow_depth_m": " m"}


def sliding_mask(data: TireMeasurements, models=None) -> np.ndarray:
    """True where the rubber contact slides over the whole patch (psi >= 1, Eq. 4.25-4.27).

    ``models`` is ``{Condition: TireModel}`` (e.g. ``FitResult.models()``); the limit slips are
    those of each model's first brush effect. Without a brush, Table 5.1's nordic limits are used.
    """
    sx, sy = theoretical_slip(data["slip_ratio"], data.slip_angle)
    limit_x = np.full(len(data), RUBBER_SNOW["nordic"].limit_slip_x)
    limit_y = np.full(len(data), RUBBER_SNOW["nordic"].limit_slip_y)
    if models:
        for (tire, snow, depth), rows in data.conditions():
            model = next((m for c, m in models.items() if tuple(c) == (tire, snow, depth)), None)
            brush = next((e for e in getattr(model, "effects", ()) if isinstance(e, BrushEffect)), None)
            if brush is not None:
                shrink = brush.contact_length_ratio ** 2
                limit_x[rows] = brush.params.limit_slip_x / shrink
                limit_y[rows] = brush.params.limit_slip_y / shrink
    return np.hypot(sx / limit_x, sy / limit_y) >= 1.0


def nominal_labels(means) -> list[str]:
    """Labels of level means rounded to the fewest significant digits (2 or more) that keep the
    levels apart: 2002 N and 5987 N become "2000" and "6000" (a rig's nominal values)."""
    means = np.asarray(means, float)
    for digits in range(2, 7):
        labels = [f"{float(f'{m:.{digits}g}'):g}" for m in means]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{m:.6g}" for m in means]


def _levels(values, max_levels=6, quantiles=4, ids=None):
    """Integer level per sample and a label per level: distinct values if few, else quantile bins.

    ``ids`` gives the levels (e.g. the data's nominal load levels) instead of clustering here.
    """
    values = np.asarray(values)
    if values.dtype.kind in "US":
        labels, ids = np.unique(values, return_inverse=True)
        return ids, [str(x) for x in labels]
    if ids is None:
        ids = _level_ids(values.astype(float), abs_gap=1e-6 * (1 + np.max(np.abs(values))))
    if ids.max() + 1 <= max_levels:
        return ids, nominal_labels([np.mean(values[ids == k]) for k in range(ids.max() + 1)])
    edges = np.quantile(values, np.linspace(0, 1, quantiles + 1))
    ids = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, quantiles - 1)
    labels = [f"{edges[k]:.4g} to {edges[k + 1]:.4g}" for k in range(quantiles)]
    return ids, labels


def _categories(data: TireMeasurements) -> list[str]:
    """Categorical extra columns that split the residual: ``compared`` (Fx or Fy of a combined-slip row)."""
    return [c for c in ("compared",) if c in data.extra_columns]


def condition_columns(data: TireMeasurements) -> list[str]:
    """Numeric extra columns that are rig conditions: constant within every sweep (within 5 % of
    the column's spread). A column that changes within a sweep (time, sample number) is not one."""
    sweeps = data.sweep_ids()
    out = []
    for c in data.extra_columns:
        if c in _SKIP_EXTRA or c.startswith("response_"):   # measured outputs, not conditions
            continue
        v = np.asarray(data[c])
        if v.dtype.kind in "US":
            continue
        v = v.astype(float)
        spread = np.ptp(v)
        if spread == 0:
            continue
        lo = np.full(sweeps.max() + 1, np.inf)
        hi = np.full(sweeps.max() + 1, -np.inf)
        np.minimum.at(lo, sweeps, v)
        np.maximum.at(hi, sweeps, v)
        if np.max(hi - lo) <= 0.05 * spread:
            out.append(c)
    return out


def _level_ids_of(data: TireMeasurements, name: str):
    """The data's own nominal levels for load and speed (as its sweeps), else ``None``."""
    return {"Fz_N": data.load_levels, "vx_mps": data.speed_levels}.get(name, lambda: None)()


def slip_parts(data: TireMeasurements, residual) -> list[dict]:
    """Odd and even parts of the residual in slip, per test and nominal load.

    The residual is averaged in bins of |slip| separately for negative and positive slip (ratio or
    angle); per bin, ``odd = (r(+) - r(-)) / 2`` and ``even = (r(+) + r(-)) / 2``. Returned per test
    and load: ``test``, ``load``, ``odd_rms_N``, ``even_rms_N`` (RMS over the bins) and ``n``.
    """
    r = np.asarray(residual, float)
    loads = data.load_levels()
    labels = nominal_labels([np.mean(data["Fz_N"][loads == k]) for k in range(loads.max() + 1)])
    out = []
    for test, slip in (("longitudinal", data["slip_ratio"]), ("lateral", data["slip_angle_deg"])):
        m = data["test"] == test
        for k in range(loads.max() + 1):
            mk = m & (loads == k)
            neg, pos = mk & (slip < 0), mk & (slip > 0)
            if neg.sum() < 3 or pos.sum() < 3:
                continue
            top = min(np.max(-slip[neg]), np.max(slip[pos]))
            edges = np.linspace(0.0, top, 7)
            ids = np.clip(np.searchsorted(edges, np.abs(slip), side="right") - 1, 0, 5)
            odd, even = [], []
            for b in range(6):
                a, c = neg & (ids == b) & (np.abs(slip) <= top), pos & (ids == b) & (np.abs(slip) <= top)
                if a.any() and c.any():
                    rn, rp = np.mean(r[a]), np.mean(r[c])
                    odd.append((rp - rn) / 2)
                    even.append((rp + rn) / 2)
            if odd:
                out.append({"test": test, "load": labels[k], "n": int(mk.sum()),
                            "odd_rms_N": float(np.sqrt(np.mean(np.square(odd)))),
                            "even_rms_N": float(np.sqrt(np.mean(np.square(even))))})
    return out


def _row(variable, level, r):
    return {"variable": variable, "level": level, "n": int(r.size),
            "bias_N": float(np.mean(r)) if r.size else None,
            "rmse_N": float(np.sqrt(np.mean(r**2))) if r.size else None}


def residual_regions(data: TireMeasurements, residual, models=None) -> list[dict]:
    """Bias and RMSE of the residual per region (see module docstring); a list of table rows.

    Parameters
    ----------
    data : TireMeasurements
        The measurements the residual belongs to.
    residual : array_like, shape (n,)
        Measured minus predicted compared force [N], e.g. ``FitResult.residual``.
    models : mapping, optional
        ``{Condition: TireModel}`` (``FitResult.models()``) whose limit slips split adhesion from
        full sliding (:func:`sliding_mask`); default Table 5.1's nordic limits.

    Returns
    -------
    list of dict
        One row per region: ``variable``, ``level``, ``n``, ``bias_N``, ``rmse_N``.
    """
    r = np.asarray(residual, float)
    rows = [_row("all", "all", r)]
    sliding = sliding_mask(data, models)
    rows += [_row("regime", "adhesion (partial sliding)", r[~sliding]), _row("regime", "full sliding", r[sliding])]
    lon, s, a = data.longitudinal, data["slip_ratio"], data["slip_angle_deg"]
    for label, mask in (("braking", lon & (s < 0)), ("traction", lon & (s > 0)),
                        ("lateral, slip angle < 0", ~lon & (a < 0)), ("lateral, slip angle > 0", ~lon & (a > 0))):
        if mask.any():
            rows.append(_row("direction", label, r[mask]))
    variables = ["test", "snow", "snow_depth_m", "Fz_N", "vx_mps"] + condition_columns(data) + _categories(data)
    for name in variables:
        ids, labels = _levels(data[name], ids=_level_ids_of(data, name))
        if len(labels) < 2:
            continue
        rows += [_row(name, labels[k], r[ids == k]) for k in range(len(labels))]
        tests = np.unique(data["test"])
        if name != "test" and tests.size > 1:        # the figures the interaction sentences cite
            for test in tests:
                m = data["test"] == test
                rows += [_row(f"{name} ({test})", labels[k], r[m & (ids == k)]) for k in range(len(labels))
                         if np.any(m & (ids == k))]
    for part in slip_parts(data, r):
        for kind in ("odd", "even"):
            rows.append({"variable": f"{kind} in slip", "level": f"{part['test']}, Fz {part['load']} N",
                         "n": part["n"], "bias_N": None, "rmse_N": part[f"{kind}_rms_N"]})
    return rows


def slip_cells(data: TireMeasurements, n_bins: int = 12) -> np.ndarray:
    """Condition cells of the samples: ``n_bins`` slip bins (quantiles) per test, pooled over the sweeps.

    The cells about whose means a residual is the rig's noise (a model error, the same in every
    sweep through a cell, is taken out; a rig oscillation, of another phase in every sweep, is not):
    :func:`_noise_autocorrelation`.
    """
    lon = data.longitudinal
    cells = np.zeros(len(data), dtype=int)
    for m, x, first in ((lon, data["slip_ratio"], 0), (~lon, data["slip_angle_deg"], n_bins)):
        if m.any():
            cells[m] = first + _slip_bins(x[m], n_bins)[0]
    return cells


def rig_noise_floor(data: TireMeasurements, residual) -> float:
    """The rig diagnosis's one noise floor of ``residual`` on ``data`` [N]: white noise plus the slow rig
    oscillation (docs/diagnosis.md, "Noise floor").

    The white noise comes from the residual's second differences within sweeps
    (:func:`vehsim.analysis.noise.white_noise_level`); the oscillation, which no difference of
    neighbouring samples sees and which a model error of the same smoothness hides in the compared
    force, from a channel whose true force is known: ``Fy_N`` of the slip-ratio sweeps at zero slip
    angle, zero for a tire by symmetry up to a constant per sweep (conicity, ply steer)
    (:func:`vehsim.analysis.noise.oscillation_share`). No such sweeps (lateral or combined tests
    only): from the tire's symmetry in slip angle, the even part of ``Fy`` and the odd part of ``Fx``
    at mirrored slip angles (:func:`vehsim.analysis.noise.mirrored_oscillation_share`); no mirrored
    angles either: the white noise alone. The same figure whatever the models compared.
    """
    sweeps = np.asarray(data.sweep_ids())
    zero = (data["test"] == "longitudinal") & (np.abs(data.slip_angle) < 1e-9)
    if zero.any():
        share = oscillation_share(data["Fy_N"][zero], sweeps[zero])
    else:
        share = mirrored_oscillation_share(data["Fx_N"], data["Fy_N"], data.slip_angle, data["slip_ratio"],
                                           data["Fz_N"], sweeps)
    return noise_floor(residual, sweeps, share)


def _noise_autocorrelation(r, slip_cells, sweeps) -> np.ndarray:
    """``rho_k`` for ``k = 1 .. K`` of the residual's noise within sweeps (file order), ``K`` half the
    sweep length (:func:`vehsim.analysis.noise.autocorrelation`).

    The residual minus its means per slip bin and test (``slip_cells``, pooled over the sweeps) is
    the noise: a structure along slip common to the sweeps is removed, a rig oscillation (another
    phase in every sweep) is not. Removing means of consecutive runs instead would remove the
    oscillation with them.
    """
    r = np.asarray(r, float)
    counts = np.bincount(slip_cells)
    dev = r - (np.bincount(slip_cells, weights=r) / np.maximum(counts, 1))[slip_cells]
    # a cell's mean over J sweeps takes 1/J of a noise that is constant over the cell's run in each
    # sweep (the oscillation) with it: its lagged products are (1 - 1/J) of the noise's
    pairs = np.unique(np.stack([slip_cells, sweeps]), axis=1)[0]
    J = float(np.median(np.bincount(pairs)[np.bincount(pairs) > 0]))
    if J < 2:
        dev = r
    # all lags to half a sweep, not only the positive lobe: the bin means of an oscillation are
    # correlated over its whole period (truncated at the lobe, p < 1e-3 came 13x too often on noise)
    rho = autocorrelation(dev, sweeps) * (J / (J - 1.0) if J >= 2 else 1.0)
    # which share of the smooth (non-white) part is noise cannot be told from one sweep per load: an
    # error shape that differs between loads looks like an oscillation. Assumed: a rig oscillation
    # at most as strong as the white noise (noise_floor, second differences); a smooth part beyond
    # that is structure, and rho is scaled to the assumed noise share of it
    white = white_noise_level(dev, sweeps) ** 2
    smooth = float(np.mean(dev**2)) - white
    if smooth > white > 0:
        rho = rho * (white / smooth)
    return rho


def _mean_inflation(rho, ids, sweeps) -> tuple[float, float]:
    """How correlated noise changes the bin means' sum of squares: ``(inflation, df fraction)``.

    ``z_b = sqrt(n_b) mean_b`` has covariance ``sigma^2 M``, ``M_bc = sum_{i in b, j in c} rho_|i-j| /
    sqrt(n_b n_c)`` over pairs in one sweep (``rho`` from :func:`_noise_autocorrelation`; 1 on the
    diagonal pairs ``i = j``). ``sum z_b^2`` is then about ``sigma^2 tr(M) / nu chi2_nu`` with
    ``nu = tr(M)^2 / tr(M^2)`` (Box 1954; Satterthwaite): the inflation is ``tr(M) / k`` and the
    degrees of freedom fall from ``k`` to ``nu``. White noise: ``M = I``, (1, 1); a slow rig oscillation
    over bins of consecutive samples: inflation 1.3-3 and far fewer degrees of freedom (neighbouring
    bins move together).
    """
    n_bins = int(ids.max()) + 1 if ids.size else 0
    counts = np.bincount(ids, minlength=n_bins).astype(float)
    used = counts > 0
    k = int(used.sum())
    if rho is None or len(rho) == 0 or ids.size < 4 or k < 1:
        return 1.0, 1.0
    M = np.diag(counts)
    for lag, rho_k in enumerate(rho, start=1):
        same = sweeps[lag:] == sweeps[:-lag]
        np.add.at(M, (ids[lag:][same], ids[:-lag][same]), rho_k)
        np.add.at(M, (ids[:-lag][same], ids[lag:][same]), rho_k)
    scale = 1.0 / np.sqrt(np.where(used, counts, 1.0))
    M = (M * scale[:, None] * scale[None, :])[np.ix_(used, used)]
    trace, trace2 = float(np.trace(M)), float(np.sum(M * M))
    if trace <= 0 or trace2 <= 0:
        return 1.0, 1.0
    inflation = max(trace / k, 1.0)
    return inflation, float(min(trace**2 / trace2 / k, 1.0))


def _bin_test(r, ids, sweeps=None, rho=None):
    """Share of the residual's sum of squares carried by the bin means and the F-test p-value; with
    ``sweeps`` and ``rho`` the F statistic is divided by the bins' variance inflation
    (:func:`_mean_inflation`), so that the test keeps its level under a slow rig oscillation."""
    n_bins = int(ids.max()) + 1
    counts = np.bincount(ids, minlength=n_bins)
    sums = np.bincount(ids, weights=r, minlength=n_bins)
    used = counts > 0
    means = np.where(used, sums / np.maximum(counts, 1), 0.0)
    ss_between = float(np.sum(counts * means**2))
    ss_total = float(r @ r)
    ss_within = ss_total - ss_between
    k = int(used.sum())
    if k < 1 or r.size - k < 2 or ss_total <= 0:
        return 0.0, 1.0, means, counts
    F = (ss_between / k) / max(ss_within / (r.size - k), 1e-300)
    df1 = float(k)
    if sweeps is not None:
        inflation, fraction = _mean_inflation(rho, ids, sweeps)
        F, df1 = F / inflation, df1 * fraction
    return ss_between / ss_total, float(stats.f.sf(F, df1, r.size - k)), means, counts


def _interaction_test(r, main_ids, cell_ids, sweeps=None, rho=None):
    """Share of the residual sum of squares carried by cell means beyond the main-effect means,
    and the F-test p-value of that increment (divided by the cells' variance inflation with
    ``sweeps``, :func:`_mean_inflation`); also the cell means (indexed by cell id)."""
    def ss(ids):
        counts = np.bincount(ids)
        means = np.bincount(ids, weights=r) / np.maximum(counts, 1)
        return float(np.sum(counts * means**2)), int(np.sum(counts > 0)), means
    ss_main, k_main, _ = ss(main_ids)
    ss_cells, k_cells, cell_means = ss(cell_ids)
    total = float(r @ r)
    df1, df2 = k_cells - k_main, r.size - k_cells
    if df1 < 1 or df2 < 2 or total <= 0:
        return 0.0, 1.0, cell_means
    within = max(total - ss_cells, 1e-300)
    F = ((ss_cells - ss_main) / df1) / (within / df2)
    if sweeps is not None:           # the cells' inflation and df fraction, applied to the increment
        inflation, fraction = _mean_inflation(rho, cell_ids, sweeps)
        F, df1 = F / inflation, df1 * fraction
    return (ss_cells - ss_main) / total, float(stats.f.sf(F, df1, df2)), cell_means


def _slip_bins(x, n_bins=10):
    edges = np.quantile(x, np.linspace(0, 1, n_bins + 1))
    edges = np.unique(edges)
    ids = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, max(len(edges) - 2, 0))
    return ids, edges


def _describe_slip(x, r, name, label, force, force_name):
    """'the error grows with |slip| beyond 0.08 in braking (the model's braking force is too small by
    up to 348 N)' from binned residual means.

    The wording is in terms of the force's magnitude: ``r = measured - model``, so where the force
    is negative (braking, a rightward Fy) a negative residual means the measured force is the
    larger one and the model's force is too small.
    """
    if x.size < 8:
        return None
    ids, edges = _slip_bins(np.abs(x), 6)
    n_bins = int(ids.max()) + 1
    counts = np.bincount(ids, minlength=n_bins)
    means = np.bincount(ids, weights=r, minlength=n_bins) / np.maximum(counts, 1)
    peak = np.max(np.abs(means))
    se = np.std(r) / np.sqrt(np.maximum(counts, 1))
    if peak < 3 * np.max(se):
        return None
    first = int(np.argmax(np.abs(means) >= 0.5 * peak))
    worst = int(np.argmax(np.abs(means)))
    direction = np.sign(np.mean(np.asarray(force, float)[ids == worst]))
    size = "too small" if direction * means[worst] > 0 else "too large"
    unit = " deg" if "angle" in name else ""
    where = f"beyond {edges[first]:.2g}{unit}" if first > 0 else "from small slip on"
    trend = "grows with" if np.abs(means[-1]) >= np.abs(means[0]) else "falls with"
    return (f"the error {trend} |{name}| {where} in {label} (the model's {force_name} is {size} by up to "
            f"{peak:.0f} N)")


def residual_structure(data: TireMeasurements, residual, *, min_share: float = 0.05,
                       alpha: float = 1e-3) -> dict:
    """Variables along which the residual is systematically biased, and a sentence saying so.

    Parameters
    ----------
    data : TireMeasurements
        The measurements the residual belongs to.
    residual : array_like, shape (n,)
        Measured minus predicted compared force [N], e.g. ``FitResult.residual``.
    min_share : float
        Share ``eta`` of the residual sum of squares carried by the bin means above which a
        variable counts as structured (see the module docstring).
    alpha : float
        Significance level of the one-way F-test of the bin means.

    Returns
    -------
    dict
        ``structured`` (bool), ``summary`` (str), ``variables`` (list, most structured first, each
        ``variable``, ``share`` (eta), ``p_value``, ``structured``, ``description``) and
        ``mean_residual_N``.
    """
    r = np.asarray(residual, float)
    lon = data.longitudinal
    measured = data.measured_force
    sweeps = np.asarray(data.sweep_ids())
    out = []

    def outcome(share, p):
        return combine([decide("share", share, min_share, ""),
                        decide("p", -np.log10(max(p, 1e-300)), -np.log10(alpha), "")])

    def add(name, ids, mask, description):
        if mask.sum() < 4 or ids[mask].max() < 1:
            return
        share, p, means, counts = _bin_test(r[mask], ids[mask], sweeps[mask], rho)
        decided = outcome(share, p)
        structured = decided == "yes"
        out.append({"variable": name, "share": float(share), "p_value": float(p), "structured": structured,
                    "outcome": decided, "n": int(mask.sum()), "description": description() if structured else None})

    s, a = data["slip_ratio"], data["slip_angle_deg"]
    rho = _noise_autocorrelation(r, slip_cells(data), sweeps)
    if lon.any():
        ids, _ = _slip_bins(s[lon], 12)
        full = np.zeros(len(r), dtype=int)
        full[lon] = ids

        def slip_text():
            parts = [_describe_slip(s[lon & m], r[lon & m], "slip", lab, measured[lon & m], f"{lab} force")
                     for lab, m in (("braking", s < 0), ("traction", s > 0))]
            parts = [p for p in parts if p]
            return " and ".join(parts) or "the error varies with slip ratio"
        add("slip_ratio", full, lon, slip_text)
    if (~lon).any():
        ids, _ = _slip_bins(a[~lon], 12)
        full = np.zeros(len(r), dtype=int)
        full[~lon] = ids

        def angle_text():
            parts = [_describe_slip(a[~lon & m], r[~lon & m], "slip angle", lab, measured[~lon & m],
                                    "lateral force")
                     for lab, m in (("negative slip angles", a < 0), ("positive slip angles", a > 0))]
            parts = [p for p in parts if p]
            return " and ".join(parts) or "the error varies with slip angle"
        add("slip_angle_deg", full, ~lon, angle_text)

    everything = np.ones(len(r), dtype=bool)
    variables = ["Fz_N", "vx_mps", "snow", "snow_depth_m", "test"] + condition_columns(data) + _categories(data)
    nice = {"Fz_N": "load", "vx_mps": "speed", "snow": "snow type", "snow_depth_m": "snow depth", "test": "test"}
    levels = {name: _levels(data[name], ids=_level_ids_of(data, name)) for name in variables}

    def rms_text(name, ids, labels, rr):
        """'RMS 60 N at 2000 N, 190 N at 6000 N': the residual tables' own figures."""
        unit = _UNITS.get(name, "")
        rms = [np.sqrt(np.mean(rr[ids == k] ** 2)) if np.any(ids == k) else np.nan for k in range(len(labels))]
        return "RMS " + ", ".join(f"{v:.0f} N at {lab}{unit}" for lab, v in zip(labels, rms) if np.isfinite(v))

    for name in variables:
        ids, labels = levels[name]
        if len(labels) < 2:
            continue

        def text(ids=ids, labels=labels, name=name):
            means = np.array([np.mean(r[ids == k]) for k in range(len(labels))])
            if data[name].dtype.kind in "US":
                parts = ", ".join(f"{lab}: {m:+.0f} N" for lab, m in zip(labels, means))
                return f"the mean error differs by {nice.get(name, name)} ({parts})"
            return f"the mean error changes with {nice.get(name, name)} ({rms_text(name, ids, labels, r)})"
        add(name, ids, everything, text)
    # interactions: does the error's dependence on slip change with load, speed, snow, ...?
    for test_mask, slip, slip_name in ((lon, s, "slip_ratio"), (~lon, a, "slip_angle_deg")):
        if test_mask.sum() < 12:
            continue
        slip_ids, _ = _slip_bins(slip[test_mask], 6)
        for name in variables:
            if name == "test":
                continue
            ids, labels = levels[name]
            ids = ids[test_mask]
            if np.unique(ids).size < 2:
                continue
            cells = slip_ids * len(labels) + ids
            share, p, cell_means = _interaction_test(r[test_mask], slip_ids, cells, sweeps[test_mask], rho)
            decided = outcome(share, p)
            structured = decided == "yes"
            description = None
            if structured:
                test = "longitudinal" if slip_name == "slip_ratio" else "lateral"
                description = (f"the error's shape along {slip_name.replace('_deg', '').replace('_', ' ')} differs "
                               f"between {nice.get(name, name)} levels ({test} tests: "
                               f"{rms_text(name, ids, labels, r[test_mask])})")
            out.append({"variable": f"{slip_name} x {name}", "share": float(share), "p_value": float(p),
                        "structured": structured, "outcome": decided, "n": int(test_mask.sum()),
                        "description": description})
    mean = float(np.mean(r))
    se = float(np.std(r) / np.sqrt(r.size))
    out.sort(key=lambda v: -v["share"])
    found = [v for v in out if v["structured"]]
    if found:
        summary = "; ".join(v["description"] for v in found)
        parts = slip_parts(data, r)
        for test, along in (("longitudinal", "slip ratio"), ("lateral", "slip angle")):
            mine = [p for p in parts if p["test"] == test]
            if not mine or not any(v["variable"].startswith(along.replace(" ", "_")) for v in found):
                continue
            odd = np.sqrt(np.mean([p["odd_rms_N"] ** 2 for p in mine]))
            even = np.sqrt(np.mean([p["even_rms_N"] ** 2 for p in mine]))
            kind = ("mostly odd" if odd > 1.5 * even else "mostly even" if even > 1.5 * odd
                    else "both odd and even")
            summary += f"; along {along} the error is {kind} (odd part {odd:.0f} N rms, even part {even:.0f} N rms)"
    else:
        summary = "no structure: the residual shows no systematic bias along slip, load, speed or snow"
    if abs(mean) > 4 * se and abs(mean) > 0.05 * np.sqrt(np.mean(r**2)):
        summary += f"; overall bias {mean:+.0f} N"
    loose = [v for v in out if v["outcome"] == "borderline"]
    borderline = [{"variable": v["variable"], "share": v["share"], "min_share": min_share,
                   "text": f"structure along {v['variable']}: share {100 * v['share']:.1f} % (limit "
                           f"{100 * min_share:.0f} %), p = {v['p_value']:.2g} (limit {alpha:g})"} for v in loose]
    return {"structured": bool(found), "structured_outcome": "yes" if found else ("borderline" if loose else "no"),
            "summary": summary, "mean_residual_N": mean, "variables": out, "borderline": borderline}


def _sweep_lines(ax, x, y, ids, color, **kw):
    for k in np.unique(ids):
        m = ids == k
        order = np.argsort(x[m])
        ax.plot(x[m][order], y[m][order], color=color, **kw)


def plot_fit(data: TireMeasurements, predicted, path, title: str = "data vs model", label: str = "model"):
    """Measured (points) and model (lines) force against slip, one panel per test, coloured by load.

    Written atomically to ``path`` (any matplotlib format).
    """
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    tests = [t for t in ("longitudinal", "lateral") if np.any(data["test"] == t)]
    if np.any(data["test"] == "combined"):
        return _plot_fit_with_combined(data, predicted, path, title, label, tests)
    fig, axes = plt.subplots(1, len(tests), figsize=(6.5 * len(tests), 4.6), squeeze=False)
    loads = data.load_levels()
    sweeps = data.sweep_ids()
    cmap = matplotlib.colormaps["viridis"]
    n_loads = loads.max() + 1
    for ax, test in zip(axes[0], tests):
        m = data["test"] == test
        x = data["slip_ratio"] if test == "longitudinal" else data["slip_angle_deg"]
        for k in np.unique(loads[m]):
            mk = m & (loads == k)
            color = cmap(k / max(n_loads - 1, 1))
            Fz = np.mean(data["Fz_N"][mk])
            ax.plot(x[mk], data.measured_force[mk], ".", ms=3, color=color, alpha=0.6,
                    label=f"measured, Fz = {Fz / 1e3:.1f} kN")
            _sweep_lines(ax, x[mk], np.asarray(predicted)[mk], sweeps[mk], color, lw=1.6)
        ax.plot([], [], "-", color="k", label=label)
        ax.set_xlabel("slip ratio [-]" if test == "longitudinal" else "slip angle [deg]")
        ax.set_ylabel("Fx [N]" if test == "longitudinal" else "Fy [N]")
        ax.set_title(f"{test} tests")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path


def plot_residuals(data: TireMeasurements, residual, path, title: str = "residuals"):
    """Residual against slip, coloured by load (top row) and by speed (bottom row), per test."""
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    tests = [t for t in ("longitudinal", "lateral") if np.any(data["test"] == t)]
    if np.any(data["test"] == "combined"):
        return _plot_residuals_with_combined(data, residual, path, title, tests)
    fig, axes = plt.subplots(2, len(tests), figsize=(6.5 * len(tests), 7.5), squeeze=False)
    r = np.asarray(residual)
    for j, test in enumerate(tests):
        m = data["test"] == test
        x = data["slip_ratio"] if test == "longitudinal" else data["slip_angle_deg"]
        for i, (col, label, cmap) in enumerate((("Fz_N", "load Fz [N]", "viridis"),
                                                ("vx_mps", "speed vx [m/s]", "plasma"))):
            ax = axes[i, j]
            sc = ax.scatter(x[m], r[m], c=data[col][m], s=6, cmap=cmap)
            fig.colorbar(sc, ax=ax, label=label)
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xlabel("slip ratio [-]" if test == "longitudinal" else "slip angle [deg]")
            ax.set_ylabel(("Fx" if test == "longitudinal" else "Fy") + " measured - model [N]")
            ax.set_title(f"{test} tests, coloured by {label.split(' [')[0]}")
            ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path


def plot_residual_change(data: TireMeasurements, before, after, noise_floor_N: float, path, *,
                         title: str = "where the model fails", before_label: str = "base",
                         after_label: str | None = None):
    """Residual (measured - model) against slip, one panel per test and nominal load, with the noise band.

    ``before`` (grey points) is the base model's residual, ``after`` (coloured) the best
    candidate's (or ``None``); the band is +- ``noise_floor_N``, the diagnosis's noise floor. A
    model that is right to the noise keeps its points inside the band; the shape of what leaves it
    is the missing physics. Written atomically to ``path`` (any matplotlib format).
    """
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    tests = [t for t in ("longitudinal", "lateral") if np.any(data["test"] == t)]
    loads = data.load_levels()
    labels = nominal_labels([np.mean(data["Fz_N"][loads == k]) for k in range(loads.max() + 1)])
    n_loads = len(labels)
    fig, axes = plt.subplots(len(tests), n_loads, figsize=(3.6 * n_loads + 0.6, 3.1 * len(tests) + 0.7),
                             squeeze=False, sharey="row")
    before = np.asarray(before, float)
    after = None if after is None else np.asarray(after, float)
    for i, test in enumerate(tests):
        x_all = data["slip_ratio"] if test == "longitudinal" else data["slip_angle_deg"]
        for k in range(n_loads):
            ax = axes[i, k]
            m = (data["test"] == test) & (loads == k)
            x = x_all[m]
            order = np.argsort(x, kind="stable")
            ax.axhspan(-noise_floor_N, noise_floor_N, color="tab:green", alpha=0.15, lw=0,
                       label=f"noise floor +-{noise_floor_N:.0f} N")
            ax.axhline(0.0, color="k", lw=0.7)
            ax.plot(x[order], before[m][order], ".", ms=3.5, color="0.45", label=before_label)
            if after is not None:
                ax.plot(x[order], after[m][order], ".", ms=3.5, color="tab:red", label=after_label or "best")
            ax.set_title(f"{test}, Fz {labels[k]} N", fontsize=9)
            ax.set_xlabel("slip ratio [-]" if test == "longitudinal" else "slip angle [deg]")
            ax.grid(alpha=0.3)
        axes[i, 0].set_ylabel(("Fx" if test == "longitudinal" else "Fy") + " measured - model [N]")
    axes[0, -1].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path


# ---------------------------------------------------------------- combined slip (issue 17)
def _pure_panel(ax, data, values, test, loads, sweeps, predicted=None, residual=False, cmap=None):
    m = (data["test"] == test)
    x = data["slip_ratio"] if test == "longitudinal" else data["slip_angle_deg"]
    n_loads = loads.max() + 1
    for k in np.unique(loads[m]):
        mk = m & (loads == k)
        color = cmap(k / max(n_loads - 1, 1))
        ax.plot(x[mk], values[mk], ".", ms=3, color=color, alpha=0.6,
                label=f"Fz = {np.mean(data['Fz_N'][mk]) / 1e3:.1f} kN")
        if predicted is not None:
            _sweep_lines(ax, x[mk], np.asarray(predicted)[mk], sweeps[mk], color, lw=1.6)
    force = "Fx" if test == "longitudinal" else "Fy"
    ax.set_xlabel("slip ratio [-]" if test == "longitudinal" else "slip angle [deg]")
    ax.set_ylabel(f"{force} measured - model [N]" if residual else f"{force} [N]")
    ax.set_title(f"{test} tests")


def _finish_combined_figure(fig, axes, ax_e, title, path):
    """Equal-aspect ellipse panel, grids, legends where there are labels, title; saved atomically."""
    ax_e.set_aspect("equal", adjustable="datalim")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path


def _combined_pairs(data, values):
    """Fx and Fy of each combined row side by side: ``(rows_fx, rows_fy)`` index arrays matched
    by the row's inputs (the two samples of one row share every input column)."""
    comb = np.flatnonzero(data.combined)
    fx = comb[data.longitudinal[comb]]         # validation appends the Fy samples in the order of the Fx ones
    fy = comb[~data.longitudinal[comb]]
    n = min(len(fx), len(fy))
    return fx[:n], fy[:n]


def _combined_groups(data, fx):
    """Sweeps of the combined Fx samples, each with its held slip angle [deg] (median)."""
    ids = data.sweep_ids()[fx]
    groups = [np.flatnonzero(ids == k) for k in np.unique(ids)]
    return [(g, float(np.median(data["slip_angle_deg"][fx][g]))) for g in groups]


def _plot_fit_with_combined(data, predicted, path, title, label, tests):
    """As :func:`plot_fit`, plus for combined slip: Fx and Fy against slip ratio at each held slip
    angle, and Fy against Fx (the friction ellipse) measured (points) and model (lines)."""
    import matplotlib  # lazy: matplotlib only when plotting
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    predicted = np.asarray(predicted)
    ncols = len(tests) + 3
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.6), squeeze=False)
    loads, sweeps = data.load_levels(), data.sweep_ids()
    cmap = matplotlib.colormaps["viridis"]
    for ax, test in zip(axes[0], tests):
        _pure_panel(ax, data, data.measured_force, test, loads, sweeps, predicted, cmap=cmap)
    fx, fy = _combined_pairs(data, predicted)
    groups = _combined_groups(data, fx)
    top = max(abs(a) for _, a in groups)
    acmap = matplotlib.colormaps["plasma"]
    ax_x, ax_y, ax_e = axes[0][len(tests):]
    shown = set()
    for g, a in groups:
        color = acmap(0.85 * abs(a) / top)
        name = f"alpha = {a:.1f} deg"
        for rows_fx, rows_fy, in ((fx[g], fy[g]),):
            s = data["slip_ratio"][rows_fx]
            order = np.argsort(s)
            ax_x.plot(s, data["Fx_N"][rows_fx], ".", ms=3, color=color, alpha=0.5)
            ax_x.plot(s[order], predicted[rows_fx][order], "-", color=color, lw=1.2,
                      label=None if name in shown else name)
            shown.add(name)
            ax_y.plot(s, data["Fy_N"][rows_fy], ".", ms=3, color=color, alpha=0.5)
            ax_y.plot(s[order], predicted[rows_fy][order], "-", color=color, lw=1.2)
            ax_e.plot(data["Fx_N"][rows_fx], data["Fy_N"][rows_fy], ".", ms=3, color=color, alpha=0.5)
            ax_e.plot(predicted[rows_fx][order], predicted[rows_fy][order], "-", color=color, lw=1.2)
    ax_x.set(xlabel="slip ratio [-]", ylabel="Fx [N]", title="combined slip: Fx at held slip angles")
    ax_y.set(xlabel="slip ratio [-]", ylabel="Fy [N]", title="combined slip: Fy at held slip angles")
    ax_e.set(xlabel="Fx [N]", ylabel="Fy [N]", title=f"friction ellipse (points measured, lines {label})")
    return _finish_combined_figure(fig, axes, ax_e, title, path)


def _plot_residuals_with_combined(data, residual, path, title, tests):
    """As :func:`plot_residuals`, plus for combined slip: the Fx and the Fy residual against slip
    ratio at each held slip angle, and the residual vector (dFx, dFy) on the measured friction
    ellipse (arrows), which shows where along the ellipse an effect adds or removes force."""
    import matplotlib  # lazy: matplotlib only when plotting
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
    r = np.asarray(residual)
    ncols = len(tests) + 3
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.6), squeeze=False)
    loads, sweeps = data.load_levels(), data.sweep_ids()
    cmap = matplotlib.colormaps["viridis"]
    for ax, test in zip(axes[0], tests):
        _pure_panel(ax, data, r, test, loads, sweeps, residual=True, cmap=cmap)
        ax.axhline(0.0, color="k", lw=0.8)
    fx, fy = _combined_pairs(data, r)
    groups = _combined_groups(data, fx)
    top = max(abs(a) for _, a in groups)
    acmap = matplotlib.colormaps["plasma"]
    ax_x, ax_y, ax_e = axes[0][len(tests):]
    shown = set()
    for g, a in groups:
        color = acmap(0.85 * abs(a) / top)
        rx, ry = fx[g], fy[g]
        name = f"alpha = {a:.1f} deg"
        ax_x.plot(data["slip_ratio"][rx], r[rx], ".", ms=3, color=color, label=None if name in shown else name)
        shown.add(name)
        ax_y.plot(data["slip_ratio"][ry], r[ry], ".", ms=3, color=color)
        ax_e.quiver(data["Fx_N"][rx], data["Fy_N"][ry], r[rx], r[ry], color=color, angles="xy", scale_units="xy",
                    scale=0.1, width=0.003)
    for ax in (ax_x, ax_y):
        ax.axhline(0.0, color="k", lw=0.8)
    ax_x.set(xlabel="slip ratio [-]", ylabel="Fx measured - model [N]", title="combined slip: Fx residual")
    ax_y.set(xlabel="slip ratio [-]", ylabel="Fy measured - model [N]", title="combined slip: Fy residual")
    ax_e.set(xlabel="Fx [N]", ylabel="Fy [N]", title="residual (dFx, dFy) x 10 on the measured ellipse")
    return _finish_combined_figure(fig, axes, ax_e, title, path)
