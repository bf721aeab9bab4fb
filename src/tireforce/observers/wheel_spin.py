"""Longitudinal tire forces from the wheel-spin equation, or from the body's m a_x.

With hub torques (design note S36), per wheel

    I_w dω/dt = T - c_rr Fz R_eff - R_eff Fx   =>   Fx = (T - c_rr Fz R_eff - I_w dω/dt) / R_eff

(the rolling resistance times tanh(ω R_eff / :data:`ROLLING_SPEED`): it opposes the rolling
and is 0 at rest)

with dω/dt from a Kalman filter on (ω, dω/dt) (:mod:`tireforce.observers.rate_filter`). That
filter is the random-walk Fx filter of S36 written in the spin speed, driven by the torque
input: the tire force follows a change of the hub torque (linear between its samples,
:func:`lag_step`) through a first-order lag of
time constant tau_t = I_w v / (R^2 C_x) + sigma_x / v (the wheel-tire mode of the spin
equation with Fx = C_x kappa, plus the tire's longitudinal relaxation length sigma_x over the
speed v; Pacejka 2012, sec. 7.2), so the part of the torque the tire has not yet taken,
h = T/R - lag(T/R), accelerates the wheel: the filter's rate I_w dω/dt / R is h plus a random
walk (the white-jerk model with h as a known input). Its time constant is in seconds, so a
wheel-speed quantisation step LSB moves Fx by at most about I_w LSB / (R tau), whatever the
sample rate.

Hub motors report their own torque only: the friction brakes (blended in beyond what the
motors regenerate) and the stability control's single-wheel brake pulses are missing from T.
Their force is what the body's x balance lacks, B = sum_i cos(d_i) (T_i - I_w dω_i/dt) / R_i
- c_rr sum_i cos(d_i) rho_i Fz_i - X (X = m a_x + drag + sin(d) m b / l a_y, below), less a
dead band (:data:`BRAKE_BAND` m g, plus :data:`BRAKE_STEER_BAND` of the steer term: the
front axle's lateral force in X is the steady one; in quadrature with
:data:`BRAKE_NOISE_BAND` m sigma_ax, the accelerometer's white noise learnt online from a_x,
:func:`ax_noise_update`: the brakes only take force, so the deficit's positive part would
rectify that noise into false brake pulses). With the GPS/INS speed it is taken from
the wheels whose slip says they carry it (:func:`brake_by_slip`: a wheel braked by a torque
the estimate lacks rolls at a lower slip than its estimated force needs), else spread by the
brake balance (:data:`BRAKE_FRONT_SHARE`) while the body decelerates.

The rolling resistance coefficient is identified online with hub torques: while the car
cruises (the free-rolling test below, the hub torques not braking) the same balance is
c_rr sum_i cos(d_i) rho_i Fz_i, averaged with forgetting (:data:`CRR_TIME_CONSTANT`) over a
prior of the vehicle file's value weighted :data:`CRR_PRIOR` seconds; so a car (or a
simulator) with less rolling resistance than its data sheet's is not penalised. The
accelerometer's constant bias enters that balance for the whole drive and does not average
out: the evidence's gain is capped at 1 / (1 + rho^2) (:data:`CRR_AX_BIAS_SD`,
:data:`CRR_PRIOR_SD`), so an a_x offset is not read as rolling resistance in full.

R_eff, the effective rolling radius, is estimated online per wheel while the wheel rolls free
(hub force, |a_x|, |a_y|, yaw rate and steer small, speed above :data:`FREE_ROLL_SPEED`):
R = sum(u_w ω) / sum(ω^2) with exponential forgetting (time constant ``radius_time_constant``)
and a prior of the vehicle file's ``wheel_radius``, u_w = u - r y_i the wheel-centre speed
from the GPS/INS speed u. Without u the nominal radius stays. The spin inertia I_w and c_rr
come from the vehicle file (``wheel_inertia``, documented default 1.2 kg m^2;
``rolling_resistance``, 0.012).

Without hub torques the body equation sum Fx = m a_x + rho c_d A u|u|/2 =: X (S17 at small
steer, a_x the planar acceleration) gives the sum (filtered against the accelerometer's
noise, :data:`TORQUE_FREE_NOISE_TIME`, its random walk adapted only where the innovations'
excess is significant, :data:`TORQUE_FREE_NOISE_MARGIN`); two splits over the wheels (observer setting
``torque_free_split``):

``"torque-share"`` (the default, chosen on validation runs): the spin equation still holds per
wheel, T_i = R_i (Fx_i + rho_i c_rr Fz_i) + I_w dω_i/dt, and the unknown torques follow the
powertrain's fixed shares, T_i = s_i T: an open differential (or equal hub motors) gives both
wheels of an axle the same torque, friction brakes a fixed front/rear balance, so
s = (f/2, f/2, (1-f)/2, (1-f)/2) with f the front share of the drive (X + inertia > 0) or of
the brakes. Summing the spin equations over the wheels,

    T = (X + sum_i (I_w dω_i/dt / R_i + rho_i c_rr Fz_i)) / sum_i (s_i / R_i),
    Fx_i = s_i T / R_i - I_w dω_i/dt / R_i - rho_i c_rr Fz_i,

(with the steer angle d the front wheels enter the sum by cos d and the front axle's lateral
force, m b / l a_y, adds sin d m b / l a_y to X: :data:`STEER_DRAG`, chosen on validation runs,
mean Fx NRMS 23.25 / 20.99 % -> 18.81 / 24.17 % on sedan-mf / randomised, 10 of 12 runs better)

so a wheel that spins up or locks takes its inertia term (the slip controller's wheel) and no
slip ratio enters the force itself (no wheel-speed quantisation through kappa). The shares f
are learned online from the slip (with GPS/INS speed u, above :data:`FREE_ROLL_SPEED`, while
|X| > :data:`SHARE_FORCE_MIN` m g, each |kappa_i| clipped at :data:`SHARE_SLIP_MAX`: past the
peak of the force-slip curve the force grows no more with the slip): the front
part of the force read from a tire of load-proportional slip stiffness, sum_front Fz_i kappa_i
/ sum Fz_i kappa_i, averaged over the drive (or braking) samples with weight
sum Fz_i kappa_i / (:data:`SHARE_SLIP_REF` sum Fz_i) per second, exponential forgetting
``share_time_constant`` and a prior of ``share_prior`` seconds at the documented defaults
:data:`DRIVE_FRONT_SHARE` (0.5: the layout unknown, between front and rear drive) and
:data:`BRAKE_FRONT_SHARE`. A driven axle is told from an undriven one by its slip under
traction (an undriven wheel rolls at kappa about 0). Without u the defaults stay.

``"load-slip"`` (the earlier rule): each wheel's rolling resistance -c_rr Fz_i and the rest,
the drive or brake force F, shared in proportion to Fz_i (max(sgn(F) kappa_i, 0) + kappa_0):
a tire of load-proportional slip stiffness, kappa_i = (ω_i R_i - u_w) / u_w the slip ratio
from the filtered spin speed and the calibrated radius (with GPS/INS speed u; without it, or
with kappa_0 = 0, the split is by load alone).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.observers import rate_filter as rf
from tireforce.params import load_vehicle

#: Default time constant of the spin-acceleration filter [s] (chosen on validation runs).
SPIN_TIME_CONSTANT = 0.05
#: Wheel-speed noise density the filter assumes, (0.05 rad/s)^2 x 0.01 s [rad^2/s].
SPIN_NOISE_DENSITY = 0.05**2 * 0.01
#: Longitudinal relaxation length of the tire [m]: of the order of 0.1-0.3 m for passenger
#: tires (Pacejka 2012, sec. 7.2; tireforce's simulator tire: 0.15 m); chosen on validation.
RELAXATION_LENGTH = 0.15
#: Slip ratio below which the torque-free split tends to the load split [-]; 0: load only.
SPLIT_SLIP_RATIO = 0.005
#: Torque-free splits (observer setting ``torque_free_split``) and their kernel codes.
TORQUE_FREE_SPLITS = {"torque-share": 1, "load-slip": 0}
#: Default torque-free split (chosen on validation runs; see the module docstring).
TORQUE_FREE_SPLIT = "torque-share"
#: Prior front share of the drive torque [-]: 0.5, the layout unknown (front-driven 1,
#: rear-driven 0); learned from the slip under traction.
DRIVE_FRONT_SHARE = 0.5
#: Prior front share of the brake torque [-]: passenger-car brake balances lie near 0.6-0.75
#: (the front axle takes the load transfer); learned from the slip under braking.
BRAKE_FRONT_SHARE = 0.65
#: Forgetting time constant of the learned shares [s] and the prior's weight [s] (chosen on
#: validation runs: 3 s / 0.5 s against 10 s / 1 s and 30 s / 2 s; the regenerative and
#: friction brakes blend with the deceleration, so the brake share moves).
SHARE_TIME_CONSTANT = 3.0
SHARE_PRIOR = 0.5
#: Share learning only while |X| exceeds this fraction of m g [-] (the slip then stands well
#: above the radius calibration's error, ~1e-3); each |kappa| clipped at SHARE_SLIP_MAX [-]
#: (about the peak slip of a passenger tire: a wheel the slip controller holds past it still
#: carries about its peak force), or with SHARE_SLIP_CLIP False no learning while any
#: |kappa| exceeds it (the two alike on validation runs: 23.25 / 20.99 % against
#: 23.32 / 20.88 % mean Fx NRMS on sedan-mf / randomised).
SHARE_FORCE_MIN = 0.1
SHARE_SLIP_MAX = 0.05
SHARE_SLIP_CLIP = True
#: The steered wheels' lateral forces in the body's x balance: sum cos(d_i) Fx_i = X +
#: sin(d_f) Fy_front, Fy_front = m b / l a_y the front axle's steady lateral force (S17 with
#: the steer angle kept); False: the small-steer balance sum Fx_i = X.
STEER_DRAG = True
#: Slip ratio normalising the share evidence's weight [-].
SHARE_SLIP_REF = 0.01
#: Wheel-centre speed over which the rolling resistance builds up, c_rr Fz tanh(ω R / v) [m/s]:
#: it opposes rolling and vanishes at rest (a car standing still feels no rolling resistance).
ROLLING_SPEED = 0.3
#: Rolling resistance identified online (with hub torques): the body balance minus the spin
#: equations' sum while the car cruises (calm as for the radius, the powertrain not braking)
#: is c_rr times the rolling loads; forgetting time constant [s] and the vehicle file's
#: value's weight [s of cruising]. On 12 sedan-mf validation runs (standalone force
#: observer, runs of peak |Fx| >= 200 N) a tie with the file's value kept (mean Fx NRMS
#: 9.41 / 11.11 / 4.10 / 3.43 % against 9.40 / 11.10 / 4.10 / 3.43 %, brake deficit off);
#: an accelerometer tilt of 0.1 deg moves it by ~15 %, so gentle runs (peak < 200 N) lose a
#: few N; a plant with less rolling resistance than its data sheet's gains (DECISIONS
#: "spin_rolling" re-decides it on validation). With the bias floor (CRR_AX_BIAS_SD, below)
#: the protocol's validation runs (sedan-mf seed 0, the full estimator): 5.989 % mean Fx
#: NRMS against 5.985 % without it and 5.994 % with the file's value kept; the 10-min soak
#: log (benchmarks/bench_soak.py build_log(10)) 7.05 % against 10.45 % and 6.56 %.
CRR_TIME_CONSTANT = 60.0
CRR_PRIOR = 5.0
#: Largest rolling resistance coefficient the identification returns [-].
CRR_MAX = 0.05
#: The cruising balance's error that does not average out: the accelerometer's constant
#: bias b (its offset and mounting tilt, not its white noise) enters the balance as m b for
#: the whole drive, i.e. as b / g of rolling resistance; a 1-h soak drive (150-s segments,
#: a new bias each) read it as c_rr and moved Fx by +30 N a segment (NRMS 6.56 -> 10.45 %).
#: The identification is the posterior mean of c_rr with the file's value a prior of spread
#: CRR_PRIOR_SD [-] (passenger-car tires lie within about 0.007-0.015 on a sealed road,
#: Gillespie 1992 ch. 4 / Wong 2008 ch. 1: 0.003 about a data sheet's value) and the
#: evidence's error the white part (weight CRR_PRIOR seconds against the prior) plus the
#: bias floor CRR_AX_BIAS_SD / g [-], CRR_AX_BIAS_SD [m/s^2] an automotive MEMS
#: accelerometer's offset after calibration (about 5 mg; a 0.3 deg tilt): the evidence's
#: gain K = W / (W (1 + rho^2) + w0), rho = CRR_AX_BIAS_SD / (g CRR_PRIOR_SD), tends to
#: 1 / (1 + rho^2) (0.26) however long the car cruises. CRR_AX_BIAS_SD 0: the earlier
#: estimate (gain to 1).
CRR_PRIOR_SD = 0.003
CRR_AX_BIAS_SD = 0.05
#: The brake deficit's resistive offset from the mass observer (observer setting
#: ``spin_offset``): the body's x balance without brakes, sum_i cos(d_i) (T_i - I_w
#: dω_i/dt) / R_i - X, is the rolling resistance, the drag's error and the accelerometer's
#: bias times m, the offset c_0 the mass observer identifies with the mass
#: (:mod:`tireforce.observers.mass`, cruising samples pin it). With the setting the deficit
#: subtracts w c_0 + (1 - w) c_rr sum_i cos(d_i) rho_i Fz_i (the file's resistive model,
#: with the identified c_rr), w = 1 - sigma_c^2 / sigma_0^2 clipped to [0, 1] the share of
#: c_0's information that is evidence (sigma_0 the prior's, :func:`offset_prior_sd`): where
#: c_0 is identified it replaces the file's model (an accelerometer bias is not read as
#: brake force), where not it is the file's model. False: the file's model alone.
SPIN_OFFSET = False


#: The friction brakes (with hub torques): hub motors report their own torque only, so the
#: friction-brake and stability-control brake torques are missing from T. The body balance
#: gives their sum, B = sum_i cos(d_i) Fx_i(spin) - X - c_rr sum_i cos(d_i) rho_i Fz_i (X the
#: body force, STEER_DRAG), less a dead band BRAKE_BAND m g [N]; it is taken from the wheels
#: whose slip says they carry it (with GPS/INS speed u, :func:`brake_by_slip`), else spread
#: by the brake balance (BRAKE_FRONT_SHARE) while the body decelerates. Chosen on 12 sedan-mf
#: validation runs (standalone force observer, mean Fx NRMS over the wheels, evidence power
#: 1, no steer band): hub torques alone 7.31 %; B low-passed 0.1 / 0.05 / 0.02 / 0.01 s 6.17 /
#: 5.74 / 5.38 / 5.21 %, not low-passed (the spin filter's own) 5.08 %; band 0 / 0.005 / 0.01
#: m g 5.30 / 5.21 / 5.33 % at 0.01 s. DECISIONS "spin_brake" re-decides it on validation.
BRAKE_DEFICIT = True
BRAKE_BAND = 0.005
#: The dead band grows by this fraction of the steer term sin(d) m b / l |a_y| [-]: the front
#: axle's lateral force is the steady one (no yaw acceleration, the file's mass), so in a
#: steered manoeuvre the x balance is only that good. Set from the physics, not tuned: on an
#: ISO 3888-2 lane change of a brush-tire plant 12 % heavier than its file (no brakes) it
#: takes the deficit's false front forces from 70 / 62 N RMSE to 13 / 29 N (hub torques
#: alone 8 / 10 N); on the validation runs it costs 5.08 -> 5.19 %.
BRAKE_STEER_BAND = 0.3
#: The slip evidence's weights: 1, as they are; p > 1, less the smallest wheel's (a common
#: slip excess: a soft or saturated tire on all four) and raised to the power p, so the wheel
#: the brake acts on takes it. Chosen on the validation runs: p = 1 / 2 / 3 gave 5.19 / 4.89 /
#: 4.81 % mean Fx NRMS.
BRAKE_EVIDENCE_POWER = 3.0
#: The slip evidence low-passed over this time [s] before it chooses the wheels (0: as read).
#: Measured for the quantisation goal (issue 12): on sedan-brush-test-s2-001 a stability-
#: control pulse on the front right wheel at 14.0 s makes the full estimator's per-sample
#: choice switch the deficit between the front wheels, and a yaw-rate quantisation of 0.1
#: deg/s moves that choice (Fx fr 2.69 % of the static load; the standalone force observer
#: on the same inputs 0.02 %: the switch is fed by an upstream stage). Low-passed 0.02 /
#: 0.05 / 0.1 s the move falls to 2.12 / 1.47 / 1.21 % there, but on the protocol's
#: validation runs (sedan-mf seed 0) mean Fx NRMS rises 5.985 -> 6.207 / 6.336 / 6.575 %
#: (the brakes act within the spin filter's time) while their quantisation move is already
#: 0.22 % at most: left off.
BRAKE_EVIDENCE_TIME = 0.0
#: How long after the last a_x the input guard accepted the brake deficit still reads the
#: bridged a_x [s]: the accelerometer bridge (:mod:`tireforce.observers.stage`) holds the
#: last good reading's offset to the kinematics u' - v r over its anchor time
#: (``BRIDGE_ANCHOR_TIME``, 0.2 s), so a short rejection (a spike) is bridged by a good
#: reading; past it a_x is the kinematics alone (a differentiated speed) or a reading the
#: guard found biased, and m a_x at full gain would be false brakes: Fx is the hub
#: torques' alone until a_x is accepted again.
BRAKE_AX_HOLD = 0.2
#: The accelerometer's own noise in the x balance: m a_x enters it at full gain, so a
#: sample's noise sigma_ax [m/s^2] is m sigma_ax newtons of false force (0.15 m/s^2 on a
#: 1500 kg car: 225 N a sample). sigma_ax is estimated online and causally from the
#: measured a_x's second differences, E[(a_k - 2 a_(k-1) + a_(k-2))^2] = 6 sigma_ax^2 for
#: white noise on a signal smooth over two samples (:func:`ax_noise_update`): a running
#: mean over the first AX_NOISE_TIME seconds, then an exponential mean over AX_NOISE_TIME
#: [s]; past AX_NOISE_WARMUP [s] each squared difference is clipped at AX_NOISE_CLIP^2 times
#: the estimate (a manoeuvre's jerk or a spike the guard let through does not inflate it).
#: Until the first estimate the noise is AX_NOISE_PRIOR [m/s^2] (a MEMS accelerometer's
#: white noise at 100 Hz, of the order of 0.05 m/s^2). In the estimator the observer reads
#: the ride model's planar a_x, whose noise is slightly coloured (lag-1 correlation ~0.3):
#: there the second differences see ~0.8 of its standard deviation (BRAKE_NOISE_BAND was
#: chosen with this estimate).
AX_NOISE_TIME = 5.0
AX_NOISE_WARMUP = 1.0
AX_NOISE_CLIP = 3.0
AX_NOISE_PRIOR = 0.05
#: The brake deficit's significance (with hub torques): the brakes only take force, so a
#: deficit read through its positive part rectifies the accelerometer's noise into false
#: brake pulses (a sample's noise m sigma_ax against the dead band BRAKE_BAND m g: 225 N
#: against 74 N at 0.15 m/s^2 on a 1500 kg car). The dead band is that of two independent
#: errors, sqrt(band^2 + (k m sigma_ax)^2), band the model's (BRAKE_BAND, BRAKE_STEER_BAND),
#: k = BRAKE_NOISE_BAND [-] (0: the model's band alone): a deficit within k noise standard
#: deviations is not significant. Chosen on validation runs (the 4 + 4 sedan-mf and
#: randomised validation runs of seed 0, and the sedan-mf validation runs of seeds 0 and 1
#: simulated with each sensor grade: default, mtig710, real-test, automotive; the mean of
#: the six sets' DECISIONS Fx criterion): k = 0 / 1 / 2 / 3: 6.690 / 6.636 / 6.605 / 6.622 %
#: (sedan-mf 5.99 % all; real-test 6.76 -> 6.32 %); the bands added (not in quadrature)
#: 6.632 / 6.655 / 6.709 %; the deficit also low-passed over 0.01 / 0.02 s 6.58 / 6.60 % but
#: sedan-mf 6.03 / 6.12 % (the brakes act within the spin filter's time). The protocol's
#: own validation runs (sedan-mf seed 0: three of its four with the quiet MTi-G-710) tie:
#: 5.99365 % against 5.99372 % for k = 0. DECISIONS "spin_brake_noise" re-decides it.
BRAKE_NOISE_BAND = 2.0
#: Without hub torques the body force X = m a_x + drag is split over the wheels as it is:
#: the accelerometer's noise is m sigma_ax of false Fx a sample, shared by the four wheels.
#: X is filtered as a random walk seen through that white noise (:func:`adaptive_mean`): a
#: Kalman filter whose random walk's intensity is matched to the innovations, their mean
#: square over TORQUE_FREE_NOISE_TIME [s] less the noise's and the estimate's variance
#: (covariance matching, Mehra 1972): on a straight X is averaged, in a manoeuvre it follows
#: the reading; with a quiet accelerometer it is the reading. A fixed low-pass lags the
#: manoeuvres (0.02 / 0.05 s: mean Fx NRMS over the six validation sets above, without hub
#: torques, 12.60 -> 12.88 / 13.66 %); the adaptive one 12.40 / 12.39 / 12.40 / 12.43 % at
#: 0.05 / 0.1 / 0.2 / 0.5 s, no set worse (mtig710 10.05 % alike, real-test 13.03 -> 12.32
#: %). 0: X as read.
TORQUE_FREE_NOISE_TIME = 0.1
#: The random walk of that filter is adapted only where the innovations' excess is
#: significant: the mean square over TORQUE_FREE_NOISE_TIME (an exponential mean, gain
#: g = dt / tau) of white innovations of variance s^2 + P has a standard deviation of about
#: (s^2 + P) sqrt(dt / tau), so q dt = max(mean nu^2 - (s^2 + P)(1 + k sqrt(dt / tau)), 0)
#: with k = TORQUE_FREE_NOISE_MARGIN [-] (0: the plain matching above). Without the
#: margin the mean square's own scatter over ~10 samples reads as a random walk, the gain
#: stays near 0.3 and only about half of the noise is filtered. Chosen on the torque-free
#: bench's validation runs (benchmarks/torque_free_fx.py, sedan-mf / randomised seed 0,
#: mean Fx NRMS without hub torques, 100 Hz; the same runs at 50 Hz in brackets):
#: k = 0 / 1 / 2 / 3 / 5 / 8 / 12 / 20: sedan-mf 17.39 (18.01) / 17.09 / 16.85 / 16.65 /
#: 16.50 (16.90) / 16.50 / 16.18 (16.68) / 16.30 %, randomised 24.09 (24.22) / 24.08 /
#: 24.07 / 24.07 / 24.07 (24.33) / 24.09 / 24.11 (24.53) / 24.18 % (the innovations of the
#: ride model's coloured a_x are correlated, so the nominal k is large).
TORQUE_FREE_NOISE_MARGIN = 12.0
#: Forgetting time constant of the rolling-radius estimate [s].
RADIUS_TIME_CONSTANT = 20.0
#: Weight of the nominal radius in the estimate [s of free rolling].
RADIUS_PRIOR = 2.0
#: Free rolling: speed above [m/s], hub force below [N], |a_x|, |a_y| below [m/s^2], |r| below
#: [rad/s], |steer| below [rad].
FREE_ROLL_SPEED = 5.0
FREE_ROLL_FORCE = 150.0
FREE_ROLL_AX = 0.3
FREE_ROLL_AY = 0.5
FREE_ROLL_YAW_RATE = 0.05
FREE_ROLL_STEER = 0.02

(
    P_IW, P_R0, P_CRR, P_Q, P_S, P_TAU_R, P_PRIOR, P_M, P_CDA,
    P_U_FREE, P_F_FREE, P_AX_FREE, P_AY_FREE, P_R_FREE, P_D_FREE, P_CX, P_SIGMA, P_KAPPA0,
    P_SPLIT, P_DF0, P_BF0, P_SH_TAU, P_SH_PRIOR, P_SH_FMIN, P_SH_KMAX, P_SH_KREF, P_SH_CLIP, P_FRONT_MASS,
    P_CRR_TAU, P_CRR_PRIOR, P_BRAKE, P_BRAKE_BAND, P_BRAKE_STEER, P_XF, P_EV_POW, P_AX_HOLD,
    P_AXN_TAU, P_AXN_WARM, P_AXN_CLIP, P_AXN_PRIOR, P_B_NOISE, P_X_TAU, P_EV_TAU, P_CRR_RHO2, P_X_SIG,
    P_OFS, P_OFS_SD0, P_Y,
) = range(48)  # fmt: skip
N_PARAM = P_Y + 4  # P_Y .. P_Y + 3: lateral wheel positions
#: Slots proportional to the mass (:func:`tireforce.observers.mass.scale_slots`): m of the
#: body's x balance, and the front axle's share m b / l of the steer term.
MASS_SLOTS = np.array([P_M, P_FRONT_MASS], dtype=np.int64)
# state: 4 rate filters, held torques (4), radius sums (4 x 2), held Fz (4), held u
S_RF = 0
S_TQ = 4 * rf.N_STATE
S_SUW = S_TQ + 4
S_SWW = S_SUW + 4
S_FZ = S_SWW + 4
S_LAG = S_FZ + 4  # lagged T/R per wheel [N]
S_H = S_LAG + 4  # untaken torque force h per wheel [N]
S_TQ_OK = S_H + 4  # 1 once the torque lag started
S_SHARE = S_TQ_OK + 1  # share evidence: drive front, drive weight, brake front, brake weight
S_CRR = S_SHARE + 4  # rolling-resistance evidence: deficit [N s], rolling load [N s]
S_AX_T = S_CRR + 2  # time of the last a_x the guard accepted [s] (NaN: none yet)
S_AXN = S_AX_T + 1  # a_x noise: last two measured a_x (NaN: none), variance, time learnt
S_XF = S_AXN + 4  # body force filter without hub torques: X [N] (NaN: restart), P, mean nu^2
S_EV = S_XF + 3  # low-passed slip evidence per wheel [N] (NaN: restart)
N_STATE = S_EV + 4
O_FX, O_R, O_WDOT, O_MISSING = 0, 4, 8, 12
N_OUT = 13
_OMEGA_REF = 50.0  # [rad/s] reference spin speed of the radius prior


def offset_prior_sd(mass: float) -> float:
    """The prior standard deviation of the x balance's offset c_0 [N] for the mass [kg].

    The spread of the rolling resistance about the file's (:data:`CRR_PRIOR_SD` m g) and of
    an accelerometer bias (:data:`CRR_AX_BIAS_SD` m), independent (in quadrature).
    """
    return math.hypot(CRR_PRIOR_SD * mass * 9.80665, CRR_AX_BIAS_SD * mass)


def pack_params(
    vehicle,
    spin_time_constant=SPIN_TIME_CONSTANT,
    radius_time_constant=RADIUS_TIME_CONSTANT,
    radius_prior=RADIUS_PRIOR,
    relaxation_length=RELAXATION_LENGTH,
    split_slip_ratio=SPLIT_SLIP_RATIO,
    torque_free_split=TORQUE_FREE_SPLIT,
    drive_front_share=DRIVE_FRONT_SHARE,
    brake_front_share=BRAKE_FRONT_SHARE,
    share_time_constant=SHARE_TIME_CONSTANT,
    share_prior=SHARE_PRIOR,
    crr_time_constant=CRR_TIME_CONSTANT,
    crr_prior=CRR_PRIOR,
    brake_deficit=BRAKE_DEFICIT,
    brake_band=BRAKE_BAND,
    brake_evidence_power=BRAKE_EVIDENCE_POWER,
    brake_noise_band=BRAKE_NOISE_BAND,
    torque_free_noise_time=TORQUE_FREE_NOISE_TIME,
    brake_evidence_time=BRAKE_EVIDENCE_TIME,
    torque_free_noise_margin=TORQUE_FREE_NOISE_MARGIN,
    spin_offset=SPIN_OFFSET,
):
    """Parameter array of the wheel-spin observer from a :class:`VehicleParams`.

    ``split_slip_ratio`` 0: the load-slip split by load alone. ``torque_free_split``: one of
    :data:`TORQUE_FREE_SPLITS`; ``drive_front_share``, ``brake_front_share`` [-] the priors of
    the torque-share split, ``share_time_constant`` [s] its forgetting (``inf``: none) and
    ``share_prior`` [s] the priors' weight (module docstring); ``crr_time_constant`` [s]
    (``inf``: no forgetting) and ``crr_prior`` [s] the rolling-resistance identification's
    forgetting and prior weight (``inf``: the vehicle file's value kept); ``brake_deficit``
    whether the hub-torque path adds the friction brakes from the body balance, with the
    dead band ``brake_band`` [m g] and the slip evidence's power ``brake_evidence_power``;
    ``brake_noise_band`` [-] the deficit's dead band in accelerometer noise standard
    deviations (:data:`BRAKE_NOISE_BAND`), ``torque_free_noise_time`` [s] the innovation
    time of the body force's filter without hub torques (0: X as read;
    :data:`TORQUE_FREE_NOISE_TIME`); ``brake_evidence_time`` [s] the slip evidence's
    low-pass (0: as read; :data:`BRAKE_EVIDENCE_TIME`); ``torque_free_noise_margin`` [-]
    the significance of that filter's random-walk adaptation
    (:data:`TORQUE_FREE_NOISE_MARGIN`; 0: plain covariance matching); ``spin_offset``
    whether the brake deficit reads the mass observer's identified offset
    (:data:`SPIN_OFFSET`).
    """
    if torque_free_split not in TORQUE_FREE_SPLITS:
        raise ValueError(
            f"torque_free_split must be one of {', '.join(TORQUE_FREE_SPLITS)}, "
            f"got {torque_free_split!r}"
        )
    for name, v in (("drive_front_share", drive_front_share),
                    ("brake_front_share", brake_front_share)):  # fmt: skip
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
    if not share_time_constant > 0 or not share_prior > 0:
        raise ValueError("share_time_constant and share_prior must be positive [s]")
    if not crr_time_constant > 0 or not crr_prior > 0:
        raise ValueError("crr_time_constant and crr_prior must be positive [s]")
    if not brake_band >= 0:
        raise ValueError("brake_band must be >= 0 [m g]")
    for name, v in (("brake_noise_band", brake_noise_band),
                    ("torque_free_noise_time", torque_free_noise_time),
                    ("torque_free_noise_margin", torque_free_noise_margin),
                    ("brake_evidence_time", brake_evidence_time)):  # fmt: skip
        if not (v >= 0 and math.isfinite(v)):
            raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
    if not brake_evidence_power >= 1:
        raise ValueError("brake_evidence_power must be >= 1")
    if not relaxation_length >= 0:
        raise ValueError("relaxation_length must be >= 0 [m]")
    if not radius_time_constant > 0 or not radius_prior > 0:
        raise ValueError("radius_time_constant and radius_prior must be positive [s]")
    p = np.zeros(N_PARAM)
    p[P_IW], p[P_R0], p[P_CRR] = (
        vehicle.wheel_inertia,
        vehicle.wheel_radius,
        vehicle.rolling_resistance,
    )
    p[P_S] = SPIN_NOISE_DENSITY
    p[P_Q] = rf.intensity_for(spin_time_constant, SPIN_NOISE_DENSITY)
    p[P_TAU_R], p[P_PRIOR] = radius_time_constant, radius_prior
    p[P_M] = vehicle.mass
    p[P_CDA] = 0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area
    p[P_U_FREE], p[P_F_FREE] = FREE_ROLL_SPEED, FREE_ROLL_FORCE
    p[P_AX_FREE], p[P_AY_FREE] = FREE_ROLL_AX, FREE_ROLL_AY
    p[P_R_FREE], p[P_D_FREE] = FREE_ROLL_YAW_RATE, FREE_ROLL_STEER
    p[P_CX] = vehicle.longitudinal_stiffness
    p[P_SIGMA] = relaxation_length
    p[P_KAPPA0] = split_slip_ratio
    p[P_SPLIT] = TORQUE_FREE_SPLITS[torque_free_split]
    p[P_DF0], p[P_BF0] = drive_front_share, brake_front_share
    p[P_SH_TAU], p[P_SH_PRIOR] = share_time_constant, share_prior
    p[P_SH_FMIN], p[P_SH_KMAX], p[P_SH_KREF] = SHARE_FORCE_MIN, SHARE_SLIP_MAX, SHARE_SLIP_REF
    p[P_SH_CLIP] = 1.0 if SHARE_SLIP_CLIP else 0.0
    p[P_FRONT_MASS] = vehicle.mass * vehicle.b / (vehicle.a + vehicle.b) if STEER_DRAG else 0.0
    p[P_CRR_TAU], p[P_CRR_PRIOR] = crr_time_constant, crr_prior
    p[P_BRAKE] = 1.0 if brake_deficit else 0.0
    p[P_BRAKE_BAND] = brake_band
    p[P_BRAKE_STEER] = BRAKE_STEER_BAND
    p[P_XF] = vehicle.a
    p[P_EV_POW] = brake_evidence_power
    p[P_AX_HOLD] = BRAKE_AX_HOLD
    p[P_AXN_TAU], p[P_AXN_WARM] = AX_NOISE_TIME, AX_NOISE_WARMUP
    p[P_AXN_CLIP], p[P_AXN_PRIOR] = AX_NOISE_CLIP, AX_NOISE_PRIOR
    p[P_B_NOISE], p[P_X_TAU] = brake_noise_band, torque_free_noise_time
    p[P_EV_TAU] = brake_evidence_time
    p[P_X_SIG] = torque_free_noise_margin
    p[P_CRR_RHO2] = (CRR_AX_BIAS_SD / (9.80665 * CRR_PRIOR_SD)) ** 2
    p[P_OFS] = 1.0 if spin_offset else 0.0
    p[P_OFS_SD0] = offset_prior_sd(vehicle.mass)
    p[P_Y : P_Y + 4] = vehicle.wheel_y
    return p


def new_state(p) -> np.ndarray:
    """A fresh state: filters not started, radius sums at the prior, no torque, equal loads."""
    st = np.zeros(N_STATE)
    w = p[P_PRIOR] * _OMEGA_REF**2
    st[S_SUW : S_SUW + 4] = w * p[P_R0]
    st[S_SWW : S_SWW + 4] = w
    st[S_FZ : S_FZ + 4] = 0.25 * p[P_M] * 9.80665
    st[S_AX_T] = np.nan
    st[S_AXN : S_AXN + 2] = np.nan
    st[S_XF] = np.nan
    st[S_EV : S_EV + 4] = np.nan
    return st


@njit(cache=True)
def slip_ratio(st, p, i, u, r, d=0.0):
    """Slip ratio of wheel i from the filtered spin speed and calibrated radius [-] (u > 0).

    The wheel-centre speed along the wheel, (u - r y_i) cos(d) + r x_i sin(d) with the
    wheel's steer angle ``d`` [rad] (0: u - r y_i; the sideslip's v sin(d) left out).
    """
    r_i = st[S_SUW + i] / st[S_SWW + i]
    r_ok = r if math.isfinite(r) else 0.0
    vx = u - r_ok * p[P_Y + i]
    if d != 0.0 and math.isfinite(d):
        vx = vx * math.cos(d) + r_ok * p[P_XF] * math.sin(d)
    return (st[S_RF + i * rf.N_STATE + rf.X] * r_i - vx) / vx


@njit(cache=True)
def load_slip_split(st, p, drive, u, r, out):
    """The load-slip split of the drive force ``drive`` [N] into ``out[O_FX:]`` (docstring)."""
    crr = p[P_CRR]
    # weights: load, times the slip ratio in the direction of the force when u is known
    sgn = 1.0 if drive >= 0.0 else -1.0
    use_slip = math.isfinite(u) and u > p[P_U_FREE] and p[P_KAPPA0] > 0.0
    w_sum = 0.0
    w = np.empty(4)
    for i in range(4):
        w[i] = max(st[S_FZ + i], 0.0)
        if use_slip:
            w[i] *= max(sgn * slip_ratio(st, p, i, u, r), 0.0) + p[P_KAPPA0]
        w_sum += w[i]
    for i in range(4):
        share = w[i] / w_sum if w_sum > 0.0 else 0.25
        out[O_FX + i] = share * drive - crr * max(st[S_FZ + i], 0.0)


@njit(cache=True)
def learn_shares(st, p, total, u, r, dt):
    """Update the front-share evidence from the slip (module docstring); 0 or 1 = phase."""
    fz_sum = 0.0
    for i in range(4):
        fz_sum += max(st[S_FZ + i], 0.0)
    if not (math.isfinite(u) and u > p[P_U_FREE] and dt > 0.0 and fz_sum > 0.0):
        return
    if abs(total) < p[P_SH_FMIN] * p[P_M] * 9.80665:
        return
    sgn = 1.0 if total >= 0.0 else -1.0
    front = 0.0
    both = 0.0
    for i in range(4):
        kappa = slip_ratio(st, p, i, u, r)
        if not math.isfinite(kappa):
            return
        if p[P_SH_CLIP] > 0.5:  # past the peak the force grows no more with the slip
            kappa = min(max(kappa, -p[P_SH_KMAX]), p[P_SH_KMAX])
        elif abs(kappa) > p[P_SH_KMAX]:
            return
        f = sgn * max(st[S_FZ + i], 0.0) * kappa
        both += f
        if i < 2:
            front += f
    if both <= 0.0:  # the slip contradicts the force's direction: no evidence
        return
    scale = dt / (p[P_SH_KREF] * fz_sum)
    lam = math.exp(-dt / p[P_SH_TAU])
    k = S_SHARE if sgn > 0.0 else S_SHARE + 2
    st[k] = lam * st[k] + scale * min(max(front, 0.0), both)
    st[k + 1] = lam * st[k + 1] + scale * both


@njit(cache=True)
def front_share(st, p, braking):
    """The learned front share of the drive (or brake) torque [-]: evidence plus prior."""
    k = S_SHARE + 2 if braking else S_SHARE
    f0 = p[P_BF0] if braking else p[P_DF0]
    return (st[k] + f0 * p[P_SH_PRIOR]) / (st[k + 1] + p[P_SH_PRIOR])


@njit(cache=True)
def rolling_coefficient(st, p):
    """The rolling resistance coefficient in use [-]: identified evidence plus the prior.

    The posterior mean (S + c0 (rho^2 W + w0)) / ((1 + rho^2) W + w0) of the evidence S / W
    (deficit and rolling load, [N s]) and the file's c0 of weight w0 = CRR_PRIOR m g [N s],
    rho^2 the bias floor's share (:data:`CRR_AX_BIAS_SD`): the evidence's gain tends to
    1 / (1 + rho^2), not 1.
    """
    w = p[P_CRR_PRIOR] * p[P_M] * 9.80665  # prior weight [N s]
    if not math.isfinite(w):
        return p[P_CRR]
    ww = st[S_CRR + 1]
    rho2 = p[P_CRR_RHO2]
    c = (st[S_CRR] + p[P_CRR] * (rho2 * ww + w)) / ((1.0 + rho2) * ww + w)
    return min(max(c, 0.0), CRR_MAX)


@njit(cache=True)
def ax_noise_update(st, p, ax, dt, measured):
    """Learn the accelerometer's white noise from a_x's second differences (in place).

    ``measured``: ``ax`` is the accelerometer's reading the guard accepts; otherwise (a
    bridged or missing a_x, ``dt`` 0: a restart) the difference history starts again. The
    variance E[d^2] / 6 of d = a_k - 2 a_(k-1) + a_(k-2) is a running mean over the first
    :data:`AX_NOISE_TIME` seconds, then an exponential one; past :data:`AX_NOISE_WARMUP`
    each d^2 / 6 is clipped at :data:`AX_NOISE_CLIP` squared times the estimate. A reading
    held over three samples (a repeated frame; 0 at rest) carries no evidence.
    """
    if not (measured and math.isfinite(ax) and dt > 0.0):
        st[S_AXN] = st[S_AXN + 1] = math.nan
        return
    a1, a2 = st[S_AXN], st[S_AXN + 1]
    if ax == a1 and a1 == a2:  # a held reading (a repeated CAN frame, at rest): no evidence
        return
    if math.isfinite(a1) and math.isfinite(a2):
        d = ax - 2.0 * a1 + a2
        d2 = d * d / 6.0
        learnt = st[S_AXN + 3]
        v = st[S_AXN + 2]
        if learnt >= p[P_AXN_WARM]:
            d2 = min(d2, p[P_AXN_CLIP] * p[P_AXN_CLIP] * v)
        g = max(1.0 - math.exp(-dt / p[P_AXN_TAU]), dt / (learnt + dt))
        st[S_AXN + 2] = v + g * (d2 - v)
        st[S_AXN + 3] = learnt + dt
    st[S_AXN + 1] = a1
    st[S_AXN] = ax


@njit(cache=True)
def ax_noise(st, p):
    """The accelerometer's white noise in use [m/s^2] (:data:`AX_NOISE_PRIOR` until learnt)."""
    if st[S_AXN + 3] > 0.0:
        return math.sqrt(max(st[S_AXN + 2], 0.0))
    return p[P_AXN_PRIOR]


