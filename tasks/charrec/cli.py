"""`vpld-hw evolve charrec`, `vpld-hw validate charrec`, `vpld-hw bench charrec`.

Bad input (unknown controller, a backend or architecture that does not fit the
controller, a genome of another controller, a corrupt checkpoint) raises
VpldError before any output is written: exit 2. Outputs are written into a
temporary directory beside ``--out`` and moved in only when complete.
"""

from __future__ import annotations

import argparse
import json
from contextlib import nullcontext

from ...cache import files_into
from ...cli.common import (console, ehw_master_option, ehw_meta, ehw_options, evolve_progress, hidden_layers,
                           no_plots_option, out_dir, positive, run_bench, seed, write_evolution)
from ...errors import VpldError


def _controller(args, cfg):
    """(controller kind checked, evaluator context) for --controller / --backend / --bus / --arch."""
    from ...backends import BACKENDS, EHW_BUSES, open_evaluator
    from .controllers import KINDS, arch_for

    if args.controller not in KINDS:
        raise VpldError(field="--controller", value=args.controller, expected=" | ".join(KINDS))
    if args.backend not in BACKENDS:
        raise VpldError(field="--backend", value=args.backend, expected=" | ".join(BACKENDS))
    if args.bus not in EHW_BUSES:
        raise VpldError(field="--bus", value=args.bus, expected=" | ".join(EHW_BUSES))
    if args.controller == "ann":
        if args.backend != "soft":
            raise VpldError(field="--backend", value=args.backend,
                            expected="soft for --controller ann (the ANN has no VPLD hardware)")
        if args.arch is not None:
            raise VpldError(field="--arch", value=args.arch, expected="no --arch with --controller ann")
        return None, nullcontext(None)
    arch = arch_for(args.controller, cfg, args.arch)
    return arch, open_evaluator(arch, args.backend, bus=args.bus, **ehw_options(args))


def _hardware_costs(ev) -> dict | None:
    """What the co-simulated EHW cost (Verilator build, bus transactions, simulated cycles), if it ran."""
    totals = getattr(ev, "totals", None)
    if totals is None:
        return None
    return {"build_seconds": getattr(ev, "build_seconds", None), **totals()}


def task_config(args):
    """The task config with the command line's variants (chapter 6.3 / appendix A.3) applied.

    The group size follows the classifier's outputs: an ``--arch`` with 26 outputs (52-26) or
    ``--ann-outputs 26`` gives one output per letter, 78 gives groups of three.
    """
    from ...arch import resolve
    from .config import GROUPINGS, load_config
    from .font import LETTERS

    cfg = load_config(args.config)
    kind = args.controller
    if kind != "ann":
        for opt in ("hidden", "activation", "ann_outputs"):
            if getattr(args, opt) is not None:
                raise VpldError(field="--" + opt.replace("_", "-"), value=getattr(args, opt),
                                expected="no ANN option with --controller " + str(kind))
    changes: dict = {}
    if args.group is not None:
        if args.group not in GROUPINGS:
            raise VpldError(field="--group", value=args.group, expected=" | ".join(GROUPINGS))
        changes["groups"] = {**cfg.groups, kind: args.group}
    outputs = None
    if kind == "ann":
        if args.hidden is not None:
            changes["ann_hidden"] = args.hidden
        if args.activation is not None:
            from ...ann import ACTIVATIONS

            if args.activation not in ACTIVATIONS:
                raise VpldError(field="--activation", value=args.activation, expected=" | ".join(ACTIVATIONS))
            changes["ann_activation"] = args.activation
        outputs, field = args.ann_outputs, "--ann-outputs"
    elif args.arch is not None and kind in ("dvpld", "fvpld"):
        outputs, field = resolve(args.arch).outputs, "--arch"
    if outputs is not None:
        if outputs % len(LETTERS):
            raise VpldError(field=field, value=outputs if field != "--arch" else f"{args.arch} ({outputs} outputs)",
                            expected=f"a multiple of {len(LETTERS)} outputs (26: one per letter, 78: groups of three)")
        changes["group_size"] = outputs // len(LETTERS)
    return cfg.with_(**changes) if changes else cfg


# ----------------------------------------------------------------------------- evolve


