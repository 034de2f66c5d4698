"""From a run's counts to modelled time and energy per deployment.

A run (``RunResult.counts``, see :mod:`vpld_hw.evolve.run`) records how many
individuals were scored, configurations loaded, VPLD evaluations made, task
steps simulated, and how long the GA's operators took here. A deployment says
where each part runs:

==============  =====================================================================
``vpld-pc``     GA, task simulation and software VPLD on the PC
``vpld-pi``     the same on the Raspberry Pi 4
``ehw-de10``    GA and task simulation on the DE10-Nano's Cortex-A9, the EHW in its
                fabric behind the lightweight HPS-to-FPGA bridge (the thesis's setup)
``ehw-de10-pio`` the same, the EHW behind PIO cores (the ``pio`` bus variant)
``ehw-serial``  GA and task simulation on the PC, the EHW on a board (DE0-Nano, NIOS
                II) reached over the 115,200-baud serial link
``ehw-uart``    GA and task simulation on the PC, the EHW behind vpld-hw's own UART
                bridge (``--bus uart``, a ULX3S) at 115,200 baud: no CPU on the board
==============  =====================================================================

plus two that are measured, not modelled: ``vpld-here`` (the soft run) and
``ehw-sim`` (the co-simulated EHW through its bus, Verilator under cocotb).

Time = compute + bus + link + fabric:

* compute: the GA's time here and the task's (and, in software, the VPLD's)
  unit cost here times the counts, divided by the host's speed relative to
  this machine (``speed_host / speed_this_machine``);
* bus: every register access costs the host's per-access driver time (its unit
  cost here over the host's speed, the board driver's Python) plus the
  bridge's figure (``bus.bridge_ns``);
* link: bytes x bits per byte / baud: per configuration a command byte and the
  CBS, per input vector a command byte and the input bits, per output vector
  the output bits; plus the board program's register accesses
  (``cpu.cycles_per_access`` at its clock). For ``ehw-uart`` the bytes are the
  measured ones of the UART protocol (:func:`~.workload.bus_profile` frames the
  driver's batches with the real host link: frame headers, CRCs, escapes, ENDs),
  per configuration and per vector, each way; the line is full duplex and the host
  keeps a window of frames in flight, so a run's link time is the longer
  direction's, and a controller step's (the propagation delay) is its request
  and then its answer. The bridge makes the accesses itself (one per fabric
  clock); the host's driver packs them (its per-access time, as on a bus);
* fabric: the EHW's clock cycles (bus handshakes and the core's latency) at
  the fabric clock.

Energy = time x power (for the serial deployment, PC and board together; for
the PC the power range 125-190 W gives an energy range).

Two implementations can be modelled: ``vpld-hw`` (this project's unit costs)
and ``thesis`` (the thesis-style scripts' unit costs measured here, scaled by
the code factor and the DE10 per-access time that :mod:`.calibrate` fits to
the thesis's figures).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import VpldError
from .platform import Platform
from .workload import BusProfile

__all__ = ["COUNT_FIELDS", "DEPLOYMENTS", "MEASURED", "Deployment", "Implementation", "check_counts", "model_run"]


@dataclass(frozen=True)
class Deployment:
    name: str
    label: str
    host: str  # platform running the GA and the task simulation
    path: str  # "soft" | "bus" | "link" (a board program behind a serial link) | "uart" (the UART bridge)
    board: str | None = None
    bus: str | None = None  # the EHW's bus variant
    link: str | None = None


DEPLOYMENTS = {
    d.name: d
    for d in (
        Deployment("vpld-pc", "VPLD on the PC (i7-11700K)", "pc-i7-11700k", "soft"),
        Deployment("vpld-pi", "VPLD on the Raspberry Pi 4", "raspberry-pi4", "soft"),
        Deployment("ehw-de10", "EHW on the DE10-Nano, GA on its ARM, lightweight AXI bridge", "de10-nano", "bus",
                   board="de10-nano", bus="axi"),
        Deployment("ehw-de10-pio", "EHW on the DE10-Nano, GA on its ARM, PIO ports", "de10-nano", "bus",
                   board="de10-nano", bus="pio"),
        Deployment("ehw-serial", "EHW on a DE0-Nano (NIOS II), GA on the PC, 115,200-baud serial link",
                   "pc-i7-11700k", "link", board="de0-nano", bus="avalon", link="serial-115200"),
        Deployment("ehw-uart", "EHW on a ULX3S behind vpld-hw's UART bridge, GA on the PC, 115,200 baud",
                   "pc-i7-11700k", "uart", board="ulx3s-85f", bus="uart", link="serial-115200"),
    )
}
MEASURED = {"vpld-here": "VPLD on this machine (measured)", "ehw-sim": "co-simulated EHW on this machine (measured)"}

# the counts a run must carry for the model
COUNT_FIELDS = ("generations", "individuals", "configs", "vpld_evaluations", "sim_steps", "ga_seconds")


@dataclass
class Implementation:
    """Unit costs (CPU seconds on this machine) of one implementation of the task."""

    name: str
    soft_individual_s: float  # scoring one individual with the software VPLD
    task_individual_s: float  # scoring one individual from given unit outputs (the EHW paths)
    step_s: float  # one controller step through the software VPLD (propagation delay)
    access_s: float  # one register access of the host's driver, here
    code_factor: float = 1.0  # multiplies every compute cost (thesis: calibrated)
    # the thesis's register interface on one host, fitted to its figures: one write per CBS field
    # ({"host": name, "field_s": seconds per field, "vector_s": seconds per unit and input vector})
    field_io: dict | None = None

    def as_dict(self) -> dict:
        return dict(self.__dict__)

    @classmethod
    def from_work(cls, name: str, w: Mapping, *, ann: bool = False, thesis: bool = True, **extra) -> Implementation:
        """From :func:`~.workload.measure_hexapod`'s costs: the thesis-style code's, or vpld-hw's own."""
        if thesis:
            soft = w["ann_baseline_individual_s"] if ann else w["baseline_individual_s"]
            task = w["baseline_task_individual_s"]
            step = w["ann_step_s"] if ann else w["baseline_step_s"]
        else:
            soft = w["ann_fused_individual_s"] if ann else w["fused_individual_s"]
            task = w["task_individual_s"]
            step = w["ann_step_s"] if ann else w["step_s"]
        return cls(name, soft, task, step, w["driver_access_s"], **extra)


