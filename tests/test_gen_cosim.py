"""cocotb + Verilator smoke tests of the generated EHW, one per bus.

Each test builds (or takes from the cache) the Verilog that `vpld-hw gen`
writes, drives it through its real bus protocol from a cocotb testbench, and
compares what the hardware answers with the register map and the software
VPLD. The full equivalence checker is a later issue; this proves the path end
to end and pins down the answers to accesses the map does not define.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from vpld_hw.arch import resolve
from vpld_hw.cbs import CBS
from vpld_hw.gen import regmap as regmap_mod
from vpld_hw.soft import compile as soft_compile

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

OKAY, SLVERR, DECERR = 0, 2, 3


def _pack_signals(arch, vec):
    """Input/output vector -> register words (the regmap's packing rules)."""
    hw = arch.hardware
    if hw.fixed:
        return [int(v) & 0xFFFFFFFF for v in vec]
    words = [0] * -(-len(vec) // 32)
    for i, v in enumerate(vec):
        words[i // 32] |= int(v) << (i % 32)
    return words


def _unpack_outputs(arch, words):
    if arch.hardware.fixed:
        return [w - (1 << 32) if w & (1 << 31) else w for w in words]
    return [(words[i // 32] >> (i % 32)) & 1 for i in range(arch.outputs)]


def _evaluate(arch, cfg, x):
    if arch.hardware.fixed:
        from vpld_hw.fixed import FixedVPLD

        return FixedVPLD(arch).evaluate(cfg[None], x)[0]
    return soft_compile(arch).evaluate(cfg[None], x)[0].astype(int)


def _inputs(arch, rng, n):
    if arch.hardware.fixed:
        w = arch.hardware.word_bits
        return rng.integers(-(1 << (w - 1)), 1 << (w - 1), size=(n, arch.inputs))
    return rng.integers(0, 2, size=(n, arch.inputs))


def _config_ops(rm, cbs):
    ops = [{"op": "write", "addr": rm.cbs_base + 4 * k, "data": w} for k, w in enumerate(cbs.words(32))]
    return ops + [{"op": "write", "addr": rm["CONTROL"].offset, "data": 1}]


def _vector_ops(rm, arch, x):
    ops = [{"op": "write", "addr": rm.in_base + 4 * k, "data": w} for k, w in enumerate(_pack_signals(arch, x))]
    return ops + [{"op": "read", "addr": rm.out_base + 4 * k} for k in range(rm.out_words)]


def _register_bus_smoke(arch_name: str, bus: str, seed: int = 1):
    from vpld_hw.cosim.runner import build, run_script

    arch = resolve(arch_name)
    rm = regmap_mod.build(arch, bus)
    rng = np.random.default_rng(seed)
    ops, expect = [], []  # expect: (index of first read, expected outputs)
    ids = [r for r in rm.registers if r.group == "id"]
    ops += [{"op": "read", "addr": r.offset} for r in ids]
    configs = [CBS.random(arch, rng) for _ in range(3)]
    for cbs in configs:
        ops += _config_ops(rm, cbs)
        x = _inputs(arch, rng, 6)
        y = _evaluate(arch, cbs.flat, x)
        for i in range(len(x)):
            ops += _vector_ops(rm, arch, x[i])
            expect.append((len(ops) - rm.out_words, y[i]))
    # double buffering: a new CBS without a commit changes nothing ...
    last = x[-1]
    shadow = CBS.random(arch, rng)
    ops += [{"op": "write", "addr": rm.cbs_base + 4 * k, "data": w} for k, w in enumerate(shadow.words(32))]
    ops += [{"op": "read", "addr": rm.out_base + 4 * k} for k in range(rm.out_words)]
    expect.append((len(ops) - rm.out_words, _evaluate(arch, configs[-1].flat, last[None])[0]))
    # ... the shadow reads back, and the commit makes all of it live at once
    ops += [{"op": "read", "addr": rm.cbs_base + 4 * k} for k in range(rm.cbs_words)]
    readback_at = len(ops) - rm.cbs_words
    ops += [{"op": "write", "addr": rm["CONTROL"].offset, "data": 1}, {"op": "wait", "cycles": 4}]
    ops += [{"op": "read", "addr": rm.out_base + 4 * k} for k in range(rm.out_words)]
    expect.append((len(ops) - rm.out_words, _evaluate(arch, shadow.flat, last[None])[0]))
    ops.append({"op": "read", "addr": rm["COMMITS"].offset})
    commits_at = len(ops) - 1
    # accesses the map does not define
    unmapped = rm.span - 4
    assert rm.at(unmapped) is None
    probes = {
        "unmapped_read": {"op": "read", "addr": unmapped},
        "unmapped_write": {"op": "write", "addr": unmapped, "data": 0xFFFFFFFF},
        "ro_write": {"op": "write", "addr": rm["MAGIC"].offset, "data": 0},
        "magic_after": {"op": "read", "addr": rm["MAGIC"].offset},
        "control_read": {"op": "read", "addr": rm["CONTROL"].offset},
        "strobe_write": {"op": "write", "addr": rm.in_base, "data": 0xFFFFFFFF, "strb": 0b0010},
        "strobe_read": {"op": "read", "addr": rm.in_base},
    }
    if bus == "axi":
        probes["unaligned_read"] = {"op": "read", "addr": rm["MAGIC"].offset + 2}
        probes["unaligned_write"] = {"op": "write", "addr": rm.in_base + 1, "data": 0}
    at = {}
    ops.append({"op": "write", "addr": rm.in_base, "data": 0})
    for name, op in probes.items():
        at[name] = len(ops)
        ops.append(op)

    answers = run_script(build(arch, "all"), ops, bus=bus)  # one model holds every bus's EHW
    assert len(answers) == len(ops) and not any(a.get("timeout") for a in answers)
    for r, a in zip(ids, answers):
        assert (r.name, a["data"], a["resp"]) == (r.name, r.reset, OKAY)
    for start, y in expect:
        words = [answers[start + k]["data"] for k in range(rm.out_words)]
        assert _unpack_outputs(arch, words) == [int(v) for v in y]
    assert [answers[readback_at + k]["data"] for k in range(rm.cbs_words)] == shadow.words(32)
    assert answers[commits_at]["data"] == len(configs) + 1
    assert all(a.get("resp", OKAY) == OKAY for a in answers[: at["unmapped_read"]] if "resp" in a)
    got = {name: answers[i] for name, i in at.items()}
    assert got["unmapped_read"] == {"data": 0, "resp": DECERR}
    assert got["unmapped_write"]["resp"] == DECERR
    assert got["ro_write"]["resp"] == SLVERR
    assert got["magic_after"] == {"data": regmap_mod.MAGIC, "resp": OKAY}
    assert got["control_read"] == {"data": 0, "resp": OKAY}
    assert got["strobe_write"]["resp"] == OKAY
    lane = 0xFF00 & ((1 << rm["IN0"].width) - 1)
    want = lane if not arch.hardware.fixed else (lane - (1 << 16) if lane & 0x8000 and rm["IN0"].width == 16 else lane)
    assert got["strobe_read"] == {"data": want & 0xFFFFFFFF, "resp": OKAY}
    if bus == "axi":
        assert got["unaligned_read"] == {"data": 0, "resp": SLVERR}
        assert got["unaligned_write"]["resp"] == SLVERR
    return arch, rm


@pytest.mark.parametrize("bus", ["axi", "avalon"])
def test_register_bus_smoke_digital(bus):
    _register_bus_smoke("hexapod-5-5", bus)


def test_axi_bursts_ids_and_unsupported_bursts():
    """INCR and FIXED bursts beat by beat, IDs echoed, WRAP refused without effect."""
    from vpld_hw.cosim.runner import build, run_script

    arch = resolve("hexapod-5-5")
    rm = regmap_mod.build(arch, "axi")
    cbs = CBS.random(arch, np.random.default_rng(7))
    words = cbs.words(32)
    n = len(words)
    ops = [
        {"op": "burst_write", "addr": rm.cbs_base, "data": words, "id": 0xABC},
        {"op": "burst_read", "addr": rm.cbs_base, "len": n, "id": 0x123},
        {"op": "burst_read", "addr": rm["MAGIC"].offset, "len": 3, "burst": 0, "id": 7},  # FIXED
        {"op": "burst_read", "addr": rm["LATENCY"].offset, "len": 5, "id": 9},  # FORMAT, CONTROL, COMMITS, unmapped
        {"op": "burst_write", "addr": rm.cbs_base, "data": [0, 0], "burst": 2, "id": 5},  # WRAP
        {"op": "burst_read", "addr": rm.cbs_base, "len": 2, "burst": 2, "id": 6},
        {"op": "burst_read", "addr": rm.cbs_base, "len": 1},
        {"op": "burst_write", "addr": rm.in_base, "data": [1, 2], "id": 3},  # IN0 ok, next word unmapped
        {"op": "burst_read", "addr": rm.cbs_base, "len": 1, "size": 3},  # 64-bit beats on a 32-bit bus
    ]
    a = run_script(build(arch, "all"), ops, bus="axi")
    assert not any(x.get("timeout") for x in a)
    assert a[0] == {"resp": OKAY, "id": 0xABC}
    assert a[1]["data"] == words and a[1]["resp"] == [OKAY] * n and a[1]["id"] == [0x123] * n
    assert a[1]["last"] == [0] * (n - 1) + [1]
    assert a[2]["data"] == [regmap_mod.MAGIC] * 3 and a[2]["id"] == [7] * 3
    assert a[3]["data"][0] == arch.latency
    assert rm.at(rm["COMMITS"].offset + 4) is None
    assert a[3]["resp"] == [OKAY] * 4 + [DECERR] and a[3]["data"][4] == 0
    assert a[4] == {"resp": SLVERR, "id": 5}
    assert a[5]["resp"] == [SLVERR, SLVERR] and a[5]["data"] == [0, 0]
    assert a[6]["data"] == [words[0]]  # the WRAP write changed nothing
    assert a[7]["resp"] == (DECERR if rm.at(rm.in_base + 4) is None else OKAY) and a[7]["id"] == 3
    assert a[8]["resp"] == [SLVERR]


def test_pio_smoke():
    """PIO conduits: the PIO cores hold the shadow CBS; a rising edge of pio_commit makes it live."""
    from vpld_hw.cosim.runner import build, run_script

    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(3)
    soft = soft_compile(arch)
    lat = arch.latency + 1
    ops = [{"op": "pio_get", "port": "pio_id"}]
    checks = []
    a_cfg, b_cfg = CBS.random(arch, rng), CBS.random(arch, rng)
    x = rng.integers(0, 2, size=(8, arch.inputs))

    def vec(i):
        return sum(int(v) << j for j, v in enumerate(x[i]))

    ops += [{"op": "pio_set", "port": "pio_cbs", "value": a_cfg.pack()}, {"op": "pio_set", "port": "pio_commit", "value": 1},
            {"op": "pio_set", "port": "pio_commit", "value": 0}]
    for i in range(len(x)):
        ops += [{"op": "pio_set", "port": "pio_x", "value": vec(i)}, {"op": "wait", "cycles": lat},
                {"op": "pio_get", "port": "pio_y"}]
        checks.append((len(ops) - 1, soft.evaluate(a_cfg.flat[None], x[i : i + 1])[0, 0]))
    # new CBS bits without a commit edge: still the old configuration
    ops += [{"op": "pio_set", "port": "pio_cbs", "value": b_cfg.pack()}, {"op": "wait", "cycles": lat},
            {"op": "pio_get", "port": "pio_y"}]
    checks.append((len(ops) - 1, soft.evaluate(a_cfg.flat[None], x[-1:])[0, 0]))
    ops += [{"op": "pio_set", "port": "pio_commit", "value": 1}, {"op": "wait", "cycles": lat},
            {"op": "pio_get", "port": "pio_y"}]
    checks.append((len(ops) - 1, soft.evaluate(b_cfg.flat[None], x[-1:])[0, 0]))
    answers = run_script(build(arch, "all"), ops, bus="pio")
    assert answers[0]["value"] == arch.hw_hash32
    for i, y in checks:
        assert answers[i]["value"] == sum(int(v) << j for j, v in enumerate(y))


def _random_script(rm, rng, n, unaligned):
    """Random accesses over the whole span, biased to the registers that do something."""
    regs = [r.offset for r in rm.registers]
    ops = []
    for _ in range(n):
        kind = rng.choice(["read", "write", "commit", "reg_read", "reg_write"], p=[0.2, 0.15, 0.1, 0.3, 0.25])
        if kind in ("read", "write"):
            addr = int(rng.integers(0, rm.span // 4)) * 4
            if unaligned and rng.random() < 0.3:
                addr += int(rng.integers(1, 4))
        else:
            addr = int(rng.choice(regs))
        if kind == "commit":
            ops.append({"op": "write", "addr": rm["CONTROL"].offset, "data": int(rng.integers(0, 4)),
                        "strb": int(rng.integers(0, 16))})
        elif kind in ("write", "reg_write"):
            ops.append({"op": "write", "addr": addr, "data": int(rng.integers(0, 1 << 32)),
                        "strb": int(rng.choice([0xF, 0xF, int(rng.integers(0, 16))]))})
        else:
            ops.append({"op": "read", "addr": addr})
    return ops


def _mirrored(name: str, read_stages: int = 0, write_stages: int = 0):
    """A shipped architecture whose register file reads the CBS back from the LUT-RAM mirror
    (``[hardware] cbs_mirror = true``; by size only charrec's CBS is large enough), its read
    multiplexer staged if asked (``read_stages``), its writes registered if asked (``write_stages``)."""
    from dataclasses import replace

    arch = resolve(name)
    return replace(arch, hardware=replace(arch.hardware, cbs_mirror=True, read_stages=read_stages,
                                          write_stages=write_stages))


def _variant(name: str):
    """``NAME`` or ``NAME+mirror``, then ``+staged`` / ``+staged2`` (read) and / or ``+wstaged`` (write)."""
    base, *extra = name.split("+")
    reads = 2 if "staged2" in extra else int("staged" in extra)
    return _mirrored(base, reads, int("wstaged" in extra)) if extra else resolve(base)


@pytest.mark.parametrize("name, bus", [("hexapod-5-5", "axi"), ("hexapod-5-5", "avalon"), ("nav2wd-oa-f", "axi"),
                                       ("hexapod-5-5+mirror", "axi"), ("nav2wd-oa-f+mirror", "avalon"),
                                       ("hexapod-5-5+mirror+staged", "axi"), ("hexapod-5-5+mirror+staged", "avalon"),
                                       ("nav2wd-oa-f+mirror+wstaged", "avalon"),
                                       ("hexapod-5-5+mirror+staged2+wstaged", "axi")])
def test_hardware_register_block_equals_the_fake(name, bus):
    """The same random script on the simulated hardware and on the driver's fake
    register file (the register semantics written in Python): every read's data
    and every response agree, including unmapped, read-only, unaligned and
    partial-strobe accesses and commits with any value. ``+mirror``: the CBS read
    back from the LUT-RAM mirror (lanes never written read 0, the last word's
    bits past the CBS read 0), which must answer exactly as the shadow does. ``+staged``: a register
    inside the read multiplexer (``read_stages = 1``), the adapters waiting one clock per read;
    ``+staged2``: the address registered
    before that (``read_stages = 2``), two clocks per read; ``+wstaged``: every write registered before the register file (``write_stages = 1``), a read
    right after it held a clock."""
    from vpld_hw.cosim.runner import build, run_script
    from vpld_hw.driver.fake import FakeRegisterFile

    arch = _variant(name)
    rm = regmap_mod.build(arch, bus)
    ops = _random_script(rm, np.random.default_rng(2024), 400, unaligned=(bus == "axi"))
    hw = run_script(build(arch, "all"), ops, bus=bus)
    fake = FakeRegisterFile.for_arch(arch, bus)
    codes = regmap_mod.RESPONSES
    for i, (op, got) in enumerate(zip(ops, hw)):
        if op["op"] == "read":
            data, resp = fake.transact_read(op["addr"])
            assert (got["data"], got["resp"]) == (data, codes[resp]), (i, op)
        else:
            resp = fake.transact_write(op["addr"], op["data"], op["strb"])
            assert got["resp"] == codes[resp], (i, op)
    assert len(hw) == len(ops)


@pytest.mark.parametrize("bus", ["axi", "avalon"])
def test_register_bus_smoke_with_the_cbs_mirror(bus):
    """Configure, commit, evaluate and read the shadow back with the CBS mirror: the same answers."""
    from vpld_hw.gen.regfile import mirrored

    arch = _mirrored("hexapod-5-5")
    assert mirrored(regmap_mod.build(arch, bus)) and not mirrored(regmap_mod.build(resolve("hexapod-5-5"), bus))
    _register_bus_smoke(arch, bus)


def test_register_bus_smoke_fixed_point():
    """A fixed-point F-VPLD (Q4.11) through AXI equals the bit-exact soft model."""
    _register_bus_smoke("nav2wd-oa-f", "axi")
