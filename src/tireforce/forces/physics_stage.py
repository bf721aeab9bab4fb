"""The physics-first force stage: observer + bounded, gated residual (issue 12).

Per direction d (Fx, Fy, Fz) and wheel::

    F_d = F_d,observer + Fz0 * w_speed * gate(x) * clip(learner_d(x), -c, c)

with x the car-independent normalised features of the observers' outputs
(:func:`tireforce.observers.stage.observed_features`) and the friction estimate (clipped to
the module set's training range), the learners SOFNN modules of the classified road's set
(:class:`tireforce.forces.residual.BoundedResidual`: clipped, faded to exactly 0 outside the
training domain by its :class:`~tireforce.forces.residual.DomainGate`), Fz0 the static
wheel load and w_speed = 0 below ``low_speed`` (slips mean nothing there) and 1 above. So far
from the training data, and at rest, the estimate is the physics. During the road
classifier's cross-fade the two roads' corrections are blended as in
:class:`tireforce.forces.stage.ForceStage`.

Flags (``force_flags``): ``no_torque`` when the model's observer used hub torques in
training but the stream has none (the m a_x split runs instead), ``reversing`` when the
estimated speed is below -``reverse_speed`` (not estimated: the rows are invalid).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.chain import Call
from tireforce.forces.stage import DIRECTIONS
from tireforce.observers.stage import (
    B_FX,
    B_FY,
    B_FZ,
    B_TORQUE,
    S_U,
    observed_features,
)
from tireforce.physics import static_loads
from tireforce.stage import Stage
from tireforce.types import FLAG_BITS

_NO_TORQUE = FLAG_BITS["no_torque"]
_REVERSING = FLAG_BITS["reversing"]
_OBS = {"fx": B_FX, "fy": B_FY, "fz": B_FZ}

#: Speed below which a negative estimate counts as reversing [m/s].
REVERSE_SPEED = 0.5


@njit(cache=True)
def force_flags_one(u, torque_path, trained_with_torque):
    """The force flags of one sample: ``reversing`` below -REVERSE_SPEED, ``no_torque``."""
    f = _REVERSING if u < -REVERSE_SPEED else 0
    if trained_with_torque and torque_path < 0.5:
        f |= _NO_TORQUE
    return f


@njit(cache=True)
def force_flags_rows(U, TP, trained_with_torque, out):
    """:func:`force_flags_one` over every row."""
    for i in range(U.shape[0]):
        out[i] = force_flags_one(U[i], TP[i], trained_with_torque)


@njit(cache=True)
def observer_forces_kernel(obs, ss, trained_with_torque, fx, fy, fz, flags):
    """One sample without residuals: the observers' Fx, Fy, Fz and the force flags."""
    for k in range(4):
        fx[k] = obs[B_FX + k]
        fy[k] = obs[B_FY + k]
        fz[k] = obs[B_FZ + k]
    flags[0] = force_flags_one(ss[S_U], obs[B_TORQUE], trained_with_torque)


class ResidualBank:
    """The residual sets of every road type.

    Parameters
    ----------
    residuals : sequence of dict
        Per set: direction -> fitted :class:`BoundedResidual` (a missing direction: no
        residual, the observer alone).
    set_of : sequence of int
        Set of each road type.
    mu_range : ndarray, shape (n_roads, 2)
        Clip range of the friction input per road type.
    vehicle : VehicleParams
    """

    def __init__(self, residuals, set_of, mu_range, vehicle) -> None:
        self.residuals = [dict(r) for r in residuals]
        self.set_of = [int(k) for k in set_of]
        self.mu_range = np.asarray(mu_range, float)
        self.vehicle = vehicle
        self.fz0 = static_loads(vehicle)

    def features(self, r: int, OBS, mu_hat) -> np.ndarray:
        """Inputs of road r's learners, shape (n, 18)."""
        lo, hi = self.mu_range[r]
        mu_in = np.clip(np.asarray(mu_hat, float).reshape(-1), lo, hi)
        return np.column_stack([observed_features(OBS, self.vehicle), mu_in])

    def corrections(self, r: int, OBS, mu_hat) -> dict:
        """Road r's corrections over rows: direction -> (n, 4) [static wheel loads]."""
        X = self.features(r, OBS, mu_hat)
        out = {}
        for d in DIRECTIONS:
            res = self.residuals[self.set_of[r]].get(d)
            out[d] = np.zeros((len(X), 4)) if res is None else res.predict_rows(X)
        return out

    def one(self, r: int, obs, mu_hat: float) -> dict:
        """Road r's corrections at one sample: direction -> (4,) [static wheel loads]."""
        x = self.features(r, obs, mu_hat)[0]
        out = {}
        for d in DIRECTIONS:
            res = self.residuals[self.set_of[r]].get(d)
            out[d] = np.zeros(4) if res is None else np.asarray(res.predict_one(x), float)
        return out


