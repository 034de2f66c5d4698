"""The equivalence checker: the simulated EHW against the software VPLD, bit for bit.

Vectors (each configuration gets its own fresh input vectors, and the
configuration changes every ``per_config`` vectors, so every check also
exercises reconfiguration between vectors):

* directed: for every FE code the field can hold (the table's functions and
  the out-of-range codes) a configuration with that code at *every* FAB; for
  every multiplexer code a layer's field can hold (out-of-range included) a
  configuration with that code at every multiplexer of the layer; the all-zero
  and the all-one configuration (every field at its largest code);
* random: uniformly random field values over what each field can hold (so
  out-of-range codes appear as often as the bus could send them).

Inputs are random bits (digital) or random codes over the whole Q-format range
with the boundary codes (most negative, most positive, 0, +-1 LSB, +-1.0) mixed
in (fixed point). The reference is ``backends.reference_backend(arch)``: the
numba soft VPLD for digital architectures, the bit-exact fixed-point model for
float ones; outputs are compared as integer codes.

Functional coverage counts, per FAB, which FE codes and, per multiplexer,
which select values were applied. On a mismatch the report names the first
mismatching configuration and vector, and :func:`vpld_hw.cosim.bulk.diagnose`
traces the core's internal signals to the layer, FAB and CBS field where
hardware and software first differ; the failing vectors are replayed through
the bus on a waveform-recording build, so the FST shows the real transactions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..arch import Architecture
from ..cbs import random_configs as cbs_random_configs
from ..errors import VpldError


@dataclass
class Plan:
    configs: np.ndarray  # [C, n_fabs, muxes+1]
    inputs: np.ndarray  # [C, V, inputs]: bits or integer codes
    kinds: list[str]  # per configuration: what it is for

    @property
    def vectors(self) -> int:
        return int(self.inputs.shape[0] * self.inputs.shape[1])


def field_limits(arch: Architecture) -> np.ndarray:
    """[n_fabs, muxes+1]: how many codes each CBS field can hold (2**bits), int64."""
    return arch.field_capacity.astype(np.int64)


def random_configs(arch: Architecture, n: int, rng: np.random.Generator) -> np.ndarray:
    """Configurations over every code each field can hold (vpld_hw.cbs.random_configs), int64."""
    return cbs_random_configs(arch, n, rng, codes="any").astype(np.int64)


def random_inputs(arch: Architecture, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    n = shape[0] * shape[1]
    if not arch.hardware.fixed:
        return rng.integers(0, 2, size=(*shape, arch.inputs), dtype=np.int64)
    from ..fixed import FixedFormat

    fmt = FixedFormat.of(arch.hardware)
    x = rng.integers(fmt.min, fmt.max + 1, size=(n, arch.inputs), dtype=np.int64)
    # one vector in four takes a boundary code on some inputs
    special = np.array([fmt.min, fmt.max, 0, 1, -1, fmt.one, -fmt.one], dtype=np.int64)
    pick = rng.random((n, arch.inputs)) < 0.25
    x[pick] = special[rng.integers(0, len(special), size=int(pick.sum()))]
    return x.reshape(*shape, arch.inputs)


def transparent(arch: Architecture) -> tuple[int, Callable[[int, int, int], list[int]]] | None:
    """A FAB setting whose output follows one chosen signal: (FE code, mux codes for signal s).

    The tables hold no identity function, so: digital, a function that is 0 on
    all-zero and 1 on all-one operands (AND, OR) with every mux on ``s``;
    fixed point, A+B+C+D with the other muxes on an out-of-range code (they
    read 0), or (A+B)-(C+D) with B, C, D on one other signal (output s - u,
    still one-to-one in s). None if the table has neither.
    """
    k = arch.muxes
    if not arch.hardware.fixed:
        for code, tt in enumerate(arch.table.truth_tables()):
            if not tt & 1 and tt >> ((1 << k) - 1) & 1:
                return code, lambda s, q, mb: [s] * k
        return None
    if k != 4:
        return None
    v = [("var", j) for j in range(4)]
    total = ("add", ("add", ("add", v[0], v[1]), v[2]), v[3])
    diff = ("sub", ("add", v[0], v[1]), ("add", v[2], v[3]))
    exprs = list(arch.table.exprs)
    if total in exprs:
        code = exprs.index(total)

        def sum_with_zeros(s, q, mb, code=code):
            if q < (1 << mb):  # an out-of-range code reads 0
                return [s, q, q, q]
            return None

        if diff in exprs:
            dcode = exprs.index(diff)
            return code, lambda s, q, mb: sum_with_zeros(s, q, mb) or (dcode, [s] + [(s + 1) % q] * 3)
        return code, sum_with_zeros
    if diff in exprs:
        return exprs.index(diff), lambda s, q, mb: [s] + [(s + 1) % q] * 3
    return None


def _observe(arch: Architecture, c: np.ndarray, layer: int, rotation: int, tr) -> None:
    """Make FABs of ``layer`` visible at the outputs: later layers pass them through.

    Rotation r routes FAB ``j + r*W`` of ``layer`` (W = the narrowest later
    layer) along FAB j of every later layer.
    """
    if tr is None or layer == len(arch.layers) - 1:
        return
    code, muxes = tr
    k = arch.muxes
    width = min(arch.layers[layer + 1 :])
    for m in range(layer + 1, len(arch.layers)):
        q, mb = arch.layer_inputs[m], arch.mux_bits[m]
        for j in range(width):
            src = (j + rotation * width) % arch.layers[layer] if m == layer + 1 else j
            sel = muxes(src, q, mb)
            fe = code
            if isinstance(sel, tuple):  # the fallback setting names its own code
                fe, sel = sel
            row = arch.layer_start[m] + j
            c[row, :k] = sel
            c[row, k] = fe


def plan(arch: Architecture, vectors: int, seed: int, *, per_config: int = 10) -> Plan:
    """Directed configurations first, then random ones, ``per_config`` vectors each.

    Directed: for each layer, each code its FE field can hold at every FAB of
    the layer, and each code its mux fields can hold at every mux of the
    layer; the later layers pass that layer's FABs through to the outputs
    (:func:`transparent`), in as many rotations as it takes to see every FAB.
    Then the all-zero and the all-one configuration.
    """
    if per_config < 1:
        raise VpldError(field="per_config", value=per_config, expected="at least 1")
    rng = np.random.default_rng(seed)
    k = arch.muxes
    lim = field_limits(arch)
    tr = transparent(arch)
    configs, kinds = [], []
    for l in range(len(arch.layers)):
        lo, hi = arch.layer_start[l], arch.layer_start[l + 1]
        later = arch.layers[l + 1 :]
        rotations = 1 if not later or tr is None else -(-arch.layers[l] // min(later))
        for r in range(rotations):
            for code in range(1 << arch.fe_bits):
                c = random_configs(arch, 1, rng)[0]
                c[lo:hi, k] = code
                _observe(arch, c, l, r, tr)
                configs.append(c)
                kinds.append(f"layer {l + 1} fe={code}" + ("" if code < arch.table.size else " (out of range)"))
            for v in range(1 << arch.mux_bits[l]):
                c = random_configs(arch, 1, rng)[0]
                c[lo:hi, :k] = v
                _observe(arch, c, l, r, tr)
                configs.append(c)
                kinds.append(f"layer {l + 1} mux={v}" + ("" if v < arch.layer_inputs[l] else " (out of range)"))
    configs += [np.zeros_like(lim), lim - 1]
    kinds += ["all-zero", "all-one"]
    n_directed = len(configs)
    n_random = max(0, -(-vectors // per_config) - n_directed)
    cfg = np.concatenate([np.stack(configs), random_configs(arch, n_random, rng)])
    kinds += ["random"] * n_random
    x = random_inputs(arch, (cfg.shape[0], per_config), rng)
    if not arch.hardware.fixed and per_config >= 2:  # the all-zero and all-one inputs, under every directed config
        x[:n_directed, 0] = 0
        x[:n_directed, 1] = 1
    return Plan(cfg, x, kinds)


def coverage(arch: Architecture, configs: np.ndarray) -> dict[str, Any]:
    """Which FE codes each FAB and which select values each multiplexer received."""
    k = arch.muxes
    lim = field_limits(arch)
    per_fab = []
    fe_hit = fe_oor = mux_hit = mux_total = 0
    for f in range(arch.n_fabs):
        l = int(np.searchsorted(arch.layer_start, f, side="right") - 1)
        fe = np.unique(configs[:, f, k])
        in_range = int((fe < arch.table.size).sum())
        muxes = [int(np.unique(configs[:, f, j]).size) for j in range(k)]
        fe_hit += in_range
        fe_oor += int(fe.size - in_range)
        mux_hit += sum(muxes)
        mux_total += k * int(lim[f, 0])
        per_fab.append({
            "layer": l + 1, "fab": f - int(arch.layer_start[l]), "fe_functions_hit": in_range,
            "fe_out_of_range_hit": int(fe.size - in_range), "mux_values_hit": muxes, "mux_values": int(lim[f, 0]),
        })
    fe_total = arch.n_fabs * arch.table.size
    oor_total = arch.n_fabs * ((1 << arch.fe_bits) - arch.table.size)
    return {
        "fe_functions": {"hit": fe_hit, "total": fe_total, "fraction": fe_hit / fe_total},
        "fe_out_of_range_codes": {"hit": fe_oor, "total": oor_total, "fraction": fe_oor / oor_total if oor_total else 1.0},
        "mux_values": {"hit": mux_hit, "total": mux_total, "fraction": mux_hit / mux_total},
        "per_fab": per_fab,
    }


def reference_outputs(arch: Architecture, p: Plan) -> np.ndarray:
    """The software's outputs [C, V, outputs] as integer codes (bits for digital)."""
    if arch.hardware.fixed:
        from ..fixed import FixedVPLD

        model = FixedVPLD(arch)
        return np.stack([model.evaluate(p.configs[c : c + 1], p.inputs[c])[0] for c in range(len(p.configs))])
    from ..soft import compile

    soft = compile(arch)
    return np.stack([soft.evaluate(p.configs[c : c + 1], p.inputs[c], check=False)[0]
                     for c in range(len(p.configs))]).astype(np.int64)


