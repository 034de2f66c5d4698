"""ehw-sim equivalence for the character task: a tiny evolution (population 4, 2 generations) with the
co-simulated EHW evaluating the 52-78 classifiers gives exactly the run of backends.reference_backend(arch)
(soft for the D-VPLD, soft-fixed for the F-VPLD): the same fitness per generation and the same best genome.

The 52-78 cores are large (130 FABs, 35 inputs, 78 outputs); the first run builds them with Verilator
(cached per architecture hash afterwards).
"""

import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from vpld_hw.tasks.charrec.config import load_config
from vpld_hw.tasks.charrec.controllers import arch_for, make_controller
from vpld_hw.tasks.charrec.evolution import evolve_runs

from vpld_hw.backends import open_evaluator, reference_backend

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

CFG = load_config().with_(population=4)


def _run(kind, backend, bus="axi"):
    arch = arch_for(kind, CFG)
    with open_evaluator(arch, backend, bus=bus) as ev:
        ctl = make_controller(kind, CFG, ev, arch)
        # the evaluator path on both sides (no fused kernel), so both backends see the same calls
        run = evolve_runs(ctl, CFG, [7], max_generations=2, fused=False).runs[0]
        return run, getattr(ev, "build_seconds", None)


# The F-VPLD core (fixed-point Q8.7 multipliers) took 59 min to build with Verilator on the shared
# 2-core machine and 3-13 min (by load) to simulate these 8 configurations x 26 letters: kept out of the
# default run (pytest -m slow runs it).
@pytest.mark.parametrize("kind", ["dvpld", pytest.param("fvpld", marks=pytest.mark.slow)])
def test_ehw_sim_evolution_equals_reference_backend(kind):
    t0 = time.perf_counter()
    hw, build_s = _run(kind, "ehw-sim")
    took = time.perf_counter() - t0
    ref, _ = _run(kind, reference_backend(arch_for(kind, CFG)))
    print(f"{kind}: ehw-sim Verilator build {build_s:.1f} s (0 when cached), whole run {took:.1f} s")
    assert hw.generations == ref.generations == 2
    assert hw.best_fitness_per_generation == ref.best_fitness_per_generation
    assert hw.best_fitness == ref.best_fitness
    np.testing.assert_array_equal(hw.best_genome["cbs"], ref.best_genome["cbs"])
    assert hw.evaluations == ref.evaluations == 4 + 2 + 2


def test_cli_ehw_sim_short_run(cli, tmp_path):
    args = ("evolve", "charrec", "--controller", "dvpld", "--runs", "1", "--seed", "7", "--generations", "2",
            "--noise-trials", "1", "--config")
    cfg_path = tmp_path / "task.toml"
    cfg_path.write_text(Path(CFG.source).read_text().replace("population = 100", "population = 4"))
    shutil.copy(CFG.font, tmp_path / CFG.font.name)  # the config names its font file relative to itself
    code, _, err = cli(*args, cfg_path, "--backend", "ehw-sim", "--out", tmp_path / "hw")
    assert code == 0, err
    assert cli(*args, cfg_path, "--backend", "soft", "--out", tmp_path / "sw")[0] == 0
    import json

    hw = json.loads((tmp_path / "hw" / "results.json").read_text())
    sw = json.loads((tmp_path / "sw" / "results.json").read_text())
    assert hw["runs"][0]["best_fitness_per_generation"] == sw["runs"][0]["best_fitness_per_generation"]
    assert hw["runs"][0]["best_genome"] == sw["runs"][0]["best_genome"]
    assert hw["meta"]["noise"]["accuracy_per_run"] == sw["meta"]["noise"]["accuracy_per_run"]
