"""Fx with hub torques that lack the friction brakes, and the rolling resistance identified.

The hub motors report their own torque only; the friction and stability-control brake
torques (``true_brake_torque_*``, truth only) are missing from it. Checked against the
simulator's ``fx_*`` truth on a car of a family the estimator was not built on (brush tire,
a heavier car than its data sheet), and on a plant whose rolling resistance is not the data
sheet's.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import ForceObserver
from tireforce.observers.wheel_spin import WheelSpinObserver
from tireforce.simulator import Scenario, simulate
from tireforce.simulator.plants import draw_plant

from ._helpers import WHEELS, forces_of

BRAKES = [f"true_brake_torque_{w}" for w in WHEELS]


def _fx(df, vehicle, **kw):
    """Fx of the force observer (hub torques) and its wheel-spin observer."""
    fo = ForceObserver(vehicle)
    fo._build()
    fo.longitudinal_ = WheelSpinObserver(vehicle, **kw)
    fo.longitudinal_.reset()
    out = fo.run_arrays({c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df})
    return out["fx"], fo.longitudinal_


def _rmse(est, truth, rows=slice(None)):
    return np.sqrt(np.mean((est[rows] - truth[rows]) ** 2, axis=0))


@pytest.fixture(scope="module")
def esc_on_snow():
    """A brush-tire plant (sedan-brush family) in a sine steer on snow with a braking phase:
    the stability control brakes single front wheels, the brakes blend in."""
    plant = draw_plant("sedan-brush", np.random.default_rng(11))
    sc = Scenario(
        name="esc-snow-sine",
        duration=10.0,
        speed_kmh=55.0,
        steering={
            "mode": "open_loop",
            "inputs": [
                {"kind": "sine", "t0": 1.0, "amplitude": 0.2, "frequency": 0.6, "cycles": 5}
            ],
        },  # fmt: skip
        speed=[
            {"kind": "hold", "duration": 5.0},
            {"kind": "brake", "decel": 1.5, "duration": 2.0},
            {"kind": "hold"},
        ],  # fmt: skip
        road=[{"start": 0.0, "left": "snow"}],
        esc=True,
    )
    return simulate(sc, plant=plant, seed=2).data, plant


def test_brake_torques_missing_from_the_hub_torque_are_recovered(esc_on_snow):
    # measured 2026-12-19: front RMSE 492 / 485 N with the hub torques alone, 191 / 210 N with
    # the brake deficit (peak |Fx| 1847 / 1836 N); the rear 28 / 20 -> 49 / 78 N (the slip
    # evidence puts part of a front pulse on a rear wheel of lower load)
    df, plant = esc_on_snow
    truth = forces_of(df, "fx")
    braked = df[BRAKES].to_numpy()[:, :2].max(axis=1) > 100.0
    assert braked.mean() > 0.1  # the run does brake beyond the hub torques
    hub, _ = _fx(df, plant.vehicle_file, brake_deficit=False)
    full, _ = _fx(df, plant.vehicle_file)
    e_hub, e_full = _rmse(hub, truth), _rmse(full, truth)
    assert np.all(e_full[:2] < 0.5 * e_hub[:2]), (e_full, e_hub)
    assert np.all(e_full[:2] < 0.15 * np.abs(truth[:, :2]).max(axis=0)), e_full
    e_braked = _rmse(full, truth, braked)[:2]
    assert np.all(e_braked < 0.5 * _rmse(hub, truth, braked)[:2]), e_braked
    assert np.all(e_full[2:] < 120.0), e_full  # the rear keeps a bounded error
    assert np.all(np.isfinite(full))


def test_no_brake_deficit_while_cruising_on_a_heavier_car(runs, vehicles):
    # the straight cruise brakes nothing: the deficit adds nothing beyond the dead band
    df = runs[("table4", "straight", 100.0)]
    assert df[BRAKES].to_numpy().max() < 1.0
    truth = forces_of(df, "fx")
    hub, _ = _fx(df, vehicles["table4"], brake_deficit=False)
    full, _ = _fx(df, vehicles["table4"])
    assert np.all(_rmse(full, truth) <= _rmse(hub, truth) + 1.0)


@pytest.fixture(scope="module")
def low_rolling_resistance(vehicles):
    """A Table 4 car whose tires roll with c_rr 0.006 (its data sheet says 0.012), cruising
    at 80 km/h for 30 s."""
    plant_car = vehicles["table4"].replace(rolling_resistance=0.006)
    sc = Scenario(name="cruise-low-crr", duration=30.0, speed_kmh=80.0)
    return simulate(sc, vehicle=plant_car, seed=6).data


def test_rolling_resistance_is_identified_while_cruising(low_rolling_resistance, vehicles):
    # The plant's c_rr (0.006) lies 2 prior spreads (CRR_PRIOR_SD 0.003) below the file's
    # 0.012, and the accelerometer's bias caps the evidence's gain (CRR_AX_BIAS_SD), so the
    # identification moves part of the way: measured 2026-12-20 c_rr 0.0107 after 30 s
    # (0.0075 before the bias floor); the Fx error still below the file's value kept.
    df = low_rolling_resistance
    truth = forces_of(df, "fx")
    ident, obs = _fx(df, vehicles["table4"])
    kept, kept_obs = _fx(df, vehicles["table4"], crr_prior=np.inf)
    assert kept_obs.rolling_resistance == pytest.approx(0.012)
    assert 0.006 < obs.rolling_resistance < 0.0115
    late = slice(len(df) - 1000, len(df))
    e_ident, e_kept = _rmse(ident, truth, late), _rmse(kept, truth, late)
    assert np.all(e_ident < 0.95 * e_kept), (e_ident, e_kept)


@pytest.fixture(scope="module")
def file_rolling_resistance(vehicles):
    """The Table 4 car with its data sheet's c_rr, cruising at 80 km/h for 30 s."""
    sc = Scenario(name="cruise-file-crr", duration=30.0, speed_kmh=80.0)
    return simulate(sc, vehicle=vehicles["table4"], seed=7).data


