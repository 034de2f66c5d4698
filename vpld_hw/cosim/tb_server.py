"""cocotb test that serves VPLD requests: the simulated EHW as a server.

Started by :class:`vpld_hw.cosim.ehw.EhwSimEvaluator` (see there for why the
simulator is a server). It connects back to the caller's loopback listener,
resets the design, checks its identification registers, and then answers
requests until told to stop. Between requests no simulated time passes (the
process simply blocks in ``recv``), so the hardware state is exactly what the
last request left, as on a board that waits for its host.

Requests (tuples, pickled by multiprocessing.connection):

* ``("evaluate", configs, inputs)`` -> outputs ``[P, N, outputs]`` (bits or codes)
* ``("grouped", configs, inputs)`` -> ``[P, V, outputs]``, configuration p on its
  own vectors ``inputs[p]`` (``[P, V, inputs]``; V = 1 for closed-loop tasks)
* ``("identity",)`` -> the identification registers read
* ``("call", name, args)`` -> one driver operation (``write_cbs``, ``commit``,
  ``write_inputs``, ``read_outputs``, ``evaluate_one``, ``check_identity``)
* ``("close",)`` -> ends the test

Each answer is ``("ok", value, cost)`` or ``("error", kind, message)``; the
cost holds the bus reads / writes, waited and simulated clock cycles, commits,
the wall and CPU time the simulator spent.
"""

from __future__ import annotations

import json
import os
import time
from multiprocessing.connection import Client

import cocotb
from cocotb.clock import Clock

from ..driver.bus import DriverError
from ..driver.vpld import AsyncVpldDriver
from .drivers import CLOCK_NS, make_bus
from ..driver.evaluator import DRIVER_CALLS


def _delta(before: dict, after: dict) -> dict:
    return {k: after[k] - before[k] for k in after}


@cocotb.test()
async def serve(dut):
    host, port = os.environ["VPLD_SIM_ADDR"].rsplit(":", 1)
    conn = Client((host, int(port)), authkey=bytes.fromhex(os.environ["VPLD_SIM_KEY"]))
    with open(os.environ["VPLD_SIM_REGMAP"]) as fh:
        regmap = json.load(fh)
    kind = os.environ["VPLD_SIM_DRIVER"]

    if kind == "uart":  # the host's blocking UART driver over a simulated serial line
        from .tb_uart import start_uart

        bus, drv = await start_uart(dut, regmap)
    else:
        Clock(dut.clk, CLOCK_NS, unit="ns").start()
        dut.rst.value = 1
        bus = make_bus(dut, kind, regmap)
        await bus.wait(3)
        dut.rst.value = 0
        await bus.wait(1)
        drv = AsyncVpldDriver(bus, regmap, backend="ehw-sim")
    try:
        conn.send(("ready", await drv.check_identity(), {}))
    except DriverError as err:
        conn.send(("error", type(err).__name__, str(err)))
        conn.close()
        return

    while True:
        try:
            req = conn.recv()
        except EOFError:  # the caller went away
            break
        if req[0] == "close":
            conn.send(("ok", None, {}))
            break
        before, commits, t0, c0 = bus.counts(), drv.commits, time.perf_counter(), time.process_time()
        drv.calls.clear()  # the costs travel back with the answer
        try:
            if req[0] == "evaluate":
                value = await drv.evaluate(req[1], req[2])
            elif req[0] == "grouped":  # configuration p on its own vectors inputs[p]
                value = await drv.evaluate_grouped(req[1], req[2])
            elif req[0] == "identity":
                value = await drv.check_identity()
            elif req[0] == "call" and req[1] in DRIVER_CALLS:  # one driver operation, as a board program makes it
                value = await getattr(drv, req[1])(*req[2])
            else:
                raise ValueError(f"unknown request {req[0]!r}")
        except (DriverError, ValueError) as err:
            conn.send(("error", type(err).__name__, str(err)))
            continue
        cost = _delta(before, bus.counts())
        cost.update(commits=drv.commits - commits, sim_wall_s=time.perf_counter() - t0,
                    sim_cpu_s=time.process_time() - c0)
        conn.send(("ok", value, cost))
    conn.close()
