"""What a fit cannot identify: correlated pairs, flat parameters, equal-cost optima, swapped labels.

:func:`~vehsim.analysis.fit.fit_model` attaches :func:`identifiability_report` to every
:class:`~vehsim.analysis.fit.FitResult` (``fit.identifiability``, ``to_dict()["identifiability"]``).
All thresholds are in units of the fit's own noise, one *chi-square unit* being
``s^2 = RSS / (n - p)``: a change of the residual sum of squares by ``s^2`` is a change of
``chi^2 = RSS / s^2`` by 1.

Label order (interchangeable effects)
-------------------------------------
Two effects of the same form added together, e.g. the rubber-snow and snow-snow brushes of the
double model (Eq. 5.1-5.4), give the same total force when their parameters are exchanged, so the
data fix the pair but not which is which: different starts end in mirror-image optima of equal
cost. An effect removes this symmetry by declaring an *ordering rule*:

* ``saturates_before`` (str): the name of the other effect; the rule is that this effect's
  ``order_key(fitted)`` (a float; for a brush the limit slip ``3 mu / C`` of Eq. 4.25, the slip of
  full sliding) is not larger than the other's. ``fitted`` is the set of the effect's fields that
  are fitted (e.g. only the lateral stiffness without longitudinal tests);
* ``exchanged(other) -> (self', other')``: the two effects with their force laws swapped and
  their names kept, so that the tire's total force is unchanged.

:class:`~vehsim.tires.brush.BrushEffect` implements both, and the built-in rubber-snow brush
declares ``saturates_before="snow_snow"`` (thesis Sec. 5.2, Fig. 5.4: the rubber contact saturates
first; Tables 5.1/5.2 give limit slips 0.10 and 0.48). After each start of the fit,
:class:`LabelOrder` checks every declared rule; a start that violates one is mapped to the
equivalent labelling and polished again from there (the mapped point has the same cost, so the
polish only removes bound clipping), so that every start and every seed report the same labelling.
A user effect pair opts in the same way; an effect without ``saturates_before`` is left alone.

The report
----------
``correlated``
    Parameter pairs with ``|corr| > 0.95`` in the Jacobian covariance ``(J^T J)^-1 s^2``, each with
    the combination the data do fix: ``a + w b`` with ``w = -cov_ab / var_b`` has the smallest
    variance, ``var_a (1 - corr^2)``.
``flat``
    Parameters the data leave undetermined over a large part of their bounds: a flat direction of
    ``J^T J`` (no standard error), or a linearised 95 % interval (``+-1.96 SE``, i.e.
    ``delta chi^2 = 3.84``) wider than half the bound range, or a 1-D slice (the others held at the
    optimum, five points across the bounds) along which RSS changes by less than ``3.84 s^2``.
``multiple_optima``
    Starts that ended within one chi-square unit of the best cost (``RSS - RSS_best < s^2``) with
    some parameter more than three standard errors (or 1 % of its range where it has none) away
    from the best: optima the data cannot choose between. (With a robust loss its cost, twice
    ``least_squares``' ``cost``, stands in for RSS: approximate.)
``label_order``
    Every ordering rule, the order keys at the optimum, and how many starts had to be relabelled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..plots import save_figure

__all__ = ["LabelOrder", "gauss_newton", "covariance", "identifiability_report", "plot_cost_contour", "CORRELATION_LIMIT",
           "CHI2_95"]

#: |correlation| above which a parameter pair is reported as confounded.
CORRELATION_LIMIT = 0.95
#: Chi-square quantile of 95 % for one degree of freedom.
CHI2_95 = 3.841
#: Share of the bound range a 95 % interval must cover for a parameter to count as flat.
FLAT_SHARE = 0.5


def _rules(problem):
    """Declared ordering rules ``[(first, second)]`` of the problem's model (first condition)."""
    if not problem.groups:
        return []
    model = problem.groups[0][1]
    names = set(model.effect_names)
    out = []
    for e in model.effects:
        other = getattr(e, "saturates_before", None)
        if other and other != e.name and other in names and callable(getattr(e, "exchanged", None)) \
                and callable(getattr(e, "order_key", None)):
            out.append((e.name, other))
    return out


