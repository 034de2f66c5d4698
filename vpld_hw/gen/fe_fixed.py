"""Amaranth 0.5 builder of the fixed-point FE of one FAB.

The arithmetic is not restated here: :mod:`vpld_hw.fixed` writes its rules
over a small operator set (:class:`vpld_hw.fixed.Ops`) and this module
supplies the Amaranth operators (``Mux`` for ``where``, saturation to the
W-bit range as a test of the top bits of the exact result (two comparisons for
other bounds), a ``Switch`` for ROM lookups), so the circuit is the soft model's
formula built as logic. Everything is combinational; every operation node
drives a named ``signed(W)`` signal, which keeps the Verilog readable and makes
a subexpression shared by several functions exist once.

* :func:`fixed_fe`: the reconfigurable FE. Only one function is active per
  FAB, so the multiply nodes of all functions are *bound* onto as few shared
  W x W multipliers ("slots") as the most multiply-hungry function needs
  (3 for arith21 instead of the 12 distinct products of its 21 functions),
  see :func:`multiplier_binding`. Each slot operand is a multiplexer, selected
  by ``sel``, over the distinct signals that feed it in some function.
  Product-free subexpressions are built once and shared by all functions;
  nodes downstream of a slot are shared by the functions in which they are
  the same expression of the same slots. ``sel`` then picks the function's
  result and the table's output function is applied once to it. An FE code
  with no function outputs 0 without the output function (vpld_hw.cbs).
* :func:`fixed_fe_const`: the frozen FE, the configuration a constant: only
  the chosen function and the output function are built.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from amaranth.hdl import Const, Module, Mux, Signal, Value, signed, unsigned

from ..arch import Hardware
from ..errors import VpldError
from ..fe import FETable, fe_stages_operands, multiplier_slots, products
from ..fixed import FixedFormat, Ops, check_table, eval_expr, expr_key, output_function

__all__ = ["MultiplierBinding", "fixed_fe", "fixed_fe_const", "multiplier_binding", "shared_multipliers"]


class _AmaranthOps(Ops):
    """The rules' operators as Amaranth logic in module ``m``; signals are named ``{prefix}_...``."""

    def __init__(self, m: Module, fmt: FixedFormat, prefix: str) -> None:
        self.m = m
        self.fmt = fmt
        self.prefix = prefix
        self.count = 0

    def _signal(self, shape: Any, what: str) -> Signal:
        self.count += 1
        return Signal(shape, name=f"{self.prefix}_{what}{self.count}")

    def where(self, cond, a, b):
        return Mux(cond, a, b)

    def clip(self, x, lo, hi):
        # the result lies in [lo, hi], inside the W-bit range, so taking it as W bits is exact
        x = Value.cast(x)
        if not isinstance(x, Signal):  # name the exact result: the expression (a product) is built once
            exact = self._signal(x.shape(), "exact")
            self.m.d.comb += exact.eq(x)
            x = exact
        w = self.fmt.width
        s = self._signal(signed(w), "sat")
        if (lo, hi) == (self.fmt.min, self.fmt.max) and x.shape().signed and len(x) > w:
            # saturation to the W-bit range: in range iff the bits from W-1 up are all equal, so
            # two gates on the top bits instead of two (carry-chain) comparators; else the sign decides
            top = x[w - 1 :]
            fits = top.all() | ~top.any()
            self.m.d.comb += s.eq(Mux(fits, x[:w].as_signed(), Mux(x[-1], lo, hi)))
        else:
            self.m.d.comb += s.eq(Mux(x > hi, hi, Mux(x < lo, lo, x)))
        return s

    def lookup(self, table, index):
        out = self._signal(unsigned(max(max(table).bit_length(), 1)), "rom")
        index = Value.cast(index).as_unsigned()
        with self.m.Switch(index):
            for i, v in enumerate(table[: 1 << len(index)]):  # entries the index can reach
                with self.m.Case(i):
                    self.m.d.comb += out.eq(v)
            with self.m.Default():  # unreachable: the rules keep the index within the table
                self.m.d.comb += out.eq(0)
        return out

    def const(self, code):
        return Const(code, signed(self.fmt.width))

    inner_stage = False  # set by the FE pipeline: register at Ops.stage (inside the output function)

    def stage(self, *values):
        if not self.inner_stage:
            return values
        out = []
        for v in values:
            v = Value.cast(v)
            r = self._signal(v.shape(), "stage")
            self.m.d.sync += r.eq(v)
            out.append(r)
        return tuple(out)


