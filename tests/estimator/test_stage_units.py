"""Each stage alone, against hand-computed expectations (the arithmetic is in the tests)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.conditioning.conditioner import INPUT_FIELDS, N_OUT, O_FLAGS, O_T, O_U
from tireforce.forces.features import B_ACCEL_G, B_ALPHA, B_SIGMA, B_U, N_BASE
from tireforce.kinematics.stage import KinematicsStage
from tireforce.outputs import OutputStage
from tireforce.road.stage import PhysicsCheckStage, RoadStage
from tireforce.sensors.guard import CHANNELS
from tireforce.sensors.stage import InputGuardStage
from tireforce.stage import Stage, allocate, check_order, run_order
from tireforce.types import FLAG_BITS


def _cond_row(t=0.0, u=20.0, v=0.0, r=0.0, omega=None, steer=(0.0, 0.0), flags=0):
    o = np.zeros(N_OUT)
    o[O_T], o[O_U], o[2], o[3] = t, u, v, r
    o[7:11] = omega if omega is not None else u / 0.3
    o[11:13] = steer
    o[O_FLAGS] = flags
    return o


def test_guard_stage_flags_a_nan_and_repairs_a_missing_time_stamp():
    g = InputGuardStage(dt=0.01)
    s = allocate([g], None, INPUT_FIELDS)
    s["z"][:] = 1.0
    s["z"][CHANNELS.index("ay")] = np.nan
    s["t_in"][0] = 5.0
    g.step(s)
    assert not s["ok"][CHANNELS.index("ay")] and s["ok"][CHANNELS.index("ax")]
    assert s["flags"][0] & FLAG_BITS["missing_input"]
    s["z"][CHANNELS.index("ay")] = 0.5
    s["t_in"][0] = np.nan  # no time stamp: the previous one plus 0.01 s
    g.step(s)
    assert s["t"][0] == pytest.approx(5.01) and s["dt"][0] == pytest.approx(0.01)
    assert s["flags"][0] & FLAG_BITS["missing_input"]


def test_kinematics_stage_hand_values(vehicle):
    k = KinematicsStage(vehicle)
    s = allocate([k], None, {"conditioned": (N_OUT, float)})
    # straight at 20 m/s, every wheel at omega R = 21 m/s: sigma = (21 - 20) / 21, alpha = 0
    s["conditioned"][:] = _cond_row(u=20.0, omega=21.0 / vehicle.wheel_radius)
    k.step(s)
    np.testing.assert_allclose(s["base"][B_SIGMA : B_SIGMA + 4], 1.0 / 21.0, rtol=1e-12)
    np.testing.assert_allclose(s["base"][B_ALPHA : B_ALPHA + 4], 0.0, atol=1e-15)
    # yaw rate 0.2 rad/s, no steer: v_x = u - r y, v_y = r x, alpha = -atan(r x / (u - r y))
    s["conditioned"][:] = _cond_row(u=20.0, r=0.2)
    k.step(s)
    x, y = np.array(vehicle.wheel_x), np.array(vehicle.wheel_y)
    np.testing.assert_allclose(s["slips"][8:12], 20.0 - 0.2 * y, rtol=1e-12)
    np.testing.assert_allclose(s["slips"][4:8], -np.arctan2(0.2 * x, 20.0 - 0.2 * y), rtol=1e-12)
    assert s["base"][B_ACCEL_G] == 0.0 and s["base"][B_U] == 20.0


def test_road_stage_reads_the_check_of_the_previous_sample():
    protos = np.array([0.85, 0.25])
    road = RoadStage(protos, np.array([0.05, 0.2, 0.0]), physics_decides=True)
    fields = {
        "friction": (4, float),
        "flags": (1, np.int64),
        "conditioned": (N_OUT, float),
        "road_physics": (1, np.int64),
    }
    s = allocate([road], None, fields)
    s["friction"][:] = [0.85, 0.05, 1.0, 0.0]  # mu_hat says dry
    chosen = []
    for i in range(60):
        s["conditioned"][O_T] = i * 0.01
        s["road_physics"][0] = 1 if i >= 10 else -1  # the check prefers ice from sample 10 on
        road.step(s)
        chosen.append(int(s["road"][0]))
    # ice from the check: candidate at sample 10, switch once it has held for 0.2 s dwell
    assert chosen[:30] == [0] * 30 and chosen[31:] == [1] * 29
    # the same recording through run(): row i sees the check of row i-1
    road.reset()
    n = 60
    S = {k: np.zeros((n, w), dtype=d) for k, (w, d) in {**fields, "road": (3, float)}.items()}
    S["friction"][:] = [0.85, 0.05, 1.0, 0.0]
    S["conditioned"][:, O_T] = np.arange(n) * 0.01
    S["road_physics"][:, 0] = np.where(np.arange(n) >= 9, 1, -1)  # written after the decision
    road.run(S)
    assert S["road"][:, 0].astype(int).tolist() == chosen


class _Bank:
    """Forces by hand: road 1 gives Fy = m a_y / 4 at each wheel, road 0 nothing."""

    n_roads = 2

    def __init__(self, mass):
        self.mass = mass

    def one(self, r, base, mu_hat, n_dir=3):
        fy = np.full(4, self.mass * 4.0 / 4) if r == 1 else np.zeros(4)
        return [np.zeros(4), fy, np.zeros(4)][:n_dir]


def test_physics_check_prefers_the_road_whose_forces_satisfy_the_planar_equations(vehicle):
    chk = PhysicsCheckStage(_Bank(vehicle.mass), vehicle, 10, 0.5, 0.01)
    s = allocate(
        [chk],
        None,
        {"base": (N_BASE, float), "friction": (4, float), "conditioned": (N_OUT, float)},
    )
    assert s["road_physics"][0] == -1  # before the first check
    s["conditioned"][6] = 4.0  # a_y = 4 m/s^2: sum Fy / m = 4 with road 1's forces
    chk.step(s)
    assert s["road_physics"][0] == 1


def test_output_stage_ltr_confidence_and_flags():
    out = OutputStage(
        ["dry", "ice"],
        np.array([0.85, 0.25]),
        np.array([0.55, -np.inf]),
        np.array([np.inf, 0.55]),
        np.array([B_U]),
        np.array([0.0]),
        np.array([50.0]),
        mu_from_road=True,
        bound_margin=0.05,
        low_speed=2.0,
        sigma_max=0.3,
        checked=False,
    )
    fields = {
        "conditioned": (N_OUT, float),
        "base": (N_BASE, float),
        "friction": (4, float),
        "road": (3, float),
        "fx": (4, float),
        "fy": (4, float),
        "fz": (4, float),
    }
    s = allocate([out], None, fields)
    s["conditioned"][:] = _cond_row(t=1.0)
    s["base"][B_U] = 1.0  # below 2 m/s
    s["friction"][:] = [0.3, 0.06, 0.0, 0.0]  # unobservable, sigma 0.06
    s["road"][:] = [0, 0, 1.0]
    s["fz"][:] = [2000.0, 3000.0, 1500.0, 2500.0]
    out.step(s)
    mu, ltr, conf = s["report"]
    assert ltr == pytest.approx((2000 + 1500 - 3000 - 2500) / 9000)
    assert conf == pytest.approx(1 - 0.06 / 0.3)
    assert mu == 0.85  # 0.3 lies outside dry's interval [0.55, inf): dry's prototype
    flags = int(s["status"][0])
    assert flags & FLAG_BITS["low_speed"] and flags & FLAG_BITS["mu_unobservable"]
    assert not flags & FLAG_BITS["rollover_risk"]
    assert s["status"][1] == 0  # no check: the classified road
    e = out.estimate(s)
    assert e.road_type == "dry" and e.extra["road_physics"] == "dry"


class _S(Stage):
    def __init__(self, name, reads=(), writes=(), delayed=()):
        self.name, self.reads, self.delayed_reads = name, reads, delayed
        self.writes = {w: (1, float) for w in writes}

    def step(self, s):  # only the declared fields matter to the ordering
        pass

    def run(self, S):
        pass


def test_stage_order_is_checked_and_feedback_runs_first_in_batch():
    a = _S("a", writes=("x",))
    b = _S("b", reads=("x",), writes=("y",), delayed=("z",))
    c = _S("c", reads=("x",), writes=("z",))
    check_order([a, b, c])
    assert [s.name for s in run_order([a, b, c])] == ["a", "c", "b"]
    with pytest.raises(ValueError, match="before any stage writes"):
        check_order([b, a, c])
    with pytest.raises(ValueError, match="written twice"):
        allocate([a, _S("d", writes=("x",))])
    assert math.isfinite(len(run_order([a, c])))