@njit(cache=True)
def adaptive_mean(st, k, y, s, dt, tau, margin=0.0):
    """Filter ``y`` as a random walk seen through white noise ``s`` (in place; returns it).

    State ``st[k : k + 3]``: the estimate, its variance P and the innovations' mean square
    over ``tau`` [s]. A scalar Kalman filter whose random walk's increment variance q dt is
    matched to the innovations: E[nu^2] = P + q dt + s^2, so q dt = max(mean nu^2 - s^2 - P,
    0) (covariance matching, Mehra 1972), less ``margin`` [-] standard deviations of that
    mean square, (s^2 + P) margin sqrt(dt / tau) (:data:`TORQUE_FREE_NOISE_MARGIN`: a
    random walk only where the excess is significant). ``st[k]`` NaN or ``dt`` 0 (a restart): the
    estimate starts at ``y``. ``s`` 0: the estimate is ``y``.
    """
    r = s * s
    if not math.isfinite(st[k]) or dt <= 0.0:
        st[k], st[k + 1], st[k + 2] = y, r, 2.0 * r
        return y
    nu = y - st[k]
    st[k + 2] += (1.0 - math.exp(-dt / tau)) * (nu * nu - st[k + 2])
    base = r + st[k + 1]  # the innovations' variance without a random walk
    qdt = max(st[k + 2] - base * (1.0 + margin * math.sqrt(dt / tau)), 0.0)
    pm = st[k + 1] + qdt
    gain = pm / (pm + r) if pm + r > 0.0 else 1.0
    st[k] += gain * nu
    st[k + 1] = (1.0 - gain) * pm
    return st[k]


