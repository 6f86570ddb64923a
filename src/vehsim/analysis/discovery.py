"""Learn the law no candidate has: search sparse generalisations of the base laws (``diagnose --discover``).

The library (:func:`law_library`) holds physically meaningful one-coefficient generalisations of the
base model, each a :class:`~vehsim.tires.base.KernelEffect` written by :mod:`vehsim.tires.discovered`:

* a brush parameter (``mu`` or ``C`` of either brush) times a factor ``1 + k x`` of one condition
  ``x``: load ``dfz``, sliding speed, rolling speed, snow depth, snow density, braking vs traction,
  left vs right (a condition the data do not vary is left out: it would only rename ``mu_0``);
* an added force opposing the sliding velocity, ``|F| = A g(slip) F_z``, with a shape ``g``:
  constant, linear, a smooth step or a saturation at the rubber's or the snow brush's limit slip.

Search (docs/diagnosis.md, "Discovering a law"): measured on the test truths, fitting every law
jointly with the base is 4-6x slower than needed and names the same law; the search therefore

1. **screens** every one-coefficient law by a score test on the base fit: the law's feature (the
   change of the prediction per unit coefficient at 0, i.e. its Jacobian column) is regressed on
   the base residual together with the base's own Jacobian columns (so a law that only moves the
   base parameters scores nothing). The fall of the RSS gives ``F`` with 1 and ``n - p - 1``
   degrees of freedom. This is sparse regression of the residual on a feature library with one
   term at a time (forward selection, the base Jacobian always in); PySINDy's STLSQ on the same
   library is compared in ``benchmarks/discovery.py``;
2. **expands** the laws whose screen passes ``p < alpha / M``: the ``FINALISTS`` best, the best
   law of each of the two best conditions with its other forms (rational ``1 / (1 + k x)`` and
   quadratic factors; ``F_z^n`` and sinkage scales of a force) and a two-term law (friction and
   stiffness of one brush, each with its best condition) where the screen passes both;
3. **confirms** each finalist with the candidates' own rules (:func:`vehsim.analysis.verdict.candidate_loop`
   and :func:`~vehsim.analysis.verdict.judge`): joint nonlinear refit with the base, the same
   sweep-blocked folds, the F-test, the block t of the held-out gain, the CV gain and BIC, and
   the plausible ranges; look-alikes are separated by the block t and named with the measurement
   that would tell them apart.

Rule against false discoveries: M laws are tried (every screened law and every expansion). The
screen's F-test and the confirmation's F-test are Bonferroni-corrected over M (``alpha / M``; the
confirmation's is the candidates' correlated-noise form, ``diagnosis.confirmation_f_test``),
and the held-out block t must pass the one-sided ``1 - 0.05 / M`` quantile instead of 0.95; a law
is reported only when all confirmation decisions pass on the held-out folds.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from ..io.atomic import atomic_path
from ..snow import get_snow
from ..tires.brush import PLAUSIBLE_BRUSH, BrushEffect
from ..tires.discovered import (FORMS, SCALES, SHAPES, VARIABLES, brush_law_source, camel, force_law_source,
                                load_source, sliding_speed_law)
from ..tires.kinematics import rolling_speed_law, wheel_kinematics
from ..tires.load_sensitivity import PLAUSIBLE_LOAD_SENSITIVITY
from .candidates import Candidate, Condition, add_candidates
from .fit import FitProblem
from .reduction import reduced_problem

__all__ = ["Law", "law_library", "features", "screen", "expand", "discover", "Discovery", "FINALISTS", "equation",
           "effect_text", "write_effect_file", "write_discovered", "separating_measurement"]

#: Screened laws expanded into their forms and confirmed by refit and cross-validation.
FINALISTS = 2
#: The coefficient's fit range: the factor may change by up to this much over the data's range of x.
FIT_SPAN = 1.5
#: Plausible: the factor changes by at most this fraction over the data's range of the condition.
PLAUSIBLE_SPAN = 0.7
#: Added-force amplitude [force / load]: fit range and plausible range.
AMPLITUDE_FIT, AMPLITUDE_PLAUSIBLE = (-0.5, 0.5), (-0.3, 0.3)
EXPONENT_FIT, EXPONENT_PLAUSIBLE = (0.2, 3.0), (0.3, 2.0)

_PARAM_WORD = {"mu": "friction", "C": "slip stiffness"}
_VARIABLE_WORD = {"load": "load", "sliding_speed": "sliding speed", "rolling_speed": "rolling speed",
                  "snow_depth": "snow depth", "snow_density": "snow density", "braking_traction": "braking vs traction",
                  "left_right": "left vs right"}


@dataclass(frozen=True)
class Law:
    """One law of the library: a generalised brush (``terms``) or an added force (``shape``, ``scale``)."""

    kind: str                       # "brush" or "force"
    brush: str                      # the brush generalised, or the one whose limit slip shapes the force
    terms: tuple = ()               # ((param, variable, form), ...) for a brush law
    shape: str = ""
    scale: str = "Fz"

    @property
    def name(self) -> str:
        if self.kind == "brush":
            parts = [f"{p}_{v}" + ("" if f == "linear" else f"_{f}") for p, v, f in self.terms]
            return f"{self.brush}_" + "_".join(parts)
        ref = f"_{self.brush}" if self.shape in ("step", "saturating") else ""
        scale = {"Fz": "", "Fz^n": "_fzn", "sinkage": "_sinkage"}[self.scale]
        return f"force_{self.shape}{ref}{scale}"

    @property
    def class_name(self) -> str:
        return camel(self.name)

    @property
    def depends_on(self) -> list[str]:
        if self.kind == "brush":
            return sorted({v for _, v, _ in self.terms})
        out = ["slip", "load"]
        return out + (["snow_depth", "snow_type"] if self.scale == "sinkage" else [])

    @property
    def coefficients(self) -> list[str]:
        if self.kind == "brush":
            return [f"{p}_{c}" for p, _, f in self.terms for c in FORMS[f][1]]
        return ["amplitude"] + (["exponent"] if self.scale == "Fz^n" else [])

    def describe(self) -> str:
        if self.kind == "brush":
            return "; ".join(f"{self.brush} {_PARAM_WORD[p]} as a {f} function of {_VARIABLE_WORD[v]}"
                             for p, v, f in self.terms)
        what = {"constant": "constant", "linear": "linear in slip", "step": f"a smooth step at the {self.brush} "
                "limit slip", "saturating": f"saturating at the {self.brush} limit slip"}[self.shape]
        return f"an added force opposing sliding, {what}, scaled by {SCALES[self.scale][1]}"


@dataclass
class Context:
    """What the library needs to know about the data and the base fit."""

    brushes: dict                   # brush name -> base BrushEffect (first condition)
    values: dict                    # base "effect.field" -> value (fitted and held)
    ranges: dict                    # variable -> max |x| over the data
    depths: tuple
    conditions: list

    def brush_values(self, brush: str) -> dict:
        e = self.brushes[brush]
        out = {k: float(getattr(e, k)) for k in ("mu_kinetic", "stiffness_x_per_load", "stiffness_y_per_load")}
        out.update({k.split(".", 1)[1]: v for k, v in self.values.items() if k.startswith(brush + ".")
                    and k.split(".", 1)[1] in out})
        return out

    def limit_slips(self, brush: str) -> tuple[float, float]:
        v, e = self.brush_values(brush), self.brushes[brush]
        shrink = e.contact_length_ratio ** 2
        return (3 * v["mu_kinetic"] / (v["stiffness_x_per_load"] * shrink),
                3 * v["mu_kinetic"] / (v["stiffness_y_per_load"] * shrink))


def _variable_ranges(data) -> dict:
    """max |x| of each condition variable over the data (0 where the data do not vary it)."""
    s, a_deg, Fz, vx = (np.asarray(data[k], float) for k in ("slip_ratio", "slip_angle_deg", "Fz_N", "vx_mps"))
    a = np.deg2rad(a_deg)
    kin = wheel_kinematics(s, a, Fz, vx)
    depths = np.asarray(data["snow_depth_m"], float)
    density = np.array([get_snow(n).density_kg_m3 for n in data["snow"]], float)
    x = {"load": (Fz - 4000.0) / 4000.0, "sliding_speed": sliding_speed_law(s, a, vx),
         "rolling_speed": (rolling_speed_law(s, vx) - 8.33) / 8.33, "snow_depth": (depths - 0.025) / 0.025,
         "snow_density": (density - 400.0) / 400.0, "braking_traction": kin.cos_beta, "left_right": kin.sin_beta}
    out = {}
    for k, v in x.items():
        varied = np.ptp(v) > 1e-6 * max(np.max(np.abs(v)), 1.0) and np.ptp(v) > 1e-9
        if k == "braking_traction":
            varied = bool(np.any(v > 0.5) and np.any(v < -0.5))
        if k == "left_right":
            varied = bool(np.any(v > 0.5) and np.any(v < -0.5))
        out[k] = float(np.max(np.abs(v))) if varied else 0.0
    return out


def law_library(ctx: Context) -> list[Law]:
    """Every one-coefficient law (linear form, ``F_z`` scale) that the data can see."""
    laws = []
    for brush in ctx.brushes:
        for param in ("mu", "C"):
            for variable in VARIABLES:
                if ctx.ranges.get(variable, 0.0) > 0:
                    laws.append(Law("brush", brush, ((param, variable, "linear"),)))
    first = next(iter(ctx.brushes))
    laws += [Law("force", first, shape="constant"), Law("force", first, shape="linear")]
    for brush in ctx.brushes:
        laws += [Law("force", brush, shape="step"), Law("force", brush, shape="saturating")]
    return laws


def _coefficient_bounds(law: Law, ctx: Context) -> tuple[dict, dict]:
    fit, plausible = {}, {}
    if law.kind == "brush":
        for param, variable, form in law.terms:
            xmax = max(ctx.ranges[variable], 1e-9)
            if variable == "load" and form == "linear":       # the Magic Formula's ranges, as the load candidates
                key = "mu_load" if param == "mu" else "stiffness_load"
                fit[f"{param}_k1"] = (-FIT_SPAN / xmax, FIT_SPAN / xmax)
                plausible[f"{param}_k1"] = PLAUSIBLE_LOAD_SENSITIVITY[key]
            elif form == "rational":
                fit[f"{param}_k1"] = (-0.6 / xmax, 3.0 / xmax)
                plausible[f"{param}_k1"] = (-0.4 / xmax, 2.0 / xmax)
            else:
                fit[f"{param}_k1"] = (-FIT_SPAN / xmax, FIT_SPAN / xmax)
                plausible[f"{param}_k1"] = (-PLAUSIBLE_SPAN / xmax, PLAUSIBLE_SPAN / xmax)
            if form == "quadratic":     # the two terms may compensate each other: wider ranges for both
                fit[f"{param}_k1"] = (-2 * FIT_SPAN / xmax, 2 * FIT_SPAN / xmax)
                plausible[f"{param}_k1"] = (-FIT_SPAN / xmax, FIT_SPAN / xmax)
                fit[f"{param}_k2"] = (-2 * FIT_SPAN / xmax**2, 2 * FIT_SPAN / xmax**2)
                plausible[f"{param}_k2"] = (-FIT_SPAN / xmax**2, FIT_SPAN / xmax**2)
        base = BrushEffect.fit_bounds
        brush_fit = {k: base[k] for k in ("mu_kinetic", "stiffness_x_per_load", "stiffness_y_per_load")}
        return brush_fit | fit, dict(PLAUSIBLE_BRUSH.get(law.brush, {})) | plausible
    fit["amplitude"], plausible["amplitude"] = AMPLITUDE_FIT, AMPLITUDE_PLAUSIBLE
    if law.scale == "Fz^n":
        fit["exponent"], plausible["exponent"] = EXPONENT_FIT, EXPONENT_PLAUSIBLE
    return fit, plausible


def equation(law: Law, values: dict, stderr: dict | None = None) -> str:
    """The law in the user's words: ``rubber_snow.mu = 0.311 (1 - 0.25 dfz), dfz = (Fz - 4000 N) / 4000 N``."""
    stderr = stderr or {}

    def num(key, signed=False):
        v = float(values.get(key, 0.0))
        se = stderr.get(key)
        text = f"{abs(v):.3g}" if signed else f"{v:.4g}"
        if se is not None:
            text = f"({text} ± {se:.2g})" if signed else f"{text} ± {se:.2g}"
        return (("+ " if v >= 0 else "- ") + text) if signed else text

    if law.kind == "brush":
        parts, defs = [], []
        for param, variable, form in law.terms:
            symbol, _, definition, _ = VARIABLES[variable]
            base = "mu_kinetic" if param == "mu" else "stiffness_x_per_load"
            c = [num(f"{param}_{k}", signed=True) for k in FORMS[form][1]]
            if form == "linear":
                factor = f"(1 {c[0]} {symbol})"
            elif form == "rational":
                factor = f"/ (1 {c[0]} {symbol})"
            else:
                factor = f"(1 {c[0]} {symbol} {c[1]} {symbol}^2)"
            label = "mu" if param == "mu" else "C (x and y)"
            lead = num(base) + ("" if param == "mu" else f", C_y = {num('stiffness_y_per_load')} at x = 0")
            parts.append(f"{law.brush}.{label} = {lead} {factor}" if param == "mu" else
                         f"{law.brush}.C = C_0 {factor}, C_x0 = {lead}")
            defs.append(definition)
        return "; ".join(parts) + ", " + ", ".join(dict.fromkeys(defs))
    shape = SHAPES[law.shape][1].format(brush=law.brush)
    scale = SCALES[law.scale][1].format(n=num("exponent"))
    return (f"added |F| = {num('amplitude')} {shape} {scale}, opposing the sliding velocity "
            f"(sigma = |theoretical slip|)")


