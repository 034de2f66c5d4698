"""The fast co-simulation path (vpld_hw.cosim.bfm): the C++ bus master inside the Verilator model
gives the same read data, responses and simulated clock counts as the per-clock cocotb masters.

Both paths run the same generated Verilog (the multi-bus model, one C++ build per path and
architecture, shared with the other co-simulation tests). The scripts are random over the whole
address span of each bus: unaligned addresses, partial strobes, unmapped and read-only registers,
commits with any value, waits and, on AXI, bursts of every type, size and length with random IDs.
docs/cosim.md states how many operations the default run compares.
"""

from __future__ import annotations

import os
import shutil
import signal

import numpy as np
import pytest

from vpld_hw.arch import resolve
from vpld_hw.backends import open_evaluator
from vpld_hw.cbs import CBS, random_population
from vpld_hw.driver.bus import BusError, Read, Wait, Write
from vpld_hw.errors import VpldError
from vpld_hw.gen import regmap as regmap_mod

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

# Operations per random script in the default run (one cocotb simulator start per script: the
# start, not the clocks, is most of its time). -m slow runs SLOW_OPS.
OPS = {"hexapod-5-5": 10_000, "nav2wd-oa-f": 5_000}
SLOW_OPS = 50_000


def random_script(rm, rng: np.random.Generator, n: int) -> list[dict]:
    """Random bus operations over the whole span of ``rm``'s bus, biased to the registers that do something."""
    regs = [r.offset for r in rm.registers]
    axi = rm.bus == "axi"
    kinds = ["read", "write", "commit", "reg_read", "reg_write", "wait"] + (["burst_read", "burst_write"] if axi else [])
    p = np.array([0.12, 0.1, 0.08, 0.3, 0.25, 0.05] + ([0.05, 0.05] if axi else []))
    ops = []
    for kind in rng.choice(kinds, size=n, p=p / p.sum()):
        if kind in ("read", "write", "burst_read", "burst_write") and rng.random() < 0.6:
            addr = int(rng.integers(0, rm.span // 4)) * 4
            if axi and rng.random() < 0.3:
                addr += int(rng.integers(1, 4))  # unaligned
        else:
            addr = int(rng.choice(regs))
        strb = int(rng.choice([0xF, 0xF, int(rng.integers(0, 16))]))
        if kind == "commit":
            ops.append({"op": "write", "addr": rm["CONTROL"].offset, "data": int(rng.integers(0, 4)),
                        "strb": int(rng.integers(0, 16))})
        elif kind in ("write", "reg_write"):
            ops.append({"op": "write", "addr": addr, "data": int(rng.integers(0, 1 << 32)), "strb": strb})
        elif kind == "wait":
            ops.append({"op": "wait", "cycles": int(rng.integers(0, 5))})
        elif kind.startswith("burst"):
            beats = int(rng.integers(1, 17))
            common = {"addr": addr, "burst": int(rng.choice([0, 1, 1, 1, 2, 3])), "size": int(rng.choice([2, 2, 2, 0, 1, 3])),
                      "id": int(rng.integers(0, 1 << 12))}
            if kind == "burst_read":
                ops.append({"op": "burst_read", "len": beats, **common})
            else:
                ops.append({"op": "burst_write", "data": [int(v) for v in rng.integers(0, 1 << 32, beats)],
                            "strb": strb, **common})
        else:
            ops.append({"op": "read", "addr": addr})
    return ops


def _compare_scripts(name: str, bus: str, n: int, seed: int) -> None:
    from vpld_hw.cosim.bfm import build_bfm
    from vpld_hw.cosim.bfm import run_script as fast_script
    from vpld_hw.cosim.runner import build, run_script

    arch = resolve(name)
    rm = regmap_mod.build(arch, bus)
    ops = random_script(rm, np.random.default_rng(seed), n)
    slow = run_script(build(arch, "all"), ops, bus=bus, cycles=True)
    fast = fast_script(build_bfm(arch, "all"), ops, bus=bus)
    assert len(slow) == len(fast) == len(ops)
    for i, (op, a, b) in enumerate(zip(ops, slow, fast)):
        assert a == b, (i, op)
    # the script did reach the interesting answers (not all okay, not all errors), and took clocks
    resp = [r for a in fast for r in (a["resp"] if isinstance(a.get("resp"), list) else [a.get("resp", 0)])]
    assert {0, 2, 3} <= set(resp) and sum(a["cycles"] for a in fast) > n // 4


@pytest.mark.parametrize("name,bus", [("hexapod-5-5", "axi"), ("hexapod-5-5", "avalon"), ("hexapod-5-5", "pio"),
                                      ("nav2wd-oa-f", "axi"), ("nav2wd-oa-f", "pio")])
def test_random_scripts_identical_on_fast_and_cocotb(name, bus):
    """Every read's data, every response, every ID and the clocks of every operation agree."""
    _compare_scripts(name, bus, OPS[name], seed=2026)


@pytest.mark.slow
@pytest.mark.parametrize("bus", regmap_mod.BUSES)
@pytest.mark.parametrize("name", ["hexapod-5-5", "nav2wd-oa-f", "melanoma-f-16-3"])
def test_random_scripts_identical_long(name, bus):
    _compare_scripts(name, bus, SLOW_OPS, seed=7)


def _session(ev, arch, rng):
    """A driver session: evaluate, evaluate_grouped, one-by-one operations; (values, costs)."""
    configs = random_population(arch, 9, rng)
    x = rng.integers(0, 2, (6, arch.inputs))
    xg = rng.integers(0, 2, (9, 3, arch.inputs))
    a, b = CBS.random(arch, rng), CBS.random(arch, rng)
    values = [ev.evaluate(configs, x), ev.evaluate(configs[:4], x[:2]), ev.evaluate_grouped(configs, xg),
              ev.evaluate_pairs(configs, xg[:, 0])]
    ev.call("write_cbs", a.words(32))
    ev.call("commit")
    ev.call("write_cbs", b.words(32))
    values += [ev.call("read_outputs"), ev.call("evaluate_one", b.words(32), x[1]), ev.call("check_identity")]
    costs = [(c.configs, c.vectors, c.bus_reads, c.bus_writes, c.waited_clocks, c.cycles, c.commits) for c in ev.calls]
    return values, costs, (configs, x, xg)


@pytest.mark.parametrize("bus", regmap_mod.BUSES)
def test_driver_sessions_identical_on_fast_and_cocotb(bus):
    """The board driver's batches: the same outputs and the same bus reads, writes, waits, clocks and commits."""
    arch = resolve("hexapod-5-5")
    runs = {}
    for master in ("fast", "cocotb"):
        with open_evaluator(arch, "ehw-sim", bus=bus, master=master, model="all") as ev:
            assert ev.master == master and ev.totals()["master"] == master
            runs[master] = _session(ev, arch, np.random.default_rng(11))
    (fv, fc, (configs, x, xg)), (cv, cc, _) = runs["fast"], runs["cocotb"]
    assert fc == cc and len(fc) == 4 and all(c[5] > 0 for c in fc)
    for a, b in zip(fv, cv):
        if isinstance(a, dict):
            assert a == b
        else:
            assert a.dtype == b.dtype and np.array_equal(a, b)
    with open_evaluator(arch, "soft") as soft:
        assert np.array_equal(fv[0], soft.evaluate(configs, x))
        assert np.array_equal(fv[2], np.stack([soft.evaluate(configs[p], xg[p])[0] for p in range(len(configs))]))


def test_fast_session_equals_soft():
    """Registers carry over between requests (the driver's caching), bit for bit against the software."""
    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(4)
    configs = random_population(arch, 20, rng)
    x = rng.integers(0, 2, (7, arch.inputs))
    with open_evaluator(arch, "soft") as soft, open_evaluator(arch, "ehw-sim", bus="axi", model="all") as ev:
        want = soft.evaluate(configs, x)
        assert np.array_equal(ev.evaluate(configs, x), want)
        assert np.array_equal(ev.evaluate(configs[5:9], x), want[5:9])  # CBS partly cached, inputs cached
        first, again = ev.calls[0], ev.calls[1]
        assert first.commits == 20 and again.commits == 4 and again.bus_writes < first.bus_writes
        assert ev.totals()["sim_cpu_s"] > 0


def test_bus_errors_and_counts_on_the_fast_bus():
    """An error response raises BusError at that op, as Bus.execute does; the ops after it never run."""
    from vpld_hw.cosim.bfm import BfmBus, BfmProcess, build_bfm

    arch = resolve("hexapod-5-5")
    b = build_bfm(arch, "all")
    rm = b.regmap_for("axi")
    unmapped = rm["span"] - 4
    with BfmProcess(b) as proc:
        bus = BfmBus(proc, "axi")
        assert bus.execute([Read(0), Wait(3), Write(0x40, 5)]) == [regmap_mod.MAGIC, None, None]
        assert bus.counts() == {"reads": 1, "writes": 1, "waited_clocks": 3, "cycles": bus.cycles} and bus.cycles > 3
        with pytest.raises(BusError) as e:
            bus.execute([Read(0x40), Read(unmapped), Write(0x40, 9)])
        assert e.value.response == "decerr" and e.value.op == "read" and e.value.offset == unmapped
        assert (bus.reads, bus.writes) == (3, 1)  # the failing read counts, the write after it never ran
        assert bus.read32(0x40) == 5
        with pytest.raises(BusError) as e:  # consecutive full words go as one INCR burst; its worst beat answers
            bus.execute([Write(0, 1), Write(4, 2), Write(8, 3)])
        assert e.value.op == "write burst of 3" and e.value.response == "slverr"
        with pytest.raises(VpldError, match="strobe"):
            bus.execute([Write(0x40, 1, 0x1F)])
        with pytest.raises(VpldError, match="s_axi_rvalid"):  # a handshake that does not come: named, not a hang
            BfmBus(proc, "axi", handshake_timeout=1).execute([Read(0)])


def test_crash_and_timeout_become_errors():
    """A dead harness and a batch past its deadline are VpldErrors that say so, never a hang."""
    from vpld_hw.cosim.bfm import BfmBus, BfmProcess, build_bfm

    arch = resolve("hexapod-5-5")
    with open_evaluator(arch, "ehw-sim", bus="avalon", model="all") as ev:
        os.kill(ev.harness.pid, signal.SIGKILL)
        with pytest.raises(VpldError, match="went away.*SIGKILL"):
            ev.evaluate(random_population(arch, 2, np.random.default_rng(0)), np.zeros((1, arch.inputs)))
    with BfmProcess(build_bfm(arch, "all"), timeout=1.0) as proc:
        with pytest.raises(VpldError, match="did not answer the batch within 1 s"):
            BfmBus(proc, "pio").execute([Wait(4_000_000_000)])


def test_fast_master_bad_input():
    arch = resolve("hexapod-5-5")
    with pytest.raises(VpldError, match="master"):
        open_evaluator(arch, "ehw-sim", master="turbo").__enter__()
    with pytest.raises(VpldError, match="driver"):
        open_evaluator(arch, "ehw-sim", driver="axi-lite", master="fast").__enter__()


EHW_COMMANDS = [
    ["evolve", "hexapod", "--controller", "vpld", "--out", "o"],
    ["evolve", "nav2wd", "--task", "oa", "--controller", "dvpld", "--out", "o"],
    ["evolve", "charrec", "--controller", "dvpld", "--out", "o"],
    ["evolve", "melanoma", "--controller", "dvpld", "--out", "o"],
    ["evolve", "example", "--out", "o"],
    ["validate", "nav2wd", "--genome", "g.json", "--out", "o"],
    ["validate", "charrec", "--controller", "dvpld", "--genome", "g.json", "--out", "o"],
    ["compare", "hexapod", "--out", "o"],
    ["cosim", "check", "hexapod-5-5"],
]


@pytest.mark.parametrize("argv", EHW_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_every_ehw_sim_command_takes_the_master_option(argv):
    from vpld_hw.cli import build_parser
    from vpld_hw.cli.common import EHW_MASTERS
    from vpld_hw.cosim.ehw import MASTERS

    assert EHW_MASTERS == MASTERS
    parser = build_parser()
    assert parser.parse_args(argv).ehw_master is None  # the default: $VPLD_HW_EHW_MASTER or fast
    assert parser.parse_args([*argv, "--ehw-master", "cocotb"]).ehw_master == "cocotb"
    with pytest.raises(SystemExit):
        parser.parse_args([*argv, "--ehw-master", "turbo"])


@pytest.mark.parametrize("name,bus", [("hexapod-5-5", "axi"), ("nav2wd-oa-f", "pio"), ("charrec-d-52-78", "avalon")])
def test_one_batch_per_evaluation_holds_the_same_ops(name, bus):
    """p_evaluate puts every configuration into one batch, the shared vectors' ops made once: exactly
    the ops p_evaluate_grouped makes one configuration at a time on its own copy of the vectors."""
    from vpld_hw.driver.vpld import VpldProtocol

    arch = resolve(name)
    rng = np.random.default_rng(1)
    configs = random_population(arch, 7, rng)
    configs[3] = configs[2]  # an unchanged configuration: no CBS writes, no commit, no wait
    if arch.datatype == "digital":
        x = rng.integers(0, 2, (5, arch.inputs))
        x[2] = x[1]  # an unchanged vector: no input writes
    else:
        x = rng.integers(-2000, 2000, (5, arch.inputs))
        x[2, 1:] = x[1, 1:]
    rm = regmap_mod.build(arch, bus).to_json()
    for cache in (True, False):
        batches = []
        for proc in (VpldProtocol(rm, cache=cache).p_evaluate(configs, x),
                     VpldProtocol(rm, cache=cache).p_evaluate_grouped(configs, np.stack([x] * len(configs)))):
            batches.append(next(proc))
            proc.close()
        assert batches[0] == batches[1] and len(batches[0]) > 7 * 5


def test_cost_log_keeps_its_sums_whatever_the_caller_does():
    from vpld_hw.cosim.ehw import CostLog, EhwCost

    def cost(n):
        return EhwCost("ehw-sim", "axi", n, n, n, n, n, n, n, 0.5 * n, 0.25 * n, 0.125 * n)

    log = CostLog()
    for n in (1, 2, 3):
        log.append(cost(n))
    assert log.sums()["configs"] == 6 and log.sums()["wall_s"] == 0.75
    log.clear()
    log.append(cost(5))
    assert log.sums()["cycles"] == 5
    del log[0]
    log += [cost(2), cost(4)]
    log.pop()
    assert log.sums() == {k: getattr(cost(2), k) for k in CostLog.KEYS}
