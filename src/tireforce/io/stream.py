"""Estimate a log file in chunks: memory flat in the log's length.

:func:`estimate_file` is the library side of ``tireforce estimate``: it reads the input in
chunks (Parquet record batches via :class:`pyarrow.parquet.ParquetFile`, CSV via
:func:`pyarrow.csv.open_csv`, ``#`` comments skipped as pandas skips them; MDF and CAN
logs are read whole by :func:`tireforce.io.load_input` and then stepped in chunks), steps
the online estimator sample by sample, and writes the estimate as Parquet row groups
(:class:`pyarrow.parquet.ParquetWriter`) or CSV chunks to ``OUT.partial``, replaced onto
``OUT`` only when complete (nothing the user has is overwritten by a half-written file).

A table goes from arrow straight to numpy column arrays (float64) and the estimate from
Python rows straight to arrow (or CSV text): pandas (~40 MB resident) is not imported on
that path; the MDF and CAN readers import it.

The values written are those of stepping the whole file at once: the estimator is causal
and keeps its state across chunks.

Two passes over a table: the first validates it chunk by chunk (columns, dtypes, strictly
increasing time stamps across chunk borders, unit-mistake checks per chunk, a sensor
column with no finite value in the whole file) and collects the training-range report,
so a bad file is refused before anything is written; the second estimates.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tireforce.contract import ESTIMATOR_INPUTS, SENSOR_COLUMNS, unit_of
from tireforce.errors import DataContractError, OutputExistsError
from tireforce.io.tabular import (
    SCHEMA_KEY,
    SUFFIXES,
    Table,
    check_columns,
    check_numeric,
    check_plausibility,
    check_stored_units,
    check_time_stamps,
    column_floats,
    n_rows,
    not_numeric,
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
#: Bytes per block read from a CSV input (the parser's buffers are some blocks).
CSV_BLOCK = 1 << 18
#: Rows per record batch read from a Parquet input for a chunk of the first pass (a divisor
#: of CHUNK_ROWS): the Parquet reader's own buffers are of this size.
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


@contextlib.contextmanager
def system_memory_pool() -> Iterator[None]:
    """Arrow allocates from the C allocator (its system pool) inside the block.

    Arrow's default pool (mimalloc or jemalloc) keeps the pages of the Parquet chunks it
    decoded: the resident memory of a stream grew with the log. ``tireforce.cli`` sets
    ``ARROW_DEFAULT_MEMORY_POOL=system`` before pyarrow is imported; this does the same
    for a stream that runs where pyarrow came first (a library caller, a test: +15 MB
    otherwise), and gives the previous default back after. Buffers remember the pool
    they came from, so switching back is safe.
    """
    import pyarrow as pa

    previous = pa.default_memory_pool()
    pa.set_memory_pool(pa.system_memory_pool())
    try:
        yield
    finally:
        pa.set_memory_pool(previous)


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


def _is_numeric(arrow_type) -> bool:
    """Whether an arrow column is numeric for the contract (integer or floating point:
    what pandas would read as a numeric, non-boolean dtype)."""
    import pyarrow as pa

    return pa.types.is_integer(arrow_type) or pa.types.is_floating(arrow_type)


#: numpy dtypes of arrow's floating-point type names (integer types share numpy's names).
_ARROW_FLOATS = {"halffloat": np.float16, "float": np.float32, "double": np.float64}


# pyarrow imports pandas (where installed) as soon as it converts Python or numpy objects
# (pyarrow.array, Array.to_numpy, pyarrow.scalar): the columns go through their buffers.
def _to_numpy(arr) -> np.ndarray:
    """A numeric arrow array as a float64 array (nulls NaN; a view of a float64 array
    without nulls). Read from its buffers: no pyarrow.compute (~8 MB resident)."""
    n, k = len(arr), arr.offset
    name = str(arr.type)
    validity, data = arr.buffers()
    if n == 0:
        return np.empty(0)
    dtype = np.dtype(_ARROW_FLOATS.get(name, name))  # int8 ... uint64 by their names
    x = np.frombuffer(data, dtype=dtype, count=k + n)[k:].astype(np.float64, copy=False)
    if arr.null_count:
        valid = np.unpackbits(np.frombuffer(validity, np.uint8), bitorder="little")[k : k + n]
        x = np.where(valid.astype(bool), x, np.nan)
    return x


def _to_arrow(values: np.ndarray | list, arrow_type):
    """An estimate column (numpy bool, int64 or float64, or a list of str) as an arrow
    array of ``arrow_type``, built from its buffers."""
    import pyarrow as pa

    if arrow_type == pa.large_string():
        data = [v.encode() for v in values]
        offsets = np.zeros(len(data) + 1, dtype=np.int64)
        np.cumsum([len(b) for b in data], out=offsets[1:])
        bufs = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))]
    elif arrow_type == pa.bool_():
        bufs = [None, pa.py_buffer(np.packbits(values, bitorder="little"))]
    else:
        bufs = [None, pa.py_buffer(np.ascontiguousarray(values))]
    return pa.Array.from_buffers(arrow_type, len(values), bufs)


def _numeric_columns(names, columns, types, source: str) -> list[str]:
    """The columns to read of a table with columns ``names`` (arrow ``types``, None where
    not known before reading): the required sensor columns must be there, and numeric."""
    check_columns(names, source=source)
    cols = [c for c in columns if c in names] if columns is not None else list(names)
    for name, t in zip(names, types, strict=True):
        if name in cols and t is not None and not _is_numeric(t):
            raise not_numeric(name, t, source=source)
    return cols


def _rechunk(batches, cols: list[str], chunk_rows: int) -> Iterator[dict[str, np.ndarray]]:
    """Record batches as chunks of ``chunk_rows`` rows: column name -> float64 array.

    A batch of exactly ``chunk_rows`` rows is the chunk (views of its buffers); other
    batches are copied into the chunk's arrays and dropped (not held while the consumer
    works on the chunk).
    """
    chunk: dict[str, np.ndarray] | None = None
    filled = 0
    for batch in batches:
        m = batch.num_rows
        if chunk is None and m == chunk_rows:
            yield {name: _to_numpy(batch.column(name)) for name in cols}
            batch = None
            continue
        xs = {name: _to_numpy(batch.column(name)) for name in cols}
        batch = None
        start = 0
        while start < m:
            if chunk is None:
                chunk, filled = {name: np.empty(chunk_rows) for name in cols}, 0
            take = min(chunk_rows - filled, m - start)
            for name in cols:
                chunk[name][filled : filled + take] = xs[name][start : start + take]
            filled += take
            start += take
            if filled == chunk_rows:
                yield chunk
                chunk = None
        xs = None
    if chunk is not None and filled:
        yield {k: v[:filled] for k, v in chunk.items()}


class _Uncommented(io.RawIOBase):
    """The bytes of a text file without its ``#`` comments, as ``pandas.read_csv(comment="#")``
    reads them: a line that starts with ``#`` is dropped, the rest of a line after ``#``
    cut. Read in blocks; a block without ``#`` passes as it is."""

    def __init__(self, raw, block: int = 1 << 20) -> None:
        self._raw, self._block = raw, block
        self._buf, self._carry = b"", b""

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        while not self._buf:
            data = self._raw.read(self._block)
            if not data:
                if not self._carry:
                    return 0
                data, self._carry = self._carry + b"\n", b""
            else:
                data = self._carry + data
                cut = data.rfind(b"\n") + 1
                data, self._carry = data[:cut], data[cut:]
            self._buf = data if b"#" not in data else _uncomment(data)
        n = min(len(b), len(self._buf))
        b[:n] = self._buf[:n]
        self._buf = self._buf[n:]
        return n

    def close(self) -> None:
        self._raw.close()
        super().close()


