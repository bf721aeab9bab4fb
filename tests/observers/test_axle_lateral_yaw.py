"""The yaw acceleration of the lateral observer: the two-model (IMM) filter against truth.

Expectations come from outside the filter: the derivative of the simulator's
``true_yaw_rate`` and its ``fy_*`` forces summed per axle, or a hand-made signal whose
derivative is known in closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.observers import ForceObserver
from tireforce.observers import axle_lateral as al
from tireforce.observers import rate_filter as rf

from ._helpers import WHEELS

RUNS_100HZ = [
    ("table4", "iso3888-2"),
    ("table4", "brake-in-turn"),
    ("other", "brake-in-turn"),
    ("other", "iso7401-sine"),
    ("table4", "iso7401-sine"),
]


def _nrms(truth, est):
    return 100.0 * np.sqrt(np.mean((truth - est) ** 2)) / np.max(np.abs(truth))


def _errors(df, obs):
    """NRMS [%] of r' against the derivative of the true yaw rate, and of the axle totals."""
    t = df["t"].to_numpy()
    rdot_true = np.gradient(df["true_yaw_rate"].to_numpy(), t)
    truth = df[[f"fy_{w}" for w in WHEELS]].to_numpy()
    est = obs[[f"fy_{w}" for w in WHEELS]].to_numpy()
    return (
        _nrms(rdot_true, obs["yaw_acceleration"].to_numpy()),
        _nrms(truth[:, 0] + truth[:, 1], est[:, 0] + est[:, 1]),
        _nrms(truth[:, 2] + truth[:, 3], est[:, 2] + est[:, 3]),
    )


@pytest.mark.parametrize("key", RUNS_100HZ)
def test_two_model_filter_beats_the_single_one_on_truth(runs, vehicles, key):
    """On gentle and sharp runs of two cars the IMM's r' and both axle totals are closer to
    the simulator's truth than the single 15 ms filter's (measured: r' 1.9-11 % against
    2.6-18 %, axle totals 0.9-2.7 % against 1.1-3.4 %)."""
    veh_key, name = key
    df = runs[(veh_key, name, 100.0)]
    veh = vehicles[veh_key]
    imm = _errors(df, ForceObserver(veh).run(df))
    single = _errors(df, ForceObserver(veh, yaw_time_constant=al.YAW_TIME_CONSTANT).run(df))
    for what, e_imm, e_single in zip(("r'", "front", "rear"), imm, single, strict=True):
        assert e_imm < e_single, (what, e_imm, e_single)
    assert imm[1] < 2.5 and imm[2] < 3.0, imm


