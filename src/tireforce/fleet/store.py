"""The results folder of ``tireforce batch``: layout, atomic writes, status records, plans.

Layout::

    RESULTS/
      batch.json                    marker: format, model and model hash of these results
      estimates/log_id=<id>/part-0.parquet   estimate table of one log (hive partition)
      status/<id>.json              per-log record: status, hashes, summary numbers, error
      summary.parquet               the fleet summary (one row per log of the last run)
      report/index.html, *.png      the fleet page

Every file is written to a hidden temporary file in its final folder and moved into place
with :func:`os.replace`, so a crash leaves either the old file or the new one, never half
of one; hidden files (``.``) are skipped by Parquet dataset readers and cleaned up on the
next run.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from tireforce.errors import OutputExistsError
from tireforce.fleet.logs import LogFile

FORMAT = "tireforce-batch"
FORMAT_VERSION = 1
PARTITION_FILE = "part-0.parquet"
_TMP_PREFIX = ".tmp-"


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Write ``path`` through a hidden temporary file in the same folder and :func:`os.replace`.

    Parameters
    ----------
    path : str or Path
        Final file; its folder is created.
    write : callable
        ``write(tmp_path)`` writes the whole content to ``tmp_path``.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_TMP_PREFIX + path.name + ".")
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _json_default(obj):
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _clean(value):
    """JSON has no NaN: store it as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def atomic_write_json(path: str | Path, data: Mapping[str, Any]) -> Path:
    """Write a JSON object atomically (NaN as ``null``)."""
    text = json.dumps({k: _clean(v) for k, v in data.items()}, indent=1, default=_json_default)
    return atomic_write(path, lambda p: p.write_text(text))


def partition_dir(results: str | Path, log_id: str) -> Path:
    """Hive partition folder of one log."""
    return Path(results) / "estimates" / f"log_id={log_id}"


def status_path(results: str | Path, log_id: str) -> Path:
    """Status record of one log."""
    return Path(results) / "status" / f"{log_id}.json"


def write_partition(
    results: str | Path, log_id: str, estimates: pd.DataFrame, metadata: Mapping[str, Any]
) -> Path:
    """Write one log's estimate table as its hive partition (atomically, with units).

    Parameters
    ----------
    results : str or Path
        Results folder.
    log_id : str
        The partition value (not stored as a column: readers take it from the path).
    estimates : DataFrame
        The estimate table.
    metadata : mapping
        JSON run metadata stored in the Parquet schema under ``tireforce``.
    """
    from tireforce.io.tabular import write_dataset

    def write(tmp: Path) -> None:
        # write_dataset needs the .parquet suffix and writes through its own temp name
        named = tmp.with_name(tmp.name + ".parquet")
        try:
            write_dataset(estimates, named, force=True, metadata=metadata)
            os.replace(named, tmp)
        finally:
            named.unlink(missing_ok=True)

    return atomic_write(partition_dir(results, log_id) / PARTITION_FILE, write)


def read_status(results: str | Path, log_id: str) -> dict[str, Any] | None:
    """The status record of a log, or ``None`` when there is none (or it is unreadable)."""
    path = status_path(results, log_id)
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def remove_tmp_files(results: str | Path) -> int:
    """Delete the hidden temporary files a crashed run left behind; return how many."""
    n = 0
    for p in Path(results).rglob(_TMP_PREFIX + "*"):
        if p.is_file():
            p.unlink(missing_ok=True)
            n += 1
    return n


def prepare_results(results: str | Path, model: str, model_hash: str, force: bool) -> None:
    """Create or reuse a results folder; refuse to mix models or to use a foreign folder.

    Raises
    ------
    OutputExistsError
        ``results`` is a file, a non-empty folder that is not a batch results folder, or
        the results of another model (unless ``force``: then every log is estimated again).
    """
    results = Path(results)
    marker = results / "batch.json"
    if results.exists() and not results.is_dir():
        raise OutputExistsError(f"{results} is a file; --out needs a folder")
    if results.is_dir() and any(results.iterdir()) and not marker.is_file():
        raise OutputExistsError(
            f"{results} is a non-empty folder without batch.json (not tireforce batch "
            "results); refusing to write into it"
        )
    if marker.is_file():
        try:
            old = json.loads(marker.read_text()).get("model_hash")
        except json.JSONDecodeError:
            old = None
        if old != model_hash and not force:
            raise OutputExistsError(
                f"{results} holds the results of another model (hash {str(old)[:12]}); "
                "use --force to estimate every log again with this one, or a new --out"
            )
    info = {"format": FORMAT, "format_version": FORMAT_VERSION, "model": model}
    atomic_write_json(marker, {**info, "model_hash": model_hash})


@dataclass(frozen=True, slots=True)
class PlannedLog:
    """What a batch run does with one log.

    Attributes
    ----------
    log : LogFile
    content_hash : str
        SHA-256 of the log's bytes.
    action : str
        ``"run"`` (new), ``"skip"`` (done with this content and model), ``"retry"``
        (failed before) or ``"rerun"`` (done before from other content or another model,
        or its partition is missing).
    """

    log: LogFile
    content_hash: str
    action: str


def plan(
    results: str | Path, logs: Sequence[LogFile], model_hash: str, digests: Iterable[str]
) -> list[PlannedLog]:
    """Decide per log whether to run, skip, retry or rerun it (see :class:`PlannedLog`)."""
    out = []
    for log, digest in zip(logs, digests, strict=True):
        rec = read_status(results, log.log_id)
        if rec is None:
            action = "run"
        elif rec.get("status") != "done":
            action = "retry"
        elif (
            rec.get("content_hash") == digest
            and rec.get("model_hash") == model_hash
            and (partition_dir(results, log.log_id) / PARTITION_FILE).is_file()
        ):
            action = "skip"
        else:
            action = "rerun"
        out.append(PlannedLog(log, digest, action))
    return out


def read_estimates(results: str | Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Read the estimates dataset of a results folder, ``log_id`` as a string column.

    Parameters
    ----------
    results : str or Path
        Results folder of ``tireforce batch``.
    columns : sequence of str, optional
        Columns to read (``log_id`` may be one of them).

    Returns
    -------
    DataFrame
    """
    import pyarrow as pa
    import pyarrow.dataset as ds

    part = ds.partitioning(pa.schema([("log_id", pa.string())]), flavor="hive")
    dataset = ds.dataset(Path(results) / "estimates", format="parquet", partitioning=part)
    return dataset.to_table(columns=list(columns) if columns else None).to_pandas()
