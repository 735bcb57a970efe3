"""A safe evaluator for track values written as expressions in the position (x, y).

A track key may be given as text such as ``where((x > 30) & (x < 35), 2e7, 4e7)``. The text is
parsed once into a Python syntax tree and every node is checked against a short allow-list:
numbers, the names ``x``, ``y`` (m) and ``pi``, arithmetic, comparisons, boolean operators and
calls of a fixed set of NumPy functions by name. Attributes, subscripts, lambdas,
comprehensions, keywords, strings and every other call are refused before anything runs; the
tree is then evaluated node by node with NumPy, never with ``eval``. Exponents, text length,
tree size, literal magnitudes and call arities are bounded so no expression can hang the
process or exhaust memory.
"""

from __future__ import annotations

import ast
import operator
from typing import Callable

import numpy as np

from vtcd.errors import ParameterError

MAX_CHARS = 2000        # longest expression text
MAX_NODES = 400         # largest syntax tree
MAX_DEPTH = 40          # deepest nesting
MAX_EXPONENT = 64.0     # largest |exponent| of a power
MAX_LITERAL = 1e300     # largest |number| written in the text

# name -> (numpy function, allowed argument counts)
FUNCTIONS: dict[str, tuple[Callable, tuple[int, ...]]] = {
    "where": (np.where, (3,)),
    "abs": (np.abs, (1,)),
    "sin": (np.sin, (1,)),
    "cos": (np.cos, (1,)),
    "exp": (np.exp, (1,)),
    "log": (np.log, (1,)),
    "sqrt": (np.sqrt, (1,)),
    "minimum": (np.minimum, (2,)),
    "maximum": (np.maximum, (2,)),
    "clip": (np.clip, (3,)),
}
VARIABLES = ("x", "y")
CONSTANTS = {"pi": np.pi}

_BINARY = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Mod: np.mod, ast.FloorDiv: np.floor_divide,
    ast.Pow: None,  # bounded, see _power
    ast.BitAnd: np.logical_and, ast.BitOr: np.logical_or,
}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos, ast.Not: np.logical_not,
          ast.Invert: np.logical_not}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater,
            ast.GtE: np.greater_equal, ast.Eq: np.equal, ast.NotEq: np.not_equal}
_BOOL = {ast.And: np.logical_and, ast.Or: np.logical_or}

_HINT = ("use numbers, x, y, pi, + - * / % // **, comparisons, & | and or not, and "
         + ", ".join(sorted(FUNCTIONS)))


class _Refused(Exception):
    """Raised while checking the tree; turned into one ParameterError by ``expression``."""


