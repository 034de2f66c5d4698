"""Ctrl-C (and ``kill``) for every ``vpld-hw`` command, and a test-only hook that pauses at named phases.

How a command stops (see :func:`handling`, which ``vpld-hw`` wraps around every command):

* The first SIGINT (Ctrl-C) or SIGTERM raises :class:`KeyboardInterrupt` in the main thread. The
  command unwinds: context managers close (a co-simulator is told to stop, a campaign stops its
  workers), nothing half-written is left (files are written atomically), and everything finished
  stays: the checkpoints of a run, the records of a campaign. ``vpld-hw`` then exits 130 (128 +
  the signal's number: 143 for SIGTERM); the same command again resumes.
* This holds whatever disposition the process inherited. A shell without job control starts a
  background job (``cmd &`` in a script) with SIGINT *ignored*, and Python then never raises
  KeyboardInterrupt, so such a campaign used to run to its end through Ctrl-C and ``kill -INT``.
  ``vpld-hw`` installs its handler regardless (start it with ``setsid`` to keep it from a
  terminal's Ctrl-C).
* A second signal while the first one is being handled stops the process at once: the callbacks
  registered with :func:`on_hard_stop` run (a campaign SIGKILLs its workers) and the process
  exits with the same status, without unwinding.
* A process that a parent stops (a campaign's local workers) calls :func:`delegate`: it ignores
  SIGINT, so one Ctrl-C to the terminal's process group means one decision, the parent's.

The hook (:func:`hook`) is for tests only: with ``VPLD_HW_TEST_HOOKS=DIR`` every arrival at a
named phase appends a line to ``DIR/trace.jsonl`` (the phase, pid, arrival number and what the
phase tells), and if ``DIR/<phase>.pause`` exists the process's first arrival there (or the N-th,
if the file holds ``N``; or the N-th of those whose details match, if it holds a JSON object such
as ``{"n": 2, "seed": 4}``) writes ``DIR/<phase>.<pid>.json`` and waits until the pause file is
removed (a signal still interrupts the wait). A test can so interrupt or kill a command at a
state it can see, instead of guessing one from timing. Without the variable the hook costs one
environment lookup.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["EXIT_INTERRUPTED", "HOOK_ENV", "delegate", "exit_status", "handling", "hook", "on_hard_stop",
           "requested"]

EXIT_INTERRUPTED = 130  # 128 + SIGINT
HOOK_ENV = "VPLD_HW_TEST_HOOKS"

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state: dict = {"signal": None, "active": False, "delegated": False}
_hard_stops: list[Callable[[], None]] = []


def requested() -> int | None:
    """The signal that asked this process to stop (None if none did)."""
    return _state["signal"]


def exit_status() -> int:
    """128 + the signal that stopped the command (130 for Ctrl-C, also when none was seen)."""
    return 128 + (_state["signal"] or signal.SIGINT)


def _handler(signum: int, frame) -> None:
    if _state["signal"] is not None:  # the second one: at once
        for fn in list(_hard_stops):
            with contextlib.suppress(BaseException):
                fn()
        with contextlib.suppress(OSError):  # os.write: no lock a writer interrupted here may hold
            # a progress bar hides a terminal's cursor until it stops, which it will not now
            os.write(2, (b"\x1b[?25h" if os.isatty(2) else b"") + b"\nvpld-hw: stopped at once\n")
        os._exit(128 + _state["signal"])
    _state["signal"] = signum
    hook("interrupt.first", signal=signum)  # test-only: hold the first one's handling here
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """Within: SIGINT and SIGTERM stop the command as the module docstring says.

    A no-op outside the main thread (a Dask worker's thread), in a process that called
    :func:`delegate`, and when already active."""
    if (_state["active"] or _state["delegated"]
            or threading.current_thread() is not threading.main_thread()):
        yield
        return
    old = {s: signal.getsignal(s) for s in _SIGNALS}
    _state.update(active=True, signal=None)
    for s in _SIGNALS:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _state.update(active=False, signal=None)


@contextlib.contextmanager
def on_hard_stop(fn: Callable[[], None]) -> Iterator[None]:
    """Run ``fn`` (from the signal handler: keep it short, e.g. SIGKILL children) if a second signal
    stops the process at once while within."""
    _hard_stops.append(fn)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            _hard_stops.remove(fn)


def delegate() -> None:
    """This process is stopped by its parent: ignore SIGINT (a terminal's Ctrl-C reaches the whole
    process group; the parent decides and terminates this process). SIGTERM keeps its default."""
    _state["delegated"] = True
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


# ----------------------------------------------------------------------------- the test-only hook

_arrivals: dict[str, int] = {}


def hook(phase: str, **info) -> None:
    """Test-only (``VPLD_HW_TEST_HOOKS``, see the module docstring): note the arrival at ``phase``
    and pause there if the test asked for it."""
    root = os.environ.get(HOOK_ENV)
    if not root:
        return
    d = Path(root)
    n = _arrivals[phase] = _arrivals.get(phase, 0) + 1
    rec = {"phase": phase, "pid": os.getpid(), "n": n, **{k: _plain(v) for k, v in info.items()}}
    line = (json.dumps(rec) + "\n").encode()
    fd = os.open(d / "trace.jsonl", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.write(fd, line)  # one write of a short line: whole lines even from several processes
    finally:
        os.close(fd)
    pause = d / f"{phase}.pause"
    try:
        spec = json.loads(pause.read_text() or "1")
    except (FileNotFoundError, ValueError):
        return
    if isinstance(spec, int):
        spec = {"n": spec}
    if any(rec.get(k) != v for k, v in spec.items() if k != "n"):
        return
    key = f"{phase}.pause"  # the arrivals that match the pause's conditions
    m = _arrivals[key] = _arrivals.get(key, 0) + 1
    if m != int(spec.get("n", 1)):
        return
    tmp = d / f".{phase}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(rec))
    os.replace(tmp, d / f"{phase}.{os.getpid()}.json")
    while pause.exists():
        time.sleep(0.01)


def _plain(v):
    return v if isinstance(v, (int, float, str, bool, type(None))) else str(v)
