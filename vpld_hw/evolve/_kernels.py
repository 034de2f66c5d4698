"""numba kernels of the GA operators (the arithmetic only; every random draw stays in numpy).

The GA's random stream is unchanged by these kernels: the caller draws exactly
what the numpy implementation drew (``rng.permutation``, ``rng.random``,
``rng.integers``) in the same order and passes the draws in; the kernels only
replace the dozen small numpy passes per generation (``where``, fancy
indexing, ``nonzero``, ``roll``, ``concatenate``) that cost more than the
draws themselves at P = 100 (measured: ~0.13 ms -> ~0.03 ms per generation).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "apply_mutation",
    "crossover_segments",
    "mutation_sites",
    "pair",
    "second_stage",
]


@njit(cache=True, nogil=True)
def pair(perm, score, winners, losers):
    """Binary tournament over the shuffled ``perm``: pair k is (perm[2k], perm[2k+1]); ties to the first."""
    for k in range(winners.shape[0]):
        a = perm[2 * k]
        b = perm[2 * k + 1]
        if score[a] >= score[b]:
            winners[k] = a
            losers[k] = b
        else:
            winners[k] = b
            losers[k] = a


@njit(cache=True, nogil=True)
def _cut(u, cut, L):
    """How many leading genes of a segment of length L come from alpha, for its draw u: a cut
    segment cuts at 1 + floor(u (L-1)) (in 1..L-1); an uncut one is whole from alpha (u < 0.5)
    or from gamma (same float arithmetic as the per-gene select this replaced)."""
    if cut:
        return int(1.0 + np.floor(u * (L - 1)))
    return L if u < 0.5 else 0


@njit(cache=True, nogil=True)
def crossover_segments(pop_a, rows_a, pop_g, rows_g, u, seg_cut, seg_len, seg_start, out):
    """Child i from alpha pop_a[rows_a[i]] and gamma pop_g[rows_g[i]], segment by segment.

    Segments are contiguous runs of the flat genome (gene ``seg_start[s] + k`` is
    at position ``k`` of segment ``s``); each is two copies instead of a per-gene
    select through segment/position tables (0.56 -> 0.33 ms per generation for the
    6006-gene ANN 35-52-78). tests/test_evolve_kernels.py holds it equal to the
    numpy operator, offspring and rng state.
    """
    n = rows_a.shape[0]
    S = seg_len.shape[0]
    for i in range(n):
        a = pop_a[rows_a[i]]
        g = pop_g[rows_g[i]]
        o = out[i]
        for s in range(S):
            L = seg_len[s]
            st = seg_start[s]
            if L == 1:  # a FE / bias gene: never cut, from alpha when u < 0.5 (no loop to set up)
                o[st] = a[st] if u[i, s] < 0.5 else g[st]
                continue
            c = _cut(u[i, s], seg_cut[s], L)
            for k in range(st, st + c):
                o[k] = a[k]
            for k in range(st + c, st + L):
                o[k] = g[k]


@njit(cache=True, nogil=True)
def mutation_sites(draws, rate, rows, cols):
    """Row-major positions where draws < rate (as np.nonzero); returns their count."""
    n, G = draws.shape
    c = 0
    for i in range(n):
        for g in range(G):
            if draws[i, g] < rate:
                rows[c] = i
                cols[c] = g
                c += 1
    return c


@njit(cache=True, nogil=True)
def apply_mutation(out, rows, cols, values):
    for k in range(values.shape[0]):
        out[rows[k], cols[k]] = values[k]


@njit(cache=True, nogil=True)
def second_stage(pop, fit, score, winners, losers, children, cfit, cscore, perm, new_pop, new_fit):
    """New population: the first-stage winners, then the winners of the losers-vs-children tournament.

    The pool is [losers..., children...] (index < h: a loser, else a child), shuffled by perm.
    """
    h = winners.shape[0]
    G = pop.shape[1]
    for k in range(h):
        w = winners[k]
        for g in range(G):
            new_pop[k, g] = pop[w, g]
        new_fit[k] = fit[w]
    for k in range(h):
        a = perm[2 * k]
        b = perm[2 * k + 1]
        sa = score[losers[a]] if a < h else cscore[a - h]
        sb = score[losers[b]] if b < h else cscore[b - h]
        j = a if sa >= sb else b
        if j < h:
            src = losers[j]
            for g in range(G):
                new_pop[h + k, g] = pop[src, g]
            new_fit[h + k] = fit[src]
        else:
            for g in range(G):
                new_pop[h + k, g] = children[j - h, g]
            new_fit[h + k] = cfit[j - h]
