"""Driver and powertrain controller (compiled): path following, speed control, torque split.

* Path following: pure pursuit with understeer compensation (a single-point preview driver,
  MacAdam 1981, "Application of an optimal preview control for simulation of closed-loop
  automobile driving", IEEE SMC-11): the look-ahead point lies ``max(L_min, T_p u)`` ahead
  along the path, and ``delta = atan((l + K_us u^2) 2 y_L / (x_L^2 + y_L^2))`` with ``(x_L, y_L)``
  the point in the vehicle frame and ``K_us`` the vehicle's linear understeer gradient, plus a
  counter-steer term ``-k_r (r - u kappa_pp)`` on the yaw rate in excess of the pursued arc.
* Open loop: the steer command is read from a table at the integrator rate.
* Speed: PI control on the reference speed plus feed-forward of the reference acceleration,
  drag and rolling resistance, giving a total longitudinal force demand.
* Torque split: equal torque on the four hub motors within their torque and power limits;
  braking first by the motors (regeneration) and the remainder by the friction brakes, 65 %
  front; a slip controller (ABS/TCS) scales each wheel's torque down when its slip ratio
  exceeds 0.08 in the direction of the torque.
* Stability control (ESC-like, van Zanten 2000, "Bosch ESP systems: 5 years of experience",
  SAE 2000-01-1633): the yaw-rate reference of the linear single track at the rack angle,
  ``r_ref = u delta / (l + K_us u^2)``, bounded by what dry asphalt can give, ``0.85 g / u``,
  and by what the road gives now, ``(|a_y| + 1 m/s^2) / u`` (the controller does not know
  mu either); when the yaw rate exceeds the reference by more
  than a dead band (oversteer) the outer front wheel is braked, when it falls short
  (understeer) the inner rear wheel, with a torque proportional to the excess; beyond a body
  sideslip of 0.06 rad (the car sliding sideways) the front wheel outside the yaw is braked in
  proportion to the excess sideslip. The slip
  controller then limits that brake torque like any other.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.params.vehicle import VehicleParams
from tireforce.simulator.vehicle import (
    AY_LAG,
    C_DELTA,
    C_TB,
    C_TM,
    DELTA,
    KAPPA,
    OMEGA,
    P_CDA,
    P_FRR,
    P_G,
    P_M,
    P_RW,
    PSI,
    R,
    U,
    V,
    X,
    Y,
)

# driver parameter indices
(
    D_PREVIEW_TIME,
    D_MIN_LOOKAHEAD,
    D_L_EFF,
    D_KUS,
    D_KP,
    D_KI,
    D_TMAX,
    D_PMAX,
    D_BMAX,
    D_BRAKE_FRONT,
    D_SLIP_LIMIT,
    D_SLIP_BAND,
    D_STEER_MAX,
    D_KYAW,
    D_ESC_GAIN,
    D_ESC_DEADBAND,
    D_ESC_MAX,
) = range(17)
N_DRIVER = 17

PREVIEW_TIME = 0.45
"""Preview time of the path-following driver [s]."""
MIN_LOOKAHEAD = 4.0
"""Shortest look-ahead distance [m]."""
YAW_GAIN = 0.15
"""Counter-steer gain on the yaw-rate error [rad per rad/s] (the driver catching a slide)."""
ESC_GAIN = 4000.0
"""Stability-control brake torque per yaw-rate excess [N m per rad/s]."""
ESC_DEADBAND = 0.05
"""Stability-control dead band on the yaw-rate error [rad/s] (plus 15 % of the reference)."""
ESC_MAX = 1500.0
"""Largest stability-control brake torque on one wheel [N m]."""
DRY_MU = 0.85
"""Friction the stability control bounds its yaw-rate reference with [-] (dry asphalt)."""
ESC_BETA_LIMIT = 0.06
"""Body sideslip beyond which the stability control brakes against the yaw [rad]."""
ESC_BETA_GAIN = 20000.0
"""Stability-control brake torque per sideslip beyond the limit [N m per rad]."""
ESC_AY_MARGIN = 1.0
"""The yaw-rate reference is also bounded by (|a_y| + this) / u [m/s^2]: what the road gives."""


def pack_driver(
    vehicle: VehicleParams, *, preview_time: float = PREVIEW_TIME, esc: bool = True
) -> np.ndarray:
    """Driver and powertrain parameters for the compiled controller.

    Parameters
    ----------
    vehicle : VehicleParams
        Gives the wheelbase [m], understeer gradient [rad s^2/m], torque [N m], power [W]
        and steer [rad] limits.
    preview_time : float
        Preview time [s].
    esc : bool
        Stability control on (its gain is zero when off).

    Returns
    -------
    ndarray, shape (N_DRIVER,)
    """
    d = np.zeros(N_DRIVER)
    l = vehicle.wheelbase
    cf = 2 * vehicle.cornering_stiffness_front
    cr = 2 * vehicle.cornering_stiffness_rear
    d[D_PREVIEW_TIME] = preview_time
    d[D_MIN_LOOKAHEAD] = MIN_LOOKAHEAD
    d[D_L_EFF] = l
    d[D_KUS] = vehicle.mass / l * (vehicle.b / cf - vehicle.a / cr)
    d[D_KP] = 1.5
    d[D_KI] = 0.5
    d[D_TMAX] = vehicle.motor_torque_max
    d[D_PMAX] = vehicle.motor_power_max
    d[D_BMAX] = vehicle.brake_torque_max
    d[D_BRAKE_FRONT] = 0.65
    d[D_SLIP_LIMIT] = 0.08
    d[D_SLIP_BAND] = 0.06
    d[D_STEER_MAX] = vehicle.steer_angle_max
    d[D_KYAW] = YAW_GAIN
    d[D_ESC_GAIN] = ESC_GAIN if esc else 0.0
    d[D_ESC_DEADBAND] = ESC_DEADBAND
    d[D_ESC_MAX] = ESC_MAX
    return d


@njit(cache=True, error_model="numpy")
def pure_pursuit(x, path_x, path_y, path_s, idx, drv):
    """Steer command [rad] and the updated nearest-point index on the path."""
    n = path_x.shape[0]
    px = x[X]
    py = x[Y]
    while idx < n - 1:
        d_now = (path_x[idx] - px) ** 2 + (path_y[idx] - py) ** 2
        d_next = (path_x[idx + 1] - px) ** 2 + (path_y[idx + 1] - py) ** 2
        if d_next <= d_now:
            idx += 1
        else:
            break
    u = x[U]
    look = max(drv[D_MIN_LOOKAHEAD], drv[D_PREVIEW_TIME] * abs(u))
    target = path_s[idx] + look
    j = idx
    while j < n - 1 and path_s[j] < target:
        j += 1
    ex = path_x[j] - px
    ey = path_y[j] - py
    if j == n - 1 and path_s[j] < target:  # past the end: keep the last heading
        h = math.atan2(path_y[n - 1] - path_y[n - 2], path_x[n - 1] - path_x[n - 2])
        ex += (target - path_s[j]) * math.cos(h)
        ey += (target - path_s[j]) * math.sin(h)
    c = math.cos(x[PSI])
    s = math.sin(x[PSI])
    xl = c * ex + s * ey
    yl = -s * ex + c * ey
    curvature = 2.0 * yl / (xl * xl + yl * yl)
    delta = math.atan((drv[D_L_EFF] + drv[D_KUS] * u * u) * curvature)
    # counter-steer when the car yaws faster than the arc it is asked to follow
    delta -= drv[D_KYAW] * (x[R] - u * curvature)
    return delta, idx


@njit(cache=True, error_model="numpy")
def powertrain(x, v_ref, a_ref, integ, dt, p, drv, ctrl):
    """Speed controller and torque split; writes motor and brake torques into ``ctrl``.

    Returns the updated integral of the speed error [m].
    """
    u = x[U]
    err = v_ref - u
    integ += err * dt
    if integ > 2.0:
        integ = 2.0
    elif integ < -2.0:
        integ = -2.0
    m = p[P_M]
    rw = p[P_RW]
    force = (
        m * (a_ref + drv[D_KP] * err + drv[D_KI] * integ)
        + p[P_CDA] * u * abs(u)
        + p[P_FRR] * m * p[P_G]
    )
    torque = force * rw
    for i in range(4):
        omega = abs(x[OMEGA + i])
        limit = min(drv[D_TMAX], drv[D_PMAX] / max(omega, 1e-3))
        tm = 0.25 * torque
        if tm > limit:
            tm = limit
        elif tm < -limit:
            tm = -limit
        ctrl[C_TM + i] = tm
        ctrl[C_TB + i] = 0.0
    if torque < 0.0:
        remainder = torque - (ctrl[C_TM] + ctrl[C_TM + 1] + ctrl[C_TM + 2] + ctrl[C_TM + 3])
        if remainder < 0.0:
            for i in range(4):
                share = drv[D_BRAKE_FRONT] if i < 2 else 1.0 - drv[D_BRAKE_FRONT]
                ctrl[C_TB + i] = min(-remainder * 0.5 * share, drv[D_BMAX])
    stability_control(x, p, drv, ctrl)
    # slip control (ABS / TCS): scale down a wheel whose slip grows with its torque
    for i in range(4):
        kap = x[KAPPA + i]
        excess = abs(kap) - drv[D_SLIP_LIMIT]
        if excess > 0.0:
            f = max(0.0, 1.0 - excess / drv[D_SLIP_BAND])
            if kap > 0.0 and ctrl[C_TM + i] > 0.0:
                ctrl[C_TM + i] *= f
            elif kap < 0.0:
                if ctrl[C_TM + i] < 0.0:
                    ctrl[C_TM + i] *= f
                ctrl[C_TB + i] *= f
    return integ


@njit(cache=True, error_model="numpy")
def stability_control(x, p, drv, ctrl):
    """ESC-like yaw control (see the module docstring): adds brake torque to one wheel."""
    u = x[U]
    if drv[D_ESC_GAIN] <= 0.0 or u < 5.0:
        return
    r_ref = u * x[DELTA] / (drv[D_L_EFF] + drv[D_KUS] * u * u)
    r_lim = min(DRY_MU * p[P_G], abs(x[AY_LAG]) + ESC_AY_MARGIN) / u
    if r_ref > r_lim:
        r_ref = r_lim
    elif r_ref < -r_lim:
        r_ref = -r_lim
    r = x[R]
    beta = math.atan2(x[V], u)
    if abs(beta) > ESC_BETA_LIMIT:  # sliding sideways: brake the front wheel outside the yaw
        wheel = 1 if r >= 0.0 else 0
        ctrl[C_TB + wheel] += min(ESC_BETA_GAIN * (abs(beta) - ESC_BETA_LIMIT), drv[D_ESC_MAX])
        return
    band = drv[D_ESC_DEADBAND] + 0.15 * abs(r_ref)
    left = r_ref >= 0.0 if abs(r_ref) > 1e-3 else r >= 0.0
    excess = abs(r) - abs(r_ref)
    if excess > band and r * r_ref >= 0.0:  # oversteer: brake the outer front wheel
        wheel = 1 if left else 0
        torque = drv[D_ESC_GAIN] * (excess - band)
    elif -excess > band:  # understeer: brake the inner rear wheel
        wheel = 2 if left else 3
        torque = 0.5 * drv[D_ESC_GAIN] * (-excess - band)
    else:
        return
    ctrl[C_TB + wheel] += min(torque, drv[D_ESC_MAX])


@njit(cache=True, error_model="numpy")
def steer_command(x, k, mode, steer_table, path_x, path_y, path_s, idx, drv):
    """Steer command [rad] from the path (``mode`` 0) or the open-loop table (``mode`` 1)."""
    if mode == 0:
        delta, idx = pure_pursuit(x, path_x, path_y, path_s, idx, drv)
    else:
        delta = steer_table[k]
    lim = drv[D_STEER_MAX]
    if delta > lim:
        delta = lim
    elif delta < -lim:
        delta = -lim
    return delta, idx


__all__ = [
    "C_DELTA",
    "pack_driver",
    "powertrain",
    "pure_pursuit",
    "stability_control",
    "steer_command",
]
