"""Campaigns (`vpld-hw campaign`): bad configs refused up front, runs resumable and never mixed,
the same results on the local pool and a Dask cluster, a killed worker or Ctrl-C losing nothing."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

import pytest

from vpld_hw.campaign import load_campaign, run_campaign, shipped_campaigns
from vpld_hw.cli import main
from vpld_hw.errors import VpldError
from vpld_hw.interrupt import HOOK_ENV

# what a run's result holds that depends on the machine's speed, not on the seed and settings
_TIMING = {"seconds", "seconds_run", "counts"}


def _untimed(v):
    if isinstance(v, dict):
        return {k: _untimed(x) for k, x in v.items() if k not in _TIMING and not k.endswith("_seconds")}
    return [_untimed(x) for x in v] if isinstance(v, list) else v


def _science(record: dict) -> dict:
    return _untimed(record["results"]["runs"][0])


def _records(d: Path) -> dict:
    return {(p.parent.name, p.name): json.loads(p.read_text()) for p in sorted((d / "runs").glob("*/seed-*.json"))}


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


FAST = """
name = "fast"
seeds = 2
checkpoint_every = 3
[[grid]]
task = "hexapod"
controller = "vpld"
arch = "5-5"
options = { generations = 12 }
[[grid]]
task = "charrec"
controller = "fvpld"
options = { generations = 12 }
seeds = [5]
"""

# two runs checkpointed every 4 generations; the tests hold them at a phase (tests/conftest.py Hooks),
# so how long a run takes does not decide where it is interrupted or killed
SHORT = """
name = "short"
seeds = [3, 4]
retries = 1
checkpoint_every = 4
[[grid]]
task = "nav2wd"
controller = "ann"
options = { task = "oa", generations = 16, population = 30 }
"""
SHORT_ARGV = ["--controller", "ann", "--task", "oa", "--generations", "16", "--population", "30"]


# ----------------------------------------------------------------------------- configs


def test_shipped_configs_load_and_name_their_cells():
    ship = shipped_campaigns()
    assert {"smoke", "chapter4", "chapter5", "chapter6-hexapod", "chapter6-2wd", "chapter6-charrec"} <= set(ship)
    for name in ship:
        c = load_campaign(name)
        assert c.cells and c.n_runs == sum(len(cell.seeds) for cell in c.cells)
        assert len({cell.key for cell in c.cells}) == len(c.cells)
    ch4 = load_campaign("chapter4")
    tasks = {(cell.task, cell.controller) for cell in ch4.cells}
    assert {("hexapod", "vpld"), ("hexapod", "ann"), ("nav2wd", "dvpld"), ("nav2wd", "fvpld"), ("nav2wd", "ann")} <= tasks
    assert any(cell.options.get("backend") == "ehw-sim" for cell in ch4.cells)
    assert all(len(cell.seeds) >= 100 for cell in ch4.cells)  # the thesis's 100-300 seeds per cell


@pytest.mark.parametrize("entry, text, field", [
    ("task", 'task = "hexapodd"\ncontroller = "vpld"', "grid[0].task"),
    ("controller", 'task = "nav2wd"\ncontroller = "vpld"', "grid[0].controller"),
    ("arch", 'task = "hexapod"\ncontroller = "vpld"\narch = ["5-5", "7-7"]', "grid[0].arch"),
    ("arch on ann", 'task = "hexapod"\ncontroller = "ann"\narch = "5-5"', "grid[0].arch"),
    ("option", 'task = "charrec"\ncontroller = "dvpld"\noptions = { mutation_rte = 2 }', "grid[0].options"),
    ("option value", 'task = "charrec"\ncontroller = "dvpld"\noptions = { generations = -3 }', "grid[0].options"),
    ("reserved", 'task = "charrec"\ncontroller = "dvpld"\noptions = { seed = 3 }', "grid[0].options.seed"),
    ("key", 'task = "charrec"\ncontroler = "dvpld"', "grid[0].controler"),
])
def test_a_bad_entry_fails_before_any_run_naming_it(tmp_path, capsys, entry, text, field):
    cfg = _write(tmp_path, "bad.toml", f'name = "bad"\n[[grid]]\ntask = "hexapod"\ncontroller = "vpld"\n'
                                       f'options = {{ generations = 2 }}\n[[grid]]\n{text}\n')
    # the good first entry is checked too, but the bad second one is named
    with pytest.raises(VpldError) as e:
        load_campaign(cfg)
    assert field.replace("grid[0]", "grid[1]") in str(e.value)
    out = tmp_path / "out"
    assert main(["campaign", str(cfg), "--out", str(out)]) == 2
    assert field.replace("grid[0]", "grid[1]") in capsys.readouterr().err
    assert not out.exists()  # nothing started


def test_duplicate_cells_and_bad_seeds_are_refused(tmp_path):
    dup = _write(tmp_path, "dup.toml", '[[grid]]\ntask = "hexapod"\ncontroller = "vpld"\narch = ["5-5", "5-5"]\n')
    with pytest.raises(VpldError, match="duplicate cell"):
        load_campaign(dup)
    seeds = _write(tmp_path, "seeds.toml", 'seeds = [1, 1]\n[[grid]]\ntask = "hexapod"\ncontroller = "vpld"\n')
    with pytest.raises(VpldError, match="seeds"):
        load_campaign(seeds)


SWEEP = """
name = "sweep"
seeds = 1
[[grid]]
task = "nav2wd"
controller = "dvpld"
base_arch = "nav2wd-lf-d"
layers = [[4, 4], [8, 4, 4]]
options = { task = "lf", generations = 3, population = 10 }
sweep = ["layers"]
"""


def test_a_layers_sweep_runs_derived_architectures(tmp_path):
    from vpld_hw.arch import load, resolve

    c = load_campaign(_write(tmp_path, "sweep.toml", SWEEP))
    assert [cell.sweep for cell in c.cells] == [{"layers": [4, 4]}, {"layers": [8, 4, 4]}]
    out = tmp_path / "out"
    assert main(["campaign", str(tmp_path / "sweep.toml"), "--out", str(out), "--threads-per-run", "1"]) == 0
    for cell in c.cells:
        arch = load(out / cell.arch_file)
        base = resolve("nav2wd-lf-d")
        assert list(arch.layers) == cell.sweep["layers"] and arch.inputs == base.inputs and arch.table == base.table
        rec = json.loads((out / "runs" / cell.key / "seed-0.json").read_text())
        assert rec["results"]["meta"]["arch"] == arch.name and str(out / cell.arch_file) in rec["command"]
    # a change the architecture loader refuses fails the config up front, naming the entry
    bad = _write(tmp_path, "bad.toml", SWEEP.replace("[8, 4, 4]", "[8, 0]"))
    with pytest.raises(VpldError, match=r"grid\[0\].*bad derived architecture"):
        load_campaign(bad)
    with pytest.raises(VpldError, match="base_arch"):
        load_campaign(_write(tmp_path, "nobase.toml", SWEEP.replace('base_arch = "nav2wd-lf-d"\n', "")))
    # a valid architecture the task cannot use (characters: a multiple of 26 outputs): refused up front
    # too, by the task's own rule with the cell's options applied (52-26 is fine: one output a letter)
    chars = SWEEP.replace('"nav2wd"', '"charrec"').replace("nav2wd-lf-d", "charrec-d-52-78") \
        .replace(", population = 10", "").replace('task = "lf", ', "")
    ok = load_campaign(_write(tmp_path, "chars.toml", chars.replace("[[4, 4], [8, 4, 4]]", "[[52, 26]]")))
    assert [c.sweep["layers"] for c in ok.cells] == [[52, 26]]
    with pytest.raises(VpldError, match=r"grid\[0\]\.arch.*does not suit the task.*multiple of 26"):
        load_campaign(_write(tmp_path, "misfit.toml", chars.replace("[[4, 4], [8, 4, 4]]", "[[52, 25]]")))


# ----------------------------------------------------------------------------- running


@pytest.fixture(scope="module")
def fast_local(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fast")
    cfg = _write(tmp, "fast.toml", FAST)
    out = tmp / "local"
    assert main(["campaign", str(cfg), "--out", str(out), "--workers", "2", "--threads-per-run", "1"]) == 0
    return cfg, out


def test_every_run_recorded_with_config_code_and_its_command(fast_local):
    cfg, out = fast_local
    c = load_campaign(cfg)
    recs = _records(out)
    assert len(recs) == c.n_runs == 3
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["config_hash"] == c.hash and meta["code"]["source_hash"]
    for (key, _), r in recs.items():
        assert r["cell_key"] == key and r["config_hash"] == c.hash and r["code"] == meta["code"]
        assert r["versions"]["numba"] and r["starts"] == 1
        assert r["results"]["runs"][0]["seed"] == r["seed"]
    assert not (out / ".work").exists()  # nothing left in progress
    # the recorded command reproduces the run exactly
    r = recs[(c.cells[0].key, "seed-1.json")]
    again = out.parent / "again"
    assert main(shlex.split(r["command"].replace("OUT", str(again)))[1:]) == 0
    assert _science({"results": json.loads((again / "results.json").read_text())}) == _science(r)


def test_same_results_on_a_dask_cluster(fast_local, tmp_path):
    distributed = pytest.importorskip("distributed")
    cfg, out = fast_local
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = run_campaign(load_campaign(cfg), tmp_path / "dask", scheduler=cl.scheduler_address, workers=2, threads=1)
    assert res.done == 3 and res.failed == 0
    local, dask = _records(out), _records(tmp_path / "dask")
    assert local.keys() == dask.keys()
    for k in local:
        assert _science(dask[k]) == _science(local[k]), k
    assert {r["worker"]["pid"] for r in dask.values()}.isdisjoint({os.getpid()})


def test_restart_skips_done_runs_and_refuses_other_configs_or_code(fast_local, tmp_path):
    cfg, out = fast_local
    import shutil

    d = tmp_path / "c"
    shutil.copytree(out, d)
    before = _records(d)
    victim = min((d / "runs").glob("*/seed-*.json"))
    victim.unlink()
    stamps = {p: p.stat().st_mtime_ns for p in (d / "runs").glob("*/seed-*.json")}
    res = run_campaign(load_campaign(cfg), d, workers=1, threads=1)
    assert (res.done, res.skipped) == (1, 2)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # the others were not touched
    after = _records(d)
    assert after.keys() == before.keys()
    assert all(_science(after[k]) == _science(before[k]) for k in before)
    # another config into the same directory: refused, nothing written
    other = _write(tmp_path, "other.toml", FAST.replace("seeds = 2", "seeds = 3"))
    with pytest.raises(VpldError, match="another config"):
        run_campaign(load_campaign(other), d)
    # results of other code: refused
    meta = json.loads((d / "campaign.json").read_text())
    meta["code"]["source_hash"] = "0" * 16
    (d / "campaign.json").write_text(json.dumps(meta))
    with pytest.raises(VpldError, match="another code version"):
        run_campaign(load_campaign(cfg), d)
    assert _records(d).keys() == before.keys()
    (d / "campaign.json").write_text('{"format": "something else"}')
    assert main(["campaign", str(cfg), "--out", str(d)]) == 2


def test_a_run_whose_command_refuses_its_input_is_recorded_as_failed(tmp_path):
    # melanoma with a features file that is not one: found only by the run itself
    bad = _write(tmp_path, "features.npz", "not an npz")
    cfg = _write(tmp_path, "f.toml", f'retries = 1\nseeds = 1\n[[grid]]\ntask = "melanoma"\ncontroller = "dvpld"\n'
                                     f'options = {{ features = "{bad}", generations = 2 }}\n'
                                     '[[grid]]\ntask = "hexapod"\ncontroller = "vpld"\noptions = { generations = 3 }\n')
    out = tmp_path / "out"
    assert main(["campaign", str(cfg), "--out", str(out), "--threads-per-run", "1"]) == 1
    failed = list((out / "failed").glob("*/seed-0.json"))
    # the command refused its input (exit 2): recorded at once, not retried (it would refuse again)
    assert len(failed) == 1 and json.loads(failed[0].read_text())["failures"] == 1
    assert "exited 2" in json.loads(failed[0].read_text())["error"]
    assert len(list((out / "runs").glob("*/seed-0.json"))) == 1  # the other cell ran


# ----------------------------------------------------------------------------- faults


def _reference(tmp: Path, seed: int) -> dict:
    """The uninterrupted result of SHORT's run of ``seed``, from its own command line."""
    out = tmp / f"ref-{seed}"
    assert main(["evolve", "nav2wd", *SHORT_ARGV, "--runs", "1", "--seed", str(seed), "--out", str(out)]) == 0
    return _science({"results": json.loads((out / "results.json").read_text())})


