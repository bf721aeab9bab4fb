"""OnlineEstimator end to end on synthetic runs: causality, batch == stream, flags,
online learning, add_road_type and model directories."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tireforce.contract import ESTIMATE_COLUMNS
from tireforce.errors import DataContractError, ModelFileError, OutputExistsError, TireforceError
from tireforce.outputs import MASS_COLUMNS, SIDESLIP_COLUMNS
from tireforce.pipeline import PREDICT_COLUMNS, EstimatorConfig, OnlineEstimator
from tireforce.types import FLAG_BITS, Estimate

NUMERIC = [c for c in PREDICT_COLUMNS if c not in ("road_type", "road_physics")]


def _stream(est, df, truth=None):
    est.reset()
    rows = []
    for k, s in enumerate(df.to_dict("records")):
        rows.append(est.step(s, truth=None if truth is None else truth[k]).to_row())
    return pd.DataFrame(rows)


def test_predict_has_contract_columns_and_no_nan(trained, toy):
    est, _ = trained
    df = toy(700, seed=11, mu=0.6)
    p = est.predict(df)
    # the physics-first default adds the sideslip state and the mass after the common columns
    extra = list(SIDESLIP_COLUMNS) + list(MASS_COLUMNS)
    assert list(p.columns) == list(PREDICT_COLUMNS) + extra
    assert set(ESTIMATE_COLUMNS) <= set(p.columns)
    assert np.isfinite(p[NUMERIC + extra].to_numpy(dtype=float)).all()
    # the road posterior says "unknown" while no tire shows mu
    assert set(p["road_type"]) <= {*est.road_names, "unknown"}
    # the mu module, and one residual per direction and road over the observers
    assert list(est.modules_) == ["mu"]
    assert len(est.model_.residuals) == 9


def test_networks_mode_has_the_papers_modules(trained_networks, toy):
    est, _ = trained_networks
    p = est.predict(toy(700, seed=11, mu=0.6))
    assert list(p.columns) == list(PREDICT_COLUMNS)
    assert np.isfinite(p[NUMERIC].to_numpy(dtype=float)).all()
    assert len(est.modules_) == 10  # mu + 3 roads x (fx, fy, fz): the paper's 12 outputs per road


@pytest.mark.parametrize("decision", ["mu", "physics"])
def test_predict_equals_step_sample_by_sample(trained, toy, decision):
    est0, _ = trained
    est = est0.with_settings(road_decision=decision)
    df = toy(600, seed=12, mu=np.r_[np.full(300, 0.85), np.full(300, 0.25)])
    batch = est.predict(df)
    stream = _stream(est, df)
    assert list(stream.columns) == list(batch.columns)
    np.testing.assert_allclose(
        stream[NUMERIC].to_numpy(float), batch[NUMERIC].to_numpy(float), atol=1e-9, rtol=0
    )
    assert stream["road_type"].tolist() == batch["road_type"].tolist()
    assert stream["road_physics"].tolist() == batch["road_physics"].tolist()


def test_first_half_equals_half_of_whole(trained, toy):
    est, _ = trained
    df = toy(800, seed=13)
    full = est.predict(df)
    half = est.predict(df.iloc[:400])
    np.testing.assert_allclose(
        half[NUMERIC].to_numpy(float), full[NUMERIC].iloc[:400].to_numpy(float), atol=1e-9, rtol=0
    )


def test_truth_columns_make_no_difference(trained, toy):
    est, _ = trained
    df = toy(500, seed=14)
    ref = est.predict(df)
    other = df.copy()
    for c in [c for c in df.columns if c.startswith(("fx_", "fy_", "fz_", "true_"))] + ["mu"]:
        other[c] = np.random.default_rng(0).normal(size=len(df))
    pd.testing.assert_frame_equal(est.predict(other), ref)
    e = est.step(df.iloc[0].to_dict())
    assert isinstance(e, Estimate)


def test_dropouts_flagged_and_bridged(trained, toy):
    est, _ = trained
    df = toy(600, seed=15)
    df.loc[200:210, "omega_fl"] = np.nan
    df.loc[300, "ay"] = 1e6
    p = est.predict(df)
    assert np.isfinite(p[NUMERIC].to_numpy(float)).all()
    assert not p["valid"].iloc[200:211].any() and not p["valid"].iloc[300]
    assert p["valid"].iloc[400:].all()
    assert (p["flags"].iloc[:50] & FLAG_BITS["warming_up"]).all()


def test_out_of_training_range_and_low_speed_flags(trained, toy):
    est, _ = trained
    slow = toy(400, seed=16, speed=1.0)
    p = est.predict(slow)
    assert (p["flags"].iloc[100:] & FLAG_BITS["low_speed"]).all()
    assert (p["flags"].iloc[100:] & FLAG_BITS["out_of_training_range"]).any()
    assert "u" in est.range_report(slow)
    assert not p["mu_observable"].iloc[100:].any()  # below the gate speed


def test_ltr_and_rollover_flag_consistent(trained, toy):
    est, _ = trained
    p = est.predict(toy(500, seed=17))
    fz = p[["fz_fl", "fz_fr", "fz_rl", "fz_rr"]].to_numpy()
    ltr = (fz[:, 0] + fz[:, 2] - fz[:, 1] - fz[:, 3]) / fz.sum(axis=1)
    np.testing.assert_allclose(p["ltr"], ltr, atol=1e-12)
    assert ((p["flags"] & FLAG_BITS["rollover_risk"]) != 0).tolist() == (
        p["ltr"].abs() > 0.8
    ).tolist()
    assert p["rollover"].tolist() == (p["ltr"].abs() > 0.8).tolist()


def test_mu_follows_road_and_holds_when_unexcited(trained, toy):
    est, _ = trained
    df = toy(1200, seed=18, mu=0.25, steer_amp=0.02)
    p = est.predict(df)
    held = ~p["mu_observable"].to_numpy()
    mu = p["mu"].to_numpy()
    # while unobservable the value does not move
    for k in np.flatnonzero(held[1:] & held[:-1]) + 1:
        assert mu[k] == mu[k - 1]
    assert (p["mu_sigma"] > 0).all() and (p["mu_confidence"].between(0, 1)).all()


def test_online_learning_only_with_truth(trained_networks, toy):
    est0, runs = trained_networks
    cfg = est0.config
    est = OnlineEstimator(config=cfg).fit(runs)
    before = json.dumps(est.modules_["dry_asphalt/fy"].to_dict())
    df = toy(300, seed=19)
    _stream(est, df)  # no truth: frozen
    assert json.dumps(est.modules_["dry_asphalt/fy"].to_dict()) == before
    truth = df[[c for c in df.columns if c[:3] in ("fx_", "fy_", "fz_")] + ["mu"]].to_dict(
        "records"
    )
    _stream(est, df, truth=truth)
    assert json.dumps(est.modules_["dry_asphalt/fy"].to_dict()) != before
    assert json.dumps(est.modules_["ice/fy"].to_dict()) == json.dumps(
        est0.modules_["ice/fy"].to_dict()
    )  # other roads untouched


def test_add_road_type_trains_only_its_modules(trained_networks, toy):
    est0, runs = trained_networks
    est = OnlineEstimator(config=est0.config).fit(runs)
    others = {k: json.dumps(m.to_dict()) for k, m in est.modules_.items()}
    est.add_road_type("snow", 0.35, [toy(900, seed=20, mu=0.35, steer_amp=0.02)])
    assert est.road_names[-1] == "snow"
    assert {"snow/fx", "snow/fy", "snow/fz"} <= set(est.modules_)
    for k, v in others.items():
        assert json.dumps(est.modules_[k].to_dict()) == v
    p = est.predict(toy(300, seed=21, mu=0.35))
    assert set(p["road_type"]) <= set(est.road_names)
    with pytest.raises(TireforceError):
        est.add_road_type("snow", 0.3, [toy(300)])


def test_save_load_roundtrip(trained, toy, tmp_path):
    est, _ = trained
    d = tmp_path / "model"
    est.save(d)
    manifest = json.loads((d / "manifest.json").read_text())
    for key in (
        "format_version",
        "package_version",
        "vehicle",
        "feature_set",
        "modules",
        "training_data_hash",
        "training_ranges",
    ):
        assert key in manifest
    assert not list(d.rglob("*.pkl")) and not list(d.rglob("*.pickle"))
    loaded = OnlineEstimator.load(d)
    df = toy(400, seed=22)
    pd.testing.assert_frame_equal(loaded.predict(df), est.predict(df))
    with pytest.raises(OutputExistsError):
        est.save(d)
    est.save(d, force=True)
    (d / "manifest.json").write_text(json.dumps({**manifest, "format_version": 99}))
    with pytest.raises(ModelFileError):
        OnlineEstimator.load(d)
    with pytest.raises(ModelFileError):
        OnlineEstimator.load(tmp_path / "nothing")


def test_config_roundtrip_and_validation():
    cfg = EstimatorConfig(feature_set="paper", learner_params={"structure": "fixed"}, seed=3)
    assert EstimatorConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError):
        EstimatorConfig(feature_set="nope")
    with pytest.raises(ValueError):
        EstimatorConfig(road_types=(("a", 0.5), ("a", 0.6)))
    with pytest.raises(ValueError):
        EstimatorConfig.from_dict({"bogus": 1})


def test_errors_for_untrained_and_bad_inputs(trained, toy):
    with pytest.raises(TireforceError):
        OnlineEstimator().predict(toy(100))
    est, _ = trained
    with pytest.raises(DataContractError):
        est.predict(toy(100).drop(columns=["ay"]))
    # the physics-first model runs without hub torques: the observer's torque-free path,
    # every row flagged
    p = est.predict(toy(100, torque=False))
    assert np.all(p["flags"].to_numpy() & FLAG_BITS["no_torque"])
    assert np.isfinite(p[NUMERIC].to_numpy(dtype=float)).all()
    with pytest.raises(DataContractError):
        OnlineEstimator().fit([toy(100).drop(columns=["fx_fl"])])


def test_reported_mu_agrees_with_road_type(trained_networks, toy):
    est, _ = trained_networks  # mu_output="road" of the SOFNN gate
    run = toy(900, seed=23, mu=np.r_[np.full(450, 0.85), np.full(450, 0.25)])
    p = est.predict(run)
    protos = dict(est.config.road_types)
    # the documented exception: a prototype below the friction-circle bound |a|/g - margin
    # is not reported (the measured acceleration proves more friction than it)
    accel_g = np.hypot(run["ax"], run["ay"]).to_numpy() / 9.80665
    margin = est.config.friction.bound_margin
    for mu, road, a_g in zip(p["mu"], p["road_type"], accel_g, strict=True):
        nearest = min(protos, key=lambda r: abs(protos[r] - mu))
        bound = protos[road] < a_g - margin + 0.05  # 0.05: raw against filtered |a|/g
        assert nearest == road or mu == protos[road] or bound


def test_single_module_set_ablation(trained_networks, toy):
    est0, runs = trained_networks
    est = OnlineEstimator(config=est0.config.replace(road_modules="single")).fit(runs)
    assert sorted(est.modules_) == ["all/fx", "all/fy", "all/fz", "mu"]
    df = toy(400, seed=24)
    batch = est.predict(df)
    stream = _stream(est, df)
    np.testing.assert_allclose(
        stream[NUMERIC].to_numpy(float), batch[NUMERIC].to_numpy(float), atol=1e-9, rtol=0
    )
    with pytest.raises(TireforceError):
        est.add_road_type("snow", 0.35, [df])


def test_networks_model_refuses_a_stream_without_its_torques(trained_networks, toy):
    est, _ = trained_networks
    with pytest.raises(DataContractError):  # its Fx networks read hub torques
        est.predict(toy(100, torque=False))


def test_physics_add_road_type_trains_only_its_residuals(trained, toy):
    est0, runs = trained
    est = OnlineEstimator.from_model(est0.model_)
    before = {k: json.dumps(r.to_dict()) for k, r in est.model_.residuals.items()}
    est.add_road_type("snow", 0.35, [toy(900, seed=20, mu=0.35, steer_amp=0.02)])
    assert est.road_names[-1] == "snow"
    assert {"snow/fx", "snow/fy", "snow/fz"} <= set(est.model_.residuals)
    for k, v in before.items():
        assert json.dumps(est.model_.residuals[k].to_dict()) == v
    p = est.predict(toy(300, seed=21, mu=0.35))
    assert set(p["road_type"]) <= {*est.road_names, "unknown"}


def test_physics_single_set_batch_equals_step(trained, toy):
    est0, runs = trained
    est = OnlineEstimator(config=est0.config.replace(road_modules="single")).fit(runs)
    assert sorted(est.model_.residuals) == ["all/fx", "all/fy", "all/fz"]
    df = toy(400, seed=24)
    batch = est.predict(df)
    stream = _stream(est, df)
    cols = NUMERIC + list(SIDESLIP_COLUMNS) + list(MASS_COLUMNS)
    np.testing.assert_allclose(
        stream[cols].to_numpy(float), batch[cols].to_numpy(float), atol=1e-9, rtol=0
    )
