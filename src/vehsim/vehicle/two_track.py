r"""Planar two-track vehicle: the right-hand side for :func:`scipy.integrate.solve_ivp`.

Model (thesis Sec. 6.3, "a simple two track model that doesn't account for any load transfer or
suspension kinematics", plus the options of :class:`~vehsim.vehicle.params.VehicleParams`):

Body, ISO 8855 axes, states ``vx, vy`` (CG velocity in body axes), ``yaw_rate`` r, global
``X, Y`` and ``heading`` psi::

    m (dvx/dt - vy r) = sum_i Fxb_i - F_drag        Iz dr/dt = sum_i (x_i Fyb_i - y_i Fxb_i)
    m (dvy/dt + vx r) = sum_i Fyb_i                 dX/dt = vx cos psi - vy sin psi
                                                    dY/dt = vx sin psi + vy cos psi

Wheel i at ``(x_i, y_i)`` from the CG, steered by ``delta_i`` (front wheels: the manoeuvre's road
wheel angle, rear: 0). Its centre moves with ``(vx - r y_i, vy + r x_i)`` in body axes, rotated
into wheel axes ``(v_xw, v_yw)``; the tire forces ``(Fx, Fy)`` in wheel axes are rotated back,
``Fxb = cos(delta) Fx - sin(delta) Fy``, ``Fyb = sin(delta) Fx + cos(delta) Fy``.

Wheel spin, ``omega_i`` (:func:`~vehsim.vehicle.laws.wheel_spin_law`), with the brake a Coulomb
friction that can hold the wheel::

    I_w domega/dt = T_free - T_applied,        T_free = T_drive - R_e Fx
    T_applied = s T_brake + (1 - |s|) clip(T_free, -T_brake, T_brake),     s = tanh(omega / omega_reg)

A rolling wheel (``|omega| >> omega_reg``, ``s = +-1``) gets the full brake torque against its
rotation. At ``omega = 0`` (``s = 0``) the brake supplies whatever holds the wheel up to
``T_brake``: while ``T_brake > |T_free|`` (the brake torque exceeds the friction torque of the
road, ``R_e |Fx|``) ``domega/dt = 0`` and ``omega = 0`` attracts from either side, so a locked
wheel stays at exactly 0 rad/s while the car slides; once ``T_brake`` falls below ``|T_free|``
the wheel is released and spins up with ``I_w domega/dt = T_free - sign(T_free) T_brake``.
(Before issue 14 the law was ``T_brake tanh(omega / omega_reg)`` alone, which let a locked wheel
creep at ``omega_reg atanh(|T_free| / T_brake)``, ~0.05 rad/s.)

Slips with the low-speed regularisation (v_reg = ``low_speed_regularisation_mps``)::

    slip_ratio = (R_e omega - v_xw) / sqrt(max(v_xw, R_e omega)^2 + v_reg^2)      Eq. (4.3)
    slip_angle = arctan(v_yw / sqrt(v_xw^2 + v_reg^2))                            Eq. (4.4)

Far above v_reg these are the thesis's definitions (braking: denominator v_x; driving: R_e omega;
relative change (v_reg / v)^2 / 2). The ``max`` only switches where the numerator is zero, so the
slip is continuously differentiable; near standstill the denominators stay >= v_reg, so a locked
wheel on a stopping car sees a slip -> 0 with v_x and the tire force fades like a viscous
damper (slope ~ C_x F_z / v_reg). The car therefore comes to rest smoothly (standstill is a
terminal event of the braking manoeuvre) and stays at rest; nothing divides by v_x. This is the
"slip with a speed floor" form used by e.g. Pacejka (Tire and Vehicle Dynamics, 3rd ed., Sec. 8.6)
for low-speed simulation; the brake's ``tanh`` blend is the matching smooth Coulomb law.

The right-hand side is written for states of shape ``(n_states,)`` *or* ``(n_states, n_batch)``
(wheel arrays then ``(4, n_batch)``): the same code integrates one car, post-processes all output
samples in one call, and serves ``solve_ivp(..., vectorized=True)`` for the implicit solvers'
Jacobians (and a future batch solver). The tire is called once per distinct tire model per
evaluation, on all its wheels at once.
"""

from __future__ import annotations

