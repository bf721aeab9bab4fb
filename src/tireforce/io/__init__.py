"""Readers and writers. The only place that knows file formats, vendor channel names
and unit conversions; everything it returns is in the contract's SI units.

``load_input`` is the entry point of ``tireforce estimate``, ``evaluate`` and ``convert``:
it reads a contract table (Parquet/CSV), an MDF4 file through a channel map, or a CAN
log (BLF/ASC) through a DBC and a channel map. The MDF and CAN readers need the ``[mdf]``
and ``[can]`` extras and are imported only when such a file is read.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tireforce.errors import DataContractError
from tireforce.io.channels import (
    ChannelMap,
    ChannelMapError,
    ChannelSpec,
    load_channel_map,
    parse_channel_map,
)
from tireforce.io.tabular import (
    check_plausibility,
    read_dataset,
    validate_dataset,
    write_dataset,
)

if TYPE_CHECKING:
    import pandas as pd

#: Names of the CAN, live and MDF modules, imported on first use (they import pandas, which
#: `tireforce estimate` on a table does without: ~40 MB resident).
_LAZY = {
    **dict.fromkeys(
        (
            "decode_estimates",
            "encode_estimate",
            "encode_samples",
            "load_dbc",
            "read_can_log",
            "write_can_log",
        ),
        "tireforce.io.can",
    ),
    "LiveNode": "tireforce.io.live",
    "LiveStats": "tireforce.io.live",
    "read_mdf": "tireforce.io.mdf",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tireforce.io' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


#: Suffix -> reader kind of :func:`load_input`.
INPUT_KINDS = {
    ".parquet": "table",
    ".pq": "table",
    ".csv": "table",
    ".mf4": "mdf",
    ".mdf": "mdf",
    ".blf": "can",
    ".asc": "can",
}


def load_input(
    path: str | Path,
    *,
    channels=None,
    dbc=None,
    raster: float | None = None,
    vehicle=None,
    resample: str | None = None,
    max_age: float | None = None,
    require_truth: bool = False,
    check_units: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read any supported input into a contract DataFrame in SI units.

    Dispatch on the suffix: ``.parquet``/``.csv`` -> :func:`read_dataset`; ``.mf4`` ->
    :func:`tireforce.io.mdf.read_mdf` (needs ``channels``), or, when ``dbc`` is given, the
    MF4 is read as a CAN bus logging file; ``.blf``/``.asc`` ->
    :func:`tireforce.io.can.read_can_log` (needs ``dbc`` and ``channels``).

    Logs come back on a common raster (``t`` [s] from the start of the log) with NaN in
    a sensor column where its newest value is stale or not yet received (the contract's
    NaN policy: the estimator bridges and flags these samples), plus ``age_<column>``
    columns: the age of each held value [s].

    Parameters
    ----------
    path : str or Path
        The input file.
    channels : ChannelMap, path or mapping, optional
        Channel map; required for MDF and CAN logs.
    dbc : path, name or cantools Database, optional
        Sensor DBC; required for CAN logs.
    raster : float, optional
        Output step for logs [s] (default: the wheel-speed cycle).
    vehicle : VehicleParams, optional
        For plausibility checks and wheel speeds mapped from km/h.
    resample : {"hold", "linear"}, optional
        Resampling of logs (default causal hold).
    max_age : float, optional
        Stale limit of log channels [s] (default 3 source periods).
    require_truth : bool, optional
        Require the ground-truth columns (training and evaluation).
    check_units : bool, optional
        Run the unit-mistake checks of :func:`check_plausibility`.
    progress : callable, optional
        ``progress(done, total)``.

    Returns
    -------
    data : DataFrame
        Contract columns in SI units (plus ``age_*`` for logs).
    metadata : dict
        ``source``, ``format``, per-channel stats (``channels``) and, for CAN logs, frame
        counters (``can``: unknown frames, decode errors, gaps), ``nan_counts``.
    """
    path = Path(path)
    kind = INPUT_KINDS.get(path.suffix.lower())
    if kind is None:
        raise DataContractError(
            f"{path}: unsupported input type {path.suffix!r} "
            f"(supported: {', '.join(sorted(INPUT_KINDS))})"
        )
    if not path.is_file():
        raise DataContractError(f"{path}: no such file")
    if kind == "table":
        if channels is not None or dbc is not None:
            raise DataContractError(
                f"{path}: a contract table takes no channel map or DBC (they are for logs)"
            )
        df, meta = read_dataset(
            path, require_truth=require_truth, vehicle=vehicle, check_units=check_units
        )
        meta["rows"] = len(df)
        return df, meta
    if channels is None:
        raise DataContractError(
            f"{path}: a {path.suffix} log needs a channel map (--channels MAP.toml)"
        )
    if kind == "can" or (kind == "mdf" and dbc is not None):
        if dbc is None:
            raise DataContractError(f"{path}: a CAN log needs a DBC (--dbc FILE.dbc)")
        from tireforce.io.can import read_can_log

        df, meta = read_can_log(
            path,
            dbc,
            channels,
            raster=raster,
            resample=resample,
            max_age=max_age,
            vehicle=vehicle,
            progress=progress,
        )
    else:
        from tireforce.io.mdf import read_mdf

        df, meta = read_mdf(
            path,
            channels,
            raster=raster,
            resample=resample,
            max_age=max_age,
            vehicle=vehicle,
            progress=progress,
        )
    meta["nan_counts"] = validate_dataset(df, require_truth=require_truth, source=str(path))
    if check_units:
        check_plausibility(df, vehicle=vehicle, source=str(path))
    meta["rows"] = len(df)
    return df, meta


def write_mdf(df: pd.DataFrame, path: str | Path, force: bool = False, **kwargs) -> Path:
    """Write estimates (or contract data) as MF4; see :func:`tireforce.io.mdf.write_mdf`."""
    from tireforce.io.mdf import write_mdf as _write_mdf

    return _write_mdf(df, path, force, **kwargs)


def convert_log(
    path: str | Path,
    out: str | Path,
    *,
    force: bool = False,
    **kwargs,
) -> tuple[Path, dict[str, Any]]:
    """Turn any supported input into a contract Parquet/CSV file (``tireforce convert``).

    Parameters
    ----------
    path : str or Path
        Input log or table.
    out : str or Path
        ``.parquet`` or ``.csv`` output.
    force : bool, optional
        Overwrite ``out``.
    **kwargs
        Passed to :func:`load_input` (``channels``, ``dbc``, ``raster``, ...).

    Returns
    -------
    (Path, dict)
        The file written and the reader's metadata.
    """
    from tireforce.errors import OutputExistsError

    out = Path(out)
    if out.exists() and not force:
        raise OutputExistsError(f"{out} exists; use --force (force=True) to overwrite it")
    df, meta = load_input(path, **kwargs)
    written = write_dataset(df, out, force=force, metadata={"converted_from": meta})
    return written, meta


__all__ = [
    "INPUT_KINDS",
    "ChannelMap",
    "ChannelMapError",
    "ChannelSpec",
    "LiveNode",
    "LiveStats",
    "check_plausibility",
    "convert_log",
    "decode_estimates",
    "encode_estimate",
    "encode_samples",
    "load_channel_map",
    "load_dbc",
    "load_input",
    "parse_channel_map",
    "read_can_log",
    "read_dataset",
    "read_mdf",
    "validate_dataset",
    "write_can_log",
    "write_dataset",
    "write_mdf",
]
