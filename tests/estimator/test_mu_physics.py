"""Physics friction observation (issue 5): planar axle forces, Dugoff inversion, learned
stiffness, the front-axle saturation fusion, the friction-circle bound and honest scores."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tireforce.assembly import front_stages, run_recording
from tireforce.forces.features import B_ACCEL_G
from tireforce.friction import (
    FrictionSettings,
    SaturationSettings,
    axle_lateral_forces,
    axle_loads,
    dugoff_friction,
    friction_kernel,
    linear_axle_stiffness,
    mu_scores,
    saturation_kernel,
    saturation_ratio,
    utilisation,
)
from tireforce.friction.gate import SIGMA_EDGES
from tireforce.friction.physics import N_SATURATION_STATE
from tireforce.params.vehicle import GRAVITY
from tireforce.physics import dugoff_forces
from tireforce.pipeline import EstimatorConfig, OnlineEstimator

NUMERIC = ["mu", "mu_sigma", "fx_fl", "fy_fr", "fz_rl", "ltr", "flags", "mu_confidence"]


def test_axle_forces_satisfy_the_planar_equations(vehicle):
    ay, rdot = np.array([3.0, -5.0, 0.5]), np.array([0.4, -1.0, 2.0])
    ff, fr = axle_lateral_forces(ay, rdot, vehicle)
    np.testing.assert_allclose(ff + fr, vehicle.mass * ay)  # S18
    np.testing.assert_allclose(vehicle.a * ff - vehicle.b * fr, vehicle.yaw_inertia * rdot)  # S19
    zf, zr = axle_loads(np.array([0.0, 2.0]), vehicle)
    np.testing.assert_allclose(zf + zr, vehicle.mass * GRAVITY)
    assert zf[1] < zf[0] and zr[1] > zr[0]  # accelerating loads the rear


@pytest.mark.parametrize("mu", [0.25, 0.6, 0.85])
def test_dugoff_inversion_recovers_mu_in_the_saturated_branch(mu):
    c, fz = 60000.0, 4000.0
    alpha = np.linspace(0.03, 0.2, 30)
    _, fy = dugoff_forces(0.0, alpha, fz, mu, 1e5, c)
    rho = saturation_ratio(fy, alpha, c)
    sat = rho < 0.999
    assert sat.sum() > 5
    np.testing.assert_allclose(dugoff_friction(rho[sat], alpha[sat], c, fz), mu, rtol=1e-6)
    # in the linear branch the inversion gives a lower bound only
    assert np.all(dugoff_friction(rho[~sat], alpha[~sat], c, fz) <= mu + 1e-9)


def test_saturation_ratio_is_one_without_slip_and_stiffness_is_learned():
    rng = np.random.default_rng(0)
    alpha = rng.uniform(-0.05, 0.05, 2000)
    force = 55000.0 * np.tan(alpha) * (1 + rng.normal(0, 0.02, alpha.size))
    acc = rng.uniform(0, 0.3, alpha.size)
    assert linear_axle_stiffness(force, alpha, acc) == pytest.approx(55000.0, rel=0.01)
    with pytest.raises(ValueError, match="linear-region"):
        linear_axle_stiffness(force[:10], alpha[:10], acc[:10])
    assert np.all(saturation_ratio(np.array([100.0, -5.0]), np.array([0.0, 1e-4]), 5e4) == 1.0)
    assert utilisation(3.0, 4.0) == pytest.approx(5.0 / GRAVITY)


def _saturation_run(vehicle, fyf_share, n=200, settings=None, cf=60000.0, accel_g=0.4):
    """Drive the kernel with a constant front slip angle and a front force share."""
    s = settings or SaturationSettings()
    prm = s.to_array(vehicle, cf)
    st = np.zeros(N_SATURATION_STATE)
    alpha = 0.08
    fzf = vehicle.mass * GRAVITY * vehicle.b / vehicle.wheelbase
    fyf = fyf_share * fzf
    ay = fyf * vehicle.wheelbase / (vehicle.mass * vehicle.b)  # rdot = 0
    res = []
    for k in range(n):
        out = np.array([0.7, 0.1, 1.0])  # the network's (filtered) estimate
        saturation_kernel(ay, 0.0, 0.0, alpha, alpha, 20.0, accel_g, 0.01 * k, st, prm, out)
        res.append(out.copy())
    return np.array(res), fzf, fyf


def test_saturated_front_axle_replaces_the_network_estimate(vehicle):
    # |F_yf|/F_zf = 0.3 at alpha 0.08: rho = 0.3 F_zf / (C tan 0.08) << 0.7 -> saturated
    r, _, _ = _saturation_run(vehicle, 0.3, accel_g=0.3)
    persist = SaturationSettings().persist
    assert np.all(r[: persist - 1, 0] == 0.7)  # not yet persistent
    assert r[-1, 0] == pytest.approx(0.3, abs=1e-6)
    assert r[-1, 1] == pytest.approx(SaturationSettings().sigma, abs=1e-9)
    # raised to the friction circle |a|/g - margin when the excitation exceeds it
    r, _, _ = _saturation_run(vehicle, 0.3, accel_g=0.45)
    assert r[-1, 0] == pytest.approx(0.45 - SaturationSettings().bound_margin, abs=1e-9)


def test_linear_front_axle_or_disabled_leaves_the_network_estimate(vehicle):
    cf = 60000.0
    fzf = vehicle.mass * GRAVITY * vehicle.b / vehicle.wheelbase
    linear_share = cf * math.tan(0.08) / fzf  # F = C tan(alpha): rho = 1
    r, _, _ = _saturation_run(vehicle, linear_share, cf=cf)
    assert np.all(r[:, 0] == 0.7)
    r, _, _ = _saturation_run(vehicle, 0.3, settings=SaturationSettings(enabled=False))
    assert np.all(r[:, 0] == 0.7)


def test_saturation_value_expires_after_the_hold(vehicle):
    s = SaturationSettings(hold=0.5)
    prm = s.to_array(vehicle, 60000.0)
    st = np.zeros(N_SATURATION_STATE)
    fzf = vehicle.mass * GRAVITY * vehicle.b / vehicle.wheelbase
    ay = 0.3 * fzf * vehicle.wheelbase / (vehicle.mass * vehicle.b)
    mus = []
    for k in range(200):
        sat = k < 50
        out = np.array([0.7, 0.1, 1.0])
        saturation_kernel(
            ay if sat else 0.0,
            0.0,
            0.0,
            0.08,
            0.08,
            20.0,
            0.3 if sat else 0.0,
            0.01 * k,
            st,
            prm,
            out,
        )
        mus.append(out[0])
    assert mus[60] == pytest.approx(0.3, abs=1e-6)  # held
    assert mus[-1] == 0.7  # expired: back to the network


def test_friction_circle_bound_of_the_gate():
    values = np.full(len(SIGMA_EDGES) - 1, 0.05)
    for bound, expect in ((True, 0.5 - FrictionSettings().bound_margin), (False, 0.2)):
        prm = FrictionSettings(utilisation_bound=bound).to_array()
        st, out = np.zeros(6), np.zeros(3)
        for k in range(100):
            friction_kernel(0.2, 0.5, 20.0, 0.01 * k, False, st, prm, SIGMA_EDGES, values, out)
        assert out[0] == pytest.approx(expect, abs=1e-9)


def test_mu_scores_all_observable_and_jump():
    t = np.arange(1000) * 0.01
    mu_true = np.where(t < 5, 0.85, 0.35)
    mu_est = np.where(t < 5.5, 0.85, 0.35)
    mu_est[200:300] = 0.5  # an error only where unobservable
    obs = np.ones(1000, bool)
    obs[200:300] = False
    s = mu_scores(t, mu_true, mu_est, obs)
    assert s["mae_observable"] == pytest.approx(0.5 * 50 / 800)
    assert s["mae_all"] > s["mae_observable"]
    assert s["observable_share"] == pytest.approx(0.8 / 0.9)
    assert s["jump_detection_time"] == pytest.approx(0.5, abs=0.011)
    assert s["jump_settling_time"] == pytest.approx(0.5, abs=0.011)
    with pytest.raises(ValueError):
        mu_scores(t, mu_true, np.full(1000, np.nan), obs)


@pytest.fixture(scope="module")
def eager(trained):
    """The toy model with a saturation observation that fires on ordinary samples."""
    est0, _ = trained
    sat = SaturationSettings(rho_max=2.0, alpha_min=0.0, accel_min=0.02, persist=3, hold=0.3)
    # the saturation observation belongs to the SOFNN gate (the default is the fusion)
    return est0.with_settings(saturation=sat, friction_source="gate")


def test_saturation_fusion_batch_equals_stream_and_is_causal(eager, toy):
    est = eager
    df = toy(700, seed=31, mu=np.r_[np.full(350, 0.85), np.full(350, 0.25)], steer_amp=0.06)
    batch = est.predict(df)
    est.reset()
    rows = [est.step(r).to_row() for r in df.to_dict("records")]
    est.reset()
    stream = {c: np.array([float(r[c]) for r in rows]) for c in ("mu", "mu_sigma")}
    for c in ("mu", "mu_sigma"):
        np.testing.assert_allclose(stream[c], batch[c].to_numpy(float), atol=1e-9, rtol=0)
    half = est.predict(df.iloc[:350])
    np.testing.assert_allclose(
        half[NUMERIC].to_numpy(float), batch[NUMERIC].iloc[:350].to_numpy(float), atol=1e-9
    )
    assert np.isfinite(batch[NUMERIC].to_numpy(float)).all()
    # the observation is active: mu differs from the model without it
    plain = est.with_settings(saturation=SaturationSettings(enabled=False))
    assert not np.allclose(plain.predict(df)["mu"], batch["mu"])


def test_reported_mu_respects_the_friction_circle(trained, toy):
    est = trained[0].with_settings(friction_source="gate")
    df = toy(800, seed=33, mu=0.25, steer_amp=0.06)
    p = est.predict(df)
    BASE = run_recording(front_stages(est.vehicle, est.config, est.model_.tire_model), df)["base"]
    obs = p["mu_observable"].to_numpy()
    bound = BASE[:, B_ACCEL_G] - est.config.friction.bound_margin
    assert obs.any()
    assert np.all(p["mu"].to_numpy()[obs] >= np.minimum(bound[obs], 1.3) - 1e-9)


def test_config_and_model_keep_the_saturation_settings(trained, tmp_path):
    est = trained[0].with_settings(friction_source="gate")
    sat = SaturationSettings(rho_max=0.6, hold=4.0)
    cfg = EstimatorConfig(saturation=sat)
    back = EstimatorConfig.from_dict(cfg.to_dict())
    assert back.saturation == sat
    assert EstimatorConfig.from_dict({"saturation": {"gain": 0.9}}).saturation.gain == 0.9
    assert est.metadata_["front_axle_stiffness"] > 0
    est.save(tmp_path / "m")
    loaded = OnlineEstimator.load(tmp_path / "m")
    assert loaded.metadata_["front_axle_stiffness"] == est.metadata_["front_axle_stiffness"]
    fr = [st for st in est.stages_ if st.name == "friction"][0]
    fr_loaded = [st for st in loaded.stages_ if st.name == "friction"][0]
    np.testing.assert_array_equal(fr_loaded.saturation, fr.saturation)
