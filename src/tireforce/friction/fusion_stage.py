"""The friction fusion and the road posterior as stages of the physics-first estimator.

:class:`FusionStage` feeds :func:`tireforce.friction.fusion.fusion_update` with the force
observers' Fx, Fz per wheel and Fy per axle (field ``observed``), the slip ratios and the
sideslip observer's slip angles (``slips``), the estimated speed (``sideslip``) and the input
guard's flags (``flags``), and writes ``friction`` = [mu, sigma, observable, 0] (the layout
of :class:`tireforce.friction.stage.FrictionStage`; the last entry, a held saturation value
there, is always 0) and ``friction_wheels`` = mu fl, fr, rl, rr. The input sigmas and the
sigma calibration are the friction engineer's validation values (``results/friction.json``,
calibration with estimated inputs).

:class:`PosteriorRoadStage` turns mu and sigma into the road posterior
(:func:`tireforce.road.posterior.road_posterior_kernel`, hysteresis in seconds) and writes
``road`` = [class for the force modules, the same, 1] and ``road_decided`` (-1: "unknown").
While the road is unknown the force modules of the most probable class are used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call, First
from tireforce.friction.fusion import (
    I_ALPHA,
    I_FLAGS,
    I_FX,
    I_FY,
    I_FZ,
    I_KAPPA,
    I_MU_EXT,
    I_SALP,
    I_SFX,
    I_SFY,
    I_SIG_EXT,
    I_SKAP,
    I_SPEED,
    N_INPUTS,
    N_LP,
    N_OUTPUTS,
    N_STATE,
    O_MU,
    O_MUW,
    O_OBS,
    O_SIG,
    P_SOBS,
    S_JMP,
    S_LP,
    S_LPT,
    S_PERS,
    S_STARTED,
    FusionSettings,
    fault_mask,
    fusion_update,
    state_views,
    stiffness_priors,
)
from tireforce.nrt import borrowed
from tireforce.observers.stage import B_FX, B_FY, B_FZ, S_U
from tireforce.road.posterior import N_POSTERIOR_STATE, PosteriorSettings, road_posterior_kernel
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_REINIT = FLAG_BITS["reinitialise"]

#: One-sigma errors of the inputs this stage is fed (the physics mode's observers and
#: slips) and the sigma calibration factor, measured on the cross-plant validation runs by
#: benchmarks/bench_friction.py (results/friction.json, "pipeline_calibration": the inputs'
#: RMS errors; the least scale whose 1-sigma band covers >= 68 % and 2-sigma band >= 90 %).
#: The former values (256 N, 157 N, 0.045, 0.019 rad; scale 1.75) were the errors of other
#: inputs (PhysObs forces, the networks mode's slips), up to 9 times too large here: the
#: slip-ratio sigma alone kept every longitudinal point below its significance. Re-measured
#: after the sideslip observer gained its friction state (the slip-angle error fell from
#: 0.0136 to 0.0033 rad), and again after the guard's wheel-slip gate and the first-order
#: hold of the torque lag (slip ratio 0.0048 -> 0.0043, scale 1.0 -> 0.95), and after the
#: loaded-mass observer (fx 41 -> 36 N, fy 65 -> 61 N, slip
#: ratio 0.0043 -> 0.0040, scale 0.95 -> 1.0), and after the wheel-spin observer's relaxation
#: length went to 0 and the guard's stuck check changed (2026-12-20: fx 35.5 N, fy 59.6 N,
#: slip ratio 0.0040, slip angle 0.0031, all within 4 % of these; scale 1.0 -> 0.95); a test
#: holds these to the committed calibration.
INPUT_SIGMAS = {"fx": 36.0, "fy": 61.0, "slip_ratio": 0.0040, "slip_angle": 0.0031}
SIGMA_SCALE = 0.95


@njit(cache=True)
def fusion_inputs(obs, slips, ss, flags, sig, z):
    """The fusion's input row (:data:`tireforce.friction.fusion.INPUT_COLUMNS`)."""
    for i in range(4):
        z[I_FX + i] = obs[B_FX + i]
        z[I_FZ + i] = obs[B_FZ + i]
        z[I_KAPPA + i] = slips[i]
        z[I_SFX + i] = sig[0]
        z[I_SKAP + i] = sig[2]
    for a in range(2):
        z[I_FY + a] = obs[B_FY + 2 * a] + obs[B_FY + 2 * a + 1]
        z[I_ALPHA + a] = 0.5 * (slips[4 + 2 * a] + slips[5 + 2 * a])
        z[I_SFY + a] = sig[1]
        z[I_SALP + a] = sig[3]
    z[I_MU_EXT] = math.nan
    z[I_SIG_EXT] = math.nan
    z[I_SPEED] = ss[S_U]
    z[I_FLAGS] = flags


