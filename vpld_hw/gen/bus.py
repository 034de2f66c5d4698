"""Bus adapters: each turns its protocol into the register file's access port.

* :class:`AxiSlave` — AXI3 as the HPS ``h2f_lw_axi_master`` speaks it (also a
  superset-compatible target for AXI4 / AXI4-Lite masters with narrower
  fields). One transaction at a time; writes are preferred when AW and AR
  arrive together. Bursts: INCR and FIXED are answered beat by beat (each beat
  is one register access with its own address); WRAP and the reserved burst
  type, and beat sizes wider than the 32-bit bus, are answered with SLVERR on
  every beat and change nothing. IDs are returned on B and R. A write burst's
  B response is the worst of its beats (DECERR > SLVERR > OKAY). Read data is
  registered one clock before RVALID so it is stable while RVALID waits.
* :class:`AvalonSlave` — Avalon-MM, word addresses, pipelined: every command
  is taken in the clock it is presented and answered one clock later with
  ``readdatavalid`` or ``writeresponsevalid`` and ``response``; ``waitrequest``
  holds a read only while a pipelined core settles (at most LATENCY clocks
  after an input write or a commit, so no read returns a stale output; AXI
  reads wait the same way). A command with both ``read`` and ``write`` high is
  illegal: it changes nothing and both are answered with SLVERR.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .ports import avalon_ports, axi_ports
from .regmap import RESPONSES

_OKAY, _SLVERR, _DECERR = RESPONSES["okay"], RESPONSES["slverr"], RESPONSES["decerr"]
_FIXED, _INCR = 0b00, 0b01


def access_port(addr_bits: int) -> dict:
    """The master side of :class:`vpld_hw.gen.regfile.RegisterFile`'s access port."""
    return {
        "reg_addr": Out(addr_bits),
        "reg_stb": Out(1),
        "reg_we": Out(1),
        "reg_wdata": Out(32),
        "reg_wstrb": Out(4),
        "reg_rdata": In(32),
        "reg_resp": In(2),
        "reg_settling": In(1),
    }


def connect_access(m: Module, adapter, regfile) -> None:
    m.d.comb += [
        regfile.addr.eq(adapter.reg_addr),
        regfile.stb.eq(adapter.reg_stb),
        regfile.we.eq(adapter.reg_we),
        regfile.wdata.eq(adapter.reg_wdata),
        regfile.wstrb.eq(adapter.reg_wstrb),
        adapter.reg_rdata.eq(regfile.rdata),
        adapter.reg_resp.eq(regfile.resp),
        adapter.reg_settling.eq(regfile.settling),
    ]


def _bus_members(ports) -> dict:
    return {p.role: (In(p.width) if p.direction == "in" else Out(p.width)) for p in ports}


