"""Consistency of the sideslip observer against the simulator's truth on foreign plants.

The axle tire family is identified on the paper's Table 4 car (shipped 235/55R20 tire,
default sensors); the observer then runs on two other plants (other mass, geometry, tire
stiffness, peak and relaxation length, other sensor grades) at 50, 100 and 200 Hz. The
expectations come from the simulator's ``true_v``, ``true_sideslip`` and
``true_slip_angle_*`` and from chi-square quantiles (scipy.stats.chi2), never from the
observer's own equations.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from tireforce.contract import ESTIMATOR_INPUTS, WHEELS
from tireforce.observers.sideslip import SideslipObserver, identify
from tireforce.params import load_vehicle
from tireforce.simulator import draw_mix, load_tire, simulate

DURATION = 15.0  # s per run
RATES = (50.0, 100.0, 200.0)


def _plants():
    t4 = load_vehicle()
    tire = load_tire()
    hatch = t4.replace(
        name="hatch", mass=1300.0, yaw_inertia=1900.0, a=1.15, b=1.45, cg_height=0.50,
        track_front=1.55, track_rear=1.53, wheel_radius=0.32,
        cornering_stiffness_front=40000.0, cornering_stiffness_rear=38000.0,
    )  # fmt: skip
    wagon = t4.replace(
        name="wagon", mass=1750.0, yaw_inertia=2900.0, a=1.30, b=1.50, cg_height=0.60,
        track_front=1.60, track_rear=1.60, wheel_radius=0.34,
        cornering_stiffness_front=47000.0, cornering_stiffness_rear=45000.0,
        spring_rate_front=34000.0, spring_rate_rear=30000.0, anti_roll_front=30000.0,
        anti_roll_rear=12000.0,
    )  # fmt: skip
    return {
        "hatch": (hatch, replace(tire, p_dy1=0.95, sigma_alpha=0.4), "mtig710"),
        "wagon": (wagon, replace(tire, p_dy1=1.05, p_ey1=-0.7, sigma_alpha=0.3), "real-test"),
    }


def _runs(vehicle, tire, sensors, kind, indices, rate):
    out = []
    for i in indices:
        sc = replace(draw_mix(kind, i, seed=5, vehicle=vehicle), sensors=sensors, output_rate=rate)
        out.append(simulate(sc, vehicle=vehicle, tire=tire, seed=50 + i, duration=DURATION).data)
    return out


@pytest.fixture(scope="module")
def model():
    t4 = load_vehicle()
    train = _runs(t4, load_tire(), "default", "train-mix", range(6), 100.0)
    return identify(train, t4)


@pytest.fixture(scope="module")
def results(model):
    """Observer outputs on the foreign plants' runs, per (plant, rate)."""
    res = {}
    for name, (veh, tire, sensors) in _plants().items():
        obs = SideslipObserver(veh, model)
        for rate in RATES:
            runs = _runs(veh, tire, sensors, "test-mix", (0, 1, 2, 4), rate)
            # ground truth never reaches the observer: only the contract's inputs go in
            outs = [obs.run(df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]) for df in runs]
            res[name, rate] = (runs, outs)
    return res


def _cat(results, key, fn):
    runs, outs = results[key]
    return np.concatenate(
        [fn(df, out)[df["true_u"].to_numpy() >= 5.0] for df, out in zip(runs, outs, strict=True)]
    )


@pytest.mark.parametrize("plant", ["hatch", "wagon"])
@pytest.mark.parametrize("rate", RATES)
def test_nees_of_v_and_beta_inside_chi2_bounds(results, plant, rate):
    lo, hi = chi2.ppf([0.025, 0.975], df=1)
    for est, sig, truth in (("v", "v_sigma", "true_v"), ("beta", "beta_sigma", "true_sideslip")):
        nees = _cat(
            results,
            (plant, rate),
            lambda df, out, e=est, s=sig, t=truth: ((out[e] - df[t]) / out[s]).to_numpy() ** 2,
        )
        inside = np.mean((nees >= lo) & (nees <= hi))
        # most of the time inside the two-sided 95 % interval (measured 0.82-0.97), and
        # overconfident (above the upper bound) on at most a fifth of the samples (measured
        # up to 0.16, the real-test sensors at 200 Hz)
        assert inside >= 0.8, (est, inside)
        assert np.mean(nees > hi) <= 0.2, est


@pytest.mark.parametrize("plant", ["hatch", "wagon"])
@pytest.mark.parametrize("rate", RATES)
def test_normalised_innovations_inside_chi2_bounds(results, plant, rate):
    runs, outs = results[plant, rate]
    nis = np.concatenate([o["nis"].to_numpy() for o in outs])
    dof = np.concatenate([o["nis_dof"].to_numpy() for o in outs])
    ok = dof > 0
    hi = chi2.ppf(0.975, df=dof[ok])
    lo = chi2.ppf(0.025, df=dof[ok])
    # below the upper bound nearly always; inside both bounds only part of the time on the
    # MTi-G-710 plant, whose sensors are better than the nominal noise the filter assumes
    # (measured NIS/dof 0.23-0.35 there, 0.75-0.85 with the real-test sensors)
    assert np.mean(nis[ok] <= hi) >= 0.9
    assert np.mean((nis[ok] >= lo) & (nis[ok] <= hi)) >= (0.3 if plant == "hatch" else 0.75)


@pytest.mark.parametrize("plant", ["hatch", "wagon"])
@pytest.mark.parametrize("rate", RATES)
def test_beta_and_slip_angles_against_truth(results, plant, rate):
    err = _cat(
        results, (plant, rate), lambda df, out: (out["beta"] - df["true_sideslip"]).to_numpy()
    )
    assert np.rad2deg(np.sqrt(np.mean(err**2))) <= 0.3  # issue 13's goal
    for w in WHEELS:
        ea = _cat(
            results,
            (plant, rate),
            lambda df, out, w=w: (out[f"alpha_{w}"] - df[f"true_slip_angle_{w}"]).to_numpy(),
        )
        assert np.rad2deg(np.sqrt(np.mean(ea**2))) <= 0.4, w


def test_rates_agree(results):
    """50, 100 and 200 Hz input: the same runs give beta errors of the same size."""
    for plant in ("hatch", "wagon"):
        rmse = {
            rate: np.sqrt(
                np.mean(
                    _cat(
                        results,
                        (plant, rate),
                        lambda df, out: (out["beta"] - df["true_sideslip"]).to_numpy(),
                    )
                    ** 2
                )
            )
            for rate in RATES
        }
        assert max(rmse.values()) <= 1.5 * min(rmse.values()) + np.deg2rad(0.03), rmse
