"""The reproduction study behind ``tireforce demo`` and ``benchmarks/bench_reproduction.py``.

Simulate the paper's runs and a disjoint training mix, train tireforce and the K-means-RBF
baseline, run the physics baselines, score everything on runs never seen in training and set
the numbers beside the paper's Tables 5-10. With several seeds (the paper averages five) the
tables give mean and standard deviation; the ablations retrain tireforce with one component of
the paper changed at a time.

Test runs and their comparison tables:

* ``paper-sim`` and ``paper-mu-jump`` (CarSim-like simulation, the paper's Section 4.1)
  -> Tables 5-7 (LM-MMSOFNN and [25]);
* ``paper-real-serpentine`` (dry serpentine with the real test's sensor noise, Section 4.2)
  -> Tables 8-10 (LM-MMSOFNN and K-means-RBF);
* a ``test-mix`` (other speeds, roads and manoeuvres than the training mix).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from tireforce.evaluation import (
    BASELINE_LABELS,
    EvaluationResult,
    aggregate_results,
    build_baselines,
    evaluate,
    format_mean_sd,
    train_kmeans_rbf,
)

PAPER_RUNS: tuple[str, ...] = ("paper-sim", "paper-mu-jump", "paper-real-serpentine")

#: Groups of test runs and the paper tables they are compared with.
GROUPS: dict[str, dict[str, Any]] = {
    "simulation (paper Tables 5-7)": {"runs": ("paper-sim", "paper-mu-jump"), "paper": (5, 6, 7)},
    "real-vehicle-like (paper Tables 8-10)": {
        "runs": ("paper-real-serpentine",),
        "paper": (8, 9, 10),
    },
}
TEST_MIX_GROUP = "test-mix (unseen manoeuvres)"

#: Method name of the physics-first estimator (the package default) beside the paper's structure.
PHYSICS_FIRST = "physics-first"

#: Ablations: one component of the paper changed at a time (name -> config changes).
ABLATIONS: dict[str, dict[str, Any]] = {
    "ablation: paper conditioning (MA 100)": {"conditioning": "paper"},
    # fixed at the growing network's maximum size (filled in at training time), so only the
    # self-organisation differs
    "ablation: fixed rules (no growth/pruning)": {"learner_params": {"structure": "fixed"}},
    "ablation: one module for all roads": {"road_modules": "single"},
    "ablation: paper features": {"feature_set": "paper"},
    "ablation: extended features": {"feature_set": "extended"},
    # the paper's zero-order rule outputs vs first-order (TSK) consequents of the SOFNN
    "ablation: constant consequents (paper)": {"learner_params": {"consequent": "constant"}},
    "ablation: linear consequents (TSK)": {
        "learner_params": {"consequent": "linear", "sigma_init": 0.3}
    },
}


@dataclass
class ReproductionResult:
    """Everything the demo prints and reports.

    Attributes
    ----------
    results : list of EvaluationResult
        One per seed (same methods, same test runs).
    datasets : list of (str, DataFrame)
        The test runs.
    training_history : dict
        Rule-count histories of the first seed's tireforce model (per module).
    timings : dict of str to float
        Wall time of each phase [s].
    config : dict
        The tireforce configuration used (JSON-safe).
    """

    results: list[EvaluationResult]
    datasets: list[tuple[str, pd.DataFrame]]
    training_history: dict[str, dict[str, list]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)

    def group_names(self) -> list[str]:
        """Groups present in the results (pooled last)."""
        return list(self.results[0].groups)

    def mean_sd_table(self, group: str, row: str = "NRMS (%)") -> pd.DataFrame:
        """``mean ± sd`` strings of one metric row over the seeds (methods x 12 channels)."""
        return format_mean_sd(aggregate_results(self.results, group, row))

    def format_report(self) -> str:
        """Plain-text summary: per group the tables beside the paper's, then mean ± sd."""
        r0 = self.results[0]
        lines = []
        for group in r0.groups:
            spec = GROUPS.get(group)
            paper = spec["paper"] if spec else ()
            lines.append(r0.format_tables(group, paper=paper or []))
            lines.append("")
        if len(self.results) > 1:
            for group in r0.groups:
                lines.append(f"== NRMS (%) mean ± sd over {len(self.results)} seeds: {group} ==")
                lines.append(self.mean_sd_table(group).to_string())
                lines.append("")
        return "\n".join(lines)


def _simulate_runs(names, seed, progress_note) -> list[tuple[str, pd.DataFrame]]:
    from tireforce.simulator import simulate

    out = []
    for name in names:
        progress_note(f"simulating {name}")
        out.append((name, simulate(name, seed=seed).data))
    return out


def _read_mix(paths) -> list[tuple[str, pd.DataFrame]]:
    from tireforce.io.tabular import read_dataset

    return [(Path(p).stem, read_dataset(p, require_truth=True)[0]) for p in paths]


def _config_dict(cfg) -> dict[str, Any]:
    try:
        return dataclasses.asdict(cfg)
    except TypeError:
        return {"repr": repr(cfg)}


def run_reproduction(
    work_dir: Path,
    *,
    seeds: Sequence[int] = (0,),
    train_runs: int = 16,
    test_runs: int = 4,
    baselines: Sequence[str] = ("floor", "kmeans-rbf", "physobs", "dugoff-mu", "pure-physics"),
    ablations: Sequence[str] = (),
    ablation_seeds: Sequence[int] | None = None,
    config_changes: dict[str, Any] | None = None,
    physics_first: bool = False,
    workers: int = 2,
    note: Callable[[str], None] = lambda msg: None,
    progress_factory: Callable[[str], Callable[[int, int], None]] | None = None,
) -> ReproductionResult:
    """Simulate, train, estimate and score: the paper's study on tireforce's own simulator.

    Parameters
    ----------
    work_dir : Path
        Folder for the simulated data (``train-mix/``, ``test-mix/``); created.
    seeds : sequence of int
        Training seeds (model initialisation and K-means); the paper averages five.
        The simulated data are the same for every seed.
    train_runs, test_runs : int
        Sizes of the training mix and of the held-out test mix.
    baselines : sequence of str
        Names from :data:`tireforce.evaluation.BASELINE_LABELS`.
    ablations : sequence of str
        Names from :data:`ABLATIONS` (each retrains tireforce per seed).
    ablation_seeds : sequence of int, optional
        The seeds on which the ablations run (default: all ``seeds``); the mean ± sd of an
        ablation is then over these seeds only.
    physics_first : bool, optional
        Also train and score the physics-first estimator (the package default,
        :data:`PHYSICS_FIRST`) on the same runs, beside the paper's structure.
    config_changes : dict, optional
        Changes to the default :class:`tireforce.pipeline.EstimatorConfig` of tireforce.
    workers : int
        Processes for the simulation of the mixes and for the module fits of each training.
    note : callable, optional
        ``note(message)`` at each phase (progress text).
    progress_factory : callable, optional
        ``progress_factory(description) -> progress(done, total)`` for long phases.

    Returns
    -------
    ReproductionResult
    """
    from tireforce.pipeline import EstimatorConfig, OnlineEstimator
    from tireforce.simulator import generate_mix

    def prog(desc):
        return progress_factory(desc) if progress_factory else None

    timings: dict[str, float] = {}
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    note(f"simulating the training mix ({train_runs} runs) and the test mix ({test_runs} runs)")
    train_paths = generate_mix(
        "train-mix",
        train_runs,
        work_dir / "train-mix",
        seed=0,
        workers=workers,
        progress=prog("simulating train-mix"),
    )
    test_paths = (
        generate_mix(
            "test-mix",
            test_runs,
            work_dir / "test-mix",
            seed=1,
            workers=workers,
            progress=prog("simulating test-mix"),
        )
        if test_runs
        else []
    )
    train = [df for _, df in _read_mix(train_paths)]
    test_sets = _simulate_runs(PAPER_RUNS, seed=1000, progress_note=note) + _read_mix(test_paths)
    timings["simulate"] = time.perf_counter() - t0

    groups = {g: list(spec["runs"]) for g, spec in GROUPS.items()}
    mix_names = [n for n, _ in test_sets if n not in PAPER_RUNS]
    if mix_names:
        groups[TEST_MIX_GROUP] = mix_names

    # the paper's reproduction: its structure (force networks with the EKF's v), not the
    # physics-first default
    base_cfg = EstimatorConfig(mode="networks")
    if config_changes:
        base_cfg = dataclasses.replace(base_cfg, **config_changes)
    physics_names = [b for b in baselines if b not in ("kmeans-rbf", "dugoff-mu")]
    physics = build_baselines(physics_names, config=base_cfg) if physics_names else {}
    labels = dict(BASELINE_LABELS)
    labels["tireforce"] = "LM-MMSOFNN as built here (networks mode)"
    labels[PHYSICS_FIRST] = "tireforce's default: physics observers + friction fusion"

    results: list[EvaluationResult] = []
    history: dict[str, dict[str, list]] = {}
    timings["train_tireforce"] = timings["train_kmeans"] = timings["train_ablations"] = 0.0
    timings["train_physics_first"] = 0.0
    physics_result: EvaluationResult | None = None
    for i, seed in enumerate(seeds):
        cfg = dataclasses.replace(base_cfg, seed=seed)
        note(f"seed {seed}: training tireforce on {len(train)} runs")
        t0 = time.perf_counter()
        model = OnlineEstimator(config=cfg).fit(
            train, progress=prog(f"training (seed {seed})"), workers=workers
        )
        timings["train_tireforce"] += time.perf_counter() - t0
        if i == 0:
            history = dict(getattr(model, "training_history_", {}) or {})
        estimators: dict[str, Any] = {"tireforce": model}
        if physics_first:
            note(f"seed {seed}: training the physics-first estimator (the default)")
            t0 = time.perf_counter()
            estimators[PHYSICS_FIRST] = OnlineEstimator(config=EstimatorConfig(seed=seed)).fit(
                train, workers=workers
            )
            timings["train_physics_first"] += time.perf_counter() - t0
        if "dugoff-mu" in baselines:  # Dugoff on this model's mu: depends on the seed
            estimators.update(build_baselines(["dugoff-mu"], config=cfg, estimator=model))
        if "kmeans-rbf" in baselines:
            note(f"seed {seed}: training K-means-RBF (same features and modules)")
            t0 = time.perf_counter()
            estimators["kmeans-rbf"] = train_kmeans_rbf(cfg, None, train)
            timings["train_kmeans"] += time.perf_counter() - t0
        for name in ablations if (ablation_seeds is None or seed in ablation_seeds) else ():
            changes = dict(ABLATIONS[name])
            if "learner_params" in changes:
                changes["learner_params"] = _ablation_params(cfg, changes["learner_params"])
            acfg = dataclasses.replace(cfg, **changes)
            if _effective(acfg) == _effective(cfg):
                continue  # the ablation equals the default configuration
            note(f"seed {seed}: training {name}")
            t0 = time.perf_counter()
            estimators[name] = OnlineEstimator(config=acfg).fit(train, workers=workers)
            timings["train_ablations"] += time.perf_counter() - t0
        note(f"seed {seed}: estimating and scoring {len(test_sets)} unseen runs")
        t0 = time.perf_counter()
        res = evaluate(
            estimators,
            test_sets,
            groups=groups,
            labels=labels,
            progress=prog(f"evaluating (seed {seed})"),
        )
        if physics:
            # deterministic: run once, reuse for every seed
            if physics_result is None:
                physics_result = evaluate(physics, test_sets, groups=groups, labels=labels)
            res = _merge(res, physics_result)
        timings["evaluate"] = timings.get("evaluate", 0.0) + time.perf_counter() - t0
        results.append(res)
    return ReproductionResult(
        results=results,
        datasets=test_sets,
        training_history=history,
        timings=timings,
        config=_config_dict(base_cfg),
    )