import functools
from dataclasses import InitVar, dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ..tires.kinematics import kinematics_unchecked
from .laws import (AIR_DENSITY_KG_M3, body_law, contact_shear_law, load_filter_law, road_force_law, slip_lag_law,
                   slip_law, surface_blend_law, tire_speed_law, to_body_law, wheel_load_law, wheel_position_law,
                   wheel_spin_law, wheel_steer_law, wheel_velocity_law, yaw_moment_law)
from .params import WHEELS, VehicleParams
from .road import ResolvedRoad

__all__ = ["BODY_STATES", "STATE_UNITS", "StateLayout", "State", "WheelMotion", "TwoTrackSystem",
           "AIR_DENSITY_KG_M3", "VehicleRecord", "vehicle_record"]

#: The always-present states, in this order, then the four wheel spin speeds ``omega_FL`` ...
BODY_STATES = ("vx", "vy", "yaw_rate", "X", "Y", "heading")
_FRONT = np.array([1.0, 1.0, 0.0, 0.0])

#: Units of the built-in state names (controller states declare theirs).
STATE_UNITS = {"vx": "m/s", "vy": "m/s", "yaw_rate": "rad/s", "X": "m", "Y": "m", "heading": "rad",
               **{f"omega_{w}": "rad/s" for w in WHEELS},
               **{f"slip_ratio_lag_{w}": "1" for w in WHEELS},
               **{f"slip_angle_lag_{w}": "rad" for w in WHEELS},
               "ax_filtered": "m/s^2", "ay_filtered": "m/s^2"}



