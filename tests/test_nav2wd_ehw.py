"""ehw-sim equivalence for the 2WD task: a tiny closed-loop evolution (population 4, 2 generations, one
start, 1 s of simulated time) with the co-simulated EHW driving both wheels step by step gives exactly
the run of backends.reference_backend(arch) (soft for the D-VPLD, soft-fixed for the F-VPLD): the same
fitness per generation, the same best genome and the same fitness terms in the evolve and test arenas.

Every control step is one evaluate_pairs request (both units of every running robot) through the bus.
The first run builds the 16-4 / 16-1 cores with Verilator (cached per architecture hash afterwards).
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
from vpld_hw.tasks.nav2wd.arena import task_arena
from vpld_hw.tasks.nav2wd.config import load_config
from vpld_hw.tasks.nav2wd.controllers import make_controller
from vpld_hw.tasks.nav2wd.evolution import evolve_run

from vpld_hw.backends import open_evaluator, reference_backend
from vpld_hw.cli import main

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

CFG = load_config()
STEPS = 20  # 1 s at 50 ms


def _arenas(task):
    ev = task_arena(CFG, task, "evolve")
    te = task_arena(CFG, task, "test")
    ev = dataclasses.replace(ev, steps=STEPS, duration_s=STEPS * CFG.dt, starts=ev.starts[:1].copy())
    te = dataclasses.replace(te, steps=STEPS, duration_s=STEPS * CFG.dt, starts=te.starts[:1].copy())
    return ev, te


def _run(task, kind, backend, bus="axi"):
    ctl = make_controller(task, kind, CFG)
    ev_a, te_a = _arenas(task)
    if backend == "soft":
        return evolve_run(ctl, ev_a, te_a, 7, generations=2, population=4)  # the fused kernel
    with open_evaluator(ctl.arch, backend, bus=bus) as ev:
        return evolve_run(ctl, ev_a, te_a, 7, generations=2, population=4, ev=ev)


@pytest.mark.parametrize("task,kind", [("oa", "dvpld"), ("lf", "fvpld")])
def test_ehw_sim_closed_loop_evolution_equals_reference_backend(task, kind):
    arch = make_controller(task, kind, CFG).arch
    hw = _run(task, kind, "ehw-sim")
    ref = _run(task, kind, reference_backend(arch))
    assert hw.generations_run == ref.generations_run == 2
    assert hw.best_fitness_per_generation == ref.best_fitness_per_generation
    assert hw.best_fitness == ref.best_fitness
    for unit in ("left", "right"):
        np.testing.assert_array_equal(hw.best_genome[unit], ref.best_genome[unit])
    assert hw.nav == ref.nav
    assert hw.evaluations == ref.evaluations == 4 + 2 + 2


def test_cli_ehw_sim_short_run_equals_soft(tmp_path):
    args = ["evolve", "nav2wd", "--task", "oa", "--controller", "dvpld", "--seed", "3", "--generations", "2",
            "--population", "4", "--starts", "1", "--duration", "1"]
    code = main([*args, "--backend", "ehw-sim", "--bus", "axi", "--out", str(tmp_path / "hw")])
    assert code == 0
    assert main([*args, "--backend", "soft", "--out", str(tmp_path / "sw")]) == 0
    hw = json.loads((tmp_path / "hw" / "results.json").read_text())
    sw = json.loads((tmp_path / "sw" / "results.json").read_text())
    assert hw["meta"]["backend"] == "ehw-sim" and sw["meta"]["backend"] == "soft"
    for a, b in zip(hw["runs"], sw["runs"]):
        assert a["best_fitness_per_generation"] == b["best_fitness_per_generation"]
        assert a["best_genome"] == b["best_genome"] and a["nav"] == b["nav"]
