"""Curves given as one formula per coordinate, parsed by a grammar and never executed.

A user writes a curve as text, one formula per coordinate (a scenario YAML file, a ROS
message): ``["2*cos(s)", "1.2*sin(s)"]``. The text is read by the tokenizer and the
recursive-descent parser of this module into an expression tree the library builds itself;
nothing in it is ever handed to ``eval``, ``exec``, ``compile``, ``ast`` or a symbolic
package. The tree is differentiated symbolically, evaluated with numpy (vectorized over
``s``) and encoded into a flat numeric tape that one compiled interpreter evaluates for
every formula (:func:`eval_tape`).

Grammar (EBNF)
--------------
::

    formula  = sum ;
    sum      = product , { ( "+" | "-" ) , product } ;          (* left-associative *)
    product  = unary , { ( "*" | "/" ) , unary } ;              (* left-associative *)
    unary    = ( "-" | "+" ) , unary | power ;
    power    = atom , [ ( "^" | "**" ) , unary ] ;              (* right-associative *)
    atom     = number | name | call | "(" , sum , ")" ;
    call     = function , "(" , sum , { "," , sum } , ")" ;
    function = "sin" | "cos" | "tan" | "exp" | "log" | "sqrt" | "abs" | "sinh" | "cosh"
             | "tanh" | "atan2" | "hypot" | "min" | "max" | "pow" ;
    name     = "s" | "t" | "pi" | "e" | parameter ;             (* parameter: a key of params *)
    number   = ( digits , [ "." , [ digits ] ] | "." , digits ) ,
               [ ( "e" | "E" ) , [ "+" | "-" ] , digits ] ;
    digits   = digit , { digit } ;                              (* ASCII 0-9 only *)

So ``-s^2`` is ``-(s^2)`` and ``2^-1`` is ``0.5``, as in mathematics; ``s^2^3`` is
``s^(2^3)``. Whitespace (space, tab, newline) separates tokens. ``atan2(y, x)``, ``hypot``,
``min``, ``max`` and ``pow`` take two arguments, the others one (checked). ``s`` is the curve
parameter and ``t`` the time in seconds; a formula that uses ``t`` makes the curve
time-varying. The interval ends may be formulas of constants only (``"2*pi"``).

Refused, with a :class:`FormulaError` naming the coordinate and the column and drawing a caret
under it: any character outside ASCII letters, digits, ``_``, whitespace and ``+ - * / ^ ( )
, .`` (so attributes ``s.real``, subscripts ``s[0]``, strings, ``;``, ``=``, ``@``, ``:``,
lambdas, comprehensions and every non-ASCII lookalike letter, digit or space); any name that is
not a variable, constant, parameter or function (``os``, ``__import__``, ``lambda``, ``if``);
a function without its call or with the wrong number of arguments; unbalanced parentheses;
empty formulas; numbers that overflow (``1e999``) and constant subexpressions that are not
finite (``log(0)``, ``1/0``).

Limits: :data:`MAX_LENGTH` characters per formula (checked before anything else, so a 1 MB
string costs nothing) and :data:`MAX_DEPTH` levels of nesting (parentheses, function calls,
unary signs and exponents; the parentheses are counted by the tokenizer, in a loop, so
100 000 nested parentheses are refused at the 65th). Every later stage (simplification,
differentiation, evaluation, encoding, printing) walks the tree in a loop over its
topological order, never by recursion, so long sums (``s + s + ... + s``) are safe.

Simplification
--------------
Every node is built through one :class:`_Builder` per curve, which applies local rules and
shares structurally equal nodes (hash-consing), so a subexpression such as ``sin(2*s)`` is
one node wherever it appears, in every coordinate and derivative. The rules:

- constant folding: an operation on constants is replaced by its value (numpy float64
  semantics, the same as the evaluation);
- ``x + 0 = 0 + x = x``, ``x - 0 = x``, ``0 - x = -x``, ``x - x = 0``, ``x + x = 2*x``,
  ``x + (-y) = x - y``, ``x - (-y) = x + y``, ``x + (-c)*y = x - c*y``, ``x - (-c)*y = x +
  c*y`` (for a constant ``c > 0``);
- ``0*x = 0``, ``1*x = x``, ``(-1)*x = -x``, constants moved to the left, ``c1*(c2*x) =
  (c1 c2)*x``, ``(-x)*y = -(x*y)``; ``0/x = 0``, ``x/1 = x``, ``(-x)/y = -(x/y)``;
- ``-(-x) = x``, ``-(c*x) = (-c)*x``, ``-(x - y) = y - x``;
- ``x^1 = x``, ``x^0 = 1``, ``1^x = 1``.

They treat every subexpression as finite: ``0*log(s)`` becomes ``0`` even at ``s = 0``.

Derivatives
-----------
Exact, by the chain rule on the tree: ``d^k r/ds^k`` for k = 1, 2, 3, ``dr/dt`` and
``d2r/(ds dt)``. Two internal functions, absent from the grammar, appear in derivative
trees: ``sign(x)`` (-1, 0 or 1) with ``d|x| = sign(x) dx``, and ``ifle(a, b, x, y)`` (``x``
if ``a <= b`` else ``y``) with ``d min(a, b) = ifle(a, b, da, db)`` and ``d max(a, b) =
ifle(b, a, da, db)``. These are the one-sided derivatives away from the non-smooth points
``x = 0`` of ``abs`` and ``a = b`` of ``min``/``max``; there ``abs`` gives the derivative 0
and ``min``/``max`` the derivative of the first argument. Curves with these functions report
``smooth = False``.

Tape
----
:class:`Tape` holds every tree of a curve (``dim`` coordinates times the six kinds
:data:`KINDS`) as one register program with shared subexpressions. Slot ``i`` of a float64
work array holds the value of instruction ``i``:

- ``consts`` (float64, shape (n_consts,)): slots ``0 .. n_consts - 1`` hold these constants
  (``consts[0]`` is always 0.0); slot ``n_consts`` holds ``s`` and slot ``n_consts + 1``
  holds ``t``;
- ``ops`` (int64, shape (n_slots,)): the opcode of each slot (:data:`OPCODES`; the first
  ``n_consts + 2`` are ``CONST``, ``S``, ``T``);
- ``args`` (int64, shape (n_slots, 4)): the operand slots of each instruction, all earlier
  than it (unused operands are 0);
- ``need`` (int64, shape (n_slots,)): bit ``k`` is set when kind ``k`` needs the slot, so a
  call asking for fewer kinds skips the rest;
- ``outputs`` (int64, shape (6, dim)): the slot holding kind ``k`` of coordinate ``j``.

:func:`eval_tape` runs it for one ``s`` without allocating; one compiled function serves
every formula.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numba import njit

from .._validation import check_interval, expected
from ._parametric import Parametric

__all__ = [
    "ALL_KINDS",
    "KINDS",
    "MAX_DEPTH",
    "MAX_LENGTH",
    "OPCODES",
    "CurveFormulas",
    "Expression",
    "FormulaError",
    "Node",
    "Tape",
    "eval_tape",
    "eval_tape_batch",
    "kinds_mask",
    "parse_constant",
    "parse_formula",
]

#: Longest formula accepted, in characters.
MAX_LENGTH = 2000

#: Deepest nesting accepted (parentheses, calls, unary signs, exponents).
MAX_DEPTH = 64

#: The six kinds of tree a curve has, in the order of :attr:`Tape.outputs`.
KINDS = ("r", "dr/ds", "d2r/ds2", "d3r/ds3", "dr/dt", "d2r/dsdt")

#: Bit mask of every kind.
ALL_KINDS = 0b111111

# Functions of the grammar and their number of arguments.
_FUNCTIONS = {
    "sin": 1, "cos": 1, "tan": 1, "exp": 1, "log": 1, "sqrt": 1, "abs": 1, "sinh": 1,
    "cosh": 1, "tanh": 1, "atan2": 2, "hypot": 2, "min": 2, "max": 2, "pow": 2,
}
_CONSTANTS = {"pi": math.pi, "e": math.e}
_VARIABLES = ("s", "t")
_RESERVED = frozenset(_FUNCTIONS) | frozenset(_CONSTANTS) | frozenset(_VARIABLES)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: Opcode of each operation of the tape.
OPCODES = MappingProxyType({
    "const": 0, "s": 1, "t": 2, "add": 3, "sub": 4, "mul": 5, "div": 6, "neg": 7, "pow": 8,
    "sin": 9, "cos": 10, "tan": 11, "exp": 12, "log": 13, "sqrt": 14, "abs": 15, "sinh": 16,
    "cosh": 17, "tanh": 18, "atan2": 19, "hypot": 20, "min": 21, "max": 22, "sign": 23,
    "ifle": 24,
})
_ARITY = {**_FUNCTIONS, "add": 2, "sub": 2, "mul": 2, "div": 2, "neg": 1, "sign": 1,
          "ifle": 4}
_NONSMOOTH = frozenset({"abs", "min", "max", "sign", "ifle"})


def kinds_mask(order: int, time: bool = False) -> int:
    """Bit mask of the kinds ``r .. d^order r/ds^order``, plus ``dr/dt`` and ``d2r/dsdt``.

    Parameters
    ----------
    order : int
        Highest derivative in ``s`` (0 to 3).
    time : bool
        Whether to add the two time derivatives (kinds 4 and 5).

    Returns
    -------
    int
        The ``kinds`` argument of :func:`eval_tape`.
    """
    if order not in (0, 1, 2, 3):
        raise expected("order", "be 0, 1, 2 or 3", order)
    return (1 << (order + 1)) - 1 | (0b110000 if time else 0)


# ---------------------------------------------------------------------------- errors
class FormulaError(ValueError):
    """A formula the grammar refuses, with where and why.

    Parameters
    ----------
    label : str
        What the formula is, as the user named it: ``"coords[1]"``, ``"interval[1]"``.
    formula : str
        The text (only a window around the column is kept in the message).
    column : int
        1-based column of the offending character.
    reason : str
        What is wrong there.
    coordinate : int or None
        Index of the coordinate, None for a formula that is not a coordinate.
    """

    def __init__(self, label: str, formula: str, column: int, reason: str,
                 coordinate: int | None = None) -> None:
        self.label = label
        self.formula = formula
        self.column = int(column)
        self.reason = reason
        self.coordinate = coordinate
        # A window of at most 60 characters around the column, newlines shown as spaces.
        lo = max(0, self.column - 1 - 30)
        hi = min(len(formula), lo + 60)
        snippet = formula[lo:hi].replace("\n", " ").replace("\r", " ").replace("\t", " ")
        prefix = "..." if lo > 0 else ""
        caret = " " * (len(prefix) + self.column - 1 - lo) + "^"
        super().__init__(f"{label}: {reason} at column {self.column}\n    {prefix}{snippet}"
                         f"\n    {caret}")

    def __reduce__(self) -> tuple:
        # Rebuilt from its parts (the default would pass the message as the only argument).
        return (type(self), (self.label, self.formula, self.column, self.reason,
                             self.coordinate))


# ---------------------------------------------------------------------------- tree
@dataclass(frozen=True, eq=False, repr=False)
class Node:
    """One node of an expression tree (shared between trees: compare with ``is``).

    Parameters
    ----------
    op : str
        ``"const"``, ``"s"``, ``"t"``, an operator (``add sub mul div neg pow``), a function of
        the grammar, or an internal one (``sign``, ``ifle``).
    args : tuple of Node
        Operands.
    value : float
        The value of a ``const`` node (0.0 otherwise).
    deps : int
        Bit 0 set when the node depends on ``s``, bit 1 when on ``t``.
    """

    op: str
    args: tuple[Node, ...] = ()
    value: float = 0.0
    deps: int = 0

    def __str__(self) -> str:
        return _render(self, _RENDER_LIMIT)

    def __repr__(self) -> str:
        return f"Node({_render(self, 80)!r})"


def _topological(roots: Iterable[Node]) -> list[Node]:
    """Every node reachable from ``roots`` once, each after its operands (no recursion)."""
    order: list[Node] = []
    seen: set[int] = set()
    for root in roots:
        if id(root) in seen:
            continue
        stack: list[tuple[Node, int]] = [(root, 0)]
        while stack:
            node, i = stack.pop()
            if i < len(node.args):
                stack.append((node, i + 1))
                child = node.args[i]
                if id(child) not in seen:
                    stack.append((child, 0))
            elif id(node) not in seen:
                seen.add(id(node))
                order.append(node)
    return order


_PREC = {"add": 1, "sub": 1, "mul": 2, "div": 2, "neg": 3, "pow": 4}
_SYMBOL = {"add": " + ", "sub": " - ", "mul": "*", "div": "/", "pow": "^"}


#: Longest text of a rendered tree: a third derivative of a long product written out without
#: its shared subexpressions can grow as a high power of the formula's length.
_RENDER_LIMIT = 20_000


def _render(root: Node, limit: int) -> str:
    """Infix text of a tree, parenthesized as the grammar needs (no recursion).

    Text longer than ``limit`` characters is cut there and ends with ``...``.
    """
    text: dict[int, tuple[str, int]] = {}
    for n in _topological([root]):
        _render_node(n, text)
        s, p = text[id(n)]
        if len(s) > limit:
            text[id(n)] = (s[:limit] + "...", 9)
    return text[id(root)][0]


def _render_node(n: Node, text: dict[int, tuple[str, int]]) -> None:
    """Add the text of ``n`` (and its rank for parentheses) given its operands' texts."""
    if n.op == "const":
        text[id(n)] = (repr(n.value), 9 if n.value >= 0 else 3)
    elif n.op in _VARIABLES:
        text[id(n)] = (n.op, 9)
    elif n.op == "neg":
        a, pa = text[id(n.args[0])]
        text[id(n)] = ("-" + (a if pa > 3 else f"({a})"), 3)
    elif n.op in _SYMBOL:
        p = _PREC[n.op]
        (a, pa), (b, pb) = text[id(n.args[0])], text[id(n.args[1])]
        if n.op == "pow":  # right-associative: the base needs parentheses at equal rank
            a = a if pa > p else f"({a})"
            b = b if pb >= 3 else f"({b})"
        else:
            a = a if pa >= p else f"({a})"
            b = b if pb > p else f"({b})"
        text[id(n)] = (a + _SYMBOL[n.op] + b, p)
    else:
        text[id(n)] = (f"{n.op}({', '.join(text[id(a)][0] for a in n.args)})", 9)


