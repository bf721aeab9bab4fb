"""The physics-first estimator (issue 12/13 wiring) on plants it was not trained on.

``python -m benchmarks.bench_integrate`` writes ``results/integrate.json``. Plants are drawn as
in :mod:`benchmarks.bench_observers` (vehicles and tires around the Table 4 car), split into
training, validation and test plants.

* **From the car's parameters** (the user's workflow without force hubs): for a target plant
  (vehicle V, tire T) the model is trained with V's data sheet on runs simulated with V and
  the *training plants'* tires (the target's tire is never seen), then scored on V with T.
* **Own data**: trained on train-mix runs of the target plant itself (V with T), scored on
  other runs of it.

Validation (validation plants only, both workflows): the residual on/off ablation (the
observers alone), per-road residual sets against a single set, and the networks mode (the
old estimator, from parameters, first plant) beside the floor; the default is the variant
with the lowest mean NRMS over the 12 forces, both workflows together. Test (test plants, scored once): per-run NRMS per wheel of the 12
forces and |LTR| MAE, for the chosen default and the floor, at 100 Hz and 50 Hz input.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from benchmarks import bench_observers as bo  # noqa: E402

WHEELS = bo.WHEELS
DIRS = bo.DIRS
SEED = 13
N_VAL_PLANTS = 3
N_TEST_PLANTS = 4
RUNS_PER_TIRE = 2
TEST_SCENARIOS = ("iso3888-2", "brake-in-turn")
SOFNN = {"max_rules": 8, "lm_every": 40, "batch_epochs": 10}


def _simulate(scenarios, veh, tire, seed0, rate):
    from tireforce.simulator import simulate

    return [
        simulate(replace(sc, output_rate=rate), vehicle=veh, tire=tire, seed=seed0 + k).data
        for k, sc in enumerate(scenarios)
    ]


def training_runs(veh, tires, offset, rate=100.0):
    """Train-mix runs of vehicle ``veh`` on each of ``tires``."""
    from tireforce.simulator import draw_mix

    runs = []
    for j, tire in enumerate(tires):
        scs = [
            draw_mix("train-mix", offset + RUNS_PER_TIRE * j + k, seed=SEED, vehicle=veh)
            for k in range(RUNS_PER_TIRE)
        ]
        runs += _simulate(scs, veh, tire, 10_000 * offset + 100 * j, rate)
    return runs


def test_runs(veh, tire, p, rate):
    """Named scenarios and one test-mix draw of the target plant."""
    from tireforce.simulator import draw_mix, get_scenario

    scs = [get_scenario(s) for s in TEST_SCENARIOS]
    scs.append(draw_mix("test-mix", p, seed=SEED, vehicle=veh))
    return _simulate(scs, veh, tire, 900_000 + 100 * p, rate)


def scores(pred, df):
    """Per-wheel NRMS [%] of the 12 forces and the |LTR| MAE of one run."""
    from tireforce.physics.load_transfer import load_transfer_ratio

    out = {}
    for d in DIRS:
        vals = []
        for w in WHEELS:
            t = df[f"{d}_{w}"].to_numpy()
            e = pred[f"{d}_{w}"].to_numpy()
            vals.append(float(100 * np.sqrt(np.mean((e - t) ** 2)) / np.max(np.abs(t))))
        out[d] = vals
    fz_t = df[[f"fz_{w}" for w in WHEELS]].to_numpy()
    fz_e = pred[[f"fz_{w}" for w in WHEELS]].to_numpy()
    out["ltr_mae"] = float(
        np.mean(np.abs(np.abs(load_transfer_ratio(fz_e)) - np.abs(load_transfer_ratio(fz_t))))
    )
    if "mu_observable" in pred.columns:  # friction and road type against the truth
        from tireforce.road.classifier import DEFAULT_ROAD_TYPES, nearest_road

        mu_t = df["mu"].to_numpy()
        err = np.abs(pred["mu"].to_numpy() - mu_t)
        obs = pred["mu_observable"].to_numpy(bool)
        out["mu_mae"] = float(np.mean(err))
        out["mu_mae_const085"] = float(np.mean(np.abs(0.85 - mu_t)))
        out["mu_observable_share"] = float(np.mean(obs))
        names = np.array([n for n, _ in DEFAULT_ROAD_TYPES])
        right = pred["road_type"].to_numpy() == names[nearest_road(mu_t, np.array(
            [m for _, m in DEFAULT_ROAD_TYPES]))]  # fmt: skip
        out["road_right"] = float(np.mean(right))
    if "beta" in pred.columns:  # sideslip RMSE over u >= 5 m/s [deg]
        fast = df["true_u"].to_numpy() >= 5.0
        beta_t = np.arctan2(df["true_v"].to_numpy(), df["true_u"].to_numpy())
        err = pred["beta"].to_numpy() - beta_t
        out["beta_rmse_deg"] = float(np.rad2deg(np.sqrt(np.mean(err[fast] ** 2))))
    return out


def floor_pred(df, veh):
    from tireforce.baselines.floor import PhysicsFloor

    return PhysicsFloor(veh).predict(df)


def train(veh, runs, **cfg):
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    config = EstimatorConfig(learner_params=SOFNN, seed=SEED, **cfg)
    return OnlineEstimator(veh, config).fit(runs)


def without_residual(est):
    """The same model with its residuals off (the observers alone: an ablation)."""
    from tireforce.pipeline import OnlineEstimator

    m = est.model_
    sets = tuple({**s, "modules": [None, None, None]} for s in m.sets)
    return OnlineEstimator.from_model(m.replace(sets=sets, residuals={}))


def mean_table(tables):
    """Mean over runs per direction and wheel, and of the LTR MAE."""
    out = {d: np.mean([t[d] for t in tables], axis=0).round(3).tolist() for d in DIRS}
    out["mean12"] = float(np.mean([np.mean([t[d] for d in DIRS]) for t in tables]).round(3))
    out["ltr_mae"] = float(np.mean([t["ltr_mae"] for t in tables]).round(4))
    for k in ("beta_rmse_deg", "mu_mae", "mu_mae_const085", "mu_observable_share", "road_right"):
        if all(k in t for t in tables):
            out[k] = float(np.mean([t[k] for t in tables]).round(3))
    out["runs"] = len(tables)
    return out


def evaluate(methods, runs, veh):
    """method name -> mean table over the runs; 'floor' always beside."""
    tabs = {name: [] for name in ("floor", *methods)}
    for df in runs:
        tabs["floor"].append(scores(floor_pred(df, veh), df))
        for name, est in methods.items():
            tabs[name].append(scores(est.predict(df), df))
    return {name: mean_table(t) for name, t in tabs.items()}


def pooled(entries):
    """Mean over the test plants of each method's mean table, per rate."""
    out = {}
    for rate in ("100 Hz", "50 Hz"):
        out[rate] = {}
        for name in entries[0][rate]:
            tabs = [e[rate][name] for e in entries]
            m = {d: np.mean([t[d] for t in tabs], axis=0).round(3).tolist() for d in DIRS}
            for k in ("mean12", "ltr_mae", "beta_rmse_deg", "mu_mae", "mu_mae_const085",
                      "mu_observable_share", "road_right"):  # fmt: skip
                if all(k in t for t in tabs):
                    m[k] = float(np.mean([t[k] for t in tabs]).round(4))
            floor = out[rate].get("floor") or m
            m["cells_beating_floor"] = int(
                sum(a < b for d in DIRS for a, b in zip(m[d], floor[d], strict=True))
            )
            out[rate][name] = m
    return out


