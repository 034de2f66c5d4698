"""The UART bus (protocol vpld-hw/uart/1): the host driver against the software bridge, and the
generated bridge under cocotb + Verilator over a bit-level simulated serial line, byte for byte."""

from __future__ import annotations

import json

import numpy as np
import pytest
from amaranth.hdl import Module, Signal
from amaranth.sim import Simulator

import vpld_hw as V
from vpld_hw.arch import resolve
from vpld_hw.driver.bus import BusError, Read, Wait, Write
from vpld_hw.driver.fake import FakeRegisterFile, FakeSerialPort, FakeUartBridge, reference_evaluator
from vpld_hw.driver.uart import (END, ESC, FLAG_START, LIMITS, LinkError, UartBus, crc16, decode_answer,
                                 encode_frame, slip, unslip)
from vpld_hw.driver.vpld import VpldDriver
from vpld_hw.errors import VpldError
from vpld_hw.gen import regmap as regmap_mod
from vpld_hw.gen.uart import crc16_next

SIM_BAUD = 3_125_000  # 25 MHz / 8: the fastest link the bridge takes, so the co-simulation is quick


# ---------------------------------------------------------------------- the protocol, host side
def test_crc_and_slip():
    assert crc16(b"123456789") == 0x29B1  # CRC-16/IBM-3740's check value
    frame = encode_frame(7, FLAG_START, [("r", 0, 3), ("w", 0x40, [0xC0DB00C0], 0xF)])
    assert crc16(frame) == 0 and frame[0] == 7 and frame[1] == FLAG_START
    wire = slip(frame)
    assert wire.count(END) == 1 and wire.endswith(bytes((END,)))
    assert unslip(wire[:-1]) == frame
    assert unslip(bytes((ESC, 0x00))) is None and unslip(bytes((ESC,))) is None


def test_bridge_crc_logic_equals_the_driver_crc():
    """The generator's parallel CRC step (flat XORs) against the driver's table CRC, simulated."""
    m = Module()
    crc, byte = Signal(16), Signal(8)
    nxt = Signal(16)
    m.d.comb += nxt.eq(crc16_next(crc, byte))
    rng = np.random.default_rng(5)
    cases = [(int(rng.integers(0, 1 << 16)), int(rng.integers(0, 256))) for _ in range(300)] + [(0xFFFF, 0), (0, 0xFF)]
    got = []

    async def bench(ctx):
        for c, b in cases:
            ctx.set(crc, c)
            ctx.set(byte, b)
            got.append(ctx.get(nxt))

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()
    assert got == [crc16([b], c) for c, b in cases]


