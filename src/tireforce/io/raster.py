"""Put channels sampled at their own times (MDF groups, CAN frames) onto one common raster.

Two resampling methods, both documented in ``docs/io.md``:

``"hold"`` (default, causal)
    Zero-order hold: each raster point takes the newest source sample at or before it.
    This is what an online estimator on the car sees, so offline and live results agree.
    A source sample up to ``tol`` (1 % of the raster) after a raster point still counts
    for that point, to absorb the time-stamp quantisation of BLF/ASC/MDF files.
``"linear"`` (not causal)
    Linear interpolation between the two bracketing samples when they are at most
    ``max_age`` apart; it looks up to one source period into the future. Use it for
    offline analysis of slow channels only.

Both return, per raster point, the *age* of the newest source sample [s]. A value whose
age exceeds the channel's stale limit ``max_age`` becomes NaN (the contract's NaN policy:
the estimator bridges and flags it) and is counted; a raster point before the first
sample of a channel is NaN with age NaN.

The raster starts at the first time at which every required channel has a valid sample
(rows before are dropped and counted) and ends at the last sample of any mapped channel.

Before that, :func:`column_series` makes each contract column's own series from the
decoded signals of its channel-map entry (sign bits, fine parts, expressions, sentinels
and quality signals; secondary inputs held onto the main source's samples).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from tireforce.errors import DataContractError

if TYPE_CHECKING:
    from tireforce.io.channels import ChannelMap

#: Fraction of the raster by which a sample may follow a raster point and still count.
HOLD_TOLERANCE = 0.01

#: Default stale limit, in periods of the channel's own nominal period.
STALE_PERIODS = 3.0

#: A step between two samples longer than this many nominal periods is a gap.
GAP_PERIODS = 1.5


@dataclass(frozen=True, slots=True)
class Series:
    """One source channel, already converted to SI.

    Attributes
    ----------
    t : ndarray
        Sample times, non-decreasing [s].
    values : ndarray
        Values [SI unit of the column].
    period : float
        Nominal sample period (DBC cycle time or median step) [s].
    source : str
        Source name, for messages.
    flagged : ndarray of bool or None
        Samples a sentinel value or a quality signal marked invalid: they are kept as
        NaN samples (the output is NaN while they are the newest), not skipped.
    """

    t: np.ndarray
    values: np.ndarray
    period: float
    source: str = ""
    flagged: np.ndarray | None = None


def median_period(t) -> float:
    """Median step between time stamps [s]; NaN with fewer than two samples."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return float("nan")
    return float(np.median(np.diff(t)))


def find_gaps(t, period: float, factor: float = GAP_PERIODS) -> dict[str, float | int]:
    """Gaps in a stream of time stamps: steps longer than ``factor`` nominal periods.

    Parameters
    ----------
    t : array_like
        Time stamps [s].
    period : float
        Nominal period [s].
    factor : float, optional
        Threshold in periods.

    Returns
    -------
    dict
        ``count``, ``longest_s`` (longest step [s]), ``first_at_s`` (start of the first gap
        [s], NaN when none) and ``missing_estimate`` (samples lost, assuming the nominal
        period).
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2 or not np.isfinite(period) or period <= 0:
        return {"count": 0, "longest_s": 0.0, "first_at_s": float("nan"), "missing_estimate": 0}
    dt = np.diff(t)
    big = dt > factor * period
    missing = int(np.sum(np.round(dt[big] / period) - 1)) if big.any() else 0
    return {
        "count": int(big.sum()),
        "longest_s": float(dt.max()),
        "first_at_s": float(t[:-1][big][0]) if big.any() else float("nan"),
        "missing_estimate": missing,
    }


def hold(t_src, x_src, t_grid, tol: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Causal zero-order hold of a channel onto raster points.

    Parameters
    ----------
    t_src, x_src : array_like
        Source times [s] (non-decreasing) and values.
    t_grid : array_like
        Raster points [s].
    tol : float, optional
        A sample up to ``tol`` after a raster point counts for it [s].

    Returns
    -------
    values : ndarray
        Newest source value at or before each raster point (NaN before the first).
    age : ndarray
        ``t_grid - t_sample`` of that value, clipped at 0 [s]; NaN before the first sample.
    """
    t_src = np.asarray(t_src, dtype=float)
    x_src = np.asarray(x_src, dtype=float)
    t_grid = np.asarray(t_grid, dtype=float)
    idx = np.searchsorted(t_src, t_grid + tol, side="right") - 1
    have = idx >= 0
    safe = np.where(have, idx, 0)
    values = np.where(have, x_src[safe] if x_src.size else np.nan, np.nan)
    age = np.where(have, np.maximum(t_grid - (t_src[safe] if t_src.size else 0.0), 0.0), np.nan)
    return values, age


