"""The thesis's hexapod figures (seed/INDEX.md, "Figures to reproduce"; sections 4.1.7-4.1.9, 6.1, A.1).

* :data:`TIMING` -- generations, times, propagation delays, energies and the serial-link
  estimate (tables 4-3 / 6-4 to 6-7, section 4.1.7): what ``vpld-hw timing calibrate`` fits
  and checks the model against;
* :data:`BENCH` -- the VPLD 5-5 and ANN 2-2-3 means and medians (section 4.1.9);
* :data:`TABLE_4_6` -- the full robot in PyBullet, forward gait;
* ``thesis.toml`` -- tables 6-4 to 6-7's medians and CVs and appendix A.1's ANN rows.

:func:`figures` gives ``vpld-hw report`` the figures of a campaign cell in the chapter-4 setup.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from functools import cache
from pathlib import Path

__all__ = ["BENCH", "TABLE_4_6", "TIMING", "chapter6", "experiment", "figures", "rows", "thesis_beside"]

ARCHS = ("5-5", "10-5", "20-5", "8-8-8-8-5")  # the architectures chapter 6.1 timed

TIMING = {
    "vpld_generations": {"5-5": 68.63, "10-5": 62.98, "20-5": 60.04, "8-8-8-8-5": 105.06},
    "vpld_pc_s": {"5-5": 0.75, "10-5": 0.81, "20-5": 1.00, "8-8-8-8-5": 2.53},
    "vpld_pi_s": {"5-5": 6.95},
    "ehw_generations": {"5-5": 79.04, "10-5": 68.51, "20-5": 65.11, "8-8-8-8-5": 111.12},
    "ehw_de10_s": {"5-5": 131.28, "10-5": 135.74, "20-5": 170.92, "8-8-8-8-5": 398.7},
    "ann_generations": 132.97,
    "ann_pc_s": 0.79,
    "ann_pi_s": 7.82,
    "delay_vpld_pc_s": 27.2e-6,
    "delay_vpld_pi_s": (115.6e-6, 156e-6),
    "delay_ann_pc_s": 6.5e-6,
    "delay_ann_pi_s": 38.1e-6,
    "delay_ehw_de10_s": 473e-6,
    "delay_ehw_fabric_s": 40e-9,
    "serial_cbs_s": 1.6e-3,
    "serial_population_s": 1.6,
    "serial_80_generations_s": 130.0,
    "energy_pi_j": 85.5,
    "energy_de10_j": 170.0,
    "energy_pc_j": (93.0, 142.0),
}

BENCH = {
    "vpld_5_5": {"generations_mean": 68.63, "generations_median": 61, "seconds_mean": 0.75, "seconds_median": 0.67},
    "ann_2_2_3": {"generations_mean": 132.97, "generations_median": 117, "seconds_mean": 0.79, "seconds_median": 0.70},
    "hardware": "Intel i7-11700K 3.6 GHz (thesis); this machine: 2 shared cores",
}

TABLE_4_6 = {
    "vpld": {"distance_m": 1.01, "path_deviation_cm": 0.03, "height_cm": 16.8, "roll_deg": 0.01, "pitch_deg": 0.19,
             "yaw_deg": 0.17},
    "ann": {"distance_m": 0.96, "path_deviation_cm": 0.63, "height_cm": 16.8, "roll_deg": 0.00, "pitch_deg": 0.15,
            "yaw_deg": 0.57},
}


@cache
def chapter6() -> dict:
    """thesis.toml: tables 6-4 to 6-7 ([vpld.*], [ehw.*]) and appendix A.1 ([[rows]])."""
    return tomllib.loads(Path(__file__).with_name("thesis.toml").read_text(encoding="utf-8"))


def rows() -> list:
    return list(chapter6().get("rows", []))


def experiment(cell: Mapping, meta: Mapping) -> str:
    """``vpld`` (the software VPLD), ``ehw`` (the VPLD on the co-simulated or the real EHW) or ``ann``."""
    if cell["controller"] == "vpld":
        backend = meta.get("backend", (cell.get("options") or {}).get("backend", "soft"))
        return "ehw" if backend in ("ehw-sim", "ehw-board") else "vpld"
    return cell["controller"]


def figures(cell: Mapping, meta: Mapping, exp: str, variant: Mapping) -> tuple[dict, str] | None:
    """The thesis's chapter-4 / 6.1 figures of a cell, or None; ``variant``: the cell's options
    that change the experiment (the thesis timed the VPLDs in its own setup, the ANN 2-2-3)."""
    short = str(meta.get("arch") or cell.get("arch") or "").removeprefix("hexapod-")
    if exp in ("vpld", "ehw") and not variant:
        t = {"generations_mean": TIMING[f"{exp}_generations"].get(short),
             "seconds_mean": TIMING["vpld_pc_s" if exp == "vpld" else "ehw_de10_s"].get(short)}
        if exp == "vpld" and short == "5-5":
            t.update(generations_median=BENCH["vpld_5_5"]["generations_median"],
                     seconds_median=BENCH["vpld_5_5"]["seconds_median"])
        for what, figs in chapter6().get(exp, {}).items():
            t.update({f"{what}_{k}": v for k, v in figs.get(short, {}).items()})
        return t, ("thesis tables 4-3 / 6-4 to 6-7 (tasks/hexapod/thesis.py TIMING and BENCH, tasks/hexapod/"
                   "thesis.toml), seconds on the " + ("PC" if exp == "vpld" else "DE10-Nano"))
    if exp == "ann" and {k: str(v) for k, v in variant.items()} in ({}, {"hidden": "2"}):
        b = BENCH["ann_2_2_3"]
        t = {k: b[k] for k in ("generations_mean", "generations_median", "seconds_mean", "seconds_median")}
        return t, "thesis section 4.1.9, ANN 2-2-3 (tasks/hexapod/thesis.py BENCH), seconds on the PC"
    return None


def thesis_beside(arch_name: str) -> dict:
    """The thesis's figures beside each deployment for architecture ``arch_name``.

    Times to evolve exist for every hexapod architecture on the PC and the DE10; the Pi's,
    the propagation delays, the energies and the serial-link estimate for 5-5 only."""
    short = arch_name.removeprefix("hexapod-")
    out: dict = {"vpld-pc": {}, "vpld-pi": {}, "ehw-de10": {}}
    if short in TIMING["vpld_pc_s"]:
        out["vpld-pc"]["seconds"] = TIMING["vpld_pc_s"][short]
        out["ehw-de10"]["seconds"] = TIMING["ehw_de10_s"][short]
    if short == "5-5":
        out["vpld-pc"].update(propagation_delay_s=TIMING["delay_vpld_pc_s"], joules=TIMING["energy_pc_j"])
        out["vpld-pi"].update(seconds=TIMING["vpld_pi_s"]["5-5"], propagation_delay_s=TIMING["delay_vpld_pi_s"],
                              joules=TIMING["energy_pi_j"])
        out["ehw-de10"].update(propagation_delay_s=TIMING["delay_ehw_de10_s"], joules=TIMING["energy_de10_j"])
        out["ehw-serial"] = {"seconds": TIMING["serial_80_generations_s"]}
    return {k: v for k, v in out.items() if v}