def law_source(law: Law, ctx: Context, values: dict, doc: str) -> str:
    """Module text of ``law`` with field values ``values`` (own field names)."""
    fit, plausible = _coefficient_bounds(law, ctx)
    if law.kind == "brush":
        e = ctx.brushes[law.brush]
        return brush_law_source(law.class_name, law.name, law.brush, law.terms, ctx.brush_values(law.brush) | values,
                                fit, plausible, doc, e.contact_length_ratio)
    lx, ly = ctx.limit_slips(law.brush)
    return force_law_source(law.class_name, law.name, law.shape, law.scale,
                            {"limit_slip_x": lx, "limit_slip_y": ly, "brush": law.brush} | values, fit, plausible, doc)


def law_candidate(law: Law, ctx: Context, values: dict | None = None, doc: str = "") -> tuple[Candidate, str]:
    """The candidate of ``law`` (its class built from the text it will be written as), and that text."""
    source = law_source(law, ctx, values or {}, doc or law.describe())
    cls = load_source(source, law.class_name)
    fields = {f.name for f in dataclasses.fields(cls)}

    def build(c: Condition, cls=cls):
        kwargs = {k: v for k, v in (("depth_m", c.depth_m), ("snow", c.snow)) if k in fields}
        return cls(**kwargs)
    return Candidate(law.name, build, law.describe(), "discovered", law.kind == "brush" and law.brush or None), source


