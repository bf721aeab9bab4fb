"""The observer stages of the physics-first estimator: the sideslip state and the force observers.

:class:`SideslipStage` (after conditioning) runs the sideslip observer
(:mod:`tireforce.observers.sideslip`) on the guarded sensor sample and writes ``sideslip``
(layout :data:`SIDESLIP_FIELDS`): u, v, r and beta with its sigma. The kinematics stage
reads u, v and r from it, so the slip angles of the physics-first estimator are the
observer's (S21/S22 of its state).

:class:`ObserverStage` chains the three force observers per sample - the ride model's Fz
(:mod:`~tireforce.observers.vertical_load`), the wheel-spin Fx
(:mod:`~tireforce.observers.wheel_spin`; hub torques when the stream carries them, else the
m a_x split) and the planar-axle Fy (:mod:`~tireforce.observers.axle_lateral`, split with
the sideslip slip angles and the friction estimate) - and writes ``observed`` (layout
:data:`OBSERVED_FIELDS`). It reads the friction estimate one sample late
(``delayed_reads``), so a friction fusion may later use the observed forces.

Both read the input guard's flags (:data:`tireforce.types.FLAG_BITS`): on ``reinitialise``
(a time gap, the drive-off after a standstill) their filters start again from that sample
(the ride model in the pose its inputs hold it in, :func:`ride_equilibrium`); at
``standstill`` the force observers read no motion (static loads, Fx from the hub torques
alone, Fy 0); an accelerometer axis the guard rejects is bridged by the kinematics of the
sideslip state, a_x = u' - v r, a_y = v' + u r (:func:`kinematic_accelerations`).

Both read the loaded mass of the sample (field ``mass``, written by the earlier
:class:`tireforce.observers.mass.MassStage`; ``mass_input``): the sideslip observer's planar
axle forces and axle loads, the ride model's sprung mass, inertias and static loads, the
wheel-spin x balance's m and the planar axle equations' m and yaw inertia scale with m_hat /
m_0 (:func:`refresh_mass`; each module's ``MASS_SLOTS``). The mass stage reads only the
guarded sensors, so there is no loop and no delay.

Both call one compiled per-sample kernel in ``step`` and ``run`` (batch == step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call, First
from tireforce.nrt import borrowed
from tireforce.observers import axle_lateral as al
from tireforce.observers import rate_filter as rf
from tireforce.observers import vertical_load as vl
from tireforce.observers import wheel_spin as ws
from tireforce.observers.mass import file_mass_row, scale_slots
from tireforce.observers.sideslip import (
    F_ST,
    N_FLOAT,
    N_OUT,
    O_BETA,
    O_FLAGS,
    O_R,
    O_SBETA,
    O_U,
    O_V,
    SideslipSettings,
    parameter_array,
    sideslip_kernel,
)
from tireforce.observers.sideslip import MASS_SLOTS as SIDESLIP_MASS_SLOTS
from tireforce.observers.sideslip import P_M as SIDESLIP_P_M
from tireforce.params.vehicle import GRAVITY
from tireforce.sensors.guard import AX, AY, DELTA_FL, N_CHANNELS, OMEGA, TORQUE, U_GPS, YAW_RATE
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_REINIT = FLAG_BITS["reinitialise"]
_STAND = FLAG_BITS["standstill"]

#: Layout of the ``sideslip`` field.
SIDESLIP_FIELDS = ("u", "v", "yaw_rate", "beta", "beta_sigma", "flags")
S_U, S_V, S_R, S_BETA, S_SBETA, S_FLAGS = range(6)
N_SIDESLIP = len(SIDESLIP_FIELDS)

#: Layout of the ``observed`` field: Fx, Fy, Fz per wheel [N], planar a_x, a_y [m/s^2],
#: yaw acceleration [rad/s^2], roll, pitch [rad], missing input (0/1), torque path (0/1).
OBSERVED_FIELDS = (
    *(f"fx_{w}" for w in ("fl", "fr", "rl", "rr")),
    *(f"fy_{w}" for w in ("fl", "fr", "rl", "rr")),
    *(f"fz_{w}" for w in ("fl", "fr", "rl", "rr")),
    "ax",
    "ay",
    "yaw_acceleration",
    "roll",
    "pitch",
    "missing",
    "torque_path",
)
B_FX, B_FY, B_FZ = 0, 4, 8
B_AX, B_AY, B_RDOT, B_ROLL, B_PITCH, B_MISSING, B_TORQUE = range(12, 19)
N_OBSERVED = len(OBSERVED_FIELDS)


@njit(cache=True)
def sideslip_stage_kernel(z, ok, t, flags, has_u, prm, fs, zbuf, row, out, mass, prm0):
    """One guarded sample through the sideslip observer; fills ``out`` (``SIDESLIP_FIELDS``).

    On the guard's ``reinitialise`` (a time gap, the drive-off after a standstill) the
    observer starts again from this sample (u from GPS or the wheels, v = 0). ``mass``: the
    mass observer's [m_hat, sigma] of this sample [kg]; the mass slots of ``prm``
    (:data:`tireforce.observers.sideslip.MASS_SLOTS`) are refreshed from the file's
    ``prm0`` by m_hat / m_0 (:func:`tireforce.observers.mass.scale_slots`).
    """
    scale_slots(prm, prm0, SIDESLIP_MASS_SLOTS, mass[0] / prm0[SIDESLIP_P_M])
    for c in range(z.shape[0]):
        zbuf[c] = z[c] if ok[c] else math.nan
    if flags & _REINIT:
        fs[F_ST + 1] = 0.0  # not started: initialised from this sample
    sideslip_kernel(zbuf, t, math.nan, math.nan, has_u, prm, fs, row)
    out[S_U] = row[O_U]
    out[S_V] = row[O_V]
    out[S_R] = row[O_R]
    out[S_BETA] = row[O_BETA]
    out[S_SBETA] = row[O_SBETA]
    out[S_FLAGS] = row[O_FLAGS]


@njit(cache=True)
def sideslip_stage_run_kernel(Z, OK, T, FLAGS, has_u, prm, fs, zbuf, row, OUT, MASS, prm0):
    """:func:`sideslip_stage_kernel` over every row (``MASS`` one row: every sample's;
    ``zbuf``, ``row``: its work arrays)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    Z, OK, T, FLAGS = borrowed(Z), borrowed(OK), borrowed(T), borrowed(FLAGS)
    prm, fs, OUT = borrowed(prm), borrowed(fs), borrowed(OUT)
    zbuf, row, MASS, prm0 = borrowed(zbuf), borrowed(row), borrowed(MASS), borrowed(prm0)
    for i in range(Z.shape[0]):
        sideslip_stage_kernel(Z[i], OK[i], T[i, 0], FLAGS[i, 0], has_u, prm, fs, zbuf, row,
                              OUT[i], MASS[min(i, MASS.shape[0] - 1)], prm0)  # fmt: skip


