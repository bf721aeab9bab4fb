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

import itertools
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
#: Rows stepped per block, then written (CSV) or kept as arrow columns (Parquet): the
#: estimate rows are Python objects until then (~4 kB a row: 1024 rows, not 4096, -9 MB).
WRITE_ROWS = 1 << 10
#: Rows per Parquet row group of the estimate (at most the chunk size). The writer keeps the
#: metadata of every row group for the footer (~24 kB each): with 4096-row groups that was
#: 2 MB per hour of log, with these 0.5 MB.
ROW_GROUP_ROWS = 1 << 14
#: Rows per block of the training-range report (its conditioning restarts per block).
RANGE_ROWS = 1 << 13
#: Read buffer of a Parquet input [bytes]: column chunks are read in pieces of this size.
READ_BUFFER = 1 << 16
#: Rows per record batch read from a Parquet input for a DataFrame chunk (a divisor of
#: CHUNK_ROWS): the Parquet reader's own buffers are of this size.
READ_ROWS = 1 << 13


def fix_mmap_threshold(nbytes: int = 1 << 16) -> bool:
    """Keep glibc's mmap threshold at ``nbytes``: memory of `estimate` flat in the log's length.

    glibc serves blocks of at least its mmap threshold (128 KiB) with their own mapping,
    given back when freed; but after each such free it raises the threshold to that size
    (up to 32 MiB), so the chunk-sized arrays of the next chunks come from the heap, whose
    freed pieces fragment it and stay resident: `estimate`'s resident memory grew by some
    MB per chunk. Setting the threshold (``mallopt(M_MMAP_THRESHOLD)``) turns that off. A
    process-wide setting, so the command line calls it, not :func:`estimate_file`. 64 KiB,
    not glibc's 128: the 8192-row columns of the reading and of the range report (64 kB
    each) get their own mapping too (peak of a 60-min log 303 -> 294 MB).

    Returns
    -------
    bool
        Whether it was set: False where the C library has no ``mallopt`` (macOS, Windows:
        their allocators do not move the threshold).
    """
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(-3, int(nbytes)))  # -3: M_MMAP_THRESHOLD (malloc.h)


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


def _table_chunks(
    path: Path, columns, chunk_rows: int, *, arrow: bool = False
) -> Iterator[pd.DataFrame | Any]:
    """Chunks of ``chunk_rows`` rows of a table (Parquet: arrow record batches if ``arrow``)."""
    fmt = SUFFIXES.get(path.suffix.lower())
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            # no pre-buffering: its read cache keeps the column chunks of every row group
            # read until the file is closed (~3 MB per 65,536 rows: memory grew with the log)
            pf = pq.ParquetFile(path, pre_buffer=False, buffer_size=READ_BUFFER)
            names = set(pf.schema_arrow.names)
            cols = [c for c in columns if c in names] if columns is not None else None
            if arrow:
                for batch in pf.iter_batches(
                    batch_size=chunk_rows, columns=cols, use_threads=False
                ):
                    yield batch
                    batch = None  # not held while the consumer works on the next chunk
                return
            # a DataFrame chunk is read in record batches of READ_ROWS (where they tile it):
            # the reader's own buffers are one batch (~8 MB more with 65,536-row batches);
            # the batches are whole (iter_batches crosses row groups), so the chunks are
            # those of reading chunk_rows at once
            step = READ_ROWS if chunk_rows % READ_ROWS == 0 else chunk_rows
            pieces: list = []
            batches = pf.iter_batches(batch_size=step, columns=cols, use_threads=False)
            for batch in itertools.chain(batches, [None]):
                if batch is not None:
                    pieces.append(batch)
                    batch = None
                    if len(pieces) * step < chunk_rows:
                        continue
                elif not pieces:
                    break
                # each column's arrow buffers are freed once copied: not the chunk twice
                table = pa.Table.from_batches(pieces)
                pieces = []
                chunk = table.to_pandas(self_destruct=True)
                del table
                yield chunk
                del chunk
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


def _blocks(chunk, rows: int) -> Iterator[pd.DataFrame]:
    """Consecutive blocks of ``rows`` rows of a chunk (DataFrame or arrow record batch) as
    DataFrames: an arrow batch is sliced (no copy) and converted one block at a time."""
    if isinstance(chunk, pd.DataFrame):
        for start in range(0, len(chunk), rows):
            yield chunk.iloc[start : start + rows]
        return
    for start in range(0, chunk.num_rows, rows):
        yield chunk.slice(start, rows).to_pandas()