# -- 1. screen ---------------------------------------------------------------------------------------
def _jacobian(problem: FitProblem, values: dict, names) -> np.ndarray:
    cols = []
    for k in names:
        lo, hi = problem.table[k][1]
        h = 1e-5 * (hi - lo)
        v = values[k]
        a = problem.predict(values | {k: v - h})
        b = problem.predict(values | {k: v + h})
        cols.append((b - a) / (2 * h))
    return np.column_stack(cols) if cols else np.zeros((problem.n, 0))


def features(data, base_builder, base_fit, laws, ctx: Context, reduction=None):
    """The linearised library on the base fit: ``(r, J, F, bounds)``, the base residual, the base's
    Jacobian columns, one column per law (its prediction's change per unit coefficient at 0) and each
    law's coefficient range (fit samples only when ``reduction``)."""
    base_problem = reduced_problem(FitProblem(data, base_builder, None), reduction)
    values = base_fit.params | base_fit.fixed
    y0 = base_problem.predict(values)
    r = base_problem.y - y0
    J = _jacobian(base_problem, values, list(base_fit.params))
    columns, bounds = [], []
    for law in laws:
        cand, _ = law_candidate(law, ctx)
        problem = reduced_problem(FitProblem(data, add_candidates(base_builder, [cand]), None), reduction)
        key = f"{law.name}.{law.coefficients[0]}"
        lo, hi = problem.table[key][1]
        h = 1e-3 * (hi - lo)
        start = {k: v for k, v in values.items() if k in problem.table}
        columns.append((problem.predict(start | {key: h}) - problem.predict(start)) / h)
        bounds.append((lo, hi))
    F = np.column_stack(columns) if columns else np.zeros((len(r), 0))
    return r, J, F, bounds


