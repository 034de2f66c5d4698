"""The hexapod leg controllers: VPLD (three units, one per joint) and ANN 2-n-3.

Both map a batch of genomes of one phase to the angle changes of the ten steps,
``deltas(genomes, phase) -> [P, steps, 3]`` degrees in (gamma, alpha, beta)
order, with ONE batch call of the evaluator per phase and population: the
three VPLD units of all P genomes are stacked into one ``[3P, n_fabs, muxes+1]``
configuration batch and evaluated on the ten step inputs (N = 10).

Genome blocks (one block per unit, so crossover stays within a unit - knee with
knee, section 4.1.2):
  VPLD  ``<phase>.<joint>`` the unit's flat CBS, crossover single point per
        layer array; ``<phase>.<joint>.prescaler`` the 4-bit prescaler gene,
        inherited from either parent.
  ANN   ``<phase>.ann.L1``, ``<phase>.ann.L2``: per layer [neurons, inputs + 1],
        single point per layer array (Fig. 4-27).
"""

from __future__ import annotations

import numpy as np

from ...ann import ANN
from ...arch import Architecture, resolve
from ...errors import VpldError
from ...evolve import GenomeSpec
from .config import HexapodConfig
from .encoding import N_INPUTS, ann_inputs, decode_sign_magnitude, vpld_inputs

__all__ = ["ARCHS", "JOINTS", "PHASES", "ANNController", "VPLDController", "make_controller", "trajectory"]

JOINTS = ("gamma", "alpha", "beta")  # hip (coxa), femur, knee (tibia): the servos at O, H, K
PHASES = ("ground", "air")
ARCHS = ("5-5", "10-5", "20-5", "8-8-8-8-5")
PRESCALER_LIMIT = 16


