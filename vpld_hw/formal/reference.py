"""The reference netlist: a second, deliberately simple emitter of a VPLD as behavioural Verilog.

The formal proofs (:mod:`vpld_hw.formal.prove`) compare the generated EHW
(:mod:`vpld_hw.gen`, Amaranth) with this text. The two must not share
anything but the architecture and the FE table data, so a mistake in one
is not repeated in the other: this module never imports :mod:`vpld_hw.gen`
(a test reads its imports) nor :mod:`vpld_hw.fixed`, whose rules the
generated fixed-point FEs are built from. It is written from the
specification only, as plainly as Verilog allows:

* the CBS layout: per FAB the mux fields then the FE field, LSB first, at
  :attr:`vpld_hw.arch.Architecture.fields` offsets (eq. 3.4 / 3.5, section 3.4);
* a multiplexer is a ``case`` over its selection with one branch per signal
  of the layer; a selection past the last signal reads 0 (``default``);
* a digital FE is a ``case`` over the FE code with one branch per function,
  the function written out from its expression tree with Verilog's
  ``~ & ^ |``; a code past the last function outputs 0 (``default``);
* a fixed-point FE (``[hardware] qformat`` Qm.n, W = 1 + m + n bits, two's
  complement) evaluates the expression tree node by node, each ``+``, ``-``,
  unary ``-`` and ``*`` computing its exact result in a wider register
  (``W+1`` bits for a sum, ``2W`` for a product, shifted right arithmetically
  by n: floor) and saturating it to the W-bit range by two comparisons;
  constants are rounded half up and saturated; then the table's output
  function (``none``, ``clamp2`` to [-2, 2], ``relu``, ``sigmoid``: the
  piecewise-linear ROM of docs/fixed_point.md, its entries computed here from
  the formula) is applied, except for a code past the last function, which
  outputs 0;
* layer ``l`` reads the input vector (l = 1) or layer ``l-1``'s outputs; with
  ``[hardware] pipeline = "layer"`` each layer's outputs pass through a
  register (reset to 0 by ``rst``, synchronous, active high; initial value 0),
  so the core answers after one clock per layer.

Ports, as the generated core's (so Yosys's ``miter -equiv`` pairs them by
name): ``cbs`` (the live CBS, packed), ``x`` (inputs, signal ``i`` at bits
``W*i .. W*i+W-1``), ``y`` (outputs), plus ``clk`` and ``rst`` when pipelined.
"""

from __future__ import annotations

import math
from typing import Sequence

from ..arch import Architecture
from ..errors import VpldError

__all__ = ["core_verilog", "fab_verilog", "fe_verilog", "module_name", "mux_verilog", "sigmoid_rom"]

_LOGIC = {"and": "&", "or": "|", "xor": "^"}


def module_name(arch: Architecture, what: str = "ref") -> str:
    """A Verilog identifier for ``what`` of ``arch``."""
    return f"{what}_" + "".join(c if c.isalnum() else "_" for c in arch.name).lower()


# ----------------------------------------------------------------------------- the Q format


class _Q:
    """Constants of the Q format of a fixed-point architecture, from ``[hardware]`` alone."""

    def __init__(self, arch: Architecture) -> None:
        hw = arch.hardware
        self.m, self.n = hw.int_bits, hw.frac_bits
        self.w = 1 + self.m + self.n
        self.min = -(1 << (self.w - 1))
        self.max = (1 << (self.w - 1)) - 1
        self.one = 1 << self.n

    def code(self, value: float) -> int:
        """A constant's code: round half up, saturate."""
        return min(max(math.floor(float(value) * self.one + 0.5), self.min), self.max)


