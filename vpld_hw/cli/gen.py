"""`vpld-hw gen` and the other hardware-generator commands."""

from __future__ import annotations

import argparse
import json

from .common import positive, seed




def _frozen_cbs(arch, path: str, unit: str | None):
    """The CBS to freeze: a CBS file, or one unit (block) of an evolved genome file."""
    import numpy as np

    from ..cbs import CBS, check_configs
    from ..evolve.run import GENOME_FORMAT
    from ..cbs import load as load_cbs
    from ..errors import VpldError

    try:
        data = json.loads(open(path, encoding="utf-8").read())
    except (OSError, ValueError):
        data = None  # load_cbs reports the file's problem
    if not (isinstance(data, dict) and data.get("format") == GENOME_FORMAT):
        if unit is not None:
            raise VpldError("--unit selects a block of an evolved genome file", field="--unit", value=unit,
                            expected=f"no --unit with a CBS file, or a {GENOME_FORMAT} file")
        return load_cbs(arch, path)
    genome = data.get("genome") if isinstance(data.get("genome"), dict) else {}
    units = [k for k, v in genome.items() if np.ndim(v) == 2]
    if unit not in units:
        raise VpldError("which unit of the genome to freeze", source=path, field="--unit", value=unit,
                        expected="one of " + ", ".join(units))
    h = (data.get("meta") or {}).get("arch_hash")
    if h is not None and h != arch.hash:
        raise VpldError(f"the genome was evolved for {data['meta'].get('arch')!r}", source=path,
                        field="meta.arch_hash", value=h, expected=arch.hash)
    flat = check_configs(arch, np.asarray(genome[unit]), strict=True, source=path, field=f"genome.{unit}")
    return CBS(arch, flat)


def cmd_gen(args: argparse.Namespace) -> int:
    from ..arch import resolve
    from ..errors import VpldError
    from ..gen.emit import generate

    arch = resolve(args.arch)
    if args.unit is not None and not args.freeze:
        raise VpldError("--unit needs --freeze GENOME", field="--unit", value=args.unit, expected="--freeze too")
    frozen = _frozen_cbs(arch, args.freeze, args.unit) if args.freeze else None
    bus = args.bus or "axi"
    if frozen is not None and args.bus is not None:
        raise VpldError(
            "a frozen core has no bus interface (its ports are x and y)",
            field="--bus",
            value=args.bus,
            expected="no --bus with --freeze",
        )
    uart = None
    if getattr(args, "baud", None) is not None:
        if bus != "uart":
            raise VpldError("--baud sets the UART link", field="--baud", value=args.baud, expected="--bus uart too")
        from ..gen.regmap import uart_link

        uart = uart_link(args.baud)
    if args.strict and args.platform != "de10-nano":  # the ULX3S --build routes and refuses a missed clock itself
        raise VpldError("--strict refuses what will not fit the DE10-Nano", field="--strict", value=True,
                        expected="--platform de10-nano too")
    if args.platform == "de10-nano" and frozen is None and args.fit_check != "off":
        _fit_check(arch, bus, args)
    out = generate(arch, args.out, bus=bus, platform=args.platform, frozen=frozen, force=args.force, uart=uart,
                   build=args.build)
    if args.json:
        print(json.dumps({"out": str(out.out_dir), "module": out.module, "files": sorted(out.files)}, indent=2))
    else:
        what = "frozen core" if frozen is not None else f"{bus} EHW"
        print(f"{arch.name}: {what} '{out.module}' -> {out.out_dir}/ ({len(out.files)} files)")
        for f in sorted(out.files):
            print(f"  {f}")
    return 0


