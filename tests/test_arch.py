"""Architecture descriptions: the thesis's figures, the CBS layout, and bad input."""

import math
import tomllib

import pytest

from vpld_hw.arch import Architecture, load, resolve, shipped
from vpld_hw.errors import VpldError

EXPECTED_SHIPPED = {
    "example-8-5",
    "hexapod-5-5",
    "hexapod-10-5",
    "hexapod-20-5",
    "hexapod-8-8-8-8-5",
    "nav2wd-oa-d",
    "nav2wd-lf-d",
    "nav2wd-oalf-d",
    "nav2wd-oa-f",
    "nav2wd-lf-f",
    "nav2wd-oalf-f",
    "charrec-d-52-78",
    "charrec-f-52-78",
    "melanoma-d-16-9",
    "melanoma-f-16-3",
}


def test_every_thesis_architecture_is_shipped():
    assert set(shipped()) == EXPECTED_SHIPPED


@pytest.mark.parametrize("name", sorted(EXPECTED_SHIPPED))
def test_shipped_architecture_matches_its_thesis_figures(name):
    path = shipped()[name]
    arch = load(path)
    assert arch.name == path.stem
    thesis = arch.thesis
    if "cbs_bits" in thesis:
        assert arch.cbs_bits == thesis["cbs_bits"]
    if "search_space" in thesis:
        # the thesis prints three significant figures, sometimes truncated
        # (5-5: 1.298e53 printed 1.29e53), so compare the mantissa to 1 %
        mant, exp = thesis["search_space"].split("e")
        expected_log = math.log10(float(mant)) + int(exp)
        assert abs(arch.search_space_log10 - expected_log) < math.log10(1.01)


def test_thesis_cbs_sizes():
    hexapod = resolve("hexapod-5-5")
    assert hexapod.cbs_bits == 190
    assert hexapod.fab_bits == (21, 17)  # Fig. 4-8, 4-9
    assert hexapod.mux_bits == (4, 3) and hexapod.fe_bits == 5
    example = resolve("example-8-5")
    assert example.cbs_bits == 253
    assert example.fab_bits == (21, 17)  # section 3.4


def test_search_space_is_eq_4_11():
    a = resolve("hexapod-5-5")
    expected = 20 * math.log10(16) + 5 * math.log10(32) + 20 * math.log10(5) + 5 * math.log10(32)
    assert a.search_space_log10 == pytest.approx(expected, rel=1e-12)
    assert a.search_space == "1.30e53"
    m = resolve("melanoma-d-16-9")  # (128^64)(21^16)(16^36)(21^9)
    assert m.search_space_log10 == pytest.approx(64 * math.log10(128) + 25 * math.log10(21) + 36 * math.log10(16))


def test_field_layout_is_contiguous_in_documented_order():
    a = resolve("hexapod-5-5")
    f = a.fields
    assert len(f) == a.n_fabs * (a.muxes + 1)
    assert f[0].name == "L1.F0.mux0" and f[0].offset == 0 and f[0].width == 4
    assert f[4].name == "L1.F0.fe" and f[4].offset == 16 and f[4].width == 5
    assert f[5].name == "L1.F1.mux0" and f[5].offset == 21
    l2 = next(x for x in f if x.layer == 1)
    assert l2.name == "L2.F0.mux0" and l2.offset == 5 * 21 and l2.width == 3 and l2.limit == 5
    offset = 0
    for x in f:
        assert x.offset == offset
        offset += x.width
    assert offset == a.cbs_bits
    assert a.field_offsets.shape == (10, 5) and a.field_limits[5, 0] == 5 and a.field_limits[5, 4] == 32


def test_python_build_equals_toml(tmp_path):
    p = tmp_path / "h.toml"
    p.write_text(
        '[vpld]\nname = "hexapod-5-5"\ninputs = 16\nlayers = [5, 5]\nfe_table = "logic32"\n'
        'datatype = "digital"\nmuxes = 4\n'
    )
    from_file = load(p)
    built = Architecture.build("hexapod-5-5", 16, [5, 5], "logic32")
    assert from_file == built and from_file.hash == resolve("hexapod-5-5").hash
    assert built.cbs_bits == 190


