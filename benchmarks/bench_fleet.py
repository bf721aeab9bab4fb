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
5. runs the 2-worker batch again with one log per task (24 tasks) and with 8 logs per task
   (3 tasks): the driver's CPU time (client and scheduler) is then split into a cost per
   task and a cost per log;
6. projects, on paper, 1000 h of such logs on 100 workers (see ``docs/fleet.md``): 100
   workers on cores of their own, each log costing its measured CPU time in a worker plus
   the measured gap between logs, against the one driver's time (tasks x cost per task +
   logs x cost per log), with one log per task and with the grouping ``tireforce batch``
   uses (:mod:`tireforce.fleet.grouping`). It is a projection, not a measurement.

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


def _timed_batch(
    model: Path, root: Path, addr: str, out: Path, logs_per_task: int | None = None
) -> dict:
    """One batch of the bench logs into a fresh folder: phase time and per-log records
    (tasks grouped as ``tireforce batch`` groups them, or ``logs_per_task`` logs each)."""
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
        logs_per_task=logs_per_task,
        on_plan=on_plan,
        on_result=on_result,
        on_progress=lambda log_id, rows: None,  # as the CLI: one progress event per log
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
        "bytes": sum(Path(r["path"]).stat().st_size for r in recs),
    }


def _cluster_runs(model: Path, root: Path) -> tuple[dict, float]:
    """Best of REPEATS batches on warm clusters of 1 and 2 workers, run alternately; and on
    the 2-worker cluster with one log per task and with 8 logs per task (the driver's
    CPU per task and per log)."""
    from tireforce.fleet.cluster import local_cluster as local

    t0 = time.perf_counter()
    with local(2) as c2:
        start = time.perf_counter() - t0
        with local(1) as c1:
            clusters = {1: c1, 2: c2}
            for w, c in clusters.items():  # warm: numba caches and the model plugin
                _timed_batch(model, root, c.scheduler_address, root / f"warm-{w}")
            runs: dict = {1: [], 2: [], "1 per task": [], "8 per task": []}
            for k in range(REPEATS):
                for w, c in clusters.items():
                    runs[w].append(
                        _timed_batch(model, root, c.scheduler_address, root / f"o{w}-{k}")
                    )
                for name, lpt in (("1 per task", 1), ("8 per task", 8)):
                    runs[name].append(
                        _timed_batch(model, root, c2.scheduler_address, root / f"g{lpt}-{k}", lpt)
                    )
            # the driver process's CPU while idle (both clusters up, as during the runs)
            time.sleep(0.5)
            c0, w0 = time.process_time(), time.perf_counter()
            time.sleep(2.0)
            idle = (time.process_time() - c0) / (time.perf_counter() - w0)
    best = {w: min(r, key=lambda x: x["phase"]) for w, r in runs.items()}
    for name in ("1 per task", "8 per task"):  # the driver's CPU beyond its idle load
        for r in runs[name]:
            r["driver_busy"] = r["driver_cpu"] - idle * r["phase"]
        best[name]["driver_busy"] = min(r["driver_busy"] for r in runs[name])
    best["idle_cpu_per_s"] = idle
    return best, start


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
        if w not in (1, 2):
            continue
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
            "name": "  of it between logs (phase - sum of the logs' wall time)",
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
            "name": "driver + scheduler CPU per log (2 workers, grouped)",
            "value": res[2]["driver_cpu"] / n_logs,
            "unit": "s",
        }
    )
    rows.append(
        {
            "name": "driver + scheduler CPU per log (2 workers, 1 log per task)",
            "value": res["1 per task"]["driver_cpu"] / n_logs,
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
    # the driver's CPU beyond its idle load = a per task + b per log (24 and 3 tasks)
    idle = res["idle_cpu_per_s"]
    rows.append(
        {
            "name": "driver process CPU while idle (two local clusters)",
            "value": idle,
            "unit": "s/s",
        }
    )
    d1, d8 = res["1 per task"]["driver_busy"], res["8 per task"]["driver_busy"]
    per_task = max((d1 - d8) / (n_logs - n_logs / 8), 0.0)
    per_log_driver = max((d8 - per_task * n_logs / 8) / n_logs, 0.0)
    rows.append(
        {
            "name": "driver + scheduler CPU per task (2 workers)",
            "value": per_task,
            "unit": "s",
            "how": "(busy CPU with 24 tasks - with 3 tasks) / 21; busy = CPU - idle x phase",
        }
    )
    rows.append(
        {
            "name": "driver + scheduler CPU per log beyond its task",
            "value": per_log_driver,
            "unit": "s",
        }
    )
    rows.append(
        {
            "name": "phase, 2 workers: 1 log per task / 8 logs per task",
            "value": res["1 per task"]["phase"] / res["8 per task"]["phase"],
            "unit": "x",
            "phase_1_s": res["1 per task"]["phase"],
            "phase_8_s": res["8 per task"]["phase"],
        }
    )
    from tireforce.fleet.grouping import task_count

    fleet_samples = FLEET_HOURS * 3600.0 * RATE_HZ
    samples_per_log = n_rows / n_logs
    fleet_logs = fleet_samples / samples_per_log
    log_bytes = res[2]["bytes"] / n_logs
    # a worker on a core of its own: a log costs its task CPU plus the gap between logs
    per_log = (res[1]["task_cpu"] + max(0.0, res[1]["phase"] - res[1]["task_wall"])) / n_logs
    for label, lpt in (("1 log per task", 1), ("grouped by size", None)):
        n_tasks = (
            fleet_logs
            if lpt == 1
            else task_count([int(log_bytes)] * int(fleet_logs), WORKERS_PROJECTED)
        )
        t_workers = fleet_logs * per_log / WORKERS_PROJECTED
        # the idle load keeps its share of the driver's core
        t_driver = (n_tasks * per_task + fleet_logs * per_log_driver) / (1.0 - idle)
        wall = max(t_workers, t_driver)
        rows.append(
            {
                "name": f"PROJECTION 1000 h at 100 Hz on 100 workers, {label}",
                "value": wall / 60.0,
                "unit": "min",
                "goal": "< 10",
                "how": (
                    f"max(workers {t_workers / 60:.3g} min, driver {t_driver / 60:.3g} min) for "
                    f"{fleet_logs:.0f} logs of {samples_per_log:.0f} samples in {n_tasks:.0f} tasks"
                ),
                "samples_per_s": fleet_samples / wall,
            }
        )
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
