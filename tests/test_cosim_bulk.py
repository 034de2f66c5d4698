"""Bulk co-simulation (Verilator C++ harness) and the divergence diagnosis.

The builds are cached (``cache_dir("verilator-bulk")``); from an empty cache
this file builds six cores: hexapod-5-5, a small combinational fixed-point
core, and four faulty hexapod-5-5 cores (the mutation test; a fifth, a
wrong wire to the core outputs, runs with ``-m slow``).
"""

from __future__ import annotations

import json
import shutil

from pathlib import Path

import numpy as np
import pytest

from vpld_hw.arch import Architecture, resolve
from vpld_hw.cbs import CBS
from vpld_hw.cosim import bulk
from vpld_hw.errors import VpldError
from vpld_hw.fixed import FixedVPLD
from vpld_hw.gen.faults import Fault
from vpld_hw.soft import ReferenceVPLD, SoftVPLD

needs_cxx = pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None, reason="no C++ toolchain")

HEX = "hexapod-5-5"


def small_fixed() -> Architecture:
    """A fixed-point core small enough to build in seconds, combinational (the other harness path),
    with out-of-range mux codes in both layers (5 and 3 signals) and FE codes 21..31."""
    return Architecture.build("bulk-f-3-2", 5, [3, 2], "arith21-sigmoid",
                              hardware={"pipeline": "combinational", "qformat": "Q4.11"})


def _stuck_bit(arch: Architecture) -> int:
    return int(arch.field_offsets[8, arch.muxes]) + 4  # MSB of layer 2 FAB 3's FE field


def _fault(spec, arch: Architecture) -> Fault:
    return Fault("cbs-stuck0", bit=_stuck_bit(arch)) if spec == "stuck" else spec


@pytest.fixture(scope="session")
def cores():
    """Every core the default tests use, built at once: from an empty cache the builds dominate this file."""
    hexa = resolve(HEX)
    requests = [(hexa, {}), (small_fixed(), {})]
    requests += [(hexa, {"fault": _fault(spec, hexa), "trace": True}) for spec, *_ in MUTANTS_DEFAULT]
    return bulk.build_many(requests)


# --------------------------------------------------------------------------- no build needed


def test_packing_is_the_cbs_packing():
    for name in (HEX, "example-8-5", "melanoma-f-16-3"):
        arch = resolve(name)
        cfg = bulk.random_configs(arch, 12, np.random.default_rng(1))
        offs, widths = bulk._cbs_layout(arch)
        words = bulk.pack_fields(cfg.reshape(12, -1), offs, widths, arch.cbs_bits)
        for p in range(12):
            assert words[p].tolist() == CBS.from_flat(arch, cfg[p], strict=False).words(32)
        assert np.array_equal(bulk.unpack_fields(words, offs, widths).reshape(cfg.shape), cfg)


def test_signed_codes_round_trip_through_packing():
    x = np.array([[-32768, 32767, -1, 0, 5]], dtype=np.int64)
    w = bulk.pack_fields(x, [0, 16, 32, 48, 64], [16] * 5, 80)
    assert w.shape == (1, 3) and w[0, 0] == 0x7FFF8000
    assert bulk.unpack_fields(w, [0, 16, 32, 48, 64], [16] * 5, signed=True).tolist() == x.tolist()
    rng = np.random.default_rng(0)
    for width, n in ((1, 16), (1, 70), (16, 5), (7, 9), (16, 19)):  # the fast paths equal the general one
        lo = -(1 << (width - 1)) if width > 1 else 0
        codes = rng.integers(lo, 1 << (width - 1) if width > 1 else 2, size=(33, n))
        want = bulk.pack_fields(codes, [i * width for i in range(n)], [width] * n, n * width)
        got = bulk.pack_signals(codes, width)
        assert np.array_equal(got, want)
        assert np.array_equal(bulk.unpack_signals(got, n, width, signed=width > 1), codes)