def _operands(table: FETable, fmt: FixedFormat, operands: Sequence[Any], name: str) -> list[Value]:
    if len(operands) != table.arity:
        raise VpldError(
            field=f"{name}.operands",
            value=len(operands),
            expected=f"{table.arity} operand signals (one per multiplexer of FE table {table.name!r})",
        )
    out = []
    for i, v in enumerate(operands):
        try:
            v = Value.cast(v)
        except TypeError:
            raise VpldError(field=f"{name}.operands[{i}]", value=v, expected="an Amaranth value") from None
        if len(v) != fmt.width:
            raise VpldError(
                field=f"{name}.operands[{i}]",
                value=f"{len(v)} bits",
                expected=f"{fmt.width} bits ({fmt.qformat}, signed)",
            )
        out.append(v.as_signed())
    return out


def _prepare(table: FETable, hw: Hardware) -> FixedFormat:
    check_table(table)
    return FixedFormat.of(hw)


# --------------------------------------------------------------------------- multiplier binding
#
# A *slot key* names a value of the shared datapath: ("var", i) and ("const", c)
# as in the expression trees, ("slot", j) the output of shared multiplier j, and
# (op, *slot keys) an add/sub/neg node of them (add operands in canonical order,
# as in vpld_hw.fixed.expr_key). A node whose key has no slot is product free and
# means the same thing in every function; a node with slots means the same thing
# under every FE code whose function produced that key, which is the only time it
# is read (by the output selection or by a slot operand multiplexer).


@dataclass(frozen=True)
class MultiplierBinding:
    """Multiply nodes of all functions of a table bound onto ``slots`` shared multipliers.

    * ``slot_of[f]``: for function ``f``, ``{expr_key of a '*' node: slot}``
      (its distinct products, numbered 0.. in dependency order, so a product
      only ever feeds a higher slot and the datapath has no loop);
    * ``operands[j]``: per operand port (0, 1) of slot ``j``, the distinct slot
      keys that feed it and the FE codes that select each, ``((key, codes), ...)``
      (commutative operands ordered to keep these lists short);
    * ``results[f]``: the slot key of function ``f``'s value.
    """

    slots: int
    slot_of: tuple[dict, ...]
    operands: tuple[tuple[tuple[tuple[Any, tuple[int, ...]], ...], ...], ...]
    results: tuple[Any, ...]

    @property
    def mux_inputs(self) -> int:
        """Total candidate signals over all slot operand ports (1 = a wire, no multiplexer)."""
        return sum(len(port) for ops in self.operands for port in ops)


def multiplier_binding(table: FETable) -> MultiplierBinding:
    """Bind the ``*`` nodes of every function of ``table`` onto the fewest shared multipliers.

    Only one function is active at a time, so the slots needed are the maximum,
    over the functions, of the distinct products in one function. Function
    ``f``'s products take slots 0, 1, ... in post-order (a chain
    ``((A*B)*C)*D`` uses slots 0, 1, 2 combinationally); the same product in
    several functions at the same position therefore lands in the same slot
    with the same operands. Derived from the parsed trees only, so user tables
    are bound the same way.
    """
    slot_of = tuple({k: j for j, k in enumerate(products(e))} for e in table.exprs)
    slots = max((len(s) for s in slot_of), default=0)
    # per slot and function: the slot keys of the product's two operands
    pairs: list[dict[int, tuple]] = [{} for _ in range(slots)]
    results = []
    for f, expr in enumerate(table.exprs):
        memo: dict = {}

        def key(e, f=f, memo=memo):
            k = expr_key(e)
            if k in memo:
                return memo[k]
            if e[0] in ("var", "const"):
                sk = e
            else:
                args = [key(a) for a in e[1:]]
                if e[0] == "mul":
                    j = slot_of[f][k]
                    pairs[j][f] = tuple(args)
                    sk = ("slot", j)
                else:
                    if e[0] == "add":
                        args.sort(key=repr)
                    sk = (e[0], *args)
            memo[k] = sk
            return sk

        results.append(key(expr))
    operands = []
    for j in range(slots):
        ports: list[dict] = [{}, {}]  # key -> codes, insertion ordered
        for f, (a, b) in pairs[j].items():
            # '*' is commutative bit for bit: put each operand where it is already a candidate
            keep = (a not in ports[0]) + (b not in ports[1])
            swap = (b not in ports[0]) + (a not in ports[1])
            if swap < keep:
                a, b = b, a
            ports[0].setdefault(a, []).append(f)
            ports[1].setdefault(b, []).append(f)
        operands.append(tuple(tuple((k, tuple(c)) for k, c in p.items()) for p in ports))
    return MultiplierBinding(slots, slot_of, tuple(operands), tuple(results))


