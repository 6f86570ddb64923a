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
  means against the within-bin scatter. Pure noise gives ``eta ~ bins / n``; a variable is called
  structured when ``eta >= min_share`` (5 %) and ``p < alpha``. Noise that grows with load is not
  structure: it raises the RMSE at high load but not the bin means.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from ..measurements.schema import TireMeasurements

__all__ = ["residual_regions", "residual_structure", "sliding_mask", "plot_fit", "plot_residuals"]

_SKIP_EXTRA = ("sweep",)   # and response_* columns (measured outputs, vehsim import: docs/import.md)
_UNITS = {"Fz_N": " N", "vx_mps": " m/s", "snow_depth_m": " m"}


def sliding_mask(data: TireMeasurements, models=None) -> np.ndarray:
    """True where the rubber contact slides over the whole patch (psi >= 1, Eq. 4.25-4.27).

    ``models`` is ``{Condition: TireModel}`` (e.g. ``FitResult.models()``); the limit slips are
    those of each model's first brush effect. Without a brush, Table 5.1's nordic limits are used.
    """
    from ..tires.brush import BrushEffect
    from ..tires.kinematics import theoretical_slip
    from ..tires.params import RUBBER_SNOW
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


def _levels(values, max_levels=6, quantiles=4):
    """Integer level per sample and a label per level: distinct values if few, else quantile bins."""
    values = np.asarray(values)
    if values.dtype.kind in "US":
        labels, ids = np.unique(values, return_inverse=True)
        return ids, [str(x) for x in labels]
    from ..measurements.schema import _level_ids
    ids = _level_ids(values.astype(float), abs_gap=1e-6 * (1 + np.max(np.abs(values))))
    if ids.max() + 1 <= max_levels:
        labels = [f"{np.mean(values[ids == k]):.4g}" for k in range(ids.max() + 1)]
        return ids, labels
    edges = np.quantile(values, np.linspace(0, 1, quantiles + 1))
    ids = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, quantiles - 1)
    labels = [f"{edges[k]:.4g} to {edges[k + 1]:.4g}" for k in range(quantiles)]
    return ids, labels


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
    variables = ["test", "snow", "snow_depth_m", "Fz_N", "vx_mps"]
    variables += [c for c in data.extra_columns if c not in _SKIP_EXTRA and not c.startswith("response_")]
    for name in variables:
        ids, labels = _levels(data[name])
        if len(labels) < 2:
            continue
        rows += [_row(name, labels[k], r[ids == k]) for k in range(len(labels))]
    return rows


def _bin_test(r, ids):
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
    return ss_between / ss_total, float(stats.f.sf(F, k, r.size - k)), means, counts


