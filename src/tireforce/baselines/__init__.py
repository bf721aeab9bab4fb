"""Comparison methods run on the same data, splits and metrics as tireforce.

* :class:`KMeansRBFRegressor`: the paper's K-means-RBF (Tables 8-10), a learner that plugs into
  the estimator (registry name ``"kmeans-rbf"`` in :mod:`tireforce.learners`), so the baseline has the same features, modules
  and splits as LM-MMSOFNN.
* Physics observers (:mod:`tireforce.baselines.physics`): ``PhysObs`` and ``DugoffObserver``
  (stand-ins for the paper's reference [25], which could not be identified) and ``PurePhysics``.
"""

from __future__ import annotations

from tireforce.baselines.kmeans_rbf import KMeansRBFRegressor, moody_darken_widths

_PHYSICS = ("PhysObs", "DugoffObserver", "PurePhysics", "PHYSICS_BASELINES")


def __getattr__(name: str):
    # the physics baselines need the estimator's Conditioner; import them on first use
    if name in _PHYSICS:
        from tireforce.baselines import physics

        return getattr(physics, name)
    raise AttributeError(f"module 'tireforce.baselines' has no attribute {name!r}")


__all__ = [
    "KMeansRBFRegressor",
    "moody_darken_widths",
    *_PHYSICS,
]
