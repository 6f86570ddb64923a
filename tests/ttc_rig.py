"""A tire-rig schedule written the way TTC / Calspan software lays out its text files.

Nothing here uses vehsim: the forces come from a small brush written for the tests (parabolic
pressure, one friction coefficient), the file from plain string formatting. A schedule is a time
series at ``RATE_HZ``: speed ramp and load application, warm-up, then per load a load step, a
settle, back-to-back longitudinal and lateral sweeps, and optionally combined-slip sweeps (slip
ratio ramps at held slip-angle steps) with transients between them; noise on every channel.
"""

import numpy as np

RATE_HZ = 50.0
CHANNELS = ("ET", "V", "N", "SA", "IA", "RL", "RE", "P", "FX", "FY", "FZ", "MX", "MZ", "NFX", "NFY", "RST", "TSTI",
            "TSTC", "TSTO", "AMBTMP", "SR", "SL")
SI = {"ET": "s", "V": "kph", "N": "rpm", "SA": "deg", "IA": "deg", "RL": "cm", "RE": "cm", "P": "kPa", "FX": "N",
      "FY": "N", "FZ": "N", "MX": "N-m", "MZ": "N-m", "NFX": "none", "NFY": "none", "RST": "degC", "TSTI": "degC",
      "TSTC": "degC", "TSTO": "degC", "AMBTMP": "degC", "SR": "none", "SL": "none"}
US = {**SI, "V": "mph", "RL": "in", "RE": "in", "P": "psi", "FX": "lb", "FY": "lb", "FZ": "lb", "MX": "ft-lb",
      "MZ": "ft-lb", "RST": "degF", "TSTI": "degF", "TSTC": "degF", "TSTO": "degF", "AMBTMP": "degF"}
#: file unit -> (factor, offset): file value = SI value * factor + offset
_TO_FILE = {"kph": (3.6, 0.0), "mph": (1 / 0.44704, 0.0), "cm": (100.0, 0.0), "in": (1 / 0.0254, 0.0),
            "kPa": (1e-3, 0.0), "psi": (1 / 6894.757293168, 0.0), "N": (1.0, 0.0), "lb": (1 / 4.4482216152605, 0.0),
            "N-m": (1.0, 0.0), "ft-lb": (1 / 1.3558179483314, 0.0), "degC": (1.0, 0.0), "degF": (1.8, 32.0)}

BRUSH = {"mu": 0.42, "cx": 9.0, "cy": 7.0}      # friction, slip stiffnesses per load [1/1]


def brush(s, alpha_rad, Fz, mu=BRUSH["mu"], cx=BRUSH["cx"], cy=BRUSH["cy"]):
    """Combined-slip brush, parabolic pressure, one friction coefficient, slips sigma_x = s and
    sigma_y = tan(alpha) (simpler than vehsim's theoretical slips on purpose: the tests compare
    imports, not models); vehsim signs: Fx > 0 for s > 0, Fy < 0 for alpha > 0."""
    sx, sy = s, np.tan(alpha_rad)
    psi = np.minimum(np.hypot(cx * sx, cy * sy) / (3 * mu), 1.0)
    beta = np.arctan2(sy, sx)
    sliding = mu * Fz * psi**2 * (3 - 2 * psi)
    Fx = np.cos(beta) * sliding + cx * Fz * sx * (1 - psi)**2
    Fy = -np.sin(beta) * sliding - cy * Fz * sy * (1 - psi)**2
    return Fx, Fy


def _ramp(a, b, n):
    return np.linspace(a, b, n, endpoint=False)


def _triangle(peak, n):
    """0 -> -peak -> +peak -> 0 in n rows (a rig's slip sweep)."""
    k = n // 4
    return np.r_[_ramp(0, -peak, k), _ramp(-peak, peak, 2 * k), _ramp(peak, 0, n - 3 * k)]


