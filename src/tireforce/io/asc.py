"""Vector ASC logs read into frame arrays with numpy (the lines tokenised all at once).

python-can's :class:`can.io.asc.ASCReader` parses one line at a time with regular
expressions and ``int(.., 16)`` per byte (about 1e5 frames/s). Here the text is tokenised
with numpy: whitespace masks give the start and end of every token, tokens are numbered
within their line, and the fields python-can reads are picked by position and parsed as
digit matrices (hexadecimal or decimal, as the header's ``base`` says) and, for the time
stamps, by numpy's string-to-float conversion (correctly rounded, as ``float()``). The
lines are classified as python-can classifies them:

* ``<time> <channel> <id>[x] Rx|Tx d <dlc> <bytes> ...`` classic data frames (the first
  ``min(8, dlc)`` bytes; trailing ``Length = ...`` fields ignored), ``... r [<dlc>]``
  remote frames;
* ``<time> CANFD <channel> Rx|Tx <id>[x] [<name>] <brs> <esi> <dlc> <length> <bytes> ...``
  CAN FD frames (length 0: remote);
* ``<time> <channel> ErrorFrame`` and ``<time> CANFD <channel> Rx|Tx ErrorFrame`` error
  frames;
* ``Begin Triggerblock <date>`` sets the start time of the lines after it (absolute time
  stamps, the reader's default here); every other line (header, ``//`` comments,
  ``Start of measurement``, statistics, J1939 and other events) is skipped.

One deviation: python-can drops the first line after a header that has no ``internal
events logged`` line; it is read here. A line python-can would fail on (a byte that is not
a number, a truncated CAN FD line) or a non-ASCII message line makes :func:`read_asc_arrays`
return ``None``, and the caller reads the file through python-can (same error, same
frames).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tireforce.io.frames import FrameArrays

_HEADER_DATE = re.compile(r"date\s+\w+\s+(?P<datetime_string>.+)", re.IGNORECASE)
_HEADER_BASE = re.compile(
    r"base\s+(?P<base>hex|dec)(?:\s+timestamps\s+(?P<timestamp_format>absolute|relative))?",
    re.IGNORECASE,
)
_HEADER_EVENTS = re.compile(r"(?P<no_events>no)?\s*internal\s+events\s+logged", re.IGNORECASE)
_TRIGGER = re.compile(r"begin\s+triggerblock\s+\w+\s+(?P<datetime_string>.+)", re.IGNORECASE)

#: chunk of text tokenised at once [bytes] (bounds the memory of the masks)
CHUNK_BYTES = 1 << 25

_WS = np.zeros(256, dtype=bool)
_WS[[9, 10, 11, 12, 13, 32]] = True
_HEX = np.full(256, -1, dtype=np.int64)
for _i, _c in enumerate(b"0123456789abcdef"):
    _HEX[_c] = _i
    _HEX[bytes([_c]).upper()[0]] = _i
_DEC = np.where(_HEX < 10, _HEX, -1)
_IS_DEC = _DEC >= 0
_WORD = np.zeros(256, dtype=bool)
_WORD[list(b"0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_")] = True
_LOWER = np.arange(256, dtype=np.uint8)
_LOWER[65:91] += 32
_SAME = np.arange(256, dtype=np.uint8)
# CAN FD length of a DLC code (python-can's dlc2len)
_DLC2LEN = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64], dtype=np.int64)


class _Unreadable(Exception):
    """A line python-can would fail on: read the file through python-can."""


def _datetime_to_timestamp(text: str) -> float:
    from can.io.asc import ASCReader

    return ASCReader._datetime_to_timestamp(text)  # python-can's (local-time) rule


def _header(lines: list[bytes]) -> tuple[int, str, float | None]:
    """(lines of header, base, start time of the ``date`` line) as python-can reads them."""
    base, start, used = "hex", None, 0
    for raw in lines:
        line = raw.decode("latin-1").strip()
        if m := _HEADER_DATE.match(line):
            start = _datetime_to_timestamp(m.group("datetime_string"))
        elif m := _HEADER_BASE.match(line):
            base = m.group("base").lower()
        elif line.startswith("//"):
            pass
        elif _HEADER_EVENTS.match(line):
            return used + 1, base, start
        else:
            return used, base, start
        used += 1
    return used, base, start


_PAD = 96  # whitespace after the block: a token's bytes can be read without bounds checks


class _Tokens:
    """Tokens of a block of lines: per line the first token and the token count, per
    token its start and length; :meth:`at` gives token ``k`` of chosen lines. Every
    per-token operation reads byte ``j`` of the tokens as one 1-D gather."""

    def __init__(self, buf: np.ndarray) -> None:
        n = buf.size
        self.buf = np.concatenate([buf, np.full(_PAD, 32, dtype=np.uint8)])
        ws = _WS[buf]
        word = ~ws
        edge = np.empty(n, dtype=bool)
        edge[:1] = True
        edge[1:] = ws[:-1]
        first_byte = word & edge  # the first byte of every token
        start = np.flatnonzero(first_byte)
        edge[-1:] = True
        edge[:-1] = ws[1:]
        end = np.flatnonzero(word & edge) + 1
        newline = np.flatnonzero(buf == 10)
        line_start = np.concatenate([[0], newline + 1])
        line_start = line_start[line_start < n] if n else line_start[:0]
        self.n_lines = line_start.size
        self.count = (
            np.add.reduceat(first_byte.astype(np.int64), line_start)
            if n
            else np.zeros(0, dtype=np.int64)
        )
        self.first = np.cumsum(self.count) - self.count
        self.start = np.concatenate([start, [n]])  # a sentinel token of length 0 at the end
        self.length = np.concatenate([end - start, [0]])
        self.line_start = line_start
        self.nonascii = np.zeros(self.n_lines, dtype=bool)
        nonascii = np.flatnonzero(buf >= 0x80)
        if nonascii.size:
            self.nonascii[np.searchsorted(line_start, nonascii, side="right") - 1] = True

    def at(self, lines: np.ndarray, k) -> np.ndarray:
        """Index of token ``k`` (scalar or per line) of ``lines``; the empty sentinel token
        where the line has fewer tokens."""
        return np.where(k < self.count[lines], self.first[lines] + k, self.start.size - 1)

    def byte(self, tok: np.ndarray, j: int) -> np.ndarray:
        """Byte ``j`` of each token (whitespace or a later token's byte past its end)."""
        return self.buf[self.start[tok] + j]  # j < _PAD: inside the padded buffer

    def _matches(self, tok: np.ndarray, word: bytes, table: np.ndarray) -> np.ndarray:
        ok = self.length[tok] >= len(word)
        cand = np.flatnonzero(ok)
        pos = self.start[tok[cand]]
        for j, c in enumerate(word):  # narrow the candidates byte by byte
            keep = table[self.buf[pos + j]] == c
            cand, pos = cand[keep], pos[keep]
        out = np.zeros(tok.size, dtype=bool)
        out[cand] = True
        return out

    def startswith(self, tok: np.ndarray, word: bytes) -> np.ndarray:
        """Tokens that begin with ``word`` (ASCII case-insensitive)."""
        return self._matches(tok, word.lower(), _LOWER)

    def equals(self, tok: np.ndarray, word: bytes) -> np.ndarray:
        """Tokens equal to ``word`` (case-sensitive)."""
        return self._matches(tok, word, _SAME) & (self.length[tok] == len(word))

    def all_of(self, tok: np.ndarray, table: np.ndarray, width: int) -> np.ndarray:
        """Non-empty tokens of at most ``width`` bytes whose bytes are all in ``table``."""
        length = self.length[tok]
        ok = (length > 0) & (length <= width)
        for j in range(int(length[ok].max(initial=0))):
            ok &= table[self.byte(tok, j)] | (j >= length)
        return ok

    def integers(self, tok: np.ndarray, digits: np.ndarray, width: int, skip_last=None):
        """Tokens of at most ``width`` digits of the table ``digits`` (``_HEX``/``_DEC``)
        as integers (``skip_last``: without their last byte); :class:`_Unreadable` for
        anything else."""
        length = self.length[tok] - (0 if skip_last is None else skip_last)
        if (length <= 0).any() or (length > width).any():
            raise _Unreadable
        radix = 16 if digits is _HEX else 10
        out = np.zeros(tok.size, dtype=np.int64)
        for j in range(int(length.max(initial=0))):
            live = j < length
            c = digits[self.byte(tok, j)]
            if (live & (c < 0)).any():
                raise _Unreadable
            out = np.where(live, out * radix + c, out)
        return out

    def floats(self, tok: np.ndarray) -> np.ndarray:
        r"""``float()`` of ``\d+\.\d+`` tokens: the integer of all digits divided by
        10**(digits after the point), both exact doubles, so the quotient is the correctly
        rounded value ``float()`` gives (numpy's string conversion where more than 15
        digits make the integer inexact)."""
        length = self.length[tok]
        if tok.size == 0:
            return np.zeros(0)
        if int(length.max()) > 16:
            width = int(length.max())
            cols = self.buf[self.start[tok][:, None] + np.arange(width)]
            cols = np.where(np.arange(width) < length[:, None], cols, 0).astype(np.uint8)
            return cols.view(f"S{width}").ravel().astype(float)
        num = np.zeros(tok.size, dtype=np.int64)
        frac = np.zeros(tok.size, dtype=np.int64)
        seen = np.zeros(tok.size, dtype=bool)
        for j in range(int(length.max())):
            live = j < length
            b = self.byte(tok, j)
            dot = live & (b == 46)
            digit = live & ~dot
            num = np.where(digit, num * 10 + (b.astype(np.int64) - 48), num)
            frac += digit & seen
            seen |= dot
        return num.astype(np.float64) / 10.0**frac


def _is_time(tk: _Tokens, tok: np.ndarray) -> np.ndarray:
    r"""Tokens of the form ``\d+\.\d+``."""
    n = tk.length[tok]
    ok = (n >= 3) & (n <= 32) & (_IS_DEC[tk.byte(tok, 0)])
    dots = np.zeros(tok.size, dtype=np.int64)
    last = np.zeros(tok.size, dtype=bool)
    for j in range(int(n[ok].max(initial=0))):
        live = j < n
        b = tk.byte(tok, j)
        dot = b == 46
        ok &= ~live | dot | _IS_DEC[b]
        dots += live & dot
        last = np.where(j == n - 1, _IS_DEC[b], last)
    return ok & (dots == 1) & last


def _payload(tk: _Tokens, lines, first_k, count, digits, width) -> np.ndarray:
    """Data bytes: ``count`` tokens from token ``first_k`` of each line, shape (n, width),
    parsed all at once."""
    out = np.zeros((lines.size, width), dtype=np.uint8)
    total = int(count.sum())
    if total == 0:
        return out
    row = np.repeat(np.arange(lines.size), count)
    j = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    tok = tk.first[lines[row]] + first_k[row] + j
    val = tk.integers(tok, digits, 3 if digits is _DEC else 2)
    if (val > 255).any():
        raise _Unreadable
    out[row, j] = val
    return out


def _ids(tk: _Tokens, tok: np.ndarray, digits) -> tuple[np.ndarray, np.ndarray]:
    """Arbitration ids (``x`` suffix: extended)."""
    n = tk.length[tok]
    last = tk.buf[np.maximum(tk.start[tok] + n - 1, 0)]
    ext = (n > 0) & (_LOWER[last] == ord("x"))
    return tk.integers(tok, digits, 10, skip_last=ext.astype(np.int64)), ext


def _block(buf: np.ndarray, digits, start_time: float, relative: bool):
    """Frames of one block of whole lines; returns (columns, start time after the block)."""
    tk = _Tokens(buf)
    lines = np.flatnonzero(tk.count > 0)
    t0 = tk.at(lines, 0)
    # Begin Triggerblock lines (rare): python-can's regular expression, line by line
    trig = lines[tk.startswith(t0, b"begin")]
    trig_at, trig_time = [], []
    for li in trig.tolist():
        end = tk.line_start[li + 1] if li + 1 < tk.n_lines else buf.size
        text = bytes(buf[tk.line_start[li] : end]).decode("latin-1").strip()
        if m := _TRIGGER.match(text):
            trig_at.append(li)
            trig_time.append(0.0 if relative else _datetime_to_timestamp(m.group(1)))
    # the message regular expression of python-can, on the first four tokens
    t1, t2, t3 = tk.at(lines, 1), tk.at(lines, 2), tk.at(lines, 3)
    timed = _is_time(tk, t0)
    ch_digits = tk.all_of(t1, _IS_DEC, 20)
    rx_tx = tk.startswith(t3, b"tx") | tk.startswith(t3, b"rx")
    if (rx_tx & timed & ch_digits & (tk.length[t2] > 24)).any():
        raise _Unreadable  # a name longer than any id: python-can's parser decides
    classic_re = ch_digits & ((tk.all_of(t2, _WORD, 24) & rx_tx) | tk.startswith(t2, b"errorframe"))
    fd_line = timed & tk.equals(t1, b"CANFD")
    classic = timed & classic_re & ~fd_line
    keep = classic | fd_line
    if tk.nonascii[lines[keep]].any():
        raise _Unreadable
    li_c, li_f = lines[classic], lines[fd_line]
    groups: list[dict[str, np.ndarray]] = []

    def put(line, t, channel, *, ids=None, ext=None, remote=None, rx=None, length=None, data=None):
        n = line.size
        err = ids is None
        groups.append(
            {
                "line": line,
                "t": tk.floats(t),
                "channel": channel,
                "error": np.full(n, err),
                "id": np.zeros(n, np.int64) if err else ids,
                "ext": np.ones(n, bool) if err else ext,  # python-can's default
                "remote": np.zeros(n, bool) if err else remote,
                "rx": np.ones(n, bool) if err else rx,
                "length": np.zeros(n, np.int64) if err else length,
                "data": np.zeros((n, 64), np.uint8)
                if err
                else np.pad(data, ((0, 0), (0, 64 - data.shape[1]))),
            }
        )

    # ---- classic: <t> <ch> ErrorFrame | <t> <ch> <id> <dir> d|r <dlc> <bytes>
    tc = t0[classic]
    err = tk.startswith(t2[classic], b"errorframe") & (tk.length[t2[classic]] >= 10)
    ch = tk.integers(t1[classic], _DEC, 20) - 1
    put(li_c[err], tc[err], ch[err])
    data_l = li_c[~err]
    t4 = tk.at(data_l, 4)
    remote = tk.startswith(t4, b"r")
    ids, ext = _ids(tk, t2[classic][~err], digits)
    t5 = tk.at(data_l, 5)
    if (tk.length[t5[~remote]] == 0).any():  # no DLC: python-can fails
        raise _Unreadable
    dlc = np.zeros(data_l.size, dtype=np.int64)
    rdlc = remote & tk.all_of(t5, _IS_DEC, 20)
    dlc[rdlc] = tk.integers(t5[rdlc], digits, 20)
    dlc[~remote] = tk.integers(t5[~remote], digits, 4)
    nbytes = np.where(remote, 0, np.minimum(dlc, 8))
    nbytes = np.minimum(nbytes, np.maximum(tk.count[data_l] - 6, 0))
    put(
        data_l,
        tc[~err],
        ch[~err],
        ids=ids,
        ext=ext,
        remote=remote,
        rx=tk.equals(t3[classic][~err], b"Rx"),
        length=nbytes,
        data=_payload(tk, data_l, np.full(data_l.size, 6), nbytes, digits, 8),
    )
    # ---- CAN FD: <t> CANFD <ch> <dir> ErrorFrame | <id> [<name>] <brs> <esi> <dlc> <len> ..
    if (tk.count[li_f] < 5).any():  # channel, direction and more: else python-can fails
        raise _Unreadable
    tf0 = t0[fd_line]
    f2, f3, f4 = tk.at(li_f, 2), tk.at(li_f, 3), tk.at(li_f, 4)
    fch = tk.integers(f2, _DEC, 20) - 1
    frx = tk.equals(f3, b"Rx")
    ferr = tk.startswith(f4, b"errorframe") & (tk.length[f4] >= 10)
    put(li_f[ferr], tf0[ferr], fch[ferr])
    fl = li_f[~ferr]
    named = ~tk.all_of(tk.at(fl, 5), _IS_DEC, 20)
    k_dlc = np.where(named, 8, 7)
    if (tk.count[fl] < k_dlc + 3).any():  # esi, dlc, length and at least one more field
        raise _Unreadable
    fids, fext = _ids(tk, f4[~ferr], digits)
    tk.integers(tk.at(fl, k_dlc), digits, 4)  # the DLC code must parse (python-can)
    flen = tk.integers(tk.at(fl, k_dlc + 1), _DEC, 4)
    if (flen > 64).any():
        raise _Unreadable
    put(
        fl,
        tf0[~ferr],
        fch[~ferr],
        ids=fids,
        ext=fext,
        remote=flen == 0,
        rx=frx[~ferr],
        length=flen,
        data=_payload(tk, fl, k_dlc + 2, flen, digits, 64),
    )
    # python-can's order is the order of the lines
    out = {k: np.concatenate([g[k] for g in groups]) for k in groups[0]}
    order = np.argsort(out["line"], kind="stable")
    out = {k: v[order] for k, v in out.items()}
    starts = np.searchsorted(np.asarray(trig_at, dtype=np.int64), out["line"], side="right")
    out["t"] = out["t"] + np.r_[start_time, np.asarray(trig_time, dtype=float)][starts]
    del out["line"]
    return out, (trig_time[-1] if trig_time else start_time)


def read_asc_arrays(path: str | Path, *, relative_timestamp: bool = False) -> FrameArrays | None:
    """Read every frame of an ASC file into arrays, or ``None`` when a line needs
    python-can (see the module docstring).

    Parameters
    ----------
    path : str or Path
    relative_timestamp : bool, optional
        As python-can's ``ASCReader``: ``False`` (tireforce's default) adds the start
        time of the trigger block (local-time date of the file) to every time stamp.

    Returns
    -------
    FrameArrays or None
    """
    try:
        raw = Path(path).read_bytes()
    except OSError:
        return None
    head_lines = raw.split(b"\n", 64)[:64]
    try:
        used, base, start = _header(head_lines)
    except ValueError:  # a date python-can cannot read: its error is reported
        return None
    offset = sum(len(x) + 1 for x in head_lines[:used])
    start_time = 0.0 if relative_timestamp or start is None else start
    digits = _DEC if base == "dec" else _HEX
    blocks = []
    pos = min(offset, len(raw))
    try:
        while pos < len(raw):
            stop = (
                len(raw)
                if len(raw) - pos <= CHUNK_BYTES
                else raw.rfind(b"\n", pos, pos + CHUNK_BYTES) + 1
            )
            if stop <= pos:
                stop = len(raw)
            buf = np.frombuffer(raw, dtype=np.uint8, count=stop - pos, offset=pos)
            got, start_time = _block(buf, digits, start_time, relative_timestamp)
            blocks.append(got)
            pos = stop
    except (_Unreadable, ValueError):
        return None
    if not blocks:
        return None
    cat = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}
    width = int(cat["length"].max(initial=0))
    return FrameArrays(
        t=cat["t"],
        arbitration_id=cat["id"].astype(np.int64),
        extended=cat["ext"].astype(bool),
        remote=cat["remote"].astype(bool),
        channel=cat["channel"].astype(np.int64),
        length=cat["length"].astype(np.int64),
        data=np.ascontiguousarray(cat["data"][:, :width]),
        error=cat["error"].astype(bool),
        rx=cat["rx"].astype(bool),
    )


__all__ = ["read_asc_arrays"]
