"""Melanoma classifiers evolved on the simulated hardware (ehw-sim) give the software's results exactly.

A tiny evolution (population 4, 2 generations) on a handful of SYNTHETIC feature
vectors, once with ``--backend ehw-sim`` and once on ``reference_backend(arch)``
(``soft`` for the D-VPLD, ``soft-fixed`` -- the fixed-point model -- for the F-VPLD):
the same seed must give the identical training and test accuracy trace and the
identical best genome.
"""

import json
import shutil

import numpy as np
import pytest
from vpld_hw.tasks.melanoma.classifiers import make_classifier
from vpld_hw.tasks.melanoma.config import load_config
from vpld_hw.tasks.melanoma.dataset import Dataset, FeatureSet, save_features
from vpld_hw.tasks.melanoma.evolution import evolve_run

from vpld_hw.backends import open_evaluator, reference_backend

CFG = load_config()
pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")


def _vectors(n=16, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 16))
    y = (x[:, 2] + x[:, 7] > 1.0).astype(np.int8)
    return x, y


def _dataset():
    x, y = _vectors()
    names = np.array([f"synthetic{i:03d}" for i in range(len(y))])
    return Dataset(x[:12], y[:12], x[12:], y[12:], names[:12], names[12:], True, {})


@pytest.mark.parametrize("kind", ["dvpld", "fvpld"])
def test_tiny_evolution_on_ehw_sim_equals_the_reference_backend(kind):
    clf = make_classifier(kind, CFG)
    data = _dataset()
    runs = {}
    for backend in (reference_backend(clf.arch), "ehw-sim"):
        with open_evaluator(clf.arch, backend, bus="axi") as ev:
            runs[backend] = evolve_run(clf, data, ev, 5, generations=2, population=4, mutation_rate=CFG.mutation_rate)
    ref, hw = runs[reference_backend(clf.arch)], runs["ehw-sim"]
    assert hw.best_fitness_per_generation == ref.best_fitness_per_generation
    assert hw.test_accuracy_per_generation == ref.test_accuracy_per_generation
    assert hw.generations == ref.generations == 2
    for k in ref.best_genome:
        assert np.array_equal(hw.best_genome[k], ref.best_genome[k])
    assert hw.train_confusion == ref.train_confusion and hw.test_confusion == ref.test_confusion


def test_cli_evolve_with_ehw_sim_matches_soft(cli, tmp_path):
    x, y = _vectors(24, seed=1)
    diag = np.where(y == 1, 2, 0).astype(np.int8)
    names = np.array([f"synthetic{i:03d}" for i in range(len(y))])
    fs = FeatureSet(x, diag, names, names, np.full(len(y), -1.0), CFG.extractor_version, True)
    path = tmp_path / "synthetic-features.npz"
    save_features(path, fs)
    out = {}
    for backend in ("soft", "ehw-sim"):
        d = tmp_path / backend
        code, _, err = cli("evolve", "melanoma", "--controller", "dvpld", "--features", path, "--runs", 1,
                           "--generations", 2, "--population", 4, "--seed", 9, "--out", d, "--backend", backend)
        assert code == 0, err
        out[backend] = json.loads((d / "results.json").read_text())["runs"][0]
    for key in ("train_accuracy_per_generation", "test_accuracy_per_generation", "best_genome"):
        assert out["ehw-sim"][key] == out["soft"][key]
