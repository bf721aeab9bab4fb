"""CAN logs (BLF, ASC, MF4 bus logging) decoded through a DBC, and the CAN encoders.

Needs the ``[can]`` extra (python-can and cantools); imported lazily, so tireforce works
without it until a CAN file is read.

Reading (:func:`read_can_log`)
    The DBC is loaded leniently and the mapped signals are checked strictly
    (:mod:`tireforce.io.dbc`, :func:`resolve_map`). BLF, ASC and MF4 bus-logging files
    are read into numpy frame arrays (:mod:`tireforce.io.blf`, :mod:`tireforce.io.asc`,
    :mod:`tireforce.io.mf4bus`); python-can reads what those readers decline. Every frame is sorted
    by its id: frames of DBC messages that carry mapped signals are decoded, vectorised
    over all frames of a message (:mod:`tireforce.io.bitfields`: any byte order,
    multiplexed, CAN FD), each signal once; frames of other DBC messages are counted as
    ``unused``, frames
    whose id is not in the DBC are counted per id as ``unknown``, error and remote frames
    are counted, and frames shorter than their DBC length (truncated) are counted as
    decode errors and skipped, never guessed. The decoded signals are combined and
    converted through the channel map to SI (:func:`column_series`: sign bits, fine
    parts, expressions, sentinels and quality signals) and assembled on a common raster with the newest value of each
    signal and its age (:mod:`tireforce.io.raster`, causal hold by default). Time ``t`` is
    seconds since the first frame of the log; the absolute start is in the metadata.
Writing
    :func:`encode_samples` turns a contract DataFrame back into sensor frames through the
    DBC and the channel map (the tests' and benchmarks' log writer), :func:`write_can_log`
    writes frames to BLF/ASC, and :func:`encode_estimate` / :func:`decode_estimates` map
    estimates to and from the frames of the shipped ``tireforce-out.dbc``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.errors import DataContractError, OutputExistsError, TireforceError
from tireforce.io.asc import read_asc_arrays
from tireforce.io.bitfields import decode_fields, fits_words, pack_fields
from tireforce.io.blf import read_blf_arrays
from tireforce.io.channels import ChannelMap, ChannelMapError, as_channel_map
from tireforce.io.dbc import DbcError, check_signals, dbc_warnings, load_dbc_file
from tireforce.io.mf4bus import read_mf4_bus_arrays
from tireforce.io.raster import (
    STALE_PERIODS,
    Series,
    SignalStream,
    assemble,
    column_series,
    find_gaps,
    median_period,
)

#: Suffixes of CAN logs (``.mf4``: MDF4 bus logging, needs asammdf too).
CAN_SUFFIXES = (".blf", ".asc", ".mf4")

#: Road-type codes of the ``TF_RoadType`` signal of ``tireforce-out.dbc``.
ROAD_TYPE_CODES: dict[str, int] = {
    "unknown": 0,
    "dry_asphalt": 1,
    "wet_asphalt": 2,
    "gravel": 3,
    "snow": 4,
    "ice": 5,
    "other": 254,
}
_CODE_TO_ROAD = {v: k for k, v in ROAD_TYPE_CODES.items()}
_RAW_SNA_ROAD = 255


class CanLogError(TireforceError, ValueError):
    """A CAN log or DBC cannot be read, or does not fit the channel map."""


def _require_can():
    try:
        import can
        import cantools
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise TireforceError(
            "reading CAN logs needs the [can] extra: pip install 'tireforce[can]' "
            f"(python-can and cantools): {exc}"
        ) from None
    return can, cantools


def shipped_dbc(name: str) -> Path:
    """Path of a DBC shipped in ``tireforce/io/data`` (``"paper-car"``, ``"tireforce-out"``)."""
    p = resources.files("tireforce.io") / "data" / f"{name}.dbc"
    if not p.is_file():
        raise CanLogError(f"no shipped DBC named {name!r}")
    return Path(str(p))


def load_dbc(dbc):
    """Load one or several DBC files into one cantools database, leniently.

    Production databases are loaded non-strict, with repairs and a :class:`DbcWarning`
    about every message whose signals overlap or do not fit (see
    :mod:`tireforce.io.dbc`); the signals a channel map uses are checked strictly when a
    log is read (:func:`resolve_map`).

    Parameters
    ----------
    dbc : str, Path, cantools Database or sequence of them
        A DBC file, the name of a shipped DBC (``"paper-car"``, ``"tireforce-out"``), or
        an already loaded database.

    Returns
    -------
    cantools.database.can.Database
    """
    _, cantools = _require_can()
    if isinstance(dbc, cantools.database.can.Database):
        return dbc
    items = [dbc] if isinstance(dbc, str | Path) else list(dbc)
    if not items:
        raise CanLogError("no DBC given")
    paths = []
    for item in items:
        p = Path(item)
        if not p.is_file() and not str(item).endswith(".dbc"):
            p = shipped_dbc(str(item))
        if not p.is_file():
            raise CanLogError(f"{item}: DBC file not found")
        paths.append(p)
    try:
        return load_dbc_file(paths)
    except DbcError as exc:
        raise CanLogError(str(exc)) from None


def _find_signal(db, src: str, column: str, by_signal: Mapping[str, list[Any]]):
    if "." in src:
        mname, sname = src.split(".", 1)
        try:
            m = db.get_message_by_name(mname)
        except KeyError:
            m = None
        if m is not None:
            sig = next((s for s in m.signals if s.name == sname), None)
            if sig is None:
                raise CanLogError(
                    f"column {column!r}: message {mname!r} has no signal {sname!r} "
                    f"(it has {', '.join(s.name for s in m.signals)})"
                )
            return m, sig
    msgs = by_signal.get(src, [])
    if not msgs:
        names = [m.name for m in db.messages]
        more = f", ... ({len(names)} messages)" if len(names) > 20 else ""
        raise CanLogError(
            f"column {column!r}: signal {src!r} is not in the DBC "
            f"(messages: {', '.join(names[:20])}{more})"
        )
    if len(msgs) > 1:
        raise CanLogError(
            f"column {column!r}: signal {src!r} is in several messages "
            f"({', '.join(m.name for m in msgs)}); write 'Message.{src}' in the map"
        )
    m = msgs[0]
    return m, next(s for s in m.signals if s.name == src)


def resolve_map(db, channels) -> tuple[ChannelMap, dict[str, tuple[Any, Any]]]:
    """Find the DBC message and signal of every source of a channel map, check them
    strictly and settle the units.

    A source is either ``"Message.Signal"`` or a signal name that occurs in exactly one
    message. The unit of each entry is checked against the DBC unit of its main source
    (:meth:`ChannelSpec.resolve_unit`), or taken from it when the map gives none.

    Returns
    -------
    (ChannelMap, dict)
        The map with every unit set, and source -> (cantools Message, cantools Signal).

    Raises
    ------
    CanLogError
        For a source that is not in the DBC, a signal name found in several messages, or
        a mapped signal whose layout is not decodable (overlap, outside the frame).
    """
    cmap = as_channel_map(channels)
    by_signal: dict[str, list[Any]] = {}
    for m in db.messages:
        for s in m.signals:
            by_signal.setdefault(s.name, []).append(m)
    sources: dict[str, tuple[Any, Any]] = {}
    used: list[tuple[str, Any, Any]] = []
    file_units: dict[str, str] = {}
    for spec in cmap:
        for src in spec.sources:
            if src not in sources:
                sources[src] = _find_signal(db, src, spec.column, by_signal)
            m, s = sources[src]
            used.append((spec.column, m, s))
            mux = s.multiplexer_signal
            while mux:
                ms = m.get_signal_by_name(mux)
                used.append((spec.column, m, ms))
                mux = ms.multiplexer_signal if ms.multiplexer_ids else None
        file_units[spec.column] = sources[spec.source][1].unit or ""
    try:
        check_signals(used)
        entries = {
            col: cmap[col].resolve_unit(file_units[col], f"column {col!r}") for col in cmap.columns
        }
    except (DbcError, ChannelMapError) as exc:
        raise CanLogError(str(exc)) from None
    return replace(cmap, entries=entries), sources


def resolve_signals(db, channels) -> dict[str, tuple[Any, Any]]:
    """Column -> (Message, Signal) of each entry's main source (see :func:`resolve_map`)."""
    cmap, sources = resolve_map(db, channels)
    return {spec.column: sources[spec.source] for spec in cmap}


