"""The rig diagnosis's tests keep their level under correlated rig noise (issue 14, item 6).

Noise made here: white noise plus a slow oscillation of random phase and period 30-60 samples in
every sweep of 60 (the rig of benchmarks/calibration). Under that noise the residual-structure
F-test and the held-out test of a candidate must reject at about their nominal level, and a real
effect must still be seen. Seeded replicates; each figure is checked with a wide margin.
"""

import numpy as np
import pytest

from vehsim.analysis.diagnosis import blocks_of_sweeps, held_out_score_t, paired_gain_t
from vehsim.analysis.noise import correlation_length, projection_inflation
from vehsim.analysis.residuals import residual_structure
from vehsim.measurements.schema import validate_columns

N, SWEEPS = 60, 6


def rig_noise(rng, white=1.0, slow=0.5):
    i = np.arange(N)
    return np.concatenate([white * rng.standard_normal(N)
                           + slow * np.sin(2 * np.pi * i / rng.uniform(30, 60) + rng.uniform(0, 2 * np.pi))
                           for _ in range(SWEEPS)])


SWEEP_IDS = np.repeat(np.arange(SWEEPS), N)


@pytest.fixture(scope="module")
def rig():
    """Three longitudinal and three lateral sweeps (loads 2/4/6 kN), forces zero: only the layout."""
    u = np.linspace(-1, 1, N)
    cols = {k: [] for k in ("test", "tire", "snow", "snow_depth_m", "vx_mps", "Fz_N", "slip_ratio",
                            "slip_angle_deg", "Fx_N", "Fy_N", "sweep")}
    for k in range(SWEEPS):
        test = "longitudinal" if k < 3 else "lateral"
        for name, v in (("test", [test] * N), ("tire", ["nordic"] * N), ("snow", ["D7"] * N),
                        ("snow_depth_m", np.full(N, 0.025)), ("vx_mps", np.full(N, 8.33)),
                        ("Fz_N", np.full(N, 2000.0 * (1 + k % 3))),
                        ("slip_ratio", 0.8 * np.sign(u) * u**2 if k < 3 else np.zeros(N)),
                        ("slip_angle_deg", np.zeros(N) if k < 3 else 20.0 * u),
                        ("Fx_N", np.zeros(N)), ("Fy_N", np.zeros(N)), ("sweep", np.full(N, k))):
            cols[name].append(np.asarray(v))
    return validate_columns({k: np.concatenate(v) for k, v in cols.items()}, "test rig")


def test_correlation_length_of_white_noise_and_of_an_oscillation():
    rng = np.random.default_rng(0)
    white = rng.standard_normal(SWEEPS * N)
    assert correlation_length(white, SWEEP_IDS) <= 31               # no lag stands out: any, up to half a sweep
    i = np.arange(N)
    wave = np.concatenate([np.sin(2 * np.pi * i / 40.0 + ph) for ph in rng.uniform(0, 6.3, SWEEPS)])
    assert 7 <= correlation_length(wave, SWEEP_IDS) <= 14            # a quarter period, 10 samples
    # a smooth direction gathers far more of an oscillation than of white noise
    smooth = np.tile(np.linspace(-1, 1, N) ** 3, SWEEPS)
    assert projection_inflation(wave + 0.1 * white, smooth, SWEEP_IDS) > 3.0
    assert projection_inflation(white, smooth, SWEEP_IDS) < 1.5


def test_structure_test_keeps_its_level_under_a_rig_oscillation(rig):
    rng = np.random.default_rng(1)
    p_min = np.array([min(v["p_value"] for v in residual_structure(rig, rig_noise(rng))["variables"])
                      for _ in range(100)])
    # 6 variables tested, alpha 1e-3: p below 1e-3 in a few % of the noise files at most (the iid
    # F-test: 11 %; before, p < 3e-3 in 11 of 39 calibration controls)
    assert np.mean(p_min < 1e-3) < 0.06
    # and a real structure along slip (the same in every sweep, RMS 0.9 of the noise's) is found
    bias = 3.0 * np.tile(np.linspace(-1, 1, N) ** 2 - 1 / 3, SWEEPS)
    found = [residual_structure(rig, rig_noise(rng) + bias)["structured"] for _ in range(20)]
    assert np.mean(found) > 0.8


def test_held_out_score_test_has_its_level_and_more_power_than_the_squared_gain():
    rng = np.random.default_rng(2)
    shape = np.tile(np.sin(np.linspace(0, np.pi, N)), SWEEPS)
    null_t, alt_t, gain_t = [], [], []
    for _ in range(200):
        e_b = rig_noise(rng)
        # a candidate's held-out change comes from the other folds: independent of this noise
        delta = rng.standard_normal() * 0.3 * shape + 0.1 * rig_noise(rng)
        t, crit = held_out_score_t(e_b, e_b - delta, SWEEP_IDS)
        null_t.append(t > crit)
        e_b = rig_noise(rng) + 0.35 * shape                          # the base misses an effect
        delta = 0.35 * shape + 0.1 * rig_noise(rng)                  # the candidate predicts it
        t, crit = held_out_score_t(e_b, e_b - delta, SWEEP_IDS)
        alt_t.append(t > crit)
        blocks = blocks_of_sweeps(SWEEP_IDS, 10)
        gain_t.append(paired_gain_t(e_b, e_b - delta, blocks) > 1.67)
    assert np.mean(null_t) < 0.09                                    # nominal 5 %
    assert np.mean(alt_t) > np.mean(gain_t) + 0.1


