"""Friction sources: mu from the force-slip relation of a tire, with a sigma from its
information content (brush model, pure slip; Pacejka 2012 sec. 3.2; Gustafsson 1997).

Every source reads one *channel*: a load-normalised force ``y = F / F_z`` against a slip
``s`` (the slip ratio kappa of a driven wheel, or tan(alpha) of an axle). The brush model
with a parabolic pressure distribution gives, with the normalised slip stiffness
``c = C / F_z`` and ``theta = c |s| / (3 mu)``::

    |y| = mu (1 - (1 - theta)^3)      theta < 1   (adhesion + sliding zone)       (B1)
    |y| = mu                          theta >= 1  (full sliding)                   (B2)

The slope at zero slip is ``c`` whatever mu (the slip slope; on our simulator's tire the
slip stiffness does not depend on mu, on real roads it partly does, Gustafsson 1997): mu is
seen only in the **bend** of the curve. Dividing (B1) by ``c |s|`` gives the saturation
ratio ``rho = |y| / (c |s|) = 1 - theta + theta^2 / 3`` (B3), which is inverted in closed
form, ``theta = (3 - sqrt(12 rho - 3)) / 2`` for 1/3 <= rho < 1 (B4), so that::

    mu = c |s| / (3 theta)                                                         (B5)

The information about mu is the sensitivity ``H = d|y|/dmu = 3 theta^2 - 2 theta^3``
(B6): 0 in the linear region, 1 in full sliding, so the observation's one-sigma is::

    sigma_mu^2 = (sigma_y^2 + ((1 - theta)^2 sigma_cs)^2 + (c |s| e_rho)^2) / H^2      (B7)

with ``sigma_cs^2 = (s sigma_c)^2 + (c sigma_s)^2`` the uncertainty of ``c |s|`` and
``e_rho`` the error of the brush curve's shape against a real tire, as an error of the
saturation ratio. A point is used only when its bend is significant, 1 - rho at least
``n_sigma`` sigmas of rho: noise in the slip would otherwise read as a bend (a low mu).
For ``rho < 1/3`` (full sliding) the brush model says ``|y| = mu``, but real tires lose
force past their peak: the sliding friction is a share ``r_slide`` of the peak (about
0.7-0.95, nearer 1 on wet and icy roads; Pacejka 2012 sec. 4.3, Gustafsson 1997), so a
sliding tire gives ``mu = |y| / r_slide`` with the spread of that share in its sigma (B9),
and ``|y|`` itself as a hard lower bound. Sliding is read only where rho lies below 1/3 by
``n_sigma`` of its sigma (the stiffness' included): a stiffness far above the tire's own
makes a linear tire look past its peak, and then only the bound ``|y|`` comes out.

The stiffness ``c`` itself is learned per channel where the tire is linear (theta small
even for a pessimistic mu), by a scalar Kalman filter with a random walk (time constant in
seconds), from the vehicle file's stiffness as prior.

Friction circle (combined slip): a channel that also carries a force across it (``y_perp``,
e.g. the wheel's share of the axle's lateral force) sees only the remaining grip; the
observation is lifted to ``sqrt(mu_eff^2 + y_perp^2)`` (B8).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Kinds of an observation returned by :func:`brush_mu_observation`.
OBS_NONE, OBS_VALUE, OBS_LOWER_BOUND = 0, 1, 2


@njit(cache=True)
def brush_force(slip_stiffness_times_slip, mu):
    """Normalised brush-model force |y| = |F|/F_z for c|s| >= 0 (B1, B2) [-].

    Parameters
    ----------
    slip_stiffness_times_slip : float
        c |s|, the normalised slip stiffness times the slip magnitude [-].
    mu : float
        Friction coefficient [-] (> 0).
    """
    theta = slip_stiffness_times_slip / (3.0 * mu)
    if theta >= 1.0:
        return mu
    return mu * (1.0 - (1.0 - theta) ** 3)


@njit(cache=True)
def brush_theta_from_ratio(rho):
    """theta of the saturation ratio rho = |y| / (c |s|) (B4); 0 for rho >= 1, 1 for rho <= 1/3."""
    if rho >= 1.0:
        return 0.0
    if rho <= 1.0 / 3.0:
        return 1.0
    return 0.5 * (3.0 - math.sqrt(12.0 * rho - 3.0))


@njit(cache=True)
def brush_mu_sensitivity(theta):
    """H = d|y|/dmu of the brush model at theta (B6) [-]."""
    if theta >= 1.0:
        return 1.0
    return 3.0 * theta * theta - 2.0 * theta**3


@njit(cache=True)
def brush_mu_observation(
    y, slip, c, y_perp, sigma_y, sigma_slip, sigma_c, model_error, h_min, y_min, n_sigma,
    sliding_ratio, sliding_sigma, out,
):  # fmt: skip
    """mu observed by one channel from its force-slip point (B3-B8).

    Parameters
    ----------
    y : float
        Load-normalised force F / F_z [-].
    slip : float
        Slip of the channel (slip ratio, or tan of the slip angle) [-].
    c : float
        Normalised slip stiffness C / F_z [-].
    y_perp : float
        Load-normalised force across the channel (friction circle, B8) [-].
    sigma_y, sigma_slip, sigma_c : float
        One-sigma of y [-], of the slip [-] and of c [-].
    model_error : float
        One-sigma error of the brush curve's saturation ratio against a real tire [-].
    h_min : float
        Least sensitivity H (B6) for a value observation [-].
    y_min : float
        Least |y| for any observation [-].
    n_sigma : float
        The point must lie this many sigmas of rho below the linear line rho = 1, and the
        slip this many of its sigmas away from zero [-].
    sliding_ratio, sliding_sigma : float
        Mean and one-sigma of the sliding-to-peak friction ratio r_slide (B9) [-].
    out : ndarray, shape (5,)
        [kind (OBS_*), mu, sigma_mu, H, lower bound of mu].
    """
    out[0] = OBS_NONE
    out[1] = math.nan
    out[2] = math.inf
    out[3] = 0.0
    out[4] = math.nan
    ay = abs(y)
    cs = c * abs(slip)
    if not (math.isfinite(ay) and math.isfinite(cs)) or ay < y_min or c <= 0.0:
        return
    if y * slip < 0.0:  # force against the slip: not a point of the curve
        return
    yp2 = y_perp * y_perp if math.isfinite(y_perp) else 0.0
    if cs <= 0.0 or abs(slip) < n_sigma * sigma_slip:  # slip within its noise: no bend to see
        return
    rho = ay / cs
    theta = brush_theta_from_ratio(rho)
    h = brush_mu_sensitivity(theta)
    sig_cs2 = (abs(slip) * sigma_c) ** 2 + (c * sigma_slip) ** 2
    var_rho = (sigma_y * sigma_y + rho * rho * sig_cs2) / (cs * cs) + model_error * model_error
    if theta >= 1.0:  # full sliding (B9): mu = |y| / r_slide, and mu >= |y|
        bound = math.sqrt(ay * ay + yp2)
        if 1.0 / 3.0 - rho < n_sigma * math.sqrt(var_rho):
            # past the brush peak only within the stiffness' and the inputs' uncertainty
            # (a stiffness learned too high reads as sliding): the utilisation bound alone
            out[4] = bound
            return
        mu_eff = ay / sliding_ratio
        mu = math.sqrt(mu_eff * mu_eff + yp2)
        var_eff = (sigma_y / sliding_ratio) ** 2 + (mu_eff * sliding_sigma / sliding_ratio) ** 2
        out[0] = OBS_VALUE
        out[1] = mu
        out[2] = math.sqrt(((mu_eff / mu) ** 2) * var_eff + (yp2 / (mu * mu)) * sigma_y**2)
        out[3] = 1.0
        out[4] = bound
        return
    # significance of the bend: 1 - rho against the sigma of rho (noise + model shape)
    if h < h_min or (1.0 - rho) < n_sigma * math.sqrt(var_rho):
        return
    mu_eff = cs / (3.0 * theta)
    mu = math.sqrt(mu_eff * mu_eff + yp2)
    var_eff = sigma_y * sigma_y + ((1.0 - theta) ** 2) ** 2 * sig_cs2 + (cs * model_error) ** 2
    var_eff /= h * h
    # B8 propagated: d mu / d mu_eff = mu_eff / mu, d mu / d y_perp = y_perp / mu
    var = ((mu_eff / mu) ** 2) * var_eff + (yp2 / (mu * mu)) * sigma_y * sigma_y
    out[0] = OBS_VALUE
    out[1] = mu
    out[2] = math.sqrt(var)
    out[3] = h


@njit(cache=True)
def stiffness_update(c, var_c, y, slip, mu_estimate, mu_pessimistic, theta_linear, sigma_y,
                     sigma_slip, slip_min, c_lo, c_hi):  # fmt: skip
    """One Kalman update of the normalised slip stiffness c where the tire is linear.

    The measurement is |y| = c |s| g(theta), g = 1 - theta + theta^2/3 (B1 divided
    through), with theta = c |s| / (3 mu) at the filter's current mu (the small bend the
    tire has even there is taken out; at a pessimistic mu it would be over-corrected and c
    read too high, which reads as a bend, a low mu, further up the curve). It is used only
    where the tire is linear even for a pessimistic (low) mu, theta(mu_pessimistic) <=
    ``theta_linear``, and where the slip is informative, |s| >= ``slip_min``.

    Both variables carry an error (errors in variables): a slip error ds moves the point
    along the curve's slope, dy = c (1 - theta)^2 ds, so the measurement variance is
    sigma_y^2 + (c (1 - theta)^2 sigma_s)^2. At small slip the slip's relative error
    dominates (0.003 rad on a slip angle of 0.01 rad is 30 %): without it one sample set c
    (on a foreign-MF validation run the first point moved the front axle's c by 27 %, in
    the observers' warm-up), so a few samples of an observer's transient after a fault, or
    of its warm-up, decided the stiffness for the rest of a drive. The posterior is kept in ``[c_lo, c_hi]`` (a physically plausible band
    about the vehicle file's value, :class:`~tireforce.friction.fusion.FusionSettings`
    ``stiffness_band``).

    Parameters
    ----------
    c, var_c : float
        Prior stiffness [-] and its variance.
    y, slip : float
        Normalised force [-] and slip [-].
    mu_estimate : float
        The filter's mu, for the bend correction g [-].
    mu_pessimistic : float
        A low mu for the linearity test [-].
    theta_linear : float
        Largest theta (at the pessimistic mu) counted as linear [-].
    sigma_y : float
        One-sigma of y [-] (the successive samples' correlation included).
    sigma_slip : float
        One-sigma of the slip [-] (the successive samples' correlation included).
    slip_min : float
        Least |slip| [-].
    c_lo, c_hi : float
        Band of the stiffness [-].

    Returns
    -------
    (float, float)
        Posterior c and variance.
    """
    s = abs(slip)
    if not (math.isfinite(y) and math.isfinite(s)) or s < slip_min or y * slip < 0.0:
        return c, var_c
    if c * s / (3.0 * max(mu_pessimistic, 0.05)) > theta_linear:
        return c, var_c
    theta = min(c * s / (3.0 * max(mu_estimate, 0.05)), 1.0)
    g = 1.0 - theta + theta * theta / 3.0
    h = s * g  # dy/dc at fixed theta-shape (small-theta linearisation)
    slope = c * (1.0 - theta) ** 2  # dy/ds of the brush curve (B1)
    r = sigma_y * sigma_y + (slope * sigma_slip) ** 2
    k = var_c * h / (h * h * var_c + r)
    c_new = min(max(c + k * (abs(y) - h * c), c_lo), c_hi)
    var_new = (1.0 - k * h) * var_c
    return c_new, var_new


@njit(cache=True)
def stiffness_sigma(c, var_c, c_prior):
    """One-sigma of a learned stiffness as the sources use it [-]: its filter variance and
    its distance from the vehicle file's value in quadrature, sqrt(var_c + (c - c_prior)^2).

    A stiffness learned far from the data sheet is evidence that the channel is not the
    tire the file describes (another tire, or a slip estimate with a scale error): the
    bend read against it is then as uncertain as that distance, rather than as the filter's
    variance, which shrinks with every sample whether the model fits or not.
    """
    return math.sqrt(max(var_c, 0.0) + (c - c_prior) ** 2)


#: Layout of one wheel's slip-slope state (:func:`slope_update`): the information matrix
#: Phi^T W Phi (3 x 3, row-major), Phi^T W y (3), the robust residual scale [-], the time
#: of the last update [s] (NaN: none yet), the last estimate (a, b, d) and the variance of a.
SL_R, SL_RY, SL_SCALE, SL_T, SL_THETA, SL_VAR_A = 0, 9, 12, 13, 14, 17
N_SLOPE_STATE = 18
#: E[min(|z|, k)] of a standard normal z at the Huber constant k = 1.5: the robust scale is
#: the mean clipped absolute residual over this [-].
_CLIPPED_ABS_MEAN = 0.7392709732776608
SLOPE_HUBER = 1.5


@njit(cache=True)
def slope_reset(sl, scale0):
    """An empty slip-slope window with the residual scale ``scale0`` [-]."""
    for i in range(N_SLOPE_STATE):
        sl[i] = 0.0
    sl[SL_SCALE] = scale0
    sl[SL_T] = math.nan


@njit(cache=True)
def slope_forget(sl, t, window):
    """Discount the window's information by exp(-(t - t_last) / window) (time in seconds)."""
    if not math.isfinite(sl[SL_T]):
        sl[SL_T] = t
        return
    dt = t - sl[SL_T]
    if dt <= 0.0:
        return
    lam = math.exp(-dt / window)
    for i in range(12):
        sl[i] *= lam
    sl[SL_T] = t


@njit(cache=True)
def slope_solve(sl, c_prior, prior_rel, scale_floor, decorrelate, out):
    """The regression's estimate (S1) and its covariance, with a weak prior.

    Parameters
    ----------
    sl : ndarray, shape (N_SLOPE_STATE,)
        Slip-slope state.
    c_prior : float
        Normalised slip stiffness of the vehicle file, the prior of the slope a [-].
    prior_rel : float
        Relative one-sigma of that prior [-]; the bend b and the offset d have flat priors
        (one-sigma 10 c_prior^2 and 0.1).
    scale_floor : float
        Least residual scale [-] (the inputs' resolution).
    decorrelate : float
        Samples per independent sample (tau_corr / dt, >= 1) [-].
    out : ndarray, shape (8,)
        [a, b, d, var a, var b, cov ab, residual scale, the window's RMS slip].
    """
    s = max(sl[SL_SCALE], scale_floor)
    w = 1.0 / (s * s * max(decorrelate, 1.0))
    A = np.empty((3, 3))
    rhs = np.empty(3)
    for i in range(3):
        for j in range(3):
            A[i, j] = sl[SL_R + 3 * i + j] * w
        rhs[i] = sl[SL_RY + i] * w
    pa = 1.0 / (prior_rel * c_prior) ** 2
    pb = 1.0 / (10.0 * c_prior * c_prior) ** 2
    pd = 1.0 / 0.1**2
    A[0, 0] += pa
    A[1, 1] += pb
    A[2, 2] += pd
    rhs[0] += pa * c_prior
    cov = np.linalg.inv(A)
    th = cov @ rhs
    out[0] = th[0]
    out[1] = th[1]
    out[2] = th[2]
    out[3] = cov[0, 0]
    out[4] = cov[1, 1]
    out[5] = cov[0, 1]
    out[6] = s
    out[7] = math.sqrt(sl[SL_R] / sl[SL_R + 8]) if sl[SL_R + 8] > 0.0 else math.nan


@njit(cache=True)
def slope_update(sl, y, kappa, dt, window, scale_floor, c_prior):
    """Add one point (kappa, y) of a wheel to its slip-slope window (S1), Huber-weighted
    against the robust residual scale, which the point's clipped residual then updates.

    Parameters
    ----------
    sl : ndarray, shape (N_SLOPE_STATE,)
        Slip-slope state (updated in place; call :func:`slope_forget` first).
    y : float
        Load-normalised force F_x / F_z [-].
    kappa : float
        Slip ratio [-].
    dt : float
        Time since the wheel's previous point [s] (the robust scale's step).
    window : float
        Forgetting time constant [s].
    scale_floor : float
        Least residual scale [-].
    c_prior : float
        Prior slope, used until the window holds an estimate [-].
    """
    if not (math.isfinite(y) and math.isfinite(kappa)):
        return
    a, b, d = sl[SL_THETA], sl[SL_THETA + 1], sl[SL_THETA + 2]
    if a <= 0.0:
        a, b, d = c_prior, 0.0, 0.0
    cubic = b * b / (3.0 * a) * kappa**3
    yt = y - cubic
    phi0, phi1, phi2 = kappa, kappa * abs(kappa), 1.0
    e = yt - (a * phi0 + b * phi1 + d * phi2)
    s = max(sl[SL_SCALE], scale_floor)
    k = SLOPE_HUBER * s
    wt = 1.0 if abs(e) <= k else k / abs(e)
    # the robust scale: exponentially weighted mean of the clipped absolute residual
    beta = 1.0 - math.exp(-dt / window) if dt > 0.0 else 0.0
    sl[SL_SCALE] += beta * (min(abs(e), k) / _CLIPPED_ABS_MEAN - sl[SL_SCALE])
    phi = (phi0, phi1, phi2)
    for i in range(3):
        for j in range(3):
            sl[SL_R + 3 * i + j] += wt * phi[i] * phi[j]
        sl[SL_RY + i] += wt * phi[i] * yt


@njit(cache=True)
def slope_mu_observation(sol, y_perp, sigma_slip, model_error, h_min, y_min, n_sigma, out):
    """mu of the slip-slope window (S4): the fitted curve at the window's RMS slip, read
    through the brush inversion (B3-B7, :func:`brush_mu_observation`) with the fitted slope
    as the stiffness; ``out`` as there. OBS_NONE while the window holds no slip.

    Parameters
    ----------
    sol : ndarray, shape (8,)
        :func:`slope_solve` with the window's RMS slip in ``sol[7]``.
    y_perp, model_error, h_min, y_min, n_sigma : float
        As in :func:`brush_mu_observation`.
    sigma_slip : float
        One-sigma of the slip ratio's *systematic* error [-]: an error of the speed
        reference moves every point of the window alike, which the residuals cannot show
        (the window's RMS slip must exceed ``n_sigma`` of it).
    out : ndarray, shape (5,)
    """
    a, b = sol[0], sol[1]
    k = sol[7]
    out[0] = OBS_NONE
    out[1] = math.nan
    out[2] = math.inf
    out[3] = 0.0
    out[4] = math.nan
    if not (a > 0.0 and k > 0.0 and math.isfinite(k)):
        return
    y = a * k + b * k * k + b * b / (3.0 * a) * k**3
    var_y = k * k * sol[3] + 2.0 * k**3 * sol[5] + k**4 * sol[4]
    # no sliding branch: the window holds points below the peak only (slope_theta_max)
    brush_mu_observation(
        y, k, a, y_perp, math.sqrt(max(var_y, 0.0)), sigma_slip, math.sqrt(max(sol[3], 0.0)),
        model_error, h_min, y_min, n_sigma, 1.0, 0.0, out,
    )  # fmt: skip
    if out[3] >= 1.0:  # the fitted point lies past the brush peak: no value from the window
        out[0] = OBS_NONE


__all__ = [
    "N_SLOPE_STATE",
    "SL_THETA",
    "SL_VAR_A",
    "OBS_LOWER_BOUND",
    "OBS_NONE",
    "OBS_VALUE",
    "brush_force",
    "brush_mu_observation",
    "brush_mu_sensitivity",
    "brush_theta_from_ratio",
    "slope_forget",
    "slope_mu_observation",
    "slope_reset",
    "slope_solve",
    "slope_update",
    "stiffness_sigma",
    "stiffness_update",
]
