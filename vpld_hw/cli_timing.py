"""`vpld-hw timing ...` (platform files, the model on a run, the calibration) and `vpld-hw compare hexapod`.

Bad input (a platform file with a missing or negative figure, an unknown
deployment, counts that do not match the run) raises VpldError before any
output is written: exit 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .errors import VpldError


def _out_dir(path: str) -> Path:
    from .cli_evolve import _out_dir as check

    return check(path)


def _progress():
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    return Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), transient=True)


def cmd_platforms(args: argparse.Namespace) -> int:
    from rich.table import Table

    from .cli import _console
    from .timing import load_platforms

    t = Table("platform", "kind", "figure", "value", "source / assumption")
    for name, p in load_platforms(args.platforms).items():
        if p.speed is not None:
            t.add_row(name, p.kind, "speed (× PC)", f"{p.speed.value:.4g}", p.speed.note)
        for k, f in sorted(p.figures.items()):
            t.add_row(name, p.kind, k, f"{f.value:.6g}", f"{f.basis}: {f.note}")
    _console().print(t)
    return 0


def model_results(data, src: str, deps: list, platforms, clocks_per_access: float = 4.0, *, work: dict | None = None,
                  progress=lambda m: None) -> dict:
    """The model on the runs of a parsed `evolve hexapod --controller vpld` results.json (what `timing model`
    writes, and what `vpld-hw report` shows): unit costs measured here unless ``work`` is given."""
    from .arch import resolve
    from .tasks.hexapod.encoding import vpld_inputs
    from .timing import Implementation, model_run
    from .timing.workload import bus_profile, measure_hexapod

    meta = data.get("meta", {}) if isinstance(data, dict) else {}
    if meta.get("task") != "hexapod" or meta.get("controller") != "vpld":
        raise VpldError("not the results of `vpld-hw evolve hexapod --controller vpld`", source=src, field="meta",
                        value={k: meta.get(k) for k in ("task", "controller")}, expected="task hexapod, controller vpld")
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise VpldError(source=src, field="runs", value=type(runs).__name__, expected="a list of runs")
    arch = resolve(meta["arch"])
    short = arch.name.removeprefix("hexapod-")
    if work is None:
        progress("measuring unit costs here")
        work = measure_hexapod(short)
    progress("bus profiles")
    profiles = {b: bus_profile(arch, b, vpld_inputs("ground", 10)) for b in ("axi", "avalon", "pio")}
    impl = Implementation.from_work("vpld-hw", work, thesis=False)
    cpa = {"axi": clocks_per_access, "avalon": clocks_per_access, "pio": clocks_per_access}
    if meta.get("backend") == "ehw-sim" and meta.get("bus") in cpa:  # the run measured its bus's clocks per access
        acc = sum(r.get("counts", {}).get("bus_reads", 0) + r.get("counts", {}).get("bus_writes", 0) for r in runs)
        cyc = sum(r.get("counts", {}).get("cycles", 0) for r in runs)
        if acc:
            cpa[meta["bus"]] = cyc / acc
    res = []
    for i, r in enumerate(runs):
        counts = r.get("counts") if isinstance(r, dict) else None
        if not isinstance(counts, dict):
            raise VpldError("run has no counts (made before they were recorded?)", source=src, field=f"runs[{i}].counts")
        if counts.get("generations") != r.get("generations"):
            raise VpldError("counts do not match the run", source=src, field=f"runs[{i}].counts.generations",
                            value=counts.get("generations"), expected=f"the run's generations ({r.get('generations')})")
        res.append({"seed": r.get("seed"), **{d: model_run(counts, d, platforms, impl, profiles, cpa,
                                                            source=f"{src}: runs[{i}]") for d in deps}})
    rep = {"results": src, "arch": arch.name, "deployments": deps, "runs": res, "work": work}
    return rep


def cmd_model(args: argparse.Namespace) -> int:
    """The model on the runs of an `evolve hexapod` results.json, for one or every deployment."""
    from .cli import _console, _dump, _out_path, _write_text
    from .timing import DEPLOYMENTS, load_platforms

    deps = list(DEPLOYMENTS) if args.deployment == "all" else [args.deployment]
    for d in deps:
        if d not in DEPLOYMENTS:
            raise VpldError("unknown deployment", field="--deployment", value=d, expected="all | " + " | ".join(DEPLOYMENTS))
    out = _out_path(args.json, "--json") if args.json else None
    platforms = load_platforms(args.platforms)
    src = str(args.results)
    try:
        data = json.loads(Path(args.results).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise VpldError(f"cannot read results: {err}", source=src) from None
    with _progress() as bar:
        task = bar.add_task("measuring unit costs here", total=None)
        rep = model_results(data, src, deps, platforms, args.clocks_per_access,
                            progress=lambda m: bar.update(task, description=m))
    res = rep["runs"]
    if out:
        _write_text(out, _dump(rep))
    from rich.table import Table

    t = Table("deployment", "median time to evolve", "compute / bus / link / fabric per run", "energy")
    for d in deps:
        secs = sorted(x[d]["seconds"] for x in res)
        m = sorted((x[d] for x in res), key=lambda v: v["seconds"])[len(res) // 2]
        p = m["parts_seconds"]
        t.add_row(d, f"{secs[len(secs) // 2]:.4g} s", " / ".join(f"{p[k]:.3g}" for k in ("compute", "bus", "link", "fabric")),
                  f"{m['joules']:.3g} J")
    _console().print(t)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .cache import files_into
    from .cli import _console
    from .timing import load_platforms
    from .timing.calibrate import calibrate, write_calibration

    out = _out_dir(args.out)
    platforms = load_platforms(args.platforms)
    with _progress() as bar:
        task = bar.add_task("calibrating", total=None)
        data = calibrate(platforms, progress=lambda m: bar.update(task, description=m))
    with files_into(out) as tmp:
        write_calibration(data, tmp)
    _console().print(f"checking figures within ±25 %: {data['checking_within']} of {data['checking_total']} "
                     f"-> {out / 'calibration.md'}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .cache import files_into
    from .cli import _console
    from .timing.compare import run_compare, write_report

    out = _out_dir(args.out)
    ckpt = out / "checkpoints" if args.checkpoint_every else None
    with _progress() as bar:
        task = bar.add_task("starting", total=None)
        data = run_compare(args.arch, runs=args.runs, seed=args.seed, bus=args.bus, platforms_dir=args.platforms,
                           max_generations=args.generations, checkpoint_dir=ckpt, every=args.checkpoint_every or 10,
                           progress=lambda m: bar.update(task, description=m))
    with files_into(out) as tmp:
        write_report(data, tmp)
    e = data["summary"]["ehw-sim"]["seconds"]["median"]
    board = (data["thesis"].get("ehw-de10") or {}).get("seconds")
    _console().print(f"identical traces on soft and ehw-sim: {sum(data['identical_traces'])}/{len(data['seeds'])}; "
                     f"ehw-sim median {e:.1f} s" + (f" (thesis DE10 {board} s)" if board else "")
                     + f" -> {out / 'report.md'}")
    return 0 if data["all_identical"] else 1


def add_commands(groups: dict, arch_help: str) -> None:
    from .backends import BUSES
    from .cli import _Parser, _seed, positive

    top = groups["top"]
    t = top.add_parser("timing", help="timing, communication and energy model (platform files, calibration)")
    tsub = t.add_subparsers(dest="timing_command", required=True, parser_class=_Parser)
    p = tsub.add_parser("platforms", help="list every platform figure with its source or assumption")
    p.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files (default: the shipped ones)")
    p.set_defaults(func=cmd_platforms)
    m = tsub.add_parser("model", help="modelled time and energy of the runs in an `evolve hexapod` results.json")
    m.add_argument("results", help="results.json of `vpld-hw evolve hexapod --controller vpld`")
    m.add_argument("--deployment", default="all", help="a deployment name, or all")
    m.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
    m.add_argument("--clocks-per-access", type=float, default=4.0,
                   help="fabric clocks per bus access (ehw-sim runs record it: cycles / accesses)")
    m.add_argument("--json", metavar="OUT", help="write the modelled figures as JSON")
    m.set_defaults(func=cmd_model)
    c = tsub.add_parser("calibrate", help="the model beside every hexapod figure of the thesis (report + plot)")
    c.add_argument("--out", required=True, help="output directory (calibration.md, calibration.json, calibration.png)")
    c.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
    c.set_defaults(func=cmd_calibrate)

    cmp_ = top.add_parser("compare", help="evolve on each backend, model every deployment, write a report")
    csub = cmp_.add_subparsers(dest="task", required=True, metavar="TASK", parser_class=_Parser)
    h = csub.add_parser("hexapod", help="hexapod: soft vs ehw-sim runs, modelled PC / Pi / DE10 / PIO / serial")
    h.add_argument("--arch", default="5-5", help="VPLD architecture: 5-5, 10-5, 20-5, 8-8-8-8-5, or " + arch_help)
    h.add_argument("--runs", type=positive("--runs"), default=5, help="seeds S, S+1, ... on each backend")
    h.add_argument("--seed", type=_seed, default=0, help="first seed")
    h.add_argument("--bus", default="axi", choices=BUSES, help="bus of the co-simulated EHW runs")
    h.add_argument("--generations", type=positive("--generations"), default=None,
                   help="maximum generations per phase (default from the task config: 500)")
    h.add_argument("--platforms", default=None, metavar="DIR", help="platform TOML files")
    h.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                   help="checkpoint every K generations into OUT/checkpoints (a rerun resumes from them)")
    h.add_argument("--out", required=True, help="output directory (report.md, compare.json, time/overhead/energy.png)")
    h.set_defaults(func=cmd_compare)
