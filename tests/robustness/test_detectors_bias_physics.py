"""The a_x bias-step detector on a plant that is not ours: clean driving is not a fault.

The CommonRoad multi-body model (:mod:`tireforce.simulator.foreign`) accelerates at
1.5 m/s^2 for 4 s while sweeping the steering (``cr-mb-accel-sweep-50``): a sustained
acceleration, with its wheel slip and pitch, is no sensor bias. Expectations come from
the injection, not from the detector's equations:

* clean (with the GPS speed ``u`` and without it, wheel speeds only): no ``bias_step``;
* a_x + 0.5 m/s^2 from 40 % of the file on (``FAULTS["ax_bias"]``): no ``bias_step``
  before the onset, every row flagged from 1 s after it (issue 15: a bias step flagged
  within 1 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.conditioning.conditioner import Conditioner
from tireforce.faults import FAULTS
from tireforce.sensors.detectors import FaultDetector
from tireforce.sensors.guard import CHANNELS
from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file
from tireforce.types import FLAG_BITS

BIAS = FLAG_BITS["bias_step"]


def _bias_rows(df):
    Z, T, present = Conditioner.sensor_arrays(df)
    pres = np.array([c in present for c in CHANNELS])
    ok = np.isfinite(Z) & pres
    flags = FaultDetector(vehicle=vehicle_file()).run(Z, T, ok, pres)
    return T, (flags & BIAS) != 0


@pytest.fixture(scope="module")
def sweep():
    run = next(r for r in FOREIGN_RUNS if r.name == "cr-mb-accel-sweep-50")
    return simulate_foreign(run, seed=5)


@pytest.mark.parametrize("with_u", [True, False])
def test_sustained_acceleration_is_not_a_bias_step(sweep, with_u):
    df = sweep if with_u else sweep.drop(columns=["u"])
    t = df["t"].to_numpy()
    accel = np.gradient(df["true_u"].to_numpy(), t)
    assert (accel > 1.2).sum() * 0.01 > 2.0  # the run does accelerate hard for seconds
    _, bias = _bias_rows(df)
    assert not bias.any()


@pytest.mark.parametrize("with_u", [True, False])
def test_injected_bias_is_flagged_within_a_second(sweep, with_u):
    df = sweep if with_u else sweep.drop(columns=["u"])
    faulted = FAULTS["ax_bias"].inject(df, np.random.default_rng(0)).data
    changed = faulted["ax"].to_numpy() != df["ax"].to_numpy()
    t = df["t"].to_numpy()
    t0 = t[np.argmax(changed)]  # the onset, from the injection itself
    T, bias = _bias_rows(faulted)
    assert not bias[T < t0].any()
    assert bias[T >= t0 + 1.0].all()