def test_random_configs_hold_out_of_range_codes():
    arch = resolve(HEX)  # layer 2: 3-bit mux fields over 5 signals
    cfg = bulk.random_configs(arch, 50, np.random.default_rng(0))
    assert (cfg[0] == 0).all() and (cfg[1] == arch.field_capacity - 1).all()
    assert (cfg[:, 5:, :4] >= 5).any()
    assert (cfg < arch.field_capacity).all()


@pytest.mark.parametrize("name", [HEX, "example-8-5", "small-fixed", "melanoma-f-16-3"])
def test_soft_signals_agree_with_the_evaluators(name):
    arch = small_fixed() if name == "small-fixed" else resolve(name)
    rng = np.random.default_rng(7)
    cfgs = bulk.random_configs(arch, 6, rng)
    x = bulk.random_inputs(arch, 300, rng)
    k = arch.muxes
    for c in cfgs:
        sig = bulk.soft_signals(arch, c, x)
        if arch.datatype == "digital":
            want = SoftVPLD(arch).evaluate(c[None], x)[0]
            if name == "example-8-5":  # and the thesis-style oracle, for out-of-range FE codes
                assert np.array_equal(ReferenceVPLD(arch).evaluate(c[None], x[:40])[0], want[:40])
        else:
            want = FixedVPLD(arch).evaluate(c[None], x)[0]
        assert np.array_equal(sig[:, arch.layer_start[-2] :, k], want)
        # layer-1 muxes read the selected input, or 0 past the last one
        for f in range(arch.layers[0]):
            for j in range(k):
                s = int(c[f, j])
                assert (sig[:, f, j] == (x[:, s] if s < arch.inputs else 0)).all()


def test_bad_input_names_the_field():
    arch = resolve(HEX)
    cfg = bulk.random_configs(arch, 2, np.random.default_rng(0))
    x = bulk.random_inputs(arch, 10, np.random.default_rng(0))

    def field(fn, *a, **kw):
        with pytest.raises(VpldError) as e:
            fn(*a, **kw)
        return e.value.field

    assert field(bulk.run_bulk, arch, cfg[:, :3], x, vectors_per_config=5) == "configs.shape"
    bad = cfg.copy()
    bad[1, 6, 2] = 8  # a 3-bit field cannot hold 8
    assert field(bulk.run_bulk, arch, bad, x, vectors_per_config=5) == "configs[1][6][2]"
    bx = x.copy()
    bx[4, 3] = 2
    assert field(bulk.run_bulk, arch, cfg, bx, vectors_per_config=5) == "x[4][3]"
    assert field(bulk.run_bulk, arch, cfg, x[:, :15], vectors_per_config=5) == "x.shape"
    assert field(bulk.run_bulk, arch, cfg, x.astype(float), vectors_per_config=5) == "x.dtype"
    assert field(bulk.run_bulk, arch, cfg, x, vectors_per_config=4) == "vectors_per_config"
    assert field(bulk.run_bulk, arch, cfg, x, vectors_per_config=5, probe=[10]) == "probe"
    assert field(bulk.run_bulk, arch, cfg, x, vectors_per_config=5, jobs=0) == "jobs"
    assert field(bulk.bulk_check, arch, 0, seed=1) == "vectors"
    assert field(bulk.bulk_check, arch, 10, seed=-1) == "seed"
    assert field(bulk.build_bulk, arch, fault=Fault("fe-swap", layer=1, fab=5)) == "fault.fab"
    assert field(bulk.soft_signals, arch, cfg, x) == "config.shape"
    fx = small_fixed()
    xs = bulk.random_inputs(fx, 3, np.random.default_rng(0))
    xs[2, 1] = 1 << 15  # one past the largest Q4.11 code
    assert field(bulk.soft_signals, fx, bulk.random_configs(fx, 1, np.random.default_rng(0))[0], xs) == "x[2][1]"


def test_missing_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(VpldError) as e:
        bulk.build_bulk(resolve(HEX))
    assert e.value.field == "toolchain" and "g++" in str(e.value)