@njit(cache=True)
def resistive_offset(p, model, offset, offset_sd):
    """The x balance's resistive offset the brake deficit subtracts [N] (:data:`SPIN_OFFSET`).

    ``model`` is the file's resistive model c_rr sum_i cos(d_i) rho_i Fz_i [N]; ``offset``,
    ``offset_sd`` the mass observer's c_0 and its standard deviation [N] (NaN: none). With
    the setting on, w ``offset`` + (1 - w) ``model``, w = 1 - (sd / sd_0)^2 in [0, 1] (sd_0
    the prior's at the file's mass, :func:`offset_prior_sd`); else ``model``.
    """
    if p[P_OFS] < 0.5 or not (math.isfinite(offset) and math.isfinite(offset_sd)):
        return model
    sd0 = p[P_OFS_SD0]
    w = min(max(1.0 - (offset_sd / sd0) ** 2, 0.0), 1.0) if sd0 > 0.0 else 0.0
    return w * offset + (1.0 - w) * model


@njit(cache=True)
def mean_steer(d_fl, d_fr):
    """The front steer angle of the x balance [rad] (0 where a wheel angle is missing)."""
    if math.isfinite(d_fl) and math.isfinite(d_fr):
        return 0.5 * (d_fl + d_fr)
    return 0.0


@njit(cache=True)
def body_force(p, total, ay, d_f):
    """The body's x balance [N]: m a_x plus drag (``total``) plus sin(d) m b / l a_y.

    The steered wheels' forces enter it by cos(d) (:func:`projection`), the front axle's
    steady lateral force m b / l a_y by sin(d) (:data:`STEER_DRAG`).
    """
    if p[P_FRONT_MASS] > 0.0 and math.isfinite(ay):
        total += math.sin(d_f) * p[P_FRONT_MASS] * ay
    return total


@njit(cache=True)
def projection(p, i, d_f):
    """How wheel i's Fx enters the body's x balance [-]: cos of its steer (front, STEER_DRAG)."""
    return math.cos(d_f) if (i < 2 and p[P_FRONT_MASS] > 0.0) else 1.0


@njit(cache=True)
def spread_brake(st, p, brake, d_f, out):
    """Take the brake force ``brake`` [N] of the x balance from the wheels by the balance.

    Brake torques T_b,i = s_i T_b with s = (f/2, f/2, (1-f)/2, (1-f)/2), f the front share
    (:func:`front_share`), so that sum_i cos(d_i) T_b,i / R_i = ``brake``.
    """
    f = front_share(st, p, True)
    denom = 0.0
    for i in range(4):
        s_i = 0.5 * f if i < 2 else 0.5 * (1.0 - f)
        denom += projection(p, i, d_f) * s_i * st[S_SWW + i] / st[S_SUW + i]
    tb = brake / denom
    for i in range(4):
        s_i = 0.5 * f if i < 2 else 0.5 * (1.0 - f)
        out[O_FX + i] -= s_i * tb * st[S_SWW + i] / st[S_SUW + i]


