"""Planar kinematic EKF with wheel-speed fusion, design note S30-S33 (7 states).

State (index constants below)::

    x = [u, v, r, r_dot, a_x, a_y, b_x]

u, v: CG velocity in the body frame [m/s]; r: yaw rate [rad/s]; r_dot: yaw acceleration
[rad/s^2]; a_x, a_y: body accelerations as a level accelerometer would measure them
[m/s^2]; b_x: longitudinal accelerometer bias [m/s^2] (observable through the wheel
speeds). The design note's six states are extended by r_dot so that the physics
cross-check (S17-S19) and the observer baselines get a causal yaw acceleration.

Process model (S30, Euler discretisation of the Jacobian)::

    u' = a_x + r v,  v' = a_y - r u,  r' = r_dot,  r_dot, a_x, a_y, b_x: random walks

Measurements (S31/S32), each fused by a scalar (sequential) update because R is diagonal,
and skipped when the input guard marked the channel unusable. Their sigmas are given per
sample at the reference rate 1 / :data:`REFERENCE_DT` (100 Hz) and used as noise
densities sigma^2 REFERENCE_DT: a sample after a step dt has R = sigma^2 REFERENCE_DT / dt,
the discretisation of a continuous measurement. With the process noise also a density
(Q dt), the filter's bandwidths are set in seconds and do not change with the sample rate
(50, 100, 200 Hz, jitter); at 100 Hz R = sigma^2.

==============  ==========================================  ==========================
measurement     h(x)                                         note
==============  ==========================================  ==========================
gyro            r
ax (IMU)        a_x + b_x
ay (IMU)        a_y
wheel ij        v_x,ij(u, v, r, delta_ij) = omega_ij R_w      S21; the wheel with the
                                                              largest slip is dropped and
                                                              R is inflated by slip
u (GPS/INS)     u                                            only when the stream has it
v_dot = 0       a_y - r u                                    pseudo, zero-lag u r fusion
rear axle       v - b r + k u a_y,  k = m a / (2 C_r l)      pseudo: linear rear-axle
                                                              slip (steady state), gives
                                                              the v the slip angles need
==============  ==========================================  ==========================

The rear-axle pseudo-measurement replaces the design note's weak "v = 0": in the linear
range the steady-state rear slip angle is alpha_r = m a_y a / (2 C_r l), so
v = b r - u alpha_r. Its noise grows with |a_y| because the linear model fails near the
limit.

All kernels are numba ``njit`` functions on preallocated arrays: the per-sample path and
the batch path of :class:`tireforce.conditioning.Conditioner` run the same code.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from tireforce.physics.kinematics import wheel_centre_velocity_cs, wheel_centre_velocity_one
from tireforce.sensors.guard import AX, AY, OMEGA, U_GPS, YAW_RATE

N_STATES = 7
U, V, R, RDOT, A_X, A_Y, B_X = range(N_STATES)
STATE_NAMES = ("u", "v", "yaw_rate", "yaw_acceleration", "ax", "ay", "bias_ax")

# indices of the parameter array (see EKFSettings.to_array)
P_DT, P_QU, P_QV, P_QR, P_QRDOT, P_QAX, P_QAY, P_QBX = range(8)
P_RAX, P_RAY, P_RGYRO, P_RWHEEL, P_RVDOT, P_RVLIN0, P_RVLINAY, P_RUGPS, P_SLIP0 = range(8, 17)
N_PARAMS = 17
#: Sample time at which the measurement sigmas are per-sample values [s] (densities
#: sigma^2 REFERENCE_DT at any other rate).
REFERENCE_DT = 0.01


@dataclass(frozen=True, slots=True, kw_only=True)
class EKFSettings:
    """Noise model of the planar EKF (S32).

    Process noise is given as spectral densities ``q`` (variance per second of the
    random walks); measurement noise as standard deviations.

    Attributes
    ----------
    q_u, q_v : float
        Model error of the velocity equations [(m/s)^2/s].
    q_yaw_rate : float
        Model error of r' = r_dot [(rad/s)^2/s].
    q_yaw_acceleration : float
        Random walk of the yaw acceleration [(rad/s^2)^2/s].
    q_accel : float
        Random walk of a_x, a_y (jerk density) [(m/s^2)^2/s].
    q_bias : float
        Random walk of the accelerometer bias [(m/s^2)^2/s].
    sigma_accel : float
        Accelerometer noise incl. body vibration, per sample at 100 Hz (every sigma below
        is; see :data:`REFERENCE_DT`) [m/s^2].
    sigma_gyro : float
        Gyro noise [rad/s].
    sigma_wheel : float
        Wheel-speed noise, as a speed omega R_w [m/s].
    sigma_vdot : float
        Pseudo-measurement v_dot = a_y - r u = 0 [m/s^2].
    sigma_rear_axle, sigma_rear_axle_per_ay : float
        Rear-axle pseudo-measurement noise: sigma = s0 + s1 |a_y| [m/s], [s].
    sigma_speed : float
        GPS/INS speed noise [m/s].
    slip_inflation : float
        Wheel-speed noise is multiplied by sqrt(1 + (slip/slip_inflation)^2) [-].
    """

    q_u: float = 0.01
    q_v: float = 0.05
    q_yaw_rate: float = 1e-4
    q_yaw_acceleration: float = 4.0
    q_accel: float = 25.0
    q_bias: float = 1e-4
    sigma_accel: float = 0.5
    sigma_gyro: float = 0.02
    sigma_wheel: float = 0.05
    sigma_vdot: float = 1.0
    sigma_rear_axle: float = 0.3
    sigma_rear_axle_per_ay: float = 0.05
    sigma_speed: float = 0.2
    slip_inflation: float = 0.02

    def to_array(self, dt: float) -> np.ndarray:
        """Parameter array of the kernels for nominal sample time ``dt`` [s]."""
        p = np.empty(N_PARAMS)
        p[P_DT] = dt
        p[P_QU], p[P_QV], p[P_QR] = self.q_u, self.q_v, self.q_yaw_rate
        p[P_QRDOT], p[P_QAX], p[P_QAY], p[P_QBX] = (
            self.q_yaw_acceleration,
            self.q_accel,
            self.q_accel,
            self.q_bias,
        )
        p[P_RAX], p[P_RAY], p[P_RGYRO] = self.sigma_accel, self.sigma_accel, self.sigma_gyro
        p[P_RWHEEL], p[P_RVDOT] = self.sigma_wheel, self.sigma_vdot
        p[P_RVLIN0], p[P_RVLINAY] = self.sigma_rear_axle, self.sigma_rear_axle_per_ay
        p[P_RUGPS], p[P_SLIP0] = self.sigma_speed, self.slip_inflation
        return p

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


def vehicle_geometry(vehicle) -> np.ndarray:
    """Geometry array of the kernels: wheel x (4), wheel y (4), R_w, b, k of the rear-axle
    pseudo-measurement k = m a / (2 C_r l) [s^2/m]."""
    g = np.empty(11)
    g[0:4] = vehicle.wheel_x
    g[4:8] = vehicle.wheel_y
    g[8] = vehicle.wheel_radius
    g[9] = vehicle.b
    g[10] = vehicle.mass * vehicle.a / (2.0 * vehicle.cornering_stiffness_rear * vehicle.wheelbase)
    return g


@njit(cache=True)
def scalar_update(x, P, H, innovation, variance, work):
    """Fuse one scalar measurement: x += K e, P -= K (P H)^T, K = P H / (H P H + R) (S33).

    The covariance is symmetrised after the update; with a diagonal R the sequence of
    scalar updates equals the batch Kalman update.
    """
    n = N_STATES  # a compile-time constant: the loops unroll
    s = variance
    # P H by the non-zero entries of H (each sum in j order; a skipped term is an exact 0)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            if H[j] != 0.0:
                acc += P[i, j] * H[j]
        work[i] = acc
    for i in range(n):
        s += H[i] * work[i]
    if not (s > 0.0) or not math.isfinite(innovation):
        return
    inv = 1.0 / s
    for i in range(n):
        x[i] += work[i] * inv * innovation
    # P <- P - K (P H)^T, symmetrised, in one pass over the upper triangle (the same
    # products as the full update followed by the symmetrisation)
    for i in range(n):
        ki = work[i] * inv
        P[i, i] -= ki * work[i]
        for j in range(i + 1, n):
            a = P[i, j] - ki * work[j]
            b = P[j, i] - (work[j] * inv) * work[i]
            m = 0.5 * (a + b)
            P[i, j] = m
            P[j, i] = m


@njit(cache=True)
def predict(x, P, dt, prm, work2):
    """EKF prediction over ``dt`` (S30): x <- f(x), P <- F P F^T + Q dt."""
    u, v, r, rd, ax, ay = x[U], x[V], x[R], x[RDOT], x[A_X], x[A_Y]
    x[U] = u + dt * (ax + r * v)
    x[V] = v + dt * (ay - r * u)
    x[R] = r + dt * rd
    n = N_STATES
    # F = I + dt A (A sparse); work2 = F P
    for j in range(n):
        for i in range(n):
            work2[i, j] = P[i, j]
        work2[U, j] += dt * (P[A_X, j] + r * P[V, j] + v * P[R, j])
        work2[V, j] += dt * (P[A_Y, j] - u * P[R, j] - r * P[U, j])
        work2[R, j] += dt * P[RDOT, j]
    # P = work2 F^T
    for i in range(n):
        for j in range(n):
            P[i, j] = work2[i, j]
        P[i, U] += dt * (work2[i, A_X] + r * work2[i, V] + v * work2[i, R])
        P[i, V] += dt * (work2[i, A_Y] - u * work2[i, R] - r * work2[i, U])
        P[i, R] += dt * work2[i, RDOT]
    P[U, U] += prm[P_QU] * dt
    P[V, V] += prm[P_QV] * dt
    P[R, R] += prm[P_QR] * dt
    P[RDOT, RDOT] += prm[P_QRDOT] * dt
    P[A_X, A_X] += prm[P_QAX] * dt
    P[A_Y, A_Y] += prm[P_QAY] * dt
    P[B_X, B_X] += prm[P_QBX] * dt


@njit(cache=True)
def wheel_speed_model(x, steer, geo, i):
    """Predicted wheel-centre speed along wheel i's heading, S21 [m/s]."""
    return wheel_centre_velocity_one(x[U], x[V], x[R], steer[i], geo[i], geo[4 + i])[0]


