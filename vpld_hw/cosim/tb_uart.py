"""cocotb testbench: the host's UART driver against the generated UART bridge, over a simulated serial line.

Runs inside the simulator (started by :func:`vpld_hw.cosim.runner.run_uart`). The line is
simulated at the bit level: :class:`SerialLine` drives the design's ``uart_rx`` bit by bit
(8N1 at the link's ``clocks_per_bit``, one timer per bit, so no Python runs per clock) and
decodes ``uart_tx`` the way a UART does (the falling edge of the start bit, then samples in
the middle of each bit). The host side is the board's own code,
:class:`vpld_hw.driver.uart.UartBus` (and :class:`~vpld_hw.driver.vpld.VpldDriver` over it),
run in a thread bridged to the simulator (``cocotb.task.bridge`` / ``resume``) through
:class:`SimPort`, a pyserial-like port whose bytes go onto the simulated line.

Steps of the plan (JSON), each answered with what went out (``tx``) and came back (``rx``) as
hex, and the clocks it took:

* ``{"batch": [["r", off], ["w", off, value, strobe], ["wait", clocks], ...]}``: one
  ``UartBus.execute``; answers ``values`` or ``error`` (``kind`` bus: offset, response, op;
  ``kind`` link: the message) and the bus's counts;
* ``{"raw": hex, "ferr": [indices]}``: bytes put on the line as they are (bad frames), those at
  ``ferr`` sent with a stop bit of 0 (a framing error); answered with what the bridge sent
  until the line was quiet;
* ``{"evaluate": {"configs": [[...]], "inputs": [[...]]}}``: ``VpldDriver.evaluate`` (the GA's
  call) over the UART bus; answers ``outputs``.
"""

from __future__ import annotations

import collections
import json
import os

import cocotb
from cocotb.clock import Clock
from cocotb.task import bridge, resume
from cocotb.triggers import ClockCycles, Edge, Event, FallingEdge, First, RisingEdge, Timer
from cocotb.utils import get_sim_time

from ..driver.bus import BusError, Read, Wait, Write
from ..driver.uart import END, LinkError, UartBus


