"""The physics floor: ten lines of textbook physics, no learning, beside every table.

The reference that every method must beat (issue 11). It reads the contract's sensor columns
only, through its own causal first-order low-pass (time constant :data:`FLOOR_TIME_CONSTANT`,
fixed a priori and never tuned), and nothing of the estimator's conditioning, so its scores do
not move when the estimator changes:

* Fz: static load + steady load transfer from the low-passed measured a_x, a_y
  (:func:`tireforce.physics.vertical_loads`, paper Eq. 16 / S29);
* Fy: axle forces from the planar equations,
  F_yf = (b m a_y + I_z r_dot) / L and F_yr = (a m a_y - I_z r_dot) / L,
  split left/right in proportion to the floor's Fz;
* Fx: each wheel's spin equation (T - I_w omega_dot) / R with the hub torque T; without hub
  torques, m a_x split over the four wheels in proportion to the floor's Fz;
* mu = 0.85 always (flag ``mu_unobservable``), road type always ``dry_asphalt``.

r_dot and omega_dot are the backward differences of the low-passed signals, low-passed once more
with the same time constant. A missing or non-finite sample holds the filter (and raises
``missing_input`` on that row).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numba import njit

from tireforce.baselines.frames import constant_mu_frame
from tireforce.contract import WHEELS
from tireforce.params import load_vehicle
from tireforce.physics import load_transfer_ratio, vertical_loads
from tireforce.physics.load_transfer import ROLLOVER_LTR_LIMIT
from tireforce.types import FLAG_BITS, Estimate

#: Low-pass time constant of the floor's measured signals [s] (chosen a priori, not tuned).
FLOOR_TIME_CONSTANT = 0.05
FLOOR_MU = 0.85
FLOOR_ROAD = "dry_asphalt"
#: One-sigma reported with the constant mu: the spread between ice and dry asphalt [-].
FLOOR_MU_SIGMA = 0.3

#: Filtered channels, in kernel column order; the last five are also differentiated.
_FILTERED = ("ax", "ay", "yaw_rate", *(f"omega_{w}" for w in WHEELS))
_REQUIRED = ("t", *_FILTERED)
_TORQUES = tuple(f"torque_{w}" for w in WHEELS)
_N = len(_FILTERED)


@njit(cache=True)
def lowpass_run(T, X, tau, state, Y, D):
    """Causal first-order low-pass of every column of ``X`` and of its time derivative.

    y_k = y_{k-1} + (1 - exp(-dt/tau)) (x_k - y_{k-1});
    d_k = d_{k-1} + (1 - exp(-dt/tau)) ((y_k - y_{k-1}) / dt - d_{k-1}).

    Parameters
    ----------
    T : ndarray, shape (n,)
        Time stamps [s].
    X : ndarray, shape (n, k)
        Raw signals (NaN: no sample; the filter holds).
    tau : float
        Time constant [s].
    state : ndarray, shape (3 k + 1,)
        [y (k), d (k), started (k), t_prev]; updated in place (all zeros: a fresh stream).
    Y, D : ndarray, shape (n, k)
        Filtered signals and their filtered derivatives [unit/s] (outputs).
    """
    k = X.shape[1]
    for i in range(X.shape[0]):
        t = T[i]
        t_prev = state[3 * k]
        dt = t - t_prev
        for j in range(k):
            x = X[i, j]
            y = state[j]
            d = state[k + j]
            if math.isfinite(x):
                if state[2 * k + j] < 0.5:
                    state[j] = x
                    state[k + j] = 0.0
                    state[2 * k + j] = 1.0
                elif dt > 0.0:
                    a = 1.0 - math.exp(-dt / tau)
                    y_new = y + a * (x - y)
                    state[k + j] = d + a * ((y_new - y) / dt - d)
                    state[j] = y_new
            Y[i, j] = state[j] if state[2 * k + j] > 0.5 else math.nan
            D[i, j] = state[k + j]
        if math.isfinite(t):
            state[3 * k] = t


def floor_forces(ax, ay, yaw_acc, omega_dot, torque, vehicle):
    """Fx, Fy, Fz of the physics floor from its filtered signals.

    Parameters
    ----------
    ax, ay : ndarray, shape (n,)
        Low-passed measured accelerations [m/s^2].
    yaw_acc : ndarray, shape (n,)
        Yaw acceleration [rad/s^2].
    omega_dot : ndarray, shape (n, 4)
        Wheel spin accelerations [rad/s^2].
    torque : ndarray, shape (n, 4) or None
        Hub torques [N m]; ``None``: split m a_x by load.
    vehicle : VehicleParams

    Returns
    -------
    fx, fy, fz : ndarray, shape (n, 4)
        Forces per wheel [N].
    """
    fz = vertical_loads(ax, ay, vehicle)
    m, iz, a, b = vehicle.mass, vehicle.yaw_inertia, vehicle.a, vehicle.b
    l = vehicle.wheelbase
    fy_front = (b * m * ay + iz * yaw_acc) / l
    fy_rear = (a * m * ay - iz * yaw_acc) / l
    fy = np.empty_like(fz)
    for axle, total in ((slice(0, 2), fy_front), (slice(2, 4), fy_rear)):
        fy[:, axle] = total[:, None] * _share(fz[:, axle])
    if torque is not None:
        fx = (torque - vehicle.wheel_inertia * omega_dot) / vehicle.wheel_radius
    else:
        fx = (m * ax)[:, None] * _share(fz)
    return fx, fy, fz


def _share(fz):
    """Each wheel's share of the summed (non-negative) load of its group; equal shares at 0."""
    w = np.maximum(fz, 0.0)
    total = w.sum(axis=1, keepdims=True)
    return np.where(total > 0, w / np.where(total > 0, total, 1.0), 1.0 / fz.shape[1])


