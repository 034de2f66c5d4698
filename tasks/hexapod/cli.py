"""`vpld-hw evolve hexapod`, `vpld-hw validate hexapod`, `vpld-hw bench hexapod` (thesis section 4.1).

Bad input (unknown controller or architecture, a genome that does not fit, a
corrupt checkpoint) raises VpldError before any output is written: exit 2.
"""

from __future__ import annotations

import argparse
import json

from ...cli.common import (console, ehw_master_option, ehw_meta, ehw_options, evolve_progress, hidden_layers,
                           no_plots_option, out_dir, positive, run_bench, seed, write_evolution)
from ...errors import VpldError


def _config(args):
    from .config import load_config

    return load_config(args.config)


# ----------------------------------------------------------------------------- evolve


def cmd_evolve(args: argparse.Namespace) -> int:
    from .controllers import make_controller

    cfg = _config(args)
    if args.controller == "ann" and args.arch is not None:
        raise VpldError(field="--arch", value=args.arch, expected="no --arch with --controller ann (use --hidden)")
    if args.controller == "vpld" and args.hidden is not None:
        raise VpldError(field="--hidden", value=args.hidden, expected="no --hidden with --controller vpld (use --arch)")
    if args.controller == "ann" and args.backend != "soft":
        raise VpldError(field="--backend", value=args.backend, expected="soft with --controller ann (the ANN runs in software)")
    out = out_dir(args.out)
    seeds = [args.seed + i for i in range(args.runs)]
    max_g = args.generations if args.generations is not None else cfg.max_generations
    ckpt = out / "checkpoints" if args.checkpoint_every else None
    with _evaluator(args) as ev:
        return _evolve(args, cfg, make_controller(args.controller, cfg, args.arch or "5-5", args.hidden, ev),
                       out, seeds, max_g, ckpt)


def _evaluator(args):
    """The VPLD units' Evaluator for --backend / --bus (a null context for the ANN)."""
    from contextlib import nullcontext

    from ...backends import open_evaluator
    from .controllers import resolve_arch

    if args.controller != "vpld":
        return nullcontext(None)
    return open_evaluator(resolve_arch(args.arch or "5-5"), args.backend, bus=args.bus, **ehw_options(args))


def _evolve(args, cfg, ctl, out, seeds, max_g, ckpt) -> int:
    from .evolution import combined_spec, evolve_runs

    with evolve_progress() as bar:
        task = bar.add_task(f"{ctl.name}", total=len(seeds), info="")

        def progress(phase, p, i, n, seed):
            bar.update(task, completed=i, info=f"run {i + 1}/{n} seed {seed} {phase} gen {p.generation} best {p.best_fitness:.4g}")

        results = evolve_runs(
            ctl, cfg, seeds, max_generations=max_g, checkpoint_dir=ckpt, every=args.checkpoint_every or 10,
            progress=progress,
        )
        bar.update(task, completed=len(seeds))
    meta = {"task": "hexapod", **ctl.meta(), **ehw_meta(getattr(ctl, "evaluator", None)), "config": cfg.source,
            "seeds": seeds, "generations_counted": "ground + air generations per run"}
    best = min(results.runs, key=lambda r: (not r.solved, r.best_fitness))
    write_evolution(out, results, title=f"hexapod {ctl.name}", meta=meta, spec=combined_spec(ctl), best=best,
                    plots=not args.no_plots)
    s = results.summary
    console().print(
        f"{ctl.name}: {s['solved_runs']}/{s['runs']} solved; generations mean {s['generations_mean']}, "
        f"median {s['generations_median']}; seconds median {s['seconds_median']} -> {out / 'results.json'}"
    )
    return 0


# ----------------------------------------------------------------------------- validate


def cmd_validate(args: argparse.Namespace) -> int:
    from .sim import plot_result, simulate
    from ...cache import files_into
    from .validate import THESIS_TABLE_4_6, deltas_fn, read_genome

    cfg = _config(args)
    out = out_dir(args.out)
    ctl, genome = read_genome(args.genome, cfg, run=args.run)
    res = simulate(deltas_fn(ctl, genome), cfg, args.gait, cycles=args.cycles)
    data = {"task": "hexapod", "genome": str(args.genome), **ctl.meta(), "metrics": res.metrics,
            "thesis_table_4_6": THESIS_TABLE_4_6[ctl.kind]}
    # everything into a temporary directory first, then moved in: no partial output
    with files_into(out) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        plot_result(res, tmp, f"({ctl.name}, {args.gait})")
    m = res.metrics
    console().print(
        f"{args.gait}: distance {m['distance_m']:.3f} m, path deviation {m['path_deviation_cm']:.2f} cm, "
        f"height {m['height_cm']:.1f} cm, roll/pitch/yaw {m['roll_deg']:.2f}/{m['pitch_deg']:.2f}/{m['yaw_deg']:.2f} deg"
        f"{', FELL' if m['fell'] else ''} -> {out / 'metrics.json'}"
    )
    return 0