def test_an_accelerometer_bias_is_not_read_as_rolling_resistance(file_rolling_resistance, vehicles):
    # A constant a_x bias b enters the cruising balance as m b: read as rolling resistance
    # in full it would move every wheel's Fx by about m b / 4 (here 0.1 m/s^2 on 1500 kg:
    # 38 N). Measured 2026-12-20 over the last 10 s against the truth: RMSE 8.1 / 8.1 / 5.6 /
    # 5.5 N and c_rr 0.0105 (file's value kept: 4.0-4.3 N; without the bias floor, the
    # evidence's gain to 1: 23.3 / 23.2 / 13.0 / 12.9 N and c_rr 0.0068).
    df = file_rolling_resistance.copy()
    veh = vehicles["table4"]
    bias = 0.1
    df["ax"] = df["ax"] + bias
    truth = forces_of(df, "fx")
    ident, obs = _fx(df, veh)
    late = slice(len(df) - 1000, len(df))
    shift = veh.mass * bias / 4.0
    e = _rmse(ident, truth, late)
    kept, _ = _fx(df, veh, crr_prior=np.inf)
    e_kept = _rmse(kept, truth, late)
    assert np.all(e < e_kept + 0.4 * shift), (e, e_kept, shift)
    assert abs(obs.rolling_resistance - veh.rolling_resistance) < 0.4 * bias / 9.80665


