"""The GA's numba operators against plain numpy versions of the same operators (issue 8: speed).

The crossover kernel copies whole segments and the mutation works in place;
both must give exactly the offspring *and* leave exactly the rng state that the
plain numpy formulation below gives (it is the operator as written before the
kernels: one uniform per child and segment, a per-gene select, one float32 draw
per gene). Checked on many seeds and random specs mixing every crossover kind,
and on whole GA runs (a GA whose reproduction uses the numpy reference).
"""

from __future__ import annotations

import numpy as np
import pytest
from vpld_hw.tasks.charrec.ga import SparseMutationGA, sparse_mutate

from vpld_hw.errors import VpldError
from vpld_hw.evolve import CROSSOVERS, GA, Block, GenomeSpec


def _segments(spec: GenomeSpec):
    """Per gene: its segment and position, per segment: length and whether it is cut (from the blocks)."""
    seg_of, pos, seg_len, seg_cut = [], [], [], []

    def seg(length, cut):
        seg_of.extend([len(seg_len)] * length)
        pos.extend(range(length))
        seg_len.append(length)
        seg_cut.append(cut and length >= 2)

    for b in spec:
        if b.crossover == "parent":
            seg(b.size, False)
        elif b.crossover == "neuron":
            for _ in range(b.shape[0]):
                seg(b.shape[1], False)
        elif b.crossover == "fab-two-part":
            for _ in range(b.shape[0]):
                if b.shape[1] > 1:
                    seg(b.shape[1] - 1, True)
                seg(1, False)
        else:
            per_row = b.size // b.shape[0]
            for r0, r1 in zip(b.rows, b.rows[1:]):
                seg((r1 - r0) * per_row, True)
    return np.array(seg_of), np.array(pos), np.array(seg_len), np.array(seg_cut)


def ref_crossover(spec, alpha, gamma, rng):
    seg_of, pos, seg_len, seg_cut = _segments(spec)
    u = rng.random((alpha.shape[0], seg_len.size))
    cut = np.where(seg_cut, 1.0 + np.floor(u * (seg_len - 1)), np.where(u < 0.5, seg_len, 0.0))
    return np.where(pos[None, :] < cut[:, seg_of], alpha, gamma).astype(np.int32)


def ref_mutate(spec, flat, rate, rng):
    out = np.array(flat, dtype=np.int32)
    draws = rng.random(flat.shape, dtype=np.float32)
    rows, cols = np.nonzero(draws < np.float32(rate))
    if rows.size:
        out[rows, cols] = rng.integers(0, spec.flat_limits[cols]).astype(np.int32)
    return out


def random_spec(rng) -> GenomeSpec:
    blocks = []
    for i in range(int(rng.integers(1, 5))):
        kind = CROSSOVERS[int(rng.integers(len(CROSSOVERS)))]
        rows_n, cols_n = int(rng.integers(1, 9)), int(rng.integers(1, 40))
        limits = rng.integers(1, 300, size=(rows_n, cols_n))
        rows = None
        if kind == "layer-point" and rows_n > 1:
            inner = np.sort(rng.choice(np.arange(1, rows_n), size=int(rng.integers(0, rows_n)), replace=False))
            rows = [0, *inner.tolist(), rows_n]
        blocks.append(Block(f"b{i}", (rows_n, cols_n), limits, kind, rows=rows))
    return GenomeSpec(blocks)


def _state(rng):
    return rng.bit_generator.state["state"]


