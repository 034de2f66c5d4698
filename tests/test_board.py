"""The ehw-board backend and `vpld-hw board check` over a real serial device.

No board here: the far end of a pseudo-terminal is the software UART bridge
(vpld_hw.driver.fake.FakeUartBridge, which tests/test_uart.py holds byte for byte to the
co-simulated generated bridge). Everything on the host side is what a user with a ULX3S runs:
pyserial opening a tty, the UART link, the board driver, the identity check, the Evaluator the
GA uses, the command line.
"""

from __future__ import annotations

import json
import os
import select
import threading
import tty

import numpy as np
import pytest

from vpld_hw import cbs as V
from vpld_hw.arch import resolve
from vpld_hw.backends import open_evaluator
from vpld_hw.cli import main
from vpld_hw.driver.fake import FakeRegisterFile, FakeUartBridge, reference_evaluator
from vpld_hw.errors import VpldError
from vpld_hw.gen.regmap import build

pytest.importorskip("serial")


class PtyBoard:
    """A board at ``self.port`` (a pty): the software bridge over ``arch``'s register file, whose outputs
    come from ``evaluate_fn`` (default: the soft model, i.e. a correct board)."""

    def __init__(self, arch, evaluate_fn=None) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        fn = evaluate_fn or reference_evaluator(arch).evaluate
        self.bridge = FakeUartBridge(FakeRegisterFile(build(arch, "uart").to_json(), fn))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:  # the host side closed
                continue
            answer = self.bridge.feed(data)
            while answer:
                answer = answer[os.write(self.master, answer):]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        os.close(self.master)
        os.close(self.slave)

    def __enter__(self) -> PtyBoard:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def test_ehw_board_backend_over_a_serial_device_equals_the_soft_model():
    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(3)
    configs, x = V.random_population(arch, 4, rng), rng.integers(0, 2, (6, arch.inputs))
    with PtyBoard(arch) as board, open_evaluator(arch, "ehw-board", bus="uart", port=board.port) as ev:
        assert ev.backend == "ehw-board" and ev.bus_kind == "uart" and set(ev.identity) >= {"ARCH_HASH"}
        got = ev.evaluate(configs, x)
        np.testing.assert_array_equal(got, reference_evaluator(arch).evaluate(configs, x))
        np.testing.assert_array_equal(ev.evaluate_pairs(configs, x[:4]), got[np.arange(4), np.arange(4)])
        tot = ev.totals()
    assert board.bridge.frames >= 1 and tot["requests"] == 2 and tot["bytes_out"] > 0 and tot["bytes_in"] > 0
    assert tot["bus_reads"] >= 4 * 6  # every vector's outputs read back over the link


def test_ehw_board_fixed_point_takes_and_returns_floats_like_soft_fixed():
    arch = resolve("nav2wd-oa-f")
    rng = np.random.default_rng(5)
    configs, x = V.random_population(arch, 2, rng), rng.uniform(-1.5, 1.5, (3, arch.inputs))
    with open_evaluator(arch, "soft-fixed") as ref, PtyBoard(arch) as board, \
            open_evaluator(arch, "ehw-board", bus="uart", port=board.port) as ev:
        np.testing.assert_array_equal(ev.evaluate(configs, x), ref.evaluate(configs, x))


