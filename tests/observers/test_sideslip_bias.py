"""The sideslip EKF's accelerometer biases at the limit (issue 13), against simulator truth.

The simulator's accelerometer bias is a constant drawn per run plus a MEMS random walk of
about 1e-3 m/s^2 per sqrt(s) (:mod:`tireforce.simulator.sensors`): an estimate that moves by
a tenth of a m/s^2 within a second is taking up the tire model's errors, not a bias. On a
limit run the held design (``bias_hold`` with the MEMS drift 1e-6, a candidate of the
decision ``sideslip_bias``; not the default) must keep the bias within ``BIAS_MOVE_PER_S``
per second while beta stays within
the stated errors: the sedan-mf validation run 2 (steady cornering at the limit of a 0.35
road; the former design moved b_ay by 0.19 m/s^2 in a second there) and run 5 (a saturated
spiral on a 0.6 road, then a fast unwind; its beta max error of about 3 deg, in the unwind,
is not the bias's and misses issue 13's 1.5 deg goal). The former design (biases estimated
by every update, random walk 1e-4) moves the bias by more than twice the bound on both,
which the test shows so that the bound can fail. The consider update itself is checked against the dense Joseph
formula with the held gains zeroed.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers._linalg import joseph_update
from tireforce.observers.sideslip import B_AX, B_AY, BIAS_BITS, SideslipObserver, identify
from tireforce.params import load_vehicle
from tireforce.simulator.plants import plant_mix

#: Largest move of the estimated b_ay within any 1 s after the first 3 s [m/s^2].
BIAS_MOVE_PER_S = 0.03
#: beta on each run (u >= 5 m/s), the held design: (RMSE, max |error|) [deg].
BETA_BOUNDS = {2: (0.25, 0.75), 5: (1.0, 3.5)}


def _inputs(df):
    return df[[c for c in df.columns if c in ESTIMATOR_INPUTS]]


def _largest_move(t, b, window=1.0, after=3.0):
    m = t >= after
    t, b = t[m], b[m]
    k = int(round(window / np.median(np.diff(t))))
    return float(np.abs(b[k:] - b[:-k]).max())


@pytest.fixture(scope="module")
def identified():
    t4 = load_vehicle()
    return t4, identify([r.simulate().data for r in plant_mix("sedan-mf", "train", 3)], t4)


def _scores(obs, df):
    out = obs.run(_inputs(df))
    u = df["true_u"].to_numpy()
    beta = np.arctan2(df["true_v"].to_numpy(), np.maximum(np.abs(u), 0.1))
    err = np.rad2deg(out["beta"].to_numpy() - beta)[u >= 5.0]
    move = _largest_move(out["t"].to_numpy(), out["bias_ay"].to_numpy())
    return move, float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())


@pytest.mark.parametrize("index", sorted(BETA_BOUNDS))
def test_bias_does_not_jump_at_the_limit(identified, index):
    t4, model = identified
    df = plant_mix("sedan-mf", "validation", 6)[index].simulate().data
    assert float(np.abs(df["true_ay"]).max()) >= 0.7 * 9.81 * float(df["mu"].min())  # limit
    held = SideslipObserver(t4, model).with_settings(bias_hold=True, q_bias_ax=1e-6,
                                                     q_bias_ay=1e-6)  # fmt: skip
    move, rmse, emax = _scores(held, df)
    assert move <= BIAS_MOVE_PER_S, move
    assert rmse <= BETA_BOUNDS[index][0] and emax <= BETA_BOUNDS[index][1], (rmse, emax)
    old = SideslipObserver(t4, model).with_settings(bias_hold=False, q_bias_ax=1e-4,
                                                    q_bias_ay=1e-4)  # fmt: skip
    move_old, _, _ = _scores(old, df)
    assert move_old > 2.0 * BIAS_MOVE_PER_S, move_old  # the bound separates the designs


def test_consider_update_matches_dense_joseph():
    rng = np.random.default_rng(3)
    n = 8
    A = rng.normal(size=(n, n))
    P0 = A @ A.T + n * np.eye(n)
    H = rng.normal(size=n)
    x0 = rng.normal(size=n)
    y, R = 0.7, 0.3
    x, P = x0.copy(), P0.copy()
    work = [np.zeros(n) for _ in range(3)]
    nis = joseph_update(x, P, H, y, R, *work, BIAS_BITS)
    S = H @ P0 @ H + R
    K = P0 @ H / S
    K[[B_AX, B_AY]] = 0.0  # considered, not estimated
    IKH = np.eye(n) - np.outer(K, H)
    np.testing.assert_allclose(P, IKH @ P0 @ IKH.T + R * np.outer(K, K), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(x, x0 + K * y, rtol=1e-14)
    assert x[B_AX] == x0[B_AX] and x[B_AY] == x0[B_AY]
    assert nis == pytest.approx(y * y / S, rel=1e-14)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


def test_held_design_batch_equals_step(identified):
    """batch == step with the bias held, over a limit run's saturated phase (2.7-8 s)."""
    import pandas as pd

    from tireforce.observers.sideslip import OUTPUT_COLUMNS

    t4, model = identified
    df = _inputs(plant_mix("sedan-mf", "validation", 6)[2].simulate().data).iloc[:800]
    obs = SideslipObserver(t4, model).with_settings(bias_hold=True, q_bias_ax=1e-6,
                                                    q_bias_ay=1e-6)  # fmt: skip
    batch = obs.run(df)
    assert ((batch["flags"].to_numpy() & 4) > 0).sum() > 200  # the hold is exercised
    obs.reset()
    step = pd.DataFrame([obs.step(rec) for rec in df.to_dict("records")])[list(OUTPUT_COLUMNS)]
    np.testing.assert_allclose(step.to_numpy(float), batch.to_numpy(float), rtol=0, atol=1e-9)
