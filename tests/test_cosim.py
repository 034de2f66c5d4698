"""Co-simulation: the ehw-sim backend, the equivalence checker and its mutation test.

Every test drives Verilog from the generator, built by Verilator, through the
real bus protocol from cocotb, and compares with the software VPLD.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from vpld_hw.arch import resolve, shipped
from vpld_hw.backends import BUSES, open_evaluator, reference_backend
from vpld_hw.cbs import random_population
from vpld_hw.cosim.check import check, coverage, plan
from vpld_hw.errors import VpldError
from vpld_hw.gen.faults import Fault

pytestmark = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")


def _inputs(arch, rng, n):
    if arch.datatype == "digital":
        return rng.integers(0, 2, (n, arch.inputs))
    return rng.uniform(-3, 3, (n, arch.inputs))  # beyond Q4.11's range too: saturation is part of the contract


@pytest.mark.parametrize("name,bus", [("hexapod-5-5", "axi"), ("melanoma-f-16-3", "avalon")])
def test_ehw_sim_batch_equals_soft(name, bus):
    arch = resolve(name)
    rng = np.random.default_rng(3)
    configs = random_population(arch, 12, rng)
    x = _inputs(arch, rng, 7)
    with open_evaluator(arch, reference_backend(arch)) as soft:
        want = soft.evaluate(configs, x)
    with open_evaluator(arch, "ehw-sim", bus=bus) as ev:  # the multi-bus model (tests/conftest.py)
        got = ev.evaluate(configs, x)
        again = ev.evaluate(configs[:3], x)  # registers carry over between requests
        pairs = ev.evaluate_pairs(configs[:7], x)
        cost = ev.calls[0]
    assert got.dtype == want.dtype and np.array_equal(got, want)
    assert np.array_equal(again, want[:3])
    assert np.array_equal(pairs, want[np.arange(7), np.arange(7)])
    # what the evaluation cost: every configuration committed, one OUT read per vector at least
    assert cost.configs == 12 and cost.vectors == 7 and cost.commits == 12
    assert cost.bus_reads >= 12 * 7 and cost.bus_writes > 12 and cost.cycles > cost.bus_reads


@pytest.mark.parametrize("bus", BUSES)
def test_driver_operations_one_by_one(bus):
    """write CBS, commit, write inputs, read outputs, identification: the board driver's calls."""
    from vpld_hw.cbs import CBS

    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(8)
    a, b = CBS.random(arch, rng), CBS.random(arch, rng)
    x = rng.integers(0, 2, (3, 16))
    with open_evaluator(arch, "soft") as soft, open_evaluator(arch, "ehw-sim", bus=bus) as ev:
        ids = ev.call("check_identity")
        assert ids["ARCH_HASH"] == int(arch.hw_hash[:8], 16)
        ev.call("write_cbs", a.words(32))
        ev.call("commit")
        ev.call("write_cbs", b.words(32))  # shadow only: the outputs still follow a
        for v in x:
            ev.call("write_inputs", v)
            assert ev.call("read_outputs").tolist() == soft.evaluate(a.flat, v[None])[0, 0].tolist()
        ev.call("commit")
        assert ev.call("read_outputs").tolist() == soft.evaluate(b.flat, x[-1:])[0, 0].tolist()
        with pytest.raises(VpldError, match="cbs"):
            ev.call("write_cbs", [1, 2])  # too few words: refused by the driver, the simulator keeps serving
        assert ev.call("evaluate_one", a.words(32), x[0]).tolist() == soft.evaluate(a.flat, x[:1])[0, 0].tolist()


def test_cocotbext_axi_lite_master_agrees():
    """cocotbext-axi's AXI-Lite master, a third-party client of our AXI slave."""
    arch = resolve("hexapod-5-5")
    rng = np.random.default_rng(5)
    configs = random_population(arch, 4, rng)
    x = _inputs(arch, rng, 5)
    with open_evaluator(arch, "soft") as soft, open_evaluator(arch, "ehw-sim", bus="axi", driver="axi-lite") as ev:
        assert ev.identity["MAGIC"] == 0x56504C44
        assert np.array_equal(ev.evaluate(configs, x), soft.evaluate(configs, x))


def test_ehw_sim_bad_input():
    arch = resolve("hexapod-5-5")
    with pytest.raises(VpldError, match="driver"):
        open_evaluator(arch, "ehw-sim", bus="avalon", driver="axi-lite").__enter__()
    with open_evaluator(arch, "ehw-sim", bus="pio") as ev:
        with pytest.raises(VpldError, match=r"inputs\.shape"):
            ev.evaluate(random_population(arch, 1, np.random.default_rng(0)), np.zeros((2, 3)))
        bad = random_population(arch, 1, np.random.default_rng(0))
        bad[0, 0, 0] = 99  # does not fit a 4-bit mux field
        with pytest.raises(VpldError, match=r"configs\[0\]\[0\]\[0\]"):
            ev.evaluate(bad, np.zeros((1, 16)))
        # the simulator survives bad requests
        ok = random_population(arch, 2, np.random.default_rng(1))
        with open_evaluator(arch, "soft") as soft:
            assert np.array_equal(ev.evaluate(ok, np.ones((1, 16))), soft.evaluate(ok, np.ones((1, 16))))


def test_plan_directed_coverage_is_complete():
    for name in ("hexapod-8-8-8-8-5", "nav2wd-oa-f", "charrec-d-52-78"):
        arch = resolve(name)
        p = plan(arch, 100, seed=0)
        cov = coverage(arch, p.configs[[i for i, k in enumerate(p.kinds) if k != "random"]])
        assert cov["fe_functions"]["fraction"] == 1.0
        assert cov["mux_values"]["fraction"] == 1.0
        assert cov["fe_out_of_range_codes"]["fraction"] == 1.0
        assert "all-zero" in p.kinds and "all-one" in p.kinds
        assert p.inputs.shape == (len(p.configs), 10, arch.inputs)


