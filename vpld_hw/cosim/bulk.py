"""Bulk co-simulation: millions of vectors through a Verilator C++ harness, and
the diagnosis that names where hardware and software first differ.

The cocotb path (the bus drivers) proves the register file and the bus; it
pays a Python round trip per bus transaction. The bulk path proves the core:
the probed core (:class:`vpld_hw.gen.top.ProbedCore`, the live CBS as a port)
is Verilated together with ``harness.cpp``, which reads a binary job file
(configurations as packed CBS words, input vectors as packed words, vectors per
configuration) and streams one vector per evaluation, or per clock for a
pipelined core, flushing the pipeline at each configuration change (see the
harness for why). The results are compared with the software VPLD bit for bit:
:class:`~vpld_hw.soft.SoftVPLD` for digital architectures,
:class:`~vpld_hw.fixed.FixedVPLD` (integer codes) for float ones.

On a mismatch :func:`diagnose` reruns the failing vectors on the same core
with every FAB's mux and FE outputs recorded (``probe``), and walks the
signal flow (layer 1 FAB 0 mux 0, ..., FE, FAB 1, ..., layer 2, ..., the
outputs) against :func:`soft_signals` to name the first field that differs.

Builds are cached in ``cache_dir("verilator-bulk")`` under a key of the
architecture's ``hw_hash``, the fault, the generator's fingerprint, the
harness source and the tool versions.

Command line (the long campaign; ``vpld-hw cosim check --bulk`` wraps it)::

    python -m vpld_hw.cosim.bulk hexapod-5-5 --vectors 1000000 --seed 1 --json out.json
"""

from __future__ import annotations

import hashlib
import json
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from ..arch import Architecture, resolve
from ..cache import cache_dir, staged_dir, write_atomic
from ..cbs import check_configs
from ..cbs import random_configs as random_configs_of
from ..errors import VpldError
from ..gen.faults import Fault
from .verilator import (
    check_compilers,
    compiler_version,
    copy_harness,
    cpu_id,
    harness_hash,
    have_lz4,
    reuse_runtime,
    run_logged,
    runtime_dir,
    save_runtime,
    tool_versions,
)

__all__ = [
    "BulkBuild",
    "BulkRun",
    "bench_bulk",
    "build_bulk",
    "build_many",
    "bulk_check",
    "diagnose",
    "pack_fields",
    "pack_signals",
    "random_configs",
    "random_inputs",
    "run_bulk",
    "soft_outputs",
    "soft_signals",
    "unpack_fields",
    "unpack_signals",
]

HARNESS = Path(__file__).with_name("harness.cpp")
MAGIC = b"VPLDBLK1"
CACHE = "verilator-bulk"
# C++ optimisation. Model and harness: -O3 for this CPU. Measured in CPU time
# per vector against -O2 (three alternating runs each, one process):
# hexapod-8-8-8-8-5 350k -> 510k (-O3) -> 770k (-O3 -march=native) vectors/s;
# the cache key then names the CPU, so a shared cache never hands a build to
# a machine that cannot run it. The Verilator run-time library is not on the
# hot path: portable -O2. Traced builds serve a diagnosis of a few vectors and
# the mutation test's short checks: unoptimised, they compile in about half
# the time and still run a few hundred thousand vectors/s.
OPT_FAST = "-O3 -march=native"
OPT_RUNTIME = "-O2"
OPT_TRACE = "-O0"
TRACE_CODES = {"fst": 1, "vcd": 2}  # VPLD_TRACE in harness.cpp
PROBE_LIMIT = 4096
_GEN_LOCK = threading.Lock()  # vectors a run may probe (each probe record is a whole probe port)


# --------------------------------------------------------------------------- packing


