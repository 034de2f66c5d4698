"""Co-simulation throughput: vectors per second through each bus, on both bus masters, and in bulk mode.

All figures come from one run on one machine, and the comparisons are ratios
inside it (the machine is shared and noisy). The workload is the issue's:
hexapod 5-5, a fresh input every vector, a new configuration every 10 vectors.
Clock cycles per vector are exact (they do not depend on the machine) and say
what each bus costs the hardware; vectors per second say what it costs here.

Two bus masters drive the same generated top level: ``cocotb`` (one Python
resumption per simulated clock) and ``fast`` (the C++ bus master compiled
into the Verilator model, whole batches per exchange: :mod:`vpld_hw.cosim.bfm`).
Both run the same 400-configuration workload (their clock counts must be equal);
the fast path also runs a workload 25 times larger for steadier rates, the
evolution's shape (one population on shared vectors per call), and the
equivalence checker's 10^6 vectors through AXI. CPU-second rates (this
process plus the simulator) are the steadier figures on a loaded machine.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from typing import Any, Callable

import numpy as np

ARCH = "hexapod-5-5"
PER_CONFIG = 10
TARGET_AXI = 5_000
TARGET_BULK = 1_000_000
TARGET_FAST_CLOCKS = 1_000_000  # simulated bus clocks per second, hexapod 5-5 AXI, fast master
TARGET_FAST_EVALUATIONS = 100_000  # VPLD evaluations (vectors) per second through the AXI bus
TARGET_CHECK_SECONDS = 60.0  # `vpld-hw cosim check hexapod-5-5 --bus axi --vectors 1000000`
FAST_SCALE = 25  # the fast path's long workload: this many times the cocotb one


@contextmanager
def _fresh_cache():
    """VPLD_HW_CACHE pointed at an empty directory (an uncached build), then restored."""
    old = os.environ.get("VPLD_HW_CACHE")
    tmp = tempfile.mkdtemp(prefix="vpld-bench-cache-")
    os.environ["VPLD_HW_CACHE"] = tmp
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("VPLD_HW_CACHE", None)
        else:
            os.environ["VPLD_HW_CACHE"] = old
        shutil.rmtree(tmp, ignore_errors=True)


def _workload(arch, n_configs: int, seed: int):
    from .check import random_configs, random_inputs

    rng = np.random.default_rng(seed)
    return random_configs(arch, n_configs, rng), random_inputs(arch, (n_configs, PER_CONFIG), rng)


def _fast_rates(ev, run, vectors: int) -> dict[str, Any]:
    """Time ``run()`` on a fast-path evaluator: wall and CPU rates (this process + the harness)."""
    ev.calls.clear()
    c0, t0 = time.process_time(), time.perf_counter()
    out = run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tot = ev.totals()
    cpu += tot["sim_cpu_s"]
    return {
        "out": out, "vectors": vectors, "vectors_per_second": vectors / wall, "vectors_per_cpu_second": vectors / cpu,
        "clocks_per_second": tot["cycles"] / wall, "clocks_per_cpu_second": tot["cycles"] / cpu,
        "simulator_clocks_per_cpu_second": tot["cycles"] / tot["sim_cpu_s"] if tot["sim_cpu_s"] else None,
        "simulator_share_of_cpu": tot["sim_cpu_s"] / cpu, "cycles_per_vector": tot["cycles"] / vectors,
        "requests": tot["requests"], "wall_s": wall,
    }


def run_cosim_bench(*, quick: bool = False, seed: int = 0, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    from ..arch import resolve
    from ..soft import compile
    from .bfm import OPTIONS, build_bfm
    from .bulk import bench_bulk
    from .check import check
    from .ehw import BUS_DRIVERS, EhwSimEvaluator
    from .runner import build

    say = progress or (lambda m: None)
    arch = resolve(ARCH)
    n_configs = 40 if quick else 400
    cfg, x = _workload(arch, n_configs, seed)
    vectors = n_configs * PER_CONFIG
    long_cfg, long_x = _workload(arch, n_configs * FAST_SCALE, seed + 1)

    builds: dict[str, Any] = {"cocotb": {}, "fast": {}}
    for bus in ("axi", "avalon", "pio"):
        for master, make in (("cocotb", lambda b: build(arch, b)), ("fast", lambda b: build_bfm(arch, b))):
            say(f"{master} Verilator build {bus}, uncached")
            with _fresh_cache():  # everything from scratch, the fast path's Verilator run-time library included
                t = time.perf_counter()
                make(bus)
                uncached = time.perf_counter() - t
            t = time.perf_counter()
            make(bus)  # into the user's cache (the runs below use it)
            first = time.perf_counter() - t
            t = time.perf_counter()
            make(bus)
            builds[master][bus] = {"uncached_s": uncached, "cached_s": time.perf_counter() - t,
                                   "user_cache_first_s": first}
    builds["fast_options"] = OPTIONS

    soft = compile(arch)
    t = time.perf_counter()
    want = np.stack([soft.evaluate(cfg[c : c + 1], x[c], check=False)[0] for c in range(n_configs)])
    soft_vps = vectors / (time.perf_counter() - t)
    long_want = np.stack([soft.evaluate(long_cfg[c : c + 1], long_x[c], check=False)[0] for c in range(len(long_cfg))])

    buses: dict[str, Any] = {}
    counts: dict[str, Any] = {}
    for driver in BUS_DRIVERS:
        bus = "axi" if driver.startswith("axi") else driver
        say(f"ehw-sim through {driver} (cocotb)")
        t = time.perf_counter()
        with EhwSimEvaluator(arch, bus=bus, driver=driver, master="cocotb") as ev:
            start = time.perf_counter() - t
            ev.evaluate_grouped(cfg[:2], x[:2])  # warm-up: first request
            ev.calls.clear()
            t = time.perf_counter()
            got = ev.evaluate_grouped(cfg, x)
            wall = time.perf_counter() - t
            tot = ev.totals()
        counts[driver] = {k: tot[k] for k in ("bus_reads", "bus_writes", "waited_clocks", "cycles", "commits")}
        buses[driver] = {
            "vectors": vectors, "vectors_per_second": vectors / wall,
            "vectors_per_second_simulator": vectors / tot["sim_wall_s"],
            "vectors_per_cpu_second": vectors / tot["sim_cpu_s"],
            "cycles_per_vector": tot["cycles"] / vectors, "clocks_per_second": tot["cycles"] / wall,
            "bus_reads": tot["bus_reads"], "bus_writes": tot["bus_writes"], "commits": tot["commits"],
            "simulator_start_s": start, "agrees_with_soft": bool(np.array_equal(got, want)),
        }

    fast: dict[str, Any] = {}
    for bus in ("axi", "avalon", "pio"):
        say(f"ehw-sim through {bus} (fast)")
        t = time.perf_counter()
        with EhwSimEvaluator(arch, bus=bus, master="fast") as ev:
            start = time.perf_counter() - t
            ev.evaluate_grouped(cfg[:2], x[:2])
            same = _fast_rates(ev, lambda: ev.evaluate_grouped(cfg, x), vectors)
            tot = ev.totals()
            same_counts = {k: tot[k] for k in ("bus_reads", "bus_writes", "waited_clocks", "cycles", "commits")}
            long = _fast_rates(ev, lambda: ev.evaluate_grouped(long_cfg, long_x), len(long_cfg) * PER_CONFIG)
            # the evolution's shape: one call per generation, 150 units (50 offspring x 3 joints) x 10 steps
            pop = long_cfg[:150]
            gen = _fast_rates(ev, lambda: [ev.evaluate(pop, long_x[g]) for g in range(20)], 20 * 150 * PER_CONFIG)
        fast[bus] = {
            "simulator_start_s": start,
            "same_workload": {k: v for k, v in same.items() if k != "out"},
            "agrees_with_soft": bool(np.array_equal(same["out"], want)) and bool(np.array_equal(long["out"], long_want)),
            "same_counts_as_cocotb": same_counts == counts[bus],
            "long_workload": {k: v for k, v in long.items() if k != "out"},
            "generation_shaped": {k: v for k, v in gen.items() if k != "out"},
        }

    say("cosim check, 10^6 vectors through AXI (fast)")
    check_vectors = 100_000 if quick else 1_000_000
    t = time.perf_counter()
    rep = check(arch, bus="axi", vectors=check_vectors, seed=seed, master="fast")
    check_s = time.perf_counter() - t
    check_row = {"vectors": rep["vectors"], "mismatches": rep["mismatches"], "seconds": check_s,
                 "seconds_parts": rep["seconds"], "vectors_per_second_simulation": rep["vectors_per_second"],
                 "clocks_per_second_simulation": rep["clocks_per_second"],
                 "coverage_fe": rep["coverage"]["fe_functions"]["fraction"],
                 "coverage_mux": rep["coverage"]["mux_values"]["fraction"]}

    say("bulk mode")
    bulk = bench_bulk([ARCH, "hexapod-8-8-8-8-5", "melanoma-f-16-3"], 100_000 if quick else 1_000_000, seed=seed)
    bulk_rows = bulk["results"]
    bulk_main = next((r for r in bulk_rows if r.get("arch") == ARCH), None)
    bulk_vps = None if bulk_main is None else bulk_main.get("vectors_per_second")
    axi = buses["axi"]["vectors_per_second"]
    fa = fast["axi"]["long_workload"]
    fg = fast["axi"]["generation_shaped"]
    check_scaled = check_s * (1_000_000 / check_vectors)
    agree = all(b["agrees_with_soft"] for b in buses.values()) and all(f["agrees_with_soft"] for f in fast.values())
    same = all(f["same_counts_as_cocotb"] for f in fast.values())

    def target(value, want, met):
        return {"value": value, "target": want, "met": met}

    return {
        "format": "vpld-hw/bench-cosim/2",
        "arch": ARCH, "vectors_per_configuration": PER_CONFIG, "quick": quick, "seed": seed,
        "machine": {"cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
        "verilator_build": builds,
        "buses": buses,
        "fast": fast,
        "check_axi": check_row,
        # one soft call per configuration on its own 10 vectors: the closed-loop shape, dominated by
        # the call overhead (a whole population on shared vectors runs at millions of vectors/s)
        "soft_vectors_per_second_one_call_per_configuration": soft_vps,
        "bulk": bulk,
        "targets": {
            "fast_axi_clocks_per_second": target(fa["clocks_per_second"], f">= {TARGET_FAST_CLOCKS:.0e}",
                                                 fa["clocks_per_second"] >= TARGET_FAST_CLOCKS),
            "fast_axi_clocks_per_cpu_second": target(fa["clocks_per_cpu_second"], f">= {TARGET_FAST_CLOCKS:.0e}",
                                                     fa["clocks_per_cpu_second"] >= TARGET_FAST_CLOCKS),
            "fast_axi_evaluations_per_second": target(fa["vectors_per_second"], f">= {TARGET_FAST_EVALUATIONS}",
                                                      fa["vectors_per_second"] >= TARGET_FAST_EVALUATIONS),
            "fast_axi_evaluations_per_cpu_second": target(fa["vectors_per_cpu_second"], f">= {TARGET_FAST_EVALUATIONS}",
                                                          fa["vectors_per_cpu_second"] >= TARGET_FAST_EVALUATIONS),
            "fast_axi_evaluations_per_second_generation_shaped": target(
                fg["vectors_per_second"], f">= {TARGET_FAST_EVALUATIONS}", fg["vectors_per_second"] >= TARGET_FAST_EVALUATIONS),
            "check_axi_1e6_vectors_seconds": target(check_scaled, f"<= {TARGET_CHECK_SECONDS:.0f}",
                                                    check_scaled <= TARGET_CHECK_SECONDS and rep["mismatches"] == 0),
            "cocotb_axi_vectors_per_second": target(axi, f">= {TARGET_AXI}", axi >= TARGET_AXI),
            "cocotb_axi_vectors_per_cpu_second": target(buses["axi"]["vectors_per_cpu_second"], f">= {TARGET_AXI}",
                                                        buses["axi"]["vectors_per_cpu_second"] >= TARGET_AXI),
            "bulk_vectors_per_second": target(bulk_vps, f">= {TARGET_BULK}", bulk_vps is not None and bulk_vps >= TARGET_BULK),
            "all_agree": target(float(agree), "1", agree),
            "fast_and_cocotb_same_counts": target(float(same), "1", same),
        },
        "ratios": {
            **{f"fast_over_cocotb_{b}": fast[b]["same_workload"]["vectors_per_second"] / buses[b]["vectors_per_second"]
               for b in ("axi", "avalon", "pio")},
            **{f"fast_over_cocotb_{b}_cpu": fast[b]["same_workload"]["vectors_per_cpu_second"]
               / buses[b]["vectors_per_cpu_second"] for b in ("axi", "avalon", "pio")},
            "axi_over_cocotbext_axi_lite": axi / buses["axi-lite"]["vectors_per_second"],
            "pio_over_axi": buses["pio"]["vectors_per_second"] / axi,
            "avalon_over_axi": buses["avalon"]["vectors_per_second"] / axi,
            "bulk_over_fast_axi": None if bulk_vps is None else bulk_vps / fa["vectors_per_second"],
            "bulk_over_axi": None if bulk_vps is None else bulk_vps / axi,
            "soft_one_call_per_configuration_over_axi": soft_vps / axi,
            "soft_one_call_per_configuration_over_fast_axi": soft_vps / fa["vectors_per_second"],
        },
    }