@pytest.fixture(scope="module")
def short_refs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("refs")
    return {s: _reference(tmp, s) for s in (3, 4)}


def _start(hooks, cfg: Path, out: Path, *, sigint_ignored: bool = True) -> subprocess.Popen:
    # the installed package (not the source tree: cwd is the test's directory)
    return hooks.start(["campaign", cfg, "--out", out, "--workers", "2", "--threads-per-run", "1"],
                       ignored=sigint_ignored, cwd=cfg.parent)


def _runs(trace: list[dict], seed: int) -> list[list[int]]:
    """Per start of the run of ``seed`` (a `campaign.run` arrival; the warm-up is before it), the
    generations it evolved."""
    out, mine = [], set()
    for r in trace:
        if r["phase"] == "campaign.run" and r["seed"] == seed:
            out.append([])
            mine.add(r["pid"])
        elif r["phase"] == "campaign.run" and r["pid"] in mine:
            mine.discard(r["pid"])  # that worker went on to another run
        elif r["phase"] == "evolve.generation" and r["pid"] in mine and r["seed"] == seed and out:
            out[-1].append(r["generation"])
    return out


def _check_resumed(out: Path, refs: dict) -> dict:
    recs = {r["seed"]: r for r in _records(out).values()}
    assert sorted(recs) == [3, 4] and not (out / "failed").exists() and not (out / ".work").exists()
    for s, r in recs.items():
        assert _science(r) == refs[s], s  # identical to the uninterrupted run
        assert r["wall_seconds"] > 0
    return recs


