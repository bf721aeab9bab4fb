"""Fx under a production-CAN yaw-rate quantisation (issue 12: moves < 1 % of the static load).

The full estimator (input guard, sideslip observer, wheel-spin observer) on a brush-tire plant
(the sedan-brush family's run s2-001, where the quantisation protocol found the worst case):
at 14 s the stability control brakes the front right wheel while the yaw rate swings from
+0.5 to -0.4 rad/s, the guard's spike gate rejects yaw-rate samples, and the brake deficit's
slip evidence reads the wheel-centre speeds u - r y_i. Measured 2026-12-20: with the
rejected yaw rate read as 0 the 0.1 deg/s quantisation moved Fx fl / fr by 1.78 / 2.72 % of
the static load (it moves the first rejected sample); bridged by the sideslip observer's
yaw rate 0.29 / 0.35 %. The estimate is also checked against the simulator's ``fx_*`` truth
(RMSE 230 / 164 / 71 / 88 N against an RMS of 607 / 505 / 645 / 585 N), so a change that
froze Fx would not pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.physics import static_loads
from tireforce.report.quantisation import quantise

from ._helpers import WHEELS, forces_of

#: The goal's yaw-rate step [rad/s] (0.1 deg/s).
YAW_LSB = float(np.deg2rad(0.1))


@pytest.fixture(scope="module")
def esc_pulse():
    """sedan-brush-test-s2-001: a stability-control pulse in a steep yaw transient."""
    from tireforce.simulator.plants import plant_mix

    run = plant_mix("sedan-brush", "test", 4, seed=2)[1]
    assert run.name == "sedan-brush-test-s2-001"
    return run.simulate().data


@pytest.fixture(scope="module")
def estimator():
    """A small physics-first estimator (the observers' forces; fit on one short run)."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    train = [simulate("iso7401-sine", seed=1, duration=10.0).data]
    cfg = EstimatorConfig(
        learner_params={"n_rules_init": 2, "max_rules": 2, "batch_epochs": 1},
        train_stride=4,
        min_road_samples=50,
    )
    return OnlineEstimator(config=cfg).fit(train)


def test_yaw_rate_quantisation_moves_fx_little(esc_pulse, estimator):
    df = esc_pulse
    fz0 = static_loads(estimator.vehicle)
    clean = estimator.predict(df)
    quant = estimator.predict(quantise(df, {"yaw_rate": YAW_LSB}))
    cols = [f"fx_{w}" for w in WHEELS]
    a, b = clean[cols].to_numpy(float), quant[cols].to_numpy(float)
    assert np.isfinite(a).all() and np.isfinite(b).all()
    moved = 100.0 * np.sqrt(np.mean((b - a) ** 2, axis=0)) / fz0
    assert np.all(moved < 1.0), moved
    # and the estimate follows the truth (the brakes the hub torques lack included)
    truth = forces_of(df, "fx")
    err = np.sqrt(np.mean((a - truth) ** 2, axis=0))
    assert np.all(err < 0.5 * np.sqrt(np.mean(truth**2, axis=0))), err
