"""The networks-mode stages' compiled steps (the force, friction, road and check stages as
kernel calls in the chain) give the numbers of their Python steps (the modules'
``predict_one``) and of their batch ``run``, sample by sample, through road switches and
cross-fades, and after an online update of the modules."""

from __future__ import annotations

import numpy as np
import pytest

from tireforce.assembly import run_recording, step_recording
from tireforce.forces.stage import ForceStage, compiled_bank
from tireforce.pipeline import OnlineEstimator


def _force_stage(est) -> ForceStage:
    return next(st for st in est.stages_ if st.name == "forces")


def test_compiled_step_equals_python_step_and_run(trained_networks, toy):
    est, _ = trained_networks
    stage = _force_stage(est)
    assert compiled_bank(stage.bank) is not None  # the SOFNN bank has a compiled form
    df = toy(400, seed=23)
    S = run_recording(est.stages_, df)
    s = {k: np.array(v[0]) for k, v in S.items()}
    call = stage.step_call(s)
    n_roads = stage.bank.n_roads
    rng = np.random.default_rng(5)
    for i in range(len(df)):
        s["base"][:] = S["base"][i]
        s["friction"][:] = S["friction"][i]
        # every road pair and weight, not only the recording's decisions
        s["road"][:] = [rng.integers(n_roads), rng.integers(n_roads), rng.choice([1.0, 0.3])]
        call()
        got = [s[d].copy() for d in ("fx", "fy", "fz")]
        stage.step(s)
        for d, g in zip(("fx", "fy", "fz"), got, strict=True):
            np.testing.assert_array_equal(g, s[d])
    # the recording's own road decisions: the batch run's forces
    for i in range(len(df)):
        for f in ("base", "friction", "road"):
            s[f][:] = S[f][i]
        call()
        for d in ("fx", "fy", "fz"):
            np.testing.assert_allclose(s[d], S[d][i], rtol=0, atol=1e-9)


def test_chained_step_after_online_learning_equals_python_step(trained_networks, toy):
    est0, runs = trained_networks
    est = OnlineEstimator(config=est0.config).fit(runs)
    df = toy(300, seed=29)
    truth = df[[c for c in df.columns if c[:3] in ("fx_", "fy_", "fz_")] + ["mu"]]
    records = df.to_dict("records")
    est.reset()
    for k, r in enumerate(records):
        est.step(r, truth=truth.iloc[k].to_dict())
    # the next sample: the chained step against the stage's Python step on the same fields
    est.step(records[0])
    stage = _force_stage(est)
    s = est._s
    got = [s[d].copy() for d in ("fx", "fy", "fz")]
    stage.step(s)
    for d, g in zip(("fx", "fy", "fz"), got, strict=True):
        np.testing.assert_array_equal(g, s[d])


def test_networks_chain_equals_python_steps_and_predict(trained_networks, toy):
    est, _ = trained_networks
    df = toy(500, seed=31, mu=0.5)
    fields = ("mu_raw", "friction", "road_physics", "road", "fx", "fy", "fz")
    est.reset()
    chained = {f: [] for f in fields}
    for r in df.to_dict("records"):
        est.step(r)
        for f in fields:
            chained[f].append(est._s[f].copy())
    assert len(est._steps) == 1  # every stage in one compiled call
    python = step_recording(est.stages_, df, fields)  # the stages' Python steps
    batch = run_recording(est.stages_, df)
    for f in fields:
        np.testing.assert_array_equal(np.array(chained[f]), python[f])
        np.testing.assert_allclose(np.array(chained[f]), batch[f], rtol=0, atol=1e-9)
    assert len(np.unique(batch["road_physics"])) > 1  # the check ran and decided


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__])
