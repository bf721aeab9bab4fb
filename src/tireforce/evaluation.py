"""Score estimators (tireforce and the baselines) against ground truth, file by file and pooled.

:func:`evaluate` runs each estimator's batch ``predict`` on the *sensor columns only* of each
dataset (``df[sensor_view(df.columns)]``: truth never reaches an estimator) and scores the output
with :mod:`tireforce.metrics`: the paper's per-wheel NRMS/RMSE/MAE tables, mu MAE, road-type
accuracy, the mu-jump response and the LTR error. "Pooled" scores concatenate the samples of all
files (of a group) before computing each metric, so NRMS is normalised by the peak over the pool.
:func:`aggregate_results` turns several results (e.g. five seeds, as the paper averages five
runs) into mean and standard deviation.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from tireforce import metrics
from tireforce.contract import FORCE_COLUMNS, sensor_view

POOLED = "pooled"

#: Paper tables that belong beside each direction: simulation (5-7) and real vehicle (8-10).
PAPER_TABLE_OF: dict[str, dict[str, int]] = {
    "fx": {"simulation": 5, "real vehicle": 8},
    "fy": {"simulation": 6, "real vehicle": 9},
    "fz": {"simulation": 7, "real vehicle": 10},
}

_DIRECTION_NAME = {
    "fx": "Longitudinal force Fx",
    "fy": "Lateral force Fy",
    "fz": "Vertical force Fz",
}


@dataclass
class EvaluationResult:
    """Scores of several estimators on several datasets.

    Attributes
    ----------
    methods : list of str
        Estimator names in the order given (the first is the main method).
    datasets : list of str
        Dataset names.
    groups : dict of str to list of str
        Pools of datasets; always has ``"pooled"`` (all datasets).
    tables : dict
        ``tables[method][dataset_or_group][direction]`` -> DataFrame in the paper's layout.
    scalars : dict
        ``scalars[method][dataset_or_group]`` -> dict with ``mu_mae`` [-],
        ``road_type_accuracy`` [-], ``ltr`` (dict of mae, rmse, max_abs [-]),
        ``mu_jump`` (per dataset only, see :func:`tireforce.metrics.mu_jump_response`) and
        ``predict_seconds`` [s].
    estimates : dict
        ``estimates[method][dataset]`` -> the estimate DataFrame (not serialised).
    labels : dict of str to str
        Optional longer description of each method (e.g. "stand-in for [25]").
    """

    methods: list[str]
    datasets: list[str]
    groups: dict[str, list[str]]
    tables: dict[str, dict[str, dict[str, pd.DataFrame]]]
    scalars: dict[str, dict[str, dict[str, Any]]]
    estimates: dict[str, dict[str, pd.DataFrame]] = field(default_factory=dict, repr=False)
    labels: dict[str, str] = field(default_factory=dict)

    # -- access -----------------------------------------------------------------------------
    def table(self, method: str, dataset: str = POOLED, direction: str = "fx") -> pd.DataFrame:
        """One error table (rows NRMS/RMSE/MAE, columns per wheel)."""
        return self.tables[method][dataset][direction]

    def mean_nrms(self, method: str, dataset: str = POOLED) -> float:
        """Mean NRMS over the 12 force channels [%] (a single ranking number)."""
        vals = [
            self.tables[method][dataset][d].loc["NRMS (%)"].to_numpy(dtype=float)
            for d in metrics.DIRECTIONS
        ]
        return float(np.nanmean(np.concatenate(vals)))

    def best_baseline(self, dataset: str = POOLED) -> str | None:
        """The non-main method with the lowest mean NRMS, or ``None`` when there is none."""
        others = self.methods[1:]
        if not others:
            return None
        return min(others, key=lambda m: self.mean_nrms(m, dataset))

    def comparison_table(
        self, direction: str, dataset: str = POOLED, paper: Sequence[int] | None = None
    ) -> pd.DataFrame:
        """All methods' rows of one direction, with the paper's published rows beneath.

        Parameters
        ----------
        direction : {"fx", "fy", "fz"}
        dataset : str, optional
            A dataset or group name.
        paper : sequence of int, optional
            Paper table numbers to append (default: the simulation and the real-vehicle table
            of this direction, e.g. 5 and 8 for ``fx``).

        Returns
        -------
        DataFrame
            MultiIndex (method, metric); columns per wheel in the paper's labels.
        """
        parts = {m: self.tables[m][dataset][direction] for m in self.methods}
        nums = list(PAPER_TABLE_OF[direction].values()) if paper is None else list(paper)
        for n in nums:
            if metrics.PAPER_TABLES[n]["direction"] != direction:
                continue
            for name in metrics.PAPER_TABLES[n]["methods"]:
                parts[f"paper T{n}: {name}"] = metrics.paper_table(n, name)
        return pd.concat(parts, names=["method", "metric"])

    # -- text output ------------------------------------------------------------------------
    def format_tables(self, dataset: str = POOLED, paper: Sequence[int] | None = None) -> str:
        """The three error tables as text in the paper's layout, the paper's numbers beside.

        Parameters
        ----------
        dataset : str, optional
            A dataset or group name.
        paper : sequence of int, optional
            Paper tables to show (default: simulation and real-vehicle tables of each direction).

        Returns
        -------
        str
        """
        lines = [f"== {dataset} =="]
        for d in metrics.DIRECTIONS:
            nums = [
                n
                for n in (paper or PAPER_TABLE_OF[d].values())
                if metrics.PAPER_TABLES[n]["direction"] == d
            ]
            lines.append(f"-- {_DIRECTION_NAME[d]} (paper Tables {', '.join(map(str, nums))}) --")
            tab = self.comparison_table(d, dataset, nums)
            lines.append(_format_frame(tab))
        lines.append("-- scalar metrics --")
        lines.append(_format_frame(self.scalar_frame(dataset)))
        return "\n".join(lines)

    def scalar_frame(self, dataset: str = POOLED) -> pd.DataFrame:
        """mu MAE, road-type accuracy, LTR MAE and mean NRMS of every method on ``dataset``."""
        rows = {}
        for m in self.methods:
            s = self.scalars[m][dataset]
            row = {
                "mean NRMS (%)": self.mean_nrms(m, dataset),
                "mu MAE": s.get("mu_mae"),
                "road-type acc.": s.get("road_type_accuracy"),
                "LTR MAE": (s.get("ltr") or {}).get("mae"),
            }
            jump = s.get("mu_jump")
            if jump is None and dataset in self.groups:
                # a group shows the mu-jump response of its first member run with a jump
                for member in self.groups[dataset]:
                    cand = self.scalars[m][member].get("mu_jump")
                    if cand and cand.get("has_jump"):
                        jump = cand
                        break
            if jump and jump.get("has_jump"):
                row["mu detect (s)"] = jump.get("detection_time")
                row["mu settle (s)"] = jump.get("settling_time")
            rows[m] = row
        return pd.DataFrame(rows).T.astype(float)

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (NaN becomes ``None``), estimates left out."""
        tables = {
            m: {
                ds: {d: _frame_to_dict(t) for d, t in per_dir.items()}
                for ds, per_dir in per_ds.items()
            }
            for m, per_ds in self.tables.items()
        }
        return _json_safe(
            {
                "methods": self.methods,
                "labels": self.labels,
                "datasets": self.datasets,
                "groups": self.groups,
                "tables": tables,
                "scalars": self.scalars,
                "paper_tables": metrics.PAPER_TABLES,
                "paper_scalars": metrics.PAPER_SCALARS,
            }
        )

    def to_json(self, indent: int | None = 1) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)


