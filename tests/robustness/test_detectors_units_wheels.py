"""Detector gaps of issue 15, round 2, on runs the detectors were not tuned on.

Plant-family test runs (:mod:`tireforce.simulator.plants`: foreign vehicles, tires,
sensors, IMU mounting) and scenario seeds that no detector threshold was chosen on
(thresholds were chosen on the train and validation splits). Expectations come from the
injected fault itself: the rows it corrupts, the values before corruption.
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import assert_batch_equals_step, detect

from tireforce.faults import rate_200hz
from tireforce.sensors.guard import DELTA_FL, DELTA_FR, OMEGA
from tireforce.simulator import simulate
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

UNIT = FLAG_BITS["unit_change"]
WHEEL = FLAG_BITS["wheel_speed_fault"]
BAD = FLAG_BITS["implausible_input"]


@pytest.fixture(scope="module")
def plant_runs():
    runs = {}
    for family in ("sedan-foreign-mf", "sedan-brush"):
        for r in plant_mix(family, "test", 3, seed=7):
            runs[r.name] = r.simulate().data
    return runs


def test_clean_plant_runs_keep_their_steer_unit(plant_runs):
    """No steer angle of a clean run is converted or dropped: not at the limit (a car
    plowing with 10-100 times less yaw than its steer asks for), not in a split-mu stop."""
    for name, df in plant_runs.items():
        for step in (1, 2):  # 100 and 50 Hz
            d = df.iloc[::step].reset_index(drop=True)
            _, _, ok, Z = detect(d)
            steer = d[["delta_fl", "delta_fr"]].to_numpy()
            assert ok[:, [DELTA_FL, DELTA_FR]].all(), name
            np.testing.assert_array_equal(Z[:, [DELTA_FL, DELTA_FR]], steer)


@pytest.mark.parametrize("step", [1, 2])
def test_steer_in_degrees_mid_file_is_named_within_0_1_s_and_converted(plant_runs, step):
    """The steer angles switch to degrees at 40 % of each run (while driving, whatever
    the manoeuvre): flagged within 0.1 s of the first steer input that the degree
    reading turns into a measurable yaw rate, and from then on converted back to rad."""
    for name, df in plant_runs.items():
        d = df.iloc[::step].reset_index(drop=True)
        t = d["t"].to_numpy()
        t0 = t[0] + 0.4 * (t[-1] - t[0])
        rad = d[["delta_fl", "delta_fr"]].to_numpy().copy()
        after = t >= t0
        for c in ("delta_fl", "delta_fr"):
            d.loc[after, c] = np.degrees(d.loc[after, c])
        T, flags, ok, Z = detect(d)
        # the steer angles as the detectors pass them on: converted from degrees
        converted = np.all(np.abs(Z[:, [DELTA_FL, DELTA_FR]] - rad) < 1e-9, axis=1) & after
        converted &= np.abs(rad).max(axis=1) > 1e-4  # (0 reads 0 in both units)
        unit = ((flags & UNIT) != 0) & converted
        np.testing.assert_array_equal(Z[~after][:, [DELTA_FL, DELTA_FR]], rad[~after])
        first = T[unit][0]
        # the first sample where the true steer asks for a yaw rate of 0.03 rad/s
        u = d["u"].to_numpy()
        r_ss = u * rad.mean(axis=1) / 2.7  # l ~ 2.7 m, neutral steer: an upper bound
        excited = after & (np.abs(r_ss) * 1.0 > 0.03)
        assert first - T[excited][0] <= 0.1 + 1e-9, (name, first - t0)
        # named and converted (not dropped): the steer values used are the rad values
        named = (T >= first) & (np.abs(rad).max(axis=1) > 1e-4)
        assert np.all(flags[named] & (UNIT | BAD)), name
        used = named & ok[:, DELTA_FL] & ok[:, DELTA_FR]
        assert used.mean() >= named.mean() - 1e-9
        np.testing.assert_allclose(Z[used][:, [DELTA_FL, DELTA_FR]], rad[used], atol=1e-9)


@pytest.mark.parametrize("step", [1, 2, 0.5])  # 100, 50, 200 Hz
def test_wheel_reading_zero_at_high_speed_is_flagged_at_once(step):
    """A dead wheel-speed sensor at 25 m/s, cruising and while braking hard: a wheel
    cannot spin down from 71 rad/s to 0 in one sample (brake torque / inertia)."""
    df = simulate("paper-sim", seed=43, duration=12.0).data
    if step == 0.5:
        df = rate_200hz(df, np.random.default_rng(0)).data
    else:
        df = df.iloc[::step].reset_index(drop=True)
    t = df["t"].to_numpy()
    v = df["omega_fr"].to_numpy() * 0.353
    rows = np.flatnonzero((t >= 4.0) & (t < 5.0))
    assert v[rows].min() > 23.0
    df.loc[rows, "omega_fr"] = 0.0
    T, flags, ok, _ = detect(df)
    assert np.all(flags[rows] & BAD)
    assert not ok[rows, OMEGA + 1].any()
    assert np.all(flags[rows[3:]] & WHEEL)


def test_dead_wheel_sensor_while_braking_at_50_hz_is_no_lock():
    """At 50 Hz a wheel at 20 m/s that reads 0 on the next sample while the car brakes
    hard is a dead sensor: the brake alone spins it down at most T_b / I_w."""
    df = simulate("brake-in-turn", seed=44, duration=12.0).data.iloc[::2].reset_index(drop=True)
    t = df["t"].to_numpy()
    brake = np.flatnonzero(df["ax"].rolling(5).mean().to_numpy() < -3.0)
    brake = brake[t[brake] > t[brake[0]] + 0.3][:15]
    assert brake.size == 15 and df["omega_rl"].to_numpy()[brake[0]] * 0.353 > 15.0
    df.loc[brake, "omega_rl"] = 0.0
    T, flags, ok, _ = detect(df)
    assert not ok[brake, OMEGA + 2].any()
    assert np.all(flags[brake[2:]] & WHEEL)


@pytest.mark.parametrize("step", [1, 2])
def test_ay_in_g_mid_file_is_named_at_the_first_lateral_manoeuvre(plant_runs, step):
    """a_y switches to g at 40 % of each run. While the car runs straight nothing tells
    the units apart (a_y and u r both near 0, and a_y / 9.81 of ~0 is ~0); from the first
    lateral manoeuvre on (|a_y| above 1.5 m/s^2 in truth) it is named within 0.25 s and
    converted back to m/s^2, or excluded."""
    for name, df in plant_runs.items():
        d = df.iloc[::step].reset_index(drop=True)
        t = d["t"].to_numpy()
        t0 = t[0] + 0.4 * (t[-1] - t[0])
        ay = d["ay"].to_numpy().copy()
        after = t >= t0
        d.loc[after, "ay"] = ay[after] / 9.80665
        T, flags, ok, Z = detect(d)
        ur = d["u"].to_numpy() * d["yaw_rate"].to_numpy()
        manoeuvre = after & (np.abs(ay) > 1.5) & (np.abs(ur) > 1.5)  # a turn
        if not manoeuvre.any():
            continue
        t_man = T[manoeuvre][0]
        unit = (flags & UNIT) != 0
        assert unit[after & (T >= t_man)].any(), name
        assert T[unit & after][0] - t_man <= 0.25, (name, T[unit & after][0] - t_man)
        late = (T >= t_man + 0.25) & ok[:, 1]
        # the a_y passed on from then on is the m/s^2 value (converted), or a_y is dropped
        frac = np.mean(np.abs(Z[late, 1] - ay[late]) < 1e-9)
        assert frac > 0.8, (name, frac)


def test_unit_and_wheel_detectors_batch_equals_step(plant_runs):
    """Steer in degrees, a_y in g and a dead wheel in one run: the batch kernel and the
    per-sample kernel flag, exclude and convert alike (to 1e-9)."""
    df = next(iter(plant_runs.values())).copy()
    t = df["t"].to_numpy()
    later = t >= t[0] + 0.4 * (t[-1] - t[0])
    for c in ("delta_fl", "delta_fr"):
        df.loc[later, c] = np.degrees(df.loc[later, c])
    df.loc[later, "ay"] = df.loc[later, "ay"] / 9.80665
    df.loc[(t > 3.0) & (t < 3.5), "omega_rl"] = 0.0
    _, flags_b, _, _ = detect(df)
    assert np.any(flags_b & UNIT) and np.any(flags_b & WHEEL)
    assert_batch_equals_step(df)