@pytest.mark.parametrize("seed", range(40))
def test_crossover_and_mutation_equal_the_numpy_operator(seed):
    rng = np.random.default_rng(seed)
    spec = random_spec(rng)
    n = 2 * int(rng.integers(2, 12))
    pop = spec.random_flat(n, rng)
    ring = rng.permutation(n // 2)
    alpha, gamma = pop[ring], pop[np.roll(ring, -1)]
    for s in (seed, seed + 1000):
        r1, r2, r3 = (np.random.default_rng(s) for _ in range(3))
        want = ref_crossover(spec, alpha, gamma, r1)
        got_ring = spec.crossover_ring(pop, ring, r2)
        got_flat = spec.crossover_flat(alpha, gamma, r3)
        assert np.array_equal(got_ring, want) and np.array_equal(got_flat, want)
        assert _state(r1) == _state(r2) == _state(r3)
        for rate in (0.0, 0.01, 0.3, 1.0):
            m1, m2, m3 = (np.random.default_rng(s + 7) for _ in range(3))
            want_m = ref_mutate(spec, want, rate, m1)
            kept = want.copy()
            got_m = spec.mutate_flat(want, rate, m2)
            assert np.array_equal(want, kept)  # not in place: the input is untouched
            inplace = want.copy()
            got_i = spec.mutate_flat(inplace, rate, m3, in_place=True)
            assert got_i is inplace
            assert np.array_equal(got_m, want_m) and np.array_equal(got_i, want_m)
            assert _state(m1) == _state(m2) == _state(m3)


def test_every_crossover_kind_mixes_parents_as_specified():
    """Not only equal to the reference: a cut segment takes a prefix of alpha (1..L-1 genes)."""
    spec = GenomeSpec([Block("w", (6, 9), 1000, "fab-two-part"), Block("n", (3, 5), 1000, "neuron"),
                       Block("l", (4, 3), 1000, "layer-point", rows=[0, 1, 4]), Block("p", (2,), 1000, "parent")])
    alpha = np.zeros((200, spec.n_genes), dtype=np.int32)
    gamma = np.ones((200, spec.n_genes), dtype=np.int32)
    child = spec.unflatten(spec.crossover_flat(alpha, gamma, np.random.default_rng(3)))
    from_alpha = child["w"][:, :, :8] == 0
    k = from_alpha.sum(axis=2)
    assert k.min() == 1 and k.max() == 7  # a cut in 1..m-1, and both ends reached over 1200 rows
    assert (np.diff(from_alpha.astype(int), axis=2) <= 0).all()  # alpha's part is a prefix
    assert set(np.unique(child["w"][:, :, 8])) == {0, 1}
    rows_n = child["n"].reshape(200, 3, 5)
    assert ((rows_n == rows_n[:, :, :1]).all(axis=2)).all()  # a neuron whole from one parent
    layer2 = child["l"][:, 1:].reshape(200, -1)
    assert 1 <= (layer2 == 0).sum(axis=1).min() and (layer2 == 0).sum(axis=1).max() <= 8
    assert ((child["p"] == child["p"][:, :1]).all(axis=1)).all()


def test_mutate_in_place_refuses_a_copy_it_would_need():
    spec = GenomeSpec([Block("w", (2, 3), 10, "neuron")])
    with pytest.raises(VpldError, match="flat"):
        spec.mutate_flat(np.zeros((2, 6), dtype=np.int64), 0.5, np.random.default_rng(0), in_place=True)


class _ReferenceGA(GA):
    """The GA with its reproduction done by the numpy reference operators."""

    def _reproduce(self):
        winners, losers = self._tournament(self._score(self._fit))
        ring = winners[self.rng.permutation(winners.shape[0])]
        children = ref_crossover(self.spec, self._pop[ring], self._pop[np.roll(ring, -1)], self.rng)
        self._pending = ref_mutate(self.spec, children, self.mutation_rate, self.rng)
        self._winners, self._losers = winners, losers


@pytest.mark.parametrize("seed", range(6))
def test_ga_runs_equal_a_ga_on_the_numpy_operators(seed):
    spec = random_spec(np.random.default_rng(100 + seed))
    target = np.random.default_rng(seed).integers(0, 300, spec.n_genes)

    def fitness(flat):
        return -np.abs(flat - target).sum(axis=1).astype(float)

    a, b = GA(spec, 20, 0.05, seed), _ReferenceGA(spec, 20, 0.05, seed)
    for _ in range(30):
        fa, fb = a.ask_flat(), b.ask_flat()
        assert np.array_equal(fa, fb)
        a.tell(fitness(fa))
        b.tell(fitness(fb))
    sa, sb = a.state_dict(), b.state_dict()
    assert sa == sb and a.generation == 29


def test_sparse_mutation_in_place_equals_the_copying_one():
    spec = GenomeSpec([Block("w", (52, 36), 201, "fab-two-part"), Block("o", (78, 53), 201, "fab-two-part")])
    flat = spec.random_flat(50, np.random.default_rng(1))
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    want = sparse_mutate(spec, flat, 0.005, r1)
    same = flat.copy()
    got = sparse_mutate(spec, same, 0.005, r2, in_place=True)
    assert got is same and np.array_equal(got, want) and not np.array_equal(want, flat)
    assert _state(r1) == _state(r2)
    ga = SparseMutationGA(spec, 10, 0.005, 3)
    ga.tell(np.arange(10.0))
    assert ga.ask_flat().shape == (5, spec.n_genes)