def _select(m: Module, sel: Value, out: Signal, groups: Sequence[tuple[Any, Sequence[int]]]) -> None:
    """``out`` = the value of the group whose codes contain ``sel``; other codes are don't-care
    (they take the largest group, which becomes the ``Default``)."""
    if len(groups) == 1:
        m.d.comb += out.eq(groups[0][0])
        return
    big = max(range(len(groups)), key=lambda i: len(groups[i][1]))
    with m.Switch(sel):
        for i, (v, codes) in enumerate(groups):
            if i != big:
                with m.Case(*codes):
                    m.d.comb += out.eq(v)
        with m.Default():
            m.d.comb += out.eq(groups[big][0])


def fixed_fe(m: Module, table: FETable, hw: Hardware, sel: Value, *operands: Value, name: str = "fe",
             follow_sel: bool = False) -> Signal:
    """Build the reconfigurable fixed-point FE in ``m`` (combinational); returns its ``signed(W)`` output.

    ``operands`` are the multiplexer outputs A, B, C, D, ... (``table.arity``
    values of W bits, taken as signed); ``sel`` is the FE field of the CBS, at
    least ``ceil(log2(table.size))`` bits. ``name`` prefixes every signal; the
    shared multipliers' operands are ``{name}_mul{j}a`` / ``{name}_mul{j}b``.
    It builds :func:`multiplier_binding` ``(table).slots`` W x W multipliers
    (plus the small one of a sigmoid output function). ``follow_sel`` (with
    ``fe_stages``): ``sel`` travels down the pipeline with its operands, so the FE
    code may change every clock (a folded core's physical FAB, vpld_hw.gen.fold).
    """
    fmt = _prepare(table, hw)
    args = _operands(table, fmt, operands, name)
    sel = Value.cast(sel)
    need = (table.size - 1).bit_length()
    if len(sel) < need:
        raise VpldError(
            field=f"{name}.sel", value=f"{len(sel)} bits", expected=f"at least {need} bits for {table.size} functions"
        )
    ops = _AmaranthOps(m, fmt, name)
    bind = multiplier_binding(table)
    if hw.fe_stages:
        return _fixed_fe_staged(m, table, fmt, args, sel, ops, bind, hw.fe_stages, name, follow_sel)
    nodes: dict = {}

    def value(sk):
        """The signal of slot key ``sk`` (each node built once, by the same rules as the soft model)."""
        if sk in nodes:
            return nodes[sk]
        if sk[0] in ("var", "const"):
            v = eval_expr(sk, args, fmt, ops)
        elif sk[0] == "slot":
            raise AssertionError(f"slot {sk[1]} read before it was built")  # post-order binding prevents this
        else:
            ins = [value(a) for a in sk[1:]]
            v = eval_expr((sk[0], *(("var", i) for i in range(len(ins)))), ins, fmt, ops)
        nodes[sk] = v
        return v

    for j, ports in enumerate(bind.operands):
        port_sigs = []
        for p, groups in zip("ab", ports):
            s = Signal(signed(fmt.width), name=f"{name}_mul{j}{p}")
            _select(m, sel, s, [(value(k), codes) for k, codes in groups])
            port_sigs.append(s)
        nodes[("slot", j)] = eval_expr(("mul", ("var", 0), ("var", 1)), port_sigs, fmt, ops)
    groups: dict = {}
    for f, sk in enumerate(bind.results):
        groups.setdefault(sk, []).append(f)
    results = [(value(sk), codes) for sk, codes in groups.items()]  # built outside the Switch: unconditional
    v = Signal(signed(fmt.width), name=f"{name}_v")
    with m.Switch(sel):
        for r, codes in results:
            with m.Case(*codes):
                m.d.comb += v.eq(r)
        if table.size < (1 << len(sel)):
            with m.Default():
                m.d.comb += v.eq(0)
    y = Signal(signed(fmt.width), name=f"{name}_y")
    f = output_function(table.output, v, fmt, ops)
    if table.size < (1 << len(sel)):
        m.d.comb += y.eq(Mux(sel < table.size, f, 0))  # codes without a function: 0, no output function
    else:
        m.d.comb += y.eq(f)
    return y