# The default run checks a representative set: digital shallow, deep and wide, float small and
# medium, every task (the models the tasks' own ehw-sim tests build anyway). The other shipped
# architectures -- most Verilator build time, charrec-f-52-78 alone several minutes -- run with -m slow.
_COSIM_DEFAULT = {"example-8-5", "hexapod-5-5", "hexapod-8-8-8-8-5", "nav2wd-oa-d", "nav2wd-lf-f",
                  "melanoma-d-16-9", "melanoma-f-16-3", "charrec-d-52-78"}


@pytest.mark.parametrize("name", [n if n in _COSIM_DEFAULT else pytest.param(n, marks=pytest.mark.slow)
                                  for n in sorted(shipped())])
def test_check_every_architecture_on_every_bus(name):
    """The done-when of the co-simulation issue, short: zero mismatches, full directed coverage.

    One Verilator model holds the EHW behind each bus (gen.top.MultiBusEHW),
    so an architecture costs one C++ build for its three buses.
    """
    arch = resolve(name)
    # Through the fast bus master (the default) 10^4 vectors per bus cost about a second; the
    # builds are the test's time. charrec-f-52-78 (130 fixed-point FABs) costs about a
    # millisecond per simulated clock and ~300 clocks per vector: 2,000 vectors, one per configuration.
    per_config, vectors = (1, 2_000) if arch.hardware.fixed and arch.n_fabs > 64 else (4, 10_000)
    for bus in BUSES:
        rep = check(arch, bus=bus, vectors=vectors, seed=11, per_config=per_config, model="all")
        assert rep["mismatches"] == 0, (bus, rep.get("first_mismatch"))
        assert rep["vectors"] >= vectors and rep["vectors_per_second"] > 0
        assert rep["coverage"]["fe_functions"]["fraction"] == 1.0
        assert rep["coverage"]["mux_values"]["fraction"] == 1.0


# The mutation test: a checker that never fails is worthless. Each fault is a
# deliberate bug built into the Verilog; the checker must report it, and its
# trace must name the place where it was put.
MUTANTS = [
    (Fault("fe-swap", layer=0, fab=1, a=0, b=3), (1, 1, "fe")),
    (Fault("mux-off-by-one", layer=0, fab=2, mux=1), (1, 2, "m1")),
    (Fault("cbs-stuck0", bit=37), (1, 1, "fe")),  # bit 37: FAB 1 of layer 1 (21 bits each), FE field bit 0
    (Fault("wrong-fab", layer=0, fab=3), (1, 3, "out")),
    (Fault("mux-off-by-one", layer=1, fab=4, mux=3), (2, 4, "m3")),
]


@pytest.mark.parametrize("fault,where", MUTANTS, ids=[f.describe() for f, _ in MUTANTS])
def test_mutation_every_injected_fault_is_caught(fault, where, tmp_path):
    arch = resolve("hexapod-5-5")
    wave_dir = tmp_path / "waves" if fault.kind == "fe-swap" else None
    rep = check(arch, bus="axi", vectors=600, seed=2, fault=fault, wave_dir=wave_dir)
    assert rep["mismatches"] > 0
    d = rep["first_mismatch"]["diagnosis"]
    assert (d["layer"], d["fab"], d["field"]) == where, d["message"]
    if wave_dir is not None:  # the failing vectors as waveforms: the core's trace and the bus transactions
        for key in ("wave", "bus_wave"):
            path = d["wave"] if key == "wave" else rep["first_mismatch"]["bus_wave"]
            with open(path, "rb") as fh:
                assert len(fh.read()) > 1000


def test_cli_check(cli, tmp_path):
    out = tmp_path / "check.json"
    code, text, err = cli("cosim", "check", "hexapod-5-5", "--bus", "axi", "--vectors", "300", "--seed", "4",
                          "--json", out)
    assert code == 0, err
    data = json.loads(out.read_text())
    for key in ("vectors", "mismatches", "vectors_per_second", "coverage"):
        assert key in data
    assert data["mismatches"] == 0 and data["bus"] == "axi" and "mismatches" in text

    bad = tmp_path / "bad.json"
    code, text, err = cli("cosim", "check", "hexapod-5-5", "--vectors", "300", "--json", bad,
                          "--fault", "wrong-fab,layer=0,fab=0")
    assert code == 1
    assert "FIRST MISMATCH" in text and "layer 1, FAB 0" in text
    assert json.loads(bad.read_text())["mismatches"] > 0


@pytest.mark.parametrize("args,field", [
    (["--vectors", "0"], "--vectors"),
    (["--bus", "usb"], "--bus"),
    (["--fault", "melt"], "--fault"),
    (["--fault", "fe-swap,layer=x"], "--fault"),
    (["--fault", "fe-swap,layer=7"], "fault.layer"),
    (["--bus", "avalon", "--driver", "axi-lite"], "driver"),
])
def test_cli_check_bad_input(cli, tmp_path, args, field):
    code, _, err = cli("cosim", "check", "hexapod-5-5", "--json", tmp_path / "x.json", *args)
    assert code == 2 and field in err
    assert not (tmp_path / "x.json").exists()


def test_missing_compiler_is_named(monkeypatch, tmp_path):
    from vpld_hw.cosim.runner import build

    monkeypatch.setenv("PATH", str(tmp_path))  # no g++, no make
    with pytest.raises(VpldError) as e:
        build(resolve("hexapod-5-5"), "axi")
    assert e.value.field == "toolchain" and "g++" in str(e.value) and "make" in str(e.value)
