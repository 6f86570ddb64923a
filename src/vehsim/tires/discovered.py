"""Effects written by ``vehsim diagnose --discover``: the source text of one law as an effect plug-in.

A discovered law (:mod:`vehsim.analysis.discovery`) is one of two kinds, each a
:class:`~vehsim.tires.base.KernelEffect` whose kernel compiles for the vehicle engine:

* a **generalised brush**: the brush of thesis Eq. (4.24)-(4.29) (:func:`~vehsim.tires.brush.brush_law`)
  with its friction ``mu`` and/or its slip stiffness ``C`` multiplied by a factor of one condition
  ``x`` (normalised load, sliding speed, rolling speed, snow depth, snow density, braking vs
  traction, left vs right), ``mu = mu_0 f(x)``; it ``replaces`` the brush it generalises;
* an **added force** opposing the sliding velocity (Eq. 4.6 direction), ``|F| = A g(slip) S(F_z)``
  with a shape ``g`` (constant, linear, a smooth step or a saturation at a brush's limit slip) and a
  scale ``S`` (``F_z``, ``F_z0 (F_z / F_z0)^n``, or ``F_z0 h(F_z) / h(F_z0)`` with the sinkage ``h``
  of the thesis's penetration model, Sec. 5.3).

:func:`brush_law_source` and :func:`force_law_source` write the module text; the discovery fits
the class built from that same text (:func:`load_source`), so the file a user receives is the law
that was fitted, not a second copy. The helpers below are the laws the written kernels call.
"""

from __future__ import annotations

import hashlib
import sys
import types

import numpy as np

from ..kernels import law
from .kinematics import rolling_speed_law

__all__ = ["sliding_speed_law", "smooth_step_law", "VARIABLES", "FORMS", "SHAPES", "SCALES", "brush_law_source",
           "force_law_source", "load_source", "camel"]

#: Width of the smooth step at a limit slip, in units of the limit slip's sliding fraction.
STEP_WIDTH = 0.15


@law
def sliding_speed_law(slip_ratio, slip_angle, vx):
    """Sliding speed of the contact ``|v_s| = |(v_x - v_c, v_y)|`` [m/s], Eq. (4.5), with ``v_c`` of Eq. (4.3)
    and ``v_y = v_x tan(alpha)`` (Eq. 4.4)."""
    vc = rolling_speed_law(slip_ratio, vx)
    return np.hypot(vx - vc, vx * np.tan(slip_angle))


@law
def smooth_step_law(psi):
    """``0.5 (1 + tanh((psi - 1) / STEP_WIDTH))``: 0 below, 1 beyond ``psi = 1`` (a brush's limit slip)."""
    return 0.5 * (1.0 + np.tanh((psi - 1.0) / 0.15))


#: condition -> (symbol, expression of the kernel, definition for the equation, extra fields)
VARIABLES = {
    "load": ("dfz", "(kin.Fz - p.nominal_load_N) / p.nominal_load_N", "dfz = (Fz - 4000 N) / 4000 N",
             {"nominal_load_N": 4000.0}),
    "sliding_speed": ("v_s", "sliding_speed_law(kin.slip_ratio, kin.slip_angle, kin.vx) / p.speed_unit_mps",
                      "v_s = sliding speed / (1 m/s)", {"speed_unit_mps": 1.0}),
    "rolling_speed": ("dv", "(rolling_speed_law(kin.slip_ratio, kin.vx) - p.reference_speed_mps) / p.reference_speed_mps",
                      "dv = (v_c - 8.33 m/s) / 8.33 m/s, v_c the rolling speed", {"reference_speed_mps": 8.33}),
    "snow_depth": ("dd", "(p.depth_m - p.reference_depth_m) / p.reference_depth_m",
                   "dd = (snow depth - 25 mm) / 25 mm", {"reference_depth_m": 0.025}),
    "snow_density": ("drho", "(p.density_kg_m3 - p.reference_density_kg_m3) / p.reference_density_kg_m3",
                     "drho = (snow density - 400 kg/m^3) / 400 kg/m^3", {"reference_density_kg_m3": 400.0}),
    "braking_traction": ("c", "kin.cos_beta", "c = cos(beta), +1 braking, -1 traction (Eq. 4.6)", {}),
    "left_right": ("t", "kin.sin_beta", "t = sin(beta), the lateral sliding direction (Eq. 4.6)", {}),
}

#: form -> (factor expression of X with coefficients K1, K2 (the term's own names); coefficients; equation text)
FORMS = {
    "linear": ("1.0 + p.K1 * X", ("k1",), "(1 {k1} {x})"),
    "rational": ("1.0 / maximum(1.0 + p.K1 * X, 0.05)", ("k1",), "/ (1 {k1} {x})"),
    "quadratic": ("1.0 + p.K1 * X + p.K2 * X * X", ("k1", "k2"), "(1 {k1} {x} {k2} {x}^2)"),
}

