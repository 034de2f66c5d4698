"""The register map: the one contract between the EHW, its drivers and the tests.

Every bus-facing artefact is generated from :func:`build`: the register block
the Amaranth generator elaborates, ``regmap.json``, the C header, the board
driver's checks and the fake memory the driver is unit-tested against.

Layout (byte offsets, 32-bit little-endian words, AXI and Avalon alike)::

    0x000  identification (read-only)   MAGIC, VERSION, ARCH_HASH, CBS_BITS,
                                        N_INPUTS, N_OUTPUTS, LATENCY, FORMAT
    0x020  CONTROL (write-only)         bit 0: COMMIT shadow CBS -> live CBS
    0x024  COMMITS (read-only)          commits since reset (wraps at 2**32)
    IN_BASE   IN0..   (read-write)      the input vector
    OUT_BASE  OUT0..  (read-only)       the output vector
    CBS_BASE  CBS0..  (read-write)      the shadow CBS (packed form, word k = bits 32k..32k+31)

Digital VPLDs pack signals 32 per word, signal ``i`` at bit ``i % 32`` of word
``i // 32``. Fixed-point F-VPLDs put one signal per word, two's complement,
sign-extended to 32 bits on read (``FORMAT`` gives the Q format).

Accesses the map does not define still get an answer: reading an unmapped
offset returns 0 with a decode error, writing a read-only register or an
unmapped offset changes nothing and returns an error response, an unaligned
address returns a slave error (see :data:`RESPONSES`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from ..arch import Architecture
from ..errors import VpldError

MAGIC = 0x56504C44  # "VPLD"
VERSION = (1, 0)  # major changes break drivers; minor ones only add registers
SCHEMA = "vpld-hw/regmap/1"
BUSES = ("axi", "avalon", "pio")  # the memory-mapped buses of the DE10-Nano's HPS
SERIAL_BUSES = ("uart",)  # a serial link from a host PC (vpld_hw.driver.uart): the AXI register layout behind it
ALL_BUSES = BUSES + SERIAL_BUSES
MAX_SPAN = 1 << 16  # one component's window in the 2 MiB lightweight bridge
IN_BASE = 0x040
WINDOW_ALIGN = 0x40

# Responses on the bus; AXI RRESP/BRESP codes, Avalon `response` uses the same values.
RESPONSES = {"okay": 0b00, "slverr": 0b10, "decerr": 0b11}


@dataclass(frozen=True)
class Register:
    name: str
    offset: int  # bytes
    width: int  # meaningful bits (the rest read 0)
    access: str  # "ro" | "rw" | "wo"
    reset: int
    group: str  # "id" | "control" | "in" | "out" | "cbs"
    description: str
    # PIO systems only: the component conduit port and its first bit that the
    # Altera PIO core at ``offset`` drives (or samples).
    port: str | None = None
    port_lsb: int = 0


@dataclass(frozen=True)
class FieldSlice:
    """Bits ``word_lsb .. word_lsb+width-1`` of CBS word ``word`` hold bits
    ``field_lsb ..`` of CBS field ``field``."""

    field: str
    word: int
    word_lsb: int
    field_lsb: int
    width: int


@dataclass(frozen=True)
class RegMap:
    arch: Architecture
    bus: str
    registers: tuple[Register, ...]
    in_base: int
    out_base: int
    cbs_base: int
    span: int  # bytes, a power of two
    uart: dict | None = field(default=None, compare=False)  # bus "uart": the link's parameters (see uart_link)

    @property
    def addr_bits(self) -> int:
        return self.span.bit_length() - 1

    @property
    def in_words(self) -> int:
        return sum(r.group == "in" for r in self.registers)

    @property
    def out_words(self) -> int:
        return sum(r.group == "out" for r in self.registers)

    @property
    def cbs_words(self) -> int:
        return sum(r.group == "cbs" for r in self.registers)

    def __getitem__(self, name: str) -> Register:
        for r in self.registers:
            if r.name == name:
                return r
        raise KeyError(name)

    def at(self, offset: int) -> Register | None:
        for r in self.registers:
            if r.offset == offset:
                return r
        return None

    @property
    def id_values(self) -> dict[str, int]:
        """What the read-only identification registers hold."""
        return {r.name: r.reset for r in self.registers if r.group == "id"}

    def cbs_slices(self) -> list[FieldSlice]:
        """Where each CBS field sits in the CBS words (a field may straddle two)."""
        out = []
        for f in self.arch.fields:
            done = 0
            while done < f.width:
                bit = f.offset + done
                word, lsb = divmod(bit, 32)
                n = min(f.width - done, 32 - lsb)
                out.append(FieldSlice(f.name, word, lsb, done, n))
                done += n
        return out

    # ------------------------------------------------------------------ emitters

    def to_json(self) -> dict[str, Any]:
        a = self.arch
        hw = a.hardware
        return {
            "format": SCHEMA,
            "arch": a.name,
            "arch_hash": a.hash,
            "hw_hash": a.hw_hash,
            "bus": self.bus,
            "version": list(VERSION),
            "data_bits": 32,
            "span": self.span,
            "addr_bits": self.addr_bits,
            "inputs": a.inputs,
            "outputs": a.outputs,
            "cbs_bits": a.cbs_bits,
            "signal_bits": hw.word_bits,
            "qformat": hw.qformat,
            "pipeline": hw.pipeline,
            "fe_stages": hw.fe_stages,
            "fold": hw.fold,
            "read_stages": hw.read_stages,  # 1: a bus read answers a clock later (vpld_hw.gen.regfile)
            "write_stages": hw.write_stages,  # 1: a bus write takes effect a clock later (vpld_hw.gen.regfile)
            "replicate": hw.replicate,  # copies of the folded core's select fields (vpld_hw.gen.fold)
            "latency": a.latency,
            "clocks_per_vector": a.clocks_per_vector,
            "windows": {
                "in": {"base": self.in_base, "words": self.in_words},
                "out": {"base": self.out_base, "words": self.out_words},
                "cbs": {"base": self.cbs_base, "words": self.cbs_words},
            },
            "responses": dict(RESPONSES),
            "registers": [asdict(r) for r in self.registers],
            "cbs_fields": [
                {"name": f.name, "layer": f.layer, "fab": f.fab, "slot": f.slot, "kind": f.kind,
                 "offset": f.offset, "width": f.width, "limit": f.limit}
                for f in a.fields
            ],
            "cbs_slices": [asdict(s) for s in self.cbs_slices()],
            **({"uart": dict(self.uart)} if self.uart is not None else {}),
        }

    def c_header(self) -> str:
        a = self.arch
        p = _c_name(a.name).upper()
        lines = [
            f"/* Register map of the VPLD EHW '{a.name}' ({self.bus} bus), generated by vpld-hw. */",
            f"/* Architecture hash {a.hash}; do not edit, regenerate with `vpld-hw gen`. */",
            f"#ifndef {p}_REGMAP_H",
            f"#define {p}_REGMAP_H",
            "",
            f"#define {p}_SPAN 0x{self.span:X}u",
            f"#define {p}_SIGNAL_BITS {a.hardware.word_bits}u",
            f"#define {p}_IN_BASE 0x{self.in_base:03X}u",
            f"#define {p}_IN_WORDS {self.in_words}u",
            f"#define {p}_OUT_BASE 0x{self.out_base:03X}u",
            f"#define {p}_OUT_WORDS {self.out_words}u",
            f"#define {p}_CBS_BASE 0x{self.cbs_base:03X}u",
            f"#define {p}_CBS_WORDS {self.cbs_words}u",
            f"#define {p}_COMMIT 0x1u /* value to write to CONTROL */",
            "",
            "/* Registers: byte offset (REG_) and, for identification registers, the value (ID_). */",
        ]
        for r in self.registers:
            if r.group in ("id", "control"):
                lines.append(f"#define {p}_REG_{r.name} 0x{r.offset:03X}u /* {r.access}: {r.description} */")
        for name, value in self.id_values.items():
            lines.append(f"#define {p}_ID_{name} 0x{value:08X}u")
        lines += ["", "/* CBS fields: word, lsb within the word, width (a field may span two words). */"]
        for s in self.cbs_slices():
            n = _c_name(s.field).upper() + (f"_PART{s.field_lsb}" if s.width != _width(a, s.field) else "")
            lines.append(f"#define {p}_CBS_{n} {s.word}u, {s.word_lsb}u, {s.width}u")
        lines += ["", f"#endif /* {p}_REGMAP_H */", ""]
        return "\n".join(lines)


def _width(arch: Architecture, name: str) -> int:
    return next(f.width for f in arch.fields if f.name == name)


def _c_name(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def _align(x: int, a: int) -> int:
    return (x + a - 1) // a * a


def _words(arch: Architecture, signals: int) -> int:
    return signals if arch.hardware.fixed else math.ceil(signals / 32)


UART_CLOCK_HZ = 25_000_000  # the ULX3S's oscillator, the bridge's default fabric clock
UART_MIN_CLOCKS_PER_BIT = 8
UART_MAX_BAUD_ERROR = 0.02  # 8N1 tolerates a few per cent between the two ends; keep ours within 2 %


def uart_link(baud: int | None = None, clock_hz: int = UART_CLOCK_HZ) -> dict:
    """The UART link of a ``uart`` map: baud, fabric clock, clocks per bit (the bridge's divisor), limits.

    A baud the fabric clock cannot divide within 2 % (or with fewer than 8 clocks per bit) is refused."""
    from ..driver.uart import BITS_PER_BYTE, DEFAULT_BAUD, LIMITS, PROTOCOL

    baud = DEFAULT_BAUD if baud is None else baud
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise VpldError(field="--baud", value=baud, expected="a positive integer (bits per second)")
    if isinstance(clock_hz, bool) or not isinstance(clock_hz, int) or clock_hz <= 0:
        raise VpldError(field="clock_hz", value=clock_hz, expected="a positive integer (Hz)")
    cpb = round(clock_hz / baud)
    err = (clock_hz / max(cpb, 1) - baud) / baud
    if cpb < UART_MIN_CLOCKS_PER_BIT or abs(err) > UART_MAX_BAUD_ERROR:
        fits = sorted({b for b in (115200, 230400, 460800, 921600, 1_000_000, 1_500_000, 2_000_000, 3_000_000)
                       if round(clock_hz / b) >= UART_MIN_CLOCKS_PER_BIT
                       and abs(clock_hz / round(clock_hz / b) - b) / b <= UART_MAX_BAUD_ERROR})
        raise VpldError(
            f"{clock_hz / 1e6:g} MHz / {baud} = {clock_hz / baud:.2f} clocks per bit"
            + (f" ({100 * err:+.1f} % off)" if cpb >= UART_MIN_CLOCKS_PER_BIT else ""),
            field="--baud", value=baud,
            expected=f"a baud within {100 * UART_MAX_BAUD_ERROR:g} % of {clock_hz / 1e6:g} MHz / n, n >= "
                     f"{UART_MIN_CLOCKS_PER_BIT} (e.g. {', '.join(map(str, fits))})")
    return {"protocol": PROTOCOL, "baud": baud, "clock_hz": clock_hz, "clocks_per_bit": cpb,
            "actual_baud": clock_hz / cpb, "baud_error": err, "bits_per_byte": BITS_PER_BYTE, **LIMITS}


def build(arch: Architecture, bus: str = "axi", *, uart: dict | None = None) -> RegMap:
    """The register map of ``arch`` behind ``bus``.

    For ``pio`` there is no register block in the component: each register is
    the data register of one Altera PIO core (16 bytes apart, as Platform
    Designer places them) wired to a slice of a conduit port, the thesis's way.
    Only ARCH_HASH of the identification registers exists there, CONTROL is a
    1-bit PIO whose rising edge commits, and the PIO cores holding CBS words
    are the shadow CBS.
    """
    if bus not in ALL_BUSES:
        raise VpldError(field="bus", value=bus, expected=" or ".join(ALL_BUSES))
    if uart is not None and bus != "uart":
        raise VpldError("only a uart map has link parameters", field="bus", value=bus, expected="uart")
    if bus == "uart" and uart is None:
        uart = uart_link()
    if bus == "pio":
        return _build_pio(arch)
    hw = arch.hardware
    fmt = 0 if not hw.fixed else (1 << 16) | (hw.int_bits << 8) | hw.frac_bits
    latency = arch.latency
    regs = [
        Register("MAGIC", 0x00, 32, "ro", MAGIC, "id", "0x56504C44, ASCII 'VPLD'"),
        Register("VERSION", 0x04, 32, "ro", VERSION[0] << 16 | VERSION[1], "id", "register map version major<<16 | minor"),
        Register("ARCH_HASH", 0x08, 32, "ro", arch.hw_hash32, "id", "first 32 bits of the architecture's hw_hash"),
        Register("CBS_BITS", 0x0C, 32, "ro", arch.cbs_bits, "id", "bits of the configuration bitstream"),
        Register("N_INPUTS", 0x10, 32, "ro", arch.inputs, "id", "signals in the input vector"),
        Register("N_OUTPUTS", 0x14, 32, "ro", arch.outputs, "id", "signals in the output vector"),
        Register("LATENCY", 0x18, 32, "ro", latency, "id", "clocks from an input write or commit to the outputs"),
        Register("FORMAT", 0x1C, 32, "ro", fmt, "id", "0: digital; else bit 16 set, int bits [15:8], frac bits [7:0]"),
        Register("CONTROL", 0x20, 1, "wo", 0, "control", "write bit 0 = 1: commit the shadow CBS (reads 0)"),
        Register("COMMITS", 0x24, 32, "ro", 0, "control", "number of commits since reset"),
    ]
    sig = hw.word_bits
    n_in, n_out, n_cbs = _words(arch, arch.inputs), _words(arch, arch.outputs), math.ceil(arch.cbs_bits / 32)

    def window(group: str, prefix: str, base: int, n: int, signals: int, access: str, what: str) -> None:
        for k in range(n):
            if group == "cbs":
                w = min(32, arch.cbs_bits - 32 * k)
            elif hw.fixed:
                w = sig
            else:
                w = min(32, signals - 32 * k)
            regs.append(Register(f"{prefix}{k}", base + 4 * k, w, access, 0, group, what))

    out_base = _align(IN_BASE + 4 * n_in, WINDOW_ALIGN)
    cbs_base = _align(out_base + 4 * n_out, WINDOW_ALIGN)
    end = cbs_base + 4 * n_cbs
    span = 1 << max(8, (end - 1).bit_length())
    if span > MAX_SPAN:
        raise VpldError(
            f"the register map needs {end} bytes (inputs {n_in}, outputs {n_out}, CBS {n_cbs} words)",
            field="architecture",
            value=arch.name,
            expected=f"at most {MAX_SPAN} bytes ({MAX_SPAN // 1024} KiB) per component",
        )
    window("in", "IN", IN_BASE, n_in, arch.inputs, "rw", "input vector")
    window("out", "OUT", out_base, n_out, arch.outputs, "ro", "output vector")
    window("cbs", "CBS", cbs_base, n_cbs, arch.cbs_bits, "rw", "shadow CBS word (live after COMMIT)")
    return RegMap(arch, bus, tuple(regs), IN_BASE, out_base, cbs_base, span, uart)


PIO_STRIDE = 0x10  # an Altera PIO core occupies 4 registers


def _build_pio(arch: Architecture) -> RegMap:
    hw = arch.hardware
    regs = [
        Register("ARCH_HASH", 0x00, 32, "ro", arch.hw_hash32, "id", "first 32 bits of the architecture's hw_hash", "pio_id"),
        Register("CONTROL", 0x10, 1, "wo", 0, "control", "rising edge: commit pio_cbs to the live CBS", "pio_commit"),
    ]
    off = 0x20

    def window(group: str, prefix: str, port: str, signals: int, access: str, what: str) -> int:
        nonlocal off
        base = off
        bits = signals * hw.word_bits if group != "cbs" else signals
        per = hw.word_bits if (hw.fixed and group != "cbs") else 32
        for k, lsb in enumerate(range(0, bits, per)):
            regs.append(Register(f"{prefix}{k}", off, min(per, bits - lsb), access, 0, group, what, port, lsb))
            off += PIO_STRIDE
        return base

    # output-only PIO cores do not read back their data register: write-only
    in_base = window("in", "IN", "pio_x", arch.inputs, "wo", "input vector")
    out_base = window("out", "OUT", "pio_y", arch.outputs, "ro", "output vector")
    cbs_base = window("cbs", "CBS", "pio_cbs", arch.cbs_bits, "wo", "shadow CBS word (live after CONTROL rises)")
    span = 1 << max(8, (off - 1).bit_length())
    if span > MAX_SPAN:
        raise VpldError(
            f"a PIO system needs {off // PIO_STRIDE} PIO cores ({off} bytes)",
            field="architecture",
            value=arch.name,
            expected=f"at most {MAX_SPAN} bytes per component",
        )
    return RegMap(arch, "pio", tuple(regs), in_base, out_base, cbs_base, span)


def dumps(regmap: RegMap) -> str:
    return json.dumps(regmap.to_json(), indent=1) + "\n"
