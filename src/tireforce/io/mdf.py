"""MDF4 files (Vector CANape, ETAS INCA, IPEmotion) through asammdf (the ``[mdf]`` extra).

Reading (:func:`read_mdf`)
    Each mapped channel is located with ``whereis``. A channel name that occurs in
    several data groups is an error unless its map entry names the group (``group = 2``
    or the group's comment / acquisition name), so no channel is picked by chance. The
    channels (any rates, any groups) are converted to SI through the channel map and put
    on a common raster (:mod:`tireforce.io.raster`: causal hold by default, ``linear``
    optional) with the age of each value; stale values become NaN. A unit stored in the
    file that contradicts the map's unit is an error. Time ``t`` is the file's time
    stamps [s] relative to its start time (in the metadata).
Writing (:func:`write_mdf`)
    Estimates (or any contract table) as an MF4 with a unit and a comment on every
    channel; ``road_type`` strings become an integer channel with a value-to-text
    conversion. With a channel map it writes vendor names and units instead (the tests'
    and benchmarks' log writer), optionally in several groups at different rates.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tireforce.contract import unit_of
from tireforce.errors import DataContractError, OutputExistsError, TireforceError
from tireforce.io.channels import REQUIRED_COLUMNS, ChannelMap, ChannelMapError, as_channel_map
from tireforce.io.raster import (
    STALE_PERIODS,
    Series,
    SignalStream,
    assemble,
    column_series,
    median_period,
)

MDF_SUFFIXES = (".mf4", ".mdf")

#: Comments written for the estimate columns.
COMMENTS: dict[str, str] = {
    "t": "time of the input sample",
    "mu": "road adhesion coefficient estimate",
    "mu_sigma": "one-sigma uncertainty of mu",
    "mu_observable": "1 when the excitation allowed mu to be observed",
    "road_type": "classified road type",
    "ltr": "lateral load-transfer ratio (left - right) / total",
    "rollover": "1 when |LTR| > 0.8",
    "valid": "1 when no input fault was bridged",
    "flags": "FLAG_BITS of tireforce.types",
}
for _d, _what in (("fx", "longitudinal tire force"), ("fy", "lateral tire force")):
    for _w in ("fl", "fr", "rl", "rr"):
        COMMENTS[f"{_d}_{_w}"] = f"{_what} {_w}, wheel frame"
for _w in ("fl", "fr", "rl", "rr"):
    COMMENTS[f"fz_{_w}"] = f"vertical tire load {_w}"


class MdfError(TireforceError, ValueError):
    """An MDF file cannot be read or does not fit the channel map."""


def release_half_built(exc: BaseException) -> None:
    """Close what a failed ``asammdf.MDF(...)`` left open, so its ``__del__`` stays quiet.

    When the file is not a valid MDF, asammdf's constructor raises and leaves the object it
    was building to the garbage collector; its ``__del__`` calls ``close()``, which raises
    ``AttributeError`` on the attributes the constructor never set (asammdf 8.x; an
    "exception ignored in MDF4.__del__" warning per unreadable file). The object is in the
    frames of ``exc``'s traceback: its open handles are closed and it is marked closed,
    which makes its ``close()`` return at once. The error itself is the caller's to report.
    """
    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if type(obj).__module__.startswith("asammdf.") and not obj.__dict__.get("_closed"):
            for name in ("_tempfile", "_file", "_mapped_file"):
                handle = obj.__dict__.get(name)
                if handle is not None and not obj.__dict__.get("_from_filelike", False):
                    handle.close()
            obj._closed = True
        tb = tb.tb_next


@contextmanager
def open_mdf(path: str | Path) -> Iterator[Any]:
    """``asammdf.MDF(path)``, closed on exit; :class:`MdfError` when it cannot be read."""
    asammdf = _require_asammdf()
    try:
        mdf = asammdf.MDF(str(path))
    except Exception as exc:
        release_half_built(exc)
        raise MdfError(f"{path}: not a readable MDF file ({exc})") from None
    try:
        yield mdf
    finally:
        mdf.close()


def _require_asammdf():
    try:
        import asammdf
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise TireforceError(
            f"MDF4 files need the [mdf] extra: pip install 'tireforce[mdf]' (asammdf): {exc}"
        ) from None
    return asammdf


def _group_names(mdf, g: int) -> set[str]:
    cg = mdf.groups[g].channel_group
    names = {str(getattr(cg, "comment", "") or ""), str(getattr(cg, "acq_name", "") or "")}
    src = getattr(cg, "acq_source", None)
    if src is not None:
        names.add(str(getattr(src, "name", "") or ""))
    return {n for n in names if n}


def locate_channel(mdf, name: str, group: int | str | None, column: str) -> tuple[int, int]:
    """The (group, index) of a channel, refusing to choose between duplicates.

    Parameters
    ----------
    mdf : asammdf.MDF
        Open file.
    name : str
        Channel name.
    group : int, str or None
        Group index, or a group comment / acquisition name; required when the channel
        occurs in several groups.
    column : str
        Contract column, for messages.

    Returns
    -------
    (int, int)
    """
    where = tuple(mdf.whereis(name))
    if not where:
        close = [
            c for c in mdf.channels_db if name.lower() in c.lower() or c.lower() in name.lower()
        ]
        hint = f"; similar: {', '.join(sorted(close)[:5])}" if close else ""
        raise MdfError(f"column {column!r}: channel {name!r} is not in the file{hint}")
    if group is None:
        if len(where) > 1:
            groups = ", ".join(
                f"{g} ({'/'.join(sorted(_group_names(mdf, g))) or 'unnamed'})" for g, _ in where
            )
            raise MdfError(
                f"column {column!r}: channel {name!r} occurs in several groups: {groups}; "
                "set group = <index or name> in its channel-map entry"
            )
        return int(where[0][0]), int(where[0][1])
    for g, i in where:
        if (isinstance(group, int) and g == group) or (
            isinstance(group, str) and group in _group_names(mdf, g)
        ):
            return int(g), int(i)
    raise MdfError(
        f"column {column!r}: channel {name!r} is not in group {group!r} "
        f"(it is in group(s) {', '.join(str(g) for g, _ in where)})"
    )


def read_mdf(
    path: str | Path,
    channels,
    *,
    raster: float | None = None,
    resample: str | None = None,
    max_age: float | None = None,
    vehicle=None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read the mapped channels of an MF4 file onto a common raster, in SI units.

    Parameters
    ----------
    path : str or Path
        ``.mf4`` / ``.mdf`` file.
    channels : ChannelMap or path
        Channel map from channel names to contract columns.
    raster : float, optional
        Output step [s]. Default: the map's ``raster``, else the median sample period of
        the channel mapped to ``omega_fl`` (the wheel-speed rate).
    resample : {"hold", "linear"}, optional
        Default the map's ``resample``, else ``"hold"`` (causal).
    max_age : float, optional
        Stale limit [s]; entries' and the map's ``max_age`` take precedence; default 3
        sample periods of each channel.
    vehicle : VehicleParams, optional
        Wheel radius for wheel speeds mapped from km/h or m/s.
    progress : callable, optional
        ``progress(channels_done, channels_total)``.

    Returns
    -------
    data : DataFrame
        ``t`` [s], the mapped contract columns in SI units (NaN where stale) and
        ``age_<column>`` [s].
    metadata : dict
        ``source``, ``format``, ``start_time``, ``raster_s``, ``resample``,
        ``original_names`` (column -> channel and group), ``units`` (source units) and
        ``channels`` (per-column stats).
    """
    _require_asammdf()
    path = Path(path)
    if not path.is_file():
        raise MdfError(f"{path}: no such file")
    cmap = as_channel_map(channels)
    wheel_radius = getattr(vehicle, "wheel_radius", None)
    cmap.check_wheel_radius(wheel_radius)
    series: dict[str, Series] = {}
    origin: dict[str, str] = {}
    file_units: dict[str, str] = {}
    with open_mdf(path) as mdf:
        start_time = mdf.start_time
        cols = cmap.columns
        streams: dict[str, SignalStream] = {}
        entries = {}
        for k, col in enumerate(cols):
            spec = cmap[col]
            for src in spec.sources:
                if src in streams:
                    continue
                g, i = locate_channel(mdf, src, spec.group, col)
                sig = mdf.get(src, group=g, index=i)
                samples = np.asarray(sig.samples)
                if samples.dtype.kind not in "iufb":
                    raise MdfError(
                        f"column {col!r}: channel {src!r} (group {g}) is not numeric "
                        f"(dtype {samples.dtype})"
                    )
                t = np.asarray(sig.timestamps, dtype=float)
                x = samples.astype(float)
                period = median_period(t)
                streams[src] = SignalStream(
                    t, x, x, period, f"{src} [group {g}]", STALE_PERIODS * period
                )
                if src == spec.source:
                    file_units[col] = str(sig.unit or "")
            try:
                entries[col] = spec.resolve_unit(file_units[col], f"column {col!r}")
            except ChannelMapError as exc:
                raise MdfError(str(exc)) from None
            origin[col] = streams[spec.source].name
            if progress is not None:
                progress(k + 1, len(cols))
        cmap = replace(cmap, entries=entries)
        cmap.check_wheel_radius(wheel_radius)
        series.update(column_series(cmap, streams, wheel_radius, raw_values=False))
    if raster is None:
        raster = cmap.raster
    if raster is None:
        # the wheel-speed rate, rounded to 1 us (a median of float time steps)
        raster = round(series["omega_fl"].period, 6) if "omega_fl" in series else None
    if raster is None or not np.isfinite(raster) or raster <= 0:
        raise DataContractError(f"{path}: cannot choose a raster; give raster=")
    method = resample or cmap.resample or "hold"
    limits = {}
    for col, s in series.items():
        spec = cmap[col]
        limits[col] = (
            spec.max_age
            or cmap.max_age
            or (float(max_age) if max_age is not None else STALE_PERIODS * s.period)
        )
    required = [c for c in cmap.columns if c in REQUIRED_COLUMNS]
    df, stats = assemble(
        series,
        raster=float(raster),
        required=required,
        method=method,
        max_age=limits,
        source=str(path),
    )
    meta = {
        "source": str(path),
        "format": "mf4",
        "start_time": start_time.isoformat() if start_time is not None else None,
        "raster_s": float(raster),
        "resample": method,
        "channel_map": cmap.path,
        "original_names": origin,
        "units": {c: cmap[c].unit for c in cmap.columns},
        "file_units": file_units,
        "channels": stats,
    }
    return df, meta