def test_a_killed_worker_loses_only_its_run_which_is_retried(tmp_path, hooks, short_refs):
    cfg = _write(tmp_path, "short.toml", SHORT)
    out = tmp_path / "out"
    hooks.pause("evolve.checkpoint", generation=4)  # both runs held mid-run, at their checkpoint of generation 4
    proc = _start(hooks, cfg, out)
    victim = hooks.wait("evolve.checkpoint", proc)[0]
    os.kill(victim["pid"], signal.SIGKILL)
    hooks.release("evolve.checkpoint")
    rc, err = hooks.finish(proc)
    assert rc == 0, err
    recs = _check_resumed(out, short_refs)
    for s, r in recs.items():
        assert r["starts"] == (2 if s == victim["seed"] else 1)  # the other run was not touched
    # the retried run went on from its checkpoint: generations 5.. (not from 0)
    assert [g[0] for g in _runs(hooks.trace(), victim["seed"])] == [0, 5]


# where Ctrl-C lands: the phase a process is held at when the test presses it (SIGINT to the
# campaign's process group, as a terminal sends it), with SIGINT inherited ignored or not
# (phase, its details, processes held there: the campaign or both workers, SIGINT inherited ignored)
PHASES = {
    "before the first run": ("campaign.start", {}, 1, True),
    "during the warm-up": ("campaign.warm-up", {}, 2, True),
    "mid-run": ("evolve.checkpoint", {"generation": 4}, 2, False),
    "mid-run, SIGINT inherited ignored": ("evolve.checkpoint", {"generation": 8}, 2, True),
    "while a run is being recorded": ("campaign.record", {}, 1, True),
    "just after a run was recorded": ("campaign.recorded", {}, 1, False),
}


