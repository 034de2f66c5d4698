"""Genomes: named integer blocks, their value limits and their crossover operator.

A genome is all-integer. A *population* is ``dict[str, np.ndarray]``: block
name -> int32 array ``[P, *block.shape]``. A gene of a block holds
``0 .. limit - 1`` (its entry of ``Block.limits``). For a VPLD unit the block is
the flat CBS ``[n_fabs, muxes + 1]`` with ``arch.field_limits`` as limits, so
``population[name]`` goes straight into an Evaluator.

Crossover only ever mixes the *same block* of two parents. Making every unit
its own block therefore gives the thesis's constraint "the knee of parent alpha
is only crossed with the knee of parent gamma" (section 4.1.2) for free.

Crossover operators (thesis vocabulary):

``layer-point``
    single-point crossover per layer array (hexapod, Fig. 4-12; the hexapod
    ANN, Fig. 4-27): the block's rows are cut into layers at ``rows``
    (``arch.layer_start``), each layer's genes taken in row-major order, and one
    cut point ``c`` in ``1 .. n-1`` per layer: genes before ``c`` from parent
    alpha, the rest from parent gamma.
``fab-two-part``
    the 2WD / pattern tasks' two-part crossover per FAB (Fig. 4-48; per neuron
    for the 2WD ANN, Fig. 4-51): per row, a cut in ``1 .. m-1`` slices the first
    ``m = columns - 1`` genes (mux selections, or a neuron's weights) between
    alpha and gamma, and the last gene (FE, or bias) comes from either parent.
``neuron``
    per row (one neuron of a layer, Fig. 4-25): the whole row from either parent.
``parent``
    the whole block from either parent (the hexapod prescaler extra gene).

Where a cut has no room (a layer of one gene, one mux), the gene or slice comes
from either parent with equal probability.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import VpldError
from . import _kernels as _k

__all__ = ["CROSSOVERS", "Block", "GenomeSpec", "Genomes"]

CROSSOVERS = ("layer-point", "fab-two-part", "neuron", "parent")

Genomes = dict[str, np.ndarray]


@dataclass(frozen=True, eq=False)
class Block:
    """One named part of a genome: ``shape``, per-gene ``limits`` and its crossover."""

    name: str
    shape: tuple[int, ...]
    limits: np.ndarray
    crossover: str
    rows: tuple[int, ...] | None = None

    def __init__(
        self,
        name: str,
        shape: Sequence[int] | int,
        limits: Any,
        crossover: str,
        rows: Sequence[int] | None = None,
    ) -> None:
        src = f"genome block {name!r}"
        if not isinstance(name, str) or not name:
            raise VpldError(source="genome spec", field="block.name", value=name, expected="a non-empty string")
        shp = (int(shape),) if np.isscalar(shape) else tuple(int(s) for s in shape)
        if not shp or any(s < 1 for s in shp):
            raise VpldError(source=src, field="shape", value=shp, expected="positive dimensions (at least one)")
        lim = np.asarray(limits)
        if lim.dtype.kind not in "iu":
            raise VpldError(source=src, field="limits", value=str(lim.dtype), expected="integers")
        try:
            lim = np.broadcast_to(lim, shp).astype(np.int64)
        except ValueError:
            raise VpldError(
                source=src, field="limits.shape", value=tuple(np.shape(limits)), expected=f"{shp} (the block shape)"
            ) from None
        if (lim < 1).any() or (lim > np.iinfo(np.int32).max).any():
            raise VpldError(source=src, field="limits", value=int(lim.min()), expected="every limit in 1 .. 2**31-1")
        lim = np.ascontiguousarray(lim)
        lim.setflags(write=False)
        if crossover not in CROSSOVERS:
            raise VpldError(source=src, field="crossover", value=crossover, expected="one of " + ", ".join(CROSSOVERS))
        if crossover in ("fab-two-part", "neuron") and len(shp) != 2:
            raise VpldError(
                source=src, field="shape", value=shp, expected=f"[rows, columns] for {crossover!r} crossover"
            )
        if rows is None:
            bounds = (0, shp[0])
        else:
            bounds = tuple(int(r) for r in rows)
            ok = len(bounds) >= 2 and bounds[0] == 0 and bounds[-1] == shp[0]
            ok = ok and all(a < b for a, b in itertools.pairwise(bounds))
            if not ok:
                raise VpldError(
                    source=src,
                    field="rows",
                    value=bounds,
                    expected=f"increasing layer boundaries from 0 to {shp[0]} (like arch.layer_start)",
                )
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "shape", shp)
        object.__setattr__(self, "limits", lim)
        object.__setattr__(self, "crossover", crossover)
        object.__setattr__(self, "rows", bounds)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def canonical(self) -> dict:
        return {
            "name": self.name,
            "shape": list(self.shape),
            "limits": self.limits.ravel().tolist(),
            "crossover": self.crossover,
            "rows": list(self.rows),
        }

    def __repr__(self) -> str:
        return f"Block({self.name!r}, shape={self.shape}, crossover={self.crossover!r}, rows={self.rows})"


class GenomeSpec:
    """The blocks of a genome, in a fixed order (the order random numbers are drawn in)."""

    def __init__(self, blocks: Iterable[Block]) -> None:
        self.blocks: tuple[Block, ...] = tuple(blocks)
        if not self.blocks:
            raise VpldError(source="genome spec", field="blocks", value=[], expected="at least one block")
        seen: set[str] = set()
        for b in self.blocks:
            if not isinstance(b, Block):
                raise VpldError(source="genome spec", field="blocks", value=b, expected="Block objects")
            if b.name in seen:
                raise VpldError("duplicate block name", source="genome spec", field="blocks", value=b.name)
            seen.add(b.name)
        self._layout()

    # ------------------------------------------------------------------ builders

    @classmethod
    def for_vpld(cls, arch: Any, name: str, crossover: str = "layer-point") -> GenomeSpec:
        """One VPLD unit: the flat CBS ``[n_fabs, muxes+1]`` of ``arch`` as block ``name``."""
        return cls([Block(name, arch.field_limits.shape, arch.field_limits, crossover, rows=arch.layer_start)])

    @classmethod
    def extra_gene(cls, name: str, limit: int, crossover: str = "parent") -> GenomeSpec:
        """One extra gene 0..limit-1 inherited whole from either parent (the hexapod prescaler)."""
        return cls([Block(name, (1,), np.array([limit]), crossover)])

    def __add__(self, other: GenomeSpec) -> GenomeSpec:
        return GenomeSpec(self.blocks + other.blocks)

    # ------------------------------------------------------------------ access

    def __iter__(self):
        return iter(self.blocks)

    def __len__(self) -> int:
        return len(self.blocks)

    def __getitem__(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.blocks)

    @property
    def n_genes(self) -> int:
        return sum(b.size for b in self.blocks)

    @property
    def search_space_log10(self) -> float:
        """log10 of the number of distinct genomes (eq. 4.11 / 4.34 generalised)."""
        return float(sum(np.log10(b.limits.astype(np.float64)).sum() for b in self.blocks))

    def canonical(self) -> dict:
        return {"blocks": [b.canonical() for b in self.blocks]}

    @property
    def fingerprint(self) -> str:
        """sha256 of the spec: checkpoints and genome files carry it to reject foreign genomes."""
        blob = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GenomeSpec) and self.fingerprint == other.fingerprint

    def __hash__(self) -> int:
        return hash(self.fingerprint)

    def __repr__(self) -> str:
        return f"GenomeSpec({list(self.blocks)})"

    # ------------------------------------------------------------------ genomes

    def random(self, n: int, rng: np.random.Generator) -> Genomes:
        """``n`` genomes with every gene uniform in ``0 .. limit-1``."""
        return self.unflatten(self.random_flat(n, rng))

    def random_flat(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.integers(0, self._lim, size=(n, self._lim.size)).astype(np.int32)

    def check(self, genomes: Any, *, source: str | None = None, batch: bool = True) -> Genomes:
        """Validate ``genomes`` (a population, or one genome with ``batch=False``); int32 copies."""
        src = source or "genomes"
        if not isinstance(genomes, Mapping):
            raise VpldError(source=src, value=type(genomes).__name__, expected="a mapping block name -> array")
        extra = set(genomes) - set(self.names)
        if extra:
            raise VpldError(
                "unknown block", source=src, field=min(extra), expected="one of " + ", ".join(self.names)
            )
        out: Genomes = {}
        n = None
        for b in self:
            if b.name not in genomes:
                raise VpldError("missing block", source=src, field=b.name, expected=f"an array of shape {b.shape}")
            a = np.asarray(genomes[b.name])
            want = b.shape if not batch else None
            if a.dtype.kind not in "iu" and not (a.dtype.kind == "f" and a.size and np.all(a == np.round(a))):
                raise VpldError(source=src, field=f"{b.name}.dtype", value=str(a.dtype), expected="integers")
            if batch:
                if a.ndim != len(b.shape) + 1 or a.shape[1:] != b.shape:
                    raise VpldError(
                        source=src, field=f"{b.name}.shape", value=tuple(a.shape), expected=f"[P, *{b.shape}]"
                    )
                if n is None:
                    n = a.shape[0]
                elif a.shape[0] != n:
                    raise VpldError(
                        source=src, field=f"{b.name}.shape", value=tuple(a.shape), expected=f"{n} genomes like the others"
                    )
            elif a.shape != want:
                raise VpldError(source=src, field=f"{b.name}.shape", value=tuple(a.shape), expected=f"{b.shape}")
            bad = (a < 0) | (a >= b.limits)
            if bad.any():
                idx = tuple(int(i) for i in np.argwhere(bad)[0])
                lim = b.limits[idx[1:] if batch else idx]
                raise VpldError(
                    source=src, field=f"{b.name}{list(idx)}", value=int(a[idx]), expected=f"0 .. {int(lim) - 1}"
                )
            out[b.name] = np.ascontiguousarray(a, dtype=np.int32)
        return out

    def to_json(self, genome: Mapping[str, np.ndarray]) -> dict:
        """One genome as nested lists (block name -> list), for results files."""
        return {b.name: np.asarray(genome[b.name]).tolist() for b in self}

    def from_json(self, data: Any, *, source: str | None = None) -> Genomes:
        """The inverse of :meth:`to_json`, validated."""
        if not isinstance(data, Mapping):
            raise VpldError(source=source, value=type(data).__name__, expected="a genome object {block: [...]}")
        try:
            arrays = {k: np.asarray(v) for k, v in data.items()}
        except (ValueError, TypeError) as err:
            raise VpldError(f"not an array: {err}", source=source) from None
        return self.check(arrays, source=source, batch=False)

    @staticmethod
    def take(genomes: Mapping[str, np.ndarray], index: Any) -> Genomes:
        """Select genomes by index (row of every block)."""
        return {k: v[index] for k, v in genomes.items()}

    @staticmethod
    def concat(*parts: Mapping[str, np.ndarray]) -> Genomes:
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    # ------------------------------------------------------------------ flat form

    def _layout(self) -> None:
        """Flat gene order (blocks in order, row-major) and the crossover segments over it.

        Every gene belongs to one segment. Per child and segment one uniform
        number ``u`` is drawn; the child's gene comes from alpha where its
        position in the segment is below ``c``: for a *cut* segment of length
        ``L >= 2`` ``c = 1 + floor(u (L-1))`` (a cut in 1..L-1), otherwise
        ``c = L`` or ``0`` with equal chance (the segment whole from one parent).
        All operators are thereby one vectorised draw over all blocks.
        """
        offsets, lims, seg_len, seg_cut, seg_of, pos = [], [], [], [], [], []
        start = 0

        def segment(length: int, cut: bool) -> None:
            seg_of.append(np.full(length, len(seg_len)))
            pos.append(np.arange(length))
            seg_len.append(length)
            seg_cut.append(cut and length >= 2)

        for b in self.blocks:
            offsets.append(start)
            lims.append(b.limits.ravel())
            start += b.size
            if b.crossover == "parent":
                segment(b.size, False)
            elif b.crossover == "neuron":
                for _ in range(b.shape[0]):
                    segment(b.shape[1], False)
            elif b.crossover == "fab-two-part":
                m = b.shape[1] - 1
                for _ in range(b.shape[0]):
                    if m:
                        segment(m, True)
                    segment(1, False)
            else:
                row_genes = b.size // b.shape[0]
                for r0, r1 in itertools.pairwise(b.rows):
                    segment((r1 - r0) * row_genes, True)
        self._offsets = tuple(offsets) + (start,)
        self._lim = np.concatenate(lims)
        self._seg_len = np.asarray(seg_len, dtype=np.int64)
        self._seg_cut = np.asarray(seg_cut, dtype=bool)
        self._seg_of = np.concatenate(seg_of)
        self._pos = np.concatenate(pos)
        # segments are contiguous runs of the flat genome, in order (the kernels copy them whole)
        self._seg_start = np.concatenate([[0], np.cumsum(self._seg_len)[:-1]]).astype(np.int64)
        assert np.array_equal(self._seg_of, np.repeat(np.arange(self._seg_len.size), self._seg_len))
        assert np.array_equal(self._pos, np.arange(start) - self._seg_start[self._seg_of])

    @property
    def flat_limits(self) -> np.ndarray:
        """[n_genes] limit of every gene in the flat order."""
        return self._lim

    def flatten(self, genomes: Mapping[str, np.ndarray]) -> np.ndarray:
        """Population -> int32 ``[n, n_genes]`` (blocks in order, each row-major)."""
        n = np.asarray(genomes[self.blocks[0].name]).shape[0]
        return np.concatenate(
            [np.asarray(genomes[b.name], dtype=np.int32).reshape(n, b.size) for b in self.blocks], axis=1
        )

    def unflatten(self, flat: np.ndarray) -> Genomes:
        """``[n, n_genes]`` -> population (contiguous copies, one array per block)."""
        n = flat.shape[0]
        return {
            b.name: np.ascontiguousarray(flat[:, o0:o1]).reshape(n, *b.shape)
            for b, o0, o1 in zip(self.blocks, self._offsets, self._offsets[1:])
        }

    # ------------------------------------------------------------------ operators

    def crossover_flat(self, alpha: np.ndarray, gamma: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One child per row pair of ``[n, n_genes]`` parents (segments never span blocks)."""
        n = alpha.shape[0]
        u = rng.random((n, self._seg_len.size))
        a = np.ascontiguousarray(alpha, dtype=np.int32)
        out = np.empty_like(a)
        rows = np.arange(n, dtype=np.int64)
        _k.crossover_segments(a, rows, np.ascontiguousarray(gamma, dtype=np.int32), rows, u, self._seg_cut,
                              self._seg_len, self._seg_start, out)
        return out

    def crossover_ring(self, pop: np.ndarray, ring: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Children of ``pop[ring[i]]`` x ``pop[ring[(i+1) % n]]`` (the GA's parent ring), as
        ``crossover_flat(pop[ring], pop[np.roll(ring, -1)], rng)`` with the same draws."""
        u = rng.random((ring.shape[0], self._seg_len.size))
        out = np.empty((ring.shape[0], pop.shape[1]), dtype=np.int32)
        ring = np.ascontiguousarray(ring, dtype=np.int64)
        pop = np.ascontiguousarray(pop, dtype=np.int32)
        _k.crossover_segments(pop, ring, pop, np.roll(ring, -1), u, self._seg_cut, self._seg_len, self._seg_start, out)
        return out

    def mutate_flat(
        self, flat: np.ndarray, rate: float, rng: np.random.Generator, *, in_place: bool = False
    ) -> np.ndarray:
        """Per-gene mutation of ``[n, n_genes]`` (a new array; with ``in_place``, the C-contiguous
        int32 ``flat`` itself, changed and returned); see :meth:`mutate`."""
        out = flat if in_place else np.array(flat, dtype=np.int32, order="C")
        if in_place and (out.dtype != np.int32 or not out.flags.c_contiguous):
            raise VpldError(source="mutate_flat", field="flat", value=str(out.dtype), expected="C-contiguous int32")
        # float32 draws: twice as fast, and 2**-24 resolution is plenty for rates >= 1e-5
        draws = rng.random(flat.shape, dtype=np.float32)
        rows, cols = self._sites(draws.size)
        # the sites in np.nonzero's (row-major) order, so the value draws below are unchanged
        c = _k.mutation_sites(draws, np.float32(rate), rows, cols)
        if c:
            _k.apply_mutation(out, rows, cols, rng.integers(0, self._lim[cols[:c]]).astype(np.int32))
        return out

    def _sites(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Scratch index arrays for mutate_flat (reused: only the first ``count`` entries are read)."""
        cache = self.__dict__.setdefault("_site_scratch", {})
        if size not in cache:
            cache[size] = (np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64))
        return cache[size]

    def crossover(self, alpha: Genomes, gamma: Genomes, rng: np.random.Generator) -> Genomes:
        """One child per (alpha[i], gamma[i]) pair, block by block (never across blocks)."""
        return self.unflatten(self.crossover_flat(self.flatten(alpha), self.flatten(gamma), rng))

    def mutate(self, genomes: Genomes, rate: float, rng: np.random.Generator) -> Genomes:
        """Per-gene mutation: with probability ``rate`` a gene gets a new uniform value in 0..limit-1.

        The thesis gives only the rate (1 %, 2 %, 0.5 %); the new value is drawn
        uniformly over the gene's whole range, so it can equal the old value
        (the usual ``randint`` mutation).
        """
        return self.unflatten(self.mutate_flat(self.flatten(genomes), rate, rng))
