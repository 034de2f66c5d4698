"""The thesis's genetic algorithm as an ask/tell optimiser.

Selection is the two-stage binary tournament of Fig. 4-14 (section 4.1.3):

1. the population (``P`` evaluated genomes) is shuffled and paired; in each
   pair the fitter genome wins. The ``P/2`` winners go straight into the next
   generation *and* are the parents of ``P/2`` children;
2. the ``P/2`` losers and the ``P/2`` children are shuffled and paired in a
   second binary tournament; its ``P/2`` winners fill the remaining places.

Parents: the winners are shuffled into a ring and child ``i`` is the crossover
of ring neighbours ``i`` (alpha) and ``i+1`` (gamma), then mutated per gene. So
every winner parents exactly two children (the thesis only says the fifty
winners "reproduce fifty children").

The new population is ordered: the ``P/2`` first-stage winners, then the
``P/2`` second-stage winners.

Consequences worth knowing: the best genome always wins its first tournament,
so the best fitness never gets worse (implicit elitism); the survivors keep
their fitness, so after the first generation only the ``P/2`` children need
scoring. Hence:

* the first :meth:`GA.ask` returns the ``P`` random genomes of generation 0;
* every later :meth:`GA.ask` returns the ``P/2`` children of the next
  generation, and the matching :meth:`GA.tell` completes that generation.

Either way one ask/tell is one batch call of the fitness function. Ties in a
tournament go to the first genome of the pair, which the shuffle makes random.
Every random choice comes from one ``np.random.Generator`` (PCG64) seeded by
``seed``, in a fixed order, and :meth:`GA.state_dict` includes its exact state,
so a GA rebuilt with :meth:`GA.from_state` continues identically.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import VpldError
from . import _kernels as _k
from .genome import Genomes, GenomeSpec

__all__ = ["GA", "GA_FORMAT", "Best"]

GA_FORMAT = "vpld-hw.ga/1"


@dataclass(frozen=True)
class Best:
    """The fittest genome seen so far and its fitness."""

    genome: Genomes
    fitness: float


class GA:
    """Two-stage binary tournament GA over an integer :class:`GenomeSpec`."""

    def __init__(
        self,
        spec: GenomeSpec,
        population: int = 100,
        mutation_rate: float = 0.01,
        seed: int = 0,
        maximize: bool = True,
    ) -> None:
        if not isinstance(spec, GenomeSpec):
            raise VpldError(source="GA", field="spec", value=type(spec).__name__, expected="a GenomeSpec")
        if isinstance(population, bool) or not isinstance(population, (int, np.integer)) or population < 4 or population % 2:
            raise VpldError(
                source="GA",
                field="population",
                value=population,
                expected="an even integer >= 4 (genomes are paired in binary tournaments)",
            )
        rate = float(mutation_rate)
        if not 0.0 <= rate <= 1.0:
            raise VpldError(source="GA", field="mutation_rate", value=mutation_rate, expected="a probability in [0, 1]")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise VpldError(source="GA", field="seed", value=seed, expected="a non-negative integer")
        self.spec = spec
        self.population_size = int(population)
        self.mutation_rate = rate
        self.seed = int(seed)
        self.maximize = bool(maximize)
        self.rng = np.random.default_rng(self.seed)
        self.generation = 0
        self.evaluations = 0
        # genomes are kept flat, [n, n_genes] int32, so every operator is one array operation
        self._pop: np.ndarray | None = None
        self._fit: np.ndarray | None = None
        # the first batch to score is the random generation 0
        self._pending: np.ndarray | None = spec.random_flat(self.population_size, self.rng)
        self._winners: np.ndarray | None = None
        self._losers: np.ndarray | None = None
        self._best_row: np.ndarray | None = None
        self._best_fit = 0.0

    def __repr__(self) -> str:
        best = None if self._best_row is None else self._best_fit
        return (
            f"GA(P={self.population_size}, mutation_rate={self.mutation_rate}, seed={self.seed}, "
            f"maximize={self.maximize}, generation={self.generation}, best={best})"
        )

    # ------------------------------------------------------------------ ask / tell

    @property
    def started(self) -> bool:
        """True once generation 0 has been scored."""
        return self._pop is not None

    def ask(self) -> Genomes:
        """The genomes to score next (``P`` at generation 0, then ``P/2`` children).

        Asking again before :meth:`tell` returns the same genomes.
        """
        if self._pending is None:
            self._reproduce()
        assert self._pending is not None
        return self.spec.unflatten(self._pending)

    def ask_flat(self) -> np.ndarray:
        """As :meth:`ask`, in the flat form ``[n, n_genes]`` int32 (``spec.unflatten`` gives the blocks).

        Read-only: the array is the GA's own pending batch.
        """
        if self._pending is None:
            self._reproduce()
        assert self._pending is not None
        return self._pending

    def tell(self, fitness: Any) -> None:
        """Scores of the genomes of the last :meth:`ask`, in the same order."""
        if self._pending is None:
            raise VpldError("tell() without a pending ask()", source="GA", field="fitness")
        n = self._pending.shape[0]
        f = np.asarray(fitness, dtype=np.float64)
        if f.shape != (n,):
            raise VpldError(source="GA", field="fitness.shape", value=tuple(f.shape), expected=f"({n},), one per asked genome")
        if np.isnan(f).any():
            i = int(np.flatnonzero(np.isnan(f))[0])
            raise VpldError("the fitness function returned NaN", source="GA", field=f"fitness[{i}]", expected="a number")
        f = f.copy()
        batch, self._pending = self._pending, None
        self.evaluations += n
        if self._pop is None:
            self._pop, self._fit = batch, f
        else:
            self._second_tournament(batch, f)
            self.generation += 1
        self._remember_best(batch, f)

    # ------------------------------------------------------------------ results

    @property
    def best(self) -> Best:
        if self._best_row is None:
            raise VpldError("no genome has been scored yet", source="GA", field="best")
        return Best({k: v[0] for k, v in self.spec.unflatten(self._best_row[None]).items()}, self._best_fit)

    @property
    def best_fitness(self) -> float:
        if self._best_row is None:
            raise VpldError("no genome has been scored yet", source="GA", field="best")
        return self._best_fit

    @property
    def population(self) -> Genomes:
        """The current scored population (``P`` genomes)."""
        if self._pop is None:
            raise VpldError("generation 0 has not been scored yet", source="GA", field="population")
        return self.spec.unflatten(self._pop)

    @property
    def fitness(self) -> np.ndarray:
        if self._fit is None:
            raise VpldError("generation 0 has not been scored yet", source="GA", field="fitness")
        return self._fit.copy()

    # ------------------------------------------------------------------ operators

    def _score(self, f: np.ndarray) -> np.ndarray:
        """Bigger is better, whichever way the task counts."""
        return f if self.maximize else -f

    def _tournament(self, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shuffle, pair, compare: (winner indices, loser indices), P/2 each."""
        perm = self.rng.permutation(score.shape[0])
        h = score.shape[0] // 2
        winners, losers = np.empty(h, dtype=np.int64), np.empty(h, dtype=np.int64)
        _k.pair(perm, score, winners, losers)
        return winners, losers

    def _reproduce(self) -> None:
        """First tournament, then the winners' children (the next batch to score)."""
        assert self._pop is not None and self._fit is not None
        winners, losers = self._tournament(self._score(self._fit))
        ring = winners[self.rng.permutation(winners.shape[0])]
        children = self.spec.crossover_ring(self._pop, ring, self.rng)
        self._pending = self.spec.mutate_flat(children, self.mutation_rate, self.rng, in_place=True)
        self._winners, self._losers = winners, losers

    def _second_tournament(self, children: np.ndarray, f: np.ndarray) -> None:
        assert self._pop is not None and self._fit is not None
        assert self._winners is not None and self._losers is not None
        # pool = [losers..., children...], shuffled and paired (the draw of the numpy version)
        P = self.population_size
        perm = self.rng.permutation(P)
        new_pop = np.empty_like(self._pop)
        new_fit = np.empty(P)
        _k.second_stage(self._pop, self._fit, self._score(self._fit), self._winners, self._losers,
                        np.ascontiguousarray(children, dtype=np.int32), f, self._score(f), perm, new_pop, new_fit)
        self._pop, self._fit = new_pop, new_fit
        self._winners = self._losers = None

    def _remember_best(self, batch: np.ndarray, f: np.ndarray) -> None:
        score = self._score(f)
        i = int(np.argmax(score))
        if self._best_row is None or score[i] > (self._best_fit if self.maximize else -self._best_fit):
            self._best_row, self._best_fit = batch[i].copy(), float(f[i])

    # ------------------------------------------------------------------ state

    def config(self) -> dict:
        return {
            "population": self.population_size,
            "mutation_rate": self.mutation_rate,
            "seed": self.seed,
            "maximize": self.maximize,
        }

    def state_dict(self) -> dict:
        """Everything needed to continue exactly (JSON-serialisable; exact rng state included)."""

        def arrays(flat: np.ndarray | None) -> dict | None:
            return None if flat is None else {k: v.tolist() for k, v in self.spec.unflatten(flat).items()}

        def ints(a: np.ndarray | None) -> list | None:
            return None if a is None else a.tolist()

        return {
            "format": GA_FORMAT,
            "spec": self.spec.fingerprint,
            "config": self.config(),
            "rng": self.rng.bit_generator.state,
            "generation": self.generation,
            "evaluations": self.evaluations,
            "population": arrays(self._pop),
            "fitness": None if self._fit is None else self._fit.tolist(),
            "pending": arrays(self._pending),
            "winners": ints(self._winners),
            "losers": ints(self._losers),
            "best": None
            if self._best_row is None
            else {"genome": self.spec.to_json(self.best.genome), "fitness": self._best_fit},
        }

    @classmethod
    def from_state(cls, spec: GenomeSpec, state: Mapping[str, Any], *, source: str | None = None) -> GA:
        """Rebuild a GA from :meth:`state_dict` (a foreign or damaged state raises VpldError)."""
        src = source or "GA state"
        if not isinstance(state, Mapping) or state.get("format") != GA_FORMAT:
            got = state.get("format") if isinstance(state, Mapping) else type(state).__name__
            raise VpldError("not a GA state", source=src, field="format", value=got, expected=repr(GA_FORMAT))
        if state.get("spec") != spec.fingerprint:
            raise VpldError(
                "the state belongs to a different genome spec",
                source=src,
                field="spec",
                value=state.get("spec"),
                expected=spec.fingerprint,
            )
        try:
            cfg = state["config"]
            ga = cls(spec, cfg["population"], cfg["mutation_rate"], cfg["seed"], cfg["maximize"])
            ga.load_state(state, source=src)
        except VpldError as err:
            raise err.located(src) from None
        except (KeyError, TypeError) as err:
            raise VpldError(f"damaged GA state ({type(err).__name__}: {err})", source=src) from None
        return ga

    def load_state(self, state: Mapping[str, Any], *, source: str | None = None) -> None:
        """Replace this GA's state with ``state``, which must be for the same spec and config."""
        src = source or "GA state"
        if not isinstance(state, Mapping) or state.get("format") != GA_FORMAT:
            got = state.get("format") if isinstance(state, Mapping) else type(state).__name__
            raise VpldError("not a GA state", source=src, field="format", value=got, expected=repr(GA_FORMAT))
        if state.get("spec") != self.spec.fingerprint:
            raise VpldError(
                "the state belongs to a different genome spec",
                source=src,
                field="spec",
                value=state.get("spec"),
                expected=self.spec.fingerprint,
            )
        cfg = state.get("config")
        if not isinstance(cfg, Mapping):
            raise VpldError(source=src, field="config", value=cfg, expected="a table")
        for key, want in self.config().items():
            if cfg.get(key) != want:
                raise VpldError(
                    "the state belongs to a GA with another configuration",
                    source=src,
                    field=f"config.{key}",
                    value=cfg.get(key),
                    expected=repr(want),
                )
        P = self.population_size
        try:
            rng = np.random.Generator(np.random.PCG64())
            rng.bit_generator.state = state["rng"]
            generation = int(state["generation"])
            evaluations = int(state["evaluations"])
            pop = self._genomes(state["population"], P, src, "population")
            fit = None if state["fitness"] is None else np.asarray(state["fitness"], dtype=np.float64)
            pending = self._genomes(state["pending"], None, src, "pending")
            winners = None if state["winners"] is None else np.asarray(state["winners"], dtype=np.int64)
            losers = None if state["losers"] is None else np.asarray(state["losers"], dtype=np.int64)
            best_s = state["best"]
            best_row, best_fit = None, 0.0
            if best_s is not None:
                g = self.spec.from_json(best_s["genome"], source=f"{src}: best")
                best_row = self.spec.flatten({k: v[None] for k, v in g.items()})[0]
                best_fit = float(best_s["fitness"])
        except VpldError:
            raise
        except (KeyError, TypeError, ValueError) as err:
            raise VpldError(f"damaged GA state ({type(err).__name__}: {err})", source=src) from None
        # the pieces must fit together, or the run would continue from nonsense
        if (pop is None) != (fit is None) or (fit is not None and fit.shape != (P,)):
            raise VpldError("population and fitness do not match", source=src, field="fitness")
        if pop is None and (pending is None or pending.shape[0] != P):
            raise VpldError("generation 0 must be pending before it is scored", source=src, field="pending")
        if pop is not None and pending is not None:
            for name, a in ((("winners"), winners), ("losers", losers)):
                if a is None or a.shape != (P // 2,) or (a < 0).any() or (a >= P).any():
                    raise VpldError("damaged tournament state", source=src, field=name, expected=f"{P // 2} indices")
            if pending.shape[0] != P // 2:
                raise VpldError("damaged pending children", source=src, field="pending", expected=f"{P // 2} genomes")
        self.rng = rng
        self.generation, self.evaluations = generation, evaluations
        self._pop, self._fit, self._pending = pop, fit, pending
        self._winners, self._losers = (winners, losers) if pending is not None and pop is not None else (None, None)
        self._best_row, self._best_fit = best_row, best_fit

    def _genomes(self, data: Any, n: int | None, src: str, what: str) -> np.ndarray | None:
        if data is None:
            return None
        if not isinstance(data, Mapping):
            raise VpldError(source=src, field=what, value=type(data).__name__, expected="genome arrays")
        g = self.spec.check({k: np.asarray(v) for k, v in data.items()}, source=f"{src}: {what}")
        flat = self.spec.flatten(g)
        if n is not None and flat.shape[0] != n:
            raise VpldError(source=src, field=what, value=flat.shape[0], expected=f"{n} genomes")
        return flat
