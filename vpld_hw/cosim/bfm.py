"""The fast co-simulation path: a C++ bus master inside the Verilator model, fed whole batches.

The per-clock cocotb masters (:mod:`vpld_hw.cosim.drivers`) resume Python at
every simulated clock, about 19 µs each. Here the bus master is C++
(``bfm.cpp``) compiled into the Verilator model of the generated top level
(Verilator ``--cc --exe`` with our own ``main``; no cocotb, no VPI, no public
signals): it is handed a whole batch of bus operations at once and executes
them clock by clock through the AXI3, Avalon-MM or PIO slave with the
handshakes and cycle timing of the cocotb masters, so the simulated clock
counts are the same. The batches are what the board driver's sans-I/O protocol
code yields (:class:`vpld_hw.driver.vpld.VpldProtocol`): :class:`BfmBus` is
one more transport behind the driver's :class:`~vpld_hw.driver.bus.Bus`
interface, and :class:`~vpld_hw.driver.vpld.VpldDriver` runs over it unchanged.

* :func:`build_bfm` -- the cached build (architecture + bus + fault + tools);
* :class:`BfmProcess` -- one harness process, batches over its stdin / stdout
  (a compact binary frame each way, see ``bfm.cpp``); a crash, a stuck
  handshake or a batch past its wall-clock deadline is a :class:`VpldError`;
* :class:`BfmBus` -- the driver's Bus over a process (one batch = one exchange);
* :func:`run_script` -- a list of bus operations (the directed tests' dicts, as
  :func:`vpld_hw.cosim.runner.run_script` takes them) with what the hardware
  answered to each and the clocks each took.

Builds are cached in ``cache_dir("verilator-bfm")`` under a key of the
architecture's ``hw_hash``, the bus (or ``all``: the multi-bus model), the
injected fault, the generator's fingerprint, the harness source, the tool and
compiler versions, the C++ options and the CPU (``-march=native``). The
compiled Verilator run-time library is shared with the bulk harness.
"""

from __future__ import annotations

import hashlib
import json
import os
import select
import signal
import struct
import subprocess
import tempfile
import time
from array import array
from collections.abc import Iterable, Sequence
from itertools import chain
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..arch import Architecture
from ..cache import cache_dir, staged_dir
from ..driver.bus import RESPONSE_NAMES, BatchBus, BusError, DriverError, Read, Wait, Write, check_write
from ..errors import VpldError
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

__all__ = ["BUS_CODES", "BfmBuild", "BfmBus", "BfmProcess", "OPTIONS", "TIMEOUT_SIGNALS", "build_bfm", "run_script"]

HARNESS = Path(__file__).with_name("bfm.cpp")
CACHE = "verilator-bfm"
BUS_CODES = {"axi": 0, "avalon": 1, "pio": 2}
# Verilator and C++ options of the fast path, chosen for speed (hexapod-5-5 AXI, simulated
# clocks per second, measured here): Verilator -O3; the model -O3 -march=native (the cache key
# names the CPU); the run-time library, off the hot path, -O2. --x-assign 0 / --x-initial 0 as
# in the cocotb build, so both start from the same state. Traced builds (a waveform of a few
# failing vectors) compile unoptimised, in about half the time.
# The multi-bus model (bus="all") is what the test suite shares between its co-simulation tests:
# there the build is most of the time, so it compiles -Os, as cocotb's Verilator builds do
# (melanoma-f-16-3's three EHWs: about 5 minutes at -O3 -march=native on 2 loaded cores).
VERILATOR_ARGS = ["-O3", "--x-assign", "0", "--x-initial", "0", "-Wno-fatal"]
OPT_FAST = "-O3 -march=native"
OPT_BIG = "-O1"  # generated Verilog above runner.BIG_VERILOG: tens of MB of C++ compile far faster
OPT_ALL = "-Os"
OPT_RUNTIME = "-O2"
OPT_TRACE = "-O0"
OPTIONS = {"verilator": " ".join(VERILATOR_ARGS), "model": OPT_FAST, "big_model": OPT_BIG,
           "multi_bus_model": OPT_ALL, "runtime": OPT_RUNTIME, "traced": OPT_TRACE}
