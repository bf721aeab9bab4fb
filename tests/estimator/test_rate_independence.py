"""Sample-rate independence of the conditioning stage (issue 13: windows and time constants
in seconds, 50, 100 and 200 Hz alike).

The same manoeuvre (a steer sine sweep 0.2-2 Hz at 100 km/h, the simulator's named
``sine-sweep``) is simulated at 50, 100 and 200 Hz output; the conditioned accelerations
are scored against the simulator's ``true_ax`` / ``true_ay`` (never against the filter's own
equations). A window counted in samples doubles its lag at 50 Hz (0.09 s instead of 0.045 s
for the old 10-sample average) and shows as a larger error at 50 Hz.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tireforce.conditioning import Conditioner
from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.params import load_vehicle
from tireforce.simulator import get_scenario, simulate
from tireforce.types import FLAG_BITS

RATES = (50.0, 100.0, 200.0)
DURATION = 10.0  # s


@pytest.fixture(scope="module")
def runs():
    sc = get_scenario("sine-sweep")
    veh = load_vehicle()
    out = {}
    for rate in RATES:
        df = simulate(replace(sc, output_rate=rate), vehicle=veh, seed=3, duration=DURATION).data
        cond = Conditioner(veh).run(df[[c for c in df.columns if c in ESTIMATOR_INPUTS]])
        out[rate] = (df, cond)
    return out


def _rmse(df, cond, col):
    keep = df["t"].to_numpy() >= 1.0  # after the warm-up
    e = (cond[col] - df[f"true_{col}"]).to_numpy()[keep]
    return float(np.sqrt(np.mean(e**2)))


def test_filtered_lateral_acceleration_rate_independent(runs):
    # a_y carries the manoeuvre; a_x at constant speed is sensor noise alone, which a window
    # of the same seconds averages over half the samples at 50 Hz (sqrt(2) more noise: the
    # information the slower stream lacks, not a rate dependence of the filter)
    rmse = {rate: _rmse(*runs[rate], "ay") for rate in RATES}
    # the same filter in seconds at every rate: within 10 % of the 100 Hz error (issue 13's
    # goal); measured 50/100 = 0.88, 200/100 = 1.05 (the 10-sample window gave 1.86, 0.71)
    assert rmse[50.0] <= 1.1 * rmse[100.0], rmse
    assert rmse[200.0] <= 1.1 * rmse[100.0], rmse


def test_warm_up_lasts_the_same_time(runs):
    for rate in RATES:
        df, cond = runs[rate]
        warm = (cond["flags"].to_numpy() & FLAG_BITS["warming_up"]) != 0
        t = df["t"].to_numpy()
        assert warm[t < 0.5 - 1e-9].all() and not warm[t >= 0.5 - 1e-9].any(), rate


def test_batch_equals_step_at_50_hz_with_jitter(runs):
    df, _ = runs[50.0]
    df = df[[c for c in df.columns if c in ESTIMATOR_INPUTS]].iloc[:300].copy()
    rng = np.random.default_rng(0)
    df["t"] = df["t"] + rng.uniform(0.0, 0.004, len(df))  # CAN jitter on a 20 ms cycle
    c = Conditioner()
    batch = c.run(df)
    c.reset()
    rows = [c.step(r) for r in df.to_dict("records")]
    for col in ("ax", "ay", "yaw_acceleration", "u", "v"):
        stream = np.array([getattr(s, col) for s in rows])
        np.testing.assert_allclose(stream, batch[col].to_numpy(), rtol=0, atol=1e-9)
    assert [s.flags for s in rows] == batch["flags"].tolist()
