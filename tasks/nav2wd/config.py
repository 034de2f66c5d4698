"""The 2WD task configuration (``task.toml``): one frozen dataclass.

Every constant the thesis leaves open is chosen in the TOML file with its
reason; this module only reads and validates it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ...errors import VpldError
from ...taskconfig import get as _get
from ...taskconfig import read_toml

__all__ = ["DEFAULT_CONFIG_PATH", "TASKS", "NavConfig", "load_config"]

DEFAULT_CONFIG_PATH = Path(__file__).with_name("task.toml")
TASKS = ("oa", "lf", "oalf")


@dataclass(frozen=True)
class NavConfig:
    diameter_cm: float
    wheel_radius_cm: float
    max_rpm: float
    dt: float
    ir_angles_deg: tuple[float, ...]
    ir_min_cm: float
    ir_max_cm: float
    light_angles_deg: tuple[float, float]
    light_field_deg: float
    reach_cm: float
    noise_level: float
    oa_weights: tuple[float, ...]
    straight_tolerance: float
    population: int
    generations: int
    mutation_rate: dict
    converged_within: float
    ann_hidden: tuple[int, ...]  # hidden-layer sizes of each wheel's ANN (appendix A.2)
    arenas: dict
    validate_noise_seed: int
    source: str = "<python>"

    @property
    def radius_cm(self) -> float:
        return self.diameter_cm / 2.0

    @property
    def max_wheel_rad_s(self) -> float:
        return self.max_rpm * 2.0 * math.pi / 60.0

    @property
    def v_max_cm_s(self) -> float:
        """Forward speed with both wheels at max_rpm (eq. 4.40)."""
        return self.wheel_radius_cm * self.max_wheel_rad_s

    def arena_path(self, task: str, which: str) -> Path:
        return Path(self.source).parent / "arenas" / self.arenas[task][which]


def _pos(d: dict, key: str, src: str, prefix: str) -> float:
    v = float(_get(d, key, (int, float), src, prefix))
    if not (v > 0 and math.isfinite(v)):
        raise VpldError(source=src, field=f"{prefix}{key}", value=v, expected="a positive number")
    return v


def _angles(d: dict, key: str, src: str, prefix: str, n: int) -> tuple[float, ...]:
    v = _get(d, key, list, src, prefix)
    if len(v) != n or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in v):
        raise VpldError(source=src, field=f"{prefix}{key}", value=v, expected=f"{n} angles in degrees")
    return tuple(float(a) for a in v)


def _hidden(d: dict, src: str) -> tuple[int, ...]:
    """``[ann] hidden``: one layer's size (16) or a list of them ([16, 16])."""
    v = _get(d, "hidden", (int, list), src, "ann.")
    h = [v] if isinstance(v, int) else v
    if not h or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in h):
        raise VpldError(source=src, field="ann.hidden", value=v,
                        expected="a positive layer size or a list of them, e.g. 16 or [16, 16]")
    return tuple(h)


def load_config(path: str | Path | None = None) -> NavConfig:
    """Read and validate a task TOML (default: the shipped ``task.toml``)."""
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    data, src = read_toml(p)
    s = {k: _get(data, k, dict, src, "") for k in ("robot", "control", "ir", "light", "noise", "fitness", "ga", "ann", "arenas")}
    if s["noise"].get("kind", "uniform") != "uniform":
        raise VpldError(source=src, field="noise.kind", value=s["noise"].get("kind"), expected="'uniform'")
    rates = _get(s["ga"], "mutation_rate", dict, src, "ga.")
    for t in TASKS:
        r = rates.get(t)
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 <= r <= 1:
            raise VpldError(source=src, field=f"ga.mutation_rate.{t}", value=r, expected="a probability in [0, 1]")
    arenas = {}
    for t in TASKS:
        a = _get(s["arenas"], t, dict, src, "arenas.")
        arenas[t] = {w: _get(a, w, str, src, f"arenas.{t}.") for w in ("evolve", "test")}
    w = _get(s["fitness"], "oa_weights", list, src, "fitness.")
    if len(w) != 5:
        raise VpldError(source=src, field="fitness.oa_weights", value=w, expected="5 weights (eq. 4.52)")
    cfg = NavConfig(
        diameter_cm=_pos(s["robot"], "diameter_cm", src, "robot."),
        wheel_radius_cm=_pos(s["robot"], "wheel_radius_cm", src, "robot."),
        max_rpm=_pos(s["robot"], "max_rpm", src, "robot."),
        dt=_pos(s["control"], "interval_s", src, "control."),
        ir_angles_deg=_angles(s["ir"], "angles_deg", src, "ir.", 6),
        ir_min_cm=_pos(s["ir"], "min_cm", src, "ir."),
        ir_max_cm=_pos(s["ir"], "max_cm", src, "ir."),
        light_angles_deg=_angles(s["light"], "angles_deg", src, "light.", 2),
        light_field_deg=_pos(s["light"], "field_deg", src, "light."),
        reach_cm=_pos(s["light"], "reach_cm", src, "light."),
        noise_level=float(_get(s["noise"], "level", (int, float), src, "noise.")),
        oa_weights=tuple(float(x) for x in w),
        straight_tolerance=_pos(s["fitness"], "straight_tolerance", src, "fitness."),
        population=_get(s["ga"], "population", int, src, "ga."),
        generations=_get(s["ga"], "generations", int, src, "ga."),
        mutation_rate={t: float(rates[t]) for t in TASKS},
        converged_within=float(_get(s["ga"], "converged_within", (int, float), src, "ga.")),
        ann_hidden=_hidden(s["ann"], src),
        arenas=arenas,
        validate_noise_seed=_get(s["arenas"], "validate_noise_seed", int, src, "arenas."),
        source=src,
    )
    if cfg.ir_min_cm >= cfg.ir_max_cm:
        raise VpldError(source=src, field="ir.min_cm", value=cfg.ir_min_cm, expected=f"less than ir.max_cm ({cfg.ir_max_cm})")
    if not 0 <= cfg.noise_level < 1:
        raise VpldError(source=src, field="noise.level", value=cfg.noise_level, expected="a number in [0, 1)")
    if cfg.population < 4 or cfg.population % 2:
        raise VpldError(source=src, field="ga.population", value=cfg.population, expected="an even number >= 4")
    return cfg
