"""The fixed-point F-VPLD: one definition of its arithmetic, read by the soft model and the HDL.

The thesis found floating point too costly on the FPGA; the hardware F-VPLD
computes in the signed fixed-point format ``Qm.n`` of the architecture's
``[hardware] qformat`` (:class:`vpld_hw.arch.Hardware`). This module *is* the
specification of that arithmetic. The rules are written once, as functions
over a tiny operator set (:class:`Ops`: ``where``, ``clip``, ``lookup``,
``const`` plus ``+ - * >> & < >``), and run on two back ends: numpy
integer arrays here (:class:`FixedVPLD`, the bit-exact soft model) and Amaranth
values in :mod:`vpld_hw.gen.fe_fixed` (the circuit). So the model and the
hardware cannot disagree by construction of the formula; the tests check the
simulated circuit against the model bit for bit anyway.

Format
------
A signal is a two's complement code ``c`` of ``W = 1 + m + n`` bits,
``-2**(W-1) <= c <= 2**(W-1) - 1``, meaning the value ``c / 2**n``
(one LSB = ``2**-n``; Q4.11: 16 bits, range [-16, 16 - 2**-11]).

Rules (and why)
---------------
* **Saturation per operation node.** Every ``+``, ``-``, unary ``-`` and ``*``
  node of an FE expression computes its exact result (``W+1`` bits for a sum,
  ``2W`` bits for a product) and saturates it to ``[-2**(W-1), 2**(W-1)-1]``
  before it feeds the next node. Wrap-around would turn a large positive
  product into a large negative one, which no evolved circuit could use;
  saturating per node is the rule a circuit realises with two comparisons per
  node and keeps every wire ``W`` bits wide, and it makes the result
  independent of how wide any intermediate would otherwise have been. Note
  that saturating arithmetic is commutative but not associative, so
  ``A+B+C+D`` is evaluated as parsed, ``((A+B)+C)+D``.
* **Unary minus** follows the same rule: ``-(-2**(W-1))`` saturates to
  ``2**(W-1)-1`` (no special case).
* **Multiplication rescale: floor.** ``a*b`` has ``2n`` fraction bits; the
  result is ``(a*b) >> n``, an arithmetic shift, i.e. rounding towards
  minus infinity (error in [0, 1) LSB, mean 1/2 LSB low). In hardware this is
  free: it is a choice of which product bits to wire out. Round-half-up would
  need a ``2W``-bit adder per multiplier (12 per FAB for arith21) to halve the
  error to 1/2 LSB; with Q4.11 the floor error is < 4.9e-4 per product, far
  below what the GA's fitness notices, and :func:`drift` measures the total.
  ``x * 1.0`` is exact under floor as under rounding.
* **Constants** in an expression (user tables may have them) are
  :func:`to_fixed` of the number: round to nearest, saturate.
* **Output functions** (applied to the FE result, as the float F-VPLD does):

  - ``none``: identity;
  - ``clamp2``: saturate to ``[max(-2, min), min(2, max)]`` in codes; with
    ``m = 1`` the upper bound is the largest code, ``2 - 2**-n``;
  - ``relu``: ``max(0, x)``;
  - ``sigmoid``: odd-symmetric piecewise-linear interpolation of the logistic
    function from a ROM. With ``u = |x|`` (in ``W+1`` bits, so the most
    negative code has a magnitude) limited to 8 (``SIGMOID_RANGE``), segments
    ``2**-3`` wide (``SIGMOID_SEGMENT_LOG2``), ``d = max(n - 3, 0)``,
    ``i = u >> d`` and ``f = u mod 2**d``::

        y+ = T[i] + ((D[i] * f + 2**(d-1)) >> d)      (no interpolation if d = 0)
        y  = y+ if x >= 0 else 2**n - y+

    with ``T[i] = floor(sigmoid(i * 2**d / 2**n) * 2**n + 1/2)`` and
    ``D[i] = T[i+1] - T[i]`` (:attr:`FixedFormat.sigmoid_table`). Hardware:
    two 65-entry ROMs (``n+1`` and ~``n-4`` bits), one small multiplier
    (7 x 8 bits for Q4.11, not ``W x W``), a rounding adder, an abs and a
    subtract. ``y(-x) + y(x) == 1`` and ``y(0) == 1/2`` exactly; monotone.
    Max error against the real logistic over every code
    (:func:`sigmoid_max_error`): Q4.11 5.7e-4 (1.17 LSB), Q6.9 1.9e-3,
    Q8.7 6.8e-3, Q3.12 3.7e-4, Q2.13 2.7e-4 -- about one LSB, plus the
    interpolation error of 1/8-wide segments (2e-4) and the hold at 8
    (sigmoid(8) = 0.99966) for the formats that reach it.

Out-of-range CBS codes are exactly those of :mod:`vpld_hw.cbs`: a multiplexer
code ``>=`` the number of signals reads code 0; an FE code ``>=`` the number of
functions outputs code 0 and the output function is not applied (for the
sigmoid, 0 is not ``f(0) = 1/2``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .arch import Architecture, Hardware
from .cbs import check_configs
from .errors import VpldError
from .fe import Expr, FETable, expr_key

__all__ = [
    "NUMPY",
    "FixedFormat",
    "FixedVPLD",
    "Ops",
    "check_table",
    "drift",
    "eval_expr",
    "expr_key",
    "fe_function",
    "from_fixed",
    "output_function",
    "sigmoid_max_error",
    "to_fixed",
]

SIGMOID_RANGE = 8  # |x| >= 8 gives sigmoid(8) (0.99966; the rest of the curve is < 3.4e-4 away)
SIGMOID_SEGMENT_LOG2 = 3  # interpolation segments 2**-3 wide: error of the line 2e-4 < 1/2 LSB of Q4.11


# --------------------------------------------------------------------------- format


@dataclass(frozen=True)
class FixedFormat:
    """The constants of one ``Qm.n`` format that the rules use."""

    int_bits: int
    frac_bits: int

    @classmethod
    def of(cls, hw: Hardware | FixedFormat) -> FixedFormat:
        if isinstance(hw, FixedFormat):
            return hw
        if not isinstance(hw, Hardware) or not hw.fixed:
            raise VpldError(
                "the fixed-point F-VPLD needs a Q format",
                field="hardware.qformat",
                value=getattr(hw, "qformat", hw),
                expected="a float architecture's Hardware with a 'Qm.n' qformat",
            )
        return cls(hw.int_bits, hw.frac_bits)

    @property
    def width(self) -> int:
        """W = 1 + m + n bits per signal."""
        return 1 + self.int_bits + self.frac_bits

    @property
    def qformat(self) -> str:
        return f"Q{self.int_bits}.{self.frac_bits}"

    @property
    def min(self) -> int:
        return -(1 << (self.width - 1))

    @property
    def max(self) -> int:
        return (1 << (self.width - 1)) - 1

    @property
    def one(self) -> int:
        return 1 << self.frac_bits

    @property
    def lsb(self) -> float:
        return 2.0**-self.frac_bits

    @property
    def clamp2(self) -> tuple[int, int]:
        """Code bounds of the clamp to [-2, 2] (the largest code when 2 is not representable)."""
        return max(-2 * self.one, self.min), min(2 * self.one, self.max)

    # -------------------------------------------------------------- sigmoid ROM

    @property
    def sigmoid_shift(self) -> int:
        """d: the code bits below one interpolation segment (0: a ROM entry per code)."""
        return max(self.frac_bits - SIGMOID_SEGMENT_LOG2, 0)

    @property
    def sigmoid_end(self) -> int:
        """Code of |x| = 8, where the curve is held (a multiple of 2**d)."""
        return SIGMOID_RANGE * self.one

    @cached_property
    def sigmoid_table(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(T, D): sigmoid codes at the segment starts 0 .. 8 and their differences (D[-1] = 0)."""
        step = 1 << self.sigmoid_shift
        count = self.sigmoid_end // step + 1
        t = [math.floor(self.one / (1.0 + math.exp(-(i * step) / self.one)) + 0.5) for i in range(count)]
        d = [t[i + 1] - t[i] for i in range(count - 1)] + [0]
        return tuple(t), tuple(d)


