"""Top-level EHW components: core + register block + bus adapter, with the
flat ports of :mod:`vpld_hw.gen.ports` (what Platform Designer and the
Quartus top level see)."""

from __future__ import annotations

from typing import Sequence

from amaranth.hdl import Const, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..arch import Architecture
from .bus import AvalonSlave, AxiSlave, connect_access
from .core import Core
from .faults import Fault
from .ports import Port, ports
from .regfile import PioRegisters, RegisterFile
from .regmap import RegMap
from .regmap import build as build_regmap


def _flat(port_list: list[Port]) -> dict:
    # clk and rst come from Amaranth's sync domain
    return {
        p.name: (In(p.width) if p.direction == "in" else Out(p.width))
        for p in port_list
        if p.interface not in ("clock", "reset")
    }


class EHW(wiring.Component):
    """The reconfigurable EHW behind ``regmap.bus``."""

    def __init__(self, regmap: RegMap, *, fault: Fault | None = None):
        self.regmap = regmap
        self.fault = fault  # mutation test only (vpld_hw.gen.faults)
        self.port_list = ports(regmap)
        super().__init__(_flat(self.port_list))

    def elaborate(self, platform):
        m = Module()
        rm = self.regmap
        core = m.submodules.core = core_of(rm.arch, fault=self.fault)
        folded = bool(rm.arch.hardware.fold)
        if rm.bus == "pio":
            regs = m.submodules.pio = PioRegisters(rm)
            m.d.comb += [
                regs.pio_cbs.eq(self.pio_cbs),
                regs.pio_commit.eq(self.pio_commit),
                core.cbs.eq(regs.cbs),
                core.x.eq(self.pio_x),
                self.pio_y.eq(core.y),
                self.pio_id.eq(Const(rm.arch.hw_hash32, 32)),
            ]
            if folded:  # no write strobe on a PIO: a sequence starts when the inputs change or on commit
                last = Signal.like(self.pio_x, name="pio_x_last")
                m.d.sync += last.eq(self.pio_x)
                m.d.comb += core.start.eq(regs.commit | (self.pio_x != last))
            return m
        regs = m.submodules.regs = RegisterFile(rm)
        m.d.comb += [core.cbs.eq(regs.cbs), core.x.eq(regs.x), regs.y.eq(core.y)]
        if folded:
            m.d.comb += core.start.eq(regs.start)
        if rm.bus == "uart":
            from .uart import UartBridge

            adapter = m.submodules.bus = UartBridge(rm)
        else:
            adapter = m.submodules.bus = (AxiSlave(rm.addr_bits) if rm.bus == "axi" else
                                          AvalonSlave(rm.addr_bits, staged_read=bool(rm.arch.hardware.read_stages)))
        connect_access(m, adapter, regs)
        for p in self.port_list:
            if p.interface in ("clock", "reset"):
                continue
            outer, inner = getattr(self, p.name), getattr(adapter, p.role if rm.bus != "uart" else p.name)
            m.d.comb += (inner.eq(outer) if p.direction == "in" else outer.eq(inner))
        return m


class FrozenEHW(wiring.Component):
    """An evolved configuration as constants: ``x`` in, ``y`` out, no CBS.

    The deployable result of an evolution (thesis: the evolved circuit in the
    robot); a pipelined architecture keeps its layer registers.
    """

    def __init__(self, arch: Architecture, config: Sequence[Sequence[int]]):
        self.arch, self.config = arch, config
        w = arch.hardware.word_bits
        super().__init__({"x": In(arch.inputs * w), "y": Out(arch.outputs * w)})

    def elaborate(self, platform):
        m = Module()
        core = m.submodules.core = Core(self.arch, frozen=self.config)
        m.d.comb += [core.x.eq(self.x), self.y.eq(core.y)]
        return m


class MultiBusEHW(wiring.Component):
    """The EHW behind each bus side by side (AXI, Avalon-MM, PIO), sharing clk/rst.

    The three are elaborated exactly as ``vpld-hw gen --bus ...`` elaborates
    them and their port names do not overlap, so one Verilator model lets the
    checker drive every bus of an architecture without three C++ builds.
    """

    def __init__(self, arch: Architecture, *, fault: Fault | None = None):
        from .regmap import BUSES

        self.arch = arch
        self.tops = {bus: EHW(build_regmap(arch, bus), fault=fault) for bus in BUSES}
        sig: dict = {}
        for t in self.tops.values():
            sig.update(_flat(t.port_list))
        super().__init__(sig)

    def elaborate(self, platform):
        m = Module()
        for bus, t in self.tops.items():
            m.submodules[bus] = t
            for p in t.port_list:
                if p.interface in ("clock", "reset"):
                    continue
                outer, inner = getattr(self, p.name), getattr(t, p.name)
                m.d.comb += inner.eq(outer) if p.direction == "in" else outer.eq(inner)
        return m


class ProbedCore(wiring.Component):
    """The bare core with its live CBS as a port and every FAB's mux and FE
    outputs on ``probe``: what the bulk harness and the checker's trace drive
    (a folded core also has its ``start``)."""

    def __init__(self, arch: Architecture, *, fault: Fault | None = None):
        self.arch, self.fault = arch, fault
        w = arch.hardware.word_bits
        super().__init__({
            "cbs": In(arch.cbs_bits), "x": In(arch.inputs * w), "y": Out(arch.outputs * w),
            "probe": Out(arch.n_fabs * (arch.muxes + 1) * w),
            **({"start": In(1)} if arch.hardware.fold else {}),
        })

    def elaborate(self, platform):
        m = Module()
        core = m.submodules.core = core_of(self.arch, fault=self.fault, probe=True)
        m.d.comb += [core.cbs.eq(self.cbs), core.x.eq(self.x), self.y.eq(core.y), self.probe.eq(core.probe)]
        if self.arch.hardware.fold:
            m.d.comb += core.start.eq(self.start)
        return m


def core_of(arch: Architecture, *, fault: Fault | None = None, probe: bool = False) -> wiring.Component:
    """The reconfigurable core ``[hardware]`` asks for: folded (``start`` port) or not."""
    if arch.hardware.fold:
        from .fold import FoldedCore

        return FoldedCore(arch, fault=fault, probe=probe)
    return Core(arch, fault=fault, probe=probe)


def elaborate(arch: Architecture, bus: str = "axi") -> EHW:
    return EHW(build_regmap(arch, bus))
