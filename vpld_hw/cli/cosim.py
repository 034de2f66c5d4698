"""`vpld-hw cosim check` and `vpld-hw bench cosim`: hardware against software, bit for bit.

Exit status of ``cosim check``: 0 when every vector agrees, 1 on a mismatch
(the report names where), 2 on bad input.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import VpldError
from .common import (Parser, console, dump, ehw_master_option, ehw_options, out_path, positive, progress_bar, run_bench, seed,
                     write_text)

ALL = "all"


def _archs(name: str):
    from ..arch import resolve, shipped

    if name == ALL:
        return [resolve(n) for n in sorted(shipped())]
    return [resolve(name)]


def _buses(arg: str | None) -> list[str]:
    from ..backends import BUSES

    if arg is None or arg == ALL:
        return list(BUSES)
    return [arg]


def fault_option(text: str):
    """``KIND[,key=value...]``, e.g. ``fe-swap,layer=0,fab=1,a=0,b=3`` (see vpld_hw.gen.faults)."""
    from ..gen.faults import KINDS, Fault

    kind, *rest = text.split(",")
    if kind not in KINDS:
        raise argparse.ArgumentTypeError(f"--fault kind {kind!r}: expected one of {', '.join(KINDS)}")
    opts = {}
    for item in rest:
        key, _, value = item.partition("=")
        if key not in ("layer", "fab", "mux", "a", "b", "bit") or not value.lstrip("-").isdigit():
            raise argparse.ArgumentTypeError(
                f"--fault {item!r}: expected key=integer with key layer, fab, mux, a, b or bit")
        opts[key] = int(value)
    return Fault(kind, **opts)


def _replay(args: argparse.Namespace, archs):
    """``--cbs FILE --inputs FILE``: one configuration (out-of-range codes allowed) and its input vectors
    (a counterexample of ``vpld-hw prove``), as (flat config, inputs as bits or fixed-point codes)."""
    if args.cbs is None and args.inputs is None:
        return None
    if args.cbs is None or args.inputs is None or len(archs) != 1 or args.bulk:
        raise VpldError(field="--cbs/--inputs", value=args.cbs or args.inputs,
                        expected="both, with one architecture and no --bulk")
    from ..cbs import load as load_cbs
    from ..evaluator import check_inputs
    from .common import read_array

    arch = archs[0]
    config = load_cbs(arch, args.cbs, strict=False)
    x = check_inputs(arch, read_array(args.inputs, "--inputs"), source=args.inputs)
    if arch.hardware.fixed:
        from ..fixed import to_fixed

        x = to_fixed(x, arch.hardware)
    return config.flat, x.astype("int64")


def cmd_check(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

    json_out = out_path(args.json, "--json") if args.json else None
    wave_dir = Path(args.wave_dir) if args.wave_dir else None
    if wave_dir is not None and wave_dir.exists() and not wave_dir.is_dir():
        raise VpldError("exists and is not a directory", field="--wave-dir", value=args.wave_dir)
    archs = _archs(args.arch)
    if args.bulk:
        buses = ["core"]
    elif args.arch == ALL or args.bus == ALL:
        buses = _buses(args.bus)
    else:
        buses = [args.bus or "axi"]
    if args.driver and (len(buses) != 1 or args.bulk):
        raise VpldError(field="--driver", value=args.driver, expected="one --bus (and no --bulk)")
    if args.ehw_master and args.bulk:
        raise VpldError(field="--ehw-master", value=args.ehw_master, expected="no --ehw-master with --bulk (no bus)")
    if args.ehw_master == "fast" and args.driver == "axi-lite":
        raise VpldError(field="--driver", value=args.driver,
                        expected="axi with --ehw-master fast (cocotbext-axi's master is a cocotb master)")
    replay = _replay(args, archs)
    reports = []
    con = console()
    with progress_bar(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                      TimeElapsedColumn(), transient=True, console=con) as bar:
        for arch in archs:
            for bus in buses:
                task = bar.add_task(f"{arch.name} {bus}", total=args.vectors)

                def progress(done, total, task=task):
                    bar.update(task, completed=done, total=total)

                if args.bulk:
                    from ..cosim.bulk import bulk_check

                    rep = bulk_check(arch, args.vectors, seed=args.seed, fault=args.fault,
                                     progress=lambda stage, task=task: bar.update(
                                         task, description=f"{arch.name} bulk: {stage}"),
                                     wave=None if wave_dir is None else wave_dir / f"{arch.name}-core-failing.fst")
                    rep = {"arch": arch.name, "bus": "core (bulk harness)", **rep}
                    line = (f"{arch.name} bulk: {rep['vectors']} vectors, {rep['mismatches']} mismatches, "
                            f"{rep['vectors_per_second']:.3g} vectors/s (harness), "
                            f"{rep['vectors_per_second_end_to_end']:.3g} end to end")
                else:
                    from ..cosim.check import check, format_report

                    rep = check(arch, bus=bus, vectors=args.vectors, seed=args.seed, per_config=args.per_config,
                                driver=args.driver, fault=args.fault, wave_dir=wave_dir, progress=progress,
                                replay=replay, **ehw_options(args))
                    line = format_report(rep)
                bar.remove_task(task)
                con.print(line, highlight=False)
                if rep["mismatches"] and args.bulk and rep.get("counterexample"):
                    con.print(f"  {rep['counterexample']['message']}", highlight=False)
                reports.append(rep)
    total = sum(r["mismatches"] for r in reports)
    data = reports[0] if len(reports) == 1 else {
        "vectors": sum(r["vectors"] for r in reports), "mismatches": total,
        "vectors_per_second": None, "coverage": None, "checks": reports,
    }
    if json_out:
        write_text(json_out, dump(data))
    return 1 if total else 0


def cmd_bench(args: argparse.Namespace) -> int:
    from ..cosim.bench import run_cosim_bench

    return run_bench(args, lambda progress: run_cosim_bench(quick=args.quick, seed=args.seed, progress=progress))


def add_commands(groups: dict, arch_help: str) -> None:
    from ..backends import BUSES
    from ..cosim.ehw import BUS_DRIVERS

    c = groups["top"].add_parser("cosim", help="co-simulate the generated EHW (cocotb + Verilator) against the software")
    csub = c.add_subparsers(dest="cosim_command", required=True, parser_class=Parser)
    s = csub.add_parser("check", help="equivalence check: random and directed vectors through the real bus")
    s.add_argument("arch", help=f"{arch_help}, or '{ALL}' for every shipped architecture")
    s.add_argument("--bus", choices=BUSES + (ALL,), default=None,
                   help="the generated top level to drive (default axi; with ARCH=all: every bus)")
    s.add_argument("--driver", choices=BUS_DRIVERS, default=None,
                   help="the cocotb master: axi (ours, AXI3) or axi-lite (cocotbext-axi, implies --ehw-master cocotb) "
                        "on the axi bus")
    ehw_master_option(s)
    s.add_argument("--vectors", type=positive("--vectors"), default=2000, help="input vectors (directed ones included)")
    s.add_argument("--per-config", type=positive("--per-config"), default=10,
                   help="vectors per configuration (a reconfiguration after each group)")
    s.add_argument("--seed", type=seed, default=0, help="seed of the random configurations and inputs")
    s.add_argument("--json", metavar="OUT", help="write the report as JSON")
    s.add_argument("--wave-dir", metavar="DIR", help="where to write FST waveforms of failing vectors")
    s.add_argument("--bulk", action="store_true",
                   help="bulk mode: the bare core in a Verilator C++ harness (millions of vectors), not the bus")
    s.add_argument("--cbs", metavar="FILE", help="replay one configuration (a CBS file, out-of-range codes allowed; "
                   "e.g. a counterexample of vpld-hw prove) on --inputs instead of the random plan")
    s.add_argument("--inputs", metavar="FILE", help="with --cbs: its input vectors [N, inputs] (.csv or .npy; "
                   "fixed point: values, converted to the nearest code)")
    s.add_argument("--fault", type=fault_option, default=None, metavar="KIND[,key=value...]",
                   help="inject a deliberate bug into the design first (what the mutation test does), e.g. "
                        "fe-swap,layer=0,fab=1,a=0,b=3; kinds: fe-swap, mux-off-by-one, cbs-stuck0, wrong-fab")
    s.set_defaults(func=cmd_check)

    b = groups["bench"].add_parser("cosim", help="co-simulation throughput per bus and in bulk mode, build times")
    b.add_argument("--json", metavar="OUT", help="write the report as JSON")
    b.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    b.add_argument("--seed", type=seed, default=0, help="seed")
    b.set_defaults(func=cmd_bench)