def fixed_fe_const(m: Module, table: FETable, hw: Hardware, fn_index: int, *operands: Value, name: str = "fe") -> Signal:
    """Build the frozen FE for FE code ``fn_index`` (only that function); returns its ``signed(W)`` output.

    A code ``>= table.size`` (an out-of-range CBS field) builds the constant 0.
    """
    fmt = _prepare(table, hw)
    args = _operands(table, fmt, operands, name)
    if not isinstance(fn_index, int) or isinstance(fn_index, bool) or fn_index < 0:
        raise VpldError(field=f"{name}.fn_index", value=fn_index, expected="a non-negative FE code")
    y = Signal(signed(fmt.width), name=f"{name}_y")
    if fn_index >= table.size:
        m.d.comb += y.eq(0)
        return y
    ops = _AmaranthOps(m, fmt, name)
    if hw.fe_stages:
        m.d.comb += y.eq(_fixed_fe_const_staged(m, table, fmt, args, fn_index, ops, hw.fe_stages, name))
        return y
    m.d.comb += y.eq(output_function(table.output, eval_expr(table.exprs[fn_index], args, fmt, ops), fmt, ops))
    return y


# --------------------------------------------------------------------------- the FE pipeline
#
# ``[hardware] fe_stages = N`` (vpld_hw.arch.Hardware): a balanced pipeline of exactly N
# clocks inside the FE. The saturated output of shared multiplier j is registered when
# j < N (slots are numbered in each function's post-order, so along any dependency
# chain slot numbers rise and a chain crosses at most N of these registers); with
# N = slots + 1 the function's value before the output function is registered too, and with
# N = slots + 2 (sigmoid tables only) also the sigmoid's ROM outputs, its interpolation
# fraction and its operand, before the interpolation (vpld_hw.fixed.Ops.stage); at the
# deepest setting (vpld_hw.fe.fe_stages_max) also the FE's operands, the FAB's multiplexer
# outputs.
# Every value has a *stage* (registers behind it, constants none); an operation reads
# its operands delayed to the latest of their stages (shift registers, shared per value
# and stage), and the output is padded to stage N. A value needed later than it is ready
# (a result or a multiplier operand) is built as late as possible, a register behind each node
# with a clock to spare (``late`` in _fixed_fe_staged). So every path from the operands to
# the output crosses exactly N registers: the FE is f(operands N clocks ago) for every
# function, one vector per clock, with the same values as the combinational FE.
# The FE code (``sel``) is not delayed: like the layer registers, a configuration
# change takes effect at every stage at once (the driver waits LATENCY clocks).


class _Stages:
    """Stage bookkeeping and delay registers of a balanced FE pipeline in module ``m``."""

    def __init__(self, m: Module, width: int, prefix: str) -> None:
        self.m, self.width, self.prefix = m, width, prefix
        self.stage: dict[int, tuple[Any, int | None]] = {}  # id -> (value kept alive, stage)
        self.delayed: dict[tuple[int, int], Signal] = {}
        self.count = 0

    def put(self, v: Any, stage: int | None) -> Any:
        self.stage[id(v)] = (v, stage)
        return v

    def of(self, v: Any) -> int | None:
        if isinstance(v, Const):
            return None
        return self.stage[id(v)][1]

    def level(self, values: Sequence[Any]) -> int:
        return max((s for s in map(self.of, values) if s is not None), default=0)

    def register(self, v: Any, name: str) -> Signal:
        r = Signal(signed(self.width), name=f"{self.prefix}_{name}")
        self.m.d.sync += r.eq(v)
        return r

    def at(self, v: Any, want: int) -> Any:
        """``v`` delayed to stage ``want`` (a constant is the same at every stage)."""
        have = self.of(v)
        if have is None or have == want:
            return v
        assert have < want, "a value read before it exists"
        key = (id(v), want)
        if key not in self.delayed:
            self.count += 1
            self.delayed[key] = self.put(self.register(self.at(v, want - 1), f"d{self.count}"), want)
        return self.delayed[key]


