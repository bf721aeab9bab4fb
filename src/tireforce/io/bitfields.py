"""Vectorised DBC signal decoding and encoding: bit fields over all frames of one message.

A DBC signal is a bit field of the payload (8 bytes classic CAN, up to 64 bytes CAN FD):
``start`` and ``length`` in bits, Intel (little-endian) or Motorola (big-endian) byte
order, signed (two's complement) or unsigned, integer or IEEE float, and a physical value
``raw * scale + offset``. Here each field is cut out of an ``(n, length)`` ``uint8``
payload array with numpy, for all ``n`` frames at once:

* the bytes the field touches (at most 8) are gathered into one ``uint64`` word per
  frame, little-endian for Intel and big-endian for Motorola signals;
* the field is ``(word >> shift) & mask``, with ``shift = start % 8`` (Intel) or
  ``8 (nbytes - 1) + start % 8 - (length - 1)`` (Motorola, ``start`` being the most
  significant bit in the DBC's sawtooth numbering);
* signed fields are sign-extended, float fields reinterpreted as float32/float64.

Multiplexed signals are present only in frames whose multiplexer (and, nested, its own
multiplexer) carries one of the signal's multiplexer values (:func:`presence`).

Fields of more than 57 bits that straddle 9 bytes do not fit a ``uint64`` word; such a
message is decoded by cantools frame by frame (:func:`fits_words`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def field_plan(signal) -> tuple[int, int, int]:
    """(first byte, number of bytes, right shift) of a signal's bit field."""
    start, n = int(signal.start), int(signal.length)
    if signal.byte_order == "little_endian":
        first = start // 8
        nbytes = (start % 8 + n + 7) // 8
        return first, nbytes, start % 8
    first = start // 8
    below = n - 1 - start % 8  # bits after the most significant byte
    nbytes = 1 + (max(below, 0) + 7) // 8
    return first, nbytes, 8 * (nbytes - 1) + start % 8 - (n - 1)


def fits_words(message, signals: Sequence[Any]) -> bool:
    """``True`` when every field fits one ``uint64`` word and the frame."""
    for s in signals:
        first, nbytes, _ = field_plan(s)
        if nbytes > 8 or first + nbytes > int(message.length):
            return False
    return True


def _word(data: np.ndarray, first: int, nbytes: int, big: bool) -> np.ndarray:
    word = np.zeros(data.shape[0], dtype=np.uint64)
    for i in range(nbytes):
        shift = 8 * (nbytes - 1 - i) if big else 8 * i
        word |= data[:, first + i].astype(np.uint64) << np.uint64(shift)
    return word


def raw_values(data: np.ndarray, signal) -> np.ndarray:
    """Raw integer field of ``signal`` in every frame (int64; uint64 for unsigned 64-bit
    fields; the float's bit pattern reinterpreted for float signals: float64).

    Parameters
    ----------
    data : ndarray of uint8, shape (n, message length)
        Payloads.
    signal : cantools Signal

    Returns
    -------
    ndarray, shape (n,)
    """
    first, nbytes, shift = field_plan(signal)
    n = int(signal.length)
    word = _word(data, first, nbytes, signal.byte_order != "little_endian")
    mask = np.uint64((1 << n) - 1) if n < 64 else np.uint64(0xFFFFFFFFFFFFFFFF)
    field = (word >> np.uint64(shift)) & mask
    if signal.is_float:
        if n == 32:
            return field.astype(np.uint32).view(np.float32).astype(np.float64)
        return field.view(np.float64)
    if signal.is_signed:
        val = field.astype(np.int64)
        if n < 64:
            val = np.where(val >= (1 << (n - 1)), val - (1 << n), val)
        return val
    return field.astype(np.int64) if n < 64 else field


def physical(raw: np.ndarray, signal) -> np.ndarray:
    """Physical values ``raw * scale + offset`` [DBC unit]."""
    return np.asarray(raw, dtype=np.float64) * float(signal.scale) + float(signal.offset)


def presence(message, data: np.ndarray, signal, _cache: dict | None = None) -> np.ndarray:
    """Frames that carry ``signal``: all of them unless it is multiplexed, else those
    whose multiplexer value is one of its ``multiplexer_ids`` (nested muxes included)."""
    n = data.shape[0]
    if not signal.multiplexer_ids:
        return np.ones(n, dtype=bool)
    cache = {} if _cache is None else _cache
    mux_name = signal.multiplexer_signal
    if mux_name not in cache:
        mux = message.get_signal_by_name(mux_name)
        cache[mux_name] = (raw_values(data, mux), presence(message, data, mux, cache))
    mux_raw, mux_here = cache[mux_name]
    return mux_here & np.isin(mux_raw, np.asarray(signal.multiplexer_ids, dtype=np.int64))


def decode_fields(
    message, data: np.ndarray, signals: Sequence[Any]
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Decode signals of all frames of one message at once.

    Parameters
    ----------
    message : cantools Message
    data : ndarray of uint8, shape (n, message.length)
    signals : sequence of cantools Signal
        Each decoded once, whatever the number of columns it feeds.

    Returns
    -------
    dict
        Signal name -> (raw, physical [DBC unit], present); ``physical`` is NaN where the
        frame does not carry the signal (another multiplexer value).
    """
    data = np.ascontiguousarray(data, dtype=np.uint8)
    cache: dict = {}
    out = {}
    for s in signals:
        if s.name in out:
            continue
        raw = raw_values(data, s)
        here = presence(message, data, s, cache)
        phys = np.where(here, physical(raw, s), np.nan)
        out[s.name] = (raw, phys, here)
    return out


def pack_fields(
    message,
    raw: Mapping[str, np.ndarray],
    present: Mapping[str, np.ndarray] | None = None,
) -> np.ndarray:
    """Raw integers -> payloads (the inverse of :func:`raw_values`).

    Parameters
    ----------
    message : cantools Message
    raw : mapping
        Signal name -> raw integers, one per frame (float signals: physical floats).
    present : mapping, optional
        Signal name -> frames in which it is written (multiplexed signals).

    Returns
    -------
    ndarray of uint8, shape (n, message.length)
    """
    n = len(next(iter(raw.values())))
    out = np.zeros((n, int(message.length)), dtype=np.uint8)
    for s in message.signals:
        if s.name not in raw:
            continue
        first, nbytes, shift = field_plan(s)
        big = s.byte_order != "little_endian"
        length = int(s.length)
        v = np.asarray(raw[s.name])
        if s.is_float:
            bits = (
                v.astype(np.float32).view(np.uint32).astype(np.uint64)
                if length == 32
                else v.astype(np.float64).view(np.uint64)
            )
        else:
            mask = (1 << length) - 1
            bits = (v.astype(np.int64) & np.int64(mask if length < 64 else -1)).astype(np.uint64)
        word = bits << np.uint64(shift)
        if present is not None and s.name in present:
            word = np.where(present[s.name], word, np.uint64(0))
        for i in range(nbytes):
            sh = 8 * (nbytes - 1 - i) if big else 8 * i
            out[:, first + i] |= ((word >> np.uint64(sh)) & np.uint64(0xFF)).astype(np.uint8)
    return out


__all__ = [
    "decode_fields",
    "field_plan",
    "fits_words",
    "pack_fields",
    "physical",
    "presence",
    "raw_values",
]