class SideslipStage(Stage):
    """The sideslip observer as a stage (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
    model : AxleTireModel
        The identified (or vehicle-file) axle tire model.
    settings : SideslipSettings, optional
    dt : float
        Nominal sample time, used only for a missing time stamp [s].
    mass_input : bool
        Read the mass observer's estimate of the sample (field ``mass``,
        :class:`tireforce.observers.mass.MassStage`, an earlier stage): the planar axle
        forces and axle loads take m_hat and the yaw inertia scaled with it. False: the
        vehicle file's mass.
    """

    name = "sideslip"
    reads = ("z", "ok", "t", "flags")
    writes = {"sideslip": (N_SIDESLIP, float)}

    def __init__(self, vehicle, model, settings: SideslipSettings | None = None, dt=0.01,
                 mass_input: bool = False):  # fmt: skip
        self.vehicle = vehicle
        self.model = model
        self.settings = settings if settings is not None else SideslipSettings()
        self.prm = parameter_array(vehicle, model, self.settings, float(dt))
        self.prm0 = self.prm.copy()  # the file's mass slots (refreshed from m_hat)
        self.mass_input = bool(mass_input)
        if self.mass_input:
            self.reads = (*self.reads, "mass")
        self._file_mass = file_mass_row(vehicle)  # the stand-in: m_0
        self.has_u = False
        self.reset()

    def reset(self) -> None:
        """A new stream."""
        self.fs = np.zeros(N_FLOAT)
        self._zbuf = np.empty(N_CHANNELS)
        self._row = np.empty(N_OUT)

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        mass = s["mass"] if self.mass_input else self._file_mass[0]
        return Call(sideslip_stage_kernel, (s["z"], s["ok"], First(s["t"]), First(s["flags"]),
                                            self.has_u, self.prm, self.fs, self._zbuf,
                                            self._row, s["sideslip"], mass,
                                            self.prm0))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        mass = np.ascontiguousarray(S["mass"]) if self.mass_input else self._file_mass
        sideslip_stage_run_kernel(S["z"], S["ok"], S["t"], S["flags"], self.has_u, self.prm,
                                  self.fs, self._zbuf, self._row, S["sideslip"], mass,
                                  self.prm0)  # fmt: skip