def _staged_operands(st: _Stages, table: FETable, args: list, stages: int) -> list:
    """The FE's operands (the FAB's multiplexer outputs) at stage 0, or registered (stage 1) at
    the deepest setting, :func:`vpld_hw.fe.fe_stages_max`."""
    if stages < fe_stages_operands(table):
        return [st.put(a, 0) for a in args]
    return [st.put(st.register(a, f"op{i}"), 1) for i, a in enumerate(args)]


def _node(st: _Stages, op: str, ins: list, fmt: FixedFormat, ops: _AmaranthOps) -> tuple[Any, int]:
    """One add/sub/neg/mul node at the latest stage of its operands (the soft model's rule)."""
    s = st.level(ins)
    ins = [st.at(x, s) for x in ins]
    return eval_expr((op, *(("var", i) for i in range(len(ins)))), ins, fmt, ops), s


def _finish(m: Module, st: _Stages, table: FETable, fmt: FixedFormat, ops: _AmaranthOps, v: Any, s: int,
            stages: int, valid: Any) -> Signal:
    """Register the value when ``stages`` passes the multipliers, apply the output function,
    pad to ``stages`` clocks; ``valid(stage)`` (the FE code names a function, as seen at that
    stage) else 0, or ``None``: always valid."""
    slots = multiplier_slots(table)
    if stages > slots:
        v, s = st.put(st.register(v, "vq"), s + 1), s + 1
    # the sigmoid's ROM outputs, fraction and operand, registered before the interpolation
    ops.inner_stage = table.output == "sigmoid" and stages > slots + 1
    f = output_function(table.output, v, fmt, ops)
    if ops.inner_stage:
        s += 1
    ops.inner_stage = False
    assert s <= stages, f"stage {s} past {stages}"
    y = Signal(signed(fmt.width), name=f"{st.prefix}_f")
    m.d.comb += y.eq(f if valid is None else Mux(valid(s), f, 0))
    st.put(y, s)
    return st.at(y, stages)


