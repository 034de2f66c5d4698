"""The run loop around a :class:`GA`: stopping rules, checkpoints, resume, repeated runs.

Counting. Generation 0 is the random population; generation ``g`` is the
population after ``g`` rounds of selection and reproduction. A run stops at
the first generation whose best fitness satisfies ``solved`` (so a run solved
by the random population has ``generations == 0``) or after
``max_generations``. ``best_fitness_per_generation[g]`` is the best fitness of
generation ``g`` (length ``generations + 1``).

Checkpoints. With ``checkpoint=path`` the run's whole state (the GA's
:meth:`~GA.state_dict` with its exact rng state, the fitness history, the time
spent) is written atomically every ``every`` generations and when the run
ends. If ``path`` exists when :func:`run` starts, the run continues from it,
so a run killed at any moment and started again with the same arguments ends
with the same result as one never interrupted (only ``seconds`` differs: it
adds the time spent before the kill, from the last checkpoint). A file that
is not a checkpoint, is damaged, or belongs to another run (format tag, genome
spec fingerprint, GA configuration) raises :class:`VpldError` naming the file;
it is never ignored or overwritten.

Counts. Every run records what it did, for the timing model
(:mod:`vpld_hw.timing`): ``counts["ga_seconds"]`` (ask + tell: selection,
crossover, mutation), ``counts["fitness_seconds"]`` (the fitness function),
``counts["batches"]``, the operators' work (``offspring``, ``offspring_genes``
crossed over and mutated, ``tournament_pairs``), plus whatever the fitness function counts itself: a
fitness function with a ``counts()`` method (cumulative numbers, e.g.
configurations, VPLD evaluations, simulation steps, bus reads and writes,
simulated clock cycles) contributes the increase over the run. Counts are
checkpointed with the run, so a resumed run reports the whole run's work.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..cache import write_atomic
from ..errors import VpldError
from ..interrupt import hook
from .ga import GA
from .genome import Genomes, GenomeSpec

__all__ = [
    "CHECKPOINT_FORMAT",
    "GENOME_FORMAT",
    "CountedFitness",
    "FlatFitness",
    "Progress",
    "RunResult",
    "RunsResult",
    "check_checkpoint",
    "load_genome",
    "run",
    "runs",
    "save_genome",
]

CHECKPOINT_FORMAT = "vpld-hw.evolve-checkpoint/1"
GENOME_FORMAT = "vpld-hw.genome/1"

FitnessFn = Callable[[Genomes], Any]


@dataclass(frozen=True)
class Progress:
    """What the ``progress`` callback receives after every generation."""

    seed: int
    generation: int
    best_fitness: float
    evaluations: int
    seconds: float
    max_generations: int
    run_index: int = 0
    n_runs: int = 1


@dataclass
class RunResult:
    """One evolution run (see the module docstring for how generations are counted)."""

    seed: int
    generations: int
    seconds: float
    solved: bool
    best_fitness: float
    best_fitness_per_generation: list[float]
    best_genome: Genomes
    evaluations: int = 0
    counts: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "seed": self.seed,
            "generations": self.generations,
            "seconds": self.seconds,
            "solved": self.solved,
            "best_fitness": _num(self.best_fitness),
            "best_fitness_per_generation": [_num(v) for v in self.best_fitness_per_generation],
            "evaluations": self.evaluations,
            "counts": dict(self.counts),
            "best_genome": {k: np.asarray(v).tolist() for k, v in self.best_genome.items()},
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], spec: GenomeSpec, *, source: str | None = None) -> RunResult:
        try:
            return cls(
                seed=int(data["seed"]),
                generations=int(data["generations"]),
                seconds=float(data["seconds"]),
                solved=bool(data["solved"]),
                best_fitness=_float(data["best_fitness"]),
                best_fitness_per_generation=[_float(v) for v in data["best_fitness_per_generation"]],
                best_genome=spec.from_json(data["best_genome"], source=source),
                evaluations=int(data.get("evaluations", 0)),
                counts=dict(data.get("counts") or {}),
            )
        except VpldError:
            raise
        except (KeyError, TypeError, ValueError) as err:
            raise VpldError(f"damaged run record ({type(err).__name__}: {err})", source=source) from None


@dataclass
class RunsResult:
    """Repeated runs over seeds plus their summary (:func:`vpld_hw.evolve.summarize`)."""

    runs: list[RunResult]
    summary: dict
    spec: GenomeSpec | None = None
    config: dict = field(default_factory=dict)


def _num(v: float) -> float | None:
    """JSON has no NaN/inf: they become null."""
    return float(v) if math.isfinite(v) else None


def _float(v: Any) -> float:
    return float("nan") if v is None else float(v)


# ---------------------------------------------------------------------- checkpoints


def _read_checkpoint(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise VpldError(f"cannot read checkpoint: {err}", source=str(path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise VpldError(f"corrupt checkpoint (invalid JSON: {err})", source=str(path)) from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise VpldError(
            "not an evolution checkpoint", source=str(path), field="format", value=got, expected=repr(CHECKPOINT_FORMAT)
        )
    return data


def _restore(ga: GA, data: dict, path: Path) -> tuple[list[float], float, bool, dict]:
    src = str(path)
    ga.load_state(data.get("ga"), source=src)
    try:
        history = [_float(v) for v in data["history"]]
        seconds = float(data["seconds"])
        done = bool(data["done"])
        counts = {str(k): float(v) if isinstance(v, float) else int(v) for k, v in (data.get("counts") or {}).items()}
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise VpldError(f"corrupt checkpoint ({type(err).__name__}: {err})", source=src) from None
    if len(history) != (ga.generation + 1 if ga.started else 0):
        raise VpldError(
            "corrupt checkpoint: fitness history does not match the generation",
            source=src,
            field="history",
            value=len(history),
            expected=f"{ga.generation + 1} entries",
        )
    return history, seconds, done, counts


def check_checkpoint(path: str | Path, ga: GA) -> bool:
    """Validate ``path`` as a checkpoint ``ga`` could resume from, without touching ``ga``.

    False if the file does not exist; True if it fits; :class:`VpldError`
    (naming the file) if it is corrupt or belongs to another run. Front ends
    call it for every run before starting, so a bad file is reported before
    any output is written.
    """
    p = Path(path)
    if not p.exists():
        return False
    probe = GA(ga.spec, ga.population_size, ga.mutation_rate, ga.seed, ga.maximize)
    _restore(probe, _read_checkpoint(p), p)
    return True


def _write_checkpoint(path: Path, ga: GA, history: list[float], seconds: float, done: bool,
                      counts: dict | None = None) -> None:
    data = {
        "format": CHECKPOINT_FORMAT,
        "spec": ga.spec.fingerprint,
        "ga": ga.state_dict(),
        "history": history,
        "seconds": seconds,
        "done": done,
        "counts": counts or {},
    }
    # NaN never reaches here (tell() rejects it); +-inf fitness is kept exactly by Python's JSON
    write_atomic(path, json.dumps(data, separators=(",", ":")))


# ---------------------------------------------------------------------- one run


class _Ledger:
    """The run's counts: time in the GA and in the fitness function, and the fitness function's own counts."""

    def __init__(self, fitness_fn: FitnessFn, before: dict) -> None:
        self.fn = fitness_fn
        self.counts = {"ga_seconds": 0.0, "fitness_seconds": 0.0, "batches": 0, **before}
        self._counter = getattr(fitness_fn, "counts", None)
        self._mark = dict(self._counter()) if self._counter is not None else {}

    def score(self, ga: GA) -> None:
        # a fitness function with ``takes_flat = True`` scores the flat int32 [n, n_genes] batch
        # (GenomeSpec.flatten order) and saves the per-generation split into blocks
        flat = getattr(self.fn, "takes_flat", False)
        t0 = time.perf_counter()
        batch = ga.ask_flat() if flat else ga.ask()
        t1 = time.perf_counter()
        f = np.asarray(self.fn(batch), dtype=np.float64)
        t2 = time.perf_counter()
        ga.tell(f)
        t3 = time.perf_counter()
        c = self.counts
        if ga.generation > 0:  # a generation of the operators (generation 0 is the random population)
            n = int(f.shape[0])
            c["offspring"] = c.get("offspring", 0) + n
            c["offspring_genes"] = c.get("offspring_genes", 0) + n * ga.spec.n_genes
            c["tournament_pairs"] = c.get("tournament_pairs", 0) + ga.population_size  # P/2 in each of two stages
        c["ga_seconds"] += (t1 - t0) + (t3 - t2)
        c["fitness_seconds"] += t2 - t1
        c["batches"] += 1
        if self._counter is not None:
            now = dict(self._counter())
            for k, v in now.items():
                c[k] = c.get(k, 0) + (v - self._mark.get(k, 0))
            self._mark = now


def run(
    ga: GA,
    fitness_fn: FitnessFn,
    *,
    max_generations: int,
    solved: Callable[[float], bool] | None = None,
    checkpoint: str | Path | None = None,
    every: int = 10,
    progress: Callable[[Progress], None] | None = None,
    _run_index: int = 0,
    _n_runs: int = 1,
) -> RunResult:
    """Evolve until ``solved(best_fitness)`` or ``max_generations``; see the module docstring.

    ``fitness_fn(genomes) -> [n]`` scores a batch (``dict`` block -> ``[n, *shape]``).
    """
    if isinstance(max_generations, bool) or not isinstance(max_generations, (int, np.integer)) or max_generations < 0:
        raise VpldError(source="run", field="max_generations", value=max_generations, expected="an integer >= 0")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise VpldError(source="run", field="every", value=every, expected="an integer >= 1")
    is_solved = solved if solved is not None else (lambda f: False)
    path = Path(checkpoint) if checkpoint is not None else None
    history: list[float] = []
    spent = 0.0
    before: dict = {}
    if path is not None and path.exists():
        history, spent, _, before = _restore(ga, _read_checkpoint(path), path)
    ledger = _Ledger(fitness_fn, before)
    t0 = time.perf_counter()

    def elapsed() -> float:
        return spent + (time.perf_counter() - t0)

    def step() -> None:
        ledger.score(ga)
        history.append(ga.best_fitness)
        if progress is not None:
            progress(
                Progress(ga.seed, ga.generation, ga.best_fitness, ga.evaluations, elapsed(), max_generations, _run_index, _n_runs)
            )
        hook("evolve.generation", seed=ga.seed, generation=ga.generation, checkpoint=path)  # test-only
        if path is not None and ga.generation % every == 0:
            _write_checkpoint(path, ga, history, elapsed(), False, ledger.counts)
            hook("evolve.checkpoint", seed=ga.seed, generation=ga.generation, path=path)  # test-only

    if not ga.started:
        step()
    while not is_solved(ga.best_fitness) and ga.generation < max_generations:
        step()
    seconds = elapsed()
    if path is not None:
        _write_checkpoint(path, ga, history, seconds, True, ledger.counts)
    best = ga.best
    return RunResult(
        seed=ga.seed,
        generations=ga.generation,
        seconds=seconds,
        solved=bool(is_solved(best.fitness)),
        best_fitness=best.fitness,
        best_fitness_per_generation=list(history),
        best_genome=best.genome,
        evaluations=ga.evaluations,
        counts=dict(ledger.counts),
    )


# ---------------------------------------------------------------------- repeated runs


def runs(
    make_ga: Callable[[int], GA],
    fitness_fn: FitnessFn | Callable[[int], FitnessFn],
    seeds: Sequence[int],
    *,
    max_generations: int,
    solved: Callable[[float], bool] | None = None,
    checkpoint_dir: str | Path | None = None,
    every: int = 10,
    progress: Callable[[Progress], None] | None = None,
    per_seed_fitness: bool = False,
) -> RunsResult:
    """One :func:`run` per seed (``make_ga(seed)``), then :func:`summarize` over them.

    With ``checkpoint_dir`` each run keeps ``seed-<seed>.json`` there, so an
    interrupted batch started again skips finished runs and resumes the one
    that was running. With ``per_seed_fitness=True``, ``fitness_fn(seed)``
    returns the fitness function of that run (tasks with seeded noise).
    """
    from .stats import summarize

    seeds = [int(s) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise VpldError("seeds repeat", source="runs", field="seeds", value=seeds, expected="distinct seeds")
    out: list[RunResult] = []
    spec = None
    config: dict = {}
    cdir = Path(checkpoint_dir) if checkpoint_dir is not None else None
    for i, seed in enumerate(seeds):
        ga = make_ga(seed)
        if not isinstance(ga, GA) or ga.seed != seed:
            raise VpldError(
                source="runs", field="make_ga", value=seed, expected="make_ga(seed) to return a GA seeded with that seed"
            )
        spec, config = ga.spec, {k: v for k, v in ga.config().items() if k != "seed"}
        fn = fitness_fn(seed) if per_seed_fitness else fitness_fn
        ckpt = cdir / f"seed-{seed}.json" if cdir is not None else None
        out.append(
            run(
                ga,
                fn,
                max_generations=max_generations,
                solved=solved,
                checkpoint=ckpt,
                every=every,
                progress=progress,
                _run_index=i,
                _n_runs=len(seeds),
            )
        )
    config["max_generations"] = int(max_generations)
    return RunsResult(out, summarize(out), spec, config)


# ---------------------------------------------------------------------- genome files


def save_genome(path: str | Path, spec: GenomeSpec, genome: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> None:
    """Write one genome with its spec fingerprint (atomic)."""
    g = spec.check(dict(genome), source=str(path), batch=False)
    data = {"format": GENOME_FORMAT, "spec": spec.fingerprint, "meta": dict(meta or {}), "genome": spec.to_json(g)}
    write_atomic(Path(path), json.dumps(data, indent=1))


def load_genome(path: str | Path, spec: GenomeSpec, *, run: int | None = None) -> Genomes:
    """One genome from a :func:`save_genome` file or a ``results.json``.

    From ``results.json`` it takes run ``run`` (index), or by default the best
    solved run (fewest generations, then best fitness in the file's order).
    The genome must fit ``spec``; a genome file from another spec is refused.
    """
    src = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise VpldError(f"cannot read genome file: {err}", source=src) from None
    if not isinstance(data, dict):
        raise VpldError(source=src, value=type(data).__name__, expected="a genome file or results.json")
    if data.get("format") == GENOME_FORMAT:
        if data.get("spec") != spec.fingerprint:
            raise VpldError(
                "genome made for a different genome spec (architecture / controller)",
                source=src,
                field="spec",
                value=data.get("spec"),
                expected=spec.fingerprint,
            )
        return spec.from_json(data.get("genome"), source=src)
    if data.get("spec") not in (None, spec.fingerprint):
        raise VpldError(
            "results made with a different genome spec (architecture / controller)",
            source=src,
            field="spec",
            value=data.get("spec"),
            expected=spec.fingerprint,
        )
    recs = data.get("runs")
    if not isinstance(recs, list) or not recs:
        raise VpldError(
            source=src, field="format", value=data.get("format"), expected=f"{GENOME_FORMAT!r} or a results.json with runs"
        )
    if run is None:
        solved = [i for i, r in enumerate(recs) if isinstance(r, dict) and r.get("solved")]
        pick = min(solved, key=lambda i: recs[i].get("generations", 0)) if solved else 0
    else:
        if not 0 <= run < len(recs):
            raise VpldError(source=src, field="run", value=run, expected=f"0 .. {len(recs) - 1}")
        pick = run
    rec = recs[pick]
    if not isinstance(rec, dict) or "best_genome" not in rec:
        raise VpldError(source=src, field=f"runs[{pick}].best_genome", expected="a genome")
    return spec.from_json(rec["best_genome"], source=f"{src}: runs[{pick}].best_genome")


class FlatFitness:
    """A fused batch kernel ``run(flat int32 [n, n_genes], out [n])`` as a fitness function.

    ``takes_flat``: :func:`run` hands it the GA's flat genomes directly; a
    genome dict (or list of them) is flattened through ``spec`` first.
    """

    takes_flat = True

    def __init__(self, run, spec) -> None:
        self._run = run
        self.spec = spec

    def __call__(self, batch) -> np.ndarray:
        flat = batch if isinstance(batch, np.ndarray) else self.spec.flatten(batch)
        out = np.empty(flat.shape[0])
        self._run(np.ascontiguousarray(flat, dtype=np.int32), out)
        return out


# the evaluator totals (vpld_hw.cosim.ehw.EhwSimEvaluator.totals) a run records, under these names
EVALUATOR_COUNTS = {"requests": "requests", "bus_reads": "bus_reads", "bus_writes": "bus_writes",
                    "waited_clocks": "waited_clocks", "cycles": "cycles", "commits": "commits",
                    "sim_wall_s": "sim_wall_seconds", "sim_cpu_s": "sim_cpu_seconds", "wall_s": "round_trip_seconds"}


class CountedFitness:
    """A fitness function that also counts its work: ``counts()`` for :func:`run`'s ledger.

    ``per_individual``: what scoring one individual costs (e.g. configurations,
    VPLD evaluations, simulation steps); ``evaluator``: an Evaluator with
    ``totals()`` (the co-simulated EHW), whose bus and clock counts are added.
    """

    def __init__(self, fn: FitnessFn, per_individual: Mapping[str, int], evaluator: Any = None) -> None:
        self.fn = fn
        self.takes_flat = getattr(fn, "takes_flat", False)
        self.per_individual = dict(per_individual)
        self.evaluator = evaluator if hasattr(evaluator, "totals") else None
        self.individuals = 0

    def __call__(self, batch) -> np.ndarray:
        n = batch.shape[0] if isinstance(batch, np.ndarray) else len(next(iter(batch.values())))
        self.individuals += int(n)
        return self.fn(batch)

    def counts(self) -> dict:
        out = {"individuals": self.individuals, **{k: v * self.individuals for k, v in self.per_individual.items()}}
        if self.evaluator is not None:
            t = self.evaluator.totals()
            out.update({name: t[k] for k, name in EVALUATOR_COUNTS.items() if k in t})  # a board has no clocks
        return out