def _fields(arch: Architecture, config: np.ndarray) -> list[dict]:
    out = []
    for l in range(len(arch.layers)):
        for i in range(arch.layers[l]):
            row = config[arch.layer_start[l] + i]
            out.append({"layer": l + 1, "fab": i, **{f"m{j}": int(row[j]) for j in range(arch.muxes)},
                        "fe": int(row[arch.muxes])})
    return out


def check(
    arch: Architecture,
    *,
    bus: str = "axi",
    vectors: int = 2000,
    seed: int = 0,
    per_config: int = 10,
    driver: str | None = None,
    fault: Any = None,
    wave_dir: Path | None = None,
    model: str = "bus",
    chunk: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    replay: tuple[np.ndarray, np.ndarray] | None = None,
    master: str | None = None,
    evaluator: Any = None,
) -> dict[str, Any]:
    """Run the plan through the simulated EHW on ``bus``; the report (JSON-able).

    ``master``: ``"fast"`` (the C++ bus master inside the Verilator model, the
    default) or ``"cocotb"`` (the per-clock cocotb masters); see
    :mod:`vpld_hw.cosim.ehw`. ``chunk``: configurations per request (default
    2000 on the fast path, 200 through cocotb). On a mismatch the report's
    ``first_mismatch`` has the configuration, the input, both outputs and the
    diagnosis; ``wave_dir`` receives the waveforms. ``replay`` = (one
    configuration [n_fabs, muxes+1], its input vectors [V, inputs] as bits or
    codes) runs just those instead of the plan (e.g. a counterexample of
    ``vpld-hw prove``). ``evaluator``: an open driver Evaluator of real hardware
    (:class:`vpld_hw.driver.evaluator.BoardEvaluator`, ``vpld-hw board check``) to run the plan
    through instead of the simulation (left open; no diagnosis or waveforms: the simulated design
    is not what differs).
    """
    from contextlib import nullcontext

    from .ehw import EhwSimEvaluator, resolve_master

    board = evaluator is not None
    if board and (fault is not None or wave_dir is not None):
        raise VpldError("a fault or waveforms belong to the simulated EHW", field="--fault" if fault else "--wave-dir",
                        value=fault.describe() if fault else str(wave_dir), expected="nothing with a real board")
    master = None if board else resolve_master(master, driver)
    chunk = chunk or (2000 if board or master == "fast" else 200)
    if replay is None:
        p = plan(arch, vectors, seed, per_config=per_config)
    else:
        p = Plan(np.asarray(replay[0], dtype=np.int64)[None], np.asarray(replay[1], dtype=np.int64)[None], ["replay"])
        per_config = p.inputs.shape[1]
    t0 = time.perf_counter()
    want = reference_outputs(arch, p)
    soft_s = time.perf_counter() - t0
    got = np.empty_like(want)
    t0 = time.perf_counter()
    opened = nullcontext(evaluator) if board else EhwSimEvaluator(arch, bus=bus, driver=driver, fault=fault,
                                                                   model=model, master=master)
    with opened as ev:
        start_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        for c0 in range(0, len(p.configs), chunk):
            got[c0 : c0 + chunk] = ev.evaluate_grouped(p.configs[c0 : c0 + chunk], p.inputs[c0 : c0 + chunk], codes=True)
            if progress:
                progress(min(len(p.configs), c0 + chunk) * per_config, p.vectors)
        run_s = time.perf_counter() - t1
        totals = ev.totals()
        build_s = getattr(ev, "build_seconds", 0.0)
    if board:
        bus = ev.bus_kind
    bad = np.argwhere((got != want).any(axis=2))
    report: dict[str, Any] = {
        "arch": arch.name, "backend": ev.backend, "bus": bus, "driver": None if board else driver or bus,
        "master": master, "seed": seed, "per_config": per_config,
        "rung": "on the board (random and directed vectors through its bus)" if board
        else "sampled (random and directed vectors through the bus)",
        "fault": None if fault is None else fault.describe(),
        "vectors": p.vectors, "configurations": len(p.configs),
        "directed_configurations": sum(k != "random" for k in p.kinds),
        "mismatches": int(len(bad)),
        "mismatching_configurations": int(np.unique(bad[:, 0]).size) if len(bad) else 0,
        "vectors_per_second": p.vectors / run_s if run_s > 0 else None,
        "coverage": coverage(arch, p.configs),
    }
    if board:  # the board's own counts: bus words, commits, and the link's frames and bytes
        report["seconds"] = {"board": run_s, "software": soft_s}
        report["bus_cost"] = {k: totals[k] for k in ("bus_reads", "bus_writes", "commits", "frames", "bytes_out",
                                                     "bytes_in", "requests") if k in totals}
    else:
        report["seconds"] = {"simulation": run_s, "simulator_start": start_s, "build_or_cache": build_s,
                             "software": soft_s, "simulator_cpu": totals["sim_cpu_s"]}
        report["bus_cost"] = {k: totals[k] for k in ("bus_reads", "bus_writes", "cycles", "commits", "requests")}
        report["clocks_per_second"] = totals["cycles"] / run_s if run_s > 0 else None
        report["cycles_per_vector"] = totals["cycles"] / p.vectors
    if len(bad):
        c, v = (int(i) for i in bad[0])
        first = {
            "configuration": c, "purpose": p.kinds[c], "vector": v,
            "input": p.inputs[c, v].tolist(), "hardware": got[c, v].tolist(), "software": want[c, v].tolist(),
            "cbs": _fields(arch, p.configs[c]),
        }
        failing = [int(i) for i in bad[bad[:, 0] == c][:, 1]]
        if not board:
            first["diagnosis"] = _diagnose(arch, p.configs[c], p.inputs[c][failing], fault, wave_dir)
        if wave_dir is not None:
            replay = _bus_wave_fast if master == "fast" else _bus_wave
            first["bus_wave"] = str(replay(arch, bus, fault, p.configs[c], p.inputs[c][failing], wave_dir))
        report["first_mismatch"] = first
        report["mismatch_examples"] = [
            {"configuration": int(a), "vector": int(b), "purpose": p.kinds[int(a)]} for a, b in bad[:20]
        ]
    return report


