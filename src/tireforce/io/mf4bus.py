"""MF4 bus logging (ASAM MDF4 ``CAN_DataFrame`` groups) read into frame arrays.

python-can's :class:`can.io.mf4.MF4Reader` asks asammdf for the structured
``CAN_DataFrame`` / ``CAN_RemoteFrame`` / ``CAN_ErrorFrame`` channel of each CAN bus-event
group and then builds one :class:`can.Message` per record. Here the same structured
arrays (``asammdf.MDF.get``, the same call) are used whole: ids, flags, channels and the
``DataBytes`` matrix cut to ``DataLength``, the time stamps plus the file's start time,
and the groups merged by time stamp in a stable sort (python-can's ``heapq.merge``).

A group whose records do not have python-can's fields as fixed-size arrays (a
variable-length ``DataBytes``, a text ``Dir``, no ``BusChannel``) makes
:func:`read_mf4_bus_arrays` return ``None``, and the caller reads the file through
python-can.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tireforce.io.frames import FrameArrays

_KINDS = ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")


class _Unreadable(Exception):
    pass


def _bus_groups(mdf):
    """(group index, kind) of the CAN bus-event groups, as python-can selects them."""
    from asammdf.blocks.source_utils import Source
    from asammdf.blocks.v4_constants import FLAG_CG_BUS_EVENT

    out = []
    for g, group in enumerate(mdf.groups):
        cg = group.channel_group
        if not cg.flags & FLAG_CG_BUS_EVENT or cg.cycles_nr == 0:
            continue
        src = cg.acq_source
        if src is None or not src.source_type & Source.SOURCE_BUS:
            continue
        if src.bus_type != Source.BUS_TYPE_CAN:
            continue
        names = [c.name for c in group.channels]
        kind = next((k for k in _KINDS if k in names), None)
        if kind is not None:
            out.append((g, kind))
    return out


def _field(samples, kind: str, name: str, required: bool = True):
    key = f"{kind}.{name}"
    names = samples.dtype.names or ()
    if key not in names:
        if required:
            raise _Unreadable
        return None
    col = samples[key]
    if col.dtype.kind not in "uib":
        raise _Unreadable
    return col


def _group_arrays(mdf, g: int, kind: str, start: float) -> dict[str, np.ndarray]:
    sig = mdf.get(kind, g, raw=False)
    s = sig.samples
    n = len(s)
    t = np.asarray(sig.timestamps, dtype=np.float64) + start
    channel = _field(s, kind, "BusChannel").astype(np.int64)
    direction = _field(s, kind, "Dir", required=False)
    rx = np.ones(n, bool) if direction is None else direction.astype(np.int64) == 0
    ide = _field(s, kind, "IDE", required=False)
    ext = np.ones(n, bool) if ide is None else ide.astype(bool)  # python-can's default
    error = np.full(n, kind == "CAN_ErrorFrame")
    ids = _field(s, kind, "ID", required=kind != "CAN_ErrorFrame")
    ids = np.zeros(n, np.int64) if ids is None else ids.astype(np.int64) & 0x1FFFFFFF
    if kind == "CAN_RemoteFrame":
        return dict(
            t=t,
            id=ids,
            ext=ext,
            remote=np.ones(n, bool),
            channel=channel,
            length=np.zeros(n, np.int64),
            data=np.zeros((n, 0), np.uint8),
            error=error,
            rx=rx,
        )
    rtr = _field(s, kind, "RTR", required=False) if kind == "CAN_ErrorFrame" else None
    remote = np.zeros(n, bool) if rtr is None else rtr.astype(bool)
    has_data = kind == "CAN_DataFrame" or (
        f"{kind}.DataLength" in s.dtype.names and f"{kind}.DataBytes" in s.dtype.names
    )
    if not has_data:
        return dict(
            t=t,
            id=ids,
            ext=ext,
            remote=remote,
            channel=channel,
            length=np.zeros(n, np.int64),
            data=np.zeros((n, 0), np.uint8),
            error=error,
            rx=rx,
        )
    length = _field(s, kind, "DataLength").astype(np.int64)
    raw = s[f"{kind}.DataBytes"]
    if raw.dtype != np.uint8 or raw.ndim != 2:
        raise _Unreadable
    if n and int(length.max()) > raw.shape[1]:
        raise _Unreadable
    width = int(length.max()) if n else 0
    data = raw[:, :width] * (np.arange(width) < length[:, None])
    return dict(
        t=t,
        id=ids,
        ext=ext,
        remote=remote,
        channel=channel,
        length=length,
        data=data.astype(np.uint8),
        error=error,
        rx=rx,
    )


def read_mf4_bus_arrays(path: str | Path) -> FrameArrays | None:
    """Read every CAN frame of an MF4 bus logging file into arrays, or ``None`` when the
    file has no CAN bus-event group or one this reader does not take (module docstring).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    FrameArrays or None
    """
    try:
        from asammdf import MDF
    except ImportError:  # python-can says what is missing
        return None
    try:
        mdf = MDF(str(path))
    except Exception as exc:  # python-can reports what is wrong with it
        from tireforce.io.mdf import release_half_built

        release_half_built(exc)
        return None
    try:
        start = mdf.header.start_time.timestamp()
        parts = [_group_arrays(mdf, g, kind, start) for g, kind in _bus_groups(mdf)]
    except (_Unreadable, KeyError, ValueError, TypeError):
        return None
    finally:
        mdf.close()
    if not parts:
        return None
    width = max(p["data"].shape[1] for p in parts)
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "data"}
    data = np.concatenate(
        [np.pad(p["data"], ((0, 0), (0, width - p["data"].shape[1]))) for p in parts]
    )
    order = np.argsort(cat["t"], kind="stable")
    return FrameArrays(
        t=cat["t"][order],
        arbitration_id=cat["id"][order],
        extended=cat["ext"][order],
        remote=cat["remote"][order],
        channel=cat["channel"][order],
        length=cat["length"][order],
        data=np.ascontiguousarray(data[order]),
        error=cat["error"][order],
        rx=cat["rx"][order],
    )


__all__ = ["read_mf4_bus_arrays"]
