"""The register-level VPLD driver: identify the design, write a CBS, commit, evaluate.

It reads everything it needs from ``regmap.json`` (the contract emitted by
``vpld-hw gen``; see :mod:`vpld_hw.gen.regmap` for the register semantics) and
talks to the hardware only through the small bus interface of
:mod:`vpld_hw.driver.bus`, so one driver serves the board (``/dev/mem``), the
cocotb simulation (AXI, Avalon, PIO) and the fake register file of the tests.

* :class:`VpldProtocol` -- the logic, sans-I/O: every operation is a generator
  of bus batches (see :mod:`vpld_hw.driver.bus` for why);
* :class:`VpldDriver` -- blocking, over a :class:`~vpld_hw.driver.bus.Bus`; also
  an Evaluator (``backend = "ehw-board"`` by default): ``evaluate(configs
  [P, n_fabs, muxes+1], inputs [N, inputs]) -> [P, N, outputs]``, recording
  what each call cost in :attr:`VpldDriver.calls`;
* :class:`AsyncVpldDriver` -- the same methods as coroutines, over an
  :class:`~vpld_hw.driver.bus.AsyncBus` (cocotb).

Signals on the bus: a digital VPLD packs 32 signals per word (signal ``i`` at
bit ``i % 32`` of word ``i // 32``); a fixed-point F-VPLD has one signal per
word, two's complement. Inputs are written as 32-bit two's complement; outputs
are sign-extended by the driver from ``signal_bits`` (a PIO core reads back
zero-extended, the AXI/Avalon block sign-extended: both decode the same).

Caching. The driver assumes it owns the component: it remembers the words it
wrote to the shadow CBS and the input registers and the CBS it committed, and
skips writes (and commits) that would not change anything. That is the bus cost
the timing model should see; :meth:`VpldProtocol.invalidate` forgets it (done
automatically after any error), ``cache=False`` disables it.

Standalone: this file imports only the standard library, numpy and its
neighbours ``bus.py`` / ``devmem.py``; copy the three with ``regmap.json`` to the
board and run ``python3 vpld.py --help`` (as root, for ``/dev/mem``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from operator import itemgetter
from typing import Any

import numpy as np

if __package__:
    from .bus import (
        MASK32,
        AsyncBus,
        Bus,
        DriverError,
        Proc,
        Read,
        Wait,
        Write,
        drive,
        drive_async,
    )
else:  # copied onto the board: the neighbours are top-level modules
    from bus import (
        MASK32,
        AsyncBus,
        Bus,
        DriverError,
        Proc,
        Read,
        Wait,
        Write,
        drive,
        drive_async,
    )

__all__ = ["AsyncVpldDriver", "EvalCost", "IdentityError", "VpldDriver", "VpldProtocol", "main"]

SCHEMA = "vpld-hw/regmap/1"
MAP_MAJOR = 1  # the register-map major version this driver speaks
LW_BRIDGE_BASE = 0xFF200000  # Cyclone V HPS lightweight HPS-to-FPGA bridge
# A batch of configurations is cut after this many ops (a hexapod generation, about 4,400 ops, is one batch).
MAX_BATCH_OPS = 1 << 13  # bigger batches cost more Python time per op (measured: 65,536 ops about 1.5x)

# Why each identification register might disagree (the hint in the error).
_ID_HINTS = {
    "MAGIC": "no VPLD component answers at this address (wrong base/offset, or the FPGA is not configured)",
    "VERSION": "the FPGA's register block speaks another register-map version; regenerate the bitstream or the driver",
    "ARCH_HASH": "the FPGA holds another architecture or other [hardware] options (pipeline, Q format, fe_stages, fold, ...)",
    "CBS_BITS": "the FPGA's CBS has another length: another architecture",
    "N_INPUTS": "the FPGA's VPLD has another number of inputs",
    "N_OUTPUTS": "the FPGA's VPLD has another number of outputs",
    "LATENCY": "the FPGA's core has another pipeline depth",
    "FORMAT": "the FPGA's VPLD uses another signal format (digital vs fixed point, Q format)",
}


class IdentityError(DriverError):
    """The identification registers say the FPGA holds another design than the map."""


class _Hex(int):
    """An int shown in hex in error messages."""

    def __repr__(self) -> str:
        return f"0x{int(self):08X}"


@dataclass
class EvalCost:
    """What one evaluate() call cost; the timing model consumes these counts."""

    backend: str
    configs: int
    vectors: int
    bus_reads: int
    bus_writes: int
    waited_clocks: int
    commits: int
    wall_s: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _need(data: dict, key: str, kind: Any, source: str | None) -> Any:
    if key not in data:
        raise DriverError("missing key in the register map", source=source, field=key)
    value = data[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise DriverError(source=source, field=key, value=value, expected=f"a {getattr(kind, '__name__', kind)}")
    return value


class VpldProtocol:
    """The driver's logic over an abstract bus: parsing the map, packing, the operations.

    Every ``p_*`` method returns a generator (see :func:`bus.drive`); the
    blocking and async drivers run them.
    """

    backend = "ehw-board"

    def __init__(
        self,
        regmap_json: dict,
        *,
        source: str | None = None,
        verify_commits: bool = True,
        cache: bool = True,
        arch: Any = None,
        backend: str | None = None,
    ) -> None:
        self.source = source
        self._parse(regmap_json, source)
        self.verify_commits = verify_commits and self.commits_offset is not None
        self.cache = cache
        if backend is not None:
            self.backend = backend
        # An Evaluator has an `arch`; the driver itself needs only the map, so a
        # vpld_hw Architecture is optional and merely checked against it.
        self.arch = arch
        if arch is not None and getattr(arch, "hw_hash", self.hw_hash) != self.hw_hash:
            raise DriverError(
                "the register map belongs to another architecture",
                source=source,
                field="hw_hash",
                value=self.hw_hash,
                expected=f"{arch.hw_hash} ({arch.name})",
            )
        self.commits = 0  # commits this driver issued
        self.calls: list[EvalCost] = []
        self.invalidate()

    # ------------------------------------------------------------------ the map
    def _parse(self, m: Any, source: str | None) -> None:
        try:
            self._parse_map(m, source)
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, DriverError):
                raise
            raise DriverError(f"malformed register map ({type(err).__name__}: {err})", source=source) from None

    def _parse_map(self, m: Any, source: str | None) -> None:
        if not isinstance(m, dict):
            raise DriverError(source=source, field="(top level)", value=type(m).__name__, expected="a regmap.json object")
        if m.get("format") != SCHEMA:
            raise DriverError(source=source, field="format", value=m.get("format"), expected=repr(SCHEMA))
        version = _need(m, "version", list, source)
        if not version or version[0] != MAP_MAJOR:
            raise DriverError(
                "this driver speaks another register-map version",
                source=source,
                field="version",
                value=version,
                expected=f"[{MAP_MAJOR}, minor]",
            )
        self.map = m
        self.bus_kind = _need(m, "bus", str, source)
        self.arch_name = _need(m, "arch", str, source)
        self.arch_hash = _need(m, "arch_hash", str, source)
        self.hw_hash = _need(m, "hw_hash", str, source)
        self.inputs = _need(m, "inputs", int, source)
        self.outputs = _need(m, "outputs", int, source)
        self.cbs_bits = _need(m, "cbs_bits", int, source)
        self.signal_bits = _need(m, "signal_bits", int, source)
        self.latency = _need(m, "latency", int, source)
        self.fixed = m.get("qformat") is not None
        if self.fixed != (self.signal_bits > 1):
            raise DriverError(
                source=source, field="signal_bits", value=self.signal_bits, expected="1 without a qformat, > 1 with one"
            )
        regs = _need(m, "registers", list, source)
        self.regs = {r["name"]: r for r in regs}
        groups: dict[str, list[dict]] = {"id": [], "in": [], "out": [], "cbs": []}
        for r in regs:
            if r["offset"] % 4:
                raise DriverError(source=source, field=f"registers.{r['name']}.offset", value=r["offset"], expected="a multiple of 4")
            if r["group"] in groups:
                groups[r["group"]].append(r)
        # Window registers by offset: the AXI map has them 4 bytes apart, the
        # PIO map 16 (one PIO core each); the list, not base + 4k, is the truth.
        self.id_regs = [(r["name"], r["offset"], r["reset"]) for r in groups["id"]]
        self.in_offsets = [r["offset"] for r in sorted(groups["in"], key=lambda r: r["offset"])]
        self.out_offsets = [r["offset"] for r in sorted(groups["out"], key=lambda r: r["offset"])]
        self.cbs_offsets = [r["offset"] for r in sorted(groups["cbs"], key=lambda r: r["offset"])]
        self.cbs_widths = [r["width"] for r in sorted(groups["cbs"], key=lambda r: r["offset"])]
        if "CONTROL" not in self.regs:
            raise DriverError("the register map has no CONTROL register", source=source, field="registers")
        self.control_offset = self.regs["CONTROL"]["offset"]
        self.commits_offset = self.regs["COMMITS"]["offset"] if "COMMITS" in self.regs else None
        self.pio = self.bus_kind == "pio"
        want_in = self.inputs if self.fixed else -(-self.inputs // 32)
        want_out = self.outputs if self.fixed else -(-self.outputs // 32)
        for name, got, want in (
            ("in", len(self.in_offsets), want_in),
            ("out", len(self.out_offsets), want_out),
            ("cbs", len(self.cbs_offsets), -(-self.cbs_bits // 32)),
        ):
            if got != want:
                raise DriverError(source=source, field=f"registers ({name} window)", value=got, expected=f"{want} words")
        if "ARCH_HASH" in self.regs and self.regs["ARCH_HASH"]["reset"] != int(self.hw_hash[:8], 16):
            raise DriverError(
                "the map is inconsistent",
                source=source,
                field="registers.ARCH_HASH.reset",
                value=_Hex(self.regs["ARCH_HASH"]["reset"]),
                expected=f"0x{self.hw_hash[:8].upper()} (the first 32 bits of hw_hash)",
            )
        # CBS fields in flat [n_fabs, muxes+1] order, to pack configurations.
        fields = _need(m, "cbs_fields", list, source)
        k = 1 + max(f["slot"] for f in fields)
        if len(fields) % k:
            raise DriverError(source=source, field="cbs_fields", value=len(fields), expected=f"a multiple of {k}")
        self.n_fabs, self.slots = len(fields) // k, k
        self.field_names = [f["name"] for f in fields]
        self.field_offsets = np.array([f["offset"] for f in fields], dtype=np.int64)
        self.field_widths = np.array([f["width"] for f in fields], dtype=np.int64)
        # Pack with numpy over a population: one step per (field, word) slice.
        self._slices = []
        for i, (off, width) in enumerate(zip(self.field_offsets.tolist(), self.field_widths.tolist())):
            done = 0
            while done < width:
                word, lsb = divmod(off + done, 32)
                n = min(width - done, 32 - lsb)
                self._slices.append((i, word, lsb, done, (1 << n) - 1))
                done += n

    def _cost_mark(self) -> tuple:
        return self.bus.counts(), self.commits, time.perf_counter()

    def _record_cost(self, mark: tuple, out: np.ndarray) -> None:
        """Append what one evaluate() call cost on the bus (since ``mark``) to :attr:`calls`."""
        before, commits, t0 = mark
        after = self.bus.counts()
        self.calls.append(
            EvalCost(
                self.backend,
                out.shape[0],
                out.shape[1],
                after["reads"] - before["reads"],
                after["writes"] - before["writes"],
                after["waited_clocks"] - before["waited_clocks"],
                self.commits - commits,
                time.perf_counter() - t0,
            )
        )

    def invalidate(self) -> None:
        """Forget what the driver believes the registers hold (after an error or a reset)."""
        self._shadow: list[int | None] = [None] * len(self.cbs_offsets)
        self._live: tuple[int, ...] | None = None
        self._in: list[int | None] = [None] * len(self.in_offsets)
        self._commit_count: int | None = None  # last COMMITS value read
        self._control_low = False  # PIO: CONTROL known to be 0

    # ------------------------------------------------------------------ packing
    def config_words(self, configs: Any, field: str = "configs") -> np.ndarray:
        """configs [P, n_fabs, muxes+1] (or one [n_fabs, muxes+1]) -> CBS words [P, cbs_words] (uint64)."""
        a = np.asarray(configs)
        shape = (self.n_fabs, self.slots)
        if a.ndim not in (2, 3) or a.shape[-2:] != shape:
            raise DriverError(
                source=self.source,
                field=f"{field}.shape",
                value=tuple(a.shape),
                expected=f"[P, {shape[0]}, {shape[1]}] or [{shape[0]}, {shape[1]}] for {self.arch_name}",
            )
        if a.dtype.kind not in "iu" and (
            a.dtype.kind != "f" or not np.all(np.isfinite(a)) or np.any(a != np.round(a))
        ):
            raise DriverError(source=self.source, field=f"{field}.dtype", value=str(a.dtype), expected="integers")
        flat = a.reshape(-1, len(self.field_names)).astype(np.int64)
        # Out-of-range codes (>= the field's limit) are defined hardware states
        # and allowed; values that do not fit the field's bits are not.
        bad = (flat < 0) | (flat >= (np.int64(1) << self.field_widths))
        if bad.any():
            p, i = (int(v) for v in np.argwhere(bad)[0])
            fab, slot = divmod(i, self.slots)
            idx = f"[{p}]" if a.ndim == 3 else ""
            w = int(self.field_widths[i])
            raise DriverError(
                f"CBS field {self.field_names[i]} does not fit",
                source=self.source,
                field=f"{field}{idx}[{fab}][{slot}]",
                value=int(flat[p, i]),
                expected=f"0..{(1 << w) - 1} (what a {w}-bit field holds)",
            )
        words = np.zeros((flat.shape[0], len(self.cbs_offsets)), dtype=np.uint64)
        for i, word, lsb, flsb, mask in self._slices:
            words[:, word] |= ((flat[:, i] >> flsb) & mask).astype(np.uint64) << np.uint64(lsb)
        return words

    def cbs_words(self, cbs: Any) -> list[int]:
        """A CBS as words: a list of words, a packed int, a vpld_hw CBS, or a flat [n_fabs, muxes+1] array."""
        n = len(self.cbs_offsets)
        if hasattr(cbs, "words") and hasattr(cbs, "arch"):  # vpld_hw.cbs.CBS, duck-typed
            h = getattr(cbs.arch, "hash", self.arch_hash)
            if h != self.arch_hash:
                raise DriverError(
                    "the CBS was made for another architecture",
                    source=self.source,
                    field="cbs.arch_hash",
                    value=h,
                    expected=f"{self.arch_hash} ({self.arch_name})",
                )
            return [int(w) for w in cbs.words(32)]
        if isinstance(cbs, int) and not isinstance(cbs, bool):
            if cbs < 0 or cbs >> self.cbs_bits:
                raise DriverError(source=self.source, field="cbs", value=cbs, expected=f"an integer of at most {self.cbs_bits} bits")
            return [(cbs >> (32 * k)) & MASK32 for k in range(n)]
        a = np.asarray(cbs)
        if a.ndim == 2:
            return [int(w) for w in self.config_words(a, "cbs")[0]]
        if a.ndim != 1 or len(a) != n or a.dtype.kind not in "iuO":
            raise DriverError(
                source=self.source, field="cbs", value=getattr(a, "shape", cbs), expected=f"{n} CBS words of 32 bits"
            )
        out = []
        for k, (w, width) in enumerate(zip(a.tolist(), self.cbs_widths)):
            if not isinstance(w, int) or not 0 <= w < (1 << width):
                raise DriverError(
                    f"word {k} holds CBS bits {32 * k}..{32 * k + width - 1}",
                    source=self.source,
                    field=f"cbs[{k}]",
                    value=w,
                    expected=f"0..{(1 << width) - 1}",
                )
            out.append(w)
        return out

    def input_words(self, inputs: Any, field: str = "inputs") -> np.ndarray:
        """inputs [N, inputs] -> register words [N, in_words] (int64, 32-bit two's complement)."""
        a = np.asarray(inputs)
        if a.ndim != 2 or a.shape[1] != self.inputs:
            raise DriverError(
                source=self.source,
                field=f"{field}.shape",
                value=tuple(a.shape),
                expected=f"[N, {self.inputs}] (N input vectors of {self.arch_name})",
            )
        if a.dtype.kind not in "biuf":
            raise DriverError(source=self.source, field=f"{field}.dtype", value=str(a.dtype), expected="numbers")
        if not self.fixed:
            bad = (a != 0) & (a != 1)
            if bad.any():
                i, j = (int(v) for v in np.argwhere(bad)[0])
                raise DriverError(
                    "a digital VPLD takes bits", source=self.source, field=f"{field}[{i}][{j}]", value=a[i, j].item(), expected="0 or 1"
                )
            bits = np.zeros((a.shape[0], 32 * len(self.in_offsets)), dtype=np.uint8)
            bits[:, : self.inputs] = a
            packed = np.packbits(bits, axis=1, bitorder="little")  # signal i -> bit i % 8 of byte i // 8
            return packed.view("<u4").astype(np.int64)
        lo, hi = -(1 << (self.signal_bits - 1)), (1 << (self.signal_bits - 1)) - 1
        if a.dtype.kind == "f":
            bad = ~np.isfinite(a) | (a != np.round(np.nan_to_num(a)))
            if bad.any():
                i, j = (int(v) for v in np.argwhere(bad)[0])
                raise DriverError(
                    "a fixed-point VPLD takes integer codes",
                    source=self.source,
                    field=f"{field}[{i}][{j}]",
                    value=a[i, j].item(),
                    expected=f"an integer {lo}..{hi} ({self.map.get('qformat')} code)",
                )
        codes = a.astype(np.int64)
        bad = (codes < lo) | (codes > hi)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise DriverError(
                f"input code out of range for {self.map.get('qformat')}",
                source=self.source,
                field=f"{field}[{i}][{j}]",
                value=int(codes[i, j]),
                expected=f"{lo}..{hi}",
            )
        return codes & MASK32

    def decode_outputs(self, words: Sequence[int] | np.ndarray) -> np.ndarray:
        """Output register words [..., out_words] -> signals [..., outputs] (uint8 bits or int32 codes)."""
        w = np.asarray(words, dtype=np.int64)
        if not self.fixed:
            b = (w & MASK32).astype("<u4").view(np.uint8).reshape(*w.shape[:-1], -1)
            return np.unpackbits(b, axis=-1, bitorder="little")[..., : self.outputs]
        bits = self.signal_bits
        v = w & ((1 << bits) - 1)
        v = np.where(v >> (bits - 1), v - (1 << bits), v)  # sign-extend; PIO reads zero-extended
        return v.astype(np.int32)

    # ------------------------------------------------------------------ operations (sans-I/O)
    def p_check_identity(self) -> Proc:
        """Read every identification register the map lists; refuse a mismatch."""
        got = yield [Read(off) for _, off, _ in self.id_regs]
        found = {}
        for (name, _, want), value in zip(self.id_regs, got):
            found[name] = value
            ok = value == want
            if name == "VERSION":  # same major; the hardware may be a later minor (only added registers)
                ok = value >> 16 == want >> 16 and (value & 0xFFFF) >= (want & 0xFFFF)
            if not ok:
                raise IdentityError(
                    f"the FPGA does not hold the design of the register map ({self.arch_name}, {self.bus_kind} bus): "
                    + _ID_HINTS.get(name, "identification differs"),
                    source=self.source,
                    field=name,
                    value=_Hex(value),
                    expected=f"0x{want:08X}",
                )
        return found

    def _cbs_ops(self, words: Sequence[int], shadow: list[int | None]) -> list:
        cache, offs = self.cache, self.cbs_offsets
        changed = [k for k, (w, old) in enumerate(zip(words, shadow)) if not cache or w != old]
        for k in changed:
            shadow[k] = int(words[k])
        return [Write(offs[k], shadow[k]) for k in changed]

    def p_write_cbs(self, cbs: Any) -> Proc:
        """Write the shadow CBS (no effect on the outputs until :meth:`p_commit`)."""
        words = self.cbs_words(cbs)
        shadow = list(self._shadow)
        yield self._cbs_ops(words, shadow)
        self._shadow = shadow

    def _commit_ops(self, at: int = 0, state: dict | None = None) -> tuple[list, int | None, int | None]:
        """The ops of one commit placed at batch index ``at``, and the batch indices
        of the COMMITS reads before (when the count is unknown) and after it.

        ``state``: the register state a batch under construction will leave (see
        :meth:`_config_batch`); None: the driver's own (one commit, one batch)."""
        known = self._commit_count is not None if state is None else state["count_known"]
        low = self._control_low if state is None else state["control_low"]
        ops: list = []
        if self.pio:
            # Rising edge commits: make sure the level is low first (unknown after start).
            if not low:
                ops.append(Write(self.control_offset, 0))
            ops += [Write(self.control_offset, 1), Write(self.control_offset, 0)]
            if state is not None:
                state["control_low"] = True
            return ops, None, None
        before = after = None
        if self.verify_commits and not known:
            before = at + len(ops)
            ops.append(Read(self.commits_offset))
        ops.append(Write(self.control_offset, 1))
        if self.verify_commits:
            after = at + len(ops)
            ops.append(Read(self.commits_offset))
            if state is not None:
                state["count_known"] = True
        return ops, before, after

    def _after_commit(self, results: list, before_at: int | None, after_at: int | None) -> None:
        self.commits += 1
        self._control_low = True
        if after_at is None:
            return
        before = self._commit_count if before_at is None else results[before_at]
        after = results[after_at]
        want = (before + 1) & MASK32
        if after != want:
            raise DriverError(
                "the commit did not take effect (is the design in reset, or another master committing?)",
                source=self.source,
                field="COMMITS",
                value=after,
                expected=f"{want} after the commit ({before} before)",
            )
        self._commit_count = after

    def p_commit(self) -> Proc:
        """Make the shadow CBS live (verified through COMMITS when the map has it)."""
        ops, before, after = self._commit_ops()
        results = yield ops
        self._after_commit(results, before, after)
        self._live = tuple(self._shadow) if None not in self._shadow else None  # type: ignore[arg-type]

    def _input_ops(self, words: Iterable[int], cur: list[int | None]) -> list:
        ops = []
        for k, w in enumerate(words):
            w = int(w)
            if not self.cache or cur[k] != w:
                ops.append(Write(self.in_offsets[k], w))
                cur[k] = w
        return ops

    def p_write_inputs(self, x: Any) -> Proc:
        """Write one input vector [inputs]."""
        words = self.input_words(np.asarray(x)[None], "x")[0]
        cur = list(self._in)
        yield self._input_ops(words, cur)
        self._in = cur

    def p_read_outputs(self) -> Proc:
        """Read the output vector [outputs] (after the core's latency)."""
        ops: list = [Wait(self.latency)] if self.latency else []
        got = yield ops + [Read(off) for off in self.out_offsets]
        return self.decode_outputs(got[len(ops) :])

    def _batch_state(self) -> dict:
        """The register state a batch under construction starts from (the driver's own)."""
        return {"shadow": list(self._shadow), "in": list(self._in), "live": self._live,
                "count_known": self._commit_count is not None, "control_low": self._control_low}

    def _vector_ops(self, xwords: Sequence[Sequence[int]], cur: list, ops: list, dirty: bool) -> list[int]:
        """Append every vector's input writes (the words that change), the latency wait and the OUT
        reads to ``ops``, the input registers holding ``cur`` (updated); the index of each vector's
        first OUT read. ``dirty``: the CBS or the live configuration changed just before."""
        starts = []
        reads = [Read(off) for off in self.out_offsets]
        wait = Wait(self.latency) if self.latency else None
        offs, cache = self.in_offsets, self.cache
        for xw in xwords:
            wrote = False
            for k, w in enumerate(xw):
                if not cache or cur[k] != w:
                    ops.append(Write(offs[k], int(w)))
                    cur[k] = int(w)
                    wrote = True
            if wait is not None and (dirty or wrote):
                ops.append(wait)
            dirty = False
            starts.append(len(ops))
            ops += reads
        return starts

    def _tail(self, xwords: Sequence[Sequence[int]]) -> tuple[list, list[int]]:
        """The ops of vectors 1.. of ``xwords`` once vector 0 is in the input registers.

        They are the same after every configuration (the registers then hold
        exactly vector 0), so an evaluation on shared inputs makes them once and
        appends the same list for each configuration: the same ops, made once."""
        ops: list = []
        return ops, self._vector_ops(xwords[1:], [int(w) for w in xwords[0]], ops, False)

    def _config_batch(self, words: Sequence[int], xwords: Any, state: dict, ops: list,
                      tail: tuple[list, list[int]] | None = None) -> tuple[list[int], tuple | None]:
        """Append one configuration on every input vector to ``ops``: (index of the first
        OUT read per vector, the commit's COMMITS read indices or None if no commit).

        ``state`` holds the register state the batch leaves (adopted once it ran);
        ``tail``: :meth:`_tail` of ``xwords``."""
        at = len(ops)
        ops += self._cbs_ops(words, state["shadow"])
        commit = None
        if not self.cache or state["live"] != tuple(state["shadow"]):
            cops, before, after = self._commit_ops(len(ops), state)
            ops += cops
            commit = (before, after)
            state["live"] = tuple(state["shadow"])  # the words just written: the shadow is them
        dirty = len(ops) > at
        if tail is None or not xwords:
            return self._vector_ops(xwords, state["in"], ops, dirty), commit
        starts = self._vector_ops(xwords[:1], state["in"], ops, dirty)
        base = len(ops)
        ops += tail[0]
        starts += [base + s for s in tail[1]]
        state["in"][:] = [int(w) for w in xwords[-1]]
        return starts, commit

    def _adopt(self, state: dict, results: list, commits: Iterable[tuple | None]) -> None:
        """The bus ran a batch of configurations: check its commits in order, take over
        the register state it left."""
        for commit in commits:
            if commit is not None:
                self._after_commit(results, *commit)
        self._shadow, self._in, self._live = state["shadow"], state["in"], state["live"]

    def _p_configs(self, cwords: np.ndarray, xwords: Any, V: int, shared: bool = False) -> Proc:
        """Configuration p on the vectors ``xwords[p]`` for every p -> raw OUT words [P, V, out_words].

        Every configuration's transactions go into one batch (none depends on a
        value read in it), so a transport that can take a whole batch at once
        (the co-simulation's C++ bus master) gets a whole generation in one
        exchange; batches are cut after :data:`MAX_BATCH_OPS` ops to bound memory.
        The ops, and their order, are the same however the batches are cut.
        ``shared``: every ``xwords[p]`` is the same list (an evaluation on shared inputs).
        """
        n_out = len(self.out_offsets)
        P = cwords.shape[0]
        raw = np.zeros((P, V, n_out), dtype=np.int64)
        rows = cwords.tolist()
        tail = self._tail(xwords[0]) if shared and P and V else None
        p = 0
        while p < P:
            state, ops, plans = self._batch_state(), [], []
            p0 = p
            while p < P and (p == p0 or len(ops) < MAX_BATCH_OPS):
                plans.append(self._config_batch(rows[p], xwords[p], state, ops, tail))
                p += 1
            results = yield ops
            self._adopt(state, results, [c for _, c in plans])
            if V and n_out:
                first = np.fromiter((s for starts, _ in plans for s in starts), dtype=np.int64, count=(p - p0) * V)
                idx = (first[:, None] + np.arange(n_out)).ravel().tolist()
                got = itemgetter(*idx)(results) if len(idx) > 1 else (results[idx[0]],)
                raw[p0:p] = np.array(got, dtype=np.int64).reshape(p - p0, V, n_out)
        return raw

    def p_evaluate(self, configs: Any, inputs: Any) -> Proc:
        """configs [P, n_fabs, muxes+1] (or one), inputs [N, inputs] -> outputs [P, N, outputs]."""
        cwords = self.config_words(configs)
        xwords = self.input_words(inputs)
        rows = xwords.tolist()  # plain ints: the per-vector loop is the driver's hot path
        raw = yield from self._p_configs(cwords, [rows] * cwords.shape[0], xwords.shape[0], shared=True)
        return self.decode_outputs(raw)

    def p_evaluate_grouped(self, configs: Any, inputs: Any) -> Proc:
        """Configuration p on its own vectors: configs [P, ...], inputs [P, V, inputs] -> outputs [P, V, outputs].

        The same transactions as P calls of :meth:`p_evaluate` with one configuration each, in one batch."""
        cwords = self.config_words(configs)
        a = np.asarray(inputs)
        if a.ndim != 3 or a.shape[0] != cwords.shape[0]:
            raise DriverError(source=self.source, field="inputs.shape", value=tuple(a.shape),
                              expected=f"[{cwords.shape[0]}, V, {self.inputs}] (vectors per configuration)")
        P, V = a.shape[:2]
        xwords = self.input_words(a.reshape(P * V, a.shape[2])).reshape(P, V, -1)
        raw = yield from self._p_configs(cwords, xwords.tolist(), V)
        return self.decode_outputs(raw)

    def p_evaluate_one(self, config: Any, x: Any) -> Proc:
        """One configuration (CBS words, packed int, CBS or flat array) on one input vector -> [outputs]."""
        words = self.cbs_words(config)
        xw = self.input_words(np.asarray(x)[None], "x")
        state, ops = self._batch_state(), []
        starts, commit = self._config_batch(words, xw, state, ops)
        results = yield ops
        self._adopt(state, results, [commit])
        return self.decode_outputs(results[starts[0] : starts[0] + len(self.out_offsets)])


class VpldDriver(VpldProtocol):
    """The blocking driver over a :class:`Bus` (board, fake, bridged simulation); an Evaluator."""

    def __init__(self, bus: Bus, regmap_json: dict, **options: Any) -> None:
        super().__init__(regmap_json, **options)
        self.bus = bus

    def _run(self, proc: Proc) -> Any:
        try:
            return drive(proc, self.bus)
        except BaseException:
            self.invalidate()  # a failed batch may have been applied in part
            raise

    def check_identity(self) -> dict[str, int]:
        return self._run(self.p_check_identity())

    def write_cbs(self, cbs: Any) -> None:
        self._run(self.p_write_cbs(cbs))

    def commit(self) -> None:
        self._run(self.p_commit())

    def write_inputs(self, x: Any) -> None:
        self._run(self.p_write_inputs(x))

    def read_outputs(self) -> np.ndarray:
        return self._run(self.p_read_outputs())

    def evaluate_one(self, config: Any, x: Any) -> np.ndarray:
        return self._run(self.p_evaluate_one(config, x))

    def evaluate(self, configs: Any, inputs: Any) -> np.ndarray:
        """The Evaluator protocol: [P, n_fabs, muxes+1] x [N, inputs] -> [P, N, outputs]; cost in :attr:`calls`."""
        mark = self._cost_mark()
        out = self._run(self.p_evaluate(configs, inputs))
        self._record_cost(mark, out)
        return out

    def evaluate_grouped(self, configs: Any, inputs: Any) -> np.ndarray:
        """Configuration p on its own vectors: [P, ...] x [P, V, inputs] -> [P, V, outputs]; cost in :attr:`calls`."""
        mark = self._cost_mark()
        out = self._run(self.p_evaluate_grouped(configs, inputs))
        self._record_cost(mark, out)
        return out


class AsyncVpldDriver(VpldProtocol):
    """The same driver for coroutine buses (cocotb): ``await drv.evaluate(configs, inputs)``."""

    backend = "ehw-sim"

    def __init__(self, bus: AsyncBus, regmap_json: dict, **options: Any) -> None:
        super().__init__(regmap_json, **options)
        self.bus = bus

    async def _run(self, proc: Proc) -> Any:
        try:
            return await drive_async(proc, self.bus)
        except BaseException:
            self.invalidate()
            raise

    async def check_identity(self) -> dict[str, int]:
        return await self._run(self.p_check_identity())

    async def write_cbs(self, cbs: Any) -> None:
        await self._run(self.p_write_cbs(cbs))

    async def commit(self) -> None:
        await self._run(self.p_commit())

    async def write_inputs(self, x: Any) -> None:
        await self._run(self.p_write_inputs(x))

    async def read_outputs(self) -> np.ndarray:
        return await self._run(self.p_read_outputs())

    async def evaluate_one(self, config: Any, x: Any) -> np.ndarray:
        return await self._run(self.p_evaluate_one(config, x))

    async def evaluate(self, configs: Any, inputs: Any) -> np.ndarray:
        mark = self._cost_mark()
        out = await self._run(self.p_evaluate(configs, inputs))
        self._record_cost(mark, out)
        return out

    async def evaluate_grouped(self, configs: Any, inputs: Any) -> np.ndarray:
        mark = self._cost_mark()
        out = await self._run(self.p_evaluate_grouped(configs, inputs))
        self._record_cost(mark, out)
        return out


# ---------------------------------------------------------------------- command line (runs on the board)


def _load_json(path: str, what: str) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise DriverError(f"no such {what} file", source=path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DriverError(f"cannot read the {what}: {err}", source=path) from None


def _load_cbs(path: str, proto: VpldProtocol) -> Any:
    """A CBS file: packed (``vpld-hw/cbs-packed/1``), array form (``layers``) or a plain list of words."""
    data = _load_json(path, "CBS")
    if isinstance(data, list):
        return data
    if not isinstance(data, dict):
        raise DriverError(source=path, field="(top level)", value=type(data).__name__, expected="a CBS object or a list of words")
    h = data.get("arch_hash")
    if h is not None and h != proto.arch_hash:
        raise DriverError(
            f"the CBS was made for another architecture ({data.get('arch', '?')})",
            source=path,
            field="arch_hash",
            value=h,
            expected=f"{proto.arch_hash} ({proto.arch_name})",
        )
    if "hex" in data:
        if data.get("bits") != proto.cbs_bits:
            raise DriverError(source=path, field="bits", value=data.get("bits"), expected=str(proto.cbs_bits))
        try:
            return int(data["hex"], 16)
        except (TypeError, ValueError):
            raise DriverError(source=path, field="hex", value=data["hex"], expected="a hexadecimal string") from None
    if "layers" in data:
        rows = [row for layer in data["layers"] for row in layer]
        try:
            return np.array(rows, dtype=np.int64).reshape(proto.n_fabs, proto.slots)
        except (ValueError, TypeError):
            raise DriverError(
                source=path, field="layers", expected=f"{proto.n_fabs} FAB rows of {proto.slots} integers in all"
            ) from None
    if "words" in data:
        return data["words"]
    raise DriverError(source=path, field="(top level)", expected="'hex', 'layers' or 'words'")


def _load_inputs(text: str) -> np.ndarray:
    """``FILE.json`` ([[...], ...] or {"inputs": [[...]]}) or inline rows: ``"0,1,1;1,0,0"``."""
    if text.endswith(".json"):
        data = _load_json(text, "inputs")
        if isinstance(data, dict):
            data = data.get("inputs")
    else:
        try:
            data = [[int(v) for v in row.split(",")] for row in text.split(";") if row.strip()]
        except ValueError:
            raise DriverError(field="--inputs", value=text, expected="FILE.json or rows like '0,1,1;1,0,0'") from None
    try:
        return np.array(data, dtype=np.int64, ndmin=2)
    except (ValueError, TypeError):
        raise DriverError(field="--inputs", value=text, expected="a rectangular list of integers") from None


def _int(text: str) -> int:
    return int(text, 0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="vpld.py",
        description="Drive a VPLD EHW component on a DE10-Nano through /dev/mem (run as root).",
    )
    parser.add_argument("--regmap", required=True, help="regmap.json emitted by `vpld-hw gen`")
    parser.add_argument("--base", type=_int, default=LW_BRIDGE_BASE, help="bridge base address (default 0xFF200000)")
    parser.add_argument("--offset", type=_int, default=0, help="the component's offset on the bridge (Platform Designer)")
    parser.add_argument("--mem", default="/dev/mem", help="memory device (a file of the right size for dry runs)")
    sub = parser.add_subparsers(dest="cmd", required=True)
    sub.add_parser("check", help="read the identification registers and compare them with the map")
    run = sub.add_parser("run", help="write a CBS, commit, evaluate input vectors, print the outputs as JSON")
    run.add_argument("--cbs", required=True, help="CBS file: packed, array form, or a JSON list of words")
    run.add_argument("--inputs", required=True, help="FILE.json or inline rows '0,1,1;1,0,0'")
    run.add_argument("--no-check", action="store_true", help="skip the identification check")
    peek = sub.add_parser("peek", help="read one register word")
    peek.add_argument("reg", help="register name or byte offset")
    poke = sub.add_parser("poke", help="write one register word")
    poke.add_argument("reg", help="register name or byte offset")
    poke.add_argument("value", type=_int)
    args = parser.parse_args(argv)

    if __package__:
        from .devmem import DevMemBus
    else:
        from devmem import DevMemBus
    import faulthandler

    faulthandler.enable()  # a bus fault (SIGBUS) at least prints where it happened

    try:
        drv = VpldDriver(None, _load_json(args.regmap, "register map"), source=args.regmap)  # type: ignore[arg-type]
        with DevMemBus(args.base + args.offset, drv.map["span"], path=args.mem) as bus:
            drv.bus = bus
            if args.cmd == "check":
                found = drv.check_identity()
                regs = {k: f"0x{v:08X}" for k, v in found.items()}
                print(json.dumps({"ok": True, "arch": drv.arch_name, "bus": drv.bus_kind, "registers": regs}))
            elif args.cmd in ("peek", "poke"):
                off = drv.regs[args.reg]["offset"] if args.reg in drv.regs else _int(args.reg)
                if args.cmd == "peek":
                    print(f"0x{bus.read32(off):08X}")
                else:
                    bus.write32(off, args.value & MASK32)
            else:
                if not args.no_check:
                    drv.check_identity()
                cbs = _load_cbs(args.cbs, drv)
                x = _load_inputs(args.inputs)
                t0 = time.perf_counter()
                drv.write_cbs(cbs)
                drv.commit()
                outs = []
                for row in x:
                    drv.write_inputs(row)
                    outs.append(drv.read_outputs().tolist())
                wall = time.perf_counter() - t0
                counts = {**bus.counts(), "commits": drv.commits}
                print(json.dumps({"arch": drv.arch_name, "outputs": outs, "counts": counts, "wall_s": wall}))
    except DriverError as err:
        print(f"vpld.py: error: {err}", file=sys.stderr)
        return 2
    except ValueError as err:  # e.g. a malformed number on the command line
        print(f"vpld.py: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
