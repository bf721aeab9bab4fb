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


def _sofnn_network() -> type:
    # a saved SOFNN runs as the network alone: no scikit-learn or SciPy to estimate
    from tireforce.sofnn import SOFNNNetwork

    return SOFNNNetwork


def _kmeans_rbf() -> type:
    # the paper's comparison method, usable as the estimator's learner
    from tireforce.baselines.kmeans_rbf import KMeansRBFRegressor

    return KMeansRBFRegressor


#: Learner name -> loader of its class.
LEARNERS: dict[str, Callable[[], type]] = {"sofnn": _sofnn, "kmeans-rbf": _kmeans_rbf}
#: Learner name -> loader of the class that restores a saved learner (``from_dict``), where
#: it is not the training class: the same numbers and online API, lighter imports.
RESTORERS: dict[str, Callable[[], type]] = {"sofnn": _sofnn_network}


def get_learner(name: str, *, restore: bool = False) -> type:
    """The learner class registered under ``name`` (``restore``: the class that restores a
    saved one, see :data:`RESTORERS`)."""
    loader = (RESTORERS.get(name) if restore else None) or LEARNERS.get(name)
    if loader is None:
        raise TireforceError(f"unknown learner {name!r}; registered: {sorted(LEARNERS)}")
    return loader()


__all__ = ["LEARNERS", "RESTORERS", "get_learner"]