def _sine_run(dt, seed=0, duration=6.0, noise_density=al.YAW_NOISE_DENSITY):
    """A yaw rate 0.2 sin(2 pi 0.5 t) rad/s sampled every ``dt`` with white noise of the
    filter's density (per-sample std sqrt(s / dt)), and its exact derivative."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    w = 2.0 * math.pi * 0.5
    r = 0.2 * np.sin(w * t) + math.sqrt(noise_density / dt) * rng.standard_normal(t.size)
    return t, r, 0.2 * w * np.cos(w * t)


def _imm_rdot(t, r):
    p = al.pack_params(al.load_vehicle())
    st = np.zeros(al.N_STATE)
    out = np.empty(t.size)
    for k in range(t.size):
        used, out[k] = al.yaw_rate_step(st, p, r[k], t[k])
        assert used == math.isfinite(r[k])
    return out


def _single_rdot(t, r):
    q = rf.intensity_for(al.YAW_TIME_CONSTANT, al.YAW_NOISE_DENSITY)
    out, st = np.empty(t.size), rf.new_state(1)[0]
    for k in range(t.size):
        rf.rate_kf_step(st, r[k], t[k], q, al.YAW_NOISE_DENSITY)
        out[k] = st[rf.XDOT]
    return out


def _rms_after(t, est, truth, start=1.0):
    keep = t >= start
    return float(np.sqrt(np.mean((est[keep] - truth[keep]) ** 2)))


def test_rate_of_a_noisy_sine_alike_at_50_100_200_hz():
    """Densities, a sojourn time and a noise estimate in seconds: the r' error against the
    closed-form derivative (after a 1 s start) differs by less than a fifth between 50, 100
    and 200 Hz (measured 0.069-0.073 rad/s^2)."""
    err = {}
    for hz in (50, 100, 200):
        t, r, rdot = _sine_run(1.0 / hz)
        err[hz] = _rms_after(t, _imm_rdot(t, r), rdot)
    assert max(err.values()) < 1.2 * min(err.values()), err


@pytest.mark.parametrize("hz", [50, 100])
def test_noise_estimate_keeps_a_noisier_gyro_off_the_fast_model(hz):
    """At the prior noise density the two models lose little to the single 15 ms filter on a
    gentle sine (measured 0.069 against 0.066 rad/s^2 at 50 Hz); at 4 and 9 times that
    density (a production gyro) the estimated noise keeps them well below it (measured
    0.10 / 0.13 against 0.13 / 0.19 rad/s^2) -- with the density fixed at the prior they
    were above it (0.19 / 0.30)."""
    for scale, ratio in ((1.0, 1.1), (4.0, 0.9), (9.0, 0.8)):
        t, r, rdot = _sine_run(1.0 / hz, noise_density=scale * al.YAW_NOISE_DENSITY)
        e_imm = _rms_after(t, _imm_rdot(t, r), rdot)
        e_single = _rms_after(t, _single_rdot(t, r), rdot)
        assert e_imm < ratio * e_single, (scale, e_imm, e_single)


def test_noise_density_estimate_against_the_drawn_noise():
    """The online density, from a prior four times too low, averages to the white noise's
    (within 10 % over 10-30 s) at 100 Hz with 20 % time-stamp jitter, and it has left the
    prior within 5 s (time constant 2 s)."""
    rng = np.random.default_rng(1)
    true_density = 4.0 * al.YAW_NOISE_DENSITY
    dt = 0.01 * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, 3000))
    t = np.cumsum(dt)
    sigma = np.sqrt(true_density / dt)  # white noise of that density at each sample's dt
    r = 0.1 * np.sin(2.0 * math.pi * 0.3 * t) + sigma * rng.standard_normal(t.size)
    st = np.zeros(rf.N_IMM_STATE)
    est = np.empty(t.size)
    for k in range(t.size):
        rf.imm_rate_step(st, r[k], t[k], 0.01, 0.04, al.YAW_NOISE_DENSITY, 1.0, 2.0)
        est[k] = st[rf.IMM_NOISE]
    assert np.mean(est[t >= 10.0]) == pytest.approx(true_density, rel=0.1)
    assert est[np.searchsorted(t, 5.0)] > 2.5 * al.YAW_NOISE_DENSITY


def test_model_probability_follows_the_manoeuvre():
    """A constant yaw rate is the slow model's (fast probability under 0.3 after 1 s); a
    sudden yaw acceleration of 2 rad/s^2 hands it to the fast model within 0.1 s, and the
    estimate reaches 90 % of the step within 0.1 s."""
    dt = 0.01
    t = np.arange(0.0, 2.0, dt)
    r = np.where(t < 1.0, 0.1, 0.1 + 2.0 * (t - 1.0))
    p = al.pack_params(al.load_vehicle())
    st = np.zeros(al.N_STATE)
    mu, rdot = np.empty(t.size), np.empty(t.size)
    for k in range(t.size):
        _, rdot[k] = al.yaw_rate_step(st, p, r[k], t[k])
        mu[k] = st[al.S_RF + rf.IMM_MU]
    assert mu[np.searchsorted(t, 0.99)] < 0.3, mu[95:100]
    after = (t > 1.0) & (t <= 1.1 + 1e-9)
    assert mu[after].max() > 0.5, mu[after]
    assert rdot[np.searchsorted(t, 1.1 - 1e-9)] > 0.9 * 2.0, rdot[100:112]
    assert abs(rdot[-1] - 2.0) < 0.05


def test_missing_samples_hold_and_flag_never_nan():
    t, r, _ = _sine_run(0.01)
    r = r.copy()
    r[200:230] = np.nan
    obs = al.AxleLateralObserver()
    n = t.size
    zeros, fz = np.zeros(n), np.full((n, 4), 4000.0)
    res = obs.run(t, zeros, r, zeros, zeros, np.zeros((n, 4)), fz)
    assert np.all(np.isfinite(res["yaw_acceleration"])) and np.all(np.isfinite(res["fy"]))
    assert res["missing"][200:230].all() and not res["missing"][230:].any()
    np.testing.assert_array_equal(res["yaw_acceleration"][200:230], res["yaw_acceleration"][199])


def test_batch_equals_step_and_restart(runs, vehicles):
    """``run`` equals ``step`` to 1e-9 (with a gap), and a cleared start flag (the guard's
    reinitialise) restarts both models from the next sample as a fresh stream does, keeping
    the noise estimate."""
    df = runs[("table4", "iso3888-2", 100.0)].iloc[:400]
    veh = vehicles["table4"]
    n = len(df)
    t = df["t"].to_numpy()
    yaw = df["yaw_rate"].to_numpy().copy()
    yaw[150:160] = np.nan
    args = (df["ay"].to_numpy(), yaw, df["delta_fl"].to_numpy(), df["delta_fr"].to_numpy())
    fx, fz = np.zeros((n, 4)), np.full((n, 4), 4000.0)
    obs = al.AxleLateralObserver(veh)
    batch = obs.run(t, *args, fx, fz)
    obs.reset()
    stepped = np.vstack(
        [obs.step(t[k], *(a[k] for a in args), fx[k], fz[k])["fy"] for k in range(n)]
    )
    np.testing.assert_allclose(stepped, batch["fy"], rtol=0, atol=1e-9)
    noise = obs._st[al.S_RF + rf.IMM_NOISE]
    assert noise > 0.0
    obs._st[al.S_RF + rf.STARTED] = 0.0
    again = obs.step(t[0], *(a[0] for a in args), fx[0], fz[0])
    restarted = obs._st[al.S_RF : al.S_RF + rf.N_IMM_STATE].copy()
    obs.reset()
    fresh = obs.step(t[0], *(a[0] for a in args), fx[0], fz[0])
    started = obs._st[al.S_RF : al.S_RF + rf.N_IMM_STATE]
    assert again["yaw_acceleration"][0] == fresh["yaw_acceleration"][0] == 0.0
    models = slice(0, rf.IMM_NOISE)  # both models and their probability
    np.testing.assert_array_equal(restarted[models], started[models])
    assert restarted[rf.IMM_NOISE] == noise and started[rf.IMM_NOISE] == al.YAW_NOISE_DENSITY


def test_single_filter_is_unchanged_and_bad_settings_are_refused():
    """``yaw_filter="kf"`` is the plain 15 ms rate filter; a wrong name, or a time constant
    given to the two-model filter, is a one-line error."""
    t, r, _ = _sine_run(0.01)
    p = al.pack_params(al.load_vehicle(), yaw_filter="kf")
    st = np.zeros(al.N_STATE)
    ref = _single_rdot(t, r)
    for k in range(t.size):
        assert al.yaw_rate_step(st, p, r[k], t[k])[1] == ref[k]
    with pytest.raises(ValueError, match="yaw_filter"):
        al.pack_params(al.load_vehicle(), yaw_filter="ukf")
    with pytest.raises(ValueError, match="yaw_time_constant"):
        al.AxleLateralObserver(yaw_filter="imm", yaw_time_constant=0.02)
    assert al.AxleLateralObserver(yaw_time_constant=0.02).yaw_filter == "kf"