def _np_min(a: Any, b: Any) -> Any:
    return np.where(a <= b, a, b)


def _np_max(a: Any, b: Any) -> Any:
    return np.where(a >= b, a, b)


def _np_ifle(a: Any, b: Any, x: Any, y: Any) -> Any:
    return np.where(a <= b, x, y)


# The numpy form of every operation, shared by constant folding and the numpy path.
_NUMPY: dict[str, Callable[..., Any]] = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
    "neg": np.negative, "pow": np.power, "sin": np.sin, "cos": np.cos, "tan": np.tan,
    "exp": np.exp, "log": np.log, "sqrt": np.sqrt, "abs": np.abs, "sinh": np.sinh,
    "cosh": np.cosh, "tanh": np.tanh, "atan2": np.arctan2, "hypot": np.hypot, "min": _np_min,
    "max": _np_max, "sign": np.sign, "ifle": _np_ifle,
}


class _Builder:
    """Makes nodes, applying the simplification rules and sharing equal nodes.

    One builder serves all the trees of one curve, so a structurally equal subexpression is
    one object (``is``) across coordinates and derivatives.
    """

    def __init__(self) -> None:
        self._table: dict[tuple, Node] = {}

    def _intern(self, op: str, args: tuple[Node, ...] = (), value: float = 0.0) -> Node:
        # float.hex keeps -0.0 apart from 0.0 and makes NaN a usable key.
        key = (op, float(value).hex(), tuple(id(a) for a in args))
        node = self._table.get(key)
        if node is None:
            deps = {"s": 1, "t": 2}.get(op, 0)
            for a in args:
                deps |= a.deps
            node = Node(op, args, float(value), deps)
            self._table[key] = node
        return node

    def const(self, value: float) -> Node:
        return self._intern("const", value=value)

    def var(self, name: str) -> Node:
        return self._intern(name)

    def make(self, op: str, *args: Node) -> Node:
        """The node ``op(*args)``, simplified."""
        if all(a.op == "const" for a in args):
            with np.errstate(all="ignore"):
                return self.const(float(_NUMPY[op](*(np.float64(a.value) for a in args))))
        rule = _RULES.get(op)
        if rule is not None:
            out = rule(self, *args)
            if out is not None:
                return out
        return self._intern(op, args)

    # -------------------------------------------------------------- differentiation
    def derivative(self, roots: Sequence[Node], var: str) -> list[Node]:
        """``d root / d var`` for every root, by the chain rule over the topological order."""
        bit = 1 if var == "s" else 2
        zero, one = self.const(0.0), self.const(1.0)
        d: dict[int, Node] = {}
        m = self.make
        for n in _topological(roots):
            if not n.deps & bit:
                d[id(n)] = zero
                continue
            if n.op == var:
                d[id(n)] = one
                continue
            a = n.args
            da = [d[id(x)] for x in a]
            op = n.op
            if op == "add":
                out = m("add", da[0], da[1])
            elif op == "sub":
                out = m("sub", da[0], da[1])
            elif op == "neg":
                out = m("neg", da[0])
            elif op == "mul":
                out = m("add", m("mul", da[0], a[1]), m("mul", a[0], da[1]))
            elif op == "div":  # a'/b - a b'/b^2
                out = m("sub", m("div", da[0], a[1]),
                        m("div", m("mul", a[0], da[1]), m("pow", a[1], self.const(2.0))))
            elif op in ("pow",):
                out = self._d_pow(n, a[0], a[1], da[0], da[1], bit)
            elif op == "sin":
                out = m("mul", m("cos", a[0]), da[0])
            elif op == "cos":
                out = m("neg", m("mul", m("sin", a[0]), da[0]))
            elif op == "tan":  # (1 + tan^2) a'
                out = m("mul", m("add", one, m("pow", n, self.const(2.0))), da[0])
            elif op == "exp":
                out = m("mul", n, da[0])
            elif op == "log":
                out = m("div", da[0], a[0])
            elif op == "sqrt":
                out = m("div", da[0], m("mul", self.const(2.0), n))
            elif op == "abs":
                out = m("mul", m("sign", a[0]), da[0])
            elif op == "sinh":
                out = m("mul", m("cosh", a[0]), da[0])
            elif op == "cosh":
                out = m("mul", m("sinh", a[0]), da[0])
            elif op == "tanh":  # (1 - tanh^2) a'
                out = m("mul", m("sub", one, m("pow", n, self.const(2.0))), da[0])
            elif op == "atan2":  # (x y' - y x') / (x^2 + y^2), for atan2(y, x)
                y, x = a
                two = self.const(2.0)
                out = m("div", m("sub", m("mul", x, da[0]), m("mul", y, da[1])),
                        m("add", m("pow", x, two), m("pow", y, two)))
            elif op == "hypot":  # (a a' + b b') / hypot(a, b)
                out = m("div", m("add", m("mul", a[0], da[0]), m("mul", a[1], da[1])), n)
            elif op == "min":
                out = m("ifle", a[0], a[1], da[0], da[1])
            elif op == "max":
                out = m("ifle", a[1], a[0], da[0], da[1])
            elif op == "sign":
                out = zero
            elif op == "ifle":  # the comparison is locally constant away from a = b
                out = m("ifle", a[0], a[1], da[2], da[3])
            else:  # pragma: no cover - every operation of _ARITY is handled above
                raise AssertionError(f"no derivative for {op!r}")
            d[id(n)] = out
        return [d[id(r)] for r in roots]

    def _d_pow(self, n: Node, a: Node, b: Node, da: Node, db: Node, bit: int) -> Node:
        m = self.make
        if not b.deps & bit:  # b a^(b-1) a'
            return m("mul", m("mul", b, m("pow", a, m("sub", b, self.const(1.0)))), da)
        if not a.deps & bit:  # a^b log(a) b'
            return m("mul", m("mul", n, m("log", a)), db)
        # a^b (b' log a + b a'/a)
        return m("mul", n, m("add", m("mul", db, m("log", a)), m("div", m("mul", b, da), a)))