# ---------------------------------------------------------------------- force observers
N_OBS_WORK = 64

#: Time constants of the rate filters that differentiate the sideslip observer's u and v for
#: the kinematic bridge of the accelerometer [s] (chosen on validation runs: simulator runs
#: of other seeds than the fault matrix's, against the ride model's planar accelerations).
BRIDGE_TIME_CONSTANT_U = 0.1
BRIDGE_TIME_CONSTANT_V = 0.03
#: Noise density the bridge's rate filters assume for u and v, (0.02 m/s)^2 x 0.01 s
#: [m^2/s]: the observer's speed is already a filtered estimate.
BRIDGE_NOISE_DENSITY = 0.02**2 * 0.01
#: Time constant over which a bridged axis moves from its last good reading to the
#: kinematic acceleration [s]: a short dropout is bridged by the change of the kinematics
#: from the last good reading, a long one by the kinematics alone.
BRIDGE_ANCHOR_TIME = 0.2
# bridge state: rate filters of u and v, offsets reading - kinematics of a_x, a_y, last time
B_RF_U, B_RF_V = 0, rf.N_STATE
B_OFF = 2 * rf.N_STATE
B_T = B_OFF + 2
N_BRIDGE = B_T + 1


@njit(cache=True)
def accelerometer_reading(a_x, a_y, roll, pitch):
    """What the body-fixed accelerometer reads for planar accelerations a_x, a_y [m/s^2].

    The inverse of the ride model's gravity correction
    (:func:`tireforce.observers.vertical_load.vertical_load_step`): a_x,m = a_x cos(theta) -
    g sin(theta), a_y,m = a_y cos(phi) + g sin(phi) cos(theta), with its roll phi and
    pitch theta [rad].
    """
    ax_m = a_x * math.cos(pitch) - GRAVITY * math.sin(pitch)
    ay_m = a_y * math.cos(roll) + GRAVITY * math.sin(roll) * math.cos(pitch)
    return ax_m, ay_m


@njit(cache=True)
def _ride_accelerations(sv, pv, x, ax_m, ay_m, tmp, fs, acc):
    """Heave, roll and pitch accelerations of the ride model at rest in the pose ``x``.

    ``x`` = (z, phi, theta); the rates are 0 and the accelerometer reads ``ax_m``,
    ``ay_m``. One :func:`~tireforce.observers.vertical_load.ride_substep` of the model's
    own equations on a copy of its state (``tmp``); ``acc`` = (z'', phi'', theta'').
    """
    for j in range(vl.N_STATE):
        tmp[j] = sv[j]
    tmp[vl.S_Z], tmp[vl.S_PHI], tmp[vl.S_TH] = x[0], x[1], x[2]
    tmp[vl.S_ZD] = tmp[vl.S_PHID] = tmp[vl.S_THD] = 0.0
    g = pv[vl.P_G]
    cphi, sphi = math.cos(x[1]), math.sin(x[1])
    cth, sth = math.cos(x[2]), math.sin(x[2])
    ax = (ax_m + g * sth) / cth
    ay = (ay_m - g * sphi * cth) / cphi
    h = 1e-3
    vl.ride_substep(tmp, pv, ax, ay, h, fs)
    acc[0] = tmp[vl.S_ZD] / h
    acc[1] = tmp[vl.S_PHID] / h
    acc[2] = tmp[vl.S_THD] / h


