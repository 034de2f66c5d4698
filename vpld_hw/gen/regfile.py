"""The register block every bus adapter wraps: the :mod:`vpld_hw.gen.regmap`
layout in hardware, behind one simple access port.

Access port (one access per clock, no handshake): present ``addr`` (byte
address), ``we``, ``wdata``, ``wstrb`` with ``stb`` high; ``rdata`` and
``resp`` answer combinationally for the presented address, a write takes effect
at the clock edge. Reads have no side effects, so an adapter may look at
``rdata``/``resp`` of a write to learn its response. The response rules are the
regmap's: unaligned -> SLVERR, unmapped -> DECERR (reads 0), write to a
read-only register -> SLVERR (no effect), read of CONTROL -> 0, OKAY. With
``[hardware] read_stages = 1`` (2) ``rdata`` answers one (two) clock(s) after the address, and
``settling`` says when (:meth:`RegisterFile._staged_read`).

Double buffering: CBS words land in the shadow; writing CONTROL bit 0 copies
the whole shadow into the live CBS in one clock, so the core never sees half
a configuration.

A large CBS (more than :data:`MIRROR_WORDS` words) is read back from a *mirror*:
a LUT RAM (ECP5 DPR16X4, Cyclone V MLAB) written by every CBS write exactly as
the shadow is, read combinationally like every register, with one bit per byte
lane written since reset (a reset clears the shadow, not a RAM: an unwritten
lane reads 0, as the shadow's does). So the read multiplexer takes one RAM word
instead of every shadow bit: charrec's 3,770 shadow bits funnelled into the 32
read-data bits did not route on the ECP5 proxy. What a read returns is the same.

With ``[hardware] write_stages = 1`` every write is registered (address, data, strobes) before it
reaches the flip-flops, so it takes effect one clock after it was presented, and ``settling``
stays high for that clock (a read then would see the old value). The commit is decoded from the
presented write into one registered copy per :data:`COMMIT_FANOUT` live-CBS bits, each loading its
share: on charrec-f-52-78 the commit's fan-out to 3,770 live bits and the CBS write decode ran
straight from the AXI write valid and were what missed 50 MHz at seeds 2 and 3 (:file:`docs/ehw.md`).
The core sees the new inputs or live CBS one clock later and is started then, so LATENCY (counted
from there) and every value are unchanged.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Const, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from .regmap import RESPONSES, RegMap


READ_GROUP_WORDS = 16  # a staged read (read_stages = 1) registers one word of every 16 before choosing among them
COMMIT_FANOUT = 256  # with write_stages: live-CBS bits each registered copy of the commit loads


def commit_shares(cbs_bits: int) -> list[slice]:
    """With write_stages: the live-CBS bits each copy of the commit loads, :data:`COMMIT_FANOUT` at a time
    (the register file's registered commit and PIO's edge detector alike)."""
    return [slice(lo, min(lo + COMMIT_FANOUT, cbs_bits)) for lo in range(0, cbs_bits, COMMIT_FANOUT)]
MIRROR_WORDS = 64  # above this many CBS words (2,048 bits) the CBS is read back from a mirror (see the module)


def mirrored(regmap: RegMap) -> bool:
    """Whether this register file reads its CBS back from a LUT-RAM mirror (see the module): as
    ``[hardware] cbs_mirror`` says, else above :data:`MIRROR_WORDS` CBS words."""
    chosen = regmap.arch.hardware.cbs_mirror
    return regmap.cbs_words > MIRROR_WORDS if chosen is None else chosen


class RegisterFile(wiring.Component):
    def __init__(self, regmap: RegMap):
        self.regmap = regmap
        self.mirror = mirrored(regmap)
        a = regmap.arch
        w = a.hardware.word_bits
        super().__init__(
            {
                "addr": In(regmap.addr_bits),
                "stb": In(1),
                "we": In(1),
                "wdata": In(32),
                "wstrb": In(4),
                "rdata": Out(32),
                "resp": Out(2),
                # to and from the core
                "x": Out(a.inputs * w),
                "cbs": Out(a.cbs_bits),
                "y": In(a.outputs * w),
                "commit": Out(1),  # high in the clock the live CBS is loaded
                # high while a pipelined core has not yet answered the last IN
                # write or commit: adapters hold reads until it falls, so no
                # read ever returns a stale output
                "settling": Out(1),
                # a folded core only (no port otherwise: unfolded Verilog unchanged):
                # high in the clock of an IN write or commit, it starts the sequence
                **({"start": Out(1)} if a.hardware.fold else {}),
            }
        )

    def elaborate(self, platform):
        m = Module()
        rm = self.regmap
        a = rm.arch
        hw = a.hardware
        w = hw.word_bits
        okay, slverr, decerr = RESPONSES["okay"], RESPONSES["slverr"], RESPONSES["decerr"]

        shadow = Signal(a.cbs_bits, name="cbs_shadow")
        live = Signal(a.cbs_bits, name="cbs_live")
        x = Signal(a.inputs * w, name="inputs")
        commits = Signal(32, name="commits")
        m.d.comb += [self.cbs.eq(live), self.x.eq(x)]

        # The storage bits each register word maps onto (None: constant or output).
        def word_bits(r):
            if r.group == "in":
                k = (r.offset - rm.in_base) >> 2
                lo = k * w if hw.fixed else 32 * k
                return x[lo : lo + r.width]
            if r.group == "cbs":
                k = (r.offset - rm.cbs_base) >> 2
                return shadow[32 * k : 32 * k + r.width]
            return None

        def read_value(r):
            if r.group == "id":
                return r.reset
            if r.name == "COMMITS":
                return commits
            if r.name == "CONTROL":
                return 0
            if r.group == "out":
                k = (r.offset - rm.out_base) >> 2
                if hw.fixed:
                    return self.y[k * w : (k + 1) * w].as_signed()
                return self.y[32 * k : 32 * k + r.width]
            v = word_bits(r)
            return v.as_signed() if (hw.fixed and r.group == "in") else v

        unaligned = self.addr[:2] != 0
        write = self.stb & self.we & ~unaligned
        commit = Signal()
        m.d.comb += self.commit.eq(commit)
        # with write_stages the write a clock later (w_*), the commit decoded now and registered
        wstaged = bool(hw.write_stages)
        if wstaged:
            w_addr = Signal(rm.addr_bits, name="write_addr_q", reset_less=True)
            w_data = Signal(32, name="write_data_q", reset_less=True)
            w_strb = Signal(4, name="write_strb_q", reset_less=True)
            w_go = Signal(name="write_q")  # a reset drops the write it finds pending, as it would the shadow
            commit_now = Signal(name="commit_decoded")
            m.d.sync += [w_addr.eq(self.addr), w_data.eq(self.wdata), w_strb.eq(self.wstrb), w_go.eq(write)]
            shares = commit_shares(a.cbs_bits)
            n_copies = len(shares)
            # marked preserve (Quartus's "do not merge"; the P&R flow keeps them too, vpld_hw.gen.synth):
            # else synthesis merges the identical copies back into one
            copies = [Signal(name=f"commit_q{k}", attrs={"preserve": 1} if n_copies > 1 else {})
                      for k in range(n_copies)]
            m.d.sync += [c.eq(commit_now) for c in copies]
            m.d.comb += commit.eq(copies[0])
        else:
            w_addr, w_data, w_strb, w_go = self.addr, self.wdata, self.wstrb, write
        # what the register Switch reads; without a mirror that is the port itself (and the Verilog stays
        # the one the shipped P&R figures were measured on)
        staged = bool(hw.read_stages)
        rdata = Signal(32, name="reg_rdata") if (self.mirror and not staged) else self.rdata
        if self.mirror:
            n, base = rm.cbs_words, rm.cbs_base >> 2
            word = Signal((n - 1).bit_length(), name="cbs_word")
            in_cbs = Signal(name="cbs_access")
            m.d.comb += [word.eq(self.addr[2:] - base), in_cbs.eq((self.addr[2:] >= base) & (self.addr[2:] < base + n))]
            if wstaged:
                w_word = Signal.like(word, name="cbs_write_word")
                w_in_cbs = Signal(name="cbs_write_access")
                m.d.comb += [w_word.eq(w_addr[2:] - base), w_in_cbs.eq((w_addr[2:] >= base) & (w_addr[2:] < base + n))]
            else:
                w_word, w_in_cbs = word, in_cbs
            # a power-of-two depth: every address the word index can carry is a RAM word (the LUT RAM has
            # them anyway), so no read is of a word past the memory
            mem = m.submodules.cbs_mirror = Memory(shape=32, depth=1 << (n - 1).bit_length(), init=[])
            wp, rp = mem.write_port(granularity=8), mem.read_port(domain="comb")
            rword, r_in_cbs = word, in_cbs  # the word the mirror reads
            if hw.read_stages == 2:  # read_stages = 2: from the address registered first (see _staged_read)
                # its own copy (preserve): else synthesis merges its low bits with a group's copy
                rword = Signal.like(word, name="cbs_read_word_q", reset_less=True, attrs={"preserve": 1})
                r_in_cbs = Signal(name="cbs_read_access_q", reset_less=True)
                m.d.sync += [rword.eq(word), r_in_cbs.eq(in_cbs)]
            m.d.comb += [wp.addr.eq(w_word), wp.data.eq(w_data), rp.addr.eq(rword),
                         wp.en.eq(Mux(w_go & w_in_cbs, w_strb, 0))]
            written = Signal(4 * n, name="cbs_lanes_written")  # reset clears it with the shadow
            lanes = written.word_select(rword, 4)
            tail = a.cbs_bits - 32 * (n - 1)  # the last word's meaningful bits
            width = Mux(rword == n - 1, Const((1 << tail) - 1, 32), Const(0xFFFF_FFFF, 32))
            mirror_read = rp.data & Cat(*(lanes[i].replicate(8) for i in range(4))) & width
            if not staged:
                m.d.comb += self.rdata.eq(Mux(in_cbs & ~unaligned, mirror_read, rdata))
        def store(r):
            """Register ``r`` takes the write (the present one, or with write_stages the registered one)."""
            bits = word_bits(r)
            # byte lanes: a lane past the register's width is ignored
            for lane in range(4):
                lo, hi = 8 * lane, min(8 * lane + 8, r.width)
                if lo < hi:
                    with m.If(w_strb[lane]):
                        m.d.sync += bits[lo:hi].eq(w_data[lo:hi])
                        if self.mirror and r.group == "cbs":
                            k = (r.offset - rm.cbs_base) >> 2
                            m.d.sync += written[4 * k + lane].eq(1)

        with m.If(unaligned):
            m.d.comb += [*([] if staged else [rdata.eq(0)]), self.resp.eq(slverr)]
        with m.Else():
            with m.Switch(self.addr[2:]):
                for r in rm.registers:
                    with m.Case(r.offset >> 2):
                        if not (self.mirror and r.group == "cbs") and not staged:
                            m.d.comb += rdata.eq(read_value(r))
                        m.d.comb += self.resp.eq(okay)
                        with m.If(self.we & (r.access == "ro")):
                            m.d.comb += self.resp.eq(slverr)
                        if word_bits(r) is not None and not wstaged:
                            with m.If(write):
                                store(r)
                        if r.name == "CONTROL":
                            m.d.comb += (commit_now if wstaged else commit).eq(write & self.wstrb[0] & self.wdata[0])
                with m.Default():
                    m.d.comb += [*([] if staged else [rdata.eq(0)]), self.resp.eq(decerr)]
        if wstaged:  # the registered write: its own decode of the registered address
            with m.If(w_go):
                with m.Switch(w_addr[2:]):
                    for r in rm.registers:
                        if word_bits(r) is not None:
                            with m.Case(r.offset >> 2):
                                store(r)
            for c, share in zip(copies, shares):
                with m.If(c):
                    m.d.sync += live[share].eq(shadow[share])
            with m.If(commit):
                m.d.sync += commits.eq(commits + 1)
        else:
            with m.If(commit):
                m.d.sync += [live.eq(shadow), commits.eq(commits + 1)]

        latency = a.latency
        busy = Const(0, 1)  # the core has not yet answered the last IN write or commit
        if latency:
            settle = Signal(range(latency + 1), name="settle")
            in_write = Signal()
            m.d.comb += in_write.eq(w_go & (w_addr[2:] >= rm.in_base >> 2) & (w_addr[2:] < (rm.in_base >> 2) + rm.in_words))
            with m.If(commit | in_write):
                m.d.sync += settle.eq(latency)
            with m.Elif(settle != 0):
                m.d.sync += settle.eq(settle - 1)
            busy = settle != 0
            if not staged and not wstaged:
                m.d.comb += self.settling.eq(busy)
            if hw.fold:
                m.d.comb += self.start.eq(commit | in_write)
        if wstaged:  # a registered write not yet in its flip-flops holds reads as a settling core does
            busy = busy | w_go
            if not staged:
                m.d.comb += self.settling.eq(busy)
        if staged:
            self._staged_read(m, rm, read_value, busy, mirror_read if self.mirror else None,
                              r_in_cbs if self.mirror else None)
        return m

    def _staged_read(self, m, rm, read_value, busy, mirror_read, in_cbs):
        """``[hardware] read_stages = 1``: the read multiplexer with a register inside it. Every clock
        each group of :data:`READ_GROUP_WORDS` words registers the word the address selects in it (and
        the mirror its word); after the register the group the registered address names is chosen. So
        a read answers one clock after its address was presented, and ``settling`` (which every adapter
        already waits on) stays high until it has: the address was the same in the clock before, no
        write went in then and the core had settled. What a read returns is unchanged.

        ``read_stages = 2`` registers the address first, in one copy per group (and one for the mirror),
        and the group registers select by their copy: the address's fan-out into every group's
        multiplexer (charrec-f-52-78: 17.8 of a 19.5-ns path was its routing) starts at flip-flops of
        its own. A read then answers two clocks after its address, when the address was the same in
        the two clocks before and neither had a write going in or an unsettled core."""
        two = self.regmap.arch.hardware.read_stages == 2
        g = READ_GROUP_WORDS.bit_length() - 1
        at = Signal(rm.addr_bits, name="read_addr_q")
        fresh = Signal(name="read_fresh_q")
        quiet = ~(self.stb & self.we) & ~busy
        m.d.sync += [at.eq(self.addr), fresh.eq(quiet)]
        answers_at = at  # the address the group registers answer
        if two:
            at2 = Signal(rm.addr_bits, name="read_addr_q2")
            fresh2 = Signal(name="read_fresh_q2")
            m.d.sync += [at2.eq(at), fresh2.eq(fresh & quiet)]
            answers_at = at2
        groups: dict[int, list] = {}
        for r in rm.registers:
            if not (self.mirror and r.group == "cbs"):
                groups.setdefault((r.offset >> 2) >> g, []).append(r)
        staged = {}
        for gi, regs in groups.items():
            q = staged[gi] = Signal(32, name=f"read_group{gi}_q")
            sel = self.addr[2 : 2 + g]
            if two:
                sel = Signal(g, name=f"read_group{gi}_sel_q", reset_less=True, attrs={"preserve": 1})
                m.d.sync += sel.eq(self.addr[2 : 2 + g])
            with m.Switch(sel):
                for r in regs:
                    with m.Case((r.offset >> 2) & (READ_GROUP_WORDS - 1)):
                        m.d.sync += q.eq(read_value(r))
                with m.Default():
                    m.d.sync += q.eq(0)
        chosen = Signal(32, name="read_group")
        with m.Switch(answers_at[2 + g :]):
            for gi, q in staged.items():
                with m.Case(gi):
                    m.d.comb += chosen.eq(q)
        if mirror_read is not None:
            mirror_q, in_cbs_q = Signal(32, name="read_mirror_q"), Signal(name="read_cbs_q")
            m.d.sync += [mirror_q.eq(mirror_read), in_cbs_q.eq(in_cbs)]
            chosen = Mux(in_cbs_q, mirror_q, chosen)
        if two:
            m.d.comb += [self.rdata.eq(Mux(at2[:2] != 0, 0, chosen)),
                         self.settling.eq(busy | ~fresh2 | (at != self.addr) | (at2 != self.addr))]
        else:
            m.d.comb += [self.rdata.eq(Mux(at[:2] != 0, 0, chosen)),
                         self.settling.eq(busy | ~fresh | (at != self.addr))]


class PioRegisters(wiring.Component):
    """PIO mode: the Altera PIO cores are the registers; the component only
    keeps the live CBS, loaded on the rising edge of ``pio_commit``.

    With ``[hardware] write_stages = 1`` the edge detector is copied, one flip-flop of the last level
    per :data:`COMMIT_FANOUT` live-CBS bits (preserved), each copy's edge loading its share: the
    conduits already come from the PIO cores' registers, so nothing is delayed (no clock, no
    value changes), only the one strobe that loaded all 3,770 bits of charrec-f-52-78 is spread.
    """

    def __init__(self, regmap: RegMap):
        self.regmap = regmap
        a = regmap.arch
        super().__init__({"pio_cbs": In(a.cbs_bits), "pio_commit": In(1), "cbs": Out(a.cbs_bits), "commit": Out(1)})

    def elaborate(self, platform):
        m = Module()
        a = self.regmap.arch
        if not a.hardware.write_stages:  # one edge detector (exactly the Verilog the shipped figures were measured on)
            last = Signal(name="commit_last")
            live = Signal(a.cbs_bits, name="cbs_live")
            m.d.sync += last.eq(self.pio_commit)
            m.d.comb += [self.commit.eq(self.pio_commit & ~last), self.cbs.eq(live)]
            with m.If(self.commit):
                m.d.sync += live.eq(self.pio_cbs)
            return m
        live = Signal(a.cbs_bits, name="cbs_live")
        m.d.comb += self.cbs.eq(live)
        shares = commit_shares(a.cbs_bits)
        keep = {"preserve": 1} if len(shares) > 1 else {}  # else synthesis merges them (see RegisterFile)
        for k, share in enumerate(shares):
            last, edge = Signal(name=f"commit_last{k}", attrs=keep), Signal(name=f"commit_edge{k}")
            m.d.sync += last.eq(self.pio_commit)
            m.d.comb += edge.eq(self.pio_commit & ~last)
            if k == 0:
                m.d.comb += self.commit.eq(edge)
            with m.If(edge):
                m.d.sync += live[share].eq(self.pio_cbs[share])
        return m


__all__ = ["COMMIT_FANOUT", "commit_shares", "MIRROR_WORDS", "READ_GROUP_WORDS", "RegisterFile", "PioRegisters", "mirrored"]