def _fixed_fe_staged(m: Module, table: FETable, fmt: FixedFormat, args: list, sel: Value, ops: _AmaranthOps,
                     bind: MultiplierBinding, stages: int, name: str, follow_sel: bool = False) -> Signal:
    """:func:`fixed_fe` with a balanced pipeline of ``stages`` clocks (see above); with
    ``follow_sel`` the FE code is delayed to the stage of each node that reads it."""
    st = _Stages(m, fmt.width, name)
    args = _staged_operands(st, table, args, stages)
    sels = [sel]

    def sel_at(s: int) -> Value:
        if not follow_sel:
            return sel
        while len(sels) <= s:
            r = Signal(len(sel), name=f"{name}_sel{len(sels)}")
            m.d.sync += r.eq(sels[-1])
            sels.append(r)
        return sels[s]
    nodes: dict = {}

    def value(sk):
        if sk in nodes:
            return nodes[sk]
        if sk[0] == "var":
            v = args[sk[1]]  # staged by _staged_operands
        elif sk[0] == "const":
            v = st.put(eval_expr(sk, args, fmt, ops), None)
        elif sk[0] == "slot":
            raise AssertionError(f"slot {sk[1]} read before it was built")
        else:
            v, s = _node(st, sk[0], [value(a) for a in sk[1:]], fmt, ops)
            st.put(v, s)
        nodes[sk] = v
        return v

    spread: dict = {}

    def late(sk, want: int):
        """Slot key ``sk``'s value at stage ``want``, each of its nodes computed in the last clock that
        still leaves it ready (a register behind every node with a clock to spare): a chain of adds that
        the pipeline would only delay afterwards is spread over those clocks instead of one (nav2wd-lf-f:
        an operand through three saturating adds to a delay register was the critical path, 41 levels)."""
        v = value(sk)
        have = st.of(v)
        if have is None or have >= want or sk[0] in ("var", "const", "slot"):
            return st.at(v, want)
        if (sk, want) not in spread:
            u, at = _node(st, sk[0], [late(a, want - 1) for a in sk[1:]], fmt, ops)
            spread[(sk, want)] = st.at(st.put(u, at), want)
        return spread[(sk, want)]

    for j, ports in enumerate(bind.operands):
        cands = [[(value(k), codes) for k, codes in groups] for groups in ports]
        s = st.level([v for port in cands for v, _ in port])
        port_sigs = []
        for p, groups in zip("ab", ports):
            sig = Signal(signed(fmt.width), name=f"{name}_mul{j}{p}")
            _select(m, sel_at(s), sig, [(late(k, s), codes) for k, codes in groups])
            port_sigs.append(st.put(sig, s))
        if j < stages - fe_stages_operands(table):  # the multiplier's operands registered too
            port_sigs = [st.put(st.register(v, f"mul{j}{p}q"), s + 1) for p, v in zip("ab", port_sigs)]
            s += 1
        prod = eval_expr(("mul", ("var", 0), ("var", 1)), port_sigs, fmt, ops)
        if j < stages:
            prod, s = st.register(prod, f"mul{j}q"), s + 1
        nodes[("slot", j)] = st.put(prod, s)
    groups: dict = {}
    for f, sk in enumerate(bind.results):
        groups.setdefault(sk, []).append(f)
    s = st.level([value(sk) for sk in groups])
    # delayed outside the Switch: a register made inside a Case would only load under that code
    results = [(late(sk, s), codes) for sk, codes in groups.items()]
    v = Signal(signed(fmt.width), name=f"{name}_v")
    with m.Switch(sel_at(s)):
        for r, codes in results:
            with m.Case(*codes):
                m.d.comb += v.eq(r)
        if table.size < (1 << len(sel)):
            with m.Default():
                m.d.comb += v.eq(0)
    st.put(v, s)
    valid = (lambda at: sel_at(at) < table.size) if table.size < (1 << len(sel)) else None
    y = _finish(m, st, table, fmt, ops, v, s, stages, valid)
    out = Signal(signed(fmt.width), name=f"{name}_y")
    m.d.comb += out.eq(y)
    return out


def _fixed_fe_const_staged(m: Module, table: FETable, fmt: FixedFormat, args: list, fn_index: int,
                           ops: _AmaranthOps, stages: int, name: str) -> Signal:
    """:func:`fixed_fe_const` with the same pipeline: the function's products take the slots
    the reconfigurable FE binds them to, registered when their slot is below ``stages``."""
    expr = table.exprs[fn_index]
    slot = {k: j for j, k in enumerate(products(expr))}
    st = _Stages(m, fmt.width, name)
    args = _staged_operands(st, table, args, stages)
    memo: dict = {}

    def go(e):
        k = expr_key(e)
        if k in memo:
            return memo[k]
        if e[0] == "var":
            v = args[e[1]]  # staged by _staged_operands
        elif e[0] == "const":
            v = st.put(eval_expr(e, args, fmt, ops), None)
        else:
            ins = [go(a) for a in e[1:]]
            if e[0] == "mul" and slot[k] < stages - fe_stages_operands(table):  # operands registered
                s = st.level(ins)
                ins = [st.put(st.register(st.at(x, s), f"mul{slot[k]}{p}q"), s + 1) for p, x in zip("ab", ins)]
            v, s = _node(st, e[0], ins, fmt, ops)
            if e[0] == "mul" and slot[k] < stages:
                v, s = st.register(v, f"mul{slot[k]}q"), s + 1
            st.put(v, s)
        memo[k] = v
        return v

    v = go(expr)
    return _finish(m, st, table, fmt, ops, v, st.level([v]), stages, None)


def shared_multipliers(table: FETable) -> int:
    """W x W multipliers :func:`fixed_fe` builds for ``table``: the binding's slot count."""
    return multiplier_binding(table).slots
