"""A wheel in an ABS or traction-control cycle is no spike (issue 15).

On the validation run where issue 15's wheel-speed false alarms were worst (the randomised
family's fourth, at 100 Hz) the front wheels cycle at about 10 Hz through the car's speed,
8 rad/s from sample to sample: the spike gate, whose innovation std is learnt on rolling
wheels (~0.05 rad/s), excluded 300 wheel readings (the four wheels summed) on its 1769 rows
as spikes. A slipping wheel's gate is now at least its physical one-sample swing
(:func:`tireforce.sensors.detectors._wheel_gate_floor`). Truth: the run is clean (every
spike flag on it is false), the simulator's ``true_slip_ratio_*`` says where a wheel rolls,
and the injected rows.
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import assert_batch_equals_step

from tireforce.faults import guard_flags
from tireforce.sensors.guard import OMEGA
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

SPIKE = FLAG_BITS["spike"]


@pytest.fixture(scope="module")
def cycling():
    r = plant_mix("randomised", "validation", 4)[3]
    return r.simulate().data, r.plant.vehicle_file


def _wheel_spike_rows(df, vehicle):
    _, flags, ok, z = guard_flags(df, vehicle)
    wheel_out = (~ok[:, OMEGA : OMEGA + 4] & np.isfinite(z[:, OMEGA : OMEGA + 4])).any(axis=1)
    return (flags & SPIKE != 0) & wheel_out, ok


def test_a_wheel_cycling_at_the_limit_is_not_flagged_as_spikes(cycling):
    """Rows with a wheel excluded as a spike within the validation tests' 2 % bound (26 of
    1769 after the swing floor; 300 wheel readings before it)."""
    df, vehicle = cycling
    rows, _ = _wheel_spike_rows(df, vehicle)
    assert rows.sum() <= 0.02 * len(df), int(rows.sum())


def test_spikes_on_a_rolling_wheel_are_still_excluded(cycling):
    """20 spikes of 2 rad/s (40 wheel noise floors) where the front-left wheel rolls with the
    car (|true slip| < 1 % for 0.3 s around the row) are all excluded."""
    df, vehicle = cycling
    slip = df["true_slip_ratio_fl"].abs().rolling(61, center=True).max().to_numpy()
    t = df["t"].to_numpy()
    cand = np.flatnonzero((slip < 0.01) & (t > 2.0))
    rng = np.random.default_rng(3)
    pick = np.sort(rng.choice(cand[::7], size=20, replace=False))
    bad = df.copy()
    bad.loc[pick, "omega_fl"] += 2.0 * rng.choice([-1.0, 1.0], size=20)
    _, ok = _wheel_spike_rows(bad, vehicle)
    assert not ok[pick, OMEGA].any(), int(ok[pick, OMEGA].sum())


def test_a_spike_beyond_the_swing_of_a_slipping_wheel_is_excluded(cycling):
    """A drop of 30 rad/s in one sample (the swing bound is 18 rad/s at 100 Hz) on rows where
    the front-left wheel slips beyond 5 % (truth) is excluded."""
    df, vehicle = cycling
    slipping = np.flatnonzero(df["true_slip_ratio_fl"].abs().to_numpy() > 0.05)
    pick = slipping[:: max(1, slipping.size // 10)][:10]
    bad = df.copy()
    bad.loc[pick, "omega_fl"] -= 30.0
    _, ok = _wheel_spike_rows(bad, vehicle)
    assert not ok[pick, OMEGA].any(), int(ok[pick, OMEGA].sum())


def test_batch_equals_step_through_a_slip_cycle(cycling):
    df, _ = cycling
    i = int(np.flatnonzero(df["true_slip_ratio_fl"].abs().to_numpy() > 0.05)[0])
    assert_batch_equals_step(df.iloc[max(0, i - 200) : i + 200].reset_index(drop=True))


@pytest.mark.parametrize("rate", [50.0, 100.0, 200.0])
def test_clean_limit_cycles_raise_spike_flags_on_at_most_2_percent_of_rows(rate):
    """sedan-mf-validation-s0-003: a stability control pulses one wheel's brake at a time
    on ice (truth: ``true_brake_torque_*``), and a_x follows that wheel's tire force by up
    to 0.9 m/s^2 in a sample, which two wheels never corroborate. 124 of 1943 rows (93 of
    them a_x's) carried a spike flag at 100 Hz, 89 of 972 at 50 Hz, 206 of 3885 at 200 Hz,
    before one wheel's tire corroborated a_x (:func:`tireforce.sensors.detectors._tire_link`);
    37 / 41 / 47 after (a_x 9 / 8 / 8; a_y 23 / 25 / 22: the slalom's a_y ramps of ~30
    m/s^3 at the limit, which the level + trend predictor lagged), 20 / 17 / 34 (a_y 4 / 0 /
    10) since the lateral pair's predictors take the steer's linear response as their
    input and a_y's gate is at least twice that response
    (:func:`tireforce.sensors.detectors._steer_feedthrough`). The run is clean: every flag
    is a false alarm."""
    from tireforce.faults import resample

    r = plant_mix("sedan-mf", "validation", 4)[3]
    df = resample(r.simulate().data, rate)
    _, flags, _, _ = guard_flags(df, r.plant.vehicle_file)
    assert np.count_nonzero(flags & SPIKE) <= 0.02 * len(df), int(np.count_nonzero(flags & SPIKE))


def test_a_real_ax_step_beside_slipping_wheels_is_no_spike():
    """On sedan-foreign-mf-test-s0-003 (a test run of the cross-plant protocol; found in its
    quantisation report, nothing chosen on it) a_x steps from -1.50 to +0.09 m/s^2 at 9.46 s
    while the front wheels slip. With the accelerations quantised to 0.035 m/s^2 the gate
    called that real step a spike when the slipping wheels' widened innovations could not
    corroborate it, and the bridged a_x moved Fx fr by 2 kN. The run is clean: an a_x
    exclusion near 9.46 s is a false alarm in either version of the input."""
    from tireforce.report.crossplant import RUNS
    from tireforce.report.quantisation import LEVELS, column_steps, quantise
    from tireforce.sensors.guard import AX

    r = plant_mix("sedan-foreign-mf", "test", RUNS["test"], seed=0)[3]
    assert r.name == "sedan-foreign-mf-test-s0-003"
    df = r.simulate().data
    steps = column_steps(list(LEVELS.values())[-1], r.plant.vehicle_file.wheel_radius)
    for data in (df, quantise(df, {c: steps[c] for c in ("ax", "ay")})):
        t, flags, ok, z = guard_flags(data, r.plant.vehicle_file)
        near = (t > 9.40) & (t < 9.55)
        assert ok[near, AX].all(), t[near][~ok[near, AX]]