def test_batch_equals_step_with_the_brake_deficit(esc_on_snow):
    df, plant = esc_on_snow
    rows = slice(150, 750)  # the sine on snow and the braking, stability-control pulses within
    part = df.iloc[rows]
    batch_obs = WheelSpinObserver(plant.vehicle_file)
    step_obs = WheelSpinObserver(plant.vehicle_file)
    t = part["t"].to_numpy()
    omega = part[[f"omega_{w}" for w in WHEELS]].to_numpy()
    torque = part[[f"torque_{w}" for w in WHEELS]].to_numpy()
    fz = forces_of(part, "fz")
    kw = {k: part[c].to_numpy() for k, c in (("u", "u"), ("ax", "ax"), ("ay", "ay"),
          ("yaw_rate", "yaw_rate"), ("delta_fl", "delta_fl"), ("delta_fr", "delta_fr"))}  # fmt: skip
    batch = batch_obs.run(t, omega, fz, torque=torque, **kw)["fx"]
    step = np.vstack([
        step_obs.step(t[k], omega[k], fz[k], torque=torque[k],
                      **{n: v[k] for n, v in kw.items()})["fx"]
        for k in range(len(t))
    ])  # fmt: skip
    np.testing.assert_allclose(step, batch, rtol=0, atol=1e-9)
    assert batch_obs.rolling_resistance == step_obs.rolling_resistance


def _fx_kernel(df, vehicle, ax, measured):
    """Fx from the wheel-spin kernel with the a_x ``ax`` and the guard's verdict ``measured``."""
    from tireforce.observers import wheel_spin as ws

    p = ws.pack_params(vehicle)
    st = ws.new_state(p)
    cols = {k: df[c].to_numpy(float) for k, c in (("u", "u"), ("ay", "ay"), ("r", "yaw_rate"),
            ("dfl", "delta_fl"), ("dfr", "delta_fr"))}  # fmt: skip
    omega = df[[f"omega_{w}" for w in WHEELS]].to_numpy(float)
    torque = df[[f"torque_{w}" for w in WHEELS]].to_numpy(float)
    fz = forces_of(df, "fz")
    t = df["t"].to_numpy(float)
    row = np.empty(ws.N_OUT)
    fx = np.empty((len(t), 4))
    for k in range(len(t)):
        ws.wheel_spin_step(st, p, t[k], omega[k], torque[k], True, fz[k], cols["u"][k], ax[k],
                           cols["ay"][k], cols["r"][k], cols["dfl"][k], cols["dfr"][k], row,
                           bool(measured[k]))  # fmt: skip
        fx[k] = row[ws.O_FX : ws.O_FX + 4]
    return fx


def test_no_brake_deficit_from_an_a_x_the_guard_rejects(runs, vehicles):
    # a cruise whose accelerometer reads 1 m/s^2 of deceleration too much from its middle on
    # (a bias step the guard rejects): read at full gain, m a_x would be false brakes; past
    # BRAKE_AX_HOLD after the last accepted sample Fx is the hub torques' alone
    from tireforce.observers.wheel_spin import BRAKE_AX_HOLD

    df = runs[("table4", "straight", 100.0)]
    veh = vehicles["table4"]
    truth = forces_of(df, "fx")
    t = df["t"].to_numpy()
    t0 = t[len(t) // 2]
    ax = df["ax"].to_numpy() - np.where(t >= t0, 1.0, 0.0)
    late = t >= t0 + BRAKE_AX_HOLD + 0.1
    rejected = _fx_kernel(df, veh, ax, t < t0)
    trusted = _fx_kernel(df, veh, ax, np.ones(len(t), bool))
    hub, _ = _fx(df, veh, brake_deficit=False)
    e_rej, e_trust, e_hub = (_rmse(f, truth, late) for f in (rejected, trusted, hub))
    # the failure this guards against (measured 2026-12-19: 62 / 70 / 18 / 17 N against the
    # hub torques' 16 / 16 / 9 / 9 N; the slip evidence puts the false brakes in front)
    assert e_trust[:2].sum() > e_hub[:2].sum() + 50.0, (e_trust, e_hub)
    assert np.all(e_rej <= e_hub + 1.0), (e_rej, e_hub)
