"""Trajectory plots (PNG) of a controller in an arena, like the thesis's Fig. 4-52 onwards."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .physics import CRASHED, REACHED

__all__ = ["plot_trajectories"]


def plot_trajectories(path: str | Path, arena, states: np.ndarray, title: str, fitness: float | None = None) -> None:
    """states [S, T+1, 4] (x, y, theta, status) -> PNG: arena, obstacles, light, one path per start."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    fig = Figure(figsize=(6.4, 6.4 * min(1.2, arena.height / arena.width) + 0.6), dpi=110)
    ax = fig.subplots()
    ax.add_patch(Rectangle((0, 0), arena.width, arena.height, fill=False, lw=2.5 if arena.walls else 1.0,
                           ls="-" if arena.walls else "--", ec="k"))
    s = arena.sector_cm
    for iy in range(arena.explorable.shape[0]):
        for ix in range(arena.explorable.shape[1]):
            ax.add_patch(Rectangle((ix * s, iy * s), s, s, fill=False, lw=0.3, ec="0.85"))
    for b in arena.boxes:
        ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], color="0.45"))
    if arena.light is not None:
        ax.plot(*arena.light, marker="*", ms=18, color="gold", mec="darkorange", zorder=5)
    colors = [f"C{i % 10}" for i in range(states.shape[0])]
    for i, st in enumerate(states):
        ax.plot(st[:, 0], st[:, 1], color=colors[i], lw=1.2)
        x0, y0, th0 = st[0, 0], st[0, 1], st[0, 2]
        ax.add_patch(Circle((x0, y0), 1.5, color=colors[i]))
        ax.annotate("", xy=(x0 + 8 * np.cos(th0), y0 + 8 * np.sin(th0)), xytext=(x0, y0),
                    arrowprops={"arrowstyle": "->", "color": colors[i], "lw": 1.2})
        end = st[-1]
        if end[3] == CRASHED:
            ax.plot(end[0], end[1], marker="x", ms=9, mew=2, color="red", zorder=6)
        elif end[3] == REACHED:
            ax.plot(end[0], end[1], marker="o", ms=6, color=colors[i], mec="k", zorder=6)
    pad = 5
    ax.set_xlim(-pad, arena.width + pad)
    ax.set_ylim(-pad, arena.height + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ft = "" if fitness is None else f", fitness {fitness:.1f}"
    ax.set_title(f"{title}\n{arena.name}, {arena.duration_s:g} s{ft} (x = crash / left the arena)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, format="png")
