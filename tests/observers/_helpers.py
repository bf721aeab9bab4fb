"""Helpers of the observer tests: the second car, per-run NRMS."""

from __future__ import annotations

import numpy as np

from tireforce.observers.axle_tire import AxleTireModel

WHEELS = ("fl", "fr", "rl", "rr")
DIRS = ("fx", "fy", "fz")

#: A second car, not the Table 4 one: heavier, rear-biased, softer rear bar, higher CG.
OTHER_CAR = dict(
    mass=1700.0,
    yaw_inertia=2100.0,
    a=1.35,
    b=1.45,
    cg_height=0.60,
    wheel_inertia=1.8,
    anti_roll_rear=4000.0,
    roll_centre_height_front=0.08,
    cornering_stiffness_rear=36000.0,
)


#: A hand-made axle tire family, not identified: for the tests of arithmetic, plumbing, flags.
HAND_TIRE = AxleTireModel(
    k1=15.0,
    k2=1e-3,
    peak_factor=1.0,
    roll_gradient=0.007,
    pitch_gradient=0.004,
    sigma_force_abs=80.0,
    sigma_force_rel=0.03,
)


def nrms(est, df, d):
    """Per-wheel NRMS [%]: RMSE of the run / max |truth| of the run (S40)."""
    out = []
    for i, w in enumerate(WHEELS):
        truth = df[f"{d}_{w}"].to_numpy()
        out.append(100 * np.sqrt(np.mean((est[:, i] - truth) ** 2)) / np.abs(truth).max())
    return np.array(out)


def forces_of(frame, d):
    return frame[[f"{d}_{w}" for w in WHEELS]].to_numpy()
