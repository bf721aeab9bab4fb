"""Vertical tire loads with the roll, pitch and heave dynamics of the sprung mass.

The textbook full-car ride model (Gillespie, *Fundamentals of Vehicle Dynamics*, 1992, ch. 5-7;
Milliken & Milliken, *Race Car Vehicle Dynamics*, 1995, ch. 18), driven by the planar
accelerations, with the vehicle file's springs, dampers, anti-roll bars and roll-centre heights
(:class:`tireforce.params.VehicleParams`; their documented defaults when the file omits them):

* corner deflection d_i = -z + x_i theta - y_i phi, corner force F_s,i = k_i d_i + c_i dd_i/dt,
  and the anti-roll bars as a force pair -+K_arb phi / T across each axle;
* heave m_s z'' = sum F_s,i; roll about the roll axis
  I_xx' phi'' = m_s a_y h_phi + m_s g h_phi sin(phi) + sum y_i F_s,i;
  pitch about the ground I_yy' theta'' = -m_s a_x h_s + m_s g h_s sin(theta) - sum x_i F_s,i
  (I' by the parallel-axis theorem, h_s the sprung CG height, h_phi its height above the roll
  axis; roll positive left side up, pitch positive nose down, ISO 8855);
* Fz_i = Fz_static,i + F_s,i -+ (m_s (b/l) h_rc,f + 2 m_us R) a_y / T_f (front, rear alike with
  a/l, h_rc,r, T_r) -+ 2 m_us R a_x / l: the elastic part through the springs, the geometric part
  through the roll centres, the inertia of the unsprung masses (Milliken 1995, eq. 18.2).

In steady state the four loads reduce to the static loads plus m h a_x / l front-to-rear and the
roll-stiffness split of the lateral transfer; with equal roll-stiffness and geometric splits
they are paper Eq. (16) (:func:`tireforce.physics.vertical_loads`) plus the moment of the
lateral CG shift m_s g h_phi phi.

The accelerations come from the accelerometer: low-passed (time constant ``accel_time_constant``
[s]) and freed of the gravity the rolled and pitched body adds,
a_x = (a_x,m + g sin(theta)) / cos(theta), a_y = (a_y,m - g sin(phi) cos(theta)) / cos(phi),
with the model's own roll and pitch of the previous sample (causal). Those planar accelerations
are outputs too: the lateral and longitudinal observers use them.

The payload: the estimator refreshes the sprung mass, its inertias and the static loads from
the mass observer's estimate (:func:`refresh_mass`, :mod:`tireforce.observers.mass`); the
payload sits at the sprung CG's height, so h_s and h_phi stay the file's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.observers.mass import scale_slots, sprung_ratio
from tireforce.params import load_vehicle
from tireforce.params.vehicle import GRAVITY
from tireforce.physics import static_loads

#: Default low-pass time constant of the measured accelerations [s] (chosen on validation runs,
#: see benchmarks/bench_observers.py).
ACCEL_TIME_CONSTANT = 0.01
#: Largest integration sub-step of the ride model [s] (stable and accurate to < 0.1 % for
#: ride frequencies up to 3 Hz).
SUBSTEP = 0.002
_DT_MAX = 0.1

# packed parameters
(
    P_MS, P_MUS, P_A, P_B, P_TF, P_TR, P_RW, P_HS, P_HPHI, P_HRCF, P_HRCR, P_IXX, P_IYY,
    P_KF, P_KR, P_CF, P_CR, P_ARBF, P_ARBR, P_G, P_TAU, P_FZ0, P_FZ1, P_FZ2, P_FZ3,
) = range(25)  # fmt: skip
N_PARAM = 25
#: Slots proportional to the sprung mass (the payload is sprung, at the sprung CG's height,
#: and its inertias follow its mass) and to the whole mass (the static loads):
#: :func:`refresh_mass`.
SPRUNG_MASS_SLOTS = np.array([P_MS, P_IXX, P_IYY], dtype=np.int64)
TOTAL_MASS_SLOTS = np.array([P_FZ0, P_FZ1, P_FZ2, P_FZ3], dtype=np.int64)
# state
S_AX, S_AY, S_Z, S_ZD, S_PHI, S_PHID, S_TH, S_THD, S_STARTED, S_TLAST = range(10)
N_STATE = 10
# outputs of one step
O_FZ = 0  # 0..3
O_ROLL, O_PITCH, O_AX, O_AY, O_MISSING = 4, 5, 6, 7, 8
N_OUT = 9


def pack_params(vehicle, accel_time_constant: float = ACCEL_TIME_CONSTANT) -> np.ndarray:
    """The ride model's parameter array from a :class:`VehicleParams` (SI units)."""
    if not accel_time_constant > 0:
        raise ValueError("accel_time_constant must be positive [s]")
    p = np.zeros(N_PARAM)
    m, mus, rw = vehicle.mass, vehicle.unsprung_mass, vehicle.wheel_radius
    ms = m - 4 * mus
    if ms <= 0.3 * m:
        raise ValueError("unsprung_mass is too large for the vehicle mass")
    l = vehicle.wheelbase
    hs = (m * vehicle.cg_height - 4 * mus * rw) / ms
    h_axis = vehicle.roll_centre_height_front + (
        vehicle.roll_centre_height_rear - vehicle.roll_centre_height_front
    ) * (vehicle.a / l)
    h_phi = hs - h_axis
    p[P_MS], p[P_MUS], p[P_A], p[P_B] = ms, mus, vehicle.a, vehicle.b
    p[P_TF], p[P_TR], p[P_RW] = vehicle.track_front, vehicle.track_rear, rw
    p[P_HS], p[P_HPHI] = hs, h_phi
    p[P_HRCF], p[P_HRCR] = vehicle.roll_centre_height_front, vehicle.roll_centre_height_rear
    p[P_IXX] = vehicle.roll_inertia + ms * h_phi**2
    p[P_IYY] = vehicle.pitch_inertia + ms * hs**2
    p[P_KF], p[P_KR] = vehicle.spring_rate_front, vehicle.spring_rate_rear
    p[P_CF], p[P_CR] = vehicle.damper_rate_front, vehicle.damper_rate_rear
    p[P_ARBF], p[P_ARBR] = vehicle.anti_roll_front, vehicle.anti_roll_rear
    p[P_G] = GRAVITY
    p[P_TAU] = accel_time_constant
    p[P_FZ0 : P_FZ0 + 4] = static_loads(vehicle)
    return p


