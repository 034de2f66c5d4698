"""The ehw-sim Evaluator backend (being built under issue 4)."""

from __future__ import annotations


class EhwSimEvaluator:
    backend = "ehw-sim"

    def __init__(self, arch, *, bus: str = "axi", **options) -> None:
        raise NotImplementedError("the ehw-sim backend is being built (issue 4)")

    def close(self) -> None:
        pass