@dataclass
class LabelOrder:
    """Keeps every start of a fit in the labelling the model's ordering rules declare.

    Called by :func:`vehsim.analysis.fit.solve` after each start as ``after_start(res, refit)``,
    ``res`` a :func:`scipy.optimize.least_squares` result in the unit-cube coordinates of
    ``names``, ``refit(u0)`` the same least-squares run from ``u0``; returns the result to keep and
    records each start's end point in :attr:`starts`. A relabelled start is kept when its polished
cost is within 0.1 chi-square unit of the original (otherwise the original is kept and
counted as ``against_rule``).

    Parameters
    ----------
    problem : FitProblem
    names : list of str
        The fitted parameters, in the optimiser's order.
    values : dict
        Values of all parameters (the held ones are taken from here).
    """

    problem: object
    names: list
    values: dict
    starts: list = field(default_factory=list)

    def __post_init__(self):
        self.rules = _rules(self.problem)
        self.lo, hi = self.problem.bounds(self.names)
        self.span = hi - self.lo

    def _values(self, u):
        return self.values | dict(zip(self.names, (self.lo + np.asarray(u) * self.span).tolist()))

    def _model(self, values):
        model = self.problem.groups[0][1]
        keys = set(model.fit_parameters())
        return model.with_parameters({k: v for k, v in values.items() if k in keys})

    def _fitted(self, effect_name):
        prefix = effect_name + "."
        return {k[len(prefix):] for k in self.names if k.startswith(prefix)}

    def keys(self, values) -> list[dict]:
        """Each rule with the order keys of its two effects at ``values``."""
        model = self._model(values)
        out = []
        for first, second in self.rules:
            fitted = self._fitted(first) | self._fitted(second)
            out.append({"first": first, "second": second,
                        "key": getattr(model.effect(first), "order_key_label", "order key"),
                        "first_key": float(model.effect(first).order_key(fitted)),
                        "second_key": float(model.effect(second).order_key(fitted))})
        return out

    def violated(self, values):
        """The first rule ``(first, second)`` that ``values`` break, or None."""
        for rule in self.keys(values):
            if rule["first_key"] > rule["second_key"] and (self._fitted(rule["first"]) or
                                                           self._fitted(rule["second"])):
                return rule["first"], rule["second"]
        return None

    def relabel(self, values, rule):
        """``values`` with the two effects' force laws exchanged (fitted parameters only)."""
        first, second = rule
        model = self._model(values)
        a, b = model.effect(first).exchanged(model.effect(second))
        new = dict(values)
        for effect in (a, b):
            for f in self._fitted(effect.name):
                new[f"{effect.name}.{f}"] = float(getattr(effect, f))
        return new

    def __call__(self, res, refit):
        relabelled, kept_against_rule = [], False
        for _ in range(2 * len(self.rules)):
            values = self._values(res.x)
            rule = self.violated(values)
            if rule is None:
                break
            new = self.relabel(values, rule)
            u = np.clip((np.array([new[k] for k in self.names]) - self.lo) / self.span, 0.0, 1.0)
            polished = refit(u)
            # same cost up to 0.1 chi-square unit (s^2 = 2 cost / (n - p)): the mirror image
            chi2_unit = 2.0 * res.cost / max(self.problem.n - len(self.names), 1)
            if 2.0 * (polished.cost - res.cost) > 0.1 * chi2_unit:
                kept_against_rule = True           # the mirror image lies outside the bounds
                break
            res = polished
            relabelled.append(f"{rule[0]}<->{rule[1]}")
        self.starts.append({"cost": float(res.cost), "values": self._values(res.x), "relabelled": relabelled,
                            "against_rule": kept_against_rule or self.violated(self._values(res.x)) is not None})
        return res


