"""Fx without hub torques (the torque-share split of m a_x) against the simulators' truth.

Production cars report no hub torques: the wheel-spin observer then splits m a_x + drag by
the powertrain's torque shares, learned from the slip. Checked against the ``fx_*`` truth of
simulated runs with their ``torque_*`` columns dropped: tireforce's car (four equal hub motors,
65 % front friction brakes), braking, and a rear-driven foreign car (CommonRoad vehicle 2).
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import ForceObserver
from tireforce.observers.wheel_spin import WheelSpinObserver

from ._helpers import WHEELS, forces_of

TORQUES = tuple(f"torque_{w}" for w in WHEELS)


def _torque_free_fx(df, vehicle, **kw):
    """Fx of the force observer on a run without its torque columns; the observer too."""
    fo = ForceObserver(vehicle)
    fo.reset()
    fo.longitudinal_ = WheelSpinObserver(vehicle, **kw)
    fo.longitudinal_.reset()
    cols = {c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df and c not in TORQUES}
    return fo.run_arrays(cols)["fx"], fo.longitudinal_


def _rmse(est, truth, rows=slice(None)):
    return np.sqrt(np.mean((est[rows] - truth[rows]) ** 2, axis=0))


def test_braking_in_a_turn_on_gravel_learns_the_brake_share(runs, vehicles):
    # measured 2026-12-19: RMSE 0.042-0.088 of the run's peak |Fx| (the load-slip split
    # 0.063-0.12); the brake share learned 0.51 (the car brakes by its four motors alone here)
    df = runs[("table4", "brake-in-turn", 100.0)]
    truth = forces_of(df, "fx")
    share, obs = _torque_free_fx(df, vehicles["table4"])
    old, _ = _torque_free_fx(df, vehicles["table4"], torque_free_split="load-slip")
    e_share, e_old = _rmse(share, truth), _rmse(old, truth)
    peak = np.abs(truth).max()
    assert np.all(e_share < 0.12 * peak), (e_share, peak)
    assert e_share.mean() < e_old.mean(), (e_share, e_old)
    hub = df[list(TORQUES)].to_numpy() - df[[f"true_brake_torque_{w}" for w in WHEELS]].to_numpy()
    braking = df["ax"].to_numpy() < -2.0
    share_true = np.abs(hub[braking, :2]).sum() / np.abs(hub[braking]).sum()
    assert obs.front_shares[1] == pytest.approx(share_true, abs=0.08)


def test_equal_hub_motors_learn_half_front_drive(runs, vehicles):
    df = runs[("table4", "iso7401-sine", 100.0)]
    _, obs = _torque_free_fx(df, vehicles["table4"])
    drive, brake = obs.front_shares
    assert 0.35 < drive < 0.65


@pytest.fixture(scope="module")
def rear_driven():
    pytest.importorskip("vehiclemodels")
    from tireforce.simulator import foreign as fo

    run = fo.ForeignRun("rwd-accel", 8.0, 40.0, [], [(1.0, 7.0, 2.0)])
    return fo.simulate_foreign(run), fo.vehicle_file()


def test_rear_driven_car_front_wheels_roll_free(rear_driven):
    df, vehicle = rear_driven
    truth = forces_of(df, "fx")
    share, obs = _torque_free_fx(df, vehicle)
    fixed, _ = _torque_free_fx(df, vehicle, share_prior=1e9)  # the 0.5 prior kept
    drive, _ = obs.front_shares
    # measured 2026-12-19: drive share 0.21 (truth 0; the radius, calibrated in 1 s of free
    # rolling, leaves a slip offset), front RMSE 282 N against 649 N with the 0.5 prior kept
    assert drive < 0.3, drive
    late = slice(len(df) // 2, len(df) - 100)  # accelerating, the share learned
    e_share, e_fixed = _rmse(share, truth, late), _rmse(fixed, truth, late)
    drive_force = np.abs(truth[late, 2:]).mean()
    assert e_share[:2].max() < 0.5 * e_fixed[:2].min(), (e_share, e_fixed)
    assert e_share.max() < 0.3 * drive_force, (e_share, drive_force)


def test_step_equals_run_without_torque(runs, vehicles):
    df = runs[("table4", "brake-in-turn", 100.0)].iloc[::7]
    cols = ("t", "u", "ax", "ay", "yaw_rate", "delta_fl", "delta_fr")
    omega = df[[f"omega_{w}" for w in WHEELS]].to_numpy()
    fz = np.full((len(df), 4), 4000.0)
    a = WheelSpinObserver(vehicles["table4"])
    b = WheelSpinObserver(vehicles["table4"])
    batch = a.run(df["t"], omega, fz, u=df["u"], ax=df["ax"], ay=df["ay"],
                  yaw_rate=df["yaw_rate"], delta_fl=df["delta_fl"], delta_fr=df["delta_fr"])  # fmt: skip
    rows = [b.step(r.t, omega[k], fz[k], **{c: getattr(r, c) for c in cols[1:]})["fx"][0]
            for k, r in enumerate(df[list(cols)].itertuples())]  # fmt: skip
    np.testing.assert_allclose(np.array(rows), batch["fx"], atol=1e-9, rtol=0)
    assert a.front_shares == pytest.approx(b.front_shares, abs=1e-12)


@pytest.mark.parametrize(
    "kw",
    [{"torque_free_split": "by-guess"}, {"drive_front_share": 1.5}, {"share_prior": 0.0}],
)
def test_bad_torque_free_settings_refused(kw, vehicles):
    with pytest.raises(ValueError):
        WheelSpinObserver(vehicles["table4"], **kw).reset()


def test_torque_free_split_is_an_observer_setting(vehicles):
    from tireforce.config import EstimatorConfig
    from tireforce.observers.stage import ObserverStage

    cfg = EstimatorConfig(observer_settings={"torque_free_split": "load-slip"})
    stage = ObserverStage(vehicles["table4"], settings=cfg.observer_settings)
    from tireforce.observers import wheel_spin as ws

    assert stage.pw[ws.P_SPLIT] == ws.TORQUE_FREE_SPLITS["load-slip"]
    assert (
        ObserverStage(vehicles["table4"]).pw[ws.P_SPLIT]
        == ws.TORQUE_FREE_SPLITS[ws.TORQUE_FREE_SPLIT]
    )
    with pytest.raises(ValueError, match="torque_free_split"):
        ObserverStage(vehicles["table4"], settings={"torque_free_split": "by-guess"})
