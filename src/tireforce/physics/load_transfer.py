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
    ax, ay = np.broadcast_arrays(np.asarray(ax, float), np.asarray(ay, float))
    out = np.empty((ax.size, 4))
    _vertical_loads_rows(
        np.ascontiguousarray(ax.ravel()),
        np.ascontiguousarray(ay.ravel()),
        load_transfer_params(vehicle),
        out,
    )
    return out.reshape((*ax.shape, 4))


def load_transfer_params(vehicle) -> np.ndarray:
    """[m, a, b, h, T_f, T_r, g] of :func:`vertical_loads_one` [SI]."""
    if isinstance(vehicle, np.ndarray):
        return vehicle
    get = vehicle.get if isinstance(vehicle, dict) else lambda k: getattr(vehicle, k)
    keys = ("mass", "a", "b", "cg_height", "track_front", "track_rear")
    return np.array([float(get(k)) for k in keys] + [GRAVITY])


@njit(cache=True)
def vertical_loads_one(ax, ay, prm, out):
    """:func:`vertical_loads` of one sample into ``out`` (4,) [N] (compiled).

    ``prm`` = :func:`load_transfer_params`.
    """
    m, a, b, h, tf, tr, g = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    l = a + b
    lon = m * ax * h / (2.0 * l)
    lat_f = m * ay * h * b / (tf * l)
    lat_r = m * ay * h * a / (tr * l)
    f_static = m * g * b / (2.0 * l)
    r_static = m * g * a / (2.0 * l)
    out[0] = f_static - lat_f - lon
    out[1] = f_static + lat_f - lon
    out[2] = r_static - lat_r + lon
    out[3] = r_static + lat_r + lon


@njit(cache=True)
def _vertical_loads_rows(ax, ay, prm, out):
    for i in range(ax.shape[0]):
        vertical_loads_one(ax[i], ay[i], prm, out[i])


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
