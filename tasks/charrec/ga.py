"""The thesis's GA with the per-gene mutation drawn sparsely (same distribution, fewer draws).

:class:`vpld_hw.evolve.GA` mutates each gene with probability ``rate`` by drawing
one uniform number per gene. The ANN 35-52-78 has 6006 genes, so that is 300,000
draws per generation for 1,500 mutations, and it was the largest cost of an ANN
generation here (0.45 of ~4 ms). Independent per-gene Bernoulli(rate) trials are
exactly the same as drawing the number of mutated genes K ~ Binomial(n_genes x
children, rate) and then K distinct sites uniformly, which is what
:class:`SparseMutationGA` does (then, as before, a new value uniform in the
gene's range). Selection and crossover are the base class's, draw for draw. The
random stream differs from the base GA, so its configuration carries
``mutation = "sparse"`` and a checkpoint of one cannot resume the other.
"""

from __future__ import annotations

import numpy as np

from ...evolve import GA
from ...evolve.genome import GenomeSpec

__all__ = ["SparseMutationGA", "sparse_mutate"]


def sparse_mutate(
    spec: GenomeSpec, flat: np.ndarray, rate: float, rng: np.random.Generator, *, in_place: bool = False
) -> np.ndarray:
    """Per-gene mutation of ``[n, n_genes]`` with probability ``rate``, drawn sparsely.

    A new array, or with ``in_place`` ``flat`` itself (C-contiguous int32) changed and returned.
    """
    out = flat if in_place else np.array(flat, dtype=np.int32, order="C")
    assert out.dtype == np.int32 and out.flags.c_contiguous
    total = out.size
    k = int(rng.binomial(total, rate))
    if k:
        sites = np.sort(rng.choice(total, size=k, replace=False))
        cols = sites % out.shape[1]
        out.reshape(-1)[sites] = rng.integers(0, spec.flat_limits[cols]).astype(np.int32)
    return out


class SparseMutationGA(GA):
    """:class:`vpld_hw.evolve.GA` with :func:`sparse_mutate` as its mutation."""

    def config(self) -> dict:
        return {**super().config(), "mutation": "sparse"}

    def _reproduce(self) -> None:
        # GA._reproduce with the mutation swapped (same tournament and crossover draws)
        assert self._pop is not None and self._fit is not None
        winners, losers = self._tournament(self._score(self._fit))
        ring = winners[self.rng.permutation(winners.shape[0])]
        children = self.spec.crossover_ring(self._pop, ring, self.rng)
        # the children are a fresh array: mutated in place (no 1.2 MB copy per generation for the ANN)
        self._pending = sparse_mutate(self.spec, children, self.mutation_rate, self.rng, in_place=True)
        self._winners, self._losers = winners, losers