def _fit_check(arch, bus: str, args: argparse.Namespace) -> None:
    """Warn (stderr) when the design will not fit the board or close timing; refuse with --strict."""
    import sys

    from ..errors import VpldError
    from ..gen import fit
    from .common import spinner

    with spinner() as bar:
        task = bar.add_task(f"{arch.name} {bus}: fit check for {args.platform}", total=None)
        rep = fit.check(arch, bus, args.platform, estimate=args.fit_check,
                        progress=lambda m: bar.update(task, description=m))
    # every figure, with the rung it stands on (on stderr: the --json output stays clean)
    head = f"{arch.name} {bus} on {args.platform}"
    for f in rep.warnings:
        print(f"vpld-hw: warning: {head}: {f.what} {f.verdict}: {f.text} [{f.rung}]", file=sys.stderr)
    rest = [f for f in rep.findings if not f.warning]
    if rest:
        print(f"vpld-hw: note: {head}: " + "; ".join(f"{f.what} {f.verdict}: {f.text} [{f.rung}]" for f in rest),
              file=sys.stderr)
    for n in rep.notes:
        print(f"vpld-hw: note: {n}", file=sys.stderr)
    if args.strict and rep.problems:
        what = "; ".join(f"{f.what} {f.verdict}: {f.text} [{f.rung}]" for f in rep.problems)
        raise VpldError(f"will not fit or close timing on {args.platform}: {what}", field="--strict", value=True,
                        expected="an architecture that fits (nothing was written)")


def cmd_synth(args: argparse.Namespace) -> int:
    import tempfile
    from pathlib import Path

    from ..arch import resolve
    from ..cbs import load as load_cbs
    from ..gen.emit import verilog
    from ..gen.synth import estimate

    arch = resolve(args.arch)
    frozen = load_cbs(arch, args.freeze) if args.freeze else None
    results = []
    buses = ["frozen"] if frozen is not None else (args.bus or ["axi"])
    for bus in buses:
        with tempfile.TemporaryDirectory(prefix="vpld-synth-") as tmp:
            module, text = verilog(arch, bus, frozen=frozen) if frozen is None else verilog(arch, frozen=frozen)
            path = Path(tmp) / f"{module}.v"
            path.write_text(text)
            res = estimate(path, module, flow=args.flow)
        res.update({"arch": arch.name, "variant": bus, "module": module, "cbs_bits": arch.cbs_bits})
        results.append(res)
        if not args.json:
            if res["ok"]:
                bounds = res.get("alms") or res.get("logic_elements") or {}
                unit = "ALMs" if "alms" in res else "LEs"
                print(
                    f"{arch.name} {bus}: {res['luts']} LUTs, {res['ffs']} FFs -> {bounds.get('low')}-{bounds.get('high')} "
                    f"{unit} ({res['tool']}, flow {res['flow']}, {res['seconds']:.1f} s)"
                )
            else:
                print(f"{arch.name} {bus}: synthesis failed: {res.get('error')}")
    if args.json:
        from ..cache import write_atomic

        write_atomic(Path(args.json), json.dumps({"format": "vpld-hw/synth/1", "results": results}, indent=1) + "\n")
    return 0 if all(r["ok"] for r in results) else 1


def cmd_drift(args: argparse.Namespace) -> int:
    import numpy as np

    from ..arch import resolve
    from ..cbs import random_population
    from ..errors import VpldError
    from ..fixed import drift

    arch = resolve(args.arch)
    if not arch.hardware.fixed:
        raise VpldError(
            "a digital VPLD has no fixed-point model", field="architecture", value=arch.name,
            expected="a float architecture (its [hardware] qformat gives the EHW's format)",
        )
    if not args.low < args.high:
        raise VpldError(field="--low/--high", value=f"{args.low}..{args.high}", expected="low < high")
    rng = np.random.default_rng(args.seed)
    configs = random_population(arch, args.configs, rng)
    x = rng.uniform(args.low, args.high, size=(args.vectors, arch.inputs))
    report = drift(arch, configs, x)
    report.update({"seed": args.seed, "input_range": [args.low, args.high]})
    text = json.dumps(report, indent=1) + "\n"
    if args.json:
        from pathlib import Path

        from ..cache import write_atomic

        write_atomic(Path(args.json), text)
    print(text, end="")
    return 0


