"""Faults the mutation test injects into the generated core.

A checker that never fails proves nothing, so the generator can build a core
with one deliberate bug, and the test requires the equivalence checker to
report every one of them at the right place. Faults exist only for that test:
``vpld-hw gen`` never takes one.

Kinds (``layer`` and ``fab`` count from 0 inside the layer):

* ``fe-swap``: FE codes ``a`` and ``b`` of one FAB swapped (two entries of its
  function table exchanged);
* ``mux-off-by-one``: multiplexer ``mux`` of one FAB selects code + 1;
* ``cbs-stuck0``: bit ``bit`` of the live CBS held at 0;
* ``wrong-fab``: the signal a layer passes on for FAB ``fab`` comes from FAB
  ``fab + 1`` (mod the layer's width) instead: the next layer is wired to the
  wrong FAB.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..arch import Architecture
from ..errors import VpldError

KINDS = ("fe-swap", "mux-off-by-one", "cbs-stuck0", "wrong-fab")


@dataclass(frozen=True)
class Fault:
    kind: str
    layer: int = 0
    fab: int = 0
    mux: int = 0
    a: int = 0
    b: int = 1
    bit: int = 0

    def check(self, arch: Architecture) -> "Fault":
        def bad(field, value, expected):
            raise VpldError(field=f"fault.{field}", value=value, expected=expected)

        if self.kind not in KINDS:
            bad("kind", self.kind, " | ".join(KINDS))
        if self.kind == "cbs-stuck0":
            if not 0 <= self.bit < arch.cbs_bits:
                bad("bit", self.bit, f"0..{arch.cbs_bits - 1}")
            return self
        if not 0 <= self.layer < len(arch.layers):
            bad("layer", self.layer, f"0..{len(arch.layers) - 1}")
        if not 0 <= self.fab < arch.layers[self.layer]:
            bad("fab", self.fab, f"0..{arch.layers[self.layer] - 1}")
        if self.kind == "mux-off-by-one" and not 0 <= self.mux < arch.muxes:
            bad("mux", self.mux, f"0..{arch.muxes - 1}")
        if self.kind == "fe-swap" and not (0 <= self.a < arch.table.size and 0 <= self.b < arch.table.size
                                           and self.a != self.b):
            bad("a/b", (self.a, self.b), f"two different FE codes 0..{arch.table.size - 1}")
        if self.kind == "wrong-fab" and arch.layers[self.layer] < 2:
            bad("layer", self.layer, "a layer with at least two FABs")
        return self

    def at(self, layer: int, fab: int) -> bool:
        """Whether this fault sits in FAB ``fab`` of ``layer``."""
        return self.kind in ("fe-swap", "mux-off-by-one") and (self.layer, self.fab) == (layer, fab)

    def key(self) -> str:
        """Stable text for build-cache keys."""
        return ",".join(f"{k}={v}" for k, v in asdict(self).items())

    def describe(self) -> str:
        if self.kind == "cbs-stuck0":
            return f"CBS bit {self.bit} stuck at 0"
        where = f"layer {self.layer + 1}, FAB {self.fab}"
        if self.kind == "fe-swap":
            return f"{where}: FE codes {self.a} and {self.b} swapped"
        if self.kind == "mux-off-by-one":
            return f"{where}: mux {self.mux} selects code + 1"
        return f"{where}: its output replaced by FAB {(self.fab + 1)} of the same layer (mod width)"


__all__ = ["Fault", "KINDS"]
