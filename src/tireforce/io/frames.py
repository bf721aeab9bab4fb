"""CAN frames of a log as arrays: what the numpy log readers (BLF, ASC, MF4 bus logging)
give the decoder instead of one python-can message per frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class FrameArrays:
    """All CAN frames of a log, in the order python-can reads them.

    Attributes
    ----------
    t : ndarray of float
        Absolute time stamps [s] (POSIX).
    arbitration_id : ndarray of int64
    extended, remote : ndarray of bool
    channel : ndarray of int64
        Bus channel as python-can numbers it (0-based for BLF and ASC, the file's
        ``BusChannel`` for MF4).
    length : ndarray of int64
        Payload bytes.
    data : ndarray of uint8, shape (n, longest payload)
        Payloads, zero-padded.
    error : ndarray of bool, optional
        Error frames (``None``: the reader found none).
    rx : ndarray of bool, optional
        Received (``True``) or sent frames, where the reader keeps the direction.
    """

    t: np.ndarray
    arbitration_id: np.ndarray
    extended: np.ndarray
    remote: np.ndarray
    channel: np.ndarray
    length: np.ndarray
    data: np.ndarray
    error: np.ndarray | None = None
    rx: np.ndarray | None = None

    def error_mask(self) -> np.ndarray:
        """Error frames (all False when the reader recorded none)."""
        return np.zeros(self.t.size, dtype=bool) if self.error is None else self.error


__all__ = ["FrameArrays"]
