"""`vpld-hw features melanoma`, `vpld-hw evolve melanoma`, `vpld-hw bench melanoma` (thesis section 5.2).

Bad input (a folder that is not PH2, a features file from another extractor
version, an unknown controller, a backend the ANN cannot use) raises
VpldError before any output is written: exit 2. An image that cannot be used
is skipped with a warning naming its file.
"""

from __future__ import annotations

import argparse

from ...backends import BACKENDS, EHW_BACKENDS, EHW_BUSES
from ...cli.common import (Parser, console, ehw_master_option, ehw_meta, ehw_options, no_plots_option, out_dir, out_path,
                           positive, progress_bar, run_bench, seed)
from ...errors import VpldError


def _controllers(text: str) -> tuple[str, ...]:
    from .classifiers import CONTROLLERS

    kinds = tuple(t.strip() for t in text.split(",") if t.strip())
    if not kinds or any(k not in CONTROLLERS for k in kinds) or len(set(kinds)) != len(kinds):
        raise argparse.ArgumentTypeError(
            f"--controller = {text!r}: expected dvpld, fvpld, ann or a comma list of them (e.g. dvpld,fvpld,ann)")
    return kinds


def _population(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 4 or v % 2:
        raise argparse.ArgumentTypeError(f"--population = {text!r}: expected an even integer >= 4")
    return v


def _ann_outputs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if not (v == 1 or (v > 0 and v % 3 == 0)):
        raise argparse.ArgumentTypeError(f"--ann-outputs = {text!r}: expected 1 or 3 (1 or a multiple of 3: the "
                                         "outputs are averaged)")
    return v


def _progress():
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    return progress_bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[info]}"), TimeElapsedColumn(), transient=True)


def _extract(cases, cfg, *, seed, masks, images=None, label="extracting features"):
    """build_features with a progress bar and one warning line per skipped image."""
    from rich.console import Console

    from .dataset import build_features

    err = Console(stderr=True)
    with _progress() as bar:
        task = bar.add_task(label, total=None, info="")

        def progress(done, total, name):
            bar.update(task, completed=done, total=total, info=name)

        return build_features(cases, cfg, seed=seed, masks=masks, images=images, progress=progress,
                              warn=lambda msg: err.print(f"[yellow]warning:[/yellow] {msg}", highlight=False))


# ----------------------------------------------------------------------------- features


def cmd_features(args: argparse.Namespace) -> int:
    from .config import load_config
    from .dataset import save_features
    from .ph2 import load_ph2

    cfg = load_config(args.config)
    out = out_path(args.out, "--out")
    if out.suffix != ".npz":
        raise VpldError(field="--out", value=args.out, expected="a .npz file")
    if (args.data is None) == (args.synthetic is None):
        raise VpldError(field="--data", value=args.data, expected="either --data PATH or --synthetic N")
    images = None
    if args.data is not None:
        from rich.console import Console

        err = Console(stderr=True)
        cases = load_ph2(args.data, warn=lambda msg: err.print(f"[yellow]warning:[/yellow] {msg}", highlight=False))
    else:
        from .synthetic import synthetic_cases

        cases, images = synthetic_cases(args.synthetic, args.seed)
    fs = _extract(cases, cfg, seed=args.seed, masks=args.masks, images=images)
    save_features(out, fs)
    n_mel = int(fs.labels.sum())
    tag = "SYNTHETIC " if fs.synthetic else ""
    console().print(f"{tag}features: {len(fs)} vectors ({n_mel} malignant incl. {fs.meta['augmented']} augmented, "
                     f"{len(fs) - n_mel} benign), {len(fs.skipped)} skipped, extractor {fs.extractor_version} -> {out}")
    return 0


def cmd_make_synthetic(args: argparse.Namespace) -> int:
    from .synthetic import write_synthetic_ph2

    out = out_dir(args.out)
    if out.exists() and any(out.iterdir()):
        raise VpldError("directory is not empty", field="--out", value=args.out, expected="a new or empty directory")
    write_synthetic_ph2(out, args.n, args.seed)
    console().print(f"{args.n} SYNTHETIC lesion images in PH2's layout -> {out}")
    return 0


# ----------------------------------------------------------------------------- evolve


def load_data(args, cfg):
    """The Dataset of --features FILE or --synthetic N (images made and extracted here)."""
    from .dataset import load_features, make_dataset

    if (args.features is None) == (args.synthetic is None):
        raise VpldError(field="--features", value=args.features, expected="either --features FILE.npz or --synthetic N")
    if args.features is not None:
        fs = load_features(args.features, cfg)
    else:
        from .synthetic import synthetic_cases

        cases, images = synthetic_cases(args.synthetic, args.seed)
        fs = _extract(cases, cfg, seed=args.seed, masks="segment", images=images, label="SYNTHETIC images")
    return make_dataset(fs, cfg, args.split_seed), fs


