"""The output stage: reported mu, flags, load-transfer ratio, confidence, the ``Estimate``.

Reads ``conditioned`` (time, input flags), ``base``, ``friction``, ``road``, ``fz`` and
``road_physics``; writes ``report`` = [mu, ltr, mu_confidence] and ``status`` = [flags,
road of the physics check]. The flags add to the input guard's bits
``mu_unobservable``, ``out_of_training_range`` (a module input outside the training
range plus a margin), ``low_speed`` and ``rollover_risk`` (|LTR| above 0.8, S39).

With ``mu_from_road`` the reported mu is mu_hat inside the classified road's decision
interval (or while a saturation value is held), else the road's prototype, unless that
prototype lies below the friction-circle bound |a|/g - margin on an observable sample.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from tireforce.chain import Call
from tireforce.conditioning.conditioner import O_FLAGS, O_T
from tireforce.contract import FORCE_COLUMNS, WHEELS
from tireforce.forces.features import B_ACCEL_G, B_U
from tireforce.friction.gate import confidence_one
from tireforce.nrt import borrowed
from tireforce.observers.stage import S_BETA, S_SBETA, S_V
from tireforce.physics.load_transfer import ROLLOVER_LTR_LIMIT, ltr_one
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS, Estimate

if TYPE_CHECKING:  # the frame of a recording only (`step` and the stream do without)
    import pandas as pd

#: Road type reported while the road posterior knows nothing.
UNKNOWN_ROAD = "unknown"
_UNOBS = FLAG_BITS["mu_unobservable"]
_OOR = FLAG_BITS["out_of_training_range"]
_ROLL = FLAG_BITS["rollover_risk"]
_LOW = FLAG_BITS["low_speed"]
_BAD = (
    FLAG_BITS["missing_input"]
    | FLAG_BITS["stale_input"]
    | FLAG_BITS["implausible_input"]
    | FLAG_BITS["reversing"]
)

#: Columns of :meth:`OnlineEstimator.predict` (the contract's estimate columns, then
#: confidences and flags).
PREDICT_COLUMNS: tuple[str, ...] = (
    "t",
    "mu",
    "road_type",
    *FORCE_COLUMNS["fx"],
    *FORCE_COLUMNS["fy"],
    *FORCE_COLUMNS["fz"],
    "ltr",
    "mu_sigma",
    "mu_observable",
    "rollover",
    "valid",
    "flags",
    "mu_confidence",
    "road_physics",
)

#: Columns the physics-first estimator adds: sideslip beta [rad] and its sigma [rad], lateral
#: velocity v [m/s], slip angle per wheel [rad].
SIDESLIP_COLUMNS: tuple[str, ...] = (
    "beta",
    "beta_sigma",
    "v",
    *(f"alpha_{w}" for w in WHEELS),
)

#: Columns the physics-first estimator adds after :data:`SIDESLIP_COLUMNS`: the loaded mass
#: m_hat [kg] and its standard deviation [kg] (:mod:`tireforce.observers.mass`; the
#: vehicle file's mass and the prior's sigma where the observer is off or the drive had no
#: traction).
MASS_COLUMNS: tuple[str, ...] = ("mass", "mass_sigma")


@njit(cache=True)
def outputs_kernel(cond, base, fr, road, fz, best, prm, used, rep, status):
    """One sample's report [mu, ltr, confidence] and status [flags, checked road].

    ``prm`` = [mu_from_road, bound_margin, low_speed, sigma_max, then per road type its
    decision interval lo, hi and prototype (3 n_roads), then per used feature its allowed
    lo, hi (2 n_used)]; ``used`` the base-vector positions of the used features.
    """
    n_roads = (prm.shape[0] - 4 - 2 * used.shape[0]) // 3
    road_lo = prm[4 : 4 + n_roads]
    road_hi = prm[4 + n_roads : 4 + 2 * n_roads]
    protos = prm[4 + 2 * n_roads : 4 + 3 * n_roads]
    lo = prm[4 + 3 * n_roads : 4 + 3 * n_roads + used.shape[0]]
    hi = prm[4 + 3 * n_roads + used.shape[0] :]
    flags = int(cond[O_FLAGS])
    mu_hat = fr[0]
    observable = fr[2] > 0.5
    cur = int(road[0])
    mu = mu_hat
    if prm[0] > 0.5 and fr[3] < 0.5 and not (road_lo[cur] <= mu_hat <= road_hi[cur]):
        mu = protos[cur]
        if observable and mu < base[B_ACCEL_G] - prm[1]:
            mu = mu_hat  # the prototype contradicts mu >= |a|/g: report mu_hat
    for j in range(used.shape[0]):
        x = base[used[j]]
        if x < lo[j] or x > hi[j]:
            flags |= _OOR
    if not observable:
        flags |= _UNOBS
    if base[B_U] < prm[2]:
        flags |= _LOW
    ltr = ltr_one(fz)
    if abs(ltr) > ROLLOVER_LTR_LIMIT:
        flags |= _ROLL
    rep[0] = mu
    rep[1] = ltr
    rep[2] = confidence_one(fr[1], prm[3])
    status[0] = flags
    status[1] = best[0] if best[0] >= 0 else cur


@njit(cache=True)
def outputs_run_kernel(COND, BASE, FR, ROAD, FZ, BEST, prm, used, REP, STATUS):
    """:func:`outputs_kernel` over every row."""
    # borrowed views: no reference counting per row (tireforce.nrt)
    COND, BASE, FR, ROAD = borrowed(COND), borrowed(BASE), borrowed(FR), borrowed(ROAD)
    FZ, BEST, prm, used = borrowed(FZ), borrowed(BEST), borrowed(prm), borrowed(used)
    REP, STATUS = borrowed(REP), borrowed(STATUS)
    for i in range(COND.shape[0]):
        outputs_kernel(
            COND[i],
            BASE[i],
            FR[i],
            ROAD[i],
            FZ[i],
            BEST[i],
            prm,
            used,
            REP[i],
            STATUS[i],
        )


#: Layout of the per-sample row :meth:`OutputStage.estimate` reads (one ``tolist``): time,
#: mu, sigma, observable, ltr, confidence, flags, checked road, road, decided road, then
#: the sideslip state (beta, its sigma, v), the four slip angles, the mass and its sigma.
E_T, E_MU, E_SIG, E_OBS, E_LTR, E_CONF, E_FLAGS, E_BEST, E_ROAD, E_DECIDED = range(10)
E_BETA, E_SBETA, E_V, E_ALPHA, E_MASS, E_SMASS = 10, 11, 12, 13, 17, 18
N_ESTIMATE_ROW = 19


@njit(cache=True)
def outputs_step_kernel(cond, base, fr, road, fx, fy, fz, best, prm, used, rep, status,
                        force_flags, decided, ss, slips, row, forces, mass):  # fmt: skip
    """:func:`outputs_kernel` of one sample, the force flags OR-ed into the flags (pass a
    zero ``force_flags``, ``decided``, ``ss``, ``slips`` and ``mass`` where the stages have
    none), the :data:`N_ESTIMATE_ROW` row of the ``Estimate`` and its forces (3, 4) [N]."""
    outputs_kernel(cond, base, fr, road, fz, best, prm, used, rep, status)
    for k in range(4):
        forces[0, k] = fx[k]
        forces[1, k] = fy[k]
        forces[2, k] = fz[k]
    status[0] |= force_flags[0]
    row[E_T] = cond[O_T]
    row[E_MU] = rep[0]
    row[E_SIG] = fr[1]
    row[E_OBS] = fr[2]
    row[E_LTR] = rep[1]
    row[E_CONF] = rep[2]
    row[E_FLAGS] = status[0]
    row[E_BEST] = status[1]
    row[E_ROAD] = road[0]
    row[E_DECIDED] = decided[0]
    row[E_BETA] = ss[S_BETA]
    row[E_SBETA] = ss[S_SBETA]
    row[E_V] = ss[S_V]
    for k in range(4):
        row[E_ALPHA + k] = slips[4 + k]
    row[E_MASS] = mass[0]
    row[E_SMASS] = mass[1]


class OutputStage(Stage):
    """Flags, LTR, confidence and the reported mu; builds the ``Estimate`` and the frame.

    Parameters
    ----------
    road_names : sequence of str
    prototypes, road_lo, road_hi : ndarray
        Prototype mu and decision interval of each road type [-].
    used, lo, hi : ndarray
        Base-vector positions of the module inputs and their allowed range.
    mu_from_road : bool
    bound_margin : float
        Margin of the friction-circle bound (inf: no bound) [-].
    low_speed : float
        [m/s].
    sigma_max : float
        sigma of zero confidence [-].
    """

    name = "outputs"
    reads = ("conditioned", "base", "friction", "road", "fx", "fy", "fz")
    writes = {"report": (3, float), "status": (2, np.int64)}

    def __init__(
        self,
        road_names,
        prototypes,
        road_lo,
        road_hi,
        used,
        lo,
        hi,
        *,
        mu_from_road,
        bound_margin,
        low_speed,
        sigma_max,
        checked: bool,
        sideslip: bool = False,
        road_decided: bool = False,
    ) -> None:
        self.road_names = tuple(road_names)
        self._decided_names = (*self.road_names, UNKNOWN_ROAD)
        self.used = np.asarray(used, np.int64)
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.prm = np.concatenate(
            [
                [float(mu_from_road), bound_margin, low_speed, sigma_max],
                np.asarray(road_lo, float),
                np.asarray(road_hi, float),
                np.asarray(prototypes, float),
                self.lo,
                self.hi,
            ]
        )
        if checked:
            self.reads = (*self.reads, "road_physics")
        self.sideslip = bool(sideslip)
        self.road_decided = bool(road_decided)
        if road_decided:  # the road posterior: "unknown" (-1) while nothing is observable
            self.reads = (*self.reads, "road_decided")
        if sideslip:  # the physics-first stages: their flags and the sideslip state
            self.reads = (*self.reads, "force_flags", "sideslip", "slips", "mass")
        self._unchecked = np.full(1, -1, np.int64)
        self._no_flags = np.zeros(1, np.int64)  # the stand-ins of fields a stage list lacks
        self._zero = np.zeros(12)
        self._row = np.zeros(N_ESTIMATE_ROW)
        self._forces = np.zeros((3, 4))  # fx, fy, fz of the sample (one copy per Estimate)

    def _best(self, s):
        return s["road_physics"] if "road_physics" in self.reads else None

    def step(self, s) -> None:
        """One sample (:meth:`step_call`'s kernel call)."""
        self.step_call(s)()

    def step_call(self, s) -> Call:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`)."""
        best = self._best(s)
        zero = self._zero
        return Call(outputs_step_kernel, (
            s["conditioned"],
            s["base"],
            s["friction"],
            s["road"],
            s["fx"],
            s["fy"],
            s["fz"],
            self._unchecked if best is None else best,
            self.prm,
            self.used,
            s["report"],
            s["status"],
            s["force_flags"] if self.sideslip else self._no_flags,
            s["road_decided"] if self.road_decided else zero,
            s["sideslip"] if self.sideslip else zero,
            s["slips"] if self.sideslip else zero,
            self._row,
            self._forces,
            s["mass"] if self.sideslip else zero,
        ))  # fmt: skip

    def run(self, S) -> None:
        """A recording."""
        best = self._best(S)
        if best is None:
            best = np.full((len(S["base"]), 1), -1, np.int64)
        outputs_run_kernel(
            S["conditioned"],
            S["base"],
            S["friction"],
            S["road"],
            S["fz"],
            best,
            self.prm,
            self.used,
            S["report"],
            S["status"],
        )
        if self.sideslip:
            S["status"][:, 0] |= S["force_flags"][:, 0]

    def estimate(self, s) -> Estimate:
        """The :class:`Estimate` of the sample in ``s`` (after :meth:`step`)."""
        row = self._row.tolist()
        names = self.road_names
        if self.road_decided:  # -1: the last name, "unknown"
            road = self._decided_names[int(row[E_DECIDED])]
        else:
            road = names[int(row[E_ROAD])]
        if self.sideslip:
            extra = {
                "mu_confidence": row[E_CONF],
                "road_physics": names[int(row[E_BEST])],
                "beta": row[E_BETA],
                "beta_sigma": row[E_SBETA],
                "v": row[E_V],
                "alpha_fl": row[E_ALPHA],
                "alpha_fr": row[E_ALPHA + 1],
                "alpha_rl": row[E_ALPHA + 2],
                "alpha_rr": row[E_ALPHA + 3],
                "mass": row[E_MASS],
                "mass_sigma": row[E_SMASS],
            }
        else:
            extra = {"mu_confidence": row[E_CONF], "road_physics": names[int(row[E_BEST])]}
        fx, fy, fz = self._forces.copy()  # three rows of one new array
        return Estimate(
            row[E_T], row[E_MU], row[E_SIG], row[E_OBS] > 0.5, road, fx, fy, fz, row[E_LTR],
            int(row[E_FLAGS]), extra,
        )  # fmt: skip

    def frame(self, S, index) -> pd.DataFrame:
        """The :data:`PREDICT_COLUMNS` frame of a recording."""
        import pandas as pd

        names = np.array(self.road_names, dtype=object)
        flags = S["status"][:, 0]
        fr = S["friction"]
        cols = {
            "t": S["conditioned"][:, O_T],
            "mu": S["report"][:, 0],
            "road_type": names[S["road"][:, 0].astype(np.int64)],
        }
        if self.road_decided:
            cols["road_type"] = np.array(self._decided_names, dtype=object)[
                S["road_decided"][:, 0].astype(np.int64)
            ]
        for d in ("fx", "fy", "fz"):
            for k, c in enumerate(FORCE_COLUMNS[d]):
                cols[c] = S[d][:, k]
        cols["ltr"] = S["report"][:, 1]
        cols["mu_sigma"] = fr[:, 1]
        cols["mu_observable"] = fr[:, 2] > 0.5
        cols["rollover"] = (flags & _ROLL) != 0
        cols["valid"] = (flags & _BAD) == 0
        cols["flags"] = flags
        cols["mu_confidence"] = S["report"][:, 2]
        cols["road_physics"] = names[S["status"][:, 1]]
        if self.sideslip:
            ss = S["sideslip"]
            cols["beta"] = ss[:, S_BETA]
            cols["beta_sigma"] = ss[:, S_SBETA]
            cols["v"] = ss[:, S_V]
            for k, w in enumerate(WHEELS):
                cols[f"alpha_{w}"] = S["slips"][:, 4 + k]
            cols["mass"] = S["mass"][:, 0]
            cols["mass_sigma"] = S["mass"][:, 1]
        out = pd.DataFrame(cols, index=index)
        out["road_type"] = out["road_type"].astype(str)
        out["road_physics"] = out["road_physics"].astype(str)
        return out


__all__ = ["MASS_COLUMNS", "PREDICT_COLUMNS", "SIDESLIP_COLUMNS", "OutputStage", "outputs_kernel"]
