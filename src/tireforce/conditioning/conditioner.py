"""The conditioning stage: input guard + planar EKF (S30-S33) + causal moving average (S34).

:class:`Conditioner` turns raw sensor samples into :class:`tireforce.types.ConditionedState`
(filtered accelerations, u, v, yaw rate and yaw acceleration, bridged wheel speeds and
steer angles, fault flags). ``step`` (one sample) and ``run`` (a whole DataFrame) call the
same numba kernel, so they give identical numbers.

Modes
-----
``"paper"``
    causal MA of 100 samples on the EKF's a_x, a_y (the paper's window; 0.495 s group
    delay at 10 ms).
``"default"``
    causal MA of 10 samples (0.045 s at 10 ms): the low-lag choice of design note A19.

Latency of the filtered accelerations = MA group delay + EKF lag; both are measured in
``docs/estimator.md`` and by ``benchmarks/bench_estimator.py``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numba import njit

from tireforce.conditioning.ekf import (
    A_X,
    A_Y,
    B_X,
    N_PARAMS,
    N_STATES,
    P_DT,
    RDOT,
    EKFSettings,
    initialise,
    predict,
    update,
    vehicle_geometry,
    wheel_speed_model,
)
from tireforce.conditioning.ekf import R as R_IDX
from tireforce.conditioning.ekf import U as U_IDX
from tireforce.conditioning.ekf import V as V_IDX
from tireforce.conditioning.moving_average import (
    DEFAULT_WINDOW,
    PAPER_WINDOW,
    group_delay,
    ma_mean,
    ma_push,
)
from tireforce.contract import WHEELS
from tireforce.params import load_vehicle
from tireforce.sensors.detectors import N_DETECTOR, detector_array, detector_kernel
from tireforce.sensors.guard import (
    CHANNELS,
    DELTA_FL,
    N_CHANNELS,
    OMEGA,
    TORQUE,
    U_GPS,
    GuardSettings,
    guard_kernel,
    sample_to_array,
)
from tireforce.types import FLAG_BITS, ConditionedState

# layout of the kernel output row
O_T, O_U, O_V, O_R, O_RDOT, O_AX, O_AY = range(7)
O_OMEGA = 7  # 7..10
O_STEER = 11  # 11..14
O_TORQUE = 15  # 15..18
O_FLAGS, O_AX_EKF, O_AY_EKF, O_BIAS = 19, 20, 21, 22
N_OUT = 23

#: Column names of :meth:`Conditioner.run` (in kernel-output order).
OUTPUT_COLUMNS: tuple[str, ...] = (
    "t",
    "u",
    "v",
    "yaw_rate",
    "yaw_acceleration",
    "ax",
    "ay",
    *(f"omega_{w}" for w in WHEELS),
    *(f"steer_{w}" for w in WHEELS),
    *(f"torque_{w}" for w in WHEELS),
    "flags",
    "ax_ekf",
    "ay_ekf",
    "bias_ax",
)

MODES = {"paper": PAPER_WINDOW, "default": DEFAULT_WINDOW}

_MISSING = FLAG_BITS["missing_input"]
_WARMING = FLAG_BITS["warming_up"]
_REINIT = FLAG_BITS["reinitialise"]
_MAX_DT = 0.1  # a longer gap is integrated as 0.1 s (the filter re-converges)


# layout of the packed float state of the kernels (offsets into one float64 array)
F_LAST = 0  # guard: last value per channel (C)
F_RUN = F_LAST + N_CHANNELS  # guard: time the value first appeared (C)
F_LO = F_RUN + N_CHANNELS  # plausibility limits (C)
F_HI = F_LO + N_CHANNELS
F_X = F_HI + N_CHANNELS  # EKF state (7)
F_P = F_X + N_STATES  # EKF covariance (49)
F_PRM = F_P + N_STATES * N_STATES  # EKF parameters
F_GEO = F_PRM + N_PARAMS  # geometry (11)
F_ST = F_GEO + 11  # [t_prev, n_samples, ma_position, ma_count, initialised, warmup_n, stale_time]
F_HOLD = F_ST + 7  # last good delta_fl, delta_fr, torque_fl..rr (6)
F_H = F_HOLD + 6  # work: measurement row (7)
F_WORK = F_H + N_STATES  # work (7)
F_WORK2 = F_WORK + N_STATES  # work (49)
F_STEER = F_WORK2 + N_STATES * N_STATES  # steer per wheel (4)
F_SLIP = F_STEER + 4  # work: apparent wheel slips (4)
F_ROW = F_SLIP + 4  # work: the MA input row (2)
F_DET = F_ROW + 2  # fault detectors: parameters + state (tireforce.sensors.detectors)
F_DWORK = F_DET + N_DETECTOR  # work of the detectors (8)
N_FLOAT = F_DWORK + 8
# bool state: present (C), ok (C), check_stale (C)
B_PRESENT, B_OK, B_STALE = 0, N_CHANNELS, 2 * N_CHANNELS
N_BOOL = 3 * N_CHANNELS


@njit(cache=True)
def conditioner_kernel(z, t, fs, bs, ma_buf, out):
    """One sample through guard, EKF and MA; fills ``out`` (layout ``OUTPUT_COLUMNS``).

    ``fs`` is the packed float state (offsets ``F_*``), ``bs`` the packed bool state
    (``B_*``), ``ma_buf`` the (N, 2) ring buffer of the moving average.
    """
    present = bs[B_PRESENT : B_PRESENT + N_CHANNELS]
    ok = bs[B_OK : B_OK + N_CHANNELS]
    check_stale = bs[B_STALE : B_STALE + N_CHANNELS]
    x = fs[F_X : F_X + N_STATES]
    P = fs[F_P : F_P + N_STATES * N_STATES].reshape((N_STATES, N_STATES))
    prm = fs[F_PRM : F_PRM + N_PARAMS]
    geo = fs[F_GEO : F_GEO + 11]
    st = fs[F_ST : F_ST + 7]
    hold = fs[F_HOLD : F_HOLD + 6]
    H = fs[F_H : F_H + N_STATES]
    work = fs[F_WORK : F_WORK + N_STATES]
    work2 = fs[F_WORK2 : F_WORK2 + N_STATES * N_STATES].reshape((N_STATES, N_STATES))
    steer = fs[F_STEER : F_STEER + 4]
    flags = guard_kernel(
        z,
        present,
        t,
        fs[F_LO : F_LO + N_CHANNELS],
        fs[F_HI : F_HI + N_CHANNELS],
        check_stale,
        st[6],
        fs[F_LAST : F_LAST + N_CHANNELS],
        fs[F_RUN : F_RUN + N_CHANNELS],
        ok,
    )
    flags |= detector_kernel(z, t, ok, present, fs[F_DET:F_DWORK], fs[F_DWORK : F_DWORK + 8])
    if flags & _REINIT:
        st[4] = 0.0  # a time gap: the EKF starts again from this sample
    if not math.isfinite(t):
        t = st[0] + prm[P_DT]
        flags |= _MISSING
    for k in range(2):
        if ok[DELTA_FL + k]:
            hold[k] = z[DELTA_FL + k]
    for k in range(4):
        if ok[TORQUE + k]:
            hold[2 + k] = z[TORQUE + k]
    steer[0] = hold[0]
    steer[1] = hold[1]
    steer[2] = 0.0
    steer[3] = 0.0
    if st[4] == 0.0:
        initialise(x, P, z, ok, present[U_GPS], geo)
        st[4] = 1.0
    else:
        dt = t - st[0]
        if not (dt > 0.0 and math.isfinite(dt)):
            dt = prm[P_DT]
        if dt > _MAX_DT:
            dt = _MAX_DT
        predict(x, P, dt, prm, work2)
    # bridge missing wheel speeds with the filter's prediction (prior)
    for k in range(4):
        if ok[OMEGA + k]:
            out[O_OMEGA + k] = z[OMEGA + k]
        else:
            out[O_OMEGA + k] = wheel_speed_model(x, steer, geo, k) / geo[8]
    update(x, P, z, ok, steer, prm, geo, H, work, fs[F_SLIP : F_SLIP + 4])
    st[0] = t
    st[1] += 1.0
    row = fs[F_ROW : F_ROW + 2]
    row[0] = x[A_X]
    row[1] = x[A_Y]
    ma_state = st[2:4]
    ma_push(ma_buf, ma_state, row)
    if st[1] <= st[5]:
        flags |= _WARMING
    out[O_T] = t
    out[O_U] = x[U_IDX]
    out[O_V] = x[V_IDX]
    out[O_R] = x[R_IDX]
    out[O_RDOT] = x[RDOT]
    out[O_AX] = ma_mean(ma_buf, ma_state, 0)
    out[O_AY] = ma_mean(ma_buf, ma_state, 1)
    for k in range(4):
        out[O_STEER + k] = steer[k]
        out[O_TORQUE + k] = hold[2 + k]
    out[O_FLAGS] = flags
    out[O_AX_EKF] = x[A_X]
    out[O_AY_EKF] = x[A_Y]
    out[O_BIAS] = x[B_X]


@njit(cache=True)
def conditioner_run_kernel(Z, T, fs, bs, ma_buf, OUT):
    """:func:`conditioner_kernel` over every row of ``Z`` (n, C); fills ``OUT`` (n, N_OUT)."""
    for i in range(Z.shape[0]):
        conditioner_kernel(Z[i], T[i], fs, bs, ma_buf, OUT[i])


class Conditioner:
    """Input guard + EKF + moving average, one sample at a time or over a DataFrame.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Geometry and stiffness for the wheel-speed and rear-axle models; Table 4 by default.
    mode : {"default", "paper"}
        MA window 10 (low lag) or 100 (the paper's) samples.
    dt : float, optional
        Nominal sample time [s], used when a time stamp is missing or not increasing;
        0.01 s by default.
    ekf : EKFSettings, optional
        Noise model.
    guard : GuardSettings, optional
        Plausibility limits and stale timeout of the input guard.
    ma_window : int, optional
        Overrides the window of ``mode`` [samples].
    present : sequence of str, optional
        Optional channels (``u``, ``torque_*``) the stream carries. By default detected
        from the first sample's keys (``step``) or the DataFrame's columns (``run``).

    Notes
    -----
    Reads only the whitelisted sensor channels (:data:`tireforce.contract.ESTIMATOR_INPUTS`).
    The first ``max(window, 50)`` samples carry the ``warming_up`` flag.
    """

    def __init__(
        self,
        vehicle=None,
        mode: str = "default",
        dt: float | None = None,
        *,
        ekf: EKFSettings | None = None,
        guard: GuardSettings | None = None,
        ma_window: int | None = None,
        present=None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"conditioning mode must be one of {sorted(MODES)}, got {mode!r}")
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.mode = mode
        self.window = int(ma_window) if ma_window is not None else MODES[mode]
        if self.window < 1:
            raise ValueError(f"ma_window must be >= 1, got {self.window}")
        self.dt = float(dt) if dt is not None else 0.01
        self.ekf_settings = ekf or EKFSettings()
        self.guard_settings = guard or GuardSettings()
        self.lo, self.hi, self.check_stale = self.guard_settings.limits()
        self.prm = self.ekf_settings.to_array(self.dt)
        self.geo = vehicle_geometry(self.vehicle)
        self.warmup_n = float(max(self.window, 50))
        self._fixed_present = None if present is None else tuple(present)
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Return to the initial state (a new stream)."""
        fs = np.zeros(N_FLOAT)
        fs[F_LAST : F_LAST + N_CHANNELS] = np.nan
        fs[F_LO : F_LO + N_CHANNELS] = self.lo
        fs[F_HI : F_HI + N_CHANNELS] = self.hi
        fs[F_P : F_P + N_STATES * N_STATES] = np.eye(N_STATES).ravel()
        fs[F_PRM : F_PRM + N_PARAMS] = self.prm
        fs[F_GEO : F_GEO + 11] = self.geo
        fs[F_ST + 5] = self.warmup_n
        fs[F_ST + 6] = self.guard_settings.stale_time
        fs[F_DET:F_DWORK] = detector_array(self.vehicle)
        self._fs = fs
        bs = np.zeros(N_BOOL, dtype=np.bool_)
        bs[B_STALE : B_STALE + N_CHANNELS] = self.check_stale
        self._bs = bs
        self.present = bs[B_PRESENT : B_PRESENT + N_CHANNELS]
        self.ok = bs[B_OK : B_OK + N_CHANNELS]
        self.present[:U_GPS] = True
        self._detected = False
        self._has_torque = False
        if self._fixed_present is not None:
            self._set_present(self._fixed_present)
        self.ma_buf = np.zeros((self.window, 2))
        self._out = np.zeros(N_OUT)
        self._z = np.empty(N_CHANNELS)

    @property
    def x(self) -> np.ndarray:
        """EKF state [u, v, r, r_dot, a_x, a_y, b_x] (a view)."""
        return self._fs[F_X : F_X + N_STATES]

    @property
    def P(self) -> np.ndarray:
        """EKF covariance (a view)."""
        return self._fs[F_P : F_P + N_STATES * N_STATES].reshape(N_STATES, N_STATES)

    def _set_present(self, names) -> None:
        names = set(names)
        for i in range(U_GPS, N_CHANNELS):
            self.present[i] = CHANNELS[i] in names
        self._detected = True
        self._has_torque = bool(self.present[TORQUE : TORQUE + 4].all())

    @property
    def has_torque(self) -> bool:
        """Whether the stream carries all four hub torques."""
        return self._has_torque

    @property
    def group_delay(self) -> float:
        """Analytic group delay of the moving average, (N-1) dt / 2 [s]."""
        return group_delay(self.window, self.dt)

    # ----------------------------------------------------------------- kernels
    def step_array(self, z: np.ndarray, t: float) -> np.ndarray:
        """One sample given as a channel array (``tireforce.sensors.CHANNELS`` order).

        Returns
        -------
        ndarray, shape (N_OUT,)
            The kernel output row (an internal buffer: copy it to keep it).
        """
        conditioner_kernel(z, t, self._fs, self._bs, self.ma_buf, self._out)
        return self._out

    def step(self, sample: Mapping[str, float]) -> ConditionedState:
        """Condition one sample (a mapping of contract sensor columns to SI values).

        Missing keys or NaN mean "no measurement": the channel is flagged and bridged.
        """
        if not self._detected:
            self._set_present(sample.keys())
        z = sample_to_array(sample, self._z)
        t = sample.get("t", math.nan)
        try:
            t = float(t)
        except (TypeError, ValueError):
            t = math.nan
        return self.state_from_row(self.step_array(z, t))

    def state_from_row(self, o: np.ndarray) -> ConditionedState:
        """Build a :class:`ConditionedState` from one kernel output row."""
        v = o.tolist()
        return ConditionedState(
            v[O_T],
            v[O_U],
            v[O_V],
            v[O_R],
            v[O_RDOT],
            v[O_AX],
            v[O_AY],
            o[O_OMEGA : O_OMEGA + 4].copy(),
            o[O_STEER : O_STEER + 4].copy(),
            o[O_TORQUE : O_TORQUE + 4].copy() if self._has_torque else None,
            int(v[O_FLAGS]),
        )

    # ----------------------------------------------------------------- batch
    @staticmethod
    def sensor_arrays(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """The whitelisted sensor channels of ``df`` as arrays.

        Returns
        -------
        Z : ndarray, shape (n, C)
            Channel values (``CHANNELS`` order), NaN for absent channels.
        T : ndarray, shape (n,)
            Time stamps [s] (NaN where missing).
        present : list of str
            The channels ``df`` carries.
        """
        n = len(df)
        Z = np.full((n, N_CHANNELS), np.nan)
        present = []
        for i, name in enumerate(CHANNELS):
            if name in df.columns:
                Z[:, i] = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
                present.append(name)
        if "t" in df.columns:
            T = pd.to_numeric(df["t"], errors="coerce").to_numpy(dtype=float, copy=True)
        else:
            T = np.full(n, np.nan)
        return np.ascontiguousarray(Z), T, present

    def run_arrays(self, Z: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Continue the stream over arrays; returns the kernel output rows (n, N_OUT)."""
        OUT = np.empty((Z.shape[0], N_OUT))
        conditioner_run_kernel(
            np.ascontiguousarray(Z, dtype=float),
            np.asarray(T, float),
            self._fs,
            self._bs,
            self.ma_buf,
            OUT,
        )
        return OUT

    def run(self, df: pd.DataFrame) -> pd.DataFrame:
        """Condition a whole recording (resets first); identical to stepping every row.

        Parameters
        ----------
        df : DataFrame
            Contract dataset; only the sensor columns are read.

        Returns
        -------
        DataFrame
            Columns :data:`OUTPUT_COLUMNS` (torque columns only when the data has them;
            ``flags`` as int).
        """
        self.reset()
        Z, T, present = self.sensor_arrays(df)
        if self._fixed_present is None:
            self._set_present(present)
        OUT = self.run_arrays(Z, T)
        return self.frame_from_rows(OUT)

    def frame_from_rows(self, OUT: np.ndarray) -> pd.DataFrame:
        """DataFrame of kernel output rows."""
        out = pd.DataFrame(OUT, columns=list(OUTPUT_COLUMNS))
        out["flags"] = out["flags"].astype(np.int64)
        if not self.has_torque:
            out = out.drop(columns=[f"torque_{w}" for w in WHEELS])
        return out

    def __repr__(self) -> str:
        return f"Conditioner(mode={self.mode!r}, window={self.window}, dt={self.dt})"
