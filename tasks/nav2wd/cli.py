"""`vpld-hw evolve nav2wd`, `vpld-hw validate nav2wd`, `vpld-hw bench nav2wd` (thesis section 4.2).

Bad input (unknown task or controller, an arena with a start inside an
obstacle, a genome for another task or controller, a backend the controller
cannot use) raises VpldError before any output is written: exit 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from ...cache import files_into
from ...cli.common import (console, ehw_master_option, ehw_meta, ehw_options, evolve_progress, hidden_layers,
                           no_plots_option, out_dir, positive, run_bench, seed, write_evolution)
from ...errors import VpldError
from .thesis import fitness as thesis_fitness

TASK_CHOICES = ("oa", "lf", "oalf")
CONTROLLER_CHOICES = ("dvpld", "fvpld", "ann")


def _choice(value: str, choices: tuple, option: str) -> str:
    if value not in choices:
        raise VpldError(field=option, value=value, expected=" | ".join(choices))
    return value


def _shorten(arena, cfg, duration: float | None, starts: int | None):
    """The arena with a shorter run (--duration) and / or only its first --starts starts."""
    if duration is not None:
        steps = round(duration / cfg.dt)
        if steps < 1 or abs(steps * cfg.dt - duration) > 1e-9:
            raise VpldError(field="--duration", value=duration, expected=f"a positive multiple of {cfg.dt} s")
        arena = dataclasses.replace(arena, duration_s=float(duration), steps=steps)
    if starts is not None:
        if starts > arena.n_starts:
            raise VpldError(field="--starts", value=starts, expected=f"at most {arena.n_starts} ({arena.name})")
        arena = dataclasses.replace(arena, starts=arena.starts[:starts].copy())
    return arena


def _backend_checks(ctl, backend: str, bus: str) -> None:
    from ...backends import BACKENDS, EHW_BUSES

    _choice(backend, BACKENDS, "--backend")
    _choice(bus, EHW_BUSES, "--bus")
    if ctl.kind == "ann" and backend != "soft":
        raise VpldError(field="--backend", value=backend, expected="soft for the ANN controller (it has no hardware)")


def _needs_evaluator(ctl, backend: str) -> bool:
    """The step-by-step Evaluator path: any backend but soft, or a float FE table the fused kernel lacks."""
    from .fastsim import FUSED_TABLES

    if ctl.arch is None:
        return False
    if backend == "soft-fixed" and ctl.arch.datatype == "digital":
        return False  # soft-fixed of a digital VPLD is soft (vpld_hw.backends)
    return backend != "soft" or (ctl.arch.datatype == "float" and ctl.arch.table.name not in FUSED_TABLES)


# ----------------------------------------------------------------------------- evolve


def cmd_evolve(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from ...backends import open_evaluator
    from .arena import task_arena
    from .config import load_config
    from .controllers import make_controller
    from .evolution import check_checkpoints, evolve_runs, score_genome
    from .plots import plot_trajectories

    task = _choice(args.task, TASK_CHOICES, "--task")
    kind = _choice(args.controller, CONTROLLER_CHOICES, "--controller")
    cfg = load_config(args.config)
    ctl = make_controller(task, kind, cfg, args.arch, args.hidden)
    _backend_checks(ctl, args.backend, args.bus)
    if args.population is not None and (args.population < 4 or args.population % 2):
        raise VpldError(field="--population", value=args.population, expected="an even number >= 4")
    out = out_dir(args.out)
    a_ev = _shorten(task_arena(cfg, task, args.arena_evolve or "evolve"), cfg, args.duration, args.starts)
    a_te = _shorten(task_arena(cfg, task, args.arena_test or "test"), cfg, args.duration, None)
    seeds = [args.seed + i for i in range(args.runs)]
    G = args.generations if args.generations is not None else cfg.generations
    ckpt = out / "checkpoints" if args.checkpoint_every else None
    if ckpt is not None:  # a corrupt or foreign checkpoint: exit 2 before anything is built or run
        check_checkpoints(ctl, a_ev, seeds, ckpt, population=args.population)
    ev_cm = open_evaluator(ctl.arch, args.backend, bus=args.bus, **ehw_options(args)) \
        if _needs_evaluator(ctl, args.backend) \
        else nullcontext(None)
    with ev_cm as ev, evolve_progress() as bar:
        job = bar.add_task(ctl.name, total=len(seeds) * G, info="")

        def progress(p, i, n):
            bar.update(job, completed=i * G + p.generation,
                       info=f"run {i + 1}/{n} seed {p.seed} gen {p.generation} best {p.best_fitness:.2f}")

        results = evolve_runs(ctl, a_ev, a_te, seeds, generations=G, population=args.population, ev=ev,
                              progress=progress, checkpoint_dir=ckpt, every=args.checkpoint_every or 10)
        best = max(results.runs, key=lambda r: r.best_fitness)
        plots = {}
        for where, arena in () if args.no_plots else (("evolve", a_ev), ("test", a_te)):
            plots[where] = (arena, score_genome(ctl, arena, best.best_genome, noise_seed=cfg.validate_noise_seed,
                                                ev=ev, record=True))
    from ...backends import EHW_BACKENDS

    meta = {**ctl.meta(), "backend": args.backend, "bus": args.bus if args.backend in EHW_BACKENDS else None,
            **ehw_meta(ev), "seeds": seeds, "config": cfg.source, "arena_evolve": a_ev.summary(),
            "arena_test": a_te.summary(),
            "thesis_mean_fitness": thesis_fitness(ctl), "best_run_seed": best.seed}

    def trajectories(stage: Path) -> None:
        for where, (arena, (bd, states)) in plots.items():
            plot_trajectories(stage / f"trajectories_{where}.png", arena, states,
                              f"{ctl.name}, best run (seed {best.seed})", bd["fitness"])

    write_evolution(out, results, title=f"nav2wd {ctl.name}", meta=meta, spec=ctl.spec, best=best,
                    fitness_label="best fitness (eq. 4.52 / 4.58)", plots=not args.no_plots, extra=trajectories)
    s = results.summary
    console().print(
        f"{ctl.name}: {s['runs']} runs, mean best fitness {s['best_fitness_mean']:.2f} "
        f"(thesis {thesis_fitness(ctl) or '-'}), test arena {s['test_arena_fitness_mean']:.2f}; generations to evolve "
        f"mean {s['generations_mean']:.1f}; seconds per run {s['seconds_run_mean']:.2f} -> {out / 'results.json'}"
    )
    return 0


# ----------------------------------------------------------------------------- validate


def _genome_meta(path: str) -> dict:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=path, field="--genome") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise VpldError(f"cannot read genome file: {err}", source=path, field="--genome") from None
    meta = data.get("meta") if isinstance(data, dict) else None
    if not isinstance(meta, dict) or meta.get("task") != "nav2wd":
        got = meta.get("task") if isinstance(meta, dict) else None
        raise VpldError("not a nav2wd genome", source=path, field="meta.task", value=got,
                        expected="'nav2wd' (best_genome.json or results.json of `vpld-hw evolve nav2wd`)")
    return meta


def _best_run(path: str) -> int | None:
    """In a results.json, the index of the run with the best fitness (None for a genome file)."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    runs = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(runs, list) or not runs:
        return None
    fit = [r.get("best_fitness") if isinstance(r, dict) and isinstance(r.get("best_fitness"), (int, float)) else -1e300
           for r in runs]
    return max(range(len(runs)), key=lambda i: fit[i])


