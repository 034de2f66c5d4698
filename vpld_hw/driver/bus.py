"""The one small bus interface every VPLD transport implements.

A bus moves aligned 32-bit words to and from a component's register window
(byte offsets from the component's base, as in ``regmap.json``)::

    read32(offset) -> int                        one read transaction
    write32(offset, value, strobe=0xF) -> None   one write; strobe = byte enables
    wait(clocks) -> None                         let `clocks` component clocks pass

A transaction the slave answers with anything but ``okay`` raises
:class:`BusError` naming the offset, the response (``slverr`` / ``decerr``, the
names of ``regmap.json``'s ``responses``) and the operation. Every bus counts
``reads``, ``writes`` and ``waited_clocks`` (failed transactions included: they
cost bus time too); :meth:`Bus.counts` snapshots them for the timing model.

Implementations: :class:`~vpld_hw.driver.devmem.DevMemBus` (the DE10-Nano's
``/dev/mem``), :class:`~vpld_hw.driver.fake.FakeRegisterFile` (unit tests), and
the cocotb AXI / Avalon / PIO drivers of the co-simulation.

Blocking and async callers: sans-I/O
------------------------------------
In cocotb every bus access is a coroutine, on the board it is a plain call.
Rather than writing the VPLD driver twice, its logic
(:mod:`vpld_hw.driver.vpld`) is *sans-I/O*: each operation is a generator that
yields a **batch** (a list of :class:`Read` / :class:`Write` / :class:`Wait`
ops) and receives the batch's results (the read values, ``None`` for writes and
waits). :func:`drive` runs such a generator over a blocking :class:`Bus`,
:func:`drive_async` over an :class:`AsyncBus` (``await bus.execute(batch)``).
So the very code that talks to the board talks to the simulator, which is what
the design asks for, and a cocotb bus may pipeline a whole batch (the driver
puts every transaction of one configuration's evaluation in one batch, since
none of them depends on a value read in it). A cocotb test that prefers
blocking calls (``cocotb.bridge``) can instead wrap its coroutines in a
:class:`Bus` subclass and use the blocking driver unchanged.

Contract for implementers: ops of a batch take effect in order; a read that
follows a write must observe it (on AXI: wait for BRESP before issuing AR, as
the channels are not ordered against each other). Implement ``_read32`` /
``_write32`` (the transport, returning the response name) and, if the
transport can do better than one op at a time, override ``execute`` (then
update ``reads`` / ``writes`` yourself).

Standalone
----------
This file, ``vpld.py`` and ``devmem.py`` use only the Python standard library
(plus numpy in ``vpld.py``), never Amaranth, numba or the rest of vpld_hw, so
they can be copied with ``regmap.json`` onto the DE10-Nano's ARM Linux. Inside
the package, :class:`DriverError` subclasses :class:`vpld_hw.errors.VpldError`
(so the CLI reports it like any bad input); copied alone, it subclasses a local
stand-in with the same constructor and message format.
"""

from __future__ import annotations

from collections.abc import Generator, Iterable
from typing import Any, NamedTuple, Union

if __package__:  # imported as vpld_hw.driver.bus: be the project's error type
    from ..errors import VpldError as _ErrorBase
else:  # copied onto the board without vpld_hw

    class _ErrorBase(ValueError):  # type: ignore[no-redef]
        """Stand-in for vpld_hw.errors.VpldError: ``source: field = value: message: expected ...``."""

        def __init__(
            self,
            message: str | None = None,
            *,
            source: str | None = None,
            field: str | None = None,
            value: Any = ...,
            expected: str | None = None,
        ) -> None:
            self.message, self.source, self.field, self.value, self.expected = message, source, field, value, expected
            head = field if field is not None else ""
            if field is not None and value is not ...:
                text = repr(value)
                head += " = " + (text if len(text) <= 60 else text[:57] + "...")
            parts = [p for p in (head, message, f"expected {expected}" if expected else "") if p]
            text = ": ".join(parts) or "invalid input"
            super().__init__(f"{source}: {text}" if source else text)


__all__ = [
    "RESPONSE_NAMES",
    "AsyncBus",
    "BatchBus",
    "Bus",
    "BusError",
    "DriverError",
    "Op",
    "Read",
    "Wait",
    "Write",
    "check_write",
    "drive",
    "drive_async",
]

MASK32 = 0xFFFF_FFFF
# AXI RRESP/BRESP (and Avalon `response`) codes -> the names regmap.json uses.
RESPONSE_NAMES = {0b00: "okay", 0b01: "exokay", 0b10: "slverr", 0b11: "decerr"}


class DriverError(_ErrorBase):
    """A driver-level failure: wrong design, bad map, bad argument, bus error."""


class BusError(DriverError):
    """The slave answered a transaction with an error response (or the bus refused it)."""

    def __init__(self, offset: int, response: str, op: str, message: str | None = None) -> None:
        self.offset, self.response, self.op = offset, response, op
        super().__init__(
            message or f"bus {op} answered {response}",
            field=f"{op} 0x{offset:03X}",
            expected="okay",
        )


class Read(NamedTuple):
    offset: int


class Write(NamedTuple):
    offset: int
    value: int
    strobe: int = 0xF


class Wait(NamedTuple):
    clocks: int


Op = Union[Read, Write, Wait]  # noqa: UP007 - the board may run Python < 3.10
Batch = list  # list[Op]