@pytest.mark.parametrize("where", list(PHASES))
def test_ctrl_c_then_the_same_command_resumes_with_nothing_lost_or_duplicated(tmp_path, hooks, short_refs, where):
    phase, match, count, ignored = PHASES[where]
    cfg = _write(tmp_path, "short.toml", SHORT)
    out = tmp_path / "out"
    hooks.pause(phase, **match)
    proc = _start(hooks, cfg, out, sigint_ignored=ignored)
    held = hooks.wait(phase, proc, count=count)[0]
    os.killpg(proc.pid, signal.SIGINT)
    rc, err = hooks.finish(proc)
    assert rc == 130 and "interrupted: run the same command again" in err, err
    hooks.wait_gone(proc.pid)  # no worker left running
    first = len(hooks.trace())
    recorded = {p: p.read_bytes() for p in (out / "runs").glob("*/seed-*.json")}
    if phase == "campaign.start":
        assert not recorded and not (out / ".work").exists()
    elif phase == "campaign.warm-up":
        assert not recorded and not list(out.glob(".work/*/seed-*/out/checkpoints/*"))
    elif phase == "evolve.checkpoint":  # the runs' progress is kept
        for s in (3, 4):
            ck = json.loads(next(out.glob(f".work/*/seed-{s}/out/checkpoints/seed-{s}.json")).read_text())
            assert ck["ga"]["generation"] == match["generation"] and not ck["done"]
    elif phase == "campaign.record":  # the finished run, not yet recorded, is kept in .work
        assert not recorded and next(out.glob(f".work/*/seed-{held['seed']}/out/results.json"))
    else:
        assert [p.name for p in recorded] == [f"seed-{held['seed']}.json"]
    hooks.release(phase)

    proc = _start(hooks, cfg, out, sigint_ignored=ignored)
    rc, err = hooks.finish(proc)
    assert rc == 0, err
    recs = _check_resumed(out, short_refs)
    assert all(p.read_bytes() == b for p, b in recorded.items())  # a record is written once
    again = hooks.trace()[first:]
    for s, r in recs.items():
        runs = _runs(again, s)
        if phase == "campaign.start":
            assert r["starts"] == 1 and [g[0] for g in runs] == [0]
        elif phase == "campaign.warm-up":
            assert r["starts"] == 2 and [g[0] for g in runs] == [0]  # nothing had been evolved
        elif phase == "evolve.checkpoint":
            assert r["starts"] == 2 and [g[0] for g in runs] == [match["generation"] + 1]  # from the checkpoint
        elif s == held["seed"]:  # finished before the interrupt: never evolved again
            assert runs == [] and r["starts"] == (2 if phase == "campaign.record" else 1)
            # recorded by the second start, with the first one's wall time of the run (not the recording's)
            assert r["wall_seconds"] >= r["results"]["runs"][0]["seconds_run"] > 0
        else:
            assert r["starts"] == 2


