"""The friction fusion against the simulator's truth mu (inputs: truth + noise)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _sims import sim
from benchmarks.friction_inputs import truth_inputs

from tireforce.friction.fusion import INPUT_COLUMNS, FrictionFusion, FusionSettings
from tireforce.metrics import mu_jump_response
from tireforce.road.classifier import DEFAULT_ROAD_TYPES, nearest_road
from tireforce.road.posterior import RoadPosterior
from tireforce.simulator import simulate
from tireforce.simulator.scenarios import get_scenario


@pytest.mark.parametrize(
    "settings",
    [None, {"slope_window_lateral": 0.0}, {"slope_lateral_lower_only": 0.0,
                                            "slope_lateral_values": 1.0}],
)  # fmt: skip
def test_batch_equals_step(vehicle, settings):
    df = sim("paper-mu-jump").iloc[1200:1800]
    inp = truth_inputs(df.reset_index(drop=True), seed=2)
    fusion = FrictionFusion(vehicle, FusionSettings(**settings) if settings else None)
    batch = fusion.run(inp)
    fusion.reset()
    Z = inp.reindex(columns=list(INPUT_COLUMNS)).to_numpy(float)
    Z[:, -1] = 0.0
    rows = np.array([fusion.step(t, z) for t, z in zip(inp["t"], Z, strict=True)])
    np.testing.assert_allclose(batch.to_numpy(float), rows, atol=1e-9, rtol=0)


def time_to_within(t, mu_true, mu_est, band=0.1):
    """Seconds from the first change of the true mu (the front tires on the new surface)
    until the estimate is first within ``band`` of the new level (the issue's measure)."""
    t, mu_true, mu_est = (np.asarray(a, float) for a in (t, mu_true, mu_est))
    k = int(np.argmax(np.abs(mu_true - mu_true[0]) > 1e-6))
    new = np.median(mu_true[t >= t[k] + 1.0])
    near = (t >= t[k]) & (np.abs(mu_est - new) <= band)
    return float(t[np.argmax(near)] - t[k]) if near.any() else np.inf


def test_mu_step_is_followed_within_half_a_second(vehicle):
    df = sim("paper-mu-jump")
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    assert time_to_within(df["t"], df["mu"], out["mu"]) <= 0.5
    resp = mu_jump_response(df["t"], df["mu"], out["mu"], tolerance=0.1)
    assert resp["settling_time"] is not None and resp["settling_time"] <= 2.0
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


@pytest.mark.parametrize("rate", [50.0, 200.0])
def test_same_behaviour_at_other_sample_rates(rate, vehicle):
    sc = dataclasses.replace(get_scenario("paper-mu-jump"), output_rate=rate)
    df = simulate(sc, vehicle=vehicle, seed=3).data
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    # the same physics at every rate: followed within 2 s (0.5 s is the goal at 100 Hz)
    assert time_to_within(df["t"], df["mu"], out["mu"]) <= 2.0
    obs = out["mu_observable"].to_numpy()
    assert 0.25 <= obs.mean()
    assert np.abs(out["mu"] - df["mu"]).to_numpy()[obs].mean() <= 0.05


def test_road_posterior_on_the_mu_step(vehicle):
    df = sim("paper-mu-jump")
    out = FrictionFusion(vehicle).run(truth_inputs(df, seed=1))
    road = RoadPosterior().run(df["t"], out["mu"], out["mu_sigma"])
    names = np.array([n for n, _ in DEFAULT_ROAD_TYPES])
    truth = names[nearest_road(df["mu"], [m for _, m in DEFAULT_ROAD_TYPES])]
    decided = road["road_type"].to_numpy()
    # before any tire has shown mu the road is unknown, not a guess
    assert set(decided[(df["t"] < 1.0).to_numpy()]) == {"unknown"}
    obs = out["mu_observable"].to_numpy()
    assert np.mean(decided[obs] == truth[obs]) >= 0.9
    p = road[[f"p_{n}" for n in names]].to_numpy()
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)