def _road_conversion(values) -> tuple[np.ndarray, dict]:
    from tireforce.io.can import ROAD_TYPE_CODES

    codes = dict(ROAD_TYPE_CODES)
    names = [str(v) for v in values]
    for n in names:
        if n not in codes:
            codes[n] = max(codes.values()) + 1 if max(codes.values()) < 253 else 254
    conv: dict[str, Any] = {}
    for k, (name, code) in enumerate(sorted(codes.items(), key=lambda kv: kv[1])):
        conv[f"val_{k}"] = code
        conv[f"text_{k}"] = name.encode()
    return np.array([codes[n] for n in names], dtype=np.uint8), conv


def write_mdf(
    df: pd.DataFrame,
    path: str | Path,
    force: bool = False,
    *,
    channels=None,
    groups: Mapping[str, tuple[Sequence[str], int]] | None = None,
    vehicle=None,
    comment: str = "tireforce",
) -> Path:
    """Write a table (estimates or contract data) as an MF4 file with units and comments.

    Parameters
    ----------
    df : DataFrame
        Columns in SI units, with ``t`` [s].
    path : str or Path
        ``.mf4`` file; parent folders are created.
    force : bool, optional
        Overwrite an existing file (never otherwise).
    channels : ChannelMap or path, optional
        Write mapped columns under their source names and units (inverse of the map)
        instead of contract names in SI.
    groups : mapping, optional
        Group comment -> (columns, decimation): each group holds those columns at every
        ``decimation``-th row (different rates). A column may appear in several groups.
        Default: one group with every column.
    vehicle : VehicleParams, optional
        Wheel radius for speed-unit wheel speeds in ``channels``.
    comment : str, optional
        File comment.

    Returns
    -------
    Path
        The file written.
    """
    asammdf = _require_asammdf()
    path = Path(path)
    if path.suffix.lower() not in MDF_SUFFIXES:
        raise MdfError(f"{path}: write MDF files as .mf4")
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; use --force (force=True) to overwrite it")
    if "t" not in df.columns:
        raise DataContractError("write_mdf: the table needs a time column 't'")
    cmap: ChannelMap | None = (
        as_channel_map(channels, require_sensors=False) if channels is not None else None
    )
    wheel_radius = getattr(vehicle, "wheel_radius", None)
    t = df["t"].to_numpy(dtype=float)
    value_cols = [c for c in df.columns if c != "t" and (cmap is None or c in cmap)]
    if groups is None:
        groups = {comment: (value_cols, 1)}
    mdf = asammdf.MDF(version="4.10")
    mdf.header.comment = comment
    try:
        for gname, (cols, every) in groups.items():
            every = max(int(every), 1)
            sel = slice(None, None, every)
            sigs = []
            written: set[str] = set()
            for col in cols:
                if col not in df.columns:
                    raise DataContractError(f"write_mdf: no column {col!r} for group {gname!r}")
                sigs_for = _signal_for(asammdf, df, col, t, sel, cmap, wheel_radius)
                if sigs_for is None or sigs_for.name in written:
                    continue
                written.add(sigs_for.name)
                sigs.append(sigs_for)
            if sigs:
                mdf.append(sigs, comment=gname, acq_name=gname)
        path.parent.mkdir(parents=True, exist_ok=True)
        written_path = mdf.save(str(path), overwrite=True)
    finally:
        mdf.close()
    return Path(written_path)


