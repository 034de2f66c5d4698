"""What one unit of work costs on this machine, and what the board driver does per unit.

The model (:mod:`.model`) scales a run's counts by these unit costs. Each is
measured here in CPU seconds (``time.process_time``; the machine is shared,
CPU time is steadier than wall time), as the minimum over repeats:

* the hexapod's scoring of one individual, as vpld-hw does it (the fused
  numba kernel; for the EHW paths the numpy decode + fitness of given unit
  outputs), and as the thesis's scripts did (:mod:`tasks.hexapod.baseline`:
  the per-FAB Python VPLD and the per-individual fitness loop), with and
  without the VPLD part;
* one controller step (three units, one input vector) through the Python API:
  the software propagation delay;
* one register access of the real board driver (:class:`~vpld_hw.driver.vpld.VpldDriver`
  over :class:`~vpld_hw.driver.devmem.DevMemBus` mapping a file instead of ``/dev/mem``).

:func:`bus_profile` runs the real driver against the register-file model of
the generated slave (:class:`~vpld_hw.driver.fake.FakeRegisterFile`) and
classifies every access (CBS words, commit, input words, output words): the
accesses per configuration and per input vector for a bus, which are exactly
the counts the co-simulated EHW records (tested).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..arch import Architecture

__all__ = ["BusProfile", "bus_profile", "measure_hexapod", "min_cpu"]


def min_cpu(fn: Callable[[], object], repeats: int = 5, inner: int = 1) -> float:
    """Minimum CPU seconds of ``inner`` calls of ``fn`` over ``repeats``, per call."""
    fn()  # warm (numba compilation, caches)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(inner):
            fn()
        best = min(best, (time.process_time() - t0) / inner)
    return best


@dataclass(frozen=True)
class BusProfile:
    """Register accesses the board driver makes on one bus (per configuration, per input vector)."""

    bus: str
    config_writes: float  # CBS words + CONTROL per newly loaded configuration
    config_reads: float  # COMMITS verification reads
    vector_writes: float  # IN words per input vector
    vector_reads: float  # OUT words per input vector
    waits: float  # driver Wait ops (core latency) per vector
    latency_clocks: int  # the core's latency (regmap LATENCY)
    cbs_bits: int
    cbs_words: int
    in_words: int
    out_words: int
    in_bits: int  # the signals' bits (a serial link sends these, not whole words)
    out_bits: int
    cbs_fields: int  # multiplexer selects and FE codes (n_fabs x (muxes + 1))

    def accesses(self, configs: float, vectors: float) -> dict:
        return {"writes": configs * self.config_writes + vectors * self.vector_writes,
                "reads": configs * self.config_reads + vectors * self.vector_reads}

    def as_dict(self) -> dict:
        return asdict(self)


def _classifying_bus(fake, regmap: dict):
    """A bus in front of a :class:`FakeRegisterFile` that counts every access by register window."""
    from ..driver.bus import Bus

    stride = 16 if regmap["bus"] == "pio" else 4  # a PIO register is one PIO core, 16 bytes apart
    w = regmap["windows"]
    win = {k: (w[k]["base"], w[k]["base"] + stride * w[k]["words"]) for k in ("in", "out", "cbs")}

    def kind(offset: int) -> str | None:
        return next((k for k, (lo, hi) in win.items() if lo <= offset < hi), None)

    class ClassifyingBus(Bus):
        def __init__(self) -> None:
            super().__init__()
            self.n = dict.fromkeys(("cbs", "control_w", "control_r", "in", "out", "wait"), 0)

        def _read32(self, offset: int) -> tuple[int, str]:
            self.n["out" if kind(offset) == "out" else "control_r"] += 1
            return fake._read32(offset)

        def _write32(self, offset: int, value: int, strobe: int) -> str:
            k = kind(offset)
            self.n[k if k in ("in", "cbs") else "control_w"] += 1
            return fake._write32(offset, value, strobe)

        def wait(self, clocks: int) -> None:
            super().wait(clocks)
            self.n["wait"] += 1

    return ClassifyingBus()


def bus_profile(arch: Architecture, bus: str, inputs: np.ndarray, *, configs: int = 60, seed: int = 0) -> BusProfile:
    """Accesses per configuration and per vector of the real driver on ``bus``, from random configurations.

    Each configuration is evaluated on every vector of ``inputs`` (as a GA batch is), so
    consecutive configurations differ in (almost) every CBS word and every vector
    rewrites its changed input words.
    """
    from ..driver.fake import FakeRegisterFile
    from ..driver.vpld import VpldDriver
    from ..evolve import GenomeSpec
    from ..gen import regmap as rmap
    from ..soft import compile

    rm = rmap.build(arch, bus).to_json()
    soft = compile(arch)
    cbus = _classifying_bus(FakeRegisterFile(rm, soft.evaluate), rm)
    drv = VpldDriver(cbus, rm)
    drv.check_identity()
    spec = GenomeSpec.for_vpld(arch, "u")
    cfg = spec.random(configs + 1, np.random.default_rng(seed))["u"]
    drv.evaluate(cfg[:1], inputs)  # the state a running evolution is in
    cbus.n = {k: 0 for k in cbus.n}
    drv.evaluate(cfg[1:], inputs)
    n, K, V = cbus.n, configs, configs * len(inputs)
    return BusProfile(bus, (n["cbs"] + n["control_w"]) / K, n["control_r"] / K, n["in"] / V, n["out"] / V,
                      n["wait"] / V, int(rm["latency"]), arch.cbs_bits, int(rm["windows"]["cbs"]["words"]),
                      int(rm["windows"]["in"]["words"]), int(rm["windows"]["out"]["words"]),
                      arch.inputs * int(rm["signal_bits"]), arch.outputs * int(rm["signal_bits"]),
                      arch.n_fabs * (arch.muxes + 1))


def _driver_access_seconds(arch: Architecture) -> float:
    """CPU seconds per register access of VpldDriver over DevMemBus (a mapped file standing in for /dev/mem)."""
    from ..driver.devmem import DevMemBus
    from ..driver.vpld import VpldDriver
    from ..evolve import GenomeSpec
    from ..gen import regmap as rmap

    rm = rmap.build(arch, "axi").to_json()
    with tempfile.TemporaryDirectory(prefix="vpld-devmem-") as d:
        path = os.path.join(d, "mem")
        with open(path, "wb") as fh:
            fh.write(b"\0" * (rm["span"] + 4096))
        with DevMemBus(0, rm["span"], path=path) as bus:
            drv = VpldDriver(bus, rm, verify_commits=False)  # a file does not count commits
            cfg = GenomeSpec.for_vpld(arch, "u").random(30, np.random.default_rng(1))["u"]
            x = np.random.default_rng(2).integers(0, 2, (10, arch.inputs), dtype=np.uint8)
            before = sum(bus.counts()[k] for k in ("reads", "writes"))
            drv.evaluate(cfg, x)
            per_call = sum(bus.counts()[k] for k in ("reads", "writes")) - before
            return min_cpu(lambda: drv.evaluate(cfg, x), repeats=5) / per_call


def _ga_generation_seconds(spec, cfg, repeats: int) -> float:
    """CPU seconds of one generation's GA operators (ask + tell: tournaments, crossover, mutation)."""
    from ..evolve import GA

    ga = GA(spec, cfg.population, cfg.mutation_rate, seed=0, maximize=False)
    rng = np.random.default_rng(0)
    ga.tell(rng.random(cfg.population))
    f = rng.random(cfg.population // 2)

    def one() -> None:
        ga.ask_flat()
        ga.tell(f)

    return min_cpu(one, repeats, inner=20)


def measure_hexapod(arch_name: str = "5-5", *, repeats: int = 5, seed: int = 0) -> dict:
    """Unit costs of the hexapod task on this machine (CPU seconds), VPLD ``arch_name`` and ANN 2-2-3."""
    from ..soft.reference import ReferenceVPLD
    from ..tasks.hexapod.baseline import (
        baseline_ann_fitness_fn,
        baseline_fitness_fn,
        baseline_score_fn,
    )
    from ..tasks.hexapod.config import load_config
    from ..tasks.hexapod.controllers import make_controller
    from ..tasks.hexapod.encoding import vpld_inputs
    from ..tasks.hexapod.evolution import fitness_fn, phase_start
    from ..tasks.hexapod.fastfit import phase_fitness

    cfg = load_config()
    rng = np.random.default_rng(seed)
    ctl = make_controller("vpld", cfg, arch_name)
    ann = make_controller("ann", cfg)
    P = 50  # a generation's children
    out: dict = {"arch": ctl.arch.name, "cbs_bits": ctl.arch.cbs_bits, "steps": cfg.steps}
    start = phase_start("ground", cfg)
    g = ctl.spec("ground").random(P, rng)
    ga = ann.spec("ground").random(P, rng)
    # vpld-hw: fused kernel; EHW path: unit outputs given, decode + numpy fitness
    out["fused_individual_s"] = min_cpu(lambda: fitness_fn(ctl, "ground", cfg)(g), repeats) / P
    out["ann_fused_individual_s"] = min_cpu(lambda: fitness_fn(ann, "ground", cfg)(ga), repeats) / P
    d = ctl.deltas(g, "ground")
    out["task_individual_s"] = min_cpu(lambda: phase_fitness("ground", d, cfg, start), repeats) / P
    # thesis-style: per individual, per FAB in Python (few repeats: slow)
    n = 20
    gs = {k: v[:n] for k, v in g.items()}
    gas = {k: v[:n] for k, v in ga.items()}
    out["baseline_individual_s"] = min_cpu(lambda: baseline_fitness_fn(ctl, "ground", cfg, start)(gs), repeats) / n
    out["baseline_task_individual_s"] = min_cpu(lambda: baseline_score_fn(ctl, "ground", cfg, start)(gs), repeats) / n
    out["ann_baseline_individual_s"] = min_cpu(lambda: baseline_ann_fitness_fn(ann, "ground", cfg, start)(gas), repeats) / n
    # one controller step: three units on one input vector through the Python API
    x1 = vpld_inputs("ground", cfg.steps)[:1]
    units = np.concatenate([g[f"ground.{j}"][:1] for j in ("gamma", "alpha", "beta")])
    out["step_s"] = min_cpu(lambda: ctl.soft.evaluate(units, x1), repeats, inner=200)
    ref = ReferenceVPLD(ctl.arch)
    out["baseline_step_s"] = min_cpu(lambda: [ref.evaluate(u, x1) for u in units], repeats, inner=20)
    net, xa = ann.nets["ground"], ann._x["ground", False][:1]
    g1 = {k: v[:1] for k, v in ga.items()}
    out["ann_step_s"] = min_cpu(lambda: net.evaluate(g1, xa, check=False), repeats, inner=200)
    out["driver_access_s"] = _driver_access_seconds(ctl.arch)
    out["ga_generation_s"] = _ga_generation_seconds(ctl.spec("ground"), cfg, repeats)
    out["individuals_per_generation"] = cfg.population // 2
    out["population"] = cfg.population
    out["phases"] = 2
    return out
