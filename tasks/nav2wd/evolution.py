"""Evolving 2WD controllers: the GA of table 4-19 against the arena simulation.

Fitness of a batch = mean over the arena's starts of the task's fitness
(eq. 4.52 / 4.58 / 4.63). Each batch (one GA generation) draws new sensor
noise from a generator seeded by (run seed, batch number); every genome of the
batch sees the same draw.

Counting (task.toml [ga]): a run always does ``generations`` generations; it
has *evolved* at the first generation whose best fitness is within
``converged_within`` fitness points of its final best (the thesis's
"generations to evolve", tables 4-20 / 4-26 / 4-32). A run record's
``generations`` / ``seconds`` are those to that generation (``solved`` is
true by construction), ``generations_run`` / ``seconds_run`` the whole run.
After the run the best genome is scored again in the evolve and the test arena
with the fixed validation noise seed; the fitness terms go into ``nav``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ... import evolve
from ...errors import VpldError
from ...evolve import GA, RunResult, RunsResult
from .physics import TERMS

__all__ = ["NavFitness", "NavRun", "breakdown", "evolve_run", "evolve_runs", "noise_for", "score_genome"]

_NOISE_STREAM = 0x2D  # keeps the noise stream apart from the GA's own (seeded by the bare seed)


def noise_for(cfg, arena, seed: int, batch: int) -> np.ndarray:
    """Noise [S, T, 8] of batch ``batch`` of a run seeded ``seed``: uniform in +-level (task.toml [noise])."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _NOISE_STREAM, int(batch)]))
    return rng.uniform(-cfg.noise_level, cfg.noise_level, size=(arena.n_starts, arena.steps, 8))


class NavFitness:
    """The GA's fitness function (``takes_flat``): flat genomes [n, G] -> mean fitness over starts [n].

    ``ev=None`` with a ``soft`` controller uses the fused kernel; otherwise the
    step-by-step path with the Evaluator ``ev`` (ehw-sim, soft-fixed).
    """

    takes_flat = True

    def __init__(self, ctl, arena, seed: int, ev=None, fused: bool = True) -> None:
        self.ctl, self.arena, self.seed, self.ev = ctl, arena, int(seed), ev
        self.fused = fused and ev is None
        if not self.fused and ev is None and ctl.kind != "ann":
            raise VpldError(source="NavFitness", field="ev", expected="an Evaluator for the step-by-step path")
        self.batches = 0
        self.last_terms: np.ndarray | None = None

    def terms(self, flat: np.ndarray, noise: np.ndarray) -> np.ndarray:
        if self.fused:
            from .fastsim import simulate_flat

            return simulate_flat(self.ctl, self.arena, flat, noise)
        from .stepsim import simulate_steps

        return simulate_steps(self.ctl, self.arena, self.ctl.spec.unflatten(np.asarray(flat, dtype=np.int32)), noise, self.ev)

    def __call__(self, batch) -> np.ndarray:
        flat = batch if isinstance(batch, np.ndarray) else self.ctl.spec.flatten(batch)
        noise = noise_for(self.ctl.cfg, self.arena, self.seed, self.batches)
        self.batches += 1
        t = self.terms(flat, noise)
        self.last_terms = t
        return t[:, :, 0].mean(axis=1)


def breakdown(ctl, arena, terms: np.ndarray) -> dict:
    """One genome's terms [S, NT] -> {"fitness", each term (means over starts), "per_start": [...]}."""
    names = TERMS[ctl.task]
    mean = terms.mean(axis=0)
    d = {n: float(mean[i]) for i, n in enumerate(names)}
    d["per_start"] = [{n: float(row[i]) for i, n in enumerate(names)} for row in terms]
    d["arena"] = arena.name
    d["duration_s"] = arena.duration_s
    return d