TRACE_CODES = {"fst": 1, "vcd": 2}  # BFM_TRACE in bfm.cpp
TIMEOUT_SIGNALS = {1: "s_axi_awready", 2: "s_axi_wready", 3: "s_axi_bvalid", 4: "s_axi_arready", 5: "s_axi_rvalid",
                   6: "s_avalon_waitrequest", 7: "s_avalon_writeresponsevalid", 8: "s_avalon_readdatavalid"}
HANDSHAKE_TIMEOUT = 200  # clocks, as the cocotb masters
BATCH_TIMEOUT = 600.0  # wall-clock seconds one batch may take before the harness is killed
START_TIMEOUT = 60.0

MAGIC_READY, MAGIC_REQ, MAGIC_ANS = 0x524D4642, 0x514D4642, 0x414D4642
VERSION = 1
OP_READ, OP_WRITE, OP_WAIT, OP_BURST_WRITE, OP_BURST_READ = 1, 2, 3, 4, 5
ST_OK, ST_RESP, ST_TIMEOUT, ST_BAD = 0, 1, 2, 3
_ANSWER = struct.Struct("<8IQdd")
_REQUEST = struct.Struct("<8I")
_CODE = {Read: OP_READ, Write: OP_WRITE, Wait: OP_WAIT}.__getitem__
PIO_PORTS = {"pio_id": 0, "pio_commit": 1, "pio_x": 2, "pio_y": 3, "pio_cbs": 4}
PIO_ACCESS = {"ro": 0, "wo": 1, "rw": 2}


# --------------------------------------------------------------------------- build


@dataclass(frozen=True)
class BfmBuild:
    arch: Architecture
    bus: str  # axi | avalon | pio | all (the multi-bus model)
    fault: Any
    trace: bool
    wave_format: str | None
    module: str
    directory: Path
    build_seconds: float  # of the build that made this cache entry
    cached: bool  # True if this call found it in the cache

    @property
    def binary(self) -> Path:
        return self.directory / "obj" / "bfm"

    def regmap_path(self, bus: str) -> Path:
        from .runner import regmap_path

        return regmap_path(self.directory / "hdl", self.bus, bus)

    def regmap_for(self, bus: str) -> dict:
        return json.loads(self.regmap_path(bus).read_text())

    @property
    def buses(self) -> tuple[str, ...]:
        from ..gen.regmap import BUSES

        return tuple(BUSES) if self.bus == "all" else (self.bus,)


