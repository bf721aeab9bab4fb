"""A dead wheel-speed sensor during hard braking below the one-sample spin-down speed.

The wheel check (:func:`tireforce.sensors.detectors._wheels`) calls a wheel that drops
out of its band while the car brakes a lock, unless it got there faster than its brake
can spin it down: 1.25 T_b / I_w (the vehicle file's brake torque and spin inertia,
2604 rad/s^2 for Table 4). In one sample at 50 Hz that is 52 rad/s, 18.4 m/s of wheel
speed (9.2 m/s at 100 Hz): below it a sensor that reads 0 from one sample to the next
while the car brakes hard is, by this bound alone, as plausible as a wheel that locks.
Issue 15's goal (every corrupt row invalid within 0.1 s) is not met there: measured on
the brake-in-turn runs at 50 Hz, a wheel zeroed at 17.5-18 m/s while the car brakes at
3 m/s^2 or more is held back by the spike gate for 2 samples, then accepted as a lock
(6 of 8 corrupt rows valid, never ``wheel_speed_fault``). The vehicle file carries no
ABS or brake-pressure rate that would bound the lock-up tighter. Truth: the injected
rows (the simulator's wheel turns at the speed before the zeroing).
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import detect

from tireforce.sensors.guard import OMEGA
from tireforce.simulator import simulate
from tireforce.types import FLAG_BITS

BAD = FLAG_BITS["implausible_input"]
WHEEL = FLAG_BITS["wheel_speed_fault"]


@pytest.fixture(scope="module")
def braking_50hz():
    return simulate("brake-in-turn", seed=44, duration=12.0).data.iloc[::2].reset_index(drop=True)


def _zeroed_below_the_bound(df):
    """The rear-left wheel reads 0 on 8 samples of hard braking at 3-18 m/s (truth)."""
    t = df["t"].to_numpy()
    v = df["omega_rl"].to_numpy() * 0.353
    braking = df["ax"].rolling(5).mean().to_numpy() < -3.0
    rows = np.flatnonzero(braking & (v > 3.0) & (v < 18.0))[:8]
    assert rows.size == 8 and np.all(np.diff(t[rows]) < 0.021)  # consecutive rows
    bad = df.copy()
    bad.loc[rows, "omega_rl"] = 0.0
    return bad, rows


def test_the_dead_sensor_is_held_back_at_onset(braking_50hz):
    """The floor today: the first two zeroed samples are excluded and invalid."""
    bad, rows = _zeroed_below_the_bound(braking_50hz)
    _, flags, ok, _ = detect(bad)
    assert not ok[rows[:2], OMEGA + 2].any()
    assert np.all(flags[rows[:2]] & BAD)


@pytest.mark.xfail(
    strict=True,
    reason="issue 15: below the one-sample spin-down speed (18.4 m/s at 50 Hz) a wheel "
    "that reads 0 while the car brakes hard passes the brake bound as a lock: 6 of 8 corrupt "
    "rows valid, no wheel_speed_fault (the module docstring)",
)
def test_the_dead_sensor_is_told_from_a_lock_below_the_bound(braking_50hz):
    bad, rows = _zeroed_below_the_bound(braking_50hz)
    _, flags, ok, _ = detect(bad)
    assert not ok[rows, OMEGA + 2].any()
    assert np.all(flags[rows] & BAD)
