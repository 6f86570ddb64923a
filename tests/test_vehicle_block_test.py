"""The vehicle diagnosis's block test for uneven gains and its plausibility standard errors (issue 14).

Data made here: per-block log MSE ratios of chosen shapes, null draws of heterogeneous scale, and
autocorrelated residuals of a known AR(1) law, none from vehsim's replays.
"""

import itertools

import numpy as np
import pytest

from vehsim.analysis.verdict import BLOCK_Z_CRIT, MARGIN, block_gain_z, block_ratio_z, log_ratio_t, sign_flip_p

CLEAR = BLOCK_Z_CRIT * (1 + MARGIN)          # above: a clear pass
FAIL = BLOCK_Z_CRIT / (1 + MARGIN)           # below: a clear fail


def _held(log_ratios, n=40, seed=0):
    """Held-out errors of a base and a candidate whose per-block MSE ratio is exactly ``exp(x_b)``."""
    rng = np.random.default_rng(seed)
    blocks = np.repeat(np.arange(len(log_ratios)), n)
    e = rng.standard_normal(blocks.size)
    for b in range(len(log_ratios)):                  # unit MSE in every block of the candidate
        e[blocks == b] /= np.sqrt(np.mean(e[blocks == b] ** 2))
    return e * np.exp(0.5 * np.asarray(log_ratios))[blocks], e, blocks


def test_sign_flip_p_counts_every_sign_vector():
    rng = np.random.default_rng(2)
    for size in (1, 4, 9):
        x = rng.standard_normal(size) * rng.exponential(size=size)
        x[0] = 0.0                                    # a tie: flips of it give the same sum
        brute = np.mean([np.dot(s, np.abs(x)) >= x.sum() - 1e-12 for s in itertools.product((1, -1), repeat=size)])
        assert sign_flip_p(x) == pytest.approx(brute, abs=1e-15)
    assert sign_flip_p(np.ones(6)) == 1 / 64 and sign_flip_p(np.zeros(6)) == 1.0


def test_uneven_gain_is_clear_where_the_t_is_capped():
    """A gain seen only in some manoeuvre phases: the 15 blocks of snow-snow at 50 % on the held-base
    calibration's A-snow_snow-50-s1 (the figures recorded by benchmarks/vehicle_calibration.py): two
    locked-sliding blocks at log ratio 5.8-5.9, the steering and braking blocks at 0.14-0.80, five
    blocks where the effect changes nothing (|x| <= 0.0012). The log-ratio t is 1.98, inside its band
    around t_0.95(14) = 1.76 (up to 2.11), whatever the effect's size (x 5 leaves it unchanged); the
    block z is 2.92, clear of its band (up to 1.97)."""
    x = np.array([-0.0005, 0.4497, 0.6128, -0.0012, 0.2326, 0.1367, -0.0001, 0.498, 0.8029, 0.0, 5.831, 5.8831,
                  0.0, 0.2597, 0.5041])
    for scale in (1.0, 5.0):
        a, b, blocks = _held(scale * x)
        assert log_ratio_t(a, b, blocks) < 2.11
        assert block_gain_z(a, b, blocks) > 1.4 * CLEAR


def test_one_blocks_gain_is_not_enough():
    """A gain in one block only (a fluke of one stretch of one run), the rest noise: a clear fail."""
    rng = np.random.default_rng(4)
    for seed in range(5):
        x = np.r_[5.8, 0.02 * np.random.default_rng(seed).standard_normal(14)]
        a, b, blocks = _held(x, seed=int(rng.integers(1000)))
        assert block_gain_z(a, b, blocks) < FAIL


def test_few_even_blocks_pass_on_the_t():
    """Six blocks that all gain about the same (the suite's small set has 6): the sign-flip test
    alone cannot go below p = 1/64 (z 1.86 after the factor 2, inside the band); the t carries it."""
    x = np.array([1.3, 1.5, 1.4, 1.2, 1.6, 1.45])
    a, b, blocks = _held(x)
    assert block_gain_z(a, b, blocks) > 1.4 * CLEAR


def test_level_holds_under_a_null_of_uneven_block_scatter():
    """Null: every block's log ratio symmetric about 0, scales spread over two decades (blocks of
    very different information). The combined test passes at most its 5 % (+ 3 SE of 800 draws);
    the clear passes (beyond the band) are rarer still (measured 2.6 % and 1.5 % of 4000 draws)."""
    rng = np.random.default_rng(7)
    z = []
    for _ in range(800):
        x = rng.standard_normal(15) * np.exp(1.5 * rng.standard_normal(15))
        a, b, blocks = _held(x, n=4, seed=int(rng.integers(1 << 30)))
        z.append(block_gain_z(a, b, blocks))
    z = np.array(z)
    assert np.mean(z > BLOCK_Z_CRIT) < 0.05 + 3 * np.sqrt(0.05 * 0.95 / z.size)
    assert np.mean(z > CLEAR) < 0.03


def test_vehicle_plausibility_standard_errors_carry_the_residuals_correlation():
    """The SE that judges plausibility (the rig's correction, ``correlated_stderr``, per run and
    signal) on residuals made here: AR(1) with rho = 0.8 along each series inflates the SE of a
    parameter that moves a series as a whole by sqrt((1 + rho) / (1 - rho)) = 3 (less the edge of
    finite series and the lag cut-off); white residuals leave it ~1."""
    from types import SimpleNamespace

    from vehsim.analysis.vehicle_diagnosis import correlated_vehicle_stderr
    rng = np.random.default_rng(11)
    n_series, m = 8, 150
    series = np.repeat(np.arange(n_series), m)
    jac = np.column_stack([np.ones(series.size), np.tile(np.linspace(-1, 1, m), n_series)])

    def ar1(rho):
        out = np.empty(series.size)
        for s in range(n_series):
            e = rng.standard_normal(m)
            for k in range(1, m):
                e[k] = rho * e[k - 1] + np.sqrt(1 - rho**2) * e[k]
            out[s * m:(s + 1) * m] = e
        return out

    params = {"e.level": 1.0, "e.slope": 0.5}
    se = {"e.level": 0.01, "e.slope": 0.02}
    ratio = {}
    for rho in (0.0, 0.8):
        fit = SimpleNamespace(params=params, stderr=se, residual=ar1(rho))
        out = correlated_vehicle_stderr(fit, jac, series)
        ratio[rho] = out["e.level"] / se["e.level"]
    assert 1.0 <= ratio[0.0] < 1.15
    assert 2.4 < ratio[0.8] < 3.3
    # without a Jacobian the fit's own SEs are kept
    assert correlated_vehicle_stderr(SimpleNamespace(params=params, stderr=se, residual=ar1(0.8)), None,
                                     series) == se


def _ar1_runs(rng, n_runs, n_blocks, rho, spread=1.5):
    """Per-block values made here: a Gaussian AR(1) series (lag-1 correlation ``rho``) in each run,
    every block times its own scale ``exp(spread N(0, 1))``."""
    out = []
    for _ in range(n_runs):
        e = rng.standard_normal(n_blocks)
        for k in range(1, n_blocks):
            e[k] = rho * e[k - 1] + np.sqrt(1 - rho**2) * e[k]
        out.append(np.exp(spread * rng.standard_normal(n_blocks)) * e)
    return np.concatenate(out), np.repeat(np.arange(n_runs), n_blocks)


def test_block_correlation_recovers_an_ar1_law_whatever_the_blocks_scales():
    """Neighbouring blocks of a run on the same side of the median: ``P = 1/2 + arcsin(rho) / pi`` for
    a Gaussian AR(1) law, read back from the signs, so blocks whose scales differ by decades count
    alike. 7 runs of 30 blocks (measured over 30 draws: median 0.73 at rho = 0.8, 0.28 at 0.3, 0 for
    independent blocks, whose 95th percentile is 0.12); centring at the sample median reads a little
    low."""
    from vehsim.analysis.verdict import block_correlation
    rng = np.random.default_rng(5)
    for rho, low, high in ((0.8, 0.6, 0.85), (0.3, 0.15, 0.4), (0.0, 0.0, 0.1)):
        est = [block_correlation(*_ar1_runs(rng, 7, 30, rho)) for _ in range(15)]
        assert low <= np.median(est) < high, est
    # only neighbours within a run count: two runs each on one side of the median, alternating inside
    x = np.array([1.0, 1.2, 1.1, 1.3, -1.0, -1.2, -1.1, -1.3])
    assert block_correlation(x, np.repeat([0, 1], 4)) == pytest.approx(0.95)
    assert block_correlation(x, np.arange(8)) == 0.0
    # blocks where the models agree to rounding sit at the median, whatever the rounding's sign
    x = np.array([0.0, 1e-15, -1e-15, 0.0, 0.3, 0.5, 0.0, -2e-15, 0.4])
    runs = np.repeat(np.arange(3), 3)
    assert block_correlation(x, runs) == block_correlation(np.where(np.abs(x) < 1e-12, -x + 1e-16, x), runs)