def _header(module: str, buses: Sequence[str], wave_format: str | None, pio_map: dict | None) -> str:
    lines = [
        "// generated by vpld_hw.cosim.bfm for one model",
        "#pragma once",
        "#include <cstdint>",
        f'#include "V{module}.h"',
        f"typedef V{module} Top;",
        f"#define BFM_AXI {int('axi' in buses)}",
        f"#define BFM_AVALON {int('avalon' in buses)}",
        f"#define BFM_PIO {int('pio' in buses)}",
        f"#define BFM_TRACE {TRACE_CODES.get(wave_format or '', 0)}",
    ]
    if pio_map is not None:
        widths = {"pio_id": 32, "pio_commit": 1, "pio_x": pio_map["inputs"] * pio_map["signal_bits"],
                  "pio_y": pio_map["outputs"] * pio_map["signal_bits"], "pio_cbs": pio_map["cbs_bits"]}
        words = {k: max(1, -(-w // 32)) for k, w in widths.items()}
        regs = pio_map["registers"]
        lines += [
            "struct PioReg { uint32_t offset, port, lsb, width, access; };",
            "enum { PIO_RO = 0, PIO_WO = 1, PIO_RW = 2 };",
            f"#define PIO_X_WORDS {words['pio_x']}",
            f"#define PIO_CBS_WORDS {words['pio_cbs']}",
            f"#define PIO_MAX_WORDS {max(words.values())}",
            f"#define PIO_NREGS {len(regs)}",
            "static const PioReg PIO_REGS[] = {",
            *(f"    {{{r['offset']}u, {PIO_PORTS[r['port']]}u, {r['port_lsb']}u, {r['width']}u, "
              f"{PIO_ACCESS[r['access']]}u}},  // {r['name']}" for r in regs),
            "};",
        ]
    return "\n".join(lines) + "\n"


def build_bfm(arch: Architecture, bus: str = "axi", *, fault: Any = None, trace: bool = False) -> BfmBuild:
    """The cached bus-functional-model build of ``arch`` behind ``bus`` (``all``: every bus), built if missing.

    ``fault`` (a :class:`vpld_hw.gen.faults.Fault`): the deliberately broken
    design of the mutation test; ``trace``: a build that can write a waveform
    (FST; VCD where the lz4 headers FST needs are missing).
    """
    from ..gen.emit import LINT_WAIVERS, generator_fingerprint
    from ..gen.regmap import BUSES
    from ..toolchain import verilator_env
    from .runner import ALL_BUSES, BIG_VERILOG, write_hdl

    if bus not in BUSES and bus != ALL_BUSES:
        raise VpldError(field="bus", value=bus, expected=" | ".join((*BUSES, ALL_BUSES)))
    if fault is not None:
        fault = fault.check(arch)
    env = verilator_env()
    check_compilers(env)
    wave_format = ("fst" if have_lz4(env) else "vcd") if trace else None
    versions = tool_versions(env) + " " + compiler_version(env)
    key = hashlib.sha256("\0".join([
        arch.hw_hash, bus, fault.key() if fault else "-", generator_fingerprint(),
        harness_hash(HARNESS), versions, wave_format or "-",
        json.dumps(OPTIONS, sort_keys=True), cpu_id(),
    ]).encode()).hexdigest()[:16]
    tag = ("-" + fault.kind if fault else "") + ("-trace" if trace else "")
    entry = cache_dir(CACHE) / f"{arch.name}-{bus}{tag}-{key}"
    if (entry / "ok").is_file():
        info = json.loads((entry / "ok").read_text())
        return BfmBuild(arch, bus, fault, trace, wave_format, info["module"], entry, info["build_seconds"], True)

    t0 = time.perf_counter()
    with staged_dir(entry, replace=False) as tmp:
        hdl = tmp / "hdl"
        module = write_hdl(arch, bus, hdl, fault)
        buses = tuple(BUSES) if bus == ALL_BUSES else (bus,)
        from .runner import regmap_path

        pio_map = json.loads(regmap_path(hdl, bus, "pio").read_text()) if "pio" in buses else None
        (tmp / "bfm_top.h").write_text(_header(module, buses, wave_format, pio_map))
        copy_harness(HARNESS, tmp, "bfm.cpp")
        verilog = hdl / f"{module}.v"
        opt = OPT_TRACE if trace else (OPT_BIG if verilog.stat().st_size > BIG_VERILOG
                                       else OPT_ALL if bus == ALL_BUSES else OPT_FAST)
        runtime_opt = OPT_TRACE if trace else OPT_RUNTIME
        cmd = ["verilator", "--cc", "--exe", "--top-module", module, "--Mdir", str(tmp / "obj"), "-o", "bfm",
               *VERILATOR_ARGS, str(LINT_WAIVERS), "-CFLAGS", f"-I{tmp}"]
        if wave_format == "fst":
            cmd.append("--trace-fst")
        elif wave_format == "vcd":
            cmd.append("--trace")
        cmd += [str(verilog), str(tmp / "bfm.cpp")]
        log = run_logged(cmd, env, tmp / "build.log", module, "Verilator", "the bus-functional model")
        runtime = runtime_dir(versions, wave_format, runtime_opt)
        reused = reuse_runtime(runtime, tmp / "obj")
        make = ["make", "-C", str(tmp / "obj"), "-f", f"V{module}.mk", "-j", "2",
                f"OPT_FAST={opt}", f"OPT_SLOW={'-O1' if opt not in (OPT_TRACE, OPT_ALL) else opt}",
                f"OPT_GLOBAL={runtime_opt}"]
        log += run_logged(make, env, tmp / "build.log", module, "C++ build", "the bus-functional model", prefix=log)
        if not (tmp / "obj" / "bfm").is_file():
            raise VpldError(f"the C++ build made no bus-functional model:\n{log[-2000:]}", field="build", value=module)
        if not reused:
            save_runtime(runtime, tmp / "obj")
        for junk in (tmp / "obj").glob("*.o"):  # the binary is what runs; keep the cache small
            junk.unlink()
        seconds = time.perf_counter() - t0
        (tmp / "ok").write_text(json.dumps({"module": module, "build_seconds": seconds, "key": key}) + "\n")
    return BfmBuild(arch, bus, fault, trace, wave_format, module, entry, seconds, False)


# --------------------------------------------------------------------------- the process


@dataclass
class Answer:
    status: int
    n_done: int
    fail_index: int
    fail_resp: int
    fail_len: int
    signal: int
    cycles: int
    cpu_seconds: float
    wall_seconds: float
    words: array  # uint32 results


class BfmProcess:
    """One running harness (reset on start); :meth:`exchange` runs one batch. Close it (or use ``with``)."""

    def __init__(self, build: BfmBuild, *, wave: str | Path | None = None, start_timeout: float = START_TIMEOUT,
                 timeout: float = BATCH_TIMEOUT) -> None:
        self.build, self.timeout = build, timeout
        if wave is not None and not build.trace:
            raise VpldError(field="wave", value=str(wave), expected="a traced build (build_bfm(..., trace=True))")
        self._stderr = tempfile.TemporaryFile()
        cmd = [str(build.binary)] + ([str(wave)] if wave is not None else [])
        try:
            self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                                          bufsize=0)
        except OSError as err:
            self._stderr.close()
            raise VpldError(f"the bus-functional model does not start: {err}", field="ehw-sim",
                            value=str(build.binary)) from None
        self._out = self._proc.stdout.fileno()
        self._in = self._proc.stdin.fileno()
        os.set_blocking(self._in, False)
        self.exchanges = 0
        ready = self._recv(12, time.monotonic() + start_timeout, "start")
        magic, version, mask = struct.unpack("<3I", ready)
        if magic != MAGIC_READY or version != VERSION:
            self.close()
            raise VpldError("the bus-functional model answered something else", field="ehw-sim",
                            value=f"0x{magic:08X} v{version}", expected=f"BFMR v{VERSION}")
        self.bus_mask = mask

    @property
    def pid(self) -> int | None:
        """The harness's process id (None once closed)."""
        return None if self._proc is None else self._proc.pid

    # ------------------------------------------------------------------ failure reporting
    def _stderr_tail(self) -> str:
        try:
            self._stderr.seek(0)
            return self._stderr.read()[-2000:].decode(errors="replace").strip()
        except (OSError, ValueError):
            return ""

    def _fail(self, what: str) -> VpldError:
        """Stop the process; the error naming what happened."""
        proc = self._proc
        if proc.poll() is None:
            proc.kill()
        try:
            rc = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            rc = None
        how = ""
        if rc is not None and rc < 0:
            how = f" (killed by {signal.Signals(-rc).name})" if -rc in signal.Signals._value2member_map_ else ""
        elif rc:
            how = f" (exit status {rc})"
        tail = self._stderr_tail()
        self.close()
        return VpldError(f"{what}{how}" + (f": {tail}" if tail else ""), field="ehw-sim",
                         value=self.build.module)

    def _recv(self, n: int, deadline: float, what: str) -> bytes:
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._fail(f"the bus-functional model did not answer the {what} within "
                                 f"{self.timeout if what != 'start' else START_TIMEOUT:.0f} s (killed)")
            ready, _, _ = select.select([self._out], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._out, n - len(buf))
            if not chunk:
                raise self._fail("the bus-functional model went away")
            buf += chunk
        return bytes(buf)

    def _send(self, data: bytes, deadline: float) -> None:
        view = memoryview(data)
        while view:
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._fail(f"the bus-functional model did not take a batch within {self.timeout:.0f} s (killed)")
            _, ready, _ = select.select([], [self._in], [], left)
            if not ready:
                continue
            try:
                k = os.write(self._in, view)
            except BrokenPipeError:
                raise self._fail("the bus-functional model went away") from None
            view = view[k:]

    # ------------------------------------------------------------------ one batch
    def exchange(self, bus: str, codes: bytes, values: array, data: Sequence[int] = (), *, driver: bool = True,
                 handshake_timeout: int = HANDSHAKE_TIMEOUT) -> Answer:
        """Run the ops ``codes`` (one byte each) with their operands ``values`` (uint32) on ``bus``;
        driver mode stops at the first error response."""
        if self._proc is None:
            raise VpldError("the bus-functional model is closed", field="ehw-sim", value=self.build.module)
        if bus not in BUS_CODES or not self.bus_mask >> BUS_CODES[bus] & 1:
            raise VpldError(field="bus", value=bus, expected=f"a bus of this model ({', '.join(self.build.buses)})")
        deadline = time.monotonic() + self.timeout
        head = _REQUEST.pack(MAGIC_REQ, 1, int(driver), BUS_CODES[bus], handshake_timeout, len(codes), len(values),
                             len(data))
        pad = b"\0" * (-len(codes) % 4)
        self._send(b"".join((head, codes, pad, values.tobytes(), array("I", data).tobytes())), deadline)
        raw = self._recv(_ANSWER.size, deadline, "batch")
        magic, status, n_done, fail_index, fail_resp, fail_len, sig, n_words, cycles, cpu, wall = _ANSWER.unpack(raw)
        if magic != MAGIC_ANS:
            raise self._fail("the bus-functional model answered garbage")
        words = array("I")
        if n_words:
            words.frombytes(self._recv(4 * n_words, deadline, "batch"))
        self.exchanges += 1
        return Answer(status, n_done, fail_index, fail_resp, fail_len, sig, cycles, cpu, wall, words)

    def close(self) -> None:
        proc, self._proc = getattr(self, "_proc", None), None
        if proc is not None:
            try:
                if proc.poll() is None:
                    os.set_blocking(self._in, True)
                    proc.stdin.write(_REQUEST.pack(MAGIC_REQ, 2, 0, 0, 0, 0, 0, 0))
                    proc.stdin.close()
                    proc.wait(timeout=10)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait()
            for f in (proc.stdin, proc.stdout):
                try:
                    f.close()
                except (OSError, ValueError):
                    pass
        stderr = getattr(self, "_stderr", None)
        if stderr is not None:
            stderr.close()
            self._stderr = None

    def __enter__(self) -> "BfmProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


# --------------------------------------------------------------------------- the driver's Bus


def _timeout_error(bus: str, sig: int, op: Any, clocks: int, module: str) -> VpldError:
    name = TIMEOUT_SIGNALS.get(sig, "a handshake")
    return VpldError(f"the {bus} bus is stuck: {name} did not come within {clocks} clocks (at {op!r})",
                     field="ehw-sim", value=module)


class BfmBus(BatchBus):
    """The driver's blocking :class:`~vpld_hw.driver.bus.Bus` over a :class:`BfmProcess`: one batch, one exchange.

    Counts as every Bus does (``reads``, ``writes``, ``waited_clocks``; failed
    transactions included, the ops after a failure not), plus ``cycles``
    (simulated clocks) and the harness's own ``sim_cpu_s`` / ``sim_wall_s``.
    A response other than ``okay`` raises :class:`~vpld_hw.driver.bus.BusError`
    at that op, as the cocotb masters do; on AXI a run of full-strobe writes to
    consecutive words goes as one INCR burst (``write burst of N``).
    """

    def __init__(self, process: BfmProcess, bus: str, *, handshake_timeout: int = HANDSHAKE_TIMEOUT) -> None:
        super().__init__()
        self.process, self.bus, self.handshake_timeout = process, bus, handshake_timeout
        self.cycles = 0
        self.sim_cpu_s = self.sim_wall_s = 0.0

    def _init_counts(self) -> None:
        super()._init_counts()
        self.cycles = 0
        self.sim_cpu_s = self.sim_wall_s = 0.0

    def counts(self) -> dict[str, Any]:
        return {**super().counts(), "cycles": self.cycles}

    @staticmethod
    def encode(batch: Sequence[Any]) -> tuple[bytes, array, int]:
        """(op codes, their operands as uint32, index of the first invalid op or -1).

        The operands are the ops' own fields (Read(offset), Write(offset, value,
        strobe), Wait(clocks)), so both come out of C-level loops."""
        try:
            codes = bytes(map(_CODE, map(type, batch)))
        except KeyError:
            return b"", array("I"), next(i for i, op in enumerate(batch) if type(op) not in (Read, Write, Wait))
        try:
            values = array("I", chain.from_iterable(batch))
        except (TypeError, OverflowError):  # a negative, too large or non-integer field
            return codes, array("I"), _first_bad(batch)
        c = np.frombuffer(codes, dtype=np.uint8)
        w = np.flatnonzero(c == OP_WRITE)
        if w.size:
            ends = np.cumsum(np.where(c == OP_WRITE, 3, 1))
            strobes = np.frombuffer(values, dtype=np.uint32)[ends[w] - 1]
            bad = np.flatnonzero(strobes > 0xF)
            if bad.size:
                return codes, values, int(w[bad[0]])
        return codes, values, -1

    def execute(self, batch: Iterable[Any]) -> list[int | None]:
        batch = batch if isinstance(batch, list) else list(batch)
        if not batch:
            return []
        codes, values, bad = self.encode(batch)
        if bad >= 0:  # run what precedes the invalid op (as Bus.execute would), then refuse it
            out = self.execute(batch[:bad])
            op = batch[bad]
            if isinstance(op, Write):
                check_write(op.offset, op.value, op.strobe)
            elif isinstance(op, (Read, Wait)):
                raise DriverError(field="offset" if isinstance(op, Read) else "clocks", value=op[0],
                                  expected="a non-negative 32-bit integer")
            raise DriverError(field=f"batch[{len(out)}]", value=op, expected="a Read, Write or Wait op")
        ans = self.process.exchange(self.bus, codes, values, driver=True, handshake_timeout=self.handshake_timeout)
        self.cycles += ans.cycles
        self.sim_cpu_s += ans.cpu_seconds
        self.sim_wall_s += ans.wall_seconds
        c = np.frombuffer(codes, dtype=np.uint8)[: ans.n_done]
        n_read = int(np.count_nonzero(c == OP_READ))
        self.reads += n_read
        self.writes += int(np.count_nonzero(c == OP_WRITE))
        waits = c == OP_WAIT
        if waits.any():  # each op's operands in turn: a Wait's clocks end its 1-word operand run
            ends = np.cumsum(np.where(c == OP_WRITE, 3, 1))
            self.waited_clocks += int(np.frombuffer(values, dtype=np.uint32)[ends[waits] - 1].sum(dtype=np.int64))
        if ans.status == ST_OK:
            out: list[int | None] = [None] * len(batch)
            if n_read:
                for i, v in zip(np.flatnonzero(c == OP_READ).tolist(), ans.words):
                    out[i] = v
            return out
        op = batch[ans.fail_index] if ans.fail_index < len(batch) else None
        if ans.status == ST_RESP:
            resp = RESPONSE_NAMES.get(ans.fail_resp, str(ans.fail_resp))
            kind = "read" if type(op) is Read else ("write" if ans.fail_len == 1 else f"write burst of {ans.fail_len}")
            raise BusError(op.offset, resp, kind)
        if ans.status == ST_TIMEOUT:
            raise _timeout_error(self.bus, ans.signal, op, self.handshake_timeout, self.process.build.module)
        raise VpldError("the bus-functional model refused the batch", field="ehw-sim", value=repr(op))


def _first_bad(batch: Sequence[Any]) -> int:
    for i, op in enumerate(batch):
        try:
            array("I", op)
        except (TypeError, OverflowError):
            return i
    return len(batch)


# --------------------------------------------------------------------------- scripts


def _script_ops(ops: Sequence[dict]) -> tuple[bytes, array, list[int]]:
    codes, values, data = bytearray(), array("I"), []
    for op in ops:
        kind = op["op"]
        if kind == "read":
            codes.append(OP_READ)
            values.append(op["addr"])
        elif kind == "write":
            codes.append(OP_WRITE)
            values.extend((op["addr"], op["data"], op.get("strb", 0xF)))
        elif kind == "wait":
            codes.append(OP_WAIT)
            values.append(op["cycles"])
        elif kind in ("burst_write", "burst_read"):
            n = len(op["data"]) if kind == "burst_write" else op["len"]
            flags = op.get("id", 0) | op.get("burst", 1) << 12 | op.get("size", 2) << 14
            if kind == "burst_write":
                flags |= op.get("strb", 0xF) << 17
                data += op["data"]
            codes.append(OP_BURST_WRITE if kind == "burst_write" else OP_BURST_READ)
            values.extend((op["addr"], n, flags))
        else:
            raise VpldError(field="op", value=kind, expected="read, write, wait, burst_write or burst_read")
    return bytes(codes), values, data


def run_script(build: BfmBuild, ops: Sequence[dict], *, bus: str | None = None,
               timeout_cycles: int = HANDSHAKE_TIMEOUT, wave: str | Path | None = None) -> list[dict]:
    """Bus operations from reset, one answer per operation, with the clocks each took (``cycles``).

    Operations as :func:`vpld_hw.cosim.runner.run_script` takes them: ``read``
    {addr}, ``write`` {addr, data, strb?}, ``wait`` {cycles}, and on AXI
    ``burst_read`` {addr, len, burst?, id?, size?} and ``burst_write`` {addr,
    data: [...], ...}. On PIO, ``read`` / ``write`` address the PIO map's
    registers (each a slice of its conduit), as the ``ehw-sim`` PIO bus does.
    Answers as there (``data``/``resp`` of a read, ``resp`` (AXI: and ``id``) of a write,
    lists per beat for a burst read); a handshake that does not complete
    answers ``{"timeout": true, "signal": ...}`` and ends the script.
    """
    bus = bus or build.bus
    codes, values, data = _script_ops(ops)
    with BfmProcess(build, wave=wave) as proc:
        ans = proc.exchange(bus, codes, values, data, driver=False, handshake_timeout=timeout_cycles)
    words, out, k = ans.words, [], 0
    for op in ops[: ans.n_done]:
        cycles, n = words[k], words[k + 1]
        body = words[k + 2 : k + 2 + n]
        k += 2 + n
        kind = op["op"]
        if kind == "read":
            a = {"data": body[0], "resp": body[1]}
        elif kind in ("write", "burst_write"):
            a = {"resp": body[0], "id": body[1]} if bus == "axi" else {"resp": body[0]}
        elif kind == "burst_read":
            beats = [body[i : i + 4] for i in range(0, n, 4)]
            a = {"data": [b[0] for b in beats], "resp": [b[1] for b in beats], "id": [b[2] for b in beats],
                 "last": [b[3] for b in beats]}
        else:
            a = {}
        a["cycles"] = cycles
        out.append(a)
    if ans.status == ST_TIMEOUT:
        out.append({"timeout": True, "signal": TIMEOUT_SIGNALS.get(ans.signal, "?")})
    elif ans.status != ST_OK:
        raise VpldError("the bus-functional model refused the script", field=f"ops[{ans.n_done}]",
                        value=ops[ans.n_done] if ans.n_done < len(ops) else None,
                        expected=f"an operation the {bus} bus has")
    return out
