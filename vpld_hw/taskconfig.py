"""Reading a task's TOML config: one place for the file errors and the typed lookups.

Every task (hexapod, nav2wd, charrec, melanoma) keeps its constants in a
``task.toml``; bad files and bad values raise :class:`VpldError` naming the
file and the dotted field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .errors import VpldError


def read_toml(path: str | Path) -> tuple[dict, str]:
    """The parsed TOML and its path as text (the ``source`` of later errors)."""
    p = Path(path)
    src = str(p)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8")), src
    except FileNotFoundError:
        raise VpldError("no such file", source=src) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise VpldError(f"cannot read task config: {err}", source=src) from None


def get(d: dict, key: str, kind: type | tuple, src: str, prefix: str) -> Any:
    """``d[key]``, required to be of ``kind`` (bools are never numbers)."""
    if key not in d:
        raise VpldError("missing key", source=src, field=f"{prefix}{key}")
    v = d[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(v, bool) or not isinstance(v, kinds):
        raise VpldError(source=src, field=f"{prefix}{key}", value=v, expected=f"a {kinds[0].__name__}")
    return v
