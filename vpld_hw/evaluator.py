"""The Evaluator protocol every backend implements (soft, ehw-sim, ehw-board).

An evaluator takes a batch of configurations (a GA population in the flat CBS
form, ``[P, n_fabs, muxes+1]``) and a batch of input vectors ``[N, inputs]``
and returns every configuration's outputs on every vector, ``[P, N, outputs]``.
The GA and the tasks talk only to this protocol, so they never know whether
the VPLD is software or (simulated) hardware.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from .arch import Architecture
from .errors import VpldError

__all__ = ["Evaluator", "check_inputs"]


@runtime_checkable
class Evaluator(Protocol):
    arch: Architecture
    backend: str

    def evaluate(self, configs: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """configs [P, n_fabs, muxes+1], inputs [N, inputs] -> outputs [P, N, outputs]."""
        ...


def check_inputs(
    arch: Architecture,
    x: Any,
    *,
    dtype: Any = None,
    source: str | None = None,
    field: str = "inputs",
) -> np.ndarray:
    """Validate an input batch ``[N, inputs]`` for ``arch``.

    Digital: every value 0 or 1 (bool, integer or float dtype), returned as
    uint8. Float: every value finite, returned as ``dtype`` (float64 default).
    """
    a = np.asarray(x)
    if a.ndim != 2 or a.shape[1] != arch.inputs:
        raise VpldError(
            source=source,
            field=f"{field}.shape",
            value=tuple(a.shape),
            expected=f"[N, {arch.inputs}] (N input vectors of {arch.name})",
        )
    if a.dtype.kind not in "biuf":
        raise VpldError(source=source, field=f"{field}.dtype", value=str(a.dtype), expected="numbers")
    if arch.datatype == "digital":
        bad = (a != 0) & (a != 1)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise VpldError(
                "a digital VPLD takes bits",
                source=source,
                field=f"{field}[{i}][{j}]",
                value=a[i, j].item(),
                expected="0 or 1",
            )
        return np.ascontiguousarray(a, dtype=np.uint8)
    if a.dtype.kind == "f":
        bad = ~np.isfinite(a)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise VpldError(source=source, field=f"{field}[{i}][{j}]", value=a[i, j].item(), expected="a finite number")
    return np.ascontiguousarray(a, dtype=dtype or np.float64)
