"""The input-guard stage: per-sample validation of the sensor channels, time-stamp repair.

Wraps :func:`tireforce.sensors.guard.guard_kernel` (missing, non-finite, implausible and
stale channels) in the stage protocol (:mod:`tireforce.stage`). Further per-sample
detectors are called from :func:`input_guard_kernel`, OR-ing their bits into the flags
and clearing ``ok`` of the channels they reject; the conditioning then bridges those.

Fields: reads ``z`` (channel values, ``CHANNELS`` order, NaN = no measurement) and
``t_in`` (the time stamp as given); writes ``ok`` (usable channels), ``t`` (the time
stamp, a missing one replaced by the previous plus the nominal sample time), ``dt``
(t minus the previous sample's t [s]) and ``flags`` (fault bits of
:data:`tireforce.types.FLAG_BITS`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call, First
from tireforce.nrt import borrowed
from tireforce.sensors.detectors import (
    GATED,
    N_DETECTOR_WORK,
    DetectorSettings,
    detector_array,
    detector_kernel,
)
from tireforce.sensors.guard import CHANNELS, N_CHANNELS, U_GPS, GuardSettings, guard_kernel
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_MISSING = FLAG_BITS["missing_input"]
_STAND = FLAG_BITS["standstill"]
_REINIT = FLAG_BITS["reinitialise"]
C = N_CHANNELS
# float state: last value (C), run start (C), lo (C), hi (C), t_prev, stale_time, dt_nominal,
# at rest (1: the previous row was a standstill)
G_LAST, G_RUN, G_LO, G_HI = 0, C, 2 * C, 3 * C
G_TPREV, G_STALE, G_DT, G_REST = 4 * C, 4 * C + 1, 4 * C + 2, 4 * C + 3
N_GUARD_FLOAT = 4 * C + 4
# bool state: present (C), check_stale (C)
N_GUARD_BOOL = 2 * C


@njit(cache=True)
def input_guard_kernel(z, t, gf, gb, gd, gw, ok, t_out, dt_out, flags):
    """One sample: validate ``z`` (fills ``ok``), repair ``t``, write the fault bits.

    ``gf``/``gb`` are the packed float/bool state (offsets ``G_*``), ``gd``/``gw`` the
    fault detectors' packed parameters + state and work (:mod:`tireforce.sensors.detectors`).
    """
    f = guard_kernel(
        z,
        gb[0:C],
        t,
        gf[G_LO : G_LO + C],
        gf[G_HI : G_HI + C],
        gb[C : 2 * C],
        gf[G_STALE],
        gf[G_LAST : G_LAST + C],
        gf[G_RUN : G_RUN + C],
        ok,
    )
    # the fault detectors: time gaps, spikes, stuck channels, dead wheel-speed sensors,
    # bias steps, unit changes, standstill, reversing (may rescale z, clears ok[k])
    f |= detector_kernel(z, t, ok, gb[0:C], gd, gw)
    # the drive-off: the first row after a standstill re-initialises the downstream filters
    # (their rest state says nothing about the motion; a recording may also start to move
    # with a jump)
    if f & _STAND:
        gf[G_REST] = 1.0
    elif gf[G_REST] > 0.5:
        f |= _REINIT
        gf[G_REST] = 0.0
    if not math.isfinite(t):
        t = gf[G_TPREV] + gf[G_DT]
        f |= _MISSING
    t_out[0] = t
    dt_out[0] = t - gf[G_TPREV]
    gf[G_TPREV] = t
    flags[0] = f


@njit(cache=True)
def input_guard_run_kernel(Z, T, gf, gb, gd, gw, OK, T_OUT, DT_OUT, FLAGS):
    """:func:`input_guard_kernel` over every row."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    Z, T, gf, gb = borrowed(Z), borrowed(T), borrowed(gf), borrowed(gb)
    gd, gw, OK, T_OUT = borrowed(gd), borrowed(gw), borrowed(OK), borrowed(T_OUT)
    DT_OUT, FLAGS = borrowed(DT_OUT), borrowed(FLAGS)
    for i in range(Z.shape[0]):
        input_guard_kernel(Z[i], T[i, 0], gf, gb, gd, gw, OK[i], T_OUT[i], DT_OUT[i], FLAGS[i])


class InputGuardStage(Stage):
    """The input guard as a stage.

    Parameters
    ----------
    settings : GuardSettings, optional
        Plausibility limits and stale timeout.
    dt : float
        Nominal sample time [s], used for a missing time stamp.
    vehicle : VehicleParams, optional
        Geometry for the fault detectors' kinematic checks (Table 4 by default).
    """

    name = "guard"
    reads = ("z", "t_in")
    writes = {"ok": (C, np.bool_), "t": (1, float), "dt": (1, float), "flags": (1, np.int64)}

    def __init__(
        self, settings: GuardSettings | None = None, dt: float = 0.01, vehicle=None
    ) -> None:
        self.settings = settings or GuardSettings()
        self.dt = float(dt)
        self.vehicle = vehicle
        self.present = np.zeros(C, dtype=np.bool_)
        self.present[:U_GPS] = True
        self.reset()

    def reset(self) -> None:
        """Forget the stream's history (last values, stale timers, previous time)."""
        lo, hi, stale = self.settings.limits()
        # the detectors' stuck check judges these channels' runs of repeats against their
        # physical references (:func:`tireforce.sensors.detectors._gate_channel`); the
        # guard's fixed ``stale_time`` is left to the others (none of the stale-checked
        # channels today)
        stale[list(GATED)] = False
        gf = np.zeros(N_GUARD_FLOAT)
        gf[G_LAST : G_LAST + C] = np.nan
        gf[G_LO : G_LO + C] = lo
        gf[G_HI : G_HI + C] = hi
        gf[G_STALE] = self.settings.stale_time
        gf[G_DT] = self.dt
        self.gf = gf
        self.gb = np.zeros(N_GUARD_BOOL, dtype=np.bool_)
        self.gb[C:] = stale
        self.gb[:C] = self.present
        if self.vehicle is None:
            from tireforce.params import load_vehicle

            self.vehicle = load_vehicle()
        self.gd = detector_array(
            self.vehicle, DetectorSettings(steer_limit=self.settings.steer_limit)
        )
        self.gw = np.zeros(N_DETECTOR_WORK)

    def set_present(self, names) -> None:
        """Mark the optional channels (``u``, ``torque_*``) the stream carries."""
        names = set(names)
        for i in range(U_GPS, C):
            self.present[i] = CHANNELS[i] in names
        self.gb[:C] = self.present

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(input_guard_kernel, (s["z"], First(s["t_in"]), self.gf, self.gb, self.gd,
                                         self.gw, s["ok"], s["t"], s["dt"], s["flags"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        input_guard_run_kernel(
            S["z"],
            S["t_in"],
            self.gf,
            self.gb,
            self.gd,
            self.gw,
            S["ok"],
            S["t"],
            S["dt"],
            S["flags"],
        )


__all__ = ["InputGuardStage", "input_guard_kernel", "input_guard_run_kernel"]
