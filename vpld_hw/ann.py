"""The ANN baseline: a fully connected feed-forward network with quantised weights.

As in the thesis (sections 4.1.7-4.1.8, 4.2.4, 5.x): every weight and bias is
one of the 201 values -1.00, -0.99, ..., 1.00. The GA sees them as integer
genes ``g`` in ``0 .. 200`` with value ``(g - 100) / 100``, so the ANN is evolved
by the same integer GA as the VPLD (search space eq. 4.34: ``201 ** genes``).

Genome (Fig. 4-25 / 4-26): one 2-D block per layer, ``[neurons, inputs + 1]``,
row ``j`` = neuron ``j``'s weights for inputs ``1 .. m`` then its bias. Layer
``l`` computes ``y = act_l(W x + b)``; the last layer's output is multiplied by
``output_scale`` (the hexapod's ``g(y) = 15 tanh(y)``, eq. 4.33).

Activations: ``tanh``, ``relu``, ``sigmoid`` (``1 / (1 + e^-x)``) and
``linear``, chosen per layer.

Crossover of the blocks (``ANN.spec(crossover=...)``): the thesis's hexapod
ANN uses single-point crossover per layer array (Fig. 4-27): ``layer-point``,
the default; the 2WD ANN a two-part crossover per neuron (weights sliced,
bias from either parent, Fig. 4-51): ``fab-two-part``; ``neuron`` takes each
neuron whole from either parent.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from .errors import VpldError
from .evolve.genome import Block, Genomes, GenomeSpec

__all__ = ["ACTIVATIONS", "ANN", "GENE_LIMIT", "genes_to_values", "tanh", "values_to_genes"]

ACTIVATIONS = ("linear", "tanh", "relu", "sigmoid")
GENE_LIMIT = 201  # -1.00 .. 1.00 in steps of 0.01
_ZERO = 100  # the gene of value 0.0


def genes_to_values(genes: Any) -> np.ndarray:
    """Integer genes 0..200 -> weights -1.00..1.00 (exactly the kernel's ``(g - 100) / 100``)."""
    return (np.asarray(genes, dtype=np.float64) - _ZERO) / 100.0


def values_to_genes(values: Any) -> np.ndarray:
    """Weights in [-1, 1] -> the nearest genes (values outside are clipped)."""
    v = np.clip(np.asarray(values, dtype=np.float64), -1.0, 1.0)
    return (np.rint(v * 100.0) + _ZERO).astype(np.int32)


# tanh, computed here rather than by the C library's: the same bits on every machine
# and libm (glibc's, macOS's and numpy's SIMD tanh differ in the last bits, which
# would make seeded ANN runs machine-dependent), and no call: numba inlines it and
# vectorises a loop of them (4-5 ns a value here against libm's 14-24 ns; the 2WD
# ANN spends its time in 34 tanh per robot step). Within 4 ulp of glibc's tanh,
# equal to it for ~90 % of arguments, monotone (tests/test_ann.py sweeps it).
# Method: E = e^2|x| - 1 = 2^k (1 + p(r)) - 1 with 2|x| = k ln2 + r, |r| <= ln2 / 2,
# p the degree-14 Taylor polynomial of e^r - 1 (error < 2^-56 relative there);
# k = 0 for |x| < ln2 / 4 keeps E = p(r) free of cancellation near 0;
# tanh|x| = E / (E + 2) = 1 - 2 / (E + 2).
_LN2_HI = 0.6931467056274414  # ln 2 rounded to 21 bits: k * _LN2_HI is exact for k < 2^32
_LN2_LO = 4.7493250390316726e-07  # ln 2 - _LN2_HI
_INV_LN2 = 1.4426950408889634
_TANH_ONE = 19.5  # tanh(x) rounds to exactly 1.0 beyond 19.06
_C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11, _C12, _C13, _C14 = (1.0 / math.factorial(n) for n in range(2, 15))


@njit(cache=True, nogil=True, error_model="numpy")
def tanh(x):
    """tanh(x) in float64, the project's one definition (branch-free, so loops of it vectorise)."""
    a = abs(x)
    a = _TANH_ONE if a > _TANH_ONE else a  # noqa: FURB136 (min() would not keep NaN, nor vectorise)
    y = a + a
    k = np.int64(y * _INV_LN2 + 0.5)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = r * (1.0 + r * (_C2 + r * (_C3 + r * (_C4 + r * (_C5 + r * (_C6 + r * (_C7 + r * (
        _C8 + r * (_C9 + r * (_C10 + r * (_C11 + r * (_C12 + r * (_C13 + r * _C14)))))))))))))
    s = float(np.int64(1) << (k & 63))  # 2^k, exact (k <= 56; a NaN's k is masked, r carries the NaN)
    e = s * p + (s - 1.0)
    # one division: E / (E + 2) for |x| < 0.52 (k < 2) keeps the relative accuracy near 0;
    # above, 1 - 2 / (E + 2) stays monotone up to saturation (E / (E + 2) wobbles by an ulp)
    d = (e if k < 2 else 2.0) / (e + 2.0)
    t = d if k < 2 else 1.0 - d
    return math.copysign(t, x)


@njit(cache=True, nogil=True)
def activate(act, acc):
    """Activation ``ACTIVATIONS[act]`` of one value (kernels that must equal the ANN bit for bit call this)."""
    if act == 1:
        return tanh(acc)
    if act == 2:
        return max(0.0, acc)
    if act == 3:
        return 1.0 / (1.0 + math.exp(-acc))
    return acc


@njit(cache=True, nogil=True)
def _layer(x, g, act, scale, out):
    """out[p, s, j] = scale * act(sum_i W[p, j, i] x[p, s, i] + b[p, j]); W, b decoded from genes g."""
    P, N, m = x.shape
    n = g.shape[1]
    for p in range(P):
        for s in range(N):
            for j in range(n):
                acc = (g[p, j, m] - 100) / 100.0
                for i in range(m):
                    acc += ((g[p, j, i] - 100) / 100.0) * x[p, s, i]
                out[p, s, j] = scale * activate(act, acc)


@dataclass(frozen=True)
class ANN:
    """A feed-forward network: ``inputs`` -> ``layers[0]`` -> ... -> ``layers[-1]`` outputs."""

    inputs: int
    layers: tuple[int, ...]
    activations: tuple[str, ...]
    output_scale: float = 1.0
    name: str = "ann"

    def __init__(
        self,
        inputs: int,
        layers: Sequence[int],
        activations: str | Sequence[str] = "tanh",
        output_scale: float = 1.0,
        name: str = "ann",
    ) -> None:
        src = f"ANN {name!r}"
        if isinstance(inputs, bool) or not isinstance(inputs, (int, np.integer)) or inputs < 1:
            raise VpldError(source=src, field="inputs", value=inputs, expected="a positive integer")
        if isinstance(layers, (int, np.integer)):
            layers = (int(layers),)
        layers = tuple(layers)
        if not layers or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 for n in layers):
            raise VpldError(source=src, field="layers", value=layers, expected="neurons per layer, positive integers")
        acts = (activations,) * len(layers) if isinstance(activations, str) else tuple(activations)
        if len(acts) != len(layers):
            raise VpldError(
                source=src, field="activations", value=acts, expected=f"one activation or {len(layers)} (one per layer)"
            )
        for i, a in enumerate(acts):
            if a not in ACTIVATIONS:
                raise VpldError(
                    source=src, field=f"activations[{i}]", value=a, expected="one of " + ", ".join(ACTIVATIONS)
                )
        scale = float(output_scale)
        if not math.isfinite(scale):
            raise VpldError(source=src, field="output_scale", value=output_scale, expected="a finite number")
        if not isinstance(name, str) or not name:
            raise VpldError(source=src, field="name", value=name, expected="a non-empty string")
        object.__setattr__(self, "inputs", int(inputs))
        object.__setattr__(self, "layers", tuple(int(n) for n in layers))
        object.__setattr__(self, "activations", acts)
        object.__setattr__(self, "output_scale", scale)
        object.__setattr__(self, "name", name)

    @classmethod
    def parse(cls, text: str, activations: str | Sequence[str] = "tanh", **kw: Any) -> ANN:
        """``"2-2-3"`` (inputs-hidden...-outputs, the thesis's naming) -> ANN."""
        try:
            sizes = [int(t) for t in str(text).split("-")]
        except ValueError:
            sizes = []
        if len(sizes) < 2:
            raise VpldError(source="ANN", field="architecture", value=text, expected="'inputs-...-outputs', e.g. '2-2-3'")
        return cls(sizes[0], sizes[1:], activations, **kw)

    # ------------------------------------------------------------------ structure

    @property
    def outputs(self) -> int:
        return self.layers[-1]

    @property
    def layer_inputs(self) -> tuple[int, ...]:
        return (self.inputs,) + self.layers[:-1]

    @property
    def block_names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}.L{i + 1}" for i in range(len(self.layers)))

    @property
    def shapes(self) -> tuple[tuple[int, int], ...]:
        """Per layer ``(neurons, inputs + 1)``: one row per neuron, weights then bias."""
        return tuple((n, m + 1) for n, m in zip(self.layers, self.layer_inputs))

    def spec(self, crossover: str = "layer-point") -> GenomeSpec:
        """The genome: one block per layer, genes 0..200."""
        return GenomeSpec(
            Block(name, shape, np.full(shape, GENE_LIMIT), crossover)
            for name, shape in zip(self.block_names, self.shapes)
        )

    @property
    def search_space_log10(self) -> float:
        """log10 of eq. 4.34: 201 ** (all weights and biases)."""
        return sum(n * k for n, k in self.shapes) * math.log10(GENE_LIMIT)

    def __str__(self) -> str:
        return "-".join(str(n) for n in (self.inputs, *self.layers))

    def decode(self, genome: Mapping[str, Any]) -> list[tuple[np.ndarray, np.ndarray]]:
        """One genome -> per layer ``(W [neurons, inputs], b [neurons])`` as floats."""
        out = []
        for name in self.block_names:
            v = genes_to_values(genome[name])
            out.append((v[:, :-1], v[:, -1]))
        return out

    # ------------------------------------------------------------------ evaluation

    def evaluate(self, genomes: Mapping[str, Any], inputs: Any, *, check: bool = True) -> np.ndarray:
        """genomes (``P`` per block), inputs ``[N, inputs]`` (or ``[P, N, inputs]``) -> ``[P, N, outputs]``."""
        src = f"ANN {self.name!r}"
        if check:
            g = self.spec().check({k: genomes[k] for k in self.block_names if k in genomes}, source=src)
        else:
            g = {k: np.ascontiguousarray(genomes[k], dtype=np.int32) for k in self.block_names}
        P = g[self.block_names[0]].shape[0]
        x = np.asarray(inputs, dtype=np.float64)
        if x.ndim == 2 and x.shape[1] == self.inputs:
            # the same input vectors for every genome: a zero-stride view, no copy
            x = np.broadcast_to(x, (P, *x.shape))
        elif not (x.ndim == 3 and x.shape[0] == P and x.shape[2] == self.inputs):
            raise VpldError(
                source=src,
                field="inputs.shape",
                value=tuple(np.shape(inputs)),
                expected=f"[N, {self.inputs}] or [{P}, N, {self.inputs}]",
            )
        if check and not np.isfinite(x).all():
            raise VpldError(source=src, field="inputs", expected="finite numbers")
        last = len(self.layers) - 1
        for i, name in enumerate(self.block_names):
            out = np.empty((P, x.shape[1], self.layers[i]), dtype=np.float64)
            scale = self.output_scale if i == last else 1.0
            _layer(x, g[name], ACTIVATIONS.index(self.activations[i]), scale, out)
            x = out
        return x

    def evaluate_one(self, genome: Mapping[str, Any], inputs: Any) -> np.ndarray:
        """One genome (no batch axis), inputs ``[N, inputs]`` -> ``[N, outputs]``."""
        batch: Genomes = {k: np.asarray(genome[k])[None] for k in self.block_names}
        return self.evaluate(batch, inputs)[0]
