"""The report's tables as data: per task and group, chapter-6 sweeps, overheads, the thesis-only ones.

A table is ``{"id", "title", "kind", "task", "group", "columns", "rows", "note", "provenance"}``;
``columns`` are ``{"key", "label", "thesis"}`` (``thesis`` marks the thesis's figure beside the
project's column before it) and each row maps column keys to raw values (``None`` -> "—").
"""

from __future__ import annotations

import json
import statistics
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["tables_for"]

_TASK_TITLES = {"hexapod": "Hexapod gait (chapter 4.1)", "nav2wd": "2WD navigation (chapter 4.2)",
                "charrec": "Character recognition (chapter 5.1)", "melanoma": "Melanoma classification (chapter 5.2)"}


def _col(key: str, label: str, thesis: bool = False) -> dict:
    return {"key": key, "label": label, "thesis": thesis}


def _paired(key: str, label: str) -> list[dict]:
    """The project's figure and the thesis's beside it."""
    return [_col(key, label), _col(f"thesis.{key}", "thesis", True)]


def _cell_row(c: Mapping, keys: list[str]) -> dict:
    row = {"cell": c["name"], "done": c["done"], "failed": c["failed"], "planned": c["planned"]}
    for k in keys:
        if k.startswith("thesis."):
            row[k] = c["thesis"]["figures"].get(k.removeprefix("thesis."))
        elif k not in row:
            row[k] = c["stats"].get(k)
    return row


def _provenance(rep: Mapping, cells: list[Mapping]) -> dict:
    camp = rep["campaign"]
    per = {}
    for c in cells:
        p = c["provenance"]
        per[c["name"]] = {"command_templates": p["command_templates"], "seeds": p["seeds"],
                          "versions": p["versions"] if p["versions"] != [camp["versions"]] else "the campaign's",
                          "hosts": p["hosts"]}
    return {"campaign_command": camp["command"], "code": camp["code"], "versions": camp["versions"], "cells": per}


def _task_columns(task: str) -> list[dict]:
    cols = [_col("cell", "cell"), _col("done", "runs done"), _col("failed", "failed"), _col("planned", "planned"),
            _col("solved_fraction", "solved")]
    gen = "generation of best" if task == "melanoma" else "generations"
    sec = "seconds to best" if task == "melanoma" else "seconds"
    cols += _paired("generations_mean", f"{gen} mean") + _paired("generations_median", f"{gen} median")
    cols += _paired("generations_cv", f"{gen} CV")
    cols += _paired("seconds_mean", f"{sec} mean") + _paired("seconds_median", f"{sec} median")
    cols += [_col("best_fitness_mean", "best fitness mean"), _col("best_fitness_median", "best fitness median")]
    if task == "nav2wd":
        cols += _paired("evolve_arena_fitness_mean", "evolve-arena fitness mean")
        cols += [_col("test_arena_fitness_mean", "test-arena fitness mean")]
    elif task == "melanoma":
        cols += _paired("train_accuracy_percent_mean", "train accuracy % mean")
        cols += _paired("test_accuracy_percent_mean", "test accuracy % mean")
    elif task == "charrec":
        cols += [_col("clean_accuracy_percent_mean", "clean letters recognised % mean")]
    return cols


def _groups(cells: list[Mapping]) -> dict[tuple[str, str], list[Mapping]]:
    out: dict[tuple[str, str], list[Mapping]] = {}
    for c in cells:
        out.setdefault((c["task"], c["group"]), []).append(c)
    return out


def _task_tables(rep: Mapping) -> list[dict]:
    tables = []
    for (task, group), cells in _groups(rep["cells"]).items():
        cols = _task_columns(task)
        keys = [c["key"] for c in cols]
        note = "; ".join(dict.fromkeys(f"{c['name']}: {c['thesis']['source']}" for c in cells))
        if any(c["stats"].get("synthetic_data") for c in cells):
            note += "; the melanoma runs used SYNTHETIC images (not PH2): the thesis's accuracies are for PH2"
        tables.append({"id": f"task-{task}-{group}", "title": f"{_TASK_TITLES[task]} — {group}", "kind": "task",
                       "task": task, "group": group, "columns": cols, "rows": [_cell_row(c, keys) for c in cells],
                       "note": note, "provenance": _provenance(rep, cells)})
    return tables


