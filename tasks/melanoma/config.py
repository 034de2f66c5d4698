"""The melanoma task configuration (``task.toml``), read and validated once.

The sections that shape the features ([preprocess], [segment], [features],
[augment]) are hashed into :attr:`MelanomaConfig.extractor_version`, so a
features file made with other settings is recognised and refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import VpldError
from ...fe import OUTPUT_FUNCTIONS

__all__ = ["ANN_ACTIVATIONS", "DEFAULT_CONFIG_PATH", "EXTRACTOR_CODE_VERSION", "MelanomaConfig", "load_config"]

DEFAULT_CONFIG_PATH = Path(__file__).with_name("task.toml")

# Bumped whenever the pipeline's code changes what it computes.
EXTRACTOR_CODE_VERSION = "melanoma-features/1"

_SECTIONS = {
    "preprocess": {"clahe_clip": float, "clahe_tiles": int, "blackhat_kernel": int, "hair_blur": int,
                   "hair_threshold": int, "inpaint_radius": int, "median_kernel": int},
    "segment": {"kmeans_clusters": int, "kmeans_iterations": int, "kmeans_epsilon": float,
                "kmeans_attempts": int, "min_lesion_pixels": int},
    "features": {"glcm_distance": int, "glcm_angle": float, "glcm_levels": int, "colour_presence_percent": float},
    "augment": {"scale_range": list},
    "data": {"train_fraction": float, "normalise": str},
    "classify": {"threshold": float, "dvpld_threshold": float, "fvpld_threshold": dict},
    "ga": {"population": int, "mutation_rate": float, "generations": int},
    "ann": {"hidden": int, "outputs": int, "activation": str},
}
# The activations appendix A.4 evaluates in both ANN layers (the fused path bounds exactly these).
ANN_ACTIVATIONS = ("tanh", "sigmoid")
_EXTRACTOR_SECTIONS = ("preprocess", "segment", "features", "augment")


@dataclass(frozen=True)
class MelanomaConfig:
    values: dict
    source: str = "<python>"

    def __getattr__(self, name: str) -> Any:
        for sec in self.values.values():
            if name in sec:
                return sec[name]
        raise AttributeError(name)

    def section(self, name: str) -> dict:
        return dict(self.values[name])

    @property
    def extractor_version(self) -> str:
        """Code version + a hash of every setting the features depend on."""
        blob = json.dumps({k: self.values[k] for k in _EXTRACTOR_SECTIONS}, sort_keys=True)
        return f"{EXTRACTOR_CODE_VERSION}+{hashlib.sha256(blob.encode()).hexdigest()[:12]}"

    def with_values(self, **changes: Any) -> MelanomaConfig:
        """A copy with some settings replaced (``name=value``, any section)."""
        vals = {k: dict(v) for k, v in self.values.items()}
        for name, v in changes.items():
            sec = next((s for s, keys in _SECTIONS.items() if name in keys), None)
            if sec is None:
                raise VpldError(source=self.source, field=name, expected="a melanoma task setting")
            vals[sec][name] = v
        return MelanomaConfig(_validate(vals, self.source), self.source)


def _validate(raw: dict, src: str) -> dict:
    out: dict = {}
    for sec, keys in _SECTIONS.items():
        table = raw.get(sec)
        if not isinstance(table, dict):
            raise VpldError(source=src, field=f"[{sec}]", value=table, expected="a table")
        unknown = set(table) - set(keys)
        if unknown:
            raise VpldError("unknown key", source=src, field=f"{sec}.{min(unknown)}", expected=", ".join(keys))
        out[sec] = {}
        for key, kind in keys.items():
            if key not in table:
                raise VpldError("missing key", source=src, field=f"{sec}.{key}", expected=kind.__name__)
            v = table[key]
            ok = isinstance(v, kind) and not isinstance(v, bool)
            if kind is float and isinstance(v, int) and not isinstance(v, bool):
                v, ok = float(v), True
            if not ok:
                raise VpldError(source=src, field=f"{sec}.{key}", value=v, expected=f"a {kind.__name__}")
            out[sec][key] = v
    positive = [("preprocess", k) for k in ("clahe_tiles", "blackhat_kernel", "hair_blur", "inpaint_radius",
                                             "median_kernel")]
    positive += [("segment", "kmeans_clusters"), ("segment", "kmeans_iterations"), ("segment", "kmeans_attempts"),
                 ("features", "glcm_distance"), ("features", "glcm_levels"), ("ga", "population"),
                 ("ga", "generations"), ("ann", "hidden"), ("ann", "outputs")]
    for sec, key in positive:
        if out[sec][key] <= 0:
            raise VpldError(source=src, field=f"{sec}.{key}", value=out[sec][key], expected="a positive number")
    for key in ("hair_blur", "median_kernel"):
        if out["preprocess"][key] % 2 == 0:
            raise VpldError(source=src, field=f"preprocess.{key}", value=out["preprocess"][key],
                            expected="an odd kernel size")
    if not 0.0 < out["data"]["train_fraction"] < 1.0:
        raise VpldError(source=src, field="data.train_fraction", value=out["data"]["train_fraction"],
                        expected="a fraction strictly between 0 and 1")
    if out["data"]["normalise"] != "train-min-max":
        raise VpldError(source=src, field="data.normalise", value=out["data"]["normalise"], expected="'train-min-max'")
    sr = out["augment"]["scale_range"]
    if len(sr) != 2 or not all(isinstance(v, (int, float)) for v in sr) or not 0 < sr[0] <= sr[1]:
        raise VpldError(source=src, field="augment.scale_range", value=sr, expected="[low, high] with 0 < low <= high")
    out["augment"]["scale_range"] = [float(v) for v in sr]
    ft = out["classify"]["fvpld_threshold"]
    for f, v in ft.items():
        if f not in OUTPUT_FUNCTIONS or f == "none":
            raise VpldError(source=src, field=f"classify.fvpld_threshold.{f}", value=v,
                            expected="an FE output function: " + ", ".join(k for k in OUTPUT_FUNCTIONS if k != "none"))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise VpldError(source=src, field=f"classify.fvpld_threshold.{f}", value=v, expected="a number")
    out["classify"]["fvpld_threshold"] = {f: float(v) for f, v in ft.items()}
    n_out = out["ann"]["outputs"]
    if not (n_out == 1 or n_out % 3 == 0):  # grouped in threes, then the groups averaged (or one output as is)
        raise VpldError(source=src, field="ann.outputs", value=n_out, expected="1 or a multiple of 3 (1, 3, ...)")
    if out["ann"]["activation"] not in ANN_ACTIVATIONS:
        raise VpldError(source=src, field="ann.activation", value=out["ann"]["activation"],
                        expected=" | ".join(ANN_ACTIVATIONS))
    if not 0.0 <= out["ga"]["mutation_rate"] <= 1.0:
        raise VpldError(source=src, field="ga.mutation_rate", value=out["ga"]["mutation_rate"], expected="in [0, 1]")
    return out


def load_config(path: str | Path | None = None) -> MelanomaConfig:
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VpldError("no such file", source=str(p), field="--config") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise VpldError(f"cannot read task config: {err}", source=str(p)) from None
    return MelanomaConfig(_validate(raw, str(p)), str(p))