def cmd_evolve(args: argparse.Namespace) -> int:
    from . import noise
    from .controllers import make_controller
    from .evolution import evolve_runs

    cfg = task_config(args)
    arch, ev_ctx = _controller(args, cfg)
    out = out_dir(args.out)
    seeds = [args.seed + i for i in range(args.runs)]
    max_g = args.generations if args.generations is not None else cfg.max_generations
    ckpt = out / "checkpoints" if args.checkpoint_every else None
    with ev_ctx as ev:
        ctl = make_controller(args.controller, cfg, ev, arch)
        with evolve_progress() as bar:
            task = bar.add_task(ctl.name, total=len(seeds), info="")

            def progress(p):
                if p.generation % 10 == 0:
                    bar.update(task, completed=p.run_index,
                               info=f"run {p.run_index + 1}/{p.n_runs} seed {p.seed} gen {p.generation} "
                                    f"best {p.best_fitness:.3f}/26")

            results = evolve_runs(ctl, cfg, seeds, max_generations=max_g, checkpoint_dir=ckpt,
                                  every=args.checkpoint_every or 50, progress=progress)
            bar.update(task, completed=len(seeds), info="noise accuracy")
            genomes = ctl.spec.concat(*[{k: v[None] for k, v in r.best_genome.items()} for r in results.runs])
            sets = noise.noise_sets(cfg, trials=args.noise_trials)
            acc = noise.summary(noise.accuracy(ctl, genomes, sets), sets)
        hw = _hardware_costs(ev)
    meta = {"task": "charrec", **ctl.meta(), **ehw_meta(ev), "config": cfg.source, "seeds": seeds,
            "fitness_path": results.config.get("fitness_path"), "noise": acc, "noise_seed": cfg.noise_seed}
    if hw:
        meta["ehw_sim"] = hw
    title = f"charrec {ctl.name}"
    best = max(results.runs, key=lambda r: (r.solved, r.best_fitness, -r.generations))
    write_evolution(out, results, title=title, meta=meta, spec=ctl.spec, best=best, genome_meta={"noise": None},
                    fitness_label="best fitness (26 = all letters)", plots=not args.no_plots,
                    extra=None if args.no_plots else lambda stage: noise.plot(stage / "noise.png", {ctl.kind: acc}, title))
    s = results.summary
    mean_acc = ", ".join(f"{k}: {100 * a:.1f} %" for k, a in zip(acc["flips"], acc["mean"]))
    console().print(
        f"{ctl.name}: {s['solved_runs']}/{s['runs']} solved; generations mean {s['generations_mean']}, "
        f"median {s['generations_median']}; seconds median {s['seconds_median']}; "
        f"noise accuracy ({mean_acc}) -> {out / 'results.json'}"
    )
    return 0


# ----------------------------------------------------------------------------- validate


