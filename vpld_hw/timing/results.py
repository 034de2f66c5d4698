"""The model on the runs of an evolve command's ``results.json`` (``vpld-hw timing model`` and the
report's overhead table)."""

from __future__ import annotations

from ..errors import VpldError
from .model import Implementation, model_run
from .workload import PROFILE_BUSES, bus_profile, measure, workloads

__all__ = ["model_results"]


def model_results(data, src: str, deps: list, platforms, clocks_per_access: float = 4.0, *, work: dict | None = None,
                  progress=lambda m: None) -> dict:
    """The model on the runs of a parsed results.json of a task's VPLD controller (what `timing model`
    writes, and what `vpld-hw report` shows): unit costs measured here unless ``work`` is given."""
    meta = data.get("meta", {}) if isinstance(data, dict) else {}
    wls = workloads()
    wl = wls.get(meta.get("task"))
    if wl is None or meta.get("controller") != wl.controller:
        expected = " or ".join(f"task {w.task}, controller {w.controller}" for w in wls.values())
        raise VpldError("not the results of " + " or ".join(
            f"`vpld-hw evolve {w.task} --controller {w.controller}`" for w in wls.values()), source=src, field="meta",
                        value={k: meta.get(k) for k in ("task", "controller")}, expected=expected)
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise VpldError(source=src, field="runs", value=type(runs).__name__, expected="a list of runs")
    arch = wl.resolve_arch(meta["arch"])
    if work is None:
        progress("measuring unit costs here")
        work = measure(wl, meta["arch"])
    progress("bus profiles")
    profiles = {b: bus_profile(arch, b, wl.inputs(10)) for b in PROFILE_BUSES}
    impl = Implementation.from_work("vpld-hw", work, thesis=False)
    cpa = {"axi": clocks_per_access, "avalon": clocks_per_access, "pio": clocks_per_access}
    if meta.get("backend") == "ehw-sim" and meta.get("bus") in cpa:  # the run measured its bus's clocks per access
        acc = sum(r.get("counts", {}).get("bus_reads", 0) + r.get("counts", {}).get("bus_writes", 0) for r in runs)
        cyc = sum(r.get("counts", {}).get("cycles", 0) for r in runs)
        if acc:
            cpa[meta["bus"]] = cyc / acc
    res = []
    for i, r in enumerate(runs):
        counts = r.get("counts") if isinstance(r, dict) else None
        if not isinstance(counts, dict):
            raise VpldError("run has no counts (made before they were recorded?)", source=src, field=f"runs[{i}].counts")
        if counts.get("generations") != r.get("generations"):
            raise VpldError("counts do not match the run", source=src, field=f"runs[{i}].counts.generations",
                            value=counts.get("generations"), expected=f"the run's generations ({r.get('generations')})")
        res.append({"seed": r.get("seed"), **{d: model_run(counts, d, platforms, impl, profiles, cpa,
                                                            source=f"{src}: runs[{i}]") for d in deps}})
    return {"results": src, "arch": arch.name, "deployments": deps, "runs": res, "work": work}