class SerialLine:
    """The simulated serial cable: host bytes onto ``uart_rx``, ``uart_tx`` decoded into bytes."""

    def __init__(self, dut, clocks_per_bit: int, clock_ns: int):
        self.dut = dut
        self.bit_ns = clocks_per_bit * clock_ns
        self.clock_ns = clock_ns
        self.out: collections.deque = collections.deque()  # (byte, framing error)
        self.written = bytearray()  # every byte put on the line (the host's and the raw steps')
        self.received = bytearray()
        self.bad_stop = 0  # bytes from the bridge with a stop bit of 0 (must stay 0)
        self.sent = 0
        self._kick = Event()
        self._got = Event()
        self._idle = Event()
        self._idle.set()
        dut.uart_rx.value = 1
        cocotb.start_soon(self._send_loop())
        cocotb.start_soon(self._receive_loop())

    def put(self, data: bytes, ferr: frozenset = frozenset()) -> None:
        self.written += data
        for k, b in enumerate(data):
            self.out.append((b, k in ferr))
        if self.out:
            self._idle.clear()
            self._kick.set()

    async def _send_loop(self) -> None:
        rx = self.dut.uart_rx
        while True:
            if not self.out:
                self._idle.set()
                self._kick.clear()
                await self._kick.wait()
                await RisingEdge(self.dut.clk)
                await Timer(self.clock_ns // 2, unit="ns")  # between edges: no race with the sampling edge
                continue
            byte, ferr = self.out.popleft()
            bits = [0] + [(byte >> i) & 1 for i in range(8)] + [0 if ferr else 1] + ([1] if ferr else [])
            k = 0
            while k < len(bits):  # one timer per run of equal bits: the line only changes between runs
                run = 1
                while k + run < len(bits) and bits[k + run] == bits[k]:
                    run += 1
                rx.value = bits[k]
                await Timer(run * self.bit_ns, unit="ns")
                k += run
            self.sent += 1

    async def _receive_loop(self) -> None:
        """Decode ``uart_tx`` from its edges: after a start bit's falling edge, the level of the line at
        the middle of each bit follows from the edges seen before that time (a UART's samples,
        without waking up per bit)."""
        tx = self.dut.uart_tx
        edge = Edge(tx)
        while True:
            await FallingEdge(tx)
            t0 = get_sim_time("ns")
            changes = []  # (time, level after) within the byte
            end = t0 + self.bit_ns * 19 // 2  # the middle of the stop bit
            while True:
                left = end - get_sim_time("ns")
                if left <= 0:
                    break
                fired = await First(edge, Timer(left, unit="ns"))
                if fired is edge:
                    changes.append((get_sim_time("ns"), int(tx.value)))
                else:
                    break

            def level(t: int) -> int:
                v = 0
                for when, after in changes:
                    if when <= t:
                        v = after
                return v

            if level(t0 + self.bit_ns // 2):
                continue  # a glitch, not a start bit
            b = 0
            for i in range(8):
                b |= level(t0 + self.bit_ns * (2 * i + 3) // 2) << i
            if not level(end):
                self.bad_stop += 1
            self.received.append(b)
            self._got.set()

    async def drained(self) -> None:
        await self._idle.wait()

    async def wait_byte(self, ns: int) -> None:
        """Until a byte arrives or ``ns`` pass."""
        self._got.clear()
        await First(self._got.wait(), Timer(ns, unit="ns"))


class SimPort:
    """pyserial's ``write`` / ``read`` / ``in_waiting`` onto the simulated line, for a bridged thread."""

    def __init__(self, line: SerialLine, quiet_ns: int):
        self.line, self.quiet_ns = line, quiet_ns
        self.port = "sim-uart"
        self.pos = 0  # bytes of line.received handed to the host

    async def _write(self, data: bytes) -> None:
        self.line.put(bytes(data))

    async def _read(self, n: int) -> bytes:
        # like a port's read with a timeout: block until something arrived (here: until an END
        # came, which saves a switch to the host thread per byte) or the line was quiet
        while self.line.received.find(END, self.pos) < 0:
            before = len(self.line.received)
            await self.line.wait_byte(self.quiet_ns)
            if len(self.line.received) == before:
                break
        out = bytes(self.line.received[self.pos : self.pos + n])
        self.pos += len(out)
        return out

    def write(self, data: bytes) -> int:
        resume(self._write)(data)
        return len(data)

    def read(self, n: int = 1) -> bytes:
        return resume(self._read)(n)

    @property
    def in_waiting(self) -> int:
        return len(self.line.received) - self.pos


def _ops(batch: list) -> list:
    out = []
    for op in batch:
        if op[0] == "r":
            out.append(Read(op[1]))
        elif op[0] == "w":
            out.append(Write(op[1], op[2], op[3]))
        else:
            out.append(Wait(op[1]))
    return out


@bridge
def _run_batch(bus: UartBus, batch: list) -> dict:
    bus.reset_counts()
    try:
        values = bus.execute(_ops(batch))
        res = {"values": values}
    except BusError as err:
        res = {"error": {"kind": "bus", "offset": err.offset, "response": err.response, "op": err.op}}
    except LinkError as err:
        res = {"error": {"kind": "link", "message": str(err)}}
    res["counts"] = bus.counts()
    return res


@bridge
def _make_bus(port: SimPort, link: dict) -> UartBus:
    return UartBus(port, baud=int(link["baud"]), limits=link, timeout=10.0)


@bridge
def _evaluate(driver, configs, inputs):
    import numpy as np

    return driver.evaluate(np.asarray(configs, dtype=np.int32), np.asarray(inputs)).tolist()


@cocotb.test()
async def uart(dut):
    with open(os.environ["VPLD_TB_PLAN"]) as fh:
        plan = json.load(fh)
    link = plan["link"]
    clock_ns = int(plan["clock_ns"])
    cpb = int(link["clocks_per_bit"])
    Clock(dut.clk, clock_ns, unit="ns").start()
    dut.uart_rx.value = 1
    dut.rst.value = 1
    await ClockCycles(dut.clk, 3)
    dut.rst.value = 0
    await RisingEdge(dut.clk)
    line = SerialLine(dut, cpb, clock_ns)
    byte_ns = 10 * cpb * clock_ns
    port = SimPort(line, quiet_ns=int(plan.get("quiet_bytes", 64)) * byte_ns)
    bus = await _make_bus(port, link)
    await line.drained()
    driver = None

    results = []
    for step in plan["steps"]:
        t0 = get_sim_time("ns")
        tx0, rx0 = len(line.written), len(line.received)
        if "batch" in step:
            res = await _run_batch(bus, step["batch"])
        elif "raw" in step:
            line.put(bytes.fromhex(step["raw"]), frozenset(step.get("ferr", ())))
            await line.drained()
            while True:  # until the bridge has answered everything and the line is quiet
                n = len(line.received)
                await Timer(4 * byte_ns, unit="ns")
                if len(line.received) == n and not int(dut.busy.value):
                    break
            port.pos = len(line.received)  # the host did not read these
            res = {}
        elif "evaluate" in step:
            if driver is None:
                driver = await _make_driver(bus, plan)
            res = {"outputs": await _evaluate(driver, step["evaluate"]["configs"], step["evaluate"]["inputs"]),
                   "counts": bus.counts()}
        else:
            raise ValueError(f"unknown step {sorted(step)}")
        res["tx"] = bytes(line.written[tx0:]).hex()
        res["rx"] = bytes(line.received[rx0:]).hex()
        res["clocks"] = int((get_sim_time("ns") - t0) // clock_ns)
        results.append(res)
    results.append({"bad_stop_bits": line.bad_stop, "error_led": int(dut.error.value)})
    with open(os.environ["VPLD_TB_RESULT"], "w") as fh:
        json.dump(results, fh)


@bridge
def _make_driver(bus: UartBus, plan: dict):
    from dataclasses import replace

    from ..arch import Hardware, resolve
    from ..driver.vpld import VpldDriver

    # the build's [hardware] options, which may differ from the shipped file's (the driver checks hw_hash)
    arch = replace(resolve(plan["arch"]), hardware=Hardware(**plan["hardware"]))
    return VpldDriver(bus, plan["regmap"], arch=arch)


# ---------------------------------------------------------------------- the ehw-sim server's UART bus
class SimUartBus(UartBus):
    """:class:`UartBus` on the simulated line that also counts the simulated clocks (``cycles``)."""

    def __init__(self, port: SimPort, link: dict, clock_ns: int) -> None:
        self.clock_ns = clock_ns
        super().__init__(port, baud=int(link["baud"]), limits=link, timeout=30.0)

    def counts(self) -> dict[str, int]:
        return {**super().counts(), "cycles": int(get_sim_time("ns") // self.clock_ns)}


class BridgedDriver:
    """A blocking :class:`~vpld_hw.driver.vpld.VpldDriver` whose operations are awaited (each runs
    in a bridge thread), so :mod:`vpld_hw.cosim.tb_server` serves the UART bus like the others."""

    def __init__(self, driver) -> None:
        self.driver = driver

    def __getattr__(self, name: str):
        value = getattr(self.driver, name)
        return bridge(value) if callable(value) and not isinstance(value, list) else value


async def start_uart(dut, regmap: dict):
    """Clock, reset, the serial line and the host's UART driver: (bus, awaitable driver)."""
    from ..driver.vpld import VpldDriver

    link = regmap["uart"]
    clock_ns = round(1e9 / link["clock_hz"])
    Clock(dut.clk, clock_ns, unit="ns").start()
    dut.uart_rx.value = 1
    dut.rst.value = 1
    await ClockCycles(dut.clk, 3)
    dut.rst.value = 0
    await RisingEdge(dut.clk)
    line = SerialLine(dut, int(link["clocks_per_bit"]), clock_ns)
    port = SimPort(line, quiet_ns=64 * 10 * int(link["clocks_per_bit"]) * clock_ns)

    @bridge
    def make():
        bus = SimUartBus(port, link, clock_ns)
        return bus, VpldDriver(bus, regmap, backend="ehw-sim")

    bus, drv = await make()
    return bus, BridgedDriver(drv)