def cmd_evolve(args: argparse.Namespace) -> int:
    from contextlib import ExitStack

    from ...backends import open_evaluator
    from .classifiers import ANN_OPTIONS, make_classifier
    from .config import load_config
    from .evolution import evolve_runs
    from .plots import LABELS, write_results

    cfg = load_config(args.config)
    out = out_dir(args.out)
    kinds = args.controller
    if "ann" in kinds and args.backend != "soft":
        raise VpldError(field="--backend", value=args.backend,
                        expected="soft with --controller ann (the ANN is not a VPLD)")
    if args.arch is not None and len(kinds) != 1:
        raise VpldError(field="--arch", value=args.arch, expected="one --controller with --arch")
    # appendix A.4's ANN variants; None keeps task.toml [ann]
    ann_opts = {"hidden": args.hidden, "outputs": args.ann_outputs, "activation": args.activation}
    if "ann" not in kinds:
        for key, v in ann_opts.items():
            if v is not None:
                raise VpldError(field=ANN_OPTIONS[key], value=v, expected="only with --controller ann")
    clfs = {k: make_classifier(k, cfg, args.arch, **(ann_opts if k == "ann" else {})) for k in kinds}
    data, _ = load_data(args, cfg)
    gens = args.generations if args.generations is not None else cfg.generations
    pop = args.population if args.population is not None else cfg.population
    seeds = [args.seed + i for i in range(args.runs)]
    results, masters = {}, {}
    with ExitStack() as stack, _progress() as bar:
        for kind, clf in clfs.items():
            ev = None
            if clf.arch is not None:
                ev = stack.enter_context(open_evaluator(clf.arch, args.backend, bus=args.bus, **ehw_options(args)))
                masters.update(ehw_meta(ev))
            task = bar.add_task(LABELS[kind], total=len(seeds), info="")

            def progress(i, seed, g, tr, te, task=task):
                if g % 10 == 0 or g == gens:
                    bar.update(task, completed=i, info=f"run {i + 1} seed {seed} gen {g} train {100 * tr:.1f} % "
                                                       f"test {100 * te:.1f} %")

            results[kind] = evolve_runs(clf, data, ev, seeds, generations=gens, population=pop,
                                        mutation_rate=cfg.mutation_rate, progress=progress)
            bar.update(task, completed=len(seeds))
    meta = {"backend": args.backend, "bus": args.bus if args.backend in EHW_BACKENDS else None, **masters, "seeds": seeds,
            "features": str(args.features) if args.features else None, "synthetic_images": args.synthetic,
            "config": cfg.source, **{f"data_{k}": v for k, v in data.meta.items()}}
    write_results(out, results, clfs, meta, data.synthetic, plots=not args.no_plots)
    con = console()
    tag = "SYNTHETIC data: " if data.synthetic else ""
    for kind, res in results.items():
        s = res.summary["melanoma"]
        con.print(f"{tag}{LABELS[kind]}: train {s['train_accuracy_percent']['mean']:.2f} %, test "
                  f"{s['test_accuracy_percent']['mean']:.2f} % (mean of {len(res.runs)}); generations to best "
                  f"{s['generations_to_best']['mean']:.1f}; seconds per run {s['seconds_per_run']['mean']:.3f}")
    con.print(f"-> {out}")
    return 0


# ----------------------------------------------------------------------------- bench


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_melanoma_bench

    return run_bench(args, lambda progress: run_melanoma_bench(
        runs=args.runs, images=args.images, ph2_size_images=args.ph2_size_images, features=args.features,
        seed=args.seed, quick=args.quick, progress=progress), ok=lambda rep: all(rep["agree"].values()))


# ----------------------------------------------------------------------------- parser