# --------------------------------------------------------------------------- the rules


class Ops:
    """The operators the rules are written in; numpy here, Amaranth in vpld_hw.gen.fe_fixed.

    Values also support ``+ - * >> & < >`` with Python ints.
    """

    def where(self, cond: Any, a: Any, b: Any) -> Any:
        raise NotImplementedError

    def clip(self, x: Any, lo: int, hi: int) -> Any:
        """Saturate to [lo, hi]; the result has the W-bit signal type."""
        raise NotImplementedError

    def lookup(self, table: Sequence[int], index: Any) -> Any:
        """``table[index]`` for a non-negative index within the table."""
        raise NotImplementedError

    def const(self, code: int) -> Any:
        """A W-bit constant."""
        raise NotImplementedError

    def operand(self, value: Any) -> Any:
        """A variable's value as the rules compute with it."""
        return value

    def stage(self, *values: Any) -> tuple:
        """A pipeline boundary inside an output function: the values unchanged (the hardware may
        register them, ``[hardware] fe_stages``; only when they appear changes)."""
        return values


class _NumpyOps(Ops):
    def where(self, cond, a, b):
        return np.where(cond, a, b)

    def clip(self, x, lo, hi):
        return np.clip(x, lo, hi)

    def lookup(self, table, index):
        return np.asarray(table, dtype=np.int64)[index]

    def const(self, code):
        return np.int64(code)

    def operand(self, value):
        return np.asarray(value, dtype=np.int64)  # products of two 32-bit codes need 64 bits


