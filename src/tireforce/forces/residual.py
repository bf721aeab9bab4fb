"""Bounded residual learning over a physics observer: the estimate is the physics far from data.

A learner of the SOFNN API (``fit(X, y)``, ``predict(X)``, ``predict_one(x)``, ``to_dict()``,
``from_dict()``; :class:`tireforce.sofnn.SOFNNRegressor` by default) learns the residual
truth - observer of one force channel (or several), on inputs normalised so that they mean the
same on another car (:func:`normalised_features`: forces by the static wheel load, accelerations
by g, angles and slips as they are). Its output is then

    correction = gate(x) * clip(learner(x), -c, c)        (normalised units)
    estimate   = observer + F_z,static * correction       [N]

* clip: the learned correction never exceeds c (``clip``) static wheel loads, whatever the
  learner does (a normalised fuzzy net tends to its nearest rule's weight far from the data,
  issue 12);
* gate: a domain gate fitted on the training inputs, 1 inside and 0 outside, with a smooth
  cosine taper on the Mahalanobis distance d of the input to the training inputs' mean and
  covariance (from the ``inner`` to the ``outer`` quantile of the training distances, the
  outer edge ``outer_factor`` times that quantile) and on the excess over each feature's
  training range (tapering to 0 at ``range_margin`` range widths outside it).

So far from the training domain the estimate equals the observer exactly. The whole corrector
is JSON-serialisable (:meth:`to_dict` / :meth:`from_dict`, versioned, validated on load; no
pickle).
"""

from __future__ import annotations

import math

import numpy as np

from tireforce.errors import TireforceError
from tireforce.params.vehicle import GRAVITY
from tireforce.physics import static_loads
from tireforce.sofnn import SOFNNNetwork

FORMAT = "tireforce.residual"
FORMAT_VERSION = 1
#: Learners a stored corrector may name (no arbitrary classes on load) -> the class that
#: restores it (a SOFNN runs as the network alone: no scikit-learn to estimate).
LEARNERS = {"SOFNNRegressor": SOFNNNetwork}


class ResidualModelError(TireforceError, ValueError):
    """A stored residual corrector is malformed or of an unknown version."""


def normalised_features(obs: dict, vehicle) -> np.ndarray:
    """Car-independent inputs of the residual learners from the observers' outputs.

    Columns: a_x / g, a_y / g, r' l / g (yaw acceleration as an acceleration), then per wheel
    Fx / Fz0, Fy / Fz0, Fz / Fz0 (Fz0 the static wheel load), then the roll and pitch angles
    [rad].

    Parameters
    ----------
    obs : dict
        :meth:`tireforce.observers.ForceObserver.run_arrays` output.
    vehicle : VehicleParams

    Returns
    -------
    ndarray, shape (n, 17)
    """
    fz0 = static_loads(vehicle)
    cols = [
        np.asarray(obs["ax"]) / GRAVITY,
        np.asarray(obs["ay"]) / GRAVITY,
        np.asarray(obs["yaw_acceleration"]) * vehicle.wheelbase / GRAVITY,
    ]
    for d in ("fx", "fy", "fz"):
        cols.extend((np.asarray(obs[d]) / fz0).T)
    cols.extend([np.asarray(obs["roll"]), np.asarray(obs["pitch"])])
    return np.column_stack(cols)


def cosine_taper(x, x0, x1):
    """1 for x <= x0, 0 for x >= x1, (1 + cos(pi (x - x0)/(x1 - x0))) / 2 between."""
    x = np.asarray(x, float)
    z = np.clip((x - x0) / (x1 - x0), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * z))


