"""Character recognition A-Z (thesis 5.1): font, fitness eq. 5.1-5.4, grouping, controllers, GA, noise, CLI."""

import json
import math

import numpy as np
import pytest
from vpld_hw.tasks.charrec import noise
from vpld_hw.tasks.charrec.baseline import baseline_fitness_fn
from vpld_hw.tasks.charrec.config import load_config
from vpld_hw.tasks.charrec.controllers import make_controller
from vpld_hw.tasks.charrec.evolution import (
    evaluator_fitness,
    evolve_runs,
    fitness_fn,
    training_set,
)
from vpld_hw.tasks.charrec.fitness import (
    group,
    letter_terms,
    recognised,
    score,
    softmax,
)
from vpld_hw.tasks.charrec.font import LETTERS, inputs, letters, load_font, noisy

from vpld_hw.errors import VpldError

CFG = load_config()
X, LABELS = training_set(CFG)
KINDS = ("dvpld", "fvpld", "ann")


# ------------------------------------------------------------------ font data


def test_font_is_26_distinct_7x5_letters():
    img = letters(CFG)
    assert img.shape == (26, 7, 5) and img.dtype == np.uint8
    assert set(np.unique(img)) == {0, 1}
    flat = inputs(CFG)
    assert flat.shape == (26, 35)
    assert np.unique(flat, axis=0).shape[0] == 26
    np.testing.assert_array_equal(flat[7], img[7].ravel())  # row by row (Fig. 5-2)
    # a few dots checked by eye: A's apex, I's stem, L's foot, T's bar
    A, I, L, T = (img[LETTERS.index(c)] for c in "AILT")
    assert A[0].tolist() == [0, 1, 1, 1, 0] and A[3].tolist() == [1, 1, 1, 1, 1]
    assert I[:, 2].tolist() == [1] * 7
    assert L[6].tolist() == [1] * 5 and L[:6, 1:].sum() == 0
    assert T[0].tolist() == [1] * 5 and T[1:, 2].tolist() == [1] * 6 and T[1:].sum() == 6
    # the closest pair still differs in some pixels, so every letter can be told apart
    d = (flat[:, None, :] != flat[None, :, :]).sum(-1) + 99 * np.eye(26, dtype=int)
    assert d.min() >= 1


def test_inverted_polarity_config():
    inv = CFG.with_(lit_value=0)
    np.testing.assert_array_equal(inputs(inv), 1 - inputs(CFG))


def test_bad_font_files(tmp_path):
    text = CFG.font.read_text()
    dup = tmp_path / "dup.toml"
    dup.write_text(text.replace('B = ["####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."]',
                                'B = [".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"]'))
    with pytest.raises(VpldError, match="alike"):
        load_font(dup)
    short = tmp_path / "short.toml"
    short.write_text(text.replace('Z = ["#####", "....#"', 'Z = ["####", "....#"'))
    with pytest.raises(VpldError, match=r"letters\.Z"):
        load_font(short)
    missing = tmp_path / "missing.toml"
    missing.write_text("\n".join(line for line in text.splitlines() if not line.startswith("Q =")))
    with pytest.raises(VpldError, match="A-Z"):
        load_font(missing)


# ------------------------------------------------------------------ grouping, softmax, eq. 5.1-5.4


