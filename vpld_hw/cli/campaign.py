"""`vpld-hw campaign CONFIG --out DIR`: run a grid of experiments, resumably.

Bad input (an unknown task, controller, architecture or option in any grid
entry; a directory holding another campaign or results of other code) is
refused before any run starts: exit 2. Exit 1 if runs failed after their
retries, 130 if interrupted (run the same command again to resume).
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time

from ..errors import VpldError
from .common import out_dir, positive, progress_bar

EXIT_FAILED_RUNS = 1
EXIT_INTERRUPTED = 130


def _scheduler(text: str) -> str:
    if text == "local" or text.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        return text
    raise argparse.ArgumentTypeError(f"invalid value {text!r}: expected local or a Dask scheduler address (tcp://host:8786)")


def _eta(s: dict) -> str:
    n = s["finished_this_session"]
    left = s["total"] - s["done"] - s["failed"]
    if n == 0 or left <= 0:
        return "--"
    per = (time.time() - s["started"]) / n
    sec = per * left
    return f"{sec / 3600:.1f} h" if sec > 5400 else (f"{sec / 60:.1f} min" if sec > 90 else f"{sec:.0f} s")


def cmd_campaign(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    from ..campaign import load_campaign, run_campaign
    from ..campaign.runner import code_version, estimate, plan

    c = load_campaign(args.config)
    out = out_dir(args.out)
    err = Console(stderr=True)
    if args.list:
        _, todo = plan(c, out, code_version())
        left = {(cell.key, s) for cell, s in todo}
        for cell in c.cells:
            n = sum((cell.key, s) not in left for s in cell.seeds)
            print(f"{cell.key}  {n}/{len(cell.seeds)} done  [{cell.group}] vpld-hw {' '.join(cell.argv())}")
        print(f"{c.n_runs} runs in {len(c.cells)} cells; {c.n_runs - len(todo)} done")
        return 0
    command = "vpld-hw " + shlex.join(sys.argv[1:] if sys.argv[1:2] == ["campaign"] else
                                      ["campaign", args.config, "--out", args.out])
    with progress_bar(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=err, transient=False) as bar:
        from ..campaign.runner import select_cells

        chosen = select_cells(c, args.cells)
        task = bar.add_task(c.name, total=sum(len(cell.seeds[:args.sample]) for cell in chosen), info="")

        def progress(s: dict) -> None:
            bar.update(task, completed=s["done"] + s["failed"],
                       info=f"running {s['running']} · failed {s['failed']} · retried {s['retried']} · ETA {_eta(s)}")

        res = run_campaign(c, out, workers=args.workers, threads=args.threads_per_run, scheduler=args.scheduler,
                           command=command, progress=progress, limit=args.sample, cells=args.cells)
    err.print(f"{c.name}: {res.done} runs finished now, {res.skipped} were done before, {res.failed} failed, "
              f"{res.retried} retried, {res.seconds:.1f} s -> {out}")
    if args.sample is not None and not res.interrupted:
        _print_estimate(err, estimate(c, out, args.workers), out)
    if res.interrupted:
        err.print("interrupted: run the same command again to resume (finished runs are kept)")
        from ..interrupt import exit_status

        return exit_status()  # 130 (Ctrl-C), 143 (SIGTERM)
    if res.failed:
        err.print(f"{res.failed} runs failed after their retries: see {out / 'failed'}")
        return EXIT_FAILED_RUNS
    return 0


def _hours(sec: float) -> str:
    return f"{sec / 3600:.1f} h" if sec >= 3600 else f"{sec / 60:.1f} min"


def _print_estimate(err, est: dict, out) -> None:
    from rich.table import Table

    from ..cache import write_atomic

    t = Table("cell", "seeds", "sampled", "s per run", "cell wall", title=f"{est['campaign']}: expected wall time "
              f"with {est['workers']} workers")
    for x in est["cells"]:
        m = x["run_wall_s_mean"]
        t.add_row(x["name"], str(x["seeds"]), str(x["sampled"]), "--" if m is None else f"{m:.1f}",
                  "--" if m is None else _hours(x["cell_wall_s"]))
    err.print(t)
    err.print(f"whole campaign about {_hours(est['total_wall_s'])}, {_hours(est['left_wall_s'])} of it still to run"
              + (f"; no sample for {len(est['cells_without_sample'])} cells" if est["cells_without_sample"] else ""))
    import json

    write_atomic(out / "estimate.json", json.dumps(est, indent=1) + "\n")


def add_commands(groups, arch_help) -> None:

    p = groups["top"].add_parser("campaign", help="run a grid of experiments (tasks x controllers x architectures "
                                 "x settings x seeds), resumably", description=__doc__)
    p.add_argument("config", help="campaign .toml, or a shipped one: " + _shipped())
    p.add_argument("--out", required=True, help="campaign directory (results are added to it; a restart resumes)")
    p.add_argument("--workers", type=positive("--workers"), default=1, help="runs at a time on the local pool")
    p.add_argument("--threads-per-run", type=positive("--threads-per-run"), default=None,
                   help="numba threads of each run (default: cores / workers)")
    p.add_argument("--scheduler", type=_scheduler, default="local",
                   help="local (a process pool, the default) or a Dask scheduler address, e.g. tcp://host:8786 "
                        "(workers must see --out: a shared filesystem)")
    p.add_argument("--list", action="store_true", help="list the cells and what is done; run nothing")
    p.add_argument("--sample", type=positive("--sample"), default=None, metavar="K",
                   help="run only the first K seeds of every cell, then estimate the whole campaign's wall time "
                        "from them (estimate.json); the same command without --sample runs the rest")
    p.add_argument("--cells", action="append", default=None, metavar="PATTERN",
                   help="run only the cells whose name, key or group matches PATTERN (shell-style, e.g. "
                        "'*ann*' or 'hexapod vpld 5-5'; repeatable; see --list); the others stay to do, and the "
                        "report shows them as not run")
    p.set_defaults(func=cmd_campaign)


def _shipped() -> str:
    try:
        from ..campaign import shipped_campaigns

        return ", ".join(shipped_campaigns())
    except VpldError:
        return ""
