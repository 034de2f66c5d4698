"""A Quartus project for a board with an HPS: ``vpld-hw gen ... --platform de10-nano``.

:func:`write_quartus_project` writes, from the register map, the component's
port list and the board data in ``platforms/<board>.toml`` (pure text
generation, nothing here runs Quartus)::

    <project>.qpf / <project>.qsf / <project>.sdc
    de10_nano_top.v      top level: the Platform Designer system, the HPS DDR3 and
                         HPS peripheral pins, for bus pio the EHW and its PIO wiring
    soc_system.tcl       qsys-script: clock source, altera_hps (h2f_lw_axi_master),
                         the EHW component (axi/avalon) or one altera_avalon_pio per
                         register (pio) at the documented base address
    ip/<module>_hw.tcl   the component, for axi and avalon (found through --search-path)
    build.sh             the command-line flow to output_files/<project>.sof and .rbf
    README.md            what to run where Quartus is installed, how to load and use it

The structure follows the DE10-Nano golden hardware reference design's
``soc_system`` (an ``altera_hps`` instance with its ``memory`` and ``hps_io``
conduits exported to the top level, a 50 MHz ``clock_source``, components on the
lightweight bridge); see the sources listed in ``platforms/de10_nano.toml``, which
names the reference each value was read from.

Nothing is written when the board data disagree with themselves: :func:`check_hps_gpio`
refuses a ``GPIO_Enable`` list whose enabled GPIOs are not exactly the GPIO ports the top
level connects (the list is indexed by HPS GPIO number; entry k adds the port
``hps_io_gpio_inst_GPIO<kk>`` to the exported ``hps_io`` conduit).
"""

from __future__ import annotations

import os
import stat
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path, PurePosixPath
from typing import Any

from ..errors import VpldError
from .hwtcl import hw_tcl, hw_tcl_name, tcl_word
from .ports import Port
from .regmap import RegMap

__all__ = [
    "PLATFORMS",
    "Board",
    "check_hps_gpio",
    "hps_gpio_enable",
    "load_board",
    "pio_instances",
    "soc_ports",
    "write_quartus_project",
]

PLATFORMS = {"de10-nano": "de10_nano.toml"}

SYSTEM = "soc_system"  # the Platform Designer system (as in the GHRD)
TOP = "de10_nano_top"
COMPONENT_INSTANCE = "vpld_0"
CLOCK_INSTANCE = "clk_0"
RESET_BRIDGE = "vpld_reset"  # pio only: the EHW's synchronous reset, exported
LW_MASTER = "h2f_lw_axi_master"
# The system's exported HPS conduits. Platform Designer names an exported conduit's ports
# <export>_<role>: memory_mem_a, hps_io_hps_io_emac1_inst_TX_CLK, ... (see the sources in
# platforms/de10_nano.toml).
MEMORY_EXPORT = "memory"
HPS_IO_EXPORT = "hps_io"
# altera_hps names the conduit role of HPS GPIO k "hps_io_gpio_inst_GPIO" + two digits.
GPIO_ROLE = "hps_io_gpio_inst_GPIO"
PIO_SPAN = 0x10
PIO_MAX_WIDTH = 32


@dataclass(frozen=True)
class Board:
    name: str
    data: dict[str, Any]

    @property
    def family(self) -> str:
        return self.data["device"]["family"]

    @property
    def part(self) -> str:
        return self.data["device"]["part"]

    @property
    def clock(self) -> dict[str, Any]:
        return self.data["clocks"][0]

    @property
    def hps(self) -> dict[str, Any]:
        return self.data["hps"]

    @property
    def component_base(self) -> int:
        return int(self.hps["component_base"])

    @property
    def component_address(self) -> int:
        """Where the ARM sees the component (lightweight bridge base + component base)."""
        return int(self.hps["lw_bridge_base"]) + self.component_base

    @property
    def source(self) -> str:
        """The data file, for error messages."""
        return f"platforms/{PLATFORMS[self.name]}" if self.name in PLATFORMS else self.name


def load_board(platform: str | Board) -> Board:
    """The board data of ``platform`` (a name in :data:`PLATFORMS`)."""
    if isinstance(platform, Board):
        return platform
    if platform not in PLATFORMS:
        raise VpldError(field="platform", value=platform, expected=" or ".join(sorted(PLATFORMS)))
    text = resources.files("vpld_hw.platforms").joinpath(PLATFORMS[platform]).read_text()
    data = tomllib.loads(text)
    board = Board(platform, data)
    hps = board.hps
    span = int(hps["lw_bridge_span"])
    if board.component_base < 0 or board.component_base >= span:
        raise VpldError(
            source=PLATFORMS[platform], field="hps.component_base", value=hex(board.component_base),
            expected=f"an offset inside the lightweight bridge (0 .. {span - 1:#x})",
        )
    return board


# --------------------------------------------------------------------------- shared data


def _hps_io_ports(board: Board) -> list[tuple[str, str, str]]:
    """(soc_system port, top-level port, direction) of the exported hps_io conduit."""
    out = []
    for periph, sigs in board.hps["io"].items():
        for sig, d in sigs:
            out.append((f"{HPS_IO_EXPORT}_hps_io_{periph}_inst_{sig}", f"hps_{periph}_{sig}", d))
    return out