def expression(key: str, text: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A function f(x, y) from expression text, checked and compiled to a closure tree.

    Raises ParameterError naming ``key`` when the text is not a permitted expression.
    """
    if not isinstance(text, str):
        raise ParameterError(f"{key}: an expression must be text, got {type(text).__name__}")
    if len(text) > MAX_CHARS:
        raise ParameterError(f"{key}: expression is {len(text)} characters long; at most "
                             f"{MAX_CHARS} are allowed")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise ParameterError(
            f"{key} = {_short(text)} is neither a number, a file (.csv/.txt/.npy) nor an "
            "expression in x, y such as where((x > 30) & (x < 35), 2e7, 4e7)") from None
    try:
        nodes = sum(1 for _ in ast.walk(tree))
        if nodes > MAX_NODES:
            raise _Refused(f"has {nodes} syntax nodes, at most {MAX_NODES} are allowed")
        evaluate = _compile(tree.body, depth=0)
    except _Refused as exc:
        raise ParameterError(f"{key} = {_short(text)}: {exc}; {_HINT}") from None
    except RecursionError:
        raise ParameterError(f"{key} = {_short(text)}: nested too deeply") from None

    def field(x, y):
        env = {"x": np.asarray(x, dtype=float), "y": np.asarray(y, dtype=float)}
        with np.errstate(all="ignore"):
            try:
                value = evaluate(env)
            except _Refused as exc:
                raise ParameterError(f"{key} = {_short(text)}: {exc}") from None
        value = np.broadcast_to(np.asarray(value, dtype=float), np.broadcast(*env.values()).shape)
        if not np.all(np.isfinite(value)):
            bad = np.flatnonzero(~np.isfinite(value.ravel()))[0]
            raise ParameterError(f"{key} = {_short(text)} is not finite at x = "
                                 f"{np.broadcast_to(env['x'], value.shape).ravel()[bad]:.6g} m")
        return value

    field.__name__ = text
    field.expression = text
    return field


def _short(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:77] + "...")


def _compile(node: ast.AST, depth: int):
    """Check one node and return a function env -> value for it."""
    if depth > MAX_DEPTH:
        raise _Refused(f"is nested deeper than {MAX_DEPTH} levels")
    d = depth + 1
    if isinstance(node, ast.Constant):
        return _constant(node.value)
    if isinstance(node, ast.Name):
        return _name(node.id)
    if _is_logical(node):
        _require_conditions(node)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _compile(node.left, d), _compile(node.right, d)
        if isinstance(node.op, ast.Pow):
            return lambda env: _power(left(env), right(env))
        op = _BINARY[type(node.op)]
        return lambda env: op(left(env), right(env))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        operand, op = _compile(node.operand, d), _UNARY[type(node.op)]
        return lambda env: op(operand(env))
    if isinstance(node, ast.BoolOp) and type(node.op) in _BOOL:
        parts, op = [_compile(v, d) for v in node.values], _BOOL[type(node.op)]
        return lambda env: _fold(op, [p(env) for p in parts])
    if isinstance(node, ast.Compare) and all(type(o) in _COMPARE for o in node.ops):
        return _compare(node, d)
    if isinstance(node, ast.Call):
        return _call(node, d)
    raise _Refused(f"{_describe(node)} is not allowed")


_LOGICAL_BINARY = (ast.BitAnd, ast.BitOr)
_LOGICAL_UNARY = (ast.Not, ast.Invert)


def _is_logical(node: ast.AST) -> bool:
    return (isinstance(node, ast.BoolOp)
            or (isinstance(node, ast.BinOp) and isinstance(node.op, _LOGICAL_BINARY))
            or (isinstance(node, ast.UnaryOp) and isinstance(node.op, _LOGICAL_UNARY)))


def _require_conditions(node: ast.AST) -> None:
    """and, or, not, & and | combine conditions (comparisons); on numbers they would give 0 or
    1 where Python's `a and b or c` gives a or c."""
    operands = (node.values if isinstance(node, ast.BoolOp) else
                [node.left, node.right] if isinstance(node, ast.BinOp) else [node.operand])
    for operand in operands:
        if not (isinstance(operand, ast.Compare) or _is_logical(operand)):
            raise _Refused(f"'{_logical_symbol(node)}' combines conditions such as x > 30, not "
                           "numbers; for a value chosen by a condition write where(condition, "
                           "a, b)")


def _logical_symbol(node: ast.AST) -> str:
    op = type(node.op)
    return {ast.And: "and", ast.Or: "or", ast.BitAnd: "&", ast.BitOr: "|", ast.Not: "not",
            ast.Invert: "~"}[op]


def _constant(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Refused(f"the literal {value!r:.40} is not a number")
    if isinstance(value, int) and value.bit_length() > 1000:
        raise _Refused("a number in the text is too large")
    number = np.float64(value)  # NumPy arithmetic: 0/0 is NaN (refused below), not an exception
    if not np.isfinite(number) or abs(number) > MAX_LITERAL:
        raise _Refused(f"the number {value:.3g} is out of range (|n| <= {MAX_LITERAL:g})")
    return lambda env: number


def _name(name: str):
    if name in VARIABLES:
        return lambda env: env[name]
    if name in CONSTANTS:
        number = np.float64(CONSTANTS[name])
        return lambda env: number
    raise _Refused(f"the name {name!r} is unknown")


def _power(base, exponent):
    exp = np.asarray(exponent, dtype=float)
    if not np.all(np.isfinite(exp)) or np.any(np.abs(exp) > MAX_EXPONENT):
        raise _Refused(f"an exponent outside [-{MAX_EXPONENT:g}, {MAX_EXPONENT:g}]")
    return np.power(np.asarray(base, dtype=float), exp)


def _fold(op, values):
    out = values[0]
    for v in values[1:]:
        out = op(out, v)
    return out


def _compare(node: ast.Compare, depth: int):
    terms = [_compile(node.left, depth)] + [_compile(c, depth) for c in node.comparators]
    ops = [_COMPARE[type(o)] for o in node.ops]

    def evaluate(env):
        values = [t(env) for t in terms]
        return _fold(np.logical_and, [op(a, b) for op, a, b in zip(ops, values, values[1:])])

    return evaluate


def _call(node: ast.Call, depth: int):
    if not isinstance(node.func, ast.Name):
        raise _Refused(f"calling the result of {_describe(node.func)} is not allowed")
    if node.func.id not in FUNCTIONS:
        raise _Refused(f"calling {node.func.id!r} is not allowed")
    if node.keywords:
        raise _Refused(f"keyword arguments in {node.func.id}() are not allowed")
    if any(isinstance(a, ast.Starred) for a in node.args):
        raise _Refused(f"starred arguments in {node.func.id}() are not allowed")
    func, arities = FUNCTIONS[node.func.id]
    if len(node.args) not in arities:
        raise _Refused(f"{node.func.id}() takes {' or '.join(map(str, arities))} argument(s), "
                       f"got {len(node.args)}")
    args = [_compile(a, depth + 1) for a in node.args]
    return lambda env: func(*[a(env) for a in args])


def _describe(node: ast.AST) -> str:
    names = {ast.Attribute: "attribute access", ast.Subscript: "subscripting",
             ast.Lambda: "a lambda", ast.ListComp: "a comprehension",
             ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
             ast.GeneratorExp: "a generator expression", ast.NamedExpr: "assignment (:=)",
             ast.JoinedStr: "an f-string", ast.IfExp: "a conditional expression (use where)",
             ast.Starred: "unpacking", ast.Await: "await", ast.Yield: "yield"}
    for kind, text in names.items():
        if isinstance(node, kind):
            return text
    if isinstance(node, (ast.List, ast.Tuple, ast.Set, ast.Dict)):
        return "a container literal"
    if isinstance(node, ast.BinOp):
        return f"the operator {type(node.op).__name__}"
    return type(node).__name__