def _fast_decodable(message, signals) -> bool:
    if message.is_multiplexed() or message.length > 8:
        return False
    return all(s.byte_order == "little_endian" and not s.is_float for s in signals)


class _Layout:
    """Bit layout of a little-endian, non-multiplexed message, for scalar decode/encode in
    plain Python integers (the live node's per-frame path; same numbers as
    :func:`decode_frames`)."""

    __slots__ = ("length", "signals")

    def __init__(self, message, signals) -> None:
        self.length = int(message.length)
        self.signals = tuple(
            (
                s.name,
                int(s.start),
                (1 << s.length) - 1,
                (1 << (s.length - 1)) if s.is_signed else 0,
                1 << s.length,
                float(s.scale),
                float(s.offset),
            )
            for s in signals
        )

    def decode_raw(self, data: bytes) -> dict[str, tuple[int, float]]:
        """Signal name -> (raw integer, physical value)."""
        word = int.from_bytes(bytes(data[: self.length]), "little")
        out = {}
        for name, start, mask, sign_bit, span, scale, offset in self.signals:
            raw = (word >> start) & mask
            if sign_bit and raw >= sign_bit:
                raw -= span
            out[name] = (raw, raw * scale + offset)
        return out

    def decode(self, data: bytes) -> dict[str, float]:
        """Signal name -> physical value."""
        return {k: v[1] for k, v in self.decode_raw(data).items()}

    def encode(self, raw: Mapping[str, int]) -> bytes:
        word = 0
        for name, start, mask, _, _, _, _ in self.signals:
            word |= (int(raw[name]) & mask) << start
        return word.to_bytes(self.length, "little")


