"""`make bench`: run the speed benchmarks and write the committed ``results/bench.json``.

Each ``benchmarks/bench_*.py`` module exposes ``run() -> list[dict]`` with rows
``{"benchmark", "name", "value", "unit", ...}`` (ratios to peers measured in the same process
are rows too). ``python -m benchmarks.run`` runs the speed benchmarks (:data:`SPEED`) one after
another and writes one entry per module into ``results/bench.json``: its rows, wall and CPU
time, the git commit, the date, the machine (CPU model, cores, load average before and after),
the Python, numpy, scipy and numba versions and the configuration (the ``TIREFORCE_*`` and
thread environment variables). ``python -m benchmarks.run sofnn io`` re-measures only those
modules and keeps the other entries of the file. The tables of ``docs/`` are generated from
that file (``make docs-tables``).

The accuracy studies write results files of their own, each by one command, and are not run
here unless named (:data:`STUDIES`; naming one here also rewrites its own file):
``python -m benchmarks.bench_observers`` (``results/observers.json``), ``bench_sideslip``
(``results/sideslip.json``), ``bench_friction`` (``results/friction.json``),
``bench_integrate`` (``results/integrate.json``; no ``run()``, so only by its own command),
``benchmarks.fault_matrix`` (``make faults``, ``results/faults.json``) and
``bench_reproduction`` (prints its tables; no committed file).

Speed goals are reported here as ratios, never asserted in unit tests. Timings depend on the
machine and its load: the load average is in the file beside every module.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "bench.json"
SPEED = ("simulator", "sofnn", "estimator", "training", "io", "fleet", "soak")
STUDIES = ("observers", "sideslip", "friction", "integrate", "reproduction")
ENV_KEYS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _git() -> dict:
    def git(*args):
        try:
            out = subprocess.run(
                ["git", *args], cwd=ROOT, capture_output=True, text=True, check=True, timeout=10
            )
            return out.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return None

    status = git("status", "--porcelain", "src", "benchmarks")
    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(status)}


def _cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "numba", "pandas", "tireforce"):
        try:
            out[name] = importlib.import_module(name).__version__
        except (ImportError, AttributeError):
            out[name] = None
    return out


def _config() -> dict:
    env = {k: v for k, v in sorted(os.environ.items()) if k.startswith("TIREFORCE_")}
    env.update({k: os.environ[k] for k in ENV_KEYS if k in os.environ})
    return {"env": env, "argv": sys.argv[1:]}


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run_module(name: str) -> dict:
    """Run one benchmark module; its entry of ``results/bench.json``."""
    mod_name = name if name.startswith("bench_") else f"bench_{name}"
    short = mod_name.removeprefix("bench_")
    entry = {
        "created_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "git": _git(),
        "load_average_before": list(os.getloadavg()),
    }
    t0, c0 = time.perf_counter(), _cpu_s()
    mod = importlib.import_module(f"benchmarks.{mod_name}")
    if not hasattr(mod, "run"):
        raise AttributeError(f"{mod_name} has no run(): use `python -m benchmarks.{mod_name}`")
    rows = mod.run()
    entry["wall_s"] = round(time.perf_counter() - t0, 2)
    entry["cpu_s"] = round(_cpu_s() - c0, 2)  # this process and its finished children
    entry["load_average_after"] = list(os.getloadavg())
    for row in rows:
        row.setdefault("benchmark", short)
    entry["rows"] = json.loads(json.dumps(rows, default=float))
    return entry


def _print_rows(rows: list[dict]) -> None:
    for row in rows:
        extra = {k: v for k, v in row.items() if k not in {"benchmark", "name", "value", "unit"}}
        tail = "  " + ", ".join(f"{k}={_fmt(v)}" for k, v in extra.items()) if extra else ""
        print(
            f"   {row.get('name', '?'):<48} {_fmt(row.get('value')):>12} {row.get('unit', '')}{tail}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "only", nargs="*", help=f"modules to run (default: {' '.join(SPEED)}); others kept"
    )
    parser.add_argument("--out", default=str(OUT), help="results file (default %(default)s)")
    args = parser.parse_args(argv)
    names = [n.removeprefix("bench_") for n in (args.only or SPEED)]
    out = Path(args.out)
    doc = json.loads(out.read_text()) if out.exists() and args.only else {}
    doc.update(
        {
            "format": "tireforce-bench",
            "command": "make bench (python -m benchmarks.run [MODULE ...])",
            "note": (
                "wall-clock timings on a machine shared with other jobs: see each module's "
                "load average; compare figures only within one module's entry"
            ),
        }
    )
    machine = {
        "cpu": _cpu_model(),
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
        **_versions(),
    }
    modules = doc.setdefault("modules", {})
    failed = []
    for name in names:
        print(f"== bench_{name}", flush=True)
        try:
            entry = run_module(name)
        except Exception as exc:  # report and go on: one broken benchmark must not hide the rest
            print(f"   FAILED: {type(exc).__name__}: {exc}", flush=True)
            failed.append(name)
            continue
        entry["machine"] = machine
        entry["config"] = _config()
        modules[name] = entry
        _print_rows(entry["rows"])
        print(f"   ({entry['wall_s']:.1f} s wall, {entry['cpu_s']:.1f} s CPU)", flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)  # written after every module
        doc["modules"] = dict(sorted(modules.items()))
        out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
