"""``vpld-hw bench soft``: throughput of the software VPLD against the thesis-style baseline.

The machine is shared and noisy, so every figure is the median of several
trials and the headline numbers are *ratios* measured in the same run (soft
vs. the per-FAB Python baseline of vpld_hw.soft.reference). Nothing here is
asserted by the tests beyond the report's structure and the agreement of the
evaluators it times.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from importlib import metadata
from typing import Any, Callable

import numpy as np

from .arch import resolve
from .cbs import random_population
from .soft import ReferenceVPLD, compile, pack_samples
from .soft.reference import feed_forward_vpld

__all__ = ["run_soft_bench", "SCHEMA"]

SCHEMA = "vpld-hw/bench-soft/1"

# targets of the issue "Architecture description, software VPLD, package and CLI"
TARGETS = {
    "dvpld_fab_samples_per_s": 1e9,
    "fvpld_fab_samples_per_s": 1e8,
    "speedup_over_baseline": 1000.0,
    "hexapod_unit_us_per_eval": 1.0,
}
THESIS_HEXAPOD_US = 27.2  # thesis: VPLD 5-5 propagation delay on an i7-11700K


def _time(fn: Callable[[], Any], budget: float, trials: int) -> float:
    """Median seconds per call over ``trials`` trials of about ``budget`` seconds each."""
    fn()  # warm (compilation, caches)
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    reps = max(1, int(budget / once))
    samples = []
    for _ in range(trials):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        samples.append((time.perf_counter() - t0) / reps)
    return statistics.median(samples)


def _machine() -> dict:
    model = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def _versions() -> dict:
    out = {}
    for pkg in ("vpld-hw", "numba", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def run_soft_bench(*, quick: bool = False, seed: int = 0, progress: Callable[[str], None] | None = None) -> dict:
    """Run the benchmark and return the report (see :data:`SCHEMA`)."""
    budget, trials = (0.05, 3) if quick else (0.3, 7)
    rng = np.random.default_rng(seed)
    say = progress or (lambda _msg: None)
    results: dict[str, dict] = {}
    agree: dict[str, bool] = {}

    # --- D-VPLD: characters 52-78, 100 configurations x 26 samples (all letters in one word)
    say("D-VPLD charrec-d-52-78, 100 x 26")
    arch_d = resolve("charrec-d-52-78")
    soft_d = compile(arch_d)
    cfg_d = random_population(arch_d, 100, rng)
    x_d = rng.integers(0, 2, (26, arch_d.inputs), dtype=np.uint8)
    work_d = cfg_d.shape[0] * x_d.shape[0] * arch_d.n_fabs
    t_end = _time(lambda: soft_d.evaluate(cfg_d, x_d), budget, trials)
    rows_d = pack_samples(x_d)
    t_kernel = _time(lambda: soft_d.evaluate_words(cfg_d, rows_d), budget, trials)
    results["dvpld_charrec_100x26"] = {
        "arch": arch_d.name,
        "configs": int(cfg_d.shape[0]),
        "samples": int(x_d.shape[0]),
        "fab_samples_per_call": work_d,
        "seconds_per_call": t_end,
        "fab_samples_per_s": work_d / t_end,
        "kernel_seconds_per_call": t_kernel,
        "kernel_fab_samples_per_s": work_d / t_kernel,
        "note": "end to end: validation, packing, kernel, unpacking to [P, N, outputs]; kernel: packed in and out",
    }

    say("D-VPLD charrec-d-52-78, 100 x 4096 (bit-parallel at width)")
    x_w = rng.integers(0, 2, (4096, arch_d.inputs), dtype=np.uint8)
    rows_w = pack_samples(x_w)
    t_w = _time(lambda: soft_d.evaluate_words(cfg_d, rows_w), budget, trials)
    work_w = cfg_d.shape[0] * x_w.shape[0] * arch_d.n_fabs
    results["dvpld_charrec_100x4096"] = {
        "arch": arch_d.name,
        "configs": int(cfg_d.shape[0]),
        "samples": int(x_w.shape[0]),
        "kernel_seconds_per_call": t_w,
        "kernel_fab_samples_per_s": work_w / t_w,
    }

    # --- F-VPLD: characters 52-78 (ReLU), 100 x 26, float64 and float32
    arch_f = resolve("charrec-f-52-78")
    cfg_f = random_population(arch_f, 100, rng)
    x_f = rng.integers(0, 2, (26, arch_f.inputs)).astype(np.float64)
    work_f = cfg_f.shape[0] * x_f.shape[0] * arch_f.n_fabs
    for dt in (np.float64, np.float32):
        say(f"F-VPLD charrec-f-52-78 {dt.__name__}, 100 x 26")
        soft_f = compile(arch_f, dt)
        t = _time(lambda: soft_f.evaluate(cfg_f, x_f), budget, trials)
        results[f"fvpld_charrec_100x26_{dt.__name__}"] = {
            "arch": arch_f.name,
            "dtype": dt.__name__,
            "configs": int(cfg_f.shape[0]),
            "samples": int(x_f.shape[0]),
            "seconds_per_call": t,
            "fab_samples_per_s": work_f / t,
        }

    # --- the thesis-style baseline on the same problems (fewer configurations: it is slow)
    n_base = 3 if quick else 10
    say(f"baseline (per-FAB Python), {n_base} x 26")
    ref_d = ReferenceVPLD(arch_d)
    t_bd = _time(lambda: ref_d.evaluate(cfg_d[:n_base], x_d), budget, 1 if quick else 3)
    work_bd = n_base * x_d.shape[0] * arch_d.n_fabs
    ref_f = ReferenceVPLD(arch_f, np.float64)
    t_bf = _time(lambda: ref_f.evaluate(cfg_f[:n_base], x_f), budget, 1 if quick else 3)
    results["baseline_dvpld"] = {"arch": arch_d.name, "configs": n_base, "seconds_per_call": t_bd, "fab_samples_per_s": work_bd / t_bd}
    work_bf = n_base * x_f.shape[0] * arch_f.n_fabs
    results["baseline_fvpld"] = {"arch": arch_f.name, "configs": n_base, "seconds_per_call": t_bf, "fab_samples_per_s": work_bf / t_bf}
    agree["dvpld"] = bool(np.array_equal(soft_d.evaluate(cfg_d[:n_base], x_d), ref_d.evaluate(cfg_d[:n_base], x_d)))
    agree["fvpld_float64"] = bool(
        np.array_equal(compile(arch_f, np.float64).evaluate(cfg_f[:n_base], x_f), ref_f.evaluate(cfg_f[:n_base], x_f))
    )

    # --- one hexapod 5-5 unit, one input vector (control-loop latency)
    say("hexapod-5-5 unit, one vector")
    arch_h = resolve("hexapod-5-5")
    soft_h = compile(arch_h)
    cfg_h = random_population(arch_h, 1, rng)[0]
    x_h = rng.integers(0, 2, arch_h.inputs, dtype=np.uint8)
    unit = soft_h.unit(cfg_h)
    out = np.empty(arch_h.outputs, dtype=np.uint8)
    t_one = _time(lambda: unit(x_h, out), budget, trials)
    ref_h = ReferenceVPLD(arch_h)
    layers_h = ref_h.layers_of(cfg_h)
    sample_h = [int(v) for v in x_h]
    t_one_ref = _time(lambda: feed_forward_vpld(sample_h, layers_h, ref_h.functions, 0), budget, trials)
    agree["hexapod_unit"] = bool(
        np.array_equal(unit(x_h), np.array(feed_forward_vpld(sample_h, layers_h, ref_h.functions, 0), dtype=np.uint8))
    )
    results["hexapod_unit_one_vector"] = {
        "arch": arch_h.name,
        "us_per_eval": t_one * 1e6,
        "baseline_us_per_eval": t_one_ref * 1e6,
        "thesis_us_per_eval": THESIS_HEXAPOD_US,
        "thesis_hardware": "Intel i7-11700K, Python",
    }

    d_rate = results["dvpld_charrec_100x26"]["fab_samples_per_s"]
    f_rate = results["fvpld_charrec_100x26_float64"]["fab_samples_per_s"]
    ratios = {
        "dvpld_speedup_over_baseline": d_rate / results["baseline_dvpld"]["fab_samples_per_s"],
        "dvpld_kernel_speedup_over_baseline": results["dvpld_charrec_100x26"]["kernel_fab_samples_per_s"]
        / results["baseline_dvpld"]["fab_samples_per_s"],
        "fvpld_speedup_over_baseline": f_rate / results["baseline_fvpld"]["fab_samples_per_s"],
        "hexapod_unit_speedup_over_baseline": t_one_ref / t_one,
        "hexapod_unit_speedup_over_thesis": THESIS_HEXAPOD_US / (t_one * 1e6),
    }
    targets = {
        "dvpld_fab_samples_per_s": {"target": f">= {TARGETS['dvpld_fab_samples_per_s']:.0e}", "value": d_rate, "met": d_rate >= TARGETS["dvpld_fab_samples_per_s"]},
        "fvpld_fab_samples_per_s": {"target": f">= {TARGETS['fvpld_fab_samples_per_s']:.0e}", "value": f_rate, "met": f_rate >= TARGETS["fvpld_fab_samples_per_s"]},
        "speedup_over_baseline": {
            "target": f">= {TARGETS['speedup_over_baseline']:.0f}x (D-VPLD and F-VPLD)",
            "value": min(ratios["dvpld_speedup_over_baseline"], ratios["fvpld_speedup_over_baseline"]),
            "met": min(ratios["dvpld_speedup_over_baseline"], ratios["fvpld_speedup_over_baseline"]) >= TARGETS["speedup_over_baseline"],
        },
        "hexapod_unit_us_per_eval": {"target": f"<= {TARGETS['hexapod_unit_us_per_eval']} us", "value": t_one * 1e6, "met": t_one * 1e6 <= TARGETS["hexapod_unit_us_per_eval"]},
    }
    return {
        "schema": SCHEMA,
        "quick": quick,
        "seed": seed,
        "trials": trials,
        "machine": _machine(),
        "versions": _versions(),
        "single_core": True,
        "results": results,
        "ratios": ratios,
        "targets": targets,
        "agree": agree,
    }
