"""``vpld-hw compare TASK``: evolve on each backend, apply the model, write the comparison report.

For a task with a timing workload (:class:`~.workload.Workload`: the hexapod), for each
seed the task's VPLD controller is evolved on the ``soft`` backend and on ``ehw-sim``
(the co-simulated EHW through its bus); the two must give the identical trace
and genome, which the report states per seed. Every run's counts then go
through :func:`~vpld_hw.timing.model.model_run` for every deployment with this
project's costs measured here: the scoring per individual from the runs
themselves (the soft run's fitness time; the EHW run's host-side time without
the bus round trips), the rest from :func:`~.workload.measure`. The
co-simulated EHW and the soft VPLD on this machine are measured, not modelled.

Writes ``compare.json`` (everything), ``report.md`` and the charts
``time.png`` (time to evolve per deployment, the thesis's figures beside),
``overhead.png`` (per-evaluation time split into compute / bus / link /
fabric) and ``energy.png``.
"""

from __future__ import annotations

import dataclasses
import json
import platform as _platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .model import DEPLOYMENTS, MEASURED, Implementation, model_run
from .platform import load_platforms
from .units import si
from .workload import PROFILE_BUSES, Workload, bus_profile, measure

__all__ = ["run_compare", "write_report"]

def _clocks_per_access(ev_totals: dict) -> float:
    n = ev_totals["bus_reads"] + ev_totals["bus_writes"]
    return ev_totals["cycles"] / n if n else 0.0


def _probe_clocks(wl: Workload, arch, bus: str, ehw: dict | None = None) -> float:
    """Simulated clocks per bus access on ``bus``: 20 random configurations x 10 vectors through the EHW."""
    from ..backends import open_evaluator
    from ..evolve import GenomeSpec

    cfg = GenomeSpec.for_vpld(arch, "u").random(20, np.random.default_rng(0))["u"]
    with open_evaluator(arch, "ehw-sim", bus=bus, **(ehw or {})) as ev:
        ev.evaluate(cfg, wl.inputs(10))
        return _clocks_per_access(ev.totals())


def _stats(values: list[float]) -> dict:
    v = [x for x in values if x is not None]
    if not v:
        return {"mean": None, "median": None, "min": None, "max": None}
    return {"mean": float(np.mean(v)), "median": float(statistics.median(v)), "min": float(min(v)), "max": float(max(v))}