@njit(cache=True)
def initialise(x, P, z, ok, has_u, geo):
    """Initial state from the first sample (u from the wheels or GPS, v = 0)."""
    for i in range(N_STATES):
        x[i] = 0.0
        for j in range(N_STATES):
            P[i, j] = 0.0
    rw = geo[8]
    n = 0
    s = 0.0
    for k in range(4):
        if ok[OMEGA + k]:
            s += z[OMEGA + k] * rw
            n += 1
    if has_u and ok[U_GPS]:
        x[U] = z[U_GPS]
    elif n > 0:
        x[U] = s / n
    if ok[YAW_RATE]:
        x[R] = z[YAW_RATE]
    if ok[AX]:
        x[A_X] = z[AX]
    if ok[AY]:
        x[A_Y] = z[AY]
    P[U, U] = 1.0
    P[V, V] = 0.25
    P[R, R] = 0.01
    P[RDOT, RDOT] = 0.25
    P[A_X, A_X] = 4.0
    P[A_Y, A_Y] = 4.0
    P[B_X, B_X] = 0.25


@njit(cache=True)
def update(x, P, z, ok, steer, prm, geo, H, work, slip, dt):
    """All measurement updates of one sample (S31-S33), skipping unusable channels.

    ``H``, ``work`` (7) and ``slip`` (4) are work arrays; ``dt`` is the step since the last
    sample [s]: every variance is sigma^2 REFERENCE_DT / dt (noise densities).
    """
    n = N_STATES
    rs = REFERENCE_DT / dt
    # gyro
    if ok[YAW_RATE]:
        for i in range(n):
            H[i] = 0.0
        H[R] = 1.0
        scalar_update(x, P, H, z[YAW_RATE] - x[R], prm[P_RGYRO] ** 2 * rs, work)
    # accelerometers
    if ok[AX]:
        for i in range(n):
            H[i] = 0.0
        H[A_X] = 1.0
        H[B_X] = 1.0
        scalar_update(x, P, H, z[AX] - x[A_X] - x[B_X], prm[P_RAX] ** 2 * rs, work)
    if ok[AY]:
        for i in range(n):
            H[i] = 0.0
        H[A_Y] = 1.0
        scalar_update(x, P, H, z[AY] - x[A_Y], prm[P_RAY] ** 2 * rs, work)
    # wheel speeds: drop the wheel with the largest slip, inflate R by slip
    for k in range(4):
        slip[k] = 0.0
    n_ok = 0
    worst = -1
    worst_slip = -1.0
    # cos and sin of the steer angles, once per sample (the rear wheels' are cos 0, sin 0)
    c_fl, s_fl = math.cos(steer[0]), math.sin(steer[0])
    c_fr, s_fr = math.cos(steer[1]), math.sin(steer[1])
    c_rl, s_rl = math.cos(steer[2]), math.sin(steer[2])
    c_rr, s_rr = math.cos(steer[3]), math.sin(steer[3])
    for k in range(4):
        if ok[OMEGA + k]:
            c = c_fl if k == 0 else (c_fr if k == 1 else (c_rl if k == 2 else c_rr))
            s = s_fl if k == 0 else (s_fr if k == 1 else (s_rl if k == 2 else s_rr))
            vx = wheel_centre_velocity_cs(x[U], x[V], x[R], c, s, geo[k], geo[4 + k])[0]
            sl = (z[OMEGA + k] * geo[8] - vx) / max(abs(vx), 1.0)
            slip[k] = sl
            n_ok += 1
            if abs(sl) > worst_slip:
                worst_slip = abs(sl)
                worst = k
    for k in range(4):
        if not ok[OMEGA + k] or (n_ok >= 3 and k == worst):
            continue
        c = c_fl if k == 0 else (c_fr if k == 1 else (c_rl if k == 2 else c_rr))
        s = s_fl if k == 0 else (s_fr if k == 1 else (s_rl if k == 2 else s_rr))
        vx = wheel_centre_velocity_cs(x[U], x[V], x[R], c, s, geo[k], geo[4 + k])[0]
        for i in range(n):
            H[i] = 0.0
        H[U] = c
        H[V] = s
        H[R] = -geo[4 + k] * c + geo[k] * s
        infl = 1.0 + (slip[k] / prm[P_SLIP0]) ** 2
        r_w = prm[P_RWHEEL] ** 2 * infl * rs
        scalar_update(x, P, H, z[OMEGA + k] * geo[8] - vx, r_w, work)
    # GPS / INS speed
    if ok[U_GPS]:
        for i in range(n):
            H[i] = 0.0
        H[U] = 1.0
        scalar_update(x, P, H, z[U_GPS] - x[U], prm[P_RUGPS] ** 2 * rs, work)
    # pseudo-measurement v_dot = a_y - r u = 0
    for i in range(n):
        H[i] = 0.0
    H[A_Y] = 1.0
    H[R] = -x[U]
    H[U] = -x[R]
    scalar_update(x, P, H, -(x[A_Y] - x[R] * x[U]), prm[P_RVDOT] ** 2 * rs, work)
    # pseudo-measurement: linear rear-axle slip, v - b r + k u a_y = 0
    b = geo[9]
    k = geo[10]
    for i in range(n):
        H[i] = 0.0
    H[V] = 1.0
    H[R] = -b
    H[U] = k * x[A_Y]
    H[A_Y] = k * x[U]
    h = x[V] - b * x[R] + k * x[U] * x[A_Y]
    sig = prm[P_RVLIN0] + prm[P_RVLINAY] * abs(x[A_Y])
    scalar_update(x, P, H, -h, sig * sig * rs, work)
    # keep the covariance positive on the diagonal
    for i in range(n):
        if P[i, i] < 1e-12:
            P[i, i] = 1e-12
