"""The conditioning stage: input guard + planar EKF (S30-S33) + causal moving average (S34).

:class:`Conditioner` turns raw sensor samples into :class:`tireforce.types.ConditionedState`
(filtered accelerations, u, v, yaw rate and yaw acceleration, bridged wheel speeds and
steer angles, fault flags). ``step`` (one sample) and ``run`` (a whole DataFrame) call the
same numba kernel, so they give identical numbers.

Modes
-----
``"paper"``
    causal MA over 1 s on the EKF's a_x, a_y (the paper's 100 samples at 10 ms; 0.495 s
    group delay at 10 ms).
``"default"``
    causal MA over 0.1 s (10 samples at 10 ms, 0.045 s group delay): the low-lag choice
    of design note A19.

The windows are time spans (:func:`~tireforce.conditioning.moving_average.ma_mean_timed`)
and the EKF's measurement noises densities (:data:`~tireforce.conditioning.ekf.
REFERENCE_DT`), so 50, 100 and 200 Hz input get the same filters; the ``warming_up``
flag lasts max(span, 0.5 s).

Latency of the filtered accelerations = MA group delay + EKF lag.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tireforce.chain import Call, First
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
    DEFAULT_SPAN,
    PAPER_SPAN,
    ma_mean_timed,
    ma_push_timed,
    span_group_delay,
    timed_capacity,
)
from tireforce.contract import WHEELS
from tireforce.nrt import borrowed
from tireforce.params import load_vehicle
from tireforce.sensors.guard import (
    CHANNELS,
    DELTA_FL,
    N_CHANNELS,
    OMEGA,
    TORQUE,
    U_GPS,
    GuardSettings,
    sample_to_array,
)
from tireforce.sensors.stage import InputGuardStage
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS, ConditionedState

if TYPE_CHECKING:  # pandas only for the frames of `run` (the stream passes column arrays)
    import pandas as pd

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

#: Moving-average span of each mode [s].
MODES = {"paper": PAPER_SPAN, "default": DEFAULT_SPAN}
#: The ``warming_up`` flag lasts at least this long [s] (50 samples at 10 ms).
WARMUP_TIME = 0.5

_WARMING = FLAG_BITS["warming_up"]
_REINIT = FLAG_BITS["reinitialise"]
_MAX_DT = 0.1  # a longer gap is integrated as 0.1 s (the filter re-converges)


# layout of the packed float state of the filter (offsets into one float64 array)
F_X = 0  # EKF state (7)
F_P = F_X + N_STATES  # EKF covariance (49)
F_PRM = F_P + N_STATES * N_STATES  # EKF parameters
F_GEO = F_PRM + N_PARAMS  # geometry (11)
F_ST = F_GEO + 11  # [t_start, n_samples, unused, ma_span, initialised, warmup_s]
F_HOLD = F_ST + 6  # last good delta_fl, delta_fr, torque_fl..rr (6)
F_H = F_HOLD + 6  # work: measurement row (7)
F_WORK = F_H + N_STATES  # work (7)
F_WORK2 = F_WORK + N_STATES  # work (49)
F_STEER = F_WORK2 + N_STATES * N_STATES  # steer per wheel (4)
F_SLIP = F_STEER + 4  # work: apparent wheel slips (4)
F_ROW = F_SLIP + 4  # work: the MA input row (2)
F_MA = F_ROW + 2  # timed MA state: position, count, last stamp (3)
N_FLOAT = F_MA + 3


@njit(cache=True)
def filter_kernel(z, ok, t, dt, flags, has_u, fs, ma_buf, out):
    """One guarded sample through the EKF (S30-S33) and the MA (S34); fills ``out``.

    ``z``/``ok`` are the channel values and the guard's usable mask, ``t``/``dt`` the
    repaired time stamp and its step [s], ``flags`` the guard's bits; ``fs`` is the packed
    float state (offsets ``F_*``), ``ma_buf`` the (N, 2) ring buffer of the moving average.
    ``out`` has the layout :data:`OUTPUT_COLUMNS`; ``ma_buf`` (capacity, 3) holds time
    stamp, a_x, a_y of the timed window (span in ``fs[F_MA + 3]``).
    """
    x = fs[F_X : F_X + N_STATES]
    P = fs[F_P : F_P + N_STATES * N_STATES].reshape((N_STATES, N_STATES))
    prm = fs[F_PRM : F_PRM + N_PARAMS]
    geo = fs[F_GEO : F_GEO + 11]
    st = fs[F_ST : F_ST + 6]
    hold = fs[F_HOLD : F_HOLD + 6]
    H = fs[F_H : F_H + N_STATES]
    work = fs[F_WORK : F_WORK + N_STATES]
    work2 = fs[F_WORK2 : F_WORK2 + N_STATES * N_STATES].reshape((N_STATES, N_STATES))
    steer = fs[F_STEER : F_STEER + 4]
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
    if flags & _REINIT:
        st[4] = 0.0  # a time gap (input guard): the EKF starts again from this sample
    # the step [s]: the nominal one on the first sample, a repaired or missing step
    h = dt if (dt > 0.0 and math.isfinite(dt)) else prm[P_DT]
    if h > _MAX_DT:
        h = _MAX_DT
    if st[1] == 0.0:
        st[0] = t  # the stream's first time stamp (the warm-up is counted from it)
    if st[4] == 0.0:
        initialise(x, P, z, ok, has_u, geo)
        st[4] = 1.0
        h = prm[P_DT]
    else:
        predict(x, P, h, prm, work2)
    # bridge missing wheel speeds with the filter's prediction (prior)
    for k in range(4):
        if ok[OMEGA + k]:
            out[O_OMEGA + k] = z[OMEGA + k]
        else:
            out[O_OMEGA + k] = wheel_speed_model(x, steer, geo, k) / geo[8]
    update(x, P, z, ok, steer, prm, geo, H, work, fs[F_SLIP : F_SLIP + 4], h)
    st[1] += 1.0
    row = fs[F_ROW : F_ROW + 2]
    row[0] = x[A_X]
    row[1] = x[A_Y]
    ma_state = fs[F_MA : F_MA + 3]
    ma_push_timed(ma_buf, ma_state, t, row)
    if t - st[0] + 0.5 * h < st[5]:
        flags |= _WARMING
    out[O_T] = t
    out[O_U] = x[U_IDX]
    out[O_V] = x[V_IDX]
    out[O_R] = x[R_IDX]
    out[O_RDOT] = x[RDOT]
    out[O_AX] = ma_mean_timed(ma_buf, ma_state, t, h, st[3], 0)
    out[O_AY] = ma_mean_timed(ma_buf, ma_state, t, h, st[3], 1)
    for k in range(4):
        out[O_STEER + k] = steer[k]
        out[O_TORQUE + k] = hold[2 + k]
    out[O_FLAGS] = flags
    out[O_AX_EKF] = x[A_X]
    out[O_AY_EKF] = x[A_Y]
    out[O_BIAS] = x[B_X]


@njit(cache=True)
def filter_run_kernel(Z, OK, T, DT, FLAGS, has_u, fs, ma_buf, OUT):
    """:func:`filter_kernel` over every row."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    Z, OK, T, DT = borrowed(Z), borrowed(OK), borrowed(T), borrowed(DT)
    FLAGS, fs, ma_buf, OUT = borrowed(FLAGS), borrowed(fs), borrowed(ma_buf), borrowed(OUT)
    for i in range(Z.shape[0]):
        filter_kernel(Z[i], OK[i], T[i, 0], DT[i, 0], FLAGS[i, 0], has_u, fs, ma_buf, OUT[i])


