"""The lateral pair's spike predictors take the steer's linear response as their input.

:func:`tireforce.sensors.detectors._steer_feedthrough`: a steer change moves a_y by C_f / m
and the yaw acceleration by a C_f / I_z (times the relaxed change of the road-wheel angle
and the share of that linear response a_y has shown lately), which a level + trend
predictor lags. Truth: the runs are clean (every spike flag on them is a false alarm),
and the injected rows.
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


def _ay_spike_rows(df, vehicle, **settings):
    import tireforce.sensors.stage as stage
    from tireforce.sensors.detectors import DetectorSettings

    if settings:
        orig = stage.DetectorSettings
        stage.DetectorSettings = lambda **k: DetectorSettings(**{**settings, **k})
    try:
        _, flags, ok, z = guard_flags(df, vehicle)
    finally:
        if settings:
            stage.DetectorSettings = orig
    return int(np.count_nonzero((flags & SPIKE != 0) & ~ok[:, AY] & np.isfinite(z[:, AY])))


def test_steer_input_lowers_the_ay_false_alarms_of_a_slalom_at_50_hz(slalom):
    """25 clean a_y readings excluded as spikes at 50 Hz without the steer input, 16 with it
    (the steer ramps' onsets, which the level + trend predictor lags)."""
    df, vehicle = slalom
    df = resample(df, 50.0)
    off = _ay_spike_rows(df, vehicle, steer_feedthrough=0.0)
    on = _ay_spike_rows(df, vehicle)
    assert on <= 16 and on < off, (on, off)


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
