"""The force stage: per-road Fx, Fy, Fz modules (S24, S25), cross-faded between roads.

:class:`ForceBank` holds the fitted force modules of every road type and evaluates the
forces a road's modules give (one sample or a recording); the force stage and the
physics check of the road type both use it. The forces of a road depend on the
kinematics and on mu_hat only, never on the road decision.

:class:`ForceStage` reads ``base``, ``friction`` and ``road`` ([current, previous, weight
of current]) and writes ``fx``, ``fy``, ``fz`` (4 wheels each, [N]): the current road's
modules, blended with the previous road's during the cross-fade after a switch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tireforce.stage import Stage

DIRECTIONS = ("fx", "fy", "fz")


class ForceBank:
    """The force modules of every road type and the friction input each road feeds them.

    Parameters
    ----------
    modules : sequence of (Module, Module, Module)
        Fx, Fy, Fz modules of each module set.
    set_of : sequence of int
        Module set of each road type.
    indices : dict of str -> ndarray
        Base-vector positions of the inputs of each direction (``mu`` excluded).
    mu_range : ndarray, shape (n_roads, 2)
        Range the friction input is clipped to, per road type (A14).
    fixed_mu : ndarray or None
        Per road, a fixed friction input (the paper's features: the road's prototype);
        ``None``: the clipped mu_hat.
    """

    def __init__(self, modules, set_of, indices, mu_range, fixed_mu=None) -> None:
        self.modules = [tuple(m) for m in modules]
        self.set_of = [int(k) for k in set_of]
        self.indices = {d: np.asarray(indices[d], np.int64) for d in DIRECTIONS}
        self.mu_range = np.asarray(mu_range, float)
        self.fixed_mu = None if fixed_mu is None else np.asarray(fixed_mu, float)
        self._lo = self.mu_range[:, 0].tolist()
        self._hi = self.mu_range[:, 1].tolist()
        self._fixed = None if fixed_mu is None else self.fixed_mu.tolist()
        # per set and direction: (input buffer, its base-feature head, indices, predict_one)
        self._fast = []
        for mods in self.modules:
            row = []
            for d, mod in zip(DIRECTIONS, mods, strict=True):
                x = np.empty(len(self.indices[d]) + 1)
                row.append((x, x[:-1], self.indices[d], mod.predict_one))
            self._fast.append(row)

    @property
    def n_roads(self) -> int:
        """Number of road types."""
        return len(self.set_of)

    def mu_input(self, r: int, mu_hat):
        """Friction input of road r's modules (scalar or array)."""
        if self.fixed_mu is not None:
            return (
                self._fixed[r]
                if np.ndim(mu_hat) == 0
                else np.full(np.shape(mu_hat), self._fixed[r])
            )
        if np.ndim(mu_hat) == 0:
            return min(max(mu_hat, self._lo[r]), self._hi[r])
        return np.clip(mu_hat, self._lo[r], self._hi[r])

    def one(self, r: int, base: np.ndarray, mu_hat: float, n_dir: int = 3) -> list[np.ndarray]:
        """Forces of road r at one sample: [fx, fy, fz] (the first ``n_dir``) [N]."""
        mu_in = self.mu_input(r, mu_hat)
        out = []
        for x, head, idx, predict_one in self._fast[self.set_of[r]][:n_dir]:
            np.take(base, idx, out=head)
            x[-1] = mu_in
            out.append(predict_one(x))
        return out

    def features(self, r: int, BASE: np.ndarray, direction: str, mu_hat) -> np.ndarray:
        """Inputs of road r's ``direction`` module over a recording, shape (n, d)."""
        return np.column_stack([BASE[:, self.indices[direction]], self.mu_input(r, mu_hat)])

    def batch(self, r: int, BASE, mu_hat, directions: Sequence[str] = DIRECTIONS) -> dict:
        """Forces of road r over a recording: direction -> (n, 4) [N]."""
        mods = dict(zip(DIRECTIONS, self.modules[self.set_of[r]], strict=True))
        return {d: mods[d].predict(self.features(r, BASE, d, mu_hat)) for d in directions}


class ForceStage(Stage):
    """Fx, Fy, Fz of the four tires from the classified road's modules.

    Parameters
    ----------
    bank : ForceBank
    """

    name = "forces"
    reads = ("base", "friction", "road")
    writes = {"fx": (4, float), "fy": (4, float), "fz": (4, float)}

    def __init__(self, bank: ForceBank) -> None:
        self.bank = bank

    def step(self, s) -> None:
        """One sample."""
        cur_f, prev_f, w = s["road"].tolist()
        cur, prev = int(cur_f), int(prev_f)
        base = s["base"]
        mu_hat = s["friction"][0]
        fx, fy, fz = self.bank.one(cur, base, mu_hat)
        if w < 1.0 and prev != cur:
            pfx, pfy, pfz = self.bank.one(prev, base, mu_hat)
            fx = w * fx + (1.0 - w) * pfx
            fy = w * fy + (1.0 - w) * pfy
            fz = w * fz + (1.0 - w) * pfz
        s["fx"][:] = fx
        s["fy"][:] = fy
        s["fz"][:] = fz

    def run(self, S) -> None:
        """A recording: each road's modules over the rows where it is needed."""
        road = S["road"]
        cur = road[:, 0].astype(np.int64)
        prev = road[:, 1].astype(np.int64)
        w = road[:, 2]
        fading = (w < 1.0) & (prev != cur)
        BASE, mu_hat = S["base"], S["friction"][:, 0]
        previous = {d: np.zeros_like(S[d]) for d in DIRECTIONS} if fading.any() else None
        for r in sorted(set(np.unique(cur).tolist()) | set(np.unique(prev[fading]).tolist())):
            m_cur = cur == r
            m_prev = fading & (prev == r)
            rows = np.flatnonzero(m_cur | m_prev)
            F = self.bank.batch(r, BASE[rows], mu_hat[rows])
            at_cur, at_prev = m_cur[rows], m_prev[rows]
            for d in DIRECTIONS:
                S[d][rows[at_cur]] = F[d][at_cur]
                if previous is not None:
                    previous[d][rows[at_prev]] = F[d][at_prev]
        if previous is not None:
            wf = w[fading, None]
            for d in DIRECTIONS:
                S[d][fading] = wf * S[d][fading] + (1.0 - wf) * previous[d][fading]


__all__ = ["DIRECTIONS", "ForceBank", "ForceStage"]