def run_compare(wl: Workload, arch_name: str | None = None, *, runs: int = 5, seed: int = 0, bus: str = "axi",
                platforms_dir=None, max_generations: int | None = None, checkpoint_dir=None, every: int = 10,
                progress: Callable[[str], None] | None = None, ehw: dict | None = None) -> dict:
    """Evolve ``runs`` seeds of ``wl``'s task on soft and ehw-sim, model every deployment; the data of the report.

    ``ehw``: options of the ehw-sim evaluator (``{"master": "cocotb"}``: the per-clock cocotb masters)."""
    from ..backends import open_evaluator

    say = progress or (lambda msg: None)
    platforms = load_platforms(platforms_dir)  # bad platform files fail before anything runs
    arch_name = arch_name or wl.default_arch
    arch = wl.resolve_arch(arch_name)
    seeds = [seed + i for i in range(runs)]
    # Only the co-simulated runs checkpoint: the soft ones take milliseconds, and their measured
    # time should be the evolution's, not checkpoint writes' (nor the progress display's).
    ckpt = None if checkpoint_dir is None else Path(checkpoint_dir) / "ehw-sim"
    if ckpt is not None:  # a corrupt or foreign checkpoint is refused before anything runs
        wl.check_checkpoints(arch, seeds, ckpt)
        ckpt.mkdir(parents=True, exist_ok=True)

    soft_runs = []
    for i, s in enumerate(seeds):
        say(f"soft run {i + 1}/{runs} (seed {s})")
        soft_runs.append(wl.evolve(arch, s, max_generations=max_generations))
    t0 = time.perf_counter()
    with open_evaluator(arch, "ehw-sim", bus=bus, **(ehw or {})) as ev:
        build_s = time.perf_counter() - t0
        master = ev.master
        ehw_runs = []
        for i, s in enumerate(seeds):
            def shown(what, i=i, s=s):
                say(f"ehw-sim run {i + 1}/{runs} (seed {s}) {what}")
            ehw_runs.append(wl.evolve(arch, s, evaluator=ev, max_generations=max_generations, checkpoint_dir=ckpt,
                                      every=every, progress=shown))
    # clocks per access as the runs recorded them (also right for runs resumed from their checkpoints)
    measured_cpa = _clocks_per_access({k: sum(r.counts.get(k, 0) for r in ehw_runs)
                                       for k in ("bus_reads", "bus_writes", "cycles")})
    identical = [a.best_fitness_per_generation == b.best_fitness_per_generation
                 and all(np.array_equal(a.best_genome[k], b.best_genome[k]) for k in a.best_genome)
                 for a, b in zip(soft_runs, ehw_runs)]
    say("measuring unit costs here")
    work = measure(wl, arch_name)
    x = wl.inputs(wl.steps())
    profiles = {b: bus_profile(arch, b, x) for b in PROFILE_BUSES}
    cpa = {bus: measured_cpa}
    for b in ("axi", "avalon", "pio"):
        if b not in cpa:
            say(f"probing {b} clocks per access")
            cpa[b] = _probe_clocks(wl, arch, b, ehw)
    base = Implementation.from_work("vpld-hw", work, thesis=False)
    per_run = []
    for sr, er in zip(soft_runs, ehw_runs):
        # the scoring costs as measured in the runs themselves: the soft run's fitness time per individual
        # (fused kernel), and the EHW run's host-side time per individual (decode + fitness, without the bus)
        n_s, n_e = max(sr.counts["individuals"], 1), max(er.counts["individuals"], 1)
        impl = dataclasses.replace(
            base, soft_individual_s=sr.counts["fitness_seconds"] / n_s,
            task_individual_s=max(er.counts["fitness_seconds"] - er.counts["round_trip_seconds"], 0.0) / n_e)
        rec = {"seed": sr.seed, "generations": sr.generations, "solved": sr.solved,
               "measured": {"vpld-here": {"seconds": sr.seconds, "counts": sr.counts},
                            "ehw-sim": {"seconds": er.seconds, "counts": er.counts}},
               "modelled": {d: model_run(sr.counts, d, platforms, impl, profiles, cpa, source=f"seed {sr.seed}")
                            for d in DEPLOYMENTS}}
        per_run.append(rec)
    summary = {}
    beside = wl.thesis_beside(arch.name)
    for d in DEPLOYMENTS:
        rows = [r["modelled"][d] for r in per_run]
        summary[d] = {"label": DEPLOYMENTS[d].label,
                      "seconds": _stats([m["seconds"] for m in rows]),
                      "seconds_per_generation": _stats([m["seconds_per_generation"] for m in rows]),
                      "per_evaluation_seconds": {k: float(np.mean([m["per_evaluation_seconds"][k] for m in rows]))
                                                 for k in ("compute", "bus", "link", "fabric")},
                      "propagation_delay_s": rows[0]["propagation_delay_s"] if rows else None,
                      "joules": _stats([m["joules"] for m in rows]),
                      "joules_max": _stats([m.get("joules_max") for m in rows]),
                      "thesis": beside.get(d)}
    for name, runs_ in (("vpld-here", soft_runs), ("ehw-sim", ehw_runs)):
        ind = [r.counts.get("individuals", 0) or 1 for r in runs_]
        fit = [r.counts["fitness_seconds"] / n for r, n in zip(runs_, ind)]
        gas = [r.counts["ga_seconds"] / n for r, n in zip(runs_, ind)]
        bus_s = [r.counts.get("round_trip_seconds", 0.0) / n for r, n in zip(runs_, ind)]
        summary[name] = {"label": MEASURED[name], "seconds": _stats([r.seconds for r in runs_]),
                         "seconds_per_generation": _stats([r.seconds / max(r.generations, 1) for r in runs_]),
                         "per_evaluation_seconds": {"compute": float(np.mean(gas)) + float(np.mean(fit)) - float(np.mean(bus_s)),
                                                    "bus": float(np.mean(bus_s)), "link": 0.0, "fabric": 0.0},
                         "thesis": beside.get("ehw-de10") if name == "ehw-sim" else None}
    e = summary["ehw-sim"]
    e["sim_cpu_seconds"] = _stats([r.counts.get("sim_cpu_seconds") for r in ehw_runs])
    e["build_seconds"] = build_s
    e["bus"] = bus
    prof = profiles[bus]
    delays = {
        "vpld_step_s": work["step_s"], "ann_step_s": work["ann_step_s"],
        "ehw_latency_clocks": prof.latency_clocks,
        "ehw_latency_ns": prof.latency_clocks * 1e3 / platforms["de10-nano"].get("bus.fabric_mhz"),
        "ehw_step_clocks": {b: (profiles[b].vector_writes + profiles[b].vector_reads) * cpa[b] + prof.latency_clocks
                            for b in cpa},
    }
    return {
        "format": "vpld-hw.compare/1",
        "task": wl.task,
        "arch": arch.name,
        "seeds": seeds,
        "bus": bus,
        "ehw_master": master,
        "identical_traces": identical,
        "all_identical": all(identical),
        "summary": summary,
        "runs": per_run,
        "delays": delays,
        "work": work,
        "profiles": {b: p.as_dict() for b, p in profiles.items()},
        "clocks_per_access": cpa,
        "platforms": {k: p.as_dict() for k, p in platforms.items()},
        "machine": {"python": _platform.python_version(), "processor": _platform.processor() or _platform.machine()},
        "thesis": beside,
    }


