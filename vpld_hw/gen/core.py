"""The EHW core, independent of any bus: FAB -> layer -> VPLD core.

Everything structural comes from :class:`vpld_hw.arch.Architecture` (the same
object the software VPLD compiles), and every FE comes from the same table
data: digital FEs are the tables' truth tables as one LUT constant, fixed-point
FEs are built by :mod:`vpld_hw.gen.fe_fixed` from the same expression trees
that :mod:`vpld_hw.fixed` evaluates.

Shared semantics (see :mod:`vpld_hw.cbs`): a multiplexer code past the last
signal of the layer reads 0; an FE code past the last function outputs 0.
Signals are ``W = arch.hardware.word_bits`` wide (1 for a D-VPLD); signal
``i`` of a vector is bits ``W*i .. W*i+W-1``.

A *frozen* core takes the configuration as Python integers: the multiplexers
become wires and each FE holds only its chosen function, so synthesis sees the
evolved circuit and nothing else.
"""

from __future__ import annotations

from typing import Sequence

from amaranth.hdl import Cat, Const, Module, Mux, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..arch import Architecture
from .faults import Fault


def _lut_const(arch: Architecture) -> Const:
    """All truth tables of a digital table in one constant: bit ``code * 2**k + m``
    is function ``code`` at minterm ``m`` (A is bit 0 of ``m``); codes past the
    table are all-zero, the out-of-range rule."""
    k = arch.muxes
    bits = 0
    for code, tt in enumerate(arch.table.truth_tables()):
        bits |= tt << (code << k)
    return Const(bits, (1 << arch.fe_bits) << k)


