"""The torque-free body force filter adapts its random walk only to a significant excess.

Without hub torques Fx is the split of m a_x + drag, filtered as a random walk seen through
the accelerometer's white noise (:func:`tireforce.observers.wheel_spin.adaptive_mean`). The
random walk follows the innovations' mean square less :data:`TORQUE_FREE_NOISE_MARGIN`
standard deviations of its own scatter. Checked against the simulator's ``fx_*`` truth with
the ``torque_*`` columns dropped: a gentle serpentine with a noisy accelerometer (the noise
is filtered more), a braking manoeuvre and a lane change with the default sensors (the
filter still follows the manoeuvre), at 50 and 100 Hz; and against a hand-computed filter.
"""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.observers import wheel_spin as ws

from ._helpers import forces_of
from .test_torque_free_fx import _rmse, _torque_free_fx
from .test_wheel_spin_noise import noisy_serpentine  # noqa: F401 (a fixture)


def test_noise_is_filtered_more_with_the_margin(noisy_serpentine):  # noqa: F811
    # measured 2026-12-20 (real-test grade, a_x white noise 0.15 m/s^2; the true |Fx|
    # peaks at 32 / 57 N front / rear): RMSE 6.1 / 5.6 / 6.2 / 7.2 N with the margin,
    # 23.9 / 24.1 / 24.3 / 24.4 N without
    df, vehicle = noisy_serpentine
    truth = forces_of(df, "fx")
    margin, _ = _torque_free_fx(df, vehicle)
    plain, _ = _torque_free_fx(df, vehicle, torque_free_noise_margin=0.0)
    e_m, e_p = _rmse(margin, truth), _rmse(plain, truth)
    assert np.all(e_m < 0.5 * e_p), (e_m, e_p)


@pytest.mark.parametrize(
    "key", [("table4", "brake-in-turn", 100.0), ("table4", "iso3888-2", 100.0),
            ("table4", "iso7401-sine", 50.0)],
)  # fmt: skip
def test_the_margin_follows_the_manoeuvre(runs, vehicles, key):
    # braking (|Fx| to ~3 kN within 0.3 s), a lane change and a sine steer at 50 Hz with
    # the default sensors: the margin does not lag the force (within 5 % of the plain
    # filter's error, and of the unfiltered split's)
    df = runs[key]
    truth = forces_of(df, "fx")
    margin, _ = _torque_free_fx(df, vehicles[key[0]])
    plain, _ = _torque_free_fx(df, vehicles[key[0]], torque_free_noise_margin=0.0)
    raw, _ = _torque_free_fx(df, vehicles[key[0]], torque_free_noise_time=0.0)
    e_m = _rmse(margin, truth)
    assert np.all(e_m <= 1.05 * _rmse(plain, truth) + 1.0), (e_m, _rmse(plain, truth))
    assert np.all(e_m <= 1.05 * _rmse(raw, truth) + 1.0), (e_m, _rmse(raw, truth))


def test_adaptive_mean_by_hand():
    # one step by hand: s = 2, tau = 0.1 s, dt = 0.01 s, margin 3; state X = 10, P = 1,
    # mean nu^2 = 9; reading 14: nu = 4, mean nu^2 = 9 + (1 - e^-0.1) (16 - 9) = 9.666;
    # base 4 + 1 = 5, threshold 5 (1 + 3 sqrt(0.1)) = 9.743 > 9.666: no random walk, so
    # gain = 1 / (1 + 4) and X = 10 + 0.8 = 10.8, P = 0.8
    st = np.array([10.0, 1.0, 9.0])
    x = ws.adaptive_mean(st, 0, 14.0, 2.0, 0.01, 0.1, 3.0)
    assert x == pytest.approx(10.8)
    assert st[1] == pytest.approx(0.8)
    # margin 0: q dt = 9.666 - 5 = 4.666, P- = 5.666, gain 5.666 / 9.666
    st = np.array([10.0, 1.0, 9.0])
    m2 = 9.0 + (1.0 - np.exp(-0.1)) * 7.0
    g = (m2 - 4.0) / m2
    assert ws.adaptive_mean(st, 0, 14.0, 2.0, 0.01, 0.1, 0.0) == pytest.approx(10.0 + 4.0 * g)


@pytest.mark.parametrize("v", [-1.0, np.nan, np.inf])
def test_bad_margin_refused(vehicles, v):
    with pytest.raises(ValueError, match="torque_free_noise_margin"):
        ws.WheelSpinObserver(vehicles["table4"], torque_free_noise_margin=v).reset()