@njit(cache=True)
def refresh_mass(p, base, ratio):
    """The ride model's parameters for the mass ``ratio`` m_hat / m_0 [-], in place.

    From the file's parameters ``base`` (:func:`pack_params`): the sprung mass and its roll
    and pitch inertias by (m_hat - 4 m_us) / (m_0 - 4 m_us) (the payload is sprung and sits
    at the sprung CG's height, so h_s and h_phi stay; the parallel-axis terms m_s h^2 scale
    with m_s), the static loads by the ratio (the CG stays where the file puts it). The
    load transfer's terms m_s a_y h / T and the springs' response scale with them. Ratio 1:
    exactly ``base``.
    """
    m0 = base[P_MS] + 4.0 * base[P_MUS]
    scale_slots(p, base, SPRUNG_MASS_SLOTS, sprung_ratio(ratio, m0, 4.0 * base[P_MUS]))
    scale_slots(p, base, TOTAL_MASS_SLOTS, ratio)


def pitch_gradient(p) -> float:
    """The ride model's steady pitch per unit a_x [rad / (m/s^2)] (nose down positive: < 0).

    At rest in pitch, 0 = -m_s a_x h_s + m_s g h_s theta - 2 (k_f a^2 + k_r b^2) theta
    (small angles; the anti-roll bars take no pitch), so theta / a_x = -m_s h_s /
    (2 (k_f a^2 + k_r b^2) - m_s g h_s). ``p``: :func:`pack_params`.
    """
    ms, hs = p[P_MS], p[P_HS]
    k_pitch = 2.0 * (p[P_KF] * p[P_A] ** 2 + p[P_KR] * p[P_B] ** 2)
    return -ms * hs / (k_pitch - ms * p[P_G] * hs)


@njit(cache=True)
def corner_forces(st, p, fs):
    """Spring, damper and anti-roll-bar force at each corner on the sprung mass [N] (up +)."""
    a, b, tf, tr = p[P_A], p[P_B], p[P_TF], p[P_TR]
    for i in range(4):
        xi = a if i < 2 else -b
        half = 0.5 * (tf if i < 2 else tr)
        yi = half if i % 2 == 0 else -half
        k = p[P_KF] if i < 2 else p[P_KR]
        c = p[P_CF] if i < 2 else p[P_CR]
        d = -st[S_Z] + xi * st[S_TH] - yi * st[S_PHI]
        dd = -st[S_ZD] + xi * st[S_THD] - yi * st[S_PHID]
        fs[i] = k * d + c * dd
    fs[0] -= p[P_ARBF] / tf * st[S_PHI]
    fs[1] += p[P_ARBF] / tf * st[S_PHI]
    fs[2] -= p[P_ARBR] / tr * st[S_PHI]
    fs[3] += p[P_ARBR] / tr * st[S_PHI]