# ----------------------------------------------------------------------------- bench


def cmd_bench_hexapod(args: argparse.Namespace) -> int:
    from .bench import run_hexapod_bench

    return run_bench(args, lambda progress: run_hexapod_bench(
        runs=args.runs, seeds=args.seeds, trials=args.trials, sensitivity_runs=args.sensitivity,
        quick=args.quick, seed=args.seed, progress=progress))


# ----------------------------------------------------------------------------- parser


def add_commands(groups: dict, arch_help: str) -> None:
    """Register the hexapod's `evolve`, `validate` and `bench` subcommands.

    ``groups`` maps "evolve", "validate", "bench" (and "top") to argparse
    sub-parser groups; every task module adds its own ``<verb> <task>`` parser.
    """
    from ...backends import BACKENDS, EHW_BUSES
    e = groups["evolve"].add_parser("hexapod", help="hexapod gait: ground and air phases (thesis 4.1)")
    e.add_argument("--controller", required=True, choices=("vpld", "ann"))
    e.add_argument("--arch", help="VPLD architecture: 5-5, 10-5, 20-5, 8-8-8-8-5, or " + arch_help)
    e.add_argument("--hidden", type=hidden_layers, help="ANN hidden layers, e.g. 2 (the thesis's 2-2-3) or 4-4")
    e.add_argument("--runs", type=positive("--runs"), default=1, help="runs, with seeds S, S+1, ...")
    e.add_argument("--seed", type=seed, default=0, help="seed of the first run")
    e.add_argument("--out", required=True, help="output directory (results.json, fitness.png, violin.png)")
    e.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                   help="checkpoint every K generations into OUT/checkpoints (a rerun resumes from them)")
    e.add_argument("--generations", type=positive("--generations"), default=None,
                   help="maximum generations per phase (default from the task config: 500)")
    e.add_argument("--config", default=None, help="task config TOML (default: the shipped tasks/hexapod/task.toml)")
    e.add_argument("--backend", default="soft", choices=BACKENDS,
                   help="VPLD units on the software VPLD (soft) or on the co-simulated EHW through its bus (ehw-sim)")
    e.add_argument("--bus", default="axi", choices=EHW_BUSES, help="bus of --backend ehw-sim / ehw-board")
    ehw_master_option(e, board=True)
    no_plots_option(e)
    e.set_defaults(func=cmd_evolve)

    v = groups["validate"].add_parser("hexapod", help="run an evolved gait in the PyBullet full robot")
    v.add_argument("--genome", required=True, help="results.json or best_genome.json from `vpld-hw evolve`")
    v.add_argument("--run", type=int, default=None, help="run index in results.json (default: best solved run)")
    v.add_argument("--out", required=True, help="output directory (metrics.json, trajectory.png, attitude.png)")
    v.add_argument("--gait", choices=("forward", "backward", "turn-left", "turn-right"), default="forward")
    v.add_argument("--cycles", type=positive("--cycles"), default=None, help="gait cycles (default from the config)")
    v.add_argument("--config", default=None, help="task config TOML")
    v.set_defaults(func=cmd_validate)

    b = groups["bench"].add_parser("hexapod", help="hexapod evolution time / generations vs the thesis and a thesis-style baseline")
    b.add_argument("--json", metavar="OUT", help="write the report as JSON")
    b.add_argument("--runs", type=positive("--runs"), default=100,
                   help="runs per controller for the generation statistics (at least 100 for the target)")
    b.add_argument("--seeds", type=positive("--seeds"), default=30,
                   help="of those, runs re-timed for the speed figures (at least 30)")
    b.add_argument("--trials", type=positive("--trials"), default=3,
                   help="timed repeats per speed seed; the minimum counts (the machine is shared)")
    b.add_argument("--sensitivity", type=int, default=0, metavar="N",
                   help="also N runs per controller for each open-constant variant (the sensitivity table)")
    b.add_argument("--quick", action="store_true", help="5 runs and a short baseline (smoke test)")
    b.add_argument("--seed", type=seed, default=0, help="first seed")
    b.set_defaults(func=cmd_bench_hexapod)
