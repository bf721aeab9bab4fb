"""Training time of the demo's models, cold and warm, against the tree before issue 10's work.

``run()`` (used by ``make bench``; ``python -m benchmarks.bench_training`` prints the rows)
simulates the demo's training mix (``tireforce demo``: 20 runs of ``train-mix``, seed 0;
``TIREFORCE_BENCH_TRAIN_RUNS`` for fewer) and trains on it, in the working tree and in
:data:`BASELINE_COMMIT` (``git archive`` into ``bench-output/baseline-<commit>/``), each
training in a fresh subprocess:

* the paper's structure (``mode="networks"``, the demo's "training tireforce"), and
* the physics-first default (the demo's "training the physics-first estimator"),

each *cold* (an empty numba cache, ``NUMBA_CACHE_DIR`` a new folder: a fresh clone's first
run, compiling every kernel it calls) and then *warm* (the same cache folder again). The
working tree trains with ``workers=2`` (the demo's ``--workers`` default: the force modules'
fits over two processes); the baseline has no such argument and trains in one process.

Rows: per mode and cache state the CPU time (the process and its children,
``resource.getrusage``) and the wall time of the ``fit`` call [s], the working tree's value,
the baseline's (``before``) and their ratio (``speedup``), with the numba compile time
(CPU, from numba's compile events, in the parent process) beside them. The goal of issue 10
(<= 60 s on 2 cores) is on the networks-mode wall time. The CPU is shared: wall times depend
on the load average (recorded beside the module by ``benchmarks.run``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
#: The tree before issue 10's training-speed work (the reference of every ratio).
BASELINE_COMMIT = "a5150dc"
MODES = ("networks", "physics")
GOAL = {"networks": "<= 60 s wall on 2 cores"}


def measure(data_dir: str, mode: str, workers: int) -> dict:
    """Fit the demo's ``mode`` model on the runs of ``data_dir`` in this process.

    Returns CPU (this process and its children) and wall time of the fit [s] and the numba
    compile CPU time of this process [s].
    """
    import inspect
    import resource
    import time

    from numba.core import event

    from tireforce.io.tabular import read_dataset
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    compile_s = [0.0]

    class _Compiles(event.Listener):
        def __init__(self):
            self.depth, self.t0 = 0, 0.0

        def on_start(self, ev):
            if self.depth == 0:
                self.t0 = time.process_time()
            self.depth += 1

        def on_end(self, ev):
            self.depth -= 1
            if self.depth == 0:
                compile_s[0] += time.process_time() - self.t0

    event.register("numba:compile", _Compiles())
    train = [
        read_dataset(p, require_truth=True)[0] for p in sorted(Path(data_dir).glob("*.parquet"))
    ]
    cfg = (
        EstimatorConfig(mode="networks", seed=0) if mode == "networks" else EstimatorConfig(seed=0)
    )
    est = OnlineEstimator(config=cfg)
    kwargs = {"workers": workers} if "workers" in inspect.signature(est.fit).parameters else {}

    def cpu():
        own = resource.getrusage(resource.RUSAGE_SELF)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    c0, w0 = cpu(), time.perf_counter()
    est.fit(train, **kwargs)
    return {
        "cpu_s": cpu() - c0,
        "wall_s": time.perf_counter() - w0,
        "compile_cpu_s": compile_s[0],
        "workers": kwargs.get("workers", 1),
        "load_average": list(os.getloadavg()),
    }


def _measure_in(src: Path, data_dir: str, mode: str, workers: int, cache: str) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), str(ROOT)]))
    env["OPENBLAS_NUM_THREADS"] = env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = "1"
    env["NUMBA_CACHE_DIR"] = cache
    args = [sys.executable, "-m", "benchmarks.bench_training", "--measure", data_dir, mode]
    args.append(str(workers))
    proc = subprocess.run(args, env=env, capture_output=True, text=True, cwd=str(ROOT))
    if proc.returncode != 0:
        raise RuntimeError(f"training in {src} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(commit: str = BASELINE_COMMIT, runs: int | None = None) -> dict:
    """Both trees, both modes, cold then warm, on the demo's training mix."""
    from benchmarks.bench_estimator import baseline_tree
    from tireforce.simulator import generate_mix

    runs = int(runs or os.environ.get("TIREFORCE_BENCH_TRAIN_RUNS", 20))
    trees = {"before": (baseline_tree(commit) / "src", 1), "after": (ROOT / "src", 2)}
    result: dict = {"baseline_commit": commit, "train_runs": runs}
    with tempfile.TemporaryDirectory(prefix="tf-bench-train-") as tmp:
        data = Path(tmp) / "train-mix"
        generate_mix("train-mix", runs, data, seed=0, workers=2)
        for name, (src, workers) in trees.items():
            for mode in MODES:
                cache = tempfile.mkdtemp(prefix="numba-", dir=tmp)  # empty: cold
                for state in ("cold", "warm"):
                    res = _measure_in(src, str(data), mode, workers, cache)
                    result.setdefault(name, {}).setdefault(mode, {})[state] = res
    return result


def rows_of(result: dict) -> list[dict]:
    """The ``make bench`` rows of :func:`compare` (module docstring)."""
    after, before = result["after"], result["before"]
    label = {"networks": "networks (paper structure, the demo model)", "physics": "physics-first"}
    rows = []
    for mode in MODES:
        for state in ("cold", "warm"):
            a, b = after[mode][state], before[mode][state]
            for key, what in (("wall_s", "wall"), ("cpu_s", "CPU")):
                row = {
                    "name": f"fit {label[mode]}, {state} cache, {what}",
                    "value": a[key],
                    "unit": "s",
                    "before": b[key],
                    "speedup": b[key] / a[key],
                    "compile_cpu_s": a["compile_cpu_s"],
                    "compile_cpu_s_before": b["compile_cpu_s"],
                    "workers": a["workers"],
                }
                if key == "wall_s" and mode in GOAL:
                    row["goal"] = GOAL[mode]
                rows.append(row)
    return rows


def run() -> list[dict]:
    """Training-time rows of the working tree against :data:`BASELINE_COMMIT`."""
    result = compare()
    out = ROOT / "bench-output" / "training-speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, default=float))
    return rows_of(result)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--measure":
        print(json.dumps(measure(sys.argv[2], sys.argv[3], int(sys.argv[4]))))
    else:
        for r in run():
            print(json.dumps(r, default=float))