@dataclass(frozen=True)
class StateLayout:
    """Names of the state vector's rows: body, wheel spin, controller, relaxation, load filter.

    The one place that knows where each group of states sits: the numpy right-hand side slices
    with :attr:`omega_slice` ... and the generated compiled code indexes with the same starts
    (:attr:`omega_start` ...), so no slot number is written by hand.
    """

    controller: tuple = ()
    relaxation: bool = False
    load_transfer: bool = False

    @functools.cached_property
    def names(self) -> tuple:
        """The state names in order (computed once per layout: the signal and index look-ups of every
        car of a batch read it)."""
        names = BODY_STATES + tuple(f"omega_{w}" for w in WHEELS) + tuple(self.controller)
        if self.relaxation:
            names += tuple(f"slip_ratio_lag_{w}" for w in WHEELS) + tuple(f"slip_angle_lag_{w}" for w in WHEELS)
        if self.load_transfer:
            names += ("ax_filtered", "ay_filtered")
        return names

    @property
    def size(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def body_slice(self) -> slice:
        return slice(0, len(BODY_STATES))

    @property
    def omega_start(self) -> int:
        return len(BODY_STATES)

    @property
    def omega_slice(self) -> slice:
        return slice(self.omega_start, self.omega_start + len(WHEELS))

    @property
    def controller_start(self) -> int:
        return self.omega_slice.stop

    @property
    def controller_slice(self) -> slice:
        return slice(self.controller_start, self.controller_start + len(self.controller))

    @property
    def relaxation_start(self) -> int:
        """First slip-ratio lag; the slip-angle lags follow, ``len(WHEELS)`` further on."""
        return self.controller_slice.stop

    @property
    def relaxation_slice(self) -> slice:
        return slice(self.relaxation_start, self.relaxation_start + (2 * len(WHEELS) if self.relaxation else 0))

    @property
    def load_start(self) -> int:
        return self.relaxation_slice.stop

    @property
    def load_slice(self) -> slice:
        return slice(self.load_start, self.load_start + (2 if self.load_transfer else 0))


class VehicleRecord(NamedTuple):
    """Constants of the vehicle the right-hand side reads by name, on both engines (per wheel:
    arrays (4,), or (4, 1) to broadcast over a batch on numpy)."""

    radius_m: float
    v_reg: float
    wheel_inertia_kgm2: float
    omega_reg: float
    mass_kg: float
    yaw_inertia_kgm2: float
    rolling_resistance_coefficient: float
    half_rho_CdA: float
    relaxation_length_m: float
    load_transfer_time_constant_s: float
    x: np.ndarray
    y: np.ndarray
    front: np.ndarray
    Fz: np.ndarray
    dFz_ax: np.ndarray
    dFz_ay: np.ndarray


def vehicle_record(v: VehicleParams, ndim: int = 1) -> VehicleRecord:
    """The :class:`VehicleRecord` of ``v``, per-wheel arrays shaped for states of ``ndim`` dimensions."""
    L = v.wheelbase_m
    front = v.roll_stiffness_front_share
    return VehicleRecord(
        v.wheel_radius_m, v.low_speed_regularisation_mps, v.wheel_inertia_kgm2, v.brake_smoothing_radps, v.mass_kg,
        v.yaw_inertia_kgm2, v.rolling_resistance_coefficient, 0.5 * AIR_DENSITY_KG_M3 * v.drag_area_m2,
        v.relaxation_length_m, v.load_transfer_time_constant_s,
        _column(v.wheel_x_m, ndim), _column(v.wheel_y_m, ndim), _column(_FRONT, ndim),
        _column(v.static_wheel_loads_N, ndim),
        _column(v.mass_kg * v.cg_height_m / L * np.array([-0.5, -0.5, 0.5, 0.5]), ndim),
        _column(v.mass_kg * v.cg_height_m * np.array([-front / v.track_front_m, front / v.track_front_m,
                                                      -(1 - front) / v.track_rear_m,
                                                      (1 - front) / v.track_rear_m]), ndim))


class State:
    """Named view of one state vector (or a batch of them), handed to manoeuvres and events.

    Attributes ``vx, vy, yaw_rate, X, Y, heading`` (scalars or ``(n_batch,)``), ``omega``
    (``(4,)`` or ``(4, n_batch)``) and ``controller`` (the manoeuvre's own states, rows in the
    order of its ``controller_states``).
    """

    __slots__ = ("vx", "vy", "yaw_rate", "X", "Y", "heading", "omega", "controller")

    def __init__(self, y, layout: StateLayout):
        self.vx, self.vy, self.yaw_rate, self.X, self.Y, self.heading = y[layout.body_slice]
        self.omega = y[layout.omega_slice]
        self.controller = y[layout.controller_slice]

    @property
    def speed(self):
        return np.hypot(self.vx, self.vy)


class WheelMotion:
    """Per-wheel kinematic quantities (arrays ``(4,)`` or ``(4, n_batch)``) given to controllers.

    ``slip_ratio`` [-], ``slip_angle`` [rad], ``vx`` (wheel-centre speed along the wheel) [m/s],
    ``omega`` [rad/s], ``Fz`` [N], ``radius_m``, ``inertia_kgm2``.
    """

    __slots__ = ("slip_ratio", "slip_angle", "vx", "omega", "Fz", "radius_m", "inertia_kgm2")

    def __init__(self, slip_ratio, slip_angle, vx, omega, Fz, radius_m, inertia_kgm2):
        self.slip_ratio, self.slip_angle, self.vx, self.omega, self.Fz = slip_ratio, slip_angle, vx, omega, Fz
        self.radius_m, self.inertia_kgm2 = radius_m, inertia_kgm2


def _column(values, ndim):
    """Shape a (4,) wheel constant to broadcast against (4,) or (4, n_batch)."""
    values = np.asarray(values, float)
    return values if ndim == 1 else values[:, None]


def _tire_groups(wheel_tires):
    """[(tire, wheel indices or None for all four)] grouping identical tire objects."""
    groups = {}
    for i, tire in enumerate(wheel_tires):
        groups.setdefault(id(tire), (tire, []))[1].append(i)
    out = []
    for tire, idx in groups.values():
        out.append((tire, None if len(idx) == 4 else np.array(idx)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class TwoTrackSystem:
    """One vehicle + road + prepared manoeuvre, ready for ``solve_ivp`` (picklable).

    Parameters
    ----------
    vehicle : VehicleParams
    road : ResolvedRoad
        Tires per wheel (and their blending along the road).
    maneuver : Maneuver
        Already ``prepare``-d for this vehicle and road.
    shared : TwoTrackSystem, optional
        Reuse its layout, tire groups and vehicle records (same vehicle and road objects, same
        controller states; otherwise they are built): what :meth:`with_maneuver` passes.
    """

    vehicle: VehicleParams
    road: ResolvedRoad
    maneuver: object
    layout: StateLayout = field(init=False)
    _groups: tuple = field(init=False, repr=False)
    _consts: dict = field(init=False, repr=False)
    #: A system whose derived constants are reused (:meth:`with_maneuver`) when it has the very same
    #: vehicle and road objects and the manoeuvre the same controller states; not a field.
    shared: InitVar["TwoTrackSystem | None"] = None

    def __post_init__(self, shared=None):
        v = self.vehicle
        controller = tuple(self.maneuver.controller_states)
        if (shared is not None and shared.vehicle is v and shared.road is self.road
                and shared.layout.controller == controller):
            layout, groups, consts = shared.layout, shared._groups, shared._consts
        else:
            layout = StateLayout(controller, v.relaxation_length_m > 0, bool(v.load_transfer))
            if len(self.road.surfaces) > 2:
                raise ValueError(f"a road blends one or two surfaces under a wheel, got {len(self.road.surfaces)}")
            groups = tuple(_tire_groups(s) for s in self.road.surfaces)
            consts = {ndim: vehicle_record(v, ndim) for ndim in (1, 2)}
        object.__setattr__(self, "layout", layout)
        object.__setattr__(self, "_groups", groups)
        object.__setattr__(self, "_consts", consts)

    def with_maneuver(self, maneuver) -> "TwoTrackSystem":
        """The same vehicle and road with another prepared manoeuvre (``dataclasses.replace``), sharing
        this system's constants (layout, tire groups, vehicle records) when the manoeuvre has the same
        controller states: the cars of a batch (:mod:`vehsim.vehicle.batch`) without rebuilding them
        per car."""
        return replace(self, maneuver=maneuver, shared=self)

    def record(self, ndim: int = 1) -> VehicleRecord:
        """The vehicle's constants as the right-hand side reads them (states of ``ndim`` dimensions)."""
        return self._consts[ndim]

    # -- initial state -----------------------------------------------------------------------------
    def initial_state(self, speed_mps: float) -> np.ndarray:
        """Straight running at ``speed_mps``, wheels free rolling, controller states from the manoeuvre."""
        layout = self.layout
        y0 = np.zeros(layout.size)
        y0[layout.index("vx")] = speed_mps
        y0[layout.omega_slice] = speed_mps / self.vehicle.wheel_radius_m
        y0[layout.controller_slice] = self.maneuver.initial_controller_state(self.vehicle)
        return y0

    # -- right-hand side ---------------------------------------------------------------------------
    def rhs(self, t, y):
        """``dy/dt`` for ``solve_ivp`` (``y`` of shape (n,) or (n, n_batch))."""
        return self.evaluate(t, y, full=False)

    def __call__(self, t, y):
        return self.evaluate(t, y, full=False)

    def evaluate(self, t, y, full=False):
        """Derivatives, and with ``full=True`` a dict of every intermediate signal as well.

        The laws of :mod:`vehsim.vehicle.laws` on arrays of the four wheels; the compiled engine's
        generated code calls the same laws per wheel (:mod:`vehsim.vehicle.compiled`).
        """
        V = self._consts[y.ndim]
        layout = self.layout
        s = State(y, layout)
        vx, vy, r, heading, omega = s.vx, s.vy, s.yaw_rate, s.heading, s.omega

        # wheel steer angles and wheel-centre velocities in wheel axes
        steer = wheel_steer_law(V.front, self.maneuver.steer(t, s))
        vxw, vyw, cos_d, sin_d = wheel_velocity_law(vx, vy, r, V.x, V.y, steer)

        # slips, regularised at low speed (module docstring), lagged with relaxation
        slip_ratio, slip_angle = slip_law(vxw, vyw, omega, V.radius_m, V.v_reg)
        if layout.relaxation:
            lag = y[layout.relaxation_slice]
            d_relax = slip_lag_law(vxw, V.v_reg, V.relaxation_length_m, slip_ratio, slip_angle, lag[:4], lag[4:])
            slip_ratio, slip_angle = lag[:4], lag[4:]

        # wheel loads
        if layout.load_transfer:
            ax_f, ay_f = y[layout.load_slice]
            Fz = wheel_load_law(V.Fz, V.dFz_ax, V.dFz_ay, ax_f, ay_f)
        else:
            Fz = V.Fz if y.ndim == 1 else np.broadcast_to(V.Fz, vxw.shape)

        # tire forces: each distinct tire once, on its wheels
        vx_tire = tire_speed_law(vxw)
        Fx, Fy, Fx_resist = self._tire_forces(slip_ratio, slip_angle, Fz, vx_tire, s, V)

        # wheel spin: the contact shear turns the wheel
        wheels = WheelMotion(slip_ratio, slip_angle, vxw, omega, Fz, V.radius_m, V.wheel_inertia_kgm2)
        if layout.controller:
            drive, brake, d_controller = self.maneuver.controlled_torques(t, s, wheels)
        else:
            drive, brake = self.maneuver.torques(t, s, wheels)
        domega, brake_applied = wheel_spin_law(drive, brake, omega, V.omega_reg, V.radius_m,
                                               contact_shear_law(Fx, Fx_resist), V.wheel_inertia_kgm2)

        # body
        Fxb, Fyb = to_body_law(road_force_law(Fx, Fz, vxw, V.rolling_resistance_coefficient), Fy, cos_d, sin_d)
        Mz = yaw_moment_law(V.x, V.y, Fxb, Fyb).sum(axis=0)
        *derivatives, ax, ay = body_law(Fxb.sum(axis=0), Fyb.sum(axis=0), Mz, vx, vy, r, heading, V.mass_kg,
                                        V.yaw_inertia_kgm2, V.half_rho_CdA)
        parts = [np.array(derivatives), domega]
        if layout.controller:
            parts.append(np.asarray(d_controller, float).reshape(
                (len(layout.controller),) + vxw.shape[1:]))
        if layout.relaxation:
            parts += list(d_relax)
        if layout.load_transfer:
            parts.append(np.stack(load_filter_law(ax, ay, ax_f, ay_f, V.load_transfer_time_constant_s)))
        dy = np.concatenate(parts)
        if not full:
            return dy
        return dy, dict(steer=np.broadcast_to(steer, vxw.shape), vx_wheel=vxw, vy_wheel=vyw, slip_ratio=slip_ratio,
                        slip_angle=slip_angle, Fz=np.broadcast_to(Fz, vxw.shape), Fx=Fx, Fy=Fy, vx_tire=vx_tire,
                        Fx_resistance=Fx_resist,
                        drive_torque=np.broadcast_to(drive, vxw.shape) * 1.0,
                        brake_torque=brake_applied * 1.0, ax=ax, ay=ay, Mz=Mz)

    def _tire_forces(self, slip_ratio, slip_angle, Fz, vx_tire, s, V):
        """Tire forces (Fx, Fy) and the part of Fx that is motion resistance, all (4, ...)."""
        surfaces = self._groups
        if len(surfaces) == 1:
            return _surface_forces(surfaces[0], slip_ratio, slip_angle, Fz, vx_tire)
        weight = self.road.weights(*wheel_position_law(s.X, s.Y, s.heading, V.x, V.y))[1]
        on_0 = _surface_forces(surfaces[0], slip_ratio, slip_angle, Fz, vx_tire)
        on_1 = _surface_forces(surfaces[1], slip_ratio, slip_angle, Fz, vx_tire)
        return tuple(surface_blend_law(weight, f0, f1) for f0, f1 in zip(on_0, on_1))

    def wheel_positions(self, s):
        """Global contact-point positions ``(Xw, Yw)`` of the four wheels [m]."""
        V = self._consts[np.ndim(s.vx) + 1]
        return wheel_position_law(s.X, s.Y, s.heading, V.x, V.y)

    def surface_weight(self, t, y):
        """Share of the road's second surface under each wheel, ``(4, n)``, or None (one surface)."""
        if len(self._groups) == 1:
            return None
        return self.road.weights(*self.wheel_positions(State(y, self.layout)))[1]


def _surface_forces(groups, slip_ratio, slip_angle, Fz, vx_tire):
    if len(groups) == 1:
        return groups[0][0].forces_and_resistance(kinematics_unchecked(slip_ratio, slip_angle, Fz, vx_tire))
    Fx = np.empty(slip_ratio.shape)
    Fy = np.empty(slip_ratio.shape)
    Fr = np.zeros(slip_ratio.shape)
    for tire, idx in groups:
        fx, fy, fr = tire.forces_and_resistance(kinematics_unchecked(slip_ratio[idx], slip_angle[idx], Fz[idx], vx_tire[idx]))
        Fx[idx] = fx
        Fy[idx] = fy
        Fr[idx] = fr
    return Fx, Fy, Fr