@njit(cache=True)
def ride_equilibrium(sv, pv, ax_m, ay_m, fs):
    """Put the ride model at rest in the pose its inputs hold it in (a restart, in place).

    Solves for the heave, roll and pitch (rates 0) at which the ride model's accelerations
    vanish with the accelerometer reading ``ax_m``, ``ay_m`` held [m/s^2] (Newton, the
    Jacobian by differences: the model is linear but for the gravity terms), so a filter
    that restarts mid-corner does not ring. NaN inputs: the body at rest on its springs.
    """
    sv[vl.S_Z] = sv[vl.S_PHI] = sv[vl.S_TH] = 0.0
    sv[vl.S_ZD] = sv[vl.S_PHID] = sv[vl.S_THD] = 0.0
    if not (math.isfinite(ax_m) and math.isfinite(ay_m)):
        return
    x = np.zeros(3)
    xp = np.empty(3)
    acc = np.empty(3)
    accp = np.empty(3)
    tmp = np.empty(vl.N_STATE)
    J = np.empty((3, 3))
    eps = 1e-6
    for _ in range(4):
        _ride_accelerations(sv, pv, x, ax_m, ay_m, tmp, fs, acc)
        for j in range(3):
            for k in range(3):
                xp[k] = x[k]
            xp[j] += eps
            _ride_accelerations(sv, pv, xp, ax_m, ay_m, tmp, fs, accp)
            for k in range(3):
                J[k, j] = (accp[k] - acc[k]) / eps
        x -= np.linalg.solve(J, acc)
    sv[vl.S_Z], sv[vl.S_PHI], sv[vl.S_TH] = x[0], x[1], x[2]


@njit(cache=True)
def restart_observers(sv, sw, sl, sb):
    """The guard's ``reinitialise``: the observers' filters start again from this sample.

    The ride model restarts (its pose is set by :func:`ride_equilibrium` once the inputs are
    known), the spin-acceleration and yaw-acceleration rate filters, the hub torque's lag
    and the bridge's rate filters restart from their next sample; the rolling-radius
    calibration is kept (a property of the tires, not of the stream).
    """
    sv[vl.S_STARTED] = 0.0
    for i in range(4):
        sw[ws.S_RF + i * rf.N_STATE + rf.STARTED] = 0.0
    sw[ws.S_TQ_OK] = 0.0
    sl[al.S_RF + rf.STARTED] = 0.0
    sb[B_RF_U + rf.STARTED] = 0.0
    sb[B_RF_V + rf.STARTED] = 0.0
    sb[B_OFF] = sb[B_OFF + 1] = 0.0


@njit(cache=True)
def kinematic_accelerations(ss, r, t, sb, pb):
    """Planar a_x = u' - v r and a_y = v' + u r from the sideslip state [m/s^2].

    u' and v' come from rate filters on the sideslip observer's u and v (state ``sb``,
    parameters ``pb`` = q_u, s, q_v, anchor time); ``r`` is the yaw rate [rad/s]. The filters run on
    every sample, so they are settled when the accelerometer is lost.
    """
    rf.rate_kf_step(sb[B_RF_U : B_RF_U + rf.N_STATE], ss[S_U], t, pb[0], pb[1])
    rf.rate_kf_step(sb[B_RF_V : B_RF_V + rf.N_STATE], ss[S_V], t, pb[2], pb[1])
    if not math.isfinite(r):
        r = ss[S_R]
    u_dot = sb[B_RF_U + rf.XDOT] if sb[B_RF_U + rf.STARTED] > 0.5 else 0.0
    v_dot = sb[B_RF_V + rf.XDOT] if sb[B_RF_V + rf.STARTED] > 0.5 else 0.0
    return u_dot - ss[S_V] * r, v_dot + ss[S_U] * r


