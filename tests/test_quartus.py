"""The Platform Designer component, the qsys-script system and the DE10-Nano Quartus
project: checked with what runs here (tclsh with recording stubs for the qsys commands,
Verilator lint of the top level against stub modules, bash with fake Quartus tools).
Quartus itself cannot run here; see the report for what only Quartus can check."""

from __future__ import annotations

import copy
import itertools
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from vpld_hw.arch import resolve
from vpld_hw.errors import VpldError
from vpld_hw.gen import hwtcl, quartus
from vpld_hw.gen.ports import Port, module_name, ports
from vpld_hw.gen.regmap import build

BUSES = ("axi", "avalon", "pio")
BOARD = quartus.load_board("de10-nano")
# The HPS GPIOs of the DE10-Nano reference designs (intel/de10-nano-hardware
# create_qsys_de10-nano-base.tcl, Terasic's GHRD soc_system.qsys): USB PHY reset, Ethernet PHY
# interrupt, LTC connector, HPS LED, HPS KEY, G-sensor/ADC interrupt. altera_hps's GPIO_Enable
# has 100 entries indexed by GPIO number.
REF_GPIOS = [9, 35, 40, 53, 54, 61]
REF_GPIO_ENABLE_LENGTH = 100

# Every qsys / _hw.tcl command either file uses, recorded as one line per call.
_STUB_CMDS = ["set_module_property", "add_fileset", "set_fileset_property", "add_fileset_file", "add_interface", "set_interface_property", "add_interface_port", "set_interface_assignment", "create_system", "set_project_property", "add_instance", "set_instance_parameter_value", "add_connection", "set_connection_parameter_value", "save_system"]
TCL_STUB = "package provide qsys 16.1\n" + "\n".join(
    f'proc {c} {{args}} {{ puts [join [concat [list CALL {c}] $args] "\\t"] }}' for c in _STUB_CMDS
) + "\nsource [lindex $argv 0]\n"


def run_tcl(path: Path) -> list[tuple[str, ...]]:
    """Run a qsys Tcl file in tclsh with recording stubs; the calls it made, in order."""
    tclsh = shutil.which("tclsh")
    if tclsh is None:
        pytest.skip("tclsh is not installed")
    stub = path.parent / "_qsys_stub.tcl"
    stub.write_text(TCL_STUB)
    proc = subprocess.run([tclsh, str(stub), str(path)], capture_output=True, text=True, timeout=60, check=False)
    stub.unlink()
    assert proc.returncode == 0, f"tclsh failed on {path.name}: {proc.stderr}"
    calls = [tuple(line.split("\t")[1:]) for line in proc.stdout.splitlines() if line.startswith("CALL\t")]
    assert calls, f"{path.name} made no qsys calls"
    return calls


def of(calls, cmd):
    return [c[1:] for c in calls if c[0] == cmd]


def make(arch="hexapod-5-5", bus="axi"):
    rm = build(resolve(arch), bus)
    return rm, ports(rm), module_name(rm)


_DIR = {"in": "Input", "out": "Output", "inout": "Bidir"}
_TYPE = {"clock": "clock", "reset": "reset", "s_axi": "axi", "s_avalon": "avalon", "pio": "conduit"}


def declared_ports(calls) -> list[Port]:
    """The component's ports as the _hw.tcl declares them, in ports.Port form."""
    rev = {v: k for k, v in _DIR.items()}
    return [Port(name, rev[d], int(w), iface, role) for iface, name, role, d, w in of(calls, "add_interface_port")]