def main(out_path="results/integrate.json"):
    t0 = time.time()
    plants = bo.plants()
    train_tires = [tire for _veh, tire in plants["train"]]
    doc = {
        "benchmark": "bench_integrate",
        "git": subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True
        ).stdout.strip(),
        "seed": SEED,
        "sofnn": SOFNN,
        "validation": [],
        "test": [],
    }
    # ---- validation: choose the default (per-road / single / no residual) -------------
    val_means = {}
    for p, (veh, tire) in enumerate(plants["val"][:N_VAL_PLANTS]):
        runs = training_runs(veh, train_tires, 1 + p)
        per_road = train(veh, runs, residual=True)
        single = train(veh, runs, residual=True, road_modules="single")
        methods = {"physics per-road": per_road, "physics single": single,
                   "observers only": without_residual(per_road)}  # fmt: skip
        if p == 0:
            methods["networks (old default)"] = train(veh, runs, mode="networks")
        own_runs = training_runs(veh, [tire, tire], 60 + p)
        own = train(veh, own_runs, residual=True)
        methods["own data: physics per-road"] = own
        methods["own data: physics single"] = train(
            veh, own_runs, residual=True, road_modules="single"
        )
        methods["own data: observers only"] = without_residual(own)
        val = test_runs(veh, tire, 50 + p, 100.0)
        table = evaluate(methods, val, veh)
        doc["validation"].append({"plant": p, "tables": table})
        for k, v in table.items():
            val_means.setdefault(k, []).append(v["mean12"])
        print("val", p, {k: v["mean12"] for k, v in table.items()}, flush=True)
    # the default is chosen on both workflows of the validation plants together
    cands = ("physics per-road", "physics single", "observers only")
    chosen = min(cands, key=lambda k: np.mean(val_means[k] + val_means["own data: " + k]))
    doc["validation_mean12"] = {k: float(np.mean(v).round(3)) for k, v in val_means.items()}
    doc["chosen_on_validation"] = chosen
    cfg = {"physics per-road": {"residual": True},
           "physics single": {"residual": True, "road_modules": "single"},
           "observers only": {"residual": False}}[chosen]  # fmt: skip
    # ---- test: from parameters and own data, 100 Hz and 50 Hz -------------------------
    for p, (veh, tire) in enumerate(plants["test"][:N_TEST_PLANTS]):
        from_params = train(veh, training_runs(veh, train_tires, 20 + p), **cfg)
        own = train(veh, training_runs(veh, [tire, tire], 40 + p), **cfg)
        own_networks = train(veh, training_runs(veh, [tire, tire], 40 + p), mode="networks")
        entry = {"plant": p, "warnings": from_params.metadata_.get("warnings", [])}
        for rate in (100.0, 50.0):
            runs = test_runs(veh, tire, 70 + p, rate)
            entry[f"{int(rate)} Hz"] = evaluate(
                {"from parameters": from_params, "own data": own,
                 "networks, own data": own_networks}, runs, veh,
            )  # fmt: skip
        doc["test"].append(entry)
        print("test", p, {r: {k: v["mean12"] for k, v in entry[r].items()}
                          for r in ("100 Hz", "50 Hz")}, flush=True)  # fmt: skip
    doc["pooled_test"] = pooled(doc["test"])
    doc["seconds"] = round(time.time() - t0, 1)
    Path(out_path).write_text(json.dumps(doc, indent=1) + "\n")
    return doc


if __name__ == "__main__":
    main(*sys.argv[1:])
