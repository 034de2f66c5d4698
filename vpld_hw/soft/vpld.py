"""The software VPLD: numba kernels behind the Evaluator protocol."""

from __future__ import annotations

from functools import cached_property
from typing import Any, Callable

import numpy as np

from ..arch import Architecture
from ..cbs import CBS, check_configs
from ..evaluator import check_inputs
from .bits import pack_samples, unpack_samples
from .codegen import kernel_module
from .lut import LUT_ARITY, lut_tables, run_one_lut, run_words_lut, unit_program

__all__ = ["SoftVPLD", "compile", "fab_sources"]


def fab_sources(arch: Architecture) -> np.ndarray:
    """[n_fabs, 2] int32: first signal row and signal count each FAB's muxes choose from.

    Row layout of the kernels' signal buffer: 0 is the constant 0, 1..inputs the
    inputs, then the FABs in flat order (see vpld_hw.soft.codegen).
    """
    src = np.empty((arch.n_fabs, 2), dtype=np.int32)
    for layer, (start, stop) in enumerate(zip(arch.layer_start[:-1], arch.layer_start[1:])):
        base = 1 if layer == 0 else 1 + arch.inputs + arch.layer_start[layer - 1]
        src[start:stop, 0] = base
        src[start:stop, 1] = arch.layer_inputs[layer]
    return src


class SoftVPLD:
    """Batch evaluation of configurations x input vectors with compiled kernels.

    * digital: bit-parallel, 64 samples per machine word; outputs uint8 0/1;
    * float: ``float64`` (default) or ``float32`` arithmetic, bit-identical
      to :class:`~vpld_hw.soft.reference.ReferenceVPLD` in the same type.
    """

    backend = "soft"

    def __init__(self, arch: Architecture, dtype: Any = None) -> None:
        self.arch = arch
        self.fab_src = fab_sources(arch)
        self.layer_start = np.array(arch.layer_start, dtype=np.int64)
        self._lut: tuple[np.ndarray, np.ndarray] | None = None
        if arch.datatype == "digital":
            if dtype not in (None, np.uint8):
                raise ValueError("a digital VPLD computes bits; leave dtype unset")
            self.dtype = np.dtype(np.uint8)
            if arch.table.arity <= LUT_ARITY:
                self._lut = lut_tables(arch.table, arch.fe_bits)
        else:
            self.dtype = np.dtype(dtype or np.float64)
            if self.dtype not in (np.float32, np.float64):
                raise ValueError(f"a float VPLD computes in float32 or float64, not {self.dtype}")

    def __repr__(self) -> str:
        return f"SoftVPLD({self.arch.name!r}, dtype={self.dtype.name})"

    @cached_property
    def _kernels(self):
        """The generated module for this FE table (compiled on first use, cached on disk)."""
        return kernel_module(self.arch.table)

    def _input_dtype(self) -> Any:
        return self.dtype if self.arch.datatype == "float" else None

    # ------------------------------------------------------------------ batch API

    def evaluate(self, configs: Any, inputs: Any, *, check: bool = True) -> np.ndarray:
        """configs [P, n_fabs, muxes+1] (or one [n_fabs, muxes+1]), inputs [N, inputs] -> [P, N, outputs].

        ``check=False`` skips validation for callers that built the arrays
        themselves (the GA). Out-of-range codes are evaluated as vpld_hw.cbs
        defines; values that do not fit their field are then the caller's bug.
        """
        if check:
            cfg = check_configs(self.arch, configs, strict=False)
            x = check_inputs(self.arch, inputs, dtype=self._input_dtype())
        else:
            cfg = np.ascontiguousarray(configs, dtype=np.int32)
            x = np.ascontiguousarray(inputs, dtype=self.dtype)
        if cfg.ndim == 2:
            cfg = cfg[None]
        n = x.shape[0]
        if self.arch.datatype == "digital":
            return unpack_samples(self.evaluate_words(cfg, pack_samples(x)), n)
        out = np.empty((cfg.shape[0], n, self.arch.outputs), dtype=self.dtype)
        kernel = getattr(self._kernels, f"run_f{self.dtype.itemsize * 8}")
        kernel(cfg, self.fab_src, self.layer_start, np.ascontiguousarray(x.T), out)
        return out

    def evaluate_words(self, cfg: np.ndarray, x_rows: np.ndarray) -> np.ndarray:
        """Digital, unchecked: cfg [P, n_fabs, muxes+1] int32, packed inputs [inputs, W] uint64
        -> packed outputs [P, outputs, W] uint64 (see vpld_hw.soft.bits for the packing).

        For tasks that score outputs with bit operations and never unpack them.
        """
        out = np.empty((cfg.shape[0], self.arch.outputs, x_rows.shape[1]), dtype=np.uint64)
        # Measured on charrec-d-52-78 with 100 random configurations: the branch-free
        # truth-table kernel wins at one word per signal (<= 64 samples); from two
        # words on, the generated kernel wins (one dispatch per FAB serves every word).
        if self._lut is not None and x_rows.shape[1] == 1:
            run_words_lut(cfg, self.fab_src, self._lut[1], x_rows[:, 0].copy(), out[:, :, 0])
        else:
            self._kernels.run_words(cfg, self.fab_src, self.layer_start, x_rows, out)
        return out

    # ------------------------------------------------------------------ one vector

    def unit(self, config: Any) -> Callable[..., np.ndarray]:
        """A fast callable ``f(x, out=None) -> outputs`` for one fixed configuration.

        For control loops: the configuration is validated once, here; ``x`` is
        not validated per call (a digital VPLD reads any nonzero input as 1).
        """
        if isinstance(config, CBS):
            config = config.flat
        cfg = check_configs(self.arch, config, strict=False)
        if cfg.ndim != 2:
            raise ValueError("unit() takes one configuration [n_fabs, muxes+1]")
        fab_src = self.fab_src
        dtype = self.dtype
        n_out = self.arch.outputs
        size = 1 + self.arch.inputs + self.arch.n_fabs
        if self._lut is not None:
            prog = unit_program(cfg, fab_src, self._lut[0])
            sig = np.zeros(size, dtype=np.uint8)

            def run(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
                if out is None:
                    out = np.empty(n_out, dtype=dtype)
                run_one_lut(prog, x, sig, out)
                return out

            return run
        if self.arch.datatype == "digital":
            kernel = self._kernels.run_one
            sig = np.zeros(size, dtype=np.uint64)
        else:
            kernel = getattr(self._kernels, f"one_f{self.dtype.itemsize * 8}")
            sig = np.zeros(size, dtype=self.dtype)

        def run(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:  # noqa: F811
            if out is None:
                out = np.empty(n_out, dtype=dtype)
            kernel(cfg, fab_src, x, sig, out)
            return out

        return run

    def evaluate_one(self, config: Any, x: Any) -> np.ndarray:
        """One configuration on one input vector (both validated) -> [outputs]."""
        xx = check_inputs(self.arch, np.asarray(x)[None], dtype=self._input_dtype())
        return self.unit(config)(xx[0])


def compile(arch: Architecture, dtype: Any = None) -> SoftVPLD:  # noqa: A001 - the design's name for it
    """Build the software VPLD for ``arch`` (kernels are generated and cached on first use)."""
    return SoftVPLD(arch, dtype)
