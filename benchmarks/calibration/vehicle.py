"""Vehicle test runs from an independent planar two-track car on snow (issue 14, item 6).

Nothing here imports vehsim: the runs that calibrate and test ``vehsim diagnose-vehicle`` must
not share its kernels (its two-track, its brush, its integrator, its writers), so that a mistake
there cannot hide in the test data. The tire and snow physics are the calibration's own
(:mod:`.physics`, transcribed from the thesis); the car, the brush integration along the patch
in closed form, the locking brake and the integration (``scipy.integrate.solve_ivp`` with events)
are written here.

Car (the numbers of vehsim's documented default car, a mid-size car on 205/60 R16 with 4 kN per
wheel; thesis Sec. 6.3 two-track without suspension): body ``m (dv_x/dt - v_y r) = sum F_xb``,
``m (dv_y/dt + v_x r) = sum F_yb``, ``I_z dr/dt = sum (x_i F_yb,i - y_i F_xb,i)``; front wheels
steered by the road-wheel angle. Optional quasi-static load transfer through a first-order lag.

Wheel ``i``: ``I_w dw/dt = T_drive - T_brake sign(w) - R F_x,shear`` while it turns. A braked
wheel reaching ``w = 0`` is **locked** (a hybrid state: ``w = 0`` held exactly) while the brake
torque exceeds the torque of the road on it, ``|T_drive - R F_x,shear|``, and released when it
falls below (solve_ivp terminal events, restarted with the switched state). Motion resistances
(snow braking, rolling resistance) act through the axle on the body, not on the wheel spin.

Tire: the theoretical slips ``sigma = v_s / v_c`` (Eq. 4.5-4.7) straight from the wheel-centre
velocity in wheel axes and the rolling speed ``v_c = R w`` (no practical-slip detour, no
low-speed regularisation); brush contacts (Eq. 4.8-4.29) for a parabolic (Eq. 4.22) or flatter
pressure distribution, integrated along the patch in closed form up to the adhesion/sliding
break point (found by bisection), so the force is smooth in the slip. Effects under test, each
with a ``strength`` (1 = its reference size, :data:`REFERENCE`): the snow-snow brush of the filled
voids (Eq. 5.3-5.7), snow braking (Eq. 5.8-5.17), sidewall bulldozing (Eq. 5.18-5.24), rolling
resistance ``f_r F_z``.

Files: vehicle test CSVs as ``docs/vehicle-diagnosis.md`` section 1 describes them (``# vehsim:``
condition line, ``time_s, speed_mps, steer_deg, ax_mps2, ay_mps2, yaw_rate_radps``, the four
``wheel_speed_*_radps`` and ``torque_*_Nm``), written with :mod:`csv`, sampled at 100 Hz, with
white sensor noise (:data:`SENSOR_NOISE`).
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from . import physics as P

WHEELS = ("FL", "FR", "RL", "RR")

#: Sensor noise (standard deviation) of each written signal, in its column's unit: a wheel-speed
#: encoder, GPS/optical speed, an IMU and a steering-angle sensor of a test car.
SENSOR_NOISE = {"speed_mps": 0.02, "steer_deg": 0.02, "ax_mps2": 0.05, "ay_mps2": 0.05, "yaw_rate_radps": 0.003,
                **{f"wheel_speed_{w}_radps": 0.05 for w in WHEELS}}

#: Effects the generator can add, and the parameter their ``strength`` multiplies: the snow-snow
#: brush's mu and stiffnesses (Table 5.2 at 1), snow braking's force (``REFERENCE`` x Eq. 5.13-5.16),
#: bulldozing's force (x Eq. 5.20-5.24), rolling resistance's coefficient.
EFFECTS = ("snow_snow", "snow_braking", "bulldozing", "rolling_resistance")
#: Size of each effect at strength 1: snow braking and bulldozing as multiples of the thesis's
#: physical force (vehsim's ``scale``; plausible 0.2-5 in docs/tires.md), rolling resistance as
#: ``f_r`` (plausible 0.005-0.1, a car tire on fresh snow ~0.02-0.05), snow-snow as Table 5.2.
REFERENCE = {"snow_snow": 1.0, "snow_braking": 1.0, "bulldozing": 1.0, "rolling_resistance": 0.02}


@dataclass(frozen=True)
class Car:
    """The car: vehsim's default car's numbers, written here (docs/vehicle.md)."""

    mass_kg: float = 16000.0 / 9.81
    yaw_inertia_kgm2: float = 2900.0
    a_m: float = 1.35                    # CG to front axle
    b_m: float = 1.35                    # CG to rear axle
    track_m: float = 1.55
    radius_m: float = 0.3215
    wheel_inertia_kgm2: float = 1.0
    cg_height_m: float = 0.55
    roll_front_share: float = 0.6
    load_transfer: bool = False
    load_lag_s: float = 0.05

    @property
    def x(self):
        return np.array([self.a_m, self.a_m, -self.b_m, -self.b_m])

    @property
    def y(self):
        return 0.5 * self.track_m * np.array([1.0, -1.0, 1.0, -1.0])

    @property
    def static_loads(self):
        W = self.mass_kg * 9.81
        L = self.a_m + self.b_m
        return np.array([0.5 * W * self.b_m / L] * 2 + [0.5 * W * self.a_m / L] * 2)

    def loads(self, ax, ay):
        """Quasi-static wheel loads for CG accelerations ``ax, ay`` (pitch to the front when braking)."""
        if not self.load_transfer:
            return self.static_loads
        L = self.a_m + self.b_m
        m, h = self.mass_kg, self.cg_height_m
        dx = m * h * ax / L * np.array([-0.5, -0.5, 0.5, 0.5])
        f = self.roll_front_share
        dy = m * h * ay * np.array([-f, f, -(1 - f), 1 - f]) / self.track_m
        return np.maximum(self.static_loads + dx + dy, 0.0)


# -- brush in closed form along the patch ----------------------------------------------------------
_SHAPES = {
    # shape(u) on u in [-1, 1] (u = 1 the leading edge), its integral from -1 to u, and
    # g(u) = shape(u) / (1 - u) (increasing: one adhesion/sliding break point)
    "parabolic": (lambda u: 1 - u**2, lambda u: u - u**3 / 3 + 2 / 3, lambda u: 1 + u),
    "flat": (lambda u: 0.5 * (1 - u**2) + 0.5 * (1 - u**4),
             lambda u: 0.5 * (u - u**3 / 3 + 2 / 3) + 0.5 * (u - u**5 / 5 + 4 / 5),
             lambda u: (1 + u) * (1 + 0.5 * u**2)),
}


def brush_forces(brush: P.Brush, sigma_x, sigma_y, Fz):
    """``(Fx, Fy)`` [N] of one brush contact, Eq. (4.14)-(4.21) integrated in closed form.

    A bristle entering at the leading edge adheres while ``|C sigma| c_p (x_lead - x) <= mu q_z(x)``
    (``c_p = F_z / (2 a^2)`` per unit C, the thesis's lumped stiffness with the full half-length
    ``a``). With ``u`` the position on the contact (half-length ``h``) this reads
    ``g(u) = shape(u) / (1 - u) >= K = |C sigma| h^2 S / (2 a^2 mu)``, ``S`` the shape's
    integral; ``g`` increases towards the leading edge, so adhesion holds on ``[u_b, 1]`` and the
    rest slides. Adhesion: ``-C sigma F_z h^2 / (2 a^2) (1 - u_b)^2 / 2`` per axis; sliding:
    ``mu F_z int_{-1}^{u_b} shape / S`` against the slip (Eq. 4.6). With the parabolic shape and
    ``h = a`` this is Eq. (4.28)-(4.29).
    """
    shape, cumulative, g = _SHAPES[brush.pressure]
    S = cumulative(1.0)
    h = 0.5 * (brush.lead - brush.trail)
    sx, sy, Fz = np.broadcast_arrays(np.asarray(sigma_x, float), np.asarray(sigma_y, float), np.asarray(Fz, float))
    need = np.hypot(brush.Cx * sx, brush.Cy * sy)
    K = need * h**2 * S / (2 * P.HALF_LENGTH**2 * brush.mu)
    if brush.pressure == "parabolic":
        ub = np.clip(K - 1.0, -1.0, 1.0)
    else:
        lo, hi = np.full(K.shape, -1.0), np.ones(K.shape)
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            above = g(mid) >= K
            hi, lo = np.where(above, mid, hi), np.where(above, lo, mid)
        ub = np.where(K >= g(1.0 - 1e-15), 1.0, 0.5 * (lo + hi))
    adh = Fz * h**2 / (2 * P.HALF_LENGTH**2) * 0.5 * (1 - ub) ** 2
    slide = brush.mu * Fz * cumulative(ub) / S
    norm = np.maximum(np.hypot(sx, sy), 1e-300)
    return -sx / norm * slide - brush.Cx * sx * adh, -sy / norm * slide - brush.Cy * sy * adh


# -- the truth ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Truth:
    """The tire of a run set: rubber (+ snow-snow for base ``double``) contacts with a pressure
    distribution, and one effect under test at a strength (``effect=None``: a control)."""

    base: str = "double"                 # "single": rubber only; "double": + the snow-snow brush
    pressure: str = "parabolic"          # "flat": a distribution vehsim's brush cannot represent
    effect: str | None = None
    strength: float = 0.0
    depth_m: float = 0.025

    def __post_init__(self):
        if self.base not in ("single", "double"):
            raise ValueError(f"unknown truth base {self.base!r} (single, double)")
        if self.effect is not None and self.effect not in EFFECTS:
            raise ValueError(f"unknown effect {self.effect!r}; one of {', '.join(EFFECTS)}")
        if self.effect == "snow_snow" and self.base == "double":
            raise ValueError("the double base already has the snow-snow brush: test snow_snow on base single")

    def without_effect(self) -> "Truth":
        return replace(self, effect=None, strength=0.0)

    def contacts(self):
        out = [P.rubber_brush(self.pressure)]
        if self.base == "double":
            out.append(P.snow_brush(self.pressure))
        if self.effect == "snow_snow" and self.strength > 0:
            out.append(P.snow_brush(self.pressure).scaled(self.strength * REFERENCE["snow_snow"]))
        return out


@lru_cache(maxsize=8)
def _layer(depth_m):
    return P.SnowLayer(depth_m)


class Tire:
    """Forces of a :class:`Truth` on the four wheels: ``(Fx_shear, Fx_resistance, Fy)`` [N]."""

    def __init__(self, truth: Truth):
        self.truth = truth
        self.contacts = truth.contacts()
        self.layer = _layer(truth.depth_m)
        self.k = truth.strength * REFERENCE.get(truth.effect, 0.0) if truth.effect else 0.0

    def __call__(self, vxw, vyw, vc, Fz):
        vcf = np.maximum(vc, 1e-4)                     # a locked wheel: huge sigma, full sliding
        sx, sy = (vxw - vc) / vcf, vyw / vcf
        Fx = np.zeros_like(vxw)
        Fy = np.zeros_like(vxw)
        for c in self.contacts:
            fx, fy = brush_forces(c, sx, sy, Fz)
            Fx, Fy = Fx + fx, Fy + fy
        Fr = np.zeros_like(vxw)
        eff = self.truth.effect
        if eff == "snow_braking" and self.k:
            Fr = self.k * self.layer.snow_braking(Fz, vxw)[0]
        elif eff == "rolling_resistance" and self.k:
            Fr = -self.k * Fz * np.tanh(vxw / 0.1)
        elif eff == "bulldozing" and self.k:
            Fy = Fy + self.k * self.layer.bulldozing(Fz, np.arctan2(vyw, np.maximum(vxw, 0.1)))[1]
        return Fx, Fr, Fy


# -- manoeuvres ---------------------------------------------------------------------------------------
#: kind -> (description); inputs are exact functions of time, sampled into the file at 100 Hz.
MANOEUVRES = {
    "sine-steer": "3 deg road-wheel angle, 1 Hz sine from 0.5 s, coasting",
    "step-steer": "2 deg road-wheel angle stepped in over 0.1 s at 0.5 s, coasting",
    "braking": "straight braking, 260 / 170 N m per front / rear wheel ramped in over 0.3 s at 0.5 s",
    "locked-braking": "straight stop, 1500 / 1000 N m per front / rear wheel in 0.15 s at 0.5 s: the wheels lock",
    "drive-off": "front-wheel drive, 300 N m per front wheel ramped in over 0.3 s at 0.5 s",
}


@dataclass(frozen=True)
class Run:
    """One run: manoeuvre, start speed [m/s], duration [s], snow depth [m]."""

    kind: str
    speed_mps: float = 50 / 3.6
    duration_s: float = 2.5
    depth_m: float = 0.025
    name: str = ""

    def __post_init__(self):
        if self.kind not in MANOEUVRES:
            raise ValueError(f"unknown manoeuvre {self.kind!r}; one of {', '.join(MANOEUVRES)}")

    def steer(self, t):
        """Road-wheel angle of the front wheels [rad]."""
        if self.kind == "sine-steer":
            return np.deg2rad(3.0) * np.sin(2 * np.pi * (t - 0.5)) * (t >= 0.5)
        if self.kind == "step-steer":
            return np.deg2rad(2.0) * np.clip((t - 0.5) / 0.1, 0.0, 1.0)
        return 0.0 * t

    def torque(self, t):
        """Net wheel torques ``(4,)`` [N m], drive > 0, brake < 0."""
        ramp = np.clip((t - 0.5) / 0.3, 0.0, 1.0)
        if self.kind == "braking":
            return -ramp * np.array([260.0, 260.0, 170.0, 170.0])
        if self.kind == "locked-braking":
            return -np.clip((t - 0.5) / 0.15, 0.0, 1.0) * np.array([1500.0, 1500.0, 1000.0, 1000.0])
        if self.kind == "drive-off":
            return ramp * np.array([300.0, 300.0, 0.0, 0.0])
        return np.zeros(4)

    @property
    def has_torque(self):
        return self.kind in ("braking", "locked-braking", "drive-off")


# -- the two-track and its integration -----------------------------------------------------------------
@dataclass
class Trace:
    """Sampled clean signals of one run (columns of the file, SI units; steer in rad)."""

    t: np.ndarray
    signals: dict = field(default_factory=dict)
    locked_share: np.ndarray | None = None           # per wheel, share of the samples held at 0


def _evaluate(y, t, run: Run, car: Car, tire: Tire, locked):
    """Derivatives and signals at one state (the right-hand side)."""
    vx, vy, r = y[0], y[1], y[2]
    w = np.where(locked, 0.0, y[3:7])
    af = y[7:9] if car.load_transfer else (0.0, 0.0)
    delta = np.array([1.0, 1.0, 0.0, 0.0]) * run.steer(t)
    c, s = np.cos(delta), np.sin(delta)
    vxb, vyb = vx - r * car.y, vy + r * car.x
    vxw, vyw = c * vxb + s * vyb, c * vyb - s * vxb
    Fz = car.loads(*af)
    Fx_sh, Fx_r, Fy = tire(vxw, vyw, car.radius_m * w, Fz)
    T = run.torque(t)
    Tb, Td = np.maximum(-T, 0.0), np.maximum(T, 0.0)
    free = Td - car.radius_m * Fx_sh
    dw = np.where(locked, 0.0, (free - Tb * np.sign(w)) / car.wheel_inertia_kgm2)
    Fx = Fx_sh + Fx_r
    Fxb, Fyb = c * Fx - s * Fy, s * Fx + c * Fy
    ax, ay = Fxb.sum() / car.mass_kg, Fyb.sum() / car.mass_kg
    Mz = np.sum(car.x * Fyb - car.y * Fxb)
    d = [ax + vy * r, ay - vx * r, Mz / car.yaw_inertia_kgm2, *dw]
    if car.load_transfer:
        d += [(ax - af[0]) / car.load_lag_s, (ay - af[1]) / car.load_lag_s]
    return np.array(d), {"ax": ax, "ay": ay, "free": free, "Tb": Tb, "w": w}


def simulate(run: Run, truth: Truth, car: Car = Car(), rtol=1e-8, sample_s=0.01) -> Trace:
    """Integrate one run (LSODA via ``solve_ivp``, restarted at every lock/release event) and
    sample it every ``sample_s``. Stops at the end of the run or when the car is below 1.5 m/s."""
    tire = Tire(replace(truth, depth_m=run.depth_m))
    n_states = 9 if car.load_transfer else 7
    y = np.zeros(n_states)
    y[0] = run.speed_mps
    y[3:7] = run.speed_mps / car.radius_m
    locked = np.zeros(4, bool)
    t_grid = np.round(np.arange(0.0, run.duration_s + 0.5 * sample_s, sample_s), 10)
    t0, ts, ys, locks = 0.0, [], [], []

    def stop(t, y, *_):
        return np.hypot(y[0], y[1]) - 1.5
    stop.terminal, stop.direction = True, -1

    braked = run.kind in ("braking", "locked-braking")   # only a braked wheel can reach w = 0
    while True:
        lk = locked.copy()
        events = [stop]
        for i in range(4):
            if lk[i]:               # held: released when the brake torque falls below the road's torque
                ev = (lambda t, y, i=i: (lambda d: d["Tb"][i] - abs(d["free"][i]))(
                    _evaluate(y, t, run, car, tire, lk)[1]))
            else:                   # turning: locks when a braked wheel reaches w = 0
                ev = (lambda t, y, i=i: y[3 + i] if braked else 1.0)
            ev.terminal, ev.direction = True, -1
            events.append(ev)
        seg = t_grid[t_grid >= t0] if t0 == 0.0 else t_grid[t_grid > t0]
        sol = solve_ivp(lambda t, y: _evaluate(y, t, run, car, tire, lk)[0], (t0, t_grid[-1]), y, method="LSODA",
                        t_eval=seg, events=events, rtol=rtol, atol=1e-9, max_step=0.01)
        if sol.status < 0:
            raise RuntimeError(f"{run.kind}: integration failed: {sol.message}")
        st = np.asarray(sol.t, float)                     # a list when no sample fell in the segment
        ts.append(st)
        ys.append(np.asarray(sol.y, float).reshape(n_states, st.size))
        locks.append(np.repeat(lk[:, None], st.size, axis=1))
        if sol.status != 1:                               # reached the end of the run
            break
        k = next(k for k, te in enumerate(sol.t_events) if len(te))
        if k == 0:                                        # the car is (nearly) at rest: the run ends
            break
        t0, y = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
        locked[k - 1] = not lk[k - 1]
        # switch every wheel at its event together (left and right lock at the same instant)
        d = _evaluate(y, t0, run, car, tire, locked)[1]
        for i in range(4):
            if not locked[i] and braked and y[3 + i] <= 1e-6:
                locked[i] = True
            elif locked[i] and d["Tb"][i] - abs(d["free"][i]) <= 1e-6:
                locked[i] = False
        y[3:7] = np.where(locked, 0.0, np.maximum(y[3:7], 0.0))
        if not np.any(t_grid > t0):
            break
    t = np.concatenate(ts)
    Y = np.concatenate(ys, axis=1)
    L = np.concatenate(locks, axis=1)
    # one sample per grid time (an event exactly on a sample may repeat it)
    t, idx = np.unique(np.round(t, 10), return_index=True)
    Y, L = Y[:, idx], L[:, idx]
    out = {"speed_mps": np.hypot(Y[0], Y[1]), "steer_rad": np.array([run.steer(tt) for tt in t]),
           "yaw_rate_radps": Y[2]}
    ax, ay = np.empty(t.size), np.empty(t.size)
    for j, tt in enumerate(t):
        _, d = _evaluate(Y[:, j], tt, run, car, tire, L[:, j])
        ax[j], ay[j] = d["ax"], d["ay"]
    out["ax_mps2"], out["ay_mps2"] = ax, ay
    for i, wname in enumerate(WHEELS):
        out[f"wheel_speed_{wname}_radps"] = np.where(L[i], 0.0, Y[3 + i])
    if run.has_torque:
        Tq = np.array([run.torque(tt) for tt in t]).T
        for i, wname in enumerate(WHEELS):
            out[f"torque_{wname}_Nm"] = Tq[i]
    return Trace(t, out, L.mean(axis=1))


# -- files ------------------------------------------------------------------------------------------
COMPARED = ("speed_mps", "ax_mps2", "ay_mps2", "yaw_rate_radps") + tuple(f"wheel_speed_{w}_radps" for w in WHEELS)


def noisy_columns(trace: Trace, rng) -> dict:
    """The file's columns: clean signals plus white sensor noise (torques are inputs: exact)."""
    cols = {"time_s": trace.t}
    steer_deg = np.rad2deg(trace.signals["steer_rad"])
    cols["steer_deg"] = steer_deg + SENSOR_NOISE["steer_deg"] * rng.standard_normal(trace.t.size)
    for k in COMPARED:
        cols[k] = trace.signals[k] + SENSOR_NOISE[k] * rng.standard_normal(trace.t.size)
    for w in WHEELS:
        if f"torque_{w}_Nm" in trace.signals:
            cols[f"torque_{w}_Nm"] = trace.signals[f"torque_{w}_Nm"]
    return cols


