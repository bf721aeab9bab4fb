"""The input guard's scale-change, spike and file-level unit checks on simulator data.

Expectations come from the injected faults (which rows are corrupt, by how much) and the
simulator's truth (when the brakes come on), not from the detectors' equations:

* a_y read in g from some point on: on a straight, named from its noise within 0.2 s
  and excluded; once a cornering confirms it, converted and latched to the end;
* 10 sigma spikes in a_x and the yaw rate: every spiked sample excluded; a braking
  onset (a_x and the wheel speeds jump together) is not a spike;
* steer angles in degrees from mid-file: accepted by the file-level check (the guard
  flags them per row), in degrees throughout: refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from _detect import assert_batch_equals_step, detect

from tireforce.errors import DataContractError
from tireforce.faults import FAULTS, guard_flags
from tireforce.io.tabular import check_plausibility
from tireforce.params.vehicle import GRAVITY
from tireforce.sensors.guard import AX, AY, CHANNELS, YAW_RATE
from tireforce.simulator import simulate
from tireforce.types import FLAG_BITS

UNIT = FLAG_BITS["unit_change"]
SPIKE = FLAG_BITS["spike"]


def _rate(df, rate):
    if rate == 50:
        return df.iloc[::2].reset_index(drop=True)
    if rate == 200:
        return FAULTS["rate_200hz"].inject(df, None).data
    return df


@pytest.fixture(scope="module")
def runs():
    return {
        name: simulate(name, seed=23, duration=12.0).data
        for name in ("split-mu-brake", "iso3888-2", "brake-in-turn", "paper-mu-jump")
    }


def _in_g_from(df, t0):
    out = df.copy()
    after = df["t"].to_numpy() >= t0
    out.loc[after, "ay"] = df.loc[after, "ay"] / GRAVITY
    return out, after


@pytest.mark.parametrize("rate", [100, 50])
def test_ay_in_g_on_a_straight_is_named_from_its_noise(runs, rate):
    """A straight stop: u r ~ 0, no kinematic relation tells g from m/s^2; a_y's noise
    drops by g and names it within 0.2 s; to the end a_y is flagged (rows invalid) and
    converted back to the clean m/s^2 reading."""
    df = _rate(runs["split-mu-brake"], rate)
    t0 = float(df["t"].iloc[0] + 0.4 * (df["t"].iloc[-1] - df["t"].iloc[0]))
    bad, after = _in_g_from(df, t0)
    t, flags, ok, Z = detect(bad)
    named = np.flatnonzero(after & ((flags & UNIT) != 0))
    assert named.size and t[named[0]] - t0 <= 0.2, t[named[0]] - t0 if named.size else None
    later = after & (t >= t0 + 0.2)
    assert np.all(flags[later] & UNIT)
    assert np.all(flags[later] & FLAG_BITS["implausible_input"])  # valid false
    use = later & ok[:, AY]
    assert use.sum() > 0.95 * later.sum()
    np.testing.assert_allclose(Z[use, AY], df["ay"].to_numpy()[use], rtol=1e-12, atol=1e-12)
    # the clean run has none of it
    _, flags_c, _, _ = detect(df)
    assert not np.any(flags_c & UNIT)


def test_ay_in_g_is_latched_once_a_cornering_confirms_it(runs):
    """g from before the lane change on: confirmed in the lane change, converted back to
    m/s^2 and flagged on every row to the end, the straight after it included."""
    df = runs["iso3888-2"]
    t = df["t"].to_numpy()
    ur = df["u"].to_numpy() * df["yaw_rate"].to_numpy()
    t_turn = t[np.flatnonzero(np.abs(ur) > 3.0)[0]]
    bad, after = _in_g_from(df, t_turn - 0.5)
    tt, flags, ok, Z = detect(bad)
    conv = np.flatnonzero(after & ok[:, AY] & ((flags & UNIT) != 0))
    assert conv.size, "never converted"
    rest = np.arange(conv[0], len(tt))
    assert tt[-1] - tt[conv[0]] > 3.0  # a long straight follows
    assert np.all(flags[rest] & UNIT)
    # converted rows read the clean a_y again (the injected division undone)
    okr = rest[ok[rest, AY]]
    assert okr.size > 0.9 * rest.size
    np.testing.assert_allclose(Z[okr, AY], df["ay"].to_numpy()[okr], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("rate", [50, 200])
def test_clean_runs_raise_no_unit_change_at_other_rates(runs, rate):
    for name, df in runs.items():
        _, flags, _, _ = detect(_rate(df, rate))
        assert not np.any(flags & UNIT), name


@pytest.mark.parametrize("name", ["split-mu-brake", "iso3888-2", "brake-in-turn", "paper-mu-jump"])
def test_ten_sigma_spikes_are_all_excluded(runs, name):
    """Every spiked sample excluded, except an a_x spike in the first 0.1 s of a brake
    application: a_x and the wheel speeds are all jumping then, and one sample cannot
    tell a spike from the onset (the price of not calling every onset a spike). The lane
    change included: its yaw acceleration no longer widens the yaw-rate gate past the
    spikes (``tau_level_yaw``)."""
    df = runs[name]
    inj = FAULTS["spikes"].inject(df, np.random.default_rng(1))
    spiked = inj.data["ax"].to_numpy() != df["ax"].to_numpy()
    assert spiked.sum() == 20
    t = df["t"].to_numpy()
    excused = np.zeros(len(t), bool)
    for i in _brake_onsets(df):
        excused |= (t >= t[i]) & (t < t[i] + 0.1)
    _, flags, ok, _ = detect(inj.data)
    assert not ok[spiked, YAW_RATE].any(), name
    assert not ok[spiked & ~excused, AX].any(), name
    assert np.all(flags[spiked & ~excused] & SPIKE), name
    assert np.count_nonzero(spiked & excused) <= 2


def _brake_onsets(df):
    """Rows where the brakes are applied (truth brake torque or the hub torques below
    -200 N m) after at least 0.5 s off."""
    torque = df[[c for c in df.columns if c.startswith("true_brake_torque")]].to_numpy()
    hub = df[[c for c in df.columns if c.startswith("torque_")]].to_numpy()
    on = (np.abs(torque).max(axis=1) > 200.0) | (hub.min(axis=1) < -200.0)
    off = (np.abs(torque).max(axis=1) < 50.0) & (hub.min(axis=1) > -50.0)
    free = np.convolve(off, np.ones(50), mode="full")[: len(off)] >= 50
    return np.flatnonzero(on[1:] & free[:-1]) + 1


def test_braking_onset_is_not_a_spike(runs):
    """The brakes come on (truth brake torque or the hub torques going negative): a_x
    and all four wheel speeds jump together in the same samples; that is motion, not
    five spikes."""
    for name in ("brake-in-turn", "split-mu-brake"):
        df = runs[name]
        t = df["t"].to_numpy()
        onsets = _brake_onsets(df)
        assert onsets.size, name
        _, flags, _, _ = detect(df)
        for i in onsets:
            near = (t >= t[i] - 0.05) & (t < t[i] + 0.1)
            assert not np.any(flags[near] & SPIKE), (name, t[i])


def test_steer_degrees_mid_file_is_accepted_whole_file_refused(runs):
    for name in ("iso3888-2", "paper-mu-jump", "brake-in-turn"):
        df = runs[name]
        check_plausibility(FAULTS["steer_degrees_mid"].inject(df, None).data)
        with pytest.raises(DataContractError, match="degrees"):
            check_plausibility(FAULTS["steer_degrees"].inject(df, None).data)


def test_scale_and_spike_detectors_batch_equals_step(runs):
    df, _ = _in_g_from(runs["split-mu-brake"], 5.0)
    df = FAULTS["spikes"].inject(df, np.random.default_rng(3)).data
    assert_batch_equals_step(df)


def test_steer_degrees_mid_file_through_the_guard_stage(runs):
    """Through the whole input guard (plausibility + detectors): degree readings above the
    guard's 1.2 rad are evidence for the unit test, not hidden from it; once named, every
    row is flagged (invalid) and the converted angle is usable and equals the clean one."""
    df = runs["paper-mu-jump"]
    inj = FAULTS["steer_degrees_mid"].inject(df, None)
    _, flags, ok, z = guard_flags(inj.data)
    t = inj.data["t"].to_numpy()
    n = len(t)
    after = t >= inj.onset
    named = np.flatnonzero(after & ((flags & UNIT) != 0))
    assert named.size and t[named[0]] - inj.onset < 2.0
    bad = FLAG_BITS["implausible_input"] | UNIT
    assert np.all(flags[after & (t >= inj.onset + 0.1)] & bad)  # no row valid
    rest = np.arange(named[0], n)
    assert np.all(flags[rest] & UNIT)  # latched
    d = ok[rest][:, [CHANNELS.index("delta_fl"), CHANNELS.index("delta_fr")]]
    assert d.mean() > 0.99
    np.testing.assert_allclose(
        z[rest, CHANNELS.index("delta_fl")], df["delta_fl"].to_numpy()[rest], atol=1e-12
    )


def test_an_ice_spin_is_not_read_as_a_in_g():
    """A car spinning out on ice reads a_y << u r for a while, as a g signal would; its
    a_y then holds about 2.2 m/s^2 with r near 0, which in g would be a car cornering
    above 2 g. The clean run (simulator truth: mu 0.25, no fault injected) must not be
    converted to g; a genuine switch to g in the same run still is."""
    from tireforce.simulator.plants import plant_mix

    run = plant_mix("randomised", "validation", 4, seed=0)[3]  # sine at 82 km/h on ice
    df = run.simulate().data
    assert df["mu"].max() < 0.3 and np.abs(df["ay"]).max() > 2.0  # the spin is there
    _, flags, _, z = detect(df)
    converted = np.abs(z[:, AY] - df["ay"].to_numpy()) > 1e-12
    assert converted.sum() == 0
    assert ((flags & UNIT) != 0).sum() < 0.01 * len(df)
    t, flags_g, _, _ = detect(_in_g_from(df, 4.0)[0])
    assert ((flags_g & UNIT) != 0)[(t >= 5.0) & (t < 12.0)].mean() > 0.9
