"""The hexapod task configuration (``task.toml``): one frozen dataclass.

Every constant the thesis leaves open is chosen in the TOML file, with its
reason; this module only reads and validates it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ...errors import VpldError
from ...taskconfig import get as _get
from ...taskconfig import read_toml

__all__ = ["HexapodConfig", "load_config", "DEFAULT_CONFIG_PATH"]

DEFAULT_CONFIG_PATH = Path(__file__).with_name("task.toml")


@dataclass(frozen=True)
class HexapodConfig:
    pelvis_mm: float
    femur_mm: float
    tibia_mm: float
    steps: int
    step_ms: float
    start_deg: tuple[float, float, float]  # (gamma, alpha, beta)
    alpha_limits: tuple[float, float]
    beta_limits: tuple[float, float]
    limit_tol: float
    penalty: float
    ground_min_distance_mm: float
    air_min_lift_mm: float
    air_peak_steps: tuple[int, ...]
    ground_tolerance: float
    air_tolerance: float
    population: int
    mutation_rate: float
    max_generations: int
    ann_hidden: tuple[int, ...]
    ann_output_scale: float
    sim: dict = field(default_factory=dict)
    source: str = "<python>"

    @property
    def gamma_limits(self) -> tuple[float, float]:
        g = abs(self.start_deg[0])
        return (-g, g)

    @property
    def limits(self) -> tuple[tuple[float, float], ...]:
        """(min, max) per joint in (gamma, alpha, beta) order (table 4-2)."""
        return (self.gamma_limits, self.alpha_limits, self.beta_limits)

    @property
    def end_ground_deg(self) -> tuple[float, float, float]:
        """sigma: the ground phase's ideal end (hip angle mirrored, eq. 4.13)."""
        g, a, b = self.start_deg
        return (-g, a, b)

    def with_(self, **changes: Any) -> "HexapodConfig":
        return replace(self, **changes)


def _pair(d: dict, key: str, src: str, prefix: str) -> tuple[float, float]:
    v = _get(d, key, list, src, prefix)
    if len(v) != 2 or not all(isinstance(x, (int, float)) for x in v) or v[0] >= v[1]:
        raise VpldError(source=src, field=f"{prefix}{key}", value=v, expected="[min, max] with min < max")
    return (float(v[0]), float(v[1]))


def load_config(path: str | Path | None = None) -> HexapodConfig:
    """Read and validate a task TOML (default: the shipped ``task.toml``)."""
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    data, src = read_toml(p)
    num = (int, float)
    sec = {k: _get(data, k, dict, src, "") for k in ("leg", "gait", "limits", "fitness", "solved", "ga", "ann")}
    sim = data.get("sim", {})
    start = _get(sec["gait"], "start_deg", list, src, "gait.")
    if len(start) != 3 or not all(isinstance(x, num) for x in start):
        raise VpldError(source=src, field="gait.start_deg", value=start, expected="[gamma, alpha, beta] in degrees")
    peaks = _get(sec["fitness"], "air_peak_steps", list, src, "fitness.")
    steps = _get(sec["gait"], "steps", int, src, "gait.")
    if steps < 2 or not all(isinstance(s, int) and 1 <= s <= steps for s in peaks):
        raise VpldError(source=src, field="fitness.air_peak_steps", value=peaks, expected=f"steps in 1..{steps}")
    cfg = HexapodConfig(
        pelvis_mm=float(_get(sec["leg"], "pelvis_mm", num, src, "leg.")),
        femur_mm=float(_get(sec["leg"], "femur_mm", num, src, "leg.")),
        tibia_mm=float(_get(sec["leg"], "tibia_mm", num, src, "leg.")),
        steps=steps,
        step_ms=float(_get(sec["gait"], "step_ms", num, src, "gait.")),
        start_deg=tuple(float(x) for x in start),
        alpha_limits=_pair(sec["limits"], "alpha", src, "limits."),
        beta_limits=_pair(sec["limits"], "beta", src, "limits."),
        limit_tol=float(_get(sec["limits"], "tolerance_deg", num, src, "limits.")),
        penalty=float(_get(sec["fitness"], "penalty", num, src, "fitness.")),
        ground_min_distance_mm=float(_get(sec["fitness"], "ground_min_distance_mm", num, src, "fitness.")),
        air_min_lift_mm=float(_get(sec["fitness"], "air_min_lift_mm", num, src, "fitness.")),
        air_peak_steps=tuple(peaks),
        ground_tolerance=float(_get(sec["solved"], "ground_tolerance", num, src, "solved.")),
        air_tolerance=float(_get(sec["solved"], "air_tolerance", num, src, "solved.")),
        population=_get(sec["ga"], "population", int, src, "ga."),
        mutation_rate=float(_get(sec["ga"], "mutation_rate", num, src, "ga.")),
        max_generations=_get(sec["ga"], "max_generations", int, src, "ga."),
        ann_hidden=tuple(_get(sec["ann"], "hidden", list, src, "ann.")),
        ann_output_scale=float(_get(sec["ann"], "output_scale", num, src, "ann.")),
        sim=dict(sim),
        source=src,
    )
    if cfg.population < 2 or cfg.population % 2:
        raise VpldError(source=src, field="ga.population", value=cfg.population, expected="an even number >= 2")
    return cfg
