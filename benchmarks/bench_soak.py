"""Soak: one hour at 100 Hz through the streaming ``estimate``, memory and accuracy over time.

``run()`` (used by ``make bench``):

* builds a log of ``TIREFORCE_SOAK_MINUTES`` (60) minutes from 2-minute simulator runs of
  several manoeuvres and seeds, time stamps continuous (the seams are abrupt state changes,
  which the guard may flag), written once as Parquet;
* trains a small model on other runs (other seeds);
* runs :func:`tireforce.io.stream.estimate_file` in a fresh subprocess on the first 10
  minutes and on the whole log and reports each one's peak resident memory
  (``VmHWM`` of ``/proc/self/status``; ``resource.getrusage`` max RSS elsewhere), its
  resident memory after the imports and after loading the model, and the real-time
  factor; prints the memory-vs-length table; flat memory means the two peaks match (goal
  <= 300 MB for a 10-hour log, which does not fit a bench run: extrapolated from the
  slope);
* reads the estimate back and reports the per-10-minute NRMS of Fx, Fy, Fz (mean of the
  four wheels, RMSE over max |truth| of the whole log) and the mu MAE: no drift means
  the blocks stay level.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

SEGMENT_S = 120.0
SCENARIOS = ("paper-real-serpentine", "paper-mu-jump", "iso7401-sine", "sine-sweep")
FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}
WHEELS = ("fl", "fr", "rl", "rr")

_CHILD = """
import json, resource, sys, time
def mem(key):
    # VmHWM / VmRSS: this process's own memory (ru_maxrss would also count the parent's
    # resident set, which Linux carries across the fork + exec that started this process)
    try:
        with open("/proc/self/status") as f:
            return next(int(l.split()[1]) for l in f if l.startswith(key + ":")) / 1024.0
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
base = mem("VmRSS")
from tireforce.io.stream import estimate_file
from tireforce.pipeline import OnlineEstimator
imported = mem("VmRSS")
est = OnlineEstimator.load(sys.argv[1])
loaded = mem("VmRSS")
t0 = time.perf_counter()
s = estimate_file(est, sys.argv[2], sys.argv[3], force=True)
wall = time.perf_counter() - t0
print(json.dumps({"rows": s.rows, "wall_s": wall, "peak_rss_mb": mem("VmHWM"),
                  "rss_python_mb": base, "rss_import_mb": imported, "rss_load_mb": loaded}))