def check_counts(counts: Mapping[str, Any], *, source: str = "run") -> dict:
    """The counts the model needs, validated: present, non-negative, consistent."""
    out = {}
    for k in COUNT_FIELDS:
        v = counts.get(k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise VpldError("counts do not match a run", source=source, field=f"counts.{k}", value=v,
                            expected="a non-negative number (recorded by vpld_hw.evolve.run)")
        out[k] = float(v)
    if out["configs"] and out["vpld_evaluations"] < out["configs"]:
        raise VpldError("counts do not match a run", source=source, field="counts.vpld_evaluations",
                        value=out["vpld_evaluations"], expected=f">= counts.configs ({out['configs']:g})")
    if out["individuals"] and out["generations"] and out["individuals"] < out["generations"]:
        raise VpldError("counts do not match a run", source=source, field="counts.individuals",
                        value=out["individuals"], expected=f">= counts.generations ({out['generations']:g})")
    for k in ("bus_reads", "bus_writes", "cycles"):
        if k in counts:
            v = counts[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
                raise VpldError("counts do not match a run", source=source, field=f"counts.{k}", value=v,
                                expected="a non-negative number")
            out[k] = float(v)
    if "bus_reads" in out and out["bus_reads"] < out["vpld_evaluations"]:
        raise VpldError("counts do not match a run", source=source, field="counts.bus_reads", value=out["bus_reads"],
                        expected=f"at least one output read per VPLD evaluation ({out['vpld_evaluations']:g})")
    return out


def _platform(platforms: Mapping[str, Platform], name: str, role: str) -> Platform:
    p = platforms.get(name)
    if p is None:
        raise VpldError(f"no platform file for the {role}", field=role, value=name, expected=" | ".join(sorted(platforms)))
    return p


def _speed(platforms: Mapping[str, Platform], name: str) -> float:
    """Speed of platform ``name`` relative to this machine."""
    p = _platform(platforms, name, "host")
    here = _platform(platforms, "this-machine", "this machine")
    if p.speed is None or p.speed.value <= 0:
        raise VpldError("the host has no compute speed", source=p.source, field="timing.speed", value=None,
                        expected="a positive speed (this platform cannot run the GA)")
    return p.speed.value / here.speed.value


def model_run(counts: Mapping[str, Any], deployment: str, platforms: Mapping[str, Platform], impl: Implementation,
              profiles: Mapping[str, BusProfile], clocks_per_access: Mapping[str, float], *,
              source: str = "run") -> dict:
    """Modelled seconds (compute / bus / link / fabric), energy and propagation delay of one run on ``deployment``."""
    if deployment not in DEPLOYMENTS:
        raise VpldError(field="deployment", value=deployment, expected=" | ".join(DEPLOYMENTS))
    d = DEPLOYMENTS[deployment]
    c = check_counts(counts, source=source)
    s = _speed(platforms, d.host)
    host = _platform(platforms, d.host, "host")
    parts = {"compute": 0.0, "bus": 0.0, "link": 0.0, "fabric": 0.0}
    ga = c["ga_seconds"] * impl.code_factor / s
    step = {"compute": 0.0, "bus": 0.0, "link": 0.0, "fabric": 0.0}
    units = c["configs"] / c["individuals"] if c["individuals"] else 0.0
    if d.path == "soft":
        parts["compute"] = ga + c["individuals"] * impl.soft_individual_s * impl.code_factor / s
        step["compute"] = impl.step_s * impl.code_factor / s
    else:
        board = _platform(platforms, d.board, "board")
        prof = profiles.get(d.bus)
        if prof is None:
            raise VpldError(field="bus profile", value=d.bus, expected=" | ".join(profiles) or "a bus profile")
        parts["compute"] = ga + c["individuals"] * impl.task_individual_s * impl.code_factor / s
        acc = prof.accesses(c["configs"], c["vpld_evaluations"])
        n_acc = acc["reads"] + acc["writes"]
        per_step_acc = prof.vector_writes + prof.vector_reads
        fmhz = board.get("bus.fabric_mhz")
        cpa = clocks_per_access.get(d.bus, 1.0)
        parts["fabric"] = (n_acc * cpa + c["vpld_evaluations"] * prof.latency_clocks) / (fmhz * 1e6)
        step["fabric"] = units * (per_step_acc * cpa + prof.latency_clocks) / (fmhz * 1e6)
        fio = impl.field_io if impl.field_io and impl.field_io.get("host") == d.host else None
        if d.path == "bus" and fio is not None:
            parts["bus"] = c["configs"] * prof.cbs_fields * fio["field_s"] + c["vpld_evaluations"] * fio["vector_s"]
            step["bus"] = units * fio["vector_s"]
        elif d.path == "bus":
            per = impl.access_s * impl.code_factor / s + board.get("bus.bridge_ns") * 1e-9
            parts["bus"] = n_acc * per
            step["bus"] = units * per_step_acc * per
        elif d.path == "uart":  # the measured frames of vpld-hw/uart/1; the bridge makes the accesses
            link = _platform(platforms, d.link, "link")
            if not prof.vector_bytes_out:
                raise VpldError("the bus profile has no UART byte counts", field="bus profile", value=prof.bus,
                                expected="the uart bus's profile (workload.bus_profile(arch, 'uart', ...))")
            per_bit = link.get("link.bits_per_byte") / link.get("link.baud")
            v = c["vpld_evaluations"]
            out_b = c["configs"] * prof.config_bytes_out + v * prof.vector_bytes_out
            in_b = c["configs"] * prof.config_bytes_in + v * prof.vector_bytes_in
            parts["link"] = max(out_b, in_b) * per_bit
            step["link"] = units * (prof.vector_bytes_out + prof.vector_bytes_in) * per_bit
            per = impl.access_s * impl.code_factor / s  # the host's driver, packing each access into a frame
            parts["bus"] = n_acc * per
            step["bus"] = units * per_step_acc * per
        else:  # link: the PC talks to the board program, which makes the register accesses
            link = _platform(platforms, d.link, "link")
            bits, baud = link.get("link.bits_per_byte"), link.get("link.baud")
            cmd = link.get("link.command_bytes")
            cfg_bytes = cmd + math.ceil(prof.cbs_bits / 8)
            in_bytes = cmd + math.ceil(prof.in_bits / 8)
            out_bytes = math.ceil(prof.out_bits / 8)
            v = c["vpld_evaluations"]
            turn = link.get("link.turnaround_us") * 1e-6
            parts["link"] = (c["configs"] * cfg_bytes + v * (in_bytes + out_bytes)) * bits / baud + v * turn
            step["link"] = units * ((in_bytes + out_bytes) * bits / baud + turn)
            nios = board.get("cpu.cycles_per_access") / (board.get("cpu.clock_mhz") * 1e6)
            parts["bus"] = n_acc * nios
            step["bus"] = units * per_step_acc * nios
    total = sum(parts.values())
    watts = host.get("power.watts")
    if d.path in ("link", "uart"):  # the PC and the board it talks to
        watts += _platform(platforms, d.board, "board").get("power.watts")
    energy = {"joules": total * watts}
    if host.has("power.watts_max"):
        energy["joules_max"] = total * (host.get("power.watts_max") + (watts - host.get("power.watts")))
    ind = c["individuals"] or 1.0
    return {
        "deployment": deployment,
        "label": d.label,
        "implementation": impl.name,
        "seconds": total,
        "parts_seconds": parts,
        "seconds_per_generation": total / c["generations"] if c["generations"] else None,
        "per_evaluation_seconds": {k: v / ind for k, v in parts.items()},
        "propagation_delay_s": sum(step.values()),  # one controller step: every unit on one input vector
        "propagation_parts_s": step,
        "unit_delay_s": sum(step.values()) / units if units else None,  # one unit on one input vector
        "watts": watts,
        **energy,
    }