def test_a_second_ctrl_c_stops_the_campaign_at_once(tmp_path, hooks, short_refs):
    cfg = _write(tmp_path, "short.toml", SHORT)
    out = tmp_path / "out"
    hooks.pause("evolve.checkpoint", generation=4)
    hooks.pause("interrupt.first")  # the campaign holds in its handling of the first Ctrl-C
    proc = _start(hooks, cfg, out)
    hooks.wait("evolve.checkpoint", proc, count=2)
    os.killpg(proc.pid, signal.SIGINT)
    hooks.wait("interrupt.first", proc)
    os.killpg(proc.pid, signal.SIGINT)
    rc, err = hooks.finish(proc)
    assert rc == 130 and "vpld-hw: stopped at once" in err and "runs finished now" not in err, err  # no unwinding
    hooks.wait_gone(proc.pid)  # its workers with it
    for s in (3, 4):
        assert json.loads(next(out.glob(f".work/*/seed-{s}/out/checkpoints/seed-{s}.json")).read_text())["ga"][
            "generation"] == 4
    hooks.release("evolve.checkpoint")
    hooks.release("interrupt.first")
    first = len(hooks.trace())
    rc, err = hooks.finish(_start(hooks, cfg, out))
    assert rc == 0, err
    recs = _check_resumed(out, short_refs)
    assert all(r["starts"] == 2 and [g[0] for g in _runs(hooks.trace()[first:], s)] == [5] for s, r in recs.items())