def write_run_csv(path, columns: dict, depth_m: float, comments=()) -> Path:
    """Write one vehicle test CSV (``# vehsim:`` condition line, comments, header, rows) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w", newline="") as fh:
        fh.write(f"# vehsim: tire=nordic snow=D7 snow_depth_m={depth_m:g}\n")
        for c in comments:
            fh.write(f"# {c}\n")
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[k] for k in names)):
            w.writerow([f"{v:.10g}" for v in row])
    os.replace(tmp, path)
    return path


def effect_size(with_effect: Trace, without: Trace) -> dict:
    """How far the effect moves the compared signals, in sensor-noise units, on their common samples:
    ``lambda = sum ((y_eff - y_ctrl) / sd)^2`` (the noncentrality of the oracle test with the base
    known) and its RMS per sample."""
    n = min(with_effect.t.size, without.t.size)
    d = [(with_effect.signals[k][:n] - without.signals[k][:n]) / SENSOR_NOISE[k] for k in COMPARED]
    d = np.concatenate(d)
    return {"noncentrality": float(np.sum(d**2)), "rms_noise_units": float(np.sqrt(np.mean(d**2))), "samples": d.size}


def make_run_set(out_dir, runs, truth: Truth, seed: int, car: Car = Car(), prefix="",
                 with_effect_size: bool = True) -> tuple[list, dict]:
    """Simulate ``runs`` with ``truth`` (and, ``with_effect_size``, without its effect), write noisy CSVs.

    Returns the paths and ``{"noncentrality", "rms_noise_units", "samples", "locked_share"}``
    summed/averaged over the runs.
    """
    rng = np.random.default_rng(seed)
    paths, lam, n, locked = [], 0.0, 0, {}
    for j, run in enumerate(runs):
        name = run.name or f"{run.kind}_{j}"
        trace = simulate(run, truth, car)
        if truth.effect is not None and with_effect_size:
            es = effect_size(trace, simulate(run, truth.without_effect(), car))
            lam, n = lam + es["noncentrality"], n + es["samples"]
        locked[name] = [round(float(x), 3) for x in trace.locked_share]
        truth_text = {"base": truth.base, "pressure": truth.pressure, "effect": truth.effect,
                      "strength": truth.strength, "reference": REFERENCE.get(truth.effect), "run": run.kind,
                      "speed_mps": run.speed_mps, "snow_depth_m": run.depth_m, "seed": seed,
                      "load_transfer": car.load_transfer}
        paths.append(write_run_csv(Path(out_dir) / f"{prefix}{name}.csv", noisy_columns(trace, rng), run.depth_m,
                                   ["SYNTHETIC vehicle test from benchmarks/calibration/vehicle.py (independent "
                                    "two-track), not a measurement.", f"truth: {json.dumps(truth_text)}",
                                    f"manoeuvre: {MANOEUVRES[run.kind]}"]))
    info = {"noncentrality": lam, "rms_noise_units": float(np.sqrt(lam / n)) if n else 0.0, "samples": n,
            "locked_share": locked}
    return paths, info
