"""Model-based baselines: what physics alone gets from the same sensors (design note §10.2).

All three run on the estimator's own conditioning stage (:class:`tireforce.conditioning.
Conditioner`: input guard, EKF, moving average), so they see exactly the filtered states the
LM-MMSOFNN sees, and they offer the estimator's interface: ``step(sample) -> Estimate``,
``reset()`` and ``predict(df) -> DataFrame`` (identical numbers to looping ``step``).

* :class:`PhysObs` - **a stand-in for the paper's reference [25]**, which could not be
  identified (design note §10.2). The decomposition of Acosta et al. 2017: quasi-static load
  transfer for Fz (S35), a random-walk Kalman filter per wheel on the wheel-spin equation for Fx
  when hub torques are reported (S36), axle lateral forces from the planar equations (S37) split
  per tire by vertical load (S38).
* :class:`DugoffObserver` - **a second stand-in for [25]**: the paper's own Section 2 tire model
  (Dugoff, S27-S28) with the vehicle's stiffnesses, Fz from S29 and the slips of S21-S23 from the
  conditioned state (EKF lateral velocity). It does not estimate mu: it uses a fixed nominal mu
  (0.85, dry asphalt, unless told otherwise).
* :class:`PurePhysics` - the textbook reference: Eq. (16)/S29 for Fz and the planar equations
  S17-S19 for the axle forces (total Fx = m a_x), everything split by vertical load. It shows
  what the learning adds.

None of them estimates mu or the road type: they report a constant nominal mu with
``mu_observable = False`` (flag ``mu_unobservable``) and the nominal road type, so their mu and
road-type scores are those of "always assume dry asphalt".
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np
import pandas as pd

from tireforce.baselines.frames import constant_mu_frame
from tireforce.conditioning import Conditioner
from tireforce.contract import sensor_view
from tireforce.observers.axle_lateral import planar_axle_forces_rows
from tireforce.observers.wheel_spin import SPIN_TIME_CONSTANT, WheelSpinObserver
from tireforce.params import load_vehicle
from tireforce.params.vehicle import GRAVITY
from tireforce.physics import (
    dugoff_forces,
    load_transfer_ratio,
    slip_angle,
    slip_ratio,
    vertical_loads,
    wheel_centre_velocity,
)
from tireforce.physics.load_transfer import ROLLOVER_LTR_LIMIT
from tireforce.types import FLAG_BITS, ConditionedState, Estimate

NOMINAL_MU = 0.85
NOMINAL_ROAD = "dry_asphalt"
#: Reported one-sigma of the nominal mu: the spread of road mu between ice and dry asphalt [-].
NOMINAL_MU_SIGMA = 0.3
_FRONT, _REAR = slice(0, 2), slice(2, 4)


def load_split(fz: np.ndarray) -> np.ndarray:
    """Share of each wheel in its axle's vertical load (S38), 0.5 where the axle load <= 0.

    Parameters
    ----------
    fz : ndarray, shape (n, 4)
        Vertical loads [N].

    Returns
    -------
    ndarray, shape (n, 4)
        Shares [-]; each axle's pair sums to 1.
    """
    fz = np.maximum(np.asarray(fz, float), 0.0)
    share = np.full(fz.shape, 0.5)
    for ax_slice in (_FRONT, _REAR):
        total = fz[:, ax_slice].sum(axis=1, keepdims=True)
        ok = total[:, 0] > 0
        share[ok, ax_slice] = fz[ok, ax_slice] / total[ok]
    return share


def axle_lateral_forces(fx, fz, steer, ay, yaw_acceleration, vehicle) -> np.ndarray:
    """Per-wheel lateral forces from the planar equations S18-S19, split by load (S37-S38).

    The solve is :func:`tireforce.observers.axle_lateral.planar_axle_forces` (one home).

    With Fy_i = s_i Fy_axle (s_i the wheel's share of its axle load), S18 (lateral force) and
    S19 (yaw moment) are two linear equations in (Fy_front, Fy_rear):

        sum_i s_i cos(d_i) Fy_axle(i) = m a_y - sum_i Fx_i sin(d_i)
        sum_i s_i (x_i cos d_i + y_i sin d_i) Fy_axle(i) = I_z r_dot - sum_i Fx_i (x_i sin d_i
                                                              - y_i cos d_i)

    Parameters
    ----------
    fx : ndarray, shape (n, 4)
        Longitudinal tire forces, wheel frames [N].
    fz : ndarray, shape (n, 4)
        Vertical loads [N] (for the split).
    steer : ndarray, shape (n, 4)
        Steer angle per wheel [rad].
    ay : ndarray, shape (n,)
        Lateral acceleration of the CG [m/s^2].
    yaw_acceleration : ndarray, shape (n,)
        dr/dt [rad/s^2].
    vehicle : VehicleParams

    Returns
    -------
    ndarray, shape (n, 4)
        Lateral tire forces, wheel frames [N].
    """
    ay = np.ascontiguousarray(ay, dtype=float).ravel()
    n = ay.size
    fy = np.empty((n, 4))
    planar_axle_forces_rows(
        np.ascontiguousarray(load_split(fz)).reshape(n, 4),
        np.ascontiguousarray(fx, dtype=float).reshape(n, 4),
        np.ascontiguousarray(np.broadcast_to(steer, (n, 4)), dtype=float),
        ay,
        np.ascontiguousarray(yaw_acceleration, dtype=float).ravel(),
        vehicle.mass,
        vehicle.yaw_inertia,
        np.asarray(vehicle.wheel_x, float),
        np.asarray(vehicle.wheel_y, float),
        fy,
    )
    return fy


def roll_stiffness(vehicle) -> tuple[float, float]:
    """Front and rear roll stiffness: anti-roll bar plus springs, K = K_arb + k T^2 / 2 [N m/rad].

    Parameters
    ----------
    vehicle : VehicleParams

    Returns
    -------
    (float, float)
        Front and rear roll stiffness [N m/rad].
    """
    k_f = vehicle.anti_roll_front + vehicle.spring_rate_front * vehicle.track_front**2 / 2
    k_r = vehicle.anti_roll_rear + vehicle.spring_rate_rear * vehicle.track_rear**2 / 2
    return k_f, k_r


def roll_gradient(vehicle) -> float:
    """Steady-state body roll per lateral acceleration, phi / a_y [rad per m/s^2].

    phi / a_y = m_s h' / (K_f + K_r - m_s g h'), with the sprung mass m_s, and h' the CG height
    above the roll axis (roll-centre heights interpolated at the CG).
    """
    m_s = vehicle.mass - 4 * vehicle.unsprung_mass
    l = vehicle.wheelbase
    h_axis = (
        vehicle.roll_centre_height_front * vehicle.b + vehicle.roll_centre_height_rear * vehicle.a
    ) / l
    h_arm = vehicle.cg_height - h_axis
    k_f, k_r = roll_stiffness(vehicle)
    return m_s * h_arm / (k_f + k_r - m_s * GRAVITY * h_arm)


def roll_corrected_ay(ay_measured, vehicle):
    """Planar lateral acceleration from the accelerometer's, removing the roll-gravity part.

    A body-fixed accelerometer in a car rolled by phi reads a_y cos(phi) + g sin(phi); with
    phi = k a_y in steady state, a_y ~= a_y,measured / (1 + g k).
    """
    return np.asarray(ay_measured, float) / (1.0 + GRAVITY * roll_gradient(vehicle))


def resistive_force(u, fz, vehicle):
    """Aerodynamic drag plus rolling resistance opposing the motion [N] (positive number).

    F = rho Cd A u^2 / 2 + c_rr sum(Fz).
    """
    u = np.asarray(u, float)
    drag = (
        0.5 * vehicle.air_density * vehicle.drag_coefficient * vehicle.frontal_area * u * np.abs(u)
    )
    return drag + vehicle.rolling_resistance * np.asarray(fz, float).sum(axis=-1)


class _ConditionedBaseline(ABC):
    """Shared machinery: conditioning, per-sample and batch paths, output frames."""

    name = "physics"
    label = ""

    def __init__(self, vehicle=None, conditioning: str = "default") -> None:
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.conditioning = conditioning
        self.conditioner = Conditioner(self.vehicle, mode=conditioning)
        self.reset()

    def reset(self) -> None:
        """Start a new stream (filters back to their initial state)."""
        self.conditioner.reset()
        self._reset_state()

    def _reset_state(self) -> None:  # noqa: B027 - optional hook: subclasses with state
        """Reset the recursive state of a subclass (none by default)."""

    @abstractmethod
    def _forces(self, st: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fx, Fy, Fz per wheel [N] from the conditioned-state arrays ``st``."""

    # -- the two paths share _forces ----------------------------------------------------------
    @staticmethod
    def _arrays_from_frame(cond: pd.DataFrame) -> dict[str, np.ndarray]:
        def cols(prefix):
            return cond[[f"{prefix}_{w}" for w in ("fl", "fr", "rl", "rr")]].to_numpy(float)

        return {
            "t": cond["t"].to_numpy(float),
            "u": cond["u"].to_numpy(float),
            "v": cond["v"].to_numpy(float),
            "yaw_rate": cond["yaw_rate"].to_numpy(float),
            "yaw_acceleration": cond["yaw_acceleration"].to_numpy(float),
            "ax": cond["ax"].to_numpy(float),
            "ay": cond["ay"].to_numpy(float),
            "omega": cols("omega"),
            "steer": cols("steer"),
            "torque": cols("torque") if "torque_fl" in cond.columns else None,
            "flags": cond["flags"].to_numpy(np.int64),
        }

    @staticmethod
    def _arrays_from_state(st: ConditionedState) -> dict[str, np.ndarray]:
        return {
            "t": np.array([st.t]),
            "u": np.array([st.u]),
            "v": np.array([st.v]),
            "yaw_rate": np.array([st.yaw_rate]),
            "yaw_acceleration": np.array([st.yaw_acceleration]),
            "ax": np.array([st.ax]),
            "ay": np.array([st.ay]),
            "omega": np.asarray(st.omega, float)[None, :],
            "steer": np.asarray(st.steer, float)[None, :],
            "torque": None if st.torque is None else np.asarray(st.torque, float)[None, :],
            "flags": np.array([st.flags], dtype=np.int64),
        }

    def _flags(self, cond_flags: np.ndarray, ltr: np.ndarray) -> np.ndarray:
        flags = cond_flags.astype(np.int64) | FLAG_BITS["mu_unobservable"]
        return np.where(np.abs(ltr) > ROLLOVER_LTR_LIMIT, flags | FLAG_BITS["rollover_risk"], flags)

    def step(self, sample: Mapping[str, float]) -> Estimate:
        """Estimate the forces of one sample (a mapping of contract sensor columns)."""
        st = self.conditioner.step(sample)
        arrays = self._arrays_from_state(st)
        fx, fy, fz = self._forces(arrays)
        ltr = load_transfer_ratio(fz)
        flags = self._flags(arrays["flags"], ltr)
        return Estimate(
            t=float(st.t),
            mu=NOMINAL_MU,
            mu_sigma=NOMINAL_MU_SIGMA,
            mu_observable=False,
            road_type=NOMINAL_ROAD,
            fx=fx[0],
            fy=fy[0],
            fz=fz[0],
            ltr=float(ltr[0]),
            flags=int(flags[0]),
        )

    def predict(self, df: pd.DataFrame) -> pd.DataFrame:
        """Estimate a whole recording (resets first); equal to stepping every row.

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
        cond = self.conditioner.run(df[sensor_view(df.columns)])
        arrays = self._arrays_from_frame(cond)
        fx, fy, fz = self._forces(arrays)
        ltr = load_transfer_ratio(fz)
        flags = self._flags(arrays["flags"], ltr)
        return constant_mu_frame(
            arrays["t"], fx, fy, fz, ltr, flags,
            mu=NOMINAL_MU, mu_sigma=NOMINAL_MU_SIGMA, road=NOMINAL_ROAD,
        )  # fmt: skip

    def __repr__(self) -> str:
        return f"{type(self).__name__}(conditioning={self.conditioning!r})"


class PurePhysics(_ConditionedBaseline):
    """Pure physics: S29 for Fz, planar equations S17-S19 for the axle forces, load split.

    Fx_total = m a_x + drag + rolling resistance (S17 at small steer), shared by the four wheels
    in proportion to their vertical loads; lateral forces from S18-S19
    (:func:`axle_lateral_forces`). The accelerometer readings are used as they are.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default.
    conditioning : {"default", "paper"}, optional
        Conditioner mode (moving-average window 0.1 s or 1 s: 10 or 100 samples at 10 ms).
    """

    name = "pure-physics"
    label = "pure physics: Eq. 16 load transfer + planar equations, split by load"

    def _forces(self, st):
        fz = vertical_loads(st["ax"], st["ay"], self.vehicle)
        share = np.maximum(fz, 0.0)
        total = share.sum(axis=1, keepdims=True)
        share = np.where(total > 0, share / np.where(total > 0, total, 1.0), 0.25)
        total = self.vehicle.mass * st["ax"] + resistive_force(st["u"], fz, self.vehicle)
        fx = share * total[:, None]
        fy = axle_lateral_forces(
            fx, fz, st["steer"], st["ay"], st["yaw_acceleration"], self.vehicle
        )
        return fx, fy, fz


class PhysObs(_ConditionedBaseline):
    """Physics observer, a stand-in for the paper's reference [25] (S35-S38).

    * a_y: the accelerometer's roll-gravity part removed with the steady-state roll gradient
      of the vehicle's springs and anti-roll bars (:func:`roll_corrected_ay`).
    * Fz: S29 with the filtered accelerations (S35).
    * Fx with hub torques: the wheel-spin observer
      (:class:`tireforce.observers.wheel_spin.WheelSpinObserver`, S36: the random-walk Fx
      Kalman filter driven by the torque input, nominal rolling radius here as the conditioned
      state carries no GPS speed).
      Without torques: Fx_total = m a_x + drag + rolling resistance, split equally when
      driving (4WID, equal torque) and by vertical load when braking (an assumption).
    * Fy: axle forces from S18-S19 with the corrected a_y and the yaw acceleration, split by
      load (S37-S38).

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default (uses ``wheel_inertia`` and ``wheel_radius``).
    conditioning : {"default", "paper"}, optional
        Conditioner mode.
    spin_time_constant : float, optional
        Time constant of the spin-acceleration filter [s].
    """

    name = "physobs"
    label = "stand-in for [25]: load transfer + wheel-torque KF + planar axle forces"

    def __init__(
        self,
        vehicle=None,
        conditioning: str = "default",
        *,
        spin_time_constant: float = SPIN_TIME_CONSTANT,
    ) -> None:
        self.spin_time_constant = spin_time_constant
        super().__init__(vehicle, conditioning)

    def _reset_state(self) -> None:
        self._spin = WheelSpinObserver(self.vehicle, spin_time_constant=self.spin_time_constant)
        self._spin.reset()

    def _forces(self, st):
        ay = roll_corrected_ay(st["ay"], self.vehicle)
        # S29 with the measured a_y: on the training mix it fitted the loads better than a
        # roll-stiffness split, the roll-gravity part of the
        # reading standing in for the roll-induced CG shift
        fz = vertical_loads(st["ax"], st["ay"], self.vehicle)
        if st["torque"] is not None:
            fx = self._spin.run(st["t"], st["omega"], fz, torque=st["torque"])["fx"]
        else:
            total = self.vehicle.mass * st["ax"] + resistive_force(st["u"], fz, self.vehicle)
            by_load = np.maximum(fz, 0) / np.maximum(np.maximum(fz, 0).sum(axis=1), 1.0)[:, None]
            share = np.where((total > 0)[:, None], 0.25, by_load)
            fx = share * total[:, None]
        fy = axle_lateral_forces(fx, fz, st["steer"], ay, st["yaw_acceleration"], self.vehicle)
        return fx, fy, fz


class DugoffObserver(_ConditionedBaseline):
    """Dugoff tire model on the estimated slips, a stand-in for the paper's reference [25].

    Fz from S29; slip ratios (S23) and slip angles (S22) from the conditioned u, v, yaw rate,
    steer angles and wheel speeds (S21); Fx, Fy from S27-S28 with the vehicle's longitudinal and
    cornering stiffnesses and a fixed mu.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default.
    conditioning : {"default", "paper"}, optional
        Conditioner mode.
    mu : float, optional
        Adhesion coefficient used in the tire model [-] (nominal 0.85: the observer does not
        estimate mu).
    """

    name = "dugoff"
    label = "stand-in for [25]: Dugoff tire model on estimated slips, nominal mu 0.85"

    def __init__(self, vehicle=None, conditioning: str = "default", *, mu: float = NOMINAL_MU):
        self.mu = float(mu)
        super().__init__(vehicle, conditioning)

    def _forces(self, st):
        veh = self.vehicle
        fz = vertical_loads(st["ax"], st["ay"], veh)
        vx, vy = wheel_centre_velocity(
            st["u"], st["v"], st["yaw_rate"], st["steer"], veh.wheel_x, veh.wheel_y
        )
        sigma = slip_ratio(st["omega"], vx, veh.wheel_radius)
        alpha = slip_angle(vx, vy)
        fx, fy = dugoff_forces(
            sigma,
            alpha,
            fz,
            self.mu,
            veh.longitudinal_stiffness,
            np.asarray(veh.cornering_stiffness),
        )
        return fx, fy, fz


#: Registry of the physics baselines by their CLI name.
PHYSICS_BASELINES: dict[str, type[_ConditionedBaseline]] = {
    "physobs": PhysObs,
    "dugoff": DugoffObserver,
    "pure-physics": PurePhysics,
}

__all__ = [
    "PHYSICS_BASELINES",
    "DugoffObserver",
    "PhysObs",
    "PurePhysics",
    "axle_lateral_forces",
    "load_split",
    "resistive_force",
    "roll_corrected_ay",
    "roll_gradient",
]