def score_genome(ctl, arena, genome: dict, *, noise_seed: int, ev=None, record: bool = False):
    """One genome on ``arena`` with the validation noise: (breakdown dict, states [S, T+1, 4] or None)."""
    noise = noise_for(ctl.cfg, arena, noise_seed, 0)
    g = {k: np.asarray(v, dtype=np.int32)[None] for k, v in genome.items()}
    if ev is None and (ctl.kind == "ann" or ctl.arch is not None):
        from .fastsim import simulate_flat

        res = simulate_flat(ctl, arena, ctl.spec.flatten(g), noise, record=record)
    else:
        from .stepsim import simulate_steps

        res = simulate_steps(ctl, arena, g, noise, ev, record=record)
    terms, traj = res if record else (res, None)
    return breakdown(ctl, arena, terms[0]), (None if traj is None else traj[0])


@dataclass
class NavRun(RunResult):
    generations_run: int = 0
    seconds_run: float = 0.0
    nav: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = super().to_json()
        d["generations_run"] = self.generations_run
        d["seconds_run"] = self.seconds_run
        d["nav"] = self.nav
        return d


def evolve_run(ctl, arena_evolve, arena_test, seed: int, *, generations: int | None = None, population: int | None = None,
               ev=None, progress: Callable | None = None, run_index: int = 0, n_runs: int = 1) -> NavRun:
    cfg = ctl.cfg
    G = cfg.generations if generations is None else int(generations)
    ga = GA(ctl.spec, population=population or cfg.population, mutation_rate=ctl.mutation_rate, seed=seed, maximize=True)
    fit = NavFitness(ctl, arena_evolve, seed, ev)
    stamps: list[float] = []
    t0 = time.perf_counter()

    def report(p):
        stamps.append(time.perf_counter() - t0)
        if progress is not None:
            progress(p, run_index, n_runs)

    r = evolve.run(ga, fit, max_generations=G, progress=report)
    hist = np.asarray(r.best_fitness_per_generation)
    g_conv = int(np.argmax(hist >= hist[-1] - cfg.converged_within))
    nav = {
        "evolve_arena": score_genome(ctl, arena_evolve, r.best_genome, noise_seed=cfg.validate_noise_seed, ev=ev)[0],
        "test_arena": score_genome(ctl, arena_test, r.best_genome, noise_seed=cfg.validate_noise_seed, ev=ev)[0],
        "converged_within": cfg.converged_within,
    }
    return NavRun(seed=r.seed, generations=g_conv, seconds=stamps[g_conv], solved=True, best_fitness=r.best_fitness,
                  best_fitness_per_generation=r.best_fitness_per_generation, best_genome=r.best_genome,
                  evaluations=r.evaluations, generations_run=r.generations, seconds_run=r.seconds, nav=nav)


def evolve_runs(ctl, arena_evolve, arena_test, seeds, *, generations=None, population=None, ev=None,
                progress=None) -> RunsResult:
    seeds = [int(s) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise VpldError(field="seeds", value=seeds, expected="distinct seeds")
    out = [evolve_run(ctl, arena_evolve, arena_test, s, generations=generations, population=population, ev=ev,
                      progress=progress, run_index=i, n_runs=len(seeds)) for i, s in enumerate(seeds)]
    summary = evolve.summarize(out)
    for where in ("evolve_arena", "test_arena"):
        f = np.array([r.nav[where]["fitness"] for r in out])
        summary[f"{where}_fitness_mean"] = float(f.mean())
        summary[f"{where}_fitness_median"] = float(np.median(f))
        summary[f"{where}_terms_mean"] = {n: float(np.mean([r.nav[where][n] for r in out])) for n in TERMS[ctl.task]}
    summary["seconds_run_mean"] = float(np.mean([r.seconds_run for r in out]))
    summary["generations_counted"] = f"first generation within {ctl.cfg.converged_within} of the run's final best"
    config = {"population": population or ctl.cfg.population, "mutation_rate": ctl.mutation_rate,
              "generations": ctl.cfg.generations if generations is None else int(generations)}
    return RunsResult(out, summary, ctl.spec, config)
