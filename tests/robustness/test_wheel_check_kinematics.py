"""The wheel-speed check at the limit: real slip and a steered wheel's kinematics are no
fault, a wheel reading 0 is (issue 15).

Two clean training-split runs of the plant families (the check's bands were chosen on
validation runs): a brake-in-turn on snow where the driver holds 0.5-0.7 rad of road-wheel
steer while the car plows (a steered wheel runs slower than the car by cos(delta), and
its speed moves with the unmeasured lateral velocity) and then brakes with ABS (all four
wheels at ~-0.13 slip). What happens is read from the simulator's truth (steer, slip,
deceleration, speed), not from the detector's equations.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.faults import INVALID_BITS, guard_flags, resample
from tireforce.sensors.guard import OMEGA
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

WHEEL = FLAG_BITS["wheel_speed_fault"]
RATES = (50.0, 100.0, 200.0)
WHEELS = ("fl", "fr", "rl", "rr")


@pytest.fixture(scope="module")
def runs():
    """The brake-in-turn on snow of two plant families: {name: (data, vehicle file)}."""
    out = {}
    for family in ("sedan-foreign-mf", "sedan-brush"):
        r = plant_mix(family, "train", 8, seed=3)[6]
        assert "brake_turn" in r.scenario.description and "snow" in r.scenario.description
        out[r.name] = (r.simulate().data, r.plant.vehicle_file)
    return out


def test_the_runs_slip_and_steer_beyond_a_naive_band(runs):
    """The runs are what the check must survive (truth): road-wheel steer above 0.5 rad,
    wheel slip beyond 10 % under braking, and a front wheel reading more than 15 % below
    the car's speed (a band on the speed alone, the check's old form, calls it a fault)."""
    for name, (df, vehicle) in runs.items():
        assert np.abs(df["delta_fl"]).max() > 0.5, name
        slip = df[[f"true_slip_ratio_{w}" for w in WHEELS]].to_numpy()
        assert slip.min() < -0.1 and df["true_ax"].min() < -1.7, name
        front = df[["omega_fl", "omega_fr"]].to_numpy() * vehicle.wheel_radius
        moving = df["true_u"].to_numpy() > 3.0
        ratio = front[moving] / df["true_u"].to_numpy()[moving, None]
        assert ratio.min() < 0.85, name


@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("gps", [True, False])
def test_clean_tight_turn_and_braking_raise_no_wheel_fault(runs, rate, gps):
    for name, (df, vehicle) in runs.items():
        d = resample(df, rate)
        if not gps:
            d = d.drop(columns=["u"])
        _, flags, ok, _ = guard_flags(d, vehicle)
        assert not np.any(flags & WHEEL), (name, rate, int(np.count_nonzero(flags & WHEEL)))
        finite = np.isfinite(d[[f"omega_{w}" for w in WHEELS]].to_numpy())
        gated = (flags & (FLAG_BITS["spike"] | FLAG_BITS["stale_input"])) != 0
        # a wheel speed is only ever dropped by the spike gate or the stuck check here
        assert np.all(ok[:, OMEGA : OMEGA + 4] | ~finite | gated[:, None]), (name, rate)


def _onsets(df):
    """Onsets [s] of the dead-sensor faults (truth): in the plowing turn (|delta| > 0.45
    rad, no braking) and in slow driving after the stop (u < 5 m/s)."""
    t = df["t"].to_numpy()
    u = df["true_u"].to_numpy()
    turn = (np.abs(df["delta_fl"].to_numpy()) > 0.45) & (df["true_ax"].to_numpy() > -1.0)
    turn &= (t > t[0] + 1.0) & (t < t[-1] - 1.5)
    slow = (u < 5.0) & (u > 2.5) & (t < t[-1] - 1.5) & (df["true_ax"].to_numpy() > -1.0)
    out = []
    for mask in (turn, slow):
        idx = np.flatnonzero(mask)
        assert idx.size > 20
        out += [t[idx[idx.size // 4]], t[idx[3 * idx.size // 4]]]
    return out


@pytest.mark.parametrize("rate", RATES)
def test_wheel_reading_zero_in_the_tight_turn_and_slow_is_flagged_within_0_1_s(runs, rate):
    """Every wheel in turn reads 0 for 1 s: from 0.1 s after the onset on, every row of
    the fault is invalid and the wheel excluded; the rows before the onset are as clean."""
    n = 0
    for name, (df, vehicle) in runs.items():
        d0 = resample(df, rate)
        t = d0["t"].to_numpy()
        _, clean, _, _ = guard_flags(d0, vehicle)
        for t0 in _onsets(d0):
            for k, w in enumerate(WHEELS):
                d = d0.copy()
                rows = (t >= t0) & (t < t0 + 1.0)
                d.loc[rows, f"omega_{w}"] = 0.0
                _, flags, ok, _ = guard_flags(d, vehicle)
                held = rows & (t >= t0 + 0.1 - 1e-9)
                assert np.all(flags[held] & INVALID_BITS), (name, rate, t0, w)
                assert not ok[held, OMEGA + k].any(), (name, rate, t0, w)
                assert np.all(flags[held] & WHEEL), (name, rate, t0, w)
                np.testing.assert_array_equal(flags[t < t0], clean[t < t0])
                n += 1
    assert n == 2 * 4 * 4
