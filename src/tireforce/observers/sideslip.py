"""Sideslip / vehicle-state observer: kinematic EKF with brush-model axle slip measurements.

State (index constants below), all in the body frame of ISO 8855::

    x = [u, v, r, r_dot, b_ax, b_ay, s_C, mu]

u, v: CG velocity [m/s]; r: yaw rate [rad/s]; r_dot: yaw acceleration [rad/s^2];
b_ax, b_ay: accelerometer biases [m/s^2]; s_C: scale of the identified axle cornering
stiffness on this car [-] (held at 1 unless ``adapt_stiffness``; observable in cornering
through the front-rear slip difference alpha_f - alpha_r = delta - l r / u); mu: the road
friction the axle tire model saturates at [-] (``measurement="force"``, the default: a
state with prior ``mu`` +- ``mu_sigma``, Ornstein-Uhlenbeck back to that prior with
``friction_time_constant`` seconds, P_mu <- phi^2 P_mu + sigma_0^2 (1 - phi^2), phi =
exp(-dt / tau_mu), and held in :data:`MU_RANGE`; ``measurement="slip"``: not estimated,
the friction input or the prior is used as given).

**Process (kinematic integration, always on).** The accelerometers drive the velocity
equations as inputs, compensated for the body's roll and pitch (gravity seen by a sensor
fixed to the rolling body: a_y,m = a_y cos(phi) + g sin(phi), a_x,m = a_x cos(theta) -
g sin(theta), with the quasi-static gradients phi = k_phi a_y and theta = -k_theta a_x of
the identified :class:`~tireforce.observers.axle_tire.AxleTireModel`)::

    a_x = (a_x,m - b_ax) / (1 + g k_theta),   a_y = (a_y,m - b_ay) / (1 + g k_phi)   (E1)
    u' = a_x + r v,  v' = a_y - r u,  r' = r_dot,  r_dot', b_ax', b_ay' = white noise   (E2)

discretised with Euler over the measured time step, F = I + dt df/dx,
P <- F P F^T + Q dt (E3; Q are spectral densities, so 50, 100 and 200 Hz behave alike).

**Measurements** (scalar, sequential; each skipped when its channel is NaN):

=================  ==========================================================  ==========
name               h(x)  = z                                                   eq.
=================  ==========================================================  ==========
gyro               r = yaw_rate                                                (E4)
wheel ij           v_x,ij(u, r, delta_ij) = omega_ij R_w (S21; updates u only)  (E5)
GPS / INS speed    u = u_gps (only when the stream carries ``u``)              (E6)
rear axle slip     alpha_r(x) = atan(F^-1(F_yr(a_y, r_dot); s_C C_r, d mu Fz_r))
                   + tau alpha_r_dot                                           (E7)
front axle slip    the same for the front axle                                 (E8)
standstill         v = 0, only below ``min_speed``                             (E9)
steady state       v_dot = a_y - r u = 0, only when the low-passed r_dot and   (E11)
                   delta_dot are small (gated and inflated by them)
rear axle force    F_yr(a_y, r_dot) = F(tan alpha_r,lag(x); s_C C_r, d mu Fz_r)  (E7f)
front axle force   the same for the front axle                                 (E8f)
friction input     mu = mu_in, variance sigma_in^2 max(1, T_in / dt)            (E12)
=================  ==========================================================  ==========

``measurement="force"`` (default): the friction is a state and each axle's planar force is
fused, per sample, in two forms that share its information: E7f/E8f with variance R_f / w
and E7/E8 with R_s / (1 - w), so that it counts once (w I_f + (1 - w) I_s). E7f/E8f compare
the tire model's force at the relaxed kinematic slip alpha_lag = alpha - tau alpha_dot with
the planar force: towards and beyond the peak dF/d alpha -> 0 and dF/d mu -> d F_z, so an
axle at its peak informs the friction instead of being skipped. Its share w rises with the
model's friction sensitivity g = |dF/d F_peak| at the kinematic slip and the state's
friction (brush: 3 z^2 - 2 z^3, z = C |t| / (3 F_peak)) as a smoothstep from 0 at
``peak_gate - peak_band`` = 0.5 (87.5 % of the peak) to 1 at ``peak_gate + peak_band`` =
0.9 (:func:`force_form_weight`): below, the curvature of the identified form would be read
as friction (on the compact validation plant a force form everywhere gave 0.55 deg RMSE
against 0.06), and a hard switch at 0.5 (the former design, ``peak_band`` 0) turned
rounding noise that flips it into jumps of v (issue 12's CAN quantisation; the blend keeps
innovations and gains continuous in the planar force; band chosen on validation runs, see
``peak_band``). E7/E8 run at the state's friction mu_hat +- sigma_mu, so the other axle's
slip is read at the friction the saturated one showed (kinematic integration carries v
while neither is fused). E7f's
variance is E7's terms mapped by dF/d alpha, the stiffness term by dF/dC (forward
differences, either form). A friction estimate given as input (E12) is correlated over
T_in = ``friction_input_time``. The friction state is the axle model's effective peak, a
nuisance state of this observer (not a road-friction output).

E7/E8 are the model: the planar equations (S17-S19, longitudinal forces neglected) give the
axle lateral forces F_yr = (m a_y a - I_z r_dot)/l and F_yf cos(delta) = (m a_y b +
I_z r_dot)/l; the axle tire model F (brush by default, :mod:`tireforce.observers.axle_tire`)
turns each into the slip angle it implies, compared with the kinematic slip angle of the
axle centre (S22: alpha_r = -atan((v - b r)/u), alpha_f = delta - atan((v + a r)/u)). The
tire force follows the slip through the relaxation lag tau = sigma_relax / u (Pacejka 2012,
sec. 7.2; sigma_relax identified), so the force-implied slip is corrected by tau alpha_dot,
alpha_dot from the kinematics. The pseudo-measurement 0 = alpha_meas(r_dot, b_ay, r, s_C) -
alpha(x) is linearised in every state it depends on. Its variance grows where the model is
uncertain:

* force noise (accelerometer, fit residual) times (d alpha/dF)^2, which diverges as the
  tire saturates (the slope of the tire curve goes to 0),
* friction: the spread between the slip at mu and at mu - k sigma_mu; when the force is
  beyond the peak at mu - k sigma_mu the update is skipped (no slip information),
* stiffness: sigma_C,rel |alpha| (the identified family on another car),
* the relaxation correction: ``relaxation_error`` tau |alpha_dot|,
* model errors are correlated over ``model_error_time``: sampled faster, the variance is
  scaled by tau_c / dt (200 Hz does not count one model error twice),

so the filter integrates the accelerometers where the model is not trusted (kinematic
fusion) and leans on the tire model in the linear range; in long saturated phases E11
stops the drift. With ``bias_hold`` (off by default) the accelerometer biases are learnt
in the linear range only: an axle's E7/E8/E7f/E8f outside the model's linear range (force-form share
w > 0) and E11 after a sample with such an axle hold them as *considered* states (gain 0,
Joseph form), since there the tire model's force error and a slow saturated drift
(v_dot != 0) would be read as a bias (issue 13: b_ay moved 0.25 m/s^2 in a second); their
random walk is a MEMS sensor's drift (``q_bias_ax``, ``q_bias_ay``). The gyro and wheel-speed noise variances are tracked by covariance
matching (time constant in seconds). Every update is Joseph-form (E10),
P <- (I - K H) P (I - K H)^T + K R K^T, K = P H^T / S, S = H P H^T + R, innovation
y = z - h(x) (filterpy's names), and the normalised innovation squared y^2/S of every scalar
update is summed into the sample's NIS (its degrees of freedom beside it; with a diagonal R
the sequential sum equals the batch NIS); ``nis_model`` is the part of E7, E8 and E11.

The designs compared on validation (``benchmarks/bench_sideslip.py``, ``results/
sideslip.json``) are settings of the same kernel: ``design="brush"`` (both axles, brush
model; kept), ``adapt_stiffness=True`` (estimate s_C), with or without a friction input,
and ``design="kinematic"`` (kinematic integration with a linear rear-axle slip measurement
gated by the utilisation).

All kernels are numba ``njit(cache=True)`` functions on preallocated arrays; ``step`` and
``run`` of :class:`SideslipObserver` call the same per-sample kernel (batch == step).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tireforce.contract import WHEELS
from tireforce.errors import TireforceError
from tireforce.observers._linalg import hph, joseph_update_n
from tireforce.observers.axle_tire import (
    FORMS,
    AxleTireModel,
    axle_cornering_stiffness,
    axle_force,
    axle_inverse,
    axle_slope,
)
from tireforce.params import load_vehicle
from tireforce.params.vehicle import GRAVITY
from tireforce.physics.kinematics import slip_angle, steer_per_wheel, wheel_centre_velocity
from tireforce.sensors.guard import AX, AY, CHANNELS, DELTA_FL, N_CHANNELS, OMEGA, U_GPS, YAW_RATE

if TYPE_CHECKING:  # the frames of `run` only: `estimate` does without pandas
    import pandas as pd

N_STATES = 8
U, V, R, RDOT, B_AX, B_AY, S_C, MU = range(N_STATES)
STATE_NAMES = ("u", "v", "yaw_rate", "yaw_acceleration", "bias_ax", "bias_ay", "stiffness_scale",
               "friction")  # fmt: skip

DESIGNS_MEASUREMENT = ("force", "slip")
#: Range the friction state is held in (projection after each update) [-].
MU_RANGE = (0.05, 2.0)

DESIGNS = ("brush", "kinematic")

# ------------------------------------------------------------------ parameter array layout
(P_DT, P_M, P_IZ, P_A, P_B, P_H, P_RW, P_K1, P_K2, P_D, P_KPHI, P_KTHETA, P_SFA, P_SFR,
 P_SCREL, P_RELAX, P_QU, P_QV, P_QR, P_QRDOT, P_QBAX, P_QBAY, P_SAX, P_SAY, P_SGYRO,
 P_SWHEEL, P_SLIP0, P_SUGPS, P_MU, P_SMU, P_KMU, P_UMIN, P_TAUSTEER, P_FRONT, P_LINEAR,
 P_UTILGATE, P_MAXDT, P_SALPHA0, P_ADAPT, P_QS, P_SS0, P_SRATIO, P_FORM, P_SHC,
 P_SHE, P_SUTIL, P_RELAXERR, P_SPEAK, P_TAUSS, P_SVDOT, P_SSRDOT, P_SSDDOT,
 P_SSGATE, P_TAUR, P_TAUC) = range(55)  # fmt: skip
P_WX = 55  # wheel x (4)
P_WY = 59  # wheel y (4)
P_MEAS, P_MUTAU, P_MUINT, P_FGATE, P_FBAND, P_BHOLD = 63, 64, 65, 66, 67, 68
N_PARAMS = 69
#: Bit mask of the accelerometer-bias states (b_ax, b_ay) for a consider update.
BIAS_BITS = (1 << B_AX) | (1 << B_AY)
#: Slots proportional to the mass (:func:`tireforce.observers.mass.scale_slots`): m and the
#: yaw inertia of the planar axle forces and axle loads (the payload's inertia follows its
#: mass). The stage reads the mass observer's estimate of the sample
#: (:class:`tireforce.observers.stage.SideslipStage`).
MASS_SLOTS = np.array([P_M, P_IZ], dtype=np.int64)

# ------------------------------------------------------------------ packed float state layout
F_X = 0
F_P = F_X + N_STATES
F_ST = F_P + N_STATES * N_STATES
# st: t_prev, initialised, hold ax, hold ay, hold yaw, hold dfl, hold dfr, steer_prev,
#     steer_rate (filtered), nis, nis_dof, flags
N_ST = 19  # ... nis_model, nis_model_dof, adaptive R of gyro and wheels, LP r_dot, LP delta_dot,
#     an axle outside the tire model's linear range at the last sample (bias_hold)
F_H = F_ST + N_ST
F_PH = F_H + N_STATES
F_K = F_PH + N_STATES  # work vectors of the update (gain K, D of joseph_update)
F_D = F_K + N_STATES
F_B = F_D + N_STATES  # work matrix of the prediction
# gains of the sample time, kept while dt repeats: valid, dt, phi_mu, g_steer, g_steady,
# g_gyro, g_wheel (see dt_gains)
F_G = F_B + N_STATES * N_STATES
N_G = 7
N_FLOAT = F_G + N_G

# ------------------------------------------------------------------ kernel output row
(O_T, O_U, O_V, O_R, O_RDOT, O_AX, O_AY, O_BETA, O_SBETA, O_SV, O_ROLL, O_PITCH, O_BAX,
 O_BAY, O_SC, O_NIS, O_NDOF, O_NISM, O_NDOFM, O_FLAGS, O_DFL, O_DFR, O_MU,
 O_SMU) = range(24)  # fmt: skip
N_OUT = 24
N_PUBLIC = 20  # kernel columns in the output (the held steer angles are not)
KERNEL_COLUMNS = ("t", "u", "v", "yaw_rate", "yaw_acceleration", "ax", "ay", "beta",
                  "beta_sigma", "v_sigma", "roll", "pitch", "bias_ax", "bias_ay",
                  "stiffness_scale", "nis", "nis_dof", "nis_model", "nis_model_dof", "flags",
                  "delta_fl", "delta_fr", "friction", "friction_sigma")  # fmt: skip
#: Output columns of :meth:`SideslipObserver.run` (kernel row + the four slip angles).
OUTPUT_COLUMNS = KERNEL_COLUMNS[:N_PUBLIC] + tuple(f"alpha_{w}" for w in WHEELS)

#: Flag bits of the ``flags`` output.
FLAGS = {
    "rear_model": 1,  # the rear-axle slip measurement was fused
    "front_model": 2,  # the front-axle slip measurement was fused
    "saturated": 4,  # an axle was beyond the peak at the plausible friction: skipped
    "missing_input": 8,  # a channel was NaN (skipped / held)
    "low_speed": 16,  # below min_speed: standstill pseudo-measurement, no tire model
    "steady_state": 32,  # the steady-state pseudo-measurement v_dot = 0 (E11) was fused
}


@dataclass(frozen=True, slots=True, kw_only=True)
class SideslipSettings:
    """Noise model and gates of the sideslip observer (every time in seconds).

    Attributes
    ----------
    design : {"brush", "kinematic"}
        ``brush``: both axles with the brush model; ``kinematic``: rear axle only, linear
        tire, fused only while the utilisation is below ``utilisation_gate``.
    measurement : {"force", "slip"}
        ``brush`` design: fuse each axle as a force with the friction a filter state
        (E7f/E8f, E12), or as the slip the force implies at the given friction (E7/E8).
    friction_time_constant : float
        ``force``: time constant of the friction state's return to its prior [s].
    peak_gate : float
        ``force``: centre of the blend of the two forms of an axle's measurement: at
        |dF / dF_peak| = ``peak_gate`` of the model at its kinematic slip the force form
        (E7f/E8f) and the slip form (E7/E8) carry half of the information each [-].
    peak_band : float
        ``force``: half width of that blend in |dF / dF_peak|: the force form's share w
        rises as a smoothstep from 0 at ``peak_gate - peak_band`` to 1 at ``peak_gate +
        peak_band`` (:func:`force_form_weight`); 0 is a hard switch at ``peak_gate`` [-].
        The default 0.7 +- 0.2 (from the former switch at 0.5 to 0.9) was chosen on
        validation runs (seed 0's sedan-mf validation runs and bench_sideslip's compact
        plant; beta RMSE and the beta moved by CAN quantisation) among 0.5 +- 0.1 ... 0.5,
        0.55 +- 0.05, 0.6 +- 0.1, 0.625 +- 0.125, 0.65 +- 0.15 and 0.75 +- 0.25.
    friction_input_time : float
        ``force``: correlation time of a friction input (its variance is scaled by this
        time over dt, so 50, 100 and 200 Hz count it alike) [s].
    q_u, q_v : float
        Velocity model error densities (accelerometer noise, roll dynamics) [(m/s)^2/s].
    q_yaw_rate, q_yaw_acceleration : float
        [(rad/s)^2/s], [(rad/s^2)^2/s].
    q_bias_ax, q_bias_ay : float
        Accelerometer bias random walks [(m/s^2)^2/s]. The default 1e-4 (0.01 m/s^2 in a
        second, 0.1 in 100 s, 1 sigma) lets the tire model's errors at the limit move the
        bias by 0.2-0.4 m/s^2 in a second (issue 13). 1e-6, the candidate with
        ``bias_hold``, is a MEMS accelerometer's in-run drift: 1e-3 m/s^2 in 1 s, 0.01
        m/s^2 in 100 s, 0.06 m/s^2 in an hour, inside the few mg (0.02-0.05 m/s^2) of
        warm-up and temperature drift of automotive/industrial MEMS (the MTi-G-710's
        in-run bias stability is 15 ug = 1.5e-4 m/s^2). Decision ``sideslip_bias``.
    bias_hold : bool
        Consider the accelerometer biases b_ax, b_ay (Schmidt-Kalman: gain 0, the Joseph
        form keeps P consistent) in the tire-model updates (E7/E8, E7f/E8f) of an axle
        outside the model's linear range (its force form's share w > 0, i.e. |dF/dF_peak|
        > ``peak_gate - peak_band``) and in the steady-state update (E11) after a sample
        with an axle so, or skipped beyond the peak: near and beyond the peak the model's
        force error (the curvature, the friction) is not a sensor bias, and in a slow
        saturated drift v_dot = 0 does not hold; the bias is then learnt only in the
        linear range. False (default): the biases estimated by every update. Not kept as
        the default: on validation runs it ties on the forces (mean NRMS 3.306 against
        3.309 %, inside the protocol's 2 % margin) and is mixed on beta (sedan-mf
        validation 0.39/0.34/0.38 deg RMSE at 50/100/200 Hz against 0.28/0.38/0.34 with
        it), though it keeps the bias within 0.02 m/s^2 per second where it moved 0.2-0.4
        (decision ``sideslip_bias``, issue 13).
    sigma_ax, sigma_ay : float
        Accelerometer noise in the force-measurement variance [m/s^2].
    sigma_gyro : float
        Gyro noise [rad/s].
    sigma_wheel, slip_inflation : float
        Wheel speed noise [m/s], inflated by sqrt(1 + (slip / slip_inflation)^2).
    sigma_speed : float
        GPS/INS speed noise [m/s].
    sigma_stiffness_rel : float
        Relative error of the identified axle stiffness on this car [-].
    sigma_alpha : float
        Floor of the slip-measurement noise [rad].
    relaxation_length : float
        Tire relaxation length, lag tau = relaxation_length / u [m]; negative (default):
        the identified one of the model.
    mu, mu_sigma : float
        Friction assumed when no estimate is given, and its sigma [-]; ``force``: the
        friction state's prior and stationary sigma.
    mu_sigmas : float
        The force must be below the peak at mu - mu_sigmas * sigma_mu for an update [-].
    min_speed : float
        Below this the tire model is off and v -> 0 is fused [m/s].
    steer_rate_time_constant : float
        Low-pass of the steer rate |delta_dot| [s].
    utilisation_gate : float
        ``kinematic`` design: fuse only while |F| / (d mu_lo Fz) is below this [-].
    max_dt : float
        A longer gap is integrated as max_dt [s].
    adapt_stiffness : bool
        Estimate the stiffness scale s_C online (prior 1 +- ``sigma_stiffness_scale``,
        random walk ``q_stiffness``); then ``sigma_stiffness_ratio`` replaces
        ``sigma_stiffness_rel`` in the slip-measurement noise.
    q_stiffness : float
        Random walk of s_C [1/s].
    sigma_stiffness_scale : float
        Prior sigma of s_C [-].
    sigma_stiffness_ratio : float
        Relative error of the front/rear stiffness ratio left when s_C is estimated [-].
    model_error_time : float
        Correlation time tau_c of the model (axle slip, steady state) errors: sampled with
        dt < tau_c their variance is multiplied by tau_c / dt, so faster input does not
        count the same model error twice [s]; 0 disables.
    noise_time_constant : float
        Time constant of the covariance matching of the gyro and wheel-speed noise [s]
        (the wheels' is 4x longer); 0 keeps the nominal sigmas.
    sigma_peak_rel : float
        Relative spread of the axle's peak force against mu F_z between tires; adds to
        the friction sigma in the saturation test (and, E7f, sigma_peak_rel F_peak
        dF/dF_peak to the force noise) [-].
    steady_time_constant : float
        Low-pass of r_dot and delta_dot of the steady-state detector [s].
    sigma_vdot : float
        Noise of the steady-state pseudo-measurement v_dot = a_y - r u = 0 (E11) [m/s^2],
        inflated by sqrt(1 + (r_dot_lp / steady_yaw_acceleration)^2 +
        (delta_dot_lp / steady_steer_rate)^2) and skipped when that factor exceeds
        ``steady_gate``.
    steady_yaw_acceleration, steady_steer_rate, steady_gate : float
        [rad/s^2], [rad/s], [-].
    relaxation_error : float
        Relative error of the relaxation correction tau alpha_dot [-].
    use_front_axle : bool
        ``brush`` design: fuse the front axle (E8) as well as the rear.
    sigma_utilisation : float
        Model-form error near the peak: the force sigma grows by
        ``sigma_utilisation`` (|F| / (d mu F_z))^2 |F| [-].
    """

    design: str = "brush"
    measurement: str = "force"  # see the class docstring
    friction_time_constant: float = 10.0
    friction_input_time: float = 1.0
    peak_gate: float = 0.7
    peak_band: float = 0.2
    q_u: float = 0.02
    q_v: float = 0.02
    q_yaw_rate: float = 1e-4
    q_yaw_acceleration: float = 20.0
    q_bias_ax: float = 1e-4
    q_bias_ay: float = 1e-4
    bias_hold: bool = False
    sigma_ax: float = 0.1
    sigma_ay: float = 0.1
    sigma_gyro: float = 0.004
    sigma_wheel: float = 0.05
    slip_inflation: float = 0.02
    sigma_speed: float = 0.1
    sigma_stiffness_rel: float = 0.15
    sigma_alpha: float = 0.002
    relaxation_length: float = -1.0
    mu: float = 0.85
    mu_sigma: float = 0.3
    mu_sigmas: float = 2.0
    min_speed: float = 3.0
    steer_rate_time_constant: float = 0.05
    utilisation_gate: float = 0.5
    max_dt: float = 0.1
    adapt_stiffness: bool = False
    q_stiffness: float = 1e-4
    sigma_stiffness_scale: float = 0.3
    sigma_stiffness_ratio: float = 0.05
    sigma_utilisation: float = 0.0
    use_front_axle: bool = True
    relaxation_error: float = 0.5
    sigma_peak_rel: float = 0.0
    noise_time_constant: float = 5.0
    model_error_time: float = 0.01
    steady_time_constant: float = 0.5
    sigma_vdot: float = 0.1
    steady_yaw_acceleration: float = 0.05
    steady_steer_rate: float = 0.005
    steady_gate: float = 3.0

    def __post_init__(self) -> None:
        if self.design not in DESIGNS:
            raise TireforceError(f"design must be one of {DESIGNS}, got {self.design!r}")
        if self.measurement not in DESIGNS_MEASUREMENT:
            raise TireforceError(
                f"measurement must be one of {DESIGNS_MEASUREMENT}, got {self.measurement!r}"
            )
        for k, v in asdict(self).items():
            if k in ("design", "measurement", "relaxation_length"):
                continue
            if not (math.isfinite(v) and v >= 0):
                raise TireforceError(f"sideslip setting {k} must be finite and >= 0, got {v!r}")

    def to_dict(self) -> dict:
        """JSON-safe dict."""
        return asdict(self)


def parameter_array(vehicle, model: AxleTireModel, settings: SideslipSettings, dt: float):
    """The kernel's parameter array (layout ``P_*``)."""
    s = settings
    p = np.zeros(N_PARAMS)
    p[P_DT], p[P_M], p[P_IZ] = dt, vehicle.mass, vehicle.yaw_inertia
    p[P_A], p[P_B], p[P_H], p[P_RW] = vehicle.a, vehicle.b, vehicle.cg_height, vehicle.wheel_radius
    p[P_K1], p[P_K2], p[P_D] = model.k1, model.k2, model.peak_factor
    p[P_KPHI], p[P_KTHETA] = model.roll_gradient, model.pitch_gradient
    p[P_SFA], p[P_SFR] = model.sigma_force_abs, model.sigma_force_rel
    p[P_SCREL] = s.sigma_stiffness_rel
    p[P_RELAX] = model.relaxation_length if s.relaxation_length < 0 else s.relaxation_length
    p[P_QU], p[P_QV], p[P_QR], p[P_QRDOT] = s.q_u, s.q_v, s.q_yaw_rate, s.q_yaw_acceleration
    p[P_QBAX], p[P_QBAY] = s.q_bias_ax, s.q_bias_ay
    p[P_SAX], p[P_SAY], p[P_SGYRO] = s.sigma_ax, s.sigma_ay, s.sigma_gyro
    p[P_SWHEEL], p[P_SLIP0], p[P_SUGPS] = s.sigma_wheel, s.slip_inflation, s.sigma_speed
    p[P_MU], p[P_SMU], p[P_KMU] = s.mu, s.mu_sigma, s.mu_sigmas
    p[P_UMIN], p[P_TAUSTEER] = s.min_speed, s.steer_rate_time_constant
    p[P_FRONT] = 1.0 if s.design == "brush" and s.use_front_axle else 0.0
    p[P_LINEAR] = 1.0 if s.design == "kinematic" else 0.0
    p[P_UTILGATE], p[P_MAXDT], p[P_SALPHA0] = s.utilisation_gate, s.max_dt, s.sigma_alpha
    p[P_ADAPT] = 1.0 if s.adapt_stiffness else 0.0
    p[P_QS], p[P_SS0], p[P_SRATIO] = s.q_stiffness, s.sigma_stiffness_scale, s.sigma_stiffness_ratio
    p[P_SUTIL], p[P_RELAXERR] = s.sigma_utilisation, s.relaxation_error
    p[P_SPEAK], p[P_TAUR] = s.sigma_peak_rel, s.noise_time_constant
    p[P_TAUC] = s.model_error_time
    p[P_TAUSS], p[P_SVDOT] = s.steady_time_constant, s.sigma_vdot
    p[P_SSRDOT], p[P_SSDDOT], p[P_SSGATE] = (
        s.steady_yaw_acceleration,
        s.steady_steer_rate,
        s.steady_gate,
    )
    p[P_FORM], p[P_SHC], p[P_SHE] = FORMS.index(model.form), model.shape_c, model.shape_e
    p[P_MEAS] = 1.0 if s.measurement == "force" and s.design == "brush" else 0.0
    p[P_MUTAU], p[P_MUINT] = s.friction_time_constant, s.friction_input_time
    p[P_FGATE], p[P_FBAND] = s.peak_gate, s.peak_band
    p[P_BHOLD] = 1.0 if s.bias_hold else 0.0
    p[P_WX : P_WX + 4] = vehicle.wheel_x
    p[P_WY : P_WY + 4] = vehicle.wheel_y
    return p


# ================================================================== filter kernels
@njit(cache=True)
def predict(x, P, ax_c, ay_c, c_x, c_y, dt, phi, prm, B):
    """Prediction over ``dt`` (E2, E3): Euler step of the kinematic model and P <- F P F^T + Q dt.

    ``ax_c``, ``ay_c`` are the gravity-compensated accelerations before the bias (E1 without
    b), ``c_x = 1/(1 + g k_theta)``, ``c_y = 1/(1 + g k_phi)`` their bias gains; ``phi`` =
    exp(-dt / tau_mu) (:func:`dt_gains`); ``B`` an (n, n) work array.
    """
    n = N_STATES
    u, v, r, rd = x[U], x[V], x[R], x[RDOT]
    a_x = ax_c - c_x * x[B_AX]
    a_y = ay_c - c_y * x[B_AY]
    x[U] = u + dt * (a_x + r * v)
    x[V] = v + dt * (a_y - r * u)
    x[R] = r + dt * rd
    # F = I + dt df/dx has three non-trivial rows (U, V, R); F P F^T is written out with
    # them, in the same order of summation as the dense product (identical results)
    f_uv, f_ur, f_ubax = dt * r, dt * v, -dt * c_x
    f_vu, f_vr, f_vbay = -dt * r, -dt * u, -dt * c_y
    for j in range(n):  # B = F P (rows U, V, R; the others are P's)
        B[U, j] = P[U, j] + f_uv * P[V, j] + f_ur * P[R, j] + f_ubax * P[B_AX, j]
        B[V, j] = f_vu * P[U, j] + P[V, j] + f_vr * P[R, j] + f_vbay * P[B_AY, j]
        B[R, j] = P[R, j] + dt * P[RDOT, j]
    for j in range(n):
        P[U, j] = B[U, j]
        P[V, j] = B[V, j]
        P[R, j] = B[R, j]
    for i in range(n):  # P = B F^T (columns U, V, R)
        bu = P[i, U] + f_uv * P[i, V] + f_ur * P[i, R] + f_ubax * P[i, B_AX]
        bv = f_vu * P[i, U] + P[i, V] + f_vr * P[i, R] + f_vbay * P[i, B_AY]
        br = P[i, R] + dt * P[i, RDOT]
        P[i, U] = bu
        P[i, V] = bv
        P[i, R] = br
    P[U, U] += prm[P_QU] * dt
    P[V, V] += prm[P_QV] * dt
    P[R, R] += prm[P_QR] * dt
    P[RDOT, RDOT] += prm[P_QRDOT] * dt
    P[B_AX, B_AX] += prm[P_QBAX] * dt
    P[B_AY, B_AY] += prm[P_QBAY] * dt
    if prm[P_ADAPT] > 0.5:
        P[S_C, S_C] += prm[P_QS] * dt
    if prm[P_MEAS] > 0.5 and prm[P_MUTAU] > 0.0:
        # friction: Ornstein-Uhlenbeck about the prior mu_0 +- sigma_0 with time constant
        # tau_mu, discretised exactly: mu <- mu_0 + phi (mu - mu_0), P_mu <- phi^2 P_mu +
        # sigma_0^2 (1 - phi^2), phi = exp(-dt / tau_mu) (the F P F^T above used phi = 1)
        x[MU] = prm[P_MU] + phi * (x[MU] - prm[P_MU])
        for i in range(n):
            if i != MU:
                P[i, MU] *= phi
                P[MU, i] *= phi
        P[MU, MU] = phi * phi * P[MU, MU] + prm[P_SMU] ** 2 * (1.0 - phi * phi)


@njit(cache=True)
def dt_gains(dt, prm, g):
    """The discretisation gains of a sample time ``dt`` into ``g`` (layout ``F_G``).

    g[2] = exp(-dt / tau_mu) (friction state), g[3] and g[4] = 1 - exp(-dt / tau) of the
    steer-rate and steady-state low-passes, g[5] and g[6] those of the gyro and wheel noise
    matching (tau and 4 tau); computed only when ``dt`` differs from the last (g[0] valid,
    g[1] its dt), so a constant sample rate costs no exponential per sample.
    """
    if g[0] == 1.0 and g[1] == dt:
        return
    g[0] = 1.0
    g[1] = dt
    g[2] = math.exp(-dt / prm[P_MUTAU]) if prm[P_MUTAU] > 0.0 else 1.0
    g[3] = 1.0 - math.exp(-dt / prm[P_TAUSTEER]) if prm[P_TAUSTEER] > 0.0 else 1.0
    g[4] = 1.0 - math.exp(-dt / prm[P_TAUSS]) if prm[P_TAUSS] > 0.0 else 1.0
    g[5] = 1.0 - math.exp(-dt / prm[P_TAUR]) if prm[P_TAUR] > 0.0 else 0.0
    g[6] = 1.0 - math.exp(-0.25 * dt / prm[P_TAUR]) if prm[P_TAUR] > 0.0 else 0.0  # 4 tau


@njit(cache=True)
def wheel_speed_along_heading(u, v, r, steer, x_i, y_i):
    """First component of S21 for one wheel: (u - r y_i) cos(delta) + (v + r x_i) sin(delta).

    The scalar form of :func:`tireforce.physics.kinematics.wheel_centre_velocity` for the
    compiled kernel (the outputs use the physics function; a test checks they agree).
    """
    return heading_speed(u, v, r, math.cos(steer), math.sin(steer), x_i, y_i)


@njit(cache=True)
def heading_speed(u, v, r, c, s, x_i, y_i):
    """:func:`wheel_speed_along_heading` from the steer angle's cosine ``c`` and sine ``s``
    (the kernel takes them once per sample)."""
    return (u - r * y_i) * c + (v + r * x_i) * s


@njit(cache=True)
def match_noise(r_hat, sample, gain, r_nominal):
    """Covariance matching of a measurement variance (Mehra 1972; Myers & Tapley 1976).

    R <- R + gain (y^2 - H P H^T - R), bounded to [0.01, 100] x the nominal variance;
    ``gain`` = 1 - exp(-dt / tau) with tau in seconds (0: R stays nominal).
    """
    if gain <= 0.0 or not math.isfinite(sample):
        return r_hat
    r = r_hat + gain * (sample - r_hat)
    return min(max(r, 0.01 * r_nominal), 100.0 * r_nominal)


@njit(cache=True)
def _joseph(x, P, H, y, R, PH, K, D, hold=0):
    """:func:`tireforce.observers._linalg.joseph_update` of the filter's N_STATES (a
    compile-time constant: the loops unroll)."""
    return joseph_update_n(x, P, H, y, R, PH, K, D, hold, N_STATES)


@njit(cache=True)
def _clear(H):
    for i in range(H.shape[0]):
        H[i] = 0.0


@njit(cache=True)
def planar_axle_force(x, front, ay_c, c_y, ax_comp, delta, prm):
    """Planar-equation axle lateral force (S17-S19, longitudinal forces neglected) and load.

    F_yr = (m a_y a - I_z r_dot) / l,  F_yf cos(delta) = (m a_y b + I_z r_dot) / l, with
    a_y = ay_c - c_y b_ay; axle load F_z = m (g b -+ a_x h) / l (front / rear, at least
    5 % of the weight).

    Returns
    -------
    tuple of float
        (F [N], dF/dr_dot [N s^2/rad], dF/db_ay [kg], dF/da_y [kg], F_z [N]).
    """
    m, iz, a, b = prm[P_M], prm[P_IZ], prm[P_A], prm[P_B]
    l = a + b
    h = prm[P_H]
    a_y = ay_c - c_y * x[B_AY]
    rd = x[RDOT]
    if front:
        cd = math.cos(delta)
        force = (m * a_y * b + iz * rd) / (l * cd)
        dF_drd = iz / (l * cd)
        dF_dbay = -m * b * c_y / (l * cd)
        dF_day = m * b / (l * cd)
        fz = m * (GRAVITY * b - ax_comp * h) / l
    else:
        force = (m * a_y * a - iz * rd) / l
        dF_drd = -iz / l
        dF_dbay = -m * a * c_y / l
        dF_day = m * a / l
        fz = m * (GRAVITY * a + ax_comp * h) / l
    return force, dF_drd, dF_dbay, dF_day, max(fz, 0.05 * m * GRAVITY)


@njit(cache=True, inline="always")
def axle_kinematic_slip(x, front, ay_c, c_y, delta, steer_rate, prm, H):
    """Kinematic slip angle of the axle centre (S22), its relaxation lag, and d alpha_lag / dx.

    alpha_r = -atan((v - b r)/u), alpha_f = delta - atan((v + a r)/u); the tire force follows
    the slip through the lag tau = sigma_relax / max(u, 1) (Pacejka 2012, sec. 7.2.1), so it
    sees alpha_lag = alpha - tau alpha_dot, with alpha_dot from the kinematics: v_dot = a_y -
    r u (E2), a_y = ay_c - c_y b_ay, and r_dot (front: plus the steer rate). ``H`` is cleared
    and receives d alpha_lag / dx (the u, v, r, r_dot and b_ay entries; tau held constant).

    Returns
    -------
    tuple of float
        (alpha [rad], tau [s], alpha_dot [rad/s]).
    """
    a, b = prm[P_A], prm[P_B]
    u = x[U]
    rd = x[RDOT]
    if front:
        w = x[V] + a * x[R]
        alpha = delta - math.atan2(w, u)
    else:
        w = x[V] - b * x[R]
        alpha = -math.atan2(w, u)
    den = u * u + w * w
    _clear(H)
    H[U] = w / den
    H[V] = -u / den
    H[R] = (-a if front else b) * u / den
    ui = 1.0 / max(u, 1.0)
    tau = prm[P_RELAX] * ui
    v_dot = (ay_c - c_y * x[B_AY]) - x[R] * u
    if front:
        alpha_dot = steer_rate - (v_dot + a * rd) * ui
        H[RDOT] += tau * a * ui
    else:
        alpha_dot = -(v_dot - b * rd) * ui
        H[RDOT] -= tau * b * ui
    H[R] -= tau  # d(tau alpha_dot)/dr = tau u / u
    H[B_AY] -= tau * c_y * ui
    return alpha, tau, alpha_dot


@njit(cache=True)
def axle_slip_update(x, P, front, ay_c, c_y, ax_comp, delta, steer_rate, mu, mu_sigma,
                     prm, H, PH, K, D, st, corr, weight, hold):  # fmt: skip
    """Axle slip pseudo-measurement E7 (rear, ``front`` False) or E8 (front).

    ``weight`` in (0, 1] is the share of the axle's information this form carries (its
    variance is divided by it; 1 - w of :func:`force_form_weight` beside the force form).
    Returns 1 if fused, 0 if skipped (saturated), and adds the NIS to ``st``.
    """
    force, dF_drd, dF_dbay, dF_day, fz = planar_axle_force(x, front, ay_c, c_y, ax_comp, delta,
                                                           prm)  # fmt: skip
    adapt = prm[P_ADAPT] > 0.5
    scale = min(max(x[S_C], 0.5), 2.0)
    stiff = scale * axle_cornering_stiffness(fz, prm[P_K1], prm[P_K2])
    d = prm[P_D]
    # the axle's peak relative to the road friction also varies from tire to tire
    sig_peak = math.sqrt(mu_sigma * mu_sigma + (prm[P_SPEAK] * mu) ** 2)
    mu_lo = max(mu - prm[P_KMU] * sig_peak, 0.05)
    linear = prm[P_LINEAR] > 0.5
    if linear:
        if abs(force) > prm[P_UTILGATE] * d * mu_lo * fz:
            return 0
        t_meas = force / stiff
        dt_dF = 1.0 / stiff
        sig_mu = 0.0
    else:
        form, shc, she = int(prm[P_FORM]), prm[P_SHC], prm[P_SHE]
        t_meas = axle_inverse(force, stiff, d * mu * fz, form, shc, she)
        t_lo = axle_inverse(force, stiff, d * mu_lo * fz, form, shc, she)
        if not (math.isfinite(t_meas) and math.isfinite(t_lo)):
            return 0
        slope = axle_slope(t_meas, stiff, d * mu * fz, form, shc, she)
        if not slope > 0.0:
            return 0
        dt_dF = 1.0 / slope
        sig_mu = 0.5 * abs(math.atan(t_lo) - math.atan(t_meas))
    alpha_meas = math.atan(t_meas)
    da_dF = dt_dF / (1.0 + t_meas * t_meas)
    # pseudo-measurement 0 = alpha_meas(r_dot, b_ay) + tau alpha_dot - alpha(x): the tire
    # force follows the slip through the relaxation lag (Pacejka 2012, sec. 7.2.1), so the
    # force-implied slip is the lagged one; H = d alpha_lag/dx - d alpha_meas/dx
    alpha, tau, alpha_dot = axle_kinematic_slip(x, front, ay_c, c_y, delta, steer_rate, prm, H)
    H[RDOT] += -da_dF * dF_drd
    H[B_AY] += -da_dF * dF_dbay
    # brush inverse: t = 3 F_peak z / (s C) with z free of s, so d t / d s = -t / s
    H[S_C] = t_meas / (scale * (1.0 + t_meas * t_meas)) if adapt else 0.0
    # variance of the slip measurement (module docstring)
    sig_f = prm[P_SFA] + prm[P_SFR] * abs(force)
    util = abs(force) / (d * mu * fz)
    sig_u = prm[P_SUTIL] * util * util * abs(force)
    var_f = sig_f * sig_f + sig_u * sig_u + (dF_day * prm[P_SAY]) ** 2
    alpha_meas += tau * alpha_dot
    var = (
        da_dF * da_dF * var_f
        + sig_mu * sig_mu
        + ((prm[P_SRATIO] if adapt else prm[P_SCREL]) * alpha_meas) ** 2
        + (prm[P_RELAXERR] * tau * alpha_dot) ** 2
        + prm[P_SALPHA0] ** 2
    )
    y = alpha_meas - alpha
    nis = _joseph(x, P, H, y, var * corr / weight, PH, K, D, hold)
    if math.isfinite(nis):
        st[9] += nis
        st[10] += 1.0
        st[14] += nis
        st[15] += 1.0
        return 1
    return 0


@njit(cache=True)
def _clamp_friction(x):
    """Project the friction state into :data:`MU_RANGE` (a constrained-KF projection)."""
    x[MU] = min(max(x[MU], MU_RANGE[0]), MU_RANGE[1])


@njit(cache=True, inline="always")
def force_form_weight(sensitivity, gate, band):
    """Share of an axle's information fused in the force form (E7f/E8f) [-].

    The planar force is one measurement; fused in two forms, the force form with variance
    R_f / w and the slip form with R_s / (1 - w), it counts once (information w I_f +
    (1 - w) I_s). w rises with the model's friction sensitivity g = |dF / dF_peak| at the
    kinematic slip as a smoothstep, w = s^2 (3 - 2 s), s = (g - gate + band) / (2 band)
    clipped to [0, 1], so the innovations and gains of both forms are continuous in the
    state and the planar force; ``band`` 0: the hard switch w = 1 for g >= gate, else 0.
    """
    if band <= 0.0:
        return 1.0 if sensitivity >= gate else 0.0
    s = min(max((sensitivity - gate + band) / (2.0 * band), 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@njit(cache=True)
def axle_force_update(x, P, front, ay_c, c_y, ax_comp, delta, steer_rate, prm, H, PH, K, D,
                      st, corr, blend, hold):  # fmt: skip
    """Axle force pseudo-measurement E7f (rear, ``front`` False) or E8f (front).

    0 = F_model(alpha_lag(x), s_C C(F_z), d mu F_z) - F_planar(a_y, r_dot, b_ay): the tire
    model's force at the relaxed kinematic slip alpha_lag = alpha - tau alpha_dot, with the
    friction mu a state, against the planar-equation axle force. In the linear range it
    informs v (slope C), beyond the peak only mu (dF/dmu = d F_z), so the update never has
    to be skipped. With ``blend`` the variance is divided by the force form's share w of
    the axle's information (:func:`force_form_weight` of |dF / dF_peak| at the relaxed
    kinematic slip and the state's mu), without it w = 1.

    Returns
    -------
    tuple
        (status, w): status 1 when fused, 2 when also beyond the peak at the state's mu
        (flag ``saturated``), 0 when the update failed, -1 when not fused because w = 0.
    """
    force, dF_drd, dF_dbay, dF_day, fz = planar_axle_force(x, front, ay_c, c_y, ax_comp, delta,
                                                           prm)  # fmt: skip
    adapt = prm[P_ADAPT] > 0.5
    scale = min(max(x[S_C], 0.5), 2.0)
    c_base = axle_cornering_stiffness(fz, prm[P_K1], prm[P_K2])
    stiff = scale * c_base
    d = prm[P_D]
    mu = min(max(x[MU], MU_RANGE[0]), MU_RANGE[1])
    peak = d * mu * fz
    form, shc, she = int(prm[P_FORM]), prm[P_SHC], prm[P_SHE]
    # kinematic slip of the axle centre (S22), its relaxation lag and d alpha_lag / dx (in H)
    alpha, tau, alpha_dot = axle_kinematic_slip(x, front, ay_c, c_y, delta, steer_rate, prm, H)
    alpha_lag = alpha - tau * alpha_dot
    t = math.tan(alpha_lag)
    f_model = axle_force(t, stiff, peak, form, shc, she)
    slope = axle_slope(t, stiff, peak, form, shc, she) * (1.0 + t * t)  # dF / d alpha
    for i in range(N_STATES):
        H[i] *= slope
    # partials in the stiffness and the peak, by forward differences (either form)
    eps = 1e-6
    dF_dC = (axle_force(t, stiff * (1.0 + eps), peak, form, shc, she) - f_model) / (stiff * eps)
    dF_dP = (axle_force(t, stiff, peak * (1.0 + eps), form, shc, she) - f_model) / (peak * eps)
    w = force_form_weight(abs(dF_dP), prm[P_FGATE], prm[P_FBAND]) if blend else 1.0
    if not w > 0.0:
        return -1, 0.0
    H[MU] = dF_dP * d * fz if MU_RANGE[0] < x[MU] < MU_RANGE[1] else 0.0
    H[S_C] = dF_dC * c_base if adapt else 0.0
    H[RDOT] -= dF_drd
    H[B_AY] -= dF_dbay
    # variance: force noise and fit residual, the stiffness family, the relaxation
    # correction, the slip floor (the same terms as the slip form, mapped by dF / d alpha)
    sig_f = prm[P_SFA] + prm[P_SFR] * abs(force)
    util = abs(force) / peak
    sig_u = prm[P_SUTIL] * util * util * abs(force)
    sig_c = (prm[P_SRATIO] if adapt else prm[P_SCREL]) * stiff * abs(dF_dC)
    sig_p = prm[P_SPEAK] * peak * dF_dP  # the peak factor d differs from tire to tire
    var = (
        sig_f * sig_f
        + sig_p * sig_p
        + sig_u * sig_u
        + (dF_day * prm[P_SAY]) ** 2
        + sig_c * sig_c
        + (prm[P_RELAXERR] * tau * alpha_dot * slope) ** 2
        + (prm[P_SALPHA0] * slope) ** 2
    )
    y = force - f_model
    nis = _joseph(x, P, H, y, var * corr / w, PH, K, D, hold)
    _clamp_friction(x)
    if math.isfinite(nis):
        st[9] += nis
        st[10] += 1.0
        st[14] += nis
        st[15] += 1.0
        return (2 if abs(dF_dP) > 0.5 else 1), w
    return 0, w


@njit(cache=True)
def initialise(x, P, z, has_u, prm):
    """Initial state from the first sample: u from GPS or the mean wheel speed, v = 0."""
    for i in range(N_STATES):
        x[i] = 0.0
        for j in range(N_STATES):
            P[i, j] = 0.0
    s = 0.0
    n = 0
    for k in range(4):
        if math.isfinite(z[OMEGA + k]):
            s += z[OMEGA + k] * prm[P_RW]
            n += 1
    if has_u and math.isfinite(z[U_GPS]):
        x[U] = z[U_GPS]
    elif n > 0:
        x[U] = s / n
    if math.isfinite(z[YAW_RATE]):
        x[R] = z[YAW_RATE]
    P[U, U] = 1.0
    P[V, V] = 0.25
    P[R, R] = 0.01
    P[RDOT, RDOT] = 0.25
    P[B_AX, B_AX] = 0.04
    P[B_AY, B_AY] = 0.04
    x[S_C] = 1.0
    if prm[P_ADAPT] > 0.5:
        P[S_C, S_C] = prm[P_SS0] ** 2
    x[MU] = prm[P_MU]
    if prm[P_MEAS] > 0.5:
        P[MU, MU] = prm[P_SMU] ** 2


@njit(cache=True)
def sideslip_kernel(z, t, mu_in, mu_sigma_in, has_u, prm, fs, out):
    """One sample through the observer; fills ``out`` (layout ``KERNEL_COLUMNS``).

    Parameters
    ----------
    z : ndarray, shape (N_CHANNELS,)
        Sensor sample in :data:`tireforce.sensors.guard.CHANNELS` order (NaN = missing).
    t : float
        Time stamp [s] (NaN: nominal step).
    mu_in, mu_sigma_in : float
        Friction estimate and its sigma (NaN: the settings' default).
    has_u : bool
        Whether the stream carries the GPS/INS speed.
    prm : ndarray
        Parameter array (:func:`parameter_array`).
    fs : ndarray
        Packed float state (layout ``F_*``), updated in place.
    out : ndarray, shape (N_OUT,)
    """
    n = N_STATES
    x = fs[F_X : F_X + n]
    P = fs[F_P : F_P + n * n].reshape((n, n))
    st = fs[F_ST : F_ST + N_ST]
    H = fs[F_H : F_H + n]
    PH = fs[F_PH : F_PH + n]
    K = fs[F_K : F_K + n]
    D = fs[F_D : F_D + n]
    B = fs[F_B : F_B + n * n].reshape((n, n))
    gains = fs[F_G : F_G + N_G]
    flags = 0
    # hold the inputs that drive the model over a dropped frame
    for k, c in enumerate((AX, AY, YAW_RATE, DELTA_FL, DELTA_FL + 1)):
        if math.isfinite(z[c]):
            st[2 + k] = z[c]
        elif st[1] > 0.0:
            flags |= 8
    delta_fl, delta_fr = st[5], st[6]
    delta = 0.5 * (delta_fl + delta_fr)
    mu = mu_in if math.isfinite(mu_in) and mu_in > 0.0 else prm[P_MU]
    mu_sigma = mu_sigma_in if math.isfinite(mu_sigma_in) and mu_sigma_in >= 0.0 else prm[P_SMU]
    c_x = 1.0 / (1.0 + GRAVITY * prm[P_KTHETA])
    c_y = 1.0 / (1.0 + GRAVITY * prm[P_KPHI])
    ax_c = st[2] * c_x
    ay_c = st[3] * c_y
    if st[1] == 0.0:
        initialise(x, P, z, has_u, prm)
        st[1] = 1.0
        st[16] = prm[P_SGYRO] ** 2
        st[17] = prm[P_SWHEEL] ** 2
        st[7] = delta
        st[8] = 0.0
        dt = prm[P_DT]
    else:
        dt = t - st[0]
        if not (dt > 0.0 and math.isfinite(dt)):
            dt = prm[P_DT]
        dt = min(dt, prm[P_MAXDT])
        dt_gains(dt, prm, gains)
        predict(x, P, ax_c, ay_c, c_x, c_y, dt, gains[2], prm, B)
        # steer rate, first-order low-pass with a time constant in seconds, discretised
        # exactly (1 - exp(-dt / tau), the same filter at any sample rate)
        g = gains[3]
        st[8] += g * ((delta - st[7]) / dt - st[8])
        st[7] = delta
        g = gains[4]
        st[12] += g * (x[RDOT] - st[12])
        st[13] += g * (st[8] - st[13])
    st[0] = t if math.isfinite(t) else st[0] + dt
    st[9] = 0.0
    st[10] = 0.0
    st[14] = 0.0
    st[15] = 0.0
    # E4 gyro
    dt_gains(dt, prm, gains)
    g_r, g_w = gains[5], gains[6]  # 1 - exp(-dt / tau), 1 - exp(-dt / (4 tau))
    if math.isfinite(z[YAW_RATE]):
        _clear(H)
        H[R] = 1.0
        y = z[YAW_RATE] - x[R]
        st[16] = match_noise(st[16], y * y - P[R, R], g_r, prm[P_SGYRO] ** 2)
        nis = _joseph(x, P, H, y, st[16], PH, K, D)
        if math.isfinite(nis):
            st[9] += nis
            st[10] += 1.0
    # E5 wheel speeds: the most slipping wheel is dropped, noise inflated by apparent slip.
    # They update u (and b_ax) only: v enters v_x through sin(delta) and r through the track,
    # where the slip differences of the wheels (load transfer, drive) would leak into v and r;
    # the gyro measures r far better.
    worst = -1
    worst_slip = -1.0
    n_ok = 0
    # cos and sin of the wheels' steer angles (the rear wheels': cos 0 = 1, sin 0 = 0)
    c_fl, s_fl = math.cos(delta_fl), math.sin(delta_fl)
    c_fr, s_fr = math.cos(delta_fr), math.sin(delta_fr)
    for k in range(4):
        if math.isfinite(z[OMEGA + k]):
            c = c_fl if k == 0 else (c_fr if k == 1 else 1.0)
            s = s_fl if k == 0 else (s_fr if k == 1 else 0.0)
            vx = heading_speed(x[U], x[V], x[R], c, s, prm[P_WX + k], prm[P_WY + k])
            sl = abs(z[OMEGA + k] * prm[P_RW] - vx) / max(abs(vx), 1.0)
            n_ok += 1
            if sl > worst_slip:
                worst_slip = sl
                worst = k
        else:
            flags |= 8
    for k in range(4):
        if not math.isfinite(z[OMEGA + k]) or (n_ok >= 3 and k == worst):
            continue
        c = c_fl if k == 0 else (c_fr if k == 1 else 1.0)
        s = s_fl if k == 0 else (s_fr if k == 1 else 0.0)
        vx = heading_speed(x[U], x[V], x[R], c, s, prm[P_WX + k], prm[P_WY + k])
        y = z[OMEGA + k] * prm[P_RW] - vx
        sl = y / max(abs(vx), 1.0)
        _clear(H)
        H[U] = c
        infl = 1.0 + (sl / prm[P_SLIP0]) ** 2
        st[17] = match_noise(st[17], (y * y - hph(P, H)) / infl, g_w, prm[P_SWHEEL] ** 2)
        nis = _joseph(x, P, H, y, st[17] * infl, PH, K, D)
        if math.isfinite(nis):
            st[9] += nis
            st[10] += 1.0
    # E6 GPS / INS speed
    if has_u and math.isfinite(z[U_GPS]):
        _clear(H)
        H[U] = 1.0
        nis = _joseph(x, P, H, z[U_GPS] - x[U], prm[P_SUGPS] ** 2, PH, K, D)
        if math.isfinite(nis):
            st[9] += nis
            st[10] += 1.0
    ax_comp = ax_c - c_x * x[B_AX]
    # model errors are correlated over tau_c: sampled faster than that, their variance is
    # scaled by tau_c / dt so that the information per second stays that of one sample per
    # tau_c (errors further apart than tau_c count as independent)
    corr = max(prm[P_TAUC] / dt, 1.0)
    # the accelerometer biases are considered, not estimated, by the tire-model and
    # steady-state updates while an axle is outside the model's linear range (bias_hold):
    # E11 (fused before the axles) by the last sample's axles, E7/E8/E7f/E8f by their own
    hold = BIAS_BITS if prm[P_BHOLD] > 0.5 else 0
    hold_ss = hold if st[18] > 0.0 else 0
    beyond = 0.0
    # E11 steady state (v_dot = 0), gated and inflated by the low-passed |r_dot| and
    # |delta_dot|: it holds only after the transients have died out
    # (low-passed before the magnitude is taken, so sensor noise averages out at any rate)
    infl2 = 1.0 + (st[12] / prm[P_SSRDOT]) ** 2 + (st[13] / prm[P_SSDDOT]) ** 2
    if x[U] >= prm[P_UMIN] and infl2 < prm[P_SSGATE] ** 2:
        _clear(H)
        H[B_AY] = -c_y
        H[R] = -x[U]
        H[U] = -x[R]
        resid = -(ay_c - c_y * x[B_AY] - x[R] * x[U])
        nis = _joseph(x, P, H, resid, prm[P_SVDOT] ** 2 * infl2 * corr, PH, K, D, hold_ss)
        if math.isfinite(nis):
            st[9] += nis
            st[10] += 1.0
            st[14] += nis
            st[15] += 1.0
            flags |= 32
    if x[U] < prm[P_UMIN]:
        # E9 standstill / creep: v -> 0, no tire model
        flags |= 16
        _clear(H)
        H[V] = 1.0
        sv = 0.05 + 0.1 * max(x[U], 0.0)
        nis = _joseph(x, P, H, -x[V], sv * sv, PH, K, D)
        if math.isfinite(nis):
            st[9] += nis
            st[10] += 1.0
    elif prm[P_MEAS] > 0.5:
        # E12 the friction input (a friction estimator's mu and sigma), correlated over
        # friction_input_time: its variance is scaled by that time over dt
        if mu_in > 0.0 and mu_sigma_in > 0.0 and math.isfinite(mu_in + mu_sigma_in):
            _clear(H)
            H[MU] = 1.0
            ci = max(prm[P_MUINT] / dt, 1.0)
            nis = _joseph(x, P, H, mu_in - x[MU], mu_sigma_in**2 * ci, PH, K, D)
            _clamp_friction(x)
            if math.isfinite(nis):
                st[9] += nis
                st[10] += 1.0
        # each axle's planar force in two forms, its information split between them by the
        # force form's share w (near the peak: E7f/E8f, which informs mu) and 1 - w (E7/E8
        # at the friction state, mu_hat +- sigma_mu); flag "saturated" where w >= 1/2
        for front in (False, True):
            if front and not prm[P_FRONT] > 0.5:
                continue
            dl, sr = (delta, st[8]) if front else (0.0, 0.0)
            res, w = axle_force_update(x, P, front, ay_c, c_y, ax_comp, dl, sr, prm, H, PH, K,
                                       D, st, corr, True, hold)  # fmt: skip
            if res > 0:
                flags |= 2 if front else 1
            if w > 0.0:
                beyond = 1.0
            if w >= 0.5:
                flags |= 4
            if w >= 1.0:
                continue
            mu_hat = min(max(x[MU], MU_RANGE[0]), MU_RANGE[1])
            sig_hat = math.sqrt(max(P[MU, MU], 0.0))
            if axle_slip_update(x, P, front, ay_c, c_y, ax_comp, dl, sr, mu_hat, sig_hat, prm,
                                H, PH, K, D, st, corr, 1.0 - w,
                                hold if w > 0.0 else 0):  # fmt: skip
                flags |= 2 if front else 1
            else:
                flags |= 4
    else:
        # E7 rear, E8 front axle slip from the tire model (``front`` a runtime flag, as
        # above: one compiled axle_slip_update for both axles and both forms)
        for front in (False, True):
            if front and not prm[P_FRONT] > 0.5:
                continue
            dl, sr = (delta, st[8]) if front else (0.0, 0.0)
            if axle_slip_update(x, P, front, ay_c, c_y, ax_comp, dl, sr, mu, mu_sigma,
                                prm, H, PH, K, D, st, corr, 1.0, 0):  # fmt: skip
                flags |= 2 if front else 1
            else:
                flags |= 4
    if flags & 4:  # an axle's slip form skipped beyond the peak, or w >= 1/2
        beyond = 1.0
    st[18] = beyond
    # outputs
    u = x[U]
    ua = max(abs(u), 0.1)
    a_x = ax_c - c_x * x[B_AX]
    a_y = ay_c - c_y * x[B_AY]
    out[O_T] = st[0]
    out[O_U] = u
    out[O_V] = x[V]
    out[O_R] = x[R]
    out[O_RDOT] = x[RDOT]
    out[O_AX] = a_x
    out[O_AY] = a_y
    # beta = atan2(v, max(|u|, 0.1)) and its first-order sigma
    out[O_BETA] = math.atan2(x[V], ua)
    den = ua * ua + x[V] * x[V]
    jb_v = ua / den
    jb_u = -x[V] / den if abs(u) > 0.1 else 0.0
    if u < 0.0:
        jb_u = -jb_u
    var_b = jb_v * jb_v * P[V, V] + 2.0 * jb_v * jb_u * P[U, V] + jb_u * jb_u * P[U, U]
    out[O_SBETA] = math.sqrt(max(var_b, 0.0))
    out[O_SV] = math.sqrt(max(P[V, V], 0.0))
    out[O_ROLL] = prm[P_KPHI] * a_y
    out[O_PITCH] = -prm[P_KTHETA] * a_x
    out[O_BAX] = x[B_AX]
    out[O_BAY] = x[B_AY]
    out[O_SC] = x[S_C]
    out[O_NIS] = st[9]
    out[O_NDOF] = st[10]
    out[O_NISM] = st[14]
    out[O_NDOFM] = st[15]
    out[O_FLAGS] = flags
    out[O_DFL] = delta_fl
    out[O_DFR] = delta_fr
    out[O_MU] = x[MU] if prm[P_MEAS] > 0.5 else mu
    out[O_SMU] = math.sqrt(max(P[MU, MU], 0.0)) if prm[P_MEAS] > 0.5 else mu_sigma


@njit(cache=True)
def sideslip_run_kernel(Z, T, MU, MUS, has_u, prm, fs, OUT):
    """:func:`sideslip_kernel` over every row of ``Z``; fills ``OUT`` (n, N_OUT)."""
    for i in range(Z.shape[0]):
        sideslip_kernel(Z[i], T[i], MU[i], MUS[i], has_u, prm, fs, OUT[i])


# ================================================================== the stage
def sensor_arrays(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, bool]:
    """Whitelisted sensor channels of ``df`` as a (n, N_CHANNELS) array, times, has-u.

    Raises
    ------
    TireforceError
        When a required column (``t``, ``ax``, ``ay``, ``yaw_rate``, ``delta_*``,
        ``omega_*``) is absent.
    """
    import pandas as pd

    required = ("t", *CHANNELS[:9])
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise TireforceError(f"sideslip observer: missing sensor column(s) {missing}")
    n = len(df)
    Z = np.full((n, N_CHANNELS), np.nan)
    for i, name in enumerate(CHANNELS):
        if name in df.columns:
            Z[:, i] = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
    T = pd.to_numeric(df["t"], errors="coerce").to_numpy(dtype=float, copy=True)
    return np.ascontiguousarray(Z), T, "u" in df.columns


def axle_slip_angles(u, v, yaw_rate, delta_fl, delta_fr, vehicle) -> np.ndarray:
    """Slip angle of each wheel from the estimated state, S21 + S22 [rad], shape (..., 4)."""
    steer = steer_per_wheel(delta_fl, delta_fr)
    vx, vy = wheel_centre_velocity(u, v, yaw_rate, steer, vehicle.wheel_x, vehicle.wheel_y)
    return slip_angle(vx, vy)


class SideslipObserver:
    """Sideslip / velocity observer over the raw sensors (see the module docstring).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Mass, yaw inertia and geometry (its cornering stiffnesses are **not** used); the
        Table 4 car by default.
    model : AxleTireModel
        Identified axle tire family and roll/pitch gradients (:func:`identify`).
    settings : SideslipSettings, optional
        Noise model, gates and design.
    dt : float, optional
        Nominal sample time, used only when a time stamp is missing or not increasing [s].

    Notes
    -----
    ``step`` and ``run`` call the same compiled kernel; the filter is causal.
    Inputs: the contract's sensor columns (:data:`tireforce.contract.ESTIMATOR_INPUTS`)
    and optionally a friction estimate ``mu`` with ``mu_sigma`` per sample.
    """

    def __init__(self, vehicle=None, model: AxleTireModel | None = None, settings=None,
                 dt: float | None = None) -> None:  # fmt: skip
        if model is None:
            raise TireforceError("SideslipObserver needs an identified AxleTireModel (identify())")
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.model = model
        self.settings = settings if settings is not None else SideslipSettings()
        self.dt = float(dt) if dt is not None else 0.01
        self.reset()

    def reset(self) -> None:
        """Return to the initial state (a new stream)."""
        self._prm = parameter_array(self.vehicle, self.model, self.settings, self.dt)
        self._fs = np.zeros(N_FLOAT)
        self._out = np.zeros(N_OUT)
        self._z = np.empty(N_CHANNELS)
        self._has_u: bool | None = None

    def with_settings(self, **changes) -> SideslipObserver:
        """A new observer with some settings changed."""
        return SideslipObserver(self.vehicle, self.model, replace(self.settings, **changes),
                                self.dt)  # fmt: skip

    @property
    def x(self) -> np.ndarray:
        """State [u, v, r, r_dot, b_ax, b_ay, s_C] (a view)."""
        return self._fs[F_X : F_X + N_STATES]

    @property
    def P(self) -> np.ndarray:
        """State covariance (a view)."""
        return self._fs[F_P : F_P + N_STATES * N_STATES].reshape(N_STATES, N_STATES)

    def step(self, sample, mu: float = math.nan, mu_sigma: float = math.nan) -> dict:
        """One sample (a mapping of contract sensor columns to SI values).

        Missing keys or NaN mean "no measurement". Whether the stream carries ``u`` is
        fixed by the first sample.

        Returns
        -------
        dict
            :data:`OUTPUT_COLUMNS` -> value.
        """
        if self._has_u is None:
            self._has_u = "u" in sample
        z = self._z
        for i, name in enumerate(CHANNELS):
            try:
                z[i] = float(sample.get(name, math.nan))
            except (TypeError, ValueError):
                z[i] = math.nan
        try:
            t = float(sample.get("t", math.nan))
        except (TypeError, ValueError):
            t = math.nan
        sideslip_kernel(z, t, float(mu), float(mu_sigma), self._has_u, self._prm, self._fs,
                        self._out)  # fmt: skip
        o = self._out
        row = dict(zip(KERNEL_COLUMNS[:N_PUBLIC], o[:N_PUBLIC].tolist(), strict=True))
        row["flags"] = int(row["flags"])
        alpha = axle_slip_angles(o[O_U], o[O_V], o[O_R], o[O_DFL], o[O_DFR], self.vehicle)
        for k, w in enumerate(WHEELS):
            row[f"alpha_{w}"] = float(alpha[k])
        return row

    def run_arrays(self, Z, T, mu=None, mu_sigma=None, has_u: bool = False) -> np.ndarray:
        """Continue the stream over arrays; returns the kernel rows (n, N_OUT)."""
        n = Z.shape[0]
        if self._has_u is None:
            self._has_u = bool(has_u)
        MU = np.full(n, np.nan) if mu is None else np.ascontiguousarray(mu, dtype=float)
        MUS = np.full(n, np.nan) if mu_sigma is None else np.ascontiguousarray(mu_sigma, float)
        if MU.shape != (n,) or MUS.shape != (n,):
            raise TireforceError("mu and mu_sigma must have one value per sample")
        OUT = np.empty((n, N_OUT))
        sideslip_run_kernel(np.ascontiguousarray(Z, dtype=float), np.asarray(T, float), MU,
                            MUS, self._has_u, self._prm, self._fs, OUT)  # fmt: skip
        return OUT

    def run(self, df: pd.DataFrame, mu=None, mu_sigma=None) -> pd.DataFrame:
        """Estimate a whole recording (resets first); identical to stepping every row.

        Parameters
        ----------
        df : DataFrame
            Contract dataset; only the sensor columns are read.
        mu, mu_sigma : array_like, optional
            Friction estimate per sample and its sigma (NaN: the default).

        Returns
        -------
        DataFrame
            Columns :data:`OUTPUT_COLUMNS` (``flags`` as int).
        """
        import pandas as pd

        self.reset()
        Z, T, has_u = sensor_arrays(df)
        OUT = self.run_arrays(Z, T, mu, mu_sigma, has_u)
        out = pd.DataFrame(OUT[:, :N_PUBLIC], columns=list(KERNEL_COLUMNS[:N_PUBLIC]))
        out["flags"] = out["flags"].astype(np.int64)
        alpha = axle_slip_angles(OUT[:, O_U], OUT[:, O_V], OUT[:, O_R], OUT[:, O_DFL],
                                 OUT[:, O_DFR], self.vehicle)  # fmt: skip
        for k, w in enumerate(WHEELS):
            out[f"alpha_{w}"] = alpha[:, k]
        return out

    def __repr__(self) -> str:
        return f"SideslipObserver(design={self.settings.design!r})"


def identify(recordings, vehicle, **kwargs) -> AxleTireModel:
    """Identify the observer's axle tire model from training recordings.

    See :func:`tireforce.observers.axle_tire.identify_axle_tire` (same arguments).
    """
    from tireforce.observers.axle_tire import identify_axle_tire

    return identify_axle_tire(recordings, vehicle, **kwargs)


__all__ = [
    "FLAGS",
    "OUTPUT_COLUMNS",
    "SideslipObserver",
    "SideslipSettings",
    "identify",
]
