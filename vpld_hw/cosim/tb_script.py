"""cocotb testbench: play a script of bus operations on a generated EHW.

Runs inside the simulator (started by :func:`vpld_hw.cosim.runner.run_script`).
It knows the bus protocols and nothing about VPLDs: it drives the real AXI3,
Avalon-MM or PIO ports cycle by cycle and writes down what the hardware
answered. The masters are those of :mod:`vpld_hw.cosim.drivers` (their
timing discipline is explained there). On PIO, ``read`` / ``write`` ops address
the PIO map's registers through :class:`~vpld_hw.cosim.drivers.PioBus` (the
``ehw-sim`` PIO bus). With ``cycles`` in the plan every answer also says how many
clocks its op took (what the fast path's equivalence test compares).
"""

from __future__ import annotations

import json
import os

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, RisingEdge
from cocotb.utils import get_sim_time

from ..driver.bus import RESPONSE_NAMES, BusError
from .drivers import CLOCK_NS, AvalonMaster, AxiMaster, PioBus, Timeout

CODES = {name: code for code, name in RESPONSE_NAMES.items()}


@cocotb.test()
async def script(dut):
    with open(os.environ["VPLD_TB_PLAN"]) as fh:
        plan = json.load(fh)
    timeout = plan["timeout"]
    Clock(dut.clk, CLOCK_NS, unit="ns").start()  # 50 MHz, the DE10-Nano's clock
    dut.rst.value = 1
    bus = plan["bus"]
    pio = None
    if bus == "axi":
        port = AxiMaster(dut, timeout)
    elif bus == "avalon":
        port = AvalonMaster(dut, timeout)
    else:
        port = None
        dut.pio_commit.value = 0
        if plan.get("regmap") is not None:
            pio = PioBus(dut, plan["regmap"])
    count = bool(plan.get("cycles"))
    await ClockCycles(dut.clk, 3)
    dut.rst.value = 0
    await RisingEdge(dut.clk)

    answers = []
    conduits: dict[str, int] = {}
    for op in plan["ops"]:
        kind = op["op"]
        t0 = get_sim_time("ns")
        try:
            if kind == "read" and pio is not None:
                try:
                    answers.append({"data": await pio.read32(op["addr"]), "resp": 0})
                except BusError as err:  # PioBus reads 0 on an error response
                    answers.append({"data": 0, "resp": CODES[err.response]})
            elif kind == "write" and pio is not None:
                try:
                    await pio.write32(op["addr"], op["data"], op.get("strb", 0xF))
                    answers.append({"resp": 0})
                except BusError as err:
                    answers.append({"resp": CODES[err.response]})
            elif kind == "read":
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
        if count:
            answers[-1]["cycles"] = int((get_sim_time("ns") - t0) // CLOCK_NS)
    with open(os.environ["VPLD_TB_RESULT"], "w") as fh:
        json.dump(answers, fh)