@njit(cache=True)
def _bridged(reading, usable, kinematic, sb, j, fade):
    """One accelerometer axis: the reading, or its bridge (offset ``sb[j]`` faded)."""
    if usable:
        sb[j] = reading - kinematic
        return reading
    sb[j] *= fade
    return kinematic + sb[j]


@njit(cache=True)
def refresh_mass(mass, pv, pw, pl, p0):
    """The force observers' mass-dependent parameters for the estimate ``mass`` [kg], in place.

    The one place where the observers read the mass observer's m_hat
    (:mod:`tireforce.observers.mass`): from the file's parameters ``p0`` = (pv0, pw0, pl0)
    concatenated, the ride model's sprung mass, inertias and static loads
    (:func:`tireforce.observers.vertical_load.refresh_mass`), the wheel-spin balance's m
    (:data:`tireforce.observers.wheel_spin.MASS_SLOTS`) and the planar equations' m and yaw
    inertia (:data:`tireforce.observers.axle_lateral.MASS_SLOTS`) scale by m_hat / m_0.
    """
    nv, nw = pv.shape[0], pw.shape[0]
    pw0 = p0[nv : nv + nw]
    ratio = mass[0] / pw0[ws.P_M]
    vl.refresh_mass(pv, p0[:nv], ratio)
    scale_slots(pw, pw0, ws.MASS_SLOTS, ratio)
    scale_slots(pl, p0[nv + nw :], al.MASS_SLOTS, ratio)


