"""Evolving the character classifiers: one GA run per seed until all 26 letters are recognised.

A run stops at the first generation whose best fitness is 26 (eq. 5.1: every
letter recognised) or at ``max_generations``. Generations are counted as in
vpld_hw.evolve.run (generation 0 is the random population). On the ``soft``
backend the fused kernels of :mod:`.fastfit` score a generation; on every other
backend the controller's evaluator does, through :func:`evaluator_fitness`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ... import evolve
from ...evolve import GA, RunsResult
from .config import CharrecConfig
from .fastfit import flat_fitness
from .fitness import group, score
from .font import inputs
from .ga import SparseMutationGA

__all__ = ["evaluator_fitness", "evolve_runs", "fitness_fn", "make_ga", "training_set"]


def training_set(cfg: CharrecConfig) -> tuple[np.ndarray, np.ndarray]:
    """The 26 letters [26, 35] and their labels 0..25."""
    x = inputs(cfg)
    return x, np.arange(x.shape[0])


def evaluator_fitness(ctl, x: np.ndarray, labels: np.ndarray) -> Callable[[dict], np.ndarray]:
    """Fitness through the controller's evaluator: outputs -> groups of three -> eq. 5.1-5.4."""
    k = ctl.cfg.group_size

    def f(genomes: dict) -> np.ndarray:
        return score(group(ctl.outputs(genomes, x), ctl.how, k), labels, ctl.cfg.tie)

    return f


def fitness_fn(ctl, x: np.ndarray, labels: np.ndarray, *, fused: bool = True) -> Callable:
    """The batch fitness the GA calls (fused on ``soft``, equal to :func:`evaluator_fitness`)."""
    if fused:
        fast = flat_fitness(ctl, x, labels)
        if fast is not None:
            return fast
    return evaluator_fitness(ctl, x, labels)


def make_ga(ctl, cfg: CharrecConfig, seed: int) -> GA:
    """The thesis's GA (table 5-3); with ``mutation_draws = "sparse"`` its mutation drawn sparsely (.ga)."""
    cls = SparseMutationGA if cfg.mutation_draws == "sparse" else GA
    return cls(ctl.spec, population=cfg.population, mutation_rate=cfg.mutation_rate, seed=int(seed), maximize=True)


def evolve_runs(
    ctl,
    cfg: CharrecConfig,
    seeds,
    *,
    max_generations: int | None = None,
    checkpoint_dir: Path | None = None,
    every: int = 50,
    progress: Callable | None = None,
    fused: bool = True,
) -> RunsResult:
    """One run per seed; ``RunsResult`` as vpld_hw.evolve.runs gives it (summary over solved runs)."""
    x, labels = training_set(cfg)
    max_g = cfg.max_generations if max_generations is None else int(max_generations)
    fn = fitness_fn(ctl, x, labels, fused=fused)
    seeds = [int(s) for s in seeds]
    if checkpoint_dir is not None:
        Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
        for s in seeds:  # a corrupt or foreign checkpoint is refused before anything runs
            evolve.check_checkpoint(Path(checkpoint_dir) / f"seed-{s}.json", make_ga(ctl, cfg, s))
    res = evolve.runs(
        lambda s: make_ga(ctl, cfg, s),
        fn,
        seeds,
        max_generations=max_g,
        solved=lambda f: f >= cfg.perfect,
        checkpoint_dir=checkpoint_dir,
        every=every,
        progress=progress,
    )
    res.config["fitness_path"] = "fused" if getattr(fn, "takes_flat", False) else "evaluator"
    res.config["mutation_draws"] = cfg.mutation_draws
    return res
