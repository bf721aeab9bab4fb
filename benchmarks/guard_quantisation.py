"""The input guard's alarm rows on clean runs, unquantised and quantised like CAN (issues 12, 15).

Every clean run of :func:`tireforce.faults.guard_runs` (``split``: choose on ``validation``)
at 50/100/200 Hz (:func:`tireforce.faults.resample`), then quantised at each level of
:data:`tireforce.report.quantisation.LEVELS` (:func:`~tireforce.report.quantisation.quantise`:
wheel speeds 0.01/0.02/0.03 km/h, accelerations 0.035 m/s^2, yaw rate 0.1 deg/s, steering
0.1 deg). A clean run has no fault, so a quantised copy should raise no more alarm rows
(:data:`tireforce.faults.ALARM_BITS`) than the unquantised one. Printed per family and rate:
the alarm rows, the same without ``stale_input``, and the quantised copies' extra rows.

Run: ``python -m benchmarks.guard_quantisation [--split validation] [--runs 4] [--seeds 0,1,2]
[--out FILE]`` (seconds; no estimator).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

RATES = (50.0, 100.0, 200.0)


def alarm_rows(df, vehicle) -> tuple[int, int]:
    """(alarm rows, alarm rows other than ``stale_input``) of the whole input guard on df."""
    import numpy as np

    from tireforce.faults import ALARM_BITS, guard_flags
    from tireforce.types import FLAG_BITS

    _, flags, _, _ = guard_flags(df, vehicle)
    other = ALARM_BITS & ~FLAG_BITS["stale_input"]
    return int(np.count_nonzero(flags & ALARM_BITS)), int(np.count_nonzero(flags & other))


def measure(split: str = "validation", runs: int = 4, seeds=(0,), rates=RATES) -> list[dict]:
    """One record per run and rate: its clean and quantised alarm rows (:func:`alarm_rows`)."""
    from tireforce.faults import guard_runs, resample
    from tireforce.report.quantisation import LEVELS, column_steps, quantise

    out = []
    for seed in seeds:
        for run in guard_runs(split, runs, seed=seed):
            for rate in rates:
                df = resample(run.data, rate)
                rec = {"run": run.name, "family": run.family, "rate": rate,
                       "clean": alarm_rows(df, run.vehicle)}  # fmt: skip
                for name, level in LEVELS.items():
                    q = quantise(df, column_steps(level, run.vehicle.wheel_radius))
                    rec[name] = alarm_rows(q, run.vehicle)
                out.append(rec)
    return out


def table(records: list[dict]) -> str:
    """Markdown table per family and rate: clean -> quantised rows (all, non-stale), and the
    sum of the per-run extra non-stale rows over the levels."""
    from tireforce.report.quantisation import LEVELS

    agg: dict = defaultdict(lambda: defaultdict(int))
    for r in records:
        a = agg[r["family"], r["rate"]]
        a["runs"] += 1
        a["clean"] += r["clean"][0]
        a["clean_other"] += r["clean"][1]
        for lv in LEVELS:
            a[lv] += r[lv][0]
            a[lv + " other"] += r[lv][1]
            a["extra"] += max(0, r[lv][1] - r["clean"][1])
            a["fewer"] += max(0, r["clean"][1] - r[lv][1])
    lines = [
        "| family | Hz | runs | alarm rows clean -> " + " / ".join(LEVELS) + " | without stale |"
        " extra / fewer non-stale rows (sum over runs and levels) |",
        "|---|---|---|---|---|---|",
    ]
    for (fam, rate), a in sorted(agg.items()):
        allq = "/".join(str(a[lv]) for lv in LEVELS)
        oth = "/".join(str(a[lv + " other"]) for lv in LEVELS)
        lines.append(
            f"| {fam} | {rate:g} | {a['runs']} | {a['clean']} -> {allq} | {a['clean_other']} ->"
            f" {oth} | {a['extra']} / {a['fewer']} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--split", default="validation", choices=("validation", "test"))
    p.add_argument("--runs", type=int, default=4, help="runs per plant family")
    p.add_argument("--seeds", default="0", help="comma-separated seeds")
    p.add_argument("--out", default=None, help="write the records as JSON here")
    a = p.parse_args()
    recs = measure(a.split, a.runs, tuple(int(s) for s in a.seeds.split(",")))
    print(table(recs))
    if a.out:
        Path(a.out).write_text(json.dumps(recs, indent=1))
