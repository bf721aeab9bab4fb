"""Excitation gate, hold and confidence of the friction estimate.

Observability (design note §2.3, A16): in the linear range of the tire the force-slip
curve does not depend on mu, so mu can only be seen when the tires are loaded. The gate
calls a sample *observable* when

    u >= gate_speed   and   |a|/g >= gate_accel   and   the filters are warmed up.

Friction-circle lower bound (design note §2; the brief of issue 5): the tires cannot
transmit more than mu F_z in total, so m |a| <= mu m g, i.e. mu >= |a|/g. While observable,
the raw estimate and the filtered state are raised to ``|a|/g - bound_margin``, so the
estimate never contradicts the measured excitation (``utilisation_bound``). The margin
(0.05) covers what lifts the IMU's |a|/g above the true mu at the limit (roll tilt of the
sensor, tire peak factor).

While observable, the raw network output is low-pass filtered (first order, time constant
``time_constant``); otherwise the last good value is **held** and its uncertainty grows
linearly (``sigma_growth`` per second) up to ``sigma_max``.

The one-sigma uncertainty while observable comes from a table learned on the training
data: the RMS error of the filtered estimate per bin of |a|/g (:func:`sigma_table`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

#: Bin edges of the sigma table in |a|/g [-].
SIGMA_EDGES = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 10.0])

# parameter array layout
G_ACCEL, G_SPEED, G_TAU, G_GROWTH, G_SIGMA_MAX, G_PRIOR, G_MIN, G_MAX, G_BOUND, G_MARGIN = range(10)
# state layout: [mu_f, t_prev, initialised, sigma_last, t_last_good, started]
N_FRICTION_STATE = 6


@dataclass(frozen=True, slots=True, kw_only=True)
class FrictionSettings:
    """Gate and filter settings of the friction stage.

    Attributes
    ----------
    gate_accel : float
        Minimum |a|/g for mu to be observable [-].
    gate_speed : float
        Minimum speed for mu to be observable [m/s].
    time_constant : float
        Low-pass time constant of the observable estimates [s].
    sigma_growth : float
        Growth of sigma while held [1/s].
    sigma_max : float
        Largest sigma (also the sigma before the first observable sample) [-].
    mu_prior : float
        Estimate before the first observable sample [-].
    mu_min, mu_max : float
        Clip range of the estimate [-].
    utilisation_bound : bool
        Enforce mu >= |a|/g - ``bound_margin`` while observable (friction circle).
    bound_margin : float
        Margin of that lower bound [-].
    """

    gate_accel: float = 0.1
    gate_speed: float = 3.0
    time_constant: float = 0.15
    sigma_growth: float = 0.02
    sigma_max: float = 0.3
    mu_prior: float = 0.85
    mu_min: float = 0.05
    mu_max: float = 1.3
    utilisation_bound: bool = True
    bound_margin: float = 0.05

    def to_array(self) -> np.ndarray:
        """Parameter array of :func:`friction_kernel`."""
        return np.array(
            [
                self.gate_accel,
                self.gate_speed,
                self.time_constant,
                self.sigma_growth,
                self.sigma_max,
                self.mu_prior,
                self.mu_min,
                self.mu_max,
                1.0 if self.utilisation_bound else 0.0,
                self.bound_margin,
            ]
        )

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


@njit(cache=True)
def _table(edges, values, x):
    for i in range(values.shape[0]):
        if x < edges[i + 1]:
            return values[i]
    return values[values.shape[0] - 1]


@njit(cache=True)
def friction_kernel(mu_raw, accel_g, u, t, warming, st, prm, edges, values, out):
    """One sample of the friction stage; ``out`` = [mu, sigma, observable].

    Parameters
    ----------
    mu_raw : float
        Raw network estimate [-].
    accel_g : float
        |a|/g of the conditioned accelerations [-].
    u : float
        Speed [m/s].
    t : float
        Time [s].
    warming : bool
        The filters are still warming up.
    st : ndarray, shape (6,)
        State (updated in place).
    prm : ndarray
        :meth:`FrictionSettings.to_array`.
    edges, values : ndarray
        Sigma table (|a|/g bin edges and sigma per bin).
    out : ndarray, shape (3,)
    """
    observable = (
        (not warming) and u >= prm[G_SPEED] and accel_g >= prm[G_ACCEL] and math.isfinite(mu_raw)
    )
    if st[5] == 0.0:
        st[0] = prm[G_PRIOR]
        st[1] = t
        st[3] = prm[G_SIGMA_MAX]
        st[4] = t
        st[5] = 1.0
    dt = t - st[1]
    if not (dt > 0.0):
        dt = 0.0
    bound = accel_g - prm[G_MARGIN] if prm[G_BOUND] > 0.5 else -math.inf
    if observable:
        raw = min(max(mu_raw, prm[G_MIN], bound), prm[G_MAX])
        if st[2] == 0.0:
            st[0] = raw
            st[2] = 1.0
        else:
            beta = 1.0 - math.exp(-dt / prm[G_TAU]) if prm[G_TAU] > 0.0 else 1.0
            st[0] += beta * (raw - st[0])
        if st[0] < bound:  # friction circle: mu >= |a|/g (margin), no filter lag
            st[0] = min(bound, prm[G_MAX])
        sigma = _table(edges, values, accel_g)
        st[3] = sigma
        st[4] = t
    else:
        sigma = min(st[3] + prm[G_GROWTH] * (t - st[4]), prm[G_SIGMA_MAX])
    st[1] = t
    out[0] = min(max(st[0], prm[G_MIN]), prm[G_MAX])
    out[1] = sigma
    out[2] = 1.0 if observable else 0.0


def mu_confidence(sigma, sigma_max: float = 0.3):
    """Confidence in [0, 1] of a friction estimate with uncertainty ``sigma``: 1 - sigma/sigma_max."""
    sigma = np.asarray(sigma, float)
    flat = sigma.ravel()
    out = np.empty(flat.shape)
    _confidence_rows(np.ascontiguousarray(flat), float(sigma_max), out)
    return out.reshape(sigma.shape)


@njit(cache=True)
def _confidence_rows(sigma, sigma_max, out):
    for i in range(sigma.shape[0]):
        out[i] = confidence_one(sigma[i], sigma_max)


@njit(cache=True)
def confidence_one(sigma, sigma_max):
    """:func:`mu_confidence` of one sample [-] (compiled)."""
    c = 1.0 - sigma / sigma_max
    return 0.0 if c < 0.0 else (1.0 if c > 1.0 else c)


def sigma_table(accel_g, error, *, edges=SIGMA_EDGES, sigma_max=0.3, min_count=20):
    """RMS error of the friction estimate per |a|/g bin (the learned confidence).

    Parameters
    ----------
    accel_g : array_like
        |a|/g of the observable training samples [-].
    error : array_like
        Estimate minus truth at those samples [-].
    edges : array_like
        Bin edges [-].
    sigma_max : float
        Value of bins with fewer than ``min_count`` samples [-].

    Returns
    -------
    ndarray
        Sigma per bin [-], at least 0.005.
    """
    accel_g = np.asarray(accel_g, float)
    error = np.asarray(error, float)
    out = np.full(len(edges) - 1, float(sigma_max))
    idx = np.clip(np.searchsorted(edges, accel_g, side="right") - 1, 0, len(edges) - 2)
    for b in range(len(edges) - 1):
        e = error[(idx == b) & np.isfinite(error)]
        if e.size >= min_count:
            out[b] = min(max(float(np.sqrt(np.mean(e**2))), 0.005), sigma_max)
    return out