class AxiSlave(wiring.Component):
    def __init__(self, addr_bits: int):
        self.addr_bits = addr_bits
        super().__init__({**_bus_members(axi_ports(addr_bits)), **access_port(addr_bits)})

    def elaborate(self, platform):
        m = Module()
        id_ = Signal(len(self.bid), name="txn_id")
        addr = Signal(self.addr_bits, name="txn_addr")
        length = Signal(4, name="txn_len")
        size = Signal(3, name="txn_size")
        burst = Signal(2, name="txn_burst")
        beat = Signal(4, name="txn_beat")
        worst = Signal(2, name="txn_resp")
        rdata_q = Signal(32, name="rdata_q")
        rresp_q = Signal(2, name="rresp_q")
        unsupported = (size > 2) | ((burst != _INCR) & (burst != _FIXED))
        next_addr = Mux(burst == _INCR, addr + (Const(1, 8) << size), addr)
        last = beat == length

        def take(a, ln, sz, bu, i):
            return [addr.eq(a), length.eq(ln), size.eq(sz), burst.eq(bu), id_.eq(i), beat.eq(0), worst.eq(_OKAY)]

        m.d.comb += [self.reg_addr.eq(addr), self.bid.eq(id_), self.rid.eq(id_)]
        with m.FSM(name="axi"):
            with m.State("IDLE"):
                m.d.comb += self.awready.eq(1)
                with m.If(self.awvalid):
                    m.d.sync += take(self.awaddr, self.awlen, self.awsize, self.awburst, self.awid)
                    m.next = "WDATA"
                with m.Else():
                    m.d.comb += self.arready.eq(1)
                    with m.If(self.arvalid):
                        m.d.sync += take(self.araddr, self.arlen, self.arsize, self.arburst, self.arid)
                        m.next = "RFETCH"
            with m.State("WDATA"):
                m.d.comb += [
                    self.wready.eq(1),
                    self.reg_we.eq(1),
                    self.reg_stb.eq(self.wvalid & ~unsupported),
                    self.reg_wstrb.eq(self.wstrb),
                    self.reg_wdata.eq(self.wdata),
                ]
                with m.If(self.wvalid):
                    r = Mux(unsupported, _SLVERR, self.reg_resp)
                    m.d.sync += [worst.eq(Mux(r > worst, r, worst)), beat.eq(beat + 1), addr.eq(next_addr)]
                    with m.If(last):
                        m.next = "WRESP"
            with m.State("WRESP"):
                m.d.comb += [self.bvalid.eq(1), self.bresp.eq(worst)]
                with m.If(self.bready):
                    m.next = "IDLE"
            with m.State("RFETCH"):
                # reads have no side effects: the access port answers without a strobe
                with m.If(~self.reg_settling):
                    m.d.sync += [
                        rdata_q.eq(Mux(unsupported, 0, self.reg_rdata)),
                        rresp_q.eq(Mux(unsupported, _SLVERR, self.reg_resp)),
                    ]
                    m.next = "RDATA"
            with m.State("RDATA"):
                m.d.comb += [self.rvalid.eq(1), self.rdata.eq(rdata_q), self.rresp.eq(rresp_q), self.rlast.eq(last)]
                with m.If(self.rready):
                    m.d.sync += [beat.eq(beat + 1), addr.eq(next_addr)]
                    with m.If(last):
                        m.next = "IDLE"
                    with m.Else():
                        m.next = "RFETCH"
        return m


class AvalonSlave(wiring.Component):
    def __init__(self, addr_bits: int, *, staged_read: bool = False):
        self.addr_bits = addr_bits
        self.staged_read = staged_read
        super().__init__({**_bus_members(avalon_ports(addr_bits)), **access_port(addr_bits)})

    def elaborate(self, platform):
        m = Module()
        both = self.read & self.write
        # A write waits only with read high as well, so its strobe is write & ~read either way. A staged
        # read's settling compares the address with the last one: the strobe, and with it every CBS
        # write enable, must not wait for that compare (it took charrec-f below 50 MHz behind Avalon).
        # Without a staged read the expression stays as it was: the shipped P&R figures are of that Verilog.
        stb = self.write & ~self.read if self.staged_read else self.write & ~both & ~self.waitrequest
        m.d.comb += [
            # the only wait: a read while the pipelined core settles (or a staged read answers)
            self.waitrequest.eq(self.read & self.reg_settling),
            self.reg_addr.eq(Cat(Const(0, 2), self.address)),
            self.reg_we.eq(self.write),
            self.reg_stb.eq(stb),
            self.reg_wdata.eq(self.writedata),
            self.reg_wstrb.eq(self.byteenable),
        ]
        m.d.sync += [
            self.readdatavalid.eq(self.read & ~self.waitrequest),
            self.writeresponsevalid.eq(self.write & ~self.waitrequest),
            self.readdata.eq(Mux(both, 0, self.reg_rdata)),
            self.response.eq(Mux(both, _SLVERR, self.reg_resp)),
        ]
        return m