def check_hw_tcl(calls, rm, P, module) -> None:
    """Everything the _hw.tcl must declare for ``rm``/``P``; raises AssertionError."""
    assert declared_ports(calls) == list(P)
    ifaces = {name: (kind, end) for name, kind, end in of(calls, "add_interface")}
    assert ifaces == {p.interface: (_TYPE[p.interface], "end") for p in P}
    props = {(i, k): v for i, k, v in of(calls, "set_interface_property")}
    assert props[("reset", "associatedClock")] == "clock"
    assert props[("reset", "synchronousEdges")] == "BOTH"
    bus = {"axi": "s_axi", "avalon": "s_avalon", "pio": "pio"}[rm.bus]
    assert props[(bus, "associatedClock")] == "clock" and props[(bus, "associatedReset")] == "reset"
    if rm.bus == "axi":
        for k in ("readAcceptanceCapability", "writeAcceptanceCapability", "combinedAcceptanceCapability",
                  "readDataReorderingDepth"):
            assert props[(bus, k)] == "1", k
    if rm.bus == "avalon":
        assert props[(bus, "addressUnits")] == "WORDS"
        assert props[(bus, "readLatency")] == "0"  # variable latency: readdatavalid
        assert props[(bus, "maximumPendingReadTransactions")] == "1"
        assert props[(bus, "maximumPendingWriteTransactions")] == "1"
        assert props[(bus, "readWaitTime")] == "0" and props[(bus, "writeWaitTime")] == "0"  # waitrequest
    mod = dict(of(calls, "set_module_property"))
    assert mod["NAME"] == module
    filesets = [f[0] for f in of(calls, "add_fileset")]
    assert filesets == ["QUARTUS_SYNTH", "SIM_VERILOG"]
    tops = {(fs, k): v for fs, k, v in of(calls, "set_fileset_property")}
    assert tops[("QUARTUS_SYNTH", "TOP_LEVEL")] == module and tops[("SIM_VERILOG", "TOP_LEVEL")] == module
    assert [f[-1] for f in of(calls, "add_fileset_file")].count("TOP_LEVEL_FILE") == 1


# --------------------------------------------------------------------------- _hw.tcl


@pytest.mark.parametrize("bus", BUSES)
def test_hw_tcl_declares_exactly_the_ports(tmp_path, bus):
    rm, P, module = make(bus=bus)
    f = tmp_path / hwtcl.hw_tcl_name(module)
    f.write_text(hwtcl.hw_tcl(rm, P, module, [f"{module}.v"]))
    calls = run_tcl(f)
    check_hw_tcl(calls, rm, P, module)


def test_hw_tcl_wide_pio_ports(tmp_path):
    rm, P, module = make("charrec-f-52-78", "pio")  # 3770-bit CBS, 1248-bit outputs
    f = tmp_path / "c_hw.tcl"
    f.write_text(hwtcl.hw_tcl(rm, P, module, [f"{module}.v"]))
    check_hw_tcl(run_tcl(f), rm, P, module)


@pytest.mark.parametrize(
    "edit",
    [
        lambda t: t.replace("s_axi_awaddr awaddr Input 8", "s_axi_awaddr awaddr Input 9"),
        lambda t: t.replace("s_axi_bid bid Output 12", "s_axi_bid bid Input 12"),
        lambda t: t.replace("synchronousEdges BOTH", "synchronousEdges DEASSERT"),
        lambda t: t.replace("combinedAcceptanceCapability 1", "combinedAcceptanceCapability 4"),
        lambda t: "\n".join(ln for ln in t.splitlines() if "s_axi_wlast" not in ln),
    ],
)
def test_hw_tcl_check_catches_a_wrong_declaration(tmp_path, edit):
    rm, P, module = make(bus="axi")
    text = hwtcl.hw_tcl(rm, P, module, [f"{module}.v"])
    bad = edit(text)
    assert bad != text
    f = tmp_path / "bad_hw.tcl"
    f.write_text(bad)
    with pytest.raises(AssertionError):
        check_hw_tcl(run_tcl(f), rm, P, module)


def test_hw_tcl_bad_input():
    rm, P, module = make(bus="axi")
    with pytest.raises(VpldError, match="module"):
        hwtcl.hw_tcl(rm, P, "9bad name", ["x.v"])
    with pytest.raises(VpldError, match="files"):
        hwtcl.hw_tcl(rm, P, module, [])
    with pytest.raises(VpldError, match="reset"):
        hwtcl.hw_tcl(rm, [p for p in P if p.interface != "reset"], module, ["x.v"])
    with pytest.raises(VpldError, match="interface"):
        hwtcl.hw_tcl(rm, P + [Port("pio_x", "in", 3, "pio", "x")], module, ["x.v"])
    with pytest.raises(VpldError, match="unique"):
        hwtcl.hw_tcl(rm, P + [P[-1]], module, ["x.v"])


# --------------------------------------------------------------------------- project


def project(tmp_path, bus, arch="hexapod-5-5"):
    rm, P, module = make(arch, bus)
    out = tmp_path / "gen"
    (out / "quartus").mkdir(parents=True)
    (out / f"{module}.v").write_text(stub_component(module, P))
    written = quartus.write_quartus_project(out / "quartus", rm, P, module, f"../{module}.v", "de10-nano")
    return rm, P, module, out / "quartus", written