NUMPY: Ops = _NumpyOps()


def _apply(op: str, args: list, fmt: FixedFormat, ops: Ops) -> Any:
    """One operation node: the exact result, rescaled for ``*``, saturated to W bits."""
    if op == "add":
        exact = args[0] + args[1]
    elif op == "sub":
        exact = args[0] - args[1]
    elif op == "neg":
        exact = -args[0]
    elif op == "mul":
        exact = (args[0] * args[1]) >> fmt.frac_bits  # floor: see the module docstring
    else:
        raise VpldError(
            "not an arithmetic operator", field="function", value=op, expected="one of add, sub, neg, mul"
        )
    return ops.clip(exact, fmt.min, fmt.max)


def to_fixed_scalar(x: float, fmt: FixedFormat) -> int:
    """One number to its code (round half up, saturate); used for expression constants."""
    return min(max(math.floor(float(x) * fmt.one + 0.5), fmt.min), fmt.max)


def eval_expr(
    expr: Expr,
    operands: Sequence[Any] | Callable[[int], Any],
    fmt: FixedFormat,
    ops: Ops = NUMPY,
    memo: dict | None = None,
) -> Any:
    """Evaluate an FE expression tree node by node under the rules.

    ``operands`` gives variable ``i`` (A = 0) as a W-bit code value (or a
    callable ``i -> value``, called once per variable). ``memo`` shares results
    of equal subexpressions (see :func:`expr_key`) between calls, e.g. across
    all functions of a table.
    """
    memo = {} if memo is None else memo
    get = operands if callable(operands) else operands.__getitem__

    def go(e: Expr) -> Any:
        key = expr_key(e)
        if key in memo:
            return memo[key]
        if e[0] == "var":
            value = ops.operand(get(e[1]))
        elif e[0] == "const":
            value = ops.const(to_fixed_scalar(e[1], fmt))
        else:
            value = _apply(e[0], [go(a) for a in e[1:]], fmt, ops)
        memo[key] = value
        return value

    return go(expr)


def _sigmoid(x: Any, fmt: FixedFormat, ops: Ops) -> Any:
    table, diff = fmt.sigmoid_table
    d = fmt.sigmoid_shift
    u = ops.where(x < 0, -x, x)  # W+1 bits: the most negative code has a magnitude
    u = ops.where(u > fmt.sigmoid_end, fmt.sigmoid_end, u)
    i = u >> d
    y = ops.lookup(table, i)
    if d:
        dy, frac = ops.lookup(diff, i), u & ((1 << d) - 1)
        y, dy, frac, x = ops.stage(y, dy, frac, x)  # between the ROMs and the interpolation
        # rounded (+ half before the shift): a constant into a ~(n+5)-bit adder, 0.5 LSB less error
        y = y + ((dy * frac + (1 << (d - 1))) >> d)
    else:
        y, x = ops.stage(y, x)
    return ops.clip(ops.where(x < 0, fmt.one - y, y), fmt.min, fmt.max)


