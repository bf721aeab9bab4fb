"""Friction fusion: a Kalman filter over the four wheels' mu with a random walk, fed by
the physics sources of :mod:`tireforce.friction.sources` (and any external source with its
own sigma), gated by the input guard's flags.

State and model (filterpy notation)::

    x = [mu_fl, mu_fr, mu_rl, mu_rr]                                              (F1)
    x_k = x_{k-1} + w,   w ~ N(0, Q dt),  Q = q C,  C = C_track (x) C_axle          (F2)

``q`` [1/s] is the random-walk growth of the variance (sigma grows as sqrt(q t) while no
tire shows mu: mu *holds*, its sigma grows, up to ``sigma_max``). Over minutes the prior regains
its weight: with ``phi = exp(-dt / prior_time)``::

    x <- mu_0 + phi (x - mu_0),   P <- phi^2 P + (1 - phi^2) sigma_max^2 C         (F2')

(an Ornstein-Uhlenbeck walk about the prior), so that a mu learnt on one surface is not
held for the rest of a drive whose tires stay linear (the 1-h soak). ``C`` correlates the
wheels' walks: along a track (front and rear wheel of one side) by ``r_track``, since the
rear wheel reaches the front wheel's surface a wheelbase later; across an axle by
``r_axle``, lower, since split mu is a case to keep apart (C = [[1, r_track], [r_track, 1]]
(x) [[1, r_axle], [r_axle, 1]] in the wheel order fl, fr, rl, rr, positive definite).

Observations z = H x + v, v ~ N(0, R), each a scalar update in Joseph form::

    y = z - H x,  S = H P H^T + R,  K = P H^T / S,
    x <- x + K y,  P <- (I - K H) P (I - K H)^T + K R K^T                         (F3)

* longitudinal source of wheel w (hub torque -> Fx_w against its slip ratio): H = e_w;
* slip-slope regression of wheel w (sources S1-S4, ``slope_window`` > 0): H = e_w, one
  independent observation per ``slope_window`` seconds;
* slip-slope regression of axle a (the same S1-S4 on the axle's F_y / F_z against tan of
  its slip angle, ``slope_window_lateral`` > 0): the axle's cornering stiffness identified
  online with the bend, so that a bend is read against the axle's own linear slope rather
  than the vehicle file's (a tire whose stiffness is 30 % below the file's reads as a bend,
  a low mu, at a third of its grip) where that slope shows the tire softer than the file's
  (one-sided: a slope above the file's would read a linear tire as bent); by default it
  gives no mu value of its own (``slope_lateral_values``), only the stiffness;
* lateral source of axle a (axle Fy against the axle slip angle): H = (e_l + e_r) / 2;
* friction-circle bound of axle a, sqrt(Fx_a^2 + Fy_a^2) / Fz_a <= mu_a, and of each
  wheel, |Fx_w| / Fz_w <= mu_w: one-sided, applied only while the estimate is below it;
* an external source (e.g. the SOFNN mu module) with its own sigma: H = 1^T / 4.

Successive samples of one manoeuvre are not independent: each observation's variance is
inflated by ``tau_corr / dt`` (at most one independent observation per ``tau_corr``
seconds), so the filter's sigma does not depend on the sample rate (50/100/200 Hz).

Faults never move mu: while any bit of ``fault_mask`` is set in the guard's flags (but
``implausible_input`` raised by a bridged a_x / a_y bias step alone, see
:func:`effective_fault_mask`), the
speed is below ``speed_min`` or a wheel's slip ratio exceeds ``slip_max`` (a dead
wheel-speed sensor or a locked wheel: the observers that combine the wheels are not to be
trusted then), the filter only predicts, and goes on only predicting for ``fault_hold``
seconds after it.
Single-sample spikes are kept out of the input low-pass, and a channel's bend must persist
for ``persist`` seconds before it is used. Channels with a physically
impossible point (|F|/F_z > ``y_max``, |kappa| > ``slip_max``, F_z <= 0, non-finite) are
skipped one by one.

Observability: ``mu_observable`` is true when the vehicle mu's sigma is at most
``sigma_observable`` and an informative observation (a value with sigma at most
``sigma_informative``, or an active friction-circle bound) was made within the last
``recent`` seconds. The vehicle mu is the mean of the four wheels, each axle's the mean of
its two.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tireforce.friction.sources import (
    N_SLOPE_STATE,
    OBS_VALUE,
    SL_T,
    SL_THETA,
    SL_VAR_A,
    brush_mu_observation,
    brush_theta_from_ratio,
    slope_forget,
    slope_mu_observation,
    slope_reset,
    slope_solve,
    slope_update,
    stiffness_sigma,
    stiffness_update,
)
from tireforce.observers._linalg import hph, joseph_update_n
from tireforce.params.vehicle import GRAVITY
from tireforce.types import FLAG_BITS

if TYPE_CHECKING:  # the frame of `run` only: `estimate` does without pandas
    import pandas as pd

WHEELS = ("fl", "fr", "rl", "rr")
AXLES = ("front", "rear")

#: Input columns of :meth:`FrictionFusion.run`, in kernel order. Per wheel: Fx [N], Fz [N],
#: slip ratio [-], sigma of Fx [N] (NaN: default); per axle: Fy [N] (sum of the axle's two
#: tires, each in its wheel frame), slip angle [rad], sigma of Fy [N]; sigmas of the slip
#: ratios [-] and slip angles [rad] (NaN: default); the external source's mu and sigma (NaN:
#: none); speed [m/s]; the guard's flag bits.
INPUT_COLUMNS: tuple[str, ...] = (
    *(f"fx_{w}" for w in WHEELS),
    *(f"fz_{w}" for w in WHEELS),
    *(f"slip_ratio_{w}" for w in WHEELS),
    *(f"sigma_fx_{w}" for w in WHEELS),
    *(f"fy_{a}" for a in AXLES),
    *(f"slip_angle_{a}" for a in AXLES),
    *(f"sigma_fy_{a}" for a in AXLES),
    *(f"sigma_slip_ratio_{w}" for w in WHEELS),
    *(f"sigma_slip_angle_{a}" for a in AXLES),
    "mu_external",
    "sigma_external",
    "speed",
    "flags",
)
(I_FX, I_FZ, I_KAPPA, I_SFX) = (0, 4, 8, 12)
(I_FY, I_ALPHA, I_SFY) = (16, 18, 20)
I_SKAP, I_SALP = 22, 26
I_MU_EXT, I_SIG_EXT, I_SPEED, I_FLAGS = 28, 29, 30, 31
N_INPUTS = 32

#: Output columns, in kernel order.
OUTPUT_COLUMNS: tuple[str, ...] = (
    "mu",
    "mu_sigma",
    "mu_observable",
    *(f"mu_{w}" for w in WHEELS),
    *(f"mu_sigma_{w}" for w in WHEELS),
    *(f"mu_observable_{w}" for w in WHEELS),
    *(f"mu_{a}" for a in AXLES),
    *(f"mu_sigma_{a}" for a in AXLES),
    *(f"mu_source_x_{w}" for w in WHEELS),
    *(f"mu_source_y_{a}" for a in AXLES),
    *(f"sigma_source_x_{w}" for w in WHEELS),
    *(f"sigma_source_y_{a}" for a in AXLES),
    *(f"stiffness_x_{w}" for w in WHEELS),
    *(f"stiffness_y_{a}" for a in AXLES),
    *(f"mu_source_slope_{w}" for w in WHEELS),
    *(f"mu_source_slope_{a}" for a in AXLES),
    *(f"sigma_source_slope_{w}" for w in WHEELS),
    *(f"sigma_source_slope_{a}" for a in AXLES),
)
O_MU, O_SIG, O_OBS, O_MUW, O_SIGW, O_OBSW, O_MUA, O_SIGA = 0, 1, 2, 3, 7, 11, 15, 17
O_ZX, O_ZY, O_SZX, O_SZY, O_CX, O_CY = 19, 23, 25, 29, 31, 35
O_ZS, O_SZS = 37, 43  # six each: the wheels' windows, then the axles'
N_OUTPUTS = 49

#: Input columns that are low-pass filtered before the sources read them (I_FX ... I_ALPHA+1,
#: without the sigmas).
_LP_COLS = np.array([*range(0, 12), *range(16, 20)], dtype=np.int64)
N_LP = 16

# state layout
S_X, S_P, S_C, S_VC, S_T, S_TOBS, S_TOBSW, S_STARTED = 0, 4, 20, 26, 32, 33, 34, 38
N_WHEELS = 4  # the state: mu of each wheel (S_X .. S_X + 3), P (4 x 4)
S_LP, S_LPT = 39, 39 + N_LP
S_TRANS = 39 + 2 * N_LP
S_JMP = S_TRANS + 6
S_PERS = S_JMP + N_LP
S_TFAULT = S_PERS + 6
S_TFAULT0 = S_TFAULT + 1  # start of the current (or last) fault episode [s]
S_TCLEARN = S_TFAULT0 + 1  # the stiffnesses learn from this time on [s]
S_SLOPE = S_TCLEARN + 1  # slip-slope windows (sources.N_SLOPE_STATE each): wheels, axles
# work arrays of one sample (no state; kept here so that a sample allocates nothing): the
# filtered inputs, their fresh and jump marks (0/1), the observed marks, H, a source's
# observation, the update's P H^T, K and D, the slope solution
S_ZF = S_SLOPE + 6 * N_SLOPE_STATE
S_FRESH = S_ZF + N_INPUTS
S_JUMP = S_FRESH + N_INPUTS
S_OBSW = S_JUMP + N_INPUTS
S_H = S_OBSW + 4
S_SO = S_H + 4
S_WK = S_SO + 5
S_SOL = S_WK + 12
N_STATE = S_SOL + 8

_BIAS = FLAG_BITS["bias_step"]
_IMPLAUSIBLE = FLAG_BITS["implausible_input"]
_OTHER_EXCLUSIONS = FLAG_BITS["spike"] | FLAG_BITS["wheel_speed_fault"] | FLAG_BITS["unit_change"]

_FAULTS = (
    "missing_input",
    "stale_input",
    "implausible_input",
    "low_speed",
    "warming_up",
)


@dataclass(frozen=True, slots=True, kw_only=True)
class FusionSettings:
    """Settings of the friction fusion (every time in seconds).

    Attributes
    ----------
    mu_prior : float
        mu before any tire has shown it [-].
    sigma_max : float
        Largest sigma of a wheel's mu (also the prior's) [-].
    q : float
        Random-walk growth of a wheel's mu variance [1/s].
    r_track, r_axle : float
        Correlation of the wheels' random walks along a track (front-rear) and across an
        axle (left-right) [-].
    tau_corr : float
        Correlation time of successive observations [s].
    tau_lowpass : float
        Time constant of the first-order low-pass on forces and slips before the sources
        read them (white noise in the slip would read as a bend) [s].
    quasi_static_rel : float
        A sample farther than ``bend_nsigma`` (its sigma + this share of the filtered value)
        from the filtered signal marks a transient [-].
    settle_time : float
        How long a channel waits after a transient [s].
    fault_hold : float
        Longest wait of every update after a fault (the observers' transients) [s]; an
        episode waits ten times its own length, at most this.
    persist : float
        How long a channel must show its bend before it is used (a glitch of a few
        samples in an observer is no road) [s].
    relaxation_long, relaxation_lat : float
        Relaxation lengths of the tire, longitudinal and lateral (Pacejka 2012 ch. 7.2:
        measured 0.3-0.6 m laterally on passenger tires, about half of it longitudinally) [m].
    sigma_fx, sigma_fy : float
        Default one-sigma of a wheel's Fx and an axle's Fy when the observers give none [N].
    sigma_slip_ratio, sigma_slip_angle : float
        One-sigma of the slip ratio [-] and of the axle slip angle [rad].
    model_error : float
        One-sigma error of the brush curve's saturation ratio against a real tire [-].
    sliding_ratio, sliding_sigma : float
        Mean and one-sigma of a tire's sliding-to-peak friction ratio (prior knowledge of
        tires: 0.7-0.95) [-].
    bend_nsigma : float
        Significance of the bend a value observation needs (in sigmas of rho) [-].
    h_min : float
        Least brush sensitivity dF/dmu / F_z for a value observation [-].
    y_min : float
        Least |F|/F_z for any observation [-].
    y_max, slip_max : float
        Largest plausible |F|/F_z [-] and |slip ratio| [-].
    theta_linear : float
        Largest brush theta (with a pessimistic mu) where the stiffness is learned [-].
    stiffness_time : float
        Random-walk time constant of the slip stiffness [s].
    stiffness_rel_sigma : float
        Relative one-sigma of the vehicle file's slip stiffness as the prior of each
        channel's stiffness [-] (also the most its random walk grows back to). It enters
        every value's sigma (B7) and the bend's significance, so a bend smaller than the
        stiffness' own uncertainty is no value: with 0 (the default: the file's
        stiffness taken as exact) a tire 30 % softer than the file read as a bend at a
        third of its grip (mu -0.4 with ``mu_observable`` on a dry foreign-MF test run).
        The stiffness is learned where the tire is linear even for a pessimistic mu.
        On the cross-plant validation runs (seeds 0-2, the fusion stage on the pipeline's
        own inputs) 0, 0.1, 0.15, 0.2, 0.25, 0.3 gave mu MAE over all samples 0.190, 0.187,
        0.186, 0.185, 0.225, 0.226 (observable: 0.044, 0.040, 0.038, 0.034, 0.029, 0.029;
        0.25 and 0.3 measured before the sliding branch's significance test, B9);
        0.15 was the choice (0.2 sits next to the drop at 0.25, where an ice run is never
        observable), but with it a NaN burst and a time jump moved the estimator's mu by
        0.415 and 0.262 after the fault (tests/robustness/test_fault_matrix.py, 0.05
        allowed). The cause: each stiffness update took the slip as exact, so its gain was
        near 1 and one sample set the stiffness (front axle 8.46 -> 6.95 in one sample of
        the sideslip observer's transient 1.25 s after the NaN burst, 8.46 -> 9.78 after
        the time jump's reinitialisation; 1.00 -> 1.27 x the file's in the warm-up of a
        foreign-MF validation run), and a bend read against it moved mu for the rest of
        the file; on the CommonRoad plant it rose to 1.94 x the file's (1.43 in a replay of
        cr-mb-brake-turn-70, seed 0, on the stage's inputs) and read its linear tires as
        bent (19 % of that run's samples observable, mu MAE 0.42 there). Now the slip's error is in every update (errors in
        variables, :func:`~tireforce.friction.sources.stiffness_update`), one point per
        ``stiffness_corr_time``, none for ``stiffness_hold`` after a fault or the start,
        and the stiffness stays within ``stiffness_band``. Measured again with that update
        (the stage on the pipeline's own inputs, validation splits, seeds 0-2; 0 / 0.1 /
        0.15 / 0.2): sedan-mf mu MAE over all samples 0.178 / 0.176 / 0.176 / 0.175,
        observable 0.046 / 0.041 / 0.037 / 0.032, road right when observable 0.85 / 0.97 /
        0.97 / 0.95; but sedan-foreign-mf 0.220 / 0.222 / 0.266 / 0.271 (observable 0.084
        / 0.087 / 0.090 / 0.098: its ice run's bends, 1 - rho about 0.28, are no longer
        significant against a 15 % stiffness spread, and the linear region where the
        stiffness could be learned is too narrow there, so mu holds the prior) and
        sedan-brush 0.160 / 0.160 / 0.157 / 0.162 (observable 0.083 / 0.079 / 0.061 /
        0.052). The cross-plant protocol's decision ``friction_stiffness`` (seed 0's
        sedan-mf validation runs, a trained estimator) scored mu MAE 0.1199 (file) against
        0.1164 (0.15), 2.9 % better, but with it the fusion on the paper's mu jump (truth
        inputs, tests/friction/test_friction_fusion.py) came within 0.1 of the new mu only
        1.46 s after the step (issue 14's goal 0.5 s; 0.15 s off): a bend on the new
        surface is significant only beyond the stiffness' own spread. A choice that fails
        that goal is not admissible, so the protocol does not decide it and the default
        stays 0.
    stiffness_corr_time : float
        Correlation time of the slip estimate's error: at most one independent stiffness
        point per this many seconds [s]. 1 s: the integral time scale of the axle slip
        angles' error on the sedan-mf validation runs (seed 0) was 0.5-2.0 s (that of the
        slip ratios 0.01-3 s).
    stiffness_hold : float
        No stiffness update for this long after the stream's start and after every fault
        row (a reinitialisation's included): the observers' warm-up and transients [s].
    stiffness_band : float
        The learned stiffness stays within this relative distance of the vehicle file's
        (an assumption, not fitted: inflation pressure, wear, temperature and another make
        of the same size move a passenger tire's slip stiffness by tens of per cent, not by
        a factor of 2; the foreign plants' true axle stiffnesses are 0.78-1.10 x the file's
        on the validation runs) [-].
    bound_nsigma : float
        Friction-circle bounds are lowered by this many of their sigmas [-].
    sigma_observable, sigma_informative : float
        sigma limits of the observable flag (vehicle mu) and of an informative source [-].
    recent : float
        How long an informative observation keeps mu observable [s].
    speed_min : float
        Least speed for any update [m/s].
    mu_min, mu_max : float
        Clip range [-].
    prior_time : float
        Time constant of the return to the prior while no tire shows mu [s]: mu relaxes
        to ``mu_prior`` and its variance to ``sigma_max^2`` as exp(-t / prior_time) (an
        Ornstein-Uhlenbeck walk), so a value learnt on one road is not held for the rest
        of a drive; inf: held for ever. 120 s: the least mu MAE on a validation drive
        (benchmarks/bench_friction.py, "pipeline_calibration"); on the 1-h soak log mu MAE
        per 10-minute block 0.085-0.089 against 0.185-0.311 held for ever (0.175 for the
        constant 0.85; results/friction.json, "soak").
    slope_window : float
        Forgetting time constant of the slip-slope regression (S1) [s]; 0 (the default):
        the source off. On the validation runs its values were 0.09-0.11 off the wheels'
        true mu with a 1-sigma band covering 10-16 % (results/friction.json,
        "pipeline_calibration"): the estimated slip ratio carries no slip below about 0.02
        (its error is about -kappa there: the speed reference follows the driven wheels),
        and the Magic Formula tire's bend at small slip is not the brush curve's.
    slope_nsigma : float
        Significance of the regression's bend a value needs (in sigmas of b) [-].
    slope_scale_floor : float
        Least robust residual scale of the regression (the inputs' resolution) [-].
    slope_prior_rel : float
        Relative one-sigma of the vehicle file's slip stiffness as the slope's prior [-].
    slope_theta_max : float
        Points whose brush theta (B4, from the point itself and the vehicle file's
        stiffness) exceeds this are left to the point source: (S1) is an expansion of the
        curve below its peak [-].
    slope_h_min : float
        Least brush sensitivity H (B6) at the window's fitted point for a value [-]: the
        bend of a real tire at small slip depends on its construction, not on mu alone
        (the brush curve's shape error).
    slope_window_lateral : float
        Forgetting time constant of the axles' slip-slope regressions [s] (the S1 window on
        F_y / F_z against tan(alpha), the same constants as the wheels'); 0: off. While a
        window holds a slope that shows the axle's tires softer than the vehicle file's
        (``slope_lateral_lower_only``, ``slope_lateral_nsigma``), the axle's point source
        reads its bend against that identified stiffness and its variance; otherwise
        against the file's. 4 s (the default, issue 14): the tire's own stiffness at small
        slip in the same manoeuvre, where a tire softer than the file's read as a bend, a
        low mu (the brush tire of sedan-brush: rear axle 8.9-10.8 against 12.5 per rad).
        History: with the window's slope read as identified and its own mu values on, the
        cross-plant validation runs (seeds 0-2, the file's stiffness taken as exact) gave
        for 0, 1, 2, 4, 8 s mu MAE 0.191, 0.187, 0.186, 0.185, 0.185, but the 2-sigma
        coverage fell (0.924 -> 0.920 at 4 s) and at 4 s a spike burst moved mu by more
        than 0.05 on 4.4 % of the samples of tests/friction/test_friction_faults.py (2 %
        allowed): off then. Measured again on 2026-12-20 in that form (the stage on the
        pipeline's own inputs, validation splits, seeds 0-2; 0 / 2 / 4 s): sedan-mf mu MAE
        over observable samples 0.043 / 0.034 / 0.037, observable share 0.200 / 0.212 /
        0.261; but on the CommonRoad plant (cr-mb-brake-turn-70, seed 0, whose tires stay
        linear) 4 s made 43 % of the samples observable with mu 0.45 off (none with the
        window off; still 21 %, mu 0.51 off, with the window's own values off), and the
        spike burst still moved mu on 4.5 % of the samples: the window's slope there lies
        above the file's and reads a linear tire as bent. Hence the one-sided form below.
    slope_lateral_values : float
        1: an axle's slip-slope window gives mu values of its own (S4) beside the stiffness
        its point source reads against; 0 (the default): it only identifies that
        stiffness (with its values the CommonRoad run was 43 % observable against 21 %
        without, the slope read as identified).
    slope_lateral_lower_only : float
        1 (the default): the window's stiffness is used only to lower the vehicle file's,
        where it lies below it by ``slope_lateral_nsigma`` of its sigma (a tire shown to be
        softer than the file's); a window slope above the file's, or not significantly
        below it, reads against the file's (taken as exact, as with the window off). 0:
        used as identified (within ``stiffness_band`` of the file's).
    slope_lateral_nsigma : float
        Significance of a window slope below the file's for it to be used [sigmas of the
        slope]. Chosen on validation runs (2026-12-20; window 4 s, values off, points up to
        theta 0.8): with 0 (any lower slope) the sedan-mf share fell 0.200 -> 0.160 (the
        window's slope, read from estimated slips, lies a little below the own tire's: the
        slip error's attenuation, and its variance entered every bend); with 0.5, 1, 2, 3
        the sedan-mf validation runs (pipeline inputs, seeds 0-2) scored as with the window
        off (mu MAE observable 0.043, share 0.200, mu MAE 0.179); on the truth-input brush
        ice run (validation, tests/friction/test_friction_foreign.py) mu MAE observable
        0.062 -> 0.040 at 0.5 and 1, 0.055 at 2. 1: the least significance that left the
        own plant as it was.
    slope_theta_max_lateral : float
        ``slope_theta_max`` of the axles' windows: points whose brush theta (from the file's
        stiffness) exceeds this are left out of the window [-]. 0.4 (the default): the
        window fits the curve near its linear part, where the brush expansion (S1) and a
        Magic Formula tire differ least. Chosen on validation runs (2026-12-20, window 4 s,
        values off, nsigma 1; 0.3 / 0.4 / 0.6 / 0.8): truth-input brush ice run mu MAE
        observable 0.058 / 0.012 / 0.044 / 0.040 (0.062 with the window off); the own
        plant's truth-input validation table of benchmarks/bench_friction.py (Table 4 car,
        shipped tire) 0.035 / 0.036 / 0.036 / 0.037 (share 0.448 / 0.468 / 0.471 / 0.470,
        road right 0.906 / 0.912 / 0.913 / 0.883; 0.036, 0.471, 0.914 with the window
        off). At 0.4 on the cross-plant validation runs (pipeline inputs, seeds 0-2):
        sedan-mf mu MAE observable 0.043 -> 0.043, share 0.200 -> 0.200, mu MAE 0.179 ->
        0.179; sedan-brush observable 0.081 -> 0.077; sedan-foreign-mf 0.117 -> 0.083;
        the paper's mu jump (truth inputs) followed within 0.1 after 0.19 s as with the
        window off; the CommonRoad brake-in-a-turn run (seed 0) stays unobservable; the
        fault tests of tests/friction/test_friction_stiffness.py (a 5 s time jump
        included) and test_friction_faults.py hold. But the bench's older honest chain
        (PhysObs forces, EKF slips; its slip-angle error 0.0195 rad) reads worse on its
        validation table: mu MAE observable 0.040 -> 0.047, share 0.023 -> 0.016 (its
        window slopes, attenuated by that error, read as a softer tire). The cross-plant
        decision ``friction_window_stiffness`` re-decides the window on validation.
    """

    mu_prior: float = 0.85
    sigma_max: float = 0.35
    q: float = 0.02
    r_track: float = 0.9
    r_axle: float = 0.4
    tau_corr: float = 0.1
    tau_lowpass: float = 0.05
    quasi_static_rel: float = 0.05
    settle_time: float = 0.2
    fault_hold: float = 1.0
    persist: float = 0.0
    relaxation_long: float = 0.2
    relaxation_lat: float = 0.45
    sigma_fx: float = 150.0
    sigma_fy: float = 300.0
    sigma_slip_ratio: float = 0.003
    sigma_slip_angle: float = 0.005
    model_error: float = 0.04
    sliding_ratio: float = 0.85
    sliding_sigma: float = 0.12
    bend_nsigma: float = 3.0
    h_min: float = 0.15
    y_min: float = 0.1
    y_max: float = 1.6
    slip_max: float = 0.5
    theta_linear: float = 0.15
    stiffness_time: float = 30.0
    stiffness_rel_sigma: float = 0.0
    stiffness_corr_time: float = 1.0
    stiffness_hold: float = 2.0
    stiffness_band: float = 0.4
    bound_nsigma: float = 1.0
    sigma_observable: float = 0.12
    sigma_informative: float = 0.2
    recent: float = 0.5
    speed_min: float = 3.0
    mu_min: float = 0.05
    mu_max: float = 1.3
    prior_time: float = 120.0
    slope_window: float = 0.0
    slope_nsigma: float = 2.0
    slope_scale_floor: float = 0.003
    slope_prior_rel: float = 0.5
    slope_theta_max: float = 0.8
    slope_h_min: float = 0.15
    slope_window_lateral: float = 4.0
    slope_lateral_values: float = 0.0
    slope_lateral_lower_only: float = 1.0
    slope_lateral_nsigma: float = 1.0
    slope_theta_max_lateral: float = 0.4

    def to_array(self) -> np.ndarray:
        """Parameter array of :func:`fusion_kernel` (field order)."""
        return np.array([float(v) for v in asdict(self).values()])

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


# parameter-array indices, by field name (FusionSettings.to_array keeps the field order)
_P = {f.name: i for i, f in enumerate(fields(FusionSettings))}
P_MU0 = _P["mu_prior"]
P_SIGMAX = _P["sigma_max"]
P_Q = _P["q"]
P_RTRACK = _P["r_track"]
P_RAXLE = _P["r_axle"]
P_TAUC = _P["tau_corr"]
P_TAULP = _P["tau_lowpass"]
P_QSREL = _P["quasi_static_rel"]
P_SETTLE = _P["settle_time"]
P_PERSIST = _P["persist"]
P_FAULTHOLD = _P["fault_hold"]
P_RELAXX = _P["relaxation_long"]
P_RELAXY = _P["relaxation_lat"]
P_SFX = _P["sigma_fx"]
P_SFY = _P["sigma_fy"]
P_SKAPPA = _P["sigma_slip_ratio"]
P_SALPHA = _P["sigma_slip_angle"]
P_MODEL = _P["model_error"]
P_SLIDE = _P["sliding_ratio"]
P_SLIDESIG = _P["sliding_sigma"]
P_BENDK = _P["bend_nsigma"]
P_HMIN = _P["h_min"]
P_YMIN = _P["y_min"]
P_YMAX = _P["y_max"]
P_SLIPMAX = _P["slip_max"]
P_THLIN = _P["theta_linear"]
P_CTIME = _P["stiffness_time"]
P_CREL = _P["stiffness_rel_sigma"]
P_CCORR = _P["stiffness_corr_time"]
P_CHOLD = _P["stiffness_hold"]
P_CBAND = _P["stiffness_band"]
P_BOUNDK = _P["bound_nsigma"]
P_SOBS = _P["sigma_observable"]
P_SINF = _P["sigma_informative"]
P_RECENT = _P["recent"]
P_SPEEDMIN = _P["speed_min"]
P_MUMIN = _P["mu_min"]
P_MUMAX = _P["mu_max"]
P_PRIORT = _P["prior_time"]
P_SLWIN = _P["slope_window"]
P_SLK = _P["slope_nsigma"]
P_SLFLOOR = _P["slope_scale_floor"]
P_SLPRIOR = _P["slope_prior_rel"]
P_SLTHMAX = _P["slope_theta_max"]
P_SLHMIN = _P["slope_h_min"]
P_SLWINY = _P["slope_window_lateral"]
P_SLOBSY = _P["slope_lateral_values"]
P_SLLOWER = _P["slope_lateral_lower_only"]
P_SLNSIG = _P["slope_lateral_nsigma"]
P_SLTHMAXY = _P["slope_theta_max_lateral"]


def stiffness_priors(vehicle) -> np.ndarray:
    """Normalised slip-stiffness priors C / F_z from the vehicle file [-].

    Per wheel: ``longitudinal_stiffness`` over the front tire's static load (the file's
    stiffness is the tire's at its nominal load; tires' slip stiffness grows about in
    proportion to the load, Pacejka 2012 App. 3); per axle: twice the tire's cornering
    stiffness over the axle's static load.

    Returns
    -------
    ndarray, shape (6,)
        [c_x fl, fr, rl, rr, c_y front, rear].
    """
    m, l = vehicle.mass, vehicle.wheelbase
    fz_front = m * GRAVITY * vehicle.b / l
    fz_rear = m * GRAVITY * vehicle.a / l
    cx = vehicle.longitudinal_stiffness / (fz_front / 2.0)
    return np.array(
        [
            cx,
            cx,
            cx,
            cx,
            2.0 * vehicle.cornering_stiffness_front / fz_front,
            2.0 * vehicle.cornering_stiffness_rear / fz_rear,
        ]
    )


@njit(cache=True)
def _update(x, P, h, z, r, lo, hi, wk):
    """Scalar Kalman update in Joseph form (F3, :func:`~tireforce.observers._linalg.joseph_update`)
    of the measurement ``z`` = h x, the state then clipped to [lo, hi]; returns the
    innovation. ``wk`` (3 n) is a work array (P H^T, K, R K - c).
    """
    n = N_WHEELS  # the four wheels' mu (a compile-time constant: the loops unroll)
    hx = 0.0
    for i in range(n):
        if h[i] != 0.0:
            hx += h[i] * x[i]
    innov = z - hx
    joseph_update_n(x, P, h, innov, r, wk[0:n], wk[n : 2 * n], wk[2 * n : 3 * n], 0, n)
    for i in range(n):
        x[i] = min(max(x[i], lo), hi)
    return innov


@njit(cache=True)
def _dot(h, x):
    """H x of a row ``h``."""
    acc = 0.0
    for i in range(h.shape[0]):
        acc += h[i] * x[i]
    return acc


@njit(cache=True)
def _wheel_correlation(i, j, r_track, r_axle):
    """C[i, j] of (F2): wheels i, j in the order fl, fr, rl, rr (index = 2 axle + side)."""
    c = 1.0
    if i // 2 != j // 2:
        c *= r_track
    if i % 2 != j % 2:
        c *= r_axle
    return c


@njit(cache=True)
def _predict(x, P, dt, q, r_track, r_axle, var_max, mu0, prior_time):
    """Time update (F2), with the return to the prior (``prior_time``, FusionSettings)."""
    n = P.shape[0]
    if dt > 0.0 and prior_time < math.inf:
        phi = math.exp(-dt / prior_time)
        for i in range(n):
            x[i] = mu0 + phi * (x[i] - mu0)
        for i in range(n):
            for j in range(n):
                c = _wheel_correlation(i, j, r_track, r_axle)
                P[i, j] = phi * phi * P[i, j] + (1.0 - phi * phi) * var_max * c
    for i in range(n):
        for j in range(n):
            P[i, j] += q * dt * _wheel_correlation(i, j, r_track, r_axle)
    # cap each wheel's variance, keeping the correlation structure
    for i in range(n):
        if P[i, i] > var_max:
            f = math.sqrt(var_max / P[i, i])
            for j in range(n):
                P[i, j] *= f
                P[j, i] *= f


@njit(cache=True)
def _plausible(z, col, prm):
    v = z[col]
    if not math.isfinite(v):
        return False
    if col < I_FZ:  # Fx of a wheel against its load
        fz = z[I_FZ + col]
        return math.isfinite(fz) and fz > 0.0 and abs(v / fz) <= prm[P_YMAX]
    if col < I_KAPPA:
        return v > 0.0
    if col < I_SFX:
        return abs(v) <= prm[P_SLIPMAX]
    if col < I_ALPHA:  # Fy of an axle against its load
        a = col - I_FY
        fz = z[I_FZ + 2 * a] + z[I_FZ + 2 * a + 1]
        return math.isfinite(fz) and fz > 0.0 and abs(v / fz) <= prm[P_YMAX]
    return abs(v) <= prm[P_SLIPMAX]


@njit(cache=True)
def _persists(seen, st, i, t, persist):
    """Whether a channel has shown its bend for at least ``persist`` seconds (``st[i]``: the
    start of the current streak, NaN when none)."""
    if not seen:
        st[i] = math.nan
        return False
    if not math.isfinite(st[i]):
        st[i] = t
    return t - st[i] >= persist


@njit(cache=True)
def _column_sigma(z, col, prm):
    """One-sigma of a raw input column (its given sigma, else the default)."""
    if col < I_FZ:
        return z[I_SFX + col] if math.isfinite(z[I_SFX + col]) else prm[P_SFX]
    if col < I_KAPPA:
        return prm[P_SFX]
    if col < I_SFX:
        return _sigma_or(z[I_SKAP + col - I_KAPPA], prm[P_SKAPPA])
    if col < I_ALPHA:
        a = col - I_FY
        return z[I_SFY + a] if math.isfinite(z[I_SFY + a]) else prm[P_SFY]
    return _sigma_or(z[I_SALP + col - I_ALPHA], prm[P_SALPHA])


@njit(cache=True)
def _sigma_or(value, default):
    return value if (math.isfinite(value) and value > 0.0) else default


@njit(cache=True)
def _prefilter(z, t, dt, gate, st, prm, zf, fresh, jump):
    """First-order low-pass of the force and slip inputs, fed only by plausible samples
    while the gate is open; fills ``zf`` (the filtered inputs), ``fresh`` (fed this
    sample, 0/1) and ``jump`` (0/1) and returns the variance factor.

    y_k = y_{k-1} + beta (x_k - y_{k-1}), beta = 1 - exp(-dt / tau); for white input
    noise the output variance is beta / (2 - beta) of the input's (applied to the forces'
    sigmas; slip errors come from the speed estimates and are slow, so their sigmas are
    kept).
    """
    for i in range(z.shape[0]):
        zf[i] = z[i]
        fresh[i] = 0.0
        jump[i] = 0.0
    tau = prm[P_TAULP]
    beta = 1.0 - math.exp(-dt / tau) if (tau > 0.0 and dt > 0.0) else 1.0
    speed = max(abs(z[I_SPEED]), 1.0) if math.isfinite(z[I_SPEED]) else 1.0
    # the force follows the slip through the tire's relaxation length (Pacejka 2012 ch.
    # 7.2.1): the slip's time constant is the low-pass's plus sigma / u (one gain for the
    # slip ratios, one for the slip angles)
    tau_x = tau + prm[P_RELAXX] / speed
    tau_y = tau + prm[P_RELAXY] / speed
    b_x = 1.0 - math.exp(-dt / tau_x) if (tau_x > 0.0 and dt > 0.0) else 1.0
    b_y = 1.0 - math.exp(-dt / tau_y) if (tau_y > 0.0 and dt > 0.0) else 1.0
    for i in range(N_LP):
        col = _LP_COLS[i]
        b = beta
        if I_KAPPA <= col < I_SFX:
            b = b_x
        elif col >= I_ALPHA:
            b = b_y
        if gate and _plausible(z, col, prm):
            if t - st[S_LPT + i] > 5.0 * tau or not math.isfinite(st[S_LP + i]):
                st[S_LP + i] = z[col]  # first sample, or after a gap
            else:
                # quasi-steady test: the sample far from the filtered signal is a transient
                # (wheel oscillation, brake release): the static curve does not hold
                # (wheel oscillation, brake release): the static curve does not hold. A
                # single far sample (a spike) is kept out of the filter; when the next one
                # is far too, the signal has moved and the filter restarts from it.
                dev = abs(z[col] - st[S_LP + i])
                far = dev > prm[P_BENDK] * (
                    _column_sigma(z, col, prm) + prm[P_QSREL] * abs(st[S_LP + i])
                )
                jump[col] = 1.0 if far else 0.0
                if not far:
                    st[S_LP + i] += b * (z[col] - st[S_LP + i])
                    st[S_JMP + i] = 0.0
                elif st[S_JMP + i] > 0.0:
                    st[S_LP + i] = z[col]
                    st[S_JMP + i] = 0.0
                else:
                    st[S_JMP + i] = 1.0
            st[S_LPT + i] = t
            fresh[col] = 0.0 if jump[col] > 0.0 else 1.0
        zf[col] = st[S_LP + i]
    return beta / (2.0 - beta)


@njit(cache=True)
def effective_fault_mask(flags, mask):
    """The fault bits of ``mask`` that stop the update on a row with ``flags``.

    An a_x / a_y excluded for a bias step (``bias_step``) raises ``implausible_input`` on
    every row until the offset goes: the planar EKF bridges the channel from the speed
    sensors (a_x from the rate of u, a_y from u r), so the observers' forces and slips stay
    sound and the friction update goes on; ``implausible_input`` stops it again as soon as
    another exclusion (a spike, a wheel-speed fault, a unit change) is on the row.
    """
    if (flags & _BIAS) != 0 and (flags & _OTHER_EXCLUSIONS) == 0:
        return mask & ~_IMPLAUSIBLE
    return mask


@njit(cache=True)
def _observed(obs, h):
    """Mark the wheels of measurement row ``h`` (its non-zero entries) as observed."""
    for i in range(h.shape[0]):
        if h[i] != 0.0:
            obs[i] = 1.0


@njit(cache=True)
def _bound_update(x, P, h, bound, r, obs, lo, hi, wk):
    """A friction-circle bound ``h x >= bound`` (variance ``r``) into the filter; the
    wheels of ``h`` observed."""
    _update(x, P, h, bound, r, lo, hi, wk)
    _observed(obs, h)


@njit(cache=True)
def _brush_source(j, y, slip, c, sig_c, y_perp, sig_y, sig_slip, inflate, t, st, x, P, h, so,
                  obs, out, o_z, o_sz, prm, lo, hi, wk):  # fmt: skip
    """Source ``j`` (wheel 0-3: longitudinal, 4 + axle: lateral): its brush-model mu
    observation (B1-B8, into ``so``) into the filter along row ``h`` once it persists.

    ``y`` the force over the load [-], ``slip`` the slip ratio or tan(slip angle) and
    ``sig_slip`` its sigma, ``c`` the slip stiffness read against and ``sig_c`` its sigma
    [-], ``y_perp`` the perpendicular force over the load [-], ``sig_y``
    the sigma of ``y``; the observation and its sigma go to ``out[o_z]``, ``out[o_sz]``
    and the wheels of ``h`` are observed when the sigma is at most ``sigma_informative``.
    """
    brush_mu_observation(
        y, slip, c, y_perp, sig_y, sig_slip, sig_c,
        prm[P_MODEL], prm[P_HMIN], prm[P_YMIN], prm[P_BENDK], prm[P_SLIDE], prm[P_SLIDESIG], so,
    )  # fmt: skip
    if _persists(so[0] == OBS_VALUE, st, S_PERS + j, t, prm[P_PERSIST]):
        out[o_z] = so[1]
        out[o_sz] = so[2]
        _update(x, P, h, so[1], so[2] ** 2 * inflate, lo, hi, wk)
        if so[2] <= prm[P_SINF]:
            _observed(obs, h)


@njit(cache=True)
def _stiffness_source(j, y, slip, mu_est, mu_pess, sig_y, sig_slip, t, dt, st, prm, c0):
    """Source ``j``'s stiffness (state ``S_C + j``, variance ``S_VC + j``) from the point
    (``slip``, ``y``) where the tire is linear even for the pessimistic mu ``mu_pess``
    (``mu_est`` the filter's mu; ``c0`` the vehicle file's stiffness).

    Not before ``S_TCLEARN`` (``stiffness_hold`` seconds after the stream's start and after
    every fault row: the observers' warm-up and transients); one independent point per
    ``stiffness_corr_time`` seconds (the slip estimate's error is slow); the stiffness kept
    within ``stiffness_band`` of ``c0``."""
    if t < st[S_TCLEARN] or not (dt > 0.0):
        return
    decorrelate = max(prm[P_CCORR] / dt, 1.0)
    band = prm[P_CBAND]
    cn, vn = stiffness_update(
        st[S_C + j], st[S_VC + j], y, slip, mu_est, mu_pess, prm[P_THLIN],
        sig_y * math.sqrt(decorrelate), sig_slip * math.sqrt(decorrelate), 3.0 * sig_slip,
        (1.0 - band) * c0, (1.0 + band) * c0,
    )  # fmt: skip
    st[S_C + j] = cn
    st[S_VC + j] = vn


@njit(cache=True)
def _window_stiffness_used(a, var_a, c0, prm):
    """Whether an axle's point source reads against its window's slope ``a`` (variance
    ``var_a``) rather than the file's ``c0``: always, unless ``slope_lateral_lower_only``
    is set; then only where ``a`` lies below ``c0`` by at least ``slope_lateral_nsigma``
    of its sigma (a tire shown to be softer than the file's)."""
    if prm[P_SLLOWER] <= 0.0:
        return True
    return c0 - a >= prm[P_SLNSIG] * math.sqrt(max(var_a, 0.0))


@njit(cache=True)
def _slope_source(st, k, win, x, P, h, y, slip, y_perp, sig_slip, t, dt, prm, c0, obs, out, lo,
                  hi, wk, use):  # fmt: skip
    """Channel ``k``'s point into its slip-slope window, and the window's mu (S1-S3) into
    the filter: one independent observation per ``win`` seconds (the window's points
    overlap from one sample to the next). ``k`` 0-3: a wheel's slip ratio (H = e_k); 4, 5:
    an axle's tan(alpha) (H = (e_l + e_r) / 2). ``use`` false: the window is fed and
    solved (its slope read by the point source) but gives no value of its own."""
    sl = st[S_SLOPE + k * N_SLOPE_STATE : S_SLOPE + (k + 1) * N_SLOPE_STATE]
    cs = c0 * abs(slip)
    theta = brush_theta_from_ratio(abs(y) / cs) if cs > 0.0 else 0.0
    dt_w = t - sl[SL_T] if math.isfinite(sl[SL_T]) else 0.0
    slope_forget(sl, t, win)
    theta_max = prm[P_SLTHMAXY] if k >= 4 else prm[P_SLTHMAX]
    if theta <= theta_max and y * slip >= 0.0:
        slope_update(sl, y, slip, dt_w, win, prm[P_SLFLOOR], c0)
    sol = st[S_SOL : S_SOL + 8]
    slope_solve(sl, c0, prm[P_SLPRIOR], prm[P_SLFLOOR], max(prm[P_TAUC] / dt, 1.0), sol)
    sl[SL_THETA] = sol[0]
    sl[SL_THETA + 1] = sol[1]
    sl[SL_THETA + 2] = sol[2]
    sl[SL_VAR_A] = sol[3]
    so = st[S_SO : S_SO + 5]
    slope_mu_observation(sol, y_perp, sig_slip, prm[P_MODEL], prm[P_SLHMIN], prm[P_YMIN],
                         prm[P_SLK], so)  # fmt: skip
    if so[0] == OBS_VALUE and use:
        out[O_ZS + k] = so[1]
        out[O_SZS + k] = so[2]
        h[:] = 0.0
        if k < 4:
            h[k] = 1.0
            obs_l, obs_r = k, k
        else:
            obs_l, obs_r = 2 * (k - 4), 2 * (k - 4) + 1
            h[obs_l] = 0.5
            h[obs_r] = 0.5
        _update(x, P, h, so[1], so[2] ** 2 * max(win / dt, 1.0), lo, hi, wk)
        if so[2] <= prm[P_SINF]:
            obs[obs_l] = 1.0
            obs[obs_r] = 1.0


@njit(cache=True)
def state_views(st):
    """The views of a fusion state ``st`` that :func:`fusion_update` takes: x, P and the
    work arrays (zf, fresh, jump, obs, h, so, wk), made once per stream rather than per
    sample."""
    return (st[S_X : S_X + 4], st[S_P : S_P + 16].reshape((4, 4)),
            st[S_ZF : S_ZF + N_INPUTS], st[S_FRESH : S_FRESH + N_INPUTS],
            st[S_JUMP : S_JUMP + N_INPUTS], st[S_OBSW : S_OBSW + 4], st[S_H : S_H + 4],
            st[S_SO : S_SO + 5], st[S_WK : S_WK + 12])  # fmt: skip


@njit(cache=True)
def fusion_kernel(z, t, st, prm, c_prior, fault_mask, out):
    """One sample of the friction fusion: :func:`fusion_update` (its parameters) on the
    views of ``st`` (:func:`state_views`)."""
    x, P, zf, fresh, jump, obs, h, so, wk = state_views(st)
    fusion_update(z, t, st, x, P, zf, fresh, jump, obs, h, so, wk, prm, c_prior, fault_mask,
                  out)  # fmt: skip


@njit(cache=True)
def fusion_update(z, t, st, x, P, zf, fresh, jump, obs, h, so, wk, prm, c_prior, fault_mask,
                  out):  # fmt: skip
    """One sample of the friction fusion.

    Parameters
    ----------
    z : ndarray, shape (N_INPUTS,)
        Inputs in :data:`INPUT_COLUMNS` order.
    t : float
        Time [s].
    st : ndarray, shape (N_STATE,)
        State (updated in place).
    prm : ndarray
        :meth:`FusionSettings.to_array`.
    c_prior : ndarray, shape (6,)
        :func:`stiffness_priors`.
    fault_mask : int
        Flag bits that stop every update.
    out : ndarray, shape (N_OUTPUTS,)
        :data:`OUTPUT_COLUMNS`.
    x, P, zf, fresh, jump, obs, h, so, wk : ndarray
        Views of ``st`` (:func:`state_views`): the state x, P and the work arrays.
    """
    var_max = prm[P_SIGMAX] ** 2
    lo, hi = prm[P_MUMIN], prm[P_MUMAX]
    if st[S_STARTED] == 0.0:
        for i in range(4):
            x[i] = prm[P_MU0]
            for j in range(4):
                P[i, j] = var_max * _wheel_correlation(i, j, prm[P_RTRACK], prm[P_RAXLE])
        for i in range(6):
            st[S_C + i] = c_prior[i]
            st[S_VC + i] = (prm[P_CREL] * c_prior[i]) ** 2
        for i in range(N_LP):
            st[S_LP + i] = math.nan
            st[S_LPT + i] = -math.inf
        for i in range(6):
            st[S_TRANS + i] = -math.inf
            st[S_PERS + i] = math.nan
        st[S_TFAULT] = -math.inf
        st[S_TFAULT0] = -math.inf
        st[S_TCLEARN] = t + prm[P_CHOLD]  # the observers' warm-up
        for k in range(6):
            slope_reset(st[S_SLOPE + k * N_SLOPE_STATE : S_SLOPE + (k + 1) * N_SLOPE_STATE],
                        prm[P_SLFLOOR])  # fmt: skip
        st[S_T] = t
        st[S_TOBS] = -math.inf
        for i in range(4):
            st[S_TOBSW + i] = -math.inf
        st[S_STARTED] = 1.0
    dt = t - st[S_T]
    if not (dt > 0.0) or not math.isfinite(dt):
        dt = 0.0
    if math.isfinite(t):
        st[S_T] = max(st[S_T], t)
    _predict(x, P, dt, prm[P_Q], prm[P_RTRACK], prm[P_RAXLE], var_max, prm[P_MU0], prm[P_PRIORT])
    for i in range(6):  # the stiffness' random walk, at most back to its prior's spread
        var_c0 = (prm[P_CREL] * c_prior[i]) ** 2
        st[S_VC + i] = min(st[S_VC + i] + var_c0 * dt / prm[P_CTIME], var_c0)
    # one independent observation per tau_corr seconds at most
    inflate = prm[P_TAUC] / dt if dt > 0.0 else math.inf
    if inflate < 1.0:
        inflate = 1.0
    for i in range(O_ZX, O_SZY + 2):
        out[i] = math.nan
    for i in range(O_ZS, O_SZS + 6):
        out[i] = math.nan
    flags = int(z[I_FLAGS]) if math.isfinite(z[I_FLAGS]) else 0
    fault = (flags & effective_fault_mask(flags, fault_mask)) != 0 or not (
        z[I_SPEED] >= prm[P_SPEEDMIN]
    )
    # a wheel far beyond any slip a tire runs at (a dead wheel-speed sensor, a locked
    # wheel): the observers that combine the wheels cannot be trusted at this sample
    for w in range(4):
        if math.isfinite(z[I_KAPPA + w]) and abs(z[I_KAPPA + w]) > prm[P_SLIPMAX]:
            fault = True
    if fault:
        if st[S_TFAULT] < t - dt - 1e-9:  # also at the first fault (-inf)
            st[S_TFAULT0] = t  # a new fault episode (the previous sample was clean)
        st[S_TFAULT] = t
        st[S_TCLEARN] = t + prm[P_CHOLD]
    # no update on a fault, nor after it while the observers' transients die out: for ten
    # times the episode's length (an isolated, rejected spike costs a tenth of a second at
    # 100 Hz), at most fault_hold seconds; nor on a repeated time stamp
    hold = min(prm[P_FAULTHOLD], 10.0 * (st[S_TFAULT] - st[S_TFAULT0] + dt))
    gate = not fault and t - st[S_TFAULT] >= hold and math.isfinite(inflate)
    for i in range(4):
        obs[i] = 0.0
        h[i] = 0.0
    var_lp = _prefilter(z, t, dt, gate, st, prm, zf, fresh, jump)
    settle = prm[P_SETTLE]
    for w in range(4):
        if jump[I_FX + w] > 0.0 or jump[I_FZ + w] > 0.0 or jump[I_KAPPA + w] > 0.0:
            st[S_TRANS + w] = t
    for a in range(2):
        if jump[I_FY + a] > 0.0 or jump[I_ALPHA + a] > 0.0:
            st[S_TRANS + 4 + a] = t
    if gate:
        # ---- longitudinal sources, one per wheel (B1-B8)
        for w in range(4):
            if not (fresh[I_FZ + w] > 0.0 and fresh[I_FX + w] > 0.0 and fresh[I_KAPPA + w] > 0.0):
                continue
            if t - st[S_TRANS + w] < settle:
                continue
            fz = zf[I_FZ + w]
            fx = zf[I_FX + w]
            kap = zf[I_KAPPA + w]
            y = fx / fz
            if abs(y) > prm[P_YMAX] or abs(kap) > prm[P_SLIPMAX]:
                continue
            a = w // 2
            fz_axle = zf[I_FZ + 2 * a] + zf[I_FZ + 2 * a + 1]
            fy_a = zf[I_FY + a]
            y_perp = fy_a / fz_axle if (fresh[I_FY + a] > 0.0 and fz_axle > 0.0) else 0.0
            sfx = z[I_SFX + w] if math.isfinite(z[I_SFX + w]) else prm[P_SFX]
            sig_y = sfx / fz * math.sqrt(var_lp)
            sig_kap = _sigma_or(z[I_SKAP + w], prm[P_SKAPPA])
            c = st[S_C + w]
            sig_c = stiffness_sigma(c, st[S_VC + w], c_prior[w])
            h[:] = 0.0
            h[w] = 1.0
            sig_w = math.sqrt(P[w, w])
            _brush_source(w, y, kap, c, sig_c, y_perp, sig_y, sig_kap, inflate, t, st, x, P, h,
                          so, obs, out, O_ZX + w, O_SZX + w, prm, lo, hi, wk)  # fmt: skip
            # friction circle of the wheel alone: mu_w >= |Fx_w| / Fz_w (also in sliding)
            bound = abs(y) - prm[P_BOUNDK] * sig_y
            if math.isfinite(so[4]):
                bound = so[4] - prm[P_BOUNDK] * sig_y
            if x[w] < bound:
                _bound_update(x, P, h, bound, (sig_y * sig_y) * inflate, obs, lo, hi, wk)
            # the slip-slope regression of the wheel (S1-S3)
            if prm[P_SLWIN] > 0.0:
                _slope_source(st, w, prm[P_SLWIN], x, P, h, y, kap, y_perp, sig_kap, t, dt, prm,
                              c_prior[w], obs, out, lo, hi, wk, True)  # fmt: skip
            # stiffness where the tire is linear even for a pessimistic mu
            _stiffness_source(w, y, kap, x[w], x[w] - 2.0 * sig_w, sig_y, sig_kap, t, dt, st,
                              prm, c_prior[w])  # fmt: skip
        # ---- lateral sources, one per axle, and the axle's friction circle
        for a in range(2):
            if not (fresh[I_FZ + 2 * a] > 0.0 and fresh[I_FZ + 2 * a + 1] > 0.0
                    and fresh[I_FY + a] > 0.0):  # fmt: skip
                continue
            fz_axle = zf[I_FZ + 2 * a] + zf[I_FZ + 2 * a + 1]
            fy_a = zf[I_FY + a]
            alpha = zf[I_ALPHA + a]
            y = fy_a / fz_axle
            if abs(y) > prm[P_YMAX]:
                continue
            fx_l, fx_r = zf[I_FX + 2 * a], zf[I_FX + 2 * a + 1]
            both = fresh[I_FX + 2 * a] > 0.0 and fresh[I_FX + 2 * a + 1] > 0.0
            fx_a = fx_l + fx_r if both else 0.0
            y_perp = fx_a / fz_axle
            if abs(y_perp) > prm[P_YMAX]:
                y_perp = 0.0
            sfy = z[I_SFY + a] if math.isfinite(z[I_SFY + a]) else prm[P_SFY]
            sig_y = sfy / fz_axle * math.sqrt(var_lp)
            h[:] = 0.0
            h[2 * a] = 0.5
            h[2 * a + 1] = 0.5
            mu_a = 0.5 * (x[2 * a] + x[2 * a + 1])
            sig_a = math.sqrt(max(hph(P, h), 0.0))
            if fresh[I_ALPHA + a] > 0.0 and t - st[S_TRANS + 4 + a] >= settle:
                slip = math.tan(alpha)
                sig_alp = _sigma_or(z[I_SALP + a], prm[P_SALPHA])
                c = st[S_C + 4 + a]
                sig_c = stiffness_sigma(c, st[S_VC + 4 + a], c_prior[4 + a])
                k_sl = S_SLOPE + (4 + a) * N_SLOPE_STATE
                a_w = st[k_sl + SL_THETA]
                if prm[P_SLWINY] > 0.0 and a_w > 0.0 and _window_stiffness_used(
                        a_w, st[k_sl + SL_VAR_A], c_prior[4 + a], prm):  # fmt: skip
                    # the axle's own stiffness, identified by its slip-slope window
                    # within stiffness_band of the file's
                    band = prm[P_CBAND] * c_prior[4 + a]
                    c = min(max(a_w, c_prior[4 + a] - band), c_prior[4 + a] + band)
                    if prm[P_SLLOWER] > 0.0:  # it may only lower the file's stiffness
                        c = min(c, c_prior[4 + a])
                    sig_c = math.sqrt(max(st[k_sl + SL_VAR_A], 0.0))
                _brush_source(4 + a, y, slip, c, sig_c, y_perp, sig_y, sig_alp, inflate, t, st, x,
                              P, h, so, obs, out, O_ZY + a, O_SZY + a, prm, lo, hi, wk)  # fmt: skip
                _stiffness_source(4 + a, y, slip, mu_a, mu_a - 2.0 * sig_a, sig_y, sig_alp, t,
                                  dt, st, prm, c_prior[4 + a])  # fmt: skip
                # the axle's slip-slope regression: its own stiffness with the bend (S1-S3)
                if prm[P_SLWINY] > 0.0:
                    _slope_source(st, 4 + a, prm[P_SLWINY], x, P, h, y, slip, y_perp, sig_alp, t,
                                  dt, prm, c_prior[4 + a], obs, out, lo, hi, wk,
                                  prm[P_SLOBSY] > 0.0)  # fmt: skip
            # friction circle of the axle: mu_a >= sqrt(Fx_a^2 + Fy_a^2) / Fz_a
            util = math.sqrt(y * y + y_perp * y_perp)
            bound = util - prm[P_BOUNDK] * sig_y
            mu_a = 0.5 * (x[2 * a] + x[2 * a + 1])
            if mu_a < bound:
                _bound_update(x, P, h, bound, sig_y * sig_y * inflate, obs, lo, hi, wk)
        # ---- an external source of the vehicle mu with its own sigma (e.g. SOFNN)
        mu_e, sig_e = z[I_MU_EXT], z[I_SIG_EXT]
        if math.isfinite(mu_e) and math.isfinite(sig_e) and sig_e > 0.0:
            h[:] = 0.25
            _update(x, P, h, mu_e, sig_e * sig_e * inflate, lo, hi, wk)
    # ---- outputs
    any_obs = False
    for w in range(4):
        if obs[w] > 0.0:
            st[S_TOBSW + w] = t
            any_obs = True
    if any_obs:
        st[S_TOBS] = t
    h[:] = 0.25
    out[O_MU] = _dot(h, x)
    out[O_SIG] = math.sqrt(max(hph(P, h), 0.0))
    # observable: the gate is open, sigma is small and a tire showed mu within `recent`
    open_ = 1.0 if gate else 0.0
    out[O_OBS] = open_ * (out[O_SIG] <= prm[P_SOBS]) * (t - st[S_TOBS] <= prm[P_RECENT])
    for w in range(4):
        out[O_MUW + w] = x[w]
        out[O_SIGW + w] = math.sqrt(max(P[w, w], 0.0))
        recent_w = t - st[S_TOBSW + w] <= prm[P_RECENT]
        out[O_OBSW + w] = open_ * (out[O_SIGW + w] <= prm[P_SOBS]) * recent_w
    for a in range(2):
        h[:] = 0.0
        h[2 * a] = 0.5
        h[2 * a + 1] = 0.5
        out[O_MUA + a] = _dot(h, x)
        out[O_SIGA + a] = math.sqrt(max(hph(P, h), 0.0))
    for i in range(4):
        out[O_CX + i] = st[S_C + i]
    for a in range(2):
        out[O_CY + a] = st[S_C + 4 + a]


@njit(cache=True)
def fusion_run_kernel(Z, T, st, prm, c_prior, fault_mask, OUT):
    """:func:`fusion_kernel` over every row (the same kernel as ``step``)."""
    for k in range(T.shape[0]):
        fusion_kernel(Z[k], T[k], st, prm, c_prior, fault_mask, OUT[k])


def fault_mask(names=_FAULTS) -> int:
    """Bit mask of the guard's flags that stop the friction update."""
    m = 0
    for n in names:
        m |= FLAG_BITS[n]
    return m


class FrictionFusion:
    """The friction stage: physics sources fused in a random-walk Kalman filter.

    Parameters
    ----------
    vehicle : VehicleParams
        Gives the slip-stiffness priors (:func:`stiffness_priors`).
    settings : FusionSettings, optional
    sigma_scale : float, optional
        Calibration factor of the reported sigmas (cross-fitted on validation runs) [-];
        the observable flag compares the calibrated sigma with ``sigma_observable``.

    Notes
    -----
    ``step`` and ``run`` call the same compiled kernel, so a recording run in one call
    equals the same recording stepped sample by sample.
    """

    def __init__(self, vehicle, settings: FusionSettings | None = None, sigma_scale: float = 1.0):
        self.vehicle = vehicle
        self.settings = settings or FusionSettings()
        self.sigma_scale = float(sigma_scale)
        self.reset()

    def reset(self) -> None:
        """A new stream: the prior mu, the vehicle file's stiffnesses."""
        self._prm = self.settings.to_array()
        # the observable flag reads the calibrated sigma: sigma * scale <= sigma_observable
        self._prm[P_SOBS] /= self.sigma_scale
        self._c_prior = stiffness_priors(self.vehicle)
        self._mask = fault_mask()
        self._st = np.zeros(N_STATE)
        self._out = np.zeros(N_OUTPUTS)

    def _scaled(self, out: np.ndarray) -> np.ndarray:
        out = out.copy()
        sig = [O_SIG, *range(O_SIGW, O_SIGW + 4), O_SIGA, O_SIGA + 1]
        out[..., sig] *= self.sigma_scale
        return out

    def step(self, t: float, inputs: np.ndarray) -> np.ndarray:
        """One sample: ``inputs`` in :data:`INPUT_COLUMNS` order; returns :data:`OUTPUT_COLUMNS`."""
        z = np.asarray(inputs, dtype=np.float64)
        if z.shape != (N_INPUTS,):
            raise ValueError(f"expected {N_INPUTS} inputs, got shape {z.shape}")
        fusion_kernel(z, float(t), self._st, self._prm, self._c_prior, self._mask, self._out)
        return self._scaled(self._out)

    def run_arrays(self, T: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """Rows of inputs (continuing the current state); rows of outputs."""
        Z = np.ascontiguousarray(Z, dtype=np.float64)
        T = np.ascontiguousarray(T, dtype=np.float64)
        OUT = np.empty((T.shape[0], N_OUTPUTS))
        fusion_run_kernel(Z, T, self._st, self._prm, self._c_prior, self._mask, OUT)
        return self._scaled(OUT)

    def run(self, frame: pd.DataFrame) -> pd.DataFrame:
        """A whole recording (resets first): columns ``t`` and :data:`INPUT_COLUMNS`.

        Missing optional columns (sigmas, the external source) read as NaN; a missing
        ``flags`` column as 0.
        """
        import pandas as pd

        self.reset()
        n = len(frame)
        Z = np.full((n, N_INPUTS), np.nan)
        for i, c in enumerate(INPUT_COLUMNS):
            if c in frame:
                Z[:, i] = frame[c].to_numpy(dtype=float)
            elif c == "flags":
                Z[:, i] = 0.0
        OUT = self.run_arrays(frame["t"].to_numpy(float), Z)
        df = pd.DataFrame(OUT, columns=list(OUTPUT_COLUMNS), index=frame.index)
        for c in ("mu_observable", *(f"mu_observable_{w}" for w in WHEELS)):
            df[c] = df[c] > 0.5
        return df

    def __repr__(self) -> str:
        return f"FrictionFusion(sigma_scale={self.sigma_scale:g})"


__all__ = [
    "INPUT_COLUMNS",
    "OUTPUT_COLUMNS",
    "FrictionFusion",
    "FusionSettings",
    "fault_mask",
    "fusion_kernel",
    "fusion_run_kernel",
    "stiffness_priors",
]
