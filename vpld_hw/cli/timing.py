"""`vpld-hw timing ...` (platform files, the model on a run, the calibration) and `vpld-hw compare TASK`.

Bad input (a platform file with a missing or negative figure, an unknown
deployment, counts that do not match the run) raises VpldError before any
output is written: exit 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import VpldError
from .common import (Parser, console, dump, ehw_master_option, ehw_options, out_dir, out_path, positive, seed, spinner,
                     write_text)


def cmd_platforms(args: argparse.Namespace) -> int:
    from rich.table import Table

    from ..timing import load_platforms

    t = Table("platform", "kind", "figure", "value", "source / assumption")
    for name, p in load_platforms(args.platforms).items():
        if p.speed is not None:
            t.add_row(name, p.kind, "speed (× PC)", f"{p.speed.value:.4g}", p.speed.note)
        for k, f in sorted(p.figures.items()):
            t.add_row(name, p.kind, k, f"{f.value:.6g}", f"{f.basis}: {f.note}")
    console().print(t)
    return 0


def cmd_model(args: argparse.Namespace) -> int:
    """The model on the runs of an evolve command's results.json, for one or every deployment."""
    from ..timing import DEPLOYMENTS, load_platforms

    deps = list(DEPLOYMENTS) if args.deployment == "all" else [args.deployment]
    for d in deps:
        if d not in DEPLOYMENTS:
            raise VpldError("unknown deployment", field="--deployment", value=d, expected="all | " + " | ".join(DEPLOYMENTS))
    out = out_path(args.json, "--json") if args.json else None
    platforms = load_platforms(args.platforms)
    src = str(args.results)
    try:
        data = json.loads(Path(args.results).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise VpldError(f"cannot read results: {err}", source=src) from None
    from ..timing.results import model_results

    with spinner() as bar:
        task = bar.add_task("measuring unit costs here", total=None)
        rep = model_results(data, src, deps, platforms, args.clocks_per_access,
                            progress=lambda m: bar.update(task, description=m))
    res = rep["runs"]
    if out:
        write_text(out, dump(rep))
    from rich.table import Table

    t = Table("deployment", "median time to evolve", "compute / bus / link / fabric per run", "energy")
    for d in deps:
        secs = sorted(x[d]["seconds"] for x in res)
        m = sorted((x[d] for x in res), key=lambda v: v["seconds"])[len(res) // 2]
        p = m["parts_seconds"]
        t.add_row(d, f"{secs[len(secs) // 2]:.4g} s", " / ".join(f"{p[k]:.3g}" for k in ("compute", "bus", "link", "fabric")),
                  f"{m['joules']:.3g} J")
    console().print(t)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from ..cache import files_into
    from ..timing import load_platforms
    from ..timing.calibrate import calibrate, calibration_workload, write_calibration

    out = out_dir(args.out)
    platforms = load_platforms(args.platforms)
    with spinner() as bar:
        task = bar.add_task("calibrating", total=None)
        data = calibrate(platforms, workload=calibration_workload(args.task),
                         progress=lambda m: bar.update(task, description=m))
    with files_into(out) as tmp:
        write_calibration(data, tmp)
    console().print(f"checking figures within ±25 %: {data['checking_within']} of {data['checking_total']} "
                     f"-> {out / 'calibration.md'}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from ..cache import files_into
    from ..timing.compare import run_compare, write_report
    from ..timing.workload import get_workload

    out = out_dir(args.out)
    ckpt = out / "checkpoints" if args.checkpoint_every else None
    with spinner() as bar:
        task = bar.add_task("starting", total=None)
        data = run_compare(get_workload(args.task), args.arch, runs=args.runs, seed=args.seed, bus=args.bus,
                           platforms_dir=args.platforms, max_generations=args.generations, checkpoint_dir=ckpt,
                           every=args.checkpoint_every or 10, progress=lambda m: bar.update(task, description=m),
                           ehw=ehw_options(args))
    with files_into(out) as tmp:
        write_report(data, tmp)
    e = data["summary"]["ehw-sim"]["seconds"]["median"]
    board = (data["thesis"].get("ehw-de10") or {}).get("seconds")
    console().print(f"identical traces on soft and ehw-sim: {sum(data['identical_traces'])}/{len(data['seeds'])}; "
                     f"ehw-sim median {e:.1f} s" + (f" (thesis DE10 {board} s)" if board else "")
                     + f" -> {out / 'report.md'}")
    return 0 if data["all_identical"] else 1


def add_commands(groups: dict, arch_help: str) -> None:
    from ..backends import BUSES

    top = groups["top"]
    t = top.add_parser("timing", help="timing, communication and energy model (platform files, calibration)")
    tsub = t.add_subparsers(dest="timing_command", required=True, parser_class=Parser)
    p = tsub.add_parser("platforms", help="list every platform figure with its source or assumption")
    p.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files (default: the shipped ones)")
    p.set_defaults(func=cmd_platforms)
    m = tsub.add_parser("model", help="modelled time and energy of the runs in an evolve command's results.json")
    m.add_argument("results", help="results.json of a VPLD controller's evolution (`vpld-hw evolve hexapod "
                   "--controller vpld`)")
    m.add_argument("--deployment", default="all", help="a deployment name, or all")
    m.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
    m.add_argument("--clocks-per-access", type=float, default=4.0,
                   help="fabric clocks per bus access (ehw-sim runs record it: cycles / accesses)")
    m.add_argument("--json", metavar="OUT", help="write the modelled figures as JSON")
    m.set_defaults(func=cmd_model)
    c = tsub.add_parser("calibrate", help="the model beside every timing figure of the thesis (report + plot)")
    c.add_argument("--out", required=True, help="output directory (calibration.md, calibration.json, calibration.png)")
    c.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
    c.set_defaults(func=cmd_calibrate)

    c.add_argument("--task", default=None, help="the task whose thesis figures calibrate the model (default: the "
                   "only one with a timing workload)")

    from ..timing.workload import workloads

    cmp_ = top.add_parser("compare", help="evolve on each backend, model every deployment, write a report")
    csub = cmp_.add_subparsers(dest="task", required=True, metavar="TASK", parser_class=Parser)
    for name, wl in workloads().items():
        h = csub.add_parser(name, help=wl.help["compare"])
        h.add_argument("--arch", default=wl.default_arch, help=wl.help["arch"] + arch_help)
        h.add_argument("--runs", type=positive("--runs"), default=5, help="seeds S, S+1, ... on each backend")
        h.add_argument("--seed", type=seed, default=0, help="first seed")
        h.add_argument("--bus", default="axi", choices=BUSES, help="bus of the co-simulated EHW runs")
        ehw_master_option(h)
        h.add_argument("--generations", type=positive("--generations"), default=None, help=wl.help["generations"])
        h.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
        h.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                       help="checkpoint every K generations into OUT/checkpoints (a rerun resumes from them)")
        h.add_argument("--out", required=True, help="output directory (report.md, compare.json, "
                                                    "time/overhead/energy.png)")
        h.set_defaults(func=cmd_compare)
