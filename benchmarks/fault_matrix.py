"""`make faults`: the fault matrix of issue 15, printed and written to results/faults.json.

A small model is trained on simulator runs (training split); every fault of
:data:`tireforce.faults.FAULTS` is injected into two held-out test runs (a double lane
change and a mu-jump run, other seeds and manoeuvres than training) and scored with
:func:`tireforce.faults.score_fault` against the clean run of the same file.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

TRAIN = [
    ("paper-sim", 0, 12.0),
    ("iso7401-sine", 1, 10.0),
    ("iso4138-circle", 2, 14.0),
    ("brake-in-turn", 3, 10.0),
    ("paper-mu-jump", 4, 12.0),
]
TEST = [("iso3888-2", 11, 16.0), ("paper-mu-jump", 12, 20.0)]
FAST = {"n_rules_init": 3, "max_rules": 4, "batch_epochs": 2}


def train_model(train=TRAIN, use_torque=None):
    """A small estimator on the training runs (fixed seeds)."""
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import simulate

    data = [simulate(n, seed=s, duration=d).data for n, s, d in train]
    cfg = EstimatorConfig(learner_params=FAST, use_torque=use_torque)
    return OnlineEstimator(config=cfg).fit(data)


def run(out: str = "results/faults.json", faults=None) -> list:
    from tireforce.faults import FAULTS, fault_table, score_fault
    from tireforce.simulator import simulate

    t0 = time.perf_counter()
    est = train_model()
    print(f"trained in {time.perf_counter() - t0:.0f} s", flush=True)
    results = []
    scores_all = []
    for name, seed, dur in TEST:
        clean = simulate(name, seed=seed, duration=dur).data
        clean_est = est.predict(clean)
        scores = [
            score_fault(est.predict, clean, FAULTS[f], seed=seed, clean_estimate=clean_est)
            for f in (faults or FAULTS)
        ]
        print(f"\n### {name} seed {seed}\n")
        print(fault_table(scores))
        scores_all.append((name, seed, scores))
        results.append({"file": name, "seed": seed, "faults": [s.to_dict() for s in scores]})
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1, default=str))
    print(f"\nwrote {path} ({time.perf_counter() - t0:.0f} s)")
    return results


def generalise(split: str = "validation", out: str | None = None, seed: int = 0, runs: int = 4,
               draws: int = 1, kinds=None, rates=(100.0,)) -> dict:  # fmt: skip
    """The input guard alone on unseen faults: every kind of
    :data:`tireforce.faults.GENERALISATION` at random onsets and magnitudes on ``runs``
    runs of each plant family (``split``: thresholds are chosen on ``validation``,
    reported on ``test``, which adds the CommonRoad runs), and the alarm rows of the
    clean runs. Seconds, no estimator."""
    from tireforce.faults import generalisation_check, generalisation_table, guard_runs

    t0 = time.perf_counter()
    data = guard_runs(split, runs, seed=seed)
    res = generalisation_check(data, seed=seed, kinds=kinds, draws=draws, rates=rates)
    print(f"### guard generalisation: {split} split, seed {seed}, {len(data)} runs, {rates} Hz\n")
    print(generalisation_table(res))
    if out:
        Path(out).write_text(json.dumps(res, indent=1, default=str))
        print(f"\nwrote {out}")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return res


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="results/faults.json")
    p.add_argument(
        "--generalise",
        choices=("validation", "test"),
        help="the guard alone on unseen fault variants of this split (no estimator)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=4, help="runs per plant family (--generalise)")
    p.add_argument("--draws", type=int, default=1, help="onsets per run and fault (--generalise)")
    p.add_argument(
        "--rates", default="100", help="comma-separated sample rates [Hz] (--generalise)"
    )
    p.add_argument("faults", nargs="*")
    a = p.parse_args()
    if a.generalise:
        out = None if a.out == "results/faults.json" else a.out
        rates = tuple(float(x) for x in a.rates.split(","))
        generalise(a.generalise, out, a.seed, a.runs, a.draws, a.faults or None, rates)
    else:
        run(a.out, a.faults or None)
