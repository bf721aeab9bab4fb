"""The physics-first estimator (default mode) against the simulator's truth: the sideslip and
observer stages wired into the house, the bounded residual, optional inputs, standstill,
reversing, the model files of the new parts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tireforce.contract import ESTIMATOR_INPUTS, WHEELS
from tireforce.errors import ModelFileError
from tireforce.observers import ForceObserver
from tireforce.observers.sideslip import SideslipObserver, identify
from tireforce.physics import static_loads
from tireforce.pipeline import EstimatorConfig, OnlineEstimator
from tireforce.types import FLAG_BITS

FAST = {"n_rules_init": 3, "max_rules": 5, "lm_every": 40, "batch_epochs": 2, "window": 100}
FAST_RESIDUAL = {"max_rules": 4, "batch_epochs": 2}


def _forces(frame, d):
    return frame[[f"{d}_{w}" for w in WHEELS]].to_numpy(float)


@pytest.fixture(scope="module")
def physics_model(runs, vehicles):
    train = [runs[("table4", "iso3888-2", 100.0)], runs[("table4", "iso7401-sine", 100.0)]]
    cfg = EstimatorConfig(
        learner_params=FAST,
        residual_learner_params=FAST_RESIDUAL,
        residual=True,
        min_road_samples=100,
        road_modules="single",
    )
    return OnlineEstimator(vehicles["table4"], cfg).fit(train), train


def test_sideslip_identified_from_truth_and_in_the_estimate(physics_model, runs, vehicles):
    est, train = physics_model
    assert est.metadata_["sideslip_model"] == "identified from the training runs"
    assert est.metadata_["warnings"] == []
    # the stage runs the standalone observer on the guarded sensors: the same beta on a run
    # where the input guard excludes nothing (where it does, the stage sees bridged inputs)
    clean = runs[("table4", "iso7401-sine", 100.0)]
    p = est.predict(clean)
    assert p["valid"].all()
    ref = SideslipObserver(vehicles["table4"], identify(train, vehicles["table4"])).run(clean)
    np.testing.assert_allclose(p["beta"], ref["beta"], atol=1e-9)
    np.testing.assert_allclose(p["beta_sigma"], ref["beta_sigma"], atol=1e-9)
    np.testing.assert_allclose(p["v"], ref["v"], atol=1e-9)
    df = runs[("table4", "brake-in-turn", 100.0)]
    p = est.predict(df)
    # slip angles of the estimate against the simulator's truth (u >= 5 m/s)
    fast = df["true_u"].to_numpy() >= 5.0
    for w in WHEELS:
        err = p[f"alpha_{w}"].to_numpy()[fast] - df[f"true_slip_angle_{w}"].to_numpy()[fast]
        assert np.sqrt(np.mean(err**2)) < np.deg2rad(0.6)
    assert np.sqrt(np.mean((p["v"] - df["true_v"])[fast] ** 2)) < 0.15


def test_forces_are_the_observers_plus_a_bounded_residual(physics_model, runs, vehicles):
    est, _ = physics_model
    veh = vehicles["table4"]
    df = runs[("table4", "iso7401-sine", 100.0)]  # the guard excludes nothing here
    p = est.predict(df)
    assert p["valid"].all()
    cols = {c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df.columns}
    obs = ForceObserver(veh)
    obs.reset()
    o = obs.run_arrays(cols, slip_angle=p[[f"alpha_{w}" for w in WHEELS]].to_numpy())
    fz0 = static_loads(veh)
    clip = est.config.residual_clip
    for d in ("fx", "fz"):  # the lateral split also reads mu_hat, the others do not
        diff = (_forces(p, d) - o[d]) / fz0
        assert np.all(np.abs(diff) <= clip + 1e-9)
    # and the estimate beats the floor-free truth check: Fz within 3 % NRMS per wheel
    fz_t = _forces(df, "fz")
    nrms = np.sqrt(np.mean((_forces(p, "fz") - fz_t) ** 2, axis=0)) / np.abs(fz_t).max(axis=0)
    assert np.all(nrms < 0.03)


def test_residual_off_far_from_the_data(physics_model, vehicles):
    est, _ = physics_model
    res = est.model_.residuals["all/fz"]
    x = res.gate_.mean_ + 50.0 * (res.gate_.hi_ - res.gate_.lo_)
    assert np.all(res.predict_one(x) == 0.0)
    assert np.all(res.predict_rows(x[None, :]) == 0.0)


def test_runs_without_torque_and_without_u(physics_model, runs):
    est, _ = physics_model
    assert est.has_torque_
    df = runs[("other", "brake-in-turn", 100.0)]
    full = est.predict(df)
    bare = est.predict(df.drop(columns=["u", *(f"torque_{w}" for w in WHEELS)]))
    assert np.all(bare["flags"].to_numpy() & FLAG_BITS["no_torque"])
    assert not np.any(full["flags"].to_numpy() & FLAG_BITS["no_torque"])
    num = bare.select_dtypes("number").to_numpy(float)
    assert np.isfinite(num).all()
    # the torque-free Fx is worse than with torques but still a force of the right size
    fx_t = _forces(df, "fx")
    err = np.sqrt(np.mean((_forces(bare, "fx") - fx_t) ** 2)) / np.abs(fx_t).max()
    assert err < 0.25


def test_standstill_static_loads_and_no_forces(physics_model, vehicles):
    est, _ = physics_model
    veh = vehicles["table4"]
    rng = np.random.default_rng(5)
    est.reset()
    out = []
    for k in range(300):
        s = {"t": 0.01 * k, "ax": rng.normal(0, 0.02), "ay": rng.normal(0, 0.02),
             "yaw_rate": rng.normal(0, 1e-3), "delta_fl": 0.0, "delta_fr": 0.0, "u": 0.0}  # fmt: skip
        for w in WHEELS:
            s[f"omega_{w}"] = 0.0
            s[f"torque_{w}"] = 0.0
        out.append(est.step(s))
    fz0 = static_loads(veh)
    fz = np.array([e.fz for e in out[100:]])
    np.testing.assert_allclose(fz, np.broadcast_to(fz0, fz.shape), rtol=0.01)
    # with hub torques at 0 and the wheels still, no longitudinal force (no rolling
    # resistance at rest)
    assert np.abs([e.fx for e in out[100:]]).max() < 1e-6
    # Fy is m a_y of the accelerometer noise: m sigma_a = 1412 kg x 0.02 m/s^2 = 28 N for the
    # car, about 10 N RMS a wheel; allowed 1 % of the lightest static load (24 N) RMS
    fy = np.array([e.fy for e in out[100:]])
    assert np.sqrt(np.mean(fy**2)) < 0.01 * fz0.min()


def test_reversing_is_flagged_invalid(physics_model, runs, vehicles):
    est, _ = physics_model
    rw = vehicles["table4"].wheel_radius
    df = runs[("table4", "straight", 100.0)].copy()
    n = len(df)
    back = np.arange(n) >= n // 2
    for w in WHEELS:  # the car rolls backwards at 3 m/s in the second half
        df.loc[back, f"omega_{w}"] = -3.0 / rw
    df.loc[back, "u"] = -3.0
    p = est.predict(df)
    late = np.arange(n) >= n // 2 + 200  # 2 s after the change
    assert not p["valid"].to_numpy()[late].any()
    assert np.all(p["flags"].to_numpy()[late] & FLAG_BITS["reversing"])


def test_model_files_of_the_new_parts(physics_model, runs, tmp_path):
    est, _ = physics_model
    d = tmp_path / "m"
    est.save(d)
    manifest = json.loads((d / "manifest.json").read_text())
    assert manifest["format_version"] == 2
    assert set(manifest["residuals"]) == {"all/fx", "all/fy", "all/fz"}
    df = runs[("table4", "brake-in-turn", 100.0)]
    back = OnlineEstimator.load(d)
    np.testing.assert_array_equal(
        back.predict(df).select_dtypes("number").to_numpy(),
        est.predict(df).select_dtypes("number").to_numpy(),
    )
    # a broken residual file: one line naming the file
    rfile = d / manifest["residuals"]["all/fy"]["file"]
    data = json.loads(rfile.read_text())
    data["gate"]["d0"] = "x"
    rfile.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="all__fy.json") as exc:
        OnlineEstimator.load(d)
    assert "\n" not in str(exc.value)
    # a tire model with a missing key: names the key
    est.save(d, force=True)
    m = json.loads((d / "manifest.json").read_text())
    del m["tire_model"]["k1"]
    (d / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ModelFileError, match="tire_model"):
        OnlineEstimator.load(d)
    # an old-format directory: refused with the retrain message
    m = json.loads(json.dumps(manifest))
    m["format_version"] = 1
    (d / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ModelFileError, match="retrain"):
        OnlineEstimator.load(d)


def test_training_without_velocity_truth_warns(runs, vehicles):
    df = runs[("table4", "iso7401-sine", 100.0)]
    real = df.drop(columns=[c for c in df.columns if c.startswith("true_")])
    cfg = EstimatorConfig(learner_params=FAST, min_road_samples=100)
    est = OnlineEstimator(vehicles["table4"], cfg).fit([real])
    assert est.metadata_["sideslip_model"].startswith("vehicle file")
    (warning,) = est.metadata_["warnings"]
    assert "true_v" in warning and "\n" not in warning
    # residual off (the default): the forces are the observers alone
    assert est.model_.residuals == {}
    assert all(s["modules"] == [None, None, None] for s in est.sets_)
