"""Throughput of ``tireforce batch`` on a local Dask cluster, and a projection to 100 workers.

``run()`` (used by ``make bench``):

1. simulates four 60 s runs at 100 Hz, writes them as 24 vendor-style MDF4 logs (each run
   six times under different names) and trains a small model;
2. times :func:`tireforce.fleet.estimate_log` on every log in this process (read + estimate,
   no Dask): the compute a log costs;
3. runs the batch on a warm ``LocalCluster`` of 1 and of 2 single-threaded worker processes
   (each warmed up on two other logs first, so numba loading and the model plugin are not in
   the timing) and times the estimation phase: from the plan to the last log's record;
4. reports logs/s and samples/s for 1 and 2 workers, the speed-up, the overhead per log
   (1-worker phase time minus the in-process compute, per log: scheduling, task transfer,
   partition and status writes) and the fixed costs (cluster start, summary + page);
5. projects, on paper, the throughput of 100 workers from those figures (see
   ``docs/fleet.md``): 100 workers on cores of their own, each log costing its measured
   task CPU time plus the measured gap between tasks, capped by the one driver, whose
   measured CPU time per log (client and scheduler) bounds the logs per second. It is a
   projection, not a measurement.

The goals of the fleet issue are a speed-up >= 1.8 from 1 to 2 workers on 2 cores and an
overhead <= 0.2 s per log. On a shared machine the measured speed-up depends on the other
load (``os.getloadavg()`` is reported beside it); a CPU-based estimate for two free cores is
given too: the two workers then share the cores only with the driver and its scheduler, whose
CPU time per log is measured.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

N_RUNS = 4
COPIES = 6
REPEATS = 4
DURATION_S = 60.0
WORKERS_PROJECTED = 100
FLEET_HOURS = 1000.0
RATE_HZ = 100.0
CHANNELS = Path(__file__).resolve().parents[1] / "tests" / "fleet" / "vendor-mf4.toml"
FAST_SOFNN = {"n_rules_init": 3, "max_rules": 5, "lm_every": 40, "batch_epochs": 2, "window": 100}


def _setup(root: Path):
    from tireforce.contract import ESTIMATOR_INPUTS
    from tireforce.io import load_channel_map, write_mdf
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    cm = load_channel_map(CHANNELS)
    scenarios = ("iso7401-sine", "paper-sim", "paper-mu-jump", "sine-sweep")
    for k, sc in enumerate(scenarios[:N_RUNS]):
        d = simulate(sc, seed=100 + k, duration=DURATION_S).data
        s = d[[c for c in ESTIMATOR_INPUTS if c in d.columns]]
        for c in range(COPIES):
            write_mdf(s, root / "logs" / f"run{k}_{c}.mf4", channels=cm)
        if k == 0:
            write_mdf(s, root / "warm" / "w0.mf4", channels=cm)
            write_mdf(s, root / "warm" / "w1.mf4", channels=cm)
    train = [
        simulate("paper-sim", seed=1, duration=8.0).data,
        simulate("paper-mu-jump", seed=2, duration=8.0).data,
    ]
    cfg = EstimatorConfig(learner_params=FAST_SOFNN, train_stride=4, min_road_samples=100)
    return OnlineEstimator(config=cfg).fit(train).save(root / "model"), cm


def _in_process(model: Path, logs: list[Path], cm) -> tuple[float, int]:
    from tireforce.fleet import estimate_log
    from tireforce.pipeline import OnlineEstimator

    est = OnlineEstimator.load(model)
    estimate_log(est, logs[0], channels=cm)  # warm (numba cache)
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        rows = sum(len(estimate_log(est, p, channels=cm)[0]) for p in logs)
        times.append(time.perf_counter() - t0)
    return min(times), rows


def _timed_batch(model: Path, root: Path, addr: str, out: Path) -> dict:
    """One batch of the bench logs into a fresh folder: phase time and per-log records."""
    from tireforce.fleet import run_batch

    marks: dict[str, float] = {}
    recs: list[dict] = []

    def on_plan(_bp):
        marks["plan"] = time.perf_counter()
        marks["cpu0"] = time.process_time()

    def on_result(rec):
        marks["last"] = time.perf_counter()
        marks["cpu1"] = time.process_time()
        recs.append(rec)

    t1 = time.perf_counter()
    summary = run_batch(
        model,
        str(root / "logs" / "*.mf4"),
        out,
        channels=CHANNELS,
        scheduler=addr,
        on_plan=on_plan,
        on_result=on_result,
    )
    total = time.perf_counter() - t1
    assert (summary["status"] == "done").all(), summary["error"].dropna().tolist()
    return {
        "phase": marks["last"] - marks["plan"],
        "total": total,
        "rows": int(summary["rows"].sum()),
        "logs": len(summary),
        "task_wall": sum(r["elapsed_s"] for r in recs),
        "task_cpu": sum(r["cpu_s"] for r in recs),
        "driver_cpu": marks["cpu1"] - marks["cpu0"],
    }


def _cluster_runs(model: Path, root: Path) -> tuple[dict[int, dict], float]:
    """Best of REPEATS batches on warm clusters of 1 and 2 workers, run alternately."""
    from tireforce.fleet.cluster import local_cluster as local

    t0 = time.perf_counter()
    with local(2) as c2:
        start = time.perf_counter() - t0
        with local(1) as c1:
            clusters = {1: c1, 2: c2}
            for w, c in clusters.items():  # warm: numba caches and the model plugin
                _timed_batch(model, root, c.scheduler_address, root / f"warm-{w}")
            runs: dict[int, list[dict]] = {1: [], 2: []}
            for k in range(REPEATS):
                for w, c in clusters.items():
                    runs[w].append(
                        _timed_batch(model, root, c.scheduler_address, root / f"o{w}-{k}")
                    )
    return {w: min(r, key=lambda x: x["phase"]) for w, r in runs.items()}, start


def run() -> list[dict]:
    """Rows: logs/s and samples/s at 1 and 2 workers, speed-up, overhead, projection."""
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="tireforce-bench-fleet-") as tmp:
        root = Path(tmp)
        model, cm = _setup(root)
        logs = sorted((root / "logs").glob("*.mf4"))
        t_seq, n_rows = _in_process(model, logs, cm)
        n_logs = len(logs)
        rows.append(
            {
                "name": "in-process estimate_log (read MF4 + estimate)",
                "value": n_rows / t_seq,
                "unit": "samples/s",
                "per_log_s": t_seq / n_logs,
            }
        )
        res, start = _cluster_runs(model, root)
    load = os.getloadavg()[0]
    for w, r in res.items():
        rows.append(
            {
                "name": f"batch, {w} worker(s): logs/s",
                "value": r["logs"] / r["phase"],
                "unit": "logs/s",
                "logs": r["logs"],
                "phase_s": r["phase"],
            }
        )
        rows.append(
            {
                "name": f"batch, {w} worker(s): samples/s",
                "value": r["rows"] / r["phase"],
                "unit": "samples/s",
            }
        )
    speedup = res[1]["phase"] / res[2]["phase"]
    rows.append(
        {
            "name": "speed-up 1 -> 2 workers",
            "value": speedup,
            "unit": "x",
            "goal": ">= 1.8",
            "loadavg_1min": load,
        }
    )
    overhead = (res[1]["phase"] - t_seq) / n_logs
    rows.append(
        {
            "name": "overhead per log (1 worker - in-process)",
            "value": overhead,
            "unit": "s",
            "goal": "<= 0.2",
        }
    )
    rows.append(
        {
            "name": "  of it between tasks (phase - task wall)",
            "value": (res[1]["phase"] - res[1]["task_wall"]) / n_logs,
            "unit": "s",
        }
    )
    rows.append(
        {
            "name": "task CPU per log in a worker",
            "value": res[1]["task_cpu"] / n_logs,
            "unit": "s",
            "in_process_wall_per_log_s": t_seq / n_logs,
        }
    )
    rows.append(
        {
            "name": "driver + scheduler CPU per log (2 workers)",
            "value": res[2]["driver_cpu"] / n_logs,
            "unit": "s",
        }
    )
    # on two free cores the workers would share them with the driver and scheduler only
    cpu_task = res[1]["task_cpu"] / n_logs
    bound = 2.0 / (1.0 + res[2]["driver_cpu"] / n_logs / cpu_task)
    rows.append(
        {
            "name": "speed-up 1 -> 2 on two free cores (CPU-based estimate)",
            "value": min(2.0, bound),
            "unit": "x",
            "how": "2 / (1 + driver CPU / task CPU per log)",
        }
    )
    rows.append({"name": "local cluster start (2 workers)", "value": start, "unit": "s"})
    rows.append(
        {
            "name": "per batch: hashing, plan, summary, page (24 logs)",
            "value": res[2]["total"] - res[2]["phase"],
            "unit": "s",
        }
    )
    fleet_samples = FLEET_HOURS * 3600.0 * RATE_HZ
    # a worker on a core of its own: a log costs its task CPU plus the gap between tasks
    per_log = (res[1]["task_cpu"] + max(0.0, res[1]["phase"] - res[1]["task_wall"])) / n_logs
    samples_per_log = n_rows / n_logs
    rate_workers = WORKERS_PROJECTED * samples_per_log / per_log
    # the one driver (client + scheduler) handles every log: its CPU per log caps the rate
    rate_driver = samples_per_log / (res[2]["driver_cpu"] / n_logs)
    rate_100 = min(rate_workers, rate_driver)
    rows.append(
        {
            "name": "PROJECTION 100 workers: samples/s",
            "value": rate_100,
            "unit": "samples/s",
            "how": (
                f"min(100 workers x {samples_per_log / per_log:.4g}, driver cap "
                f"{rate_driver:.4g}) for {samples_per_log:.0f}-sample logs"
            ),
        }
    )
    rows.append(
        {
            "name": "PROJECTION 1000 h at 100 Hz on 100 workers",
            "value": fleet_samples / rate_100 / 60.0,
            "unit": "min",
            "goal": "< 10",
        }
    )
    # log length from which the driver is no longer the cap
    rows.append(
        {
            "name": "PROJECTION: driver not the cap for logs longer than",
            "value": WORKERS_PROJECTED * res[2]["driver_cpu"] / res[1]["task_cpu"] * DURATION_S,
            "unit": "s",
            "how": "100 x driver CPU / task CPU per log x log length",
        }
    )
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