def trajectory(deltas: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Angles at steps 0..steps: start + running sum of the changes; [P, steps, 3] -> [P, steps+1, 3].

    Summed in step order from the start (start + d1 + d2 ...), the order the
    fitness kernel and a servo loop use, so all of them round identically.
    """
    P, n, _ = deltas.shape
    out = np.empty((P, n + 1, 3))
    out[:, 0] = start
    out[:, 1:] = deltas
    return np.cumsum(out, axis=1, out=out)


class VPLDController:
    """Three VPLD units per leg (section 4.1.2), any architecture with 16 inputs and 5 outputs."""

    kind = "vpld"

    def __init__(self, arch: Architecture | str, cfg: HexapodConfig, evaluator=None) -> None:
        from ...soft import compile

        a = resolve_arch(arch)
        if a.datatype != "digital" or a.inputs != N_INPUTS or a.outputs != 5:
            raise VpldError(
                source=a.source,
                field="architecture",
                value=a.name,
                expected=f"a digital VPLD with {N_INPUTS} inputs and 5 outputs (phase, counter, 0, 1 -> sign-magnitude)",
            )
        ev_arch = getattr(evaluator, "arch", a)
        if ev_arch.hash != a.hash:
            raise VpldError(source=a.source, field="evaluator.arch", value=ev_arch.name,
                            expected=f"an evaluator of the controller's architecture {a.name}")
        self.arch = a
        self.cfg = cfg
        self.soft = compile(a)
        # The Evaluator the units run on (vpld_hw.backends.open_evaluator); the soft VPLD by
        # default, for which the fused kernel (fastfit) replaces the per-batch call.
        self.evaluator = self.soft if evaluator is None else evaluator
        self.backend = getattr(self.evaluator, "backend", "soft") if evaluator is not None else "soft"
        self._x = {(ph, b): vpld_inputs(ph, cfg.steps, b) for ph in PHASES for b in (False, True)}
        self._specs = {ph: self._make_spec(ph) for ph in PHASES}

    @property
    def name(self) -> str:
        return f"vpld {self.arch.name}"

    def _make_spec(self, phase: str) -> GenomeSpec:
        spec = None
        for j in JOINTS:
            part = GenomeSpec.for_vpld(self.arch, f"{phase}.{j}") + GenomeSpec.extra_gene(
                f"{phase}.{j}.prescaler", PRESCALER_LIMIT
            )
            spec = part if spec is None else spec + part
        return spec

    def spec(self, phase: str) -> GenomeSpec:
        return self._specs[phase]

    def deltas(self, genomes: dict, phase: str, backward: bool = False) -> np.ndarray:
        cfg = np.concatenate([genomes[f"{phase}.{j}"] for j in JOINTS])  # [3P, n_fabs, muxes+1]
        x = self._x[phase, backward]
        if self.evaluator is self.soft:
            bits = self.soft.evaluate(cfg, x, check=False)  # one batch call
        else:
            bits = self.evaluator.evaluate(cfg, x)
        P = cfg.shape[0] // 3
        pre = np.stack([genomes[f"{phase}.{j}.prescaler"][:, 0] for j in JOINTS])  # [3, P]
        d = decode_sign_magnitude(bits.reshape(3, P, *bits.shape[1:]), pre[:, :, None])  # [3, P, steps]
        return np.ascontiguousarray(d.transpose(1, 2, 0))

    def meta(self) -> dict:
        from ...backends import EHW_BACKENDS

        return {"controller": "vpld", "arch": self.arch.name, "arch_hash": self.arch.hash, "cbs_bits": self.arch.cbs_bits,
                "backend": self.backend, **({"bus": self.evaluator.bus_kind} if self.backend in EHW_BACKENDS else {})}


def resolve_arch(arch: str | Architecture) -> Architecture:
    """A hexapod architecture by short name (5-5, ...), shipped name or file."""
    return arch if isinstance(arch, Architecture) else resolve(_arch_name(str(arch)))


def _arch_name(a: str) -> str:
    """'5-5' -> 'hexapod-5-5' (a shipped name or file is passed through)."""
    return f"hexapod-{a}" if a in ARCHS else a


class ANNController:
    """ANN 2-n-3 (section 4.1.8): inputs phase +-1 and counter, tanh, outputs 15 tanh."""

    kind = "ann"

    def __init__(self, hidden: tuple[int, ...] | list[int], cfg: HexapodConfig) -> None:
        hidden = tuple(int(h) for h in hidden)
        if not hidden or any(h < 1 for h in hidden):
            raise VpldError(field="hidden", value=list(hidden), expected="positive hidden-layer sizes, e.g. [2]")
        self.hidden = hidden
        self.cfg = cfg
        self.nets = {
            ph: ANN(2, (*hidden, 3), "tanh", output_scale=cfg.ann_output_scale, name=f"{ph}.ann") for ph in PHASES
        }
        self._x = {(ph, b): ann_inputs(ph, cfg.steps, b) for ph in PHASES for b in (False, True)}

    @property
    def name(self) -> str:
        return f"ann {self.nets['ground']}"

    def spec(self, phase: str) -> GenomeSpec:
        return self.nets[phase].spec(crossover="layer-point")

    def deltas(self, genomes: dict, phase: str, backward: bool = False) -> np.ndarray:
        return self.nets[phase].evaluate(genomes, self._x[phase, backward], check=False)

    def meta(self) -> dict:
        return {"controller": "ann", "ann": str(self.nets["ground"]), "hidden": list(self.hidden)}


def make_controller(
    kind: str, cfg: HexapodConfig, arch: str | Architecture = "5-5", hidden: tuple[int, ...] | None = None,
    evaluator=None,
) -> VPLDController | ANNController:
    """``evaluator``: the VPLD units' Evaluator (an ``open_evaluator`` result); None = the soft VPLD."""
    if kind == "vpld":
        return VPLDController(arch, cfg, evaluator)
    if evaluator is not None and getattr(evaluator, "backend", "soft") != "soft":
        raise VpldError(field="--backend", value=evaluator.backend,
                        expected="soft with --controller ann (the ANN runs in software)")
    if kind == "ann":
        return ANNController(hidden if hidden is not None else cfg.ann_hidden, cfg)
    raise VpldError(field="--controller", value=kind, expected="'vpld' or 'ann'")
