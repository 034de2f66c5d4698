"""The register file's CBS mirror (``[hardware] cbs_mirror``) against the shadow read-back it replaces,
its staged read (``[hardware] read_stages = 1``) against the one-clock read, and its staged write
(``[hardware] write_stages = 1``) against the write that takes effect at once.

Both register files, one reading the CBS back from the shadow flip-flops and one from the LUT-RAM
mirror, take the same random access script clock by clock in the Amaranth simulator, resets
included (a reset clears the shadow but not a RAM, so only the mirror's written-lane bits keep
an unwritten lane reading 0): every clock's read data, response and live CBS must agree.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vpld_hw.arch import resolve
from vpld_hw.gen import regmap as regmap_mod
from vpld_hw.gen.regfile import MIRROR_WORDS, RegisterFile, mirrored


def _with_mirror(name: str, on: bool, read_stages: int = 0, write_stages: int = 0):
    arch = resolve(name)
    return replace(arch, hardware=replace(arch.hardware, cbs_mirror=on, read_stages=read_stages,
                                          write_stages=write_stages))


def test_mirror_chosen_by_size_unless_the_architecture_says():
    for name in ("charrec-d-52-78", "charrec-f-52-78"):
        rm = regmap_mod.build(resolve(name), "axi")
        assert rm.cbs_words > MIRROR_WORDS and mirrored(rm)
        assert not mirrored(regmap_mod.build(_with_mirror(name, False), "axi"))
    rm = regmap_mod.build(resolve("melanoma-d-16-9"), "axi")
    assert rm.cbs_words <= MIRROR_WORDS and not mirrored(rm)
    assert mirrored(regmap_mod.build(_with_mirror("melanoma-d-16-9", True), "axi"))


def _script(rm, rng, n):
    """Per clock: (reset, addr, stb, we, wdata, wstrb), biased to the CBS words and commits."""
    cbs = [rm.cbs_base + 4 * k for k in range(rm.cbs_words)]
    ops = []
    for _ in range(n):
        kind = rng.choice(["reset", "write", "read", "commit", "other"], p=[0.03, 0.4, 0.35, 0.07, 0.15])
        addr = int(rng.choice(cbs))
        if kind == "reset":
            ops.append((1, addr, 0, 0, 0, 0))
        elif kind == "write":
            ops.append((0, addr, 1, 1, int(rng.integers(0, 1 << 32)), int(rng.choice([0xF, int(rng.integers(0, 16))]))))
        elif kind == "commit":
            ops.append((0, rm["CONTROL"].offset, 1, 1, 1, 0xF))
        elif kind == "read":
            ops.append((0, addr, 1, 0, 0, 0))
        else:  # anywhere in the span, unaligned too
            ops.append((0, int(rng.integers(0, rm.span)), 1, int(rng.integers(0, 2)), int(rng.integers(0, 1 << 32)), 0xF))
    return ops


def _clocked(dut, inputs, outputs, script):
    """Simulate ``dut`` (under a reset input) one clock per script row ``(reset, *input values)``:
    the ``outputs`` sampled in each clock, before its edge."""
    from amaranth.hdl import Module, ResetInserter, Signal
    from amaranth.sim import Simulator

    rst = Signal()
    m = Module()
    m.submodules.dut = ResetInserter(rst)(dut)
    got = []

    async def bench(ctx):
        for reset, *values in script:
            ctx.set(rst, reset)
            for s, v in zip(inputs, values):
                ctx.set(s, v)
            got.append(tuple(ctx.get(s) for s in outputs))
            await ctx.tick()

    sim = Simulator(m)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return got


def _run(arch, ops):
    rf = RegisterFile(regmap_mod.build(arch, "axi"))
    return _clocked(rf, (rf.addr, rf.stb, rf.we, rf.wdata, rf.wstrb), (rf.rdata, rf.resp, rf.cbs, rf.settling), ops)


@pytest.mark.parametrize("name", ["hexapod-5-5", "nav2wd-oa-f"])
def test_mirror_reads_back_exactly_what_the_shadow_does(name):
    shadow, mirror = _with_mirror(name, False), _with_mirror(name, True)
    rm = regmap_mod.build(shadow, "axi")
    assert shadow.cbs_bits % 32  # the last CBS word is partial: its bits past the CBS must read 0 too
    ops = _script(rm, np.random.default_rng(11), 3000)
    want, got = _run(shadow, ops), _run(mirror, ops)
    assert len(want) == len(got) == len(ops)
    arch_hash = rm["ARCH_HASH"].offset  # differs by design: cbs_mirror is part of the hw_hash
    for i, (a, b) in enumerate(zip(want, got)):
        assert a == b or (ops[i][1] == arch_hash and a[1:] == b[1:]), (i, ops[i], a, b)
    # the script did what it is for: resets after writes, and CBS reads that saw non-zero data
    cbs_reads = [w for op, w in zip(ops, want) if op[3] == 0 and op[1] >= rm.cbs_base and op[0] == 0]
    assert sum(op[0] for op in ops) >= 20 and sum(r[0] != 0 for r in cbs_reads) > 100


@pytest.mark.parametrize("bus, read_stages, write_stages", [("axi", 0, 0), ("axi", 1, 0), ("avalon", 1, 0),
                                                           ("axi", 2, 1), ("avalon", 2, 1), ("avalon", 0, 1)])
def test_mirrored_bus_top_proven(bus, read_stages, write_stages):
    """The bounded bus-top proof still holds with the mirror (and with the staged read and write): the
    core sees exactly the CBS the driver's sequence wrote and committed, and every output read answers
    (the RAM maps to flip-flops in the proof; its power-of-two depth leaves no read of a word past it)."""
    from vpld_hw.formal.prove import prove

    rep = prove(_with_mirror("hexapod-5-5", True, read_stages, write_stages), core=False, buses=[bus], cache=False)
    (p,) = rep["proofs"]
    assert rep["proven"] and p["target"] == bus, rep


def test_pio_commit_copies_proven():
    """The PIO top's bounded proof with the commit's edge detector copied (hexapod-10-5: 315 live-CBS
    bits, two copies): the core sees exactly the CBS the conduits held at the commit (a copy loading
    zeros instead is refuted, 2026-12-25)."""
    from vpld_hw.formal.prove import prove

    arch = resolve("hexapod-10-5")
    rep = prove(replace(arch, hardware=replace(arch.hardware, write_stages=1)), core=False, buses=["pio"], cache=False)
    (p,) = rep["proofs"]
    assert rep["proven"] and p["target"] == "pio", rep


def _held_script(rm, rng, n):
    """Like :func:`_script` over every register group (IN writes start the core's settling), each
    read held for 1-3 clocks (after a write up to LATENCY + 3) as a bus adapter holds an address while
    it waits."""
    words = [r.offset for r in rm.registers]
    ins = [r.offset for r in rm.registers if r.group == "in"]
    ops = []
    while len(ops) < n:
        kind = rng.choice(["reset", "write", "in", "read", "commit", "other"], p=[0.02, 0.2, 0.1, 0.5, 0.05, 0.13])
        addr = int(rng.choice(words))
        if kind == "reset":
            op = (1, addr, 0, 0, 0, 0)
        elif kind in ("write", "in"):
            addr = int(rng.choice(ins)) if kind == "in" else addr
            op = (0, addr, 1, 1, int(rng.integers(0, 1 << 32)), int(rng.choice([0xF, int(rng.integers(0, 16))])))
        elif kind == "commit":
            op = (0, rm["CONTROL"].offset, 1, 1, 1, 0xF)
        elif kind == "read":  # half of them of a word written before (so a read sees data)
            wrote = [o[1] for o in ops[-200:] if o[3]]
            addr = int(rng.choice(wrote)) if wrote and rng.random() < 0.5 else addr
            op = (0, addr, int(rng.integers(0, 2)), 0, 0, 0)  # a read needs no strobe
        else:
            op = (0, int(rng.integers(0, rm.span)), 1, int(rng.integers(0, 2)), int(rng.integers(0, 1 << 32)), 0xF)
        # the first read after a write may outwait a settling core
        hold = 1 if op[3] else int(rng.integers(1, 4 + (rm.arch.latency if ops and ops[-1][3] else 0)))
        ops += [op] * hold
    return ops[:n]


@pytest.mark.parametrize("name, mirror, stages", [("hexapod-5-5", False, 1), ("hexapod-5-5", True, 1),
                                                  ("nav2wd-oa-f", True, 1), ("charrec-f-52-78", True, 1),
                                                  ("hexapod-5-5", False, 2), ("charrec-f-52-78", True, 2)])
def test_staged_read_answers_what_the_one_clock_read_does(name, mirror, stages):
    """``read_stages = 1`` (2): every clock the staged register file says it has answered (``settling``
    low), its read data is the one-clock register file's in that clock; and it says so exactly when
    the address was the same in the clock (two clocks) before, no write went in then and the core had
    settled (so an adapter waits one (two) clock(s) per new address, never more). Responses and the
    live CBS agree every clock."""
    one, staged = _with_mirror(name, mirror), _with_mirror(name, mirror, read_stages=stages)
    rm = regmap_mod.build(one, "axi")
    ops = _held_script(rm, np.random.default_rng(5), 3000)
    want, got = _run(one, ops), _run(staged, ops)
    arch_hash = rm["ARCH_HASH"].offset  # differs by design: read_stages is part of the hw_hash
    answered = 0
    for i, (a, b) in enumerate(zip(want, got)):
        assert a[1:3] == b[1:3], (i, ops[i])
        if ops[i][0]:
            continue  # in the clock reset is held, what every register's output shows is the old state
        fresh = i >= stages and all(ops[j][0] == 0 and ops[j][1] == ops[i][1] and not (ops[j][2] and ops[j][3])
                                    and not want[j][3] for j in range(i - stages, i))
        prev = ops[i - 1] if i else None
        assert b[3] == (a[3] or not fresh), (i, ops[i], prev, a, b)
        if not b[3]:
            answered += 1
            assert a[0] == b[0] or ops[i][1] == arch_hash, (i, ops[i], a, b)
    assert answered > 300 and sum(g[0] != 0 for g in got if not g[3]) > 50  # the script read, and saw data


def _writes(op) -> bool:
    """Whether the access script's clock ``op`` presents a write the register file takes (aligned)."""
    return bool(op[2] and op[3] and op[1] % 4 == 0)


@pytest.mark.parametrize("name, mirror, read_stages", [("hexapod-5-5", False, 0), ("hexapod-5-5", True, 0),
                                                       ("nav2wd-oa-f", True, 1), ("charrec-f-52-78", True, 1)])
def test_staged_write_is_the_same_register_file_one_clock_later(name, mirror, read_stages):
    """``write_stages = 1``: the register file is the unstaged one delayed by exactly one clock (its
    live CBS in clock i + 1 is the unstaged one's in clock i, commits in copies included); responses
    answer the presented address at once; ``settling`` is the unstaged one's a clock later or high
    while a write is pending; and whenever it says a read has answered, the data is the unstaged
    register file's in that clock. No resets: a reset drops a pending write, which the delay cannot show."""
    one = _with_mirror(name, mirror, read_stages)
    staged = _with_mirror(name, mirror, read_stages, write_stages=1)
    rm = regmap_mod.build(one, "axi")
    ops = [(0, *op[1:]) for op in _held_script(rm, np.random.default_rng(7), 3000)]
    want, got = _run(one, ops), _run(staged, ops)
    arch_hash = rm["ARCH_HASH"].offset  # differs by design: write_stages is part of the hw_hash
    answered = commits = 0
    for i, (a, b) in enumerate(zip(want, got)):
        assert a[1] == b[1], (i, ops[i])
        if i:
            assert b[2] == want[i - 1][2], (i, ops[i - 1])  # the live CBS
            commits += want[i - 1][2] != want[i][2]
            if not read_stages:
                assert b[3] == (want[i - 1][3] or _writes(ops[i - 1])), (i, ops[i - 1], a, b)
        if not b[3]:
            answered += 1
            assert a[0] == b[0] or ops[i][1] == arch_hash, (i, ops[i], a, b)
    assert answered > 300 and commits > 2 and sum(g[0] != 0 for g in got if not g[3]) > 50


def test_staged_write_commits_in_one_copy_per_commit_fanout_bits():
    """The staged write's commit is registered in one copy per COMMIT_FANOUT live-CBS bits (charrec-f-52-78:
    15 for 3,770 bits); that together they load the whole live CBS, at the right clock, is the test above's."""
    import re

    from amaranth.back import rtlil

    from vpld_hw.gen.regfile import COMMIT_FANOUT

    arch = _with_mirror("charrec-f-52-78", True, 1, write_stages=1)
    text = rtlil.convert(RegisterFile(regmap_mod.build(arch, "axi")))
    copies = sorted({int(k) for k in re.findall(r"wire .*\\commit_q(\d+)\b", text)})
    assert copies == list(range(-(-arch.cbs_bits // COMMIT_FANOUT))) and len(copies) == 15


def test_staged_copies_survive_synthesis(preserved_ffs):
    """The staged write's commit copies and the staged read's (``read_stages = 2``) address copies are
    marked preserve and kept apart through synthesis (vpld_hw.gen.synth.keep_preserved): without the mark
    the same Verilog loses them, merged back into one flip-flop each."""
    from vpld_hw.gen.emit import verilog
    from vpld_hw.gen.regfile import COMMIT_FANOUT, READ_GROUP_WORDS

    arch = _with_mirror("hexapod-20-5", True, read_stages=2, write_stages=1)
    rm = regmap_mod.build(arch, "axi")
    top, text = verilog(arch, "axi")
    kept_ffs, plain_ffs = preserved_ffs(text, top)
    groups = len({(r.offset >> 2) // READ_GROUP_WORDS for r in rm.registers if r.group != "cbs"})
    g = READ_GROUP_WORDS.bit_length() - 1
    copies = (-(-arch.cbs_bits // COMMIT_FANOUT) - 1) + (groups - 1) * g  # beyond one of each
    assert copies >= 1 + g and copies <= kept_ffs - plain_ffs <= copies + g, (kept_ffs, plain_ffs, copies)


def test_pio_commit_copies_are_the_one_edge_detector():
    """PIO with ``write_stages = 1``: the commit's edge detector in one preserved copy per COMMIT_FANOUT
    live-CBS bits (charrec-f-52-78: 15), and clock for clock the live CBS and ``commit`` are the single
    detector's, over random conduit values with the commit level held, raised and dropped (resets too)."""
    import re

    from amaranth.back import rtlil

    from vpld_hw.gen.regfile import COMMIT_FANOUT, PioRegisters

    one = resolve("charrec-f-52-78")
    one = replace(one, hardware=replace(one.hardware, write_stages=0))
    copied = replace(one, hardware=replace(one.hardware, write_stages=1))
    text = rtlil.convert(PioRegisters(regmap_mod.build(copied, "pio")))
    copies = sorted({int(k) for k in re.findall(r"wire .*\\commit_last(\d+)\b", text)})
    assert copies == list(range(-(-one.cbs_bits // COMMIT_FANOUT))) and len(copies) == 15
    assert "preserve" in text

    rng = np.random.default_rng(11)
    level, script = 0, []
    for _ in range(400):
        if rng.random() < 0.3:
            level ^= 1
        cbs = int.from_bytes(rng.bytes(-(-one.cbs_bits // 8)), "little") & ((1 << one.cbs_bits) - 1)
        script.append((int(rng.random() < 0.02), cbs, level))

    def run(arch):
        regs = PioRegisters(regmap_mod.build(arch, "pio"))
        return _clocked(regs, (regs.pio_cbs, regs.pio_commit), (regs.cbs, regs.commit), script)

    want, got = run(one), run(copied)
    assert got == want
    assert sum(c for _, c in want) > 20 and len({v for v, _ in want}) > 20  # the script commits, the CBS changes