def stub_component(module, P) -> str:
    decl = {"in": "input wire", "out": "output wire", "inout": "inout wire"}
    body = [f"    {decl[p.direction]} {f'[{p.width - 1}:0] ' if p.width > 1 else ''}{p.name}" for p in P]
    outs = [f"    assign {p.name} = {p.width}'d0;" for p in P if p.direction == "out"]
    return ("/* verilator lint_off UNUSEDSIGNAL */\n/* verilator lint_off DECLFILENAME */\n"
            f"module {module} (\n" + ",\n".join(body) + "\n);\n" + "\n".join(outs) + "\nendmodule\n")


def stub_soc(soc_ports) -> str:
    decl = {"in": "input wire", "out": "output wire", "inout": "inout wire"}
    body = [f"    {decl[d]} {f'[{w - 1}:0] ' if w > 1 else ''}{n}" for n, d, w in soc_ports]
    outs = [f"    assign {n} = {w}'d0;" for n, d, w in soc_ports if d == "out"]
    return ("/* verilator lint_off UNUSEDSIGNAL */\n/* verilator lint_off UNDRIVEN */\n/* verilator lint_off DECLFILENAME */\n"
            f"module {quartus.SYSTEM} (\n" + ",\n".join(body) + "\n);\n" + "\n".join(outs) + "\nendmodule\n")


def qsf_assignments(qsf: Path) -> list[tuple[str, str]]:
    out = []
    for line in qsf.read_text().splitlines():
        m = re.match(r"set_global_assignment -name (\S+) (.+)$", line)
        if m:
            out.append((m.group(1), m.group(2).strip('"')))
    return out


@pytest.mark.parametrize("bus", BUSES)
def test_qsys_script_builds_the_documented_system(tmp_path, bus):
    rm, _P, module, qdir, _ = project(tmp_path, bus)
    calls = run_tcl(qdir / "soc_system.tcl")
    assert of(calls, "create_system") == [("soc_system",)]
    assert dict(of(calls, "set_project_property")) == {"DEVICE_FAMILY": "Cyclone V", "DEVICE": "5CSEBA6U23I7"}
    inst = dict(of(calls, "add_instance"))
    assert inst["hps_0"] == "altera_hps" and inst["clk_0"] == "clock_source"
    hps = {k: v for i, k, v in of(calls, "set_instance_parameter_value") if i == "hps_0"}
    for k, v in BOARD.hps["parameters"].items():
        assert hps[k] == v, k
    assert hps["LWH2F_Enable"] == "true" and hps["MEM_CLK_FREQ"] == "400.0" and hps["MEM_DQ_WIDTH"] == "32"
    gpio = hps["GPIO_Enable"].split()
    assert len(gpio) == REF_GPIO_ENABLE_LENGTH and set(gpio) == {"Yes", "No"}
    assert [k for k, g in enumerate(gpio) if g == "Yes"] == REF_GPIOS
    conns = [c[0:2] for c in of(calls, "add_connection")]
    for a, b in conns:  # every connection joins interfaces of instances that exist
        assert a.split(".")[0] in inst and b.split(".")[0] in inst, (a, b)
    base = {tuple(c[0].split("/")): int(c[2], 16) for c in of(calls, "set_connection_parameter_value")
            if c[1] == "baseAddress"}
    for a, b in base:
        assert (a, b) in conns
    lw = "hps_0.h2f_lw_axi_master"
    assert ("clk_0.clk", "hps_0.h2f_lw_axi_clock") in conns
    if bus in ("axi", "avalon"):
        slave = f"vpld_0.{'s_axi' if bus == 'axi' else 's_avalon'}"
        assert inst["vpld_0"] == module
        assert (lw, slave) in conns and base == {(lw, slave): 0x40000}
        assert ("clk_0.clk", "vpld_0.clock") in conns and ("clk_0.clk_reset", "vpld_0.reset") in conns
    else:
        pios = {i: t for i, t in inst.items() if t == "altera_avalon_pio"}
        assert len(pios) == len(rm.registers)
        params = {}
        for i, k, v in of(calls, "set_instance_parameter_value"):
            params.setdefault(i, {})[k] = v
        for r in rm.registers:
            i = f"pio_{r.name.lower()}"
            assert params[i]["width"] == str(r.width)
            assert params[i]["direction"] == ("Input" if r.access == "ro" else "Output")
            assert base[(lw, f"{i}.s1")] == BOARD.component_base + r.offset
        assert len(base) == len(rm.registers)
        spans = sorted(base.values())
        assert all(b - a >= quartus.PIO_SPAN for a, b in itertools.pairwise(spans))
    exports = {name: src for name, k, src in of(calls, "set_interface_property") if k == "EXPORT_OF"}
    for src in exports.values():
        assert src.split(".")[0] in inst
    assert exports["memory"] == "hps_0.memory" and exports["hps_io"] == "hps_0.hps_io"
    assert of(calls, "save_system") == [("soc_system.qsys",)]