@njit(cache=True)
def observer_kernel(z, ok, t, flags, ss, alpha, mu, has_u, has_torque, pv, pw, pl, pb, sv, sw,
                    sl, sb, work, out, mass, p0):  # fmt: skip
    """One sample through the vertical, longitudinal and lateral observers (in that order).

    Parameters
    ----------
    z, ok : ndarray, shape (N_CHANNELS,)
        Sensor sample and the guard's usable-channel mask.
    t : float
        Time stamp [s].
    flags : int
        The guard's flag bits: ``reinitialise`` restarts the filters
        (:func:`restart_observers`); at ``standstill`` the car does not move, so the
        observers read planar accelerations and a yaw rate of 0 (the sensors' noise and
        offsets are not forces): Fz static, Fx from the hub torques alone, Fy 0.
    ss : ndarray, shape (N_SIDESLIP,)
        The sideslip state: u, v and r for the kinematic bridge.
    alpha : ndarray, shape (4,)
        Slip angles of the sideslip state [rad].
    mu : float
        Friction estimate of the previous sample [-] (<= 0: the observers' nominal).
    has_u, has_torque : bool
        Whether the stream carries the GPS/INS speed and the four hub torques.
    pv, pw, pl, pb : ndarray
        Parameters of the three observers and of the bridge; ``sv``, ``sw``, ``sl``, ``sb``
        their states.
    work : ndarray, shape (N_OBS_WORK,)
    out : ndarray, shape (N_OBSERVED,)
    mass : ndarray, shape (N_MASS,)
        The mass observer's [m_hat, sigma] of this sample [kg] (:func:`refresh_mass`) and
        its x balance's offset [c_0, sigma] [N] (the brake deficit's resistive offset,
        :func:`tireforce.observers.wheel_spin.resistive_offset`; NaN: the file's model).
    p0 : ndarray
        The file's ``pv``, ``pw``, ``pl`` concatenated.

    Notes
    -----
    The kinematic bridge: an accelerometer axis the guard rejects (missing, a spike, a
    bias step, a unit change) is replaced by the kinematic acceleration of the sideslip
    state (:func:`kinematic_accelerations`), read as the accelerometer would
    (:func:`accelerometer_reading`), so the ride model neither holds a stale value nor
    rings when the channel comes back. Bridged rows are ``missing`` in ``observed``.
    """
    refresh_mass(mass, pv, pw, pl, p0)
    if flags & _REINIT:
        restart_observers(sv, sw, sl, sb)
    at_rest = (flags & _STAND) != 0
    r = z[YAW_RATE] if ok[YAW_RATE] else math.nan
    ax_k, ay_k = kinematic_accelerations(ss, r, t, sb, pb)
    if at_rest:
        ax_k = ay_k = 0.0
        r = 0.0
    ax_b, ay_b = accelerometer_reading(ax_k, ay_k, sv[vl.S_PHI], sv[vl.S_TH])
    dt = t - sb[B_T] if (math.isfinite(t) and math.isfinite(sb[B_T])) else 0.0
    if math.isfinite(t):
        sb[B_T] = t
    fade = math.exp(-max(dt, 0.0) / pb[3])
    ax_m = _bridged(z[AX], ok[AX] and not at_rest, ax_b, sb, B_OFF, fade)
    ay_m = _bridged(z[AY], ok[AY] and not at_rest, ay_b, sb, B_OFF + 1, fade)
    if at_rest:
        sb[B_OFF] = sb[B_OFF + 1] = 0.0
    bridged = not (ok[AX] and ok[AY]) and not at_rest
    d_fl = z[DELTA_FL] if ok[DELTA_FL] else math.nan
    d_fr = z[DELTA_FL + 1] if ok[DELTA_FL + 1] else math.nan
    if sv[vl.S_STARTED] < 0.5 and flags & _REINIT:
        ride_equilibrium(sv, pv, ax_m, ay_m, work[16:20])
    ov = work[0 : vl.N_OUT]
    vl.vertical_load_step(sv, pv, t, ax_m, ay_m, ov, work[16:20])
    fz = ov[vl.O_FZ : vl.O_FZ + 4]
    omega = work[20:24]
    torque = work[24:28]
    for k in range(4):
        omega[k] = z[OMEGA + k] if ok[OMEGA + k] else math.nan
        torque[k] = z[TORQUE + k] if (has_torque and ok[TORQUE + k]) else math.nan
    u = z[U_GPS] if (has_u and ok[U_GPS]) else math.nan
    ow = work[28 : 28 + ws.N_OUT]
    # the wheel-centre speeds u - r y_i of the slip ratios: a yaw rate the guard rejects (a
    # spike gate in a steep yaw transient) bridged by the sideslip observer's, not 0 (at
    # 0.4 rad/s and 10 m/s a yaw rate of 0 moves a front wheel's slip by ~0.02, and the
    # brake deficit's slip evidence with it; issue 12, quantisation)
    r_w = r if math.isfinite(r) else ss[S_R]
    ws.wheel_spin_step(sw, pw, t, omega, torque, has_torque, fz, u, ov[vl.O_AX], ov[vl.O_AY],
                       r_w, d_fl, d_fr, ow, ok[AX] or at_rest, mass[2], mass[3])  # fmt: skip
    fx = ow[ws.O_FX : ws.O_FX + 4]
    ol = work[42 : 42 + al.N_OUT]
    mu_in = mu if mu > 0.05 else math.nan
    al.axle_lateral_step(sl, pl, t, ov[vl.O_AY], r, d_fl, d_fr, fx, fz, alpha, mu_in, ol,
                         work[48:64])  # fmt: skip
    for k in range(4):
        out[B_FX + k] = fx[k]
        out[B_FY + k] = ol[al.O_FY + k]
        out[B_FZ + k] = fz[k]
    out[B_AX] = ov[vl.O_AX]
    out[B_AY] = ov[vl.O_AY]
    out[B_RDOT] = ol[al.O_RDOT]
    out[B_ROLL] = ov[vl.O_ROLL]
    out[B_PITCH] = ov[vl.O_PITCH]
    missing = bridged or ov[vl.O_MISSING] > 0.5 or ow[ws.O_MISSING] > 0.5 or ol[al.O_MISSING] > 0.5
    out[B_MISSING] = 1.0 if missing else 0.0
    out[B_TORQUE] = 1.0 if has_torque else 0.0


