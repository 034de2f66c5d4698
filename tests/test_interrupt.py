"""Ctrl-C (and `kill`) in every long command: it stops at once, keeps what it promises (checkpoints,
finished runs), leaves nothing half-written and no process running, and the same command again
ends with the result of a run never interrupted.

Each command is held at a state the test can see (the test-only hook of vpld_hw.interrupt, see
tests/conftest.py Hooks) and interrupted there, never at a moment guessed from timing. The
campaign's own phases are in tests/test_campaign.py.
"""

from __future__ import annotations

import json
import os
import re
import signal
from pathlib import Path

import numpy as np
import pytest

from vpld_hw.cli import main

# (argv without --out, the hook phase to hold at, output is a file instead of a directory)
CASES = {
    "hexapod": (["evolve", "hexapod", "--controller", "vpld", "--generations", "30", "--checkpoint-every", "5",
                 "--runs", "2", "--seed", "1", "--no-plots"], "evolve.checkpoint"),
    "hexapod, co-simulated EHW": (["evolve", "hexapod", "--controller", "vpld", "--backend", "ehw-sim",
                                   "--generations", "6", "--checkpoint-every", "2", "--runs", "2", "--seed", "1",
                                   "--no-plots"], "evolve.checkpoint"),
    "nav2wd": (["evolve", "nav2wd", "--controller", "dvpld", "--task", "lf", "--generations", "12", "--population",
                "20", "--checkpoint-every", "3", "--runs", "2", "--no-plots"], "evolve.checkpoint"),
    "charrec": (["evolve", "charrec", "--controller", "dvpld", "--generations", "40", "--noise-trials", "2",
                 "--checkpoint-every", "5", "--runs", "2", "--no-plots"], "evolve.checkpoint"),
    # no checkpoints (its runs take a second): Ctrl-C leaves no output, the same command redoes it
    "melanoma": (["evolve", "melanoma", "--controller", "dvpld", "--synthetic", "16", "--generations", "10",
                  "--runs", "2", "--no-plots"], "evolve.generation"),
    "features melanoma": (["features", "melanoma", "--synthetic", "16"], "features.image"),
    # the timing comparison: soft runs, then co-simulated ones (checkpointed)
    "compare hexapod": (["compare", "hexapod", "--runs", "2", "--generations", "2", "--checkpoint-every", "1"],
                        "evolve.checkpoint"),
}


# A co-simulated run resumed on a fresh simulator reads the COMMITS register once more before its
# first commit (the driver does not know the count yet: vpld_hw.driver.vpld, 1 read, 3 clocks) than
# the same run on the simulator its predecessors used: real work, not part of the result.
_SESSION = {"bus_reads", "cycles"}


def _untimed(v):
    """Without what depends on the machine's speed: seconds, and the deployments modelled from them.
    The work counts stay (a resumed run reports the whole run's work), but for ``_SESSION``."""
    if isinstance(v, dict):
        return {k: _untimed(x) for k, x in v.items() if "seconds" not in k and k != "modelled" and k not in _SESSION}
    return [_untimed(x) for x in v] if isinstance(v, list) else v


def _result_file(out: Path) -> Path:
    return out if out.suffix == ".npz" else out / ("compare.json" if out.name.startswith("cmp") else "results.json")


def _result(out: Path) -> dict:
    """What the command computed, without what depends on the machine's speed."""
    f = _result_file(out)
    if f.suffix == ".npz":
        with np.load(f, allow_pickle=False) as z:
            return {k: z[k].tolist() for k in z.files}
    return _untimed(json.loads(f.read_text())["runs"])


def _out(tmp: Path, name: str, case: str) -> Path:
    return tmp / (f"{name}.npz" if case.startswith("features") else f"cmp-{name}" if case.startswith("compare")
                  else name)


def _reference(tmp: Path, case: str, hooks_cls, monkeypatch) -> tuple[dict, list[dict]]:
    """The uninterrupted result, and the phase arrivals of its process (the same command passes the
    same ones, in the same order)."""
    argv, phase = CASES[case]
    ref_hooks = hooks_cls(tmp / "ref-hooks")
    monkeypatch.setenv("VPLD_HW_TEST_HOOKS", str(ref_hooks.dir))
    out = _out(tmp, "ref", case)
    assert main([*argv, "--out", str(out)]) == 0
    monkeypatch.delenv("VPLD_HW_TEST_HOOKS")
    return _result(out), [r for r in ref_hooks.trace() if r["phase"] == phase]


def _run_of(r: dict):
    """Which run of the command a phase arrival belongs to (None: the command has no runs)."""
    if "path" in r:  # OUT/checkpoints/seed-S.json, seed-S-ground.json, ...
        return re.search(r"seed-(\d+)", Path(r["path"]).name).group(1)
    return r.get("seed")