def _memory_ports(board: Board) -> list[tuple[str, str, str, int]]:
    """(soc_system port, top-level port, direction, width) of the exported memory conduit."""
    return [(f"{MEMORY_EXPORT}_{m['role']}", m["port"], m["dir"], int(m["width"])) for m in board.hps["memory"]]


def hps_gpio_enable(board: Board | str) -> list[str]:
    """altera_hps's ``GPIO_Enable`` for the board: ``hps.gpio_enable_length`` entries, ``"Yes"``
    at the GPIO numbers in ``hps.gpio_enable`` (entry k enables HPS GPIO k), ``"No"`` elsewhere."""
    board = load_board(board)
    hps = board.hps
    if "gpio_enable_positions" in hps:
        raise VpldError(
            source=board.source, field="hps.gpio_enable_positions", value=hps["gpio_enable_positions"],
            expected="hps.gpio_enable: GPIO_Enable is indexed by HPS GPIO number, not by HPS I/O pin",
        )
    length = hps.get("gpio_enable_length")
    if not isinstance(length, int) or isinstance(length, bool) or length < 1:
        raise VpldError(source=board.source, field="hps.gpio_enable_length", value=length,
                        expected="the number of entries of altera_hps's GPIO_Enable list (an integer, 100 for Cyclone V)")
    gpios = hps.get("gpio_enable")
    if (not isinstance(gpios, list)
            or not all(isinstance(k, int) and not isinstance(k, bool) and 0 <= k < length for k in gpios)
            or len(set(gpios)) != len(gpios)):
        raise VpldError(source=board.source, field="hps.gpio_enable", value=gpios,
                        expected=f"a list of distinct HPS GPIO numbers 0 .. {length - 1}")
    on = set(gpios)
    return ["Yes" if k in on else "No" for k in range(length)]


def check_hps_gpio(board: Board | str, gpio_enable: Sequence[str] | None = None,
                   connected: Sequence[str] | None = None) -> None:
    """Refuse a system whose ``GPIO_Enable`` and top level disagree: every GPIO the list enables
    must be connected in the top level (its port ``hps_io_hps_io_gpio_inst_GPIO<kk>``), and every
    GPIO port the top level connects must be enabled. Otherwise Platform Designer exports ports
    the top level does not connect and the top level connects ports the system does not have.

    ``gpio_enable`` defaults to what :func:`qsys_script` emits, ``connected`` to the hps_io ports
    :func:`top_verilog` connects."""
    board = load_board(board)
    enable = hps_gpio_enable(board) if gpio_enable is None else list(gpio_enable)
    ports = [soc for soc, _, _ in _hps_io_ports(board)] if connected is None else list(connected)
    prefix = f"{HPS_IO_EXPORT}_{GPIO_ROLE}"
    enabled = {f"GPIO{k:02d}" for k, v in enumerate(enable) if v == "Yes"}
    wired = {"GPIO" + p[len(prefix):] for p in ports if p.startswith(prefix)}
    if enabled == wired:
        return
    problems = []
    if enabled - wired:
        problems.append("GPIO_Enable enables " + ", ".join(sorted(enabled - wired))
                        + " but the top level connects no such port")
    if wired - enabled:
        problems.append("the top level connects " + ", ".join(f"{prefix}{g[4:]}" for g in sorted(wired - enabled))
                        + " but GPIO_Enable does not enable it")
    raise VpldError(
        "; ".join(problems), source=board.source, field="hps.gpio_enable",
        value=[k for k, v in enumerate(enable) if v == "Yes"],
        expected="the GPIO numbers of the [hps.io] gpio ports (" + ", ".join(sorted(wired)) + "): "
                 f"entry k of the {len(enable)}-entry GPIO_Enable list enables GPIO k",
    )


@dataclass(frozen=True)
class PioCore:
    """One altera_avalon_pio of a pio-bus system and the component port slice it serves."""

    instance: str
    register: str
    offset: int  # from the component base
    width: int
    direction: str  # altera_avalon_pio "Input" | "Output"
    port: str  # the component's pio_* port
    lsb: int


