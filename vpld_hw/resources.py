"""Where the shipped data lives: ``tasks/`` and ``platforms/``.

In the repository they are top-level folders; installed, they are the
packages ``vpld_hw.tasks`` and ``vpld_hw.platforms`` (``package-dir`` in
pyproject.toml), so no generic top-level name reaches site-packages. A source
checkout that was not installed falls back to the folders beside ``vpld_hw``.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from importlib import resources
from pathlib import Path

__all__ = ["task_dir", "platform_dir"]


@cache
def _data_dir(package: str, folder: str) -> Path:
    if importlib.util.find_spec(package) is not None:
        return Path(str(resources.files(package)))
    here = Path(__file__).resolve().parent.parent / folder
    if here.is_dir():
        return here
    raise FileNotFoundError(f"cannot find {package} (is vpld-hw installed?)")


def task_dir() -> Path:
    return _data_dir("vpld_hw.tasks", "tasks")


def platform_dir() -> Path:
    return _data_dir("vpld_hw.platforms", "platforms")
