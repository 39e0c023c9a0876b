"""Scalar metrics of expressions of recorded signals, evaluated safely.

An expression is ordinary arithmetic on recorded signals named ``component.variable``
(``plant.x``, ``reference.pos[1]``), the time ``time`` (alias ``t``), numbers, the
constants ``pi`` and ``e``, the operators ``+ - * / ** %`` and the functions listed in
:data:`FUNCTIONS` (elementwise on arrays; ``hypot``, ``min`` and ``max`` take any number of
arguments). Nothing else is accepted: the text is parsed with :mod:`ast` and walked by a
small interpreter, never passed to ``eval``.

Metric kinds, over the samples ``y_i`` at the recorded times ``t_i`` in the window
``[t_a, t_b]`` (both ends included):

- ``rms``: sqrt(mean(y_i^2));  ``mean``: mean(y_i);  ``max`` / ``min``: extreme sample;
- ``final``: the last sample in the window;
- ``integral``: trapezoidal integral of y over the window (units of y times s).
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError, suggest
from .names import split_text

__all__ = ["FUNCTIONS", "ParsedExpression", "compute_metric", "evaluate", "parse_expression"]


def _hypot(*args: np.ndarray) -> np.ndarray:
    # hypot(a, b, ...) = sqrt(a^2 + b^2 + ...)
    return np.sqrt(sum(np.square(a) for a in args))


def _nmax(*args: np.ndarray) -> np.ndarray:
    return np.maximum.reduce(np.broadcast_arrays(*args))


def _nmin(*args: np.ndarray) -> np.ndarray:
    return np.minimum.reduce(np.broadcast_arrays(*args))


FUNCTIONS: dict[str, tuple[Callable[..., np.ndarray], int | None]] = {
    # name: (function, number of arguments or None for any >= 1)
    "abs": (np.abs, 1), "sqrt": (np.sqrt, 1), "exp": (np.exp, 1), "log": (np.log, 1),
    "log10": (np.log10, 1), "sin": (np.sin, 1), "cos": (np.cos, 1), "tan": (np.tan, 1),
    "asin": (np.arcsin, 1), "acos": (np.arccos, 1), "atan": (np.arctan, 1), "atan2": (np.arctan2, 2),
    "sign": (np.sign, 1), "deg": (np.degrees, 1), "rad": (np.radians, 1),
    "hypot": (_hypot, None), "max": (_nmax, None), "min": (_nmin, None),
}
_CONSTANTS = {"pi": math.pi, "e": math.e}
_TIME = ("time", "t")
_BINOPS: dict[type, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide,
    ast.Pow: np.power, ast.Mod: np.mod,
}
_UNOPS: dict[type, Callable[[np.ndarray], np.ndarray]] = {ast.USub: np.negative, ast.UAdd: np.positive}

# a signal name: component.variable with dotted parts and an optional [i] index
# a signal: a component (bare, or quoted with ' or ") then .name[.name...] and an optional index
_SIGNAL = re.compile(r"(?<![\w.\]\"'])((?:\"[^\"]+\"|'[^']+'|[A-Za-z_]\w*)(?:\.[A-Za-z_]\w*)+(?:\[\d+(?:,\s*\d+)*\])?)")


@dataclass(frozen=True)
class ParsedExpression:
    """A checked expression: its syntax tree and the signal each placeholder stands for."""

    text: str
    tree: ast.Expression
    signals: dict[str, str]  # placeholder identifier -> "component.variable"


MAX_EXPRESSION_CHARS = 10_000
MAX_EXPRESSION_DEPTH = 300
"""Limits of a metric or plot expression (its length; the depth of its syntax tree, which :func:`evaluate`
walks recursively)."""


def _depth(tree: ast.AST) -> int:
    """The depth of a syntax tree, counted without recursion."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((child, d + 1) for child in ast.iter_child_nodes(node))
    return deepest