def pio_instances(regmap: RegMap, ports: Sequence[Port]) -> list[PioCore]:
    """The PIO cores of a ``pio`` register map, checked against the component's ports:
    every bit of every ``pio_*`` port is served by exactly one core of the right direction."""
    if regmap.bus != "pio":
        return []
    by_name = {p.name: p for p in ports}
    cores = []
    covered: dict[str, list[int]] = {p.name: [0] * p.width for p in ports if p.interface == "pio"}
    for r in regmap.registers:
        if r.port is None or r.port not in by_name:
            raise VpldError(field=f"register {r.name}.port", value=r.port,
                            expected="one of the component's pio ports " + ", ".join(sorted(covered)))
        p = by_name[r.port]
        if not 1 <= r.width <= PIO_MAX_WIDTH:
            raise VpldError(field=f"register {r.name}.width", value=r.width, expected=f"1 .. {PIO_MAX_WIDTH} bits (altera_avalon_pio)")
        if r.offset % PIO_SPAN:
            raise VpldError(field=f"register {r.name}.offset", value=hex(r.offset), expected=f"a multiple of {PIO_SPAN:#x}")
        # read-only registers are read by the CPU: the PIO samples a component output
        direction = "Input" if r.access == "ro" else "Output"
        want = "out" if direction == "Input" else "in"
        if p.direction != want:
            raise VpldError(field=f"port {p.name}.direction", value=p.direction,
                            expected=f"{want!r} for the {r.access} register {r.name}")
        if r.port_lsb < 0 or r.port_lsb + r.width > p.width:
            raise VpldError(field=f"register {r.name}.port_lsb", value=r.port_lsb,
                            expected=f"a slice inside {p.name}[{p.width - 1}:0]")
        for b in range(r.port_lsb, r.port_lsb + r.width):
            covered[p.name][b] += 1
        cores.append(PioCore(f"pio_{r.name.lower()}", r.name, r.offset, r.width, direction, r.port, r.port_lsb))
    for name, bits in covered.items():
        bad = [b for b, n in enumerate(bits) if n != 1]
        if bad:
            raise VpldError(field=f"port {name}", value=f"bits {bad[:8]}", expected="each bit served by exactly one PIO core")
    return cores


def soc_ports(regmap: RegMap, ports: Sequence[Port], board: Board | str) -> list[tuple[str, str, int]]:
    """The ports of the generated Platform Designer system (what ``qsys-generate`` makes of
    ``soc_system.tcl``'s exported interfaces): (name, direction, width)."""
    board = load_board(board)
    out = [("clk_clk", "in", 1)]
    out += [(n, d, w) for n, _, d, w in _memory_ports(board)]
    out += [(n, d, 1) for n, _, d in _hps_io_ports(board)]
    for c in pio_instances(regmap, ports):
        out.append((f"{c.instance}_export", "in" if c.direction == "Input" else "out", c.width))
    if regmap.bus == "pio":
        out.append((f"{RESET_BRIDGE}_reset", "out", 1))
    return out


# --------------------------------------------------------------------------- generators


def _names(module: str) -> dict[str, str]:
    project = f"{module}_de10_nano"
    return {"project": project, "top": TOP, "system": SYSTEM}


def _vrange(width: int) -> str:
    return f"[{width - 1}:0] " if width > 1 else ""