def _genome_hidden(meta: dict, source: str) -> tuple[int, ...] | None:
    """The ANN's hidden-layer sizes a genome was evolved with: meta ``hidden`` ([16, 16]), else the sizes
    inside meta ``ann`` ("10-16-1", genomes saved before ``hidden`` was recorded); None if neither is there."""
    h = meta.get("hidden")
    if h is None and isinstance(meta.get("ann"), str):
        parts = meta["ann"].split("-")
        h = [int(t) for t in parts[1:-1]] if len(parts) > 2 and all(t.isdigit() for t in parts) else meta["ann"]
    if h is None:
        return None
    if not isinstance(h, list) or not h or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in h):
        raise VpldError("corrupt genome meta", source=source, field="meta.hidden", value=h,
                        expected="positive hidden-layer sizes, e.g. [16] or [16, 16]")
    return tuple(h)


def cmd_validate(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from ...backends import open_evaluator
    from ...evolve import load_genome
    from .arena import task_arena
    from .config import load_config
    from .controllers import make_controller
    from .evolution import score_genome
    from .plots import plot_trajectories

    meta = _genome_meta(args.genome)
    task = meta.get("nav_task")
    kind = meta.get("controller")
    if args.task is not None and args.task != task:
        raise VpldError("genome evolved for another task", source=args.genome, field="--task", value=args.task,
                        expected=repr(task))
    if args.controller is not None and args.controller != kind:
        raise VpldError("genome of another controller", source=args.genome, field="--controller", value=args.controller,
                        expected=repr(kind))
    _choice(task, TASK_CHOICES, "meta.nav_task")
    _choice(kind, CONTROLLER_CHOICES, "meta.controller")
    cfg = load_config(args.config)
    hidden = _genome_hidden(meta, args.genome) if kind == "ann" else None
    if args.hidden is not None:
        if kind != "ann":
            raise VpldError(field="--hidden", value="-".join(map(str, args.hidden)),
                            expected=f"no --hidden: the genome is a {kind} controller's")
        if hidden is not None and args.hidden != hidden:
            raise VpldError("genome of an ANN with other hidden layers", source=args.genome, field="--hidden",
                            value="-".join(map(str, args.hidden)), expected="-".join(map(str, hidden)))
        hidden = args.hidden
    ctl = make_controller(task, kind, cfg, meta.get("arch") if kind != "ann" else None, hidden)
    _backend_checks(ctl, args.backend, args.bus)
    genome = load_genome(args.genome, ctl.spec, run=args.run if args.run is not None else _best_run(args.genome))
    arena = task_arena(cfg, task, args.arena)
    out = out_dir(args.out)
    use_ev = _needs_evaluator(ctl, args.backend)
    with (open_evaluator(ctl.arch, args.backend, bus=args.bus, **ehw_options(args)) if use_ev
          else nullcontext(None)) as ev:
        bd, states = score_genome(ctl, arena, genome, noise_seed=args.noise_seed if args.noise_seed is not None
                                  else cfg.validate_noise_seed, ev=ev, record=True)
    data = {"task": "nav2wd", "nav_task": task, "controller": kind, "genome": str(args.genome),
            "backend": args.backend, **ehw_meta(ev), "arena": arena.summary(), "fitness": bd,
            "thesis_mean_fitness": thesis_fitness(ctl)}
    with files_into(out) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        plot_trajectories(tmp / "trajectories.png", arena, states, ctl.name, bd["fitness"])
    terms = ", ".join(f"{k} {v:.3f}" for k, v in bd.items() if isinstance(v, float) and k not in ("fitness", "duration_s"))
    console().print(f"{ctl.name} in {arena.name}: fitness {bd['fitness']:.2f} ({terms}) -> {out / 'metrics.json'}")
    return 0


# ----------------------------------------------------------------------------- bench


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_nav_bench

    tasks = [_choice(t, TASK_CHOICES, "--task") for t in (args.task or TASK_CHOICES)]
    kinds = [_choice(k, CONTROLLER_CHOICES, "--controller") for k in (args.controller or CONTROLLER_CHOICES)]
    return run_bench(args, lambda progress: run_nav_bench(
        tasks=tasks, kinds=kinds, campaign_runs=args.campaign, generations=args.generations, seed=args.seed,
        quick=args.quick, progress=progress))


# ----------------------------------------------------------------------------- parser


def add_commands(groups: dict, arch_help: str) -> None:
    from ...backends import BACKENDS, EHW_BUSES

    def common(p, what: str) -> None:
        p.add_argument("--backend", default="soft", metavar="|".join(BACKENDS),
                       help="where the VPLD controller runs (ehw-sim: the co-simulated hardware in the loop)")
        p.add_argument("--bus", default="axi", metavar="|".join(EHW_BUSES),
                       help="bus of the ehw-sim / ehw-board backend")
        ehw_master_option(p, board=True)
        p.add_argument("--config", default=None, help="task config TOML (default: tasks/nav2wd/task.toml)")

    def duration(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = -1.0
        if not v > 0:
            raise argparse.ArgumentTypeError(f"--duration = {text!r}: expected a positive number of seconds")
        return v

    e = groups["evolve"].add_parser("nav2wd", help="2WD robot: obstacle avoidance, light following, both (thesis 4.2)")
    e.add_argument("--task", required=True, metavar="oa|lf|oalf", help="obstacle avoidance, light following, both")
    e.add_argument("--controller", required=True, metavar="dvpld|fvpld|ann")
    e.add_argument("--arch", default=None, help="VPLD architecture (default nav2wd-<task>-d / -f), " + arch_help)
    e.add_argument("--hidden", type=hidden_layers, default=None,
                   help="ANN hidden-layer sizes, dash-separated: 4, 8, 16, 16-16, 16-16-16 (appendix A.2); "
                        "default task.toml [ann] hidden (16); only with --controller ann")
    e.add_argument("--runs", type=positive("--runs"), default=1, help="runs, with seeds S, S+1, ...")
    e.add_argument("--seed", type=seed, default=0, help="seed of the first run")
    e.add_argument("--out", required=True, help="output directory (results.json, plots, best_genome.json)")
    e.add_argument("--generations", type=positive("--generations"), default=None, help="generations (default 250)")
    e.add_argument("--population", type=positive("--population"), default=None, help="population (default 100)")
    e.add_argument("--arena-evolve", default=None, help="arena file to evolve in (default: the task's shipped one)")
    e.add_argument("--arena-test", default=None, help="arena file to test in (default: the task's shipped one)")
    e.add_argument("--duration", type=duration, default=None, help="override the arenas' run length [s] (short runs)")
    e.add_argument("--starts", type=positive("--starts"), default=None, help="use only the first N evolve starts")
    e.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                   help="checkpoint every K generations into OUT/checkpoints (a rerun with the same arguments resumes)")
    common(e, "evolve")
    no_plots_option(e)
    e.set_defaults(func=cmd_evolve)

    v = groups["validate"].add_parser("nav2wd", help="score an evolved 2WD controller in the evolve or test arena")
    v.add_argument("--genome", required=True, help="best_genome.json or results.json from `vpld-hw evolve nav2wd`")
    v.add_argument("--arena", default="test", help="test | evolve | an arena file (TOML or JSON)")
    v.add_argument("--out", required=True, help="output directory (metrics.json, trajectories.png)")
    v.add_argument("--run", type=int, default=None, help="run index in results.json (default: the run with the best fitness)")
    v.add_argument("--task", default=None, help="check that the genome is for this task")
    v.add_argument("--controller", default=None, help="check that the genome is for this controller")
    v.add_argument("--hidden", type=hidden_layers, default=None,
                   help="ANN hidden-layer sizes (e.g. 16-16); read from the genome's meta, so this only checks "
                        "it (or supplies it for a genome without one)")
    v.add_argument("--noise-seed", type=seed, default=None, help="sensor noise seed (default from task.toml)")
    common(v, "validate")
    v.set_defaults(func=cmd_validate)

    b = groups["bench"].add_parser("nav2wd", help="2WD evolution time vs the thesis and a per-step Python simulation")
    b.add_argument("--json", metavar="OUT", help="write the report as JSON")
    b.add_argument("--task", action="append", default=None, help="task(s) to time (default all; repeatable)")
    b.add_argument("--controller", action="append", default=None, help="controller(s) (default all; repeatable)")
    b.add_argument("--campaign", type=int, default=0, metavar="N",
                   help="also N evolution runs per controller and task: mean fitness beside the thesis's")
    b.add_argument("--generations", type=positive("--generations"), default=None, help="generations (default 250)")
    b.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    b.add_argument("--seed", type=seed, default=0, help="first seed")
    b.set_defaults(func=cmd_bench)
