"""Physics observations of the road friction (the paper's "vehicle dynamics model and
Dugoff tire model" reading of the road type; design note S18-S19, S27-S29).

Pure, vectorised functions on the conditioned state:

* :func:`axle_lateral_forces` -- front and rear axle lateral force from the planar
  equations S18/S19 with the filtered a_y and the yaw acceleration,
* :func:`axle_loads` -- front and rear axle load with the longitudinal transfer (S29
  summed over each axle),
* :func:`linear_axle_stiffness` -- the per-axle cornering stiffness learned from data in
  the linear tire region (other simulators' tires differ from Table 4 and from Dugoff),
* :func:`saturation_ratio` -- rho = F_y / (C tan alpha): 1 in the linear region, below 1
  when the axle saturates,
* :func:`dugoff_friction` -- the friction coefficient for which the Dugoff curve S27-S28
  gives that ratio (informative only when rho is clearly below 1),
* :func:`utilisation` -- |a|/g, the friction-circle lower bound of mu.

On the legacy train-mix the Dugoff friction of the front axle was biased low in the linear
region and no better than the spread of the true mu near the limit (measured once, no results
file); the rear slip angle is tied to a linear rear tire by the EKF's pseudo-measurement, so
the rear ratio carries no friction information (docs/estimator.md). The estimator uses the friction-circle bound
(:mod:`tireforce.friction.gate`) and, by default, the front-axle saturation observation
(:func:`saturation_kernel`, :class:`SaturationSettings`); Dugoff is not used.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from tireforce.params.vehicle import GRAVITY


def axle_lateral_forces(ay, yaw_acceleration, vehicle):
    """Front and rear axle lateral force from the planar equations (S18, S19).

    m a_y = F_yf + F_yr and I_z r_dot = a F_yf - b F_yr (small steer angle), so::

        F_yf = (m a_y b + I_z r_dot) / l,   F_yr = (m a_y a - I_z r_dot) / l

    Parameters
    ----------
    ay : array_like
        Lateral acceleration [m/s^2].
    yaw_acceleration : array_like
        Yaw acceleration [rad/s^2].
    vehicle : VehicleParams

    Returns
    -------
    (ndarray, ndarray)
        Front and rear axle lateral force [N].
    """
    ay = np.asarray(ay, float)
    rdot = np.asarray(yaw_acceleration, float)
    return axle_lateral_forces_kernel(
        ay, rdot, vehicle.mass, vehicle.yaw_inertia, vehicle.a, vehicle.b
    )


@njit(cache=True)
def axle_lateral_forces_kernel(ay, rdot, m, iz, a, b):
    """:func:`axle_lateral_forces` on scalars or arrays (compiled; one implementation)."""
    l = a + b
    return (m * ay * b + iz * rdot) / l, (m * ay * a - iz * rdot) / l


def axle_loads(ax, vehicle):
    """Front and rear axle load with longitudinal load transfer (S29 summed per axle) [N].

    Parameters
    ----------
    ax : array_like
        Longitudinal acceleration [m/s^2].
    vehicle : VehicleParams
    """
    ax = np.asarray(ax, float)
    return axle_loads_kernel(ax, vehicle.mass, vehicle.a, vehicle.b, vehicle.cg_height)


@njit(cache=True)
def axle_loads_kernel(ax, m, a, b, h):
    """:func:`axle_loads` on scalars or arrays (compiled; one implementation)."""
    l = a + b
    return m * GRAVITY * b / l - m * ax * h / l, m * GRAVITY * a / l + m * ax * h / l


def linear_axle_stiffness(force, alpha, accel_g, *, max_accel_g=0.15, min_alpha=0.01):
    """Axle cornering stiffness learned in the linear tire region [N/rad].

    The median of F_y / tan(alpha) over samples with |a|/g below ``max_accel_g`` and
    |alpha| above ``min_alpha`` (robust against the small-slip noise of the ratio).

    Parameters
    ----------
    force : array_like
        Axle lateral force [N].
    alpha : array_like
        Axle slip angle [rad].
    accel_g : array_like
        |a|/g [-].
    max_accel_g, min_alpha : float
        Linear-region selection [-], [rad].

    Returns
    -------
    float
        Stiffness [N/rad].

    Raises
    ------
    ValueError
        Fewer than 20 samples in the linear region.
    """
    force = np.asarray(force, float)
    tan_a = np.tan(np.asarray(alpha, float))
    sel = (np.asarray(accel_g, float) < max_accel_g) & (np.abs(tan_a) > min_alpha)
    sel &= np.isfinite(force) & np.isfinite(tan_a)
    if sel.sum() < 20:
        raise ValueError(f"only {int(sel.sum())} linear-region samples (need 20)")
    return float(np.median(force[sel] / tan_a[sel]))


def saturation_ratio(force, alpha, stiffness, *, min_alpha=0.01):
    """rho = F_y / (C tan alpha) (S27-S28): 1 while linear, below 1 when saturating [-].

    Samples with |alpha| below ``min_alpha`` carry no information and give 1.0.
    """
    tan_a = np.tan(np.asarray(alpha, float))
    force = np.asarray(force, float)
    small = np.abs(tan_a) < min_alpha
    rho = force / (stiffness * np.where(small, 1.0, tan_a))
    return np.where(small | ~np.isfinite(rho), 1.0, np.clip(rho, 0.0, 2.0))


def dugoff_friction(rho, alpha, stiffness, fz, slip_ratio=0.0):
    """Friction coefficient that gives the saturation ratio ``rho`` on the Dugoff curve [-].

    Dugoff (S27-S28): F = C tan(alpha) f(lambda)/(1 + s) with f = lambda (2 - lambda) for
    lambda < 1, lambda = mu F_z (1 + s) / (2 C |tan alpha|) (pure lateral slip; ``s`` the
    slip ratio). For rho < 1: lambda = 1 - sqrt(1 - rho) and
    mu = 2 lambda C |tan alpha| / (F_z (1 + s)). For rho >= 1 the result is the lower bound
    of mu at lambda = 1 (the tire is still linear: mu is at least that).

    Parameters
    ----------
    rho : array_like
        :func:`saturation_ratio` [-].
    alpha : array_like
        Slip angle [rad].
    stiffness : float
        Cornering stiffness [N/rad].
    fz : array_like
        Vertical load [N] (values below 1 N are treated as 1 N).
    slip_ratio : array_like, optional
        Longitudinal slip ratio [-].
    """
    rho = np.clip(np.asarray(rho, float), 0.0, 1.0)
    lam = 1.0 - np.sqrt(1.0 - rho)
    s = np.asarray(slip_ratio, float)
    fz = np.maximum(np.asarray(fz, float), 1.0)
    return 2.0 * lam * stiffness * np.abs(np.tan(alpha)) / (fz * (1.0 + np.abs(s)))


def utilisation(ax, ay):
    """|a|/g: the friction-circle lower bound of mu [-]."""
    return np.hypot(np.asarray(ax, float), np.asarray(ay, float)) / GRAVITY


# --------------------------------------------------------------------------- streaming
# parameter layout of saturation_kernel (SaturationSettings.to_array + vehicle)
(
    S_ON,
    S_MASS,
    S_IZ,
    S_A,
    S_B,
    S_H,
    S_CF,
    S_RHO,
    S_ALPHA,
    S_ACCEL,
    S_SPEED,
    S_GAIN,
    S_PERSIST,
    S_TAU,
    S_HOLD,
    S_SIGMA,
    S_GROWTH,
    S_MARGIN,
) = range(18)
N_SATURATION_PRM = 18
# state layout: [mu_p, t_last, count, has_p, t_prev]
N_SATURATION_STATE = 5


@dataclass(frozen=True, slots=True, kw_only=True)
class SaturationSettings:
    """Front-axle saturation observation of mu and its fusion (:func:`saturation_kernel`).

    Attributes
    ----------
    enabled : bool
        Use the observation.
    rho_max : float
        The front axle counts as saturated when rho_f is below this [-].
    alpha_min : float
        ... and |alpha_f| is above this [rad] ...
    accel_min : float
        ... and |a|/g is above this [-] ...
    speed_min : float
        ... and u is above this [m/s] ...
    persist : int
        ... for this many consecutive samples [-].
    gain : float
        mu observed = gain * |F_yf| / F_zf (1: the axle is at its friction limit) [-].
    time_constant : float
        Low-pass time constant of the saturation observations [s].
    hold : float
        The physics value replaces the network estimate for this long after the last
        saturated sample [s].
    sigma : float
        One-sigma uncertainty of a fresh saturation value [-]; it grows by ``growth`` per
        second after the last saturated sample.
    growth : float
        Growth of that sigma [1/s].
    bound_margin : float
        While held, the value is raised to |a|/g minus this margin [-] (the measured
        |a|/g exceeds mu at the limit: roll tilt of the IMU, tire peak).
    """

    enabled: bool = True
    rho_max: float = 0.7
    alpha_min: float = 0.04
    accel_min: float = 0.15
    speed_min: float = 5.0
    persist: int = 10
    gain: float = 1.0
    time_constant: float = 0.2
    hold: float = 10.0
    sigma: float = 0.05
    growth: float = 0.02
    bound_margin: float = 0.05

    def to_array(self, vehicle, front_stiffness: float) -> np.ndarray:
        """Parameter array of :func:`saturation_kernel` [SI]."""
        return np.array(
            [
                1.0 if self.enabled else 0.0,
                vehicle.mass,
                vehicle.yaw_inertia,
                vehicle.a,
                vehicle.b,
                vehicle.cg_height,
                float(front_stiffness),
                self.rho_max,
                self.alpha_min,
                self.accel_min,
                self.speed_min,
                self.gain,
                float(self.persist),
                self.time_constant,
                self.hold,
                self.sigma,
                self.growth,
                self.bound_margin,
            ]
        )

    def to_dict(self) -> dict[str, float]:
        """JSON-safe dict."""
        return asdict(self)


@njit(cache=True)
def saturation_kernel(ay, rdot, ax, alpha_fl, alpha_fr, u, accel_g, t, st, prm, out):
    """Fuse the front-axle saturation observation into one friction sample (in place).

    ``out`` = [mu, sigma, observable] of :func:`tireforce.friction.gate.friction_kernel`.
    While the front axle is saturated (rho_f < ``rho_max`` for ``persist`` samples, S18/
    S19 forces against the learned linear stiffness, S22 slip angles, S29 axle load) the
    observation mu = gain |F_yf|/F_zf is low-pass filtered; for ``hold`` seconds after the
    last saturated sample it replaces the network estimate, raised to |a|/g when the
    excitation exceeds it (the tires transmit that much). ``st``: [mu_p, t_last, count,
    has_p, t_prev].
    """
    if prm[S_ON] < 0.5:
        return
    fyf = axle_lateral_forces_kernel(ay, rdot, prm[S_MASS], prm[S_IZ], prm[S_A], prm[S_B])[0]
    fzf = axle_loads_kernel(ax, prm[S_MASS], prm[S_A], prm[S_B], prm[S_H])[0]
    alpha = 0.5 * (alpha_fl + alpha_fr)
    tan_a = math.tan(alpha)
    dt = t - st[4]
    if not (dt > 0.0):
        dt = 0.0
    st[4] = t
    saturated = False
    if (
        abs(tan_a) > prm[S_ALPHA]
        and accel_g > prm[S_ACCEL]
        and u > prm[S_SPEED]
        and fzf > 1.0
        and fyf * tan_a > 0.0
        and math.isfinite(fyf)
    ):
        rho = fyf / (prm[S_CF] * tan_a)
        saturated = rho < prm[S_RHO]
    st[2] = st[2] + 1.0 if saturated else 0.0
    if st[2] >= prm[S_PERSIST]:
        m = prm[S_GAIN] * abs(fyf) / fzf
        if st[3] == 0.0:
            st[0] = m
            st[3] = 1.0
        else:
            beta = 1.0 - math.exp(-dt / prm[S_TAU]) if prm[S_TAU] > 0.0 else 1.0
            st[0] += beta * (m - st[0])
        st[1] = t
    if st[3] > 0.0 and t - st[1] < prm[S_HOLD]:
        if accel_g - prm[S_MARGIN] > st[0]:
            st[0] = accel_g - prm[S_MARGIN]  # the tires transmit |a|/g
        out[0] = st[0]
        sigma = prm[S_SIGMA] + prm[S_GROWTH] * (t - st[1])
        if sigma < out[1] or out[2] < 0.5:
            out[1] = sigma


__all__ = [
    "N_SATURATION_STATE",
    "SaturationSettings",
    "saturation_kernel",
    "axle_lateral_forces",
    "axle_loads",
    "dugoff_friction",
    "linear_axle_stiffness",
    "saturation_ratio",
    "utilisation",
]
