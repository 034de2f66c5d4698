"""``results.json`` and the PNG plots of repeated runs.

:func:`write` puts, in ``out_dir``:

* ``results.json`` -- ``{"format", "title", "meta", "spec", "config", "summary", "runs"}``;
  each run: ``seed``, ``generations``, ``seconds``, ``solved``, ``best_fitness``,
  ``best_fitness_per_generation``, ``evaluations``, ``best_genome`` (block -> nested
  lists); the summary as :func:`vpld_hw.evolve.summarize` defines it. Non-finite
  numbers are written as ``null``.
* ``fitness.png`` -- best fitness per generation over the runs: mean and median
  with the min-max band. A run that stopped (solved) keeps its last value
  for the later generations, as its best fitness does not change any more.
* ``violin.png`` -- generations to solution and seconds to solution (solved runs).

Everything is written into a temporary directory beside ``out_dir`` first and
moved into place only when all files are complete, so a failure leaves no
partial output behind.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import VpldError

__all__ = ["FILES", "RESULTS_FORMAT", "fitness_matrix", "results_json", "write"]

RESULTS_FORMAT = "vpld-hw.evolve-results/1"
FILES = ("results.json", "fitness.png", "violin.png")


def results_json(results: Any, *, title: str = "", meta: Mapping[str, Any] | None = None) -> dict:
    """The ``results.json`` content for a :class:`RunsResult`."""
    spec = getattr(results, "spec", None)
    return {
        "format": RESULTS_FORMAT,
        "title": title,
        "meta": dict(meta or {}),
        "spec": None if spec is None else spec.fingerprint,
        "config": dict(getattr(results, "config", {}) or {}),
        "summary": _clean(results.summary),
        "runs": [r.to_json() for r in results.runs],
    }


def _clean(v: Any) -> Any:
    if isinstance(v, float):
        return v if np.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def fitness_matrix(runs: Sequence) -> np.ndarray:
    """[runs, generations] best fitness, each run carried forward after it stopped."""
    n = max(len(r.best_fitness_per_generation) for r in runs)
    m = np.empty((len(runs), n))
    for i, r in enumerate(runs):
        h = np.asarray(r.best_fitness_per_generation, dtype=np.float64)
        m[i, : h.size] = h
        m[i, h.size :] = h[-1]
    return m


def _plot_fitness(path: Path, runs: Sequence, title: str, ylabel: str) -> None:
    m = fitness_matrix(runs)
    x = np.arange(m.shape[1])
    fig = _figure()
    ax = fig.subplots()
    ax.fill_between(x, m.min(0), m.max(0), color="tab:blue", alpha=0.18, lw=0, label="min-max")
    ax.plot(x, m.mean(0), color="tab:blue", lw=1.8, label="mean")
    ax.plot(x, np.median(m, 0), color="tab:orange", lw=1.4, ls="--", label="median")
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title} — best fitness per generation ({len(runs)} runs)".strip(" —"))
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, format="png")


def _violin(ax: Any, values: Sequence[float], label: str) -> None:
    a = np.asarray(values, dtype=np.float64)
    ax.set_title(label)
    ax.set_xticks([])
    ax.grid(alpha=0.3, axis="y")
    if a.size == 0:
        ax.text(0.5, 0.5, "no solved runs", ha="center", va="center", transform=ax.transAxes)
        return
    if np.unique(a).size >= 2:
        # a kernel density needs spread; with one distinct value only the points are drawn
        parts = ax.violinplot(a, showmeans=True, showmedians=True)
        parts["cmedians"].set_color("tab:orange")
    ax.scatter(np.ones_like(a) + np.linspace(-0.04, 0.04, a.size), a, s=6, color="k", alpha=0.5, zorder=3)


def _plot_violins(path: Path, runs: Sequence, title: str) -> None:
    solved = [r for r in runs if r.solved]
    fig = _figure()
    axes = fig.subplots(1, 2)
    _violin(axes[0], [r.generations for r in solved], "generations to solution")
    _violin(axes[1], [r.seconds for r in solved], "seconds to solution")
    fig.suptitle(f"{title} ({len(solved)}/{len(runs)} runs solved)".strip())
    fig.tight_layout()
    fig.savefig(path, format="png")


def _figure() -> Any:
    # a bare Figure renders with Agg and never touches pyplot's global backend or figure list
    from matplotlib.figure import Figure

    return Figure(figsize=(7, 4.2), dpi=110)


def write(
    out_dir: str | Path,
    results: Any,
    *,
    title: str = "",
    meta: Mapping[str, Any] | None = None,
    fitness_label: str = "best fitness",
    plots: bool = True,
) -> Path:
    """Write ``results.json``, ``fitness.png`` and ``violin.png`` into ``out_dir`` (all or nothing;
    ``plots=False``: results.json alone).

    ``results`` is a :class:`~vpld_hw.evolve.RunsResult`. ``out_dir`` may exist
    (other files in it are left alone; these three are replaced).
    """
    if not results.runs:
        raise VpldError("nothing to report", source="report", field="runs", value=0, expected="at least one run")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise VpldError("exists and is not a directory", source=str(out), field="out")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        data = results_json(results, title=title, meta=meta)
        (tmp / "results.json").write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")
        if plots:
            _plot_fitness(tmp / "fitness.png", results.runs, title, fitness_label)
            _plot_violins(tmp / "violin.png", results.runs, title)
        if not out.exists():
            os.replace(tmp, out)
        else:
            for name in FILES if plots else FILES[:1]:
                os.replace(tmp / name, out / name)
            tmp.rmdir()
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
