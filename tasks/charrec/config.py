"""The character task configuration (``task.toml``): one frozen dataclass.

Every constant the thesis leaves open is chosen in the TOML file, with its
reason; this module only reads and validates it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ...errors import VpldError
from ...taskconfig import get as _get
from ...taskconfig import read_toml

__all__ = ["DEFAULT_CONFIG_PATH", "GROUPINGS", "CharrecConfig", "load_config"]

DEFAULT_CONFIG_PATH = Path(__file__).with_name("task.toml")
GROUPINGS = ("mean", "max")
MUTATION_DRAWS = ("sparse", "per-gene")


@dataclass(frozen=True)
class CharrecConfig:
    font: Path
    lit_value: int
    dvpld_arch: str
    fvpld_arch: str
    ann_hidden: tuple[int, ...]
    ann_activation: str  # hidden layers
    ann_output_activation: str
    group_size: int
    groups: dict  # controller kind -> "mean" | "max"
    perfect: float
    tie: str
    population: int
    mutation_rate: float
    max_generations: int
    mutation_draws: str
    noise_flips: tuple[int, ...]
    noise_trials: int
    noise_seed: int
    source: str = "<python>"

    def with_(self, **changes: Any) -> CharrecConfig:
        return replace(self, **changes)


def load_config(path: str | Path | None = None) -> CharrecConfig:
    """Read and validate a task TOML (default: the shipped ``task.toml``)."""
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    data, src = read_toml(p)
    sec = {k: _get(data, k, dict, src, "") for k in ("data", "controllers", "fitness", "ga", "noise")}
    d, c, ga, nz = sec["data"], sec["controllers"], sec["ga"], sec["noise"]
    groups = {}
    for kind in ("dvpld", "fvpld", "ann"):
        g = _get(c, f"{kind}_group", str, src, "controllers.")
        if g not in GROUPINGS:
            raise VpldError(source=src, field=f"controllers.{kind}_group", value=g, expected=" | ".join(GROUPINGS))
        groups[kind] = g
    hidden = _get(c, "ann_hidden", list, src, "controllers.")
    if not hidden or not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden):
        raise VpldError(source=src, field="controllers.ann_hidden", value=hidden, expected="positive layer sizes")
    flips = _get(nz, "flips", list, src, "noise.")
    if not flips or not all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= 35 for k in flips):
        raise VpldError(source=src, field="noise.flips", value=flips, expected="pixel counts in 1..35")
    lit = _get(d, "lit_value", int, src, "data.")
    if lit not in (0, 1):
        raise VpldError(source=src, field="data.lit_value", value=lit, expected="0 or 1")
    cfg = CharrecConfig(
        font=p.parent / _get(d, "font", str, src, "data."),
        lit_value=lit,
        dvpld_arch=_get(c, "dvpld_arch", str, src, "controllers."),
        fvpld_arch=_get(c, "fvpld_arch", str, src, "controllers."),
        ann_hidden=tuple(hidden),
        ann_activation=_get(c, "ann_activation", str, src, "controllers."),
        ann_output_activation=_get(c, "ann_output_activation", str, src, "controllers."),
        group_size=_get(c, "group_size", int, src, "controllers."),
        groups=groups,
        perfect=float(_get(sec["fitness"], "perfect", (int, float), src, "fitness.")),
        tie=_get(sec["fitness"], "tie", str, src, "fitness."),
        population=_get(ga, "population", int, src, "ga."),
        mutation_rate=float(_get(ga, "mutation_rate", (int, float), src, "ga.")),
        max_generations=_get(ga, "max_generations", int, src, "ga."),
        mutation_draws=_get(ga, "mutation_draws", str, src, "ga."),
        noise_flips=tuple(flips),
        noise_trials=_get(nz, "trials", int, src, "noise."),
        noise_seed=_get(nz, "seed", int, src, "noise."),
        source=src,
    )
    if cfg.group_size < 1:
        raise VpldError(source=src, field="controllers.group_size", value=cfg.group_size, expected="a positive integer")
    if cfg.population < 4 or cfg.population % 2:
        raise VpldError(source=src, field="ga.population", value=cfg.population, expected="an even number >= 4")
    if cfg.tie not in ("first", "strict"):
        raise VpldError(source=src, field="fitness.tie", value=cfg.tie, expected="first | strict")
    if cfg.mutation_draws not in MUTATION_DRAWS:
        raise VpldError(source=src, field="ga.mutation_draws", value=cfg.mutation_draws,
                        expected=" | ".join(MUTATION_DRAWS))
    if cfg.noise_trials < 1 or cfg.noise_seed < 0:
        raise VpldError(source=src, field="noise", value=nz, expected="trials >= 1 and a non-negative seed")
    return cfg
