"""The fast evaluators equal the thesis-style oracle, bit for bit."""

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vpld_hw.arch import Architecture, resolve
from vpld_hw.cbs import CBS, random_population
from vpld_hw.errors import VpldError
from vpld_hw.soft import ReferenceVPLD, compile, pack_samples, unpack_samples

DIGITAL = ["logic32", "logic21", "logic31"]
FLOAT = ["arith21-clamp2", "arith21-relu", "arith21-sigmoid"]


def raw_population(arch, n, rng):
    """Configurations drawn over everything a field can hold, out-of-range codes included."""
    return rng.integers(0, arch.field_capacity, size=(n, *arch.field_capacity.shape)).astype(np.int32)


def inputs_for(arch, n, rng, scale=1.0):
    if arch.datatype == "digital":
        return rng.integers(0, 2, (n, arch.inputs), dtype=np.uint8)
    return (rng.random((n, arch.inputs)) * 2 - 1) * scale


@st.composite
def cases(draw, tables, max_samples=150):
    inputs = draw(st.integers(1, 70))
    layers = draw(st.lists(st.integers(1, 12), min_size=1, max_size=4))
    arch = Architecture.build("h", inputs, layers, draw(st.sampled_from(tables)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    configs = raw_population(arch, draw(st.integers(1, 4)), rng)
    x = inputs_for(arch, draw(st.integers(1, max_samples)), rng, scale=draw(st.sampled_from([0.5, 1.0, 3.0])))
    return arch, configs, x


@given(cases(DIGITAL))
def test_dvpld_equals_oracle(case):
    arch, configs, x = case
    fast = compile(arch).evaluate(configs, x)
    assert fast.dtype == np.uint8 and fast.shape == (configs.shape[0], x.shape[0], arch.outputs)
    np.testing.assert_array_equal(fast, ReferenceVPLD(arch).evaluate(configs, x))


@given(cases(FLOAT, max_samples=40), st.sampled_from([np.float64, np.float32]))
def test_fvpld_equals_oracle_bit_for_bit(case, dtype):
    arch, configs, x = case
    fast = compile(arch, dtype).evaluate(configs, x)
    ref = ReferenceVPLD(arch, dtype).evaluate(configs, x)
    assert fast.dtype == dtype
    # exact equality (NaN == NaN): same operations, same order, same rounding
    np.testing.assert_array_equal(fast, ref)


@pytest.mark.parametrize("n", [1, 26, 63, 64, 65, 127, 128, 129, 300])
def test_dvpld_across_word_boundaries(n):
    # <= 64 samples run the truth-table kernel, more the generated switch kernel
    arch = resolve("charrec-d-52-78")
    rng = np.random.default_rng(n)
    configs = raw_population(arch, 3, rng)
    x = inputs_for(arch, n, rng)
    np.testing.assert_array_equal(compile(arch).evaluate(configs, x), ReferenceVPLD(arch).evaluate(configs, x))


def test_both_digital_kernels_agree_on_packed_words():
    arch = resolve("hexapod-8-8-8-8-5")
    soft = compile(arch)
    rng = np.random.default_rng(5)
    configs = raw_population(arch, 20, rng)
    rows = pack_samples(inputs_for(arch, 64, rng))  # one word: the truth-table kernel
    lut = soft.evaluate_words(configs, rows)
    switch = np.empty_like(lut)
    soft._kernels.run_words(configs, soft.fab_src, soft.layer_start, rows, switch)
    np.testing.assert_array_equal(lut, switch)


@pytest.mark.parametrize("name", ["hexapod-5-5", "nav2wd-oa-f", "melanoma-f-16-3"])
def test_unit_and_evaluate_one_equal_batch(name):
    arch = resolve(name)
    soft = compile(arch)
    rng = np.random.default_rng(1)
    configs = raw_population(arch, 5, rng)
    x = inputs_for(arch, 40, rng)
    batch = soft.evaluate(configs, x)
    for p in range(5):
        unit = soft.unit(configs[p])
        out = np.empty(arch.outputs, dtype=soft.dtype)
        for n in range(40):
            assert unit(x[n], out) is out
            np.testing.assert_array_equal(out, batch[p, n])
        np.testing.assert_array_equal(soft.evaluate_one(CBS.from_flat(arch, configs[p], strict=False), x[3]), batch[p, 3])


def test_unchecked_path_equals_checked():
    arch = resolve("example-8-5")
    soft = compile(arch)
    rng = np.random.default_rng(2)
    configs = raw_population(arch, 10, rng)
    x = inputs_for(arch, 30, rng)
    np.testing.assert_array_equal(soft.evaluate(configs, x, check=False), soft.evaluate(configs, x))


def test_hand_built_and_tree():
    # example 8-5, table 3-1: function 1 is A&B&C&D.
    arch = resolve("example-8-5")
    flat = np.zeros((13, 5), dtype=np.int64)
    flat[0] = [0, 1, 2, 3, 1]  # L1 FAB 0 = x0 & x1 & x2 & x3
    flat[8] = [0, 0, 0, 0, 1]  # L2 FAB 0 = L1F0 & L1F0 & L1F0 & L1F0
    flat[9] = [0, 0, 0, 0, 4]  # L2 FAB 1 = !(L1F0 | ...) = NOT of it
    x = np.array([list(bits) + [0] * 12 for bits in itertools.product([0, 1], repeat=4)], dtype=np.uint8)
    y = compile(arch).evaluate(flat, x)[0]
    expect = x[:, :4].all(axis=1).astype(np.uint8)
    np.testing.assert_array_equal(y[:, 0], expect)
    np.testing.assert_array_equal(y[:, 1], 1 - expect)


def test_hand_built_float_clamp():
    arch = resolve("nav2wd-lf-f")  # 4 inputs, 16-1, clamp +-2
    flat = np.zeros((17, 5), dtype=np.int64)
    flat[0] = [0, 1, 2, 3, 1]  # f(A+B+C+D) of the four inputs
    flat[16] = [0, 0, 0, 0, 1]  # f(4 * L1F0)
    y = compile(arch).evaluate(flat, np.array([[0.25, 0.25, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(y[0, :, 0], [2.0, 0.4, 2.0])


def test_out_of_range_mux_reads_zero():
    arch = resolve("hexapod-5-5")  # layer 2 muxes choose from 5 signals with 3 bits: codes 5..7 unused
    soft = compile(arch)
    flat = np.zeros((10, 5), dtype=np.int64)
    flat[:5] = [15, 15, 15, 15, 4]  # every L1 FAB = !x15 -> 1 when x15 = 0
    x = np.zeros((1, 16), dtype=np.uint8)
    for code, expected in [(0, 1), (4, 1), (5, 0), (6, 0), (7, 0)]:
        flat[5] = [code, 0, 0, 0, 0]  # L2 FAB 0 = A
        assert soft.evaluate(flat, x)[0, 0, 0] == expected
        assert ReferenceVPLD(arch).evaluate(flat, x)[0, 0, 0] == expected


def test_out_of_range_fe_outputs_zero():
    ex = resolve("example-8-5")  # 21 functions, codes 21..31 unused
    flat = np.zeros((13, 5), dtype=np.int64)
    flat[:8, 4] = 2  # L1: !(A&B&C&D) of x0 = 1 for x0 = 0
    flat[8:, 4] = 25
    x = np.zeros((3, 16), dtype=np.uint8)
    assert compile(ex).evaluate(flat, x).max() == 0
    flat[8:, 4] = 1
    assert compile(ex).evaluate(flat, x).min() == 1
    # float: the constant 0.0, not f(0) (which is 0.5 for the sigmoid)
    mel = resolve("melanoma-f-16-3")
    flat = np.zeros((19, 5), dtype=np.int64)
    flat[16:, 4] = 30
    y = compile(mel).evaluate(flat, np.full((2, 16), 0.5))
    assert np.all(y == 0.0)
    flat[16:, 4] = 8  # f((A+B)-(C+D)) = sigmoid(0)
    assert np.all(compile(mel).evaluate(flat, np.full((2, 16), 0.5)) == 0.5)


def test_custom_tables_of_other_arities():
    two = Architecture.build("two", 5, [4, 3], {"functions": ["A&B", "A|B", "A^B", "!A"]})
    five = Architecture.build("five", 9, [6, 2], {"functions": ["(A&B&C)|(D^E)", "!(A|E)", "A^B^C^D^E"]})
    const = Architecture.build("const", 3, [4, 2], {"functions": ["2*A-0.5", "A*B+1", "-(A-C)"], "output": "clamp2"})
    rng = np.random.default_rng(4)
    for arch in (two, five, const):
        configs = raw_population(arch, 6, rng)
        for n in (7, 64, 100):
            x = inputs_for(arch, n, rng)
            np.testing.assert_array_equal(compile(arch).evaluate(configs, x), ReferenceVPLD(arch).evaluate(configs, x))


def test_bit_packing_round_trip():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 2, (130, 7), dtype=np.uint8)
    rows = pack_samples(x)
    assert rows.shape == (7, 3) and rows.dtype == np.uint64
    assert (int(rows[2, 1]) >> 5) & 1 == x[64 + 5, 2]
    np.testing.assert_array_equal(unpack_samples(rows[None], 130)[0], x)


def test_input_validation():
    arch = resolve("hexapod-5-5")
    soft = compile(arch)
    configs = random_population(arch, 1, np.random.default_rng(0))
    with pytest.raises(VpldError, match=r"inputs.shape = \(3, 15\): expected \[N, 16\]"):
        soft.evaluate(configs, np.zeros((3, 15)))
    bad = np.zeros((3, 16))
    bad[2, 7] = 2
    with pytest.raises(VpldError, match=r"inputs\[2\]\[7\] = 2.0: .*expected 0 or 1"):
        soft.evaluate(configs, bad)
    f = compile(resolve("nav2wd-oa-f"))
    x = np.zeros((2, 8))
    x[1, 3] = np.nan
    with pytest.raises(VpldError, match=r"inputs\[1\]\[3\] = nan: expected a finite number"):
        f.evaluate(random_population(f.arch, 1, np.random.default_rng(0)), x)
    with pytest.raises(VpldError, match="configs.shape"):
        soft.evaluate(np.zeros((2, 9, 5), dtype=int), np.zeros((1, 16)))


def test_float_dtypes():
    arch = resolve("nav2wd-oa-f")
    with pytest.raises(ValueError):
        compile(arch, np.float16)
    with pytest.raises(ValueError):
        compile(resolve("hexapod-5-5"), np.float32)
    assert compile(arch).dtype == np.float64
