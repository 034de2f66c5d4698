"""The VPLD as the thesis wrote it: plain Python, one FAB at a time.

This follows the pseudo-code of thesis Fig. 3-4 to 3-7 (feedForwardVPLD ->
feedForwardLayer -> feedForwardFAB -> multiplexer / functionElement) and is
kept for two jobs: the *oracle* the fast evaluators are tested against, and the
*baseline* the benchmark measures them against. It shares nothing with the fast
path but the parsed FE expressions: its FE functions are ordinary Python
functions (the thesis's ``switch`` over ``case`` statements), its signals are
Python lists.

One correction to the printed pseudo-code: Fig. 3-5 assigns ``input_data =
output_data`` inside the loop over FABs, which would feed each FAB the output
of the one before. Eq. 3.3 says every FAB of a layer reads the layer's input
vector, and that is what is implemented.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ..arch import Architecture
from ..cbs import check_configs
from ..evaluator import check_inputs
from ..fe import VARIABLES, FETable, python_exp, render

__all__ = ["ReferenceVPLD", "fe_functions", "feed_forward_vpld"]


def fe_functions(table: FETable, dtype: Any = None) -> list[Callable[..., Any]]:
    """The table's functions as Python callables of ``arity`` arguments.

    Digital: arguments and result are the ints 0 and 1. Float: arguments and
    result are ``dtype`` scalars (Python float for float64, numpy.float32 for
    float32), so every operation rounds as the fast evaluator's does.
    """
    args = ", ".join(VARIABLES[: table.arity])
    funcs = []
    if table.datatype == "digital":
        for expr in table.exprs:
            body = render(expr, lambda i: VARIABLES[i], not_=lambda x: f"(1 ^ {x})", const=lambda c: str(int(c)))
            funcs.append(eval(f"lambda {args}: {body}", {}))  # noqa: S307 - rendered from a parsed tree
        return funcs
    F = float if dtype in (None, np.float64, float) else np.float32
    namespace = {"_T": F, "_F64": float, "_exp": python_exp}
    for lam, expr in enumerate(table.exprs):
        body = render(expr, lambda i: VARIABLES[i], const=lambda c: f"_T({float(c)!r})")
        src = f"def fe_{lam}({args}):\n    v = {body}\n    return {table.output_function.template}\n"
        exec(src, namespace)  # noqa: S102 - rendered from a parsed tree
        funcs.append(namespace[f"fe_{lam}"])
    return funcs


def multiplexer(input_data: Sequence[Any], mux_cbs: Sequence[int], zero: Any) -> list[Any]:
    """Each selection picks one signal; a selection past the last signal reads 0."""
    n = len(input_data)
    return [input_data[s] if s < n else zero for s in mux_cbs]


def function_element(selected: Sequence[Any], fe_cbs: int, functions: Sequence[Callable], zero: Any) -> Any:
    """Fig. 3-7's switch over the FE table; an index past the last function gives 0."""
    if fe_cbs < len(functions):
        return functions[fe_cbs](*selected)
    return zero


def feed_forward_fab(input_data, fab_cbs, functions, zero):
    """Fig. 3-6."""
    mux_cbs, fe_cbs = fab_cbs[:-1], fab_cbs[-1]
    selected_data = multiplexer(input_data, mux_cbs, zero)
    return function_element(selected_data, fe_cbs, functions, zero)


def feed_forward_layer(input_data, layer_cbs, functions, zero):
    """Fig. 3-5 (every FAB reads the layer's input; see the module docstring)."""
    return [feed_forward_fab(input_data, fab_cbs, functions, zero) for fab_cbs in layer_cbs]


def feed_forward_vpld(input_data, cbs, functions, zero):
    """Fig. 3-4: the layers in sequence, each reading the one before."""
    for layer_cbs in cbs:
        input_data = feed_forward_layer(input_data, layer_cbs, functions, zero)
    return input_data


class ReferenceVPLD:
    """The Evaluator protocol over the thesis-style implementation (slow; oracle and baseline)."""

    backend = "reference"

    def __init__(self, arch: Architecture, dtype: Any = None) -> None:
        self.arch = arch
        if arch.datatype == "digital":
            self.dtype = np.dtype(np.uint8)
            self.zero: Any = 0
            self._convert: Callable[[Any], Any] = int
        else:
            self.dtype = np.dtype(dtype or np.float64)
            if self.dtype not in (np.float32, np.float64):
                raise ValueError(f"float dtype must be float32 or float64, not {self.dtype}")
            self.zero = 0.0 if self.dtype == np.float64 else np.float32(0.0)
            self._convert = float if self.dtype == np.float64 else np.float32
        self.functions = fe_functions(arch.table, self.dtype)

    def layers_of(self, flat: np.ndarray) -> list[list[list[int]]]:
        s = self.arch.layer_start
        rows = flat.tolist()
        return [rows[s[i] : s[i + 1]] for i in range(self.arch.n_layers)]

    def evaluate(self, configs: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        cfg = check_configs(self.arch, configs, strict=False)
        if cfg.ndim == 2:
            cfg = cfg[None]
        x = check_inputs(self.arch, inputs, dtype=self.dtype if self.arch.datatype == "float" else None)
        samples = [[self._convert(v) for v in row] for row in x.tolist()]
        out = np.empty((cfg.shape[0], x.shape[0], self.arch.outputs), dtype=self.dtype)
        for p in range(cfg.shape[0]):
            cbs = self.layers_of(cfg[p])
            for n, sample in enumerate(samples):
                out[p, n] = feed_forward_vpld(sample, cbs, self.functions, self.zero)
        return out