def sigmoid_rom(arch: Architecture) -> tuple[int, list[int], list[int]]:
    """(d, T, D) of the fixed-point sigmoid: segment starts ``i * 2**d`` for |x| in [0, 8],
    ``T[i]`` = round(logistic(i * 2**d / 2**n) * 2**n), ``D[i] = T[i+1] - T[i]`` (0 for the last)."""
    q = _Q(arch)
    d = max(q.n - 3, 0)
    end = 8 * q.one
    count = end // (1 << d) + 1
    t = [math.floor(q.one / (1.0 + math.exp(-(i << d) / q.one)) + 0.5) for i in range(count)]
    diff = [t[i + 1] - t[i] for i in range(count - 1)] + [0]
    return d, t, diff


def _lit(value: int, width: int) -> str:
    """A signed Verilog literal of ``width`` bits."""
    return f"{width}'sd{value}" if value >= 0 else f"-{width}'sd{-value}"


def _fixed_functions(arch: Architecture) -> list[str]:
    """The saturating operators and the output function, as Verilog functions of one module."""
    q = _Q(arch)
    w, n = q.w, q.n
    lines = []

    def sat(name: str, width: int) -> None:
        lines.extend([
            f"  function signed [{w - 1}:0] {name};",
            f"    input signed [{width - 1}:0] v;",
            f"    begin",
            f"      if (v > {_lit(q.max, width)}) {name} = {_lit(q.max, w)};",
            f"      else if (v < {_lit(q.min, width)}) {name} = {_lit(q.min, w)};",
            f"      else {name} = v[{w - 1}:0];",
            f"    end",
            f"  endfunction",
        ])

    sat("sat_sum", w + 1)
    sat("sat_prod", 2 * w)
    lines.extend([
        f"  function signed [{w - 1}:0] q_add;",
        f"    input signed [{w - 1}:0] a;",
        f"    input signed [{w - 1}:0] b;",
        f"    reg signed [{w}:0] s;",
        f"    begin s = a; s = s + b; q_add = sat_sum(s); end",
        f"  endfunction",
        f"  function signed [{w - 1}:0] q_sub;",
        f"    input signed [{w - 1}:0] a;",
        f"    input signed [{w - 1}:0] b;",
        f"    reg signed [{w}:0] s;",
        f"    begin s = a; s = s - b; q_sub = sat_sum(s); end",
        f"  endfunction",
        f"  function signed [{w - 1}:0] q_neg;",
        f"    input signed [{w - 1}:0] a;",
        f"    reg signed [{w}:0] s;",
        f"    begin s = a; s = -s; q_neg = sat_sum(s); end",
        f"  endfunction",
        f"  function signed [{w - 1}:0] q_mul;",
        f"    input signed [{w - 1}:0] a;",
        f"    input signed [{w - 1}:0] b;",
        f"    reg signed [{2 * w - 1}:0] p;",
        f"    reg signed [{2 * w - 1}:0] s;",
        f"    begin p = a; s = b; p = p * s; p = p >>> {n}; q_mul = sat_prod(p); end",
        f"  endfunction",
    ])
    out = arch.table.output
    lines += [f"  function signed [{w - 1}:0] q_out;", f"    input signed [{w - 1}:0] v;"]
    if out == "none":
        lines += ["    q_out = v;"]
    elif out == "relu":
        lines += [f"    q_out = (v < {_lit(0, w)}) ? {_lit(0, w)} : v;"]
    elif out == "clamp2":
        lo, hi = max(-2 * q.one, q.min), min(2 * q.one, q.max)
        lines += [
            f"    if (v > {_lit(hi, w)}) q_out = {_lit(hi, w)};",
            f"    else if (v < {_lit(lo, w)}) q_out = {_lit(lo, w)};",
            f"    else q_out = v;",
        ]
    elif out == "sigmoid":
        d, t, diff = sigmoid_rom(arch)
        end = 8 * q.one
        u = w + 1  # |v| of the most negative code needs W+1 bits
        iw = u - d
        yb = max(max(t).bit_length(), 1) + 1  # a ROM entry plus the interpolation step
        sb = max(max(diff).bit_length(), 1)
        rb = max(yb + 2, w + 1)  # the result before saturation, signed
        lines += [
            f"    reg [{u - 1}:0] mag;",
            f"    reg [{iw - 1}:0] seg;",
            f"    reg [{yb - 1}:0] yp;",
            f"    reg [{sb - 1}:0] slope;",
            f"    reg signed [{rb - 1}:0] r;",
            f"    begin",
            f"      if (v < {_lit(0, w)}) mag = -{{v[{w - 1}], v}}; else mag = {{v[{w - 1}], v}};",
        ]
        if end < 1 << (w - 1):  # the hold at 8 (formats whose range reaches past it)
            lines += [f"      if (mag > {u}'d{end}) mag = {u}'d{end};"]
        lines += [
            f"      seg = mag >> {d};",
            f"      yp = 0; slope = 0;",
            f"      case (seg)",
        ]
        lines += [f"        {i}: begin yp = {v}; slope = {s}; end" for i, (v, s) in enumerate(zip(t, diff))
                  if i < (1 << iw)]
        lines += [
            f"        default: begin yp = 0; slope = 0; end",
            f"      endcase",
        ]
        if d:
            lines += [f"      yp = yp + ((slope * mag[{d - 1}:0] + {sb + d}'d{1 << (d - 1)}) >> {d});"]
        lines += [
            f"      if (v < {_lit(0, w)}) r = {rb}'d{q.one} - yp; else r = yp;",
            f"      if (r > {_lit(q.max, rb)}) q_out = {_lit(q.max, w)};",
            f"      else if (r < {_lit(q.min, rb)}) q_out = {_lit(q.min, w)};",
            f"      else q_out = r[{w - 1}:0];",
            f"    end",
        ]
    else:
        raise VpldError("no fixed-point form of this output function", field="fe_table.output", value=out,
                        expected="none, clamp2, relu or sigmoid")
    lines += ["  endfunction"]
    return lines