def qsys_script(regmap: RegMap, ports: Sequence[Port], module: str, board: Board | str) -> str:
    board = load_board(board)
    hps = board.hps
    inst = hps["instance"]
    clk = board.clock
    a = regmap.arch
    L = [
        f"# qsys-script for the VPLD EHW '{a.name}' ({regmap.bus} bus) on the {board.name}, generated by vpld-hw.",
        f"# Run from the project folder: qsys-script --script={SYSTEM}.tcl --search-path='ip/,$'",
        f"# The component's registers appear to the ARM at {board.component_address:#010x}",
        f"# (lightweight bridge {int(hps['lw_bridge_base']):#010x} + {board.component_base:#x}).",
        f"package require -exact qsys {board.data['quartus']['qsys_package']}",
        "",
        f"create_system {SYSTEM}",
        f"set_project_property DEVICE_FAMILY {tcl_word(board.family)}",
        f"set_project_property DEVICE {tcl_word(board.part)}",
        "",
        f"# {clk['mhz']:g} MHz clock from {clk['name']} (pin {clk['pin']}); its reset comes from the HPS",
        f"add_instance {CLOCK_INSTANCE} clock_source",
        f"set_instance_parameter_value {CLOCK_INSTANCE} clockFrequency {clk['mhz'] * 1e6:.1f}",
        f"set_instance_parameter_value {CLOCK_INSTANCE} clockFrequencyKnown 1",
        f"set_instance_parameter_value {CLOCK_INSTANCE} resetSynchronousEdges NONE",
        "",
        "# the HPS, configured for the board (DDR3, clocks, peripheral pins; see platforms/"
        + PLATFORMS[board.name] + ")",
        f"add_instance {inst} altera_hps",
    ]
    for k, v in hps["parameters"].items():
        L.append(f"set_instance_parameter_value {inst} {k} {tcl_word(str(v))}")
    gpio = hps_gpio_enable(board)
    check_hps_gpio(board, gpio)
    L.append(f"# HPS GPIOs on HPS pins: entry k enables GPIO k ({', '.join(f'GPIO{k:02d}' for k, v in enumerate(gpio) if v == 'Yes')})")
    L.append(f"set_instance_parameter_value {inst} GPIO_Enable {{{' '.join(gpio)}}}")
    L += [
        "",
        "# clocks and resets",
        f"add_connection {CLOCK_INSTANCE}.clk {inst}.h2f_lw_axi_clock",
        f"add_connection {inst}.h2f_reset {CLOCK_INSTANCE}.clk_in_reset",
        "",
    ]
    base = board.component_base
    if regmap.bus in ("axi", "avalon"):
        slave = "s_axi" if regmap.bus == "axi" else "s_avalon"
        L += [
            f"# the EHW component ({hw_tcl_name(module)}), on the lightweight bridge",
            f"add_instance {COMPONENT_INSTANCE} {module}",
            f"add_connection {CLOCK_INSTANCE}.clk {COMPONENT_INSTANCE}.clock",
            f"add_connection {CLOCK_INSTANCE}.clk_reset {COMPONENT_INSTANCE}.reset",
            f"add_connection {inst}.{LW_MASTER} {COMPONENT_INSTANCE}.{slave}",
            f"set_connection_parameter_value {inst}.{LW_MASTER}/{COMPONENT_INSTANCE}.{slave} baseAddress {base:#010x}",
            "",
        ]
    else:
        L += [
            "# synchronous active-high reset for the EHW in the top level",
            f"add_instance {RESET_BRIDGE} altera_reset_bridge",
            f"set_instance_parameter_value {RESET_BRIDGE} ACTIVE_LOW_RESET 0",
            f"set_instance_parameter_value {RESET_BRIDGE} SYNCHRONOUS_EDGES both",
            f"set_instance_parameter_value {RESET_BRIDGE} NUM_RESET_OUTPUTS 1",
            f"set_instance_parameter_value {RESET_BRIDGE} USE_RESET_REQUEST 0",
            f"add_connection {CLOCK_INSTANCE}.clk {RESET_BRIDGE}.clk",
            f"add_connection {CLOCK_INSTANCE}.clk_reset {RESET_BRIDGE}.in_reset",
            f"add_interface {RESET_BRIDGE} reset source",
            f"set_interface_property {RESET_BRIDGE} EXPORT_OF {RESET_BRIDGE}.out_reset",
            "",
            "# one Altera PIO core per register, at the register map's offsets from the component base;",
            "# their conduits are wired to the EHW's pio_* port slices in the top level",
        ]
        for c in pio_instances(regmap, ports):
            L += [
                f"# {c.register}: {c.port}[{c.lsb + c.width - 1}:{c.lsb}]",
                f"add_instance {c.instance} altera_avalon_pio",
                f"set_instance_parameter_value {c.instance} width {c.width}",
                f"set_instance_parameter_value {c.instance} direction {c.direction}",
                f"set_instance_parameter_value {c.instance} resetValue 0.0",
                f"set_instance_parameter_value {c.instance} bitModifyingOutReg 0",
                f"set_instance_parameter_value {c.instance} bitClearingEdgeCapReg 0",
                f"set_instance_parameter_value {c.instance} captureEdge 0",
                f"set_instance_parameter_value {c.instance} generateIRQ 0",
                f"set_instance_parameter_value {c.instance} simDoTestBenchWiring 0",
                f"set_instance_parameter_value {c.instance} simDrivenValue 0.0",
                f"add_connection {CLOCK_INSTANCE}.clk {c.instance}.clk",
                f"add_connection {CLOCK_INSTANCE}.clk_reset {c.instance}.reset",
                f"add_connection {inst}.{LW_MASTER} {c.instance}.s1",
                f"set_connection_parameter_value {inst}.{LW_MASTER}/{c.instance}.s1 baseAddress {base + c.offset:#010x}",
                f"add_interface {c.instance} conduit end",
                f"set_interface_property {c.instance} EXPORT_OF {c.instance}.external_connection",
            ]
        L.append("")
    L += [
        "# exported to the top level",
        "add_interface clk clock sink",
        f"set_interface_property clk EXPORT_OF {CLOCK_INSTANCE}.clk_in",
        f"add_interface {MEMORY_EXPORT} conduit end",
        f"set_interface_property {MEMORY_EXPORT} EXPORT_OF {inst}.memory",
        f"add_interface {HPS_IO_EXPORT} conduit end",
        f"set_interface_property {HPS_IO_EXPORT} EXPORT_OF {inst}.hps_io",
        "",
        f"save_system {SYSTEM}.qsys",
        "",
    ]
    return "\n".join(L)


