"""The stage protocol of the estimator: named per-sample fields, ``reset``/``step``/``run``.

A *stage* is one physical step of the estimator (input guard, conditioning, kinematics,
friction, road, forces, outputs). It declares the fields of the per-sample state it
reads and the ones it writes; the estimator allocates them and calls the stages in order.

* ``step(s)`` processes one sample: every field ``s[name]`` is a 1-D array of the field's
  width (a reused buffer).
* ``run(S)`` processes a whole recording: ``S[name]`` is an ``(n, width)`` array. It calls
  the same compiled kernel as ``step`` over the rows, so batch equals stepping.
* ``reset()`` starts a new stream.

A stage may read a field that a *later* stage writes (``delayed_reads``): it then sees the
value of the previous sample (a feedback loop with a one-sample delay). In ``step`` that
is simply the buffer's old content; in ``run`` the estimator runs the writer first over
the whole recording (it does not depend on the reader) and the reader shifts by one row.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence

import numpy as np

#: A field: (width, dtype).
Field = tuple[int, type]


class Stage(ABC):
    """Base class of the estimator stages (see the module docstring).

    Attributes
    ----------
    name : str
        Short name (``"guard"``, ``"friction"``, ...).
    reads : tuple of str
        Fields of the current sample it reads (written by earlier stages).
    delayed_reads : tuple of str
        Fields it reads from the previous sample (written by later stages).
    writes : dict of str -> (width, dtype)
        Fields it writes.
    """

    name: str = "stage"
    reads: tuple[str, ...] = ()
    delayed_reads: tuple[str, ...] = ()
    writes: Mapping[str, Field] = {}
    #: Initial value of written fields that differ from 0 (what a reader of the previous
    #: sample sees at the first sample).
    initial: Mapping[str, float] = {}

    def reset(self) -> None:  # noqa: B027 - optional hook: stateless stages keep it
        """Start a new stream (stateless stages do nothing)."""

    @abstractmethod
    def step(self, s: dict[str, np.ndarray]) -> None:
        """Process one sample (fields are 1-D arrays)."""

    def step_call(self, s: dict[str, np.ndarray]):
        """``step`` on the fields ``s`` as one compiled kernel call, or None.

        A :class:`tireforce.chain.Call` with the same kernel and arguments as ``step``
        (a :class:`tireforce.chain.First` for a per-sample scalar read at call time), valid
        until the stage's next ``reset``; None when ``step`` does Python work.
        """
        return None

    @abstractmethod
    def run(self, S: dict[str, np.ndarray]) -> None:
        """Process a whole recording (fields are (n, width) arrays), continuing the stream."""


def allocate(stages: Sequence[Stage], n: int | None = None, inputs: Mapping[str, Field] = {}):
    """The per-sample state (``n=None``: 1-D fields) or a recording's ((n, width) fields)."""
    out: dict[str, np.ndarray] = {}
    for spec in (inputs, *(st.writes for st in stages)):
        for name, (width, dtype) in spec.items():
            if name in out:
                raise ValueError(f"field {name!r} is written twice")
            out[name] = np.zeros(width if n is None else (n, width), dtype=dtype)
    for st in stages:
        for name, value in st.initial.items():
            out[name][...] = value
    return out


def check_order(stages: Sequence[Stage], inputs: Sequence[str] = ()) -> None:
    """Every read is written by an earlier stage (or a later one, for delayed reads)."""
    seen = set(inputs)
    allw = set(inputs).union(*(st.writes for st in stages))
    for st in stages:
        missing = [f for f in st.reads if f not in seen]
        if missing:
            raise ValueError(f"stage {st.name!r} reads {missing} before any stage writes them")
        late = [f for f in st.delayed_reads if f in seen or f not in allw]
        if late:
            raise ValueError(f"stage {st.name!r}: delayed reads {late} need a later writer")
        seen.update(st.writes)


def run_order(stages: Sequence[Stage]) -> list[Stage]:
    """Order of the ``run`` calls: each writer of a delayed read moves before its reader."""
    order = list(stages)
    for st in stages:
        for f in st.delayed_reads:
            writer = next(w for w in order if f in w.writes)
            i, j = order.index(st), order.index(writer)
            if j > i:
                order.insert(i, order.pop(j))
    done: set[str] = set()
    for st in order:
        if not set(st.reads) <= done | _inputs_of(stages):
            raise ValueError(f"stage {st.name!r} cannot run before the writers of {st.reads}")
        done.update(st.writes)
    return order


def _inputs_of(stages: Sequence[Stage]) -> set[str]:
    written = set().union(*(st.writes for st in stages))
    return set().union(*(st.reads for st in stages)) - written


__all__ = ["Field", "Stage", "allocate", "check_order", "run_order"]
