"""A software register file with exactly the semantics of the generated EHW's bus slave.

:class:`FakeRegisterFile` is the unit-test double of the driver and the
reference the hardware register block is tested against: it answers every
access the way :mod:`vpld_hw.gen.regmap` defines, from ``regmap.json`` alone,
and computes the outputs from the *live* CBS and the input registers with an
evaluator (the software VPLD for digital architectures, the bit-exact
:class:`vpld_hw.fixed.FixedVPLD` for fixed-point ones).

Semantics (AXI and Avalon maps):

* an address that is not a multiple of 4: ``slverr``, read data 0, no effect;
* an offset the map does not list (or beyond ``span``): ``decerr``, read data 0,
  no effect;
* a write to a read-only register (ID, ``COMMITS``, ``OUT``): ``slverr``, no effect;
* read-write registers (``IN``, ``CBS``) honour the byte strobes; bits above a
  register's ``width`` are dropped and read 0 -- except that fixed-point
  signal registers (``IN``/``OUT`` of a map with a ``qformat``) read
  sign-extended to 32 bits;
* ``CONTROL`` (write-only) reads 0 (``okay``); a write whose byte 0 is enabled
  and whose bit 0 is 1 commits: the live CBS becomes a copy of the shadow CBS
  and ``COMMITS`` counts up (mod 2**32). Writes to ``CBS`` never touch the live
  CBS, so outputs change only at a commit or an input write;
* the identification registers read their ``reset`` values.

PIO maps (each register is the data register of an Altera PIO core, 16 bytes
apart): the same decoding, plus

* Altera PIO cores have no byte enables: any write with a non-zero strobe
  stores the whole word (masked to the core's width); strobe 0 does nothing;
* ``CONTROL`` is a 1-bit output PIO: it holds the level written, and a commit
  happens on its rising edge only (writing 1 twice commits once);
* signal registers read zero-extended (a PIO core returns its ``width`` bits).

Where a real PIO system differs, the fake is deliberately stricter: the other
three registers of each PIO core (direction, interrupt mask, edge capture) and
gaps answer ``decerr`` here, so a driver that touches them fails in the tests
(on the board they read undefined values and ignore writes). An output PIO's
data register also reads undefined on a real system; the fake returns what was
written, as the map's ``rw`` says, but the driver never relies on it.

The outputs are settled values: the fake has no clock, so ``LATENCY`` is not
modelled (the driver's ``Wait`` ops are counted by the bus and otherwise ignored).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .bus import MASK32, AsyncBus, Bus

__all__ = ["AsyncFakeBus", "FakeRegisterFile", "FakeSerialPort", "FakeUartBridge"]

EvaluateFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _sext(value: int, bits: int) -> int:
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >> (bits - 1) else value


class FakeRegisterFile(Bus):
    """``FakeRegisterFile(regmap_json, evaluate_fn)``; also a :class:`Bus` (``read32``/``write32``).

    ``evaluate_fn(configs [1, n_fabs, muxes+1] int32, inputs [1, inputs]) -> [1, 1, outputs]``
    is any Evaluator's ``evaluate``: inputs are uint8 bits (digital) or int64
    codes (fixed point), outputs bits or codes.
    """

    def __init__(self, regmap_json: dict, evaluate_fn: EvaluateFn, *, trace: bool = False) -> None:
        super().__init__()
        m = regmap_json
        self.map = m
        self.evaluate_fn = evaluate_fn
        self.pio = m["bus"] == "pio"
        self.fixed = m.get("qformat") is not None
        self.signal_bits = m["signal_bits"]
        self.span = m["span"]
        self.inputs, self.outputs = m["inputs"], m["outputs"]
        self.by_offset = {r["offset"]: r for r in m["registers"]}
        self.in_regs = sorted((r for r in m["registers"] if r["group"] == "in"), key=lambda r: r["offset"])
        self.out_regs = sorted((r for r in m["registers"] if r["group"] == "out"), key=lambda r: r["offset"])
        self.cbs_regs = sorted((r for r in m["registers"] if r["group"] == "cbs"), key=lambda r: r["offset"])
        fields = m["cbs_fields"]
        self.slots = 1 + max(f["slot"] for f in fields)
        self.n_fabs = len(fields) // self.slots
        self._fields = [(f["offset"], (1 << f["width"]) - 1) for f in fields]
        # trace: every transaction as (op, offset, value, strobe, response)
        self.trace: list[tuple] | None = [] if trace else None
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Power-on state: every register at its reset value, live CBS 0, no commits."""
        self.values = {r["offset"]: r["reset"] for r in self.map["registers"] if r["access"] in ("rw", "wo")}
        self.live = [0] * len(self.cbs_regs)
        self.commits = 0
        self.control_level = 0
        self.evaluations = 0
        self._out: list[int] | None = None

    @property
    def shadow(self) -> list[int]:
        return [self.values[r["offset"]] for r in self.cbs_regs]

    def live_config(self) -> np.ndarray:
        """The live CBS as a flat configuration [n_fabs, muxes+1] (any code the bits hold)."""
        value = 0
        for k, w in enumerate(self.live):
            value |= w << (32 * k)
        flat = [(value >> off) & mask for off, mask in self._fields]
        return np.array(flat, dtype=np.int32).reshape(self.n_fabs, self.slots)

    def input_vector(self) -> np.ndarray:
        """The input registers as signals [inputs]: bits (uint8) or codes (int64)."""
        words = [self.values[r["offset"]] for r in self.in_regs]
        if self.fixed:
            return np.array([_sext(w, self.signal_bits) for w in words], dtype=np.int64)
        value = 0
        for k, w in enumerate(words):
            value |= w << (32 * k)
        return np.array([(value >> i) & 1 for i in range(self.inputs)], dtype=np.uint8)

    def _commit(self) -> None:
        self.live = self.shadow
        self.commits = (self.commits + 1) & MASK32
        self._out = None

    def _outputs(self) -> list[int]:
        """The output register words, from the live CBS and the inputs (computed once per change)."""
        if self._out is None:
            y = np.asarray(self.evaluate_fn(self.live_config()[None], self.input_vector()[None]))
            y = y.reshape(-1)
            if y.shape[0] != self.outputs:
                raise ValueError(f"evaluate_fn returned {y.shape[0]} outputs, the map says {self.outputs}")
            self.evaluations += 1
            if self.fixed:
                lo, hi = -(1 << (self.signal_bits - 1)), (1 << (self.signal_bits - 1)) - 1
                codes = [int(v) for v in y]
                if any(not lo <= c <= hi for c in codes):
                    raise ValueError(f"evaluate_fn returned codes outside {lo}..{hi}: {codes}")
                self._out = [c & ((1 << self.signal_bits) - 1) for c in codes]
            else:
                words = [0] * len(self.out_regs)
                for i, bit in enumerate(y.tolist()):
                    if bit:
                        words[i // 32] |= 1 << (i % 32)
                self._out = words
        return self._out

    def _signal_read(self, raw: int, reg: dict) -> int:
        if self.fixed and not self.pio:
            return _sext(raw, reg["width"]) & MASK32
        return raw

    # ---------------------------------------------------------------- the slave
    def transact_read(self, offset: int) -> tuple[int, str]:
        """One read as the slave answers it: (data, response name)."""
        value, resp = self._read(offset)
        if self.trace is not None:
            self.trace.append(("read", offset, value, None, resp))
        return value, resp

    def _read(self, offset: int) -> tuple[int, str]:
        if offset % 4:
            return 0, "slverr"
        reg = self.by_offset.get(offset) if offset < self.span else None
        if reg is None:
            return 0, "decerr"
        group = reg["group"]
        if group == "id":
            return reg["reset"], "okay"
        if reg["access"] == "wo":  # CONTROL; PIO output cores, which do not read back
            return 0, "okay"
        if reg["name"] == "COMMITS":
            return self.commits, "okay"
        if group == "out":
            return self._signal_read(self._outputs()[self.out_regs.index(reg)], reg), "okay"
        if group == "in":
            return self._signal_read(self.values[offset], reg), "okay"
        return self.values[offset], "okay"  # cbs: the shadow word

    def transact_write(self, offset: int, value: int, strobe: int = 0xF) -> str:
        """One write as the slave answers it: the response name."""
        resp = self._write(offset, value & MASK32, strobe & 0xF)
        if self.trace is not None:
            self.trace.append(("write", offset, value, strobe, resp))
        return resp

    def _write(self, offset: int, value: int, strobe: int) -> str:
        if offset % 4:
            return "slverr"
        reg = self.by_offset.get(offset) if offset < self.span else None
        if reg is None:
            return "decerr"
        if reg["access"] == "ro":
            return "slverr"
        if self.pio:
            if strobe == 0:
                return "okay"
            mask = MASK32  # a PIO core has no byte enables
        else:
            mask = sum(0xFF << (8 * i) for i in range(4) if strobe >> i & 1)
        if reg["name"] == "CONTROL":
            if self.pio:
                level = value & 1
                if level and not self.control_level:
                    self._commit()
                self.control_level = level
            elif strobe & 1 and value & 1:
                self._commit()
            return "okay"
        old = self.values[offset]
        self.values[offset] = ((old & ~mask) | (value & mask)) & ((1 << reg["width"]) - 1)
        if reg["group"] == "in" and self.values[offset] != old:
            self._out = None
        return "okay"

    # the Bus transport
    _read32 = transact_read

    def _write32(self, offset: int, value: int, strobe: int) -> str:
        return self.transact_write(offset, value, strobe)

    # ---------------------------------------------------------------- construction
    @classmethod
    def for_arch(cls, arch: Any, bus: str = "axi", **options: Any) -> FakeRegisterFile:
        """The fake of ``vpld-hw gen ARCH --bus BUS``: its register map and the matching soft model."""
        from ..arch import resolve
        from ..gen.regmap import build

        a = resolve(arch)
        return cls(build(a, bus).to_json(), reference_evaluator(a).evaluate, **options)


def reference_evaluator(arch: Any) -> Any:
    """The software model the hardware must equal: soft D-VPLD, or the fixed-point F-VPLD."""
    if arch.hardware.fixed:
        from ..fixed import FixedVPLD

        return FixedVPLD(arch)
    from ..soft import compile as soft_compile

    return soft_compile(arch)


class AsyncFakeBus(AsyncBus):
    """A :class:`FakeRegisterFile` behind the async interface (tests the cocotb-side driver path)."""

    def __init__(self, fake: FakeRegisterFile) -> None:
        super().__init__()
        self.fake = fake

    async def _read32(self, offset: int) -> tuple[int, str]:
        return self.fake.transact_read(offset)

    async def _write32(self, offset: int, value: int, strobe: int) -> str:
        return self.fake.transact_write(offset, value, strobe)


class FakeUartBridge:
    """The UART bridge of ``vpld-hw gen --bus uart`` in software: request bytes in, answer bytes out.

    The frame semantics of :mod:`vpld_hw.driver.uart` (SLIP framing, CRC, the frame errors,
    the abort state) over a :class:`FakeRegisterFile` (the register semantics): the reference
    the generated bridge is co-simulated against, byte for byte. Line-level rules, as the
    hardware has them: an END ends a frame (frames of no bytes are ignored); ESC then 0xDC / 0xDD
    store 0xC0 / 0xDB, ESC then any other byte stores that byte and marks the frame
    ``link_error``; a byte with a UART framing error is dropped and marks the frame; bytes past
    ``max_frame`` are not stored (``bad_length``). Frames are answered when they end: the
    bridge's buffer never overruns here (the host's window keeps the hardware's from it too).
    """

    def __init__(self, regs: FakeRegisterFile, limits: dict | None = None) -> None:
        from .uart import LIMITS

        self.regs = regs
        self.max_frame = int({**LIMITS, **(limits or {})}["max_frame"])
        self.abort = False
        self.frames = 0
        self._buf = bytearray()
        self._esc = self._link = False
        self._received = 0

    def feed(self, data: bytes, framing_errors: set[int] | frozenset = frozenset()) -> bytes:
        """The line's bytes (those at the indices in ``framing_errors`` arrive with a framing error)
        -> the answer bytes (escaped, each answer ended by END)."""
        from .uart import END, ESC, ESC_END, ESC_ESC, slip

        out = bytearray()
        for k, b in enumerate(data):
            if k in framing_errors:
                self._link = True
                continue
            if b == END:
                if self._esc:
                    self._link = True
                if self._received:
                    out += slip(self.frame(bytes(self._buf), link_error=self._link, received=self._received))
                self._buf.clear()
                self._esc = self._link = False
                self._received = 0
                continue
            if self._esc:
                self._esc = False
                if b == ESC_END:
                    b = END
                elif b == ESC_ESC:
                    b = ESC
                else:
                    self._link = True
            elif b == ESC:
                self._esc = True
                continue
            self._received += 1
            if len(self._buf) < self.max_frame:
                self._buf.append(b)
        return bytes(out)

    def frame(self, raw: bytes, *, link_error: bool = False, received: int | None = None) -> bytes:
        """The unescaped answer to one received frame (``raw``: its stored bytes)."""
        from .uart import FLAG_START, OP_READ, OP_WRITE, answer_bytes, crc16

        self.frames += 1
        received = len(raw) if received is None else received
        seq = raw[0] if raw else 0
        status = None
        if link_error:
            status = "link_error"
        elif received > self.max_frame or len(raw) < 4:
            status = "bad_length"
        elif crc16(raw) != 0:
            status = "bad_crc"
        else:
            body, pos, ops = raw[:-2], 2, []
            while pos < len(body) and status is None:
                code = body[pos]
                if code != OP_READ and code >> 4 != OP_WRITE >> 4:
                    status = "bad_op"
                elif pos + 4 > len(body):
                    status = "bad_length"
                else:
                    n = body[pos + 1] + 1
                    offset = body[pos + 2] | body[pos + 3] << 8
                    data = body[pos + 4 : pos + 4 + 4 * n] if code != OP_READ else b""
                    pos += 4 + len(data)
                    if code != OP_READ and len(data) < 4 * n:
                        status = "bad_length"
                    ops.append((code, n, offset, data))
        if status is not None:
            self.abort = True
            return answer_bytes(seq, [], status, 0)
        if raw[1] & FLAG_START:
            self.abort = False
        if self.abort:
            return answer_bytes(seq, [], "aborted", 0)
        words, done, status = [], 0, "okay"
        for code, n, offset, data in ops:
            for k in range(n):
                off = offset + 4 * k
                if code == OP_READ:
                    value, resp = self.regs.transact_read(off)
                    if resp == "okay":
                        words.append(value)
                else:
                    resp = self.regs.transact_write(off, int.from_bytes(data[4 * k : 4 * k + 4], "little"), code & 0xF)
                if resp != "okay":
                    status = resp
                    break
                done += 1
            if status != "okay":
                break
        if status != "okay":
            self.abort = True
        return answer_bytes(seq, words, status, done)


class FakeSerialPort:
    """A pyserial-like port whose far end is a :class:`FakeUartBridge` (``write``, ``read``, ``in_waiting``)."""

    def __init__(self, bridge: FakeUartBridge) -> None:
        self.bridge = bridge
        self.port = "fake-uart"
        self._rx = bytearray()
        self.written = bytearray()  # every byte the host wrote
        self.received = bytearray()  # every byte the bridge answered

    def write(self, data: bytes) -> int:
        self.written += data
        answer = self.bridge.feed(bytes(data))
        self.received += answer
        self._rx += answer
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def read(self, n: int = 1) -> bytes:
        out = bytes(self._rx[:n])
        del self._rx[:n]
        return out

    def close(self) -> None:
        pass

    @classmethod
    def for_arch(cls, arch: Any, **options: Any) -> FakeSerialPort:
        """The port of a software ``vpld-hw gen ARCH --bus uart`` board."""
        return cls(FakeUartBridge(FakeRegisterFile.for_arch(arch, "uart", **options)))
