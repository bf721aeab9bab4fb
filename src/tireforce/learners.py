"""The learner registry: name -> learner class with the SOFNN API, resolved on use.

Nothing registers itself on import: each name maps to a function that imports its class
when a model asks for it (``fit`` with ``EstimatorConfig.learner``, or loading a model
directory). A learner has ``fit``, ``predict``, ``predict_one``, optionally ``learn_one``,
``to_dict`` and ``from_dict`` (see :class:`tireforce.forces.modules.Module`).
"""

from __future__ import annotations

from collections.abc import Callable

from tireforce.errors import TireforceError


def _sofnn() -> type:
    from tireforce.sofnn import SOFNNRegressor

    return SOFNNRegressor


def _kmeans_rbf() -> type:
    # the paper's comparison method, usable as the estimator's learner
    from tireforce.baselines.kmeans_rbf import KMeansRBFRegressor

    return KMeansRBFRegressor


#: Learner name -> loader of its class.
LEARNERS: dict[str, Callable[[], type]] = {"sofnn": _sofnn, "kmeans-rbf": _kmeans_rbf}


def get_learner(name: str) -> type:
    """The learner class registered under ``name``."""
    loader = LEARNERS.get(name)
    if loader is None:
        raise TireforceError(f"unknown learner {name!r}; registered: {sorted(LEARNERS)}")
    return loader()


__all__ = ["LEARNERS", "get_learner"]
