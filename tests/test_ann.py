"""The ANN baseline (vpld_hw.ann): genome layout, quantisation, numba batch evaluation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vpld_hw import evolve
from vpld_hw.ann import ANN, GENE_LIMIT, genes_to_values, values_to_genes
from vpld_hw.errors import VpldError
from vpld_hw.evolve import GA


def numpy_forward(net: ANN, genomes: dict, x: np.ndarray) -> np.ndarray:
    """Plain numpy forward pass, written from the thesis's neuron (weights . inputs + bias, act)."""
    acts = {
        "linear": lambda v: v,
        "tanh": np.tanh,
        "relu": lambda v: np.maximum(v, 0.0),
        "sigmoid": lambda v: 1.0 / (1.0 + np.exp(-v)),
    }
    P = genomes[net.block_names[0]].shape[0]
    h = np.broadcast_to(x, (P, *x.shape[-2:])) if x.ndim == 2 else x
    for i, name in enumerate(net.block_names):
        w = (genomes[name].astype(np.float64) - 100) / 100
        weights, bias = w[:, :, :-1], w[:, :, -1]
        h = acts[net.activations[i]](np.einsum("psi,pji->psj", h, weights) + bias[:, None, :])
    return h * net.output_scale


def test_thesis_hexapod_ann_layout():
    net = ANN.parse("2-2-3", "tanh", output_scale=15.0)
    assert (net.inputs, net.layers, net.outputs) == (2, (2, 3), 3)
    # Fig. 4-25 / eq. 4.34: hidden layer 2x3, output layer 3x3, 201 values per gene
    assert net.shapes == ((2, 3), (3, 3))
    assert 3.52e34 < 10**net.search_space_log10 < 3.54e34
    spec = net.spec()
    assert spec.names == ("ann.L1", "ann.L2")
    assert all(int(b.limits.max()) == int(b.limits.min()) == GENE_LIMIT for b in spec)
    assert spec.search_space_log10 == pytest.approx(net.search_space_log10)
    assert str(net) == "2-2-3"


def test_gene_values():
    assert genes_to_values([0, 100, 200, 101, 1]).tolist() == [-1.0, 0.0, 1.0, 0.01, -0.99]
    g = np.arange(GENE_LIMIT)
    assert np.array_equal(values_to_genes(genes_to_values(g)), g)
    assert values_to_genes([-3.0, 2.0, 0.004, 0.006]).tolist() == [0, 200, 100, 101]


@pytest.mark.parametrize(
    "inputs, layers, acts, scale",
    [
        (2, (2, 3), "tanh", 15.0),
        (3, (5, 4, 2), ("relu", "sigmoid", "linear"), 1.0),
        (16, (16, 3), ("tanh", "sigmoid"), 2.5),
        (1, (1,), "relu", -1.0),
    ],
)
def test_numba_matches_numpy(inputs, layers, acts, scale):
    net = ANN(inputs, layers, acts, output_scale=scale)
    rng = np.random.default_rng(inputs * 10 + len(layers))
    g = net.spec().random(37, rng)
    x = rng.uniform(-3, 3, size=(11, inputs))
    y = net.evaluate(g, x)
    assert y.shape == (37, 11, net.outputs) and y.dtype == np.float64
    np.testing.assert_allclose(y, numpy_forward(net, g, x), rtol=1e-12, atol=1e-12)
    # per-genome inputs [P, N, inputs]
    xp = rng.uniform(-3, 3, size=(37, 5, inputs))
    np.testing.assert_allclose(net.evaluate(g, xp), numpy_forward(net, g, xp), rtol=1e-12, atol=1e-12)
    # one genome
    one = {k: v[4] for k, v in g.items()}
    np.testing.assert_allclose(net.evaluate_one(one, x), y[4], rtol=0, atol=0)


def test_known_values():
    # one neuron, weights 0.5, -0.25, bias 0.1: y = 15 tanh(0.5 a - 0.25 b + 0.1)
    net = ANN(2, (1,), "tanh", output_scale=15.0)
    g = {"ann.L1": np.array([[[150, 75, 110]]])}
    x = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.9]])
    want = 15 * np.tanh(0.5 * x[:, 0] - 0.25 * x[:, 1] + 0.1)
    np.testing.assert_allclose(net.evaluate(g, x)[0, :, 0], want, rtol=1e-14)
    relu = ANN(2, (1,), "relu")
    assert relu.evaluate(g, np.array([[-1.0, 1.0]]))[0, 0, 0] == 0.0
    sig = ANN(2, (1,), "sigmoid")
    assert sig.evaluate({"ann.L1": np.array([[[100, 100, 100]]])}, np.zeros((1, 2)))[0, 0, 0] == 0.5


def test_decode():
    net = ANN(2, (2, 1), "tanh")
    g = {"ann.L1": np.array([[0, 200, 100], [150, 50, 101]]), "ann.L2": np.array([[120, 80, 0]])}
    (w1, b1), (w2, b2) = net.decode(g)
    assert w1.tolist() == [[-1.0, 1.0], [0.5, -0.5]] and b1.tolist() == [0.0, 0.01]
    assert w2.tolist() == [[0.2, -0.2]] and b2.tolist() == [-1.0]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"inputs": 0, "layers": (2,)}, "inputs"),
        ({"inputs": 2, "layers": ()}, "layers"),
        ({"inputs": 2, "layers": (2, 0)}, "layers"),
        ({"inputs": 2, "layers": (2, 3), "activations": ("tanh",)}, "activations"),
        ({"inputs": 2, "layers": (2,), "activations": "softsign"}, "activations[0]"),
        ({"inputs": 2, "layers": (2,), "output_scale": float("inf")}, "output_scale"),
    ],
)
def test_bad_network(kwargs, field):
    with pytest.raises(VpldError) as err:
        ANN(**kwargs)
    assert err.value.field == field