def gauss_newton(jac_u, span, residual):
    """``(cov, s2, flat)``: Gauss-Newton covariance ``(J^T J)^+ s^2`` of the parameters, J = jac_u / span.

    Directions with a singular value below ``1e-8`` of the largest are dropped (pseudo-inverse);
    ``flat`` holds them (rows: directions in parameter space the data cannot see).
    ``s2 = RSS / (n - p)``.
    """
    n, p = jac_u.shape
    J = jac_u / span
    s2 = float(residual @ residual) / max(n - p, 1)
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    good = S > S[0] * 1e-8 if S.size and S[0] > 0 else np.zeros(p, dtype=bool)
    inv = np.where(good, 1.0 / np.where(good, S, 1.0) ** 2, 0.0)
    return (Vt.T * inv) @ Vt * s2, s2, Vt[~good]


def covariance(jac_u, span, residual):
    """``(cov, s2)`` of :func:`gauss_newton`, as in the fit's standard errors."""
    cov, s2, _ = gauss_newton(jac_u, span, residual)
    return cov, s2


def _g(x):
    return f"{x:.3g}"


def identifiability_report(problem, names, values, res, residual, stderr, label_order=None) -> dict:
    """What the data do not fix about a fit (keys in the module docstring), with plain-word ``text``.

    Parameters
    ----------
    problem : FitProblem
    names : list of str
        Fitted parameters.
    values : dict
        Optimum, all parameters.
    res : scipy.optimize.OptimizeResult or None
        Best least-squares result (its ``jac`` in unit-cube coordinates).
    residual : ndarray
        Measured minus predicted at the optimum [N].
    stderr : dict
        Standard errors of the fit (``None`` for undetermined parameters).
    label_order : LabelOrder, optional
        The recorder of the starts (equal-cost optima, relabelled starts).
    """
    report = {"ok": True, "correlated": [], "flat": [], "multiple_optima": None, "label_order": [],
              "text": [], "correlation_limit": CORRELATION_LIMIT}
    if res is None or not names:
        report["text"] = ["nothing was fitted"]
        return report
    lo, hi = problem.bounds(names)
    span = hi - lo
    p = len(names)
    cov, s2 = covariance(res.jac, span, residual)
    report["chi2_unit_rss"] = s2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    text = []

    # correlated pairs
    determined = np.array([stderr.get(k) is not None for k in names])
    for i in range(p):
        for j in range(i + 1, p):
            if not (determined[i] and determined[j]) or se[i] == 0 or se[j] == 0:
                continue
            rho = float(cov[i, j] / (se[i] * se[j]))
            if abs(rho) <= CORRELATION_LIMIT:
                continue
            # the better determined one second: a + w b with w = -cov_ab / var_b
            a, b = (i, j) if se[i] / span[i] >= se[j] / span[j] else (j, i)
            w = float(-cov[a, b] / cov[b, b])
            value = values[names[a]] + w * values[names[b]]
            combo_se = float(np.sqrt(max(cov[a, a] * (1 - rho**2), 0.0)))
            sign = "+" if w >= 0 else "-"
            combo = f"{names[a]} {sign} {abs(w):.3g} * {names[b]}"
            report["correlated"].append({
                "a": names[i], "b": names[j], "correlation": rho,
                "combination": {"expression": combo, "first": names[a], "second": names[b], "weight": w,
                                "value": float(value), "stderr": combo_se}})
    report["correlated"].sort(key=lambda c: -abs(c["correlation"]))
    for c in report["correlated"]:
        k = c["combination"]
        a, b = k["first"], k["second"]
        factor = stderr[a] / k["stderr"] if k["stderr"] > 0 else np.inf
        text.append(f"{c['a']} and {c['b']} are confounded (correlation {c['correlation']:+.3f}): the data fix "
                    f"{k['expression']} = {_g(k['value'])} +- {k['stderr']:.2g}, {factor:.2g}x more precisely than "
                    f"either alone ({a} = {_g(values[a])} +- {stderr[a]:.2g}, "
                    f"{b} = {_g(values[b])} +- {stderr[b]:.2g})")

    # flat parameters
    base_rss = float(residual @ residual)
    for i, k in enumerate(names):
        reasons = []
        if stderr.get(k) is None:
            reasons.append("a flat direction of J^T J (no standard error)")
        elif 2 * np.sqrt(CHI2_95) * se[i] > FLAT_SHARE * span[i]:
            reasons.append(f"its 95 % interval +-{np.sqrt(CHI2_95) * se[i]:.2g} covers "
                           f"{min(2 * np.sqrt(CHI2_95) * se[i] / span[i], 1.0):.0%} of the bounds")
        grid = lo[i] + np.linspace(0.0, 1.0, 5) * span[i]
        rss = []
        for x in grid:
            r = problem.y - problem.predict(values | {k: float(x)})
            rss.append(float(r @ r))
        slice_rise = max(rss) - base_rss
        if slice_rise < CHI2_95 * s2:
            reasons.append(f"RSS changes by only {slice_rise / s2:.2g} chi-square units across its bounds")
        if reasons:
            report["flat"].append({"parameter": k, "value": float(values[k]), "bounds": [float(lo[i]), float(hi[i])],
                                   "reasons": reasons})
            text.append(f"the data do not fix {k} (= {_g(values[k])} within [{_g(lo[i])}, {_g(hi[i])}]): "
                        + "; ".join(reasons))

    # equal-cost optima from different starts
    if label_order is not None and label_order.starts:
        best = min(label_order.starts, key=lambda s: s["cost"])
        scale = {k: (3 * stderr[k] if stderr.get(k) is not None else 0.01 * span[i]) for i, k in enumerate(names)}
        others = []
        for s in label_order.starts:
            if s is best or 2 * (s["cost"] - best["cost"]) >= s2:
                continue
            moved = {k: s["values"][k] for k in names if abs(s["values"][k] - best["values"][k]) > scale[k]}
            if moved:
                others.append(moved)
        relabelled = sum(bool(s["relabelled"]) for s in label_order.starts)
        report["multiple_optima"] = {
            "starts": len(label_order.starts), "equal_cost_different_parameters": len(others),
            "examples": others[:3]}
        if others:
            diffs = ", ".join(f"{k} {_g(v)} (best {_g(best['values'][k])})" for k, v in others[0].items())
            text.append(f"{len(others)} of {len(label_order.starts)} starts end within 1 chi-square unit of the best "
                        f"cost with different parameters, e.g. {diffs}: the data do not choose between these optima")
        for rule in label_order.keys(values):
            entry = dict(rule, relabelled_starts=relabelled, starts=len(label_order.starts),
                         against_rule=sum(s["against_rule"] for s in label_order.starts))
            report["label_order"].append(entry)
            text.append(f"label order: {rule['first']} saturates before {rule['second']} ({rule['key']} "
                        f"{rule['first_key']:.3g} < {rule['second_key']:.3g}); {relabelled} of "
                        f"{len(label_order.starts)} starts ended with the roles swapped and "
                        f"{'was' if relabelled == 1 else 'were'} relabelled")
            if entry["against_rule"]:
                text.append(f"  {entry['against_rule']} start(s) could not be relabelled within the bounds")
    report["ok"] = not (report["correlated"] or report["flat"] or
                        (report["multiple_optima"] or {}).get("equal_cost_different_parameters"))
    if report["ok"]:
        text.insert(0, "all fitted parameters are identified: no pair correlated beyond "
                       f"{CORRELATION_LIMIT}, none flat, no equal-cost optima with different parameters")
    report["text"] = text
    return report


