"""Per-sample input validation: each channel is checked, flagged and marked for bridging.

A channel of a sample is *not usable* when it is

* **missing**: the key is absent (for a required channel) or the value is NaN/inf
  (``FLAG_BITS["missing_input"]``);
* **implausible**: outside the physical range of :class:`GuardSettings`
  (``FLAG_BITS["implausible_input"]``), e.g. a wheel speed of 1000 rad/s;
* **stale**: exactly the same non-zero value for at least ``stale_time`` seconds, the
  signature of a CAN dropout that repeats the last frame (``FLAG_BITS["stale_input"]``).
  This fixed timeout is for a guard on its own (:class:`InputGuard`): the input-guard
  stage (:class:`tireforce.sensors.stage.InputGuardStage`) leaves a_x, a_y, the yaw rate
  and the wheel speeds to the fault detectors' stuck check
  (:func:`tireforce.sensors.detectors._gate_channel`), which judges a run of repeats
  against their physical references (a quiet accelerometer under a production CAN LSB of
  0.035 m/s^2 holds one value for seconds: a fixed timeout calls clean data stale). Exact
  zeros are not called stale (a car at rest reads exactly 0); steer angles and torques
  are never called stale (constant steer is normal driving).

Unusable channels are never passed on: the conditioning stage (``tireforce.conditioning``)
skips their measurement update and bridges them with the filter's prediction (wheel
speeds from the estimated wheel-centre speed, steer angles and torques held at their
last good value).

Optional channels (``u``, ``torque_*``) that a stream does not carry at all are simply
*absent*, which is not a fault.

The check runs in a numba kernel (:func:`guard_kernel`) so that the per-sample path and
the batch path of the estimator execute the same arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from tireforce.contract import WHEELS
from tireforce.types import FLAG_BITS

#: Channel order of the internal sample array (every estimator input except ``t``).
CHANNELS: tuple[str, ...] = (
    "ax",
    "ay",
    "yaw_rate",
    "delta_fl",
    "delta_fr",
    *(f"omega_{w}" for w in WHEELS),
    "u",
    *(f"torque_{w}" for w in WHEELS),
)
N_CHANNELS = len(CHANNELS)
AX, AY, YAW_RATE, DELTA_FL, DELTA_FR = 0, 1, 2, 3, 4
OMEGA = 5  # omega_fl .. omega_rr at 5..8
U_GPS = 9
TORQUE = 10  # torque_fl .. torque_rr at 10..13
REQUIRED = tuple(range(9))
OPTIONAL = tuple(range(9, N_CHANNELS))

_NAN = float("nan")
_MISSING = FLAG_BITS["missing_input"]
_STALE = FLAG_BITS["stale_input"]
_IMPLAUSIBLE = FLAG_BITS["implausible_input"]


def channel_index(name: str) -> int:
    """Index of a contract sensor column in the internal sample array."""
    return CHANNELS.index(name)


@dataclass(frozen=True, slots=True, kw_only=True)
class GuardSettings:
    """Plausibility limits and the stale timeout of the input guard.

    Attributes
    ----------
    accel_limit : float
        Largest plausible |ax|, |ay| [m/s^2] (2.5 g).
    yaw_rate_limit : float
        Largest plausible |yaw rate| [rad/s].
    steer_limit : float
        Largest plausible |road-wheel steer angle| [rad].
    wheel_speed_max, wheel_speed_min : float
        Range of plausible wheel spin speeds [rad/s] (340 rad/s = 120 m/s at 0.353 m).
    speed_max : float
        Largest plausible GPS/INS speed ``u`` [m/s].
    torque_limit : float
        Largest plausible |hub torque| [N m].
    stale_time : float
        A non-zero value repeated exactly for this long is stale [s] (the guard on its own;
        the module docstring).
    """

    accel_limit: float = 25.0
    yaw_rate_limit: float = 3.0
    steer_limit: float = 1.2
    wheel_speed_max: float = 340.0
    wheel_speed_min: float = -60.0
    speed_max: float = 100.0
    torque_limit: float = 6000.0
    stale_time: float = 0.5

    def limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lower limits, upper limits and stale-check mask per channel (``CHANNELS`` order)."""
        lo = np.empty(N_CHANNELS)
        hi = np.empty(N_CHANNELS)
        stale = np.zeros(N_CHANNELS, dtype=np.bool_)
        for i, name in enumerate(CHANNELS):
            if name in ("ax", "ay"):
                lo[i], hi[i] = -self.accel_limit, self.accel_limit
                stale[i] = True
            elif name == "yaw_rate":
                lo[i], hi[i] = -self.yaw_rate_limit, self.yaw_rate_limit
                stale[i] = True
            elif name.startswith("delta_"):
                lo[i], hi[i] = -self.steer_limit, self.steer_limit
            elif name.startswith("omega_"):
                lo[i], hi[i] = self.wheel_speed_min, self.wheel_speed_max
                stale[i] = True
            elif name == "u":
                lo[i], hi[i] = -10.0, self.speed_max
            else:  # torque
                lo[i], hi[i] = -self.torque_limit, self.torque_limit
        return lo, hi, stale

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict of the settings."""
        return asdict(self)


@njit(cache=True)
def guard_kernel(values, present, t, lo, hi, check_stale, stale_time, last_value, run_start, ok):
    """Check one sample in place; return the fault flag bits.

    Parameters
    ----------
    values : ndarray, shape (C,)
        Channel values in ``CHANNELS`` order, NaN where missing.
    present : ndarray of bool, shape (C,)
        Channels the stream carries (required channels are always present).
    t : float
        Time stamp [s].
    lo, hi : ndarray, shape (C,)
        Plausibility limits.
    check_stale : ndarray of bool, shape (C,)
        Channels subject to the stale check.
    stale_time : float
        Stale timeout [s].
    last_value, run_start : ndarray, shape (C,)
        Guard state: last value seen and the time it first appeared (updated in place).
    ok : ndarray of bool, shape (C,)
        Output: usable channels.

    Returns
    -------
    int
        Bit set of ``missing_input``, ``stale_input`` and ``implausible_input``.
    """
    flags = 0
    for i in range(values.shape[0]):
        ok[i] = False
        if not present[i]:
            continue
        v = values[i]
        if not math.isfinite(v):
            flags |= _MISSING
            continue
        if v < lo[i] or v > hi[i]:
            flags |= _IMPLAUSIBLE
            last_value[i] = v
            run_start[i] = t
            continue
        if v == last_value[i]:
            if check_stale[i] and v != 0.0 and t - run_start[i] >= stale_time:
                flags |= _STALE
                continue
        else:
            last_value[i] = v
            run_start[i] = t
        ok[i] = True
    return flags


def sample_to_array(sample: Mapping[str, float], out: np.ndarray | None = None) -> np.ndarray:
    """Read the estimator inputs of one sample into an array (``CHANNELS`` order).

    Only the whitelisted channels are read; anything else in ``sample`` (truth,
    ``true_*``) is ignored. Absent keys and non-numeric values become NaN.

    Parameters
    ----------
    sample : mapping
        Column name -> value [SI units].
    out : ndarray, optional
        Array of length ``len(CHANNELS)`` to fill.

    Returns
    -------
    ndarray
    """
    get = sample.get
    try:
        values = np.array([get(name, _NAN) for name in CHANNELS], dtype=float)
    except (TypeError, ValueError):
        values = np.empty(N_CHANNELS)
        for i, name in enumerate(CHANNELS):
            v = get(name)
            try:
                values[i] = np.nan if v is None else float(v)
            except (TypeError, ValueError):
                values[i] = np.nan
    if out is None:
        return values
    out[:] = values
    return out


class InputGuard:
    """Stateful per-sample validation of the estimator inputs.

    Parameters
    ----------
    settings : GuardSettings, optional
        Limits and stale timeout.
    present : sequence of str, optional
        Optional channels (``u``, ``torque_*``) the stream carries; by default they are
        detected from the first sample's keys.
    """

    def __init__(self, settings: GuardSettings | None = None, present=None) -> None:
        self.settings = settings or GuardSettings()
        self.lo, self.hi, self.check_stale = self.settings.limits()
        self._fixed_present = None if present is None else tuple(present)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (stale timers, detected optional channels)."""
        self.present = np.zeros(N_CHANNELS, dtype=np.bool_)
        self.present[list(REQUIRED)] = True
        self._detected = False
        if self._fixed_present is not None:
            for name in self._fixed_present:
                self.present[channel_index(name)] = True
            self._detected = True
        self.last_value = np.full(N_CHANNELS, np.nan)
        self.run_start = np.zeros(N_CHANNELS)
        self.ok = np.zeros(N_CHANNELS, dtype=np.bool_)

    def detect(self, keys) -> None:
        """Mark the optional channels found in ``keys`` as carried by the stream."""
        keys = set(keys)
        for i in OPTIONAL:
            self.present[i] = CHANNELS[i] in keys
        self._detected = True

    def check(self, values: np.ndarray, t: float) -> int:
        """Validate one sample array; ``self.ok`` tells the usable channels.

        Returns
        -------
        int
            Fault flag bits.
        """
        return int(
            guard_kernel(
                values,
                self.present,
                float(t),
                self.lo,
                self.hi,
                self.check_stale,
                self.settings.stale_time,
                self.last_value,
                self.run_start,
                self.ok,
            )
        )

    def step(self, sample: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, int]:
        """Validate one sample mapping.

        Returns
        -------
        values : ndarray
            Channel values (``CHANNELS`` order; unusable ones are *not* to be used).
        ok : ndarray of bool
            Usable channels (a copy).
        flags : int
            Fault flag bits.
        """
        if not self._detected:
            self.detect(sample.keys())
        values = sample_to_array(sample)
        t = sample.get("t", math.nan)
        flags = self.check(values, float(t) if t is not None else math.nan)
        return values, self.ok.copy(), flags
