"""Calibration rig files: a truth tire (our own physics), one hidden effect at a strength, rig noise.

A *case* is (ensemble, hidden effect or None, strength, seed). The rig runs the sweeps of
vehsim's shipped examples (nordic tire, 25 mm of D7, 8.33 m/s, loads 2/4/6 kN, a slip-ratio sweep
to +-0.8 and a slip-angle sweep to +-20 deg, 60 samples each) and records the *actual* load, which
oscillates by 2 % about the nominal one. Added to the true force of the compared channel:

* white sensor noise, 1 % of the nominal load (std);
* a slow rig oscillation, 0.5 % of the nominal load, period 30-60 samples (random per sweep),
  random phase: correlated over many samples, the kind of error that looks like structure.

``noise_floor_N`` is the RMS of what was added (the error of a perfect model). The file is
written as CSV by this module (not by vehsim's writers), in vehsim's documented column format.

Ensembles
---------
``A`` truth base = the thesis's own model (parabolic pressure, Eq. 4.22): vehsim's base can
represent it. ``B`` the same contacts with a flatter pressure distribution ``1 - u^4`` (steeper
edges, as real tires): vehsim's parabolic base cannot represent it exactly.
Hidden effects and their 100 % size, each inside the plausible ranges vehsim declares
(docs/tires.md, "Plausible ranges") at every strength, so that a right answer is a plausible one:
``snow_snow`` (base single, Table 5.2 as is), ``snow_braking`` (twice the thesis's step force: a
snow within the factor 4 of strength of Table 2.1), ``bulldozing`` (twice Hegedus's sidewall force),
``digging`` (50 claw edges per m, l_e = 30 mm). A strength ``k`` multiplies the whole effect force
of the reference size by the amplitude ``k ** EXPONENT`` (:func:`amplitude`): ``k`` for snow braking
and bulldozing (plausible scale 0.2-5: the ladder's 0.5-4 lies inside), ``sqrt(k)`` for snow-snow
(mu 0.05-0.5, a factor 10, less the margins, cannot hold the ladder's factor 8: 0.5-1.41 x Table 5.2)
and digging (edge density 20-80 per m, a factor 4: 25-71 per m, exit zone 21-36 mm).
A physically plausible bulldozing on D7 is below 4 N (the thesis, Sec. 7: "on such a hard snow type
the penetration is lower and results thus are smaller"): no rig resolves it, and the oracle's power
says so. (The first runs used 250 x Hegedus and a sixteenth of Table 5.2's snow-snow contact,
which vehsim rightly refuses as unphysical.)
"""

from __future__ import annotations

import csv
import os
import zlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import physics as P

ENSEMBLES = {"A": "parabolic", "B": "flat"}
EFFECTS = ("snow_snow", "snow_braking", "bulldozing", "digging")
#: Effect -> (vehsim base, size at strength 1)
EFFECT_BASE = {"snow_snow": "single", "snow_braking": "double", "bulldozing": "double", "digging": "double"}
SNOW_BRAKING_SCALE = 4.0
BULLDOZING_SCALE = 2.0
DIGGING_EDGES_PER_M = 50.0
#: Reference (100 %) size as a multiple of the sizes above: snow-snow Table 5.2, snow braking twice
#: the thesis's step force (4 x 0.5), bulldozing twice Hegedus's, digging 50 claw edges per m.
REFERENCE = {"snow_snow": 1.0, "snow_braking": 0.5, "bulldozing": 1.0, "digging": 1.0}
#: Amplitude exponent of the strength (:func:`amplitude`): sqrt for the effects whose plausible
#: ranges span less than the ladder's factor 8 with margin.
EXPONENT = {"snow_snow": 0.5, "digging": 0.5}


def amplitude(effect, strength: float) -> float:
    """Multiplier of the reference effect force at ``strength``: ``strength ** EXPONENT[effect]``."""
    return float(strength) ** EXPONENT.get(effect, 1.0) if strength else 0.0
LOADS = (2000.0, 4000.0, 6000.0)
SPEED = 8.33
N_PER_SWEEP = 60
WHITE = 0.01
SLOW = 0.005
LOAD_OSCILLATION = 0.02


@dataclass(frozen=True)
class Case:
    """One rig file of the calibration: ``effect`` None is a control (of base ``base``)."""

    ensemble: str
    effect: str | None
    strength: float
    seed: int
    base: str = "double"

    @property
    def key(self) -> str:
        eff = self.effect or f"control-{self.base}"
        return f"{self.ensemble}_{eff}_{int(round(100 * self.strength))}_{self.seed}"


def sweeps():
    """``(test, nominal load, slip ratio, slip angle [rad])`` of every sweep, in rig order."""
    u = np.linspace(-1.0, 1.0, N_PER_SWEEP)
    out = []
    for test in ("longitudinal", "lateral"):
        for load in LOADS:
            if test == "longitudinal":
                out.append((test, load, 0.8 * np.sign(u) * u**2, np.zeros_like(u)))
            else:
                out.append((test, load, np.zeros_like(u), np.deg2rad(20.0) * u))
    return out


@lru_cache(maxsize=4)
def _layer(depth):
    return P.SnowLayer(depth)


