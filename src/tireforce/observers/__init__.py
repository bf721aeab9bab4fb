"""Physics observers of the tire forces: the backbone every learned module refines (issue 12).

One physical concept per module, each a numba kernel with explicit state and parameter arrays
behind a class with ``reset()``, ``step(...)`` (one sample) and ``run(...)`` (a recording,
the same kernel); causal, time constants in seconds:

* :mod:`~tireforce.observers.rate_filter` - a signal and its rate from quantised samples;
* :mod:`~tireforce.observers.vertical_load` - Fz from the heave/roll/pitch ride model, with
  roll, pitch and the planar accelerations (gravity of the rolled body removed);
* :mod:`~tireforce.observers.wheel_spin` - Fx from the wheel-spin equation (hub torques) or
  the m a_x split, with the rolling radius estimated online;
* :mod:`~tireforce.observers.axle_lateral` - Fy from the planar equations, split by load
  (and slip angle when given);
* :mod:`~tireforce.observers.sideslip` - the vehicle state (u, v, r, sideslip, slip angles)
  with the axle tire model of :mod:`~tireforce.observers.axle_tire`.

:class:`ForceObserver` chains the three on the contract's raw sensor columns.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.observers.axle_lateral import AxleLateralObserver
from tireforce.observers.vertical_load import VerticalLoadObserver
from tireforce.observers.wheel_spin import WheelSpinObserver

if TYPE_CHECKING:  # the frame of `run` only: `estimate` does without pandas
    import pandas as pd

_TORQUES = tuple(f"torque_{w}" for w in WHEELS)
_OMEGAS = tuple(f"omega_{w}" for w in WHEELS)


class ForceObserver:
    """Fz, then Fx, then Fy per wheel from the contract's raw sensor columns.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default.
    accel_time_constant, spin_time_constant, yaw_time_constant : float, optional
        Time constants of the observers' filters [s] (module defaults when ``None``; a
        ``yaw_time_constant`` is the single yaw-acceleration filter's, ``yaw_filter="kf"``).
    yaw_filter : {"imm", "kf"}, optional
        The yaw-acceleration filter of the lateral observer (module default when ``None``).
    load_exponent : float, optional
        Exponent of the load in the lateral split [-] (implied by the vehicle when ``None``).
    relaxation_length : float, optional
        Tire longitudinal relaxation length of the Fx observer [m] (module default when
        ``None``).
    split_slip_ratio : float, optional
        kappa_0 of the torque-free Fx split [-] (module default when ``None``).
    combined_slip : bool, optional
        Friction-ellipse weight in the lateral split (module default when ``None``).
    """

    def __init__(
        self,
        vehicle=None,
        *,
        accel_time_constant: float | None = None,
        spin_time_constant: float | None = None,
        yaw_time_constant: float | None = None,
        yaw_filter: str | None = None,
        load_exponent: float | None = None,
        relaxation_length: float | None = None,
        split_slip_ratio: float | None = None,
        combined_slip: bool | None = None,
    ):
        self.vehicle = vehicle
        self.accel_time_constant = accel_time_constant
        self.spin_time_constant = spin_time_constant
        self.yaw_time_constant = yaw_time_constant
        self.yaw_filter = yaw_filter
        self.load_exponent = load_exponent
        self.relaxation_length = relaxation_length
        self.split_slip_ratio = split_slip_ratio
        self.combined_slip = combined_slip

    def _build(self):
        def kw(name, value):
            return {} if value is None else {name: value}

        self.vertical_ = VerticalLoadObserver(
            self.vehicle, **kw("accel_time_constant", self.accel_time_constant)
        )
        self.longitudinal_ = WheelSpinObserver(
            self.vehicle,
            **kw("spin_time_constant", self.spin_time_constant),
            **kw("relaxation_length", self.relaxation_length),
            **kw("split_slip_ratio", self.split_slip_ratio),
        )
        self.lateral_ = AxleLateralObserver(
            self.vehicle,
            **kw("yaw_time_constant", self.yaw_time_constant),
            **kw("yaw_filter", self.yaw_filter),
            **kw("load_exponent", self.load_exponent),
            **kw("combined_slip", self.combined_slip),
        )
        for obs in (self.vertical_, self.longitudinal_, self.lateral_):
            obs.reset()

    def reset(self) -> None:
        """Start a new stream."""
        self._build()

    def run_arrays(self, cols: Mapping[str, np.ndarray], slip_angle=None) -> dict:
        """Continue the stream over column arrays (contract names, SI units).

        Parameters
        ----------
        cols : mapping
            ``t, ax, ay, yaw_rate, delta_fl, delta_fr, omega_*`` and optionally ``u``,
            ``torque_*`` (all four, or none).
        slip_angle : array_like, shape (n, 4), optional
            Estimated slip angles [rad] for the lateral split.

        Returns
        -------
        dict
            ``fx, fy, fz`` (n, 4) [N]; ``roll, pitch`` [rad]; ``ax, ay`` planar [m/s^2];
            ``yaw_acceleration`` [rad/s^2]; ``rolling_radius`` (n, 4) [m]; ``missing`` bool.
        """
        if not hasattr(self, "vertical_"):
            self._build()
        t = np.asarray(cols["t"], float)
        n = t.size

        def col(c):
            v = cols.get(c)
            return np.full(n, np.nan) if v is None else np.asarray(v, float)

        # an optional column that is present but has no sample there is a missing input too
        optional_missing = np.zeros(n, dtype=bool)
        for c in ("u", *_TORQUES):
            if c in cols:
                optional_missing |= ~np.isfinite(col(c))
        vz = self.vertical_.run(t, col("ax"), col("ay"))
        omega = np.column_stack([col(c) for c in _OMEGAS])
        torque = (
            np.column_stack([col(c) for c in _TORQUES])
            if all(c in cols for c in _TORQUES)
            else None
        )
        vx = self.longitudinal_.run(
            t, omega, vz["fz"], torque=torque, u=col("u"), ax=vz["ax"], ay=vz["ay"],
            yaw_rate=col("yaw_rate"), delta_fl=col("delta_fl"), delta_fr=col("delta_fr"),
        )  # fmt: skip
        vy = self.lateral_.run(
            t, vz["ay"], col("yaw_rate"), col("delta_fl"), col("delta_fr"), vx["fx"], vz["fz"],
            slip_angle,
        )  # fmt: skip
        return {
            "fx": vx["fx"],
            "fy": vy["fy"],
            "fz": vz["fz"],
            "roll": vz["roll"],
            "pitch": vz["pitch"],
            "ax": vz["ax"],
            "ay": vz["ay"],
            "yaw_acceleration": vy["yaw_acceleration"],
            "rolling_radius": vx["rolling_radius"],
            "missing": vz["missing"] | vx["missing"] | vy["missing"] | optional_missing,
        }

    def step(self, sample: Mapping[str, float], slip_angle=None) -> dict:
        """One sample (a mapping of contract sensor columns); outputs as :meth:`run_arrays`."""
        cols = {c: np.array([_float(v)]) for c, v in sample.items()}
        return self.run_arrays(cols, None if slip_angle is None else np.reshape(slip_angle, (1, 4)))

    def run(self, df: pd.DataFrame, slip_angle=None) -> pd.DataFrame:
        """A whole recording as a fresh stream; the force columns ``fx_* fy_* fz_*`` and more.

        Equal to stepping every row. Only the contract's sensor columns are read.
        """
        import pandas as pd

        self.reset()
        from tireforce.contract import ESTIMATOR_INPUTS

        cols = {c: df[c].to_numpy(float) for c in ESTIMATOR_INPUTS if c in df.columns}
        res = self.run_arrays(cols, slip_angle)
        out = {"t": cols["t"]}
        for d in ("fx", "fy", "fz"):
            for i, c in enumerate(FORCE_COLUMNS[d]):
                out[c] = res[d][:, i]
        for k in ("roll", "pitch", "ax", "ay", "yaw_acceleration"):
            out[k] = res[k]
        for i, w in enumerate(WHEELS):
            out[f"rolling_radius_{w}"] = res["rolling_radius"][:, i]
        out["missing_input"] = res["missing"]
        return pd.DataFrame(out, index=df.index)

    def __repr__(self) -> str:
        return "ForceObserver()"


def _float(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


__all__ = ["AxleLateralObserver", "ForceObserver", "VerticalLoadObserver", "WheelSpinObserver"]
