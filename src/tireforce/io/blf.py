"""Vector BLF logs read into frame arrays (time stamps, ids, flags, payloads) with numpy.

python-can's :class:`can.io.blf.BLFReader` builds one :class:`can.Message` per frame
(about 1.5e5 frames/s); the log reader only needs arrays. This module walks the object
headers once (one ``struct`` call per object, the one loop that cannot be vectorised) and
then gathers the time stamps, ids and payloads of all CAN objects at once. It reads the
objects python-can reads for CAN data: ``CAN_MESSAGE`` (1), ``CAN_MESSAGE2`` (86),
``CAN_FD_MESSAGE`` (100) and ``CAN_FD_MESSAGE_64`` (101), with version-1 object headers, and gives the same numbers
(time stamps as ``start + ticks / 1e5`` or ``/ 1e9``, the correctly rounded value
python-can computes through ``Decimal``).

Anything else that python-can would turn into a frame (``CAN_ERROR_EXT`` error frames,
version-2 headers, an unknown compression) makes
:func:`read_blf_arrays` return ``None``, and the caller falls back to python-can.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from tireforce.io.frames import FrameArrays

_FILE_HEADER = struct.Struct("<4sLBBBBBBBBQQLL8H8H")
_OBJ_BASE = struct.Struct("<4sHHLL")
_CONTAINER = struct.Struct("<H6xL4x")
_LOG_CONTAINER = 10
_CAN_TYPES = (1, 86)
_FD = 100
_FD64 = 101
_FALLBACK_TYPES = (73,)


def _stream(path: Path) -> tuple[bytes, float] | None:
    """The decompressed object stream and the start time [s] of a BLF file."""
    from can.io.blf import systemtime_to_timestamp

    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError:
        return None
    if len(raw) < _FILE_HEADER.size:
        return None  # python-can reports what is wrong with it
    head = _FILE_HEADER.unpack_from(raw, 0)
    if head[0] != b"LOGG":
        return None
    start = systemtime_to_timestamp(head[14:22])
    pos = head[1]
    parts = []
    n = len(raw)
    while pos + _OBJ_BASE.size <= n:
        sig, _, _, size, kind = _OBJ_BASE.unpack_from(raw, pos)
        if sig != b"LOBJ" or size < _OBJ_BASE.size:
            return None
        if kind == _LOG_CONTAINER:
            body = raw[pos + _OBJ_BASE.size : pos + size]
            if len(body) < _CONTAINER.size:
                return None
            method, _ = _CONTAINER.unpack_from(body)
            payload = body[_CONTAINER.size :]
            if method == 0:
                parts.append(payload)
            elif method == 2:
                try:
                    parts.append(zlib.decompressobj().decompress(payload))
                except zlib.error:
                    return None
            else:
                return None
        pos += size + size % 4
    return b"".join(parts), start


def _u32(buf: np.ndarray, at: np.ndarray) -> np.ndarray:
    idx = at[:, None] + np.arange(4)
    return buf[idx].copy().view("<u4").reshape(at.size).astype(np.int64)


def _objects(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets, types and header versions of the objects of a decompressed stream.

    Every ``LOBJ`` signature is a candidate; the objects are the chain that starts at the
    first one and steps by each object's size to the next signature within the 8 bytes of
    padding that may follow (python-can's rule), so a signature inside a payload is never
    taken for an object.
    """
    n = buf.size
    if n < 16:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z
    sig = (buf[:-3] == 0x4C) & (buf[1:-2] == 0x4F) & (buf[2:-1] == 0x42) & (buf[3:] == 0x4A)
    cand = np.flatnonzero(sig[: n - 15]).astype(np.int64)
    if cand.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z
    size = _u32(buf, cand + 8)
    nxt = np.searchsorted(cand, cand + np.maximum(size, 16))
    ok_next = (nxt < cand.size) & (
        cand[np.minimum(nxt, cand.size - 1)] < cand + np.maximum(size, 16) + 8
    )
    fits = (size >= 16) & (cand + size <= n)
    nxt_l, ok_l, fits_l = nxt.tolist(), ok_next.tolist(), fits.tolist()
    chain = []
    i = 0
    while fits_l[i]:
        chain.append(i)
        if not ok_l[i]:
            break
        i = nxt_l[i]
    at = cand[chain]
    version = buf[at + 6].astype(np.int64) | (buf[at + 7].astype(np.int64) << 8)
    return at, _u32(buf, at + 12), version


def read_blf_arrays(path: str | Path) -> FrameArrays | None:
    """Read every CAN frame of a BLF file into arrays, or ``None`` when the file holds
    objects only python-can reads (see the module docstring).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    FrameArrays or None
    """
    got = _stream(Path(path))
    if got is None:
        return None
    data, start = got
    buf = np.frombuffer(data, dtype=np.uint8)
    off, kind, version = _objects(buf)
    if np.isin(kind, _FALLBACK_TYPES).any():
        return None
    can = np.isin(kind, (*_CAN_TYPES, _FD, _FD64))
    if (version[can] != 1).any():
        return None
    off, kind = off[can], kind[can]
    m = off.size

    def field(rel, dtype, at=off):
        width = np.dtype(dtype).itemsize
        idx = at[:, None] + rel + np.arange(width)
        return buf[idx].copy().view(dtype).reshape(m) if m else np.zeros(0, dtype)

    tick_flags = field(16, "<u4")
    ticks = field(24, "<u8")
    scale = np.where(tick_flags == 1, 1e5, 1e9)
    t = ticks.astype(np.float64) / scale + start
    classic = np.isin(kind, _CAN_TYPES)
    fd = kind == _FD
    body = off + 32
    u8 = (lambda rel: buf[body + rel]) if m else (lambda rel: np.zeros(0, np.uint8))
    # CAN_MESSAGE(2): channel u16, flags u8, dlc u8, id u32, data[8]
    # CAN_FD_MESSAGE: channel u16, flags u8, dlc u8, id u32, frame_length u32,
    #                 arb_bit_count u8, fd_flags u8, valid_bytes u8, 5 x pad, data[64]
    # CAN_FD_MESSAGE_64: channel u8, dlc u8, valid_bytes u8, tx_count u8, id u32,
    #                    frame_length u32, flags u32, ... (40 bytes), data
    chan = np.where(classic | fd, field(0, "<u2", body), u8(0)).astype(np.int64) - 1
    can_id = field(4, "<u4", body)
    remote = np.where(classic | fd, (u8(2) & 0x80) != 0, (field(12, "<u4", body) & 0x0010) != 0)
    length = np.where(classic, np.minimum(u8(3), 8), np.where(fd, u8(14), u8(2))).astype(np.int64)
    length = np.where(remote, 0, length)  # python-can gives remote frames no data
    start_data = np.where(classic, body + 8, np.where(fd, body + 20, body + 40))
    width = int(length.max()) if m else 0
    payload = np.zeros((m, width), dtype=np.uint8)
    if m and width:
        cols = np.arange(width)
        idx = np.minimum(start_data[:, None] + cols, buf.size - 1)
        payload = buf[idx] * (cols < length[:, None])
    return FrameArrays(
        t=t,
        arbitration_id=(can_id & 0x1FFFFFFF).astype(np.int64),
        extended=(can_id & 0x80000000) != 0,
        remote=remote,
        channel=chan,
        length=length,
        data=payload,
    )


__all__ = ["FrameArrays", "read_blf_arrays"]
