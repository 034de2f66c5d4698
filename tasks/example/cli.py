"""`vpld-hw evolve example`: the example VPLD 8-5 evolved into a 4-bit adder.

Bad input (an architecture without 8 inputs and 5 outputs, a float architecture, a corrupt
checkpoint) raises VpldError before any output is written: exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...cli.common import (console, ehw_master_option, ehw_meta, ehw_options, evolve_progress, no_plots_option, out_dir,
                           positive, seed, write_evolution)
from ...errors import VpldError

CONFIG = Path(__file__).with_name("task.toml")


def arch_for(arch_name: str | None):
    """The VPLD to evolve: example-8-5, or another digital one with at least 8 inputs and 5 outputs."""
    from ...arch import resolve

    arch = resolve(arch_name or "example-8-5")
    if arch.datatype != "digital" or arch.inputs < 8 or arch.outputs != 5:
        raise VpldError("the adder needs a digital VPLD with at least 8 inputs and 5 outputs", field="--arch",
                        value=f"{arch.name} ({arch.datatype}, {arch.inputs} inputs, {arch.outputs} outputs)",
                        expected="e.g. example-8-5")
    return arch


def cmd_evolve(args: argparse.Namespace) -> int:
    import tomllib

    from ... import evolve
    from ...backends import open_evaluator
    from .adder import fitness_fn

    cfg = tomllib.loads(CONFIG.read_text(encoding="utf-8"))["ga"]
    arch = arch_for(args.arch)
    out = out_dir(args.out)
    seeds = [args.seed + i for i in range(args.runs)]
    gens = args.generations if args.generations is not None else int(cfg["generations"])
    spec = evolve.GenomeSpec.for_vpld(arch, "cbs")
    ckpt = out / "checkpoints" if args.checkpoint_every else None

    def make_ga(s: int) -> evolve.GA:
        return evolve.GA(spec, int(cfg["population"]), float(cfg["mutation_rate"]), seed=s, maximize=True)

    if ckpt is not None:  # a corrupt or foreign checkpoint: exit 2 before anything runs
        for s in seeds:
            if (ckpt / f"seed-{s}.json").exists():
                evolve.check_checkpoint(ckpt / f"seed-{s}.json", make_ga(s))
        ckpt.mkdir(parents=True, exist_ok=True)
    with open_evaluator(arch, args.backend, bus=args.bus, **ehw_options(args)) as ev, evolve_progress() as bar:
        job = bar.add_task(f"example {arch.name}", total=len(seeds), info="")

        def progress(p) -> None:
            bar.update(job, completed=p.run_index, info=f"run {p.run_index + 1}/{p.n_runs} seed {p.seed} "
                                                        f"gen {p.generation} best {p.best_fitness:.4f}")

        results = evolve.runs(make_ga, fitness_fn(ev, arch), seeds, max_generations=gens,
                              solved=lambda f: f >= 1.0, checkpoint_dir=ckpt, every=args.checkpoint_every or 10,
                              progress=progress)
    from ...backends import EHW_BACKENDS

    meta = {"task": "example", "controller": "vpld", "arch": arch.name, "arch_hash": arch.hash,
            "backend": args.backend, "bus": args.bus if args.backend in EHW_BACKENDS else None, **ehw_meta(ev),
            "seeds": seeds}
    best = max(results.runs, key=lambda r: (r.best_fitness, -r.generations))
    write_evolution(out, results, title=f"example {arch.name}: 4-bit adder", meta=meta, spec=spec, best=best,
                    fitness_label="fraction of correct output bits", plots=not args.no_plots)
    s = results.summary
    console().print(f"example {arch.name}: {s['solved_runs']}/{s['runs']} correct adders; best fraction of correct "
                    f"bits {best.best_fitness:.4f} (seed {best.seed}) -> {out / 'results.json'}")
    return 0


def add_commands(groups: dict, arch_help: str) -> None:
    from ...backends import BACKENDS, EHW_BUSES

    e = groups["evolve"].add_parser("example", help="the example VPLD 8-5 evolved into a 4-bit adder (a task "
                                                    "plugin to copy)")
    e.add_argument("--controller", default="vpld", choices=("vpld",), help="the VPLD (the only controller)")
    e.add_argument("--arch", default=None, help="default example-8-5, or " + arch_help)
    e.add_argument("--runs", type=positive("--runs"), default=1, help="runs, with seeds S, S+1, ...")
    e.add_argument("--seed", type=seed, default=0, help="seed of the first run")
    e.add_argument("--out", required=True, help="output directory (results.json, fitness.png, best_genome.json)")
    e.add_argument("--generations", type=positive("--generations"), default=None,
                   help="generation cap per run (default from tasks/example/task.toml: 300)")
    e.add_argument("--checkpoint-every", type=positive("--checkpoint-every"), default=None,
                   help="checkpoint every K generations into OUT/checkpoints (a rerun resumes from them)")
    e.add_argument("--backend", default="soft", choices=BACKENDS, help="where the VPLD runs")
    e.add_argument("--bus", default="axi", choices=EHW_BUSES, help="bus of --backend ehw-sim / ehw-board")
    ehw_master_option(e, board=True)
    no_plots_option(e)
    e.set_defaults(func=cmd_evolve)