def _sweep_label(c: Mapping, varying: set[str]) -> str:
    """The row's name as the thesis writes it: "VPLD 10-5", "EHW 8-8-8-8-5" (hexapod), else the swept values."""
    sweep = dict(c["sweep"])
    parts = []
    if c["task"] == "hexapod":
        parts.append(_experiment_of(c).upper())
        sweep.pop("backend", None)
    elif "controller" in varying:
        parts.append(c["controller"])
    parts += [f"{k}={v}" if len(sweep) > 1 else str(v) for k, v in sorted(sweep.items())]
    return " ".join(parts)


# (what, thesis-style title, stats prefix); tables 6-4 to 6-7 (hexapod), 6-10 to 6-12 (2WD), 6-23 .. 6-33
_SWEEP_MEASURES = (("generations", "number of generations to evolve", "generations"),
                   ("seconds", "computation time to evolve [s]", "seconds"),
                   ("fitness", "fitness reached", "best_fitness"))


def _sweep_tables(rep: Mapping) -> list[dict]:
    tables = []
    for (task, group), cells in _groups([c for c in rep["cells"] if c["sweep"]]).items():
        varying = {"controller"} if len({c["controller"] for c in cells}) > 1 else set()
        axes = ", ".join(sorted({k for c in cells for k in c["sweep"]}))
        measures = list(_SWEEP_MEASURES)
        if task == "melanoma":
            measures = [("generations", "number of generations to evolve (generation of best)", "generations"),
                        ("seconds", "time to evolve (to the best) [s]", "seconds"),
                        ("train", "training accuracy [%]", "train_accuracy_percent"),
                        ("test", "test accuracy [%]", "test_accuracy_percent")]
        elif task == "nav2wd":
            measures[2] = ("fitness", "fitness reached (evolve arena)", "evolve_arena_fitness")
        for what, title, pre in measures:
            cols = [_col("value", axes), _col("done", "runs done")]
            cols += _paired(f"{pre}_mean", "mean") + _paired(f"{pre}_median", "median") + _paired(f"{pre}_cv", "CV")
            rows = []
            for c in cells:
                row = {"value": _sweep_label(c, varying), "done": c["done"]}
                for stat in ("mean", "median", "cv"):
                    row[f"{pre}_{stat}"] = c["stats"].get(f"{pre}_{stat}")
                    row[f"thesis.{pre}_{stat}"] = c["thesis"]["figures"].get(f"{pre}_{stat}")
                rows.append(row)
            tables.append({"id": f"sweep-{task}-{group}-{what}", "kind": "sweep", "task": task, "group": group,
                           "title": f"Chapter-6 sweep, {task} — {group}: {title}, one row per {axes}",
                           "columns": cols, "rows": rows,
                           "note": "in the style of the thesis's tables 6-4 to 6-7 (chapter 6)",
                           "provenance": _provenance(rep, cells)})
    return tables