def screen(data, base_builder, base_fit, laws, ctx: Context, reduction=None):
    """Score test of every law on the base fit: ``[{law, delta_rss, F, p, beta}]``, best first.

    The law's feature (:func:`features`) is projected off the base's Jacobian columns and regressed
    on the base residual; ``beta`` is the coefficient that regression gives (the start of the refit).
    """
    r, J, F, bounds = features(data, base_builder, base_fit, laws, ctx, reduction)
    n, p = J.shape
    Q = np.linalg.qr(J)[0] if p else np.zeros((n, 0))
    rss = float(r @ r)
    scale = max(float(np.abs(r).max()) ** 2, 1.0)
    rows = []
    for law, f, (lo, hi) in zip(laws, F.T, bounds):
        f = f - Q @ (Q.T @ f)
        ff = float(f @ f)
        gain = float((r @ f) ** 2 / ff) if ff > 1e-12 * scale else 0.0
        dof = max(n - p - 1, 1)
        stat = gain / max((rss - gain) / dof, 1e-300)
        beta = float((r @ f) / ff) if gain > 0 else 0.0
        rows.append({"law": law, "name": law.name, "delta_rss": gain, "F": stat, "beta": float(np.clip(beta, lo, hi)),
                     "p": float(stats.f.sf(stat, 1, dof)) if gain > 0 else 1.0})
    rows.sort(key=lambda row: -row["delta_rss"])
    return rows


