"""One compiled call per sample: the stages' per-sample kernels chained into one function.

A stage's ``step`` is one call of its compiled kernel, but each call from Python pays the
dispatch and the unboxing of every argument (about 0.1-0.2 us an array): with ten stages
and a hundred arguments that is more than the arithmetic of a sample. A stage that can
describe its ``step`` as one kernel call (:meth:`Stage.step_call`, returning a
:class:`Call`) joins a *chain*: the arrays and scalars of all calls are held in one
numba structure (a ``StructRef``, unboxed as one pointer) and a generated function calls
the kernels in order, the same kernels with the same arguments as the stages' ``step``.
So a chained step gives the same numbers as the stages' ``step`` (and as their ``run``).
The chain passes the arrays as borrowed views (:func:`tireforce.nrt.borrowed`: the
structure holds them for the whole call), so the kernels count no references to them.

Stages without a :class:`Call` (Python work between the kernels, e.g. a learner's
prediction) split the chain: :func:`compile_steps` returns the callables to run in order,
chains of consecutive compiled stages and the plain ``step`` of the others.

The structure holds references to the arrays (the per-sample fields and the stages'
state), so it must be rebuilt when a stage replaces an array (``reset``) or a scalar
argument changes (the channels a stream carries): :class:`OnlineEstimator` rebuilds it at
the first sample of each stream. The generated functions are compiled once per process
and stage layout (memoised by the kernels and the argument types).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numba
import numpy as np
from numba import njit, typeof
from numba.core import types
from numba.experimental import structref

from tireforce.nrt import borrowed


@dataclass(frozen=True)
class First:
    """An argument read at call time as ``array[0]`` (a per-sample scalar field)."""

    array: np.ndarray


@dataclass(frozen=True)
class Call:
    """One compiled kernel call: ``kernel(*args)``, a :class:`First` read at call time."""

    kernel: Callable
    args: tuple

    def __call__(self):
        """Run the call from Python (a stage's plain ``step``: the same kernel and arguments
        as in a chain, a :class:`First` read now)."""
        return self.kernel(*(a.array[0] if isinstance(a, First) else a for a in self.args))


@structref.register
class ChainType(types.StructRef):
    """numba type of the structure holding a chain's arguments (fields ``f0``, ``f1``...)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class ChainArgs(structref.StructRefProxy):
    """The Python handle of a chain's argument structure."""


structref.define_boxing(ChainType, ChainArgs)

_COMPILED: dict = {}
_DIGEST: str | None = None
_PACKAGE = Path(__file__).resolve().parent


def _plan(calls: Sequence[Call]):
    """Distinct argument objects (by identity), the source lines and the memo key."""
    values: list = []
    index: dict[int, int] = {}

    def field(v) -> int:
        if isinstance(v, np.ndarray):
            k = index.get(id(v))
            if k is None:
                k = index[id(v)] = len(values)
                values.append(v)
            return k
        values.append(v)
        return len(values) - 1

    lines, kernels = [], []
    for j, call in enumerate(calls):
        names = []
        for a in call.args:
            if isinstance(a, First):
                names.append(f"c.f{field(a.array)}[0]")
            elif isinstance(a, np.ndarray):  # the structure holds it for the whole call
                names.append(f"_borrowed(c.f{field(a)})")
            else:
                names.append(f"c.f{field(a)}")
        kernels.append(call.kernel)
        lines.append(f"    k{j}({', '.join(names)})")
    tys = tuple(typeof(v) for v in values)
    key = (tuple(id(k) for k in kernels), tuple(lines), tys)
    return values, lines, kernels, tys, key


def _source_digest() -> str:
    """Hash of the package's sources and numba's version: a cached chain links the kernels'
    compiled code, so any edit of a kernel (in any module) must give a new chain file."""
    global _DIGEST
    if _DIGEST is None:
        h = hashlib.sha256(numba.__version__.encode())
        for f in sorted(_PACKAGE.rglob("*.py")):
            if "__pycache__" in f.parts:
                continue
            h.update(f.relative_to(_PACKAGE).as_posix().encode())
            h.update(f.read_bytes())
        _DIGEST = h.hexdigest()
    return _DIGEST


