"""Friction gate, road classifier, physics cross-check and feature sets."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.forces.features import BASE_NAMES, FEATURE_SETS, module_inputs
from tireforce.friction import FrictionSettings, friction_kernel, mu_confidence, sigma_table
from tireforce.friction.gate import SIGMA_EDGES
from tireforce.road import (
    RoadSettings,
    nearest_road,
    road_kernel,
)


def _run_friction(mu_raw, accel, u=20.0, dt=0.01, settings=None):
    s = settings or FrictionSettings()
    st = np.zeros(6)
    values = np.full(len(SIGMA_EDGES) - 1, 0.05)
    out = np.zeros(3)
    res = []
    for k, (m, a) in enumerate(zip(mu_raw, accel, strict=True)):
        friction_kernel(m, a, u, k * dt, False, st, s.to_array(), SIGMA_EDGES, values, out)
        res.append(out.copy())
    return np.array(res)


def test_friction_holds_while_unobservable_and_sigma_grows():
    mu_raw = np.r_[np.full(100, 0.6), np.full(200, 0.2)]
    accel = np.r_[np.full(100, 0.3), np.full(200, 0.01)]  # excitation stops at 1 s
    r = _run_friction(mu_raw, accel)
    assert r[99, 0] == pytest.approx(0.6, abs=1e-3)
    assert np.all(r[100:, 0] == r[99, 0])  # held, the raw 0.2 is ignored
    assert np.all(r[100:, 2] == 0) and np.all(r[:100, 2] == 1)
    assert r[-1, 1] > r[101, 1] > r[99, 1]
    assert r[-1, 1] <= FrictionSettings().sigma_max


def test_friction_filter_follows_a_jump_with_its_time_constant():
    mu_raw = np.r_[np.full(100, 0.85), np.full(200, 0.25)]
    r = _run_friction(mu_raw, np.full(300, 0.3))
    # first order, tau = 0.15 s: 63 % of the step after 15 samples
    assert r[114, 0] == pytest.approx(0.85 - 0.6 * (1 - np.exp(-1)), abs=0.02)
    assert r[-1, 0] == pytest.approx(0.25, abs=1e-3)


def test_friction_prior_before_first_observable_sample():
    r = _run_friction(np.full(10, 0.3), np.full(10, 0.0))
    assert np.all(r[:, 0] == FrictionSettings().mu_prior)
    assert np.all(r[:, 1] == FrictionSettings().sigma_max)


def test_sigma_table_and_confidence():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1, 5000)
    err = rng.normal(0, 1, 5000) * np.where(a < 0.2, 0.2, 0.02)
    tab = sigma_table(a, err)
    assert tab[0] > 5 * tab[-2]
    assert mu_confidence(0.0) == 1.0 and mu_confidence(0.3) == 0.0


def _run_road(mu_hat, observable=None, dt=0.01, settings=None):
    protos = np.array([0.85, 0.6, 0.25])
    s = settings or RoadSettings()
    st = np.zeros(6)
    out = np.zeros(3)
    res = []
    obs = np.ones(len(mu_hat), bool) if observable is None else observable
    for k, m in enumerate(mu_hat):
        road_kernel(m, obs[k], k * dt, protos, s.to_array(), st, out)
        res.append(out.copy())
    return np.array(res)


def test_road_switches_after_dwell_on_a_jump():
    mu = np.r_[np.full(100, 0.85), np.full(100, 0.25)]
    r = _run_road(mu)
    road = r[:, 0].astype(int)
    assert np.all(road[:100] == 0)
    switch = int(np.argmax(road == 2))
    assert switch == 100 + 20  # dwell 0.2 s
    assert np.all(road[switch:] == 2)
    # cross-fade weight ramps over 0.1 s
    assert r[switch, 2] == 0.0 and r[switch + 5, 2] == pytest.approx(0.5) and r[-1, 2] == 1.0
    assert r[switch, 1] == 0  # previous road


def test_road_does_not_chatter_around_a_midpoint():
    rng = np.random.default_rng(2)
    mu = 0.725 + rng.uniform(-0.025, 0.025, 1000)  # inside the hysteresis band
    road = _run_road(mu)[:, 0]
    assert np.all(road == road[0])  # the first decision is kept: no chatter
    # alternating excursions shorter than the dwell do not switch either
    mu2 = np.where((np.arange(1000) // 10) % 2 == 0, 0.85, 0.6)
    assert np.all(_run_road(mu2)[:, 0] == 0)


def test_road_holds_while_unobservable():
    mu = np.r_[np.full(50, 0.85), np.full(200, 0.25)]
    obs = np.r_[np.ones(50, bool), np.zeros(200, bool)]
    assert np.all(_run_road(mu, obs)[:, 0] == 0)


def test_nearest_road_snaps_snow_to_ice():
    assert nearest_road([0.9, 0.7, 0.5, 0.35, 0.1], [0.85, 0.6, 0.25]).tolist() == [0, 1, 1, 2, 2]


def test_feature_sets_follow_the_paper():
    assert module_inputs("paper", "fx") == (
        "delta_fl",
        "yaw_rate",
        "u",
        "ax",
        "ay",
        "alpha_fl",
        "alpha_rl",
        "alpha_fr",
        "alpha_rr",
        "mu",
    )  # S24
    assert module_inputs("paper", "fz")[5:9] == ("omega_fl", "omega_rl", "omega_fr", "omega_rr")
    assert len(module_inputs("paper", "mu")) == 8  # S25
    assert "mu" not in module_inputs("extended", "mu")
    assert module_inputs("extended", "fx", torque=True)[-5:-1] == tuple(
        f"torque_{w}" for w in ("fl", "fr", "rl", "rr")
    )
    for fs in FEATURE_SETS.values():
        for names in fs.values():
            assert set(names) <= set(BASE_NAMES)
    with pytest.raises(ValueError):
        module_inputs("nope", "fx")