@njit(cache=True)
def slip_brake_evidence(st, p, u, r, d_fl, d_fr, out, ev):
    """How far each wheel's force lies above the force its slip gives [N], into ``ev``.

    e_i = max(Fx_i - C_x Fz_i / (m g / 4) kappa_i, 0): ``out[O_FX + i]`` against a tire of
    load-proportional slip stiffness (each |kappa| clipped at :data:`SHARE_SLIP_MAX`). A wheel
    braked by a torque the estimate lacks (friction brakes, a stability-control pulse) rolls
    at a lower slip than its estimated force needs. Returns sum_i e_i (0: no evidence, or a
    slip ratio unavailable).
    """
    fz_ref = 0.25 * p[P_M] * 9.80665
    for i in range(4):
        ev[i] = 0.0
    ev_sum = 0.0
    for i in range(4):
        kappa = slip_ratio(st, p, i, u, r, d_fl if i == 0 else (d_fr if i == 1 else 0.0))
        if not math.isfinite(kappa):
            for j in range(4):
                ev[j] = 0.0
            return 0.0
        kappa = min(max(kappa, -p[P_SH_KMAX]), p[P_SH_KMAX])
        f_slip = p[P_CX] * max(st[S_FZ + i], 0.0) / fz_ref * kappa
        ev[i] = max(out[O_FX + i] - f_slip, 0.0)
        ev_sum += ev[i]
    return ev_sum