def _is(n: Node, v: float) -> bool:
    return n.op == "const" and n.value == v


def _rule_add(b: _Builder, x: Node, y: Node) -> Node | None:
    if _is(x, 0.0):
        return y
    if _is(y, 0.0):
        return x
    if x is y:
        return b.make("mul", b.const(2.0), x)
    if y.op == "neg":
        return b.make("sub", x, y.args[0])
    if x.op == "neg":
        return b.make("sub", y, x.args[0])
    if _negative_multiple(y):  # x + (-c)*z = x - c*z
        return b.make("sub", x, b.make("mul", b.const(-y.args[0].value), y.args[1]))
    return None


def _negative_multiple(n: Node) -> bool:
    return n.op == "mul" and n.args[0].op == "const" and n.args[0].value < 0


def _rule_sub(b: _Builder, x: Node, y: Node) -> Node | None:
    if _is(y, 0.0):
        return x
    if _is(x, 0.0):
        return b.make("neg", y)
    if x is y:
        return b.const(0.0)
    if y.op == "neg":
        return b.make("add", x, y.args[0])
    if _negative_multiple(y):  # x - (-c)*z = x + c*z
        return b.make("add", x, b.make("mul", b.const(-y.args[0].value), y.args[1]))
    return None


def _rule_mul(b: _Builder, x: Node, y: Node) -> Node | None:
    if _is(x, 0.0) or _is(y, 0.0):
        return b.const(0.0)
    if y.op == "const":  # constants to the left
        x, y = y, x
    if x.op == "const":
        if x.value == 1.0:
            return y
        if x.value == -1.0:
            return b.make("neg", y)
        if y.op == "mul" and y.args[0].op == "const":
            return b.make("mul", b.make("mul", x, y.args[0]), y.args[1])
        if y.op == "neg":
            return b.make("mul", b.const(-x.value), y.args[0])
        return b._intern("mul", (x, y))
    if x.op == "neg":
        return b.make("neg", b.make("mul", x.args[0], y))
    if y.op == "neg":
        return b.make("neg", b.make("mul", x, y.args[0]))
    return None


