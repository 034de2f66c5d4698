"""Running a campaign: every (cell, seed) once, on a local process pool or a Dask cluster.

Layout of the campaign directory::

    DIR/campaign.json                     the config, its hash, the code version, the cells
    DIR/runs/<cell key>/seed-<S>.json     one finished run (written atomically, by the client)
    DIR/failed/<cell key>/seed-<S>.json   a run that failed more often than ``retries`` allows
    DIR/.work/<cell key>/seed-<S>/        a run in progress: its evolve output and checkpoints

A run is the task's own `vpld-hw evolve <task> ... --runs 1 --seed S --out .work/...`
command, called in the worker process, so a campaign run is exactly what a user
gets from that command line (which the record stores). A restarted run finds its
checkpoints in ``.work`` and resumes from them (hexapod, 2WD, characters), so an
interrupted campaign or a killed worker costs at most ``checkpoint_every``
generations of the runs that were in progress; finished runs are never redone and
never written twice. A campaign directory belongs to one config and one code
version: starting another config or changed code on it is refused.

Ctrl-C (SIGINT to the terminal's process group) or SIGTERM to this process, in any
phase (reading the config, before the first run, a worker's warm-up, mid-run, while a
run is recorded): this process alone decides (the local workers ignore SIGINT,
:func:`vpld_hw.interrupt.delegate`); it terminates the workers, waits for them to be
gone, and returns ``interrupted``; the records and checkpoints stay. A second signal
meanwhile SIGKILLs the workers and exits at once (:mod:`vpld_hw.interrupt`). A record
written just before the interrupt whose work directory was not yet removed is cleaned
up by the next start; a run finished but not yet recorded is recorded by it (with the
wall time of the run, kept in its work directory), not run again.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import signal
import socket
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .. import interrupt
from ..cache import write_atomic
from ..errors import VpldError
from .. import registry
from .config import Campaign

__all__ = ["CAMPAIGN_FORMAT", "RUN_FORMAT", "code_version", "estimate", "execute", "plan", "run_campaign", "select_cells", "versions"]

CAMPAIGN_FORMAT = "vpld-hw.campaign/1"
RUN_FORMAT = "vpld-hw.campaign-run/1"


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _package_dirs() -> list[Path]:
    """The folders of the code a run executes: the package, every task's, the platform files."""
    from .. import __path__ as package
    from ..resources import platform_dir

    return sorted({*map(Path, package), *registry.source_dirs(), platform_dir()})


