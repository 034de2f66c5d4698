"""Numbers with SI prefixes for the reports (times from nanoseconds to minutes)."""

from __future__ import annotations


def si(v, unit: str = "", digits: int = 3) -> str:
    """``0.00272, "s"`` -> ``"2.72 ms"``; a (low, high) pair -> ``"low–high"``; None -> ``"—"``."""
    if v is None:
        return "—"
    if isinstance(v, tuple | list):
        return "–".join(si(x, unit, digits) for x in v)
    for scale, prefix in ((1.0, ""), (1e-3, "m"), (1e-6, "µ")):
        if abs(v) >= scale or v == 0:
            return f"{v / scale:.{digits}g} {prefix}{unit}".rstrip()
    return f"{v * 1e9:.{digits}g} n{unit}"