def _sensor_columns(chunk: pd.DataFrame) -> pd.DataFrame:
    """The contract's estimator inputs of ``chunk`` (the chunk itself when it holds no more)."""
    cols = [c for c in ESTIMATOR_INPUTS if c in chunk.columns]
    return chunk if list(chunk.columns) == cols else chunk[cols]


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
        sensors = _sensor_columns(chunk)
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
        # nothing of this chunk may stay referenced while the next one is read and
        # converted: two chunks resident from the second on (+10 MB at 65,536 rows)
        chunk = sensors = block = x = None
    if n == 0:
        raise DataContractError(f"{source}: needs at least 2 samples, has 0")
    for c, k in finite.items():
        if k == 0:
            raise DataContractError(f"{source}: sensor column {c!r} has no finite value")
    return {k: v / n for k, v in outside.items()}, n


def _input_chunks(path: Path, *, channels, dbc, vehicle, chunk_rows, raster=None) -> Iterator:
    """Chunks of the estimator inputs: arrow record batches or DataFrames (see _blocks)."""
    from tireforce.io import INPUT_KINDS, load_input

    if INPUT_KINDS.get(path.suffix.lower()) == "table" and channels is None and dbc is None:
        # Parquet is read a block at a time (the values do not depend on the chunking);
        # CSV in chunks, as the first pass saw them (its column types are inferred per chunk)
        parquet = SUFFIXES.get(path.suffix.lower()) == "parquet"
        rows = min(chunk_rows, WRITE_ROWS) if parquet else chunk_rows
        yield from _table_chunks(path, ESTIMATOR_INPUTS, rows, arrow=True)
        return
    df, _meta = load_input(path, channels=channels, dbc=dbc, vehicle=vehicle, raster=raster)
    sensors = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]]
    del df
    for start in range(0, len(sensors), chunk_rows):
        yield sensors.iloc[start : start + chunk_rows]


class _EstimateWriter:
    """Parquet row groups (units in the schema, as write_dataset) or CSV blocks."""

    def __init__(self, path: Path, metadata: dict[str, Any], group_rows: int) -> None:
        self.path = path
        self.group_rows = group_rows
        self.fmt = SUFFIXES[path.suffix.lower()]
        self.tmp = path.with_name(path.name + ".partial")
        self.metadata = metadata
        self._writer = None
        self._schema = None
        self._header = True
        self._pending: list = []  # arrow tables of the row group being gathered
        self._pending_rows = 0

    def write(self, rows: list[dict]) -> None:
        """Append a block of estimate rows (Parquet: to the row group being gathered)."""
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

        table = pa.Table.from_pandas(df, preserve_index=False, nthreads=1)
        del df
        if self._schema is None:
            fields = []
            for f in table.schema:
                unit = unit_of(f.name)
                fields.append(f.with_metadata({"unit": unit}) if unit is not None else f)
            info = {"tireforce_version": __version__, **self.metadata}
            self._schema = pa.schema(
                fields, metadata={SCHEMA_KEY: json.dumps(info, default=str).encode()}
            )
            # dictionary encoding only for the text columns: the float columns' values are
            # nearly all distinct, their dictionaries only cost memory while writing
            text = [f.name for f in fields if f.type in (pa.string(), pa.large_string())]
            self._writer = pq.ParquetWriter(
                self.tmp, self._schema, compression="zstd", use_dictionary=text
            )
        self._pending.append(table.cast(self._schema))
        self._pending_rows += table.num_rows
        if self._pending_rows >= self.group_rows:
            self.flush()

    def flush(self) -> None:
        """Write the gathered blocks as one row group."""
        if not self._pending:
            return
        import pyarrow as pa

        table = pa.concat_tables(self._pending)
        self._pending, self._pending_rows = [], 0
        self._writer.write_table(table, row_group_size=table.num_rows)

    def close(self, ok: bool) -> None:
        if self._writer is not None:
            if ok:
                self.flush()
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
    writer = _EstimateWriter(out, dict(metadata or {}), min(ROW_GROUP_ROWS, chunk_rows))
    done = False
    est.reset()
    try:
        for chunk in _input_chunks(
            input,
            channels=channels,
            dbc=dbc,
            vehicle=est.vehicle,
            chunk_rows=chunk_rows,
            raster=raster,
        ):
            for block in _blocks(chunk, WRITE_ROWS):
                rows = [
                    est.step(sample).to_row()
                    for sample in _sensor_columns(block).to_dict("records")
                ]
                summary.invalid += sum(not row["valid"] for row in rows)
                summary.rows += len(rows)
                writer.write(rows)
                del rows, block
                if progress is not None:
                    progress(summary.rows, max(total, summary.rows))
            del chunk
        done = True
    finally:
        writer.close(done)
    return summary