#: shape -> (expression of psi, the sliding fraction at the brush's limit slip; equation text)
SHAPES = {
    "constant": ("np.tanh(sigma / 0.01)", "1 (beyond 1 % slip)"),
    "linear": ("sigma", "sigma"),
    "step": ("smooth_step_law(psi)", "step(psi at the {brush} limit slip)"),
    "saturating": ("np.tanh(psi)", "tanh(psi), psi = slip / {brush} limit slip"),
}

#: scale -> (expression [N], equation text, extra coefficient)
SCALES = {
    "Fz": ("kin.Fz", "Fz", None),
    "Fz^n": ("p.nominal_load_N * (kin.Fz / p.nominal_load_N) ** p.exponent", "4000 N (Fz / 4000 N)^{n}", "exponent"),
    "sinkage": ("p.nominal_load_N * uniform_lookup(p.h0_m, p.load_step_N, kin.Fz) / maximum(p.h0_nominal_m, 1e-9)",
                "4000 N h(Fz) / h(4000 N), h the sinkage (Sec. 5.3)", None),
}


def camel(name: str) -> str:
    """``rubber_snow_mu_load`` -> ``RubberSnowMuLoad``."""
    return "".join(part[:1].upper() + part[1:] for part in name.replace("^", "").split("_") if part)


def _number(v) -> str:
    return repr(float(v))


def _bounds_text(table: dict) -> str:
    return "{" + ", ".join(f"{k!r}: ({_number(a)}, {_number(b)})" for k, (a, b) in table.items()) + "}"


def _header(doc: str) -> str:
    return (f'"""{doc}"""\n\nfrom __future__ import annotations\n\nfrom dataclasses import dataclass\n'
            "from typing import ClassVar\n\nimport numpy as np\n\n"
            "from vehsim.kernels import maximum, minimum  # noqa: F401 (kernel shims: numpy here, scalars compiled)\n"
            "from vehsim.tires.base import KernelEffect\n")

def _class_head(class_name: str, doc: str) -> str:
    """The class line and docstring of a written effect (both writers)."""
    return (f"\n\n@dataclass(frozen=True)\nclass {class_name}(KernelEffect):\n"
            f'    """{doc.splitlines()[0]}\n\n    Edit the kernel to change the law; keep it to numpy ufuncs, arithmetic and the\n'
            '    vehsim.kernels shims so that it also compiles (docs/tires.md, "Write your own effect")."""\n\n')


def _field_lines(fields: dict) -> str:
    return "".join(f"    {k}: float = {_number(v)}\n" for k, v in fields.items())


def _bounds_lines(fit_bounds: dict, plausible: dict) -> str:
    return (f"\n    fit_bounds: ClassVar[dict] = {_bounds_text(fit_bounds)}\n"
            f"    plausible_bounds: ClassVar[dict] = {_bounds_text(plausible)}\n")



def brush_law_source(class_name: str, name: str, brush: str, terms, values: dict, fit_bounds: dict,
                     plausible: dict, doc: str, contact_length_ratio: float = 1.0) -> str:
    """Module text of a generalised brush: ``brush``'s friction/stiffness times one factor per term.

    ``terms``: ``[(parameter "mu" or "C", variable, form)]`` (at most one per parameter); ``values``: the
    field values (``mu_kinetic``, ``stiffness_x_per_load``, ``stiffness_y_per_load``, the coefficients
    ``mu_k1``/``C_k1``/..., and condition fields). The kernel is thesis Eq. (4.24)-(4.29).
    """
    extra, needs_snow, lines = {}, False, []
    for j, (param, variable, form) in enumerate(terms):
        symbol, expression, _, fields = VARIABLES[variable]
        extra.update(fields)
        if variable == "snow_depth":
            extra.setdefault("depth_m", 0.025)
        if variable == "snow_density":
            needs_snow = True
        factor, coefficients, _ = FORMS[form]
        factor = factor.replace("p.K", f"p.{param}_k").replace("X", f"x{j}")
        lines.append(f"        x{j} = {expression}")
        lines.append(f"        {param}_factor = maximum({factor}, 0.05)")
    params = [t[0] for t in terms]
    mu = "p.mu_kinetic * mu_factor" if "mu" in params else "p.mu_kinetic"
    cx = "p.stiffness_x_per_load * shrink" + (" * C_factor" if "C" in params else "")
    cy = "p.stiffness_y_per_load * shrink" + (" * C_factor" if "C" in params else "")
    fields = {"mu_kinetic": values["mu_kinetic"], "stiffness_x_per_load": values["stiffness_x_per_load"],
              "stiffness_y_per_load": values["stiffness_y_per_load"], "contact_length_ratio": contact_length_ratio}
    for param, _, form in terms:
        for c in FORMS[form][1]:
            fields[f"{param}_{c}"] = values.get(f"{param}_{c}", 0.0)
    fields.update({k: values.get(k, v) for k, v in extra.items()})
    text = _header(doc) + "from vehsim.tires.brush import brush_law\n"
    text += "from vehsim.tires.discovered import sliding_speed_law  # noqa: F401\n"
    text += "from vehsim.tires.kinematics import rolling_speed_law  # noqa: F401\n"
    if needs_snow:
        text += "from vehsim.snow import get_snow\n"
    text += _class_head(class_name, doc)
    text += f"    name: str = {name!r}\n    replaces: str = {brush!r}\n"
    text += _field_lines(fields)
    if needs_snow:
        text += "    snow: str = 'D7'\n"
    text += _bounds_lines(fit_bounds, plausible)
    if needs_snow:
        text += "\n    def derived(self):\n        return {'density_kg_m3': float(get_snow(self.snow).density_kg_m3)}\n"
    text += "\n    def kernel(kin, p):\n        shrink = p.contact_length_ratio * p.contact_length_ratio\n"
    text += "\n".join(lines) + "\n"
    text += f"        mu = {mu}\n"
    text += (f"        return brush_law(kin.sigma_x, kin.sigma_y, kin.Fz, kin.cos_beta, kin.sin_beta, mu, mu,\n"
             f"                         {cx}, {cy})\n")
    return text