@njit(cache=True)
def restart_fusion_inputs(st):
    """The guard's ``reinitialise``: the inputs' low-pass and the bends' persistence restart.

    mu, its covariance and the slip stiffnesses are kept: they belong to the road and the
    tires, not to the stream, and the random walk has grown mu's sigma over the gap. The
    row itself is a fault row (the stage's mask holds ``reinitialise``): no update on it,
    and none while the restarted observers settle.
    """
    if st[S_STARTED] == 0.0:
        return
    for i in range(N_LP):
        st[S_LP + i] = math.nan
        st[S_LPT + i] = -math.inf
        st[S_JMP + i] = 0.0
    for i in range(6):
        st[S_PERS + i] = math.nan


@njit(cache=True)
def fusion_stage_kernel(obs, slips, ss, flags, t, sig, scale, st, views, prm, c_prior, mask, z,
                        o, fr, wheels):  # fmt: skip
    """One sample: inputs, the fusion kernel, the ``friction`` and ``friction_wheels`` rows.

    ``views``: :func:`~tireforce.friction.fusion.state_views` of ``st``.
    """
    if flags & _REINIT:
        restart_fusion_inputs(st)
    fusion_inputs(obs, slips, ss, flags, sig, z)
    x, P, zf, fresh, jump, ob, h, so, wk = views
    fusion_update(z, t, st, x, P, zf, fresh, jump, ob, h, so, wk, prm, c_prior, mask, o)
    fr[0] = o[O_MU]
    fr[1] = o[O_SIG] * scale
    fr[2] = o[O_OBS]
    fr[3] = 0.0
    for i in range(4):
        wheels[i] = o[O_MUW + i]


