"""Synthetic signals for the estimator tests (no simulator needed).

``toy_run`` makes a smooth, physically consistent drive: a speed profile, a sinusoidal
steer, yaw rate from the linear single-track steady state, a_y = u r, wheel speeds from
the wheel-centre kinematics plus a small drive slip, Fz from the quasi-static load
transfer, Fy from the cornering stiffness and Fx from the hub torques. It is *not* a
vehicle simulation; it exercises the estimator's mechanics (causality, batch == stream,
flags, save/load) quickly and deterministically.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tireforce.contract import WHEELS
from tireforce.params import load_vehicle
from tireforce.physics import (
    slip_angle,
    steer_per_wheel,
    vertical_loads,
    wheel_centre_velocity,
)


def toy_run(
    n=1500,
    dt=0.01,
    seed=0,
    mu=0.85,
    speed=20.0,
    steer_amp=0.04,
    freq=0.4,
    noise=0.05,
    torque=True,
):
    """A synthetic contract dataset with truth (see the module docstring)."""
    veh = load_vehicle()
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    u = speed + 2.0 * np.sin(2 * np.pi * 0.05 * t + seed)
    delta = steer_amp * np.sin(2 * np.pi * freq * t + 0.3 * seed)
    l = veh.wheelbase
    k_us = 0.002  # understeer gradient [rad s^2/m]
    r = u * delta / (l + k_us * u**2)
    ay = u * r
    ax = np.gradient(u, dt)
    mu_arr = np.broadcast_to(np.asarray(mu, float), t.shape).astype(float)
    v = veh.b * r - u * veh.mass * veh.a * ay / (2 * veh.cornering_stiffness_rear * l)
    steer = steer_per_wheel(delta, delta)
    vx, vy = wheel_centre_velocity(u, v, r, steer, veh.wheel_x, veh.wheel_y)
    alpha = slip_angle(vx, vy)
    fz = vertical_loads(ax, ay, veh)
    fy = np.array(veh.cornering_stiffness) * alpha
    fy = np.clip(fy, -mu_arr[:, None] * fz, mu_arr[:, None] * fz)
    fx = np.repeat((veh.mass * ax / 4)[:, None], 4, axis=1) + 50.0
    slip = fx / veh.longitudinal_stiffness
    omega = vx * (1 + slip) / veh.wheel_radius
    cols = {
        "t": t,
        "ax": ax + rng.normal(0, noise, n),
        "ay": ay + rng.normal(0, noise, n),
        "yaw_rate": r + rng.normal(0, noise / 20, n),
        "delta_fl": delta,
        "delta_fr": delta,
    }
    for k, w in enumerate(WHEELS):
        cols[f"omega_{w}"] = omega[:, k] + rng.normal(0, 0.02, n)
    cols["u"] = u + rng.normal(0, 0.05, n)
    if torque:
        for k, w in enumerate(WHEELS):
            cols[f"torque_{w}"] = fx[:, k] * veh.wheel_radius
    for d, arr in (("fx", fx), ("fy", fy), ("fz", fz)):
        for k, w in enumerate(WHEELS):
            cols[f"{d}_{w}"] = arr[:, k]
    cols["mu"] = mu_arr
    cols["true_v"] = v
    cols["true_ay"] = ay
    cols["true_ax"] = ax
    return pd.DataFrame(cols)


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="session")
def toy():
    return toy_run


#: small, fast SOFNN settings for the pipeline tests
FAST_SOFNN = {"n_rules_init": 3, "max_rules": 5, "lm_every": 40, "batch_epochs": 2, "window": 100}


@pytest.fixture(scope="session")
def fast_sofnn():
    return dict(FAST_SOFNN)


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """A small estimator trained on three toy runs (dry, gravel, ice)."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    runs = [
        toy_run(1200, seed=1, mu=0.85, steer_amp=0.05),
        toy_run(1200, seed=2, mu=0.6, steer_amp=0.04),
        toy_run(1200, seed=3, mu=0.25, steer_amp=0.02),
    ]
    # the physics-first default, with the bounded residuals on (off by default) so that
    # their machinery is exercised
    cfg = EstimatorConfig(
        learner_params=FAST_SOFNN, train_stride=2, min_road_samples=100, residual=True
    )
    est = OnlineEstimator(config=cfg).fit(runs)
    return est, runs


@pytest.fixture(scope="session")
def trained_networks():
    """The same toy training with the force networks (``mode="networks"``, the paper's
    structure on the extended features) instead of the physics-first default."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    runs = [
        toy_run(1200, seed=1, mu=0.85, steer_amp=0.05),
        toy_run(1200, seed=2, mu=0.6, steer_amp=0.04),
        toy_run(1200, seed=3, mu=0.25, steer_amp=0.02),
    ]
    cfg = EstimatorConfig(
        learner_params=FAST_SOFNN, train_stride=2, min_road_samples=100, mode="networks"
    )
    est = OnlineEstimator(config=cfg).fit(runs)
    return est, runs