def test_board_check_passes_on_a_correct_board_and_writes_its_report(tmp_path, capsys):
    arch = resolve("hexapod-5-5")
    out = tmp_path / "r" / "check.json"
    with PtyBoard(arch) as board:
        assert main(["board", "check", "hexapod-5-5", "--port", board.port, "--vectors", "300",
                     "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["backend"] == "ehw-board" and rep["bus"] == "uart" and rep["mismatches"] == 0
    assert rep["vectors"] >= 300 and rep["coverage"]["fe_functions"]["fraction"] == 1.0
    assert rep["identity"]["ARCH_HASH"] and rep["bus_cost"]["bytes_in"] > 0
    assert "identity matches" in capsys.readouterr().out


def test_board_check_reports_a_board_that_computes_wrong(tmp_path, capsys):
    """A board whose output 0 is inverted whenever input 0 is 1 (a stuck path): exit 1, the mismatch named."""
    arch = resolve("hexapod-5-5")
    soft = reference_evaluator(arch)

    def broken(cfg, x):
        y = np.array(soft.evaluate(cfg, x))
        y[..., 0] ^= np.asarray(x)[None, :, 0].astype(y.dtype)
        return y

    out = tmp_path / "check.json"
    with PtyBoard(arch, broken) as board:
        assert main(["board", "check", "hexapod-5-5", "--port", board.port, "--vectors", "200",
                     "--json", str(out)]) == 1
    rep = json.loads(out.read_text())
    first = rep["first_mismatch"]
    assert rep["mismatches"] > 0 and first["input"][0] == 1 and first["hardware"][0] != first["software"][0]
    assert len(first["cbs"]) == arch.n_fabs
    assert "FIRST MISMATCH" in capsys.readouterr().out


def test_board_check_refuses_another_design_on_the_board(capsys):
    with PtyBoard(resolve("hexapod-10-5")) as board:
        assert main(["board", "check", "hexapod-5-5", "--port", board.port]) == 2
    assert "does not hold the design" in capsys.readouterr().err


@pytest.mark.parametrize("argv, field", [
    (["board", "check", "hexapod-5-5", "--bus", "uart"], "--port"),
    (["board", "check", "hexapod-5-5", "--port", "/nonexistent/tty"], "--port"),
    (["board", "check", "hexapod-5-5", "--bus", "axi", "--port", "/dev/null"], "--port"),
    (["board", "check", "hexapod-5-5", "--port", "x", "--offset", "0x100"], "--offset"),
    (["board", "check", "hexapod-5-5"], "--port"),  # /dev/mem: only on the DE10-Nano's ARM, not this x86
    (["evolve", "hexapod", "--controller", "vpld", "--backend", "ehw-sim", "--port", "/dev/ttyUSB0"], "--port"),
    (["evolve", "hexapod", "--controller", "vpld", "--backend", "ehw-board", "--bus", "uart"], "--port"),
])
def test_bad_board_options_name_the_field(argv, field, tmp_path, capsys):
    assert main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] == "evolve" else [])]) == 2
    err = capsys.readouterr().err
    assert field in err, err
    assert not (tmp_path / "o").exists()


def test_ehw_board_refuses_co_simulation_options():
    with pytest.raises(VpldError, match="ehw-master"):
        open_evaluator(resolve("hexapod-5-5"), "ehw-board", bus="uart", port="/dev/null", master="fast").__enter__()


def _runs(out):
    """What an evolution computed (without seconds and work counts: the board's include bus words)."""
    data = json.loads((out / "results.json").read_text())
    return [{k: v for k, v in r.items() if k != "counts" and "seconds" not in k} for r in data["runs"]], data


def test_an_evolution_on_the_board_is_identical_to_soft(tmp_path):
    """The GA with the board in its loop (the example task, through the CLI): the same runs as on soft."""
    argv = ["evolve", "example", "--runs", "2", "--generations", "4", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "soft")]) == 0
    with PtyBoard(resolve("example-8-5")) as board:
        assert main([*argv, "--backend", "ehw-board", "--bus", "uart", "--port", board.port,
                     "--out", str(tmp_path / "board")]) == 0
    soft, _ = _runs(tmp_path / "soft")
    on_board, data = _runs(tmp_path / "board")
    assert on_board == soft and board.bridge.frames > 0
    counts = data["runs"][0]["counts"]
    assert counts["bus_reads"] > 0 and counts["commits"] > 0 and "cycles" not in counts
    assert data["meta"]["backend"] == "ehw-board" and data["meta"]["bus"] == "uart"