def add_commands(groups: dict, arch_help: str) -> None:
    from .config import ANN_ACTIVATIONS

    f = groups["top"].add_parser("features", help="extract classifier features from images (melanoma: PH2)")
    fsub = f.add_subparsers(dest="features_task", required=True, metavar="TASK", parser_class=Parser)
    s = fsub.add_parser("melanoma", help="the 16 ABCD + GLCM features of PH2 images (thesis 5.2.1) -> features.npz")
    s.add_argument("--data", help="a PH2 folder (PH2_dataset.txt and 'PH2 Dataset images/IMDxxx/...')")
    s.add_argument("--synthetic", type=positive("--synthetic"), metavar="N",
                   help="instead of --data: N SYNTHETIC lesion images made in memory (not skin)")
    s.add_argument("--out", required=True, help="features file to write (.npz)")
    s.add_argument("--masks", choices=("segment", "ph2"), default="segment",
                   help="segment every image (the thesis, default) or use PH2's expert lesion masks")
    s.add_argument("--seed", type=seed, default=0, help="seed of the augmentation and the k-means starts")
    s.add_argument("--config", default=None, help="task config TOML (default: tasks/melanoma/task.toml)")
    s.set_defaults(func=cmd_features)
    s = fsub.add_parser("melanoma-synthetic", help="write N SYNTHETIC lesion images in PH2's folder layout (demo data)")
    s.add_argument("--out", required=True, help="a new directory")
    s.add_argument("-n", type=positive("-n"), default=40, help="number of images (PH2's class mix 40/40/20 %%)")
    s.add_argument("--seed", type=seed, default=0)
    s.set_defaults(func=cmd_make_synthetic)

    e = groups["evolve"].add_parser("melanoma", help="melanoma classification on PH2 features (thesis 5.2)")
    e.add_argument("--controller", required=True, type=_controllers,
                   help="dvpld, fvpld, ann, or a comma list (one results folder each, shared comparison plots)")
    e.add_argument("--features", help="features.npz from `vpld-hw features melanoma`")
    e.add_argument("--synthetic", type=positive("--synthetic"), metavar="N",
                   help="instead of --features: N SYNTHETIC images made and extracted first (demo)")
    e.add_argument("--runs", type=positive("--runs"), default=1, help="runs, with seeds S, S+1, ...")
    e.add_argument("--seed", type=seed, default=0, help="seed of the first run (and of --synthetic images)")
    e.add_argument("--split-seed", type=seed, default=0, help="seed of the 75/25 train/test split (same for all runs)")
    e.add_argument("--out", required=True, help="output directory")
    e.add_argument("--generations", type=positive("--generations"), default=None, help="generations (default 1000)")
    e.add_argument("--population", type=_population, default=None, help="population size (default 100)")
    e.add_argument("--backend", choices=BACKENDS, default="soft", help="VPLD evaluator (ehw-sim: simulated hardware)")
    e.add_argument("--bus", choices=EHW_BUSES, default="axi", help="bus of the ehw-sim / ehw-board backend")
    ehw_master_option(e, board=True)
    e.add_argument("--arch", default=None,
                   help="another VPLD architecture, e.g. a derived 16-1 / 16-3 / 16-9 D-VPLD (1 or a multiple of 3 "
                        "outputs) or 16-1 / 16-3 F-VPLD, FE table logic21 / logic31 or arith21-sigmoid / "
                        "arith21-clamp2 (thesis 6.4): " + arch_help)
    e.add_argument("--hidden", type=positive("--hidden"), default=None, metavar="N",
                   help="ANN hidden neurons (default task.toml [ann] hidden = 16; --controller ann only)")
    e.add_argument("--ann-outputs", type=_ann_outputs, default=None, metavar="1|3",
                   help="ANN output neurons, averaged (default 3: 16-16-3; 1: 16-16-1, appendix A.4; "
                        "--controller ann only)")
    e.add_argument("--activation", choices=ANN_ACTIVATIONS, default=None,
                   help="ANN activation in both layers (default tanh; appendix A.4 also sigmoid; --controller ann "
                        "only)")
    e.add_argument("--config", default=None, help="task config TOML")
    no_plots_option(e)
    e.set_defaults(func=cmd_evolve)

    b = groups["bench"].add_parser("melanoma", help="1000-generation runs and feature extraction speed")
    b.add_argument("--json", metavar="OUT", help="write the report as JSON")
    b.add_argument("--runs", type=positive("--runs"), default=5, help="timed runs per controller")
    b.add_argument("--images", type=positive("--images"), default=200,
                   help="SYNTHETIC 384 x 280 images extracted for the evolution data set (PH2 has 200)")
    b.add_argument("--ph2-size-images", type=positive("--ph2-size-images"), default=10,
                   help="SYNTHETIC 768 x 560 images (PH2's size) for the extraction speed")
    b.add_argument("--features", default=None, help="features.npz to evolve on (default: made from SYNTHETIC images)")
    b.add_argument("--quick", action="store_true", help="100 generations, few images (smoke test)")
    b.add_argument("--seed", type=seed, default=0)
    b.set_defaults(func=cmd_bench)
