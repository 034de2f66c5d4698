"""The ``vpld-hw`` command.

Every command validates all of its input before it writes anything, writes
its outputs atomically, and reports bad input as one line
``vpld-hw: error: <file>: <field> = <value>: expected ...`` with exit status 2.

One module per command group (:mod:`.core`, :mod:`.gen`, :mod:`.pnr`, :mod:`.cosim`, :mod:`.prove`, :mod:`.timing`,
:mod:`.campaign`, :mod:`.report`), the helpers they share in :mod:`.common`; every task adds
its own ``evolve`` / ``validate`` / ``bench`` ... commands through the task registry.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from ..errors import VpldError
from .common import ARCH_HELP, EXIT_BAD_INPUT, Parser, command_groups, run_command

__all__ = ["EXIT_BAD_INPUT", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__, registry
    from . import board, campaign, core, cosim, gen, pnr, prove, report, timing

    p = Parser(prog="vpld-hw", description="VPLD software and evolvable hardware from one architecture description.")
    p.add_argument("--version", action="version", version=f"vpld-hw {__version__}")
    groups = command_groups(p.add_subparsers(dest="command", required=True, parser_class=Parser))
    core.add_commands(groups, ARCH_HELP)
    gen.add_commands(groups, ARCH_HELP)
    pnr.add_commands(groups, ARCH_HELP)
    cosim.add_commands(groups, ARCH_HELP)
    prove.add_commands(groups, ARCH_HELP)
    board.add_commands(groups, ARCH_HELP)
    for task in registry.tasks():
        task.add_commands(groups, ARCH_HELP)
    for module in (timing, campaign, report):
        module.add_commands(groups, ARCH_HELP)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    if argv is not None:  # called as a function (tests, a campaign's worker): Ctrl-C is the caller's
        return _run(argv)
    from .. import interrupt

    with interrupt.handling():  # the program: Ctrl-C / SIGTERM stop any command the same way (vpld_hw.interrupt)
        try:
            return _run(None)
        except KeyboardInterrupt:
            print("vpld-hw: interrupted: finished results and checkpoints are kept; the same command again "
                  "resumes from them", file=sys.stderr)
            return interrupt.exit_status()


def _run(argv: Sequence[str] | None) -> int:
    try:
        parser = build_parser()
    except VpldError as err:  # a broken task plugin or registry entry
        print(f"vpld-hw: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return run_command(parser, argv)
