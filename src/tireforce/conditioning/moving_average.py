"""Causal (trailing) moving average, paper Section 3.5 / design note S34.

    y_t = (1/N) sum_{i=0}^{N-1} x_{t-i}

During the first N-1 samples the mean runs over the samples seen so far. The group
delay of the trailing MA is (N-1) Ts / 2 at every frequency (linear phase):
0.495 s for the paper's N = 100 at 10 ms, 0.045 s for the default N = 10.

The estimator's window is a **time span** T (the paper's N = 100 samples at its 10 ms are
T = 1 s; the default N = 10 is T = 0.1 s): :func:`ma_push_timed` / :func:`ma_mean_timed`
average the samples whose time stamp lies within the last T seconds, i.e. N = T / Ts
samples at any sample rate, so 50, 100 and 200 Hz input get the same filter (the same
group delay (T - Ts) / 2 and the same null at 1 / T). A sample belongs to the window
while t - t_i < T - Ts / 2 (Ts the current step; the half-step margin makes the count
exact despite rounding of the stamps).

A centred MA would have no lag but is not causal; it is not offered.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Window of the paper ("through multiple experiments ... 100").
PAPER_WINDOW = 100
#: Low-lag default window (design note A19).
DEFAULT_WINDOW = 10
#: The paper's window as a time span: 100 samples at 10 ms [s].
PAPER_SPAN = 1.0
#: The default window as a time span: 10 samples at 10 ms [s].
DEFAULT_SPAN = 0.1
#: Shortest sample time the timed window keeps a full span for (1 kHz); faster streams
#: average over the latest ``ceil(span / MIN_DT) + 1`` samples [s].
MIN_DT = 1e-3


def timed_capacity(span: float) -> int:
    """Ring-buffer rows for a timed window of ``span`` seconds at up to 1 / MIN_DT Hz."""
    if not span > 0:
        raise ValueError(f"moving-average span must be positive [s], got {span!r}")
    return int(np.ceil(span / MIN_DT)) + 1


def span_group_delay(span: float, dt: float) -> float:
    """Group delay of the timed window, (T - Ts) / 2 = (N - 1) Ts / 2 with N = T / Ts [s]."""
    return (span - dt) / 2.0


def group_delay(window: int, dt: float) -> float:
    """Analytic group delay of the trailing MA, (N-1) Ts / 2 [s].

    Parameters
    ----------
    window : int
        Window length N [samples].
    dt : float
        Sample time Ts [s].
    """
    return (window - 1) * dt / 2.0


def magnitude_response(freq, window: int, dt: float):
    """|H(f)| = |sin(pi f N Ts) / (N sin(pi f Ts))| of the trailing MA (S34).

    Parameters
    ----------
    freq : array_like
        Frequency [Hz].
    window : int
        Window length N [samples].
    dt : float
        Sample time [s].
    """
    f = np.asarray(freq, float)
    num = np.sin(np.pi * f * window * dt)
    den = window * np.sin(np.pi * f * dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(np.abs(den) > 1e-15, num / np.where(den == 0, 1, den), 1.0)
    return np.abs(h)


@njit(cache=True)
def ma_push(buffer, state, row):
    """Push ``row`` (one value per channel) into the ring buffer and return nothing.

    ``buffer`` has shape (N, channels); ``state`` = [position, count]. The means are
    read with :func:`ma_mean`.
    """
    n = buffer.shape[0]
    pos = int(state[0])
    for c in range(buffer.shape[1]):
        buffer[pos, c] = row[c]
    state[0] = (pos + 1) % n
    if state[1] < n:
        state[1] += 1


@njit(cache=True)
def ma_mean(buffer, state, c):
    """Mean of channel ``c`` over the samples in the buffer (exact sum, no drift)."""
    count = int(state[1])
    if count == 0:
        return 0.0
    s = 0.0
    for i in range(count):
        s += buffer[i, c]
    return s / count


@njit(cache=True)
def ma_push_timed(buffer, state, t, row):
    """Push a time-stamped ``row`` into the ring buffer of a timed window.

    ``buffer`` has shape (capacity, 1 + channels): column 0 the time stamp [s]; ``state``
    = [position, count, last time stamp].
    """
    n = buffer.shape[0]
    pos = int(state[0])
    buffer[pos, 0] = t
    for c in range(row.shape[0]):
        buffer[pos, 1 + c] = row[c]
    state[0] = (pos + 1) % n
    if state[1] < n:
        state[1] += 1


@njit(cache=True)
def ma_mean_timed(buffer, state, t, dt, span, c):
    """Mean of channel ``c`` over the samples of the last ``span`` seconds.

    Walks back from the newest sample while t - t_i < span - dt / 2 (``dt`` the current
    sample step [s]); the newest sample always counts. Exact sum, no drift.
    """
    count = int(state[1])
    if count == 0:
        return 0.0
    n = buffer.shape[0]
    newest = (int(state[0]) - 1) % n
    limit = span - 0.5 * dt
    s = buffer[newest, 1 + c]
    k = 1
    while k < count:
        j = (newest - k) % n
        if not (t - buffer[j, 0] < limit):
            break
        s += buffer[j, 1 + c]
        k += 1
    return s / k


class MovingAverage:
    """Streaming trailing moving average of one or more channels.

    Parameters
    ----------
    window : int
        Window length N [samples], >= 1.
    channels : int, optional
        Number of channels averaged together.
    """

    def __init__(self, window: int, channels: int = 1) -> None:
        if int(window) < 1:
            raise ValueError(f"moving-average window must be >= 1, got {window}")
        self.window = int(window)
        self.channels = int(channels)
        self.reset()

    def reset(self) -> None:
        """Empty the window."""
        self.buffer = np.zeros((self.window, self.channels))
        self.state = np.zeros(2)

    def step(self, values) -> np.ndarray:
        """Push one sample (scalar or per-channel values) and return the current means."""
        row = np.atleast_1d(np.asarray(values, float))
        ma_push(self.buffer, self.state, row)
        return np.array([ma_mean(self.buffer, self.state, c) for c in range(self.channels)])


def causal_moving_average(x, window: int) -> np.ndarray:
    """Vectorised trailing moving average along axis 0, with a growing window at the start.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, channels)
    window : int
        N [samples].

    Returns
    -------
    ndarray
        Same shape as ``x``.
    """
    x = np.asarray(x, float)
    c = np.cumsum(x, axis=0)
    out = np.empty_like(c)
    n = x.shape[0]
    k = min(window, n)
    counts = np.arange(1, k + 1).reshape((-1,) + (1,) * (x.ndim - 1))
    out[:k] = c[:k] / counts
    if n > window:
        out[window:] = (c[window:] - c[:-window]) / window
    return out