class Truth:
    """The true tire of one case: base contacts (+ hidden effect at its strength), our own physics."""

    def __init__(self, pressure: str, base: str, effect: str | None, strength: float, layer=None):
        self.rubber = P.rubber_brush(pressure)
        self.snow = P.snow_brush(pressure)
        self.base, self.effect, self.strength = base, effect, float(strength)
        self._layer = layer

    @property
    def layer(self):
        """The snow layer's tables (built on first use: a control needs none)."""
        return self._layer or _layer(0.025)

    def base_forces(self, s, alpha, Fz, rubber=None, snow=None):
        sx, sy = P.theoretical_slips(s, alpha)
        rubber = rubber or self.rubber
        fx, fy = rubber.forces(sx, sy, Fz)
        if self.base == "double":
            snow = snow or self.snow
            gx, gy = snow.forces(sx, sy, Fz)
            fx, fy = fx + gx, fy + gy
        return fx, fy

    def effect_forces(self, s, alpha, Fz, vx, effect=None, rubber=None):
        """The hidden effect's force at strength 1 (``effect`` overrides which one)."""
        effect = effect or self.effect
        fx, fy = self._effect_forces(s, alpha, Fz, vx, effect, rubber)
        return REFERENCE[effect] * fx, REFERENCE[effect] * fy

    def _effect_forces(self, s, alpha, Fz, vx, effect, rubber):
        sx, sy = P.theoretical_slips(s, alpha)
        if effect == "snow_snow":
            return self.snow.forces(sx, sy, Fz)
        if effect == "snow_braking":
            fx, fy = self.layer.snow_braking(Fz, vx)
            return SNOW_BRAKING_SCALE * fx, fy
        if effect == "bulldozing":
            fx, fy = self.layer.bulldozing(Fz, alpha)
            return fx, BULLDOZING_SCALE * fy
        if effect == "digging":
            return P.digging(sx, sy, s, Fz, rubber or self.rubber, DIGGING_EDGES_PER_M)
        raise ValueError(f"unknown effect {effect!r}")

    def forces(self, s, alpha, Fz, vx):
        fx, fy = self.base_forces(s, alpha, Fz)
        if self.effect is not None and self.strength:
            ex, ey = self.effect_forces(s, alpha, Fz, vx)
            a = amplitude(self.effect, self.strength)
            fx, fy = fx + a * ex, fy + a * ey
        return fx, fy


def make_case(case: Case):
    """Rows of the rig file of ``case`` and what the oracle needs to know about its noise.

    Returns
    -------
    rows : dict of column -> ndarray
    truth : dict
        ``clean`` (true compared force), ``effect`` (the hidden effect's share of it),
        ``noise_floor_N``, and per sweep ``sweep_noise`` = (rows, white std, slow amplitude, omega).
    """
    rng = np.random.default_rng(zlib.crc32(case.key.encode()))
    base = EFFECT_BASE.get(case.effect, case.base)
    truth = Truth(ENSEMBLES[case.ensemble], base, case.effect, case.strength)
    cols = {k: [] for k in ("test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio",
                            "slip_angle_deg", "Fx_N", "Fy_N", "sweep")}
    clean, effect_part, added, noise_info = [], [], [], []
    start = 0
    i = np.arange(N_PER_SWEEP)
    for k, (test, load, s, alpha) in enumerate(sweeps()):
        Fz = load * (1 + LOAD_OSCILLATION * np.sin(2 * np.pi * i / 23.0 + rng.uniform(0, 2 * np.pi)))
        vx = np.full(N_PER_SWEEP, SPEED)
        fx, fy = truth.forces(s, alpha, Fz, vx)
        if case.effect is not None and case.strength:
            ex, ey = truth.effect_forces(s, alpha, Fz, vx)
            eff = amplitude(case.effect, case.strength) * (ex if test == "longitudinal" else ey)
        else:
            eff = np.zeros(N_PER_SWEEP)
        omega = 2 * np.pi / rng.uniform(30.0, 60.0)
        noise = load * (WHITE * rng.standard_normal((2, N_PER_SWEEP))
                        + SLOW * np.sin(omega * i + rng.uniform(0, 2 * np.pi, (2, 1))))
        fx_m, fy_m = fx + noise[0], fy + noise[1]
        compared = 0 if test == "longitudinal" else 1
        clean.append(fx if compared == 0 else fy)
        effect_part.append(eff)
        added.append(noise[compared])
        noise_info.append((start, start + N_PER_SWEEP, WHITE * load, SLOW * load, omega))
        start += N_PER_SWEEP
        for name, v in (("test", [test] * N_PER_SWEEP), ("tire", ["nordic"] * N_PER_SWEEP),
                        ("snow", ["D7"] * N_PER_SWEEP), ("snow_depth_m", np.full(N_PER_SWEEP, 0.025)),
                        ("vx_mps", vx), ("Fz_N", Fz), ("slip_ratio", s), ("slip_angle_deg", np.rad2deg(alpha)),
                        ("Fx_N", fx_m), ("Fy_N", fy_m), ("sweep", np.full(N_PER_SWEEP, k))):
            cols[name].append(np.asarray(v))
    rows = {k: np.concatenate(v) for k, v in cols.items()}
    added = np.concatenate(added)
    return rows, {"clean": np.concatenate(clean), "effect": np.concatenate(effect_part),
                  "noise_floor_N": float(np.sqrt(np.mean(added**2))), "sweep_noise": noise_info,
                  "base": base, "truth": truth}


def write_rig_csv(path, rows, header_lines=()):
    """Write ``rows`` as a vehsim rig CSV (our own writer; atomic rename)."""
    names = list(rows)
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", newline="") as fh:
        for line in header_lines:
            fh.write(f"# {line}\n")
        w = csv.writer(fh)
        w.writerow(names)
        n = len(rows[names[0]])
        for j in range(n):
            w.writerow([rows[c][j] if isinstance(rows[c][j], str) else repr(float(rows[c][j])) for c in names])
    os.replace(tmp, path)
    return path