def _overhead(rep: Mapping, work_cache: dict, progress) -> tuple[list[dict], dict]:
    """Hexapod VPLD cells with counts: the timing model per deployment (`vpld-hw timing model`'s code path)."""
    from ..cli_timing import model_results
    from ..timing import DEPLOYMENTS, load_platforms
    from ..timing.compare import thesis_beside

    unit = {"work": {}, "measured_here": [], "reused_from_cache": [],
            "note": "unit costs of the hexapod task measured on this machine (timing.workload.measure_hexapod); "
                    "a later report into the same directory reuses them from unit-costs.json"}
    rows, cells = [], []
    platforms = None
    for c in rep["cells"]:
        recs = c["_records"]
        runs = [r["results"]["runs"][0] for r in recs]
        if c["task"] != "hexapod" or c["controller"] != "vpld" or not runs or not all(r.get("counts") for r in runs):
            continue
        platforms = platforms or load_platforms(None)
        meta = recs[0]["results"]["meta"]
        arch = str(meta.get("arch"))
        work = work_cache.get(arch)
        (unit["reused_from_cache"] if work else unit["measured_here"]).append(arch)
        progress(f"overhead model: {c['name']}")
        m = model_results({"meta": meta, "runs": runs}, f"{rep['campaign_dir']}/runs/{c['key']}", list(DEPLOYMENTS),
                          platforms, work=work)
        unit["work"][arch] = work_cache[arch] = m["work"]
        thesis = thesis_beside(arch)
        solved = [i for i, r in enumerate(runs) if r["solved"]]
        idx = solved or list(range(len(runs)))
        cells.append(c)
        rows.append({"cell": c["name"], "deployment": "vpld-here", "label": "this machine (measured runs)",
                     "over": "solved runs" if solved else "all runs (none solved)",
                     "seconds_median": statistics.median(runs[i]["seconds"] for i in idx),
                     "thesis.seconds": None, "compute_s": None, "bus_s": None, "link_s": None, "fabric_s": None,
                     "propagation_delay_s": None, "thesis.propagation_delay_s": None, "joules": None,
                     "thesis.joules": None})
        for d in DEPLOYMENTS:
            mod = sorted((m["runs"][i][d] for i in idx), key=lambda v: v["seconds"])
            med = mod[len(mod) // 2]  # the median run (the upper one of an even count, as `timing model`)
            th = thesis.get(d, {})
            rows.append({"cell": c["name"], "deployment": d, "label": med.get("label", d),
                         "over": "solved runs" if solved else "all runs (none solved)",
                         "seconds_median": statistics.median(v["seconds"] for v in mod),
                         "thesis.seconds": th.get("seconds"),
                         **{f"{k}_s": med["parts_seconds"][k] for k in ("compute", "bus", "link", "fabric")},
                         "propagation_delay_s": med.get("propagation_delay_s"),
                         "thesis.propagation_delay_s": th.get("propagation_delay_s"),
                         "joules": med.get("joules"), "thesis.joules": th.get("joules")})
    if not rows:
        return [], unit
    cols = [_col("cell", "cell"), _col("deployment", "deployment"), _col("label", "where"), _col("over", "over")]
    cols += [_col("seconds_median", "time to evolve, median [s]"), _col("thesis.seconds", "thesis", True)]
    cols += [_col(f"{k}_s", f"{k} [s] (median run)") for k in ("compute", "bus", "link", "fabric")]
    cols += [_col("propagation_delay_s", "propagation delay [s]"), _col("thesis.propagation_delay_s", "thesis", True),
             _col("joules", "energy [J]"), _col("thesis.joules", "thesis", True)]
    note = ("modelled with vpld_hw.timing (the code path of `vpld-hw timing model RESULTS.json`) from each run's counts; "
            f"unit costs measured here: {', '.join(unit['measured_here']) or 'none'}; reused from this report "
            f"directory's unit-costs.json: {', '.join(unit['reused_from_cache']) or 'none'}. Thesis: section 4.1.7 "
            "and table 6-7 (timing.calibrate.THESIS via timing.compare.thesis_beside)")
    return [{"id": "overhead-hexapod", "kind": "overhead", "task": "hexapod", "group": "",
             "title": "Overhead comparison — hexapod VPLD / EHW deployments (modelled time to evolve)",
             "columns": cols, "rows": rows, "note": note, "provenance": _provenance(rep, cells)}], unit


def _split(rep: Mapping) -> list[dict]:
    """The measured GA / fitness seconds per run, from the runs' counts, for every cell that has them."""
    rows, cells = [], []
    for c in rep["cells"]:
        counts = [r["results"]["runs"][0].get("counts") or {} for r in c["_records"]]
        counts = [k for k in counts if "ga_seconds" in k and "fitness_seconds" in k]
        if not counts:
            continue
        ga = statistics.fmean(k["ga_seconds"] for k in counts)
        fit = statistics.fmean(k["fitness_seconds"] for k in counts)
        cells.append(c)
        rows.append({"cell": c["name"], "task": c["task"], "runs": len(counts), "ga_seconds_mean": ga,
                     "fitness_seconds_mean": fit,
                     "fitness_share": fit / (ga + fit) if ga + fit > 0 else None,
                     "seconds_per_run_mean": statistics.fmean(r["results"]["runs"][0]["seconds"]
                                                              for r in c["_records"])})
    if not rows:
        return []
    cols = [_col("cell", "cell"), _col("task", "task"), _col("runs", "runs with counts"),
            _col("ga_seconds_mean", "GA s per run (mean)"), _col("fitness_seconds_mean", "fitness s per run (mean)"),
            _col("fitness_share", "fitness share"), _col("seconds_per_run_mean", "seconds per run (mean)")]
    return [{"id": "overhead-split", "kind": "overhead", "task": "", "group": "",
             "title": "Measured GA / fitness time split (this machine, from the runs' counts)", "columns": cols,
             "rows": rows, "note": "all runs, solved or not; CPU timings on a shared 2-core machine are noisy",
             "provenance": _provenance(rep, cells)}]


def _validate_one(rec: Mapping, tmpdir: Path) -> dict:
    """`vpld-hw validate hexapod --genome <the run's results.json>` (forward gait, the task config's cycles)."""
    from ..tasks.hexapod.config import load_config
    from ..tasks.hexapod.sim import simulate
    from ..tasks.hexapod.validate import deltas_fn, read_genome

    f = tmpdir / f"{rec['cell_key']}-seed-{rec['seed']}-results.json"
    f.write_text(json.dumps(rec["results"]), encoding="utf-8")
    cfg = load_config(None)
    ctl, genome = read_genome(f, cfg)
    return simulate(deltas_fn(ctl, genome), cfg, "forward").metrics


def _pybullet(rep: Mapping, cache: dict, progress) -> list[dict]:
    """Table 4-6: each hexapod cell's first solved run walked forward by the full robot in PyBullet."""
    cells = [c for c in rep["cells"] if c["task"] == "hexapod" and c["_records"]]
    if not cells:
        return []
    from ..tasks.hexapod.validate import THESIS_TABLE_4_6

    keys = list(next(iter(THESIS_TABLE_4_6.values())))
    rows = []
    source = rep["campaign"]["code"].get("source_hash")
    with tempfile.TemporaryDirectory() as tmp:
        for c in cells:
            solved = [r for r in c["_records"] if r["results"]["runs"][0]["solved"]]
            row = {"cell": c["name"], "seed": solved[0]["seed"] if solved else None}
            metrics = {}
            if solved:
                ck = f"{c['key']}/seed-{solved[0]['seed']}/{source}"
                if ck not in cache:
                    progress(f"PyBullet: {c['name']} seed {solved[0]['seed']}")
                    cache[ck] = _validate_one(solved[0], Path(tmp))
                metrics = cache[ck]
            exp, short = _experiment_of(c), str(c.get("meta_arch") or c.get("arch")).removeprefix("hexapod-")
            # the thesis walked the 5-5 VPLD and the ANN 2-2-3 (whose figures the cell has only in its default setup)
            th = THESIS_TABLE_4_6.get(exp) if c["thesis"]["figures"] and (exp == "ann" or short == "5-5") else None
            for k in keys:
                row[k] = metrics.get(k)
                row[f"thesis.{k}"] = (th or {}).get(k)
            row["fell"] = metrics.get("fell")
            rows.append(row)
    cols = [_col("cell", "cell"), _col("seed", "seed")] + [x for k in keys for x in _paired(k, k.replace("_", " "))]
    cols.append(_col("fell", "fell"))
    return [{"id": "hexapod-pybullet", "kind": "validate", "task": "hexapod", "group": "",
             "title": "Hexapod full robot in PyBullet, forward gait (table 4-6)", "columns": cols, "rows": rows,
             "note": "each cell's first solved run, simulated as `vpld-hw validate hexapod --genome RESULTS.json` "
                     "does (tasks/hexapod/sim.py, forward gait, the task config's cycles; cached in pybullet.json "
                     "of the report directory); — where a cell has no solved run or the thesis no figure. Thesis: "
                     "tasks/hexapod/validate.py THESIS_TABLE_4_6",
             "provenance": _provenance(rep, cells)}]


def _experiment_of(c: Mapping) -> str:
    """vpld / ann for the software runs the thesis's table 4-6 reports (its EHW column is not kept)."""
    backend = (c["options"] or {}).get("backend", "soft")
    return "ehw" if c["controller"] == "vpld" and backend == "ehw-sim" else c["controller"]


def _failures(rep: Mapping) -> list[dict]:
    rows = [{"cell": c["name"], "seed": f["seed"], "error": f["error"], "file": f["file"]}
            for c in rep["cells"] for f in c["failures"]]
    if not rows:
        return []
    cols = [_col("cell", "cell"), _col("seed", "seed"), _col("error", "error"), _col("file", "record")]
    return [{"id": "failures", "kind": "failures", "task": "", "group": "", "title": "Failed runs (after retries)",
             "columns": cols, "rows": rows, "note": "not counted in any statistic", "provenance": None}]


def tables_for(rep: Mapping, *, work_cache: dict, pybullet_cache: dict, progress) -> tuple[list[dict], dict[str, Any]]:
    overhead, unit = _overhead(rep, work_cache, progress)
    walk = _pybullet(rep, pybullet_cache, progress)
    return (_task_tables(rep) + _sweep_tables(rep) + overhead + _split(rep) + walk + _failures(rep)), unit