def _diagnose(arch, config, x, fault, wave_dir) -> dict:
    from .bulk import diagnose

    wave = None if wave_dir is None else Path(wave_dir) / f"{arch.name}-core-trace.fst"
    if wave is not None:
        wave.parent.mkdir(parents=True, exist_ok=True)
    return diagnose(arch, config, x, fault=fault, wave=wave)


def _bus_wave(arch, bus, fault, config, x, wave_dir) -> Path:
    """Replay one configuration and its failing vectors through the bus on a waveform build."""
    from ..driver.vpld import VpldProtocol
    from .runner import build, run_script

    b = build(arch, bus, fault=fault, waves=True)
    proto = VpldProtocol(b.regmap, cache=False)
    ops: list[dict] = []
    for w, off in zip(proto.config_words(config)[0].tolist(), proto.cbs_offsets):
        ops.append(_write_op(bus, b.regmap, off, int(w)))
    ops.append(_write_op(bus, b.regmap, proto.control_offset, 1))
    if bus == "pio":
        ops.append(_write_op(bus, b.regmap, proto.control_offset, 0))
    for xw in proto.input_words(x):
        ops += [_write_op(bus, b.regmap, off, int(w)) for off, w in zip(proto.in_offsets, xw.tolist())]
        ops.append({"op": "wait", "cycles": proto.latency + 1})
        ops += [_read_op(bus, b.regmap, off) for off in proto.out_offsets]
    wave = Path(wave_dir) / f"{arch.name}-{bus}-failing.{'fst' if '--trace-fst' in _trace_args_here() else 'vcd'}"
    wave.parent.mkdir(parents=True, exist_ok=True)
    run_script(b, ops, wave=wave)
    return wave


