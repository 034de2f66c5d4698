"""CBS files, the packed bit vector, and out-of-range codes."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vpld_hw import cbs as cbs_mod
from vpld_hw.arch import Architecture, resolve
from vpld_hw.cbs import CBS, check_configs, random_population
from vpld_hw.errors import VpldError

HEX = resolve("hexapod-5-5")


def test_json_round_trip(tmp_path):
    c = CBS.random(HEX, np.random.default_rng(3))
    p = tmp_path / "c.json"
    p.write_text(json.dumps(c.to_json()))
    back = cbs_mod.load(HEX, p)
    assert back == c
    assert [layer.shape for layer in back.layers] == [(5, 5), (5, 5)]


def test_thesis_array_form():
    layers = [[[0, 1, 2, 3, 8]] * 5, [[0, 1, 2, 3, 31]] * 5]
    c = CBS.from_layers(HEX, layers)
    assert c.flat.shape == (10, 5) and c.flat[9, 4] == 31
    assert c.to_json()["layers"] == layers


def test_packed_bit_order_is_as_documented():
    flat = np.zeros((10, 5), dtype=np.int64)
    flat[0, 0] = 1  # layer 1 FAB 0 mux 0 -> bit 0
    assert CBS.from_flat(HEX, flat).pack() == 1
    flat[0, 0] = 0
    flat[0, 4] = 1  # layer 1 FAB 0 FE -> bit 16 (after four 4-bit mux fields)
    assert CBS.from_flat(HEX, flat).pack() == 1 << 16
    flat[0, 4] = 0
    flat[5, 0] = 4  # layer 2 FAB 0 mux 0 starts at bit 5*21 = 105; value 4 sets bit 107
    c = CBS.from_flat(HEX, flat)
    assert c.pack() == 1 << 107
    assert c.words() == [0, 0, 0, 1 << (107 - 96), 0, 0]  # 190 bits -> six 32-bit words
    assert c.to_packed_json()["hex"] == f"{1 << 107:048x}"


@st.composite
def arch_and_raw_config(draw):
    inputs = draw(st.integers(1, 40))
    layers = draw(st.lists(st.integers(1, 9), min_size=1, max_size=4))
    table = draw(st.sampled_from(["logic32", "logic21", "logic31", "arith21-relu"]))
    arch = Architecture.build("p", inputs, layers, table)
    cap = arch.field_capacity
    seed = draw(st.integers(0, 2**32 - 1))
    flat = np.random.default_rng(seed).integers(0, cap, size=cap.shape)
    return arch, flat


@given(arch_and_raw_config())
def test_pack_unpack_is_lossless(case):
    arch, flat = case
    c = CBS.from_flat(arch, flat, strict=False)
    value = c.pack()
    assert value >> arch.cbs_bits == 0
    assert CBS.unpack(arch, value) == c
    assert CBS.from_words(arch, c.words()) == c
    assert CBS.from_words(arch, c.words(8), 8) == c
    assert CBS.from_packed_json(arch, c.to_packed_json(), strict=False) == c


def test_every_bit_pattern_unpacks():
    # any 190-bit word is a state the hardware can hold
    assert CBS.unpack(HEX, (1 << 190) - 1).flat.max() == 31
    with pytest.raises(VpldError):
        CBS.unpack(HEX, 1 << 190)


def test_strict_rejects_out_of_range_codes_that_raw_accepts():
    ex = resolve("example-8-5")  # 21 functions in a 5-bit field; layer 2 muxes: 8 signals, 3 bits
    flat = np.zeros((13, 5), dtype=np.int64)
    flat[0, 4] = 25
    with pytest.raises(VpldError) as err:
        CBS.from_flat(ex, flat)
    assert "layer 1 FAB 0 FE out of range" in str(err.value) and "expected 0..20" in str(err.value)
    assert CBS.from_flat(ex, flat, strict=False).flat[0, 4] == 25
    assert not CBS.from_flat(ex, flat, strict=False).is_strict()
    flat[0, 4] = 32  # does not fit 5 bits: an error even for the hardware's view
    with pytest.raises(VpldError) as err:
        CBS.from_flat(ex, flat, strict=False)
    assert "what a 5-bit field holds" in str(err.value)


@pytest.mark.parametrize(
    "layers, field, expected",
    [
        ([[[0, 0, 0, 0, 0]] * 5], "layers = 1", "a list of 2 layers"),
        ([[[0, 0, 0, 0, 0]] * 4, [[0, 0, 0, 0, 0]] * 5], "layers[0] = 4", "5 FAB rows"),
        ([[[0, 0, 0, 0, 0]] * 5, [[0, 0, 0, 0]] * 5], "layers[1][0] = [0, 0, 0, 0]", "[m0, m1, m2, m3, fe]"),
        ([[[0, 0, 0, 0, 0]] * 5, [[0, 0, 0, 0.5, 0]] * 5], "layers[1][0][3] = 0.5", "an integer"),
        ([[[0, 0, 0, True, 0]] * 5, [[0, 0, 0, 0, 0]] * 5], "layers[0][0][3] = True", "an integer"),
        ([[[0, 0, 0, 0, 0]] * 5, [[0, 0, 0, 0, 0]] * 4 + [[0, 0, -1, 0, 0]]], "layers[1][4][2] = -1", "0..4"),
        ([[[0, 0, 0, 0, 0]] * 5, [[0, 5, 0, 0, 0]] + [[0, 0, 0, 0, 0]] * 4], "layers[1][0][1] = 5", "0..4"),
        ([[[16, 0, 0, 0, 0]] * 5, [[0, 0, 0, 0, 0]] * 5], "layers[0][0][0] = 16", "0..15"),
    ],
)
def test_bad_cbs_files_name_the_field(tmp_path, layers, field, expected):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"layers": layers}))
    with pytest.raises(VpldError) as err:
        cbs_mod.load(HEX, p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: {field}"), msg
    assert expected in msg


def test_cbs_file_errors(tmp_path):
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(VpldError, match="invalid JSON"):
        cbs_mod.load(HEX, p)
    p.write_text(json.dumps({"layer": []}))
    with pytest.raises(VpldError, match="layer: unknown key"):
        cbs_mod.load(HEX, p)
    other = CBS.random(resolve("hexapod-10-5"), np.random.default_rng(0)).to_json()
    other["layers"] = CBS.random(HEX, np.random.default_rng(0)).to_json()["layers"]
    p.write_text(json.dumps(other))
    with pytest.raises(VpldError, match="made for another architecture"):
        cbs_mod.load(HEX, p)
    with pytest.raises(VpldError, match="no such file"):
        cbs_mod.load(HEX, tmp_path / "missing.json")
    packed = CBS.random(HEX, np.random.default_rng(0)).to_packed_json()
    p.write_text(json.dumps({**packed, "bits": 189}))
    with pytest.raises(VpldError, match="bits = 189: expected 190"):
        cbs_mod.load(HEX, p)
    p.write_text(json.dumps({**packed, "hex": "xyz"}))
    with pytest.raises(VpldError, match="hex = 'xyz'"):
        cbs_mod.load(HEX, p)


def test_random_population_is_seeded_and_in_range():
    a = random_population(HEX, 50, np.random.default_rng(7))
    b = random_population(HEX, 50, np.random.default_rng(7))
    assert np.array_equal(a, b) and a.dtype == np.int32
    assert not np.array_equal(a, random_population(HEX, 50, np.random.default_rng(8)))
    assert np.all(a < HEX.field_limits) and np.all(a >= 0)
    # every layer-2 mux value 0..4 and every FE code 0..31 occurs
    assert set(np.unique(a[:, 5:, :4])) == set(range(5))
    assert set(np.unique(a[:, :, 4])) == set(range(32))


def test_check_configs_shapes():
    with pytest.raises(VpldError, match=r"configs.shape = \(10, 4\)"):
        check_configs(HEX, np.zeros((10, 4), dtype=int))
    with pytest.raises(VpldError, match="configs.dtype"):
        check_configs(HEX, np.full((10, 5), 0.5))
    assert check_configs(HEX, np.zeros((3, 10, 5))).dtype == np.int32
    with pytest.raises(VpldError, match=r"configs\[2\]\[7\]\[4\]"):
        bad = np.zeros((3, 10, 5), dtype=int)
        bad[2, 7, 4] = 40
        check_configs(HEX, bad, strict=False)
