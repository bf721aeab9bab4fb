"""The slip-slope regression (sources S1-S4) and the return of an unobserved mu to its prior,
against the simulator's tire and the simulator's true mu (never the estimator's equations)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from _sims import sim
from benchmarks.friction_inputs import truth_inputs

from tireforce.friction.fusion import (
    INPUT_COLUMNS,
    FrictionFusion,
    FusionSettings,
    stiffness_priors,
)
from tireforce.friction.sources import (
    N_SLOPE_STATE,
    OBS_NONE,
    OBS_VALUE,
    SL_SCALE,
    SL_THETA,
    slope_forget,
    slope_mu_observation,
    slope_reset,
    slope_solve,
    slope_update,
)
from tireforce.road.posterior import RoadPosterior
from tireforce.simulator.tire import load_tire, magic_formula, tune_to_vehicle

DT = 0.01


def _window(mu, kappa_peak_share, vehicle, *, noise=0.005, outliers=0.0, seconds=2.0, seed=0):
    """Feed a slip sweep of the simulator's Magic Formula tire (0 to ``kappa_peak_share`` of
    the slip at its peak, and back) into one slip-slope window; returns (solution, state)."""
    tire = tune_to_vehicle(load_tire(), vehicle)
    fz = tire.fz_nominal
    grid = np.linspace(1e-4, 0.4, 4000)
    k_peak = grid[int(np.argmax(magic_formula(grid, 0.0, fz, mu, tire)[0]))]
    n = int(seconds / DT)
    kappa = kappa_peak_share * k_peak * np.sin(np.linspace(0.0, np.pi, n)) ** 2
    y = magic_formula(kappa, 0.0, fz, mu, tire)[0] / fz
    rng = np.random.default_rng(seed)
    y = y + rng.normal(0.0, noise, n)
    bad = rng.random(n) < outliers  # torque steps, quantised wheel speeds: far points
    y[bad] += rng.choice([-0.3, 0.3], bad.sum())
    c0 = stiffness_priors(vehicle)[0]
    sl = np.empty(N_SLOPE_STATE)
    slope_reset(sl, 0.003)
    sol = np.empty(8)
    for k in range(n):
        t = k * DT
        slope_forget(sl, t, 2.0)
        slope_update(sl, y[k], kappa[k], DT if k else 0.0, 2.0, 0.003, c0)
        slope_solve(sl, c0, 0.5, 0.003, 10.0, sol)
        sl[SL_THETA : SL_THETA + 3] = sol[:3]
    return sol, sl


def _mu(sol, sigma_slip=0.0):
    out = np.empty(5)
    slope_mu_observation(sol, 0.0, sigma_slip, 0.04, 0.15, 0.1, 2.0, out)
    return out


@pytest.mark.parametrize("mu", [0.35, 0.25])
def test_window_into_the_bend_reads_the_tires_mu(mu, vehicle):
    o = _mu(_window(mu, 0.7, vehicle)[0])
    assert o[0] == OBS_VALUE
    assert abs(o[1] - mu) <= 2.0 * o[2]
    assert abs(o[1] - mu) <= 0.2 * mu


def test_outliers_neither_move_mu_nor_set_the_scale(vehicle):
    clean, _ = _window(0.35, 0.7, vehicle)
    dirty, sl = _window(0.35, 0.7, vehicle, outliers=0.03)
    # 3 % of the points 0.3 off (RMS of the error about 0.05): the Huber scale stays near
    # the Gaussian noise (0.005 plus the brush shape's misfit), mu near the clean window's
    assert sl[SL_SCALE] <= 0.02
    assert abs(_mu(dirty)[1] - _mu(clean)[1]) <= 0.03


def test_small_slip_on_a_dry_road_carries_no_value(vehicle):
    # 20 % of the dry peak's slip: the curve is straight, mu is not seen (the slope is c)
    o = _mu(_window(0.85, 0.2, vehicle)[0])
    assert o[0] == OBS_NONE or o[2] >= 0.3


def test_slip_bias_larger_than_the_window_slip_carries_no_value(vehicle):
    # a speed reference error of 0.03 in the slip ratio: the window's slip is within it
    o = _mu(_window(0.35, 0.7, vehicle)[0], sigma_slip=0.03)
    assert o[0] == OBS_NONE


def test_batch_equals_step_with_the_slope_source(vehicle):
    df = sim("paper-mu-jump").iloc[1200:1800].reset_index(drop=True)
    inp = truth_inputs(df, seed=2)
    fusion = FrictionFusion(vehicle, FusionSettings(slope_window=1.0))
    batch = fusion.run(inp)
    fusion.reset()
    Z = inp.reindex(columns=list(INPUT_COLUMNS)).to_numpy(float)
    Z[:, -1] = 0.0
    rows = np.array([fusion.step(t, z) for t, z in zip(inp["t"], Z, strict=True)])
    np.testing.assert_allclose(batch.to_numpy(float), rows, atol=1e-9, rtol=0)


def test_unobserved_mu_returns_to_the_prior_and_the_road_to_unknown(vehicle):
    """The soak's latching: mu learnt on the 0.85 -> 0.35 step, then ten minutes of straight
    driving on dry asphalt (the run-in of the same run, repeated) where no tire shows mu."""
    df = sim("paper-mu-jump")
    jump = truth_inputs(df, seed=1)
    head = df[df["t"] < 1.2]
    reps = int(600.0 / 1.2)
    cruise = _tiled(truth_inputs(head.reset_index(drop=True), seed=2), reps,
                             float(df["t"].iloc[-1]) + DT)  # fmt: skip
    true_mu = np.concatenate([df["mu"].to_numpy(), np.tile(head["mu"].to_numpy(), reps)])
    inp = pd.concat([jump, cruise], ignore_index=True)
    out = FrictionFusion(vehicle).run(inp)
    road = RoadPosterior().run(inp["t"], out["mu"], out["mu_sigma"])
    t = inp["t"].to_numpy()
    t_end = float(df["t"].iloc[-1])
    mu = out["mu"].to_numpy()
    sig = out["mu_sigma"].to_numpy()
    at_end = int(np.searchsorted(t, t_end))
    assert abs(mu[at_end] - 0.35) <= 0.1  # learnt on the step
    ten = int(np.searchsorted(t, t_end + 10.0))
    assert abs(mu[ten] - mu[at_end]) <= 0.05  # held for seconds ...
    assert sig[ten] > sig[at_end]  # ... with a growing sigma
    late = t >= t_end + 300.0
    assert np.all(np.abs(mu[late] - true_mu[late]) <= 0.05)  # the prior regained weight
    cruising = t >= t_end + 5.0
    assert not out["mu_observable"].to_numpy()[cruising].any()
    assert set(road["road_type"].to_numpy()[cruising]) == {"unknown"}


def _tiled(frame, reps, t0):
    """``frame`` repeated ``reps`` times with continuous time stamps from ``t0``."""
    dt = float(np.median(np.diff(frame["t"])))
    n = len(frame)
    out = pd.concat([frame] * reps, ignore_index=True)
    out["t"] = t0 + dt * np.arange(n * reps)
    return out
