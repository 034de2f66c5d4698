"""Function elements (FE): expressions, output functions and FE tables.

An FE table is a list of functions of the FAB's multiplexer outputs A, B, C, D
(thesis eq. 3.4 / 3.5). Tables are data (``data/fe_tables.toml`` for the
built-in ones, or inline in an architecture file); this module parses each
function once into a small expression tree that every implementation renders
from: the Python oracle, the numba kernels and the HDL generator. Nothing else
in the project spells out an FE function.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any, Callable, Mapping

from .errors import VpldError, unknown_key

__all__ = [
    "Expr",
    "FETable",
    "OutputFunction",
    "OUTPUT_FUNCTIONS",
    "VARIABLES",
    "builtin_tables",
    "expr_key",
    "fe_stages_max",
    "fe_stages_operands",
    "get_table",
    "multiplier_slots",
    "parse",
    "products",
    "table_from_spec",
]

VARIABLES = "ABCDEFGH"  # up to eight multiplexers per FAB

LOGIC_OPS = {"not", "and", "xor", "or"}
ARITH_OPS = {"neg", "mul", "add", "sub"}

# An expression is a nested tuple: ("var", i), ("const", v), (unary, x), (binary, x, y).
Expr = tuple


# --------------------------------------------------------------------------- parser

_TOKEN = re.compile(r"\s*(?:(?P<num>\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)|(?P<var>[A-Za-z_]\w*)|(?P<op>[!&^|+\-*()]))")

# binary operators from loosest to tightest binding (C precedence)
_LEVELS = [("|", "or"), ("^", "xor"), ("&", "and"), ("+-", None), ("*", "mul")]


class _Parser:
    def __init__(self, text: str, where: str) -> None:
        self.text = text
        self.where = where
        self.tokens: list[tuple[str, str, int]] = []
        pos = 0
        while pos < len(text):
            if text[pos:].strip() == "":
                break
            m = _TOKEN.match(text, pos)
            if not m:
                self.fail(f"unexpected character {text[pos:].lstrip()[0]!r} at column {pos + 1}")
            kind = m.lastgroup
            self.tokens.append((kind, m.group(kind), m.start(kind)))
            pos = m.end()
        self.i = 0

    def fail(self, msg: str) -> None:
        raise VpldError(
            msg,
            field=self.where,
            value=self.text,
            expected="an expression of variables A-H with ! & ^ | (digital) or - * + (float)",
        )

    def peek(self) -> tuple[str, str, int] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def take(self) -> tuple[str, str, int]:
        tok = self.peek()
        if tok is None:
            self.fail("unexpected end of expression")
        self.i += 1
        return tok

    def parse(self) -> Expr:
        if not self.tokens:
            self.fail("empty expression")
        expr = self.level(0)
        tok = self.peek()
        if tok is not None:
            self.fail(f"unexpected {tok[1]!r} at column {tok[2] + 1}")
        return expr

    def level(self, n: int) -> Expr:
        if n == len(_LEVELS):
            return self.unary()
        chars, name = _LEVELS[n]
        left = self.level(n + 1)
        while (tok := self.peek()) is not None and tok[0] == "op" and tok[1] in chars:
            self.take()
            op = name or ("add" if tok[1] == "+" else "sub")
            left = (op, left, self.level(n + 1))
        return left

    def unary(self) -> Expr:
        kind, text, col = self.take()
        if kind == "op" and text == "!":
            return ("not", self.unary())
        if kind == "op" and text == "-":
            return ("neg", self.unary())
        if kind == "op" and text == "(":
            inner = self.level(0)
            close = self.take()
            if close[1] != ")":
                self.fail(f"expected ')' at column {close[2] + 1}")
            return inner
        if kind == "var":
            if len(text) != 1 or text not in VARIABLES:
                self.fail(f"unknown variable {text!r} at column {col + 1}")
            return ("var", VARIABLES.index(text))
        if kind == "num":
            return ("const", float(text) if any(c in text for c in ".eE") else int(text))
        self.fail(f"unexpected {text!r} at column {col + 1}")
        raise AssertionError  # unreachable


def parse(text: str, where: str = "function") -> Expr:
    """Parse one FE function, e.g. ``"(A&B)^(C|D)"`` or ``"(A+B)*(C-D)"``."""
    if not isinstance(text, str):
        raise VpldError(field=where, value=text, expected="a string expression")
    return _Parser(text, where).parse()


def ops_of(expr: Expr) -> set[str]:
    if expr[0] in ("var", "const"):
        return set()
    return {expr[0]}.union(*(ops_of(e) for e in expr[1:]))


def arity_of(expr: Expr) -> int:
    if expr[0] == "var":
        return expr[1] + 1
    if expr[0] == "const":
        return 0
    return max(arity_of(e) for e in expr[1:])


def consts_of(expr: Expr) -> list:
    if expr[0] == "const":
        return [expr[1]]
    if expr[0] == "var":
        return []
    return [c for e in expr[1:] for c in consts_of(e)]


def expr_key(expr: Expr) -> tuple:
    """A key equal for expressions the fixed-point rules evaluate identically.

    Saturating ``+`` and floor ``*`` are commutative (``a*b`` is ``b*a`` bit for
    bit), so their operands are put in a canonical order; nothing is
    reassociated (saturation is not associative).
    """
    if expr[0] in ("var", "const"):
        return expr
    keys = [expr_key(e) for e in expr[1:]]
    if expr[0] in ("add", "mul"):
        keys.sort(key=repr)
    return (expr[0], *keys)


def products(expr: Expr) -> list:
    """expr_keys of the distinct '*' nodes of ``expr`` in post-order (operands before the node).

    Product ``j`` of a function is what the fixed-point FE generator binds to its
    shared multiplier ("slot") ``j``: a chain ``((A*B)*C)*D`` uses slots 0, 1, 2.
    """
    out: list = []

    def go(e: Expr) -> None:
        if e[0] in ("var", "const"):
            return
        for a in e[1:]:
            go(a)
        if e[0] == "mul":
            k = expr_key(e)
            if k not in out:
                out.append(k)

    go(expr)
    return out


def fe_stages_operands(table: "FETable") -> int:
    """The ``[hardware] fe_stages`` from which the FE's operands (the FAB's multiplexer outputs) are
    registered: one stage per shared multiplier, one for the value before the output function, one
    inside a sigmoid output function, then the operands."""
    return multiplier_slots(table) + 1 + (1 if table.output == "sigmoid" else 0) + 1


def fe_stages_max(table: "FETable") -> int:
    """The deepest ``[hardware] fe_stages`` of a fixed-point FE of ``table``: past
    :func:`fe_stages_operands`, each further stage registers the operands of one more shared
    multiplier (slot 0 first), between its operand multiplexers and the multiplier."""
    return fe_stages_operands(table) + multiplier_slots(table)


def multiplier_slots(table: "FETable") -> int:
    """Shared multipliers a reconfigurable fixed-point FE of ``table`` needs: the most
    distinct products of one function (only one function is active at a time)."""
    return max((len(products(e)) for e in table.exprs), default=0)


# --------------------------------------------------------------------------- rendering

_BINARY_SYMBOL = {"and": "&", "or": "|", "xor": "^", "add": "+", "sub": "-", "mul": "*"}


def render(
    expr: Expr,
    variables: Callable[[int], str],
    *,
    not_: Callable[[str], str] = lambda x: f"(~{x})",
    const: Callable[[Any], str] = repr,
) -> str:
    """Render ``expr`` as fully parenthesised source text.

    Full parentheses keep the evaluation order of the tree in every target
    language, which is what makes float results bit-identical across them.
    """

    def go(e: Expr) -> str:
        op = e[0]
        if op == "var":
            return variables(e[1])
        if op == "const":
            return const(e[1])
        if op == "not":
            return not_(go(e[1]))
        if op == "neg":
            return f"(-{go(e[1])})"
        return f"({go(e[1])} {_BINARY_SYMBOL[op]} {go(e[2])})"

    return go(expr)


def canonical(expr: Expr) -> str:
    """Whitespace- and parenthesis-independent text of ``expr`` (for hashing)."""
    return render(expr, lambda i: VARIABLES[i], not_=lambda x: f"!{x}", const=repr)


def evaluate_digital(expr: Expr, values: tuple[int, ...]) -> int:
    """Evaluate a logic expression on 0/1 values by walking the tree."""
    op = expr[0]
    if op == "var":
        return values[expr[1]]
    if op == "const":
        return expr[1]
    if op == "not":
        return 1 - evaluate_digital(expr[1], values)
    a = evaluate_digital(expr[1], values)
    b = evaluate_digital(expr[2], values)
    return a & b if op == "and" else a | b if op == "or" else a ^ b


def truth_table(expr: Expr, arity: int) -> int:
    """The function as a ``2**arity``-bit LUT: bit m is f at A=m&1, B=(m>>1)&1, ...

    This is the FE as the hardware stores it; tests check every fast
    implementation against it.
    """
    bits = 0
    for m in range(1 << arity):
        values = tuple((m >> i) & 1 for i in range(arity))
        bits |= evaluate_digital(expr, values) << m
    return bits


# --------------------------------------------------------------------------- output functions


@dataclass(frozen=True)
class OutputFunction:
    """The function f applied to every float FE result (thesis eq. 4.49 etc.).

    ``template`` is Python source in ``v`` that both the oracle and the numba
    kernels execute, so the two agree bit for bit. It may use ``_T(x)`` (the
    evaluator's float type), ``_F64(x)`` (float64) and ``_exp`` (an exp that
    returns inf on overflow instead of raising). Names start with ``_`` so
    they never meet the variables A-H.
    """

    name: str
    template: str
    description: str


OUTPUT_FUNCTIONS: dict[str, OutputFunction] = {
    f.name: f
    for f in [
        OutputFunction("none", "v", "identity"),
        OutputFunction(
            "clamp2",
            "(_T(2.0) if v >= _T(2.0) else (_T(-2.0) if v <= _T(-2.0) else v))",
            "clamp to [-2, 2] (eq. 4.49); NaN stays NaN",
        ),
        OutputFunction("relu", "(v if v > _T(0.0) else _T(0.0))", "max(v, 0); NaN becomes 0"),
        OutputFunction(
            "sigmoid",
            "_T(1.0 / (1.0 + _exp(-_F64(v))))",
            "1 / (1 + exp(-v)), computed in float64 and rounded to the evaluator's float type",
        ),
    ]
}


# --------------------------------------------------------------------------- tables


@dataclass(frozen=True)
class FETable:
    """A named list of FE functions of ``arity`` variables."""

    name: str
    datatype: str  # "digital" | "float"
    functions: tuple[str, ...]
    exprs: tuple[Expr, ...] = field(repr=False)
    arity: int
    output: str = "none"
    source: str = ""
    note: str = ""

    @property
    def size(self) -> int:
        return len(self.functions)

    @property
    def output_function(self) -> OutputFunction:
        return OUTPUT_FUNCTIONS[self.output]

    def canonical(self) -> dict:
        """The semantic content of the table (what the hash covers)."""
        return {
            "datatype": self.datatype,
            "arity": self.arity,
            "output": self.output,
            "functions": [canonical(e) for e in self.exprs],
        }

    @property
    def hash(self) -> str:
        blob = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    def truth_tables(self) -> list[int]:
        if self.datatype != "digital":
            raise TypeError(f"FE table {self.name!r} is not digital")
        return [truth_table(e, self.arity) for e in self.exprs]

    def display(self, index: int) -> str:
        """Function ``index`` as the thesis prints it (with f(...) for float tables)."""
        text = self.functions[index]
        if self.datatype == "float" and self.output != "none":
            return f"f({text})"
        return text


_TABLE_KEYS = {"name", "functions", "output", "datatype", "arity", "source", "note"}


def table_from_spec(
    spec: Mapping[str, Any],
    *,
    name: str | None = None,
    lists: Mapping[str, list] | None = None,
    source: str | None = None,
    prefix: str = "",
) -> FETable:
    """Build a table from its data form (a TOML table or a dict)."""
    for key in spec:
        if key not in _TABLE_KEYS:
            raise unknown_key(key, _TABLE_KEYS, source=source, prefix=prefix)
    name = spec.get("name", name)
    if not isinstance(name, str) or not name:
        raise VpldError(source=source, field=f"{prefix}name", value=name, expected="a non-empty table name")
    funcs = spec.get("functions")
    if isinstance(funcs, str) and lists is not None and funcs in lists:
        funcs = lists[funcs]
    if not isinstance(funcs, list) or not funcs:
        raise VpldError(
            source=source, field=f"{prefix}functions", value=funcs, expected="a non-empty list of expression strings"
        )
    try:
        exprs = tuple(parse(f, f"{prefix}functions[{i}]") for i, f in enumerate(funcs))
    except VpldError as err:
        raise err.located(source) if source else err
    ops = set().union(*(ops_of(e) for e in exprs))
    consts = [c for e in exprs for c in consts_of(e)]
    if ops & LOGIC_OPS and ops & ARITH_OPS:
        raise VpldError(
            "mixes logic and arithmetic operators",
            source=source,
            field=f"{prefix}functions",
            expected="only ! & ^ | (digital) or only - * + (float)",
        )
    inferred = "float" if ops & ARITH_OPS or any(isinstance(c, float) for c in consts) else "digital"
    datatype = spec.get("datatype", inferred)
    if datatype not in ("digital", "float"):
        raise VpldError(source=source, field=f"{prefix}datatype", value=datatype, expected="'digital' or 'float'")
    if datatype == "digital" and (ops & ARITH_OPS or any(c not in (0, 1) for c in consts)):
        raise VpldError(
            "a digital table may use only ! & ^ | and the constants 0, 1",
            source=source,
            field=f"{prefix}functions",
        )
    if datatype == "float" and ops & LOGIC_OPS:
        raise VpldError(
            "a float table may use only - * +", source=source, field=f"{prefix}functions"
        )
    output = spec.get("output", "none")
    if output not in OUTPUT_FUNCTIONS:
        raise VpldError(
            source=source, field=f"{prefix}output", value=output, expected="one of " + ", ".join(OUTPUT_FUNCTIONS)
        )
    if datatype == "digital" and output != "none":
        raise VpldError(
            source=source, field=f"{prefix}output", value=output, expected="'none' for a digital table"
        )
    used = max(arity_of(e) for e in exprs)
    arity = spec.get("arity", max(used, 1))
    if not isinstance(arity, int) or isinstance(arity, bool) or not used <= arity <= len(VARIABLES) or arity < 1:
        raise VpldError(
            source=source,
            field=f"{prefix}arity",
            value=arity,
            expected=f"an integer from {max(used, 1)} (the variables the functions use) to {len(VARIABLES)}",
        )
    return FETable(
        name=name,
        datatype=datatype,
        functions=tuple(funcs),
        exprs=exprs,
        arity=arity,
        output=output,
        source=str(spec.get("source", "")),
        note=str(spec.get("note", "")),
    )


@cache
def builtin_tables() -> dict[str, FETable]:
    """The thesis's tables, keyed by name (``logic32``, ``arith21-relu``, ...)."""
    text = resources.files("vpld_hw").joinpath("data/fe_tables.toml").read_text()
    data = tomllib.loads(text)
    lists = data.get("lists", {})
    return {
        name: table_from_spec(spec, name=name, lists=lists, source="fe_tables.toml", prefix=f"tables.{name}.")
        for name, spec in data["tables"].items()
    }


def get_table(name: str, *, source: str | None = None, field: str = "fe_table") -> FETable:
    tables = builtin_tables()
    if name not in tables:
        raise VpldError(
            "unknown FE table",
            source=source,
            field=field,
            value=name,
            expected="a built-in table (" + ", ".join(tables) + ") or an inline table",
        )
    return tables[name]


def python_exp(x: float) -> float:
    """math.exp that overflows to inf instead of raising (numba's behaviour)."""
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf
