"""The friction stage: the mu module, the excitation gate and hold, the saturation fusion.

Reads ``base`` and ``conditioned`` (time stamp, flags); writes ``mu_raw`` (the module's
raw estimate) and ``friction`` = [mu_hat, sigma, observable, held], where ``held`` is 1
while a front-axle saturation value (physics) replaces the network estimate. The gate
(:func:`tireforce.friction.gate.friction_kernel`) and the fusion
(:func:`tireforce.friction.physics.saturation_kernel`) run in one compiled kernel for
both paths; the module runs ``predict_one`` per sample and ``predict`` over a recording.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.chain import Call
from tireforce.conditioning.conditioner import O_FLAGS, O_T
from tireforce.forces.features import B_ACCEL_G, B_ALPHA, B_AX, B_AY, B_RDOT, B_U
from tireforce.forces.modules import module_predict_into
from tireforce.friction.gate import N_FRICTION_STATE, SIGMA_EDGES, friction_kernel
from tireforce.friction.physics import N_SATURATION_STATE, S_HOLD, saturation_kernel
from tireforce.nrt import borrowed
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_WARMING = FLAG_BITS["warming_up"]
#: Layout of the ``friction`` field.
F_MU, F_SIGMA, F_OBSERVABLE, F_HELD = range(4)


@njit(cache=True)
def friction_stage_kernel(mu_raw, base, cond, fst, fprm, edges, values, sst, sprm, out):
    """Gate, hold and saturation fusion of one sample; ``out`` = [mu, sigma, observable, held]."""
    t = cond[O_T]
    warming = (int(cond[O_FLAGS]) & _WARMING) != 0
    friction_kernel(mu_raw, base[B_ACCEL_G], base[B_U], t, warming, fst, fprm, edges, values, out)
    saturation_kernel(
        base[B_AY],
        base[B_RDOT],
        base[B_AX],
        base[B_ALPHA],
        base[B_ALPHA + 1],
        base[B_U],
        base[B_ACCEL_G],
        t,
        sst,
        sprm,
        out,
    )
    out[F_HELD] = 1.0 if sst[3] > 0.0 and t - sst[1] < sprm[S_HOLD] and sprm[0] > 0.5 else 0.0


@njit(cache=True)
def friction_step_kernel(base, cond, idx, x, x_low, x_span, centres, inv_w, weights, y_low,
                         y_span, normalized, xs, h, y, fst, fprm, edges, values, sst, sprm,
                         mu_raw, out):  # fmt: skip
    """One sample of :class:`FrictionStage` in one call: the SOFNN mu module's per-sample
    kernel on ``base[idx]`` (its ``predict_one``), then :func:`friction_stage_kernel`."""
    for j in range(idx.shape[0]):
        x[j] = base[idx[j]]
    module_predict_into(x, x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized,
                        xs, h, y)  # fmt: skip
    mu_raw[0] = y[0]
    friction_stage_kernel(mu_raw[0], base, cond, fst, fprm, edges, values, sst, sprm, out)


@njit(cache=True)
def friction_run_kernel(MU_RAW, BASE, COND, fst, fprm, edges, values, sst, sprm, OUT):
    """:func:`friction_stage_kernel` over every row."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    MU_RAW, BASE, COND, fst = borrowed(MU_RAW), borrowed(BASE), borrowed(COND), borrowed(fst)
    fprm, edges, values, sst = borrowed(fprm), borrowed(edges), borrowed(values), borrowed(sst)
    sprm, OUT = borrowed(sprm), borrowed(OUT)
    for i in range(BASE.shape[0]):
        friction_stage_kernel(
            MU_RAW[i, 0], BASE[i], COND[i], fst, fprm, edges, values, sst, sprm, OUT[i]
        )


class FrictionStage(Stage):
    """mu from the friction module, gated, filtered and fused with the saturation physics.

    Parameters
    ----------
    module : Module
        The fitted mu module.
    indices : ndarray of int
        Its inputs' positions in the base vector.
    gate : ndarray
        :meth:`tireforce.friction.gate.FrictionSettings.to_array`.
    sigma_table : ndarray
        Learned sigma per |a|/g bin (:data:`SIGMA_EDGES`).
    saturation : ndarray
        :meth:`tireforce.friction.physics.SaturationSettings.to_array`.
    """

    name = "friction"
    reads = ("base", "conditioned")
    writes = {"mu_raw": (1, float), "friction": (4, float)}

    def __init__(self, module, indices, gate, sigma_table, saturation) -> None:
        self.module = module
        self.indices = np.asarray(indices, np.int64)
        self.gate = gate
        self.sigma_table = np.asarray(sigma_table, float)
        self.saturation = saturation
        self._predict_one = module.predict_one
        self.reset()

    def reset(self) -> None:
        """Gate and fusion state of a new stream."""
        self.fst = np.zeros(N_FRICTION_STATE)
        self.sst = np.zeros(N_SATURATION_STATE)

    def _kernel_args(self):
        return self.fst, self.gate, SIGMA_EDGES, self.sigma_table, self.sst, self.saturation

    def step_call(self, s) -> Call | None:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`; the module's arrays as
        they are now), or None where the mu module is no SOFNN or has a prior."""
        args = getattr(self.module.learner, "kernel_args", None)
        if args is None or self.module.prior is not None:
            return None
        _, arrays = args()
        n = len(self.indices)
        return Call(friction_step_kernel, (s["base"], s["conditioned"], self.indices,
                                           np.empty(n), *arrays[:8], np.empty(n), arrays[8],
                                           np.empty(arrays[4].shape[-1]), *self._kernel_args(),
                                           s["mu_raw"], s["friction"]))  # fmt: skip

    def step(self, s) -> None:
        """One sample (the module's ``predict_one``; :meth:`step_call` gives the same numbers
        in one compiled call)."""
        base = s["base"]
        mu_raw = s["mu_raw"]
        mu_raw[0] = self._predict_one(base[self.indices])[0]
        friction_stage_kernel(
            mu_raw[0], base, s["conditioned"], *self._kernel_args(), s["friction"]
        )

    def run(self, S) -> None:
        """A recording."""
        BASE = S["base"]
        S["mu_raw"][:, 0] = self.module.predict(BASE[:, self.indices])[:, 0]
        friction_run_kernel(
            S["mu_raw"], BASE, S["conditioned"], *self._kernel_args(), S["friction"]
        )


__all__ = ["FrictionStage", "friction_stage_kernel", "friction_run_kernel"]