def _hold_point(arrivals: list[dict]) -> int:
    """Which arrival to hold at: mid-way through the second run (the first one finished), or
    mid-way through the command."""
    runs = [_run_of(r) for r in arrivals]
    later = [i for i, x in enumerate(runs) if x != runs[0]] or list(range(len(runs)))
    return later[len(later) // 2] + 1


@pytest.mark.parametrize("case", list(CASES))
def test_ctrl_c_stops_keeps_what_is_finished_and_the_same_command_resumes(tmp_path, hooks, monkeypatch, case):
    argv, phase = CASES[case]
    ref, arrivals = _reference(tmp_path, case, type(hooks), monkeypatch)
    n = _hold_point(arrivals)
    out = _out(tmp_path, "out", case)
    hooks.pause(phase, n=n)
    proc = hooks.start([*argv, "--out", out], ignored=True, cwd=tmp_path)  # SIGINT inherited ignored: the worst case
    held = hooks.wait(phase, proc)[0]
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
    rc, err = hooks.finish(proc)
    assert rc == 130 and "vpld-hw: interrupted" in err, err
    hooks.wait_gone(proc.pid)  # nothing left running (a co-simulator included)
    assert not _result_file(out).exists()
    assert not list(out.parent.glob(f".{out.name}*.tmp"))  # nothing half-written beside it
    if phase == "evolve.checkpoint":  # the run in progress keeps its checkpoint, the finished one its last
        ck = json.loads(Path(held["path"]).read_text())
        assert ck["ga"]["generation"] == held["generation"] and not ck["done"]
        ckdir = Path(held["path"]).parent
        earlier = {Path(r["path"]).name for r in arrivals[:n]} - {Path(held["path"]).name}
        assert earlier and all(json.loads((ckdir / name).read_text())["done"] for name in earlier)
    hooks.release(phase)
    first = len(hooks.trace())

    proc = hooks.start([*argv, "--out", out], ignored=True, cwd=tmp_path)
    rc, err = hooks.finish(proc, limit=600)
    assert rc == 0, err
    assert _result(out) == ref  # identical to the run never interrupted
    if phase == "evolve.checkpoint":
        again = [r for r in hooks.trace()[first:] if r["phase"] == "evolve.generation" and r["checkpoint"]]
        done_seeds = {r["seed"] for r in arrivals[:n]} - {held["seed"]}
        assert not [r for r in again if r["seed"] in done_seeds]  # a finished run is not evolved again
        assert [r["generation"] for r in again if r["seed"] == held["seed"]][0] == held["generation"] + 1


@pytest.mark.parametrize("case", ["hexapod, co-simulated EHW", "nav2wd"])
def test_a_second_ctrl_c_stops_at_once(tmp_path, hooks, monkeypatch, case):
    """The first Ctrl-C is held in its handling (as if a slow clean-up); the second ends the process
    there, without unwinding, and leaves no process behind; the checkpoints still resume."""
    argv, phase = CASES[case]
    ref, arrivals = _reference(tmp_path, case, type(hooks), monkeypatch)
    out = _out(tmp_path, "out", case)
    hooks.pause(phase, n=_hold_point(arrivals))
    hooks.pause("interrupt.first")
    proc = hooks.start([*argv, "--out", out], ignored=False, cwd=tmp_path)
    held = hooks.wait(phase, proc)[0]
    os.killpg(proc.pid, signal.SIGINT)
    hooks.wait("interrupt.first", proc)
    os.killpg(proc.pid, signal.SIGINT)
    rc, err = hooks.finish(proc)
    assert rc == 130 and "vpld-hw: stopped at once" in err and "vpld-hw: interrupted" not in err, err
    hooks.wait_gone(proc.pid)
    assert json.loads(Path(held["path"]).read_text())["ga"]["generation"] == held["generation"]
    hooks.release(phase)
    hooks.release("interrupt.first")
    proc = hooks.start([*argv, "--out", out], ignored=False, cwd=tmp_path)
    rc, err = hooks.finish(proc, limit=600)
    assert rc == 0, err
    assert _result(out) == ref


def test_sigterm_stops_an_evolve_command_like_ctrl_c(tmp_path, hooks, monkeypatch):
    argv, phase = CASES["nav2wd"]
    ref, arrivals = _reference(tmp_path, "nav2wd", type(hooks), monkeypatch)
    out = tmp_path / "out"
    hooks.pause(phase, n=_hold_point(arrivals))
    proc = hooks.start([*argv, "--out", out], ignored=False, cwd=tmp_path)
    hooks.wait(phase, proc)
    proc.terminate()
    rc, err = hooks.finish(proc)
    assert rc == 143 and "vpld-hw: interrupted" in err, err
    hooks.release(phase)
    assert main([*argv, "--out", str(out)]) == 0  # in-process this time: the same files, the same result
    assert _result(out) == ref


def test_the_handler_raises_in_the_main_thread_then_restores_what_was_there():
    from vpld_hw import interrupt

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    seen = {}
    with interrupt.handling():
        with interrupt.handling():  # nested: a no-op
            assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
            try:
                signal.raise_signal(signal.SIGTERM)
                seen["not interrupted"] = True
            except KeyboardInterrupt:
                seen.update(signal=interrupt.requested(), status=interrupt.exit_status())
    assert seen == {"signal": signal.SIGTERM, "status": 143}
    assert {s: signal.getsignal(s) for s in before} == before  # restored
    assert interrupt.requested() is None and interrupt.exit_status() == 130
