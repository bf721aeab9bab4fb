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
from numba import njit, typeof
from numba.core import types

from tireforce.chain import Call
from tireforce.forces.modules import module_predict_into
from tireforce.forces.priors import _load_transfer_kernel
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


# ------------------------------------------------------------ the compiled per-sample path
# ForceStage.step as one kernel call (tireforce.chain): the SOFNN modules' own per-sample
# kernel (_predict_one_into, as their predict_one) and the Eq. 16 prior's, with the bank's
# friction input and the cross-fade of ForceStage.step. Module m = 3 set + direction; its
# arrays are the m-th entries of tuples (one numba type for all, so m is a run-time index).


@njit(cache=True)
def _mu_input(r, mu_hat, lo, hi, fixed, use_fixed):
    """:meth:`ForceBank.mu_input` of one sample (Python's min(max(mu, lo), hi))."""
    if use_fixed:
        return fixed[r]
    m = mu_hat
    if lo[r] > m:
        m = lo[r]
    if hi[r] < m:
        m = hi[r]
    return m


@njit(cache=True)
def _gather(base, idx, mu_in, x):
    """The module input: ``base[idx]`` and the friction input last."""
    for j in range(idx.shape[0]):
        x[j] = base[idx[j]]
    x[idx.shape[0]] = mu_in


@njit(cache=True)
def _add_prior(x, prior, lt, po, out):
    """``out`` += the Eq. 16 prior of ``x`` (``prior`` = [i_ax, i_ay], -1: none)."""
    if prior[0] >= 0:
        _load_transfer_kernel(x, prior[0], prior[1], lt, po)
        for k in range(out.shape[0]):
            out[k] = out[k] + po[k]


@njit(cache=True)
def road_forces(r, mu_hat, base, n_dir, set_of, lo, hi, fixed, use_fixed, IDX, X, XS, XLOW,
                XSPAN, CENT, INVW, W, YLOW, YSPAN, NORM, H, PRIOR, LT, PO, out):  # fmt: skip
    """:meth:`ForceBank.one` compiled: road r's first ``n_dir`` of fx, fy, fz into the rows
    of ``out`` (3, 4) [N] (the bank's arguments: :func:`compiled_bank`)."""
    mu_in = _mu_input(r, mu_hat, lo, hi, fixed, use_fixed)
    for d in range(n_dir):
        m = 3 * set_of[r] + d
        x = X[m]
        _gather(base, IDX[m], mu_in, x)
        module_predict_into(x, XLOW[m], XSPAN[m], CENT[m], INVW[m], W[m], YLOW[m], YSPAN[m],
                            NORM[m], XS[m], H[m], out[d])  # fmt: skip
        _add_prior(x, PRIOR[m], LT[m], PO[m], out[d])


@njit(cache=True)
def _write_forces(road, cur_out, prev_out, faded, fx, fy, fz):
    """The current road's forces, cross-faded with the previous road's (``faded``)."""
    w = road[2]
    for k in range(4):
        if faded:
            fx[k] = w * cur_out[0, k] + (1.0 - w) * prev_out[0, k]
            fy[k] = w * cur_out[1, k] + (1.0 - w) * prev_out[1, k]
            fz[k] = w * cur_out[2, k] + (1.0 - w) * prev_out[2, k]
        else:
            fx[k] = cur_out[0, k]
            fy[k] = cur_out[1, k]
            fz[k] = cur_out[2, k]


@njit(cache=True)
def force_step_kernel(road, base, friction, set_of, lo, hi, fixed, use_fixed, IDX, X, XS, XLOW,
                      XSPAN, CENT, INVW, W, YLOW, YSPAN, NORM, H, PRIOR, LT, PO, cur_out,
                      prev_out, fx, fy, fz):  # fmt: skip
    """One sample of :class:`ForceStage` (the comment above :func:`_mu_input`)."""
    cur, prev = int(road[0]), int(road[1])
    mu_hat = friction[0]
    road_forces(cur, mu_hat, base, 3, set_of, lo, hi, fixed, use_fixed, IDX, X, XS, XLOW, XSPAN,
                CENT, INVW, W, YLOW, YSPAN, NORM, H, PRIOR, LT, PO, cur_out)  # fmt: skip
    faded = road[2] < 1.0 and prev != cur
    if faded:
        road_forces(prev, mu_hat, base, 3, set_of, lo, hi, fixed, use_fixed, IDX, X, XS, XLOW,
                    XSPAN, CENT, INVW, W, YLOW, YSPAN, NORM, H, PRIOR, LT, PO,
                    prev_out)  # fmt: skip
    _write_forces(road, cur_out, prev_out, faded, fx, fy, fz)


def _uniform(items):
    """``items`` as a tuple of one numba type (a run-time index works), else None."""
    tup = tuple(items)
    return tup if isinstance(typeof(tup), types.UniTuple) else None


def compiled_bank(bank: ForceBank):
    """The bank arguments of :func:`road_forces` (set_of ... PO), or None where a module is
    no SOFNN with 4 outputs, the consequents differ, or the arrays' types do."""
    linear, cols = None, []
    prior, lt = [], []
    for mods in bank.modules:
        for mod in mods:
            args = getattr(mod.learner, "kernel_args", None)
            if args is None:
                return None
            lin, arrays = args()
            if arrays[4].shape[-1] != 4 or (linear is not None and lin != linear):
                return None
            linear = lin
            cols.append(arrays)
            p = mod.prior
            if p is None:
                prior.append(np.array([-1, -1], np.int64))
                lt.append(np.zeros(1))
            else:
                prior.append(np.array([p._i_ax, p._i_ay], np.int64))
                lt.append(p._prm)
    idx = [bank.indices[d] for _ in bank.modules for d in DIRECTIONS]
    X = [np.empty(len(i) + 1) for i in idx]
    XS = [np.empty(len(i) + 1) for i in idx]
    PO = [np.empty(4) for _ in idx]
    parts = [idx, X, XS, *zip(*cols, strict=True), prior, lt, PO]
    tuples = [_uniform(p) for p in parts]
    if any(t is None for t in tuples):
        return None
    n_roads = bank.n_roads
    use_fixed = bank.fixed_mu is not None
    head = (np.asarray(bank.set_of, np.int64), bank.mu_range[:, 0].copy(),
            bank.mu_range[:, 1].copy(), bank.fixed_mu.copy() if use_fixed
            else np.zeros(n_roads), use_fixed)  # fmt: skip
    return (*head, *tuples)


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

    def step_call(self, s) -> Call | None:
        """:meth:`step` as one kernel call (:mod:`tireforce.chain`; the modules' arrays as
        they are now: rebuild after an online update), or None where the bank's modules
        have no compiled form (:func:`compiled_bank`)."""
        bank_args = compiled_bank(self.bank)
        if bank_args is None:
            return None
        return Call(force_step_kernel, (s["road"], s["base"], s["friction"], *bank_args,
                                        np.empty((3, 4)), np.empty((3, 4)), s["fx"], s["fy"],
                                        s["fz"]))  # fmt: skip

    def step(self, s) -> None:
        """One sample (the modules' ``predict_one``; :meth:`step_call` gives the same
        numbers in one compiled call)."""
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