@njit(cache=True)
def slip_evidence_update(st, p, u, r, d_fl, d_fr, dt, out):
    """Low-pass the slip evidence (:func:`slip_brake_evidence`) over :data:`BRAKE_EVIDENCE_TIME`.

    In place into ``st[S_EV:]`` [N]; without the GPS/INS speed above :data:`FREE_ROLL_SPEED`
    (or ``dt`` 0, a restart) the memory starts again (NaN).
    """
    if not (math.isfinite(u) and u > p[P_U_FREE] and dt > 0.0):
        for i in range(4):
            st[S_EV + i] = math.nan
        return
    ev = np.empty(4)
    slip_brake_evidence(st, p, u, r, d_fl, d_fr, out, ev)
    g = 1.0 - math.exp(-dt / p[P_EV_TAU]) if p[P_EV_TAU] > 0.0 else 1.0
    for i in range(4):
        if math.isfinite(st[S_EV + i]):
            st[S_EV + i] += g * (ev[i] - st[S_EV + i])
        else:
            st[S_EV + i] = ev[i]


@njit(cache=True)
def brake_by_slip(st, p, brake, out):
    """Take the brake force ``brake`` [N] from the wheels whose slip says they carry it.

    Each wheel gives e_i min(1, brake / sum e), e the low-passed slip evidence
    (:func:`slip_evidence_update`), so a wheel rolling at the slip of its hub torque takes
    none (a stability-control pulse on one wheel, the friction brakes of an axle).
    """
    ev = np.empty(4)
    for i in range(4):
        ev[i] = st[S_EV + i]
        if not math.isfinite(ev[i]):
            return
    if ev[0] + ev[1] + ev[2] + ev[3] <= 0.0:
        return
    if p[P_EV_POW] > 1.0:
        low = min(min(ev[0], ev[1]), min(ev[2], ev[3]))
        for i in range(4):
            ev[i] = ev[i] - low
        top = max(max(ev[0], ev[1]), max(ev[2], ev[3]))
        if top <= 0.0:
            return
        for i in range(4):
            ev[i] = top * (ev[i] / top) ** p[P_EV_POW]
    ev_sum = ev[0] + ev[1] + ev[2] + ev[3]
    if ev_sum <= 0.0:
        return
    g = min(1.0, brake / ev_sum)
    for i in range(4):
        out[O_FX + i] -= g * ev[i]


@njit(cache=True)
def torque_share_split(st, p, total, u, r, ay, d_fl, d_fr, dt, out):
    """The torque-share split of the body force ``total`` [N] into ``out[O_FX:]``.

    The spin equations summed with the torque shares (module docstring); ``total`` is
    m a_x plus drag; with the steer angles the front wheels' forces enter the x balance by
    cos(d), and the front axle's lateral force m b / l a_y by sin(d) (:data:`STEER_DRAG`).
    """
    crr, iw = p[P_CRR], p[P_IW]
    learn_shares(st, p, total, u, r, dt)
    d_f = mean_steer(d_fl, d_fr)
    total = body_force(p, total, ay, d_f)
    spin = np.empty(4)  # I_w dω/dt / R + rho c_rr Fz per wheel [N]
    radius = np.empty(4)
    proj = np.empty(4)  # cos of the steer angle
    need = total
    for i in range(4):
        o = S_RF + i * rf.N_STATE
        radius[i] = st[S_SUW + i] / st[S_SWW + i]
        rolling = math.tanh(st[o + rf.X] * radius[i] / ROLLING_SPEED)
        spin[i] = iw * st[o + rf.XDOT] / radius[i] + rolling * crr * max(st[S_FZ + i], 0.0)
        proj[i] = projection(p, i, d_f)
        need += proj[i] * spin[i]
    f = front_share(st, p, need < 0.0)
    denom = 0.0
    shares = np.empty(4)
    for i in range(4):
        shares[i] = 0.5 * f if i < 2 else 0.5 * (1.0 - f)
        denom += proj[i] * shares[i] / radius[i]
    torque = need / denom
    for i in range(4):
        out[O_FX + i] = shares[i] * torque / radius[i] - spin[i]


@njit(cache=True)
def lag_step(y, f_prev, f, dt, tau):
    """One exact step of the first-order lag y' = (f - y) / tau, f linear over the step.

    The input goes from ``f_prev`` to ``f`` linearly over ``dt`` [s] (a first-order hold
    of the sampled torque): with s = (f - f_prev) / dt and a = exp(-dt / tau),
    y(dt) = f - s tau + (y - f_prev + s tau) a. A constant input gives the held step
    f + (y - f) a; the lag's phase does not depend on the sample rate.
    """
    s_tau = (f - f_prev) * tau / dt
    return f - s_tau + (y - f_prev + s_tau) * math.exp(-dt / tau)


