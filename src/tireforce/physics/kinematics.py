"""Vehicle and wheel kinematics: paper Eqs. (4)-(11), design note S20-S23.

Conventions: ISO 8855 axes (x forward, y left, z up), yaw rate and steer angles
positive counter-clockwise seen from above, full track widths. Per-wheel arrays have a
trailing axis of length 4 in the order fl, fr, rl, rr.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Speed below which slips are regularised [m/s] (design note S23: v_min = 1 m/s).
V_MIN = 1.0


def vehicle_speed_from_wheels(omega_rl, omega_rr, wheel_radius):
    """Longitudinal vehicle speed from the rear wheel speeds, paper Eq. (9) / S20.

    u = R_w (omega_rl + omega_rr) / 2.

    Parameters
    ----------
    omega_rl, omega_rr : array_like
        Rear-left and rear-right wheel spin speeds [rad/s].
    wheel_radius : float
        Effective rolling radius [m].

    Returns
    -------
    ndarray
        Longitudinal speed u [m/s].
    """
    return wheel_radius * (np.asarray(omega_rl) + np.asarray(omega_rr)) / 2.0


def yaw_rate_from_wheels(omega_rl, omega_rr, wheel_radius, track_rear):
    """Yaw rate from the rear wheel speeds, paper Eq. (10) with the **full** track / S20.

    r = R_w (omega_rr - omega_rl) / T_r.  (The paper's printed ``2 t_r`` is the full track.)

    Parameters
    ----------
    omega_rl, omega_rr : array_like
        Rear-left and rear-right wheel spin speeds [rad/s].
    wheel_radius : float
        Effective rolling radius [m].
    track_rear : float
        Full rear track width [m].

    Returns
    -------
    ndarray
        Yaw rate r [rad/s], positive counter-clockwise (a left turn).
    """
    return wheel_radius * (np.asarray(omega_rr) - np.asarray(omega_rl)) / track_rear


def steer_per_wheel(delta_fl, delta_fr, delta_rl=0.0, delta_rr=0.0):
    """Stack road-wheel steer angles into a per-wheel array (rear 0 by default).

    Parameters
    ----------
    delta_fl, delta_fr : array_like
        Front road-wheel steer angles [rad].
    delta_rl, delta_rr : array_like, optional
        Rear road-wheel steer angles [rad], 0 for a front-steered car.

    Returns
    -------
    ndarray, shape (..., 4)
        Steer angle per wheel [rad], order fl, fr, rl, rr.
    """
    parts = np.broadcast_arrays(
        np.asarray(delta_fl, float),
        np.asarray(delta_fr, float),
        np.asarray(delta_rl, float),
        np.asarray(delta_rr, float),
    )
    return np.stack(parts, axis=-1)


def wheel_centre_velocity(u, v, yaw_rate, steer, wheel_x, wheel_y):
    """Velocity of each wheel centre resolved in the wheel's own frame, paper Eqs. (4)-(8) / S21.

    The wheel centre at (x_i, y_i) from the CG moves with (u - r y_i, v + r x_i) in the
    body frame; rotating by the steer angle delta_i gives

    v_x,i =  (u - r y_i) cos(delta_i) + (v + r x_i) sin(delta_i)
    v_y,i = -(u - r y_i) sin(delta_i) + (v + r x_i) cos(delta_i)

    Parameters
    ----------
    u, v : array_like
        Longitudinal and lateral velocity of the CG in the body frame [m/s].
    yaw_rate : array_like
        Yaw rate r [rad/s].
    steer : array_like, shape (..., 4)
        Road-wheel steer angle per wheel [rad].
    wheel_x, wheel_y : array_like, shape (4,)
        Wheel-centre positions from the CG (x forward, y left) [m]; see
        :attr:`tireforce.params.VehicleParams.wheel_x`.

    Returns
    -------
    v_x, v_y : ndarray, shape (..., 4)
        Wheel-centre velocity along and across the wheel heading [m/s].
    """
    u = np.asarray(u, float)[..., None]
    v = np.asarray(v, float)[..., None]
    r = np.asarray(yaw_rate, float)[..., None]
    steer = np.asarray(steer, float)
    vx_body = u - r * np.asarray(wheel_y, float)
    vy_body = v + r * np.asarray(wheel_x, float)
    c, s = np.cos(steer), np.sin(steer)
    return vx_body * c + vy_body * s, -vx_body * s + vy_body * c


def slip_ratio(omega, v_x, wheel_radius, v_min=V_MIN):
    """Longitudinal slip ratio in a unified drive/brake form, paper Eq. (11) / S23.

    sigma = (omega R_w - v_x) / max(|omega R_w|, |v_x|, v_min)

    This equals the paper's driving form 1 - v/(omega R) when driving
    (omega R > v_x > 0) and the braking form (omega R - v)/v when braking, so
    sigma is in [-1, 1] moving forwards (-1: locked wheel, +1: spinning at standstill).
    The sign always follows the direction of the longitudinal force (positive
    forwards), also when reversing, where sigma stays in [-2, 2].

    Regularisation: the denominator never falls below ``v_min``, so at standstill and
    creep speed the slip goes smoothly to (omega R - v_x)/v_min instead of dividing by
    zero; the result is always finite.

    Parameters
    ----------
    omega : array_like, shape (..., 4)
        Wheel spin speed [rad/s].
    v_x : array_like, shape (..., 4)
        Wheel-centre speed along the wheel heading [m/s].
    wheel_radius : float
        Effective rolling radius [m].
    v_min : float, optional
        Regularisation speed [m/s], default 1 m/s.

    Returns
    -------
    ndarray
        Slip ratio [-], positive when driving.
    """
    v_wheel = np.asarray(omega, float) * wheel_radius
    v_x = np.asarray(v_x, float)
    denom = np.maximum(np.maximum(np.abs(v_wheel), np.abs(v_x)), v_min)
    return (v_wheel - v_x) / denom


def slip_angle(v_x, v_y, v_min=V_MIN):
    """Tire slip angle, design note S22.

    alpha = -atan2(v_y, max(|v_x|, v_min))

    Positive alpha gives a positive (leftward) lateral force, ISO 8855 sign with
    F_y = C_alpha alpha. Using |v_x| keeps the force opposing the lateral sliding
    when reversing (no sign flip); ``v_min`` bounds the angle at standstill
    (alpha -> 0 when both components vanish). The result lies in [-pi/2, pi/2].

    Parameters
    ----------
    v_x, v_y : array_like
        Wheel-centre velocity along / across the wheel heading [m/s].
    v_min : float, optional
        Regularisation speed [m/s], default 1 m/s.

    Returns
    -------
    ndarray
        Slip angle [rad].
    """
    v_x = np.asarray(v_x, float)
    return -np.arctan2(np.asarray(v_y, float), np.maximum(np.abs(v_x), v_min))


@njit(cache=True)
def wheel_centre_velocity_one(u, v, yaw_rate, steer, x, y):
    """:func:`wheel_centre_velocity` of one wheel at (x, y) with steer angle ``steer``
    (compiled, scalars): returns (v_x, v_y) [m/s]."""
    return wheel_centre_velocity_cs(u, v, yaw_rate, math.cos(steer), math.sin(steer), x, y)


@njit(cache=True)
def wheel_centre_velocity_cs(u, v, yaw_rate, c, s, x, y):
    """:func:`wheel_centre_velocity_one` from the steer angle's cosine ``c`` and sine ``s``
    (for a kernel that takes them once per sample): returns (v_x, v_y) [m/s]."""
    vxb = u - yaw_rate * y
    vyb = v + yaw_rate * x
    return vxb * c + vyb * s, -vxb * s + vyb * c


@njit(cache=True)
def slip_ratio_one(omega, v_x, wheel_radius, v_min):
    """:func:`slip_ratio` of one wheel (compiled, scalars) [-]."""
    vw = omega * wheel_radius
    return (vw - v_x) / max(max(abs(vw), abs(v_x)), v_min)


@njit(cache=True)
def slip_angle_one(v_x, v_y, v_min):
    """:func:`slip_angle` of one wheel (compiled, scalars) [rad]."""
    return -math.atan2(v_y, max(abs(v_x), v_min))
