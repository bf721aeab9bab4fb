"""mu scores over observable samples, and the Dugoff baseline on the estimated mu."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tireforce.baselines.dugoff_mu import DugoffOnEstimatedMu
from tireforce.baselines.physics import DugoffObserver
from tireforce.contract import sensor_view
from tireforce.metrics import friction_scores
from tireforce.types import Estimate


def test_friction_scores_by_hand():
    truth = pd.DataFrame({"mu": [0.85, 0.85, 0.25, 0.25]})
    est = pd.DataFrame(
        {
            "mu": [0.80, 0.40, 0.30, 0.85],
            "mu_observable": [True, False, True, False],
            "road_type": ["dry_asphalt", "gravel", "ice", "dry_asphalt"],
        }
    )
    s = friction_scores(truth, est)
    assert s["mu_mae"] == pytest.approx((0.05 + 0.45 + 0.05 + 0.60) / 4)
    assert s["mu_mae_observable"] == pytest.approx((0.05 + 0.05) / 2)
    assert s["observable_share"] == pytest.approx(0.5)
    assert s["road_type_accuracy"] == pytest.approx(0.5)
    assert s["road_type_accuracy_observable"] == pytest.approx(1.0)
    s = friction_scores(truth, est.drop(columns="mu_observable"))
    assert s["mu_mae_observable"] is None and s["observable_share"] == 0.0


class ConstantMu:
    """A friction source that always reports one mu (stands in for the estimator)."""

    def __init__(self, mu):
        self.mu = mu

    def predict(self, df):
        n = len(df)
        return pd.DataFrame(
            {"mu": np.full(n, self.mu), "mu_observable": np.ones(n, bool), "road_type": ["ice"] * n}
        )

    def reset(self):
        pass

    def step(self, sample):
        z = np.zeros(4)
        return Estimate(t=0.0, mu=self.mu, mu_sigma=0.1, mu_observable=True, road_type="ice",
                        fx=z, fy=z, fz=z, ltr=0.0, flags=0)  # fmt: skip


def test_dugoff_on_estimated_mu_equals_dugoff_at_that_mu(paper_mu_jump_df):
    df = paper_mu_jump_df.iloc[:600]
    sensors = df[sensor_view(df.columns)]
    fixed = DugoffObserver(mu=0.25).predict(sensors)
    on_mu = DugoffOnEstimatedMu(ConstantMu(0.25)).predict(sensors)
    for c in ("fx_fl", "fy_rr", "fz_fr"):
        np.testing.assert_allclose(on_mu[c], fixed[c], rtol=1e-12, atol=1e-9)
    assert (on_mu["mu"] == 0.25).all() and on_mu["mu_observable"].all()
    # online: stepping the rows equals the batch
    obs = DugoffOnEstimatedMu(ConstantMu(0.25))
    rows = [obs.step(r) for r in sensors.iloc[:50].to_dict("records")]
    np.testing.assert_allclose([e.fy[0] for e in rows], on_mu["fy_fl"].iloc[:50], atol=1e-9)


@pytest.fixture(scope="module")
def paper_mu_jump_df():
    from tireforce.simulator import simulate

    return simulate("paper-mu-jump", seed=0, duration=8.0).data
