"""The task registry: built-in plugins, errors, and a task from another package (an entry point)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from vpld_hw import registry
from vpld_hw.errors import VpldError


def test_every_builtin_task_loads_its_plugin():
    assert set(registry.names()) >= {"example", "hexapod", "nav2wd", "charrec", "melanoma"}
    for t in registry.tasks():
        assert isinstance(t, registry.Task) and t.controllers and callable(t.add_commands)
    assert {d.parent.name for d in registry.arch_dirs()} == {"example", "hexapod", "nav2wd", "charrec", "melanoma"}


def test_an_unknown_task_names_the_known_ones():
    with pytest.raises(VpldError) as e:
        registry.get("hexapd")
    msg = str(e.value)
    assert "hexapd" in msg and "hexapod" in msg and "melanoma" in msg


def test_a_campaign_refuses_an_unknown_task_by_name(tmp_path):
    from vpld_hw.campaign import load_campaign

    cfg = tmp_path / "c.toml"
    cfg.write_text('name = "x"\nseeds = 1\n[[grid]]\ntask = "hexapd"\ncontroller = "vpld"\n')
    with pytest.raises(VpldError) as e:
        load_campaign(cfg)
    assert "grid[0].task" in str(e.value) and "hexapod" in str(e.value)


TOY_PLUGIN = '''
from vpld_hw.registry import Task


def add_commands(groups, arch_help):
    e = groups["evolve"].add_parser("toy", help="a task from another package")
    e.add_argument("--controller", default="vpld")
    e.add_argument("--runs", type=int, default=1)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", required=True)
    e.add_argument("--no-plots", action="store_true")
    e.set_defaults(func=run)


def run(args):
    import json, pathlib
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "toy.json").write_text(json.dumps({"seed": args.seed}))
    return 0


TASK = Task(name="toy", title="Toy (a plugin of another package)", controllers=("vpld",), add_commands=add_commands)
'''


def test_a_task_of_another_package_plugs_in_through_an_entry_point(tmp_path):
    """A package of its own (a folder with plugin.py and an arch/ folder) registered under the
    `vpld_hw.tasks` entry-point group: vpld-hw lists its architecture and runs its command."""
    pkg = tmp_path / "toytask"
    (pkg / "arch").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "plugin.py").write_text(textwrap.dedent(TOY_PLUGIN))
    (pkg / "arch" / "toy-2-1.toml").write_text('[vpld]\nname = "toy-2-1"\ninputs = 4\nlayers = [2, 1]\n'
                                              'fe_table = "logic21"\n')
    dist = tmp_path / "toytask-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: toytask\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[vpld_hw.tasks]\ntoy = toytask.plugin:TASK\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}

    def vpld_hw(*args):
        return subprocess.run([sys.executable, "-m", "vpld_hw", *args], capture_output=True, text=True, env=env,
                              cwd=tmp_path, timeout=300)

    r = vpld_hw("arch", "list", "--json")
    assert r.returncode == 0, r.stderr
    assert "toy-2-1" in [a["name"] for a in json.loads(r.stdout)]
    r = vpld_hw("evolve", "toy", "--seed", "5", "--out", "out/toy")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "out" / "toy" / "toy.json").read_text()) == {"seed": 5}
    # a second registration of a built-in name is refused, naming it
    (dist / "entry_points.txt").write_text("[vpld_hw.tasks]\nhexapod = toytask.plugin:TASK\n")
    r = vpld_hw("arch", "list")
    assert r.returncode == 2 and "hexapod" in r.stderr and "registered twice" in r.stderr
