"""The timing, communication and energy model: platform files, the model's arithmetic, bad input,
the driver's bus profile against the co-simulated EHW's counts, the calibration and the comparison."""

from __future__ import annotations

import json
import math
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from vpld_hw.tasks.hexapod.baseline import baseline_ann_fitness_fn, baseline_score_fn
from vpld_hw.tasks.hexapod.config import load_config
from vpld_hw.tasks.hexapod.controllers import make_controller, resolve_arch
from vpld_hw.tasks.hexapod.encoding import vpld_inputs
from vpld_hw.tasks.hexapod.evolution import evolve_leg, fitness_fn, phase_start

from vpld_hw.backends import open_evaluator
from vpld_hw.cli import main
from vpld_hw.errors import VpldError
from vpld_hw.timing import DEPLOYMENTS, Implementation, load_platforms, model_run
from vpld_hw.tasks.hexapod.thesis import TIMING as THESIS
from vpld_hw.timing.calibrate import calibrate, synth_counts
from vpld_hw.timing.workload import PROFILE_BUSES, bus_profile

CFG = load_config()
HAVE_CXX = shutil.which("g++") is not None and shutil.which("make") is not None


def _shipped(tmp_path: Path) -> Path:
    d = tmp_path / "platforms"
    d.mkdir()
    for f in resources.files("vpld_hw.platforms").iterdir():
        if f.name.endswith(".toml"):
            (d / f.name).write_text(f.read_text(encoding="utf-8"), encoding="utf-8")
    return d


def test_shipped_platforms_every_figure_has_a_source():
    ps = load_platforms()
    assert {"de10-nano", "de0-nano", "raspberry-pi4", "pc-i7-11700k", "serial-115200", "this-machine"} <= set(ps)
    for p in ps.values():
        for key, f in p.figures.items():
            assert f.basis in ("source", "assumption") and f.note.strip(), (p.name, key)
    assert ps["pc-i7-11700k"].speed.value == 1.0
    assert ps["raspberry-pi4"].speed.value == pytest.approx(0.75 / 6.95, rel=1e-3)
    # the A9's speed derives from the Pi's by clock x DMIPS/MHz
    assert ps["de10-nano"].speed.value == pytest.approx(ps["raspberry-pi4"].speed.value * 925 * 2.5 / (1500 * 4.7))
    assert ps["de10-nano"].get("power.watts") == 1.3 and ps["raspberry-pi4"].get("power.watts") == 12.3


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace('watts = { value = 12.3,', 'wattz = { value = 12.3,'), "timing.power.watts"),
    (lambda t: t.replace('value = 12.3,', 'value = -12.3,'), "timing.power.watts.value"),
    (lambda t: t.replace('source = "thesis, power section: about 12.3 W under high computational load"', 'note = "x"'),
     "timing.power.watts"),
    (lambda t: t.replace('kind = "host"', 'kind = "toaster"'), "timing.kind"),
    (lambda t: t.replace('value = 12.3,', 'value = "a lot",'), "timing.power.watts.value"),
])
def test_bad_platform_file_names_the_field(tmp_path, capsys, edit, field):
    d = _shipped(tmp_path)
    f = d / "raspberry_pi4.toml"
    f.write_text(edit(f.read_text(encoding="utf-8")), encoding="utf-8")
    with pytest.raises(VpldError) as err:
        load_platforms(d)
    assert field in str(err.value) and "raspberry_pi4.toml" in str(err.value)
    assert main(["timing", "platforms", "--platforms", str(d)]) == 2
    assert field in capsys.readouterr().err


def test_speed_relative_to_an_unknown_platform(tmp_path):
    d = _shipped(tmp_path)
    f = d / "de10_nano.toml"
    f.write_text(f.read_text(encoding="utf-8").replace('relative_to = "raspberry-pi4"', 'relative_to = "abacus"'))
    with pytest.raises(VpldError, match="relative_to"):
        load_platforms(d)


# ----------------------------------------------------------------------------- the model's arithmetic

IMPL = Implementation("test", soft_individual_s=2e-6, task_individual_s=1e-6, step_s=10e-6, access_s=1e-6)
COUNTS = {"generations": 10, "individuals": 700, "configs": 2100, "vpld_evaluations": 21000, "sim_steps": 7000,
          "ga_seconds": 0.01}