def _clamp2(x: Any, fmt: FixedFormat, ops: Ops) -> Any:
    lo, hi = fmt.clamp2
    return ops.clip(x, lo, hi)


def _relu(x: Any, fmt: FixedFormat, ops: Ops) -> Any:
    return ops.clip(x, 0, fmt.max)


_OUTPUTS: dict[str, Callable[[Any, FixedFormat, Ops], Any]] = {
    "none": lambda x, fmt, ops: x,
    "clamp2": _clamp2,
    "relu": _relu,
    "sigmoid": _sigmoid,
}


def output_function(name: str, x: Any, fmt: FixedFormat, ops: Ops = NUMPY) -> Any:
    """The fixed-point output function ``name`` (of vpld_hw.fe.OUTPUT_FUNCTIONS) applied to ``x``."""
    if name not in _OUTPUTS:
        raise VpldError(
            "no fixed-point form of this output function",
            field="fe_table.output",
            value=name,
            expected="one of " + ", ".join(_OUTPUTS),
        )
    return _OUTPUTS[name](x, fmt, ops)


def fe_function(
    table: FETable, index: int, operands: Sequence[Any] | Callable[[int], Any], fmt: FixedFormat, ops: Ops = NUMPY,
    memo: dict | None = None,
) -> Any:
    """FE ``index`` of ``table`` with its output function (``index`` must name a function)."""
    return output_function(table.output, eval_expr(table.exprs[index], operands, fmt, ops, memo), fmt, ops)


def check_table(table: FETable) -> None:
    """Raise unless ``table`` has a fixed-point form (float, known output function)."""
    if table.datatype != "float":
        raise VpldError(
            "the fixed-point F-VPLD realises float FE tables",
            field="fe_table",
            value=table.name,
            expected="a float (arithmetic) FE table",
        )
    output_function(table.output, 0, FixedFormat(1, 1))  # unknown output functions fail here


def sigmoid_max_error(hw: Hardware | FixedFormat) -> float:
    """Max |fixed sigmoid - logistic| over every code of the format.

    Exhaustive up to 2**22 codes; wider formats are sampled on every code near
    the segment boundaries and a 2**20-point grid between them.
    """
    fmt = FixedFormat.of(hw)
    if fmt.width <= 22:
        x = np.arange(fmt.min, fmt.max + 1, dtype=np.int64)
    else:
        step = 1 << fmt.sigmoid_shift
        starts = np.arange(-fmt.sigmoid_end - step, fmt.sigmoid_end + 2 * step, step, dtype=np.int64)
        near = (starts[:, None] + np.arange(-3, 4)[None]).ravel()
        grid = np.linspace(-fmt.sigmoid_end - step, fmt.sigmoid_end + step, 1 << 20).astype(np.int64)
        x = np.clip(np.concatenate([near, grid, [fmt.min, fmt.max]]), fmt.min, fmt.max)
    y = _sigmoid(x, fmt, NUMPY) / fmt.one
    return float(np.max(np.abs(y - 1.0 / (1.0 + np.exp(-x / fmt.one)))))


# --------------------------------------------------------------------------- conversions


def to_fixed(x: Any, hw: Hardware | FixedFormat) -> np.ndarray:
    """Floats to codes: round to nearest (halves up), saturate to W bits. int64 array.

    +-inf saturate; NaN has no code and is an error.
    """
    fmt = FixedFormat.of(hw)
    a = np.asarray(x, dtype=np.float64)
    if np.isnan(a).any():
        idx = tuple(int(i) for i in np.argwhere(np.isnan(a))[0])
        raise VpldError(f"NaN at {list(idx)} has no fixed-point code", field="x", value=float("nan"), expected="numbers")
    scaled = np.floor(a * fmt.one + 0.5)
    return np.clip(scaled, fmt.min, fmt.max).astype(np.int64)


def from_fixed(codes: Any, hw: Hardware | FixedFormat) -> np.ndarray:
    """Codes to their values, ``code / 2**n`` (exact in float64 for W <= 32)."""
    fmt = FixedFormat.of(hw)
    return np.asarray(codes, dtype=np.float64) / fmt.one


# --------------------------------------------------------------------------- the soft model