def test_block_inflation_is_the_variance_of_a_sum_of_ar1_blocks():
    """``f = 1' Sigma 1 / B`` with ``Sigma_ij = rho^|i - j|`` within a run and 0 across runs."""
    from scipy.linalg import block_diag, toeplitz

    from vehsim.analysis.verdict import block_inflation
    for rho in (0.0, 0.3, 0.8):
        sizes = (3, 6, 1)
        sigma = block_diag(*[toeplitz(rho ** np.arange(n)) for n in sizes])
        runs = np.repeat(np.arange(len(sizes)), sizes)
        assert block_inflation(rho, runs) == pytest.approx(sigma.sum() / runs.size, rel=1e-12)
    assert block_inflation(0.5, np.arange(5)) == 1.0              # every block its own run


def test_correlated_blocks_are_not_counted_as_independent_evidence():
    """Five runs of six blocks, each run one slow drift (a ramp from 0.3 to 2, four up and one down):
    as 30 independent blocks the gain is clear (z 2.45), as five drifts it is not (neighbours lie on
    one side of the median along every run, rho read as 0.88, f = 4.7: z 0.76)."""
    ramp = np.linspace(0.3, 2.0, 6)
    x = np.concatenate([s * ramp * (1 + 0.1 * k) for k, s in enumerate((1, 1, 1, 1, -1))])
    runs = np.repeat(np.arange(5), 6)
    assert block_ratio_z(x) > 1.2 * CLEAR
    assert block_ratio_z(x, runs) < FAIL / 1.5


def test_independent_blocks_keep_the_independent_rule():
    """When neighbours are no more often on one side of the median than chance the rule is the
    independent one exactly; on independent draws (5 runs of 3 blocks, as the calibration's sets,
    and 4 runs of 6, as the shipped set) the runs never raise the z, and the decision (pass, band,
    fail) is the same in at least 90 % of draws (measured: 98 % in both; the z is identical in 80 %)."""
    rng = np.random.default_rng(13)
    x = np.array([0.4, -0.1, 0.5, -0.2, 0.3, 0.6, 0.2, 0.5, -0.3])       # alternating about the median
    runs = np.repeat(np.arange(3), 3)
    assert block_ratio_z(x, runs) == block_ratio_z(x)

    def decision(z):
        return 1 if z > CLEAR else (-1 if z < FAIL else 0)

    for shape in ((5, 3), (4, 6)):
        same = 0
        for _ in range(300):
            x, runs = _ar1_runs(rng, *shape, 0.0)
            old, new = block_ratio_z(x), block_ratio_z(x, runs)
            assert new <= max(old, 0.0) + 1e-12
            same += decision(old) == decision(new)
        assert same >= 0.9 * 300


def test_the_calibrations_uneven_gain_stays_clear_with_its_runs():
    """The held-base calibration's A-snow_snow-50-s1 (5 runs of 3 blocks: before the manoeuvre, then
    two manoeuvre blocks): the block before each manoeuvre gains nothing, so neighbours agree about
    the median only a little more often than chance (6 of 10 pairs: rho read as 0.31, f = 1.48) and
    the z, 2.92 as independent blocks, is 2.30: still clear of the band (up to 1.97)."""
    x = np.array([-0.0005, 0.4497, 0.6128, -0.0012, 0.2326, 0.1367, -0.0001, 0.498, 0.8029, 0.0, 5.831, 5.8831,
                  0.0, 0.2597, 0.5041])
    assert block_ratio_z(x, np.repeat(np.arange(5), 3)) > 1.1 * CLEAR
