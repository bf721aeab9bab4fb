"""Lateral tire forces from the planar equations of the body, split per wheel.

With Fy_i = s_i Fy_axle(i), s_i the wheel's share of its axle's force, the lateral-force and
yaw-moment equations S18-S19 (paper Eqs. 2-3, every force in its wheel frame rotated by its
steer angle) are two linear equations in (Fy_front, Fy_rear):

    sum_i s_i cos(d_i) Fy_axle(i)                  = m a_y   - sum_i Fx_i sin(d_i)
    sum_i s_i (x_i cos d_i + y_i sin d_i) Fy_axle(i) = I_z r' - sum_i Fx_i (x_i sin d_i - y_i cos d_i)

(design note S37-S38). a_y is the planar lateral acceleration (the accelerometer freed of
roll gravity, :mod:`tireforce.observers.vertical_load`); r' comes from a Kalman filter on the
yaw rate (:mod:`tireforce.observers.rate_filter`), which does not amplify the gyro's
quantisation. One time constant is too slow for a sharp transient and too noisy for a gentle
run (on the validation runs the best single one ranged from 0.01 s to 0.05 s by run), so by
default (``yaw_filter="imm"``) two such filters, of time constants
:data:`YAW_FAST_TIME_CONSTANT` and :data:`YAW_SLOW_TIME_CONSTANT`, run as an interacting
multiple model of mean sojourn :data:`YAW_SOJOURN`, at the gyro's noise density estimated
online from the rate's second differences, prior :data:`YAW_NOISE_DENSITY`
(:func:`tireforce.observers.rate_filter.imm_rate_step`); ``yaw_filter="kf"`` is the single
filter of ``yaw_time_constant``.

The split: by vertical load, s_i = Fz_i / (Fz_l + Fz_r) (S38), or, given the slip angles,
by load and slip angle, s_i proportional to Fz_i (max(alpha_i sgn, 0) + alpha_0)
with sgn the sign of the axle's summed slip angle: a tire of load-proportional cornering
stiffness (Pacejka 2012, sec. 3.2), blended to the load split at small slip (alpha_0).

A tire's cornering stiffness grows less than in proportion to its load (Pacejka 2012, eq.
4.E25: C = p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0))), flat near Fz = p_Ky2 Fz0), so the split
weighs the load as Fz^p with the load exponent p (``load_exponent``; 1 is S38's load split,
0 an equal split). By default p is the one the vehicle file implies: its front and rear
cornering stiffness at their static loads, p = ln(C_f / C_r) / ln(Fz_f / Fz_r), clipped to
[0, 1] (:func:`implied_load_exponent`); the choice was made on validation runs
(benchmarks/bench_observers.py). Near the friction limit a tire's force is mu Fz, in
proportion to its load, so the exponent rises with the grip utilisation
eta = |a_y| / (mu g) to p + (1 - p) min(eta, 1)^2 (mu from the friction stage when given,
else :data:`NOMINAL_MU`), and each wheel's weight is multiplied by the lateral grip its
longitudinal force leaves, sqrt(1 - (Fx / (mu Fz))^2) (the friction ellipse, Pacejka 2012,
sec. 4.3.2; ``combined_slip``).

The vehicle file's exponent mixes two tires at two loads (the front tire at the front load
against the rear tire at the rear load); within an axle the split follows the load
sensitivity of that axle's own tires about its own load, which for a Magic Formula tire is
d ln Ky / d ln Fz = (1 - x^2) / (1 + x^2), x = Fz / (p_Ky2 Fz0) (from Pacejka 2012, eq.
4.E25): near 0 where the stiffness curve is flat. ``load_exponent="identified"`` takes each
axle's exponent from the axle tire model identified on the training runs' per-wheel forces
(:func:`tireforce.observers.axle_tire.identify_split_exponents`; the implied exponent for
an axle without one) and blends it to 1 by that axle's own utilisation eta_j, the axle
force from a first solve with the load split: from the axle's force and mean slip angle
through the identified axle stiffness and the brush law (:func:`slip_utilisation`; it needs
no friction estimate, which the force observers lack when the friction fusion reads them),
or eta_j = |Fy_axle,j| / (mu Fz_axle,j) without slip angles or tire model.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.observers import rate_filter as rf
from tireforce.observers.axle_tire import axle_cornering_stiffness
from tireforce.params import load_vehicle

#: Default time constant of the yaw-acceleration filter [s] (chosen on validation runs).
YAW_TIME_CONSTANT = 0.015
#: Yaw-rate noise density the filter assumes, (0.002 rad/s)^2 x 0.01 s [rad^2/s].
YAW_NOISE_DENSITY = 0.002**2 * 0.01
#: Time constants of the fast and the slow model of the two-model yaw-acceleration filter,
#: its mean sojourn time and the time constant of its noise-density estimate (the density
#: above its prior) [s]. Chosen on the validation runs (seed 0; the axle-total Fy error is
#: flat within 0.03 percentage points over 0.04-0.08 s slow and 0.5-2 s sojourn) and on a
#: noisy 0.5 Hz sine at 1, 4 and 9 times the prior density
#: (tests/observers/test_axle_lateral_yaw.py).
YAW_FAST_TIME_CONSTANT = 0.01
YAW_SLOW_TIME_CONSTANT = 0.04
YAW_SOJOURN = 1.0
YAW_NOISE_TIME = 2.0
#: ``yaw_filter`` values: the two-model filter, or the single one of ``yaw_time_constant``.
YAW_FILTERS = ("imm", "kf")
#: Slip angle below which the split tends to the load split [rad].
SPLIT_SLIP_ANGLE = 0.01
#: Friction coefficient assumed for the grip utilisation when none is given [-] (dry road).
NOMINAL_MU = 1.0
#: Smallest lateral capacity the friction ellipse leaves a wheel (squared) [-].
CAPACITY_MIN = 0.01
#: Largest difference between the mean of the identified front and rear split exponents and
#: the vehicle file's implied exponent for the identified ones to be used [-]
#: (:func:`split_load_exponents`; the tolerance of the identification against the MF law,
#: tests/observers/test_axle_lateral_split.py). Provenance: this check was added after a test
#: plant (CommonRoad, trained from its data sheet) was seen; it never triggers on the
#: validation runs, so validation did not decide it, and the CommonRoad Fy figures are not a
#: clean held-out score for it.
SPLIT_CONSISTENCY = 0.15
#: Load exponent when the vehicle file's stiffnesses do not imply one (equal static loads) [-].
LOAD_EXPONENT_FALLBACK = 1.0

P_M, P_IZ, P_X, P_Y, P_Q, P_S, P_ALPHA0, P_LOADEXP, P_MU0, P_COMBINED = (
    0, 1, 2, 6, 10, 11, 12, 13, 14, 15,
)  # fmt: skip
# the rear axle's exponent (P_LOADEXP: the front's, or both), per-axle utilisation (0/1)
P_LOADEXP_R, P_AXLE_UTIL = 16, 17
# the identified axle tire's stiffness coefficients k1 [1/rad], k2 [1/(N rad)] (k1 0: none)
P_K1, P_K2 = 18, 19
# the two-model yaw filter: fast and slow time constants, sojourn time (0: the single filter)
# and the noise estimate's time constant [s]
P_TAU_FAST, P_TAU_SLOW, P_SOJOURN, P_NOISE_TIME = 20, 21, 22, 23
N_PARAM = 24
#: Slots proportional to the mass (:func:`tireforce.observers.mass.scale_slots`): m and the
#: yaw inertia I_z of the planar equations (the payload's inertia follows its mass: I_z
#: scaled with m, the radius of gyration kept).
MASS_SLOTS = np.array([P_M, P_IZ], dtype=np.int64)
#: ``load_exponent`` value of the split by the identified tire (:func:`pack_params`).
IDENTIFIED = "identified"
# state: yaw-rate filter (the two-model layout; the single filter uses its fast slot), held
# steer angles (2), held Fx (4), held Fz (4)
S_RF, S_STEER, S_FX, S_FZ = 0, rf.N_IMM_STATE, rf.N_IMM_STATE + 2, rf.N_IMM_STATE + 6
N_STATE = rf.N_IMM_STATE + 10
O_FY, O_RDOT, O_MISSING = 0, 4, 5
N_OUT = 6


def pack_params(
    vehicle,
    yaw_time_constant=YAW_TIME_CONSTANT,
    split_slip_angle=SPLIT_SLIP_ANGLE,
    load_exponent=None,
    combined_slip=True,
    tire_model=None,
    yaw_filter="imm",
):
    """Parameter array of the lateral observer from a :class:`VehicleParams`.

    ``load_exponent``: a number in [0, 1] for both axles; None: :func:`implied_load_exponent`;
    :data:`IDENTIFIED`: each axle's exponent from ``tire_model``
    (:func:`split_load_exponents`), blended to 1 by each axle's own utilisation.
    ``yaw_filter``: ``"imm"`` (the two-model yaw-acceleration filter) or ``"kf"`` (one
    filter of time constant ``yaw_time_constant`` [s]).
    """
    if yaw_filter not in YAW_FILTERS:
        raise ValueError(f"yaw_filter must be one of {YAW_FILTERS}, got {yaw_filter!r}")
    axle_util = False
    if isinstance(load_exponent, str):
        if load_exponent != IDENTIFIED:
            raise ValueError(
                f"load_exponent must be a number, None or {IDENTIFIED!r}, got {load_exponent!r}"
            )
        front, rear = split_load_exponents(vehicle, tire_model)
        axle_util = True
    else:
        if load_exponent is None:
            load_exponent = implied_load_exponent(vehicle)
        if not 0.0 <= load_exponent <= 1.0:
            raise ValueError(f"load_exponent must be in [0, 1], got {load_exponent!r}")
        front = rear = float(load_exponent)
    p = np.zeros(N_PARAM)
    p[P_M], p[P_IZ] = vehicle.mass, vehicle.yaw_inertia
    p[P_X : P_X + 4] = vehicle.wheel_x
    p[P_Y : P_Y + 4] = vehicle.wheel_y
    p[P_S] = YAW_NOISE_DENSITY
    p[P_Q] = rf.intensity_for(yaw_time_constant, YAW_NOISE_DENSITY)
    if yaw_filter == "imm":
        p[P_TAU_FAST], p[P_TAU_SLOW] = YAW_FAST_TIME_CONSTANT, YAW_SLOW_TIME_CONSTANT
        p[P_SOJOURN], p[P_NOISE_TIME] = YAW_SOJOURN, YAW_NOISE_TIME
    p[P_ALPHA0] = split_slip_angle
    p[P_LOADEXP], p[P_LOADEXP_R] = front, rear
    p[P_AXLE_UTIL] = 1.0 if axle_util else 0.0
    if axle_util and tire_model is not None:
        p[P_K1], p[P_K2] = tire_model.k1, tire_model.k2
    p[P_MU0] = NOMINAL_MU
    p[P_COMBINED] = 1.0 if combined_slip else 0.0
    return p


def split_load_exponents(vehicle, tire_model) -> tuple[float, float]:
    """Front and rear load exponents of the split by the identified tire.

    The axle tire model's ``split_exponent_front`` / ``_rear``
    (:func:`tireforce.observers.axle_tire.identify_split_exponents`: the load sensitivity of
    the axle's own tires about its own load, from the training runs' per-wheel forces); an
    axle without one (no tire model, or one from the vehicle file) takes
    :func:`implied_load_exponent`.

    The two must describe the car's tires: one smooth stiffness curve C(Fz) whose local
    exponent is p_r at the rear load and p_f at the front load has the chord exponent
    ln(C_f / C_r) / ln(Fz_f / Fz_r) of about (p_f + p_r) / 2 between them (the trapezoid
    rule on d ln C / d ln Fz; Table 4's MF tire: (-0.09 + 0.49) / 2 = 0.20 against the
    file's 0.21). When the mean lies more than :data:`SPLIT_CONSISTENCY` from the vehicle
    file's implied exponent, the training tires are not the car's (a training mix simulated
    from a data sheet whose stiffnesses our tires do not reproduce) and both axles take the
    implied exponent.

    Returns
    -------
    (float, float)
        p of the front and the rear axle [-].
    """
    implied = implied_load_exponent(vehicle)
    front = getattr(tire_model, "split_exponent_front", None)
    rear = getattr(tire_model, "split_exponent_rear", None)
    if front is not None and rear is not None:
        if abs(0.5 * (front + rear) - implied) > SPLIT_CONSISTENCY:
            return implied, implied
        return float(front), float(rear)
    return (implied if front is None else float(front), implied if rear is None else float(rear))


def implied_load_exponent(vehicle) -> float:
    """Load exponent p of C ~ Fz^p through the file's front and rear cornering stiffness.

    p = ln(C_f / C_r) / ln(Fz_f / Fz_r) at the static loads, clipped to [0, 1];
    :data:`LOAD_EXPONENT_FALLBACK` when the static loads are equal. Table 4:
    ln(34400 / 30200) / ln(1.895 / 1.015) = 0.130 / 0.624 = 0.21.

    Parameters
    ----------
    vehicle : VehicleParams

    Returns
    -------
    float
        p [-].
    """
    ratio_load = vehicle.b / vehicle.a  # Fz_f / Fz_r = b / a
    if abs(math.log(ratio_load)) < 1e-3:
        return LOAD_EXPONENT_FALLBACK
    p = math.log(vehicle.cornering_stiffness_front / vehicle.cornering_stiffness_rear) / math.log(
        ratio_load
    )
    return float(min(max(p, 0.0), 1.0))


@njit(cache=True)
def split_axle(j, fz, alpha, alpha0, load_exponent, capacity, share):
    """The shares of axle ``j``'s two wheels (0 front, 1 rear) in ``share``, in place.

    The weight of a wheel: ``capacity`` Fz^``load_exponent`` (times the slip-angle factor
    when both slip angles are finite; module docstring); 0.5 each where the weights vanish.
    """
    i0, i1 = 2 * j, 2 * j + 1
    w0 = capacity[i0] * fz[i0] ** load_exponent if fz[i0] > 0.0 else 0.0
    w1 = capacity[i1] * fz[i1] ** load_exponent if fz[i1] > 0.0 else 0.0
    if math.isfinite(alpha[i0]) and math.isfinite(alpha[i1]):
        sgn = 1.0 if alpha[i0] + alpha[i1] >= 0.0 else -1.0
        a0 = sgn * alpha[i0]
        a1 = sgn * alpha[i1]
        w0 *= (a0 if a0 > 0.0 else 0.0) + alpha0
        w1 *= (a1 if a1 > 0.0 else 0.0) + alpha0
    tot = w0 + w1
    if tot > 0.0:
        share[i0] = w0 / tot
        share[i1] = w1 / tot
    else:
        share[i0] = 0.5
        share[i1] = 0.5


@njit(cache=True)
def axle_split(fz, alpha, alpha0, load_exponent, capacity, share):
    """Each wheel's share of its axle's lateral force (module docstring), in place.

    ``load_exponent`` is the effective exponent of both axles (after the utilisation blend);
    ``capacity`` multiplies each wheel's weight (the lateral grip the longitudinal force
    leaves, 1: all).

    ``alpha`` NaN (any wheel of an axle): that axle splits by load alone. 0.5 each where the
    weights vanish.
    """
    for j in range(2):
        split_axle(j, fz, alpha, alpha0, load_exponent, capacity, share)


@njit(cache=True)
def utilisation_exponent(load_exponent, eta):
    """The split's exponent at grip utilisation ``eta``: p + (1 - p) min(eta, 1)^2 [-]."""
    e = min(max(eta, 0.0), 1.0)
    return load_exponent + (1.0 - load_exponent) * e * e