def _profiles():
    x = vpld_inputs("ground", 10)
    arch = resolve_arch("5-5")
    return {b: bus_profile(arch, b, x) for b in PROFILE_BUSES}


def test_model_arithmetic_by_hand():
    ps, prof = load_platforms(), _profiles()
    cpa = {"axi": 4.0, "avalon": 3.0, "pio": 2.0}
    pi = model_run(COUNTS, "vpld-pi", ps, IMPL, prof, cpa)
    s = ps["raspberry-pi4"].speed.value
    assert pi["seconds"] == pytest.approx((0.01 + 700 * 2e-6) / s)
    assert pi["joules"] == pytest.approx(pi["seconds"] * 12.3)
    assert pi["propagation_delay_s"] == pytest.approx(10e-6 / s)
    pc = model_run(COUNTS, "vpld-pc", ps, IMPL, prof, cpa)
    assert pc["joules_max"] == pytest.approx(pc["seconds"] * 190) and pc["joules"] == pytest.approx(pc["seconds"] * 125)
    # DE10 over the bus: every access = the driver's access time on the A9 + the bridge
    p = prof["axi"]
    assert (p.config_writes, p.config_reads, p.vector_writes, p.vector_reads) == (7, 1, 1, 1)  # 6 CBS words + CONTROL
    de10 = model_run(COUNTS, "ehw-de10", ps, IMPL, prof, cpa)
    sa = ps["de10-nano"].speed.value
    n_acc = 2100 * 8 + 21000 * 2
    assert de10["parts_seconds"]["bus"] == pytest.approx(n_acc * (1e-6 / sa + 120e-9))
    assert de10["parts_seconds"]["compute"] == pytest.approx((0.01 + 700 * 1e-6) / sa)
    assert de10["parts_seconds"]["fabric"] == pytest.approx((n_acc * 4.0 + 21000 * 2) / 50e6)
    # serial: a command byte + 24 CBS bytes per configuration, (1 + 2) bytes in and 1 out per vector, 8N1
    ser = model_run(COUNTS, "ehw-serial", ps, IMPL, prof, cpa)
    assert ser["parts_seconds"]["link"] == pytest.approx((2100 * 25 + 21000 * 4) * 10 / 115200)
    assert ser["watts"] == pytest.approx(125 + 0.5)
    assert sum(ser["parts_seconds"].values()) == pytest.approx(ser["seconds"])
    # vpld-hw's UART bridge: the measured frame bytes, the longer direction; the bridge makes the accesses
    u = prof["uart"]
    uart = model_run(COUNTS, "ehw-uart", ps, IMPL, prof, cpa)
    out_b = 2100 * u.config_bytes_out + 21000 * u.vector_bytes_out
    in_b = 2100 * u.config_bytes_in + 21000 * u.vector_bytes_in
    assert out_b > in_b and uart["parts_seconds"]["link"] == pytest.approx(out_b * 10 / 115200)
    assert uart["parts_seconds"]["bus"] == pytest.approx(n_acc * 1e-6)  # the PC's driver, at this machine's speed 1
    assert uart["parts_seconds"]["fabric"] == pytest.approx((n_acc + 21000 * 2) / 25e6)
    assert uart["watts"] == pytest.approx(125 + 0.5)


def test_uart_profile_counts_the_protocol_bytes():
    """Per vector: one input word written (op header 4 + data 4) and one output word read (header 4 out,
    data 4 back), plus each frame's share of seq, flags, CRC and END; per configuration the 6 CBS
    words and CONTROL (and the COMMITS read back)."""
    u = _profiles()["uart"]
    assert (u.vector_writes, u.vector_reads, u.config_writes) == (1, 1, 7)
    assert 12 <= u.vector_bytes_out < 14 and 4 <= u.vector_bytes_in < 5
    assert 7 * 4 + 4 <= u.config_bytes_out < 7 * 4 + 4 * 7 + 12 and u.config_bytes_in >= 4


@pytest.mark.parametrize("key, value", [("generations", None), ("ga_seconds", -1.0), ("individuals", 5),
                                        ("vpld_evaluations", 10)])
