"""The road stages: the classifier (S26, hysteresis, dwell, cross-fade) and the physics check.

:class:`RoadStage` reads ``friction`` and ``conditioned`` (time) and writes ``road`` =
[current, previous, weight of current in the cross-fade]. It decides on mu_hat (the
paper's nearest prototype, reading I1) or, with ``physics_decides``, on the prototype of
the road the physics check prefers (I3).

:class:`PhysicsCheckStage` writes ``road_physics``: every ``check_every`` samples it puts
each road's module forces into the planar equations S17-S19
(:func:`tireforce.road.crosscheck.planar_cost_kernel`), smooths the cost of each road
with a causal exponential average and keeps the argmin (-1 before the first check).

Feedback, with a one-sample delay: the check at sample i uses the forces at sample i,
which come after the road decision; so the decision at sample i reads ``road_physics``
of sample i-1 (``delayed_reads``). The check does not depend on the decision (the forces
of every road follow from the kinematics and mu_hat alone), so a recording runs the
check first and the classifier after it, shifted by one row: the same numbers as
stepping.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tireforce.chain import Call
from tireforce.conditioning.conditioner import O_AX, O_AY, O_RDOT, O_STEER, O_T
from tireforce.forces.stage import compiled_bank, road_forces
from tireforce.nrt import borrowed
from tireforce.road.classifier import N_ROAD_STATE, road_kernel
from tireforce.road.crosscheck import ACCEL_SCALE, YAW_ACCEL_SCALE, planar_cost_kernel
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_REINIT = FLAG_BITS["reinitialise"]


@njit(cache=True)
def road_stage_kernel(mu_hat, observable, flags, t, best_prev, physics, protos, prm, st, out):
    """One decision on mu_hat, or on the checked road's prototype (``physics``).

    On the guard's ``reinitialise`` a candidate road must dwell again from this sample (the
    time of a gap is not dwell time); the current road is kept.
    """
    if flags & _REINIT:
        st[1] = -1.0  # no candidate (road_kernel's state layout)
    m = protos[best_prev] if physics and best_prev >= 0 else mu_hat
    road_kernel(m, observable, t, protos, prm, st, out)


#: The physics check's road when no check decides (:func:`road_step_kernel`; read only).
_NO_CHECK = np.full(1, -1, np.int64)


@njit(cache=True)
def road_step_kernel(fr, flags, cond, road_physics, physics, protos, prm, st, out):
    """One sample of :class:`RoadStage` from its fields (``road_physics``: the previous
    sample's check)."""
    best = road_physics[0] if physics else -1
    road_stage_kernel(fr[0], fr[2] > 0.5, flags[0], cond[O_T], best, physics, protos, prm, st,
                      out)  # fmt: skip


@njit(cache=True)
def road_run_kernel(FRICTION, FLAGS, COND, BEST, physics, protos, prm, st, OUT):
    """:func:`road_stage_kernel` over every row (row i sees the check of row i-1)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    FRICTION, FLAGS, COND, BEST = (
        borrowed(FRICTION),
        borrowed(FLAGS),
        borrowed(COND),
        borrowed(BEST),
    )
    protos, prm, st, OUT = borrowed(protos), borrowed(prm), borrowed(st), borrowed(OUT)
    for i in range(FRICTION.shape[0]):
        best_prev = BEST[i - 1, 0] if i > 0 else -1
        road_stage_kernel(
            FRICTION[i, 0],
            FRICTION[i, 2] > 0.5,
            FLAGS[i, 0],
            COND[i, O_T],
            best_prev,
            physics,
            protos,
            prm,
            st,
            OUT[i],
        )


class RoadStage(Stage):
    """The road-type classifier.

    Parameters
    ----------
    prototypes : ndarray
        Prototype mu of each road type [-].
    settings : ndarray
        :meth:`tireforce.road.classifier.RoadSettings.to_array`.
    physics_decides : bool
        Decide on the physics check's road (needs a :class:`PhysicsCheckStage`).
    """

    name = "road"
    reads = ("friction", "flags", "conditioned")
    writes = {"road": (3, float)}

    def __init__(self, prototypes, settings, physics_decides: bool) -> None:
        self.prototypes = np.asarray(prototypes, float)
        self.settings = settings
        self.physics_decides = bool(physics_decides)
        self.delayed_reads = ("road_physics",) if physics_decides else ()
        self.reset()

    def reset(self) -> None:
        """Classifier state of a new stream."""
        self.st = np.zeros(N_ROAD_STATE)

    def _step_args(self, s) -> tuple:
        """The arguments of :func:`road_step_kernel` on the fields ``s``."""
        rp = s["road_physics"] if self.physics_decides else _NO_CHECK
        return (s["friction"], s["flags"], s["conditioned"], rp, self.physics_decides,
                self.prototypes, self.settings, self.st, s["road"])  # fmt: skip

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        return Call(road_step_kernel, self._step_args(s))

    def step(self, s) -> None:
        """One sample (``road_physics`` still holds the previous sample's check)."""
        road_step_kernel(*self._step_args(s))

    def run(self, S) -> None:
        """A recording (after the check's run when the physics decides)."""
        best = S["road_physics"] if self.physics_decides else np.full((len(S["road"]), 1), -1)
        road_run_kernel(
            S["friction"],
            S["flags"],
            S["conditioned"],
            best,
            self.physics_decides,
            self.prototypes,
            self.settings,
            self.st,
            S["road"],
        )


@njit(cache=True)
def check_kernel(FX, FY, cond, wx, wy, mass, yaw_inertia, a, cost, st, work):
    """Fold one checked sample into the smoothed costs; returns the best road.

    ``FX``/``FY`` (n_roads, 4) are each road's forces, ``cost`` the smoothed cost per
    road, ``st[0]`` 1 once started.
    """
    steer = cond[O_STEER : O_STEER + 4]
    for r in range(FX.shape[0]):
        c = planar_cost_kernel(
            FX[r],
            FY[r],
            steer,
            cond[O_AX],
            cond[O_AY],
            cond[O_RDOT],
            wx,
            wy,
            mass,
            yaw_inertia,
            ACCEL_SCALE,
            YAW_ACCEL_SCALE,
            work,
        )
        if st[0] > 0.0:
            cost[r] += a * (c - cost[r])
        else:
            cost[r] = c
    st[0] = 1.0
    return np.argmin(cost)


@njit(cache=True)
def check_step_kernel(base, friction, cond, nb, check_every, set_of, lo, hi, fixed, use_fixed,
                      MT, IX, FLT, buf, FX, FY, wx, wy, mass, yaw_inertia, a, cost, st, work,
                      out):  # fmt: skip
    """One sample of :class:`PhysicsCheckStage` in one call: every ``check_every``-th
    sample each road's fx, fy (:func:`tireforce.forces.stage.road_forces`, the bank's
    compiled form) into :func:`check_kernel`; ``nb`` = [samples seen, best road]."""
    if nb[0] % check_every == 0:
        mu_hat = friction[0]
        for r in range(FX.shape[0]):
            road_forces(r, mu_hat, base, 2, set_of, lo, hi, fixed, use_fixed, MT, IX, FLT, buf)
            for k in range(4):
                FX[r, k] = buf[0, k]
                FY[r, k] = buf[1, k]
        nb[1] = check_kernel(FX, FY, cond, wx, wy, mass, yaw_inertia, a, cost, st, work)
    nb[0] += 1
    out[0] = nb[1]


@njit(cache=True)
def check_run_kernel(FX, FY, COND, rows, wx, wy, mass, yaw_inertia, a, cost, st, work, best, BEST):
    """:func:`check_kernel` at the checked rows; every row gets the latest best road
    (``best`` before the first checked row)."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    FX, FY, COND, rows = borrowed(FX), borrowed(FY), borrowed(COND), borrowed(rows)
    wx, wy, cost, st = borrowed(wx), borrowed(wy), borrowed(cost), borrowed(st)
    work, BEST = borrowed(work), borrowed(BEST)
    j = 0
    for i in range(BEST.shape[0]):
        if j < rows.shape[0] and rows[j] == i:
            best = check_kernel(
                FX[:, j], FY[:, j], COND[i], wx, wy, mass, yaw_inertia, a, cost, st, work
            )
            j += 1
        BEST[i, 0] = best


class PhysicsCheckStage(Stage):
    """Which road's force modules satisfy the planar equations best.

    Parameters
    ----------
    bank : ForceBank
        The force modules of every road.
    vehicle : VehicleParams
        Mass, yaw inertia, wheel positions.
    check_every : int
        Check every k-th sample [-].
    time_constant : float
        Of the cost's exponential average [s].
    dt : float
        Nominal sample time [s].
    """

    name = "check"
    reads = ("base", "friction", "conditioned")
    writes = {"road_physics": (1, np.int64)}
    initial = {"road_physics": -1}

    def __init__(self, bank, vehicle, check_every: int, time_constant: float, dt: float) -> None:
        self.bank = bank
        self.wx = np.array(vehicle.wheel_x, float)
        self.wy = np.array(vehicle.wheel_y, float)
        self.mass = float(vehicle.mass)
        self.yaw_inertia = float(vehicle.yaw_inertia)
        self.check_every = int(check_every)
        self.a = 1.0 - math.exp(-self.check_every * dt / time_constant)
        self.work = np.zeros(3)
        self._fx = np.zeros((bank.n_roads, 4))
        self._fy = np.zeros((bank.n_roads, 4))
        self.reset()

    def reset(self) -> None:
        """No check yet."""
        self.cost = np.zeros(self.bank.n_roads)
        self.st = np.zeros(1)
        self.nb = np.array([0, -1], np.int64)  # samples seen, best road (-1: none yet)

    def _args(self):
        return self.wx, self.wy, self.mass, self.yaw_inertia, self.a, self.cost, self.st, self.work

    def step_call(self, s) -> Call | None:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`; the modules' arrays as
        they are now), or None where the bank has no compiled form."""
        bank_args = compiled_bank(self.bank)
        if bank_args is None:
            return None
        return Call(check_step_kernel, (s["base"], s["friction"], s["conditioned"], self.nb,
                                        self.check_every, *bank_args, np.empty((3, 4)),
                                        self._fx, self._fy, *self._args(),
                                        s["road_physics"]))  # fmt: skip

    def step(self, s) -> None:
        """One sample (the bank's ``one``; :meth:`step_call` gives the same numbers in one
        compiled call)."""
        if self.nb[0] % self.check_every == 0:
            base, mu_hat = s["base"], s["friction"][0]
            for r in range(self.bank.n_roads):
                self._fx[r], self._fy[r] = self.bank.one(r, base, mu_hat, 2)
            self.nb[1] = check_kernel(self._fx, self._fy, s["conditioned"], *self._args())
        self.nb[0] += 1
        s["road_physics"][0] = self.nb[1]

    def run(self, S) -> None:
        """A recording: the modules at the checked rows only."""
        n = len(S["base"])
        rows = np.flatnonzero((np.arange(n) + self.nb[0]) % self.check_every == 0)
        FX = np.zeros((self.bank.n_roads, len(rows), 4))
        FY = np.zeros_like(FX)
        BASE, mu_hat = S["base"][rows], S["friction"][rows, 0]
        for r in range(self.bank.n_roads):
            F = self.bank.batch(r, BASE, mu_hat, ("fx", "fy"))
            FX[r], FY[r] = F["fx"], F["fy"]
        BEST = S["road_physics"]
        check_run_kernel(FX, FY, S["conditioned"], rows, *self._args(), int(self.nb[1]), BEST)
        self.nb[0] += n
        if n:
            self.nb[1] = BEST[-1, 0]


__all__ = ["PhysicsCheckStage", "RoadStage", "check_kernel", "road_stage_kernel"]
