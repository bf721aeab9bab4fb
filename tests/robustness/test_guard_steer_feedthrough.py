"""The lateral pair's spike gate in steer transients (issue 15).

:func:`tireforce.sensors.detectors._steer_feedthrough`: a steer change moves a_y by C_f / m
and the yaw acceleration by a C_f / I_z (times the relaxed change of the road-wheel angle
and the share of that linear response a_y has shown lately), which a level + trend
predictor lags; a_y's gate is at least twice its steer response of the sample
(``ay_steer_gate``). :func:`tireforce.sensors.detectors._yaw_gate`: a gyro jump that a_y
does not follow meets a tighter gate. Truth: the runs are clean (every spike flag on them
is a false alarm), and the injected rows.
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import assert_batch_equals_step

from tireforce.faults import guard_flags, resample
from tireforce.sensors.guard import AY, YAW_RATE
from tireforce.simulator.plants import plant_mix
from tireforce.types import FLAG_BITS

SPIKE = FLAG_BITS["spike"]


@pytest.fixture(scope="module")
def slalom():
    """sedan-mf-validation-s0-003: a slalom at the limit on ice, a_y ramps of ~30 m/s^3."""
    r = plant_mix("sedan-mf", "validation", 4)[3]
    return r.simulate().data, r.plant.vehicle_file


def _guard(df, vehicle, **settings):
    """:func:`guard_flags` with these ``DetectorSettings`` overrides."""
    import tireforce.sensors.stage as stage
    from tireforce.sensors.detectors import DetectorSettings

    orig = stage.DetectorSettings
    stage.DetectorSettings = lambda **k: DetectorSettings(**{**settings, **k})
    try:
        return guard_flags(df, vehicle)
    finally:
        stage.DetectorSettings = orig


def _ay_spike_rows(df, vehicle, **settings):
    _, flags, ok, z = _guard(df, vehicle, **settings)
    return int(np.count_nonzero((flags & SPIKE != 0) & ~ok[:, AY] & np.isfinite(z[:, AY])))


def test_steer_input_lowers_the_ay_false_alarms_of_a_slalom_at_50_hz(slalom):
    """24 clean a_y readings excluded as spikes at 50 Hz without the steer input (which
    also leaves a_y's gate unwidened), 18 with the input alone, none with the gate widened
    by a_y's steer response: the steer ramps' onsets and, at the limit, the bends of a_y's
    ramps where the front axle leaves saturation."""
    df, vehicle = slalom
    df = resample(df, 50.0)
    off = _ay_spike_rows(df, vehicle, steer_feedthrough=0.0)
    input_only = _ay_spike_rows(df, vehicle, ay_steer_gate=0.0)
    on = _ay_spike_rows(df, vehicle)
    assert on <= 2 < input_only < off, (on, input_only, off)


def test_gyro_spikes_a_y_does_not_follow_meet_the_tighter_gate_at_50_hz():
    """randomised-validation-s0-002 at 50 Hz: a noisy gyro (~0.0045 rad/s), where a spike of
    10 noise stds is ~5.4 stds of the fast predictor's innovation, at the gate. Of 100
    random 10-sigma yaw spikes (5 draws of the generalisation check's injector) 28 pass
    without the a_y cross-check, 13 with it; the clean run loses no more yaw readings."""
    from tireforce.faults import GENERALISATION

    r = plant_mix("randomised", "validation", 4)[2]
    df = resample(r.simulate().data, 50.0)
    vehicle = r.plant.vehicle_file
    missed = {}
    for gate in (0.0, None):
        kw = {} if gate is None else {"yaw_cross_gate": gate}
        n = 0
        for seed in range(5):
            v = GENERALISATION["yaw_rate_spikes"][0](df, np.random.default_rng(seed), 10.0)
            _, _, ok, _ = _guard(v.data, vehicle, **kw)
            n += int(ok[v.rows, YAW_RATE].sum())
        _, _, ok, _ = _guard(df, vehicle, **kw)
        missed[gate] = (n, int(np.count_nonzero(~ok[:, YAW_RATE])))
    assert missed[None][0] <= 13 < missed[0.0][0], missed
    assert missed[None][1] <= missed[0.0][1], missed


def test_a_steer_reading_that_jumps_moves_neither_ay_nor_the_yaw_rate(slalom):
    """A one-sample jump of 0.3 rad in both steer readings while the car corners: the
    input counts it only up to the fastest steer rate, and neither a_y nor the yaw rate is
    excluded on a row where the clean run keeps it."""
    df, vehicle = slalom
    t = df["t"].to_numpy()
    rows = np.flatnonzero((t > 3.0) & (np.abs(df["true_ay"].to_numpy()) > 1.0))[::150][:8]
    assert rows.size == 8
    bad = df.copy()
    bad.loc[rows, ["delta_fl", "delta_fr"]] += 0.3
    _, _, ok0, _ = guard_flags(df, vehicle)
    _, _, ok, _ = guard_flags(bad, vehicle)
    lost = ~ok[:, [AY, YAW_RATE]] & ok0[:, [AY, YAW_RATE]]
    assert not lost.any(), np.flatnonzero(lost.any(axis=1))


def test_batch_equals_step_through_steer_ramps(slalom):
    df, _ = slalom
    assert_batch_equals_step(resample(df, 50.0).iloc[:400].reset_index(drop=True))


def test_the_lateral_pair_after_an_outage_is_no_spike():
    """paper-mu-jump (the fault matrix's file) with a_y and the yaw rate NaN for 2 s while
    the car corners: the readings after the outage are re-locked on, not judged on the line
    of the two readings before it (2 s old); truth: the run is clean outside the outage,
    so no a_y or yaw-rate spike flag may follow it."""
    from tireforce.simulator import simulate

    df = simulate("paper-mu-jump", seed=12, duration=20.0).data
    t = df["t"].to_numpy()
    out = (t >= 9.0) & (t < 11.0)
    bad = df.copy()
    bad.loc[out, ["ay", "yaw_rate"]] = np.nan
    tt, flags, ok, z = guard_flags(bad)
    after = (tt >= 11.0) & (tt < 12.0)
    lost = after[:, None] & ~ok[:, [AY, YAW_RATE]] & np.isfinite(z[:, [AY, YAW_RATE]])
    assert not lost.any(), tt[lost.any(axis=1)]
    assert not np.any(flags[after] & SPIKE)