@njit(cache=True)
def observer_run_kernel(Z, OK, T, FLAGS, SS, SLIPS, MU, has_u, has_torque, pv, pw, pl, pb, sv,
                        sw, sl, sb, work, OUT, MASS, p0):  # fmt: skip
    """:func:`observer_kernel` over every row (``MU`` already the previous sample's; ``MASS``
    one row: every sample's; ``work``: its work array)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    Z, OK, T, FLAGS = borrowed(Z), borrowed(OK), borrowed(T), borrowed(FLAGS)
    SS, SLIPS, MU, pv = borrowed(SS), borrowed(SLIPS), borrowed(MU), borrowed(pv)
    pw, pl, pb, sv = borrowed(pw), borrowed(pl), borrowed(pb), borrowed(sv)
    sw, sl, sb, OUT = borrowed(sw), borrowed(sl), borrowed(sb), borrowed(OUT)
    work, MASS, p0 = borrowed(work), borrowed(MASS), borrowed(p0)
    for i in range(Z.shape[0]):
        observer_kernel(Z[i], OK[i], T[i, 0], FLAGS[i, 0], SS[i], SLIPS[i, 4:8], MU[i], has_u,
                        has_torque, pv, pw, pl, pb, sv, sw, sl, sb, work, OUT[i],
                        MASS[min(i, MASS.shape[0] - 1)], p0)  # fmt: skip


def bridge_params(
    time_constant_u: float = BRIDGE_TIME_CONSTANT_U,
    time_constant_v: float = BRIDGE_TIME_CONSTANT_V,
    anchor_time: float = BRIDGE_ANCHOR_TIME,
) -> np.ndarray:
    """Parameters of the kinematic bridge: q of u's and v's rate filters, s, anchor time."""
    if not anchor_time > 0:
        raise ValueError(f"anchor_time must be positive [s], got {anchor_time!r}")
    s = BRIDGE_NOISE_DENSITY
    return np.array(
        [rf.intensity_for(time_constant_u, s), s, rf.intensity_for(time_constant_v, s),
         float(anchor_time)]
    )  # fmt: skip


class ObserverStage(Stage):
    """Fz, Fx, Fy per wheel from the physics observers (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        Springs, dampers, anti-roll bars, wheel inertia, mass, geometry (documented
        defaults where the file omits them).
    friction_feedback : bool
        Read the friction estimate of the previous sample (the lateral split's grip
        utilisation). False when the friction stage itself reads the observed forces (the
        fusion): the loop would then have no one-sample delay in ``run``; the split uses
        the nominal friction.
    settings : dict, optional
        ``load_exponent`` (the lateral split) and ``yaw_filter`` (the yaw-acceleration
        filter; :func:`~tireforce.observers.axle_lateral.pack_params`),
        ``relaxation_length`` [m], ``torque_free_split``, ``brake_deficit``, ``crr_prior``
        [s], ``brake_noise_band`` [-], ``torque_free_noise_time`` [s] and
        ``brake_evidence_time`` [s] (the wheel-spin observer); absent: the module defaults.
    tire_model : AxleTireModel, optional
        The identified axle tire; its split exponents serve ``load_exponent="identified"``.
    mass_input : bool
        Read the mass observer's estimate of the sample (field ``mass``,
        :class:`tireforce.observers.mass.MassStage`, an earlier stage;
        :func:`refresh_mass`). False: the vehicle file's mass.
    """

    name = "observer"
    reads = ("z", "ok", "t", "flags", "sideslip", "slips")
    delayed_reads = ("friction",)
    writes = {"observed": (N_OBSERVED, float)}

    def __init__(self, vehicle, friction_feedback: bool = True, settings=None,
                 tire_model=None, mass_input: bool = False) -> None:  # fmt: skip
        self.vehicle = vehicle
        self.friction_feedback = bool(friction_feedback)
        if not self.friction_feedback:  # a friction stage that reads the observed forces
            self.delayed_reads = ()
        self.mass_input = bool(mass_input)
        if self.mass_input:
            self.reads = (*self.reads, "mass")
        self._file_mass = file_mass_row(vehicle)  # the stand-in: m_0
        settings = dict(settings or {})
        self.pv = vl.pack_params(vehicle)
        spin_keys = (
            "relaxation_length",
            "torque_free_split",
            "brake_deficit",
            "crr_prior",
            "brake_noise_band",
            "torque_free_noise_time",
            "brake_evidence_time",
            "spin_offset",
        )
        spin = {k: settings[k] for k in spin_keys if k in settings}
        lateral = {k: settings[k] for k in ("load_exponent", "yaw_filter") if k in settings}
        self.pw = ws.pack_params(vehicle, **spin)
        self.pl = al.pack_params(vehicle, **lateral, tire_model=tire_model)
        self.pb = bridge_params()
        self.p0 = np.concatenate([self.pv, self.pw, self.pl])  # the file's (refresh_mass)
        self.has_u = False
        self.has_torque = False
        self.reset()

    def reset(self) -> None:
        """A new stream: body at rest on its springs, radii nominal, no torque history."""
        self.sv = np.zeros(vl.N_STATE)
        self.sw = ws.new_state(self.pw)
        self.sl = np.zeros(al.N_STATE)
        self.sl[al.S_FZ : al.S_FZ + 4] = 1.0
        self.sb = np.zeros(N_BRIDGE)
        self.sb[B_T] = math.nan
        self._work = np.empty(N_OBS_WORK)

    def step(self, s) -> None:
        """One sample (``s["friction"]`` still holds the previous sample's estimate;
        :meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        mu = First(s["friction"]) if self.friction_feedback else 0.0
        return Call(observer_kernel, (s["z"], s["ok"], First(s["t"]), First(s["flags"]),
                                      s["sideslip"], s["slips"][4:8], mu, self.has_u,
                                      self.has_torque, self.pv, self.pw, self.pl, self.pb,
                                      self.sv, self.sw, self.sl, self.sb, self._work,
                                      s["observed"],
                                      s["mass"] if self.mass_input else self._file_mass[0],
                                      self.p0))  # fmt: skip

    def run(self, S, mu_first: float = 0.0) -> None:
        """A recording; the friction column shifted by one row (``mu_first`` before row 0)."""
        mu = np.zeros(len(S["z"]))
        if len(mu) and self.friction_feedback:
            mu[0] = mu_first
            mu[1:] = S["friction"][:-1, 0]
        observer_run_kernel(S["z"], S["ok"], S["t"], S["flags"],
                            np.ascontiguousarray(S["sideslip"]),
                            np.ascontiguousarray(S["slips"]), mu, self.has_u, self.has_torque,
                            self.pv, self.pw, self.pl, self.pb, self.sv, self.sw, self.sl,
                            self.sb, self._work, S["observed"],
                            np.ascontiguousarray(S["mass"]) if self.mass_input
                            else self._file_mass, self.p0)  # fmt: skip


def observed_features(obs: np.ndarray, vehicle) -> np.ndarray:
    """The residual learners' normalised inputs from ``observed`` rows (n, N_OBSERVED).

    The columns of :func:`tireforce.forces.residual.normalised_features` (a_x / g, a_y / g,
    r' l / g, Fx / Fz0, Fy / Fz0, Fz / Fz0 per wheel, roll, pitch).
    """
    from tireforce.forces.residual import normalised_features

    obs = np.atleast_2d(obs)
    d = {
        "ax": obs[:, B_AX],
        "ay": obs[:, B_AY],
        "yaw_acceleration": obs[:, B_RDOT],
        "fx": obs[:, B_FX : B_FX + 4],
        "fy": obs[:, B_FY : B_FY + 4],
        "fz": obs[:, B_FZ : B_FZ + 4],
        "roll": obs[:, B_ROLL],
        "pitch": obs[:, B_PITCH],
    }
    return normalised_features(d, vehicle)


__all__ = [
    "N_OBSERVED",
    "N_SIDESLIP",
    "OBSERVED_FIELDS",
    "ObserverStage",
    "SIDESLIP_FIELDS",
    "SideslipStage",
    "observed_features",
    "accelerometer_reading",
    "kinematic_accelerations",
    "observer_kernel",
    "restart_observers",
    "ride_equilibrium",
    "sideslip_stage_kernel",
]