def parse_expression(text: str, *, where: str = "expression", file: str = "<scenario>") -> ParsedExpression:
    """Parse and check an expression; signal names become placeholders ``__s0``, ``__s1``, ...

    Raises
    ------
    ScenarioError
        Syntax error, or any construct outside the allowed arithmetic (attribute access,
        subscripts, comprehensions, unknown functions or names, keyword arguments, ...).
    """
    signals: dict[str, str] = {}
    by_name: dict[str, str] = {}

    def repl(m: re.Match) -> str:
        comp, var = split_text(m.group(1)) or ("", m.group(1))
        name = f"{comp}.{var.replace(' ', '')}"  # verbatim component, as in recorded signal names
        if name not in by_name:
            by_name[name] = f"__s{len(by_name)}"
            signals[by_name[name]] = name
        return by_name[name]

    if len(text) > MAX_EXPRESSION_CHARS:
        raise ScenarioError(f"{where}: the expression has {len(text)} characters; at most {MAX_EXPRESSION_CHARS}",
                            file=file, variable=text[:40] + "...")
    code = _SIGNAL.sub(repl, text)
    try:
        tree = ast.parse(code.strip(), mode="eval")
    except SyntaxError as exc:
        raise ScenarioError(f"{where}: syntax error in '{text}': {exc.msg}", file=file, variable=text) from exc
    except (RecursionError, MemoryError) as exc:  # nesting beyond the parser's stack
        raise ScenarioError(f"{where}: the expression is nested too deeply (at most {MAX_EXPRESSION_DEPTH} levels)",
                            file=file, variable=text[:40] + "...") from exc
    if _depth(tree) > MAX_EXPRESSION_DEPTH:  # evaluated recursively after the run: refused now
        raise ScenarioError(f"{where}: the expression is nested too deeply (at most {MAX_EXPRESSION_DEPTH} levels)",
                            file=file, variable=text[:40] + "...")
    allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Constant, ast.Load,
               *_BINOPS, *_UNOPS)
    callees = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    names = ", ".join(sorted(FUNCTIONS))
    for node in ast.walk(tree):
        if not isinstance(node, allowed) or (
                isinstance(node, ast.Constant)
                and (isinstance(node.value, bool) or not isinstance(node.value, int | float))):
            shown = ast.unparse(node) if isinstance(node, ast.expr) else type(node).__name__
            for ph, name in signals.items():
                shown = shown.replace(ph, name)
            raise ScenarioError(f"{where}: '{shown}' is not allowed in '{text}' (arithmetic, numbers, signals "
                                f"and {names} only)", file=file, variable=text)
        if isinstance(node, ast.Name):
            known = node.id in signals or node.id in _CONSTANTS or node.id in _TIME
            if id(node) in callees:
                known = node.id in FUNCTIONS
            if not known and node.id in FUNCTIONS:
                raise ScenarioError(f"{where}: function '{node.id}' used without arguments in '{text}'",
                                    file=file, variable=node.id)
            if not known:
                raise ScenarioError(f"{where}: unknown name '{node.id}' in '{text}' (signals are written "
                                    f"component.variable; functions: {names})", file=file, variable=node.id,
                                    suggestions=suggest(node.id, [*FUNCTIONS, *_CONSTANTS, *_TIME]))
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.keywords:
                raise ScenarioError(f"{where}: only plain calls of {names} are allowed in '{text}'", file=file,
                                    variable=text)
            nargs = FUNCTIONS.get(node.func.id, (None, None))[1]
            if (nargs is not None and len(node.args) != nargs) or not node.args:
                raise ScenarioError(f"{where}: {node.func.id}() takes {nargs or 'one or more'} argument(s) "
                                    f"in '{text}'", file=file, variable=node.func.id)
    return ParsedExpression(text, tree, signals)


def evaluate(expr: ParsedExpression, signals: Mapping[str, np.ndarray], time: np.ndarray) -> np.ndarray:
    """Evaluate a parsed expression on recorded arrays.

    Parameters
    ----------
    expr : ParsedExpression
    signals : mapping of str to ndarray
        ``component.variable`` to samples, shape (n,).
    time : ndarray, shape (n,)
        Sample times, s.

    Returns
    -------
    ndarray, shape (n,)
    """
    n = time.shape[0]

    def ev(node: ast.AST) -> np.ndarray:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return np.asarray(float(node.value))  # type: ignore[arg-type]  # parse_expression allows numbers only
        if isinstance(node, ast.Name):
            if node.id in expr.signals:
                name = expr.signals[node.id]
                if name not in signals:
                    raise KeyError(f"signal '{name}' was not recorded")
                return np.asarray(signals[name], dtype=float)
            if node.id in _TIME:
                return time
            return np.asarray(_CONSTANTS[node.id])
        if isinstance(node, ast.BinOp):
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp):
            return _UNOPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.Call):
            assert isinstance(node.func, ast.Name)  # parse_expression allows calls of names only
            return FUNCTIONS[node.func.id][0](*[ev(a) for a in node.args])
        raise ScenarioError(f"cannot evaluate '{expr.text}'")  # unreachable after parse_expression

    with np.errstate(all="ignore"):
        return np.broadcast_to(ev(expr.tree), (n,)).astype(float)


def compute_metric(kind: str, values: np.ndarray, time: np.ndarray,
                   window: tuple[float, float] | None = None) -> float:
    """Reduce samples to one number.

    Parameters
    ----------
    kind : str
        ``rms``, ``max``, ``min``, ``mean``, ``final`` or ``integral``.
    values, time : ndarray, shape (n,)
    window : (float, float), optional
        ``[t_a, t_b]``, s; samples with ``t_a - eps <= t <= t_b + eps`` (eps = 1e-9 of the span).

    Returns
    -------
    float
        NaN when the window holds no sample.
    """
    if window is not None and time.size:
        span = max(abs(time[-1] - time[0]), 1.0)
        eps = 1e-9 * span
        mask = (time >= window[0] - eps) & (time <= window[1] + eps)
        values, time = values[mask], time[mask]
    if values.size == 0:
        return math.nan
    if kind == "rms":
        # rms = sqrt(1/n sum y_i^2)
        return float(np.sqrt(np.mean(np.square(values))))
    if kind == "mean":
        return float(np.mean(values))
    if kind == "max":
        return float(np.max(values))
    if kind == "min":
        return float(np.min(values))
    if kind == "final":
        return float(values[-1])
    if kind == "integral":
        # integral = sum (t_{i+1} - t_i) (y_i + y_{i+1}) / 2
        return float(np.sum(np.diff(time) * (values[1:] + values[:-1]) / 2.0)) if values.size > 1 else 0.0
    raise ScenarioError(f"unknown metric kind '{kind}'", variable=kind)
