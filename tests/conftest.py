"""Shared test helpers.

The tests import the *installed* package (pytest runs with --import-mode=importlib
and the repository root is not on sys.path), which is how a user runs it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# Deterministic property tests: the same examples on every run and machine.
settings.register_profile(
    "default", derandomize=True, deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("thorough", deadline=None, max_examples=1000, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

REPO = Path(__file__).resolve().parent.parent

# ehw-sim without an explicit model runs on the multi-bus Verilator model, so
# every test that co-simulates an architecture shares one C++ build of it
# (the per-bus builds are still made where a test asks for them).
os.environ.setdefault("VPLD_HW_EHW_MODEL", "all")


@pytest.fixture
def cli(capsys):
    """Run ``vpld-hw ARGS`` in-process; returns (exit status, stdout, stderr)."""
    from vpld_hw.cli import main

    def run(*args: str):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse errors
            code = exc.code
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def script():
    """Run the installed ``vpld-hw`` console script in a subprocess."""

    def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        exe = Path(sys.executable).parent / "vpld-hw"
        return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600)

    return run


@pytest.fixture
def repo() -> Path:
    return REPO