def test_noise_floor_includes_the_slow_rig_oscillation(rig):
    # white noise of 1 and an oscillation of amplitude 1 (variance 0.5) in both force channels: a
    # perfect model's error has RMS sqrt(1.5); second differences alone see about the white noise.
    # The oscillation is measured on Fy of the slip-ratio sweeps (zero slip angle: no lateral force
    # but a constant), so a smooth model error in the compared force does not enter it
    from vehsim.analysis.noise import white_noise_level
    from vehsim.analysis.residuals import rig_noise_floor
    rng = np.random.default_rng(3)
    lon = rig["test"] == "longitudinal"
    error = 2.0 * np.tanh(5 * rig["slip_ratio"] + rig["slip_angle_deg"] / 4) * rig["Fz_N"] / 4000.0
    floor, white, with_error, white_only = [], [], [], []
    for _ in range(30):
        columns = {k: rig[k] for k in rig.columns}
        columns["Fy_N"] = np.where(lon, 150.0 + rig_noise(rng, white=1.0, slow=1.0), 0.0)   # 150 N conicity
        data = validate_columns(columns, "test rig")
        e = rig_noise(rng, white=1.0, slow=1.0)                 # the compared force's residual
        truth = np.sqrt(np.mean(e**2))
        floor.append(rig_noise_floor(data, e) / truth)
        white.append(white_noise_level(e, SWEEP_IDS) / truth)
        with_error.append(rig_noise_floor(data, e + error) / truth)
        # white noise alone in both channels: the floor is the white noise's
        columns["Fy_N"] = np.where(lon, rng.standard_normal(len(lon)), 0.0)
        e = rng.standard_normal(SWEEPS * N)
        white_only.append(rig_noise_floor(validate_columns(columns, "test rig"), e) / np.sqrt(np.mean(e**2)))
    assert 0.9 < np.mean(floor) < 1.1
    assert np.mean(white) < 0.87                 # what the floor left out before
    assert abs(np.mean(with_error) - np.mean(floor)) < 0.05
    assert 0.95 < np.mean(white_only) < 1.08     # the clip at 0 biases it up by a few %


def test_noise_floor_without_zero_slip_angle_sweeps_from_the_tires_symmetry(rig):
    # only slip-angle sweeps (6 of 60 samples, 2/4/6 kN): no channel whose true force is zero. A tire
    # made here (Fy odd in alpha plus a 150 N conicity, Fx even; both follow a recorded load that
    # oscillates by 2 %) with white noise of 40 N and an oscillation of amplitude 40 N in both
    # channels: the even part of Fy and the odd part of Fx at mirrored angles are noise alone
    from vehsim.analysis.noise import white_noise_level
    from vehsim.analysis.residuals import rig_noise_floor
    rng = np.random.default_rng(5)
    i = np.arange(N)
    alpha = np.deg2rad(rig["slip_angle_deg"][-N:])
    floor, white, white_only = [], [], []
    for _ in range(30):
        columns = {k: rig[k] for k in rig.columns}
        load = np.concatenate([2000.0 * (1 + k % 3) * (1 + 0.02 * np.sin(2 * np.pi * i / 23 + rng.uniform(0, 6.3)))
                               for k in range(SWEEPS)])
        a = np.tile(alpha, SWEEPS)
        columns.update(test=np.array(["lateral"] * SWEEPS * N), slip_ratio=np.zeros(SWEEPS * N),
                       slip_angle_deg=np.rad2deg(a), Fz_N=load)
        clean_y = -0.5 * load * np.tanh(8 * a) + 150.0
        clean_x = -0.02 * load - 0.3 * load * a**2
        ex, ey = 40.0 * rig_noise(rng, white=1.0, slow=1.0), 40.0 * rig_noise(rng, white=1.0, slow=1.0)
        data = validate_columns(dict(columns, Fx_N=clean_x + ex, Fy_N=clean_y + ey), "test rig")
        truth = np.sqrt(np.mean(ey**2))                    # a perfect model's error in the compared Fy
        floor.append(rig_noise_floor(data, ey) / truth)
        white.append(white_noise_level(ey, SWEEP_IDS) / truth)
        wx, wy = 40.0 * rng.standard_normal((2, SWEEPS * N))
        data = validate_columns(dict(columns, Fx_N=clean_x + wx, Fy_N=clean_y + wy), "test rig")
        white_only.append(rig_noise_floor(data, wy) / np.sqrt(np.mean(wy**2)))
    # measured: 0.983 +- 0.054 (white alone 0.820); white noise only 1.014 +- 0.032
    assert 0.9 < np.mean(floor) < 1.1 and np.std(floor) < 0.1
    assert np.mean(white) < 0.87
    assert 0.95 < np.mean(white_only) < 1.08
