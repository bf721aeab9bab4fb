"""Inputs of the friction fusion for development and measurement (never imported by the
estimator): (a) the simulator's truth plus realistic noise, (b) honest estimates from
today's stages (conditioning + kinematics for the slips, PhysObs for the forces).

Both return a frame with ``t`` and :data:`tireforce.friction.fusion.INPUT_COLUMNS`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from tireforce.baselines.physics import PhysObs
from tireforce.friction.fusion import AXLES, WHEELS

#: Noise of the truth inputs (one-sigma): per-wheel Fx [N], Fz [N], axle Fy [N],
#: slip ratio [-], axle slip angle [rad] -- the size of today's observers' errors.
TRUTH_NOISE = {"fx": 150.0, "fz": 150.0, "fy": 300.0, "kappa": 0.003, "alpha": 0.005}


def _axle_frame(fx, fy_axle, fz, kappa, alpha_axle, speed, flags, t):
    cols = {"t": t}
    for i, w in enumerate(WHEELS):
        cols[f"fx_{w}"] = fx[:, i]
    for i, w in enumerate(WHEELS):
        cols[f"fz_{w}"] = fz[:, i]
    for i, w in enumerate(WHEELS):
        cols[f"slip_ratio_{w}"] = kappa[:, i]
    for i, a in enumerate(AXLES):
        cols[f"fy_{a}"] = fy_axle[:, i]
    for i, a in enumerate(AXLES):
        cols[f"slip_angle_{a}"] = alpha_axle[:, i]
    cols["speed"] = speed
    cols["flags"] = flags
    return pd.DataFrame(cols)


def truth_inputs(df: pd.DataFrame, *, seed: int = 0, noise=None) -> pd.DataFrame:
    """Simulator truth with Gaussian noise of :data:`TRUTH_NOISE` (white, per sample)."""
    nz = {**TRUTH_NOISE, **(noise or {})}
    rng = np.random.default_rng(seed)
    n = len(df)

    def cols(prefix):
        return df[[f"{prefix}{w}" for w in WHEELS]].to_numpy(float)

    fx = cols("fx_") + rng.normal(0, nz["fx"], (n, 4))
    fz = cols("fz_") + rng.normal(0, nz["fz"], (n, 4))
    fy = cols("fy_")
    fy_axle = np.column_stack([fy[:, 0] + fy[:, 1], fy[:, 2] + fy[:, 3]])
    fy_axle += rng.normal(0, nz["fy"], (n, 2))
    kappa = cols("true_slip_ratio_") + rng.normal(0, nz["kappa"], (n, 4))
    al = cols("true_slip_angle_")
    alpha_axle = np.column_stack([al[:, :2].mean(axis=1), al[:, 2:].mean(axis=1)])
    alpha_axle += rng.normal(0, nz["alpha"], (n, 2))
    return _axle_frame(
        fx, fy_axle, fz, kappa, alpha_axle, df["true_u"].to_numpy(float),
        np.zeros(n), df["t"].to_numpy(float),
    )  # fmt: skip


def with_sigmas(frame: pd.DataFrame, sigmas) -> pd.DataFrame:
    """Add constant one-sigma columns: ``sigmas`` maps ``fx``, ``fy``, ``slip_ratio``,
    ``slip_angle`` to a value (the inputs' error, measured on validation runs)."""
    frame = frame.copy()
    for key, names in (
        ("fx", WHEELS),
        ("slip_ratio", WHEELS),
        ("fy", AXLES),
        ("slip_angle", AXLES),
    ):
        if key in sigmas:
            for n in names:
                frame[f"sigma_{key}_{n}"] = float(sigmas[key])
    return frame


def input_error_sigmas(estimated, truth) -> dict[str, float]:
    """RMS error of honest inputs against noise-free truth inputs, pooled over runs
    (samples above 3 m/s): the calibration of the input sigmas (validation runs only)."""
    out = {}
    for key, names in (
        ("fx", WHEELS),
        ("slip_ratio", WHEELS),
        ("fy", AXLES),
        ("slip_angle", AXLES),
    ):
        err = []
        for e, t in zip(estimated, truth, strict=True):
            m = (t["speed"] > 3.0).to_numpy()
            for n in names:
                d = (e[f"{key}_{n}"] - t[f"{key}_{n}"]).to_numpy()[m]
                err.append(d[np.isfinite(d)])
        out[key] = float(np.sqrt(np.mean(np.concatenate(err) ** 2)))
    return out


def estimated_inputs(df: pd.DataFrame, vehicle) -> pd.DataFrame:
    """Honest inputs from the sensor columns only: PhysObs forces, EKF slips, guard flags."""
    from tireforce.assembly import front_stages, run_recording
    from tireforce.conditioning.conditioner import O_FLAGS, O_T, O_U
    from tireforce.config import EstimatorConfig

    # the EKF front of the networks mode: guard, conditioning, kinematics (S21-S23)
    S = run_recording(front_stages(vehicle, EstimatorConfig(mode="networks")), df)
    cond = {"u": S["conditioned"][:, O_U], "flags": S["conditioned"][:, O_FLAGS],
            "t": S["conditioned"][:, O_T]}  # fmt: skip
    slips = {}
    for k, w in enumerate(WHEELS):
        slips[f"slip_ratio_{w}"] = S["slips"][:, k]
        slips[f"slip_angle_{w}"] = S["slips"][:, 4 + k]
    slips = pd.DataFrame(slips)
    est = PhysObs(vehicle).predict(df)

    def cols(frame, prefix):
        return frame[[f"{prefix}{w}" for w in WHEELS]].to_numpy(float)

    fy = cols(est, "fy_")
    al = cols(slips, "slip_angle_")
    return _axle_frame(
        cols(est, "fx_"),
        np.column_stack([fy[:, 0] + fy[:, 1], fy[:, 2] + fy[:, 3]]),
        cols(est, "fz_"),
        cols(slips, "slip_ratio_"),
        np.column_stack([al[:, :2].mean(axis=1), al[:, 2:].mean(axis=1)]),
        cond["u"],
        cond["flags"].astype(float),
        cond["t"],
    )
