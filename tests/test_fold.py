"""``[hardware] fold = N``: the folded (time-multiplexed) core (issue 20, vpld_hw.gen.fold).

N physical FABs evaluate every layer's FABs over ``ceil(FABs / N)`` clocks each; the values
stay those of the soft models (SoftVPLD, the bit-exact FixedVPLD), only when they appear
changes: LATENCY clocks after a start (the register file's IN write or commit, a PIO input
change), reported in the LATENCY register, regmap.json, the C header and the driver.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from vpld_hw.arch import Architecture, resolve, shipped
from vpld_hw.cbs import CBS
from vpld_hw.errors import VpldError
from vpld_hw.fixed import FixedVPLD
from vpld_hw.gen.faults import KINDS, Fault
from vpld_hw.soft import SoftVPLD

needs_cxx = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")


def _arch(fold: int, table: str = "logic32", stages: int = 0, layers=(3, 4, 2), replicate: int = 0) -> Architecture:
    hw: dict = {"fold": fold}
    if table.startswith("arith"):
        hw["qformat"] = "Q4.11"
    if stages:
        hw["fe_stages"] = stages
    if replicate:
        hw["replicate"] = replicate
    return Architecture.build("tiny-fold", 5, list(layers), table, hardware=hw)


# ----------------------------------------------------------------------------- the option


def test_option_latency_and_hashes():
    base = Architecture.build("tiny-fold", 5, [3, 4, 2], "logic32")
    for fold, steps in ((1, (3, 4, 2)), (2, (2, 2, 1)), (3, (1, 2, 1)), (4, (1, 1, 1))):
        a = _arch(fold)
        assert a.hardware.steps(a.layers) == steps
        assert a.latency == 1 + sum(steps) == a.clocks_per_vector  # a fetch clock, then the steps; one vector at a time
        assert a.summary()["hardware"]["fold"] == fold and a.summary()["hardware"]["latency"] == a.latency
        assert a.hash == base.hash and a.hw_hash != base.hw_hash  # same function and CBS files, another EHW
    # the FE pipeline drains before the next layer reads: S more clocks per layer
    f = _arch(2, "arith21-clamp2", stages=3)
    assert f.latency == 1 + (2 + 3) + (2 + 3) + (1 + 3)
    d = _arch(2, stages=1)  # a digital FE's register after its multiplexers: one clock per layer
    assert d.latency == 1 + (2 + 1) + (2 + 1) + (1 + 1) and d.hardware.canonical()["fe_stages"] == 1
    assert Architecture.build("tiny-fold", 5, [3, 4, 2], "logic32", hardware={"fe_stages": 1}).latency == 3 * 2
    # unfolded: one vector per clock, and the option absent from the identity when 0
    assert base.clocks_per_vector == 1 and "fold" not in base.hardware.canonical()


@pytest.mark.parametrize("hw, match", [
    ({"fold": 5}, r"hardware\.fold = 5: expected an integer 0\.\.4"),
    ({"fold": -1}, r"hardware\.fold = -1"),
    ({"fold": "2"}, r"hardware\.fold = '?2'?"),
    ({"fold": True}, r"hardware\.fold = True"),
    ({"fold": 2, "pipeline": "combinational"}, r"hardware\.fold = 2.*pipeline"),
    # a digital FE takes one register between its multiplexers and its LUT, and only with the layer registers
    ({"fold": 2, "fe_stages": 2}, r"hardware\.fe_stages = 2: .*expected 0 or 1"),
    ({"fe_stages": True}, r"hardware\.fe_stages = True"),
    ({"fe_stages": 1, "pipeline": "combinational"}, r"hardware\.fe_stages = 1.*pipeline"),
    # register replication: copies of a folded core's select fields, at most one per bit of a signal
    ({"replicate": 1}, r"hardware\.replicate = 1: register replication .*: expected 0 without hardware\.fold"),
    ({"fold": 2, "replicate": 2}, r"hardware\.replicate = 2: expected an integer 0\.\.1: .* 1-bit signal"),
    ({"fold": 2, "replicate": 17, "qformat": "Q4.11"}, r"hardware\.replicate = 17: expected an integer 0\.\.16"),
    ({"fold": 2, "replicate": True}, r"hardware\.replicate = True"),
])
def test_option_bad_values(hw, match):
    table = "arith21-clamp2" if "qformat" in hw else "logic32"
    with pytest.raises(VpldError, match=match):
        Architecture.build("tiny-fold", 5, [3, 4, 2], table, hardware=hw)


def test_replicate_changes_the_ehw_not_the_function():
    a, r = _arch(2, "arith21-clamp2", 2), _arch(2, "arith21-clamp2", 2, replicate=4)
    assert r.hash == a.hash and r.hw_hash != a.hw_hash and r.latency == a.latency
    assert "replicate" not in a.hardware.canonical() and r.hardware.canonical()["replicate"] == 4
    assert r.summary()["hardware"]["replicate"] == 4
    assert r.hardware.unfolded().replicate == 0  # a frozen export has no physical FABs to replicate for


# ----------------------------------------------------------------------------- the core, simulated


def _run(arch: Architecture, cfgs, x, wait: int, restart_with=None):
    """Per configuration and vector: the inputs and a start pulse in one clock, then ``wait`` clocks,
    then the outputs. ``restart_with``: another vector put in (with a second start) two clocks into each
    sequence, whose answer is then expected ``wait`` clocks after that second start."""
    from amaranth.sim import Simulator

    from vpld_hw.gen.fold import FoldedCore

    dut = FoldedCore(arch)
    w = arch.hardware.word_bits
    mask = (1 << w) - 1

    def pack(v):
        return sum((int(a) & mask) << (w * i) for i, a in enumerate(v))

    def unpack(v):
        vals = [(v >> (w * i)) & mask for i in range(arch.outputs)]
        return [c - (1 << w) if arch.hardware.fixed and c >> (w - 1) else c for c in vals]

    got = []

    async def bench(ctx):
        for c in cfgs:
            ctx.set(dut.cbs, c.pack())
            outs = []
            for v in x:
                ctx.set(dut.x, pack(v))
                ctx.set(dut.start, 1)
                await ctx.tick()
                ctx.set(dut.start, 0)
                if restart_with is not None:
                    await ctx.tick().repeat(2)
                    ctx.set(dut.x, pack(restart_with))
                    ctx.set(dut.start, 1)
                    await ctx.tick()
                    ctx.set(dut.start, 0)
                await ctx.tick().repeat(wait)
                outs.append(unpack(ctx.get(dut.y)))
            got.append(outs)

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return np.array(got)


def _want(arch: Architecture, cfgs, x) -> np.ndarray:
    model = FixedVPLD(arch) if arch.hardware.fixed else SoftVPLD(arch)
    return model.evaluate(np.stack([c.flat for c in cfgs]), x)


def _inputs(arch: Architecture, rng, n: int) -> np.ndarray:
    if not arch.hardware.fixed:
        return rng.integers(0, 2, size=(n, arch.inputs))
    w = arch.hardware.word_bits
    x = rng.integers(-(1 << (w - 1)), 1 << (w - 1), size=(n, arch.inputs))
    x[0], x[1] = (1 << (w - 1)) - 1, -(1 << (w - 1))  # the saturation corners
    x[2:4] //= 1 << 10  # small values: products that do not saturate
    return x


SHIPPED_FOLDED = sorted(n for n in shipped() if resolve(n).hardware.fold)


@pytest.mark.parametrize("name", SHIPPED_FOLDED)
def test_every_shipped_folded_core_equals_its_soft_model(name):
    """As shipped (fold = 4, the deepest fe_stages): the layers' mux fields land in the physical FABs'
    one signal vector at their layer's place, whatever the field widths (nav2wd-lf-f's 2-bit layer-1
    fields once came out 3 bits wide and shifted every later field)."""
    arch = resolve(name)
    rng = np.random.default_rng(7)
    cfgs = [CBS.random(arch, rng) for _ in range(3)]
    x = _inputs(arch, rng, 5)
    got = _run(arch, cfgs, x, arch.latency)
    assert (got == _want(arch, cfgs, x)).all()


@pytest.mark.parametrize("fold, table, stages, replicate", [
    (1, "logic32", 0, 0), (2, "logic32", 0, 0), (4, "logic32", 0, 0), (2, "logic32", 1, 0), (1, "logic32", 1, 0),
    (2, "arith21-clamp2", 0, 0), (3, "arith21-clamp2", 3, 0), (2, "arith21-sigmoid", 6, 0), (1, "arith21-relu", 2, 0),
    # replicate: the step token with 1, 3 (uneven shares of the 16 bits) or 16 select copies (one per bit)
    (2, "logic32", 1, 1), (1, "arith21-relu", 2, 3), (2, "arith21-clamp2", 0, 16),
])
def test_folded_core_equals_soft_model_at_exactly_its_latency(fold, table, stages, replicate):
    """Bit-identical to the soft model LATENCY clocks after the start and not one clock earlier
    (then some outputs still belong to the previous vector): the latency is what is reported."""
    arch = _arch(fold, table, stages, replicate=replicate)
    rng = np.random.default_rng(fold * 10 + stages)
    cfgs = [CBS.random(arch, rng) for _ in range(4)]
    x = _inputs(arch, rng, 6)
    want = _want(arch, cfgs, x)
    got = _run(arch, cfgs, x, arch.latency)
    assert got.shape == want.shape and (got == want).all()
    early = _run(arch, cfgs, x, arch.latency - 1)
    assert (early != want).any()


@pytest.mark.parametrize("table, stages, replicate", [("logic32", 0, 0), ("logic32", 1, 0), ("arith21-clamp2", 2, 0),
                                                     ("arith21-clamp2", 2, 4)])
def test_a_start_during_a_sequence_restarts_it(table, stages, replicate):
    """A new input written while a sequence runs (the register file's next IN write) restarts it: the
    outputs answer the new input LATENCY clocks after the second start, nothing of the first is left
    (with replicate, the step token starts over as the counter does)."""
    arch = _arch(2, table, stages, replicate=replicate)
    rng = np.random.default_rng(3)
    cfgs = [CBS.random(arch, rng) for _ in range(3)]
    x = _inputs(arch, rng, 3)
    second = _inputs(arch, np.random.default_rng(4), 5)[4]
    want = _want(arch, cfgs, np.repeat(second[None], len(x), axis=0))
    assert (_run(arch, cfgs, x, arch.latency, restart_with=second) == want).all()


def test_schedule_covers_every_fab_once():
    from vpld_hw.gen.fold import schedule

    for fold, stages in ((1, 0), (3, 0), (2, 4)):
        arch = _arch(fold, "arith21-clamp2" if stages else "logic32", stages)
        steps = schedule(arch)
        assert len(steps) == arch.latency
        written = [(l, i) for st in steps for l, i, _ in st.writes]
        assert sorted(written) == [(l, i) for l, n in enumerate(arch.layers) for i in range(n)]
        # a layer is read only after the last result of the layer before it is written
        done_at = {(l, i): k for k, st in enumerate(steps) for l, i, _ in st.writes}
        for k, st in enumerate(steps):
            if st.layer:
                assert all(done_at[(st.layer - 1, i)] < k for i in range(arch.layers[st.layer - 1]))


# ----------------------------------------------------------------------------- generated files


def test_generated_files_report_latency_and_fold(tmp_path):
    from vpld_hw.gen.emit import generate

    arch = _arch(2, "arith21-clamp2", stages=2)
    generate(arch, tmp_path / "g", bus="axi")
    rm = json.loads((tmp_path / "g" / "regmap.json").read_text())
    assert rm["latency"] == arch.latency == 1 + (2 + 2) + (2 + 2) + (1 + 2) and rm["fold"] == 2 and rm["clocks_per_vector"] == arch.latency
    assert rm["hw_hash"] == arch.hw_hash
    reg = next(r for r in rm["registers"] if r["name"] == "LATENCY")
    assert reg["reset"] == arch.latency
    header = next((tmp_path / "g").glob("*_regmap.h")).read_text()
    assert f"_ID_LATENCY 0x{arch.latency:08X}u" in header
    verilog = next((tmp_path / "g").glob("*.v")).read_text()
    assert verilog.count("fe_sel1") >= 2  # the FE code travels down each physical FAB's FE pipeline


def test_folding_shrinks_the_core():
    """What the fold is for: fewer FEs. The multipliers (RTLIL ``$mul`` cells) of the bare core, folded
    to 2 physical FABs against 12 FABs unfolded: 2 FEs' shared multipliers instead of 12's."""
    from amaranth.back import rtlil

    from vpld_hw.fe import multiplier_slots
    from vpld_hw.gen.top import core_of

    def muls(fold):
        hw = {"qformat": "Q4.11", **({"fold": fold} if fold else {})}
        arch = Architecture.build("tiny-fold", 5, [6, 6], "arith21-clamp2", hardware=hw)
        return rtlil.convert(core_of(arch), name="core").count("cell $mul ")

    per_fe = muls(0) // 12
    assert per_fe >= multiplier_slots(Architecture.build("t", 5, [1], "arith21-clamp2").table)
    assert muls(0) == 12 * per_fe and muls(2) == 2 * per_fe


# ----------------------------------------------------------------------------- through the buses


@needs_cxx
@pytest.mark.parametrize("table, stages", [("logic32", 0), ("arith21-sigmoid", 3)])
def test_cosim_check_through_every_bus(table, stages):
    """`cosim check` through AXI, Avalon-MM and PIO (the driver waits the regmap's LATENCY, the bus holds
    reads while the sequence runs): zero mismatches, full directed coverage; the LATENCY register."""
    from vpld_hw.cosim.check import check
    from vpld_hw.cosim.ehw import EhwSimEvaluator

    arch = _arch(2, table, stages)
    with EhwSimEvaluator(arch, bus="axi", model="all") as ev:
        assert ev.identity["LATENCY"] == arch.latency
    for bus in ("axi", "avalon", "pio"):
        rep = check(arch, bus=bus, vectors=1500, seed=3, per_config=4, model="all")
        assert rep["mismatches"] == 0, (bus, rep.get("first_mismatch"))
        assert rep["coverage"]["fe_functions"]["fraction"] == 1.0
        assert rep["coverage"]["mux_values"]["fraction"] == 1.0


MUTANTS = [Fault("fe-swap", layer=1, fab=2, a=0, b=3), Fault("mux-off-by-one", layer=0, fab=2, mux=1),
           Fault("cbs-stuck0", bit=20), Fault("wrong-fab", layer=1, fab=3)]
WHERE = {"fe-swap": (2, 2, "fe"), "mux-off-by-one": (1, 2, "m1"), "cbs-stuck0": (1, 1, "m1"),
         "wrong-fab": (2, 3, "out")}


def test_every_fault_kind_is_covered():
    assert sorted(f.kind for f in MUTANTS) == sorted(KINDS)


@needs_cxx
@pytest.mark.parametrize("table, stages", [("logic32", 0), ("logic32", 1), ("arith21-clamp2", 2)])
@pytest.mark.parametrize("fault", MUTANTS, ids=lambda f: f.kind)
def test_mutation_is_caught_and_located(fault, table, stages):
    """The checker catches each injected fault in the folded core, and the diagnosis (the probe: each
    FAB's mux outputs held from its clock, its FE output in the store) names the place."""
    from vpld_hw.cosim.check import check

    rep = check(_arch(2, table, stages), bus="axi", vectors=600, seed=2, per_config=4, model="all", fault=fault)
    assert rep["mismatches"] > 0
    d = rep["first_mismatch"]["diagnosis"]
    assert (d["layer"], d["fab"], d["field"]) == WHERE[fault.kind], d["message"]


@needs_cxx
def test_replicated_core_checked_and_a_mutant_located():
    """The Verilog of a replicated folded core (4 select copies, the step token) through Verilator and
    the AXI bus: no mismatch with every model, full coverage; a mux fault, which reaches the FAB through
    every copy, is caught and named."""
    from vpld_hw.cosim.check import check

    arch = _arch(2, "arith21-clamp2", 2, replicate=4)
    rep = check(arch, bus="axi", vectors=1500, seed=3, per_config=4, model="all")
    assert rep["mismatches"] == 0, rep.get("first_mismatch")
    assert rep["coverage"]["mux_values"]["fraction"] == 1.0 and rep["coverage"]["fe_functions"]["fraction"] == 1.0
    fault = MUTANTS[1]
    rep = check(arch, bus="axi", vectors=600, seed=2, per_config=4, model="all", fault=fault)
    assert rep["mismatches"] > 0
    d = rep["first_mismatch"]["diagnosis"]
    assert (d["layer"], d["fab"], d["field"]) == WHERE[fault.kind], d["message"]


def test_replicated_select_copies_survive_synthesis(preserved_ffs):
    """Yosys merges equal flip-flops; the copies marked preserve are kept (vpld_hw.gen.synth.keep_preserved),
    so the estimate and the routing see them: without the mark the same Verilog loses the copies."""
    from vpld_hw.gen.emit import verilog
    from vpld_hw.gen.fold import signals

    arch = _arch(2, "arith21-clamp2", 2, replicate=4)
    top, text = verilog(arch, "axi")
    kept_ffs, plain_ffs = preserved_ffs(text, top)
    _, _, wide = signals(arch)
    copies = arch.hardware.fold * (arch.hardware.replicate - 1) * arch.muxes * wide
    # Within one copy's bits either way: the kept copies change what Yosys does with the flip-flops
    # around them (the first copy's bits, merged with one another or not). Measured: 102 for 96 copies,
    # and 94 after a dead signal elsewhere was removed (2026-12-25); copies lost would give about 0.
    first = arch.hardware.fold * arch.muxes * wide
    assert copies - first < kept_ffs - plain_ffs < copies + first, (kept_ffs, plain_ffs, copies)


@needs_cxx
def test_ehw_sim_evolution_identical_to_soft(tmp_path):
    """The GA with the folded EHW in its loop (the example task's VPLD 8-5 folded to 3 physical FABs,
    through the CLI and the fast bus master): the same runs as on the soft VPLD."""
    from vpld_hw.cli import main

    src = resolve("example-8-5").source
    text = open(src).read().replace('name = "example-8-5"', 'name = "example-8-5-fold3"') + "\n[hardware]\nfold = 3\n"
    arch_file = tmp_path / "example-8-5-fold3.toml"
    arch_file.write_text(text)
    assert resolve(arch_file).hardware.fold == 3
    argv = ["evolve", "example", "--arch", str(arch_file), "--runs", "2", "--generations", "4", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "soft")]) == 0
    assert main([*argv, "--backend", "ehw-sim", "--out", str(tmp_path / "ehw")]) == 0

    def runs(out):
        data = json.loads((out / "results.json").read_text())
        return [{k: v for k, v in r.items() if k != "counts" and "seconds" not in k} for r in data["runs"]], data

    soft, _ = runs(tmp_path / "soft")
    ehw, data = runs(tmp_path / "ehw")
    assert ehw == soft
    assert data["runs"][0]["counts"]["cycles"] > 0