def _fmt_s(v) -> str:
    return si(v, "s", 4)


def _fmt_j(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, tuple | list):
        return "–".join(f"{x:.1f}" for x in v) + " J"
    return f"{v:.3g} J"


def _charts(data: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = data["summary"]
    names = list(s)
    labels = [n for n in names]
    med = [s[n]["seconds"]["median"] for n in names]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.bar(range(len(names)), med, color=["#4477aa" if n in MEASURED else "#88aacc" for n in names])
    for i, n in enumerate(names):
        th = (s[n].get("thesis") or {}).get("seconds")
        if th is not None:
            ax.plot(i, th, "r_", markersize=28, mew=3)
    ax.set_yscale("log")
    ax.set_xticks(range(len(names)), labels, rotation=20, ha="right")
    ax.set_ylabel("time to evolve [s] (median)")
    ax.set_title(f"{data['task']} {data['arch']}: time to evolve per deployment (red: the thesis's figure)")
    fig.tight_layout()
    fig.savefig(out / "time.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 4.5))
    bottom = np.zeros(len(names))
    for part, col in (("compute", "#4477aa"), ("bus", "#ee6677"), ("link", "#ccbb44"), ("fabric", "#228833")):
        v = np.array([s[n]["per_evaluation_seconds"][part] * 1e6 for n in names])
        ax.bar(range(len(names)), v, bottom=bottom, label=part, color=col)
        bottom += v
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xticks(range(len(names)), labels, rotation=20, ha="right")
    ax.set_ylabel("per evaluated individual [µs]")
    ax.set_title("per-evaluation time: compute / bus / link / fabric")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "overhead.png", dpi=110)
    plt.close(fig)

    dep = [n for n in names if n in DEPLOYMENTS]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(range(len(dep)), [s[n]["joules"]["median"] for n in dep], color="#66ccee")
    for i, n in enumerate(dep):
        th = (s[n].get("thesis") or {}).get("joules")
        for t in (th if isinstance(th, tuple | list) else [th] if th is not None else []):
            ax.plot(i, t, "r_", markersize=28, mew=3)
    ax.set_yscale("log")
    ax.set_xticks(range(len(dep)), dep, rotation=20, ha="right")
    ax.set_ylabel("energy per run [J] (median)")
    ax.set_title("energy per evolution run (red: the thesis's figure)")
    fig.tight_layout()
    fig.savefig(out / "energy.png", dpi=110)
    plt.close(fig)


def write_report(data: dict, out: Path) -> None:
    """compare.json, report.md and the charts into ``out`` (an existing directory)."""
    (out / "compare.json").write_text(json.dumps(data, indent=1, default=str) + "\n", encoding="utf-8")
    _charts(data, out)
    s = data["summary"]
    lines = [
        f"# {data['task'].capitalize()} {data['arch']}: evolution time per deployment",
        "",
        f"Seeds {data['seeds'][0]}–{data['seeds'][-1]} ({len(data['seeds'])} runs), evolved on the software VPLD and on "
        f"the co-simulated EHW through its {data['bus']} bus. Identical generation-by-generation trace and final genome "
        f"on both backends: **{'yes, every seed' if data['all_identical'] else 'NO'}** "
        f"({sum(data['identical_traces'])}/{len(data['identical_traces'])}).",
        "",
        "Measured rows ran here; modelled rows apply `vpld_hw.timing` to each soft run's counts with this project's "
        "unit costs measured here, scaled by the platform files' speeds (see `platforms/`). Thesis figures are "
        "the thesis's own measurements of its own code (seed/INDEX.md); `vpld-hw timing calibrate` shows the model "
        "reproducing those with the thesis-style code.",
        "",
        "| deployment | time to evolve, median (mean) | per generation | per evaluation: compute / bus / link / fabric "
        "| step delay | energy per run | thesis |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n, v in s.items():
        pe = v["per_evaluation_seconds"]
        th = v.get("thesis") or {}
        thesis = ", ".join(x for x in (_fmt_s(th.get("seconds")) if "seconds" in th else "",
                                       (_fmt_j(th["joules"]) if "joules" in th else "")) if x) or "—"
        energy = "measured" if n in MEASURED else _fmt_j(v["joules"]["median"]) + (
            f"–{v['joules_max']['median']:.3g} J" if v.get("joules_max", {}).get("median") else "")
        lines.append(
            f"| {v['label']} | {_fmt_s(v['seconds']['median'])} ({_fmt_s(v['seconds']['mean'])}) | "
            f"{_fmt_s(v['seconds_per_generation']['median'])} | "
            f"{_fmt_s(pe['compute'])} / {_fmt_s(pe['bus'])} / {_fmt_s(pe['link'])} / {_fmt_s(pe['fabric'])} | "
            f"{_fmt_s(v.get('propagation_delay_s'))} | {energy} | {thesis} |")
    e = s["ehw-sim"]
    d = data["delays"]
    board = (data["thesis"].get("ehw-de10") or {}).get("seconds")
    lines += [
        "",
        f"Co-simulated EHW: Verilator, {data['bus']} bus, "
        + ("the C++ bus master in the model (whole batches)" if data.get("ehw_master", "fast") == "fast"
           else "the per-clock cocotb masters") + "; simulator CPU per run median "
        f"{_fmt_s(e['sim_cpu_seconds']['median'])}; model build or cache lookup {e['build_seconds']:.1f} s (not "
        f"counted in the runs)."
        + (f" Target: median ≤ {_fmt_s(board)} (the thesis's board, mean): "
           f"**{'met' if e['seconds']['median'] <= board else 'missed'}** ({_fmt_s(e['seconds']['median'])})."
           if board is not None else ""),
        "",
        "## Propagation delay (one controller step: three units on one input)",
        "",
        f"- software VPLD here, through the Python API: {_fmt_s(d['vpld_step_s'])}; ANN: {_fmt_s(d['ann_step_s'])}",
        f"- EHW in the fabric: the core's latency {d['ehw_latency_clocks']} clocks = {d['ehw_latency_ns']:.0f} ns at "
        "the fabric clock (thesis: 2 clocks, 40 ns)",
        "- EHW per unit and input through the bus (input write, latency, output read), simulated clocks: "
        + ", ".join(f"{b} {c:.1f}" for b, c in d["ehw_step_clocks"].items()),
        "",
        "![time](time.png)",
        "",
        "![overhead](overhead.png)",
        "",
        "![energy](energy.png)",
        "",
        "## Platforms and assumptions",
        "",
    ]
    for name, p in data["platforms"].items():
        sp = p.get("speed")
        lines.append(f"- **{name}** ({p['kind']}): {p['description']}"
                     + (f"; speed {sp['value']:.4g} × the PC ({sp.get('source') or sp.get('assumption')})" if sp else ""))
    lines += ["", f"Python {data['machine']['python']} on {data['machine']['processor']}.", ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
