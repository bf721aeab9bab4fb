"""How far the estimate moves when the inputs are quantised like production CAN signals (issue 12).

Goal (issue 12): the estimate moves by less than 1 % of the static wheel load (RMS) when the
inputs are quantised like production CAN signals: wheel speeds 0.01-0.03 km/h, accelerations
0.035 m/s^2, yaw rate 0.1 deg/s, steering 0.1 deg.

Protocol:

1. **Model.** The default workflow: the physics-first default configuration
   (:func:`tireforce.report.crossplant._config` with no changes), trained per seed on the
   training runs of :data:`~tireforce.report.crossplant.TRAIN_FAMILY` as in ``make reproduce``;
   for the CommonRoad plant (:mod:`tireforce.simulator.foreign`) the model from its data sheet
   alone (the ``randomised`` family centred on it), as in the cross-plant protocol.
2. **Runs.** The test runs of the foreign families
   (:data:`~tireforce.report.crossplant.TEST_FAMILIES`) and the CommonRoad runs, per seed.
3. **Quantise.** The sensor columns of the data contract only (``ax ay yaw_rate delta_fl
   delta_fr omega_*``; ``t``, ``u``, ``torque_*`` and the truth untouched), rounded to the
   steps of :data:`LEVELS` (the wheel speeds at 0.01, 0.02 and 0.03 km/h of the rolling
   circumference of the vehicle file's radius; accelerations, yaw rate and road-wheel steer
   angles at the goal's steps). Rounding is deterministic: there is no random choice.
4. **Score.** Per run and channel (Fx, Fy, Fz per wheel): RMS(estimate_quantised -
   estimate_clean) / static wheel load of the vehicle file [%], every level; the worst over
   runs and levels against :data:`GOAL_PCT`. The physics floor is scored the same way beside
   it. At the coarsest level each sensor group is also quantised alone (the attribution: which
   input moves which channel), and the rows whose validity flags differ are counted.

Everything goes to ``results/quantisation.json``; :mod:`tireforce.report.results_tables`
renders the tables of docs/evaluation.md from it.

Run: ``python -m tireforce.report.quantisation [--out results/quantisation.json] [--quick]``.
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

import numpy as np
import pandas as pd

from tireforce.contract import WHEELS
from tireforce.report.crossplant import (
    CHANNELS,
    QUICK_RUNS,
    RUNS,
    SEEDS,
    TEST_FAMILIES,
    TRAIN_FAMILY,
    _config,
    _datasets,
    _git,
    write_results,
)
from tireforce.simulator.sensors import _quantise

#: The goal: RMS movement below this share of the static wheel load [%].
GOAL_PCT = 1.0
#: km/h -> m/s.
KMH = 1.0 / 3.6
#: Quantisation levels: wheel-speed step [km/h], acceleration step [m/s^2], yaw-rate step
#: [deg/s] and road-wheel steer-angle step [deg] (the goal's steps; wheel speeds over its range).
LEVELS: dict[str, dict[str, float]] = {
    f"wheel {w} km/h": {"wheel_kmh": w, "accel": 0.035, "yaw_rate_deg": 0.1, "steer_deg": 0.1}
    for w in (0.01, 0.02, 0.03)
}
#: The sensor groups of the attribution (data-contract columns).
GROUPS: dict[str, tuple[str, ...]] = {
    "wheel speeds": tuple(f"omega_{w}" for w in WHEELS),
    "accelerations": ("ax", "ay"),
    "yaw rate": ("yaw_rate",),
    "steering": ("delta_fl", "delta_fr"),
}
FOREIGN_SPLIT = "commonroad-mb"
METHODS = ("tireforce", "floor")


def column_steps(level: dict[str, float], wheel_radius: float) -> dict[str, float]:
    """The quantisation step of every quantised sensor column, in its contract unit.

    Parameters
    ----------
    level : dict
        ``wheel_kmh`` [km/h], ``accel`` [m/s^2], ``yaw_rate_deg`` [deg/s], ``steer_deg`` [deg].
    wheel_radius : float
        Rolling radius the wheel-speed signal is scaled by [m].

    Returns
    -------
    dict
        Column -> step [rad/s, m/s^2, rad/s, rad].
    """
    steps = {c: level["wheel_kmh"] * KMH / wheel_radius for c in GROUPS["wheel speeds"]}
    steps |= {c: level["accel"] for c in GROUPS["accelerations"]}
    steps["yaw_rate"] = float(np.deg2rad(level["yaw_rate_deg"]))
    steps |= {c: float(np.deg2rad(level["steer_deg"])) for c in GROUPS["steering"]}
    return steps


def quantise(df: pd.DataFrame, steps: dict[str, float]) -> pd.DataFrame:
    """A copy of ``df`` with the named sensor columns rounded to their steps (NaN stays NaN).

    Parameters
    ----------
    df : DataFrame
        A contract dataset.
    steps : dict
        Column -> step, in the column's unit (only sensor columns of :data:`GROUPS`).

    Returns
    -------
    DataFrame
    """
    known = {c for cols in GROUPS.values() for c in cols}
    unknown = sorted(set(steps) - known)
    if unknown:
        raise ValueError(f"not a quantised sensor column: {unknown}")
    out = df.copy()
    for c, lsb in steps.items():
        if c in out.columns:
            out[c] = _quantise(out[c].to_numpy(float), float(lsb))
    return out


def moved_pct(est_q: pd.DataFrame, est_c: pd.DataFrame, static_load) -> dict[str, float]:
    """RMS(est_q - est_c) per force channel, in percent of that wheel's static load.

    Parameters
    ----------
    est_q, est_c : DataFrame
        Estimates (contract estimate columns ``fx_fl`` ... ``fz_rr``) of the same rows.
    static_load : array_like, shape (4,)
        Static vertical load per wheel, order fl, fr, rl, rr [N].

    Returns
    -------
    dict
        Channel (``Fxfl`` ...) -> RMS movement [%]; rows where either estimate is not finite
        are left out (:func:`nonfinite_rows` counts them).
    """
    fz0 = np.asarray(static_load, float)
    out = {}
    for c in CHANNELS:
        d, w = f"f{c[1]}", c[2:]
        diff = est_q[f"{d}_{w}"].to_numpy(float) - est_c[f"{d}_{w}"].to_numpy(float)
        diff = diff[np.isfinite(diff)]
        out[c] = float(100.0 * np.sqrt(np.mean(diff**2)) / fz0[WHEELS.index(w)])
    return out


def nonfinite_rows(est: pd.DataFrame) -> int:
    """Rows with a non-finite force estimate."""
    cols = [f"f{c[1]}_{c[2:]}" for c in CHANNELS]
    return int((~np.isfinite(est[cols].to_numpy(float))).any(axis=1).sum())


def _score_run(estimators, vehicle, name: str, df: pd.DataFrame) -> dict[str, Any]:
    from tireforce.physics import static_loads

    fz0 = static_loads(vehicle)
    coarse = list(LEVELS)[-1]
    rec: dict[str, Any] = {"run": name, "rows": len(df)}
    for m, est in estimators.items():
        clean = est.predict(df)
        r: dict[str, Any] = {"levels": {}, "alone": {}, "nonfinite_rows": nonfinite_rows(clean)}
        for lv, level in LEVELS.items():
            steps = column_steps(level, vehicle.wheel_radius)
            q = est.predict(quantise(df, steps))
            r["levels"][lv] = moved_pct(q, clean, fz0)
            r["nonfinite_rows"] += nonfinite_rows(q)
            if m == "tireforce":
                r.setdefault("flag_rows_changed", {})[lv] = int(
                    (q["flags"].to_numpy() != clean["flags"].to_numpy()).sum()
                )
        steps = column_steps(LEVELS[coarse], vehicle.wheel_radius)
        for g, cols in GROUPS.items():
            q = est.predict(quantise(df, {c: steps[c] for c in cols}))
            r["alone"][g] = moved_pct(q, clean, fz0)
        r["worst"] = {c: max(v[c] for v in r["levels"].values()) for c in CHANNELS}
        rec[m] = r
    return rec


def job(seed: int, runs: dict[str, int], families: tuple[str, ...]) -> dict[str, Any]:
    """Seed ``seed``: train the default model on the training family, score every test run."""
    from tireforce.evaluation import build_baselines
    from tireforce.params import load_vehicle
    from tireforce.pipeline import OnlineEstimator

    veh = load_vehicle()
    cfg = _config({}, seed)
    train = [df for _, df in _datasets(TRAIN_FAMILY, "train", runs["train"], seed)]
    model = OnlineEstimator(veh, cfg).fit(train)
    estimators = {"tireforce": model, **build_baselines(["floor"], vehicle=veh, config=cfg)}
    out = {}
    for fam in families:
        data = _datasets(fam, "test", runs["test"], seed)
        out[fam] = [_score_run(estimators, veh, n, df) for n, df in data]
    return out


def foreign_job(seed: int, runs: dict[str, int]) -> list[dict[str, Any]]:
    """Seed ``seed`` on the CommonRoad plant, with the model from its data sheet alone."""
    from tireforce.evaluation import build_baselines
    from tireforce.pipeline import OnlineEstimator
    from tireforce.simulator.foreign import FOREIGN_RUNS, simulate_foreign, vehicle_file
    from tireforce.simulator.plants import randomised_training_mix

    veh = vehicle_file()
    cfg = _config({}, seed)
    train, _origin = randomised_training_mix(veh, runs=runs["train"], seed=seed)
    model = OnlineEstimator(veh, cfg).fit(train)
    estimators = {"tireforce": model, **build_baselines(["floor"], vehicle=veh, config=cfg)}
    return [
        _score_run(estimators, veh, f"{r.name}-s{seed}", simulate_foreign(r, seed=seed))
        for r in FOREIGN_RUNS
    ]


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Per method: per channel and level mean and max over runs, the worst, the attribution."""
    out: dict[str, Any] = {"runs": len(records)}
    for m in METHODS:
        per_level = {
            lv: {
                c: {
                    "mean": float(np.mean([r[m]["levels"][lv][c] for r in records])),
                    "max": float(np.max([r[m]["levels"][lv][c] for r in records])),
                }
                for c in CHANNELS
            }
            for lv in LEVELS
        }
        worst = {c: float(max(r[m]["worst"][c] for r in records)) for c in CHANNELS}
        top = max(worst, key=worst.get)
        top_run = max(records, key=lambda r: r[m]["worst"][top])
        out[m] = {
            "levels": per_level,
            "worst": worst,
            "worst_channel": top,
            "worst_run": top_run["run"],
            "worst_pct": worst[top],
            "alone_max": {
                g: {c: float(max(r[m]["alone"][g][c] for r in records)) for c in CHANNELS}
                for g in GROUPS
            },
            "nonfinite_rows": int(sum(r[m]["nonfinite_rows"] for r in records)),
            "goal_met": bool(worst[top] < GOAL_PCT),
        }
    return out