class PhysicsForceStage(Stage):
    """Fx, Fy, Fz: the observers plus the classified road's bounded residual.

    Parameters
    ----------
    bank : ResidualBank
    low_speed : float
        Below this estimated speed the residual is off [m/s].
    trained_with_torque : bool
        The observers used hub torques in training (a stream without them is flagged).
    """

    name = "forces"
    reads = ("observed", "friction", "road", "sideslip")
    writes = {
        "fx": (4, float),
        "fy": (4, float),
        "fz": (4, float),
        "force_flags": (1, np.int64),
    }

    def __init__(self, bank: ResidualBank, low_speed: float, trained_with_torque: bool):
        self.bank = bank
        self.low_speed = float(low_speed)
        self.trained_with_torque = bool(trained_with_torque)
        # no learner in any set: every correction is 0, the forces are the observers'
        self._corrects = any(bank.residuals[k] for k in bank.set_of)

    def step(self, s) -> None:
        """One sample."""
        if not self._corrects:  # the observers' forces and the flags, one compiled call
            self.step_call(s)()
            return
        obs = s["observed"]
        cur_f, prev_f, w = s["road"].tolist()
        cur, prev = int(cur_f), int(prev_f)
        u = float(s["sideslip"][S_U])
        mu_hat = float(s["friction"][0])
        on = u >= self.low_speed
        if on:
            c = self.bank.one(cur, obs[None, :], mu_hat)
            if w < 1.0 and prev != cur:
                cp = self.bank.one(prev, obs[None, :], mu_hat)
                c = {d: w * c[d] + (1.0 - w) * cp[d] for d in DIRECTIONS}
        fz0 = self.bank.fz0
        for d in DIRECTIONS:
            k = _OBS[d]
            s[d][:] = obs[k : k + 4] + (fz0 * c[d] if on else 0.0)
        s["force_flags"][0] = force_flags_one(u, obs[B_TORQUE], self.trained_with_torque)

    def step_call(self, s) -> Call | None:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`) when no residual corrects
        the observers (the residuals are Python learners: None)."""
        if self._corrects:
            return None
        return Call(observer_forces_kernel, (s["observed"], s["sideslip"],
                                             self.trained_with_torque, s["fx"], s["fy"],
                                             s["fz"], s["force_flags"]))  # fmt: skip

    def run(self, S) -> None:
        """A recording: each road's residuals over the rows where it is needed."""
        OBS = S["observed"]
        road = S["road"]
        cur = road[:, 0].astype(np.int64)
        prev = road[:, 1].astype(np.int64)
        w = road[:, 2]
        u = S["sideslip"][:, S_U]
        on = u >= self.low_speed
        fading = on & (w < 1.0) & (prev != cur)
        mu_hat = S["friction"][:, 0]
        corr = {d: np.zeros((len(OBS), 4)) for d in DIRECTIONS}
        previous = {d: np.zeros((len(OBS), 4)) for d in DIRECTIONS}
        roads = set(np.unique(cur[on]).tolist()) | set(np.unique(prev[fading]).tolist())
        if not self._corrects:
            roads = set()
        for r in sorted(roads):
            m_cur = on & (cur == r)
            m_prev = fading & (prev == r)
            rows = np.flatnonzero(m_cur | m_prev)
            C = self.bank.corrections(r, OBS[rows], mu_hat[rows])
            at_cur, at_prev = m_cur[rows], m_prev[rows]
            for d in DIRECTIONS:
                corr[d][rows[at_cur]] = C[d][at_cur]
                previous[d][rows[at_prev]] = C[d][at_prev]
        wf = w[fading, None]
        fz0 = self.bank.fz0
        for d in DIRECTIONS:
            corr[d][fading] = wf * corr[d][fading] + (1.0 - wf) * previous[d][fading]
            k = _OBS[d]
            S[d][:] = OBS[:, k : k + 4] + fz0 * corr[d]
        flags = np.empty(len(OBS), np.int64)
        force_flags_rows(np.ascontiguousarray(u), np.ascontiguousarray(OBS[:, B_TORQUE]),
                         self.trained_with_torque, flags)  # fmt: skip
        S["force_flags"][:, 0] = flags


__all__ = ["REVERSE_SPEED", "PhysicsForceStage", "ResidualBank"]
