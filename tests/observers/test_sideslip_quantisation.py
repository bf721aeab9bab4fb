"""The sideslip observer under CAN-quantised inputs where an axle crosses the force/slip blend.

Issue 12's quantisation goal: production CAN signals (wheel speeds 0.01-0.03 km/h,
accelerations 0.035 m/s^2, yaw rate 0.1 deg/s, steering 0.1 deg) must not move the estimate.
Each axle's planar force is fused partly as a force (the friction a state) and partly as the
slip it implies, the share set by the model's friction sensitivity |dF/dF_peak|. A hard
switch between the two forms turns rounding noise that flips it into jumps of v; the blend
must not. The expectations are the unquantised run and the simulator's ``true_v`` (the run
is a foreign car, not one the tire family was identified on), never the filter's equations.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tireforce.observers.axle_tire import identify_axle_tire
from tireforce.observers.sideslip import SideslipObserver, SideslipSettings, force_form_weight
from tireforce.report.quantisation import LEVELS, column_steps, quantise
from tireforce.simulator import get_scenario, simulate

#: An axle counts as near its peak from this true utilisation |F_y| / (mu F_z) on [-]: the
#: brush model's |dF/dF_peak| = 0.5, where the blend starts, is at 87.5 % of the peak, and
#: the state's friction may lie below the road's.
NEAR_PEAK = 0.6


def test_force_form_weight_hand_values():
    # smoothstep from gate - band to gate + band: s = (g - 0.5) / 0.4, w = s^2 (3 - 2 s)
    assert force_form_weight(0.5, 0.7, 0.2) == pytest.approx(0.0, abs=1e-12)
    assert force_form_weight(0.4, 0.7, 0.2) == 0.0
    assert force_form_weight(0.9, 0.7, 0.2) == 1.0
    assert force_form_weight(1.0, 0.7, 0.2) == 1.0
    assert force_form_weight(0.7, 0.7, 0.2) == pytest.approx(0.5, abs=1e-15)
    assert force_form_weight(0.6, 0.7, 0.2) == pytest.approx(0.0625 * 2.5, abs=1e-15)
    # continuous: no step anywhere in the band (the largest slope is 1.5 / (2 band))
    g = np.linspace(0.0, 1.0, 20001)
    w = np.array([force_form_weight(x, 0.7, 0.2) for x in g])
    assert np.abs(np.diff(w)).max() < 1.5 / 0.4 * (g[1] - g[0]) * 1.001
    # band 0: the hard switch at the gate
    assert force_form_weight(0.4999, 0.5, 0.0) == 0.0
    assert force_form_weight(0.5, 0.5, 0.0) == 1.0


@pytest.fixture(scope="module")
def crossing(runs, vehicles):
    """The other car through ISO 3888-2 at 70 km/h on dry asphalt (seed 4, not a fixture
    seed), an axle model identified on three Table 4 runs, and the rows near the peak."""
    model = identify_axle_tire(
        [runs[("table4", n, 100.0)] for n in ("iso3888-2", "brake-in-turn", "iso7401-sine")],
        vehicles["table4"],
    )
    veh = vehicles["other"]
    sc = replace(get_scenario("iso3888-2"), output_rate=100.0)
    df = simulate(sc, vehicle=veh, seed=4, duration=12.0).data
    util = np.zeros(len(df))
    for ax in (("fl", "fr"), ("rl", "rr")):
        fy = sum(df[f"fy_{w}"].to_numpy() for w in ax)
        fz = sum(df[f"fz_{w}"].to_numpy() for w in ax)
        util = np.maximum(util, np.abs(fy) / (df["mu"].to_numpy() * fz))
    near = (util > NEAR_PEAK) & (df["true_u"].to_numpy() >= 5.0)
    return veh, model, df, near, float(util.max())


def _movement(veh, model, df, near, settings):
    """Max |v_quantised - v_clean| [m/s] over the rows near the peak at every CAN level,
    and the clean and worst quantised RMS error of v against ``true_v`` there [m/s]."""
    obs = SideslipObserver(veh, model, settings)
    clean = obs.run(df)["v"].to_numpy()
    truth = df["true_v"].to_numpy()
    moved, err_q = 0.0, 0.0
    for level in LEVELS.values():
        q = obs.run(quantise(df, column_steps(level, veh.wheel_radius)))["v"].to_numpy()
        moved = max(moved, float(np.abs(q - clean)[near].max()))
        err_q = max(err_q, float(np.sqrt(np.mean((q - truth)[near] ** 2))))
    err_c = float(np.sqrt(np.mean((clean - truth)[near] ** 2)))
    return moved, err_c, err_q


def test_quantised_inputs_do_not_jump_v_where_an_axle_nears_its_peak(crossing):
    veh, model, df, near, util_max = crossing
    # the run does cross the blend region: an axle reaches 85 % of its peak by the truth
    assert util_max > 0.85
    assert near.sum() > 100
    moved, err_c, err_q = _movement(veh, model, df, near, SideslipSettings())
    # measured when written: 0.064 m/s (the former hard switch at 0.5: 0.20 m/s), against a
    # clean v error of 0.26 m/s RMS there
    assert moved < 0.1, moved
    assert moved < 0.4 * err_c, (moved, err_c)
    # and the quantised estimate is no worse against the truth than the clean one
    assert err_q < 1.05 * err_c, (err_q, err_c)


def test_the_hard_switch_fails_the_same_bound(crossing):
    """The test above can fail: the former hard switch (gate 0.5, no band) moves v further."""
    veh, model, df, near, _ = crossing
    moved, _, _ = _movement(veh, model, df, near, SideslipSettings(peak_gate=0.5, peak_band=0.0))
    assert moved > 0.1, moved
