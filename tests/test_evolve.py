"""The GA (vpld_hw.evolve): genome specs, operators, selection, runs, checkpoints, reports."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from vpld_hw import arch as archmod
from vpld_hw import evolve
from vpld_hw.errors import VpldError
from vpld_hw.evolve import GA, Block, GenomeSpec

HEX = archmod.resolve("hexapod-5-5")


def hexapod_spec() -> GenomeSpec:
    """Three joint units with their prescalers, as the hexapod task builds it."""
    spec = None
    for joint in ("coxa", "femur", "tibia"):
        part = GenomeSpec.for_vpld(HEX, joint) + GenomeSpec.extra_gene(f"{joint}.prescaler", 16)
        spec = part if spec is None else spec + part
    return spec


def onemax(genomes: dict) -> np.ndarray:
    """Sum of all genes (maximum: every gene at its limit - 1)."""
    return sum(v.reshape(v.shape[0], -1).sum(1) for v in genomes.values()).astype(np.float64)


# ---------------------------------------------------------------------- genome spec


def test_vpld_block_matches_architecture():
    spec = GenomeSpec.for_vpld(HEX, "knee")
    b = spec["knee"]
    assert b.shape == (10, 5) and b.rows == (0, 5, 10)
    assert np.array_equal(b.limits, HEX.field_limits)
    # eq. 4.11: one 5-5 unit is 1.29e53 in the thesis (1.298e53, truncated there)
    assert spec.search_space_log10 == pytest.approx(HEX.search_space_log10)
    assert 1.29e53 <= 10**spec.search_space_log10 < 1.30e53


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"name": "b", "shape": (3, 4), "limits": 5, "crossover": "uniform"}, "crossover"),
        ({"name": "b", "shape": (3, 4), "limits": np.ones((2, 4), int), "crossover": "neuron"}, "limits.shape"),
        ({"name": "b", "shape": (3, 4), "limits": 0, "crossover": "neuron"}, "limits"),
        ({"name": "b", "shape": (3, 4), "limits": 5, "crossover": "layer-point", "rows": (0, 2)}, "rows"),
        ({"name": "b", "shape": (3, 4), "limits": 5, "crossover": "layer-point", "rows": (0, 2, 2, 3)}, "rows"),
        ({"name": "b", "shape": (12,), "limits": 5, "crossover": "fab-two-part"}, "shape"),
        ({"name": "b", "shape": (3, 4), "limits": 5.0, "crossover": "parent"}, "limits"),
    ],
)
def test_bad_block(kwargs, field):
    with pytest.raises(VpldError) as err:
        Block(**kwargs)
    assert err.value.field == field


def test_duplicate_block_names_refused():
    with pytest.raises(VpldError, match="duplicate"):
        GenomeSpec.extra_gene("p", 16) + GenomeSpec.extra_gene("p", 16)


def test_random_genomes_within_limits_and_check():
    spec = hexapod_spec()
    g = spec.random(500, np.random.default_rng(1))
    for b in spec:
        a = g[b.name]
        assert a.dtype == np.int32 and a.shape == (500, *b.shape)
        assert (a >= 0).all() and (a < b.limits).all()
        # every value of the range occurs (uniform over 0..limit-1)
        assert {int(v) for v in np.unique(a[..., -1] if a.ndim == 3 else a)} == set(range(int(b.limits.max())))
    spec.check(g)
    bad = {k: v.copy() for k, v in g.items()}
    bad["femur"][7, 6, 2] = 5  # layer-2 mux: 5 signals, so 0..4
    with pytest.raises(VpldError) as err:
        spec.check(bad)
    assert err.value.field == "femur[7, 6, 2]" and "0 .. 4" in str(err.value)
    with pytest.raises(VpldError, match="missing block"):
        spec.check({"coxa": g["coxa"]})


def test_fingerprint_depends_on_structure():
    a = GenomeSpec.for_vpld(HEX, "knee")
    assert a.fingerprint == GenomeSpec.for_vpld(HEX, "knee").fingerprint
    assert a.fingerprint != GenomeSpec.for_vpld(HEX, "knee", "fab-two-part").fingerprint
    assert a.fingerprint != GenomeSpec.for_vpld(archmod.resolve("hexapod-10-5"), "knee").fingerprint


# ---------------------------------------------------------------------- crossover


def _parents(spec: GenomeSpec, n: int, rng) -> tuple[dict, dict]:
    """alpha genes in 0..499, gamma genes in 500..999: every child gene shows its parent."""
    alpha = {b.name: rng.integers(0, 500, (n, *b.shape)).astype(np.int32) for b in spec}
    gamma = {b.name: rng.integers(500, 1000, (n, *b.shape)).astype(np.int32) for b in spec}
    return alpha, gamma


def _from_alpha(spec, alpha, gamma, child):
    out = {}
    for b in spec:
        c = child[b.name]
        # position-preserving: every gene is the same position's gene of one parent
        assert ((c == alpha[b.name]) | (c == gamma[b.name])).all()
        out[b.name] = c < 500
    return out


def _is_prefix(mask_rows: np.ndarray) -> np.ndarray:
    """Per row: True-prefix then False-suffix with both parts non-empty."""
    n = mask_rows.shape[-1]
    cut = mask_rows.sum(-1)
    ideal = np.arange(n) < cut[..., None]
    return (mask_rows == ideal).all(-1) & (cut >= 1) & (cut <= n - 1)


def test_layer_point_crossover():
    spec = GenomeSpec([Block("u", (10, 5), 1000, "layer-point", rows=(0, 5, 10))])
    rng = np.random.default_rng(2)
    alpha, gamma = _parents(spec, 400, rng)
    src = _from_alpha(spec, alpha, gamma, spec.crossover(alpha, gamma, rng))["u"]
    for r0, r1 in ((0, 5), (5, 10)):
        layer = src[:, r0:r1].reshape(400, -1)
        assert _is_prefix(layer).all()
        cuts = layer.sum(1)
        assert cuts.min() == 1 and cuts.max() == 24  # every cut 1..n-1 occurs
    # the two layers cut independently
    assert not np.array_equal(src[:, :5].reshape(400, -1).sum(1), src[:, 5:].reshape(400, -1).sum(1))


def test_fab_two_part_crossover():
    spec = GenomeSpec([Block("u", (6, 5), 1000, "fab-two-part", rows=(0, 3, 6))])
    rng = np.random.default_rng(3)
    alpha, gamma = _parents(spec, 400, rng)
    src = _from_alpha(spec, alpha, gamma, spec.crossover(alpha, gamma, rng))["u"]
    muxes = src[:, :, :4]
    assert _is_prefix(muxes).all()
    assert set(np.unique(muxes.sum(-1))) == {1, 2, 3}
    fe = src[:, :, 4]
    assert 0.4 < fe.mean() < 0.6  # FE from either parent, equal chance
    # the FE choice is independent of the mux slice
    assert fe[muxes.sum(-1) == 1].any() and not fe[muxes.sum(-1) == 3].all()


def test_neuron_and_parent_crossover():
    spec = GenomeSpec([Block("L1", (4, 3), 1000, "neuron"), Block("p", (2,), 1000, "parent")])
    rng = np.random.default_rng(4)
    alpha, gamma = _parents(spec, 400, rng)
    src = _from_alpha(spec, alpha, gamma, spec.crossover(alpha, gamma, rng))
    rows = src["L1"]
    assert (rows.all(-1) | ~rows.any(-1)).all()  # each neuron whole from one parent
    assert 0.4 < rows[:, :, 0].mean() < 0.6
    mixed = rows[:, :, 0].any(1) & ~rows[:, :, 0].all(1)
    assert mixed.any()  # neurons of one child come from different parents
    p = src["p"]
    assert (p.all(-1) | ~p.any(-1)).all() and 0.4 < p[:, 0].mean() < 0.6


def test_crossover_never_crosses_blocks():
    # two blocks of identical shape: a child's knee must come only from the parents' knees
    spec = GenomeSpec.for_vpld(HEX, "knee") + GenomeSpec.for_vpld(HEX, "hip")
    rng = np.random.default_rng(5)
    n = 300
    alpha = {"knee": np.zeros((n, 10, 5), np.int32), "hip": np.ones((n, 10, 5), np.int32)}
    gamma = {"knee": np.full((n, 10, 5), 2, np.int32), "hip": np.full((n, 10, 5), 3, np.int32)}
    child = spec.crossover(alpha, gamma, rng)
    assert set(np.unique(child["knee"])) == {0, 2}
    assert set(np.unique(child["hip"])) == {1, 3}


# ---------------------------------------------------------------------- mutation


def test_mutation_rate_and_limits():
    spec = hexapod_spec()
    rng = np.random.default_rng(6)
    g = spec.random(2000, rng)
    same = spec.mutate(g, 0.0, rng)
    assert all(np.array_equal(same[k], g[k]) for k in g)
    m = spec.mutate(g, 0.05, rng)
    changed = sum(int((m[k] != g[k]).sum()) for k in g)
    # a mutated gene gets a uniform new value, which equals the old with chance 1/limit
    expected = sum(0.05 * (1 - 1 / b.limits).sum() * 2000 for b in spec)
    assert abs(changed - expected) < 5 * np.sqrt(expected)
    full = spec.mutate(g, 1.0, rng)
    for b in spec:
        assert (full[b.name] >= 0).all() and (full[b.name] < b.limits).all()
        # with rate 1 every gene is redrawn over its whole range
        assert int(full[b.name].max()) == int(b.limits.max()) - 1
    assert full["coxa"].dtype == np.int32


def test_limits_never_exceeded_over_a_run():
    spec = hexapod_spec()
    ga = GA(spec, 40, 0.2, seed=7)
    for _ in range(30):
        batch = ga.ask()
        spec.check(batch)  # raises on any gene outside 0..limit-1
        ga.tell(onemax(batch))
    spec.check(ga.population)


# ---------------------------------------------------------------------- selection


def _reference_generation(spec, pop, fit, rng, rate, maximize, fitness_fn):
    """Fig. 4-14 written out with loops, drawing the same random numbers as GA."""
    P = len(fit)
    s = fit if maximize else -fit
    perm = rng.permutation(P)
    winners, losers = [], []
    for k in range(P // 2):
        a, b = perm[2 * k], perm[2 * k + 1]
        w, lo = (a, b) if s[a] >= s[b] else (b, a)
        winners.append(w)
        losers.append(lo)
    ring = rng.permutation(P // 2)
    alpha = {k: np.stack([v[winners[ring[i]]] for i in range(P // 2)]) for k, v in pop.items()}
    gamma = {k: np.stack([v[winners[ring[(i + 1) % (P // 2)]]] for i in range(P // 2)]) for k, v in pop.items()}
    children = spec.mutate(spec.crossover(alpha, gamma, rng), rate, rng)
    cfit = fitness_fn(children)
    pool = [({k: v[i] for k, v in pop.items()}, fit[i]) for i in losers]
    pool += [({k: v[i] for k, v in children.items()}, cfit[i]) for i in range(P // 2)]
    perm2 = rng.permutation(P)
    survivors = []
    for k in range(P // 2):
        a, b = pool[perm2[2 * k]], pool[perm2[2 * k + 1]]
        sa, sb = (a[1], b[1]) if maximize else (-a[1], -b[1])
        survivors.append(a if sa >= sb else b)
    new = [({k: v[i] for k, v in pop.items()}, fit[i]) for i in winners] + survivors
    return {k: np.stack([g[k] for g, _ in new]) for k in pop}, np.array([f for _, f in new])


@pytest.mark.parametrize("maximize", [True, False])
def test_two_stage_tournament_matches_thesis_procedure(maximize):
    spec = GenomeSpec.for_vpld(HEX, "knee") + GenomeSpec.extra_gene("knee.prescaler", 16)
    weights = {b.name: np.random.default_rng(8).normal(size=b.shape) for b in spec}

    def fitness(g):
        return sum((g[k] * weights[k]).reshape(len(g[k]), -1).sum(1) for k in g)

    ga = GA(spec, 20, 0.05, seed=9, maximize=maximize)
    ga.tell(fitness(ga.ask()))
    ref_rng = np.random.Generator(np.random.PCG64())
    ref_rng.bit_generator.state = ga.rng.bit_generator.state
    pop, fit = ga.population, ga.fitness
    for _ in range(5):
        pop, fit = _reference_generation(spec, pop, fit, ref_rng, 0.05, maximize, fitness)
        ga.tell(fitness(ga.ask()))
        assert all(np.array_equal(ga.population[k], pop[k]) for k in pop)
        assert np.array_equal(ga.fitness, fit)


def test_selection_keeps_the_best_and_drops_the_worst():
    spec = GenomeSpec.for_vpld(HEX, "knee")
    rng = np.random.default_rng(10)
    for maximize in (True, False):
        ga = GA(spec, 30, 0.05, seed=11, maximize=maximize)
        ga.tell(rng.normal(size=30))
        last = ga.best_fitness
        for _ in range(40):
            pop, fit = ga.population, ga.fitness
            i_best = int(np.argmax(fit) if maximize else np.argmin(fit))
            i_worst = int(np.argmin(fit) if maximize else np.argmax(fit))
            best_cfg, worst_cfg = pop["knee"][i_best], pop["knee"][i_worst]
            batch = ga.ask()
            assert batch["knee"].shape[0] == 15  # only the children are scored
            cf = rng.normal(size=15)
            cf = np.where(cf == 0, 0.1, cf)
            ga.tell(cf)
            new = ga.population["knee"]
            # elitism: the best always wins its first tournament and survives
            assert (new == best_cfg).all((1, 2)).any()
            assert (ga.best_fitness >= last) if maximize else (ga.best_fitness <= last)
            # the worst loses its first tournament: it is never among the first-stage winners
            # (the first half of the new population)
            if (fit == fit[i_worst]).sum() == 1 and not (pop["knee"] == worst_cfg).all((1, 2)).sum() > 1:
                assert not (new[:15] == worst_cfg).all((1, 2)).any()
            last = ga.best_fitness
        assert ga.generation == 40


def test_maximize_minimize_mirror():
    spec = hexapod_spec()
    up = GA(spec, 20, 0.02, seed=12, maximize=True)
    down = GA(spec, 20, 0.02, seed=12, maximize=False)
    for _ in range(15):
        a, b = up.ask(), down.ask()
        assert all(np.array_equal(a[k], b[k]) for k in a)
        up.tell(onemax(a))
        down.tell(-onemax(b))
    assert up.best_fitness == -down.best_fitness


def test_minimize_goes_down_maximize_goes_up():
    spec = hexapod_spec()
    lo = evolve.run(GA(spec, 40, 0.01, seed=13, maximize=False), onemax, max_generations=60)
    hi = evolve.run(GA(spec, 40, 0.01, seed=13, maximize=True), onemax, max_generations=60)
    h_lo, h_hi = np.array(lo.best_fitness_per_generation), np.array(hi.best_fitness_per_generation)
    assert (np.diff(h_lo) <= 0).all() and h_lo[-1] < 0.6 * h_lo[0]
    assert (np.diff(h_hi) >= 0).all() and h_hi[-1] > 1.2 * h_hi[0]


def test_determinism_per_seed():
    spec = hexapod_spec()
    a = evolve.run(GA(spec, 20, 0.01, seed=14), onemax, max_generations=25)
    b = evolve.run(GA(spec, 20, 0.01, seed=14), onemax, max_generations=25)
    c = evolve.run(GA(spec, 20, 0.01, seed=15), onemax, max_generations=25)
    assert a.best_fitness_per_generation == b.best_fitness_per_generation
    assert all(np.array_equal(a.best_genome[k], b.best_genome[k]) for k in a.best_genome)
    assert a.best_fitness_per_generation != c.best_fitness_per_generation


def test_ask_is_idempotent_and_tell_checks_its_input():
    spec = hexapod_spec()
    ga = GA(spec, 10, 0.01, seed=16)
    with pytest.raises(VpldError):
        ga.best  # noqa: B018
    a, b = ga.ask(), ga.ask()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(VpldError, match="fitness.shape"):
        ga.tell(np.zeros(5))
    with pytest.raises(VpldError, match="NaN"):
        ga.tell(np.r_[np.zeros(9), np.nan])
    ga.tell(np.zeros(10))
    with pytest.raises(VpldError, match="without a pending"):
        ga.tell(np.zeros(5))  # the children are made by the next ask()
    assert ga.ask()[spec.names[0]].shape[0] == 5


@pytest.mark.parametrize("population", [3, 7, 0, True])
def test_bad_population(population):
    with pytest.raises(VpldError) as err:
        GA(hexapod_spec(), population)
    assert err.value.field == "population"


@pytest.mark.parametrize("after_ask", [False, True])
def test_state_dict_continues_identically(after_ask):
    spec = hexapod_spec()
    ga = GA(spec, 20, 0.03, seed=17)
    for _ in range(6):
        ga.tell(onemax(ga.ask()))
    if after_ask:
        ga.ask()
    copy = GA.from_state(spec, json.loads(json.dumps(ga.state_dict())))
    for _ in range(8):
        a, b = ga.ask(), copy.ask()
        assert all(np.array_equal(a[k], b[k]) for k in a)
        ga.tell(onemax(a))
        copy.tell(onemax(b))
    assert ga.state_dict() == copy.state_dict()


def test_foreign_state_refused():
    spec = hexapod_spec()
    ga = GA(spec, 20, 0.03, seed=17)
    ga.tell(onemax(ga.ask()))
    state = ga.state_dict()
    with pytest.raises(VpldError, match="different genome spec"):
        GA.from_state(GenomeSpec.for_vpld(HEX, "knee"), state)
    other = GA(spec, 20, 0.03, seed=18)
    with pytest.raises(VpldError) as err:
        other.load_state(state)
    assert err.value.field == "config.seed"
    state["population"]["coxa"][0][0][4] = 99  # FE code 99 of a 32-function table
    with pytest.raises(VpldError, match="coxa"):
        GA.from_state(spec, state)


# ---------------------------------------------------------------------- run loop


def test_run_stops_when_solved_and_counts_generations():
    spec = GenomeSpec([Block("u", (4, 3), 4, "layer-point", rows=(0, 2, 4))])
    target = float(3 * 12)
    seen = []
    res = evolve.run(
        GA(spec, 40, 0.02, seed=19),
        onemax,
        max_generations=500,
        solved=lambda f: f >= target,
        progress=seen.append,
    )
    assert res.solved and res.best_fitness == target
    assert len(res.best_fitness_per_generation) == res.generations + 1
    assert res.best_fitness_per_generation[-1] == target and res.best_fitness_per_generation[-2] < target
    assert res.evaluations == 40 + 20 * res.generations
    assert [p.generation for p in seen] == list(range(res.generations + 1))
    spec.check({k: v[None] for k, v in res.best_genome.items()})
    assert onemax({k: v[None] for k, v in res.best_genome.items()})[0] == target
    # solved by the random population: zero generations
    zero = evolve.run(GA(spec, 40, 0.02, seed=19), onemax, max_generations=5, solved=lambda f: True)
    assert zero.generations == 0 and zero.solved and zero.evaluations == 40


def test_run_unsolved_stops_at_max_generations():
    spec = hexapod_spec()
    res = evolve.run(GA(spec, 20, 0.01, seed=20), onemax, max_generations=12, solved=lambda f: False)
    assert not res.solved and res.generations == 12 and len(res.best_fitness_per_generation) == 13


KILL_SCRIPT = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from vpld_hw import evolve
    from vpld_hw.evolve import GA, Block, GenomeSpec

    ckpt, out, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
    spec = GenomeSpec([
        Block("knee", (6, 5), np.array([16, 16, 16, 16, 32]), "layer-point", rows=(0, 3, 6)),
        Block("knee.prescaler", (1,), np.array([16]), "parent"),
    ])

    def fitness(g):
        time.sleep(delay)
        return -np.abs(g["knee"].reshape(len(g["knee"]), -1) - 7).sum(1) - g["knee.prescaler"][:, 0] / 16

    ga = GA(spec, 20, 0.02, seed=21)
    res = evolve.run(ga, fitness, max_generations=80, checkpoint=ckpt or None, every=4)
    with open(out, "w") as fh:
        json.dump(res.to_json(), fh)
    """
)


