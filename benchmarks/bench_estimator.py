"""Speed (and, on request, accuracy) of the online estimator, against the tree before issue 10.

``run()`` (used by ``make bench``) measures the same things in two trees, each in its own
subprocess on one core (``threadpool_limits(1)``), on the same data, alternately (two
rounds: before, after, before, after): the working tree and :data:`BASELINE_COMMIT`
(``git archive`` into ``bench-output/baseline-<commit>/``, kept so that its numba cache
survives). Rows give the working tree's value, the baseline's (``before``) and their ratio:

* ``step`` on a dict sample (the default physics-first estimator and the paper's structure,
  networks mode), on the paper-sim recording: median and p99 per call [us], goal <= 20 us
  median, <= 50 us p99;
* ``predict`` on a whole recording (10 x 20 s) [samples/s], goal >= 1e6;
* the fit of the benchmark models [s] (after a warm-up fit that compiles the kernels);
* in the working tree only, the per-stage profile: each stage's ``run`` [us/sample] and
  ``step`` [us] (the ``stage_profile`` rows), and the chained step as ``step()`` runs it
  (``all stages chained``: the compiled calls of :mod:`tireforce.chain`, without the
  dict read and the ``Estimate``).

Timing and noise: the CPU is shared, so throughput and fit times are CPU time
(``time.process_time``); step latencies are wall time per call (``perf_counter``; a CPU
clock per call costs more than a step here), medians and p99 per pass of the recording,
and the mean CPU time of a step over a pass (no clock per call: the least noisy figure).
Each tree runs ``REPEATS`` passes per round; a row's value is its best pass (the least
disturbed by other load), ``spread`` the range over all passes. Numba compile time is
excluded (everything runs once before it is timed). The raw figures are written to
``bench-output/estimator-speed.json``.

The networks-mode benchmark model uses ``structure="fixed"`` with 10 rules per module, the
worst case of the default ``max_rules=10``, so the timing does not depend on how far growth
went.

``python -m benchmarks.bench_estimator --accuracy`` additionally simulates the paper's runs
and a train/test mix, trains with the defaults and prints the per-wheel NRMS/RMSE/MAE
tables, mu MAE, road-type accuracy and the mu-jump response (minutes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

CAN_CYCLE_S = 0.01
WHEELS = ("fl", "fr", "rl", "rr")
#: The tree before issue 10's speed work (the reference of every ratio).
BASELINE_COMMIT = "2b6398b"
#: Passes of the step timing and repeats of predict, per round.
REPEATS = 3
ROOT = Path(__file__).resolve().parents[1]


def _data(n_runs: int = 3, duration: float = 20.0):
    from tireforce.simulator import simulate

    runs = [simulate("paper-sim", seed=1, duration=duration).data]
    runs.append(simulate("paper-mu-jump", seed=2, duration=duration).data)
    for k in range(max(0, n_runs - 2)):
        runs.append(simulate("iso7401-sine", seed=3 + k, duration=duration).data)
    return runs


def _bench_config(mode: str, learner: str = "sofnn"):
    from tireforce.pipeline import EstimatorConfig

    if mode == "physics":
        return EstimatorConfig()
    params = (
        {"structure": "fixed", "n_rules_init": 10, "batch_epochs": 2}
        if learner == "sofnn"
        else {"n_centers": 10}
    )
    return EstimatorConfig(mode="networks", learner=learner, learner_params=params, train_stride=4)


def _bench_model(runs, learner="sofnn"):
    """The paper's structure (networks mode) with fixed-size modules; (estimator, fit wall s)."""
    from tireforce.pipeline import OnlineEstimator

    t0 = time.perf_counter()
    est = OnlineEstimator(config=_bench_config("networks", learner)).fit(runs)
    return est, time.perf_counter() - t0


def _fit_timed(cfg, runs):
    """Fit after a warm-up fit on short recordings (compiles the kernels); CPU and wall [s]."""
    from tireforce.pipeline import OnlineEstimator

    OnlineEstimator(config=cfg).fit([r.iloc[:600] for r in runs])
    c0, w0 = time.process_time(), time.perf_counter()
    est = OnlineEstimator(config=cfg).fit(runs)
    return est, time.process_time() - c0, time.perf_counter() - w0


def _time_steps(est, records, passes=REPEATS):
    """Per-call step times [us] of every pass (the first 200 samples of a pass dropped)."""
    out = []
    for _ in range(passes):
        est.reset()
        times = np.empty(len(records))
        for i, s in enumerate(records):
            t0 = time.perf_counter()
            est.step(s)
            times[i] = time.perf_counter() - t0
        out.append(times[200:] * 1e6)
    return out


def _cpu_steps(est, records, passes=REPEATS):
    """Mean CPU time of a step over each pass [us] (no clock per call: less noise)."""
    out = []
    for _ in range(passes):
        est.reset()
        t0 = time.process_time()
        for s in records:
            est.step(s)
        out.append((time.process_time() - t0) / len(records) * 1e6)
    return out


