"""The kinematics stage: wheel slips (S21-S23) and the base feature vector of each sample.

Reads ``conditioned`` (layout :data:`tireforce.conditioning.conditioner.OUTPUT_COLUMNS`);
writes ``slips`` (slip ratio (4), slip angle (4), wheel-centre speed v_x (4), wheels fl,
fr, rl, rr) and ``base`` (layout :data:`tireforce.forces.features.BASE_NAMES`, the vector
every module reads its inputs from). Stateless.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.chain import Call
from tireforce.conditioning.conditioner import (
    N_OUT,
    O_AX,
    O_AY,
    O_OMEGA,
    O_R,
    O_RDOT,
    O_STEER,
    O_TORQUE,
    O_U,
    O_V,
)
from tireforce.forces.features import N_BASE, fill_base
from tireforce.kinematics.slips import slips_kernel, wheel_geometry
from tireforce.nrt import borrowed
from tireforce.observers.stage import S_R, S_U, S_V
from tireforce.stage import Stage


@njit(cache=True)
def kinematics_kernel(o, geo, slips, base):
    """Slips (S21-S23) and the base feature vector of one conditioned row ``o``."""
    slips_kernel(
        o[O_U], o[O_V], o[O_R], o[O_STEER : O_STEER + 4], o[O_OMEGA : O_OMEGA + 4], geo, slips
    )
    fill_base(
        o[O_STEER],
        o[O_STEER + 1],
        o[O_R],
        o[O_U],
        o[O_V],
        o[O_RDOT],
        o[O_AX],
        o[O_AY],
        o[O_OMEGA : O_OMEGA + 4],
        o[O_TORQUE : O_TORQUE + 4],
        slips,
        base,
    )


@njit(cache=True)
def kinematics_run_kernel(COND, geo, SLIPS, BASE):
    """:func:`kinematics_kernel` over every row."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    COND, geo, SLIPS, BASE = borrowed(COND), borrowed(geo), borrowed(SLIPS), borrowed(BASE)
    for i in range(COND.shape[0]):
        kinematics_kernel(COND[i], geo, SLIPS[i], BASE[i])


@njit(cache=True)
def sideslip_kinematics_kernel(o, ss, geo, row, slips, base):
    """:func:`kinematics_kernel` with u, v and r of the sideslip state ``ss``
    (:data:`tireforce.observers.stage.SIDESLIP_FIELDS`) in place of the conditioning's."""
    row[:] = o
    row[O_U] = ss[S_U]
    row[O_V] = ss[S_V]
    row[O_R] = ss[S_R]
    kinematics_kernel(row, geo, slips, base)


@njit(cache=True)
def sideslip_kinematics_run_kernel(COND, SS, geo, row, SLIPS, BASE):
    """:func:`sideslip_kinematics_kernel` over every row (``row``: its work array)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    COND, SS, geo, SLIPS = borrowed(COND), borrowed(SS), borrowed(geo), borrowed(SLIPS)
    BASE, row = borrowed(BASE), borrowed(row)
    for i in range(COND.shape[0]):
        sideslip_kinematics_kernel(COND[i], SS[i], geo, row, SLIPS[i], BASE[i])


class KinematicsStage(Stage):
    """Wheel slips and module features from the conditioned state.

    Parameters
    ----------
    vehicle : VehicleParams
        Wheel positions and radius.
    sideslip : bool
        Take u, v and r from the sideslip observer (field ``sideslip``) instead of the
        conditioning's EKF (the physics-first estimator).
    """

    name = "kinematics"
    reads = ("conditioned",)
    writes = {"slips": (12, float), "base": (N_BASE, float)}

    def __init__(self, vehicle, sideslip: bool = False) -> None:
        self.geo = wheel_geometry(vehicle)
        self.sideslip = bool(sideslip)
        if self.sideslip:
            self.reads = ("conditioned", "sideslip")
        self._row = np.empty(N_OUT)

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        if self.sideslip:
            return Call(sideslip_kinematics_kernel, (s["conditioned"], s["sideslip"], self.geo,
                                                     self._row, s["slips"], s["base"]))  # fmt: skip
        return Call(kinematics_kernel, (s["conditioned"], self.geo, s["slips"], s["base"]))

    def run(self, S) -> None:
        """A recording."""
        if self.sideslip:
            sideslip_kinematics_run_kernel(S["conditioned"], S["sideslip"], self.geo,
                                           self._row, S["slips"], S["base"])  # fmt: skip
        else:
            kinematics_run_kernel(S["conditioned"], self.geo, S["slips"], S["base"])


__all__ = ["KinematicsStage", "kinematics_kernel", "kinematics_run_kernel"]
