"""Which tire model each wheel sees: per-wheel tires, snow per wheel and along the road.

A *surface* says what the road is like under one wheel. It is either a
:class:`~vehsim.tires.TireModel` (used as is) or a :class:`Snow` layer, which means "the simulated
tire model on this snow" (rebuilt with :func:`~vehsim.tires.make_tire`). Per-wheel surfaces are a
dict ``{"FL": ..., "FR": ..., "RL": ..., "RR": ...}`` or a sequence of four (order FL, FR, RL, RR).

A *road* maps position to surfaces:

* :class:`UniformRoad` - the same surface(s) everywhere (per-wheel allowed), e.g.
  :func:`thesis_braking_road`: the front axle compacts fresh snow, the rear runs in its ruts;
* :class:`SnowPatchRoad` - a patch between global ``X1`` and ``X2`` (e.g. a snow patch on asphalt);
* :class:`SplitMuRoad` - different surfaces left and right of a line ``Y = y_split``.

Changes along the road are blended smoothly (logistic over ``transition_m``) so the vehicle's
right-hand side stays continuous; every distinct tire is evaluated once per right-hand-side call
on the wheels that need it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..kernels import KernelLaw, law
from ..snow import SNOW_TYPES, get_snow
from ..tires import MODELS, TIRE_TYPES, TireModel, make_tire
from .params import WHEELS

__all__ = ["Snow", "UniformRoad", "BlendedRoad", "SnowPatchRoad", "SplitMuRoad", "thesis_braking_road", "resolve_road",
           "ResolvedRoad", "tire_spec", "tire_from_spec", "compacted_tire", "thesis_braking_tires"]

#: Built-in compositions that :func:`tire_spec` can identify and :func:`tire_from_spec` rebuild.
_SPEC_MODELS = ("single", "double", "multi", "asphalt", "magic_formula")


@dataclass(frozen=True)
class Snow:
    """A snow layer under a wheel, for the simulated tire model.

    Parameters
    ----------
    snow : str
        Snow type, one of D0, D1, D3, D7, D14.
    depth_m : float
        Layer depth [m].
    compacted : bool
        True for snow already compressed by a wheel ahead (the rear wheels in the front wheels'
        ruts, thesis Sec. 6.5): the tire does not compress it again, so the ``snow_braking``
        effect (Sec. 5.3) is left out.
    """

    snow: str = "D7"
    depth_m: float = 0.025
    compacted: bool = False

    def __post_init__(self):
        name = getattr(self.snow, "name", self.snow)
        if name not in SNOW_TYPES:
            raise ValueError(f"Snow.snow: unknown snow type {self.snow!r}; choose one of {', '.join(SNOW_TYPES)}")
        object.__setattr__(self, "snow", name)
        if not (np.isfinite(self.depth_m) and self.depth_m >= 0):
            raise ValueError(f"Snow.depth_m must be >= 0 m, got {self.depth_m!r}")

    def to_dict(self):
        return {"snow": self.snow, "depth_m": float(self.depth_m), "compacted": bool(self.compacted)}


# -- tire specs: enough to rebuild a built-in tire from HDF5 attributes -------------------------------
def tire_spec(tire: TireModel) -> dict | None:
    """``{"model", "tire", "snow", "depth_m"}`` that :func:`make_tire` turns back into ``tire``.

    Returns ``None`` for a tire that is not an unmodified built-in composition (a custom effect,
    fitted parameters): such a run can be saved but not re-run from its file alone.
    """
    if not isinstance(tire, TireModel):
        return None
    name = tire.name
    base = name.removesuffix("-snow_braking")
    if base not in _SPEC_MODELS:
        return None
    snows, depths = ["D7"], [0.025]
    if base == "multi":
        for effect in tire.effects:
            if hasattr(effect, "depth_m") and hasattr(effect, "snow"):
                snows, depths = [effect.snow.name], [float(effect.depth_m)]
                break
    for tire_type in TIRE_TYPES:
        for snow in snows:
            for depth in depths:
                spec = {"model": base, "tire": tire_type, "snow": snow, "depth_m": depth,
                        "compacted": name != base}
                try:
                    candidate = tire_from_spec(spec)
                except ValueError:
                    continue
                if candidate == tire:
                    return spec
    return None


def tire_from_spec(spec: Mapping) -> TireModel:
    """Inverse of :func:`tire_spec`."""
    model = spec["model"]
    if model not in MODELS:
        raise ValueError(f"unknown tire model {model!r}; choose one of {', '.join(MODELS)}")
    tire = make_tire(model, tire_set=spec.get("tire", "nordic"), snow=spec.get("snow", "D7"),
                     depth_m=float(spec.get("depth_m", 0.025)))
    return compacted_tire(tire) if spec.get("compacted") else tire


def compacted_tire(tire: TireModel) -> TireModel:
    """``tire`` on snow that a wheel ahead has already compressed (thesis Sec. 6.5): the tire does
    not compact it again, so its ``snow_braking`` effect (Sec. 5.3) is left out."""
    return tire.without_effect("snow_braking") if "snow_braking" in tire.effect_names else tire


def thesis_braking_tires(tire: TireModel) -> dict:
    """Per-wheel tires of the thesis braking road (Sec. 6.5) for any tire model: ``tire`` on the front
    axle, which compresses the fresh snow, :func:`compacted_tire` at the rear, in the ruts.
    :func:`thesis_braking_road` is the same road for a built-in tire on a named snow."""
    rear = compacted_tire(tire)
    return {"FL": tire, "FR": tire, "RL": rear, "RR": rear}


def _surface_tire(surface, base: TireModel) -> TireModel:
    if isinstance(surface, TireModel):
        return surface
    if isinstance(surface, Snow):
        spec = tire_spec(base)
        if spec is None:
            raise ValueError(
                f"a Snow surface rebuilds the simulated tire on that snow, but tire {base.name!r} is not an "
                "unmodified built-in (single/double/multi/asphalt); give a TireModel per wheel instead")
        spec = {**spec, "snow": surface.snow, "depth_m": surface.depth_m, "compacted": surface.compacted}
        return tire_from_spec(spec)
    raise TypeError(f"a surface must be a TireModel or a vehsim.vehicle.road.Snow, got {type(surface).__name__}")


#: Side of the car of each wheel in WHEELS order (FL, FR, RL, RR).
_WHEEL_SIDES = tuple("left" if w.endswith("L") else "right" for w in WHEELS)


def _wheel_tires(surfaces, base: TireModel) -> tuple:
    """Four TireModels (FL, FR, RL, RR) from one surface, a dict by wheel name or four surfaces,
    each as mounted on its side (:meth:`TireModel.for_side`: a Magic Formula tire's TYRESIDE)."""
    tires = _surface_tires(surfaces, base)
    mounted = {}        # one object per (tire, side): the right-hand side evaluates each distinct tire once
    for tire, side in zip(tires, _WHEEL_SIDES):
        if (id(tire), side) not in mounted:
            mounted[(id(tire), side)] = tire.for_side(side) if isinstance(tire, TireModel) else tire
    return tuple(mounted[(id(t), side)] for t, side in zip(tires, _WHEEL_SIDES))


def _surface_tires(surfaces, base: TireModel) -> tuple:
    if surfaces is None:
        return (base,) * 4
    if isinstance(surfaces, Mapping):
        unknown = sorted(set(surfaces) - set(WHEELS))
        missing = [w for w in WHEELS if w not in surfaces]
        if unknown or missing:
            raise ValueError(f"per-wheel tires need exactly the keys {list(WHEELS)}; "
                             f"unknown {unknown}, missing {missing}")
        return tuple(_surface_tire(surfaces[w], base) for w in WHEELS)
    if isinstance(surfaces, Sequence) and not isinstance(surfaces, str):
        if len(surfaces) != 4:
            raise ValueError(f"per-wheel tires need 4 entries (FL, FR, RL, RR), got {len(surfaces)}")
        return tuple(_surface_tire(s, base) for s in surfaces)
    tire = _surface_tire(surfaces, base)
    return (tire,) * 4


def _spec_of(surfaces):
    """JSON-able description of a surface argument (for attributes)."""
    if surfaces is None:
        return None
    if isinstance(surfaces, Snow):
        return {"snow": surfaces.to_dict()}
    if isinstance(surfaces, TireModel):
        spec = tire_spec(surfaces)
        return {"tire": spec} if spec else {"tire_repr": surfaces.name}
    if isinstance(surfaces, Mapping):
        return {w: _spec_of(surfaces[w]) for w in WHEELS}
    return [_spec_of(s) for s in surfaces]


def _surface_from_spec(spec):
    if spec is None:
        return None
    if isinstance(spec, list):
        return [_surface_from_spec(s) for s in spec]
    if "snow" in spec and isinstance(spec["snow"], dict):
        return Snow(**spec["snow"])
    if "tire" in spec:
        return tire_from_spec(spec["tire"])
    if set(spec) == set(WHEELS):
        return {w: _surface_from_spec(spec[w]) for w in WHEELS}
    raise ValueError(f"surface {spec!r} cannot be rebuilt (a custom tire model)")


@law
def _logistic(x):
    """Smooth step 0 -> 1, ``(1 + tanh(x)) / 2`` (no overflow for large |x|)."""
    return 0.5 * (1.0 + np.tanh(x))


def snow_patch_weight_law(Xw, Yw, p):
    """Share of the patch surface under a contact point at global ``(Xw, Yw)`` (logistic edges)."""
    return _logistic((Xw - p.x_start_m) / p.transition_m) * _logistic((p.x_end_m - Xw) / p.transition_m)


def split_mu_weight_law(Xw, Yw, p):
    """Share of the ``left`` surface (``Y > y_split_m``) under a contact point at ``(Xw, Yw)``."""
    return _logistic((Yw - p.y_split_m) / p.transition_m)


class BlendedRoad(KernelLaw):
    """Base of a road of two surfaces blended by one law, ``weight_kernel(Xw, Yw, p)``: the share of
    ``surfaces[1]`` at a contact point, ``p`` the road's numeric fields (:class:`vehsim.kernels.KernelLaw`).
    The numpy path and the compiled engine both run that kernel; a subclass defines only it and
    :meth:`resolve`."""

    def weights(self, Xw, Yw):
        """Share of each surface under contact points ``(Xw, Yw)``, shape ``(2,) + Xw.shape``."""
        w = self.weight_kernel(Xw, Yw, self.record())
        return np.stack((1.0 - w, w))


@dataclass(frozen=True)
class ResolvedRoad:
    """A road turned into tires: ``surfaces[k]`` is a 4-tuple of TireModels; ``weights(Xw, Yw)``
    gives the share of each surface under each wheel, shape ``(len(surfaces),) + Xw.shape``
    (``None``: one surface everywhere)."""

    surfaces: tuple
    road: object = None

    def weights(self, Xw, Yw):
        if self.road is None:
            return None
        return self.road.weights(Xw, Yw)


@dataclass(frozen=True)
class UniformRoad:
    """The same surface(s) everywhere; ``surfaces`` as in the module docstring (None: the simulated tire)."""

    surfaces: object = None

    def resolve(self, base):
        return ResolvedRoad((_wheel_tires(self.surfaces, base),))

    def to_attrs(self):
        return {"type": "uniform", "surfaces": _spec_of(self.surfaces)}


@dataclass(frozen=True)
class SnowPatchRoad(BlendedRoad):
    """A patch of another surface between global ``X`` positions ``x_start_m`` and ``x_end_m``.

    Parameters
    ----------
    patch : surface
        Surface on the patch, e.g. ``Snow("D0", 0.04)``.
    outside : surface or None
        Surface elsewhere (None: the simulated tire).
    x_start_m, x_end_m : float
        Patch limits along the global X axis [m].
    transition_m : float
        Length over which the surfaces blend at each edge [m] (logistic, ~ the contact length).
    """

    patch: object
    outside: object = None
    x_start_m: float = 10.0
    x_end_m: float = 30.0
    transition_m: float = 0.2

    def __post_init__(self):
        if not self.x_end_m > self.x_start_m:
            raise ValueError(f"SnowPatchRoad.x_end_m ({self.x_end_m}) must exceed x_start_m ({self.x_start_m})")
        if not self.transition_m > 0:
            raise ValueError(f"SnowPatchRoad.transition_m must be > 0, got {self.transition_m!r}")

    def resolve(self, base):
        return ResolvedRoad((_wheel_tires(self.outside, base), _wheel_tires(self.patch, base)), self)

    #: The blend: the share of ``surfaces[1]`` (the patch).
    weight_kernel = staticmethod(snow_patch_weight_law)

    def to_attrs(self):
        return {"type": "snow_patch", "patch": _spec_of(self.patch), "outside": _spec_of(self.outside),
                "x_start_m": self.x_start_m, "x_end_m": self.x_end_m, "transition_m": self.transition_m}


@dataclass(frozen=True)
class SplitMuRoad(BlendedRoad):
    """Split friction: ``left`` for global ``Y > y_split_m``, ``right`` below (ISO 14512 style)."""

    left: object
    right: object = None
    y_split_m: float = 0.0
    transition_m: float = 0.05

    def __post_init__(self):
        if not self.transition_m > 0:
            raise ValueError(f"SplitMuRoad.transition_m must be > 0, got {self.transition_m!r}")

    def resolve(self, base):
        return ResolvedRoad((_wheel_tires(self.right, base), _wheel_tires(self.left, base)), self)

    #: The blend: the share of ``surfaces[1]`` (``left``).
    weight_kernel = staticmethod(split_mu_weight_law)

    def to_attrs(self):
        return {"type": "split_mu", "left": _spec_of(self.left), "right": _spec_of(self.right),
                "y_split_m": self.y_split_m, "transition_m": self.transition_m}


def thesis_braking_road(snow: str = "D7", depth_m: float = 0.025) -> UniformRoad:
    """Thesis Sec. 6.5: the front axle compresses ``depth_m`` of fresh snow, the rear runs in the ruts."""
    fresh, ruts = Snow(snow, depth_m), Snow(snow, depth_m, compacted=True)
    return UniformRoad({"FL": fresh, "FR": fresh, "RL": ruts, "RR": ruts})


def resolve_road(road, tire) -> ResolvedRoad:
    """Turn ``simulate``'s ``tire`` and ``road`` arguments into a :class:`ResolvedRoad`."""
    if isinstance(tire, str):
        tire = make_tire(tire)
    if isinstance(tire, (Mapping, list, tuple)):
        base_candidates = list(tire.values()) if isinstance(tire, Mapping) else list(tire)
        base = next((t for t in base_candidates if isinstance(t, TireModel)), None)
        wheel_tires = tire
    else:
        base, wheel_tires = tire, None
    if not isinstance(base, TireModel):
        raise TypeError(f"tire must be a TireModel, a model name or 4 TireModels, got {type(tire).__name__}")
    if road is None:
        return UniformRoad(wheel_tires).resolve(base)
    if wheel_tires is not None:
        raise ValueError("give per-wheel tires either as `tire` or through the road, not both")
    if not callable(getattr(road, "resolve", None)):
        raise TypeError(f"road must be a UniformRoad, SnowPatchRoad or SplitMuRoad, got {type(road).__name__}")
    return road.resolve(base)


def road_from_attrs(attrs: Mapping):
    """Inverse of ``road.to_attrs()``."""
    kind = attrs["type"]
    if kind == "uniform":
        return UniformRoad(_surface_from_spec(attrs["surfaces"]))
    if kind == "snow_patch":
        return SnowPatchRoad(_surface_from_spec(attrs["patch"]), _surface_from_spec(attrs["outside"]),
                             attrs["x_start_m"], attrs["x_end_m"], attrs["transition_m"])
    if kind == "split_mu":
        return SplitMuRoad(_surface_from_spec(attrs["left"]), _surface_from_spec(attrs["right"]),
                           attrs["y_split_m"], attrs["transition_m"])
    raise ValueError(f"unknown road type {kind!r}")


def snow_name(snow) -> str:
    return get_snow(snow).name
