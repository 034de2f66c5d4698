"""Shared test helpers.

The tests import the *installed* package (pytest runs with --import-mode=importlib
and the repository root is not on sys.path), which is how a user runs it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# Deterministic property tests: the same examples on every run and machine.
settings.register_profile(
    "default", derandomize=True, deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("thorough", deadline=None, max_examples=1000, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

REPO = Path(__file__).resolve().parent.parent

# ehw-sim without an explicit model runs on the multi-bus Verilator model, so
# every test that co-simulates an architecture shares one C++ build of it
# (the per-bus builds are still made where a test asks for them).
os.environ.setdefault("VPLD_HW_EHW_MODEL", "all")


@pytest.fixture
def cli(capsys):
    """Run ``vpld-hw ARGS`` in-process; returns (exit status, stdout, stderr)."""
    from vpld_hw.cli import main

    def run(*args: str):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse errors
            code = exc.code
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def script():
    """Run the installed ``vpld-hw`` console script in a subprocess."""

    def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        exe = Path(sys.executable).parent / "vpld-hw"
        return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600)

    return run


@pytest.fixture
def repo() -> Path:
    return REPO


class Hooks:
    """The test-only phase hook of :mod:`vpld_hw.interrupt` (``VPLD_HW_TEST_HOOKS``): hold a command
    at a named phase, see that it is there, read what every process passed through. Tests
    interrupt or kill a command at a state they can see instead of at a moment they guess."""

    def __init__(self, d: Path) -> None:
        from vpld_hw.interrupt import HOOK_ENV

        self.dir = d
        d.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, HOOK_ENV: str(d)}

    def pause(self, phase: str, n: int = 1, **match) -> None:
        """Hold the n-th arrival (per process) at ``phase`` whose details match ``match``."""
        import json

        (self.dir / f"{phase}.pause").write_text(json.dumps({"n": n, **match}))

    def release(self, phase: str) -> None:
        (self.dir / f"{phase}.pause").unlink(missing_ok=True)

    def held(self, phase: str) -> list[dict]:
        import json

        return [json.loads(p.read_text()) for p in sorted(self.dir.glob(f"{phase}.*.json"))]

    def wait(self, phase: str, proc: subprocess.Popen, count: int = 1, limit: float = 600.0) -> list[dict]:
        """Block until ``count`` processes are held at ``phase`` (the command must not end first);
        ``limit`` only stops a hung test, it is not what the test measures."""
        import time

        t0 = time.monotonic()
        while len(self.held(phase)) < count:
            if proc.poll() is not None:
                raise AssertionError(f"ended ({proc.returncode}) before {phase}: {self.stderr(proc)}")
            if time.monotonic() - t0 > limit:
                raise AssertionError(f"nothing held at {phase} after {limit} s")
            time.sleep(0.02)
        return self.held(phase)

    def trace(self) -> list[dict]:
        import json

        f = self.dir / "trace.jsonl"
        return [json.loads(x) for x in f.read_text().splitlines()] if f.exists() else []

    def start(self, argv: list, *, ignored: bool, cwd: Path) -> subprocess.Popen:
        """``vpld-hw ARGV`` with the hooks, in a session of its own (a test Ctrl-Cs its process group
        as a terminal would), SIGINT inherited *ignored* (a background job of a shell without job
        control: how a campaign once ran to its end through Ctrl-C) or at its default, whatever
        pytest itself inherited."""
        boot = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN if sys.argv[1] == '1' "
                "else signal.SIG_DFL); os.execv(sys.executable, [sys.executable, '-m', 'vpld_hw', *sys.argv[2:]])")
        self.started = getattr(self, "started", 0) + 1
        err = self.dir / f"stderr-{self.started}.txt"  # a file: a command never blocks on a full pipe
        with open(err, "wb") as fh:
            proc = subprocess.Popen([sys.executable, "-c", boot, "1" if ignored else "0", *map(str, argv)],
                                    stdout=subprocess.DEVNULL, stderr=fh, start_new_session=True, cwd=cwd,
                                    env=self.env)
        proc.err_path = err
        return proc

    @staticmethod
    def stderr(proc: subprocess.Popen) -> str:
        path = getattr(proc, "err_path", None)
        if path is not None:
            return path.read_text(errors="replace")
        return proc.stderr.read().decode(errors="replace") if proc.stderr is not None else ""

    def finish(self, proc: subprocess.Popen, limit: float = 300.0) -> tuple[int, str]:
        """Wait for a command :meth:`start` started: (exit status, its stderr). ``limit`` only stops
        a hung test (a command that ignored its Ctrl-C), it is not what a test measures."""
        rc = proc.wait(timeout=limit)
        return rc, self.stderr(proc)

    @staticmethod
    def alive(pgid: int) -> list[int]:
        """The live (not zombie) processes of process group ``pgid``."""
        out = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                text = stat.read_text()
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(stat.parent.name))
        return out

    def wait_gone(self, pgid: int, limit: float = 120.0) -> None:
        """Block until no process of group ``pgid`` runs: a worker or a simulator left running after
        its command ended fails (``limit`` only stops a hung test)."""
        import time

        t0 = time.monotonic()
        while self.alive(pgid):
            if time.monotonic() - t0 > limit:
                raise AssertionError(f"still running in the command's process group: {self.alive(pgid)}")
            time.sleep(0.05)


@pytest.fixture
def hooks(tmp_path) -> Hooks:
    return Hooks(tmp_path / "hooks")


@pytest.fixture
def preserved_ffs(tmp_path):
    """Synthesize Verilog ``text`` (top ``top``) as generated and with its ``preserve`` marks taken
    off; returns the two flip-flop counts. Copies the marks keep (vpld_hw.gen.synth.keep_preserved)
    are the difference: without the marks Yosys merges equal flip-flops back into one."""
    from vpld_hw.gen import synth

    def run(text: str, top: str) -> tuple[int, int]:
        assert synth.preserves(text)
        kept, plain = tmp_path / "kept.v", tmp_path / "plain.v"
        kept.write_text(text)
        plain.write_text(text.replace("(* preserve = 1 *)", ""))
        a, b = (synth.estimate(p, top, flow="lut6", fallback=False) for p in (kept, plain))
        assert a["ok"] and b["ok"], (a.get("error"), b.get("error"))
        return a["ffs"], b["ffs"]

    return run