def test_counts_that_do_not_match_a_run(key, value):
    c = dict(COUNTS)
    if value is None:
        del c[key]
    else:
        c[key] = value
    with pytest.raises(VpldError, match=f"counts.{key}"):
        model_run(c, "vpld-pc", load_platforms(), IMPL, _profiles(), {})


def test_unknown_deployment():
    with pytest.raises(VpldError, match="deployment"):
        model_run(COUNTS, "ehw-on-the-moon", load_platforms(), IMPL, _profiles(), {})
    assert set(DEPLOYMENTS) == {"vpld-pc", "vpld-pi", "ehw-de10", "ehw-de10-pio", "ehw-serial", "ehw-uart"}


def test_cli_model_bad_input(tmp_path, capsys):
    assert main(["evolve", "hexapod", "--controller", "vpld", "--generations", "2", "--out", str(tmp_path / "r")]) == 0
    res = tmp_path / "r" / "results.json"
    assert main(["timing", "model", str(res), "--deployment", "ehw-on-the-moon"]) == 2
    assert "--deployment" in capsys.readouterr().err
    data = json.loads(res.read_text())
    data["runs"][0]["counts"]["generations"] += 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "model.json"
    assert main(["timing", "model", str(bad), "--json", str(out)]) == 2
    assert "counts.generations" in capsys.readouterr().err and not out.exists()
    assert main(["timing", "model", str(res), "--deployment", "vpld-pi", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["runs"][0]["vpld-pi"]["seconds"] > 0


# ----------------------------------------------------------------------------- thesis-style baselines


def test_thesis_style_baselines_score_like_the_fast_path():
    ctl, ann = make_controller("vpld", CFG), make_controller("ann", CFG)
    for phase in ("ground", "air"):
        start = phase_start(phase, CFG)
        g = ctl.spec(phase).random(30, np.random.default_rng(1))
        np.testing.assert_allclose(baseline_score_fn(ctl, phase, CFG, start)(g), fitness_fn(ctl, phase, CFG)(g),
                                   rtol=1e-12)
        ga = ann.spec(phase).random(30, np.random.default_rng(2))
        np.testing.assert_allclose(baseline_ann_fitness_fn(ann, phase, CFG, start)(ga), fitness_fn(ann, phase, CFG)(ga),
                                   rtol=1e-12)


# ----------------------------------------------------------------------------- against the co-simulated EHW


@pytest.mark.skipif(not HAVE_CXX, reason="no C++ toolchain")
@pytest.mark.parametrize("bus", ["axi", "pio"])
def test_bus_profile_predicts_the_cosimulated_counts(bus):
    arch = resolve_arch("5-5")
    prof = bus_profile(arch, bus, vpld_inputs("ground", 10))
    with open_evaluator(arch, "ehw-sim", bus=bus) as ev:
        run = evolve_leg(make_controller("vpld", CFG, arch, evaluator=ev), CFG, 3, max_generations=3)
    c = run.counts
    want = prof.accesses(c["configs"], c["vpld_evaluations"])
    # reads: one OUT read per vector and one COMMITS check per commit (plus the first COMMITS read on AXI)
    assert abs(c["bus_reads"] - want["reads"]) <= 1
    # writes: the driver skips CBS words a GA child shares with the configuration before it, so at most
    # the profile's, and within 2 % of it
    assert c["bus_writes"] <= want["writes"] and c["bus_writes"] >= 0.98 * want["writes"]


def test_calibration_fits_its_calibrating_figures_and_reports_the_checks():
    data = calibrate(load_platforms())
    rows = {r["id"]: r for r in data["rows"]}
    for fid in ("vpld_pc_5-5", "vpld_pi_5-5", "ehw_de10_5-5", "delay_ehw_de10_s"):
        assert rows[fid]["role"] == "calibrating"
        assert rows[fid]["ratio"] == pytest.approx(1.0, abs=2e-3), fid
    assert rows["energy_de10_j"]["model"] == pytest.approx(rows["ehw_de10_5-5"]["model"] * 1.3)
    checks = [r for r in data["rows"] if r["role"] == "checking"]
    assert len(checks) >= 14 and data["checking_total"] == len(checks)
    for r in checks:  # every check outside the tolerance says why, or is counted as unexplained
        assert r["within_tolerance"] == (abs(r["ratio"] - 1) <= 0.25)
    # a serial CBS transfer: 25 bytes in 8N1 frames at 115,200 baud
    assert rows["serial_cbs_s"]["model"] == pytest.approx(250 / 115200)
    assert rows["delay_ehw_fabric_s"]["model"] == pytest.approx(THESIS["delay_ehw_fabric_s"])
    assert synth_counts(10, data["work"]["5-5"])["individuals"] == 200 + 50 * 10


@pytest.mark.skipif(not HAVE_CXX, reason="no C++ toolchain")
def test_compare_report(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", "hexapod", "--runs", "2", "--generations", "3", "--out", str(out)]) == 0
    data = json.loads((out / "compare.json").read_text())
    assert data["all_identical"] and data["identical_traces"] == [True, True]
    for name in ("report.md", "time.png", "overhead.png", "energy.png"):
        assert (out / name).stat().st_size > 0
    s = data["summary"]
    assert set(DEPLOYMENTS) | {"vpld-here", "ehw-sim"} == set(s)
    for d in DEPLOYMENTS:
        m = data["runs"][0]["modelled"][d]
        assert math.isclose(sum(m["parts_seconds"].values()), m["seconds"], rel_tol=1e-9)
    # the software deployments have no bus, the EHW ones do; only the serial one has a link
    assert s["ehw-de10"]["per_evaluation_seconds"]["bus"] > 0 and s["vpld-pc"]["per_evaluation_seconds"]["bus"] == 0
    assert s["ehw-serial"]["per_evaluation_seconds"]["link"] > 0 and s["ehw-de10"]["per_evaluation_seconds"]["link"] == 0
    assert s["ehw-sim"]["seconds"]["median"] == pytest.approx(float(np.median([r["measured"]["ehw-sim"]["seconds"]
                                                                               for r in data["runs"]])))
    assert "yes, every seed" in (out / "report.md").read_text()


@pytest.mark.skipif(not HAVE_CXX, reason="no C++ toolchain")
def test_compare_resumes_from_checkpoints_and_keeps_other_files(tmp_path, capsys):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    args = ["compare", "hexapod", "--runs", "1", "--seed", "4", "--generations", "3", "--checkpoint-every", "1",
            "--out", str(out)]
    assert main(args) == 0
    first = json.loads((out / "compare.json").read_text())
    ck = sorted(p.relative_to(out).as_posix() for p in (out / "checkpoints").rglob("*.json"))
    assert ck == ["checkpoints/ehw-sim/seed-4-air.json", "checkpoints/ehw-sim/seed-4-ground.json"]
    assert main(args) == 0  # every run finished: resumed from its final checkpoint, nothing re-evolved
    again = json.loads((out / "compare.json").read_text())
    for a, b in zip(first["runs"], again["runs"]):
        assert a["measured"]["ehw-sim"]["counts"] == b["measured"]["ehw-sim"]["counts"]
        assert a["generations"] == b["generations"]
    assert again["clocks_per_access"]["axi"] == pytest.approx(first["clocks_per_access"]["axi"])
    assert again["all_identical"]
    assert (out / "notes.txt").read_text() == "mine"
    # a damaged checkpoint is refused before anything runs, naming the file
    (out / "checkpoints" / "ehw-sim" / "seed-4-air.json").write_text("{not json")
    assert main(args) == 2
    assert "seed-4-air.json" in capsys.readouterr().err


def test_thesis_figures_beside_each_architecture():
    from vpld_hw.tasks.hexapod.thesis import thesis_beside

    b = thesis_beside("hexapod-10-5")
    assert b == {"vpld-pc": {"seconds": 0.81}, "ehw-de10": {"seconds": 135.74}}
    five = thesis_beside("hexapod-5-5")
    assert five["ehw-de10"] == {"seconds": 131.28, "propagation_delay_s": 473e-6, "joules": 170.0}
    assert five["vpld-pi"]["seconds"] == 6.95 and five["ehw-serial"]["seconds"] == 130.0
    assert thesis_beside("example-8-5") == {}
