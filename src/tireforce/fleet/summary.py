"""The fleet summary: one row per log, computed from that log's estimate table.

Each row holds the log's duration and row count, the shares of valid and of
mu-observable rows, the mu distribution (quantiles over the mu-observable rows: elsewhere
mu is held, not observed), the time spent on each road type, the largest |LTR| and the
rollover-risk events (maximal runs of rows with |LTR| > 0.8), and per flag bit of
:data:`tireforce.types.FLAG_BITS` the number of rows that carry it. A log that failed keeps
its row, with the one-line reason in ``error`` and NaN in the numbers.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from tireforce.types import FLAG_BITS

#: Quantile levels of the per-log mu distribution, column ``mu_q<level in %>``.
MU_QUANTILES: tuple[float, ...] = (0.05, 0.25, 0.5, 0.75, 0.95)

#: Flag bits that mean the input was at fault (the rest are states of the drive).
INPUT_FAULTS: tuple[str, ...] = (
    "missing_input",
    "stale_input",
    "implausible_input",
    "out_of_training_range",
)

#: Columns of every summary row, in order (``time_<road>_s`` columns follow them).
BASE_COLUMNS: tuple[str, ...] = (
    "log_id",
    "status",
    "error",
    "path",
    "content_hash",
    "model_hash",
    "rows",
    "duration_s",
    "valid_share",
    "mu_observable_share",
    *(f"mu_q{round(100 * q):02d}" for q in MU_QUANTILES),
    "max_abs_ltr",
    "rollover_events",
    "rollover_s",
    *(f"flag_{name}_rows" for name in FLAG_BITS),
    "input_fault_rows",
    "elapsed_s",
    "cpu_s",
)


def count_events(mask: np.ndarray) -> int:
    """Number of maximal runs of ``True`` in a boolean sequence.

    Parameters
    ----------
    mask : array_like of bool, shape (n,)

    Returns
    -------
    int
        Rising edges, counting a run that starts at the first sample.
    """
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return 0
    return int(m[0]) + int(np.count_nonzero(m[1:] & ~m[:-1]))


def sample_durations(t: np.ndarray) -> np.ndarray:
    """Time each sample stands for [s]: the gap to the next one, the median gap for the last.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing time stamps [s].

    Returns
    -------
    ndarray, shape (n,)
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return np.zeros(t.size)
    dt = np.diff(t)
    return np.append(dt, np.median(dt))


def road_column(road: str) -> str:
    """Summary column of the time on ``road`` [s]."""
    return f"time_{road}_s"


def summarize_estimates(est: pd.DataFrame, road_names: Sequence[str]) -> dict[str, Any]:
    """Summary numbers of one log's estimate table (see the module docstring).

    Parameters
    ----------
    est : DataFrame
        Columns of the estimate file (``t``, ``mu``, ``road_type``, ``ltr``,
        ``mu_observable``, ``rollover``, ``valid``, ``flags``).
    road_names : sequence of str
        The model's road types (each gets a ``time_<road>_s`` entry, 0 when unused).

    Returns
    -------
    dict
    """
    t = est["t"].to_numpy(dtype=float)
    dt = sample_durations(t)
    observable = est["mu_observable"].to_numpy(dtype=bool)
    rollover = est["rollover"].to_numpy(dtype=bool)
    flags = est["flags"].to_numpy(dtype=np.int64)
    mu = est["mu"].to_numpy(dtype=float)[observable]
    row: dict[str, Any] = {
        "rows": len(est),
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "valid_share": float(est["valid"].to_numpy(dtype=bool).mean()),
        "mu_observable_share": float(observable.mean()),
    }
    qs = np.quantile(mu, MU_QUANTILES) if mu.size else np.full(len(MU_QUANTILES), np.nan)
    for q, v in zip(MU_QUANTILES, qs, strict=True):
        row[f"mu_q{round(100 * q):02d}"] = float(v)
    row["max_abs_ltr"] = float(np.max(np.abs(est["ltr"].to_numpy(dtype=float))))
    row["rollover_events"] = count_events(rollover)
    row["rollover_s"] = float(dt[rollover].sum())
    for name, bit in FLAG_BITS.items():
        row[f"flag_{name}_rows"] = int(np.count_nonzero(flags & bit))
    fault_bits = 0
    for name in INPUT_FAULTS:
        fault_bits |= FLAG_BITS[name]
    row["input_fault_rows"] = int(np.count_nonzero(flags & fault_bits))
    roads = est["road_type"].to_numpy(dtype=object)
    # the model's road types, then any other label the estimate uses (e.g. "unknown")
    extra = sorted(set(roads.tolist()) - set(road_names))
    for road in [*road_names, *extra]:
        row[road_column(road)] = float(dt[roads == road].sum())
    return row


def summary_frame(records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """The fleet summary table from per-log records, one row per log, sorted by log id.

    Parameters
    ----------
    records : iterable of mapping
        Per-log records (:data:`BASE_COLUMNS` plus ``time_<road>_s``); a failed log's
        record needs only the identity columns and ``error``.

    Returns
    -------
    DataFrame
        :data:`BASE_COLUMNS`, then the road-time columns in order of first appearance.
    """
    records = list(records)
    roads: list[str] = []
    for rec in records:
        roads += [k for k in rec if k.startswith("time_") and k not in roads]
    cols = [*BASE_COLUMNS, *roads]
    df = pd.DataFrame([{c: rec.get(c) for c in cols} for rec in records], columns=cols)
    ints = ["rows", "rollover_events", "input_fault_rows"]
    ints += [c for c in cols if c.startswith("flag_")]
    for c in cols:
        if c in ("log_id", "status", "error", "path", "content_hash", "model_hash"):
            df[c] = df[c].astype("string")
        elif c in ints:
            df[c] = pd.array(df[c].tolist(), dtype="Int64")
        else:
            df[c] = df[c].astype(float)
    return df.sort_values("log_id", kind="stable").reset_index(drop=True)
