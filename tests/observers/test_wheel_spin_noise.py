"""Fx against the accelerometer's own noise: no false brakes, no noise in the torque-free split.

The x balance reads m a_x at full gain, so a sample's accelerometer noise sigma_ax is
m sigma_ax newtons of force. Checked on a gentle serpentine of a sedan-mf plant with the
``real-test`` sensor grade (white a_x noise 0.15 m/s^2) in which no friction brake acts
(``true_brake_torque_*`` 0): against the simulator's ``fx_*`` truth and the sensor grade's
noise, with the observer's noise terms on (the defaults) and off.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tireforce.observers.wheel_spin import WheelSpinObserver
from tireforce.simulator import Scenario, simulate
from tireforce.simulator.plants import draw_plant
from tireforce.simulator.sensors import sensor_spec

from ._helpers import WHEELS, forces_of
from .test_torque_free_fx import _torque_free_fx
from .test_wheel_spin_brakes import BRAKES, _fx, _rmse

GRADE = "real-test"


@pytest.fixture(scope="module")
def noisy_serpentine():
    """15 s at 60 km/h with a gentle sine steer, no brakes; the real-test sensors."""
    plant = draw_plant("sedan-mf", np.random.default_rng(5))
    plant = dataclasses.replace(plant, sensors=sensor_spec(GRADE), sensor_grade=GRADE)
    sc = Scenario(
        name="noisy-serpentine",
        duration=15.0,
        speed_kmh=60.0,
        steering={
            "mode": "open_loop",
            "inputs": [
                {"kind": "sine", "t0": 2.0, "amplitude": 0.03, "frequency": 0.3, "cycles": 3}
            ],
        },  # fmt: skip
    )
    return simulate(sc, plant=plant, seed=7).data, plant.vehicle_file


def test_accelerometer_noise_is_learnt(noisy_serpentine):
    # the raw a_x's white noise against the sensor grade's (0.15 m/s^2); measured 2026-12-19:
    # 0.152 m/s^2
    df, vehicle = noisy_serpentine
    obs = WheelSpinObserver(vehicle)
    w = [f"omega_{k}" for k in WHEELS]
    obs.run(df["t"].to_numpy(), df[w].to_numpy(), forces_of(df, "fz"),
            torque=df[[f"torque_{k}" for k in WHEELS]].to_numpy(), u=df["u"].to_numpy(),
            ax=df["ax"].to_numpy())  # fmt: skip
    assert obs.accelerometer_noise == pytest.approx(sensor_spec(GRADE).accel_noise, rel=0.15)


def test_no_false_brakes_from_accelerometer_noise(noisy_serpentine):
    # measured 2026-12-19 (force observer, hub torques): front RMSE 16.4 / 15.3 N with the
    # noise band, 38.0 / 35.8 N without it (false brake pulses up to 288 N), 10.6 / 10.1 N
    # with the hub torques alone; the true |Fx| peaks at 32 / 57 N front / rear
    df, vehicle = noisy_serpentine
    assert np.abs(df[BRAKES].to_numpy()).max() < 1.0  # no friction brake acts
    truth = forces_of(df, "fx")
    band, _ = _fx(df, vehicle)
    raw, _ = _fx(df, vehicle, brake_noise_band=0.0)
    e_band, e_raw = _rmse(band, truth), _rmse(raw, truth)
    assert np.all(e_band[:2] < 0.6 * e_raw[:2]), (e_band, e_raw)
    assert np.all(e_band < 25.0), e_band  # 0.6 % of a static wheel load
    assert np.all(np.isfinite(band))


def test_torque_free_split_filters_the_accelerometer_noise(noisy_serpentine):
    # measured 2026-12-19 (no hub torques): RMSE 23.9 / 24.1 / 24.3 / 24.4 N with the body
    # force filtered, 35.3 / 35.6 / 35.2 / 35.3 N as read (2026-12-20, with the filter's
    # significance margin: 6.1 / 5.6 / 6.2 / 7.2 N)
    df, vehicle = noisy_serpentine
    truth = forces_of(df, "fx")
    filtered, _ = _torque_free_fx(df, vehicle)
    raw, _ = _torque_free_fx(df, vehicle, torque_free_noise_time=0.0)
    e_f, e_raw = _rmse(filtered, truth), _rmse(raw, truth)
    assert np.all(e_f < 0.8 * e_raw), (e_f, e_raw)
    assert np.all(e_f < 30.0), e_f


def test_quiet_accelerometer_is_read_as_it_is(runs, vehicles):
    # the default sensors' a_x in a lane change: the torque-free filter follows the
    # manoeuvre (it does not lag it: within 5 % of the unfiltered split's error)
    df = runs[("table4", "iso3888-2", 100.0)]
    truth = forces_of(df, "fx")
    filtered, _ = _torque_free_fx(df, vehicles["table4"])
    raw, _ = _torque_free_fx(df, vehicles["table4"], torque_free_noise_time=0.0)
    assert np.all(_rmse(filtered, truth) <= 1.05 * _rmse(raw, truth))


@pytest.mark.parametrize(
    "kw", [{"brake_noise_band": -1.0}, {"torque_free_noise_time": np.nan},
           {"torque_free_noise_time": np.inf}],
)  # fmt: skip
def test_bad_noise_settings_refused(kw, vehicles):
    with pytest.raises(ValueError):
        WheelSpinObserver(vehicles["table4"], **kw).reset()


def test_noise_settings_are_observer_settings(vehicles):
    from tireforce.config import OBSERVER_DEFAULTS, EstimatorConfig
    from tireforce.observers import wheel_spin as ws
    from tireforce.observers.stage import ObserverStage

    assert OBSERVER_DEFAULTS["brake_noise_band"] == ws.BRAKE_NOISE_BAND
    cfg = EstimatorConfig(observer_settings={"brake_noise_band": 0.0,
                                             "torque_free_noise_time": 0.0})  # fmt: skip
    stage = ObserverStage(vehicles["table4"], settings=cfg.observer_settings)
    assert stage.pw[ws.P_B_NOISE] == 0.0 and stage.pw[ws.P_X_TAU] == 0.0
    default = ObserverStage(vehicles["table4"]).pw
    assert default[ws.P_B_NOISE] == ws.BRAKE_NOISE_BAND
    assert default[ws.P_X_TAU] == ws.TORQUE_FREE_NOISE_TIME