def _bus_wave_fast(arch, bus, fault, config, x, wave_dir) -> Path:
    """Replay one configuration and its failing vectors through the bus on a traced bus-functional
    model: the board driver's own operations (CBS writes, commit, input writes, output reads)."""
    from ..driver.vpld import VpldDriver
    from .bfm import BfmBus, BfmProcess, build_bfm

    b = build_bfm(arch, bus, fault=fault, trace=True)
    wave = Path(wave_dir) / f"{arch.name}-{bus}-failing.{b.wave_format}"
    wave.parent.mkdir(parents=True, exist_ok=True)
    with BfmProcess(b, wave=wave) as proc:
        drv = VpldDriver(BfmBus(proc, bus), b.regmap_for(bus), cache=False, backend="ehw-sim")
        drv.check_identity()
        drv.evaluate(config, x)
    return wave


def _trace_args_here() -> list[str]:
    from ..toolchain import verilator_env
    from .verilator import trace_args

    return trace_args(verilator_env())


def _pio_reg(regmap: dict, offset: int) -> dict:
    return next(r for r in regmap["registers"] if r["offset"] == offset)


def _write_op(bus: str, regmap: dict, offset: int, value: int) -> dict:
    if bus != "pio":
        return {"op": "write", "addr": offset, "data": value}
    r = _pio_reg(regmap, offset)  # a PIO register is a slice of its conduit
    return {"op": "pio_slice", "port": r["port"], "lsb": r["port_lsb"], "width": r["width"], "value": value}


