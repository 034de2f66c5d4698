"""What every command line shares: the console, output paths, argument types, the evolve
commands' progress bar and outputs, the bench table.

The command modules of :mod:`vpld_hw.cli` and the tasks' own ``cli.py`` use these, so a
rule (an output's parent must exist, a seed is a non-negative integer, the outputs of an
evolution appear complete or not at all) is written once.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import VpldError

__all__ = ["ARCH_HELP", "EHW_MASTERS", "EXIT_BAD_INPUT", "Parser", "console", "dump", "board_options", "ehw_master_option", "ehw_meta",
           "ehw_options", "evolve_progress", "hidden_layers", "int_at_least",
           "no_plots_option", "out_dir", "out_path", "positive", "positive_number", "print_targets", "progress_bar", "read_array", "run_bench",
           "seed", "run_command", "spinner", "status", "task_parser", "write_array", "write_evolution", "write_text"]

EXIT_BAD_INPUT = 2
ARCH_HELP = "an architecture .toml file or the name of a shipped one (vpld-hw arch list)"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2 (argparse's convention)."""

    def error(self, message: str):
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def command_groups(sub) -> dict:
    """The sub-parser groups a command module adds to: "top", "bench", "evolve", "validate"."""
    groups = {"top": sub}
    for verb, help_ in (("bench", "benchmarks (JSON reports, ratios measured in one run)"),
                        ("evolve", "evolve a task's controllers (repeated seeded runs, results.json + plots)"),
                        ("validate", "check an evolved controller (full robot, test arena, test set)")):
        extra = {} if verb == "bench" else {"metavar": "TASK"}
        groups[verb] = sub.add_parser(verb, help=help_).add_subparsers(
            dest="bench_command" if verb == "bench" else "task", required=True, parser_class=Parser, **extra)
    return groups


def task_parser(task) -> Parser:
    """The parser of one task's own commands (`vpld-hw evolve TASK ...`): what a campaign cell runs.
    It parses those commands exactly as the whole `vpld-hw` parser does."""
    p = Parser(prog="vpld-hw")
    task.add_commands(command_groups(p.add_subparsers(dest="command", required=True, parser_class=Parser)), ARCH_HELP)
    return p


