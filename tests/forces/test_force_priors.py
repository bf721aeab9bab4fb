"""The Eq. (16) prior of the vertical-force modules (residual learning)."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.errors import ModelFileError
from tireforce.forces.modules import Module
from tireforce.forces.priors import LoadTransferPrior, make_prior, prior_from_dict
from tireforce.physics import vertical_loads
from tireforce.sofnn import SOFNNRegressor

INPUTS = ("delta_mean", "yaw_rate", "u", "ax", "ay", "mu")


def _data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    X = np.column_stack(
        [
            rng.normal(0, 0.05, n),
            rng.normal(0, 0.2, n),
            rng.uniform(10, 30, n),
            rng.normal(0, 2, n),
            rng.normal(0, 4, n),
            np.full(n, 0.85),
        ]
    )
    return X


def test_prior_is_eq16(vehicle):
    X = _data()
    prior = LoadTransferPrior(INPUTS, vehicle)
    np.testing.assert_allclose(
        prior.batch(X), vertical_loads(X[:, 3], X[:, 4], vehicle), rtol=1e-12
    )
    np.testing.assert_allclose(prior.one(X[7]), vertical_loads(X[7, 3], X[7, 4], vehicle))


def test_make_prior_only_for_fz(vehicle):
    assert make_prior("none", "fz", INPUTS, vehicle) is None
    assert make_prior("physics", "fx", INPUTS, vehicle) is None
    assert make_prior("physics", "fy", INPUTS, vehicle) is None
    assert isinstance(make_prior("physics", "fz", INPUTS, vehicle), LoadTransferPrior)
    with pytest.raises(ValueError, match="force prior must be one of"):
        make_prior("magic", "fz", INPUTS, vehicle)
    with pytest.raises(ValueError, match="needs the module input 'ay'"):
        LoadTransferPrior(("ax", "u"), vehicle)


def test_module_learns_the_residual(vehicle):
    X = _data()
    eq16 = vertical_loads(X[:, 3], X[:, 4], vehicle)
    Y = eq16 + 50.0 * np.tanh(X[:, 1:2] * 5)  # a residual Eq. 16 does not know
    prior = make_prior("physics", "fz", INPUTS, vehicle)
    mod = Module(
        "dry/fz",
        INPUTS,
        ("fz_fl", "fz_fr", "fz_rl", "fz_rr"),
        SOFNNRegressor(n_rules_init=4, max_rules=4, structure="fixed", batch_epochs=5, seed=0),
        "sofnn",
        road="dry",
        prior=prior,
    ).fit(X, Y)
    pred = mod.predict(X)
    # the learner saw only the residual: its own output is small against the loads
    raw = mod.learner.predict(X)
    assert np.abs(raw).max() < 200.0
    np.testing.assert_allclose(pred, raw + eq16)
    for k in (0, 13, 599):
        np.testing.assert_allclose(mod.predict_one(X[k]), pred[k], rtol=1e-12, atol=1e-9)
    assert np.sqrt(np.mean((pred - Y) ** 2)) < 25.0


def test_module_round_trip_keeps_the_prior(vehicle):

    X = _data(300)
    Y = vertical_loads(X[:, 3], X[:, 4], vehicle)
    mod = Module(
        "dry/fz",
        INPUTS,
        ("a", "b", "c", "d"),
        SOFNNRegressor(n_rules_init=2, max_rules=2, structure="fixed", seed=0),
        "sofnn",
        prior=make_prior("physics", "fz", INPUTS, vehicle),
    ).fit(X, Y)
    back = Module.from_dict(mod.to_dict())
    assert isinstance(back.prior, LoadTransferPrior)
    np.testing.assert_array_equal(back.predict(X), mod.predict(X))


def test_bad_prior_description():
    assert prior_from_dict(None, INPUTS) is None
    with pytest.raises(ModelFileError, match="unknown force prior"):
        prior_from_dict({"kind": "magic"}, INPUTS)
    with pytest.raises(ModelFileError, match="invalid force prior"):
        prior_from_dict({"kind": "physics", "vehicle": {"mass": 1.0}}, INPUTS)
