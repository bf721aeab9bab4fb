"""Sideslip consistency on the evaluation issue's foreign plants, at 50, 100 and 200 Hz.

The axle tire family is identified as the estimator identifies it: on the cross-plant
protocol's training family (``sedan-mf``, the Table 4 vehicle file) for the
``sedan-foreign-mf`` test family (perturbed cars with other Magic Formula tires), and on the
``randomised`` mix around the BMW 320i data sheet for the CommonRoad multi-body plant (a
simulator nobody here wrote, :mod:`tireforce.simulator.foreign`). Truth is the simulators'
``true_u`` / ``true_v``; the bounds are chi-square quantiles (scipy.stats.chi2).

The consistency tests use the families' first two test runs (moderate manoeuvres). The
limit runs on ice of ``sedan-foreign-mf`` do **not** meet issue 13's goals (results/
sideslip.json, ``foreign``): the observer's friction state learns mu only once an axle
reaches its peak at that friction, and until then (and with the foreign tire's other peak
shape) the other axle's slip is read at too high a friction;
:func:`test_beta_on_an_ice_limit_run` records that as an expected failure (max error 5.6
deg, was 10 deg before the friction state).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers.sideslip import SideslipObserver, identify
from tireforce.params import load_vehicle
from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file
from tireforce.simulator.plants import plant_mix, randomised_training_mix

RATES = (50.0, 100.0, 200.0)


def _inputs(df):
    return df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]


@pytest.fixture(scope="module")
def results():
    """(truth frames, observer outputs) per (plant, rate)."""
    t4 = load_vehicle()
    sedan = identify([r.simulate().data for r in plant_mix("sedan-mf", "train", 3)], t4)
    bmw = vehicle_file()
    cr_train, _ = randomised_training_mix(bmw, runs=3, seed=0)
    cr = identify(cr_train, bmw)
    res = {}
    for rate in RATES:
        runs = [replace(r, scenario=replace(r.scenario, output_rate=rate)).simulate().data
                for r in plant_mix("sedan-foreign-mf", "test", 2)]  # fmt: skip
        obs = SideslipObserver(t4, sedan)
        res["sedan-foreign-mf", rate] = (runs, [obs.run(_inputs(df)) for df in runs])
        runs = [simulate_foreign(r, seed=0, output_rate=rate) for r in FOREIGN_RUNS[:2]]
        obs = SideslipObserver(bmw, cr)
        res["commonroad-mb", rate] = (runs, [obs.run(_inputs(df)) for df in runs])
    return res


def _nees(runs, outs):
    out = []
    for df, o in zip(runs, outs, strict=True):
        u, v = df["true_u"].to_numpy(), df["true_v"].to_numpy()
        beta = np.arctan2(v, np.maximum(np.abs(u), 0.1))
        e = o["beta"].to_numpy() - beta
        out.append(((e / o["beta_sigma"].to_numpy()) ** 2)[u >= 5.0])
    return np.concatenate(out)


@pytest.mark.parametrize("plant", ["sedan-foreign-mf", "commonroad-mb"])
@pytest.mark.parametrize("rate", RATES)
def test_beta_nees_and_nis_inside_chi2_bounds(results, plant, rate):
    runs, outs = results[plant, rate]
    nees = _nees(runs, outs)
    lo, hi = chi2.ppf([0.025, 0.975], df=1)
    # most of the time inside the two-sided 95 % interval, rarely overconfident
    assert np.mean((nees >= lo) & (nees <= hi)) >= 0.85
    assert np.mean(nees > hi) <= 0.1
    nis = np.concatenate([o["nis"].to_numpy() for o in outs])
    dof = np.concatenate([o["nis_dof"].to_numpy() for o in outs])
    ok = dof > 0
    lo_n, hi_n = chi2.ppf(0.025, df=dof[ok]), chi2.ppf(0.975, df=dof[ok])
    assert np.mean((nis[ok] >= lo_n) & (nis[ok] <= hi_n)) >= 0.6
    assert np.mean(nis[ok] <= hi_n) >= 0.75


@pytest.mark.parametrize("plant", ["sedan-foreign-mf", "commonroad-mb"])
def test_beta_error_rate_independent(results, plant):
    """The same runs at 50 and 200 Hz: beta RMSE within 10 % of its 100 Hz value (+0.01 deg)."""
    rmse = {}
    for rate in RATES:
        runs, outs = results[plant, rate]
        nees_free = []
        for df, o in zip(runs, outs, strict=True):
            u, v = df["true_u"].to_numpy(), df["true_v"].to_numpy()
            e = o["beta"].to_numpy() - np.arctan2(v, np.maximum(np.abs(u), 0.1))
            nees_free.append(e[u >= 5.0])
        rmse[rate] = np.rad2deg(np.sqrt(np.mean(np.concatenate(nees_free) ** 2)))
    assert rmse[50.0] <= 1.1 * rmse[100.0] + 0.01, rmse
    assert rmse[200.0] <= 1.1 * rmse[100.0] + 0.01, rmse


@pytest.mark.xfail(
    strict=True,
    reason="issue 13 goal not met: beta max error on an ice limit run "
    "of sedan-foreign-mf is ~5.6 deg (friction state learnt only at an axle's peak)",
)
def test_beta_on_an_ice_limit_run():
    t4 = load_vehicle()
    model = identify([r.simulate().data for r in plant_mix("sedan-mf", "train", 3)], t4)
    run = plant_mix("sedan-foreign-mf", "test", 4)[3]  # sine steer on ice, mu 0.25, at the limit
    df = run.simulate().data
    out = SideslipObserver(t4, model).run(_inputs(df))
    u = df["true_u"].to_numpy()
    beta = np.arctan2(df["true_v"].to_numpy(), np.maximum(np.abs(u), 0.1))
    err = np.rad2deg(np.abs(out["beta"].to_numpy() - beta)[u >= 5.0])
    assert err.max() <= 1.5  # issue 13: max error <= 1.5 deg on limit runs
