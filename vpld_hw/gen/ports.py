"""Top-level ports of a generated EHW component, per bus: the one list the
Amaranth top level, the Platform Designer ``_hw.tcl``, the Quartus top level
and the cocotb drivers all read.

Names are flat (``s_axi_awaddr``, not Amaranth's ``s_axi__awaddr``) because the
top-level component declares them flat: they are what Platform Designer and
HDL users see.

Bus timing the adapters implement (and the ``_hw.tcl`` must declare):

* AXI3 slave (the HPS ``h2f_lw_axi_master`` side): ID width 12, 32-bit data,
  bursts of up to 16 beats (INCR and FIXED answered per beat; WRAP answered
  with SLVERR on every beat and no effect), one transaction at a time
  (read and write acceptance 1), write interleaving not supported (AXI3 WID is
  accepted and ignored, as the lightweight bridge never interleaves).
* Avalon-MM slave: word addresses, ``waitrequest`` held until the slave takes
  the command, ``readdatavalid`` and ``writeresponsevalid`` with ``response``
  one or more cycles later, at most one pending read and one pending write.
* PIO: plain conduits, one per direction and kind; the Platform Designer
  system wires 32-bit Altera PIO cores to slices of them (see
  :func:`vpld_hw.gen.regmap.build` for ``bus="pio"``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .regmap import RegMap

AXI_ID_BITS = 12  # h2f_lw_axi_master


@dataclass(frozen=True)
class Port:
    name: str
    direction: str  # "in" | "out" (seen from the component)
    width: int
    interface: str  # "clock" | "reset" | "s_axi" | "s_avalon" | "pio"
    role: str  # the signal's role in its Platform Designer interface


def _clock_reset() -> list[Port]:
    return [Port("clk", "in", 1, "clock", "clk"), Port("rst", "in", 1, "reset", "reset")]


def axi_ports(addr_bits: int) -> list[Port]:
    i, o = "in", "out"
    spec = [
        ("awid", i, AXI_ID_BITS), ("awaddr", i, addr_bits), ("awlen", i, 4), ("awsize", i, 3),
        ("awburst", i, 2), ("awlock", i, 2), ("awcache", i, 4), ("awprot", i, 3),
        ("awvalid", i, 1), ("awready", o, 1),
        ("wid", i, AXI_ID_BITS), ("wdata", i, 32), ("wstrb", i, 4), ("wlast", i, 1),
        ("wvalid", i, 1), ("wready", o, 1),
        ("bid", o, AXI_ID_BITS), ("bresp", o, 2), ("bvalid", o, 1), ("bready", i, 1),
        ("arid", i, AXI_ID_BITS), ("araddr", i, addr_bits), ("arlen", i, 4), ("arsize", i, 3),
        ("arburst", i, 2), ("arlock", i, 2), ("arcache", i, 4), ("arprot", i, 3),
        ("arvalid", i, 1), ("arready", o, 1),
        ("rid", o, AXI_ID_BITS), ("rdata", o, 32), ("rresp", o, 2), ("rlast", o, 1),
        ("rvalid", o, 1), ("rready", i, 1),
    ]
    return [Port(f"s_axi_{n}", d, w, "s_axi", n) for n, d, w in spec]


def avalon_ports(addr_bits: int) -> list[Port]:
    i, o = "in", "out"
    spec = [
        ("address", i, addr_bits - 2), ("read", i, 1), ("write", i, 1), ("writedata", i, 32),
        ("byteenable", i, 4), ("readdata", o, 32), ("readdatavalid", o, 1), ("waitrequest", o, 1),
        ("response", o, 2), ("writeresponsevalid", o, 1),
    ]
    return [Port(f"s_avalon_{n}", d, w, "s_avalon", n) for n, d, w in spec]


def pio_ports(regmap: RegMap) -> list[Port]:
    a = regmap.arch
    sig = a.hardware.word_bits
    return [
        Port("pio_id", "out", 32, "pio", "id"),
        Port("pio_commit", "in", 1, "pio", "commit"),
        Port("pio_x", "in", a.inputs * sig, "pio", "x"),
        Port("pio_y", "out", a.outputs * sig, "pio", "y"),
        Port("pio_cbs", "in", a.cbs_bits, "pio", "cbs"),
    ]


def uart_ports() -> list[Port]:
    """The UART bridge's pins: the serial line (8N1) and two status outputs (LEDs on a board)."""
    return [
        Port("uart_rx", "in", 1, "uart", "rx"),
        Port("uart_tx", "out", 1, "uart", "tx"),
        Port("busy", "out", 1, "uart", "busy"),
        Port("error", "out", 1, "uart", "error"),
    ]


def ports(regmap: RegMap) -> list[Port]:
    """Every top-level port of the component for ``regmap.bus``, clock and reset first."""
    if regmap.bus == "axi":
        bus = axi_ports(regmap.addr_bits)
    elif regmap.bus == "avalon":
        bus = avalon_ports(regmap.addr_bits)
    elif regmap.bus == "uart":
        bus = uart_ports()
    else:
        bus = pio_ports(regmap)
    return _clock_reset() + bus


def module_name(regmap: RegMap) -> str:
    """The Verilog module name: unique per architecture and bus within a Quartus project."""
    base = "".join(c if c.isalnum() else "_" for c in regmap.arch.name).lower()
    return f"vpld_{base}_{regmap.bus}"
