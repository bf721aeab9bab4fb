"""Faults never move mu or the road: injected into the sensor columns of a simulated run
and carried through today's honest chain (guard + EKF slips, PhysObs forces)."""

from __future__ import annotations

import numpy as np
import pytest
from _sims import sim
from benchmarks.friction_inputs import estimated_inputs, with_sigmas

from tireforce.friction.fusion import FrictionFusion, FusionSettings
from tireforce.road.classifier import DEFAULT_ROAD_TYPES, nearest_road
from tireforce.road.posterior import RoadPosterior

# the honest inputs' error, as the benchmark measures it on validation runs
SIGMAS = {"fx": 256.0, "fy": 157.0, "slip_ratio": 0.045, "slip_angle": 0.019}


def _estimate(df, vehicle, settings=None):
    inp = with_sigmas(estimated_inputs(df, vehicle), SIGMAS)
    out = FrictionFusion(vehicle, settings).run(inp)
    road = RoadPosterior().run(inp["t"], out["mu"], out["mu_sigma"])
    return out, road


def _spikes(df):
    df = df.copy()
    rng = np.random.default_rng(0)
    idx = rng.choice(len(df), 30, replace=False)
    # ten times each channel's noise level
    for col, noise in (("ax", 0.5), ("ay", 0.5), ("yaw_rate", 0.02), ("omega_fl", 1.0)):
        df.loc[idx, col] += 10 * noise * rng.choice([-1.0, 1.0], idx.size)
    return df


def _dead_wheel_sensor(df):
    df = df.copy()
    df.loc[(df["t"] > 8) & (df["t"] < 10), "omega_fl"] = 0.0  # on dry asphalt
    df.loc[(df["t"] > 20) & (df["t"] < 22), "omega_rr"] = 0.0  # on snow
    return df


@pytest.mark.parametrize("fault", [_spikes, _dead_wheel_sensor])
def test_faults_do_not_move_mu_or_road(fault, vehicle):
    df = sim("paper-mu-jump")
    clean, clean_road = _estimate(df, vehicle)
    out, road = _estimate(fault(df), vehicle)
    _assert_not_poisoned(df, clean, clean_road, out, road)


@pytest.mark.parametrize("fault", [_spikes, _dead_wheel_sensor])
def test_faults_do_not_move_mu_through_the_slip_slope_source(fault, vehicle):
    # the slip-slope windows are fed inside the guard's gate, like every source
    settings = FusionSettings(slope_window=2.0)
    df = sim("paper-mu-jump")
    clean, clean_road = _estimate(df, vehicle, settings)
    out, road = _estimate(fault(df), vehicle, settings)
    _assert_not_poisoned(df, clean, clean_road, out, road)


def _assert_not_poisoned(df, clean, clean_road, out, road):
    """A fault may cost information (sigma grows, the road may read "unknown"), but it
    must not make mu or the road wrong: the faulted run's error exceeds the clean run's by
    more than 0.05 on at most 2 % of the samples, it ends where the clean run ends, and
    every road class it names is the true one or the clean run's."""
    mu = df["mu"].to_numpy()
    worse = np.abs(out["mu"].to_numpy() - mu) - np.abs(clean["mu"].to_numpy() - mu)
    assert np.mean(worse > 0.05) <= 0.02
    assert abs(out["mu"].iloc[-1] - clean["mu"].iloc[-1]) <= 0.03
    names = np.array([n for n, _ in DEFAULT_ROAD_TYPES])
    truth = names[nearest_road(mu, [m for _, m in DEFAULT_ROAD_TYPES])]
    said = road["road_type"].to_numpy()
    named = said != "unknown"
    ok = (said == truth) | (said == clean_road["road_type"].to_numpy())
    if named.any():  # a run that names no road ("unknown" throughout) names none wrongly
        assert np.mean(ok[named]) >= 0.95


def _standstill(df):
    """Three seconds of a car standing (wheel speeds, speed, motion read zero)."""
    df = df.copy()
    still = (df["t"] > 20) & (df["t"] < 23)
    cols = ["ax", "ay", "yaw_rate", "u", *(f"omega_{w}" for w in ("fl", "fr", "rl", "rr"))]
    cols += [f"torque_{w}" for w in ("fl", "fr", "rl", "rr")]
    df.loc[still, cols] = 0.0
    return df


def test_standstill_holds_mu_and_road(vehicle):
    df = sim("paper-mu-jump")
    clean, clean_road = _estimate(df, vehicle)
    out, road = _estimate(_standstill(df), vehicle)
    still = ((df["t"] > 20) & (df["t"] < 23)).to_numpy()
    mu = out["mu"].to_numpy()
    # held: over 3 s only the return to the prior (minutes: FusionSettings.prior_time) moves
    # it, by far less than a poisoned estimate would (up to 0.6)
    assert np.ptp(mu[still]) <= 0.02
    assert not out["mu_observable"].to_numpy()[still].any()
    assert np.all(np.diff(out["mu_sigma"].to_numpy()[still]) >= -1e-12)  # sigma grows
    assert len(set(road["road_type"].to_numpy()[still])) == 1
    _assert_not_poisoned(df, clean, clean_road, out, road)


def test_a_bridged_bias_step_does_not_stop_the_update_but_other_exclusions_do():
    """A bias step of a_x raises implausible_input to the end of the file while the EKF
    bridges a_x: the update goes on; a spike or a wheel-speed fault on the row stops it."""
    from tireforce.friction.fusion import effective_fault_mask, fault_mask
    from tireforce.types import FLAG_BITS as F

    mask = fault_mask()
    bias = F["bias_step"] | F["implausible_input"]
    assert effective_fault_mask(bias, mask) & bias == 0
    for other in ("spike", "wheel_speed_fault", "unit_change"):
        row = bias | F[other]
        assert effective_fault_mask(row, mask) & row != 0, other
    # an exclusion without a bias step, and a missing channel with one, stop the update
    assert effective_fault_mask(F["implausible_input"], mask) & F["implausible_input"] != 0
    row = bias | F["missing_input"]
    assert effective_fault_mask(row, mask) & row != 0
