"""Estimate a log file in chunks: memory flat in the log's length.

:func:`estimate_file` is the library side of ``tireforce estimate``: it reads the input in
chunks (Parquet record batches via :class:`pyarrow.parquet.ParquetFile`, CSV via
``pandas.read_csv(chunksize=...)``; MDF and CAN logs are read whole by
:func:`tireforce.io.load_input` and then stepped in chunks), steps the online estimator
sample by sample, and writes the estimate as Parquet row groups
(:class:`pyarrow.parquet.ParquetWriter`) or CSV chunks to ``OUT.partial``, replaced onto
``OUT`` only when complete (nothing the user has is overwritten by a half-written file).

The values written are those of stepping the whole file at once: the estimator is causal
and keeps its state across chunks.

Two passes over a table: the first validates it chunk by chunk (columns, dtypes, strictly
increasing time stamps across chunk borders, unit-mistake checks per chunk, a sensor
column with no finite value in the whole file) and collects the training-range report,
so a bad file is refused before anything is written; the second estimates.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tireforce.contract import ESTIMATOR_INPUTS, SENSOR_COLUMNS, unit_of
from tireforce.errors import DataContractError, OutputExistsError
from tireforce.io.tabular import (
    SCHEMA_KEY,
    SUFFIXES,
    check_plausibility,
    check_stored_units,
    check_time_stamps,
    schema_metadata,
    validate_dataset,
)

#: Rows read per input chunk (about 11 minutes at 100 Hz; ~8 MB of sensor columns).
CHUNK_ROWS = 1 << 16
#: Rows per output row group / CSV block (the estimate rows are Python objects until then).
WRITE_ROWS = 1 << 12
#: Rows per block of the training-range report (its conditioning restarts per block).
RANGE_ROWS = 1 << 13


@dataclass
class StreamSummary:
    """What :func:`estimate_file` did.

    Attributes
    ----------
    rows : int
        Samples estimated.
    invalid : int
        Rows with ``valid`` false (bridged or excluded inputs).
    range_report : dict
        Feature -> share of samples outside the training ranges (per-chunk conditioning).
    """

    rows: int = 0
    invalid: int = 0
    range_report: dict[str, float] = field(default_factory=dict)


def _table_chunks(path: Path, columns, chunk_rows: int) -> Iterator[pd.DataFrame]:
    fmt = SUFFIXES.get(path.suffix.lower())
    if fmt == "parquet":
        import pyarrow.parquet as pq

        try:
            pf = pq.ParquetFile(path)
            names = set(pf.schema_arrow.names)
            cols = [c for c in columns if c in names] if columns is not None else None
            for batch in pf.iter_batches(batch_size=chunk_rows, columns=cols):
                yield batch.to_pandas()
        except DataContractError:
            raise
        except Exception as exc:  # pyarrow raises several types for corrupt files
            raise DataContractError(f"{path}: not a readable Parquet file ({exc})") from None
        return
    try:
        usecols = None if columns is None else (lambda c: c in set(columns))
        reader = pd.read_csv(path, comment="#", chunksize=chunk_rows, usecols=usecols)
        yield from reader
    except DataContractError:
        raise
    except Exception as exc:
        raise DataContractError(f"{path}: not a readable CSV file ({exc})") from None


def _parquet_units(path: Path) -> dict[str, Any]:
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except Exception as exc:
        raise DataContractError(f"{path}: not a readable Parquet file ({exc})") from None
    return schema_metadata(schema)


def _validate_table(path: Path, est, chunk_rows: int) -> tuple[dict[str, float], int]:
    """First pass: validate every chunk; return the training-range report and the rows."""
    source = str(path)
    if SUFFIXES.get(path.suffix.lower()) == "parquet":
        check_stored_units(_parquet_units(path)["units"], source=source)
    n = 0
    t_last = math.nan
    finite: dict[str, int] = {}
    outside: dict[str, float] = {}
    for chunk in _table_chunks(path, ESTIMATOR_INPUTS, chunk_rows):
        if n == 0:
            if len(chunk) < 2:
                raise DataContractError(f"{source}: needs at least 2 samples, has {len(chunk)}")
            validate_dataset(chunk, source=source)  # columns, dtypes, time stamps
        else:
            for col in [c for c in ESTIMATOR_INPUTS if c in chunk.columns]:
                x = chunk[col]
                if not pd.api.types.is_numeric_dtype(x) or pd.api.types.is_bool_dtype(x):
                    raise DataContractError(
                        f"{source}: column {col!r} must be numeric, has dtype {x.dtype}"
                    )
            check_time_stamps(
                chunk["t"].to_numpy(dtype=float), source=source, row_offset=n, t_before=t_last
            )
        for c in SENSOR_COLUMNS:
            finite[c] = finite.get(c, 0) + int(np.isfinite(chunk[c].to_numpy(float)).sum())
        sensors = chunk[[c for c in ESTIMATOR_INPUTS if c in chunk.columns]]
        if n == 0 or len(sensors) >= 1000:  # a short tail chunk says little about units
            check_plausibility(sensors, vehicle=est.vehicle, source=source)
        # the range report runs the front stages: in blocks, so that their field arrays
        # (tens of floats a row) stay small whatever the chunk size
        for b0 in range(0, len(sensors), RANGE_ROWS):
            block = sensors.iloc[b0 : b0 + RANGE_ROWS]
            for k, v in est.range_report(block).items():
                outside[k] = outside.get(k, 0.0) + v * len(block)
        n += len(chunk)
        t_last = float(chunk["t"].iloc[-1])
    if n == 0:
        raise DataContractError(f"{source}: needs at least 2 samples, has 0")
    for c, k in finite.items():
        if k == 0:
            raise DataContractError(f"{source}: sensor column {c!r} has no finite value")
    return {k: v / n for k, v in outside.items()}, n


def _input_chunks(
    path: Path, *, channels, dbc, vehicle, chunk_rows, raster=None
) -> Iterator[pd.DataFrame]:
    from tireforce.io import INPUT_KINDS, load_input

    if INPUT_KINDS.get(path.suffix.lower()) == "table" and channels is None and dbc is None:
        yield from _table_chunks(path, ESTIMATOR_INPUTS, chunk_rows)
        return
    df, _meta = load_input(path, channels=channels, dbc=dbc, vehicle=vehicle, raster=raster)
    sensors = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]]
    for start in range(0, len(sensors), chunk_rows):
        yield sensors.iloc[start : start + chunk_rows]


class _EstimateWriter:
    """Parquet row groups (units in the schema, as write_dataset) or CSV blocks."""

    def __init__(self, path: Path, metadata: dict[str, Any]) -> None:
        self.path = path
        self.fmt = SUFFIXES[path.suffix.lower()]
        self.tmp = path.with_name(path.name + ".partial")
        self.metadata = metadata
        self._writer = None
        self._schema = None
        self._header = True

    def write(self, rows: list[dict]) -> None:
        if not rows:
            return
        df = pd.DataFrame(rows)
        if self.fmt == "csv":
            df.to_csv(self.tmp, index=False, mode="w" if self._header else "a", header=self._header)
            self._header = False
            return
        import json

        import pyarrow as pa
        import pyarrow.parquet as pq

        from tireforce import __version__

        table = pa.Table.from_pandas(df, preserve_index=False)
        if self._schema is None:
            fields = []
            for f in table.schema:
                unit = unit_of(f.name)
                fields.append(f.with_metadata({"unit": unit}) if unit is not None else f)
            info = {"tireforce_version": __version__, **self.metadata}
            self._schema = pa.schema(
                fields, metadata={SCHEMA_KEY: json.dumps(info, default=str).encode()}
            )
            self._writer = pq.ParquetWriter(self.tmp, self._schema, compression="zstd")
        self._writer.write_table(table.cast(self._schema))

    def close(self, ok: bool) -> None:
        if self._writer is not None:
            self._writer.close()
        if ok:
            os.replace(self.tmp, self.path)
        elif self.tmp.exists():
            self.tmp.unlink()


def estimate_file(
    est,
    input: str | Path,
    out: str | Path,
    *,
    channels=None,
    dbc=None,
    raster: float | None = None,
    force: bool = False,
    metadata: dict[str, Any] | None = None,
    chunk_rows: int = CHUNK_ROWS,
    progress: Callable[[int, int], None] | None = None,
    warn: Callable[[dict[str, float]], None] | None = None,
) -> StreamSummary:
    """Run ``est`` (an :class:`~tireforce.pipeline.OnlineEstimator`) over a log file.

    Parameters
    ----------
    est : OnlineEstimator
        A trained estimator; it is reset first.
    input : path
        ``.parquet`` / ``.csv`` contract table, or an MDF / CAN log with ``channels``
        (and ``dbc``).
    out : path
        ``.parquet`` or ``.csv`` estimate file.
    channels, dbc : optional
        Channel map and DBC of a log (see :func:`tireforce.io.load_input`).
    raster : float, optional
        Sample step of a log [s] (default: its wheel-speed cycle).
    force : bool, optional
        Overwrite ``out`` if it exists.
    metadata : dict, optional
        Stored under the ``tireforce`` key of the Parquet schema.
    chunk_rows : int, optional
        Rows per input chunk.
    progress : callable, optional
        ``progress(rows_done, rows_total)`` (the total is known for tables after the first
        pass; for logs it is the rows done so far).
    warn : callable, optional
        Called with the training-range report (feature -> share outside) before
        estimating, when it is not empty.

    Returns
    -------
    StreamSummary
    """
    input, out = Path(input), Path(out)
    if SUFFIXES.get(out.suffix.lower()) is None:
        raise DataContractError(
            f"{out}: unsupported file type {out.suffix!r} (use .parquet or .csv)"
        )
    if out.exists() and not force:
        raise OutputExistsError(f"{out} exists; use --force to overwrite it")
    from tireforce.io import INPUT_KINDS

    kind = INPUT_KINDS.get(input.suffix.lower())
    if kind is None:
        raise DataContractError(
            f"{input}: unsupported input type {input.suffix!r} "
            f"(supported: {', '.join(sorted(INPUT_KINDS))})"
        )
    if not input.is_file():
        raise DataContractError(f"{input}: no such file")
    summary = StreamSummary()
    total = 0
    if kind == "table":
        if channels is not None or dbc is not None:
            raise DataContractError(
                f"{input}: a contract table takes no channel map or DBC (they are for logs)"
            )
        summary.range_report, total = _validate_table(input, est, chunk_rows)
        if summary.range_report and warn is not None:
            warn(summary.range_report)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = _EstimateWriter(out, dict(metadata or {}))
    done = False
    est.reset()
    try:
        rows: list[dict] = []
        for chunk in _input_chunks(
            input,
            channels=channels,
            dbc=dbc,
            vehicle=est.vehicle,
            chunk_rows=chunk_rows,
            raster=raster,
        ):
            sensors = chunk[[c for c in ESTIMATOR_INPUTS if c in chunk.columns]]
            for start in range(0, len(sensors), WRITE_ROWS):
                for sample in sensors.iloc[start : start + WRITE_ROWS].to_dict("records"):
                    row = est.step(sample).to_row()
                    summary.invalid += not row["valid"]
                    rows.append(row)
                summary.rows += len(rows)
                writer.write(rows)
                rows = []
                if progress is not None:
                    progress(summary.rows, max(total, summary.rows))
        done = True
    finally:
        writer.close(done)
    return summary