def top_verilog(regmap: RegMap, ports: Sequence[Port], module: str, board: Board | str) -> str:
    board = load_board(board)
    check_hps_gpio(board)
    clk = board.clock["name"]
    leds = board.data["leds"]
    nled = len(leds["pins"])
    decl = {"in": "input  wire", "out": "output wire", "inout": "inout  wire"}
    P = [f"    {decl['in']} {clk}", f"    {decl['out']} [{nled - 1}:0] {leds['name']}"]
    P += [f"    {decl[d]} {_vrange(w)}{top}" for _, top, d, w in _memory_ports(board)]
    P += [f"    {decl[d]} {top}" for _, top, d in _hps_io_ports(board)]
    a = regmap.arch
    L = [
        f"// Top level for the {board.name}: the VPLD EHW '{a.name}' ({regmap.bus} bus) behind the HPS",
        f"// lightweight bridge at {board.component_address:#010x}. Generated by vpld-hw; do not edit.",
        "`default_nettype none",
        "",
        f"module {TOP} (",
        ",\n".join(P),
        ");",
        "",
        f"    // heartbeat on {leds['name']}[0]: a loaded bitstream with a running clock blinks it",
        "    reg [24:0] heartbeat;  // powers up as 0; no reset needed for a blinker",
        f"    always @(posedge {clk}) heartbeat <= heartbeat + 25'd1;",
        f"    assign {leds['name']} = {{{nled - 1}'d0, heartbeat[24]}};",
        "",
    ]
    conns = [("clk_clk", clk)]
    conns += [(soc, top) for soc, top, _, _ in _memory_ports(board)]
    conns += [(soc, top) for soc, top, _ in _hps_io_ports(board)]
    if regmap.bus == "pio":
        L.append("    // the EHW, its ports wired slice by slice to the PIO cores of the system")
        L.append("    wire vpld_rst;")
        for p in ports:
            if p.interface == "pio":
                L.append(f"    wire {_vrange(p.width)}vpld_{p.name};")
        widths = {p.name: p.width for p in ports}
        for c in pio_instances(regmap, ports):
            whole = c.lsb == 0 and c.width == widths[c.port]
            sl = "" if whole else f"[{c.lsb + c.width - 1}:{c.lsb}]"
            conns.append((f"{c.instance}_export", f"vpld_{c.port}{sl}"))
        conns.append((f"{RESET_BRIDGE}_reset", "vpld_rst"))
        L.append("")
        inner = []
        for p in ports:
            sig = {"clock": clk, "reset": "vpld_rst"}.get(p.interface, f"vpld_{p.name}")
            inner.append(f"        .{p.name} ({sig})")
        L += [f"    {module} u_vpld (", ",\n".join(inner), "    );", ""]
    L += [f"    {SYSTEM} u_soc ("]
    L.append(",\n".join(f"        .{a_} ({b})" for a_, b in conns))
    L += ["    );", "", "endmodule", "", "`default_nettype wire", ""]
    return "\n".join(L)


def sdc_text(regmap: RegMap, board: Board | str) -> str:
    board = load_board(board)
    clk = board.clock
    period = 1000.0 / float(clk["mhz"])
    jtag = board.data["jtag"]
    L = [
        f"# Timing constraints for the {board.name} project, generated by vpld-hw.",
        "",
        "# clocks: the board oscillator, then the clocks on HPS pins (declared so the timing",
        "# analysis does not report them unconstrained)",
        f"create_clock -name {clk['name']} -period {period:.3f} [get_ports {{{clk['name']}}}]",
    ]
    for name, mhz in board.hps.get("sdc_clocks", {}).items():
        L.append(f"create_clock -name {name} -period {1000.0 / float(mhz):.3f} [get_ports {{{name}}}]")
    L += [
        "",
        "# JTAG (USB-Blaster II): the altera_reserved_* ports exist only when the design holds JTAG",
        "# logic (SignalTap, a JTAG UART, a JTAG-to-Avalon master); constrained as soon as it does.",
        "if {[get_collection_size [get_ports -nowarn {altera_reserved_tck}]] > 0} {",
        f"    create_clock -name {{altera_reserved_tck}} -period {1000.0 / float(jtag['tck_mhz']):.3f} [get_ports {{altera_reserved_tck}}]",
        f"    set_input_delay -clock altera_reserved_tck -clock_fall {float(jtag['tdi_tms_input_delay_ns']):.3f} [get_ports {{altera_reserved_tdi}}]",
        f"    set_input_delay -clock altera_reserved_tck -clock_fall {float(jtag['tdi_tms_input_delay_ns']):.3f} [get_ports {{altera_reserved_tms}}]",
        f"    set_output_delay -clock altera_reserved_tck {float(jtag['tdo_output_delay_ns']):.3f} [get_ports {{altera_reserved_tdo}}]",
        "}",
        "",
        "derive_pll_clocks",
        "derive_clock_uncertainty",
        "",
        "# LEDs: static indicators",
        f"set_false_path -from * -to [get_ports {{{board.data['leds']['name']}[*]}}]",
        "",
        "# HPS peripheral pins are driven by the HPS's own I/O, not by FPGA fabric paths;",
        "# the DDR3 interface's constraints come with the generated HPS (soc_system .qip).",
    ]
    for _, top, d in _hps_io_ports(board):
        if d in ("out", "inout"):
            L.append(f"set_false_path -from * -to [get_ports {{{top}}}]")
        if d in ("in", "inout"):
            L.append(f"set_false_path -from [get_ports {{{top}}}] -to *")
    L.append("")
    return "\n".join(L)


