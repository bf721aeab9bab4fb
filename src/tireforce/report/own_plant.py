"""Trained on the target plant's own data: the foreign families scored by their own model (issue 12).

Goal (issue 12): trained on the target plant's own data, every channel better than the
physics floor; Fz <= 1.0 % and Fx <= 1.0 % NRMS per wheel.

Protocol:

1. **Train on the target.** Per family of :data:`FAMILIES` and seed, the default estimator
   (the physics-first default configuration, :func:`tireforce.report.crossplant._config`
   with no changes) is trained on that family's own training runs
   (``plant_mix(family, "train", ...)``), given the nominal vehicle file as always; beside it
   the same with the bounded per-road residuals on (:data:`VARIANTS`: the default leaves
   them off, so it learns no force from the data).
2. **Choose nothing.** No setting is chosen at all (both variants are reported), so no
   validation runs are needed and none of the test runs is looked at before scoring.
3. **Score test once.** The family's test runs, once, with the physics floor beside it;
   per-run NRMS per channel by the cross-plant rules (:func:`tireforce.report.crossplant.
   _run_record`, runs whose peak |truth| is below ``NRMS_MIN_PEAK`` left out of a channel's
   per-run NRMS; :func:`~tireforce.report.crossplant.summarise`), so the numbers compare with
   ``results/cross-plant.json``'s test tables (the same families, runs and seeds, trained there
   on ``sedan-mf``).
4. **Goal.** Met for a family when every channel's mean per-run NRMS lies below the floor's and
   every wheel's Fx and Fz mean per-run NRMS is at most :data:`GOAL_NRMS_PCT`; the pooled NRMS
   and the worst run are reported beside it.

Everything goes to ``results/own-plant.json``; :mod:`tireforce.report.results_tables` renders the
tables of docs/evaluation.md from it (the ``nrms:test:<family>`` view of the cross-plant file
reads this file as well).

Run: ``python -m tireforce.report.own_plant [--out results/own-plant.json] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

from tireforce import metrics
from tireforce.report.crossplant import (
    CHANNELS,
    DECISIONS,
    NRMS_MIN_PEAK,
    QUICK_RUNS,
    RUNS,
    SEEDS,
    TEST_FAMILIES,
    _config,
    _datasets,
    _git,
    _run_record,
    beats_floor,
    summarise,
    write_results,
)

FAMILIES = TEST_FAMILIES
#: The estimators trained on the family's data: the default configuration, and the default with
#: the bounded per-road residuals on (the ``residual`` decision's candidate of the cross-plant
#: protocol: the part of the estimator that learns from the plant's data). Both are reported,
#: none is chosen.
VARIANTS: dict[str, dict[str, Any]] = {
    "tireforce": {},
    "tireforce-residual": DECISIONS["residual"]["candidates"]["per-road"],
}
METHODS = (*VARIANTS, "floor")
#: The goal's bound on Fx and Fz per wheel [% NRMS].
GOAL_NRMS_PCT = 1.0


def job(family: str, seed: int, runs: dict[str, int]) -> dict[str, Any]:
    """Train the default estimator on ``family``'s training runs of ``seed``, score its test runs.

    Returns
    -------
    dict
        ``{"fit_s", "records": {method: [per-run record]}, "pooled": {method: {channel: NRMS}}}``.
    """
    from tireforce.evaluation import build_baselines, evaluate
    from tireforce.params import load_vehicle
    from tireforce.pipeline import OnlineEstimator

    veh = load_vehicle()
    train = [df for _, df in _datasets(family, "train", runs["train"], seed)]
    estimators, fit_s = {}, {}
    for name, changes in VARIANTS.items():
        t0 = time.perf_counter()
        estimators[name] = OnlineEstimator(veh, _config(changes, seed)).fit(train)
        fit_s[name] = time.perf_counter() - t0
    estimators.update(build_baselines(["floor"], vehicle=veh, config=_config({}, seed)))
    data = _datasets(family, "test", runs["test"], seed)
    res = evaluate(estimators, data)
    return {
        "fit_s": fit_s,
        "records": {m: [_run_record(res, m, n) for n, _ in data] for m in estimators},
        "pooled": {
            m: {
                c: float(res.tables[m]["pooled"][d].loc["NRMS (%)", c])
                for d in metrics.DIRECTIONS
                for c in res.tables[m]["pooled"][d].columns
            }
            for m in estimators
        },
    }


def goal(table: dict[str, Any], records: list[dict[str, Any]], method: str) -> dict[str, Any]:
    """The goal's verdict for one family and method: floor beaten per channel, Fx and Fz bounded.

    Parameters
    ----------
    table : dict
        ``{method: summarise(...), "beats_floor": ...}`` of the family.
    records : list of dict
        The method's per-run records (for the worst run per channel).
    method : str
        A key of :data:`VARIANTS`.
    """
    tf = table[method]
    bounded = [c for c in CHANNELS if c[:2] in ("Fx", "Fz")]
    worst_run = {}
    for c in CHANNELS:
        scored = [r for r in records if r["nrms"][c] is not None]
        worst_run[c] = (
            {"run": max(scored, key=lambda r: r["nrms"][c])["run"],
             "nrms": max(r["nrms"][c] for r in scored)}
            if scored else None
        )  # fmt: skip
    beats = table["beats_floor"][method]
    mean_ok = {c: tf["nrms"][c]["mean"] is not None and tf["nrms"][c]["mean"] <= GOAL_NRMS_PCT
               for c in bounded}  # fmt: skip
    pooled_ok = {c: tf["pooled_nrms"][c] <= GOAL_NRMS_PCT for c in bounded}
    return {
        "beats_floor_every_channel": bool(all(beats.values())),
        "channels_not_beating_floor": [c for c in CHANNELS if not beats[c]],
        "fx_fz_bound_pct": GOAL_NRMS_PCT,
        "fx_fz_within_bound": mean_ok,
        "fx_fz_pooled_within_bound": pooled_ok,
        "worst_run": worst_run,
        "met": bool(all(beats.values()) and all(mean_ok.values())),
    }


def measure(quick: bool = False, workers: int = 2, log=print) -> dict[str, Any]:
    """Run the whole protocol; return the results document."""
    from tireforce.simulator.plants import FAMILIES as PLANT_FAMILIES

    t_start = time.perf_counter()
    git = _git()
    runs = QUICK_RUNS if quick else RUNS
    runs = {"train": runs["train"], "test": runs["test"]}
    seeds = SEEDS[:1] if quick else SEEDS
    families = FAMILIES[:1] if quick else FAMILIES
    ctx = get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
        log(f"own-plant: {', '.join(families)}, seeds {list(seeds)}")
        futs = {(f, s): ex.submit(job, f, s, runs) for f in families for s in seeds}
        outs = {k: v.result() for k, v in futs.items()}
    tables: dict[str, Any] = {}
    goals: dict[str, Any] = {}
    for f in families:
        split = f"test:{f}"
        fo = [outs[(f, s)] for s in seeds]
        tables[split] = {
            m: summarise([r for o in fo for r in o["records"][m]], [o["pooled"][m] for o in fo])
            for m in METHODS
        }
        tables[split]["beats_floor"] = beats_floor({m: tables[split][m] for m in METHODS})
        goals[f] = {
            m: goal(tables[split], [r for o in fo for r in o["records"][m]], m) for m in VARIANTS
        }
    return {
        "schema": 1,
        "what": "issue 12 own-plant goal: the default estimator trained on each foreign "
        "family's own training runs, its test runs scored once; per-run NRMS headline "
        "(cross-plant rules), physics floor beside",
        "git": git,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "quick": quick,
        "seeds": list(seeds),
        "runs_per_seed": runs,
        "families": {f: PLANT_FAMILIES[f].to_dict() for f in families},
        "scenario_mix": "mu-blind",
        "methods": list(METHODS),
        "nrms_min_peak_n": NRMS_MIN_PEAK,
        "config": _config({}, 0).to_dict() | {"seed": "per seed"},
        "config_changes": {},
        "variants": VARIANTS,
        "chosen_on": "nothing chosen (the default configuration)",
        "fit_seconds": [outs[(f, s)]["fit_s"] for f in families for s in seeds],
        "wall_seconds": time.perf_counter() - t_start,
        "goal_met": {m: bool(all(g[m]["met"] for g in goals.values())) for m in VARIANTS},
        "goals": goals,
        "tables": tables,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: write the results file."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/own-plant.json")
    ap.add_argument("--quick", action="store_true", help="one seed, one family (a smoke test)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    doc = measure(quick=args.quick, workers=args.workers)
    out = write_results(doc, args.out)
    verdict = ", ".join(
        f"{f} {m}: {'met' if g[m]['met'] else 'NOT met'}"
        for f, g in doc["goals"].items()
        for m in g
    )
    print(f"wrote {out} in {doc['wall_seconds']:.0f} s; goal {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