class ConditioningStage(Stage):
    """The conditioning stage: planar EKF with wheel-speed fusion + causal moving average.

    Reads the guard's fields (``z``, ``ok``, ``t``, ``dt``, ``flags``) and writes
    ``conditioned`` (layout :data:`OUTPUT_COLUMNS`: t, u, v, yaw rate and acceleration,
    filtered a_x and a_y, bridged wheel speeds, held steer angles and torques, flags with
    ``warming_up`` added during the first max(span, :data:`WARMUP_TIME`) seconds).

    Parameters
    ----------
    vehicle : VehicleParams
    span : float
        Moving-average window, a time span [s] (:data:`MODES`).
    dt : float
        Nominal sample time, used for a missing or repaired step [s].
    ekf : EKFSettings, optional
    """

    name = "conditioning"
    reads = ("z", "ok", "t", "dt", "flags")
    writes = {"conditioned": (N_OUT, float)}

    def __init__(self, vehicle, span: float, dt: float = 0.01, ekf=None) -> None:
        self.vehicle = vehicle
        self.span = float(span)
        self._capacity = timed_capacity(self.span)
        self.dt = float(dt)
        self.ekf_settings = ekf or EKFSettings()
        self.has_u = False
        self.reset()

    def reset(self) -> None:
        """A new stream: identity covariance, empty average."""
        fs = np.zeros(N_FLOAT)
        fs[F_P : F_P + N_STATES * N_STATES] = np.eye(N_STATES).ravel()
        fs[F_PRM : F_PRM + N_PARAMS] = self.ekf_settings.to_array(self.dt)
        fs[F_GEO : F_GEO + 11] = vehicle_geometry(self.vehicle)
        fs[F_ST + 3] = self.span
        fs[F_ST + 5] = max(self.span, WARMUP_TIME)
        self.fs = fs
        self.ma_buf = np.zeros((self._capacity, 3))

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(filter_kernel, (s["z"], s["ok"], First(s["t"]), First(s["dt"]),
                                    First(s["flags"]), self.has_u, self.fs, self.ma_buf,
                                    s["conditioned"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        filter_run_kernel(
            S["z"],
            S["ok"],
            S["t"],
            S["dt"],
            S["flags"],
            self.has_u,
            self.fs,
            self.ma_buf,
            S["conditioned"],
        )


def _numeric(x) -> np.ndarray:
    """A column as a new float array: a numeric array as it is, else (a Series, text)
    ``pandas.to_numeric(errors="coerce")``: what is not a number reads NaN."""
    if isinstance(x, np.ndarray) and x.dtype.kind in "biuf":
        return x.astype(float)
    import pandas as pd

    return pd.to_numeric(x, errors="coerce").to_numpy(dtype=float, copy=True)


class Conditioner:
    """Input guard + EKF + moving average, one sample at a time or over a DataFrame.

    The composition of :class:`tireforce.sensors.stage.InputGuardStage` and
    :class:`ConditioningStage` for use outside the estimator (baselines, studies).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Geometry and stiffness for the wheel-speed and rear-axle models; Table 4 by default.
    mode : {"default", "paper"}
        MA window 0.1 s (low lag) or 1 s (the paper's 100 samples at 10 ms).
    dt : float, optional
        Nominal sample time [s], used when a time stamp is missing or not increasing;
        0.01 s by default.
    ekf : EKFSettings, optional
        Noise model.
    guard : GuardSettings, optional
        Plausibility limits and stale timeout of the input guard.
    ma_window : int, optional
        Overrides the window of ``mode`` [samples at the nominal ``dt``]; the window is the
        time span ``ma_window * dt`` at any sample rate.
    present : sequence of str, optional
        Optional channels (``u``, ``torque_*``) the stream carries. By default detected
        from the first sample's keys (``step``) or the DataFrame's columns (``run``).

    Notes
    -----
    Reads only the whitelisted sensor channels (:data:`tireforce.contract.ESTIMATOR_INPUTS`).
    The first max(span, 0.5 s) carry the ``warming_up`` flag.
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
        self.dt = float(dt) if dt is not None else 0.01
        if ma_window is not None and int(ma_window) < 1:
            raise ValueError(f"ma_window must be >= 1, got {ma_window}")
        self.span = int(ma_window) * self.dt if ma_window is not None else MODES[mode]
        self.window = int(round(self.span / self.dt))  # samples at the nominal dt
        self.guard = InputGuardStage(guard, self.dt, self.vehicle)
        self.filter = ConditioningStage(self.vehicle, self.span, self.dt, ekf)
        self._fixed_present = None if present is None else tuple(present)
        self.stages = (self.guard, self.filter)
        self.reset()

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Return to the initial state (a new stream)."""
        self._detected = False
        self._has_torque = False
        self.guard.present[U_GPS:] = False
        for st in self.stages:
            st.reset()
        if self._fixed_present is not None:
            self._set_present(self._fixed_present)
        self._s = allocate_sample()

    @property
    def x(self) -> np.ndarray:
        """EKF state [u, v, r, r_dot, a_x, a_y, b_x] (a view)."""
        return self.filter.fs[F_X : F_X + N_STATES]

    @property
    def P(self) -> np.ndarray:
        """EKF covariance (a view)."""
        return self.filter.fs[F_P : F_P + N_STATES * N_STATES].reshape(N_STATES, N_STATES)

    def _set_present(self, names) -> None:
        self.guard.set_present(names)
        self.filter.has_u = bool(self.guard.present[U_GPS])
        self._detected = True
        self._has_torque = bool(self.guard.present[TORQUE : TORQUE + 4].all())

    @property
    def has_torque(self) -> bool:
        """Whether the stream carries all four hub torques."""
        return self._has_torque

    @property
    def group_delay(self) -> float:
        """Analytic group delay of the moving average at the nominal dt, (T - dt) / 2 [s]."""
        return span_group_delay(self.span, self.dt)

    # ----------------------------------------------------------------- kernels
    def step_array(self, z: np.ndarray, t: float) -> np.ndarray:
        """One sample given as a channel array (``tireforce.sensors.CHANNELS`` order).

        Returns
        -------
        ndarray, shape (N_OUT,)
            The kernel output row (an internal buffer: copy it to keep it).
        """
        s = self._s
        s["z"][:] = z
        s["t_in"][0] = t
        self.guard.step(s)
        self.filter.step(s)
        return s["conditioned"]

    def step(self, sample: Mapping[str, float]) -> ConditionedState:
        """Condition one sample (a mapping of contract sensor columns to SI values).

        Missing keys or NaN mean "no measurement": the channel is flagged and bridged.
        """
        if not self._detected:
            self._set_present(sample.keys())
        return self.state_from_row(self.step_array(sample_to_array(sample), sample_time(sample)))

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
    def sensor_arrays(df) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """The whitelisted sensor channels of ``df`` as arrays.

        Parameters
        ----------
        df : DataFrame or mapping of column name -> 1-D array
            A recording (non-numeric values read as NaN).

        Returns
        -------
        Z : ndarray, shape (n, C)
            Channel values (``CHANNELS`` order), NaN for absent channels.
        T : ndarray, shape (n,)
            Time stamps [s] (NaN where missing).
        present : list of str
            The channels ``df`` carries.
        """
        cols = {c: _numeric(df[c]) for c in (*CHANNELS, "t") if c in df}
        if cols:
            n = len(next(iter(cols.values())))
        else:
            n = 0 if isinstance(df, Mapping) else len(df)
        Z = np.full((n, N_CHANNELS), np.nan)
        present = []
        for i, name in enumerate(CHANNELS):
            if name in cols:
                Z[:, i] = cols[name]
                present.append(name)
        T = cols["t"] if "t" in cols else np.full(n, np.nan)
        return np.ascontiguousarray(Z), T, present

    def run_arrays(self, Z: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Continue the stream over arrays; returns the kernel output rows (n, N_OUT)."""
        S = allocate_recording(np.ascontiguousarray(Z, dtype=float), T)
        self.guard.run(S)
        self.filter.run(S)
        return S["conditioned"]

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
        import pandas as pd

        out = pd.DataFrame(OUT, columns=list(OUTPUT_COLUMNS))
        out["flags"] = out["flags"].astype(np.int64)
        if not self.has_torque:
            out = out.drop(columns=[f"torque_{w}" for w in WHEELS])
        return out

    def __repr__(self) -> str:
        return f"Conditioner(mode={self.mode!r}, span={self.span:g} s, dt={self.dt})"


#: The raw input fields of the estimator's per-sample state: channel values, time stamp.
INPUT_FIELDS = {"z": (N_CHANNELS, float), "t_in": (1, float)}
_COND_FIELDS = {**INPUT_FIELDS, **InputGuardStage.writes, **ConditioningStage.writes}


def sample_time(sample: Mapping[str, float]) -> float:
    """The time stamp of a sample mapping [s] (NaN when absent or not numeric)."""
    t = sample.get("t", math.nan)
    try:
        return float(t)
    except (TypeError, ValueError):
        return math.nan


def allocate_sample() -> dict[str, np.ndarray]:
    """Per-sample buffers of the input, guard and conditioning fields."""
    return {k: np.zeros(w, dtype=d) for k, (w, d) in _COND_FIELDS.items()}


def allocate_recording(Z: np.ndarray, T: np.ndarray) -> dict[str, np.ndarray]:
    """Recording arrays of the input, guard and conditioning fields (inputs filled)."""
    n = Z.shape[0]
    S = {k: np.zeros((n, w), dtype=d) for k, (w, d) in _COND_FIELDS.items()}
    S["z"] = Z
    S["t_in"] = np.asarray(T, float).reshape(n, 1)
    return S
