"""Result files of ``vpld-hw evolve melanoma``: results.json per controller and the thesis's plots.

* ``accuracy.png`` -- mean (and min-max band) training accuracy of the best individual
  per generation (Fig. 5-21) and its test accuracy (Fig. 5-23), one line per controller;
* ``violins.png`` -- time to evolve (Fig. 5-22), training accuracy (Fig. 5-24) and
  test accuracy (Fig. 5-25) over the runs, one violin per controller;
* ``confusion.png`` -- test confusion matrix of each controller's best run (Fig. 5-26 to 5-28).

Everything made from synthetic images says SYNTHETIC in its title and in results.json.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ...evolve import report, save_genome

__all__ = ["LABELS", "write_results"]

LABELS = {"dvpld": "D-VPLD", "fvpld": "F-VPLD", "ann": "ANN"}
_COLOURS = {"dvpld": "tab:blue", "fvpld": "tab:orange", "ann": "tab:green"}


def _figure(w: float = 7.0, h: float = 4.2):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), dpi=110)


def _matrix(runs, key: str) -> np.ndarray:
    hs = [np.asarray(r.best_fitness_per_generation if key == "train" else r.test_accuracy_per_generation) for r in runs]
    n = max(h.size for h in hs)
    return np.stack([np.concatenate([h, np.full(n - h.size, h[-1])]) * 100 for h in hs])


def _plot_accuracy(path: Path, results: dict, tag: str) -> None:
    fig = _figure(10, 4.2)
    axes = fig.subplots(1, 2, sharey=True)
    titles = ("training accuracy (fitness), Fig. 5-21", "test accuracy, Fig. 5-23")
    for ax, key, title in zip(axes, ("train", "test"), titles):
        for kind, res in results.items():
            m = _matrix(res.runs, key)
            x = np.arange(m.shape[1])
            ax.fill_between(x, m.min(0), m.max(0), color=_COLOURS[kind], alpha=0.15, lw=0)
            ax.plot(x, m.mean(0), color=_COLOURS[kind], lw=1.6, label=f"{LABELS[kind]} mean ({len(res.runs)} runs)")
        ax.set_xlabel("generation")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("accuracy of the best individual [%]")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{tag}melanoma classification: best individual per generation")
    fig.tight_layout()
    fig.savefig(path, format="png")


def _plot_violins(path: Path, results: dict, tag: str) -> None:
    fig = _figure(11, 4.2)
    axes = fig.subplots(1, 3)
    panels = (("seconds_to_best", "time to evolve [s, wall], Fig. 5-22", 1.0),
              ("train_accuracy", "training accuracy [%], Fig. 5-24", 100.0),
              ("test_accuracy", "test accuracy [%], Fig. 5-25", 100.0))
    kinds = list(results)
    for ax, (attr, title, scale) in zip(axes, panels):
        data = [np.asarray([getattr(r, attr) for r in results[k].runs], dtype=np.float64) * scale for k in kinds]
        for i, a in enumerate(data, 1):
            if np.unique(a).size >= 2:
                parts = ax.violinplot(a, positions=[i], showmeans=True, showmedians=True)
                parts["cmedians"].set_color("tab:blue")
                parts["cmeans"].set_color("tab:red")
            ax.scatter(np.full(a.size, i) + np.linspace(-0.05, 0.05, a.size), a, s=6, color="k", alpha=0.5, zorder=3)
        ax.set_xticks(range(1, len(kinds) + 1), [LABELS[k] for k in kinds])
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{tag}melanoma classification over the runs (median blue, mean red)")
    fig.tight_layout()
    fig.savefig(path, format="png")


def _plot_confusion(path: Path, results: dict, tag: str) -> None:
    fig = _figure(3.6 * len(results), 3.6)
    axes = np.atleast_1d(fig.subplots(1, len(results)))
    for ax, (kind, res) in zip(axes, results.items()):
        best = max(res.runs, key=lambda r: (r.train_accuracy, r.test_accuracy))
        c = best.test_confusion
        m = np.array([[c["TP"], c["FP"]], [c["FN"], c["TN"]]])
        ax.imshow(m, cmap="Blues")
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, str(v), ha="center", va="center", fontsize=12,
                    color="white" if v > m.max() / 2 else "black")
        ax.set_xticks([0, 1], ["malignant", "benign"])
        ax.set_yticks([0, 1], ["malignant", "benign"])
        ax.set_xlabel("ground truth")
        ax.set_ylabel("prediction")
        ax.set_title(f"{LABELS[kind]} seed {best.seed}: train {100 * best.train_accuracy:.1f} %, "
                     f"test {100 * best.test_accuracy:.1f} %", fontsize=8)
    fig.suptitle(f"{tag}test confusion matrix of the best run", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, format="png")


def write_results(out: Path, results: dict, classifiers: dict, meta: dict, synthetic: bool,
                  plots: bool = True) -> list[Path]:
    """All files into a temporary directory beside ``out``, then moved in (no partial output);
    ``plots=False``: the JSON files only."""
    tag = "SYNTHETIC data - " if synthetic else ""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        names = []
        for kind, res in results.items():
            sub = tmp if len(results) == 1 else tmp / kind
            clf = classifiers[kind]
            m = {"task": "melanoma", "data": "SYNTHETIC" if synthetic else "PH2", **clf.meta(), **meta}
            report.write(sub, res, title=f"{tag}melanoma {LABELS[kind]}", meta=m, fitness_label="training accuracy",
                         plots=plots)
            best = max(res.runs, key=lambda r: (r.train_accuracy, r.test_accuracy))
            save_genome(sub / "best_genome.json", clf.spec, best.best_genome, {**m, "seed": best.seed})
            files = (*(report.FILES if plots else report.FILES[:1]), "best_genome.json")
            names += [sub.relative_to(tmp) / n for n in files]
        if plots:
            _plot_accuracy(tmp / "accuracy.png", results, tag)
            _plot_violins(tmp / "violins.png", results, tag)
            _plot_confusion(tmp / "confusion.png", results, tag)
            names += [Path("accuracy.png"), Path("violins.png"), Path("confusion.png")]
        out.mkdir(exist_ok=True)
        for n in names:
            (out / n).parent.mkdir(parents=True, exist_ok=True)
            os.replace(tmp / n, out / n)
        return [out / n for n in names]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