# -- 2. expand ---------------------------------------------------------------------------------------
def expand(passed, ctx: Context, finalists: int = FINALISTS) -> list[tuple[Law, dict]]:
    """The finalists with their start values: the ``finalists`` best screened laws, the other forms of
    the best one (rational and quadratic factor; ``F_z^n`` and sinkage scale), and a two-term law
    (friction and stiffness of one brush, each with its best condition) where the screen has both."""
    out: list[tuple[Law, dict]] = []

    def start(row, law=None):
        law = law or row["law"]
        beta = row.get("beta", 0.0)
        coef = law.coefficients[0]
        if law.kind == "brush":
            form = law.terms[0][2]
            return {coef: -beta if form == "rational" else beta}
        return {"amplitude": beta} | ({"exponent": 1.0} if law.scale == "Fz^n" else {})

    def condition(law):
        return law.terms[0][1] if law.kind == "brush" else f"{law.shape}:{law.brush}"

    # the best law of each of the two best conditions (a second condition that screens lower can
    # still win the refit: the screen is linearised at the base), and the runner-up law
    leads = []
    for row in passed:
        if condition(row["law"]) not in {condition(r["law"]) for r in leads}:
            leads.append(row)
        if len(leads) == 2:
            break
    for row in passed[:finalists] + leads:
        out.append((row["law"], start(row)))
    for lead in leads:
        law = lead["law"]
        if law.kind == "brush":
            (param, variable, _), = law.terms
            forms = [Law("brush", law.brush, ((param, variable, f),)) for f in FORMS if f != "linear"]
        else:
            forms = [dataclasses.replace(law, scale="Fz^n")]
            if any(d > 0 for d in ctx.depths):
                forms.append(dataclasses.replace(law, scale="sinkage"))
        out += [(f, start(lead, f)) for f in forms]
    brush_rows = [row for row in passed if row["law"].kind == "brush"]
    if brush_rows:
        lead = brush_rows[0]
        other = next((r for r in brush_rows[1:finalists + 1] if r["law"].brush == lead["law"].brush
                      and r["law"].terms[0][0] != lead["law"].terms[0][0]), None)
        if other is not None:
            terms = tuple(sorted(lead["law"].terms + other["law"].terms))
            out.append((Law("brush", lead["law"].brush, terms), start(lead) | start(other)))
    seen, unique = set(), []
    for law, values in out:
        if law not in seen:
            seen.add(law)
            unique.append((law, values))
    return unique


# -- 3. the search -----------------------------------------------------------------------------------
@dataclass
class Discovery:
    """Result of :func:`discover`: the reported laws best first, and how the search went."""

    discovered: list
    finalists: list
    screened: list
    laws_tried: int
    not_varied: list
    verdict: str
    seconds: dict
    sources: dict = field(default_factory=dict, repr=False)
    fits: dict = field(default_factory=dict, repr=False)
    judgement: object = field(default=None, repr=False)
    context: Context | None = field(default=None, repr=False)
    laws: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        j = self.judgement
        return {"discovered": self.discovered, "finalists": self.finalists, "screened": self.screened,
                "laws_tried": self.laws_tried, "not_varied": self.not_varied, "verdict": self.verdict,
                "separation": j.separation if j is not None else [], "seconds": self.seconds}