def _rule_div(b: _Builder, x: Node, y: Node) -> Node | None:
    if _is(x, 0.0):
        return b.const(0.0)
    if _is(y, 1.0):
        return x
    if _is(y, -1.0):
        return b.make("neg", x)
    if x.op == "neg":
        return b.make("neg", b.make("div", x.args[0], y))
    return None


def _rule_neg(b: _Builder, x: Node) -> Node | None:
    if x.op == "neg":
        return x.args[0]
    if x.op == "mul" and x.args[0].op == "const":
        return b.make("mul", b.const(-x.args[0].value), x.args[1])
    if x.op == "sub":
        return b.make("sub", x.args[1], x.args[0])
    return None


def _rule_pow(b: _Builder, x: Node, y: Node) -> Node | None:
    if _is(y, 1.0):
        return x
    if _is(y, 0.0) or _is(x, 1.0):
        return b.const(1.0)
    return None


def _rule_ifle(b: _Builder, p: Node, q: Node, x: Node, y: Node) -> Node | None:
    return x if x is y else None


_RULES: dict[str, Callable[..., Node | None]] = {
    "add": _rule_add, "sub": _rule_sub, "mul": _rule_mul, "div": _rule_div, "neg": _rule_neg,
    "pow": _rule_pow, "ifle": _rule_ifle,
}


# ---------------------------------------------------------------------------- parser
_SPACE = frozenset(" \t\n\r")
_DIGITS = frozenset("0123456789")
_LETTERS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_")
_HINTS = {
    ".": "attribute access is not part of the grammar", "[": "subscripts are not allowed",
    "]": "subscripts are not allowed", "=": "assignments and comparisons are not allowed",
    ";": "statements are not allowed", "'": "strings are not allowed",
    '"': "strings are not allowed", ":": "':' is not part of the grammar",
    "@": "'@' is not an operator of the grammar", "{": "braces are not allowed",
    "}": "braces are not allowed",
}


@dataclass(frozen=True)
class _Token:
    kind: str  # "num", "name", "op", "(", ")", ",", "end"
    text: str
    col: int  # 1-based
    value: float = 0.0


def _fail(ctx: _Context, col: int, reason: str) -> FormulaError:
    return FormulaError(ctx.label, ctx.text, col, reason, ctx.coordinate)


@dataclass
class _Context:
    text: str
    label: str
    coordinate: int | None
    params: Mapping[str, float]
    variables: tuple[str, ...]
    builder: _Builder
    tokens: list[_Token] = field(default_factory=list)
    pos: int = 0
    depth: int = 0


def _tokenize(ctx: _Context) -> list[_Token]:
    """Split the formula into tokens, checking characters, numbers and parentheses."""
    text = ctx.text
    n = len(text)
    tokens: list[_Token] = []
    opened: list[int] = []  # columns of the open parentheses, at most MAX_DEPTH
    i = 0
    while i < n:
        c = text[i]
        col = i + 1
        if c in _SPACE:
            i += 1
        elif c in _DIGITS or (c == "." and i + 1 < n and text[i + 1] in _DIGITS):
            j = i
            while j < n and text[j] in _DIGITS:
                j += 1
            if j < n and text[j] == ".":
                j += 1
                while j < n and text[j] in _DIGITS:
                    j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k >= n or text[k] not in _DIGITS:
                    raise _fail(ctx, k + 1, "malformed number: the exponent needs digits")
                while k < n and text[k] in _DIGITS:
                    k += 1
                j = k
            word = text[i:j]
            value = float(word)  # ASCII digits, '.', 'e' and a sign only: always parses
            if not math.isfinite(value):
                raise _fail(ctx, col, f"number {word} is not finite (overflow)")
            tokens.append(_Token("num", word, col, value))
            i = j
        elif c in _LETTERS:
            j = i + 1
            while j < n and (text[j] in _LETTERS or text[j] in _DIGITS):
                j += 1
            word = text[i:j]
            if not (word in _RESERVED or word in ctx.params):
                raise _fail(ctx, col, f"unknown name {word!r}")
            tokens.append(_Token("name", word, col))
            i = j
        elif c == "*":
            if i + 1 < n and text[i + 1] == "*":
                tokens.append(_Token("op", "^", col))
                i += 2
            else:
                tokens.append(_Token("op", "*", col))
                i += 1
        elif c in "+-/^":
            tokens.append(_Token("op", c, col))
            i += 1
        elif c == "(":
            opened.append(col)
            if len(opened) > MAX_DEPTH:
                raise _fail(ctx, col, f"parentheses nest deeper than {MAX_DEPTH} levels")
            tokens.append(_Token("(", c, col))
            i += 1
        elif c == ")":
            if not opened:
                raise _fail(ctx, col, "unbalanced ')': no '(' to close")
            opened.pop()
            tokens.append(_Token(")", c, col))
            i += 1
        elif c == ",":
            tokens.append(_Token(",", c, col))
            i += 1
        elif ord(c) > 127:
            raise _fail(ctx, col, f"character U+{ord(c):04X} is not allowed (the grammar is "
                                  "ASCII only)")
        else:
            hint = _HINTS.get(c, "it is not part of the grammar")
            raise _fail(ctx, col, f"unexpected character {c!r}: {hint}")
    if opened:
        raise _fail(ctx, opened[-1], "unclosed '('")
    tokens.append(_Token("end", "", n + 1))
    return tokens


def _describe(tok: _Token) -> str:
    if tok.kind == "end":
        return "the end of the formula"
    if tok.kind == "num":
        return f"number {tok.text}"
    if tok.kind == "name":
        return f"name {tok.text!r}"
    return repr(tok.text)


