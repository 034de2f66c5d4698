"""2WD navigation task (thesis 4.2): physics, sensors, fitness terms, controllers, fused vs Evaluator path, CLI."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from vpld_hw.tasks.nav2wd import physics
from vpld_hw.tasks.nav2wd.arena import load_arena, task_arena
from vpld_hw.tasks.nav2wd.baseline import baseline_terms
from vpld_hw.tasks.nav2wd.config import load_config
from vpld_hw.tasks.nav2wd.controllers import make_controller
from vpld_hw.tasks.nav2wd.evolution import NavFitness, evolve_run, noise_for
from vpld_hw.tasks.nav2wd.fastsim import simulate_flat
from vpld_hw.tasks.nav2wd.stepsim import simulate_steps

from vpld_hw.backends import open_evaluator
from vpld_hw.cli import main
from vpld_hw.errors import VpldError

CFG = load_config()
TASKS = ("oa", "lf", "oalf")
KINDS = ("dvpld", "fvpld", "ann")


def write_arena(tmp_path, name="a.toml", *, task="oa", size=(200, 150), boundary="wall", duration=2.0, light=None,
                obstacles=(), starts=((100, 75, 0),)):
    lines = ['name = "t"', f'task = "{task}"', f"size_cm = [{size[0]}, {size[1]}]", f'boundary = "{boundary}"',
             f"duration_s = {duration}", "sector_cm = 25.0"]
    if light is not None:
        lines.append(f"light_cm = [{light[0]}, {light[1]}]")
    for b in obstacles:
        lines += ["[[obstacles]]", f"box_cm = [{b[0]}, {b[1]}, {b[2]}, {b[3]}]"]
    for x, y, h in starts:
        lines += ["[[starts]]", f"at_cm = [{x}, {y}]", f"heading_deg = {h}"]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def constant_ann(ctl, bias_left=200, bias_right=200):
    """An ANN genome whose outputs are tanh(bias) whatever the inputs (all weights 0)."""
    g = {b.name: np.full(b.shape, 100, dtype=np.int32) for b in ctl.spec}
    g["left.L2"][0, -1] = bias_left
    g["right.L2"][0, -1] = bias_right
    return g


def run_one(ctl, arena, genome, noise=None):
    noise = np.zeros((arena.n_starts, arena.steps, 8)) if noise is None else noise
    flat = ctl.spec.flatten({k: v[None] for k, v in genome.items()})
    return simulate_flat(ctl, arena, flat, noise, record=True)


# ----------------------------------------------------------------------------- physics


def _state_step(rpm_l, rpm_r, steps, th=0.0):
    arena = task_arena(CFG, "lf", "evolve")  # open 150 x 150, no obstacles
    par = physics.params(CFG, arena)
    st = np.zeros(physics.NS)
    acc = np.zeros(physics.NA)
    vis = np.zeros(arena.explorable.shape, dtype=bool)
    physics.start_episode(np.array([75.0, 75.0, th]), par, arena.explorable, st, acc, vis)
    for _ in range(steps):
        physics.advance(st, acc, rpm_l, rpm_r, False, par, arena.boxes, arena.explorable, vis)
    return st


def test_straight_motion_covers_v_max_per_second():
    st = _state_step(CFG.max_rpm, CFG.max_rpm, 20, th=math.radians(30))  # 20 x 50 ms = 1 s
    v = CFG.wheel_radius_cm * CFG.max_rpm * 2 * math.pi / 60  # eq. 4.40
    assert st[0] - 75 == pytest.approx(v * math.cos(math.radians(30)), rel=1e-12)
    assert st[1] - 75 == pytest.approx(v * math.sin(math.radians(30)), rel=1e-12)
    assert st[2] == pytest.approx(math.radians(30), abs=1e-15)


def test_spin_on_the_spot_turns_at_eq_4_38():
    st = _state_step(-CFG.max_rpm / 4, CFG.max_rpm / 4, 4)  # 0.2 s
    w = CFG.max_rpm / 4 * 2 * math.pi / 60
    omega = CFG.wheel_radius_cm * (2 * w) / CFG.diameter_cm
    assert st[0] == pytest.approx(75.0, abs=1e-9) and st[1] == pytest.approx(75.0, abs=1e-9)
    assert st[2] == pytest.approx(omega * 0.2, rel=1e-12)


def test_arc_radius_is_eq_4_39():
    wl, wr = 40.0, 80.0  # right faster: counter-clockwise
    n = 10
    st = _state_step(wl, wr, n)
    R = CFG.diameter_cm * (wr + wl) / (2 * (wr - wl))
    # the centre of rotation (ICR) lies R to the left of the start; the robot stays on that circle
    assert math.hypot(st[0] - 75.0, st[1] - (75.0 + R)) == pytest.approx(R, rel=1e-12)
    assert st[2] > 0


# ----------------------------------------------------------------------------- sensors


def _sense(cfg, arena, x, y, th, noise=None):
    par = physics.params(cfg, arena)
    r = np.zeros(8)
    near = np.zeros(arena.boxes.shape[0], dtype=bool)
    st = np.array([x, y, th, 0.0, math.cos(th), math.sin(th)])
    sees = physics.sense(st, par, physics.ir_dirs(cfg), arena.boxes, near,
                         np.zeros(8) if noise is None else np.asarray(noise, float), r)
    return r, sees


def test_ir_reading_is_eq_4_43(tmp_path):
    cfg = dataclasses.replace(CFG, ir_angles_deg=(0.0, 90.0, 180.0, -90.0, 45.0, -45.0))
    arena = load_arena(write_arena(tmp_path, obstacles=[(120, 60, 140, 90)]), cfg)
    R = cfg.radius_cm
    # the thesis's example: an object 12.8 cm from the sensor reads 0.78
    r, sees = _sense(cfg, arena, 120 - R - 12.8, 75, 0.0)
    assert r[0] == pytest.approx(0.78, abs=1e-12) and sees
    assert r[2] == 1.0  # nothing behind within 15 cm
    r, _ = _sense(cfg, arena, 120 - R - 3.0, 75, 0.0)
    assert r[0] == 0.0  # closer than 5 cm
    r, sees = _sense(cfg, arena, 120 - R - 20.0, 75, 0.0)
    assert r[0] == 1.0 and not sees
    # the wall: beam at +90 degrees from (100, 150 - R - 10) hits the top wall 10 cm away
    r, _ = _sense(cfg, arena, 60, 150 - R - 10.0, 0.0)
    assert r[1] == pytest.approx(0.5, abs=1e-12)
    # noise is added, then the reading is clipped to [0, 1]
    r, _ = _sense(cfg, arena, 120 - R - 12.8, 75, 0.0, noise=[0.05, 0, 0.04, 0, 0, 0, 0, 0])
    assert r[0] == pytest.approx(0.83, abs=1e-12) and r[2] == 1.0
    r, _ = _sense(cfg, arena, 120 - R - 3.0, 75, 0.0, noise=[-0.05] + [0] * 7)
    assert r[0] == 0.0


def test_light_readings_are_eq_4_46_4_47(tmp_path):
    arena = load_arena(write_arena(tmp_path, task="lf", boundary="open", light=(100, 100), starts=[(50, 50, 0)]), CFG)
    # example A: light straight ahead (h = 0) -> 0.88 both
    r, _ = _sense(CFG, arena, 50, 100, 0.0)
    assert r[6] == pytest.approx(1 - 10 / 90, abs=1e-12) and r[7] == pytest.approx(1 - 10 / 90, abs=1e-12)
    # example B: h = -10 -> I_L 0.78, I_R 1.00
    r, _ = _sense(CFG, arena, 50, 100, math.radians(10.0))
    assert r[6] == pytest.approx(1 - 20 / 90, abs=1e-12) and r[7] == pytest.approx(1.0, abs=1e-12)
    # example C: light behind -> both 0; noise is not added outside the field of view
    r, _ = _sense(CFG, arena, 50, 100, math.pi, noise=[0] * 6 + [0.05, 0.05])
    assert r[6] == 0.0 and r[7] == 0.0
    # light 95 degrees to the left: only the left sensor (+10) sees it
    r, _ = _sense(CFG, arena, 100, 50, math.radians(-5.0))
    assert r[6] == pytest.approx(1 - 85 / 90, abs=1e-12) and r[7] == 0.0


def test_noise_is_seeded_uniform_and_in_level():
    arena = task_arena(CFG, "oa", "evolve")
    a, b, c = noise_for(CFG, arena, 3, 0), noise_for(CFG, arena, 3, 0), noise_for(CFG, arena, 3, 1)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.shape == (6, 800, 8) and np.abs(a).max() <= CFG.noise_level
    assert abs(a.std() - CFG.noise_level / math.sqrt(3)) < 2e-3  # uniform in +-level


# ----------------------------------------------------------------------------- fitness terms


def test_oa_terms_for_a_robot_driving_straight(tmp_path):
    arena = load_arena(write_arena(tmp_path, duration=2.0), CFG)
    ctl = make_controller("oa", "ann", CFG)
    terms, states = run_one(ctl, arena, constant_ann(ctl))
    t = terms[0, 0]
    speed = math.tanh(1.0)
    # x goes from 100 to 100 + 2 s * v: sectors 4, 5, 6 of row 3
    x_end = 100 + 2.0 * speed * CFG.v_max_cm_s
    assert states[0, 0, -1, 0] == pytest.approx(x_end, rel=1e-9)
    cells = len({int(x // 25) for x in (100, 125, 150, x_end) if x <= x_end})
    assert t[1:6] == pytest.approx([cells / 48, 1.0, 1.0, 1.0, speed], abs=1e-12)
    assert t[0] == pytest.approx(30 * cells / 48 + 30 + 10 + 10 + 20 * speed, abs=1e-9)


def test_oa_crash_ends_the_run_and_counts_avoidance(tmp_path):
    arena = load_arena(write_arena(tmp_path, duration=6.0), CFG)
    ctl = make_controller("oa", "ann", CFG)
    terms, states = run_one(ctl, arena, constant_ann(ctl))
    step = math.tanh(1.0) * CFG.v_max_cm_s * CFG.dt
    crash_step = math.ceil((200 - CFG.radius_cm - 100) / step)  # first step whose end is in the wall
    assert terms[0, 0, 2] == pytest.approx((crash_step - 1) / arena.steps, abs=1e-12)
    assert states[0, 0, -1, 3] == physics.CRASHED
    # the wall was seen before the crash: those steps count as avoiding, not as free driving
    assert terms[0, 0, 3] == 1.0 and terms[0, 0, 5] < (crash_step - 1) / arena.steps + 1e-12


def test_lf_terms_for_a_robot_driving_at_the_light(tmp_path):
    d0 = 50.0
    arena = load_arena(write_arena(tmp_path, task="lf", boundary="open", size=(150, 150), duration=4.0,
                                   light=(25 + d0, 75), starts=[(25, 75, 0)]), CFG)
    ctl = make_controller("lf", "ann", CFG)
    terms, states = run_one(ctl, arena, constant_ann(ctl))
    step = math.tanh(1.0) * CFG.v_max_cm_s * CFG.dt
    k = math.ceil((d0 - CFG.reach_cm) / step)  # the step that brings the robot within reach
    T = arena.steps
    path = (sum((d0 - (d0 - step * i)) / d0 for i in range(1, k)) + (T - k + 1) * 1.0) / T
    assert terms[0, 0, 1:5] == pytest.approx([1.0, path, 1.0, 1.0], abs=1e-9)
    assert terms[0, 0, 0] == pytest.approx(100 * path, abs=1e-7)
    assert states[0, 0, -1, 3] == physics.REACHED


def test_lf_leaving_the_open_arena_ends_the_run(tmp_path):
    arena = load_arena(write_arena(tmp_path, task="lf", boundary="open", size=(150, 150), duration=4.0,
                                   light=(75, 75), starts=[(75, 130, 90)]), CFG)
    ctl = make_controller("lf", "ann", CFG)
    terms, states = run_one(ctl, arena, constant_ann(ctl))
    assert states[0, 0, -1, 3] == physics.CRASHED and states[0, 0, -1, 1] > 150
    assert 0 < terms[0, 0, 3] < 1 and terms[0, 0, 1] == 0.0 and terms[0, 0, 0] == 0.0  # moved away from the light


# ----------------------------------------------------------------------------- controllers


def test_thermometer_encoding_is_table_4_16():
    ctl = make_controller("lf", "dvpld", CFG)
    vals = [0.0, 0.1, 0.25, 0.3, 0.5, 0.6, 0.75, 0.9, 1.0]
    r = np.zeros((len(vals), 8))
    r[:, 6] = vals
    x = ctl.encode(r)
    codes = ["".join(str(b) for b in row[2:6][::-1]) for row in x]  # MSB first, as printed
    assert codes == ["0000", "0001", "0001", "0011", "0011", "0111", "0111", "1111", "1111"]
    assert (x[:, 0] == 0).all() and (x[:, 1] == 1).all() and x.shape[1] == 10
    bits = np.zeros(4, dtype=np.uint8)
    for v, row in zip(vals, x):
        physics.thermometer(v, bits, 0)
        assert bits.tolist() == row[2:6].tolist()


def test_rpm_decoding_eq_4_48_4_50_4_51():
    assert physics.rpm_sign_magnitude(1, 1, 1, 0, 100.0) == 100.0
    assert physics.rpm_sign_magnitude(1, 0, 1, 1, 100.0) == pytest.approx(-500 / 7)
    assert physics.rpm_sign_magnitude(0, 0, 0, 1, 100.0) == 0.0
    assert physics.rpm_float(2.0, 2.0, 100.0) == 100.0 and physics.rpm_float(-0.5, 1.0, 100.0) == -50.0


@pytest.mark.parametrize("task,n_d,n_f", [("oa", 26, 8), ("lf", 10, 4), ("oalf", 34, 10)])
def test_genome_specs_per_unit(task, n_d, n_f):
    d = make_controller(task, "dvpld", CFG)
    f = make_controller(task, "fvpld", CFG)
    a = make_controller(task, "ann", CFG)
    assert d.n_inputs == n_d and f.n_inputs == n_f and a.n_inputs == n_f
    for c in (d, f):
        assert c.spec.names == ("left", "right")
        assert all(b.crossover == "fab-two-part" for b in c.spec)
        # each unit's search space is the thesis's (eq. 4.11), the genome's is its square
        assert c.spec.search_space_log10 == pytest.approx(2 * c.arch.search_space_log10)
    assert a.spec.names == ("left.L1", "left.L2", "right.L1", "right.L2")
    assert a.spec["left.L1"].shape == (16, n_f + 1) and a.spec["right.L2"].shape == (1, 17)
    assert all(b.crossover == "fab-two-part" for b in a.spec)
    # appendix A.2's multi-layer nets: one block per layer and unit, tanh on every layer
    deep = make_controller(task, "ann", CFG, hidden=(16, 8))
    assert deep.spec.names == tuple(f"{u}.L{i}" for u in ("left", "right") for i in (1, 2, 3))
    assert [deep.spec[f"right.L{i}"].shape for i in (1, 2, 3)] == [(16, n_f + 1), (8, 17), (1, 9)]
    assert deep.name == f"{task} ann (ann {n_f}-16-8-1)" and deep.meta()["hidden"] == [16, 8]
    assert deep.nets["left"].activations == ("tanh",) * 3


def test_crossover_never_mixes_the_wheel_units():
    from vpld_hw.evolve import GA

    ctl = make_controller("lf", "fvpld", CFG)
    ga = GA(ctl.spec, population=8, mutation_rate=0.0, seed=5)
    g0 = ga.ask()
    # every left gene 0, every right gene 1 (different parents differ elsewhere): a mix would show
    for p in range(8):
        g0["left"][p] = 0
        g0["right"][p] = 1
        g0["left"][p, p % 17, 0] = 0
    ga._pending = ctl.spec.flatten(g0)
    ga.tell(np.arange(8, dtype=float))
    kids = ga.ask()
    assert (kids["left"] == 0).all()
    assert (kids["right"] == 1).all()


# ----------------------------------------------------------------------------- fused == Evaluator path == baseline


# the ANN's hidden layers besides task.toml's 16: appendix A.2's others, deeper ones through _ann_deep_pair
ANN_HIDDEN = [(4,), (16, 16), (16, 16, 16)]


@pytest.mark.parametrize("task,kind,hidden", [(t, k, None) for t in TASKS for k in KINDS]
                         + [(t, "ann", h) for t in ("oa", "oalf") for h in ANN_HIDDEN], ids=lambda v: "x".join(map(str, v)) if isinstance(v, tuple) else str(v))
def test_fused_kernel_equals_evaluator_path(task, kind, hidden):
    ctl = make_controller(task, kind, CFG, hidden=hidden)
    arena = dataclasses.replace(task_arena(CFG, task, "evolve"), steps=100)
    rng = np.random.default_rng(11)
    flat = ctl.spec.random_flat(6, rng)
    noise = noise_for(CFG, arena, 7, 0)
    a, ta = simulate_flat(ctl, arena, flat, noise, record=True)
    genomes = ctl.spec.unflatten(flat)
    if kind == "ann":
        b, tb = simulate_steps(ctl, arena, genomes, noise, record=True)
    else:
        with open_evaluator(ctl.arch, "soft") as ev:
            b, tb = simulate_steps(ctl, arena, genomes, noise, ev, record=True)
    assert np.array_equal(a, b) and np.array_equal(ta, tb)
    assert np.ptp(a[:, :, 0]) > 0  # the genomes really differ


@pytest.mark.parametrize("task,kind,hidden", [("oa", "dvpld", None), ("lf", "fvpld", None), ("oalf", "ann", None),
                                               ("oalf", "ann", (16, 16))], ids=lambda v: "x".join(map(str, v)) if isinstance(v, tuple) else str(v))
def test_fused_kernel_agrees_with_python_baseline(task, kind, hidden):
    ctl = make_controller(task, kind, CFG, hidden=hidden)
    arena = dataclasses.replace(task_arena(CFG, task, "evolve"), steps=80)
    flat = ctl.spec.random_flat(3, np.random.default_rng(2))
    noise = noise_for(CFG, arena, 1, 0)
    a = simulate_flat(ctl, arena, flat, noise)
    g = ctl.spec.unflatten(flat)
    b = np.stack([baseline_terms(ctl, arena, ctl.spec.take(g, p), noise) for p in range(3)])
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_soft_fixed_path_runs_and_differs_little_from_float():
    ctl = make_controller("oa", "fvpld", CFG)
    arena = dataclasses.replace(task_arena(CFG, "oa", "evolve"), steps=40)
    flat = ctl.spec.random_flat(4, np.random.default_rng(3))
    noise = noise_for(CFG, arena, 1, 0)
    with open_evaluator(ctl.arch, "soft-fixed") as ev:
        b = simulate_steps(ctl, arena, ctl.spec.unflatten(flat), noise, ev)
    a = simulate_flat(ctl, arena, flat, noise)
    assert b.shape == a.shape and np.isfinite(b).all()
    assert np.abs(a[:, :, 0] - b[:, :, 0]).mean() < 10.0


# ----------------------------------------------------------------------------- evolution


def _short(task="lf"):
    a = task_arena(CFG, task, "evolve")
    return dataclasses.replace(a, steps=40), dataclasses.replace(task_arena(CFG, task, "test"), steps=40)


def test_evolution_is_deterministic_per_seed():
    ctl = make_controller("lf", "fvpld", CFG)
    ev_a, te_a = _short()
    r1 = evolve_run(ctl, ev_a, te_a, 4, generations=4, population=10)
    r2 = evolve_run(ctl, ev_a, te_a, 4, generations=4, population=10)
    r3 = evolve_run(ctl, ev_a, te_a, 5, generations=4, population=10)
    assert r1.best_fitness_per_generation == r2.best_fitness_per_generation
    assert r1.nav == r2.nav
    assert r1.best_fitness_per_generation != r3.best_fitness_per_generation
    h = r1.best_fitness_per_generation
    assert all(b >= a for a, b in itertools.pairwise(h))  # the GA keeps its best


def test_fitness_batches_draw_new_noise():
    ctl = make_controller("oa", "dvpld", CFG)
    arena = dataclasses.replace(task_arena(CFG, "oa", "evolve"), steps=60)
    f = NavFitness(ctl, arena, 1)
    flat = ctl.spec.random_flat(8, np.random.default_rng(0))
    a, b = f(flat), f(flat)
    assert a.shape == (8,) and not np.array_equal(a, b)
    assert f.last_terms.shape == (8, 6, physics.NT)


# ----------------------------------------------------------------------------- arenas and bad input


def test_shipped_arenas_are_valid():
    a = task_arena(CFG, "oa", "evolve")
    assert a.n_sectors == 44 and a.n_starts == 6 and a.steps == 800
    assert np.degrees(a.starts[:, 2]).round().tolist() == [0, 180, 45, -45, 90, -90]
    assert (a.starts[:, :2] == a.starts[0, :2]).all()
    lf = task_arena(CFG, "lf", "evolve")
    assert lf.n_starts == 8 and lf.steps == 200 and len(set(lf.starts[:, 2])) == 1 and not lf.walls
    ol = task_arena(CFG, "oalf", "evolve")
    assert ol.n_starts == 8 and ol.boxes.shape[0] == 6 and ol.walls
    for t in TASKS:
        assert task_arena(CFG, t, "test").source != task_arena(CFG, t, "evolve").source


def test_arena_start_inside_obstacle_is_refused(tmp_path):
    p = write_arena(tmp_path, obstacles=[(90, 70, 110, 80)])
    with pytest.raises(VpldError) as e:
        load_arena(p, CFG)
    assert "starts[0].at_cm" in str(e.value) and "inside obstacle 0" in str(e.value)


@pytest.mark.parametrize("edit,field", [
    ({"boundary": '"fence"'}, "boundary"),
    ({"task": '"xx"'}, "task"),
    ({"duration_s": "0.07"}, "duration_s"),
    ({"size_cm": "[10, 150]"}, "size_cm"),
])
def test_bad_arena_fields_are_named(tmp_path, edit, field):
    p = write_arena(tmp_path)
    text = p.read_text()
    for k, v in edit.items():
        text = "\n".join(f"{k} = {v}" if line.startswith(f"{k} =") else line for line in text.splitlines())
    p.write_text(text)
    with pytest.raises(VpldError) as e:
        load_arena(p, CFG)
    assert field in str(e.value)


def test_json_arena_and_unknown_key(tmp_path):
    p = tmp_path / "a.json"
    p.write_text(json.dumps({"name": "j", "task": "oa", "size_cm": [100, 100], "boundary": "wall", "duration_s": 1,
                             "starts": [{"at_cm": [50, 50], "heading_deg": 0}]}))
    assert load_arena(p, CFG).steps == 20
    p.write_text(json.dumps({"name": "j", "task": "oa", "size_cm": [100, 100], "boundary": "wall", "duration_s": 1,
                             "starts": [{"at_cm": [50, 50], "heading_deg": 0}], "lite": 1}))
    with pytest.raises(VpldError, match="lite"):
        load_arena(p, CFG)


# ----------------------------------------------------------------------------- CLI


def test_cli_evolve_and_validate(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["evolve", "nav2wd", "--task", "oa", "--controller", "dvpld", "--runs", "2", "--seed", "3",
               "--generations", "2", "--population", "6", "--duration", "1", "--out", str(out)])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"results.json", "fitness.png", "violin.png", "best_genome.json", "trajectories_evolve.png",
            "trajectories_test.png"} <= names
    res = json.loads((out / "results.json").read_text())
    assert len(res["runs"]) == 2 and res["meta"]["nav_task"] == "oa"
    nav = res["runs"][0]["nav"]
    for where in ("evolve_arena", "test_arena"):
        assert set(nav[where]) >= {"fitness", "area", "avoidance", "straight", "forward", "speed", "per_start"}
    assert res["summary"]["test_arena_fitness_mean"] is not None
    v = tmp_path / "val"
    assert main(["validate", "nav2wd", "--genome", str(out / "best_genome.json"), "--arena", "evolve",
                 "--out", str(v)]) == 0
    m = json.loads((v / "metrics.json").read_text())
    assert (v / "trajectories.png").stat().st_size > 1000 and m["fitness"]["arena"] == "oa-evolve"
    # a genome for another task or controller
    capsys.readouterr()
    assert main(["validate", "nav2wd", "--genome", str(out / "results.json"), "--task", "lf", "--out",
                 str(tmp_path / "v2")]) == 2
    assert "another task" in capsys.readouterr().err and not (tmp_path / "v2").exists()
    assert main(["validate", "nav2wd", "--genome", str(out / "best_genome.json"), "--controller", "ann", "--out",
                 str(tmp_path / "v3")]) == 2
    assert not (tmp_path / "v3").exists()


def test_cli_genome_with_forged_meta_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evolve", "nav2wd", "--task", "lf", "--controller", "ann", "--generations", "1", "--population", "4",
                 "--duration", "0.5", "--out", str(out)]) == 0
    g = json.loads((out / "best_genome.json").read_text())
    g["meta"]["controller"] = "fvpld"  # the genome is an ANN's: the spec fingerprint must catch it
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(g))
    capsys.readouterr()
    assert main(["validate", "nav2wd", "--genome", str(bad), "--out", str(tmp_path / "v")]) == 2
    assert "spec" in capsys.readouterr().err and not (tmp_path / "v").exists()


@pytest.mark.parametrize("argv,needle", [
    (["--task", "xx", "--controller", "ann"], "--task"),
    (["--task", "oa", "--controller", "cnn"], "--controller"),
    (["--task", "oa", "--controller", "ann", "--backend", "ehw-sim"], "--backend"),
    (["--task", "oa", "--controller", "dvpld", "--backend", "fpga"], "--backend"),
    (["--task", "oa", "--controller", "dvpld", "--duration", "0.07"], "--duration"),
    (["--task", "oalf", "--controller", "ann", "--hidden", "0"], "--hidden"),
    (["--task", "oalf", "--controller", "ann", "--hidden", "a"], "--hidden"),
    (["--task", "oalf", "--controller", "ann", "--hidden", "16-"], "--hidden"),
    (["--task", "oalf", "--controller", "ann", "--hidden", "16-0-16"], "--hidden"),
    (["--task", "oalf", "--controller", "dvpld", "--hidden", "16"], "--hidden"),
    (["--task", "oalf", "--controller", "fvpld", "--hidden", "16-16"], "--hidden"),
])
def test_cli_bad_input_exits_2_without_output(tmp_path, cli, argv, needle):
    out = tmp_path / "o"
    code, _, err = cli("evolve", "nav2wd", *argv, "--out", out, "--generations", "1")
    assert code == 2 and needle in err
    assert not out.exists() and not any(tmp_path.iterdir())


def test_cli_evolve_hidden_16_16_and_validate_reads_it(tmp_path, cli):
    out = tmp_path / "run"
    code, stdout, _ = cli("evolve", "nav2wd", "--task", "oalf", "--controller", "ann", "--hidden", "16-16",
                          "--generations", "2", "--population", "4", "--duration", "0.5", "--starts", "1", "--out", out)
    assert code == 0 and "10-16-16-1" in stdout
    res = json.loads((out / "results.json").read_text())
    assert res["meta"]["ann"] == "10-16-16-1" and res["meta"]["hidden"] == [16, 16]
    assert res["meta"]["thesis_mean_fitness"] == 67.32  # appendix A table 6, not section 4.2's 10-16-1 figure
    g = json.loads((out / "best_genome.json").read_text())
    assert g["meta"]["hidden"] == [16, 16]
    assert [np.shape(g["genome"][f"left.L{i}"]) for i in (1, 2, 3)] == [(16, 11), (16, 17), (1, 17)]
    # validate takes the hidden layers from the genome's meta; --hidden only checks them
    code, stdout, _ = cli("validate", "nav2wd", "--genome", out / "best_genome.json", "--out", tmp_path / "v")
    assert code == 0 and "10-16-16-1" in stdout and (tmp_path / "v" / "metrics.json").exists()
    assert cli("validate", "nav2wd", "--genome", out / "results.json", "--hidden", "16-16", "--out",
               tmp_path / "v1")[0] == 0
    code, _, err = cli("validate", "nav2wd", "--genome", out / "best_genome.json", "--hidden", "16", "--out",
                       tmp_path / "v2")
    assert code == 2 and "--hidden" in err and "16-16" in err and not (tmp_path / "v2").exists()
    # a genome saved before meta.hidden existed: its sizes are read from meta.ann
    del g["meta"]["hidden"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(g))
    assert cli("validate", "nav2wd", "--genome", old, "--out", tmp_path / "v3")[0] == 0
    g["meta"]["ann"] = "10-16-1"  # meta that lies about the layers: the genome spec refuses it
    old.write_text(json.dumps(g))
    code, _, err = cli("validate", "nav2wd", "--genome", old, "--out", tmp_path / "v4")
    assert code == 2 and "spec" in err and not (tmp_path / "v4").exists()


def test_task_toml_ann_hidden_takes_a_size_or_a_list(tmp_path):
    text = (Path(CFG.source)).read_text()
    assert "\nhidden = 16\n" in text
    p = tmp_path / "task.toml"
    p.write_text(text.replace("\nhidden = 16\n", "\nhidden = [16, 8]\n"))
    cfg = load_config(p)
    assert cfg.ann_hidden == (16, 8) and CFG.ann_hidden == (16,)
    assert make_controller("oalf", "ann", cfg).name == "oalf ann (ann 10-16-8-1)"
    for bad in ("0", "[]", "[16, 0]", "true", '"16"', "[16.0]"):
        p.write_text(text.replace("\nhidden = 16\n", f"\nhidden = {bad}\n"))
        with pytest.raises(VpldError, match=r"ann\.hidden"):
            load_config(p)


def test_cli_arena_with_start_in_obstacle_exits_2(tmp_path, capsys):
    p = write_arena(tmp_path, obstacles=[(95, 70, 110, 80)])
    out = tmp_path / "o"
    assert main(["evolve", "nav2wd", "--task", "oa", "--controller", "dvpld", "--arena-evolve", str(p),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "starts[0].at_cm" in err and "obstacle" in err and not out.exists()


# ----------------------------------------------------------------------------- Gymnasium env, bench


def test_gym_env_passes_the_checker_and_equals_the_kernel():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    from vpld_hw.tasks.nav2wd.env import ENV_ID, Nav2WDEnv

    env = Nav2WDEnv("oa")
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (6,) and env.action_space.shape == (2,)
    assert gym.make(ENV_ID, task="lf").observation_space.shape == (2,)
    # an ANN controller in the loop: the env's episode is the kernel's start, bit for bit
    ctl = make_controller("oa", "ann", CFG)
    arena = dataclasses.replace(env.arena, steps=150)
    env.arena = arena
    env._par = physics.params(CFG, arena)
    flat = ctl.spec.random_flat(1, np.random.default_rng(4))
    g = ctl.spec.unflatten(flat)
    noise = noise_for(CFG, arena, 9, 0)
    want = simulate_flat(ctl, arena, flat, noise)
    for s in (0, 3):
        obs, info = env.reset(seed=1, options={"start": s, "noise": noise[s]})
        total = info["fitness"]
        done = False
        while not done:
            x = np.concatenate([[0.0, 1.0], obs])[None, None, :]
            a = [float(ctl.nets[u].evaluate({b: g[b] for b in ctl.nets[u].block_names}, x)[0, 0, 0])
                 for u in ("left", "right")]
            obs, r, term, trunc, info = env.step(np.array(a))
            total += r
            done = term or trunc
        assert info["fitness"] == want[0, s, 0]
        assert total == pytest.approx(want[0, s, 0], abs=1e-9)


def test_bench_quick_reports_speed_and_agreement():
    from vpld_hw.tasks.nav2wd.bench import run_nav_bench

    rep = run_nav_bench(tasks=["lf"], kinds=["dvpld"], quick=True, generations=2)
    sp = rep["speed"]["lf-dvpld"]
    assert sp["max_abs_difference"] < 1e-9 and sp["speedup"] > 0 and sp["genomes"] == 2
    run = rep["runs"]["lf-dvpld"]
    assert run["evaluations"] == 100 + 2 * 50 and run["thesis_seconds_to_evolve"] == 25.39
    assert "lf-dvpld fused vs per-step Python" in rep["ratios"]


def test_fvpld_kernel_evaluates_only_the_fabs_the_output_reads():
    """16-1: the output FAB reads at most four layer-1 FABs; the others are skipped, and the results
    stay equal to the Evaluator path on many genomes."""
    from vpld_hw.tasks.nav2wd.fastsim import _fvpld_program

    from vpld_hw.soft.vpld import fab_sources

    ctl = make_controller("oa", "fvpld", CFG)
    arch = ctl.arch
    fab_src = np.ascontiguousarray(fab_sources(arch), dtype=np.int64)
    k1 = arch.muxes + 1
    flat = ctl.spec.random_flat(40, np.random.default_rng(5))
    off = ctl.offsets["left"]
    n_in = arch.inputs
    last = off + (arch.n_fabs - 1) * k1
    flat[0, last : last + 4] = [0, 1, 2, 3]  # the output FAB reads layer-1 FABs 0..3
    flat[1, last : last + 4] = [2, 2, 2, 2]  # ... only FAB 2
    prog = np.zeros((arch.n_fabs, 6), dtype=np.int64)
    assert _fvpld_program(flat, 0, off, k1, fab_src, n_in, prog) == 5
    assert list(prog[:5, 5]) == [1 + n_in + f for f in (0, 1, 2, 3, arch.n_fabs - 1)]
    assert _fvpld_program(flat, 1, off, k1, fab_src, n_in, prog) == 2
    arena = dataclasses.replace(task_arena(CFG, "oa", "evolve"), steps=60)
    noise = noise_for(CFG, arena, 3, 0)
    a = simulate_flat(ctl, arena, flat, noise)
    with open_evaluator(arch, "soft") as ev:
        b = simulate_steps(ctl, arena, ctl.spec.unflatten(flat), noise, ev)
    assert np.array_equal(a, b)