@njit(cache=True)
def ride_substep(st, p, ax, ay, h, fs):
    """Advance heave, roll and pitch by ``h`` [s] (semi-implicit Euler), inputs held."""
    corner_forces(st, p, fs)
    a, b, tf, tr = p[P_A], p[P_B], p[P_TF], p[P_TR]
    heave = fs[0] + fs[1] + fs[2] + fs[3]
    m_roll = 0.5 * tf * (fs[0] - fs[1]) + 0.5 * tr * (fs[2] - fs[3])
    m_pitch = -a * (fs[0] + fs[1]) + b * (fs[2] + fs[3])
    ms, g = p[P_MS], p[P_G]
    zdd = heave / ms
    phidd = (ms * ay * p[P_HPHI] + ms * g * p[P_HPHI] * math.sin(st[S_PHI]) + m_roll) / p[P_IXX]
    thdd = (-ms * ax * p[P_HS] + ms * g * p[P_HS] * math.sin(st[S_TH]) + m_pitch) / p[P_IYY]
    st[S_ZD] += h * zdd
    st[S_PHID] += h * phidd
    st[S_THD] += h * thdd
    st[S_Z] += h * st[S_ZD]
    st[S_PHI] += h * st[S_PHID]
    st[S_TH] += h * st[S_THD]


@njit(cache=True)
def vertical_load_step(st, p, t, ax_m, ay_m, out, fs):
    """One sample of the vertical-load observer, in place (see the module docstring).

    Parameters
    ----------
    st : ndarray, shape (N_STATE,)
        State: filtered a_x, a_y [m/s^2], z [m], dz/dt [m/s], phi [rad], dphi/dt [rad/s],
        theta [rad], dtheta/dt [rad/s], started, last time [s]. All zeros: a fresh stream.
    p : ndarray, shape (N_PARAM,)
        :func:`pack_params`.
    t : float
        Time stamp [s].
    ax_m, ay_m : float
        Accelerometer readings [m/s^2]; NaN: held (flagged).
    out : ndarray, shape (N_OUT,)
        Fz fl, fr, rl, rr [N], roll, pitch [rad], planar a_x, a_y [m/s^2], missing (0/1).
    fs : ndarray, shape (4,)
        Scratch (corner forces).
    """
    ok = math.isfinite(ax_m) and math.isfinite(ay_m) and math.isfinite(t)
    out[O_MISSING] = 0.0 if ok else 1.0
    if st[S_STARTED] < 0.5:
        if not (math.isfinite(t) and math.isfinite(ax_m) and math.isfinite(ay_m)):
            for i in range(4):
                out[O_FZ + i] = p[P_FZ0 + i]
            out[O_ROLL] = 0.0
            out[O_PITCH] = 0.0
            out[O_AX] = 0.0
            out[O_AY] = 0.0
            return
        st[S_AX] = ax_m
        st[S_AY] = ay_m
        st[S_STARTED] = 1.0
        st[S_TLAST] = t
        dt = 0.0
    else:
        dt = t - st[S_TLAST] if math.isfinite(t) else 0.0
        if not dt > 0.0:
            dt = 0.0
        if dt > _DT_MAX:
            dt = _DT_MAX
        if dt > 0.0:
            st[S_TLAST] = t
            alpha = 1.0 - math.exp(-dt / p[P_TAU])
            if math.isfinite(ax_m):
                st[S_AX] += alpha * (ax_m - st[S_AX])
            if math.isfinite(ay_m):
                st[S_AY] += alpha * (ay_m - st[S_AY])
    g = p[P_G]
    cphi, sphi = math.cos(st[S_PHI]), math.sin(st[S_PHI])
    cth, sth = math.cos(st[S_TH]), math.sin(st[S_TH])
    ax = (st[S_AX] + g * sth) / cth
    ay = (st[S_AY] - g * sphi * cth) / cphi
    if dt > 0.0:
        n = int(math.ceil(dt / SUBSTEP))
        h = dt / n
        for _ in range(n):
            ride_substep(st, p, ax, ay, h, fs)
    corner_forces(st, p, fs)
    ms, mus, rw = p[P_MS], p[P_MUS], p[P_RW]
    l = p[P_A] + p[P_B]
    dlat_f = (ms * p[P_B] / l * p[P_HRCF] + 2.0 * mus * rw) * ay / p[P_TF]
    dlat_r = (ms * p[P_A] / l * p[P_HRCR] + 2.0 * mus * rw) * ay / p[P_TR]
    dlong = 2.0 * mus * rw * ax / l
    out[O_FZ + 0] = p[P_FZ0] + fs[0] - dlat_f - dlong
    out[O_FZ + 1] = p[P_FZ1] + fs[1] + dlat_f - dlong
    out[O_FZ + 2] = p[P_FZ2] + fs[2] - dlat_r + dlong
    out[O_FZ + 3] = p[P_FZ3] + fs[3] + dlat_r + dlong
    out[O_ROLL] = st[S_PHI]
    out[O_PITCH] = st[S_TH]
    out[O_AX] = ax
    out[O_AY] = ay


