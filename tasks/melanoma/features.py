"""The 16 lesion features of section 5.2.1: ABCD (eq. 5.5-5.15) and GLCM (eq. 5.16-5.20).

``A1, A2`` asymmetry about the x and y axis of the oriented lesion (area of
``L xor flipped L`` over the area of ``L``); ``B1 = A / P``, ``B2 = 4 pi A / P^2``
(compactness, 1 for a disc), ``B3 = A P``; ``D1`` mean of ``sqrt(4A/pi)`` and
``(Q + q) / 2``, ``D2 = Q - q`` (fitted ellipse axes); ``C1`` colour score over the
six colours of table 5-6 (eq. 5.12), ``C2 .. C4`` the mean red, green, blue over
their sum; the GLCM dissimilarity, correlation, contrast, energy, homogeneity
at offset 3, angle 0, 256 grey levels over pairs of lesion pixels only.

Units are pixels (PH2 gives no scale); the features are normalised to [0, 1]
later, over the data set (vpld_hw.tasks.melanoma.dataset). The perimeter is
scikit-image's Crofton estimate (a digital disc of radius 100 gets B2 = 0.995;
the pixel-edge count would give 0.90).
"""

from __future__ import annotations

import cv2
import numpy as np
from skimage.feature import graycomatrix, graycoprops
from skimage.measure import perimeter_crofton

from ...errors import VpldError
from .config import MelanomaConfig
from .pipeline import orient, preprocess, segment

__all__ = [
    "COLOURS",
    "FEATURE_NAMES",
    "colour_percentages",
    "colour_score",
    "extract",
    "glcm_features",
    "lesion_features",
]

FEATURE_NAMES = ("A1", "A2", "B1", "B2", "B3", "D1", "D2", "C1", "C2", "C3", "C4",
                 "dissimilarity", "correlation", "contrast", "energy", "homogeneity")

# Table 5-6: inclusive (low, high) per channel, in R, G, B order.
COLOURS = {
    "white": ((204, 255), (204, 255), (204, 255)),
    "red": ((112, 255), (30, 60), (30, 60)),
    "light brown": ((72, 234), (48, 221), (48, 202)),
    "dark brown": ((61, 143), (0, 100), (0, 100)),
    "blue grey": ((0, 150), (0, 150), (112, 255)),
    "black": ((2, 62), (2, 62), (2, 62)),
}

_GLCM_PROPS = ("dissimilarity", "correlation", "contrast", "energy", "homogeneity")


def colour_percentages(rgb_pixels: np.ndarray) -> np.ndarray:
    """[n, 3] RGB lesion pixels -> percentage of them inside each table 5-6 colour (overlaps allowed)."""
    out = np.empty(len(COLOURS))
    for i, bounds in enumerate(COLOURS.values()):
        inside = np.ones(rgb_pixels.shape[0], dtype=bool)
        for c, (lo, hi) in enumerate(bounds):
            inside &= (rgb_pixels[:, c] >= lo) & (rgb_pixels[:, c] <= hi)
        out[i] = 100.0 * inside.mean()
    return out


def colour_score(percentages: np.ndarray, presence_percent: float) -> float:
    """Eq. 5.12: a colour on at least ``presence_percent`` of the lesion counts 1, else its share of it."""
    return float(np.minimum(np.asarray(percentages) / presence_percent, 1.0).sum())


def glcm_features(grey: np.ndarray, mask: np.ndarray, cfg: MelanomaConfig, source: str = "image") -> np.ndarray:
    """Dissimilarity, correlation, contrast, energy, homogeneity (eq. 5.16-5.20) of lesion pixel pairs."""
    levels = cfg.glcm_levels
    g = grey.astype(np.int64)
    if levels != 256:
        g = g * levels // 256
    # pixels outside the lesion get an extra level whose row and column are dropped: only lesion pairs count
    img = np.where(mask, g, levels).astype(np.uint16 if levels >= 255 else np.uint8)
    m = graycomatrix(img, [cfg.glcm_distance], [np.deg2rad(cfg.glcm_angle)], levels=levels + 1,
                     symmetric=False, normed=False)[:levels, :levels]
    total = m.sum()
    if total == 0:
        raise VpldError("no pixel pairs inside the lesion at the GLCM offset", source=source, field="lesion",
                        expected=f"a lesion wider than {cfg.glcm_distance} px")
    p = m.astype(np.float64) / total
    return np.array([graycoprops(p, prop)[0, 0] for prop in _GLCM_PROPS])


def lesion_features(bgr: np.ndarray, mask: np.ndarray, cfg: MelanomaConfig, *, source: str = "image") -> np.ndarray:
    """The 16 raw features of one lesion: ``bgr`` the (pre-processed) image, ``mask`` its lesion."""
    lesion = mask > 0
    area = int(lesion.sum())
    if area < cfg.min_lesion_pixels:
        raise VpldError("empty lesion after segmentation", source=source, field="lesion", value=area,
                        expected=f"at least {cfg.min_lesion_pixels} lesion pixels")
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    o = orient(lesion.astype(np.uint8) * 255, grey, source=source)
    a_or = int(o.mask.sum())
    a1 = np.logical_xor(o.mask, o.mask[::-1, :]).sum() / a_or  # eq. 5.5: flipped about the x axis
    a2 = np.logical_xor(o.mask, o.mask[:, ::-1]).sum() / a_or  # eq. 5.6: about the y axis
    p = float(perimeter_crofton(lesion, directions=4))
    b1, b2, b3 = area / p, 4.0 * np.pi * area / p**2, area * p  # eq. 5.7-5.9
    d_alpha = np.sqrt(4.0 * area / np.pi)
    d_beta = (o.major + o.minor) / 2.0
    d1, d2 = (d_alpha + d_beta) / 2.0, o.major - o.minor  # eq. 5.10-5.11
    rgb = bgr[lesion][:, ::-1].astype(np.int64)
    c1 = colour_score(colour_percentages(rgb), cfg.colour_presence_percent)  # eq. 5.12
    mean = rgb.mean(axis=0)
    s = mean.sum()
    c234 = mean / s if s > 0 else np.full(3, 1.0 / 3.0)  # eq. 5.13-5.15 (a black lesion: equal shares)
    tex = glcm_features(o.grey, o.mask, cfg, source)
    f = np.array([a1, a2, b1, b2, b3, d1, d2, c1, *c234, *tex], dtype=np.float64)
    bad = ~np.isfinite(f)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise VpldError("a feature is not a number", source=source, field=FEATURE_NAMES[i], value=float(f[i]),
                        expected="a finite value")
    return f


def extract(bgr: np.ndarray, cfg: MelanomaConfig, *, seed: int = 0, source: str = "image",
            mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Raw image -> (16 features, lesion mask): pre-processing, segmentation (unless ``mask``), features."""
    pre = preprocess(bgr, cfg)
    lesion = segment(pre, cfg, seed) if mask is None else (mask > 0).astype(np.uint8) * 255
    return lesion_features(pre, lesion, cfg, source=source), lesion
