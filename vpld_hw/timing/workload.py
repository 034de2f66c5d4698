"""What one unit of work costs on this machine, and what the board driver does per unit.

The model (:mod:`.model`) scales a run's counts by these unit costs. A task that the
model can cost declares a :class:`Workload` in its plugin (the hexapod does:
``tasks/hexapod/workload.py``): its scoring of one individual as vpld-hw does it and as
the thesis's scripts did, one controller step, one GA generation -- each in CPU seconds
(``time.process_time``; the machine is shared, CPU time is steadier than wall time), the
minimum over repeats. :func:`measure` adds what is the same for every task: one register
access of the real board driver (:class:`~vpld_hw.driver.vpld.VpldDriver` over
:class:`~vpld_hw.driver.devmem.DevMemBus` mapping a file instead of ``/dev/mem``).

:func:`bus_profile` runs the real driver against the register-file model of
the generated slave (:class:`~vpld_hw.driver.fake.FakeRegisterFile`) and
classifies every access (CBS words, commit, input words, output words): the
accesses per configuration and per input vector for a bus, which are exactly
the counts the co-simulated EHW records (tested).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..arch import Architecture
from ..errors import VpldError
from ..measure import min_cpu

__all__ = ["PROFILE_BUSES", "BusProfile", "Workload", "bus_profile", "driver_access_seconds", "get_workload", "measure", "min_cpu",
           "workloads"]


# the buses the deployments of the model use (vpld_hw.gen.regmap.BUSES + SERIAL_BUSES)
PROFILE_BUSES = ("axi", "avalon", "pio", "uart")


class Workload(Protocol):
    """What the cost model needs of a task (its plugin's ``workload``).

    ``measure`` returns the unit costs :meth:`~.model.Implementation.from_work` reads:
    ``fused_individual_s``, ``task_individual_s``, ``baseline_individual_s``,
    ``baseline_task_individual_s``, ``step_s``, ``baseline_step_s``, the ANN's
    ``ann_fused_individual_s``, ``ann_baseline_individual_s``, ``ann_step_s``, the GA's
    ``ga_generation_s``, and the run's shape: ``steps``, ``population``,
    ``individuals_per_generation``, ``phases``, ``arch``, ``cbs_bits``.
    """

    task: str
    controller: str  # the task's controller whose units are VPLDs (the one the EHW replaces)
    archs: tuple[str, ...]  # architectures the thesis timed (calibrated and checked)
    default_arch: str
    thesis: Mapping[str, Any]  # the thesis's timing figures (see vpld_hw.timing.calibrate)
    units_per_step: int  # VPLD units per controller step
    help: Mapping[str, str]  # `vpld-hw compare TASK`'s help texts: "compare", "arch", "generations"

    def resolve_arch(self, name: str) -> Architecture: ...

    def inputs(self, n: int) -> np.ndarray: ...

    def steps(self) -> int: ...

    def thesis_beside(self, arch_name: str) -> dict: ...

    def measure(self, arch_name: str, *, repeats: int = 5, seed: int = 0) -> dict: ...

    def check_checkpoints(self, arch: Architecture, seeds, checkpoint_dir: Path) -> None: ...

    def evolve(self, arch: Architecture, seed: int, *, evaluator=None, max_generations: int | None = None,
               checkpoint_dir: Path | None = None, every: int = 10, progress: Callable | None = None): ...


def workloads() -> dict[str, Workload]:
    """The workload of every registered task that declares one, by task name."""
    from .. import registry

    return {t.name: t.workload() for t in registry.tasks() if t.workload is not None}


def get_workload(task: str, *, field: str = "task", source: str | None = None) -> Workload:
    """The workload of ``task``; a task without one is a VpldError naming those that have one."""
    wl = workloads()
    if task not in wl:
        raise VpldError("no timing workload for this task", source=source, field=field, value=task,
                        expected="a task the cost model knows: " + " | ".join(wl))
    return wl[task]


def measure(wl: Workload, arch_name: str | None = None, *, repeats: int = 5, seed: int = 0) -> dict:
    """Every unit cost of ``wl``'s task with VPLD ``arch_name`` on this machine (CPU seconds)."""
    name = arch_name or wl.default_arch
    out = wl.measure(name, repeats=repeats, seed=seed)
    out["driver_access_s"] = driver_access_seconds(wl.resolve_arch(name))
    return out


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
    # the uart bus: bytes on the line (frames, escapes and ENDs included) per configuration and per vector
    config_bytes_out: float = 0.0
    config_bytes_in: float = 0.0
    vector_bytes_out: float = 0.0
    vector_bytes_in: float = 0.0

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
    soft = compile(arch)  # the outputs' values change only the escapes of the uart bus's answers
    cbus = _classifying_bus(FakeRegisterFile(rm, soft.evaluate), rm)
    drv = VpldDriver(cbus, rm)
    drv.check_identity()
    spec = GenomeSpec.for_vpld(arch, "u")
    cfg = spec.random(configs + 1, np.random.default_rng(seed))["u"]
    drv.evaluate(cfg[:1], inputs)  # the state a running evolution is in
    cbus.n = {k: 0 for k in cbus.n}
    drv.evaluate(cfg[1:], inputs)
    n, K, V = cbus.n, configs, configs * len(inputs)
    line = _uart_bytes(rm, soft.evaluate, cfg, inputs) if bus in rmap.SERIAL_BUSES else {}
    return BusProfile(bus, (n["cbs"] + n["control_w"]) / K, n["control_r"] / K, n["in"] / V, n["out"] / V,
                      n["wait"] / V, int(rm["latency"]), arch.cbs_bits, int(rm["windows"]["cbs"]["words"]),
                      int(rm["windows"]["in"]["words"]), int(rm["windows"]["out"]["words"]),
                      arch.inputs * int(rm["signal_bits"]), arch.outputs * int(rm["signal_bits"]),
                      arch.n_fabs * (arch.muxes + 1), **line)


def _uart_bytes(rm: dict, evaluate_fn, cfg: np.ndarray, inputs: np.ndarray) -> dict:
    """Bytes on the UART line per configuration and per vector, each way: the real host link
    (:class:`~vpld_hw.driver.uart.UartBus`) framing the driver's batches for the software bridge.
    Two runs, on ``inputs`` and on ``inputs`` twice over, separate the configurations' share from
    the vectors' (the same configurations, so the same CBS frames)."""
    from ..driver.fake import FakeRegisterFile, FakeSerialPort, FakeUartBridge
    from ..driver.uart import UartBus
    from ..driver.vpld import VpldDriver

    def run(x: np.ndarray) -> tuple[int, int]:
        port = FakeSerialPort(FakeUartBridge(FakeRegisterFile(rm, evaluate_fn), rm["uart"]))
        link = UartBus(port, baud=rm["uart"]["baud"], limits=rm["uart"])
        drv = VpldDriver(link, rm)
        drv.check_identity()
        drv.evaluate(cfg[:1], x)
        link.reset_counts()
        drv.evaluate(cfg[1:], x)
        c = link.counts()
        return c["bytes_out"], c["bytes_in"]

    K, V = len(cfg) - 1, len(inputs)
    (o1, i1), (o2, i2) = run(inputs), run(np.concatenate([inputs, inputs]))
    vo, vi = (o2 - o1) / (K * V), (i2 - i1) / (K * V)
    return {"config_bytes_out": (o1 - K * V * vo) / K, "config_bytes_in": (i1 - K * V * vi) / K,
            "vector_bytes_out": vo, "vector_bytes_in": vi}


def driver_access_seconds(arch: Architecture) -> float:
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