class _Parser:
    """Recursive descent over the tokens, one method per rule of the grammar."""

    def __init__(self, ctx: _Context) -> None:
        self.ctx = ctx
        self.toks = ctx.tokens
        self.pos = 0
        self.depth = 0
        self.b = ctx.builder

    def peek(self) -> _Token:
        return self.toks[self.pos]

    def take(self) -> _Token:
        tok = self.toks[self.pos]
        self.pos += 1
        return tok

    def enter(self, col: int) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise _fail(self.ctx, col, f"formula nests deeper than {MAX_DEPTH} levels")

    def make(self, col: int, op: str, *args: Node) -> Node:
        node = self.b.make(op, *args)
        if node.op == "const" and not math.isfinite(node.value):
            raise _fail(self.ctx, col, f"this constant evaluates to {node.value} (not finite)")
        return node

    def formula(self) -> Node:
        if self.peek().kind == "end":
            raise _fail(self.ctx, 1, "empty formula")
        node = self.sum()
        tok = self.peek()
        if tok.kind != "end":
            hint = " (missing operator?)" if tok.kind in ("num", "name", "(") else ""
            raise _fail(self.ctx, tok.col, f"unexpected {_describe(tok)}{hint}")
        return node

    def sum(self) -> Node:
        node = self.product()
        while self.peek().kind == "op" and self.peek().text in "+-":
            tok = self.take()
            rhs = self.product()
            node = self.make(tok.col, "add" if tok.text == "+" else "sub", node, rhs)
        return node

    def product(self) -> Node:
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in "*/":
            tok = self.take()
            rhs = self.unary()
            node = self.make(tok.col, "mul" if tok.text == "*" else "div", node, rhs)
        return node

    def unary(self) -> Node:
        tok = self.peek()
        if tok.kind == "op" and tok.text in "+-":
            self.take()
            self.enter(tok.col)
            operand = self.unary()
            self.depth -= 1
            return operand if tok.text == "+" else self.make(tok.col, "neg", operand)
        return self.power()

    def power(self) -> Node:
        base = self.atom()
        tok = self.peek()
        if tok.kind == "op" and tok.text == "^":
            self.take()
            self.enter(tok.col)
            exponent = self.unary()
            self.depth -= 1
            return self.make(tok.col, "pow", base, exponent)
        return base

    def atom(self) -> Node:
        tok = self.take()
        ctx = self.ctx
        if tok.kind == "num":
            return self.b.const(tok.value)
        if tok.kind == "(":
            self.enter(tok.col)
            if self.peek().kind == ")":
                raise _fail(ctx, self.peek().col, "empty parentheses")
            node = self.sum()
            self.expect_close(tok)
            self.depth -= 1
            return node
        if tok.kind == "name":
            name = tok.text
            if self.peek().kind == "(":
                return self.call(tok)
            if name in _FUNCTIONS:
                raise _fail(ctx, tok.col, f"function {name!r} must be called, e.g. {name}(s)")
            if name in ctx.variables:
                return self.b.var(name)
            if name in _VARIABLES:
                raise _fail(ctx, tok.col, f"{name!r} is not allowed here (constants only)")
            if name in _CONSTANTS:
                return self.b.const(_CONSTANTS[name])
            return self.b.const(ctx.params[name])  # the tokenizer let known names only
        if tok.kind == "end":
            raise _fail(ctx, tok.col, "the formula ends where an operand is expected")
        raise _fail(ctx, tok.col, f"expected an operand, got {_describe(tok)}")

    def expect_close(self, opening: _Token) -> None:
        tok = self.take()
        if tok.kind != ")":
            raise _fail(self.ctx, tok.col, f"expected ')' to close the '(' at column "
                                           f"{opening.col}, got {_describe(tok)}")

    def call(self, name_tok: _Token) -> Node:
        name = name_tok.text
        if name not in _FUNCTIONS:
            raise _fail(self.ctx, name_tok.col, f"unknown function {name!r}")
        opening = self.take()
        self.enter(opening.col)
        args: list[Node] = []
        if self.peek().kind != ")":
            args.append(self.sum())
            while self.peek().kind == ",":
                self.take()
                args.append(self.sum())
        self.expect_close(opening)
        self.depth -= 1
        want = _FUNCTIONS[name]
        if len(args) != want:
            plural = "argument" if want == 1 else "arguments"
            raise _fail(self.ctx, name_tok.col,
                        f"{name} takes {want} {plural}, got {len(args)}")
        return self.make(name_tok.col, name, *args)


def _check_params(params: Mapping[str, Any] | None) -> dict[str, float]:
    """Check the named constants: identifiers, not reserved, finite real numbers."""
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise TypeError(f"Expected `params` to be a mapping of names to numbers, got "
                        f"{type(params).__name__}")
    out: dict[str, float] = {}
    for key, value in params.items():
        if not isinstance(key, str) or not _IDENTIFIER.match(key):
            raise expected("params", "have identifier keys (ASCII letters, digits, _)",
                           repr(key))
        if key in _RESERVED:
            raise expected("params", "not redefine a variable, constant or function",
                           repr(key))
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                             np.floating)):
            raise expected(f"params[{key!r}]", "be a real number", type(value).__name__)
        v = float(value)
        if not math.isfinite(v):
            raise expected(f"params[{key!r}]", "be finite", v)
        out[key] = v
    return out


def _parse(text: Any, params: Mapping[str, float], variables: tuple[str, ...], label: str,
           coordinate: int | None, builder: _Builder) -> Node:
    if isinstance(text, bool):
        raise TypeError(f"Expected `{label}` to be a formula string or a number, got bool")
    if isinstance(text, (int, float, np.integer, np.floating)):
        text = repr(float(text))
        if not math.isfinite(float(text)):
            raise FormulaError(label, text, 1, "the number is not finite", coordinate)
    if not isinstance(text, str):
        raise TypeError(f"Expected `{label}` to be a formula string or a number, got "
                        f"{type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise FormulaError(label, text, MAX_LENGTH + 1,
                           f"formula of {len(text)} characters is longer than the limit of "
                           f"{MAX_LENGTH}", coordinate)
    ctx = _Context(text, label, coordinate, params, variables, builder)
    ctx.tokens = _tokenize(ctx)
    return _Parser(ctx).formula()


def parse_formula(text: str, params: Mapping[str, float] | None = None, *,
                  label: str = "formula") -> Node:
    """Parse one formula in ``s`` and ``t`` into a simplified expression tree.

    Parameters
    ----------
    text : str
        The formula (grammar in the module docstring), at most :data:`MAX_LENGTH` characters.
    params : Mapping[str, float], optional
        Named constants the formula may use.
    label : str
        Name of the formula in error messages.

    Returns
    -------
    Node
        The root of the tree.

    Raises
    ------
    FormulaError
        For text the grammar refuses (the message gives the column).
    """
    return _parse(text, _check_params(params), _VARIABLES, label, None, _Builder())


def parse_constant(text: str | float, params: Mapping[str, float] | None = None, *,
                   label: str = "value") -> float:
    """The value of a formula of constants only, such as ``"2*pi"``.

    Parameters
    ----------
    text : str or float
        The formula, or a number (returned as a float after a finiteness check).
    params : Mapping[str, float], optional
        Named constants the formula may use.
    label : str
        Name of the value in error messages.

    Returns
    -------
    float
        The value, finite.

    Raises
    ------
    FormulaError
        For text the grammar refuses, or one that uses ``s`` or ``t``.
    """
    node = _parse(text, _check_params(params), (), label, None, _Builder())
    return node.value  # no variables: the builder folds it into one constant


