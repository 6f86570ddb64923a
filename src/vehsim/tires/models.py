"""Built-in tire compositions: single, double, multi (thesis Ch. 6) and the asphalt reference.

``make_tire(name, ...)`` builds one; ``MODELS`` maps each name to its builder, and a user's own
builder or :class:`~vehsim.tires.base.TireModel` works wherever a built-in does.
"""

from __future__ import annotations

import warnings
from typing import Callable

from ..snow import SnowMaterial, get_snow
from .base import TireModel
from .brush import BrushEffect
from .effects import Bulldozing, Digging, SnowBraking
from .magic_formula import MagicFormula
from .params import ASPHALT, DEFAULT_GEOMETRY, RUBBER_SNOW, SNOW_SNOW, TIRE_TYPES, TireGeometry, snow_contact_length_ratio

__all__ = ["MODELS", "SNOW_MODELS", "make_tire", "rubber_snow", "snow_snow", "multi_effects"]

#: Speed at which the appendix computes the void fill (30 km/h BV12 test) [m/s].
VOID_FILL_SPEED_MPS = 8.33


def _tire_params(table, tire_set):
    if tire_set not in table:
        raise ValueError(f"unknown tire parameter set {tire_set!r}; choose one of {', '.join(TIRE_TYPES)}")
    return table[tire_set]


def _renamed_tire_set(tire_set, options: dict, caller: str, old_name: str = "tire", stacklevel: int = 3) -> str:
    """``tire_set`` (default ``"nordic"``), taking the deprecated keyword ``old_name`` out of ``options``.

    ``tire`` now always means a tire model (:class:`~vehsim.tires.base.TireModel`); the
    Table 5.1/5.2 parameter set is ``tire_set``. The old keyword still works, with a
    ``DeprecationWarning``.
    """
    if old_name not in options:
        return "nordic" if tire_set is None else tire_set
    old = options.pop(old_name)
    if tire_set is not None:
        raise TypeError(f"{caller}() got both tire_set={tire_set!r} and the deprecated {old_name}={old!r}; "
                        f"pass only tire_set")
    warnings.warn(f"{caller}({old_name}=...) is deprecated: the Table 5.1/5.2 parameter set is now "
                  f"tire_set=..., e.g. {caller}(..., tire_set={old!r})", DeprecationWarning, stacklevel=stacklevel)
    return old


def _no_other_keywords(options: dict, caller: str) -> None:
    if options:
        raise TypeError(f"{caller}() got unexpected keyword argument(s) {', '.join(sorted(options))}")


def rubber_snow(tire_set: str = "nordic") -> BrushEffect:
    """Rubber-snow brush, Eq. (5.1)-(5.2), Table 5.1.

    It saturates before the snow-snow brush (limit slip 3 mu / C of 0.10 against 0.48 for the
    nordic tables, Sec. 5.2, Fig. 5.4): ``saturates_before="snow_snow"`` lets a fit of both tell
    the two contacts apart.
    """
    return BrushEffect("rubber_snow", _tire_params(RUBBER_SNOW, tire_set), saturates_before="snow_snow")


def snow_snow(tire_set: str = "nordic", geometry: TireGeometry = DEFAULT_GEOMETRY,
              speed_mps: float = VOID_FILL_SPEED_MPS) -> BrushEffect:
    """Snow-snow brush on the shortened contact behind the void-fill point, Eq. (5.3)-(5.7), Table 5.2."""
    return BrushEffect("snow_snow", _tire_params(SNOW_SNOW, tire_set),
                       contact_length_ratio=snow_contact_length_ratio(geometry, speed_mps))


def multi_effects(tire_set: str, snow: SnowMaterial, depth_m: float, geometry: TireGeometry):
    """Snow braking, bulldozing and digging for one tire parameter set on one snow layer (Sec. 5.3-5.5)."""
    rubber = _tire_params(RUBBER_SNOW, tire_set)
    return (
        SnowBraking(snow=snow, depth_m=depth_m, geometry=geometry),
        Bulldozing(snow=snow, depth_m=depth_m, geometry=geometry),
        Digging(snow=snow, geometry=geometry, limit_slip_x=rubber.limit_slip_x, limit_slip_y=rubber.limit_slip_y,
                stiffness_x_per_load=rubber.stiffness_x_per_load, mu=rubber.mu_kinetic),
    )


def _single(tire_set="nordic", **_):
    return TireModel((rubber_snow(tire_set),), "single")


def _double(tire_set="nordic", geometry=DEFAULT_GEOMETRY, **_):
    return TireModel((rubber_snow(tire_set), snow_snow(tire_set, geometry)), "double")


def _multi(tire_set="nordic", snow="D7", depth_m=0.025, geometry=DEFAULT_GEOMETRY, **_):
    snow = get_snow(snow)
    return TireModel((rubber_snow(tire_set), snow_snow(tire_set, geometry))
                     + multi_effects(tire_set, snow, depth_m, geometry), "multi")


def _asphalt(**_):
    return TireModel((BrushEffect("asphalt", ASPHALT),), "asphalt")


def _magic_formula(tir_file=None, **_):
    return TireModel((MagicFormula.from_tir(tir_file),), "magic_formula")


#: name -> builder(tire_set=..., snow=..., depth_m=..., geometry=...) -> TireModel
MODELS: dict[str, Callable[..., TireModel]] = {
    "single": _single,
    "double": _double,
    "multi": _multi,
    "asphalt": _asphalt,
    "magic_formula": _magic_formula,
}

#: The thesis's snow models, in order of fidelity.
SNOW_MODELS = ("single", "double", "multi")


def make_tire(model: str = "multi", *, tire_set: str | None = None, snow: str | SnowMaterial = "D7",
              depth_m: float = 0.025, geometry: TireGeometry = DEFAULT_GEOMETRY, **options) -> TireModel:
    """Build a built-in tire model.

    Parameters
    ----------
    model : {"single", "double", "multi", "asphalt", "magic_formula"}
        ``single``: rubber-snow brush (Eq. 5.1-5.2); ``double``: + snow-snow brush (Eq. 5.3-5.7);
        ``multi``: + snow braking, bulldozing and digging (Sec. 5.3-5.5, Eq. 6.1-6.3);
        ``asphalt``: high-mu brush; ``magic_formula``: Pacejka MF from a ``.tir`` file
        (``tir_file=...``, default the shipped illustrative file).
    tire_set : {"nordic", "european"}, default "nordic"
        Parameter set of Tables 5.1/5.2 (the old keyword ``tire=`` still works, with a
        ``DeprecationWarning``: ``tire`` now always means a tire model).
    snow : str or SnowMaterial
        Snow type, D0 ... D14 (used by ``multi``).
    depth_m : float
        Snow layer depth [m] (used by ``multi``).
    geometry : TireGeometry
        Tire and tread geometry.
    **options
        Options of one builder, e.g. ``tir_file=`` for ``magic_formula``.

    Returns
    -------
    TireModel
        The sum of the model's effects, named ``model``.

    Examples
    --------
    >>> tire = make_tire("multi", tire_set="nordic", snow="D7", depth_m=0.025)
    >>> tire.effect_names
    ('rubber_snow', 'snow_snow', 'snow_braking', 'bulldozing', 'digging')
    """
    if model not in MODELS:
        raise ValueError(f"unknown tire model {model!r}; choose one of {', '.join(MODELS)}")
    tire_set = _renamed_tire_set(tire_set, options, "make_tire")
    return MODELS[model](tire_set=tire_set, snow=snow, depth_m=depth_m, geometry=geometry, **options)