def _py(script: Path, *args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(script), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)


def test_resume_after_a_real_kill_is_identical(tmp_path, hooks):
    script = tmp_path / "evo.py"
    script.write_text(KILL_SCRIPT)
    ckpt = tmp_path / "run.ckpt.json"
    # uninterrupted reference, no checkpoint
    ref = _py(script, "", str(tmp_path / "ref.json"), "0")
    # the victim is held just after its checkpoint of generation 12 (a state, not a moment) and killed there
    hooks.pause("evolve.checkpoint", generation=12)
    victim = _py(script, str(ckpt), str(tmp_path / "killed.json"), "0", env=hooks.env)
    killed_at = hooks.wait("evolve.checkpoint", victim)[0]["generation"]
    victim.send_signal(signal.SIGKILL)
    victim.wait(300)
    assert victim.returncode == -signal.SIGKILL, victim.stderr.read().decode()
    assert not (tmp_path / "killed.json").exists()
    state = json.loads(ckpt.read_text())  # atomic writes: always a whole file
    assert not state["done"] and state["ga"]["generation"] == killed_at == 12
    hooks.release("evolve.checkpoint")
    # resume: same command again
    resumed = _py(script, str(ckpt), str(tmp_path / "resumed.json"), "0")
    for p in (ref, resumed):
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err.decode()
    a = json.loads((tmp_path / "ref.json").read_text())
    b = json.loads((tmp_path / "resumed.json").read_text())
    assert a["generations"] == 80 and killed_at < 80
    for key in ("seed", "generations", "solved", "best_fitness", "best_fitness_per_generation", "evaluations", "best_genome"):
        assert a[key] == b[key], key
    assert json.loads(ckpt.read_text())["done"]


