"""The fleet's unit of work: one log, found by a glob, named by a log id, estimated alone.

:func:`estimate_log` is the per-file estimation of ``tireforce batch``: the same reader
(:func:`tireforce.io.load_input`), the same sensor whitelist and a fresh stream of the same
model as ``tireforce estimate``, through the batch path :meth:`OnlineEstimator.predict`, which
the estimator guarantees equal to stepping every sample (causal, to 1e-9).
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from tireforce.contract import ESTIMATOR_INPUTS
from tireforce.errors import DataContractError

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


@dataclass(frozen=True, slots=True)
class LogFile:
    """One input log of a batch.

    Attributes
    ----------
    log_id : str
        Name of the log in the results (the hive partition value): its path relative to
        the glob's fixed prefix, folders joined by ``__``, other characters than
        ``A-Za-z0-9._-`` replaced by ``_``.
    path : str
        Absolute path of the file.
    size : int
        File size [bytes].
    """

    log_id: str
    path: str
    size: int


def _static_root(pattern: str) -> Path:
    """The leading folders of a glob pattern that hold no wildcard."""
    parts = Path(pattern).parts
    fixed = []
    for part in parts:
        if glob.has_magic(part):
            break
        fixed.append(part)
    root = Path(*fixed) if fixed else Path(".")
    if len(fixed) == len(parts):  # a plain file name: its folder is the root
        root = root.parent
    return root


def log_id_of(path: Path, root: Path) -> str:
    """Log id of ``path`` found under ``root`` (see :class:`LogFile`)."""
    rel = os.path.relpath(path, root)
    return "__".join(_UNSAFE.sub("_", p) for p in Path(rel).parts)


def find_logs(patterns: str | list[str]) -> list[LogFile]:
    """Expand glob patterns (``**`` recurses) into the batch's logs, sorted by log id.

    Parameters
    ----------
    patterns : str or list of str
        Glob patterns or file names.

    Returns
    -------
    list of LogFile

    Raises
    ------
    DataContractError
        When nothing matches, or two files would get the same log id.
    """
    if isinstance(patterns, str):
        patterns = [patterns]
    found: dict[str, LogFile] = {}
    for pattern in patterns:
        root = _static_root(pattern)
        matches = [Path(p) for p in glob.glob(pattern, recursive=True)]
        files = sorted(p for p in matches if p.is_file())
        if not files:
            raise DataContractError(f"no log file matches {pattern!r}")
        for p in files:
            lid = log_id_of(p, root)
            path = str(p.resolve())
            other = found.get(lid)
            if other is not None and other.path != path:
                raise DataContractError(
                    f"{other.path} and {path} both map to the log id {lid!r}; rename one "
                    "or give narrower --inputs"
                )
            found[lid] = LogFile(lid, path, p.stat().st_size)
    return [found[k] for k in sorted(found)]


def estimate_log(
    estimator, path: str | Path, *, channels=None, dbc=None
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Estimate one log from its first sample as a fresh stream.

    Parameters
    ----------
    estimator : OnlineEstimator
        A fitted estimator (``OnlineEstimator.load``).
    path : str or Path
        A log or table :func:`tireforce.io.load_input` reads.
    channels : ChannelMap or path, optional
        Channel map of MDF/CAN logs.
    dbc : path, name or cantools Database, optional
        DBC of CAN logs.

    Returns
    -------
    estimates : DataFrame
        The columns of ``tireforce estimate``'s file (``Estimate.to_row``), one row per
        input sample, index ``0..n-1``.
    metadata : dict
        The reader's metadata (``rows``, ``nan_counts``, ...).

    Raises
    ------
    TireforceError
        A one-line reason when the log cannot be read or fails the unit checks.
    """
    from tireforce.io import load_input

    df, meta = load_input(path, channels=channels, dbc=dbc, vehicle=estimator.vehicle)
    if len(df) == 0:
        raise DataContractError(f"{path}: the log holds no samples")
    sensors = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]]
    out = estimator.predict(sensors)
    return out.reset_index(drop=True), meta