def _uncomment(lines: bytes) -> bytes:
    """Whole lines without ``#`` comments (comment-only lines dropped)."""
    out = []
    for line in lines.split(b"\n")[:-1]:
        if line.lstrip().startswith(b"#"):
            continue
        out.append(line.split(b"#", 1)[0])
    return b"\n".join(out) + b"\n" if out else b""


def _csv_columns(path: Path, columns, chunk_rows: int, source: str):
    """Chunks of a CSV table as column name -> float64 array (``pyarrow.csv``, every
    column read as float64: empty fields and ``nan`` NaN; text is refused, naming the
    column)."""
    import re

    import pyarrow as pa
    import pyarrow.csv as pacsv

    first = ""
    with io.BufferedReader(_Uncommented(open(path, "rb"))) as f:
        for line in f:  # the header: the first line that is not empty (nor a comment)
            first = line.decode("utf-8-sig").rstrip("\r\n")
            if first.strip():
                break
    names = next(csv.reader([first]), [])
    cols = _numeric_columns(names, columns, [None] * len(names), source)
    f = io.BufferedReader(_Uncommented(open(path, "rb")))  # noqa: SIM115 (closed below)
    reader = None
    try:
        reader = pacsv.open_csv(  # reads (and converts) the first block
            f,
            read_options=pacsv.ReadOptions(use_threads=False, block_size=CSV_BLOCK),
            convert_options=pacsv.ConvertOptions(
                include_columns=cols, column_types={c: pa.float64() for c in cols}
            ),
        )
        yield from _rechunk(reader, cols, chunk_rows)
    except pa.ArrowInvalid as exc:
        hit = re.search(r"CSV column #(\d+): (?:Row #\d+: )?CSV conversion error", str(exc))
        if hit is None or int(hit.group(1)) >= len(names):
            raise
        raise not_numeric(names[int(hit.group(1))], "str", source=source) from None
    finally:
        if reader is not None:
            reader.close()
        f.close()


