"""Causal fault detectors of the input guard: one numba kernel per sample.

The plausibility guard (:mod:`tireforce.sensors.guard`) checks each channel alone. The
detectors here compare channels with their own recent past and with each other, per
sample and causally, and exclude what they find (``ok[i] = False``: the conditioning
stage then treats the channel as missing and bridges it). Every exclusion also raises
``implausible_input`` so that ``valid`` is false on those rows.

Detectors (all windows and time constants in seconds; flag bits of
:data:`tireforce.types.FLAG_BITS`):

``time_gap`` + ``reinitialise``
    The nominal sample time is estimated causally (an EMA of the accepted intervals);
    an interval longer than ``gap_cycles`` nominal cycles, or one that is not
    positive (duplicate / backward stamp), flags the row. ``reinitialise`` tells the
    downstream stages to start their filters again from this sample; the rows of the
    next ``gap_settle`` seconds keep ``time_gap``.
``spike``
    Innovation gating: an alpha-beta (level + trend) predictor per channel (a_x, a_y,
    yaw rate, wheel speeds); a sample whose innovation exceeds ``gate`` times the
    running innovation std is rejected, unless the channels that see the same motion
    jump with it in the same sample (:func:`_corroborated`: a braking onset moves a_x
    and the wheel speeds together, a steer input the yaw rate and a_y, by one motion's
    size, :func:`_lateral_consistent`; a spike is one channel's). A rejection that lasts
    longer than ``spike_max``, or consecutive rejections that move together, are taken
    as a genuine step and the predictor re-locks (the yaw rate's and a_y's on the slope
    of their last two readings, once the last three lie on a line: a steep yaw or lateral
    ramp is no step of the level, and a spike among the rejected readings is not taken
    into the slope, :func:`_smooth_three`). The yaw rate's predictor is faster
    (``tau_level_yaw``): a slower one lags a lane change's yaw acceleration by several
    gyro noise stds. The lateral pair's predictors take the steer's linear single-track
    response as their input (:func:`_steer_feedthrough`: a_y by C_f / m, the yaw
    acceleration by a C_f / I_z times the relaxed change of the road-wheel angle, scaled
    by the share a_y has lately shown), and a_y's gate is at least twice its steer
    response of the sample (``ay_steer_gate``); the pair corroborates no other channel by
    default (``lateral_corroboration``). A yaw-rate jump that a_y does not follow (a_y
    moves by u dr with a real one) meets a tighter gate (:func:`_yaw_gate`). A wheel that slips beyond the linear
    range of its force-slip curve (``slip_active``, held ``slip_hold``) swings in an ABS or
    traction-control cycle by far more than its noise: its gate is then at least its
    physical one-sample swing (:func:`_wheel_gate_floor`), its variance does not learn
    the swing, and its jumps corroborate no other channel's. One wheel corroborates a_x,
    and a_x one wheel, when both jumps are one tire force's change
    (:func:`_tire_link`: a_x's at most the linear force-slip response to the wheel's
    slip change; the wheel's may lead by a sample): a stability control brakes one wheel.
    The innovation variance learns innovations clipped to ``sigma_clip`` stds.
``stale_input`` (stuck channel)
    The probability p that a sample repeats the previous value exactly is learnt from
    the channel itself (an EMA of the repeat indicator: high for a quantised, quiet
    signal, ~0 for a noisy float). Where the channel's noise is resolved by its LSB (its
    innovation std above ``stuck_resolved`` times its smallest change seen), a run of k
    repeats is stuck when p^k < ``stuck_pfa``. A quiet signal under a coarse LSB (an
    accelerometer of ~0.004 m/s^2 noise on a 0.035 m/s^2 CAN LSB) repeats in runs of
    seconds, and its repeats say nothing: a run is then stuck only while a physical
    reference moves by more than the channel's LSB plus the reference's noise
    (:func:`_stuck_references`: a_x against the wheels' mean rim acceleration, a_y
    against u r, the yaw rate against a_y / u and the rear wheel-speed difference over
    the track, a wheel speed against the mean of the others); a stuck value while the
    truth stands still is harmless and cannot be told. The fixed ``stuck_max`` is kept
    only for a channel none of whose references is available (no usable wheels for
    a_x, no yaw rate or speed for a_y, ...). Exact zeros of wheel speeds are not stuck
    (standstill).
``wheel_speed_fault``
    Each wheel speed is compared with the speed its centre has along its own heading
    (S21: the yaw rate times the wheel's lateral offset, the cos and sin of its steer
    angle; the unmeasured lateral velocity widens the band of a steered wheel by
    ``sideslip_max`` |u sin(delta)|) from the GPS speed ``u`` when present, else from the
    median of the CG speeds the four imply. Slip within the band (``wheel_rel``, beyond
    the peak of a tire's force-slip curve) is real slip. A wheel outside the band is a
    locked or spinning wheel only when the dynamics allow it: a lock needs braking
    (filtered a_x below ``brake_ax`` or a hub torque that can lock the wheel on ice,
    ``lock_mu``) and a spin needs no braking, and neither can be reached faster than the
    wheel's physical bounds from its last in-band speed (spin-down: brake torque / wheel
    inertia, the tire opposes a lock; spin-up: (motor + tire torque) / inertia).
    Otherwise (a sensor that jumps to 0, drops out or reads another unit) it is
    excluded until it agrees again for ``wheel_hold`` seconds.
``bias_step``
    Two-sided CUSUM (Page 1954) on the innovation of a_x against the rate of the
    reference speed (GPS ``u``, else the median CG-corrected wheel speed), both through
    the same two first-order low-pass stages (:func:`_bias_reference_rate`: the rate of
    one stage would pass the speed's noise at full bandwidth, ~1 m/s^2 for a GPS speed),
    and of a_y against u r (one stage; compared only after the car has run straight for
    ``straight_settle``, a_y - u r being the decaying sideslip rate before), relative to
    a slowly learnt baseline (``tau_baseline``: the IMU's mounting offset and pitch);
    clipped to ``cusum_clip`` so that wheel-slip transients do not accumulate. Hard
    braking and launches are left out on the reference speed's rate alone (a_x is the
    channel under test: a bias that lifts it over the limit would hide itself). The
    channel is excluded until its residual mean returns to the baseline.
``unit_change``
    Two hypotheses per channel, tested sample by sample on a kinematic relation by a
    CUSUM of log-likelihood ratios (:func:`_unit_test`): a_y in m/s^2 or g on
    a_y = u r + v_dot (:func:`_ay_unit`), the steer angles in rad or degrees on the gyro
    yaw rate against the steady-state yaw rate of the steer angle
    (:func:`tireforce.physics.steady_state.steady_state_yaw_rate`, :func:`_steer_unit`).
    A reading that would make the car overshoot its kinematics (more yaw or lateral
    acceleration than the steer or u r allow) is never named. Named degrees are
    converted at once; a suspected g is excluded for ``ay_confirm`` seconds, then
    converted. Both flagged; a confirmed degree unit is latched, a confirmed g is
    un-named by the same evidence the other way round (a car spinning at the limit,
    a_y far below u r, reads like g for longer than ``ay_confirm``); the a_y test weighs
    its evidence over ``ay_unit_tau``, longer than a fast transient's moments of a_y
    crossing zero ahead of u r, and each sample's share is clipped (``ay_unit_clip``: in a
    steep yaw transient at the limit g a_y crosses u r for a few samples, whose ratio is
    unbounded). While the car runs straight
    the kinematic relation reads 0 = 0 in both units; there a_y's own noise, which drops
    by the factor g against a_x's, names g (:func:`_ay_noise_scale`: a_y converted and
    flagged until a cornering names it on the kinematics, or the noise comes back;
    the noise itself measured the factor, and on a straight the converted a_y is near
    0 either way). A steer angle in degrees on a straight stays unnamed until the
    first steer input (its error there is ~0). A switch to g while a_y is well above
    its noise is seen in the samples it happens: a step by the factor 1/g against
    a_y's own spike predictor (:func:`_ay_ratio_step`), converted and flagged at once.
``standstill``
    Every usable wheel speed below ``standstill_speed`` (and |u| when present), |a_x|
    and |yaw rate| small: not a fault; the estimator should report the static loads.
``reversing``
    GPS ``u`` below ``-reverse_speed``, or the mean wheel speed below it (signed wheel
    sensors), or, for unsigned wheel sensors, the yaw rate of the rear wheel-speed
    difference (Eq. 10) turning against the gyro's for ``tau_scale`` seconds while
    turning and not braking. Raises ``implausible_input``: the trained modules have not seen reverse.

The packed array ``ds`` holds the parameters (offsets ``P_*``) followed by the state
(offsets ``S_*``); :func:`detector_kernel` reads and updates it in place, so the
per-sample path and the batch path (:func:`detector_run_kernel`) run the same
arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from tireforce.params.vehicle import GRAVITY
from tireforce.physics.kinematics import wheel_centre_velocity_one
from tireforce.physics.steady_state import steady_state_yaw_rate, understeer_gradient
from tireforce.sensors.guard import (
    AX,
    AY,
    DELTA_FL,
    DELTA_FR,
    N_CHANNELS,
    OMEGA,
    TORQUE,
    U_GPS,
    YAW_RATE,
)
from tireforce.types import FLAG_BITS

_IMPLAUSIBLE = FLAG_BITS["implausible_input"]
_MISSING = FLAG_BITS["missing_input"]
_STALE = FLAG_BITS["stale_input"]
_WHEEL = FLAG_BITS["wheel_speed_fault"]
_SPIKE = FLAG_BITS["spike"]
_BIAS = FLAG_BITS["bias_step"]
_GAP = FLAG_BITS["time_gap"]
_REINIT = FLAG_BITS["reinitialise"]
_UNIT = FLAG_BITS["unit_change"]
_STAND = FLAG_BITS["standstill"]
_REVERSE = FLAG_BITS["reversing"]

_RAD = math.pi / 180.0
#: No road car corners at 1.5 g: a lateral reading above 1.5 cannot be in g [-].
AY_G_MAX = 1.5

#: Channels gated for spikes and checked for stuck runs (CHANNELS indices).
GATED = (AX, AY, YAW_RATE, OMEGA, OMEGA + 1, OMEGA + 2, OMEGA + 3)
C = N_CHANNELS
#: The channel each physical reference of the stuck check stands for
#: (:func:`_stuck_references`): a_x (the wheels' mean rim acceleration), a_y (u r), the yaw
#: rate (a_y / u, and the rear wheel-speed difference over the track), each wheel speed
#: (the mean of the other wheels').
REF_CHANNEL = (AX, AY, YAW_RATE, YAW_RATE, OMEGA, OMEGA + 1, OMEGA + 2, OMEGA + 3)

# ----------------------------------------------------------------- parameter layout
(
    P_DT0,
    P_GAP_CYCLES,
    P_TAU_DT,
    P_GAP_SETTLE,
    P_TAU_LEVEL,
    P_TAU_SIGMA,
    P_GATE,
    P_SPIKE_MAX,
    P_STUCK_PFA,
    P_STUCK_MAX,
    P_STUCK_MIN,
    P_TAU_REPEAT,
    P_RADIUS,
    P_TRACK_F,
    P_TRACK_R,
    P_WHEEL_REL,
    P_WHEEL_ABS,
    P_SPIN_UP,
    P_BRAKE_AX,
    P_WHEEL_HOLD,
    P_TAU_RES,
    P_CUSUM_K,
    P_CUSUM_H,
    P_CUSUM_CLIP,
    P_TAU_BASE,
    P_BASE_MIN,
    P_TAU_SCALE,
    P_AY_EXC,
    P_YAW_EXC,
    P_AY_LR,
    P_AY_CONFIRM,
    P_WHEELBASE,
    P_KUS,
    P_STAND_V,
    P_STAND_AX,
    P_REVERSE_V,
    P_BIAS_SPEED,
    P_BIAS_AMAX,
    P_SPREAD,
    P_BIAS_AYMAX,
    P_WARMUP,
    P_REVERSE_MAX,
    P_SPIN_DOWN,
    P_TAU_UNIT,
    P_UNIT_LR,
    P_CORROB,
    P_SCALE_H,
    P_SCALE_DT,
    P_SCALE_QUIET,
    P_SCALE_JERK,
    P_TRANSIENT,
    P_STEER_LIM,
    P_TAU_BIAS,
    P_STRAIGHT,
    P_AY_TAU,
    P_RATIO_H,
    P_RATIO_CLIP,
    P_YAW_CORROB,
    P_AXLE_F,
    P_AXLE_R,
    P_BETA_MAX,
    P_LOCK_TORQUE,
    P_AY_CLIP,
    P_WSLIP,
    P_WACC,
    P_WSLIP_HOLD,
    P_SIGMA_CLIP,
    P_LONG_GAIN,
    P_LONG_RATIO,
    P_LONG_SHARE,
) = range(70)
P_FLOOR = 70  # innovation-std floor per channel (C)
P_GATED = P_FLOOR + C  # 1.0 where the channel is gated (C)
P_TAU_CH = P_GATED + C  # time constant of the channel's spike predictor [s] (C)
P_SLOPE = P_TAU_CH + C  # 1.0 where a step re-locks on the last two readings' slope (C)
# the lateral pair's steer feedthrough (:func:`_steer_feedthrough`): a_y's and the yaw
# acceleration's linear response to the relaxed road-wheel angle [m/s^2/rad, rad/s^2/rad],
# the relaxation length [m], the largest road-wheel steer rate [rad/s]
P_FF_AY = P_SLOPE + C
P_FF_YAW = P_FF_AY + 1
P_FF_RELAX = P_FF_AY + 2
P_FF_RATE = P_FF_AY + 3
P_FF_TAU = P_FF_AY + 4  # time constant of the learnt share of that response [s]
P_LAT_CORROB = P_FF_AY + 5  # 1.0 where a_y and the yaw rate corroborate each other's jumps
P_YAW_CLIP = P_FF_AY + 6  # the yaw rate's innovation clip of its variance learning [-]
P_AY_STEER_GATE = P_FF_AY + 7  # a_y's gate widening per unit of its steer response [-]
# the yaw rate's gate where a_y contradicts its jump (:func:`_yaw_gate`): the gate [-], the
# share of u times the jump below which a_y's jump contradicts it [-], the least jump of
# u times the yaw rate's in a_y's innovation stds for the test to say anything [-]
P_YAW_CROSS_GATE = P_FF_AY + 8
P_YAW_CROSS_SHARE = P_FF_AY + 9
P_YAW_CROSS_EXC = P_FF_AY + 10
# a wheel's rim acceleration apart from the body's beyond this slips (:func:`_wheel_departs`)
P_WDEPART = P_FF_AY + 11
P_WRATE_TAU = P_WDEPART + 1  # time constant of that rim acceleration's low-pass [s]
# the stuck check's references (:func:`_stuck_references`): the residual's low-pass [s], the
# time constant of its mean and variance [s], the gate [stds], and the noise std per LSB
# above which exact repeats are evidence on their own [-]
P_REF_TAU = P_WRATE_TAU + 1
P_REF_STAT_TAU = P_REF_TAU + 1
P_REF_GATE = P_REF_TAU + 2
P_RESOLVED = P_REF_TAU + 3
N_PARAMS = P_RESOLVED + 1

# ----------------------------------------------------------------- state layout
S0 = N_PARAMS
S_LEVEL = S0  # predictor level (C)
S_TREND = S_LEVEL + C  # predictor trend [unit/s] (C)
S_VAR = S_TREND + C  # innovation variance (C)
S_REJECT = S_VAR + C  # time the current rejection began, NaN if none (C)
S_LAST = S_REJECT + C  # last raw value (C)
S_REPEATS = S_LAST + C  # repeats of the last value (C)
S_PREP = S_REPEATS + C  # probability of an exact repeat (C)
S_WFAULT = S_PREP + C  # wheel excluded (4)
S_WAGREE = S_WFAULT + 4  # time the wheel started agreeing again, NaN if not (4)
S_WJUMP = S_WAGREE + 4  # wheel reached its deviation faster than physics allows (4)
S_WPREV = S_WJUMP + 4  # last wheel speed inside the agreement band [rad/s] (4)
S_WPREV_T = S_WPREV + 4  # its time stamp [s] (4)
(
    S_TPREV,
    S_DTNOM,
    S_N,
    S_GAP_T,
    S_AXLP,
    S_VLP,
    S_VLP_PREV,
    S_AXR,
    S_AYR,
    S_URLP,
    S_BASE_X,
    S_BASE_Y,
    S_NBASE,
    S_CPX,
    S_CNX,
    S_CPY,
    S_CNY,
    S_ALARM_X,
    S_ALARM_Y,
    S_MEAN_X,
    S_MEAN_Y,
    S_SPREAD,
    S_REV_EV,
    S_MS_KIN,
    S_MS_YAW,
    S_MS_AY,
    S_AY_MS_UR,
    S_AY_MS_AY,
) = range(S_WPREV_T + 4, S_WPREV_T + 4 + 28)
# the two-hypothesis unit tests (:func:`_unit_test`): CUSUM, unit (1 suspected, 2
# confirmed), time suspected
S_CUSUM_ST = S_AY_MS_AY + 1
S_UNIT_ST = S_CUSUM_ST + 1
S_CUSUM_AY = S_UNIT_ST + 2
S_UNIT_AY = S_CUSUM_AY + 1
# the a_y noise-scale test (:func:`_ay_noise_scale`): previous a_y and a_x, reference
# mean squares of their first differences, a_x's short-term one, the CUSUM, suspected
(
    S_NS_AY_PREV,
    S_NS_AX_PREV,
    S_NS_AY_REF,
    S_NS_AX_REF,
    S_NS_AX_SHORT,
    S_NS_CUSUM,
    S_NS_SUSPECT,
    S_NS_T,
    S_NS_LOUD,
    S_NS_URLP,
    S_TRANS_X,
    S_TRANS_Y,
) = range(S_UNIT_AY + 2, S_UNIT_AY + 2 + 12)
# the a_x bias residual's second low-pass stage (:func:`_bias_residual_x`): a_x and the
# reference speed through it (``S_VLP_PREV``: the latter's previous value)
S_AXR2, S_VLP2 = S_TRANS_Y + 1, S_TRANS_Y + 2
S_STRAIGHT_T = S_VLP2 + 1  # time the car began running straight (a_y's bias test), NaN if not
S_RATIO_CUSUM = S_STRAIGHT_T + 1  # CUSUM of the a_y ratio-step test (:func:`_ay_ratio_step`)
# the noise-scale test's trend of a_y and a_x: the low-passed first difference (the
# signal's own change per sample, which is no noise; :func:`_ay_noise_scale`)
S_NS_AY_TREND, S_NS_AX_TREND = S_RATIO_CUSUM + 1, S_RATIO_CUSUM + 2
S_TLAST = S_NS_AX_TREND + 1  # time stamp of the last usable value (C)
S_WSLIP = S_TLAST + C  # time the wheel's usable speed last slipped [s] (4)
# the wheels' innovations of the previous sample in their own stds (:func:`_corroborated`:
# a wheel's speed leads the body's a_x by up to a sample when its brake is applied or let go)
S_NUW_PREV = S_WSLIP + 4
S_TRANS_AXSGN = S_NUW_PREV + 4  # sign of the a_x jump a single wheel's tire linked, 0 if several
# the steer feedthrough (:func:`_steer_feedthrough`): the relaxed road-wheel angle, the steer
# input (the readings' changes, each at most the steer rate) and the last usable reading
# (NaN while none) [rad]
S_FF_DREL = S_TRANS_AXSGN + 1
S_FF_DIN = S_FF_DREL + 1
S_FF_DLAST = S_FF_DREL + 2
# the share of the linear response a_y shows: EMAs of its innovation without the input
# times the input, and of the input squared
S_FF_SXY = S_FF_DREL + 3
S_FF_SXX = S_FF_DREL + 4
# the lateral pair's reading before the last one and its time stamp (a_y, then the yaw
# rate: :func:`_smooth_three`)
S_LAT2 = S_FF_DREL + 5
S_FF_STEP = S_LAT2 + 4  # a_y's linear response to this sample's steer input [m/s^2]
S_FF_TLAST = S_FF_STEP + 1  # time stamp of the last steer reading taken as an input [s]
# the rate of each wheel's in-band speed, low-passed over ``slip_rate_tau``
# (:func:`_wheel_departs`) [rad/s^2] (4)
S_WRATE = S_FF_TLAST + 1
# the stuck check (:func:`_gate_channel`, :func:`_stuck_references`): each channel's smallest
# non-zero change seen (its LSB; inf while none) (C), whether its current run of repeats was
# called stuck (C); per reference (``REF_CHANNEL``): the low-passed residual reference -
# reading (NaN while none), its mean, its variance, the time learnt [s] and whether it moved
# this sample beyond the channel's LSB plus its noise (N_REF each); the reference speed of
# the previous sample [m/s]
N_REF = 8
S_QSTEP = S_WRATE + 4
S_STUCK = S_QSTEP + C
S_REF_E = S_STUCK + C
S_REF_M = S_REF_E + N_REF
S_REF_V = S_REF_M + N_REF
S_REF_N = S_REF_V + N_REF
S_REF_MOVED = S_REF_N + N_REF
S_VREF_PREV = S_REF_MOVED + N_REF
N_DETECTOR = S_VREF_PREV + 1
#: Work array of :func:`detector_kernel`: wheel scratch (8), then the normalised
#: innovation of every channel (C) for the spike gate's corroboration, then the wheels'
#: innovations in their own stds, unwidened by a slipping wheel's swing (4), which
#: corroborate a jump of a_x (:func:`_corroborated`).
W_NU = 8
W_NU_WHEEL = W_NU + C
N_DETECTOR_WORK = W_NU_WHEEL + 4


@dataclass(frozen=True, slots=True, kw_only=True)
class DetectorSettings:
    """Thresholds and time constants of the fault detectors (see the module docstring).

    Attributes
    ----------
    dt_nominal : float
        Sample time assumed before the first interval is seen [s].
    gap_cycles : float
        An interval longer than this many nominal cycles is a gap [-].
    tau_dt : float
        Time constant of the nominal-sample-time EMA [s].
    gap_settle : float
        Rows after a gap that keep the ``time_gap`` flag [s].
    tau_level : float
        Time constant of the spike predictor's gains [s].
    tau_level_yaw : float
        The same for the yaw rate: a gyro's noise is small against the yaw acceleration
        of a lane change, and a predictor as slow as ``tau_level`` lags it by several
        noise stds, which widen the gate until spikes of ten noise stds pass it [s].
    tau_sigma : float
        Time constant of the innovation-variance EMA [s].
    gate : float
        Spike gate in innovation standard deviations [-].
    spike_max : float
        Longest run of rejections before the predictor re-locks (a real step) [s].
    warmup : float
        The innovation variance is learnt this long before the gate closes [s].
    stuck_pfa : float
        False-alarm probability of a run of exact repeats [-].
    stuck_max : float
        A run of exact repeats this long is stuck whatever the noise model says, where none
        of the channel's physical references is available (:func:`_gate_channel`) [s].
    stuck_ref_tau : float
        Low-pass of the residual of a channel against its physical reference
        (:func:`_stuck_references`) [s].
    stuck_ref_stat_tau : float
        Time constant of that residual's mean (the IMU's mounting, the road's grade, the
        wheels' radii) and variance (the reference's noise and model error: a_y - u r is
        the sideslip rate, which a transient's steer raises for a second), learnt on the
        samples outside runs of repeats. Chosen on the validation runs (four families, 3
        runs each, seed 0, 50/100/200 Hz, CAN-quantised): stale rows 730 at 5 s, 68 at
        1 s, 47 at 0.5 s (51 with the deviations clipped to ``sigma_clip``) [s].
    stuck_ref_gate : float
        A reference moved while its channel repeated when its low-passed residual leaves
        its mean by more than the channel's LSB plus this many of its stds [-].
    stuck_resolved : float
        Innovation std per LSB above which the channel's noise is resolved, and a run of
        exact repeats improbable under its learnt repeat rate is stuck without a
        reference (a quiet signal under a coarse LSB repeats in runs of seconds, and
        its repeats tell nothing) [-].
    stuck_min : float
        Fewest repeats ever called stuck [-].
    tau_repeat : float
        Time constant of the repeat-probability EMA [s].
    wheel_rel, wheel_abs : float
        Band of agreement of a wheel speed with the speed of its centre along its
        heading (:func:`_wheels`): max(rel |v|, abs) [-, m/s]. A tire's force peaks at
        a slip of 0.1-0.2 and ABS / traction control hold a wheel near it, overshooting
        to ~0.24 (an ESC or traction-control cycle on ice, validation runs); beyond
        0.3 a wheel runs away into a lock or a spin, which must be explained by the
        brake or the drive.
    slip_active : float
        A wheel whose usable speed is apart from its centre's by more than this share of
        it (at least of ``bias_speed``) slips beyond the linear range of its force-slip
        curve: for ``slip_hold`` seconds after, its spike gate is at least ``slip_mu``'s
        one-sample swing (:func:`_wheel_gate_floor`) [-].
    slip_hold : float
        How long a wheel counts as slipping after it last did: an ABS or traction-control
        cycle swings the wheel through the car's speed twice a period (~0.1 s on the
        validation runs) [s].
    sigma_clip : float
        The innovation variance learns each accepted innovation clipped to this many
        innovation stds [-]: clipped at the gate itself, every spike just inside it added
        up to 25 variances' worth and widened the gate for the next (at 50 Hz, where
        a_x's innovation std is largest against a 10-sigma spike, 92 of 320 injected
        spikes passed on the validation runs). Chosen on the validation runs (50/100/200
        Hz): 3 left the most spikes out but raised clean alarms on the foreign-MF sedan
        above the gate's clip; 4 lowered both against 5. a_x and the wheels only: the
        lateral pair's innovations (``P_SLOPE``) carry its steep ramps' lag, and clipped
        they let more yaw spikes in the steepest yaw transients through (the yaw rate's
        own clip since the steer input: ``yaw_sigma_clip``).
    long_corroborate : float
        A jump of a_x and one wheel's speed (this sample or, for a_x, the one before) are
        one tire force's change when a_x's is at most this many times the linear
        force-slip response to the wheel's, C_x R d_omega / (m u) (:func:`_tire_link`): a
        stability control's pulse on one wheel or an ABS cycle, which two wheels never
        corroborate. 1: the linear tire is the bound (its force changes by less beyond
        the linear range) [-]; 0 turns the link off.
    long_share : float
        A wheel's jump is its tire's (corroborated by a_x alone) only when a_x's jump is
        at least this share of the linear response to it (:func:`_tire_link`): a spike of
        a wheel moves no body, while a stability control's brake onset on ice moved a_x
        by about a third of it (sedan-foreign-mf-train-s0-003). Chosen on the validation
        and training runs: 0.1-0.3 alike in clean alarms and injected spikes; 0.2 [-].
    steer_feedthrough : float
        Share of the linear single-track response to the measured steer that the lateral
        pair's spike predictors take as their input (:func:`_steer_feedthrough`): a steer
        change moves a_y by C_f / m and the yaw acceleration by a C_f / I_z times the
        relaxed change of the road-wheel angle at once, which a level + trend predictor
        lags by several noise stds; 0 turns it off [-].
    relaxation_radii : float
        Lateral relaxation length of the tires in wheel radii (Pacejka 2012, ch. 7.2:
        about the wheel radius): the axle force follows the steer with the time constant
        sigma / u [-].
    hand_wheel_rate_max : float
        Fastest hand-wheel rate a driver or a steering robot turns [rad/s] (2900 deg/s;
        the validation runs' steering reaches 36 rad/s, 2.3 rad/s at the road wheel); over
        the vehicle file's steering ratio it bounds the road-wheel angle's change taken
        as an input (a steer reading that jumps faster is no steer input: 20 rad/s left
        genuine readings out on the fastest validation runs).
    feedthrough_tau : float
        Time constant of the share of the linear steer response that a_y has shown (an
        EMA regression of its innovation without the input on the input,
        :func:`_steer_feedthrough`): at the limit the axle force follows the steer by less
        than C_f. Validation (50/100/200 Hz, the other settings final): 0.15 missed 3/0/0
        of the spikes on the steepest yaw rows against 3/1/0 (0.3), clean alarm rows 648
        against 654 (all families), but a_y switched to g in a brush sedan's steer
        transient at 200 Hz went unflagged for 5.7 s (the share learnt the reading's 1/g
        scale within the ratio-step test's three samples); 0.1 and 0.6 no better; 0.3 [s].
    lateral_corroboration : float
        1: a jump of the yaw rate and one of a_y beyond the gate, of one motion's size
        (:func:`_lateral_consistent`), corroborate each other (accepted, re-locked, and the
        pair left ungated for ``transient``); 0: never. With the steer input the pair's
        steer-driven jumps are predicted, and in the steepest yaw transients a_y's lag at
        the limit corroborated injected yaw spikes: validation (4 runs a family, 50/100/
        200 Hz), spikes placed on the 20 steepest yaw-acceleration rows missed 20/5/3 of
        320 with it, 15/2/0 without, clean alarm rows alike (sedan-mf 50 Hz 1.15 against
        1.06 %) [-].
    yaw_sigma_clip : float
        The yaw rate's variance learns each accepted innovation clipped to this many stds
        (a_y's up to the gate): at 50 Hz a 10-sigma gyro spike is ~5.4 innovation stds of
        the fast predictor (its noise gain 1.86), and every one just inside the gate
        widened it for the next (a noisy gyro's std grew threefold over one spike burst).
        Validation: random yaw-rate spikes missed at 50 Hz 36 (gate) -> 31 (4) -> 26 (3)
        of 640, clean alarm rows 1.06 / 1.12 / 1.18 % on sedan-mf at 50 Hz; 4. Nor does
        it learn the clip from a re-lock (a_y does): spikes on the steepest yaw rows missed
        at 50 Hz 15 -> 12 of 320, random ones 55 -> 43 of 640, clean alarm rows alike
        (sedan-mf 50 Hz 0.49 -> 0.55 %) [-].
    yaw_cross_gate, yaw_cross_share, yaw_cross_excitation : float
        The yaw rate's gate [innovation stds] where a_y contradicts its jump
        (:func:`_yaw_gate`): a_y's innovation below ``yaw_cross_share`` of u times the yaw
        rate's, which is above ``yaw_cross_excitation`` of a_y's innovation stds.
        Validation (50/100/200 Hz): spikes on the steepest yaw rows missed 12/2/0 -> 4/2/0
        of 320, random ones 43/0/1 -> 26/0/1 of 640; clean alarm rows: randomised 50 Hz
        0.90 -> 1.07 %, sedan-mf 0.55/0.30 -> 0.57/0.33 % at 50/100 Hz, the others alike
        (share 0.25 without the excitation bound: sedan-foreign-mf 1.74 -> 1.83 % at 50 Hz,
        0.78 -> 0.92 % at 200 Hz; excitation 3: 1.90 % at 50 Hz). In the variance's own
        std while its EMA still learns (the first seconds of a stream read it low): the
        randomised family's 50 Hz alarm rows 1.07 -> 0.93 %, the steepest rows' spikes
        missed 4 -> 3 [-, -, -].
    ay_steer_gate : float
        a_y's spike gate is at least this many times its linear response to this sample's
        steer input (C_f / m times the reading's change): at the limit a steer reversal
        bends a_y's ramp by up to twice the linear response in one sample (the front axle
        leaving saturation), which no share of it predicts. Validation: clean a_y spike
        rows at 50/100/200 Hz (all families) 45/61/67 (0), 9/27/58 (2), 9/21/41 (4);
        injected a_y spikes of 10 noise stds missed 171/36/107, 177/37/107, 189/72/106 of
        640; 2 [-].
    slip_rate_tau : float
        Time constant of the low-pass of each wheel's rim acceleration (:func:`_wheel_rate`)
        by which a wheel leaving the car's speed faster than a tire passes to the body
        (``slip_mu`` g apart from a_x) counts as slipping before its deviation passes
        ``slip_active`` (:func:`_wheel_departs`). Chosen on the validation runs (four
        families, 50/100/200 Hz, unquantised and CAN-quantised at 0.01/0.02/0.03 km/h):
        extra wheel-spike rows with quantised inputs 37/57/53 at 0.01/0.02/0.04 s on the
        seed-1 runs (57 without the departure test) and 30/42/38 on seed 0 (36); 0.005 s
        left a run 11 rows up. Injected 10-sigma wheel spikes missed: 712 of 2880 at 0.01 s
        (729 without) [s].
    slip_mu : float
        Road friction of the swing bound of a slipping wheel (a dry road's peak): its
        acceleration swings by at most the motor torque plus the tire's friction torque
        at the heavier static wheel load, over the spin inertia (1826 rad/s^2 for
        Table 4: 18 rad/s in one sample at 100 Hz, 37 at 50 Hz, below the dead sensor of
        :mod:`test_guard_wheel_lock_50hz`) [-].
    lock_mu : float
        Road friction of the most slippery road (ice): a negative hub torque is braking
        evidence for a lock only when it exceeds the tire's friction torque there,
        ``lock_mu`` F_z R on the lightest static wheel load (a motor's drag of a few
        tens of N m locks no wheel) [-].
    sideslip_max : float
        Largest lateral velocity of the CG as a share of u (a car sliding at the limit)
        that the wheel check allows for: the lateral velocity is not measured, and it
        moves a steered wheel's speed by v sin(delta) [-].
    brake_ax : float
        Filtered a_x below which the car brakes (a lock is plausible) [m/s^2].
    wheel_hold : float
        An excluded wheel must agree this long before it is used again [s].
    tau_residual : float
        Low-pass time constant of the bias residuals [s].
    tau_bias : float
        Time constant of each of the two low-pass stages of a_x and of the reference
        speed in the a_x bias residual (:func:`_bias_reference_rate`) [s].
    straight_settle : float
        a_y is compared with u r for a bias only after the car has run straight this
        long: a_y - u r = v_dot, and the sideslip of a manoeuvre decays for a few tenths
        of a second after u r has returned to 0 [s].
    cusum_drift, cusum_threshold, cusum_clip : float
        CUSUM drift k [m/s^2], threshold h [m/s^2 s] and innovation clip [m/s^2].
    tau_baseline : float
        Time constant of the residual baseline [s].
    baseline_min : float
        Eligible time before the CUSUM arms [s].
    bias_speed : float
        Below this reference speed the bias residuals are not used [m/s].
    bias_accel_max : float
        Above this |rate of the low-passed reference speed| (hard braking, launch) the
        bias residuals are not used; also the braking limit of the steer-unit test
        (filtered |a_x|) [m/s^2].
    tau_scale : float
        Time constant of the running mean squares of the unit checks [s].
    ay_excitation : float
        |u r| above which a_y is compared [m/s^2].
    yaw_excitation : float
        |steady-state yaw rate| above which the steer angle is compared [rad/s].
    ay_evidence : float
        Ratio of the mean squared residuals of a_y = u r + v_dot, a_y read in m/s^2 over
        read in g, that names g [-] (see :func:`_ay_unit`).
    ay_unit_tau : float
        Time scale of the a_y unit test's CUSUM (:func:`_ay_unit`): g is named after about
        this much cornering that reads as g, longer than the moments where a_y crosses
        zero while u r does not yet (the sideslip rate of a fast transient at the limit
        is a g-like residual for a few samples) [s].
    ay_unit_clip : float
        Most evidence one sample adds to the a_y unit test's CUSUM (nats, before the
        ``ay_evidence`` drift; :func:`_ay_unit`). In a steep yaw transient at the limit the
        car yaws while its velocity barely turns (v_dot near -0.9 u r) and g a_y crosses
        u r: there the ratio of one sample is unbounded (6-7 nats against the floor of the
        residuals), and a tenth of a second of such samples named a clean a_y g. Clipped,
        naming g takes ``ay_unit_tau`` / (clip - ln ``ay_evidence``) seconds of g-like
        samples at least (0.15 s); a g reading while cornering gives 2-4 nats a sample
        (the m/s^2 residual 0.9 u r against v_dot), and the switch itself is seen at
        once by the ratio-step test (:func:`_ay_ratio_step`). Chosen on the validation and
        training runs of the four plant families (50/100/200 Hz, clean and CAN-quantised):
        3 nats left 14 falsely named rows on validation, 2.5 and 2 none; 2 for the margin
        (of a_y switched to g at 30/50/70 % of the validation runs, 744 corrupt rows stay
        valid past the latency against 638 unclipped, the same 142 of 144 switches named
        within 1 s; every switch while cornering still within 0.1 s) [-].
    ay_confirm : float
        A suspected g reading of a_y is excluded this long before it is taken as g and
        converted (a car sliding out at the limit reads like g for a moment) [s].
    wheel_spread : float
        Spread of the CG-corrected wheel speeds the median reference rests on
        (:func:`_reference_spread`: the farthest wheel left out), as a share of the speed,
        above which the bias residuals are not used (slip transients, a sliding car) [-].
    bias_ay_max : float
        Above this filtered |a_y| the a_x residual is not used [m/s^2].
    standstill_speed : float
        Wheel speeds (and |u|) below this are at rest [m/s].
    standstill_accel : float
        |a_x| below this at rest [m/s^2].
    reverse_speed : float
        u (or the mean wheel speed) below minus this is reversing [m/s].
    reverse_max_speed : float
        Above this wheel speed the yaw-sign evidence of reversing is not used [m/s].
    spin_margin : float
        Factor on the vehicle file's brake torque in the spin-down bound of a locking
        wheel (a car braking harder than its data sheet says) [-].
    tau_unit : float
        Time scale of the unit tests' CUSUM of log-likelihood ratios and of their
        plausibility mean squares [s].
    unit_evidence : float
        Likelihood ratio of the steer residuals, read as rad over read as degrees, that
        a sample must beat to count for degrees [-] (in rad it stays below ~16 even at
        limit understeer 5, in degrees it is ~57^2).
    corroborate : float
        A jump beyond the spike gate is motion, not a spike, when channels that measure
        the same motion jump the same way in the same sample by more than this many of
        their own innovation stds [-] (:func:`_corroborated`).
    steer_limit : float
        The guard's plausible |road-wheel angle| (``GuardSettings.steer_limit``): a
        steer angle converted from degrees within it is usable again [rad].
    transient : float
        After a corroborated jump the linked channels ring (the wheels' spin dynamics
        after a brake step, the yaw and lateral response to a steer step) for about a
        tire relaxation time: this long they are not spike-gated [s].
    scale_threshold : float
        Log-likelihood ratio (nats) at which the a_y noise-scale test names a drop of
        a_y's sample-to-sample noise by the factor g against a_x's (:func:`_ay_noise_scale`)
        [-].
    scale_dt : float
        Correlation time of a sensor's noise: samples closer than this carry no
        independent evidence of its scale (a sample counts dt / scale_dt, at most 1) [s].
    scale_quiet : float
        The noise scale is learnt and tested only this long after the rate of u r was
        last above ``scale_jerk`` (a manoeuvre's own a_y changes are not noise) [s].
    scale_jerk : float
        Rate of the low-passed u r (``tau_residual``) above which a_y changes by more
        than its noise [m/s^3].
    yaw_corroborate : float
        A jump of a_y and one of the yaw rate corroborate each other only when a_y's is
        between this share and its inverse of u times the yaw rate's (a_y = u r + v_dot)
        [-] (:func:`_lateral_consistent`).
    ratio_threshold : float
        Log-likelihood ratio (nats) at which the a_y ratio-step test
        (:func:`_ay_ratio_step`) suspects a reading in g: a step of a_y by the factor 1/g
        against its own prediction; 2.5 ``ratio_clip``: three samples of evidence (a
        switch gives three while the gate holds its prediction, a fast steer reversal
        with the IMU ahead of the CG up to two) [-].
    ratio_clip : float
        Most evidence one sample adds to the ratio-step test (nats): below
        ``ratio_threshold``, so that one sample (a spike that happens to land near the
        prediction over g) never names g alone [-].
    """

    dt_nominal: float = 0.01
    gap_cycles: float = 4.0
    tau_dt: float = 1.0
    gap_settle: float = 0.1
    tau_level: float = 0.02
    tau_level_yaw: float = 0.01
    tau_sigma: float = 2.0
    gate: float = 5.0
    spike_max: float = 0.05
    warmup: float = 1.0
    stuck_pfa: float = 1e-7
    stuck_max: float = 0.5
    stuck_ref_tau: float = 0.05
    stuck_ref_stat_tau: float = 0.5
    stuck_ref_gate: float = 5.0
    stuck_resolved: float = 1.0
    stuck_min: float = 3.0
    tau_repeat: float = 10.0
    wheel_rel: float = 0.3
    wheel_abs: float = 1.5
    brake_ax: float = -2.0
    wheel_hold: float = 0.1
    tau_residual: float = 0.1
    tau_bias: float = 0.1
    straight_settle: float = 0.5
    ay_unit_tau: float = 0.2
    ay_unit_clip: float = 2.0
    cusum_drift: float = 0.22
    cusum_threshold: float = 0.12
    cusum_clip: float = 1.0
    tau_baseline: float = 30.0
    baseline_min: float = 2.0
    bias_speed: float = 3.0
    bias_accel_max: float = 2.0
    tau_scale: float = 0.15
    ay_excitation: float = 1.5
    yaw_excitation: float = 0.03
    ay_evidence: float = 2.0
    ay_confirm: float = 0.3
    wheel_spread: float = 0.03
    bias_ay_max: float = 4.0
    standstill_speed: float = 0.1
    standstill_accel: float = 1.0
    reverse_speed: float = 0.3
    reverse_max_speed: float = 8.0
    spin_margin: float = 1.25
    tau_unit: float = 0.03
    unit_evidence: float = 100.0
    corroborate: float = 2.5
    scale_threshold: float = 15.0
    scale_dt: float = 0.01
    scale_quiet: float = 0.3
    scale_jerk: float = 3.0
    transient: float = 0.05
    steer_limit: float = 1.2
    ratio_threshold: float = 25.0
    ratio_clip: float = 10.0
    yaw_corroborate: float = 0.5
    sideslip_max: float = 0.2
    lock_mu: float = 0.1
    slip_active: float = 0.05
    slip_hold: float = 0.2
    slip_mu: float = 1.0
    sigma_clip: float = 4.0
    long_corroborate: float = 1.0
    long_share: float = 0.2
    steer_feedthrough: float = 1.0
    relaxation_radii: float = 1.0
    hand_wheel_rate_max: float = 50.0
    feedthrough_tau: float = 0.3
    lateral_corroboration: float = 0.0
    yaw_sigma_clip: float = 4.0
    ay_steer_gate: float = 2.0
    yaw_cross_gate: float = 4.0
    yaw_cross_share: float = 0.5
    yaw_cross_excitation: float = 5.0
    slip_rate_tau: float = 0.01

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict of the settings."""
        return asdict(self)


#: Innovation-std floors (sensor noise far below these is not resolved) per channel.
_FLOORS = {AX: 0.02, AY: 0.02, YAW_RATE: 0.002}
_WHEEL_FLOOR = 0.05


def detector_array(vehicle, settings: DetectorSettings | None = None) -> np.ndarray:
    """The packed parameter + initial state array of :func:`detector_kernel`.

    Parameters
    ----------
    vehicle : VehicleParams
        Wheel radius, tracks, wheelbase, understeer gradient and the spin-acceleration
        bound of a wheel.
    settings : DetectorSettings, optional

    Returns
    -------
    ndarray, shape (N_DETECTOR,)
    """
    s = settings or DetectorSettings()
    ds = np.zeros(N_DETECTOR)
    ds[P_DT0] = s.dt_nominal
    ds[P_GAP_CYCLES] = s.gap_cycles
    ds[P_TAU_DT] = s.tau_dt
    ds[P_GAP_SETTLE] = s.gap_settle
    ds[P_TAU_LEVEL] = s.tau_level
    ds[P_TAU_SIGMA] = s.tau_sigma
    ds[P_GATE] = s.gate
    ds[P_SPIKE_MAX] = s.spike_max
    ds[P_STUCK_PFA] = s.stuck_pfa
    ds[P_STUCK_MAX] = s.stuck_max
    ds[P_STUCK_MIN] = s.stuck_min
    ds[P_TAU_REPEAT] = s.tau_repeat
    ds[P_RADIUS] = vehicle.wheel_radius
    ds[P_TRACK_F] = vehicle.track_front
    ds[P_TRACK_R] = vehicle.track_rear
    ds[P_WHEEL_REL] = s.wheel_rel
    ds[P_WHEEL_ABS] = s.wheel_abs
    # fastest physical spin-up of a wheel: motor torque plus the largest tire torque
    # (mu 1.5 on a static axle load) over the spin inertia; spin-down of a rolling wheel
    # into a lock: the brake torque alone (the tire's braking force turns the wheel the
    # other way, I dw/dt = -T_b - F_x R with F_x < 0), with ``spin_margin`` for a stronger
    # brake than the vehicle file states [rad/s^2]
    tire_torque = 1.5 * vehicle.weight / 2.0 * vehicle.wheel_radius
    ds[P_SPIN_UP] = (vehicle.motor_torque_max + tire_torque) / vehicle.wheel_inertia
    # the swing of a slipping wheel's acceleration in an ABS or traction-control cycle
    # (:func:`_wheel_gate_floor`): the motor torque plus the tire's friction torque on a
    # dry road (``slip_mu``) at the heavier static wheel load, over the spin inertia
    # [rad/s^2]
    fz_static = vehicle.weight * max(vehicle.a, vehicle.b) / (2.0 * vehicle.wheelbase)
    swing = vehicle.motor_torque_max + s.slip_mu * fz_static * vehicle.wheel_radius
    ds[P_WACC] = swing / vehicle.wheel_inertia
    ds[P_WSLIP] = s.slip_active
    ds[P_WSLIP_HOLD] = s.slip_hold
    ds[P_WDEPART] = s.slip_mu * GRAVITY
    ds[P_WRATE_TAU] = s.slip_rate_tau
    ds[P_REF_TAU] = s.stuck_ref_tau
    ds[P_REF_STAT_TAU] = s.stuck_ref_stat_tau
    ds[P_REF_GATE] = s.stuck_ref_gate
    ds[P_RESOLVED] = s.stuck_resolved
    ds[P_SIGMA_CLIP] = s.sigma_clip
    # the body's a_x change per unit of one wheel's speed change at speed u: the tire's
    # linear force-slip response C_x R d_omega / u over the mass (:func:`_corroborated`)
    # [m^2/s^2 per (rad/s) ... times 1/u]
    ds[P_LONG_GAIN] = vehicle.longitudinal_stiffness * vehicle.wheel_radius / vehicle.mass
    ds[P_LONG_RATIO] = s.long_corroborate
    ds[P_LONG_SHARE] = s.long_share
    # the steer feedthrough of the lateral pair (:func:`_steer_feedthrough`): the front axle
    # force's change C_f d(delta) moves the CG's a_y by C_f / m and the yaw acceleration by
    # a C_f / I_z; an IMU ahead of the CG reads x r_dot on top
    cf = vehicle.cornering_stiffness_front * s.steer_feedthrough
    ds[P_FF_YAW] = vehicle.a * cf / vehicle.yaw_inertia
    ds[P_FF_AY] = cf / vehicle.mass + vehicle.imu_x * ds[P_FF_YAW]
    ds[P_FF_RELAX] = s.relaxation_radii * vehicle.wheel_radius
    ds[P_FF_RATE] = s.hand_wheel_rate_max / vehicle.steering_ratio
    ds[P_FF_TAU] = s.feedthrough_tau
    ds[P_LAT_CORROB] = s.lateral_corroboration
    ds[P_AY_STEER_GATE] = s.ay_steer_gate
    ds[P_YAW_CLIP] = s.yaw_sigma_clip
    ds[P_YAW_CROSS_GATE] = s.yaw_cross_gate
    ds[P_YAW_CROSS_SHARE] = s.yaw_cross_share
    ds[P_YAW_CROSS_EXC] = s.yaw_cross_excitation
    ds[P_TAU_UNIT] = s.tau_unit
    ds[P_UNIT_LR] = s.unit_evidence
    ds[P_CORROB] = s.corroborate
    ds[P_SCALE_H] = s.scale_threshold
    ds[P_SCALE_DT] = s.scale_dt
    ds[P_SCALE_QUIET] = s.scale_quiet
    ds[P_SCALE_JERK] = s.scale_jerk
    ds[P_TRANSIENT] = s.transient
    ds[P_RATIO_H] = s.ratio_threshold
    ds[P_RATIO_CLIP] = s.ratio_clip
    ds[P_YAW_CORROB] = s.yaw_corroborate
    ds[P_STEER_LIM] = s.steer_limit
    ds[P_SPIN_DOWN] = s.spin_margin * vehicle.brake_torque_max / vehicle.wheel_inertia
    ds[P_BRAKE_AX] = s.brake_ax
    ds[P_WHEEL_HOLD] = s.wheel_hold
    ds[P_TAU_RES] = s.tau_residual
    ds[P_TAU_BIAS] = s.tau_bias
    ds[P_STRAIGHT] = s.straight_settle
    ds[P_AY_TAU] = s.ay_unit_tau
    ds[P_AY_CLIP] = s.ay_unit_clip
    ds[P_CUSUM_K] = s.cusum_drift
    ds[P_CUSUM_H] = s.cusum_threshold
    ds[P_CUSUM_CLIP] = s.cusum_clip
    ds[P_TAU_BASE] = s.tau_baseline
    ds[P_BASE_MIN] = s.baseline_min
    ds[P_TAU_SCALE] = s.tau_scale
    ds[P_AY_EXC] = s.ay_excitation
    ds[P_YAW_EXC] = s.yaw_excitation
    ds[P_AY_LR] = s.ay_evidence
    ds[P_AY_CONFIRM] = s.ay_confirm
    ds[P_SPREAD] = s.wheel_spread
    ds[P_BIAS_AYMAX] = s.bias_ay_max
    ds[P_WARMUP] = s.warmup
    ds[P_REVERSE_MAX] = s.reverse_max_speed
    ds[P_WHEELBASE] = vehicle.wheelbase
    ds[P_AXLE_F] = vehicle.a
    ds[P_AXLE_R] = vehicle.b
    ds[P_BETA_MAX] = s.sideslip_max
    # the least braking torque that locks a wheel: the tire's friction torque
    # mu F_z R on the lightest static wheel load (the rear's, m g a / 2 l) on the most
    # slippery road (``lock_mu``) [N m]
    fz_rear = vehicle.weight * vehicle.a / (2.0 * vehicle.wheelbase)
    ds[P_LOCK_TORQUE] = s.lock_mu * fz_rear * vehicle.wheel_radius
    ds[P_KUS] = understeer_gradient(vehicle)
    ds[P_STAND_V] = s.standstill_speed
    ds[P_STAND_AX] = s.standstill_accel
    ds[P_REVERSE_V] = s.reverse_speed
    ds[P_BIAS_SPEED] = s.bias_speed
    ds[P_BIAS_AMAX] = s.bias_accel_max
    for i in GATED:
        ds[P_TAU_CH + i] = s.tau_level_yaw if i == YAW_RATE else s.tau_level
        ds[P_SLOPE + i] = 1.0 if i in (YAW_RATE, AY) else 0.0
        ds[P_GATED + i] = 1.0
        ds[P_FLOOR + i] = _FLOORS.get(i, _WHEEL_FLOOR)
    reset_state(ds)
    return ds


@njit(cache=True)
def reset_state(ds):
    """Forget the stream: the state part of ``ds`` back to its initial values."""
    for j in range(S0, ds.shape[0]):
        ds[j] = 0.0
    for i in range(C):
        ds[S_REJECT + i] = math.nan
        ds[S_LAST + i] = math.nan
        ds[S_TLAST + i] = math.nan
        ds[S_PREP + i] = 0.2  # prior: a repeat is not rare until the channel shows it is
        ds[S_QSTEP + i] = math.inf
    for j in range(N_REF):
        ds[S_REF_E + j] = math.nan
    ds[S_VREF_PREV] = math.nan
    for k in range(4):
        ds[S_WSLIP + k] = -math.inf
        ds[S_WAGREE + k] = math.nan
        ds[S_WPREV + k] = math.nan
        ds[S_WPREV_T + k] = math.nan
    ds[S_TPREV] = math.nan
    ds[S_NS_AY_PREV] = math.nan
    ds[S_NS_AX_PREV] = math.nan
    ds[S_NS_LOUD] = -math.inf
    ds[S_NS_URLP] = math.nan
    ds[S_TRANS_X] = -math.inf
    ds[S_TRANS_Y] = -math.inf
    ds[S_STRAIGHT_T] = math.nan
    ds[S_FF_DLAST] = math.nan
    ds[S_FF_TLAST] = math.nan
    for j in range(4):
        ds[S_LAT2 + j] = math.nan
    ds[S_DTNOM] = ds[P_DT0]
    ds[S_GAP_T] = -math.inf


@njit(cache=True)
def _gain(dt, tau):
    """EMA gain 1 - exp(-dt / tau) of a time constant in seconds."""
    return 1.0 - math.exp(-dt / tau)


@njit(cache=True)
def _sample_time(t, ds):
    """Update the nominal sample time; return (dt, flags) of this row."""
    flags = 0
    dt_nom = ds[S_DTNOM]
    t_prev = ds[S_TPREV]
    dt = dt_nom
    if math.isfinite(t) and math.isfinite(t_prev):
        d = t - t_prev
        if not d > 0.0:
            flags |= _GAP  # duplicate or backward stamp
        elif d > ds[P_GAP_CYCLES] * dt_nom:
            flags |= _GAP | _REINIT
        else:
            dt = d
            if ds[S_N] < 2.0:
                ds[S_DTNOM] = d
            else:
                ds[S_DTNOM] = dt_nom + _gain(d, ds[P_TAU_DT]) * (d - dt_nom)
    if math.isfinite(t) and (not math.isfinite(t_prev) or t > t_prev):
        ds[S_TPREV] = t
    return dt, flags


@njit(cache=True)
def _steer_angle(z, ok, ds):
    """Mean usable road-wheel steer angle [rad] (converted once the unit test has named
    degrees, clipped to the guard's range, :func:`_wheel_geometry`); NaN where none is."""
    degrees = ds[S_UNIT_ST] >= 2.0
    total = 0.0
    n = 0
    for k in range(2):
        i = DELTA_FL + k
        if math.isfinite(z[i]) and (ok[i] or degrees):
            total += _wheel_geometry(k, z, ok, ds)[2]
            n += 1
    return total / n if n else math.nan


@njit(cache=True)
def _steer_feedthrough(z, ok, t, dt, ds):
    """The lateral pair's predictors take the steer's linear response as their input.

    A level + trend predictor lags where a_y or the yaw acceleration changes course, and
    they change course where the steer does: the front axle's force follows the road-wheel
    angle delta through the tire's lateral relaxation (a first-order lag of time constant
    sigma / u, Pacejka 2012 eq. 7.10), and in the linear single-track model a change of
    that force C_f d(delta_r) moves a_y by C_f / m and the yaw acceleration by a C_f / I_z
    at once (the sideslip and yaw rate, which the rest of the forces depend on, are
    states: they move smoothly). So the relaxed angle's change this sample,
    d(delta_r) = (1 - exp(-u dt / sigma)) (delta - delta_r), is added to a_y's predicted
    level and to the yaw rate's trend (half of it over this interval), and the predictors
    track what is left, which is smooth. Beyond the linear range the axle force responds
    by less than C_f: that share of the input is left for the predictor to track, as all
    of it was before. A reading that moved from the last one taken faster than the fastest
    steer rate (``P_FF_RATE``: a spike or a unit switch of the steer sensor) is no input,
    and the next is judged against that last one; unusable readings add nothing, and after
    a few cycles without an input reading the next one restarts the input from itself.
    """
    if ds[P_FF_AY] == 0.0 and ds[P_FF_YAW] == 0.0:
        return
    delta = _steer_angle(z, ok, ds)
    ds[S_FF_STEP] = 0.0
    if not math.isfinite(delta):
        return
    last = ds[S_FF_DLAST]
    elapsed = t - ds[S_FF_TLAST]
    if not (math.isfinite(last) and 0.0 < elapsed <= 2.5 * ds[S_DTNOM]) or ds[S_N] < 1.0:
        ds[S_FF_DLAST] = delta
        ds[S_FF_TLAST] = t
        ds[S_FF_DREL] = ds[S_FF_DIN]
        return
    step = delta - last
    if abs(step) > ds[P_FF_RATE] * elapsed:
        step = 0.0  # faster than any steer
    else:
        ds[S_FF_DLAST] = delta
        ds[S_FF_TLAST] = t
    ds[S_FF_DIN] += step
    ds[S_FF_STEP] = ds[P_FF_AY] * step
    u = abs(ds[S_VLP2])
    g = 1.0 - math.exp(-u * dt / ds[P_FF_RELAX])
    d_rel = g * (ds[S_FF_DIN] - ds[S_FF_DREL])
    ds[S_FF_DREL] += d_rel
    # the share of the linear response: learnt from the past samples only
    lam = ds[P_FLOOR + AY] ** 2
    share = 1.0
    if ds[P_FF_TAU] > 0.0:
        share = min(max((ds[S_FF_SXY] + lam) / (ds[S_FF_SXX] + lam), 0.0), 1.0)
        x = ds[P_FF_AY] * d_rel
        if ok[AY] and math.isfinite(z[AY]):
            sigma = max(math.sqrt(ds[S_VAR + AY]), ds[P_FLOOR + AY])
            c = ds[P_GATE] * sigma
            e0 = min(max(z[AY] - (ds[S_LEVEL + AY] + ds[S_TREND + AY] * dt), -c), c)
            a = _gain(dt, ds[P_FF_TAU])
            ds[S_FF_SXY] += a * (e0 * x - ds[S_FF_SXY])
            ds[S_FF_SXX] += a * (x * x - ds[S_FF_SXX])
    d_rel *= share
    ds[S_LEVEL + AY] += ds[P_FF_AY] * d_rel
    ds[S_LEVEL + YAW_RATE] -= 0.5 * ds[P_FF_YAW] * d_rel * dt
    ds[S_TREND + YAW_RATE] += ds[P_FF_YAW] * d_rel


@njit(cache=True)
def _innovation(i, v, usable, dt, ds, bound_min):
    """Innovation of channel i against its alpha-beta prediction, in innovation stds
    (0 where there is none: unusable, first sample); the std at least ``bound_min`` over
    the gate (a slipping wheel's swing, :func:`_wheel_gate_floor`: its motion corroborates
    no other channel's jump)."""
    if not usable or ds[S_N] < 1.0 or not math.isfinite(v):
        return 0.0
    e = v - (ds[S_LEVEL + i] + ds[S_TREND + i] * dt)
    sigma = max(math.sqrt(ds[S_VAR + i]), ds[P_FLOOR + i], bound_min / ds[P_GATE])
    return e / sigma


@njit(cache=True)
def _shared(nu, j, c):
    """+1/-1 where the normalised innovation nu[j] passes c with that sign, else 0."""
    if nu[j] > c:
        return 1
    if nu[j] < -c:
        return -1
    return 0


@njit(cache=True)
def _corroborated(i, nu, nu_wheel, ds):
    """Whether a jump of channel i is shared by the channels that see the same motion:
    2 by several (a transient of them all), 1 by one wheel's tire (:func:`_tire_link`), 0 not.

    ``nu`` holds this sample's normalised innovations (:func:`_innovation`). A spike is
    one channel's: a braking onset moves a_x and the wheel speeds together (the brake
    torque decelerates the wheels as the tire force decelerates the body), a steer
    input the yaw rate and a_y = u r + v_dot together. Corroborated: a_x by two wheel
    speeds, a wheel speed by two of a_x and the other wheels, each by more than
    ``corroborate`` of its own stds with the same sign; the yaw rate by a_y and a_y by
    the yaw rate beyond the gate itself (forward driving: a_y and r share their sign;
    only with ``lateral_corroboration``, off by default).

    a_x is corroborated by the wheels' innovations in their own stds (``nu_wheel``), not
    widened by a slipping wheel's swing (:func:`_wheel_gate_floor`): a brake or ABS cycle
    that swings the wheels moves the body's a_x with them. A slipping wheel's swing
    corroborates no other wheel. One wheel and a_x corroborate each other when their
    jumps are one tire force's change (:func:`_tire_link`).
    """
    c = ds[P_CORROB]
    sgn = 1 if nu[i] > 0.0 else -1
    if i == AX:
        n = 0
        for k in range(4):
            if _shared(nu_wheel, k, c) == sgn:
                n += 1
        if n >= 2:
            return 2
        # one wheel's tire (its speed leads a_x by up to a sample: this one or the last)
        for k in range(4):
            if _tire_link(nu[AX], nu_wheel[k], k, 0.0, ds) or _tire_link(
                nu[AX], ds[S_NUW_PREV + k], k, 0.0, ds
            ):
                return 1
        return 0
    if i >= OMEGA and i < OMEGA + 4:
        n = 1 if _shared(nu, AX, c) == sgn else 0
        for k in range(4):
            if OMEGA + k != i and _shared(nu, OMEGA + k, c) == sgn:
                n += 1
        if n >= 2:
            return 2
        # its own tire: a_x jumps with it by a share of its linear response
        k = i - OMEGA
        return 1 if _tire_link(nu[AX], nu_wheel[k], k, ds[P_LONG_SHARE], ds) else 0
    # one corroborating channel alone must pass the gate itself (a clean a_y passes
    # ``corroborate`` stds in ~1 % of the samples: too often to excuse a spike)
    if (i == YAW_RATE or i == AY) and ds[P_LAT_CORROB] != 0.0:
        other = AY if i == YAW_RATE else YAW_RATE
        return 2 if _shared(nu, other, ds[P_GATE]) == sgn and _lateral_consistent(nu, ds) else 0
    return 0


@njit(cache=True)
def _tire_link(nu_ax, nu_w, k, least, ds):
    """Whether a jump of a_x and one of wheel k's speed are one tire force's change.

    A brake applied to or let go of one wheel (a stability control's pulse, an ABS cycle)
    moves that wheel's speed and, through its tire force, the body's a_x. The force
    changes by at most the linear force-slip response to the slip change, C_x R d_omega /
    u (C_x the vehicle file's longitudinal stiffness; beyond the linear range by less):
    linked when both jumps share their sign beyond ``corroborate`` of their own stds and
    a_x's [m/s^2] is at most ``long_corroborate`` times that response and at least
    ``least`` times it. A spike of a_x asks a wheel to jump with it by at least its own
    size in that response, a spike of a wheel asks a_x to jump with it by ``least``
    (``long_share``) of its response. ``long_corroborate`` 0 turns the link off.
    """
    c = ds[P_CORROB]
    ratio = ds[P_LONG_RATIO]
    u = abs(ds[S_VLP2])
    if ratio <= 0.0 or u < ds[P_BIAS_SPEED] or nu_ax * nu_w <= 0.0:
        return False
    if abs(nu_ax) <= c or abs(nu_w) <= c:
        return False
    e_ax = abs(nu_ax) * max(math.sqrt(ds[S_VAR + AX]), ds[P_FLOOR + AX])
    i = OMEGA + k
    e_w = abs(nu_w) * max(math.sqrt(ds[S_VAR + i]), ds[P_FLOOR + i])
    response = ds[P_LONG_GAIN] * e_w / u
    return least * response <= e_ax <= ratio * response


@njit(cache=True)
def _lateral_consistent(nu, ds):
    """Whether this sample's jumps of a_y and the yaw rate are of one motion's size.

    a_y = u r + v_dot: a yaw change dr moves a_y by about u dr with it (a_y leads r after
    a steer step, so its share may be larger). A spike in one channel beside a genuine
    transient in the other is of another size: a yaw spike of ten gyro noise stds at
    20 m/s would need a lateral jump of ~1 m/s^2 in the same sample. Consistent when
    the a_y innovation [m/s^2] is between ``yaw_corroborate`` and 1 / ``yaw_corroborate``
    times u times the yaw-rate innovation [rad/s] (u: the low-passed reference speed).
    """
    e_r = abs(nu[YAW_RATE]) * max(math.sqrt(ds[S_VAR + YAW_RATE]), ds[P_FLOOR + YAW_RATE])
    e_ay = abs(nu[AY]) * max(math.sqrt(ds[S_VAR + AY]), ds[P_FLOOR + AY])
    c = ds[P_YAW_CORROB]
    u_er = abs(ds[S_VLP2]) * e_r
    return e_ay >= c * u_er and c * e_ay <= u_er


@njit(cache=True)
def _yaw_gate(nu, ok, ds):
    """The yaw rate's spike gate in innovation stds: ``yaw_cross_gate`` where a_y
    contradicts its jump, else ``gate``.

    a_y = u r + v_dot: a yaw change dr that the predictor did not foresee moves a_y with
    it (by about u dr; a_y leads r after a steer input); a gyro spike moves a_y not at
    all. Where the jump u |e_r| is large against a_y's noise (above
    ``yaw_cross_excitation`` of a_y's innovation stds: a_y can tell) and a_y's innovation
    is below ``yaw_cross_share`` of it, the jump is the gyro's alone and the tighter gate
    applies. At 50 Hz a 10-sigma gyro spike is only ~5.4 stds of the fast predictor's
    innovation (noise gain 1.86), at the gate itself. ``nu``: this sample's normalised
    innovations (:func:`_innovation`), u the low-passed reference speed.
    """
    if ds[P_YAW_CROSS_GATE] <= 0.0 or not ok[AY]:
        return ds[P_GATE]
    e_r = abs(nu[YAW_RATE]) * max(math.sqrt(ds[S_VAR + YAW_RATE]), ds[P_FLOOR + YAW_RATE])
    s_ay = max(math.sqrt(ds[S_VAR + AY]), ds[P_FLOOR + AY])
    u_er = abs(ds[S_VLP2]) * e_r
    if u_er > ds[P_YAW_CROSS_EXC] * s_ay and abs(nu[AY]) * s_ay < ds[P_YAW_CROSS_SHARE] * u_er:
        # in the variance's own std: learnt by an EMA from 0, it reads low by the factor
        # sqrt(1 - exp(-t / tau_sigma)) for the first seconds of a stream
        learnt = 1.0 - math.exp(-ds[S_N] * ds[S_DTNOM] / ds[P_TAU_SIGMA])
        return min(ds[P_YAW_CROSS_GATE] / math.sqrt(max(learnt, 1e-12)), ds[P_GATE])
    return ds[P_GATE]


@njit(cache=True)
def _consecutive(t, t_prev, t_prev2, gap):
    """Whether three time stamps advance by at most ``gap`` each (NaN: no)."""
    return 0.0 < t - t_prev <= gap and 0.0 < t_prev - t_prev2 <= gap


@njit(cache=True)
def _smooth_three(v, t, prev, t_prev, prev2, t_prev2, width, gap):
    """Whether the reading v lies within ``width`` of the line through the two readings
    before it (True where there are not two, or their time stamps do not advance, or lie
    more than ``gap`` apart: after an outage the last readings say nothing of the line).

    A lateral ramp that bends moves the third reading off the line of the first two by its
    second difference, a fraction of the gate in one sample; a spike among the three moves
    it by the spike's size or twice it.
    """
    if not _consecutive(t, t_prev, t_prev2, gap):
        return True
    line = prev + (prev - prev2) * (t - t_prev) / (t_prev - t_prev2)
    return abs(v - line) <= width


@njit(cache=True)
def _gate_channel(
    i, v, usable, t, dt, ds, corroborated, bound_min, widen, gate, ref_known, ref_moved
):
    """Stuck check and innovation gate of channel i; return its flag bits.

    Stuck: a run of at least ``stuck_min`` exact repeats is stuck

    * when the channel's noise is resolved by its LSB (its innovation std above
      ``stuck_resolved`` times its smallest change seen) and the run is improbable under
      its learnt repeat rate (p^k < ``stuck_pfa``);
    * when one of its physical references is available (``ref_known``) and moved during
      the run beyond the channel's LSB plus the reference's noise (``ref_moved``,
      :func:`_stuck_references`; a run once called stuck stays stuck until the value
      changes): a quiet channel under a coarse LSB that holds its value while its
      references agree is not stuck (and a stuck one while the truth stands still is
      harmless);
    * where none is (``ref_known`` false), when it lasts ``stuck_max``.

    ``corroborated``: the jump is shared by the channels that see the same motion
    (:func:`_corroborated`), so it is accepted however large and the predictor re-locks
    on it. ``bound_min``: the gate is at least this wide, in the channel's unit
    (:func:`_wheel_gate_floor`; 0 for the others), and the variance learns nothing.
    ``widen``: the gate is at least this wide, the variance learning as usual (a_y's
    steer response, ``ay_steer_gate``; 0 for the others). ``gate``: the gate in innovation
    stds (``gate``; the yaw rate's where a_y contradicts its jump, :func:`_yaw_gate`).
    """
    flags = 0
    if not usable:
        # predict only; after a long outage the predictor re-locks on the next sample
        ds[S_LEVEL + i] += ds[S_TREND + i] * dt
        if not math.isfinite(ds[S_REJECT + i]):
            ds[S_REJECT + i] = t
        return -1
    # ---- stuck: a run of exact repeats the channel's own repeat rate makes implausible
    # (where its noise is resolved), or one during which a physical reference moved
    prev = ds[S_LAST + i]
    same = v == prev
    p = ds[S_PREP + i]
    if same:
        ds[S_REPEATS + i] += 1.0
    else:
        ds[S_REPEATS + i] = 0.0
        ds[S_STUCK + i] = 0.0
        d = abs(v - prev)
        if d > 0.0 and d < ds[S_QSTEP + i]:  # (NaN prev: no change learnt)
            ds[S_QSTEP + i] = d
    k = ds[S_REPEATS + i]
    p_eff = min(max(p, 1e-6), 0.999)
    n_needed = max(ds[P_STUCK_MIN], math.log(ds[P_STUCK_PFA]) / math.log(p_eff))
    is_wheel_zero = i >= OMEGA and i < OMEGA + 4 and v == 0.0
    resolved = math.sqrt(ds[S_VAR + i]) > ds[P_RESOLVED] * ds[S_QSTEP + i]
    stuck = resolved and k >= n_needed
    if ref_known:
        stuck = stuck or (k >= ds[P_STUCK_MIN] and (ref_moved or ds[S_STUCK + i] != 0.0))
    else:
        stuck = stuck or k * ds[S_DTNOM] >= ds[P_STUCK_MAX]
    stuck = stuck and not is_wheel_zero
    if stuck:
        ds[S_STUCK + i] = 1.0
    else:
        # a running mean at first, an EMA of tau_repeat once that much has been seen
        tau = min(ds[P_TAU_REPEAT], (ds[S_N] + 1.0) * ds[S_DTNOM])
        ds[S_PREP + i] = p + _gain(dt, tau) * ((1.0 if same else 0.0) - p)
    t_prev = ds[S_TLAST + i]
    lateral = ds[P_SLOPE + i] != 0.0
    j2 = S_LAT2 + (0 if i == AY else 2)
    prev2 = t_prev2 = math.nan
    if lateral:
        prev2, t_prev2 = ds[j2], ds[j2 + 1]
        ds[j2], ds[j2 + 1] = prev, t_prev
    ds[S_LAST + i] = v
    ds[S_TLAST + i] = t
    if stuck:
        ds[S_LEVEL + i] = v
        ds[S_TREND + i] = 0.0
        return _STALE
    # ---- innovation gate against the alpha-beta prediction
    if ds[S_N] < 1.0:
        ds[S_LEVEL + i] = v
        ds[S_TREND + i] = 0.0
        return 0
    pred = ds[S_LEVEL + i] + ds[S_TREND + i] * dt
    e = v - pred
    sigma = max(math.sqrt(ds[S_VAR + i]), ds[P_FLOOR + i])
    # the variance does not learn while the gate is held open (``bound_min``: a slipping
    # wheel's swing is motion, not the sensor's noise, and would open the gate for
    # ``tau_sigma`` after the wheel rolls again)
    learn = _gain(dt, ds[P_TAU_SIGMA]) if bound_min == 0.0 else 0.0
    stat = gate * sigma
    # a_y's innovations carry its steep ramps' lag at the limit, not noise: its variance
    # learns up to the gate (``sigma_clip``: a_x and the wheels; ``yaw_sigma_clip``: the
    # yaw rate, whose lag the steer input and the three-reading re-lock take up)
    if ds[P_SLOPE + i] == 0.0:
        clip = ds[P_SIGMA_CLIP] * sigma
    else:
        clip = (ds[P_YAW_CLIP] if i == YAW_RATE else ds[P_GATE]) * sigma
    bound = max(stat, bound_min, widen)
    rejecting = math.isfinite(ds[S_REJECT + i])
    warm = ds[S_N] * ds[S_DTNOM] >= ds[P_WARMUP]
    if abs(e) > bound and warm and corroborated:
        # motion the linked channels share (a braking onset, a steer step): accepted and
        # re-locked on it, not extrapolated (a trend learnt from a step overshoots)
        ds[S_LEVEL + i] = v
        ds[S_TREND + i] = 0.0
        ds[S_REJECT + i] = math.nan
        return flags
    if abs(e) > bound and warm:
        if not rejecting:
            ds[S_REJECT + i] = t
            ds[S_LEVEL + i] = pred
            return _SPIKE
        # consecutive rejections that move together (same side of the prediction, closer
        # to each other than to it) are a step or a ramp, not a spike
        # (three in a row: two adjacent spikes of one sign are still spikes)
        step = (
            (v - pred) * (prev - pred) > 0.0
            and abs(v - prev) < abs(e)
            and t - ds[S_REJECT + i] > 1.5 * ds[S_DTNOM]
        )
        if t - ds[S_REJECT + i] < ds[P_SPIKE_MAX] and not step:
            ds[S_LEVEL + i] = pred
            return _SPIKE
        gap = 2.5 * ds[S_DTNOM]
        if lateral and not _smooth_three(v, t, prev, t_prev, prev2, t_prev2, stat, gap):
            # one of the last three readings is off the others' line (a spike among the
            # samples a steep ramp's lag had the gate reject): not re-locked on this one;
            # the predictor goes on from the line of the two before
            slope = (prev - prev2) / (t_prev - t_prev2)
            ds[S_LEVEL + i] = prev + slope * (t - t_prev)
            ds[S_TREND + i] = slope
            return _SPIKE
        # a step, not a spike: re-lock. The lateral pair (``P_SLOPE``: yaw rate and a_y,
        # whose change per sample in a lane change is many times their noise) re-locks on
        # consecutive rejections that move together on the last two readings, level and
        # slope: after a step both lie beyond it (slope ~0), a steep ramp the predictor
        # lagged keeps its slope, where a trend of 0 would lag it again and reject the
        # next samples (and let spikes riding on it through). The two-point slope of a_x
        # and the wheel speeds is mostly their noise over dt: there the trend starts at 0.
        ds[S_LEVEL + i] = v
        # (a lateral relock here is on three readings in line, or on a step's two)
        slope = lateral and (step or _consecutive(t, t_prev, t_prev2, gap)) and t > t_prev
        ds[S_TREND + i] = (v - prev) / (t - t_prev) if slope else 0.0
        if i != YAW_RATE:  # (the yaw rate's lag is the steer input's and this re-lock's)
            ds[S_VAR + i] += learn * (clip * clip - ds[S_VAR + i])
        ds[S_REJECT + i] = math.nan
        return flags
    if rejecting and t - ds[S_REJECT + i] >= ds[P_SPIKE_MAX]:
        # back after an outage: re-lock
        ds[S_LEVEL + i] = v
        ds[S_TREND + i] = 0.0
        ds[S_REJECT + i] = math.nan
        return flags
    ds[S_REJECT + i] = math.nan
    a = _gain(dt, ds[P_TAU_CH + i])
    b = a * a / (2.0 - a)  # alpha-beta filter, critically damped pair
    ds[S_LEVEL + i] = pred + a * e
    ds[S_TREND + i] += b * e / dt
    ee = min(e * e, clip * clip) if warm else e * e
    ds[S_VAR + i] += learn * (ee - ds[S_VAR + i])
    return flags


@njit(cache=True)
def _reference_value(j, z, ok, ds):
    """Reference j of the stuck check (``REF_CHANNEL[j]``'s unit), NaN where unavailable.

    Judged on this sample's readings the plausibility guard let through and the previous
    sample's reference speed and wheel rates (causal):
    0: a_x, the usable wheels' mean rim acceleration (:func:`_wheel_rate`; at least two);
    1: a_y, u r; 2: the yaw rate, a_y / u (above ``bias_speed``); 3: the yaw rate, the rear
    wheel-speed difference over the track (Eq. 10); 4..7: a wheel speed, the mean of the
    other usable wheels' (at least two).
    """
    v = ds[S_VREF_PREV]
    if j == 0:
        acc = 0.0
        n = 0
        for k in range(4):
            if ok[OMEGA + k]:
                acc += ds[S_WRATE + k] * ds[P_RADIUS]
                n += 1
        return acc / n if n >= 2 else math.nan
    if j == 1:
        return v * z[YAW_RATE] if ok[YAW_RATE] and math.isfinite(v) else math.nan
    if j == 2:
        ok_v = math.isfinite(v) and v > ds[P_BIAS_SPEED]
        return z[AY] / v if ok[AY] and ok_v else math.nan
    if j == 3:
        if ok[OMEGA + 2] and ok[OMEGA + 3]:
            return ds[P_RADIUS] * (z[OMEGA + 3] - z[OMEGA + 2]) / ds[P_TRACK_R]
        return math.nan
    acc = 0.0
    n = 0
    for k in range(4):
        if k != j - 4 and ok[OMEGA + k]:
            acc += z[OMEGA + k]
            n += 1
    return acc / n if n >= 2 else math.nan


@njit(cache=True)
def _stuck_references(z, ok, dt, ds):
    """Whether each physical reference of the stuck check moved in this sample.

    The residual of reference j (:func:`_reference_value`) against its channel's reading,
    low-passed over ``stuck_ref_tau``, moved when it leaves its learnt mean (the mounting,
    grade, radii and geometry between the two) by more than the channel's LSB (its
    smallest non-zero change seen, 0 while none) plus ``stuck_ref_gate`` of its learnt
    stds (the reference's noise and model error), once that has been learnt for
    ``warmup``. A channel that repeats one value while the truth moves falls behind its
    reference by the truth's motion; one that holds a value because its LSB hides a quiet
    signal stays within an LSB of it. Learnt by :func:`_learn_references`.
    """
    for j in range(N_REF):
        i = REF_CHANNEL[j]
        ds[S_REF_MOVED + j] = 0.0
        r = _reference_value(j, z, ok, ds)
        if not (ok[i] and math.isfinite(r)):
            ds[S_REF_E + j] = math.nan
            continue
        e = r - z[i]
        if not math.isfinite(ds[S_REF_E + j]):
            ds[S_REF_E + j] = e
        else:
            ds[S_REF_E + j] += _gain(dt, ds[P_REF_TAU]) * (e - ds[S_REF_E + j])
        if ds[S_REF_N + j] < ds[P_WARMUP]:
            continue
        q = ds[S_QSTEP + i] if math.isfinite(ds[S_QSTEP + i]) else 0.0
        dev = abs(ds[S_REF_E + j] - ds[S_REF_M + j])
        if dev > q + ds[P_REF_GATE] * math.sqrt(ds[S_REF_V + j]):
            ds[S_REF_MOVED + j] = 1.0


@njit(cache=True)
def _reference_moved(i, ds):
    """(some reference of channel i is available, one of them moved).

    A reference still learning (its first ``warmup`` seconds) counts as available and
    unmoved: the stream's first second is the gates' warm-up too.
    """
    known = False
    moved = False
    for j in range(N_REF):
        if REF_CHANNEL[j] == i and math.isfinite(ds[S_REF_E + j]):
            known = True
            moved = moved or ds[S_REF_MOVED + j] != 0.0
    return known, moved


@njit(cache=True)
def _learn_references(ok, dt, ds):
    """Learn the mean and variance of each reference's low-passed residual
    (:func:`_stuck_references`) on the samples its channel passed the gate (not stuck, no
    spike): a running mean at first, an EMA of ``stuck_ref_stat_tau`` once that much has
    been seen; the deviations clipped to ``sigma_clip`` stds once learnt (the first samples
    of a stuck run, before it is called stuck, barely widen the band).
    """
    for j in range(N_REF):
        i = REF_CHANNEL[j]
        e = ds[S_REF_E + j]
        if not (ok[i] and math.isfinite(e)) or ds[S_REPEATS + i] >= ds[P_STUCK_MIN]:
            continue
        n = ds[S_REF_N + j] + dt
        ds[S_REF_N + j] = n
        a = _gain(dt, min(ds[P_REF_STAT_TAU], n))
        if n <= dt:
            ds[S_REF_M + j] = e
            continue
        dev = e - ds[S_REF_M + j]
        ds[S_REF_M + j] += a * dev
        dd = dev * dev
        if n >= ds[P_WARMUP]:
            dd = min(dd, ds[P_SIGMA_CLIP] ** 2 * ds[S_REF_V + j])
        ds[S_REF_V + j] += a * (dd - ds[S_REF_V + j])


@njit(cache=True)
def _wheel_gate_floor(k, t, dt, ds):
    """Least width of wheel k's spike gate [rad/s]: its physical one-sample change while
    it slips, else 0.

    A wheel that rolls with the car is held to the body's speed by the tire's slip
    stiffness and changes by little more than its noise per sample. A wheel beyond the
    linear range of its force-slip curve (its last usable speed apart from its centre's by
    more than ``slip_active`` of it, :func:`_wheels`) is held by nothing but the torques on
    it: an ABS or traction-control cycle swings it by hundreds of rad/s^2 (8 rad/s from
    sample to sample at 100 Hz on the validation runs), faster the sharper the tire's
    peak (the brush tire's). There a change is a spike only beyond what the brake or motor
    plus the largest tire torque can do to the wheel's inertia in one sample
    (``P_WACC`` dt); a sensor that drops to 0 from speed still exceeds it, and the wheel
    check (:func:`_wheels`) judges the rest on the same physics. A wheel also slips while
    its speed departs from the body's faster than a tire passes (:func:`_wheel_departs`):
    the onset of a spin-up or lock, before its deviation passes ``slip_active``.
    """
    if not (t - ds[S_WSLIP + k] < ds[P_WSLIP_HOLD] or _wheel_departs(k, ds)):
        return 0.0
    return ds[P_WACC] * dt


@njit(cache=True)
def _wheel_departs(k, ds):
    """Whether wheel k's speed is leaving the body's: its rim accelerates apart from the
    body's filtered a_x by more than a tire can pass to the body (``slip_mu`` g).

    A wheel that rolls with the car follows the body's acceleration, which its tire force
    bounds by mu g; a rim acceleration apart from it by more is the wheel's own spin
    dynamics, a spin-up or a lock beginning before its deviation from the car's speed
    passes ``slip_active`` (a brush tire's traction loss on the validation runs: 47 rad/s^2,
    14 m/s^2 at the rim, for 0.1 s before; without this the gate held it back as spikes
    unless a corroborated transient happened to cover it, which a_x's quantisation decides).
    Judged before this sample's reading (causal: a spike cannot open its own gate) on the
    wheel's low-passed rate (:func:`_wheel_rate`) and a_x's low-pass (``tau_residual``).

    On the validation runs (four families, 50/100/200 Hz) a truly rolling wheel (|true
    slip| < 3 %) departs on 0.5 % of its samples at every rate, unquantised and quantised
    to 0.03 km/h alike (the two-point rate unfiltered: 0.75/2.3/2.4 % at 50/100/200 Hz,
    its noise growing as 1/dt), a slipping one on 13 %.
    """
    rim = ds[S_WRATE + k] * ds[P_RADIUS]
    return abs(rim - ds[S_AXLP]) > ds[P_WDEPART]


@njit(cache=True)
def _wheel_rate(k, w, t, ds):
    """Learn wheel k's rate from its in-band reading w at t and the last one (``S_WPREV``).

    The two-point rate's noise grows as 1 / dt (a wheel speed's noise std sigma, its
    quantisation step q among it, q^2 / 12: sqrt(2) sigma / dt); low-passed over the spike
    predictor's time constant (``tau_level``, in seconds) its noise is alike at every rate.
    Readings the spike gate rejected or the wheel check excluded never reach it
    (:func:`_wheels` sees usable readings only). [rad/s^2]
    """
    span = t - ds[S_WPREV_T + k]
    if not (span > 0.0 and math.isfinite(ds[S_WPREV + k])):
        return
    rate = (w - ds[S_WPREV + k]) / span
    ds[S_WRATE + k] += _gain(span, ds[P_WRATE_TAU]) * (rate - ds[S_WRATE + k])


@njit(cache=True)
def _median4(x, m):
    """Median of the first m values of x (m in 1..4), x is sorted in place."""
    for a in range(1, m):
        key = x[a]
        b = a - 1
        while b >= 0 and x[b] > key:
            x[b + 1] = x[b]
            b -= 1
        x[b + 1] = key
    if m % 2 == 1:
        return x[m // 2]
    return 0.5 * (x[m // 2 - 1] + x[m // 2])


@njit(cache=True)
def _wheel_geometry(k, z, ok, ds):
    """Position from the CG (x forward, y left) and road-wheel steer angle of wheel k.

    The steer angle is the usable reading (converted once the unit test has named
    degrees, :func:`_steer_unit`), clipped to the guard's plausible range; 0 where none
    is usable (the rear wheels, a missing reading) [m, m, rad].
    """
    x = ds[P_AXLE_F] if k < 2 else -ds[P_AXLE_R]
    half = 0.5 * (ds[P_TRACK_F] if k < 2 else ds[P_TRACK_R])
    y = half if k % 2 == 0 else -half
    delta = 0.0
    if k < 2:
        i = DELTA_FL + k
        degrees = ds[S_UNIT_ST] >= 2.0
        if math.isfinite(z[i]) and (ok[i] or degrees):
            delta = z[i] * _RAD if degrees else z[i]
            delta = min(max(delta, -ds[P_STEER_LIM]), ds[P_STEER_LIM])
    return x, y, delta


@njit(cache=True)
def _wheels(z, ok, present, t, dt, ax_lp, ds, work):
    """Wheel-speed consistency (lock / spin / dropout); returns (flags, v_ref, n_ok).

    Each wheel is compared with the speed its centre has along its own heading, S21
    (:func:`tireforce.physics.kinematics.wheel_centre_velocity_one`): (u - r y) cos(delta)
    + (v + r x) sin(delta). A steered wheel in a tight turn runs slower than the car by
    the factor cos(delta) (a car plowing at 0.7 rad of steer: 24 %), a rear wheel by the
    yaw rate times its lateral offset. The lateral velocity v is not measured: the
    reference takes v = 0 and the wheel's band widens by ``sideslip_max`` |u| |sin(delta)|
    (a sliding car's v + r x moves the steered wheel by that much). Without a GPS speed
    the reference is the median of the CG speeds the wheels imply (S21 with v = 0 solved
    for u).
    """
    flags = 0
    radius = ds[P_RADIUS]
    r = z[YAW_RATE] if ok[YAW_RATE] else 0.0
    m = 0
    for k in range(4):
        x, y, delta = _wheel_geometry(k, z, ok, ds)
        w_r = z[OMEGA + k] * radius
        # the bias test's sliding indicator (:func:`_reference_spread`): the wheel speeds
        # corrected for the yaw rate alone, so that a steered wheel turning against the
        # sideslip of a sliding car still reads apart from the others
        work[k] = w_r + r * y
        if ok[OMEGA + k]:
            # the CG speed this wheel implies: S21 with v = 0 solved for u
            work[4 + m] = (w_r - r * x * math.sin(delta)) / math.cos(delta) + r * y
            m += 1
    v_ref = math.nan
    if present[U_GPS] and ok[U_GPS]:
        v_ref = z[U_GPS]
    elif m >= 3:
        v_ref = _median4(work[4:8], m)
    for k in range(4):
        w = z[OMEGA + k]
        if not (math.isfinite(v_ref) and math.isfinite(w)):
            continue
        x, y, delta = _wheel_geometry(k, z, ok, ds)
        v_exp, _ = wheel_centre_velocity_one(v_ref, 0.0, r, delta, x, y)
        dev = w * radius - v_exp
        dev_raw = dev
        # the unmeasured lateral velocity: |v| up to sideslip_max |u| moves a steered
        # wheel's speed by |v sin(delta)|
        slack = ds[P_BETA_MAX] * abs(v_ref * math.sin(delta))
        dev = dev - slack if dev > slack else (dev + slack if dev < -slack else 0.0)
        band = max(ds[P_WHEEL_REL] * abs(v_exp), ds[P_WHEEL_ABS])
        # the wheel cannot have left its last in-band speed faster than its brake (down)
        # or motor + tire torque (up) can spin it, however many samples it took (judged
        # also on samples the spike gate holds back: the gate must not hide the jump)
        prev = ds[S_WPREV + k]
        if abs(dev) > band and math.isfinite(prev):
            since = max(t - ds[S_WPREV_T + k], dt)
            change = w - prev
            if change < -ds[P_SPIN_DOWN] * since or change > ds[P_SPIN_UP] * since:
                ds[S_WJUMP + k] = 1.0
        if not ok[OMEGA + k]:
            continue
        # slipping beyond the force-slip curve's linear range (the next sample's spike
        # gate, :func:`_wheel_gate_floor`), judged on the deviation before the unmeasured
        # sideslip's slack: a steered wheel that a stability control brakes on ice leaves
        # its linear range (~1 % slip there) long before its deviation passes the slack
        # and 5 % (sedan-foreign-mf-train-s0-003: the gate held its first swings back)
        slip = abs(dev_raw) > ds[P_WSLIP] * max(abs(v_exp), ds[P_BIAS_SPEED])
        if slip:
            ds[S_WSLIP + k] = t
        if abs(dev) <= band:
            _wheel_rate(k, w, t, ds)
            ds[S_WPREV + k] = w
            ds[S_WPREV_T + k] = t
        if abs(dev) > band:
            ds[S_WAGREE + k] = math.nan
            braking = ax_lp < ds[P_BRAKE_AX]
            if present[TORQUE + k] and ok[TORQUE + k] and z[TORQUE + k] < -ds[P_LOCK_TORQUE]:
                braking = True
            if dev < 0.0:
                plausible = braking and ds[S_WJUMP + k] == 0.0
            else:
                plausible = (not braking) and ds[S_WJUMP + k] == 0.0
            if not plausible:
                ds[S_WFAULT + k] = 1.0
        else:
            ds[S_WJUMP + k] = 0.0
            if ds[S_WFAULT + k] > 0.0:
                if not math.isfinite(ds[S_WAGREE + k]):
                    ds[S_WAGREE + k] = t
                if t - ds[S_WAGREE + k] >= ds[P_WHEEL_HOLD]:
                    ds[S_WFAULT + k] = 0.0
                    ds[S_WAGREE + k] = math.nan
        if ds[S_WFAULT + k] > 0.0:
            ok[OMEGA + k] = False
            flags |= _WHEEL | _IMPLAUSIBLE
    n_ok = 0
    for k in range(4):
        if ok[OMEGA + k]:
            n_ok += 1
    return flags, v_ref, n_ok


@njit(cache=True)
def _reference_spread(work, ok, v_ref, gps):
    """How far the wheels disagree with the speed reference of the bias test [m/s].

    ``work[0:4]`` holds the wheel speeds corrected to the CG by the yaw rate alone
    (:func:`_wheels`; a steered wheel of a sliding car reads apart). The median of
    three or four wheels does not move with one wheel that slips alone (a lightly loaded
    inner front wheel under braking): the spread is that of the usable wheels less the one
    farthest out. With the GPS speed as the reference, also the gap between the wheels'
    median and it: wheels that agree with each other but not with u spin or lock
    together (a power slide, where a_x = u_dot - v r is no longer u_dot).
    ``work[4:8]`` is used as scratch.
    """
    m = 0
    for k in range(4):
        if ok[OMEGA + k]:
            work[4 + m] = work[k]
            m += 1
    x = work[4 : 4 + m]
    med = _median4(x, m)  # sorts x in place
    spread = min(x[m - 1] - x[1], x[m - 2] - x[0])
    if gps:
        spread = max(spread, abs(med - v_ref))
    return spread


@njit(cache=True)
def _cusum(res, base_idx, cp_idx, cn_idx, alarm_idx, mean_idx, eligible, dt, ds):
    """Two-sided CUSUM of one residual against its baseline; returns True in alarm."""
    k = ds[P_CUSUM_K]
    h = ds[P_CUSUM_H]
    if ds[alarm_idx] > 0.0:
        if eligible:
            ds[mean_idx] += _gain(dt, 10.0 * ds[P_TAU_RES]) * (res - ds[mean_idx])
            if abs(ds[mean_idx] - ds[base_idx]) < k:
                ds[alarm_idx] = 0.0
                ds[cp_idx] = 0.0
                ds[cn_idx] = 0.0
        return ds[alarm_idx] > 0.0
    if not eligible:
        return False
    if ds[S_NBASE] < ds[P_BASE_MIN]:
        ds[base_idx] += _gain(dt, ds[S_NBASE] + dt) * (res - ds[base_idx])
        return False
    clip = ds[P_CUSUM_CLIP]
    e = min(max(res - ds[base_idx], -clip), clip)
    ds[cp_idx] = max(0.0, ds[cp_idx] + (e - k) * dt)
    ds[cn_idx] = max(0.0, ds[cn_idx] + (-e - k) * dt)
    if ds[cp_idx] > h or ds[cn_idx] > h:
        ds[alarm_idx] = 1.0
        ds[mean_idx] = res
        return True
    if ds[cp_idx] < 0.5 * h and ds[cn_idx] < 0.5 * h:
        ds[base_idx] += _gain(dt, ds[P_TAU_BASE]) * (res - ds[base_idx])
    return False


@njit(cache=True)
def _bias_lowpass(x, first, g, s1, s2, ds):
    """Two first-order low-pass stages of gain g in series (``ds[s1]``, ``ds[s2]``)."""
    if first:
        ds[s1] = x
        ds[s2] = x
    else:
        ds[s1] += g * (x - ds[s1])
        ds[s2] += g * (ds[s1] - ds[s2])


@njit(cache=True)
def _bias_reference_rate(v_ref, first, g, dt, ds):
    """d/dt of the reference speed through the two low-pass stages of a_x's residual.

    The rate of one first-order stage, g (v - v_lp) / dt ~ (v - v_lp) / tau, passes the
    speed's white noise (GPS, wheel-speed quantisation) at full bandwidth: sigma_v / tau,
    ~1 m/s^2 for a GPS speed, twice a bias step. Through two stages the rate's noise
    variance is sigma_v^2 dt / (4 tau^3) (the transfer s / (1 + s tau)^2 rolls off):
    a few cm/s^2, while a_x goes through the same two stages (one transfer on both sides:
    a true acceleration cancels, a sensor bias stays). [m/s^2]
    """
    ds[S_VLP_PREV] = v_ref if first else ds[S_VLP2]
    _bias_lowpass(v_ref, first, g, S_VLP, S_VLP2, ds)
    return (ds[S_VLP2] - ds[S_VLP_PREV]) / dt


@njit(cache=True)
def _ema(ds, idx, value, a):
    """One EMA step of ds[idx] towards value with gain a."""
    ds[idx] += a * (value - ds[idx])


@njit(cache=True)
def _unit_test(
    e_as,
    e_other,
    excited,
    plausible_as,
    plausible_other,
    st,
    eps,
    evidence,
    confirm,
    latch,
    tau,
    clip,
    t,
    dt,
    ds,
):
    """Two hypotheses for the unit of a channel, tested on a kinematic relation.

    ``e_as`` and ``e_other`` are this sample's residuals of the kinematic relation with
    the channel read as given and read in the other unit. Over the ``excited`` samples a
    CUSUM (Page 1954) sums the log-likelihood ratio ln((e_as^2 + eps) / (e_other^2 +
    eps)), clipped to ``clip`` nats, less ln(``evidence``), per ``tau`` seconds
    (``ds[st]``); the other unit is
    suspected (``ds[st + 1]`` = 1, at ``ds[st + 2]``) when the sum passes 1 and the other
    reading is physically plausible (``plausible_other``, the caller's check), confirmed
    (2) once it has stayed so ``confirm`` seconds, and a suspicion is cleared the same way
    round. With ``latch`` a confirmed unit is latched (a signal's unit does not switch back
    by itself); without, the same evidence the other way round clears it. Per
    sample, unfiltered, and a CUSUM holds no memory of the old unit beyond its clip at 0:
    the decision comes a few samples after the evidence does. Returns the state (0, 1, 2).
    """
    named = ds[st + 1] >= 1.0
    if excited:
        llr = math.log((e_as * e_as + eps) / (e_other * e_other + eps))
        if named:
            llr = -llr
        llr = min(llr, clip)
        ds[st] = max(0.0, ds[st] + (llr - math.log(evidence)) * dt / tau)
    confirmed = latch and ds[st + 1] >= 2.0  # latched: units do not switch back by themselves
    if ds[st] > 1.0 and not confirmed and (plausible_as if named else plausible_other):
        ds[st + 1] = 0.0 if named else 1.0
        ds[st + 2] = t
        ds[st] = 0.0
    if ds[st + 1] == 1.0 and t - ds[st + 2] >= confirm - 1e-9:
        ds[st + 1] = 2.0
    return ds[st + 1]


@njit(cache=True)
def _steer_unit(r_kin, yaw, v, ay, ax_lp, t, dt, ds):
    """Steer angle in rad or degrees, from the yaw-rate kinematics (:func:`_unit_test`).

    ``r_kin`` is the steady-state yaw rate of the steer angle as given (read as rad); read
    as degrees it is ``r_kin`` pi / 180 (linear in delta at a given speed). Excited:
    |r_kin| above ``yaw_excitation``; while braking harder than ``bias_accel_max`` (a
    split-mu yaw moment and its counter-steer break the steady-state relation) only where
    the degree reading itself asks for that much yaw. Degrees need the rad residual
    ``unit_evidence`` times the degree one (a factor 57.3 in the steer angle is ~3300 in
    the mean square: a few samples) and a degree reading that has the car neither yaw
    more than twice its steady-state rate nor accelerate sideways more than twice
    u r_kin: a car understeers, and in rad a car plowing at the limit with k times less
    yaw than its steer asks for reads as 57/k times oversteer in degrees. No ratio
    threshold on |r_kin| / |r| alone: at the limit it reaches 100 and more in rad.
    """
    braking = abs(ax_lp) >= ds[P_BIAS_AMAX]
    excited = abs(r_kin) > ds[P_YAW_EXC] and (not braking or abs(r_kin * _RAD) > ds[P_YAW_EXC])
    if excited:
        a = _gain(dt, ds[P_TAU_UNIT])
        _ema(ds, S_MS_KIN, r_kin * r_kin, a)
        _ema(ds, S_MS_YAW, yaw * yaw, a)
        _ema(ds, S_MS_AY, ay * ay, a)
    plausible_rad = ds[S_MS_YAW] < 4.0 * ds[S_MS_KIN] and ds[S_MS_AY] < 4.0 * ds[S_MS_KIN] * v * v
    k = ds[S_MS_KIN] * _RAD * _RAD
    plausible_deg = ds[S_MS_YAW] < 4.0 * k and ds[S_MS_AY] < 4.0 * k * v * v
    return _unit_test(
        r_kin - yaw,
        r_kin * _RAD - yaw,
        excited,
        plausible_rad,
        plausible_deg,
        S_CUSUM_ST,
        ds[P_YAW_EXC] ** 2,
        ds[P_UNIT_LR],
        0.0,
        True,
        ds[P_TAU_UNIT],
        math.inf,
        t,
        dt,
        ds,
    )


@njit(cache=True)
def _ay_unit(ay, ur, t, dt, ds):
    """a_y in m/s^2 or g, from a_y = u r + v_dot (:func:`_unit_test`).

    Excited: |u r| above ``ay_excitation``. The residual of the g reading is v_dot (the
    sideslip rate, up to half of u r in a lane change); that of the m/s^2 reading of a
    g signal is 0.9 u r. g is named when the m/s^2 residual is ``ay_evidence`` times the
    g one and the g reading does not exceed 2 |u r| (RMS): in m/s^2 the ratio only
    reaches that when a_y is 3-20 % of u r, a car sliding out, whose g reading (9.81
    times its a_y) would then overshoot u r. While driving straight nothing tells g
    from m/s^2 (a_y and u r both near 0; only the noise scales, which no kinematic
    relation fixes), and a g reading of a_y near 0 is also near right.
    """
    excited = abs(ur) > ds[P_AY_EXC]
    if excited:
        a = _gain(dt, ds[P_TAU_UNIT])
        _ema(ds, S_AY_MS_UR, ur * ur, a)
        _ema(ds, S_AY_MS_AY, ay * ay, a)
    plausible_ms = ds[S_AY_MS_AY] < 4.0 * ds[S_AY_MS_UR]
    plausible_g = ds[S_AY_MS_AY] * GRAVITY * GRAVITY < 4.0 * ds[S_AY_MS_UR] and abs(ay) <= AY_G_MAX
    return _unit_test(
        ay - ur,
        GRAVITY * ay - ur,
        excited,
        plausible_ms,
        plausible_g,
        S_CUSUM_AY,
        (0.2 * ds[P_AY_EXC]) ** 2,
        ds[P_AY_LR],
        ds[P_AY_CONFIRM],
        False,
        ds[P_AY_TAU],
        ds[P_AY_CLIP],
        t,
        dt,
        ds,
    )


@njit(cache=True)
def _ay_noise_scale(ay, ax, ay_ok, ax_ok, ur, t, dt, ds):
    """a_y read in g, from its noise: the sample-to-sample noise drops by the factor g.

    On a straight a_y and u r are both near 0 and no kinematic relation tells g from
    m/s^2 (:func:`_ay_unit`); what changes is the scale of the sensor's own noise. The
    first difference d of a_y is compared, sample by sample, with the reference mean
    square s^2 of the differences (an EMA over ``tau_sigma``, learnt while no change is
    suspected): the log-likelihood ratio of d ~ N(0, s^2 / g^2) against N(0, s^2),
    ln g - (g^2 - 1) d^2 / (2 s^2), is summed by a CUSUM (Page 1954); g is suspected
    when it passes ``scale_threshold`` and a_x's noise, over ``tau_residual``, has not
    dropped with it (a smoother road quiets both accelerometers, a unit change one).
    While suspected the test runs the other way round and clears when the noise comes
    back. Exact repeats (d = 0, a held CAN frame) are the stuck check's and carry no
    evidence. Learnt and tested only while u r holds still (its low-passed rate below
    ``scale_jerk`` for ``scale_quiet`` seconds; ``ur`` NaN counts as moving): a
    manoeuvre's own a_y changes are no noise; there the kinematic test
    (:func:`_ay_unit`) decides. Nor while a_y's own trend exceeds its noise: a slow
    manoeuvre that u r's gate lets through (a lane change: da_y/dt ~ 2.5 m/s^3 moves a_y
    by 0.05 m/s^2 a sample at 50 Hz against a noise of 0.005) would carry its change
    into the reference, which then seems to drop by g on the straight after it. The trend
    m is the first difference low-passed over ``tau_residual`` (the change per sample);
    a sample with m^2 above the reference s^2 is neither learnt nor tested (the reference
    is then at most doubled by a trend, far from the factor g^2 the test looks for), and
    a_x's reference is learnt likewise. Each sample's evidence counts dt / ``scale_dt`` (at
    most 1: noise samples closer than the sensor's bandwidth are not independent).
    Needs a_y's noise resolved: a signal quantised or filtered below its noise shows
    no scale. Returns whether g is suspected.
    """
    g2 = GRAVITY * GRAVITY
    if math.isfinite(ur) and math.isfinite(ds[S_NS_URLP]):
        step = _gain(dt, ds[P_TAU_RES]) * (ur - ds[S_NS_URLP])
        ds[S_NS_URLP] += step
        if abs(step) > ds[P_SCALE_JERK] * dt:
            ds[S_NS_LOUD] = t
    else:
        ds[S_NS_URLP] = ur
        ds[S_NS_LOUD] = t
    g_res = _gain(dt, ds[P_TAU_RES])
    if ay_ok and math.isfinite(ds[S_NS_AY_PREV]):
        ds[S_NS_AY_TREND] += g_res * (ay - ds[S_NS_AY_PREV] - ds[S_NS_AY_TREND])
    if ax_ok and math.isfinite(ds[S_NS_AX_PREV]):
        ds[S_NS_AX_TREND] += g_res * (ax - ds[S_NS_AX_PREV] - ds[S_NS_AX_TREND])
    if t - ds[S_NS_LOUD] < ds[P_SCALE_QUIET]:
        ds[S_NS_AY_PREV] = ay if ay_ok else math.nan
        ds[S_NS_AX_PREV] = ax if ax_ok else math.nan
        ds[S_NS_CUSUM] = 0.0
        return ds[S_NS_SUSPECT] > 0.0
    warm = ds[S_N] * ds[S_DTNOM] >= ds[P_WARMUP]
    weight = min(1.0, dt / ds[P_SCALE_DT])
    if ax_ok and math.isfinite(ds[S_NS_AX_PREV]):
        dx = ax - ds[S_NS_AX_PREV]
        dx2 = dx * dx
        mx = ds[S_NS_AX_TREND]
        if ds[S_NS_SUSPECT] == 0.0 and (not warm or mx * mx < ds[S_NS_AX_REF]):
            tau = min(ds[P_TAU_SIGMA], (ds[S_N] + 1.0) * ds[S_DTNOM])
            ref_x = ds[S_NS_AX_REF]
            ds[S_NS_AX_REF] += _gain(dt, tau) * ((min(dx2, 25.0 * ref_x) if warm else dx2) - ref_x)
        ds[S_NS_AX_SHORT] += _gain(dt, ds[P_TAU_RES]) * (dx2 - ds[S_NS_AX_SHORT])
    ds[S_NS_AX_PREV] = ax if ax_ok else math.nan
    if not ay_ok:
        ds[S_NS_AY_PREV] = math.nan
        return ds[S_NS_SUSPECT] > 0.0
    prev = ds[S_NS_AY_PREV]
    ds[S_NS_AY_PREV] = ay
    if not math.isfinite(prev):
        return ds[S_NS_SUSPECT] > 0.0
    d = ay - prev
    d2 = d * d
    suspect = ds[S_NS_SUSPECT] > 0.0
    ref = ds[S_NS_AY_REF]
    m = ds[S_NS_AY_TREND] * (GRAVITY if suspect else 1.0)  # in m/s^2, as the reference
    if warm and m * m >= ref:
        return suspect  # a_y changing by more than its noise per sample: no noise sample
    if warm and ref > 0.0 and d2 > 0.0:
        r = d2 / ref
        if suspect:  # the reference is in m/s^2; the reading now in g (r ~ 1 / g^2)
            llr = -math.log(GRAVITY) + 0.5 * (g2 - 1.0) * r
        else:
            llr = math.log(GRAVITY) - 0.5 * (g2 - 1.0) * r
        ds[S_NS_CUSUM] = max(0.0, ds[S_NS_CUSUM] + weight * llr)
        if ds[S_NS_CUSUM] > ds[P_SCALE_H]:
            quiet_x = ax_ok and ds[S_NS_AX_SHORT] < ds[S_NS_AX_REF] / GRAVITY
            if suspect or not quiet_x:
                ds[S_NS_SUSPECT] = 0.0 if suspect else 1.0
                ds[S_NS_T] = t
            ds[S_NS_CUSUM] = 0.0
    if ds[S_NS_SUSPECT] == 0.0 and ds[S_NS_CUSUM] == 0.0 and d2 > 0.0:
        tau = min(ds[P_TAU_SIGMA], (ds[S_N] + 1.0) * ds[S_DTNOM])
        ds[S_NS_AY_REF] += _gain(dt, tau) * ((min(d2, 25.0 * ref) if warm else d2) - ref)
    return ds[S_NS_SUSPECT] > 0.0


@njit(cache=True)
def _ay_ratio_step(ay, usable, t, dt, ds):
    """a_y read in g from the sample it switches: a step by the factor 1/g.

    The spike gate's level + trend predictor p of a_y (:func:`_gate_channel`) says where
    the reading should be; read as given, the innovation is e = a_y - p, read as g it is
    e_g = g a_y - p, both in innovation stds sigma. The log-likelihood ratio
    (e^2 - e_g^2) / 2 of "the reading is now in g" (Gaussian innovations) is summed by a
    CUSUM (Page 1954), each sample's share clipped to ``ratio_clip``; g is named
    (:func:`_unit_test`'s state 2: converted and flagged, at once: the step is seen on
    the samples themselves, unlike a car sliding out, which reads like g on the
    kinematics for a moment and is therefore first excluded for ``ay_confirm``) when the
    sum passes ``ratio_threshold`` and the g reading stays below ``AY_G_MAX``. The
    kinematic test un-names it on the evidence the other way round, as any g. In m/s^2 the
    ratio is almost always negative (e_g ~ (g - 1) p / sigma + g e); a spike moves the
    reading away from p / g as much as from p; a switch while cornering gives a large
    ratio on each sample that the gate holds its prediction (two to three samples), on a
    straight (p ~ 0) nearly none, where the noise-scale test decides
    (:func:`_ay_noise_scale`). Physical a_y falls to 1/g of itself only for a sample or
    two (a fast steer reversal read by an IMU ahead of the CG, r_dot x): the threshold
    asks for three. Only while a_y is taken as m/s^2 and warm.
    """
    warm = ds[S_N] * ds[S_DTNOM] >= ds[P_WARMUP]
    if (
        not (usable and warm and math.isfinite(ay))
        or ds[S_UNIT_AY] >= 1.0
        or ds[S_NS_SUSPECT] > 0.0
    ):
        ds[S_RATIO_CUSUM] = 0.0
        return
    pred = ds[S_LEVEL + AY] + ds[S_TREND + AY] * dt
    sigma = max(math.sqrt(ds[S_VAR + AY]), ds[P_FLOOR + AY])
    e_as = (ay - pred) / sigma
    e_g = (GRAVITY * ay - pred) / sigma
    llr = min(0.5 * (e_as * e_as - e_g * e_g), ds[P_RATIO_CLIP])
    ds[S_RATIO_CUSUM] = max(0.0, ds[S_RATIO_CUSUM] + llr)
    if ds[S_RATIO_CUSUM] > ds[P_RATIO_H] and abs(ay) <= AY_G_MAX:
        ds[S_UNIT_AY] = 2.0
        ds[S_UNIT_AY + 1] = t
        ds[S_CUSUM_AY] = 0.0
        ds[S_RATIO_CUSUM] = 0.0


@njit(cache=True)
def detector_kernel(z, t, ok, present, ds, work):
    """Run every detector on one sample; clear ``ok`` of what they exclude.

    Parameters
    ----------
    z : ndarray, shape (C,)
        Channel values in ``tireforce.sensors.CHANNELS`` order [SI].
    t : float
        Time stamp [s] (NaN if missing).
    ok : ndarray of bool, shape (C,)
        Usable channels after the plausibility guard; updated in place.
    present : ndarray of bool, shape (C,)
        Channels the stream carries.
    ds : ndarray, shape (N_DETECTOR,)
        Parameters and state (:func:`detector_array`); the state is updated in place.
    work : ndarray, shape (N_DETECTOR_WORK,)
        Scratch space.

    Returns
    -------
    int
        Flag bits of :data:`tireforce.types.FLAG_BITS`.
    """
    dt, flags = _sample_time(t, ds)
    if flags & _REINIT:
        dt_keep = ds[S_DTNOM]
        t_keep = ds[S_TPREV]
        reset_state(ds)
        ds[S_DTNOM] = dt_keep
        ds[S_TPREV] = t_keep
        ds[S_GAP_T] = t
    if math.isfinite(t) and t - ds[S_GAP_T] < ds[P_GAP_SETTLE]:
        flags |= _GAP
    if flags & _GAP:
        flags |= _MISSING
    tt = t if math.isfinite(t) else ds[S_TPREV]
    # ---- spikes and stuck channels (the lateral pair's predictors first take the steer's
    # response as their input)
    _steer_feedthrough(z, ok, tt, dt, ds)
    _stuck_references(z, ok, dt, ds)
    nu = work[W_NU : W_NU + C]
    nu_wheel = work[W_NU_WHEEL : W_NU_WHEEL + 4]
    for i in range(C):
        gated = ds[P_GATED + i] != 0.0 and present[i]
        wheel = i >= OMEGA and i < OMEGA + 4
        floor = _wheel_gate_floor(i - OMEGA, tt, dt, ds) if wheel else 0.0
        nu[i] = _innovation(i, z[i], ok[i], dt, ds, floor) if gated else 0.0
        if wheel:  # in the wheel's own std: the same innovation unless its gate is widened
            nu_wheel[i - OMEGA] = (_innovation(i, z[i], ok[i], dt, ds, 0.0)
                                   if gated and floor > 0.0 else nu[i])  # fmt: skip
    # ---- a_y switching to g: a step by the factor 1/g against its own prediction (before
    # the gate moves the predictor)
    if present[AY] and ds[P_GATED + AY] != 0.0:
        _ay_ratio_step(z[AY], ok[AY], tt, dt, ds)
    for i in range(C):
        if ds[P_GATED + i] == 0.0 or not present[i]:
            continue
        # a_x + wheels and yaw rate + a_y: a corroborated jump starts a transient
        trans = S_TRANS_Y if i == YAW_RATE or i == AY else S_TRANS_X
        shared = _corroborated(i, nu, nu_wheel, ds)
        linked = shared > 0 and abs(nu[i]) > ds[P_GATE]
        if linked:
            ds[trans] = tt
            # after one wheel's tire (a brake pulse's ramp) a_x rings on in the sign of its
            # jump only (the tire link's a_x and wheel jumps share it): a spike of either
            # sign in the ringing would pass unchecked
            if trans == S_TRANS_X:
                ds[S_TRANS_AXSGN] = 0.0 if shared == 2 else (1.0 if nu[i] > 0.0 else -1.0)
        ringing = tt - ds[trans] < ds[P_TRANSIENT]
        if ringing and i == AX and not linked and ds[S_TRANS_AXSGN] * nu[i] < 0.0:
            ringing = False
        floor = _wheel_gate_floor(i - OMEGA, tt, dt, ds) if i >= OMEGA and i < OMEGA + 4 else 0.0
        widen = ds[P_AY_STEER_GATE] * abs(ds[S_FF_STEP]) if i == AY else 0.0
        gate = _yaw_gate(nu, ok, ds) if i == YAW_RATE else ds[P_GATE]
        known, moved = _reference_moved(i, ds)
        f = _gate_channel(
            i, z[i], ok[i], tt, dt, ds, linked or ringing, floor, widen, gate, known, moved
        )
        if f > 0:
            ok[i] = False
            flags |= f | _IMPLAUSIBLE
    for k in range(4):
        ds[S_NUW_PREV + k] = nu_wheel[k]
    _learn_references(ok, dt, ds)
    # ---- filtered a_x (for the brake evidence of the wheel check)
    if ok[AX]:
        if ds[S_N] < 1.0:
            ds[S_AXLP] = z[AX]
        else:
            ds[S_AXLP] += _gain(dt, ds[P_TAU_RES]) * (z[AX] - ds[S_AXLP])
    wf, v_ref, n_ok = _wheels(z, ok, present, tt, dt, ds[S_AXLP], ds, work)
    ds[S_VREF_PREV] = v_ref
    # ---- a_y read in g, from its noise scale (what a straight can tell)
    ur_now = v_ref * z[YAW_RATE] if ok[YAW_RATE] else math.nan
    ay_scale = _ay_noise_scale(z[AY], z[AX], ok[AY], ok[AX], ur_now, tt, dt, ds)
    flags |= wf
    # ---- standstill and reversing
    at_rest = n_ok >= 2 and abs(ds[S_AXLP]) < ds[P_STAND_AX]
    mean_w = 0.0
    for k in range(4):
        if ok[OMEGA + k]:
            mean_w += z[OMEGA + k] * ds[P_RADIUS] / max(n_ok, 1)
            if abs(z[OMEGA + k]) * ds[P_RADIUS] >= ds[P_STAND_V]:
                at_rest = False
    if present[U_GPS] and ok[U_GPS] and abs(z[U_GPS]) >= ds[P_STAND_V]:
        at_rest = False
    if at_rest:
        flags |= _STAND
    reversing = False
    if present[U_GPS] and ok[U_GPS]:
        reversing = z[U_GPS] < -ds[P_REVERSE_V]
    elif n_ok >= 2:
        reversing = mean_w < -ds[P_REVERSE_V]
    # unsigned wheel-speed sensors: backwards, the rear wheel-speed difference
    # R (omega_rr - omega_rl) / T_r (Eq. 10) turns against the gyro's yaw rate
    slow = abs(mean_w) < ds[P_REVERSE_MAX]  # nobody reverses at speed: limit handling does
    if (
        slow
        and ok[OMEGA + 2]
        and ok[OMEGA + 3]
        and ok[YAW_RATE]
        and ds[S_AXLP] > 0.5 * ds[P_BRAKE_AX]
    ):
        r_ws = ds[P_RADIUS] * (z[OMEGA + 3] - z[OMEGA + 2]) / ds[P_TRACK_R]
        if abs(r_ws) > ds[P_YAW_EXC] and abs(z[YAW_RATE]) > ds[P_YAW_EXC]:
            agree = 1.0 if r_ws * z[YAW_RATE] > 0.0 else -1.0
            ds[S_REV_EV] += _gain(dt, ds[P_TAU_SCALE]) * (agree - ds[S_REV_EV])
    if mean_w <= 0.0 or at_rest or not slow:
        ds[S_REV_EV] = max(ds[S_REV_EV], 0.0)
    if ds[S_REV_EV] < -0.5:
        reversing = True
    if reversing:
        flags |= _REVERSE | _IMPLAUSIBLE
    # ---- bias steps: a_x against dv/dt, a_y against u r (same low-pass on both sides)
    if math.isfinite(v_ref):
        g = _gain(dt, ds[P_TAU_RES])
        first = ds[S_N] < 1.0 or ds[S_VLP] == 0.0
        gx = _gain(dt, ds[P_TAU_BIAS])
        dv = _bias_reference_rate(v_ref, first, gx, dt, ds)
        ur = v_ref * z[YAW_RATE] if ok[YAW_RATE] else math.nan
        gps = present[U_GPS] and ok[U_GPS]
        spread = _reference_spread(work, ok, v_ref, gps) if n_ok >= 3 else 0.0
        ds[S_SPREAD] += g * (spread - ds[S_SPREAD]) if n_ok >= 3 else 0.0
        eligible = (
            not first
            and v_ref > ds[P_BIAS_SPEED]
            and n_ok >= 3
            # wheels that disagree: a slip transient, or a car sliding (the front wheels'
            # speeds turn with the steer against the sideslip; a_x = u_dot - v r then)
            and ds[S_SPREAD] < ds[P_SPREAD] * v_ref
            # hard braking or a launch, judged on the reference speed's rate alone: a_x is
            # the channel under test (a bias that lifts it over the limit would hide itself)
            and abs(dv) < ds[P_BIAS_AMAX]
            and abs(ds[S_AYR]) < ds[P_BIAS_AYMAX]
            and not (wf & _WHEEL)
            and not reversing
        )
        if ok[AX]:
            _bias_lowpass(z[AX], first, gx, S_AXR, S_AXR2, ds)
        if math.isfinite(ur) and ok[AY]:
            ds[S_AYR] += g * (z[AY] - ds[S_AYR])
            ds[S_URLP] += g * (ur - ds[S_URLP])
        if eligible:
            ds[S_NBASE] += dt
        if (
            eligible
            and ok[AX]
            and _cusum(ds[S_AXR2] - dv, S_BASE_X, S_CPX, S_CNX, S_ALARM_X, S_MEAN_X, True, dt, ds)
        ):
            ok[AX] = False
            flags |= _BIAS | _IMPLAUSIBLE
        elif ds[S_ALARM_X] > 0.0:
            ok[AX] = False
            flags |= _BIAS | _IMPLAUSIBLE
        # a_y - u r = v_dot, zero only in straight running: compare a_y there alone
        straight = abs(ds[S_URLP]) < 0.5 and abs(ds[S_AYR]) < 1.0
        if not straight:
            ds[S_STRAIGHT_T] = math.nan
        elif not math.isfinite(ds[S_STRAIGHT_T]):
            ds[S_STRAIGHT_T] = tt
        straight = straight and tt - ds[S_STRAIGHT_T] >= ds[P_STRAIGHT]
        unit_ay = ds[S_UNIT_AY] > 0.0 or ay_scale  # a unit change is the unit check's
        ay_eligible = eligible and straight and math.isfinite(ur) and ok[AY] and not unit_ay
        if ay_eligible and _cusum(
            ds[S_AYR] - ds[S_URLP], S_BASE_Y, S_CPY, S_CNY, S_ALARM_Y, S_MEAN_Y, True, dt, ds
        ):
            ok[AY] = False
            flags |= _BIAS | _IMPLAUSIBLE
        elif ds[S_ALARM_Y] > 0.0 and not unit_ay:
            ok[AY] = False
            flags |= _BIAS | _IMPLAUSIBLE
        # ---- unit changes: a_y on u r, yaw rate on the steady-state yaw rate of delta
        if math.isfinite(ur) and ok[AY] and not first and v_ref > ds[P_BIAS_SPEED]:
            _ay_unit(z[AY], ur, tt, dt, ds)
        # the steer unit is judged on the raw angles, those the guard rejects as above
        # its rad limit included: such a reading is the evidence for degrees
        steer_seen = math.isfinite(z[DELTA_FL]) and math.isfinite(z[DELTA_FR])
        if ok[YAW_RATE] and steer_seen and v_ref > ds[P_BIAS_SPEED]:
            delta = 0.5 * (z[DELTA_FL] + z[DELTA_FR])
            r_kin = steady_state_yaw_rate(v_ref, delta, ds[P_WHEELBASE], ds[P_KUS])
            ay = z[AY] if ok[AY] else 0.0
            _steer_unit(r_kin, z[YAW_RATE], v_ref, ay, ds[S_AXLP], tt, dt, ds)
    if ok[AY] and abs(z[AY]) > AY_G_MAX and (ds[S_UNIT_AY] >= 1.0 or ay_scale):
        # read as g this would be a car cornering above 1.5 g: the signal is in m/s^2
        # after all (an ice car spinning out reads a_y << u r, like g, for a while)
        ds[S_UNIT_AY] = 0.0
        ds[S_CUSUM_AY] = 0.0
        ds[S_NS_SUSPECT] = 0.0
        ds[S_NS_CUSUM] = 0.0
        ay_scale = False
    if ds[S_UNIT_AY] >= 1.0 and ok[AY]:
        flags |= _UNIT | _IMPLAUSIBLE
        if ds[S_UNIT_AY] >= 2.0:  # g, confirmed: converted (a flagged, degraded estimate)
            z[AY] = z[AY] * GRAVITY
        else:  # suspected: excluded (a car sliding out on ice reads like g for a moment)
            ok[AY] = False
    elif ay_scale and ok[AY]:  # its noise dropped by the factor g: converted, flagged
        flags |= _UNIT | _IMPLAUSIBLE
        z[AY] = z[AY] * GRAVITY
    if ds[S_UNIT_ST] >= 2.0:  # degrees: converted, flagged (a degraded estimate)
        flags |= _UNIT | _IMPLAUSIBLE
        for i in (DELTA_FL, DELTA_FR):
            if math.isfinite(z[i]):
                z[i] = z[i] * _RAD
                # converted, back inside the guard's range: usable again (the guard's
                # only other reason to reject a steer angle is NaN)
                ok[i] = present[i] and abs(z[i]) <= ds[P_STEER_LIM]
    ds[S_N] += 1.0
    return flags


@njit(cache=True)
def detector_run_kernel(Z, T, OK, present, ds, FLAGS):
    """:func:`detector_kernel` over every row of ``Z`` (n, C); ``OK`` updated in place."""
    work = np.zeros(N_DETECTOR_WORK)
    for i in range(Z.shape[0]):
        FLAGS[i] = detector_kernel(Z[i], T[i], OK[i], present, ds, work)


class FaultDetector:
    """The detectors on their own (without the EKF), per sample or over arrays.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default.
    settings : DetectorSettings, optional
    """

    def __init__(self, vehicle=None, settings: DetectorSettings | None = None) -> None:
        self.vehicle = vehicle
        self.settings = settings

    def reset(self) -> None:
        """Start a new stream."""
        from tireforce.params import load_vehicle

        vehicle = self.vehicle if self.vehicle is not None else load_vehicle()
        self.ds_ = detector_array(vehicle, self.settings)
        self._work = np.zeros(N_DETECTOR_WORK)

    def step(self, z: np.ndarray, t: float, ok: np.ndarray, present: np.ndarray) -> int:
        """One sample (``ok`` updated in place); returns the flag bits."""
        if not hasattr(self, "ds_"):
            self.reset()
        return int(detector_kernel(z, float(t), ok, present, self.ds_, self._work))

    def run(self, Z: np.ndarray, T: np.ndarray, OK: np.ndarray, present: np.ndarray):
        """Continue the stream over arrays; returns the flag bits per row (``OK`` in place)."""
        if not hasattr(self, "ds_"):
            self.reset()
        flags = np.zeros(Z.shape[0], dtype=np.int64)
        detector_run_kernel(
            np.ascontiguousarray(Z, dtype=float), np.asarray(T, float), OK, present, self.ds_, flags
        )
        return flags
