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
from numba import njit

from tireforce.chain import Call
from tireforce.forces.priors import load_transfer_kernel
from tireforce.sofnn import predict_one_into, predict_one_linear_into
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
# kernels (predict_one_into / predict_one_linear_into, as their predict_one) and the
# Eq. 16 prior's, with the bank's friction input and the cross-fade of ForceStage.step.
# The bank is packed into three arrays (compiled_bank): a table MT (one row per module
# m = 3 set + direction, columns T_*: sizes and offsets), the input indices IX and every
# float FLT (the modules' arrays, copied, and their work buffers), so that a kernel call
# passes three arrays, whatever the number of roads.
(T_NIN, T_L, T_MO, T_LIN, T_NORM, T_NIDX, T_IDX, T_XLOW, T_XSPAN, T_CENT, T_INVW, T_W, T_YLOW,
 T_YSPAN, T_H, T_X, T_XS, T_PAX, T_PAY, T_LT, T_NLT, T_PO) = range(22)  # fmt: skip
N_T = 22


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
def module_forces(m, base, mu_in, MT, IX, FLT, out):
    """Module m of a packed bank on ``base[idx]`` and the friction input ``mu_in``: its
    ``predict_one`` (plus its Eq. 16 prior) into ``out`` (4,) [N]."""
    n, l, mo = MT[m, T_NIN], MT[m, T_L], MT[m, T_MO]
    x = FLT[MT[m, T_X] : MT[m, T_X] + n]
    ni, o = MT[m, T_NIDX], MT[m, T_IDX]
    for j in range(ni):
        x[j] = base[IX[o + j]]
    x[ni] = mu_in
    x_low = FLT[MT[m, T_XLOW] : MT[m, T_XLOW] + n]
    x_span = FLT[MT[m, T_XSPAN] : MT[m, T_XSPAN] + n]
    centres = FLT[MT[m, T_CENT] : MT[m, T_CENT] + l * n].reshape((l, n))
    inv_w = FLT[MT[m, T_INVW] : MT[m, T_INVW] + l * n].reshape((l, n))
    y_low = FLT[MT[m, T_YLOW] : MT[m, T_YLOW] + mo]
    y_span = FLT[MT[m, T_YSPAN] : MT[m, T_YSPAN] + mo]
    h = FLT[MT[m, T_H] : MT[m, T_H] + l]
    xs = FLT[MT[m, T_XS] : MT[m, T_XS] + n]
    normalized = MT[m, T_NORM] != 0
    if MT[m, T_LIN] != 0:
        w3 = FLT[MT[m, T_W] : MT[m, T_W] + l * (n + 1) * mo].reshape((l, n + 1, mo))
        predict_one_linear_into(x, x_low, x_span, centres, inv_w, w3, y_low, y_span,
                                 normalized, xs, h, out)  # fmt: skip
    else:
        w2 = FLT[MT[m, T_W] : MT[m, T_W] + l * mo].reshape((l, mo))
        predict_one_into(x, x_low, x_span, centres, inv_w, w2, y_low, y_span, normalized, xs,
                          h, out)  # fmt: skip
    if MT[m, T_PAX] >= 0:  # out + the Eq. 16 prior, as Module.predict_one
        po = FLT[MT[m, T_PO] : MT[m, T_PO] + 4]
        lt = FLT[MT[m, T_LT] : MT[m, T_LT] + MT[m, T_NLT]]
        load_transfer_kernel(x, MT[m, T_PAX], MT[m, T_PAY], lt, po)
        for k in range(mo):
            out[k] = out[k] + po[k]


@njit(cache=True)
def road_forces(r, mu_hat, base, n_dir, set_of, lo, hi, fixed, use_fixed, MT, IX, FLT, out):
    """:meth:`ForceBank.one` compiled: road r's first ``n_dir`` of fx, fy, fz into the rows
    of ``out`` (3, 4) [N] (the bank's arguments: :func:`compiled_bank`)."""
    mu_in = _mu_input(r, mu_hat, lo, hi, fixed, use_fixed)
    for d in range(n_dir):
        module_forces(3 * set_of[r] + d, base, mu_in, MT, IX, FLT, out[d])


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
def force_step_kernel(road, base, friction, set_of, lo, hi, fixed, use_fixed, MT, IX, FLT,
                      cur_out, prev_out, fx, fy, fz):  # fmt: skip
    """One sample of :class:`ForceStage` (the comment above :data:`N_T`)."""
    cur, prev = int(road[0]), int(road[1])
    mu_hat = friction[0]
    road_forces(cur, mu_hat, base, 3, set_of, lo, hi, fixed, use_fixed, MT, IX, FLT, cur_out)
    faded = road[2] < 1.0 and prev != cur
    if faded:
        road_forces(prev, mu_hat, base, 3, set_of, lo, hi, fixed, use_fixed, MT, IX, FLT,
                    prev_out)  # fmt: skip
    _write_forces(road, cur_out, prev_out, faded, fx, fy, fz)


def compiled_bank(bank: ForceBank):
    """The bank arguments of :func:`road_forces` (set_of, lo, hi, fixed, use_fixed, MT, IX,
    FLT; copies of the modules' arrays as they are now), or None where a module is no
    SOFNN with 4 outputs and the bank's inputs."""
    floats: list[np.ndarray] = []
    ints: list[np.ndarray] = []
    size = [0, 0]

    def put(a, k=0):
        a = np.ascontiguousarray(a, np.int64 if k else float).ravel()
        (ints if k else floats).append(a)
        size[k] += a.size
        return size[k] - a.size

    rows = []
    for mods in bank.modules:
        for d, mod in zip(DIRECTIONS, mods, strict=True):
            args = getattr(mod.learner, "kernel_args", None)
            if args is None:
                return None
            linear, (x_low, x_span, centres, inv_w, weights, y_low, y_span, normalized, _h) = args()
            l, n = centres.shape
            mo = weights.shape[-1]
            idx = bank.indices[d]
            if mo != 4 or n != len(idx) + 1:
                return None
            t = np.full(N_T, -1, np.int64)
            t[T_NIN], t[T_L], t[T_MO] = n, l, mo
            t[T_LIN], t[T_NORM], t[T_NIDX] = int(linear), int(bool(normalized)), len(idx)
            t[T_IDX] = put(idx, 1)
            t[T_XLOW], t[T_XSPAN] = put(x_low), put(x_span)
            t[T_CENT], t[T_INVW], t[T_W] = put(centres), put(inv_w), put(weights)
            t[T_YLOW], t[T_YSPAN] = put(y_low), put(y_span)
            t[T_H], t[T_X], t[T_XS] = put(np.zeros(l)), put(np.zeros(n)), put(np.zeros(n))
            p = mod.prior
            if p is not None:
                t[T_PAX], t[T_PAY], prm = p.kernel_args()
                t[T_LT], t[T_NLT], t[T_PO] = put(prm), len(prm), put(np.zeros(4))
            rows.append(t)
    use_fixed = bank.fixed_mu is not None
    fixed = bank.fixed_mu.copy() if use_fixed else np.zeros(bank.n_roads)
    return (np.asarray(bank.set_of, np.int64), bank.mu_range[:, 0].copy(),
            bank.mu_range[:, 1].copy(), fixed, use_fixed, np.array(rows, np.int64),
            np.concatenate(ints), np.concatenate(floats))  # fmt: skip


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