def _time_predict(est, df, repeats=REPEATS):
    """predict throughput [samples/s] of each repeat (CPU time)."""
    rates = []
    for _ in range(repeats):
        t0 = time.process_time()
        est.predict(df)
        rates.append(len(df) / (time.process_time() - t0))
    return rates


def stage_profile(est, df, records) -> dict:
    """Per-stage cost: each stage's ``run`` over ``df`` [us/sample, CPU] and ``step`` [us]."""
    from tireforce.assembly import set_present
    from tireforce.conditioning.conditioner import INPUT_FIELDS, Conditioner, sample_time
    from tireforce.sensors.guard import CHANNELS
    from tireforce.stage import allocate, run_order

    stages = est.stages_
    prof: dict[str, dict[str, float]] = {}
    best: dict[str, float] = {}
    for _ in range(REPEATS):
        for st in stages:
            st.reset()
        t0 = time.process_time()
        Z, T, present = Conditioner.sensor_arrays(df)
        set_present(stages, present)
        S = allocate(stages, len(df), INPUT_FIELDS)
        S["z"], S["t_in"] = Z, T.reshape(-1, 1)
        best["input arrays"] = min(best.get("input arrays", np.inf), time.process_time() - t0)
        for st in run_order(stages):
            t0 = time.process_time()
            st.run(S)
            best[st.name] = min(best.get(st.name, np.inf), time.process_time() - t0)
        t0 = time.process_time()
        stages[-1].frame(S, df.index)
        best["frame"] = min(best.get("frame", np.inf), time.process_time() - t0)
    for k, v in best.items():
        prof[k] = {"run_us_per_sample": v / len(df) * 1e6}
    est.reset()
    for r in records[:300]:
        est.step(r)
    est.reset()
    s = est._s
    acc: dict[str, list] = {"dict to vector": [], **{st.name: [] for st in stages}, "Estimate": []}
    for r in records:
        t0 = time.perf_counter()
        s["z"][:] = [r.get(n, np.nan) for n in CHANNELS]
        s["t_in"][0] = sample_time(r)
        acc["dict to vector"].append(time.perf_counter() - t0)
        for st in stages:
            t0 = time.perf_counter()
            st.step(s)
            acc[st.name].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        stages[-1].estimate(s)
        acc["Estimate"].append(time.perf_counter() - t0)
    for k, v in acc.items():
        prof.setdefault(k, {})["step_us_median"] = float(np.median(v[200:])) * 1e6
    # what step() runs: the stages' kernels chained into compiled calls (tireforce.chain)
    steps = getattr(est, "_steps", None)
    if steps is not None:
        est.reset()
        est.step(records[0])  # builds the chain of this stream
        steps, s = est._steps, est._s
    if steps and _takes_no_args(steps[0]):
        acc = []
        for r in records[1:]:
            s["z"][:] = [r.get(n, np.nan) for n in CHANNELS]
            s["t_in"][0] = sample_time(r)
            t0 = time.perf_counter()
            for f in steps:
                f()
            acc.append(time.perf_counter() - t0)
        prof[f"all stages chained ({len(steps)} calls)"] = {
            "step_us_median": float(np.median(acc[200:])) * 1e6
        }
    est.reset()
    return prof


def _takes_no_args(fn) -> bool:
    """Whether ``fn`` is the zero-argument callable of a chained step (not ``Stage.step``)."""
    import inspect

    try:
        return not inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def measure(data_dir: str, profile: bool = False) -> dict:
    """The speed figures of the ``tireforce`` on the path (one core), as a dict."""
    from threadpoolctl import threadpool_limits

    from tireforce.contract import ESTIMATOR_INPUTS

    paths = sorted(Path(data_dir).glob("run*.parquet"))
    runs = [pd.read_parquet(p) for p in paths]
    test = runs[0]
    records = test[[c for c in ESTIMATOR_INPUTS if c in test.columns]].to_dict("records")
    big = pd.concat([test] * 10, ignore_index=True)
    big["t"] = np.arange(len(big)) * 0.01
    res: dict = {}
    with threadpool_limits(1):
        for mode in ("physics", "networks"):
            est, fit_cpu, fit_wall = _fit_timed(_bench_config(mode), runs)
            est.predict(test.iloc[:500])  # compile the batch kernels
            _time_steps(est, records[:300], passes=1)  # and the step path
            steps = _time_steps(est, records)
            cpu = _cpu_steps(est, records)
            rates = _time_predict(est, big)
            res[mode] = {
                "step_median_us": [float(np.median(p)) for p in steps],
                "step_p99_us": [float(np.percentile(p, 99)) for p in steps],
                "step_cpu_mean_us": cpu,
                "predict_samples_per_s": rates,
                "fit_cpu_s": [fit_cpu],
                "fit_wall_s": [fit_wall],
            }
            if profile:
                res[mode]["stage_profile"] = stage_profile(est, big, records)
    return res


