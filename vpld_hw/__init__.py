"""vpld-hw: Virtual Programmable Logic Devices in software and as evolvable hardware.

Glossary (thesis vocabulary):

* **VPLD** -- Virtual Programmable Logic Device: layers of FABs, feed-forward.
* **FAB** -- function array block: ``muxes`` multiplexers feeding one FE.
* **FE** -- function element: a lookup table of functions, one selected per FAB.
* **layer** -- a column of FABs reading the previous layer (or the inputs).
* **CBS** -- configuration bitstream: every FAB's mux selections and FE index.
* **D-VPLD / F-VPLD** -- digital (bits, logic functions) / float (arithmetic).
* **EHW** -- evolvable hardware: the same VPLD generated as HDL for an FPGA.
* **unit** -- one VPLD controlling one actuator (a leg joint, a wheel).
"""

from importlib.metadata import PackageNotFoundError, version

from .arch import Architecture, load, resolve, shipped
from .cbs import CBS, random_population
from .errors import VpldError
from .evaluator import Evaluator
from .fe import FETable, builtin_tables, get_table

try:
    __version__ = version("vpld-hw")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "Architecture",
    "CBS",
    "Evaluator",
    "FETable",
    "VpldError",
    "builtin_tables",
    "get_table",
    "load",
    "random_population",
    "resolve",
    "shipped",
    "__version__",
]
