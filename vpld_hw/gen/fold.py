"""The folded (time-multiplexed) core: ``[hardware] fold = N`` physical FABs evaluate
every FAB of the VPLD, N per clock, layer after layer.

Same ports and contract as :class:`vpld_hw.gen.core.Core` plus ``start``: a
``start`` pulse in clock c (the register file's IN write or commit, whose new
inputs / live CBS appear in clock c + 1) runs one *sequence*; from clock
c + 1 + LATENCY the outputs answer the inputs and CBS of clock c + 1 and hold
until the next ``start``. LATENCY is :meth:`vpld_hw.arch.Hardware.latency`, so the
register file's read hold, the LATENCY register, the driver's waits and the
timing model need nothing else. A ``start`` during a sequence restarts it.

The sequence is a static schedule (:func:`schedule`): clock 0 fetches the first step's
configuration (each physical FAB's fields are registered, selected one clock ahead), then layer ``l`` takes
``ceil(FABs / N)`` clocks, physical FAB ``p`` computing the layer's FAB
``g * N + p`` in its clock ``g``; with ``fe_stages = S`` the FE's pipeline then
drains S clocks before the next layer reads (the FE code travels down the FE's
pipeline with its operands). Every FAB's output lands in a register (the
*store*), which the next layer's multiplexers read; the last layer's registers
are the outputs. Each clock, the physical FABs' configuration for the next clock is
registered out of a *configuration queue* (below). Their signal vector is every
layer's inputs at once (the core's inputs, then each store but the last), so no
step-decoded selection lies between the store and the multiplexers
(charrec-f-52-78: 3,328 multiplexer inputs): each mux field is registered as the
position of the layer's signal in that vector, and an out-of-range code as the
position past its end, which reads 0 exactly as in the unfolded core (vpld_hw.cbs).

The configuration queue: word j holds the fields of the FABs layer-step j computes
(a slot per physical FAB, nearly the live CBS's own order). Clock 0 of a sequence,
the first clock the live CBS of a commit is there, sends word 0 to the physical
FABs and loads words 1.. into the queue; each later fetch takes the queue's head and
shifts it by one word. So a fetch reads one word instead of selecting each physical
FAB's fields out of the whole live CBS (a funnel of 3,770 bits into 4 x 33 on
charrec-f-52-78): 5,300 fewer LUTs there, though not what kept it from routing (the
register file's CBS read-back was; vpld_hw.gen.regfile mirrors it). The live CBS
itself stays the register file's flip-flops: double buffering, the one-clock commit
and the read hold are unchanged (a block-RAM copy would need filling after each
commit, which the one-clock commit does not allow).
"""

from __future__ import annotations

from dataclasses import dataclass

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..arch import Architecture
from .core import FAB
from .faults import Fault

__all__ = ["FoldedCore", "Step", "schedule", "signals"]

QUEUE_FANOUT = 256  # with replicate: configuration-queue bits each copy of the start steers


@dataclass(frozen=True)
class Step:
    """What clock ``k`` of a sequence does: the physical FABs take layer ``layer``'s FABs
    ``fabs`` (one per physical FAB, ``None`` idle); ``writes``: the store entries
    ``(layer, fab, physical FAB)`` that take an FE result at the end of the clock."""

    layer: int | None
    fabs: tuple[int | None, ...]
    writes: tuple[tuple[int, int, int], ...]


def schedule(arch: Architecture) -> tuple[Step, ...]:
    """The folded core's sequence, one :class:`Step` per clock (LATENCY clocks)."""
    hw = arch.hardware
    n, s = hw.fold, hw.fe_stages
    issues: list[tuple[int, tuple[int | None, ...]] | None] = [None]  # clock 0 fetches step 1's configuration
    for l, (fabs, steps) in enumerate(zip(arch.layers, hw.steps(arch.layers))):
        for g in range(steps):
            issues.append((l, tuple(g * n + p if g * n + p < fabs else None for p in range(n))))
        issues.extend([None] * s)  # the FE pipeline drains before the next layer reads
    assert len(issues) == arch.latency
    out = []
    for k, issue in enumerate(issues):
        done = issues[k - s] if k >= s else None
        writes = () if done is None else tuple((done[0], i, p) for p, i in enumerate(done[1]) if i is not None)
        out.append(Step(None if issue is None else issue[0], () if issue is None else issue[1], writes))
    return tuple(out)


