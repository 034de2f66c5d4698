"""The UART link to a VPLD EHW: register accesses in CRC-checked frames over a serial port.

Protocol ``vpld-hw/uart/1`` (the generated bridge, :mod:`vpld_hw.gen.uart`, is its other end;
docs/ehw.md has a byte-level example). A **frame** is SLIP-delimited (RFC 1055): its bytes,
with 0xC0 sent as 0xDB 0xDC and 0xDB as 0xDB 0xDD, then END (0xC0). Empty frames (END END)
are ignored, so a host may send END first to flush line noise. Unescaped, a request is::

    seq  flags  op*  crc16

    seq    one byte, echoed in the answer (the host numbers its frames mod 256)
    flags  bit 0 START: the first frame of a batch (clears the abort state, below);
           other bits reserved (send 0)
    op     code  count  offset_lo  offset_hi  [data: 4 x words bytes, little-endian, writes only]
           code 0x00 read, 0x10 | strobe write (strobe = byte enables), anything else bad_op;
           count = words - 1 (1..256 words at offset, offset + 4, ...: an INCR burst);
           offset = the register's byte offset (regmap.json), 16 bits
    crc16  CRC-16/IBM-3740 (poly 0x1021, init 0xFFFF, no reflection, no final xor) of every
           byte before it, big-endian, so the CRC of the whole frame is 0

The answer to every frame that ended with END (one answer per frame, bad frames included)::

    seq  data*  status  done_lo  done_hi  crc16

    data    4 bytes (little-endian) per word read, for the reads that completed
    status  0x00 okay, 0x02 slverr, 0x03 decerr: the response of the first word access that
            was not okay (the register map's response semantics, as AXI and Avalon give them;
            the accesses after it are not made); frame errors, nothing done: 0x10 bad_crc,
            0x11 bad_length (under 4 bytes, over the bridge's maximum, or an op cut short),
            0x12 bad_op (unknown op code), 0x13 link_error (a UART framing error, a bad
            escape or the bridge's buffer overrun inside the frame), 0x14 aborted (an earlier
            frame of the batch failed)
    done    word accesses completed with okay (16 bits)

After any answer that is not okay the bridge aborts: it answers every later frame
``aborted`` without executing it, until a frame with START arrives. So the frames a host
has already sent behind a failing one do nothing, and a batch stops at its first error
exactly as on the memory-mapped buses (:class:`~vpld_hw.driver.bus.Bus`'s contract).

Pipelining. The bridge buffers up to ``ring_bytes`` bytes of unanswered frames and
``frame_queue`` frames; :class:`UartBus` keeps at most that many unanswered (unescaped
bytes, frames) on the line, so a whole batch streams at the link's rate in both directions
without one round trip per access. ``Wait`` ops cost nothing on the link: the bridge holds a
read while a pipelined core settles, as the AXI slave does, and the link is far slower
than the core's latency; they are counted as on every bus.

Standalone: standard library only (plus ``bus.py`` beside it, and pyserial for
:func:`open_serial`); copy it with ``bus.py``, ``vpld.py`` and ``regmap.json`` to the PC
the board is plugged into.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

if __package__:
    from .bus import BatchBus, BusError, DriverError, Read, Wait, Write, check_write
else:
    from bus import BatchBus, BusError, DriverError, Read, Wait, Write, check_write

__all__ = [
    "DEFAULT_BAUD",
    "END",
    "ESC",
    "FLAG_START",
    "LIMITS",
    "LinkError",
    "PROTOCOL",
    "STATUS",
    "STATUS_CODES",
    "UartBus",
    "crc16",
    "decode_answer",
    "encode_frame",
    "open_serial",
    "slip",
    "unslip",
]

PROTOCOL = "vpld-hw/uart/1"
DEFAULT_BAUD = 115200  # the thesis's link
END, ESC, ESC_END, ESC_ESC = 0xC0, 0xDB, 0xDC, 0xDD
OP_READ, OP_WRITE = 0x00, 0x10
FLAG_START = 0x01
MAX_WORDS = 256  # per op (count is one byte)
STATUS = {0x00: "okay", 0x02: "slverr", 0x03: "decerr", 0x10: "bad_crc", 0x11: "bad_length", 0x12: "bad_op",
          0x13: "link_error", 0x14: "aborted"}
STATUS_CODES = {v: k for k, v in STATUS.items()}
# The bridge's buffers (regmap.json "uart" repeats them; the generator reads them from here).
LIMITS = {
    "ring_bytes": 2048,  # unescaped bytes of received, unanswered frames
    "max_frame": 1024,  # unescaped bytes of one request, seq to CRC
    "frame_queue": 16,  # received, unanswered frames
}
BITS_PER_BYTE = 10  # 8N1: start, 8 data bits, stop

_TABLE = []
for _i in range(256):
    _c = _i << 8
    for _ in range(8):
        _c = ((_c << 1) ^ 0x1021) & 0xFFFF if _c & 0x8000 else (_c << 1) & 0xFFFF
    _TABLE.append(_c)


def crc16(data: Iterable[int], crc: int = 0xFFFF) -> int:
    """CRC-16/IBM-3740 (a.k.a. CCITT-FALSE): poly 0x1021, init 0xFFFF; ``crc16(b"123456789") == 0x29B1``."""
    t = _TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ t[((crc >> 8) ^ b) & 0xFF]
    return crc


def slip(payload: bytes) -> bytes:
    """``payload`` escaped, then END."""
    return payload.replace(b"\xdb", b"\xdb\xdd").replace(b"\xc0", b"\xdb\xdc") + b"\xc0"


def unslip(body: bytes) -> bytes | None:
    """The bytes of one frame (END removed) unescaped; None for a bad escape."""
    out, esc = bytearray(), False
    for b in body:
        if esc:
            if b == ESC_END:
                out.append(END)
            elif b == ESC_ESC:
                out.append(ESC)
            else:
                return None
            esc = False
        elif b == ESC:
            esc = True
        else:
            out.append(b)
    return None if esc else bytes(out)


def _with_crc(content: bytes) -> bytes:
    c = crc16(content)
    return content + bytes((c >> 8, c & 0xFF))


def encode_frame(seq: int, flags: int, ops: Sequence[tuple]) -> bytes:
    """The unescaped request: ``ops`` are ``("r", offset, words)`` or ``("w", offset, [values], strobe)``."""
    out = bytearray((seq & 0xFF, flags & 0xFF))
    for op in ops:
        if op[0] == "r":
            _, offset, n = op
            out += bytes((OP_READ, n - 1, offset & 0xFF, offset >> 8))
        else:
            _, offset, values, strobe = op
            out += bytes((OP_WRITE | strobe, len(values) - 1, offset & 0xFF, offset >> 8))
            for v in values:
                out += int(v).to_bytes(4, "little")
    return _with_crc(bytes(out))


def decode_answer(frame: bytes) -> tuple[int, list[int], str, int] | None:
    """(seq, read words, status name, done) of an unescaped answer; None if it is malformed or its CRC fails."""
    if len(frame) < 6 or (len(frame) - 6) % 4 or crc16(frame) != 0:
        return None
    n = (len(frame) - 6) // 4
    words = [int.from_bytes(frame[1 + 4 * k : 5 + 4 * k], "little") for k in range(n)]
    tail = frame[1 + 4 * n :]
    status = STATUS.get(tail[0], f"0x{tail[0]:02X}")
    return frame[0], words, status, tail[1] | tail[2] << 8


def answer_bytes(seq: int, words: Sequence[int], status: str, done: int) -> bytes:
    """The unescaped answer the bridge sends (what :func:`decode_answer` reads)."""
    out = bytearray((seq & 0xFF,))
    for w in words:
        out += int(w).to_bytes(4, "little")
    out += bytes((STATUS_CODES[status], done & 0xFF, (done >> 8) & 0xFF))
    return _with_crc(bytes(out))


class LinkError(DriverError):
    """The serial link failed: no answer, a corrupted answer, or a frame the bridge could not take."""


def open_serial(port: str, baud: int = DEFAULT_BAUD, **options: Any) -> Any:
    """A pyserial port for the board (8N1, no flow control), with a clear error if it cannot be opened."""
    try:
        import serial  # pyserial
    except ImportError:
        raise DriverError("pyserial is needed for the UART link (pip install pyserial)", field="--port",
                          value=port) from None
    try:
        return serial.Serial(port, baudrate=baud, bytesize=8, parity="N", stopbits=1, timeout=0.05,
                             xonxoff=False, rtscts=False, dsrdtr=False, **options)
    except (serial.SerialException, ValueError, OSError) as err:
        raise DriverError(f"cannot open the serial port: {err}", field="--port", value=port,
                          expected="the board's serial device (e.g. /dev/ttyUSB0) and a baud it supports") from None


class UartBus(BatchBus):
    """The driver's blocking :class:`~vpld_hw.driver.bus.Bus` over a serial port: batches of ops -> frames.

    ``port``: anything with pyserial's ``write(bytes)``, ``read(n)`` (returning what arrived
    within its timeout) and ``in_waiting`` -- a :class:`serial.Serial` on the board's FTDI
    port, a pty into the co-simulation, or :class:`vpld_hw.driver.fake.FakeSerialPort`.
    ``limits``: the bridge's buffers (``regmap.json`` "uart"); ``baud`` sets the default
    answer timeout (``timeout``: seconds without a byte before the link is declared dead).

    Runs of reads of consecutive words, and of writes of consecutive words with one strobe,
    go as bursts; the ops are packed into frames of at most ``max_frame`` bytes, and at most
    ``frame_queue // 2`` frames / ``ring_bytes`` bytes are unanswered at a time. Counts as every
    Bus (``reads``, ``writes``, ``waited_clocks``), plus ``frames``, ``bytes_out`` and
    ``bytes_in`` (on the wire, escapes and ENDs included) for the timing model.
    """

    def __init__(self, port: Any, *, baud: int = DEFAULT_BAUD, limits: dict | None = None,
                 timeout: float | None = None, name: str | None = None) -> None:
        super().__init__()
        self.port, self.baud = port, baud
        lim = {**LIMITS, **(limits or {})}
        self.max_frame, self.ring_bytes = int(lim["max_frame"]), int(lim["ring_bytes"])
        self.window_frames = max(1, int(lim["frame_queue"]) // 2)
        self.max_words = min(MAX_WORDS, (self.max_frame - 8) // 4)
        # the longest a byte can take to come back: a full ring's worth of traffic at the baud
        self.timeout = timeout if timeout is not None else 1.0 + 4 * self.ring_bytes * BITS_PER_BYTE / baud
        self.name = name or getattr(port, "port", None) or repr(port)
        self.seq = 0
        self._rx = bytearray()
        self._dirty = False
        self.port.write(bytes((END,)))  # flush whatever noise the bridge has half-received

    def _init_counts(self) -> None:
        super()._init_counts()
        self.frames = self.bytes_out = self.bytes_in = 0

    def counts(self) -> dict[str, int]:
        return {**super().counts(), "frames": self.frames, "bytes_out": self.bytes_out, "bytes_in": self.bytes_in}

    def resync(self, quiet: float = 0.2) -> None:
        """Drop whatever the line still brings until it has been quiet for ``quiet`` s (after a link error)."""
        self.port.write(bytes((END,)))
        deadline = time.monotonic() + max(quiet, self.timeout)
        last = time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - last < quiet:
            if self.port.read(4096):
                last = time.monotonic()
        self._rx.clear()
        self._dirty = False

    def close(self) -> None:
        close = getattr(self.port, "close", None)
        if close is not None:
            close()

    # ------------------------------------------------------------------ ops -> frames
    def _wire_ops(self, batch: Sequence[Any]) -> tuple[list[list], int | None]:
        """Bursts [kind, offset, [batch indices], strobe, [values]] of the valid prefix of ``batch``,
        and the index of the first op that cannot go on the link (or None)."""
        ops: list[list] = []
        last = None
        for i, op in enumerate(batch):
            t = type(op)
            if t is Wait:
                if not isinstance(op.clocks, int) or op.clocks < 0:
                    return ops, i
                continue
            if t is Read:
                off = op.offset
                if not isinstance(off, int) or isinstance(off, bool) or off < 0 or off > 0xFFFF:
                    return ops, i
                if last is not None and last[0] == "r" and off == last[1] + 4 * len(last[2]) \
                        and len(last[2]) < self.max_words:
                    last[2].append(i)
                else:
                    last = ["r", off, [i], 0, None]
                    ops.append(last)
            elif t is Write:
                try:
                    check_write(op.offset, op.value, op.strobe)
                except DriverError:
                    return ops, i
                off = op.offset
                if off > 0xFFFF:
                    return ops, i
                if last is not None and last[0] == "w" and last[3] == op.strobe \
                        and off == last[1] + 4 * len(last[2]) and len(last[2]) < self.max_words:
                    last[2].append(i)
                    last[4].append(op.value)
                else:
                    last = ["w", off, [i], op.strobe, [op.value]]
                    ops.append(last)
            else:
                return ops, i
        return ops, None

    def _frames(self, ops: list[list]) -> list[dict]:
        """Pack bursts into frames of at most ``max_frame`` unescaped bytes."""
        frames, cur, size = [], [], 4  # seq, flags, CRC
        for op in ops:
            n = 4 + (4 * len(op[2]) if op[0] == "w" else 0)
            if cur and size + n > self.max_frame:
                frames.append(cur)
                cur, size = [], 4
            cur.append(op)
            size += n
        if cur:
            frames.append(cur)
        return [{"ops": f} for f in frames]

    # ------------------------------------------------------------------ the link
    def _send(self, frame: dict, first: bool) -> None:
        seq = self.seq
        self.seq = (self.seq + 1) & 0xFF
        wire = [("r", o[1], len(o[2])) if o[0] == "r" else ("w", o[1], o[4], o[3]) for o in frame["ops"]]
        raw = encode_frame(seq, FLAG_START if first else 0, wire)
        data = slip(raw)
        frame.update(seq=seq, size=len(raw), reads=sum(len(o[2]) for o in frame["ops"] if o[0] == "r"),
                     words=sum(len(o[2]) for o in frame["ops"]))
        self.port.write(data)
        self.frames += 1
        self.bytes_out += len(data)

    def _answer(self) -> bytes:
        """The next answer frame (unescaped), or LinkError after ``timeout`` s without a byte."""
        deadline = time.monotonic() + self.timeout
        while True:
            k = self._rx.find(END)
            while k == 0:  # empty frames (a leading END) are separators
                del self._rx[0]
                k = self._rx.find(END)
            if k > 0:
                body = bytes(self._rx[:k])
                del self._rx[: k + 1]
                frame = unslip(body)
                if frame is None:
                    raise LinkError("an answer from the board had a bad SLIP escape (line noise, wrong baud?)",
                                    source=self.name, field="answer", value=body[:16].hex())
                return frame
            waiting = getattr(self.port, "in_waiting", 0) or 1
            chunk = self.port.read(min(max(waiting, 1), 4096))
            if chunk:
                self.bytes_in += len(chunk)
                self._rx += chunk
                deadline = time.monotonic() + self.timeout
            elif time.monotonic() > deadline:
                raise LinkError(f"no answer from the board within {self.timeout:.1f} s (is the bitstream loaded, "
                                f"the port the board's and the baud {self.baud} the bitstream's?)",
                                source=self.name, field="answer", expected="an answer to every frame")

    def _receive(self, frame: dict) -> tuple[list[int], str, int]:
        raw = self._answer()
        got = decode_answer(raw)
        if got is None:
            raise LinkError("an answer from the board failed its CRC or length check (line noise, wrong baud?)",
                            source=self.name, field=f"answer to frame {frame['seq']}", value=raw[:16].hex())
        seq, words, status, done = got
        if seq != frame["seq"]:
            raise LinkError("the board answered another frame (a lost or extra answer: line noise, or another "
                            "program on the port?)", source=self.name, field="answer.seq", value=seq,
                            expected=str(frame["seq"]))
        if status == "okay" and (done != frame["words"] or len(words) != frame["reads"]):
            raise LinkError("the board's answer does not match its frame", source=self.name,
                            field=f"answer to frame {seq}", value=f"{done} accesses, {len(words)} words",
                            expected=f"{frame['words']} accesses, {frame['reads']} words")
        return words, status, done

    # ------------------------------------------------------------------ Bus
    def execute(self, batch: Iterable[Any]) -> list[int | None]:
        batch = batch if isinstance(batch, list) else list(batch)
        out: list[int | None] = [None] * len(batch)
        ops, bad = self._wire_ops(batch)
        frames = self._frames(ops)
        sent = answered = 0
        in_flight = 0  # unescaped bytes
        failure = None
        if self._dirty:  # a link error left answers on the way: let them arrive and drop them
            self.resync()
        while answered < sent or (failure is None and sent < len(frames)):
            while failure is None and sent < len(frames) and sent - answered < self.window_frames and (
                    sent == answered or in_flight + self._size(frames[sent]) <= self.ring_bytes):
                in_flight += self._size(frames[sent])
                self._send(frames[sent], sent == 0)
                sent += 1
            f = frames[answered]
            self._dirty = True
            words, status, done = self._receive(f)
            self._dirty = answered + 1 < sent
            in_flight -= f["size"]
            answered += 1
            if failure is not None:
                if status != "aborted":
                    raise LinkError("the board executed a frame after a failed one", source=self.name,
                                    field=f"answer to frame {f['seq']}", value=status, expected="aborted")
                continue
            self._deliver(f, words, done, out)
            if status != "okay":
                failure = (f, status, done)
        if failure is not None:
            self._fail(batch, *failure)
        # every op of the valid prefix ran
        end = len(batch) if bad is None else bad
        self._count(batch, end)
        if bad is not None:
            self._refuse(batch, bad)
        return out

    def _size(self, frame: dict) -> int:
        return 4 + sum(4 + (4 * len(o[2]) if o[0] == "w" else 0) for o in frame["ops"])

    @staticmethod
    def _deliver(frame: dict, words: list[int], done: int, out: list) -> None:
        k = 0
        n = 0
        for op in frame["ops"]:
            for i in op[2]:
                if n >= done:
                    return
                if op[0] == "r":
                    out[i] = words[k]
                    k += 1
                n += 1

    def _count(self, batch: Sequence[Any], end: int) -> None:
        for op in batch[:end]:
            t = type(op)
            if t is Read:
                self.reads += 1
            elif t is Write:
                self.writes += 1
            elif t is Wait:
                self.waited_clocks += op.clocks

    def _fail(self, batch: Sequence[Any], frame: dict, status: str, done: int) -> None:
        indices = [i for op in frame["ops"] for i in op[2]]
        if status in ("okay", "slverr", "decerr") and done < len(indices):
            i = indices[done]
            self._count(batch, i + 1)
            op = batch[i]
            raise BusError(op.offset, status, "read" if type(op) is Read else "write")
        self._count(batch, indices[0])
        raise LinkError(f"the board refused a frame: {status} (the link corrupted it: line noise, or a wrong baud)",
                        source=self.name, field=f"frame {frame['seq']}", value=status, expected="okay")

    def _refuse(self, batch: Sequence[Any], i: int) -> None:
        """An op the link cannot carry: refused as the slave would answer it, or as a bad op."""
        op = batch[i]
        t = type(op)
        if t is Write:
            check_write(op.offset, op.value, op.strobe)  # raises for a bad value or strobe
        if t in (Read, Write) and isinstance(op.offset, int) and not isinstance(op.offset, bool) and op.offset >= 0:
            self._count(batch[i:], 1)
            # past the 16-bit offsets of the link: beyond any component's span
            raise BusError(op.offset, "slverr" if op.offset % 4 else "decerr", "read" if t is Read else "write")
        if t is Wait:
            raise DriverError(field="clocks", value=op.clocks, expected="a non-negative integer")
        if t is Read:
            raise DriverError(field="offset", value=op.offset, expected="a non-negative integer byte offset")
        raise DriverError(field=f"batch[{i}]", value=op, expected="a Read, Write or Wait op")