def test_external_source_with_its_own_sigma(vehicle):
    # an outside estimate of mu (e.g. the SOFNN module) on the straight run-in, where no
    # tire shows mu: the fused mu follows it as far as its sigma allows
    df = sim("paper-mu-jump").iloc[:120].reset_index(drop=True)
    inp = truth_inputs(df, seed=1)
    inp["mu_external"] = 0.35
    inp["sigma_external"] = 0.05
    out = FrictionFusion(vehicle).run(inp)
    assert abs(out["mu"].iloc[-1] - 0.35) <= 0.05
    assert out["mu_sigma"].iloc[-1] <= 0.1
    inp["sigma_external"] = np.nan  # no sigma: no source
    assert np.ptp(FrictionFusion(vehicle).run(inp)["mu"].to_numpy()) == 0.0


def test_stage_flags_observable_only_where_the_reported_sigma_is_small(vehicle):
    """The estimator's FusionStage and FrictionFusion with the stage's sigma scale agree, and
    ``mu_observable`` implies the reported (calibrated) sigma <= sigma_observable, below the
    road posterior's "unknown" limit, so an observable sample always names a road."""
    from tireforce.friction.fusion_stage import INPUT_SIGMAS, SIGMA_SCALE, FusionStage
    from tireforce.observers.stage import B_FX, B_FY, B_FZ, N_OBSERVED, N_SIDESLIP, S_U
    from tireforce.road.posterior import PosteriorSettings
    from tireforce.stage import allocate

    df = sim("paper-mu-jump")
    n = len(df)
    stage = FusionStage(vehicle)
    fields = {
        "observed": (N_OBSERVED, float), "slips": (8, float), "sideslip": (N_SIDESLIP, float),
        "flags": (1, np.int64), "t": (1, float),
    }  # fmt: skip
    S = allocate([stage], n, fields)
    w = ("fl", "fr", "rl", "rr")
    S["observed"][:] = np.nan
    for i, c in enumerate(w):
        S["observed"][:, B_FX + i] = df[f"fx_{c}"]
        S["observed"][:, B_FY + i] = df[f"fy_{c}"]
        S["observed"][:, B_FZ + i] = df[f"fz_{c}"]
        S["slips"][:, i] = df[f"true_slip_ratio_{c}"]
        S["slips"][:, 4 + i] = df[f"true_slip_angle_{c}"]
    S["sideslip"][:] = 0.0
    S["sideslip"][:, S_U] = df["true_u"]
    S["flags"][:] = 0
    S["t"][:, 0] = df["t"]
    stage.run(S)
    fr = S["friction"]
    obs = fr[:, 2] > 0.5
    assert obs.mean() > 0.1  # the step run shows mu
    assert np.all(fr[obs, 1] <= stage.settings.sigma_observable + 1e-12)
    assert stage.settings.sigma_observable < PosteriorSettings().sigma_unknown
    # the same as the fusion class with the stage's input sigmas and scale
    inp = truth_inputs(df, noise={k: 0.0 for k in ("fx", "fz", "fy", "kappa", "alpha")})
    for key, names in (("fx", w), ("slip_ratio", w), ("fy", ("front", "rear")),
                       ("slip_angle", ("front", "rear"))):  # fmt: skip
        for c in names:
            inp[f"sigma_{key}_{c}"] = INPUT_SIGMAS[key]
    ref = FrictionFusion(vehicle, sigma_scale=SIGMA_SCALE).run(inp)
    np.testing.assert_array_equal(obs, ref["mu_observable"].to_numpy())
    np.testing.assert_allclose(fr[:, 0], ref["mu"].to_numpy(), atol=1e-9)


def test_the_shipped_input_sigmas_are_the_committed_calibration():
    """The stage's constants are the ones benchmarks/bench_friction.py measured on the
    validation runs (results/friction.json, pipeline_calibration), to 10 %."""
    import json
    from pathlib import Path

    from tireforce.friction.fusion_stage import INPUT_SIGMAS, SIGMA_SCALE

    doc = json.loads((Path(__file__).parents[2] / "results" / "friction.json").read_text())
    cal = doc["pipeline_calibration"]
    for key, value in INPUT_SIGMAS.items():
        assert abs(value / cal["input_sigmas"][key] - 1.0) <= 0.1, key
    assert SIGMA_SCALE == cal["sigma_scale"]
