"""Choosing an Evaluator backend by name: the one place the GA's callers go.

* ``soft``: the numba software VPLD (float F-VPLDs in float64 or float32);
* ``soft-fixed``: a float architecture evaluated by the bit-exact model of the
  fixed-point hardware (inputs rounded to the architecture's Q format, outputs
  decoded back to floats); a digital architecture is the same as ``soft``;
* ``ehw-sim``: the generated EHW simulated by Verilator under cocotb, driven
  through its bus (``bus="axi" | "avalon" | "pio" | "uart"``); bit-identical to
  ``soft`` for digital architectures and to ``soft-fixed`` for float ones;
* ``ehw-board``: the EHW on a real board through the same driver: ``bus="uart"``
  with ``port`` (a ULX3S built by ``vpld-hw gen --platform ulx3s-85f --bus uart
  --build``, or any board with the UART bridge), or an HPS bus on the DE10-Nano
  through ``/dev/mem`` (:func:`vpld_hw.driver.evaluator.open_board_evaluator`).

Backends that hold a process or a port open (``ehw-sim``, ``ehw-board``) must be closed, so callers use
``with open_evaluator(arch, backend) as ev: ev.evaluate(configs, inputs)``.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Iterator

import numpy as np

from .arch import Architecture
from .errors import VpldError
from .evaluator import Evaluator, check_inputs
from .gen.regmap import BUSES, SERIAL_BUSES

EHW_BUSES = BUSES + SERIAL_BUSES  # what the ehw-sim backend takes: the HPS buses and the UART link

__all__ = ["BACKENDS", "BOARD_OPTIONS", "BUSES", "EHW_BACKENDS", "EHW_BUSES", "FixedFloatEvaluator", "open_evaluator", "evaluate_pairs", "reference_backend"]

BACKENDS = ("soft", "soft-fixed", "ehw-sim", "ehw-board")
EHW_BACKENDS = ("ehw-sim", "ehw-board")  # the hardware ones: a bus is part of what ran
BOARD_OPTIONS = ("port", "baud", "offset", "timeout", "serial_port")  # what ehw-board takes (the others: ehw-sim's)


class FixedFloatEvaluator:
    """A float architecture through the fixed-point model: floats in, floats out.

    Inputs are rounded to the Q format and saturated (vpld_hw.fixed.to_fixed),
    so a task sees exactly what the hardware would compute on the same floats.
    """

    backend = "soft-fixed"

    def __init__(self, arch: Architecture) -> None:
        from .fixed import FixedVPLD

        self.arch = arch
        self.fixed = FixedVPLD(arch)

    def evaluate(self, configs: Any, inputs: Any) -> np.ndarray:
        from .fixed import from_fixed, to_fixed

        x = check_inputs(self.arch, inputs)
        return from_fixed(self.fixed.evaluate(configs, to_fixed(x, self.arch.hardware)), self.arch.hardware)


def reference_backend(arch: Architecture) -> str:
    """The software backend ``ehw-sim`` is bit-identical to for ``arch``."""
    return "soft-fixed" if arch.datatype == "float" else "soft"


def _check(backend: str, bus: str) -> None:
    if backend not in BACKENDS:
        raise VpldError(field="backend", value=backend, expected=" | ".join(BACKENDS))
    if bus not in EHW_BUSES:
        raise VpldError(field="bus", value=bus, expected=" | ".join(EHW_BUSES))


@contextmanager
def open_evaluator(arch: Architecture, backend: str = "soft", *, bus: str = "axi", dtype: Any = None,
                   **options: Any) -> Iterator[Evaluator]:
    """An Evaluator for ``arch`` on ``backend``, closed when the block ends.

    ``options`` go to the ehw-sim backend (see vpld_hw.cosim.ehw) or the ehw-board one
    (:data:`BOARD_OPTIONS`, see vpld_hw.driver.evaluator.open_board_evaluator).
    """
    _check(backend, bus)
    board = {k: v for k, v in options.items() if k in BOARD_OPTIONS and v is not None}
    if backend != "ehw-board" and board:
        k = next(iter(board))
        raise VpldError(f"--{k} is an option of the ehw-board backend", field=f"--{k}", value=board[k],
                        expected="--backend ehw-board too")
    if backend == "soft":
        from .soft import compile

        yield compile(arch, dtype)
    elif backend == "soft-fixed":
        if arch.datatype == "float":
            yield FixedFloatEvaluator(arch)
        else:
            from .soft import compile

            yield compile(arch)
    elif backend == "ehw-board":
        other = sorted(k for k, v in options.items() if k not in BOARD_OPTIONS and v is not None)
        if other:
            name = "--ehw-master" if other[0] == "master" else "--" + other[0].replace("_", "-")
            raise VpldError("the real board has no co-simulation options", field=name, value=options[other[0]],
                            expected="nothing (or --backend ehw-sim)")
        from .driver.evaluator import open_board_evaluator

        ev = open_board_evaluator(arch, bus=bus, **board)
        try:
            yield ev
        finally:
            ev.close()
    else:
        from .cosim.ehw import EhwSimEvaluator

        ev = EhwSimEvaluator(arch, bus=bus, **{k: v for k, v in options.items() if k not in BOARD_OPTIONS})
        try:
            yield ev
        finally:
            ev.close()


def evaluate_pairs(ev: Evaluator, configs: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Configuration p on input vector p (closed-loop tasks): [P, n_fabs, k+1] x [P, inputs] -> [P, outputs].

    Backends that can do this directly provide ``evaluate_pairs``; otherwise
    one configuration at a time through ``evaluate``.
    """
    direct = getattr(ev, "evaluate_pairs", None)
    if direct is not None:
        return direct(configs, inputs)
    configs = np.asarray(configs)
    inputs = np.asarray(inputs)
    if configs.shape[0] != inputs.shape[0]:
        raise VpldError(field="inputs.shape", value=tuple(inputs.shape),
                        expected=f"one input vector per configuration ({configs.shape[0]})")
    return np.concatenate([ev.evaluate(configs[p : p + 1], inputs[p : p + 1])[0] for p in range(configs.shape[0])])