def measure(quick: bool = False, workers: int = 2, log=print) -> dict[str, Any]:
    """Run the whole protocol; return the results document."""
    t_start = time.perf_counter()
    git = _git()
    runs = QUICK_RUNS if quick else RUNS
    seeds = SEEDS[:1] if quick else SEEDS
    families = TEST_FAMILIES[:1] if quick else TEST_FAMILIES
    ctx = get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
        log(f"seeds {list(seeds)}: {TRAIN_FAMILY} model on {', '.join(families)}, CommonRoad")
        outs = [ex.submit(job, s, runs, families) for s in seeds]
        foreign = [] if quick else [ex.submit(foreign_job, s, runs) for s in seeds]
        outs = [f.result() for f in outs]
        foreign = [f.result() for f in foreign]
    records = {fam: [r for o in outs for r in o[fam]] for fam in families}
    if foreign:
        records[FOREIGN_SPLIT] = [r for f in foreign for r in f]
    tables = {split: summarise(recs) for split, recs in records.items()}
    worst_split = max(tables, key=lambda s: tables[s]["tireforce"]["worst_pct"])
    return {
        "schema": 1,
        "what": "issue 12 quantisation goal: RMS(estimate on CAN-quantised inputs - estimate on "
        "the same inputs unquantised) per force channel, % of the static wheel load",
        "goal_pct": GOAL_PCT,
        "git": git,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "quick": quick,
        "seeds": list(seeds),
        "runs_per_seed": runs,
        "train_family": TRAIN_FAMILY,
        "test_families": list(families),
        "foreign_plant": bool(foreign),
        "methods": list(METHODS),
        "config": _config({}, 0).to_dict() | {"seed": "per seed"},
        "levels": LEVELS,
        "groups": {g: list(c) for g, c in GROUPS.items()},
        "quantised_columns": "sensor columns only; t, u, torque_* and truth untouched; "
        "deterministic rounding (no random choice)",
        "wall_seconds": time.perf_counter() - t_start,
        "goal_met": bool(all(t["tireforce"]["goal_met"] for t in tables.values())),
        "worst": {
            "split": worst_split,
            "run": tables[worst_split]["tireforce"]["worst_run"],
            "channel": tables[worst_split]["tireforce"]["worst_channel"],
            "pct": tables[worst_split]["tireforce"]["worst_pct"],
        },
        "tables": tables,
        "records": records,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: write the results file."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/quantisation.json")
    ap.add_argument("--quick", action="store_true", help="one seed, one family (a smoke test)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    doc = measure(quick=args.quick, workers=args.workers)
    out = write_results(doc, args.out)
    w = doc["worst"]
    print(
        f"wrote {out} in {doc['wall_seconds']:.0f} s: worst {w['pct']:.2f} % ({w['channel']}, "
        f"{w['run']}); goal < {GOAL_PCT} % {'met' if doc['goal_met'] else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