@needs_cxx
def test_a_failing_build_is_a_clear_error_and_leaves_no_entry(monkeypatch):
    from vpld_hw.gen import emit

    arch = Architecture.build("bulk-broken", 2, [1], "logic32")
    monkeypatch.setattr(emit, "probed_core_verilog", lambda a, fault=None: ("broken", "module broken(;\n"))
    with pytest.raises(VpldError) as e:
        bulk.build_bulk(arch)
    assert e.value.field == "build" and "Verilator" in str(e.value)
    assert not list(bulk.cache_dir(bulk.CACHE).glob("bulk-broken-*"))


# --------------------------------------------------------------------------- hardware


@needs_cxx
@pytest.mark.usefixtures("cores")
def test_bulk_agrees_with_soft_vpld_on_hexapod():
    r = bulk.bulk_check(resolve(HEX), 100_000, seed=11)
    assert r["vectors"] == 100_000 and r["configs"] == 1000
    assert r["mismatches"] == 0 and r["counterexample"] is None, r["counterexample"]
    assert r["vectors_per_second"] > 0 and r["vectors_per_second_end_to_end"] > 0
    cov = r["coverage"]  # 1000 configurations, half drawn over whole fields: every code of every FAB
    assert cov["fe_codes_hit"] == cov["fe_codes"] == 10 * 32
    assert cov["mux_codes_hit"] == cov["mux_codes"] == 5 * 4 * 16 + 5 * 4 * 8
    assert r["clock_cycles"] == 100_000 + 1000 * (len(resolve(HEX).layers) - 1)  # one flush clock per configuration
    json.dumps(r)


@needs_cxx
@pytest.mark.usefixtures("cores")
def test_bulk_agrees_with_fixed_vpld_on_a_combinational_fixed_point_core():
    arch = small_fixed()
    r = bulk.bulk_check(arch, 100_000, seed=5, vectors_per_config=50)
    assert r["mismatches"] == 0 and r["counterexample"] is None, r["counterexample"]
    assert r["pipeline"] == "combinational" and r["clock_cycles"] == 100_000


@needs_cxx
@pytest.mark.usefixtures("cores")
def test_outputs_and_probes_follow_their_configuration_through_the_pipeline():
    """Per-vector results across configuration changes (incl. one with no vectors), probes in every layer."""
    arch = resolve(HEX)
    rng = np.random.default_rng(3)
    cfg = bulk.random_configs(arch, 4, rng)
    x = bulk.random_inputs(arch, 31, rng)
    counts = [10, 0, 1, 20]
    r = bulk.run_bulk(arch, cfg, x, vectors_per_config=counts, probe=range(31))
    base = 0
    for c, n in enumerate(counts):
        sig = bulk.soft_signals(arch, cfg[c], x[base : base + n])
        assert np.array_equal(r.probes[base : base + n], sig)
        assert np.array_equal(r.y[base : base + n], sig[:, 5:, 4])
        base += n
    assert len({tuple(row) for row in r.y.tolist()}) > 3  # not a constant answer
    split = bulk.run_bulk(arch, cfg, x, vectors_per_config=counts, probe=[0, 9, 10, 11, 30], jobs=3)
    assert split.jobs > 1 and np.array_equal(split.y, r.y)  # up to 3: configurations are not split
    assert np.array_equal(split.probes, r.probes[[0, 9, 10, 11, 30]])


@needs_cxx
@pytest.mark.usefixtures("cores")
def test_diagnose_on_a_sound_core_says_the_core_agrees():
    arch = resolve(HEX)
    rng = np.random.default_rng(4)
    d = bulk.diagnose(arch, bulk.random_configs(arch, 3, rng)[2], bulk.random_inputs(arch, 40, rng))
    assert d["agree"] is True and d["layer"] is None and "outside the core" in d["message"]


