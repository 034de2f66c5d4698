"""Scoring a GA batch: training accuracy, fused on ``soft``, plain through any other backend.

:class:`Scorer` gives ``fitness(flat) -> [P]`` training accuracies. On the
``soft`` backend it uses a fused path, tested bit-identical to the plain one
(``classifier.outputs`` through the Evaluator):

* D-VPLD: the packed 64-samples-per-word outputs are counted in one numba pass
  (never unpacked);
* F-VPLD and ANN: a first-layer unit (FAB or hidden neuron) depends only on its
  own genes, and after crossover and 0.5 % mutation most of a child's units
  are copies of its parents'. :class:`UnitCache` keeps each unit's outputs on
  the training set keyed by its genes, so only new units are computed; the
  second layer is evaluated from the cached outputs. The F-VPLD computes both
  layers with the software VPLD's own generated kernels (re-targeted at the
  cached rows), the ANN with kernels doing exactly the ANN's float operations
  in the ANN's order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...soft import pack_samples
from ...soft.codegen import kernel_module
from .classifiers import ANNClassifier

__all__ = ["Scorer", "UnitCache"]


class UnitCache:
    """Outputs ``[S]`` of first-layer units keyed by their gene rows.

    Rows are found by a 64-bit hash (vectorised: sorted keys + searchsorted)
    and confirmed by comparing the stored genes, so a hash collision can only
    cost speed, never a wrong value. A slot unused for more than ``keep`` calls
    may be overwritten by a new row.
    """

    def __init__(self, compute, n_samples: int, n_genes: int, capacity: int = 2048, keep: int = 2) -> None:
        self.compute = compute  # rows [m, k] int32 -> values [m, S] float64
        self.vals = np.empty((capacity, n_samples))
        self.rows = np.full((capacity, n_genes), -1, dtype=np.int32)
        self.key = np.zeros(capacity, dtype=np.uint64)
        self.age = np.full(capacity, 1 << 30, dtype=np.int64)
        self.keep = keep
        self.mult = np.random.default_rng(0x5EED).integers(1, 2**63, n_genes, dtype=np.uint64) * 2 + 1
        self._sorted_keys = np.empty(0, dtype=np.uint64)
        self._sorted_slots = np.empty(0, dtype=np.int64)
        self.hits = self.misses = 0

    def _grow(self, need: int) -> None:
        cap = self.vals.shape[0]
        new = max(2 * cap, cap + need)
        self.vals = np.concatenate([self.vals, np.empty((new - cap, self.vals.shape[1]))])
        self.rows = np.concatenate([self.rows, np.full((new - cap, self.rows.shape[1]), -1, dtype=np.int32)])
        self.key = np.concatenate([self.key, np.zeros(new - cap, dtype=np.uint64)])
        self.age = np.concatenate([self.age, np.full(new - cap, 1 << 30, dtype=np.int64)])

    def lookup(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """rows [n, k] int32 -> (values array, [n] row of it holding each unit's outputs)."""
        rows = np.ascontiguousarray(rows, dtype=np.int32)
        h = (rows.astype(np.uint64) * self.mult).sum(axis=1, dtype=np.uint64)  # wraps modulo 2**64
        u, first, inv = np.unique(h, return_index=True, return_inverse=True)
        inv = inv.ravel()
        urows = rows[first]
        if not np.array_equal(urows[inv], rows):  # two different rows with one hash: compute directly
            return self.compute(rows), np.arange(rows.shape[0])
        n_sorted = self._sorted_keys.size
        pos = np.minimum(np.searchsorted(self._sorted_keys, u), max(n_sorted - 1, 0))
        slots = np.full(u.size, -1, dtype=np.int64)
        if n_sorted:
            cand = self._sorted_slots[pos]
            same = (self._sorted_keys[pos] == u) & (self.rows[cand] == urows).all(axis=1)
            slots[same] = cand[same]
        miss = np.flatnonzero(slots < 0)
        self.hits += u.size - miss.size
        self.misses += miss.size
        self.age[slots[slots >= 0]] = 0  # rows hit now are never free for this call's misses
        if miss.size:
            free = np.flatnonzero(self.age > self.keep)
            if free.size < miss.size:
                self._grow(miss.size - free.size)
                free = np.flatnonzero(self.age > self.keep)
            take = free[: miss.size]
            slots[miss] = take
            self.rows[take] = urows[miss]
            self.key[take] = u[miss]
            self.vals[take] = self.compute(urows[miss])
            # an overwritten slot's old key may collide with a new one: keep the newest entry per key
            occ = np.flatnonzero(self.rows[:, 0] >= 0)
            order = occ[np.argsort(self.key[occ], kind="stable")]
            self._sorted_keys = self.key[order]
            self._sorted_slots = order
        self.age += 1
        self.age[slots] = 0
        return self.vals, slots[inv]


@njit(cache=True, nogil=True)
def _dvpld_correct(words, n, labels, threshold):
    """Per configuration: how many of the n samples are classified right (total / 3 > threshold)."""
    P, m, _ = words.shape
    out = np.zeros(P, dtype=np.int64)
    for p in range(P):
        c = 0
        for i in range(n):
            w = i >> 6
            b = np.uint64(i & 63)
            total = 0
            for j in range(m):
                total += np.int64((words[p, j, w] >> b) & np.uint64(1))
            pred = 1 if total / 3.0 > threshold else 0
            if pred == labels[i]:
                c += 1
        out[p] = c
    return out


@njit(cache=True, nogil=True)
def _ann_hidden(w, xt, out):
    """Hidden neurons: w [M, m+1] (weights, bias) decoded, xt [m, S] -> out [M, S] = tanh(b + sum w x), in order."""
    M = w.shape[0]
    m = xt.shape[0]
    S = xt.shape[1]
    acc = np.empty(S)
    for j in range(M):
        for s in range(S):
            acc[s] = w[j, m]
        for i in range(m):
            wi = w[j, i]
            for s in range(S):
                acc[s] += wi * xt[i, s]
        for s in range(S):
            out[j, s] = math.tanh(acc[s])


@njit(cache=True, nogil=True)
def _ann_output_mean(w2, h, slots, out):
    """Output neurons of every genome on the cached hidden rows, then ((o0 + o1) + o2) / 3.

    Per sample the same operations in the same order as the ANN (bias, then
    w_j h_j for j = 0, 1, ...); the loop runs over the samples innermost.
    """
    P, n_out, k = w2.shape
    m = k - 1
    S = h.shape[1]
    acc = np.empty(S)
    for p in range(P):
        for q in range(n_out):
            b = w2[p, q, m]
            for s in range(S):
                acc[s] = b
            for j in range(m):
                wj = w2[p, q, j]
                row = slots[p, j]
                for s in range(S):
                    acc[s] += wj * h[row, s]
            if q == 0:
                for s in range(S):
                    out[p, s] = math.tanh(acc[s])
            else:
                for s in range(S):
                    out[p, s] = out[p, s] + math.tanh(acc[s])
        for s in range(S):
            out[p, s] = out[p, s] / float(n_out)


@njit(cache=True, nogil=True)
def _correct(scores, labels, threshold):
    P, N = scores.shape
    out = np.zeros(P, dtype=np.int64)
    for p in range(P):
        c = 0
        for i in range(N):
            if (1 if scores[p, i] > threshold else 0) == labels[i]:
                c += 1
        out[p] = c
    return out


class Scorer:
    """Training accuracy of GA batches for one classifier on one data set and backend."""

    def __init__(self, clf, x: np.ndarray, y: np.ndarray, ev=None, *, fused: bool | None = None) -> None:
        self.clf = clf
        self.x = clf.encode(x)
        self.y = np.ascontiguousarray(y, dtype=np.int64)
        self.n = int(self.y.shape[0])
        self.ev = ev
        backend = getattr(ev, "backend", "soft") if ev is not None else "soft"
        can = backend == "soft" and (isinstance(clf, ANNClassifier) or len(clf.arch.layers) == 2 or clf.kind == "dvpld")
        self.fused = can if fused is None else (fused and can)
        if self.fused:
            self._setup()

    # ---------------------------------------------------------------- plain path

    def outputs(self, flat: np.ndarray) -> np.ndarray:
        return self.clf.outputs(self.ev, flat, self.x)

    def correct_plain(self, flat: np.ndarray) -> np.ndarray:
        return _correct(np.ascontiguousarray(self.outputs(flat), dtype=np.float64), self.y, float(self.clf.threshold))

    # ---------------------------------------------------------------- fused path

    def _setup(self) -> None:
        clf = self.clf
        if isinstance(clf, ANNClassifier):
            xt = np.ascontiguousarray(self.x.T)
            m = self.x.shape[1]
            self._h = clf.net.layers[0]
            self._k1 = (m + 1) * self._h

            def hidden(rows: np.ndarray) -> np.ndarray:
                out = np.empty((rows.shape[0], xt.shape[1]))
                _ann_hidden((rows.astype(np.float64) - 100) / 100.0, xt, out)
                return out

            self.cache = UnitCache(hidden, self.n, m + 1)
        elif clf.kind == "dvpld":
            self._xr = pack_samples(self.x)
        else:
            a = clf.arch
            self._run = kernel_module(a.table).run_f64
            self._x_rows = np.ascontiguousarray(self.x.T)
            self._l1 = a.layers[0]
            base_limit = a.field_limits[: self._l1, : a.muxes]
            if (base_limit != a.inputs).any() or (a.field_limits[self._l1 :, : a.muxes] != self._l1).any():
                self.fused = False  # mux codes that could be out of range: leave it to the Evaluator
                return
            x_rows, run = self._x_rows, self._run

            def fabs(rows: np.ndarray) -> np.ndarray:
                M = rows.shape[0]
                src = np.tile(np.array([1, a.inputs], dtype=np.int32), (M, 1))
                out = np.empty((1, x_rows.shape[1], M))
                run(np.ascontiguousarray(rows[None]), src, np.array([0, M], dtype=np.int64), x_rows, out)
                return np.ascontiguousarray(out[0].T)

            self.cache = UnitCache(fabs, self.n, a.muxes + 1)

    def scores_fused(self, flat: np.ndarray) -> np.ndarray:
        """F-VPLD / ANN: the classifier outputs [P, N] by the fused path (equal to :meth:`outputs`)."""
        clf = self.clf
        P = flat.shape[0]
        if isinstance(clf, ANNClassifier):
            g = np.ascontiguousarray(flat, dtype=np.int32)
            vals, slots = self.cache.lookup(g[:, : self._k1].reshape(P * self._h, -1))
            w2 = (g[:, self._k1 :].reshape(P, clf.net.layers[1], self._h + 1).astype(np.float64) - 100) / 100.0
            scores = np.empty((P, self.n))
            _ann_output_mean(w2, vals, slots.reshape(P, self._h), scores)
            return scores
        cfg = clf.configs(flat)
        l1 = self._l1
        vals, slots = self.cache.lookup(cfg[:, :l1, :].reshape(P * l1, -1))
        used, inv = np.unique(slots, return_inverse=True)
        x2 = np.ascontiguousarray(vals[used])
        cfg2 = np.ascontiguousarray(cfg[:, l1:, :])
        n2 = cfg2.shape[1]
        row_of = inv.reshape(P, l1)  # genome p's layer-1 FAB v is row row_of[p, v] of x2
        k = clf.arch.muxes
        cfg2[:, :, :k] = np.take_along_axis(row_of, cfg2[:, :, :k].reshape(P, -1), axis=1).reshape(P, n2, k)
        src = np.tile(np.array([1, used.size], dtype=np.int32), (P * n2, 1))
        out = np.empty((1, self.n, P * n2))
        self._run(cfg2.reshape(1, P * n2, k + 1), src, np.array([0, P * n2], dtype=np.int64), x2, out)
        return np.ascontiguousarray(_mean(out[0].reshape(self.n, P, n2).transpose(1, 0, 2)))

    def _correct_fused(self, flat: np.ndarray) -> np.ndarray:
        clf = self.clf
        thr = float(clf.threshold)
        if clf.kind == "dvpld":
            return _dvpld_correct(self.ev.evaluate_words(clf.configs(flat), self._xr), self.n, self.y, thr)
        return _correct(self.scores_fused(flat), self.y, thr)

    # ---------------------------------------------------------------- API

    def correct(self, flat: np.ndarray) -> np.ndarray:
        """[P] number of training samples classified right."""
        return self._correct_fused(flat) if self.fused else self.correct_plain(flat)

    def fitness(self, flat: np.ndarray) -> np.ndarray:
        """Eq. 5.21: training accuracy in [0, 1]."""
        return self.correct(flat) / float(self.n)


def _mean(y: np.ndarray) -> np.ndarray:
    from .classifiers import _mean3

    return _mean3(y)