def plot_cost_contour(fit, path, pair=None, *, n: int = 41, width: float = 4.0):
    """Cost over two parameters, the others held at the optimum: ``delta chi^2 = (RSS - RSS_best) / s^2``.

    Parameters
    ----------
    fit : FitResult
        A fit with an identifiability report.
    path : str or Path
        Figure file (any matplotlib format), written atomically.
    pair : (str, str), optional
        Parameters on the axes; default the most correlated pair of the report, else the two
        parameters with the largest relative standard errors.
    n : int
        Grid points per axis.
    width : float
        Half-width of the grid in standard errors (clipped to the bounds).

    Returns
    -------
    path
    """
    import matplotlib  # lazy: matplotlib only when plotting
    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting


    report = fit.identifiability or {}
    names = list(fit.params)
    if pair is None:
        if report.get("correlated"):
            pair = (report["correlated"][0]["a"], report["correlated"][0]["b"])
        else:
            ranked = sorted((k for k in names if fit.stderr.get(k)),
                            key=lambda k: -fit.stderr[k] / (fit.bounds[k][1] - fit.bounds[k][0]))
            if len(ranked) < 2:
                raise ValueError(f"need two fitted parameters with standard errors, the fit has {ranked}")
            pair = tuple(ranked[:2])
    for k in pair:
        if k not in fit.params or fit.stderr.get(k) is None:
            raise ValueError(f"{k!r} is not a fitted parameter with a standard error; fitted: {names}")
    problem = fit.problem
    values = fit.params | fit.fixed
    s2 = fit.rss / max(fit.n - fit.n_params, 1)
    axes = []
    for k in pair:
        lo, hi = fit.bounds[k]
        axes.append(np.linspace(max(lo, fit.params[k] - width * fit.stderr[k]),
                                min(hi, fit.params[k] + width * fit.stderr[k]), n))
    X, Y = np.meshgrid(*axes)
    D = np.empty_like(X)
    for idx in np.ndindex(X.shape):
        r = problem.y - problem.predict(values | {pair[0]: float(X[idx]), pair[1]: float(Y[idx])})
        D[idx] = (float(r @ r) - fit.rss) / s2
    fig, ax = plt.subplots(figsize=(6.0, 4.8))
    levels = [1.0, 2.3, 4.0, 6.2, 9.2, 16.0, 25.0]
    cs = ax.contour(X, Y, D, levels=levels, cmap="viridis")
    ax.clabel(cs, fmt="%g", fontsize=8)
    # the linearised profile (the other parameters re-fitted): d^T C^-1 d with C the pair's covariance
    if fit.jacobian_u is not None:
        i, j = (names.index(k) for k in pair)
        lo_all, hi_all = problem.bounds(names)
        cov, _ = covariance(fit.jacobian_u, hi_all - lo_all, fit.residual)
        C = cov[np.ix_([i, j], [i, j])]
        if np.linalg.det(C) > 0:
            dx, dy = X - fit.params[pair[0]], Y - fit.params[pair[1]]
            Ci = np.linalg.inv(C)
            P = Ci[0, 0] * dx**2 + 2 * Ci[0, 1] * dx * dy + Ci[1, 1] * dy**2
            ax.contour(X, Y, P, levels=[2.3, 6.2], colors="0.4", linestyles="--")
            ax.plot([], [], "--", color="0.4", label="others re-fitted (linearised): 68 %, 95 %")
    ax.plot([], [], "-", color="C0", label="others held at the optimum (slice)")
    ax.plot(fit.params[pair[0]], fit.params[pair[1]], "k+", ms=12, label="optimum")
    rho = next((c["correlation"] for c in report.get("correlated", ()) if {c["a"], c["b"]} == set(pair)), None)
    ax.set_xlabel(pair[0])
    ax.set_ylabel(pair[1])
    note = f", correlation {rho:+.3f}" if rho is not None else ""
    ax.set_title(f"delta chi-square over {pair[0]} and {pair[1]}{note}\n(2.3 and 6.2 are the joint 68 % / 95 %"
                 " contours)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, close=True)
    return path
