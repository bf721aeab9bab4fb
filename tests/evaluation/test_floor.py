"""The physics floor against hand-computed values and against the simulator's truth."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tireforce.baselines.floor import FLOOR_MU, PhysicsFloor
from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.params import load_vehicle
from tireforce.types import FLAG_BITS

# Table 4 of the paper, written out for the hand computations below
M, IZ, A, B, H, TRACK, R_W = 1412.0, 1536.7, 1.015, 1.895, 0.540, 1.675, 0.353
L = A + B
G = 9.80665


def constant_drive(n=400, dt=0.01, ax=1.0, ay=2.0, yaw_rate=lambda t: 0.1 + 0 * t, torque=100.0):
    t = np.arange(n) * dt
    df = {"t": t, "ax": np.full(n, ax), "ay": np.full(n, ay), "yaw_rate": yaw_rate(t)}
    for w in WHEELS:
        df[f"omega_{w}"] = np.full(n, 50.0)
        df[f"delta_{w}"] = np.zeros(n) if w.startswith("f") else None
        if torque is not None:
            df[f"torque_{w}"] = np.full(n, torque)
    return pd.DataFrame({k: v for k, v in df.items() if v is not None})


def test_steady_loads_and_forces_by_hand():
    out = PhysicsFloor().predict(constant_drive()).iloc[-1]  # 4 s = 80 time constants
    ax, ay = 1.0, 2.0
    fz_fl = M * G * B / (2 * L) - M * ay * H * B / (TRACK * L) - M * ax * H / (2 * L)
    fz_fr = M * G * B / (2 * L) + M * ay * H * B / (TRACK * L) - M * ax * H / (2 * L)
    fz_rl = M * G * A / (2 * L) - M * ay * H * A / (TRACK * L) + M * ax * H / (2 * L)
    fz_rr = M * G * A / (2 * L) + M * ay * H * A / (TRACK * L) + M * ax * H / (2 * L)
    np.testing.assert_allclose(
        out[list(FORCE_COLUMNS["fz"])].to_numpy(float), [fz_fl, fz_fr, fz_rl, fz_rr], rtol=1e-9
    )
    fy_front, fy_rear = B * M * ay / L, A * M * ay / L  # constant yaw rate: r_dot = 0
    np.testing.assert_allclose(out["fy_fl"], fy_front * fz_fl / (fz_fl + fz_fr), rtol=1e-9)
    np.testing.assert_allclose(out["fy_rr"], fy_rear * fz_rr / (fz_rl + fz_rr), rtol=1e-9)
    # constant wheel speed: omega_dot = 0, so Fx = T / R
    np.testing.assert_allclose(out[list(FORCE_COLUMNS["fx"])].to_numpy(float), 100.0 / R_W)
    assert out["mu"] == FLOOR_MU and out["road_type"] == "dry_asphalt"


def test_yaw_acceleration_enters_the_axle_forces():
    df = constant_drive(ay=0.0, yaw_rate=lambda t: 0.5 * t)  # r_dot = 0.5 rad/s^2
    out = PhysicsFloor().predict(df).iloc[-1]
    front = IZ * 0.5 / L
    np.testing.assert_allclose(out["fy_fl"] + out["fy_fr"], front, rtol=1e-6)
    np.testing.assert_allclose(out["fy_rl"] + out["fy_rr"], -front, rtol=1e-6)


def test_without_torque_fx_shares_m_ax_by_load():
    out = PhysicsFloor().predict(constant_drive(torque=None)).iloc[-1]
    np.testing.assert_allclose(out[list(FORCE_COLUMNS["fx"])].sum(), M * 1.0, rtol=1e-9)
    fz = out[list(FORCE_COLUMNS["fz"])].to_numpy(float)
    np.testing.assert_allclose(out["fx_rr"], M * 1.0 * fz[3] / fz.sum(), rtol=1e-9)


@pytest.fixture(scope="module")
def mu_jump():
    from tireforce.simulator import simulate

    return simulate("paper-mu-jump", duration=12.0).data


def test_batch_equals_step_with_missing_samples(mu_jump):
    df = mu_jump.copy()
    df.loc[200:260, "omega_fl"] = np.nan
    df.loc[500, "ay"] = np.nan
    floor = PhysicsFloor()
    batch = floor.predict(df)
    rows = pd.DataFrame([floor.step(s).to_row() for s in df.to_dict("records")])
    cols = [*FORCE_COLUMNS["fx"], *FORCE_COLUMNS["fy"], *FORCE_COLUMNS["fz"], "ltr", "flags"]
    np.testing.assert_allclose(rows[cols].to_numpy(float), batch[cols].to_numpy(float), atol=1e-9)
    assert np.isfinite(batch[cols].to_numpy(float)).all()
    assert not batch["valid"].iloc[[200, 260, 500]].any() and batch["valid"].iloc[300]
    assert (batch["flags"] & FLAG_BITS["mu_unobservable"]).all()


def test_floor_follows_the_simulated_loads(mu_jump):
    out = PhysicsFloor(load_vehicle()).predict(mu_jump)
    for c in FORCE_COLUMNS["fz"]:
        truth = mu_jump[c].to_numpy()
        nrms = np.sqrt(np.mean((out[c].to_numpy() - truth) ** 2)) / np.abs(truth).max()
        assert nrms < 0.04, (c, nrms)  # measured 1.6-2.5 % (steady transfer, no roll dynamics)
    fy_axle = out["fy_fl"] + out["fy_fr"]
    truth = mu_jump["fy_fl"] + mu_jump["fy_fr"]
    assert np.corrcoef(fy_axle, truth)[0, 1] > 0.95
