"""Test helper: a vehicle test with its inputs and measurements perturbed in their last bits."""

from __future__ import annotations

import dataclasses

import numpy as np


def perturbed(test, seed):
    """``test`` with every input and measured value times (1 + 1e-9 e), e standard normal (time kept):
    a verdict or a sensitivity that depends on the last bits of its inputs changes under it."""
    from vehsim.measurements.vehicle import (
        VehicleMeasurements,  # lazy: collected before vehsim is needed
    )
    rng = np.random.default_rng(seed)
    cols = {k: (np.asarray(v, float) * (1 + 1e-9 * rng.standard_normal(len(v))) if k != "time_s" else v)
            for k, v in test.data.columns.items()}
    torque = None if test.torque is None else test.torque * (1 + 1e-9 * rng.standard_normal(test.torque.shape))
    return dataclasses.replace(test, data=VehicleMeasurements(cols, test.data.source), torque=torque)


def first_seconds(test, seconds):
    """The first ``seconds`` of a vehicle test (its inputs, measurements and torques cut alike)."""
    from vehsim.measurements.vehicle import VehicleMeasurements  # lazy: collected before vehsim is needed
    n = int(np.sum(test.time <= seconds))
    cols = {k: np.asarray(v)[:n] for k, v in test.data.columns.items()}
    torque = None if test.torque is None else test.torque[:, :n]
    return dataclasses.replace(test, data=VehicleMeasurements(cols, test.data.source), torque=torque)