def decode_frames(
    message, data: np.ndarray, signals: Sequence[Any]
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Decode many frames of one DBC message at once, each signal once.

    Vectorised with numpy for Intel and Motorola, signed, float and multiplexed signals
    of classic and FD frames (:func:`tireforce.io.bitfields.decode_fields`); cantools
    frame by frame only for fields wider than 57 bits that straddle 9 bytes.

    Parameters
    ----------
    message : cantools Message
    data : ndarray of uint8, shape (n, message.length)
    signals : sequence of cantools Signal

    Returns
    -------
    dict
        Signal name -> (raw, physical [DBC unit], present): ``present`` is False in
        frames of another multiplexer value (``physical`` NaN there).
    """
    data = np.asarray(data, dtype=np.uint8)
    unique = list({s.name: s for s in signals}.values())
    if fits_words(message, unique):
        return decode_fields(message, data, unique)
    cols = {s.name: ([], [], []) for s in unique}
    for row in data:
        try:
            raw = message.decode(bytes(row), decode_choices=False, scaling=False)
        except Exception:  # an unknown multiplexer value: nothing of it is present
            raw = {}
        for s in unique:
            here = s.name in raw
            r = raw.get(s.name, 0)
            cols[s.name][0].append(r)
            cols[s.name][1].append(
                float(r) * float(s.scale) + float(s.offset) if here else math.nan
            )
            cols[s.name][2].append(here)
    return {
        k: (
            np.asarray(r, dtype=object if any(abs(x) >= 2**63 for x in r) else np.int64),
            np.asarray(v, dtype=float),
            np.asarray(h, dtype=bool),
        )
        for k, (r, v, h) in cols.items()
    }


def decode_matrix(message, data: np.ndarray, signals: Sequence[Any]) -> dict[str, np.ndarray]:
    """Physical values of many frames of one message (NaN where a multiplexed signal is
    absent); see :func:`decode_frames`.

    Returns
    -------
    dict
        Signal name -> physical values [DBC unit], enums as their integer values.
    """
    data = np.asarray(data, dtype=np.uint8)
    if data.shape[0] == 0:
        return {s.name: np.empty(0) for s in signals}
    return {k: v[1] for k, v in decode_frames(message, data, signals).items()}


class FrameSorter:
    """Sort CAN frames into mapped, unused, unknown and faulty ones, and count them.

    Shared by the log reader and the live node so that both treat frames the same way.

    Parameters
    ----------
    db : cantools Database
        The sensor DBC.
    sources : mapping
        Source name -> (Message, Signal), from :func:`resolve_map`.
    """

    def __init__(self, db, sources: Mapping[str, tuple[Any, Any]]) -> None:
        self.db = db
        self.sources = dict(sources)
        self.mapped: dict[tuple[int, bool], Any] = {}
        self.signals_of: dict[str, list[Any]] = {}
        for m, s in self.sources.values():
            self.mapped[(m.frame_id, bool(m.is_extended_frame))] = m
            sigs = self.signals_of.setdefault(m.name, [])
            if all(x.name != s.name for x in sigs):
                sigs.append(s)
        self.known = {(m.frame_id, bool(m.is_extended_frame)): m for m in db.messages}
        self._layouts = {
            name: _Layout(self.mapped_by_name(name), sigs)
            for name, sigs in self.signals_of.items()
            if _fast_decodable(self.mapped_by_name(name), sigs)
        }
        self.frames = 0
        self.unknown: dict[str, int] = {}
        self.unused: dict[str, int] = {}
        self.decode_errors: dict[str, int] = {}
        self.error_frames = 0
        self.remote_frames = 0

    def mapped_by_name(self, name: str):
        """The mapped DBC message called ``name``."""
        return next(m for m in self.mapped.values() if m.name == name)

    def classify(self, msg) -> Any | None:
        """Count ``msg`` and return its DBC message when it carries mapped signals and is
        long enough to decode; ``None`` otherwise."""
        self.frames += 1
        if msg.is_error_frame:
            self.error_frames += 1
            return None
        if msg.is_remote_frame:
            self.remote_frames += 1
            return None
        key = (int(msg.arbitration_id), bool(msg.is_extended_id))
        m = self.mapped.get(key)
        if m is None:
            k = self.known.get(key)
            if k is not None:
                self.unused[k.name] = self.unused.get(k.name, 0) + 1
            else:
                name = f"0x{key[0]:X}" + ("x" if key[1] else "")
                self.unknown[name] = self.unknown.get(name, 0) + 1
            return None
        if len(msg.data) < m.length:
            self.decode_errors[m.name] = self.decode_errors.get(m.name, 0) + 1
            return None
        return m

    def decode_one(self, message, data: bytes) -> dict[str, tuple[float, float]]:
        """Decode one frame of a mapped message: ``"Message.Signal"`` -> (raw, physical
        [DBC unit]) of each mapped signal the frame carries."""
        layout = self._layouts.get(message.name)
        if layout is not None:
            values = layout.decode_raw(data)
            return {f"{message.name}.{k}": v for k, v in values.items()}
        row = np.frombuffer(bytes(data[: message.length]), dtype=np.uint8)[None, :]
        fields = decode_frames(message, row, self.signals_of[message.name])
        return {
            f"{message.name}.{k}": (raw[0], float(phys[0]))
            for k, (raw, phys, here) in fields.items()
            if here[0]
        }

    def counts(self) -> dict[str, Any]:
        """The frame counters as a JSON-friendly dict."""
        return {
            "frames": self.frames,
            "unknown_frames": dict(sorted(self.unknown.items())),
            "unknown_total": int(sum(self.unknown.values())),
            "unused_frames": dict(sorted(self.unused.items())),
            "decode_errors": dict(sorted(self.decode_errors.items())),
            "decode_errors_total": int(sum(self.decode_errors.values())),
            "error_frames": self.error_frames,
            "remote_frames": self.remote_frames,
        }


def source_key(sources: Mapping[str, tuple[Any, Any]], src: str) -> str:
    """The ``"Message.Signal"`` name of a map source."""
    m, s = sources[src]
    return f"{m.name}.{s.name}"


def message_period(message, times: np.ndarray | None = None) -> float:
    """Nominal period of a message: the DBC ``GenMsgCycleTime`` when set, else the median
    step of its time stamps [s]."""
    if message.cycle_time:
        return float(message.cycle_time) / 1000.0
    if times is not None:
        return median_period(times)
    return float("nan")


def signal_period(message, signal) -> float:
    """Nominal period of a signal [s]: its message's cycle time, times the number of
    multiplexer values the message cycles through for a multiplexed signal (NaN when the
    DBC gives no cycle time)."""
    p = message_period(message)
    if signal.multiplexer_ids and math.isfinite(p):
        ids = {
            i
            for s in message.signals
            if s.multiplexer_signal == signal.multiplexer_signal
            for i in (s.multiplexer_ids or ())
        }
        p *= max(len(ids), 1)
    return p


def _open_log(path: Path):
    can, _ = _require_can()
    kwargs = {"relative_timestamp": False} if path.suffix.lower() == ".asc" else {}
    try:
        return can.LogReader(str(path), **kwargs)  # absolute times: start_time is real
    except Exception as exc:
        raise CanLogError(f"{path}: not a readable CAN log ({exc})") from None


def _sort_frames(path: Path, sorter: FrameSorter, bus_channel, progress):
    """Read a log through python-can: first time stamp, message name -> (absolute times,
    payloads) of the mapped frames, and the number of mapped frames."""
    stamps: dict[str, list[float]] = {m.name: [] for m in sorter.mapped.values()}
    payloads: dict[str, list[bytes]] = {m.name: [] for m in sorter.mapped.values()}
    t_first = None
    size = path.stat().st_size
    reader = _open_log(path)
    # per mapped id: the stamp and payload lists, so that a well-formed mapped frame costs
    # one dict lookup (python-can's parsing is the bound: ~1.5e5 frames/s for BLF)
    fast = {
        key: (m, m.length, stamps[m.name].append, payloads[m.name].append)
        for key, m in sorter.mapped.items()
    }
    n_fast = 0
    try:
        for msg in reader:
            if bus_channel is not None and msg.channel is not None and msg.channel != bus_channel:
                continue
            if t_first is None:
                t_first = float(msg.timestamp)
            hit = fast.get((msg.arbitration_id, msg.is_extended_id))
            data = msg.data
            if (
                hit is not None
                and len(data) >= hit[1]
                and not msg.is_error_frame
                and not msg.is_remote_frame
            ):
                n_fast += 1
                hit[2](msg.timestamp)
                hit[3](bytes(data) if len(data) == hit[1] else bytes(data[: hit[1]]))
            else:
                sorter.classify(msg)
            if progress is not None and (n_fast + sorter.frames) % 50_000 == 0:
                progress(n_fast + sorter.frames, max(n_fast + sorter.frames, size // 30))
    except CanLogError:
        raise
    except Exception as exc:
        raise CanLogError(f"{path}: failed after {sorter.frames} frames ({exc})") from None
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            stop()
    by_name = {}
    for m in sorter.mapped.values():
        data = (
            np.frombuffer(b"".join(payloads[m.name]), dtype=np.uint8).reshape(-1, m.length)
            if payloads[m.name]
            else np.zeros((0, m.length), dtype=np.uint8)
        )
        by_name[m.name] = (np.asarray(stamps[m.name], dtype=float), data)
    return t_first, by_name, n_fast


#: the numpy frame readers by suffix (python-can reads what they return None for)
FRAME_READERS: dict[str, tuple[Callable[[Path], Any], str]] = {
    ".blf": (read_blf_arrays, "numpy (tireforce.io.blf)"),
    ".asc": (read_asc_arrays, "numpy (tireforce.io.asc)"),
    ".mf4": (read_mf4_bus_arrays, "numpy (tireforce.io.mf4bus)"),
}


def read_frame_arrays(path: Path):
    """The frames of a log as :class:`~tireforce.io.frames.FrameArrays` and the reader's
    name, or ``(None, "python-can")`` when only python-can reads the file."""
    fn, name = FRAME_READERS.get(path.suffix.lower(), (None, "python-can"))
    arrays = fn(path) if fn is not None else None
    return arrays, (name if arrays is not None else "python-can")


def _sort_arrays(sorter: FrameSorter, fa, bus_channel):
    """:func:`_sort_frames` on the frame arrays of :func:`tireforce.io.blf.read_blf_arrays`,
    with the same counters as :meth:`FrameSorter.classify`."""
    keep = np.ones(fa.t.size, dtype=bool)
    if bus_channel is not None:
        keep = fa.channel == int(bus_channel)
    t, ids, ext = fa.t[keep], fa.arbitration_id[keep], fa.extended[keep]
    remote, length, data = fa.remote[keep], fa.length[keep], fa.data[keep]
    error = fa.error_mask()[keep]
    sorter.frames += int(t.size)
    sorter.error_frames += int(error.sum())
    remote = remote & ~error  # as FrameSorter.classify: an error frame is counted as such
    sorter.remote_frames += int(remote.sum())
    key = ids * 2 + ext
    taken = remote | error
    by_name = {}
    for (fid, is_ext), m in sorter.mapped.items():
        sel = (key == fid * 2 + int(is_ext)) & ~taken
        short = sel & (length < m.length)
        if short.any():
            sorter.decode_errors[m.name] = sorter.decode_errors.get(m.name, 0) + int(short.sum())
        ok = sel & ~short
        by_name[m.name] = (t[ok], np.ascontiguousarray(data[ok, : m.length]))
        taken |= sel
    rest, counts = np.unique(key[~taken], return_counts=True)
    for k, c in zip(rest.tolist(), counts.tolist(), strict=True):
        fid, is_ext = k // 2, bool(k % 2)
        known = sorter.known.get((fid, is_ext))
        if known is not None:
            sorter.unused[known.name] = sorter.unused.get(known.name, 0) + c
        else:
            name = f"0x{fid:X}" + ("x" if is_ext else "")
            sorter.unknown[name] = sorter.unknown.get(name, 0) + c
    return (float(t[0]) if t.size else None), by_name


def read_can_log(
    path: str | Path,
    dbc,
    channels,
    *,
    raster: float | None = None,
    resample: str | None = None,
    max_age: float | None = None,
    vehicle=None,
    bus_channel: int | str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a BLF/ASC/MF4 CAN log, decode it through a DBC and assemble contract samples.

    Parameters
    ----------
    path : str or Path
        ``.blf``, ``.asc`` or ``.mf4`` (bus logging) log.
    dbc : path, name or cantools Database
        The sensor DBC (see :func:`load_dbc`).
    channels : ChannelMap or path
        Channel map from DBC signals to contract columns.
    raster : float, optional
        Output step [s]. Default: the map's ``raster``, else the cycle time of the
        message that carries ``omega_fl`` (DBC ``GenMsgCycleTime``, else its median step).
    resample : {"hold", "linear"}, optional
        Default the map's ``resample``, else ``"hold"`` (causal).
    max_age : float, optional
        Stale limit for every column [s]; entries' and the map's ``max_age`` take
        precedence; default 3 message periods.
    vehicle : VehicleParams, optional
        Supplies the wheel radius for wheel speeds mapped from km/h or m/s.
    bus_channel : int or str, optional
        Keep only frames of this bus channel of the log.
    progress : callable, optional
        ``progress(frames_done, frames_total_estimate)``.

    Returns
    -------
    data : DataFrame
        ``t`` [s since the first frame], the mapped contract columns in SI units (NaN
        where stale) and ``age_<column>`` [s].
    metadata : dict
        ``source``, ``format``, ``start_time`` (UTC ISO), ``raster_s``, ``resample``,
        ``can`` (frame counters, per-message frames, periods and gaps) and ``channels``
        (per-column stats: samples, stale rows, worst age, gaps).
    """
    path = Path(path)
    if not path.is_file():
        raise CanLogError(f"{path}: no such file")
    db = load_dbc(dbc)
    cmap, sources = resolve_map(db, channels)
    wheel_radius = getattr(vehicle, "wheel_radius", None)
    cmap.check_wheel_radius(wheel_radius)
    sorter = FrameSorter(db, sources)
    arrays, reader = read_frame_arrays(path)
    if arrays is not None:
        t_first, by_name = _sort_arrays(sorter, arrays, bus_channel)
        n_fast = 0
    else:
        t_first, by_name, n_fast = _sort_frames(path, sorter, bus_channel, progress)
    sorter.frames += n_fast
    if t_first is None:
        raise CanLogError(f"{path}: the log holds no frame")
    decoded: dict[str, SignalStream] = {}
    per_message: dict[str, dict[str, Any]] = {}
    for m in sorter.mapped.values():
        t_abs, data = by_name[m.name]
        t = t_abs - t_first
        period = message_period(m, t)
        per_message[m.name] = {
            "frame_id": f"0x{m.frame_id:X}",
            "frames": int(t.size),
            "period_s": period,
            "gaps": find_gaps(t, period),
        }
        if t.size == 0:
            fields = {
                s.name: (np.empty(0), np.empty(0), np.empty(0, bool))
                for s in sorter.signals_of[m.name]
            }
        else:
            fields = decode_frames(m, data, sorter.signals_of[m.name])
        for name, (raw, phys, here) in fields.items():
            sig = m.get_signal_by_name(name)
            own = median_period(t[here]) if sig.multiplexer_ids else period
            key = f"{m.name}.{name}"
            nominal = signal_period(m, sig)
            limit = STALE_PERIODS * nominal if math.isfinite(nominal) else math.inf
            decoded[key] = SignalStream(t[here], raw[here], phys[here], own, key, limit)
    streams = {src: decoded[source_key(sources, src)] for src in sources}
    series = column_series(cmap, streams, wheel_radius)
    raster = _choose_raster(raster, cmap, series)
    method = resample or cmap.resample or "hold"
    ages = _stale_limits(cmap, series, max_age)
    required = [c for c in cmap.columns if c in _required()]
    df, stats = assemble(
        series, raster=raster, required=required, method=method, max_age=ages, source=str(path)
    )
    if progress is not None:
        progress(sorter.frames, sorter.frames)
    meta = {
        "source": str(path),
        "format": path.suffix.lower().lstrip("."),
        "start_time": datetime.fromtimestamp(t_first, tz=UTC).isoformat(),
        "raster_s": raster,
        "resample": method,
        "channel_map": cmap.path,
        "original_names": {c: stats[c]["source"] for c in stats},
        "units": {c: cmap[c].unit for c in cmap.columns},
        "can": {
            **sorter.counts(),
            "reader": reader,
            "messages": per_message,
        },
        "dbc_warnings": dbc_warnings(db),
        "channels": stats,
    }
    return df, meta


def _required() -> tuple[str, ...]:
    from tireforce.io.channels import REQUIRED_COLUMNS

    return REQUIRED_COLUMNS


def _choose_raster(raster, cmap: ChannelMap, series: Mapping[str, Series]) -> float:
    if raster is not None:
        r = float(raster)
    elif cmap.raster is not None:
        r = cmap.raster
    elif "omega_fl" in series:
        r = round(series["omega_fl"].period, 6)  # DBC cycle time, else median step
    else:
        r = float("nan")
    if not (math.isfinite(r) and r > 0):
        raise DataContractError(
            "cannot choose a raster: give raster= (or raster in [map]); the wheel-speed "
            "channel has no period"
        )
    return r


def _stale_limits(cmap: ChannelMap, series: Mapping[str, Series], max_age) -> dict[str, float]:
    from tireforce.io.raster import STALE_PERIODS

    out: dict[str, float] = {}
    for col, s in series.items():
        spec = cmap[col]
        if spec.max_age is not None:
            out[col] = spec.max_age
        elif cmap.max_age is not None:
            out[col] = cmap.max_age
        elif max_age is not None:
            out[col] = float(max_age)
        else:
            out[col] = STALE_PERIODS * s.period
    return out


# --------------------------------------------------------------------------- writing


def encode_samples(
    df: pd.DataFrame,
    dbc,
    channels,
    *,
    vehicle=None,
    t_origin: float = 0.0,
    offsets: Mapping[str, float] | None = None,
    bus_channel: int = 0,
    extra: Mapping[str, Any] | None = None,
    cycle_times: bool = False,
) -> list:
    """Encode contract samples into sensor frames through a DBC and a channel map.

    One frame per DBC message that carries a mapped column, per row (``cycle_times``:
    per DBC ``GenMsgCycleTime``). A row whose mapped value is NaN drops that frame (as a
    lost frame on the bus). Combined entries are split into their signals: magnitude and
    sign bit, coarse and fine part (the coarse part rounded down to its DBC step); the
    inputs of expression entries and any other signal value (quality bits, sentinels) are
    given in ``extra`` (NaN there keeps the mapped value). Quality signals are sent as
    their first valid value unless ``extra`` says otherwise. Other DBC signals are encoded as 0 (clipped into their range). A multiplexed
    message cycles through the multiplexer values of its mapped signals, one per frame.
    Values outside a signal's DBC range are an error naming the signal.

    Parameters
    ----------
    df : DataFrame
        Contract data with ``t`` [s] in SI units.
    dbc : path, name or cantools Database
        The sensor DBC.
    channels : ChannelMap or path
        The channel map (inverted here).
    vehicle : VehicleParams, optional
        Wheel radius for speed-unit wheel speeds.
    t_origin : float, optional
        Added to ``t`` for the frame time stamps [s] (e.g. a POSIX time).
    offsets : mapping, optional
        Message name -> extra delay within the cycle [s].
    bus_channel : int, optional
        Channel number written into the frames.
    extra : mapping, optional
        ``"Message.Signal"`` -> physical values (one per row, or a scalar) [DBC unit].
    cycle_times : bool, optional
        Send each message at its DBC cycle time (the first row of each cycle) instead
        of every row.

    Returns
    -------
    list of can.Message
        Sorted by time stamp.
    """
    can, _ = _require_can()
    db = load_dbc(dbc)
    cmap, sources = resolve_map(db, as_channel_map(channels, require_sensors=False))
    wheel_radius = cmap._fallback_radius(getattr(vehicle, "wheel_radius", None))
    t = df["t"].to_numpy(dtype=float)
    n = t.size
    phys: dict[str, dict[str, np.ndarray]] = {}
    forced: dict[str, dict[str, np.ndarray]] = {}
    messages: dict[str, Any] = {}
    shared: dict[str, list[np.ndarray]] = {}

    def put(src_key: str, values, force: bool = False) -> None:
        mname, sname = src_key.split(".", 1)
        messages[mname] = db.get_message_by_name(mname)
        v = np.broadcast_to(np.asarray(values, dtype=float), (n,)).copy()
        if force:  # extra: NaN keeps the mapped value; given values skip the range check
            old = phys.get(mname, {}).get(sname, np.full(n, np.nan))
            forced.setdefault(mname, {})[sname] = np.isfinite(v)
            v = np.where(np.isfinite(v), v, old)
        phys.setdefault(mname, {})[sname] = v

    for spec in cmap:
        if spec.column not in df.columns:
            continue
        v = spec.from_si(df[spec.column].to_numpy(dtype=float), wheel_radius)
        keys = {k: source_key(sources, src) for k, src in spec.inputs.items()}
        if spec.shared:  # one source for several columns: their mean (one steering angle)
            shared.setdefault(spec.source, []).append(v)
            v = np.mean(shared[spec.source], axis=0)
        if spec.form == "plain":
            put(keys["value"], v)
        elif spec.form == "sign":
            other = 0.0 if spec.sign_negative != 0 else 1.0
            put(keys["value"], np.abs(v))
            put(keys["sign"], np.where(v < 0, spec.sign_negative, other))
        elif spec.form == "fine":
            coarse_sig = sources[spec.inputs["coarse"]][1]
            fine_sig = sources[spec.inputs["fine"]][1]
            step, fstep = abs(float(coarse_sig.scale)), abs(float(fine_sig.scale))
            q = np.round(v / fstep) * fstep  # the resolution of coarse + fine
            signed_fine = fine_sig.minimum is not None and fine_sig.minimum < 0
            k = np.floor(q / step + (0.5 if signed_fine else 0.0) + 1e-9)
            put(keys["coarse"], k * step)
            put(keys["fine"], np.round((q - k * step) / fstep) * fstep)
        elif not all(key in (extra or {}) for key in keys.values()):
            raise CanLogError(
                f"column {spec.column!r}: an expression entry cannot be inverted; give its "
                f"inputs ({', '.join(keys.values())}) in extra="
            )
        for src, valid, _ in spec.quality:  # "valid" unless extra says otherwise
            put(source_key(sources, src), valid[0] if valid else 0.0)
    for key, values in (extra or {}).items():
        put(key if "." in key else source_key(sources, key), values, force=True)
    offsets = dict(offsets or {})
    frames: list[tuple[float, int, Any]] = []
    for order, (name, sig_phys) in enumerate(phys.items()):
        m = messages[name]
        rows = np.arange(n)
        if cycle_times and m.cycle_time:
            slot = np.floor((t - t[0]) / (m.cycle_time / 1000.0) + 1e-6)
            rows = rows[np.r_[True, np.diff(slot) > 0]] if n else rows
        present = _mux_rows(m, sig_phys, rows)
        unchecked = {k: v[rows] for k, v in forced.get(name, {}).items()}
        raw, ok = _to_raw(m, {k: v[rows] for k, v in sig_phys.items()}, present, unchecked)
        payload = _pack(m, raw, present)
        dt = float(offsets.get(name, 0.0))
        for j in np.flatnonzero(ok):
            ts = t_origin + t[rows[j]] + dt
            frames.append(
                (
                    ts,
                    order,
                    can.Message(
                        timestamp=ts,
                        arbitration_id=m.frame_id,
                        is_extended_id=bool(m.is_extended_frame),
                        is_fd=m.length > 8,
                        data=payload[j].tobytes(),
                        channel=bus_channel,
                    ),
                )
            )
    frames.sort(key=lambda f: (f[0], f[1]))
    return [f[2] for f in frames]


def _mux_rows(message, phys: Mapping[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
    """Which frames carry which signal: a multiplexed message cycles through the
    multiplexer values of its given signals (one value per frame); the multiplexer signal
    itself is set accordingly in ``phys``."""
    k = rows.size
    present = {s.name: np.ones(k, dtype=bool) for s in message.signals}
    muxed = [s for s in message.signals if s.multiplexer_ids]
    if not muxed:
        return present
    mux_names = {s.multiplexer_signal for s in muxed}
    if len(mux_names) > 1 or any(message.get_signal_by_name(x).multiplexer_ids for x in mux_names):
        raise CanLogError(f"message {message.name}: nested multiplexing is not encoded")
    mux = message.get_signal_by_name(mux_names.pop())
    values = sorted({s.multiplexer_ids[0] for s in muxed if s.name in phys}) or [
        muxed[0].multiplexer_ids[0]
    ]
    branch = np.asarray(values)[np.arange(k) % len(values)]
    full = np.zeros(len(next(iter(phys.values()))))
    full[rows] = branch * float(mux.scale) + float(mux.offset)
    phys[mux.name] = full
    for s in muxed:
        present[s.name] = np.isin(branch, s.multiplexer_ids)
    return present


def _to_raw(
    message,
    phys: Mapping[str, np.ndarray],
    present: Mapping[str, np.ndarray],
    unchecked: Mapping[str, np.ndarray] | None = None,
):
    """Physical values -> raw integers per signal, checking the DBC ranges; and the frames
    whose given signals are all finite."""
    raw = {}
    n = len(next(iter(present.values()))) if present else 0
    ok = np.ones(n, dtype=bool)
    for s in message.signals:
        here = present[s.name]
        if s.name in phys:
            v = np.asarray(phys[s.name], dtype=float)
            ok &= np.isfinite(v) | ~here
        else:
            lo = s.minimum if s.minimum is not None else 0
            hi = s.maximum if s.maximum is not None else 0
            v = np.full(n, float(min(max(0, lo), hi) if lo <= hi else 0))
        finite = np.isfinite(v) & here
        if unchecked and s.name in unchecked:
            finite = finite & ~unchecked[s.name]
        lo, hi = s.minimum, s.maximum
        eps = 0.5 * abs(float(s.scale))
        if lo is not None and np.any(v[finite] < lo - eps):
            raise CanLogError(
                f"signal {message.name}.{s.name}: value {v[finite].min():.6g} below the DBC "
                f"minimum {lo}"
            )
        if hi is not None and np.any(v[finite] > hi + eps):
            raise CanLogError(
                f"signal {message.name}.{s.name}: value {v[finite].max():.6g} above the DBC "
                f"maximum {hi}"
            )
        x = np.where(np.isfinite(v) & here, v, 0.0)
        if s.is_float:
            raw[s.name] = (x - float(s.offset)) / float(s.scale)
            continue
        r = np.round((x - float(s.offset)) / float(s.scale))
        lo_raw = -(1 << (s.length - 1)) if s.is_signed else 0
        hi_raw = (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1
        raw[s.name] = np.clip(r, lo_raw, hi_raw).astype(np.int64)
    return raw, ok


def _pack(message, raw: Mapping[str, np.ndarray], present=None) -> np.ndarray:
    """Raw integers -> payload bytes, shape (n, length)."""
    n = len(next(iter(raw.values())))
    if fits_words(message, message.signals):
        return pack_fields(message, raw, present)
    rows = []
    for i in range(n):
        sel = {k: v[i] for k, v in raw.items() if present is None or present[k][i]}
        sel = {k: (float(v) if isinstance(v, float) else int(v)) for k, v in sel.items()}
        rows.append(np.frombuffer(message.encode(sel, scaling=False, strict=False), dtype=np.uint8))
    return np.stack(rows) if rows else np.zeros((0, message.length), dtype=np.uint8)


def write_can_log(messages: Iterable, path: str | Path, *, force: bool = False) -> Path:
    """Write CAN frames to a log file whose format follows the suffix (``.blf``, ``.asc``,
    ``.mf4`` bus logging).

    Parameters
    ----------
    messages : iterable of can.Message
        Frames in time order.
    path : str or Path
        Output file; parent folders are created.
    force : bool, optional
        Overwrite an existing file.

    Returns
    -------
    Path
    """
    can, _ = _require_can()
    path = Path(path)
    if path.suffix.lower() not in CAN_SUFFIXES:
        raise CanLogError(f"{path}: write CAN logs as .blf, .asc or .mf4")
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; use --force (force=True) to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    with can.Logger(str(path)) as writer:
        for msg in messages:
            writer.on_message_received(msg)
    return path


# --------------------------------------------------------------------------- estimates

_FORCE_SIGNALS = {
    f"{d}_{w}": (f"TF_{d.capitalize()}", f"TF_{d.capitalize()}_{w.upper()}")
    for d in ("fx", "fy", "fz")
    for w in WHEELS
}


def _sna(signal) -> int:
    """Raw 'signal not available' value: all ones unsigned, most negative signed."""
    return -(1 << (signal.length - 1)) if signal.is_signed else (1 << signal.length) - 1


def estimate_signals(row: Mapping[str, Any], cycle: int = 0) -> dict[str, dict[str, float]]:
    """Physical signal values of the ``tireforce-out.dbc`` frames for one estimate row.

    Parameters
    ----------
    row : mapping
        An estimate row (:meth:`tireforce.types.Estimate.to_row` or a DataFrame row): ``t``,
        ``mu``, ``mu_sigma``, ``road_type``, ``fx_*``, ``fy_*``, ``fz_*``, ``ltr``, ``flags``,
        ``valid``, ``rollover``, ``mu_observable``.
    cycle : int, optional
        Cycle counter (taken modulo 2**16).

    Returns
    -------
    dict
        Message name -> signal name -> physical value (NaN for "not available").
    """

    def num(key: str, default: float = math.nan) -> float:
        v = row.get(key, default)
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan

    road = row.get("road_type", "unknown")
    road_code = ROAD_TYPE_CODES.get(str(road), ROAD_TYPE_CODES["other"])
    flags = int(num("flags", 0.0)) if math.isfinite(num("flags", 0.0)) else 0
    out = {
        "TF_Status": {
            "TF_Mu": num("mu"),
            "TF_MuSigma": num("mu_sigma"),
            "TF_Ltr": num("ltr"),
            "TF_RoadType": float(road_code),
            "TF_Flags": float(flags & 0xFF),
        },
        "TF_Fx": {},
        "TF_Fy": {},
        "TF_Fz": {},
        "TF_Info": {
            "TF_Cycle": float(int(cycle) % (1 << 16)),
            "TF_Time": num("t"),
            "TF_Valid": float(bool(row.get("valid", True))),
            "TF_Rollover": float(bool(row.get("rollover", False))),
            "TF_MuObservable": float(bool(row.get("mu_observable", True))),
        },
    }
    for col, (msg, sig) in _FORCE_SIGNALS.items():
        out[msg][sig] = num(col)
    return out


def encode_estimate(estimate, db, *, cycle: int = 0, timestamp: float | None = None) -> list:
    """Encode one estimate as the five frames of ``tireforce-out.dbc``.

    Values outside a signal's range are clipped to it (and stay recognisable as the range
    limit); NaN is sent as the SNA raw value.

    Parameters
    ----------
    estimate : Estimate or mapping
        A :class:`tireforce.types.Estimate` or an estimate row.
    db : cantools Database
        ``load_dbc("tireforce-out")``.
    cycle : int, optional
        Cycle counter.
    timestamp : float, optional
        Frame time stamp [s]; default now.

    Returns
    -------
    list of can.Message
    """
    can, _ = _require_can()
    row = estimate.to_row() if hasattr(estimate, "to_row") else estimate
    values = estimate_signals(row, cycle)
    cache = _out_layouts(db)
    out = []
    for name, sigs in values.items():
        m, layout = cache[name]
        raw = {}
        for s in m.signals:
            v = sigs.get(s.name, math.nan)
            if not math.isfinite(v):
                raw[s.name] = _sna(s)
                continue
            lo = s.minimum if s.minimum is not None else -math.inf
            hi = s.maximum if s.maximum is not None else math.inf
            v = min(max(v, lo), hi)
            raw[s.name] = round((v - float(s.offset)) / float(s.scale))
        if layout is not None:
            data = layout.encode(raw)
        else:
            data = _pack(m, {k: np.array([v]) for k, v in raw.items()})[0].tobytes()
        out.append(
            can.Message(
                timestamp=timestamp if timestamp is not None else 0.0,
                arbitration_id=m.frame_id,
                is_extended_id=bool(m.is_extended_frame),
                data=data,
            )
        )
    return out


_OUT_CACHE: dict[int, tuple[Any, dict[str, tuple[Any, _Layout | None]]]] = {}


def _out_layouts(db) -> dict[str, tuple[Any, _Layout | None]]:
    """Message and scalar layout of each estimate frame, cached per database object."""
    hit = _OUT_CACHE.get(id(db))
    if hit is not None and hit[0] is db:
        return hit[1]
    layouts = {
        m.name: (m, _Layout(m, m.signals) if _fast_decodable(m, m.signals) else None)
        for m in db.messages
    }
    _OUT_CACHE[id(db)] = (db, layouts)
    return layouts


def decode_estimates(messages: Iterable, db) -> pd.DataFrame:
    """Decode ``tireforce-out.dbc`` frames back into estimate rows.

    Frames are grouped by their ``TF_Info`` cycle: a row is complete when all five frames
    of a cycle were seen (the ``TF_Info`` frame is sent last). SNA raw values become NaN.

    Returns
    -------
    DataFrame
        ``cycle``, ``t``, ``mu``, ``mu_sigma``, ``road_type``, the twelve forces, ``ltr``,
        ``flags``, ``valid``, ``rollover``, ``mu_observable``; one row per complete cycle.
    """
    ids = {m.frame_id: m for m in db.messages}
    pending: dict[str, dict[str, float]] = {}
    rows = []
    for msg in messages:
        m = ids.get(msg.arbitration_id)
        if m is None or len(msg.data) < m.length:
            continue
        raw = m.decode(bytes(msg.data), scaling=False, decode_choices=False)
        phys = {}
        for s in m.signals:
            r = raw[s.name]
            phys[s.name] = math.nan if r == _sna(s) else float(r) * float(s.scale) + float(s.offset)
        pending[m.name] = phys
        if m.name == "TF_Info":
            if all(k in pending for k in ("TF_Status", "TF_Fx", "TF_Fy", "TF_Fz")):
                st = pending["TF_Status"]
                code = raw_code = st["TF_RoadType"]
                road = (
                    "SNA"
                    if not math.isfinite(raw_code)
                    else _CODE_TO_ROAD.get(int(code), f"code_{int(code)}")
                )
                row = {
                    "cycle": int(phys["TF_Cycle"]),
                    "t": phys["TF_Time"],
                    "mu": st["TF_Mu"],
                    "mu_sigma": st["TF_MuSigma"],
                    "road_type": road,
                }
                for col, (mname, sig) in _FORCE_SIGNALS.items():
                    row[col] = pending[mname][sig]
                row["ltr"] = st["TF_Ltr"]
                row["flags"] = int(st["TF_Flags"])
                row["valid"] = bool(phys["TF_Valid"])
                row["rollover"] = bool(phys["TF_Rollover"])
                row["mu_observable"] = bool(phys["TF_MuObservable"])
                rows.append(row)
            pending = {}
    cols = (
        ["cycle", "t", "mu", "mu_sigma", "road_type"]
        + list(FORCE_COLUMNS["fx"] + FORCE_COLUMNS["fy"] + FORCE_COLUMNS["fz"])
        + ["ltr", "flags", "valid", "rollover", "mu_observable"]
    )
    return pd.DataFrame(rows, columns=cols)


def quantize_estimates(df: pd.DataFrame, db) -> pd.DataFrame:
    """Round an estimate table to the resolution of ``tireforce-out.dbc`` (as it would come
    back from the bus), for comparing live frames with offline estimates."""
    frames = []
    for k, row in enumerate(df.to_dict("records")):
        frames.extend(encode_estimate(row, db, cycle=k))
    return decode_estimates(frames, db)


__all__ = [
    "CAN_SUFFIXES",
    "ROAD_TYPE_CODES",
    "CanLogError",
    "ChannelMapError",
    "FrameSorter",
    "decode_estimates",
    "decode_frames",
    "decode_matrix",
    "encode_estimate",
    "encode_samples",
    "estimate_signals",
    "load_dbc",
    "message_period",
    "quantize_estimates",
    "read_can_log",
    "resolve_map",
    "resolve_signals",
    "signal_period",
    "shipped_dbc",
    "write_can_log",
]