def _words(bits: int) -> int:
    return max(1, -(-bits // 32))


def pack_fields(values: np.ndarray, offsets: Sequence[int], widths: Sequence[int], total_bits: int) -> np.ndarray:
    """Rows of field values ``[N, F]`` -> packed little-endian 32-bit words ``[N, words]``.

    Field ``f`` occupies bits ``offsets[f] .. offsets[f] + widths[f] - 1`` (LSB
    first), the packing of :mod:`vpld_hw.cbs` and of the core's ``x`` port.
    Values are taken modulo ``2**width`` (two's complement codes pack as the
    hardware holds them); callers check ranges first.
    """
    v = np.asarray(values, dtype=np.int64)
    n = v.shape[0]
    out = np.zeros((n, _words(total_bits) + 1), dtype=np.uint64)  # one spare word for straddling fields
    for f, (off, w) in enumerate(zip(offsets, widths)):
        if w == 0:
            continue
        u = (v[:, f] & ((1 << w) - 1)).astype(np.uint64)
        word, shift = divmod(int(off), 32)
        # a field of up to 32 bits spans at most two words
        out[:, word] |= (u << np.uint64(shift)) & np.uint64(0xFFFFFFFF)
        if shift + w > 32:
            out[:, word + 1] |= u >> np.uint64(32 - shift)
    return out[:, :-1].astype(np.uint32)


def unpack_fields(words: np.ndarray, offsets: Sequence[int], widths: Sequence[int], *, signed: bool = False) -> np.ndarray:
    """Inverse of :func:`pack_fields`: ``[N, words]`` -> ``[N, F]`` int64 (sign-extended if ``signed``)."""
    w64 = np.concatenate([np.asarray(words, dtype=np.uint64), np.zeros((words.shape[0], 1), np.uint64)], axis=1)
    out = np.empty((w64.shape[0], len(offsets)), dtype=np.int64)
    for f, (off, w) in enumerate(zip(offsets, widths)):
        word, shift = divmod(int(off), 32)
        pair = w64[:, word] | (w64[:, word + 1] << np.uint64(32))
        u = ((pair >> np.uint64(shift)) & np.uint64((1 << w) - 1)).astype(np.int64)
        if signed:
            u = np.where(u >= (1 << (w - 1)), u - (1 << w), u)
        out[:, f] = u
    return out


def pack_signals(codes: np.ndarray, w: int) -> np.ndarray:
    """Signal vectors ``[N, n]`` of ``w``-bit codes -> port words (signal i = bits w*i ..)."""
    v = np.asarray(codes)
    n_sig = v.shape[1]
    words = _words(n_sig * w)
    if w == 1:  # bit vectors: numpy packs 8 per byte
        b = np.packbits(v.astype(np.uint8), axis=1, bitorder="little")
    elif w in (8, 16, 32):
        b = np.ascontiguousarray(v, dtype=f"<i{w // 8}").view(np.uint8).reshape(v.shape[0], -1)  # wraps = two's complement
    else:
        return pack_fields(v, [i * w for i in range(n_sig)], [w] * n_sig, n_sig * w)
    out = np.zeros((v.shape[0], words * 4), dtype=np.uint8)
    out[:, : b.shape[1]] = b
    return out.view("<u4")


def unpack_signals(words: np.ndarray, n_sig: int, w: int, *, signed: bool) -> np.ndarray:
    """Inverse of :func:`pack_signals`: port words -> ``[N, n_sig]`` codes (uint8 bits, else int32/int64)."""
    words = np.ascontiguousarray(words, dtype="<u4")
    if words.shape[0] == 0:
        return np.zeros((0, n_sig), dtype=np.int64)
    b = words.view(np.uint8).reshape(words.shape[0], -1)
    if w == 1:
        return np.unpackbits(b, axis=1, count=n_sig, bitorder="little")
    if w in (8, 16, 32):
        kind = "i" if signed else "u"
        return np.ascontiguousarray(b[:, : n_sig * w // 8]).view(f"<{kind}{w // 8}").astype(np.int64 if w == 32 else np.int32)
    return unpack_fields(words, [i * w for i in range(n_sig)], [w] * n_sig, signed=signed)


def _cbs_layout(arch: Architecture) -> tuple[list[int], list[int]]:
    return arch.field_offsets.ravel().tolist(), arch.field_widths.ravel().tolist()


def _signed(arch: Architecture) -> bool:
    return arch.datatype != "digital"


# --------------------------------------------------------------------------- input checks


def _code_range(arch: Architecture) -> tuple[int, int]:
    if arch.datatype == "digital":
        return 0, 1
    w = arch.hardware.word_bits
    return -(1 << (w - 1)), (1 << (w - 1)) - 1


def _check_x(arch: Architecture, x: Any, field: str = "x") -> np.ndarray:
    """Input vectors ``[N, inputs]`` checked: uint8 bits (digital) or int32 W-bit codes (fixed point)."""
    if arch.datatype != "digital" and not arch.hardware.fixed:
        raise VpldError("the hardware needs a Q format", field="hardware.qformat", value=None,
                        expected="a fixed-point float architecture")
    a = np.asarray(x)
    if a.ndim != 2 or a.shape[1] != arch.inputs:
        raise VpldError(field=f"{field}.shape", value=tuple(a.shape),
                        expected=f"[N, {arch.inputs}] (N input vectors of {arch.name})")
    if a.dtype.kind not in "biu":
        raise VpldError(field=f"{field}.dtype", value=str(a.dtype),
                        expected="integer codes (bits, or fixed-point codes from vpld_hw.fixed.to_fixed)")
    lo, hi = _code_range(arch)
    if a.dtype.kind in "bu" and arch.datatype == "digital":
        bad = a > 1  # the common case, no sign to test
    else:
        bad = (a < lo) | (a > hi)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        what = "a bit 0 or 1" if arch.datatype == "digital" else (
            f"a {arch.hardware.word_bits}-bit code {lo}..{hi} ({arch.hardware.qformat})")
        raise VpldError(field=f"{field}[{i}][{j}]", value=int(a[i, j]), expected=what)
    return np.ascontiguousarray(a, dtype=np.uint8 if arch.datatype == "digital" else np.int32)


def _check_counts(n_configs: int, n_vectors: int, vectors_per_config: Any) -> np.ndarray:
    if vectors_per_config is None:
        if n_configs != 1:
            raise VpldError(field="vectors_per_config", value=None,
                            expected=f"counts for {n_configs} configurations (an int or one count each)")
        return np.array([n_vectors], dtype=np.int64)
    if isinstance(vectors_per_config, (int, np.integer)) and not isinstance(vectors_per_config, bool):
        counts = np.full(n_configs, int(vectors_per_config), dtype=np.int64)
    else:
        counts = np.asarray(vectors_per_config)
        if counts.ndim != 1 or counts.shape[0] != n_configs or counts.dtype.kind not in "iu":
            raise VpldError(field="vectors_per_config", value=tuple(counts.shape),
                            expected=f"an int or {n_configs} integer counts")
        counts = counts.astype(np.int64)
    if (counts < 0).any() or int(counts.sum()) != n_vectors:
        raise VpldError(field="vectors_per_config", value=int(counts.sum()),
                        expected=f"non-negative counts adding up to the {n_vectors} input vectors")
    return counts


# --------------------------------------------------------------------------- build


@dataclass(frozen=True)
class BulkBuild:
    arch: Architecture
    fault: Fault | None
    trace: bool
    wave_format: str | None  # "fst", "vcd" or None
    module: str
    directory: Path
    build_seconds: float  # of the build that made this cache entry
    cached: bool  # True if this call found it in the cache

    @property
    def binary(self) -> Path:
        return self.directory / "obj" / "harness"


def _top_header(arch: Architecture, module: str, trace: str | None) -> str:
    w = arch.hardware.word_bits
    k1 = arch.muxes + 1
    pipelined = arch.hardware.pipeline == "layer"
    # probe segments and the clock each is seen (after the vector entered): layer l's
    # multiplexers at l * (1 + fe_stages), its FE outputs fe_stages clocks later
    n_fe = arch.hardware.fe_stages
    per_layer = 1 + n_fe
    segs: list[tuple[int, int, int]] = []
    for l in range(arch.n_layers):
        lo, hi = arch.layer_start[l], arch.layer_start[l + 1]
        if not n_fe:
            segs.append((lo * k1 * w, hi * k1 * w, l))
            continue
        for f in range(lo, hi):
            segs.append((f * k1 * w, (f * k1 + arch.muxes) * w, l * per_layer))
            segs.append(((f * k1 + arch.muxes) * w, (f + 1) * k1 * w, l * per_layer + n_fe))
    lat = max(arch.latency - 1, 0)
    if arch.hardware.fold:  # the probe is held in registers: read with the outputs, at the end
        lat = arch.latency
    return "\n".join([
        "// generated by vpld_hw.cosim.bulk for one core",
        "#pragma once",
        f'#include "V{module}.h"',
        f"typedef V{module} Top;",
        f"#define VPLD_PIPELINED {int(pipelined)}",
        f"#define VPLD_FOLD {int(bool(arch.hardware.fold))}",
        f"#define VPLD_TRACE {TRACE_CODES.get(trace or '', 0)}",
        f"#define VPLD_LAYERS {arch.n_layers}",
        f"#define VPLD_LAT {lat}",
        f"#define PROBE_SEGS {len(segs)}",
        f"#define CBS_BITS {arch.cbs_bits}",
        f"#define X_BITS {arch.inputs * w}",
        f"#define Y_BITS {arch.outputs * w}",
        f"#define PROBE_BITS {arch.n_fabs * k1 * w}",
        "static const unsigned PROBE_SEG_LO[] = {" + ", ".join(str(a) for a, _, _ in segs) + "};",
        "static const unsigned PROBE_SEG_HI[] = {" + ", ".join(str(b) for _, b, _ in segs) + "};",
        "static const unsigned PROBE_SEG_AT[] = {" + ", ".join(str(c) for _, _, c in segs) + "};",
        "",
    ])


def build_bulk(arch: Architecture | str, *, fault: Fault | None = None, trace: bool = False) -> BulkBuild:
    """The cached Verilator build of the probed core (with ``fault``) and the harness.

    ``trace=True``: a build that can write a waveform (FST; VCD where the lz4
    headers FST needs are missing), compiled with less optimisation.
    """
    from ..gen.emit import LINT_WAIVERS, generator_fingerprint, probed_core_verilog
    from ..toolchain import verilator_env

    arch = resolve(arch)
    if fault is not None:
        fault = fault.check(arch)
    env = verilator_env()
    check_compilers(env)
    wave_format = ("fst" if have_lz4(env) else "vcd") if trace else None
    opt = OPT_TRACE if trace else OPT_FAST
    runtime_opt = OPT_TRACE if trace else OPT_RUNTIME
    versions = tool_versions(env) + " " + compiler_version(env)
    key = hashlib.sha256("\0".join([
        arch.hw_hash, fault.key() if fault else "-", generator_fingerprint(),
        harness_hash(HARNESS), versions, wave_format or "-", opt, runtime_opt,
        cpu_id() if "-march=native" in opt else "-",
    ]).encode()).hexdigest()[:16]
    tag = ("-fault" if fault else "") + ("-trace" if trace else "")
    entry = cache_dir(CACHE) / f"{arch.name}{tag}-{key}"
    if (entry / "ok").is_file():
        info = json.loads((entry / "ok").read_text())
        return BulkBuild(arch, fault, trace, wave_format, info["module"], entry, info["build_seconds"], True)

    t0 = time.perf_counter()
    with staged_dir(entry, replace=False) as tmp:
        with _GEN_LOCK:  # Amaranth and its Yosys run in this process: one elaboration at a time
            module, text = probed_core_verilog(arch, fault=fault)
        (tmp / f"{module}.v").write_text(text)
        copy_harness(HARNESS, tmp, "harness.cpp")
        (tmp / "bulk_top.h").write_text(_top_header(arch, module, wave_format))
        cmd = [
            "verilator", "--cc", "--exe",
            "--top-module", module, "--Mdir", str(tmp / "obj"), "-o", "harness",
            "--x-assign", "0", "--x-initial", "0", "-Wno-fatal", str(LINT_WAIVERS),
            "-O3",
        ]
        if wave_format == "fst":
            cmd.append("--trace-fst")
        elif wave_format == "vcd":
            cmd.append("--trace")
        cmd += [str(tmp / f"{module}.v"), str(tmp / "harness.cpp")]
        log = run_logged(cmd, env, tmp / "build.log", module, "Verilator", "the bulk harness")
        runtime = runtime_dir(versions, wave_format, runtime_opt)
        reused = reuse_runtime(runtime, tmp / "obj")
        make = ["make", "-C", str(tmp / "obj"), "-f", f"V{module}.mk", "-j", "2",
                f"OPT_FAST={opt}", f"OPT_SLOW={'-O1' if opt != '-O0' else opt}", f"OPT_GLOBAL={runtime_opt}"]
        log += run_logged(make, env, tmp / "build.log", module, "C++ build", "the bulk harness", prefix=log)
        if not (tmp / "obj" / "harness").is_file():
            raise VpldError(f"the C++ build made no harness:\n{log[-2000:]}", field="build", value=module)
        if not reused:
            save_runtime(runtime, tmp / "obj")
        seconds = time.perf_counter() - t0
        (tmp / "ok").write_text(json.dumps({"module": module, "build_seconds": seconds, "key": key}) + "\n")
    return BulkBuild(arch, fault, trace, wave_format, module, entry, seconds, False)


def build_many(requests: Sequence[tuple[Architecture | str, dict]], *, jobs: int = 4) -> list[BulkBuild]:
    """Several builds at once: ``[(arch, {"fault": ..., "trace": ...}), ...]`` -> their BulkBuilds.

    The C++ compiles run in parallel (each already uses ``make -j 2``); a
    first build of each kind (traced or not) runs before the others so the
    Verilator run-time library is compiled once, not by every build.
    """
    from concurrent.futures import ThreadPoolExecutor

    results: dict[int, BulkBuild] = {}
    first: dict[bool, int] = {}
    for i, (_, kw) in enumerate(requests):
        first.setdefault(bool(kw.get("trace", False)), i)
    with ThreadPoolExecutor(max(1, jobs)) as pool:
        for stage in (list(first.values()), [i for i in range(len(requests)) if i not in first.values()]):
            futures = {i: pool.submit(build_bulk, requests[i][0], **requests[i][1]) for i in stage}
            results.update({i: f.result() for i, f in futures.items()})
    return [results[i] for i in range(len(requests))]


# --------------------------------------------------------------------------- run


@dataclass
class BulkRun:
    y: np.ndarray  # [N, outputs]: uint8 bits (digital) or int32 codes
    probes: np.ndarray  # [n_probe, n_fabs, muxes+1] int32 codes, rows in probe order
    seconds: float  # the harness's streaming loop
    cpu_seconds: float  # its CPU time (what a loaded machine's wall clock hides)
    wall_seconds: float  # numpy in to numpy out (packing, files, process, unpacking)
    cycles: int
    wave: Path | None
    jobs: int = 1  # harness processes that ran at once (seconds: the longest one's loop)


def run_bulk(
    arch: Architecture | str,
    configs: Any,
    x: Any,
    *,
    vectors_per_config: Any = None,
    probe: Sequence[int] | None = None,
    fault: Fault | None = None,
    wave: str | Path | None = None,
    build: BulkBuild | None = None,
    jobs: int = 1,
) -> BulkRun:
    """Run input vectors ``x`` [N, inputs] through the simulated core.

    ``configs`` [C, n_fabs, muxes+1] (any code that fits its field); the first
    ``vectors_per_config[0]`` vectors (an int: the same count for every
    configuration) run under configuration 0, and so on. ``probe``: vector
    indices whose per-FAB mux and FE outputs to record. ``wave``: write a
    waveform there (needs a traced build; one is built if ``build`` is not
    given). ``jobs``: harness processes run at once, each on a contiguous
    share of the configurations (the machine's cores; one when writing a
    waveform).
    """
    if not isinstance(jobs, (int, np.integer)) or isinstance(jobs, bool) or jobs < 1:
        raise VpldError(field="jobs", value=jobs, expected="a positive integer")
    arch = resolve(arch)
    t0 = time.perf_counter()
    cfg = check_configs(arch, configs, strict=False)
    if cfg.ndim == 2:
        cfg = cfg[None]
    xs = _check_x(arch, x)
    counts = _check_counts(cfg.shape[0], xs.shape[0], vectors_per_config)
    idx = np.array(sorted({int(i) for i in probe}) if probe is not None else [], dtype=np.int64)
    if idx.size and (idx[0] < 0 or idx[-1] >= xs.shape[0]):
        bad = int(idx[0] if idx[0] < 0 else idx[-1])
        raise VpldError(field="probe", value=bad, expected=f"vector indices 0..{xs.shape[0] - 1}")
    if idx.size > PROBE_LIMIT:
        raise VpldError(field="probe", value=int(idx.size), expected=f"at most {PROBE_LIMIT} probed vectors")
    if build is None:
        build = build_bulk(arch, fault=fault, trace=wave is not None)
    elif wave is not None and not build.trace:
        raise VpldError(field="wave", value=str(wave), expected="a traced build (build_bulk(..., trace=True))")
    if build.arch.hw_hash != arch.hw_hash:
        raise VpldError(field="build", value=build.arch.name, expected=f"a build of {arch.name}")

    w = arch.hardware.word_bits
    cbs_words = pack_fields(cfg.reshape(cfg.shape[0], -1), *_cbs_layout(arch), arch.cbs_bits)
    x_words = pack_signals(xs, w)
    y_words_n = _words(arch.outputs * w)
    p_words_n = _words(arch.n_fabs * (arch.muxes + 1) * w)
    starts = np.concatenate([[0], np.cumsum(counts)])
    chunks = _chunks(starts, 1 if wave is not None else jobs)
    with tempfile.TemporaryDirectory(prefix="vpld-bulk-") as tmp:
        procs = []
        for i, (c0, c1) in enumerate(chunks):
            v0, v1 = int(starts[c0]), int(starts[c1])
            pidx = idx[(idx >= v0) & (idx < v1)] - v0
            job, out = Path(tmp) / f"job{i}.bin", Path(tmp) / f"out{i}.bin"
            with open(job, "wb") as fh:
                fh.write(MAGIC)
                fh.write(struct.pack("<6IQ", cbs_words.shape[1], x_words.shape[1], y_words_n, p_words_n,
                                     c1 - c0, pidx.size, v1 - v0))
                fh.write(counts[c0:c1].astype("<u8").tobytes())
                fh.write(np.ascontiguousarray(cbs_words[c0:c1], dtype="<u4").tobytes())
                fh.write(np.ascontiguousarray(x_words[v0:v1], dtype="<u4").tobytes())
                fh.write(pidx.astype("<u8").tobytes())
            cmd = [str(build.binary), str(job), str(out)]
            if wave is not None:
                cmd.append(str(Path(tmp) / f"wave.{build.wave_format}"))
            procs.append((subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
                          out, v1 - v0, pidx.size))
        answers = [(p.communicate(), p.returncode) for p, *_ in procs]  # all run at once, then wait for each
        stats = []
        for (stdout, stderr), rc in answers:
            if rc != 0:
                raise VpldError(f"bulk harness failed (exit {rc}): {stderr.strip()[-1000:]}",
                                field="harness", value=str(build.binary))
            stats.append(json.loads(stdout.strip().splitlines()[-1]))
        raws = [(np.fromfile(out, dtype="<u4"), n, m) for _, out, n, m in procs]
        if wave is not None:
            wave = Path(wave)
            if wave.suffix.lower() in (".fst", ".vcd") and wave.suffix.lower() != f".{build.wave_format}":
                wave = wave.with_suffix(f".{build.wave_format}")  # say what the file holds (VCD without lz4)
            wave.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(Path(tmp) / f"wave.{build.wave_format}"), wave)
    n_sig = arch.n_fabs * (arch.muxes + 1)
    ys, ps = [], []
    for raw, n, m in raws:
        ys.append(unpack_signals(raw[: n * y_words_n].reshape(n, y_words_n), arch.outputs, w, signed=_signed(arch)))
        ps.append(unpack_signals(raw[n * y_words_n :].reshape(m, p_words_n), n_sig, w, signed=_signed(arch)))
    y = np.concatenate(ys) if ys else np.zeros((0, arch.outputs), dtype=np.int64)
    probes = (np.concatenate(ps) if ps else np.zeros((0, n_sig))).reshape(idx.size, arch.n_fabs, arch.muxes + 1)
    ydtype = np.uint8 if arch.datatype == "digital" else np.int32
    return BulkRun(y.astype(ydtype), probes.astype(np.int32),
                   max((st["seconds"] for st in stats), default=0.0), sum(st["cpu_seconds"] for st in stats),
                   time.perf_counter() - t0, sum(int(st["cycles"]) for st in stats), wave, len(chunks))


def _chunks(starts: np.ndarray, jobs: int) -> list[tuple[int, int]]:
    """Split the configurations into up to ``jobs`` runs of contiguous configurations, about equal in vectors."""
    n_cfg = len(starts) - 1
    jobs = max(1, min(int(jobs), n_cfg))
    cuts = np.searchsorted(starts, np.linspace(0, starts[-1], jobs + 1)[1:-1])
    edges = sorted({0, n_cfg, *(int(c) for c in cuts)})
    return list(pairwise(edges)) or [(0, n_cfg)]


# --------------------------------------------------------------------------- software side


def _truth_tables(arch: Architecture) -> np.ndarray:
    """Digital FE table as [functions, 2**arity] bits; minterm bit j = variable j (A = mux 0)."""
    from ..soft.reference import fe_functions

    k = arch.table.arity
    funcs = fe_functions(arch.table)
    return np.array([[f(*((m >> j) & 1 for j in range(k))) for m in range(1 << k)] for f in funcs], dtype=np.int64)


def soft_signals(arch: Architecture | str, config: Any, x: Any) -> np.ndarray:
    """The software's per-FAB mux outputs and FE output for each vector: ``[N, n_fabs, muxes+1]`` int64 codes.

    Written straight from the shared semantics (:mod:`vpld_hw.cbs`): each mux
    of a layer-1 FAB reads an input, of a later FAB a FAB output of the layer
    before; a mux code past the last signal reads 0; an FE code past the last
    function outputs 0; digital FEs are their truth tables, fixed-point FEs
    the rules of :mod:`vpld_hw.fixed`.
    """
    arch = resolve(arch)
    cfg = check_configs(arch, config, strict=False, field="config")
    if cfg.ndim != 2:
        raise VpldError(field="config.shape", value=tuple(cfg.shape), expected=f"one configuration [{arch.n_fabs}, {arch.muxes + 1}]")
    xs = _check_x(arch, x)
    n, k, table = xs.shape[0], arch.muxes, arch.table
    out = np.zeros((n, arch.n_fabs, k + 1), dtype=np.int64)
    if arch.datatype == "digital":
        truth = _truth_tables(arch)
    else:
        from ..fixed import FixedFormat, fe_function

        fmt = FixedFormat.of(arch.hardware)
    src = xs
    for layer in range(arch.n_layers):
        lo, hi = arch.layer_start[layer], arch.layer_start[layer + 1]
        count = arch.layer_inputs[layer]
        for f in range(lo, hi):
            for j in range(k):
                s = int(cfg[f, j])
                if s < count:
                    out[:, f, j] = src[:, s]
            lam = int(cfg[f, k])
            if lam >= table.size:
                continue  # FE codes without a function output 0
            ops = [out[:, f, j] for j in range(table.arity)]
            if arch.datatype == "digital":
                minterm = sum(op << j for j, op in enumerate(ops))
                out[:, f, k] = truth[lam][minterm]
            else:
                out[:, f, k] = fe_function(table, lam, ops, fmt)
        src = out[:, lo:hi, k]
    return out


def soft_outputs(arch: Architecture | str, configs: Any, x: Any, counts: Sequence[int]) -> np.ndarray:
    """The software VPLD's outputs for each vector under its configuration (the bulk layout).

    SoftVPLD for digital architectures (bits), FixedVPLD for float ones
    (integer codes): the evaluators the GA and the tasks use.
    """
    arch = resolve(arch)
    cfg = check_configs(arch, configs, strict=False)
    xs = _check_x(arch, x)
    if arch.datatype == "digital":
        from ..soft import SoftVPLD

        ev, xin, dtype = SoftVPLD(arch), xs, np.uint8

        def run(c, v):
            return ev.evaluate(c[None], v, check=False)[0]
    else:
        from ..fixed import FixedVPLD

        ev, xin, dtype = FixedVPLD(arch), xs, np.int32

        def run(c, v):
            return ev._run(c[None], v)[0]  # inputs checked above
    y = np.empty((xs.shape[0], arch.outputs), dtype=dtype)
    base = 0
    for c, n in enumerate(np.asarray(counts).tolist()):
        if n:
            y[base : base + n] = run(cfg[c], xin[base : base + n])
        base += n
    return y


def random_configs(arch: Architecture, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` configurations for a check: all-zero, all-ones (every field at its largest
    code), then alternately GA-like valid ones and ones drawn over each field's whole
    capacity (so out-of-range mux and FE codes appear wherever a field can hold them)."""
    cap = arch.field_capacity
    out = np.empty((n, *cap.shape), dtype=np.int32)
    out[0::2] = random_configs_of(arch, len(range(0, n, 2)), rng)
    out[1::2] = random_configs_of(arch, len(range(1, n, 2)), rng, codes="any")
    if n > 0:
        out[0] = 0
    if n > 1:
        out[1] = cap - 1
    return out


def random_inputs(arch: Architecture, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random input codes: bits, or for fixed point half over every code, half within [-2, 2]."""
    if arch.datatype == "digital":
        return rng.integers(0, 2, size=(n, arch.inputs), dtype=np.uint8)
    lo, hi = _code_range(arch)
    x = rng.integers(lo, hi + 1, size=(n, arch.inputs), dtype=np.int32)
    two = min(2 << arch.hardware.frac_bits, hi)
    half = rng.integers(-two, two + 1, size=(n, arch.inputs), dtype=np.int32)
    x[1::2] = half[1::2]
    return x


# --------------------------------------------------------------------------- check


def _cbs_field_of_bit(arch: Architecture, bit: int) -> tuple[int, int, str]:
    """(layer 1-based, FAB within layer, field name) that owns CBS bit ``bit``."""
    off, wid = arch.field_offsets, arch.field_widths
    hit = np.argwhere((off <= bit) & (bit < off + wid))[0]
    flat, slot = int(hit[0]), int(hit[1])
    layer = int(np.searchsorted(arch.layer_start, flat, side="right") - 1)
    return layer + 1, flat - arch.layer_start[layer], "fe" if slot == arch.muxes else f"m{slot}"


def bulk_check(
    arch: Architecture | str,
    vectors: int,
    *,
    seed: int,
    fault: Fault | None = None,
    vectors_per_config: int = 100,
    wave: str | Path | None = None,
    progress: Any = None,
    jobs: int = 1,
) -> dict:
    """Random configurations x random inputs through the bulk core, checked against the software VPLD.

    Returns (JSON-able) ``vectors``, ``configs``, ``mismatches`` (vectors with
    any output different), ``vectors_per_second`` (the harness loop alone;
    with ``jobs`` > 1 processes, the vectors over the longest one's loop),
    ``vectors_per_cpu_second`` (the same loop per CPU second: on a shared
    machine the steadier figure), ``vectors_per_second_end_to_end``
    (everything but the build: making the
    vectors, the harness run with its files, the software reference and the
    comparison), ``build_seconds`` (of this call: 0 when cached), ``coverage``
    (FE codes and mux codes hit per FAB, out-of-range ones included), and on a
    mismatch ``counterexample`` from :func:`diagnose`. ``wave``: where the
    diagnosis writes the waveform of the failing vectors; it makes the whole
    run use the traced build, so the diagnosis needs no second build.
    """
    arch = resolve(arch)
    if not isinstance(vectors, (int, np.integer)) or isinstance(vectors, bool) or vectors < 1:
        raise VpldError(field="vectors", value=vectors, expected="a positive integer")
    if not isinstance(vectors_per_config, (int, np.integer)) or vectors_per_config < 1:
        raise VpldError(field="vectors_per_config", value=vectors_per_config, expected="a positive integer")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise VpldError(field="seed", value=seed, expected="a non-negative integer")
    t_build = time.perf_counter()
    build = build_bulk(arch, fault=fault, trace=wave is not None)
    build_seconds = 0.0 if build.cached else time.perf_counter() - t_build

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    n_cfg = -(-int(vectors) // vectors_per_config)
    counts = np.full(n_cfg, vectors_per_config, dtype=np.int64)
    counts[-1] = int(vectors) - vectors_per_config * (n_cfg - 1)
    configs = random_configs(arch, n_cfg, rng)
    x = random_inputs(arch, int(vectors), rng)
    if progress:
        progress("hardware")
    hw = run_bulk(arch, configs, x, vectors_per_config=counts, build=build, jobs=jobs)
    if progress:
        progress("software")
    sw = soft_outputs(arch, configs, x, counts)
    bad = np.flatnonzero((hw.y != sw).any(axis=1))
    end_to_end = time.perf_counter() - t0

    owner = np.repeat(np.arange(n_cfg), counts)
    coverage = _coverage(arch, configs[counts > 0])
    result: dict[str, Any] = {
        "arch": arch.name,
        "seed": int(seed),
        "fault": None if fault is None else fault.describe(),
        "vectors": int(vectors),
        "configs": int(n_cfg),
        "vectors_per_config": int(vectors_per_config),
        "mismatches": int(bad.size),
        "mismatching_configs": int(np.unique(owner[bad]).size),
        "vectors_per_second": float(vectors / hw.seconds) if hw.seconds > 0 else None,
        "vectors_per_cpu_second": float(vectors / hw.cpu_seconds) if hw.cpu_seconds > 0 else None,
        "vectors_per_second_end_to_end": float(vectors / end_to_end),
        "harness_seconds": hw.seconds,
        "harness_cpu_seconds": hw.cpu_seconds,
        "harness_wall_seconds": hw.wall_seconds,
        "end_to_end_seconds": end_to_end,
        "clock_cycles": hw.cycles,
        "jobs": hw.jobs,
        "pipeline": arch.hardware.pipeline,
        "build_seconds": build_seconds,
        "build_cached": build.cached,
        "coverage": coverage,
        "counterexample": None,
    }
    if bad.size:
        c = int(owner[bad[0]])
        start = int(counts[:c].sum())
        local = bad[owner[bad] == c][:16]
        d = diagnose(arch, configs[c], x[local], fault=fault, wave=wave, build=build)
        if d.get("vector") is not None:
            d["vector"] = int(local[d["vector"]])  # index into this check's vectors
        d["config_index"] = c
        d["config_first_vector"] = start
        result["counterexample"] = d
    return result


def _coverage(arch: Architecture, configs: np.ndarray) -> dict:
    """Functional coverage of the configurations run: (FAB, FE code) and (FAB, mux, code) pairs hit,
    over every code the fields can hold (out-of-range ones included)."""
    cap = arch.field_capacity
    k = arch.muxes
    fe_hit = mux_hit = 0
    for f in range(arch.n_fabs):
        fe_hit += np.unique(configs[:, f, k]).size
        for j in range(k):
            mux_hit += np.unique(configs[:, f, j]).size
    fe_total, mux_total = int(cap[:, k].sum()), int(cap[:, :k].sum())
    return {"fe_codes_hit": int(fe_hit), "fe_codes": fe_total, "mux_codes_hit": int(mux_hit), "mux_codes": mux_total,
            "fraction": (fe_hit + mux_hit) / (fe_total + mux_total)}


# --------------------------------------------------------------------------- diagnosis


def diagnose(
    arch: Architecture | str,
    config: Any,
    x_vectors: Any,
    *,
    fault: Fault | None = None,
    wave: str | Path | None = None,
    build: BulkBuild | None = None,
) -> dict:
    """Name the first place in signal-flow order where hardware and software differ.

    Runs ``x_vectors`` under ``config`` on the probed core (with ``fault``;
    traced if ``wave`` is given, which then holds the waveform) and compares
    every FAB's mux and FE outputs with :func:`soft_signals`, layer by layer,
    FAB by FAB, mux 0 .. mux k-1 then FE, then the core outputs:

    * ``field = "m<j>"``: mux ``j``'s output differs although the FAB's layer
      inputs agree;
    * ``field = "fe"``: every mux output agrees, the FE output differs;
    * ``field = "out"``: the FAB computes right but what reaches the next
      layer (or the core output) is not its output: the wiring after it.

    A mux of a later layer that reads the wrong value could be the mux or the
    wire feeding it; one more run settles it: every mux of that layer set to
    the same code. If they all read the wrong value the wire is at fault
    (reported at the FAB that drives it, field ``"out"``), otherwise the mux.

    Layers count from 1 (as the thesis does), FABs from 0 within their layer.
    If every probe and output agrees, ``agree`` is True: a difference seen
    through a bus lies outside the core (bus adapter or register file).
    """
    arch = resolve(arch)
    cfg = check_configs(arch, config, strict=False, field="config")
    if cfg.ndim != 2:
        raise VpldError(field="config.shape", value=tuple(cfg.shape),
                        expected=f"one configuration [{arch.n_fabs}, {arch.muxes + 1}]")
    xs = _check_x(arch, x_vectors, field="x_vectors")
    if xs.shape[0] == 0 or xs.shape[0] > PROBE_LIMIT:
        raise VpldError(field="x_vectors.shape", value=tuple(xs.shape), expected=f"1..{PROBE_LIMIT} vectors")
    if build is None:
        build = build_bulk(arch, fault=fault, trace=wave is not None)
    n, k = xs.shape[0], arch.muxes
    hw_run = run_bulk(arch, cfg, xs, probe=range(n), wave=wave, build=build)
    hw = hw_run.probes.astype(np.int64)
    sw = soft_signals(arch, cfg, xs)
    base: dict[str, Any] = {
        "arch": arch.name,
        "config": cfg.tolist(),
        "vectors_run": n,
        "wave": None if hw_run.wave is None else str(hw_run.wave),
        "wave_format": build.wave_format if wave is not None else None,
    }

    def found(layer: int, fab: int, field: str, v: int, hw_v: int, sw_v: int, configured: Any, why: str) -> dict:
        return {**base, "agree": False, "layer": layer + 1, "fab": fab, "field": field,
                "configured": configured, "hardware": int(hw_v), "software": int(sw_v), "vector": int(v),
                "input": xs[v].tolist(), "message": f"layer {layer + 1}, FAB {fab}, {field}: {why}"}

    differ = hw != sw  # [N, F, k+1]
    for layer in range(arch.n_layers):
        lo, hi = arch.layer_start[layer], arch.layer_start[layer + 1]
        if layer == 0:
            inputs_ok = np.ones(n, dtype=bool)
        else:
            plo, phi = arch.layer_start[layer - 1], arch.layer_start[layer]
            inputs_ok = ~differ[:, plo:phi, k].any(axis=1)
        for f in range(lo, hi):
            local = f - lo
            for j in range(k):
                bad = np.flatnonzero(differ[:, f, j] & inputs_ok)
                if bad.size:
                    v = int(bad[0])
                    s = int(cfg[f, j])
                    wire = layer > 0 and s < arch.layer_inputs[layer] and _wire_fault(arch, cfg, xs[v], layer, s, build)
                    if wire:
                        return found(layer - 1, s, "out", v, hw[v, f, j], sw[v, f, j], None,
                                     f"FAB {s}'s output reaches layer {layer + 1} as {int(hw[v, f, j])}, "
                                     f"not {int(sw[v, f, j])} (every mux of layer {layer + 1} selecting it reads the wrong value)")
                    return found(layer, local, f"m{j}", v, hw[v, f, j], sw[v, f, j], s,
                                 f"mux {j} (code {s}) outputs {int(hw[v, f, j])}, software {int(sw[v, f, j])}, "
                                 "with the layer's inputs agreeing")
            muxes_ok = ~differ[:, f, :k].any(axis=1) & inputs_ok
            bad = np.flatnonzero(differ[:, f, k] & muxes_ok)
            if bad.size:
                v = int(bad[0])
                lam = int(cfg[f, k])
                return found(layer, local, "fe", v, hw[v, f, k], sw[v, f, k], lam,
                             f"FE (code {lam}) outputs {int(hw[v, f, k])}, software {int(sw[v, f, k])}, "
                             "with every mux output agreeing")
    # every FAB agrees: the last layer's outputs must reach y unchanged
    last = arch.layer_start[-2]
    y_hw = hw_run.y.astype(np.int64)
    y_sw = sw[:, last:, k]
    wrong = np.argwhere((y_hw != hw[:, last:, k]) & ~differ[:, last:, k])
    if wrong.size:
        v, o = (int(a) for a in wrong[0])
        return found(arch.n_layers - 1, o, "out", v, y_hw[v, o], y_sw[v, o], None,
                     f"FAB {o} computes {int(y_sw[v, o])} but output {o} shows {int(y_hw[v, o])}")
    if differ.any() or (y_hw != y_sw).any():  # pragma: no cover - a difference the walk could not place
        v = int(np.flatnonzero(differ.reshape(n, -1).any(axis=1) | (y_hw != y_sw).any(axis=1))[0])
        return {**base, "agree": False, "layer": None, "fab": None, "field": None, "vector": v,
                "input": xs[v].tolist(), "message": "hardware and software differ at no single first place"}
    return {**base, "agree": True, "layer": None, "fab": None, "field": None, "vector": None, "input": None,
            "message": "every probe and output of the core agrees with the software: "
                       "a difference seen through a bus lies outside the core (bus adapter or register file)"}


def _wire_fault(arch: Architecture, cfg: np.ndarray, x: np.ndarray, layer: int, s: int, build: BulkBuild) -> bool:
    """True if every mux of ``layer`` set to code ``s`` reads the wrong value on ``x``: the wire from FAB ``s``."""
    trial = cfg.copy()
    lo, hi = arch.layer_start[layer], arch.layer_start[layer + 1]
    trial[lo:hi, : arch.muxes] = s
    r = run_bulk(arch, trial, x[None], probe=[0], build=build)
    hw = r.probes[0, lo:hi, : arch.muxes].astype(np.int64)
    sw = soft_signals(arch, trial, x[None])[0, lo:hi, : arch.muxes]
    return bool((hw != sw).all())


# --------------------------------------------------------------------------- benchmark


def bench_bulk(arch_names: Sequence[str], vectors: int, *, seed: int = 0, vectors_per_config: int = 100,
               rebuild: bool = True, jobs: Sequence[int] = (1, 2)) -> dict:
    """Bulk throughput per architecture (JSON-able).

    Per architecture: build time uncached (the cache entry removed first when
    ``rebuild``; the Verilator run-time library stays cached) and cached,
    then one :func:`bulk_check` of ``vectors`` per entry of ``jobs`` (harness
    processes at once): vectors/s of the harness loop (wall and per CPU
    second) and end to end, and its mismatches.
    """
    rows = []
    for name in arch_names:
        arch = resolve(name)
        uncached = None
        first = build_bulk(arch)
        if rebuild:
            shutil.rmtree(first.directory, ignore_errors=True)
            t = time.perf_counter()
            build_bulk(arch)
            uncached = time.perf_counter() - t
        t = time.perf_counter()
        b = build_bulk(arch)
        cached = time.perf_counter() - t
        runs = []
        for j in jobs:
            r = bulk_check(arch, vectors, seed=seed, vectors_per_config=vectors_per_config, jobs=j)
            runs.append({k: r[k] for k in ("jobs", "mismatches", "vectors_per_second", "vectors_per_cpu_second",
                                           "vectors_per_second_end_to_end", "harness_wall_seconds")})
        rows.append({
            "arch": arch.name,
            "pipeline": arch.hardware.pipeline,
            "word_bits": arch.hardware.word_bits,
            "cbs_bits": arch.cbs_bits,
            "n_fabs": arch.n_fabs,
            "vectors": int(vectors),
            "vectors_per_config": vectors_per_config,
            "mismatches": sum(r["mismatches"] for r in runs),
            # the first entry of ``jobs`` (one process by default) at top level; every run in ``runs``
            **({k: runs[0][k] for k in ("jobs", "vectors_per_second", "vectors_per_cpu_second",
                                        "vectors_per_second_end_to_end", "harness_wall_seconds")} if runs else {}),
            "runs": runs,
            "build_seconds_uncached": uncached if uncached is not None else b.build_seconds,
            "build_seconds_cached": cached,
            # the very first build on this machine also compiles the Verilator run-time library
            "build_seconds_first": None if first.cached else first.build_seconds,
        })
    return {"bench": "cosim-bulk", "seed": seed, "results": rows}


# --------------------------------------------------------------------------- command line


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m vpld_hw.cosim.bulk",
                                description="Bulk co-simulation check: the Verilated core against the software VPLD.")
    p.add_argument("arch", help="architecture name or TOML file")
    p.add_argument("--vectors", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vectors-per-config", type=int, default=100)
    p.add_argument("--wave", help="waveform file for a counterexample (uses the traced build)")
    p.add_argument("--jobs", type=int, default=1, help="harness processes at once (e.g. the number of cores)")
    p.add_argument("--json", help="write the result here")
    args = p.parse_args(argv)
    from rich.console import Console

    console = Console(stderr=True)
    try:
        arch = resolve(args.arch)
        with console.status(f"{arch.name}: building the bulk harness (cached after the first time)") as status:
            r = bulk_check(arch, args.vectors, seed=args.seed, vectors_per_config=args.vectors_per_config,
                           wave=args.wave, jobs=args.jobs,
                           progress=lambda stage: status.update(f"{arch.name}: {args.vectors:,} vectors, {stage}"))
    except VpldError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    text = json.dumps(r, indent=1) + "\n"
    if args.json:
        write_atomic(Path(args.json), text)
    print(f"{r['arch']}: {r['vectors']:,} vectors, {r['mismatches']} mismatches, "
          f"{r['vectors_per_second']:,.0f} vectors/s (harness), "
          f"{r['vectors_per_second_end_to_end']:,.0f} vectors/s end to end")
    if r["counterexample"]:
        print(r["counterexample"]["message"])
    return 1 if r["mismatches"] else 0


if __name__ == "__main__":
    sys.exit(main())
