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
        state[X] = z
        state[XDOT] = 0.0
        state[P00] = s / 0.01
        state[P01] = 0.0
        state[P11] = q * 1.0  # one second of the rate's random walk
        state[STARTED] = 1.0
        state[T_LAST] = t
        return True
    dt = t - state[T_LAST]
    if not dt > 0.0:
        return True  # a repeated time stamp: nothing new to integrate
    if dt > DT_MAX:
        dt = DT_MAX
    state[T_LAST] = t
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
    return True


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


__all__ = ["DT_MAX", "intensity_for", "new_state", "rate_kf_step"]