# ---------------------------------------------------------------------------- tape
@dataclass(frozen=True)
class Tape:
    """The trees of a curve as one register program for :func:`eval_tape`.

    The arrays are read-only; the module docstring gives their layout.

    Parameters
    ----------
    ops : numpy.ndarray of int64, shape (n_slots,)
        Opcode of each slot (:data:`OPCODES`).
    args : numpy.ndarray of int64, shape (n_slots, 4)
        Operand slots of each instruction.
    need : numpy.ndarray of int64, shape (n_slots,)
        Bit ``k`` set where kind ``k`` (:data:`KINDS`) needs the slot.
    consts : numpy.ndarray of float64, shape (n_consts,)
        Values of the first ``n_consts`` slots (``consts[0] = 0.0``).
    outputs : numpy.ndarray of int64, shape (6, dim)
        Slot of kind ``k`` of coordinate ``j``.
    """

    ops: np.ndarray
    args: np.ndarray
    need: np.ndarray
    consts: np.ndarray
    outputs: np.ndarray

    @property
    def n_slots(self) -> int:
        """Length of the work array :func:`eval_tape` needs."""
        return int(self.ops.shape[0])

    @property
    def dim(self) -> int:
        """Number of coordinates."""
        return int(self.outputs.shape[1])

    @classmethod
    def from_trees(cls, trees: Sequence[Sequence[Node]]) -> Tape:
        """Encode trees, shape (6, dim), sharing equal subexpressions.

        Parameters
        ----------
        trees : sequence of sequences of Node, shape (6, dim)
            Tree of kind ``k`` (:data:`KINDS`) of coordinate ``j`` at ``trees[k][j]``.

        Returns
        -------
        Tape
            The program.
        """
        roots = [n for row in trees for n in row]
        order = _topological(roots)
        const_nodes = [n for n in order if n.op == "const"]
        consts: list[float] = [0.0]
        const_slot: dict[str, int] = {(0.0).hex(): 0}
        slot: dict[int, int] = {}
        for n in const_nodes:
            key = n.value.hex()
            if key not in const_slot:
                const_slot[key] = len(consts)
                consts.append(n.value)
            slot[id(n)] = const_slot[key]
        nc = len(consts)
        ops = [OPCODES["const"]] * nc + [OPCODES["s"], OPCODES["t"]]
        args = [(0, 0, 0, 0)] * (nc + 2)
        body: list[Node] = []
        for n in order:
            if n.op == "s":
                slot[id(n)] = nc
            elif n.op == "t":
                slot[id(n)] = nc + 1
            elif n.op != "const":
                slot[id(n)] = len(ops)
                ops.append(OPCODES[n.op])
                a = [slot[id(x)] for x in n.args]
                args.append(tuple(a + [0] * (4 - len(a))))
                body.append(n)
        outputs = np.array([[slot[id(n)] for n in row] for row in trees], dtype=np.int64)
        need = np.zeros(len(ops), dtype=np.int64)
        for k, row in enumerate(outputs):
            need[row] |= 1 << k
        args_arr = np.array(args, dtype=np.int64).reshape(-1, 4)
        for i in range(len(ops) - 1, nc + 1, -1):  # operands inherit their users' kinds
            for j in range(_ARITY_BY_CODE[ops[i]]):
                need[args_arr[i, j]] |= need[i]
        arrays = (np.array(ops, dtype=np.int64), args_arr, need,
                  np.array(consts, dtype=np.float64), outputs)
        for a in arrays:
            a.flags.writeable = False
        return cls(*arrays)

    def scratch(self) -> np.ndarray:
        """A work array for :func:`eval_tape`, shape (n_slots,)."""
        return np.zeros(self.n_slots, dtype=np.float64)

    def evaluate(self, s: float, t: float = 0.0, kinds: int = ALL_KINDS) -> np.ndarray:
        """Run the program once (allocating its work and output arrays).

        Parameters
        ----------
        s : float
            Curve parameter.
        t : float
            Time, s.
        kinds : int
            Bit mask of the kinds wanted (:func:`kinds_mask`).

        Returns
        -------
        numpy.ndarray, shape (6, dim)
            Row ``k`` holds kind ``k`` (:data:`KINDS`); rows not asked for are zero.
        """
        out = np.zeros((6, self.dim))
        eval_tape(self.ops, self.args, self.need, self.consts, self.outputs, float(s),
                  float(t), int(kinds), self.scratch(), out)
        return out


_ARITY_BY_CODE = {OPCODES[k]: v for k, v in _ARITY.items()}

_ADD, _SUB, _MUL, _DIV, _NEG, _POW = (OPCODES[k] for k in ("add", "sub", "mul", "div", "neg",
                                                           "pow"))
_SIN, _COS, _TAN, _EXP, _LOG, _SQRT = (OPCODES[k] for k in ("sin", "cos", "tan", "exp", "log",
                                                            "sqrt"))
_ABS, _SINH, _COSH, _TANH, _ATAN2, _HYPOT = (OPCODES[k] for k in ("abs", "sinh", "cosh", "tanh",
                                                                  "atan2", "hypot"))
_MIN, _MAX, _SIGN, _IFLE = (OPCODES[k] for k in ("min", "max", "sign", "ifle"))


@njit(cache=True, error_model="numpy", nogil=True)
def eval_tape(ops, args, need, consts, outputs, s, t, kinds, work, out):  # pragma: no cover
    """Evaluate a :class:`Tape` at one ``s``: ``out[k, j]`` = kind ``k`` of coordinate ``j``.

    Compiled once for every formula; it allocates nothing, so other compiled kernels call it
    in their loops with a work array they allocate once.

    Parameters
    ----------
    ops, args, need, consts, outputs : numpy.ndarray
        The arrays of a :class:`Tape`.
    s : float
        Curve parameter.
    t : float
        Time, s.
    kinds : int
        Bit mask of the kinds to compute (bit ``k``: kind ``k`` of :data:`KINDS`).
    work : numpy.ndarray of float64, shape (n_slots,)
        Scratch, overwritten.
    out : numpy.ndarray of float64, shape (>= highest kind + 1, dim)
        Rows of the asked kinds are written; the others are left as they are.
    """
    nc = consts.shape[0]
    for i in range(nc):
        work[i] = consts[i]
    work[nc] = s
    work[nc + 1] = t
    for i in range(nc + 2, ops.shape[0]):
        if (need[i] & kinds) == 0:
            continue
        op = ops[i]
        x = work[args[i, 0]]
        if op == _MUL:
            v = x * work[args[i, 1]]
        elif op == _ADD:
            v = x + work[args[i, 1]]
        elif op == _SUB:
            v = x - work[args[i, 1]]
        elif op == _NEG:
            v = -x
        elif op == _SIN:
            v = math.sin(x)
        elif op == _COS:
            v = math.cos(x)
        elif op == _DIV:
            v = x / work[args[i, 1]]
        elif op == _POW:
            v = x ** work[args[i, 1]]
        elif op == _EXP:
            v = math.exp(x)
        elif op == _LOG:
            v = math.log(x) if x >= 0.0 else math.nan
        elif op == _SQRT:
            v = math.sqrt(x) if x >= 0.0 else math.nan
        elif op == _TAN:
            v = math.tan(x)
        elif op == _ABS:
            v = abs(x)
        elif op == _SINH:
            v = math.sinh(x)
        elif op == _COSH:
            v = math.cosh(x)
        elif op == _TANH:
            v = math.tanh(x)
        elif op == _ATAN2:
            v = math.atan2(x, work[args[i, 1]])
        elif op == _HYPOT:
            v = math.hypot(x, work[args[i, 1]])
        elif op == _MIN:
            y = work[args[i, 1]]
            v = x if x <= y else y
        elif op == _MAX:
            y = work[args[i, 1]]
            v = x if x >= y else y
        elif op == _SIGN:
            v = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)  # x itself for 0 and NaN
        elif op == _IFLE:
            v = work[args[i, 2]] if x <= work[args[i, 1]] else work[args[i, 3]]
        else:
            v = math.nan
        work[i] = v
    for k in range(outputs.shape[0]):
        if (kinds >> k) & 1:
            for j in range(outputs.shape[1]):
                out[k, j] = work[outputs[k, j]]


