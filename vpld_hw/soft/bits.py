"""Bit-parallel packing: 64 samples per uint64 word (sample 64*w + j is bit j of word w)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pack_samples", "unpack_samples", "words_for"]


def words_for(n_samples: int) -> int:
    return max(1, -(-n_samples // 64))


@njit(cache=True, nogil=True)
def _pack(x, rows):
    n, m = x.shape
    for i in range(n):
        w = i >> 6
        bit = np.uint64(1) << np.uint64(i & 63)
        for j in range(m):
            if x[i, j] != 0:
                rows[j, w] |= bit


@njit(cache=True, nogil=True)
def _unpack(words, n, y):
    # sample-major loop: the writes to y[p, i, :] are contiguous
    P, m, W = words.shape
    for p in range(P):
        for i in range(n):
            w = i >> 6
            b = np.uint64(i & 63)
            for j in range(m):
                y[p, i, j] = np.uint8((words[p, j, w] >> b) & np.uint64(1))


def pack_samples(x: np.ndarray) -> np.ndarray:
    """[N, m] of 0/1 -> [m, W] uint64 rows."""
    rows = np.zeros((x.shape[1], words_for(x.shape[0])), dtype=np.uint64)
    _pack(np.ascontiguousarray(x), rows)
    return rows


def unpack_samples(words: np.ndarray, n: int) -> np.ndarray:
    """[P, m, W] uint64 -> [P, n, m] uint8 of 0/1."""
    y = np.empty((words.shape[0], n, words.shape[1]), dtype=np.uint8)
    _unpack(words, n, y)
    return y
