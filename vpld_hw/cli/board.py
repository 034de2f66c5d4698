"""``vpld-hw board check``: a user's first run with a real board (identity, then equivalence with the soft model)."""

from __future__ import annotations

import argparse

from .common import board_options, console, dump, out_path, positive, seed, status, write_text

__all__ = ["add_commands", "cmd_board_check"]


def cmd_board_check(args: argparse.Namespace) -> int:
    from ..arch import resolve
    from ..cosim.check import check, format_report
    from ..driver.evaluator import open_board_evaluator

    arch = resolve(args.arch)
    json_out = out_path(args.json, "--json") if args.json else None
    bus = args.bus or ("uart" if args.port is not None else "axi")
    con = console()
    with open_board_evaluator(arch, bus=bus, port=args.port, baud=args.baud, offset=args.offset) as ev:
        ident = ", ".join(f"{k} 0x{v:X}" for k, v in ev.identity.items())
        con.print(f"{arch.name} on {getattr(ev.driver.bus, 'name', bus)} ({bus} bus): identity matches ({ident})",
                  highlight=False, soft_wrap=True)
        with status(con, "checking") as spin:
            rep = check(arch, vectors=args.vectors, seed=args.seed, per_config=args.per_config, evaluator=ev,
                        progress=lambda done, total: spin.update(f"{done}/{total} vectors"))
    rep["identity"] = dict(ev.identity)
    con.print(format_report(rep), highlight=False, soft_wrap=True)
    if json_out:
        write_text(json_out, dump(rep))
    return 0 if rep["mismatches"] == 0 else 1


def add_commands(groups: dict, arch_help: str) -> None:
    from ..gen.regmap import BUSES, SERIAL_BUSES

    board = groups["top"].add_parser("board", help="a real board with the generated EHW: check it")
    sub = board.add_subparsers(dest="board_command", required=True, parser_class=type(board))
    s = sub.add_parser(
        "check", help="identity, then directed and random vectors against the soft model",
        description="Open the board (--port: the UART link of a ULX3S built by vpld-hw gen --platform ulx3s-85f "
        "--bus uart --build; no --port: the DE10-Nano's lightweight bridge through /dev/mem, run on the board "
        "as root), check that its identification registers are ARCH's, then run the directed and random "
        "configurations of vpld-hw cosim check through the board driver and compare every output with the "
        "software model. Exit 0: identical; 1: a mismatch (the first one reported field by field); 2: bad input, "
        "no board, or another design on it.")
    s.add_argument("arch", help=arch_help)
    s.add_argument("--bus", choices=BUSES + SERIAL_BUSES,
                   help="the board's bus (default uart with --port, else axi)")
    board_options(s)
    s.add_argument("--vectors", type=positive("--vectors"), default=2000,
                   help="input vectors, directed ones included (default 2000)")
    s.add_argument("--per-config", type=positive("--per-config"), default=10,
                   help="vectors per configuration (default 10)")
    s.add_argument("--seed", type=seed, default=0, help="seed of the random configurations and inputs")
    s.add_argument("--json", metavar="OUT", help="write the report as JSON")
    s.set_defaults(func=cmd_board_check)
