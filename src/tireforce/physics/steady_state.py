"""Steady-state single-track cornering: the yaw rate a steer angle produces.

Linear single-track (bicycle) model in steady state (Gillespie 1992, Eq. 6-16;
Rajamani 2012, Sec. 3.3):

    delta = l / R + K_us a_y,  a_y = u r,  R = u / r   =>   r = u delta / (l + K_us u^2),

with the understeer gradient (two tires per axle, cornering stiffness per tire)

    K_us = m / l * (b / (2 C_f) - a / (2 C_r))   [rad s^2/m].

Used by the input guard to tell a steer angle in degrees from one in radians.
"""

from __future__ import annotations

from numba import njit


def understeer_gradient(vehicle) -> float:
    """Linear understeer gradient K_us of a vehicle [rad s^2/m].

    Parameters
    ----------
    vehicle : VehicleParams
        Mass, axle distances and per-tire cornering stiffnesses.

    Returns
    -------
    float
        K_us (positive: understeer).
    """
    l = vehicle.wheelbase
    cf = 2.0 * vehicle.cornering_stiffness_front
    cr = 2.0 * vehicle.cornering_stiffness_rear
    return float(vehicle.mass / l * (vehicle.b / cf - vehicle.a / cr))


@njit(cache=True)
def steady_state_yaw_rate(u, delta, wheelbase, k_us):
    """Yaw rate of steady cornering, r = u delta / (l + K_us u^2) [rad/s].

    Parameters
    ----------
    u : float or ndarray
        Longitudinal speed [m/s].
    delta : float or ndarray
        Front road-wheel steer angle [rad].
    wheelbase : float
        l = a + b [m].
    k_us : float
        Understeer gradient [rad s^2/m].

    Returns
    -------
    float or ndarray
        (compiled by numba, so the input guard's kernels call the same arithmetic).
    """
    return u * delta / (wheelbase + k_us * u * u)
