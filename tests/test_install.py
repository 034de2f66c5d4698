"""A non-editable ``pip install .`` gives a working package and command.

CI installs the clean clone with ``pip install ".[test]"`` (non-editable) before
running these tests, so they check the installed files, not the source tree.
"""

import json
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import vpld_hw


def _installed_files():
    dist = metadata.distribution("vpld-hw")
    return dist, [str(f) for f in dist.files or []]


def _editable(dist) -> bool:
    text = dist.read_text("direct_url.json")
    return bool(text and json.loads(text).get("dir_info", {}).get("editable"))


def test_no_generic_top_level_names_in_site_packages():
    dist, files = _installed_files()
    tops = {f.split("/")[0] for f in files if not f.startswith("..")}
    assert "tasks" not in tops and "platforms" not in tops
    if not _editable(dist):
        assert "vpld_hw/tasks/hexapod/arch/hexapod-5-5.toml" in files
        assert "vpld_hw/data/fe_tables.toml" in files
        assert "vpld_hw/tasks/charrec/font.toml" in files  # the 7x5 letters A-Z (data, not code)
        assert "vpld_hw/platforms/__init__.py" in files
        assert "vpld_hw/cosim/harness.cpp" in files  # the bulk co-simulation harness is built on the user's machine
        assert "vpld_hw/cosim/bfm.cpp" in files  # so is the fast path's bus-functional model


def test_package_is_imported_from_the_installation(repo):
    dist, _ = _installed_files()
    here = Path(vpld_hw.__file__).resolve()
    if _editable(dist):
        return  # a developer's editable install points at the source tree by design
    assert repo.resolve() not in here.parents, f"tests imported the source tree ({here}), not the installed package"
    from vpld_hw.registry import arch_dirs

    assert all(d.resolve().parents[2] == here.parent for d in arch_dirs())  # vpld_hw/tasks/<task>/arch


def test_console_script_runs_outside_the_repository(script, tmp_path):
    r = script("arch", "show", "hexapod-5-5", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["cbs_bits"] == 190
    r = script("--version", cwd=tmp_path)
    assert r.returncode == 0 and vpld_hw.__version__ in r.stdout


def test_python_dash_m(tmp_path):
    import subprocess

    r = subprocess.run(
        [sys.executable, "-m", "vpld_hw", "arch", "show", "example-8-5", "--json"], capture_output=True, text=True, cwd=tmp_path
    )
    assert r.returncode == 0 and json.loads(r.stdout)["cbs_bits"] == 253


def test_pyproject_lists_every_package_folder(repo):
    """The package list is written by hand (because of package-dir); it must not miss a folder."""
    config = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    mapping = config["package-dir"]
    found = set()
    for top, folder in mapping.items():
        root = repo / folder
        for d in [root, *[p for p in root.rglob("*") if p.is_dir()]]:
            if d.name == "__pycache__" or any(part.startswith(".") for part in d.relative_to(repo).parts):
                continue
            if (d / "__init__.py").exists() or any(d.glob("*.toml")):
                found.add(".".join([top, *d.relative_to(root).parts]))
    assert found == listed
