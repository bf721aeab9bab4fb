"""Error metrics of the paper's Section 4 (design note S39-S40) and the paper's published numbers.

All force metrics are computed per channel (one wheel, one direction) and skip the rows where the
truth is NaN (a simulator or a force hub may leave gaps). A NaN *estimate* where the truth is
defined is an estimator failure and raises :class:`ValueError` - it is never averaged away.

* NRMS = sqrt(sum (F - F_hat)^2 / N) / max|F|, in percent (S40);
* RMSE = sqrt(sum (F - F_hat)^2 / N) [N];
* MAE = sum |F - F_hat| / N [N];
* LTR = (Fz_fl + Fz_rl - Fz_fr - Fz_rr) / sum Fz (S39).

Tables come in the paper's layout: rows ``NRMS (%)``, ``RMSE (N)``, ``MAE (N)``, columns
``Fxfl Fxfr Fxrl Fxrr`` (one table per direction).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.physics import load_transfer_ratio

if TYPE_CHECKING:  # imported where a table is built (friction.scores imports this module)
    import pandas as pd

#: Row labels of the paper's error tables (Tables 5-10).
METRIC_ROWS: tuple[str, str, str] = ("NRMS (%)", "RMSE (N)", "MAE (N)")

#: Force directions in table order.
DIRECTIONS: tuple[str, str, str] = ("fx", "fy", "fz")

#: Road types of the paper's Section 3.5 (name, prototype mu) used to score road classification.
DEFAULT_ROAD_TYPES: tuple[tuple[str, float], ...] = (
    ("dry_asphalt", 0.85),
    ("gravel", 0.60),
    ("ice", 0.25),
)


def paper_column(direction: str, wheel: str) -> str:
    """Column label of the paper's tables, e.g. ``paper_column("fx", "fl") == "Fxfl"``."""
    return f"F{direction[1]}{wheel}"


def _valid_pairs(truth, est) -> tuple[np.ndarray, np.ndarray]:
    """Truth and estimate on the rows where the truth is defined.

    Raises
    ------
    ValueError
        On a shape mismatch, when no truth is defined, or when the estimate is NaN/inf
        where the truth is defined.
    """
    truth = np.asarray(truth, dtype=float).ravel()
    est = np.asarray(est, dtype=float).ravel()
    if truth.shape != est.shape:
        raise ValueError(f"truth has {truth.size} samples but the estimate has {est.size}")
    keep = np.isfinite(truth)
    if not keep.any():
        raise ValueError("no finite truth value to score against")
    t, e = truth[keep], est[keep]
    bad = ~np.isfinite(e)
    if bad.any():
        raise ValueError(
            f"the estimate is NaN or infinite at {int(bad.sum())} of {e.size} scored samples"
        )
    return t, e


def rmse(truth, est) -> float:
    """Root-mean-square error, S40: sqrt(sum (F - F_hat)^2 / N).

    Parameters
    ----------
    truth, est : array_like, shape (n,)
        True and estimated values [unit of the channel]; rows with NaN truth are skipped.

    Returns
    -------
    float
        RMSE [unit of the channel].
    """
    t, e = _valid_pairs(truth, est)
    return float(np.sqrt(np.mean((t - e) ** 2)))


def mae(truth, est) -> float:
    """Mean absolute error, S40: sum |F - F_hat| / N.

    Parameters
    ----------
    truth, est : array_like, shape (n,)
        True and estimated values [unit of the channel]; rows with NaN truth are skipped.

    Returns
    -------
    float
        MAE [unit of the channel].
    """
    t, e = _valid_pairs(truth, est)
    return float(np.mean(np.abs(t - e)))


def nrms(truth, est) -> float:
    """Normalised root-mean-square error in percent, S40: 100 RMSE / max|F|.

    Parameters
    ----------
    truth, est : array_like, shape (n,)
        True and estimated values [unit of the channel]; rows with NaN truth are skipped.

    Returns
    -------
    float
        NRMS [%]. ``nan`` when the truth is identically zero (the ratio is undefined);
        :func:`force_error_tables` keeps it and :meth:`EvaluationResult.format_tables` prints it
        as ``n/a``.
    """
    t, e = _valid_pairs(truth, est)
    peak = float(np.max(np.abs(t)))
    if peak == 0.0:
        return float("nan")
    return float(100.0 * np.sqrt(np.mean((t - e) ** 2)) / peak)