def qsf_text(regmap: RegMap, module: str, verilog_name: str, board: Board | str) -> str:
    board = load_board(board)
    n = _names(module)
    clk = board.clock
    leds = board.data["leds"]
    q = '"'
    L = [
        f"# Quartus settings for the VPLD EHW '{regmap.arch.name}' ({regmap.bus} bus) on the {board.name}, generated by vpld-hw.",
        f"set_global_assignment -name FAMILY {q}{board.family}{q}",
        f"set_global_assignment -name DEVICE {board.part}",
        f"set_global_assignment -name TOP_LEVEL_ENTITY {n['top']}",
        "set_global_assignment -name PROJECT_OUTPUT_DIRECTORY output_files",
        "set_global_assignment -name MIN_CORE_JUNCTION_TEMP \"-40\"",
        "set_global_assignment -name MAX_CORE_JUNCTION_TEMP 100",
        "",
        "# sources",
        f"set_global_assignment -name VERILOG_FILE {n['top']}.v",
    ]
    if regmap.bus == "pio":
        # axi/avalon: the component's Verilog reaches the project through the system's .qip
        L.append(f"set_global_assignment -name VERILOG_FILE {verilog_name}")
    L += [
        f"set_global_assignment -name QIP_FILE {SYSTEM}/synthesis/{SYSTEM}.qip",
        f"set_global_assignment -name SDC_FILE {n['project']}.sdc",
        "",
        "# FPGA pins",
        f"set_location_assignment PIN_{clk['pin']} -to {clk['name']}",
        f"set_instance_assignment -name IO_STANDARD {q}{clk['io_standard']}{q} -to {clk['name']}",
    ]
    for k, pin in enumerate(leds["pins"]):
        L.append(f"set_location_assignment PIN_{pin} -to {leds['name']}[{k}]")
        L.append(f"set_instance_assignment -name IO_STANDARD {q}{leds['io_standard']}{q} -to {leds['name']}[{k}]")
    L += [
        "",
        "# HPS peripheral pins (dedicated HPS I/O: no locations; the IO standard of the board)",
    ]
    for _, top, _d in _hps_io_ports(board):
        L.append(f"set_instance_assignment -name IO_STANDARD {q}{board.hps['io_standard']}{q} -to {top}")
    L += [
        "",
        "# HPS DDR3 pins: dedicated; their IO standards and terminations are set by the generated",
        f"# {SYSTEM}/synthesis/submodules/*_pin_assignments.tcl, which build.sh applies after analysis.",
        "",
    ]
    return "\n".join(L)


def qpf_text(module: str) -> str:
    n = _names(module)
    return "\n".join([
        "# Quartus project file, generated by vpld-hw.",
        'QUARTUS_VERSION = "16.1"',
        f'PROJECT_REVISION = "{n["project"]}"',
        "",
    ])


def build_sh(regmap: RegMap, module: str, board: Board | str) -> str:
    board = load_board(board)
    n = _names(module)
    p = n["project"]
    search = "'ip/,$'" if regmap.bus != "pio" else "'$'"
    return "\n".join([
        "#!/usr/bin/env bash",
        f"# Quartus command-line flow for {p}: Platform Designer system, compile, .sof and .rbf.",
        "# Generated by vpld-hw. Needs the Quartus bin folders on PATH (see README.md). The steps and",
        f"# where each comes from: the [quartus] comments of platforms/{PLATFORMS.get(board.name, board.name)}.",
        "set -euo pipefail",
        'cd "$(dirname "$0")"',
        "",
        "for tool in qsys-script qsys-generate quartus_map quartus_cdb quartus_sta quartus_sh quartus_cpf; do",
        '    command -v "$tool" >/dev/null || { echo "build.sh: $tool not found on PATH (add <quartus>/quartus/bin and <quartus>/quartus/sopc_builder/bin)" >&2; exit 1; }',
        "done",
        "",
        "step() { echo; echo \"=== $*\"; }",
        "",
        f"step 'Platform Designer system {SYSTEM}.qsys'",
        f"qsys-script --script={SYSTEM}.tcl --search-path={search}",
        f"qsys-generate {SYSTEM}.qsys --synthesis=VERILOG --output-directory={SYSTEM} \\",
        f'    --search-path={search} --family="{board.family}" --part={board.part}',
        "",
        "step 'analysis and synthesis, partition merge (for the HPS SDRAM pin assignments)'",
        f"quartus_map {p} -c {p}",
        f"quartus_cdb --merge {p} -c {p}",
        "",
        "step 'HPS SDRAM pin assignments'",
        "shopt -s nullglob",
        f"pins=({SYSTEM}/synthesis/submodules/*_pin_assignments.tcl)",
        'if [ ${#pins[@]} -eq 0 ]; then echo "build.sh: qsys-generate made no *_pin_assignments.tcl" >&2; exit 1; fi',
        'for f in "${pins[@]}"; do',
        f'    quartus_sta -t "$f" {p}.qpf',
        "done",
        "",
        "step 'full compilation'",
        f"quartus_sh --flow compile {p} -c {p}",
        "",
        "step 'raw binary file for the HPS FPGA manager'",
        f"quartus_cpf -c -o bitstream_compression=on output_files/{p}.sof output_files/{p}.rbf",
        "",
        f"echo; echo \"done: output_files/{p}.sof and output_files/{p}.rbf\"",
        "",
    ])