def force_law_source(class_name: str, name: str, shape: str, scale: str, values: dict, fit_bounds: dict,
                     plausible: dict, doc: str) -> str:
    """Module text of an added force opposing the sliding velocity, ``|F| = amplitude g(slip) S(Fz)``.

    ``values``: ``amplitude``, the held limit slips of the brush the shape refers to
    (``limit_slip_x``, ``limit_slip_y``), ``exponent`` for ``Fz^n``, ``snow``/``depth_m`` for the sinkage.
    """
    fields = {"amplitude": values.get("amplitude", 0.0), "limit_slip_x": values.get("limit_slip_x", 0.1),
              "limit_slip_y": values.get("limit_slip_y", 0.1), "nominal_load_N": 4000.0}
    if scale == "Fz^n":
        fields["exponent"] = values.get("exponent", 1.0)
    sinkage = scale == "sinkage"
    if sinkage:
        fields["depth_m"] = values.get("depth_m", 0.025)
    text = _header(doc).replace("from dataclasses import dataclass", "from dataclasses import dataclass, replace")
    text += "from vehsim.tires.discovered import smooth_step_law  # noqa: F401\n"
    if sinkage:
        text += ("from vehsim.snow import get_snow\nfrom vehsim.tires.params import DEFAULT_GEOMETRY\n"
                 "from vehsim.tires.penetration import penetration_table, uniform_lookup\n")
    text += _class_head(class_name, doc)
    text += f"    name: str = {name!r}\n"
    text += _field_lines(fields)
    text += f"    brush: str = {values.get('brush', 'rubber_snow')!r}  # the limit slips follow this brush of the tire\n"
    if sinkage:
        text += "    snow: str = 'D7'\n"
    text += _bounds_lines(fit_bounds, plausible)
    if sinkage:
        text += ("\n    def derived(self):\n"
                 "        table = penetration_table(get_snow(self.snow), DEFAULT_GEOMETRY, self.depth_m)\n"
                 "        return {'h0_m': table.h0_m, 'load_step_N': table.load_step_N,\n"
                 "                'h0_nominal_m': float(table.penetration_depth(self.nominal_load_N))}\n")
    text += ("\n    def with_tire_effects(self, effects):\n"
             "        \"\"\"The limit slips of the tire's brush named ``self.brush`` (as fitted), else unchanged.\"\"\"\n"
             "        source = effects.get(self.brush)\n"
             "        if source is None or not callable(getattr(source, 'limit_slips', None)):\n"
             "            return self\n"
             "        lx, ly = (float(v) for v in source.limit_slips())\n"
             "        if (lx, ly) == (self.limit_slip_x, self.limit_slip_y):\n"
             "            return self\n"
             "        return replace(self, limit_slip_x=lx, limit_slip_y=ly)\n")
    text += ("\n    def kernel(kin, p):\n        sigma = np.hypot(kin.sigma_x, kin.sigma_y)\n"
             "        psi = np.hypot(kin.sigma_x / p.limit_slip_x, kin.sigma_y / p.limit_slip_y)\n"
             f"        g = {SHAPES[shape][0]}\n"
             f"        force = p.amplitude * g * {SCALES[scale][0]}\n"
             "        return -kin.cos_beta * force, -kin.sin_beta * force\n")
    return text


def load_source(source: str, class_name: str):
    """The class ``class_name`` defined by module text ``source`` (a module registered under a name
    derived from the text, as the dataclass machinery needs)."""
    # a vehsim module name: the text is vehsim's, so its forces skip the plug-in checks (vehsim.tires.plugin);
    # the file written for the user is a plug-in like any other once loaded from disk
    module_name = f"vehsim.tires.discovered_law_{hashlib.sha1(source.encode()).hexdigest()[:16]}"
    module = sys.modules.get(module_name)
    if module is None:
        module = types.ModuleType(module_name)
        module.__file__ = f"<{module_name}>"
        sys.modules[module_name] = module
        try:
            exec(compile(source, module.__file__, "exec"), module.__dict__)  # noqa: S102 - text written by vehsim
        except Exception:
            sys.modules.pop(module_name, None)
            raise
    return getattr(module, class_name)
