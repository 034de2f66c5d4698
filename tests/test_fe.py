"""FE expressions and the built-in tables (thesis tables 3-1, 4-1, 4-18, 5-1, 5-2, 5-10)."""

import math

import numpy as np
import pytest

from vpld_hw.errors import VpldError
from vpld_hw.fe import OUTPUT_FUNCTIONS, builtin_tables, get_table, parse, table_from_spec, truth_table
from vpld_hw.soft.reference import fe_functions

A, B, C, D = (("var", i) for i in range(4))


@pytest.mark.parametrize(
    "text, tree",
    [
        ("A|B&C", ("or", A, ("and", B, C))),
        ("A^B|C", ("or", ("xor", A, B), C)),
        ("A&B^C", ("xor", ("and", A, B), C)),
        ("!A&B", ("and", ("not", A), B)),
        ("!(A&B)", ("not", ("and", A, B))),
        ("A&B&C", ("and", ("and", A, B), C)),
        ("A+B*C", ("add", A, ("mul", B, C))),
        ("-A*B", ("mul", ("neg", A), B)),
        ("A-B-C", ("sub", ("sub", A, B), C)),
        (" ( A + B ) * ( C - D ) ", ("mul", ("add", A, B), ("sub", C, D))),
        ("2*A", ("mul", ("const", 2), A)),
        ("0.5+A", ("add", ("const", 0.5), A)),
    ],
)
def test_parse_precedence_and_associativity(text, tree):
    assert parse(text) == tree


@pytest.mark.parametrize("text", ["", "A&&B", "A&(B", "A&B)", "X", "AB", "A $ B", "&A", "A!"])
def test_parse_rejects_malformed_expressions(text):
    with pytest.raises(VpldError) as err:
        parse(text, "functions[3]")
    assert "functions[3]" in str(err.value)


def test_builtin_table_names_and_sizes():
    tables = builtin_tables()
    assert {n: t.size for n, t in tables.items()} == {
        "logic32": 32,
        "logic21": 21,
        "logic31": 31,
        "arith21-clamp2": 21,
        "arith21-relu": 21,
        "arith21-sigmoid": 21,
    }
    for t in tables.values():
        assert t.arity == 4
    assert [tables[n].output for n in ("arith21-clamp2", "arith21-relu", "arith21-sigmoid")] == ["clamp2", "relu", "sigmoid"]
    assert {t.datatype for n, t in tables.items() if n.startswith("logic")} == {"digital"}
    assert {t.datatype for n, t in tables.items() if n.startswith("arith")} == {"float"}


def test_truth_tables_by_hand():
    # bit m of a truth table is f(A=m&1, B=m>>1&1, C=m>>2&1, D=m>>3&1)
    tt = builtin_tables()["logic32"].truth_tables()
    assert tt[:4] == [0xAAAA, 0xCCCC, 0xF0F0, 0xFF00]  # A, B, C, D
    assert tt[4:8] == [0x5555, 0x3333, 0x0F0F, 0x00FF]  # !A .. !D
    assert tt[8] == 0x8000  # A&B&C&D
    assert tt[9] == 0x7FFF  # !(A&B&C&D)
    assert tt[10] == 0xFFFE  # A|B|C|D
    assert tt[11] == 0x0001  # !(A|B|C|D)
    assert tt[31] == 0x8888 ^ 0xFFF0  # (A&B)^(C|D)


def test_thesis_table_relations():
    t = builtin_tables()
    # table 4-1 (32 functions) contains every function of table 3-1 (21)
    assert set(t["logic21"].truth_tables()) <= set(t["logic32"].truth_tables())
    # table 5-1 prints functions 19-21 again as 28-30; kept as printed
    l31 = t["logic31"].truth_tables()
    assert l31[19:22] == l31[28:31]
    # the three arithmetic tables share one function list
    assert t["arith21-clamp2"].functions == t["arith21-relu"].functions == t["arith21-sigmoid"].functions
    assert t["arith21-relu"].functions[0] == "(A+B)*(C-D)" and t["arith21-relu"].functions[20] == "(A*D)-(B*C)"


def test_python_functions_agree_with_truth_tables():
    for name in ("logic32", "logic21", "logic31"):
        table = builtin_tables()[name]
        for fn, tt in zip(fe_functions(table), table.truth_tables()):
            for m in range(16):
                assert fn(m & 1, m >> 1 & 1, m >> 2 & 1, m >> 3 & 1) == (tt >> m) & 1