def interpolate(
    t_src, x_src, t_grid, max_gap: float, tol: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation onto raster points, not across gaps longer than ``max_gap``.

    Where the bracketing samples are more than ``max_gap`` apart, or after the last
    sample, the result is the held value (see :func:`hold`). The age is that of the
    newest sample at or before the raster point.

    Parameters
    ----------
    t_src, x_src : array_like
        Source times [s] and values.
    t_grid : array_like
        Raster points [s].
    max_gap : float
        Longest step that is interpolated across [s].
    tol : float, optional
        As in :func:`hold` [s].

    Returns
    -------
    values, age : ndarray
    """
    t_src = np.asarray(t_src, dtype=float)
    x_src = np.asarray(x_src, dtype=float)
    values, age = hold(t_src, x_src, t_grid, tol)
    if t_src.size < 2:
        return values, age
    t_grid = np.asarray(t_grid, dtype=float)
    i = np.searchsorted(t_src, t_grid + tol, side="right") - 1
    inside = (i >= 0) & (i < t_src.size - 1)
    j = np.where(inside, i, 0)
    t0, t1 = t_src[j], t_src[j + 1]
    ok = inside & ((t1 - t0) <= max_gap) & (t1 > t0)
    w = np.where(ok, (t_grid - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    lin = x_src[j] + w * (x_src[j + 1] - x_src[j])
    values = np.where(ok, lin, values)
    return values, age


def make_raster(t_start: float, t_end: float, raster: float) -> np.ndarray:
    """Raster points ``t_start + k raster`` up to ``t_end`` (within 1 % of a raster) [s]."""
    if not (np.isfinite(raster) and raster > 0):
        raise DataContractError(f"raster must be a positive time step in s, got {raster!r}")
    n = int(np.floor((t_end - t_start) / raster + HOLD_TOLERANCE)) + 1
    return t_start + raster * np.arange(max(n, 0), dtype=float)


def assemble(
    series: Mapping[str, Series],
    *,
    raster: float,
    required: Sequence[str],
    method: str = "hold",
    max_age: Mapping[str, float] | None = None,
    source: str = "log",
) -> tuple[pd.DataFrame, dict[str, dict]]:
    """Assemble time-aligned contract samples from channels with their own time stamps.

    Parameters
    ----------
    series : mapping
        Contract column -> :class:`Series` (SI values).
    raster : float
        Output step [s].
    required : sequence of str
        Columns that must all have spoken before the first output row.
    method : {"hold", "linear"}
        Resampling method (module docstring).
    max_age : mapping, optional
        Stale limit per column [s]; default :data:`STALE_PERIODS` nominal periods.
    source : str, optional
        Name used in error messages.

    Returns
    -------
    data : DataFrame
        ``t`` and one column per series (NaN where stale or not yet received), plus
        ``age_<column>`` [s] for each.
    stats : dict
        Per column: ``samples``, ``invalid_samples`` (non-finite source values dropped),
        ``period_s``, ``max_age_s`` (limit), ``worst_age_s``, ``stale_rows``,
        ``missing_rows`` (NaN rows in the output), ``gaps``.
    """
    if method not in ("hold", "linear"):
        raise DataContractError(f"{source}: resample must be 'hold' or 'linear', not {method!r}")
    max_age = dict(max_age or {})
    clean: dict[str, Series] = {}
    stats: dict[str, dict] = {}
    for col, s in series.items():
        t = np.asarray(s.t, dtype=float)
        x = np.asarray(s.values, dtype=float)
        flagged = np.zeros(t.size, dtype=bool) if s.flagged is None else np.asarray(s.flagged, bool)
        if t.size and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            t, x, flagged = t[order], x[order], flagged[order]
        flagged = flagged & ~np.isfinite(x)
        ok = (np.isfinite(x) | flagged) & np.isfinite(t)
        stats[col] = {
            "source": s.source,
            "samples": int(t.size),
            "invalid_samples": int((~ok).sum()),
            "flagged_samples": int(flagged.sum()),
        }
        clean[col] = Series(t[ok], x[ok], s.period, s.source)
    for col in required:
        if col not in clean or not np.isfinite(clean[col].values).any():
            src = clean[col].source if col in clean else "?"
            raise DataContractError(
                f"{source}: required column {col!r} (source {src!r}) has no valid sample"
            )
    t_start = max(float(clean[c].t[np.isfinite(clean[c].values)][0]) for c in required)
    t_end = max(float(s.t[-1]) for s in clean.values() if s.t.size)
    grid = make_raster(t_start, t_end, raster)
    if grid.size < 2:
        raise DataContractError(
            f"{source}: fewer than 2 samples on a {raster} s raster after every required "
            "channel has started"
        )
    tol = HOLD_TOLERANCE * raster
    out: dict[str, np.ndarray] = {"t": grid}
    ages: dict[str, np.ndarray] = {}
    for col, s in clean.items():
        period = s.period if np.isfinite(s.period) and s.period > 0 else raster
        limit = float(max_age.get(col, STALE_PERIODS * period))
        if method == "hold":
            values, age = hold(s.t, s.values, grid, tol)
        else:
            values, age = interpolate(s.t, s.values, grid, limit, tol)
        stale = np.isfinite(age) & (age > limit + tol)
        values = np.where(stale, np.nan, values)
        out[col] = values
        ages[f"age_{col}"] = age
        finite_age = age[np.isfinite(age)]
        stats[col].update(
            {
                "period_s": float(period),
                "max_age_s": limit,
                "worst_age_s": float(finite_age.max()) if finite_age.size else float("nan"),
                "stale_rows": int(stale.sum()),
                "missing_rows": int(np.count_nonzero(~np.isfinite(values))),
                "gaps": find_gaps(s.t, period),
            }
        )
    df = pd.DataFrame({**out, **ages})
    return df, stats


@dataclass(frozen=True, slots=True)
class SignalStream:
    """The decoded frames of one DBC signal: times [s], raw integers, physical values
    [DBC unit], the signal's own period [s] (a multiplexed signal: its own spacing) and
    the age [s] beyond which its held value no longer counts when it is a secondary input
    of another column (:data:`STALE_PERIODS` nominal periods)."""

    t: np.ndarray
    raw: np.ndarray
    phys: np.ndarray
    period: float
    name: str = ""
    hold_limit: float = math.inf


def column_series(
    cmap: ChannelMap,
    streams: Mapping[str, SignalStream],
    wheel_radius: float | None = None,
    raw_values: bool = True,
) -> dict[str, Series]:
    """Each mapped column as a :class:`Series` in SI, from its decoded signals.

    The column's samples are the frames of its main source. Other inputs and quality
    signals of the same message are read from the same frames; those of other messages
    are held causally onto them (their newest value at or before each frame). Samples
    that a sentinel or a quality signal invalidates stay as NaN samples (flagged), so
    the output is NaN there rather than an older value.
    """
    out: dict[str, Series] = {}
    for spec in cmap:
        main = streams[spec.source]
        t = main.t
        values, raws = {}, {}
        for src in spec.sources:
            st = streams[src]
            if st is main or (st.t.shape == t.shape and np.array_equal(st.t, t)):
                values[src], raws[src] = st.phys, st.raw
            else:
                held, age = hold(st.t, st.phys, t)
                values[src] = np.where(age > st.hold_limit, np.nan, held)  # stale: unknown
                idx = np.searchsorted(st.t, t, side="right") - 1
                raws[src] = np.where(idx >= 0, st.raw[np.maximum(idx, 0)] if st.raw.size else 0, -1)
        if spec.combined:
            x = spec.combine(values, raws if raw_values else None)
        else:
            x = np.asarray(main.phys, dtype=float)
        flagged = ~np.isfinite(x) & np.isfinite(np.asarray(main.phys, dtype=float))
        out[spec.column] = Series(
            t,
            spec.to_si(x, cmap._fallback_radius(wheel_radius)),
            main.period,
            main.name,
            flagged=flagged,
        )
    return out


__all__ = [
    "GAP_PERIODS",
    "HOLD_TOLERANCE",
    "STALE_PERIODS",
    "Series",
    "SignalStream",
    "assemble",
    "column_series",
    "find_gaps",
    "hold",
    "interpolate",
    "make_raster",
    "median_period",
]
