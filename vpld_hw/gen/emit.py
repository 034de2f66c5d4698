"""Write a generated EHW to a directory, all or nothing.

``generate()`` builds everything in a temporary sibling directory and renames
it into place at the end, so a failure (bad input, a back-end error, Ctrl-C)
never leaves a half-written output that looks finished. Every output
directory carries ``manifest.json`` (architecture, bus, options, generator
fingerprint, each file's sha256): it is how ``--force`` recognises a previous
output it may replace, and how the co-simulation cache knows when to rebuild.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from ..arch import Architecture
from ..cache import staged_dir
from ..cbs import CBS
from ..errors import VpldError
from . import regmap as regmap_mod
from .faults import Fault
from .ports import module_name, ports

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "vpld-hw/gen/1"
PLATFORMS = ("de10-nano", "ulx3s-85f")  # a Quartus project; the ULX3S build plan / bitstream (gen/board.py)
LINT_WAIVERS = Path(__file__).with_name("lint_waivers.vlt")


@lru_cache(maxsize=1)
def generator_fingerprint() -> str:
    """sha256 over the generator's own sources: a changed generator means new HDL."""
    h = hashlib.sha256()
    # the UART bridge takes its protocol constants from the host driver's module
    uart_protocol = Path(__file__).parent.parent / "driver" / "uart.py"
    for p in sorted(Path(__file__).parent.glob("*.py")) + [LINT_WAIVERS, uart_protocol]:
        if p.exists():
            h.update(p.name.encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def verilog(arch: Architecture, bus: str = "axi", *, frozen: CBS | None = None,
            fault: Fault | None = None, uart: dict | None = None) -> tuple[str, str]:
    """(module name, Verilog text) from Amaranth's back end (its bundled Yosys).

    ``fault`` builds a deliberately broken design for the mutation test.
    """
    from amaranth.back import verilog as back

    from .top import EHW, FrozenEHW

    if frozen is not None:
        name = frozen_module_name(arch)
        top = FrozenEHW(arch, frozen.flat.tolist())
    else:
        rm = regmap_mod.build(arch, bus, uart=uart)
        name = module_name(rm)
        top = EHW(rm, fault=fault)
    return name, back.convert(top, name=name, emit_src=False)


def multibus_verilog(arch: Architecture, *, fault: Fault | None = None) -> tuple[str, str]:
    """(module name, Verilog) of every bus's EHW side by side (see top.MultiBusEHW)."""
    from amaranth.back import verilog as back

    from .top import MultiBusEHW

    name = f"vpld_{arch.name.replace('-', '_')}_allbus"
    return name, _share_core(back.convert(MultiBusEHW(arch, fault=fault), name=name, emit_src=False), name)


_MODULE = re.compile(r"^module (\S+) \(([^)]*)\);$", re.M)


def _share_core(text: str, top: str) -> str:
    """One core module for all the buses' EHWs of a multi-bus model.

    Amaranth writes a copy of the (identical) core hierarchy for each bus;
    for the big fixed-point cores that triples megabytes of C++. The buses'
    EHWs instantiate the core with named ports, so every bus after the first
    instantiates the first one's core module instead, and its own copy goes.
    Skipped (the text returned unchanged) if the copies' ports differ.
    """
    from .regmap import BUSES

    heads = {m.group(1): {p.strip() for p in m.group(2).split(",")} for m in _MODULE.finditer(text)}
    first = f"\\{top}.{BUSES[0]}.core"
    if first not in heads:
        return text
    blocks = re.split(r"(?m)^(?=module )", text)
    keep, drop = [], {}
    for bus in BUSES[1:]:
        other = f"\\{top}.{bus}.core"
        if heads.get(other) != heads[first]:
            return text
        drop[bus] = other
    out = []
    for block in blocks:
        m = _MODULE.match(block)
        name = m.group(1) if m else None
        if name is not None and any(name == d or name.startswith(d + ".") for d in drop.values()):
            continue
        for d in drop.values():
            block = block.replace(f"  {d}  core (", f"  {first}  core (")
        out.append(block)
    return "".join(out)


def probed_core_verilog(arch: Architecture, *, fault: Fault | None = None) -> tuple[str, str]:
    """(module name, Verilog) of the bare core with probe outputs (see top.ProbedCore).

    Ports: ``cbs``, ``x``, ``y``, ``probe``, plus ``clk``/``rst`` when the
    architecture is pipelined (a combinational core has no clock).
    """
    from amaranth.back import verilog as back

    from .top import ProbedCore

    name = f"vpld_{arch.name.replace('-', '_')}_core"
    return name, back.convert(ProbedCore(arch, fault=fault), name=name, emit_src=False)


def frozen_module_name(arch: Architecture) -> str:
    base = "".join(c if c.isalnum() else "_" for c in arch.name).lower()
    return f"vpld_{base}_frozen"


@dataclass
class Output:
    out_dir: Path
    files: list[str] = field(default_factory=list)
    module: str = ""


def _check_out_dir(out: Path, force: bool) -> None:
    if not out.exists():
        return
    if not out.is_dir():
        raise VpldError("exists and is not a directory", field="--out", value=str(out), expected="a new or empty directory")
    content = list(out.iterdir())
    if not content:
        return
    ours = (out / MANIFEST).is_file() and _is_manifest(out / MANIFEST)
    if force and ours:
        return
    what = "a previous vpld-hw gen output (use --force to replace it)" if ours else "other content"
    raise VpldError(f"directory holds {what}", field="--out", value=str(out), expected="a new or empty directory")


def _is_manifest(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("format") == MANIFEST_FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def generate(
    arch: Architecture,
    out: str | Path,
    *,
    bus: str = "axi",
    platform: str | None = None,
    frozen: CBS | None = None,
    force: bool = False,
    fault: Fault | None = None,
    uart: dict | None = None,
    build: bool = False,
) -> Output:
    """Write the EHW for ``arch`` to ``out``; see the module docstring.

    ``fault`` is for the mutation test only (the manifest records it). ``uart``: the link
    of a ``bus="uart"`` design (:func:`vpld_hw.gen.regmap.uart_link`; default 115,200 baud
    at 25 MHz). ``build`` with ``platform="ulx3s-85f"``: run the board build here (the ``.bit``;
    refused, nothing written, if the board clock is not met).
    """
    out = Path(out)
    if bus not in regmap_mod.ALL_BUSES:
        raise VpldError(field="--bus", value=bus, expected=" or ".join(regmap_mod.ALL_BUSES))
    if platform is not None and platform not in PLATFORMS:
        raise VpldError(field="--platform", value=platform, expected=" or ".join(PLATFORMS))
    if platform == "de10-nano" and bus in regmap_mod.SERIAL_BUSES:
        raise VpldError("the DE10-Nano project puts the EHW on the HPS bridge", field="--bus", value=bus,
                        expected=f"{' or '.join(regmap_mod.BUSES)} with --platform {platform}")
    if platform == "ulx3s-85f" and bus != "uart":
        raise VpldError("the ULX3S build puts the EHW behind the board's USB UART", field="--bus", value=bus,
                        expected=f"uart with --platform {platform}")
    if build and platform != "ulx3s-85f":
        raise VpldError("--build runs the open ECP5 flow here", field="--build", value=platform,
                        expected="--platform ulx3s-85f (the DE10-Nano project is built in Quartus)")
    if frozen is not None:
        if frozen.arch.hash != arch.hash:
            raise VpldError(
                f"the CBS is for architecture {frozen.arch.name!r}",
                field="--freeze",
                value=frozen.arch.name,
                expected=f"a CBS of {arch.name!r}",
            )
        if platform is not None:
            raise VpldError(
                "a frozen core has no bus interface to put in a Platform Designer system",
                field="--platform",
                value=platform,
                expected="no --platform with --freeze (instantiate the frozen module in your own design)",
            )
    _check_out_dir(out, force)
    # raises on maps that do not fit
    rm = None if frozen is not None else regmap_mod.build(arch, bus, uart=uart)

    with staged_dir(out) as tmp:
        result = _write_all(arch, tmp, bus, platform, frozen, rm, fault, build)
    result.out_dir = out
    return result


def _write_all(arch, tmp: Path, bus, platform, frozen, rm, fault=None, build=False) -> Output:
    name, text = verilog(arch, bus, frozen=frozen, fault=fault, uart=None if rm is None else rm.uart)
    res = Output(tmp, module=name)

    def put(rel: str, data: str) -> None:
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(data)
        res.files.append(rel)

    put(f"{name}.v", text)
    put("lint_waivers.vlt", LINT_WAIVERS.read_text())
    options: dict = {"bus": None if frozen is not None else bus, "platform": platform}
    if rm is not None and rm.uart is not None:
        options["uart"] = dict(rm.uart)
    if fault is not None:
        options["fault"] = fault.describe()  # a deliberately broken design (mutation test)
    if frozen is not None:
        options["frozen"] = True
        put("frozen_cbs.json", json.dumps(frozen.to_json(), indent=1) + "\n")
    else:
        put("regmap.json", regmap_mod.dumps(rm))
        put(f"{name}_regmap.h", rm.c_header())
        if bus not in regmap_mod.SERIAL_BUSES:  # a Platform Designer component only on the HPS buses
            from .hwtcl import hw_tcl

            put(f"{name}_hw.tcl", hw_tcl(rm, ports(rm), name, [f"{name}.v"]))
        if platform == "ulx3s-85f":
            import tempfile

            from .board import write_board

            with tempfile.TemporaryDirectory(prefix="vpld-board-") as scratch:
                res.files += [f"ulx3s/{f}" for f in write_board(platform, rm, name, tmp / "ulx3s", build=build,
                                                                  scratch=Path(scratch))]
            options["build"] = build
        elif platform is not None:
            from .quartus import write_quartus_project

            qdir = tmp / "quartus"
            write_quartus_project(qdir, rm, ports(rm), name, f"../{name}.v", platform)
            res.files += sorted(str(p.relative_to(tmp)) for p in qdir.rglob("*") if p.is_file())
    manifest = {
        "format": MANIFEST_FORMAT,
        "arch": arch.name,
        "arch_hash": arch.hash,
        "hw_hash": arch.hw_hash,
        "module": name,
        "options": options,
        "generator": generator_fingerprint(),
        "files": {rel: hashlib.sha256((tmp / rel).read_bytes()).hexdigest() for rel in sorted(set(res.files))},
    }
    (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    res.files.append(MANIFEST)
    return res


def lint_args() -> Sequence[str]:
    """Verilator lint options every generated design must pass with zero warnings."""
    return ["--lint-only", "-Wall", str(LINT_WAIVERS)]