def _out(name, v, dtype=float):
    F = float if dtype is float else np.float32
    ns = {"_T": F, "_F64": float, "_exp": lambda x: math.exp(x) if x < 700 else math.inf, "v": F(v)}
    return eval(OUTPUT_FUNCTIONS[name].template, ns)


def test_output_functions():
    assert [_out("clamp2", v) for v in (3.0, -5.0, 1.5, 2.0, -2.0)] == [2.0, -2.0, 1.5, 2.0, -2.0]
    assert math.isnan(_out("clamp2", math.nan))
    assert [_out("relu", v) for v in (-1.0, 0.0, 2.5)] == [0.0, 0.0, 2.5]
    assert _out("relu", math.nan) == 0.0
    assert _out("sigmoid", 0.0) == 0.5
    assert _out("sigmoid", -1000.0) == 0.0
    assert isinstance(_out("sigmoid", 1.0, np.float32), np.float32)


def test_arith_functions_evaluate_as_printed():
    f = fe_functions(get_table("arith21-clamp2"))
    a, b, c, d = 0.5, 0.25, -0.75, 0.125
    assert f[0](a, b, c, d) == (a + b) * (c - d)
    assert f[3](a, b, c, d) == a * b * c * d
    assert f[11](a, b, c, d) == -a + b + c + d
    assert f[20](a, b, c, d) == a * d - b * c
    assert f[1](1.0, 1.0, 1.0, 1.0) == 2.0  # clamped
    r = fe_functions(get_table("arith21-relu"))
    assert r[2](1.0, 1.0, 1.0, 1.0) == 0.0  # -(A+B+C+D) through ReLU
    s = fe_functions(get_table("arith21-sigmoid"))
    assert s[8](0.5, 0.5, 0.5, 0.5) == 0.5  # (A+B)-(C+D) = 0


def test_inline_table_infers_datatype_and_arity():
    t = table_from_spec({"functions": ["A&B", "A|B", "!A"]}, name="t")
    assert (t.datatype, t.arity, t.size) == ("digital", 2, 3)
    assert t.truth_tables() == [0b1000, 0b1110, 0b0101]
    f = table_from_spec({"functions": ["A*2", "A-B+C"], "output": "relu"}, name="f")
    assert (f.datatype, f.arity) == ("float", 3)
    assert table_from_spec({"functions": ["A"], "arity": 3}, name="w").arity == 3


@pytest.mark.parametrize(
    "spec, field",
    [
        ({"functions": ["A&B", "A+B"]}, "functions"),
        ({"functions": ["A&2"]}, "functions"),
        ({"functions": ["A&B"], "output": "relu"}, "output"),
        ({"functions": ["A+B"], "output": "tanh"}, "output"),
        ({"functions": ["A&C"], "arity": 2}, "arity"),
        ({"functions": ["A&B"], "arity": 9}, "arity"),
        ({"functions": []}, "functions"),
        ({"functions": "logic32"}, "functions"),
        ({"functions": ["A&B"], "colour": 1}, "colour"),
        ({"functions": ["A&B"], "datatype": "float"}, "functions"),
    ],
)
def test_inline_table_errors_name_the_field(spec, field):
    with pytest.raises(VpldError) as err:
        table_from_spec(spec, name="t", source="x.toml", prefix="vpld.fe_table.")
    msg = str(err.value)
    assert msg.startswith("x.toml: ") and f"vpld.fe_table.{field}" in msg


def test_table_hash_ignores_spelling_but_not_meaning():
    a = table_from_spec({"functions": ["(A&B)", "A | B"]}, name="a")
    b = table_from_spec({"functions": ["A&B", "(A)|(B)"]}, name="b")
    c = table_from_spec({"functions": ["A&B", "A^B"]}, name="c")
    assert a.hash == b.hash != c.hash


def test_unknown_table_lists_the_builtins():
    with pytest.raises(VpldError) as err:
        get_table("logic64", source="a.toml", field="vpld.fe_table")
    assert "a.toml: vpld.fe_table = 'logic64'" in str(err.value) and "logic32" in str(err.value)


def test_truth_table_of_constants():
    assert truth_table(parse("A|1"), 1) == 0b11
    assert truth_table(parse("A&0"), 1) == 0
