"""The architecture description of a VPLD: parse, validate, derive.

One :class:`Architecture` is built from a TOML file (or the same data in
Python) and everything else is derived from it: the software evaluators, the
CBS layout the hardware holds, the HDL, the register map. Every decision that
hardware and software must share about the *structure* of a VPLD lives here:

* layer ``l`` has ``layers[l]`` FABs; layer 1 reads the input vector, layer
  ``l > 1`` reads the outputs of layer ``l - 1``; the last layer's FABs are the
  outputs (thesis eq. 3.1-3.3);
* every FAB has ``muxes`` multiplexers then one FE (eq. 3.4 / 3.5);
* CBS layout: per FAB the mux fields of ``ceil(log2(inputs to the layer))``
  bits, then the FE field of ``ceil(log2(functions))`` bits (section 3.4);
* the search space is eq. 4.11: prod over layers of
  ``inputs ** (muxes * FABs) * functions ** FABs``.

What a field value *means* (including the out-of-range codes a field can hold)
is defined in :mod:`vpld_hw.cbs`.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import VpldError, unknown_key
from .fe import FETable, fe_stages_max, fe_stages_operands, get_table, multiplier_slots, table_from_spec

__all__ = ["Architecture", "CBSField", "load", "shipped", "resolve"]

DATATYPES = ("digital", "float")
_VPLD_KEYS = {"name", "description", "inputs", "layers", "fe_table", "datatype", "muxes"}
_TOP_KEYS = {"vpld", "thesis", "hardware"}
_HARDWARE_KEYS = {"pipeline", "qformat", "fe_stages", "fold", "cbs_mirror", "read_stages", "write_stages", "replicate"}
PIPELINES = ("combinational", "layer")
_QFORMAT = re.compile(r"^Q(\d+)\.(\d+)$")
DEFAULT_QFORMAT = "Q4.11"
_THESIS_KEYS = {"cbs_bits", "search_space", "reference"}
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")


def _bits(n: int) -> int:
    """ceil(log2(n)) for n >= 1: the bits a field needs to select one of n."""
    return (n - 1).bit_length()


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True)
class CBSField:
    """One field of the packed CBS: bits ``offset .. offset+width-1``."""

    layer: int  # 0-based
    fab: int  # 0-based within the layer
    slot: int  # 0..muxes-1 for a multiplexer, muxes for the FE
    kind: str  # "mux" | "fe"
    offset: int
    width: int
    limit: int  # valid values are 0 .. limit-1 (inputs to the layer, or functions)

    @property
    def name(self) -> str:
        what = f"mux{self.slot}" if self.kind == "mux" else "fe"
        return f"L{self.layer + 1}.F{self.fab}.{what}"


@dataclass(frozen=True)
class Hardware:
    """How the EHW realises the VPLD (the ``[hardware]`` table); the function is unchanged.

    ``pipeline``: ``"combinational"`` (outputs follow inputs in the same clock) or
    ``"layer"`` (one register per layer, as the thesis's EHW, which answered in
    2 clocks for its 2 layers). ``qformat`` (float VPLDs only): the signed
    fixed-point format ``Qm.n`` of the hardware F-VPLD, 1 sign + m integer + n
    fraction bits, whose bit-exact soft model is :mod:`vpld_hw.fixed`.
    ``fe_stages`` (``pipeline = "layer"`` only, default 0): a digital FE (a LUT) takes
    0 or 1, 1 registering its multiplexers' outputs and its FE code before the LUT.
    A fixed-point FE takes a
    balanced pipeline of that many clocks inside each FE: the saturated outputs of
    the first ``fe_stages`` shared multipliers are registered (with ``fe_stages`` =
    multipliers + 1 also the function's value, before the output function), every
    signal that skips a stage is delayed to it, and the FE output is padded to
    exactly ``fe_stages`` clocks (:mod:`vpld_hw.gen.fe_fixed`). Values are
    unchanged: only when they appear.
    ``fold`` (``pipeline = "layer"`` only, default 0 = not folded): a
    time-multiplexed core of ``fold`` physical FABs that evaluate every layer's
    FABs, ``fold`` per clock, layer after layer, keeping every FAB's output in
    a register (:mod:`vpld_hw.gen.fold`): area for clocks per vector.
    ``cbs_mirror`` (true / false; absent: by size, :func:`vpld_hw.gen.regfile.mirrored`):
    the register file reads the CBS back from a LUT-RAM mirror instead of the
    shadow flip-flops (:mod:`vpld_hw.gen.regfile`); what a read returns is the same.
    ``read_stages`` (0, 1 or 2, default 0): 1 puts a register inside the register file's read
    multiplexer, so a bus read answers one clock later (the adapters wait for it as they wait
    for a settling core); for a register file too wide to read in one 50 MHz clock; 2 also
    registers the read address first, in copies, and a read answers two clocks later. Values
    are unchanged; a PIO design has no register file and ignores it.
    ``write_stages`` (0 or 1, default 0): 1 registers every bus write before it reaches the
    register file's flip-flops, so it takes effect one clock later (reads wait for it, as for a
    settling core), and the commit in copies that each load a share of the live CBS: the commit's
    fan-out and the CBS write decode start at flip-flops instead of at the bus. LATENCY still
    counts from the clock the written value is there; values are unchanged. A PIO design has no
    register file to stage (its conduits are the PIO cores' registers): there it only copies the
    commit's edge detector, each copy loading a share of the live CBS, and no clock changes.
    ``replicate`` (folded cores only, default 0 = off; 1 .. the signal's bits): register
    replication for the folded core's widest fan-outs (:mod:`vpld_hw.gen.fold`): each physical
    FAB's multiplexer select fields in ``replicate`` copies, each steering its own share of
    the signals' bits; every store entry's write enable a flip-flop of a step token instead
    of a decode of the step counter; the configuration queue shifting every clock with no
    clock enable, its load chosen by copies of the start. Values and clocks are unchanged.
    """

    pipeline: str = "layer"
    int_bits: int | None = None
    frac_bits: int | None = None
    fe_stages: int = 0
    fold: int = 0
    cbs_mirror: bool | None = None
    read_stages: int = 0
    replicate: int = 0
    write_stages: int = 0

    @property
    def fixed(self) -> bool:
        return self.frac_bits is not None

    @property
    def word_bits(self) -> int:
        """Bits of one signal: 1 for a D-VPLD, 1 + m + n for a fixed-point F-VPLD."""
        return 1 if self.frac_bits is None else 1 + self.int_bits + self.frac_bits

    @property
    def qformat(self) -> str | None:
        return None if self.frac_bits is None else f"Q{self.int_bits}.{self.frac_bits}"

    def steps(self, layers: Sequence[int]) -> tuple[int, ...]:
        """Clocks each layer's FABs take to enter the physical FABs: ``ceil(FABs / fold)``
        folded, one clock (every FAB at once) otherwise."""
        return tuple(-(-n // self.fold) if self.fold else 1 for n in layers)

    def latency(self, layers: Sequence[int]) -> int:
        """Clocks from a new input or commit to the outputs that answer it. Unfolded: per
        layer its register (``pipeline = "layer"``) plus the FE's inner registers. Folded:
        per layer its steps, then the FE's inner registers drain before the next layer
        reads the results, after one clock that fetches the first configuration (vpld_hw.gen.fold)."""
        per_fe = (1 if self.pipeline == "layer" else 0) + self.fe_stages
        if not self.fold:
            return len(layers) * per_fe
        # one clock fetches the first step's configuration (the physical FABs' fields are registered)
        return 1 + sum(s + self.fe_stages for s in self.steps(layers))

    def clocks_per_vector(self, layers: Sequence[int]) -> int:
        """Clocks between two input vectors at full rate: 1 for an unfolded core (a
        pipeline takes a vector per clock), the latency for a folded one (it holds one
        vector at a time)."""
        return self.latency(layers) if self.fold else 1

    def unfolded(self) -> "Hardware":
        """The same options without the fold (a frozen export is never folded: it holds one FE per FAB)."""
        return replace(self, fold=0, replicate=0)

    def canonical(self) -> dict:
        out = {"pipeline": self.pipeline, "qformat": self.qformat}
        if self.fe_stages:  # absent when 0: every design without it keeps its hw_hash
            out["fe_stages"] = self.fe_stages
        if self.fold:
            out["fold"] = self.fold
        if self.cbs_mirror is not None:  # absent when chosen by size
            out["cbs_mirror"] = self.cbs_mirror
        if self.read_stages:  # absent when 0, as fe_stages
            out["read_stages"] = self.read_stages
        if self.replicate:
            out["replicate"] = self.replicate
        if self.write_stages:  # absent when 0, as read_stages
            out["write_stages"] = self.write_stages
        return out


def _fold_from(data: Mapping, pipeline: str, layers: Sequence[int], source: str | None) -> int:
    fold = data.get("fold", 0)
    widest = max(layers) if all(_is_int(n) for n in layers) and layers else 1
    if not _is_int(fold) or not 0 <= fold <= widest:
        raise VpldError(
            source=source,
            field="hardware.fold",
            value=fold,
            expected=f"an integer 0..{widest}: the physical FABs that evaluate every layer "
            f"(0 = not folded; at most the widest layer's {widest} FABs)",
        )
    if fold and pipeline != "layer":
        raise VpldError(
            "a folded core evaluates over several clocks",
            source=source,
            field="hardware.fold",
            value=fold,
            expected='0 with pipeline = "combinational", or pipeline = "layer"',
        )
    return fold


def _hardware_from(data: Any, datatype: str, table: FETable, source: str | None,
                   layers: Sequence[int] = ()) -> Hardware:
    if not isinstance(data, Mapping):
        raise VpldError(source=source, field="hardware", value=data, expected="a table")
    for key in data:
        if key not in _HARDWARE_KEYS:
            raise unknown_key(key, _HARDWARE_KEYS, source=source, prefix="hardware.")
    pipeline = data.get("pipeline", "layer")
    if pipeline not in PIPELINES:
        raise VpldError(
            source=source, field="hardware.pipeline", value=pipeline, expected=" or ".join(map(repr, PIPELINES))
        )
    fold = _fold_from(data, pipeline, layers, source)
    mirror = data.get("cbs_mirror")
    if mirror is not None and not isinstance(mirror, bool):
        raise VpldError(source=source, field="hardware.cbs_mirror", value=mirror,
                        expected="true or false (absent: chosen by the CBS's size)")
    read_stages = data.get("read_stages", 0)
    if not _is_int(read_stages) or not 0 <= read_stages <= 2:
        raise VpldError(source=source, field="hardware.read_stages", value=read_stages,
                        expected="0, 1 or 2 (1: a register inside the register file's read multiplexer, "
                        "2: also the address registered before it)")
    write_stages = data.get("write_stages", 0)
    if not _is_int(write_stages) or not 0 <= write_stages <= 1:
        raise VpldError(source=source, field="hardware.write_stages", value=write_stages,
                        expected="0 or 1 (1: every bus write registered before the register file, "
                        "the commit in copies)")
    if datatype == "digital":
        stages = data.get("fe_stages", 0)
        if not _is_int(stages) or not 0 <= stages <= 1:
            raise VpldError(
                "a digital FE is one LUT: at most a register between its multiplexers and the LUT",
                source=source,
                field="hardware.fe_stages",
                value=stages,
                expected="0 or 1 (1: the multiplexers' outputs and the FE code registered)",
            )
        _stages_need_layers(stages, pipeline, source)
        if "qformat" in data:
            raise VpldError(
                "a digital VPLD has 1-bit signals",
                source=source,
                field="hardware.qformat",
                value=data["qformat"],
                expected="no qformat (it applies to float VPLDs only)",
            )
        return Hardware(pipeline, fe_stages=int(stages), fold=fold, cbs_mirror=mirror, read_stages=int(read_stages),
                        replicate=_replicate_from(data, fold, 1, source), write_stages=int(write_stages))
    q = data.get("qformat", DEFAULT_QFORMAT)
    m = _QFORMAT.match(q) if isinstance(q, str) else None
    if m is None or not (1 <= int(m[1]) and 1 <= int(m[2]) and 1 + int(m[1]) + int(m[2]) <= 32):
        raise VpldError(
            source=source,
            field="hardware.qformat",
            value=q,
            expected="'Qm.n' with m >= 1 integer and n >= 1 fraction bits, 1 + m + n <= 32 (e.g. 'Q4.11')",
        )
    slots, top = multiplier_slots(table), fe_stages_max(table)
    stages = data.get("fe_stages", 0)
    if not _is_int(stages) or not 0 <= stages <= top:
        raise VpldError(
            source=source,
            field="hardware.fe_stages",
            value=stages,
            expected=f"an integer 0..{top} (FE table {table.name!r} has {slots} shared multipliers; "
            f"{slots + 1} also registers the value before the output function"
            + (f", {slots + 2} also the sigmoid's ROM outputs" if table.output == "sigmoid" else "")
            + f", {fe_stages_operands(table)} also the FE's operands, up to {top} also each multiplier's operands)",
        )
    _stages_need_layers(stages, pipeline, source)
    word = 1 + int(m[1]) + int(m[2])
    return Hardware(pipeline, int(m[1]), int(m[2]), stages, fold, mirror, int(read_stages),
                    _replicate_from(data, fold, word, source), int(write_stages))


def _replicate_from(data: Mapping, fold: int, word: int, source: str | None) -> int:
    """``[hardware] replicate``: 0 (off), or 1 .. the signal's bits copies of a folded core's select fields."""
    rep = data.get("replicate", 0)
    if not _is_int(rep) or not 0 <= rep <= word:
        raise VpldError(source=source, field="hardware.replicate", value=rep,
                        expected=f"an integer 0..{word}: copies of each physical FAB's select fields, at most one "
                        f"per bit of a {word}-bit signal (0 = off)")
    if rep and not fold:
        raise VpldError("register replication is for a folded core's wide fan-outs", source=source,
                        field="hardware.replicate", value=rep, expected="0 without hardware.fold, or a fold")
    return int(rep)


def _stages_need_layers(stages: int, pipeline: str, source: str | None) -> None:
    """An FE pipeline (digital or fixed point) is only for a core with the layer registers."""
    if stages and pipeline != "layer":
        raise VpldError(
            "an FE pipeline needs the layer registers (a one-vector-per-clock core)",
            source=source,
            field="hardware.fe_stages",
            value=stages,
            expected='0 with pipeline = "combinational", or pipeline = "layer"',
        )


@dataclass(frozen=True, eq=False)
class Architecture:
    """A validated VPLD description. Build with :meth:`from_dict`, :meth:`build` or :func:`load`."""

    name: str
    inputs: int
    layers: tuple[int, ...]
    table: FETable
    datatype: str
    muxes: int
    description: str = ""
    thesis: Mapping[str, Any] = field(default_factory=dict)
    source: str | None = None
    hardware: Hardware = field(default_factory=Hardware)

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None) -> "Architecture":
        """Validate the data of an architecture file (``{"vpld": {...}, "thesis": {...}}``)."""
        if not isinstance(data, Mapping):
            raise VpldError(source=source, field="(top level)", value=data, expected="a table with a [vpld] section")
        for key in data:
            if key not in _TOP_KEYS:
                raise unknown_key(key, _TOP_KEYS, source=source)
        if "vpld" not in data or not isinstance(data["vpld"], Mapping):
            raise VpldError("missing [vpld] section", source=source, field="vpld", expected="a [vpld] table")
        v = data["vpld"]
        for key in v:
            if key not in _VPLD_KEYS:
                raise unknown_key(key, _VPLD_KEYS, source=source, prefix="vpld.")

        def need(key: str) -> Any:
            if key not in v:
                raise VpldError("missing key", source=source, field=f"vpld.{key}")
            return v[key]

        name = need("name")
        if not isinstance(name, str) or not _NAME.match(name):
            raise VpldError(
                source=source,
                field="vpld.name",
                value=name,
                expected="a name of letters, digits, '_', '.', '-' starting with a letter (it names HDL modules)",
            )
        inputs = need("inputs")
        if not _is_int(inputs) or inputs < 1:
            raise VpldError(source=source, field="vpld.inputs", value=inputs, expected="a positive integer")
        layers = need("layers")
        if not isinstance(layers, (list, tuple)) or not layers:
            raise VpldError(
                source=source, field="vpld.layers", value=layers, expected="a non-empty list of FABs per layer"
            )
        for i, n in enumerate(layers):
            if not _is_int(n) or n < 1:
                raise VpldError(
                    source=source,
                    field=f"vpld.layers[{i}]",
                    value=n,
                    expected=f"a positive integer (the FABs in layer {i + 1})",
                )
        spec = need("fe_table")
        if isinstance(spec, str):
            table = get_table(spec, source=source, field="vpld.fe_table")
        elif isinstance(spec, Mapping):
            table = table_from_spec(spec, name=f"{name}-fe", source=source, prefix="vpld.fe_table.")
        else:
            raise VpldError(
                source=source,
                field="vpld.fe_table",
                value=spec,
                expected="a built-in table name or an inline table {functions = [...]}",
            )
        datatype = v.get("datatype", table.datatype)
        if datatype not in DATATYPES:
            hint = " (a fixed-point hardware F-VPLD is datatype 'float' with [hardware] qformat)" if datatype in ("fixed", "fixed-point") else ""
            raise VpldError(
                source=source, field="vpld.datatype", value=datatype, expected="'digital' or 'float'" + hint
            )
        if datatype != table.datatype:
            raise VpldError(
                f"FE table {table.name!r} is {table.datatype}",
                source=source,
                field="vpld.datatype",
                value=datatype,
                expected=f"{table.datatype!r} or a {datatype} FE table",
            )
        muxes = v.get("muxes", table.arity)
        if not _is_int(muxes) or muxes != table.arity:
            raise VpldError(
                source=source,
                field="vpld.muxes",
                value=muxes,
                expected=f"{table.arity}, the arity of FE table {table.name!r} (one multiplexer per variable)",
            )
        description = v.get("description", "")
        if not isinstance(description, str):
            raise VpldError(source=source, field="vpld.description", value=description, expected="a string")
        thesis = data.get("thesis", {})
        if not isinstance(thesis, Mapping):
            raise VpldError(source=source, field="thesis", value=thesis, expected="a table")
        for key in thesis:
            if key not in _THESIS_KEYS:
                raise unknown_key(key, _THESIS_KEYS, source=source, prefix="thesis.")
        return cls(
            name=name,
            inputs=inputs,
            layers=tuple(layers),
            table=table,
            datatype=datatype,
            muxes=muxes,
            description=description,
            thesis=dict(thesis),
            source=source,
            hardware=_hardware_from(data.get("hardware", {}), datatype, table, source, tuple(layers)),
        )

    @classmethod
    def build(
        cls,
        name: str,
        inputs: int,
        layers: Sequence[int],
        fe_table: str | Mapping[str, Any],
        *,
        datatype: str | None = None,
        muxes: int | None = None,
        description: str = "",
        hardware: Mapping[str, Any] | None = None,
    ) -> "Architecture":
        """The same thing as a TOML file, built in Python (same validation)."""
        v: dict[str, Any] = {"name": name, "inputs": inputs, "layers": list(layers), "fe_table": fe_table}
        if datatype is not None:
            v["datatype"] = datatype
        if muxes is not None:
            v["muxes"] = muxes
        if description:
            v["description"] = description
        data: dict[str, Any] = {"vpld": v}
        if hardware is not None:
            data["hardware"] = dict(hardware)
        return cls.from_dict(data, source="<python>")

    # ------------------------------------------------------------------ derived structure

    @property
    def outputs(self) -> int:
        return self.layers[-1]

    @property
    def n_layers(self) -> int:
        return len(self.layers)

    @property
    def n_fabs(self) -> int:
        return sum(self.layers)

    @cached_property
    def layer_inputs(self) -> tuple[int, ...]:
        """Signals each layer's multiplexers choose from."""
        return (self.inputs,) + self.layers[:-1]

    @cached_property
    def layer_start(self) -> tuple[int, ...]:
        """Index of each layer's first FAB in the flat FAB order; the last entry is n_fabs."""
        return tuple(int(x) for x in np.concatenate([[0], np.cumsum(self.layers)]))

    @cached_property
    def mux_bits(self) -> tuple[int, ...]:
        return tuple(_bits(n) for n in self.layer_inputs)

    @property
    def latency(self) -> int:
        """The EHW's LATENCY register: clocks from an input write or commit to the outputs."""
        return self.hardware.latency(self.layers)

    @property
    def clocks_per_vector(self) -> int:
        return self.hardware.clocks_per_vector(self.layers)

    @property
    def fe_bits(self) -> int:
        return _bits(self.table.size)

    @cached_property
    def fab_bits(self) -> tuple[int, ...]:
        return tuple(self.muxes * m + self.fe_bits for m in self.mux_bits)

    @cached_property
    def cbs_bits(self) -> int:
        return sum(n * b for n, b in zip(self.layers, self.fab_bits))

    @cached_property
    def search_space_log10(self) -> float:
        """log10 of thesis eq. 4.11."""
        return sum(
            n * (self.muxes * math.log10(q) + math.log10(self.table.size))
            for n, q in zip(self.layers, self.layer_inputs)
        )

    @property
    def search_space(self) -> str:
        """Eq. 4.11 in scientific notation, e.g. ``'1.30e53'``."""
        exp = math.floor(self.search_space_log10)
        return f"{10 ** (self.search_space_log10 - exp):.2f}e{exp}"

    @cached_property
    def fields(self) -> tuple[CBSField, ...]:
        """Every CBS field in packing order (bit 0 is the first field's LSB)."""
        out = []
        offset = 0
        for layer, (n, q, mb) in enumerate(zip(self.layers, self.layer_inputs, self.mux_bits)):
            for fab in range(n):
                for slot in range(self.muxes):
                    out.append(CBSField(layer, fab, slot, "mux", offset, mb, q))
                    offset += mb
                out.append(CBSField(layer, fab, self.muxes, "fe", offset, self.fe_bits, self.table.size))
                offset += self.fe_bits
        assert offset == self.cbs_bits
        return tuple(out)

    def _field_array(self, attr: str) -> np.ndarray:
        a = np.array([getattr(f, attr) for f in self.fields], dtype=np.int64)
        a = a.reshape(self.n_fabs, self.muxes + 1)
        a.setflags(write=False)
        return a

    @cached_property
    def field_offsets(self) -> np.ndarray:
        """[n_fabs, muxes+1] bit offset of each field in the packed CBS."""
        return self._field_array("offset")

    @cached_property
    def field_widths(self) -> np.ndarray:
        return self._field_array("width")

    @cached_property
    def field_capacity(self) -> np.ndarray:
        """[n_fabs, muxes+1] number of values each field can hold (``2**width``)."""
        a = np.left_shift(1, self.field_widths)
        a.setflags(write=False)
        return a

    @cached_property
    def field_limits(self) -> np.ndarray:
        """[n_fabs, muxes+1] number of meaningful values of each field."""
        return self._field_array("limit")

    # ------------------------------------------------------------------ identity

    def canonical(self) -> dict:
        """The semantic content: what the hash covers (not the name or description)."""
        return {
            "inputs": self.inputs,
            "layers": list(self.layers),
            "muxes": self.muxes,
            "datatype": self.datatype,
            "fe": self.table.canonical(),
        }

    @cached_property
    def hw_hash(self) -> str:
        """sha256 of :meth:`canonical` plus the ``[hardware]`` options: the EHW's identity.

        The ARCH_HASH identification register carries its first 32 bits, so a
        driver also refuses a design with another pipeline or Q format.
        """
        blob = json.dumps({**self.canonical(), "hardware": self.hardware.canonical()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    @property
    def hw_hash32(self) -> int:
        return int(self.hw_hash[:8], 16)

    @cached_property
    def hash(self) -> str:
        """sha256 of :meth:`canonical` (the VPLD's function; CBS files carry it)."""
        blob = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    @property
    def hash32(self) -> int:
        return int(self.hash[:8], 16)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Architecture) and self.hash == other.hash and self.name == other.name

    def __hash__(self) -> int:
        return hash((self.name, self.hash))

    def __repr__(self) -> str:
        return (
            f"Architecture({self.name!r}, inputs={self.inputs}, layers={list(self.layers)}, "
            f"fe_table={self.table.name!r}, datatype={self.datatype!r})"
        )

    def summary(self) -> dict:
        """What ``vpld-hw arch show --json`` prints."""
        return {
            "name": self.name,
            "description": self.description,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "layers": list(self.layers),
            "datatype": self.datatype,
            "fe_table": self.table.name,
            "functions": self.table.size,
            "muxes": self.muxes,
            "field_widths": [
                {
                    "layer": i + 1,
                    "fabs": n,
                    "inputs": q,
                    "mux_bits": mb,
                    "fe_bits": self.fe_bits,
                    "fab_bits": fb,
                }
                for i, (n, q, mb, fb) in enumerate(zip(self.layers, self.layer_inputs, self.mux_bits, self.fab_bits))
            ],
            "cbs_bits": self.cbs_bits,
            "search_space_log10": self.search_space_log10,
            "search_space": self.search_space,
            "hash": self.hash,
            "hardware": {
                "pipeline": self.hardware.pipeline,
                "qformat": self.hardware.qformat,
                "fe_stages": self.hardware.fe_stages,
                "fold": self.hardware.fold,
                "cbs_mirror": self.hardware.cbs_mirror,
                "read_stages": self.hardware.read_stages,
                "replicate": self.hardware.replicate,
                "write_stages": self.hardware.write_stages,
                "latency": self.latency,
                "clocks_per_vector": self.clocks_per_vector,
                "hw_hash": self.hw_hash,
            },
            "source": self.source,
        }


# ---------------------------------------------------------------------- files


def load(path: str | Path) -> Architecture:
    """Load an architecture TOML file."""
    src = str(path)
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError) as err:
        raise VpldError(f"cannot read: {err}", source=src) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise VpldError(f"invalid TOML: {err}", source=src) from None
    return Architecture.from_dict(data, source=src)


def shipped() -> dict[str, Path]:
    """The architectures every registered task ships in its ``arch/`` folder, by name."""
    from .registry import arch_dirs

    return {p.stem: p for p in sorted(f for d in arch_dirs() for f in d.glob("*.toml"))}


def resolve(ref: str | Path | Architecture) -> Architecture:
    """An Architecture from a file path or the name of a shipped architecture."""
    if isinstance(ref, Architecture):
        return ref
    p = Path(ref)
    if p.suffix == ".toml" or p.exists():
        return load(p)
    known = shipped()
    if str(ref) in known:
        return load(known[str(ref)])
    raise VpldError(
        "no such file or shipped architecture",
        field="architecture",
        value=str(ref),
        expected="a .toml file or one of " + ", ".join(known),
    )
