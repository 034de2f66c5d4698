"""The UART bridge: frames of register accesses (protocol ``vpld-hw/uart/1``) to the register file.

The other end of :class:`vpld_hw.driver.uart.UartBus`; the protocol (frame layout, statuses,
the abort state) is described there, the line-level rules in
:class:`vpld_hw.driver.fake.FakeUartBridge`, the software model this bridge is co-simulated
against byte for byte. Parts:

* :class:`UartRx` / :class:`UartTx` -- 8N1 at ``clocks_per_bit`` fabric clocks per bit (the
  receiver samples the middle of each bit after a two-flip-flop synchroniser; a stop bit of 0
  is a framing error, and the receiver waits for the line to go high again);
* the **receiver** undoes the SLIP escapes, stores each frame's bytes in a ring buffer
  (``ring_bytes``, one block RAM), updates the CRC and walks the frame's structure as the
  bytes arrive (two bytes behind, so the CRC is not taken for an op); at END it queues the
  frame's length and status (okay or a frame error) for the executor;
* the **executor** answers the queued frames in order: a bad one with its status, a good one
  by making its word accesses on the register file's access port (reads held while a
  pipelined core settles, as the AXI slave holds them), streaming the read data back as it
  goes and stopping at the first access that is not okay; the abort state is its own;
* the **escaper** sends the answer bytes with SLIP escapes and END.

Every frame that ends with END is answered (the host keeps at most ``frame_queue`` // 2 frames
and ``ring_bytes`` bytes unanswered, so neither buffer overflows; a ring overrun would mark
the frame ``link_error``). ``busy`` is high while the bridge has work (a queued frame, an
answer being made or sent); ``error`` is high once any answer since reset was not okay (a frame
error, or an slverr / decerr access; ``aborted`` answers do not count).
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal
from amaranth.lib import fifo, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from ..driver.uart import END, ESC, ESC_END, ESC_ESC, FLAG_START, OP_READ, OP_WRITE, STATUS_CODES
from .bus import access_port
from .regmap import RESPONSES, RegMap

__all__ = ["UartBridge", "UartRx", "UartTx", "crc16_next"]

_OKAY, _SLVERR, _DECERR = RESPONSES["okay"], RESPONSES["slverr"], RESPONSES["decerr"]
ST = STATUS_CODES


def _crc16_terms() -> list[tuple[list[int], list[int]]]:
    """For each bit of the CRC after one byte: the CRC bits and byte bits it is the XOR of.

    The CRC step is linear over GF(2): push one-hot bit masks through the bitwise
    definition (MSB first) and read off which inputs each output bit depends on."""
    # state as a list of 16 (crc_mask, byte_mask) pairs
    c = [(1 << i, 0) for i in range(16)]
    for i in range(8):
        fb = (c[15][0], c[15][1] ^ (1 << (7 - i)))
        shifted = [(0, 0)] + c[:15]
        c = [(s[0] ^ fb[0], s[1] ^ fb[1]) if (0x1021 >> k) & 1 else s for k, s in enumerate(shifted)]
    return [([k for k in range(16) if cm >> k & 1], [k for k in range(8) if bm >> k & 1]) for cm, bm in c]


_CRC16_TERMS = _crc16_terms()


def crc16_next(crc, byte):
    """CRC-16/IBM-3740 of ``crc`` after one more ``byte`` (MSB first), as flat XOR logic.

    (Written as the bit-serial loop of Muxes the expression would share subterms, which
    Amaranth's back end expands: megabytes of Verilog; the linear form is 16 XOR trees.)"""
    bits = []
    for cs, bs in _CRC16_TERMS:
        terms = [crc[k] for k in cs] + [byte[k] for k in bs]
        v = terms[0]
        for t in terms[1:]:
            v = v ^ t
        bits.append(v)
    return Cat(*bits)


class UartRx(wiring.Component):
    """8N1 receiver: ``valid`` (one clock) with ``data``, or ``ferr`` for a byte whose stop bit was 0."""

    def __init__(self, clocks_per_bit: int):
        self.cpb = clocks_per_bit
        super().__init__({"rx": In(1, init=1), "data": Out(8), "valid": Out(1), "ferr": Out(1)})

    def elaborate(self, platform):
        m = Module()
        cpb = self.cpb
        s1 = Signal(init=1, name="rx_meta")
        s2 = Signal(init=1, name="rx_sync")
        m.d.sync += [s1.eq(self.rx), s2.eq(s1)]
        count = Signal(range(cpb), name="rx_count")
        bit = Signal(range(8), name="rx_bit")
        shift = Signal(8, name="rx_shift")
        m.d.sync += [self.valid.eq(0), self.ferr.eq(0)]
        m.d.comb += self.data.eq(shift)
        with m.FSM(name="uart_rx"):
            with m.State("IDLE"):
                with m.If(~s2):
                    m.d.sync += count.eq(cpb // 2 - 1)
                    m.next = "START"
            with m.State("START"):
                with m.If(count == 0):
                    with m.If(~s2):
                        m.d.sync += [count.eq(cpb - 1), bit.eq(0)]
                        m.next = "DATA"
                    with m.Else():  # a glitch, not a start bit
                        m.next = "IDLE"
                with m.Else():
                    m.d.sync += count.eq(count - 1)
            with m.State("DATA"):
                with m.If(count == 0):
                    m.d.sync += [shift.eq(Cat(shift[1:], s2)), count.eq(cpb - 1), bit.eq(bit + 1)]
                    with m.If(bit == 7):
                        m.next = "STOP"
                with m.Else():
                    m.d.sync += count.eq(count - 1)
            with m.State("STOP"):
                with m.If(count == 0):
                    with m.If(s2):
                        m.d.sync += self.valid.eq(1)
                        m.next = "IDLE"
                    with m.Else():
                        m.d.sync += self.ferr.eq(1)
                        m.next = "BREAK"
                with m.Else():
                    m.d.sync += count.eq(count - 1)
            with m.State("BREAK"):  # after a framing error: wait for the line to go idle (high)
                with m.If(s2):
                    m.next = "IDLE"
        return m


class UartTx(wiring.Component):
    """8N1 transmitter: takes ``data`` when ``valid`` and ``ready``; ``tx`` is registered."""

    def __init__(self, clocks_per_bit: int):
        self.cpb = clocks_per_bit
        super().__init__({"data": In(8), "valid": In(1), "ready": Out(1), "tx": Out(1, init=1), "active": Out(1)})

    def elaborate(self, platform):
        m = Module()
        cpb = self.cpb
        busy = Signal(name="tx_busy")
        shift = Signal(10, init=0x3FF, name="tx_shift")
        count = Signal(range(cpb), name="tx_count")
        left = Signal(range(10), name="tx_left")
        m.d.comb += [self.ready.eq(~busy), self.active.eq(busy)]
        m.d.sync += self.tx.eq(~busy | shift[0])
        with m.If(~busy):
            with m.If(self.valid):
                m.d.sync += [shift.eq(Cat(Const(0, 1), self.data, Const(1, 1))), busy.eq(1),
                             count.eq(cpb - 1), left.eq(9)]
        with m.Elif(count == 0):
            with m.If(left == 0):
                m.d.sync += busy.eq(0)
            with m.Else():
                m.d.sync += [shift.eq(Cat(shift[1:], Const(1, 1))), left.eq(left - 1), count.eq(cpb - 1)]
        with m.Else():
            m.d.sync += count.eq(count - 1)
        return m


class UartBridge(wiring.Component):
    """UART pins to the register file's access port (the master side, as the AXI slave has it)."""

    def __init__(self, regmap: RegMap):
        if regmap.uart is None:
            raise ValueError("a uart register map is needed")
        self.regmap = regmap
        self.link = regmap.uart
        super().__init__({
            "uart_rx": In(1, init=1),
            "uart_tx": Out(1, init=1),
            "busy": Out(1),
            "error": Out(1),
            **access_port(regmap.addr_bits),
        })

    def elaborate(self, platform):
        m = Module()
        link = self.link
        cpb = int(link["clocks_per_bit"])
        ring_bytes, max_frame, queue = int(link["ring_bytes"]), int(link["max_frame"]), int(link["frame_queue"])
        assert ring_bytes & (ring_bytes - 1) == 0 and max_frame <= ring_bytes
        abits = ring_bytes.bit_length() - 1
        pbits = abits + 1  # pointers carry one more bit: full and empty differ
        lbits = max_frame.bit_length()  # a frame's length, 0..max_frame

        rx = m.submodules.rx = UartRx(cpb)
        tx = m.submodules.tx = UartTx(cpb)
        m.d.comb += [rx.rx.eq(self.uart_rx), self.uart_tx.eq(tx.tx)]
        ring = m.submodules.ring = Memory(shape=8, depth=ring_bytes, init=[])
        wp = ring.write_port()
        rp = ring.read_port(transparent_for=())
        desc = m.submodules.desc = fifo.SyncFIFOBuffered(width=lbits + 8, depth=queue)
        txq = m.submodules.txq = fifo.SyncFIFOBuffered(width=9, depth=16)  # byte, raw (END, unescaped)

        rfree = Signal(pbits, name="ring_free")  # executor: first byte still in use
        error_seen = Signal(name="error_seen")
        m.d.comb += self.error.eq(error_seen)

        # ------------------------------------------------------------------ receiver
        wbase = Signal(pbits, name="rx_base")  # where the current frame starts
        stored = Signal(lbits, name="rx_stored")
        received = Signal(lbits + 1, name="rx_received")  # saturates above max_frame
        esc = Signal(name="rx_esc")
        link_err = Signal(name="rx_link_err")
        too_long = Signal(name="rx_too_long")
        crc = Signal(16, init=0xFFFF, name="rx_crc")
        d1 = Signal(8, name="rx_d1")
        d2 = Signal(8, name="rx_d2")
        pstate = Signal(range(7), name="rx_pstate")  # 0 seq, 1 flags, 2 op, 3 count, 4 alo, 5 ahi, 6 data
        pwrite = Signal(name="rx_pwrite")
        pcount = Signal(8, name="rx_pcount")
        dleft = Signal(lbits + 1, name="rx_dleft")
        bad_op = Signal(name="rx_bad_op")
        P_SEQ, P_FLAGS, P_OP, P_COUNT, P_ALO, P_AHI, P_DATA = range(7)

        wptr = Signal(pbits, name="rx_wptr")
        fill = Signal(pbits, name="rx_fill")
        m.d.comb += [wptr.eq(wbase + stored), fill.eq(wptr - rfree)]
        full = fill[abits]  # fill == ring_bytes

        byte = rx.data
        is_end = byte == END
        value = Signal(8, name="rx_value")
        m.d.comb += value.eq(Mux(byte == ESC_END, END, Mux(byte == ESC_ESC, ESC, byte)))
        m.d.comb += [wp.addr.eq(wptr[:abits]), wp.data.eq(Mux(esc, value, byte))]

        def parse(p):
            stmts = []
            with m.Switch(pstate):
                with m.Case(P_SEQ):
                    m.d.sync += pstate.eq(P_FLAGS)
                with m.Case(P_FLAGS):
                    m.d.sync += pstate.eq(P_OP)
                with m.Case(P_OP):
                    m.d.sync += [pwrite.eq(p[4:8] == OP_WRITE >> 4), pstate.eq(P_COUNT)]
                    with m.If((p != OP_READ) & (p[4:8] != OP_WRITE >> 4)):
                        m.d.sync += bad_op.eq(1)
                with m.Case(P_COUNT):
                    m.d.sync += [pcount.eq(p), pstate.eq(P_ALO)]
                with m.Case(P_ALO):
                    m.d.sync += pstate.eq(P_AHI)
                with m.Case(P_AHI):
                    with m.If(pwrite):
                        m.d.sync += [dleft.eq(Cat(Const(0, 2), pcount) + 3), pstate.eq(P_DATA)]
                    with m.Else():
                        m.d.sync += pstate.eq(P_OP)
                with m.Case(P_DATA):
                    with m.If(dleft == 0):
                        m.d.sync += pstate.eq(P_OP)
                    with m.Else():
                        m.d.sync += dleft.eq(dleft - 1)
            return stmts

        def frame_reset():
            m.d.sync += [stored.eq(0), received.eq(0), esc.eq(0), link_err.eq(0), too_long.eq(0), crc.eq(0xFFFF),
                         pstate.eq(P_SEQ), bad_op.eq(0), pwrite.eq(0)]

        status = Signal(8, name="rx_status")
        with m.If(link_err | esc):  # an ESC just before END is a bad escape too
            m.d.comb += status.eq(ST["link_error"])
        with m.Elif(too_long | (stored < 4)):
            m.d.comb += status.eq(ST["bad_length"])
        with m.Elif(crc != 0):
            m.d.comb += status.eq(ST["bad_crc"])
        with m.Elif(bad_op):
            m.d.comb += status.eq(ST["bad_op"])
        with m.Elif(pstate != P_OP):
            m.d.comb += status.eq(ST["bad_length"])
        with m.Else():
            m.d.comb += status.eq(ST["okay"])
        m.d.comb += desc.w_data.eq(Cat(stored, status))

        with m.If(rx.ferr):
            m.d.sync += link_err.eq(1)
        with m.Elif(rx.valid):
            with m.If(is_end):
                with m.If(received != 0):
                    m.d.comb += desc.w_en.eq(1)  # a full queue loses the frame (the host's window prevents it)
                    m.d.sync += wbase.eq(wptr)
                    with m.If(status != ST["okay"]):
                        m.d.sync += error_seen.eq(1)
                frame_reset()
            with m.Elif((byte == ESC) & ~esc):
                m.d.sync += esc.eq(1)
            with m.Else():
                v = Mux(esc, value, byte)
                m.d.sync += esc.eq(0)
                with m.If(esc & (byte != ESC_END) & (byte != ESC_ESC)):
                    m.d.sync += link_err.eq(1)
                with m.If(received <= max_frame):
                    m.d.sync += received.eq(received + 1)
                with m.If(stored == max_frame):
                    m.d.sync += too_long.eq(1)
                with m.Elif(full):
                    m.d.sync += link_err.eq(1)  # ring overrun
                with m.Else():
                    m.d.comb += wp.en.eq(1)
                    m.d.sync += stored.eq(stored + 1)
                m.d.sync += [crc.eq(crc16_next(crc, v)), d1.eq(v), d2.eq(d1)]
                with m.If(received >= 2):
                    parse(d2)

        # ------------------------------------------------------------------ executor
        span = self.regmap.span
        base = Signal(pbits, name="ex_base")
        rptr = Signal(pbits, name="ex_ptr")
        ops_end = Signal(pbits, name="ex_ops_end")
        flen = Signal(lbits, name="ex_len")
        fstatus = Signal(8, name="ex_status")
        seq = Signal(8, name="ex_seq")
        abort = Signal(name="ex_abort")
        ecrc = Signal(16, name="ex_crc")
        done = Signal(16, name="ex_done")
        op = Signal(8, name="ex_op")
        count = Signal(9, name="ex_count")  # words left in the op
        addr = Signal(18, name="ex_addr")
        wdata = Signal(32, name="ex_wdata")
        rdata = Signal(32, name="ex_rdata")
        nbyte = Signal(2, name="ex_nbyte")
        m.d.comb += [rp.addr.eq(rptr[:abits]), desc.r_en.eq(0)]

        unaligned = addr[:2] != 0
        beyond = addr >= span
        resp = Mux(unaligned, _SLVERR, Mux(beyond, _DECERR, self.reg_resp))
        m.d.comb += [self.reg_addr.eq(addr[: self.regmap.addr_bits]), self.reg_wdata.eq(wdata),
                     self.reg_wstrb.eq(op[:4])]

        def emit(b, nxt, *, raw=False, crc_it=True):
            m.d.comb += [txq.w_data.eq(Cat(b, Const(int(raw), 1))), txq.w_en.eq(1)]
            with m.If(txq.w_rdy):
                if crc_it:
                    m.d.sync += ecrc.eq(crc16_next(ecrc, b))
                m.next = nxt

        executing = Signal(name="ex_active")
        with m.FSM(name="uart_exec") as fsm:
            with m.State("IDLE"):
                with m.If(desc.r_rdy):
                    m.d.comb += desc.r_en.eq(1)
                    m.d.sync += [flen.eq(desc.r_data[:lbits]), fstatus.eq(desc.r_data[lbits:]), base.eq(rfree),
                                 rptr.eq(rfree), ecrc.eq(0xFFFF), done.eq(0)]
                    m.next = "SEQ"
            with m.State("SEQ"):  # rp.addr = base: the data comes the next clock
                m.d.sync += rptr.eq(rptr + 1)
                m.next = "SEQ_GOT"
            with m.State("SEQ_GOT"):
                m.d.sync += [seq.eq(rp.data), ops_end.eq(base + flen - 2)]
                with m.If(fstatus != ST["okay"]):
                    m.d.sync += abort.eq(1)
                    m.next = "EMIT_SEQ"
                with m.Else():
                    m.next = "FLAGS"
            with m.State("FLAGS"):
                m.d.sync += rptr.eq(rptr + 1)
                m.next = "FLAGS_GOT"
            with m.State("FLAGS_GOT"):
                with m.If(rp.data[0] == FLAG_START):
                    m.d.sync += abort.eq(0)
                with m.Elif(abort):
                    m.d.sync += fstatus.eq(ST["aborted"])
                m.next = "EMIT_SEQ"
            with m.State("EMIT_SEQ"):
                emit(seq, "NEXT_OP")
            with m.State("NEXT_OP"):
                with m.If(fstatus != ST["okay"]):
                    m.next = "T_STATUS"
                with m.Elif(rptr == ops_end):
                    m.next = "T_STATUS"
                with m.Else():
                    m.d.sync += rptr.eq(rptr + 1)
                    m.next = "OP_GOT"
            with m.State("OP_GOT"):
                m.d.sync += [op.eq(rp.data), rptr.eq(rptr + 1)]
                m.next = "COUNT_GOT"
            with m.State("COUNT_GOT"):
                m.d.sync += [count.eq(rp.data + 1), rptr.eq(rptr + 1)]
                m.next = "ALO_GOT"
            with m.State("ALO_GOT"):
                m.d.sync += [addr[:8].eq(rp.data), addr[8:].eq(0), rptr.eq(rptr + 1)]
                m.next = "AHI_GOT"
            with m.State("AHI_GOT"):
                m.d.sync += addr[8:16].eq(rp.data)
                m.next = "WORD"
            with m.State("WORD"):
                with m.If(count == 0):
                    m.next = "NEXT_OP"
                with m.Elif(op[4:8] == OP_WRITE >> 4):
                    m.d.sync += [rptr.eq(rptr + 1), nbyte.eq(0)]
                    m.next = "WDATA"
                with m.Else():
                    m.next = "READ"
            with m.State("WDATA"):  # the data of rptr - 1 is on rp.data
                m.d.sync += [wdata.eq(Cat(wdata[8:], rp.data)), nbyte.eq(nbyte + 1)]
                with m.If(nbyte == 3):
                    m.next = "WRITE"
                with m.Else():
                    m.d.sync += rptr.eq(rptr + 1)
            with m.State("WRITE"):
                m.d.comb += [self.reg_we.eq(1), self.reg_stb.eq(~unaligned & ~beyond)]
                with m.If(resp == _OKAY):
                    m.d.sync += [done.eq(done + 1), count.eq(count - 1), addr.eq(addr + 4)]
                    m.next = "WORD"
                with m.Else():
                    m.d.sync += fstatus.eq(resp)
                    m.next = "T_STATUS"
            with m.State("READ"):  # held while a pipelined core settles
                with m.If(~self.reg_settling | unaligned | beyond):
                    with m.If(resp == _OKAY):
                        m.d.sync += [rdata.eq(self.reg_rdata), done.eq(done + 1), count.eq(count - 1),
                                     addr.eq(addr + 4), nbyte.eq(0)]
                        m.next = "RDATA"
                    with m.Else():
                        m.d.sync += fstatus.eq(resp)
                        m.next = "T_STATUS"
            with m.State("RDATA"):
                m.d.comb += [txq.w_data.eq(Cat(rdata[:8], Const(0, 1))), txq.w_en.eq(1)]
                with m.If(txq.w_rdy):
                    m.d.sync += [ecrc.eq(crc16_next(ecrc, rdata[:8])), rdata.eq(rdata >> 8), nbyte.eq(nbyte + 1)]
                    with m.If(nbyte == 3):
                        m.next = "WORD"
            with m.State("T_STATUS"):
                emit(fstatus, "T_DONE_LO")
            with m.State("T_DONE_LO"):
                emit(done[:8], "T_DONE_HI")
            with m.State("T_DONE_HI"):
                emit(done[8:], "T_CRC_HI")
            with m.State("T_CRC_HI"):
                emit(ecrc[8:], "T_CRC_LO", crc_it=False)
            with m.State("T_CRC_LO"):
                emit(ecrc[:8], "T_END", crc_it=False)
            with m.State("T_END"):
                emit(Const(END, 8), "FREE", raw=True, crc_it=False)
            with m.State("FREE"):
                with m.If(fstatus != ST["okay"]):
                    m.d.sync += abort.eq(1)
                    with m.If(fstatus != ST["aborted"]):
                        m.d.sync += error_seen.eq(1)
                m.d.sync += rfree.eq(base + flen)
                m.next = "IDLE"
            m.d.comb += executing.eq(~fsm.ongoing("IDLE"))

        # ------------------------------------------------------------------ escaper
        second = Signal(8, name="esc_second")
        with m.FSM(name="uart_escape"):
            with m.State("TAKE"):
                b, raw = txq.r_data[:8], txq.r_data[8]
                special = ~raw & ((b == END) | (b == ESC))
                m.d.comb += [tx.data.eq(Mux(special, ESC, b)), tx.valid.eq(txq.r_rdy)]
                with m.If(txq.r_rdy & tx.ready):
                    m.d.comb += txq.r_en.eq(1)
                    with m.If(special):
                        m.d.sync += second.eq(Mux(b == END, ESC_END, ESC_ESC))
                        m.next = "SECOND"
            with m.State("SECOND"):
                m.d.comb += [tx.data.eq(second), tx.valid.eq(1)]
                with m.If(tx.ready):
                    m.next = "TAKE"

        m.d.comb += self.busy.eq(desc.r_rdy | executing | txq.r_rdy | tx.active)
        return m