@pytest.mark.parametrize("bus", BUSES)
def test_qsf_names_the_project_files(tmp_path, bus):
    _rm, _P, module, qdir, written = project(tmp_path, bus)
    proj = f"{module}_de10_nano"
    qsf = qdir / f"{proj}.qsf"
    a = qsf_assignments(qsf)
    g = dict(a)
    assert g["FAMILY"] == "Cyclone V" and g["DEVICE"] == "5CSEBA6U23I7" and g["TOP_LEVEL_ENTITY"] == "de10_nano_top"
    named = [v for k, v in a if k in ("VERILOG_FILE", "SDC_FILE", "QIP_FILE")]
    build_sh = (qdir / "build.sh").read_text()
    for f in named:
        if f.endswith(".qip"):  # made by qsys-generate in build.sh
            assert f == "soc_system/synthesis/soc_system.qip"
            assert "--output-directory=soc_system" in build_sh
        else:
            assert (qdir / f).is_file(), f
    # every HDL / constraint file of the project is used by someone
    hw = [p for p in written if p.name.endswith("_hw.tcl")]
    for p in written:
        rel = p.relative_to(qdir).as_posix()
        if p.suffix in (".v", ".sdc"):
            assert rel in named, rel
        if rel == "soc_system.tcl":
            assert "--script=soc_system.tcl" in build_sh
    if bus == "pio":
        assert f"../{module}.v" in named and not hw
    else:
        assert f"../{module}.v" not in named  # it comes with the system's .qip
        assert [p.parent.name for p in hw] == ["ip"] and "--search-path='ip/,$'" in build_sh
        files = [c for c in of(run_tcl(hw[0]), "add_fileset_file")]
        for f in files:
            assert (hw[0].parent / f[3]).resolve() == (qdir.parent / f"{module}.v").resolve()
    # the pins used, with IO standards
    text = qsf.read_text()
    assert "set_location_assignment PIN_V11 -to FPGA_CLK1_50" in text
    for k, pin in enumerate(BOARD.data["leds"]["pins"]):
        assert f"set_location_assignment PIN_{pin} -to LED[{k}]" in text
        assert f'IO_STANDARD "3.3-V LVTTL" -to LED[{k}]' in text
    assert (qdir / f"{proj}.qpf").read_text().count(f'PROJECT_REVISION = "{proj}"') == 1
    sdc = (qdir / f"{proj}.sdc").read_text()
    assert "create_clock -name FPGA_CLK1_50 -period 20.000 [get_ports {FPGA_CLK1_50}]" in sdc
    assert "derive_pll_clocks" in sdc and "derive_clock_uncertainty" in sdc


# SDC commands as recording stubs. get_ports returns the ports of its pattern that exist (the
# list passed on the command line; "X[*]" matches the bus X) and records every reference.
SDC_STUB = r"""
set ::PORTS [lindex $argv 1]
proc get_ports {args} {
    set out {}
    foreach a $args {
        if {$a eq "-nowarn"} { continue }
        foreach n $a {
            puts "PORT\t$n"
            regsub {\[\*\]$} $n {} base
            if {[lsearch -exact $::PORTS $base] >= 0} { lappend out $n }
        }
    }
    return $out
}
proc get_collection_size {c} { return [llength $c] }
foreach c {create_clock set_input_delay set_output_delay set_false_path derive_pll_clocks derive_clock_uncertainty} {
    proc $c {args} "puts \[join \[concat \[list CALL $c\] \$args\] \"\\t\"\]"
}
source [lindex $argv 0]
"""

JTAG_PORTS = ["altera_reserved_tck", "altera_reserved_tms", "altera_reserved_tdi", "altera_reserved_tdo"]


