"""The friction fusion against the simulator's truth mu (inputs: truth + noise)."""

from __future__ import annotations

import numpy as np
from _sims import sim
from benchmarks.friction_inputs import truth_inputs

from tireforce.friction.fusion import INPUT_COLUMNS, FrictionFusion
from tireforce.metrics import mu_jump_response


def test_batch_equals_step(vehicle):
    df = sim("paper-mu-jump").iloc[1200:1800]
    inp = truth_inputs(df.reset_index(drop=True), seed=2)
    fusion = FrictionFusion(vehicle)
    batch = fusion.run(inp)
    fusion.reset()
    Z = inp.reindex(columns=list(INPUT_COLUMNS)).to_numpy(float)
    Z[:, -1] = 0.0
    rows = np.array([fusion.step(t, z) for t, z in zip(inp["t"], Z, strict=True)])
    np.testing.assert_allclose(batch.to_numpy(float), rows, atol=1e-9, rtol=0)


def test_mu_step_is_followed_within_half_a_second(vehicle):
    df = sim("paper-mu-jump")
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    resp = mu_jump_response(df["t"], df["mu"], out["mu"], tolerance=0.1)
    assert resp["detected"]
    assert resp["settling_time"] is not None and resp["settling_time"] <= 0.5
    obs = out["mu_observable"].to_numpy()
    assert obs.mean() >= 0.25
    assert np.abs(out["mu"] - df["mu"]).to_numpy()[obs].mean() <= 0.05


def test_unobservable_holds_and_sigma_grows(vehicle):
    df = sim("paper-mu-jump")
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    # the straight run-in (first 1.2 s): no tire shows mu, the prior holds, sigma never shrinks
    head = out[df["t"] < 1.2]
    assert not head["mu_observable"].any()
    assert np.all(np.diff(head["mu_sigma"].to_numpy()) >= -1e-12)
    assert np.ptp(head["mu"].to_numpy()) == 0.0


def test_split_mu_per_wheel(vehicle):
    df = sim("split-mu-brake")
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    braking = ((df["t"] > 3.0) & (df["t"] < 7.0)).to_numpy()
    assert np.all(df["true_mu_fl"][braking] - df["true_mu_fr"][braking] > 0.5)  # it is split
    late = ((df["t"] > 4.0) & (df["t"] < 7.0)).to_numpy()
    # the ice wheels brake under ABS: they show their own mu
    for w in ("fr", "rr"):
        err = np.abs(out[f"mu_{w}"] - df[f"true_mu_{w}"]).to_numpy()[late]
        assert np.median(err) <= 0.05
        assert out[f"mu_observable_{w}"].to_numpy()[late].mean() >= 0.5
    # the dry front wheel stays well above its ice neighbour, and where it is not
    # observable its sigma says so: the truth lies inside its 2-sigma band
    split = (out["mu_fl"] - out["mu_fr"]).to_numpy()[late]
    assert np.median(split) >= 0.2
    fl_err = np.abs(out["mu_fl"] - df["true_mu_fl"]).to_numpy()
    hidden = late & ~out["mu_observable_fl"].to_numpy()
    assert np.mean(fl_err[hidden] <= 2 * out["mu_sigma_fl"].to_numpy()[hidden]) >= 0.9
