"""A quiet channel under a coarse CAN LSB is not stuck; a stuck one still is (issue 15, 12).

A production accelerometer on CAN has a 0.035 m/s^2 LSB
(:data:`tireforce.report.quantisation.LEVELS`); on a run whose accelerometer is nearly
noiseless (per-sample change ~0.004 m/s^2) a quantised a_x or a_y holds one value for 1-2 s
while the car drives steadily. A fixed timeout (the guard's former 0.5 s ``stale_time``, the
detectors' ``stuck_max``) or the channel's own repeat rate called that stale (main: 320 and
more rows a run). A run of repeats is evidence of a stuck sensor only while a physical
reference says the truth moved (:func:`tireforce.sensors.detectors._gate_channel`).

Expectations (not from the detectors' equations): the run is clean, so the quantised copy
raises no more ``stale_input`` rows than the unquantised one, up to ``TOLERANCE``; and a
channel frozen where the simulator's truth moves (the onset picked on the ``true_*``
columns, which the guard never sees) is flagged ``stale_input`` within 0.2 s of its onset
(issue 15's latency for a stuck channel) and stays excluded to the end of the fault.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.faults import guard_flags, resample
from tireforce.report.quantisation import LEVELS, column_steps, quantise
from tireforce.sensors.guard import CHANNELS
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

STALE = FLAG_BITS["stale_input"]
RATES = (50.0, 100.0, 200.0)
#: Extra stale rows allowed on the quantised copy: a reference test near its gate flips
#: under any perturbation of the readings (validation runs, see the report of issue 15).
TOLERANCE = 5
LATENCY = 0.2  # [s]


def _quiet_run(k):
    r = plant_mix("sedan-mf", "validation", k + 1, seed=0)[k]
    data = r.simulate().data
    assert np.median(np.abs(np.diff(data["ax"]))) < 0.01  # a nearly noiseless accelerometer
    return data, r.plant.vehicle_file


@pytest.fixture(scope="module")
def run():
    """sedan-mf-validation-s0-002: a quiet accelerometer; braking, launching, cornering."""
    return _quiet_run(2)


@pytest.fixture(scope="module")
def slalom():
    """sedan-mf-validation-s0-000: a quiet accelerometer; steering at constant speed."""
    return _quiet_run(0)


def _quantised(df, vehicle):
    level = next(iter(LEVELS.values()))
    assert level["accel"] == 0.035
    return quantise(df, column_steps(level, vehicle.wheel_radius))


def _stale_rows(df, vehicle):
    _, flags, _, _ = guard_flags(df, vehicle)
    return int(np.count_nonzero(flags & STALE))


@pytest.mark.parametrize("which", ["run", "slalom"])
@pytest.mark.parametrize("rate", RATES)
def test_quiet_quantised_channels_are_not_stale(request, which, rate):
    data, vehicle = request.getfixturevalue(which)
    df = resample(data, rate)
    q = _quantised(df, vehicle)
    longest = 0.0
    for c in ("ax", "ay"):  # the quantised accelerometer holds its value for long
        x = q[c].to_numpy()
        change = np.flatnonzero(np.diff(x) != 0.0)
        longest = max(longest, np.diff(change).max() / rate)
    assert longest > 0.5
    assert _stale_rows(q, vehicle) <= _stale_rows(df, vehicle) + TOLERANCE


def _onset_where_truth_moves(df, truth, lo, hi):
    """Time in [lo, hi] s from which the true signal moves most in the next 0.05 s."""
    t = df["t"].to_numpy()
    x = df[truth].to_numpy()
    h = max(1, int(round(0.05 / np.median(np.diff(t)))))
    move = np.zeros_like(x)
    move[:-h] = np.abs(x[h:] - x[:-h])
    m = (t >= lo) & (t <= hi)
    return float(t[m][np.argmax(move[m])])


def _stuck_flagged(run, rate, channel, truth):
    data, vehicle = run
    df = resample(data, rate)
    q = _quantised(df, vehicle)
    t = q["t"].to_numpy()
    t0 = _onset_where_truth_moves(df, truth, 3.0, t[-1] - 2.0)
    rows = (t >= t0) & (t < t0 + 1.0)
    first = np.flatnonzero(rows)[0]
    q.loc[rows, channel] = q[channel].iloc[first]
    # the truth moves by far more than an LSB in the fault's first 0.2 s
    moved = np.abs(df[truth].to_numpy()[rows & (t < t0 + LATENCY)] - df[truth].iloc[first])
    assert (
        moved.max() > 5 * column_steps(next(iter(LEVELS.values())), vehicle.wheel_radius)[channel]
    )
    _, flags, ok, _ = guard_flags(q, vehicle)
    stale = (flags & STALE) != 0
    late = rows & (t >= t0 + LATENCY)
    assert stale[rows & ~late].any()
    assert stale[late].all() and not ok[late, CHANNELS.index(channel)].any()


@pytest.mark.parametrize("rate", RATES)
def test_stuck_quantised_ax_flagged_in_braking(run, rate):
    """a_x frozen where it moves most (the run's sharpest braking or launch)."""
    _stuck_flagged(run, rate, "ax", "true_ax")


@pytest.mark.parametrize("rate", RATES)
def test_stuck_quantised_yaw_rate_flagged_in_a_slalom(slalom, rate):
    """The yaw rate frozen where it moves most in a slalom (a_y / u follows it)."""
    _stuck_flagged(slalom, rate, "yaw_rate", "true_yaw_rate")


@pytest.mark.xfail(reason="measured 2026-12-20 (not met, issue 15): a quantised yaw rate frozen "
                   "as it unwinds in a braking turn (sedan-mf-validation-s0-002, from 9.52 s) is "
                   "not flagged within 0.2 s at 50 and 200 Hz (main: at 50 Hz not either): "
                   "a_y / u lags the yaw rate there (a_y = u (r + beta_dot)), and the rear wheels' slips differ by 5 %, so their speed difference "
                   "reads 0.9 rad/s against the gyro's 0.15; at 100 Hz the gyro's own repeat rate "
                   "flags it", strict=False)  # fmt: skip
@pytest.mark.parametrize("rate", (50.0, 200.0))
def test_stuck_quantised_yaw_rate_flagged_in_a_braking_turn(run, rate):
    _stuck_flagged(run, rate, "yaw_rate", "true_yaw_rate")