def run_sdc(path: Path, ports: list[str]) -> tuple[list[tuple[str, ...]], list[str]]:
    """Run an SDC file in tclsh with recording stubs, with ``ports`` existing: (calls, ports referenced)."""
    tclsh = shutil.which("tclsh")
    if tclsh is None:
        pytest.skip("tclsh is not installed")
    stub = path.parent / "_sdc_stub.tcl"
    stub.write_text(SDC_STUB)
    proc = subprocess.run([tclsh, str(stub), str(path), " ".join(ports)], capture_output=True, text=True,
                          timeout=60, check=False)
    stub.unlink()
    assert proc.returncode == 0, f"tclsh failed on {path.name}: {proc.stderr}"
    lines = proc.stdout.splitlines()
    calls = [tuple(ln.split("\t")[1:]) for ln in lines if ln.startswith("CALL\t")]
    refs = [ln.split("\t", 1)[1] for ln in lines if ln.startswith("PORT\t")]
    return calls, refs


@pytest.mark.parametrize("jtag", [False, True], ids=["no-jtag-logic", "with-signaltap"])
def test_sdc_constrains_what_exists(tmp_path, jtag):
    _rm, _P, module, qdir, _ = project(tmp_path, "axi")
    top = top_ports((qdir / "de10_nano_top.v").read_text())
    calls, refs = run_sdc(qdir / f"{module}_de10_nano.sdc", top + (JTAG_PORTS if jtag else []))
    cmds = [c[0] for c in calls]
    # every clock is created before the uncertainty is derived
    clocks = [c for c in calls if c[0] == "create_clock"]
    last_clock = max(i for i, c in enumerate(cmds) if c == "create_clock")
    assert cmds.index("derive_pll_clocks") > last_clock and cmds.index("derive_clock_uncertainty") > last_clock
    by_name = {c[c.index("-name") + 1]: c for c in clocks}
    assert by_name["FPGA_CLK1_50"][-1] == "FPGA_CLK1_50" and "20.000" in by_name["FPGA_CLK1_50"]
    for name, mhz in BOARD.hps["sdc_clocks"].items():  # [B] soc_system_timing.sdc
        assert f"{1000.0 / mhz:.3f}" in by_name[name] and by_name[name][-1] == name
    # every port the SDC names is a top-level port, or a JTAG port looked up without a warning
    assert set(refs) - set(JTAG_PORTS) <= set(top) | {"LED[*]"}
    for p in top:
        if p.startswith("hps_") and not p.startswith("hps_memory"):
            assert p in refs, p  # each HPS peripheral pin gets its false path
    jtag_calls = [c for c in calls if any("altera_reserved" in a for a in c)]
    if not jtag:
        assert jtag_calls == [] and "altera_reserved_tck" not in by_name
    else:  # Terasic's GHRD DE10_NANO_SOC_GHRD.sdc: 25 MHz, 3 ns delays (falling edge in)
        assert by_name["altera_reserved_tck"][-1] == "altera_reserved_tck" and "40.000" in by_name["altera_reserved_tck"]
        delays = {c[-1]: c for c in calls if c[0] in ("set_input_delay", "set_output_delay")}
        for pin in ("altera_reserved_tdi", "altera_reserved_tms"):
            assert delays[pin][0] == "set_input_delay" and "-clock_fall" in delays[pin] and "3.000" in delays[pin]
        assert delays["altera_reserved_tdo"][0] == "set_output_delay" and "3.000" in delays["altera_reserved_tdo"]


@pytest.mark.parametrize("bus", BUSES)
def test_top_level_matches_the_system_and_the_component(tmp_path, bus):
    rm, P, module, qdir, _ = project(tmp_path, bus)
    top = (qdir / "de10_nano_top.v").read_text()
    soc = quartus.soc_ports(rm, P, "de10-nano")

    def inst_ports(mod):
        m = re.search(rf"^\s*{mod} \w+ \((.*?)\n\s*\);", top, re.DOTALL | re.MULTILINE)
        assert m, mod
        return re.findall(r"\.(\w+)\s*\(", m.group(1))

    assert sorted(inst_ports("soc_system")) == sorted(n for n, _, _ in soc)
    if bus == "pio":
        assert inst_ports(module) == [p.name for p in P]
        # each PIO export drives / samples exactly its register's slice
        for c in quartus.pio_instances(rm, P):
            width = next(p.width for p in P if p.name == c.port)
            sl = "" if (c.lsb, c.width) == (0, width) else f"[{c.lsb + c.width - 1}:{c.lsb}]"
            assert f".{c.instance}_export (vpld_{c.port}{sl})" in top
    else:
        assert module not in top.split("module de10_nano_top", 1)[1]
    # the system's exports are the interfaces the qsys script exports
    calls = run_tcl(qdir / "soc_system.tcl")
    exported = {name for name, k, _ in of(calls, "set_interface_property") if k == "EXPORT_OF"}
    owner = {}
    for n, _, _ in soc:  # qsys names an exported port <interface>_<role>
        hits = [e for e in exported if n.startswith(e + "_")]
        assert len(hits) >= 1, n
        owner[n] = max(hits, key=len)
    assert set(owner.values()) == exported