def readme_text(regmap: RegMap, module: str, verilog_name: str, board: Board | str) -> str:
    board = load_board(board)
    n = _names(module)
    p = n["project"]
    a = regmap.arch
    base = board.component_address
    pio = regmap.bus == "pio"
    what = (
        f"one Altera PIO core per register ({len(regmap.registers)} cores, 16 bytes apart) on the "
        "lightweight bridge, wired in the top level to the EHW's conduit ports"
        if pio
        else f"the EHW component `{module}` ({'AXI3' if regmap.bus == 'axi' else 'Avalon-MM'} slave) on the lightweight bridge"
    )
    return f"""# Quartus project: VPLD EHW `{a.name}` on the {board.name} ({regmap.bus} bus)

Generated by `vpld-hw gen`; architecture hash `{a.hash}`. The register map is
`regmap.json` next to the Verilog (`{verilog_name}`, relative to this folder).

The system: the Cyclone V HPS (`altera_hps`, DDR3 and peripherals configured for the
board as in the DE10-Nano golden reference design) and {what}.
The ARM sees the registers at **{base:#010x}** (lightweight HPS-to-FPGA bridge
{int(board.hps['lw_bridge_base']):#010x} + offset {board.component_base:#x}), span {regmap.span} bytes.

## Build (on a machine with Quartus)

Tested with: no Quartus version (none can run where this was generated). The scripts
target {board.data['quartus']['targets']}.

```sh
export QUARTUS_ROOTDIR=/path/to/intelFPGA_lite/<version>/quartus
export PATH="$QUARTUS_ROOTDIR/bin:$QUARTUS_ROOTDIR/sopc_builder/bin:$PATH"
./build.sh
```

`build.sh` stops at the first failing step. It runs:

1. `qsys-script --script={SYSTEM}.tcl` - writes `{SYSTEM}.qsys`{'' if pio else ' (the component is found in `ip/` through `--search-path`)'};
2. `qsys-generate {SYSTEM}.qsys --synthesis=VERILOG --output-directory={SYSTEM}` - the HDL and
   `{SYSTEM}/synthesis/{SYSTEM}.qip` that `{p}.qsf` includes;
3. `quartus_map {p}`, `quartus_cdb --merge {p}`, then
   `quartus_sta -t {SYSTEM}/synthesis/submodules/*_pin_assignments.tcl {p}.qpf` - the HPS DDR3
   pin settings (the order of Intel's and Altera's GHRD flows);
4. `quartus_sh --flow compile {p}` - `output_files/{p}.sof`;
5. `quartus_cpf -c -o bitstream_compression=on ... .sof ... .rbf` - `output_files/{p}.rbf`.

Files: `{p}.qpf`, `{p}.qsf` (device {board.part}, top `{TOP}`, pins, sources),
`{p}.sdc` ({board.clock['mhz']:g} MHz on {board.clock['name']}, the clocks on HPS pins, the JTAG clock
and delays once SignalTap or a JTAG master is added, derived PLL clocks and uncertainty, false
paths on the HPS peripheral pins), `{TOP}.v` (top level),
`{SYSTEM}.tcl` (Platform Designer system){'' if pio else f', `ip/{hw_tcl_name(module)}` (component)'}.
The system can also be opened in Platform Designer (`qsys-edit {SYSTEM}.qsys`) after step 1.

## Load the bitstream

* From U-Boot, before Linux boots (what Intel's DE10-Nano image does in its boot script):
  `load mmc 0:1 $loadaddr {p}.rbf; fpga load 0 $loadaddr $filesize; bridge enable`. This also
  enables the bridges; nothing else is needed.
* From a PC over JTAG (USB-Blaster II on the board's mini-USB port), volatile:
  `quartus_pgm -m jtag -o "p;output_files/{p}.sof@2"` (device 2 of the JTAG chain is the FPGA;
  device 1 is the HPS). Then enable the lightweight bridge from Linux (below).
* From Linux on the board: copy `output_files/{p}.rbf` to the board and load it with the FPGA
  manager of your image (below). The MSEL switches (SW10) must select a fast passive parallel
  mode with compression; check them against Terasic's DE10-Nano manual (not verified here).

{_bridge_text(p)}

## Use it from the ARM

As root on the board, with `regmap.json` copied next to the script, the board driver maps
`/dev/mem` at {base:#010x} (span {regmap.span:#x}), checks the identification registers against
`regmap.json` and then writes a CBS, commits, writes inputs and reads outputs (see
`vpld_hw.driver`: the `/dev/mem` bus with base {base:#x}). A first check without Python:
`devmem2 {base:#x} w` reads {'ARCH_HASH' if pio else 'MAGIC (0x56504C44)'}.
"""


