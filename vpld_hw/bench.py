"""``vpld-hw bench soft``: throughput of the software VPLD against the thesis-style baseline.

The machine is shared and noisy, so every figure is the fastest of several
trials (as timeit does: other load only ever adds time), with the median
beside it, and the headline numbers are *ratios* measured in the same run
(soft vs. the per-FAB Python baseline of vpld_hw.soft.reference). The tests
check the report's structure and that the timed evaluators agree, never a speed.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable

import numpy as np

from .arch import resolve
from .cbs import random_population
from .soft import ReferenceVPLD, compile, pack_samples
from .soft.reference import feed_forward_vpld

__all__ = ["run_soft_bench", "SCHEMA", "TARGETS"]

SCHEMA = "vpld-hw/bench-soft/1"

# targets of the issue "Architecture description, software VPLD, package and CLI"
TARGETS = {
    "dvpld_fab_samples_per_s": 1e9,
    "fvpld_fab_samples_per_s": 1e8,
    "speedup_over_baseline": 1000.0,
    "hexapod_unit_us_per_eval": 1.0,
}
THESIS_HEXAPOD_US = 27.2  # thesis: VPLD 5-5 propagation delay on an i7-11700K


@dataclass(frozen=True)
class Timing:
    best: float  # seconds per call, fastest trial
    median: float

    def record(self, work: float | None = None, prefix: str = "") -> dict:
        d = {f"{prefix}seconds_per_call": self.best, f"{prefix}seconds_per_call_median": self.median}
        if work is not None:
            d[f"{prefix}fab_samples_per_s"] = work / self.best
        return d


def _time(fn: Callable[[], Any], budget: float, trials: int) -> Timing:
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
    return Timing(min(samples), statistics.median(samples))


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
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}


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
    budget, trials = (0.03, 3) if quick else (0.1, 15)
    base_trials = 1 if quick else 3
    rng = np.random.default_rng(seed)
    say = progress or (lambda _msg: None)
    results: dict[str, dict] = {}
    agree: dict[str, bool] = {}

    # D-VPLD: characters 52-78, 100 configurations x 26 samples (all letters in one word)
    say("D-VPLD charrec-d-52-78, 100 x 26")
    arch_d = resolve("charrec-d-52-78")
    soft_d = compile(arch_d)
    cfg_d = random_population(arch_d, 100, rng)
    x_d = rng.integers(0, 2, (26, arch_d.inputs), dtype=np.uint8)
    work_d = cfg_d.shape[0] * x_d.shape[0] * arch_d.n_fabs
    rows_d = pack_samples(x_d)
    results["dvpld_charrec_100x26"] = {
        "arch": arch_d.name,
        "configs": int(cfg_d.shape[0]),
        "samples": int(x_d.shape[0]),
        "fab_samples_per_call": work_d,
        **_time(lambda: soft_d.evaluate(cfg_d, x_d), budget, trials).record(work_d),
        **_time(lambda: soft_d.evaluate_words(cfg_d, rows_d), budget, trials).record(work_d, "kernel_"),
        "note": "end to end: validation, packing, kernel, unpacking to [P, N, outputs]; kernel_: packed in and out",
    }

    say("D-VPLD charrec-d-52-78, 100 x 4096 (bit-parallel at width)")
    x_w = rng.integers(0, 2, (4096, arch_d.inputs), dtype=np.uint8)
    rows_w = pack_samples(x_w)
    work_w = cfg_d.shape[0] * x_w.shape[0] * arch_d.n_fabs
    results["dvpld_charrec_100x4096"] = {
        "arch": arch_d.name,
        "configs": int(cfg_d.shape[0]),
        "samples": int(x_w.shape[0]),
        **_time(lambda: soft_d.evaluate_words(cfg_d, rows_w), budget, trials).record(work_w, "kernel_"),
    }

    # F-VPLD: characters 52-78 (ReLU), 100 x 26, float64 and float32
    arch_f = resolve("charrec-f-52-78")
    cfg_f = random_population(arch_f, 100, rng)
    x_f = rng.integers(0, 2, (26, arch_f.inputs)).astype(np.float64)
    work_f = cfg_f.shape[0] * x_f.shape[0] * arch_f.n_fabs
    for dt in (np.float64, np.float32):
        say(f"F-VPLD charrec-f-52-78 {dt.__name__}, 100 x 26")
        soft_f = compile(arch_f, dt)
        results[f"fvpld_charrec_100x26_{dt.__name__}"] = {
            "arch": arch_f.name,
            "dtype": dt.__name__,
            "configs": int(cfg_f.shape[0]),
            "samples": int(x_f.shape[0]),
            **_time(lambda: soft_f.evaluate(cfg_f, x_f), budget, trials).record(work_f),
        }

    # the thesis-style baseline on the same problems (fewer configurations: it is slow)
    n_base = 3 if quick else 10
    say(f"baseline (per-FAB Python), {n_base} x 26")
    ref_d = ReferenceVPLD(arch_d)
    ref_f = ReferenceVPLD(arch_f, np.float64)
    for key, ref, cfg, x, arch in (
        ("baseline_dvpld", ref_d, cfg_d, x_d, arch_d),
        ("baseline_fvpld", ref_f, cfg_f, x_f, arch_f),
    ):
        work = n_base * x.shape[0] * arch.n_fabs
        results[key] = {
            "arch": arch.name,
            "configs": n_base,
            "samples": int(x.shape[0]),
            **_time(lambda: ref.evaluate(cfg[:n_base], x), budget, base_trials).record(work),
        }
    agree["dvpld"] = bool(np.array_equal(soft_d.evaluate(cfg_d[:n_base], x_d), ref_d.evaluate(cfg_d[:n_base], x_d)))
    agree["fvpld_float64"] = bool(
        np.array_equal(compile(arch_f, np.float64).evaluate(cfg_f[:n_base], x_f), ref_f.evaluate(cfg_f[:n_base], x_f))
    )

    # one hexapod 5-5 unit, one input vector (control-loop latency)
    say("hexapod-5-5 unit, one vector")
    arch_h = resolve("hexapod-5-5")
    cfg_h = random_population(arch_h, 1, rng)[0]
    x_h = rng.integers(0, 2, arch_h.inputs, dtype=np.uint8)
    unit = compile(arch_h).unit(cfg_h)
    out = np.empty(arch_h.outputs, dtype=np.uint8)
    ref_h = ReferenceVPLD(arch_h)
    layers_h = ref_h.layers_of(cfg_h)
    sample_h = [int(v) for v in x_h]
    t_one = _time(lambda: unit(x_h, out), budget, trials)
    t_ref = _time(lambda: feed_forward_vpld(sample_h, layers_h, ref_h.functions, 0), budget, trials)
    agree["hexapod_unit"] = bool(
        np.array_equal(unit(x_h), np.array(feed_forward_vpld(sample_h, layers_h, ref_h.functions, 0), dtype=np.uint8))
    )
    results["hexapod_unit_one_vector"] = {
        "arch": arch_h.name,
        "us_per_eval": t_one.best * 1e6,
        "us_per_eval_median": t_one.median * 1e6,
        "baseline_us_per_eval": t_ref.best * 1e6,
        "thesis_us_per_eval": THESIS_HEXAPOD_US,
        "thesis_hardware": "Intel i7-11700K, Python",
    }

    d_rate = results["dvpld_charrec_100x26"]["fab_samples_per_s"]
    f_rate = results["fvpld_charrec_100x26_float64"]["fab_samples_per_s"]
    us_one = t_one.best * 1e6
    ratios = {
        "dvpld_speedup_over_baseline": d_rate / results["baseline_dvpld"]["fab_samples_per_s"],
        "dvpld_kernel_speedup_over_baseline": results["dvpld_charrec_100x26"]["kernel_fab_samples_per_s"]
        / results["baseline_dvpld"]["fab_samples_per_s"],
        "fvpld_speedup_over_baseline": f_rate / results["baseline_fvpld"]["fab_samples_per_s"],
        "hexapod_unit_speedup_over_baseline": t_ref.best / t_one.best,
        "hexapod_unit_speedup_over_thesis": THESIS_HEXAPOD_US / us_one,
    }

    def target(value: float, goal: float, text: str, higher: bool = True) -> dict:
        return {"target": text, "value": value, "met": value >= goal if higher else value <= goal}

    targets = {
        "dvpld_fab_samples_per_s": target(d_rate, TARGETS["dvpld_fab_samples_per_s"], ">= 1e9"),
        "fvpld_fab_samples_per_s": target(f_rate, TARGETS["fvpld_fab_samples_per_s"], ">= 1e8"),
        "dvpld_speedup_over_baseline": target(ratios["dvpld_speedup_over_baseline"], TARGETS["speedup_over_baseline"], ">= 1000x"),
        "fvpld_speedup_over_baseline": target(ratios["fvpld_speedup_over_baseline"], TARGETS["speedup_over_baseline"], ">= 1000x"),
        "hexapod_unit_us_per_eval": target(us_one, TARGETS["hexapod_unit_us_per_eval"], "<= 1 us", higher=False),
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