def signals(arch: Architecture) -> tuple[list[int], int, int]:
    """Where each layer's signals start in the physical FABs' signal vector, its length (the position
    that reads 0) and the physical mux field's width."""
    starts = [sum(arch.layer_inputs[:l]) for l in range(arch.n_layers)]
    total = sum(arch.layer_inputs)
    return starts, total, total.bit_length()


def _width(v: Value, n: int) -> Value:
    """``v`` as exactly ``n`` bits (a slice past a value's end is only as wide as the value)."""
    v = Value.cast(v)
    return v[:n] if len(v) >= n else Cat(v, Const(0, n - len(v)))


class FoldedCore(wiring.Component):
    """``x``, ``cbs`` (live, packed), ``start`` -> ``y`` over LATENCY clocks (see the module)."""

    def __init__(self, arch: Architecture, *, fault: Fault | None = None, probe: bool = False):
        assert arch.hardware.fold, "a folded core needs [hardware] fold"
        self.arch = arch
        self.fault = None if fault is None else fault.check(arch)
        w = arch.hardware.word_bits
        sig = {"x": In(arch.inputs * w), "cbs": In(arch.cbs_bits), "start": In(1), "y": Out(arch.outputs * w)}
        if probe:  # per FAB in flat order: mux outputs then FE output, as Core's (held from the FAB's clock)
            sig["probe"] = Out(arch.n_fabs * (arch.muxes + 1) * w)
        super().__init__(sig)

    def _slot(self, cbs: Value, l: int, i: int | None) -> Value:
        """FAB ``i`` of layer ``l``'s fields as one physical FAB's slot of a configuration word: each mux
        field as its raw code widened to the widest layer's, then the FE code (an idle slot: zeros). The
        two mutants that rewrite one FAB's fields do it here, where the FAB is known."""
        arch, f = self.arch, self.fault
        k, mb, top = arch.muxes, arch.mux_bits[l], max(arch.mux_bits)
        if i is None:
            return Const(0, k * top + arch.fe_bits)
        base = int(arch.field_offsets[arch.layer_start[l] + i][0])
        parts = []
        for j in range(k):
            sel = cbs[base + j * mb : base + (j + 1) * mb]
            if f is not None and f.kind == "mux-off-by-one" and (f.layer, f.fab, f.mux) == (l, i, j):
                sel = (sel + 1)[:mb]
            parts.append(_width(sel, top))
        fe = cbs[base + k * mb : base + k * mb + arch.fe_bits]
        if f is not None and f.kind == "fe-swap" and (f.layer, f.fab) == (l, i):
            fe = Mux(fe == f.a, f.b, Mux(fe == f.b, f.a, fe))[: arch.fe_bits]
        return Cat(*parts, fe)

    def _cfg(self, slot: Value, lay: Value) -> Value:
        """A slot's fields as a physical FAB takes them in layer ``lay``: each mux field as the position of
        the signal it selects in the signal vector (an out-of-range code: the position that reads 0)."""
        arch = self.arch
        k, top = arch.muxes, max(arch.mux_bits)
        starts, total, wide = signals(self.arch)
        start = Array(Const(v, wide) for v in starts)[lay]
        q = Array(Const(v, top + 1) for v in arch.layer_inputs)[lay]
        parts = []
        for j in range(k):
            sel = slot[j * top : (j + 1) * top]
            parts.append(_width(Mux(sel < q, sel + start, total), wide))
        return Cat(*parts, slot[k * top :])

    def _fetch_decode(self, m: Module, step: Signal, steps, fetches: bool = True) -> tuple[Signal, Signal | None]:
        """From the step counter: the layer of the step the physical FABs' fields are fetched for, and
        (``fetches``) whether this clock fetches (the next step computes)."""
        lay = Signal(range(max(2, self.arch.n_layers)), name="cfg_layer")
        fetch = Signal(name="cfg_fetch") if fetches else None
        with m.Switch(step):
            for k in range(len(steps) - 1):
                nxt = steps[k + 1]
                if nxt.layer is not None:
                    with m.Case(k):
                        m.d.comb += [lay.eq(nxt.layer), *([fetch.eq(1)] if fetches else [])]
        return lay, fetch

    def _queue_every_clock(self, m: Module, steps, word_of, cfgs, dups, lay: Value, sel_w: int) -> None:
        """``[hardware] replicate``'s configuration queue: a word for every clock of the sequence (zeros for
        the clocks the FE pipeline drains), so it shifts, and the physical FABs take its head, every clock
        with no enable: the fetch decode had fanned out to the clock enable of every queue flip-flop
        (charrec-f-52-78: 4,785 of them, the net router2 found most congested). Clock 0's load of the
        queue out of the live CBS is chosen by copies of the start, each registered (it is clock 0 one clock
        after a start) and steering at most QUEUE_FANOUT of the queue's bits."""
        n = len(cfgs)
        words = [word_of(st) if st.layer is not None else None for st in steps[1:]]  # fetched in clocks 0..
        width = len(next(w for w in words if w is not None))
        words = [Const(0, width) if w is None else w for w in words]
        ring = [Signal(width, name=f"cfg_ring{j + 1}", reset_less=True) for j in range(len(words) - 1)]
        per = max(1, QUEUE_FANOUT // width)  # queue words per copy of the start
        firsts = [Signal(name=f"cfg_first{g}", attrs={"preserve": 1}) for g in range(max(1, -(-len(ring) // per)))]
        m.d.sync += [f.eq(self.start) for f in firsts]
        head = Signal(width, name="cfg_head")
        m.d.comb += head.eq(Mux(firsts[0], words[0], ring[0]) if ring else words[0])
        slot_w = width // n
        for p, c in enumerate(cfgs):
            v = Signal(len(c), name=f"fab{p}_cfg_next")  # one value for every copy
            m.d.comb += v.eq(self._cfg(head[p * slot_w : (p + 1) * slot_w], lay))
            m.d.sync += [c.eq(v), *(d.eq(v[:sel_w]) for d in dups[p])]
        nxt = ring[1:] + [Const(0, width)]
        for j, r in enumerate(ring):
            m.d.sync += r.eq(Mux(firsts[j // per], words[j + 1], nxt[j]))

    def elaborate(self, platform):
        m = Module()
        arch, hw = self.arch, self.arch.hardware
        w, n = hw.word_bits, hw.fold
        steps = schedule(arch)
        lat = len(steps)
        probe = "probe" in self.signature.members
        cbs: Value = self.cbs
        if self.fault is not None and self.fault.kind == "cbs-stuck0":
            b = self.fault.bit
            cbs = Cat(self.cbs[:b], Const(0, 1), self.cbs[b + 1 :])

        # the step counter: LATENCY = idle; a start begins clock 0 of a sequence next clock
        step = Signal(range(lat + 1), init=lat, name="step")
        with m.If(self.start):
            m.d.sync += step.eq(0)
        with m.Elif(step != lat):
            m.d.sync += step.eq(step + 1)
        # [hardware] replicate: the steps as a token shifted along a chain (bit k high in clock k of a
        # sequence), so each store entry's write enable is a flip-flop of its own, not a decode of the
        # counter fanned out to every entry. Only
        # bit 0 takes the start: clearing the chain on a restart would put the start on every bit's reset
        # (42.6 MHz on charrec-f-52-78). An earlier sequence's token runs on ahead of the new one and writes
        # entries it passes, but each entry is written again by the new token, later, and read only after
        # that (a layer reads the store after the layer before it is written), so the results are the new
        # sequence's alone.
        token = None
        if hw.replicate:
            token = Signal(lat, name="step_token")
            m.d.sync += token.eq(Cat(self.start, token[:-1]))

        # (with replicate the layers but the last have no reset: a sequence writes each entry before a later
        # layer reads it, and the reset put a LUT before the clock enable of every entry's flip-flops)
        store = [[Signal(w, name=f"l{l + 1}_f{i}", reset_less=bool(hw.replicate) and l < arch.n_layers - 1)
                  for i in range(fabs)] for l, fabs in enumerate(arch.layers)]

        def passed_on(l: int) -> list[Value]:
            """What layer ``l`` passes on (the wrong-fab fault rewires one entry)."""
            out: list[Value] = list(store[l])
            f = self.fault
            if f is not None and f.kind == "wrong-fab" and f.layer == l:
                out[f.fab] = store[l][(f.fab + 1) % len(out)]
            return out

        # every layer's signals in one vector: the core's inputs, then each store but the last
        vector = Cat(self.x, *(Cat(*passed_on(l)) for l in range(arch.n_layers - 1)))
        _, total, wide = signals(self.arch)
        fabs = []
        copies = max(1, hw.replicate)
        for p in range(n):
            fab = FAB(arch, None, probe=probe, signals=total, mux_bits=wide, copies=copies)
            m.submodules[f"fab{p}"] = fab
            m.d.comb += fab.src.eq(vector)
            fabs.append(fab)
        # Each physical FAB's fields for the next clock into a register, out of a configuration queue (the
        # cfg_ring* registers): word j holds layer-step j's slots (the live CBS's fields of the FABs it
        # computes, nearly in CBS order). In clock 0 of a sequence (the live CBS of a commit is there) word 0
        # goes to the FABs and words 1.. into the queue; each later fetch takes its head and shifts it. So
        # each fetch reads one word, never a selection out of the whole CBS (charrec-f-52-78: 3,770 bits
        # into 4 x 33, 5,300 LUTs).
        # (no reset: a sequence loads them before it reads them, and ~4,000 fewer flip-flops on the reset net)
        sel_w = arch.muxes * wide
        extra = (copies - 1) * sel_w
        # With replicate, the select fields' copies (fab*_sel*) each steer a share of the signals' bits:
        # marked preserve, Quartus's name for "do not merge this register"; the place-and-route flow
        # (vpld_hw.gen.pnr) keeps them from Yosys's merging of equal flip-flops.
        keep = {"preserve": 1} if copies > 1 else {}
        cfgs = [Signal(len(f.cfg) - extra, name=f"fab{p}_cfg", reset_less=True, attrs=keep)
                for p, f in enumerate(fabs)]
        dups = [[Signal(sel_w, name=f"fab{p}_sel{c}", reset_less=True, attrs=keep) for c in range(1, copies)]
                for p in range(n)]
        for f, c, d in zip(fabs, cfgs, dups):
            m.d.comb += f.cfg.eq(Cat(c[:sel_w], *d, c[sel_w:]))

        def word_of(st: Step) -> Value:
            return Cat(*(self._slot(cbs, st.layer, i) for i in st.fabs + (None,) * (n - len(st.fabs))))

        if hw.replicate:
            lay, _ = self._fetch_decode(m, step, steps, fetches=False)  # the queue shifts every clock
            self._queue_every_clock(m, steps, word_of, cfgs, dups, lay, sel_w)
        else:
            word = [word_of(st) for st in steps if st.layer is not None]
            ring = [Signal(len(word[0]), name=f"cfg_ring{j + 1}", reset_less=True) for j in range(len(word) - 1)]
            first = step == 0
            head = Signal(len(word[0]), name="cfg_head")
            m.d.comb += head.eq(Mux(first, word[0], ring[0]) if ring else word[0])
            lay, fetch = self._fetch_decode(m, step, steps)
            slot_w = len(head) // n
            with m.If(fetch):
                for p, c in enumerate(cfgs):
                    m.d.sync += c.eq(self._cfg(head[p * slot_w : (p + 1) * slot_w], lay))
                with m.If(first):
                    m.d.sync += [r.eq(word[j + 1]) for j, r in enumerate(ring)]
                with m.Else():
                    m.d.sync += [a.eq(b) for a, b in zip(ring, ring[1:])]
        # the FE results into the store, FE-stages clocks after their FAB's clock
        if token is not None:
            for k, st in enumerate(steps):
                if st.writes:
                    with m.If(token[k]):
                        m.d.sync += [store[l][i].eq(fabs[p].y) for l, i, p in st.writes]
        else:
            with m.Switch(step):
                for k, st in enumerate(steps):
                    if st.writes:
                        with m.Case(k):
                            for l, i, p in st.writes:
                                m.d.sync += store[l][i].eq(fabs[p].y)
        m.d.comb += self.y.eq(Cat(*passed_on(arch.n_layers - 1)))

        if probe:
            # each FAB's mux outputs held from its clock, its FE output the store entry
            k1 = arch.muxes + 1
            mux_regs = [[Signal(arch.muxes * w, name=f"probe_l{l + 1}_f{i}") for i in range(f)]
                        for l, f in enumerate(arch.layers)]
            with m.Switch(step):
                for k, st in enumerate(steps):
                    if st.layer is None:
                        continue
                    with m.Case(k):
                        for p, i in enumerate(st.fabs):
                            if i is not None:
                                m.d.sync += mux_regs[st.layer][i].eq(fabs[p].probe[: arch.muxes * w])
            flat = []
            for l, f in enumerate(arch.layers):
                for i in range(f):
                    flat += [mux_regs[l][i], store[l][i]]
            assert len(Cat(*flat)) == arch.n_fabs * k1 * w
            m.d.comb += self.probe.eq(Cat(*flat))
        return m
