"""Sign conventions of measurement files, their conversion to vehsim's, and a consistency check.

vehsim's own convention (``"vehsim"``, the documented file format of ``docs/diagnosis.md``) has
ISO 8855 wheel axes (x forward, y left, z up), the load stored as a positive ``Fz_N``, the lateral
force opposing the slip angle (``Fy = -C_alpha * alpha``) and the practical slip of thesis
Eq. (4.3). Files from other rigs and tools use other conventions (table and reasoning in
``docs/conventions.md``):

============  ===============================  =============  ===============  ==========
name          axes                             Fz under load  Fy for alpha>0   slip
============  ===============================  =============  ===============  ==========
vehsim        ISO 8855 wheel axes              > 0            < 0              Eq. (4.3)
sae           SAE J670: y right, z down        < 0            < 0              kappa
iso           ISO 8855: y left, z up           > 0            < 0              kappa
adapted-iso   ISO axes, alpha sign reversed    > 0            > 0              kappa
============  ===============================  =============  ===============  ==========

``kappa = (R_e w - V) / V`` is the SAE/ISO longitudinal slip ratio (traction > 0), converted to
Eq. (4.3) by :func:`kappa_to_practical_slip`. :func:`tire_to_vehsim` converts raw tire-rig columns
at the boundary, :func:`check_tire_convention` then checks that the converted data behave like
vehsim's (loads > 0, ``dFy/dalpha < 0`` and ``dFx/ds > 0`` near zero slip) and otherwise raises a
one-line :class:`MeasurementError` naming the convention the file looks like and the flag to pass.
:func:`vehicle_to_vehsim` and :func:`check_vehicle_convention` do the same for manoeuvre time
series (``ay ~ v * r``, steer and yaw rate of one sign, and the units this relation reveals).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .helpers import MeasurementError, level_ids, parse_numeric, suggest

__all__ = ["Convention", "CONVENTIONS", "CONVENTION_NAMES", "get_convention", "kappa_to_practical_slip",
           "tire_to_vehsim", "check_tire_convention", "vehicle_to_vehsim", "check_vehicle_convention",
           "lateral_slope", "longitudinal_slope"]


@dataclass(frozen=True)
class Convention:
    """One sign convention: the factors that turn a file's columns into vehsim's.

    Parameters
    ----------
    name : str
        CLI name, e.g. ``"sae"``.
    title : str
        Human-readable description used in messages.
    fz_sign, fy_sign, alpha_sign, fx_sign : float
        vehsim value = sign * file value for ``Fz_N``, ``Fy_N``, ``slip_angle_deg``, ``Fx_N``.
    kappa_slip : bool
        The slip column is the SAE/ISO slip ratio kappa (converted to Eq. (4.3)), not Eq. (4.3).
    vehicle_sign : float
        vehsim value = sign * file value for the vehicle signals ``ay_mps2``, ``yaw_rate_radps``,
        ``steer_deg`` and ``sideslip_deg`` (vehsim's vehicle axes are ISO 8855).
    """

    name: str
    title: str
    fz_sign: float
    fy_sign: float
    alpha_sign: float
    fx_sign: float
    kappa_slip: bool
    vehicle_sign: float


#: The supported conventions by CLI name (``--convention``), vehsim's own first.
CONVENTIONS: dict[str, Convention] = {
    "vehsim": Convention("vehsim", "vehsim's documented format (ISO 8855 wheel axes, Fz > 0, Eq. (4.3) slip)",
                         1.0, 1.0, 1.0, 1.0, False, 1.0),
    "sae": Convention("sae", "SAE J670 (x forward, y right, z down)", -1.0, -1.0, -1.0, 1.0, True, -1.0),
    "iso": Convention("iso", "ISO 8855 (x forward, y left, z up)", 1.0, 1.0, 1.0, 1.0, True, 1.0),
    "adapted-iso": Convention("adapted-iso", "Pacejka's adapted ISO (ISO axes, alpha reversed: Fy = +C_alpha alpha)",
                              1.0, 1.0, -1.0, 1.0, True, 1.0),
}
#: Names accepted by ``convention=`` and ``--convention``.
CONVENTION_NAMES = tuple(CONVENTIONS)

#: Slip-angle window for the sign of dFy/dalpha [deg] and slip window for dFx/ds [-].
SLOPE_WINDOW_DEG = 3.0
SLOPE_WINDOW_SLIP = 0.05
#: A slope counts only when it exceeds this many of its standard errors.
SLOPE_T_MIN = 3.0


def get_convention(name) -> Convention:
    """The :class:`Convention` called ``name`` (or ``name`` itself if it is one)."""
    if isinstance(name, Convention):
        return name
    try:
        return CONVENTIONS[str(name)]
    except KeyError:
        raise MeasurementError(f"unknown convention {name!r}{suggest(str(name), CONVENTION_NAMES)}; "
                               f"choose one of {', '.join(CONVENTION_NAMES)} (docs/conventions.md)") from None


def _flag(name: str) -> str:
    return f"pass --convention {name} (Python: convention={name!r})"


def kappa_to_practical_slip(kappa):
    """SAE/ISO slip ratio ``kappa = (R_e w - V)/V`` -> practical slip ``s`` of thesis Eq. (4.3).

    With ``R_e w = V (1 + kappa)``: braking (``kappa <= 0``) ``s = (R_e w - V)/V = kappa``;
    traction ``s = (R_e w - V)/(R_e w) = kappa / (1 + kappa)``.

    Parameters
    ----------
    kappa : array_like
        Slip ratio [-]; NaN stays NaN.

    Returns
    -------
    ndarray
        Practical slip [-], in [-1, 1) for kappa >= -1.
    """
    kappa = np.asarray(kappa, dtype=float)
    traction = kappa > 0
    out = kappa.copy()
    np.divide(kappa, 1.0 + kappa, out=out, where=traction)
    return out


def tire_to_vehsim(raw: Mapping, convention="vehsim") -> tuple[dict, tuple[str, ...]]:
    """Convert raw tire-rig columns from ``convention`` to vehsim's; returns (columns, conversions).

    Only ``Fz_N``, ``Fy_N``, ``Fx_N``, ``slip_angle_deg`` and ``slip_ratio`` change (to float
    arrays; entries that are not numbers become NaN and are reported by the validation); every
    change is described in the returned conversions. ``"vehsim"`` returns ``raw`` unchanged.
    """
    conv = get_convention(convention)
    out = dict(raw)
    done: list[str] = []
    if conv.name == "vehsim":
        return out, ()

    def flip(column, sign, why):
        if sign < 0 and column in out:
            out[column] = -parse_numeric(out[column])[0]
            done.append(f"{column} = -{column} ({why})")

    flip("Fz_N", conv.fz_sign, "z down: a load is negative")
    flip("Fy_N", conv.fy_sign, "y axis reversed: y right")
    flip("slip_angle_deg", conv.alpha_sign,
         "y axis reversed, so dFy/dalpha keeps its sign" if conv.fy_sign < 0
         else "alpha of the opposite sign: Fy = +C_alpha alpha")
    flip("Fx_N", conv.fx_sign, conv.title)
    if conv.kappa_slip and "slip_ratio" in out:
        out["slip_ratio"] = kappa_to_practical_slip(parse_numeric(out["slip_ratio"])[0])
        done.append("slip_ratio: SAE/ISO slip ratio kappa -> Eq. (4.3) practical slip "
                    "(braking: s = kappa, traction: s = kappa/(1+kappa))")
    return out, tuple(f"{conv.name} -> vehsim: {d}" for d in done)


def _pooled_slope(x, y, groups) -> tuple[float, float]:
    """Least-squares slope of y on x within groups (group means removed) and its t-value."""
    x, y, groups = np.asarray(x, float), np.asarray(y, float), np.asarray(groups)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y, groups = x[ok], y[ok], groups[ok]
    if x.size < 5:
        return 0.0, 0.0
    _, g = np.unique(groups, return_inverse=True)
    counts = np.bincount(g)
    dx = x - (np.bincount(g, x) / counts)[g]
    dy = y - (np.bincount(g, y) / counts)[g]
    sxx = float(np.sum(dx**2))
    if not sxx > 0:
        return 0.0, 0.0
    slope = float(np.sum(dx * dy)) / sxx
    dof = x.size - counts.size - 1
    rss = float(np.sum((dy - slope * dx) ** 2))
    if dof <= 0:
        return slope, 0.0
    se = np.sqrt(rss / dof / sxx)
    t = slope / se if se > 0 else (np.inf if slope != 0 else 0.0)
    return slope, float(t)


def _windowed(x, window):
    """Rows within the window about zero, or all rows if the window holds too few samples."""
    near = np.abs(x) <= window
    return near if near.sum() >= 5 else np.ones_like(near)


def lateral_slope(alpha_rad, Fy, sweeps) -> tuple[float, float]:
    """dFy/dalpha near zero slip angle [N/rad] and its t-value: a least-squares slope pooled
    within sweeps over ``|alpha| <= 3 deg`` (the whole sweeps if that window is nearly empty)."""
    alpha_rad = np.asarray(alpha_rad, float)
    w = _windowed(alpha_rad, np.deg2rad(SLOPE_WINDOW_DEG))
    return _pooled_slope(alpha_rad[w], np.asarray(Fy, float)[w], np.asarray(sweeps)[w])


def longitudinal_slope(slip, Fx, sweeps) -> tuple[float, float]:
    """dFx/ds near zero slip [N] and its t-value, pooled within sweeps over ``|s| <= 0.05``."""
    slip = np.asarray(slip, float)
    w = _windowed(slip, SLOPE_WINDOW_SLIP)
    return _pooled_slope(slip[w], np.asarray(Fx, float)[w], np.asarray(sweeps)[w])


def _load_groups(Fz):
    Fz = np.abs(np.asarray(Fz, float))
    return level_ids(np.where(np.isfinite(Fz), Fz, 0.0))


def check_tire_loads(Fz_converted, raw_lateral, convention, source: str) -> None:
    """Raise a one-line error when most converted loads are <= 0 (an axis convention mismatch).

    ``raw_lateral`` is ``(alpha_deg, Fy, Fz)`` of the lateral rows as in the file (or None), used
    to tell which convention the file is in.
    """
    conv = get_convention(convention)
    Fz = np.asarray(Fz_converted, float)
    finite = np.isfinite(Fz)
    n_bad = int(np.sum(Fz[finite] <= 0))
    if finite.sum() == 0 or n_bad <= 0.5 * finite.sum():
        return
    head = f"{source}: Fz_N is negative in {n_bad} of {int(finite.sum())} rows"
    if conv.fz_sign > 0:
        raise MeasurementError(f"{head}: this looks like an SAE J670 file (z down); {_flag('sae')}")
    slope_sign = 0
    if raw_lateral is not None:
        alpha_deg, Fy, Fz_file = raw_lateral
        slope, t = lateral_slope(np.deg2rad(alpha_deg), Fy, _load_groups(Fz_file))
        slope_sign = int(np.sign(slope)) if abs(t) > SLOPE_T_MIN else 0
    if slope_sign > 0:
        tail = f"likely Pacejka's adapted ISO (Fy rises with the slip angle); {_flag('adapted-iso')}"
    else:
        tail = ("likely vehsim's own format or ISO 8855; pass --convention vehsim (Eq. (4.3) slip) or "
                "--convention iso (slip ratio kappa)")
    raise MeasurementError(f"{head} after the SAE J670 conversion (Fz = -FZ): the file stores the load as "
                           f"positive (z up), so it is not SAE J670 but {tail}")


def check_tire_convention(data, convention, source: str | None = None) -> None:
    """Check converted :class:`TireMeasurements` against vehsim's signs; one-line error if mirrored.

    Lateral tests need ``dFy/dalpha < 0`` near zero slip angle, longitudinal tests ``dFx/ds > 0``
    near zero slip (traction slip gives a forward force); a slope counts when it exceeds
    :data:`SLOPE_T_MIN` standard errors, so a flat or noisy sweep never raises.
    """
    conv = get_convention(convention)
    source = source or data.report.source
    lateral = ~data.longitudinal
    sweeps = data.sweep_ids()
    if lateral.any():
        slope, t = lateral_slope(data.slip_angle[lateral], data["Fy_N"][lateral], sweeps[lateral])
        if slope > 0 and t > SLOPE_T_MIN:
            head = f"{source}: Fy rises with the slip angle (dFy/dalpha = {slope:+.2g} N/rad"
            if conv.alpha_sign > 0 and conv.fy_sign > 0:      # vehsim, iso
                raise MeasurementError(f"{head}): this looks like Pacejka's adapted ISO convention; "
                                       f"{_flag('adapted-iso')}")
            if conv.name == "adapted-iso":
                raise MeasurementError(f"{head} after the adapted-ISO flip of the slip angle): the file's Fy falls "
                                       f"with its slip angle as in ISO 8855 / SAE J670, not adapted ISO; pass "
                                       f"--convention iso (slip ratio kappa) or --convention vehsim (Eq. (4.3) "
                                       f"slip, vehsim's own format)")
            raise MeasurementError(f"{head} after the SAE J670 conversion): the file has Fz < 0 (z down) but "
                                   f"Fy rising with its slip angle, which no supported convention has; negate its "
                                   f"slip-angle column, or pass --no-convention-check (check_convention=False)")
    longitudinal = data.longitudinal
    if longitudinal.any():
        slope, t = longitudinal_slope(data["slip_ratio"][longitudinal], data["Fx_N"][longitudinal],
                                      sweeps[longitudinal])
        if slope < 0 and -t > SLOPE_T_MIN:
            raise MeasurementError(
                f"{source}: Fx falls with the slip ratio (dFx/ds = {slope:+.2g} N near s = 0): the slip (or Fx) "
                f"sign is reversed - traction slip (s > 0) must give a forward force (Fx > 0); negate the slip "
                f"column (braking is s < 0) or Fx_N; no --convention changes this (all keep Fx and slip signs)")


# ---------------------------------------------------------------- vehicle level

_VEHICLE_MIRRORED = ("ay_mps2", "yaw_rate_radps", "steer_deg", "sideslip_deg")
#: Recognised values of the regression ratio ay / (v r): name -> (ratio, message).
_DEG = 180.0 / np.pi
_RATIO_BANDS = (
    (1.0, None),
    (1.0 / _DEG, "yaw_rate_radps looks like deg/s: ay / (speed * yaw_rate) = {ratio:.3g}, about 1/57.3; "
                 "multiply the yaw rate by pi/180"),
    (1.0 / 3.6, "speed_mps looks like km/h: ay / (speed * yaw_rate) = {ratio:.3g}, about 1/3.6; divide the "
                "speed by 3.6"),
    (1.0 / (3.6 * _DEG), "speed_mps looks like km/h and yaw_rate_radps like deg/s: ay / (speed * yaw_rate) = "
                         "{ratio:.3g}, about 1/206; divide the speed by 3.6 and multiply the yaw rate by pi/180"),
)
#: A ratio within this factor of a band's value belongs to that band.
_RATIO_TOLERANCE = 1.6
#: Above this a car's speed is taken for km/h [m/s] (250 km/h).
MAX_PLAUSIBLE_SPEED_MPS = 70.0


def vehicle_to_vehsim(raw: Mapping, convention="vehsim") -> tuple[dict, tuple[str, ...]]:
    """Convert vehicle time series to vehsim's ISO 8855 vehicle axes; returns (columns, conversions).

    ``sae`` (y right, z down) flips ``ay_mps2``, ``yaw_rate_radps``, ``steer_deg`` and
    ``sideslip_deg``; ``iso`` and ``adapted-iso`` equal vehsim at vehicle level.
    """
    conv = get_convention(convention)
    out = dict(raw)
    done = []
    if conv.vehicle_sign < 0:
        for column in _VEHICLE_MIRRORED:
            if column in out:
                out[column] = -parse_numeric(out[column])[0]
                done.append(f"{conv.name} -> vehsim: {column} = -{column} ({conv.title}: y right, z down)")
    return out, tuple(done)


#: A speed column whose median is below this is not read as km/h from ay / (v r) alone [m/s].
MIN_KMH_SPEED = 25.0


def _yaw_ratio(t, v, r, ay, sideslip_deg=None):
    """Least-squares ratio of ``integral(ay dt)`` to ``integral(v r dt)``, or None without a turn.

    ``ay = dv_y/dt + v r`` in body axes, so the integrals differ by the lateral velocity only,
    which stays small (``v sin(beta)``; subtracted when the side-slip is measured). The integral
    form is used because the instantaneous ratio ``ay / (v r)`` drops to ~0.5 in a sine steer
    on snow, where ``v dbeta/dt`` is as large as ``v r``.
    """
    from scipy.integrate import cumulative_trapezoid  # lazy: scipy.integrate only here
    A = cumulative_trapezoid(ay, t, initial=0.0)
    if sideslip_deg is not None:
        vy = v * np.sin(np.deg2rad(np.asarray(sideslip_deg, float)))
        A = A - (vy - vy[0])
    B = cumulative_trapezoid(v * r, t, initial=0.0)
    heading = cumulative_trapezoid(r, t, initial=0.0)
    if not np.max(np.abs(heading)) > np.deg2rad(3.0):
        return None
    return float(np.sum(A * B) / np.sum(B * B))


def _ratio_message(ratio: float):
    for value, message in _RATIO_BANDS:
        if value / _RATIO_TOLERANCE <= abs(ratio) <= value * _RATIO_TOLERANCE:
            return value, message
    return None, None


def check_vehicle_convention(cols: Mapping, convention="vehsim", source: str = "<memory>") -> None:
    """Check converted vehicle time series for mirrored signals and wrong units; one-line errors.

    * In a turn ``ay ~ v * r`` (steady state exactly): the least-squares ratio of ``integral(ay)``
      to ``integral(v r)`` (see :func:`_yaw_ratio`; heading change > 3 deg) must be near +1; near
      -1 one of ay / yaw rate is mirrored (the steer says which), near 1/57.3 the yaw rate is in
      deg/s, near 1/3.6 the speed is in km/h (only when the median speed is >= 25, as km/h
      numbers of a handling test are).
    * Steer and yaw rate must correlate positively (a left steer turns left).
    * Without yaw (straight braking): ``d(speed)/dt`` against ``ax_mps2`` (ratio ~3.6: km/h), or a
      speed above 70 m/s, reveals a speed in km/h.
    """
    get_convention(convention)
    t = np.asarray(cols["time_s"], float)
    v = np.asarray(cols["speed_mps"], float)
    r = np.asarray(cols["yaw_rate_radps"], float)
    ay = np.asarray(cols["ay_mps2"], float)
    steer = np.asarray(cols["steer_deg"], float)
    r_peak = float(np.max(np.abs(r))) if r.size else 0.0
    ratio = _yaw_ratio(t, v, r, ay, cols.get("sideslip_deg")) if r_peak > 0.02 and t.size >= 5 else None
    if ratio is not None:
        steer_sign = 0
        if np.std(steer) > 0:
            corr = float(np.corrcoef(steer, r)[0, 1])
            steer_sign = int(np.sign(corr)) if abs(corr) > 0.3 else 0
        value, message = _ratio_message(ratio)
        if value == 1.0 / 3.6 and np.median(v) < MIN_KMH_SPEED:
            value, message = None, None          # a spinning car, not km/h: too slow for km/h numbers
        if value is not None and ratio < 0:
            column = "ay_mps2" if steer_sign > 0 else "yaw_rate_radps"
            raise MeasurementError(
                f"{source}: ay_mps2 has the opposite sign of speed * yaw_rate (ratio {ratio:.3g}; in a turn ay = v r): "
                f"{column} looks mirrored (steer and {'yaw rate' if column == 'ay_mps2' else 'ay'} agree); negate it, "
                f"left positive (ISO 8855)")
        if message is not None:
            raise MeasurementError(f"{source}: {message.format(ratio=ratio)}")
        if value is not None and steer_sign < 0:
            raise MeasurementError(
                f"{source}: steer_deg and yaw_rate_radps have opposite signs (a left steer must give a left, "
                f"positive, yaw rate): steer_deg looks mirrored; negate it (steer positive to the left, ISO 8855)")
        return
    if "ax_mps2" in cols and t.size >= 5:
        ax = np.asarray(cols["ax_mps2"], float)
        ax_peak = float(np.max(np.abs(ax)))
        if ax_peak > 0.5:
            big = np.abs(ax) >= 0.3 * ax_peak
            dv = np.gradient(v, t)
            ratio = float(np.sum(dv[big] * ax[big]) / np.sum(ax[big] ** 2))
            if 3.6 / _RATIO_TOLERANCE <= ratio <= 3.6 * _RATIO_TOLERANCE:
                raise MeasurementError(f"{source}: speed_mps looks like km/h: d(speed)/dt = {ratio:.3g} * ax_mps2, "
                                       f"about 3.6; divide the speed by 3.6")
            if -1 * _RATIO_TOLERANCE <= ratio <= -1 / _RATIO_TOLERANCE:
                raise MeasurementError(f"{source}: ax_mps2 has the opposite sign of d(speed)/dt (ratio {ratio:.3g}): "
                                       f"negate ax_mps2 (forward positive, braking negative)")
            return
    if v.size and np.max(v) > MAX_PLAUSIBLE_SPEED_MPS:
        raise MeasurementError(f"{source}: speed_mps reaches {np.max(v):.4g}, implausible for m/s: it looks like "
                               f"km/h; divide the speed by 3.6")
