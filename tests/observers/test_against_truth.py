"""The observers against simulator truth, beside the physics floor (issue 12).

Margins: measured on these runs when the tests were written (floor / observer NRMS), asserted
with slack so that a change that loses the gain fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.baselines.floor import PhysicsFloor
from tireforce.observers import ForceObserver
from tireforce.physics import static_loads

from ._helpers import WHEELS, forces_of, nrms

CASES = [
    ("table4", "iso3888-2", 100.0),
    ("table4", "brake-in-turn", 100.0),
    ("other", "brake-in-turn", 100.0),
    ("other", "iso7401-sine", 100.0),
]


def _both(runs, vehicles, key, drop_torque=False):
    df = runs[key]
    if drop_torque:
        df = df.drop(columns=[f"torque_{w}" for w in WHEELS])
    veh = vehicles[key[0]]
    return df, ForceObserver(veh).run(df), PhysicsFloor(veh).predict(df)


@pytest.mark.parametrize("key", CASES, ids=lambda k: f"{k[0]}-{k[1]}")
def test_vertical_loads_beat_the_floor(runs, vehicles, key):
    df, obs, floor = _both(runs, vehicles, key)
    e_obs, e_floor = nrms(forces_of(obs, "fz"), df, "fz"), nrms(forces_of(floor, "fz"), df, "fz")
    # measured: observer 0.1-0.6 %, floor 1.0-3.6 %: at least 2x better on every wheel
    assert np.all(e_obs < 0.5 * e_floor), (e_obs, e_floor)
    assert np.all(e_obs < 1.0)


@pytest.mark.parametrize("key", CASES, ids=lambda k: f"{k[0]}-{k[1]}")
def test_longitudinal_forces_with_hub_torque_beat_the_floor(runs, vehicles, key):
    df, obs, floor = _both(runs, vehicles, key)
    e_obs, e_floor = nrms(forces_of(obs, "fx"), df, "fx"), nrms(forces_of(floor, "fx"), df, "fx")
    assert np.all(e_obs < 0.95 * e_floor), (e_obs, e_floor)


def test_longitudinal_forces_without_torque_in_braking(runs, vehicles):
    """Without hub torques: the m a_x split, on the braking runs (the mix of drive and brake)."""
    for key in (("table4", "brake-in-turn", 100.0), ("other", "brake-in-turn", 100.0)):
        df, obs, floor = _both(runs, vehicles, key, drop_torque=True)
        e_obs = nrms(forces_of(obs, "fx"), df, "fx")
        e_floor = nrms(forces_of(floor, "fx"), df, "fx")
        assert np.mean(e_obs) < np.mean(e_floor), (e_obs, e_floor)
        assert np.all(np.isfinite(forces_of(obs, "fx")))


@pytest.mark.parametrize("key", CASES, ids=lambda k: f"{k[0]}-{k[1]}")
def test_lateral_forces_beat_the_floor(runs, vehicles, key):
    df, obs, floor = _both(runs, vehicles, key)
    e_obs, e_floor = nrms(forces_of(obs, "fy"), df, "fy"), nrms(forces_of(floor, "fy"), df, "fy")
    assert np.mean(e_obs) < 0.9 * np.mean(e_floor), (e_obs, e_floor)
    # not every wheel: braking in a turn the rear inner wheel loses (measured 7.5 % against
    # the floor's 5.7 %, Table 4 car); see results/observers.json for the share of wins
    assert np.all(e_obs < 1.4 * e_floor), (e_obs, e_floor)


def test_axle_totals_close_the_planar_balance(runs, vehicles):
    """Front + rear lateral force from the observer against the simulator's axle totals."""
    key = ("table4", "iso3888-2", 100.0)
    df, obs, _ = _both(runs, vehicles, key)
    fy_true, fy_obs = forces_of(df, "fy"), forces_of(obs, "fy")
    for axle in (slice(0, 2), slice(2, 4)):
        t, e = fy_true[:, axle].sum(axis=1), fy_obs[:, axle].sum(axis=1)
        assert np.sqrt(np.mean((t - e) ** 2)) < 0.05 * np.abs(t).max()


def test_roll_and_planar_lateral_acceleration_follow_truth(runs, vehicles):
    key = ("other", "iso7401-sine", 100.0)
    df, obs, _ = _both(runs, vehicles, key)
    roll_err = np.sqrt(np.mean((obs["roll"] - df["true_roll"]) ** 2))
    assert roll_err < 0.1 * np.abs(df["true_roll"]).max()
    ay_err = np.sqrt(np.mean((obs["ay"] - df["true_ay"]) ** 2))
    raw_err = np.sqrt(np.mean((df["ay"] - df["true_ay"]) ** 2))
    assert ay_err < 0.8 * raw_err  # gravity of the rolled body removed


def test_static_loads_at_rest_by_hand(vehicles):
    """No acceleration: Fz = m g b / (2 l) front, m g a / (2 l) rear (Table 4 by hand)."""
    veh = vehicles["table4"]
    n = 200
    cols = {
        "t": np.arange(n) * 0.01,
        "ax": np.zeros(n),
        "ay": np.zeros(n),
        "yaw_rate": np.zeros(n),
        "delta_fl": np.zeros(n),
        "delta_fr": np.zeros(n),
        **{f"omega_{w}": np.full(n, 50.0) for w in WHEELS},
    }
    out = ForceObserver(veh).run_arrays(cols)
    front = 1412 * 9.80665 * 1.895 / (2 * 2.91)  # 4508.6 N
    rear = 1412 * 9.80665 * 1.015 / (2 * 2.91)  # 2414.9 N
    np.testing.assert_allclose(out["fz"][-1], [front, front, rear, rear], rtol=1e-9)
    np.testing.assert_allclose(static_loads(veh), [front, front, rear, rear], rtol=1e-12)
    np.testing.assert_allclose(out["fy"][-1], 0.0, atol=1e-9)
