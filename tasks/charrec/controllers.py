"""The three character classifiers: D-VPLD 52-78, F-VPLD 52-78 and ANN 35-52-78.

Each maps a batch of genomes and input images to the 78 raw outputs,
``outputs(genomes, x [N, 35]) -> [P, N, 78]``, in ONE batch call of its
evaluator; :mod:`.fitness` groups them by three and scores them.

Genome blocks and crossover (sections 5.1.2-5.1.3, the 2WD operators of 4.2.1 / 4.2.4):
  VPLD  ``cbs``: the flat CBS [130, 5]; two-part crossover per FAB (the four mux
        selections cut at one point, the FE code from either parent).
  ANN   ``charrec.ann.L1`` [52, 36], ``charrec.ann.L2`` [78, 53]: two-part
        crossover per neuron (weights cut at one point, bias from either parent).

The VPLDs get their evaluator from :func:`vpld_hw.backends.open_evaluator`, so
the same controller runs on ``soft``, ``soft-fixed`` or ``ehw-sim``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...ann import ANN
from ...arch import Architecture, resolve
from ...errors import VpldError
from ...evolve import GenomeSpec
from .config import CharrecConfig
from .font import LETTERS, PIXELS

__all__ = ["KINDS", "VPLD_BLOCK", "ANNController", "VPLDController", "arch_for", "make_controller"]

KINDS = ("dvpld", "fvpld", "ann")
VPLD_BLOCK = "cbs"


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise VpldError(field="--controller", value=kind, expected=" | ".join(KINDS))


def arch_for(kind: str, cfg: CharrecConfig, arch: str | Architecture | None = None) -> Architecture:
    """The VPLD architecture of ``kind`` (``dvpld`` digital, ``fvpld`` float), checked for this task."""
    _check_kind(kind)
    if kind == "ann":
        raise VpldError(field="--controller", value=kind, expected="dvpld | fvpld (the ANN has no VPLD architecture)")
    a = arch if isinstance(arch, Architecture) else resolve(arch or (cfg.dvpld_arch if kind == "dvpld" else cfg.fvpld_arch))
    want = "digital" if kind == "dvpld" else "float"
    n_out = len(LETTERS) * cfg.group_size
    if a.datatype != want or a.inputs != PIXELS or a.outputs != n_out:
        raise VpldError(source=a.source, field="architecture", value=a.name,
                        expected=f"a {want} VPLD with {PIXELS} inputs and {n_out} outputs for --controller {kind}")
    return a


class VPLDController:
    """A D-VPLD or F-VPLD classifier on any Evaluator backend."""

    def __init__(self, kind: str, arch: Architecture, cfg: CharrecConfig, evaluator: Any = None) -> None:
        self.kind = kind
        self.arch = arch
        self.cfg = cfg
        self.how = cfg.groups[kind]
        if evaluator is None:
            from ...soft import compile

            evaluator = compile(arch)
        self.ev = evaluator
        self.backend = getattr(evaluator, "backend", "soft")
        self.spec = GenomeSpec.for_vpld(arch, VPLD_BLOCK, crossover="fab-two-part")

    @property
    def name(self) -> str:
        return f"{self.kind} {self.arch.name}"

    def inputs(self, x: np.ndarray) -> np.ndarray:
        """Images as this VPLD's input type (0/1 bits, or 0.0/1.0)."""
        return np.ascontiguousarray(x, dtype=np.float64 if self.arch.datatype == "float" else np.uint8)

    def outputs(self, genomes: dict, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.ev.evaluate(genomes[VPLD_BLOCK], self.inputs(x)))

    def meta(self) -> dict:
        return {"controller": self.kind, "arch": self.arch.name, "arch_hash": self.arch.hash,
                "cbs_bits": self.arch.cbs_bits, "search_space_log10": self.spec.search_space_log10,
                "backend": self.backend, "group": self.how, "group_size": self.cfg.group_size}


class ANNController:
    """ANN 35-52-78 (section 5.1.3), ReLU hidden and output layers, maximum of each three outputs
    (or the appendix-A.3 variants: other hidden layers / activation / outputs / grouping, from the config)."""

    kind = "ann"
    backend = "soft"

    def __init__(self, cfg: CharrecConfig) -> None:
        self.cfg = cfg
        self.how = cfg.groups["ann"]
        acts = (cfg.ann_activation,) * len(cfg.ann_hidden) + (cfg.ann_output_activation,)
        self.net = ANN(PIXELS, (*cfg.ann_hidden, len(LETTERS) * cfg.group_size), acts, name="charrec.ann")
        self.spec = self.net.spec(crossover="fab-two-part")

    @property
    def name(self) -> str:
        return f"ann {self.net}"

    def inputs(self, x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    def outputs(self, genomes: dict, x: np.ndarray) -> np.ndarray:
        return self.net.evaluate(genomes, self.inputs(x), check=False)

    def meta(self) -> dict:
        return {"controller": "ann", "ann": str(self.net), "activation": self.cfg.ann_activation,
                "output_activation": self.cfg.ann_output_activation, "group_size": self.cfg.group_size,
                "search_space_log10": self.spec.search_space_log10, "backend": "soft", "group": self.how}


def make_controller(kind: str, cfg: CharrecConfig, evaluator: Any = None, arch: Architecture | None = None):
    """``dvpld`` / ``fvpld`` (on ``evaluator``, default the soft VPLD) or ``ann``."""
    _check_kind(kind)
    if kind == "ann":
        if evaluator is not None:
            raise VpldError(field="--backend", value=getattr(evaluator, "backend", evaluator),
                            expected="no VPLD backend for --controller ann (the ANN runs in software)")
        return ANNController(cfg)
    return VPLDController(kind, arch_for(kind, cfg, arch), cfg, evaluator)
