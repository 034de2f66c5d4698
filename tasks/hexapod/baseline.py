"""A thesis-style hexapod fitness evaluation, kept as the benchmark baseline.

As the thesis's Python scripts did (section 4.1.5, Fig. 4-15): for each
individual in turn, configure each of its three VPLD units, run the per-FAB
Python VPLD (:class:`vpld_hw.soft.reference.ReferenceVPLD`, thesis Fig. 3-4 to
3-7) on the ten step inputs, decode, move the leg and score it with the
per-individual fitness loop (:func:`.fitness.ground_one` / :func:`.fitness.air_one`).
"""

from __future__ import annotations

import math

import numpy as np

from ...soft.reference import ReferenceVPLD
from .config import HexapodConfig
from .controllers import JOINTS, VPLDController
from .encoding import vpld_inputs
from .fitness import air_one, ground_one

__all__ = ["baseline_ann_fitness_fn", "baseline_fitness_fn", "baseline_score_fn"]


def _leg_score(per_joint, start, cfg: HexapodConfig, score) -> float:
    """Move the leg by the per-joint angle changes and score it, per individual in Python."""
    traj = [list(start)]
    for i in range(cfg.steps):
        traj.append([traj[-1][k] + per_joint[k][i] for k in range(3)])
    return score(traj, cfg)[0]


def _decode(bits, pre: int) -> list:
    return [(-1 if b[4] else 1) * (b[0] + 2 * b[1] + 4 * b[2] + 8 * b[3]) / pre for b in bits]


def _vpld_fn(controller: VPLDController, phase: str, cfg: HexapodConfig, start, unit_bits):
    score = ground_one if phase == "ground" else air_one
    start = [float(v) for v in start]

    def f(genomes: dict) -> np.ndarray:
        n = genomes[f"{phase}.{JOINTS[0]}"].shape[0]
        bits_of = unit_bits(genomes)
        out = np.empty(n)
        for p in range(n):
            per_joint = [_decode(bits_of(j, p), int(genomes[f"{phase}.{j}.prescaler"][p, 0]) + 1) for j in JOINTS]
            out[p] = _leg_score(per_joint, start, cfg, score)
        return out

    return f


def baseline_fitness_fn(controller: VPLDController, phase: str, cfg: HexapodConfig, start):
    ref = ReferenceVPLD(controller.arch)
    x = vpld_inputs(phase, cfg.steps)

    def unit_bits(genomes):
        return lambda j, p: ref.evaluate(genomes[f"{phase}.{j}"][p], x)[0].tolist()

    return _vpld_fn(controller, phase, cfg, start, unit_bits)


def baseline_score_fn(controller: VPLDController, phase: str, cfg: HexapodConfig, start):
    """The thesis-style scoring without the VPLD: the units' outputs come from elsewhere (the EHW).

    The outputs are computed up front by the fast soft VPLD (a microsecond per
    individual, against the Python loop's hundreds), then decoded, moved and
    scored per individual as :func:`baseline_fitness_fn` does.
    """
    x = vpld_inputs(phase, cfg.steps)

    def unit_bits(genomes):
        bits = {j: controller.soft.evaluate(genomes[f"{phase}.{j}"], x).tolist() for j in JOINTS}
        return lambda j, p: bits[j][p]

    return _vpld_fn(controller, phase, cfg, start, unit_bits)


def _ann_step(layers, x, scale):
    """One forward pass per neuron in Python (tanh, as the hexapod's ANN 2-n-3)."""
    for i, w in enumerate(layers):
        m = len(x)
        s = scale if i == len(layers) - 1 else 1.0
        x = [s * math.tanh((row[m] - 100) / 100.0 + sum((row[k] - 100) / 100.0 * x[k] for k in range(m))) for row in w]
    return x


def baseline_ann_fitness_fn(controller, phase: str, cfg: HexapodConfig, start):
    """The ANN 2-n-3 in the thesis's style: per individual, per step, per neuron in Python, then the per-individual score."""
    net = controller.nets[phase]
    if any(a != "tanh" for a in net.activations):
        raise ValueError("the thesis-style ANN baseline is the hexapod's tanh network")
    x = controller._x[phase, False].tolist()
    score = ground_one if phase == "ground" else air_one
    start = [float(v) for v in start]

    def f(genomes: dict) -> np.ndarray:
        blocks = [genomes[b].tolist() for b in net.block_names]
        n = len(blocks[0])
        out = np.empty(n)
        for p in range(n):
            d = [_ann_step([b[p] for b in blocks], xs, net.output_scale) for xs in x]
            out[p] = _leg_score([[d[i][k] for i in range(cfg.steps)] for k in range(3)], start, cfg, score)
        return out

    return f