_CHUNK_ELEMENTS = 4_000_000  # signal-buffer elements per chunk of configurations (32 MB of int64)


class FixedVPLD:
    """The bit-exact soft model of the fixed-point hardware F-VPLD (Evaluator protocol on codes).

    ``evaluate(configs [P, n_fabs, muxes+1], inputs [N, inputs] int codes) ->
    [P, N, outputs]`` int32 codes. Vectorised numpy: within a layer all
    (configuration, FAB) pairs with the same FE code are evaluated in one pass
    over the vectors, so the cost is one function per FAB, not the whole table.
    """

    backend = "fixed"

    def __init__(self, arch: Architecture) -> None:
        if arch.datatype != "float" or not arch.hardware.fixed:
            raise VpldError(
                "the fixed-point F-VPLD realises float architectures",
                source=arch.source,
                field="vpld.datatype",
                value=arch.datatype,
                expected="'float' (with [hardware] qformat, default Q4.11)",
            )
        check_table(arch.table)
        from .soft.vpld import fab_sources

        self.arch = arch
        self.fmt = FixedFormat.of(arch.hardware)
        self.dtype = np.dtype(np.int32)
        self.fab_src = fab_sources(arch)
        self._used = [sorted(_variables(e)) for e in arch.table.exprs]

    def __repr__(self) -> str:
        return f"FixedVPLD({self.arch.name!r}, {self.fmt.qformat})"

    def check_codes(self, inputs: Any, field: str = "inputs") -> np.ndarray:
        """Validate an input batch of codes ``[N, inputs]``, returned as int64."""
        a = np.asarray(inputs)
        if a.ndim != 2 or a.shape[1] != self.arch.inputs:
            raise VpldError(
                field=f"{field}.shape", value=tuple(a.shape),
                expected=f"[N, {self.arch.inputs}] (N input vectors of {self.arch.name})",
            )
        if a.dtype.kind not in "iu":
            raise VpldError(
                field=f"{field}.dtype", value=str(a.dtype),
                expected=f"integer {self.fmt.qformat} codes (convert floats with vpld_hw.fixed.to_fixed)",
            )
        bad = (a < self.fmt.min) | (a > self.fmt.max)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise VpldError(
                field=f"{field}[{i}][{j}]", value=int(a[i, j]),
                expected=f"a {self.fmt.width}-bit code {self.fmt.min}..{self.fmt.max} ({self.fmt.qformat})",
            )
        return a.astype(np.int64)

    def evaluate(self, configs: Any, inputs: Any) -> np.ndarray:
        arch = self.arch
        cfg = check_configs(arch, configs, strict=False)
        if cfg.ndim == 2:
            cfg = cfg[None]
        x = self.check_codes(inputs)
        P, N = cfg.shape[0], x.shape[0]
        rows = 1 + arch.inputs + arch.n_fabs
        out = np.empty((P, N, arch.outputs), dtype=np.int32)
        chunk = max(1, _CHUNK_ELEMENTS // max(1, rows * N))
        for p0 in range(0, P, chunk):
            out[p0 : p0 + chunk] = self._run(cfg[p0 : p0 + chunk], x)
        return out

    def _run(self, cfg: np.ndarray, x: np.ndarray) -> np.ndarray:
        arch, fmt, table = self.arch, self.fmt, self.arch.table
        P, N, K = cfg.shape[0], x.shape[0], arch.muxes
        n_in = arch.inputs
        # signal rows as in vpld_hw.soft.codegen: 0 = constant 0, then inputs, then FABs
        sig = np.zeros((P, 1 + n_in + arch.n_fabs, N), dtype=np.int64)
        sig[:, 1 : 1 + n_in, :] = x.T[None]
        for lo, hi in zip(arch.layer_start[:-1], arch.layer_start[1:]):
            lam = cfg[:, lo:hi, K]
            for g in np.unique(lam).tolist():
                if g >= table.size:
                    continue  # FE codes without a function output 0 (rows start at 0)
                pp, ff = np.nonzero(lam == g)
                ff = ff + lo
                base, count = self.fab_src[ff, 0], self.fab_src[ff, 1]

                def operand(j: int, pp=pp, ff=ff, base=base, count=count) -> np.ndarray:
                    s = cfg[pp, ff, j]
                    return sig[pp, np.where(s < count, base + s, 0), :]

                sig[pp, 1 + n_in + ff, :] = fe_function(table, g, operand, fmt)
        first = 1 + n_in + arch.n_fabs - arch.outputs
        return sig[:, first:, :].transpose(0, 2, 1).astype(np.int32)


def _variables(expr: Expr) -> set[int]:
    if expr[0] == "var":
        return {expr[1]}
    if expr[0] == "const":
        return set()
    return set().union(*(_variables(e) for e in expr[1:]))


# --------------------------------------------------------------------------- drift report


def drift(arch: Architecture, configs: Any, x_float: Any, dtype: Any = np.float64) -> dict:
    """How far the fixed-point F-VPLD (inputs quantised) drifts from the float F-VPLD.

    Both evaluate ``configs`` [P, n_fabs, muxes+1] on ``x_float`` [N, inputs];
    the float model (``vpld_hw.soft``, ``dtype``) gets the inputs as given, the
    fixed model gets :func:`to_fixed` of them. Errors are over the P*N*outputs
    outputs whose float value is finite (the float model can overflow to inf or
    NaN where the fixed one saturates; ``nonfinite_float`` counts those).

    * ``sign_flip_fraction``: outputs on the other side of the decision
      threshold (``threshold``: 0.5 for a sigmoid table, else 0), i.e.
      ``(float > t) != (fixed > t)``; ``resolvable_sign_flip_fraction`` counts
      only those whose float value is at least one LSB from ``t`` (nearer ones
      the format cannot resolve: quantising the float output alone flips them);
    * ``argmax_change_fraction``: over the P*N output vectors (all finite),
      those whose first maximal output differs (None for one output);
    * ``saturated_fraction``: fixed outputs at the format's min or max code
      (the float result was probably outside the range).
    """
    from .evaluator import check_inputs
    from .soft import compile as soft_compile

    model = FixedVPLD(arch)
    fmt = model.fmt
    cfg = check_configs(arch, configs, strict=False)
    if cfg.ndim == 2:
        cfg = cfg[None]
    x = check_inputs(arch, x_float, dtype=np.float64, field="x_float")
    xq = to_fixed(x, fmt)
    y_float = soft_compile(arch, dtype).evaluate(cfg, x.astype(dtype)).astype(np.float64)
    y_codes = model.evaluate(cfg, xq)
    y_fixed = from_fixed(y_codes, fmt)
    finite = np.isfinite(y_float)
    err = np.abs(y_fixed - y_float)[finite]
    t = 0.5 if arch.table.output == "sigmoid" else 0.0
    flips = ((y_float > t) != (y_fixed > t))[finite]
    resolvable = flips & (np.abs(y_float - t)[finite] >= fmt.lsb)
    argmax = None
    if arch.outputs > 1:
        rows = finite.all(axis=2)
        changed = np.argmax(y_float, axis=2) != np.argmax(y_fixed, axis=2)
        argmax = float(changed[rows].mean()) if rows.any() else None
    in_range = (x >= fmt.min / fmt.one) & (x <= fmt.max / fmt.one)
    return {
        "arch": arch.name,
        "qformat": fmt.qformat,
        "lsb": fmt.lsb,
        "float_dtype": np.dtype(dtype).name,
        "configs": int(cfg.shape[0]),
        "vectors": int(x.shape[0]),
        "outputs": int(arch.outputs),
        "input_max_abs_error": float(np.max(np.abs(from_fixed(xq, fmt) - x), initial=0.0)),
        "inputs_saturated_fraction": float(1.0 - in_range.mean()) if x.size else 0.0,
        "max_abs_error": float(err.max(initial=0.0)),
        "mean_abs_error": float(err.mean()) if err.size else 0.0,
        "max_abs_error_lsb": float(err.max(initial=0.0) / fmt.lsb),
        "nonfinite_float": float(1.0 - finite.mean()),
        "saturated_fraction": float(((y_codes == fmt.min) | (y_codes == fmt.max)).mean()),
        "threshold": t,
        "sign_flip_fraction": float(flips.mean()) if flips.size else 0.0,
        "resolvable_sign_flip_fraction": float(resolvable.mean()) if flips.size else 0.0,
        "argmax_change_fraction": argmax,
    }