def _frame_to_dict(df: pd.DataFrame) -> dict[str, dict[str, float]]:
    return {str(r): {str(c): float(df.loc[r, c]) for c in df.columns} for r in df.index}


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return None if not np.isfinite(obj) else float(obj)
    return obj


def _format_frame(df: pd.DataFrame) -> str:
    def fmt(v: Any) -> str:
        if v is None or (isinstance(v, float) and not np.isfinite(v)):
            return "n/a"
        if isinstance(v, float):
            return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"
        return str(v)

    return df.to_string(float_format=None, formatters={c: fmt for c in df.columns}, na_rep="n/a")


# -- scoring ------------------------------------------------------------------------------------
def _score(truth: pd.DataFrame, est: pd.DataFrame, road_types) -> tuple[dict, dict]:
    tables = metrics.force_error_tables(truth, est)
    s: dict[str, Any] = {"mu_mae": None, "road_type_accuracy": None, "ltr": None}
    if "mu" in truth.columns and "mu" in est.columns and np.isfinite(truth["mu"]).any():
        s["mu_mae"] = metrics.mu_mae(truth, est)
        if "road_type" in est.columns:
            s["road_type_accuracy"] = metrics.road_type_accuracy(truth, est, road_types)
        s["friction"] = metrics.friction_scores(truth, est, road_types)
    if all(c in truth.columns for c in FORCE_COLUMNS["fz"]):
        s["ltr"] = metrics.ltr_error(truth, est)
    return tables, s