def _random_batches(rm, rng, n_batches, max_ops):
    """Random batches over the span: registers, unmapped and unaligned offsets, partial strobes,
    commits with any value, runs of consecutive words (bursts) and waits."""
    regs = [r.offset for r in rm.registers]
    writable = [r.offset for r in rm.registers if r.access in ("rw", "wo")]
    batches = []
    for _ in range(n_batches):
        ops = []
        for _ in range(int(rng.integers(1, max_ops + 1))):
            kind = rng.choice(["reg_read", "reg_write", "run_read", "run_write", "any", "commit", "wait"],
                              p=[0.3, 0.3, 0.08, 0.07, 0.04, 0.1, 0.11])
            if kind == "reg_read":
                ops.append(["r", int(rng.choice(regs))])
            elif kind == "reg_write":
                ops.append(["w", int(rng.choice(writable if rng.random() < 0.95 else regs)), int(rng.integers(0, 1 << 32)),
                            int(rng.choice([0xF, 0xF, int(rng.integers(0, 16))]))])
            elif kind in ("run_read", "run_write"):
                start = int(rng.integers(0, rm.span // 4)) * 4
                for k in range(int(rng.integers(2, 40))):
                    if kind == "run_read":
                        ops.append(["r", start + 4 * k])
                    else:
                        ops.append(["w", start + 4 * k, int(rng.integers(0, 1 << 32)), 0xF])
            elif kind == "any":
                off = int(rng.integers(0, rm.span + 64))
                ops.append(["r", off] if rng.random() < 0.5 else ["w", off, int(rng.integers(0, 1 << 32)), 0xF])
            elif kind == "commit":
                ops.append(["w", rm["CONTROL"].offset, int(rng.integers(0, 4)), int(rng.integers(0, 16))])
            else:
                ops.append(["wait", int(rng.integers(0, 5))])
        batches.append(ops)
    return batches


def _ops(batch):
    return [Read(o[1]) if o[0] == "r" else Write(o[1], o[2], o[3]) if o[0] == "w" else Wait(o[1]) for o in batch]


def _on_fake(arch, link, steps):
    """The steps on the software bridge (what the co-simulation must reproduce byte for byte)."""
    regs = FakeRegisterFile.for_arch(arch, "uart")
    bridge = FakeUartBridge(regs, link)
    port = FakeSerialPort(bridge)
    bus = UartBus(port, baud=link["baud"], limits=link)
    rm = regmap_mod.build(arch, "uart", uart=link).to_json()
    driver = None
    out = []
    for step in steps:
        tx0, rx0 = len(port.written), len(port.received)
        if "batch" in step:
            bus.reset_counts()
            try:
                res = {"values": bus.execute(_ops(step["batch"]))}
            except BusError as err:
                res = {"error": {"kind": "bus", "offset": err.offset, "response": err.response, "op": err.op}}
            except LinkError as err:
                res = {"error": {"kind": "link", "message": str(err)}}
            res["counts"] = bus.counts()
        elif "raw" in step:
            port.written += bytes.fromhex(step["raw"])
            port.received += bridge.feed(bytes.fromhex(step["raw"]), frozenset(step.get("ferr", ())))
            res = {}
        else:
            if driver is None:
                driver = VpldDriver(bus, rm, arch=arch)
            e = step["evaluate"]
            res = {"outputs": driver.evaluate(np.asarray(e["configs"], dtype=np.int32), np.asarray(e["inputs"])).tolist(),
                   "counts": bus.counts()}
        res["tx"] = bytes(port.written[tx0:]).hex()
        res["rx"] = bytes(port.received[rx0:]).hex()
        out.append(res)
    return out, bridge


def _bad_frames(rm, link, rng):
    """Raw steps: every kind of bad frame, each followed by the abort state's test."""
    cfg = rm["CBS0"].offset
    good = encode_frame(0x31, 0, [("w", cfg, [0x12345678], 0xF), ("r", cfg, 1)])  # no START: aborted after a bad one
    start = encode_frame(0x32, FLAG_START, [("w", cfg, [0x0BADCAFE], 0x3), ("r", cfg, 1)])
    bad_crc = bytearray(good)
    bad_crc[3] ^= 0x40
    cut = encode_frame(0x33, FLAG_START, [])[:2] + bytes((0x10 | 0xF, 0, cfg & 0xFF, cfg >> 8, 1, 2))
    cut = cut + crc16(cut).to_bytes(2, "big")
    bad_op = bytes((0x34, FLAG_START, 0x20, 0, 0, 0))
    bad_op += crc16(bad_op).to_bytes(2, "big")
    long = encode_frame(0x35, FLAG_START, [("w", cfg, list(range(int(link["max_frame"]) // 4)), 0xF)])
    steps = []
    for name, raw, ferr in [
        ("bad_crc", slip(bytes(bad_crc)), ()),
        ("short", bytes((0x36, 0x01, END)), ()),
        ("cut", slip(cut), ()),
        ("bad_op", slip(bad_op), ()),
        ("bad_escape", slip(good)[:4] + bytes((ESC, 0x07)) + slip(good)[4:], ()),
        ("escape_at_end", slip(good)[:-1] + bytes((ESC, END)), ()),
        ("framing_error", slip(start), (int(rng.integers(0, len(slip(start)) - 1)),)),
        ("too_long", slip(long), ()),
    ]:
        steps.append({"raw": raw.hex(), "ferr": list(ferr), "why": name})
        steps.append({"raw": slip(good).hex(), "why": "aborted"})
        steps.append({"raw": (bytes((END,)) + slip(start)).hex(), "why": "start clears the abort"})
    return steps


def test_uart_bus_over_the_fake_bridge_equals_the_register_file():
    """UartBus over the software bridge answers every random batch as the register file does
    directly (values, the first failing access, the counts)."""
    arch = resolve("hexapod-5-5")
    # small buffers: most batches take several frames, a window of two frames in flight
    link = {**regmap_mod.uart_link(), "max_frame": 64, "ring_bytes": 128, "frame_queue": 4}
    rm = regmap_mod.build(arch, "uart", uart=link)
    steps = [{"batch": b} for b in _random_batches(rm, np.random.default_rng(11), 150, 12)]
    got, bridge = _on_fake(arch, link, steps)
    direct = FakeRegisterFile.for_arch(arch, "uart")
    errors = 0
    for step, res in zip(steps, got):
        want = []
        for op in _ops(step["batch"]):
            if type(op) is Read:
                value, resp = direct.transact_read(op.offset)
            elif type(op) is Write:
                resp, value = direct.transact_write(op.offset, op.value, op.strobe), None
            else:
                resp, value = "okay", None
            if resp != "okay":
                assert res["error"] == {"kind": "bus", "offset": op.offset, "response": resp,
                                        "op": "read" if type(op) is Read else "write"}
                errors += 1
                break
            want.append(value)
        else:
            assert res["values"] == want
    assert 20 < errors < len(steps) - 20  # both kinds of batch were exercised
    assert bridge.frames > len(steps) + 50  # batches of several frames (pipelined, aborted behind an error)


def test_bad_frames_are_answered_and_abort_until_start():
    arch = resolve("hexapod-5-5")
    link = regmap_mod.uart_link()
    rm = regmap_mod.build(arch, "uart", uart=link)
    steps = _bad_frames(rm, link, np.random.default_rng(3))
    got, _ = _on_fake(arch, link, steps)
    want_status = {"bad_crc": "bad_crc", "short": "bad_length", "cut": "bad_length", "bad_op": "bad_op",
                   "bad_escape": "link_error", "escape_at_end": "link_error", "framing_error": "link_error",
                   "too_long": "bad_length"}
    for step, res in zip(steps, got):
        answers = [a for a in bytes.fromhex(res["rx"]).split(bytes((END,))) if a]
        assert len(answers) == 1, (step["why"], res["rx"])  # one answer per frame, bad ones included
        seq, words, status, done = decode_answer(unslip(answers[0]))
        if step["why"] in want_status:
            assert (status, done, words) == (want_status[step["why"]], 0, [])
        elif step["why"] == "aborted":
            assert (seq, status, done) == (0x31, "aborted", 0)
        else:
            assert (seq, status, done, words) == (0x32, "okay", 2, [0x0000CAFE])


def test_driver_evaluates_over_the_uart_bus_as_the_soft_model():
    arch = resolve("nav2wd-oa-f")  # fixed point: multi-word CBS, a pipelined core
    rng = np.random.default_rng(8)
    configs = V.random_population(arch, 4, rng)
    w = arch.hardware.word_bits
    x = rng.integers(-(1 << (w - 1)), 1 << (w - 1), size=(6, arch.inputs))
    port = FakeSerialPort.for_arch(arch)
    bus = UartBus(port)
    drv = VpldDriver(bus, regmap_mod.build(arch, "uart").to_json(), arch=arch)
    np.testing.assert_array_equal(drv.evaluate(configs, x), reference_evaluator(arch).evaluate(configs, x))
    c = bus.counts()
    # consecutive words go as bursts: fewer bytes than one 4-byte op header per access
    assert c["frames"] >= 1 and c["bytes_out"] < 8 * c["writes"] + 4 * c["reads"]


def test_uart_link_refuses_what_the_clock_cannot_divide():
    assert regmap_mod.uart_link()["clocks_per_bit"] == 217  # 25 MHz / 115,200
    for bad in (3_000_000, 0, "fast", 5_000_000):
        with pytest.raises(VpldError) as e:
            regmap_mod.uart_link(bad)
        assert "--baud" in str(e.value)
    with pytest.raises(VpldError):
        regmap_mod.build(resolve("hexapod-5-5"), "axi", uart=regmap_mod.uart_link())
    assert regmap_mod.build(resolve("hexapod-5-5"), "uart").to_json()["uart"]["max_frame"] == LIMITS["max_frame"]


def test_gen_uart_cli(tmp_path):
    from vpld_hw.cli import main

    out = tmp_path / "g"
    assert main(["gen", "hexapod-5-5", "--bus", "uart", "--baud", "921600", "--out", str(out)]) == 0
    rm = json.loads((out / "regmap.json").read_text())
    assert rm["bus"] == "uart" and rm["uart"]["baud"] == 921600 and rm["uart"]["clocks_per_bit"] == 27
    man = json.loads((out / "manifest.json").read_text())
    assert man["options"]["uart"]["baud"] == 921600 and not list(out.glob("*_hw.tcl"))
    assert "input uart_rx" in (out / f"{man['module']}.v").read_text().replace("  ", " ")
    assert main(["gen", "hexapod-5-5", "--bus", "axi", "--baud", "921600", "--out", str(tmp_path / "h")]) == 2
    assert not (tmp_path / "h").exists()


# ---------------------------------------------------------------------- the generated bridge, simulated
def _cosim(arch, steps):
    from vpld_hw.cosim.runner import build, run_uart

    link = regmap_mod.uart_link(SIM_BAUD)
    b = build(arch, "uart", uart=link)
    return run_uart(b, steps), link


def _compare(hw, fake, steps):
    for i, (step, h, f) in enumerate(zip(steps, hw, fake)):
        why = step.get("why", "batch" if "batch" in step else "evaluate")
        assert h["tx"] == f["tx"], (i, why)
        assert h["rx"] == f["rx"], (i, why, h["rx"][:200], f["rx"][:200])
        for key in ("values", "error", "counts", "outputs"):
            assert h.get(key) == f.get(key), (i, why, key)


@pytest.mark.parametrize("read_stages", [0, 1])
def test_uart_bridge_cosim_equals_the_software_bridge(read_stages):
    """The generated top (core, register file, UART bridge) under Verilator, driven by UartBus
    through a bit-level serial line: random batches (bursts, errors mid-batch, frames aborted
    behind them), every kind of bad frame, and a VpldDriver evaluation, byte for byte the
    software bridge's answers; also with a staged register-file read (``read_stages = 1``, the
    bridge waiting a clock per read)."""
    from dataclasses import replace

    arch = resolve("hexapod-5-5")
    arch = replace(arch, hardware=replace(arch.hardware, read_stages=read_stages)) if read_stages else arch
    rm = regmap_mod.build(arch, "uart", uart=regmap_mod.uart_link(SIM_BAUD))
    rng = np.random.default_rng(2026)
    batches = [{"batch": b} for b in _random_batches(rm, rng, 36, 25)]
    # one batch of several frames with an error in the first: the frames behind it come back aborted
    big = [["w", rm["CBS0"].offset, k, 0xF] for k in range(150)] + [["r", 0x3]] \
        + [["w", rm["IN0"].offset, k, 0xF] for k in range(300)]  # one register again and again: no bursts
    steps = batches[:12] + [{"batch": big}] + _bad_frames(rm, rm.uart, rng) + batches[12:]
    configs = V.random_population(arch, 2, rng)
    steps.append({"evaluate": {"configs": configs.tolist(), "inputs": rng.integers(0, 2, (3, arch.inputs)).tolist()}})
    hw, link = _cosim(arch, steps)
    fake, _ = _on_fake(arch, link, steps)
    _compare(hw, fake, steps)
    assert hw[-1] == {"bad_stop_bits": 0, "error_led": 1}
    want = reference_evaluator(arch).evaluate(configs, np.asarray(steps[-1]["evaluate"]["inputs"]))
    assert hw[-2]["outputs"] == want.tolist()
    assert fake[12]["counts"]["frames"] > 2 and hw[12]["error"]["offset"] == 0x3


def test_ehw_sim_over_uart_equals_the_soft_model():
    """The ehw-sim backend on the uart bus: the simulator serves the host's VpldDriver over UartBus
    on the simulated line; the outputs equal the soft model's and the costs count the line's bytes."""
    from vpld_hw.backends import open_evaluator
    from vpld_hw.soft import compile

    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(4)
    configs, x = V.random_population(arch, 3, rng), rng.integers(0, 2, (5, arch.inputs))
    with open_evaluator(arch, "ehw-sim", bus="uart") as ev:
        assert ev.master == "cocotb" and ev.model == "bus"
        np.testing.assert_array_equal(ev.evaluate(configs, x), compile(arch).evaluate(configs, x))
        tot = ev.totals()
    assert tot["bus"] == "uart" and tot["frames"] >= 1
    # every access is on the line: at least an op header (4 bytes) per access out, 4 bytes per read back
    assert tot["bytes_out"] >= 4 * (tot["bus_reads"] + tot["bus_writes"]) and tot["bytes_in"] >= 4 * tot["bus_reads"]
    # a byte is 10 bits of clocks_per_bit clocks: the simulated clocks are at least the longer direction's
    assert tot["cycles"] >= 80 * max(tot["bytes_out"], tot["bytes_in"])
    with pytest.raises(VpldError, match="master"):
        open_evaluator(arch, "ehw-sim", bus="uart", master="fast").__enter__()


@pytest.mark.slow
def test_hexapod_evolution_over_uart_is_identical_to_soft():
    """A seeded hexapod evolution (generation 0 and one more) with the EHW behind the UART link
    in the loop: the same best fitness per generation and the same genome as in software."""
    from vpld_hw.tasks.hexapod.config import load_config
    from vpld_hw.tasks.hexapod.controllers import make_controller, resolve_arch
    from vpld_hw.tasks.hexapod.evolution import evolve_leg

    from vpld_hw.backends import open_evaluator

    cfg = load_config()
    arch = resolve_arch("5-5")
    with open_evaluator(arch, "ehw-sim", bus="uart") as ev:
        hw = evolve_leg(make_controller("vpld", cfg, arch, evaluator=ev), cfg, 5, max_generations=1)
        tot = ev.totals()
    sw = evolve_leg(make_controller("vpld", cfg, "5-5"), cfg, 5, max_generations=1)
    assert hw.best_fitness_per_generation == sw.best_fitness_per_generation
    assert all(np.array_equal(hw.best_genome[k], sw.best_genome[k]) for k in sw.best_genome)
    assert tot["configs"] == hw.counts["configs"] and tot["bytes_out"] > 0


# ---------------------------------------------------------------------- the ULX3S (ECP5-85F) board
def test_gen_ulx3s_plan_and_refusals(tmp_path):
    """Without --build: Amaranth's build plan for the ULX3S (RTLIL, Yosys script, pins, script)."""
    from vpld_hw.cli import main

    out = tmp_path / "u"
    assert main(["gen", "hexapod-5-5", "--platform", "ulx3s-85f", "--bus", "uart", "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    module = man["module"]
    assert man["options"]["platform"] == "ulx3s-85f" and man["options"]["build"] is False
    lpf = (out / "ulx3s" / "plan" / f"{module}.lpf").read_text()
    for pin in ("G2", "M1", "L4", "B2", "C2"):  # clk25, the FTDI UART rx / tx, LED 0 / 1 (amaranth-boards)
        assert f'SITE "{pin}"' in lpf, pin
    script = (out / "ulx3s" / "plan" / f"build_{module}.sh").read_text()
    assert "--timing-allow-fail" in script and f"--report {module}-report.json" in script
    for args in (["--platform", "ulx3s-85f"], ["--bus", "uart", "--build"], ["--platform", "de10-nano", "--bus", "uart"]):
        bad = tmp_path / "bad"
        assert main(["gen", "hexapod-5-5", *args, "--out", str(bad)]) == 2, args
        assert not bad.exists()


def test_gen_ulx3s_build_of_a_small_vpld_makes_a_bitstream_that_meets_timing(tmp_path):
    """The default run's --build (the hexapod's is under -m slow): a 4-input [2, 2] VPLD to a .bit here."""
    from vpld_hw.cli import main

    arch = tmp_path / "tiny.toml"
    arch.write_text('[vpld]\nname = "tiny-4-2-2"\ninputs = 4\nlayers = [2, 2]\nfe_table = "logic32"\n')
    out = tmp_path / "u"
    assert main(["gen", str(arch), "--platform", "ulx3s-85f", "--bus", "uart", "--build", "--out", str(out)]) == 0
    module = json.loads((out / "manifest.json").read_text())["module"]
    assert (out / "ulx3s" / "build" / f"{module}.bit").stat().st_size > 100_000
    timing = json.loads((out / "ulx3s" / "timing.json").read_text())
    assert timing["met"] and timing["achieved_mhz"] >= timing["board_clock_mhz"] == 25.0


@pytest.mark.slow
def test_gen_ulx3s_build_makes_a_bitstream_that_meets_timing(tmp_path):
    """--build: the .bit produced here by YoWASP Yosys + nextpnr-ecp5 + ecppack, timing kept and met."""
    from vpld_hw.cli import main
    from vpld_hw.gen.board import timing_summary

    out = tmp_path / "u"
    assert main(["gen", "hexapod-5-5", "--platform", "ulx3s-85f", "--bus", "uart", "--build", "--out", str(out)]) == 0
    module = json.loads((out / "manifest.json").read_text())["module"]
    bit = out / "ulx3s" / "build" / f"{module}.bit"
    assert bit.stat().st_size > 100_000
    timing = json.loads((out / "ulx3s" / "timing.json").read_text())
    assert timing["met"] and timing["achieved_mhz"] >= timing["board_clock_mhz"] == 25.0
    assert timing["utilization"]["TRELLIS_FF"]["used"] > 0 and (out / "ulx3s" / "build" / f"{module}.tim").exists()
    report = json.loads((out / "ulx3s" / "build" / f"{module}-report.json").read_text())
    assert not timing_summary(report, 1_000_000_000)["met"]  # the same report judged against 1 GHz fails
