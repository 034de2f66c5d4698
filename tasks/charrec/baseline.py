"""A thesis-style character fitness, kept as the benchmark baseline.

As the thesis's Python scripts did: for each individual in turn, configure the
VPLD, run the per-FAB Python VPLD (:class:`vpld_hw.soft.reference.ReferenceVPLD`,
thesis Fig. 3-4 to 3-7) on each letter, or the ANN with a numpy matrix product
per layer and letter; then group by three, softmax and score eq. 5.1-5.4 in
Python loops. For the VPLDs it computes exactly the fitness of the fast path
(tested); the ANN's numpy products may round differently in the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ...ann import genes_to_values
from ...soft.reference import ReferenceVPLD
from .controllers import VPLD_BLOCK

__all__ = ["baseline_fitness_fn", "letter_fitness"]


def letter_fitness(outputs: list[float], label: int, how: str, k: int, tie: str = "first") -> float:
    """Eq. 5.2-5.4 for one letter's raw outputs, in plain Python (same rules as :mod:`.fitness`)."""
    z = []
    for g in range(len(outputs) // k):
        part = [float(v) for v in outputs[g * k : (g + 1) * k]]
        if how == "max":
            z.append(max(part))
        else:
            acc = 0.0
            for v in part:
                acc += v
            z.append(acc / k)
    m = max(z)
    e = [math.exp(v - m) for v in z]
    s = 0.0
    for v in e:
        s += v
    x = [v / s for v in e]
    G = len(x)
    count = sum(1 for j in range(G) if x[j] >= x[label])
    v = (1.0 - count) / G
    top = x.index(max(x)) == label if tie == "first" else count == 1
    if top:
        v += 0.5
    if x[label] > 1.0 / G:
        v += 0.5
    return v


def baseline_fitness_fn(ctl, x: np.ndarray, labels: np.ndarray):
    k = ctl.cfg.group_size
    labels = [int(v) for v in labels]
    if ctl.kind == "ann":
        names = ctl.net.block_names
        acts = ctl.net.activations
        xs = [np.asarray(row, dtype=np.float64) for row in x]

        def f_ann(genomes: dict) -> np.ndarray:
            n = genomes[names[0]].shape[0]
            out = np.empty(n)
            for p in range(n):
                layers = [genes_to_values(genomes[b][p]) for b in names]
                total = 0.0
                for xi, lab in zip(xs, labels):
                    a = xi
                    for w, act in zip(layers, acts):
                        a = w[:, :-1] @ a + w[:, -1]
                        if act == "relu":
                            a = np.maximum(a, 0.0)
                        elif act == "tanh":
                            a = np.tanh(a)
                    total += letter_fitness(a.tolist(), lab, ctl.how, k, ctl.cfg.tie)
                out[p] = total
            return out

        return f_ann
    ref = ReferenceVPLD(ctl.arch)
    xin = ctl.inputs(x)

    def f(genomes: dict) -> np.ndarray:
        cfgs = genomes[VPLD_BLOCK]
        out = np.empty(cfgs.shape[0])
        for p in range(cfgs.shape[0]):
            y = ref.evaluate(cfgs[p], xin)[0].tolist()
            total = 0.0
            for row, lab in zip(y, labels):
                total += letter_fitness(row, lab, ctl.how, k, ctl.cfg.tie)
            out[p] = total
        return out

    return f
