"""The compiled chain of per-sample kernels (tireforce.chain): order, call-time reads, splits."""

from __future__ import annotations

import numpy as np
from numba import njit

from tireforce.chain import Call, First, compile_steps
from tireforce.stage import Stage


@njit(cache=True)
def _scale(t, gain, out):
    out[0] = gain * t


@njit(cache=True)
def _accumulate(x, total, count):
    total[0] += x
    count[0] += 1


class _Scale(Stage):
    name = "scale"

    def __init__(self, gain):
        self.gain = gain

    def step(self, s):
        _scale(s["t"][0], self.gain, s["y"])

    def step_call(self, s):
        return Call(_scale, (First(s["t"]), self.gain, s["y"]))

    def run(self, S):  # pragma: no cover - not used here
        raise NotImplementedError


class _Sum(Stage):
    name = "sum"

    def __init__(self):
        self.total = np.zeros(1)
        self.count = np.zeros(1, np.int64)

    def step(self, s):
        _accumulate(s["y"][0], self.total, self.count)

    def step_call(self, s):
        return Call(_accumulate, (First(s["y"]), self.total, self.count))

    def run(self, S):  # pragma: no cover
        raise NotImplementedError


class _Python(Stage):
    """A stage without a compiled call: it splits the chain."""

    name = "python"

    def step(self, s):
        s["y"][0] += 1.0

    def run(self, S):  # pragma: no cover
        raise NotImplementedError


def test_chain_reads_scalars_at_call_time_in_stage_order():
    s = {"t": np.zeros(1), "y": np.zeros(1)}
    acc = _Sum()
    steps = compile_steps([_Scale(3.0), acc], s)
    assert len(steps) == 1  # both stages in one compiled call
    for t in (1.0, 2.0, 0.5):
        s["t"][0] = t
        for f in steps:
            f()
    # y = 3 t, summed after it is written: 3 + 6 + 1.5
    assert acc.total[0] == 10.5
    assert acc.count[0] == 3
    assert s["y"][0] == 1.5


def test_a_python_stage_splits_the_chain_and_keeps_the_order():
    s = {"t": np.zeros(1), "y": np.zeros(1)}
    acc = _Sum()
    steps = compile_steps([_Scale(2.0), _Python(), acc], s)
    assert len(steps) == 3
    s["t"][0] = 4.0
    for f in steps:
        f()
    assert acc.total[0] == 9.0  # 2 * 4, then + 1 by the Python stage, then summed


def test_chain_matches_the_stages_own_step():
    s1 = {"t": np.zeros(1), "y": np.zeros(1)}
    s2 = {"t": np.zeros(1), "y": np.zeros(1)}
    a1, a2 = _Sum(), _Sum()
    stages1 = [_Scale(-1.5), a1]
    steps = compile_steps([_Scale(-1.5), a2], s2)
    for t in np.linspace(-2.0, 3.0, 11):
        s1["t"][0] = s2["t"][0] = t
        for st in stages1:
            st.step(s1)
        for f in steps:
            f()
    assert a1.total[0] == a2.total[0] == -1.5 * np.linspace(-2.0, 3.0, 11).sum()