@njit(cache=True, error_model="numpy", nogil=True)
def eval_tape_batch(ops, args, need, consts, outputs, s, t, kinds, work, out):  # pragma: no cover
    """:func:`eval_tape` at every ``s[i]``, into ``out[i]`` of shape (6, dim).

    Parameters
    ----------
    ops, args, need, consts, outputs : numpy.ndarray
        The arrays of a :class:`Tape`.
    s : numpy.ndarray of float64, shape (m,)
        Curve parameters.
    t : float
        Time, s.
    kinds : int
        Bit mask of the kinds to compute.
    work : numpy.ndarray of float64, shape (n_slots,)
        Scratch, overwritten.
    out : numpy.ndarray of float64, shape (m, 6, dim)
        Results.
    """
    for i in range(s.shape[0]):
        eval_tape(ops, args, need, consts, outputs, s[i], t, kinds, work, out[i])


# ---------------------------------------------------------------------------- formulas
class CurveFormulas:
    """The parsed formulas of a curve, their derivative trees, and both evaluations.

    Parameters
    ----------
    coords : sequence of str or float
        One formula per coordinate, ``len(coords) >= 2`` (numbers are constant coordinates).
    params : Mapping[str, float], optional
        Named constants the formulas may use (finite real numbers, identifier keys).
    label : str
        Name of the sequence in error messages: the coordinate ``j`` is ``label[j]``.

    Raises
    ------
    FormulaError
        For a formula the grammar refuses (the message names the coordinate and column).
    TypeError
        For a coordinate that is neither a string nor a number, or ``params`` not a mapping.
    ValueError
        For fewer than two coordinates, or a bad parameter.
    """

    def __init__(self, coords: Sequence[str | float], params: Mapping[str, Any] | None = None,
                 *, label: str = "coords") -> None:
        if isinstance(coords, (str, bytes)) or not isinstance(coords, Sequence):
            raise TypeError(f"Expected `{label}` to be a sequence of formulas, one per "
                            f"coordinate, got {type(coords).__name__}")
        if len(coords) < 2:
            raise expected(label, "have at least 2 coordinates", len(coords))
        self._params = MappingProxyType(_check_params(params))
        self._builder = b = _Builder()
        r = [_parse(text, self._params, _VARIABLES, f"{label}[{j}]", j, b)
             for j, text in enumerate(coords)]
        self._coords = tuple(str(c) for c in coords)
        d1 = b.derivative(r, "s")
        d2 = b.derivative(d1, "s")
        d3 = b.derivative(d2, "s")
        dt = b.derivative(r, "t")
        dsdt = b.derivative(d1, "t")
        self._trees = tuple(tuple(row) for row in (r, d1, d2, d3, dt, dsdt))
        self._time_varying = any(n.deps & 2 for n in r)
        self._tape: Tape | None = None
        self._orders: dict[tuple[int, ...], list[Node]] = {}  # evaluation order per kinds

    @property
    def coords(self) -> tuple[str, ...]:
        """The source formulas, one per coordinate."""
        return self._coords

    @property
    def params(self) -> Mapping[str, float]:
        """The named constants (read-only)."""
        return self._params

    @property
    def dim(self) -> int:
        """Number of coordinates."""
        return len(self._coords)

    @property
    def trees(self) -> tuple[tuple[Node, ...], ...]:
        """Trees, shape (6, dim): ``trees[k][j]`` is kind ``k`` (:data:`KINDS`) of coordinate j."""
        return self._trees

    @property
    def time_varying(self) -> bool:
        """Whether a coordinate uses ``t``."""
        return self._time_varying

    @property
    def smooth(self) -> bool:
        """False when a coordinate uses ``abs``, ``min`` or ``max`` (possibly not C2)."""
        return not any(n.op in _NONSMOOTH for n in _topological(self._trees[0]))

    @property
    def tape(self) -> Tape:
        """The compiled program of every tree (built on first use)."""
        if self._tape is None:
            self._tape = Tape.from_trees(self._trees)
        return self._tape

    def evaluate(self, s: Any, t: float = 0.0, kinds: Sequence[int] = (0, 1, 2, 3)
                 ) -> tuple[np.ndarray, ...]:
        """The numpy path: the asked kinds at every ``s``, sharing subexpressions.

        Parameters
        ----------
        s : array_like, shape (...)
            Curve parameters.
        t : float
            Time, s.
        kinds : sequence of int
            Kinds wanted (indices into :data:`KINDS`).

        Returns
        -------
        tuple of numpy.ndarray, each shape (..., dim)
            One array per kind, in the order of ``kinds``.
        """
        s = np.asarray(s, dtype=np.float64)
        kinds = tuple(kinds)
        order = self._orders.get(kinds)
        if order is None:
            order = _topological([n for k in kinds for n in self._trees[k]])
            self._orders[kinds] = order
        val: dict[int, Any] = {}
        tt = np.float64(t)
        with np.errstate(all="ignore"):
            for n in order:
                if n.op == "const":
                    val[id(n)] = n.value
                elif n.op == "s":
                    val[id(n)] = s
                elif n.op == "t":
                    val[id(n)] = tt
                else:
                    val[id(n)] = _NUMPY[n.op](*(val[id(a)] for a in n.args))
        out = []
        for k in kinds:
            cols = [np.broadcast_to(np.asarray(val[id(n)], dtype=np.float64), s.shape)
                    for n in self._trees[k]]
            out.append(np.stack(cols, axis=-1))
        return tuple(out)


# ---------------------------------------------------------------------------- curve
#: Number of grid intervals of the construction checks (the ends are included).
_CHECK_INTERVALS = 4096

#: Relative tolerance of the periodicity of r, dr, d2r, d3r on a closed curve (see
#: :class:`Expression`).
_PERIOD_RTOL = 1e-8

#: Speed, relative to the largest on the grid, under which a curve counts as stationary.
_STATIONARY_RTOL = 1e-6


