"""The vpld-hw command: outputs, and bad input (exit 2, one line, nothing written)."""

import json

import numpy as np
import pytest

from vpld_hw.arch import resolve
from vpld_hw.cbs import CBS
from vpld_hw.soft import compile


def test_arch_show_json(cli):
    code, out, _ = cli("arch", "show", "hexapod-5-5", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["name"] == "hexapod-5-5" and d["inputs"] == 16 and d["outputs"] == 5 and d["layers"] == [5, 5]
    assert d["cbs_bits"] == 190 and d["search_space_log10"] == pytest.approx(53.113, abs=1e-3)
    assert [(w["mux_bits"], w["fe_bits"], w["fab_bits"]) for w in d["field_widths"]] == [(4, 5, 21), (3, 5, 17)]


def test_arch_show_text_and_list(cli):
    code, out, _ = cli("arch", "show", "example-8-5")
    assert code == 0 and "CBS bits: 253" in out
    assert "EHW: pipeline layer; LATENCY 2 clocks, 1 clock(s) per vector" in " ".join(out.split())
    code, out, _ = cli("arch", "show", "charrec-d-52-78")  # folded, a register per FE, the CBS mirror
    assert "fe_stages 1, fold 26; LATENCY 8 clocks, 8 clock(s) per vector; CBS read back (AXI, Avalon) from a " \
           "LUT-RAM mirror" in " ".join(out.split())
    code, out, _ = cli("arch", "show", "charrec-f-52-78")  # and a staged register-file read
    assert "Q8.7, fe_stages 8, fold 1, read_stages 2, write_stages 1, replicate 8; LATENCY 147 clocks" in " ".join(out.split())
    code, out, _ = cli("arch", "list", "--json")
    assert code == 0 and len(json.loads(out)) == 15


def test_random_cbs_is_seeded(cli, tmp_path):
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    assert cli("random-cbs", "hexapod-5-5", "--seed", "7", "--out", a)[0] == 0
    assert cli("random-cbs", "hexapod-5-5", "--seed", "7", "--out", b)[0] == 0
    assert cli("random-cbs", "hexapod-5-5", "--seed", "8", "--out", c)[0] == 0
    assert a.read_text() == b.read_text() != c.read_text()
    data = json.loads(a.read_text())
    assert data["arch"] == "hexapod-5-5" and len(data["layers"]) == 2 and len(data["layers"][0][0]) == 5


def test_outputs_make_their_missing_parent_directories(cli, tmp_path):
    """`--out out/x/cbs.json` on a fresh clone: the parents are made, as users expect."""
    out = tmp_path / "new" / "deeper" / "cbs.json"
    assert cli("random-cbs", "hexapod-5-5", "--seed", "1", "--out", out)[0] == 0
    assert json.loads(out.read_text())["arch"] == "hexapod-5-5"
    code, _, err = cli("evolve", "example", "--runs", "1", "--generations", "1", "--no-plots", "--out",
                       tmp_path / "runs" / "ex")
    assert code == 0 and (tmp_path / "runs" / "ex" / "results.json").is_file()
    # a parent that is a file: a clear error naming the option, nothing written
    (tmp_path / "afile").write_text("x")
    code, _, err = cli("random-cbs", "hexapod-5-5", "--seed", "1", "--out", tmp_path / "afile" / "cbs.json")
    assert code == 2 and "--out" in err and "afile" in err
    assert (tmp_path / "afile").read_text() == "x"
    # bad input after the path check leaves no directory behind
    code, _, err = cli("random-cbs", "no-such-arch", "--seed", "1", "--out", tmp_path / "never" / "cbs.json")
    assert code == 2 and not (tmp_path / "never").exists()


@pytest.mark.parametrize("name, suffix", [("hexapod-5-5", ".npy"), ("example-8-5", ".csv"), ("nav2wd-oa-f", ".npy")])
def test_eval_matches_the_library(cli, tmp_path, name, suffix):
    arch = resolve(name)
    cbs_path = tmp_path / "cbs.json"
    assert cli("random-cbs", name, "--seed", "3", "--out", cbs_path)[0] == 0
    rng = np.random.default_rng(0)
    x = rng.integers(0, 2, (50, arch.inputs)) if arch.datatype == "digital" else rng.random((50, arch.inputs))
    xin, yout = tmp_path / f"x{suffix}", tmp_path / f"y{suffix}"
    if suffix == ".npy":
        np.save(xin, x)
    else:
        np.savetxt(xin, x, fmt="%d", delimiter=",")
    code, _, err = cli("eval", name, "--cbs", cbs_path, "--inputs", xin, "--out", yout)
    assert code == 0, err
    y = np.load(yout) if suffix == ".npy" else np.loadtxt(yout, delimiter=",", ndmin=2)
    cfg = CBS.from_json(arch, json.loads(cbs_path.read_text()))
    expect = compile(arch).evaluate(cfg.flat, x)[0]
    assert y.shape == (50, arch.outputs)
    np.testing.assert_array_equal(y, expect)


def test_cbs_pack_unpack_round_trip(cli, tmp_path):
    a, p, b = tmp_path / "a.json", tmp_path / "p.json", tmp_path / "b.json"
    cli("random-cbs", "charrec-d-52-78", "--seed", "1", "--out", a)
    assert cli("cbs", "pack", "charrec-d-52-78", a, "--out", p)[0] == 0
    packed = json.loads(p.read_text())
    assert packed["bits"] == 3770 and len(packed["hex"]) == 943
    assert cli("cbs", "unpack", "charrec-d-52-78", p, "--out", b)[0] == 0
    assert json.loads(a.read_text()) == json.loads(b.read_text())
    # eval accepts the packed form too
    x = tmp_path / "x.npy"
    np.save(x, np.ones((2, 35), dtype=np.uint8))
    assert cli("eval", "charrec-d-52-78", "--cbs", p, "--inputs", x, "--out", tmp_path / "y.npy")[0] == 0


def _setup(tmp_path, cli):
    cbs = tmp_path / "cbs.json"
    cli("random-cbs", "hexapod-5-5", "--seed", "1", "--out", cbs)
    x = tmp_path / "x.npy"
    np.save(x, np.zeros((4, 16), dtype=np.uint8))
    return cbs, x


def _bad(tmp_path, cli, args, message):
    out = tmp_path / "y.npy"
    code, stdout, err = cli(*args)
    assert code == 2, (code, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and message in lines[-1], err
    assert not out.exists()
    return lines[-1]


def test_eval_bad_inputs(cli, tmp_path):
    cbs, x = _setup(tmp_path, cli)
    out = tmp_path / "y.npy"
    wide = tmp_path / "wide.npy"
    np.save(wide, np.zeros((4, 15)))
    line = _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", cbs, "--inputs", wide, "--out", out], "inputs.shape = (4, 15)")
    assert str(wide) in line and "expected [N, 16]" in line
    two = tmp_path / "two.npy"
    np.save(two, np.full((4, 16), 2))
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", cbs, "--inputs", two, "--out", out], "inputs[0][0] = 2: a digital VPLD takes bits: expected 0 or 1")
    junk = tmp_path / "junk.npy"
    junk.write_bytes(b"not an array")
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", cbs, "--inputs", junk, "--out", out], "cannot read array")
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", cbs, "--inputs", x, "--out", out, "--dtype", "float32"], "--dtype = 'float32'")
    (tmp_path / "no").write_text("a file")  # missing parents are made (issue 18); a parent that is a file is bad
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", cbs, "--inputs", x, "--out", tmp_path / "no" / "y.npy"], "--out")
    _bad(tmp_path, cli, ["eval", "hexapod-5-6", "--cbs", cbs, "--inputs", x, "--out", out], "architecture = 'hexapod-5-6'")


def test_eval_bad_cbs(cli, tmp_path):
    _, x = _setup(tmp_path, cli)
    out = tmp_path / "y.npy"
    bad = tmp_path / "bad.json"
    layers = [[[0, 0, 0, 0, 0]] * 5, [[6, 0, 0, 0, 0]] + [[0, 0, 0, 0, 0]] * 4]
    bad.write_text(json.dumps({"layers": layers}))
    line = _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", bad, "--inputs", x, "--out", out], "layers[1][0][0] = 6")
    assert "expected 0..4" in line and str(bad) in line
    # --raw accepts the unused code (it reads the constant 0, as the hardware would)
    assert cli("eval", "hexapod-5-5", "--cbs", bad, "--inputs", x, "--out", out, "--raw")[0] == 0
    out.unlink()
    bad.write_text(json.dumps({"layers": layers[:1]}))
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", bad, "--inputs", x, "--out", out], "layers = 1: expected a list of 2 layers")
    bad.write_text(json.dumps({"layers": [[[0, 0, 0, 0]] * 5, layers[1]]}))
    _bad(tmp_path, cli, ["eval", "hexapod-5-5", "--cbs", bad, "--inputs", x, "--out", out], "layers[0][0] = [0, 0, 0, 0]")


def test_bad_architecture_file_via_cli(cli, tmp_path):
    p = tmp_path / "a.toml"
    p.write_text('[vpld]\nname = "a"\ninputs = 16\nlayers = [5, 0]\nfe_table = "logic32"\n')
    code, _, err = cli("arch", "show", p)
    assert code == 2 and f"{p}: vpld.layers[1] = 0" in err and len(err.strip().splitlines()) == 1
    out = tmp_path / "c.json"
    code, _, err = cli("random-cbs", p, "--seed", "1", "--out", out)
    assert code == 2 and not out.exists()


@pytest.mark.parametrize("seed", ["-1", "x"])
def test_bad_seed(cli, tmp_path, seed):
    out = tmp_path / "c.json"
    code, _, err = cli("random-cbs", "hexapod-5-5", "--seed", seed, "--out", out)
    assert code == 2 and "--seed" in err and "non-negative integer" in err and not out.exists()


def test_fe_show_markdown_is_the_documentation(cli, repo):
    docs = (repo / "docs" / "fe_tables.md").read_text()
    from vpld_hw.fe import builtin_tables

    for name in builtin_tables():
        code, out, _ = cli("fe", "show", name, "--markdown")
        assert code == 0 and out in docs, f"docs/fe_tables.md is out of date for {name}: regenerate it"


def test_fe_show_and_list(cli):
    code, out, _ = cli("fe", "show", "logic32")
    assert code == 0 and "31  (A&B)^(C|D)   truth table 0x7778" in out
    code, out, _ = cli("fe", "list", "--json")
    assert json.loads(out)["arith21-sigmoid"]["output"] == "sigmoid"
    code, _, err = cli("fe", "show", "logic64")
    assert code == 2 and "table = 'logic64'" in err


def test_console_script_help(script, tmp_path):
    r = script("--help", cwd=tmp_path)
    assert r.returncode == 0 and "arch" in r.stdout and "bench" in r.stdout
    for sub in (["arch", "show"], ["eval"], ["random-cbs"], ["bench", "soft"], ["cbs", "pack"], ["fe", "show"]):
        r = script(*sub, "--help", cwd=tmp_path)
        assert r.returncode == 0 and "usage" in r.stdout, sub


def test_long_work_prints_plain_progress_lines_where_no_terminal_shows_a_bar(monkeypatch, tmp_path, capsys):
    """Output to a file (a nohup log, CI): the bars cannot be drawn, so a line on stderr now and then
    (here every update: the interval set to 0) says how far the command is; stdout is unchanged."""
    from vpld_hw.cli import common, main

    assert main(["evolve", "example", "--runs", "2", "--generations", "3", "--no-plots", "--out",
                 str(tmp_path / "quiet")]) == 0
    quiet = capsys.readouterr()
    first = [x for x in quiet.err.splitlines() if x.startswith("example example-8-5")]
    # every 30 s by default: in a 1 s command the first update only
    assert len(first) == 1 and " 0/2 run 1/2 seed 0 gen 0" in first[0], quiet.err
    monkeypatch.setattr(common, "PLAIN_PROGRESS_EVERY_S", 0.0)
    assert main(["evolve", "example", "--runs", "2", "--generations", "3", "--no-plots", "--out",
                 str(tmp_path / "o")]) == 0
    cap = capsys.readouterr()
    lines = [x for x in cap.err.splitlines() if x.startswith("example example-8-5")]
    assert len(lines) > 4 and any("run 2/2 seed 1 gen 2" in x for x in lines), cap.err
    assert cap.out.replace(str(tmp_path / "o"), "") == quiet.out.replace(str(tmp_path / "quiet"), "")
    with common.status(common.console(), "proving") as spin:  # the spinners' stand-in
        spin.update("proving: step 2")
    assert capsys.readouterr().err.splitlines() == ["proving", "proving: step 2"]
