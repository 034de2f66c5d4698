"""The import rules of DESIGN.md section 2, read from the source with ``ast``.

* the core's layers import downward only:
  base (errors, arch, fe, cbs, evaluator, ...) -> soft, evolve, fixed, ann -> gen, driver
  -> cosim -> backends -> timing, campaign -> cli;
* a task imports public names of the core, never campaign, timing, the CLI's command
  modules or another task (it may use ``vpld_hw.cli.common``, the helpers every command
  line shares, and ``vpld_hw.registry``, whose ``Task`` it declares);
* only ``vpld_hw.registry`` names ``vpld_hw.tasks`` (entry-point strings), no core module
  imports a task;
* no ``_``-name crosses a module boundary (``from m import _x`` or ``m._x``);
* no import circle (every import counts, also those inside functions).

The one upward edge: a campaign cell's contract is its command line, so the campaign
checks a cell's arguments with its task's own parser (``vpld_hw.cli.common``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# the core's layers, lowest first; modules of one layer may import each other (no circles)
LAYERS = (
    {"errors", "arch", "fe", "cbs", "evaluator", "cache", "resources", "taskconfig", "toolchain", "registry",
     "measure", "interrupt", "data", ""},
    {"soft", "evolve", "fixed", "ann", "bench"},  # the fixed-point model is built on soft's, the ANN on evolve's genomes
    {"gen", "driver"},
    {"cosim", "formal"},  # formal: the proofs (reference netlist, miters) beside the co-simulation
    {"backends"},
    {"timing", "campaign"},
    {"cli", "__main__"},
)
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
UPWARD_EDGE = ("vpld_hw.campaign", "vpld_hw.cli.common")  # a campaign cell's contract is its command line
TASK_MAY_NOT = ("vpld_hw.campaign", "vpld_hw.timing", "vpld_hw.cli")
TASK_MAY = ("vpld_hw.cli.common",)


def _module_files() -> dict[str, Path]:
    """Module name -> file, as the package installs (tasks/ and platforms/ under vpld_hw)."""
    out = {}
    for top, pkg in (("vpld_hw", "vpld_hw"), ("tasks", "vpld_hw.tasks"), ("platforms", "vpld_hw.platforms")):
        for f in sorted((ROOT / top).rglob("*.py")):
            rel = f.relative_to(ROOT / top).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = f
    return out


MODULES = _module_files()


def _is_package(mod: str) -> bool:
    return MODULES[mod].name == "__init__.py"


def _resolve(mod: str, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    base = mod.split(".")
    if not _is_package(mod):
        base = base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _imports(mod: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import of ``mod``, inside functions too."""
    tree = ast.parse(MODULES[mod].read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(mod, node.level, node.module)
            if target == "__future__":
                continue
            names = [a.name for a in node.names]
            subs = [n for n in names if f"{target}.{n}" in MODULES]
            out += [(f"{target}.{n}", [], node.lineno) for n in subs]  # `from . import cli_gen`: the module
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                out.append((target, rest, node.lineno))
    return [(t, n, line) for t, n, line in out if t.split(".")[0] == "vpld_hw"]


def _owner(target: str) -> str | None:
    """The project module an import names (a name inside a module counts as the module)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def _layer(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


def _is_task(mod: str) -> bool:
    return mod.startswith("vpld_hw.tasks.") and mod.count(".") >= 2


def _task_of(mod: str) -> str:
    return mod.split(".")[2]


EDGES = [(m, _owner(t), names, line) for m in MODULES for t, names, line in _imports(m) if _owner(t)]


def test_every_core_module_has_a_layer():
    unknown = sorted({_layer(m) for m in MODULES if not m.startswith(("vpld_hw.tasks", "vpld_hw.platforms"))}
                     - set(RANK))
    assert not unknown, f"give these packages a layer in {__file__}: {unknown}"


def test_core_layers_import_downward_only():
    bad = []
    for src, dst, _, line in EDGES:
        if src.startswith(("vpld_hw.tasks", "vpld_hw.platforms")) or dst.startswith(("vpld_hw.tasks", "vpld_hw.platforms")):
            continue
        declared = src.startswith(UPWARD_EDGE[0] + ".") and dst == UPWARD_EDGE[1]
        if RANK[_layer(dst)] > RANK[_layer(src)] and not declared:
            bad.append(f"{src}:{line} imports {dst} (layer {_layer(src)} -> {_layer(dst)})")
    assert not bad, "\n".join(bad)


def test_the_core_never_imports_a_task_and_only_the_registry_names_them():
    bad = [f"{src}:{line} imports {dst}" for src, dst, _, line in EDGES
           if dst.startswith("vpld_hw.tasks") and not src.startswith("vpld_hw.tasks")]
    for mod, f in MODULES.items():
        if mod.startswith("vpld_hw.tasks") or mod == "vpld_hw.registry":
            continue
        for i, text in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if "vpld_hw.tasks" in text or "from .tasks" in text or "from ..tasks" in text:
                bad.append(f"{mod}:{i} names the tasks package: {text.strip()}")
    assert not bad, "\n".join(bad)


def test_tasks_import_the_core_only_and_never_each_other():
    bad = []
    for src, dst, _, line in EDGES:
        if not _is_task(src):
            continue
        if _is_task(dst) and _task_of(dst) != _task_of(src):
            bad.append(f"{src}:{line} imports another task: {dst}")
        elif dst.startswith(TASK_MAY_NOT) and not dst.startswith(TASK_MAY):
            bad.append(f"{src}:{line} imports {dst}")
    assert not bad, "\n".join(bad)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_no_private_name_crosses_a_module_boundary():
    bad = [f"{src}:{line} takes {', '.join(n for n in names if _private(n))} from {dst}"
           for src, dst, names, line in EDGES if dst != src and any(_private(n) for n in names)]
    # module._name on a module imported as a name
    for mod, f in MODULES.items():
        tree = ast.parse(f.read_text(encoding="utf-8"))
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = _resolve(mod, node.level, node.module)
                for a in node.names:
                    if f"{target}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and _private(node.attr) and aliases[node.value.id] != mod):
                bad.append(f"{mod}:{node.lineno} uses {node.value.id}.{node.attr} of {aliases[node.value.id]}")
    assert not bad, "\n".join(bad)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):  # recursion depth is bounded by the module count (~200)
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _package_of(mod: str) -> str:
    return mod if _is_package(mod) else mod.rpartition(".")[0]


def test_no_import_circle():
    graph: dict[str, set[str]] = {}
    for src, dst, _, _ in EDGES:
        # a package's __init__ re-exporting its own modules is not a circle with them
        if dst != src and not (_is_package(dst) and src.startswith(dst + ".")):
            graph.setdefault(src, set()).add(dst)
    assert _cycles(graph) == []


def test_the_checks_catch_what_they_are_for():
    """The helpers above find a circle, a private import and a relative target (so a green run means something)."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert _private("_console") and not _private("__version__") and not _private("console")
    assert _resolve("vpld_hw.cli.common", 2, "arch") == "vpld_hw.arch"
    assert _resolve("vpld_hw.cli", 1, "common") == "vpld_hw.cli.common"
    assert _owner("vpld_hw.arch.resolve") == "vpld_hw.arch"


@pytest.mark.parametrize("task", sorted({_task_of(m) for m in MODULES if _is_task(m)}))
def test_each_task_folder_is_a_plugin(task):
    """A task is one folder with a plugin module, found by the registry."""
    assert f"vpld_hw.tasks.{task}.plugin" in MODULES, f"tasks/{task}/plugin.py is missing"
    reg = (ROOT / "vpld_hw" / "registry.py").read_text(encoding="utf-8")
    assert f'"vpld_hw.tasks.{task}.plugin:TASK"' in reg
