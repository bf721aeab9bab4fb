"""Value types that cross stage borders: the per-sample :class:`Estimate` and the
:class:`StreamingEstimator` protocol shared by the estimator, the baselines and the
live CAN node.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from tireforce.contract import ESTIMATE_COLUMNS, FORCE_COLUMNS, WHEELS

#: Validity flag bits of :attr:`Estimate.flags` (one bit per reason).
FLAG_BITS: dict[str, int] = {
    "missing_input": 1 << 0,  # a required channel was NaN / missing and was bridged
    "stale_input": 1 << 1,  # a channel did not change for longer than allowed (CAN dropout)
    "implausible_input": 1 << 2,  # a channel left its physical range and was bridged
    "mu_unobservable": 1 << 3,  # too little excitation: mu held at its last good value
    "out_of_training_range": 1 << 4,  # inputs outside the ranges seen in training
    "rollover_risk": 1 << 5,  # |LTR| > 0.8
    "low_speed": 1 << 6,  # below the speed where slips are meaningful
    "warming_up": 1 << 7,  # filters not yet converged (first samples)
    # input guard detectors (tireforce.sensors.detectors); each exclusion also raises
    # implausible_input, so `valid` is false on those rows
    "wheel_speed_fault": 1 << 8,  # a wheel speed disagrees (dropout, jump) and is excluded
    "spike": 1 << 9,  # a sample rejected by innovation gating
    "bias_step": 1 << 10,  # a_x / a_y offset step (CUSUM on the innovation): excluded
    "time_gap": 1 << 11,  # gap, jump, duplicate or backward time stamp
    "reinitialise": 1 << 12,  # downstream filters restart from this sample (after a gap)
    "unit_change": 1 << 13,  # a channel's scale changed mid-stream (g, degrees): excluded
    "standstill": 1 << 14,  # the car is at rest: static loads, no slip forces
    "reversing": 1 << 15,  # the car moves backwards (not estimated: invalid)
    "no_torque": 1 << 16,  # trained with hub torques, the stream has none: torque-free Fx path
}


@dataclass(frozen=True, slots=True)
class Estimate:
    """One estimate of the virtual sensor at time ``t``.

    Attributes
    ----------
    t : float
        Time stamp of the input sample [s].
    mu : float
        Road adhesion coefficient estimate [-].
    mu_sigma : float
        One-sigma uncertainty of ``mu`` [-].
    mu_observable : bool
        Whether the excitation allowed ``mu`` to be observed at this sample.
    road_type : str
        Classified road type (e.g. ``"dry_asphalt"``).
    fx, fy, fz : ndarray, shape (4,)
        Longitudinal, lateral and vertical tire force per wheel (fl, fr, rl, rr) [N].
    ltr : float
        Load-transfer ratio [-].
    flags : int
        Bit set of :data:`FLAG_BITS`.
    """

    t: float
    mu: float
    mu_sigma: float
    mu_observable: bool
    road_type: str
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    ltr: float
    flags: int = 0
    extra: Mapping[str, float | str] = field(default_factory=dict)

    @property
    def rollover(self) -> bool:
        """``True`` when |LTR| exceeds the 0.8 rollover limit."""
        return bool(self.flags & FLAG_BITS["rollover_risk"])

    @property
    def valid(self) -> bool:
        """``True`` when no input fault was bridged at this sample."""
        bad = FLAG_BITS["missing_input"] | FLAG_BITS["stale_input"] | FLAG_BITS["implausible_input"]
        return not (self.flags & bad)

    def to_row(self) -> dict[str, float | str | bool | int]:
        """The estimate as one row of the contract's estimate file."""
        row: dict[str, float | str | bool | int] = {
            "t": self.t,
            "mu": self.mu,
            "road_type": self.road_type,
        }
        for d, values in (("fx", self.fx), ("fy", self.fy), ("fz", self.fz)):
            for col, v in zip(FORCE_COLUMNS[d], values, strict=True):
                row[col] = float(v)
        row["ltr"] = self.ltr
        row["mu_sigma"] = self.mu_sigma
        row["mu_observable"] = self.mu_observable
        row["rollover"] = self.rollover
        row["valid"] = self.valid
        row["flags"] = self.flags
        row.update(self.extra)
        return row


@dataclass(frozen=True, slots=True)
class ConditionedState:
    """The vehicle state after input handling and conditioning (EKF + moving average).

    Produced once per sample by ``tireforce.conditioning`` and shared by the kinematics,
    friction and force stages of the estimator and by the physics baselines.

    Attributes
    ----------
    t : float
        Time stamp [s].
    u, v : float
        Estimated longitudinal and lateral velocity of the CG, body frame [m/s].
    yaw_rate : float
        Filtered yaw rate [rad/s].
    yaw_acceleration : float
        Estimated yaw acceleration [rad/s^2].
    ax, ay : float
        Filtered (EKF + moving average) accelerations of the CG [m/s^2].
    omega : ndarray, shape (4,)
        Wheel spin speeds (bridged when a sample was missing) [rad/s].
    steer : ndarray, shape (4,)
        Road-wheel steer angles, rear 0 [rad].
    torque : ndarray or None, shape (4,)
        Hub-motor torques when the car reports them [N m].
    flags : int
        Input-fault bits of :data:`FLAG_BITS` raised at this sample.
    """

    t: float
    u: float
    v: float
    yaw_rate: float
    yaw_acceleration: float
    ax: float
    ay: float
    omega: np.ndarray
    steer: np.ndarray
    torque: np.ndarray | None = None
    flags: int = 0


@runtime_checkable
class StreamingEstimator(Protocol):
    """What every online estimator (tireforce, baselines) offers.

    ``step`` consumes one sample (a mapping from contract sensor columns to SI values;
    missing keys or NaN mean "no measurement") and returns the causal estimate for it.
    """

    def step(self, sample: Mapping[str, float]) -> Estimate:  # pragma: no cover - protocol
        ...

    def reset(self) -> None:  # pragma: no cover - protocol
        ...


__all__ = [
    "ESTIMATE_COLUMNS",
    "FLAG_BITS",
    "WHEELS",
    "ConditionedState",
    "Estimate",
    "StreamingEstimator",
]