def _check_offset(offset: Any) -> int:
    if not isinstance(offset, int) or isinstance(offset, bool) or offset < 0:
        raise DriverError(field="offset", value=offset, expected="a non-negative integer byte offset")
    return offset


def check_write(offset: Any, value: Any, strobe: Any) -> None:
    _check_offset(offset)
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MASK32:
        raise DriverError(field=f"write 0x{offset:03X} value", value=value, expected="an integer 0..0xFFFFFFFF")
    if not isinstance(strobe, int) or not 0 <= strobe <= 0xF:
        raise DriverError(field=f"write 0x{offset:03X} strobe", value=strobe, expected="byte enables 0..0xF")


class _Counts:
    reads: int
    writes: int
    waited_clocks: int

    def _init_counts(self) -> None:
        self.reads = self.writes = self.waited_clocks = 0

    def counts(self) -> dict[str, int]:
        return {"reads": self.reads, "writes": self.writes, "waited_clocks": self.waited_clocks}

    def reset_counts(self) -> None:
        self._init_counts()


class Bus(_Counts):
    """A blocking bus. Subclasses implement ``_read32`` and ``_write32``."""

    def __init__(self) -> None:
        self._init_counts()

    # ---------------------------------------------------------------- the interface
    def read32(self, offset: int) -> int:
        _check_offset(offset)
        self.reads += 1
        value, response = self._read32(offset)
        if response != "okay":
            raise BusError(offset, response, "read")
        return value & MASK32

    def write32(self, offset: int, value: int, strobe: int = 0xF) -> None:
        check_write(offset, value, strobe)
        self.writes += 1
        response = self._write32(offset, value, strobe)
        if response != "okay":
            raise BusError(offset, response, "write")

    def wait(self, clocks: int) -> None:
        """At least ``clocks`` component clocks pass before the next access takes effect.

        Default: nothing to do, because the transport is slower than the core's
        latency (see DevMemBus); a simulator bus advances its clock.
        """
        self.waited_clocks += clocks

    def execute(self, batch: Iterable[Op]) -> list[int | None]:
        out: list[int | None] = []
        for op in batch:
            if isinstance(op, Read):
                out.append(self.read32(op.offset))
            elif isinstance(op, Write):
                self.write32(op.offset, op.value, op.strobe)
                out.append(None)
            else:
                self.wait(op.clocks)
                out.append(None)
        return out

    # ---------------------------------------------------------------- the transport
    def _read32(self, offset: int) -> tuple[int, str]:
        """One read: (data, response name)."""
        raise NotImplementedError

    def _write32(self, offset: int, value: int, strobe: int) -> str:
        """One write: the response name."""
        raise NotImplementedError


class BatchBus(Bus):
    """A Bus whose transport takes whole batches: subclasses implement ``execute``; a single
    access is a batch of one (the UART link, the simulator's C++ bus master)."""

    def read32(self, offset: int) -> int:
        return self.execute([Read(offset)])[0]

    def write32(self, offset: int, value: int, strobe: int = 0xF) -> None:
        self.execute([Write(offset, value, strobe)])

    def wait(self, clocks: int) -> None:
        self.execute([Wait(clocks)])

    def execute(self, batch: Iterable[Op]) -> list[int | None]:
        raise NotImplementedError


class AsyncBus(_Counts):
    """The same interface for coroutine transports (cocotb): every method is awaited."""

    def __init__(self) -> None:
        self._init_counts()

    async def read32(self, offset: int) -> int:
        _check_offset(offset)
        self.reads += 1
        value, response = await self._read32(offset)
        if response != "okay":
            raise BusError(offset, response, "read")
        return value & MASK32

    async def write32(self, offset: int, value: int, strobe: int = 0xF) -> None:
        check_write(offset, value, strobe)
        self.writes += 1
        response = await self._write32(offset, value, strobe)
        if response != "okay":
            raise BusError(offset, response, "write")

    async def wait(self, clocks: int) -> None:
        self.waited_clocks += clocks

    async def execute(self, batch: Iterable[Op]) -> list[int | None]:
        out: list[int | None] = []
        for op in batch:
            if isinstance(op, Read):
                out.append(await self.read32(op.offset))
            elif isinstance(op, Write):
                await self.write32(op.offset, op.value, op.strobe)
                out.append(None)
            else:
                await self.wait(op.clocks)
                out.append(None)
        return out

    async def _read32(self, offset: int) -> tuple[int, str]:
        raise NotImplementedError

    async def _write32(self, offset: int, value: int, strobe: int) -> str:
        raise NotImplementedError


# A driver operation: yields batches, receives their results, returns a value.
Proc = Generator[list, list, Any]


def drive(proc: Proc, bus: Bus) -> Any:
    """Run a sans-I/O driver operation over a blocking bus; returns its result."""
    try:
        batch = next(proc)
        while True:
            batch = proc.send(bus.execute(batch))
    except StopIteration as stop:
        return stop.value
    finally:
        proc.close()


async def drive_async(proc: Proc, bus: AsyncBus) -> Any:
    """Run a sans-I/O driver operation over an async bus (cocotb)."""
    try:
        batch = next(proc)
        while True:
            batch = proc.send(await bus.execute(batch))
    except StopIteration as stop:
        return stop.value
    finally:
        proc.close()