class Expression(Parametric):
    """A curve given by one formula per coordinate, parsed by a grammar, never executed.

    The formulas follow the grammar of :mod:`vfnav.curves._expression`; derivatives are exact
    (symbolic), and :attr:`tape` holds all of them for the compiled interpreter
    :func:`eval_tape`.

    Parameters
    ----------
    coords : sequence of str or float
        One formula per coordinate (dimension ``n = len(coords) >= 2``) in the curve
        parameter ``s`` and, for a time-varying curve, the time ``t`` in s.
    interval : tuple of (float or str)
        Parameter interval ``(s0, s1)``, each end a number or a formula of constants
        (``"2*pi"``), ``s0 < s1``.
    closed : bool
        Whether the curve is closed; then ``r`` and its first three derivatives must agree
        at both ends.
    params : Mapping[str, float], optional
        Named constants the formulas may use.
    samples : int
        Samples of the dense polyline used for global closest-point queries.

    Raises
    ------
    FormulaError
        For a formula the grammar refuses; the message names the coordinate and the column.
    ValueError
        When a value or derivative is not finite somewhere on the interval, a closed curve is
        not periodic, ``|dr/ds|`` vanishes, or the curve is a single point; the message names
        the coordinate (or derivative) and the ``s``.

    Notes
    -----
    The checks evaluate ``r`` and every derivative at t = 0 on 4097 parameters (4096
    intervals and both ends); a time-varying curve is checked at t = 0 only.

    - Finite: every kind, every coordinate.
    - Periodic (closed): ``|d^k r(s1) - d^k r(s0)| <= 1e-8 max_grid |d^k r|`` for k = 0..3.
      The round-off of a periodic formula at ``s1 = s0 + period`` is about
      ``|d^(k+1) r| |s1| 1e-16``, far below; a mistyped period (``6.2832`` for ``2*pi``)
      gives a gap of ``|dr| 1e-5`` and is refused.
    - Regular: the smallest ``|dr/ds|`` predicted over each grid cell from ``dr`` and
      ``d2r`` (the minimum of ``|dr + d2r u|`` over ``|u| <= h/2``) must exceed
      ``1e-6 max_grid |dr|`` plus the second-order term ``|d3r| h^2 / 8``, so a stationary
      point between grid parameters is found too.

    Examples
    --------
    >>> from vfnav import curves
    >>> c = curves.Expression(["2*cos(s)", "1.2*sin(s)"], interval=(0, "2*pi"), closed=True)
    >>> c.point(0.0).round(12).tolist()
    [2.0, 0.0]
    """

    def __init__(self, coords: Sequence[str | float], interval: tuple[Any, Any], closed: bool,
                 params: Mapping[str, Any] | None = None, *, samples: int = 2048) -> None:
        formulas = CurveFormulas(coords, params, label="coords")
        try:
            ends = tuple(interval)
        except TypeError as exc:
            raise expected("interval", "be a pair (start, end)", repr(interval)) from exc
        if len(ends) != 2:
            raise expected("interval", "be a pair (start, end)", repr(interval))
        ends = tuple(parse_constant(v, formulas.params, label=f"interval[{i}]") if
                     isinstance(v, str) else v for i, v in enumerate(ends))
        interval = check_interval(ends)
        self._formulas = formulas
        self._check_grid(interval, bool(closed))
        ev = formulas.evaluate
        kw: dict[str, Any]
        if formulas.time_varying:
            kw = dict(dr=lambda s, t: ev(s, t, (1,))[0], d2r=lambda s, t: ev(s, t, (2,))[0],
                      d3r=lambda s, t: ev(s, t, (3,))[0], dr_dt=lambda s, t: ev(s, t, (4,))[0])
            super().__init__(lambda s, t: ev(s, t, (0,))[0], interval, closed,
                             time_varying=True, samples=samples, **kw)
        else:
            kw = dict(dr=lambda s: ev(s, 0.0, (1,))[0], d2r=lambda s: ev(s, 0.0, (2,))[0],
                      d3r=lambda s: ev(s, 0.0, (3,))[0])
            super().__init__(lambda s: ev(s, 0.0, (0,))[0], interval, closed,
                             time_varying=False, samples=samples, **kw)

    def _check_grid(self, interval: tuple[float, float], closed: bool) -> None:
        """The construction checks of the class docstring."""
        s = np.linspace(interval[0], interval[1], _CHECK_INTERVALS + 1)
        vals = self._formulas.evaluate(s, 0.0, range(6))
        for k, v in enumerate(vals):
            bad = ~np.isfinite(v)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                what = "r" if k == 0 else f"its derivative {KINDS[k]}"
                raise expected(f"coords[{j}]", "be finite on the interval",
                               f"{what} = {float(v[i, j])} at s = {float(s[i])!r} (t = 0)")
        speed = np.linalg.norm(vals[1], axis=1)
        vmax = float(speed.max())
        if vmax == 0.0:
            raise expected("coords", "describe a curve of non-zero length", "a single point")
        if closed:
            for k in range(4):
                gap = np.abs(vals[k][-1] - vals[k][0])
                scale = float(np.linalg.norm(vals[k], axis=1).max())
                if float(np.linalg.norm(gap)) > _PERIOD_RTOL * scale:
                    j = int(np.argmax(gap))
                    what = "r" if k == 0 else KINDS[k]
                    raise expected(f"coords[{j}]", "be periodic on the interval of a closed curve",
                                   f"{what} = {float(vals[k][0, j])!r} at s = {float(s[0])!r} but "
                                   f"{float(vals[k][-1, j])!r} at s = {float(s[-1])!r}")
        h = s[1] - s[0]
        a, b = vals[1], vals[2]
        bb = np.einsum("ij,ij->i", b, b)
        with np.errstate(all="ignore"):
            u = np.where(bb > 0, -np.einsum("ij,ij->i", a, b) / bb, 0.0)
        u = np.clip(u, -h / 2, h / 2)
        if not closed:  # stay inside the interval at the ends
            u[0], u[-1] = max(u[0], 0.0), min(u[-1], 0.0)
        low = np.linalg.norm(a + b * u[:, None], axis=1)
        floor = _STATIONARY_RTOL * vmax + np.linalg.norm(vals[3], axis=1) * h * h / 8
        i = int(np.argmin(low - floor))
        if low[i] <= floor[i]:
            raise expected("coords", "describe a regular curve (|dr/ds| > 0 on the interval)",
                           f"|dr/ds| = {speed[i]:.3g} at s = {float(s[i])!r}, "
                           f"stationary near s = {s[i] + u[i]:.6g}")

    # ------------------------------------------------------------------ evaluation
    def derivatives(self, s: np.ndarray, t: float = 0.0, order: int = 2) -> tuple[np.ndarray, ...]:
        if order not in (0, 1, 2, 3):
            raise expected("order", "be 0, 1, 2 or 3", order)
        return self._formulas.evaluate(s, float(t), range(order + 1))

    def dr_dt(self, s: np.ndarray, t: float = 0.0) -> np.ndarray:
        return self._formulas.evaluate(s, float(t), (4,))[0]

    def d2r_dsdt(self, s: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Exact mixed derivative ``d2r/(ds dt)``.

        Parameters
        ----------
        s : numpy.ndarray, shape (m,)
            Parameters.
        t : float
            Time, s.

        Returns
        -------
        numpy.ndarray, shape (m, n)
            Time derivative of the tangent ``dr/ds``.
        """
        return self._formulas.evaluate(s, float(t), (5,))[0]

    @property
    def smooth(self) -> bool:
        """False when a coordinate uses ``abs``, ``min`` or ``max`` (possibly not C2)."""
        return self._formulas.smooth

    @property
    def formulas(self) -> CurveFormulas:
        """The parsed formulas and their derivative trees."""
        return self._formulas

    @property
    def coords(self) -> tuple[str, ...]:
        """The source formulas, one per coordinate."""
        return self._formulas.coords

    @property
    def params(self) -> Mapping[str, float]:
        """The named constants (read-only)."""
        return self._formulas.params

    @property
    def tape(self) -> Tape:
        """The program of every tree for :func:`eval_tape`."""
        return self._formulas.tape

    def __repr__(self) -> str:
        return (f"Expression({list(self.coords)!r}, interval={self.interval!r}, "
                f"closed={self.closed!r})")
