"""The tire's torque lag stepped for a torque linear between its samples (issue 13: 50 Hz).

With hub torques the tire takes a torque change through a first-order lag of about 10 ms
(:func:`tireforce.observers.wheel_spin.lag_step`), of the order of a sample. Held between
samples, the torque made the lag's phase depend on the sample rate. Checked by hand against
the lag's closed form, and against the simulator's ``fx_*`` truth at 50 and 100 Hz.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import ForceObserver
from tireforce.observers.wheel_spin import lag_step
from tireforce.simulator import get_scenario, simulate

from ._helpers import forces_of


def _ramp_response(t, tau, slope):
    """y' = (s t - y) / tau from y(0) = 0: y = s (t - tau (1 - e^(-t/tau)))."""
    return slope * (t - tau * (1.0 - math.exp(-t / tau)))


@pytest.mark.parametrize("dt", [0.005, 0.01, 0.02])
def test_lag_step_follows_a_ramp_exactly_at_any_rate(dt):
    tau, slope = 0.01, 1000.0  # [s], [N/s]
    y, t = 0.0, 0.0
    for _ in range(int(round(0.1 / dt))):
        y = lag_step(y, slope * t, slope * (t + dt), dt, tau)
        t += dt
    assert y == pytest.approx(_ramp_response(t, tau, slope), rel=1e-12)


def test_lag_step_of_a_held_input_is_the_exponential():
    # f constant: y = f + (y0 - f) e^(-dt/tau); 100 - 60 e^-2 = 100 - 60 x 0.1353353 = 91.87988
    assert lag_step(40.0, 100.0, 100.0, 0.02, 0.01) == pytest.approx(91.87988, abs=1e-5)


def _fx_rmse(rate):
    sc = replace(get_scenario("brake-in-turn"), output_rate=rate)
    df = simulate(sc, seed=3, duration=12.0).data
    obs = ForceObserver()
    obs.reset()
    fx = obs.run_arrays({c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df})["fx"]
    return np.sqrt(np.mean((fx - forces_of(df, "fx")) ** 2, axis=0))


def test_front_fx_at_50_hz_no_worse_than_at_100_hz():
    # braking in a turn with hub torques (Table 4 car, seed 3); measured 2026-12-20: front
    # RMSE 50.0 / 50.7 N at 50 Hz, 57.5 / 60.2 N at 100 Hz (the torque held between
    # samples: 67.6 / 67.6 N at 50 Hz, 59.2 / 60.7 N at 100 Hz)
    e50, e100 = _fx_rmse(50.0), _fx_rmse(100.0)
    assert np.all(e50[:2] <= 1.0 * e100[:2]), (e50, e100)
