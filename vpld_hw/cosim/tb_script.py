"""cocotb testbench: play a script of bus operations on a generated EHW.

Runs inside the simulator (started by :func:`vpld_hw.cosim.runner.run_script`).
It knows the bus protocols and nothing about VPLDs: it drives the real AXI3,
Avalon-MM or PIO ports cycle by cycle and writes down what the hardware
answered. The masters are those of :mod:`vpld_hw.cosim.drivers` (their
timing discipline is explained there).
"""

from __future__ import annotations

import json
import os

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, RisingEdge

from .drivers import CLOCK_NS, AvalonMaster, AxiMaster, Timeout


@cocotb.test()
async def script(dut):
    with open(os.environ["VPLD_TB_PLAN"]) as fh:
        plan = json.load(fh)
    timeout = plan["timeout"]
    Clock(dut.clk, CLOCK_NS, unit="ns").start()  # 50 MHz, the DE10-Nano's clock
    dut.rst.value = 1
    bus = plan["bus"]
    if bus == "axi":
        port = AxiMaster(dut, timeout)
    elif bus == "avalon":
        port = AvalonMaster(dut, timeout)
    else:
        port = None
        dut.pio_commit.value = 0
    await ClockCycles(dut.clk, 3)
    dut.rst.value = 0
    await RisingEdge(dut.clk)

    answers = []
    conduits: dict[str, int] = {}
    for op in plan["ops"]:
        kind = op["op"]
        try:
            if kind == "read":
                r = await port.read(op["addr"])
                answers.append({"data": r["data"][0], "resp": r["resp"][0]})
            elif kind == "write":
                answers.append(await port.write(op["addr"], [op["data"]], op.get("strb", 0xF)))
            elif kind == "burst_read":
                answers.append(
                    await port.read(op["addr"], op["len"], id=op.get("id", 0), burst=op.get("burst", 1),
                                    size=op.get("size", 2))
                )
            elif kind == "burst_write":
                answers.append(
                    await port.write(op["addr"], op["data"], op.get("strb", 0xF), id=op.get("id", 0),
                                     burst=op.get("burst", 1), size=op.get("size", 2))
                )
            elif kind == "pio_set":
                getattr(dut, op["port"]).value = op["value"]
                await RisingEdge(dut.clk)
                answers.append({})
            elif kind == "pio_slice":  # one PIO register: a slice of its conduit, the rest kept
                mask = ((1 << op["width"]) - 1) << op["lsb"]
                v = (conduits.get(op["port"], 0) & ~mask) | ((op["value"] << op["lsb"]) & mask)
                conduits[op["port"]] = v
                getattr(dut, op["port"]).value = v
                await RisingEdge(dut.clk)
                answers.append({})
            elif kind == "pio_get":
                await RisingEdge(dut.clk)  # the value that edge sampled
                answers.append({"value": int(getattr(dut, op["port"]).value)})
            elif kind == "wait":
                if op["cycles"]:
                    await ClockCycles(dut.clk, op["cycles"])
                answers.append({})
            else:
                raise ValueError(f"unknown op {kind!r}")
        except Timeout as t:
            answers.append({"timeout": True, "signal": str(t)})
            break  # the bus is stuck: nothing after this would mean anything
    with open(os.environ["VPLD_TB_RESULT"], "w") as fh:
        json.dump(answers, fh)