class PhysicsFloor:
    """The physics floor (see the module docstring): ``fit`` learns nothing.

    Offers the estimator's streaming interface (``reset``, ``step``, ``predict``; ``predict``
    equals stepping every row).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default.
    time_constant : float, optional
        Low-pass time constant [s].
    """

    name = "floor"
    label = "physics floor: Eq. 16 from low-passed a_x, a_y; planar axle Fy; wheel-spin Fx"

    def __init__(self, vehicle=None, time_constant: float = FLOOR_TIME_CONSTANT) -> None:
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.time_constant = time_constant
        self.reset()

    def fit(self, datasets=None):
        """Nothing to learn; returns ``self``."""
        return self

    def reset(self) -> None:
        """Start a new stream."""
        self._state = np.zeros(3 * _N + 1)
        self._torque = np.full(4, np.nan)

    def _run(self, T, X, torque):
        n = len(T)
        Y, D = np.empty((n, _N)), np.empty((n, _N))
        lowpass_run(T, X, float(self.time_constant), self._state, Y, D)
        missing = ~np.all(np.isfinite(X), axis=1) | ~np.isfinite(T)
        if torque is not None:
            missing |= ~np.all(np.isfinite(torque), axis=1)
            torque = self._hold(torque)
        # before the first finite sample the filter has nothing: report the static state
        Y = np.where(np.isfinite(Y), Y, 0.0)
        fx, fy, fz = floor_forces(Y[:, 0], Y[:, 1], D[:, 2], D[:, 3:], torque, self.vehicle)
        ltr = load_transfer_ratio(fz)
        flags = np.full(n, FLAG_BITS["mu_unobservable"], dtype=np.int64)
        flags |= np.where(missing, FLAG_BITS["missing_input"], 0)
        flags |= np.where(np.abs(ltr) > ROLLOVER_LTR_LIMIT, FLAG_BITS["rollover_risk"], 0)
        return fx, fy, fz, ltr, flags

    def _hold(self, torque):
        """Hub torques with a non-finite sample replaced by the last finite one (0 at first)."""
        out = np.empty_like(torque)
        last = self._torque
        for i in range(len(torque)):
            row = torque[i]
            last = np.where(np.isfinite(row), row, last)
            out[i] = np.where(np.isfinite(last), last, 0.0)
        self._torque = last
        return out

    @staticmethod
    def _arrays(columns: Mapping[str, np.ndarray], n: int):
        def col(c):
            v = columns.get(c)
            return np.full(n, np.nan) if v is None else np.asarray(v, float)

        T = col("t")
        X = np.column_stack([col(c) for c in _FILTERED])
        has_torque = all(c in columns for c in _TORQUES)
        torque = np.column_stack([col(c) for c in _TORQUES]) if has_torque else None
        return T, X, torque

    def step(self, sample: Mapping[str, float]) -> Estimate:
        """Estimate one sample (a mapping of contract sensor columns to SI values)."""
        cols = {c: np.array([_float(sample.get(c))]) for c in (*_REQUIRED, *_TORQUES)}
        if not all(c in sample for c in _TORQUES):
            for c in _TORQUES:
                cols.pop(c)
        T, X, torque = self._arrays(cols, 1)
        fx, fy, fz, ltr, flags = self._run(T, X, torque)
        return Estimate(
            t=float(T[0]),
            mu=FLOOR_MU,
            mu_sigma=FLOOR_MU_SIGMA,
            mu_observable=False,
            road_type=FLOOR_ROAD,
            fx=fx[0],
            fy=fy[0],
            fz=fz[0],
            ltr=float(ltr[0]),
            flags=int(flags[0]),
        )

    def predict(self, df: pd.DataFrame) -> pd.DataFrame:
        """Estimate a whole recording (a fresh stream); equal to stepping every row.

        Parameters
        ----------
        df : DataFrame
            Contract dataset; only the sensor columns are read.

        Returns
        -------
        DataFrame
            The contract's estimate columns plus ``mu_sigma``, ``mu_observable``,
            ``rollover``, ``valid`` and ``flags``.
        """
        self.reset()
        n = len(df)
        cols = {c: df[c].to_numpy(float) for c in (*_REQUIRED, *_TORQUES) if c in df.columns}
        T, X, torque = self._arrays(cols, n)
        fx, fy, fz, ltr, flags = self._run(T, X, torque)
        self.reset()
        return constant_mu_frame(
            T, fx, fy, fz, ltr, flags, mu=FLOOR_MU, mu_sigma=FLOOR_MU_SIGMA, road=FLOOR_ROAD,
            index=df.index,
        )  # fmt: skip

    def __repr__(self) -> str:
        return f"PhysicsFloor(time_constant={self.time_constant})"


def _float(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


__all__ = ["FLOOR_MU", "FLOOR_ROAD", "FLOOR_TIME_CONSTANT", "PhysicsFloor", "floor_forces"]
