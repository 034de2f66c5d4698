"""Figures 5-7 and 5-8 across the three controllers: best fitness per generation, time to solution."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...evolve.report import fitness_matrix

__all__ = ["plot_fitness", "plot_violins"]


def _figure(w: float = 7.0, h: float = 4.2):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), dpi=110)


def plot_fitness(path: Path, results: dict, title: str = "character recognition") -> None:
    """Fig. 5-7: mean best fitness per generation (min-max band), one line per controller; ``results``: name -> RunsResult."""
    fig = _figure()
    ax = fig.subplots()
    for name, res in results.items():
        m = fitness_matrix(res.runs)
        x = np.arange(m.shape[1])
        line = ax.plot(x, m.mean(0), lw=1.6, label=f"{name} (mean of {len(res.runs)})")[0]
        ax.fill_between(x, m.min(0), m.max(0), color=line.get_color(), alpha=0.12, lw=0)
    ax.axhline(26, color="k", lw=0.8, ls=":")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness (26 = all letters)")
    ax.set_title(f"{title} — best fitness per generation")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, format="png")


def plot_violins(path: Path, results: dict, title: str = "character recognition") -> None:
    """Fig. 5-8: seconds to solution per controller (and generations beside it), solved runs."""
    fig = _figure(9.0, 4.2)
    axes = fig.subplots(1, 2)
    names = list(results)
    for ax, key, label in ((axes[0], "seconds", "seconds to solution"), (axes[1], "generations", "generations to solution")):
        data = [np.asarray([getattr(r, key) for r in results[n].runs if r.solved], dtype=np.float64) for n in names]
        pos = [i + 1 for i, d in enumerate(data) if np.unique(d).size >= 2]
        if pos:
            parts = ax.violinplot([data[i - 1] for i in pos], positions=pos, showmeans=True, showmedians=True)
            parts["cmeans"].set_color("tab:red")
            parts["cmedians"].set_color("tab:blue")
        for i, d in enumerate(data):
            ax.scatter(np.full(d.size, i + 1.0) + np.linspace(-0.05, 0.05, d.size), d, s=5, color="k", alpha=0.4, zorder=3)
        ax.set_xticks(range(1, len(names) + 1), names)
        ax.set_title(label)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{title}: median (blue) and mean (red)")
    fig.tight_layout()
    fig.savefig(path, format="png")
