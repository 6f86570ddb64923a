"""A batch car's body signals evaluated on first read, and their peak found near the peak only
(vehsim.vehicle.simulate.LazyBodySignals): the peak must be the full evaluation's, bit for bit."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vehsim.maneuvers import make_maneuver
from vehsim.vehicle.batch import simulate_batch
from vehsim.vehicle.simulate import LazyBodySignals

NAMES = ("vx", "vy", "yaw_rate")


class _Samples:
    """A right-hand side written for the test: the exact derivatives of the test's own trajectory, and
    how many samples it was asked for."""

    def __init__(self, dvy):
        self.dvy, self.asked = dvy, 0

    def derivatives_at(self, t, Y):
        self.asked += len(t)
        dy = np.zeros_like(Y)
        dy[1] = self.dvy(t)
        return dy, True


def _signals(t, vy, dvy):
    system = SimpleNamespace(layout=SimpleNamespace(index=NAMES.index), vehicle=SimpleNamespace(yaw_inertia_kgm2=1.0))
    states = {"vx": np.full_like(t, 10.0), "vy": vy(t), "yaw_rate": np.zeros_like(t)}   # ay = dvy
    rhs = _Samples(dvy)
    return LazyBodySignals(system, t, np.stack([states[n] for n in NAMES]), states, rhs), rhs


def test_peak_at_a_jump_of_the_derivative_is_the_exact_one():
    # dvy jumps just before a sample and decays within it: the central differences over that sample
    # see a fifth of the jump, so its estimate is far below the smooth peak's, but it is the peak
    t0, tau, jump = 0.2095, 0.004, 1.2
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)

    def dvy(t):
        return 1.2 * np.sin(np.pi * t / 2.0) + jump * np.where(t > t0, np.exp(-(t - t0) / tau), 0.0)

    def vy(t):
        return 2.4 / np.pi * (1.0 - np.cos(np.pi * t / 2.0)) + jump * tau * np.where(t > t0, 1.0 - np.exp(-(t - t0) / tau), 0.0)

    signals, rhs = _signals(t, vy, dvy)
    truth = float(np.max(np.abs(dvy(t))))
    assert truth > 1.4                                  # the jump's sample, not the sine's 1.2
    assert signals.peak_abs("ay") == truth


@pytest.mark.parametrize("e", [0.0, 1.0, -1.0])
def test_smooth_peak_needs_few_evaluations(e):
    t = np.arange(0.0, 10.0 + 1e-9, 0.01) * (1.0 + 1e-9 * e)

    def dvy(t):
        return 1.5 * np.sin(2.0 * np.pi * 0.7 * t) * np.exp(-0.1 * t)

    def vy(t):      # the integral of dvy, closed form
        w, a = 2.0 * np.pi * 0.7, 0.1
        return 1.5 * (w - np.exp(-a * t) * (a * np.sin(w * t) + w * np.cos(w * t))) / (a * a + w * w)

    signals, rhs = _signals(t, vy, dvy)
    assert signals.peak_abs("ay") == float(np.max(np.abs(dvy(t))))
    assert rhs.asked < t.size / 10                      # the point: not every sample
    assert np.array_equal(signals["ay"], dvy(t))         # reading the signal evaluates every sample


@pytest.mark.parametrize("name, e", [("sine-steer", 0.0), ("sine-steer", 1.0), ("step-steer", 0.0)])
def test_batch_metric_is_the_full_evaluations_peak(name, e):
    speeds = np.array([40.0, 55.0, 70.0]) * (1.0 + 1e-9 * e)
    runs = simulate_batch([make_maneuver(name, speed_kmh=v, duration_s=3.0) for v in speeds], tire="double",
                          contributions=False, engine="numba")
    for run in runs:
        assert isinstance(run.signals, LazyBodySignals)
        peak = run.metrics["peak_lateral_accel_mps2"]
        assert peak > 0.5
        assert peak == float(np.max(np.abs(run.signals["ay"])))
