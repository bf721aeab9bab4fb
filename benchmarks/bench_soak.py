"""Soak: one hour at 100 Hz through ``tireforce estimate``, memory and accuracy over time.

``run()`` (used by ``make bench``):

* builds a log of ``TIREFORCE_SOAK_MINUTES`` (60) minutes at 100 Hz from 150-s simulator
  runs of four manoeuvres (new seeds each), time stamps continuous, so that every
  10-minute block holds the same mix (the seams are abrupt state changes, which the
  guard may flag); written once as Parquet, its first 10 and 30 minutes too;
* trains a small model on other runs (other seeds);
* runs the command line itself (``python -m tireforce estimate``) in a fresh subprocess on
  each length and reports its peak resident memory (``VmHWM`` of ``/proc/self/status``,
  read at exit: ``RUSAGE_CHILDREN`` would count this process's resident set, carried
  across the fork) and the real-time factor (log duration over the command's wall time,
  imports and model load included); the slope of the peak against the log length (MB per
  hour of log, between the two longest logs) and the 10-hour peak it extrapolates to
  (goal <= 300 MB, flat);
* the resident memory after importing what `estimate` on a Parquet log imports (the
  command's module, the stream, the estimator, pyarrow's Parquet reader), in a fresh
  process, and whether pandas came with it (it should not);
* reads the hour's estimate back and reports the NRMS per 10-minute block of Fx, Fy, Fz
  (mean of the four wheels, RMSE over max |truth| of the whole log) and the mu MAE, and
  the drift: last block over first (no drift means ~1).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

SEGMENT_S = 150.0
SCENARIOS = ("paper-real-serpentine", "paper-mu-jump", "iso7401-sine", "sine-sweep")
FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}
WHEELS = ("fl", "fr", "rl", "rr")
LENGTHS_MIN = (10.0, 30.0)

# the command line in this process, its peak resident memory printed at exit
_CHILD = """
import atexit, resource, runpy, sys
def mem(key):
    try:
        with open("/proc/self/status") as f:
            return next(int(l.split()[1]) for l in f if l.startswith(key + ":")) / 1024.0
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
atexit.register(lambda: print("PEAK_RSS_MB", mem("VmHWM"), file=sys.stderr))
sys.argv = ["tireforce", *sys.argv[1:]]
runpy.run_module("tireforce", run_name="__main__")
"""


# what `tireforce estimate` imports before it reads a Parquet log: the resident memory after
_IMPORTS = """
import json, sys
import tireforce.cli
import tireforce.cli.estimate
import tireforce.io.stream
import tireforce.pipeline
import pyarrow.parquet
with open("/proc/self/status") as f:
    rss = next(int(l.split()[1]) for l in f if l.startswith("VmRSS:")) / 1024.0