def schedule(loads=(1500.0, 3000.0, 4500.0), combined_steps_deg=(), speed_mps=40 / 3.6, camber_deg=0.0,
             pressure_Pa=82.7e3, seed=0, sweep_rows=120):
    """Rows of a rig run, SI and vehsim signs, and the true sweeps ``[(kind, start, stop, load, held_angle)]``."""
    rng = np.random.default_rng(seed)
    parts = []           # (label, n, V, Fz, SA_deg, s)
    truth = []
    n0 = 40
    parts.append(("standstill", 5, np.zeros(5), np.full(5, 0.0), np.zeros(5), np.zeros(5)))
    parts.append(("speed up", n0, _ramp(0.1 * speed_mps, speed_mps, n0), _ramp(100.0, loads[0], n0), np.zeros(n0),
                  np.zeros(n0)))
    parts.append(("warm-up", 60, np.full(60, speed_mps), np.full(60, loads[0]), np.zeros(60), np.zeros(60)))
    previous = loads[0]
    for j, load in enumerate(loads):
        if j:
            parts.append(("load step", 25, np.full(25, speed_mps), _ramp(previous, load, 25), np.zeros(25), np.zeros(25)))
        parts.append(("settle", 15, np.full(15, speed_mps), np.full(15, load), np.zeros(15), np.zeros(15)))
        m = sweep_rows
        parts.append(("longitudinal", m, np.full(m, speed_mps), np.full(m, load), np.zeros(m), _triangle(0.3, m)))
        parts.append(("lateral", m, np.full(m, speed_mps), np.full(m, load), _triangle(8.0, m), np.zeros(m)))
        angle = 0.0
        for step in combined_steps_deg:
            k = 8           # transient: slip angle steps while the slip ratio kicks
            parts.append(("transient", k, np.full(k, speed_mps), np.full(k, load), _ramp(angle, step, k),
                          0.05 * np.sin(np.linspace(0, np.pi, k))))
            parts.append(("hold", 10, np.full(10, speed_mps), np.full(10, load), np.full(10, step), np.zeros(10)))
            parts.append(("combined", m, np.full(m, speed_mps), np.full(m, load), np.full(m, step), _triangle(0.25, m)))
            angle = step
        if combined_steps_deg:
            parts.append(("transient", 8, np.full(8, speed_mps), np.full(8, load), _ramp(angle, 0, 8), np.zeros(8)))
        previous = load
    start = 0
    for label, k, *_ in parts:
        if label in ("longitudinal", "lateral", "combined"):
            truth.append((label, start, start + k))
        start += k
    V, Fz, SA, s = (np.concatenate([p[i] for p in parts]) for i in (2, 3, 4, 5))
    n = len(V)
    V = V + rng.normal(0, 0.02, n) * (V > 0)
    Fz = Fz + rng.normal(0, 15.0, n)
    SA = SA + rng.normal(0, 0.02, n)
    s = s + rng.normal(0, 5e-4, n)
    Fx, Fy = brush(s, np.deg2rad(SA), np.maximum(Fz, 0.0))
    Fx, Fy = Fx + rng.normal(0, 8.0, n), Fy + rng.normal(0, 8.0, n)
    t = np.arange(n) / RATE_HZ
    temp = 20 + 15 * (1 - np.exp(-t / 20))
    rows = {"time_s": t, "vx_mps": V, "Fz_N": Fz, "slip_angle_deg": SA, "slip_ratio": s, "Fx_N": Fx, "Fy_N": Fy,
            "camber_deg": np.full(n, camber_deg) + rng.normal(0, 0.01, n),
            "pressure_Pa": np.full(n, pressure_Pa) + rng.normal(0, 150.0, n), "tread_temp_degC": temp,
            "ambient_temp_degC": np.full(n, 21.0), "road_temp_degC": temp - 5}
    return rows, truth


def kappa(s):
    """Eq. (4.3) practical slip -> SAE slip ratio kappa (traction: s / (1 - s))."""
    return np.where(s > 0, s / (1.0 - np.where(s > 0, s, 0.0)), s)


def ttc_channels(rows, units=SI, order=CHANNELS) -> dict:
    """The TTC channels of ``rows`` (SI, vehsim signs) in SAE J670 signs and ``units``, in ``order``."""
    r = rows
    n = len(r["vx_mps"])
    re_m, rl_m = 0.31, 0.30 - 2e-6 * r["Fz_N"]
    si = {"ET": r["time_s"], "V": r["vx_mps"], "N": r["vx_mps"] * (1 + kappa(r["slip_ratio"])) / re_m * 60 / (2 * np.pi),
          "SA": -r["slip_angle_deg"], "IA": r["camber_deg"], "RL": rl_m, "RE": np.full(n, re_m), "P": r["pressure_Pa"],
          "FX": r["Fx_N"], "FY": -r["Fy_N"], "FZ": -r["Fz_N"], "MX": 0.01 * r["Fy_N"], "MZ": 0.02 * r["Fy_N"],
          "NFX": r["Fx_N"] / np.maximum(r["Fz_N"], 1.0), "NFY": -r["Fy_N"] / np.maximum(r["Fz_N"], 1.0),
          "RST": r["road_temp_degC"], "TSTI": r["tread_temp_degC"] + 1, "TSTC": r["tread_temp_degC"],
          "TSTO": r["tread_temp_degC"] - 1, "AMBTMP": r["ambient_temp_degC"], "SR": kappa(r["slip_ratio"]) * 0.97,
          "SL": kappa(r["slip_ratio"])}
    values = {}
    for name in order:
        factor, offset = _TO_FILE.get(units[name], (1.0, 0.0))
        values[name] = si[name] * factor + offset
    return values


def write_ttc(path, rows, units=SI, digits=6, title="Run 42: cornering / drive-brake / combined, TTC layout",
              order=CHANNELS):
    """Write ``rows`` (SI, vehsim signs) as a TTC text file in SAE J670 signs and ``units``."""
    values = ttc_channels(rows, units, order)
    lines = [title, "\t".join(order), "\t".join(units[c] for c in order)]
    lines += ["\t".join(f"{v:.{digits}g}" for v in row) for row in zip(*[values[c] for c in order])]
    path.write_text("\n".join(lines) + "\n")
    return path