_BRIDGE_TEXT = """## Enable the lightweight bridge (Linux)

The component answers only once the lightweight HPS-to-FPGA bridge is out of reset. How to get
there depends on the kernel of the board's image (check with `ls /sys/class/fpga-bridge
/sys/class/fpga_bridge`):

* **`/sys/class/fpga-bridge/` (with a hyphen)**: Altera's socfpga kernels from before the
  mainline FPGA framework, the images that load a bitstream with
  `dd if=@RBF@ of=/dev/fpga0`. Their bridge class has a writable `enable`:
  `echo 1 > /sys/class/fpga-bridge/lwhps2fpga/enable`.
* **`/sys/class/fpga_bridge/br0`, `br1`, ... (underscore)**: the FPGA bridge framework of
  mainline Linux, which the later Altera and Terasic socfpga kernels carry too (Intel's
  DE10-Nano image, built with linux-altera-ltsi 4.9, is one). Each bridge has only `name` and
  `state`, both read-only; there is no `enable`. Use one of:
  1. U-Boot (above): `fpga load` then `bridge enable` before booting Linux.
  2. A device-tree overlay on the FPGA region that programs the FPGA and enables the bridges it
     lists: `target = <&base_fpga_region>;` with `firmware-name = "@RBF@";` (the file in
     `/lib/firmware`) and `fpga-bridges = <&fpga_bridge0>;` (fpga_bridge0 is the
     lightweight bridge in socfpga.dtsi; its node must be `status = "okay"`). Applying it needs an
     image with overlay loading (for example the configfs interface of Altera's kernels,
     `/sys/kernel/config/device-tree/overlays/`).
  3. `bridge-enable = <1>;` in the fpga_bridge0 node of the board's device tree: the bridge
     driver enables the bridge when it probes (the FPGA must already be configured then).
  4. By hand, as root, once the FPGA is configured and no driver manages the bridges: take the
     lightweight bridge out of reset (bit 1 of the reset manager's brgmodrst register,
     0xFFD0501C) and make it visible on the L3 interconnect (remap register 0xFF800000,
     write-only; U-Boot writes 0x19 = lightweight bridge 0x10, HPS-to-FPGA 0x08, on-chip RAM at
     0x0 0x01). With BusyBox `devmem`:
     `devmem 0xFFD0501C 32 $(( $(devmem 0xFFD0501C 32) & ~0x2 ))` then
     `devmem 0xFF800000 32 0x19`.
  `cat /sys/class/fpga_bridge/br*/name /sys/class/fpga_bridge/br*/state` shows the result where
  a driver manages the bridges.

Sources (read, not run here): the two bridge drivers (Altera's 2013 fpga-bridge class with its
`enable` attribute; mainline `drivers/fpga/fpga-bridge.c`, `drivers/fpga/altera-hps2fpga.c` and
`Documentation/ABI/testing/sysfs-class-fpga-bridge`), `socfpga.dtsi`, U-Boot's
`arch/arm/mach-socfpga/reset_manager_gen5.c` and Intel's meta-de10-nano boot script; see
docs/ehw.md, "Checked against".
"""


def _bridge_text(rbf_stem: str) -> str:
    return _BRIDGE_TEXT.replace("@RBF@", f"{rbf_stem}.rbf")


def write_quartus_project(
    out_dir: str | os.PathLike,
    regmap: RegMap,
    ports: Sequence[Port],
    module: str,
    verilog_name: str,
    platform: str | Board,
) -> list[Path]:
    """Write the Quartus project for ``platform`` into ``out_dir`` (created if missing).

    ``verilog_name`` is the component's Verilog file as a POSIX path relative to
    ``out_dir`` (for example ``../vpld_x_axi.v``); a bare file name that is not in
    ``out_dir`` but in its parent folder is taken from there (``vpld-hw gen``'s
    layout: ``DIR/<module>.v`` beside ``DIR/quartus/``). Returns the files written.
    """
    board = load_board(platform)
    ports = list(ports)
    v = PurePosixPath(str(verilog_name))
    if v.is_absolute() or v.suffix not in (".v", ".sv") or not v.name:
        raise VpldError(field="verilog_name", value=str(verilog_name),
                        expected="a Verilog file (.v) relative to the project folder")
    if regmap.bus not in ("axi", "avalon", "pio"):
        raise VpldError(field="bus", value=regmap.bus, expected="axi, avalon or pio")
    pio_instances(regmap, ports)  # validates a pio map against the ports before anything is written
    check_hps_gpio(board)  # the system's GPIO_Enable against the GPIO ports the top level connects
    out = Path(out_dir)
    if len(v.parts) == 1 and not (out / v).exists() and (out.parent / v).exists():
        # the `vpld-hw gen` layout: DIR/<module>.v beside DIR/quartus/
        v = PurePosixPath("..") / v
    n = _names(module)
    files: dict[str, str] = {
        f"{n['project']}.qpf": qpf_text(module),
        f"{n['project']}.qsf": qsf_text(regmap, module, str(v), board),
        f"{n['project']}.sdc": sdc_text(regmap, board),
        f"{TOP}.v": top_verilog(regmap, ports, module, board),
        f"{SYSTEM}.tcl": qsys_script(regmap, ports, module, board),
        "build.sh": build_sh(regmap, module, board),
        "README.md": readme_text(regmap, module, str(v), board),
    }
    if regmap.bus != "pio":
        # _hw.tcl paths are relative to the _hw.tcl's folder (ip/)
        files[f"ip/{hw_tcl_name(module)}"] = hw_tcl(regmap, ports, module, [str(PurePosixPath("..") / v)])
    written = []
    for rel, text in files.items():
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written.append(path)
    sh = out / "build.sh"
    sh.chmod(sh.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return written
