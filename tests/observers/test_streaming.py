"""Online properties: batch equals step, rate independence, jitter, quantisation, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.baselines.floor import PhysicsFloor
from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import (
    AxleLateralObserver,
    ForceObserver,
    VerticalLoadObserver,
    WheelSpinObserver,
)
from tireforce.physics import static_loads

from ._helpers import DIRS, WHEELS, forces_of, nrms

SINE = ("table4", "iso7401-sine")


def _stepped(obs, df):
    obs.reset()
    rows = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]].to_dict("records")
    steps = [obs.step(r) for r in rows]
    return {d: np.array([s[d][0] for s in steps]) for d in DIRS}


def test_batch_equals_step_to_1e9(runs, vehicles):
    df = runs[("other", "brake-in-turn", 100.0)].iloc[:400]
    obs = ForceObserver(vehicles["other"])
    batch = obs.run(df)
    stepped = _stepped(obs, df)
    for d in DIRS:
        np.testing.assert_allclose(stepped[d], forces_of(batch, d), rtol=0, atol=1e-9)


def test_each_observer_batch_equals_step(runs, vehicles):
    df = runs[("table4", "iso3888-2", 100.0)].iloc[:300]
    veh = vehicles["table4"]
    t = df["t"].to_numpy()
    vz = VerticalLoadObserver(veh)
    vz.reset()
    batch = vz.run(t, df["ax"], df["ay"])["fz"]
    vz.reset()
    step = np.vstack(
        [vz.step(t[k], df["ax"].iloc[k], df["ay"].iloc[k])["fz"] for k in range(len(t))]
    )
    np.testing.assert_allclose(step, batch, rtol=0, atol=1e-9)
    fz = batch
    omega = df[[f"omega_{w}" for w in WHEELS]].to_numpy()
    torque = df[[f"torque_{w}" for w in WHEELS]].to_numpy()
    ws = WheelSpinObserver(veh)
    ws.reset()
    b_fx = ws.run(t, omega, fz, torque=torque, u=df["u"])["fx"]
    ws.reset()
    s_fx = np.vstack(
        [
            ws.step(t[k], omega[k], fz[k], torque=torque[k], u=df["u"].iloc[k])["fx"]
            for k in range(len(t))
        ]
    )
    np.testing.assert_allclose(s_fx, b_fx, rtol=0, atol=1e-9)
    al = AxleLateralObserver(veh)
    al.reset()
    args = (df["ay"], df["yaw_rate"], df["delta_fl"], df["delta_fr"])
    b_fy = al.run(t, *args, b_fx, fz)["fy"]
    al.reset()
    s_fy = np.vstack(
        [al.step(t[k], *(a.iloc[k] for a in args), b_fx[k], fz[k])["fy"] for k in range(len(t))]
    )
    np.testing.assert_allclose(s_fy, b_fy, rtol=0, atol=1e-9)


@pytest.mark.parametrize("rate", [50.0, 100.0, 200.0])
def test_every_rate_beats_the_floor_alike(runs, vehicles, rate):
    """Time constants in seconds: the same drive at 50/100/200 Hz scores alike."""
    veh = vehicles["table4"]
    df = runs[(*SINE, rate)]
    ref = runs[(*SINE, 100.0)]
    obs, floor = ForceObserver(veh).run(df), PhysicsFloor(veh).predict(df)
    obs_ref = ForceObserver(veh).run(ref)
    for d in DIRS:
        e, e_ref = nrms(forces_of(obs, d), df, d), nrms(forces_of(obs_ref, d), ref, d)
        e_floor = nrms(forces_of(floor, d), df, d)
        assert np.mean(e) < np.mean(e_floor), (d, rate, e, e_floor)
        # Fz within 1 point (NRMS %) of the 100 Hz score, Fy within 1.5 (the 20 ms samples of
        # 50 Hz against a 15 ms yaw filter: measured 4.7 against 3.4 % worst wheel), Fx within
        # 2.5: its error is the tire's ~10 ms lag behind a torque step, one sample long at any
        # rate (measured 9.0 / 7.1 / 5.4 % at 50 / 100 / 200 Hz)
        tol = {"fx": 2.5, "fy": 1.5, "fz": 1.0}[d]
        assert np.all(np.abs(e - e_ref) < tol), (d, rate, e, e_ref)


def test_time_stamp_jitter_changes_little(runs, vehicles):
    veh = vehicles["table4"]
    df = runs[(*SINE, 100.0)]
    jittered = df.copy()
    rng = np.random.default_rng(0)
    jittered["t"] = df["t"] + rng.uniform(-0.002, 0.002, len(df))
    a, b = ForceObserver(veh).run(df), ForceObserver(veh).run(jittered)
    for d in DIRS:
        e, e_j = nrms(forces_of(a, d), df, d), nrms(forces_of(b, d), df, d)
        assert np.all(e_j < e + 0.5), (d, e, e_j)


def _can_quantised(df, veh):
    q = df.copy()
    lsb_w = 0.03 / 3.6 / veh.wheel_radius  # 0.03 km/h at the rolling radius [rad/s]
    for w in WHEELS:
        q[f"omega_{w}"] = np.round(q[f"omega_{w}"] / lsb_w) * lsb_w
    for c in ("ax", "ay"):
        q[c] = np.round(q[c] / 0.035) * 0.035
    q["yaw_rate"] = np.round(q["yaw_rate"] / np.deg2rad(0.1)) * np.deg2rad(0.1)
    for c in ("delta_fl", "delta_fr"):
        q[c] = np.round(q[c] / np.deg2rad(0.1)) * np.deg2rad(0.1)
    return q


@pytest.mark.parametrize("key", [("table4", "iso3888-2", 100.0), ("other", "brake-in-turn", 100.0)])
def test_production_can_quantisation_moves_under_one_percent(runs, vehicles, key):
    """Issue 12: the estimate moves by < 1 % of the static wheel load (RMS) under CAN LSBs."""
    veh = vehicles[key[0]]
    df = runs[key]
    a = ForceObserver(veh).run(df)
    b = ForceObserver(veh).run(_can_quantised(df, veh))
    fz0 = static_loads(veh)
    for d in DIRS:
        moved = np.sqrt(np.mean((forces_of(a, d) - forces_of(b, d)) ** 2, axis=0)) / fz0
        assert np.all(moved < 0.01), (d, moved)


def test_missing_samples_are_held_and_flagged_never_nan(runs, vehicles):
    veh = vehicles["table4"]
    df = runs[("table4", "brake-in-turn", 100.0)].iloc[:600].copy()
    rng = np.random.default_rng(1)
    holes = rng.random((len(df), 6)) < 0.05
    for j, c in enumerate(("ax", "yaw_rate", "omega_fl", "delta_fr", "torque_rr", "u")):
        df.loc[holes[:, j], c] = np.nan
    df.loc[df.index[100:130], "omega_rl"] = np.nan  # a longer dropout
    out = ForceObserver(veh).run(df)
    for d in DIRS:
        assert np.all(np.isfinite(forces_of(out, d)))
    assert out["missing_input"].to_numpy()[holes.any(axis=1)].all()
    clean = ForceObserver(veh).run(runs[("table4", "brake-in-turn", 100.0)].iloc[:600])
    # degraded, not wrong: within 3 % of the static front load of the clean estimate (RMS)
    for d in DIRS:
        diff = np.sqrt(np.mean((forces_of(out, d) - forces_of(clean, d)) ** 2))
        assert diff < 0.03 * static_loads(veh)[0], (d, diff)


def test_leading_nans_and_absent_optional_columns(runs, vehicles):
    veh = vehicles["table4"]
    df = runs[(*SINE, 100.0)].iloc[:300].copy()
    df = df.drop(columns=["u", *[f"torque_{w}" for w in WHEELS]])
    df.iloc[:5, df.columns.get_loc("ax")] = np.nan
    df.iloc[:3, df.columns.get_loc("omega_fl")] = np.nan
    out = ForceObserver(veh).run(df)
    for d in DIRS:
        assert np.all(np.isfinite(forces_of(out, d)))
    assert out["missing_input"].iloc[:5].all()
    # no GPS speed: the rolling radius stays the vehicle file's
    np.testing.assert_allclose(out["rolling_radius_fl"], veh.wheel_radius, rtol=1e-12)