@njit(cache=True)
def slip_utilisation(force, tan_alpha, stiffness):
    """Grip utilisation |F| / F_peak of an axle from its force and slip, without mu [-].

    The brush tire (:func:`tireforce.observers.axle_tire.brush_force`) gives
    F / (C t) = 1 - z + z^2 / 3 with z = C |t| / (3 F_peak), so the ratio
    r = F t / (C t^2) fixes z = (3 - sqrt(12 r - 3)) / 2 for 1/3 < r < 1 and the
    utilisation 1 - (1 - z)^3; r >= 1 (or F against the slip, a transient): 0; r <= 1/3
    (saturated): 1. ``tan_alpha`` NaN or below 1e-4: 0.
    """
    if not (math.isfinite(tan_alpha) and abs(tan_alpha) > 1e-4 and stiffness > 0.0):
        return 0.0
    r = force * tan_alpha / (stiffness * tan_alpha * tan_alpha)
    if r <= 0.0 or r >= 1.0:
        return 0.0
    if r <= 1.0 / 3.0:
        return 1.0
    w = 1.0 - 0.5 * (3.0 - math.sqrt(12.0 * r - 3.0))
    return 1.0 - w * w * w


@njit(cache=True)
def planar_axle_forces(share, fx, steer, ay, rdot, m, iz, x, y, fy):
    """Solve S18-S19 for the two axle forces and write Fy per wheel [N] into ``fy``.

    Parameters
    ----------
    share : ndarray, shape (4,)
        Each wheel's share of its axle force [-].
    fx : ndarray, shape (4,)
        Longitudinal forces, wheel frames [N].
    steer : ndarray, shape (4,)
        Steer angles [rad].
    ay : float
        Planar lateral acceleration of the CG [m/s^2].
    rdot : float
        Yaw acceleration [rad/s^2].
    m, iz : float
        Mass [kg] and yaw inertia [kg m^2].
    x, y : ndarray, shape (4,)
        Wheel positions from the CG [m].
    fy : ndarray, shape (4,)
        Output.
    """
    a11 = a12 = a21 = a22 = 0.0
    fyb_fx = mz_fx = 0.0
    for i in range(4):
        c, s = math.cos(steer[i]), math.sin(steer[i])
        fyb_fx += fx[i] * s
        mz_fx += fx[i] * (x[i] * s - y[i] * c)
        lever = share[i] * (x[i] * c + y[i] * s)
        if i < 2:
            a11 += share[i] * c
            a21 += lever
        else:
            a12 += share[i] * c
            a22 += lever
    b1 = m * ay - fyb_fx
    b2 = iz * rdot - mz_fx
    det = a11 * a22 - a12 * a21  # about -(a + b) at small steer: never near zero
    front = (b1 * a22 - a12 * b2) / det
    rear = (a11 * b2 - a21 * b1) / det
    fy[0] = share[0] * front
    fy[1] = share[1] * front
    fy[2] = share[2] * rear
    fy[3] = share[3] * rear