_MEASURE = {"load": "the load", "sliding_speed": "the sliding speed (slip at two or more speeds)",
            "rolling_speed": "the rolling speed", "snow_depth": "the snow depth", "snow_density": "the snow density",
            "braking_traction": "braking and traction", "left_right": "left and right slip angles",
            "slip": "the slip", "snow_type": "the snow type"}


def separating_measurement(a: Law, b: Law, ctx: Context) -> str:
    """The measurement that would tell law ``a`` from its look-alike ``b``."""
    va, vb = set(a.depends_on), set(b.depends_on)
    if va != vb:
        only = sorted(va ^ vb)
        return ("vary " + " and ".join(_MEASURE.get(v, v) for v in only) + " independently of the other "
                "conditions (the two laws depend on different ones)")
    if a.kind == b.kind == "brush" and a.brush != b.brush:
        return (f"sweep small slips at fine steps: the {a.brush} and {b.brush} contacts reach full sliding at "
                "different slips, so the law's onset tells which contact it belongs to")
    if a.kind == "force" and b.kind == "force" and a.scale != b.scale:
        return "measure over a wider load range (the scales F_z, F_z^n and the sinkage part at its ends)"
    spread = ", ".join(f"{_MEASURE.get(v, v)} up to {ctx.ranges.get(v, 0):.2g} (normalised)" for v in sorted(va)
                       if v in ctx.ranges)
    return ("measure over a wider range of " + " and ".join(_MEASURE.get(v, v) for v in sorted(va))
            + f": the forms part at its ends (these data reach {spread or 'the tested range'})")


def _extends(law: Law, lead: Law) -> bool:
    """Whether ``law`` is ``lead`` with more terms (the same brush and conditions and then some)."""
    if law.kind != "brush" or lead.kind != "brush" or law.brush != lead.brush:
        return False
    mine, theirs = {(p, v) for p, v, _ in law.terms}, {(p, v) for p, v, _ in lead.terms}
    return theirs <= mine and len(law.coefficients) > len(lead.coefficients)


def _context(data, base_builder, base_fit) -> Context:
    conditions = [Condition(*c) for c, _ in data.conditions()]
    model = base_builder(conditions[0])
    brushes = {e.name: e for e in model.effects if isinstance(e, BrushEffect)}
    ranges = _variable_ranges(data)
    return Context(brushes, base_fit.params | base_fit.fixed, ranges, tuple(c.depth_m for c in conditions),
                   conditions)


