"""A small, safe expression grammar for channel-map entries that combine several signals.

An expression is parsed with :mod:`ast` and evaluated by walking the tree; nothing is ever
passed to ``eval``. Allowed:

* numbers, and the names of the entry's inputs;
* ``+ - * /``, unary ``-`` and ``+``, parentheses;
* comparisons ``== != < <= > >=`` (they give 1.0 or 0.0), for use in ``where``;
* the functions ``abs(x)``, ``min(a, b, ...)``, ``max(a, b, ...)``,
  ``where(condition, a, b)`` (``a`` where the condition is non-zero, else ``b``),
  ``sign(x)`` and ``bit(x, k)`` (bit ``k`` of the raw integer ``x``: 0 or 1).

Everything else (attributes, subscripts, calls of other names, ``**``, strings, lambdas,
comprehensions) is a :class:`ExpressionError` naming the construct.

Examples
--------
>>> e = Expression("where(sgn == 1, -mag, mag)", ["mag", "sgn"])
>>> e({"mag": [1.5, 2.0], "sgn": [1, 0]}).tolist()
[-1.5, 2.0]
"""

from __future__ import annotations

import ast
import operator
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from tireforce.errors import DataContractError


class ExpressionError(DataContractError):
    """An expression uses something outside the grammar, or an unknown name."""


_BINARY: dict[type, Callable] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}
_COMPARE: dict[type, Callable] = {
    ast.Eq: np.equal,
    ast.NotEq: np.not_equal,
    ast.Lt: np.less,
    ast.LtE: np.less_equal,
    ast.Gt: np.greater,
    ast.GtE: np.greater_equal,
}


def _bit(x, k):
    k = np.asarray(k)
    if not np.all((k == np.round(k)) & (k >= 0) & (k < 64)):
        raise ExpressionError("bit(x, k): k must be an integer in 0..63")
    xi = np.asarray(np.round(x), dtype=np.int64)
    return ((xi >> k.astype(np.int64)) & 1).astype(float)


_FUNCTIONS: dict[str, tuple[Callable, int | None]] = {
    "abs": (np.abs, 1),
    "min": (lambda *a: np.minimum.reduce(np.broadcast_arrays(*a)), None),
    "max": (lambda *a: np.maximum.reduce(np.broadcast_arrays(*a)), None),
    "where": (lambda c, a, b: np.where(np.asarray(c) != 0, a, b), 3),
    "sign": (np.sign, 1),
    "bit": (_bit, 2),
}


class Expression:
    """A parsed expression of named inputs.

    Parameters
    ----------
    text : str
        The expression.
    names : sequence of str
        The input names it may use.

    Raises
    ------
    ExpressionError
        For anything outside the grammar or a name that is not an input.
    """

    def __init__(self, text: str, names: Sequence[str]) -> None:
        self.text = text
        self.names = tuple(names)
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ExpressionError(f"expression {text!r}: not valid ({exc.msg})") from None
        self._used: set[str] = set()
        self._check(tree.body)
        self._tree = tree.body
        self.used = sorted(self._used)

    def _check(self, node: ast.AST) -> None:
        where = f"expression {self.text!r}"
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise ExpressionError(f"{where}: only numbers are allowed, not {node.value!r}")
        elif isinstance(node, ast.Name):
            if node.id not in self.names:
                raise ExpressionError(
                    f"{where}: unknown name {node.id!r} (inputs: {', '.join(self.names)})"
                )
            self._used.add(node.id)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                raise ExpressionError(f"{where}: operator {type(node.op).__name__} not allowed")
            self._check(node.left)
            self._check(node.right)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, ast.USub | ast.UAdd):
                raise ExpressionError(f"{where}: operator {type(node.op).__name__} not allowed")
            self._check(node.operand)
        elif isinstance(node, ast.Compare):
            for op in node.ops:
                if type(op) not in _COMPARE:
                    raise ExpressionError(f"{where}: comparison {type(op).__name__} not allowed")
            for sub in (node.left, *node.comparators):
                self._check(sub)
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
                raise ExpressionError(
                    f"{where}: only the functions {', '.join(sorted(_FUNCTIONS))} are allowed"
                )
            if node.keywords:
                raise ExpressionError(f"{where}: keyword arguments are not allowed")
            arity = _FUNCTIONS[node.func.id][1]
            if (arity is not None and len(node.args) != arity) or not node.args:
                raise ExpressionError(
                    f"{where}: {node.func.id}() takes {arity or 'one or more'} argument(s)"
                )
            for a in node.args:
                self._check(a)
        else:
            raise ExpressionError(f"{where}: {type(node).__name__} is not allowed")

    def _eval(self, node: ast.AST, env: Mapping[str, np.ndarray]):
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return env[node.id]
        if isinstance(node, ast.BinOp):
            left, right = self._eval(node.left, env), self._eval(node.right, env)
            if isinstance(node.op, ast.Div):
                with np.errstate(divide="ignore", invalid="ignore"):
                    return np.true_divide(left, right)
            return _BINARY[type(node.op)](left, right)
        if isinstance(node, ast.UnaryOp):
            v = self._eval(node.operand, env)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.Compare):
            result = None
            left = self._eval(node.left, env)
            for op, comp in zip(node.ops, node.comparators, strict=True):
                right = self._eval(comp, env)
                part = _COMPARE[type(op)](left, right)
                result = part if result is None else result & part
                left = right
            return np.asarray(result, dtype=float)
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        return _FUNCTIONS[node.func.id][0](*(self._eval(a, env) for a in node.args))

    def __call__(self, values: Mapping[str, object]) -> np.ndarray:
        """Evaluate on arrays (or scalars) of the inputs; returns a float array."""
        env = {k: np.asarray(values[k], dtype=float) for k in self.used}
        out = self._eval(self._tree, env)
        shape = np.broadcast_shapes(*(v.shape for v in env.values())) if env else ()
        return np.broadcast_to(np.asarray(out, dtype=float), shape).copy()

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"


__all__ = ["Expression", "ExpressionError"]
