"""Build generated EHW with Verilator under cocotb, cached; run bus scripts on it.

Builds are cached in ``cache_dir("verilator")`` under a key made of the
architecture's ``hw_hash``, the bus, the generator's fingerprint (its own
source), and the Verilator and cocotb versions: a changed generator or tool
means a rebuild, an unchanged one costs nothing. A build is made in a
temporary directory and renamed into place, so an interrupted build is never
mistaken for a good one.

:func:`run_script` runs :mod:`vpld_hw.cosim.tb_script` in the simulator: a list
of bus operations goes in as JSON, what the hardware answered comes back as
JSON. The comparison with the software VPLD happens in the caller, in plain
Python.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ..arch import Architecture
from ..cache import cache_dir, staged_dir
from ..errors import VpldError
from .verilator import check_compilers, environ, tool_versions, trace_args

TB_MODULE = "vpld_hw.cosim.tb_script"
BUILD_OPTIONS = "public-depth-1"  # what _runner() changes in cocotb's build: part of the cache key
BIG_VERILOG = 1_000_000  # bytes of generated Verilog above which the C++ is compiled without optimisation
UART_SIM_BAUD = 3_125_000  # 25 MHz / 8: the co-simulation's UART link (the fewest clocks per bit the bridge takes)
ALL_BUSES = "all"  # one model with the EHW behind every bus (vpld_hw.gen.top.MultiBusEHW)


@dataclass(frozen=True)
class Build:
    arch: Architecture
    bus: str
    module: str
    directory: Path  # the cache entry: hdl/ (vpld-hw gen output) and sim/ (Verilator)

    @property
    def sim_dir(self) -> Path:
        return self.directory / "sim"

    @property
    def regmap(self) -> dict:
        return self.regmap_for(self.bus)

    def regmap_path(self, bus: str) -> Path:
        """The register map of ``bus`` (a multi-bus build has one per bus)."""
        return regmap_path(self.directory / "hdl", self.bus, bus)

    def regmap_for(self, bus: str) -> dict:
        return json.loads(self.regmap_path(bus).read_text())


def build(arch: Architecture, bus: str = "axi", *, fault: Any = None, waves: bool = False,
          uart: dict | None = None) -> Build:
    """The cached Verilator build of ``arch`` behind ``bus`` (built if missing).

    ``fault`` (a :class:`vpld_hw.gen.faults.Fault`) builds a deliberately
    broken design for the mutation test; ``waves`` a build that records an FST
    waveform (slower; the checker uses it to record failing vectors). ``uart``:
    the link of a ``bus="uart"`` build (:func:`vpld_hw.gen.regmap.uart_link`; the
    co-simulation uses a fast one, few clocks per bit). All are part of the cache key.
    """
    from ..gen.emit import generator_fingerprint
    from ..toolchain import verilator_env

    env = verilator_env()
    check_compilers(env)
    if bus == "uart" and uart is None:
        from ..gen.regmap import uart_link

        uart = uart_link()
    wave_format = ("fst" if trace_args(env) else "vcd") if waves else ""
    key = hashlib.sha256(
        "\0".join([arch.hw_hash, bus, generator_fingerprint(), tool_versions(env), BUILD_OPTIONS,
                   "" if fault is None else fault.check(arch).key(), wave_format]
                  + ([] if uart is None else [json.dumps(uart, sort_keys=True)])).encode()
    ).hexdigest()[:16]
    root = cache_dir("verilator")
    entry = root / f"{arch.name}-{bus}{'' if fault is None else '-' + fault.kind}{'-waves' if waves else ''}-{key}"
    if (entry / "ok").is_file():
        manifest = json.loads((entry / "hdl" / "manifest.json").read_text())
        return Build(arch, bus, manifest["module"], entry)

    with staged_dir(entry, replace=False) as tmp:
        hdl = tmp / "hdl"
        module = write_hdl(arch, bus, hdl, fault, uart)
        from cocotb_tools.runner import VerilatorControlFile

        benv = dict(env)
        if (hdl / f"{module}.v").stat().st_size > BIG_VERILOG:
            # Megabytes of Verilog become tens of megabytes of C++: without
            # optimisation g++ builds it several times faster, and the short
            # checks such a design gets do not need the speed.
            benv["MAKEFLAGS"] = (benv.get("MAKEFLAGS", "") + " OPT_FAST=-O0 OPT_SLOW=-O0").strip()
        try:
            with environ(benv):  # the runner looks Verilator up on PATH
                _runner().build(
                    sources=[VerilatorControlFile(hdl / "lint_waivers.vlt"), hdl / f"{module}.v"],
                    hdl_toplevel=module,
                    build_dir=tmp / "sim",
                    build_args=["-O2", "--x-assign", "0", "--x-initial", "0"] + (trace_args(env) if waves else []),
                    waves=waves,
                    log_file=tmp / "build.log",
                )
        except (SystemExit, subprocess.CalledProcessError, RuntimeError) as err:
            log = (tmp / "build.log").read_text()[-2000:] if (tmp / "build.log").exists() else ""
            raise VpldError(f"Verilator build failed: {err}\n{log}", field="build", value=module) from None
        (tmp / "ok").write_text(key + "\n")
    return Build(arch, bus, module, entry)


def _runner():
    """cocotb's Verilator runner, building without ``--public-flat-rw``.

    cocotb's runner makes every signal of the design public so a test can
    reach internal nets; that keeps Verilator from optimising them away and
    multiplies the C++ (and the simulation time) of the big fixed-point cores.
    Our testbenches touch only the top level's ports, which stay public, and
    the checker traces internal signals with the probed core (bulk mode).
    """
    from cocotb_tools.runner import Verilator

    class PortsOnly(Verilator):
        def _build_command(self):
            cmds = super()._build_command()
            i = cmds[0].index("--public-flat-rw")
            cmds[0][i : i + 1] = ["--public-depth", "1"]  # the top level (its ports) stays visible to cocotb
            return cmds

    return PortsOnly()


def write_hdl(arch: Architecture, bus: str, hdl: Path, fault: Any = None, uart: dict | None = None) -> str:
    """What a Verilator build of ``arch`` behind ``bus`` compiles, written to ``hdl`` (new): the
    output of ``vpld-hw gen`` for one bus, or for ``bus="all"`` the multi-bus model; its module name."""
    if bus == ALL_BUSES:
        return _write_multibus(arch, hdl, fault)
    from ..gen.emit import generate

    return generate(arch, hdl, bus=bus, fault=fault, uart=uart).module


def regmap_path(directory: Path, build_bus: str, bus: str) -> Path:
    """The register map of ``bus`` in a build directory made by :func:`write_hdl` for ``build_bus``."""
    if build_bus == ALL_BUSES:
        return directory / f"regmap-{bus}.json"
    if bus != build_bus:
        raise VpldError(field="bus", value=bus, expected=f"{build_bus} (the bus of this build)")
    return directory / "regmap.json"


def _write_multibus(arch: Architecture, hdl: Path, fault: Any) -> str:
    """The multi-bus model's Verilog, each bus's register map, and a manifest."""
    from ..gen import regmap as regmap_mod
    from ..gen.emit import LINT_WAIVERS, multibus_verilog

    module, text = multibus_verilog(arch, fault=fault)
    hdl.mkdir(parents=True)
    (hdl / f"{module}.v").write_text(text)
    (hdl / "lint_waivers.vlt").write_text(LINT_WAIVERS.read_text())
    for b in regmap_mod.BUSES:
        (hdl / f"regmap-{b}.json").write_text(regmap_mod.dumps(regmap_mod.build(arch, b)))
    (hdl / "manifest.json").write_text(json.dumps({"module": module, "buses": list(regmap_mod.BUSES)}) + "\n")
    return module


def run_script(b: Build, ops: list[dict[str, Any]], *, timeout_cycles: int = 200,
               wave: Path | None = None, bus: str | None = None, cycles: bool = False) -> list[dict]:
    """Run bus operations on the simulated EHW; returns one answer per operation.

    Operations (``op`` key): ``read`` {addr}, ``write`` {addr, data, strb?},
    ``burst_read`` {addr, len, burst?, id?, size?}, ``burst_write`` {addr,
    data: [...], burst?, id?, size?, strb?}, ``pio_set`` {port, value},
    ``pio_slice`` {port, lsb, width, value} (one PIO register of a conduit),
    ``pio_get`` {port}, ``wait`` {cycles}. An operation whose handshake does not
    complete within ``timeout_cycles`` answers ``{"timeout": true}``. ``wave``:
    where to put the FST waveform of the run (needs a ``build(..., waves=True)``).
    ``bus``: which bus to drive on a multi-bus build (default: the build's).
    On PIO, ``read`` / ``write`` {addr, data?, strb?} address the PIO map's
    registers (slices of the conduits, as the ``ehw-sim`` PIO bus does).
    ``cycles``: every answer also says how many clocks its operation took.
    """
    from cocotb_tools.runner import get_runner

    from ..toolchain import verilator_env

    env = verilator_env()
    with tempfile.TemporaryDirectory(prefix="vpld-tb-") as tmp:
        plan = Path(tmp) / "plan.json"
        result = Path(tmp) / "result.json"
        bus = bus or b.bus
        if bus == ALL_BUSES:
            raise VpldError(field="bus", value=bus, expected="the bus to drive on a multi-bus build (axi, avalon, pio)")
        plan.write_text(json.dumps({"bus": bus, "ops": ops, "timeout": timeout_cycles, "cycles": cycles,
                                    "regmap": b.regmap_for(bus) if bus == "pio" else None}))
        with environ(env):
            xml = get_runner("verilator").test(
                test_module=TB_MODULE,
                hdl_toplevel=b.module,
                hdl_toplevel_lang="verilog",  # a fresh runner has no build state to infer it from
                build_dir=b.sim_dir,
                test_dir=tmp,
                extra_env={"VPLD_TB_PLAN": str(plan), "VPLD_TB_RESULT": str(result)},
                results_xml=str(Path(tmp) / "results.xml"),
                log_file=Path(tmp) / "sim.log",
                waves=wave is not None,
            )
        _check_testbench(xml, result, Path(tmp), b.module)
        if wave is not None:
            dumps = [p for pat in ("*.fst", "*.vcd") for d in (Path(tmp), b.sim_dir) for p in sorted(d.glob(pat))]
            if not dumps:
                raise VpldError("the simulation wrote no waveform", field="wave", value=str(wave),
                                expected="a build made with waves=True")
            shutil.move(str(dumps[0]), wave)
        return json.loads(result.read_text())


TB_UART = "vpld_hw.cosim.tb_uart"


def run_uart(b: Build, steps: list[dict[str, Any]], *, quiet_bytes: int = 64) -> list[dict]:
    """Run the host's UART driver against a ``bus="uart"`` build over a bit-level simulated line.

    ``steps``: see :mod:`vpld_hw.cosim.tb_uart` (``batch`` of ops through
    :class:`~vpld_hw.driver.uart.UartBus`, ``raw`` bytes with optional framing errors,
    ``evaluate`` through the VPLD driver). Returns one answer per step, then a summary
    (``bad_stop_bits`` the host's UART saw, the ``error`` output at the end).
    """
    from cocotb_tools.runner import get_runner

    from ..toolchain import verilator_env

    if b.bus != "uart":
        raise VpldError(field="bus", value=b.bus, expected="a uart build")
    rm = b.regmap
    env = verilator_env()
    with tempfile.TemporaryDirectory(prefix="vpld-tb-uart-") as tmp:
        plan = Path(tmp) / "plan.json"
        result = Path(tmp) / "result.json"
        plan.write_text(json.dumps({"link": rm["uart"], "clock_ns": round(1e9 / rm["uart"]["clock_hz"]),
                                    "arch": b.arch.name, "hardware": asdict(b.arch.hardware), "regmap": rm, "steps": steps,
                                    "quiet_bytes": quiet_bytes}))
        with environ(env):
            xml = get_runner("verilator").test(
                test_module=TB_UART,
                hdl_toplevel=b.module,
                hdl_toplevel_lang="verilog",
                build_dir=b.sim_dir,
                test_dir=tmp,
                extra_env={"VPLD_TB_PLAN": str(plan), "VPLD_TB_RESULT": str(result)},
                results_xml=str(Path(tmp) / "results.xml"),
                log_file=Path(tmp) / "sim.log",
            )
        _check_testbench(xml, result, Path(tmp), b.module)
        return json.loads(result.read_text())


def _check_testbench(xml, result: Path, tmp: Path, module: str) -> None:
    """Raise with the failing test cases and the simulation log's end unless the testbench passed."""
    failures = [
        (tc.get("name"), (f.get("message") or "")[:500])
        for tc in ET.parse(xml).getroot().iter("testcase")
        for f in list(tc.iter("failure")) + list(tc.iter("error"))
    ]
    if failures or not result.exists():
        log = (tmp / "sim.log").read_text()[-3000:] if (tmp / "sim.log").exists() else ""
        raise VpldError(f"testbench failed: {failures}\n{log}", field="cosim", value=module)