def _effective(cfg) -> tuple:
    """A configuration with the learner defaults filled in (to spot no-op ablations)."""
    from tireforce import pipeline

    defaults = dict(getattr(pipeline, "LEARNER_DEFAULTS", {}).get(cfg.learner, {}))
    defaults.setdefault("consequent", "constant")
    params = {**defaults, **dict(cfg.learner_params)}
    return (dataclasses.replace(cfg, learner_params={}), sorted(params.items(), key=str))


def _ablation_params(cfg, changes: dict[str, Any]) -> dict[str, Any]:
    """The learner parameters of an ablation; a fixed structure gets the maximum rule count."""
    from tireforce import pipeline

    defaults = dict(getattr(pipeline, "LEARNER_DEFAULTS", {}).get(cfg.learner, {}))
    params = {**dict(cfg.learner_params), **changes}
    if params.get("structure") == "fixed" and "n_rules_init" not in params:
        params["n_rules_init"] = int({**defaults, **params}.get("max_rules", 10))
    return params


def _merge(a: EvaluationResult, b: EvaluationResult) -> EvaluationResult:
    """Methods of ``a`` followed by those of ``b`` (same datasets and groups)."""
    return EvaluationResult(
        methods=a.methods + [m for m in b.methods if m not in a.methods],
        datasets=a.datasets,
        groups=a.groups,
        tables={**b.tables, **a.tables},
        scalars={**b.scalars, **a.scalars},
        estimates={**b.estimates, **a.estimates},
        labels={**b.labels, **a.labels},
    )


__all__ = [
    "ABLATIONS",
    "GROUPS",
    "PAPER_RUNS",
    "TEST_MIX_GROUP",
    "ReproductionResult",
    "run_reproduction",
]