def test_sigterm_to_the_campaign_alone_stops_its_workers_too(tmp_path, hooks, short_refs):
    """`kill PID` (a batch system, `timeout`): the workers do not go on as orphans, the runs resume."""
    cfg = _write(tmp_path, "short.toml", SHORT)
    out = tmp_path / "out"
    hooks.pause("evolve.checkpoint", generation=4)
    proc = _start(hooks, cfg, out)
    hooks.wait("evolve.checkpoint", proc, count=2)
    os.kill(proc.pid, signal.SIGTERM)  # the campaign process only, not its group
    rc, err = hooks.finish(proc)
    assert rc == 143 and "interrupted" in err, err
    hooks.wait_gone(proc.pid)
    hooks.release("evolve.checkpoint")
    rc, err = hooks.finish(_start(hooks, cfg, out))
    assert rc == 0, err
    assert all(r["starts"] == 2 for r in _check_resumed(out, short_refs).values())


# ----------------------------------------------------------------------------- the shipped smoke campaign


def test_the_shipped_smoke_campaign_runs_and_reports(tmp_path):
    """`vpld-hw campaign smoke` then `vpld-hw report`: every task's table filled from the real runs,
    the thesis's figures beside, the page's images on disk."""
    out = tmp_path / "smoke"
    assert main(["campaign", "smoke", "--out", str(out), "--workers", "2", "--threads-per-run", "1"]) == 0
    c = load_campaign("smoke")
    recs = _records(out)
    assert len(recs) == c.n_runs and not (out / "failed").exists()
    assert main(["report", str(out)]) == 0
    rep = json.loads((out / "report" / "report.json").read_text())
    tasks = {t["task"]: t for t in rep["tables"] if t["kind"] == "task"}
    assert set(tasks) == {"hexapod", "nav2wd", "charrec", "melanoma"}
    by_name = {cell.name: cell for cell in c.cells}
    for t in tasks.values():
        for row in t["rows"]:
            cell = by_name[row["cell"]]
            mine = [r for (key, _), r in recs.items() if key == cell.key]
            assert row["done"] == len(mine) == len(cell.seeds)
            best = sorted(r["results"]["runs"][0]["best_fitness"] for r in mine)
            assert row["best_fitness_median"] == pytest.approx((best[0] + best[-1]) / 2)
        assert any(v is not None for row in t["rows"] for k, v in row.items() if k.startswith("thesis."))
    html = (out / "report" / "report.html").read_text()
    for img in {m for m in __import__("re").findall(r'src="([^"]+\.png)"', html)}:
        assert (out / "report" / img).stat().st_size > 5000


def test_a_killed_dask_worker_is_replaced_and_its_run_rescheduled(tmp_path, hooks, short_refs, monkeypatch):
    distributed = pytest.importorskip("distributed")
    import threading

    c = load_campaign(_write(tmp_path, "short.toml", SHORT))
    out = tmp_path / "out"
    hooks.pause("evolve.checkpoint", generation=4)
    monkeypatch.setenv(HOOK_ENV, str(hooks.dir))  # the cluster's workers inherit it
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        box: dict = {}
        th = threading.Thread(target=lambda: box.update(res=run_campaign(c, out, scheduler=cl.scheduler_address,
                                                                         threads=1)))
        th.start()
        t0 = time.time()
        while not hooks.held("evolve.checkpoint") and th.is_alive() and time.time() - t0 < 600:
            time.sleep(0.02)
        victim = hooks.held("evolve.checkpoint")[0]
        os.kill(victim["pid"], signal.SIGKILL)
        hooks.release("evolve.checkpoint")
        th.join(timeout=600)
    assert box["res"].done == 2 and box["res"].failed == 0
    for s, r in _check_resumed(out, short_refs).items():
        assert r["starts"] == (2 if s == victim["seed"] else 1)


