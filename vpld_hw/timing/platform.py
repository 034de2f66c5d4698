"""Platform files: the figures of the timing model, each with its source or assumption.

A platform file is a TOML file in ``platforms/`` (installed as
``vpld_hw.platforms``) with a ``[timing]`` table. Every figure is an inline
table ``{ value = x, source = "..." }`` or ``{ value = x, assumption = "..." }``
so a reader can see where each number comes from. Kinds:

* ``host`` -- runs the GA and the task simulation (PC, Raspberry Pi):
  ``[timing.speed]``, ``[timing.power] watts``;
* ``board`` -- holds the EHW (DE10-Nano, DE0-Nano): also ``[timing.bus]``
  ``fabric_mhz``, ``bridge_ns``; a board whose CPU runs the GA (the DE10's HPS)
  has a speed too;
* ``link`` -- a serial link: ``[timing.link] baud``, ``bits_per_byte``,
  ``command_bytes``, ``turnaround_us``;
* ``measured`` -- this machine: only its assumed speed relative to the PC.

Speeds are single-thread compute speeds relative to the thesis's PC (= 1). A
speed is a figure, or derived from another platform's by the ratio of
clock x DMIPS/MHz (``by = "dmips"``, ``relative_to = NAME``).

Bad files (a figure missing, not a number, negative, without a source; an
unknown kind; a speed relative to an unknown platform) raise
:class:`~vpld_hw.errors.VpldError` naming the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import VpldError

__all__ = ["KINDS", "Figure", "Platform", "load_platforms"]

KINDS = ("host", "board", "link", "measured")
# figures each kind must have: table -> names
REQUIRED = {
    "host": {"power": ("watts",)},
    "board": {"power": ("watts",), "bus": ("fabric_mhz", "bridge_ns")},
    "link": {"link": ("baud", "bits_per_byte", "command_bytes", "turnaround_us")},
    "measured": {"power": ("watts",)},
}


@dataclass(frozen=True)
class Figure:
    """One number and where it comes from (``basis``: "source" or "assumption")."""

    value: float
    basis: str
    note: str

    def as_dict(self) -> dict:
        return {"value": self.value, self.basis: self.note}


@dataclass
class Platform:
    name: str
    kind: str
    description: str
    source: str
    figures: dict[str, Figure] = field(default_factory=dict)  # "table.name" -> Figure
    speed: Figure | None = None
    cpu_name: str = ""

    def get(self, key: str) -> float:
        try:
            return self.figures[key].value
        except KeyError:
            raise VpldError("figure missing", source=self.source, field=f"timing.{key}", expected="a figure") from None

    def has(self, key: str) -> bool:
        return key in self.figures

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "description": self.description, "cpu": self.cpu_name,
                "speed": self.speed.as_dict() if self.speed else None,
                "figures": {k: f.as_dict() for k, f in sorted(self.figures.items())}}


def _figure(raw: Any, src: str, where: str) -> Figure:
    if not isinstance(raw, dict) or "value" not in raw:
        raise VpldError(source=src, field=where, value=raw, expected="{ value = number, source = \"...\" }")
    v = raw["value"]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise VpldError(source=src, field=f"{where}.value", value=v, expected="a finite number")
    if v < 0:
        raise VpldError("negative figure", source=src, field=f"{where}.value", value=v, expected=">= 0")
    basis = [k for k in ("source", "assumption") if isinstance(raw.get(k), str) and raw[k].strip()]
    if len(basis) != 1:
        raise VpldError("every figure needs exactly one of source / assumption", source=src, field=where,
                        value=sorted(k for k in raw if k != "value"), expected="source = \"...\" or assumption = \"...\"")
    return Figure(float(v), basis[0], raw[basis[0]])


def _parse(data: dict, src: str) -> tuple[Platform, dict | None]:
    t = data.get("timing")
    if not isinstance(t, dict):
        raise VpldError("no [timing] table", source=src, field="timing", expected="a [timing] table")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise VpldError(source=src, field="name", value=name, expected="a platform name")
    kind = t.get("kind")
    if kind not in KINDS:
        raise VpldError(source=src, field="timing.kind", value=kind, expected=" | ".join(KINDS))
    p = Platform(name, kind, str(t.get("description", data.get("description", ""))), src,
                 cpu_name=str((t.get("cpu") or {}).get("name", "")))
    for table, body in t.items():
        if table in ("kind", "description", "speed") or not isinstance(body, dict):
            continue
        for key, raw in body.items():
            if key == "name":
                continue
            p.figures[f"{table}.{key}"] = _figure(raw, src, f"timing.{table}.{key}")
    for table, names in REQUIRED[kind].items():
        for key in names:
            if f"{table}.{key}" not in p.figures:
                raise VpldError("figure missing", source=src, field=f"timing.{table}.{key}",
                                expected=f"a figure for a {kind} platform")
    derived = None
    sp = t.get("speed")
    if kind in ("host", "measured") and sp is None:
        raise VpldError("figure missing", source=src, field="timing.speed", expected=f"a speed for a {kind} platform")
    if isinstance(sp, dict) and "by" in sp:
        if sp["by"] != "dmips" or not isinstance(sp.get("relative_to"), str):
            raise VpldError(source=src, field="timing.speed", value=sp,
                            expected='{ relative_to = "<platform>", by = "dmips", assumption = "..." }')
        derived = sp
    elif sp is not None:
        p.speed = _figure(sp, src, "timing.speed")
    return p, derived


def _dmips(p: Platform) -> float:
    return p.get("cpu.clock_mhz") * p.get("cpu.dmips_per_mhz")


def load_platforms(directory: str | Path | None = None) -> dict[str, Platform]:
    """Every platform file with a ``[timing]`` table: the shipped ones, or those in ``directory``."""
    if directory is None:
        files = [(f.name, f.read_text(encoding="utf-8"), f"platforms/{f.name}")
                 for f in resources.files("vpld_hw.platforms").iterdir() if f.name.endswith(".toml")]
    else:
        d = Path(directory)
        if not d.is_dir():
            raise VpldError("not a directory", field="--platforms", value=str(directory), expected="a directory of platform TOML files")
        files = [(f.name, f.read_text(encoding="utf-8"), str(f)) for f in sorted(d.glob("*.toml"))]
    out: dict[str, Platform] = {}
    pending: dict[str, dict] = {}
    for _, text, src in sorted(files):
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise VpldError(f"not valid TOML: {err}", source=src) from None
        if "timing" not in data:
            continue  # a board file for other purposes only
        p, derived = _parse(data, src)
        if p.name in out:
            raise VpldError("two platform files with this name", source=src, field="name", value=p.name)
        out[p.name] = p
        if derived is not None:
            pending[p.name] = derived
    for name, sp in pending.items():
        p, ref = out[name], out.get(sp["relative_to"])
        if ref is None or ref.speed is None:
            raise VpldError(source=p.source, field="timing.speed.relative_to", value=sp["relative_to"],
                            expected=f"a platform with a speed figure ({', '.join(k for k, v in out.items() if v.speed)})")
        note = sp.get("assumption") or sp.get("source")
        if not isinstance(note, str) or not note.strip():
            raise VpldError("every figure needs exactly one of source / assumption", source=p.source, field="timing.speed")
        value = ref.speed.value * _dmips(p) / _dmips(ref)
        p.speed = Figure(value, "assumption" if "assumption" in sp else "source",
                         f"{note} [{ref.name} {ref.speed.value:.4g} x {_dmips(p):.0f} / {_dmips(ref):.0f} DMIPS]")
    return out