class DomainGate:
    """1 inside the training inputs, 0 far outside (module docstring).

    Parameters
    ----------
    inner : float
        Quantile of the training Mahalanobis distances where the taper starts [-].
    outer_factor : float
        The taper ends at ``outer_factor`` times the ``inner`` distance [-].
    range_margin : float
        Per-feature taper width outside the training range [range widths].
    ridge : float
        Added to the covariance diagonal, relative to each feature's variance [-].
    """

    def __init__(self, inner=0.99, outer_factor=2.0, range_margin=0.25, ridge=1e-3):
        self.inner = inner
        self.outer_factor = outer_factor
        self.range_margin = range_margin
        self.ridge = ridge

    def fit(self, X):
        """Fit mean, covariance, distance quantile and ranges on training inputs (n, k)."""
        X = np.asarray(X, float)
        if X.ndim != 2 or X.shape[0] < X.shape[1] + 2:
            raise ValueError("DomainGate.fit needs a 2-D array with more rows than columns")
        if not np.all(np.isfinite(X)):
            raise ValueError("DomainGate.fit: training inputs must be finite")
        self.mean_ = X.mean(axis=0)
        cov = np.cov(X, rowvar=False).reshape(X.shape[1], X.shape[1])
        var = np.maximum(np.diag(cov), 1e-12)
        self.precision_ = np.linalg.inv(cov + np.diag(self.ridge * var))
        self.d0_ = float(np.quantile(self._distance(X), self.inner))
        self.lo_ = X.min(axis=0)
        self.hi_ = X.max(axis=0)
        return self

    def _distance(self, X):
        D = np.asarray(X, float) - self.mean_
        return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", D, self.precision_, D), 0.0))

    def __call__(self, X) -> np.ndarray:
        """Gate value in [0, 1] per row; 0 for a row with a non-finite input."""
        X = np.atleast_2d(np.asarray(X, float))
        ok = np.all(np.isfinite(X), axis=1)
        Xs = np.where(np.isfinite(X), X, self.mean_)
        g = cosine_taper(self._distance(Xs), self.d0_, self.outer_factor * self.d0_)
        width = np.maximum(self.hi_ - self.lo_, 1e-9)
        excess = np.maximum(np.maximum(self.lo_ - Xs, Xs - self.hi_), 0.0) / width
        g = g * np.prod(cosine_taper(excess, 0.0, self.range_margin), axis=1)
        return np.where(ok, g, 0.0)

    def to_dict(self) -> dict:
        """Plain JSON data."""
        return {
            "inner": self.inner,
            "outer_factor": self.outer_factor,
            "range_margin": self.range_margin,
            "ridge": self.ridge,
            "mean": self.mean_.tolist(),
            "precision": self.precision_.tolist(),
            "d0": self.d0_,
            "lo": self.lo_.tolist(),
            "hi": self.hi_.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> DomainGate:
        """Inverse of :meth:`to_dict` (validated)."""
        g = cls(d["inner"], d["outer_factor"], d["range_margin"], d["ridge"])
        g.mean_ = np.asarray(d["mean"], float)
        k = g.mean_.size
        g.precision_ = np.asarray(d["precision"], float).reshape(k, k)
        g.d0_ = float(d["d0"])
        g.lo_ = np.asarray(d["lo"], float).reshape(k)
        g.hi_ = np.asarray(d["hi"], float).reshape(k)
        if not (math.isfinite(g.d0_) and g.d0_ > 0):
            raise ResidualModelError("domain gate: d0 must be positive and finite")
        return g


class BoundedResidual:
    """Gated, clipped residual learner over an observer (module docstring).

    Parameters
    ----------
    learner : estimator of the SOFNN API, optional
        Unfitted learner (cloned parameters are not needed: it is fitted in place);
        ``SOFNNRegressor(seed=0)`` by default.
    clip : float
        Largest correction [static wheel loads].
    gate : DomainGate, optional
        Unfitted gate; ``DomainGate()`` by default.
    """

    def __init__(self, learner=None, clip: float = 0.1, gate: DomainGate | None = None):
        self.learner = learner
        self.clip = clip
        self.gate = gate

    def fit(self, X, residual):
        """Fit the gate and the learner.

        Parameters
        ----------
        X : array_like, shape (n, k)
            Normalised inputs (:func:`normalised_features`).
        residual : array_like, shape (n,) or (n, m)
            (truth - observer) / static wheel load [-].
        """
        if not self.clip > 0:
            raise ValueError("clip must be positive [static wheel loads]")
        X = np.asarray(X, float)
        y = np.asarray(residual, float)
        ok = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(y.reshape(len(y), -1)), axis=1)
        if self.learner is None:
            from tireforce.sofnn import SOFNNRegressor  # scikit-learn: training only

            self.learner_ = SOFNNRegressor(seed=0)
        else:
            self.learner_ = self.learner
        self.gate_ = self.gate if self.gate is not None else DomainGate()
        self.gate_.fit(X[ok])
        self.learner_.fit(X[ok], y[ok])
        self.n_outputs_ = 1 if y.ndim == 1 else y.shape[1]
        return self

    def predict(self, X) -> np.ndarray:
        """Gated, clipped correction [static wheel loads], shape (n,) or (n, m); 0 for NaN rows."""
        X = np.atleast_2d(np.asarray(X, float))
        g = self.gate_(X)
        Xs = np.where(np.isfinite(X), X, self.gate_.mean_)
        raw = np.asarray(self.learner_.predict(Xs), float)
        raw = np.where(np.isfinite(raw), raw, 0.0)
        corr = np.clip(raw, -self.clip, self.clip)
        return corr * (g if corr.ndim == 1 else g[:, None])

    def predict_rows(self, X) -> np.ndarray:
        """As :meth:`predict`, every row through the learner's per-sample kernel where it has
        one (``predict_rows``), so a recording gives the numbers of :meth:`predict_one`."""
        X = np.atleast_2d(np.asarray(X, float))
        if len(X) == 0:
            return np.zeros((0,) if self.n_outputs_ == 1 else (0, self.n_outputs_))
        g = self.gate_(X)
        Xs = np.where(np.isfinite(X), X, self.gate_.mean_)
        rows = getattr(self.learner_, "predict_rows", self.learner_.predict)
        raw = np.asarray(rows(Xs), float).reshape(len(X), -1)
        if self.n_outputs_ == 1:
            raw = raw[:, 0]
        raw = np.where(np.isfinite(raw), raw, 0.0)
        corr = np.clip(raw, -self.clip, self.clip)
        return corr * (g if corr.ndim == 1 else g[:, None])

    def predict_one(self, x) -> np.ndarray | float:
        """One sample through the learner's ``predict_one`` (the streaming path)."""
        x = np.asarray(x, float)
        g = float(self.gate_(x[None, :])[0])
        if g == 0.0:
            return 0.0 if self.n_outputs_ == 1 else np.zeros(self.n_outputs_)
        xs = np.where(np.isfinite(x), x, self.gate_.mean_)
        raw = np.asarray(self.learner_.predict_one(xs), float)
        raw = np.where(np.isfinite(raw), raw, 0.0)
        out = g * np.clip(raw, -self.clip, self.clip)
        return float(out) if out.ndim == 0 or out.size == 1 and self.n_outputs_ == 1 else out

    def to_dict(self) -> dict:
        """JSON data: format, version, clip, gate and the learner's own ``to_dict``."""
        # a SOFNNRegressor and the SOFNNNetwork restored from it share one saved form
        sofnn = isinstance(self.learner_, SOFNNNetwork)
        name = "SOFNNRegressor" if sofnn else type(self.learner_).__name__
        if name not in LEARNERS:
            raise ResidualModelError(f"learner {name!r} cannot be stored (known: {list(LEARNERS)})")
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "clip": float(self.clip),
            "n_outputs": int(self.n_outputs_),
            "gate": self.gate_.to_dict(),
            "learner": {"class": name, "state": self.learner_.to_dict()},
        }

    @classmethod
    def from_dict(cls, d: dict) -> BoundedResidual:
        """Inverse of :meth:`to_dict`; raises :class:`ResidualModelError` on bad data."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ResidualModelError(f"not a {FORMAT} model")
        if d.get("version") != FORMAT_VERSION:
            raise ResidualModelError(
                f"residual model version {d.get('version')!r} (this tireforce reads "
                f"{FORMAT_VERSION})"
            )
        try:
            learner_cls = LEARNERS[d["learner"]["class"]]
            obj = cls(clip=float(d["clip"]))
            obj.gate_ = DomainGate.from_dict(d["gate"])
            obj.learner_ = learner_cls.from_dict(d["learner"]["state"])
            obj.n_outputs_ = int(d["n_outputs"])
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, ResidualModelError):
                raise
            raise ResidualModelError(f"malformed residual model: {exc!r}") from None
        if not obj.clip > 0:
            raise ResidualModelError("clip must be positive")
        return obj


__all__ = [
    "BoundedResidual",
    "DomainGate",
    "ResidualModelError",
    "cosine_taper",
    "normalised_features",
]
