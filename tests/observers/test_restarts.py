"""The observer, friction and road stages on the guard's flags: ``reinitialise``, ``standstill``
and a rejected accelerometer axis (the kinematic bridge), batch == step to 1e-9.

The front stages (guard, conditioning, sideslip observer, kinematics) run on a simulator
recording with faults put in by hand; expectations are the simulator's truth or the
vehicle file's static loads m g b / (2 l), m g a / (2 l), never the estimator's equations.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tireforce.assembly import set_present
from tireforce.conditioning.conditioner import INPUT_FIELDS, MODES, Conditioner, ConditioningStage
from tireforce.config import EstimatorConfig
from tireforce.friction.fusion_stage import FusionStage, PosteriorRoadStage
from tireforce.kinematics.stage import KinematicsStage
from tireforce.observers.stage import B_FY, B_FZ, ObserverStage, SideslipStage
from tireforce.params.vehicle import GRAVITY
from tireforce.sensors.guard import CHANNELS
from tireforce.sensors.stage import InputGuardStage
from tireforce.stage import allocate
from tireforce.types import FLAG_BITS

from ._helpers import HAND_TIRE, WHEELS

MODEL = HAND_TIRE  # not identified: these tests check plumbing and the flags


def _stages(veh):
    protos = np.array([m for _, m in EstimatorConfig().road_types], float)
    return [
        InputGuardStage(dt=0.01, vehicle=veh),
        ConditioningStage(veh, MODES["default"], 0.01),
        SideslipStage(veh, MODEL, dt=0.01),
        KinematicsStage(veh, sideslip=True),
        ObserverStage(veh, friction_feedback=False),
        FusionStage(veh),
        PosteriorRoadStage(protos),
    ]


def _batch(stages, df):
    for s in stages:
        s.reset()
    Z, T, present = Conditioner.sensor_arrays(df)
    set_present(stages, present)
    S = allocate(stages, len(df), INPUT_FIELDS)
    S["z"], S["t_in"] = Z, T.reshape(-1, 1)
    for s in stages:
        s.run(S)
    return S


def _stepped(stages, df):
    for s in stages:
        s.reset()
    set_present(stages, df.columns)
    s1 = allocate(stages, None, INPUT_FIELDS)
    rows = {k: [] for k in ("observed", "friction", "road", "flags")}
    for rec in df.to_dict("records"):
        s1["z"][:] = [rec.get(c, np.nan) for c in CHANNELS]
        s1["t_in"][0] = rec["t"]
        for s in stages:
            s.step(s1)
        for k in rows:
            rows[k].append(s1[k].copy())
    return {k: np.array(v) for k, v in rows.items()}


def _with_rest(df, veh, seconds=3.0):
    """``seconds`` at rest (noisy accelerometer and gyro) before the drive."""
    rng = np.random.default_rng(0)
    dt = float(np.median(np.diff(df["t"])))
    n = int(round(seconds / dt))
    rest = pd.DataFrame({c: np.zeros(n) for c in df.columns})
    rest["t"] = df["t"].iloc[0] + dt * np.arange(n)
    for c, sd in (("ax", 0.05), ("ay", 0.05), ("yaw_rate", 0.003)):
        rest[c] = rng.normal(0.0, sd, n)
    l = veh.a + veh.b
    for k, w in enumerate(WHEELS):
        rest[f"fz_{w}"] = veh.mass * GRAVITY * (veh.b if k < 2 else veh.a) / (2 * l)
    drive = df.copy()
    drive["t"] = df["t"] + n * dt
    return pd.concat([rest, drive], ignore_index=True), n


@pytest.fixture(scope="module")
def faulted(runs, vehicles):
    """brake-in-turn with 3 s at rest before it, a 2 s gap in the data and a 1 s a_y dropout."""
    veh = vehicles["table4"]
    df, n_rest = _with_rest(runs[("table4", "brake-in-turn", 100.0)], veh)
    t = df["t"].to_numpy()
    t_gap = t[n_rest] + 4.0
    df = df[~((t >= t_gap) & (t < t_gap + 2.0))].reset_index(drop=True)
    t = df["t"].to_numpy()
    drop = (t >= t_gap + 3.0) & (t < t_gap + 4.0)
    df.loc[drop, "ay"] = np.nan
    return df, n_rest, t_gap + 2.0, drop


def test_batch_equals_step_through_restarts(faulted, vehicles):
    df, _, _, _ = faulted
    stages = _stages(vehicles["table4"])
    S = _batch(stages, df)
    st = _stepped(stages, df)
    assert np.any(S["flags"][:, 0] & FLAG_BITS["reinitialise"])
    for k in ("observed", "friction", "road", "flags"):
        np.testing.assert_allclose(st[k], S[k], rtol=0, atol=1e-9, err_msg=k)


def test_at_rest_the_loads_are_static_and_no_slip_forces(faulted, vehicles):
    df, n_rest, _, _ = faulted
    S = _batch(_stages(vehicles["table4"]), df)
    rest = slice(5, n_rest)
    assert np.all(S["flags"][rest, 0] & FLAG_BITS["standstill"])
    fz = S["observed"][rest, B_FZ : B_FZ + 4]
    truth = df.loc[5 : n_rest - 1, [f"fz_{w}" for w in WHEELS]].to_numpy()
    assert np.max(np.abs(fz - truth)) < 1.0  # [N]: the hand-computed static loads
    assert np.max(np.abs(S["observed"][rest, B_FY : B_FY + 4])) < 1.0  # noise is no force


def test_drive_off_and_gap_reinitialise(faulted, vehicles):
    df, n_rest, t_back, _ = faulted
    S = _batch(_stages(vehicles["table4"]), df)
    reinit = (S["flags"][:, 0] & FLAG_BITS["reinitialise"]) != 0
    t = S["t"][:, 0]
    assert reinit[n_rest]  # the first row that moves
    k = int(np.searchsorted(t, t_back - 1e-9))
    assert reinit[k]  # the first row after the gap
    # after either restart the loads follow the truth at once (no ringing of a stale body)
    for k0 in (n_rest, k):
        rows = slice(k0, k0 + 100)
        err = (
            S["observed"][rows, B_FZ : B_FZ + 4]
            - df.loc[k0 : k0 + 99, [f"fz_{w}" for w in WHEELS]].to_numpy()
        )
        assert np.sqrt(np.mean(err**2)) < 150.0, k0  # [N], clean runs: ~20-60 N


def test_a_y_dropout_is_bridged_by_the_kinematics(faulted, vehicles):
    df, _, _, drop = faulted
    S = _batch(_stages(vehicles["table4"]), df)
    # the ride model's planar a_y during the dropout follows the simulator's u r + v'
    # rather than holding its last value
    held = S["observed"][np.flatnonzero(drop)[0] - 1, B_FZ : B_FZ + 4]
    fz = S["observed"][drop, B_FZ : B_FZ + 4]
    truth = df.loc[drop, [f"fz_{w}" for w in WHEELS]].to_numpy()
    err_bridge = np.sqrt(np.mean((fz - truth) ** 2))
    err_hold = np.sqrt(np.mean((held - truth) ** 2))
    assert err_bridge < 0.5 * err_hold, (err_bridge, err_hold)


@pytest.mark.parametrize("kind", ["posterior", "classifier"])
def test_a_restart_makes_a_road_candidate_dwell_again(kind):
    from tireforce.conditioning.conditioner import N_OUT, O_T
    from tireforce.road.stage import RoadStage

    protos = np.array([0.85, 0.25])
    if kind == "posterior":  # dwell 0.2 s (PosteriorSettings)
        road = PosteriorRoadStage(protos)
    else:
        road = RoadStage(protos, np.array([0.05, 0.2, 0.0]), physics_decides=False)
    fields = {"friction": (4, float), "flags": (1, np.int64), "t": (1, float)}  # fmt: skip
    fields["conditioned"] = (N_OUT, float)
    chosen = {}
    for restart in (False, True):
        road.reset()
        s = allocate([road], None, fields)
        out = []
        for i in range(60):
            t = i * 0.01
            s["t"][0] = s["conditioned"][O_T] = t
            mu = 0.85 if i < 10 else 0.25  # the road turns to ice at sample 10
            s["friction"][:] = [mu, 0.02, 1.0, 0.0]
            s["flags"][0] = FLAG_BITS["reinitialise"] if (restart and i == 20) else 0
            road.step(s)
            out.append(int(s["road_decided"][0] if kind == "posterior" else s["road"][0]))
        chosen[restart] = out
    first = {k: v.index(1) for k, v in chosen.items()}
    # the candidate of sample 10 switches after its 0.2 s dwell; a restart at sample 20
    # starts its dwell again there (one sample of slack: the dwell compares float times)
    assert first[False] in (30, 31) and first[True] in (40, 41), first