def _table_chunks(path: Path, columns, chunk_rows: int, *, batch_rows: int | None = None):
    """Chunks of ``chunk_rows`` rows of a table as column name -> float64 array (Parquet
    read in record batches of ``batch_rows``, default :data:`READ_ROWS` where it divides
    ``chunk_rows``: the reader's own buffers are one batch)."""
    source = str(path)
    if SUFFIXES.get(path.suffix.lower()) == "parquet":
        import pyarrow.parquet as pq

        if batch_rows is None:
            batch_rows = READ_ROWS if chunk_rows % READ_ROWS == 0 else chunk_rows
        try:
            # no pre-buffering: its read cache keeps the column chunks of every row group
            # read until the file is closed (~3 MB per 65,536 rows: memory grew with the log)
            pf = pq.ParquetFile(path, pre_buffer=False, buffer_size=READ_BUFFER)
            schema = pf.schema_arrow
            cols = _numeric_columns(schema.names, columns, schema.types, source)
            batches = pf.iter_batches(batch_size=batch_rows, columns=cols, use_threads=False)
            yield from _rechunk(batches, cols, chunk_rows)
        except DataContractError:
            raise
        except Exception as exc:  # pyarrow raises several types for corrupt files
            raise DataContractError(f"{path}: not a readable Parquet file ({exc})") from None
        return
    try:
        yield from _csv_columns(path, columns, chunk_rows, source)
    except DataContractError:
        raise
    except Exception as exc:
        raise DataContractError(f"{path}: not a readable CSV file ({exc})") from None


def _slice(chunk: Table, start: int, stop: int) -> Table:
    """Rows ``start:stop`` of a chunk (a view)."""
    if isinstance(chunk, Mapping):
        return {k: v[start:stop] for k, v in chunk.items()}
    return chunk.iloc[start:stop]


def _samples(block: Table) -> Iterator[dict[str, float]]:
    """The estimator-input samples of a block, one mapping per row (as
    ``DataFrame.to_dict("records")`` of those columns: Python floats)."""
    names = [c for c in ESTIMATOR_INPUTS if c in block]
    values = [column_floats(block[c]).tolist() for c in names]
    for row in zip(*values, strict=True):
        yield dict(zip(names, row, strict=True))


def _sensor_columns(chunk: Table) -> Table:
    """The contract's estimator inputs of ``chunk`` (the chunk itself when it holds no more)."""
    cols = [c for c in ESTIMATOR_INPUTS if c in chunk]
    if isinstance(chunk, Mapping):
        return chunk if list(chunk) == cols else {c: chunk[c] for c in cols}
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
        rows = n_rows(chunk)
        if n == 0:
            if rows < 2:
                raise DataContractError(f"{source}: needs at least 2 samples, has {rows}")
            validate_dataset(chunk, source=source)  # columns, dtypes, time stamps
        else:
            for col in [c for c in ESTIMATOR_INPUTS if c in chunk]:
                check_numeric(chunk[col], col, source=source)
            check_time_stamps(
                column_floats(chunk["t"]), source=source, row_offset=n, t_before=t_last
            )
        for c in SENSOR_COLUMNS:
            finite[c] = finite.get(c, 0) + int(np.isfinite(column_floats(chunk[c])).sum())
        sensors = _sensor_columns(chunk)
        if n == 0 or rows >= 1000:  # a short tail chunk says little about units
            check_plausibility(sensors, vehicle=est.vehicle, source=source)
        # the range report runs the front stages: in blocks, so that their field arrays
        # (tens of floats a row) stay small whatever the chunk size
        for b0 in range(0, rows, RANGE_ROWS):
            block = _slice(sensors, b0, b0 + RANGE_ROWS)
            k = n_rows(block)
            for name, v in est.range_report(block).items():
                outside[name] = outside.get(name, 0.0) + v * k
        n += rows
        t_last = float(column_floats(chunk["t"])[-1])
        # nothing of this chunk may stay referenced while the next one is read and
        # converted: two chunks resident from the second on (+10 MB at 65,536 rows)
        chunk = sensors = block = None
    if n == 0:
        raise DataContractError(f"{source}: needs at least 2 samples, has 0")
    for c, k in finite.items():
        if k == 0:
            raise DataContractError(f"{source}: sensor column {c!r} has no finite value")
    return {k: v / n for k, v in outside.items()}, n