@pytest.mark.parametrize("argv", [
    ("hexapod", "--controller", "vpld", "--generations", "3"),
    ("nav2wd", "--controller", "dvpld", "--task", "lf", "--generations", "2", "--population", "10"),
    ("charrec", "--controller", "fvpld", "--generations", "3", "--noise-trials", "2"),
    ("melanoma", "--controller", "fvpld", "--synthetic", "16", "--generations", "3"),
])
def test_evolve_no_plots_writes_the_records_only(cli, tmp_path, argv):
    """The campaign runs every evolve command with --no-plots: the same results.json, no PNG."""
    with_plots, without = tmp_path / "p", tmp_path / "n"
    assert cli("evolve", *argv, "--seed", "4", "--out", with_plots)[0] == 0
    code, _, err = cli("evolve", *argv, "--seed", "4", "--out", without, "--no-plots")
    assert code == 0, err
    assert not list(without.rglob("*.png")) and list(with_plots.rglob("*.png"))
    got = {p.relative_to(without) for p in without.rglob("*.json")}
    assert got and got == {p.relative_to(with_plots) for p in with_plots.rglob("*.json")}
    for rel in got:
        if rel.name == "results.json":
            a, b = (json.loads((d / rel).read_text()) for d in (with_plots, without))
            assert [r["best_fitness_per_generation"] for r in a["runs"]] == \
                [r["best_fitness_per_generation"] for r in b["runs"]]


def test_a_worker_compiles_a_cell_once_outside_its_timed_runs(tmp_path):
    """Each worker process runs a cell's command once for one generation, unrecorded, before its
    first timed run of that cell (numba's first-call compile stays out of the runs' seconds)."""
    from vpld_hw.campaign import runner

    c = load_campaign(_write(tmp_path, "w.toml", 'name = "w"\nseeds = 2\n[[grid]]\ntask = "charrec"\n'
                                                 'controller = "fvpld"\noptions = { generations = 4, noise_trials = 2 }\n'))
    cell = c.cells[0]
    job = {"dir": str(tmp_path / "d"), "cell": cell.to_json(), "checkpoint_every": 2, "threads": 1,
           "config_hash": c.hash, "code": {}, "versions": {}}
    runner._WARMED.discard(cell.key)
    recs = [runner.execute({**job, "seed": s}) for s in (0, 1)]
    logs = [(tmp_path / "d" / ".work" / cell.key / f"seed-{s}" / "log.txt").read_text() for s in (0, 1)]
    assert [log.count("solved;") for log in logs] == [2, 1]  # warm-up + run, then the run alone
    assert not any((tmp_path / "d" / ".work" / cell.key / f"seed-{s}" / "warm-up").exists() for s in (0, 1))
    assert cell.key in runner._WARMED
    # the warm-up leaves the record what the recorded command alone gives
    for s, rec in zip((0, 1), recs):
        assert "--generations 4" in rec["command"] and rec["results"]["runs"][0]["seed"] == s
        out = tmp_path / f"again-{s}"
        argv = shlex.split(rec["command"].removeprefix("vpld-hw "))
        argv[argv.index("--out") + 1] = str(out)
        assert main(argv) == 0
        again = json.loads((out / "results.json").read_text())
        assert again["runs"][0]["best_fitness_per_generation"] == rec["results"]["runs"][0]["best_fitness_per_generation"]


def test_cells_option_runs_only_the_chosen_cells(tmp_path, capsys):
    cfg = _write(tmp_path, "c.toml", 'name = "c"\nseeds = 2\n[defaults]\ngenerations = 3\n'
                                     '[[grid]]\ntask = "hexapod"\ncontroller = ["vpld", "ann"]\n')
    out = tmp_path / "out"
    bad = tmp_path / "bad"
    assert main(["campaign", str(cfg), "--out", str(bad), "--cells", "*cnn*"]) == 2
    assert "--cells" in capsys.readouterr().err and not bad.exists()
    assert main(["campaign", str(cfg), "--out", str(out), "--cells", "hexapod ann*", "--threads-per-run", "1"]) == 0
    c = load_campaign(cfg)
    by = {cell.controller: cell for cell in c.cells}
    assert sorted(p.name for p in (out / "runs" / by["ann"].key).iterdir()) == ["seed-0.json", "seed-1.json"]
    assert not (out / "runs" / by["vpld"].key).exists()
    # the rest of the campaign runs later into the same directory; the chosen cells' runs are kept
    before = (out / "runs" / by["ann"].key / "seed-0.json").read_text()
    assert main(["campaign", str(cfg), "--out", str(out), "--threads-per-run", "1"]) == 0
    assert len(list((out / "runs" / by["vpld"].key).iterdir())) == 2
    assert (out / "runs" / by["ann"].key / "seed-0.json").read_text() == before