def top_ports(top: str) -> list[str]:
    """The port names of de10_nano_top's header."""
    head = top.split("module de10_nano_top (", 1)[1].split(");", 1)[0]
    return re.findall(r"^\s*(?:input|output|inout)\s+wire\s+(?:\[[^\]]*\]\s*)?(\w+)", head, re.MULTILINE)


@pytest.mark.parametrize("bus", ["axi", "pio"])
def test_gpio_enable_matches_the_top_level(tmp_path, bus):
    """The GPIOs the emitted GPIO_Enable enables are the GPIO ports the top level connects, under
    the names Platform Designer gives them (<export>_<role>, role hps_io_gpio_inst_GPIO<kk>)."""
    _rm, _P, _module, qdir, _ = project(tmp_path, bus)
    calls = run_tcl(qdir / "soc_system.tcl")
    hps = {k: v for i, k, v in of(calls, "set_instance_parameter_value") if i == "hps_0"}
    gpio = hps["GPIO_Enable"].split()
    assert len(gpio) == REF_GPIO_ENABLE_LENGTH
    enabled = [k for k, g in enumerate(gpio) if g == "Yes"]
    assert enabled == REF_GPIOS
    exports = {name: src for name, k, src in of(calls, "set_interface_property") if k == "EXPORT_OF"}
    hps_io = next(name for name, src in exports.items() if src == "hps_0.hps_io")
    top = (qdir / "de10_nano_top.v").read_text()
    conn = dict(re.findall(r"^\s*\.(\w+)\s*\((\w+)\)", top, re.MULTILINE))
    gpio_ports = {p for p in conn if p.startswith(f"{hps_io}_hps_io_gpio_inst_")}
    assert gpio_ports == {f"{hps_io}_hps_io_gpio_inst_GPIO{k:02d}" for k in enabled}
    # each is wired to a port of the top level that exists
    assert {conn[p] for p in gpio_ports} == {f"hps_gpio_GPIO{k:02d}" for k in enabled}
    assert {conn[p] for p in gpio_ports} <= set(top_ports(top))


def board_with(edit) -> quartus.Board:
    data = copy.deepcopy(BOARD.data)
    edit(data["hps"])
    return quartus.Board("de10-nano", data)


def shifted(hps):
    """The data this file shipped with before issue 23: positions over 104 HPS I/O pins."""
    hps["gpio_enable"] = [17, 43, 48, 61, 62, 69]
    hps["gpio_enable_length"] = 104


def test_gpio_check_refuses_the_shifted_list(tmp_path):
    rm, P, module = make(bus="axi")
    board = board_with(shifted)
    out = tmp_path / "q"
    with pytest.raises(VpldError) as err:
        quartus.write_quartus_project(out, rm, P, module, "x.v", board)
    msg = str(err.value)
    assert "hps.gpio_enable" in msg and "de10_nano.toml" in msg
    assert "GPIO17" in msg and "hps_io_hps_io_gpio_inst_GPIO09" in msg
    assert not out.exists()  # nothing written
    for gen in (lambda: quartus.qsys_script(rm, P, module, board), lambda: quartus.top_verilog(rm, P, module, board)):
        with pytest.raises(VpldError, match="hps.gpio_enable"):
            gen()


def test_gpio_check_both_directions():
    # a port the list does not enable
    def extra_port(hps):
        hps["io"] = dict(hps["io"], gpio=hps["io"]["gpio"] + [["GPIO10", "inout"]])
    with pytest.raises(VpldError, match="GPIO10 but GPIO_Enable does not enable it"):
        quartus.check_hps_gpio(board_with(extra_port))
    # an enabled GPIO without a port
    with pytest.raises(VpldError, match="enables GPIO08 but the top level connects no such port"):
        quartus.check_hps_gpio(board_with(lambda h: h.update(gpio_enable=[8] + h["gpio_enable"])))
    # the emitted list checked on its own: one entry moved by one place
    ok = quartus.hps_gpio_enable(BOARD)
    quartus.check_hps_gpio(BOARD, ok)
    moved = ["No"] + ok[:-1]
    with pytest.raises(VpldError, match="GPIO10"):
        quartus.check_hps_gpio(BOARD, moved)