def slices(w: int, copies: int) -> list[tuple[int, int]]:
    """The bits ``[lo, hi)`` of a ``w``-bit signal each of ``copies`` select copies steers (as even as can be)."""
    cuts = [c * w // copies for c in range(copies + 1)]
    return list(zip(cuts, cuts[1:]))


class FAB(wiring.Component):
    """One function array block: ``muxes`` multiplexers over the layer's signals, then the FE.

    ``src``: the layer's input vector (``q`` signals); ``cfg``: this FAB's CBS
    slice (mux fields then the FE field, LSB first, as packed); ``y``: one signal.
    With ``frozen`` (the field values) there is no ``cfg`` port. ``layer=None``: a
    folded core's physical FAB (vpld_hw.gen.fold) over ``signals`` signals with mux
    fields of ``mux_bits``, its FE code free to change every clock; with ``copies`` > 1
    (``[hardware] replicate``) its ``cfg`` holds that many copies of the mux fields before
    the FE field, copy ``c`` steering bits :func:`slices` ``[c]`` of every signal, so no
    select bit fans out to every bit of the word.
    """

    def __init__(self, arch: Architecture, layer: int | None, frozen: Sequence[int] | None = None, *,
                 fault: Fault | None = None, probe: bool = False, signals: int = 0, mux_bits: int = 0,
                 copies: int = 1):
        self.arch, self.layer = arch, layer
        assert (layer is None) == (signals > 0), "signals and mux_bits are a physical FAB's (layer None)"
        assert copies == 1 or (layer is None and fault is None), "select copies are a physical FAB's (faults: its core's)"
        self.copies = copies
        self.q = signals if layer is None else arch.layer_inputs[layer]
        self.mux_bits = mux_bits if layer is None else arch.mux_bits[layer]
        self.frozen = None if frozen is None else tuple(int(v) for v in frozen)
        self.fault = fault
        w = arch.hardware.word_bits
        sig = {"src": In(self.q * w), "y": Out(w)}
        if self.frozen is None:
            sig["cfg"] = In(copies * arch.muxes * self.mux_bits + arch.fe_bits)
        if probe:  # the mux outputs then the FE output, for the checker's trace
            sig["probe"] = Out((arch.muxes + 1) * w)
        super().__init__(sig)

    def elaborate(self, platform):
        m = Module()
        arch, hw = self.arch, self.arch.hardware
        w, k, mb = hw.word_bits, arch.muxes, self.mux_bits
        # Pad to every code the field can hold: out-of-range codes read 0.
        padded = Cat(self.src, Const(0, ((1 << mb) - self.q) * w))
        cuts = slices(w, self.copies)
        ops: list[Value] = []
        for j in range(k):
            s = Signal(w, name=f"mux{j}")
            if self.copies > 1:  # copy c of the field picks bits cuts[c] of every signal
                parts = []
                for c, (lo, hi) in enumerate(cuts):
                    sel = self.cfg[(c * k + j) * mb : (c * k + j + 1) * mb]
                    part = Cat(*(padded.word_select(i, w)[lo:hi] for i in range(1 << mb)))
                    parts.append(part.word_select(sel, hi - lo))
                m.d.comb += s.eq(Cat(*parts))
            elif self.frozen is None:
                sel = self.cfg[j * mb : (j + 1) * mb]
                if self.fault is not None and self.fault.kind == "mux-off-by-one" and self.fault.mux == j:
                    sel = (sel + 1)[:mb]
                m.d.comb += s.eq(padded.word_select(sel, w) if mb else self.src)
            else:
                code = self.frozen[j]
                m.d.comb += s.eq(self.src.word_select(code, w) if code < self.q else 0)
            ops.append(s)
        at = self.copies * k * mb
        fe_sel = self.cfg[at : at + arch.fe_bits] if self.frozen is None else self.frozen[k]
        if self.fault is not None and self.fault.kind == "fe-swap" and self.frozen is None:
            f, raw = self.fault, fe_sel
            fe_sel = Signal(arch.fe_bits, name="fe_sel")
            m.d.comb += fe_sel.eq(Mux(raw == f.a, f.b, Mux(raw == f.b, f.a, raw)))
        if not hw.fixed:
            minterm = Cat(*ops)
            if hw.fe_stages:  # the multiplexers' outputs and the FE code registered before the LUT
                mq, fq = Signal(k, name="minterm_q"), Signal(arch.fe_bits, name="fe_sel_q")
                m.d.sync += mq.eq(minterm)
                if self.frozen is None:
                    m.d.sync += fq.eq(fe_sel)
                    fe_sel = fq
                minterm = mq
            if self.frozen is None:
                m.d.comb += self.y.eq(_lut_const(arch).bit_select(Cat(minterm, fe_sel), 1))
            elif fe_sel < arch.table.size:
                tt = arch.table.truth_tables()[fe_sel]
                m.d.comb += self.y.eq(Const(tt, 1 << k).bit_select(minterm, 1))
            else:
                m.d.comb += self.y.eq(0)
        else:
            from .fe_fixed import fixed_fe, fixed_fe_const

            sops = [o.as_signed() for o in ops]
            if self.frozen is None:
                out = fixed_fe(m, arch.table, hw, fe_sel, *sops, name="fe", follow_sel=self.layer is None)
            else:
                out = fixed_fe_const(m, arch.table, hw, fe_sel, *sops)
            m.d.comb += self.y.eq(out)
        if "probe" in self.signature.members:
            m.d.comb += self.probe.eq(Cat(*ops, self.y))
        return m


class Layer(wiring.Component):
    """``layers[l]`` FABs reading the same input vector; registered when the
    architecture's pipeline is ``"layer"``."""

    def __init__(self, arch: Architecture, layer: int, frozen: Sequence[Sequence[int]] | None = None, *,
                 fault: Fault | None = None, probe: bool = False):
        self.arch, self.layer, self.frozen, self.fault = arch, layer, frozen, fault
        w = arch.hardware.word_bits
        n = arch.layers[layer]
        sig = {"src": In(arch.layer_inputs[layer] * w), "y": Out(n * w)}
        if frozen is None:
            sig["cfg"] = In(n * arch.fab_bits[layer])
        if probe:
            sig["probe"] = Out(n * (arch.muxes + 1) * w)
        super().__init__(sig)

    def elaborate(self, platform):
        m = Module()
        arch, l = self.arch, self.layer
        fb = arch.fab_bits[l]
        outs, probes = [], []
        probe = "probe" in self.signature.members
        f = self.fault if self.fault is not None and self.fault.layer == l else None
        for i in range(arch.layers[l]):
            fab = FAB(arch, l, None if self.frozen is None else self.frozen[i],
                      fault=f if f is not None and f.at(l, i) else None, probe=probe)
            m.submodules[f"fab{i}"] = fab
            m.d.comb += fab.src.eq(self.src)
            if self.frozen is None:
                m.d.comb += fab.cfg.eq(self.cfg[i * fb : (i + 1) * fb])
            outs.append(fab.y)
            if probe:
                probes.append(fab.probe)
        if f is not None and f.kind == "wrong-fab":
            outs[f.fab] = outs[(f.fab + 1) % len(outs)]
        if probe:
            m.d.comb += self.probe.eq(Cat(*probes))
        domain = m.d.sync if arch.hardware.pipeline == "layer" else m.d.comb
        domain += self.y.eq(Cat(*outs))
        return m


class Core(wiring.Component):
    """The VPLD: ``x`` (inputs) -> layers -> ``y`` (outputs), configured by ``cbs``
    (the live CBS, packed) or frozen to one configuration ``[n_fabs][muxes+1]``."""

    def __init__(self, arch: Architecture, frozen: Sequence[Sequence[int]] | None = None, *,
                 fault: Fault | None = None, probe: bool = False):
        self.arch = arch
        self.frozen = None if frozen is None else [list(map(int, row)) for row in frozen]
        self.fault = None if fault is None else fault.check(arch)
        w = arch.hardware.word_bits
        sig = {"x": In(arch.inputs * w), "y": Out(arch.outputs * w)}
        if frozen is None:
            sig["cbs"] = In(arch.cbs_bits)
        if probe:  # per FAB in flat order: mux outputs, then the FE output (before the layer register)
            sig["probe"] = Out(arch.n_fabs * (arch.muxes + 1) * w)
        super().__init__(sig)

    def elaborate(self, platform):
        m = Module()
        arch = self.arch
        src: Value = self.x
        offset = 0
        probe = "probe" in self.signature.members
        cbs: Value = self.cbs if self.frozen is None else None
        if self.fault is not None and self.fault.kind == "cbs-stuck0":
            b = self.fault.bit
            cbs = Cat(self.cbs[:b], Const(0, 1), self.cbs[b + 1 :])
        probes = []
        for l, n in enumerate(arch.layers):
            rows = None
            if self.frozen is not None:
                rows = self.frozen[arch.layer_start[l] : arch.layer_start[l + 1]]
            layer = Layer(arch, l, rows, fault=self.fault, probe=probe)
            m.submodules[f"layer{l + 1}"] = layer
            m.d.comb += layer.src.eq(src)
            if self.frozen is None:
                bits = n * arch.fab_bits[l]
                m.d.comb += layer.cfg.eq(cbs[offset : offset + bits])
                offset += bits
            if probe:
                probes.append(layer.probe)
            src = layer.y
        m.d.comb += self.y.eq(src)
        if probe:
            m.d.comb += self.probe.eq(Cat(*probes))
        return m


__all__ = ["FAB", "Layer", "Core"]