def _small_run(tmp_path, **kw):
    spec = hexapod_spec()
    return spec, evolve.run(GA(spec, 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=tmp_path / "c.json", **kw)


def test_finished_checkpoint_returns_the_same_result(tmp_path):
    spec, first = _small_run(tmp_path)
    again = evolve.run(GA(spec, 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=tmp_path / "c.json")
    assert again.best_fitness_per_generation == first.best_fitness_per_generation
    assert again.generations == first.generations


@pytest.mark.parametrize(
    "content, match",
    [
        ("{not json", "invalid JSON"),
        ('{"format": "something-else/1"}', "not an evolution checkpoint"),
        ("[1, 2, 3]", "not an evolution checkpoint"),
        (b"\xff\xfe\x00garbage", "cannot read checkpoint"),
    ],
)
def test_corrupt_checkpoint_is_an_error_and_kept(tmp_path, content, match):
    path = tmp_path / "c.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    before = path.read_bytes()
    with pytest.raises(VpldError, match=match) as err:
        evolve.run(GA(hexapod_spec(), 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=path)
    assert str(path) in str(err.value)
    assert path.read_bytes() == before  # never overwritten


def test_truncated_and_foreign_checkpoints(tmp_path):
    spec, _ = _small_run(tmp_path, every=2)
    path = tmp_path / "c.json"
    good = path.read_text()
    path.write_text(good[: len(good) // 2])
    with pytest.raises(VpldError, match="invalid JSON"):
        evolve.run(GA(spec, 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=path)
    # another seed's checkpoint
    path.write_text(good)
    with pytest.raises(VpldError) as err:
        evolve.run(GA(spec, 10, 0.01, seed=23), onemax, max_generations=6, checkpoint=path)
    assert err.value.field == "config.seed" and err.value.source == str(path)
    # another genome spec's checkpoint
    with pytest.raises(VpldError, match="different genome spec"):
        evolve.run(GA(GenomeSpec.for_vpld(HEX, "knee"), 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=path)
    assert evolve.check_checkpoint(path, GA(spec, 10, 0.01, seed=22))
    assert not evolve.check_checkpoint(tmp_path / "none.json", GA(spec, 10, 0.01, seed=22))
    with pytest.raises(VpldError, match="config.seed"):
        evolve.check_checkpoint(path, GA(spec, 10, 0.01, seed=23))
    # a damaged field
    data = json.loads(good)
    data["history"] = data["history"][:-1]
    path.write_text(json.dumps(data))
    with pytest.raises(VpldError, match="history"):
        evolve.run(GA(spec, 10, 0.01, seed=22), onemax, max_generations=6, checkpoint=path)
    assert json.loads(path.read_text())["history"] == data["history"]


# ---------------------------------------------------------------------- repeated runs, statistics, report


def _batch(tmp_path=None):
    spec = GenomeSpec([Block("u", (4, 3), 4, "layer-point", rows=(0, 2, 4))])
    return evolve.runs(
        lambda s: GA(spec, 20, 0.02, seed=s),
        onemax,
        seeds=range(6),
        max_generations=40,
        solved=lambda f: f >= 36,
        checkpoint_dir=tmp_path,
    )


def test_runs_summary_statistics(tmp_path):
    res = _batch(tmp_path / "ckpt")
    assert [r.seed for r in res.runs] == list(range(6))
    solved = [r for r in res.runs if r.solved]
    assert solved, "at least one run should solve this easy task"
    g = np.array([r.generations for r in solved], float)
    s = res.summary
    assert s["runs"] == 6 and s["solved_fraction"] == len(solved) / 6
    assert s["generations_mean"] == pytest.approx(g.mean())
    assert s["generations_median"] == pytest.approx(np.median(g))
    if len(g) > 1:
        assert s["generations_cv"] == pytest.approx(g.std(ddof=1) / g.mean())
    assert s["cv_ddof"] == 1 and s["statistics_over"] == "solved runs"
    sec = np.array([r.seconds for r in solved])
    assert s["seconds_median"] == pytest.approx(np.median(sec))
    # checkpoints of finished runs: running the batch again gives the same runs
    again = _batch(tmp_path / "ckpt")
    assert [r.best_fitness_per_generation for r in again.runs] == [r.best_fitness_per_generation for r in res.runs]
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == sorted(f"seed-{i}.json" for i in range(6))


def test_summary_edge_cases():
    r = evolve.RunResult(1, 5, 0.1, False, 3.0, [1.0] * 6, {}, 0)
    s = evolve.summarize([r])
    assert s["solved_fraction"] == 0 and s["generations_mean"] is None and s["generations_cv"] is None
    one = evolve.RunResult(2, 7, 0.2, True, 3.0, [1.0] * 8, {}, 0)
    s = evolve.summarize([r, one])
    assert s["generations_mean"] == 7 and s["generations_cv"] is None  # CV needs two solved runs


def _png_ok(path: Path) -> None:
    from matplotlib import image

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = image.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 0.01  # something was drawn


def test_report_files_and_schema(tmp_path):
    res = _batch()
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    evolve.report.write(out, res, title="test", meta={"task": "onemax"})
    assert (out / "keep.txt").read_text() == "mine"
    data = json.loads((out / "results.json").read_text())
    assert data["format"] == "vpld-hw.evolve-results/1" and data["meta"] == {"task": "onemax"}
    assert data["spec"] == res.spec.fingerprint
    for key in (
        "generations_mean",
        "generations_median",
        "generations_cv",
        "seconds_mean",
        "seconds_median",
        "seconds_cv",
        "solved_fraction",
    ):
        assert key in data["summary"]
    assert len(data["runs"]) == 6
    for run, r in zip(data["runs"], res.runs):
        assert set(run) >= {"seed", "generations", "seconds", "solved", "best_fitness", "best_fitness_per_generation", "best_genome"}
        assert run["best_fitness_per_generation"] == r.best_fitness_per_generation
        assert np.array_equal(np.array(run["best_genome"]["u"]), r.best_genome["u"])
    for name in ("fitness.png", "violin.png"):
        _png_ok(out / name)
    # the genome of results.json loads back for validation
    g = evolve.load_genome(out / "results.json", res.spec)
    best = min((r for r in res.runs if r.solved), key=lambda r: r.generations)
    assert np.array_equal(g["u"], best.best_genome["u"])
    with pytest.raises(VpldError, match="different genome spec"):
        evolve.load_genome(out / "results.json", hexapod_spec())
    # no temporary directory left beside the output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_report_failure_leaves_nothing(tmp_path):
    res = _batch()
    res.runs[2].best_fitness_per_generation = []  # makes the fitness plot fail
    with pytest.raises(IndexError):
        evolve.report.write(tmp_path / "out", res)
    assert list(tmp_path.iterdir()) == []


def test_genome_file_roundtrip_and_foreign(tmp_path):
    spec = hexapod_spec()
    g = {k: v[0] for k, v in spec.random(1, np.random.default_rng(24)).items()}
    evolve.save_genome(tmp_path / "g.json", spec, g, meta={"phase": "ground"})
    back = evolve.load_genome(tmp_path / "g.json", spec)
    assert all(np.array_equal(back[k], g[k]) for k in g)
    with pytest.raises(VpldError, match="different genome spec"):
        evolve.load_genome(tmp_path / "g.json", GenomeSpec.for_vpld(HEX, "coxa"))
    (tmp_path / "bad.json").write_text('{"runs": [{"best_genome": {"u": [[1]]}}]}')
    with pytest.raises(VpldError):
        evolve.load_genome(tmp_path / "bad.json", spec)
    with pytest.raises(VpldError, match="no such file"):
        evolve.load_genome(tmp_path / "missing.json", spec)


def test_ring_crossover_and_flat_fitness_path():
    """crossover_ring == crossover_flat on the rolled ring (same draws); a takes_flat fitness == a dict one."""
    spec = hexapod_spec()
    pop = spec.random_flat(20, np.random.default_rng(30))
    ring = np.random.default_rng(31).permutation(20)
    a = spec.crossover_ring(pop, ring, np.random.default_rng(32))
    b = spec.crossover_flat(pop[ring], pop[np.roll(ring, -1)], np.random.default_rng(32))
    assert np.array_equal(a, b)

    class Flat:
        takes_flat = True

        def __call__(self, flat):
            assert flat.dtype == np.int32 and flat.shape[1] == spec.n_genes
            return onemax(spec.unflatten(flat))

    r1 = evolve.run(GA(spec, 20, 0.02, seed=33), Flat(), max_generations=30)
    r2 = evolve.run(GA(spec, 20, 0.02, seed=33), onemax, max_generations=30)
    assert r1.best_fitness_per_generation == r2.best_fitness_per_generation
    assert r1.evaluations == r2.evaluations
