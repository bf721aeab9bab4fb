"""Physics cross-check of the road type (design note §8.2, reading I3).

For every road type, its force modules' Fx, Fy of the four wheels are put into the planar
equations S17-S19; the road whose forces best explain the measured (filtered) a_x, a_y and
the estimated yaw acceleration wins. The squared, normalised residual

    cost_r = ((ax_r - ax)^2 + (ay_r - ay)^2) / s_a^2 + (rdot_r - rdot)^2 / s_r^2

with s_a = :data:`ACCEL_SCALE` and s_r = :data:`YAW_ACCEL_SCALE`; the physics-check stage
(:class:`tireforce.road.stage.PhysicsCheckStage`) smooths it over about 0.5 s before the
argmin. With ``road_decision="physics"`` (the default) that argmin decides the road type.
"""

from __future__ import annotations

from numba import njit

from tireforce.physics.planar import planar_residual_one

#: Normalisation of the acceleration residuals [m/s^2].
ACCEL_SCALE = 0.5
#: Normalisation of the yaw-acceleration residual [rad/s^2].
YAW_ACCEL_SCALE = 0.5


@njit(cache=True)
def planar_cost_kernel(fx, fy, steer, ax, ay, rdot, wx, wy, mass, yaw_inertia, sa, sr, work):
    """Normalised squared planar residual of one road's forces at one sample [-]."""
    planar_residual_one(fx, fy, steer, ax, ay, rdot, 0.0, wx, wy, mass, yaw_inertia, work)
    return (work[0] ** 2 + work[1] ** 2) / (sa * sa) + work[2] ** 2 / (sr * sr)