def test_hash_covers_semantics_only():
    a = Architecture.build("a", 16, [5, 5], "logic32", description="one")
    b = Architecture.build("b", 16, [5, 5], "logic32", description="two")
    assert a.hash == b.hash and a != b
    assert Architecture.build("a", 16, [5, 4], "logic32").hash != a.hash
    assert Architecture.build("a", 16, [5, 5], "logic21").hash != a.hash
    assert len(a.hash) == 64 and a.hash32 == int(a.hash[:8], 16)


def test_inline_fe_table(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text(
        '[vpld]\nname = "tiny"\ninputs = 3\nlayers = [2, 1]\n'
        '[vpld.fe_table]\nname = "and-or"\nfunctions = ["A&B", "A|B", "A^B"]\n'
    )
    a = load(p)
    assert (a.muxes, a.table.size, a.fe_bits, a.mux_bits) == (2, 3, 2, (2, 1))
    assert a.cbs_bits == 2 * (2 * 2 + 2) + 1 * (2 * 1 + 2)


def test_single_signal_layers_have_zero_width_mux_fields():
    a = Architecture.build("one", 1, [1, 1], "logic32")
    assert a.mux_bits == (0, 0) and a.cbs_bits == 10


def test_summary_keys(tmp_path):
    s = resolve("example-8-5").summary()
    for key in ("name", "inputs", "outputs", "layers", "field_widths", "cbs_bits", "search_space_log10"):
        assert key in s
    assert s["outputs"] == 5 and s["field_widths"][1]["mux_bits"] == 3


GOOD = {"name": "t", "inputs": 16, "layers": [5, 5], "fe_table": "logic32", "datatype": "digital", "muxes": 4}


def _toml(v: dict, extra: str = "") -> str:
    lines = ["[vpld]"]
    for k, val in v.items():
        lines.append(f"{k} = {val!r}".replace("'", '"').replace("True", "true").replace("False", "false"))
    return "\n".join(lines) + "\n" + extra


BAD = [
    ("malformed", "[vpld\nname = 1\n", "invalid TOML"),
    ("unknown top-level key", _toml(GOOD, "[hardwre]\nx = 1\n"), "hardwre: unknown key"),
    ("unknown vpld key", _toml({**GOOD, "muxs": 4}), "vpld.muxs: unknown key (did you mean 'muxes'?)"),
    ("missing name", _toml({k: v for k, v in GOOD.items() if k != "name"}), "vpld.name: missing key"),
    ("bad name", _toml({**GOOD, "name": "5 5"}), "vpld.name = '5 5'"),
    ("zero inputs", _toml({**GOOD, "inputs": 0}), "vpld.inputs = 0: expected a positive integer"),
    ("string inputs", _toml({**GOOD, "inputs": "16"}), "vpld.inputs = '16'"),
    ("bool inputs", _toml({**GOOD, "inputs": True}), "vpld.inputs = True"),
    ("empty layers", _toml({**GOOD, "layers": []}), "vpld.layers = []: expected a non-empty list"),
    ("zero layer", _toml({**GOOD, "layers": [5, 0]}), "vpld.layers[1] = 0: expected a positive integer (the FABs in layer 2)"),
    ("negative layer", _toml({**GOOD, "layers": [-5]}), "vpld.layers[0] = -5"),
    ("float layer", _toml({**GOOD, "layers": [5, 2.5]}), "vpld.layers[1] = 2.5"),
    ("unknown table", _toml({**GOOD, "fe_table": "logic64"}), "vpld.fe_table = 'logic64': unknown FE table"),
    ("muxes do not fit", _toml({**GOOD, "muxes": 3}), "vpld.muxes = 3: expected 4, the arity of FE table 'logic32'"),
    ("fixed datatype", _toml({**GOOD, "datatype": "fixed"}), "datatype 'float' with [hardware] qformat"),
    ("datatype mismatch", _toml({**GOOD, "datatype": "float"}), "vpld.datatype = 'float': FE table 'logic32' is digital"),
    ("bad inline", _toml({k: v for k, v in GOOD.items() if k != "fe_table"}, '[vpld.fe_table]\nfunctions = ["A &"]\n'),
     "vpld.fe_table.functions[0] = 'A &': unexpected end"),
    ("no vpld", "[thesis]\ncbs_bits = 1\n", "vpld: missing [vpld] section"),
    ("unknown thesis key", _toml(GOOD, "[thesis]\nbits = 1\n"), "thesis.bits: unknown key"),
    ("unknown hardware key", _toml(GOOD, "[hardware]\npipe = 1\n"), "hardware.pipe: unknown key"),
    ("bad pipeline", _toml(GOOD, '[hardware]\npipeline = "deep"\n'),
     "hardware.pipeline = 'deep': expected 'combinational' or 'layer'"),
    ("qformat on digital", _toml(GOOD, '[hardware]\nqformat = "Q4.11"\n'), "hardware.qformat = 'Q4.11': a digital VPLD"),
    ("bad qformat", _toml({**GOOD, "fe_table": "arith21-relu", "datatype": "float"}, '[hardware]\nqformat = "Q20.20"\n'),
     "hardware.qformat = 'Q20.20': expected 'Qm.n'"),
    ("read stages 3", _toml(GOOD, "[hardware]\nread_stages = 3\n"), "hardware.read_stages = 3: expected 0, 1 or 2"),
    ("read stages bool", _toml(GOOD, "[hardware]\nread_stages = true\n"), "hardware.read_stages = True: expected 0, 1 or 2"),
    ("write stages 2", _toml(GOOD, "[hardware]\nwrite_stages = 2\n"), "hardware.write_stages = 2: expected 0 or 1"),
    ("write stages str", _toml(GOOD, '[hardware]\nwrite_stages = "1"\n'), "hardware.write_stages = '1': expected 0 or 1"),
]


@pytest.mark.parametrize("case, text, message", BAD, ids=[b[0] for b in BAD])
def test_bad_architecture_files(tmp_path, case, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(VpldError) as err:
        load(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: "), msg
    assert message in msg, msg
    assert "\n" not in msg


def test_good_baseline_of_bad_cases_loads(tmp_path):
    # the BAD cases above are GOOD with one thing wrong; GOOD itself must load
    p = tmp_path / "good.toml"
    p.write_text(_toml(GOOD))
    assert tomllib.loads(p.read_text())["vpld"]["muxes"] == 4
    assert load(p).cbs_bits == 190


def test_resolve_unknown_name():
    with pytest.raises(VpldError) as err:
        resolve("hexapod-5-6")
    assert "architecture = 'hexapod-5-6'" in str(err.value) and "hexapod-5-5" in str(err.value)


def test_missing_file():
    with pytest.raises(VpldError) as err:
        resolve("no/such/arch.toml")
    assert "no/such/arch.toml: no such file" in str(err.value)


def test_hardware_options_and_identity():
    base = dict(name="hw", inputs=8, layers=[4, 2], fe_table="arith21-clamp2")
    a = Architecture.build(**base)
    assert (a.hardware.pipeline, a.hardware.qformat, a.hardware.word_bits) == ("layer", "Q4.11", 16)
    assert a.latency == 2
    b = Architecture.build(**base, hardware={"pipeline": "combinational", "qformat": "Q3.12"})
    assert b.latency == 0 and b.hardware.word_bits == 16
    # same function (CBS files stay valid), different hardware identity
    assert a.hash == b.hash and a.hw_hash != b.hw_hash
    d = Architecture.build("hd", 8, [4, 2], "logic21")
    assert d.hardware.word_bits == 1 and d.hardware.qformat is None
    # a staged write: another hardware identity, the same function and LATENCY; absent when 0
    c = Architecture.build(**base, hardware={"write_stages": 1})
    assert c.hash == a.hash and c.hw_hash != a.hw_hash and c.latency == a.latency
    assert Architecture.build(**base, hardware={"write_stages": 0}).hw_hash == a.hw_hash
