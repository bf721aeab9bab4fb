"""Loading production DBC files: lenient on the whole database, strict on the mapped signals.

Real databases are not clean: messages nobody uses carry overlapping signals or signals
that do not fit the frame, comments lack their object type or their ``;``, 29-bit ids are
written without the extended-frame bit, ``VAL_`` tables name signals that do not exist,
and names start with a digit. cantools rejects a whole file for any one of them. This
module

1. repairs the text where the intent is unambiguous (each repair is one warning line):
   a standard id wider than 11 bits becomes an extended id (bit 31 set in every
   statement that names it); a comment without object type (``CM_ 145 "..."``) is
   dropped; a general comment missing its ``;`` gets one; a name that starts with a
   digit gets a leading ``_`` (``2017_5`` -> ``_2017_5``); a statement cantools still
   cannot parse is dropped (a ``BO_`` with its ``SG_`` lines), and ``VAL_`` /
   ``SIG_VALTYPE_`` entries of unknown signals are dropped;
2. loads non-strict (``cantools.database.load_string(text, strict=False)``) and lists
   every message whose signals overlap or do not fit (:func:`layout_problems`);
3. checks the mapped signals strictly (:func:`check_signals`): a mapped signal that
   overlaps another signal of its message (that can be sent in the same frame) or does
   not fit its frame, or whose DBC range is inverted, is a :class:`DbcError` naming
   both signals.

The warnings are issued as :class:`DbcWarning` and kept in :func:`dbc_warnings` (the
readers copy them into their metadata).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from tireforce.errors import TireforceError

#: At most this many statements are dropped from one file before giving up.
MAX_DROPPED = 200


class DbcError(TireforceError, ValueError):
    """A DBC cannot be read, or a mapped signal is not decodable as written."""


class DbcWarning(UserWarning):
    """A DBC was repaired or holds layout problems in messages the map does not use."""


_WARNINGS: dict[int, tuple[Any, list[str]]] = {}


def dbc_warnings(db) -> list[str]:
    """The repair and layout warnings of a database loaded by :func:`load_dbc_file`."""
    hit = _WARNINGS.get(id(db))
    return list(hit[1]) if hit is not None and hit[0] is db else []


# --------------------------------------------------------------------------- repairs

_ID_STATEMENT = re.compile(
    r"^(?P<head>\s*(?:BO_|BO_TX_BU_|VAL_|SIG_VALTYPE_|SG_MUL_VAL_|CM_\s+(?:BO_|SG_)|"
    r'BA_\s+"[^"]*"\s+(?:BO_|SG_)|BA_REL_\s+"[^"]*"\s+\w+\s+\w+\s+SG_))\s+(?P<id>\d+)\b',
)
_BO = re.compile(r"^\s*BO_\s+(\d+)\s+(\w+)\s*:")
_DIGIT_NAME = re.compile(r"^(\s*(?:BO_\s+\d+|SG_)\s+)(\d\w*)(?=\s*[:\s])")
_SYNTAX_LINE = re.compile(r"Invalid syntax at line (\d+)")
_UNUSED = re.compile(r"(VAL_|SIG_VALTYPE_) (\d+) (\w+)")


def _fix_ids(lines: list[str], notes: list[str]) -> None:
    wide = set()
    for k, line in enumerate(lines):
        m = _BO.match(line)
        if m:
            fid = int(m.group(1))
            if (1 << 29) <= fid < 0x80000000:
                _drop_statement(lines, k, notes, f"id 0x{fid:X} is neither 11 nor 29 bits")
            elif 0x7FF < fid < (1 << 29):
                wide.add(fid)
                notes.append(
                    f"message {m.group(2)}: id 0x{fid:X} is wider than 11 bits; read as an "
                    "extended (29-bit) id"
                )
    if not wide:
        return
    for i, line in enumerate(lines):
        m = _ID_STATEMENT.match(line)
        if m and int(m.group("id")) in wide:
            new = str(int(m.group("id")) | 0x80000000)
            lines[i] = line[: m.start("id")] + new + line[m.end("id") :]


def _fix_lines(lines: list[str], notes: list[str]) -> list[str]:
    out = []
    for n, line in enumerate(lines, 1):
        s = line.strip()
        if re.match(r'^CM_\s+\d+\s+"', s):
            notes.append(f"line {n}: comment without object type dropped ({s[:50]})")
            if not s.endswith(";"):  # a multi-line comment: drop up to its end
                out.append("")
                continue
            out.append("")
            continue
        if re.match(r'^CM_\s+"[^"]*"\s*$', s):
            notes.append(f"line {n}: general comment without ';' closed")
            line = line.rstrip() + ";"
        m = _DIGIT_NAME.match(line)
        if m:
            notes.append(
                f"line {n}: name {m.group(2)!r} starts with a digit; read as '_{m.group(2)}'"
            )
            line = line[: m.start(2)] + "_" + line[m.start(2) :]
        out.append(line)
    return out


def _drop_statement(lines: list[str], k: int, notes: list[str], why: str) -> None:
    """Blank line ``k`` (0-based) and, for a ``BO_``, its ``SG_`` lines."""
    text = lines[k].strip()
    notes.append(f"line {k + 1}: dropped ({why}): {text[:60]}")
    lines[k] = ""
    if text.startswith("BO_ "):
        j = k + 1
        while j < len(lines) and lines[j].strip().startswith("SG_"):
            lines[j] = ""
            j += 1


def _drop_unused(lines: list[str], message: str, notes: list[str]) -> bool:
    targets = {(kind, int(fid), sig) for kind, fid, sig in _UNUSED.findall(message)}
    if not targets:
        return False
    for i, line in enumerate(lines):
        m = re.match(r"^\s*(VAL_|SIG_VALTYPE_)\s+(\d+)\s+(\w+)", line)
        if m and (m.group(1), int(m.group(2)), m.group(3)) in targets:
            notes.append(f"line {i + 1}: {m.group(1)} of unknown signal {m.group(3)} dropped")
            lines[i] = ""
    return True


def parse_dbc_text(text: str, where: str = "<dbc>"):
    """Parse DBC text leniently (see the module docstring).

    Parameters
    ----------
    text : str
        Content of a DBC file.
    where : str, optional
        Name used in messages.

    Returns
    -------
    (cantools Database, list of str)
        The database and the repair notes.
    """
    import cantools

    notes: list[str] = []
    lines = text.splitlines()
    _fix_ids(lines, notes)
    lines = _fix_lines(lines, notes)
    dropped = 0
    while True:
        try:
            db = cantools.database.load_string(
                "\n".join(lines), database_format="dbc", strict=False
            )
            return db, notes
        except Exception as exc:  # cantools raises several parse error types
            msg = str(exc)
            if dropped >= MAX_DROPPED:
                raise DbcError(f"{where}: not a readable DBC ({msg[:300]})") from None
            dropped += 1
            m = _SYNTAX_LINE.search(msg)
            if m and 0 < int(m.group(1)) <= len(lines) and lines[int(m.group(1)) - 1].strip():
                _drop_statement(lines, int(m.group(1)) - 1, notes, "not parseable")
                continue
            if "unused" in msg and _drop_unused(lines, msg, notes):
                continue
            raise DbcError(f"{where}: not a readable DBC ({msg[:300]})") from None


# --------------------------------------------------------------------------- layout


def signal_bits(signal) -> set[int]:
    """Payload bits of a signal, as ``8 * byte + bit`` (bit 0 = least significant).

    Little-endian (Intel) signals run upwards from ``start``; big-endian (Motorola)
    signals run from their most significant bit ``start`` downwards through each byte and
    on to bit 7 of the next byte (the DBC "sawtooth" numbering).
    """
    start, n = int(signal.start), int(signal.length)
    if signal.byte_order == "little_endian":
        return set(range(start, start + n))
    bits, pos = set(), start
    for _ in range(n):
        bits.add(pos)
        pos = pos + 15 if pos % 8 == 0 else pos - 1
    return bits


def _mux_key(message, signal) -> tuple:
    """Signals with different keys are never in the same frame."""
    if not signal.multiplexer_ids:
        return ()
    return (signal.multiplexer_signal, frozenset(signal.multiplexer_ids))


def _coexist(message, a, b) -> bool:
    ka, kb = _mux_key(message, a), _mux_key(message, b)
    if not ka or not kb:
        return True
    return ka[0] != kb[0] or bool(ka[1] & kb[1])


def signal_conflicts(message, signal) -> list[str]:
    """Problems of one signal's layout: overlaps with signals of the same frame and bits
    beyond the frame length."""
    out = []
    bits = signal_bits(signal)
    top = 8 * int(message.length)
    if max(bits) >= top or min(bits) < 0:
        out.append(f"signal {signal.name} does not fit the {message.length}-byte frame")
    for other in message.signals:
        if other is signal or other.name == signal.name:
            continue
        if _coexist(message, signal, other) and bits & signal_bits(other):
            out.append(f"signals {signal.name} and {other.name} overlap")
    return out


def layout_problems(db) -> dict[str, list[str]]:
    """Message name -> layout problems (overlaps, signals outside the frame)."""
    out: dict[str, list[str]] = {}
    for m in db.messages:
        seen: set[frozenset] = set()
        probs = []
        for s in m.signals:
            for p in signal_conflicts(m, s):
                key = frozenset(re.findall(r"\w+", p))
                if key not in seen:
                    seen.add(key)
                    probs.append(p)
        if probs:
            out[m.name] = probs
    return out


def check_signals(pairs: Iterable[tuple[str, Any, Any]]) -> None:
    """Check mapped signals strictly.

    Parameters
    ----------
    pairs : iterable of (column, Message, Signal)

    Raises
    ------
    DbcError
        For a mapped signal that overlaps another signal of its frame, does not fit the
        frame, or has a DBC minimum above its maximum.
    """
    for column, m, s in pairs:
        probs = signal_conflicts(m, s)
        lo, hi = s.minimum, s.maximum
        if lo is not None and hi is not None and lo > hi:
            probs.append(f"signal {s.name} has the range [{lo}|{hi}] (minimum above maximum)")
        if probs:
            raise DbcError(
                f"column {column!r}: mapped signal {m.name}.{s.name} is not decodable as the "
                f"DBC writes it: {'; '.join(probs)}"
            )


# --------------------------------------------------------------------------- loading


def _summary(where: str, notes: Sequence[str], problems: dict[str, list[str]]) -> list[str]:
    lines = [f"{where}: {n}" for n in notes]
    for name, probs in problems.items():
        lines.append(f"{where}: message {name}: {'; '.join(probs)}")
    return lines


def load_dbc_file(paths: Sequence[str | Path]):
    """Load and merge DBC files leniently; warn once per file about what was repaired.

    Parameters
    ----------
    paths : sequence of path
        DBC files (merged in order).

    Returns
    -------
    cantools Database
        With the warnings in :func:`dbc_warnings`.
    """
    key = tuple((str(Path(p).resolve()), *_stamp(p)) for p in paths)
    hit = _CACHE.get(key)
    if hit is not None:  # parsing a production DBC takes up to a second
        db, notes_all = hit
        _warn(notes_all)
        return db
    db = None
    notes_all: list[str] = []
    for p in paths:
        p = Path(p)
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            text = p.read_text(encoding="cp1252")  # CANdb++ writes Windows-1252
        except OSError as exc:
            raise DbcError(f"{p}: DBC file not readable ({exc})") from None
        part, notes = parse_dbc_text(text, str(p))
        if db is None:
            db = part
        else:
            for m in part.messages:
                db.messages.append(m)
            db.refresh()
        notes_all += _summary(p.name, notes, layout_problems(part))
    _warn(notes_all)
    _WARNINGS[id(db)] = (db, notes_all)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (db, notes_all)
    return db


#: Parsed databases by (path, mtime, size) of their files; the readers never modify them.
_CACHE: dict[tuple, tuple[Any, list[str]]] = {}
_CACHE_SIZE = 8


def _stamp(p) -> tuple[int, int]:
    try:
        st = Path(p).stat()
    except OSError:
        return (0, 0)
    return (st.st_mtime_ns, st.st_size)


def _warn(notes: Sequence[str]) -> None:
    if notes:
        n = len(notes)
        warnings.warn(
            f"DBC loaded non-strict, {n} note(s) (messages the map does not use are not "
            f"checked further): {notes[0]}" + (f" ... and {n - 1} more" if n > 1 else ""),
            DbcWarning,
            stacklevel=4,
        )


__all__ = [
    "DbcError",
    "DbcWarning",
    "check_signals",
    "dbc_warnings",
    "layout_problems",
    "load_dbc_file",
    "parse_dbc_text",
    "signal_bits",
    "signal_conflicts",
]