@pytest.mark.parametrize("edit, field", [
    (lambda h: h.update(gpio_enable=[9, 9, 35, 40, 53, 54, 61]), "hps.gpio_enable"),
    (lambda h: h.update(gpio_enable=[100]), "hps.gpio_enable"),
    (lambda h: h.update(gpio_enable=[-1]), "hps.gpio_enable"),
    (lambda h: h.update(gpio_enable="9"), "hps.gpio_enable"),
    (lambda h: h.update(gpio_enable=[9.0]), "hps.gpio_enable"),
    (lambda h: h.pop("gpio_enable"), "hps.gpio_enable"),
    (lambda h: h.update(gpio_enable_length=0), "hps.gpio_enable_length"),
    (lambda h: h.update(gpio_enable_length="100"), "hps.gpio_enable_length"),
    (lambda h: h.update(gpio_enable_positions=[17]), "hps.gpio_enable_positions"),
])
def test_gpio_enable_bad_data(edit, field):
    with pytest.raises(VpldError) as err:
        quartus.hps_gpio_enable(board_with(edit))
    assert field in str(err.value) and "de10_nano.toml" in str(err.value)


@pytest.mark.parametrize("bus", ["axi", "pio"])
def test_top_level_lints_with_verilator(tmp_path, bus):
    from vpld_hw.toolchain import verilator_env, verilator_root

    try:
        root = verilator_root()
    except RuntimeError as err:
        pytest.skip(str(err))
    rm, P, module, qdir, _ = project(tmp_path, bus)
    stubs = tmp_path / "stubs.v"
    text = stub_soc(quartus.soc_ports(rm, P, "de10-nano"))
    if bus == "pio":
        text += stub_component(module, P)
    stubs.write_text(text)
    cmd = [str(root / "bin" / "verilator"), "--lint-only", "-Wall", "--top-module", "de10_nano_top",
           str(qdir / "de10_nano_top.v"), str(stubs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=verilator_env(), timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "%Warning" not in proc.stderr, proc.stderr


def test_verilator_lint_catches_a_port_mismatch(tmp_path):
    from vpld_hw.toolchain import verilator_env, verilator_root

    try:
        root = verilator_root()
    except RuntimeError as err:
        pytest.skip(str(err))
    rm, P, module, qdir, _ = project(tmp_path, "pio")
    soc = [(n, d, w + 1 if n == "pio_in0_export" else w) for n, d, w in quartus.soc_ports(rm, P, "de10-nano")]
    (tmp_path / "stubs.v").write_text(stub_soc(soc) + stub_component(module, P))
    cmd = [str(root / "bin" / "verilator"), "--lint-only", "-Wall", "--top-module", "de10_nano_top",
           str(qdir / "de10_nano_top.v"), str(tmp_path / "stubs.v")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=verilator_env(), timeout=300, check=False)
    assert proc.returncode != 0 and "WIDTH" in proc.stderr


FAKE_TOOL = """#!/bin/sh
echo "$(basename "$0") $*" >> "$FAKE_LOG"
case "$(basename "$0")" in
  qsys-script) touch soc_system.qsys ;;
  qsys-generate) mkdir -p soc_system/synthesis/submodules
                 touch soc_system/synthesis/soc_system.qip soc_system/synthesis/submodules/hps_sdram_p0_pin_assignments.tcl ;;
  quartus_sh) case "$*" in *--flow*) mkdir -p output_files; touch output_files/x.sof ;; esac ;;
esac
if [ "$(basename "$0")" = "$FAKE_FAIL" ]; then exit 3; fi
exit 0
"""


def run_build(qdir: Path, tmp_path: Path, fail: str = "") -> tuple[int, list[str]]:
    bindir = tmp_path / "fakebin"
    bindir.mkdir(exist_ok=True)
    for tool in ("qsys-script", "qsys-generate", "quartus_map", "quartus_cdb", "quartus_sta", "quartus_sh", "quartus_cpf"):
        t = bindir / tool
        t.write_text(FAKE_TOOL)
        t.chmod(0o755)
    log = tmp_path / "calls.log"
    log.unlink(missing_ok=True)
    env = dict(os.environ, PATH=f"{bindir}:/usr/bin:/bin", FAKE_LOG=str(log), FAKE_FAIL=fail)
    proc = subprocess.run(["bash", str(qdir / "build.sh")], capture_output=True, text=True, env=env, timeout=60,
                          check=False)
    return proc.returncode, log.read_text().splitlines() if log.exists() else []


@pytest.mark.parametrize("bus", ["axi", "pio"])
def test_build_sh_runs_the_flow_in_order(tmp_path, bus):
    if shutil.which("bash") is None:
        pytest.skip("bash is not installed")
    _rm, _P, module, qdir, _ = project(tmp_path, bus)
    assert os.access(qdir / "build.sh", os.X_OK)
    proj = f"{module}_de10_nano"
    code, calls = run_build(qdir, tmp_path)
    assert code == 0
    # the order of Intel's (mks/qsys.mk, mks/quartus.mk) and Altera's GHRD (cv_soc_devkit_ghrd/Makefile) flows
    assert [c.split()[0] for c in calls] == ["qsys-script", "qsys-generate", "quartus_map", "quartus_cdb",
                                             "quartus_sta", "quartus_sh", "quartus_cpf"]
    assert calls[1].startswith("qsys-generate soc_system.qsys --synthesis=VERILOG --output-directory=soc_system")
    assert "--family=Cyclone V --part=5CSEBA6U23I7" in calls[1]
    assert calls[2] == f"quartus_map {proj} -c {proj}"
    assert calls[3] == f"quartus_cdb --merge {proj} -c {proj}"
    assert calls[4] == f"quartus_sta -t soc_system/synthesis/submodules/hps_sdram_p0_pin_assignments.tcl {proj}.qpf"
    assert calls[5] == f"quartus_sh --flow compile {proj} -c {proj}"
    assert calls[6] == f"quartus_cpf -c -o bitstream_compression=on output_files/{proj}.sof output_files/{proj}.rbf"


def test_build_sh_stops_at_the_first_error(tmp_path):
    if shutil.which("bash") is None:
        pytest.skip("bash is not installed")
    *_, qdir, _ = project(tmp_path, "axi")
    code, calls = run_build(qdir, tmp_path, fail="quartus_map")
    assert code != 0
    assert [c.split()[0] for c in calls] == ["qsys-script", "qsys-generate", "quartus_map"]
    code, calls = run_build(qdir, tmp_path, fail="quartus_cdb")
    assert code != 0 and calls[-1].startswith("quartus_cdb --merge")


def test_readme_says_what_to_run(tmp_path):
    _rm, _P, _module, qdir, _ = project(tmp_path, "axi")
    text = (qdir / "README.md").read_text()
    for needed in ("./build.sh", "quartus_pgm", ".rbf", "0xff240000", "Tested with: no Quartus version", "16.1",
                   "quartus_cdb --merge", "quartus_sta -t"):
        assert needed in text, needed
    # the bridge: the old sysfs file only where it exists, and the ways on the other kernels
    bridge = text.split("## Enable the lightweight bridge", 1)[1].split("\n## ", 1)[0]
    for needed in ("/sys/class/fpga-bridge/lwhps2fpga/enable", "/dev/fpga0", "/sys/class/fpga_bridge/",
                   "read-only", "bridge enable", "fpga-bridges = <&fpga_bridge0>", "bridge-enable = <1>",
                   "0xFFD0501C", "0xFF800000 32 0x19"):
        assert needed in bridge, needed


def test_project_bad_input(tmp_path):
    rm, P, module = make(bus="axi")
    with pytest.raises(VpldError, match="platform"):
        quartus.write_quartus_project(tmp_path, rm, P, module, "x.v", "de0-nano")
    with pytest.raises(VpldError, match="verilog_name"):
        quartus.write_quartus_project(tmp_path, rm, P, module, "/abs/x.v", "de10-nano")
    with pytest.raises(VpldError, match="verilog_name"):
        quartus.write_quartus_project(tmp_path, rm, P, module, "x.vhd", "de10-nano")
    rmp, Pp, mp = make(bus="pio")
    short = [p if p.name != "pio_cbs" else Port("pio_cbs", "in", p.width - 1, "pio", "cbs") for p in Pp]
    with pytest.raises(VpldError, match="pio_cbs"):
        quartus.write_quartus_project(tmp_path / "p", rmp, short, mp, "x.v", "de10-nano")
    flipped = [p if p.name != "pio_y" else Port("pio_y", "in", p.width, "pio", "y") for p in Pp]
    with pytest.raises(VpldError, match="direction"):
        quartus.write_quartus_project(tmp_path / "p", rmp, flipped, mp, "x.v", "de10-nano")
    assert not (tmp_path / "p").exists()  # nothing written on bad input
