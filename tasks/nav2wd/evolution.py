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

Checkpoints (``checkpoint_dir``): ``seed-S.json`` is vpld_hw.evolve.run's
checkpoint (GA state with its rng, fitness history). The noise of a batch is
keyed by the batch number, which is the GA's generation count (batch 0 scores
generation 0, batch g the children that make generation g), so a resumed run
draws the same noise without storing anything more. ``seed-S.nav.json`` holds
what vpld_hw.evolve does not know: the run's identity (task, controller, genome
spec, evolve arena, GA settings; a checkpoint of another run is refused) and the
time stamp of every generation (for "seconds to evolve"). A run interrupted and
started again with the same arguments ends with the same result as one never
interrupted; only the seconds differ.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import evolve
from ...cache import write_atomic
from ...errors import VpldError
from ...evolve import GA, RunResult, RunsResult
from .physics import TERMS

__all__ = [
    "NavFitness",
    "NavRun",
    "breakdown",
    "check_checkpoints",
    "evolve_run",
    "evolve_runs",
    "noise_for",
    "run_key",
    "score_genome",
]

RUN_FORMAT = "vpld-hw.nav2wd-run/1"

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

    def __init__(self, ctl, arena, seed: int, ev=None, fused: bool = True, ga: GA | None = None) -> None:
        self.ctl, self.arena, self.seed, self.ev = ctl, arena, int(seed), ev
        self.ga = ga  # given: the batch number is the GA's (survives a checkpoint / resume)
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
        if self.ga is not None:
            self.batches = self.ga.generation + 1 if self.ga.started else 0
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


def run_key(ctl, arena_evolve, population: int | None = None) -> str:
    """sha256 of what makes two runs of one seed the same run (checkpoints of another are refused)."""
    ident = {"task": ctl.task, "controller": ctl.kind, "spec": ctl.spec.fingerprint, "arena": arena_evolve.summary(),
             "population": population or ctl.cfg.population, "mutation_rate": ctl.mutation_rate,
             "noise_level": ctl.cfg.noise_level}
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _make_ga(ctl, seed: int, population: int | None) -> GA:
    return GA(ctl.spec, population=population or ctl.cfg.population, mutation_rate=ctl.mutation_rate, seed=seed,
              maximize=True)


def _paths(checkpoint_dir, seed: int) -> tuple[Path, Path]:
    d = Path(checkpoint_dir)
    return d / f"seed-{int(seed)}.json", d / f"seed-{int(seed)}.nav.json"


def _resume_stamps(ga: GA, ckpt: Path, side: Path, key: str) -> list[float] | None:
    """None without a checkpoint; its generations' time stamps if it fits; VpldError naming the bad file."""
    if not evolve.check_checkpoint(ckpt, ga):
        return None
    n = len(json.loads(ckpt.read_text(encoding="utf-8"))["history"])  # validated: generation + 1 entries
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("the checkpoint's nav2wd record is missing", source=str(side),
                        expected=f"the file written beside {ckpt.name}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise VpldError(f"corrupt nav2wd checkpoint record ({type(err).__name__}: {err})", source=str(side)) from None
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise VpldError("not a nav2wd checkpoint record", source=str(side), field="format", value=got,
                        expected=repr(RUN_FORMAT))
    if data.get("run") != key:
        raise VpldError("the checkpoint belongs to another run (task, controller, arena or GA settings)",
                        source=str(side), field="run", value=data.get("run"), expected=key)
    st = data.get("stamps")
    if not isinstance(st, list) or len(st) < n or not all(isinstance(v, (int, float)) for v in st):
        raise VpldError("corrupt nav2wd checkpoint record", source=str(side), field="stamps",
                        value=len(st) if isinstance(st, list) else st, expected=f"at least {n} time stamps")
    return [float(v) for v in st[:n]]


def check_checkpoints(ctl, arena_evolve, seeds, checkpoint_dir, *, population: int | None = None) -> int:
    """Validate every seed's checkpoint before anything runs; returns how many runs will resume."""
    key = run_key(ctl, arena_evolve, population)
    n = 0
    for s in seeds:
        ckpt, side = _paths(checkpoint_dir, s)
        n += _resume_stamps(_make_ga(ctl, s, population), ckpt, side, key) is not None
    return n


def evolve_run(ctl, arena_evolve, arena_test, seed: int, *, generations: int | None = None, population: int | None = None,
               ev=None, progress: Callable | None = None, run_index: int = 0, n_runs: int = 1,
               checkpoint_dir: str | Path | None = None, every: int = 10) -> NavRun:
    cfg = ctl.cfg
    G = cfg.generations if generations is None else int(generations)
    ga = _make_ga(ctl, seed, population)
    fit = NavFitness(ctl, arena_evolve, seed, ev, ga=ga)
    stamps: list[float] = []
    ckpt = side = key = None
    if checkpoint_dir is not None:
        ckpt, side = _paths(checkpoint_dir, seed)
        key = run_key(ctl, arena_evolve, population)
        stamps = _resume_stamps(ga, ckpt, side, key) or []

    def report(p):
        stamps.append(p.seconds)  # the run's seconds, including those before a restart
        # written before evolve.run writes its checkpoint of the same generation (and at the last one)
        if side is not None and (p.generation % every == 0 or p.generation >= G):
            write_atomic(side, json.dumps({"format": RUN_FORMAT, "run": key, "seed": int(seed), "stamps": stamps}))
        if progress is not None:
            progress(p, run_index, n_runs)

    r = evolve.run(ga, fit, max_generations=G, progress=report, checkpoint=ckpt, every=every)
    hist = np.asarray(r.best_fitness_per_generation)
    g_conv = int(np.argmax(hist >= hist[-1] - cfg.converged_within))
    nav = {
        "evolve_arena": score_genome(ctl, arena_evolve, r.best_genome, noise_seed=cfg.validate_noise_seed, ev=ev)[0],
        "test_arena": score_genome(ctl, arena_test, r.best_genome, noise_seed=cfg.validate_noise_seed, ev=ev)[0],
        "converged_within": cfg.converged_within,
    }
    return NavRun(seed=r.seed, generations=g_conv, seconds=stamps[g_conv], solved=True, best_fitness=r.best_fitness,
                  best_fitness_per_generation=r.best_fitness_per_generation, best_genome=r.best_genome,
                  evaluations=r.evaluations, counts=r.counts, generations_run=r.generations, seconds_run=r.seconds,
                  nav=nav)


def evolve_runs(ctl, arena_evolve, arena_test, seeds, *, generations=None, population=None, ev=None,
                progress=None, checkpoint_dir=None, every: int = 10) -> RunsResult:
    seeds = [int(s) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise VpldError(field="seeds", value=seeds, expected="distinct seeds")
    if checkpoint_dir is not None:  # a corrupt or foreign checkpoint is refused before any run starts
        check_checkpoints(ctl, arena_evolve, seeds, checkpoint_dir, population=population)
    out = [evolve_run(ctl, arena_evolve, arena_test, s, generations=generations, population=population, ev=ev,
                      progress=progress, run_index=i, n_runs=len(seeds), checkpoint_dir=checkpoint_dir, every=every)
           for i, s in enumerate(seeds)]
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