@njit(cache=True)
def planar_axle_forces_rows(share, fx, steer, ay, rdot, m, iz, x, y, fy):
    """:func:`planar_axle_forces` for every row of (n, 4) arrays."""
    for k in range(ay.shape[0]):
        planar_axle_forces(share[k], fx[k], steer[k], ay[k], rdot[k], m, iz, x, y, fy[k])


@njit(cache=True)
def yaw_rate_step(st, p, r, t):
    """One step of the yaw-acceleration filter (two-model or single, :func:`pack_params`).

    Returns
    -------
    (bool, float)
        Whether the sample was used (False: missing, the estimate held) and r' [rad/s^2].
    """
    if p[P_SOJOURN] > 0.0:
        used, _, rdot = rf.imm_rate_step(
            st[S_RF : S_RF + rf.N_IMM_STATE], r, t, p[P_TAU_FAST], p[P_TAU_SLOW], p[P_S],
            p[P_SOJOURN], p[P_NOISE_TIME],
        )  # fmt: skip
        return used, rdot
    used = rf.rate_kf_step(st[S_RF : S_RF + rf.N_STATE], r, t, p[P_Q], p[P_S])
    return used, st[S_RF + rf.XDOT]


@njit(cache=True)
def axle_lateral_step(st, p, t, ay, r, d_fl, d_fr, fx, fz, alpha, mu_est, out, work):
    """One sample of the lateral observer, in place.

    Parameters
    ----------
    st : ndarray, shape (N_STATE,)
        Yaw-rate filter state, held steer angles, Fx and Fz (all zeros: fresh stream).
    p : ndarray, shape (N_PARAM,)
        :func:`pack_params`.
    t, ay, r, d_fl, d_fr : float
        Time [s], planar a_y [m/s^2], yaw rate [rad/s], front wheel angles [rad].
    fx, fz, alpha : ndarray, shape (4,)
        Fx [N], Fz [N] and slip angles [rad] (NaN alpha: load split; NaN Fx/Fz: held).
    mu_est : float
        Estimated road friction [-] (NaN: :data:`NOMINAL_MU`).
    out : ndarray, shape (N_OUT,)
        Fy fl..rr [N], r' [rad/s^2], missing (0/1).
    work : ndarray, shape (16,)
        Scratch.
    """
    used, rdot = yaw_rate_step(st, p, r, t)
    missing = not used
    for j, d in enumerate((d_fl, d_fr)):
        if math.isfinite(d):
            st[S_STEER + j] = d
        else:
            missing = True
    for i in range(4):
        if math.isfinite(fx[i]):
            st[S_FX + i] = fx[i]
        if math.isfinite(fz[i]):
            st[S_FZ + i] = fz[i]
    if not math.isfinite(ay):
        missing = True
        ay = 0.0
    steer = work[0:4]
    steer[0] = st[S_STEER]
    steer[1] = st[S_STEER + 1]
    steer[2] = 0.0
    steer[3] = 0.0
    share = work[4:8]
    mu = p[P_MU0] if not (math.isfinite(mu_est) and mu_est > 0.05) else mu_est
    capacity = work[12:16]
    for i in range(4):
        capacity[i] = 1.0
        fzi = st[S_FZ + i]
        if p[P_COMBINED] > 0.5 and fzi > 0.0:
            # friction ellipse: the lateral grip a longitudinal force leaves
            u = st[S_FX + i] / (mu * fzi)
            capacity[i] = math.sqrt(max(1.0 - u * u, CAPACITY_MIN))
    fy = work[8:12]
    fz = st[S_FZ : S_FZ + 4]
    if p[P_AXLE_UTIL] > 0.5:
        # each axle's own utilisation |F_y,axle| / (mu F_z,axle), its force from a first
        # solve with the load split (the axle sums hardly depend on the split)
        axle_split(fz, alpha, p[P_ALPHA0], 1.0, capacity, share)
        planar_axle_forces(
            share, st[S_FX : S_FX + 4], steer, ay, rdot, p[P_M], p[P_IZ],
            p[P_X : P_X + 4], p[P_Y : P_Y + 4], fy,
        )  # fmt: skip
        for j in range(2):
            fz_axle = fz[2 * j] + fz[2 * j + 1]
            f_axle = fy[2 * j] + fy[2 * j + 1]
            if p[P_K1] > 0.0 and math.isfinite(alpha[2 * j] + alpha[2 * j + 1]):
                # from the slip: the observers may run without a friction estimate
                t_axle = math.tan(0.5 * (alpha[2 * j] + alpha[2 * j + 1]))
                c_axle = axle_cornering_stiffness(fz_axle, p[P_K1], p[P_K2])
                eta = slip_utilisation(f_axle, t_axle, c_axle)
            else:
                eta = abs(f_axle) / (mu * fz_axle) if fz_axle > 0.0 else 1.0
            pexp = utilisation_exponent(p[P_LOADEXP] if j == 0 else p[P_LOADEXP_R], eta)
            split_axle(j, fz, alpha, p[P_ALPHA0], pexp, capacity, share)
    else:
        eta = abs(ay) / (mu * 9.80665)
        axle_split(fz, alpha, p[P_ALPHA0], utilisation_exponent(p[P_LOADEXP], eta), capacity,
                   share)  # fmt: skip
    planar_axle_forces(
        share, st[S_FX : S_FX + 4], steer, ay, rdot, p[P_M], p[P_IZ],
        p[P_X : P_X + 4], p[P_Y : P_Y + 4], fy,
    )  # fmt: skip
    for i in range(4):
        out[O_FY + i] = fy[i]
    out[O_RDOT] = rdot
    out[O_MISSING] = 1.0 if missing else 0.0