@njit(cache=True)
def wheel_spin_step(
    st, p, t, omega, torque, has_torque, fz, u, ax, ay, r, d_fl, d_fr, out, ax_measured=True,
    offset=math.nan, offset_sd=math.nan,
):  # fmt: skip
    """One sample of the longitudinal observer, in place (module docstring).

    Parameters
    ----------
    st : ndarray, shape (N_STATE,)
        :func:`new_state`.
    p : ndarray, shape (N_PARAM,)
        :func:`pack_params`.
    t : float
        Time stamp [s].
    omega, torque, fz : ndarray, shape (4,)
        Wheel spin speeds [rad/s], hub torques [N m], vertical loads [N] (NaN: held, flagged).
    has_torque : bool
        Whether the recording reports hub torques (else the m a_x split).
    u : float
        GPS/INS speed [m/s] (NaN: none; the radius stays, drag from the wheel speeds).
    ax, ay : float
        Planar accelerations [m/s^2].
    r, d_fl, d_fr : float
        Yaw rate [rad/s] and front wheel angles [rad] (free-rolling test only).
    out : ndarray, shape (N_OUT,)
        Fx fl..rr [N], R_eff fl..rr [m], dω/dt fl..rr [rad/s^2], missing (0/1).
    ax_measured : bool, optional
        Whether ``ax`` is the accelerometer's reading the input guard accepts (False: the
        guard rejects it - a bias step, a spike, a dropout - and ``ax`` is its kinematic
        bridge u' - v r, or a biased reading; :mod:`tireforce.observers.stage`). The x
        balance of the brake deficit and of the rolling-resistance identification reads
        m a_x at full gain (1 m/s^2 is m newtons): the rolling resistance learns from a
        measured a_x only, the deficit also from a bridged one up to
        :data:`BRAKE_AX_HOLD` after the last measured sample; past that Fx is the hub
        torques' alone.
    offset, offset_sd : float, optional
        The mass observer's identified offset c_0 of the x balance and its standard
        deviation [N] (:func:`resistive_offset`; NaN: the file's resistive model).
    """
    missing = False
    dt = 0.0
    t_last = st[S_RF + rf.T_LAST]
    started = st[S_RF + rf.STARTED] > 0.5
    if started and math.isfinite(t) and t > t_last:
        dt = min(t - t_last, rf.DT_MAX)
    iw = p[P_IW]
    crr = rolling_coefficient(st, p) if has_torque else p[P_CRR]
    for i in range(4):
        if math.isfinite(fz[i]):
            st[S_FZ + i] = fz[i]
        else:
            missing = True
        rate_input = 0.0
        if has_torque:
            if math.isfinite(torque[i]):
                st[S_TQ + i] = torque[i]
            else:
                missing = True
            r_i = st[S_SUW + i] / st[S_SWW + i]
            o = S_RF + i * rf.N_STATE
            rolling = math.tanh(st[o + rf.X] * r_i / ROLLING_SPEED)  # 0 at rest
            f_t = (st[S_TQ + i] - rolling * crr * st[S_FZ + i] * r_i) / r_i  # torque as force [N]
            if st[S_TQ_OK] < 0.5:
                st[S_LAG + i] = f_t
                st[S_H + i] = 0.0
            elif dt > 0.0:
                o = S_RF + i * rf.N_STATE
                v = max(abs(st[o + rf.X]) * r_i, 1.0)
                tau_t = iw * v / (r_i * r_i * p[P_CX]) + p[P_SIGMA] / v
                f_prev = st[S_LAG + i] + st[S_H + i]  # the last sample's T/R
                st[S_LAG + i] = lag_step(st[S_LAG + i], f_prev, f_t, dt, tau_t)
                h = f_t - st[S_LAG + i]
                rate_input = (h - st[S_H + i]) * r_i / iw  # [rad/s^2]
                st[S_H + i] = h
        o = S_RF + i * rf.N_STATE
        if not rf.rate_kf_step(st[o : o + rf.N_STATE], omega[i], t, p[P_Q], p[P_S], rate_input):
            missing = True
    if has_torque:
        st[S_TQ_OK] = 1.0
    speed = u
    if not math.isfinite(speed):
        speed = 0.0
        for i in range(4):
            speed += 0.25 * st[S_RF + i * rf.N_STATE + rf.X] * st[S_SUW + i] / st[S_SWW + i]
    # calm cruising: the rolling radius (free wheels, with u) and the rolling resistance
    calm = False
    if dt > 0.0:
        calm = (
            speed > p[P_U_FREE]
            and abs(ax) < p[P_AX_FREE]
            and abs(ay) < p[P_AY_FREE]
            and math.isfinite(r)
            and abs(r) < p[P_R_FREE]
            and math.isfinite(d_fl)
            and math.isfinite(d_fr)
            and abs(d_fl) < p[P_D_FREE]
            and abs(d_fr) < p[P_D_FREE]
        )
        if calm and math.isfinite(u):
            lam = math.exp(-dt / p[P_TAU_R])
            for i in range(4):
                w = omega[i]
                r_i = st[S_SUW + i] / st[S_SWW + i]
                free = (not has_torque) or abs(st[S_TQ + i]) / r_i < p[P_F_FREE]
                if free and math.isfinite(w) and w > 0.0:
                    uw = u - r * p[P_Y + i]
                    st[S_SUW + i] = lam * st[S_SUW + i] + dt * uw * w
                    st[S_SWW + i] = lam * st[S_SWW + i] + dt * w * w
    ax_noise_update(st, p, ax, dt, ax_measured)
    if has_torque:
        d_f = mean_steer(d_fl, d_fr)
        spin_sum = 0.0  # sum_i cos(d_i) (T_i - I_w dω_i/dt) / R_i [N]
        roll_sum = 0.0  # sum_i cos(d_i) rho_i Fz_i [N]
        drive = 0.0  # sum of the hub torques [N m]
        for i in range(4):
            r_i = st[S_SUW + i] / st[S_SWW + i]
            wdot = st[S_RF + i * rf.N_STATE + rf.XDOT]
            rolling = math.tanh(st[S_RF + i * rf.N_STATE + rf.X] * r_i / ROLLING_SPEED)
            spin = (st[S_TQ + i] - iw * wdot) / r_i
            out[O_FX + i] = spin - rolling * crr * st[S_FZ + i]
            c_i = projection(p, i, d_f)
            spin_sum += c_i * spin
            roll_sum += c_i * rolling * st[S_FZ + i]
            drive += st[S_TQ + i]
        if p[P_BRAKE] > 0.5:
            slip_evidence_update(st, p, u, r, d_fl, d_fr, dt, out)
        if ax_measured and math.isfinite(ax):
            st[S_AX_T] = t
        ax_held = math.isfinite(st[S_AX_T]) and t - st[S_AX_T] <= p[P_AX_HOLD]
        if (ax_measured or ax_held) and math.isfinite(ax) and dt > 0.0:
            body = body_force(p, p[P_M] * ax + p[P_CDA] * speed * abs(speed), ay, d_f)
            deficit = spin_sum - body  # = c_rr roll_sum + the brakes' force
            if ax_measured and calm and drive >= 0.0:  # cruising, the powertrain not braking: c_rr
                lam = math.exp(-dt / p[P_CRR_TAU])
                st[S_CRR] = lam * st[S_CRR] + dt * deficit
                st[S_CRR + 1] = lam * st[S_CRR + 1] + dt * roll_sum
            if p[P_BRAKE] > 0.5:
                # the dead band: the model's and the steer term's, and the accelerometer's
                # noise (independent errors: in quadrature)
                band = p[P_BRAKE_BAND] * p[P_M] * 9.80665
                if math.isfinite(ay):
                    band += p[P_BRAKE_STEER] * abs(math.sin(d_f) * p[P_FRONT_MASS] * ay)
                noise = p[P_B_NOISE] * p[P_M] * ax_noise(st, p)
                resist = resistive_offset(p, crr * roll_sum, offset, offset_sd)
                brake = deficit - resist - math.sqrt(band * band + noise * noise)
                if brake > 0.0:
                    if math.isfinite(u) and u > p[P_U_FREE]:
                        brake_by_slip(st, p, brake, out)
                    elif body < 0.0:
                        spread_brake(st, p, brake, d_f, out)
    else:
        total = p[P_M] * (ax if math.isfinite(ax) else 0.0) + p[P_CDA] * speed * abs(speed)
        if p[P_X_TAU] > 0.0:  # the accelerometer's noise filtered (TORQUE_FREE_NOISE_TIME)
            total = adaptive_mean(
                st, S_XF, total, p[P_M] * ax_noise(st, p), dt, p[P_X_TAU], p[P_X_SIG]
            )
        fz_sum = 0.0
        for i in range(4):
            fz_sum += max(st[S_FZ + i], 0.0)
        if p[P_SPLIT] > 0.5:
            torque_share_split(st, p, total, u, r, ay, d_fl, d_fr, dt, out)
        else:
            load_slip_split(st, p, total + crr * fz_sum, u, r, out)
    for i in range(4):
        out[O_R + i] = st[S_SUW + i] / st[S_SWW + i]
        out[O_WDOT + i] = st[S_RF + i * rf.N_STATE + rf.XDOT]
    out[O_MISSING] = 1.0 if missing else 0.0


@njit(cache=True)
def wheel_spin_run(st, p, T, OMEGA, TORQUE, has_torque, FZ, U, AX, AY, R, DFL, DFR, OUT):
    """:func:`wheel_spin_step` over every row (the batch path: the same kernel)."""
    row = np.empty(N_OUT)
    for k in range(T.shape[0]):
        wheel_spin_step(
            st, p, T[k], OMEGA[k], TORQUE[k], has_torque, FZ[k], U[k], AX[k], AY[k], R[k],
            DFL[k], DFR[k], row,
        )  # fmt: skip
        for j in range(N_OUT):
            OUT[k, j] = row[j]