@njit(cache=True)
def fusion_stage_run_kernel(OBS, SLIPS, SS, FLAGS, T, sig, scale, st, prm, c_prior, mask,
                            z, o, FR, WHEELS):  # fmt: skip
    """:func:`fusion_stage_kernel` over every row (``z``, ``o``: its work arrays)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    OBS, SLIPS, SS, FLAGS = borrowed(OBS), borrowed(SLIPS), borrowed(SS), borrowed(FLAGS)
    T, sig, st, prm = borrowed(T), borrowed(sig), borrowed(st), borrowed(prm)
    c_prior, z, o = borrowed(c_prior), borrowed(z), borrowed(o)
    FR, WHEELS = borrowed(FR), borrowed(WHEELS)
    views = state_views(st)  # made once, not per sample
    for i in range(OBS.shape[0]):
        fusion_stage_kernel(OBS[i], SLIPS[i], SS[i], FLAGS[i, 0], T[i, 0], sig, scale, st,
                            views, prm, c_prior, mask, z, o, FR[i], WHEELS[i])  # fmt: skip


class FusionStage(Stage):
    """mu and its sigma from the tires (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        Slip-stiffness priors of the fusion.
    settings : FusionSettings, optional
    input_sigmas : dict, optional
        One-sigma errors of the inputs (keys of :data:`INPUT_SIGMAS`), default those.
    sigma_scale : float, optional
        Calibration factor of the reported sigma, default :data:`SIGMA_SCALE`.
    """

    name = "friction"
    reads = ("observed", "slips", "sideslip", "flags", "t")
    writes = {"friction": (4, float), "friction_wheels": (4, float)}

    def __init__(self, vehicle, settings: FusionSettings | None = None, input_sigmas=None,
                 sigma_scale: float | None = None) -> None:  # fmt: skip
        self.vehicle = vehicle
        self.settings = settings or FusionSettings()
        s = {**INPUT_SIGMAS, **(input_sigmas or {})}
        self.sig = np.array([s["fx"], s["fy"], s["slip_ratio"], s["slip_angle"]], float)
        self.scale = float(SIGMA_SCALE if sigma_scale is None else sigma_scale)
        self.prm = self.settings.to_array()
        # the observable flag reads the calibrated sigma, as FrictionFusion's: sigma * scale
        # <= sigma_observable (the raw sigma let the flag claim observability while the
        # reported sigma was up to 1.75 x 0.12 = 0.21, above the posterior's 0.15 for a road)
        self.prm[P_SOBS] /= self.scale
        self.c_prior = stiffness_priors(vehicle)
        self.mask = fault_mask() | _REINIT
        self.reset()

    def reset(self) -> None:
        """A new stream: the prior mu."""
        self.st = np.zeros(N_STATE)
        self._views = state_views(self.st)
        self._z = np.empty(N_INPUTS)
        self._o = np.empty(N_OUTPUTS)

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(fusion_stage_kernel, (s["observed"], s["slips"], s["sideslip"],
                                          First(s["flags"]), First(s["t"]), self.sig,
                                          self.scale, self.st, self._views, self.prm,
                                          self.c_prior,
                                          self.mask, self._z, self._o, s["friction"],
                                          s["friction_wheels"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        fusion_stage_run_kernel(S["observed"], S["slips"], S["sideslip"], S["flags"], S["t"],
                                self.sig, self.scale, self.st, self.prm, self.c_prior,
                                self.mask, self._z, self._o, S["friction"],
                                S["friction_wheels"])  # fmt: skip


@njit(cache=True)
def posterior_stage_kernel(fr, flags, t, protos, prm, st, out, road, decided):
    """One sample of the road posterior; ``road`` for the force modules, ``decided``.

    On the guard's ``reinitialise`` a candidate class must dwell again from this sample
    (the time of a gap is not dwell time); the decided class is kept (mu held, its sigma
    grown: the posterior turns "unknown" by itself if it has grown too much).
    """
    if flags & _REINIT:
        st[1] = -1.0  # no candidate (road_posterior_kernel's state layout)
    road_posterior_kernel(fr[0], fr[1], t, protos, prm, st, out)
    k = int(out[0])
    if k < 0:
        k = 0
        for i in range(1, protos.shape[0]):
            if out[1 + i] > out[1 + k]:
                k = i
    road[0] = k
    road[1] = k
    road[2] = 1.0
    decided[0] = out[0]


@njit(cache=True)
def posterior_stage_run_kernel(FR, FLAGS, T, protos, prm, st, out, ROAD, DECIDED):
    """:func:`posterior_stage_kernel` over every row (``out``: its work array)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    FR, FLAGS, T, protos = borrowed(FR), borrowed(FLAGS), borrowed(T), borrowed(protos)
    prm, st, out = borrowed(prm), borrowed(st), borrowed(out)
    ROAD, DECIDED = borrowed(ROAD), borrowed(DECIDED)
    for i in range(FR.shape[0]):
        posterior_stage_kernel(FR[i], FLAGS[i, 0], T[i, 0], protos, prm, st, out, ROAD[i],
                               DECIDED[i])  # fmt: skip


class PosteriorRoadStage(Stage):
    """The road type as a posterior over the road classes (module docstring).

    Parameters
    ----------
    prototypes : array_like
        Prototype mu of each road class [-].
    settings : PosteriorSettings, optional
    """

    name = "road"
    reads = ("friction", "flags", "t")
    writes = {"road": (3, float), "road_decided": (1, float)}

    def __init__(self, prototypes, settings: PosteriorSettings | None = None) -> None:
        self.protos = np.asarray(prototypes, float)
        self.settings = settings or PosteriorSettings()
        self.prm = self.settings.to_array()
        self.reset()

    def reset(self) -> None:
        """A new stream: the road is unknown."""
        self.st = np.zeros(N_POSTERIOR_STATE)
        self._out = np.empty(1 + len(self.protos))

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(posterior_stage_kernel, (s["friction"], First(s["flags"]), First(s["t"]),
                                             self.protos, self.prm, self.st, self._out,
                                             s["road"], s["road_decided"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        posterior_stage_run_kernel(S["friction"], S["flags"], S["t"], self.protos, self.prm,
                                   self.st, self._out, S["road"], S["road_decided"])  # fmt: skip


__all__ = ["FusionStage", "INPUT_SIGMAS", "PosteriorRoadStage", "SIGMA_SCALE"]