def baseline_tree(commit: str = BASELINE_COMMIT) -> Path:
    """The source tree of ``commit`` (``git archive``), under ``bench-output/`` (kept)."""
    dest = ROOT / "bench-output" / f"baseline-{commit}"
    if not (dest / "src" / "tireforce" / "__init__.py").exists():
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, "src"], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _measure_in(src: Path, data_dir: str, profile: bool) -> dict:
    """:func:`measure` in a subprocess running the ``tireforce`` of ``src``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), str(ROOT)]))
    env["OPENBLAS_NUM_THREADS"] = env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = "1"
    args = [sys.executable, "-m", "benchmarks.bench_estimator", "--measure", data_dir]
    if profile:
        args.append("--profile")
    proc = subprocess.run(args, env=env, capture_output=True, text=True, cwd=str(ROOT))
    if proc.returncode != 0:
        raise RuntimeError(f"measuring {src} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


#: Metrics of :func:`measure`: key, row name, unit, goal, whether higher is better.
METRICS = (
    ("step_median_us", "step median", "us", "<= 20 us", False),
    ("step_p99_us", "step p99", "us", "<= 50 us", False),
    ("step_cpu_mean_us", "step mean CPU time", "us", None, False),
    ("predict_samples_per_s", "predict", "samples/s", ">= 1e6 samples/s", True),
    ("fit_cpu_s", "fit of the benchmark model, CPU", "s", None, False),
    ("fit_wall_s", "fit of the benchmark model, wall", "s", None, False),
)


def compare(commit: str = BASELINE_COMMIT, rounds: int = 2) -> dict:
    """Both trees measured on the same data, alternately ``rounds`` times.

    Returns ``{"after": ..., "before": ...}``: per mode and metric the values of every pass
    of every round (lists), and the working tree's ``stage_profile`` (last round).
    """
    result: dict = {"baseline_commit": commit, "rounds": rounds}
    trees = {"before": baseline_tree(commit) / "src", "after": ROOT / "src"}
    with tempfile.TemporaryDirectory(prefix="tf-bench-") as tmp:
        for k, df in enumerate(_data()):
            df.to_parquet(Path(tmp) / f"run{k}.parquet")
        for r in range(rounds):
            for name, src in trees.items():
                res = _measure_in(src, tmp, profile=name == "after" and r == rounds - 1)
                acc = result.setdefault(name, {})
                for mode, figures in res.items():
                    for key, values in figures.items():
                        if key == "stage_profile":
                            acc.setdefault(mode, {})[key] = values
                        else:
                            acc.setdefault(mode, {}).setdefault(key, []).extend(values)
    return result


def rows_of(result: dict) -> list[dict]:
    """The ``make bench`` rows of :func:`compare`: the best pass of each tree (the least
    disturbed by other load on the CPU), the spread of all passes, and their ratio."""
    after, before = result["after"], result["before"]
    label = {"physics": "physics-first (default)", "networks": "networks (paper structure)"}
    rows = []
    for mode in ("physics", "networks"):
        for key, name, unit, goal, higher in METRICS:
            va, vb = after[mode][key], before[mode][key]
            best = max if higher else min
            a, b = best(va), best(vb)
            row = {
                "name": f"{label[mode]} {name}",
                "value": a,
                "unit": unit,
                "before": b,
                "speedup": (a / b) if higher else (b / a),
                "spread": f"{min(va):.4g}..{max(va):.4g}",
                "spread_before": f"{min(vb):.4g}..{max(vb):.4g}",
            }
            if goal:
                row["goal"] = goal
            rows.append(row)
        for stage, p in after[mode].get("stage_profile", {}).items():
            rows.append(
                {
                    "name": f"stage_profile {mode} {stage}",
                    "value": p.get("run_us_per_sample", float("nan")),
                    "unit": "us/sample (run)",
                    "step_us": p.get("step_us_median", float("nan")),
                }
            )
    return rows


def run() -> list[dict]:
    """Speed rows of the working tree against :data:`BASELINE_COMMIT` (module docstring)."""
    result = compare()
    out = ROOT / "bench-output" / "estimator-speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, default=float))
    return rows_of(result)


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
    if "--measure" in sys.argv:  # one tree's figures, as the last line of stdout (JSON)
        print(json.dumps(measure(sys.argv[sys.argv.index("--measure") + 1],
                                 profile="--profile" in sys.argv), default=float))  # fmt: skip
    elif "--accuracy" in sys.argv:
        out = accuracy()
        if "--json" in sys.argv:
            path = sys.argv[sys.argv.index("--json") + 1]
            with open(path, "w") as fh:
                json.dump(out, fh, indent=1, default=float)
    else:
        _print(run())