def _kernel_digest(kernel) -> str:
    """A kernel's name and the hash of its source file (a kernel outside the package)."""
    code = kernel.py_func.__code__
    h = hashlib.sha256(f"{kernel.py_func.__module__}.{kernel.py_func.__qualname__}".encode())
    try:
        h.update(Path(code.co_filename).read_bytes())
    except OSError:
        h.update(code.co_code)
    return h.hexdigest()


def _source_file(src: str) -> Path | None:
    """The file holding a chain's generated source (numba's cache needs one), or None
    where no folder is writable (the chain is then compiled in every process)."""
    name = hashlib.sha256((_source_digest() + src).encode()).hexdigest()[:20]
    for folder in (
        _PACKAGE / "__pycache__" / "chains",
        Path(tempfile.gettempdir()) / "tireforce-chains",
    ):
        path = folder / f"chain_{name}.py"
        try:
            if not path.is_file():
                folder.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(src)
                os.replace(tmp, path)
            return path
        except OSError:
            continue
    return None


def _compile(lines, kernels, tys):
    """The generated ``make(f0, f1, ...)`` (the structure) and ``chain(c)`` (the calls)."""
    names = [f"f{i}" for i in range(len(tys))]
    struct_type = ChainType(list(zip(names, tys, strict=True)))
    env = {f"k{j}": k for j, k in enumerate(kernels)}
    env.update(_new=structref.new, _type=struct_type, _borrowed=borrowed)
    src = "def make({a}):\n    c = _new(_type)\n{s}\n    return c\n\n\ndef chain(c):\n{b}\n".format(
        a=", ".join(names),
        s="\n".join(f"    c.{n} = {n}" for n in names) or "    pass",
        b="\n".join(lines) or "    pass",
    )
    # the kernels and field types are part of the key: the same source calling other
    # kernels (or with other types) is another file
    path = _source_file(src + "# " + repr(tys) + "".join(_kernel_digest(k) for k in kernels))
    # a module of its own (in sys.modules: numba's cache rebuilds the environment from it)
    name = "tireforce._chains." + (path.stem if path is not None else f"nocache{len(_COMPILED)}")
    mod = sys.modules.get(name)
    if mod is None:
        mod = ModuleType(name)
        mod.__file__ = str(path) if path is not None else "<tireforce.chain>"
        mod.__dict__.update(env)
        exec(compile(src, mod.__file__, "exec"), mod.__dict__)  # noqa: S102 - from the kernels
        sys.modules[name] = mod
    cache = path is not None
    make, chain = njit(cache=cache)(mod.make), njit(cache=cache)(mod.chain)
    return make, chain, struct_type


def chain_of(calls: Sequence[Call]) -> Callable[[], None]:
    """A zero-argument callable running ``calls`` in order in one compiled call."""
    values, lines, kernels, tys, key = _plan(calls)
    entry = _COMPILED.get(key)
    if entry is None:
        make, chain, struct_type = _compile(lines, kernels, tys)
        chain.compile((struct_type,))  # compiled, not run
        entry = _COMPILED[key] = (make, chain, struct_type)
    make, chain, struct_type = entry
    args = make(*values)
    fn = chain.overloads[(struct_type,)].entry_point
    return lambda: fn(args)


def compile_steps(stages, s) -> list[Callable[[], None]]:
    """The per-sample callables of ``stages`` on the per-sample fields ``s``, in order.

    Consecutive stages with a :meth:`step_call` run as one chain; the others by their
    ``step``.
    """
    out: list[Callable[[], None]] = []
    run: list[Call] = []

    def flush():
        if run:
            out.append(chain_of(list(run)))
            run.clear()

    for st in stages:
        call = st.step_call(s)
        if call is None:
            flush()
            out.append(lambda st=st: st.step(s))
        else:
            run.append(call)
    flush()
    return out


__all__ = ["Call", "First", "chain_of", "compile_steps"]