def _check_aligned(truth_df: pd.DataFrame, est_df: pd.DataFrame) -> None:
    if len(truth_df) != len(est_df):
        raise ValueError(
            f"truth has {len(truth_df)} rows but the estimate has {len(est_df)}: "
            "an estimate must have one row per input row"
        )
    if "t" in truth_df.columns and "t" in est_df.columns:
        tt = truth_df["t"].to_numpy(dtype=float)
        te = est_df["t"].to_numpy(dtype=float)
        if not np.allclose(tt, te, rtol=0.0, atol=1e-9, equal_nan=True):
            raise ValueError("time stamps of the truth and the estimate differ")


def force_error_tables(truth_df: pd.DataFrame, est_df: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per-wheel NRMS/RMSE/MAE of the tire forces in the paper's layout (Tables 5-10).

    Parameters
    ----------
    truth_df : DataFrame
        Ground truth with the contract columns ``fx_fl`` ... ``fz_rr`` [N].
    est_df : DataFrame
        Estimates, one row per truth row, same columns [N].

    Returns
    -------
    dict of str to DataFrame
        Keys ``"fx"``, ``"fy"``, ``"fz"``; each table has the index ``METRIC_ROWS`` and the
        columns ``Fxfl Fxfr Fxrl Fxrr`` (``Fy..``, ``Fz..``).
    """
    import pandas as pd

    _check_aligned(truth_df, est_df)
    tables: dict[str, pd.DataFrame] = {}
    for d in DIRECTIONS:
        cols = {}
        for w, col in zip(WHEELS, FORCE_COLUMNS[d], strict=True):
            for frame, what in ((truth_df, "truth"), (est_df, "estimate")):
                if col not in frame.columns:
                    raise ValueError(f"the {what} has no column {col!r}")
            t = truth_df[col].to_numpy(dtype=float)
            e = est_df[col].to_numpy(dtype=float)
            cols[paper_column(d, w)] = [nrms(t, e), rmse(t, e), mae(t, e)]
        tables[d] = pd.DataFrame(cols, index=list(METRIC_ROWS))
    return tables


def mu_mae(truth_df: pd.DataFrame, est_df: pd.DataFrame) -> float:
    """Mean absolute error of the road adhesion coefficient (the paper's Fig. 11a/18a figure).

    Parameters
    ----------
    truth_df, est_df : DataFrame
        Truth and estimate, both with a ``mu`` column [-]; rows with NaN truth are skipped.

    Returns
    -------
    float
        MAE of mu [-].
    """
    _check_aligned(truth_df, est_df)
    return mae(truth_df["mu"].to_numpy(dtype=float), est_df["mu"].to_numpy(dtype=float))


def snap_road_type(mu, road_types: Sequence[tuple[str, float]] = DEFAULT_ROAD_TYPES) -> np.ndarray:
    """Nearest-prototype road type of each mu value (design note S26, reading I1).

    Parameters
    ----------
    mu : array_like, shape (n,)
        Adhesion coefficient [-]; NaN gives an empty string.
    road_types : sequence of (str, float)
        Road-type names and prototype mu values.

    Returns
    -------
    ndarray of str, shape (n,)
    """
    mu = np.asarray(mu, dtype=float).ravel()
    names = np.array([name for name, _ in road_types], dtype=object)
    protos = np.array([m for _, m in road_types], dtype=float)
    idx = np.argmin(np.abs(np.nan_to_num(mu, nan=0.0)[:, None] - protos[None, :]), axis=1)
    out = names[idx]
    out[~np.isfinite(mu)] = ""
    return out


def road_type_accuracy(
    truth_df: pd.DataFrame,
    est_df: pd.DataFrame,
    road_types: Sequence[tuple[str, float]] = DEFAULT_ROAD_TYPES,
) -> float:
    """Share of samples whose estimated road type is the true mu's nearest prototype.

    The true road type is the truth ``mu`` snapped to the nearest of ``road_types`` (so the
    paper's 0.35 snow/ice road counts as ``ice`` with the default types, as in its Section 4.1).

    Parameters
    ----------
    truth_df : DataFrame
        Truth with a ``mu`` column [-]; rows with NaN mu are skipped.
    est_df : DataFrame
        Estimate with a ``road_type`` column (str).
    road_types : sequence of (str, float)
        Road types the estimator knows.

    Returns
    -------
    float
        Accuracy in [0, 1] [-].
    """
    _check_aligned(truth_df, est_df)
    mu = truth_df["mu"].to_numpy(dtype=float)
    keep = np.isfinite(mu)
    if not keep.any():
        raise ValueError("no finite truth mu to score the road type against")
    true_type = snap_road_type(mu[keep], road_types)
    est_type = est_df["road_type"].astype(str).to_numpy()[keep]
    return float(np.mean(true_type == est_type))


def friction_scores(
    truth_df: pd.DataFrame,
    est_df: pd.DataFrame,
    road_types: Sequence[tuple[str, float]] = DEFAULT_ROAD_TYPES,
) -> dict[str, float | None]:
    """mu and road-type scores overall and over the samples the estimate flags observable.

    Parameters
    ----------
    truth_df : DataFrame
        Truth with ``mu`` [-]; rows with NaN mu are skipped.
    est_df : DataFrame
        Estimate with ``mu`` [-], ``road_type`` and ``mu_observable`` (bool; a missing column
        counts as never observable).
    road_types : sequence of (str, float)
        Road types the estimator knows.

    Returns
    -------
    dict
        ``mu_mae``, ``mu_mae_observable`` [-] (None without observable samples),
        ``observable_share`` [-] (share of scored samples flagged observable),
        ``road_type_accuracy`` and ``road_type_accuracy_observable`` [-].
    """
    _check_aligned(truth_df, est_df)
    mu = truth_df["mu"].to_numpy(dtype=float)
    keep = np.isfinite(mu)
    if not keep.any():
        raise ValueError("no finite truth mu to score against")
    est_mu = est_df["mu"].to_numpy(dtype=float)
    if "mu_observable" in est_df.columns:
        obs = est_df["mu_observable"].to_numpy(dtype=bool) & keep
    else:
        obs = np.zeros(len(mu), dtype=bool)
    right = np.zeros(len(mu), dtype=bool)
    if "road_type" in est_df.columns:
        right[keep] = (
            snap_road_type(mu[keep], road_types) == est_df["road_type"].astype(str).to_numpy()[keep]
        )
    err = np.abs(mu - est_mu)
    if not np.all(np.isfinite(err[keep])):
        raise ValueError("non-finite mu estimate where the truth is defined")
    return {
        "mu_mae": float(err[keep].mean()),
        "mu_mae_observable": float(err[obs].mean()) if obs.any() else None,
        "observable_share": float(obs.sum() / keep.sum()),
        "road_type_accuracy": float(right[keep].mean()) if "road_type" in est_df else None,
        "road_type_accuracy_observable": (
            float(right[obs].mean()) if obs.any() and "road_type" in est_df else None
        ),
    }


def mu_jump_response(
    t,
    mu_true,
    mu_est,
    *,
    jump_threshold: float = 0.1,
    tolerance: float = 0.05,
) -> dict[str, float | bool | None]:
    """How an estimate follows the first step of the true mu (the paper's Fig. 11a run).

    Criteria (all times relative to the jump):

    * **jump**: the first sample where |mu_true - mu_true[0]| > ``jump_threshold``; the old level
      is the median of mu_true before it, the new level the median of mu_true from 1 s after it
      to the end (or to the end of the run when it is shorter).
    * **detection**: the first sample at or after the jump where the estimate has crossed the
      midpoint between the old and the new level. An estimate whose median over the second
      before the jump already lies on the new side has detected nothing (``detected`` False).
    * **settling**: the earliest sample after which the estimate stays within ``tolerance`` of
      the new level until the end of the run.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time [s].
    mu_true, mu_est : array_like, shape (n,)
        True and estimated adhesion coefficient [-].
    jump_threshold : float, optional
        Smallest change of mu_true that counts as a jump [-].
    tolerance : float, optional
        Settling band around the new level [-].

    Returns
    -------
    dict
        ``has_jump`` (bool), ``jump_time`` [s], ``mu_before``, ``mu_after`` [-], ``detected``
        (bool), ``detection_time`` [s] and ``settling_time`` [s]. Times are ``None`` when they
        do not apply (no jump in the truth, never detected, never settled).
    """
    t = np.asarray(t, dtype=float).ravel()
    mu_true = np.asarray(mu_true, dtype=float).ravel()
    mu_est = np.asarray(mu_est, dtype=float).ravel()
    if not (t.shape == mu_true.shape == mu_est.shape):
        raise ValueError("t, mu_true and mu_est must have the same length")
    out: dict[str, float | bool | None] = {
        "has_jump": False,
        "jump_time": None,
        "mu_before": None,
        "mu_after": None,
        "detected": False,
        "detection_time": None,
        "settling_time": None,
    }
    finite = np.isfinite(mu_true)
    if not finite.any():
        return out
    first = mu_true[np.argmax(finite)]
    moved = np.flatnonzero(finite & (np.abs(mu_true - first) > jump_threshold))
    if moved.size == 0:
        return out
    k = int(moved[0])
    before = float(np.nanmedian(mu_true[:k]))
    after_mask = t >= t[k] + 1.0
    if not (after_mask & finite).any():
        after_mask = np.arange(t.size) >= k
    after = float(np.nanmedian(mu_true[after_mask]))
    out.update(has_jump=True, jump_time=float(t[k]), mu_before=before, mu_after=after)
    if not np.isfinite(mu_est[k:]).all():
        raise ValueError("the mu estimate is NaN or infinite after the jump")
    mid = 0.5 * (before + after)
    direction = np.sign(after - before)
    pre = mu_est[max(0, np.searchsorted(t, t[k] - 1.0)) : k]
    pre = pre[np.isfinite(pre)]
    already = pre.size > 0 and (float(np.median(pre)) - mid) * direction >= 0.0
    crossed = (mu_est[k:] - mid) * direction >= 0.0
    if crossed.any() and not already:
        kd = k + int(np.argmax(crossed))
        out.update(detected=True, detection_time=float(t[kd] - t[k]))
    outside = np.flatnonzero(np.abs(mu_est[k:] - after) > tolerance)
    if outside.size == 0:
        out["settling_time"] = 0.0
    elif outside[-1] + 1 < mu_est[k:].size:
        out["settling_time"] = float(t[k + outside[-1] + 1] - t[k])
    return out


def ltr_error(truth_df: pd.DataFrame, est_df: pd.DataFrame) -> dict[str, float]:
    """Error of the load-transfer ratio, S39.

    The true LTR comes from the true vertical loads; the estimated one from the estimate's
    ``ltr`` column (or from its ``fz_*`` columns when it has none).

    Parameters
    ----------
    truth_df : DataFrame
        Truth with ``fz_fl`` ... ``fz_rr`` [N].
    est_df : DataFrame
        Estimate with ``ltr`` [-] or ``fz_*`` [N].

    Returns
    -------
    dict
        ``mae``, ``rmse`` and ``max_abs`` of the LTR error [-].
    """
    _check_aligned(truth_df, est_df)
    fz_cols = list(FORCE_COLUMNS["fz"])
    ltr_true = load_transfer_ratio(truth_df[fz_cols].to_numpy(dtype=float))
    ltr_true = np.where(
        np.isfinite(truth_df[fz_cols].to_numpy(dtype=float)).all(axis=1), ltr_true, np.nan
    )
    if "ltr" in est_df.columns:
        ltr_est = est_df["ltr"].to_numpy(dtype=float)
    else:
        ltr_est = load_transfer_ratio(est_df[fz_cols].to_numpy(dtype=float))
    t, e = _valid_pairs(ltr_true, ltr_est)
    return {
        "mae": float(np.mean(np.abs(t - e))),
        "rmse": float(np.sqrt(np.mean((t - e) ** 2))),
        "max_abs": float(np.max(np.abs(t - e))),
    }


# --------------------------------------------------------------------------------------------
# The paper's published numbers (Wang, Li & Feng, Machines 2023, 11, 344), as printed.
# Tables 5-7: CarSim simulation (paper-sim / paper-mu-jump), LM-MMSOFNN and the NRMS of [25].
# Tables 8-10: real-vehicle serpentine on dry asphalt, LM-MMSOFNN and K-means-RBF.
# Note: in Table 9 the printed LM-MMSOFNN MAE of the front wheels (21.87, 22.58 N) exceeds the
# RMSE (13.65, 14.28 N), which is impossible; the values are kept as printed.
# --------------------------------------------------------------------------------------------


def _rows(**rows: Sequence[float]) -> dict[str, tuple[float, ...]]:
    names = {"nrms": "NRMS (%)", "rmse": "RMSE (N)", "mae": "MAE (N)"}
    return {names[k]: tuple(float(x) for x in v) for k, v in rows.items()}


PAPER_TABLES: dict[int, dict] = {
    5: {
        "title": "The longitudinal force estimation error",
        "direction": "fx",
        "data": "simulation",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(2.31, 4.18, 2.51, 4.22),
                rmse=(0.21, 0.39, 0.24, 0.40),
                mae=(0.12, 0.24, 0.14, 0.22),
            ),
            "[25]": _rows(nrms=(5.16, 4.44, 7.07, 7.07)),
        },
    },
    6: {
        "title": "The lateral force estimation error",
        "direction": "fy",
        "data": "simulation",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(1.26, 2.31, 0.79, 0.87),
                rmse=(6.91, 12.03, 9.32, 9.10),
                mae=(3.92, 7.10, 4.88, 6.62),
            ),
            "[25]": _rows(nrms=(9.3, 7.21, 3.54, 11.25)),
        },
    },
    7: {
        "title": "The vertical force estimation error",
        "direction": "fz",
        "data": "simulation",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(1.34, 1.27, 1.28, 1.33),
                rmse=(6.78, 9.10, 7.73, 8.80),
                mae=(3.67, 5.79, 4.85, 5.14),
            ),
            "[25]": _rows(nrms=(5.37, 5.17, 7.00, 6.80)),
        },
    },
    8: {
        "title": "Longitudinal tire force estimation errors of LM-MMSOFNN and K-means-RBF",
        "direction": "fx",
        "data": "real vehicle",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(4.60, 5.35, 6.84, 6.61),
                rmse=(4.26, 5.02, 4.23, 4.18),
                mae=(2.97, 3.45, 2.93, 2.95),
            ),
            "K-means-RBF": _rows(
                nrms=(13.49, 12.57, 12.38, 13.77),
                rmse=(16.49, 16.07, 16.74, 14.86),
                mae=(8.95, 8.91, 9.13, 8.95),
            ),
        },
    },
    9: {
        "title": "Lateral tire force estimation errors of LM-MMSOFNN and K-means-RBF",
        "direction": "fy",
        "data": "real vehicle",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(1.68, 1.94, 0.36, 0.35),
                rmse=(13.65, 14.28, 4.25, 4.11),
                mae=(21.87, 22.58, 2.94, 2.88),
            ),
            "K-means-RBF": _rows(
                nrms=(6.48, 6.22, 5.44, 4.87),
                rmse=(95.52, 87.41, 63.59, 56.73),
                mae=(87.05, 73.31, 43.63, 42.32),
            ),
        },
    },
    10: {
        "title": "Vertical tire force estimation errors of LM-MMSOFNN and K-means-RBF",
        "direction": "fz",
        "data": "real vehicle",
        "methods": {
            "LM-MMSOFNN": _rows(
                nrms=(0.20, 0.27, 0.36, 0.40),
                rmse=(9.02, 8.10, 8.43, 12.71),
                mae=(7.35, 5.92, 6.56, 10.65),
            ),
            "K-means-RBF": _rows(
                nrms=(1.62, 2.19, 2.49, 1.73),
                rmse=(48.47, 51.98, 77.08, 40.24),
                mae=(39.31, 44.97, 64.11, 33.56),
            ),
        },
    },
}
"""Tables 5-10 of the paper as printed: ``{number: {title, direction, data, methods}}`` with
``methods[name][row] = (fl, fr, rl, rr)``; rows are :data:`METRIC_ROWS` (the "[25]" rows of
Tables 5-7 give NRMS only)."""

#: Scalar results the paper states in its text: mu MAE of the simulated mu-jump run (Fig. 11a),
#: of the real dry-asphalt run (Fig. 18a) and the largest |LTR| of the simulated run (Fig. 11b).
PAPER_SCALARS: dict[str, float] = {
    "mu_mae_simulation": 0.0163,
    "mu_mae_real": 0.00154,
    "ltr_max_simulation": 0.38,
}


def paper_table(number: int, method: str = "LM-MMSOFNN") -> pd.DataFrame:
    """One method's rows of a published table as a DataFrame in the paper's layout.

    Parameters
    ----------
    number : int
        Table number, 5 to 10.
    method : str, optional
        ``"LM-MMSOFNN"``, ``"[25]"`` (Tables 5-7) or ``"K-means-RBF"`` (Tables 8-10).

    Returns
    -------
    DataFrame
        Index: the rows the paper gives; columns ``Fxfl`` ... (paper labels).
    """
    if number not in PAPER_TABLES:
        raise KeyError(f"the paper has no error table {number}; choose from 5-10")
    table = PAPER_TABLES[number]
    if method not in table["methods"]:
        raise KeyError(f"table {number} has no method {method!r}: {sorted(table['methods'])}")
    import pandas as pd

    d = table["direction"]
    rows = table["methods"][method]
    return pd.DataFrame(
        {paper_column(d, w): [rows[r][i] for r in rows] for i, w in enumerate(WHEELS)},
        index=list(rows),
    )


__all__ = [
    "DEFAULT_ROAD_TYPES",
    "DIRECTIONS",
    "METRIC_ROWS",
    "PAPER_SCALARS",
    "PAPER_TABLES",
    "force_error_tables",
    "ltr_error",
    "mae",
    "mu_jump_response",
    "friction_scores",
    "mu_mae",
    "nrms",
    "paper_column",
    "paper_table",
    "rmse",
    "road_type_accuracy",
    "snap_road_type",
]
