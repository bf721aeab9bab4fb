"""A trained module: a learner plus the names of its inputs and outputs.

The learner is any regressor with the SOFNN API (``fit``, ``predict``, ``predict_one``,
optional ``learn_one``, ``to_dict``, ``from_dict``, ``n_rules_``); it is created and
restored through the learner registry (:mod:`tireforce.learners`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numba.extending import overload

from tireforce.errors import ModelFileError, TireforceError
from tireforce.forces.priors import prior_from_dict
from tireforce.learners import get_learner
from tireforce.sofnn import predict_one_into, predict_one_linear_into


class Module:
    """One estimator module (mu, or Fx/Fy/Fz of one road type).

    Parameters
    ----------
    name : str
        E.g. ``"mu"`` or ``"dry_asphalt/fx"``.
    inputs, outputs : sequence of str
        Feature and output names.
    learner : object
        A fitted (or to-be-fitted) regressor.
    learner_name : str
        Its key in the learner registry.
    road : str, optional
        Road type of a force module.
    prior : LoadTransferPrior, optional
        Physics prior (:mod:`tireforce.forces.priors`): the learner is trained on the
        residual over it and the module outputs prior + learner.
    """

    def __init__(self, name, inputs, outputs, learner, learner_name, road=None, prior=None):
        self.name = str(name)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.learner = learner
        self.learner_name = str(learner_name)
        self.road = road
        self.prior = prior
        self._predict_one = learner.predict_one

    def fit(self, X: np.ndarray, Y: np.ndarray) -> Module:
        """Fit the learner on inputs ``X`` (n, d) and targets ``Y`` (n, m), in time order."""
        X = np.asarray(X, float)
        Y = np.asarray(Y, float)
        if self.prior is not None:
            Y = Y - self.prior.batch(X)
        self.learner.fit(X, Y)
        self._predict_one = self.learner.predict_one
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Batch prediction, shape (n, m): the learner's per-sample code over the rows
        (``predict_rows``) where it has one, else its ``predict``."""
        X = np.asarray(X, float)
        rows = getattr(self.learner, "predict_rows", None)
        y = rows(X) if rows is not None else self.learner.predict(X)
        y = np.asarray(y, float).reshape(len(X), -1)
        if self.prior is not None:
            y = y + self.prior.batch(X)
        return y

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """One sample, shape (m,)."""
        y = self._predict_one(x)
        y = y if type(y) is np.ndarray else np.atleast_1d(y)
        if self.prior is not None:
            y = y + self.prior.one(x)
        return y

    @property
    def can_learn(self) -> bool:
        """Whether the learner supports online updates (``learn_one``)."""
        return callable(getattr(self.learner, "learn_one", None))

    def learn_one(self, x: np.ndarray, y: np.ndarray) -> None:
        """One online learning step (sliding window, growth and pruning in the learner)."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        if self.prior is not None:
            y = y - self.prior.one(x)
        self.learner.learn_one(x, y)

    @property
    def n_rules(self) -> int | None:
        """Rule count of the learner, when it has one."""
        n = getattr(self.learner, "n_rules_", None)
        return int(n) if n is not None else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description including the learner's own dict."""
        return {
            "name": self.name,
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "learner": self.learner_name,
            "road": self.road,
            "prior": None if self.prior is None else self.prior.to_dict(),
            "model": self.learner.to_dict(),
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], learners: Mapping[str, type] | None = None
    ) -> Module:
        """Restore a module; ``learners`` maps learner names to classes (default: the
        registry of :mod:`tireforce.learners`)."""
        try:
            kind = data["learner"]
            try:
                cls_ = learners[kind] if learners is not None else get_learner(kind, restore=True)
            except (KeyError, TireforceError):
                raise ModelFileError(
                    f"module {data.get('name')!r} needs learner {kind!r}, which is not registered"
                ) from None
            learner = cls_.from_dict(data["model"])
            prior = prior_from_dict(data.get("prior"), data["inputs"])
            return cls(
                data["name"],
                data["inputs"],
                data["outputs"],
                learner,
                kind,
                data.get("road"),
                prior=prior,
            )
        except KeyError as exc:
            raise ModelFileError(f"module description lacks {exc}") from None

    def __repr__(self) -> str:
        return (
            f"Module({self.name!r}, n_in={len(self.inputs)}, n_out={len(self.outputs)}, "
            f"learner={self.learner_name!r}, rules={self.n_rules})"
        )


def module_predict_into(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized,
                        xs, h, out):  # fmt: skip
    """A SOFNN module's per-sample kernel (constant or linear consequents, by the rank of
    ``weights``): the compiled form of its ``predict_one`` into ``out``; called from Python
    it runs the same compiled kernel."""
    kernel = predict_one_linear_into if weights.ndim == 3 else predict_one_into
    kernel(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized, xs, h, out)


@overload(module_predict_into, jit_options={"cache": True})
def _module_predict_into(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized,
                         xs, h, out):  # fmt: skip
    kernel = predict_one_linear_into if weights.ndim == 3 else predict_one_into

    def impl(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized, xs, h, out):
        kernel(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized, xs, h, out)

    return impl