def evaluate(
    estimators: Mapping[str, Any],
    datasets: Sequence[tuple[str, pd.DataFrame]],
    *,
    groups: Mapping[str, Sequence[str]] | None = None,
    road_types: Sequence[tuple[str, float]] = metrics.DEFAULT_ROAD_TYPES,
    labels: Mapping[str, str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> EvaluationResult:
    """Run every estimator on every dataset and score it, per file and pooled.

    Parameters
    ----------
    estimators : mapping of str to estimator
        Objects with ``predict(df) -> DataFrame`` (one row per input row, the contract's
        estimate columns). The first is the main method (tireforce).
    datasets : sequence of (str, DataFrame)
        Named datasets with sensor and truth columns.
    groups : mapping of str to sequence of str, optional
        Extra pools of datasets, e.g. ``{"simulation": ["paper-sim", "paper-mu-jump"]}``;
        ``"pooled"`` (all datasets) is always added.
    road_types : sequence of (str, float), optional
        Road types for the road-type accuracy (truth mu snapped to the nearest).
    labels : mapping of str to str, optional
        Longer method descriptions for the report.
    progress : callable, optional
        ``progress(done, total)`` after each (estimator, dataset) run.

    Returns
    -------
    EvaluationResult
    """
    if not estimators:
        raise ValueError("no estimator to evaluate")
    if not datasets:
        raise ValueError("no dataset to evaluate on")
    names = [n for n, _ in datasets]
    if len(set(names)) != len(names):
        raise ValueError(f"dataset names must be unique: {names}")
    all_groups = {POOLED: names}
    for g, members in (groups or {}).items():
        unknown = set(members) - set(names)
        if unknown:
            raise ValueError(f"group {g!r} names unknown datasets {sorted(unknown)}")
        if members:
            all_groups[g] = list(members)

    methods = list(estimators)
    tables: dict = {m: {} for m in methods}
    scalars: dict = {m: {} for m in methods}
    estimates: dict = {m: {} for m in methods}
    total, done = len(methods) * len(datasets), 0
    for m, est in estimators.items():
        for name, df in datasets:
            start = time.perf_counter()
            out = est.predict(df[sensor_view(df.columns)])
            elapsed = time.perf_counter() - start
            if len(out) != len(df):
                raise ValueError(f"{m} returned {len(out)} rows for the {len(df)} rows of {name}")
            out = out.reset_index(drop=True)
            estimates[m][name] = out
            truth = df.reset_index(drop=True)
            tables[m][name], s = _score(truth, out, road_types)
            if "mu" in df.columns and "mu" in out.columns:
                s["mu_jump"] = metrics.mu_jump_response(
                    truth["t"].to_numpy(dtype=float),
                    truth["mu"].to_numpy(dtype=float),
                    out["mu"].to_numpy(dtype=float),
                )
            s["predict_seconds"] = elapsed
            s["samples"] = len(df)
            scalars[m][name] = s
            done += 1
            if progress is not None:
                progress(done, total)
        frames = dict(datasets)
        for g, members in all_groups.items():
            truth = pd.concat([frames[n] for n in members], ignore_index=True)
            out = pd.concat([estimates[m][n] for n in members], ignore_index=True)
            # pooled frames concatenate files: time restarts, so compare rows, not stamps
            truth = truth.drop(columns=["t"], errors="ignore")
            tables[m][g], s = _score(truth, out.drop(columns=["t"], errors="ignore"), road_types)
            s["samples"] = len(truth)
            s["predict_seconds"] = float(sum(scalars[m][n]["predict_seconds"] for n in members))
            scalars[m][g] = s
    return EvaluationResult(
        methods=methods,
        datasets=names,
        groups=all_groups,
        tables=tables,
        scalars=scalars,
        estimates=estimates,
        labels=dict(labels or {}),
    )


def aggregate_results(
    results: Sequence[EvaluationResult], dataset: str = POOLED, row: str = "NRMS (%)"
) -> pd.DataFrame:
    """Mean and standard deviation of one metric row over several results (e.g. five seeds).

    Parameters
    ----------
    results : sequence of EvaluationResult
        Results with the same methods (methods missing from a result are skipped there).
    dataset : str, optional
        Dataset or group name.
    row : str, optional
        One of :data:`tireforce.metrics.METRIC_ROWS`.

    Returns
    -------
    DataFrame
        Index: methods; columns: MultiIndex (channel, "mean" | "sd"), channels ``Fxfl`` ...
        ``Fzrr``; ``sd`` is the sample standard deviation (ddof 1; 0 for a single result).
    """
    if not results:
        raise ValueError("no results to aggregate")
    methods: list[str] = []
    for r in results:
        methods += [m for m in r.methods if m not in methods]
    out = {}
    for m in methods:
        vals = []
        for r in results:
            if m in r.tables:
                vals.append(
                    np.concatenate(
                        [
                            r.tables[m][dataset][d].loc[row].to_numpy(dtype=float)
                            for d in metrics.DIRECTIONS
                        ]
                    )
                )
        arr = np.vstack(vals)
        sd = arr.std(axis=0, ddof=1) if arr.shape[0] > 1 else np.zeros(arr.shape[1])
        out[m] = np.concatenate([arr.mean(axis=0), sd])
    channels = [
        metrics.paper_column(d, w) for d in metrics.DIRECTIONS for w in ("fl", "fr", "rl", "rr")
    ]
    cols = pd.MultiIndex.from_tuples(
        [(c, "mean") for c in channels] + [(c, "sd") for c in channels]
    )
    df = pd.DataFrame(out, index=cols).T
    return df.reindex(columns=pd.MultiIndex.from_product([channels, ["mean", "sd"]]))


def format_mean_sd(agg: pd.DataFrame, digits: int = 2) -> pd.DataFrame:
    """Render :func:`aggregate_results` as strings ``"mean ± sd"`` (one column per channel)."""
    channels = list(dict.fromkeys(c for c, _ in agg.columns))
    return pd.DataFrame(
        {
            c: [
                f"{agg.loc[m, (c, 'mean')]:.{digits}f} ± {agg.loc[m, (c, 'sd')]:.{digits}f}"
                for m in agg.index
            ]
            for c in channels
        },
        index=agg.index,
    )


# -- baselines ----------------------------------------------------------------------------------
#: Baselines by name, in report order, with their labels.
BASELINE_LABELS: dict[str, str] = {
    "floor": "physics floor: Eq. 16 from low-passed a_x, a_y; planar axle Fy; wheel-spin Fx",
    "kmeans-rbf": "the paper's K-means-RBF: same features, modules and splits (Tables 8-10)",
    "physobs": "stand-in for [25]: load transfer + wheel-torque KF + planar axle forces",
    "dugoff": "stand-in for [25]: Dugoff tire model on estimated slips, nominal mu 0.85",
    "dugoff-mu": "stand-in for [25]: Dugoff tire model on estimated slips and tireforce's mu",
    "pure-physics": "pure physics: Eq. 16 load transfer + planar equations, split by load",
}

#: K-means-RBF size by validation among {10, 20, 40} (design note §10.1): trained on 9 runs of a
#: 12-run train-mix and scored on the other 3 (never on test runs): 40 centres (four times the
#: estimator's 10 rules, the strongest baseline).
KMEANS_RBF_PARAMS: dict[str, Any] = {"n_centers": 40, "p_neighbors": 2, "ridge": 1e-6}


def parse_baselines(spec: str | Sequence[str] | None) -> list[str]:
    """Baseline names from ``"all"``, ``"none"``, or a comma-separated list.

    Raises
    ------
    ValueError
        On an unknown name.
    """
    if spec is None:
        return []
    items = [spec] if isinstance(spec, str) else list(spec)
    names: list[str] = []
    for item in items:
        for name in (s.strip() for s in item.split(",")):
            if not name or name == "none":
                continue
            if name == "all":
                names += [n for n in BASELINE_LABELS if n not in names]
            elif name in BASELINE_LABELS:
                if name not in names:
                    names.append(name)
            else:
                raise ValueError(
                    f"unknown baseline {name!r}; choose from all, {', '.join(BASELINE_LABELS)}"
                )
    return names


def build_baselines(
    names: Sequence[str],
    *,
    vehicle=None,
    config=None,
    train_datasets: Sequence[pd.DataFrame] | None = None,
    kmeans_params: Mapping[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
    estimator=None,
) -> dict[str, Any]:
    """Build (and, for K-means-RBF, train) the named baselines.

    Parameters
    ----------
    names : sequence of str
        Names from :data:`BASELINE_LABELS`.
    vehicle : VehicleParams, optional
        The vehicle of the model under test.
    config : EstimatorConfig, optional
        The configuration of the model under test; K-means-RBF copies it with
        ``learner="kmeans-rbf"`` (same features, modules, conditioning and seed) and the
        physics baselines use its conditioning mode.
    train_datasets : sequence of DataFrame, optional
        Training data for K-means-RBF (required when it is named).
    kmeans_params : mapping, optional
        K-means-RBF parameters (default :data:`KMEANS_RBF_PARAMS`).
    progress : callable, optional
        Passed to the K-means-RBF ``fit``.
    estimator : OnlineEstimator, optional
        The model under test: the friction source of ``dugoff-mu`` (required when named).

    Returns
    -------
    dict of str to estimator
    """
    from tireforce.baselines.physics import PHYSICS_BASELINES

    conditioning = getattr(config, "conditioning", "default")
    out: dict[str, Any] = {}
    for name in names:
        if name == "floor":
            from tireforce.baselines.floor import PhysicsFloor

            out[name] = PhysicsFloor(vehicle)
        elif name == "dugoff-mu":
            from tireforce.baselines.dugoff_mu import DugoffOnEstimatedMu

            if estimator is None:
                raise ValueError("the dugoff-mu baseline needs the estimator's mu (estimator=)")
            out[name] = DugoffOnEstimatedMu(estimator, vehicle, conditioning=conditioning)
        elif name in PHYSICS_BASELINES:
            out[name] = PHYSICS_BASELINES[name](vehicle, conditioning=conditioning)
        elif name == "kmeans-rbf":
            if not train_datasets:
                raise ValueError("the kmeans-rbf baseline needs training data (--train-data)")
            out[name] = train_kmeans_rbf(config, vehicle, train_datasets, kmeans_params, progress)
        else:
            raise ValueError(f"unknown baseline {name!r}")
    return out


def train_kmeans_rbf(config, vehicle, train_datasets, kmeans_params=None, progress=None):
    """Train the K-means-RBF baseline: the estimator with ``learner="kmeans-rbf"``.

    Parameters
    ----------
    config : EstimatorConfig or None
        Configuration of the model under test (default configuration when ``None``).
    vehicle : VehicleParams or None
    train_datasets : sequence of DataFrame
    kmeans_params : mapping, optional
    progress : callable, optional

    Returns
    -------
    OnlineEstimator
    """
    import dataclasses

    from tireforce.pipeline import EstimatorConfig, OnlineEstimator

    base = config if config is not None else EstimatorConfig()
    cfg = dataclasses.replace(
        base,
        learner="kmeans-rbf",
        learner_params=dict(kmeans_params or KMEANS_RBF_PARAMS),
        mu_learner_params=None,
        mode="networks",  # a network baseline: its force modules are k-means RBF nets
        friction_source=None,
    )
    return OnlineEstimator(vehicle=vehicle, config=cfg).fit(list(train_datasets), progress=progress)


__all__ = [
    "BASELINE_LABELS",
    "KMEANS_RBF_PARAMS",
    "PAPER_TABLE_OF",
    "POOLED",
    "EvaluationResult",
    "aggregate_results",
    "build_baselines",
    "evaluate",
    "format_mean_sd",
    "parse_baselines",
    "train_kmeans_rbf",
]