# ----------------------------------------------------------------------------- one module's body


class _Body:
    """Declarations and statements of one module, with a counter for fresh names."""

    def __init__(self, arch: Architecture) -> None:
        self.arch = arch
        self.fixed = arch.hardware.fixed
        self.w = arch.hardware.word_bits
        self.lines: list[str] = []
        self.count = 0

    def fresh(self, stem: str) -> str:
        self.count += 1
        return f"{stem}_{self.count}"

    def reg(self, name: str) -> str:
        kind = f"reg signed [{self.w - 1}:0]" if self.fixed else "reg"
        self.lines.append(f"  {kind} {name};")
        return name

    def wire(self, name: str, expr: str) -> str:
        kind = f"wire signed [{self.w - 1}:0]" if self.fixed else "wire"
        self.lines.append(f"  {kind} {name} = {expr};")
        return name

    def zero(self) -> str:
        return _lit(0, self.w) if self.fixed else "1'b0"

    # ------------------------------------------------------------------ FAB parts

    def mux(self, stem: str, sel: str, signals: Sequence[str]) -> str:
        """``case`` over ``sel``: signal s for s < len(signals), else 0."""
        out = self.reg(stem)
        self.case(out, sel, signals)
        return out

    def case(self, out: str, sel: str, values: Sequence[str]) -> None:
        """``out`` = value k when ``sel`` is k < len(values), else 0 (also the default before the case, so
        no code leaves an undefined value, even where every code has a branch)."""
        self.lines.append("  always @* begin")
        self.lines.append(f"    {out} = {self.zero()};")
        self.lines.append(f"    case ({sel})")
        for k, v in enumerate(values):
            self.lines.append(f"      {k}: {out} = {v};")
        self.lines.append(f"      default: {out} = {self.zero()};")
        self.lines.append("    endcase")
        self.lines.append("  end")

    def expr(self, e: tuple, operands: Sequence[str], memo: dict) -> str:
        """The value of expression tree ``e`` over ``operands`` (fixed point: one wire per node)."""
        if e in memo:
            return memo[e]
        op = e[0]
        if op == "var":
            text = operands[e[1]]
        elif not self.fixed:
            if op == "const":
                text = "1'b1" if e[1] else "1'b0"
            elif op == "not":
                text = f"(~{self.expr(e[1], operands, memo)})"
            else:
                text = f"({self.expr(e[1], operands, memo)} {_LOGIC[op]} {self.expr(e[2], operands, memo)})"
        elif op == "const":
            text = _lit(_Q(self.arch).code(e[1]), self.w)
        else:
            args = ", ".join(self.expr(a, operands, memo) for a in e[1:])
            text = self.wire(self.fresh(f"q_{op}"), f"q_{op}({args})")
        memo[e] = text
        return text

    def fe(self, stem: str, sel: str, operands: Sequence[str]) -> str:
        """``case`` over the FE code: each function of the table, else 0."""
        table = self.arch.table
        memo: dict = {}
        values = [self.expr(e, operands, memo) for e in table.exprs]
        pre = self.reg(f"{stem}_v" if self.fixed else stem)
        self.case(pre, sel, values)
        if not self.fixed:
            return pre
        # the output function applies to the table's codes only
        return self.wire(stem, f"({sel} < {table.size}) ? q_out({pre}) : {_lit(0, self.w)}")

    def fab(self, stem: str, layer: int, fab: int, cfg: str, cfg_base: int, signals: Sequence[str]) -> str:
        """FAB ``fab`` of ``layer``; its fields are read from ``cfg`` at their CBS offsets minus ``cfg_base``."""
        arch = self.arch
        k = arch.muxes
        first = (arch.layer_start[layer] + fab) * (k + 1)
        fields = arch.fields[first : first + k + 1]
        ops = [self.mux(f"{stem}_m{j}", self.slice(cfg, fields[j].offset - cfg_base, fields[j].width), signals)
               for j in range(k)]
        fe = fields[k]
        return self.fe(f"{stem}_y", self.slice(cfg, fe.offset - cfg_base, fe.width), ops)

    @staticmethod
    def slice(vec: str, offset: int, width: int) -> str:
        return f"{vec}[{offset + width - 1}:{offset}]"

    def signals_of(self, vec: str, count: int) -> list[str]:
        w = self.w
        if self.fixed:
            return [f"$signed({vec}[{w * i + w - 1}:{w * i}])" for i in range(count)]
        return [f"{vec}[{i}]" for i in range(count)]

    def header(self) -> list[str]:
        return _fixed_functions(self.arch) if self.fixed else []