"""


def build_log(minutes: float, seed0: int = 100) -> pd.DataFrame:
    """Concatenated simulator runs with continuous time stamps."""
    from tireforce.simulator import simulate

    parts = []
    t_next = 0.0
    n_seg = int(np.ceil(minutes * 60.0 / SEGMENT_S))
    for k in range(n_seg):
        df = simulate(SCENARIOS[k % len(SCENARIOS)], seed=seed0 + k, duration=SEGMENT_S).data
        df = df.drop(columns=[c for c in df.columns if c.startswith("true_")])
        df["t"] = df["t"] - df["t"].iloc[0] + t_next
        t_next = float(df["t"].iloc[-1]) + float(np.median(np.diff(df["t"])))
        parts.append(df)
    return pd.concat(parts, ignore_index=True)


def memory_table(res: dict) -> str:
    """Memory against log length (Markdown): python, after imports, after loading, peak."""
    lines = [
        "| log | rows | python MB | + imports MB | + model MB | peak MB | real time |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in res.items():
        lines.append(
            f"| {name} | {r['rows']} | {r['rss_python_mb']:.0f} | {r['rss_import_mb']:.0f} "
            f"| {r['rss_load_mb']:.0f} | {r['peak_rss_mb']:.0f} | {r['wall_s']:.1f} s |"
        )
    return "\n".join(lines)


def _estimate(model: Path, inp: Path, out: Path) -> dict:
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, str(model), str(inp), str(out)],
        env={**os.environ, "ARROW_DEFAULT_MEMORY_POOL": "system"},  # as `tireforce` sets it
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def run() -> list[dict]:
    """All rows of this benchmark."""
    from tireforce.io.tabular import write_dataset
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    minutes = float(os.environ.get("TIREFORCE_SOAK_MINUTES", 60))
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        train = [simulate(s, seed=k, duration=20.0).data for k, s in enumerate(SCENARIOS)]
        est = OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(train)
        est.save(tmp / "model")
        t0 = time.perf_counter()
        log = build_log(minutes)
        rows.append({"name": "build_log", "value": time.perf_counter() - t0, "unit": "s"})
        short = log[log["t"] < 600.0]
        write_dataset(short, tmp / "short.parquet")
        write_dataset(log, tmp / "long.parquet")
        truth = log
        del log
        res = {}
        for name, path, dur in (
            ("10min", tmp / "short.parquet", float(short["t"].iloc[-1])),
            (f"{minutes:.0f}min", tmp / "long.parquet", float(truth["t"].iloc[-1])),
        ):
            r = _estimate(tmp / "model", path, tmp / f"est_{name}.parquet")
            res[name] = r
            rows.append({"name": f"peak_rss_{name}", "value": r["peak_rss_mb"], "unit": "MB"})
            rows.append(
                {"name": f"real_time_factor_{name}", "value": dur / r["wall_s"], "unit": "x"}
            )
        long_name = f"{minutes:.0f}min"
        r10, rl = res["10min"], res[long_name]
        for key in ("rss_python_mb", "rss_import_mb", "rss_load_mb"):
            rows.append({"name": key[:-3], "value": r10[key], "unit": "MB"})
        growth = rl["peak_rss_mb"] - r10["peak_rss_mb"]
        rows.append(
            {
                "name": "peak_rss_growth",
                "value": growth,
                "unit": "MB",
                "goal": "~0 (flat); <= 300 MB total for a 10-hour log",
            }
        )
        # a 10-hour log does not fit a bench run: extrapolated from the slope 10 min -> long
        slope = growth / max(minutes - 10.0, 1e-9)
        rows.append(
            {
                "name": "peak_rss_10h_extrapolated",
                "value": rl["peak_rss_mb"] + slope * (600.0 - minutes),
                "unit": "MB",
                "note": f"linear from 10 and {minutes:.0f} min ({slope:.2f} MB/min)",
            }
        )
        print(memory_table(res), flush=True)
        est_df = pd.read_parquet(tmp / f"est_{long_name}.parquet")
        t = est_df["t"].to_numpy()
        for d in ("fx", "fy", "fz"):
            cols = [f"{d}_{w}" for w in WHEELS]
            err = est_df[cols].to_numpy() - truth[cols].to_numpy()
            scale = np.max(np.abs(truth[cols].to_numpy()), axis=0)
            for b0 in np.arange(0.0, t[-1], 600.0):
                m = (t >= b0) & (t < b0 + 600.0)
                nrms = float(np.mean(np.sqrt(np.mean(err[m] ** 2, axis=0)) / scale))
                rows.append(
                    {"name": f"nrms_{d}_{int(b0 // 60):03d}min", "value": 100 * nrms, "unit": "%"}
                )
        mae = np.abs(est_df["mu"].to_numpy() - truth["mu"].to_numpy())
        for b0 in np.arange(0.0, t[-1], 600.0):
            m = (t >= b0) & (t < b0 + 600.0)
            rows.append(
                {
                    "name": f"mu_mae_{int(b0 // 60):03d}min",
                    "value": float(mae[m].mean()),
                    "unit": "-",
                }
            )
        rows.append(
            {
                "name": "nan_out",
                "value": int((~np.isfinite(est_df.select_dtypes("number"))).sum().sum()),
                "unit": "-",
            }
        )
    for r in rows:
        r.setdefault("benchmark", "soak")
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
