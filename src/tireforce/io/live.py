"""The live CAN node: subscribe to the sensor frames, run ``step`` every CAN cycle and
publish the estimates as ``tireforce-out.dbc`` frames.

The node works with any object that has ``step(sample) -> Estimate`` and ``reset()``
(:class:`tireforce.types.StreamingEstimator`). It assembles samples exactly like the
offline reader (:func:`tireforce.io.can.read_can_log`, causal hold), in the frames' own
time stamps:

* the raster starts when every required signal has been received once, at the time
  stamp of the frame that completed the set, and steps by ``raster`` (DBC cycle time of
  the wheel-speed message unless given);
* raster point ``t_k`` is closed, i.e. ``step`` runs and the estimate is sent, as soon
  as a frame of a mapped message arrives with a time stamp later than ``t_k`` plus 1 %
  of the raster; the sample holds the newest value of each signal, NaN when its age
  exceeds the stale limit (3 message periods unless configured);
* unknown ids, frames of unused messages, error/remote frames and truncated frames are
  counted and skipped; a frame older than an already closed raster point is counted as
  late (its value still becomes the newest when it is newer than the held one);
* when the bus falls silent for ``silence_timeout`` seconds the node keeps closing
  raster points on its wall clock, so estimates keep coming (flagged by the estimator
  as missing inputs) while the sensors are down;
* an exception inside ``step`` is counted (and the first one kept) and that cycle sends
  nothing; the node keeps running.

Given the same frames, the live node therefore produces the same samples, hence the
same estimates, as ``tireforce estimate`` on the recorded log.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tireforce.errors import OutputExistsError, TireforceError
from tireforce.io.can import (
    FrameSorter,
    _require_can,
    encode_estimate,
    load_dbc,
    resolve_map,
    signal_period,
    source_key,
)
from tireforce.io.channels import REQUIRED_COLUMNS, as_channel_map
from tireforce.io.raster import HOLD_TOLERANCE, STALE_PERIODS


@dataclass
class LiveStats:
    """What the live node did, for the report and the ``--stats`` JSON.

    Attributes
    ----------
    cycles : int
        Raster points closed (``step`` calls).
    sent_frames : int
        Estimate frames sent.
    step_ms : dict
        Percentiles (p50, p90, p99, max) of the time from closing a raster point to the
        last estimate frame sent: decode-to-publish latency per cycle [ms].
    period_ms : dict
        Percentiles of the wall-clock time between successive published cycles [ms].
    """

    cycles: int = 0
    sent_frames: int = 0
    send_errors: int = 0
    step_errors: int = 0
    first_step_error: str = ""
    late_frames: int = 0
    stale_samples: dict[str, int] = field(default_factory=dict)
    watchdog_cycles: int = 0
    frames: dict[str, Any] = field(default_factory=dict)
    step_ms: dict[str, float] = field(default_factory=dict)
    period_ms: dict[str, float] = field(default_factory=dict)
    raster_s: float = float("nan")

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly copy."""
        return asdict(self)


def _percentiles(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"n": 0}
    p50, p90, p99 = np.percentile(v, [50, 90, 99])
    return {
        "n": int(v.size),
        "p50": float(p50),
        "p90": float(p90),
        "p99": float(p99),
        "max": float(v.max()),
        "mean": float(v.mean()),
    }