def _concat(signals: Sequence[str]) -> str:
    return "{" + ", ".join(reversed(list(signals))) + "}"


def core_verilog(arch: Architecture, name: str | None = None) -> str:
    """The reference core of ``arch`` (reconfigurable: every configuration through ``cbs``)."""
    name = name or module_name(arch)
    b = _Body(arch)
    w = b.w
    piped = arch.hardware.pipeline == "layer"
    ports = ([] if not piped else ["input clk", "input rst"]) + [
        f"input [{arch.cbs_bits - 1}:0] cbs",
        f"input [{arch.inputs * w - 1}:0] x",
        f"output [{arch.outputs * w - 1}:0] y",
    ]
    signals = b.signals_of("x", arch.inputs)
    for layer, n in enumerate(arch.layers):
        outs = [b.fab(f"l{layer + 1}_f{i}", layer, i, "cbs", 0, signals) for i in range(n)]
        d = f"l{layer + 1}_d"
        b.lines.append(f"  wire [{n * w - 1}:0] {d} = {_concat(outs)};")
        vec = d
        if piped:
            vec = f"l{layer + 1}_q"
            b.lines.append(f"  reg [{n * w - 1}:0] {vec} = 0;")
            b.lines.append(f"  always @(posedge clk) begin")
            b.lines.append(f"    if (rst) {vec} <= 0;")
            b.lines.append(f"    else {vec} <= {d};")
            b.lines.append(f"  end")
        signals = b.signals_of(vec, n)
    b.lines.append(f"  assign y = {vec};")
    return _module(name, ports, b)


