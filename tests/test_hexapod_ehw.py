"""EHW in the loop for the hexapod: the same seed gives the identical evolution on soft and ehw-sim.

The GA is seeded and the co-simulated EHW is bit-identical to the software VPLD, so a
hexapod evolution (both phases, three units per leg) must produce the same best fitness
in every generation and the same final genome whether the units run in the fused soft
kernel or, through the bus, on the Verilator model of the generated EHW. The runs are
short (a few generations per phase) so the suite stays fast; `vpld-hw evolve hexapod
--backend ehw-sim` runs a full one.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from vpld_hw.tasks.hexapod.config import load_config
from vpld_hw.tasks.hexapod.controllers import make_controller, resolve_arch
from vpld_hw.tasks.hexapod.evolution import evolve_leg

from vpld_hw.backends import open_evaluator
from vpld_hw.cli import main
from vpld_hw.errors import VpldError

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

CFG = load_config()
GENERATIONS = 4  # per phase


def _soft_run(seed):
    return evolve_leg(make_controller("vpld", CFG, "5-5"), CFG, seed, max_generations=GENERATIONS)


@pytest.mark.parametrize("bus", ["axi", "pio"])
def test_same_seed_identical_trace_and_genome_on_soft_and_ehw_sim(bus):
    arch = resolve_arch("5-5")
    with open_evaluator(arch, "ehw-sim", bus=bus) as ev:
        ctl = make_controller("vpld", CFG, arch, evaluator=ev)
        assert ctl.backend == "ehw-sim"
        runs = [evolve_leg(ctl, CFG, seed, max_generations=GENERATIONS) for seed in (5, 6)]
        totals = ev.totals()
    for seed, hw in zip((5, 6), runs):
        sw = _soft_run(seed)
        assert hw.best_fitness_per_generation == sw.best_fitness_per_generation
        assert hw.best_genome.keys() == sw.best_genome.keys()
        assert all(np.array_equal(hw.best_genome[k], sw.best_genome[k]) for k in sw.best_genome)
        assert (hw.generations, hw.evaluations, hw.solved) == (sw.generations, sw.evaluations, sw.solved)
        # the same work counted on both; only the EHW run has bus traffic
        for k in ("individuals", "configs", "vpld_evaluations", "sim_steps", "batches", "generations", "offspring",
                  "offspring_genes", "tournament_pairs"):
            assert hw.counts[k] == sw.counts[k], k
        assert "bus_reads" not in sw.counts
        assert hw.counts["configs"] == 3 * hw.evaluations
        assert hw.counts["offspring"] == 50 * hw.generations == hw.counts["individuals"] - 200  # after both generation 0s
        assert hw.counts["tournament_pairs"] == 100 * hw.generations
        assert hw.counts["vpld_evaluations"] == 10 * hw.counts["configs"]
        assert 0 < hw.counts["commits"] <= hw.counts["configs"]
        assert hw.counts["bus_reads"] >= hw.counts["vpld_evaluations"]  # at least one OUT read per vector
        assert hw.counts["cycles"] > hw.counts["bus_writes"]
    # each run records its own share of the simulator's totals
    for k in ("bus_reads", "bus_writes", "cycles", "commits"):
        assert sum(r.counts[k] for r in runs) == totals[k], k


def test_cli_ehw_sim_results_equal_soft(tmp_path):
    common = ["evolve", "hexapod", "--controller", "vpld", "--arch", "5-5", "--seed", "2", "--generations", "2"]
    assert main([*common, "--out", str(tmp_path / "soft")]) == 0
    assert main([*common, "--backend", "ehw-sim", "--bus", "avalon", "--out", str(tmp_path / "ehw")]) == 0
    sw, hw = (json.loads((tmp_path / d / "results.json").read_text()) for d in ("soft", "ehw"))
    assert hw["meta"]["backend"] == "ehw-sim" and hw["meta"]["bus"] == "avalon"
    assert hw["meta"]["ehw_master"] == "fast" and "ehw_master" not in sw["meta"]  # the path that ran
    assert sw["meta"]["backend"] == "soft"
    a, b = sw["runs"][0], hw["runs"][0]
    assert a["best_fitness_per_generation"] == b["best_fitness_per_generation"]
    assert a["best_genome"] == b["best_genome"]
    assert b["counts"]["bus_writes"] > 0 and b["counts"]["cycles"] > 0


def test_ann_is_software_only(tmp_path, capsys):
    assert main(["evolve", "hexapod", "--controller", "ann", "--backend", "ehw-sim", "--out", str(tmp_path / "o")]) == 2
    assert "--backend" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_evaluator_of_another_architecture_is_refused():
    from vpld_hw.soft import compile

    with pytest.raises(VpldError, match="evaluator.arch"):
        make_controller("vpld", CFG, "5-5", evaluator=compile(resolve_arch("10-5")))
