"""Chunked `estimate` keeps memory flat in the log's length (issue 15).

A 6-minute log read in 2048-row chunks (many Parquet row groups) in a fresh process: from
the 2-minute mark to the end, neither arrow's allocations nor the Python objects nor the
resident memory may grow. Before the fix, arrow's read cache (pre-buffering) kept the
column chunks of every row group read, and the heap fragmented chunk by chunk. The child
imports pyarrow before the stream, without ``ARROW_DEFAULT_MEMORY_POOL`` (which the command
line sets): :func:`estimate_file` itself must stream with arrow's system pool.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import tireforce
from tireforce.pipeline import EstimatorConfig, OnlineEstimator
from tireforce.simulator import simulate

FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}

_CHILD = """
import gc, json, sys
import pyarrow as pa
from tireforce.io.stream import estimate_file, fix_mmap_threshold
from tireforce.pipeline import OnlineEstimator
fix_mmap_threshold()  # as `tireforce estimate` does
def rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmRSS:")) / 1024.0
est = OnlineEstimator.load(sys.argv[1])
marks = {}
def progress(done, total):
    if done in (12288, 36864 - 2048, total):  # 2 min, near the end, the end
        gc.collect()
        marks[done] = (rss(), pa.total_allocated_bytes() / 2**20, len(gc.get_objects()))
        pools.add(pa.default_memory_pool().backend_name)
pools, before = set(), pa.default_memory_pool().backend_name
estimate_file(est, sys.argv[2], sys.argv[3], chunk_rows=2048, progress=progress)
after = pa.default_memory_pool().backend_name
print(json.dumps({"pools": sorted(pools), "before": before, "after": after}))
print(json.dumps(marks))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_memory_is_flat_in_the_log_length(tmp_path):
    train = [simulate("paper-sim", seed=0, duration=8.0).data]
    est = OnlineEstimator(config=EstimatorConfig(learner_params=FAST)).fit(train)
    est.save(tmp_path / "model")
    run = simulate("paper-mu-jump", seed=3, duration=60.0).data
    run = run[[c for c in run.columns if not c.startswith("true_")]]
    dt = float(np.median(np.diff(run["t"])))
    parts = [run.assign(t=run["t"] - run["t"].iloc[0] + k * len(run) * dt) for k in range(6)]
    log = pd.concat(parts, ignore_index=True)  # 6 minutes, continuous time stamps
    assert len(log) >= 36000
    pq.write_table(
        pa.Table.from_pandas(log, preserve_index=False),
        tmp_path / "log.parquet",
        row_group_size=2048,
    )
    src = str(Path(tireforce.__file__).parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            _CHILD,
            str(tmp_path / "model"),
            str(tmp_path / "log.parquet"),
            str(tmp_path / "est.parquet"),
        ],
        env={k: v for k, v in env.items() if k != "ARROW_DEFAULT_MEMORY_POOL"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.strip().splitlines()
    pools = json.loads(lines[-2])
    # the system pool while streaming, the caller's default given back after
    assert pools["pools"] == ["system"] and pools["after"] == pools["before"], pools
    marks = {int(k): v for k, v in json.loads(lines[-1]).items()}
    (rss2, arrow2, objs2), (rss6, arrow6, objs6) = marks[12288], marks[36864 - 2048]
    # pre-buffering held ~0.1 MB per row group read: 1.5 MB over these 12 row groups
    assert arrow6 - arrow2 < 0.5, (arrow2, arrow6)
    assert objs6 - objs2 < 200, (objs2, objs6)  # nothing kept per row (rows, flags, ...)
    assert rss6 - rss2 < 3.0, (rss2, rss6)
    assert len(pq.read_table(tmp_path / "est.parquet")) == len(log)
