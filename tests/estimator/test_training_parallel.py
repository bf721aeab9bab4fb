"""Module fits over several processes give the model of the sequential fit (issue 10)."""

import json

import numpy as np

from tireforce.pipeline import OnlineEstimator
from tireforce.training import fit_modules


def _modules(est):
    return {k: json.dumps(m.to_dict(), sort_keys=True) for k, m in est.model_.modules.items()}


def test_two_workers_train_the_sequential_model(trained_networks):
    est1, runs = trained_networks
    est2 = OnlineEstimator(config=est1.config).fit(runs, workers=2)
    assert list(est2.model_.modules) == list(est1.model_.modules)
    assert len(est2.model_.modules) > 2  # the force modules were fitted in the pool
    assert _modules(est2) == _modules(est1)
    a, b = est1.predict(runs[1]), est2.predict(runs[1])
    np.testing.assert_array_equal(a.select_dtypes("number"), b.select_dtypes("number"))


def test_fit_modules_keeps_job_order_and_counts_every_fit(trained_networks, fast_sofnn):
    est, _ = trained_networks
    rng = np.random.default_rng(0)
    jobs, ticks = [], []
    for k in range(3):  # different sizes: submitted largest first, returned in job order
        mod = type(est.model_.modules["mu"])(
            f"m{k}", ("a", "b"), ("y",), _learner(fast_sofnn, k), "sofnn"
        )
        X = rng.random((300 + 200 * k, 2))
        jobs.append((mod, X, np.sin(3 * X[:, :1]) + X[:, 1:] ** 2))
    out = fit_modules(jobs, workers=2, done=lambda: ticks.append(1))
    assert [m.name for m in out] == ["m0", "m1", "m2"]
    assert len(ticks) == 3
    seq = fit_modules([(_fresh(m, fast_sofnn, k), X, Y) for k, (m, X, Y) in enumerate(jobs)])
    for a, b in zip(out, seq, strict=True):
        assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())


def _learner(params, seed):
    from tireforce.sofnn import SOFNNRegressor

    return SOFNNRegressor(**{**params, "seed": seed})


def _fresh(mod, params, seed):
    return type(mod)(mod.name, mod.inputs, mod.outputs, _learner(params, seed), "sofnn")
