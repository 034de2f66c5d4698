"""nav2wd checkpoints (issue 7): an interrupted run resumes to the result of an uninterrupted one;
corrupt or foreign checkpoints are refused (VpldError naming the file, CLI exit 2) before anything runs."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from vpld_hw.tasks.nav2wd.arena import task_arena
from vpld_hw.tasks.nav2wd.config import load_config
from vpld_hw.tasks.nav2wd.controllers import make_controller
from vpld_hw.tasks.nav2wd.evolution import (
    NavFitness,
    check_checkpoints,
    evolve_run,
    evolve_runs,
)

from vpld_hw.cli import main
from vpld_hw.errors import VpldError
from vpld_hw.evolve import GA

CFG = load_config()


class Stop(Exception):
    pass


def _arenas(task="lf", steps=40):
    return (dataclasses.replace(task_arena(CFG, task, "evolve"), steps=steps),
            dataclasses.replace(task_arena(CFG, task, "test"), steps=steps))


def _same_run(a, b):
    assert a.best_fitness_per_generation == b.best_fitness_per_generation
    assert {k: np.asarray(v).tolist() for k, v in a.best_genome.items()} == \
        {k: np.asarray(v).tolist() for k, v in b.best_genome.items()}
    assert (a.generations, a.generations_run, a.evaluations, a.nav) == (b.generations, b.generations_run,
                                                                        b.evaluations, b.nav)


@pytest.mark.parametrize("kind,hidden,stop_at", [("fvpld", None, 5), ("dvpld", None, 4), ("ann", (16, 16), 5)],
                         ids=lambda v: "x".join(map(str, v)) if isinstance(v, tuple) else str(v))
def test_interrupted_run_resumes_to_the_uninterrupted_result(tmp_path, kind, hidden, stop_at):
    ctl = make_controller("lf", kind, CFG, hidden=hidden)
    ev_a, te_a = _arenas()
    whole = evolve_run(ctl, ev_a, te_a, 7, generations=9, population=10)

    def crash(p, i, n):
        if p.generation == stop_at:
            raise Stop

    with pytest.raises(Stop):
        evolve_run(ctl, ev_a, te_a, 7, generations=9, population=10, checkpoint_dir=tmp_path, every=2, progress=crash)
    # the last checkpoint before the crash (the crash at a checkpoint generation is before its write,
    # so then the run record is one checkpoint ahead of the GA checkpoint: it must be cut back)
    last = (stop_at - 1) // 2 * 2
    saved = json.loads((tmp_path / "seed-7.json").read_text())
    assert saved["ga"]["generation"] == last and not saved["done"]
    assert len(json.loads((tmp_path / "seed-7.nav.json").read_text())["stamps"]) == (stop_at + 1 if stop_at % 2 == 0
                                                                                      else last + 1)
    seen = []
    resumed = evolve_run(ctl, ev_a, te_a, 7, generations=9, population=10, checkpoint_dir=tmp_path, every=2,
                         progress=lambda p, i, n: seen.append(p.generation))
    assert seen == list(range(last + 1, 10))  # it continued from the checkpoint, it did not start again
    _same_run(resumed, whole)
    # started once more, the finished run is read back and equals it again
    seen.clear()
    again = evolve_run(ctl, ev_a, te_a, 7, generations=9, population=10, checkpoint_dir=tmp_path, every=2,
                       progress=lambda p, i, n: seen.append(p.generation))
    assert seen == [] and again.seconds == resumed.seconds
    _same_run(again, whole)


def test_batch_noise_from_the_ga_equals_the_batch_counter():
    ctl = make_controller("oa", "dvpld", CFG)
    arena = _arenas("oa", 30)[0]
    ga1, ga2 = (GA(ctl.spec, 8, ctl.mutation_rate, 3) for _ in range(2))
    counted, keyed = NavFitness(ctl, arena, 3), NavFitness(ctl, arena, 3, ga=ga2)
    for _ in range(4):
        f1, f2 = counted(ga1.ask_flat()), keyed(ga2.ask_flat())
        assert np.array_equal(f1, f2)
        ga1.tell(f1)
        ga2.tell(f2)
    assert counted.batches == keyed.batches == 4


def test_corrupt_and_foreign_checkpoints_are_refused_before_running(tmp_path):
    ctl = make_controller("lf", "fvpld", CFG)
    ev_a, te_a = _arenas()
    evolve_runs(ctl, ev_a, te_a, [1, 2], generations=3, population=6, checkpoint_dir=tmp_path, every=1)
    assert check_checkpoints(ctl, ev_a, [1, 2, 3], tmp_path, population=6) == 2
    # another arena (same genome spec): the run record says it is another run
    other = dataclasses.replace(ev_a, starts=ev_a.starts[:2].copy())
    with pytest.raises(VpldError, match=r"seed-1\.nav\.json") as e:
        check_checkpoints(ctl, other, [1, 2], tmp_path, population=6)
    assert "another run" in str(e.value)
    # another ANN (another genome spec): refused, whatever its hidden layers
    for h in ((16,), (16, 16)):
        with pytest.raises(VpldError, match=r"seed-1\."):
            check_checkpoints(make_controller("lf", "ann", CFG, hidden=h), ev_a, [1], tmp_path, population=6)
    # another population: the GA checkpoint itself refuses
    with pytest.raises(VpldError, match=r"seed-1\.json"):
        check_checkpoints(ctl, ev_a, [1], tmp_path, population=8)
    # a damaged GA checkpoint, then a damaged run record: refused by evolve_runs before run 1 starts
    (tmp_path / "seed-2.json").write_text("{not json")
    started = []
    with pytest.raises(VpldError, match=r"seed-2\.json"):
        evolve_runs(ctl, ev_a, te_a, [1, 2], generations=3, population=6, checkpoint_dir=tmp_path,
                    progress=lambda p, i, n: started.append(p))
    assert started == []
    (tmp_path / "seed-2.json").unlink()
    (tmp_path / "seed-1.nav.json").write_text(json.dumps({"format": "vpld-hw.nav2wd-run/1", "run": "x", "stamps": []}))
    with pytest.raises(VpldError, match=r"seed-1\.nav\.json"):
        evolve_run(ctl, ev_a, te_a, 1, generations=3, population=6, checkpoint_dir=tmp_path)
    (tmp_path / "seed-1.nav.json").unlink()
    with pytest.raises(VpldError, match="missing"):
        evolve_run(ctl, ev_a, te_a, 1, generations=3, population=6, checkpoint_dir=tmp_path)


def test_cli_checkpoint_every_resumes_and_refuses_a_corrupt_file(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["evolve", "nav2wd", "--task", "oa", "--controller", "dvpld", "--runs", "2", "--seed", "3",
            "--generations", "3", "--population", "6", "--duration", "1", "--checkpoint-every", "2", "--out", str(out)]
    assert main(argv) == 0
    first = json.loads((out / "results.json").read_text())
    assert {p.name for p in (out / "checkpoints").iterdir()} == {"seed-3.json", "seed-3.nav.json", "seed-4.json",
                                                                   "seed-4.nav.json"}
    assert main(argv) == 0  # finished runs are read back: the same results
    again = json.loads((out / "results.json").read_text())
    for a, b in zip(first["runs"], again["runs"]):
        assert a["best_fitness_per_generation"] == b["best_fitness_per_generation"] and a["nav"] == b["nav"]
        assert a["seconds"] == b["seconds"]
    (out / "checkpoints" / "seed-4.json").write_text("[]")
    before = (out / "results.json").read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "seed-4.json" in err
    assert (out / "results.json").read_bytes() == before  # nothing ran, nothing was rewritten
