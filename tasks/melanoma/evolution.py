"""Evolving a melanoma classifier (section 5.2.5): GA runs with train and test accuracy per generation.

One run: population 100, two-stage binary tournament, 0.5 % mutation, 1000
generations (task.toml [ga]); it stops early only at 100 % training accuracy,
the most the fitness can reach. After every generation the best individual's
training accuracy (its fitness) and test accuracy are recorded (Fig. 5-21,
5-23). "Generations to evolve" and "time to evolve" (tables 5-12, 5-13) are
the generation, and the time, at which the run's final best training accuracy
was first reached; the thesis's mean of 707-758 of 1000 generations only fits
that reading.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...evolve import GA, RunResult, RunsResult, summarize
from ...interrupt import hook
from .classifiers import confusion
from .dataset import Dataset
from .fastfit import Scorer

__all__ = ["MelanomaRun", "evolve_run", "evolve_runs", "melanoma_summary"]


@dataclass
class MelanomaRun(RunResult):
    test_accuracy_per_generation: list = field(default_factory=list)
    seconds_per_generation: list = field(default_factory=list)
    generation_of_best: int = 0
    seconds_to_best: float = 0.0
    cpu_seconds: float = 0.0  # process time of the run (the machine is shared: wall time includes waiting)
    train_accuracy: float = 0.0
    test_accuracy: float = 0.0
    train_confusion: dict = field(default_factory=dict)
    test_confusion: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = super().to_json()
        d["train_accuracy_per_generation"] = d["best_fitness_per_generation"]
        d.update(test_accuracy_per_generation=self.test_accuracy_per_generation,
                 seconds_per_generation=self.seconds_per_generation, generation_of_best=self.generation_of_best,
                 seconds_to_best=self.seconds_to_best, cpu_seconds=self.cpu_seconds, train_accuracy=self.train_accuracy,
                 test_accuracy=self.test_accuracy, train_confusion=self.train_confusion,
                 test_confusion=self.test_confusion)
        return d


def evolve_run(clf, data: Dataset, ev, seed: int, *, generations: int, population: int, mutation_rate: float,
               fused: bool | None = None, progress: Callable | None = None) -> MelanomaRun:
    train = Scorer(clf, data.x_train, data.y_train, ev, fused=fused)
    test = Scorer(clf, data.x_test, data.y_test, ev, fused=False)  # one genome when the best changes
    ga = GA(clf.spec, population=population, mutation_rate=mutation_rate, seed=seed, maximize=True)
    train_hist: list[float] = []
    test_hist: list[float] = []
    secs: list[float] = []
    best_flat = None
    test_acc = 0.0
    t0 = time.perf_counter()
    c0 = time.process_time()
    while True:
        ga.tell(train.fitness(ga.ask_flat()))
        if not train_hist or ga.best_fitness > train_hist[-1]:
            best_flat = clf.spec.flatten({k: v[None] for k, v in ga.best.genome.items()})
            test_acc = float(test.fitness(best_flat)[0])
        train_hist.append(float(ga.best_fitness))
        test_hist.append(test_acc)
        secs.append(time.perf_counter() - t0)
        hook("evolve.generation", seed=seed, generation=ga.generation)  # test-only (vpld_hw.interrupt)
        if progress is not None:
            progress(ga.generation, train_hist[-1], test_acc)
        if ga.generation >= generations or ga.best_fitness >= 1.0:
            break
    cpu = time.process_time() - c0
    g_best = int(np.argmax(np.asarray(train_hist) >= train_hist[-1]))
    assert best_flat is not None
    cm = {}
    for name, sc in (("train", train), ("test", test)):
        cm[name] = confusion(sc.outputs(best_flat)[0] > clf.threshold, sc.y)
    return MelanomaRun(
        seed=int(seed), generations=ga.generation, seconds=secs[-1], solved=bool(ga.best_fitness >= 1.0),
        best_fitness=float(ga.best_fitness), best_fitness_per_generation=train_hist, best_genome=ga.best.genome,
        evaluations=ga.evaluations, test_accuracy_per_generation=test_hist, seconds_per_generation=secs,
        generation_of_best=g_best, seconds_to_best=secs[g_best], cpu_seconds=cpu, train_accuracy=train_hist[-1],
        test_accuracy=test_hist[-1], train_confusion=cm["train"], test_confusion=cm["test"])


def _stats(values) -> dict:
    a = np.asarray(values, dtype=np.float64)
    if a.size == 0:
        return {"mean": None, "median": None, "cv": None, "min": None, "max": None}
    cv = float(a.std(ddof=1) / a.mean()) if a.size > 1 and a.mean() != 0 else None
    return {"mean": float(a.mean()), "median": float(np.median(a)), "cv": cv, "min": float(a.min()),
            "max": float(a.max())}


def melanoma_summary(runs: list[MelanomaRun]) -> dict:
    """Tables 5-12 to 5-15 over all runs (accuracies in %), beside the GA summary."""
    return {
        "generations_to_best": _stats([r.generation_of_best for r in runs]),
        "seconds_to_best": _stats([r.seconds_to_best for r in runs]),
        "seconds_per_run": _stats([r.seconds for r in runs]),
        "train_accuracy_percent": _stats([100 * r.train_accuracy for r in runs]),
        "test_accuracy_percent": _stats([100 * r.test_accuracy for r in runs]),
        "statistics_over": "all runs (CV with ddof = 1)",
    }


def evolve_runs(clf, data: Dataset, ev, seeds: list[int], *, generations: int, population: int,
                mutation_rate: float, fused: bool | None = None, progress: Callable | None = None) -> RunsResult:
    runs = []
    for i, seed in enumerate(seeds):
        def report(g, tr, te, i=i, seed=seed):
            if progress is not None:
                progress(i, seed, g, tr, te)

        runs.append(evolve_run(clf, data, ev, seed, generations=generations, population=population,
                               mutation_rate=mutation_rate, fused=fused, progress=report))
    summary = {**summarize(runs), "melanoma": melanoma_summary(runs)}
    return RunsResult(runs, summary, clf.spec, {"population": population, "mutation_rate": mutation_rate,
                                                "max_generations": generations})
