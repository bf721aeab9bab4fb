"""Unit tests of the sideslip observer: brush model arithmetic, kernel plumbing, bad input.

Expectations come from hand arithmetic (written out below) or from
:mod:`tireforce.physics.kinematics`, never from the observer's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from tireforce.errors import TireforceError
from tireforce.observers.axle_tire import (
    AxleTireModel,
    axle_cornering_stiffness,
    brush_force,
    brush_inverse,
    brush_slope,
    mf_force,
    mf_inverse,
    mf_slope,
)
from tireforce.observers.sideslip import (
    OUTPUT_COLUMNS,
    SideslipObserver,
    SideslipSettings,
    wheel_speed_along_heading,
)
from tireforce.params import load_vehicle
from tireforce.physics.kinematics import steer_per_wheel, wheel_centre_velocity

from ._helpers import HAND_TIRE

MODEL = HAND_TIRE  # not identified: these tests check arithmetic and plumbing


def test_brush_force_hand_values():
    # C = 1e5 N/rad, F_peak = 5000 N, t = 0.05: z = 1e5 * 0.05 / (3 * 5000) = 1/3,
    # F = 5000 (1 - (2/3)^3) = 5000 * 19/27 = 3518.52 N
    assert brush_force(0.05, 1e5, 5000.0) == pytest.approx(5000.0 * 19.0 / 27.0, rel=1e-12)
    assert brush_force(-0.05, 1e5, 5000.0) == pytest.approx(-5000.0 * 19.0 / 27.0, rel=1e-12)
    # saturation at t_sl = 3 F_peak / C = 0.15
    assert brush_force(0.15, 1e5, 5000.0) == pytest.approx(5000.0)
    assert brush_force(0.4, 1e5, 5000.0) == 5000.0
    # slope C (1 - z)^2 = 1e5 * 4/9 at z = 1/3; C at t = 0; 0 beyond the peak
    assert brush_slope(0.05, 1e5, 5000.0) == pytest.approx(1e5 * 4.0 / 9.0)
    assert brush_slope(0.0, 1e5, 5000.0) == pytest.approx(1e5)
    assert brush_slope(0.2, 1e5, 5000.0) == 0.0
    # inverse: round trip below the peak, NaN at and beyond it
    for t in (-0.12, -0.01, 0.0, 0.03, 0.1):
        assert brush_inverse(brush_force(t, 1e5, 5000.0), 1e5, 5000.0) == pytest.approx(
            t, abs=1e-12
        )
    assert math.isnan(brush_inverse(5000.0, 1e5, 5000.0))
    assert math.isnan(brush_inverse(-6000.0, 1e5, 5000.0))


def test_mf_form_hand_values():
    # D = 5000, C_s = 1.5, E = 0, B = 1e5 / (1.5 * 5000) = 13.33: at t = 0.03, B t = 0.4,
    # F = 5000 sin(1.5 atan(0.4)) = 5000 sin(0.57108) = 2702.9 N
    assert mf_force(0.03, 1e5, 5000.0, 1.5, 0.0) == pytest.approx(
        5000.0 * math.sin(1.5 * math.atan(0.4)), rel=1e-12
    )
    # slope C at t = 0, peak D where 1.5 atan(B t) = pi/2, i.e. B t = tan(pi/3) = sqrt(3)
    assert mf_slope(0.0, 1e5, 5000.0, 1.5, 0.0) == pytest.approx(1e5)
    t_peak = math.sqrt(3.0) / (1e5 / 7500.0)
    assert mf_force(t_peak * 1.01, 1e5, 5000.0, 1.5, 0.0) == 5000.0
    for t in (-0.05, 0.01, 0.05):  # below the peak for every E here
        for e in (-1.0, 0.0, 0.5):
            f = mf_force(t, 1e5, 5000.0, 1.5, e)
            assert mf_inverse(f, 1e5, 5000.0, 1.5, e) == pytest.approx(t, abs=1e-9)
    assert math.isnan(mf_inverse(5000.0, 1e5, 5000.0, 1.5, 0.0))


def test_axle_stiffness_hand_values():
    # axle load 9000 N -> 4500 N per tire: 2 (15 * 4500 - 1e-3 * 4500^2) = 2 * 47250 = 94500
    assert axle_cornering_stiffness(9000.0, 15.0, 1e-3) == pytest.approx(94500.0)
    # far beyond the parabola's peak the floor 0.2 k1 Fz holds: 2 * 0.2 * 15 * 20000
    assert axle_cornering_stiffness(40000.0, 15.0, 1e-3) == pytest.approx(120000.0)


def test_kernel_wheel_speed_matches_physics_kinematics():
    veh = load_vehicle()
    u, v, r, d = 21.0, -0.7, 0.31, 0.04
    vx, _ = wheel_centre_velocity(u, v, r, steer_per_wheel(d, d * 0.9), veh.wheel_x, veh.wheel_y)
    steer = (d, d * 0.9, 0.0, 0.0)
    for k in range(4):
        got = wheel_speed_along_heading(u, v, r, steer[k], veh.wheel_x[k], veh.wheel_y[k])
        assert got == pytest.approx(float(vx[k]), abs=1e-12)


def _frame(n=800, dt=0.01, seed=3):
    """Sensor frame of a weaving drive (u r = a_y, free-rolling wheels) with dropped frames."""
    rng = np.random.default_rng(seed)
    veh = load_vehicle()
    t = np.arange(n) * dt + rng.uniform(0, 0.2 * dt, n)  # jitter
    u = 18.0 + 0.3 * np.sin(0.3 * t)
    r = 0.2 * np.sin(2 * np.pi * 0.6 * t)
    delta = r * veh.wheelbase / u
    steer = steer_per_wheel(delta, delta)
    vx, _ = wheel_centre_velocity(u, 0.0, r, steer, veh.wheel_x, veh.wheel_y)
    df = pd.DataFrame(
        {
            "t": t,
            "ax": rng.normal(0, 0.05, n),
            "ay": u * r + rng.normal(0, 0.05, n),
            "yaw_rate": r + rng.normal(0, 0.002, n),
            "delta_fl": delta,
            "delta_fr": delta,
            **{
                f"omega_{w}": vx[:, i] / veh.wheel_radius
                for i, w in enumerate("fl fr rl rr".split())
            },
        }
    )
    for col in ("ay", "omega_fl", "yaw_rate", "delta_fr"):
        df.loc[rng.random(n) < 0.02, col] = np.nan
    return df


@pytest.mark.parametrize(
    ("design", "measurement"), [("brush", "force"), ("brush", "slip"), ("kinematic", "force")]
)
def test_batch_equals_step(design, measurement):
    df = _frame()
    settings = SideslipSettings(design=design, measurement=measurement)
    obs = SideslipObserver(load_vehicle(), MODEL, settings)
    batch = obs.run(df)
    obs.reset()
    rows = [obs.step({k: v for k, v in rec.items()}) for rec in df.to_dict("records")]
    step = pd.DataFrame(rows)[list(OUTPUT_COLUMNS)]
    assert list(batch.columns) == list(OUTPUT_COLUMNS)
    np.testing.assert_allclose(step.to_numpy(float), batch.to_numpy(float), rtol=0, atol=1e-9)
    assert np.isfinite(batch.to_numpy(float)).all()
    # dropped frames are flagged
    assert ((batch["flags"].to_numpy() & 8) > 0).sum() > 10


def test_bad_input_is_a_clear_error_or_flagged():
    obs = SideslipObserver(load_vehicle(), MODEL)
    df = _frame(n=50)
    with pytest.raises(TireforceError, match="missing sensor column"):
        obs.run(df.drop(columns=["omega_rr"]))
    with pytest.raises(TireforceError, match="identified"):
        SideslipObserver(load_vehicle())
    with pytest.raises(TireforceError, match="design"):
        SideslipSettings(design="magic")
    with pytest.raises(TireforceError, match="measurement"):
        SideslipSettings(measurement="magic")
    # non-increasing and missing time stamps, an all-NaN sample: finite outputs
    df.loc[10, "t"] = df.loc[9, "t"]
    df.loc[20, "t"] = np.nan
    df.loc[30, [c for c in df.columns if c != "t"]] = np.nan
    out = obs.run(df)
    assert np.isfinite(out.to_numpy(float)).all()


def test_model_json_round_trip_and_validation(tmp_path):
    path = MODEL.save(tmp_path / "axle.json")
    assert AxleTireModel.load(path) == MODEL
    bad = MODEL.to_dict() | {"k1": -1.0}
    with pytest.raises(TireforceError, match="positive"):
        AxleTireModel.from_dict(bad)
    with pytest.raises(TireforceError, match="unknown"):
        AxleTireModel.from_dict(MODEL.to_dict() | {"pickle": 1})
    with pytest.raises(TireforceError, match="version"):
        AxleTireModel.from_dict(MODEL.to_dict() | {"version": 99})


def test_causal():
    """Changing the future leaves the past untouched."""
    df = _frame(n=400)
    obs = SideslipObserver(load_vehicle(), MODEL)
    a = obs.run(df)
    future = df.copy()
    future.loc[250:, "ay"] += 3.0
    future.loc[250:, "yaw_rate"] -= 0.1
    b = obs.run(future)
    np.testing.assert_array_equal(a.iloc[:250].to_numpy(), b.iloc[:250].to_numpy())
    assert not np.allclose(a["v"].iloc[260:], b["v"].iloc[260:])


def test_friction_input_moves_the_friction_state():
    """A friction input of 0.6 +- 0.02 (E12) on a weave of up to 0.37 g: the friction state
    follows it from its 0.85 prior; without input it stays at the prior (nothing saturates).
    (An input of 0.3 would be contradicted by the tires: 0.37 g needs mu >= 0.37.)"""
    df = _frame(n=600)
    obs = SideslipObserver(load_vehicle(), MODEL)
    from tireforce.observers.sideslip import O_MU, O_SMU, sensor_arrays

    Z, T, has_u = sensor_arrays(df)
    out = obs.run_arrays(Z, T, np.full(len(df), 0.6), np.full(len(df), 0.02), has_u)
    assert out[-1, O_MU] == pytest.approx(0.6, abs=0.03)
    assert out[-1, O_SMU] < 0.1  # far inside the 0.3 prior
    obs.reset()
    out = obs.run_arrays(Z, T, has_u=has_u)
    assert out[-1, O_MU] == pytest.approx(0.85, abs=0.05)
    assert out[-1, O_SMU] == pytest.approx(0.3, rel=0.1)