def add_commands(groups: dict, arch_help: str) -> None:
    """Register the generator's subcommands."""
    from ..gen.emit import PLATFORMS
    from ..gen.regmap import ALL_BUSES, BUSES

    sub = groups["top"]
    s = sub.add_parser(
        "gen",
        help="generate the EHW: Verilog, regmap.json, C header, _hw.tcl (and a Quartus project)",
        description="Generate the evolvable hardware for an architecture. The output directory must be new "
        "or empty (or a previous output, with --force); it appears complete or not at all.",
    )
    s.add_argument("arch", help=arch_help)
    s.add_argument("--bus", choices=ALL_BUSES, help="bus interface (default axi; uart: a serial link to a PC)")
    s.add_argument("--baud", type=positive("--baud"), help="with --bus uart: the link's baud (default 115200)")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--platform", choices=PLATFORMS, help="also write a Quartus project (de10-nano), or the ECP5 "
                   "build plan (ulx3s-85f, with --bus uart)")
    s.add_argument("--build", action="store_true", help="with --platform ulx3s-85f: build the bitstream here "
                   "(YoWASP Yosys + nextpnr-ecp5; refused unless the 25 MHz board clock is met)")
    s.add_argument("--freeze", metavar="CBS", help="emit a fixed circuit with this evolved CBS as constants "
                   "(a CBS file, or a genome file of vpld-hw evolve with --unit)")
    s.add_argument("--unit", help="with a genome file: the unit to freeze, e.g. ground.alpha")
    s.add_argument("--force", action="store_true", help="replace a previous vpld-hw gen output in --out")
    s.add_argument("--json", action="store_true", help="print the list of files as JSON")
    s.add_argument("--strict", action="store_true",
                   help="with --platform de10-nano: refuse (exit 2, nothing written) a design the fit check says "
                   "will not fit the FPGA or close timing")
    s.add_argument("--fit-check", choices=("auto", "cached", "off"), default="auto",
                   help="with --platform de10-nano: the fit check's Cyclone V estimate: auto (cached, else a fresh Yosys run), "
                   "cached (only a cached one; the architecture's register bound otherwise), off. Timing is judged "
                   "from a cached `vpld-hw pnr` result only.")
    s.set_defaults(func=cmd_gen)

    from ..gen.synth import FLOWS

    s = sub.add_parser("synth", help="Yosys logic-use estimate of the generated EHW (no Quartus)")
    s.add_argument("arch", help=arch_help)
    s.add_argument("--bus", action="append", choices=BUSES, help="bus variant(s) to estimate (default axi; repeatable)")
    s.add_argument("--freeze", metavar="CBS", help="estimate the frozen core of this CBS instead")
    s.add_argument("--flow", choices=FLOWS, default="alm", help="alm: Cyclone V (synth_intel_alm); cycloneiv: LEs")
    s.add_argument("--json", metavar="OUT", help="write the results as JSON")
    s.set_defaults(func=cmd_synth)

    s = sub.add_parser("drift", help="how far the fixed-point (hardware) F-VPLD drifts from the float F-VPLD")
    s.add_argument("arch", help=arch_help)
    s.add_argument("--configs", type=positive("--configs"), default=100, help="random configurations (default 100)")
    s.add_argument("--vectors", type=positive("--vectors"), default=1000, help="random input vectors (default 1000)")
    s.add_argument("--low", type=float, default=-1.0, help="inputs drawn uniformly from [low, high) (default -1)")
    s.add_argument("--high", type=float, default=1.0, help="(default 1)")
    s.add_argument("--seed", type=seed, default=0, help="random seed")
    s.add_argument("--json", metavar="OUT", help="also write the report to this file")
    s.set_defaults(func=cmd_drift)
