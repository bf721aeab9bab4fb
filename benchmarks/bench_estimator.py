"""Speed (and, on request, accuracy) of the LM-MMSOFNN online estimator.

``run()`` (used by ``make bench``) measures, in one process on one core:

* the full ``OnlineEstimator.step`` (guard, EKF, MA, slips, mu module, gate, classifier,
  3 force modules = 12 forces, LTR, flags), median and p99 per sample, with and without
  the physics cross-check; goal <= 50 us median, i.e. >= 200x faster than the 10 ms CAN
  cycle;
* the parts: ``Conditioner.step`` and one module's ``predict_one``;
* batch ``predict`` throughput (goal >= 100,000 samples/s);
* training time of the benchmark model;
* the same step with the K-means-RBF learner when it is registered (a peer in the same
  process).

The benchmark model uses ``structure="fixed"`` with 10 rules per module, the worst case
of the default ``max_rules=10``, so the timing does not depend on how far growth went.

``python -m benchmarks.bench_estimator --accuracy`` additionally simulates the paper's runs
and a train/test mix, trains with the defaults and prints the per-wheel NRMS/RMSE/MAE
tables, mu MAE, road-type accuracy and the mu-jump response (minutes).
"""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

CAN_CYCLE_S = 0.01
WHEELS = ("fl", "fr", "rl", "rr")


def _data(n_runs: int = 3, duration: float = 20.0):
    from tireforce.simulator import simulate

    runs = [simulate("paper-sim", seed=1, duration=duration).data]
    runs.append(simulate("paper-mu-jump", seed=2, duration=duration).data)
    for k in range(max(0, n_runs - 2)):
        runs.append(simulate("iso7401-sine", seed=3 + k, duration=duration).data)
    return runs