def code_version() -> dict:
    """The package version, a hash of every source and data file it runs, and the git commit if any."""
    import hashlib

    from .. import __version__

    h = hashlib.sha256()
    roots = _package_dirs()
    for root in roots:
        for f in sorted(root.rglob("*")):
            if f.is_file() and f.suffix in (".py", ".toml", ".json", ".txt", ".npz") and "__pycache__" not in f.parts:
                rel = f.relative_to(root.parent)
                if any(r != root and r in f.parents for r in roots):
                    continue  # a nested package root is hashed on its own
                h.update(str(rel).encode() + b"\0" + f.read_bytes() + b"\0")
    git = None
    with contextlib.suppress(Exception):
        import subprocess

        top = Path(__file__).resolve().parents[2]
        r = subprocess.run(["git", "-C", str(top), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=False)
        if r.returncode == 0:
            dirty = subprocess.run(["git", "-C", str(top), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True, timeout=10, check=False).stdout.strip()
            git = r.stdout.strip() + ("+dirty" if dirty else "")
    return {"version": __version__, "source_hash": h.hexdigest()[:16], "git": git}


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for pkg in ("vpld-hw", "numpy", "numba", "amaranth", "matplotlib", "dask", "distributed"):
        with contextlib.suppress(PackageNotFoundError):
            out[pkg] = version(pkg)
    return out


# ----------------------------------------------------------------------------- one run (in a worker)


class RunRefused(RuntimeError):
    """The run's command refused its input (exit 2): trying it again would give the same."""


def _work_dir(root: str | Path, key: str, seed: int) -> Path:
    return Path(root) / ".work" / key / f"seed-{seed}"


def _run_cell_command(argv: list[str]) -> int:
    """`vpld-hw <argv>` in this process, parsed by the cell's task's own parser (argv: evolve TASK ...)."""
    from ..cli.common import run_command, task_parser

    return run_command(task_parser(registry.get(argv[1])), argv)


# cells whose kernels this worker process has compiled (see _warm_up)
_WARMED: set[str] = set()


def _warm_up(argv: list[str], work: Path) -> None:
    """Run the cell's command once for one generation into a scratch directory, untimed and unrecorded.

    numba compiles a kernel at its first call in a process (tens of seconds on a fresh cache), which
    would otherwise land in the GA seconds of the first run of each cell in each worker. A failure
    here is left to the real run, which reports it.
    """
    scratch = work / "warm-up"
    shutil.rmtree(scratch, ignore_errors=True)  # a warm-up interrupted before
    interrupt.hook("campaign.warm-up", key=work.parent.name, seed=int(work.name.removeprefix("seed-")))
    a = list(argv)
    a[a.index("--out") + 1] = str(scratch)
    if "--checkpoint-every" in a:
        i = a.index("--checkpoint-every")
        del a[i:i + 2]
    try:
        with open(work / "log.txt", "a", encoding="utf-8") as log, \
                contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            _run_cell_command([*a, "--generations", "1"])
    except Exception:  # noqa: BLE001 - the timed run meets the same error and records it
        pass
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def execute(job: dict) -> dict:
    """Run one (cell, seed) in this process; return its record (the client writes it).

    ``job``: dir, cell (Cell.to_json()), seed, checkpoint_every, threads, config_hash, code, versions.
    """
    cell, seed = job["cell"], int(job["seed"])
    work = _work_dir(job["dir"], cell["key"], seed)
    work.mkdir(parents=True, exist_ok=True)
    starts = work / "starts.jsonl"
    me = {"host": socket.gethostname(), "pid": os.getpid(), "started": _now()}
    with open(starts, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(me) + "\n")
    n_starts = len(starts.read_text(encoding="utf-8").splitlines())
    out = work / "out"
    # no per-run PNGs: the report draws every figure from the records (saves ~1 s a run)
    argv = [*cell["argv"], "--runs", "1", "--seed", str(seed), "--out", str(out), "--no-plots"]
    if cell.get("arch_file"):  # a derived architecture: the campaign directory's copy
        argv[argv.index("--arch") + 1] = str(Path(job["dir"]) / cell["arch_file"])
    if registry.get(cell["task"]).checkpointing:
        argv += ["--checkpoint-every", str(job["checkpoint_every"])]
    done = out / "results.json"
    wall = work / "wall-seconds.txt"  # the finished run's, for a record made by a later start
    if not done.exists():  # else: finished before the campaign was interrupted, not yet recorded
        with contextlib.suppress(ImportError):
            import numba

            # the pool stays at numba's size (NUMBA_NUM_THREADS must not change once launched:
            # numba re-reads it at every compile); the run uses this many of its threads
            numba.set_num_threads(max(1, min(int(job["threads"]), numba.config.NUMBA_NUM_THREADS)))
        if cell["key"] not in _WARMED:
            _warm_up(argv, work)
            _WARMED.add(cell["key"])
        interrupt.hook("campaign.run", key=cell["key"], seed=seed, starts=n_starts)
        t0 = time.perf_counter()
        with open(work / "log.txt", "a", encoding="utf-8") as log, \
                contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            rc = _run_cell_command(argv)
        if rc != 0 or not done.exists():
            tail = (work / "log.txt").read_text(encoding="utf-8", errors="replace").strip().splitlines()[-5:]
            msg = f"`vpld-hw {' '.join(argv)}` exited {rc}: " + " | ".join(tail)
            raise RunRefused(msg) if rc == 2 else RuntimeError(msg)
        write_atomic(wall, repr(time.perf_counter() - t0))
    results = json.loads(done.read_text(encoding="utf-8"))
    if [r.get("seed") for r in results.get("runs", [])] != [seed]:
        raise RuntimeError(f"{done}: not the result of seed {seed}")
    try:
        wall_seconds = float(wall.read_text(encoding="utf-8"))
    except (FileNotFoundError, ValueError):  # lost with a kill between the two writes: the run's own seconds
        wall_seconds = float(results["runs"][0].get("seconds") or 0.0)
    return {"format": RUN_FORMAT, "cell_key": cell["key"], "cell": {k: v for k, v in cell.items() if k != "seeds"},
            "seed": seed, "config_hash": job["config_hash"], "code": job["code"], "versions": job["versions"],
            "command": "vpld-hw " + shlex.join(argv[:argv.index("--out")] + ["--out", "OUT"] + argv[argv.index("--out") + 2:]),
            "worker": {"host": me["host"], "pid": me["pid"]}, "starts": n_starts,
            "wall_seconds": wall_seconds, "finished": _now(), "results": results}


# ----------------------------------------------------------------------------- the campaign directory


def _record_path(root: Path, kind: str, key: str, seed: int) -> Path:
    return root / kind / key / f"seed-{seed}.json"


def _prepare(c: Campaign, root: Path, code: dict, vers: dict, command: str) -> None:
    """Write campaign.json, or check that the directory is this campaign's (same config, same code)."""
    meta = root / "campaign.json"
    if meta.exists():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise VpldError(f"not JSON: {e}", source=str(meta), field="campaign.json") from None
        if not isinstance(old, dict) or old.get("format") != CAMPAIGN_FORMAT:
            raise VpldError("not a campaign directory", source=str(meta), field="format",
                            value=old.get("format") if isinstance(old, dict) else None, expected=CAMPAIGN_FORMAT)
        if old.get("config_hash") != c.hash:
            raise VpldError("holds a campaign of another config; use another --out", source=str(root),
                            field="config_hash", value=c.hash, expected=f"{old.get('config_hash')} ({old.get('name')})")
        old_code = old.get("code", {}).get("source_hash")
        if old_code != code["source_hash"]:
            raise VpldError("holds results of another code version; use another --out (results of different "
                            "code are never mixed)", source=str(root), field="code.source_hash",
                            value=code["source_hash"], expected=old_code)
    else:
        root.mkdir(parents=True, exist_ok=True)
        write_atomic(meta, json.dumps({"format": CAMPAIGN_FORMAT, "name": c.name, "config_path": c.path,
                                       "config_hash": c.hash, "config": c.config, "code": code, "versions": vers,
                                       "command": command, "created": _now(),
                                       "cells": [cell.to_json() for cell in c.cells]}, indent=1) + "\n")
    for cell in c.cells:  # derived architectures (sweeps), where the runs read them
        if cell.arch_file is not None:
            f = root / cell.arch_file
            if not f.exists() or f.read_text(encoding="utf-8") != cell.arch_toml:
                write_atomic(f, cell.arch_toml)


def _is_done(path: Path, c: Campaign, code: dict) -> bool:
    try:
        r = json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        return False
    return (r.get("format") == RUN_FORMAT and r.get("config_hash") == c.hash
            and r.get("code", {}).get("source_hash") == code["source_hash"])


def select_cells(c: Campaign, patterns: Sequence[str] | None) -> list:
    """The cells whose name, key or group matches one of the shell-style ``patterns`` (all if None);
    a pattern that matches no cell is bad input."""
    import fnmatch

    if not patterns:
        return list(c.cells)
    hits = {p: [cell for cell in c.cells if any(fnmatch.fnmatchcase(t, p) for t in (cell.name, cell.key, cell.group))]
            for p in patterns}
    for p, cells in hits.items():
        if not cells:
            raise VpldError("matches no cell of the campaign", field="--cells", value=p,
                            expected="a pattern of a cell name, key or group (see --list), e.g. 'hexapod vpld*'")
    return [cell for cell in c.cells if any(cell in cells for cells in hits.values())]


def plan(c: Campaign, root: Path, code: dict, limit: int | None = None,
         cells: Sequence | None = None) -> tuple[list[tuple], list[tuple]]:
    """(done, todo): (cell, seed) pairs with and without a valid record in ``root`` (the first
    ``limit`` seeds of each cell only, if given; only ``cells``, if given)."""
    done, todo = [], []
    for cell in c.cells if cells is None else cells:
        for s in cell.seeds[:limit]:
            (done if _is_done(_record_path(root, "runs", cell.key, s), c, code) else todo).append((cell, s))
    return done, todo


# ----------------------------------------------------------------------------- executors


class _LocalSlots:
    """``workers`` one-process pools: a worker that dies breaks only its own pool, so only
    the run it was running is lost (and retried); the other workers keep going."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.pools: list[Any] = [None] * workers

    def _pool(self, i: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self.pools[i] is None:  # a worker ignores Ctrl-C: this process stops it (interrupt.delegate)
            self.pools[i] = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=interrupt.delegate)
        return self.pools[i]

    def submit(self, slot: int, job: dict):
        return self._pool(slot).submit(execute, job)

    def broken(self, slot: int) -> None:
        pool, self.pools[slot] = self.pools[slot], None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    def _processes(self) -> list:
        return [p for pool in list(self.pools) if pool is not None
                for p in list((getattr(pool, "_processes", None) or {}).values())]

    def close(self, kill: bool = False) -> None:
        procs = self._processes()
        if kill:  # Ctrl-C: stop the runs now (SIGTERM ends a worker at once); their checkpoints stay
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
        for i, pool in enumerate(self.pools):
            if pool is not None:
                pool.shutdown(wait=not kill, cancel_futures=True)
                self.pools[i] = None
        if kill:  # gone before the campaign returns: none writes into .work after it
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(10)
                    if p.is_alive():
                        p.kill()
                        p.join()

    def kill_now(self) -> None:
        """A second Ctrl-C (from the signal handler): SIGKILL every worker, nothing else."""
        for p in self._processes():
            with contextlib.suppress(Exception):
                os.kill(p.pid, signal.SIGKILL)


@dataclass
class Outcome:
    done: int
    skipped: int
    failed: int
    retried: int
    interrupted: bool
    seconds: float


def run_campaign(c: Campaign, root: str | Path, *, workers: int = 1, threads: int | None = None,
                 scheduler: str = "local", command: str = "", progress: Callable[[dict], None] | None = None,
                 limit: int | None = None, cells: Sequence[str] | None = None) -> Outcome:
    """Run every missing (cell, seed) of ``c`` into ``root``; retried up to ``c.retries`` times each.
    ``limit``: only the first ``limit`` seeds of each cell (a sample, see :func:`estimate`);
    ``cells``: only the cells matching these patterns (:func:`select_cells`; the rest stay to do)."""
    root = Path(root)
    chosen = select_cells(c, cells)
    t0 = time.perf_counter()
    state = {"total": 0, "done": 0, "running": 0, "failed": 0, "retried": 0, "started": time.time(),
             "finished_this_session": 0, "skipped": 0}
    failures: dict[tuple, int] = {}
    code: dict = {}

    def finished(k: tuple, rec: dict) -> None:
        interrupt.hook("campaign.record", key=k[0], seed=k[1])
        write_atomic(_record_path(root, "runs", *k), json.dumps(rec, indent=1, allow_nan=False) + "\n")
        state["done"] += 1
        state["finished_this_session"] += 1
        interrupt.hook("campaign.recorded", key=k[0], seed=k[1])
        _remove_work(root, *k)

    def failed(k: tuple, err: BaseException) -> bool:
        """Count a failure; True if the run is to be tried again."""
        if interrupt.requested():  # a run the interrupt broke is not a failure of the run
            raise KeyboardInterrupt
        failures[k] = failures.get(k, 0) + 1
        if failures[k] <= c.retries and not isinstance(err, RunRefused):
            state["retried"] += 1
            return True
        write_atomic(_record_path(root, "failed", *k), json.dumps(
            {"format": RUN_FORMAT + "-failed", "cell_key": k[0], "seed": k[1], "error": f"{type(err).__name__}: {err}",
             "failures": failures[k], "config_hash": c.hash, "code": code, "finished": _now()}, indent=1) + "\n")
        state["failed"] += 1
        return False

    def show() -> None:
        if progress is not None:
            progress({k: v for k, v in state.items() if k != "skipped"})

    interrupted = False
    try:  # Ctrl-C in any phase: what is finished stays, the same call again resumes
        code, vers = code_version(), versions()
        _prepare(c, root, code, vers, command)
        done, todo = plan(c, root, code, limit, chosen)
        for cell, s in done:  # a run recorded just before an interrupt may have left its work directory
            _remove_work(root, cell.key, s)
        threads = threads or max(1, (os.cpu_count() or 1) // max(1, workers))
        jobs = {(cell.key, s): {"dir": str(root), "cell": cell.to_json(), "seed": s,
                                "checkpoint_every": c.checkpoint_every, "threads": threads, "config_hash": c.hash,
                                "code": code, "versions": vers}
                for cell, s in todo}
        state.update(total=len(done) + len(todo), done=len(done), skipped=len(done))
        pending = list(jobs)
        show()
        interrupt.hook("campaign.start", runs=len(pending))
        if scheduler == "local":
            _run_local(pending, jobs, workers, finished, failed, state, show)
        else:
            _run_dask(scheduler, pending, jobs, finished, failed, state, show)
    except KeyboardInterrupt:
        interrupted = True
    return Outcome(done=state["finished_this_session"], skipped=state["skipped"], failed=state["failed"],
                   retried=state["retried"], interrupted=interrupted, seconds=time.perf_counter() - t0)


def _remove_work(root: Path, key: str, seed: int) -> None:
    work = _work_dir(root, key, seed)
    if work.exists():
        shutil.rmtree(work, ignore_errors=True)
    for d in (work.parent, work.parent.parent):  # the cell's and .work itself, once empty
        with contextlib.suppress(OSError):
            d.rmdir()


def _run_local(pending, jobs, workers, finished, failed, state, show) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    slots = _LocalSlots(max(1, workers))
    running: dict[Any, tuple[int, tuple]] = {}
    free = list(range(slots.workers))
    with interrupt.on_hard_stop(slots.kill_now):  # a second Ctrl-C: SIGKILL the workers, exit
        try:
            while pending or running:
                while pending and free:
                    k = pending.pop(0)
                    slot = free.pop(0)
                    running[slots.submit(slot, jobs[k])] = (slot, k)
                state["running"] = len(running)
                show()
                ready, _ = wait(list(running), timeout=1.0, return_when=FIRST_COMPLETED)
                for fut in ready:
                    slot, k = running.pop(fut)
                    free.append(slot)
                    try:
                        finished(k, fut.result())
                    except BrokenProcessPool as e:  # the worker died (killed, out of memory, crashed)
                        slots.broken(slot)
                        if failed(k, e):
                            pending.insert(0, k)
                    except Exception as e:  # noqa: BLE001 -- the run's own error: retried, then recorded
                        if failed(k, e):
                            pending.append(k)
                state["running"] = len(running)
                show()
            slots.close()
        except BaseException:  # Ctrl-C (KeyboardInterrupt) or a fault here: stop the workers now
            slots.close(kill=True)
            raise


def _run_dask(address, pending, jobs, finished, failed, state, show) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise VpldError("Dask is not installed", field="--scheduler", value=address,
                        expected="local, or `pip install dask[distributed]`") from None
    try:
        client = Client(address, timeout="20s")
    except OSError as e:
        raise VpldError(f"no Dask scheduler there ({e})", field="--scheduler", value=address,
                        expected="tcp://host:port of a running dask scheduler") from None
    futs: dict = {}
    try:
        # the scheduler itself reschedules a run whose worker died (allowed-failures); a run
        # that still fails comes back here as an error and is counted like a local one
        futs = {client.submit(execute, jobs[k], key=f"vpld-{k[0]}-seed-{k[1]}-{time.time_ns()}", pure=False): k
                for k in pending}
        state["running"] = len(futs)
        show()
        seq = as_completed(list(futs))
        for fut in seq:
            k = futs.pop(fut)
            try:
                finished(k, fut.result())
            except Exception as e:  # noqa: BLE001
                if failed(k, e):
                    nf = client.submit(execute, jobs[k], key=f"vpld-{k[0]}-seed-{k[1]}-{time.time_ns()}", pure=False)
                    futs[nf] = k
                    seq.add(nf)
            state["running"] = len(futs)
            show()
    except BaseException:
        for f in list(futs):
            with contextlib.suppress(Exception):
                f.cancel()
        raise
    finally:
        client.close()


def estimate(c: Campaign, root: str | Path, workers: int = 1) -> dict:
    """The campaign's expected wall time on this machine from the runs done so far: per cell the
    mean wall time of its finished runs x its seeds, summed, over ``workers`` parallel runs."""
    root = Path(root)
    cells, total, left = [], 0.0, 0.0
    for cell in c.cells:
        walls = []
        for s in cell.seeds:
            with contextlib.suppress(FileNotFoundError, json.JSONDecodeError, KeyError):
                walls.append(float(json.loads(_record_path(root, "runs", cell.key, s).read_text())["wall_seconds"]))
        mean = sum(walls) / len(walls) if walls else None
        cells.append({"key": cell.key, "name": cell.name, "group": cell.group, "seeds": len(cell.seeds),
                      "sampled": len(walls), "run_wall_s_mean": mean,
                      "cell_wall_s": None if mean is None else mean * len(cell.seeds) / workers})
        if mean is not None:
            total += mean * len(cell.seeds) / workers
            left += mean * (len(cell.seeds) - len(walls)) / workers
    unknown = [x["name"] for x in cells if x["run_wall_s_mean"] is None]
    return {"campaign": c.name, "workers": workers, "cells": cells, "total_wall_s": total, "left_wall_s": left,
            "cells_without_sample": unknown, "machine": {"cpus": os.cpu_count(), "host": socket.gethostname()}}
