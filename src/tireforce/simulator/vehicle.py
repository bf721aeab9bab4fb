"""Multi-body vehicle model: planar body, roll/pitch/heave of the sprung mass, four spinning
wheels with relaxed Magic Formula tires; compiled with numba and integrated by fixed-step RK4.

Coordinates and signs follow ISO 8855: x forward, y left, z up; roll ``phi`` positive with the
left side up, pitch ``theta`` positive nose down, yaw ``psi`` counter-clockwise.

State vector (named indices below)::

    X, Y, PSI           position of the CG in the road plane [m], yaw angle [rad]
    U, V, R             longitudinal / lateral velocity in the yaw frame [m/s], yaw rate [rad/s]
    PHI, PHI_D          sprung-mass roll angle [rad] and rate [rad/s]
    THETA, THETA_D      sprung-mass pitch angle [rad] and rate [rad/s]
    Z, Z_D              sprung-mass heave from equilibrium [m] and rate [m/s]
    OMEGA + i           wheel spin speeds [rad/s], i in fl, fr, rl, rr
    KAPPA + i           relaxed (transient) slip ratios [-]
    TAN_ALPHA + i       tangent of the relaxed slip angles [-]
    DELTA               road-wheel steer angle at the steering rack (actuator output) [rad]
    DIST                distance travelled by the CG [m]
    AX_LAG, AY_LAG      planar accelerations through a 10 ms lag [m/s^2] (see below)

Equations (``derivatives``):

* planar body, total mass m: ``m (du/dt - v r) = sum Fx_b - F_drag``,
  ``m (dv/dt + u r) = sum Fy_b``, ``Iz dr/dt = sum (x_i Fy_b,i - y_i Fx_b,i)``, with the wheel
  forces rotated by the steer angles into the body frame and
  ``F_drag = rho/2 cD A u |u|``.
* sprung mass on four spring/damper corners with anti-roll bars; corner compression
  ``d_i = -z + x_i theta - y_i phi``; ``ms d2z/dt2 = sum F_s,i``;
  ``Ixx d2phi/dt2 = ms a_y h_phi + ms g h_phi sin(phi) + sum y_i F_s,i`` (about the roll axis,
  ``h_phi`` = CG height above it); ``Iyy d2theta/dt2 = -ms a_x h_s + ms g h_s sin(theta) -
  sum x_i F_s,i`` (pitch about the ground, no anti-dive geometry).
* vertical loads ``Fz_i = Fz_static,i + F_s,i + geometric + unsprung`` where the lateral load
  transfer through the roll centres and the inertia of the unsprung masses use the
  accelerations through a first-order lag of ``tau_lag`` = 10 ms (the compliance of tires and
  bushings), which also breaks the algebraic loop load -> force -> acceleration -> load.
* wheels: ``Iw domega/dt = T_motor - T_brake tanh(omega/2) - f_r Fz R tanh(omega/2) - R Fx``.
* tire slip relaxation (Pacejka 2012 eq. 7.10): ``sigma_k dk'/dt + |vx| k' = R omega - vx``,
  ``sigma_a d(tan a')/dt + |vx| tan a' = -vy`` in the wheel frame; the Magic Formula
  (:mod:`tireforce.simulator.tire`) is evaluated at the relaxed slips.
* steering actuator: ``d delta/dt = (delta_cmd - delta) / tau_steer`` and Ackermann geometry
  to the two front wheels.

Omitted (documented gaps): unsprung-mass vertical DOFs (the tire is rigid vertically), camber,
aligning moment, roll/pitch effects on the planar equations (the lateral shift of the sprung CG).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.params.vehicle import GRAVITY, VehicleParams
from tireforce.simulator.tire import TireParams, tire_forces

# --- state indices ---------------------------------------------------------------------
X, Y, PSI, U, V, R, PHI, PHI_D, THETA, THETA_D, Z, Z_D = range(12)
OMEGA = 12
KAPPA = 16
TAN_ALPHA = 20
DELTA = 24
DIST = 25
AX_LAG = 26
AY_LAG = 27
N_STATE = 28

# --- auxiliary outputs of one right-hand-side call -------------------------------------
AUX_FX = 0  # 0..3  wheel-frame longitudinal force [N]
AUX_FY = 4  # 4..7  wheel-frame lateral force [N]
AUX_FZ = 8  # 8..11 vertical load [N]
AUX_MU = 12  # 12..15 road friction under each wheel [-]
AUX_DELTA_FL = 16
AUX_DELTA_FR = 17
AUX_AX = 18  # planar acceleration du/dt - v r [m/s^2]
AUX_AY = 19  # planar acceleration dv/dt + u r [m/s^2]
AUX_ZDD = 20  # heave acceleration [m/s^2]
AUX_VX = 21  # 21..24 wheel-centre velocity along the wheel [m/s]
AUX_VY = 25  # 25..28 across the wheel [m/s]
AUX_DRAG = 29  # aerodynamic drag force [N]
N_AUX = 30

# --- control vector (held over one step) -----------------------------------------------
C_DELTA = 0  # steer command [rad]
C_TM = 1  # 1..4 motor torque [N m]
C_TB = 5  # 5..8 brake torque magnitude [N m]
N_CTRL = 9

# --- packed parameters -------------------------------------------------------------------
(
    P_M,
    P_IZ,
    P_A,
    P_B,
    P_TF,
    P_TR,
    P_RW,
    P_MS,
    P_MUS,
    P_IXX,
    P_IYY,
    P_IW,
    P_KF,
    P_KR,
    P_CF,
    P_CR,
    P_ARBF,
    P_ARBR,
    P_HPHI,
    P_HS,
    P_HRCF,
    P_HRCR,
    P_CDA,
    P_FRR,
    P_SIGK,
    P_SIGA,
    P_TAU_STEER,
    P_TAU_LAG,
    P_LKYF,
    P_LKYR,
    P_ACK,
    P_G,
) = range(32)
N_PARAM = 32

TAU_STEER = 0.05
"""Steering actuator time constant [s] (electric power steering bandwidth ~3 Hz)."""
TAU_LAG = 0.01
"""Lag of the accelerations used by the geometric/unsprung load transfer [s]."""
ACKERMANN = 1.0
"""Fraction of Ackermann steering geometry (1 = exact Ackermann condition)."""


def pack_params(vehicle: VehicleParams, tire: TireParams) -> np.ndarray:
    """Pack vehicle and tire parameters into the float array the kernel reads.

    Parameters
    ----------
    vehicle : VehicleParams
        Vehicle parameters [SI].
    tire : TireParams
        Tuned tire (relaxation lengths [m], stiffness scalings [-]).

    Returns
    -------
    ndarray, shape (N_PARAM,)
    """
    p = np.zeros(N_PARAM)
    m = vehicle.mass
    mus = vehicle.unsprung_mass
    ms = m - 4 * mus
    if ms <= 0.3 * m:
        raise ValueError("unsprung_mass is too large for the vehicle mass")
    hs = (m * vehicle.cg_height - 4 * mus * vehicle.wheel_radius) / ms
    l = vehicle.wheelbase
    h_ra = vehicle.roll_centre_height_front + (
        vehicle.roll_centre_height_rear - vehicle.roll_centre_height_front
    ) * (vehicle.a / l)
    h_phi = hs - h_ra
    p[P_M] = m
    p[P_IZ] = vehicle.yaw_inertia
    p[P_A] = vehicle.a
    p[P_B] = vehicle.b
    p[P_TF] = vehicle.track_front
    p[P_TR] = vehicle.track_rear
    p[P_RW] = vehicle.wheel_radius
    p[P_MS] = ms
    p[P_MUS] = mus
    p[P_IXX] = vehicle.roll_inertia + ms * h_phi**2  # parallel axes: CG -> roll axis
    p[P_IYY] = vehicle.pitch_inertia + ms * hs**2  # CG -> ground
    p[P_IW] = vehicle.wheel_inertia
    p[P_KF] = vehicle.spring_rate_front
    p[P_KR] = vehicle.spring_rate_rear
    p[P_CF] = vehicle.damper_rate_front
    p[P_CR] = vehicle.damper_rate_rear
    p[P_ARBF] = vehicle.anti_roll_front
    p[P_ARBR] = vehicle.anti_roll_rear
    p[P_HPHI] = h_phi
    p[P_HS] = hs
    p[P_HRCF] = vehicle.roll_centre_height_front
    p[P_HRCR] = vehicle.roll_centre_height_rear
    p[P_CDA] = 0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area
    p[P_FRR] = vehicle.rolling_resistance
    p[P_SIGK] = tire.sigma_kappa
    p[P_SIGA] = tire.sigma_alpha
    p[P_TAU_STEER] = TAU_STEER
    p[P_TAU_LAG] = TAU_LAG
    p[P_LKYF] = tire.lambda_ky_front
    p[P_LKYR] = tire.lambda_ky_rear
    p[P_ACK] = ACKERMANN
    p[P_G] = GRAVITY
    return p


@njit(cache=True, error_model="numpy")
def road_friction(s, starts, mu_side, patch):
    """Friction at travelled distance ``s`` on one side of the road.

    ``mu(s) = mu_0 + sum_j (mu_j - mu_{j-1}) clip((s - start_j) / patch + 1/2, 0, 1)``: piecewise
    constant segments, blended over one contact-patch length ``patch`` [m] at each change.
    """
    mu = mu_side[0]
    for j in range(1, starts.shape[0]):
        w = (s - starts[j]) / patch + 0.5
        if w <= 0.0:
            break
        if w > 1.0:
            w = 1.0
        mu += (mu_side[j] - mu_side[j - 1]) * w
    return mu


@njit(cache=True, error_model="numpy")
def ackermann_angles(delta, l, track, fraction):
    """Left and right road-wheel angles [rad] for a rack angle ``delta`` [rad]."""
    td = math.tan(delta)
    d_l = math.atan(l * td / (l - 0.5 * track * td))
    d_r = math.atan(l * td / (l + 0.5 * track * td))
    return delta + fraction * (d_l - delta), delta + fraction * (d_r - delta)


@njit(cache=True, error_model="numpy")
def derivatives(x, ctrl, p, tp, road_s, road_mu_l, road_mu_r, dx, aux, work):
    """Right-hand side ``dx = f(x, ctrl, params)`` of the vehicle model (see module docstring).

    Parameters
    ----------
    x : ndarray, shape (N_STATE,)
        State.
    ctrl : ndarray, shape (N_CTRL,)
        Steer command [rad], motor torques [N m], brake torque magnitudes [N m].
    p, tp : ndarray
        Packed vehicle and tire parameters.
    road_s, road_mu_l, road_mu_r : ndarray
        Road segment starts [m] and friction on the left / right track [-].
    dx : ndarray, shape (N_STATE,)
        Output: time derivative of the state.
    aux : ndarray, shape (N_AUX,)
        Output: forces, loads, friction and accelerations.
    work : ndarray, shape (8,)
        Scratch space (suspension forces and loads), so the call allocates nothing.
    """
    m = p[P_M]
    a = p[P_A]
    b = p[P_B]
    l = a + b
    tf = p[P_TF]
    tr = p[P_TR]
    rw = p[P_RW]
    ms = p[P_MS]
    mus = p[P_MUS]
    g = p[P_G]
    u = x[U]
    v = x[V]
    r = x[R]
    phi = x[PHI]
    theta = x[THETA]
    # steering (Ackermann)
    d_fl, d_fr = ackermann_angles(x[DELTA], l, tf, p[P_ACK])
    aux[AUX_DELTA_FL] = d_fl
    aux[AUX_DELTA_FR] = d_fr
    # wheel geometry
    xw = (a, a, -b, -b)
    yw = (0.5 * tf, -0.5 * tf, 0.5 * tr, -0.5 * tr)
    steer = (d_fl, d_fr, 0.0, 0.0)
    # suspension corner forces on the sprung mass (upwards positive)
    fs = work[0:4]
    for i in range(4):
        k = p[P_KF] if i < 2 else p[P_KR]
        c = p[P_CF] if i < 2 else p[P_CR]
        d = -x[Z] + xw[i] * theta - yw[i] * phi
        dd = -x[Z_D] + xw[i] * x[THETA_D] - yw[i] * x[PHI_D]
        fs[i] = k * d + c * dd
    # anti-roll bars: roll moment -K phi as a force pair across each axle (axle roll = phi,
    # the unsprung masses do not roll)
    fs[0] -= p[P_ARBF] / tf * phi
    fs[1] += p[P_ARBF] / tf * phi
    fs[2] -= p[P_ARBR] / tr * phi
    fs[3] += p[P_ARBR] / tr * phi
    # vertical loads: static + elastic + roll-centre (geometric) + unsprung inertia
    axl = x[AX_LAG]
    ayl = x[AY_LAG]
    fz_sf = m * g * b / (2.0 * l)
    fz_sr = m * g * a / (2.0 * l)
    dlat_f = (ms * b / l * p[P_HRCF] + 2.0 * mus * rw) * ayl / tf
    dlat_r = (ms * a / l * p[P_HRCR] + 2.0 * mus * rw) * ayl / tr
    dlong = 2.0 * mus * rw * axl / l
    fz = work[4:8]
    fz[0] = fz_sf + fs[0] - dlat_f - dlong
    fz[1] = fz_sf + fs[1] + dlat_f - dlong
    fz[2] = fz_sr + fs[2] - dlat_r + dlong
    fz[3] = fz_sr + fs[3] + dlat_r + dlong
    # tires and wheels
    sum_fx = 0.0
    sum_fy = 0.0
    sum_mz = 0.0
    s_cg = x[DIST]
    for i in range(4):
        fzi = fz[i] if fz[i] > 0.0 else 0.0
        c = math.cos(steer[i])
        s = math.sin(steer[i])
        vxb = u - r * yw[i]
        vyb = v + r * xw[i]
        vxw = vxb * c + vyb * s
        vyw = -vxb * s + vyb * c
        if i % 2 == 0:
            mu_i = road_friction(s_cg + xw[i], road_s, road_mu_l, 0.15)
        else:
            mu_i = road_friction(s_cg + xw[i], road_s, road_mu_r, 0.15)
        kap = x[KAPPA + i]
        ta = x[TAN_ALPHA + i]
        lam = p[P_LKYF] if i < 2 else p[P_LKYR]
        fx, fy = tire_forces(kap, math.atan(ta), fzi, mu_i, tp, lam)
        fxb = fx * c - fy * s
        fyb = fx * s + fy * c
        sum_fx += fxb
        sum_fy += fyb
        sum_mz += xw[i] * fyb - yw[i] * fxb
        omega = x[OMEGA + i]
        avx = abs(vxw)
        dx[KAPPA + i] = (rw * omega - vxw - avx * kap) / p[P_SIGK]
        dx[TAN_ALPHA + i] = (-vyw - avx * ta) / p[P_SIGA]
        spin = math.tanh(omega / 2.0)
        t_brake = ctrl[C_TB + i] * spin
        t_roll = p[P_FRR] * fzi * rw * spin
        dx[OMEGA + i] = (ctrl[C_TM + i] - t_brake - t_roll - rw * fx) / p[P_IW]
        aux[AUX_FX + i] = fx
        aux[AUX_FY + i] = fy
        aux[AUX_FZ + i] = fzi
        aux[AUX_MU + i] = mu_i
        aux[AUX_VX + i] = vxw
        aux[AUX_VY + i] = vyw
    drag = p[P_CDA] * u * abs(u)
    ax_p = (sum_fx - drag) / m
    ay_p = sum_fy / m
    aux[AUX_AX] = ax_p
    aux[AUX_AY] = ay_p
    aux[AUX_DRAG] = drag
    cpsi = math.cos(x[PSI])
    spsi = math.sin(x[PSI])
    dx[X] = u * cpsi - v * spsi
    dx[Y] = u * spsi + v * cpsi
    dx[PSI] = r
    dx[U] = ax_p + v * r
    dx[V] = ay_p - u * r
    dx[R] = sum_mz / p[P_IZ]
    # sprung mass
    f_heave = fs[0] + fs[1] + fs[2] + fs[3]
    m_roll = 0.0
    m_pitch = 0.0
    for i in range(4):
        m_roll += yw[i] * fs[i]
        m_pitch -= xw[i] * fs[i]
    dx[Z] = x[Z_D]
    dx[Z_D] = f_heave / ms
    aux[AUX_ZDD] = dx[Z_D]
    dx[PHI] = x[PHI_D]
    dx[PHI_D] = (ms * ay_p * p[P_HPHI] + ms * g * p[P_HPHI] * math.sin(phi) + m_roll) / p[P_IXX]
    dx[THETA] = x[THETA_D]
    dx[THETA_D] = (-ms * ax_p * p[P_HS] + ms * g * p[P_HS] * math.sin(theta) + m_pitch) / p[P_IYY]
    dx[DELTA] = (ctrl[C_DELTA] - x[DELTA]) / p[P_TAU_STEER]
    dx[DIST] = math.sqrt(u * u + v * v)
    dx[AX_LAG] = (ax_p - axl) / p[P_TAU_LAG]
    dx[AY_LAG] = (ay_p - ayl) / p[P_TAU_LAG]


def initial_state(vehicle: VehicleParams, speed: float, *, y0: float = 0.0) -> np.ndarray:
    """Straight-ahead equilibrium at ``speed`` [m/s]: free-rolling wheels, no slip."""
    x = np.zeros(N_STATE)
    x[U] = speed
    x[Y] = y0
    x[OMEGA : OMEGA + 4] = speed / vehicle.wheel_radius
    return x