def test_grouping_mean_and_max_by_three():
    y = np.arange(2 * 1 * 78, dtype=np.float64).reshape(2, 1, 78) % 7
    z_mean = group(y, "mean")
    z_max = group(y, "max")
    np.testing.assert_allclose(z_mean, y.reshape(2, 1, 26, 3).mean(-1), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(z_max, y.reshape(2, 1, 26, 3).max(-1))
    bits = np.zeros((1, 1, 78), dtype=np.uint8)
    bits[0, 0, [3, 4, 5, 6]] = 1  # letter B all three, letter C one of three
    np.testing.assert_array_equal(group(bits, "mean")[0, 0, :3], [0.0, 1.0, 1 / 3])
    with pytest.raises(VpldError):
        group(y, "median")
    with pytest.raises(VpldError):
        group(y[:, :, :77], "mean")


def test_softmax_is_a_distribution_and_matches_numpy():
    rng = np.random.default_rng(3)
    z = rng.normal(scale=50, size=(3, 4, 26))
    x = softmax(z)
    np.testing.assert_allclose(x.sum(-1), 1.0, rtol=1e-12)
    ref = np.exp(z - z.max(-1, keepdims=True))
    np.testing.assert_allclose(x, ref / ref.sum(-1, keepdims=True), rtol=1e-12)
    np.testing.assert_allclose(softmax(np.zeros((1, 1, 26))), 1 / 26, rtol=1e-15)


@pytest.mark.parametrize("tie", ["first", "strict"])
def test_fitness_hand_made_outputs(tie):
    # every letter strictly on top: 26 (the optimum)
    assert score(np.eye(26)[None, :, :], LABELS, tie)[0] == 26.0
    # all outputs equal: g = 0, h = 1/26 - 26/26 for every letter; f only for A (argmax's first index)
    f_a = 0.5 if tie == "first" else 0.0
    assert score(np.zeros((1, 26, 26)), LABELS, tie)[0] == pytest.approx(f_a + 26 * (1 / 26 - 1))
    # A tied with B on top in A's row, the rest perfect: A gets g = 0.5, h = -1/26, and f only as argmax
    z = np.eye(26)
    z[0, 1] = 1.0
    assert score(z[None], LABELS, tie)[0] == pytest.approx(25 + f_a + 0.5 - 1 / 26)
    # B tied with A on top in B's row: argmax is A, so B gets no f under either rule
    z = np.eye(26)
    z[1, 0] = 1.0
    assert score(z[None], LABELS, tie)[0] == pytest.approx(25 + 0.5 - 1 / 26)
    # A's output is second best: f = 0, g = 0.5 (above 1/26), h = -1/26
    z = np.eye(26)
    z[0, 0], z[0, 5] = 1.0, 2.0
    assert score(z[None], LABELS, tie)[0] == pytest.approx(25 + 0.5 - 1 / 26)
    # A's output is the lowest of all: f = g = 0, h = 1/26 - 26/26
    z = np.eye(26)
    z[0] = 1.0
    z[0, 0] = 0.0
    assert score(z[None], LABELS, tie)[0] == pytest.approx(25 + 1 / 26 - 1)
    assert recognised(z[None], LABELS)[0].tolist() == [False] + [True] * 25
    # a tie is never a recognition, whatever eq. 5.2's reading
    z = np.eye(26)
    z[0, 1] = 1.0
    assert not recognised(z[None], LABELS)[0, 0]


@pytest.mark.parametrize("tie", ["first", "strict"])
def test_fitness_equals_the_equations_on_random_rows(tie):
    rng = np.random.default_rng(5)
    # few distinct levels, so ties (the tricky case of eq. 5.2 and 5.4) are common
    z = rng.integers(0, 4, size=(20, 26, 26)) / 3
    got = score(z, LABELS, tie)
    x = softmax(z)
    for p in range(20):
        want = sum(sum(letter_terms(x[p, i], i, tie)) for i in range(26))
        assert got[p] == pytest.approx(want, abs=1e-12)
    with pytest.raises(VpldError, match="tie"):
        score(z, LABELS, "last")


def test_fitness_bad_labels():
    with pytest.raises(VpldError):
        score(np.zeros((1, 26, 26)), np.arange(25))
    with pytest.raises(VpldError):
        score(np.zeros((1, 26, 26)), np.full(26, 26))


# ------------------------------------------------------------------ controllers and fast path


def test_search_spaces_match_the_thesis():
    # eq. 4.11 for the VPLDs, as printed in section 5.1.2
    for kind, want in (("dvpld", 1050 + math.log10(2.73)), ("fvpld", 1028 + math.log10(2.81))):
        assert make_controller(kind, CFG).spec.search_space_log10 == pytest.approx(want, abs=0.005)
    # eq. 4.34 for the ANN: S = 201 ** (1872 + 4134) as the thesis writes it (52 x 36 and 78 x 53 genes);
    # its printed result 1.02e6924 does not follow from that formula (201 ** 6006 = 9.9e13832)
    ann = make_controller("ann", CFG).spec
    assert ann.n_genes == 1872 + 4134
    assert ann.search_space_log10 == pytest.approx(6006 * math.log10(201), abs=1e-9)


def test_crossover_is_two_part_per_fab_and_per_neuron():
    for kind in KINDS:
        assert {b.crossover for b in make_controller(kind, CFG).spec} == {"fab-two-part"}


@pytest.mark.parametrize("tie", ["first", "strict"])
@pytest.mark.parametrize("kind", KINDS)
def test_fused_path_equals_evaluator_path(kind, tie):
    ctl = make_controller(kind, CFG.with_(tie=tie))
    rng = np.random.default_rng(11)
    g = ctl.spec.random(40, rng)
    fused = fitness_fn(ctl, X, LABELS)
    assert getattr(fused, "takes_flat", False)
    slow = evaluator_fitness(ctl, X, LABELS)
    np.testing.assert_array_equal(fused(g), slow(g))
    np.testing.assert_array_equal(fused(ctl.spec.flatten(g)), slow(g))
    # on noisy inputs too (other bit patterns, ties between letters)
    xs, lab = noisy(X, 3, 2, rng)
    np.testing.assert_array_equal(fitness_fn(ctl, xs[:52], lab[:52])(g), evaluator_fitness(ctl, xs[:52], lab[:52])(g))


@pytest.mark.parametrize("tie", ["first", "strict"])
@pytest.mark.parametrize("kind", ["dvpld", "fvpld"])
def test_thesis_style_baseline_equals_fast_path(kind, tie):
    ctl = make_controller(kind, CFG.with_(tie=tie))
    g = ctl.spec.random(3, np.random.default_rng(2))
    np.testing.assert_array_equal(baseline_fitness_fn(ctl, X, LABELS)(g), fitness_fn(ctl, X, LABELS)(g))


def test_ann_baseline_close_to_fast_path():
    ctl = make_controller("ann", CFG)
    g = ctl.spec.random(3, np.random.default_rng(2))
    np.testing.assert_allclose(baseline_fitness_fn(ctl, X, LABELS)(g), fitness_fn(ctl, X, LABELS)(g), atol=1e-9)


# ------------------------------------------------------------------ evolution


def test_evolution_is_deterministic_and_seed_dependent():
    ctl = make_controller("dvpld", CFG)
    a = evolve_runs(ctl, CFG, [4], max_generations=15).runs[0]
    b = evolve_runs(ctl, CFG, [4], max_generations=15).runs[0]
    c = evolve_runs(ctl, CFG, [5], max_generations=15).runs[0]
    assert a.best_fitness_per_generation == b.best_fitness_per_generation
    np.testing.assert_array_equal(a.best_genome["cbs"], b.best_genome["cbs"])
    assert a.best_fitness_per_generation != c.best_fitness_per_generation
    assert all(y >= x for x, y in zip(a.best_fitness_per_generation, a.best_fitness_per_generation[1:]))


def test_fused_and_evaluator_runs_are_identical():
    ctl = make_controller("fvpld", CFG)
    a = evolve_runs(ctl, CFG, [6], max_generations=10).runs[0]
    b = evolve_runs(ctl, CFG, [6], max_generations=10, fused=False).runs[0]
    assert a.best_fitness_per_generation == b.best_fitness_per_generation


def test_fvpld_run_recognises_all_26():
    ctl = make_controller("fvpld", CFG)
    r = evolve_runs(ctl, CFG, [1], max_generations=3000).runs[0]
    assert r.solved and r.best_fitness == 26.0
    # checked again through the evaluator, independently of the fused kernel
    batch = {k: v[None] for k, v in r.best_genome.items()}
    z = group(ctl.outputs(batch, X), "mean")
    assert recognised(z, LABELS).all()
    assert np.array_equal(np.argmax(z[0], axis=1), LABELS)


# ------------------------------------------------------------------ noise


def test_noisy_copies_flip_exactly_k_pixels():
    for k in (1, 3, 5):
        xs, lab = noisy(X, k, 7, np.random.default_rng(k))
        assert xs.shape == (26 * 7, 35) and lab.tolist() == list(range(26)) * 7
        assert ((xs != X[lab]).sum(1) == k).all()
    a = noisy(X, 2, 3, np.random.default_rng(9))[0]
    b = noisy(X, 2, 3, np.random.default_rng(9))[0]
    np.testing.assert_array_equal(a, b)
    sets = noise.noise_sets(CFG, trials=4)
    assert [s.flips for s in sets] == [1, 2, 3, 4, 5]
    again = noise.noise_sets(CFG, trials=4)
    assert all(np.array_equal(s.x, t.x) for s, t in zip(sets, again))
    assert not np.array_equal(noise.noise_sets(CFG, trials=4, seed=1)[0].x, sets[0].x)


def test_noise_accuracy_counts_recognised_samples():
    ctl = make_controller("ann", CFG)
    g = ctl.spec.random(3, np.random.default_rng(1))
    sets = noise.noise_sets(CFG, trials=3)
    acc = noise.accuracy(ctl, g, sets)
    assert acc.shape == (3, 6)
    for j, s in enumerate(sets):
        want = recognised(group(ctl.outputs(g, s.x), "max"), s.labels).mean(1)
        np.testing.assert_array_equal(acc[:, j + 1], want)
    # zero flipped pixels is the clean training set
    clean = noise.NoiseSet(0, X, LABELS)
    np.testing.assert_array_equal(noise.accuracy(ctl, g, [clean])[:, 1], acc[:, 0])
    s = noise.summary(acc, sets)
    assert s["flips"] == [1, 2, 3, 4, 5] and s["trials_per_letter"] == 3
    assert s["mean"] == pytest.approx(acc[:, 1:].mean(0).tolist())


# ------------------------------------------------------------------ bad input and CLI


def test_bad_controller_and_backend():
    with pytest.raises(VpldError, match="--controller"):
        make_controller("cnn", CFG)
    with pytest.raises(VpldError, match="architecture"):
        make_controller("dvpld", CFG, arch=__import__("vpld_hw.arch", fromlist=["resolve"]).resolve("charrec-f-52-78"))


def test_cli_bad_input_exits_2_without_output(cli, tmp_path):
    out = tmp_path / "o"
    code, _, err = cli("evolve", "charrec", "--controller", "cnn", "--out", out)
    assert code == 2 and "--controller" in err and not out.exists()
    code, _, err = cli("evolve", "charrec", "--controller", "ann", "--backend", "ehw-sim", "--out", out)
    assert code == 2 and "--backend" in err and not out.exists()
    code, _, err = cli("evolve", "charrec", "--controller", "dvpld", "--backend", "fpga", "--out", out)
    assert code == 2 and "--backend" in err and not out.exists()
    code, _, err = cli("evolve", "charrec", "--controller", "dvpld", "--arch", "charrec-f-52-78", "--out", out)
    assert code == 2 and "architecture" in err and not out.exists()
    code, _, err = cli("evolve", "charrec", "--controller", "dvpld", "--generations", "0", "--out", out)
    assert code == 2 and not out.exists()


def test_cli_short_run_then_validate(cli, tmp_path):
    out = tmp_path / "run"
    code, _, err = cli("evolve", "charrec", "--controller", "dvpld", "--runs", "2", "--seed", "3",
                            "--generations", "20", "--noise-trials", "5", "--out", out)
    assert code == 0, err
    for name in ("results.json", "fitness.png", "violin.png", "noise.png", "best_genome.json"):
        assert (out / name).stat().st_size > 0
    data = json.loads((out / "results.json").read_text())
    assert [r["seed"] for r in data["runs"]] == [3, 4]
    assert all(len(r["best_fitness_per_generation"]) == r["generations"] + 1 for r in data["runs"])
    assert data["meta"]["controller"] == "dvpld" and data["meta"]["fitness_path"] == "fused"
    nz = data["meta"]["noise"]
    assert nz["flips"] == [1, 2, 3, 4, 5] and len(nz["accuracy_per_run"]) == 2
    # the same run again gives the same results (only the timings differ)
    out2 = tmp_path / "run2"
    assert cli("evolve", "charrec", "--controller", "dvpld", "--runs", "2", "--seed", "3",
               "--generations", "20", "--noise-trials", "5", "--out", out2)[0] == 0
    again = json.loads((out2 / "results.json").read_text())
    assert [r["best_fitness_per_generation"] for r in again["runs"]] == [r["best_fitness_per_generation"] for r in data["runs"]]
    assert again["meta"]["noise"]["accuracy_per_run"] == nz["accuracy_per_run"]

    val = tmp_path / "val"
    code, _, err = cli("validate", "charrec", "--controller", "dvpld", "--genome", out / "best_genome.json",
                       "--noise-trials", "5", "--out", val)
    assert code == 0, err
    v = json.loads((val / "validation.json").read_text())
    assert v["recognised_count"] == sum(v["recognised"].values())
    # a D-VPLD genome is not an F-VPLD or ANN genome
    for wrong in ("fvpld", "ann"):
        bad = tmp_path / f"bad-{wrong}"
        code, _, err = cli("validate", "charrec", "--controller", wrong, "--genome", out / "results.json", "--out", bad)
        assert code == 2 and "spec" in err and not bad.exists()


# ------------------------------------------------------------------ sparse mutation draws


def test_sparse_mutation_has_the_per_gene_distribution():
    from vpld_hw.tasks.charrec.ga import sparse_mutate

    spec = make_controller("ann", CFG).spec
    rng = np.random.default_rng(0)
    base = spec.random_flat(50, rng)
    rate = 0.005
    changed_sites = np.zeros(base.shape, dtype=np.int64)
    counts = []
    for _ in range(40):
        out = sparse_mutate(spec, base, rate, rng)
        assert out.shape == base.shape and out.dtype == np.int32
        assert (out >= 0).all() and (out < spec.flat_limits).all()
        # a mutated gene gets a uniform new value, equal to the old one with probability 1/201
        diff = out != base
        counts.append(diff.sum())
        changed_sites += diff
    n = base.size
    expected = n * rate * (1 - 1 / 201)
    sigma = np.sqrt(n * rate * (1 - rate))
    assert abs(np.mean(counts) - expected) < 5 * sigma / np.sqrt(len(counts))
    # sites spread over all rows and over both layers' genes
    assert changed_sites.sum(1).min() > 0
    per_block = [changed_sites[:, :1872].sum() / 1872, changed_sites[:, 1872:].sum() / 4134]
    assert per_block[0] == pytest.approx(per_block[1], rel=0.25)


def test_sparse_ga_resumes_from_checkpoint_and_refuses_a_per_gene_state(tmp_path):
    from vpld_hw.tasks.charrec.evolution import make_ga

    from vpld_hw import evolve
    from vpld_hw.evolve import GA

    ctl = make_controller("dvpld", CFG)
    fn = fitness_fn(ctl, X, LABELS)
    straight = evolve.run(make_ga(ctl, CFG, 8), fn, max_generations=12)
    ck = tmp_path / "ck.json"
    evolve.run(make_ga(ctl, CFG, 8), fn, max_generations=6, checkpoint=ck, every=3)
    resumed = evolve.run(make_ga(ctl, CFG, 8), fn, max_generations=12, checkpoint=ck, every=3)
    assert resumed.best_fitness_per_generation == straight.best_fitness_per_generation
    dense = GA(ctl.spec, CFG.population, CFG.mutation_rate, 8)
    dense.tell(fn(dense.ask_flat()))
    with pytest.raises(VpldError, match="mutation"):
        make_ga(ctl, CFG, 8).load_state(dense.state_dict())
    per_gene = evolve_runs(ctl, CFG.with_(mutation_draws="per-gene"), [8], max_generations=12).runs[0]
    assert per_gene.best_fitness_per_generation != straight.best_fitness_per_generation


def test_bench_report_structure():
    from vpld_hw.tasks.charrec.bench import THESIS, run_charrec_bench

    rep, results = run_charrec_bench(quick=True, kinds=("dvpld",), seed=1)
    st = rep["dvpld"]
    assert rep["runs"] == 3 and len(st["generations_per_run"]) == 3 == len(st["cpu_seconds_per_run"])
    assert st["generations_per_run"] == [r.generations for r in results["dvpld"].runs]
    assert all(g <= 300 for g in st["generations_per_run"])
    base = st["baseline"]
    # the baseline and the project ran the same GA for the same generations
    assert base["thesis_style"]["generations"] == base["project"]["generations"] == 2
    assert base["speedup_per_generation"] == pytest.approx(
        base["thesis_style"]["seconds_per_generation"] / base["project"]["seconds_per_generation"])
    assert rep["thesis"]["dvpld"]["generations_mean"] == THESIS["dvpld"]["generations_mean"] == 930
    # fewer than 30 runs never meet the speed target
    assert rep["targets"]["dvpld_median_seconds_to_solution"]["met"] is False
    # noise accuracy per controller: every run's best genome on the seeded noisy sets (quick: 10 per letter)
    nz = st["noise"]
    assert nz["flips"] == [1, 2, 3, 4, 5] == rep["noise"]["flips"] and nz["trials_per_letter"] == 10
    assert nz["seeds"] == [1, 2, 3] and len(nz["accuracy_per_run"]) == 3
    acc = np.asarray(nz["accuracy_per_run"])
    assert acc.shape == (3, 5) and ((acc >= 0) & (acc <= 1)).all()
    assert np.allclose(nz["mean"], acc.mean(0)) and nz["min"] == acc.min(0).tolist() and nz["max"] == acc.max(0).tolist()
    ctl = make_controller("dvpld", CFG)
    best = {k: np.stack([r.best_genome[k] for r in results["dvpld"].runs]) for k in ctl.spec.names}
    sets = noise.noise_sets(CFG, trials=10, seed=CFG.noise_seed)
    want = noise.accuracy(ctl, best, sets)
    assert nz["accuracy_per_run"] == want[:, 1:].tolist() and nz["clean_accuracy_per_run"] == want[:, 0].tolist()
    other = noise.accuracy(ctl, best, noise.noise_sets(CFG, trials=10, seed=CFG.noise_seed + 1))
    assert other[:, 1:].tolist() != nz["accuracy_per_run"]  # the seed matters: a different noisy set differs


def test_letter_value_shortcut_equals_the_softmax_terms():
    """The fused kernels' per-letter value (comparisons of z where they settle it) equals
    exp_row + terms bit for bit: ties, near ties, a label at / near / far below the max."""
    from vpld_hw.tasks.charrec.fastfit import _letter_value
    from vpld_hw.tasks.charrec.fitness import exp_row, terms

    rng = np.random.default_rng(11)
    e, x = np.empty(26), np.empty(26)
    rows = []
    for _ in range(4000):
        kind = rng.integers(7)
        if kind == 0:
            z = rng.integers(0, 4, 26) / 3.0  # few levels: ties everywhere
        elif kind == 1:
            z = np.maximum(rng.normal(0, 3, 26), 0.0)  # ReLU-like, many exact zeros
        elif kind == 2:
            z = rng.normal(0, 1, 26)
            z[rng.integers(26)] = z[rng.integers(26)] + rng.choice([1e-13, -1e-13, 5e-7, 2e-6])  # near ties
        elif kind == 3:
            z = rng.uniform(0, 256, 26)
            z[rng.integers(26)] = z.max() - rng.choice([3.2581, 3.26, 3.27, 1e-7])  # around the 1/G rule
        elif kind == 4:
            z = rng.normal(0, 1, 26)
            z[rng.integers(26)] = -rng.choice([590.0, 610.0, 800.0])  # e near and below underflow
        elif kind == 5:
            z = np.full(26, rng.normal())  # all equal
        else:  # one clear maximum, the rest far below, a second letter 2.5-3.5 below it: x near 1/G
            z = rng.uniform(-60, -40, 26)
            z[rng.integers(26)] = 0.0
            z[rng.integers(26)] = -rng.uniform(2.5, 3.5)
        rows.append(z)
    for z in rows:
        for label in (int(np.argmax(z)), int(rng.integers(26))):
            for first in (True, False):
                exp_row(z, e)
                want, _ = terms(e, label, x, first)
                assert _letter_value(z, label, first, e, x) == want
            near_max = np.sort(z)[-2] - z.max()  # the second letter of kind 6, 2.5-3.5 below the max
            if -3.5 <= near_max <= -2.5:
                second = int(np.argsort(z)[-2])
                exp_row(z, e)
                assert _letter_value(z, second, True, e, x) == terms(e, second, x, True)[0]


# ------------------------------------------------------------------ chapter 6.3 / appendix A.3 variants


def _derived(tmp_path, base: str, **changes) -> str:
    """A derived architecture file, made the way a campaign's sweep makes it."""
    from vpld_hw.campaign.config import derive_arch

    name, text = derive_arch(base, changes, "test", "grid[0]")
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("variant", ["d-52-26", "f-52-26-lutd", "f-52-78-max-lutd", "ann-26-tanh", "ann-78-mean-tanh"])
def test_variants_fused_path_equals_evaluator_path(variant, tmp_path):
    from vpld_hw.arch import resolve

    arch, cfg = None, CFG
    if variant == "d-52-26":
        kind, arch, cfg = "dvpld", resolve(_derived(tmp_path, "charrec-d-52-78", layers=[52, 26])), CFG.with_(group_size=1)
    elif variant.startswith("f-"):
        kind = "fvpld"
        layers = [52, 26] if "26" in variant else [52, 78]
        arch = resolve(_derived(tmp_path, "charrec-f-52-78", layers=layers, fe_table="arith21-clamp2"))
        cfg = CFG.with_(group_size=1 if "26" in variant else 3,
                        groups={**CFG.groups, "fvpld": "max" if "max" in variant else "mean"})
    else:
        kind = "ann"
        cfg = CFG.with_(ann_activation="tanh", group_size=1 if "26" in variant else 3,
                        groups={**CFG.groups, "ann": "mean" if "mean" in variant else "max"})
    ctl = make_controller(kind, cfg, arch=arch)
    assert ctl.cfg.group_size * 26 == (ctl.arch.outputs if arch is not None else ctl.net.layers[-1])
    g = ctl.spec.random(30, np.random.default_rng(5))
    fused, slow = fitness_fn(ctl, X, LABELS), evaluator_fitness(ctl, X, LABELS)
    np.testing.assert_array_equal(fused(g), slow(g))
    if kind == "ann":
        assert ctl.net.activations == ("tanh", "relu")
        np.testing.assert_allclose(baseline_fitness_fn(ctl, X, LABELS)(g), slow(g), atol=1e-9)
    else:
        np.testing.assert_array_equal(baseline_fitness_fn(ctl, X, LABELS)(g), slow(g))


def test_cli_variants_run_and_record_their_setup(cli, tmp_path):
    a26 = _derived(tmp_path, "charrec-f-52-78", layers=[52, 26], fe_table="arith21-clamp2")
    out = tmp_path / "f26"
    code, _, err = cli("evolve", "charrec", "--controller", "fvpld", "--arch", a26, "--generations", "5",
                       "--noise-trials", "2", "--out", out)
    assert code == 0, err
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert meta["group_size"] == 1 and meta["arch"].endswith("layers_52-26.fe_table_arith21-clamp2")
    out = tmp_path / "ann"
    code, _, err = cli("evolve", "charrec", "--controller", "ann", "--hidden", "20", "--activation", "tanh",
                       "--ann-outputs", "26", "--group", "mean", "--generations", "5", "--noise-trials", "2",
                       "--out", out)
    assert code == 0, err
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert (meta["ann"], meta["activation"], meta["group"], meta["group_size"]) == ("35-20-26", "tanh", "mean", 1)
    # its genome validates with the same options, and not with the default ANN's
    val = tmp_path / "val"
    common = ("--controller", "ann", "--genome", str(out / "best_genome.json"), "--noise-trials", "2")
    assert cli("validate", "charrec", *common, "--hidden", "20", "--activation", "tanh", "--ann-outputs", "26",
               "--out", val)[0] == 0
    code, _, err = cli("validate", "charrec", *common, "--out", tmp_path / "val2")
    assert code == 2 and "spec" in err and not (tmp_path / "val2").exists()


@pytest.mark.parametrize("args, field", [
    (("--controller", "dvpld", "--hidden", "8"), "--hidden"),
    (("--controller", "fvpld", "--activation", "tanh"), "--activation"),
    (("--controller", "ann", "--ann-outputs", "27"), "--ann-outputs"),
    (("--controller", "ann", "--activation", "swish"), "--activation"),
    (("--controller", "ann", "--hidden", "0"), "--hidden"),
    (("--controller", "dvpld", "--group", "median"), "--group"),
])
def test_cli_bad_variant_options_exit_2(cli, tmp_path, args, field):
    out = tmp_path / "o"
    code, _, err = cli("evolve", "charrec", *args, "--generations", "2", "--out", out)
    assert code == 2 and field in err and not out.exists()


def test_cli_arch_outputs_must_be_a_multiple_of_26(cli, tmp_path):
    bad = _derived(tmp_path, "charrec-d-52-78", layers=[52, 25])
    out = tmp_path / "o"
    code, _, err = cli("evolve", "charrec", "--controller", "dvpld", "--arch", bad, "--generations", "2", "--out", out)
    assert code == 2 and "--arch" in err and "multiple of 26" in err and not out.exists()
