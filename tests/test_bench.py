"""The benchmark runs and reports what it measured (speed itself is not asserted)."""

import json

from vpld_hw.bench import SCHEMA, run_soft_bench


def test_bench_soft_quick_report():
    r = run_soft_bench(quick=True, seed=1)
    assert r["schema"] == SCHEMA
    assert all(r["agree"].values()), r["agree"]  # the timed evaluators compute the same outputs
    for key in ("dvpld_charrec_100x26", "fvpld_charrec_100x26_float64", "baseline_dvpld", "hexapod_unit_one_vector"):
        assert key in r["results"]
    assert r["results"]["dvpld_charrec_100x26"]["fab_samples_per_call"] == 100 * 26 * 130
    assert set(r["targets"]) == {
        "dvpld_fab_samples_per_s",
        "fvpld_fab_samples_per_s",
        "dvpld_speedup_over_baseline",
        "fvpld_speedup_over_baseline",
        "hexapod_unit_us_per_eval",
    }
    for t in r["targets"].values():
        assert t["value"] > 0 and isinstance(t["met"], bool)


def test_bench_cli_writes_json(cli, tmp_path):
    out = tmp_path / "bench.json"
    code, stdout, _ = cli("bench", "soft", "--quick", "--json", out)
    assert code == 0
    data = json.loads(out.read_text())
    assert data["schema"] == SCHEMA and data["quick"] is True
    assert "dvpld_fab_samples_per_s" in stdout
