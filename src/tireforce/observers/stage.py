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

Both call one compiled per-sample kernel in ``step`` and ``run`` (batch == step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.observers import axle_lateral as al
from tireforce.observers import vertical_load as vl
from tireforce.observers import wheel_spin as ws
from tireforce.observers.sideslip import (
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
from tireforce.sensors.guard import AX, AY, DELTA_FL, N_CHANNELS, OMEGA, TORQUE, U_GPS, YAW_RATE
from tireforce.stage import Stage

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
def sideslip_stage_kernel(z, ok, t, has_u, prm, fs, zbuf, row, out):
    """One guarded sample through the sideslip observer; fills ``out`` (``SIDESLIP_FIELDS``)."""
    for c in range(z.shape[0]):
        zbuf[c] = z[c] if ok[c] else math.nan
    sideslip_kernel(zbuf, t, math.nan, math.nan, has_u, prm, fs, row)
    out[S_U] = row[O_U]
    out[S_V] = row[O_V]
    out[S_R] = row[O_R]
    out[S_BETA] = row[O_BETA]
    out[S_SBETA] = row[O_SBETA]
    out[S_FLAGS] = row[O_FLAGS]


@njit(cache=True)
def sideslip_stage_run_kernel(Z, OK, T, has_u, prm, fs, OUT):
    """:func:`sideslip_stage_kernel` over every row."""
    zbuf = np.empty(Z.shape[1])
    row = np.empty(N_OUT)
    for i in range(Z.shape[0]):
        sideslip_stage_kernel(Z[i], OK[i], T[i, 0], has_u, prm, fs, zbuf, row, OUT[i])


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
    """

    name = "sideslip"
    reads = ("z", "ok", "t")
    writes = {"sideslip": (N_SIDESLIP, float)}

    def __init__(self, vehicle, model, settings: SideslipSettings | None = None, dt=0.01):
        self.vehicle = vehicle
        self.model = model
        self.settings = settings if settings is not None else SideslipSettings()
        self.prm = parameter_array(vehicle, model, self.settings, float(dt))
        self.has_u = False
        self.reset()

    def reset(self) -> None:
        """A new stream."""
        self.fs = np.zeros(N_FLOAT)
        self._zbuf = np.empty(N_CHANNELS)
        self._row = np.empty(N_OUT)

    def step(self, s) -> None:
        """One sample."""
        sideslip_stage_kernel(s["z"], s["ok"], s["t"][0], self.has_u, self.prm, self.fs,
                              self._zbuf, self._row, s["sideslip"])  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        sideslip_stage_run_kernel(S["z"], S["ok"], S["t"], self.has_u, self.prm, self.fs,
                                  S["sideslip"])  # fmt: skip


# ---------------------------------------------------------------------- force observers
N_OBS_WORK = 64


@njit(cache=True)
def observer_kernel(z, ok, t, alpha, mu, has_u, has_torque, pv, pw, pl, sv, sw, sl, work, out):
    """One sample through the vertical, longitudinal and lateral observers (in that order).

    Parameters
    ----------
    z, ok : ndarray, shape (N_CHANNELS,)
        Sensor sample and the guard's usable-channel mask.
    t : float
        Time stamp [s].
    alpha : ndarray, shape (4,)
        Slip angles of the sideslip state [rad].
    mu : float
        Friction estimate of the previous sample [-] (<= 0: the observers' nominal).
    has_u, has_torque : bool
        Whether the stream carries the GPS/INS speed and the four hub torques.
    pv, pw, pl : ndarray
        Parameters of the three observers; ``sv``, ``sw``, ``sl`` their states.
    work : ndarray, shape (N_OBS_WORK,)
    out : ndarray, shape (N_OBSERVED,)
    """
    ax_m = z[AX] if ok[AX] else math.nan
    ay_m = z[AY] if ok[AY] else math.nan
    r = z[YAW_RATE] if ok[YAW_RATE] else math.nan
    d_fl = z[DELTA_FL] if ok[DELTA_FL] else math.nan
    d_fr = z[DELTA_FL + 1] if ok[DELTA_FL + 1] else math.nan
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
    ws.wheel_spin_step(sw, pw, t, omega, torque, has_torque, fz, u, ov[vl.O_AX], ov[vl.O_AY],
                       r, d_fl, d_fr, ow)  # fmt: skip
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
    missing = ov[vl.O_MISSING] > 0.5 or ow[ws.O_MISSING] > 0.5 or ol[al.O_MISSING] > 0.5
    out[B_MISSING] = 1.0 if missing else 0.0
    out[B_TORQUE] = 1.0 if has_torque else 0.0


@njit(cache=True)
def observer_run_kernel(Z, OK, T, SLIPS, MU, has_u, has_torque, pv, pw, pl, sv, sw, sl, OUT):
    """:func:`observer_kernel` over every row (``MU`` already the previous sample's)."""
    work = np.empty(N_OBS_WORK)
    for i in range(Z.shape[0]):
        observer_kernel(Z[i], OK[i], T[i, 0], SLIPS[i, 4:8], MU[i], has_u, has_torque, pv, pw,
                        pl, sv, sw, sl, work, OUT[i])  # fmt: skip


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
        ``load_exponent`` (the lateral split, :func:`~tireforce.observers.axle_lateral.
        pack_params`) and ``relaxation_length`` [m] (the wheel-spin observer); absent: the
        module defaults.
    """

    name = "observer"
    reads = ("z", "ok", "t", "slips")
    delayed_reads = ("friction",)
    writes = {"observed": (N_OBSERVED, float)}

    def __init__(self, vehicle, friction_feedback: bool = True, settings=None) -> None:
        self.vehicle = vehicle
        self.friction_feedback = bool(friction_feedback)
        if not self.friction_feedback:  # a friction stage that reads the observed forces
            self.delayed_reads = ()
        settings = dict(settings or {})
        self.pv = vl.pack_params(vehicle)
        spin = {k: settings[k] for k in ("relaxation_length",) if k in settings}
        lateral = {k: settings[k] for k in ("load_exponent",) if k in settings}
        self.pw = ws.pack_params(vehicle, **spin)
        self.pl = al.pack_params(vehicle, **lateral)
        self.has_u = False
        self.has_torque = False
        self.reset()

    def reset(self) -> None:
        """A new stream: body at rest on its springs, radii nominal, no torque history."""
        self.sv = np.zeros(vl.N_STATE)
        self.sw = ws.new_state(self.pw)
        self.sl = np.zeros(al.N_STATE)
        self.sl[al.S_FZ : al.S_FZ + 4] = 1.0
        self._work = np.empty(N_OBS_WORK)

    def step(self, s) -> None:
        """One sample (``s["friction"]`` still holds the previous sample's estimate)."""
        mu = s["friction"][0] if self.friction_feedback else 0.0
        observer_kernel(s["z"], s["ok"], s["t"][0], s["slips"][4:8], mu,
                        self.has_u, self.has_torque, self.pv, self.pw, self.pl, self.sv,
                        self.sw, self.sl, self._work, s["observed"])  # fmt: skip

    def run(self, S, mu_first: float = 0.0) -> None:
        """A recording; the friction column shifted by one row (``mu_first`` before row 0)."""
        mu = np.zeros(len(S["z"]))
        if len(mu) and self.friction_feedback:
            mu[0] = mu_first
            mu[1:] = S["friction"][:-1, 0]
        observer_run_kernel(S["z"], S["ok"], S["t"], np.ascontiguousarray(S["slips"]), mu,
                            self.has_u, self.has_torque, self.pv, self.pw, self.pl, self.sv,
                            self.sw, self.sl, S["observed"])  # fmt: skip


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
    "observer_kernel",
    "sideslip_stage_kernel",
]
