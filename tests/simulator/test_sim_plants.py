"""Foreign plants: brush tire, IMU mounting, plant families and splits, mu-blind driver, ESC."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.params import load_vehicle
from tireforce.params.vehicle import GRAVITY
from tireforce.simulator import simulate
from tireforce.simulator.mounting import Mounting, mount_imu
from tireforce.simulator.plants import FAMILIES, WIDE_SPREAD, draw_vehicle, plant_mix
from tireforce.simulator.scenarios import Scenario, draw_mix
from tireforce.simulator.tire import load_tire, magic_formula


@pytest.fixture(scope="module")
def brush():
    return load_tire("brush_215_60r16")


def test_brush_small_slip_slopes_are_the_stiffnesses(brush):
    # at Fz = Fz0: Kx = Fz0 pKx1 = 4500 * 18 = 81 kN; Ky = pKy1 Fz0 sin(2 atan(1/pKy2))
    ky = 9.0 * 4500 * math.sin(2 * math.atan(1 / 1.2))
    fx, _ = magic_formula(1e-4, 0.0, 4500.0, 0.85, brush)
    _, fy = magic_formula(0.0, 1e-4, 4500.0, 0.85, brush)
    assert fx / 1e-4 == pytest.approx(81000.0, rel=1e-3)
    assert fy / 1e-4 == pytest.approx(ky, rel=1e-3)


def test_brush_full_sliding_force(brush):
    # locked wheel (kappa = -1): theoretical slip huge, mu -> 0.8 (slide ratio) * 0.85 * 1.0
    fx, fy = magic_formula(-1.0, 0.0, 4500.0, 0.85, brush)
    assert fy == pytest.approx(0.0, abs=1e-6)
    assert fx == pytest.approx(-0.8 * 0.85 * 4500.0, rel=0.01)


def test_brush_combined_force_points_along_the_stiffness_vector(brush):
    k, a = -0.05, 0.05
    fx, fy = magic_formula(k, a, 4500.0, 0.85, brush)
    kx, ky = 4500 * 18.0, 9.0 * 4500 * math.sin(2 * math.atan(1 / 1.2))
    sx, sy = k / (1 + k), math.tan(a) / (1 + k)
    assert math.atan2(fy, fx) == pytest.approx(math.atan2(ky * sy, kx * sx), abs=1e-9)
    assert math.hypot(fx, fy) < 0.85 * 4500.0


def test_mounting_lever_arm_and_tilt_by_hand():
    f = np.array([[0.0, 0.0, GRAVITY]])
    rates = np.array([[0.0, 0.0, 0.5]])
    dots = np.array([[0.0, 0.0, 2.0]])
    # 0.4 m ahead of the CG: centripetal -r^2 dx on x, r_dot dx on y
    fs, _ = mount_imu(f, rates, dots, Mounting(offset=(0.4, 0.0, 0.0)))
    assert fs[0, 0] == pytest.approx(-0.25 * 0.4)
    assert fs[0, 1] == pytest.approx(2.0 * 0.4)
    # pitched by 0.01 rad: gravity leaks into x by -g sin(0.01)
    fs, _ = mount_imu(f, rates * 0, dots * 0, Mounting(misalignment=(0.0, 0.01, 0.0)))
    assert fs[0, 0] == pytest.approx(-GRAVITY * math.sin(0.01))
    with pytest.raises(Exception, match="units"):
        Mounting(misalignment=(0.0, 5.0, 0.0))


def test_vehicle_draw_stays_in_the_spread():
    nominal = load_vehicle()
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = draw_vehicle(nominal, WIDE_SPREAD, rng)
        assert 0.98 <= v.wheel_radius / nominal.wheel_radius <= 1.02
        assert v.wheelbase == pytest.approx(nominal.wheelbase)
        assert 1.0 <= v.mass / nominal.mass <= 1.2


def test_plant_mix_is_seeded_and_splits_never_share_a_run():
    a = plant_mix("sedan-mf", "train", 3, seed=1)
    b = plant_mix("sedan-mf", "train", 3, seed=1)
    c = plant_mix("sedan-mf", "validation", 3, seed=1)
    assert [r.seed for r in a] == [r.seed for r in b]
    assert [r.plant.vehicle for r in a] == [r.plant.vehicle for r in b]
    assert not {r.seed for r in a} & {r.seed for r in c}
    assert all(r.plant.vehicle_file == load_vehicle() for r in a)
    assert {r.plant.tire.model for r in plant_mix("sedan-brush", "test", 2)} == {"brush"}
    assert set(FAMILIES["sedan-mf"].tires).isdisjoint(FAMILIES["sedan-brush"].tires)


def test_mu_blind_demands_do_not_depend_on_the_road():
    veh = load_vehicle()
    by_road: dict[str, list[float]] = {}
    for i in range(56):
        sc = draw_mix("mu-blind", i, seed=0, vehicle=veh, split="train")
        by_road.setdefault(sc.road[0]["left"], []).append(sc.speed_kmh)
    # the legacy mix caps the double-lane-change speed by mu (58 km/h on ice); mu-blind not
    assert max(by_road["ice"]) > 80.0
    assert abs(np.mean(by_road["ice"]) - np.mean(by_road["dry_asphalt"])) < 25.0


def test_esc_catches_a_limit_step_on_ice():
    def run(esc):
        sc = Scenario(
            name="ice-step",
            duration=6.0,
            speed_kmh=80.0,
            steering={
                "mode": "open_loop",
                "inputs": [{"kind": "step", "t0": 1.0, "amplitude": 0.08, "rise_time": 0.15}],
            },
            road=[{"start": 0.0, "left": "ice"}],
            sensors="ideal",
            esc=esc,
        )
        return simulate(sc, seed=0).data

    off, on = run(False), run(True)
    brakes = on[[f"true_brake_torque_{w}" for w in ("fl", "fr", "rl", "rr")]].to_numpy()
    # the controller brakes one wheel (understeer on ice: the inner rear) with no braking demand
    assert brakes.max() > 20.0
    assert (brakes.max(axis=0) > 1.0).sum() == 1
    assert off[[c for c in off.columns if c.startswith("true_brake")]].to_numpy().max() == 0.0
    # on ice the car is at the limit: |a_y| near mu g
    assert np.abs(off["true_ay"]).max() > 0.8 * 0.25 * GRAVITY
    # and never yaws the car beyond what the road gives (|a_y| + 1 m/s^2) / u
    u = on["true_u"].to_numpy()
    bound = (np.abs(on["true_ay"]) + 1.0) / u
    assert np.all(np.abs(on["true_yaw_rate"]) <= 1.1 * bound + 0.05)


def test_cli_writes_a_plant_family_split(tmp_path):
    import json

    from typer.testing import CliRunner

    from tireforce.cli import app

    out = tmp_path / "brush"
    args = ["simulate", "--family", "sedan-brush", "--split", "validation", "--runs", "1"]
    res = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    (f,) = sorted(out.glob("*.parquet"))
    meta = json.loads(f.with_name(f.name + ".json").read_text())
    assert meta["plant"]["family"] == "sedan-brush" and meta["mix"]["split"] == "validation"
    assert meta["plant"]["tire"]["model"] == "brush"
    again = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert again.exit_code != 0 and "exists" in again.output
