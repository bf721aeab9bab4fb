"""Wheel slips from the conditioned vehicle state, design note S21-S23 (compiled kernel).

:func:`slips_kernel` evaluates, per wheel, the S21 wheel-centre velocity, the S22 slip
angle and the S23 slip ratio through the compiled one-wheel functions of
:mod:`tireforce.physics.kinematics`; the kinematics stage
(:class:`tireforce.kinematics.stage.KinematicsStage`) calls it per sample and per row.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.physics.kinematics import (
    V_MIN,
    slip_angle_one,
    slip_ratio_one,
    wheel_centre_velocity_one,
)


def wheel_geometry(vehicle) -> np.ndarray:
    """[x_fl..x_rr, y_fl..y_rr, R_w] of the vehicle [m]."""
    return np.array([*vehicle.wheel_x, *vehicle.wheel_y, vehicle.wheel_radius])


@njit(cache=True)
def slips_kernel(u, v, r, steer, omega, geo, out):
    """Per-wheel S21-S23.

    Parameters
    ----------
    u, v, r : float
        CG velocity [m/s] and yaw rate [rad/s].
    steer, omega : ndarray, shape (4,)
        Steer angle [rad] and wheel spin speed [rad/s] per wheel.
    geo : ndarray, shape (9,)
        Wheel x (4), wheel y (4), wheel radius [m].
    out : ndarray, shape (12,)
        Output: slip ratio (4), slip angle (4), v_x (4).
    """
    rw = geo[8]
    for k in range(4):
        vx, vy = wheel_centre_velocity_one(u, v, r, steer[k], geo[k], geo[4 + k])
        out[k] = slip_ratio_one(omega[k], vx, rw, V_MIN)
        out[4 + k] = slip_angle_one(vx, vy, V_MIN)
        out[8 + k] = vx
