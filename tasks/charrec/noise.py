"""Beyond the thesis: recognition accuracy under pixel noise.

For each k in ``cfg.noise_flips`` (1..5), ``cfg.noise_trials`` noisy copies of
every letter have k distinct pixels flipped (:func:`.font.noisy`); a sample is
correct when its own letter strictly has the largest softmax output (the
"recognised" of eq. 5.2). The noisy sets come from ``cfg.noise_seed`` alone
(one SeedSequence child per k), so every run and every controller is tested
on the same images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import VpldError
from .config import CharrecConfig
from .fitness import group, recognised
from .font import inputs, noisy

__all__ = ["NoiseSet", "accuracy", "noise_sets", "summary"]


@dataclass(frozen=True)
class NoiseSet:
    flips: int
    x: np.ndarray  # [26 * trials, 35]
    labels: np.ndarray  # [26 * trials]


def noise_sets(cfg: CharrecConfig, *, trials: int | None = None, seed: int | None = None) -> list[NoiseSet]:
    t = cfg.noise_trials if trials is None else int(trials)
    s = cfg.noise_seed if seed is None else int(seed)
    if t < 1:
        raise VpldError(field="noise trials", value=t, expected="a positive integer")
    if s < 0:
        raise VpldError(field="noise seed", value=s, expected="a non-negative integer")
    x = inputs(cfg)
    children = np.random.SeedSequence(s).spawn(len(cfg.noise_flips))
    out = []
    for k, child in zip(cfg.noise_flips, children):
        xs, lab = noisy(x, k, t, np.random.default_rng(child))
        out.append(NoiseSet(k, xs, lab))
    return out


def accuracy(ctl, genomes: dict, sets: list[NoiseSet], *, clean: bool = True) -> np.ndarray:
    """[P, (1 +) len(sets)] fraction recognised per genome: the clean letters first (if ``clean``), then each set."""
    k = ctl.cfg.group_size
    cols = []
    if clean:
        x = inputs(ctl.cfg)
        cols.append(recognised(group(ctl.outputs(genomes, x), ctl.how, k), np.arange(x.shape[0])).mean(1))
    for s in sets:
        cols.append(recognised(group(ctl.outputs(genomes, s.x), ctl.how, k), s.labels).mean(1))
    return np.stack(cols, axis=1)


def summary(acc: np.ndarray, sets: list[NoiseSet]) -> dict:
    """Per-run accuracies [runs, 1 + levels] -> the JSON block of results.json."""
    flips = [s.flips for s in sets]
    a = np.asarray(acc, dtype=np.float64)
    return {
        "definition": "fraction of noisy letters whose own letter strictly has the largest softmax output",
        "flips": flips,
        "trials_per_letter": int(sets[0].labels.shape[0] // 26) if sets else 0,
        "clean_accuracy_per_run": a[:, 0].tolist(),
        "accuracy_per_run": a[:, 1:].tolist(),
        "mean": a[:, 1:].mean(0).tolist(),
        "median": np.median(a[:, 1:], 0).tolist(),
        "min": a[:, 1:].min(0).tolist(),
        "max": a[:, 1:].max(0).tolist(),
    }


def plot(path, blocks: dict, title: str = "") -> None:
    """Accuracy vs flipped pixels, one line (mean, min-max band) per controller; ``blocks``: name -> summary()."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.2), dpi=110)
    ax = fig.subplots()
    for name, b in blocks.items():
        k = np.asarray(b["flips"])
        ax.plot(k, 100 * np.asarray(b["mean"]), marker="o", lw=1.6, label=f"{name} (mean)")
        ax.fill_between(k, 100 * np.asarray(b["min"]), 100 * np.asarray(b["max"]), alpha=0.15, lw=0)
    ax.set_xlabel("flipped pixels per 7x5 letter")
    ax.set_ylabel("letters recognised [%]")
    ax.set_ylim(0, 100)
    ax.set_xticks(sorted({int(v) for b in blocks.values() for v in b["flips"]}))
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(f"{title} — accuracy under pixel noise".strip(" —"))
    fig.tight_layout()
    fig.savefig(path, format="png")
