"""The software VPLD: fast numba evaluators and the thesis-style reference.

``vpld_hw.soft.compile(arch)`` returns an Evaluator; ``ReferenceVPLD`` is the
plain-Python oracle and benchmark baseline.
"""

from .bits import pack_samples, unpack_samples, words_for
from .reference import ReferenceVPLD
from .vpld import SoftVPLD, compile, fab_sources

__all__ = ["SoftVPLD", "ReferenceVPLD", "compile", "fab_sources", "pack_samples", "unpack_samples", "words_for"]