def test_bad_parse():
    with pytest.raises(VpldError, match="2-2-3"):
        ANN.parse("two-2-3")
    with pytest.raises(VpldError):
        ANN.parse("5")


def test_bad_evaluation_input():
    net = ANN(2, (2, 3), "tanh")
    g = net.spec().random(4, np.random.default_rng(0))
    with pytest.raises(VpldError, match="inputs.shape"):
        net.evaluate(g, np.zeros((5, 3)))
    with pytest.raises(VpldError, match="inputs.shape"):
        net.evaluate(g, np.zeros((3, 5, 2)))
    with pytest.raises(VpldError, match="finite"):
        net.evaluate(g, np.full((5, 2), np.nan))
    bad = {k: v.copy() for k, v in g.items()}
    bad["ann.L2"][1, 2, 0] = 201
    with pytest.raises(VpldError) as err:
        net.evaluate(bad, np.zeros((5, 2)))
    assert err.value.field == "ann.L2[1, 2, 0]"
    with pytest.raises(VpldError, match="missing block"):
        net.evaluate({"ann.L1": g["ann.L1"]}, np.zeros((5, 2)))


@pytest.mark.parametrize("crossover", ["layer-point", "neuron", "fab-two-part"])
def test_ga_evolves_an_ann(crossover):
    # XOR-like target with tanh: the same integer GA evolves the ANN genome
    net = ANN(2, (3, 1), "tanh", name="xor")
    x = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
    target = np.array([-1.0, 1.0, 1.0, -1.0])

    def error(genomes):
        return ((net.evaluate(genomes, x, check=False)[:, :, 0] - target) ** 2).sum(1)

    spec = net.spec(crossover)
    res = evolve.run(GA(spec, 60, 0.02, seed=3, maximize=False), error, max_generations=150)
    h = res.best_fitness_per_generation
    assert h[-1] < 0.5 * h[0]
    assert all(b <= a for a, b in itertools.pairwise(h))
    y = net.evaluate_one(res.best_genome, x)[:, 0]
    assert ((y - target) ** 2).sum() == pytest.approx(res.best_fitness)


# ---------------------------------------------------------------- the project's tanh


def _libm_tanh(xs):
    import math

    from numba import njit

    @njit
    def run(xs, out):
        for i in range(xs.shape[0]):
            out[i] = math.tanh(xs[i])

    out = np.empty_like(xs)
    run(xs, out)
    return out


def _own_tanh_loop(xs):
    """vpld_hw.ann.tanh in a compiled loop (vectorised by LLVM)."""
    from numba import njit

    from vpld_hw.ann import tanh

    @njit
    def run(xs, out):
        for i in range(xs.shape[0]):
            out[i] = tanh(xs[i])

    out = np.empty_like(xs)
    run(xs, out)
    return out


def test_tanh_is_within_4_ulp_of_the_c_library_everywhere():
    xs = np.concatenate([np.linspace(-21.0, 21.0, 2_000_001), np.geomspace(1e-300, 1.0, 200_000),
                         -np.geomspace(1e-300, 1.0, 200_000), np.random.default_rng(3).normal(0, 2, 500_000)])
    got, want = _own_tanh_loop(xs), _libm_tanh(xs)
    ulp = np.abs(got - want) / np.spacing(np.abs(want))
    assert ulp.max() <= 4.0, (ulp.max(), xs[np.argmax(ulp)])
    assert np.mean(got == want) > 0.8  # mostly the correctly rounded value itself
    assert np.array_equal(_own_tanh_loop(-xs), -got)  # odd, bit for bit
    assert np.all(np.abs(got) <= 1.0)


def test_tanh_special_values_and_saturation():
    from vpld_hw.ann import tanh

    assert tanh(0.0) == 0.0 and not np.signbit(tanh(0.0)) and np.signbit(tanh(-0.0))
    assert tanh(np.inf) == 1.0 and tanh(-np.inf) == -1.0 and np.isnan(tanh(np.nan))
    assert tanh(19.07) == 1.0 and tanh(1e308) == 1.0 and tanh(-40.0) == -1.0
    assert tanh(5e-324) == 5e-324  # the smallest subnormal: tanh x = x
    xs = np.linspace(0.0, 19.5, 1_000_001)
    assert np.all(np.diff(_own_tanh_loop(xs)) >= 0.0)  # monotone on a fine grid, up to saturation


def test_tanh_same_bits_scalar_vectorised_and_on_every_machine():
    """The compiled loop (vector code) and single calls give the same bits, and the bits are
    this function's own (no C library in them): pinned at a few points."""
    from vpld_hw.ann import tanh

    xs = np.random.default_rng(11).normal(0, 3, 4_001)
    assert np.array_equal(_own_tanh_loop(xs), np.array([tanh(v) for v in xs]))
    pins = {1e-9: "0x1.12e0be826d695p-30", 0.1: "0x1.983d7795f413ap-4", 0.5: "0x1.d9353d7568af3p-2",
            1.0: "0x1.85efab514f394p-1", 3.7: "0x1.ff5fdc948488cp-1", 10.0: "0x1.ffffffdc96f35p-1"}
    assert {v: tanh(v).hex() for v in pins} == pins