def cmd_validate(args: argparse.Namespace) -> int:
    from ...evolve import load_genome
    from . import noise
    from .controllers import make_controller
    from .evolution import training_set
    from .fitness import group, recognised
    from .font import LETTERS

    cfg = task_config(args)
    arch, ev_ctx = _controller(args, cfg)
    out = out_dir(args.out)
    with ev_ctx as ev:
        ctl = make_controller(args.controller, cfg, ev, arch)
        genome = load_genome(args.genome, ctl.spec, run=args.run)
        batch = {k: v[None] for k, v in genome.items()}
        x, labels = training_set(cfg)
        rec = recognised(group(ctl.outputs(batch, x), ctl.how, cfg.group_size), labels)[0]
        sets = noise.noise_sets(cfg, trials=args.noise_trials)
        acc = noise.summary(noise.accuracy(ctl, batch, sets), sets)
    data = {"task": "charrec", "genome": str(args.genome), **ctl.meta(), **ehw_meta(ev),
            "recognised": {ch: bool(r) for ch, r in zip(LETTERS, rec)}, "recognised_count": int(rec.sum()),
            "noise": acc}
    with files_into(out) as stage:
        (stage / "validation.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        noise.plot(stage / "noise.png", {ctl.kind: acc}, f"charrec {ctl.name}")
    console().print(
        f"{ctl.name}: {int(rec.sum())}/26 letters recognised; noise accuracy "
        + ", ".join(f"{k}: {100 * a:.1f} %" for k, a in zip(acc["flips"], acc["mean"]))
        + f" -> {out / 'validation.json'}"
    )
    return 0


# ----------------------------------------------------------------------------- bench


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_charrec_bench
    from .plots import plot_fitness, plot_violins

    plots = out_dir(args.plots, "--plots") if args.plots else None

    def measure(progress):
        rep, results = run_charrec_bench(runs=args.runs, seed=args.seed, baseline_generations=args.baseline_generations,
                                         quick=args.quick, noise_trials=args.noise_trials, progress=progress)
        if plots is not None:
            from .noise import plot as plot_noise

            progress("figures")
            with files_into(plots) as stage:
                plot_fitness(stage / "fitness.png", results)
                plot_violins(stage / "violin.png", results)
                plot_noise(stage / "noise.png", {k: rep[k]["noise"] for k in results}, "charrec bench")
        return rep

    return run_bench(args, measure, table=_bench_table)


def _bench_table(rep) -> None:
    from rich.table import Table

    t = Table("controller", "median s", "CPU median s", "mean s", "thesis mean s", "generations mean", "thesis",
              "speed-up vs baseline", "noise 1..5 px, mean %")
    for kind in ("dvpld", "fvpld", "ann"):
        st, th = rep[kind], rep["thesis"][kind]

        def fmt(v, spec=".3g"):
            return "-" if v is None else format(v, spec)

        t.add_row(kind, fmt(st["seconds_median"]), fmt(st["cpu_seconds_median"]), fmt(st["seconds_mean"]),
                  fmt(th["seconds_mean"]),
                  fmt(st["generations_mean"], ".1f"), str(th["generations_mean"]),
                  fmt(st["baseline"]["speedup_per_generation"], ".0f") + "x",
                  "/".join(f"{100 * v:.0f}" for v in st["noise"]["mean"]))
    console().print(t)


# ----------------------------------------------------------------------------- parser


def add_commands(groups: dict, arch_help: str) -> None:
    from ...backends import BACKENDS, EHW_BUSES

    def common(p):
        p.add_argument("--controller", required=True, metavar="{dvpld,fvpld,ann}",
                       help="D-VPLD 52-78 (logic31), F-VPLD 52-78 (arith21-relu) or ANN 35-52-78")
        p.add_argument("--backend", default="soft", metavar="{" + ",".join(BACKENDS) + "}",
                       help="evaluator of the VPLD controllers (default soft; the ANN runs in software)")
        p.add_argument("--bus", default="axi", metavar="{" + ",".join(EHW_BUSES) + "}",
                       help="bus of --backend ehw-sim / ehw-board")
        ehw_master_option(p, board=True)
        p.add_argument("--arch", default=None, help="another VPLD architecture for the controller: " + arch_help)
        p.add_argument("--noise-trials", type=positive("--noise-trials"), default=None,
                       help="noisy copies of each letter per flipped-pixel count (default from the task config: 100)")
        p.add_argument("--config", default=None, help="task config TOML (default: the shipped tasks/charrec/task.toml)")
        p.add_argument("--group", default=None, metavar="{mean,max}",
                       help="how each letter's outputs are combined (default from the task config: mean for "
                            "the VPLDs, max for the ANN; chapter 6.3 / appendix A.3 try both)")
        p.add_argument("--hidden", type=hidden_layers, default=None,
                       help="ANN hidden layer sizes, e.g. 52 (the thesis's 35-52-78) or 52-26")
        p.add_argument("--activation", default=None, metavar="{relu,tanh,...}",
                       help="ANN hidden-layer activation (default relu; appendix A.3 also tries tanh); "
                            "the output layer keeps the config's (relu)")
        p.add_argument("--ann-outputs", type=positive("--ann-outputs"), default=None,
                       help="ANN output neurons: 78 (default, groups of three) or 26 (one per letter)")

    e = groups["evolve"].add_parser("charrec", help="7x5 character recognition A-Z (thesis 5.1)")
    common(e)
    e.add_argument("--runs", type=positive("--runs"), default=1, help="runs, with seeds S, S+1, ...")
    e.add_argument("--seed", type=seed, default=0, help="seed of the first run")
    e.add_argument("--out", required=True,
                   help="output directory (results.json, fitness.png, violin.png, noise.png, best_genome.json)")
    e.add_argument("--generations", type=positive("--generations"), default=None,
                   help="generation cap per run (default from the task config: 10000); runs stop when all 26 are recognised")
    e.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                   help="checkpoint every K generations into OUT/checkpoints (a rerun resumes from them)")
    no_plots_option(e)
    e.set_defaults(func=cmd_evolve)

    v = groups["validate"].add_parser("charrec", help="letters recognised and accuracy under pixel noise of an evolved classifier")
    common(v)
    v.add_argument("--genome", required=True, help="results.json or best_genome.json from `vpld-hw evolve charrec`")
    v.add_argument("--run", type=int, default=None, help="run index in results.json (default: best solved run)")
    v.add_argument("--out", required=True, help="output directory (validation.json, noise.png)")
    v.set_defaults(func=cmd_validate)

    b = groups["bench"].add_parser("charrec", help="time / generations to recognise A-Z vs the thesis and a thesis-style baseline")
    b.add_argument("--json", metavar="OUT", help="write the report as JSON")
    b.add_argument("--plots", metavar="DIR", help="also write figures 5-7 / 5-8 and the noise accuracy (fitness.png, violin.png, noise.png) into DIR")
    b.add_argument("--runs", type=positive("--runs"), default=30, help="runs per controller (at least 30 for the target)")
    b.add_argument("--baseline-generations", type=positive("--baseline-generations"), default=2,
                   help="generations the thesis-style baseline runs (per controller) for the speed ratio")
    b.add_argument("--quick", action="store_true", help="3 short runs per controller (smoke test)")
    b.add_argument("--seed", type=seed, default=0, help="first seed")
    b.add_argument("--noise-trials", type=positive("--noise-trials"), default=None,
                   help="noisy copies of each letter per flip count for the noise accuracy (default: task.toml's)")
    b.set_defaults(func=cmd_bench)