def _interaction_test(r, main_ids, cell_ids):
    """Share of the residual sum of squares carried by cell means beyond the main-effect means,
    and the F-test p-value of that increment; also the cell means (indexed by cell id)."""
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
    out = []

    def add(name, ids, mask, description):
        if mask.sum() < 4 or ids[mask].max() < 1:
            return
        share, p, means, counts = _bin_test(r[mask], ids[mask])
        structured = bool(share >= min_share and p < alpha)
        out.append({"variable": name, "share": float(share), "p_value": float(p), "structured": structured,
                    "n": int(mask.sum()), "description": description() if structured else None})

    s, a = data["slip_ratio"], data["slip_angle_deg"]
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
    variables = ["Fz_N", "vx_mps", "snow", "snow_depth_m", "test"]
    variables += [c for c in data.extra_columns if c not in _SKIP_EXTRA and not c.startswith("response_")]
    nice = {"Fz_N": "load", "vx_mps": "speed", "snow": "snow type", "snow_depth_m": "snow depth", "test": "test"}
    for name in variables:
        ids, labels = _levels(data[name])
        if len(labels) < 2:
            continue

        def text(ids=ids, labels=labels, name=name):
            means = np.array([np.mean(r[ids == k]) for k in range(len(labels))])
            if data[name].dtype.kind in "US" or len(labels) < 3:
                parts = ", ".join(f"{lab}: {m:+.0f} N" for lab, m in zip(labels, means))
                return f"the bias differs by {nice.get(name, name)} ({parts})"
            rho = stats.spearmanr(np.arange(len(labels)), np.abs(means))[0]
            trend = "grows with" if rho > 0.5 else "falls with" if rho < -0.5 else "varies with"
            unit = _UNITS.get(name, "")
            return f"the error {trend} {nice.get(name, name)} (bias {means[0]:+.0f} N at {labels[0]}{unit} to " \
                   f"{means[-1]:+.0f} N at {labels[-1]}{unit})"
        add(name, ids, everything, text)
    # interactions: does the error's dependence on slip change with load, speed, snow, ...?
    for test_mask, slip, slip_name in ((lon, s, "slip_ratio"), (~lon, a, "slip_angle_deg")):
        if test_mask.sum() < 12:
            continue
        slip_ids, _ = _slip_bins(slip[test_mask], 6)
        for name in variables:
            if name == "test":
                continue
            ids, labels = _levels(data[name][test_mask])
            if len(labels) < 2:
                continue
            cells = slip_ids * len(labels) + ids
            share, p, cell_means = _interaction_test(r[test_mask], slip_ids, cells)
            structured = bool(share >= min_share and p < alpha)
            description = None
            if structured:
                rr = r[test_mask]
                slip_means = np.bincount(slip_ids, weights=rr) / np.maximum(np.bincount(slip_ids), 1)
                dev = cell_means[cells] - slip_means[slip_ids]
                per_level = np.array([np.sqrt(np.mean(dev[ids == k] ** 2)) for k in range(len(labels))])
                worst = int(np.argmax(per_level))
                rho = stats.spearmanr(np.arange(len(labels)), per_level)[0] if len(labels) >= 3 else 0.0
                trend = (f", growing with {nice.get(name, name)}" if rho > 0.5 else
                         f", falling with {nice.get(name, name)}" if rho < -0.5 else "")
                unit = _UNITS.get(name, "")
                description = (f"the error's dependence on {slip_name.replace('_deg', '').replace('_', ' ')} changes with "
                               f"{nice.get(name, name)} (largest at {labels[worst]}{unit}: {per_level[worst]:.0f} N rms"
                               f"{trend})")
            out.append({"variable": f"{slip_name} x {name}", "share": float(share), "p_value": float(p),
                        "structured": structured, "n": int(test_mask.sum()), "description": description})
    mean = float(np.mean(r))
    se = float(np.std(r) / np.sqrt(r.size))
    out.sort(key=lambda v: -v["share"])
    found = [v for v in out if v["structured"]]
    if found:
        summary = "; ".join(v["description"] for v in found)
    else:
        summary = "no structure: the residual shows no systematic bias along slip, load, speed or snow"
    if abs(mean) > 4 * se and abs(mean) > 0.05 * np.sqrt(np.mean(r**2)):
        summary += f"; overall bias {mean:+.0f} N"
    return {"structured": bool(found), "summary": summary, "mean_residual_N": mean, "variables": out}


def _sweep_lines(ax, x, y, ids, color, **kw):
    for k in np.unique(ids):
        m = ids == k
        order = np.argsort(x[m])
        ax.plot(x[m][order], y[m][order], color=color, **kw)


def plot_fit(data: TireMeasurements, predicted, path, title: str = "data vs model", label: str = "model"):
    """Measured (points) and model (lines) force against slip, one panel per test, coloured by load.

    Written atomically to ``path`` (any matplotlib format).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..plots import save_figure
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
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..plots import save_figure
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
    import matplotlib
    import matplotlib.pyplot as plt
    from ..plots import save_figure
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
    ax_e.set_aspect("equal", adjustable="datalim")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path


def _plot_residuals_with_combined(data, residual, path, title, tests):
    """As :func:`plot_residuals`, plus for combined slip: the Fx and the Fy residual against slip
    ratio at each held slip angle, and the residual vector (dFx, dFy) on the measured friction
    ellipse (arrows), which shows where along the ellipse an effect adds or removes force."""
    import matplotlib
    import matplotlib.pyplot as plt
    from ..plots import save_figure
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
    ax_e.set_aspect("equal", adjustable="datalim")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path
