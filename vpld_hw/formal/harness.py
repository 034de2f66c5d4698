"""The driver's access sequence as a Verilog bus master, for the bounded proofs of the bus tops.

A bus top cannot be compared with the reference core port by port: its
inputs are a protocol. What the proof states instead is what a driver sees.
:func:`bus_harness` writes a module ``bus_check`` that instantiates the
generated top (``vpld-hw gen --bus ...``, unchanged) and the reference core,
takes a CBS, an input vector and a word of filler bits as free values (held
from the first clock on), and runs the board driver's sequence through the
real bus, clock by clock, following every handshake:

1. one clock of reset;
2. AXI3 / Avalon-MM: write every CBS word to the shadow CBS, write CONTROL = 1
   (commit), write a free word to CBS word 0 (the shadow changes after the
   commit; the live CBS must not), write every IN word, read every OUT word;
   the bits a register does not hold (above a CBS word's or an IN word's
   width, CONTROL's bits 31..1) carry free filler bits, the AXI IDs and the
   ``lock``/``cache``/``prot`` fields are free too;
3. PIO: drive ``pio_cbs`` with the CBS, raise ``pio_commit`` for one clock,
   then drive ``pio_cbs`` with free values at every clock; drive ``pio_x``
   with the inputs.

Two modes:

* ``end-to-end``: the top holds its generated core; ``trigger`` rises if any
  response is not OKAY, if a read word is not the reference core's output word
  for the free CBS and inputs (digital: 32 signals per word, zero above the
  last; fixed point: one signal per word, sign-extended), if PIO's ``pio_y``
  differs from the reference's outputs in any clock from LATENCY clocks after
  the commit to the end, or if the sequence has not finished by the last clock
  (so a hung bus cannot pass). Every clock of the proof holds a copy of both
  cores, so it is slow.
* ``transparent``: the top's core module is replaced by a stub whose output is
  free in every clock (``$anyseq``), and the harness watches the stub's ports
  (``probe_*``, connected after flattening): ``trigger`` rises if a response is
  not OKAY, if the core's CBS and inputs are not the free CBS and inputs (or
  its reset is high) in each of the LATENCY+1 clocks before a read samples its
  output, if a read word is not the word of the core's output in the clock
  before the read beat (``read_stages`` 1 or 2: two clocks before; PIO: ``pio_y`` is not the core's output, from LATENCY
  clocks after the commit on), or if the sequence has not finished in time.
  With the core proof (the generated core equals the reference for every
  input sequence) this gives the end-to-end claim, at the cost of the bus logic
  alone.

``sat -seq N -prove trigger 0`` then proves the claim for every CBS bit pattern
and every input vector over the clocks of this one sequence.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..arch import Architecture
from ..gen.regmap import RegMap

__all__ = ["Harness", "bus_harness"]


MODES = ("transparent", "end-to-end")


@dataclass(frozen=True)
class Harness:
    text: str  # Verilog of module bus_check
    steps: int  # clocks the bounded proof must cover
    ops: tuple[str, ...]  # what each operation of the sequence is (for reports)
    probes: tuple[str, ...] = ()  # transparent mode: the undriven probe wires (probe_cbs, probe_x, probe_y[, probe_rst])


def _bits(n: int) -> int:
    return max(1, (n - 1).bit_length())


def bus_harness(arch: Architecture, rm: RegMap, dut: str, ref: str, mode: str = "transparent") -> Harness:
    """``bus_check`` for ``rm.bus`` around the top module ``dut`` and (end-to-end) the combinational
    reference ``ref``."""
    if mode not in MODES:
        raise ValueError(mode)
    if rm.bus == "pio":
        return _pio(arch, rm, dut, ref, mode)
    return _mapped(arch, rm, dut, ref, mode)


def _ports(arch: Architecture) -> tuple[int, int, int]:
    w = arch.hardware.word_bits
    return arch.cbs_bits, arch.inputs * w, arch.outputs * w


def _head(arch: Architecture, ref: str, extra_out: list[str], mode: str, read_stages: int = 0) -> list[str]:
    cb, xb, yb = _ports(arch)
    if mode == "transparent":
        lat = arch.latency
        # a staged read (read_stages) registers the output that many clocks earlier: y_prev is the
        # output 1 + read_stages clocks before, through y_prev0 ..
        delayed = [*(f"y_prev{i}" for i in range(read_stages)), "y_prev"]
        check = [
            f"  wire [{cb - 1}:0] probe_cbs;",
            f"  wire [{xb - 1}:0] probe_x;",
            f"  wire [{yb - 1}:0] probe_y;",
            *(["  wire probe_rst;"] if lat else []),
            "  assign y_ref = y_prev;  // (not probe_y: the probes are connected after flattening)",
            "  wire match = step != 0 && probe_cbs == cbs_q && probe_x == x_q" + (" && !probe_rst;" if lat else ";"),
            "  reg [15:0] stable = 0;  // consecutive clocks, up to the last one, in which the core saw the free values",
            "  always @(posedge clk) stable <= !match ? 16'd0 : stable == 16'hffff ? stable : stable + 16'd1;",
            *(f"  reg [{yb - 1}:0] {d} = 0;" for d in delayed),
            *(f"  always @(posedge clk) {d} <= {src};" for d, src in zip(delayed, ["probe_y", *delayed])),
        ]
    else:
        check = [f"  {ref} reference (.cbs(cbs_q), .x(x_q), .y(y_ref));"]
    return [
        "// The driver's access sequence (vpld_hw.formal.harness): free CBS, inputs and filler bits.",
        "module bus_check (",
        "  input clk,",
        f"  input [{cb - 1}:0] cbs_in,",
        f"  input [{xb - 1}:0] x_in,",
        "  input [63:0] junk_in,",
        *[f"  {p}," for p in extra_out],
        f"  output [{yb - 1}:0] y_ref,",
        "  output trigger",
        ");",
        "  reg [15:0] step = 0;",
        "  always @(posedge clk) if (step != 16'hffff) step <= step + 16'd1;",
        f"  reg [{cb - 1}:0] cbs_q;",
        f"  reg [{xb - 1}:0] x_q;",
        "  reg [63:0] junk_q;",
        "  always @(posedge clk) if (step == 0) begin cbs_q <= cbs_in; x_q <= x_in; junk_q <= junk_in; end",
        "  wire rst = step == 0;",
        *check,
    ]


def _word(vec: str, lo: int, width: int, fill: str) -> str:
    """32 bits: ``vec[lo +: width]`` with ``fill`` (32 - width bits) above."""
    if width >= 32:
        return f"{vec}[{lo + 31}:{lo}]"
    return f"{{{fill}, {vec}[{lo + width - 1}:{lo}]}}"


def _mapped(arch: Architecture, rm: RegMap, dut: str, ref: str, mode: str) -> Harness:
    fixed = arch.hardware.fixed
    w = arch.hardware.word_bits
    latency = arch.latency
    ops: list[tuple[bool, int, str, str, int]] = []  # (write, byte address, data, expected, out index)
    names: list[str] = []

    def filler(n: int) -> str:
        return f"junk_q[{n - 1}:0]"

    for r in rm.registers:
        if r.group == "cbs":
            k = (r.offset - rm.cbs_base) >> 2
            ops.append((True, r.offset, _word("cbs_q", 32 * k, r.width, filler(32 - r.width)), "", -1))
            names.append(f"write {r.name}")
    ops.append((True, rm["CONTROL"].offset, "{junk_q[31:1], 1'b1}", "", -1))
    names.append("write CONTROL = 1 (commit)")
    first_cbs = min(r.offset for r in rm.registers if r.group == "cbs")
    ops.append((True, first_cbs, "junk_q[63:32]", "", -1))
    names.append("write a free word to CBS0 (after the commit)")
    for r in rm.registers:
        if r.group == "in":
            k = (r.offset - rm.in_base) >> 2
            lo = k * w if fixed else 32 * k
            ops.append((True, r.offset, _word("x_q", lo, r.width, filler(32 - r.width)), "", -1))
            names.append(f"write {r.name}")
    outs = [r for r in rm.registers if r.group == "out"]
    y = "y_ref" if mode == "end-to-end" else "y_prev"  # transparent: the core's output one clock before the beat
    for i, r in enumerate(outs):
        k = (r.offset - rm.out_base) >> 2
        if fixed:
            expect = f"{{{{{32 - w}{{{y}[{k * w + w - 1}]}}}}, {y}[{k * w + w - 1}:{k * w}]}}"
        else:
            expect = _word(y, 32 * k, r.width, f"{32 - r.width}'d0")
        ops.append((False, r.offset, "32'd0", expect, i))
        names.append(f"read {r.name}")
    n_ops = len(ops)
    ow = _bits(n_ops + 1)
    ab = rm.addr_bits
    writes = sum(o[0] for o in ops)
    stages = arch.hardware.read_stages
    # a staged write (write_stages) holds the read after it one clock more
    steps = 3 * writes + (3 + latency + stages + arch.hardware.write_stages) * (n_ops - writes) + latency + 6
    # read_stages 1 and 2 alike register the output one clock before the read data (2 registers the address first)
    lines = _head(arch, ref, [f"output [{32 * len(outs) - 1}:0] got", "output done", "output [3:0] why"], mode,
                  min(stages, 1))
    lines += [
        f"  reg [{ow - 1}:0] op = 0;",
        "  reg [1:0] ph = 0;",
        "  reg bad = 0;",
        "  reg k_write;",
        f"  reg [{ab - 1}:0] k_addr;",
        "  reg [31:0] k_data;",
        "  reg [31:0] k_expect;",
        "  always @* begin",
        f"    k_write = 1'b0; k_addr = {ab}'d0; k_data = 32'd0; k_expect = 32'd0;",
        "    case (op)",
    ]
    for i, (wr, addr, data, expect, _) in enumerate(ops):
        if wr:
            lines.append(f"      {i}: begin k_write = 1'b1; k_addr = {ab}'d{addr}; k_data = {data}; end")
        else:
            lines.append(f"      {i}: begin k_addr = {ab}'d{addr}; k_expect = {expect}; end")
    lines += [
        "      default: ;",
        "    endcase",
        "  end",
        f"  wire active = (step != 0) && (op < {ow}'d{n_ops});",
        f"  assign done = op == {ow}'d{n_ops};",
    ]
    if rm.bus == "axi":
        lines += _axi(dut, ab)
    else:
        lines += _avalon(dut, ab)
    unsettled = f"rd_beat && stable <= 16'd{latency + stages}" if mode == "transparent" else "1'b0"
    lines += [
        f"  wire unsettled = {unsettled};  // the core's inputs were not the free values long enough",
        "  wire bad_now = bad_resp || bad_data || unsettled;",
        "  reg [3:0] why_q = 0;",
        "  always @(posedge clk) why_q <= why_q | {1'b0, unsettled, bad_data, bad_resp};",
        f"  assign why = why_q | {{step == 16'd{steps - 1} && !done, unsettled, bad_data, bad_resp}};",
    ]
    for i, (wr, *_rest) in enumerate(ops):
        if not wr:
            j = ops[i][4]
            lines.append(f"  reg [31:0] got{j} = 0;")
            lines.append(f"  always @(posedge clk) if (rd_beat && op == {ow}'d{i}) got{j} <= rd_data;")
    lines.append("  assign got = {" + ", ".join(f"got{j}" for j in reversed(range(len(outs)))) + "};")
    lines += [
        "  always @(posedge clk) if (bad_now) bad <= 1'b1;",
        f"  assign trigger = bad_now | bad | (step == 16'd{steps - 1} && !done);",
        "endmodule",
        "",
    ]
    return Harness("\n".join(lines), steps, tuple(names), _probes(arch, mode))


def _probes(arch: Architecture, mode: str) -> tuple[str, ...]:
    if mode != "transparent":
        return ()
    return ("probe_cbs", "probe_x", "probe_y") + (("probe_rst",) if arch.latency else ())


def _axi(dut: str, ab: int) -> list[str]:
    return [
        "  wire awready, wready, bvalid, arready, rvalid, rlast;",
        "  wire [1:0] bresp, rresp;",
        "  wire [11:0] bid, rid;",
        "  wire [31:0] rd_data;",
        f"  {dut} dut (",
        "    .clk(clk), .rst(rst),",
        "    .s_axi_awid(junk_q[43:32]), .s_axi_awaddr(k_addr), .s_axi_awlen(4'd0), .s_axi_awsize(3'd2),",
        "    .s_axi_awburst(2'd1), .s_axi_awlock(junk_q[45:44]), .s_axi_awcache(junk_q[49:46]),",
        "    .s_axi_awprot(junk_q[52:50]), .s_axi_awvalid(active && k_write && ph == 2'd0), .s_axi_awready(awready),",
        "    .s_axi_wid(junk_q[43:32]), .s_axi_wdata(k_data), .s_axi_wstrb(4'hf), .s_axi_wlast(1'b1),",
        "    .s_axi_wvalid(active && k_write && ph == 2'd1), .s_axi_wready(wready),",
        "    .s_axi_bid(bid), .s_axi_bresp(bresp), .s_axi_bvalid(bvalid), .s_axi_bready(active && k_write && ph == 2'd2),",
        "    .s_axi_arid(junk_q[63:52]), .s_axi_araddr(k_addr), .s_axi_arlen(4'd0), .s_axi_arsize(3'd2),",
        "    .s_axi_arburst(2'd1), .s_axi_arlock(junk_q[45:44]), .s_axi_arcache(junk_q[49:46]),",
        "    .s_axi_arprot(junk_q[52:50]), .s_axi_arvalid(active && !k_write && ph == 2'd0), .s_axi_arready(arready),",
        "    .s_axi_rid(rid), .s_axi_rdata(rd_data), .s_axi_rresp(rresp), .s_axi_rlast(rlast),",
        "    .s_axi_rvalid(rvalid), .s_axi_rready(active && !k_write && ph == 2'd1)",
        "  );",
        "  wire rd_beat = active && !k_write && ph == 2'd1 && rvalid;",
        "  wire bad_resp = (active && k_write && ph == 2'd2 && bvalid && bresp != 2'd0) || (rd_beat && rresp != 2'd0);",
        "  wire bad_data = rd_beat && rd_data != k_expect;",
        "  always @(posedge clk) if (active) begin",
        "    if (k_write) begin",
        "      if (ph == 2'd0 && awready) ph <= 2'd1;",
        "      if (ph == 2'd1 && wready) ph <= 2'd2;",
        "      if (ph == 2'd2 && bvalid) begin ph <= 2'd0; op <= op + 1'b1; end",
        "    end else begin",
        "      if (ph == 2'd0 && arready) ph <= 2'd1;",
        "      if (ph == 2'd1 && rvalid) begin ph <= 2'd0; op <= op + 1'b1; end",
        "    end",
        "  end",
    ]


def _avalon(dut: str, ab: int) -> list[str]:
    return [
        "  wire waitrequest, readdatavalid, writeresponsevalid;",
        "  wire [1:0] response;",
        "  wire [31:0] rd_data;",
        f"  {dut} dut (",
        "    .clk(clk), .rst(rst),",
        f"    .s_avalon_address(k_addr[{ab - 1}:2]), .s_avalon_read(active && !k_write && ph == 2'd0),",
        "    .s_avalon_write(active && k_write && ph == 2'd0), .s_avalon_writedata(k_data), .s_avalon_byteenable(4'hf),",
        "    .s_avalon_readdata(rd_data), .s_avalon_readdatavalid(readdatavalid), .s_avalon_waitrequest(waitrequest),",
        "    .s_avalon_response(response), .s_avalon_writeresponsevalid(writeresponsevalid)",
        "  );",
        "  wire rd_beat = active && !k_write && ph == 2'd1 && readdatavalid;",
        "  wire bad_resp = (active && k_write && ph == 2'd1 && writeresponsevalid && response != 2'd0)",
        "               || (rd_beat && response != 2'd0);",
        "  wire bad_data = rd_beat && rd_data != k_expect;",
        "  always @(posedge clk) if (active) begin",
        "    if (ph == 2'd0 && !waitrequest) ph <= 2'd1;",
        "    if (ph == 2'd1 && (k_write ? writeresponsevalid : readdatavalid)) begin ph <= 2'd0; op <= op + 1'b1; end",
        "  end",
    ]


def _pio(arch: Architecture, rm: RegMap, dut: str, ref: str, mode: str) -> Harness:
    cb, xb, yb = _ports(arch)
    latency = arch.latency
    first = 3 + latency  # the commit's rising edge is in clock 2; the live CBS is loaded at its end
    steps = first + 3
    lines = _head(arch, ref, [f"input [{cb - 1}:0] cbs_free", f"output [{yb - 1}:0] pio_y"], mode)
    lines += [
        "  wire [31:0] pio_id;",
        f"  {dut} dut (",
        "    .clk(clk), .rst(rst),",
        "    .pio_cbs(step <= 16'd2 ? cbs_q : cbs_free), .pio_commit(step == 16'd2), .pio_x(x_q),",
        "    .pio_y(pio_y), .pio_id(pio_id)",
        "  );",
        (f"  assign trigger = step >= 16'd{first} && (pio_y != probe_y || !match || stable < 16'd{latency});"
         if mode == "transparent" else f"  assign trigger = step >= 16'd{first} && pio_y != y_ref;"),
        "endmodule",
        "",
    ]
    names = ("drive pio_cbs with the CBS", "raise pio_commit for one clock", "drive pio_cbs with free values",
             "drive pio_x", f"compare pio_y from clock {first} to clock {steps - 1}")
    return Harness("\n".join(lines), steps, names, _probes(arch, mode))