@needs_cxx
@pytest.mark.usefixtures("cores")
def test_bench_and_command_line(tmp_path):
    b = bulk.bench_bulk([HEX], 20_000, rebuild=False)
    row = b["results"][0]
    assert row["arch"] == HEX and row["mismatches"] == 0 and row["build_seconds_cached"] < row["build_seconds_uncached"]
    assert [run["jobs"] for run in row["runs"]] == [1, 2]
    assert row["vectors_per_second"] == row["runs"][0]["vectors_per_second"]  # one process at top level
    json.dumps(b)
    out = tmp_path / "r.json"
    assert bulk.main([HEX, "--vectors", "5000", "--seed", "2", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["vectors"] == 5000
    assert bulk.main([HEX, "--vectors", "0"]) == 2


# --------------------------------------------------------------------------- mutation test


MUTANTS_DEFAULT = [
    # (fault, expected layer (1-based), FAB, field)
    (Fault("fe-swap", layer=0, fab=1, a=0, b=4), 1, 1, "fe"),  # A <-> !A: differ on every input
    (Fault("mux-off-by-one", layer=1, fab=2, mux=0), 2, 2, "m0"),
    ("stuck", 2, 3, "fe"),
    (Fault("wrong-fab", layer=0, fab=2), 1, 2, "out"),  # seen by layer 2's muxes
]
MUTANTS = [*MUTANTS_DEFAULT,
           pytest.param(Fault("wrong-fab", layer=1, fab=3), 2, 3, "out", marks=pytest.mark.slow)]  # seen at the outputs


@needs_cxx
@pytest.mark.usefixtures("cores")
@pytest.mark.parametrize("fault,layer,fab,field", MUTANTS, ids=["fe-swap", "mux-off-by-one", "cbs-stuck0", "wrong-fab", "wrong-fab-last"])
def test_mutation_every_injected_fault_is_caught_and_located(fault, layer, fab, field, tmp_path):
    arch = resolve(HEX)
    if fault == "stuck":
        fault = _fault(fault, arch)
        assert bulk._cbs_field_of_bit(arch, fault.bit) == (layer, fab, field)
    wave = tmp_path / "fail.fst"
    r = bulk.bulk_check(arch, 50_000, seed=21, fault=fault, wave=wave)
    assert r["mismatches"] > 0
    d = r["counterexample"]
    assert d["agree"] is False
    assert (d["layer"], d["fab"], d["field"]) == (layer, fab, field), d["message"]
    assert d["hardware"] != d["software"]
    cfg = np.array(d["config"])
    flat = arch.layer_start[layer - 1] + fab
    if field == "fe":
        assert d["configured"] == cfg[flat, arch.muxes]
    if fault.kind == "fe-swap":
        assert d["configured"] in (fault.a, fault.b)
    if fault.kind == "mux-off-by-one":
        assert d["configured"] == cfg[flat, fault.mux]
    if fault.kind == "cbs-stuck0":
        assert (d["configured"] >> 4) & 1  # the stuck bit was set in the configuration
    # the counterexample's input is one of the check's vectors, and really fails
    assert len(d["input"]) == arch.inputs
    # FST where Verilator's FST writer builds (lz4 headers), else VCD beside the name asked for
    written = Path(d["wave"])
    assert written.is_file() and written.stat().st_size > 0
    assert written.with_suffix("") == wave.with_suffix("") and written.suffix in (".fst", ".vcd")


# --------------------------------------------------------------------------- long


@needs_cxx
@pytest.mark.slow
def test_bulk_agrees_on_melanoma_fixed_point():
    r = bulk.bulk_check(resolve("melanoma-f-16-3"), 100_000, seed=9)
    assert r["mismatches"] == 0, r["counterexample"]


@needs_cxx
@pytest.mark.slow
@pytest.mark.parametrize("fault,where", [
    (Fault("fe-swap", layer=0, fab=1, a=0, b=2), (1, 1, "fe")),
    (Fault("wrong-fab", layer=0, fab=0), (1, 0, "out")),
], ids=["fe-swap", "wrong-fab"])
def test_mutation_on_a_fixed_point_core(fault, where, tmp_path):
    r = bulk.bulk_check(small_fixed(), 20_000, seed=2, fault=fault, wave=tmp_path / "f.fst", vectors_per_config=50)
    d = r["counterexample"]
    assert r["mismatches"] > 0 and (d["layer"], d["fab"], d["field"]) == where, d["message"]
    assert Path(d["wave"]).stat().st_size > 0  # f.fst, or f.vcd without the lz4 headers