def _read_op(bus: str, regmap: dict, offset: int) -> dict:
    if bus != "pio":
        return {"op": "read", "addr": offset}
    return {"op": "pio_get", "port": _pio_reg(regmap, offset)["port"]}


def format_report(rep: dict) -> str:
    """A few lines for the terminal."""
    cov = rep["coverage"]
    if rep.get("backend") == "ehw-board":
        cost = rep["bus_cost"]
        where = f"the board over {rep['bus']}"
        speed = (f"{rep['vectors_per_second']:.0f} vectors/s, {cost['bus_reads']} reads, {cost['bus_writes']} writes"
                 + (f", {cost['bytes_out'] + cost['bytes_in']} bytes on the link" if "bytes_out" in cost else ""))
    else:
        where = f"{rep['driver']} ({rep.get('master', 'cocotb')} master)"
        speed = f"{rep['vectors_per_second']:.0f} vectors/s, {rep['cycles_per_vector']:.1f} bus clocks per vector"
    lines = [
        f"{rep['arch']} over {where}: {rep['vectors']} vectors ({rep['configurations']} configurations, "
        f"{rep['directed_configurations']} directed), {rep['mismatches']} mismatches, {speed}",
        f"coverage: FE functions {cov['fe_functions']['hit']}/{cov['fe_functions']['total']}, "
        f"out-of-range FE codes {cov['fe_out_of_range_codes']['hit']}/{cov['fe_out_of_range_codes']['total']}, "
        f"mux values {cov['mux_values']['hit']}/{cov['mux_values']['total']}",
    ]
    first = rep.get("first_mismatch")
    if first:
        d = first.get("diagnosis") or {"message": "the board differs from the software model (a board has no probes "
                                                  "to locate it; the report's cbs lists every field)"}
        lines.append(
            f"FIRST MISMATCH: configuration {first['configuration']} ({first['purpose']}), vector {first['vector']}: "
            f"hardware {first['hardware']} != software {first['software']}"
        )
        lines.append(f"  input {first['input']}")
        lines.append(f"  {d.get('message') or d.get('summary') or d}")
        for key in ("wave", "bus_wave"):
            w = d.get(key) if key == "wave" else first.get(key)
            if w:
                lines.append(f"  waveform: {w}")
    return "\n".join(lines)
