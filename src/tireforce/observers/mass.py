"""The loaded mass of the car, identified online from the hub torques in traction.

The vehicle file gives the car's mass m_0 [kg]; a real car carries a payload (driver,
passengers, luggage). The physics observers scale with the mass (static loads and load
transfer, the body's x balance, the planar lateral forces), so they read the estimate
m_hat of this module (:func:`scale_slots`).

The body's x balance along the car, with the hub torques T_i [N m], the spin inertia I_w
[kg m^2], the wheel radius R [m] and the front steer angle d [rad] (S17 at small steer):

    y := sum_i cos(d_i) (T_i - I_w dω_i/dt) / R - rho c_d A u|u| / 2
       = m (a_x,m c_x + sin(d) (b / l) a_y) + c_0 =: m x + c_0

* a_x,m is the accelerometer's specific force, not the kinematic acceleration: it holds
  the road grade (g sin(grade) in a_x,m and in the tire forces alike), so the balance does
  not depend on the grade; c_x = 1 / (1 - g k_theta) takes out the body's steady pitch on
  its springs (k_theta = theta / a_x < 0 [rad / (m/s^2)], the ride model's,
  :func:`tireforce.observers.vertical_load.pitch_gradient`: under traction the body
  pitches nose up and the body-fixed accelerometer reads a_x cos(theta) - g sin(theta),
  the extra -g theta; 3.6e-3 rad / (m/s^2) on Table 4's car, a 3.5 % slope);
* sin(d) (b / l) m a_y: the front axle's steady lateral force projected on the car's x
  axis (:data:`tireforce.observers.wheel_spin.STEER_DRAG`), a mass term too;
* c_0 [N] absorbs what is constant over a manoeuvre: the rolling resistance c_rr m g and
  the accelerometer's bias b times m. So m is identified from the slope of y over x, not
  from one ratio y / x.

Every signal is low-passed by the same first-order filter (time constant
:data:`FILTER_TIME`), and dω/dt is the derivative of the low-passed spin speed: the
balance holds for the filtered signals as it does for the raw ones (a linear filter), and
the wheel-speed quantisation does not enter through a differentiation.

θ = [m, c_0] is a Kalman filter's state (a random walk: m :data:`MASS_WALK`, c_0
:data:`OFFSET_WALK`), updated by the samples the physics can use (:func:`mass_step`):

* drive: the hub torques drive the car, sum_i T_i > 0, and a sample that informs the mass
  carries a significant drive force, sum_i T_i / R > :data:`FORCE_MIN` m_0 g. Braking
  samples are not used: hub motors report their own torque only (our plants: the friction
  brakes are not in T), and a blend of regeneration and unreported friction braking reads
  as a lighter car; a driving torque has no such unreported part. Cruising samples (a_x
  about 0, y the rolling resistance, the drag's error and the accelerometer's bias times
  m) pin c_0, the traction samples then the slope m;
* the wheels roll (their speeds, less the yaw rate's r y_i, agree within :data:`SLIP_MAX`
  of the speed), the steer and the lateral
  acceleration are small (:data:`STEER_MAX`, :data:`LATERAL_MAX`), the car moves (speed
  above :data:`SPEED_MIN`), every channel the balance reads is usable (the input guard's
  mask), continuously for :data:`SETTLE_TIMES` filter time constants (a restart, a
  dropout or a rejected sample restarts the filters);
* plausibility: y lies within the band of the bounds, [m_lo x, m_hi x] + c_0 widened by
  :data:`GATE_SIGMAS` standard deviations of c_0 and of a sample's model error: a sample
  no mass within the bounds explains (an unreported brake pulse in traction, a torque the
  guard let through) is not used; nor is one whose innovation lies beyond
  :data:`GATE_SIGMAS` of its spread (theta's uncertainty and a sample's model error
  :data:`MODEL_ERROR`): an unreported brake pulse in traction reads as a heavier car.

A sample of the drive's traction, x > :data:`TRACTION_MIN`, measures m x + c_0 (H = [x, 1]);
a cruising one (smaller x) measures c_0 alone, y - m_hat x = c_0 + e (H = [0, 1], the
variance of e raised by x^2 P_mm): where x varies by little more than the accelerometer's
noise, a slope fitted through it would be attenuated towards 0 (errors in the variables)
and read as a lighter car. m still follows a cruise's c_0 through their covariance (a
traction phase before the cruise has tied them).

The prior: m_0 with the relative standard deviation :data:`PRIOR_SIGMA` and the bounds
:data:`MASS_BOUNDS` (relative to m_0), both from what a passenger car carries, not from a
simulator's payload distribution; c_0 at the file's rolling resistance c_rr m_0 g with
the spread of c_rr (:data:`tireforce.observers.wheel_spin.CRR_PRIOR_SD`) and of an
accelerometer bias (:data:`tireforce.observers.wheel_spin.CRR_AX_BIAS_SD`). A drive
without traction keeps the prior, and its sigma says so. The measurement noise is a
density (:data:`MODEL_ERROR`, :data:`MODEL_ERROR_TIME`): the information grows with the
seconds of traction, not with the sample rate.

The stage writes m_hat and its sigma, and c_0 with its sigma (:data:`MASS_FIELDS`): the
wheel-spin observer's brake deficit reads the offset of the same balance where it is
identified (observer setting ``spin_offset``,
:func:`tireforce.observers.wheel_spin.resistive_offset`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call, First
from tireforce.nrt import borrowed
from tireforce.observers.wheel_spin import offset_prior_sd
from tireforce.params.vehicle import GRAVITY
from tireforce.sensors.guard import AX, AY, DELTA_FL, OMEGA, TORQUE, U_GPS, YAW_RATE
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_REINIT = FLAG_BITS["reinitialise"]
_STAND = FLAG_BITS["standstill"]

#: Relative standard deviation of the prior mass [-]: a passenger car's payload (driver,
#: passengers, luggage) is about 75-500 kg on a curb mass of 1300-1800 kg (the gross
#: vehicle weight rating lies about 25-35 % above the curb mass), so a data sheet's mass
#: is within about +-20 % of the driven car's at 2 sigma.
PRIOR_SIGMA = 0.10
#: Bounds of the mass relative to the file's [-]: a car is not lighter than its data sheet
#: less 10 % (a curb mass quoted with a full tank and a driver) nor heavier than its gross
#: weight (about 1.4 x the curb mass).
MASS_BOUNDS = (0.90, 1.40)
#: Time constant of the common low-pass of every signal of the balance [s].
FILTER_TIME = 0.1
#: The filters must have run on usable inputs for this many time constants [-].
SETTLE_TIMES = 3.0
#: Smallest drive force sum_i T_i / R a sample that informs the mass must carry, as a
#: fraction of the file's weight [-] (0.05: a_x about 0.5 m/s^2, where the torque's share
#: of the balance dwarfs the rolling resistance's uncertainty).
FORCE_MIN = 0.05
#: Largest spread of the wheels' circumferential speeds ω_i R + r y_i (the yaw rate's
#: part taken out), relative to the speed [-]: a wheel that spins up, or one braked by a
#: torque the hub motor does not report (a stability-control pulse), rolls apart.
SLIP_MAX = 0.05
#: Smallest x [m/s^2] of a sample that informs the mass (below it: c_0 only).
TRACTION_MIN = 0.5
#: Largest front steer angle [rad] and lateral acceleration [m/s^2] of a usable sample:
#: the steer term is the steady front lateral force (no yaw acceleration), so it is only
#: that good.
STEER_MAX = 0.1
LATERAL_MAX = 4.0
#: Slowest speed of a usable sample [m/s].
SPEED_MIN = 3.0
#: One sample's model error of the balance, as a fraction of the file's weight [-], and
#: how long it stays correlated [s] (unmodelled drag of the tires in a turn, the yaw
#: acceleration's part of the front lateral force, the IMU's offset from the CG): the
#: measurement variance of a sample of length dt is (MODEL_ERROR m_0 g)^2 MODEL_ERROR_TIME
#: / dt. Chosen on the validation runs of seed 0 (4 each of sedan-mf, sedan-foreign-mf,
#: sedan-brush, randomised; the 8 with traction, against the plants' masses; the file's
#: mass is 9.1 % off on them on average): MODEL_ERROR 0.01 / 0.005 with 0.5 s gave a mean
#: |error| of 4.1 / 3.2 % (worst 8.7 / 7.6 %) and an RMS of error / sigma of 0.91 / 1.15;
#: 0.2 s or a prior sigma of 0.15 made sigma overconfident (RMS 1.1-1.7) and the worst
#: run worse. Re-chosen against an unreported-torque gate (issue 12) on validation runs
#: (sedan-mf, sedan-foreign-mf, sedan-brush of seeds 0-2 and randomised of seed 0: 40 runs),
#: by a rule fixed before the grid: the worst movement of the estimate under CAN
#: quantisation (:mod:`tireforce.report.quantisation`'s levels, 36 runs) below 0.5 % of m_0
#: RMS, the validation NRMS within 0.5 % of this design's, then the lowest mean |error|
#: against the plants' masses over the 40. MODEL_ERROR_TIME 0.5 / 1 / 2 / 4 s: worst
#: movement 0.32 / 0.35 / 0.32 / 0.35 %, mean |error| 5.81 / 5.83 / 5.98 / 6.21 % (21 runs
#: learn; the file's mass on the others). A gate on samples after a fast change of the
#: front-rear difference of the axles' mean circumferential speeds (> 2 m/s^2, an
#: unreported one-wheel brake torque) and 0.3 s settling moved it by up to 1.31 / 1.06 /
#: 0.82 / 0.59 % (worst: a sedan-brush run; the gate is itself a threshold a quantised speed
#: tips) for a mean |error| of 5.86 / 5.96 / 6.12 / 6.36 % (19 runs learn), so there is no
#: such gate.
MODEL_ERROR = 0.005
MODEL_ERROR_TIME = 0.5
#: Random walk of the mass: (fraction of m_0)^2 per second [1/s] (the payload does not
#: change while driving: 1 % in 10 minutes).
MASS_WALK = 0.01**2 / 600.0
#: Random walk of the offset c_0: (fraction of m_0 g)^2 per second [1/s] (the rolling
#: resistance with speed and temperature, the accelerometer's bias drift: 0.005 m_0 g in
#: 10 s).
OFFSET_WALK = 0.005**2 / 10.0
#: Width of the plausibility gate in standard deviations [-].
GATE_SIGMAS = 3.0

# parameters
(
    P_M0, P_SIG0, P_MLO, P_MHI, P_TAU, P_IW, P_R, P_CDA, P_BL, P_CX, P_FMIN, P_SLIP,
    P_DMAX, P_AYMAX, P_UMIN, P_SY, P_TC, P_QM, P_QC, P_C0, P_SC0, P_GATE, P_ADAPT, P_SETTLE,
    P_XMIN, P_Y,
) = range(26)  # fmt: skip
N_PARAM = P_Y + 4  # P_Y .. P_Y + 3: lateral wheel positions [m]
# state: low-passed y (without the spin inertia), x, spin speeds (4), the last sample's
# low-passed spin speeds (4), time of the last sample, settled time, filters started,
# theta (m, c_0), P (p11, p12, p22), traction samples used
S_Y, S_X, S_W, S_WP = 0, 1, 2, 6
S_T, S_SETTLED, S_STARTED = 10, 11, 12
S_M, S_C, S_P11, S_P12, S_P22, S_USED = 13, 14, 15, 16, 17, 18
N_STATE = 19
#: Layout of the ``mass`` field: the estimate [kg] and its standard deviation [kg], then
#: the identified offset c_0 of the body's x balance [N] and its standard deviation [N]
#: (read by the wheel-spin observer's brake deficit, observer setting ``spin_offset``).
MASS_FIELDS = ("mass", "mass_sigma", "offset", "offset_sigma")
N_MASS = 4


def file_mass_row(vehicle) -> np.ndarray:
    """The ``mass`` field's stand-in without the mass stage, shape (1, N_MASS).

    The file's mass with sigma 0, the offset unknown (NaN: its readers keep the file's
    resistive model).
    """
    return np.array([[float(vehicle.mass), 0.0, math.nan, math.nan]])


def pack_params(vehicle, adapt: bool = True) -> np.ndarray:
    """The mass observer's parameter array (SI units; module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        Mass, wheel inertia and radius, drag, geometry, rolling resistance.
    adapt : bool
        False: the estimate stays the file's mass with the prior's sigma (the observer off).
    """
    from tireforce.observers import vertical_load as vl  # it reads this module's slots

    p = np.zeros(N_PARAM)
    m0 = float(vehicle.mass)
    p[P_M0] = m0
    p[P_SIG0] = PRIOR_SIGMA * m0
    p[P_MLO], p[P_MHI] = MASS_BOUNDS[0] * m0, MASS_BOUNDS[1] * m0
    p[P_TAU] = FILTER_TIME
    p[P_IW], p[P_R] = vehicle.wheel_inertia, vehicle.wheel_radius
    p[P_CDA] = 0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area
    p[P_BL] = vehicle.b / (vehicle.a + vehicle.b)
    k_theta = vl.pitch_gradient(vl.pack_params(vehicle))
    p[P_CX] = 1.0 / (1.0 - GRAVITY * k_theta)
    w0 = m0 * GRAVITY
    p[P_FMIN] = FORCE_MIN * w0
    p[P_SLIP], p[P_DMAX], p[P_AYMAX], p[P_UMIN] = SLIP_MAX, STEER_MAX, LATERAL_MAX, SPEED_MIN
    p[P_SY], p[P_TC] = MODEL_ERROR * w0, MODEL_ERROR_TIME
    p[P_QM], p[P_QC] = MASS_WALK * m0**2, OFFSET_WALK * w0**2
    p[P_C0] = vehicle.rolling_resistance * w0
    p[P_SC0] = offset_prior_sd(m0)
    p[P_GATE] = GATE_SIGMAS
    p[P_ADAPT] = 1.0 if adapt else 0.0
    p[P_SETTLE] = SETTLE_TIMES * FILTER_TIME
    p[P_XMIN] = TRACTION_MIN
    p[P_Y : P_Y + 4] = vehicle.wheel_y
    return p


def new_state(p) -> np.ndarray:
    """A fresh stream: the prior, the filters not started."""
    st = np.zeros(N_STATE)
    st[S_T] = math.nan
    st[S_M], st[S_C] = p[P_M0], p[P_C0]
    st[S_P11], st[S_P22] = p[P_SIG0] ** 2, p[P_SC0] ** 2
    return st


@njit(cache=True)
def scale_slots(p, base, slots, ratio):
    """Refresh the mass-dependent parameter slots: ``p[j] = base[j] * ratio`` for j in ``slots``.

    The one implementation by which the observers read the mass estimate: each observer
    module lists the slots of its parameter array that are proportional to the mass
    (``MASS_SLOTS``) and keeps a copy of the file's values (``base``); ``ratio`` is
    m_hat / m_0 (1: exactly the file's values).
    """
    for k in range(slots.shape[0]):
        j = slots[k]
        p[j] = base[j] * ratio


@njit(cache=True)
def sprung_ratio(ratio, m0, unsprung4):
    """The sprung mass's ratio (m_hat - 4 m_us) / (m_0 - 4 m_us) for the mass ratio [-].

    The payload is sprung: the four unsprung masses ``unsprung4`` = 4 m_us [kg] stay.
    """
    return (ratio * m0 - unsprung4) / (m0 - unsprung4)


@njit(cache=True)
def _restart(st, y_raw, x_raw, omega, t):
    st[S_Y] = y_raw
    st[S_X] = x_raw
    for i in range(4):
        st[S_W + i] = omega[i]
        st[S_WP + i] = omega[i]
    st[S_T] = t
    st[S_SETTLED] = 0.0
    st[S_STARTED] = 1.0


@njit(cache=True)
def mass_step(st, p, t, flags, z, ok, has_u, has_torque, out):
    """One sample of the mass observer, in place (module docstring).

    Parameters
    ----------
    st : ndarray, shape (N_STATE,)
        :func:`new_state`.
    p : ndarray, shape (N_PARAM,)
        :func:`pack_params`.
    t : float
        Time stamp [s].
    flags : int
        The input guard's flags (``reinitialise``, ``standstill``: the filters restart).
    z, ok : ndarray, shape (N_CHANNELS,)
        The guarded sensor sample and its usable-channel mask.
    has_u, has_torque : bool
        Whether the stream carries the GPS/INS speed and the four hub torques.
    out : ndarray, shape (N_MASS,)
        m_hat [kg] and its standard deviation [kg], c_0 [N] and its standard deviation [N]
        (:data:`MASS_FIELDS`).
    """
    if p[P_ADAPT] > 0.5 and has_torque:
        _update(st, p, t, flags, z, ok, has_u)
    out[0] = st[S_M]
    out[1] = math.sqrt(max(st[S_P11], 0.0))
    out[2] = st[S_C]
    out[3] = math.sqrt(max(st[S_P22], 0.0))


@njit(cache=True)
def _update(st, p, t, flags, z, ok, has_u):
    usable = math.isfinite(t) and (flags & (_REINIT | _STAND)) == 0
    for c in (AX, AY, YAW_RATE, DELTA_FL, DELTA_FL + 1):
        usable = usable and ok[c]
    for i in range(4):
        usable = usable and ok[OMEGA + i] and ok[TORQUE + i]
    if not usable:
        st[S_STARTED] = 0.0
        return
    r = p[P_R]
    d = 0.5 * (z[DELTA_FL] + z[DELTA_FL + 1])
    wheel_speed = 0.25 * r * (z[OMEGA] + z[OMEGA + 1] + z[OMEGA + 2] + z[OMEGA + 3])
    speed = z[U_GPS] if (has_u and ok[U_GPS]) else wheel_speed
    cd = math.cos(d)
    y_raw = -p[P_CDA] * speed * abs(speed)
    drive = 0.0
    for i in range(4):
        y_raw += (cd if i < 2 else 1.0) * z[TORQUE + i] / r
        drive += z[TORQUE + i] / r
    x_raw = z[AX] * p[P_CX] + math.sin(d) * p[P_BL] * z[AY]
    omega = z[OMEGA : OMEGA + 4]
    dt = t - st[S_T] if st[S_STARTED] > 0.5 else 0.0
    if not dt > 0.0:
        _restart(st, y_raw, x_raw, omega, t)
        return
    st[S_T] = t
    a = 1.0 - math.exp(-dt / p[P_TAU])
    st[S_Y] += a * (y_raw - st[S_Y])
    st[S_X] += a * (x_raw - st[S_X])
    spin = 0.0  # sum_i cos(d_i) I_w dω_i/dt / R of the low-passed spin speeds [N]
    lo = math.inf
    hi = -math.inf
    for i in range(4):
        st[S_WP + i] = st[S_W + i]
        st[S_W + i] += a * (omega[i] - st[S_W + i])
        spin += (cd if i < 2 else 1.0) * p[P_IW] * (st[S_W + i] - st[S_WP + i]) / (dt * r)
        v_i = omega[i] * r + z[YAW_RATE] * p[P_Y + i]
        lo = min(lo, v_i)
        hi = max(hi, v_i)
    st[S_SETTLED] += dt
    # the random walk of theta
    st[S_P11] += p[P_QM] * dt
    st[S_P22] += p[P_QC] * dt
    y = st[S_Y] - spin
    x = st[S_X]
    if st[S_SETTLED] < p[P_SETTLE]:
        return
    if not (speed > p[P_UMIN] and drive > 0.0):
        return
    if hi - lo > p[P_SLIP] * speed or abs(d) > p[P_DMAX] or abs(z[AY]) > p[P_AYMAX]:
        return
    # plausibility: y within the bounds' band (c_0 and a sample's model error widen it)
    c0 = st[S_C]
    s_gate = p[P_GATE] * math.sqrt(max(st[S_P22], 0.0) + p[P_SY] ** 2)
    y_lo = min(p[P_MLO] * x, p[P_MHI] * x) + c0 - s_gate
    y_hi = max(p[P_MLO] * x, p[P_MHI] * x) + c0 + s_gate
    if y < y_lo or y > y_hi:
        return
    # consistency: the innovation within the gate of its own sample's spread (a torque
    # the motors do not report - a stability-control brake pulse - is not a heavier car)
    nu = y - (st[S_M] * x + c0)
    s_inst = x * x * st[S_P11] + 2.0 * x * st[S_P12] + st[S_P22] + p[P_SY] ** 2
    if nu * nu > p[P_GATE] ** 2 * s_inst:
        return
    traction = x > p[P_XMIN] and drive > p[P_FMIN]
    theta_update(st, x, y, p[P_SY] ** 2 * p[P_TC] / dt, traction)
    st[S_M] = min(max(st[S_M], p[P_MLO]), p[P_MHI])
    if traction:
        st[S_USED] += 1.0


@njit(cache=True)
def theta_update(st, x, y, rk, traction):
    """Kalman update of theta = [m, c_0] by y = m x + c_0 + e, var(e) = ``rk`` [N^2].

    ``traction``: H = [x, 1]; else the sample measures c_0 alone, H = [0, 1], with the
    innovation y - m_hat x - c_0 and var(e) + x^2 P_mm (module docstring). S = H P H^T +
    R, K = P H^T / S, P by the Joseph form P <- (I - K H) P (I - K H)^T + K R K^T.
    """
    p11, p12, p22 = st[S_P11], st[S_P12], st[S_P22]
    h1 = x if traction else 0.0
    if not traction:
        rk += x * x * p11
    ph1 = p11 * h1 + p12
    ph2 = p12 * h1 + p22
    s = h1 * ph1 + ph2 + rk
    k1 = ph1 / s
    k2 = ph2 / s
    nu = y - (st[S_M] * x + st[S_C])
    st[S_M] += k1 * nu
    st[S_C] += k2 * nu
    # A = I - K H = [[1 - k1 h1, -k1], [-k2 h1, 1 - k2]]
    a11, a12, a21, a22 = 1.0 - k1 * h1, -k1, -k2 * h1, 1.0 - k2
    b11 = a11 * p11 + a12 * p12  # A P
    b12 = a11 * p12 + a12 * p22
    b21 = a21 * p11 + a22 * p12
    b22 = a21 * p12 + a22 * p22
    st[S_P11] = b11 * a11 + b12 * a12 + k1 * k1 * rk
    st[S_P12] = b11 * a21 + b12 * a22 + k1 * k2 * rk
    st[S_P22] = b21 * a21 + b22 * a22 + k2 * k2 * rk


@njit(cache=True)
def mass_run(st, p, T, FLAGS, Z, OK, has_u, has_torque, OUT):
    """:func:`mass_step` over every row (the batch path: the same kernel)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    st, p, T, FLAGS = borrowed(st), borrowed(p), borrowed(T), borrowed(FLAGS)
    Z, OK, OUT = borrowed(Z), borrowed(OK), borrowed(OUT)
    for i in range(Z.shape[0]):
        mass_step(st, p, T[i, 0], FLAGS[i, 0], Z[i], OK[i], has_u, has_torque, OUT[i])


class MassStage(Stage):
    """The loaded mass as a stage (module docstring): writes ``mass`` = [m_hat, sigma] [kg]
    and [c_0, sigma] [N] (:data:`MASS_FIELDS`).

    It reads the guarded sensor sample only, so it runs before the sideslip observer and the
    force observers, which read the current sample's estimate.

    Parameters
    ----------
    vehicle : VehicleParams
    adapt : bool
        False: the file's mass with the prior's sigma on every sample.
    """

    name = "mass"
    reads = ("z", "ok", "t", "flags")
    writes = {"mass": (N_MASS, float)}

    def __init__(self, vehicle, adapt: bool = True) -> None:
        self.vehicle = vehicle
        self.p = pack_params(vehicle, adapt)
        self.initial = {}
        self.has_u = False
        self.has_torque = False
        self.reset()

    def reset(self) -> None:
        """A new stream: the prior."""
        self.st = new_state(self.p)

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(mass_step, (self.st, self.p, First(s["t"]), First(s["flags"]), s["z"],
                                s["ok"], self.has_u, self.has_torque, s["mass"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        mass_run(self.st, self.p, S["t"], S["flags"], S["z"], S["ok"], self.has_u,
                 self.has_torque, S["mass"])  # fmt: skip


__all__ = [
    "MASS_BOUNDS",
    "MASS_FIELDS",
    "MassStage",
    "N_MASS",
    "PRIOR_SIGMA",
    "mass_run",
    "mass_step",
    "file_mass_row",
    "new_state",
    "pack_params",
    "scale_slots",
    "sprung_ratio",
]