@njit(cache=True)
def vertical_load_run(st, p, T, AX, AY, OUT):
    """:func:`vertical_load_step` over every row (the batch path: the same kernel)."""
    fs = np.empty(4)
    row = np.empty(N_OUT)
    for k in range(T.shape[0]):
        vertical_load_step(st, p, T[k], AX[k], AY[k], row, fs)
        for j in range(N_OUT):
            OUT[k, j] = row[j]


class VerticalLoadObserver:
    """Fz per wheel from the ride model (module docstring), with roll, pitch and planar a_x, a_y.

    Parameters
    ----------
    vehicle : VehicleParams, optional
        Table 4 by default; springs, dampers, anti-roll bars, roll-centre heights, inertias and
        unsprung mass from the file or their documented defaults.
    accel_time_constant : float, optional
        First-order low-pass of the accelerometer readings [s].

    Examples
    --------
    >>> obs = VerticalLoadObserver()
    >>> out = obs.run(t, ax, ay)          # doctest: +SKIP
    >>> out["fz"].shape                   # doctest: +SKIP
    (n, 4)
    """

    def __init__(self, vehicle=None, *, accel_time_constant: float = ACCEL_TIME_CONSTANT):
        self.vehicle = vehicle
        self.accel_time_constant = accel_time_constant

    def reset(self) -> None:
        """Start a new stream (body at rest on its springs)."""
        veh = self.vehicle if self.vehicle is not None else load_vehicle()
        self._p = pack_params(veh, self.accel_time_constant)
        self._st = np.zeros(N_STATE)

    def _ensure(self):
        if not hasattr(self, "_st"):
            self.reset()

    def run(self, t, ax, ay) -> dict[str, np.ndarray]:
        """Continue the stream over arrays of samples (the same kernel as :meth:`step`).

        Parameters
        ----------
        t : array_like, shape (n,)
            Time stamps [s].
        ax, ay : array_like, shape (n,)
            Accelerometer readings in the body frame [m/s^2] (NaN: missing).

        Returns
        -------
        dict
            ``fz`` (n, 4) [N]; ``roll``, ``pitch`` (n,) [rad]; ``ax``, ``ay`` (n,) planar
            accelerations [m/s^2]; ``missing`` (n,) bool.
        """
        self._ensure()
        T = np.ascontiguousarray(t, dtype=float)
        OUT = np.empty((T.size, N_OUT))
        vertical_load_run(
            self._st, self._p, T, np.asarray(ax, float).ravel(), np.asarray(ay, float).ravel(), OUT
        )
        return {
            "fz": OUT[:, O_FZ : O_FZ + 4],
            "roll": OUT[:, O_ROLL],
            "pitch": OUT[:, O_PITCH],
            "ax": OUT[:, O_AX],
            "ay": OUT[:, O_AY],
            "missing": OUT[:, O_MISSING] > 0.5,
        }

    def step(self, t: float, ax: float, ay: float) -> dict[str, np.ndarray]:
        """One sample; the same outputs as :meth:`run` with n = 1."""
        return self.run(np.array([t], float), np.array([ax], float), np.array([ay], float))

    def __repr__(self) -> str:
        return f"VerticalLoadObserver(accel_time_constant={self.accel_time_constant})"


__all__ = [
    "ACCEL_TIME_CONSTANT",
    "VerticalLoadObserver",
    "pack_params",
    "pitch_gradient",
    "vertical_load_step",
]
