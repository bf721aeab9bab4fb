"""The a_y noise-scale test after a manoeuvre: a clean run has no unit change.

A double lane change at 52 km/h, then a straight, at 50, 100 and 200 Hz (issue 15: the
reference noise of a_y, learnt while u r changed slowly through the lane change, carried
the manoeuvre's own change per sample, ~dt da_y/dt; on the straight the noise then
seemed to drop by g and a_y was named g for seconds, 5 s at 50 Hz). Truth: the
simulator's a_y is in m/s^2 throughout, so no row may carry the unit-change flag; a_y
switched to g on that straight is still named at 50 Hz (from the injection: flagged
within 1 s of the onset, to the end).
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.faults import guard_flags, resample
from tireforce.params.vehicle import GRAVITY
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

UNIT = FLAG_BITS["unit_change"]


@pytest.fixture(scope="module")
def lane_change_then_straight():
    """The validation run issue 15's false alarm was found on: the MF sedan, a double lane
    change at 52 km/h, 60 m straight, then a slow serpentine; its first 12 s (100 Hz)."""
    run = plant_mix("sedan-mf", "validation", 1, seed=0)[0]
    df = run.simulate().data
    df = df[df["t"] < df["t"].iloc[0] + 12.0].reset_index(drop=True)
    return df, run.plant.vehicle_file


@pytest.mark.parametrize("rate", [50.0, 100.0, 200.0])
def test_clean_lane_change_then_straight_raises_no_unit_flag(lane_change_then_straight, rate):
    df, vehicle = lane_change_then_straight
    df = resample(df, rate)
    assert np.abs(df["true_ay"]).max() > 1.5  # a manoeuvre, then (below) a straight
    assert np.abs(df["true_ay"].to_numpy()[-75:]).max() < 0.3
    _, flags, _, _ = guard_flags(df, vehicle)
    assert not np.any(flags & UNIT), df["t"].to_numpy()[(flags & UNIT) != 0][:5]


def test_ay_in_g_on_the_straight_after_it_is_still_named(lane_change_then_straight):
    df, vehicle = lane_change_then_straight
    df = resample(df, 50.0)
    t = df["t"].to_numpy()
    t0 = t[-1] - 1.5
    after = t >= t0
    df.loc[after, "ay"] = df.loc[after, "ay"] / GRAVITY
    _, flags, _, _ = guard_flags(df, vehicle)
    named = after & ((flags & UNIT) != 0)
    assert named.any()
    assert t[named][0] - t0 <= 1.0
    assert np.all((flags[t >= t[named][0]] & UNIT) != 0)