print(json.dumps({"rss_mb": rss, "pandas": "pandas" in sys.modules}))
"""


def import_memory() -> dict:
    """Resident memory [MB] after the estimate path's imports, and whether pandas is among
    them (a fresh process; Linux: reads /proc/self/status)."""
    import json

    res = subprocess.run(
        [sys.executable, "-c", _IMPORTS], capture_output=True, text=True, check=True
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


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


def _estimate(model: Path, inp: Path, out: Path) -> dict:
    """``tireforce estimate`` in a fresh process: its wall time and peak resident memory."""
    t0 = time.perf_counter()
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            _CHILD,
            "estimate",
            "--model",
            str(model),
            "--input",
            str(inp),
            "--out",
            str(out),
            "--force",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - t0
    peak = [float(l.split()[1]) for l in res.stderr.splitlines() if l.startswith("PEAK_RSS_MB")]
    rows = int(res.stdout.split("(")[-1].split()[0])  # "wrote OUT (N samples; ...)"
    return {"rows": rows, "wall_s": wall, "peak_rss_mb": peak[-1]}


def memory_table(res: dict) -> str:
    """Peak memory against log length (Markdown)."""
    lines = ["| log | rows | peak MB | wall | real time |", "|---|---|---|---|---|"]
    for name, r in res.items():
        lines.append(
            f"| {name} | {r['rows']} | {r['peak_rss_mb']:.0f} | {r['wall_s']:.1f} s "
            f"| {r['duration_s'] / r['wall_s']:.0f}x |"
        )
    return "\n".join(lines)


def run() -> list[dict]:
    """All rows of this benchmark."""
    from tireforce.io.tabular import write_dataset
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    minutes = float(os.environ.get("TIREFORCE_SOAK_MINUTES", 60))
    rows: list[dict] = []
    if sys.platform.startswith("linux"):
        imp = import_memory()
        rows.append(
            {
                "name": "import_rss",
                "value": imp["rss_mb"],
                "unit": "MB",
                "note": "resident after the imports of `estimate` on a Parquet log",
            }
        )
        rows.append({"name": "import_pandas", "value": int(imp["pandas"]), "unit": "-", "goal": 0})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        train = [simulate(s, seed=k, duration=20.0).data for k, s in enumerate(SCENARIOS)]
        est = OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(train)
        est.save(tmp / "model")
        del est, train
        t0 = time.perf_counter()
        truth = build_log(minutes)
        truth = truth[truth["t"] < minutes * 60.0 - 1e-9].reset_index(drop=True)
        rows.append({"name": "build_log", "value": time.perf_counter() - t0, "unit": "s"})
        lengths = [m for m in LENGTHS_MIN if m < minutes] + [minutes]
        res = {}
        for m in lengths:
            part = truth[truth["t"] < m * 60.0 - 1e-9] if m < minutes else truth
            write_dataset(part, tmp / f"log_{m:.0f}min.parquet")
            dur = float(part["t"].iloc[-1] - part["t"].iloc[0])
            del part
            name = f"{m:.0f}min"
            r = _estimate(
                tmp / "model", tmp / f"log_{m:.0f}min.parquet", tmp / f"est_{name}.parquet"
            )
            r["duration_s"] = dur
            res[name] = r
            rows.append({"name": f"peak_rss_{name}", "value": r["peak_rss_mb"], "unit": "MB"})
            rows.append(
                {
                    "name": f"real_time_factor_{name}",
                    "value": dur / r["wall_s"],
                    "unit": "x",
                    "note": "command wall time, imports and model load included",
                }
            )
        peaks = np.array([res[f"{m:.0f}min"]["peak_rss_mb"] for m in lengths])
        hours = np.array(lengths) / 60.0
        # the slope between the two longest logs: a 10-minute log fits in one 65,536-row
        # chunk and misses the transients of the chunks after the first
        slope = float(np.diff(peaks[-2:])[0] / np.diff(hours[-2:])[0]) if len(lengths) > 1 else 0.0
        rows.append(
            {
                "name": "peak_rss_slope",
                "value": slope,
                "unit": "MB/h of log",
                "goal": "~0 (flat)",
                "note": f"between {lengths[-2]:.0f} and {lengths[-1]:.0f} min"
                if len(lengths) > 1
                else "one length",
            }
        )
        rows.append(
            {
                "name": "peak_rss_10h_extrapolated",
                "value": float(peaks[-1] + slope * (10.0 - hours[-1])),
                "unit": "MB",
                "goal": "<= 300 MB",
            }
        )
        print(memory_table(res), flush=True)
        long_name = f"{minutes:.0f}min"
        est_df = pd.read_parquet(tmp / f"est_{long_name}.parquet")
        t = est_df["t"].to_numpy()
        blocks = np.arange(0.0, t[-1], 600.0)
        for d in ("fx", "fy", "fz"):
            cols = [f"{d}_{w}" for w in WHEELS]
            err = est_df[cols].to_numpy() - truth[cols].to_numpy()
            scale = np.max(np.abs(truth[cols].to_numpy()), axis=0)
            per_block = []
            for b0 in blocks:
                m = (t >= b0) & (t < b0 + 600.0)
                per_block.append(
                    100 * float(np.mean(np.sqrt(np.mean(err[m] ** 2, axis=0)) / scale))
                )
                rows.append(
                    {
                        "name": f"nrms_{d}_{int(b0 // 60):03d}min",
                        "value": per_block[-1],
                        "unit": "%",
                    }
                )
            rows.append(
                {
                    "name": f"nrms_{d}_drift",
                    "value": per_block[-1] / per_block[0],
                    "unit": "x",
                    "goal": "~1 (last 10-min block over the first)",
                }
            )
        mae = np.abs(est_df["mu"].to_numpy() - truth["mu"].to_numpy())
        for b0 in blocks:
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