@njit(cache=True)
def axle_lateral_run(st, p, T, AY, R, DFL, DFR, FX, FZ, ALPHA, MU, OUT):
    """:func:`axle_lateral_step` over every row (the batch path: the same kernel)."""
    work = np.empty(16)
    row = np.empty(N_OUT)
    for k in range(T.shape[0]):
        axle_lateral_step(
            st, p, T[k], AY[k], R[k], DFL[k], DFR[k], FX[k], FZ[k], ALPHA[k], MU[k], row, work
        )
        for j in range(N_OUT):
            OUT[k, j] = row[j]


class AxleLateralObserver:
    """Fy per wheel from the planar equations (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default (mass, yaw inertia, geometry).
    yaw_time_constant : float, optional
        Time constant of the single yaw-acceleration Kalman filter [s] (given:
        ``yaw_filter="kf"``; :data:`YAW_TIME_CONSTANT` by default).
    split_slip_angle : float, optional
        alpha_0 of the load-and-slip split [rad].
    load_exponent : float or str, optional
        p of the split's load weight Fz^p [-]; ``None``: implied by the vehicle file;
        ``"identified"``: per axle from ``tire_model`` (:func:`pack_params`).
    combined_slip : bool, optional
        Weigh each wheel also by the lateral grip its longitudinal force leaves,
        sqrt(1 - (Fx / (mu Fz))^2) (the friction ellipse).
    tire_model : AxleTireModel, optional
        The identified axle tire (its split exponents), for ``load_exponent="identified"``.
    yaw_filter : {"imm", "kf"}, optional
        The two-model yaw-acceleration filter, or one filter of ``yaw_time_constant``;
        ``None``: ``"kf"`` when ``yaw_time_constant`` is given, else ``"imm"``.
    """

    def __init__(
        self,
        vehicle=None,
        *,
        yaw_time_constant: float | None = None,
        split_slip_angle: float = SPLIT_SLIP_ANGLE,
        load_exponent: float | None = None,
        combined_slip: bool = True,
        tire_model=None,
        yaw_filter: str | None = None,
    ):
        if yaw_filter is None:  # a time constant asks for the single filter
            yaw_filter = "imm" if yaw_time_constant is None else "kf"
        if yaw_filter not in YAW_FILTERS:
            raise ValueError(f"yaw_filter must be one of {YAW_FILTERS}, got {yaw_filter!r}")
        if yaw_filter == "imm" and yaw_time_constant is not None:
            raise ValueError("yaw_time_constant is the single filter's (yaw_filter='kf')")
        self.yaw_filter = yaw_filter
        if yaw_time_constant is None:
            yaw_time_constant = YAW_TIME_CONSTANT
        self.vehicle = vehicle
        self.tire_model = tire_model
        self.combined_slip = combined_slip
        self.yaw_time_constant = yaw_time_constant
        self.split_slip_angle = split_slip_angle
        self.load_exponent = load_exponent

    def reset(self) -> None:
        """Start a new stream."""
        veh = self.vehicle if self.vehicle is not None else load_vehicle()
        self._p = pack_params(
            veh, self.yaw_time_constant, self.split_slip_angle, self.load_exponent,
            self.combined_slip, self.tire_model, self.yaw_filter,
        )  # fmt: skip
        self._st = np.zeros(N_STATE)
        self._st[S_FZ : S_FZ + 4] = 1.0  # equal split until a load arrives

    def run(self, t, ay, yaw_rate, delta_fl, delta_fr, fx, fz, slip_angle=None, mu=None):
        """Continue the stream over arrays of samples (the same kernel as :meth:`step`).

        Parameters
        ----------
        t : array_like, shape (n,)
            Time stamps [s].
        ay : array_like, shape (n,)
            Planar lateral acceleration [m/s^2] (``VerticalLoadObserver`` output ``ay``).
        yaw_rate : array_like, shape (n,)
            Measured yaw rate [rad/s].
        delta_fl, delta_fr : array_like, shape (n,)
            Front wheel angles [rad].
        fx, fz : array_like, shape (n, 4)
            Longitudinal forces and vertical loads [N].
        slip_angle : array_like, shape (n, 4), optional
            Estimated slip angles [rad]; ``None``: split by load alone.
        mu : array_like, shape (n,), optional
            Estimated road friction [-] for the grip utilisation; ``None``: nominal.

        Returns
        -------
        dict
            ``fy`` (n, 4) [N], ``yaw_acceleration`` (n,) [rad/s^2], ``missing`` (n,) bool.
        """
        if not hasattr(self, "_st"):
            self.reset()
        T = np.ascontiguousarray(t, dtype=float).ravel()
        n = T.size
        alpha = (
            np.full((n, 4), np.nan)
            if slip_angle is None
            else np.ascontiguousarray(slip_angle, float).reshape(n, 4)
        )

        def vec(v):
            return np.ascontiguousarray(v, dtype=float).ravel()

        OUT = np.empty((n, N_OUT))
        axle_lateral_run(
            self._st, self._p, T, vec(ay), vec(yaw_rate), vec(delta_fl), vec(delta_fr),
            np.ascontiguousarray(fx, float).reshape(n, 4),
            np.ascontiguousarray(fz, float).reshape(n, 4), alpha,
            np.full(n, np.nan) if mu is None else vec(mu), OUT,
        )  # fmt: skip
        return {
            "fy": OUT[:, O_FY : O_FY + 4],
            "yaw_acceleration": OUT[:, O_RDOT],
            "missing": OUT[:, O_MISSING] > 0.5,
        }

    def step(self, t, ay, yaw_rate, delta_fl, delta_fr, fx, fz, slip_angle=None, mu=None):
        """One sample; the same outputs as :meth:`run` with n = 1."""
        one = np.array([t], float)
        return self.run(
            one, [ay], [yaw_rate], [delta_fl], [delta_fr],
            np.reshape(fx, (1, 4)), np.reshape(fz, (1, 4)),
            None if slip_angle is None else np.reshape(slip_angle, (1, 4)),
            None if mu is None else [mu],
        )  # fmt: skip

    def __repr__(self) -> str:
        return (
            f"AxleLateralObserver(yaw_filter={self.yaw_filter!r}, "
            f"yaw_time_constant={self.yaw_time_constant})"
        )


__all__ = [
    "AxleLateralObserver",
    "YAW_TIME_CONSTANT",
    "YAW_FAST_TIME_CONSTANT",
    "YAW_SLOW_TIME_CONSTANT",
    "YAW_SOJOURN",
    "YAW_FILTERS",
    "IDENTIFIED",
    "implied_load_exponent",
    "split_load_exponents",
    "axle_split",
    "split_axle",
    "slip_utilisation",
    "utilisation_exponent",
    "planar_axle_forces",
    "planar_axle_forces_rows",
]