class LiveNode:
    """A CAN node that runs a streaming estimator on a live bus.

    Parameters
    ----------
    estimator : StreamingEstimator
        Anything with ``step(sample) -> Estimate`` and ``reset()``.
    bus : can.BusABC
        Open bus (``can.Bus(interface="virtual"|"socketcan", channel=...)``).
    dbc : path, name or cantools Database
        Sensor DBC.
    channels : ChannelMap or path
        Channel map of the sensor signals.
    out_dbc : path, name or cantools Database, optional
        DBC of the published frames (default the shipped ``tireforce-out``).
    raster : float, optional
        Cycle [s]; default the map's raster, else the DBC cycle time of the wheel-speed
        message, else 0.01.
    max_age : float, optional
        Stale limit [s] for every signal (entries and the map take precedence).
    vehicle : VehicleParams, optional
        Wheel radius for speed-unit wheel speeds.
    log_in, log_out : path, optional
        BLF/ASC files that record the received and the sent frames.
    force : bool, optional
        Overwrite existing log files.
    silence_timeout : float, optional
        Wall-clock silence after which raster points are closed without frames [s];
        default 10 cycles.
    on_estimate : callable, optional
        ``on_estimate(estimate)`` after each published cycle.
    """

    def __init__(
        self,
        estimator,
        bus,
        dbc,
        channels,
        *,
        out_dbc="tireforce-out",
        raster: float | None = None,
        max_age: float | None = None,
        vehicle=None,
        log_in: str | Path | None = None,
        log_out: str | Path | None = None,
        force: bool = False,
        silence_timeout: float | None = None,
        on_estimate: Callable[[Any], None] | None = None,
    ) -> None:
        can, _ = _require_can()
        self._can = can
        self.estimator = estimator
        self.bus = bus
        self.db = load_dbc(dbc)
        self.out_db = load_dbc(out_dbc)
        self.cmap, self.sources = resolve_map(self.db, as_channel_map(channels))
        self.wheel_radius = getattr(vehicle, "wheel_radius", None)
        self.cmap.check_wheel_radius(self.wheel_radius)
        self.signals = {spec.column: self.sources[spec.source] for spec in self.cmap}
        self.sorter = FrameSorter(self.db, self.sources)
        periods = {col: signal_period(m, s) for col, (m, s) in self.signals.items()}
        self._keys = {
            col: [source_key(self.sources, src) for src in spec.sources]
            for col, spec in ((c, self.cmap[c]) for c in self.signals)
        }
        self._hold_limits = {}
        for m, sig in self.sources.values():
            p = signal_period(m, sig)
            self._hold_limits[f"{m.name}.{sig.name}"] = (
                STALE_PERIODS * p if math.isfinite(p) else math.inf
            )
        self._by_main: dict[str, list[str]] = {}
        for col, keys in self._keys.items():
            self._by_main.setdefault(keys[0], []).append(col)
        if raster is None:
            raster = self.cmap.raster
        if raster is None:
            p = periods.get("omega_fl", float("nan"))
            raster = p if math.isfinite(p) and p > 0 else 0.01
        self.raster = float(raster)
        self.tol = HOLD_TOLERANCE * self.raster
        self.limits: dict[str, float] = {}
        for col in self.signals:
            spec = self.cmap[col]
            p = periods[col] if math.isfinite(periods[col]) and periods[col] > 0 else self.raster
            if spec.max_age is not None:
                self.limits[col] = spec.max_age
            elif self.cmap.max_age is not None:
                self.limits[col] = self.cmap.max_age
            elif max_age is not None:
                self.limits[col] = float(max_age)
            else:
                self.limits[col] = STALE_PERIODS * p
        self.required = [c for c in self.cmap.columns if c in REQUIRED_COLUMNS]
        self._specs = {c: self.cmap[c] for c in self.signals}
        self._radius = self.cmap._fallback_radius(self.wheel_radius)
        self.silence_timeout = (
            float(silence_timeout) if silence_timeout is not None else 10 * self.raster
        )
        self.on_estimate = on_estimate
        self._loggers = {}
        for key, p in (("in", log_in), ("out", log_out)):
            if p is None:
                continue
            p = Path(p)
            if p.exists() and not force:
                raise OutputExistsError(f"{p} exists; use --force to overwrite it")
            p.parent.mkdir(parents=True, exist_ok=True)
            self._loggers[key] = can.Logger(str(p))
        self.stats = LiveStats(raster_s=self.raster)
        self.estimates: list = []
        self.keep_estimates = True
        self._step_s: list[float] = []
        self._pub_wall: list[float] = []
        self._closed = False
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all received values and restart the raster (and the estimator)."""
        self.t_origin: float | None = None
        self.latest: dict[str, tuple[float, float]] = {}
        self.latest_src: dict[str, tuple[float, Any, float]] = {}
        self.first_seen: dict[str, float] = {}
        self.t0: float | None = None
        self.k = 0
        self.t_last_mapped: float | None = None
        self._last_wall: float | None = None
        self._last_ts: float | None = None
        self.estimator.reset()

    def _point(self, k: int) -> float:
        return self.t0 + self.raster * float(k)

    # ------------------------------------------------------------------ frames
    def feed(self, msg) -> int:
        """Process one received frame; returns the number of cycles it closed."""
        if "in" in self._loggers:
            self._loggers["in"].on_message_received(msg)
        ts_abs = float(msg.timestamp)
        if self.t_origin is None:
            self.t_origin = ts_abs
        ts = ts_abs - self.t_origin
        self._last_wall = time.perf_counter()
        m = self.sorter.classify(msg)
        if m is None:
            return 0
        self._last_ts = ts
        closed = 0
        if self.t0 is not None:
            closed = self._close_until(ts)
        if self.t0 is not None and self.k > 0 and ts <= self._point(self.k - 1) + self.tol:
            self.stats.late_frames += 1  # its raster point is already published
        values = self.sorter.decode_one(m, msg.data)
        if self.t_last_mapped is None or ts > self.t_last_mapped:
            self.t_last_mapped = ts
        for key, (raw, phys) in values.items():
            old_src = self.latest_src.get(key)
            if old_src is None or ts >= old_src[0]:
                self.latest_src[key] = (ts, raw, phys)
        for col in (c for key in values for c in self._by_main.get(key, ())):
            spec = self._specs[col]
            main = values[self._keys[col][0]][1]
            if not math.isfinite(main):
                continue
            if spec.combined:
                x = self._combine(spec, col, values, ts)
            else:
                x = main
            v = spec.to_si_scalar(x, self._radius)
            old = self.latest.get(col)
            if old is None or ts >= old[0]:
                self.latest[col] = (ts, v)
            if math.isfinite(v):
                self.first_seen.setdefault(col, ts)
        if self.t0 is None and all(c in self.first_seen for c in self.required):
            self.t0 = max(self.first_seen[c] for c in self.required)
            self.k = 0
        return closed

    def _combine(self, spec, col: str, values, ts_now: float) -> float:
        """The combined source value of ``col`` from this frame's signals, the others held
        (NaN when one was never received), as the offline reader does."""
        phys, raws = {}, {}
        for src, key in zip(spec.sources, self._keys[col], strict=True):
            if key in values:
                raws[src], phys[src] = values[key]
            elif key in self.latest_src:
                ts_held, raws[src], phys[src] = self.latest_src[key]
                if ts_now - ts_held > self._hold_limits[key]:  # stale: unknown
                    phys[src] = math.nan
            else:
                raws[src], phys[src] = -1, math.nan
        return float(
            spec.combine(
                {k: np.array([v]) for k, v in phys.items()},
                {k: np.array([v]) for k, v in raws.items()},
            )[0]
        )

    def _close_until(self, ts: float) -> int:
        """Close every raster point ``t_k`` with ``t_k + tol < ts``."""
        n = 0
        while self._point(self.k) + self.tol < ts:
            self._close(self.k)
            self.k += 1
            n += 1
        return n

    def _sample(self, t_k: float) -> dict[str, float]:
        sample = {"t": t_k}
        for col in self.signals:
            held = self.latest.get(col)
            if held is None or held[0] > t_k + self.tol:
                sample[col] = math.nan
                continue
            age = max(t_k - held[0], 0.0)
            if age > self.limits[col] + self.tol:
                sample[col] = math.nan
                self.stats.stale_samples[col] = self.stats.stale_samples.get(col, 0) + 1
            else:
                sample[col] = held[1]
        return sample

    def _close(self, k: int) -> None:
        t_k = self._point(k)
        sample = self._sample(t_k)
        start = time.perf_counter()
        self.stats.cycles += 1
        try:
            est = self.estimator.step(sample)
        except Exception as exc:  # the node survives a failing step
            self.stats.step_errors += 1
            if not self.stats.first_step_error:
                self.stats.first_step_error = f"{type(exc).__name__}: {exc}"
            return
        frames = encode_estimate(est, self.out_db, cycle=k, timestamp=time.time())
        for f in frames:
            try:
                self.bus.send(f, timeout=0.1)
                self.stats.sent_frames += 1
            except self._can.CanError:
                self.stats.send_errors += 1
                continue
            if "out" in self._loggers:
                self._loggers["out"].on_message_received(f)
        done = time.perf_counter()
        self._step_s.append(done - start)
        self._pub_wall.append(done)
        if self.keep_estimates:
            self.estimates.append(est)
        if self.on_estimate is not None:
            self.on_estimate(est)

    def flush(self) -> int:
        """Close the raster points up to the last mapped frame (as the offline reader's
        last row); returns the number of cycles closed."""
        if self.t0 is None or self.t_last_mapped is None:
            return 0
        last = int(math.floor((self.t_last_mapped - self.t0) / self.raster + HOLD_TOLERANCE))
        n = 0
        while self.k <= last:
            self._close(self.k)
            self.k += 1
            n += 1
        return n

    def _watchdog(self) -> None:
        """Keep the raster going on the wall clock while the bus is silent."""
        if self.t0 is None or self._last_wall is None or self._last_ts is None:
            return
        silent = time.perf_counter() - self._last_wall
        if silent < self.silence_timeout:
            return
        now_ts = self._last_ts + silent
        n = self._close_until(now_ts)
        self.stats.watchdog_cycles += n

    # ------------------------------------------------------------------ loop
    def run(
        self,
        *,
        stop: threading.Event | None = None,
        duration: float | None = None,
        max_cycles: int | None = None,
    ) -> LiveStats:
        """Receive and process frames until ``stop`` is set, ``duration`` [s] of wall time
        has passed, ``max_cycles`` cycles are done, or Ctrl-C; then drain the bus, flush
        and close the logs.

        Returns
        -------
        LiveStats
        """
        stop = stop or threading.Event()
        t_end = time.perf_counter() + duration if duration is not None else math.inf
        poll = max(min(self.raster / 2, 0.05), 0.001)
        try:
            while not stop.is_set() and time.perf_counter() < t_end:
                if max_cycles is not None and self.stats.cycles >= max_cycles:
                    break
                msg = self.bus.recv(timeout=poll)
                if msg is None:
                    self._watchdog()
                    continue
                self.feed(msg)
            while max_cycles is None or self.stats.cycles < max_cycles:
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    break
                self.feed(msg)
            if max_cycles is None:
                self.flush()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()
        return self.report()

    def report(self) -> LiveStats:
        """Update and return :attr:`stats` (frame counters and timing percentiles)."""
        self.stats.frames = self.sorter.counts()
        self.stats.step_ms = _percentiles(np.asarray(self._step_s) * 1e3)
        self.stats.period_ms = _percentiles(np.diff(self._pub_wall) * 1e3)
        return self.stats

    def close(self) -> None:
        """Close the log files (once)."""
        if self._closed:
            return
        self._closed = True
        for logger in self._loggers.values():
            try:
                logger.stop()
            except ValueError:  # already stopped (python-can raises on a closed file)
                pass


def open_bus(interface: str, channel: str, **kwargs):
    """Open a python-can bus (``virtual``, ``socketcan``, ...).

    Raises
    ------
    TireforceError
        When the interface cannot be opened, with python-can's reason.
    """
    can, _ = _require_can()
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except Exception as exc:
        raise TireforceError(f"cannot open CAN bus {interface}:{channel} ({exc})") from None


__all__ = ["LiveNode", "LiveStats", "open_bus"]