def fab_verilog(arch: Architecture, layer: int, name: str | None = None,
                ports: tuple[str, str, str] = ("cfg", "src", "y")) -> str:
    """One FAB of ``layer`` alone (combinational): its CBS slice, the layer's input signals, its output
    (ports named ``ports``, Verilog identifiers, escaped ones with their backslash); what the per-FAB
    fixed-point proofs compare."""
    if not 0 <= layer < arch.n_layers:
        raise VpldError(field="layer", value=layer, expected=f"0..{arch.n_layers - 1}")
    name = name or module_name(arch, f"ref_fab_l{layer + 1}")
    cfg, src, y = (p + " " for p in ports)  # an escaped identifier ends at a space
    b = _Body(arch)
    w = b.w
    q = arch.layer_inputs[layer]
    base = arch.fields[arch.layer_start[layer] * (arch.muxes + 1)].offset
    decl = [f"input [{arch.fab_bits[layer] - 1}:0] {cfg}", f"input [{q * w - 1}:0] {src}", f"output [{w - 1}:0] {y}"]
    out = b.fab("f", layer, 0, cfg, base, b.signals_of(src, q))
    b.lines.append(f"  assign {y} = {out};")
    return _module(name, decl, b)


def mux_verilog(arch: Architecture, layer: int, name: str | None = None) -> str:
    """The multiplexers of one FAB of ``layer`` alone: ``cfg`` (its CBS slice), ``src`` (the layer's
    signals), ``m`` (mux ``j``'s output at bits ``W*j ..``); the FE field plays no part."""
    if not 0 <= layer < arch.n_layers:
        raise VpldError(field="layer", value=layer, expected=f"0..{arch.n_layers - 1}")
    name = name or module_name(arch, f"ref_mux_l{layer + 1}")
    b = _Body(arch)
    w, k = b.w, arch.muxes
    q = arch.layer_inputs[layer]
    first = arch.layer_start[layer] * (k + 1)
    fields = arch.fields[first : first + k]
    base = fields[0].offset
    ports = [f"input [{arch.fab_bits[layer] - 1}:0] cfg", f"input [{q * w - 1}:0] src", f"output [{k * w - 1}:0] m"]
    signals = b.signals_of("src", q)
    outs = [b.mux(f"m{j}", b.slice("cfg", f.offset - base, f.width), signals) for j, f in enumerate(fields)]
    b.lines.append(f"  assign m = {_concat(outs)};")
    return _module(name, ports, b)


def fe_verilog(arch: Architecture, code: int, name: str | None = None) -> str:
    """FE function ``code`` of the table alone: inputs ``a``, ``b``, ... (one per multiplexer), output ``y``
    (a code past the table outputs 0)."""
    if not isinstance(code, int) or not 0 <= code < (1 << arch.fe_bits):
        raise VpldError(field="code", value=code, expected=f"an FE code 0..{(1 << arch.fe_bits) - 1}")
    name = name or module_name(arch, f"ref_fe{code}")
    b = _Body(arch)
    w = b.w
    names = [chr(ord("a") + j) for j in range(arch.muxes)]
    ports = [f"input [{w - 1}:0] {v}" for v in names] + [f"output [{w - 1}:0] y"]
    ops = [f"$signed({v})" if b.fixed else v for v in names]
    if code >= arch.table.size:
        out = b.zero()
    else:
        value = b.expr(arch.table.exprs[code], ops, {})
        out = f"q_out({value})" if b.fixed else value
    b.lines.append(f"  assign y = {out};")
    return _module(name, ports, b)


def _module(name: str, ports: list[str], b: _Body) -> str:
    head = [f"// Reference {b.arch.name}: written by vpld_hw.formal.reference from the architecture and FE table only.",
            f"module {name} (", ",\n".join(f"  {p}" for p in ports), ");"]
    return "\n".join(head + b.header() + b.lines + ["endmodule", ""])
