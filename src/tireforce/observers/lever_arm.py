"""The IMU's lever arm: the accelerometer is not at the CG.

An accelerometer at ``rho = (x, y, z)`` from the CG (ISO 8855 body axes: x forward, y left,
z up) measures the specific force at that point of the rigid body (Titterton & Weston,
*Strapdown Inertial Navigation Technology*, 2nd ed. 2004, eq. 3.37: ``f_P = f_CG +
w_dot x rho + w x (w x rho)``). With the yaw rate r and the yaw acceleration r_dot, and
neglecting the roll and pitch rates (not measured; the z offset enters only through them,
so it is not compensated), its planar components are::

    a_x,imu = a_x,cg - r_dot y - r^2 x                                         (L1)
    a_y,imu = a_y,cg + r_dot x - r^2 y                                         (L2)

:func:`cg_accelerations` inverts L1/L2 (the one implementation of the relation).

**Where the offset comes from** (``EstimatorConfig.imu_lever_arm``):

* ``"none"``: no compensation (the accelerometer taken as at the CG);
* ``"file"``: the vehicle file's ``imu_x``, ``imu_y`` [m] (documented default 0: at the CG);
* ``"identified"``: x and y identified online, the file's values the prior mean.

**Identification.** The longitudinal channel carries both offsets against references the
wheels give: with the sideslip observer's u (pinned by the wheel speeds) and v, L1 reads
``a_x,imu - (u' - v r) = -x r^2 - y r_dot + b`` (b: the accelerometer's bias plus the
misalignment's share of gravity, slowly varying). Every term goes through the same
first-order low-pass LP of time constant ``tau`` (the regression is linear, so the relation
holds for the filtered signals), and the derivatives come out of the filter itself without
differencing: LP(u') = (u - LP(u)) / tau, LP(r_dot) = (r - LP(r)) / tau. A three-state Kalman
filter on theta = (x, y, b) (random walks) takes one scalar update per sample::

    z = LP(a_x,imu) - (u - LP(u)) / tau + LP(v r),   H = (-LP(r^2), -(r - LP(r)) / tau, 1)

with variance (sigma_e^2 + LP(sigma_v^2 r^2)) tau / dt (the filtered samples are correlated
over tau, so 50, 100 and 200 Hz count the same information; sigma_v = max(u sigma_beta,
:data:`SIGMA_V`): the error of the sideslip observer's v, from its own sideslip sigma,
entering through v r). The estimate is clamped to a plausible band (:data:`X_BAND`,
:data:`Y_BAND`), is updated only above ``min_speed`` and is frozen ``hold`` seconds after
every row the input guard flags (a channel it rejects, a restart, standstill): a NaN burst
or a spike does not reach it.

**Only y is identified** (x's prior sigma :data:`PRIOR_SIGMA_X` is 0: x stays at the vehicle
file's value). y enters through r_dot, which yaw transients make large; x only through
r^2, which is small on ordinary runs (a few hundredths of a m/s^2 for x = 0.4 m), and
the reference u' carries the wheel radius's error on a car the file does not describe
exactly, whose share of u' correlates with r^2 (cornering drag slows the car). The lateral channel
(a_y,imu - (v' + u r) = x r_dot - y r^2 + roll's gravity + b) carries x with the true v but
not with the observer's v, which the same accelerometer drives, so it is not used either.
``python -m benchmarks.lever_arm`` measures x from the longitudinal channel with the
observer's and with the true u and v (``results/lever_arm.json``).

x as a slow augmented state of the sideslip EKF (its a_y taken as a_y,imu - r_dot x in the
kinematic integration, the planar axle forces and the steady-state pseudo-measurement, so
that the axle tire model and the yaw dynamics inform it; issue 13) was tried and is not
used: it takes up the axle model's own errors in transients and saturated phases (also
through the bias b_ay it is correlated with; the vehicle's true mass, yaw inertia and axle
distances in the file did not remove them) as an offset, so with the IMU at the CG and with
an ideal IMU alike it settled far from the true x, at the band on limit manoeuvres, with a
sigma much smaller than its error (figures in the lead's record of issue 13; no mode kept).

The yaw acceleration of the compensation comes from a rate filter on the gyro
(:func:`tireforce.observers.rate_filter.rate_kf_step`, time constant
:data:`RATE_TIME_CONSTANT`, the smallest error against the true r_dot among 0.02-0.2 s on
``sedan-mf`` validation runs). With the file's position the stage runs before the sideslip
observer (every observer reads the CG's accelerations); identifying, after it (it reads
the observer's u and v), so the sideslip observer reads the raw accelerometer.

All kernels are numba ``njit(cache=True)`` functions on preallocated arrays; ``step`` and
``run`` of :class:`LeverArmStage` call the same per-sample kernel (batch == step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call, First
from tireforce.observers import rate_filter as rf
from tireforce.observers.stage import N_SIDESLIP, S_SBETA, S_U, S_V
from tireforce.sensors.guard import AX, AY, YAW_RATE
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_REINIT = FLAG_BITS["reinitialise"]
_STAND = FLAG_BITS["standstill"]

#: Modes of :attr:`tireforce.config.EstimatorConfig.imu_lever_arm`.
LEVER_ARM_MODES = ("none", "file", "identified")
#: Plausible band of the identified offsets [m]: an IMU in a passenger car's cabin or tunnel
#: lies within about a metre of the CG lengthwise and half a metre sideways.
X_BAND = 1.0
Y_BAND = 0.5
#: Prior standard deviations of x, y [m] and of the bias b [m/s^2]. x's is 0: x is not
#: identified (see the module docstring: measured unobservable from these references), it
#: stays at the vehicle file's value.
PRIOR_SIGMA_X = 0.0
PRIOR_SIGMA_Y = 0.2
PRIOR_SIGMA_B = 0.1
#: Random-walk intensities: y drifts by 0.02 m in 100 s [m^2/s] (x by as much when its prior
#: sigma is not 0), b by 0.03 m/s^2 in 10 s [m^2/s^5] (a bias that moves with temperature
#: and the misalignment's gravity share).
Q_XY = 0.02**2 / 100.0
Q_B = 0.03**2 / 10.0
#: Time constant of the regression's low-pass [s].
LOWPASS_TIME = 0.5
#: Error of the wheel-speed reference u' [m/s^2] and the least error of the observer's v
#: [m/s] (its own u sigma_beta when larger).
SIGMA_E = 0.05
SIGMA_V = 0.05
#: No update below this speed [m/s] nor within ``HOLD`` seconds of a flagged row.
MIN_SPEED = 5.0
HOLD = 2.0
#: Rate filter of the gyro for r_dot [s], and the gyro's noise density [rad^2/s].
RATE_TIME_CONSTANT = 0.03
GYRO_NOISE_DENSITY = 0.003**2 * 0.01

# parameters
P_MODE, P_X0, P_Y0, P_SX, P_SY, P_SB, P_QXY, P_QB = range(8)
P_TAU, P_SE, P_SV, P_UMIN, P_HOLD, P_XB, P_YB, P_QR, P_SR = range(8, 17)
N_PARAMS = 17
MODE_NONE, MODE_FILE, MODE_IDENTIFIED = 0.0, 1.0, 2.0
# state: theta (3), P (9), low-passes a_x, u, r, r^2, v r, (sigma_v r)^2 (6), lp started
# at, last t, last flagged t, rate filter
S_TH = 0
S_P = 3
S_LP = 12
L_AX, L_U, L_R, L_R2, L_VR, L_VAR = range(6)
N_LP = 6
S_LP_T0 = S_LP + N_LP
S_T = S_LP_T0 + 1
S_FLAG_T = S_T + 1
S_RF = S_FLAG_T + 1
N_STATE = S_RF + rf.N_STATE
#: Layout of the ``lever_arm`` field: the offsets used [m], their sigmas [m], r_dot [rad/s^2]
#: (all 0 in mode ``none``).
LEVER_ARM_FIELDS = ("imu_x", "imu_y", "imu_x_sigma", "imu_y_sigma", "yaw_acceleration")
N_FIELDS = len(LEVER_ARM_FIELDS)


@njit(cache=True)
def cg_accelerations(ax_imu, ay_imu, r, r_dot, x, y):
    """Planar accelerations at the CG from an accelerometer at (x, y) [m] (inverse of L1/L2).

    Parameters
    ----------
    ax_imu, ay_imu : float
        Accelerometer reading [m/s^2].
    r, r_dot : float
        Yaw rate [rad/s] and yaw acceleration [rad/s^2].
    x, y : float
        IMU position from the CG, forward and left [m].

    Returns
    -------
    (float, float)
        a_x,cg = a_x,imu + r_dot y + r^2 x, a_y,cg = a_y,imu - r_dot x + r^2 y [m/s^2].
    """
    r2 = r * r
    return ax_imu + r_dot * y + r2 * x, ay_imu - r_dot * x + r2 * y


@njit(cache=True)
def initialise(st, prm):
    """A new stream: theta at the prior (the file's offsets, bias 0), filters not started."""
    st[:] = 0.0
    st[S_TH] = prm[P_X0]
    st[S_TH + 1] = prm[P_Y0]
    st[S_P + 0] = prm[P_SX] ** 2
    st[S_P + 4] = prm[P_SY] ** 2
    st[S_P + 8] = prm[P_SB] ** 2
    st[S_LP_T0] = math.nan
    st[S_T] = math.nan
    st[S_FLAG_T] = math.nan


@njit(cache=True)
def _kf_update(st, h0, h1, h2, y, r, prm):
    """Scalar update of theta with H = (h0, h1, h2) (P symmetrised), then the band."""
    P = st[S_P : S_P + 9].reshape((3, 3))
    ph0 = P[0, 0] * h0 + P[0, 1] * h1 + P[0, 2] * h2
    ph1 = P[1, 0] * h0 + P[1, 1] * h1 + P[1, 2] * h2
    ph2 = P[2, 0] * h0 + P[2, 1] * h1 + P[2, 2] * h2
    s = r + h0 * ph0 + h1 * ph1 + h2 * ph2
    if not s > 0:
        return
    st[S_TH] += ph0 * y / s
    st[S_TH + 1] += ph1 * y / s
    st[S_TH + 2] += ph2 * y / s
    P[0, 0] -= ph0 * ph0 / s
    P[0, 1] -= ph0 * ph1 / s
    P[0, 2] -= ph0 * ph2 / s
    P[1, 1] -= ph1 * ph1 / s
    P[1, 2] -= ph1 * ph2 / s
    P[2, 2] -= ph2 * ph2 / s
    P[1, 0], P[2, 0], P[2, 1] = P[0, 1], P[0, 2], P[1, 2]
    for i in range(3):
        if P[i, i] < 0.0:
            P[i, i] = 0.0
    st[S_TH] = min(max(st[S_TH], -prm[P_XB]), prm[P_XB])
    st[S_TH + 1] = min(max(st[S_TH + 1], -prm[P_YB]), prm[P_YB])


@njit(cache=True)
def lever_arm_kernel(z, ok, t, flags, u, v, sbeta, prm, st, out):
    """One guarded sample: identify (mode ``identified``) and compensate z[AX], z[AY] in place.

    Parameters
    ----------
    z : ndarray, shape (N_CHANNELS,)
        Sensor sample; its accelerometer axes become the CG's (where the guard accepts them
        and the yaw rate is usable).
    ok : ndarray of bool
        The guard's usable-channel mask.
    t : float
        Time stamp [s].
    flags : int
        The guard's flag bits.
    u, v : float
        The sideslip observer's speed and lateral velocity of this sample [m/s].
    sbeta : float
        Its sideslip's sigma [rad] (v's error is about u sbeta).
    prm : ndarray, shape (N_PARAMS,)
    st : ndarray, shape (N_STATE,)
    out : ndarray, shape (N_FIELDS,)
    """
    mode = prm[P_MODE]
    if mode == MODE_NONE:  # the accelerometer taken as at the CG: nothing to do
        for k in range(out.shape[0]):
            out[k] = 0.0
        return
    r = z[YAW_RATE] if ok[YAW_RATE] else math.nan
    if flags & _REINIT:
        st[S_RF + rf.STARTED] = 0.0
        st[S_LP_T0] = math.nan
    rf.rate_kf_step(st[S_RF : S_RF + rf.N_STATE], r, t, prm[P_QR], prm[P_SR])
    r_dot = st[S_RF + rf.XDOT] if st[S_RF + rf.STARTED] > 0.5 else 0.0
    flagged = (
        (flags & (_REINIT | _STAND)) != 0
        or not (ok[AX] and ok[YAW_RATE])
        or not (math.isfinite(u) and math.isfinite(v) and math.isfinite(sbeta))
        or not math.isfinite(t)
    )
    var_v = (max(prm[P_SV], u * sbeta) * r) ** 2
    if flagged and math.isfinite(t):
        st[S_FLAG_T] = t
    if mode == MODE_IDENTIFIED and math.isfinite(t):
        dt = t - st[S_T] if math.isfinite(st[S_T]) else math.nan
        lp = st[S_LP : S_LP + N_LP]
        if flagged:  # the low-passes restart after the flagged rows
            st[S_LP_T0] = math.nan
        elif not (dt > 0.0) or dt > rf.DT_MAX or not math.isfinite(st[S_LP_T0]):
            lp[L_AX], lp[L_U], lp[L_R] = z[AX], u, r  # (re)start from this sample
            lp[L_R2], lp[L_VR], lp[L_VAR] = r * r, v * r, var_v
            st[S_LP_T0] = t
        else:
            tau = prm[P_TAU]
            # the bias (and x, y, slowly) drift
            if prm[P_SX] > 0.0:
                st[S_P + 0] += prm[P_QXY] * dt
            st[S_P + 4] += prm[P_QXY] * dt
            st[S_P + 8] += prm[P_QB] * dt
            a = 1.0 - math.exp(-dt / tau)
            lp[L_AX] += a * (z[AX] - lp[L_AX])
            lp[L_U] += a * (u - lp[L_U])
            lp[L_R] += a * (r - lp[L_R])
            lp[L_R2] += a * (r * r - lp[L_R2])
            lp[L_VR] += a * (v * r - lp[L_VR])
            lp[L_VAR] += a * (var_v - lp[L_VAR])
            settled = t - st[S_LP_T0] >= 3.0 * tau
            clear = not (t - st[S_FLAG_T] < prm[P_HOLD])  # NaN (never flagged): clear
            if settled and clear and u >= prm[P_UMIN]:
                h0 = -lp[L_R2]
                h1 = -(r - lp[L_R]) / tau
                y = lp[L_AX] - (u - lp[L_U]) / tau + lp[L_VR]
                y -= h0 * st[S_TH] + h1 * st[S_TH + 1] + st[S_TH + 2]
                var = (prm[P_SE] ** 2 + lp[L_VAR]) * max(1.0, tau / dt)
                _kf_update(st, h0, h1, 1.0, y, var, prm)
        st[S_T] = t
    x = st[S_TH] if mode != MODE_NONE else 0.0
    yoff = st[S_TH + 1] if mode != MODE_NONE else 0.0
    if mode != MODE_NONE and math.isfinite(r):
        ax_cg, ay_cg = cg_accelerations(z[AX], z[AY], r, r_dot, x, yoff)
        if ok[AX]:
            z[AX] = ax_cg
        if ok[AY]:
            z[AY] = ay_cg
    out[0] = x
    out[1] = yoff
    out[2] = math.sqrt(st[S_P + 0]) if mode == MODE_IDENTIFIED else 0.0
    out[3] = math.sqrt(st[S_P + 4]) if mode == MODE_IDENTIFIED else 0.0
    out[4] = r_dot


@njit(cache=True)
def lever_arm_run_kernel(Z, OK, T, FLAGS, SS, prm, st, OUT):
    """:func:`lever_arm_kernel` over every row (``SS``: the sideslip field)."""
    for i in range(Z.shape[0]):
        lever_arm_kernel(Z[i], OK[i], T[i, 0], FLAGS[i, 0], SS[i, S_U], SS[i, S_V],
                         SS[i, S_SBETA], prm, st, OUT[i])  # fmt: skip


def parameter_array(vehicle, mode: str, prior_sigma_x: float = PRIOR_SIGMA_X) -> np.ndarray:
    """Parameters of :func:`lever_arm_kernel` for ``mode`` (:data:`LEVER_ARM_MODES`).

    ``prior_sigma_x`` [m] > 0 identifies x too (``benchmarks/lever_arm.py`` measures it).
    """
    if mode not in LEVER_ARM_MODES:
        raise ValueError(f"imu_lever_arm must be one of {LEVER_ARM_MODES}, got {mode!r}")
    p = np.zeros(N_PARAMS)
    p[P_MODE] = float(LEVER_ARM_MODES.index(mode))
    x0, y0 = float(vehicle.imu_x), float(vehicle.imu_y)
    p[P_X0] = min(max(x0, -X_BAND), X_BAND) if mode == "identified" else x0
    p[P_Y0] = min(max(y0, -Y_BAND), Y_BAND) if mode == "identified" else y0
    if not prior_sigma_x >= 0:
        raise ValueError(f"prior_sigma_x must be >= 0 [m], got {prior_sigma_x!r}")
    p[P_SX], p[P_SY], p[P_SB] = float(prior_sigma_x), PRIOR_SIGMA_Y, PRIOR_SIGMA_B
    p[P_QXY], p[P_QB] = Q_XY, Q_B
    p[P_TAU], p[P_SE], p[P_SV] = LOWPASS_TIME, SIGMA_E, SIGMA_V
    p[P_UMIN], p[P_HOLD] = MIN_SPEED, HOLD
    p[P_XB], p[P_YB] = X_BAND, Y_BAND
    p[P_QR] = rf.intensity_for(RATE_TIME_CONSTANT, GYRO_NOISE_DENSITY)
    p[P_SR] = GYRO_NOISE_DENSITY
    return p


class LeverArmStage(Stage):
    """The accelerometer moved to the CG (module docstring).

    Reads the guarded sample and, to identify the position, the sideslip state (u, v; the
    stage then runs after the sideslip observer, else before it), rewrites ``z``'s accelerometer
    axes in place as the CG's, so every later stage (the force observers, the friction
    sources) reads the CG's accelerations, and writes ``lever_arm``
    (:data:`LEVER_ARM_FIELDS`).

    Parameters
    ----------
    vehicle : VehicleParams
        ``imu_x``, ``imu_y``: the file's IMU position (mode ``file``) or the prior mean
        (mode ``identified``) [m].
    mode : {"none", "file", "identified"}
    """

    name = "lever_arm"
    reads = ("z", "ok", "t", "flags", "sideslip")
    writes = {"lever_arm": (N_FIELDS, float)}

    def __init__(self, vehicle, mode: str = "identified") -> None:
        self.vehicle = vehicle
        self.mode = mode
        self.prm = parameter_array(vehicle, mode)
        if mode != "identified":  # a fixed position needs no sideslip state: it can run first
            self.reads = ("z", "ok", "t", "flags")
        self._no_state = np.full(N_SIDESLIP, math.nan)
        self.reset()

    def reset(self) -> None:
        """A new stream: the offsets at their prior."""
        self.st = np.zeros(N_STATE)
        initialise(self.st, self.prm)

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        ss = s["sideslip"] if "sideslip" in self.reads else self._no_state
        return Call(lever_arm_kernel, (s["z"], s["ok"], First(s["t"]), First(s["flags"]),
                                       First(ss[S_U:]), First(ss[S_V:]),
                                       First(ss[S_SBETA:]), self.prm, self.st,
                                       s["lever_arm"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        if "sideslip" in self.reads:
            ss = np.ascontiguousarray(S["sideslip"])
        else:
            ss = np.broadcast_to(self._no_state, (len(S["z"]), N_SIDESLIP))
        lever_arm_run_kernel(S["z"], S["ok"], S["t"], S["flags"], ss, self.prm, self.st,
                             S["lever_arm"])  # fmt: skip


__all__ = [
    "LEVER_ARM_FIELDS",
    "LEVER_ARM_MODES",
    "LeverArmStage",
    "cg_accelerations",
    "lever_arm_kernel",
    "parameter_array",
]
