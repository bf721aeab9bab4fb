"""A signal and its rate from noisy, quantised samples: a Kalman filter on (x, dx/dt).

The white-jerk ("constant-velocity") model of Bar-Shalom et al., *Estimation with Applications
to Tracking and Navigation* (2001), sec. 6.2.2, per channel:

    x_k   = F x_{k-1} + B u_k + w_k,   F = [[1, dt], [0, 1]],  B u_k = [dt/2, 1] du_k,
    Q     = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]            (q: rate-of-rate intensity)
    z_k   = H x_k + v_k,       H = [1, 0],   R = s / dt    (s: noise density)

and the Joseph-form update P = (I - K H) P (I - K H)^T + K R K^T (filterpy's ``update``).
Because q and s are densities, the filter behaves the same at 50, 100 or 200 Hz and under
jitter: in steady state it is a second-order low-pass of natural frequency (q/s)^(1/4) and
damping sqrt(2)/2 (Bar-Shalom 2001, eq. 6.5.3-18), so the class takes that as a time
constant tau = (s/q)^(1/4) [s]. A quantisation step of the input moves the rate estimate by
at most about step / tau. A known change du of the rate (a control input) enters the prediction.

A non-finite sample (or time stamp) holds the whole state; the gap enters the next prediction,
at most :data:`DT_MAX`.

One time constant trades noise against lag: a gentle run wants a long one (the rate is small
against the noise the differentiation lets through), a sharp transient a short one. The
interacting multiple model (IMM) estimator of Bar-Shalom et al. (2001, sec. 11.6.6) runs two
such filters, a fast (short tau) and a slow (long tau) one, that switch as a Markov chain of
mean sojourn time T [s] (switch probability 1 - exp(-dt / T) per step, so 50, 100 and 200 Hz
alike): each step mixes the two states by the model probabilities (the interaction), updates
both, reweighs the models by the likelihood of their innovations, and outputs the
probability-weighted state (:func:`imm_rate_step`; Bar-Shalom 2001, eqs. 11.6.6-9 to -21).
The models' likelihoods, unlike a single filter's gains, depend on the noise density itself,
so the two-model filter estimates it online from the signal's second differences
(:func:`update_noise`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Largest time step one prediction covers [s] (longer gaps: the filter restarts its rate).
DT_MAX = 0.1
#: State layout per channel: estimate, rate, covariance (P00, P01, P11), started, last time.
X, XDOT, P00, P01, P11, STARTED, T_LAST = range(7)
N_STATE = 7


@njit(cache=True)
def rate_kf_step(state, z, t, q, s, rate_input=0.0):
    """One predict/update of the (x, dx/dt) filter of one channel, in place.

    Parameters
    ----------
    state : ndarray, shape (N_STATE,)
        Channel state (all zeros: not started).
    z : float
        Measured sample [unit]; NaN: none (the state holds).
    t : float
        Time stamp [s].
    q : float
        Rate-of-rate intensity [unit^2/s^3].
    s : float
        Measurement noise density [unit^2 s].
    rate_input : float, optional
        Known change of the rate over this step (a control input, B u) [unit/s]; added to the
        predicted rate, and half of it to the predicted signal.

    Returns
    -------
    bool
        Whether the sample was used (False: missing, the estimate is held).
    """
    if not (math.isfinite(z) and math.isfinite(t)):
        return False
    if state[STARTED] < 0.5:
        start(state, z, t, q, s)
        return True
    dt = t - state[T_LAST]
    if not dt > 0.0:
        return True  # a repeated time stamp: nothing new to integrate
    if dt > DT_MAX:
        dt = DT_MAX
    state[T_LAST] = t
    predict_update(state, z, dt, q, s, rate_input)
    return True


@njit(cache=True)
def start(state, z, t, q, s):
    """Start a channel at sample ``z`` (rate 0, one second of the rate's random walk)."""
    state[X] = z
    state[XDOT] = 0.0
    state[P00] = s / 0.01
    state[P01] = 0.0
    state[P11] = q * 1.0
    state[STARTED] = 1.0
    state[T_LAST] = t


@njit(cache=True)
def predict_update(state, z, dt, q, s, rate_input=0.0):
    """Predict a started channel over ``dt`` [s] and update it with ``z``, in place.

    Returns
    -------
    (float, float)
        The innovation z - x_predicted [unit] and its variance S [unit^2].
    """
    # predict: x = F x, P = F P F^T + Q
    x = state[X] + dt * (state[XDOT] + 0.5 * rate_input)
    v = state[XDOT] + rate_input
    p00 = state[P00] + 2.0 * dt * state[P01] + dt * dt * state[P11] + q * dt**3 / 3.0
    p01 = state[P01] + dt * state[P11] + q * dt * dt / 2.0
    p11 = state[P11] + q * dt
    # update: y = z - H x, S = H P H^T + R, K = P H^T / S
    r = s / dt
    y = z - x
    sk = p00 + r
    k0 = p00 / sk
    k1 = p01 / sk
    state[X] = x + k0 * y
    state[XDOT] = v + k1 * y
    # Joseph form with I - K H = [[1 - k0, 0], [-k1, 1]]
    a = 1.0 - k0
    state[P00] = a * a * p00 + k0 * k0 * r
    state[P01] = a * (p01 - k1 * p00) + k0 * k1 * r
    state[P11] = p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + k1 * k1 * r
    return y, sk


#: State of the two-model filter: the fast model's channel state, the slow model's, the fast
#: model's probability, then the noise estimator's density [unit^2 s] and its last two finite
#: samples and time stamps (the fast state's STARTED flag starts it all).
IMM_FAST, IMM_SLOW = 0, N_STATE
IMM_MU, IMM_NOISE, IMM_Z1, IMM_Z2, IMM_T1, IMM_T2 = range(2 * N_STATE, 2 * N_STATE + 6)
N_IMM_STATE = 2 * N_STATE + 6
#: Smallest noise density the estimator may reach, as a share of the prior [-] (a quiet or
#: coarsely quantised signal must not make every innovation look like a manoeuvre).
NOISE_FLOOR = 1.0 / 16.0


@njit(cache=True)
def update_noise(state, z, t, s_prior, noise_time):
    """Update the two-model filter's measurement-noise density from second differences.

    For white noise of variance sigma^2 per sample, d = z_k - z_1 - rho (z_1 - z_2) with
    rho = dt_1 / dt_0 has variance (1 + (1 + rho)^2 + rho^2) sigma^2, while a smooth signal
    adds only its curvature times dt^2 (negligible at 50 Hz and above); each sample's
    d^2 / (1 + (1 + rho)^2 + rho^2) dt_1 [unit^2 s] enters an exponential mean of time
    constant ``noise_time`` [s], which starts at ``s_prior``. Gaps over :data:`DT_MAX` skip it.
    """
    z1, z2, t1, t2 = state[IMM_Z1], state[IMM_Z2], state[IMM_T1], state[IMM_T2]
    if math.isfinite(z2):
        dt0 = t1 - t2
        dt1 = t - t1
        if 0.0 < dt0 <= DT_MAX and 0.0 < dt1 <= DT_MAX:
            rho = dt1 / dt0
            d = z - z1 - rho * (z1 - z2)
            sample = d * d / (1.0 + (1.0 + rho) ** 2 + rho * rho) * dt1
            state[IMM_NOISE] += (1.0 - math.exp(-dt1 / noise_time)) * (sample - state[IMM_NOISE])
    state[IMM_Z2], state[IMM_T2] = z1, t1
    state[IMM_Z1], state[IMM_T1] = z, t
    return max(state[IMM_NOISE], NOISE_FLOOR * s_prior)


@njit(cache=True)
def imm_rate_step(state, z, t, tau_fast, tau_slow, s_prior, sojourn, noise_time):
    """One step of the two-model (fast/slow) IMM filter of one channel, in place.

    The two models are the filters of time constants ``tau_fast`` and ``tau_slow``
    (q = s / tau^4, :func:`intensity_for`) at the noise density s estimated online
    (:func:`update_noise`): a filter's gains depend on q / s alone, but the models'
    likelihoods on s itself, and an s set too low hands every noisy sample to the fast model.

    Parameters
    ----------
    state : ndarray, shape (N_IMM_STATE,)
        All zeros: not started. ``state[IMM_FAST + STARTED] = 0``: restart (both models
        from the next sample; the noise estimate is kept).
    z, t : float
        Sample [unit] (NaN: none, the state holds) and time stamp [s].
    tau_fast, tau_slow : float
        Time constants of the two models [s].
    s_prior : float
        Prior measurement noise density [unit^2 s].
    sojourn : float
        Mean time the process stays in one model [s].
    noise_time : float
        Time constant of the noise-density estimate [s].

    Returns
    -------
    (bool, float, float)
        Whether the sample was used, and the probability-weighted estimate and rate.
    """
    fast = state[IMM_FAST : IMM_FAST + N_STATE]
    slow = state[IMM_SLOW : IMM_SLOW + N_STATE]
    if not (math.isfinite(z) and math.isfinite(t)):
        x, v = imm_output(state)
        return False, x, v
    if fast[STARTED] < 0.5:
        start(fast, z, t, s_prior / tau_fast**4, s_prior)
        start(slow, z, t, s_prior / tau_slow**4, s_prior)
        state[IMM_MU] = 0.5
        if not state[IMM_NOISE] > 0.0:  # a restart keeps the estimate (a sensor property)
            state[IMM_NOISE] = s_prior
        state[IMM_Z1], state[IMM_T1] = z, t
        state[IMM_Z2] = state[IMM_T2] = math.nan
        x, v = imm_output(state)
        return True, x, v
    dt = t - fast[T_LAST]
    if not dt > 0.0:
        x, v = imm_output(state)
        return True, x, v
    s = update_noise(state, z, t, s_prior, noise_time)
    if dt > DT_MAX:
        dt = DT_MAX
    fast[T_LAST] = t
    slow[T_LAST] = t
    # interaction: the predicted model probabilities c_j and the mixed states
    switch = 1.0 - math.exp(-dt / sojourn)
    mu = state[IMM_MU]
    c_fast = (1.0 - switch) * mu + switch * (1.0 - mu)
    c_slow = 1.0 - c_fast
    w_ff = (1.0 - switch) * mu / c_fast  # fast given fast; the slow model's weight 1 - w_ff
    w_ss = (1.0 - switch) * (1.0 - mu) / c_slow
    mix(fast, slow, w_ff, 1.0 - w_ss)
    y_f, s_f = predict_update(fast, z, dt, s / tau_fast**4, s, 0.0)
    y_s, s_s = predict_update(slow, z, dt, s / tau_slow**4, s, 0.0)
    # model probabilities from the innovations' Gaussian likelihoods (the common factor out)
    l_f = c_fast * math.exp(-0.5 * y_f * y_f / s_f) / math.sqrt(s_f)
    l_s = c_slow * math.exp(-0.5 * y_s * y_s / s_s) / math.sqrt(s_s)
    tot = l_f + l_s
    state[IMM_MU] = l_f / tot if tot > 0.0 else c_fast
    x, v = imm_output(state)
    return True, x, v


@njit(cache=True)
def mix(fast, slow, w_fast_f, w_fast_s):
    """The IMM interaction, in place: each model restarts from its mixture of both.

    ``w_fast_f`` is the fast model's weight in the fast model's mixture, ``w_fast_s`` its
    weight in the slow model's; the mixed covariance adds the spread of the means.
    """
    xf0, xf1 = fast[X], fast[XDOT]
    xs0, xs1 = slow[X], slow[XDOT]
    pf = (fast[P00], fast[P01], fast[P11])
    ps = (slow[P00], slow[P01], slow[P11])
    for target, w in ((fast, w_fast_f), (slow, w_fast_s)):
        m0 = w * xf0 + (1.0 - w) * xs0
        m1 = w * xf1 + (1.0 - w) * xs1
        df0, df1 = xf0 - m0, xf1 - m1
        ds0, ds1 = xs0 - m0, xs1 - m1
        target[X] = m0
        target[XDOT] = m1
        target[P00] = w * (pf[0] + df0 * df0) + (1.0 - w) * (ps[0] + ds0 * ds0)
        target[P01] = w * (pf[1] + df0 * df1) + (1.0 - w) * (ps[1] + ds0 * ds1)
        target[P11] = w * (pf[2] + df1 * df1) + (1.0 - w) * (ps[2] + ds1 * ds1)


@njit(cache=True)
def imm_output(state):
    """The probability-weighted estimate and rate of the two-model filter."""
    mu = state[IMM_MU]
    x = mu * state[IMM_FAST + X] + (1.0 - mu) * state[IMM_SLOW + X]
    v = mu * state[IMM_FAST + XDOT] + (1.0 - mu) * state[IMM_SLOW + XDOT]
    return x, v


def intensity_for(time_constant: float, noise_density: float) -> float:
    """Rate-of-rate intensity q giving the steady-state natural frequency 1 / tau.

    q = s / tau^4 (the steady-state filter has natural frequency (q / s)^(1/4)).

    Parameters
    ----------
    time_constant : float
        tau [s].
    noise_density : float
        s [unit^2 s].

    Returns
    -------
    float
        q [unit^2/s^3].
    """
    if not time_constant > 0:
        raise ValueError(f"time_constant must be positive [s], got {time_constant!r}")
    return noise_density / time_constant**4


def new_state(channels: int) -> np.ndarray:
    """A fresh (not started) state for ``channels`` channels, shape (channels, N_STATE)."""
    return np.zeros((channels, N_STATE))


__all__ = [
    "DT_MAX",
    "NOISE_FLOOR",
    "N_IMM_STATE",
    "imm_rate_step",
    "intensity_for",
    "new_state",
    "predict_update",
    "rate_kf_step",
]
