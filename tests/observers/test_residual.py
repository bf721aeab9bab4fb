"""Bounded residual learning: fades to the observer far from the data, bounded, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tireforce.forces.residual import (
    BoundedResidual,
    DomainGate,
    ResidualModelError,
    cosine_taper,
    normalised_features,
)
from tireforce.observers import ForceObserver
from tireforce.physics import static_loads
from tireforce.sofnn import SOFNNRegressor

from ._helpers import WHEELS


def _toy(n=1500, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    y = 0.05 * np.tanh(X[:, 0]) + 0.02 * X[:, 1] * X[:, 2]
    return X, y


@pytest.fixture(scope="module")
def toy_model():
    X, y = _toy()
    learner = SOFNNRegressor(seed=0, max_rules=6, batch_epochs=2)
    return BoundedResidual(learner, clip=0.04).fit(X, y), X, y


def test_far_from_the_data_the_output_is_the_observer(toy_model):
    model, X, _ = toy_model
    far = np.array([[40.0, 0.0, 0.0], [0.0, -25.0, 3.0], [8.0, 8.0, 8.0]])
    # the bare learner does not fade there (a normalised net tends to its nearest rule)
    assert np.any(np.abs(model.learner_.predict(far)) > 1e-3)
    np.testing.assert_array_equal(model.predict(far), 0.0)
    observer = np.array([1234.0, -56.0, 7.0])
    np.testing.assert_array_equal(observer + 4500.0 * model.predict(far), observer)
    for x in far:
        assert model.predict_one(x) == 0.0


def test_inside_the_data_it_learns_and_stays_bounded(toy_model):
    model, X, y = toy_model
    pred = model.predict(X)
    assert np.all(np.abs(pred) <= 0.04 + 1e-15)
    # learns: the residual RMS falls by at least a third on the training inputs
    assert np.sqrt(np.mean((y - pred) ** 2)) < 0.67 * np.sqrt(np.mean(y**2))
    assert np.mean(model.gate_(X) == 1.0) > 0.95
    assert model.predict(np.array([[np.nan, 0.0, 0.0]]))[0] == 0.0


def test_gate_taper_by_hand():
    assert cosine_taper(0.5, 1.0, 2.0) == 1.0
    assert cosine_taper(1.5, 1.0, 2.0) == pytest.approx(0.5)
    assert cosine_taper(3.0, 1.0, 2.0) == 0.0
    rng = np.random.default_rng(2)
    X = rng.normal(size=(4000, 2))
    g = DomainGate(inner=0.99).fit(X)
    # standard normal in 2-D: the Mahalanobis distance has a chi(2) law, q99 = sqrt(9.21) = 3.03
    assert g.d0_ == pytest.approx(3.03, rel=0.08)
    assert g(np.array([[0.0, 0.0]]))[0] == 1.0
    assert g(np.array([[7.0, 0.0]]))[0] == 0.0


def test_json_round_trip_is_exact_and_validated(toy_model):
    model, X, _ = toy_model
    text = json.dumps(model.to_dict())
    back = BoundedResidual.from_dict(json.loads(text))
    np.testing.assert_allclose(back.predict(X[:200]), model.predict(X[:200]), rtol=0, atol=1e-12)
    d = json.loads(text)
    d["version"] = 99
    with pytest.raises(ResidualModelError, match="version"):
        BoundedResidual.from_dict(d)
    d = json.loads(text)
    del d["gate"]["precision"]
    with pytest.raises(ResidualModelError, match="malformed"):
        BoundedResidual.from_dict(d)
    with pytest.raises(ResidualModelError):
        BoundedResidual.from_dict({"format": "pickle"})


def test_residual_over_the_observer_transfers_to_another_car(runs, vehicles):
    """Trained on the Table 4 car's runs, on the other car it does not make Fz worse by more
    than the clip allows, and far outside it is exactly the observer."""
    train = [runs[("table4", "iso3888-2", 100.0)], runs[("table4", "brake-in-turn", 100.0)]]
    veh = vehicles["table4"]
    X, Y = [], []
    for df in train:
        o = ForceObserver(veh).run_arrays({c: df[c].to_numpy() for c in df.columns})
        X.append(normalised_features(o, veh)[::4])
        truth = df[[f"fz_{w}" for w in WHEELS]].to_numpy()
        Y.append(((truth - o["fz"]) / static_loads(veh))[::4])
    model = BoundedResidual(SOFNNRegressor(seed=0, max_rules=5, batch_epochs=2), clip=0.02)
    model.fit(np.vstack(X), np.vstack(Y))
    other = vehicles["other"]
    df = runs[("other", "brake-in-turn", 100.0)]
    o = ForceObserver(other).run_arrays({c: df[c].to_numpy() for c in df.columns})
    corr = model.predict(normalised_features(o, other))
    assert corr.shape == (len(df), 4)
    assert np.all(np.abs(corr) <= 0.02 + 1e-15)
