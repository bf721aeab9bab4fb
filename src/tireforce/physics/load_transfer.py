"""Vertical tire loads with quasi-static load transfer and the load-transfer ratio.

Paper Eq. (16) / design note S29 (full track widths) and the LTR of Section 4 / S39.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.params.vehicle import GRAVITY

#: |LTR| above which the paper's estimator is no longer valid (rollover risk), Section 4.1.
ROLLOVER_LTR_LIMIT = 0.8


def static_loads(vehicle):
    """Static vertical load of each tire, m g b / (2 l) front and m g a / (2 l) rear.

    Parameters
    ----------
    vehicle : VehicleParams
        Vehicle parameters (mass [kg], a, b [m]).

    Returns
    -------
    ndarray, shape (4,)
        Vertical load per wheel [N], order fl, fr, rl, rr; sums to m g.
    """
    l = vehicle.wheelbase
    front = vehicle.mass * GRAVITY * vehicle.b / (2 * l)
    rear = vehicle.mass * GRAVITY * vehicle.a / (2 * l)
    return np.array([front, front, rear, rear])


def vertical_loads(ax, ay, vehicle):
    """Vertical tire loads with longitudinal and lateral load transfer, paper Eq. (16) / S29.

    Fz_fl = m g b/(2l) - m a_y h b/(T_f l) - m a_x h/(2l)
    Fz_fr = m g b/(2l) + m a_y h b/(T_f l) - m a_x h/(2l)
    Fz_rl = m g a/(2l) - m a_y h a/(T_r l) + m a_x h/(2l)
    Fz_rr = m g a/(2l) + m a_y h a/(T_r l) + m a_x h/(2l)

    With y to the left, a_y > 0 (a left turn) loads the right wheels; a_x > 0
    (accelerating) loads the rear. The four loads always sum to m g. Loads are not
    clipped: a negative value means a wheel lifts off (|LTR| > 1).

    Parameters
    ----------
    ax, ay : array_like
        Longitudinal and lateral acceleration of the CG [m/s^2].
    vehicle : VehicleParams
        Vehicle parameters (mass, a, b, cg_height, track_front, track_rear).

    Returns
    -------
    ndarray, shape (..., 4)
        Vertical load per wheel [N].
    """
    ax = np.asarray(ax, float)[..., None]
    ay = np.asarray(ay, float)[..., None]
    m, h, l = vehicle.mass, vehicle.cg_height, vehicle.wheelbase
    lat = np.array(
        [
            -vehicle.b / (vehicle.track_front * l),
            vehicle.b / (vehicle.track_front * l),
            -vehicle.a / (vehicle.track_rear * l),
            vehicle.a / (vehicle.track_rear * l),
        ]
    )
    lon = np.array([-1.0, -1.0, 1.0, 1.0]) / (2 * l)
    return static_loads(vehicle) + m * h * (ay * lat + ax * lon)


def load_transfer_ratio(fz):
    """Lateral load-transfer ratio, paper Section 4 / S39.

    LTR = (Fz_fl + Fz_rl - Fz_fr - Fz_rr) / (Fz_fl + Fz_fr + Fz_rl + Fz_rr)

    0 means equal left/right loads; +-1 means the right/left wheels lift off. A left
    turn (a_y > 0) loads the right side and gives LTR < 0. The result is clipped to
    [-1, 1] and is 0 when the total load is not positive.

    Parameters
    ----------
    fz : array_like, shape (..., 4)
        Vertical load per wheel [N].

    Returns
    -------
    ndarray
        LTR [-].
    """
    fz = np.asarray(fz, float)
    flat = np.ascontiguousarray(fz.reshape(-1, 4))
    out = np.empty(len(flat))
    _ltr_rows(flat, out)
    return out.reshape(fz.shape[:-1])


@njit(cache=True)
def _ltr_rows(FZ, out):
    for i in range(FZ.shape[0]):
        out[i] = ltr_one(FZ[i])


@njit(cache=True)
def ltr_one(fz):
    """:func:`load_transfer_ratio` of one sample's four loads [-] (compiled)."""
    total = fz[0] + fz[1] + fz[2] + fz[3]
    if not total > 0.0:
        return 0.0
    ltr = (fz[0] + fz[2] - fz[1] - fz[3]) / total
    return min(max(ltr, -1.0), 1.0)


def rollover_flag(ltr, limit=ROLLOVER_LTR_LIMIT):
    """``True`` where |LTR| exceeds the rollover limit (default 0.8, paper Section 4.1).

    Parameters
    ----------
    ltr : array_like
        Load-transfer ratio [-].
    limit : float, optional
        Threshold [-].

    Returns
    -------
    ndarray of bool
    """
    return np.abs(np.asarray(ltr, float)) > limit
