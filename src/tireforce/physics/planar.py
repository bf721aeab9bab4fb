"""Planar equations of motion of the body, paper Eqs. (1)-(3) / design note S17-S19.

Generalised to one steer angle per wheel (rear 0 for a front-steered car). The
accelerations are those of the CG resolved in the body frame (a_x = du/dt - r v,
a_y = dv/dt + r u), which is what a level accelerometer measures.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def body_forces(fx, fy, steer, wheel_x, wheel_y):
    """Total body-frame force and yaw moment of the eight tire forces, Eqs. (1)-(3) left sides.

    Each wheel force (fx along, fy across the wheel) is rotated by its steer angle:
    F_X,i = fx cos(delta_i) - fy sin(delta_i),  F_Y,i = fx sin(delta_i) + fy cos(delta_i),
    and M_z = sum_i (x_i F_Y,i - y_i F_X,i). For a common front angle delta this is the
    paper's Eq. (3): [(Fx_fr - Fx_fl) cos(d) + (Fy_fl - Fy_fr) sin(d)] T_f/2 +
    [(Fx_fl + Fx_fr) sin(d) + (Fy_fl + Fy_fr) cos(d)] a + (Fx_rr - Fx_rl) T_r/2 -
    (Fy_rl + Fy_rr) b.

    Parameters
    ----------
    fx, fy : array_like, shape (..., 4)
        Tire forces in the wheel frames [N].
    steer : array_like, shape (..., 4)
        Steer angle per wheel [rad].
    wheel_x, wheel_y : array_like, shape (4,)
        Wheel-centre positions from the CG [m].

    Returns
    -------
    force_x, force_y, moment_z : ndarray
        Total longitudinal and lateral force [N] and yaw moment about the CG [N m].
    """
    r = _residuals(fx, fy, steer, 0.0, 0.0, 0.0, 0.0, wheel_x, wheel_y, 1.0, 1.0)
    return r[..., 0], r[..., 1], r[..., 2]


def planar_accelerations(fx, fy, steer, vehicle, external_fx=0.0):
    """Body accelerations from the tire forces, paper Eqs. (1)-(3) solved for the right sides.

    Parameters
    ----------
    fx, fy : array_like, shape (..., 4)
        Tire forces in the wheel frames [N].
    steer : array_like, shape (..., 4)
        Steer angle per wheel [rad].
    vehicle : VehicleParams
        Mass [kg], yaw inertia [kg m^2] and geometry.
    external_fx : array_like, optional
        Further longitudinal body force such as aerodynamic drag (negative) [N].

    Returns
    -------
    ax, ay : ndarray
        Longitudinal and lateral acceleration of the CG [m/s^2].
    yaw_acceleration : ndarray
        dr/dt [rad/s^2].
    """
    r = _residuals(
        fx,
        fy,
        steer,
        0.0,
        0.0,
        0.0,
        external_fx,
        vehicle.wheel_x,
        vehicle.wheel_y,
        vehicle.mass,
        vehicle.yaw_inertia,
    )
    return r[..., 0], r[..., 1], r[..., 2]


def planar_residual(fx, fy, steer, ax, ay, yaw_acceleration, vehicle, external_fx=0.0):
    """Residual of measured accelerations against a set of tire forces, Eqs. (1)-(3).

    Used as a physics check of force estimates and for road-type selection.

    Parameters
    ----------
    fx, fy : array_like, shape (..., 4)
        Tire forces in the wheel frames [N].
    steer : array_like, shape (..., 4)
        Steer angle per wheel [rad].
    ax, ay : array_like
        Measured (filtered) accelerations of the CG [m/s^2].
    yaw_acceleration : array_like
        Measured or estimated dr/dt [rad/s^2].
    vehicle : VehicleParams
    external_fx : array_like, optional
        Further longitudinal body force [N].

    Returns
    -------
    ndarray, shape (..., 3)
        (ax_model - ax, ay_model - ay, yaw_acc_model - yaw_acc) [m/s^2, m/s^2, rad/s^2].
    """
    return _residuals(
        fx,
        fy,
        steer,
        ax,
        ay,
        yaw_acceleration,
        external_fx,
        vehicle.wheel_x,
        vehicle.wheel_y,
        vehicle.mass,
        vehicle.yaw_inertia,
    )


def _residuals(fx, fy, steer, ax, ay, rdot, ext, wheel_x, wheel_y, mass, yaw_inertia):
    """:func:`planar_residual_one` over broadcast arrays, shape (..., 3)."""
    fx, fy, steer = (np.asarray(x, float) for x in (fx, fy, steer))
    shape = np.broadcast_shapes(
        fx.shape[:-1], fy.shape[:-1], steer.shape[:-1], *(np.shape(x) for x in (ax, ay, rdot, ext))
    )

    def wheels(x):
        return np.ascontiguousarray(np.broadcast_to(x, (*shape, 4)).reshape(-1, 4))

    def scalars(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, float), shape).reshape(-1))

    out = np.empty((int(np.prod(shape, dtype=int)), 3))
    _residual_rows(
        wheels(fx),
        wheels(fy),
        wheels(steer),
        scalars(ax),
        scalars(ay),
        scalars(rdot),
        scalars(ext),
        np.asarray(wheel_x, float),
        np.asarray(wheel_y, float),
        float(mass),
        float(yaw_inertia),
        out,
    )
    return out.reshape((*shape, 3))


@njit(cache=True)
def _residual_rows(FX, FY, STEER, AX, AY, R, EXT, wx, wy, mass, yaw_inertia, out):
    for i in range(FX.shape[0]):
        planar_residual_one(
            FX[i], FY[i], STEER[i], AX[i], AY[i], R[i], EXT[i], wx, wy, mass, yaw_inertia, out[i]
        )


@njit(cache=True)
def planar_residual_one(fx, fy, steer, ax, ay, rdot, ext_fx, wx, wy, mass, yaw_inertia, out):
    """:func:`planar_residual` of one sample into ``out`` (3,) (compiled).

    ``fx``, ``fy``, ``steer``, ``wx``, ``wy`` have shape (4,); ``ext_fx`` a further
    longitudinal body force [N]; mass [kg], yaw inertia [kg m^2].
    """
    fxb = 0.0
    fyb = 0.0
    mz = 0.0
    for k in range(4):
        c = math.cos(steer[k])
        s = math.sin(steer[k])
        bx = fx[k] * c - fy[k] * s
        by = fx[k] * s + fy[k] * c
        fxb += bx
        fyb += by
        mz += wx[k] * by - wy[k] * bx
    out[0] = (fxb + ext_fx) / mass - ax
    out[1] = fyb / mass - ay
    out[2] = mz / yaw_inertia - rdot
