"""The brake deficit's resistive offset from the mass observer (observer setting
``spin_offset``) against the simulator's truth.

The accelerometer's constant bias b enters the body's x balance as m b: the file's
resistive model (c_rr and drag) does not hold it, so a negative bias reads as a brake force
the hub torques lack. The mass observer's offset c_0 (identified while cruising) holds it.
Expectations are the simulator's ``fx_*`` truth, not the observers' equations.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.assembly import front_stages, run_recording, step_recording
from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import mass as M
from tireforce.observers.stage import B_FX, ObserverStage
from tireforce.params import load_vehicle
from tireforce.pipeline import EstimatorConfig
from tireforce.simulator import Scenario, simulate

from ._helpers import HAND_TIRE, forces_of

#: The injected accelerometer bias [m/s^2] (the CommonRoad plant's is up to -0.156; an
#: automotive MEMS offset plus a mounting tilt of 1 deg is about 0.17).
BIAS = -0.25


@pytest.fixture(scope="module")
def biased_cruise():
    """The Table 4 car cruising at 80 km/h for 30 s, a_x read with the bias BIAS."""
    veh = load_vehicle()
    df = simulate(Scenario(name="cruise-offset", duration=30.0, speed_kmh=80.0),
                  vehicle=veh, seed=7).data  # fmt: skip
    df = df[[c for c in df.columns if c in ESTIMATOR_INPUTS or c.startswith("fx_")]].copy()
    df["ax"] = df["ax"] + BIAS
    return veh, df


def _observed(veh, df, spin_offset):
    """The guard, conditioning, lever arm, mass and sideslip stages and the force observers."""
    settings = {"spin_offset": spin_offset}
    cfg = EstimatorConfig(observer_settings={**EstimatorConfig().observer_settings, **settings})
    stages = front_stages(veh, cfg, HAND_TIRE)
    stages.append(ObserverStage(veh, False, cfg.observer_settings, HAND_TIRE, True))
    inputs = df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]
    return run_recording(stages, inputs)


def _rmse(est, truth, rows):
    return np.sqrt(np.mean((est[rows] - truth[rows]) ** 2, axis=0))


def test_an_accelerometer_bias_is_not_read_as_brake_force(biased_cruise):
    """The last 10 s of the cruise: with the identified offset every wheel's Fx stays near
    the truth; with the file's model alone the bias's m b (353 N) less the dead band reads
    as brakes. Measured 2026-12-20 (RMSE fl/fr/rl/rr): identified 27.3 / 27.0 / 14.3 / 14.0 N,
    file 60.1 / 59.2 / 29.5 / 28.3 N; what the identified offset leaves is the rolling
    resistance's identification, which reads a share of the bias (its gain capped at 0.26,
    :data:`tireforce.observers.wheel_spin.CRR_AX_BIAS_SD`: c_0 cannot tell a bias from
    rolling resistance)."""
    veh, df = biased_cruise
    truth = forces_of(df, "fx")
    late = slice(len(df) - 1000, len(df))
    on = _observed(veh, df, True)
    off = _observed(veh, df, False)
    e_on = _rmse(on["observed"][:, B_FX : B_FX + 4], truth, late)
    e_off = _rmse(off["observed"][:, B_FX : B_FX + 4], truth, late)
    # the offset was identified from the cruise: its sigma well below the prior's
    c0, sd = on["mass"][-1, 2], on["mass"][-1, 3]
    assert sd < 0.5 * M.pack_params(veh)[M.P_SC0], (c0, sd)
    # and it holds the bias: c_0 = rolling resistance - m b (the file's c_rr m g + 353 N)
    expected = veh.rolling_resistance * veh.mass * 9.80665 - veh.mass * BIAS
    assert abs(c0 - expected) < 0.3 * abs(veh.mass * BIAS), (c0, expected)
    # the file's model is biased (false brakes), the identified offset is not
    assert np.all(e_on < 0.4 * abs(veh.mass * BIAS) / 4.0), e_on
    assert np.all(e_off > 1.6 * e_on), (e_off, e_on)


def test_default_off_is_bitwise_the_file_model(biased_cruise):
    """The setting off (the default) gives the file's resistive model bitwise, and the mass
    field's mass columns keep their meaning (the estimate's ``mass`` / ``mass_sigma``)."""
    veh, df = biased_cruise
    short = df.iloc[:1500].reset_index(drop=True)
    assert EstimatorConfig().observer_settings["spin_offset"] is False
    off = _observed(veh, short, False)
    cfg = EstimatorConfig()
    stages = front_stages(veh, cfg, HAND_TIRE)
    stages.append(ObserverStage(veh, False, cfg.observer_settings, HAND_TIRE, True))
    default = run_recording(stages, short[[c for c in short.columns if c in ESTIMATOR_INPUTS]])
    np.testing.assert_array_equal(off["observed"], default["observed"])
    assert off["mass"].shape[1] == M.N_MASS == len(M.MASS_FIELDS)
    assert M.MASS_FIELDS[:2] == ("mass", "mass_sigma")


def test_batch_equals_step_with_the_offset(biased_cruise):
    veh, df = biased_cruise
    short = df.iloc[::2].iloc[:800].reset_index(drop=True)  # 50 Hz
    batch = _observed(veh, short, True)["observed"]
    cfg = EstimatorConfig(
        observer_settings={**EstimatorConfig().observer_settings, "spin_offset": True}
    )
    stages = front_stages(veh, cfg, HAND_TIRE)
    stages.append(ObserverStage(veh, False, cfg.observer_settings, HAND_TIRE, True))
    inputs = short[[c for c in short.columns if c in ESTIMATOR_INPUTS]]
    step = step_recording(stages, inputs, ("observed",))["observed"]
    np.testing.assert_allclose(step, batch, atol=1e-9, rtol=0)


def test_unidentified_offset_falls_back_to_the_file_model(biased_cruise):
    """The mass observer off: its offset stays the prior with the prior's sigma, so the
    setting gives the file's resistive model bitwise."""
    veh, df = biased_cruise
    short = df.iloc[:1500].reset_index(drop=True)

    def observed(spin_offset):
        settings = {**EstimatorConfig().observer_settings, "mass_observer": False,
                    "spin_offset": spin_offset}  # fmt: skip
        cfg = EstimatorConfig(observer_settings=settings)
        stages = front_stages(veh, cfg, HAND_TIRE)
        stages.append(ObserverStage(veh, False, cfg.observer_settings, HAND_TIRE, True))
        S = run_recording(stages, short[[c for c in short.columns if c in ESTIMATOR_INPUTS]])
        return S

    on, off = observed(True), observed(False)
    np.testing.assert_array_equal(on["mass"][:, 3], M.pack_params(veh)[M.P_SC0])
    np.testing.assert_array_equal(on["observed"], off["observed"])