def discover(data, base_builder, base_fit, *, blocks, base_cv, floor, confirm, alpha=0.01, noise_factor=1.5,
             reduction=None, finalists: int = FINALISTS):
    """Search the law library on top of the fitted base (module docstring); returns :class:`Discovery`.

    ``confirm(candidates, alpha, t_crit) -> (rows, fits, judgement)`` runs the candidates' own loop
    and judgement (supplied by :func:`vehsim.analysis.diagnosis.diagnose`, so the rules are one).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    if not [e for e in base_builder(Condition(*data.conditions()[0][0])).effects if isinstance(e, BrushEffect)]:
        return Discovery([], [], [], 0, [], "no brush in the base model: nothing to generalise", {"total": 0.0})
    ctx = _context(data, base_builder, base_fit)
    laws = law_library(ctx)
    not_varied = sorted(_VARIABLE_WORD[k] for k, v in ctx.ranges.items() if v == 0)
    screened = screen(data, base_builder, base_fit, laws, ctx, reduction)
    t_screen = time.perf_counter() - t0
    # M: every law the search may try (the screened ones and the forms the best ones could expand into)
    expansions = [law for law, _ in expand(screened, ctx, finalists)]
    M = len(laws) + len([x for x in expansions if x not in laws])
    limit = alpha / M
    passed = [row for row in screened if row["p"] < limit]
    screened_out = [{"law": row["name"], "delta_rss": row["delta_rss"], "F": row["F"], "p": row["p"],
                     "passes_screen": row["p"] < limit} for row in screened]
    if not passed:
        return Discovery([], [], screened_out, M, not_varied,
                         f"no law of the library passes the screen (score test p < {limit:.2g}, alpha {alpha:g} over "
                         f"{M} laws): nothing discovered", {"screen": t_screen, "total": time.perf_counter() - t0,
                                                            "cpu": time.process_time() - c0})
    final_laws = expand(passed, ctx, finalists)
    cands, sources, by_name = [], {}, {}
    for law, start in final_laws:
        fit_range, _ = _coefficient_bounds(law, ctx)
        start = {k: float(np.clip(v, *(lambda a, b: (a + 0.02 * (b - a), b - 0.02 * (b - a)))(*fit_range[k])))
                 for k, v in start.items()}
        cand, source = law_candidate(law, ctx, start)
        cands.append(cand)
        sources[law.name] = source
        by_name[law.name] = law
    n_blocks = int(blocks.max()) + 1
    t_crit = float(stats.t.ppf(1.0 - 0.05 / M, max(n_blocks - 1, 1)))
    rows, fits, judgement = confirm(cands, alpha * len(cands) / M, t_crit)
    for r in rows:
        law = by_name[r["effect"]]
        r["law"] = equation(law, {k.split(".", 1)[1]: v for k, v in r["params"].items()},
                            {k.split(".", 1)[1]: v for k, v in r["stderr"].items()})
        r["depends_on"] = law.depends_on
        r["effect_class"] = law.class_name
        r["effect_file"] = None
    best = judgement.best
    discovered = []
    if best is not None and best["significance"] == "yes" and best["plausibility"] != "no":
        lead = by_name[best["effect"]]
        alike = [r for r in rows if r["effect"] in judgement.tied_with + judgement.ambiguous_with
                 and r["significance"] == "yes" and not _extends(by_name[r["effect"]], lead)]
        for r in alike:
            r["look_alike_of"] = best["effect"]
            r["separating_measurement"] = separating_measurement(lead, by_name[r["effect"]], ctx)
        discovered = [best] + alike
    if discovered:
        verdict = (f"discovered: {best['law']} (CV {best['cv_rmse_N']:.1f} N, base {base_cv:.1f} N, noise floor "
                   f"{floor:.1f} N; {M} laws tried). {judgement.verdict}")
        if not best["explains"]:
            verdict += (f"; it does not explain the residual to the noise (CV / floor {best['cv_over_floor']:.2f}, "
                        f"limit {noise_factor:g})")
    else:
        verdict = (f"no law confirmed on the held-out folds ({len(rows)} finalists of {M} laws; block t limit "
                   f"{t_crit:.2f}, F-test limit {alpha / M:.2g}): nothing discovered. {judgement.verdict}")
    return Discovery(discovered, rows, screened_out, M, not_varied, verdict,
                     {"screen": t_screen, "total": time.perf_counter() - t0, "cpu": time.process_time() - c0},
                     sources={r["effect"]: sources[r["effect"]] for r in rows}, fits=fits, judgement=judgement,
                     context=ctx, laws=by_name)


def effect_text(data_name: str, row: dict, law: Law, ctx: Context, base_cv: float, floor: float) -> str:
    """The module text for the user: the fitted values as the defaults, the equation in the docstring."""
    own = {k.split(".", 1)[1]: v for k, v in row["params"].items()}
    doc = (f"{law.class_name}: {row['law']}\n\nDiscovered by `vehsim diagnose {data_name} --discover`: "
           f"{law.describe()}.\nCV RMSE {row['cv_rmse_N']:.1f} N (base {base_cv:.1f} N, noise floor {floor:.1f} N).\n"
           f"Use it: vehsim diagnose FILE --effect THIS_FILE.py:{law.class_name}  (refits it)\n"
           f"        vehsim sine-steer --effect THIS_FILE.py:{law.class_name}\n")
    return law_source(law, ctx, own, doc)


def write_effect_file(path, text: str) -> str:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return str(path)


def write_discovered(discovery: Discovery, directory, data_name: str, base_cv: float, floor: float) -> list[str]:
    """Write each discovered law to ``directory/discovered_<law>.py`` (atomically); sets the rows' ``effect_file``."""
    written = []
    for row in discovery.discovered:
        law = discovery.laws[row["effect"]]
        text = effect_text(data_name, row, law, discovery.context, base_cv, floor)
        path = Path(directory) / f"discovered_{law.name}.py"
        row["effect_file"] = write_effect_file(path, text)
        written.append(row["effect_file"])
    return written
