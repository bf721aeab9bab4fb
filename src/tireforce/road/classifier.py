"""Road-type classifier: nearest prototype with hysteresis and dwell (design note S26, §8.2).

    r_hat = argmin_r |mu_r - mu_hat|        (paper: "the smaller one was the road type")

Stabilised as the design note recommends, so the decision does not chatter:

* **hysteresis**: switch from the current road c to the nearest road n only when mu_hat is
  past their midpoint by ``hysteresis``, i.e. |mu_hat - mu_c| - |mu_hat - mu_n| > 2 h;
* **dwell**: the candidate must stay the same for ``dwell`` seconds;
* **hold**: no decision while mu is unobservable (the previous type is kept);
* **cross-fade**: after a switch the pipeline blends the force outputs of the old and the
  new road over ``fade`` seconds (weight of the new road in ``out[2]``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

#: The paper's road types (Section 3.5): name and prototype friction coefficient.
DEFAULT_ROAD_TYPES: tuple[tuple[str, float], ...] = (
    ("dry_asphalt", 0.85),
    ("gravel", 0.6),
    ("ice", 0.25),
)

# state layout: [current, candidate, candidate_since, switch_time, previous, initialised]
N_ROAD_STATE = 6


@dataclass(frozen=True, slots=True, kw_only=True)
class RoadSettings:
    """Stabilisation of the classifier.

    Attributes
    ----------
    hysteresis : float
        Margin past the midpoint between two prototypes [-].
    dwell : float
        Time a new candidate must persist [s].
    fade : float
        Cross-fade time of the force outputs after a switch [s].
    """

    hysteresis: float = 0.03
    dwell: float = 0.2
    fade: float = 0.1

    def to_array(self) -> np.ndarray:
        """Parameter array of :func:`road_kernel`."""
        return np.array([self.hysteresis, self.dwell, self.fade])

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


def nearest_road(mu, prototypes) -> np.ndarray:
    """Index of the nearest prototype for each mu (S26), ties to the first.

    Parameters
    ----------
    mu : array_like
        Friction values [-].
    prototypes : array_like
        Prototype friction coefficient of each road type [-].
    """
    mu = np.asarray(mu, float)
    p = np.ascontiguousarray(prototypes, float)
    flat = np.ascontiguousarray(mu.ravel())
    out = np.empty(flat.shape, np.int64)
    _nearest_rows(flat, p, out)
    return out.reshape(mu.shape)


def decision_intervals(prototypes) -> tuple[np.ndarray, np.ndarray]:
    """Interval of mu each road type is nearest for: between the midpoints to its neighbours.

    Returns
    -------
    lo, hi : ndarray
        Per road type (configuration order) [-]; -inf / inf at the ends.
    """
    p = np.asarray(prototypes, float)
    order = np.argsort(p)
    sp = p[order]
    mids = (sp[1:] + sp[:-1]) / 2
    lo = np.empty(len(sp))
    hi = np.empty(len(sp))
    lo[order] = np.r_[-np.inf, mids]
    hi[order] = np.r_[mids, np.inf]
    return lo, hi


@njit(cache=True)
def _nearest_rows(mu, protos, out):
    for i in range(mu.shape[0]):
        out[i] = _nearest(mu[i], protos)


@njit(cache=True)
def _nearest(mu, protos):
    best = 0
    d = abs(mu - protos[0])
    for i in range(1, protos.shape[0]):
        di = abs(mu - protos[i])
        if di < d:
            d = di
            best = i
    return best


@njit(cache=True)
def road_kernel(mu_hat, observable, t, protos, prm, st, out):
    """One decision; ``out`` = [current, previous, weight of current in the cross-fade].

    Parameters
    ----------
    mu_hat : float
        Friction estimate [-].
    observable : bool
        Whether mu was observable at this sample.
    t : float
        Time [s].
    protos : ndarray
        Prototype mu of each road type [-].
    prm : ndarray
        [hysteresis, dwell, fade].
    st : ndarray, shape (6,)
        State (updated in place).
    out : ndarray, shape (3,)
    """
    hyst = prm[0]
    dwell = prm[1]
    fade = prm[2]
    if st[5] == 0.0:
        st[0] = _nearest(mu_hat, protos)
        st[1] = -1.0
        st[2] = t
        st[3] = -1e300
        st[4] = st[0]
        st[5] = 1.0
    cur = int(st[0])
    if observable:
        near = _nearest(mu_hat, protos)
        if near != cur and abs(mu_hat - protos[cur]) - abs(mu_hat - protos[near]) > 2.0 * hyst:
            if int(st[1]) != near:
                st[1] = near
                st[2] = t
            if t - st[2] >= dwell - 1e-9:
                st[4] = cur
                st[0] = near
                st[3] = t
                st[1] = -1.0
        else:
            st[1] = -1.0
    else:
        st[1] = -1.0
    w = 1.0
    if fade > 0.0:
        w = (t - st[3]) / fade
        if w > 1.0:
            w = 1.0
        if w < 0.0:
            w = 0.0
    out[0] = st[0]
    out[1] = st[4]
    out[2] = w
