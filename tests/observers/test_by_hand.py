"""The observers' parts against hand-computed values (arithmetic in the tests)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.observers import ForceObserver, WheelSpinObserver
from tireforce.observers import rate_filter as rf
from tireforce.observers.axle_lateral import (
    axle_split,
    implied_load_exponent,
    planar_axle_forces,
)

from ._helpers import WHEELS


@pytest.mark.parametrize("dt", [0.005, 0.01, 0.02])
def test_rate_filter_tracks_a_ramp_at_any_rate(dt):
    """x = 2 + 3 t: the rate converges to 3 and the estimate to the ramp."""
    q = rf.intensity_for(0.05, 1e-6)
    st = rf.new_state(1)[0]
    for k in range(int(2.0 / dt)):
        t = k * dt
        assert rf.rate_kf_step(st, 2.0 + 3.0 * t, t, q, 1e-6)
    assert st[rf.XDOT] == pytest.approx(3.0, abs=1e-6)
    assert st[rf.X] == pytest.approx(2.0 + 3.0 * t, abs=1e-6)


def test_rate_filter_natural_frequency_is_one_over_tau():
    """Steady-state step response: the rate peaks near 0.46 step / tau whatever the rate.

    The steady-state filter is a second-order low-pass with natural frequency 1/tau and
    damping sqrt(2)/2; for a unit step of x its rate output is the impulse response
    (1/tau)/sqrt(1 - zeta^2) e^(-zeta t/tau) sin(sqrt(1 - zeta^2) t/tau), whose peak at
    t = tau atan(sqrt(1 - zeta^2)/zeta)/sqrt(1 - zeta^2) = tau pi/4 / 0.7071 = 1.111 tau is
    sqrt(2) e^(-0.7854) sin(0.7854) / tau = 0.4559 / tau.
    """
    tau = 0.1
    peaks = []
    for dt in (0.005, 0.01, 0.02):
        q = rf.intensity_for(tau, 1e-6)
        st = rf.new_state(1)[0]
        for k in range(int(5.0 / dt)):  # converge P on a constant
            rf.rate_kf_step(st, 0.0, k * dt, q, 1e-6)
        t0 = int(5.0 / dt) * dt
        peak = 0.0
        for k in range(int(1.0 / dt)):
            rf.rate_kf_step(st, 1.0, t0 + k * dt, q, 1e-6)
            peak = max(peak, st[rf.XDOT])
        peaks.append(peak)
    # discrete sampling: the 20 ms case sits a little above the continuous 4.56
    np.testing.assert_allclose(peaks, 0.4559 / tau, rtol=0.15)


def test_rate_filter_holds_on_missing_samples():
    q = rf.intensity_for(0.05, 1e-6)
    st = rf.new_state(1)[0]
    for k in range(50):
        rf.rate_kf_step(st, 0.1 * k, 0.01 * k, q, 1e-6)
    before = st.copy()
    assert not rf.rate_kf_step(st, np.nan, 0.5, q, 1e-6)
    assert not rf.rate_kf_step(st, 1.0, np.nan, q, 1e-6)
    np.testing.assert_array_equal(st, before)


def test_implied_load_exponent_of_table4(vehicles):
    # ln(34400 / 30200) / ln(1.895 / 1.015) = 0.13022 / 0.62431 = 0.2086
    assert implied_load_exponent(vehicles["table4"]) == pytest.approx(0.2086, abs=1e-3)


def test_axle_split_by_hand():
    share = np.empty(4)
    fz = np.array([3000.0, 6000.0, 1000.0, 3000.0])
    nan4 = np.full(4, np.nan)
    ones = np.ones(4)
    axle_split(fz, nan4, 0.01, 1.0, ones, share)  # S38: by load
    np.testing.assert_allclose(share, [1 / 3, 2 / 3, 0.25, 0.75])
    axle_split(fz, nan4, 0.01, 0.0, ones, share)  # exponent 0: equal
    np.testing.assert_allclose(share, 0.5)
    axle_split(fz, nan4, 0.01, 0.5, ones, share)  # sqrt(3000) : sqrt(6000) = 1 : 1.4142
    np.testing.assert_allclose(share[:2], [1 / 2.41421, 1.41421 / 2.41421], rtol=1e-5)
    # with slip angles: w = Fz (alpha + alpha0): front 3000 x 0.05 vs 6000 x 0.03 -> 150 : 180
    alpha = np.array([0.04, 0.02, np.nan, 0.01])
    axle_split(fz, alpha, 0.01, 1.0, ones, share)
    np.testing.assert_allclose(share[:2], [150 / 330, 180 / 330])
    np.testing.assert_allclose(share[2:], [0.25, 0.75])  # rear: an alpha missing -> load
    # the friction ellipse: capacity 0.6 on the rear left -> 0.6 x 1000 : 3000
    axle_split(fz, nan4, 0.01, 1.0, np.array([1.0, 1.0, 0.6, 1.0]), share)
    np.testing.assert_allclose(share[2:], [600 / 3600, 3000 / 3600])


def test_planar_axle_forces_by_hand(vehicles):
    """No steer, no Fx: F_yf = (b m a_y + I_z r') / l, F_yr = (a m a_y - I_z r') / l."""
    veh = vehicles["table4"]
    fy = np.empty(4)
    share = np.array([0.4, 0.6, 0.5, 0.5])
    ay, rdot = 3.0, 0.8
    planar_axle_forces(
        share, np.zeros(4), np.zeros(4), ay, rdot, veh.mass, veh.yaw_inertia,
        np.array(veh.wheel_x), np.array(veh.wheel_y), fy,
    )  # fmt: skip
    front = (1.895 * 1412 * 3.0 + 1536.7 * 0.8) / 2.91  # 3180.8 N
    rear = (1.015 * 1412 * 3.0 - 1536.7 * 0.8) / 2.91  # 1055.0 N
    np.testing.assert_allclose(fy, [0.4 * front, 0.6 * front, 0.5 * rear, 0.5 * rear])


def test_wheel_spin_steady_torque_by_hand(vehicles):
    """Constant spin speed, 200 N m, Fz 4000 N: Fx = 200 / 0.353 - 0.012 x 4000 = 518.6 N."""
    veh = vehicles["table4"]
    n = 300
    t = np.arange(n) * 0.01
    ws = WheelSpinObserver(veh)
    out = ws.run(t, np.full((n, 4), 60.0), np.full((n, 4), 4000.0), torque=np.full((n, 4), 200.0))
    np.testing.assert_allclose(out["fx"][-1], 200 / 0.353 - 0.012 * 4000, rtol=1e-6)


def test_wheel_spin_sees_the_inertia_of_a_decelerating_wheel(vehicles):
    """ω falls at 10 rad/s^2 with zero torque: Fx = -I_w dω/dt / R - c_rr Fz = 1.2 x 10 /
    0.353 - 48 = 33.99 - 48 = -14.0 N."""
    veh = vehicles["table4"]
    n = 300
    t = np.arange(n) * 0.01
    omega = np.repeat((60.0 - 10.0 * t)[:, None], 4, axis=1)
    out = WheelSpinObserver(veh).run(t, omega, np.full((n, 4), 4000.0), torque=np.zeros((n, 4)))
    np.testing.assert_allclose(out["spin_acceleration"][-1], -10.0, rtol=1e-4)
    np.testing.assert_allclose(out["fx"][-1], 1.2 * 10 / 0.353 - 0.012 * 4000, rtol=1e-3)


def test_rolling_radius_converges_while_free_rolling(runs, vehicles):
    """The car rolls on 0.353 m; told 0.360 m, the observer finds 0.353 m within 0.2 %."""
    df = runs[("table4", "straight", 100.0)]
    told = vehicles["table4"].replace(wheel_radius=0.360)
    out = ForceObserver(told).run(df)
    for w in WHEELS:
        assert out[f"rolling_radius_{w}"].iloc[-1] == pytest.approx(0.353, rel=2e-3)

    # and the Fx estimate is then better than with the nominal radius kept (the rolling
    # resistance held at the file's value in both: its identification absorbs a radius error)
    def fx_with(**kw):
        fo = ForceObserver(told)
        fo._build()
        fo.longitudinal_ = WheelSpinObserver(told, crr_prior=math.inf, **kw)
        fo.longitudinal_.reset()
        return fo.run_arrays({c: df[c].to_numpy() for c in ESTIMATOR_INPUTS if c in df.columns})

    truth = df[[f"fx_{w}" for w in WHEELS]].to_numpy()
    err_est = np.sqrt(np.mean((fx_with()["fx"] - truth)[-500:] ** 2))
    err_kept = np.sqrt(np.mean((fx_with(radius_prior=1e9)["fx"] - truth)[-500:] ** 2))
    assert err_est < err_kept


def _steady(veh, ax_m, ay_m, seconds=8.0):
    from tireforce.observers import VerticalLoadObserver

    n = int(seconds / 0.01)
    obs = VerticalLoadObserver(veh)
    return obs.run(np.arange(n) * 0.01, np.full(n, ax_m), np.full(n, ay_m))


def test_steady_braking_is_eq16_plus_the_pitched_cg_shift(vehicles):
    """Steady a_x: moment balance about the ground gives the axle loads of Eq. (16)
    (tireforce.physics.vertical_loads) plus the forward shift of the pitched sprung CG,
    m_s h_s g sin(theta) / l on the front axle (taken off the rear)."""
    from tireforce.physics import vertical_loads

    veh = vehicles["other"]
    out = _steady(veh, -4.0, 0.0)
    ax, theta, fz = out["ax"][-1], out["pitch"][-1], out["fz"][-1]
    eq16 = vertical_loads(ax, 0.0, veh)
    ms = veh.mass - 4 * veh.unsprung_mass
    hs = (veh.mass * veh.cg_height - 4 * veh.unsprung_mass * veh.wheel_radius) / ms
    shift = ms * hs * 9.80665 * np.sin(theta) / veh.wheelbase
    assert theta > 0.005  # nose down
    assert fz[:2].sum() == pytest.approx(eq16[:2].sum() + shift, rel=1e-4)
    assert fz.sum() == pytest.approx(veh.mass * 9.80665, rel=1e-6)
    # and the planar a_x is the reading with the pitch gravity removed: (a_m + g sin) / cos
    assert ax == pytest.approx((-4.0 + 9.80665 * np.sin(theta)) / np.cos(theta), rel=1e-9)


def test_steady_cornering_moment_balance_and_roll_stiffness_split(vehicles):
    """Steady a_y: the lateral transfer moments sum to m h a_y + m_s g h_phi sin(phi), and the
    elastic part splits front/rear as the roll stiffnesses K = K_arb + k T^2 / 2."""
    veh = vehicles["other"]
    out = _steady(veh, 0.0, 4.0)
    ay, phi, fz = out["ay"][-1], out["roll"][-1], out["fz"][-1]
    ms = veh.mass - 4 * veh.unsprung_mass
    hs = (veh.mass * veh.cg_height - 4 * veh.unsprung_mass * veh.wheel_radius) / ms
    l = veh.wheelbase
    h_axis = veh.roll_centre_height_front + (
        veh.roll_centre_height_rear - veh.roll_centre_height_front
    ) * (veh.a / l)
    h_phi = hs - h_axis
    moment = 0.5 * (fz[1] - fz[0]) * veh.track_front + 0.5 * (fz[3] - fz[2]) * veh.track_rear
    expected = veh.mass * veh.cg_height * ay + ms * 9.80665 * h_phi * np.sin(phi)
    assert phi > 0.01  # left side up in a left turn
    assert moment == pytest.approx(expected, rel=1e-4)
    k_f = veh.anti_roll_front + veh.spring_rate_front * veh.track_front**2 / 2
    k_r = veh.anti_roll_rear + veh.spring_rate_rear * veh.track_rear**2 / 2
    geo_f = (
        ms * veh.b / l * veh.roll_centre_height_front + 2 * veh.unsprung_mass * veh.wheel_radius
    ) * ay
    elastic_f = 0.5 * (fz[1] - fz[0]) * veh.track_front - geo_f
    assert elastic_f == pytest.approx(k_f * phi, rel=1e-3)
    assert k_f / (k_f + k_r) != pytest.approx(veh.b / l, abs=0.05)  # a split Eq. 16 lacks


def _relaxation_free_wheel(veh, torque_step=300.0, u=20.0, fz=4000.0):
    """A wheel of the vehicle file's inertia, radius and slip stiffness at a constant 20 m/s on
    a tire without relaxation length, Fx = C_x (omega R - u) / u, integrated by hand at 1 kHz
    (I_w omega' = T - c_rr Fz R - R Fx); the hub torque steps from 0 to 300 N m at 1 s.
    Returns the 100 Hz samples t, omega, torque and the true Fx."""
    iw, r, cx, crr = veh.wheel_inertia, veh.wheel_radius, veh.longitudinal_stiffness, 0.012
    h, n = 0.001, 3000
    omega = u / r * (1.0 - crr * fz / cx)  # free rolling: R Fx = -c_rr Fz R
    rows = []
    for k in range(n):
        t = k * h
        torque = torque_step if t >= 1.0 else 0.0
        fx = cx * (omega * r - u) / u
        if k % 10 == 0:
            rows.append((t, omega, torque, fx))
        omega += h * (torque - crr * fz * r - r * fx) / iw
    t, w, tq, fx = map(np.array, zip(*rows, strict=True))
    return t, w, tq, fx


def test_spin_observer_without_relaxation_follows_a_relaxation_free_tire(vehicles):
    """On a tire without relaxation length the torque step reaches the road through the wheel
    mode alone (tau = I_w u / (R^2 C_x), 2.4 ms for Table 4): with ``relaxation_length=0`` the
    observer follows the true Fx within 3 % of the step force (300 / 0.353 = 850 N) RMS over
    the samples of the 0.3 s after the step (measured 9.4 N); assuming 0.15 m of relaxation it
    lags (7.5 ms at 20 m/s), then overshoots, and misses by more (22.6 N)."""
    veh = vehicles["table4"]
    t, w, tq, fx = _relaxation_free_wheel(veh)
    n = len(t)
    errs = {}
    for sigma in (0.0, 0.15):
        out = WheelSpinObserver(veh, relaxation_length=sigma).run(
            t, np.repeat(w[:, None], 4, 1), np.full((n, 4), 4000.0),
            torque=np.repeat(tq[:, None], 4, 1),
        )  # fmt: skip
        win = (t > 1.0) & (t < 1.3)  # the samples after the step (at 1 s Fx has not moved)
        errs[sigma] = float(np.sqrt(np.mean((out["fx"][win, 0] - fx[win]) ** 2)))
    assert errs[0.0] < 0.03 * 300 / 0.353, errs
    assert errs[0.0] < errs[0.15], errs


def test_observer_settings_reach_the_observers(vehicles):
    """``EstimatorConfig.observer_settings`` are the observers' parameters; unknown keys fail."""
    from tireforce.config import EstimatorConfig
    from tireforce.observers import axle_lateral as al
    from tireforce.observers import wheel_spin as ws
    from tireforce.observers.stage import ObserverStage

    cfg = EstimatorConfig(observer_settings={"load_exponent": 1.0, "relaxation_length": 0.0})
    stage = ObserverStage(vehicles["table4"], True, cfg.observer_settings)
    assert stage.pl[al.P_LOADEXP] == 1.0
    assert stage.pw[ws.P_SIGMA] == 0.0
    default = ObserverStage(vehicles["table4"])
    assert default.pl[al.P_LOADEXP] == pytest.approx(0.2086, abs=1e-3)
    assert default.pw[ws.P_SIGMA] == 0.15
    with pytest.raises(ValueError, match="unknown observer setting"):
        EstimatorConfig(observer_settings={"springs": 1.0})
