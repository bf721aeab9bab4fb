"""The Dugoff baseline on the estimated mu: the stand-in for [25] given the estimator's friction.

A Dugoff observer with a fixed mu of 0.85 on ice is a straw man (issue 11). This baseline runs
:class:`tireforce.baselines.physics.DugoffObserver` with, at every sample, the mu that a friction
source (the estimator under test, through its public ``predict`` / ``step``) reports for that
sample. Both run causally, so the baseline stays online; it reports the source's mu, its
observability flag and road type beside its own Dugoff forces.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
import pandas as pd

from tireforce.baselines.physics import DugoffObserver
from tireforce.types import Estimate


class DugoffOnEstimatedMu(DugoffObserver):
    """Dugoff forces (S27-S28) on the slips of the conditioned state, mu from a friction source.

    Parameters
    ----------
    source : estimator
        Object with ``predict(df)`` (columns ``mu``, ``mu_observable``, ``road_type``) and
        ``step(sample) -> Estimate``; typically the :class:`tireforce.pipeline.OnlineEstimator`
        under test.
    vehicle : VehicleParams, optional
    conditioning : {"default", "paper"}, optional
    """

    name = "dugoff-mu"
    label = "stand-in for [25]: Dugoff tire model on estimated slips and the estimated mu"

    def __init__(self, source, vehicle=None, conditioning: str = "default") -> None:
        self.source = source
        super().__init__(vehicle, conditioning)

    def predict(self, df: pd.DataFrame) -> pd.DataFrame:
        """Estimate a whole recording (the source first, then Dugoff on its mu)."""
        friction = self.source.predict(df)
        mu = friction["mu"].to_numpy(dtype=float)
        self.mu = mu[:, None]
        try:
            out = super().predict(df)
        finally:
            self.mu = float(np.nanmedian(mu)) if np.isfinite(mu).any() else 0.85
        out["mu"] = mu
        out["mu_observable"] = friction["mu_observable"].to_numpy(dtype=bool)
        out["road_type"] = friction["road_type"].astype(str).to_numpy()
        return out

    def reset(self) -> None:
        """Start a new stream (this observer and its friction source)."""
        super().reset()
        if hasattr(self.source, "reset"):
            self.source.reset()

    def step(self, sample: Mapping[str, float]) -> Estimate:
        """Estimate one sample: the source's mu, then Dugoff with it."""
        friction = self.source.step(sample)
        self.mu = float(friction.mu)
        est = super().step(sample)
        return dataclasses.replace(
            est,
            mu=friction.mu,
            mu_sigma=friction.mu_sigma,
            mu_observable=friction.mu_observable,
            road_type=friction.road_type,
        )


__all__ = ["DugoffOnEstimatedMu"]
