"""Where the IMU sits: lever arm from the CG and a small misalignment of its axes.

A real IMU is not at the CG and not perfectly aligned with the body axes. With the sensor at
``rho = (dx, dy, dz)`` from the CG in the sprung-mass frame, the accelerometer measures the
specific force at that point (rigid body, Titterton & Weston, *Strapdown Inertial Navigation
Technology*, 2nd ed. 2004, eq. 3.37: ``f_P = f_CG + w_dot x rho + w x (w x rho)``). With roll
rate ``p``, pitch rate ``q`` and yaw rate ``r`` (ISO 8855: pitch positive nose down is a
positive rotation about y) and their derivatives, the planar components are::

    f_x += (q_dot dz - r_dot dy) + (p q dy + p r dz - (q^2 + r^2) dx)
    f_y += (r_dot dx - p_dot dz) + (p q dx + q r dz - (p^2 + r^2) dy)
    f_z += (p_dot dy - q_dot dx) + (p r dx + q r dy - (p^2 + q^2) dz)

A misalignment (small roll, pitch, yaw angles of the sensor axes against the body axes) then
rotates the specific-force vector, so gravity leaks into ``a_x``, ``a_y`` (about
``g * angle``); the yaw-rate channel reads the body rate vector projected on the tilted
sensor z axis. Roll and pitch of the body itself are already in the sensor truth
(:func:`tireforce.simulator.run._truth_signals`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tireforce.errors import TireforceError


@dataclass(frozen=True, slots=True, kw_only=True)
class Mounting:
    """IMU position and alignment.

    Attributes
    ----------
    offset : tuple of float
        IMU position relative to the CG, (x forward, y left, z up) [m].
    misalignment : tuple of float
        Roll, pitch and yaw of the sensor axes against the body axes [rad].
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    misalignment: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        off = tuple(float(v) for v in self.offset)
        mis = tuple(float(v) for v in self.misalignment)
        if len(off) != 3 or len(mis) != 3:
            raise TireforceError("mounting offset and misalignment need three components")
        if max(abs(v) for v in off) > 2.0 or max(abs(v) for v in mis) > 0.1:
            raise TireforceError(
                "mounting: offset beyond 2 m or misalignment beyond 0.1 rad: check the units"
            )
        object.__setattr__(self, "offset", off)
        object.__setattr__(self, "misalignment", mis)

    @property
    def is_ideal(self) -> bool:
        """At the CG and aligned."""
        return not any(self.offset) and not any(self.misalignment)

    def to_dict(self) -> dict:
        """Plain dict (for the JSON sidecar)."""
        return {k: list(v) for k, v in asdict(self).items()}


def rotation_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body-to-sensor rotation of a sensor rotated by (roll, pitch, yaw) (ZYX order).

    Parameters
    ----------
    roll, pitch, yaw : float
        Angles [rad].

    Returns
    -------
    ndarray, shape (3, 3)
        ``v_sensor = C @ v_body``.
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, sr], [0, -sr, cr]])
    ry = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    rz = np.array([[cy, sy, 0], [-sy, cy, 0], [0, 0, 1]])
    return rx @ ry @ rz


def mount_imu(specific_force: np.ndarray, rates: np.ndarray, rate_dots: np.ndarray, m: Mounting):
    """What an IMU mounted by ``m`` measures, from the CG's specific force and body rates.

    Parameters
    ----------
    specific_force : ndarray, shape (n, 3)
        Specific force at the CG in the body frame [m/s^2].
    rates : ndarray, shape (n, 3)
        Body rates (p, q, r) [rad/s].
    rate_dots : ndarray, shape (n, 3)
        Their time derivatives [rad/s^2].
    m : Mounting

    Returns
    -------
    f_sensor : ndarray, shape (n, 3)
        Specific force along the sensor axes [m/s^2].
    w_sensor : ndarray, shape (n, 3)
        Body rates along the sensor axes [rad/s].
    """
    rho = np.asarray(m.offset, float)
    lever = np.cross(rate_dots, rho) + np.cross(rates, np.cross(rates, rho))
    c = rotation_matrix(*m.misalignment)
    return (specific_force + lever) @ c.T, rates @ c.T


__all__ = ["Mounting", "mount_imu", "rotation_matrix"]
