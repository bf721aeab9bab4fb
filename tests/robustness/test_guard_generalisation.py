"""Unseen fault variants through the whole input guard: other plants, onsets, sizes, rates.

The detectors' thresholds were chosen on the validation runs of the four plant families
(``python -m benchmarks.fault_matrix --generalise validation``). These tests take one
test-split run of each family and a CommonRoad multi-body run (a plant that is not ours),
at 50, 100 and 200 Hz, and inject faults at onsets and sizes the fault matrix does not
use. Expectations come from the injection (which rows are corrupt) and the simulator's
truth (when the car corners, when it slides), not from the detectors' equations:

* clean runs: no ``bias_step`` and no ``unit_change`` row;
* a_y switched to g while the car corners (|true a_y| > 2 m/s^2): every row from the
  onset on invalid within 0.1 s (issue 15's latency), at every rate;
* a_y switched to g anywhere: every row invalid within 1 s on every run but the
  documented exception (:func:`test_ay_in_g_anywhere_within_a_second`);
* a_x bias +-0.5 m/s^2 (the matrix's size) where the second after the onset is
  observable from the kinematics (truth: |a_y| < 4 m/s^2, sideslip below 1.1 deg,
  |du/dt| < 2 m/s^2, u > 3 m/s: a_x = du/dt there): every row invalid within 1 s; never
  a bias flag before the onset;
* 10-sigma yaw-rate spikes placed in the run's fastest yaw transients: those excluded
  are flagged; most are excluded (all: a strict xfail with the measured count);
* batch == sample by sample to 1e-9 on a faulted 50 Hz run.
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import assert_batch_equals_step

from tireforce.faults import (
    GENERALISATION,
    GuardRun,
    _noise_std,
    guard_flags,
    resample,
    score_variant,
)
from tireforce.params.vehicle import GRAVITY
from tireforce.sensors.guard import CHANNELS, YAW_RATE
from tireforce.types import FLAG_BITS

RATES = (50.0, 100.0, 200.0)
BIAS = FLAG_BITS["bias_step"]
UNIT = FLAG_BITS["unit_change"]


@pytest.fixture(scope="module")
def runs():
    """One test-split run of each plant family and a CommonRoad sine at 80 km/h."""
    from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file
    from tireforce.simulator.plants import FAMILIES, plant_mix

    out = []
    for fam in FAMILIES:
        r = plant_mix(fam, "test", 1, seed=7)[0]
        out.append(GuardRun(r.name, fam, r.simulate().data, r.plant.vehicle_file))
    r = next(x for x in FOREIGN_RUNS if x.name == "cr-mb-sine-80")
    out.append(GuardRun(r.name, "commonroad", simulate_foreign(r, seed=7), vehicle_file()))
    return out


@pytest.fixture(scope="module")
def clean(runs):
    """Each run at each rate and its clean flags: {(name, rate): (run, data, flags)}."""
    out = {}
    for run in runs:
        for rate in RATES:
            df = resample(run.data, rate)
            _, flags, _, _ = guard_flags(df, run.vehicle)
            out[run.name, rate] = (run, df, flags)
    return out


def test_clean_runs_raise_no_bias_or_unit_flag(clean):
    for (name, rate), (_, _df, flags) in clean.items():
        assert not np.any(flags & BIAS), (name, rate)
        assert not np.any(flags & UNIT), (name, rate)


def test_ay_in_g_while_cornering_is_flagged_within_0_1_s(clean):
    inject = GENERALISATION["ay_in_g"][0]
    n = 0
    for (name, rate), (run, df, flags) in clean.items():
        t = df["t"].to_numpy()
        corner = np.flatnonzero(
            (np.abs(df["true_ay"].to_numpy()) > 2.0) & (t > t[0] + 2.0) & (t < t[-1] - 1.5)
        )
        for k in (0.2, 0.5, 0.8):
            if not corner.size:
                continue
            v = inject(df, None, GRAVITY, onset=t[corner[int(k * (corner.size - 1))]])
            s = score_variant(v, flags, run.vehicle)
            assert s["latency"] <= 0.1 + 1e-9, (name, rate, v.onset, s)
            assert s["valid_while_corrupt"] == 0, (name, rate, v.onset, s)
            n += 1
    assert n >= 30  # four of the five runs corner


def test_ay_in_g_anywhere_within_a_second(clean):
    """Onsets at 30/50/70 % of the file, wherever the car is then. Within 0.1 s on most;
    the exception is measured: the randomised plant's run switches at 50 % in a slow
    slalom of small a_y (no step to see, u r never still long enough for the noise test,
    |u r| under the kinematic test's excitation): 3.7 s there."""
    inject = GENERALISATION["ay_in_g"][0]
    fast = slow = 0
    for (name, rate), (run, df, flags) in clean.items():
        t = df["t"].to_numpy()
        for k in (0.3, 0.5, 0.7):
            v = inject(df, None, GRAVITY, onset=t[0] + k * (t[-1] - t[0]))
            s = score_variant(v, flags, run.vehicle)
            fast += s["latency"] <= 0.1 + 1e-9
            if not (name.startswith("randomised") and k == 0.5):
                assert s["latency"] <= 1.0, (name, rate, k, s)
            slow += s["latency"] > 1.0
    assert fast >= 0.75 * 45, fast
    assert slow <= 3, slow


def _observable(df, t0, span=1.0):
    """Share of [t0, t0 + span) in which a_x = du/dt holds (from the truth columns)."""
    t = df["t"].to_numpy()
    u = df["true_u"].to_numpy()
    udot = np.gradient(u, t)
    beta = np.abs(df["true_v"].to_numpy() / np.maximum(u, 1.0))
    good = (np.abs(df["true_ay"].to_numpy()) < 4.0) & (beta < 0.02) & (np.abs(udot) < 2.0)
    good &= u > 3.0
    m = (t >= t0) & (t < t0 + span)
    return float(good[m].mean())


def test_ax_bias_of_the_matrix_size_flagged_within_a_second_where_observable(clean):
    inject = GENERALISATION["ax_bias"][0]
    n = 0
    for (name, rate), (run, df, flags) in clean.items():
        t = df["t"].to_numpy()
        for mag in (-0.5, 0.5):
            for k in (0.3, 0.5, 0.7):
                t0 = t[0] + k * (t[-1] - t[0])
                v = inject(df, None, mag, onset=t0)
                tt, f, _, _ = guard_flags(v.data, run.vehicle)
                assert not np.any(f[tt < t0] & BIAS), (name, rate, mag, k)
                if _observable(df, t0) < 1.0:
                    continue
                s = score_variant(v, flags, run.vehicle)
                assert s["latency"] <= 1.0, (name, rate, mag, k, s)
                n += 1
    assert n >= 24


def _transient_yaw_spikes(df, rng):
    """20 spikes of 10 noise stds on the rows of the largest |yaw acceleration| (truth),
    3 samples apart at least: a lane change's or a sine's steepest moments."""
    t = df["t"].to_numpy()
    rdot = np.abs(np.gradient(df["true_yaw_rate"].to_numpy(), t))
    rdot[(t < t[0] + 2.0)] = 0.0
    pick = []
    for i in np.argsort(rdot)[::-1]:
        if all(abs(i - j) >= 3 for j in pick):
            pick.append(i)
        if len(pick) == 20:
            break
    pick = np.sort(pick)
    sigma = max(_noise_std(df["yaw_rate"].to_numpy()), 0.005)
    bad = df.copy()
    bad.loc[pick, "yaw_rate"] += 10.0 * sigma * rng.choice([-1.0, 1.0], size=pick.size)
    return bad, pick, float(rdot[pick].min())


def _transient_spikes_missed(clean):
    rng = np.random.default_rng(5)
    missed = {}
    for (name, rate), (run, df, _) in clean.items():
        bad, pick, rdot_min = _transient_yaw_spikes(df, rng)
        assert rdot_min > 0.15, (name, rdot_min)  # a transient
        _, f, ok, _ = guard_flags(bad, run.vehicle)
        excluded = ~ok[pick, YAW_RATE]
        assert np.all(f[pick][excluded] & FLAG_BITS["spike"]), (name, rate)
        missed[name, rate] = int(np.count_nonzero(~excluded))
    return missed


def test_yaw_spikes_in_the_fastest_yaw_transients_are_mostly_excluded(clean):
    """A regression floor, not the goal: 298 of the 300 spikes excluded (284 before the
    lateral pair's predictors took the steer's linear response as their input and a gyro
    jump that a_y does not follow met a tighter gate, 269 before they re-locked on their
    slope; the misses on the MF sedan and the randomised plant at 50 Hz);
    the sine on CommonRoad's multi-body plant and the foreign-MF sedan lose none."""
    missed = _transient_spikes_missed(clean)
    assert sum(missed.values()) <= 0.02 * 20 * len(missed), missed
    for key, m in missed.items():
        if key[0] == "cr-mb-sine-80" or key[0].startswith("sedan-foreign-mf"):
            assert m == 0, (key, m)


@pytest.mark.xfail(
    strict=True,
    reason="issue 15's goal (every spike excluded) in the steepest yaw transients: the "
    "gyro's level + trend predictor lags the yaw acceleration there by several noise "
    "stds; 2 of 300 spikes pass (one each on the MF sedan and the randomised plant at "
    "50 Hz; 16 before the steer's linear single-track "
    "response became the lateral pair's input, re-locks asked for three readings in line "
    "and a gyro jump a_y does not follow met a tighter gate; 31 before the pair re-locked "
    "on its slope). Left, on validation: a predictor lagging a steep ramp by more than the "
    "spike is tall (it lands back near the stale prediction), and at 50 Hz a 10-sigma "
    "spike is ~5.4 stds of the fast predictor's innovation on a noisy gyro. Tried before: "
    "the rear wheel-speed yaw rate (its innovation std is ~4x the gyro's on the production "
    "sensors); regressed on the a_y innovation over u and the steer increments, the gyro's "
    "prediction error there shrinks by ~5 % in std on the validation runs)",
)
def test_yaw_spikes_in_the_fastest_yaw_transients_are_all_excluded(clean):
    missed = _transient_spikes_missed(clean)
    assert sum(missed.values()) == 0, missed


def test_faulted_run_batch_equals_step(clean):
    run, df, _ = clean[next(k for k in clean if k[1] == 50.0)]
    t = df["t"].to_numpy()
    bad = GENERALISATION["ay_in_g"][0](df, None, GRAVITY, onset=t[len(t) // 2]).data
    bad = GENERALISATION["yaw_rate_spikes"][0](bad, np.random.default_rng(2), 10.0).data
    bad = GENERALISATION["ax_bias"][0](bad, None, 0.5, onset=t[len(t) // 3]).data
    assert CHANNELS.index("yaw_rate") == YAW_RATE
    assert_batch_equals_step(bad)