def _signal_for(asammdf, df, col, t, sel, cmap, wheel_radius):
    s = df[col]
    if cmap is not None:
        spec = cmap[col]
        values = cmap.from_si(col, s.to_numpy(dtype=float), wheel_radius)
        return asammdf.Signal(
            samples=values[sel],
            timestamps=t[sel],
            name=spec.source,
            unit=spec.unit,
            comment=spec.comment or f"mapped to {col}",
        )
    unit = unit_of(col) or ""
    unit = "" if unit == "-" else unit
    note = COMMENTS.get(col, col)
    if pd.api.types.is_bool_dtype(s):
        return asammdf.Signal(
            samples=s.to_numpy(dtype=np.uint8)[sel],
            timestamps=t[sel],
            name=col,
            unit="",
            comment=note,
        )
    if pd.api.types.is_numeric_dtype(s):
        return asammdf.Signal(
            samples=s.to_numpy(dtype=float)[sel],
            timestamps=t[sel],
            name=col,
            unit=unit,
            comment=note,
        )
    codes, conv = _road_conversion(s.to_numpy())
    return asammdf.Signal(
        samples=codes[sel], timestamps=t[sel], name=col, unit="", comment=note, conversion=conv
    )


__all__ = [
    "COMMENTS",
    "MDF_SUFFIXES",
    "MdfError",
    "locate_channel",
    "open_mdf",
    "read_mdf",
    "release_half_built",
    "write_mdf",
]