# ----------------------------------------------------------------------------- proof


@pytest.mark.parametrize("stages, replicate", [(0, 0), (1, 0), (1, 1)])
def test_folded_digital_core_proven_and_every_mutant_refuted(stages, replicate):
    """From any state of the core's registers (with replicate, any bits in the step token: an earlier
    sequence's token runs ahead of the new one), a start gives the reference's outputs LATENCY later."""
    from vpld_hw.formal.prove import prove

    arch = _arch(2, stages=stages, replicate=replicate)
    rep = prove(arch, cache=False)
    (p,) = rep["proofs"]
    assert rep["proven"] and p["status"] == "proven", rep
    assert "2^129" in p["scope"] and "any state" in p["scope"] and p["steps"] == arch.latency + 2
    for fault in MUTANTS:
        bad = prove(arch, fault=fault, cache=False)
        assert not bad["proven"] and bad["proofs"][0]["status"] == "counterexample", fault
        m = bad["first_mismatch"]
        assert m["replayable"] and m["software"] == m["reference"] != m["hardware"], fault


def test_frozen_export_of_a_folded_architecture_proven():
    from vpld_hw.formal.prove import prove

    arch = _arch(2)
    rep = prove(arch, core=False, freeze=CBS.random(arch, np.random.default_rng(1)), cache=False)
    assert rep["proven"], rep