def _bench_model(runs, learner="sofnn"):
    """The paper's structure (networks mode) with fixed-size modules."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    params = (
        {"structure": "fixed", "n_rules_init": 10, "batch_epochs": 2}
        if learner == "sofnn"
        else {"n_centers": 10}
    )
    cfg = EstimatorConfig(mode="networks", learner=learner, learner_params=params, train_stride=4)
    t0 = time.perf_counter()
    est = OnlineEstimator(config=cfg).fit(runs)
    return est, time.perf_counter() - t0


def _time_steps(est, records, repeat=1):
    times = []
    for _ in range(repeat):
        est.reset()
        for s in records:
            t0 = time.perf_counter()
            est.step(s)
            times.append(time.perf_counter() - t0)
    return np.array(times[200:])


def run() -> list[dict]:
    """Speed rows: name, value, unit, plus ratios to the CAN cycle and to peers."""
    from threadpoolctl import threadpool_limits

    from tireforce.conditioning import Conditioner
    from tireforce.contract import ESTIMATOR_INPUTS

    rows: list[dict] = []
    with threadpool_limits(1):
        runs = _data()
        est, fit_s = _bench_model(runs)
        test = runs[0]
        sensors = test[[c for c in ESTIMATOR_INPUTS if c in test.columns]]
        records = sensors.to_dict("records")
        est.predict(test.iloc[:500])  # warm the kernels
        _time_steps(est, records[:300])
        t_full = _time_steps(est, records)
        t_nc = _time_steps(est.with_settings(physics_check=False, road_decision="mu"), records)
        cond = Conditioner(est.vehicle)
        cond.reset()
        tc = []
        for s in records:
            t0 = time.perf_counter()
            cond.step(s)
            tc.append(time.perf_counter() - t0)
        tc = np.array(tc[200:])
        mod = est.modules_["dry_asphalt/fy"]
        x = np.zeros(len(mod.inputs))
        mod.predict_one(x)
        tm = []
        for _ in range(3000):
            t0 = time.perf_counter()
            mod.predict_one(x)
            tm.append(time.perf_counter() - t0)
        big = pd.concat([test] * 10, ignore_index=True)
        big["t"] = np.arange(len(big)) * 0.01
        t0 = time.perf_counter()
        est.predict(big)
        batch_s = time.perf_counter() - t0
        # the package default: the physics-first estimator (observers, fusion, posterior)
        from tireforce.pipeline import EstimatorConfig, OnlineEstimator

        t0 = time.perf_counter()
        phys = OnlineEstimator(config=EstimatorConfig()).fit(runs)
        fit_phys = time.perf_counter() - t0
        phys.predict(test.iloc[:500])
        _time_steps(phys, records[:300])
        t_phys = _time_steps(phys, records)
        t0 = time.perf_counter()
        phys.predict(big)
        batch_phys = time.perf_counter() - t0
    med = float(np.median(t_full)) * 1e6
    med_nc = float(np.median(t_nc)) * 1e6
    rows += [
        {
            "name": "step median (all stages, 12 forces, physics road decision)",
            "value": med,
            "unit": "us",
            "ratio_can_cycle": CAN_CYCLE_S * 1e6 / med,
            "goal": "<= 50 us",
        },
        {"name": "step p99", "value": float(np.percentile(t_full, 99)) * 1e6, "unit": "us"},
        {
            "name": "step median without physics check (road from mu, I1)",
            "value": med_nc,
            "unit": "us",
            "ratio_can_cycle": CAN_CYCLE_S * 1e6 / med_nc,
        },
        {
            "name": "Conditioner.step median (guard+EKF+MA)",
            "value": float(np.median(tc)) * 1e6,
            "unit": "us",
            "share_of_step": float(np.median(tc)) * 1e6 / med,
        },
        {
            "name": "module predict_one median (10 rules, 4 outputs)",
            "value": float(np.median(tm)) * 1e6,
            "unit": "us",
        },
        {
            "name": "batch predict",
            "value": len(big) / batch_s,
            "unit": "samples/s",
            "ratio_vs_step": (len(big) / batch_s) / (1e6 / med),
            "goal": ">= 100000",
        },
        {"name": "fit (3 runs x 20 s, 10 modules, fixed 10 rules)", "value": fit_s, "unit": "s"},
        {
            "name": "physics-first (default) step median",
            "value": float(np.median(t_phys)) * 1e6,
            "unit": "us",
            "ratio_vs_networks_step": float(np.median(t_phys)) * 1e6 / med,
        },
        {
            "name": "physics-first (default) step p99",
            "value": float(np.percentile(t_phys, 99)) * 1e6,
            "unit": "us",
        },
        {
            "name": "physics-first (default) batch predict",
            "value": len(big) / batch_phys,
            "unit": "samples/s",
            "ratio_vs_networks_batch": batch_s / batch_phys,
        },
        {"name": "physics-first (default) fit (3 runs x 20 s)", "value": fit_phys, "unit": "s"},
    ]
    if True:  # the paper's K-means-RBF as the learner: a peer in the same process
        with threadpool_limits(1):
            est_k, fit_k = _bench_model(runs, learner="kmeans-rbf")
            est_k.predict(test.iloc[:500])
            tk = _time_steps(est_k, records)
        rows.append(
            {
                "name": "step median, K-means-RBF learner (peer)",
                "value": float(np.median(tk)) * 1e6,
                "unit": "us",
                "ratio_sofnn_over_peer": med / (float(np.median(tk)) * 1e6),
            }
        )
    return rows


# ------------------------------------------------------------------ accuracy (optional)
def _tables(truth: pd.DataFrame, est: pd.DataFrame, skip: int = 100):
    out = {}
    for d in ("fx", "fy", "fz"):
        tab = {}
        for w in WHEELS:
            tr = truth[f"{d}_{w}"].to_numpy()[skip:]
            es = est[f"{d}_{w}"].to_numpy()[skip:]
            e = es - tr
            rmse = float(np.sqrt(np.mean(e**2)))
            tab[f"{d.capitalize()}{w}"] = {
                "NRMS (%)": 100 * rmse / float(np.max(np.abs(tr))),
                "RMSE (N)": rmse,
                "MAE (N)": float(np.mean(np.abs(e))),
            }
        out[d] = pd.DataFrame(tab)
    return out


def mu_jump_response(t, mu_true, mu_est, road_true, road_est, tol=0.05):
    """Time from the first mu change to (a) mu_est within tol of the new mu for good and
    (b) the road type right for good [s]; NaN when never."""
    t = np.asarray(t)
    k0 = int(np.argmax(np.abs(np.diff(mu_true)) > 0.05)) + 1
    new = mu_true[-1]
    ok_mu = np.abs(mu_est - new) <= tol
    ok_road = road_est == road_true
    res = []
    for ok in (ok_mu, ok_road):
        bad = np.flatnonzero(~ok[k0:])
        if len(bad) == 0:
            res.append(0.0)
        elif bad[-1] == len(ok) - k0 - 1:
            res.append(float("nan"))
        else:
            res.append(float(t[k0 + bad[-1] + 1] - t[k0]))
    return res


def accuracy(train_runs: int = 24, test_runs: int = 8, configs=None, seed=0) -> dict:
    """Train on a train-mix, score on a disjoint test-mix and the paper's runs."""
    import tempfile
    from pathlib import Path

    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.road import nearest_road
    from tireforce.simulator import generate_mix, simulate

    tmp = Path(tempfile.mkdtemp(prefix="tf-acc-"))
    train = [pd.read_parquet(p) for p in generate_mix("train-mix", train_runs, tmp / "train")]
    test = [pd.read_parquet(p) for p in generate_mix("test-mix", test_runs, tmp / "test")]
    sim = simulate("paper-sim", seed=100).data
    jump = simulate("paper-mu-jump", seed=101).data
    configs = configs or {
        "extended/default": EstimatorConfig(seed=seed),
        "paper/default": EstimatorConfig(feature_set="paper", seed=seed),
        "extended/paper-MA": EstimatorConfig(conditioning="paper", seed=seed),
    }
    results = {}
    for name, cfg in configs.items():
        t0 = time.perf_counter()
        est = OnlineEstimator(config=cfg).fit(train)
        fit_s = time.perf_counter() - t0
        res = {"fit_s": fit_s, "rules": {k: m.n_rules for k, m in est.modules_.items()}}
        names = np.array(est.road_names)
        for label, dfs in (("test-mix", test), ("paper-sim", [sim]), ("paper-mu-jump", [jump])):
            preds = [est.predict(df) for df in dfs]
            truth = pd.concat([df.iloc[100:] for df in dfs], ignore_index=True)
            pred = pd.concat([p.iloc[100:] for p in preds], ignore_index=True)
            tabs = _tables(truth, pred, skip=0)
            road_true = names[nearest_road(truth["mu"].to_numpy(), est.road_mu)]
            entry = {d: tabs[d].round(3).to_dict() for d in tabs} | {
                "mu_mae": float(np.mean(np.abs(pred["mu"] - truth["mu"]))),
                "road_accuracy": float(np.mean(pred["road_type"].to_numpy() == road_true)),
                "road_accuracy_physics_check": float(
                    np.mean(pred["road_physics"].to_numpy() == road_true)
                ),
                "mu_observable_share": float(pred["mu_observable"].mean()),
            }
            if label == "paper-mu-jump":
                p = preds[0]
                rt = names[nearest_road(jump["mu"].to_numpy(), est.road_mu)]
                entry["mu_jump_follow_s"], entry["road_jump_follow_s"] = mu_jump_response(
                    jump["t"].to_numpy(),
                    jump["mu"].to_numpy(),
                    p["mu"].to_numpy(),
                    rt,
                    p["road_type"].to_numpy(),
                )
            res[label] = entry
        results[name] = res
        print(name, json.dumps(res, default=float)[:2000], flush=True)
    return results


def _print(rows: list[dict]) -> None:
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        extra = "  ".join(
            f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in r.items()
            if k not in ("name", "value", "unit")
        )
        print(f"{r['name']:<{width}}  {r['value']:>12.3f} {r['unit']:<10} {extra}")


if __name__ == "__main__":
    if "--accuracy" in sys.argv:
        out = accuracy()
        if "--json" in sys.argv:
            path = sys.argv[sys.argv.index("--json") + 1]
            with open(path, "w") as fh:
                json.dump(out, fh, indent=1, default=float)
    else:
        _print(run())