def run_command(parser: argparse.ArgumentParser, argv) -> int:
    """Parse ``argv`` and run its command: its exit status, 2 with one line for bad input."""
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except VpldError as err:
        from .. import interrupt

        if interrupt.requested():  # e.g. "the simulator went away": the interrupt stopped it
            raise KeyboardInterrupt from err
        print(f"vpld-hw: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


def console():
    from rich.console import Console

    return Console()


# ----------------------------------------------------------------------------- paths and files


def out_path(path: str, option: str) -> Path:
    """An output file: not a directory; missing parent directories are made when it is written."""
    from ..cache import check_output

    return check_output(path, option)


def out_dir(path: str, option: str = "--out") -> Path:
    """An output directory: new or existing; missing parent directories are made when it is written."""
    from ..cache import check_output

    return check_output(path, option, directory=True)


def write_text(path: Path, text: str) -> None:
    from ..cache import write_atomic

    write_atomic(path, text)


def dump(obj: Any) -> str:
    return json.dumps(obj, indent=2) + "\n"


def write_array(path: Path, array: np.ndarray, option: str) -> None:
    from ..cache import write_atomic

    if path.suffix == ".npy":
        buf = io.BytesIO()
        np.save(buf, array, allow_pickle=False)
        write_atomic(path, buf.getvalue())
    elif path.suffix == ".csv":
        text = io.StringIO()
        fmt = "%d" if array.dtype.kind in "iub" else "%.17g"
        np.savetxt(text, array, fmt=fmt, delimiter=",")
        write_atomic(path, text.getvalue())
    else:
        raise VpldError("unknown output format", field=option, value=str(path), expected="a .npy or .csv file")


def read_array(path: str, option: str) -> np.ndarray:
    p = Path(path)
    if not p.exists():
        raise VpldError("no such file", source=path, field=option)
    try:
        if p.suffix == ".npy":
            return np.load(p, allow_pickle=False)
        if p.suffix == ".csv":
            return np.atleast_2d(np.loadtxt(p, delimiter=",", ndmin=2))
    except (ValueError, OSError, EOFError) as err:
        raise VpldError(f"cannot read array: {err}", source=path, field=option) from None
    raise VpldError("unknown input format", field=option, value=path, expected="a .npy or .csv file")


# ----------------------------------------------------------------------------- argument types


def int_at_least(name: str, low: int, what: str):
    """An argparse type for option ``name``: an integer >= ``low`` (decimal or 0x...)."""

    def conv(text: str) -> int:
        try:
            v = int(text, 0)
        except ValueError:
            v = low - 1
        if v < low:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: expected {what}")
        return v

    return conv


seed = int_at_least("--seed", 0, "a non-negative integer")


def positive_number(name: str, what: str):
    """An argparse type for option ``name``: a positive real number (``what``: "a positive ...")."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = 0.0
        if not v > 0:  # NaN too
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: expected {what}")
        return v

    return conv


# ----------------------------------------------------------------------------- the ehw-sim bus master

EHW_MASTERS = ("fast", "cocotb")  # vpld_hw.cosim.ehw.MASTERS (not imported: the parser stays light)


def ehw_master_option(p: argparse.ArgumentParser, *, board: bool = False) -> None:
    """``--ehw-master fast|cocotb`` on a command that runs ``--backend ehw-sim`` (or co-simulates anyway).

    fast: the C++ bus master inside the Verilator model, whole batches per exchange (the default);
    cocotb: the per-clock cocotb masters (waveform-friendly, third-party clients). Read by
    :func:`ehw_options`; the default (no option) is ``$VPLD_HW_EHW_MASTER`` or fast.
    ``board``: the command also takes ``--backend ehw-board``, so add :func:`board_options`."""
    p.add_argument("--ehw-master", choices=EHW_MASTERS, default=None,
                   help="who clocks the co-simulated bus: fast (a C++ bus master inside the Verilator model, "
                        "whole batches at once; the default) or cocotb (the per-clock cocotb masters)")
    if board:
        board_options(p)


def board_options(p: argparse.ArgumentParser) -> None:
    """Where the real EHW is (``--backend ehw-board``, ``vpld-hw board check``): ``--port`` and ``--baud``
    (the UART link), ``--offset`` (the component on the DE10-Nano's bridge, through /dev/mem)."""
    p.add_argument("--port", metavar="DEVICE",
                   help="with --backend ehw-board --bus uart: the board's serial device (e.g. /dev/ttyUSB0)")
    p.add_argument("--baud", type=positive("--baud"), help="the UART link's baud (default 115200, as vpld-hw gen)")
    p.add_argument("--offset", type=int_at_least("--offset", 0, "a byte offset (0x... allowed)"),
                   help="with --backend ehw-board on the DE10-Nano: the component's offset on the lightweight "
                        "bridge (default the generated system's, 0x40000)")


def ehw_options(args: argparse.Namespace) -> dict:
    """The ``open_evaluator`` options of :func:`ehw_master_option` and :func:`board_options` (only those given)."""
    names = {"ehw_master": "master", "port": "port", "baud": "baud", "offset": "offset"}
    return {key: getattr(args, a) for a, key in names.items() if getattr(args, a, None) is not None}


def ehw_meta(ev: Any) -> dict:
    """What a results file records of the co-simulation path that ran: ``{"ehw_master": ...}`` for an
    ehw-sim evaluator, nothing for the others."""
    master = getattr(ev, "master", None)
    return {} if master is None else {"ehw_master": master}


def positive(name: str):
    """An argparse type for option ``name``: a positive integer."""
    return int_at_least(name, 1, "a positive integer")


def hidden_layers(text: str) -> tuple[int, ...]:
    """``--hidden``: an ANN's hidden-layer sizes, dash-separated (2, 4-4, 16-16-16)."""
    try:
        h = tuple(int(t) for t in text.split("-"))
    except ValueError:
        h = ()
    if not h or any(v < 1 for v in h):
        raise argparse.ArgumentTypeError(f"--hidden = {text!r}: expected hidden sizes like 2 or 4-4")
    return h


def no_plots_option(p: argparse.ArgumentParser) -> None:
    """`--no-plots` of the evolve commands: results.json and the genome only (campaigns, whose
    report draws its own figures from the records, run many short runs)."""
    p.add_argument("--no-plots", action="store_true",
                   help="write results.json and best_genome.json only, no PNGs (faster short runs)")


# ----------------------------------------------------------------------------- progress and outputs


# Where no terminal shows a bar (output to a file, nohup, CI), long work prints a plain progress
# line on stderr at most this often (seconds), so a log shows how far it is.
PLAIN_PROGRESS_EVERY_S = 30.0


class _PlainLines:
    """Rate-limited progress lines on stderr."""

    def __init__(self) -> None:
        self._last: dict[Any, float] = {}

    def line(self, key: Any, text: str, *, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last.get(key, -PLAIN_PROGRESS_EVERY_S) >= PLAIN_PROGRESS_EVERY_S:
            self._last[key] = now
            print(text, file=sys.stderr, flush=True)


def progress_bar(*columns: Any, **options: Any):
    """A rich ``Progress`` (the commands' bars) that, where its console is not a terminal, also prints a
    plain line per task on stderr at most every :data:`PLAIN_PROGRESS_EVERY_S` seconds and when the task
    completes: description, done / total, its ``info`` field, elapsed seconds."""
    from rich.progress import Progress

    class LoggedProgress(Progress):
        plain = _PlainLines()

        def update(self, task_id: Any, **kw: Any) -> None:
            super().update(task_id, **kw)
            self._plain(task_id)

        def advance(self, task_id: Any, advance: float = 1) -> None:
            super().advance(task_id, advance)
            self._plain(task_id)

        def _plain(self, task_id: Any) -> None:
            if self.console.is_terminal:
                return
            t = next((t for t in self.tasks if t.id == task_id), None)
            if t is None:
                return
            done = f" {t.completed:g}/{t.total:g}" if t.total else ""
            info = t.fields.get("info")
            self.plain.line(task_id, f"{t.description}{done}{' ' + str(info) if info else ''} "
                                     f"({t.elapsed or 0:.0f} s)", force=bool(t.total) and t.finished)

    return LoggedProgress(*columns, **options)


class _PlainStatus:
    def __init__(self, text: str) -> None:
        self.plain = _PlainLines()
        self.plain.line(0, text, force=True)

    def update(self, text: str) -> None:
        self.plain.line(0, text)


def status(con: Any, text: str):
    """``con.status(text)`` (a spinner whose text ``.update`` changes) on a terminal; elsewhere plain
    lines on stderr (the first at once, then at most every :data:`PLAIN_PROGRESS_EVERY_S` seconds)."""
    from contextlib import nullcontext

    return con.status(text, spinner="dots") if con.is_terminal else nullcontext(_PlainStatus(text))


def evolve_progress():
    """The evolve commands' progress bar: description, bar, a free ``info`` field, elapsed time."""
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

    return progress_bar(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
                        TimeElapsedColumn(), transient=True)


def spinner():
    """A spinner with a changing description (benchmarks, calibrations: no known total)."""
    from rich.progress import SpinnerColumn, TextColumn, TimeElapsedColumn

    return progress_bar(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), transient=True)


def write_evolution(out: Path, results: Any, *, title: str, meta: Mapping, spec: Any, best: Any,
                    genome_meta: Mapping | None = None, fitness_label: str | None = None, plots: bool = True,
                    extra: Callable[[Path], None] | None = None) -> None:
    """An evolve command's outputs, all or nothing: results.json (+ plots), best_genome.json of run
    ``best``, and whatever ``extra(stage)`` writes beside them."""
    from ..cache import files_into
    from ..evolve import report, save_genome

    with files_into(out) as stage:
        kw = {} if fitness_label is None else {"fitness_label": fitness_label}
        report.write(stage, results, title=title, meta=meta, plots=plots, **kw)
        save_genome(stage / "best_genome.json", spec, best.best_genome, {**meta, "seed": best.seed, **(genome_meta or {})})
        if extra is not None:
            extra(stage)


def print_targets(rep: Mapping) -> None:
    """A benchmark report's ``targets`` ({name: {value, target, met}}) and ``ratios`` as a table."""
    from rich.table import Table

    t = Table("measure", "value", "target / thesis", "met")
    for name, tgt in rep["targets"].items():
        v, met = tgt["value"], tgt["met"]
        t.add_row(name, "-" if v is None else f"{v:.4g}", str(tgt["target"]),
                  "-" if met is None else ("yes" if met else "NO"))
    for name, v in rep.get("ratios", {}).items():
        t.add_row(name, "-" if v is None else f"{v:.3g}x", "", "")
    console().print(t)


def run_bench(args: argparse.Namespace, measure, *, table: Callable[[Mapping], None] = print_targets,
              ok: Callable[[Mapping], bool] = lambda rep: True) -> int:
    """The shared shape of every `vpld-hw bench <what>`: progress, JSON, a table.

    ``measure(progress)`` returns the report; ``progress(text)`` shows what is being measured.
    ``--json OUT`` is checked before anything runs. Exit 1 when ``ok(report)`` is false.
    """
    path = out_path(args.json, "--json") if getattr(args, "json", None) else None
    with spinner() as bar:
        task = bar.add_task("starting", total=None)
        rep = measure(lambda m: bar.update(task, description=m))
    if path:
        write_text(path, dump(rep))
    table(rep)
    return 0 if ok(rep) else 1