def _input_chunks(path: Path, *, channels, dbc, vehicle, chunk_rows, raster=None) -> Iterator:
    """Chunks of the estimator inputs (column arrays or DataFrames, see :func:`_slice`)."""
    from tireforce.io import INPUT_KINDS, load_input

    if INPUT_KINDS.get(path.suffix.lower()) == "table" and channels is None and dbc is None:
        # read a block at a time (the values do not depend on the chunking)
        rows = min(chunk_rows, WRITE_ROWS)
        yield from _table_chunks(path, ESTIMATOR_INPUTS, rows, batch_rows=rows)
        return
    df, _meta = load_input(path, channels=channels, dbc=dbc, vehicle=vehicle, raster=raster)
    sensors = df[[c for c in ESTIMATOR_INPUTS if c in df.columns]]
    del df
    for start in range(0, len(sensors), chunk_rows):
        yield sensors.iloc[start : start + chunk_rows]


def _arrow_type(name: str, value):
    """The arrow type of an estimate column from its first value (as pandas infers it:
    bool, int64, float64; text as pandas' ``str`` dtype stores it, large_string)."""
    import pyarrow as pa

    if isinstance(value, bool | np.bool_):
        return pa.bool_()
    if isinstance(value, int | np.integer):
        return pa.int64()
    if isinstance(value, float | np.floating):
        return pa.float64()
    if isinstance(value, str):
        return pa.large_string()
    raise TypeError(f"estimate column {name!r}: no file type for {type(value).__name__} values")


_NUMPY = {"bool": np.bool_, "int64": np.int64, "double": np.float64}


def _columns(rows: list[dict], schema) -> dict[str, np.ndarray | list]:
    """The rows as columns: numpy arrays of the schema's types, text as lists."""
    out: dict[str, np.ndarray | list] = {}
    for f in schema:
        values = [r[f.name] for r in rows]
        dtype = _NUMPY.get(str(f.type))
        out[f.name] = values if dtype is None else np.array(values, dtype=dtype)
    return out


def _csv_text(col: np.ndarray | list) -> list:
    """A column as pandas ``to_csv`` writes it: floats by numpy's shortest repr, NaN as an
    empty field, the rest by ``str``."""
    if isinstance(col, np.ndarray) and col.dtype.kind == "f":
        text = col.astype(str).astype(object)
        text[np.isnan(col)] = ""
        return text.tolist()
    return [str(v) for v in (col.tolist() if isinstance(col, np.ndarray) else col)]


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
        self._file = None  # the CSV file
        self._pending: list = []  # arrow tables of the row group being gathered
        self._pending_rows = 0

    def _make_schema(self, row: dict):
        import json

        import pyarrow as pa

        from tireforce import __version__

        fields = []
        for name, value in row.items():
            f = pa.field(name, _arrow_type(name, value))
            unit = unit_of(name)
            fields.append(f.with_metadata({"unit": unit}) if unit is not None else f)
        info = {"tireforce_version": __version__, **self.metadata}
        return pa.schema(fields, metadata={SCHEMA_KEY: json.dumps(info, default=str).encode()})

    def write(self, rows: list[dict]) -> None:
        """Append a block of estimate rows (Parquet: to the row group being gathered)."""
        if not rows:
            return
        import pyarrow as pa

        if self._schema is None:
            self._schema = self._make_schema(rows[0])
            if self.fmt == "csv":
                # newline="" and the platform's line end: as pandas' to_csv writes
                self._file = open(self.tmp, "w", newline="", encoding="utf-8")  # noqa: SIM115
                self._csv = csv.writer(self._file, lineterminator=os.linesep)
                self._csv.writerow(self._schema.names)
            else:
                import pyarrow.parquet as pq

                # dictionary encoding only for the text columns: the float columns' values
                # are nearly all distinct, their dictionaries only cost memory while writing
                text = [f.name for f in self._schema if f.type == pa.large_string()]
                self._writer = pq.ParquetWriter(
                    self.tmp, self._schema, compression="zstd", use_dictionary=text
                )
        cols = _columns(rows, self._schema)
        if self.fmt == "csv":
            self._csv.writerows(zip(*map(_csv_text, cols.values()), strict=True))
            return
        table = pa.Table.from_arrays(
            [_to_arrow(cols[f.name], f.type) for f in self._schema], schema=self._schema
        )
        del cols
        self._pending.append(table)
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
        if self._file is not None:
            self._file.close()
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
    with system_memory_pool():
        return _estimate_file(
            est, input, out, kind, channels, dbc, raster, metadata, chunk_rows, progress, warn
        )


def _estimate_file(
    est, input, out, kind, channels, dbc, raster, metadata, chunk_rows, progress, warn
) -> StreamSummary:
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
            for b0 in range(0, n_rows(chunk), WRITE_ROWS):
                block = _slice(chunk, b0, b0 + WRITE_ROWS)
                rows = [est.step(sample).to_row() for sample in _samples(block)]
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