@pytest.mark.parametrize("bus", ["pio", pytest.param("axi", marks=pytest.mark.slow),
                                 pytest.param("avalon", marks=pytest.mark.slow)])
def test_folded_bus_top_proven_end_to_end_and_a_mutant_refuted(bus):
    """The bus top with its folded core inside against the reference (the start pulse comes from the
    top's own IN writes, commit or PIO input change), over the driver's sequence; a wrong-fab mutant
    fails it."""
    from vpld_hw.formal.prove import prove

    arch = _arch(2)
    rep = prove(arch, core=False, buses=[bus], bus_mode="end-to-end", cache=False)
    assert rep["proven"], rep
    bad = prove(arch, core=False, buses=[bus], bus_mode="end-to-end", cache=False, fault=MUTANTS[3])
    assert not bad["proven"] and bad["proofs"][0]["status"] == "counterexample"


@pytest.mark.parametrize("kwargs, field", [({"core": True}, "hardware.fold"),
                                           ({"core": False, "buses": ["axi"]}, "--bus-mode")])
def test_prove_refuses_what_it_cannot_claim(kwargs, field):
    from vpld_hw.formal.prove import prove

    arch = _arch(2, "arith21-clamp2") if field == "hardware.fold" else _arch(2)
    with pytest.raises(VpldError, match=field.replace(".", r"\.")):
        prove(arch, cache=False, **kwargs)