class WheelSpinObserver:
    """Fx per wheel from the wheel-spin equation or the m a_x split (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default (wheel inertia, radius, rolling resistance, mass, drag).
    spin_time_constant : float, optional
        Time constant of the dω/dt Kalman filter [s].
    radius_time_constant : float, optional
        Forgetting time constant of the rolling-radius estimate [s].
    radius_prior : float, optional
        Weight of the nominal radius [s of free rolling].
    relaxation_length : float, optional
        Longitudinal relaxation length of the tire [m] (0: the tire takes a torque change at
        once).
    split_slip_ratio : float, optional
        kappa_0 of the torque-free load-and-slip split [-] (0: by load alone).
    torque_free_split : {"torque-share", "load-slip"}, optional
        The split of m a_x without hub torques (module docstring).
    drive_front_share, brake_front_share : float, optional
        Priors of the front share of the drive and brake torque [-] (torque-share split;
        learned online from the slip when the GPS/INS speed is given).
    share_time_constant, share_prior : float, optional
        Forgetting time constant of the learned shares and the priors' weight [s].
    crr_time_constant, crr_prior : float, optional
        Forgetting time constant of the identified rolling resistance and the vehicle file's
        value's weight [s] (hub torques; ``crr_prior=inf``: the file's value kept).
    brake_deficit : bool, optional
        Hub torques: add the friction brakes the hub torques lack from the body balance.
    brake_band : float, optional
        Dead band of the brake deficit [m g].
    brake_evidence_power : float, optional
        Power of the slip evidence's weights (:data:`BRAKE_EVIDENCE_POWER`).
    brake_noise_band : float, optional
        The deficit's dead band in accelerometer noise standard deviations [-]
        (:data:`BRAKE_NOISE_BAND`; 0: the model's band alone).
    torque_free_noise_time : float, optional
        Innovation time of the body force's filter without hub torques [s]
        (:data:`TORQUE_FREE_NOISE_TIME`; 0: X as read).
    brake_evidence_time : float, optional
        Low-pass of the brake deficit's slip evidence [s] (:data:`BRAKE_EVIDENCE_TIME`; 0:
        as read).
    torque_free_noise_margin : float, optional
        Significance of the body force filter's random-walk adaptation without hub torques,
        in standard deviations of the innovations' mean square [-]
        (:data:`TORQUE_FREE_NOISE_MARGIN`; 0: plain covariance matching).
    """

    def __init__(
        self,
        vehicle=None,
        *,
        spin_time_constant: float = SPIN_TIME_CONSTANT,
        radius_time_constant: float = RADIUS_TIME_CONSTANT,
        radius_prior: float = RADIUS_PRIOR,
        relaxation_length: float = RELAXATION_LENGTH,
        split_slip_ratio: float = SPLIT_SLIP_RATIO,
        torque_free_split: str = TORQUE_FREE_SPLIT,
        drive_front_share: float = DRIVE_FRONT_SHARE,
        brake_front_share: float = BRAKE_FRONT_SHARE,
        share_time_constant: float = SHARE_TIME_CONSTANT,
        share_prior: float = SHARE_PRIOR,
        crr_time_constant: float = CRR_TIME_CONSTANT,
        crr_prior: float = CRR_PRIOR,
        brake_deficit: bool = BRAKE_DEFICIT,
        brake_band: float = BRAKE_BAND,
        brake_evidence_power: float = BRAKE_EVIDENCE_POWER,
        brake_noise_band: float = BRAKE_NOISE_BAND,
        torque_free_noise_time: float = TORQUE_FREE_NOISE_TIME,
        brake_evidence_time: float = BRAKE_EVIDENCE_TIME,
        torque_free_noise_margin: float = TORQUE_FREE_NOISE_MARGIN,
    ):
        self.vehicle = vehicle
        self.torque_free_noise_margin = torque_free_noise_margin
        self.brake_evidence_time = brake_evidence_time
        self.brake_noise_band = brake_noise_band
        self.torque_free_noise_time = torque_free_noise_time
        self.crr_time_constant = crr_time_constant
        self.crr_prior = crr_prior
        self.brake_deficit = brake_deficit
        self.brake_band = brake_band
        self.brake_evidence_power = brake_evidence_power
        self.torque_free_split = torque_free_split
        self.drive_front_share = drive_front_share
        self.brake_front_share = brake_front_share
        self.share_time_constant = share_time_constant
        self.share_prior = share_prior
        self.relaxation_length = relaxation_length
        self.split_slip_ratio = split_slip_ratio
        self.spin_time_constant = spin_time_constant
        self.radius_time_constant = radius_time_constant
        self.radius_prior = radius_prior

    def reset(self) -> None:
        """Start a new stream (radii back to the nominal)."""
        veh = self.vehicle if self.vehicle is not None else load_vehicle()
        self._p = pack_params(
            veh,
            self.spin_time_constant,
            self.radius_time_constant,
            self.radius_prior,
            self.relaxation_length,
            self.split_slip_ratio,
            self.torque_free_split,
            self.drive_front_share,
            self.brake_front_share,
            self.share_time_constant,
            self.share_prior,
            self.crr_time_constant,
            self.crr_prior,
            self.brake_deficit,
            self.brake_band,
            self.brake_evidence_power,
            self.brake_noise_band,
            self.torque_free_noise_time,
            self.brake_evidence_time,
            self.torque_free_noise_margin,
        )
        self._st = new_state(self._p)

    @property
    def front_shares(self) -> tuple[float, float]:
        """The front shares of the drive and brake torque in use now [-] (torque-share split)."""
        if not hasattr(self, "_st"):
            self.reset()
        return front_share(self._st, self._p, False), front_share(self._st, self._p, True)

    @property
    def accelerometer_noise(self) -> float:
        """The accelerometer's white noise learnt from a_x [m/s^2] (:func:`ax_noise`)."""
        if not hasattr(self, "_st"):
            self.reset()
        return ax_noise(self._st, self._p)

    @property
    def rolling_resistance(self) -> float:
        """The rolling resistance coefficient in use now [-] (identified with hub torques)."""
        if not hasattr(self, "_st"):
            self.reset()
        return rolling_coefficient(self._st, self._p)

    def run(self, t, omega, fz, *, torque=None, u=None, ax=None, ay=None, yaw_rate=None,
            delta_fl=None, delta_fr=None):  # fmt: skip
        """Continue the stream over arrays of samples (the same kernel as :meth:`step`).

        Parameters
        ----------
        t : array_like, shape (n,)
            Time stamps [s].
        omega : array_like, shape (n, 4)
            Wheel spin speeds [rad/s].
        fz : array_like, shape (n, 4)
            Vertical loads [N].
        torque : array_like, shape (n, 4), optional
            Hub torques [N m]; ``None``: the m a_x split.
        u : array_like, shape (n,), optional
            GPS/INS speed [m/s] (rolling-radius estimate, drag).
        ax, ay : array_like, shape (n,), optional
            Planar accelerations [m/s^2] (needed without torques; free-rolling test).
        yaw_rate, delta_fl, delta_fr : array_like, shape (n,), optional
            Free-rolling test [rad/s, rad]; missing: no radius update.

        Returns
        -------
        dict
            ``fx`` (n, 4) [N], ``rolling_radius`` (n, 4) [m], ``spin_acceleration`` (n, 4)
            [rad/s^2], ``missing`` (n,) bool.
        """
        if not hasattr(self, "_st"):
            self.reset()
        T = np.ascontiguousarray(t, dtype=float).ravel()
        n = T.size

        def vec(v):
            return np.full(n, np.nan) if v is None else np.ascontiguousarray(v, float).ravel()

        def mat(v):
            if v is None:
                return np.full((n, 4), np.nan)
            return np.ascontiguousarray(v, float).reshape(n, 4)

        OUT = np.empty((n, N_OUT))
        wheel_spin_run(
            self._st, self._p, T, mat(omega), mat(torque), torque is not None, mat(fz), vec(u),
            vec(ax), vec(ay), vec(yaw_rate), vec(delta_fl), vec(delta_fr), OUT,
        )  # fmt: skip
        return {
            "fx": OUT[:, O_FX : O_FX + 4],
            "rolling_radius": OUT[:, O_R : O_R + 4],
            "spin_acceleration": OUT[:, O_WDOT : O_WDOT + 4],
            "missing": OUT[:, O_MISSING] > 0.5,
        }

    def step(self, t, omega, fz, **inputs):
        """One sample; keyword inputs as in :meth:`run` (scalars, or length-4 for torque)."""
        one = {}
        for k, v in inputs.items():
            if v is None:
                one[k] = None
            elif k == "torque":
                one[k] = np.reshape(np.asarray(v, float), (1, 4))
            else:
                one[k] = np.array([v], float)
        return self.run(
            np.array([t], float), np.reshape(omega, (1, 4)), np.reshape(fz, (1, 4)), **one
        )

    def __repr__(self) -> str:
        return f"WheelSpinObserver(spin_time_constant={self.spin_time_constant})"


__all__ = [
    "SPIN_TIME_CONSTANT",
    "TORQUE_FREE_SPLIT",
    "TORQUE_FREE_SPLITS",
    "WheelSpinObserver",
    "front_share",
    "offset_prior_sd",
    "pack_params",
    "resistive_offset",
    "wheel_spin_step",
]
