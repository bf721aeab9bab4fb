"""Road type as a posterior over the road classes, from the friction estimate and its sigma.

With the friction stage's posterior mu ~ N(mu_hat, sigma^2) and each road class c a band of
friction values mu ~ N(mu_c, s^2) around its prototype (``spread`` s), the probability that
the road under the car is of class c is (equal class priors)::

    p(c | mu_hat, sigma) = N(mu_hat; mu_c, sigma^2 + s^2) / sum_k N(mu_hat; mu_k, sigma^2 + s^2)   (R1)

The decision is stabilised by hysteresis: the decided class changes to another only when
that class's probability is at least ``p_enter`` for ``dwell`` seconds. While mu is not
known (sigma above ``sigma_unknown``: nothing observed yet, or too long ago) the decision
is "unknown" (index -1), never a guess.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tireforce.road.classifier import DEFAULT_ROAD_TYPES

if TYPE_CHECKING:  # the frame of `run` only
    import pandas as pd

UNKNOWN = "unknown"

# state layout: [decided, candidate, candidate_since, started]
N_POSTERIOR_STATE = 4


@dataclass(frozen=True, slots=True, kw_only=True)
class PosteriorSettings:
    """Settings of the road posterior.

    Attributes
    ----------
    spread : float
        One-sigma width of a road class's friction band [-].
    p_enter : float
        Probability a class needs to become the decision [-].
    dwell : float
        How long it must keep it [s].
    sigma_unknown : float
        Above this friction sigma the road is "unknown" [-].
    """

    spread: float = 0.06
    p_enter: float = 0.7
    dwell: float = 0.2
    sigma_unknown: float = 0.15

    def to_array(self) -> np.ndarray:
        """Parameter array of :func:`road_posterior_kernel`."""
        return np.array([self.spread, self.p_enter, self.dwell, self.sigma_unknown])

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


@njit(cache=True)
def class_probabilities(mu_hat, sigma, protos, spread, out):
    """Posterior probability of each road class (R1), written into ``out``."""
    var = sigma * sigma + spread * spread
    best = -math.inf
    for i in range(protos.shape[0]):
        out[i] = -0.5 * (mu_hat - protos[i]) ** 2 / var
        best = max(best, out[i])
    total = 0.0
    for i in range(protos.shape[0]):
        out[i] = math.exp(out[i] - best)
        total += out[i]
    for i in range(protos.shape[0]):
        out[i] /= total


@njit(cache=True)
def road_posterior_kernel(mu_hat, sigma, t, protos, prm, st, out):
    """One sample; ``out`` = [decided index (-1 unknown), p_0, ..., p_K-1].

    Parameters
    ----------
    mu_hat, sigma : float
        Friction estimate and its one-sigma [-].
    t : float
        Time [s].
    protos : ndarray
        Prototype mu of each class [-].
    prm : ndarray
        :meth:`PosteriorSettings.to_array`.
    st : ndarray, shape (4,)
        State (updated in place).
    out : ndarray, shape (1 + K,)
    """
    k = protos.shape[0]
    if st[3] == 0.0:
        st[0] = -1.0
        st[1] = -1.0
        st[2] = t
        st[3] = 1.0
    p = out[1 : 1 + k]
    if not (math.isfinite(mu_hat) and math.isfinite(sigma)):
        for i in range(k):
            p[i] = 1.0 / k
        out[0] = st[0]
        return
    class_probabilities(mu_hat, sigma, protos, prm[0], p)
    if sigma > prm[3]:
        st[0] = -1.0
        st[1] = -1.0
        out[0] = -1.0
        return
    best = 0
    for i in range(1, k):
        if p[i] > p[best]:
            best = i
    if best != int(st[0]) and p[best] >= prm[1]:
        if int(st[1]) != best:
            st[1] = best
            st[2] = t
        if t - st[2] >= prm[2]:
            st[0] = best
            st[1] = -1.0
    else:
        st[1] = -1.0
    out[0] = st[0]


class RoadPosterior:
    """Road class probabilities and a stabilised decision from mu and its sigma.

    Parameters
    ----------
    road_types : sequence of (name, prototype mu), optional
        The classes; :data:`tireforce.road.classifier.DEFAULT_ROAD_TYPES` by default.
    settings : PosteriorSettings, optional
    """

    def __init__(self, road_types=DEFAULT_ROAD_TYPES, settings: PosteriorSettings | None = None):
        self.road_types = tuple((str(n), float(m)) for n, m in road_types)
        self.settings = settings or PosteriorSettings()
        self.reset()

    @property
    def names(self) -> tuple[str, ...]:
        """Class names, in probability order."""
        return tuple(n for n, _ in self.road_types)

    def reset(self) -> None:
        """A new stream: the road is unknown."""
        self._protos = np.array([m for _, m in self.road_types])
        self._prm = self.settings.to_array()
        self._st = np.zeros(N_POSTERIOR_STATE)
        self._out = np.zeros(1 + len(self.road_types))

    def name_of(self, index: int) -> str:
        """Class name of a decided index (-1: "unknown")."""
        return UNKNOWN if index < 0 else self.road_types[index][0]

    def step(self, t: float, mu: float, sigma: float) -> tuple[str, np.ndarray]:
        """One sample: the decided road type and the class probabilities."""
        road_posterior_kernel(
            float(mu), float(sigma), float(t), self._protos, self._prm, self._st, self._out
        )
        return self.name_of(int(self._out[0])), self._out[1:].copy()

    def run(self, t, mu, sigma) -> pd.DataFrame:
        """A whole recording (resets first): ``road_type`` and ``p_<class>`` columns."""
        import pandas as pd

        self.reset()
        t = np.asarray(t, float)
        mu = np.asarray(mu, float)
        sigma = np.asarray(sigma, float)
        out = np.empty((t.size, 1 + len(self.road_types)))
        _posterior_run(mu, sigma, t, self._protos, self._prm, self._st, out)
        names = np.array([*self.names, UNKNOWN], dtype=object)
        idx = out[:, 0].astype(np.int64)
        frame = pd.DataFrame({"road_type": names[np.where(idx < 0, len(self.names), idx)]})
        for i, n in enumerate(self.names):
            frame[f"p_{n}"] = out[:, 1 + i]
        return frame

    def __repr__(self) -> str:
        return f"RoadPosterior(classes={list(self.names)})"


@njit(cache=True)
def _posterior_run(mu, sigma, t, protos, prm, st, out):
    for k in range(t.shape[0]):
        road_posterior_kernel(mu[k], sigma[k], t[k], protos, prm, st, out[k])


__all__ = [
    "UNKNOWN",
    "PosteriorSettings",
    "RoadPosterior",
    "class_probabilities",
    "road_posterior_kernel",
]
