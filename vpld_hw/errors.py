"""One error type for bad input, so every front end reports it the same way.

A :class:`VpldError` names where the bad value came from (a file, a CLI option,
an array), the field inside it, the value found and what was expected. The CLI
prints ``str(err)`` as one line and exits with status 2.
"""

from __future__ import annotations

import difflib
from typing import Any, Iterable

__all__ = ["VpldError", "unknown_key"]


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class VpldError(ValueError):
    """Bad input: ``source: field = value: expected ...``."""

    def __init__(
        self,
        message: str | None = None,
        *,
        source: str | None = None,
        field: str | None = None,
        value: Any = ...,
        expected: str | None = None,
    ) -> None:
        self.source = source
        self.field = field
        self.value = value
        self.expected = expected
        self.message = message
        super().__init__(self._render())

    def _render(self) -> str:
        parts = []
        head = ""
        if self.field is not None:
            head = self.field
            if self.value is not ...:
                head += f" = {_short(self.value)}"
        if head:
            parts.append(head)
        if self.message:
            parts.append(self.message)
        if self.expected:
            parts.append(f"expected {self.expected}")
        text = ": ".join(parts) if parts else "invalid input"
        return f"{self.source}: {text}" if self.source else text

    def located(self, source: str) -> "VpldError":
        """The same error with ``source`` filled in (if it was not already)."""
        if self.source is not None:
            return self
        return VpldError(
            self.message, source=source, field=self.field, value=self.value, expected=self.expected
        )


def unknown_key(key: str, allowed: Iterable[str], *, source: str | None, prefix: str = "") -> VpldError:
    allowed = sorted(allowed)
    hint = difflib.get_close_matches(key, allowed, n=1)
    msg = "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else "")
    return VpldError(
        msg, source=source, field=f"{prefix}{key}", expected="one of " + ", ".join(allowed)
    )
