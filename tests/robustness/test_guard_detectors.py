"""The input guard's fault detectors on simulator data, without the estimator.

Each test injects one fault into a simulator run and checks the detector kernels
(:mod:`tireforce.sensors.detectors`) directly: what they flag, how fast, what they
exclude, that clean runs (including hard braking, split-mu and limit handling) raise
none of them, and that batch equals sample by sample.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from _detect import assert_batch_equals_step

from tireforce.conditioning.conditioner import Conditioner
from tireforce.errors import DataContractError
from tireforce.io.tabular import check_plausibility
from tireforce.sensors.detectors import FaultDetector
from tireforce.sensors.guard import CHANNELS, OMEGA, YAW_RATE
from tireforce.simulator import simulate
from tireforce.types import FLAG_BITS

FAULT_BITS = (
    FLAG_BITS["wheel_speed_fault"]
    | FLAG_BITS["bias_step"]
    | FLAG_BITS["unit_change"]
    | FLAG_BITS["time_gap"]
    | FLAG_BITS["reversing"]
    | FLAG_BITS["stale_input"]
)


def _detect(df: pd.DataFrame):
    Z, T, present = Conditioner.sensor_arrays(df)
    pres = np.array([c in present for c in CHANNELS])
    ok = np.isfinite(Z) & pres
    flags = FaultDetector().run(Z, T, ok, pres)
    return T, flags, ok


@pytest.fixture(scope="module")
def runs():
    return {
        name: simulate(name, seed=21, duration=15.0).data
        for name in ("brake-in-turn", "split-mu-brake", "iso3888-2", "sine-sweep", "paper-mu-jump")
    }


@pytest.mark.parametrize(
    "name", ["brake-in-turn", "split-mu-brake", "iso3888-2", "sine-sweep", "paper-mu-jump"]
)
def test_clean_runs_raise_no_fault(runs, name):
    t, flags, _ = _detect(runs[name])
    assert not np.any(flags & FAULT_BITS), {
        b: int(np.count_nonzero(flags & v)) for b, v in FLAG_BITS.items() if np.any(flags & v)
    }
    # spikes: only a few samples at the onset of hard braking (a jerk the predictor lags)
    assert np.mean(flags & FLAG_BITS["spike"] != 0) < 0.02


def test_batch_equals_sample_by_sample(runs):
    df = runs["paper-mu-jump"].copy()
    df.loc[500:520, "omega_fl"] = 0.0
    df.loc[800, "ax"] += 3.0
    df.loc[1000:1100, "yaw_rate"] = df.loc[1000, "yaw_rate"]
    df = df.drop(index=range(1200, 1300)).reset_index(drop=True)
    assert_batch_equals_step(df)
    # and through the conditioner (guard + detectors + EKF)
    cond = Conditioner()
    batch = cond.run(df)
    cond.reset()
    Z, T, present = Conditioner.sensor_arrays(df)
    cond._set_present(present)
    steps = np.array([cond.step_array(Z[i].copy(), T[i]).copy() for i in range(len(T))])
    np.testing.assert_allclose(batch.to_numpy(float), steps[:, : batch.shape[1]], atol=1e-9)


def test_dead_wheel_sensor_is_excluded_but_a_braking_lock_is_not(runs):
    df = runs["brake-in-turn"].copy()
    t = df["t"].to_numpy()
    # a dead sensor while cruising: jumps to 0 with no braking
    cruise = np.flatnonzero((t > 2.0) & (t < 3.0))
    df.loc[cruise, "omega_rr"] = 0.0
    # a dead sensor while braking hard: still a jump faster than any brake can spin a wheel down
    brake = np.flatnonzero(df["ax"].rolling(10).mean().to_numpy() < -3.0)
    brake = brake[(t[brake] > t[cruise[-1]] + 1.0)][:30]
    assert brake.size == 30, "the run must brake hard"
    df.loc[brake, "omega_fl"] = 0.0
    T, flags, ok = _detect(df)
    wheel = (flags & FLAG_BITS["wheel_speed_fault"]) != 0
    # the jump itself is first rejected by the spike gate, then held as a wheel fault
    bad = (flags & (FLAG_BITS["wheel_speed_fault"] | FLAG_BITS["spike"])) != 0
    assert bad[cruise].all() and wheel[cruise[3:]].all() and not ok[cruise, OMEGA + 3].any()
    assert bad[brake].all() and wheel[brake[3:]].all() and not ok[brake, OMEGA].any()
    # the clean run brakes as hard without a wheel fault (test_clean_runs_raise_no_fault)
    assert not wheel[(t > t[cruise[-1]] + 0.2) & (t < t[brake[0]])].any()


@pytest.mark.parametrize("step", [2, 1])  # 50 Hz, 100 Hz
def test_stuck_yaw_rate_flagged_from_the_noise_at_any_rate(runs, step):
    df = runs["iso3888-2"].iloc[::step].reset_index(drop=True)
    t = df["t"].to_numpy()
    rows = np.flatnonzero((t >= 6.0) & (t < 8.0))
    df.loc[rows, "yaw_rate"] = df.loc[rows[0], "yaw_rate"]
    T, flags, ok = _detect(df)
    stale = (flags & FLAG_BITS["stale_input"]) != 0
    first = T[rows][stale[rows]][0]
    assert first - 6.0 <= 0.2  # far below the guard's fixed 0.5 s
    assert stale[rows][T[rows] >= 6.2].all()
    assert not ok[rows[T[rows] >= 6.2], YAW_RATE].any()


def test_stuck_threshold_follows_the_noise():
    """A noisy float channel is stuck after a few repeats; a coarse-LSB quiet one repeats
    for as long as its references (a_y / u, the rear wheel-speed difference) say the truth
    stands still, and is never called stuck for it (issue 15: no fixed 0.5 s)."""
    rng = np.random.default_rng(3)
    n = 1500
    t = np.arange(n) * 0.01
    base = pd.DataFrame({"t": t})
    for c in ("ax", "ay"):
        base[c] = rng.normal(0, 0.05, n)
    # yaw rate with a 0.01 rad/s LSB around 0.02 rad/s: repeats are the rule
    base["yaw_rate"] = np.round((0.02 + rng.normal(0, 0.003, n)) / 0.01) * 0.01
    for c in ("delta_fl", "delta_fr"):
        base[c] = 0.0
    for w in ("fl", "fr", "rl", "rr"):
        base[f"omega_{w}"] = 20.0 / 0.353 + rng.normal(0, 0.05, n)
    base.loc[1000:1100, "ax"] = base.loc[1000, "ax"]  # the noisy float channel sticks
    T, flags, ok = _detect(base)
    stuck_ax = ~ok[1000:1101, 0]
    assert stuck_ax[5:].all() and not (~ok[500:1000, 0]).any()
    # the quantised yaw rate holds its value for up to seconds (the truth is constant)
    yaw = base["yaw_rate"].to_numpy()
    run = np.zeros(n, int)
    for i in range(1, n):
        run[i] = run[i - 1] + 1 if yaw[i] == yaw[i - 1] else 0
    assert run.max() * 0.01 > 0.5  # longer than the old fixed cap
    # ... and is excluded only where the spike gate rejects a two-LSB jump, never as stuck
    assert not ((~ok[:, 2]) & ((flags & FLAG_BITS["spike"]) == 0)).any()


@pytest.mark.parametrize("step", [2, 1])
def test_time_gap_flags_and_reinitialises(runs, step):
    df = runs["paper-mu-jump"].iloc[::step].reset_index(drop=True)
    t = df["t"].to_numpy()
    df = df[(t < 6.0) | (t >= 6.5)].reset_index(drop=True)  # 0.5 s missing
    T, flags, _ = _detect(df)
    after = int(np.searchsorted(T, 6.5 - 1e-9))
    assert flags[after] & FLAG_BITS["reinitialise"] and flags[after] & FLAG_BITS["time_gap"]
    assert np.count_nonzero(flags & FLAG_BITS["reinitialise"]) == 1
    assert not np.any(flags[T > 6.7] & FLAG_BITS["time_gap"])


def test_ax_bias_step_flagged_within_a_second(runs):
    df = runs["iso3888-2"].copy()
    t = df["t"].to_numpy()
    df.loc[t >= 6.0, "ax"] += 0.5
    T, flags, ok = _detect(df)
    bias = (flags & FLAG_BITS["bias_step"]) != 0
    assert bias[(T >= 7.0)].mean() > 0.95
    assert not bias[T < 6.0].any()


def test_ay_in_g_is_caught_and_converted(runs):
    df = runs["sine-sweep"].copy()
    t = df["t"].to_numpy()
    ay_si = df["ay"].to_numpy().copy()
    df.loc[t >= 6.0, "ay"] = df.loc[t >= 6.0, "ay"] / 9.80665
    Z, T, present = Conditioner.sensor_arrays(df)
    pres = np.array([c in present for c in CHANNELS])
    ok = np.isfinite(Z) & pres
    flags = FaultDetector().run(Z, T, ok, pres)
    unit = (flags & FLAG_BITS["unit_change"]) != 0
    assert not unit[T < 6.0].any()
    assert unit[T >= 8.0].all()  # excitation decides: the sweep's first cycles are small
    used = (T >= 8.0) & ok[:, 1]
    np.testing.assert_allclose(Z[used, 1], ay_si[used], atol=1e-9)  # converted back to m/s^2


def test_steer_in_degrees_mid_file_is_caught_while_steering(runs):
    df = runs["sine-sweep"].copy()
    t = df["t"].to_numpy()
    for c in ("delta_fl", "delta_fr"):
        df.loc[t >= 6.0, c] = np.degrees(df.loc[t >= 6.0, c])
    T, flags, _ = _detect(df)
    unit = (flags & FLAG_BITS["unit_change"]) != 0
    assert not unit[T < 6.0].any()
    assert unit[(T >= 6.1)].mean() > 0.95


def test_standstill_and_reversing_flags():
    rng = np.random.default_rng(1)
    n = 600
    t = np.arange(n) * 0.01
    speed = np.where(t < 2.0, 0.0, np.where(t < 4.0, -2.0, 0.0))  # rest, reverse, rest
    df = pd.DataFrame({"t": t, "ax": rng.normal(0, 0.05, n), "ay": rng.normal(0, 0.05, n)})
    df["yaw_rate"] = rng.normal(0, 0.002, n)
    df["delta_fl"] = df["delta_fr"] = 0.0
    for w in ("fl", "fr", "rl", "rr"):
        moving = speed != 0.0  # a wheel at rest reads exactly 0; moving, it is noisy
        df[f"omega_{w}"] = speed / 0.353 + np.where(moving, rng.normal(0, 0.05, n), 0.0)
    T, flags, _ = _detect(df)
    rest = (flags & FLAG_BITS["standstill"]) != 0
    rev = (flags & FLAG_BITS["reversing"]) != 0
    # (the step back to 0 is rejected by the spike gate for a few samples)
    assert rest[t < 2.0].all() and rest[t >= 4.05].all() and not rest[(t >= 2) & (t < 4)].any()
    assert rev[(t >= 2.05) & (t < 4.0)].all() and not rev[(t < 2) | (t >= 4)].any()
    assert np.all(flags[rev] & FLAG_BITS["implausible_input"])  # not estimated: invalid


def test_file_level_degree_check_catches_gentle_steering(runs):
    df = runs["sine-sweep"].copy()
    for c in ("delta_fl", "delta_fr"):
        df[c] = np.degrees(df[c])
    assert np.percentile(np.abs(df["delta_fl"]), 99.5) < 1.2  # the old magnitude check passes it
    with pytest.raises(DataContractError, match="looks like degrees"):
        check_plausibility(df)
    check_plausibility(runs["sine-sweep"])  # in rad it is fine


def test_reversing_with_unsigned_wheel_sensors_from_the_yaw_sign():
    """Unsigned wheel speeds read |v|: backwards the rear-wheel yaw rate opposes the gyro's."""
    rng = np.random.default_rng(2)
    n = 800
    t = np.arange(n) * 0.01
    back = t >= 4.0
    u = np.where(back, -3.0, 3.0)
    r = np.where(back, -0.3, 0.3)  # same steer, the other way: the yaw turns over
    track, radius = 1.6, 0.353
    df = pd.DataFrame({"t": t, "ax": rng.normal(0, 0.05, n), "ay": u * r + rng.normal(0, 0.05, n)})
    df["yaw_rate"] = r + rng.normal(0, 0.002, n)
    df["delta_fl"] = df["delta_fr"] = 0.1
    for w, side in (("fl", 1), ("fr", -1), ("rl", 1), ("rr", -1)):
        df[f"omega_{w}"] = np.abs(u - side * track / 2 * r) / radius + rng.normal(0, 0.05, n)
    T, flags, _ = _detect(df)
    rev = (flags & FLAG_BITS["reversing"]) != 0
    assert not rev[t < 4.0].any()
    assert rev[t >= 4.3].all()
