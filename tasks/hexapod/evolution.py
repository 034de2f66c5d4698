"""Evolving a hexapod leg gait: the ground and the air phase, each its own GA run.

One hexapod run with seed ``s`` evolves the ground phase (GA seeded with
``phase_seed(s, "ground")``) and then the air phase (``phase_seed(s, "air")``),
as the thesis evolves them separately (section 4.1.3), each for at most
``max_generations``. The combined record counts:

* ``generations`` = ground generations + air generations (the GA generations a
  complete leg gait took);
* ``seconds`` = the time of both runs; ``solved`` = both phases solved;
* ``best_fitness`` = ground best + air best;
* ``best_fitness_per_generation``: the ground run's history (plus the air
  phase's generation-0 best) followed by the air run's history (plus the ground
  phase's final best), so it has ``generations + 1`` entries and ends at
  ``best_fitness``;
* ``best_genome``: both phases' blocks (``ground.*`` and ``air.*``);
* ``phases``: each phase's own generations, seconds, best fitness.

"Solved" (task.toml [solved]): no fixed penalty and the squared-error part at
most the tolerance. Because the penalty is larger than the tolerance, that is
exactly ``fitness <= tolerance``, which is the predicate given to the run loop.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import evolve
from ...errors import VpldError
from ...evolve import GA, GenomeSpec, RunResult, RunsResult
from .config import HexapodConfig
from .controllers import JOINTS, PHASES
from .fastfit import flat_fitness, phase_fitness

__all__ = ["HexapodRun", "combined_spec", "evolve_leg", "evolve_runs", "fitness_fn", "phase_seed", "phase_start"]


def phase_seed(seed: int, phase: str) -> int:
    """The GA seed of one phase, derived from the run seed (independent streams per phase)."""
    return int(np.random.SeedSequence([int(seed), PHASES.index(phase)]).generate_state(1)[0])


def phase_start(phase: str, cfg: HexapodConfig) -> np.ndarray:
    """rho for the ground phase, sigma (its mirrored end) for the air phase."""
    return np.asarray(cfg.start_deg if phase == "ground" else cfg.end_ground_deg, dtype=np.float64)


def work_per_individual(controller, cfg: HexapodConfig) -> dict:
    """What scoring one individual of one phase costs: the counts the timing model scales."""
    units = len(JOINTS) if controller.kind == "vpld" else 0
    return {"configs": units, "vpld_evaluations": units * cfg.steps,
            "ann_evaluations": cfg.steps if controller.kind == "ann" else 0, "sim_steps": cfg.steps}


def fitness_fn(controller, phase: str, cfg: HexapodConfig) -> evolve.CountedFitness:
    """Batch fitness of one phase: genomes -> [n] (lower is better), counting its work.

    On the soft backend one fused numba pass scores the GA's flat genomes; on any
    other (``ehw-sim``) the controller's Evaluator computes the units' outputs in
    one batch call per generation and the numpy fitness scores them (the two are
    equal, tested; so are the backends, bit for bit).
    """
    start = phase_start(phase, cfg)
    fused = flat_fitness(controller, phase, cfg, start) if getattr(controller, "backend", "soft") == "soft" else None
    if fused is not None:
        f = fused
    else:
        def f(genomes: dict) -> np.ndarray:
            return phase_fitness(phase, controller.deltas(genomes, phase), cfg, start)

    return evolve.CountedFitness(f, work_per_individual(controller, cfg), getattr(controller, "evaluator", None))


def combined_spec(controller) -> GenomeSpec:
    return controller.spec("ground") + controller.spec("air")


def tolerance(phase: str, cfg: HexapodConfig) -> float:
    return cfg.ground_tolerance if phase == "ground" else cfg.air_tolerance


@dataclass
class HexapodRun(RunResult):
    phases: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = super().to_json()
        d["phases"] = self.phases
        return d


def evolve_leg(
    controller,
    cfg: HexapodConfig,
    seed: int,
    *,
    max_generations: int | None = None,
    checkpoint_dir: Path | None = None,
    every: int = 10,
    progress: Callable | None = None,
    run_index: int = 0,
    n_runs: int = 1,
) -> HexapodRun:
    max_g = cfg.max_generations if max_generations is None else int(max_generations)
    if cfg.penalty <= max(cfg.ground_tolerance, cfg.air_tolerance):
        raise VpldError(
            source=cfg.source, field="fitness.penalty", value=cfg.penalty, expected="more than the solved tolerances"
        )
    res: dict[str, RunResult] = {}
    for phase in PHASES:
        ga = GA(
            controller.spec(phase),
            population=cfg.population,
            mutation_rate=cfg.mutation_rate,
            seed=phase_seed(seed, phase),
            maximize=False,
        )
        tol = tolerance(phase, cfg)
        ckpt = None if checkpoint_dir is None else Path(checkpoint_dir) / f"seed-{seed}-{phase}.json"

        def report(p, phase=phase):
            if progress is not None:
                progress(phase, p, run_index, n_runs, seed)

        res[phase] = evolve.run(
            ga,
            fitness_fn(controller, phase, cfg),
            max_generations=max_g,
            solved=lambda f, tol=tol: f <= tol,
            checkpoint=ckpt,
            every=every,
            progress=report,
        )
    g, a = res["ground"], res["air"]
    hist = [v + a.best_fitness_per_generation[0] for v in g.best_fitness_per_generation]
    hist += [g.best_fitness + v for v in a.best_fitness_per_generation[1:]]
    return HexapodRun(
        seed=int(seed),
        generations=g.generations + a.generations,
        seconds=g.seconds + a.seconds,
        solved=g.solved and a.solved,
        best_fitness=g.best_fitness + a.best_fitness,
        best_fitness_per_generation=hist,
        best_genome={**g.best_genome, **a.best_genome},
        evaluations=g.evaluations + a.evaluations,
        counts=_sum_counts(g.counts, a.counts, generations=g.generations + a.generations),
        phases={
            ph: {
                "seed": phase_seed(seed, ph),
                "generations": r.generations,
                "seconds": r.seconds,
                "solved": r.solved,
                "best_fitness": r.best_fitness,
            }
            for ph, r in res.items()
        },
    )


def _sum_counts(*parts: dict, **extra) -> dict:
    out: dict = {}
    for c in parts:
        for k, v in c.items():
            out[k] = out.get(k, 0) + v
    return {**out, **extra}


def check_checkpoints(controller, cfg: HexapodConfig, seeds, checkpoint_dir: Path) -> None:
    """Refuse a corrupt or foreign checkpoint before anything runs (so nothing is half written)."""
    for seed in seeds:
        for phase in PHASES:
            path = Path(checkpoint_dir) / f"seed-{seed}-{phase}.json"
            if not path.exists():
                continue
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
                raise VpldError(f"corrupt checkpoint ({err})", source=str(path)) from None
            if not isinstance(data, dict) or data.get("format") != evolve.CHECKPOINT_FORMAT:
                got = data.get("format") if isinstance(data, dict) else type(data).__name__
                raise VpldError(
                    "not an evolution checkpoint",
                    source=str(path),
                    field="format",
                    value=got,
                    expected=repr(evolve.CHECKPOINT_FORMAT),
                )
            ga = GA(controller.spec(phase), cfg.population, cfg.mutation_rate, phase_seed(seed, phase), maximize=False)
            ga.load_state(data.get("ga"), source=str(path))


def evolve_runs(
    controller,
    cfg: HexapodConfig,
    seeds,
    *,
    max_generations: int | None = None,
    checkpoint_dir: Path | None = None,
    every: int = 10,
    progress: Callable | None = None,
) -> RunsResult:
    seeds = [int(s) for s in seeds]
    if checkpoint_dir is not None:
        check_checkpoints(controller, cfg, seeds, checkpoint_dir)
        Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
    out = [
        evolve_leg(
            controller,
            cfg,
            s,
            max_generations=max_generations,
            checkpoint_dir=checkpoint_dir,
            every=every,
            progress=progress,
            run_index=i,
            n_runs=len(seeds),
        )
        for i, s in enumerate(seeds)
    ]
    config = {
        "population": cfg.population,
        "mutation_rate": cfg.mutation_rate,
        "max_generations_per_phase": cfg.max_generations if max_generations is None else int(max_generations),
    }
    return RunsResult(out, evolve.summarize(out), combined_spec(controller), config)
